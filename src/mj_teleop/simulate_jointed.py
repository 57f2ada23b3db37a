"""One closed-loop run of arms with many joints (issue 19): Fig. 1 per joint.

The tick is ``simulate``'s five steps, on vectors (one entry a paired joint):

1. ``ArmPlant.begin``: the joints' x_k, v_k, the arms' inertia M(q_k) and bias
   torques h(q_k, q̇_k) (gravity, Coriolis, centrifugal: ``qfrc_bias``);
2. each side sends one packet holding every joint's (``JointwiseController``);
   the channel (any network model of ``[channel]``) delivers what has arrived;
3. each joint's law gives its impedance command; the motor gets
   ``K x_ref + B v_ref + τ_ff`` plus h_k when ``arms.compensate`` (so joint i is
   eqs. (1)-(2) with its nominal m_i, c_i), K and B in its bias (implicit); with
   ``arms.computed_torque`` the motors also undo the full inertia
   (``controllers.computed_torque``: the diagonal of P = M M̂⁻¹ times the impedance in
   the biases, the rest in ctrl; this tick runs it, the compiled one does not);
4. the operator's force at the master's tip (the ``[human]`` profile, N, along
   ``arms.push``) as the joint torques Jᵀ f, or with ``arms.push_joints`` (w) the
   human's hand in joint space, as on the single-link pair: its actuator on the
   tendon w·x gets the profile (a torque along w, or K_h x_d with the impedance in its
   bias, implicit); MuJoCo steps (``ArmPlant.finish``);
5. the momentum observers (``observer.MomentumObserver``: for one joint of
   constant inertia, eqs. (5)-(7) exactly) and the laws advance; the tick is kept.

Logged per joint (shape (ticks, n)): the columns of ``trajectory.JOINT_COLUMNS``,
with u_m, u_s the law's torques (the compensation is ``h_m``, ``h_s``), f_h the
operator's Jᵀ f (or its hand's torque along w, as applied over the tick), f_e the
wall's contact torque Jᵀ f (``mj_contactForce`` at each contact point), and the
Cartesian ``ARM_COLUMNS``: both tips and the forces at them (``f_tip_h`` zeros for an
operator in joint space: it has no force at the tip).  A run stops at the first
non-finite or out-of-bound value, or a MuJoCo warning, as the one-joint loop does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from mj_teleop._text import excerpt
from mj_teleop.channel import ConstantLink, make_channel
from mj_teleop.controllers import specs
from mj_teleop.controllers.base import MASTER, SLAVE, check_controllers
from mj_teleop.controllers.computed_torque import motor_command
from mj_teleop.controllers.jointwise import make_jointwise, per_joint
from mj_teleop.controllers.vector import VECTOR_KINDS, make_vector
from mj_teleop.errors import ArgumentError, DependencyNotInstalled
from mj_teleop.interrupts import raise_if_pending
from mj_teleop.observer import MomentumObserver
from mj_teleop.operator import hand_commands, profile_values
from mj_teleop.plant import CTRL_LIMIT
from mj_teleop.plant.jointed import ArmPlant, unit
from mj_teleop.plant.layout import contact_table
from mj_teleop.scene import LIMITS, Scene, blocks, to_toml
from mj_teleop.simulate import RunLog, channel_columns
from mj_teleop.sums import dot
from mj_teleop.trajectory import (
    ARM_COLUMNS,
    BOOL_COLUMNS,
    COLUMNS,
    TASK_COLUMNS,
    Trajectory,
    Widths,
    column_shape,
)

__all__ = ["COMPILED_KINDS", "arm_plant", "compiles", "joint_nominal", "joint_observers",
           "jointed_controllers", "log_task_side", "run_jointed", "task_controllers",
           "task_nominal"]

_CHUNK = 1000  # ticks between progress calls and signal checks
_BOUNDS = {"x": LIMITS["x"], "v": LIMITS["v"], "u": LIMITS["torque"]}


def arm_plant(scene: Scene, visuals: bool = True) -> ArmPlant:
    """The scene's ``ArmPlant`` (``visuals``: with the meshes only drawn); a model whose
    package is missing is refused naming the scene file, ``arms.model`` and what installs
    it (``DependencyNotInstalled``)."""
    try:
        return ArmPlant(blocks.arms_params(scene), visuals)
    except DependencyNotInstalled as exc:
        raise DependencyNotInstalled(f"{scene.path or scene.name}: arms.model = "
                                     f"{scene.arms.model!r}: {exc}") from None


def jointed_controllers(scene: Scene, plant: ArmPlant, vector: bool = True) -> tuple:
    """The scene's ``controller.kind`` on every paired joint: joint i's gains and its
    nominal m_i (the diagonal of each arm's M at the start, or ``arms.m_nom``) and c_i
    (the joint's damping); smc and pd as laws over arrays (``controllers.vector``)
    unless ``vector`` is False, any other kind one scalar law a joint."""
    x_m, v_m, x_s, v_s, _, M_m, M_s, _, _ = plant.begin()
    params = blocks.joint_controller_params(
        scene, (np.diag(M_m).copy(), np.diag(M_s).copy()), (plant.damping_m, plant.damping_s))
    if vector and scene.controller.kind in VECTOR_KINDS:
        return make_vector(scene.controller.kind, params)
    return make_jointwise(specs()[scene.controller.kind].make, params)


def joint_nominal(scene: Scene, plant: ArmPlant) -> tuple[np.ndarray, ...]:
    """``(m_m, m_s, c_m, c_s)``: each joint's nominal inertia and damping, master's and
    slave's, as ``jointed_controllers`` gives its laws (``blocks.joint_controller_params``:
    the diagonal of M at the start or ``arms.m_nom``; the joints' damping)."""
    x_m, v_m, x_s, v_s, _, M_m, M_s, _, _ = plant.begin()
    params = blocks.joint_controller_params(
        scene, (np.diag(M_m).copy(), np.diag(M_s).copy()), (plant.damping_m, plant.damping_s))
    return tuple(np.array([getattr(getattr(p, side), key) for p in params])
                 for key, side in (("m_nom", "master"), ("m_nom", "slave"),
                                   ("c_nom", "master"), ("c_nom", "slave")))


def run_jointed(scene: Scene, progress: Callable[[int, int], None] | None = None,
                controllers: tuple | None = None, hand_torque: np.ndarray | None = None,
                env_torque: np.ndarray | None = None, reference: bool = False) -> Trajectory:
    """Simulate the scene's arms with many joints for ``scene.sim.duration`` seconds.

    ``controllers``: optional (master, slave) laws (the interface of
    ``controllers.base``), instead of the scene's kind on every joint: a law over arrays
    (``joint_arrays = True``: a ``JointwiseController``, ``controllers.vector``'s, a
    user's) as it is, a one-joint law over floats as n copies of it, one a joint
    (``jointwise.per_joint``).

    Identification's inputs (``identify_jointed``), each (ticks, n) N·m:
    ``hand_torque`` on the master's joints in place of the operator (its coordinates,
    logged as f_h; the operator idle: its force not applied, a hand in joint space with
    no impedance and no ctrl); ``env_torque`` on the slave's besides the wall's, as the
    single-link ``run``'s: positive opposing +q like f_e (eq. (2)), applied through
    ``qfrc_applied``, the f_e column then the contact torque plus it (``contact`` still
    the wall's alone).

    ``reference``: the plain tick below (the spec) even where the compiled one runs
    (every shipped kind, ``compiles``; a law given as ``controllers`` always runs here).

    Raises:
      DivergenceError: with ``.trajectory`` holding the run up to the bad tick.
    """
    # Long: the five steps of the tick, on vectors, each a few lines; the log beside them.
    if controllers is not None:  # the interface the single-link runner checks, checked alike
        controllers = check_controllers(controllers, "run: controllers")
    plant = arm_plant(scene, visuals=False)
    if controllers is not None:  # a one-joint law runs on every joint, a copy a joint
        controllers = per_joint(controllers, plant.n, "run: controllers")
    tau_h = _joint_torques(hand_torque, "hand_torque", scene, plant)
    tau_e = _joint_torques(env_torque, "env_torque", scene, plant)
    if tau_h is not None and plant.joint_hand:  # the operator's hand idle
        plant.set_hand(0.0, 0.0)
    task = scene.arms.task
    if task and controllers is not None:
        raise ArgumentError("run: controllers: a scene with arms.coupling = 'task' runs "
                            "[controller]'s kind per task axis (controllers.task); give "
                            "laws only for joint coupling")
    if controllers is None and not reference and compiles(scene):
        return _run_compiled(scene, plant, progress, tau_h, tau_e)
    computed = plant.params.computed_torque
    con_m, con_s = controllers if controllers is not None else (
        task_controllers(scene, plant) if task else jointed_controllers(scene, plant))
    n, every = scene.sim.n_steps, scene.sim.log_every
    force, push, hand = _operator(scene, plant)
    joint_hand, zero3 = plant.joint_hand, np.zeros(3)
    (obs_h, obs_e), believe = joint_observers(scene, plant)
    zero_m, zero_s = np.zeros(plant.n_m), np.zeros(plant.n)
    compensate = plant.params.compensate
    if computed:
        nm_m, nm_s, nc_m, nc_s = joint_nominal(scene, plant)
    x_m, v_m, x_s, v_s, *_ = plant.begin()
    link_s, link_m = make_channel(blocks.link_params(scene), con_m.initial_packet(x_m, v_m),
                                  con_s.initial_packet(x_s, v_s))
    fields = con_m.Packet._fields
    ix, iv, i_f = fields.index("x"), fields.index("v"), fields.index("f_hat")
    log = _Log(scene, plant, (link_s, link_m))
    cols = log.cols
    begin, finish, velocities, tips = plant.begin, plant.finish, plant.velocities, plant.tips
    operator_torque, set_impedance = plant.operator_torque, plant.set_impedance
    tx_s, tx_m = link_s.transmit, link_m.transmit
    update_h, update_e = obs_h.update, obs_e.update
    x_lim, v_lim, u_lim = _BOUNDS["x"], _BOUNDS["v"], _BOUNDS["u"]
    torqued, applied, dofs_s = tau_h is not None, plant.data.qfrc_applied, plant.dofs_s
    env = tau_e is not None
    gK_m = gB_m = gK_s = gB_s = None  # the gains now in the motors' biases
    work, u_m, u_s = 0.0, zero_m, zero_s
    x_pm, x_ps = x_m, x_s
    with plant.capture_warnings() as warned:
        for k in range(n):
            # 1. The arms now, their inertia and bias torques.
            x_m, v_m, x_s, v_s, wall_x, M_m, M_s, h_m, h_s = begin()
            # both ports' work over the tick before: one dot over [master; slave]
            work += dot(np.concatenate((u_m, u_s)), np.concatenate((x_m - x_pm, x_s - x_ps)))
            x_pm, x_ps = x_m, x_s
            if not (abs(x_m).max() < x_lim and abs(x_s).max() < x_lim
                    and abs(v_m).max() < v_lim and abs(v_s).max() < v_lim):
                log.diverged(k, _first_bad({"x_m": x_m, "x_s": x_s}, x_lim)
                             or _first_bad({"v_m": v_m, "v_s": v_s}, v_lim))
            fh_hat, fe_hat = obs_h.f_hat, obs_e.f_hat
            s_m, s_s = con_m.s, con_s.s
            # 2. The channel: one packet a side holds every joint's.
            rm = tx_s(con_m.send(x_m, v_m, fh_hat))
            rs = tx_m(con_s.send(x_s, v_s, fe_hat))
            # 3. Each joint's impedance command, plus the compensation.
            K_m, B_m, xr_m, vr_m, ff_m = con_m.command(x_m, v_m, rs, fh_hat)
            K_s, B_s, xr_s, vr_s, ff_s = con_s.command(x_s, v_s, rm, fe_hat)
            g_m, g_s = (h_m, h_s) if compensate else (zero_m, zero_s)
            if computed:  # P = M(q) M̂⁻¹ moves with q: the biases are set every tick
                law_m = K_m * xr_m + B_m * vr_m + ff_m
                law_s = K_s * xr_s + B_s * vr_s + ff_s
                c_m, bK_m, bB_m = motor_command(M_m, nm_m, nc_m, K_m, B_m, law_m, x_m, v_m)
                c_s, bK_s, bB_s = motor_command(M_s, nm_s, nc_s, K_s, B_s, law_s, x_s, v_s)
                set_impedance(MASTER, bK_m, bB_m)
                set_impedance(SLAVE, bK_s, bB_s)
                c_m, c_s = c_m + g_m, c_s + g_s
            else:
                if K_m is not gK_m or B_m is not gB_m:  # laws over arrays keep theirs
                    if gK_m is None or not (np.array_equal(gK_m, K_m)
                                            and np.array_equal(gB_m, B_m)):
                        set_impedance(MASTER, K_m, B_m)
                    gK_m, gB_m = K_m, B_m
                if K_s is not gK_s or B_s is not gB_s:
                    if gK_s is None or not (np.array_equal(gK_s, K_s)
                                            and np.array_equal(gB_s, B_s)):
                        set_impedance(SLAVE, K_s, B_s)
                    gK_s, gB_s = K_s, B_s
                c_m = K_m * xr_m + B_m * vr_m + ff_m + g_m
                c_s = K_s * xr_s + B_s * vr_s + ff_s + g_s
            if not (abs(c_m).max() < CTRL_LIMIT and abs(c_s).max() < CTRL_LIMIT):
                log.diverged(k, _first_bad({"ctrl of the master's motors": c_m,
                                            "ctrl of the slave's motors": c_s}, CTRL_LIMIT))
            # 4. The operator's force at the master's tip, or its hand in joint space
            # (its actuator's ctrl, f_h what it applied); physics.
            if env:  # an environment torque besides the wall's
                applied[dofs_s] = -tau_e[k]
            if torqued:  # identification's torques in place of the operator
                f_tip_h, f_h, c_h = zero3, tau_h[k], 0.0
            elif joint_hand:
                f_tip_h, f_h, c_h = zero3, None, force[k]
            else:
                f_tip_h = (force[k] * push if hand is None
                           else plant.hand_force(*hand, force[k], push))
                f_h, c_h = operator_torque(f_tip_h), force[k]
            if k % every == 0:  # the tips where the tick starts, before the step moves them
                r = k // every
                tips(cols["tip_m"][r], cols["tip_s"][r])
            ua_m, ua_s, f_e, f_tip_e, f_h = finish(c_m, c_s, f_h, v_m, v_s, c_h)
            if torqued and joint_hand:  # the idle hand's torque (0) and the torques
                f_h = f_h + tau_h[k]
            touching = f_e.any()  # the wall's contact, whatever the environment adds
            if env:
                f_e = f_e + tau_e[k]
            # 5. Observers (on the motors' whole torque) and laws (on the law's torque).
            v_m1, v_s1 = velocities()
            if believe is not None:  # [controller.nominal]: the observers' own inertia
                M_m, M_s = believe
            update_h(M_m, h_m, v_m, v_m1, ua_m)
            update_e(M_s, h_s, v_s, v_s1, ua_s)
            if computed:  # the law's own torque, its impedance at the new velocity
                u_m = law_m - K_m * x_m - B_m * v_m1
                u_s = law_s - K_s * x_s - B_s * v_s1
            else:
                u_m, u_s = ua_m - g_m, ua_s - g_s
            con_m.update(v_m1, u_m, fh_hat)
            con_s.update(v_s1, u_s, fe_hat)
            if not (abs(u_m).max() < u_lim and abs(u_s).max() < u_lim
                    and abs(fh_hat).max() < u_lim and abs(fe_hat).max() < u_lim):
                log.diverged(k, _first_bad({"u_m": u_m, "u_s": u_s, "f_h_hat": fh_hat,
                                            "f_e_hat": fe_hat}, u_lim))
            if k % every == 0:
                cols["x_m"][r], cols["x_s"][r], cols["v_m"][r], cols["v_s"][r] = (
                    x_m, x_s, v_m, v_s)
                cols["x_m_T"][r], cols["x_s_T"][r] = rm[ix], rs[ix]
                cols["v_m_T"][r], cols["v_s_T"][r] = rm[iv], rs[iv]
                cols["f_h_hat_T"][r], cols["f_e_hat_T"][r] = rm[i_f], rs[i_f]
                cols["u_m"][r], cols["u_s"][r], cols["f_h"][r], cols["f_e"][r] = (
                    u_m, u_s, f_h, f_e)
                cols["f_h_hat"][r], cols["f_e_hat"][r] = fh_hat, fe_hat
                cols["s_m"][r], cols["s_s"][r] = s_m, s_s
                cols["wall_x"][r], cols["channel_energy"][r] = wall_x, -work
                cols["contact"][r] = touching
                cols["f_tip_h"][r], cols["f_tip_e"][r] = f_tip_h, f_tip_e
                cols["h_m"][r], cols["h_s"][r] = g_m, g_s
                if task:
                    _log_task(cols, r, con_m, con_s)
                log.n = r + 1
            if warned:
                log.diverged_warning(warned[0], k + 1)
            if (k + 1) % _CHUNK == 0 or k + 1 == n:
                raise_if_pending()
                if progress is not None:
                    progress(k + 1, n)
    return log.trajectory(complete=True, ticks=n)


def joint_observers(scene: Scene, plant: ArmPlant
               ) -> tuple[list[MomentumObserver], tuple[np.ndarray, np.ndarray] | None]:
    """The human's and the environment's momentum observers (eqs. (5)-(7) per joint) and
    the inertia they believe: None for the arms' own M(q) (then each joint's damping is
    the MJCF's), or with ``[controller.nominal]`` the constant diagonals diag(m̂_m),
    diag(m̂_s) (their damping ĉ_m, ĉ_s), as the paper's observers believe the nominal
    arm."""
    c, dt = scene.controller, scene.sim.tick
    damping, believe = (plant.damping_m, plant.damping_s), None
    if c.nominal is not None:
        (m_m, m_s), damping = blocks.believed(scene, plant.n)
        believe = (np.diag(m_m), np.diag(m_s))
    return [MomentumObserver(damping[0], c.L_h, dt, side=MASTER),
            MomentumObserver(damping[1], c.L_e, dt, side=SLAVE)], believe


def _operator(scene: Scene, plant: ArmPlant) -> tuple:
    """``(profile, push, hand)``: the ``[human]`` profile at every tick, the unit push
    direction, and for an impedance operator ``(K_h, B_h, p0)`` (N/m, N·s/m, the master
    tip where the run starts, m), the profile its target x_d (m along ``push`` from p0;
    ``ArmPlant.hand_force``), else None (the profile is the force in N along ``push``).
    With the hand in joint space (``ArmPlant.joint_hand``): its actuator's ctrl at every
    tick (a torque, or K_h x_d), None, None, as the single-link pair's."""
    op = blocks.operator_params(scene)
    t = np.arange(scene.sim.n_steps) * scene.sim.tick
    if plant.joint_hand:
        return hand_commands(op, t, seed=scene.sim.seed), None, None
    push = unit(plant.params.push, "push")
    if op.kind != "impedance":
        return hand_commands(op, t, seed=scene.sim.seed), push, None
    values = profile_values(op, t, seed=scene.sim.seed, trace=op.trace)
    plant.begin()  # the pose at the start
    return values, push, (op.K_h, op.B_h, plant.tips()[0])


def _joint_torques(torque: Any, name: str, scene: Scene, plant: ArmPlant
                   ) -> np.ndarray | None:
    """``run_jointed``'s ``hand_torque`` or ``env_torque`` (``name``) checked: a float
    array (ticks, n) within the torque bound, or None.

    Raises:
      ArgumentError: not (ticks, n) finite numbers within ``LIMITS["torque"]``.
    """
    if torque is None:
        return None
    shape = (scene.sim.n_steps, plant.n_m if name == "hand_torque" else plant.n)
    try:
        # a copy of its own: the compiled tick takes it by address (compiled_tick.Arrays:
        # C order, writeable), whatever the caller's array is (read-only, Fortran order)
        tau = np.array(torque, dtype=np.float64, order="C")
    except (TypeError, ValueError):
        raise ArgumentError(f"run: {name} = {excerpt(torque)}: expected an array of shape "
                            f"{shape} (a row a tick, a column a joint, N·m)") from None
    if tau.shape != shape or not np.isfinite(tau).all():
        raise ArgumentError(f"run: {name} has shape {tau.shape}"
                            f"{'' if tau.shape != shape else ' and a non-finite value'}; "
                            f"expected {shape} (a row a tick, a column a joint) of finite "
                            "N·m")
    if np.abs(tau).max(initial=0.0) > LIMITS["torque"]:
        raise ArgumentError(f"run: {name} exceeds the torque bound {LIMITS['torque']:g} N·m")
    return tau


def _run_compiled(scene: Scene, plant: ArmPlant,
                  progress: Callable[[int, int], None] | None,
                  tau_h: np.ndarray | None = None, tau_e: np.ndarray | None = None
                  ) -> Trajectory:
    """``run_jointed``'s loop for every kind that ``compiles`` with both arms stacked
    ([master; slave], 2n), its arithmetic in ``compiled_tick``'s compiled calls
    (``tick_*``), each joint's law read off its scalar law (``_compiled_laws``): the same
    numbers as ``run_jointed`` with one scalar law a joint, array for array
    (``tests/test_compiled_tick.py``).  MuJoCo's calls, the channel and the log stay
    here."""
    # Long: the fast path, its set-up (every array the compiled calls write) and the
    # tick, inlined as simulate.run's is; run_jointed is its reference.
    from mj_teleop import compiled_tick as ct

    task = scene.arms.task
    con_m, con_s = (task_controllers(scene, plant, vector=False) if task
                    else jointed_controllers(scene, plant, vector=False))
    nm, nj = plant.n_m, plant.n
    n2 = nm + nj
    n, dt, every = scene.sim.n_steps, scene.sim.tick, scene.sim.log_every
    force, push, hand = _operator(scene, plant)
    impedance, joint_hand = hand is not None, plant.joint_hand
    K_h, B_h, p0 = hand if impedance else (0.0, 0.0, np.zeros(3))
    if joint_hand:  # the hand in joint space: its actuator, its direction, its damping
        push = np.zeros(3)
    act_h, b2_h = plant.act_h, plant.b2_h
    hand_w = plant.hand_w if joint_hand else np.zeros(nm)
    obs, believe = joint_observers(scene, plant)
    M_m, M_s = np.zeros((nm, nm)), np.zeros((nj, nj))  # the arms', from tick_state
    Mo_m, Mo_s = believe if believe is not None else (M_m, M_s)  # the observers'
    alpha = np.concatenate([o.alpha for o in obs])
    one_alpha = 1.0 - alpha
    side = np.concatenate([np.full(o.c.size, o.side) for o in obs])
    damp = np.concatenate([o.c for o in obs])
    laws = (con_m.law, con_s.law) if task else (con_m, con_s)
    lp, ls = _compiled_laws((*laws[0].sides, *laws[1].sides))
    gains = np.full((2, n2), np.nan)  # the K, B in the motors' biases: set at tick 0
    zero2 = np.zeros(n2)
    compensate = bool(plant.params.compensate)
    # arms.computed_torque: each joint's nominal m̂, ĉ stacked; the law's torque, K, B
    computed = bool(plant.params.computed_torque)
    nominal = (np.array(joint_nominal(scene, plant)).reshape(2, n2) if computed
               else np.zeros((2, n2)))
    law = np.zeros((3, n2))
    x0, v0, *_ = plant.begin_stacked()
    # The packets travel as the tick they were sent at (-1: the initial one); their
    # fields are rows of ``hist``, a ring as deep as the constant channel's delay.
    link_s, link_m = make_channel(blocks.link_params(scene), -1, -1)
    inline = isinstance(link_s, ConstantLink) and isinstance(link_m, ConstantLink)
    depth = max(link_s.T, link_m.T) + 1 if inline else n
    # the law entries: the joints, or the task axes (their initial packets the tools')
    hist = np.zeros((depth, len(ct.FIELDS), ls.shape[1]))
    init = np.zeros((len(ct.FIELDS), ls.shape[1]))
    if task:
        start = (con_m.initial_packet(x0[:nm], v0[:nm]), con_s.initial_packet(x0[nm:], v0[nm:]))
        init[0], init[1] = (np.concatenate([pk[f] for pk in start]) for f in (0, 1))
    else:
        init[0], init[1] = x0, v0
    # Two constant delays: the packet held at tick k is tick k - T's (-1, the initial one,
    # before), the links' record a closed form of T (``ConstantLink.record``), so the
    # loop computes it and calls no link.
    T_s, T_m = (link_s.T, link_m.T) if inline else (0, 0)
    tx_s, tx_m = link_s.transmit, link_m.transmit
    log = _Log(scene, plant, (link_s, link_m))
    cols = log.cols
    layout = ct.row_layout(nm, nj, ls.shape[1] // 2 if task else 0)
    buf = np.zeros((scene.sim.n_logged, sum(w for _, w, _ in layout)))
    wall_col, energy_col = cols["wall_x"], cols["channel_energy"]  # tick_advance's
    # MuJoCo's arrays, bound once (views that live as long as the data).
    m, d = plant.model, plant.data
    qvel = d.qvel
    M_full, jac = np.zeros((m.nv, m.nv)), np.zeros((3, m.nv))
    body_m, tip_m = plant.tip_m[0], plant.tip_m[1]()
    ds, wall_geom, dense = plant.dofs_s, plant.wall_geom, plant._dense
    step1, step2, full_m, mj_jac = (mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_fullM,
                                    mujoco.mj_jac)
    tick_begin, tick_advance, tick_substep, tick_contact = (
        ct.tick_begin, ct.tick_advance, ct.tick_substep, ct.tick_contact)
    x_lim, v_lim, u_lim = _BOUNDS["x"], _BOUNDS["v"], _BOUNDS["u"]
    # The tick's state, written in place by the compiled calls.
    x, v, h, x_p, u, f_hat, f_used = (np.zeros(n2) for _ in range(7))
    x_p[:] = x0
    ctrl = zero2.copy()
    work = np.zeros(2)  # the ports' work so far, the plate's displacement now
    f_e, f_wall = np.zeros(nj), np.zeros(3)
    # sim.substeps: the held command's sub-steps, summed as ArmPlant.finish_stacked does
    sub, step = plant.params.substeps, mujoco.mj_step
    one_step = sub == 1  # tick_advance reads the one step's contact itself
    v_p = np.zeros(n2)
    # run_jointed's hand_torque (in place of the operator) and env_torque (besides the
    # wall's; the contact column is then the wall's, kept in touched)
    torqued, env = tau_h is not None, tau_e is not None
    # task space: both tools' 6 × nv Jacobians, read by MuJoCo each tick (_task_arrays);
    # the master's tool is its tip, so the operator's Jᵀ f reads the first's rows
    task_scalars, task_arrays = _task_arrays(scene, plant, con_m, con_s)
    jac6 = task_arrays["jac6"]
    if task:
        jac = jac6[0, :3]
    jac_needed = not (torqued or joint_hand or task)  # the operator's Jᵀ f at the tip
    body_s, tip_s = plant.tip_s[0], plant.tip_s[1]()
    touched = np.zeros(scene.sim.n_logged, dtype=np.int64)  # with env: tick_advance's
    scalars = ct.Arrays.scalars(
        x_lim=x_lim, v_lim=v_lim, u_lim=u_lim, ctrl_limit=CTRL_LIMIT, dt=dt, K_h=K_h,
        B_h=B_h, b2_h=b2_h, wall_q=plant.wall_q, act_h=act_h, sub=sub, compensate=compensate,
        impedance=impedance, joint_hand=joint_hand, torqued=torqued, env=env,
        computed=computed, wall_geom=wall_geom, dense=dense, **task_scalars)
    # Every array the compiled calls take, by address: one argument a call (ct.Arrays,
    # which keeps them alive: bound here for the whole loop).
    arrays = ct.Arrays(
        qpos=d.qpos, qvel=qvel, qfrc_bias=d.qfrc_bias, actuator_force=d.actuator_force,
        d_ctrl=d.ctrl, d_applied=d.qfrc_applied, bias=m.actuator_biasprm, tip_m=tip_m,
        tip_s=tip_s, M_full=M_full, jac=jac,
        q2=plant._q2.astype(np.int64), d2=plant._d2, dm=plant.dofs_m, ds=ds,
        act2=plant._act2, S2=plant._S2, signs=plant.signs, b2=plant._b2_2, x=x, v=v, h=h,
        M_m=M_m, M_s=M_s, Mo_m=Mo_m, Mo_s=Mo_s, x_p=x_p, u=u, work=work,
        f_hat=f_hat, f_used=f_used, ctrl=ctrl, gains=gains, lp=lp, ls=ls, hist=hist,
        init=init, nominal=nominal, law=law, damp=damp, alpha=alpha, one_alpha=one_alpha,
        side=side, force=np.ascontiguousarray(force, dtype=float),
        push=np.array(push, dtype=float), p0=np.array(p0, dtype=float),
        hand_w=np.array(hand_w, dtype=float), hand_acc=np.zeros(2),
        tau_h=tau_h if torqued else np.zeros((1, nm)),
        tau_e=tau_e if env else np.zeros((1, nj)), f_h=np.zeros(nm), f_e=f_e,
        f_tip_h=np.zeros(3), f_wall=f_wall, tips=np.zeros(6), v_p=v_p, ua_sum=np.zeros(n2),
        fe_sum=np.zeros(nj), fw_sum=np.zeros(3), buf=buf, wall_col=wall_col,
        energy_col=energy_col, touched=touched, scalars=scalars, mj=contact_table(m, d),
        **task_arrays)
    table = arrays.table

    def contact() -> None:  # the plate's contact over the step just taken, into f_e, f_wall
        if tick_contact(table):
            f_e[:], f_wall[:] = plant._wall_contact()

    def stop(k: int, code: int) -> None:  # as run_jointed names the tick's first bad value
        log.n = -(-k // every)  # the rows of the ticks before k, every one written
        _unstack(buf, layout, cols, log.n, touched if env else None)
        if code == 1:
            bad = (_first_bad({"x_m": x[:nm], "x_s": x[nm:]}, x_lim)
                   or _first_bad({"v_m": v[:nm], "v_s": v[nm:]}, v_lim))
        elif code == 2:
            bad = _first_bad({"ctrl of the master's motors": ctrl[:nm],
                              "ctrl of the slave's motors": ctrl[nm:]}, CTRL_LIMIT)
        else:
            bad = _first_bad({"u_m": u[:nm], "u_s": u[nm:], "f_h_hat": f_used[:nm],
                              "f_e_hat": f_used[nm:]}, u_lim)
        log.diverged(k, bad)

    with plant.capture_warnings() as warned:
        for k0 in range(0, n, _CHUNK):
            for k in range(k0, min(n, k0 + _CHUNK)):
                # 2. The channel (it moves ticks, not states: known before 1): which
                # tick's packet each side holds now.
                if inline:
                    i_rm = k - T_s if k >= T_s else -1
                    i_rs = k - T_m if k >= T_m else -1
                else:
                    i_rm, i_rs = tx_s(k), tx_m(k)
                # 1. Both arms now, their inertia and bias torques; the packets sent;
                # 3.-4. each joint's command, the operator's force at the master's tip.
                step1(m, d)
                full_m(m, d, M_full)
                if jac_needed:
                    mj_jac(m, d, jac, None, tip_m, body_m)
                if task:
                    mj_jac(m, d, jac6[0, :3], jac6[0, 3:], tip_m, body_m)
                    mj_jac(m, d, jac6[1, :3], jac6[1, 3:], tip_s, body_s)
                code = tick_begin(table, k, i_rm, i_rs)
                if code:
                    stop(k, code)
                step2(m, d)
                # 5. The wall's contact (each sub-step's, their means; with one step
                # tick_advance's own), observers, laws; the kept row.
                if sub > 1:
                    contact()
                    v_p[:] = v
                    for j in range(sub):
                        if j:
                            step(m, d)
                            contact()
                        tick_substep(table, j)
                r = k // every if k % every == 0 else -1
                code = tick_advance(table, k, r, i_rm, i_rs, one_step)
                if code == 4:  # the contact ArmPlant reads (a sparse Jacobian, ...)
                    f_e[:], f_wall[:] = plant._wall_contact()
                    code = tick_advance(table, k, r, i_rm, i_rs, False)
                if code:
                    stop(k, code)
                if warned:
                    log.n = k // every + 1  # the rows of the ticks to k, every one written
                    _unstack(buf, layout, cols, log.n, touched if env else None)
                    log.diverged_warning(warned[0], k + 1)
            raise_if_pending()
            if progress is not None:
                progress(min(n, k0 + _CHUNK), n)
    log.n = scene.sim.n_logged
    _unstack(buf, layout, cols, log.n, touched if env else None)
    return log.trajectory(complete=True, ticks=n)


#: The kinds whose law ``compiled_tick`` computes (tdpa over one of them: ``compiles``).
COMPILED_KINDS = ("smc", "pd", "four_channel", "wave")


def task_controllers(scene: Scene, plant: ArmPlant, vector: bool = True) -> tuple:
    """The scene's ``controller.kind`` per task axis (``arms.coupling = "task"``,
    ``controllers.task``): each axis's gains ``[controller]``'s (N/m, N·s/m), its nominal
    mass and damping the diagonals of Λ and J⁺ᵀ C J⁺ at the start (``arms.task_m_nom``
    when given; the master's its virtual arm's, over α κ), smc and pd over arrays (unless
    ``vector`` is False), any other kind one scalar law an axis; each side a ``TaskSide``
    on the plant's tool."""
    from mj_teleop.controllers import task

    a = scene.arms
    axes = task.axes_index(a.task_axes)
    x_m, _, x_s, *_ = plant.begin()  # the start: its joints and its kinematics
    kin = (lambda: plant.tool_state(+1.0), lambda: plant.tool_state(-1.0))
    m_nom, c_nom = task_nominal(scene, plant)
    params = blocks.joint_controller_params(scene, m_nom, c_nom)
    kind = scene.controller.kind
    laws = (make_vector(kind, params) if vector and kind in VECTOR_KINDS
            else make_jointwise(specs()[kind].make, params))
    offset = (tuple(np.asarray(a.task_offset)[list(axes)]) if a.task_offset else None)
    common = dict(axes=axes, damping=a.task_damping, posture_K=a.posture_K,
                  posture_B=a.posture_B, dt=scene.sim.tick)
    return task.pair(laws, kin, (
        task.TaskParams(q0=tuple(x_m), scale=a.scale, force_scale=a.force_scale,
                        offset=offset, clutch_times=tuple(a.clutch), **common),
        task.TaskParams(q0=tuple(x_s), orientation_K=a.orientation_K,
                        orientation_B=a.orientation_B, **common)))


def task_nominal(scene: Scene, plant: ArmPlant, given: bool = True
                 ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``((m̂_m, m̂_s), (ĉ_m, ĉ_s))``: each task axis's nominal mass and damping on each side
    (``task_controllers``'): the diagonals of Λ and J⁺ᵀ C J⁺ at the pose ``plant.begin``
    read last (the start), ``arms.task_m_nom`` for the masses when given (and ``given``:
    False, the arms' own); the master's its virtual arm's, over α κ."""
    from mj_teleop.controllers import task

    a = scene.arms
    axes = list(task.axes_index(a.task_axes))
    lam, ak = a.task_damping, a.scale * a.force_scale
    nominal = [task.nominal_axes(J[axes], M, c, lam) for (_, J, M, _), c in
               zip((plant.tool_state(+1.0), plant.tool_state(-1.0)),
                   (plant.damping_m, plant.damping_s), strict=True)]
    m_nom = (nominal[0][0] / ak, nominal[1][0])
    c_nom = (nominal[0][1] / ak, nominal[1][1])
    if a.task_m_nom and given:
        m_nom = (np.array(a.task_m_nom), np.array(a.task_m_nom))
    return m_nom, c_nom


def log_task_side(cols: dict[str, np.ndarray], r: int, side: Any, master: bool) -> None:
    """Row ``r`` of one side's task-space columns (``trajectory.TASK_COLUMNS``): its
    ``TaskSide``'s numbers of the tick (the master's with its tool in the slave's
    coordinates, y_m, and its clutch); ``run_jointed`` logs both sides, ``serve`` its
    own."""
    end, f = ("m", "h") if master else ("s", "e")
    cols[f"p_{end}"][r], cols[f"pd_{end}"][r] = side.p, side.pd
    cols[f"F_{f}_hat"][r], cols[f"F_{end}"][r] = side.f_hat, side.force
    cols[f"sigma_{end}"][r] = side.sigma
    if master:
        cols["y_m"][r] = side.offset + side.alpha * side.p
        cols["engaged"][r] = side.engaged


def _log_task(cols: dict[str, np.ndarray], r: int, con_m: Any, con_s: Any) -> None:
    """Row ``r`` of the task-space columns, both sides' (``log_task_side``)."""
    log_task_side(cols, r, con_m, True)
    log_task_side(cols, r, con_s, False)


def compiles(scene: Scene) -> bool:
    """Whether the scene's ``controller.kind`` runs in the compiled tick (``_run_compiled``),
    in joint or in task space: a kind of ``COMPILED_KINDS``, or tdpa over one; any other
    (a user's) runs in ``run_jointed``'s own loop."""
    c = scene.controller
    if c.kind == "tdpa":
        return c.options.base in COMPILED_KINDS
    return c.kind in COMPILED_KINDS


def _task_arrays(scene: Scene, plant: ArmPlant, con_m: Any, con_s: Any
                 ) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """``compiled_tick``'s task-space scalars and arrays (``SCALARS``' and ``ARRAYS``' t_*
    entries, the Jacobians'), read off the ``TaskSide`` pair ``con_m``, ``con_s`` as they
    start: its axes, wrench rows, posture start, held orientation, offset and clutch; in
    joint space flags off and arrays of no size."""
    from mj_teleop import compiled_tick as ct
    from mj_teleop.controllers.task import ENGAGE_RAMP

    m, task = plant.model, scene.arms.task
    nm, n = plant.n_m, plant.n
    scalars = dict.fromkeys(("task", "t_lam", "t_Kp", "t_Bp", "t_Ko", "t_Bo", "t_alpha",
                             "t_kappa", "t_ramp", "t_body_m", "t_body_s"), 0.0)
    if task:
        pm, ps = con_m.params, con_s.params
        scalars.update(task=1.0, t_lam=pm.damping, t_Kp=pm.posture_K, t_Bp=pm.posture_B,
                       t_Ko=ps.orientation_K, t_Bo=ps.orientation_B, t_alpha=con_m.alpha,
                       t_kappa=con_m.kappa, t_ramp=ENGAGE_RAMP, t_body_m=plant.tip_m[0],
                       t_body_s=plant.tip_s[0])
    else:  # every array of no size: the shapes below with no axes, joints or dofs
        nm = n = 0
    d = len(con_m.axes) if task else 0
    rows = [np.asarray(c._rows if task else (), dtype=np.int64) for c in (con_m, con_s)]
    arrays = {"xmat": plant.data.xmat if task else np.zeros((0, 9)),
              "jac6": np.zeros((2, 6, m.nv if task else 0)),
              "J6_m": np.zeros((6, nm)), "J6_s": np.zeros((6, n)), "J_m": np.zeros((d, nm)),
              "J_s": np.zeros((d, n)), "Jp_m": np.zeros((nm, rows[0].size)),
              "Jp_s": np.zeros((n, rows[1].size)),
              "t_axes": np.asarray(con_m.axes if task else (), dtype=np.int64),
              "t_rows_m": rows[0], "t_rows_s": rows[1],
              "t_q0": np.concatenate([con_m._q0, con_s._q0]) if task else np.zeros(0),
              "t_R": np.zeros((2, 3, 3)),
              "t_R0": np.ascontiguousarray(con_s._R0) if task else np.zeros((3, 3)),
              "t_off": con_m.offset.astype(float) if task else np.zeros(0),
              "t_held": np.zeros(d), "t_clutch": np.array([1.0, -1.0]),
              "t_times": np.array(con_m._times if task else (), dtype=float),
              "t_law": np.zeros((len(ct.TASK_ROWS), 2 * d)), "t_sig": np.zeros(2)}
    return scalars, arrays


def _compiled_laws(sides: tuple) -> tuple[np.ndarray, np.ndarray]:
    """``(lp, ls)``: each stacked entry's law as ``compiled_tick`` takes it, its numbers
    (rows ``compiled_tick.LP``) and its state (``LS``) read off ``sides[i]``, the scalar
    law (``controllers.jointwise``'s) of that joint and side."""
    from mj_teleop import compiled_tick as ct
    from mj_teleop.controllers.four_channel import FourChannelSide
    from mj_teleop.controllers.pd import PDController
    from mj_teleop.controllers.smc import SlidingModeController
    from mj_teleop.controllers.tdpa import TDPASide
    from mj_teleop.controllers.wave import (
        WaveObserverPDSide,
        WaveObserverSide,
        WavePDSide,
        WaveSide,
    )

    lp, ls = np.zeros((len(ct.LP), len(sides))), np.zeros((len(ct.LS), len(sides)))
    for i, c in enumerate(sides):
        def put(table: np.ndarray, rows: tuple, i: int = i, **values: float) -> None:
            for key, value in values.items():
                table[rows.index(key), i] = value

        if isinstance(c, TDPASide):
            put(lp, ct.LP, tdpa=2.0 if c.bound else 1.0, b_max=c.b_max, dt=c.dt)
            put(ls, ct.LS, e_in=c.e_in, e_out=c.e_out, td_s=c.s, shed=c._shed)
            c = c.base
        if isinstance(c, SlidingModeController):
            put(lp, ct.LP, kind=ct.KINDS.index("smc"), K=c.K, B=c.B, dt=c.dt,
                ff_theta=c._ff_theta, K_sw=c.K_sw, phi=c.phi, s_theta=c._s_theta,
                m_nom=c.m_nom, c_nom=c.c_nom)
            put(ls, ct.LS, s=c.s, z=c.z, tau=c.tau_ff)
        elif isinstance(c, PDController):
            put(lp, ct.LP, kind=ct.KINDS.index("pd"), K=c.K, B=c.B)
        elif isinstance(c, FourChannelSide):
            put(lp, ct.LP, kind=ct.KINDS.index("four_channel"), K=c.K, B=c.B,
                c_pos=c.c_pos, k_local=c.k_local, k_remote=c.k_remote)
        elif isinstance(c, WaveSide):  # the damper, encoding its command or F̂_e
            obs = isinstance(c, WaveObserverSide)
            put(lp, ct.LP, kind=ct.KINDS.index("wave"), w_mode=1.0 if obs else 0.0, K=0.0,
                B=c.b, a=c.a, k_ref=c.k_ref, k_out=c.k_out, b=c.b,
                k_f=c.k_f if obs else 0.0)
            put(ls, ct.LS, w_in=c.w_in, w_out=c.w_out, s=c.s)
        elif isinstance(c, (WavePDSide, WaveObserverPDSide)):  # the local PD toward x_d
            obs = isinstance(c, WaveObserverPDSide)
            put(lp, ct.LP, kind=ct.KINDS.index("wave"), w_mode=3.0 if obs else 2.0, K=c.K,
                B=c.B, dt=c.dt, a=c.a, k_ref=0.0 if obs else c.k_ref, k_out=c.k_out, b=c.b)
            put(ls, ct.LS, w_in=c.w_in, w_out=c.w_out, s=c.s, started=float(c.started),
                v_d=c.v_d if obs else 0.0)
        else:  # compiles() lets no other through
            raise TypeError(f"no compiled law for {type(c).__name__}")
    return lp, ls


#: The stacked pieces' columns: [master; slave].
_PAIRS = {"x": ("x_m", "x_s"), "v": ("v_m", "v_s"), "u": ("u_m", "u_s"),
          "f_hat": ("f_h_hat", "f_e_hat"), "s": ("s_m", "s_s"), "h": ("h_m", "h_s")}


def _unstack(buf: np.ndarray, layout: list[tuple[str, int, int]],
             cols: dict[str, np.ndarray], rows: int, touching: np.ndarray | None = None
             ) -> None:
    """The buffer's first ``rows`` rows into the log's columns (``compiled_tick.row_layout``:
    a stacked piece split at the master's share), and ``contact`` from f_e (from
    ``touching`` with an environment torque, which f_e then holds too)."""
    at = 0
    for name, width, share in layout:
        block = buf[:rows, at:at + width]
        at += width
        if name in _PAIRS:
            cols[_PAIRS[name][0]][:rows] = block[:, :share]
            cols[_PAIRS[name][1]][:rows] = block[:, share:]
        elif cols[name].ndim == 1:  # σ_min, the clutch: one entry a row
            cols[name][:rows] = block[:, 0]
        else:
            cols[name][:rows] = block
    cols["contact"][:rows] = (cols["f_e"][:rows].any(axis=1) if touching is None
                              else touching[:rows] != 0)


def _first_bad(values: dict[str, np.ndarray], bound: float) -> tuple[str, float] | None:
    """The first entry that is not finite or not within ``bound``, named ``name[j]``
    (None: every entry is; so ``_first_bad(a) or _first_bad(b)`` names the first of
    either)."""
    for name, v in values.items():
        ok = np.isfinite(v) & (np.abs(v) < bound)
        if not ok.all():
            j = int(np.flatnonzero(~ok)[0])
            return f"{name}[{j}]", float(v[j])
    return None


class _Log(RunLog):
    """The kept ticks in preallocated columns: per-joint ones (rows, n), Cartesian ones
    (rows, 3), in task space (``arms.coupling = "task"``) each side's own joints and
    the axes (``trajectory.Widths``); ``n`` rows written so far."""

    def __init__(self, scene: Scene, plant: ArmPlant, links: tuple):
        n_m, n_s = plant.n_m, plant.n
        self.scene, self.n_joints, self.links = scene, n_s, links
        self.every = scene.sim.log_every
        rows = scene.sim.n_logged
        d = len(scene.arms.task_axes) if scene.arms.task else 0
        names = (*COLUMNS[1:], *ARM_COLUMNS, *(TASK_COLUMNS if d else ()))
        wide = Widths(n_m, n_s, d) if d else (n_s,)
        self.cols: dict[str, np.ndarray] = {}
        for name in names:
            if name.startswith(("delay_", "fresh_")):
                continue
            self.cols[name] = np.zeros(column_shape(name, rows, wide),
                                       dtype=bool if name in BOOL_COLUMNS else float)
        self.n = 0

    def trajectory(self, complete: bool, ticks: int) -> Trajectory:
        """The rows so far as a ``Trajectory``, with the channel's columns and packets."""
        n, dt = self.n, self.scene.sim.tick
        cols = {"t": (np.arange(n) * self.every) * dt}
        cols.update({name: col[:n].copy() for name, col in self.cols.items()})
        chan, packets = channel_columns(self.links, ticks, self.every, dt)
        cols.update({c: v[:n] for c, v in chan.items()})
        return Trajectory(columns=cols, scene_toml=to_toml(self.scene), complete=complete,
                          packets=packets)

