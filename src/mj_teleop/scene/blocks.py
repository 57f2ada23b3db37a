"""A scene, turned into the blocks' own numbers: the one place this happens.

A ``Scene`` is a file format, not a currency (DESIGN.md, "Blocks take
numbers"): every block is built from its own frozen parameters, and these
functions make them from a validated scene.  A test, a script or a real rig
builds the parameters directly and never needs a scene file.

    plant_params(scene)       -> plant.PlantParams          (MuJoCo's arms, wall, step)
    arm_model(scene)          -> plant.ArmModel             (the pair; a user's MJCF resolved)
    arms_params(scene)        -> plant.ArmsParams           (arms with many joints)
    joint_controller_params(scene, m_nom, c_nom) -> one ControllerParams a joint
    controller_params(scene)  -> controllers.ControllerParams       eqs. (14)-(28), ...
    controllers_for(scene)    -> the (master, slave) pair of the scene's kind
    operator_params(scene)    -> operator.OperatorParams (its trace read)
    link_params(scene)        -> (channel.LinkParams, LinkParams)  (traces read)
    twoport_params(scene)     -> analysis.TwoPortParams            section 4

Pure: numpy and the blocks' modules; the only I/O is reading the trace files
the scene names (the scene checked them at load), and for a user's MJCF
(``arms.model = "mjcf"``) ``arm_model``'s, which hands the files to the plant
(``plant.arms.mjcf_arms``: MuJoCo, imported for such a scene only).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mj_teleop._text import excerpt
from mj_teleop.channel import (
    TO_MASTER,
    TO_SLAVE,
    LinkParams,
    link_value,
    load_delay_trace,
    trace_path,
)
from mj_teleop.controllers import Controller, ControllerParams, SideParams, make_controllers
from mj_teleop.errors import SceneError
from mj_teleop.operator import OperatorParams
from mj_teleop.plant.params import (
    ARM_MODELS,
    MJCF_WALL_HALF_SIZE,
    ArmModel,
    ArmsParams,
    PlantParams,
    WallParams,
)

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams
    from mj_teleop.scene.schema import Scene

__all__ = ["arm_model", "arms_params", "believed", "controller_params", "controllers_for",
           "joint_controller_params", "joint_gains", "link_params", "numbers",
           "operator_params", "plant_params", "twoport_from_numbers",
           "twoport_params"]


def plant_params(scene: Scene) -> PlantParams:
    """The arms (Table 1), the wall, the physics step and the motors' first impedance."""
    p, c, w, h, s = scene.plant, scene.controller, scene.wall, scene.human, scene.sim
    return PlantParams(
        m_m=p.m_m, c_m=p.c_m, m_s=p.m_s, c_s=p.c_s, link_length=p.link_length,
        wall=WallParams(enabled=w.enabled, angle=w.angle, stiffness=w.stiffness,
                        damping=w.damping, mass=w.mass),
        dt=s.dt, substeps=s.substeps, K_m=c.K_m, B_m=c.B_m, K_s=c.K_s, B_s=c.B_s,
        hand=(h.K_h, h.B_h) if h.kind == "impedance" else None)


def arm_model(scene: Scene) -> ArmModel:
    """The scene's pair: the shipped model's entry, or for ``arms.model = "mjcf"`` the
    user's files resolved (``plant.arms.mjcf_arms``), each read once per version.

    Raises:
      SceneError: naming the scene file, the ``arms.`` key, the value and what is wrong
        (a file missing or changed since its ``*_sha256``, or what ``mjcf_arms`` refuses).
    """
    a = scene.arms
    if a.model != "mjcf":
        return ARM_MODELS[a.model]
    from mj_teleop.plant.arms import MjcfError, mjcf_arms
    from mj_teleop.scene.files import file_sha256, resolve_file
    from mj_teleop.scene.schema import pins

    src = str(scene.path) if scene.path else "<scene>"
    files = []
    for key in a.file_keys:
        path = resolve_file(getattr(a, key), scene.path)
        sha, pinned = file_sha256(path, f"{src}: arms.{key}"), getattr(a, f"{key}_sha256")
        if pinned and sha != pinned:
            raise SceneError(f"{src}: arms.{key} = {str(path)!r}: the file changed since the "
                             f"scene was written (its SHA-256 is {sha[:12]}..., "
                             f"arms.{key}_sha256 is {excerpt(pinned, 20)}); restore it or "
                             f"clear arms.{key}_sha256")
        files.append((key, str(path)))
    offsets = ((a.master_pos or (0.0, 0.0, 0.0), a.slave_pos or (0.0, 0.0, 0.0))
               if len(files) == 2 else ())
    try:
        return mjcf_arms(files, offsets, a.master_joints, a.slave_joints, a.master_tip,
                         a.slave_tip, a.master_signs, a.wall_position, a.wall_normal,
                         a.wall_half_size or MJCF_WALL_HALF_SIZE, a.push,
                         pinned=pins(a.reads_sha256), task=a.task)
    except MjcfError as exc:
        raise SceneError(f"{src}: arms.{exc.key} = {excerpt(exc.value, 200)}: "
                         f"{exc.accepted}") from None


