"""Scene files: TOML in, frozen dataclasses out, checked at load (STYLE.md §5).

A scene is the whole description of one run: the arms (Table 1 of the paper),
the delayed channel (section 2.2), the controller and its gains (Table 2), the
human operator and the wall.  Key names follow the paper's symbols and are the
user-facing contract.  Every error names the file, the field, the bad value
and what would be accepted; unknown keys get the closest valid name.

Time is converted to integer ticks here, once (STYLE.md §3): a delay that is
not a whole number of ``dt`` is refused, never rounded.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import math
import os
import tomllib
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop import controllers
from mj_teleop._text import (
    MAX_TEXT_BYTES,
    MAX_TRACE_BYTES,
    csv_rows,
    excerpt,
    is_number,
    read_user_file,
    row_excerpt,
)
from mj_teleop.budget import memory_budget
from mj_teleop.channel import (
    DIRECTION_LABELS,
    DISTRIBUTIONS,
    MAX_DELAY,
    MODELS,
    PACKET_BYTES,
    TO_MASTER,
    TO_SLAVE,
    link_value,
    load_delay_trace,
    trace_path,
)
from mj_teleop.controllers.smc import theta_problem
from mj_teleop.errors import SceneError
from mj_teleop.ticks import TICK_TOL, is_whole, to_ticks

# ---------------------------------------------------------------------------
# The dataclasses
# ---------------------------------------------------------------------------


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

    Profiles and their keys (unused keys keep their defaults):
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
class WallConfig:
    """``[wall]``: the compliant wall the slave's tip meets.

    angle: slave joint angle (rad) at first contact; stiffness (N/m) and
    damping (N·s/m) at the contact point, physical: they are the spring and
    damper of the wall plate's mount; mass (kg): the plate's own mass.
    """

    enabled: bool = True
    angle: float = 0.3
    stiffness: float = 100.0
    damping: float = 1.0
    mass: float = 0.01


@dataclass(frozen=True)
class Scene:
    """A fully resolved scene. ``path`` is where it was read from (or None)."""

    sim: SimConfig = field(default_factory=SimConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    wall: WallConfig = field(default_factory=WallConfig)
    path: Path | None = field(default=None, compare=False)
    name: str = field(default="scene", compare=False)

    def __post_init__(self) -> None:
        # Every way of making a scene validates like load_scene (a delay that is
        # not a whole number of ticks raises; it is never rounded), types included:
        # a Scene built or replaced in Python is held to what a file may say.
        src = str(self.path) if self.path else "<scene>"
        for sec, cls in SECTIONS.items():
            object.__setattr__(self, sec, _typed_section(getattr(self, sec), cls, sec, src))
        _validate(self, src)

    # Ticks, computed once (STYLE.md §3).
    @property
    def T1_ticks(self) -> int:
        return to_ticks(self.channel.T1, self.sim.tick)

    @property
    def T2_ticks(self) -> int:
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
        return _resolve_file(self.human.file, self.path)

    def outside_files(self) -> dict[str, Path]:
        """The files beyond the scene file that a run reads, resolved: ``human.file`` (a
        trace profile) and ``channel.trace.m2s`` / ``.s2m`` (a direction whose model is
        ``trace``; a shipped trace included)."""
        from mj_teleop.channel import DIRECTIONS, link_value, trace_path

        out = {}
        if self.human.profile == "trace":
            out["human.file"] = self.trace_path()
        for d, name in DIRECTIONS.items():
            if link_value(self.channel, "model", d) == "trace":
                out[f"channel.trace.{name}"] = trace_path(link_value(self.channel, "trace", d),
                                                          self.path)
        return out

    def replace(self, **changes: Any) -> Scene:
        """A copy with whole sections replaced (``scene.replace(sim=...)``), validated.

        Raises:
          SceneError: as ``load_scene`` would for the same values; also a name that is not
            a section (``sim``, ``plant``, ``channel``, ``controller``, ``human``, ``wall``).
        """
        unknown = [k for k in changes if k not in SECTIONS and k not in ("path", "name")]
        if unknown:
            raise SceneError(f"Scene.replace: {', '.join(unknown)}: not a section (sections: "
                             f"{', '.join(SECTIONS)})")
        return dataclasses.replace(self, **changes)

    def content_hash(self) -> str:
        """SHA-256 of the fully resolved scene text (``to_toml``) and of the content of every
        file it reads (``outside_files``): equal scenes, equal hashes; an edited trace, a
        new hash."""
        h = hashlib.sha256(to_toml(self).encode("utf-8"))
        for key, path in sorted(self.outside_files().items()):
            h.update(f"\n{key} {file_sha256(path, key)}".encode())
        return h.hexdigest()

    def with_overrides(self, overrides: Iterable[str]) -> Scene:
        """A copy with ``section.key=value`` strings applied and re-validated.

        A file key given a new value (``human.file``, ``channel.trace``) drops the old
        file's recorded SHA-256 unless the overrides set that too.
        """
        data = to_dict(self)
        source = str(self.path) if self.path else "<scene>"
        overrides = list(overrides)
        keys = {item.partition("=")[0].strip() for item in overrides}
        for key, sha in (("human.file", "file_sha256"), ("channel.trace", "trace_sha256")):
            sec = key.split(".")[0]
            if key in keys and f"{sec}.{sha}" not in keys:
                data[sec].pop(sha, None)
        if "controller.kind" in keys:  # a new kind starts from its own defaults
            shared = {f.name for f in dataclasses.fields(ControllerConfig)}
            for k in [k for k in data["controller"] if k not in shared]:
                if f"controller.{k}" not in keys:
                    del data["controller"][k]
        for item in overrides:
            _apply_override(data, item, source)
        return from_dict(data, path=self.path, name=self.name)


SECTIONS: dict[str, type] = {
    "sim": SimConfig,
    "plant": PlantConfig,
    "channel": ChannelConfig,
    "controller": ControllerConfig,
    "human": HumanConfig,
    "wall": WallConfig,
}

HUMAN_KINDS = ("force", "impedance")
PROFILES = ("constant", "step", "ramp", "sine", "multisine", "chirp", "trace")


def file_sha256(path: Path, key: str) -> str:
    """The SHA-256 of a file a scene reads (``key`` names it in messages); computed once per
    version of the file (its size and modification time), so a sweep's points share it."""
    from mj_teleop._text import check_regular_file

    check_regular_file(path, f"{key} = {str(path)!r}")
    st = os.stat(path)
    return _sha256_of(str(path), st.st_size, st.st_mtime_ns, key)


