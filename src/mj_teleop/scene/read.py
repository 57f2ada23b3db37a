"""Reading a scene: TOML in (a file, ``--set`` overrides), a validated ``Scene`` out.

Unknown keys get the closest valid name; every error names the file, the field,
the bad value and what would be accepted (STYLE.md §5).  The files a scene
names are resolved once, here, against the scene file's own folder.
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from mj_teleop import controllers
from mj_teleop._text import MAX_TEXT_BYTES, excerpt, read_user_file
from mj_teleop.controllers.wave import WaveConfig
from mj_teleop.errors import ArgumentError, SceneError
from mj_teleop.scene.files import resolve_file
from mj_teleop.scene.schema import SECTIONS, ControllerConfig, NominalConfig, Scene
from mj_teleop.scene.validate import unknown_kind
from mj_teleop.scene.values import coerce, coerce_pair

__all__ = ["MAX_SCENE_BYTES", "apply_override", "check_overrides", "from_dict", "load_scene",
           "read_toml", "resolve_scene_path"]


def load_scene(path: str | Path, overrides: Iterable[str] = ()) -> Scene:
    """Read, validate and resolve a scene TOML file.

    Args:
      path: the file; a bare name such as ``"contact_wall"`` means a shipped scene.
      overrides: ``section.key=value`` strings (the CLI's ``--set``), applied
        before validation.

    Raises:
      SceneError: naming the file, the field, the value and what is accepted.

    >>> scene = load_scene("contact_wall", ["channel.T1=0.25"])
    >>> scene.channel.T1, scene.T1_ticks, scene.sim.tick
    (0.25, 250, 0.001)
    """
    if not isinstance(path, (str, os.PathLike)):
        how = (" (for a dict, mj_teleop.scene.from_dict(data))"
               if isinstance(path, Mapping) else "")
        raise ArgumentError(f"load_scene: path = {excerpt(path)}: expected a scene file's "
                            f"path (str or pathlib.Path) or a shipped scene's name{how}")
    overrides = check_overrides(overrides, "load_scene")
    p = resolve_scene_path(path)
    data = read_toml(p, "scene file")
    if not data:
        raise SceneError(f"{p}: the scene file has no sections (expected TOML tables such as "
                         f"[sim], [controller]; sections: {', '.join(SECTIONS)})")
    for item in overrides:
        apply_override(data, item, str(p))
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

def check_overrides(overrides: Any, where: str) -> list[str]:
    """``overrides`` (``load_scene``'s, ``Scene.with_overrides``') as a list of strings:
    an ``ArgumentError`` naming ``where`` for one string (its letters would be the
    overrides) or anything else not a list of strings."""
    if isinstance(overrides, (str, bytes)) or not isinstance(overrides, Iterable):
        raise ArgumentError(f"{where}: overrides = {excerpt(overrides)}: expected a list of "
                            "'section.key=value' strings, e.g. ['channel.T1=0.25']")
    items = list(overrides)
    for item in items:
        if not isinstance(item, str):
            raise ArgumentError(f"{where}: overrides: {excerpt(item)} is not a string "
                                "('section.key=value', e.g. 'channel.T1=0.25')")
    return items

def apply_override(data: dict[str, Any], item: str, source: str) -> None:
    """Set ``section.key=value`` (a ``--set``) in ``data``, in place, unvalidated; a value
    that is not TOML is taken as a string.  Raises SceneError, naming ``source``, for an
    item without ``=`` or a dot, or a section that is not a table."""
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
    if not isinstance(data, Mapping):
        how = " (for a file, mj_teleop.load_scene(path))" if isinstance(
            data, (str, os.PathLike)) else ""
        raise ArgumentError(f"from_dict: data = {excerpt(data)}: expected a mapping of "
                            f"sections (parsed TOML, such as {{'sim': {{'duration': 1.0}}}}){how}")
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise ArgumentError(f"from_dict: path = {excerpt(path)}: expected the scene file's "
                            "path (its relative files resolve against its folder) or None")
    path = Path(path) if path is not None else None
    src = str(path) if path else "<scene>"
    _check_keys(data, SECTIONS, src, "")
    built: dict[str, Any] = {}
    for sec, cls in SECTIONS.items():
        table = data.get(sec, {})
        if not isinstance(table, Mapping):
            raise SceneError(f"{src}: [{sec}] must be a table, got {table!r}")
        built[sec] = _build(cls, table, src, sec, built)
    _check_nominal_table(data, built, src)
    built["controller"] = _task_wave_impedance(built, data.get("controller", {}))
    built = _resolved_files(built, path)
    return Scene(**built, path=path, name=name)  # validated in Scene.__post_init__


def _task_wave_impedance(built: Mapping[str, Any], table: Mapping[str, Any]) -> Any:
    """``[controller]`` with wave's impedance ``b`` (wave's, or tdpa's over wave) on arms
    coupled in task space, when the scene does not give it: the slave's damping gain
    ``B_s`` (N·s/m, the damping the other laws give a task axis), not its joint-space
    default 0.45 N·m·s/rad (the paper's pair's), which a task axis makes a damper of
    0.45 N·s/m: the operator's 4 N push flings the master away and the slave never reaches
    the plate.  Written out with the scene (``to_toml``), so a run folder names it."""
    c = built["controller"]
    if not built["arms"].task or "b" in table:
        return c
    o = c.options
    if isinstance(o, WaveConfig):
        return dataclasses.replace(c, options=dataclasses.replace(o, b=c.B_s))
    base = getattr(o, "base_options", None)
    if isinstance(base, WaveConfig):
        return dataclasses.replace(c, options=dataclasses.replace(
            o, base_options=dataclasses.replace(base, b=c.B_s)))
    return c


def _check_nominal_table(data: Mapping[str, Any], built: Mapping[str, Any], src: str) -> None:
    """On arms with many joints ``[controller.nominal]`` gives all four keys: a key left
    out is the single-link ``[plant]``'s on the paired pair (``_build``), which an MJCF
    arm does not have."""
    raw = (data.get("controller") or {}).get("nominal")
    if not built["arms"].jointed or not isinstance(raw, Mapping):
        return
    missing = [g.name for g in dataclasses.fields(NominalConfig) if g.name not in raw]
    if missing:
        raise SceneError(
            f"{src}: controller.nominal = {excerpt(dict(raw))}: lacks {', '.join(missing)}; "
            f"on arms with many joints (arms.model = {built['arms'].model!r}) it gives all "
            "of m_m, c_m, m_s, c_s (kg·m², N·m·s/rad: what the observers and the laws "
            "believe, one value a side for every joint of that side), or leave it out for "
            "each joint's own (the diagonal of M(q0), the MJCF's damping)")

def _resolved_files(built: dict[str, Any], path: Path | None) -> dict[str, Any]:
    """``built`` with ``human.file`` and the channel's trace files made absolute against
    the scene file's folder, once, at load: a copy of the scene (``with_overrides``, a
    sweep's points, ``to_toml``) then names the same files from any working folder."""
    from mj_teleop.channel import is_shipped_trace

    h, ch = built["human"], built["channel"]
    if h.file:
        built["human"] = dataclasses.replace(h, file=str(resolve_file(h.file, path)))

    def one(v: str) -> str:
        return v if not v or is_shipped_trace(v) else str(resolve_file(v, path))

    trace = tuple(one(v) for v in ch.trace) if isinstance(ch.trace, tuple) else one(ch.trace)
    if trace != ch.trace:
        built["channel"] = dataclasses.replace(ch, trace=trace)
    return built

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
                k: coerce(raw[k], float, src, f"{where}.{k}") if k in raw else getattr(plant, k)
                for k in nfields})
            continue
        if "coerce" in f.metadata:  # a key of its own kind (arms.master_joints)
            kwargs[key] = f.metadata["coerce"](raw, src, where)
            continue
        default = f.default
        if sec == "channel" and key not in ("T1", "T2"):  # one value, or a pair per direction
            kwargs[key] = coerce_pair(raw, default, src, where)
            continue
        kwargs[key] = coerce(raw, type(default) if default is not None else float, src, where)
    return cls(**kwargs)

def _controller_options(table: Mapping[str, Any], fields: Mapping[str, Any],
                        src: str) -> tuple[dict[str, Any], Any]:
    """Split ``[controller]`` into the shared keys and the architecture's own (its config)."""
    kind = table.get("kind", ControllerConfig.kind)
    kinds = controllers.specs()
    if isinstance(kind, str) and kind not in kinds:
        raise unknown_kind(kind, kinds, src)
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
    values = {k: coerce(raw, type(own[k].default), src, f"controller.{k}")
              for k, raw in extra.items() if k in own}
    try:
        if base_config is not None:
            values["base_options"] = base_config(**{
                k: coerce(raw, type(base_own[k].default), src, f"controller.{k}")
                for k, raw in extra.items() if k in base_own and k not in own})
        options = config(**values)
    except (TypeError, ValueError) as exc:
        where = f"kind = {kind!r}" + (f", base = {values.get('base', own['base'].default)!r}"
                                      if layered else "")
        raise SceneError(f"{src}: [controller] ({where}): {exc}") from None
    return shared, options
