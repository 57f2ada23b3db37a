"""A scene's schema: the frozen dataclass of each TOML section, and ``Scene``, the whole.

A scene is the whole description of one run: the arms (Table 1 of the paper),
the delayed channel (section 2.2), the controller and its gains (Table 2), the
human operator and the wall.  Key names follow the paper's symbols and are the
user-facing contract.  Every way of making a ``Scene`` validates it
(``validate``): reading a file (``read``), ``replace``, ``with_overrides``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mj_teleop._text import excerpt
from mj_teleop.errors import SceneError
from mj_teleop.plant.params import WallParams
from mj_teleop.ticks import to_ticks

__all__ = ["ARM_KINDS", "HUMAN_KINDS", "MJCF_KEYS", "PROFILES", "SECTIONS", "ArmsConfig",
           "ChannelConfig", "ControllerConfig", "HumanConfig", "NominalConfig", "PlantConfig",
           "Scene", "SimConfig", "WallConfig", "coerce_joints"]


@dataclass(frozen=True)
class SimConfig:
    """``[sim]``: integration step (s), run length (s), the random seed,
    ``log_every``: the trajectory keeps every N-th tick (the loop still runs
    every tick; memory grows as duration / (tick * log_every)), and
    ``control_dt``: the control tick (s), a whole multiple of ``dt``; 0 (the
    default) means equal to ``dt``.  The controllers, observers, channel,
    operator profile and trajectory run at the tick; MuJoCo steps ``dt``,
    ``substeps`` times per tick, with the command held (zero-order hold)."""

    dt: float = 0.001
    duration: float = 10.0
    seed: int = 0
    log_every: int = 1
    control_dt: float = 0.0

    @property
    def tick(self) -> float:
        """The control tick (s): ``control_dt``, or ``dt`` when it is 0 (unset)."""
        return self.control_dt if self.control_dt > 0 else self.dt

    @property
    def tick_key(self) -> str:
        """The key the control tick comes from, for messages: ``sim.control_dt`` or ``sim.dt``."""
        return "sim.control_dt" if self.control_dt > 0 else "sim.dt"

    @property
    def substeps(self) -> int:
        """MuJoCo steps per control tick (``tick / dt``, exact)."""
        return to_ticks(self.tick, self.dt) if self.control_dt > 0 else 1

    @property
    def n_steps(self) -> int:
        """Number of control ticks in the run (``duration / tick``, exact)."""
        return to_ticks(self.duration, self.tick)

    @property
    def n_logged(self) -> int:
        """Number of ticks the trajectory keeps: ticks 0, N, 2N, ... (N = ``log_every``)."""
        return -(-self.n_steps // self.log_every)

@dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: eqs. (1)-(2), Table 1. m in kg·m², c in N·m·s/rad, length in m."""

    m_m: float = 0.0018
    c_m: float = 0.002
    m_s: float = 0.0018
    c_s: float = 0.002
    link_length: float = 0.1

@dataclass(frozen=True)
class ChannelConfig:
    """``[channel]``: T1 master→slave, T2 slave→master delays (s), section 2.2.

    The network (``mj_teleop.channel``): ``model`` constant | jitter | trace;
    ``distribution`` uniform | normal | gamma | pareto of the jitter, ``jitter``
    its scale (s), ``shape`` (gamma, pareto); ``loss`` (Bernoulli); ``ge_p``,
    ``ge_r``, ``ge_loss_good``, ``ge_loss_bad`` (Gilbert-Elliott); ``packet_period``
    (control ticks between packets); ``trace`` (a CSV of send time, delay, resolved
    relative to the scene file at load, or a shipped trace's name) and
    ``trace_sha256`` (when given, the file's SHA-256 must match: a run folder's
    scene.toml records it with its copy of the trace).
    Each sets both directions, or, as a pair [master→slave, slave→master], each.
    """

    T1: float = 0.5
    T2: float = 0.5
    model: str | tuple[str, str] = "constant"
    distribution: str | tuple[str, str] = "uniform"
    jitter: float | tuple[float, float] = 0.0
    shape: float | tuple[float, float] = 2.0
    loss: float | tuple[float, float] = 0.0
    ge_p: float | tuple[float, float] = 0.0
    ge_r: float | tuple[float, float] = 1.0
    ge_loss_good: float | tuple[float, float] = 0.0
    ge_loss_bad: float | tuple[float, float] = 1.0
    packet_period: int | tuple[int, int] = 1
    trace: str | tuple[str, str] = ""
    trace_sha256: str | tuple[str, str] = ""

