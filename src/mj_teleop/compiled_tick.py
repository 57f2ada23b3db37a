"""The stacked tick's arithmetic, compiled (numba): ``simulate_jointed``'s fast path.

``run_jointed`` is the reference loop of arms with many joints: numpy arrays, one
law object a side, ``ArmPlant``'s methods.  Its per-tick cost is some fifty small
array operations, each a microsecond or two, three to six times MuJoCo's own step on
these arms.  The functions here do that arithmetic on both arms stacked ([master;
slave], 2n) in four or five compiled calls a tick, each writing into arrays the loop owns,
for every shipped law: each stacked entry's law is a column of ``lp`` (its numbers,
``LP``) and of ``ls`` (its state, ``LS``), read off the scalar laws' own objects by
the loop (``simulate_jointed``), so joint i runs its kind's scalar law expression by
expression: smc (eqs. (22)/(26), (25)/(27)), pd, four_channel, wave (filter, local
PD, observer force) or tdpa over any of them:

* ``tick_state``: eq. (1)-(2)'s x, ẋ, the inertia and bias torques from MuJoCo's
  arrays after ``mj_step1``, the ports' work over the tick before, and the bounds;
* ``tick_command``: each law's impedance command toward the received packet (its
  ``command``), the gains that changed into the motors' biases, the motors' ctrl and
  the operator's joint torques Jᵀ f at the master's tip (or its hand's ctrl in joint
  space, ``arms.push_joints``); the loop calls the two as one, ``tick_begin``;
* ``tick_contact`` (``wall_contact``): the plate's contact torque on the slave, Jᵀ f
  over its contact rows, and its force in the world (``ArmPlant._wall_contact``'s
  dense case), the contacts read where mjData keeps them (``plant.layout``);
* ``tick_substep``: a sub-step's applied torques and contact, summed for their means;
* ``tick_advance``: the plate's contact over a single step (``tick_contact``), the
  torque the motors applied (``ArmPlant.finish_stacked``), and the hand's in joint
  space, the momentum observers (``observer.MomentumObserver``), each
  law's ``update`` (smc's discrete (25)/(27), a wave's sent wave, tdpa's energies), the
  bounds, and the kept row.

In task space (``arms.coupling = "task"``, ``controllers.task``) the arms keep their own
joint counts (n_m, n: the stacked joints are n_m + n) and the laws' entries are the task
axes, d a side: ``tick_begin`` reads both tools after ``tick_state`` (``_task_read``: the
damped J_w⁺, the estimate at the tool, the clutch, the packets), each axis's law
commands a force at the tool whose joint torque the motors apply (``_task_command``),
and ``tick_advance`` moves the laws on the tools' new velocity (``_task_update``); the
tools' linear algebra is ``task_kernels``', which ``TaskSide`` calls too.

Each takes one table of every array's address and shape (``Arrays``) and reads its
arrays by name from it, instead of forty-odd arrays as arguments: a compiled call from
Python costs about 0.06 µs an array argument, and the four had taken some 150, so
planar2's tick fell from 18.4 to 11.0 µs and OpenArm's from 32.8 to 25.0
(``scripts/bench_jointed.py``).

Each expression is the reference's, in its order: products rounded one by one, sums
left to right as ``mj_teleop.sums`` defines them, no fused multiply-add (numba does
not contract without ``fastmath``), so a run gives the reference's arrays bit for bit
(``tests/test_jointed.py``).  Pure arithmetic on arrays: no MuJoCo, no I/O; numba
caches the compiled code beside this file (``cache=True``), or in its user cache
when that folder is read-only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from mj_teleop.task_kernels import matvec, tool_read, tool_torque

__all__ = ["ARRAYS", "FIELDS", "KINDS", "LP", "LS", "ROW_NAMES", "SCALARS", "TASK_ROW",
           "TASK_ROWS", "Arrays", "row_layout",
           "tick_advance", "tick_begin", "tick_command", "tick_contact", "tick_state",
           "tick_substep", "wall_contact"]

#: The packet's fields, rows of the history ring: every kind's x, v, f_hat, then a
#: wave's ``w`` and tdpa's ``e_in`` (0 for a kind that has not that field).
FIELDS = ("x", "v", "f_hat", "w", "e_in")
#: The laws, by code (row ``kind`` of ``lp``); tdpa wraps one of them (row ``tdpa``).
KINDS = ("smc", "pd", "four_channel", "wave")
_SMC, _PD, _FOUR, _WAVE = 0, 1, 2, 3
#: A wave side's code (row ``w_mode``): ``WaveSide``, ``WaveObserverSide``,
#: ``WavePDSide``, ``WaveObserverPDSide``; tdpa's (row ``tdpa``): none, predict, bound.
_DAMPER, _DAMPER_OBS, _WPD, _WPD_OBS = 0, 1, 2, 3
_PREDICT, _BOUND = 1, 2
#: Each entry's numbers (rows of ``lp``): the kind, K, B and dt of every law; smc's
#: -side θ, K_sw, φ, side (1 - θ), m̂, ĉ; four_channel's c_pos, k_local, k_remote; a
#: wave's code, a (the filter), √(2/b), √(2b), b, 1/√(2b); tdpa's mode and max_damping.
LP = ("kind", "K", "B", "dt", "ff_theta", "K_sw", "phi", "s_theta", "m_nom", "c_nom",
      "c_pos", "k_local", "k_remote", "w_mode", "a", "k_ref", "k_out", "b", "k_f",
      "tdpa", "b_max")
#: Each entry's state (rows of ``ls``): the law's s (smc's sliding variable, a wave
#: port's x_d), smc's z and tau_ff, a wave's w_in, w_out, started and ẋ_d, tdpa's
#: e_in, e_out, s (its added damping) and shed torque; ``s_log`` the s the tick logs
#: (the scalar law's ``s`` where the tick starts).
LS = ("s", "z", "tau", "w_in", "w_out", "started", "v_d", "e_in", "e_out", "td_s",
      "shed", "s_log")
(_KIND, _K, _B, _DT, _FF_THETA, _K_SW, _PHI, _S_THETA, _M_NOM, _C_NOM, _C_POS, _K_LOCAL,
 _K_REMOTE, _W_MODE, _A, _K_REF, _K_OUT, _BW, _K_F, _TDPA, _B_MAX) = range(len(LP))
(_S, _Z, _TAU, _W_IN, _W_OUT, _STARTED, _V_D, _E_IN, _E_OUT, _TD_S, _SHED,
 _S_LOG) = range(len(LS))

#: The kept row's pieces, in order: x, v, u, f_hat, h stacked [master; slave] (n_m + n
#: joints), s [master; slave] (a side's law entries each: its joints, or the task axes);
#: the received packets' fields per side (its law entries); f_h (n_m), f_e (n); the tip
#: forces (3); and the tips (3); in task space then ``TASK_ROW``.
ROW_NAMES = ("x", "v", "x_m_T", "x_s_T", "v_m_T", "v_s_T", "f_h_hat_T", "f_e_hat_T",
             "u", "f_h", "f_e", "f_hat", "s", "h", "f_tip_h", "f_tip_e", "tip_m", "tip_s")
#: The task-space pieces (``_write_task_row``): the tools, the master's virtual tool, their
#: velocities, the estimates and the forces (d each); σ_min of each side, the clutch (1).
TASK_ROW = ("p_m", "p_s", "y_m", "pd_m", "pd_s", "F_h_hat", "F_e_hat", "F_m", "F_s",
            "sigma_m", "sigma_s", "engaged")
_JOINTS = ("x", "v", "u", "f_hat", "h")
_PACKET = ("x_m_T", "x_s_T", "v_m_T", "v_s_T", "f_h_hat_T", "f_e_hat_T")


def row_layout(n_m: int, n: int, d: int = 0) -> list[tuple[str, int, int]]:
    """The kept row's pieces of arms with ``n_m`` and ``n`` joints (``d`` task axes; 0: joint
    space): ``(name, width, the master's share)`` each, in order (the share 0 for a piece
    of one side)."""
    e = d or n  # a side's law entries
    width = {"f_h": n_m, "f_e": n, "s": 2 * e, **dict.fromkeys(_JOINTS, n_m + n),
             **dict.fromkeys(_PACKET, e), **dict.fromkeys(TASK_ROW, d),
             **dict.fromkeys(("sigma_m", "sigma_s", "engaged"), 1)}
    share = {"s": e, **dict.fromkeys(_JOINTS, n_m)}
    names = ROW_NAMES + (TASK_ROW if d else ())
    return [(name, width.get(name, 3), share.get(name, 0)) for name in names]


@njit(cache=True)
def tick_state(t, k):
    """After ``mj_step1``: x, v, h (2n, the master's in its coordinates), each arm's
    inertia M_m, M_s (n, n) from the full matrix, the plate's displacement (returned
    in ``work[1]``), and ``work[0]`` += u · (x - x_p) (u, x_p the tick before's, then
    x_p = x); the packets of tick ``k``, ``FIELDS`` of both sides (a wave's w_out and
    tdpa's e_in from ``ls``), into row ``k % len(hist)`` of ``hist``.  Returns 0, or 1
    when an x or v is non-finite or past its bound."""
    # the arrays and numbers of table t (``Arrays``)
    sc, qpos, qvel = _f1(t, _SCALARS), _f1(t, _QPOS), _f1(t, _QVEL)
    qfrc_bias, M_full, q2 = _f1(t, _QFRC_BIAS), _f2(t, _M_FULL), _i1(t, _Q2)
    d2, dm, ds, S2 = _i1(t, _D2), _i1(t, _DM), _i1(t, _DS), _f1(t, _S2A)
    signs, wall_q, x, v = _f1(t, _SIGNS), int(sc[_WALL_Q]), _f1(t, _XA), _f1(t, _VA)
    h, M_m, M_s, x_p = _f1(t, _HA), _f2(t, _M_MA), _f2(t, _M_SA), _f1(t, _X_P)
    u, work, f_hat, ls = _f1(t, _UA), _f1(t, _WORK), _f1(t, _F_HAT), _f2(t, _LSA)
    hist, x_lim, v_lim, n2 = _f3(t, _HIST), sc[_X_LIM], sc[_V_LIM], x.size
    for i in range(n2):
        x[i] = S2[i] * qpos[q2[i]]
        v[i] = S2[i] * qvel[d2[i]]
        h[i] = S2[i] * qfrc_bias[d2[i]]
    for i in range(dm.size):
        for j in range(dm.size):
            M_m[i, j] = (signs[i] * signs[j]) * M_full[dm[i], dm[j]]
    for i in range(ds.size):
        for j in range(ds.size):
            M_s[i, j] = M_full[ds[i], ds[j]]
    s = u[0] * (x[0] - x_p[0])
    for i in range(1, n2):
        s = s + u[i] * (x[i] - x_p[i])
    work[0] = work[0] + s
    work[1] = qpos[wall_q]
    for i in range(n2):
        x_p[i] = x[i]
    if sc[_TASK] == 0.0:  # in task space the packets are the tools' (_task_read)
        _put_packets(hist, k, x, v, f_hat, ls)
    for i in range(n2):
        if not abs(x[i]) < x_lim:
            return 1
    for i in range(n2):
        if not abs(v[i]) < v_lim:
            return 1
    return 0


@njit(cache=True)
def _put_packets(hist, k, x, v, f_hat, ls):
    """The packets of tick ``k``, ``FIELDS`` of every law entry (x, v, f_hat as given, a
    wave's w_out and tdpa's e_in from ``ls``), into row ``k % len(hist)`` of ``hist``."""
    at = k % hist.shape[0]
    for i in range(hist.shape[2]):
        hist[at, 0, i] = x[i]
        hist[at, 1, i] = v[i]
        hist[at, 2, i] = f_hat[i]
        hist[at, 3, i] = ls[_W_OUT, i]
        hist[at, 4, i] = ls[_E_IN, i]


@njit(cache=True)
def _slot(i, hist):
    """The row of ``hist`` holding the packet sent at tick ``i`` (-1: the initial one)."""
    return i % hist.shape[0] if i >= 0 else -1


@njit(cache=True)
def _clip_unit(q):
    """``np.minimum(np.maximum(q, -1.0), 1.0)``, NaN kept."""
    if q != q:
        return q
    if q < -1.0:
        return -1.0
    if q > 1.0:
        return 1.0
    return q


@njit(cache=True)
def _law_command(i, lp, ls, x_i, src, f_hat_i):
    """Entry ``i``'s law's ``command`` (its kind's scalar law, expression by expression):
    ``(K, B, x_ref, v_ref, tau_ff)`` from the received fields ``src`` (``FIELDS``)."""
    kind = lp[_KIND, i]
    if kind == _SMC:  # eq. (22)/(26): tau_ff = -side θ f̂ - K_sw sat(s/φ)
        tau = lp[_FF_THETA, i] * f_hat_i - lp[_K_SW, i] * _clip_unit(ls[_S, i] / lp[_PHI, i])
        ls[_TAU, i] = tau
        return lp[_K, i], lp[_B, i], src[0], src[1], tau
    if kind == _PD:
        return lp[_K, i], lp[_B, i], src[0], src[1], 0.0
    if kind == _FOUR:  # Lawrence's four channels: C x^T, C ẋ^T, ±C f̂ ∓ C f̂^T
        c = lp[_C_POS, i]
        return (lp[_K, i], lp[_B, i], c * src[0], c * src[1],
                lp[_K_LOCAL, i] * f_hat_i + lp[_K_REMOTE, i] * src[2])
    # a wave (Niemeyer & Slotine): the arriving wave low-passed, y = a y' + (1 - a) w
    mode = lp[_W_MODE, i]
    if mode >= _WPD and ls[_STARTED, i] == 0.0:  # a local PD's x_d starts at x
        ls[_S, i] = x_i
        ls[_STARTED, i] = 1.0
    a = lp[_A, i]
    w = a * ls[_W_IN, i] + (1.0 - a) * src[3]
    ls[_W_IN, i] = w
    if mode == _WPD_OBS:  # ẋ_sd = (√(2b) w - F̂_e)/b, sent (b ẋ_sd - F̂_e)/√(2b)
        v_d = (lp[_K_OUT, i] * w - f_hat_i) / lp[_BW, i]
        ls[_V_D, i] = v_d
        ls[_W_OUT, i] = (lp[_BW, i] * v_d - f_hat_i) / lp[_K_OUT, i]
        return lp[_K, i], lp[_B, i], ls[_S, i], v_d, 0.0
    # the damper b toward √(2/b) w (K = 0, x_ref = 0), or the PD in series with b toward x_d
    x_ref = ls[_S, i] if mode == _WPD else 0.0
    return lp[_K, i], lp[_B, i], x_ref, lp[_K_REF, i] * w, 0.0


@njit(cache=True)
def _tdpa_command(i, lp, ls, x_i, v_i, src, K, B, x_ref, v_ref, tau_ff):
    """``TDPASide.command`` around the base's command ``(K, B, x_ref, v_ref, tau_ff)``:
    the passivity observer W = E_in,remote^T - E_out and the damping that keeps the
    step's output within it (Ryu et al. 2010; ``controllers.tdpa``)."""
    a = K * (x_ref - x_i) + B * v_ref + tau_ff
    w = src[4] - ls[_E_OUT, i]
    dt = lp[_DT, i]
    b_max = lp[_B_MAX, i]
    cap = B if B > b_max else b_max  # max(b_max, B)
    b_tot, g = B, 1.0
    if lp[_TDPA, i] == _BOUND:
        aa = a * a * dt
        if w <= 0.0:
            g = 0.0
        elif aa > 4.0 * B * w:
            q = aa / (4.0 * w)
            b_tot = cap if cap < q else q  # min(q, cap)
            if aa > 4.0 * b_tot * w:
                g = math.sqrt(4.0 * b_tot * w / aa)
    else:
        vv = v_i * v_i * dt
        if (a - B * v_i) * v_i * dt > w and vv > 0.0:
            q = (a * v_i * dt - w) / vv
            b_tot = cap if cap < q else q
    ls[_TD_S, i] = b_tot - B
    if b_tot == B and g == 1.0:
        ls[_SHED, i] = 0.0
        return K, B, x_ref, v_ref, tau_ff
    ls[_SHED, i] = (1.0 - g) * a
    return g * K, b_tot, x_ref, 0.0, g * (tau_ff + B * v_ref)


@njit(cache=True)
def _law_commands(i_rm, i_rs, hist, init, f_hat, x, v, lp, ls, h, compensate, ctrl, Kc, Bc,
                  computed, law, task):
    """``tick_command``'s laws: each entry's impedance command toward its received packet
    (``_law_command``, tdpa's over it), its K, B into ``Kc``, ``Bc`` and its ctrl
    K x_ref + B v_ref + tau_ff (+ h), or with ``computed`` that torque, K and B into
    ``law`` (``_computed_torque`` makes the ctrl).  ``task``: the entries are the task
    axes (x, v, f_hat the tools', ``_task_read``'s) and ``ctrl`` gets each one's task
    force K (x_ref - x) + B (v_ref - v) + tau_ff (``TaskSide.command``)."""
    n2 = ls.shape[1]
    nj = n2 // 2
    i_rm, i_rs = _slot(i_rm, hist), _slot(i_rs, hist)
    for i in range(n2):
        # the master (i < n) holds the slave's packet, the slave the master's
        if i < nj:
            src = hist[i_rs, :, nj + i] if i_rs >= 0 else init[:, nj + i]
        else:
            src = hist[i_rm, :, i - nj] if i_rm >= 0 else init[:, i - nj]
        ls[_S_LOG, i] = ls[_TD_S, i] if lp[_TDPA, i] > 0 else ls[_S, i]
        K, B, x_ref, v_ref, tau = _law_command(i, lp, ls, x[i], src, f_hat[i])
        if lp[_TDPA, i] > 0:
            K, B, x_ref, v_ref, tau = _tdpa_command(i, lp, ls, x[i], v[i], src, K, B,
                                                    x_ref, v_ref, tau)
        if task:
            ctrl[i] = K * (x_ref - x[i]) + B * (v_ref - v[i]) + tau
            continue
        Kc[i], Bc[i] = K, B
        if computed:
            law[0, i], law[1, i], law[2, i] = K * x_ref + B * v_ref + tau, K, B
        else:
            g = h[i] if compensate else 0.0
            ctrl[i] = K * x_ref + B * v_ref + tau + g


@njit(cache=True)
def _computed_torque(law, x, v, M_m, M_s, nominal, h, compensate, ctrl, Kc, Bc):
    """Each side's computed-torque command (``controllers.computed_torque.motor_command``,
    expression by expression, its products P c and P (K q + W q̇) summed left to right as
    ``sums.matvec``): ctrl = P c - (P e - p e) (+ h), e = K q + W q̇, W = B + ĉ,
    P = M M̂⁻¹ and p its diagonal, c the law's torque (``law[0]``, its K and B
    ``law[1]``, ``law[2]``); ``Kc``, ``Bc`` become the biases' p K and p W - ĉ."""
    nj = x.size // 2
    P = np.empty((nj, nj))
    e = np.empty(nj)
    for side in range(2):
        lo = side * nj
        M = M_m if side == 0 else M_s
        for i in range(nj):
            for j in range(nj):
                P[i, j] = M[i, j] / nominal[0, lo + j]
        for j in range(nj):
            e[j] = law[1, lo + j] * x[lo + j] + (law[2, lo + j] + nominal[1, lo + j]) * v[lo + j]
        for i in range(nj):
            pc = P[i, 0] * law[0, lo]
            pe = P[i, 0] * e[0]
            for j in range(1, nj):
                pc = pc + P[i, j] * law[0, lo + j]
                pe = pe + P[i, j] * e[j]
            g = h[lo + i] if compensate else 0.0
            ctrl[lo + i] = pc - (pe - P[i, i] * e[i]) + g
            Kc[lo + i] = P[i, i] * law[1, lo + i]
            Bc[lo + i] = P[i, i] * (law[2, lo + i] + nominal[1, lo + i]) - nominal[1, lo + i]


@njit(cache=True)
def _set_impedance(Kc, Bc, gains, bias, b2, act2, nm):
    """``run_jointed``'s ``ArmPlant.set_impedance`` of a side whose K or B differ from
    ``gains`` (those in its motors' biases now): -K, -B into ``bias``, -B into ``b2``;
    the master's joints the first ``nm``."""
    for side in range(2):
        lo, hi = (0, nm) if side == 0 else (nm, Kc.size)
        changed = False
        for i in range(lo, hi):
            if Kc[i] != gains[0, i] or Bc[i] != gains[1, i]:
                changed = True
        for i in range(lo, hi):
            gains[0, i] = Kc[i]
            gains[1, i] = Bc[i]
            if changed:
                bias[act2[i], 1] = -Kc[i]
                bias[act2[i], 2] = -Bc[i]
                b2[i] = bias[act2[i], 2]


@njit(cache=True)
def _torques(torqued, tau_h, env, tau_e, dm, ds, signs, d_applied, joint_hand, act_h, d_ctrl,
             f_h, f_tip_h):
    """``tick_command``'s identification inputs: with ``env`` -``tau_e`` on the slave's joints
    ``ds``; with ``torqued`` the operator replaced by ``tau_h`` on the master's joints
    (f_h, or left to ``tick_advance`` with a hand in joint space, whose ctrl is then 0), no
    force at the tip.  Returns ``torqued`` (the operator is done)."""
    if env:
        for j in range(tau_e.size):
            d_applied[ds[j]] = -tau_e[j]
    if not torqued:
        return False
    for j in range(tau_h.size):
        d_applied[dm[j]] = signs[j] * tau_h[j]
    if joint_hand:
        d_ctrl[act_h] = 0.0
    else:
        for j in range(tau_h.size):
            f_h[j] = tau_h[j]
    for a in range(3):
        f_tip_h[a] = 0.0
    return True


@njit(cache=True)
def tick_command(t, k, i_rm, i_rs):
    """The motors' ctrl toward the received packets (index ``i_rm`` of the master's
    history for the slave, ``i_rs`` of the slave's for the master; -1: the initial
    packet): each entry's law's impedance command (``_law_command``), a side's K, B
    into its motors' biases (``bias``, MuJoCo's ``actuator_biasprm``, and ``b2``, as
    ``ArmPlant.set_impedance``) when they differ from ``gains`` (those now there),
    ctrl = K x_ref + B v_ref + tau_ff (+ h); the operator's force ``force_k`` along
    ``push`` (``impedance``: (K_h (force_k - (p - p0)·push) - B_h (J q̇)·push) push at
    the tip p, ``ArmPlant.hand_force``) and its joint torques (``jac`` the master tip's
    Jacobian, ``qvel`` MuJoCo's); written into ``d_ctrl``, ``d_applied`` and ``ctrl``,
    ``f_h``, ``f_tip_h``, ``tips`` (the tips now).  ``joint_hand``: the operator is the
    hand actuator ``act_h`` in joint space, ``force_k`` its ctrl (``finish_stacked``'s
    ``c_h``), ``f_tip_h`` zeros, ``f_h`` left to ``tick_advance``.  ``torqued``, ``env``:
    ``run_jointed``'s ``hand_torque`` row ``tau_h`` in place of the operator, its
    ``env_torque`` row ``tau_e`` (``_torques``).  ``computed`` (``arms.computed_torque``):
    each side's ctrl and biases are ``controllers.computed_torque.motor_command``'s
    (``_computed_torque``, ``nominal`` the stacked m̂, ĉ), the law's torque, K and B kept
    in ``law`` for ``tick_advance``.  Returns 0, or 2 when a ctrl is non-finite or past
    ``ctrl_limit``."""
    # Long: the table's arrays by name (``Arrays``), then the tick's arithmetic.
    sc = _f1(t, _SCALARS)
    torqued, env = sc[_TORQUED] != 0.0, sc[_ENV] != 0.0
    tau_h = _f2(t, _TAU_H)[k if torqued else 0]
    tau_e = _f2(t, _TAU_E)[k if env else 0]
    force_k, hist, init = _f1(t, _FORCE)[k], _f3(t, _HIST), _f2(t, _INIT)
    f_hat, x, v, lp = _f1(t, _F_HAT), _f1(t, _XA), _f1(t, _VA), _f2(t, _LPA)
    ls, gains, bias, b2 = _f2(t, _LSA), _f2(t, _GAINS), _f2(t, _BIAS), _f1(t, _B2)
    h, compensate, ctrl = _f1(t, _HA), sc[_COMPENSATE] != 0.0, _f1(t, _CTRL)
    ctrl_limit, jac, dm, push = sc[_CTRL_LIMIT], _f2(t, _JAC), _i1(t, _DM), _f1(t, _PUSH)
    signs, S2, act2, d_ctrl = _f1(t, _SIGNS), _f1(t, _S2A), _i1(t, _ACT2), _f1(t, _D_CTRL)
    d_applied, f_h, f_tip_h = _f1(t, _D_APPLIED), _f1(t, _F_H), _f1(t, _F_TIP_H)
    tip_m, tip_s, tips = _f1(t, _TIP_M), _f1(t, _TIP_S), _f1(t, _TIPS)
    impedance, K_h, B_h, p0 = sc[_IMPEDANCE] != 0.0, sc[_K_H], sc[_B_H], _f1(t, _P0)
    qvel, joint_hand, act_h = _f1(t, _QVEL), sc[_JOINT_HAND] != 0.0, int(sc[_ACT_H])
    ds, computed, M_m, M_s = _i1(t, _DS), sc[_COMPUTED] != 0.0, _f2(t, _M_MA), _f2(t, _M_SA)
    nominal, law, n2 = _f2(t, _NOMINAL), _f2(t, _LAW), ctrl.size
    nj, Kc, Bc = dm.size, np.empty(n2), np.empty(n2)
    if sc[_TASK] != 0.0:  # the laws on the task axes, the motors' torque Jᵀ F + ...
        _task_command(t, k, i_rm, i_rs)
        Kc[:] = 0.0  # the motors hold no impedance (TaskSide.command)
        Bc[:] = 0.0
    else:
        _law_commands(i_rm, i_rs, hist, init, f_hat, x, v, lp, ls, h, compensate, ctrl, Kc,
                      Bc, computed, law, False)
    if computed:
        _computed_torque(law, x, v, M_m, M_s, nominal, h, compensate, ctrl, Kc, Bc)
    _set_impedance(Kc, Bc, gains, bias, b2, act2, nj)
    for i in range(n2):
        if not (-ctrl_limit < ctrl[i] < ctrl_limit):
            return 2
    for i in range(n2):
        d_ctrl[act2[i]] = S2[i] * ctrl[i]
    for a in range(3):  # the tips now
        tips[a] = tip_m[a]
        tips[3 + a] = tip_s[a]
    if (env or torqued) and _torques(torqued, tau_h, env, tau_e, dm, ds, signs, d_applied,
                                     joint_hand, act_h, d_ctrl, f_h, f_tip_h):
        return 0
    if joint_hand:
        d_ctrl[act_h] = force_k
        for a in range(3):
            f_tip_h[a] = 0.0
        return 0
    if impedance:  # along push: (K_h (x_d - (p - p0)·push) - B_h (J q̇)·push) push
        vel = 0.0
        disp = 0.0
        for a in range(3):
            va = jac[a, dm[0]] * qvel[dm[0]]
            for j in range(1, nj):
                va = va + jac[a, dm[j]] * qvel[dm[j]]
            vel = va * push[a] if a == 0 else vel + va * push[a]
            da = (tip_m[a] - p0[a]) * push[a]
            disp = da if a == 0 else disp + da
        mag = K_h * (force_k - disp) - B_h * vel
        for a in range(3):
            f_tip_h[a] = mag * push[a]
    else:
        for a in range(3):
            f_tip_h[a] = force_k * push[a]
    for j in range(nj):
        t = jac[0, dm[j]] * f_tip_h[0]
        t = t + jac[1, dm[j]] * f_tip_h[1]
        t = t + jac[2, dm[j]] * f_tip_h[2]
        f_h[j] = signs[j] * t
        d_applied[dm[j]] = signs[j] * f_h[j]
    return 0


@njit(cache=True)
def tick_begin(t, k, i_rm, i_rs):
    """``tick_state`` then, when the arms are in bounds, ``tick_command`` toward the
    packets of ticks ``i_rm``, ``i_rs``: one call where the loop knows which packets each
    side holds before it reads the arms (always: the channel moves ticks, not states).
    Returns 0, 1 (``tick_state``'s) or 2 (``tick_command``'s)."""
    code = tick_state(t, k)
    if code:
        return code
    if _f1(t, _SCALARS)[_TASK] != 0.0:
        _task_read(t, k)
    return tick_command(t, k, i_rm, i_rs)


@njit(cache=True)
def wall_contact(geom, efc_address, dim, frame, efc_J, efc_force, wall_geom, ds, f_e,
                 f_wall):
    """The plate's contacts (MuJoCo's ``contact`` arrays, a dense ``efc_J``): f_e =
    -Jᵀ f on the slave's dofs ``ds`` over their rows, and the force f_wall (world) the
    slave exerts on the plate, each sum left to right.  Returns 0, or 1 when the
    contacts' dimensions differ (the caller then asks ``ArmPlant``)."""
    nj = f_e.size
    for j in range(nj):
        f_e[j] = 0.0
    for a in range(3):
        f_wall[a] = 0.0
    k = -1
    first = True
    for c in range(geom.shape[0]):
        if not (geom[c, 0] == wall_geom or geom[c, 1] == wall_geom) or efc_address[c] < 0:
            continue
        if k < 0:
            k = dim[c]
        elif dim[c] != k:
            return 1
    if k < 0:
        return 0
    kk = min(k, 3)
    for c in range(geom.shape[0]):
        if not (geom[c, 0] == wall_geom or geom[c, 1] == wall_geom) or efc_address[c] < 0:
            continue
        sign = 1.0 if geom[c, 1] == wall_geom else -1.0
        for r in range(k):
            row = efc_address[c] + r
            fc = efc_force[row]
            for j in range(nj):
                term = efc_J[row, ds[j]] * fc
                f_e[j] = term if first else f_e[j] + term
            if r < kk:
                w = fc * sign
                for a in range(3):
                    term = frame[c, 3 * r + a] * w
                    f_wall[a] = term if first else f_wall[a] + term
            first = False
    for j in range(nj):
        f_e[j] = -f_e[j]
    return 0


@njit(cache=True)
def tick_advance(t, k, r, i_rm, i_rs, contact):
    """After ``mj_step2`` (and ``sub`` - 1 more steps: ``ua_mean``, ``tick_substep``'s mean,
    is then the applied torque): the motors' applied torque ua = force + b2 (v' - v), the
    observers' f_hat (eqs. (5)-(7) per joint: the momentum observer on the inertia it
    believes, ``Mo_m``, ``Mo_s``: the arms' M_m, M_s themselves, or ``[controller.nominal]``'s
    constant diagonal, and the damping ``damp``), u = ua - g, each
    entry's law's ``update`` (``_law_update``), the packet sent this tick into ``hist``
    is already there; the kept row ``r`` (-1: none) of ``ROW_NAMES``.  ``joint_hand``:
    the hand's torque along ``hand_w``, f_h = w (its actuator's force + b2_h (w·v' -
    w·v)), as ``ArmPlant.finish_stacked``'s (with sub-steps their mean, ``hand_acc[1]``,
    ``tick_substep``'s); with ``torqued`` (``tick_command``'s) plus ``tau_h``.
    ``computed``: u is the law's own torque, its impedance at the new velocity (``law``:
    ``tick_command``'s torque, K, B).  ``contact``: first the plate's contact over the
    step just taken (``tick_contact``; 4 is returned, nothing done, when ``ArmPlant`` must
    read it: then again with ``contact`` 0, f_e and f_wall set); with ``env`` the kept
    row's ``touched`` (the wall's contact alone), then f_e += ``tau_e[k]``.  Returns 0,
    or 3 when a u or the f_hat used is non-finite or past ``u_lim`` (the row is then not
    written); a kept row also writes the plate's displacement and the channel energy
    (``wall_col``, ``energy_col``: ``work[1]``, ``-work[0]``)."""
    # Long: the table's arrays by name (``Arrays``), then the tick's arithmetic.
    if contact and tick_contact(t):
        return 4
    sc = _f1(t, _SCALARS)
    if sc[_ENV] != 0.0:  # the wall's contact, then the environment's torque besides it
        f_e, tau_e = _f1(t, _F_EA), _f2(t, _TAU_E)[k]
        if r >= 0:
            touched = 0
            for j in range(f_e.size):
                if f_e[j] != 0.0:
                    touched = 1
            _i1(t, _TOUCHED)[r] = touched
        for j in range(f_e.size):
            f_e[j] = f_e[j] + tau_e[j]
    torqued = sc[_TORQUED] != 0.0
    tau_h, row = _f2(t, _TAU_H)[k if torqued else 0], _f2(t, _BUF)[max(r, 0)]
    qvel, actuator_force, d2 = _f1(t, _QVEL), _f1(t, _ACTUATOR_FORCE), _i1(t, _D2)
    act2, S2, b2, v = _i1(t, _ACT2), _f1(t, _S2A), _f1(t, _B2), _f1(t, _VA)
    f_e, f_wall, M_m, M_s = _f1(t, _F_EA), _f1(t, _F_WALL), _f2(t, _MO_MA), _f2(t, _MO_SA)
    h, damp, dt, alpha = _f1(t, _HA), _f1(t, _DAMP), sc[_DT_S], _f1(t, _ALPHA)
    one_alpha, side, f_hat = _f1(t, _ONE_ALPHA), _f1(t, _SIDE), _f1(t, _F_HAT)
    f_used, u, compensate = _f1(t, _F_USED), _f1(t, _UA), sc[_COMPENSATE] != 0.0
    lp, ls, sub, ua_mean = _f2(t, _LPA), _f2(t, _LSA), int(sc[_SUB]), _f1(t, _UA_SUM)
    u_lim, x, hist, init = sc[_U_LIM], _f1(t, _XA), _f3(t, _HIST), _f2(t, _INIT)
    f_h, f_tip_h, tips = _f1(t, _F_H), _f1(t, _F_TIP_H), _f1(t, _TIPS)
    joint_hand, act_h, hand_w = sc[_JOINT_HAND] != 0.0, int(sc[_ACT_H]), _f1(t, _HAND_W)
    b2_h, hand_acc, computed = sc[_B2_H], _f1(t, _HAND_ACC), sc[_COMPUTED] != 0.0
    law, n2, task = _f2(t, _LAW), v.size, sc[_TASK] != 0.0
    nj = _i1(t, _DM).size
    i_rm, i_rs = _slot(i_rm, hist), _slot(i_rs, hist)
    v1, ua, acc = np.empty(n2), np.empty(n2), np.empty(n2)
    for i in range(n2):
        v1[i] = S2[i] * qvel[d2[i]]
        if sub > 1:
            ua[i] = ua_mean[i]
        else:
            ua[i] = S2[i] * actuator_force[act2[i]] + b2[i] * (v1[i] - v[i])
        acc[i] = (v1[i] - v[i]) / dt
    if joint_hand:  # ArmPlant.finish_stacked's, one step: w·v left to right (sums.dot)
        if sub > 1:
            f_hand = hand_acc[1]
        else:
            w_v = hand_w[0] * v[0]
            w_v1 = hand_w[0] * v1[0]
            for j in range(1, nj):
                w_v = w_v + hand_w[j] * v[j]
                w_v1 = w_v1 + hand_w[j] * v1[j]
            f_hand = actuator_force[act_h] + b2_h * (w_v1 - w_v)
        for j in range(nj):
            f_h[j] = hand_w[j] * f_hand
            if torqued:
                f_h[j] = f_h[j] + tau_h[j]
    for i in range(n2):
        base = 0 if i < nj else nj
        M = M_m if i < nj else M_s
        row_i = i - base
        mv = M[row_i, 0] * acc[base]
        for j in range(1, M.shape[1]):
            mv = mv + M[row_i, j] * acc[base + j]
        implied = mv + h[i] + damp[i] * v1[i] - ua[i]
        f_used[i] = f_hat[i]
        f_hat[i] = alpha[i] * f_hat[i] + one_alpha[i] * (side[i] * implied)
        if computed:
            u[i] = law[0, i] - law[1, i] * x[i] - law[2, i] * v1[i]
        else:
            u[i] = ua[i] - (h[i] if compensate else 0.0)
        if not task:
            _law_update(i, lp, ls, v1[i], u[i], f_used[i])
    if task:
        _task_update(t, v1)
    for i in range(n2):
        if not abs(u[i]) < u_lim:
            return 3
    for i in range(n2):
        if not abs(f_used[i]) < u_lim:
            return 3
    if r >= 0:
        at = _write_row(row, x, v, u, f_h, f_e, f_used, ls[_S_LOG], h, compensate, f_tip_h,
                        f_wall, tips, i_rm, i_rs, hist, init)
        if task:
            _write_task_row(row, at, _f2(t, _T_LAW), _f1(t, _T_SIG), _f1(t, _T_CLUTCH))
        work = _f1(t, _WORK)
        _f1(t, _WALL_COL)[r] = work[1]
        _f1(t, _ENERGY_COL)[r] = -work[0]
    return 0


@njit(cache=True)
def tick_substep(t, j):
    """Sub-step ``j`` of ``sub`` (``ArmPlant.finish_stacked``): the motors' torque over it,
    force + b2 (v' - v_p) (v_p the velocity before it, then v'), and the plate's f_e,
    f_wall (``wall_contact``'s), summed left to right from the first; after the last,
    the means: ``ua_sum`` and f_e, f_wall divided by ``sub``.  ``joint_hand``: the hand's
    torque along ``hand_w`` too, its force + b2_h (w·v' - w·v_p), summed into
    ``hand_acc[1]`` (``hand_acc[0]``: w·v_p), its mean after the last."""
    # the arrays and numbers of table t (``Arrays``)
    sc = _f1(t, _SCALARS)
    sub, qvel, actuator_force = int(sc[_SUB]), _f1(t, _QVEL), _f1(t, _ACTUATOR_FORCE)
    d2, act2, S2, b2 = _i1(t, _D2), _i1(t, _ACT2), _f1(t, _S2A), _f1(t, _B2)
    v_p, f_e, f_wall, ua_sum = _f1(t, _V_P), _f1(t, _F_EA), _f1(t, _F_WALL), _f1(t, _UA_SUM)
    fe_sum, fw_sum, joint_hand = _f1(t, _FE_SUM), _f1(t, _FW_SUM), sc[_JOINT_HAND] != 0.0
    act_h, hand_w, b2_h = int(sc[_ACT_H]), _f1(t, _HAND_W), sc[_B2_H]
    hand_acc, n2 = _f1(t, _HAND_ACC), v_p.size
    nj = hand_w.size
    if joint_hand and j == 0:  # w·v where the tick starts (sums.dot: left to right)
        w_v = hand_w[0] * v_p[0]
        for q in range(1, nj):
            w_v = w_v + hand_w[q] * v_p[q]
        hand_acc[0] = w_v
    for i in range(n2):
        v1 = S2[i] * qvel[d2[i]]
        u_j = S2[i] * actuator_force[act2[i]] + b2[i] * (v1 - v_p[i])
        ua_sum[i] = u_j if j == 0 else ua_sum[i] + u_j
        v_p[i] = v1
    if joint_hand:
        w_v1 = hand_w[0] * v_p[0]
        for q in range(1, nj):
            w_v1 = w_v1 + hand_w[q] * v_p[q]
        f_j = actuator_force[act_h] + b2_h * (w_v1 - hand_acc[0])
        hand_acc[0] = w_v1
        hand_acc[1] = f_j if j == 0 else hand_acc[1] + f_j
        if j == sub - 1:
            hand_acc[1] = hand_acc[1] / sub
    for a in range(f_e.size):
        fe_sum[a] = f_e[a] if j == 0 else fe_sum[a] + f_e[a]
    for a in range(3):
        fw_sum[a] = f_wall[a] if j == 0 else fw_sum[a] + f_wall[a]
    if j == sub - 1:
        for i in range(n2):
            ua_sum[i] = ua_sum[i] / sub
        for a in range(f_e.size):
            f_e[a] = fe_sum[a] / sub
        for a in range(3):
            f_wall[a] = fw_sum[a] / sub


@njit(cache=True)
def _law_update(i, lp, ls, v_new, u_applied, f_hat_i):
    """Entry ``i``'s law's ``update`` over the step just taken (the scalar law's); under
    tdpa (``TDPASide.update``) the port's energy first, and the base advanced with the
    torque its own law commanded."""
    if lp[_TDPA, i] > 0:
        p = -u_applied * v_new * lp[_DT, i]  # energy into the channel at this port
        if p > 0.0:
            ls[_E_IN, i] = ls[_E_IN, i] + p
        else:
            ls[_E_OUT, i] = ls[_E_OUT, i] - p
        u_applied = u_applied + ls[_TD_S, i] * v_new + ls[_SHED, i]
    kind = lp[_KIND, i]
    if kind == _SMC:  # discrete (25)/(27): z += dt (ĉ v - PD - side (1 - θ) f̂)
        ls[_Z, i] = ls[_Z, i] + lp[_DT, i] * (lp[_C_NOM, i] * v_new - (u_applied - ls[_TAU, i])
                                             - lp[_S_THETA, i] * f_hat_i)
        ls[_S, i] = ls[_Z, i] + lp[_M_NOM, i] * v_new
    elif kind == _WAVE:  # the wave this port sends at the next tick
        mode = lp[_W_MODE, i]
        if mode == _DAMPER:  # √(2b) ẋ_k+1 - w_in
            ls[_W_OUT, i] = lp[_K_OUT, i] * v_new - ls[_W_IN, i]
        elif mode == _DAMPER_OBS:  # (b ẋ_s,k+1 - F̂_e)/√(2b)
            ls[_W_OUT, i] = lp[_K_F, i] * (lp[_BW, i] * v_new - f_hat_i)
        elif mode == _WPD:  # the port over the step: ẋ_d from the wave and the torque
            v_d = (lp[_K_OUT, i] * ls[_W_IN, i] - u_applied) / lp[_BW, i]
            ls[_W_OUT, i] = (lp[_BW, i] * v_d - u_applied) / lp[_K_OUT, i]
            ls[_S, i] = ls[_S, i] + lp[_DT, i] * v_d
        else:
            ls[_S, i] = ls[_S, i] + lp[_DT, i] * ls[_V_D, i]


@njit(cache=True)
def _write_row(row, x, v, u, f_h, f_e, f_used, s_now, h, compensate, f_tip_h, f_wall,
               tips, i_rm, i_rs, hist, init):
    """The kept row, in ``ROW_NAMES``' order (``tick_advance``'s): the joints' pieces, the
    received packets' fields of the law entries (half a side).  Returns where it ends."""
    n2 = x.size
    nj = hist.shape[2] // 2  # a side's law entries: its joints, or the task axes
    at = 0
    for i in range(n2):
        row[at + i] = x[i]
    at += n2
    for i in range(n2):
        row[at + i] = v[i]
    at += n2
    for field in range(3):  # x_m_T, x_s_T, then v, then f_hat: what each side received
        for j in range(nj):
            row[at + j] = hist[i_rm, field, j] if i_rm >= 0 else init[field, j]
        at += nj
        for j in range(nj):
            row[at + j] = hist[i_rs, field, nj + j] if i_rs >= 0 else init[field, nj + j]
        at += nj
    for i in range(n2):
        row[at + i] = u[i]
    at += n2
    for j in range(f_h.size):
        row[at + j] = f_h[j]
    at += f_h.size
    for j in range(f_e.size):
        row[at + j] = f_e[j]
    at += f_e.size
    for i in range(n2):
        row[at + i] = f_used[i]
    at += n2
    for i in range(s_now.size):
        row[at + i] = s_now[i]
    at += s_now.size
    for i in range(n2):
        row[at + i] = h[i] if compensate else 0.0
    at += n2
    for a in range(3):
        row[at + a] = f_tip_h[a]
        row[at + 3 + a] = f_wall[a]
        row[at + 6 + a] = tips[a]
        row[at + 9 + a] = tips[3 + a]
    return at + 12


# --- Task space (issue 32, ``arms.coupling = "task"``): ``controllers.task.TaskSide`` ----
# The law entries are the task axes, d a side ([master; slave], 2d); the arms keep their
# joints (n_m, n).  Each side's tool is read after ``tick_state`` (``_task_read``), its
# law commands a force at the tool and the motors apply its torque (``_task_command``),
# and the law is advanced on the tool's new velocity (``_task_update``): TaskSide's
# expressions in its order, its linear algebra ``task_kernels``' own.

#: The rows of ``t_law`` (each (2d,), the master's axes then the slave's): the law's x, v,
#: f (the packet's coordinates: the virtual master's y = o + α p, α ṗ, F̂ / κ), the tool's
#: p, ṗ, the estimate F̂ (N), the force applied κ F and the law's force F.
TASK_ROWS = ("y", "yd", "f", "p", "pd", "F_hat", "force", "F_law")
_TY, _TYD, _TF, _TP, _TPD, _TFHAT, _TFORCE, _TFLAW = range(len(TASK_ROWS))


@njit(cache=True)
def _task_side(t, side):
    """A side's task arrays of table ``t`` (0 the master, 1 the slave): its joints' first
    index and count, its 6 × n Jacobian, its J and J_w⁺, the wrench rows, the inertia."""
    nm = _i1(t, _DM).size
    if side == 0:
        return (0, nm, _f2(t, _J6_M), _f2(t, _J_M), _f2(t, _JP_M), _i1(t, _T_ROWS_M),
                _f2(t, _M_MA))
    return (nm, _i1(t, _DS).size, _f2(t, _J6_S), _f2(t, _J_S), _f2(t, _JP_S),
            _i1(t, _T_ROWS_S), _f2(t, _M_SA))


@njit(cache=True)
def _task_read(t, k):
    """Both tools at tick ``k``'s start (``TaskSide.send``): each side's 6 × n Jacobian
    from MuJoCo's (``jac6``, the master's times its signs) and its tool body's
    orientation (``xmat``), ``task_kernels.tool_read``'s p, J, J_w⁺, ṗ, F̂ and σ_min; the
    master's clutch (released at odd entries of ``t_times``, engaged at even ones, the
    offset re-indexed on engaging); the law's x, v, f and the packets of tick ``k``
    (the held target, at rest, while released) into ``hist``."""
    sc, jac6, xmat, S2 = _f1(t, _SCALARS), _f3(t, _JAC6), _f2(t, _XMAT), _f1(t, _S2A)
    v, f_hat, tl, sig = _f1(t, _VA), _f1(t, _F_HAT), _f2(t, _T_LAW), _f1(t, _T_SIG)
    axes, R, off, held = _i1(t, _T_AXES), _f3(t, _T_R), _f1(t, _T_OFF), _f1(t, _T_HELD)
    clutch, times, dm, ds = _f1(t, _T_CLUTCH), _f1(t, _T_TIMES), _i1(t, _DM), _i1(t, _DS)
    d, lam = axes.size, sc[_T_LAM]
    for side in range(2):
        lo, n, J6, J, Jp, rows, _ = _task_side(t, side)
        dofs = dm if side == 0 else ds
        for a in range(6):
            for j in range(n):
                J6[a, j] = jac6[side, a, dofs[j]] * S2[lo + j]
        body = int(sc[_T_BODY_M] if side == 0 else sc[_T_BODY_S])
        for a in range(3):
            for b in range(3):
                R[side, a, b] = xmat[body, 3 * a + b]
        p6 = _f1(t, _TIP_M) if side == 0 else _f1(t, _TIP_S)
        e = side * d
        sig[side] = tool_read(J6, p6, axes, rows, lam, v[lo:lo + n], f_hat[lo:lo + n],
                              tl[_TP, e:e + d], J, Jp, tl[_TPD, e:e + d], tl[_TFHAT, e:e + d])
    alpha, kappa = sc[_T_ALPHA], sc[_T_KAPPA]
    if times.size:  # TaskSide._clutch
        now = k * sc[_DT_S]
        count = 0
        for s in times:
            if s <= now + 1e-12:
                count += 1
        engaged = count % 2 == 0
        if engaged != (clutch[0] != 0.0):
            for a in range(d):
                if not engaged:  # released: hold where the slave was told to be
                    held[a] = off[a] + alpha * tl[_TP, a]
                else:  # engaged: y continues from the held target
                    off[a] = held[a] - alpha * tl[_TP, a]
            if engaged:
                clutch[1] = now
            clutch[0] = 1.0 if engaged else 0.0
    px, pv, pf = np.empty(2 * d), np.empty(2 * d), np.empty(2 * d)
    for i in range(2 * d):
        master = i < d
        o = off[i] if master else 0.0
        a_i, k_i = (alpha, kappa) if master else (1.0, 1.0)
        tl[_TY, i] = o + a_i * tl[_TP, i]
        tl[_TYD, i] = a_i * tl[_TPD, i]
        tl[_TF, i] = tl[_TFHAT, i] / k_i
        if master and clutch[0] == 0.0:  # released: the held target, at rest
            px[i], pv[i], pf[i] = held[i], 0.0, 0.0
        else:
            px[i], pv[i], pf[i] = tl[_TY, i], tl[_TYD, i], tl[_TF, i]
    _put_packets(_f3(t, _HIST), k, px, pv, pf, _f2(t, _LSA))


@njit(cache=True)
def _task_command(t, k, i_rm, i_rs):
    """``TaskSide.command`` on both sides: each axis's law toward its received packet
    (``_law_commands``' task force), the master's off while released and blended in over
    ``ENGAGE_RAMP`` after engaging, κ F at the tool; the motors' ctrl the joints' torque
    (``task_kernels.tool_torque``: Jᵀ κF, the orientation hold, the posture in the null
    space) plus the compensation h."""
    sc, tl, x, v, h = _f1(t, _SCALARS), _f2(t, _T_LAW), _f1(t, _XA), _f1(t, _VA), _f1(t, _HA)
    ls, ctrl, clutch = _f2(t, _LSA), _f1(t, _CTRL), _f1(t, _T_CLUTCH)
    R, R0, q0 = _f3(t, _T_R), _f2(t, _T_R0), _f1(t, _T_Q0)
    d, compensate = _i1(t, _T_AXES).size, sc[_COMPENSATE] != 0.0
    F = np.empty(2 * d)
    _law_commands(i_rm, i_rs, _f3(t, _HIST), _f2(t, _INIT), tl[_TF], tl[_TY], tl[_TYD],
                  _f2(t, _LPA), ls, h, compensate, F, F, F, False, _f2(t, _LAW), True)
    kappa = sc[_T_KAPPA]
    for i in range(2 * d):
        f = F[i]
        if i < d:
            if clutch[0] == 0.0:
                f = 0.0
            elif clutch[1] >= 0.0:  # just engaged: blended in
                blend = (k * sc[_DT_S] - clutch[1]) / sc[_T_RAMP]
                if blend < 1.0:
                    f = max(blend, 0.0) * f
        tl[_TFLAW, i] = f
        tl[_TFORCE, i] = (kappa if i < d else 1.0) * f
    for side in range(2):
        lo, n, J6, J, _, _, M = _task_side(t, side)
        K_o, B_o = (0.0, 0.0) if side == 0 else (sc[_T_KO], sc[_T_BO])
        tau = np.empty(n)
        tool_torque(J, J6, R[side], R0, K_o, B_o, sc[_T_KP], sc[_T_BP], q0[lo:lo + n],
                    x[lo:lo + n], v[lo:lo + n], M, sc[_T_LAM], tl[_TFORCE, side * d:side * d + d],
                    tau)
        for j in range(n):  # the law's K x_ref + B v_ref + τ_ff, its K, B, x_ref, v_ref 0
            g = h[lo + j] if compensate else 0.0
            ctrl[lo + j] = 0.0 * 0.0 + 0.0 * 0.0 + tau[j] + g


@njit(cache=True)
def _task_update(t, v1):
    """``TaskSide.update`` on both sides: each axis's law advanced on the tool's new
    velocity α J v' (J of the tick's start), the law's force and the estimate it used;
    the master's frozen while released."""
    sc, tl, lp, ls = _f1(t, _SCALARS), _f2(t, _T_LAW), _f2(t, _LPA), _f2(t, _LSA)
    d = _i1(t, _T_AXES).size
    for side in range(2):
        if side == 0 and _f1(t, _T_CLUTCH)[0] == 0.0:
            continue
        lo, n, _, J, _, _, _ = _task_side(t, side)
        pd = np.empty(d)
        matvec(J, v1[lo:lo + n], pd)
        a_s = sc[_T_ALPHA] if side == 0 else 1.0
        for a in range(d):
            i = side * d + a
            _law_update(i, lp, ls, a_s * pd[a], tl[_TFLAW, i], tl[_TF, i])


@njit(cache=True)
def _write_task_row(row, at, tl, sig, clutch):
    """The kept row's task pieces from ``at`` (``TASK_ROW``'s order): p_m, p_s, y_m, ṗ_m,
    ṗ_s, F̂_h, F̂_e, F_m, F_s (d each), σ_m, σ_s and the clutch engaged."""
    d = tl.shape[1] // 2
    for src, lo in ((_TP, 0), (_TP, d), (_TY, 0), (_TPD, 0), (_TPD, d), (_TFHAT, 0),
                    (_TFHAT, d), (_TFORCE, 0), (_TFORCE, d)):
        for a in range(d):
            row[at + a] = tl[src, lo + a]
        at += d
    row[at], row[at + 1], row[at + 2] = sig[0], sig[1], clutch[0]


# --- The tick's arrays, one table ----------------------------------------------------
# A compiled call's cost from Python grows with its arguments (numba reads each one's
# type and unboxes it: about 0.06 µs an array, 2.6 µs for forty-five), and the kernels
# above take forty-odd each.  The loop's calls (``tick_state``, ``tick_command``,
# ``tick_substep``, ``tick_advance``) take instead one table, every array's address
# and shape (``Arrays``), and hand the kernels views of those same arrays: the same
# expressions on the same memory, the call's cost one argument's.

#: The arrays of ``Arrays``'s table, in its order: (name, ndim, kind: "f" float64, "i"
#: int64).  MuJoCo's are views of mjData and mjModel (their addresses fixed as long as
#: the data lives); ``scalars`` holds ``SCALARS``; ``Mo_m``, ``Mo_s`` the inertia the
#: observers believe (``M_m``, ``M_s`` themselves, or a constant diagonal); ``mj`` is
#: where mjData keeps a step's
#: contacts (``plant.layout.contact_table``: the data's address, the offsets of its
#: ncon, nefc, contact, efc_J, efc_force, mjContact's size and the offsets of its geom,
#: efc_address, dim, frame, then nv).
ARRAYS = (
    ("qpos", 1, "f"), ("qvel", 1, "f"), ("qfrc_bias", 1, "f"), ("actuator_force", 1, "f"),
    ("d_ctrl", 1, "f"), ("d_applied", 1, "f"), ("bias", 2, "f"), ("tip_m", 1, "f"),
    ("tip_s", 1, "f"), ("M_full", 2, "f"), ("jac", 2, "f"),
    ("q2", 1, "i"), ("d2", 1, "i"), ("dm", 1, "i"), ("ds", 1, "i"), ("act2", 1, "i"),
    ("S2", 1, "f"), ("signs", 1, "f"), ("b2", 1, "f"),
    ("x", 1, "f"), ("v", 1, "f"), ("h", 1, "f"), ("M_m", 2, "f"), ("M_s", 2, "f"),
    ("Mo_m", 2, "f"), ("Mo_s", 2, "f"), ("x_p", 1, "f"), ("u", 1, "f"), ("work", 1, "f"),
    ("f_hat", 1, "f"), ("f_used", 1, "f"),
    ("ctrl", 1, "f"), ("gains", 2, "f"), ("lp", 2, "f"), ("ls", 2, "f"), ("hist", 3, "f"),
    ("init", 2, "f"), ("nominal", 2, "f"), ("law", 2, "f"),
    ("damp", 1, "f"), ("alpha", 1, "f"), ("one_alpha", 1, "f"), ("side", 1, "f"),
    ("force", 1, "f"), ("push", 1, "f"), ("p0", 1, "f"), ("hand_w", 1, "f"),
    ("hand_acc", 1, "f"), ("tau_h", 2, "f"), ("tau_e", 2, "f"),
    ("f_h", 1, "f"), ("f_e", 1, "f"), ("f_tip_h", 1, "f"), ("f_wall", 1, "f"), ("tips", 1, "f"),
    ("v_p", 1, "f"), ("ua_sum", 1, "f"), ("fe_sum", 1, "f"), ("fw_sum", 1, "f"),
    ("buf", 2, "f"), ("wall_col", 1, "f"), ("energy_col", 1, "f"), ("touched", 1, "i"),
    ("scalars", 1, "f"), ("mj", 1, "i"),
    # task space (``_task_read``; zero-sized in joint space)
    ("xmat", 2, "f"), ("jac6", 3, "f"), ("J6_m", 2, "f"), ("J6_s", 2, "f"), ("J_m", 2, "f"),
    ("J_s", 2, "f"), ("Jp_m", 2, "f"), ("Jp_s", 2, "f"), ("t_axes", 1, "i"),
    ("t_rows_m", 1, "i"), ("t_rows_s", 1, "i"), ("t_q0", 1, "f"), ("t_R", 3, "f"),
    ("t_R0", 2, "f"), ("t_off", 1, "f"), ("t_held", 1, "f"), ("t_clutch", 1, "f"),
    ("t_times", 1, "f"), ("t_law", 2, "f"), ("t_sig", 1, "f"),
)
(_QPOS, _QVEL, _QFRC_BIAS, _ACTUATOR_FORCE, _D_CTRL, _D_APPLIED, _BIAS, _TIP_M, _TIP_S,
 _M_FULL, _JAC, _Q2, _D2, _DM, _DS, _ACT2, _S2A, _SIGNS, _B2, _XA, _VA, _HA, _M_MA, _M_SA,
 _MO_MA, _MO_SA, _X_P, _UA, _WORK, _F_HAT, _F_USED, _CTRL, _GAINS, _LPA, _LSA, _HIST, _INIT,
 _NOMINAL, _LAW,
 _DAMP, _ALPHA, _ONE_ALPHA, _SIDE, _FORCE, _PUSH, _P0, _HAND_W, _HAND_ACC, _TAU_H, _TAU_E,
 _F_H, _F_EA, _F_TIP_H, _F_WALL, _TIPS, _V_P, _UA_SUM, _FE_SUM, _FW_SUM, _BUF,
 _WALL_COL, _ENERGY_COL, _TOUCHED, _SCALARS, _MJ, _XMAT, _JAC6, _J6_M, _J6_S, _J_M, _J_S,
 _JP_M, _JP_S, _T_AXES, _T_ROWS_M, _T_ROWS_S, _T_Q0, _T_R, _T_R0, _T_OFF, _T_HELD, _T_CLUTCH,
 _T_TIMES, _T_LAW, _T_SIG) = range(len(ARRAYS))
#: The loop's numbers, the entries of ``scalars`` (flags 1.0 or 0.0): the bounds, the
#: tick, the hand's impedance and its actuator's damping, the plate's qpos address and the
#: hand's actuator, the sub-steps, and the options.
SCALARS = ("x_lim", "v_lim", "u_lim", "ctrl_limit", "dt", "K_h", "B_h", "b2_h", "wall_q",
           "act_h", "sub", "compensate", "impedance", "joint_hand", "torqued", "env",
           "computed", "wall_geom", "dense", "task", "t_lam", "t_Kp", "t_Bp", "t_Ko", "t_Bo",
           "t_alpha", "t_kappa", "t_ramp", "t_body_m", "t_body_s")
(_X_LIM, _V_LIM, _U_LIM, _CTRL_LIMIT, _DT_S, _K_H, _B_H, _B2_H, _WALL_Q, _ACT_H, _SUB,
 _COMPENSATE, _IMPEDANCE, _JOINT_HAND, _TORQUED, _ENV, _COMPUTED, _WALL_GEOM,
 _DENSE, _TASK, _T_LAM, _T_KP, _T_BP, _T_KO, _T_BO, _T_ALPHA, _T_KAPPA, _T_RAMP, _T_BODY_M,
 _T_BODY_S) = range(len(SCALARS))


class Arrays:
    """The table of the tick's arrays (``ARRAYS``, given by name): each one's address and
    shape, a row each (int64 (len(ARRAYS), 4)), which the loop's compiled calls take.

    It keeps every array alive as long as it lives; each must be C-contiguous, writeable
    and of its entry's dtype and ndim (refused otherwise, naming it), and must not be
    replaced, only written in place, while the table is used.
    """

    def __init__(self, **arrays: np.ndarray):
        names = [name for name, _, _ in ARRAYS]
        if sorted(arrays) != sorted(names):
            raise ValueError(f"Arrays: missing {sorted(set(names) - set(arrays))}, "
                             f"unknown {sorted(set(arrays) - set(names))}")
        self.table = np.zeros((len(ARRAYS), 4), dtype=np.int64)
        for i, (name, ndim, kind) in enumerate(ARRAYS):
            a = arrays[name]
            dtype = np.float64 if kind == "f" else np.int64
            if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.ndim == ndim
                    and a.flags.c_contiguous and a.flags.writeable):
                raise ValueError(f"Arrays: {name} must be a writeable C-contiguous {ndim}-D "
                                 f"{np.dtype(dtype).name} array, not {_describe(a)}")
            self.table[i, 0] = a.ctypes.data
            self.table[i, 1:1 + ndim] = a.shape
        self._arrays = arrays

    @staticmethod
    def scalars(**values: float) -> np.ndarray:
        """The ``scalars`` entry: ``SCALARS`` by name, flags as 1.0 or 0.0."""
        if sorted(values) != sorted(SCALARS):
            raise ValueError(f"Arrays.scalars: missing {sorted(set(SCALARS) - set(values))}"
                             f", unknown {sorted(set(values) - set(SCALARS))}")
        return np.array([float(values[name]) for name in SCALARS])


def _describe(a: object) -> str:
    if not isinstance(a, np.ndarray):
        return type(a).__name__
    return (f"{a.ndim}-D {a.dtype}" + ("" if a.flags.c_contiguous else ", not contiguous")
            + ("" if a.flags.writeable else ", read-only"))


def _pointer_at(dtype):
    """An intrinsic: a pointer to ``dtype`` at an address (an int64)."""
    @intrinsic
    def at(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))
        return types.CPointer(dtype)(types.int64), codegen
    return at


