"""A sweep's folder: its ``sweep.toml`` (written, read back, recognised) and ``--resume``'s checks.

``sweep.toml`` holds the axes and the fully resolved base scene, so
``mj-teleop sweep DIR/sweep.toml`` re-runs the sweep from it alone
(``sweep_toml``, ``load_sweep_toml``).  A sweep writes its rows into its
folder as they finish, so the folder must be new, empty or, with
``--resume``, a folder of *this* sweep (``check_sweep_folder``).
"""

from __future__ import annotations

import hashlib
import os
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mj_teleop._text import excerpt
from mj_teleop.errors import SceneError
from mj_teleop.scene import Scene, from_dict, to_toml, toml_value
from mj_teleop.sweep.grid import Axis, check_axes

__all__ = ["check_sweep_folder", "is_sweep_file", "load_sweep_toml", "sweep_toml"]


def sweep_toml(scene: Scene, axes: Sequence[Axis],
               captured: Mapping[str, tuple[str, str]] | None = None) -> str:
    """``sweep.toml``: the axes and the fully resolved base scene, re-runnable alone.

    ``captured``: the base scene's files copied beside it (``to_toml``'s); a file an
    axis varies is written with its resolved path.
    """
    from mj_teleop.versions import describe

    lines = ["# mj-teleop sweep: `mj-teleop sweep sweep.toml --out DIR` re-runs it;",
             "# the points are the cartesian product of the axes, in this order.",
             f"# made by: {describe()}", ""]
    for a in axes:
        values = [[_axis_file(k, x, scene) for k, x in zip(a.keys, v, strict=True)]
                  for v in a.values]
        lines.append("[[sweep.axis]]")
        lines.append(f"keys = {toml_value(list(a.keys))}")
        lines.append("values = [" + ", ".join(toml_value(v) for v in values) + "]")
        lines.append("")
    lines.append(f"[scene]\nname = {toml_value(scene.name)}\n")
    for line in to_toml(scene, captured).splitlines()[2:]:
        lines.append(f"[scene.{line[1:]}" if line.startswith("[") else line)
    return "\n".join(lines) + "\n"


def _axis_file(key: str, value: Any, scene: Scene) -> Any:
    """An axis value as sweep.toml keeps it: a file key's relative path resolved against the
    base scene's folder (where the points read it), anything else as it is."""
    from mj_teleop.channel import is_shipped_trace

    if key in ("human.file", "channel.trace") and isinstance(value, str) and value \
            and not (key == "channel.trace" and is_shipped_trace(value)):
        p = Path(value)
        if not p.is_absolute() and scene.path is not None:
            p = scene.path.parent / p
        return os.path.abspath(p)
    return value


def check_sweep_folder(out: Path, resume: bool, scene: Scene, axes: Sequence[Axis],
                       flag: str = "--out") -> None:
    """A sweep writes its rows into ``out`` as they finish (so an interrupted sweep keeps
    them for ``--resume``): ``out`` must be new, empty, or, with ``resume``, a folder of
    *this* sweep: its ``sweep.toml`` loads as a sweep file, is the one the sweep wrote
    (the SHA-256 its ``status.json`` records) and describes the same base scene and axes
    (``sweep_toml`` of both, comments aside).

    Raises:
      SceneError: naming ``flag``, the folder and what is accepted.
    """
    from mj_teleop import runfolder

    out = Path(out)
    if str(out).strip() == "":
        raise SceneError(f"{flag} '': an empty path; give a folder name such as sweeps/test")
    if not (out.is_dir() and not out.is_symlink() and any(out.iterdir())):
        runfolder.check_output_path(out, flag)
        return
    toml = out / "sweep.toml"
    if not toml.is_file():
        raise SceneError(f"{flag} {out}: the folder exists, is not empty and holds no "
                         "sweep (no sweep.toml); it is left alone: choose a new or empty "
                         "folder")
    if not resume:
        raise SceneError(f"{flag} {out}: holds a sweep already; add --resume to finish it, "
                         "or choose another folder")
    try:
        old_scene, old_axes = load_sweep_toml(toml)
    except SceneError as exc:
        raise SceneError(f"{flag} {out}: --resume: its sweep.toml is not a sweep file: "
                         f"{exc}") from None
    text = runfolder.read_status(out).get("sweep_toml_sha256")
    if text and hashlib.sha256(toml.read_bytes()).hexdigest() != text:
        raise SceneError(f"{flag} {out}: --resume: its sweep.toml was edited after the sweep "
                         "wrote it (the SHA-256 in status.json differs), so its rows may not be "
                         "its points; run the edited file into a new folder")
    want, have = _identity(scene, axes), _identity(old_scene, old_axes)
    if want != have:
        diff = next((f"{a!r} here, {b!r} there"
                     for a, b in zip(want, have, strict=False) if a != b),
                    "a different number of lines")
        raise SceneError(f"{flag} {out}: --resume: the folder holds a different sweep (its "
                         f"sweep.toml differs: {diff}); resume it with its own sweep.toml, or "
                         "choose another folder")