@dataclass(frozen=True)
class NominalConfig:
    """``[controller.nominal]``: the m, c the observers and controllers believe."""

    m_m: float
    c_m: float
    m_s: float
    c_s: float

@dataclass(frozen=True)
class ControllerConfig:
    """``[controller]``: eqs. (14)-(28) (``smc``) or the PD comparison (``pd``).

    K (N·m/rad) and B (N·m·s/rad) are the position and velocity gains, L the
    observer gains (1/s) of eqs. (5)-(7), K1/K2 the switching gains (N·m),
    theta the coefficient of the estimated force and phi the boundary layer
    (N·m·s, Remark 1).  ``nominal`` defaults to the true plant.

    ``kind`` names an architecture of ``mj_teleop.controllers`` (built in, or
    a package's entry point).  An architecture with keys of its own declares
    a config dataclass; they are written in ``[controller]`` beside these and
    kept here as ``options``, an instance of that dataclass (None for
    ``smc`` and ``pd``).
    """

    kind: str = "smc"
    K_m: float = 850.0
    B_m: float = 450.0
    K_s: float = 850.0
    B_s: float = 450.0
    L_h: float = 12.0
    L_e: float = 12.0
    K1: float = 1.0
    K2: float = 1.0
    theta_m: float = 0.6
    theta_s: float = 0.6
    phi: float = 0.01
    nominal: NominalConfig | None = None
    options: Any = None

@dataclass(frozen=True)
class HumanConfig:
    """``[human]``: the operator.

    ``kind = "force"``: the profile is the torque f_h(t) (N·m) on the master.
    ``kind = "impedance"``: the profile is the intended angle x_d(t) (rad) and
    f_h = K_h (x_d - x_m) - B_h ẋ_m.
    With arms with many joints (``[arms]``) both act at the master's tip along
    ``arms.push`` (n): a force (N), or an impedance f = (K_h (x_d - (p - p(0))·n) -
    B_h ṗ·n) n (K_h N/m, B_h N·s/m, x_d in m), the tip p free across n as with a force;
    or with ``arms.push_joints`` (w) in the master's joint space, as on the single-link
    pair: a torque (N·m) along w, or the impedance K_h (x_d - w·(x - x(0))) - B_h w·ẋ
    along w (K_h N·m/rad, B_h N·m·s/rad, x_d in rad), implicit in MuJoCo.

    Profiles and their keys (unused keys keep their defaults)::

      constant:  value
      step:      value, t_start
      ramp:      value, t_start, rise, t_stop (push, hold, release; t_stop < 0: never)
      sine:      amplitude, frequency (Hz), offset, phase (rad)
      multisine: amplitude, frequencies (Hz, list), offset; phases from [sim] seed
      chirp:     amplitude, f0, f1 (Hz), t1 (s, sweep length), offset
      trace:     file (CSV of t, value, resolved relative to the scene file at load);
                 file_sha256, when given, must match the file's SHA-256 (a run
                 folder's scene.toml records it, so a trace that changed since
                 the run is reported instead of silently giving other bytes)
    """

    kind: str = "force"
    profile: str = "constant"
    value: float = 0.0
    t_start: float = 0.0
    rise: float = 0.5
    t_stop: float = -1.0
    amplitude: float = 0.0
    frequency: float = 0.1
    offset: float = 0.0
    phase: float = 0.0
    frequencies: tuple[float, ...] = ()
    f0: float = 0.01
    f1: float = 1.0
    t1: float = 10.0
    file: str = ""
    file_sha256: str = ""
    K_h: float = 0.0
    B_h: float = 0.0

@dataclass(frozen=True)
class WallConfig(WallParams):
    """``[wall]``: the compliant wall the slave's tip meets; its keys and their defaults
    are the plant's ``WallParams`` (one home).

    angle: slave joint angle (rad) at first contact; stiffness (N/m) and
    damping (N·s/m) at the contact point, physical: they are the spring and
    damper of the wall plate's mount; mass (kg): the plate's own mass.
    """


def coerce_joints(raw: Any, src: str, where: str) -> str | tuple[str, ...]:
    """``arms.master_joints``, ``arms.slave_joints``: a prefix (a string) or a list of joint
    names (a tuple); a SceneError naming ``src``, ``where`` and the value otherwise."""
    if isinstance(raw, str):
        return raw
    if isinstance(raw, (list, tuple)) and all(isinstance(v, str) and v for v in raw):
        return tuple(raw)
    raise SceneError(f"{src}: {where} = {excerpt(raw)}: expected a list of joint names "
                     "(non-empty strings), or one string, a prefix of their names")