def arms_params(scene: Scene) -> ArmsParams:
    """The jointed arms of ``[arms]`` (issue 19), the wall and the step; the motors' first
    impedance is each joint's gain (``joint_gains``); with ``arms.push_joints`` the
    operator in joint space, an impedance operator's (K_h, B_h) its hand's."""
    a, w, s, h = scene.arms, scene.wall, scene.sim, scene.human
    model = arm_model(scene)
    # in task space the motors hold no impedance: the laws' torque is Jᵀ F (explicit)
    gains = joint_gains(scene, model.n) if not a.task else {
        k: (0.0,) * (model.n_m if k.endswith("_m") else model.n)
        for k in ("K_m", "B_m", "K_s", "B_s")}
    return ArmsParams(
        model=a.model, gravity=a.gravity, compensate=a.compensate, q0=a.q0 or model.q0,
        wall=WallParams(enabled=w.enabled, angle=w.angle, stiffness=w.stiffness,
                        damping=w.damping, mass=w.mass),
        wall_position=tuple(a.wall_position or model.wall_position),
        wall_normal=tuple(a.wall_normal or model.wall_normal),
        wall_friction=a.wall_friction,
        push=() if a.push_joints else tuple(a.push or model.push),
        dt=s.dt, substeps=s.substeps, mjcf=model if a.model == "mjcf" else None,
        computed_torque=a.computed_torque, push_joints=tuple(a.push_joints),
        hand=(h.K_h, h.B_h) if a.push_joints and h.kind == "impedance" else None,
        master_q0=tuple(a.master_q0), **gains)


def joint_space_only(scene: Scene, what: str) -> None:
    """Refuse a scene coupled in task space (``arms.coupling = "task"``, issue 32) for
    ``what`` (a function that works on joint coupling only: ``analyze``'s joint
    two-ports): a ``SceneError`` naming the scene, the key and what does run it."""
    if scene.arms.task:
        raise SceneError(f"{scene.path or scene.name}: arms.coupling = 'task': {what} is not "
                         "done in task space yet (it works joint by joint); `mj-teleop "
                         "run` runs the scene (video, plot, sweeps, compare), `mj-teleop "
                         "analyze` gives its task-space loop's own verdict, `mj-teleop "
                         "identify` measures it axis by axis and `mj-teleop serve` serves "
                         "it, and arms.coupling = 'joint' pairs alike arms joint by joint")


def joint_gains(scene: Scene, n: int | None = None) -> dict[str, tuple[float, ...]]:
    """Each joint's K_m, B_m, K_s, B_s: ``[arms]``'s list, or ``[controller]``'s value on
    every joint (``n``: the pair's joints, when known)."""
    n = arm_model(scene).n if n is None else n
    return {k: tuple(getattr(scene.arms, k)) or (getattr(scene.controller, k),) * n
            for k in ("K_m", "B_m", "K_s", "B_s")}


