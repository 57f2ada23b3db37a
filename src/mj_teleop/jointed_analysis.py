"""The n-joint loop linearised where a run is (issue 19): MuJoCo's numbers for
``analysis.jointed``.

``linearised_loop(scene, traj, k)`` puts a fresh ``ArmPlant`` at the run's
state at kept tick ``k`` and reads there what the linear loop needs
(``ArmPlant.operating_point``: each arm's inertia, the contact's normal
Jacobian, the geometric stiffness of the forces held at that tick), with the
plate's mass, damper and spring and the gains and nominal arm the run's
controllers used.

``jointed_verdict`` says what the linearisation can say: the rightmost roots and
whether the loop grows, or why it gives no verdict (a kind it does not model, the
nominal inertia not the arm's, the run not at rest at that tick).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mj_teleop.analysis import TwoPortParams
from mj_teleop.analysis.jointed import (
    JOINTED_KINDS,
    ContactRows,
    JointedLoop,
    TaskMaps,
    sampled_map,
    sampled_roots,
)
from mj_teleop.scene import Scene, blocks
from mj_teleop.simulate_jointed import arm_plant
from mj_teleop.trajectory import Trajectory

__all__ = ["GROWTH_FACTOR", "REST_DRIFT", "REST_SWING", "REST_WINDOW", "SLIDE", "SLIP",
           "SLOW_MODE", "JointTwoPorts", "JointedVerdict", "OwnLoop",
           "analysis_tick", "check_joint_map_key", "four_channel_gains", "free_growth",
           "free_loop", "joint_maps", "joint_numbers", "joint_twoport", "joint_twoports",
           "jointed_verdict", "linearised_loop", "own_loop", "refuse_growing_free_loop",
           "rest_point", "start_arms", "wave_config"]


def linearised_loop(scene: Scene, traj: Trajectory, k: int) -> JointedLoop:
    """The scene's n-joint loop linearised at the run's kept tick ``k`` (module docstring)."""
    return _linearised(scene, traj, k)[0]


#: The columns a linearisation reads at its rest point (``rest_point``).
_REST_COLUMNS = ("x_m", "x_s", "wall_x", "u_m", "u_s", "h_m", "h_s", "f_h", "f_tip_h",
                 "f_tip_e", "F_m", "F_s", "f_h_hat", "f_e_hat")


def rest_point(traj: Trajectory, k: int) -> Any:
    """The run's rest point at kept tick ``k``: each column the linearisation reads (the
    poses, the plate, the torques and forces held, the estimates; ``_REST_COLUMNS``) as
    its mean over the ``REST_WINDOW`` before, so an oscillation about it averages out
    (``stylus_openarm`` pd with B_m = 2 N·s/m: its contact force swings 4.5 N over the
    last second, and the roots at single ticks spread from -0.074 to -0.054 1/s, the
    mean's -0.0652 against the run's -0.0654), ``contact`` the slave's at ``k``."""
    from types import SimpleNamespace

    t = traj.t
    window = (t > t[k] - REST_WINDOW) & (t <= t[k])
    cols = {c: np.asarray(traj.columns[c])[window].mean(axis=0) for c in _REST_COLUMNS
            if c in traj.columns}
    return SimpleNamespace(**cols, contact=bool(traj.contact[k]))