_float_at, _int_at, _int32_at = (_pointer_at(t) for t in (types.float64, types.int64,
                                                          types.int32))


@njit(cache=True, inline="always")
def _f1(t, i):
    return carray(_float_at(t[i, 0]), (t[i, 1],))


@njit(cache=True, inline="always")
def _f2(t, i):
    return carray(_float_at(t[i, 0]), (t[i, 1], t[i, 2]))


@njit(cache=True, inline="always")
def _f3(t, i):
    return carray(_float_at(t[i, 0]), (t[i, 1], t[i, 2], t[i, 3]))


@njit(cache=True, inline="always")
def _i1(t, i):
    return carray(_int_at(t[i, 0]), (t[i, 1],))


@njit(cache=True)
def tick_contact(t):
    """``wall_contact`` of the step just taken on table ``t``, into its f_e and f_wall,
    the contacts read where mjData keeps them (``mj``): 0, or 1 when ``ArmPlant`` must
    (the contacts' dimensions differ, or the constraint Jacobian is sparse)."""
    s, mj = _f1(t, _SCALARS), _i1(t, _MJ)
    f_e, f_wall = _f1(t, _F_EA), _f1(t, _F_WALL)
    ncon = _int32_at(mj[0] + mj[1])[0]
    if ncon == 0:
        f_e[:] = 0.0
        f_wall[:] = 0.0
        return 0
    if s[_DENSE] == 0.0:
        return 1
    nefc, at, size = _int32_at(mj[0] + mj[2])[0], _int_at(mj[0] + mj[3])[0], mj[6]
    geom, frame = np.empty((ncon, 2), np.int32), np.empty((ncon, 9))
    efc_address, dim = np.empty(ncon, np.int32), np.empty(ncon, np.int32)
    for c in range(ncon):
        g = _int32_at(at + c * size + mj[7])
        geom[c, 0], geom[c, 1] = g[0], g[1]
        efc_address[c] = _int32_at(at + c * size + mj[8])[0]
        dim[c] = _int32_at(at + c * size + mj[9])[0]
        f = _float_at(at + c * size + mj[10])
        for a in range(9):
            frame[c, a] = f[a]
    efc_J = carray(_float_at(_int_at(mj[0] + mj[4])[0]), (nefc, mj[11]))
    efc_force = carray(_float_at(_int_at(mj[0] + mj[5])[0]), (nefc,))
    return wall_contact(geom, efc_address, dim, frame, efc_J, efc_force,
                        int(s[_WALL_GEOM]), _i1(t, _DS), f_e, f_wall)


