"""Unlike arms in task space (issue 32): the paper's laws per Cartesian axis of the tool.

With ``arms.coupling = "task"`` master and slave meet at their tool points, not
joint by joint, so their joint counts may differ.  Each side is a ``TaskSide``:
a law over arrays (any architecture, ``controllers.vector``'s or one scalar law
per axis, ``controllers.jointwise``) whose "joints" are the task axes, wrapped
by the arm's kinematics:

* the state it sends and compares is the tool point's position p and velocity
  ṗ = J q̇ along the axes (J the tool's translational Jacobian, d × n);
* its force estimate is the damped pseudo-inverse of the per-joint momentum
  observers' (eqs. (5)-(7), unchanged):  Ŵ = J_w⁺ᵀ τ̂ with
  J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ (damped least squares, λ = ``arms.task_damping``), so
  away from a singularity Ŵ is the wrench at the tool whose torques J_wᵀ Ŵ the
  observers see, F̂ its force along the axes.  J_w is the wrench's Jacobian
  (``wrench_rows``): the axes' translational rows, and the rotational rows the arm
  moves when it has a joint for every row (OpenArm's seven for all six, the planar
  three-link arm's three for x, z and the turn about y), so a contact anywhere on the
  hand is its force and its moment about the tool, the force exact; an arm with fewer
  joints (the stylus's three, the planar two-link's two) estimates the force alone,
  exact for a force at the tool point;
* the law's impedance command along the axes, eqs. (22)-(28) written on the tool
  point's error, is the task force F = K (p_ref - p) + B (ṗ_ref - ṗ) + τ_ff, and
  the motors' torque is Jᵀ F (explicit: the motors hold no impedance), plus, for a
  redundant arm, a posture task τ₀ = K_p (q₀ - q) - B_p q̇ in the dynamically
  consistent null space:  τ = Jᵀ F + (I - Jᵀ J̄ᵀ) τ₀,  J̄ = M⁻¹ Jᵀ Λ,
  Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹ (Khatib's operational-space formulation);
* each axis's nominal mass is the diagonal of Λ at the start (or given) and its
  nominal damping the diagonal of J⁺ᵀ C J⁺ (C the joints' damping);
* the slave may hold its tool's orientation (``orientation_K``, ``orientation_B``, for
  an arm with joints for its position and its turns: OpenArm's seven), a moment
  M_o = K_o e_o - B_o ω about the tool (e_o the turn from the start orientation,
  ½ Σ_i r_i × r0_i of the tool frame's axes; ω = J_rot q̇) added as J_rotᵀ M_o, its
  posture then in the null space of the position and orientation rows together.  Left
  free, the orientation is part of the null space, and a posture task turns the hand
  about the tool point: a contact off the tool point (a finger pad 2 cm away) is then
  pressed by the posture too (1.2 N of OpenArm's 22.6 N on the table).

The master side stands for a virtual master in the slave's coordinates (the
scaling sits at the master's side of the packet): its tool y = o + α p (α =
``scale``, o the offset), its force F̃ = F / κ (κ = ``force_scale``), so the law it
runs, and the packet it sends, are the slave's units; its motors get κ F̃.  Then in
steady state y = p_s (the slave's displacement α times the master's) and the force
at the master's tool is κ times the slave's estimate.  Its nominal mass and damping
are those of the virtual arm, Λ / (α κ) and C_task / (α κ).  A clutch
(``clutch_times``) releases the master: its law's force is off and its packet holds
the last engaged target (y at release, at rest), so the slave holds; engaged again,
the offset is re-indexed to o = y_held - α p, so y goes on from where the slave was
told to be, and the law's force is blended in over ``ENGAGE_RAMP``.

The kinematics come from a callable ``(p, J, M)`` of the arm at the tick's start
(``plant.jointed.ArmPlant.tool_state``: J its 6 × n Jacobian, and the tool body's
orientation): pure numpy here, no MuJoCo.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ENGAGE_RAMP", "SINGULAR", "TaskParams", "TaskSide", "axes_index", "damped_pinv",
           "nominal_axes", "null_space_torque", "pair", "task_inertia", "wrench_rows"]

#: A tool Jacobian's least singular value (m/rad) below which the pose counts as near a
#: singularity (``TaskSide.sigma``; reported by the run's metrics).
SINGULAR = 0.02
#: The time (s) over which the master's law force is blended in after the clutch engages
#: (0 to 1, linearly): the master is moving then, and its law's damping alone, B ẏ, would
#: step the force (0.57 N on planar2_planar3 at 1.5 cm/s).
ENGAGE_RAMP = 0.1


def wrench_rows(J: np.ndarray, axes: Sequence[int]) -> np.ndarray:
    """The rows of a tool's 6 × n Jacobian (translation, rotation) that its wrench estimate
    uses: the task ``axes``, then every rotational row the arm moves (not zero), when the
    arm has at least as many joints as those rows; else the axes alone."""
    moved = [3 + i for i in range(3) if np.abs(J[3 + i]).max() > 1e-9]
    rows = [*axes, *moved]
    return np.array(rows if J.shape[1] >= len(rows) else list(axes), dtype=int)


def damped_pinv(J: np.ndarray, lam: float) -> np.ndarray:
    """J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ (n × d): the damped least squares inverse of ``J`` (d × n);
    λ = 0 is the Moore-Penrose inverse of a J of full row rank (``task_kernels.cho_solve``,
    the ticks' own solver)."""
    J, k = _floats(J), _kernels()
    X = np.empty_like(J)
    k.cho_solve(k.gram(J, float(lam)), J, X)
    return X.T.copy()


def task_inertia(J: np.ndarray, M: np.ndarray, lam: float = 0.0) -> np.ndarray:
    """Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹: the inertia the tool point feels along J's rows (kg)."""
    J, M = _floats(J), _floats(M)
    k = _kernels()
    Minv_Jt = np.empty((M.shape[0], J.shape[0]))
    k.cho_solve(M, _floats(J.T), Minv_Jt)
    d = J.shape[0]
    Lam = np.empty((d, d))
    k.cho_solve(J @ Minv_Jt + lam * lam * np.eye(d), np.eye(d), Lam)
    return Lam


def null_space_torque(J: np.ndarray, M: np.ndarray, tau0: np.ndarray, lam: float = 0.0
                      ) -> np.ndarray:
    """(I - Jᵀ J̄ᵀ) τ₀, J̄ = M⁻¹ Jᵀ Λ: the part of ``tau0`` that gives the tool point no
    acceleration (the dynamically consistent null space of J): ``task_kernels.tool_torque``
    with no force, the ticks' own arithmetic."""
    J, M, tau0 = _floats(J), _floats(M), _floats(tau0)
    d, n = J.shape
    tau = np.empty(n)
    R = np.eye(3)
    _kernels().tool_torque(J, np.zeros((6, n)), R, R, 0.0, 0.0, 1.0, 0.0, tau0, np.zeros(n),
                           np.zeros(n), M, lam, np.zeros(d), tau)
    return tau


def _floats(a: np.ndarray) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (the kernels' layout: one compiled version)."""
    return np.ascontiguousarray(a, dtype=np.float64)


def _kernels():
    """``mj_teleop.task_kernels``, imported on first use (numba loads with it)."""
    from mj_teleop import task_kernels

    return task_kernels


def nominal_axes(J: np.ndarray, M: np.ndarray, c: np.ndarray, lam: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Each axis's nominal mass and damping at a pose: the diagonals of Λ (J M⁻¹ Jᵀ's
    inverse, damped) and of J⁺ᵀ diag(c) J⁺ (the joints' viscous damping ``c`` seen at
    the tool)."""
    Jp = damped_pinv(J, lam)
    return (np.diag(task_inertia(J, M, lam)).copy(),
            np.einsum("ia,i,ia->a", Jp, c, Jp))


@dataclass(frozen=True)
class TaskParams:
    """One side's task-space coupling: ``axes`` (indices into x, y, z), the damped
    least squares λ (m), the posture task's gains (N·m/rad, N·m·s/rad; 0: none) and start
    ``q0`` (rad, the arm's coordinates), the orientation hold's (N·m/rad, N·m·s/rad; 0:
    the orientation free); the master's ``scale`` α, ``force_scale`` κ,
    ``offset`` (m, along the axes; None: as the arms start) and ``clutch_times`` (s,
    release, engage, ...), the control tick ``dt`` (s)."""

    axes: tuple[int, ...]
    damping: float
    posture_K: float
    posture_B: float
    q0: tuple[float, ...]
    dt: float
    orientation_K: float = 0.0
    orientation_B: float = 0.0
    scale: float = 1.0
    force_scale: float = 1.0
    offset: tuple[float, ...] | None = None
    clutch_times: tuple[float, ...] = ()


class TaskSide:
    """One side's law in task space (the module's docstring): ``law`` a law over arrays
    whose entries are the axes, ``kinematics()`` the tool's ``(p, J, M, R)`` now (world
    position (3,), Jacobian (6, n): translation then rotation, inertia (n, n); the arm's
    coordinates; the orientation (3, 3)), ``master``: the virtual master (scale, force
    scale, offset, clutch).

    After each ``command`` it holds the tick's task-space numbers (the run logs them):
    ``p``, ``pd`` (the tool along the axes, m, m/s), ``f_hat`` (the estimate at the tool,
    N), ``force`` (the law's force at the tool, N, as applied), ``sigma`` (J's least
    singular value, m/rad), ``engaged``.
    """

    joint_arrays = True  # a law over arrays (controllers.base), of joints outside

    def __init__(self, law, kinematics: Callable[[], tuple], params: TaskParams,
                 master: bool, p_start: np.ndarray | None = None):
        self.law, self.kinematics, self.params, self.master = law, kinematics, params, master
        self.Packet = law.Packet
        self.axes = np.asarray(params.axes, dtype=int)
        d = len(self.axes)
        self.alpha = params.scale if master else 1.0
        self.kappa = params.force_scale if master else 1.0
        self._q0 = np.asarray(params.q0, dtype=float)
        self._J6, self._R = (_floats(a) for a in kinematics()[1::2])
        self._rows = wrench_rows(self._J6, self.axes)
        n = self._J6.shape[1]
        self._J, self._Jp = np.empty((d, n)), np.empty((n, len(self._rows)))
        self.p, self.pd, self.f_hat = np.empty(d), np.empty(d), np.empty(d)
        self._read(np.zeros(n), np.zeros(n))
        p = self.p.copy()
        self._R0 = self._R.copy()  # the orientation held (orientation_K)
        offset = (np.asarray(params.offset, dtype=float) if params.offset is not None
                  else (np.zeros(d) if p_start is None else p_start - self.alpha * p))
        self.offset = offset if master else np.zeros(d)
        self._times = tuple(params.clutch_times) if master else ()
        self._k = 0  # the ticks commanded so far (the clutch's clock)
        self.engaged = True
        self._engaged_at = -1.0  # when the clutch last engaged (s; < 0: at the start)
        self._held: np.ndarray | None = None  # the target sent while released
        self.pd[:], self.f_hat[:] = 0.0, 0.0
        self.force = np.zeros(d)
        self._zero_n = np.zeros(n)
        self._F_law = np.zeros(d)

    @property
    def s(self) -> np.ndarray:
        """The law's logged internal variable, one an axis."""
        return self.law.s

    def _read(self, v: np.ndarray, f_hat: np.ndarray) -> None:
        """The kinematics now (``task_kernels.tool_read``): new arrays ``p``, ``pd``,
        ``f_hat`` (the logged ones are kept), J, J_w⁺ and σ_min at the joints' velocity
        ``v`` and estimate ``f_hat``."""
        p6, J6, M, R = self.kinematics()
        self._J6, self._M, self._R = _floats(J6), _floats(M), _floats(R)
        d = len(self.axes)
        self.p, self.pd, self.f_hat = np.empty(d), np.empty(d), np.empty(d)
        self.sigma = float(_kernels().tool_read(
            self._J6, _floats(p6), self.axes, self._rows, float(self.params.damping),
            _floats(v), _floats(f_hat), self.p, self._J, self._Jp, self.pd, self.f_hat))

    def _state(self, x: np.ndarray, v: np.ndarray, f_hat: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tool along the axes now, in packet coordinates (the virtual master's on the
        master: o + α p, α ṗ), and the joints' estimate at the tool, Ŵ = J_w⁺ᵀ τ̂, its
        force along the axes (N) in packet units (/ κ); J, J⁺ refreshed."""
        self._read(v, f_hat)
        return (self.offset + self.alpha * self.p, self.alpha * self.pd,
                self.f_hat / self.kappa)

    def initial_packet(self, x: np.ndarray, v: np.ndarray) -> tuple:
        """The law's initial packet at the tool's start."""
        y, yd, _ = self._state(x, v, np.zeros(np.shape(x)))
        return self.law.initial_packet(y, yd)

    def send(self, x: np.ndarray, v: np.ndarray, f_hat: np.ndarray) -> tuple:
        """The law's packet of the tool (held at the last target while released)."""
        self._clutch(v, f_hat)
        y, yd, f = self._state(x, v, f_hat)
        if not self.engaged:
            return self.law.send(self._held, np.zeros_like(yd), np.zeros_like(f))
        return self.law.send(y, yd, f)

    def _clutch(self, v: np.ndarray, f_hat: np.ndarray) -> None:
        """The clutch at this tick (the master's): released at odd entries of the times,
        engaged at even ones; on engaging the offset is re-indexed (the tool now read at
        ``v``, ``f_hat``: ``_state`` reads it again)."""
        if not self._times:
            return
        t = self._k * self.params.dt
        engaged = sum(1 for s in self._times if s <= t + 1e-12) % 2 == 0
        if engaged != self.engaged:
            self._read(v, f_hat)
            if not engaged:  # released: hold where the slave was told to be
                self._held = self.offset + self.alpha * self.p
            else:  # engaged: y continues from the held target
                self.offset = self._held - self.alpha * self.p
                self._engaged_at = t
            self.engaged = engaged

    def command(self, x: np.ndarray, v: np.ndarray, received: tuple, f_hat: np.ndarray,
                hold: bool = False) -> tuple:
        """``(0, 0, 0, 0, τ)``: the law's command along the axes as the task force
        F = K (p_ref - y) + B (ṗ_ref - ẏ) + τ_ff, the torque Jᵀ (κ F) + the null-space
        posture; no impedance in the motors.  ``hold`` (a served side whose peer fell
        silent, ``serve``): the damping alone, F = -B ẏ, as the joint-space hold keeps
        its damping and drops its stiffness and feedforward."""
        self._k += 1
        y, yd = self.offset + self.alpha * self.p, self.alpha * self.pd
        f = self.f_hat / self.kappa
        K, B, xr, vr, ff = self.law.command(y, yd, received, f)
        F = -B * yd if hold else K * (xr - y) + B * (vr - yd) + ff
        if not self.engaged:
            F = np.zeros_like(F)
        elif self._engaged_at >= 0.0:  # just engaged: blended in
            blend = ((self._k - 1) * self.params.dt - self._engaged_at) / ENGAGE_RAMP
            if blend < 1.0:
                F = max(blend, 0.0) * F
        self._F_law = F
        self.force = self.kappa * F
        z = self._zero_n
        return (z, z, z, z, self._torque(x, v, self.force))

    def _torque(self, x: np.ndarray, v: np.ndarray, force: np.ndarray) -> np.ndarray:
        """The joints' torque of the force ``force`` at the tool (N, as applied) at the
        kinematics read last: Jᵀ force, the orientation hold's moment and the posture in
        the null space (the module's docstring)."""
        prm = self.params
        tau = np.empty(self._J.shape[1])
        _kernels().tool_torque(
            self._J, self._J6, self._R, self._R0, float(prm.orientation_K),
            float(prm.orientation_B), float(prm.posture_K), float(prm.posture_B), self._q0,
            _floats(x), _floats(v), self._M, float(prm.damping), _floats(force), tau)
        return tau

    def linearised(self, x: np.ndarray, force: np.ndarray, f_hat: np.ndarray,
                   pose: Callable[[np.ndarray], None], h: float = 1e-6
                   ) -> tuple[np.ndarray, ...]:
        """The side's task layer linearised about the arm at rest at ``x`` with the force
        ``force`` at the tool held (N, as applied) and the joints' estimate ``f_hat``:
        ``(S, T, K, B, W, W_q)`` of ``analysis.jointed.TaskMaps`` (the law's coordinates
        α J, the torque per law force κ Jᵀ, -∂τ/∂q at the force held and -∂τ/∂q̇, the
        estimate's rows J_w⁺ᵀ / κ and its change with q), the q-derivatives by central
        differences of step ``h`` (rad).  ``pose(q)`` puts the arm at rest at q, so that
        ``kinematics()`` reads there; it is left at ``x``."""
        x = np.asarray(x, dtype=float)
        n, d = x.size, len(self.axes)

        def at(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            pose(q)
            self._read(np.zeros(n), f_hat)
            return self._torque(q, np.zeros(n), force), self.f_hat

        K, W_q = np.empty((n, n)), np.empty((d, n))
        for j in range(n):
            plus, minus = x.copy(), x.copy()
            plus[j] += h
            minus[j] -= h
            (tp, fp), (tm, fm) = at(plus), at(minus)
            K[:, j] = -(tp - tm) / (2 * h)
            W_q[:, j] = (fp - fm) / (2 * h) / self.kappa
        rest, _ = at(x)
        B = np.column_stack([rest - self._torque(x, e, force) for e in np.eye(n)])
        return (self.alpha * self._J, self.kappa * self._J.T, K, B,
                self._Jp.T[:d] / self.kappa, W_q)

    def update(self, v_new: np.ndarray, u_applied: np.ndarray, f_hat: np.ndarray) -> None:
        """The law's update along the axes: the tool's new velocity (J at the tick's
        start), the force it applied and the estimate it used (frozen while released)."""
        if not self.engaged:
            return
        pd = np.empty(len(self.axes))
        _kernels().matvec(self._J, _floats(v_new), pd)
        self.law.update(self.alpha * pd, self._F_law, self.f_hat / self.kappa)


def axes_index(axes: str) -> tuple[int, ...]:
    """``arms.task_axes`` ("xyz", "xz", ...) as indices into a world vector."""
    return tuple("xyz".index(a) for a in axes)


def pair(laws: Sequence, kinematics: Sequence[Callable[[], tuple]],
         params: Sequence[TaskParams]) -> tuple[TaskSide, TaskSide]:
    """The (master, slave) ``TaskSide`` pair of a law pair over the axes: the master's offset
    (when not given) puts its virtual tool where the slave's starts."""
    slave = TaskSide(laws[1], kinematics[1], params[1], master=False)
    master = TaskSide(laws[0], kinematics[0], params[0], master=True,
                      p_start=slave.p.copy())
    return master, slave