def _identity(scene: Scene, axes: Sequence[Axis]) -> list[str]:
    """A sweep as ``sweep.toml`` states it, comments left out, with each copied file named
    by its SHA-256 (so the same sweep read back from its folder is the same)."""
    from mj_teleop.runfolder import planned_copies

    captured = {k: (sha, sha) for k, (_, sha, _) in planned_copies(scene).items()}
    return [line for line in sweep_toml(scene, axes, captured).splitlines()
            if line.strip() and not line.startswith("#")]


def load_sweep_toml(path: str | Path) -> tuple[Scene, list[Axis]]:
    """The base scene and axes of a ``sweep.toml``, validated like a scene file.

    Raises:
      SceneError: naming the file, the field (``sweep.axis[i].keys``, ...), the value
        and what is accepted.
    """
    from mj_teleop.scene import read_toml

    p = Path(path)
    data = read_toml(p, "sweep file")
    base = data.get("scene")
    sweep_table = data.get("sweep")
    if not isinstance(base, dict) or not isinstance(sweep_table, dict):
        raise SceneError(f"{p}: not a sweep file: it needs a [scene] table and "
                         "[[sweep.axis]] tables (mj-teleop sweep writes one as sweep.toml)")
    raw_axes = sweep_table.get("axis")
    if not isinstance(raw_axes, list) or not raw_axes:
        raise SceneError(f"{p}: sweep.axis = {excerpt(raw_axes)}: needs at least one "
                         "[[sweep.axis]] table with keys and values")
    axes = [_axis_from_toml(a, f"{p}: sweep.axis[{i}]") for i, a in enumerate(raw_axes)]
    base = dict(base)
    name = base.pop("name", p.stem)
    if not isinstance(name, str):
        raise SceneError(f"{p}: scene.name = {excerpt(name)}: expected a string")
    return from_dict(base, path=p, name=name), check_axes(axes)


def _axis_from_toml(a: Any, where: str) -> Axis:
    """One ``[[sweep.axis]]``: ``keys`` a non-empty list of scene keys, ``values`` a
    non-empty list of points, each a list with one value per key."""
    if not isinstance(a, dict) or set(a) != {"keys", "values"}:
        raise SceneError(f"{where}: expected a table of exactly keys and values, got "
                         f"{excerpt(a)}")
    keys, values = a["keys"], a["values"]
    if not (isinstance(keys, list) and keys and all(isinstance(k, str) and "." in k
                                                    for k in keys)):
        raise SceneError(f"{where}.keys = {excerpt(keys)}: expected a non-empty list of "
                         'scene keys such as ["wall.stiffness"]')
    if len(set(keys)) != len(keys):
        raise SceneError(f"{where}.keys = {excerpt(keys)}: a key is listed twice")
    if not isinstance(values, list) or not values:
        raise SceneError(f"{where}.values = {excerpt(values)}: expected a non-empty list of "
                         f"points, each a list of {len(keys)} value(s) (one per key)")
    for j, v in enumerate(values):
        if not (isinstance(v, list) and len(v) == len(keys)
                and all(isinstance(x, (int, float, str, bool)) for x in v)):
            raise SceneError(f"{where}.values[{j}] = {excerpt(v)}: expected a list of "
                             f"{len(keys)} number(s) or string(s), one per key {keys}")
    return Axis(tuple(keys), tuple(tuple(v) for v in values))


def is_sweep_file(path: str | Path) -> bool:
    """Whether ``path`` is a ``.toml`` file with a ``[sweep]`` table (a sweep to re-run)."""
    from mj_teleop._text import MAX_TEXT_BYTES, read_user_file

    p = Path(path)
    if p.suffix != ".toml" or not p.is_file():
        return False
    try:
        return "sweep" in tomllib.loads(read_user_file(p, str(p), MAX_TEXT_BYTES)
                                        .decode("utf-8"))
    except (SceneError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return False