def joint_controller_params(scene: Scene, m_nom: tuple[np.ndarray, np.ndarray],
                            c_nom: tuple[np.ndarray, np.ndarray]) -> list[ControllerParams]:
    """Joint i's ``ControllerParams``: its gains (``joint_gains``), the shared L, θ, K_sw,
    φ, and its nominal inertia and damping (master's, slave's: ``m_nom``, ``c_nom``; the
    scene's ``arms.m_nom`` on both sides when given, ``[controller.nominal]`` on every
    joint of a side when given: ``believed``)."""
    c = scene.controller
    # in task space (arms.coupling = "task") the entries are the axes, each [controller]'s
    gains = joint_gains(scene) if not scene.arms.task else {
        k: (getattr(c, k),) * len(m_nom[0]) for k in ("K_m", "B_m", "K_s", "B_s")}
    n = len(gains["K_m"])
    m_m, m_s = (scene.arms.m_nom, scene.arms.m_nom) if scene.arms.m_nom else m_nom
    if c.nominal is not None:
        (m_m, m_s), c_nom = believed(scene, n)
    return [ControllerParams(
        master=SideParams(K=gains["K_m"][i], B=gains["B_m"][i], L=c.L_h, theta=c.theta_m,
                          K_sw=c.K1, m_nom=float(m_m[i]), c_nom=float(c_nom[0][i])),
        slave=SideParams(K=gains["K_s"][i], B=gains["B_s"][i], L=c.L_e, theta=c.theta_s,
                         K_sw=c.K2, m_nom=float(m_s[i]), c_nom=float(c_nom[1][i])),
        phi=c.phi, dt=scene.sim.tick, options=c.options) for i in range(n)]


def believed(scene: Scene, n: int) -> tuple[tuple[np.ndarray, np.ndarray],
                                            tuple[np.ndarray, np.ndarray]]:
    """``[controller.nominal]`` on ``n`` paired joints: ``((m̂_m, m̂_s), (ĉ_m, ĉ_s))``,
    each side's value on every joint (what the observers, eqs. (5)-(7), and the laws
    believe; for the paper's pair, n = 1, the single-link scene's own)."""
    nom = scene.controller.nominal
    return ((np.full(n, nom.m_m), np.full(n, nom.m_s)),
            (np.full(n, nom.c_m), np.full(n, nom.c_s)))


def controller_params(scene: Scene) -> ControllerParams:
    """Each side's gains, θ, switching gain and nominal arm; the boundary layer, the
    control tick and the kind's own keys."""
    c, nom = scene.controller, scene.nominal
    return ControllerParams(
        master=SideParams(K=c.K_m, B=c.B_m, L=c.L_h, theta=c.theta_m, K_sw=c.K1,
                          m_nom=nom.m_m, c_nom=nom.c_m),
        slave=SideParams(K=c.K_s, B=c.B_s, L=c.L_e, theta=c.theta_s, K_sw=c.K2,
                         m_nom=nom.m_s, c_nom=nom.c_s),
        phi=c.phi, dt=scene.sim.tick, options=c.options)


def controllers_for(scene: Scene) -> tuple[Controller, Controller]:
    """The (master, slave) controllers of the scene's ``controller.kind``."""
    return make_controllers(scene.controller.kind, controller_params(scene))


def operator_params(scene: Scene) -> OperatorParams:
    """The scene's ``[human]`` as the operator's numbers, its trace file read."""
    from mj_teleop.scene.files import load_trace

    h = scene.human
    trace = (load_trace(scene.trace_path(), str(scene.path or ""), h.file_sha256)
             if h.profile == "trace" else None)
    return OperatorParams(
        kind=h.kind, profile=h.profile, value=h.value, t_start=h.t_start, rise=h.rise,
        t_stop=h.t_stop, amplitude=h.amplitude, frequency=h.frequency, offset=h.offset,
        phase=h.phase, frequencies=h.frequencies, f0=h.f0, f1=h.f1, t1=h.t1,
        K_h=h.K_h, B_h=h.B_h, trace=trace)


def link_params(scene: Scene) -> tuple[LinkParams, LinkParams]:
    """(master→slave, slave→master): each direction's ``[channel]`` keys, in ticks of the
    control tick, with its delay trace read."""
    ch, sim = scene.channel, scene.sim
    out = []
    for d, T in ((TO_SLAVE, scene.T1_ticks), (TO_MASTER, scene.T2_ticks)):
        def get(key: str, d: int = d):
            return link_value(ch, key, d)

        trace = None
        if get("model") == "trace":
            trace = load_delay_trace(trace_path(get("trace"), scene.path),
                                     sha256=get("trace_sha256"))
        out.append(LinkParams(
            T=T, dt=sim.tick, model=get("model"), distribution=get("distribution"),
            jitter=get("jitter"), shape=get("shape"), loss=get("loss"), ge_p=get("ge_p"),
            ge_r=get("ge_r"), ge_loss_good=get("ge_loss_good"), ge_loss_bad=get("ge_loss_bad"),
            packet_period=get("packet_period"), trace=trace, seed=sim.seed, direction=d))
    return out[0], out[1]


