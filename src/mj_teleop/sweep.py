"""Parameter sweeps: many runs of one scene on any ``concurrent.futures.Executor``.

A sweep is a base scene and a list of *axes*.  Each axis is one or more scene
keys (anything ``--set`` accepts) and the values they take together; the
points are the cartesian product of the axes, in grid order (the last axis
varies fastest).  Every point is the base scene with its overrides applied
and validated up front (``Scene.with_overrides``), so a bad key, a bad value
or a delay that is not a whole number of ticks is refused before anything
runs or is written.

Each point runs ``simulate.run`` and ``metrics.compute`` in a worker and
returns a row: the point's values, every metric, ``status`` (``ok``,
``diverged``, ``error``), the error message, the divergence time, the run's
wall time and the scene's content hash (sha256 of ``scene.to_toml``).  A
run's result depends on its scene only (the seed is ``sim.seed``), so a row
is the same whatever the executor and the number of workers.

The executor is anything with ``submit(fn, *args) -> Future``: a local
``ProcessPoolExecutor``, the in-process ``InProcessExecutor``, Dask's
``Client.get_executor(pure=False)``, or a user's own.  pandas, pyarrow,
xarray and distributed are optional (``pip install 'mj-teleop[sweep]'``);
without them a sweep still runs and writes ``sweep.csv``.

Outputs (``write_tables``): ``sweep.csv`` (rewritten atomically as rows
complete, at most once a second, and at the end), ``sweep.parquet`` (at the
end, with pandas and pyarrow), ``sweep.toml`` (the base scene and the axes:
``mj-teleop sweep DIR/sweep.toml`` re-runs the sweep from it alone) and, with
``keep_runs``, ``runs/<hash>/`` per point (``write_point_run``).

No argparse here: the command is ``cli/sweep.py``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import hashlib
import io
import itertools
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop._text import excerpt
from mj_teleop.errors import (
    ArgumentError,
    DependencyNotInstalled,
    OutputError,
    SceneError,
)
from mj_teleop.interrupts import raise_if_pending
from mj_teleop.scene import Scene, from_dict, to_toml, toml_value

STATUSES = ("ok", "diverged", "error")
#: The columns every row has besides the axis keys and the metrics.
INFO_COLUMNS = ("status", "error", "diverged_at", "wall_time", "hash")
EXTRA = "pip install 'mj-teleop[sweep]'"
#: Values from a linear or log spec are rounded to this many significant
#: digits, so ``0:1:11`` gives 0.1 (as ``--set channel.T1=0.1`` would), not
#: numpy's 0.10000000000000001.
SPEC_DIGITS = 12
_zip = zip  # the builtin, for functions whose ``zip`` argument shadows it


# ---------------------------------------------------------------------------
# The grid
# ---------------------------------------------------------------------------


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
    """
    spec = spec.strip()
    if ":" in spec and "," not in spec:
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
    items = [s.strip() for s in spec.split(",")]
    if not all(items):
        raise SceneError(f"{flag} ...={spec}: an empty item in the comma list")
    return [_parse_value(s) for s in items]


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _split_flag(item: str, flag: str) -> tuple[tuple[str, ...], str]:
    keys, sep, spec = item.partition("=")
    names = tuple(k.strip() for k in keys.split(","))
    if not sep or not spec.strip() or not all("." in k for k in names):
        raise SceneError(f"{flag} {item!r}: expected KEY=SPEC (or KEY1,KEY2=SPEC), "
                         "for example --grid channel.T1=0.05:0.3:6")
    return names, spec


def parse_axes(grid: Sequence[str] = (), zip_: Sequence[str] = ()) -> list[Axis]:
    """The CLI's ``--grid`` and ``--zip`` flags as axes.

    ``--grid KEY=SPEC`` is one axis; ``--grid K1,K2=SPEC`` gives K1 and K2 the
    same values (``channel.T1,channel.T2``).  All ``--zip KEY=SPEC`` together
    make one axis whose keys vary in step; their specs must have equal length.
    The zip axis comes after the grid axes.
    """
    axes = []
    for item in grid:
        keys, spec = _split_flag(item, "--grid")
        vals = parse_spec(spec, "--grid")
        axes.append(Axis(keys, tuple(tuple([v] * len(keys)) for v in vals)))
    if zip_:
        keys_all: list[str] = []
        columns: list[list[Any]] = []
        for item in zip_:
            keys, spec = _split_flag(item, "--zip")
            vals = parse_spec(spec, "--zip")
            for k in keys:
                keys_all.append(k)
                columns.append(vals)
        lengths = {len(c) for c in columns}
        if len(lengths) != 1:
            raise SceneError("--zip: the zipped keys need the same number of values, got "
                             + ", ".join(f"{k}: {len(c)}" for k, c in zip(keys_all, columns,
                                                                          strict=True)))
        axes.append(Axis(tuple(keys_all), tuple(zip(*columns, strict=True))))
    return _check_axes(axes)