def _linearised(scene: Scene, traj: Trajectory, k: int) -> tuple[JointedLoop, Any]:
    """``linearised_loop`` and the ``OperatingPoint`` it was read from (one reading), at
    the run's rest point at kept tick ``k`` (``rest_point``)."""
    rest = rest_point(traj, k)
    if scene.arms.task:
        return _linearised_task(scene, rest)
    plant = arm_plant(scene, visuals=False)
    start = plant.begin()
    m_nom = (np.diag(start[5]).copy(), np.diag(start[6]).copy())
    torques = (rest.u_m + rest.h_m, rest.u_s + rest.h_s, rest.f_h)
    op = plant.operating_point(rest.x_m, rest.x_s, float(rest.wall_x), rest.f_tip_h,
                               rest.f_tip_e if rest.contact else None, torques)
    M_m, M_s, J_n, K_gm, K_gs = op.M_m, op.M_s, op.J_n, op.K_gm, op.K_gs
    c, gains, w = scene.controller, blocks.joint_gains(scene), scene.wall
    nom_m, nom_s = (scene.arms.m_nom, scene.arms.m_nom) if scene.arms.m_nom else m_nom
    return JointedLoop(
        kind=c.kind, M_m=M_m, M_s=M_s, D_m=np.diag(plant.damping_m),
        D_s=np.diag(plant.damping_s), K_m=np.asarray(gains["K_m"]),
        B_m=np.asarray(gains["B_m"]), K_s=np.asarray(gains["K_s"]),
        B_s=np.asarray(gains["B_s"]), T1=scene.channel.T1, T2=scene.channel.T2,
        K_gm=K_gm, K_gs=K_gs, J_n=J_n, wall=(w.mass, w.damping, w.stiffness),
        theta_m=c.theta_m, theta_s=c.theta_s, kappa_m=c.K1 / c.phi, kappa_s=c.K2 / c.phi,
        m_nom_m=np.asarray(nom_m, dtype=float), m_nom_s=np.asarray(nom_s, dtype=float),
        c_nom_m=plant.damping_m.copy(), c_nom_s=plant.damping_s.copy(),
        L_h=c.L_h, L_e=c.L_e, channels=four_channel_gains(c.options),
        wave=wave_config(c.options),
        rows=ContactRows(*op.rows) if op.rows is not None else None,
        computed_torque=scene.arms.computed_torque,
        **(_inertia_stiffness(plant, rest, (np.asarray(nom_m, dtype=float),
                                            np.asarray(nom_s, dtype=float)))
           if scene.arms.computed_torque else {})), op


def _linearised_task(scene: Scene, rest: Any) -> tuple[JointedLoop, Any]:
    """``_linearised`` of arms coupled in task space (issue 32): each side's ``TaskSide``
    as the run made it (its start posture and orientation, its nominal axes), its task
    layer linearised at the run's rest point ``rest`` (``rest_point``;
    ``TaskSide.linearised``: the law's force and the joints' estimate held there), the
    arms' own numbers read there as joint by joint (``ArmPlant.operating_point``), the
    law's gains one an axis."""
    from mj_teleop.simulate_jointed import task_controllers, task_nominal

    plant = arm_plant(scene, visuals=False)
    plant.begin()
    m_nom, c_nom = task_nominal(scene, plant)
    sides = task_controllers(scene, plant)
    x = [np.asarray(rest.x_m, dtype=float), np.asarray(rest.x_s, dtype=float)]
    wall_x = float(rest.wall_x)

    def pose(i: int):
        def put(q: np.ndarray) -> None:
            plant.set_pose(*((q, x[1]) if i == 0 else (x[0], q)), wall_x)
            plant.begin()
        return put

    maps = tuple(TaskMaps(*side.linearised(x[i], force, f_hat, pose(i)))
                 for i, (side, force, f_hat) in enumerate(
                     ((sides[0], rest.F_m, rest.f_h_hat), (sides[1], rest.F_s, rest.f_e_hat))))
    torques = (rest.u_m + rest.h_m, rest.u_s + rest.h_s, rest.f_h)
    op = plant.operating_point(x[0], x[1], wall_x, rest.f_tip_h,
                               rest.f_tip_e if rest.contact else None, torques)
    c, w, d = scene.controller, scene.wall, len(scene.arms.task_axes)
    gains = {key: np.full(d, float(getattr(c, key))) for key in ("K_m", "B_m", "K_s", "B_s")}
    return JointedLoop(
        kind=c.kind, M_m=op.M_m, M_s=op.M_s, D_m=np.diag(plant.damping_m),
        D_s=np.diag(plant.damping_s), **gains, T1=scene.channel.T1, T2=scene.channel.T2,
        K_gm=op.K_gm, K_gs=op.K_gs, J_n=op.J_n, wall=(w.mass, w.damping, w.stiffness),
        theta_m=c.theta_m, theta_s=c.theta_s, kappa_m=c.K1 / c.phi, kappa_s=c.K2 / c.phi,
        m_nom_m=np.asarray(m_nom[0], dtype=float), m_nom_s=np.asarray(m_nom[1], dtype=float),
        c_nom_m=np.asarray(c_nom[0], dtype=float), c_nom_s=np.asarray(c_nom[1], dtype=float),
        L_h=c.L_h, L_e=c.L_e, channels=four_channel_gains(c.options),
        wave=wave_config(c.options),
        rows=ContactRows(*op.rows) if op.rows is not None else None, task=maps), op