#: The scene keys the two-port's numbers come from (``numbers``).
_TWOPORT_KEYS = (*(f"plant.{k}" for k in ("m_m", "c_m", "m_s", "c_s")),
                 *(f"controller.{k}" for k in ("K_m", "B_m", "K_s", "B_s", "L_h", "L_e",
                                                "theta_m", "theta_s", "K1", "K2", "phi")),
                 "channel.T1", "channel.T2",
                 *(f"controller.nominal.{k}" for k in ("m_m", "c_m", "m_s", "c_s")))


def numbers(scene: Scene) -> dict[str, float | None]:
    """The scene keys the two-port depends on, by key (``controller.nominal.*`` None when
    the nominal arm is the plant's): what a stability map varies.

    The single-link pair's numbers: on arms with many joints ``[plant]`` is not the arm
    (it is unused), so their two-port would be another arm's; refused (``ArgumentError``,
    naming the per-joint analysis that is the arms')."""
    if scene.arms.jointed:
        from mj_teleop.errors import ArgumentError

        raise ArgumentError(
            f"{scene.path or scene.name}: arms.model = {scene.arms.model!r}: section 4's "
            "two-port of the scene (analyze_scene, twoport_params, stability_map, "
            "scene_terminated_loops) is the single-link pair's, and [plant] is not these "
            "arms; each joint's two-port is mj_teleop.jointed_analysis.joint_twoports(scene, "
            "w, model), the loop's verdict jointed_verdict (what mj-teleop analyze runs)")
    out: dict[str, float | None] = {}
    for key in _TWOPORT_KEYS:
        sec, *rest = key.split(".")
        obj = getattr(scene, sec)
        if rest[0] == "nominal":
            obj, rest = obj.nominal, rest[1:]
        out[key] = None if obj is None else getattr(obj, rest[0])
    return out


def twoport_from_numbers(n: dict[str, float | None], options=None,
                         delays: tuple[float, float] | None = None) -> TwoPortParams:
    """``TwoPortParams`` from ``numbers``: a nominal value of None is the plant's; κ =
    K_sw/φ; ``delays``: (T1, T2) s instead of the numbers'."""
    from mj_teleop.analysis.twoport import TwoPortParams

    def nominal(k: str) -> float:
        v = n[f"controller.nominal.{k}"]
        return n[f"plant.{k}"] if v is None else v

    T1, T2 = (n["channel.T1"], n["channel.T2"]) if delays is None else delays
    c = {k.split(".", 1)[1]: n[k] for k in n if k.startswith("controller.") and
         not k.startswith("controller.nominal.")}
    return TwoPortParams(
        m_m=n["plant.m_m"], c_m=n["plant.c_m"], m_s=n["plant.m_s"], c_s=n["plant.c_s"],
        mh_m=nominal("m_m"), ch_m=nominal("c_m"), mh_s=nominal("m_s"), ch_s=nominal("c_s"),
        K_m=c["K_m"], B_m=c["B_m"], K_s=c["K_s"], B_s=c["B_s"], L_h=c["L_h"], L_e=c["L_e"],
        theta_m=c["theta_m"], theta_s=c["theta_s"], T1=T1, T2=T2,
        kappa_m=c["K1"] / c["phi"], kappa_s=c["K2"] / c["phi"], options=options,
    )


def twoport_params(scene: Scene, delays: tuple[float, float] | None = None) -> TwoPortParams:
    """The two-port's numbers (section 4): the true and nominal arms, the gains, the
    observers, θ, the delays (``delays``: (T1, T2) s instead of the scene's), κ = K_sw/φ
    and the kind's own keys."""
    return twoport_from_numbers(numbers(scene), scene.controller.options, delays)
