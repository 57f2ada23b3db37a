"""A sweep's grid: its axes, the SPEC strings that give an axis its values, and its points.

An axis is one or more scene keys (anything ``--set`` accepts) and the values
they take together (``Axis``).  The points are the cartesian product of the
axes, in grid order (the last axis varies fastest), each the base scene with
its overrides applied and validated (``expand``), so a bad key, a bad value or
a delay that is not a whole number of ticks is refused before anything runs.

A SPEC (``parse_spec``) is the grid's text form of an axis's values:
``start:stop:count``, ``start:stop:count:log`` or ``v1,v2,...``; the API
takes one as a value (``sweep(scene, {"channel.T1": "0.05:0.3:6"})``) and the
command line's ``--grid``/``--zip`` flags are read into axes by
``cli/sweep.py``.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mj_teleop.errors import SceneError
from mj_teleop.scene import Scene, toml_value

__all__ = [
    "MAX_POINTS",
    "SPEC_DIGITS",
    "Axis",
    "Point",
    "axes_from_grid",
    "check_axes",
    "expand",
    "parse_spec",
    "scene_hash",
]

#: Values from a linear or log spec are rounded to this many significant
#: digits, so ``0:1:11`` gives 0.1 (as ``--set channel.T1=0.1`` would), not
#: numpy's 0.10000000000000001.
SPEC_DIGITS = 12
#: The most points one sweep takes.  Each is validated up front (measured: about 1 ms
#: and 2 kB apiece) and then run: 10^5 points of the 12 s default scene take about
#: 1.5 minutes and 0.2 GB to validate and 6 CPU-hours to run.
MAX_POINTS = 100_000
_zip = zip  # the builtin, for functions whose ``zip`` argument shadows it


@dataclass(frozen=True)
class Axis:
    """Keys varied together, and the values they take (one tuple per step)."""

    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]

    def __len__(self) -> int:
        return len(self.values)


def parse_spec(spec: str, flag: str = "--grid") -> list[Any]:
    """``start:stop:count`` (linear), ``start:stop:count:log`` or ``v1,v2,...``.

    List items are read as ``--set`` reads a value: TOML (numbers, booleans,
    quoted strings), or else a bare word (``pd``).

    >>> parse_spec("1:3:3"), parse_spec("0.1:10:3:log"), parse_spec("pd,smc")
    ([1.0, 2.0, 3.0], [0.1, 1.0, 10.0], ['pd', 'smc'])
    """
    spec = spec.strip()
    if ":" in spec and "," not in spec:
        return _parse_range(spec, flag)
    items = [s.strip() for s in spec.split(",")]
    if not all(items):
        raise SceneError(f"{flag} ...={spec}: an empty item in the comma list")
    return [_parse_value(s) for s in items]


def _parse_range(spec: str, flag: str) -> list[float]:
    """``start:stop:count`` (``numpy.linspace``) or ``start:stop:count:log`` (``geomspace``),
    rounded to ``SPEC_DIGITS``."""
    parts = spec.split(":")
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
        raise SceneError(f"{flag} ...={spec}: expected start:stop:count, "
                         "start:stop:count:log or a comma list v1,v2,...")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise SceneError(f"{flag} ...={spec}: start and stop must be numbers") from None
    try:
        count = int(parts[2])
    except ValueError:
        count = 0
    if count < 1:
        raise SceneError(f"{flag} ...={spec}: count = {parts[2]!r} must be a whole "
                         "number >= 1")
    if count > MAX_POINTS:
        raise SceneError(f"{flag} ...={spec}: count = {count} is more than the "
                         f"{MAX_POINTS} points a sweep takes")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise SceneError(f"{flag} ...={spec}: start and stop must be finite")
    if len(parts) == 4:
        if start <= 0 or stop <= 0:
            raise SceneError(f"{flag} ...={spec}: a log spec needs start, stop > 0")
        raw = np.geomspace(start, stop, count)
    else:
        raw = np.linspace(start, stop, count)
    return [float(f"{v:.{SPEC_DIGITS}g}") for v in raw]


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def axes_from_grid(grid: Mapping[str, Any] | Sequence[Axis],
                   zip: Mapping[str, Any] | None = None) -> list[Axis]:  # noqa: A002
    """The API's grid: ``{key: values or SPEC}`` (a cartesian product, in order) plus an
    optional ``zip={key: values}`` axis varied in step; or a list of ``Axis``."""
    if not isinstance(grid, Mapping):
        axes = list(grid)
        if not all(isinstance(a, Axis) for a in axes):
            raise TypeError("grid must be a mapping {key: values} or a list of Axis")
        return check_axes(axes + (axes_from_grid({}, zip) if zip else []))

    def values(key: str, v: Any, flag: str) -> list[Any]:
        if isinstance(v, str):
            return parse_spec(v, flag)
        out = [x.item() if isinstance(x, np.generic) else x for x in v]
        if not out:
            raise SceneError(f"{flag} {key}: no values")
        return out

    axes = [Axis((k,), tuple((x,) for x in values(k, v, "grid"))) for k, v in grid.items()]
    if zip:
        cols = {k: values(k, v, "zip") for k, v in zip.items()}
        if len({len(c) for c in cols.values()}) != 1:
            raise SceneError("zip: the zipped keys need the same number of values, got "
                             + ", ".join(f"{k}: {len(c)}" for k, c in cols.items()))
        axes.append(Axis(tuple(cols), tuple(_zip(*cols.values(), strict=True))))
    return check_axes(axes)


def check_axes(axes: list[Axis]) -> list[Axis]:
    """``axes`` if there is one at least and no key is on two of them."""
    seen: set[str] = set()
    for a in axes:
        for k in a.keys:
            if k in seen:
                raise SceneError(f"the key {k} is swept twice (give each key to one axis)")
            seen.add(k)
    if not axes:
        raise SceneError("a sweep needs at least one axis (--grid KEY=SPEC or --zip KEY=SPEC)")
    return axes


@dataclass(frozen=True)
class Point:
    """One point of the grid: its index in grid order, its overrides and its scene."""

    index: int
    values: tuple[tuple[str, Any], ...]
    scene: Scene
    hash: str

    @property
    def overrides(self) -> list[str]:
        """The point's values as ``--set`` strings, ``key=value`` (a string as it is, any
        other value as TOML)."""
        return [f"{k}={_override_text(v)}" for k, v in self.values]


def _override_text(v: Any) -> str:
    return v if isinstance(v, str) else toml_value(v)


def scene_hash(scene: Scene) -> str:
    """The point's identity for ``--resume``: ``Scene.content_hash`` (the fully resolved
    TOML and the content of every file it reads), not its file name."""
    return scene.content_hash()


def expand(scene: Scene, axes: Sequence[Axis]) -> list[Point]:
    """Every point of the grid, validated; ``SceneError`` names the first bad one.

    Raises:
      SceneError: also for a grid of more than ``MAX_POINTS`` points, counted before
        anything is built.
    """
    n = math.prod(len(a) for a in axes)
    if n > MAX_POINTS:
        sizes = " x ".join(f"{len(a)} ({', '.join(a.keys)})" for a in axes)
        raise SceneError(f"the grid has {n} points ({sizes}), more than the {MAX_POINTS} a "
                         "sweep takes (each is validated before anything runs, then run for "
                         f"sim.duration = {scene.sim.duration:g} s); use fewer values per "
                         "axis, or split the grid into several sweeps")
    points = []
    for i, combo in enumerate(itertools.product(*(a.values for a in axes))):
        values = tuple((k, v) for a, vals in zip(axes, combo, strict=True)
                       for k, v in zip(a.keys, vals, strict=True))
        overrides = [f"{k}={_override_text(v)}" for k, v in values]
        try:
            s = scene.with_overrides(overrides)
        except SceneError as exc:
            raise SceneError(f"sweep point {i} ({', '.join(overrides)}): {exc}") from None
        points.append(Point(i, values, s, scene_hash(s)))
    return points