#: Central-difference step (rad) of the inertia's derivative (``_inertia_stiffness``).
_DQ = 1e-6


def _inertia_stiffness(plant: Any, rest: Any, m_nom: tuple[np.ndarray, np.ndarray]
                       ) -> dict[str, np.ndarray]:
    """``{"K_pm": ..., "K_ps": ...}``: with computed torque, -∂(M(q) M̂⁻¹ u*)/∂q of each
    arm at the run's rest point ``rest`` (``rest_point``; ``analysis.jointed``'s K_P), u*
    the law's torque there; M by central differences (``_DQ``), the master's in its
    coordinates."""
    x = [np.asarray(rest.x_m, dtype=float), np.asarray(rest.x_s, dtype=float)]
    u = (np.asarray(rest.u_m, dtype=float), np.asarray(rest.u_s, dtype=float))
    n = plant.n
    out = [np.zeros((n, n)), np.zeros((n, n))]
    for i in range(2):
        for j in range(n):
            M = []
            for h in (_DQ, -_DQ):
                pose = [x[0].copy(), x[1].copy()]
                pose[i][j] += h
                plant.set_pose(pose[0], pose[1], float(rest.wall_x))
                M.append(plant.begin()[5 + i].copy())
            out[i][:, j] = -((M[0] - M[1]) / (2 * _DQ)) @ (u[i] / m_nom[i])
    plant.set_pose(x[0], x[1], float(rest.wall_x))
    return {"K_pm": out[0], "K_ps": out[1]}


def four_channel_gains(options: Any) -> tuple[float, float, float, float, float, float]:
    """(C1, ..., C6) of a four_channel scene's ``[controller]`` (its defaults for any other
    kind: ``JointedLoop.channels`` is read by four_channel only)."""
    from mj_teleop.controllers.four_channel import FourChannelConfig

    o = options if isinstance(options, FourChannelConfig) else FourChannelConfig()
    return (o.C1, o.C2, o.C3, o.C4, o.C5, o.C6)


def wave_config(options: Any) -> tuple[float, float, str, str, str]:
    """(b, filter_cutoff, local, master_local, force) of a wave scene's ``[controller]``
    (its defaults for any other kind: ``JointedLoop.wave`` is read by wave only)."""
    from mj_teleop.controllers.wave import WaveConfig

    o = options if isinstance(options, WaveConfig) else WaveConfig()
    return (o.b, o.filter_cutoff, o.local, o.master_local, o.force)


def joint_numbers(scene: Scene, params: Any, M_m: np.ndarray, M_s: np.ndarray,
                  c_m: np.ndarray, c_s: np.ndarray, i: int) -> dict[str, float | None]:
    """Joint i's two-port numbers by scene key, as ``blocks.numbers`` gives the
    single-link pair's (what ``joint_twoport`` is made of and a stability map varies):
    ``plant.*`` the joint's arm (the arms' M_ii at the start and its damping c_i, or its
    nominal arm with ``arms.computed_torque``), ``controller.nominal.*`` the nominal arm
    and ``controller.*`` the gains, L, θ, K_sw and φ of its ``ControllerParams``
    (``params``, ``blocks.joint_controller_params``); the scene's delays."""
    m, s = params.master, params.slave
    arm = ((m.m_nom, m.c_nom, s.m_nom, s.c_nom) if scene.arms.computed_torque
           else (float(M_m[i, i]), float(c_m[i]), float(M_s[i, i]), float(c_s[i])))
    return {"plant.m_m": arm[0], "plant.c_m": arm[1], "plant.m_s": arm[2],
            "plant.c_s": arm[3], "controller.K_m": m.K, "controller.B_m": m.B,
            "controller.K_s": s.K, "controller.B_s": s.B, "controller.L_h": m.L,
            "controller.L_e": s.L, "controller.theta_m": m.theta,
            "controller.theta_s": s.theta, "controller.K1": m.K_sw, "controller.K2": s.K_sw,
            "controller.phi": params.phi, "channel.T1": scene.channel.T1,
            "channel.T2": scene.channel.T2, "controller.nominal.m_m": m.m_nom,
            "controller.nominal.c_m": m.c_nom, "controller.nominal.m_s": s.m_nom,
            "controller.nominal.c_s": s.c_nom}