def axes_from_grid(grid: Mapping[str, Any] | Sequence[Axis],
                   zip: Mapping[str, Any] | None = None) -> list[Axis]:  # noqa: A002
    """The API's grid: ``{key: values or SPEC}`` (a cartesian product, in order) plus an
    optional ``zip={key: values}`` axis varied in step; or a list of ``Axis``."""
    if not isinstance(grid, Mapping):
        axes = list(grid)
        if not all(isinstance(a, Axis) for a in axes):
            raise TypeError("grid must be a mapping {key: values} or a list of Axis")
        return _check_axes(axes + (axes_from_grid({}, zip) if zip else []))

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
    return _check_axes(axes)


def _check_axes(axes: list[Axis]) -> list[Axis]:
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
        return [f"{k}={_override_text(v)}" for k, v in self.values]


def _override_text(v: Any) -> str:
    return v if isinstance(v, str) else toml_value(v)


def scene_hash(scene: Scene) -> str:
    """The point's identity for ``--resume``: ``Scene.content_hash`` (the fully resolved
    TOML and the content of every file it reads), not its file name."""
    return scene.content_hash()


#: The most points one sweep takes.  Each is validated up front (measured: about 1 ms
#: and 2 kB apiece) and then run: 10^5 points of the 12 s default scene take about
#: 1.5 minutes and 0.2 GB to validate and 6 CPU-hours to run.
MAX_POINTS = 100_000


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


# ---------------------------------------------------------------------------
# One point, in a worker
# ---------------------------------------------------------------------------


def metric_names() -> list[str]:
    """The keys of ``metrics.json``, in order (a row of a failed point has them empty)."""
    from mj_teleop import metrics
    from mj_teleop.trajectory import COLUMNS, Trajectory

    cols = {c: np.zeros(3) for c in COLUMNS}
    return list(metrics.compute(Trajectory(columns=cols)))


def run_point(scene: Scene, keep_trajectory: bool = False) -> dict[str, Any]:
    """Run one scene; never raises for a run that diverges or fails.

    Returns ``{"status", "error", "diverged_at", "wall_time", "metrics",
    "trajectory"}`` (the trajectory only with ``keep_trajectory``; a diverged
    run's is the part before the divergence).
    """
    from mj_teleop import metrics, simulate

    t0 = time.perf_counter()
    out: dict[str, Any] = {"status": "ok", "error": None, "diverged_at": None,
                           "metrics": None, "trajectory": None}
    try:
        traj, exc = simulate.run_or_diverged(scene)
        if exc is None:
            out["metrics"] = metrics.compute(traj)
        else:
            out.update(status="diverged", error=str(exc), diverged_at=float(exc.time))
        if keep_trajectory:
            out["trajectory"] = traj
    except Exception as exc:  # a sweep reports a failed point as a row, never crashes
        out.update(status="error", error=f"{type(exc).__name__}: {exc}")
    out["wall_time"] = time.perf_counter() - t0
    return out


def write_point_run(folder: Path, scene: Scene, result: Mapping[str, Any]) -> Path:
    """A point's run folder, written as ``mj-teleop run`` writes one (``runfolder.write_run``):
    ``trajectory.npz``, ``scene.toml``, ``metrics.json`` when it finished, and
    ``status.json`` (``ok``, ``diverged`` or ``error`` with the message), so
    ``render``, ``plot`` and ``--rrd`` accept it like any other.
    """
    from mj_teleop import runfolder
    from mj_teleop.files import atomic_write_text

    # Whole or not at all, like any run folder: a full disk leaves no half-written point.
    with runfolder.OutputFolder(folder, "sweep", flag="") as tmp:
        traj = result.get("trajectory")
        if traj is not None:
            runfolder.write_run(tmp, scene, traj, result.get("metrics"))
        else:  # the point raised before it had a trajectory
            atomic_write_text(tmp / runfolder.SCENE, to_toml(scene))
        runfolder.write_status(tmp, "sweep", result.get("status", "error"),
                               result.get("error") or "")
    return folder


