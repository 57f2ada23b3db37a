"""Section 4's own-loop roots for arms with many joints (issue 19): the 2n-joint loop,
linearised at a configuration, as one quasi-polynomial.

With the bias torques compensated (gravity, Coriolis: exact at rest), each arm
about a configuration q* at rest is

    M s V + D V = U + F_h - F_e,

M the arm's inertia at q* (the armature on its diagonal), D its joint damping.
The wall in contact adds, on the slave, the plate's impedance at the contact
point along its normal, z_w(s) = m_p s + b + k/s (the plate's mass, damper and
spring; the contact itself as stiff as the step), through the contact's normal
Jacobian J_n (1 x n): F_e = J_nᵀ z_w J_n V_s.  A static force held while the
arm moves (the operator's push f at the master's tip, the wall's at the contact
point) turns with the arm: its joint torque Jᵀ(q) f varies as -K_g (q - q*), the
geometric stiffness K_g (n x n, measured by the plant), which enters as K_g/s.
The momentum observers see the true M, so F̂ = L/(s+L) of the external torque
exactly (``observer.MomentumObserver``).

With computed torque (``JointedLoop.computed_torque``, ``controllers.computed_torque``)
the motors apply P (U - Ĉ V) + Ĉ V, P = M M̂⁻¹ (M̂ = diag(m̂_i), Ĉ = diag(ĉ_i)), in place
of U: each arm's row is M s V + (D - Ĉ + P Ĉ) V + K_g/s V = P U + F_h - F_e, which with
D = Ĉ is P ((M̂ s + Ĉ) V - U) plus the outside torques: in free motion every joint is
eq. (1) with its m̂_i, ĉ_i and the joints' loops decouple.  About a pose where the law
holds a torque u* (a push, a contact), P(q) u* varies as -K_P (q - q*), column j of K_P
-(∂M/∂q_j) M̂⁻¹ u*, a stiffness beside K_g (``K_pm``, ``K_ps``, measured by
``jointed_analysis``).

Each joint i runs the scalar law of its kind with its own gains and nominal
Ẑ_i = m̂_i s + ĉ_i, exactly as ``controllers.jointwise`` runs it:

* ``pd`` (Fig. 7): U_m = C_m (e2 V_s - V_m), U_s = C_s (e1 V_m - V_s);
* ``smc`` with the boundary layer linear (κ = K_sw/φ, the ``smc_boundary`` model):
  eqs. (22), (26) for U, (16)-(17), (27) for the sliding variables S;
* ``four_channel`` (``controllers.four_channel``, its gains C1-C6 the same on every
  joint): U_m = C_m (C4 e2 V_s - V_m) + C6 F̂_h - C2 e2 F̂_e,
  U_s = C_s (C1 e1 V_m - V_s) + C3 e1 F̂_h - C5 F̂_e, the estimates crossing the channel;

with C = B + K/s and e1 = e^{-sT1}, e2 = e^{-sT2}.  The unknowns stack joint by
joint; every row is cleared of its 1/s, so det A(s) is a quasi-polynomial in s
with delays a T1 + b T2 (a, b ≤ n), fitted and checked by ``generic``'s
``fit_quasi_polynomial`` and searched by ``roots.rightmost_roots``.  A root in
the open right half-plane means the loop grows there; the rightmost root's real
part is the rate at which its oscillation grows or decays.

``sampled_map`` is the same loop at the control tick, as MuJoCo steps it.  There a
contact may also hold some of the slave's motions (``JointedLoop.G``, from the
plant): a patch of points on the rigid plate cannot tilt on it, and with friction a
sticking point cannot slide; the slave's velocity after a step is then the one the
step gives within the allowed motions, v' = N (Nᵀ A N)⁻¹ Nᵀ r (N a basis of them,
A v' = r the step's equation): the contact's reaction is what keeps the rest at 0.

Or the contact is MuJoCo's own (``JointedLoop.rows``, ``ContactRows``): its
constraint rows on the slave's joints and the plate's slide, each a soft constraint
whose force is f = (A + R)⁻¹ (a_ref - J a_0) with A = J M⁻¹ Jᵀ, a_0 the step's
acceleration without it and a_ref = -B J v - K J q (MuJoCo's solver gives exactly
this while every point sticks: its elliptic cone's quadratic zone).  The plate is
then a body of its own (its slide x_w in the state), the contact point and the
plate meet through a stiff spring (about 10⁴ N/m a point, in series with the
plate's), a point's sliding is held only as far as MuJoCo holds it (its regularised
friction lets it creep), and close points hold the tilt between them only as far as
their rows are independent.

Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mj_teleop.analysis.generic import fit_quasi_polynomial
from mj_teleop.analysis.roots import QuasiPolynomial, _strip_s, rightmost_roots
from mj_teleop.controllers.computed_torque import inertia_ratio

__all__ = ["CONTINUOUS_KINDS", "JOINTED_KINDS", "ContactRows", "JointedLoop", "TaskMaps",
           "jointed_quasi_polynomial",
           "jointed_roots", "sampled_input", "sampled_map", "sampled_roots", "unknowns"]

#: The architectures whose continuous n-joint loop (``jointed_quasi_polynomial``) this
#: module writes.
CONTINUOUS_KINDS = ("pd", "smc", "four_channel")
#: The architectures whose sampled n-joint loop (``sampled_map``) it writes: wave's
#: continuous loop is of neutral type (chains of roots approach Re s = 0, as for one
#: joint), and its sampled map has none of that.
JOINTED_KINDS = (*CONTINUOUS_KINDS, "wave")


@dataclass(frozen=True)
class ContactRows:
    """A contact as MuJoCo's constraint rows hold it at the operating point (SI units).

    ``J`` (r, n + 1): each row's Jacobian over the slave's n joints and the plate's
    slide (the last column); ``R`` (r,): the rows' regulariser (``efc_R``); ``K``, ``B``
    (r,): the reference acceleration's gains, a_ref = -B J v - K J q (``efc_KBIP``'s
    stiffness times its impedance, and its damping; K is 0 on friction rows).
    """

    J: np.ndarray
    R: np.ndarray
    K: np.ndarray
    B: np.ndarray


@dataclass(frozen=True)
class TaskMaps:
    """One side's task layer (``controllers.task.TaskSide``, issue 32) linearised at the
    operating point (SI units): the law's entries are the d task axes, the arm's n joints.

    ``S`` (d, n): the law's coordinates per joint coordinate (its tool y = o + α p: α J,
    and ẏ = α J q̇); ``T`` (n, d): the joint torque per law force (κ Jᵀ); ``K``, ``B``
    (n, n): the rest of the torque's stiffness and damping, -∂τ/∂q at the law's force held
    there and -∂τ/∂q̇ (the geometric stiffness of Jᵀ(q) κF*, the orientation hold, the
    posture in the null space, its projector turning with q); ``W`` (d, n): the law's
    force estimate per joint estimate (the axes' rows of J_w⁺ᵀ, over κ); ``W_q`` (d, n):
    that estimate's change with q at the joint estimate held there.
    """

    S: np.ndarray
    T: np.ndarray
    K: np.ndarray
    B: np.ndarray
    W: np.ndarray
    W_q: np.ndarray


@dataclass(frozen=True)
class JointedLoop:
    """The numbers of the linearised n-joint loop (module docstring), SI units.

    ``M_m``, ``M_s``, ``D_m``, ``D_s``, ``K_gm``, ``K_gs``: (n, n).  ``J_n``: (n,) the
    contact's normal Jacobian, or None in free motion; ``wall``: the plate's (m_p, b,
    k).  Gains per joint (n,): K, B each side, and for smc θ, κ = K_sw/φ, the nominal
    m̂, ĉ, the observer gains L_h, L_e.  T1, T2: the delays (s).  ``channels``: four_channel's
    (C1, C2, C3, C4, C5, C6), the same on every joint.
    """

    kind: str
    M_m: np.ndarray
    M_s: np.ndarray
    D_m: np.ndarray
    D_s: np.ndarray
    K_m: np.ndarray
    B_m: np.ndarray
    K_s: np.ndarray
    B_s: np.ndarray
    T1: float
    T2: float
    K_gm: np.ndarray | None = None
    K_gs: np.ndarray | None = None
    J_n: np.ndarray | None = None
    wall: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta_m: float = 0.0
    theta_s: float = 0.0
    kappa_m: float = 0.0
    kappa_s: float = 0.0
    m_nom_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    m_nom_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    c_nom_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    c_nom_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    L_h: float = 1.0
    L_e: float = 1.0
    #: Orthonormal rows (m, n) of the slave's motions the contact forbids (G q̇_s = 0: a
    #: patch that cannot tilt on the rigid plate, sticking friction), None: none.
    G: np.ndarray | None = None
    channels: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 1.0, 0.0, 0.0)
    #: wave's (b, filter_cutoff, local, master_local, force), ``controllers.wave.WaveConfig``.
    wave: tuple[float, float, str, str, str] = (0.45, 0.0, "damper", "damper", "command")
    #: The contact as MuJoCo's rows (``sampled_map`` only; then ``G`` is None and J_n
    #: only names the normal), None: held rigid through J_n and ``G``.
    rows: ContactRows | None = None
    #: The motors apply computed torque (``arms.computed_torque``): P (u - Ĉ q̇) + Ĉ q̇,
    #: P = M M̂⁻¹ with the nominal m̂, ĉ above (module docstring).
    computed_torque: bool = False
    #: With computed torque, -∂(P(q) u*)/∂q (n, n) of the torque u* the law holds at the
    #: pose (None: none, as in free motion): ``jointed_analysis`` measures it.
    K_pm: np.ndarray | None = None
    K_ps: np.ndarray | None = None
    #: The sides coupled in task space (``arms.coupling = "task"``: ``sampled_map`` only),
    #: (master, slave), None: joint by joint.  Then the gains, the smc numbers and the
    #: nominal m̂, ĉ are the law's, one an axis, the arms' own M, D, K_g, J_n, rows their
    #: joints' (n_m on the master, n on the slave), and the motors hold no impedance: the
    #: law's force is explicit, F = c - K S q - B S q̇ at the tick's start.
    task: tuple[TaskMaps, TaskMaps] | None = None

    @property
    def n(self) -> int:
        """The slave's joints (the paired joints, joint by joint)."""
        return self.M_s.shape[0]

    @property
    def n_m(self) -> int:
        """The master's joints (``n`` joint by joint)."""
        return self.M_m.shape[0]

    @property
    def d(self) -> int:
        """The law's entries: the task axes, or the paired joints."""
        return len(self.K_s)


def unknowns(kind: str) -> dict[str, int]:
    """The blocks of ``_matrix``'s unknowns (n rows each) for a kind of
    ``CONTINUOUS_KINDS``, by name: pd's V_m, U_m, V_s, U_s, then smc's S_m, F̂_h, S_s,
    F̂_e, or four_channel's F̂_h, F̂_e."""
    names = ["V_m", "U_m", "V_s", "U_s"]
    names += {"smc": ["S_m", "F_h_hat", "S_s", "F_e_hat"],
              "four_channel": ["F_h_hat", "F_e_hat"]}.get(kind, [])
    return {name: k for k, name in enumerate(names)}


def _computed_torque(loop: JointedLoop) -> tuple[list, list, list]:
    """``(P, dD, K_P)`` per arm [master, slave]: what computed torque makes of the motors'
    torque U (P U), the damping it adds (P Ĉ - Ĉ) and the held torque's stiffness K_P
    (module docstring); without it (I, 0, 0)."""
    n = loop.n
    eye, zero = np.eye(n), np.zeros((n, n))
    if not loop.computed_torque:
        return [eye, eye], [zero, zero], [zero, zero]
    P, dD, K_p = [], [], []
    for M, m_nom, c_nom, K in ((loop.M_m, loop.m_nom_m, loop.c_nom_m, loop.K_pm),
                               (loop.M_s, loop.m_nom_s, loop.c_nom_s, loop.K_ps)):
        if np.size(m_nom) != n or np.size(c_nom) != n:
            raise ValueError("computed torque needs the nominal m_nom, c_nom of every joint "
                             "(JointedLoop.m_nom_m, ... )")
        P.append(inertia_ratio(M, m_nom))
        dD.append(P[-1] * np.asarray(c_nom)[None, :] - np.diag(c_nom))
        K_p.append(zero if K is None else np.asarray(K))
    return P, dD, K_p


def _matrix(loop: JointedLoop):
    """(s (N,), z1, z2) -> A (N, k n, k n): the loop's rows, each times s (module
    docstring); unknowns [V_m, U_m, V_s, U_s] (pd), with S_m, F̂_h, S_s, F̂_e (smc) or
    with F̂_h, F̂_e (four_channel)."""
    # Long: a system of rows, one block statement an equation, read against its number.
    n = loop.n
    eye = np.eye(n)
    zero = np.zeros((n, n))
    K_gm = loop.K_gm if loop.K_gm is not None else zero
    K_gs = loop.K_gs if loop.K_gs is not None else zero
    if loop.J_n is not None:
        m_p, b, k = loop.wall
        JJ = np.outer(loop.J_n, loop.J_n)
    else:
        m_p = b = k = 0.0
        JJ = zero
    smc, fc = loop.kind == "smc", loop.kind == "four_channel"
    index = unknowns(loop.kind)
    blocks = len(index)
    VM, UM, VS, US = (index[k] for k in ("V_m", "U_m", "V_s", "U_s"))
    SM, FHH, SS, FEH = (index.get(k, -1) for k in ("S_m", "F_h_hat", "S_s", "F_e_hat"))
    P, ct, K_p = _computed_torque(loop)

    def matrix(s: np.ndarray, z1, z2) -> np.ndarray:
        s = np.asarray(s, dtype=complex)
        N = s.size
        z1 = np.broadcast_to(np.asarray(z1, dtype=complex), (N,))
        z2 = np.broadcast_to(np.asarray(z2, dtype=complex), (N,))
        S = s[:, None, None]
        A = np.zeros((N, blocks * n, blocks * n), dtype=complex)

        def put(row: int, col: int, value) -> None:
            A[:, row * n:(row + 1) * n, col * n:(col + 1) * n] += value

        # s x (1): (M s + D + K_g/s) V_m - U_m = 0 (the push held: F_h's variation -K_gm q);
        # computed torque: (M s + D - Ĉ + P Ĉ + (K_g + K_P)/s) V_m - P U_m = 0
        put(VM, VM, loop.M_m * S**2 + (loop.D_m + ct[0]) * S + K_gm + K_p[0])
        put(VM, UM, -P[0] * S)
        # s x (2): (M s + D + K_g/s) V_s - U_s + F_e = 0, F_e = J_nᵀ z_w J_n V_s
        put(VS, VS, loop.M_s * S**2 + (loop.D_s + ct[1]) * S + K_gs + K_p[1]
            + JJ * (m_p * S**2 + b * S + k))
        put(VS, US, -P[1] * S)
        Cm_s = np.diag(loop.B_m) * S + np.diag(loop.K_m)  # s C_m
        Cs_s = np.diag(loop.B_s) * S + np.diag(loop.K_s)
        e1 = z1[:, None, None] * eye
        e2 = z2[:, None, None] * eye
        # s x (22)/(26), pd's and smc's: U_m = C_m (e2 V_s - V_m) [- θ F̂_h - κ S_m];
        # four_channel's: U_m = C_m (C4 e2 V_s - V_m) + C6 F̂_h - C2 e2 F̂_e, and its mirror
        C1, C2, C3, C4, C5, C6 = loop.channels if fc else (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
        put(UM, UM, eye * S)
        put(UM, VM, Cm_s)
        put(UM, VS, -C4 * Cm_s * e2)
        put(US, US, eye * S)
        put(US, VS, Cs_s)
        put(US, VM, -C1 * Cs_s * e1)
        if fc:
            put(UM, FHH, -C6 * eye * S)
            put(UM, FEH, C2 * e2 * S)
            put(US, FHH, -C3 * e1 * S)
            put(US, FEH, C5 * eye * S)
        if smc:
            put(UM, FHH, loop.theta_m * eye * S)
            put(UM, SM, loop.kappa_m * eye * S)
            put(US, FEH, -loop.theta_s * eye * S)
            put(US, SS, loop.kappa_s * eye * S)
            Zm_s = np.diag(loop.m_nom_m) * S**2 + np.diag(loop.c_nom_m) * S  # s Ẑ_m
            Zs_s = np.diag(loop.m_nom_s) * S**2 + np.diag(loop.c_nom_s) * S
            # s x (16)-(17): s S_m = Ẑ_m V_m - C_m (e2 V_s - V_m) - (1 - θ_m) F̂_h
            put(SM, SM, eye * S**2)
            put(SM, VM, -Zm_s - Cm_s)
            put(SM, VS, Cm_s * e2)
            put(SM, FHH, (1.0 - loop.theta_m) * eye * S)
            # s x (27): s S_s = Ẑ_s V_s - C_s (e1 V_m - V_s) + (1 - θ_s) F̂_e
            put(SS, SS, eye * S**2)
            put(SS, VS, -Zs_s - Cs_s)
            put(SS, VM, Cs_s * e1)
            put(SS, FEH, -(1.0 - loop.theta_s) * eye * S)
        if smc or fc:
            # s x observers: (s + L) F̂_h = L F_h = -L K_gm/s V_m; (s + L) F̂_e = L F_e
            put(FHH, FHH, eye * S * (S + loop.L_h))
            put(FHH, VM, loop.L_h * K_gm)
            put(FEH, FEH, eye * S * (S + loop.L_e))
            put(FEH, VS, -loop.L_e * (K_gs + JJ * (m_p * S**2 + b * S + k)))
        return A

    return matrix


def jointed_quasi_polynomial(loop: JointedLoop) -> QuasiPolynomial:
    """det of the loop's rows (``_matrix``) as a quasi-polynomial, the powers of s common
    to every term removed.

    Raises:
      ValueError: a kind other than ``JOINTED_KINDS``, or a contact that forbids motions
        (``G``: a patch, sticking friction), which only the sampled map models.
      ArithmeticError: the fit fails its check (``generic``).
    """
    if loop.kind not in CONTINUOUS_KINDS:
        raise ValueError(f"the continuous n-joint loop is written for "
                         f"{', '.join(CONTINUOUS_KINDS)}, not {loop.kind!r}")
    if loop.task is not None:
        raise ValueError("the continuous loop is written joint by joint; a loop coupled in "
                         "task space is modelled by sampled_map / sampled_roots")
    if loop.G is not None:
        raise ValueError("the continuous loop is written for one frictionless contact "
                         "point; a contact holding the slave's motions (G) is modelled by "
                         "sampled_map / sampled_roots")
    matrix = _matrix(loop)

    def value(s, z1, z2):
        return np.linalg.slogdet(matrix(s, z1, z2))

    qp = fit_quasi_polynomial(value, (loop.n, loop.n), loop.T1, loop.T2,
                              f"the {loop.n}-joint {loop.kind} loop")
    return _strip_s(qp)[0]


def jointed_roots(loop: JointedLoop, n_levels: int = 3) -> list[complex]:
    """The loop's rightmost roots (Im ≥ 0, by decreasing real part; s = 0 not listed)."""
    return rightmost_roots(jointed_quasi_polynomial(loop), n_levels=n_levels)


# ---------------------------------------------------------------------------
# The sampled loop: what the control tick does, as one linear map
# ---------------------------------------------------------------------------


def sampled_map(loop: JointedLoop, dt: float) -> tuple[np.ndarray, int]:
    """The loop's one-tick map X_{k+1} = A X_k (``_sampled_step``'s), and its dimension."""
    step, size = _sampled_step(loop, dt)
    A = np.empty((size, size))
    e = np.zeros(size)
    for j in range(size):
        e[j] = 1.0
        A[:, j] = step(e)
        e[j] = 0.0
    return A, size


def sampled_input(loop: JointedLoop, dt: float) -> np.ndarray:
    """The map's input matrix B (size, n_m + n): X_{k+1} = A X_k + B f_k for joint torques
    f = [the master's f_h; the slave's f_e] held over the tick (f_h adding to the master's
    joints, f_e opposing the slave's, eqs. (1)-(2)), as an operator or an environment
    torque enters ``_sampled_step``'s step."""
    step, size = _sampled_step(loop, dt)
    n_m = loop.n_m
    B = np.empty((size, n_m + loop.n))
    zero, f = np.zeros(size), np.zeros(n_m + loop.n)
    for j in range(f.size):
        f[j] = 1.0
        B[:, j] = step(zero, (f[:n_m], f[n_m:]))
        f[j] = 0.0
    return B


def _law_coordinates(loop: JointedLoop):
    """``(coords, estimate)``: side i's law coordinates of its joints' (``coords(i, a)``:
    positions or velocities) and the force estimate its law uses (``estimate(i, f, q)``
    of the joints' estimates f at the joints q); joint by joint both are the joints' own,
    in task space ``TaskMaps``' S a and W f + W_q q."""
    if loop.task is None:
        return (lambda i, a: a), (lambda i, f, q: f)
    maps = loop.task
    return ((lambda i, a: maps[i].S @ a),
            (lambda i, f, q: maps[i].W @ f + maps[i].W_q @ q))


def _split_arms(X: np.ndarray, n_m: int, n_s: int, blocks: int) -> list[list[np.ndarray]]:
    """The arms' first ``blocks`` blocks of a state (q, v, f̂, ...), each [master's (n_m,),
    slave's (n_s,)], views of X."""
    N = n_m + n_s
    return [[X[k * N:k * N + n_m], X[k * N + n_m:(k + 1) * N]] for k in range(blocks)]


def _sampled_step(loop: JointedLoop, dt: float):
    """``(step, size)``: the loop's one tick, ``step(X, f=None)`` -> X', at the control
    tick ``dt`` (s), as
    ``simulate_jointed`` runs it and MuJoCo's ``implicitfast`` integrates it (the
    contact held rigid, so the plate moves with the contact point; with computed torque
    the first three lines are ``_arms``'):

        (M + m_p J_nᵀJ_n + dt (B + D + b J_nᵀJ_n)) v' = (M + m_p J_nᵀJ_n) v
                                                      + dt (c - K q - K_g q - k J_nᵀJ_n q)
        q' = q + dt v',   u = c - K q - B v'   (the law's torque applied over the step)
        f̂' = α f̂ + (1 - α) side (M (v' - v)/dt + D v' - u),   α = e^{-L dt}
        c = K x^T + B v^T + τ,  τ = -side θ f̂ - κ s  (smc; 0 for pd),  s = z + m̂ v
        z' = z + dt (ĉ v' - (u - τ) - side (1 - θ) f̂)

    with x^T, v^T what each side received: the other side's x, v sent T1 (T2) ticks
    before, held in a shift register (the packet's f̂ is logged, not used by pd or smc).
    four_channel's c = K C x^T + B C v^T + τ (C = C4 at the master, C1 at the slave),
    τ = C6 f̂_h - C2 f̂_e^T at the master, C3 f̂_h^T - C5 f̂_e at the slave, and its
    packets carry f̂.  The state stacks q, v, f̂ of both arms ([master; slave], n_m + n
    each), z of both laws (2d) and the two registers (T ticks x 2d each, 3d with f̂).
    ``f`` ([the master's (n_m,), the slave's (n,)]): joint torques from outside the loop
    (the operator's on the master, the environment's on the slave) held over the step,
    in v' as dt side f.  The delays must be whole ticks of at least one.

    In task space (``JointedLoop.task``) the law's x, v, f̂ above are its axes' (S q, S q̇,
    W f̂ + W_q q, ``TaskMaps``), its force F = c - K S q - B S q̇ explicit, and the arm's
    torque T F - K_t q - B_t q̇ with no impedance in the motors (``_arms``).
    """
    # Long: one tick's equations, one statement each, read against the docstring.
    if loop.kind == "wave":
        return _wave_step(loop, dt)
    n_m, n_s, d = loop.n_m, loop.n, loop.d
    T1, T2 = _ticks(loop, dt)
    Kp = [np.diag(loop.K_m), np.diag(loop.K_s)]
    Bd = [np.diag(loop.B_m), np.diag(loop.B_s)]
    advance = _arms(loop, dt, Kp, Bd)
    coords, estimate = _law_coordinates(loop)
    smc, fc = loop.kind == "smc", loop.kind == "four_channel"
    C1, C2, C3, C4, C5, C6 = loop.channels
    width = 3 if fc else 2  # a packet: x, v (and f̂)
    sides = (1.0, -1.0)
    theta = (loop.theta_m, loop.theta_s)
    kappa = (loop.kappa_m, loop.kappa_s)
    m_nom = (loop.m_nom_m, loop.m_nom_s) if smc else (np.zeros(d), np.zeros(d))
    c_nom = (loop.c_nom_m, loop.c_nom_s) if smc else (np.zeros(d), np.zeros(d))
    arms = 3 * (n_m + n_s)
    base = arms + 2 * d + width * d * (T1 + T2)
    size = base + _plate_states(loop)

    def split(X: np.ndarray):
        q, v, f = _split_arms(X, n_m, n_s, 3)
        z = X[arms:arms + 2 * d].reshape(2, d)
        reg_m = X[arms + 2 * d:arms + 2 * d + width * d * T1].reshape(T1, width, d)
        reg_s = X[arms + 2 * d + width * d * T1:base].reshape(T2, width, d)
        return q, v, f, z, (reg_m, reg_s)

    def step(X: np.ndarray, f_in=None) -> np.ndarray:
        q, v, f, z, regs = split(X)
        out = np.zeros_like(X)
        q1, v1, f1, z1, regs1 = split(out)
        p, p1 = X[base:], out[base:]
        for i in range(2):
            other = regs[1 - i][-1]  # the other side's packet sent T ticks ago
            x_T, v_T = other[0], other[1]
            x, xd, fh = coords(i, q[i]), coords(i, v[i]), estimate(i, f[i], q[i])
            s = z[i] + m_nom[i] * xd
            tau = (-sides[i] * theta[i] * fh - kappa[i] * s) if smc else np.zeros(d)
            if fc:
                gain = C4 if i == 0 else C1
                x_T, v_T = gain * x_T, gain * v_T
                tau = (C6 * fh - C2 * other[2]) if i == 0 else (C3 * other[2] - C5 * fh)
            c = Kp[i] @ x_T + Bd[i] @ v_T + tau
            u = advance(i, c, q, v, f, f_in, q1, v1, f1, p, p1)
            if smc:
                z1[i] = z[i] + dt * (c_nom[i] * coords(i, v1[i]) - (u - tau)
                                     - sides[i] * (1.0 - theta[i]) * fh)
            reg, reg1 = regs[i], regs1[i]
            reg1[1:] = reg[:-1]
            reg1[0] = (x, xd, fh) if fc else (x, xd)
        return out

    return step, size


def _ticks(loop: JointedLoop, dt: float) -> tuple[int, int]:
    """The delays in whole ticks, refused under one."""
    T1, T2 = int(round(loop.T1 / dt)), int(round(loop.T2 / dt))
    if T1 < 1 or T2 < 1:
        raise ValueError(f"the sampled loop needs delays of at least one tick, got {T1}, {T2}")
    return T1, T2


def _arms(loop: JointedLoop, dt: float, Kp: list[np.ndarray], Bd: list[np.ndarray]):
    """``advance(i, c, q, v, f, f_in, q1, v1, f1) -> u``: side i's arm over one step
    (``_sampled_step``'s first four lines: the motors' stiffness ``Kp`` and damping ``Bd``
    [master, slave] about the command c, the plate's mass, damper and spring on the slave
    through J_n, within the contact's allowed motions when ``G`` holds some) and its
    momentum observer, written into ``q1``, ``v1``, ``f1``; it returns the law's torque u.

    With computed torque (``controllers.computed_torque``'s split, P = M M̂⁻¹ = P_d + P_o,
    W = B + Ĉ) the motors hold ctrl = P c - P_o (K q + W v) over the step and their biases
    -P_d K q - (P_d W - Ĉ) v', the latter implicit:

        (M + m_p J_nᵀJ_n + dt (P_d W - Ĉ + D + b J_nᵀJ_n)) v'
            = (M + m_p J_nᵀJ_n) v + dt (ctrl - (P_d K + K_P) q - K_g q - k J_nᵀJ_n q)
        τ = ctrl - (P_d K + K_P) q - (P_d W - Ĉ) v'   (the observer sees it applied)
        u = c - K q - B v'                     (the law's torque, to the law)

    In task space (``TaskMaps``) ``Kp``, ``Bd`` are the law's, one an axis, and the motors
    hold none: the law's force F = c - Kp S q - Bd S v at the step's start, the motors'
    ctrl = τ = T F - K_t q - B_t v over the step (the observer sees it applied), u = F.
    """
    # Long: each arm's step and observer, joint by joint and in task space, one statement
    # a line of the docstring.
    n = (loop.n_m, loop.n)
    zero = [np.zeros((k, k)) for k in n]
    # the plate held rigid at the contact point (not with MuJoCo's rows: _soft_slave)
    rigid = loop.J_n is not None and loop.rows is None
    JJ = np.outer(loop.J_n, loop.J_n) if rigid else zero[1]
    m_p, b_w, k_w = loop.wall if rigid else (0.0, 0.0, 0.0)
    M = [loop.M_m, loop.M_s]
    M_eff = [loop.M_m, loop.M_s + m_p * JJ]
    K_g = [loop.K_gm if loop.K_gm is not None else zero[0],
           (loop.K_gs if loop.K_gs is not None else zero[1]) + k_w * JJ]
    D = [loop.D_m, loop.D_s]
    damp_w = [zero[0], b_w * JJ]
    computed, task = loop.computed_torque, loop.task
    P, _, K_p = _computed_torque(loop)
    if computed:  # the biases' impedance (P_d K, P_d W - Ĉ); the rest of P in ctrl
        c_nom = [np.diag(loop.c_nom_m), np.diag(loop.c_nom_s)]
        P_d = [np.diag(np.diag(p)) for p in P]
        P_o = [P[i] - P_d[i] for i in range(2)]
        W = [Bd[i] + c_nom[i] for i in range(2)]
        bK = [P_d[i] @ Kp[i] for i in range(2)]
        bB = [P_d[i] @ W[i] - c_nom[i] for i in range(2)]
        bK = [bK[i] + K_p[i] for i in range(2)]  # the held torque's P(q) u* in the motors
    elif task is not None:  # torque motors: the law's impedance is explicit
        bK, bB = zero, zero
    else:
        bK, bB = Kp, Bd
    lhs = [np.linalg.inv(M_eff[i] + dt * (bB[i] + D[i] + damp_w[i])) for i in range(2)]
    if loop.G is not None:  # v' within the contact's allowed motions: N (Nᵀ A N)⁻¹ Nᵀ
        N = _null_space(loop.G, n[1])
        A_s = M_eff[1] + dt * (bB[1] + D[1] + damp_w[1])
        lhs[1] = N @ np.linalg.inv(N.T @ A_s @ N) @ N.T
    sides = (1.0, -1.0)
    L = (loop.L_h, loop.L_e)

    # the slave and the plate as MuJoCo's contact rows hold them (its implicit damping)
    soft = _soft_slave(loop, dt, bB[1]) if loop.rows is not None else None

    def advance(i, c, q, v, f, f_in, q1, v1, f1, p=None, p1=None) -> np.ndarray:
        if task is not None:
            t = task[i]
            F = c - Kp[i] @ (t.S @ q[i]) - Bd[i] @ (t.S @ v[i])
            ctrl = t.T @ F - t.K @ q[i] - t.B @ v[i]
        elif computed:
            ctrl = P[i] @ c - P_o[i] @ (Kp[i] @ q[i] + W[i] @ v[i])
        else:
            ctrl = c
        rhs = ctrl - bK[i] @ q[i] - K_g[i] @ q[i]
        if f_in is not None:
            rhs = rhs + sides[i] * f_in[i]
        if i == 1 and soft is not None:
            soft(rhs, q, v, q1, v1, p, p1)
        else:
            v1[i][:] = lhs[i] @ (M_eff[i] @ v[i] + dt * rhs)
            q1[i][:] = q[i] + dt * v1[i]
        if task is not None:
            u, applied = F, ctrl
        else:
            u = c - Kp[i] @ q[i] - Bd[i] @ v1[i]
            applied = ctrl - bK[i] @ q[i] - bB[i] @ v1[i] if computed else u
        alpha = np.exp(-L[i] * dt)
        implied = M[i] @ ((v1[i] - v[i]) / dt) + D[i] @ v1[i] - applied
        f1[i][:] = alpha * f[i] + (1.0 - alpha) * sides[i] * implied
        return u

    return advance


def _soft_slave(loop: JointedLoop, dt: float, Bd: np.ndarray):
    """``soft(rhs, q, v, q1, v1, p, p1)``: the slave and the plate over one step with
    the contact as MuJoCo's rows (``ContactRows``), as ``implicitfast`` takes it: on the
    coordinates y = [q_s; x_w] (the plate's slide x_w, v_w in ``p``), with F the smooth
    forces at the step's start (``rhs`` the slave's, less its damping; the plate's
    spring and damper),

        a_0 = M⁻¹ F,   f = (J M⁻¹ Jᵀ + R)⁻¹ (-B J ẏ - K J y - J a_0)
        (M + dt D) ẏ' = M ẏ + dt (F + D ẏ + Jᵀ f),   y' = y + dt ẏ'

    (D the damping MuJoCo integrates implicitly: the motors' B, the joints' and the
    plate's); written into ``q1[1]``, ``v1[1]`` and ``p1``."""
    n, rows = loop.n, loop.rows
    m_p, b_w, k_w = loop.wall
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[n, n] = loop.M_s, m_p
    D = np.zeros((n + 1, n + 1))
    D[:n, :n], D[n, n] = Bd + loop.D_s, b_w
    M_inv = np.linalg.inv(M)
    lhs = np.linalg.inv(M + dt * D)
    J = rows.J
    S = np.linalg.inv(J @ M_inv @ J.T + np.diag(rows.R))

    def soft(rhs, q, v, q1, v1, p, p1) -> None:
        y = np.concatenate([q[1], p[:1]])
        w = np.concatenate([v[1], p[1:]])
        F = np.concatenate([rhs, [-k_w * p[0]]]) - D @ w
        f = S @ (-rows.B * (J @ w) - rows.K * (J @ y) - J @ (M_inv @ F))
        w1 = w + dt * (lhs @ (F + J.T @ f))
        y1 = y + dt * w1
        q1[1][:], v1[1][:] = y1[:n], w1[:n]
        p1[0], p1[1] = y1[n], w1[n]

    return soft


def _wave_step(loop: JointedLoop, dt: float):
    """``_sampled_step`` of ``wave`` (``controllers.wave``), each joint's port its own:

        w_in' = a w_in + (1 - a) w^T          (the other side's wave sent T ticks before;
                                               a = e^{-ω_c dt}, 0 without the filter)
        damper:  c = √(2b) w_in',  the motor's damping b (no stiffness)
                 w_out' = √(2b) v' - w_in'    (force "command")
                        = (b v' - f̂)/√(2b)    (the slave's force "observer")
        pd:      c = K' x_d + B' √(2/b) w_in',  K', B' = K b/(b + B), B b/(b + B)
                 v_d = (√(2b) w_in' - u)/b,  w_out' = (b v_d - u)/√(2b),  x_d' = x_d + dt v_d
        pd, observer (the slave): v_d = (√(2b) w_in' - f̂)/b,  c = K x_d + B v_d,
                 w_out' = (b v_d - f̂)/√(2b),  x_d' = x_d + dt v_d

    the arms, u and the observers as ``_sampled_step``'s (in task space v', f̂ the law's,
    its axes'); a packet carries the w_out of the tick before (it leaves at the next
    tick).  The state stacks q, v, f̂ (n_m + n each), x_d, w_in, w_out (2d each) and the
    registers (T ticks x d each).
    """
    # Long: one tick's wave equations, a statement each, read against the docstring.
    n_m, n_s, d = loop.n_m, loop.n, loop.d
    T1, T2 = _ticks(loop, dt)
    b, cutoff, local_s, local_m, force = loop.wave
    a = math.exp(-cutoff * dt) if cutoff > 0 else 0.0
    k_out, k_ref = math.sqrt(2.0 * b), math.sqrt(2.0 / b)
    pd = (local_m == "pd", local_s == "pd")
    observer = (False, force == "observer")
    K, B = (loop.K_m, loop.K_s), (loop.B_m, loop.B_s)
    Kp, Bd = [], []
    for i in range(2):
        if not pd[i]:
            Kp.append(np.zeros((d, d)))
            Bd.append(b * np.eye(d))
        elif observer[i]:
            Kp.append(np.diag(K[i]))
            Bd.append(np.diag(B[i]))
        else:  # the PD in series with b
            Kp.append(np.diag(K[i] * b / (b + B[i])))
            Bd.append(np.diag(B[i] * b / (b + B[i])))
    advance = _arms(loop, dt, Kp, Bd)
    coords, estimate = _law_coordinates(loop)
    arms = 3 * (n_m + n_s)
    base = arms + 6 * d + d * (T1 + T2)
    size = base + _plate_states(loop)

    def split(X: np.ndarray):
        parts = [X[arms + k * 2 * d:arms + (k + 1) * 2 * d].reshape(2, d) for k in range(3)]
        regs = (X[arms + 6 * d:arms + 6 * d + d * T1].reshape(T1, d),
                X[arms + 6 * d + d * T1:base].reshape(T2, d))
        return (*_split_arms(X, n_m, n_s, 3), *parts, regs)

    def step(X: np.ndarray, f_in=None) -> np.ndarray:
        q, v, f, x_d, w_in, w_out, regs = split(X)
        out = np.zeros_like(X)
        q1, v1, f1, x_d1, w_in1, w_out1, regs1 = split(out)
        p, p1 = X[base:], out[base:]
        for i in range(2):
            w = w_in1[i] = a * w_in[i] + (1.0 - a) * regs[1 - i][-1]
            fh = estimate(i, f[i], q[i])
            if not pd[i]:
                c = k_out * w
            elif observer[i]:
                v_d = (k_out * w - fh) / b
                c = Kp[i] @ x_d[i] + Bd[i] @ v_d
            else:
                c = Kp[i] @ x_d[i] + Bd[i] @ (k_ref * w)
            u = advance(i, c, q, v, f, f_in, q1, v1, f1, p, p1)
            if not pd[i]:
                xd1 = coords(i, v1[i])
                w_out1[i] = ((b * xd1 - fh) / k_out if observer[i]
                             else k_out * xd1 - w)
            else:
                if not observer[i]:
                    v_d = (k_out * w - u) / b
                    w_out1[i] = (b * v_d - u) / k_out
                else:
                    w_out1[i] = (b * v_d - fh) / k_out
                x_d1[i] = x_d[i] + dt * v_d
            regs1[i][1:] = regs[i][:-1]
            regs1[i][0] = w_out[i]
        return out

    return step, size


def _plate_states(loop: JointedLoop) -> int:
    """The map's states after the registers: the plate's x_w, v_w when the contact is
    MuJoCo's rows (the plate a body of its own), else none."""
    return 2 if loop.rows is not None else 0


def _null_space(G: np.ndarray, n: int) -> np.ndarray:
    """An orthonormal basis (n, n - m) of the motions orthogonal to G's (orthonormal) rows."""
    _, _, vt = np.linalg.svd(np.vstack([G, np.zeros((max(0, n - G.shape[0]), n))]))
    return vt[G.shape[0]:].T


def sampled_roots(loop: JointedLoop, dt: float, count: int = 12) -> list[complex]:
    """The sampled loop's rightmost roots: s = ln(λ)/dt of the eigenvalues λ of
    ``sampled_map`` (all of them, LAPACK; Im ≥ 0, by decreasing real part; λ = 1, the
    arms' drift, is s = 0); the ``count`` rightmost."""
    A, _ = sampled_map(loop, dt)
    lam = np.linalg.eigvals(A)
    lam = lam[lam != 0]  # a state the tick forgets (a register's end): no root
    s = np.log(lam.astype(complex)) / dt
    s = s[s.imag >= -1e-9]
    return sorted(s, key=lambda r: -r.real)[:count]