def joint_twoport(scene: Scene, params: Any, M_m: np.ndarray, M_s: np.ndarray,
                  c_m: np.ndarray, c_s: np.ndarray, i: int) -> TwoPortParams:
    """Joint i as section 4's one-joint two-port: the arms M_ii (the diagonal at the
    start) and their damping c_i, the nominal arm, gains, θ, κ = K_sw/φ of its
    ``ControllerParams`` (``params``, ``blocks.joint_controller_params``), the delays
    (``joint_numbers``, made into ``TwoPortParams`` as the single-link pair's are).

    The momentum observers see the true M; the two-port's observers see the nominal arm,
    so with ``arms.m_nom`` unlike M_ii the observer rows differ too.  With
    ``arms.computed_torque`` the joint is its nominal arm (m̂_i, ĉ_i), exactly for the
    loop's own motion; an outside torque at joint i still enters its arm as m̂_i (M⁻¹)_ii
    of itself (the observer sees all of it), which the two-port does not hold."""
    return blocks.twoport_from_numbers(joint_numbers(scene, params, M_m, M_s, c_m, c_s, i),
                                       scene.controller.options)


def free_loop(scene: Scene, params: list, M_m: np.ndarray, M_s: np.ndarray,
              c_m: np.ndarray, c_s: np.ndarray) -> JointedLoop:
    """The n-joint loop in free motion about the start (no wall, no held force): the
    full M, the joints' damping and the laws' numbers ``params`` (one a joint)."""
    c = scene.controller

    def side(name: str, key: str) -> np.ndarray:
        return np.array([getattr(getattr(p, name), key) for p in params])

    return JointedLoop(
        kind=c.kind, M_m=M_m, M_s=M_s, D_m=np.diag(c_m), D_s=np.diag(c_s),
        K_m=side("master", "K"), B_m=side("master", "B"), K_s=side("slave", "K"),
        B_s=side("slave", "B"), T1=scene.channel.T1, T2=scene.channel.T2,
        theta_m=c.theta_m, theta_s=c.theta_s, kappa_m=c.K1 / c.phi, kappa_s=c.K2 / c.phi,
        m_nom_m=side("master", "m_nom"), m_nom_s=side("slave", "m_nom"),
        c_nom_m=side("master", "c_nom"), c_nom_s=side("slave", "c_nom"),
        L_h=c.L_h, L_e=c.L_e, channels=four_channel_gains(c.options),
        wave=wave_config(c.options), computed_torque=scene.arms.computed_torque)


def free_growth(loop: JointedLoop, dt: float) -> float:
    """The sampled loop's rightmost root's real part (1/s, ``analysis.jointed.
    sampled_roots``), its drift (s = 0: the arms' common position) left out."""
    return max((r.real for r in sampled_roots(loop, dt, 8) if abs(r) > 1e-6),
               default=math.nan)


@dataclass(frozen=True)
class JointTwoPorts:
    """``joint_twoports``: each paired joint as section 4's two-port, and the n-joint loop
    those two-ports leave out.

    ``names``: the slave's joints; ``analyses``: one ``SceneAnalysis`` a joint (the
    hybrid matrix (29), Llewellyn's criteria, Z_t (30), its free loop); ``free_growth``:
    the rightmost root's real part (1/s) of the n-joint free loop about the start, the
    full M and the tick (``free_loop``, ``free_growth``), NaN for a kind
    ``analysis.jointed`` does not write or delays under one tick.
    """

    names: tuple[str, ...]
    analyses: tuple[Any, ...]
    free_growth: float


def start_arms(scene: Scene) -> tuple[Any, list, tuple]:
    """``(plant, params, (M_m, M_s, c_m, c_s))``: a fresh ``ArmPlant`` of the scene at its
    start, each paired joint's ``TwoPortParams`` (its gains, and the arms' M_ii and
    damping there as its arm), and the arms' inertia (n, n) and joint damping (n,).
    Refuses a scene coupled in task space (``blocks.joint_space_only``)."""
    blocks.joint_space_only(scene, "analyze")
    plant = arm_plant(scene, visuals=False)
    start = plant.begin()
    M_m, M_s = start[5].copy(), start[6].copy()
    c_m, c_s = plant.damping_m, plant.damping_s
    params = blocks.joint_controller_params(scene, (np.diag(M_m).copy(), np.diag(M_s).copy()),
                                            (c_m, c_s))
    return plant, params, (M_m, M_s, c_m, c_s)