# ---------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------


class InProcessExecutor(cf.Executor):
    """Runs each call at ``submit``, in this process (``--jobs 1``)."""

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            f.set_exception(exc)
        return f


def check_executor_address(address: str | None) -> None:
    """Refuse an ``--executor`` value that is not one of the accepted forms (exit 2)."""
    if address is None or address == "dask-local":
        return
    for prefix in ("dask://", "tcp://", "tls://"):
        if address.startswith(prefix) and len(address) > len(prefix):
            return
    raise SceneError(f"--executor {address!r}: expected dask://HOST:PORT, tcp://HOST:PORT "
                     "(an existing Dask scheduler) or dask-local (a LocalCluster)")


def _require_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise DependencyNotInstalled(
            f"the Dask executor needs distributed, which is not installed: {EXTRA}") from None
    return distributed


@contextlib.contextmanager
def open_executor(jobs: int | None = None, address: str | None = None,
                  log: Callable[[str], None] | None = None) -> Iterator[tuple[cf.Executor, str]]:
    """The executor for ``--jobs`` / ``--executor``, and a label; shut down on exit.

    ``address`` None: a ``ProcessPoolExecutor`` of ``jobs`` workers (default
    the CPU count), or ``InProcessExecutor`` for ``jobs == 1``.
    ``dask://HOST:PORT`` / ``tcp://...``: ``distributed.Client(address).get_executor``.
    ``dask-local``: a ``LocalCluster`` of ``jobs`` single-thread workers.
    """
    check_executor_address(address)
    n = jobs or os.cpu_count() or 1
    if address is None:
        if n == 1:
            yield InProcessExecutor(), "in-process"
            return
        import multiprocessing as mp

        # forkserver: the workers never inherit this process's threads (a Dask
        # client's, a GL context's) as fork would; it is Python 3.14's default.
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver" if "forkserver" in methods else None)
        ex = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        try:
            yield ex, f"{n} processes"
        except BaseException:  # an error or an interrupt: stop the running points now
            _stop_workers(ex)
            raise
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        return
    distributed = _require_distributed()
    with contextlib.ExitStack() as stack:
        if address == "dask-local":
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True))
            client = stack.enter_context(distributed.Client(cluster))
            if log is not None:
                log(f"dask-local: {n} workers, dashboard {client.dashboard_link}")
            label = f"dask-local, {n} workers"
        else:
            addr = "tcp://" + address[len("dask://"):] if address.startswith("dask://") \
                else address
            try:
                client = stack.enter_context(distributed.Client(addr, timeout=10))
            except OSError as exc:
                raise SceneError(f"--executor {address}: cannot reach a Dask scheduler at "
                                 f"{addr}: {exc}") from None
            label = f"dask {addr}"
        ex = client.get_executor(pure=False)  # every point runs; Dask never deduplicates
        try:
            yield ex, label
        finally:
            ex.shutdown(wait=False)


def _stop_workers(ex: cf.ProcessPoolExecutor) -> None:
    """Kill a pool's worker processes (their points are abandoned): an interrupted sweep
    stops within a second instead of waiting for the points that are running."""
    kill = getattr(ex, "kill_workers", None)  # Python 3.14
    if kill is not None:
        kill()
        return
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.kill()


# ---------------------------------------------------------------------------
# The table
# ---------------------------------------------------------------------------


def _row(point: Point, result: Mapping[str, Any], names: Sequence[str]) -> dict[str, Any]:
    row: dict[str, Any] = {"point": point.index}
    row.update(dict(point.values))
    m = result.get("metrics") or {}
    row.update({k: m.get(k) for k in names})
    row.update({k: result.get(k) for k in INFO_COLUMNS if k != "hash"})
    row["hash"] = point.hash
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def _read_cell(text: str, name: str) -> Any:
    if text == "":
        return None
    if name in ("status", "error", "hash"):
        return text
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text