def coerce_pins(raw: Any, src: str, where: str) -> tuple[str, ...]:
    """``arms.reads_sha256``: a list of ``"<SHA-256>  <path>"`` strings (``sha256sum``'s
    lines); a SceneError naming ``src``, ``where`` and the entry otherwise."""
    if isinstance(raw, (list, tuple)) and all(isinstance(v, str) for v in raw):
        for v in raw:
            sha, sep, path = v.partition("  ")
            if not (sep and path and len(sha) == 64
                    and all(c in "0123456789abcdef" for c in sha)):
                raise SceneError(f"{src}: {where}: entry {excerpt(v)}: expected "
                                 "'<SHA-256, 64 hex digits>  <path>' (two spaces, the path "
                                 "relative to the scene file)")
        return tuple(raw)
    raise SceneError(f"{src}: {where} = {excerpt(raw)}: expected a list of "
                     "'<SHA-256>  <path>' strings, one a file the model reads")


def pins(entries: Iterable[str]) -> dict[str, str]:
    """``arms.reads_sha256``'s entries as ``{path: SHA-256}``."""
    return {path: sha for sha, _, path in (e.partition("  ") for e in entries)}


@dataclass(frozen=True)
class ArmsConfig:
    """``[arms]``: which arms master and slave are (issue 19).

    ``model = "single"`` (the default) is the paper's pair of single-link arms of
    ``[plant]``, met at ``wall.angle``: every other key here is then unused.
    ``"planar2"`` (``models/planar2.xml``, two links) and ``"openarm"`` (the OpenArm
    leader and follower, ``pip install 'mj-teleop[openarm]'``) pair their joints one
    to one and run the controller per joint:

    gravity: on (planar2 in a vertical plane) or off (a horizontal plane);
    compensate: each motor adds MuJoCo's gravity, Coriolis and centrifugal torque to
    the law's (so each joint is eqs. (1)-(2) but for the off-diagonal inertia);
    computed_torque (false by default; needs compensate): the motors also undo the
    arm's full inertia, τ = M(q) M̂⁻¹ (u - Ĉ q̇) + Ĉ q̇ + h with M̂, Ĉ the nominal
    inertia and damping of the laws (``controllers.computed_torque``), so in free
    motion each joint is eq. (1) with its nominal m̂_i, ĉ_i exactly and the joints'
    loops decouple (the continuous loop's roots are each joint's closed form to 1e-12 on
    planar2; an outside torque still reaches every joint through M̂ M⁻¹, joint i's own
    arm feeling m̂_i (M⁻¹)_ii of it: 2.37 on planar2, where identify finds the one-joint
    two-port up to 138 % off); the numpy tick runs it, serve refuses it; q0: both
    arms' start (rad, one a joint, within each limited joint's range;
    empty: the model's); K_m, B_m, K_s, B_s: per-joint gains (empty: ``[controller]``'s
    value on every joint); m_nom: each joint's nominal inertia (kg·m², empty: the
    diagonal of M(q0)); the joints' damping is the model's.  The wall is a plate on
    ``[wall]``'s spring and damper (N/m, N·s/m) any slave link can touch:
    wall_position (m, the face's centre), wall_normal (away from the slave; empty:
    the model's; a direction, at least ``MIN_DIRECTION_LENGTH`` long, as ``push``),
    wall_friction (Coulomb, 0: frictionless, else at least MuJoCo's 1e-5).  ``[plant]`` and
    ``wall.angle`` are the single-link pair's: set here they are refused (``validate``);
    ``[controller.nominal]`` (all four keys) is what every joint of a side believes, its
    observers and its laws (not with ``m_nom``).  The operator's
    ``[human]`` profile is a force (N) at the master's tip along ``push``, or with
    ``push_joints`` (a direction in the master's joint space, one number a paired
    joint, divided by its length; ``push`` and it exclusive) a torque (N·m) along it,
    the hand's impedance then in joint space and implicit, as the single-link pair's
    (``HumanConfig``).

    ``"mjcf"``: a user's own pair (``MJCF_KEYS``, ``plant.arms.mjcf_arms``): ``file``, one
    MJCF holding both arms, or ``master_file`` and ``slave_file``, one each (attached
    under the prefixes ``master/`` and ``slave/``, bases at ``master_pos``,
    ``slave_pos``, m), each path relative to the scene file and, when its ``*_sha256``
    is given, pinned to those bytes; ``reads_sha256``: every other file they read
    (includes, meshes, textures, ...), each ``"<SHA-256>  <path>"``, all pinned when given
    (a run folder writes them); ``master_joints``, ``slave_joints``: the joints
    paired in order, a list of names or a prefix of their names (with two files each
    file's own names, and all its hinges and slides when empty); ``master_tip``,
    ``slave_tip``: a site or body; ``master_signs`` (1 or -1 a joint, empty: all 1);
    ``wall_half_size`` (m, 0: ``MJCF_WALL_HALF_SIZE``).  ``wall_position``,
    ``wall_normal`` and ``push`` (or ``push_joints``) have no default for such a pair:
    they are required.

    ``coupling``: ``"joint"`` (the joints paired one to one) or ``"task"`` (issue 32,
    ``controllers.task``): the arms meet at their tool points (``master_tip``,
    ``slave_tip``) and may have different joint counts; the packet carries the tool's
    position, velocity and force estimate along ``task_axes`` (``"xyz"``, or two or one
    of them for planar arms), each axis running ``[controller]``'s law with its gains in
    N/m, N·s/m (K_sw in N, phi in N·s) and its nominal mass ``task_m_nom`` (kg, one an
    axis; empty: the diagonal of Λ = (J M⁻¹ Jᵀ)⁻¹ at the start) and damping (the
    diagonal of J⁺ᵀ C J⁺ there).  ``master_q0``: the master's start (rad, its
    coordinates, one a master joint; empty: the model's; ``q0`` is then the slave's).
    ``scale``: the slave's displacement over the master's; ``force_scale``: the force
    reflected over the slave's estimate; ``task_offset``: the slave's target minus
    ``scale`` times the master's tool (m; empty: as they start); ``clutch``: times (s,
    increasing) at which the clutch is released, engaged, released, ...: released, the
    master is free (its law's force off) and the slave holds the last target; engaged
    again, the offset is re-indexed to where both are.  ``posture_K``, ``posture_B``
    (N·m/rad, N·m·s/rad): each arm's joint-space pull to its start in the dynamically
    consistent null space of its tool Jacobian (0: none); ``orientation_K``,
    ``orientation_B`` (N·m/rad, N·m·s/rad): the slave holds its tool's start orientation
    (0: free, part of the null space; it needs joints for the axes and three turns);
    ``task_damping`` (m): the damped least squares λ of J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹.
    """

    model: str = "single"
    gravity: bool = True
    compensate: bool = True
    computed_torque: bool = False
    q0: tuple[float, ...] = ()
    K_m: tuple[float, ...] = ()
    B_m: tuple[float, ...] = ()
    K_s: tuple[float, ...] = ()
    B_s: tuple[float, ...] = ()
    m_nom: tuple[float, ...] = ()
    wall_position: tuple[float, ...] = ()
    wall_normal: tuple[float, ...] = ()
    wall_friction: float = 0.0
    push: tuple[float, ...] = ()
    push_joints: tuple[float, ...] = ()
    file: str = ""
    file_sha256: str = ""
    master_file: str = ""
    master_file_sha256: str = ""
    slave_file: str = ""
    slave_file_sha256: str = ""
    reads_sha256: tuple[str, ...] = field(default=(), metadata={"coerce": coerce_pins})
    master_pos: tuple[float, ...] = ()
    slave_pos: tuple[float, ...] = ()
    master_joints: str | tuple[str, ...] = field(default="",
                                                 metadata={"coerce": coerce_joints})
    slave_joints: str | tuple[str, ...] = field(default="", metadata={"coerce": coerce_joints})
    master_tip: str = ""
    slave_tip: str = ""
    master_signs: tuple[float, ...] = ()
    wall_half_size: float = 0.0
    coupling: str = "joint"
    master_q0: tuple[float, ...] = ()
    task_axes: str = "xyz"
    scale: float = 1.0
    force_scale: float = 1.0
    task_offset: tuple[float, ...] = ()
    clutch: tuple[float, ...] = ()
    posture_K: float = 0.0
    posture_B: float = 0.0
    task_damping: float = 0.01
    task_m_nom: tuple[float, ...] = ()
    orientation_K: float = 0.0
    orientation_B: float = 0.0

    @property
    def task(self) -> bool:
        """True for arms coupled at the tool point (``coupling = "task"``)."""
        return self.coupling == "task"

    @property
    def jointed(self) -> bool:
        """True for arms with many joints (not the single-link pair)."""
        return self.model != "single"

    @property
    def file_keys(self) -> tuple[str, ...]:
        """The keys naming a user's MJCF (``arms.model = "mjcf"``): ``("file",)``, or
        ``("master_file", "slave_file")``; none for the other models."""
        if self.model != "mjcf":
            return ()
        return ("file",) if self.file or not (self.master_file or self.slave_file) else (
            "master_file", "slave_file")