def joint_twoports(scene: Scene, w: np.ndarray, model: str, delay: str = "nominal"
                   ) -> JointTwoPorts:
    """Each paired joint i in free motion as section 4's two-port (``joint_twoport``: the
    arms' M_ii and damping at the start, its gains and nominal arm), analysed as
    ``analyze`` analyses the single-link pair over ``w`` (rad/s) with ``model``: a torque
    source for the operator, no wall (in contact the wall couples the joints: that is
    ``jointed_verdict``'s).  The joints decouple exactly only if the arms' inertia is
    diagonal; ``free_growth`` is the coupled loop's (``JointTwoPorts``).  ``delay``:
    which constant delay stands for the channel (``analysis.delays.DELAY_CHOICES``)."""
    from mj_teleop.analysis import Loads, analyze
    from mj_teleop.scene.analysis import analysis_delays, channel_varies_in

    plant, params, (M_m, M_s, c_m, c_s) = start_arms(scene)
    T1, T2 = analysis_delays(scene, delay)
    free = Loads(hand=None, held=0.0, wall_enabled=False, wall_angle=0.0, wall_mass=0.0,
                 wall_damping=0.0, wall_stiffness=0.0, link_length=1.0)
    names = tuple(plant.arms.slave_joints)
    analyses = []
    for i, name in enumerate(names):
        tp = dataclasses.replace(joint_twoport(scene, params[i], M_m, M_s, c_m, c_s, i),
                                 T1=T1, T2=T2)
        analyses.append(analyze(tp, free, w, model, name=f"{scene.name}, joint {i} ({name})",
                                path=str(scene.path) if scene.path else None, delay=delay,
                                varying=channel_varies_in(scene)))
    growth = math.nan
    if (scene.controller.kind in JOINTED_KINDS
            and min(scene.T1_ticks, scene.T2_ticks) >= 1):
        growth = free_growth(free_loop(scene, params, M_m, M_s, c_m, c_s), scene.sim.tick)
    return JointTwoPorts(names, tuple(analyses), float(growth))


def check_joint_map_key(scene: Scene, key: str, flag: str) -> None:
    """``SceneError`` for a key ``joint_maps`` does not vary: the arm's own numbers
    (``plant.*``, ``controller.nominal.*``), which on arms with many joints are MuJoCo's."""
    from mj_teleop.errors import SceneError

    if key.startswith(("plant.", "controller.nominal.")):
        raise SceneError(f"{flag} = {key!r}: on arms with many joints (arms.model = "
                         f"{scene.arms.model!r}) each joint's arm is MuJoCo's, not a scene "
                         "key: map a [channel] or [controller] key")


def joint_maps(scene: Scene, x_key: str, x: np.ndarray, y_key: str, y: np.ndarray,
               w: np.ndarray, model: str) -> tuple[Any, ...]:
    """Each paired joint's stability map (``analysis.maps.StabilityMap``): Llewellyn's
    verdict over a grid of two scene keys on joint i's two-port (``joint_numbers``), as
    ``scene.analysis.stability_map`` maps the single-link pair's; a key sets its number
    on every joint.  The arm's own numbers are MuJoCo's: ``plant.*`` and
    ``controller.nominal.*`` are not axes here (``arms.m_nom`` is the nominal arm).

    Raises:
      SceneError: such a key, or one ``stability_map`` refuses.
    """
    from mj_teleop.scene.analysis import numbers_map

    check_joint_map_key(scene, x_key, "x_key")
    check_joint_map_key(scene, y_key, "y_key")
    _, params, arms = start_arms(scene)
    return tuple(numbers_map(joint_numbers(scene, params[i], *arms, i),
                             scene.controller.options, x_key, x, y_key, y, w, model)
                 for i in range(len(params)))