def read_finished(path: Path, names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``hash -> result`` for the rows of an earlier ``sweep.csv`` with status ``ok``.

    A row is reused only if it has every metric column of this version.
    """
    from mj_teleop._text import MAX_TABLE_BYTES, read_user_file

    if not path.exists():
        return {}
    try:
        text = read_user_file(path, f"--resume: {path}", MAX_TABLE_BYTES).decode("utf-8")
    except UnicodeDecodeError:
        raise SceneError(f"--resume: {path}: not a sweep table (not UTF-8 text)") from None
    reader = csv.DictReader(io.StringIO(text))
    header = reader.fieldnames or []
    if not set(names) | set(INFO_COLUMNS) <= set(header):
        return {}
    done: dict[str, dict[str, Any]] = {}
    for r in reader:
        if r.get("status") != "ok" or not r.get("hash"):
            continue
        done[r["hash"]] = {
            "status": "ok", "error": None, "diverged_at": None,
            "wall_time": _read_cell(r["wall_time"], "wall_time"),
            "metrics": {k: _read_cell(r[k], k) for k in names}, "trajectory": None}
    return done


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
        values = [[_axis_file(k, x, scene) for k, x in _zip(a.keys, v, strict=True)]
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
        diff = next((f"{a!r} here, {b!r} there" for a, b in _zip(want, have) if a != b),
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
    return from_dict(base, path=p, name=name), _check_axes(axes)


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


def _pandas() -> Any:
    try:
        import pandas
    except ImportError:
        raise DependencyNotInstalled(f"a sweep's DataFrame needs pandas: {EXTRA}") from None
    return pandas


def has_parquet() -> bool:
    import importlib.util

    try:
        return all(importlib.util.find_spec(m) is not None for m in ("pandas", "pyarrow"))
    except ValueError:  # a module set to None in sys.modules (how tests hide one)
        return False


# ---------------------------------------------------------------------------
# The result
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepResult:
    """The rows of a sweep in grid order, with its base scene and axes.

    ``table`` is a pandas DataFrame (one row per point); ``to_xarray()`` has one
    dimension per axis; ``plot(x=..., y=..., hue=...)`` draws a metric.
    """

    scene: Scene
    axes: tuple[Axis, ...]
    rows: tuple[dict[str, Any], ...]
    columns: tuple[str, ...]
    ran: int = 0
    resumed: int = 0
    elapsed: float = 0.0
    executor: str = ""
    complete: bool = True
    out: Path | None = field(default=None, compare=False)

    @property
    def table(self) -> Any:
        """The rows as a pandas DataFrame (needs pandas)."""
        return self.to_pandas()

    def to_pandas(self) -> Any:
        return dataframe(self.columns, self.rows)

    def counts(self) -> dict[str, int]:
        return {s: sum(r["status"] == s for r in self.rows) for s in STATUSES}

    def to_xarray(self) -> Any:
        """An ``xarray.Dataset``: one dimension per axis (named by its first key; the
        other keys of a zipped axis are coordinates along it), one variable per column."""
        try:
            import xarray as xr
        except ImportError:
            raise DependencyNotInstalled(f"SweepResult.to_xarray needs xarray: {EXTRA}") from None
        if not self.complete:
            raise ValueError("to_xarray needs every point of the grid (the sweep is incomplete)")
        shape = tuple(len(a) for a in self.axes)
        dims = [a.keys[0] for a in self.axes]
        coords: dict[str, Any] = {}
        for a in self.axes:
            for j, k in enumerate(a.keys):
                coords[k] = (a.keys[0], [v[j] for v in a.values])
        keys = {k for a in self.axes for k in a.keys}
        data = {}
        for c in self.columns:
            if c in keys:
                continue
            col = [r.get(c) for r in self.rows]
            if c not in ("status", "error", "hash"):
                col = [np.nan if v is None else v for v in col]
            data[c] = (dims, np.asarray(col, dtype=object if c in ("status", "error", "hash")
                                        else float).reshape(shape))
        return xr.Dataset(data, coords=coords, attrs={"scene": self.scene.name})

    def plot(self, y: str, x: str | None = None, hue: str | None = None, ax: Any = None,
             path: str | Path | None = None) -> Any:
        """``y`` (a metric) against the key ``x``, one line per value of ``hue``.

        Draws on ``ax`` or on a new ``matplotlib.figure.Figure`` (never pyplot),
        saves a PNG to ``path`` if given, and returns the figure.  Points that
        did not finish ``ok`` are gaps.  Keys not named must have one value.
        """
        from matplotlib.figure import Figure

        keys = [k for a in self.axes for k in a.keys]
        x = x or keys[0]
        for name, k in (("x", x), ("hue", hue)):
            if k is not None and k not in keys:
                raise ValueError(f"plot {name}={k!r}: not a swept key (swept: {', '.join(keys)})")
        if y not in self.columns or y in keys:
            raise ValueError(f"plot y={y!r}: not a column of the table")
        used = {a.keys[0] for a in self.axes if x in a.keys or (hue and hue in a.keys)}
        other = [a.keys[0] for a in self.axes if a.keys[0] not in used and len(a) > 1]
        if other:
            raise ValueError(f"plot: the axes {', '.join(other)} have several values; "
                             "give them as x or hue, or sweep them out")
        fig = ax.figure if ax is not None else Figure(figsize=(6.5, 4.0))
        ax = ax if ax is not None else fig.add_subplot()
        groups: dict[Any, list[tuple[Any, float]]] = {}
        for r in self.rows:
            v = r.get(y)
            yv = float(v) if (r["status"] == "ok" and v is not None) else np.nan
            groups.setdefault(r[hue] if hue else None, []).append((r[x], yv))
        for g, pts in groups.items():
            xs, ys = zip(*pts, strict=True)
            ax.plot(xs, ys, marker="o", label=f"{hue} = {g}" if hue else None)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.grid(True, alpha=0.3)
        if hue:
            ax.legend(fontsize="small")
        if path is not None:
            from mj_teleop.files import atomic_write_bytes, png_bytes

            atomic_write_bytes(Path(path), png_bytes(fig, dpi=120))
        return fig

    def write_tables(self, out: Path, parquet: bool = True) -> list[Path]:
        """``sweep.csv``, ``sweep.parquet`` (with pandas and pyarrow) and ``sweep.toml``."""
        return write_tables(out, self.scene, self.axes, self.columns, self.rows, parquet)


def dataframe(columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> Any:
    """The rows as a pandas DataFrame with one dtype a column: numbers float64 (a
    missing value NaN; whole numbers without gaps int64), booleans ``boolean``, text object."""
    pd = _pandas()
    data = {}
    for c in columns:
        col = [r.get(c) for r in rows]
        present = [v for v in col if v is not None]
        if present and all(isinstance(v, bool) for v in present):
            data[c] = pd.array(col, dtype="boolean")
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present) \
                and len(present) == len(col):
            data[c] = np.asarray(col, dtype=np.int64)
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present) \
                and (present or c not in ("status", "error", "hash")):
            data[c] = np.asarray([np.nan if v is None else v for v in col], dtype=float)
        else:
            data[c] = pd.Series(col, dtype=object)
    return pd.DataFrame(data, columns=list(columns))


def write_tables(out: Path, scene: Scene, axes: Sequence[Axis], columns: Sequence[str],
                 rows: Sequence[Mapping[str, Any]], parquet: bool = True) -> list[Path]:
    from mj_teleop.files import atomic_output, atomic_write_text
    from mj_teleop.runfolder import capture_files

    atomic_write_text(out / "sweep.csv", csv_text(columns, rows))
    captured, _ = capture_files(out, scene)  # the folder re-runs the sweep on its own
    atomic_write_text(out / "sweep.toml", sweep_toml(scene, axes, captured))
    written = [out / "sweep.csv", out / "sweep.toml"]
    if parquet and has_parquet():
        df = dataframe(columns, rows)
        with atomic_output(out / "sweep.parquet", suffix=".parquet") as tmp:
            df.to_parquet(tmp, index=False)
        written.append(out / "sweep.parquet")
    return written


# ---------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------


def sweep(scene: Scene, grid: Mapping[str, Any] | Sequence[Axis], *,
          zip: Mapping[str, Any] | None = None,  # noqa: A002
          executor: cf.Executor | None = None, out: str | Path | None = None,
          keep_runs: bool = False, resume: bool = False,
          progress: Callable[..., None] | None = None,
          write_every: float = 1.0) -> SweepResult:
    """Run every point of ``grid`` on ``executor`` and return the table.

    Args:
      scene: the base scene (``load_scene``).
      grid: ``{key: values}`` (values a sequence or a SPEC string such as
        ``"0.05:0.3:6"``), a cartesian product in order; or a list of ``Axis``.
      zip: ``{key: values}`` varied in step, as one more axis.
      executor: any ``concurrent.futures.Executor``, or an object whose
        ``submit(fn, *args)`` returns a ``concurrent.futures.Future``; default
        in-process.  Each point is ``executor.submit(run_point, scene, keep)``.
      out: a folder for ``sweep.csv``/``.parquet``/``.toml`` (rows are written as
        they complete); ``None`` writes nothing.
      keep_runs: also write ``out/runs/<hash>/`` per point.
      resume: reuse rows of ``out/sweep.csv`` whose hash has status ok.
      progress: called as ``progress(done, total, failed=n)``.

    Raises:
      SceneError: a bad key or value, before anything runs or is written.
    """
    if not isinstance(scene, Scene):
        raise ArgumentError(f"sweep: scene = {excerpt(scene)}: expected a Scene "
                            "(mj_teleop.load_scene(path or name))")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ArgumentError(f"sweep: executor = {excerpt(executor)}: expected a "
                            "concurrent.futures.Executor (an object with submit)")
    if progress is not None and not callable(progress):
        raise ArgumentError(f"sweep: progress = {excerpt(progress)}: expected a callable "
                            "progress(done, total, failed=n), or None")
    if not (isinstance(write_every, (int, float)) and write_every >= 0):
        raise SceneError(f"sweep: write_every = {excerpt(write_every)}: expected seconds >= 0")
    axes = axes_from_grid(grid, zip)
    points = expand(scene, axes)  # validates every point before anything runs
    names = metric_names()
    columns = ("point", *[k for a in axes for k in a.keys], *names, *INFO_COLUMNS)
    out_dir = Path(out) if out is not None else None
    if keep_runs and out_dir is None:
        raise SceneError("keep_runs needs an output folder (out=...)")
    if out_dir is None:
        return _sweep(scene, axes, points, names, columns, executor, None, keep_runs, {},
                      progress, write_every)
    check_sweep_folder(out_dir, resume, scene, axes, flag="out")
    from mj_teleop import runfolder

    with runfolder.folder_lock(out_dir, "out"):
        done = read_finished(out_dir / "sweep.csv", names) if resume else {}
        return _sweep(scene, axes, points, names, columns, executor, out_dir, keep_runs, done,
                      progress, write_every)


def _sweep(scene: Scene, axes: Sequence[Axis], points: Sequence[Point], names: Sequence[str],
           columns: tuple[str, ...], executor: Any, out_dir: Path | None, keep_runs: bool,
           done: Mapping[str, Any], progress: Callable[..., None] | None,
           write_every: float) -> SweepResult:
    """``sweep``'s body, with the folder (if any) checked and locked."""
    rows: dict[int, dict[str, Any]] = {}
    for p in points:
        if p.hash in done:
            rows[p.index] = _row(p, done[p.hash], names)
    resumed = len(rows)
    todo = [p for p in points if p.index not in rows]
    executor = executor if executor is not None else InProcessExecutor()
    made: list[Path] = []
    if out_dir is not None:
        from mj_teleop import runfolder

        with runfolder.output_errors("", out_dir):
            made = runfolder.make_parents(out_dir)
    t0 = time.monotonic()
    last_write = [t0]
    failed = [0]

    def ordered() -> list[dict[str, Any]]:
        return [rows[i] for i in sorted(rows)]

    def flush(final: bool = False) -> None:
        if out_dir is None:
            return
        if final:
            # An unfinished sweep skips the parquet (pandas alone takes a second to import)
            write_tables(out_dir, scene, axes, columns, ordered(), parquet=complete)
            from mj_teleop import runfolder

            # Last, like a run folder's: what the folder holds and which build made it, and
            # the sweep.toml it wrote (--resume refuses one edited since).
            runfolder.write_status(out_dir, "sweep", "ok" if complete else "partial",
                                   f"{len(rows)} of {len(points)} points",
                                   sweep_toml_sha256=hashlib.sha256(
                                       (out_dir / "sweep.toml").read_bytes()).hexdigest())
        else:
            from mj_teleop.files import atomic_write_text

            atomic_write_text(out_dir / "sweep.csv", csv_text(columns, ordered()))
        last_write[0] = time.monotonic()

    def finish(p: Point, result: Mapping[str, Any]) -> None:
        raise_if_pending()  # a signal a callback swallowed: stop here, the rows are kept
        if keep_runs and out_dir is not None:  # first: a row is recorded with its run folder
            write_point_run(out_dir / "runs" / p.hash, p.scene, result)
        rows[p.index] = _row(p, result, names)
        if result["status"] != "ok":
            failed[0] += 1
        if time.monotonic() - last_write[0] >= write_every:
            flush()
        if progress is not None:
            progress(len(rows), len(points), failed=failed[0])

    complete = False
    stopped: OSError | None = None  # the folder refused a write: stop, keep what is whole
    try:
        if out_dir is not None:
            flush(final=not todo)
        if progress is not None:
            progress(len(rows), len(points), failed=0)
        futures: dict[Any, Point] = {}
        for p in todo:
            f = _submit(executor, p, keep_runs)
            if f.done():  # an in-process executor: record it now, in grid order
                finish(p, _result_of(f))
            else:
                futures[f] = p
        for f in cf.as_completed(futures):
            finish(futures.pop(f), _result_of(f))
        complete = True
    except OSError as exc:
        stopped = exc
    except OutputError as exc:  # a point's run folder (runfolder.OutputFolder)
        stopped = exc.os_error or OSError(exc.errno, str(exc))
    finally:
        if out_dir is not None and (stopped is None or rows):
            try:
                flush(final=True)
            except OSError as exc:
                stopped = stopped or exc
    if stopped is not None:
        _stopped_writing(out_dir, made, stopped, resumable=bool(rows))
    return SweepResult(scene, tuple(axes), tuple(ordered()), columns, ran=len(todo),
                       resumed=resumed, elapsed=time.monotonic() - t0,
                       executor=type(executor).__name__, complete=complete, out=out_dir)


def _stopped_writing(out_dir: Path | None, made: Sequence[Path], exc: OSError,
                     resumable: bool) -> None:
    """Raise the ``OutputError`` of a sweep whose folder refused a write; a folder the
    sweep made and holds nothing yet is removed."""
    from mj_teleop import runfolder

    if resumable and out_dir is not None and (out_dir / "sweep.csv").exists():
        left = (f"the finished rows are in {out_dir / 'sweep.csv'}; free the space and run "
                "the same command with --resume to finish")
    else:  # no row: take back the (empty) table written at the start, and the folders
        if out_dir is not None:
            for name in ("sweep.csv", "sweep.toml", "sweep.parquet", runfolder.STATUS):
                with contextlib.suppress(OSError):
                    (out_dir / name).unlink()
        runfolder.remove_made(made)
        left = "nothing was written"
    with runfolder.output_errors("", out_dir or "", left):
        raise exc


def _submit(executor: Any, p: Point, keep_runs: bool) -> cf.Future:
    """``executor.submit(run_point, ...)``, refusing what is not an executor's answer."""
    try:
        f = executor.submit(run_point, p.scene, keep_runs)
    except Exception as exc:  # a closed pool, a broken cluster: the sweep cannot go on
        raise ArgumentError(f"sweep: executor.submit raised {type(exc).__name__}: {exc} "
                            f"(point {p.index}); the rows finished so far are kept") from None
    if not isinstance(f, cf.Future):
        raise ArgumentError(f"sweep: executor.submit returned {excerpt(f)}, not a "
                            "concurrent.futures.Future")
    return f


def _result_of(f: cf.Future) -> dict[str, Any]:
    """A point's result, or an ``error`` row if its worker died or could not run it."""
    try:
        return f.result()
    except Exception as exc:  # a lost worker, an unpicklable result: the row says so
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}",
                "diverged_at": None, "wall_time": None, "metrics": None, "trajectory": None}