@functools.lru_cache(maxsize=64)
def _sha256_of(path: str, size: int, mtime_ns: int, key: str) -> str:
    from mj_teleop._text import MAX_TRACE_BYTES, read_user_file

    return hashlib.sha256(read_user_file(path, f"{key} = {path!r}", MAX_TRACE_BYTES)).hexdigest()


def _resolve_file(value: str, scene_path: Path | None) -> Path:
    """A file named in a scene: absolute as given, else relative to the scene file's folder
    (the working folder for a scene without a file), made absolute."""
    f = Path(value)
    if not f.is_absolute() and scene_path is not None:
        f = scene_path.parent / f
    return Path(os.path.abspath(f))


def _resolved_files(built: dict[str, Any], path: Path | None) -> dict[str, Any]:
    """``built`` with ``human.file`` and the channel's trace files made absolute against
    the scene file's folder, once, at load: a copy of the scene (``with_overrides``, a
    sweep's points, ``to_toml``) then names the same files from any working folder."""
    from mj_teleop.channel import is_shipped_trace

    h, ch = built["human"], built["channel"]
    if h.file:
        built["human"] = dataclasses.replace(h, file=str(_resolve_file(h.file, path)))

    def one(v: str) -> str:
        return v if not v or is_shipped_trace(v) else str(_resolve_file(v, path))

    trace = tuple(one(v) for v in ch.trace) if isinstance(ch.trace, tuple) else one(ch.trace)
    if trace != ch.trace:
        built["channel"] = dataclasses.replace(ch, trace=trace)
    return built


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------


def load_scene(path: str | Path, overrides: Iterable[str] = ()) -> Scene:
    """Read, validate and resolve a scene TOML file.

    Args:
      path: the file; a bare name such as ``"contact_wall"`` means a shipped scene.
      overrides: ``section.key=value`` strings (the CLI's ``--set``), applied
        before validation.

    Raises:
      SceneError: naming the file, the field, the value and what is accepted.
    """
    p = resolve_scene_path(path)
    data = read_toml(p, "scene file")
    if not data:
        raise SceneError(f"{p}: the scene file has no sections (expected TOML tables such as "
                         f"[sim], [controller]; sections: {', '.join(SECTIONS)})")
    for item in overrides:
        _apply_override(data, item, str(p))
    return from_dict(data, path=p, name=p.stem)


#: Scene files larger than this are refused unread (a scene is a few kB).
MAX_SCENE_BYTES = MAX_TEXT_BYTES