#: A rest point: over the two ``REST_WINDOW``-second windows before the tick, each
#: joint's mean angle moves at most ``REST_DRIFT`` (rad/s; an oscillation averages out),
#: and its velocity swings at most ``REST_SWING`` (rad/s: the oscillation the roots
#: describe, small enough to be linear).
REST_WINDOW = 1.0
REST_DRIFT = 0.01
REST_SWING = 1.0
#: A real root's motion is a slide when the slave's contact point moves along the plate's
#: normal by less than this fraction of its motion (|J_n q_s| / (|J_n| |q_s|)).
SLIDE = 0.1
#: A contact point whose friction force is past this fraction of μ f_n may slide: the
#: linearisation, which holds it, gives no verdict.
SLIP = 0.9
#: A real root this close to 0 (1/s) is the slow slide of the slave along a frictionless
#: wall (and the master with it): its sign is below what the linearisation resolves.
SLOW_MODE = 0.02


@dataclass(frozen=True)
class JointedVerdict:
    """What the linearised loop says at one tick.

    ``roots``: its rightmost roots (Im ≥ 0, 1/s + rad/s·j); ``oscillation``: the rightmost
    one with Im > 1 rad/s, whose real part is the rate its oscillation grows (> 0) or
    decays at; ``grows``: True, False, or None with ``reason`` (no verdict).  A real
    root within ``SLOW_MODE`` of 0 is the slide along the wall: listed, not judged.
    """

    roots: tuple[complex, ...]
    grows: bool | None
    oscillation: complex | None = None
    reason: str = ""


def analysis_tick(scene: Scene, traj: Trajectory, at: float | None = None) -> int:
    """The kept tick to linearise at: the one at (or just before) ``at`` s; by default
    the tick before the operator's release (a step or ramp with ``t_stop`` in the run),
    else the run's last."""
    h = scene.human
    if at is None:
        release = h.profile in ("step", "ramp") and 0 < h.t_stop < scene.sim.duration
        at = h.t_stop - 2 * scene.sim.tick if release else float(traj.t[-1])
    return max(0, int(np.searchsorted(traj.t, at, side="right")) - 1)


def jointed_verdict(scene: Scene, traj: Trajectory, k: int) -> JointedVerdict:
    """The linearised loop's verdict at kept tick ``k``, or no verdict and why: what it
    does not model (``unmodelled``: a kind, a channel that is not constant, a delay under
    one tick; a task-space clutch released there or just engaged); the arms not at rest
    there (the linearisation is about a rest point); smc's sliding variables out of the
    boundary layer over the second before (sat is not linear there).  The roots are those of
    the sampled loop (``analysis.jointed.sampled_roots``: the control tick's own map,
    as MuJoCo integrates it); a real root right of ``SLOW_MODE`` grows."""
    c = scene.controller
    reason = unmodelled(scene) or _clutch_reason(scene, traj, k)
    if reason:
        return JointedVerdict((), None, reason=reason)
    t, w = traj.t, REST_WINDOW
    last = (t > t[k] - w) & (t <= t[k])
    prior = (t > t[k] - 2 * w) & (t <= t[k] - w)
    x = np.concatenate([traj.x_m, traj.x_s], axis=1)
    v = np.concatenate([traj.v_m[last], traj.v_s[last]], axis=1)
    drift = (float(np.abs(x[last].mean(axis=0) - x[prior].mean(axis=0)).max()) / w
             if prior.any() else np.inf)
    swing = float(np.abs(v).max())
    if drift > REST_DRIFT or swing > REST_SWING:
        return JointedVerdict((), None, reason=(
            f"the arms drift at {drift:.3g} rad/s (their mean angles over the {w:g} s "
            f"windows before) and swing up to {swing:.3g} rad/s there: not a rest point to "
            f"linearise about (at most {REST_DRIFT:g} and {REST_SWING:g})"))
    if c.kind == "smc":
        before = (traj.t > traj.t[k] - 1.0) & (traj.t <= traj.t[k])
        layer = max(np.abs(traj.s_m[before]).max(), np.abs(traj.s_s[before]).max()) / c.phi
        if layer >= 1.0:
            return JointedVerdict((), None, reason=(
                f"the sliding variables reach {layer:.3g} phi in the second before: out of "
                "the boundary layer, sat(s/phi) is not the linear gain kappa there"))
    loop, op = _linearised(scene, traj, k)
    if op.slip > SLIP:
        return JointedVerdict((), None, reason=(
            f"a contact point's friction is at {op.slip:.3g} of mu f_n (more than {SLIP:g}): "
            "it may slide, and the linearisation holds it"))
    held = 0 if loop.G is None else loop.G.shape[0]
    # each held motion is one more root at s = 0 (its position kept): one is listed
    roots = sampled_roots(loop, scene.sim.tick, 8 + held)
    zeros = [r for r in roots if abs(r) < 1e-6]
    roots = tuple([r for r in roots if abs(r) >= 1e-6] + zeros[:1])
    roots = tuple(sorted(roots, key=lambda r: -r.real)[:8])
    real = [r for r in roots if r.imag <= 1.0 and r.real > SLOW_MODE]
    slides = _slides(loop, scene.sim.tick, real)
    if slides:
        return JointedVerdict(roots, None, reason=(
            f"the slave slides along the plate: a real root at {slides[0].real:.3g} 1/s "
            f"moves it within {SLIDE:g} of tangent to the plate, a motion the contact's "
            "geometry (how the hand rolls and slides, not the linearisation) decides"))
    waves = [r for r in roots if r.imag > 1.0]
    if real:
        return JointedVerdict(roots, True, waves[0] if waves else None)
    if not waves:
        return JointedVerdict(roots, None, reason="no oscillatory root located")
    return JointedVerdict(roots, bool(waves[0].real > 0), waves[0])