#: ``[arms]`` keys that a user's MJCF pair (``arms.model = "mjcf"``) takes and no other
#: model does.
MJCF_KEYS = ("file", "file_sha256", "master_file", "master_file_sha256", "slave_file",
             "slave_file_sha256", "reads_sha256", "master_pos", "slave_pos", "master_joints",
             "slave_joints", "master_tip", "slave_tip", "master_signs", "wall_half_size")


@dataclass(frozen=True)
class Scene:
    """A fully resolved scene. ``path`` is where it was read from (or None)."""

    sim: SimConfig = field(default_factory=SimConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    wall: WallConfig = field(default_factory=WallConfig)
    arms: ArmsConfig = field(default_factory=ArmsConfig)
    path: Path | None = field(default=None, compare=False)
    name: str = field(default="scene", compare=False)

    def __post_init__(self) -> None:
        # Every way of making a scene validates like load_scene (a delay that is
        # not a whole number of ticks raises; it is never rounded), types included:
        # a Scene built or replaced in Python is held to what a file may say.
        from mj_teleop.scene.validate import typed_section, validate

        src = str(self.path) if self.path else "<scene>"
        for sec, cls in SECTIONS.items():
            object.__setattr__(self, sec, typed_section(getattr(self, sec), cls, sec, src))
        if self.arms.file_keys:  # a user's MJCF: resolved against the scene file, once
            from mj_teleop.scene.files import resolve_file

            a = self.arms
            paths: dict[str, Any] = {k: str(resolve_file(getattr(a, k), self.path))
                                     for k in ("file", "master_file", "slave_file")
                                     if getattr(a, k)}
            paths["reads_sha256"] = tuple(f"{sha}  {resolve_file(p, self.path)}"
                                          for p, sha in pins(a.reads_sha256).items())
            if any(getattr(a, k) != v for k, v in paths.items()):
                object.__setattr__(self, "arms", dataclasses.replace(a, **paths))
        validate(self, src)

    # Ticks, computed once (STYLE.md §3).
    @property
    def T1_ticks(self) -> int:
        """The master→slave delay T1 in control ticks (a whole number, validated)."""
        return to_ticks(self.channel.T1, self.sim.tick)

    @property
    def T2_ticks(self) -> int:
        """The slave→master delay T2 in control ticks (a whole number, validated)."""
        return to_ticks(self.channel.T2, self.sim.tick)

    @property
    def nominal(self) -> NominalConfig:
        """The m, c the controllers believe (``[controller.nominal]`` or the plant)."""
        if self.controller.nominal is not None:
            return self.controller.nominal
        p = self.plant
        return NominalConfig(m_m=p.m_m, c_m=p.c_m, m_s=p.m_s, c_s=p.c_s)

    def trace_path(self) -> Path:
        """The human trace CSV (made absolute at load, relative to the scene file's folder;
        a scene built without a file resolves it against the working folder)."""
        from mj_teleop.scene.files import resolve_file

        return resolve_file(self.human.file, self.path)

    def outside_files(self) -> dict[str, Path]:
        """The files beyond the scene file that a run reads, resolved: ``human.file`` (a
        trace profile), ``channel.trace.m2s`` / ``.s2m`` (a direction whose model is
        ``trace``; a shipped trace included), and a user's MJCF, ``arms.file`` or
        ``arms.master_file`` and ``arms.slave_file``, with each file it reads as
        ``arms.<key>:<its path relative to the MJCF's folder>``."""
        import os

        from mj_teleop.channel import DIRECTIONS, link_value, trace_path

        out = {}
        if self.human.profile == "trace":
            out["human.file"] = self.trace_path()
        for d, name in DIRECTIONS.items():
            if link_value(self.channel, "model", d) == "trace":
                out[f"channel.trace.{name}"] = trace_path(link_value(self.channel, "trace", d),
                                                          self.path)
        if self.arms.file_keys:
            from mj_teleop.scene.blocks import arm_model

            model = arm_model(self)
            for key, path, assets in zip(self.arms.file_keys, model.files, model.assets,
                                         strict=True):
                out[f"arms.{key}"] = Path(path)
                for asset in assets:
                    rel = os.path.relpath(asset, os.path.dirname(path))
                    out[f"arms.{key}:{rel}"] = Path(asset)
        return out

    def replace(self, **changes: Any) -> Scene:
        """A copy with whole sections replaced (``scene.replace(sim=...)``), validated.

        Raises:
          SceneError: as ``load_scene`` would for the same values; also a name that is not
            a section (``sim``, ``plant``, ``channel``, ``controller``, ``human``, ``wall``,
            ``arms``).
        """
        unknown = [k for k in changes if k not in SECTIONS and k not in ("path", "name")]
        if unknown:
            raise SceneError(f"Scene.replace: {', '.join(unknown)}: not a section (sections: "
                             f"{', '.join(SECTIONS)})")
        return dataclasses.replace(self, **changes)

    def content_hash(self) -> str:
        """SHA-256 of the fully resolved scene text (``to_toml``) and of the content of every
        file it reads (``outside_files``): equal scenes, equal hashes; an edited trace, a
        new hash.  Each file is named by its content, not its path (nor a recorded
        SHA-256): a run folder's or a sweep's copies hash as the originals.  An MJCF file
        naming a file by absolute path is hashed as its copy's bytes (the value made
        relative, ``absolute_rewrites``), which is what its copy then holds."""
        from mj_teleop.scene.files import file_sha256
        from mj_teleop.scene.write import to_toml

        outside = self.outside_files()
        files = sorted(outside.items())
        copies: dict[str, bytes] = {}
        if self.arms.file_keys:
            from mj_teleop.plant.arms import absolute_rewrites

            for key in self.arms.file_keys:
                plan = absolute_rewrites(key, str(outside[f"arms.{key}"]))
                copies.update(plan[0] if plan else {})
        shas = {key: hashlib.sha256(copies[str(path)]).hexdigest() if str(path) in copies
                else file_sha256(path, key) for key, path in files}
        h = hashlib.sha256(to_toml(self, {k: (v, v) for k, v in shas.items()}).encode("utf-8"))
        for key, _ in files:
            h.update(f"\n{key} {shas[key]}".encode())
        return h.hexdigest()

    def with_overrides(self, overrides: Iterable[str]) -> Scene:
        """A copy with ``section.key=value`` strings applied and re-validated.

        A file key given a new value (``human.file``, ``channel.trace``) drops the old
        file's recorded SHA-256 unless the overrides set that too.
        """
        from mj_teleop.scene.read import apply_override, check_overrides, from_dict
        from mj_teleop.scene.write import to_dict

        overrides = check_overrides(overrides, "Scene.with_overrides")
        data = to_dict(self)
        source = str(self.path) if self.path else "<scene>"
        keys = {item.partition("=")[0].strip() for item in overrides}
        for key, sha in (("human.file", "file_sha256"), ("channel.trace", "trace_sha256"),
                         *((f"arms.{k}", f"{k}_sha256")
                           for k in ("file", "master_file", "slave_file")),
                         *((f"arms.{k}", "reads_sha256")
                           for k in ("file", "master_file", "slave_file"))):
            sec = key.split(".")[0]
            if key in keys and f"{sec}.{sha}" not in keys:
                data.get(sec, {}).pop(sha, None)
        if "controller.kind" in keys:  # a new kind starts from its own defaults
            shared = {f.name for f in dataclasses.fields(ControllerConfig)}
            for k in [k for k in data["controller"] if k not in shared]:
                if f"controller.{k}" not in keys:
                    del data["controller"][k]
        for item in overrides:
            apply_override(data, item, source)
        return from_dict(data, path=self.path, name=self.name)

SECTIONS: dict[str, type] = {
    "sim": SimConfig,
    "plant": PlantConfig,
    "channel": ChannelConfig,
    "controller": ControllerConfig,
    "human": HumanConfig,
    "wall": WallConfig,
    "arms": ArmsConfig,
}

HUMAN_KINDS = ("force", "impedance")

#: ``arms.model``: the single-link pair, a shipped pair with many joints, or a user's MJCF.
ARM_KINDS = ("single", "planar2", "openarm", "stylus_openarm", "mjcf")

PROFILES = ("constant", "step", "ramp", "sine", "multisine", "chirp", "trace")