def read_toml(p: Path, what: str) -> dict[str, Any]:
    """Parse a TOML file, refusing what is not one: empty, binary, not UTF-8, too large.

    Raises:
      SceneError: naming the file and what is wrong with it.
    """
    raw = read_user_file(p, str(p), MAX_SCENE_BYTES, f"the {what}")
    if b"\x00" in raw:
        raise SceneError(f"{p}: a binary file, not a {what} (expected TOML text)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        byte = raw[exc.start:exc.start + 1]
        raise SceneError(f"{p}: not UTF-8 text (byte {exc.start} is {byte!r}); "
                         f"a {what} is TOML in UTF-8") from None
    text = text.removeprefix("\ufeff")
    if not text.strip():
        raise SceneError(f"{p}: the {what} is empty (expected TOML such as [sim] duration = 10.0)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{p}: not valid TOML: {exc}") from None


def resolve_scene_path(path: str | Path) -> Path:
    """A path as given, or the shipped scene of that name (``contact_wall``)."""
    from mj_teleop._resources import scenes_dir

    p = Path(path)
    if p.suffix != ".toml" and not p.exists():
        shipped = scenes_dir() / f"{p.name}.toml"
        if shipped.exists():
            return shipped
        choices = ", ".join(sorted(s.stem for s in scenes_dir().glob("*.toml")))
        raise SceneError(f"{path}: no such scene file, and no shipped scene of that name "
                         f"(shipped scenes: {choices})")
    if not p.exists():
        raise SceneError(f"{p}: no such scene file")
    return p


def _apply_override(data: dict[str, Any], item: str, source: str) -> None:
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise SceneError(f"{source}: --set {item!r}: expected section.key=value, "
                         "for example --set channel.T1=0.25")
    *sections, name = key.split(".")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word: take it as a string (kind=pd)
    table = data
    for s in sections:
        nxt = table.setdefault(s, {})
        if not isinstance(nxt, dict):
            raise SceneError(f"{source}: --set {item!r}: {s} is not a table")
        table = nxt
    table[name] = value


def from_dict(data: Mapping[str, Any], path: Path | None = None, name: str = "scene") -> Scene:
    """Build and validate a ``Scene`` from a nested mapping (parsed TOML)."""
    src = str(path) if path else "<scene>"
    _check_keys(data, SECTIONS, src, "")
    built: dict[str, Any] = {}
    for sec, cls in SECTIONS.items():
        table = data.get(sec, {})
        if not isinstance(table, Mapping):
            raise SceneError(f"{src}: [{sec}] must be a table, got {table!r}")
        built[sec] = _build(cls, table, src, sec, built)
    built = _resolved_files(built, path)
    return Scene(**built, path=path, name=name)  # validated in Scene.__post_init__


def _check_keys(table: Mapping[str, Any], valid: Iterable[str], src: str, prefix: str) -> None:
    valid = list(valid)
    for key in table:
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
            hint = f"; did you mean '{prefix}{close[0]}'?" if close else ""
            raise SceneError(f"{src}: unknown key '{prefix}{key}'{hint} "
                             f"(valid keys: {', '.join(valid)})")


def _build(cls: type, table: Mapping[str, Any], src: str, sec: str,
           built: Mapping[str, Any]) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "options"}
    kwargs: dict[str, Any] = {}
    if cls is ControllerConfig:
        table, kwargs["options"] = _controller_options(table, fields, src)
    _check_keys(table, fields, src, f"{sec}.")
    for key, raw in table.items():
        f = fields[key]
        where = f"{sec}.{key}"
        if key == "nominal":
            if not isinstance(raw, Mapping):
                raise SceneError(f"{src}: [{where}] must be a table with some of "
                                 "m_m, c_m, m_s, c_s")
            nfields = [g.name for g in dataclasses.fields(NominalConfig)]
            _check_keys(raw, nfields, src, f"{where}.")
            # A value not given is the true plant's ([plant] is built before [controller]).
            plant = built["plant"]
            kwargs[key] = NominalConfig(**{
                k: _coerce(raw[k], float, src, f"{where}.{k}") if k in raw else getattr(plant, k)
                for k in nfields})
            continue
        default = f.default
        if sec == "channel" and key not in ("T1", "T2"):  # one value, or a pair per direction
            kwargs[key] = coerce_pair(raw, default, src, where)
            continue
        kwargs[key] = _coerce(raw, type(default) if default is not None else float, src, where)
    return cls(**kwargs)


def _controller_options(table: Mapping[str, Any], fields: Mapping[str, Any],
                        src: str) -> tuple[dict[str, Any], Any]:
    """Split ``[controller]`` into the shared keys and the architecture's own (its config)."""
    kind = table.get("kind", ControllerConfig.kind)
    kinds = controllers.specs()
    if isinstance(kind, str) and kind not in kinds:
        raise _unknown_kind(kind, kinds, src)
    spec = kinds.get(kind) if isinstance(kind, str) else None
    config = spec.config if spec is not None else None
    if config is None:
        return dict(table), None
    own = {f.name: f for f in dataclasses.fields(config)}
    # A layer over another architecture (``tdpa``): fields ``base`` and
    # ``base_options``; the base's own keys are written beside the layer's.
    layered = "base" in own and "base_options" in own
    own.pop("base_options", None)
    base_own: dict[str, Any] = {}
    base_config = None
    if layered:
        base = table.get("base", own["base"].default)
        if not (isinstance(base, str) and base in kinds and base != kind):
            names = ", ".join(k for k in kinds if k != kind)
            raise SceneError(f"{src}: controller.base = {excerpt(base)}: must be one of "
                             f"{names} (the architecture kind = {kind!r} wraps)")
        base_config = kinds[base].config
        if base_config is not None:
            base_own = {f.name: f for f in dataclasses.fields(base_config)}
    shared = {k: v for k, v in table.items() if k in fields}
    extra = {k: v for k, v in table.items() if k not in fields}
    _check_keys(extra, [*fields, *own, *base_own], src, "controller.")
    values = {k: _coerce(raw, type(own[k].default), src, f"controller.{k}")
              for k, raw in extra.items() if k in own}
    try:
        if base_config is not None:
            values["base_options"] = base_config(**{
                k: _coerce(raw, type(base_own[k].default), src, f"controller.{k}")
                for k, raw in extra.items() if k in base_own and k not in own})
        options = config(**values)
    except (TypeError, ValueError) as exc:
        where = f"kind = {kind!r}" + (f", base = {values.get('base', own['base'].default)!r}"
                                      if layered else "")
        raise SceneError(f"{src}: [controller] ({where}): {exc}") from None
    return shared, options