def _clutch_reason(scene: Scene, traj: Trajectory, k: int) -> str:
    """Why a task-space run's clutch (``arms.clutch``) gives no linearisation at kept
    tick ``k``, or "": released there (the master's law is off, the sides uncoupled), or
    engaged within ``controllers.task.ENGAGE_RAMP`` before (its force still blended in)."""
    if not (scene.arms.task and scene.arms.clutch):
        return ""
    from mj_teleop.controllers.task import ENGAGE_RAMP

    t, engaged = traj.t, np.asarray(traj.engaged, dtype=bool)
    if not engaged[k]:
        return (f"the clutch is released at t = {t[k]:g} s (arms.clutch): the master's law "
                "is off there, and the linearised loop couples the sides")
    window = (t > t[k] - ENGAGE_RAMP) & (t <= t[k])
    if not engaged[window].all():
        return (f"the clutch engaged within {ENGAGE_RAMP:g} s before t = {t[k]:g} s "
                "(arms.clutch): the master's force is still being blended in there")
    return ""


def _slides(loop: JointedLoop, dt: float, roots: list[complex]) -> list[complex]:
    """Those of ``roots`` whose mode of the sampled map moves the slave along the plate
    (``SLIDE``): its eigenvector's slave joints q_s barely load the contact's normal.
    The map is decomposed once, and only when there is a root to classify."""
    if loop.J_n is None or not roots:
        return []
    A, _ = sampled_map(loop, dt)
    lam, vecs = np.linalg.eig(A)
    n_m, n, norm_j = loop.n_m, loop.n, float(np.linalg.norm(loop.J_n))
    out = []
    for root in roots:
        j = int(np.argmin(np.abs(lam - np.exp(root * dt))))
        q_s = np.real(vecs[n_m:n_m + n, j])
        scale = norm_j * float(np.linalg.norm(q_s))
        if scale > 0 and abs(float(loop.J_n @ q_s)) < SLIDE * scale:
            out.append(root)
    return out


@dataclass(frozen=True)
class OwnLoop:
    """The scene's own-loop verdict where its run rests (``own_loop``), for any arms.

    ``verdict``: ``jointed_verdict``'s at the kept tick at ``at`` s (``at`` None when no
    run was made, or the run diverged: ``verdict.reason`` says which, and a divergence
    grows); ``contact``: the slave in contact there.
    """

    verdict: JointedVerdict
    at: float | None = None
    contact: bool | None = None

    def to_json_dict(self) -> dict[str, Any]:
        """``stability.json``'s own-loop entries (the same keys for every arm)."""
        v = self.verdict
        osc = v.oscillation
        return {"model": "sampled", "at": self.at, "contact": self.contact,
                "grows": v.grows, "reason": v.reason,
                "oscillation": None if osc is None else [osc.real, osc.imag],
                "roots": [[r.real, r.imag] for r in v.roots]}


