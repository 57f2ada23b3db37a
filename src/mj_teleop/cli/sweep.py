"""``mj-teleop sweep``: flags onto one ``mj_teleop.sweep.sweep`` call (STYLE.md §12).

    mj-teleop sweep [SCENE | SWEEP.toml] --grid KEY[,KEY]=SPEC ... [--zip KEY=SPEC ...]
                    [--set KEY=VALUE ...] [--jobs N] [--executor ADDR] [--out DIR]
                    [--keep-runs] [--resume] [-q]

SPEC is ``start:stop:count``, ``start:stop:count:log`` or ``v1,v2,...``
(the library's grid format, ``sweep.grid.parse_spec``); the flags are read
into axes here (``parse_axes``).
Exit codes: 0 every point ran (some may be ``diverged``/``error`` rows);
2 bad input, nothing run or written; 130 interrupted (finished rows kept,
``--resume`` finishes the sweep).
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mj_teleop import interrupts
from mj_teleop.errors import Interrupted, SceneError
from mj_teleop.sweep.grid import Axis, check_axes, parse_spec

__all__ = ["add_sweep_parser", "parse_axes", "sweep_main"]

def add_sweep_parser(subparsers) -> None:
    """Add ``sweep`` (SCENE or SWEEP.toml, ``--grid``, ``--zip``, ``--set``, ``--jobs``,
    ``--executor``, ``--out``, ``--keep-runs``, ``--resume``, ``-q``) to the CLI's subparsers;
    it runs ``sweep_main``."""
    from mj_teleop.cli._common import DEFAULT_SCENE

    p = subparsers.add_parser(
        "sweep", help="run a grid of scene variants on local processes or a Dask cluster",
        description="Run the scene at every point of a grid and write one table row per "
                    "point (sweep.csv, sweep.parquet, sweep.toml).")
    p.add_argument("scene", nargs="?", default=DEFAULT_SCENE,
                   help="a scene file or shipped scene name, or a sweep.toml to re-run "
                        f"(default: {DEFAULT_SCENE})")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=SPEC",
                   help="an axis: KEY=start:stop:count, KEY=start:stop:count:log or "
                        "KEY=v1,v2,...; KEY1,KEY2=SPEC sets both keys to each value; "
                        "several --grid give the cartesian product")
    p.add_argument("--zip", action="append", default=[], metavar="KEY=SPEC",
                   help="keys varied together, as one more axis (equal lengths)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override the base scene (repeatable)")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="worker processes (default: the CPU count; 1 runs in this process)")
    p.add_argument("--executor", default=None, metavar="ADDR",
                   help="dask://HOST:PORT or tcp://HOST:PORT (an existing Dask scheduler), "
                        "or dask-local (a LocalCluster with its dashboard)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: sweeps/<scene name>)")
    p.add_argument("--keep-runs", action="store_true",
                   help="also write a run folder per point, DIR/runs/<hash>/")
    p.add_argument("--resume", action="store_true",
                   help="skip points whose hash has an ok row in DIR/sweep.csv")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=sweep_main)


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
    return check_axes(axes)


def sweep_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop sweep``: every point checked (SceneError before anything runs), then
    run and written to ``--out``; returns 0, or 128 + the signal number when interrupted
    (the finished rows kept for ``--resume``)."""
    import importlib

    from mj_teleop.scene import load_scene

    # The module; ``mj_teleop.sweep`` as an attribute of the package is the function.
    sw = importlib.import_module("mj_teleop.sweep")
    if args.jobs is not None and args.jobs < 1:
        raise SceneError(f"--jobs {args.jobs}: need a whole number >= 1")
    sw.check_executor_address(args.executor)
    if sw.is_sweep_file(args.scene):
        if args.grid or args.zip:
            raise SceneError(f"{args.scene}: a sweep file carries its grid; drop --grid/--zip")
        scene, axes = sw.load_sweep_toml(args.scene)
        if args.overrides:
            scene = scene.with_overrides(args.overrides)
    else:
        scene = load_scene(args.scene, args.overrides)
        axes = parse_axes(args.grid, args.zip)
    points = sw.expand(scene, axes)  # every point validated: exit 2 before anything runs
    if args.executor is not None:
        sw._require_distributed()
    out = Path(args.out) if args.out is not None else Path("sweeps") / scene.name
    sw.check_sweep_folder(out, args.resume, scene, axes)  # before a cluster is started

    bar = None
    if not args.quiet:
        from mj_teleop.progress import ProgressBar

        bar = ProgressBar.maybe(f"sweep {scene.name}", counts=True)
    try:
        with sw.open_executor(args.jobs, args.executor,
                              log=lambda s: print(s, file=sys.stderr)) as (ex, label):
            try:
                res = sw.sweep(scene, axes, executor=ex, out=out, keep_runs=args.keep_runs,
                               resume=args.resume, progress=bar)
            finally:
                if bar is not None:
                    bar.close()
    except (KeyboardInterrupt, Interrupted) as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        interrupts.consume()  # told here: the command line need not say it again
        kept = (f"the finished rows are in {out / 'sweep.csv'}; run the same command with "
                "--resume to finish" if (out / "sweep.csv").is_file() else "nothing was written")
        print(f"\nmj-teleop sweep: interrupted (signal {signum}); {kept}", file=sys.stderr)
        return 128 + signum
    c = res.counts()
    files = "sweep.csv, sweep.parquet, sweep.toml" if sw.has_parquet() else \
        f"sweep.csv, sweep.toml (no sweep.parquet: {sw.EXTRA})"
    print(f"mj-teleop sweep {scene.name}: {len(points)} points, {c['ok']} ok, "
          f"{c['diverged']} diverged, {c['error']} error ({res.resumed} resumed, {res.ran} run) "
          f"in {res.elapsed:.1f} s on {label}")
    print(f"wrote {out}/{files}" + (f", runs/ ({len(points)} folders)" if args.keep_runs
                                     else ""))
    return 0
