"""The sweep itself: every point of a grid submitted to an executor, its rows kept as they finish.

``sweep`` checks its arguments and every point before anything runs or is
written, then (with ``out``) checks and locks the folder and runs the points
that have no finished row yet: each is ``executor.submit(run_point, scene,
keep_runs)``; as it completes its run folder is written (``keep_runs``), its
row recorded, ``sweep.csv`` rewritten atomically (at most once every
``write_every`` seconds) and ``progress`` called.  At the end, or when
stopped (an interrupt, a full disk), the tables and ``status.json`` are
written last, so an interrupted sweep keeps its finished rows for
``--resume``.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mj_teleop._text import excerpt
from mj_teleop.errors import ArgumentError, OutputError, SceneError
from mj_teleop.interrupts import raise_if_pending
from mj_teleop.scene import Scene
from mj_teleop.sweep.executors import InProcessExecutor
from mj_teleop.sweep.folder import check_sweep_folder
from mj_teleop.sweep.grid import Axis, Point, axes_from_grid, expand
from mj_teleop.sweep.point import (
    INFO_COLUMNS,
    metric_names,
    point_row,
    run_point,
    scene_joints,
    write_point_run,
)
from mj_teleop.sweep.result import SweepResult
from mj_teleop.sweep.table import csv_text, read_finished, write_tables

__all__ = ["sweep"]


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
    _check_arguments(scene, executor, progress, write_every)
    axes = axes_from_grid(grid, zip)
    points = expand(scene, axes)  # validates every point before anything runs
    names = metric_names(list(dict.fromkeys(scene_joints(p.scene) for p in points)))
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


def _check_arguments(scene: Any, executor: Any, progress: Any, write_every: Any) -> None:
    """``sweep``'s arguments that are not the grid, each refused with what is accepted."""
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


@dataclass
class _RunningSweep:
    """A running sweep's rows and what it writes as they come: its folder (``out_dir``,
    already checked and locked; ``None`` writes nothing) and its progress."""

    scene: Scene
    axes: Sequence[Axis]
    points: Sequence[Point]
    names: Sequence[str]
    columns: tuple[str, ...]
    out_dir: Path | None
    keep_runs: bool
    progress: Callable[..., None] | None
    write_every: float
    rows: dict[int, dict[str, Any]] = field(default_factory=dict)
    failed: int = 0
    last_write: float = 0.0
    complete: bool = False

    def ordered(self) -> list[dict[str, Any]]:
        return [self.rows[i] for i in sorted(self.rows)]

    def flush(self, final: bool = False) -> None:
        """Rewrite ``sweep.csv``; ``final``: every table, then ``status.json``."""
        if self.out_dir is None:
            return
        if final:
            # An unfinished sweep skips the parquet (pandas alone takes a second to import)
            write_tables(self.out_dir, self.scene, self.axes, self.columns, self.ordered(),
                         parquet=self.complete)
            from mj_teleop import runfolder

            # Last, like a run folder's: what the folder holds and which build made it, and
            # the sweep.toml it wrote (--resume refuses one edited since).
            runfolder.write_status(self.out_dir, "sweep", "ok" if self.complete else "partial",
                                   f"{len(self.rows)} of {len(self.points)} points",
                                   sweep_toml_sha256=hashlib.sha256(
                                       (self.out_dir / "sweep.toml").read_bytes()).hexdigest())
        else:
            from mj_teleop.files import atomic_write_text

            atomic_write_text(self.out_dir / "sweep.csv", csv_text(self.columns, self.ordered()))
        self.last_write = time.monotonic()

    def finish(self, p: Point, result: Mapping[str, Any]) -> None:
        """Record a point that completed: its run folder, its row, the CSV, the progress."""
        raise_if_pending()  # a signal a callback swallowed: stop here, the rows are kept
        if self.keep_runs and self.out_dir is not None:  # first: a row with its run folder
            write_point_run(self.out_dir / "runs" / p.hash, p.scene, result)
        self.rows[p.index] = point_row(p, result, self.names)
        if result["status"] != "ok":
            self.failed += 1
        if time.monotonic() - self.last_write >= self.write_every:
            self.flush()
        if self.progress is not None:
            self.progress(len(self.rows), len(self.points), failed=self.failed)


def _sweep(scene: Scene, axes: Sequence[Axis], points: Sequence[Point], names: Sequence[str],
           columns: tuple[str, ...], executor: Any, out_dir: Path | None, keep_runs: bool,
           done: Mapping[str, Any], progress: Callable[..., None] | None,
           write_every: float) -> SweepResult:
    """``sweep``'s body, with the folder (if any) checked and locked."""
    state = _RunningSweep(scene, axes, points, names, columns, out_dir, keep_runs, progress,
                          write_every)
    for p in points:
        if p.hash in done:
            state.rows[p.index] = point_row(p, done[p.hash], names)
    resumed = len(state.rows)
    todo = [p for p in points if p.index not in state.rows]
    executor = executor if executor is not None else InProcessExecutor()
    made: list[Path] = []
    if out_dir is not None:
        from mj_teleop import runfolder

        with runfolder.output_errors("", out_dir):
            made = runfolder.make_parents(out_dir)
    t0 = time.monotonic()
    state.last_write = t0
    stopped = _run_points(state, executor, todo)
    if stopped is not None:
        _stopped_writing(out_dir, made, stopped, resumable=bool(state.rows))
    return SweepResult(scene, tuple(axes), tuple(state.ordered()), columns, ran=len(todo),
                       resumed=resumed, elapsed=time.monotonic() - t0,
                       executor=type(executor).__name__, complete=state.complete, out=out_dir)


def _run_points(state: _RunningSweep, executor: Any, todo: Sequence[Point]) -> OSError | None:
    """Run ``todo`` and write the tables last, even when interrupted; return the error of a
    folder that refused a write (the sweep stopped there, keeping what is whole)."""
    stopped: OSError | None = None
    try:
        if state.out_dir is not None:
            state.flush(final=not todo)
        if state.progress is not None:
            state.progress(len(state.rows), len(state.points), failed=0)
        _submit_all(state, executor, todo)
        state.complete = True
    except OSError as exc:
        stopped = exc
    except OutputError as exc:  # a point's run folder (runfolder.OutputFolder)
        stopped = exc.os_error or OSError(exc.errno, str(exc))
    finally:
        if state.out_dir is not None and (stopped is None or state.rows):
            try:
                state.flush(final=True)
            except OSError as exc:
                stopped = stopped or exc
    return stopped


def _submit_all(state: _RunningSweep, executor: Any, todo: Sequence[Point]) -> None:
    """Submit every point of ``todo``, recording each as it completes."""
    futures: dict[Any, Point] = {}
    for p in todo:
        f = _submit(executor, p, state.keep_runs)
        if f.done():  # an in-process executor: record it now, in grid order
            state.finish(p, _result_of(f))
        else:
            futures[f] = p
    for f in cf.as_completed(futures):
        state.finish(futures.pop(f), _result_of(f))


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