def own_loop(scene: Scene, at: float | None = None, progress: Any = None) -> OwnLoop:
    """The scene's own loop linearised where its run rests, for every arm: the run (the
    paper's pair through its n = 1 case, ``paper_pair.n_joint_case``, as ``run`` runs
    it), the kept tick ``analysis_tick(scene, traj, at)``
    and ``jointed_verdict`` there (the control tick's sampled map with MuJoCo's contact
    rows).  What the linearisation cannot model is said without simulating
    (``unmodelled``).  ``progress``: the run's, as ``run``'s."""
    from mj_teleop.paper_pair import n_joint_case
    from mj_teleop.simulate import run_or_diverged

    reason = unmodelled(scene)
    if reason:
        return OwnLoop(JointedVerdict((), None, reason=reason))
    with n_joint_case(scene) as arms:
        traj, diverged = run_or_diverged(arms, progress=progress)
        if diverged is not None:
            return OwnLoop(JointedVerdict((), True, reason=f"the run diverged: {diverged}"))
        k = analysis_tick(arms, traj, at)
        return OwnLoop(jointed_verdict(arms, traj, k), float(traj.t[k]),
                       bool(traj.contact[k]))


def unmodelled(scene: Scene) -> str:
    """Why the sampled loop (``analysis.jointed``) does not model the scene, or "": a
    kind it does not write, a channel that is not two constant delays, a delay under one
    control tick, and observers that believe another inertia (``[controller.nominal]``)."""
    c = scene.controller
    if c.kind not in JOINTED_KINDS:
        return (f"controller.kind = {c.kind!r}: the linearised loop is written for "
                f"{', '.join(JOINTED_KINDS)}")
    if not np.all(np.asarray(scene.channel.model) == "constant"):
        return "the channel is not constant: no fixed delays"
    if min(scene.T1_ticks, scene.T2_ticks) < 1:
        return "a delay under one control tick: the sampled loop holds at least one"
    if c.nominal is not None:
        return ("[controller.nominal]: the observers believe another inertia (m̂, not the "
                "arm's M(q)), which the linearised loop does not take yet")
    return ""


#: An identification is refused when its free loop would grow more than this factor over
#: the experiment's length (``refuse_growing_free_loop``).
GROWTH_FACTOR = 10.0


def refuse_growing_free_loop(scene: Scene, duration: float, growth: float | None = None
                             ) -> None:
    """Refuse, before anything is simulated, an identification whose free loop (the wall
    off, the slave free, the operator a torque source: ``identify``'s experiments, each
    ``duration`` s) grows more than ``GROWTH_FACTOR`` over an experiment: it has no
    frequency response to measure.  ``growth``: the sampled free loop's rightmost root
    (1/s, ``free_growth``), computed here if not given, on the paper's pair through its
    n = 1 case.  Not checked where the sampled loop does not model the scene
    (``unmodelled``: a varying channel, among others).  (``paper_table2``'s grows at
    +0.0038 1/s: 1.15x over ``paper --quick``'s Fig. 6 experiment, 6.6x over the full
    one's 503 s; measured, as the paper does.  ``planar2_wall``'s, +0.183 1/s, is
    7.6e39x over the default band's 503 s.)

    Raises:
      SceneError: naming the root, the factor and what to change.
    """
    from mj_teleop.errors import SceneError

    if unmodelled(scene):
        return
    if growth is None:
        from mj_teleop.paper_pair import n_joint_case

        with n_joint_case(scene) as arms:
            _, params, start = start_arms(arms)
            growth = free_growth(free_loop(arms, params, *start), arms.sim.tick)
    if math.isfinite(growth) and growth * duration > math.log(GROWTH_FACTOR):
        raise SceneError(
            f"{scene.path or scene.name}: identify's experiments run the loop in free "
            f"motion (the wall off, the operator a torque source), and that loop grows: its "
            f"sampled map's rightmost root is {growth:+.3g} 1/s, a factor of "
            f"{math.exp(min(growth * duration, 700.0)):.3g} over each {duration:g} s "
            "experiment, so it has no frequency response to measure; make it decay first "
            "(lower controller.K_m, K_s or the delays channel.T1, T2; mj-teleop analyze "
            "prints this root as the free loop's), or shorten the experiment (a higher "
            "--w-min, fewer --periods)")
