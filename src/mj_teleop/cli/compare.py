"""``mj-teleop compare``: each architecture on each scene, a table and a figure a scene."""

from __future__ import annotations

import argparse
from pathlib import Path

from mj_teleop.errors import SceneError

__all__ = ["add_compare_parser", "compare_main", "EXIT_OK"]

EXIT_OK = 0


def add_compare_parser(sub) -> None:
    """Add ``compare`` (SCENE ..., ``--kinds``, ``--out``, ``--set``, ``--jobs``) to the CLI's
    subparsers; it runs ``compare_main``."""
    from mj_teleop.compare import DEFAULT_KINDS

    p = sub.add_parser("compare", help="run several controller kinds on scenes; write a "
                                       "table (markdown, CSV) and a figure per scene")
    p.add_argument("scenes", nargs="*", default=["contact_wall"], metavar="SCENE",
                   help="scene files or shipped scene names (default: contact_wall)")
    p.add_argument("--kinds", default=",".join(DEFAULT_KINDS),
                   help="comma-separated controller kinds, each optionally with its own "
                        "[controller] keys, e.g. 'smc,tdpa(base=smc, mode=bound)' "
                        f"(default: {','.join(DEFAULT_KINDS)})")
    p.add_argument("--out", default="runs/compare", help="output folder (default: runs/compare)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE",
                   help="override a scene value in every run (repeatable)")
    p.add_argument("--runs", nargs="+", default=[], metavar="RUN_DIR",
                   help="run folders to set beside the runs, a row each (a served one, "
                        "mj-teleop serve, or a simulated one), with the channel's metrics")
    p.add_argument("--jobs", type=int, default=1,
                   help="runs at once, in worker processes (default: 1)")
    p.set_defaults(func=compare_main)


def compare_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop compare``: every kind on every scene, the table and figures written
    to ``--out``; returns 0.  Bad ``--kinds``, ``--jobs`` or ``--out``: SceneError, before
    anything runs."""
    from mj_teleop import runfolder
    from mj_teleop.compare import compare, parse_kinds

    # An empty list, bad syntax, a kind= key: refused by parse_kinds; an unknown kind by
    # compare, before anything runs.
    kinds = [label for label, _, _ in parse_kinds(args.kinds)]
    if args.jobs < 1:
        raise SceneError(f"--jobs {args.jobs}: must be a whole number >= 1")
    if not str(args.out).strip():
        raise SceneError(f"--out {args.out!r}: an empty path; give a folder name")
    folder = runfolder.OutputFolder(Path(args.out), "compare")
    executor = None
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        executor = ProcessPoolExecutor(max_workers=args.jobs)
    try:
        result = compare(args.scenes, kinds, args.overrides, executor=executor,
                         runs=args.runs)
    finally:
        if executor is not None:
            executor.shutdown()
    with folder as tmp:
        written = result.save(tmp)
        runfolder.write_status(tmp, "compare", "ok")
    print(result.markdown(), end="")
    print(f"wrote {Path(args.out)}/" + ", ".join(p.name for p in written))
    return EXIT_OK