def _typed_section(obj: Any, cls: type, sec: str, src: str) -> Any:
    """``obj`` checked to be a ``cls`` whose every field has the type a scene file gives
    it (``_build``'s rules): whole numbers where a number goes become floats; anything
    else wrong (a seed of 1.5, a string gain, a bool as a number) is a ``SceneError``."""
    if not isinstance(obj, cls):
        raise SceneError(f"{src}: [{sec}] must be a {cls.__name__}, got {excerpt(obj)}")
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name == "options":  # the architecture's own config validates itself
            continue
        value = getattr(obj, f.name)
        where = f"{sec}.{f.name}"
        if f.name == "nominal":
            if value is not None:
                value = _typed_section(value, NominalConfig, where, src)
        elif sec == "channel" and f.name not in ("T1", "T2"):
            value = coerce_pair(value, f.default, src, where)
        else:
            kind = (float if f.default is None or f.default is dataclasses.MISSING
                    else type(f.default))
            value = _coerce(list(value) if isinstance(value, tuple) else value, kind, src,
                            where)
        old = getattr(obj, f.name)
        if type(value) is not type(old) or value != old:
            changes[f.name] = value
    return dataclasses.replace(obj, **changes) if changes else obj


def _unknown_kind(kind: str, kinds: Mapping[str, Any], src: str) -> SceneError:
    close = difflib.get_close_matches(kind, list(kinds), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return SceneError(f"{src}: controller.kind = {excerpt(kind)}: must be one of "
                      f"{', '.join(kinds)}{hint} (others come from installed packages' "
                      f"{controllers.ENTRY_POINT_GROUP!r} entry points)")


def _coerce(raw: Any, kind: type, src: str, where: str) -> Any:
    if kind is bool:
        if isinstance(raw, bool):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected true or false")
    if kind is int:
        if isinstance(raw, int) and not isinstance(raw, bool):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected a whole number")
    if kind is float:
        if isinstance(raw, (int, float)) and not isinstance(raw, bool):
            value = float(raw)
            if not math.isfinite(value):
                raise SceneError(f"{src}: {where} = {raw!r}: expected a finite number")
            return value
        raise SceneError(f"{src}: {where} = {raw!r}: expected a number")
    if kind is str:
        if isinstance(raw, str):
            return raw
        raise SceneError(f"{src}: {where} = {raw!r}: expected a string")
    if kind is tuple:
        if isinstance(raw, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                         for v in raw):
            return tuple(float(v) for v in raw)
        raise SceneError(f"{src}: {where} = {raw!r}: expected a list of numbers")
    raise TypeError(kind)  # pragma: no cover - schema bug


#: Bounds on what a 1-DOF arm scene can physically mean, one home for each
#: (STYLE.md §15).  ``LIMITS`` are the run's divergence bounds (simulate.py
#: stops a run whose signal leaves them): angles rad, velocities rad/s,
#: torques N·m, sliding variables N·m·s.  Far past anything physical for a
#: 1-DOF arm, well short of floating-point overflow and of the 1e10 above
#: which MuJoCo silently zeroes a control.
LIMITS: dict[str, float] = {"x": 1e3, "v": 1e5, "torque": 1e7, "s": 1e7}

#: (lowest, highest) accepted value of each numeric key, with its unit.
#: Outside them a value cannot describe this testbed's arms, wall or operator.
BOUNDS: dict[str, tuple[float, float, str]] = {
    "sim.dt": (1e-6, 0.1, "s"),
    "plant.m_m": (1e-9, 1e3, "kg*m^2"), "plant.m_s": (1e-9, 1e3, "kg*m^2"),
    "plant.c_m": (0.0, 1e6, "N*m*s/rad"), "plant.c_s": (0.0, 1e6, "N*m*s/rad"),
    "plant.link_length": (1e-3, 10.0, "m"),
    "channel.T1": (0.0, MAX_DELAY, "s"), "channel.T2": (0.0, MAX_DELAY, "s"),
    "controller.K_m": (0.0, 1e9, "N*m/rad"), "controller.K_s": (0.0, 1e9, "N*m/rad"),
    "controller.B_m": (0.0, 1e9, "N*m*s/rad"), "controller.B_s": (0.0, 1e9, "N*m*s/rad"),
    "controller.K1": (0.0, 1e6, "N*m"), "controller.K2": (0.0, 1e6, "N*m"),
    "controller.L_h": (1e-9, 1e6, "1/s"), "controller.L_e": (1e-9, 1e6, "1/s"),
    "controller.phi": (1e-12, 1e6, "N*m*s"),
    "controller.nominal.m_m": (1e-9, 1e3, "kg*m^2"),
    "controller.nominal.m_s": (1e-9, 1e3, "kg*m^2"),
    "controller.nominal.c_m": (0.0, 1e6, "N*m*s/rad"),
    "controller.nominal.c_s": (0.0, 1e6, "N*m*s/rad"),
    "human.K_h": (0.0, 1e9, "N*m/rad"), "human.B_h": (0.0, 1e9, "N*m*s/rad"),
    "wall.stiffness": (1e-9, 1e9, "N/m"), "wall.damping": (0.0, 1e9, "N*s/m"),
    "wall.mass": (1e-6, 1e3, "kg"),
}

def trajectory_bytes(sim: SimConfig) -> int:
    """The memory a run's trajectory takes (bytes): ``n_logged`` x its columns x 8 bytes.

    The loop's other state is a fixed size (it converts its rows to the
    trajectory's arrays a chunk at a time), so this is how memory grows.
    """
    from mj_teleop.trajectory import COLUMNS

    return sim.n_logged * len(COLUMNS) * 8


class SceneWarning(UserWarning):
    """A scene that runs, but perhaps not as meant (a trace that does not cover the run)."""


def _validate(scene: Scene, src: str) -> None:
    def bad(where: str, value: Any, accepted: str) -> SceneError:
        return SceneError(f"{src}: {where} = {excerpt(value)}: {accepted}")

    s, ch, c, w = scene.sim, scene.channel, scene.controller, scene.wall
    for where, (lo, hi, unit) in BOUNDS.items():
        sec, _, key = where.partition(".")
        obj = getattr(scene, sec)
        if key.startswith("nominal."):
            obj, key = obj.nominal, key.removeprefix("nominal.")
            if obj is None:
                continue
        value = getattr(obj, key)
        if not lo <= value <= hi:
            what = "a delay " if sec == "channel" else ""
            lower = "must be >= 0" if lo == 0 else f"must be > 0 (at least {lo:g})"
            raise bad(where, value, f"{what}{lower} and at most {hi:g} {unit}")
    if s.control_dt != 0 and not (s.control_dt >= s.dt and is_whole(s.control_dt, s.dt)
                                  and s.control_dt <= BOUNDS["sim.dt"][1]):
        raise bad("sim.control_dt", s.control_dt,
                  f"must be 0 (the control tick is sim.dt) or a whole multiple of sim.dt = "
                  f"{s.dt} s, at most {BOUNDS['sim.dt'][1]:g} s (it is "
                  f"{s.control_dt / s.dt:.6g} dt)")
    tick, tname = s.tick, s.tick_key  # validated just above
    unit = "dt" if s.control_dt == 0 else "control ticks"
    if s.duration <= 0:
        raise bad("sim.duration", s.duration, "must be > 0 (seconds)")
    if not is_whole(s.duration, tick):
        raise bad("sim.duration", s.duration,
                  f"must be a whole number of {tname} = {tick} "
                  f"(it is {s.duration / tick:.6g} {unit})")
    if s.seed < 0:
        raise bad("sim.seed", s.seed, "must be >= 0")
    if not 1 <= s.log_every <= s.n_steps:
        raise bad("sim.log_every", s.log_every,
                  f"must be a whole number from 1 to the run's {s.n_steps} ticks")
    need, budget = trajectory_bytes(s), memory_budget()
    if need > budget:
        fit = -(-need * s.log_every // budget)
        raise bad("sim.duration", s.duration,
                  f"the trajectory would take {need / 2**30:.3g} GiB ({s.n_logged} kept ticks x "
                  f"{need // s.n_logged} bytes), more than half this machine's memory "
                  f"({budget / 2**30:.3g} GiB); set sim.log_every >= {fit} or shorten the run")
    in_flight = sum(to_ticks(getattr(ch, k), tick) for k in ("T1", "T2"))  # the FIFOs' slots
    if need + in_flight * PACKET_BYTES > budget:
        key = "T1" if ch.T1 >= ch.T2 else "T2"
        raise bad(f"channel.{key}", getattr(ch, key),
                  f"the channel would hold {in_flight} packets in flight (the delays in "
                  f"{tname} = {tick:g} s ticks), about {in_flight * PACKET_BYTES / 2**30:.3g} "
                  f"GiB, more than half this machine's memory ({budget / 2**30:.3g} GiB) with "
                  f"the trajectory; use a longer {tname} or a shorter delay")
    for key in ("T1", "T2"):
        value = getattr(ch, key)
        if not is_whole(value, tick):
            raise bad(f"channel.{key}", value,
                      f"must be a whole number of {tname} = {tick} "
                      f"(it is {value / tick:.6g} {unit}; delays are never rounded)")
    validate_channel(scene, src)  # the network keys of [channel] (issue 10)
    kinds = controllers.specs()
    if c.kind not in kinds:
        raise _unknown_kind(c.kind, kinds, src)
    config = kinds[c.kind].config
    if (config is None) != (c.options is None) or (
            config is not None and not isinstance(c.options, config)):
        raise bad("controller.options", c.options,
                  f"must be {'None' if config is None else config.__name__ + '(...)'} "
                  f"for controller.kind = {c.kind!r}")
    for key in ("theta_m", "theta_s"):
        problem = theta_problem(getattr(c, key))
        if problem:
            raise bad(f"controller.{key}", getattr(c, key), problem)
    _validate_human(scene, src, bad)
    if w.angle <= 0 and w.enabled:
        raise bad("wall.angle", w.angle, "must be > 0 rad (the arms start at 0, clear of the wall)")
    if w.angle >= math.pi / 2:
        raise bad("wall.angle", w.angle, "must be < pi/2 rad")


_PROBABILITIES = ("loss", "ge_p", "ge_r", "ge_loss_good", "ge_loss_bad")


def coerce_pair(raw: Any, default: Any, src: str, where: str) -> Any:
    """A [channel] key's value: one of the default's type, or a pair of them."""
    kind = type(default)
    names = {float: "a number", int: "a whole number", str: "a string"}

    def one(v: Any) -> Any:
        if kind is float and isinstance(v, (int, float)) and not isinstance(v, bool):
            if not math.isfinite(v):
                raise SceneError(f"{src}: {where} = {raw!r}: expected a finite number")
            return float(v)
        if kind is int and isinstance(v, int) and not isinstance(v, bool):
            return v
        if kind is str and isinstance(v, str):
            return v
        raise SceneError(f"{src}: {where} = {raw!r}: expected {names[kind]}, or a pair "
                         f"[master→slave, slave→master] of them")

    if isinstance(raw, (list, tuple)):
        if len(raw) != 2:
            raise SceneError(f"{src}: {where} = {raw!r}: a list must be a pair "
                             "[master→slave, slave→master]")
        return (one(raw[0]), one(raw[1]))
    return one(raw)


def validate_channel(scene: Any, src: str) -> None:
    """Check every [channel] key but T1, T2 (which ``scene._validate`` checks).

    Raises:
      SceneError: naming the file, the field, the value and what is accepted.
    """
    ch, sim = scene.channel, scene.sim
    for d in (TO_SLAVE, TO_MASTER):
        def bad(key: str, accepted: str, d: int = d) -> SceneError:
            v = getattr(ch, key)
            side = f"the {DIRECTION_LABELS[d]} value: " if isinstance(v, tuple) else ""
            return SceneError(f"{src}: channel.{key} = {_show(v)}: {side}{accepted}")

        def get(key: str, d: int = d) -> Any:
            return link_value(ch, key, d)

        model = get("model")
        if model not in MODELS:
            raise bad("model", f"must be one of {', '.join(MODELS)}{_hint(model, MODELS)}")
        dist = get("distribution")
        if dist not in DISTRIBUTIONS:
            raise bad("distribution",
                      f"must be one of {', '.join(DISTRIBUTIONS)}{_hint(dist, DISTRIBUTIONS)}")
        if not 0 <= get("jitter") <= MAX_DELAY:
            raise bad("jitter", "must be >= 0 and at most "
                      f"{MAX_DELAY:g} s (the scale of the jitter distribution)")
        if get("shape") <= 0:
            raise bad("shape", "must be > 0 (the gamma or pareto shape)")
        for key in _PROBABILITIES:
            if not 0.0 <= get(key) <= 1.0:
                raise bad(key, "a probability must be in [0, 1]")
        if get("packet_period") < 1:
            raise bad("packet_period", "must be >= 1 (control ticks between packets)")
        if model == "trace":
            if not get("trace"):
                raise bad("trace", 'model = "trace" needs trace = a CSV of send time, delay '
                          "(a path relative to the scene file, or a shipped trace's name)")
            path = trace_path(get("trace"), scene.path)
            t, _ = load_delay_trace(path, f"{src}: channel.trace", get("trace_sha256"))
            span, need = float(t[-1] - t[0]), (sim.n_steps - 1) * sim.tick
            if span < need - TICK_TOL * max(1.0, need):
                raise SceneError(
                    f"{src}: channel.trace = {str(path)!r}: the trace covers {span:g} s of send "
                    f"times, the run sends until {need:g} s (sim.duration = {sim.duration:g}); "
                    "a trace is not looped: give a longer trace or a shorter run")


def _show(v: Any) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)


def _hint(value: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(value), choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _validate_human(scene: Scene, src: str, bad: Callable[..., SceneError]) -> None:
    s, h = scene.sim, scene.human
    tick, tname = s.tick, s.tick_key
    nyquist = 0.5 / tick  # the profile is sampled at the control tick
    if h.kind not in HUMAN_KINDS:
        raise bad("human.kind", h.kind, f"must be one of {', '.join(HUMAN_KINDS)}")
    if h.profile not in PROFILES:
        close = difflib.get_close_matches(h.profile, PROFILES, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise bad("human.profile", h.profile, f"must be one of {', '.join(PROFILES)}{hint}")
    if h.kind == "impedance" and h.K_h == 0:
        raise bad("human.K_h", h.K_h, "an impedance operator needs K_h > 0 (N·m/rad)")

    def below_nyquist(key: str, f: float) -> None:
        if f >= nyquist:
            raise bad(f"human.{key}", f, f"is at or above the Nyquist rate of {tname} = {tick} s "
                      f"(must be < {nyquist:g} Hz, 1/(2 x {tname}))")

    if h.profile in ("step", "ramp") and h.t_start >= s.duration:
        raise bad("human.t_start", h.t_start,
                  f"the push would start after the run ends (sim.duration = {s.duration} s); "
                  "must be < sim.duration")
    if h.profile == "ramp":
        if h.rise < 0:
            raise bad("human.rise", h.rise, "must be >= 0 (seconds)")
        if 0 <= h.t_stop <= h.t_start:
            raise bad("human.t_stop", h.t_stop,
                      f"the push would end before it starts (human.t_start = {h.t_start} s); "
                      "must be > human.t_start, or < 0 for never")
    if h.profile == "sine":
        if h.frequency < 0:
            raise bad("human.frequency", h.frequency, "must be >= 0 (Hz)")
        below_nyquist("frequency", h.frequency)
    if h.profile == "multisine":
        if not h.frequencies or any(f <= 0 for f in h.frequencies):
            raise bad("human.frequencies", list(h.frequencies),
                      "a multisine needs a non-empty list of positive frequencies (Hz)")
        below_nyquist("frequencies", max(h.frequencies))
    if h.profile == "chirp":
        for key in ("f0", "f1", "t1"):
            if getattr(h, key) <= 0:
                raise bad(f"human.{key}", getattr(h, key), "must be > 0")
        below_nyquist("f0", h.f0)
        below_nyquist("f1", h.f1)
    trace = None
    if h.profile == "trace":
        if not h.file:
            raise bad("human.file", h.file, "a trace profile needs file = a CSV of t, value")
        # Read it now so that a bad trace fails at load, before anything is written.
        trace = load_trace(scene.trace_path(), src, h.file_sha256)
        t_end = (s.n_steps - 1) * s.tick
        if trace[0][0] > 0 or trace[0][-1] < t_end:
            warnings.warn(f"{src}: human.file = {excerpt(h.file)}: the trace covers "
                          f"{trace[0][0]:g}-{trace[0][-1]:g} s, not the whole run (0-{t_end:g} s); "
                          "it is held at its ends", SceneWarning, stacklevel=2)
    # The operator's peak command, against the torque bound the run enforces.
    peak = _profile_peak(h, trace)
    command_peak = h.K_h * peak if h.kind == "impedance" else peak
    if not command_peak <= LIMITS["torque"]:
        key = {"trace": "file", "sine": "amplitude", "multisine": "amplitude",
               "chirp": "amplitude"}.get(h.profile, "value")
        what = "K_h times the intended angle" if h.kind == "impedance" else "the human torque"
        raise bad(f"human.{key}", getattr(h, key),
                  f"{what} would peak at {command_peak:.3g} N*m, beyond the bound "
                  f"{LIMITS['torque']:g} N*m of any signal of a run (scene.LIMITS)")


def _profile_peak(h: HumanConfig, trace: tuple[np.ndarray, np.ndarray] | None) -> float:
    """An upper bound of |profile(t)| (N·m, or rad for an impedance operator's intent)."""
    if h.profile in ("constant", "step", "ramp"):
        return abs(h.value)
    if h.profile in ("sine", "chirp"):
        return abs(h.offset) + abs(h.amplitude)
    if h.profile == "multisine":
        return abs(h.offset) + len(h.frequencies) * abs(h.amplitude)
    return float(np.max(np.abs(trace[1]))) if trace is not None else 0.0


def load_trace(path: Path, source: str = "",
               sha256: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Read a trace CSV of (t, value) rows; a header row is allowed.

    Args:
      path: the file.
      source: the scene file it is named in (for messages).
      sha256: if given, the file's SHA-256 must be this (a run folder records it).

    Raises:
      SceneError: naming the scene, the field ``human.file``, the file and the row
        (quoting at most a short printable excerpt of it).
    """
    where = f"{source}: human.file = {str(path)!r}" if source else f"human.file = {str(path)!r}"
    raw = read_user_file(path, where, MAX_TRACE_BYTES, "the trace")
    if sha256:
        got = hashlib.sha256(raw).hexdigest()
        if got != sha256:
            raise SceneError(f"{where}: the trace changed since the scene was written "
                             f"(its SHA-256 is {got[:12]}..., human.file_sha256 is "
                             f"{excerpt(sha256, 20)}); restore it or clear human.file_sha256")
    ts, vs = [], []
    for i, row in csv_rows(path, where, raw):
        if len(row) < 2:
            raise SceneError(f"{where}: row {i}: expected two columns t, value; "
                             f"got {row_excerpt(row)}")
        try:
            t, v = float(row[0]), float(row[1])
        except ValueError:
            if not ts and i == 1 and not any(is_number(c) for c in row[:2]):
                continue  # a header row such as "t,value"
            raise SceneError(f"{where}: row {i}: not numbers: {row_excerpt(row)}") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise SceneError(f"{where}: row {i}: non-finite value {row_excerpt(row)}")
        ts.append(t)
        vs.append(v)
    if len(ts) < 2:
        raise SceneError(f"{where}: a trace needs at least two rows of t, value")
    t_arr = np.asarray(ts)
    if np.any(np.diff(t_arr) <= 0):
        bad = int(np.argmax(np.diff(t_arr) <= 0)) + 2
        raise SceneError(f"{where}: times must increase strictly (row {bad} does not)")
    return t_arr, np.asarray(vs)


# ---------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------


def to_dict(scene: Scene, captured: Mapping[str, tuple[str, str]] | None = None
            ) -> dict[str, Any]:
    """The scene as nested plain data (what ``from_dict`` accepts).

    Args:
      captured: for keys of ``Scene.outside_files`` (``human.file``,
        ``channel.trace.m2s``, ...), ``(name, sha256)`` to write instead of the
        file's resolved path, with its SHA-256 (a run folder holds a copy of each
        file under ``name``).
    """
    captured = captured or {}
    out: dict[str, Any] = {}
    for sec in SECTIONS:
        d = dataclasses.asdict(getattr(scene, sec))
        if sec == "controller":
            if d.get("nominal") is None:
                d.pop("nominal")
            options = d.pop("options") or {}
            base_options = options.pop("base_options", None)  # a layer's base (tdpa)
            d.update(options)
            d.update(base_options or {})
        if sec == "human":
            d["frequencies"] = list(d["frequencies"])
            if "human.file" in captured:
                d["file"], d["file_sha256"] = captured["human.file"]
            if not d["file_sha256"]:
                d.pop("file_sha256")
        if sec == "channel":
            d["trace"], d["trace_sha256"] = _channel_traces(scene, captured)
            d = {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
            if not d["trace_sha256"]:
                d.pop("trace_sha256")
        out[sec] = d
    return out


def _channel_traces(scene: Scene, captured: Mapping[str, tuple[str, str]]
                    ) -> tuple[Any, Any]:
    """``channel.trace`` and ``channel.trace_sha256``, each direction's captured copy (if
    any) in place of its file; one value when both directions agree, else a pair."""
    from mj_teleop.channel import DIRECTIONS, link_value

    ch = scene.channel
    traces, shas = [], []
    for d, name in DIRECTIONS.items():
        copy = captured.get(f"channel.trace.{name}")
        traces.append(copy[0] if copy else link_value(ch, "trace", d))
        shas.append(copy[1] if copy else link_value(ch, "trace_sha256", d))

    def one(v: list[str]) -> Any:
        return v[0] if v[0] == v[1] else tuple(v)

    return one(traces), one(shas)


def to_toml(scene: Scene, captured: Mapping[str, tuple[str, str]] | None = None) -> str:
    """The fully resolved scene as TOML; ``load_scene`` of it reproduces the run.

    ``captured``: as for ``to_dict``.
    """
    # No source path in the text: the trajectory stores it, and a run re-made
    # from the written file must give the same bytes.
    lines = ["# mj-teleop scene, fully resolved: loading this file reproduces the run", ""]
    data = to_dict(scene, captured)
    for sec, table in data.items():
        nested = {k: v for k, v in table.items() if isinstance(v, dict)}
        lines.append(f"[{sec}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items() if k not in nested]
        lines.append("")
        for sub, subtable in nested.items():
            lines.append(f"[{sec}.{sub}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in subtable.items()]
            lines.append("")
    return "\n".join(lines)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest repr round-trips exactly
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")  # pragma: no cover


# ---------------------------------------------------------------------------
# Scene keys a stability map varies (``mj_teleop.analysis.maps``)
# ---------------------------------------------------------------------------

#: Map-axis aliases: one name that sets both sides.
MAP_ALIASES: dict[str, tuple[str, ...]] = {
    "controller.theta": ("controller.theta_m", "controller.theta_s"),
    "channel.T": ("channel.T1", "channel.T2"),
    "controller.K": ("controller.K_m", "controller.K_s"),
    "controller.B": ("controller.B_m", "controller.B_s"),
    "controller.L": ("controller.L_h", "controller.L_e"),
    "controller.K_sw": ("controller.K1", "controller.K2"),
}

_MAP_SECTIONS = ("plant", "channel", "controller")
_MAP_POSITIVE = {"plant.m_m", "plant.m_s", "controller.L_h", "controller.L_e",
                 "controller.phi", "controller.nominal.m_m", "controller.nominal.m_s"}


def map_keys() -> list[str]:
    """Every scene key a stability map can vary: the numbers of [plant], [channel] and
    [controller] (the analysis ignores the rest); a word such as ``channel.model`` is not
    an axis."""
    keys = list(MAP_ALIASES)
    for sec in _MAP_SECTIONS:
        for f in dataclasses.fields(SECTIONS[sec]):
            if f.name in ("kind", "nominal", "options") or not isinstance(
                    f.default, (int, float)) or isinstance(f.default, bool):
                continue
            keys.append(f"{sec}.{f.name}")
    keys += [f"controller.nominal.{k}" for k in ("m_m", "c_m", "m_s", "c_s")]
    return keys


def check_map_axis(key: str, values: Any, flag: str) -> None:
    """Refuse an unknown key or values outside what the key accepts.

    Args:
      flag: the name the caller knows the axis by (``x_key`` in the library,
        ``--map-x`` at the command line); every message starts with it.
    """
    keys = map_keys()
    if key not in keys:
        raise SceneError(f"{flag} = {key!r}: not a scene key the stability map can vary "
                         f"(valid keys: {', '.join(keys)})")
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise SceneError(f"{flag} range for {key}: values must be finite")
    lo, hi = float(values.min()), float(values.max())
    for k in MAP_ALIASES.get(key, (key,)):
        problem = k.endswith(("theta_m", "theta_s")) and (theta_problem(lo) or theta_problem(hi))
        if problem:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: theta {problem}")
        if k in _MAP_POSITIVE and lo <= 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be > 0")
        if k not in _MAP_POSITIVE and lo < 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be >= 0")


def set_scene_value(scene: Scene, key: str, value: float) -> Scene:
    """A copy of the scene with one map key (or alias) set, *not* re-validated.

    The analysis is continuous-time, so a map over ``channel.T`` may use
    delays that are not whole multiples of ``sim.dt`` (a run would refuse
    them): the copy is made without ``Scene.__post_init__``'s checks, and is
    for the analysis only.  A nominal left to default follows the plant, as
    at load.
    """
    sections = {sec: getattr(scene, sec) for sec in SECTIONS}
    for k in MAP_ALIASES.get(key, (key,)):
        parts = k.split(".")
        if parts[:2] == ["controller", "nominal"]:
            nom = dataclasses.replace(scene.nominal, **{parts[2]: float(value)})
            sections["controller"] = dataclasses.replace(sections["controller"], nominal=nom)
        else:
            sec, name = parts
            sections[sec] = dataclasses.replace(sections[sec], **{name: float(value)})
    out = object.__new__(Scene)  # no __post_init__: see the docstring
    for f in dataclasses.fields(Scene):
        object.__setattr__(out, f.name, sections.get(f.name, getattr(scene, f.name)))
    return out
