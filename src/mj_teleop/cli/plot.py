"""``mj-teleop plot RUN_DIR``: draw a saved run's plot (``mj_teleop.plot``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from mj_teleop.plot import PLOT_NAME, write_plot

__all__ = ["add_plot_parser", "plot_main"]

def add_plot_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``plot`` to the CLI's subparsers; it runs ``plot_main``."""
    p = subparsers.add_parser(
        "plot", help="draw the plot of a saved run (position, force reflection, estimation)",
        description="Draw RUN_DIR/plot.png from RUN_DIR/trajectory.npz and RUN_DIR/scene.toml: "
                    "position tracking, force reflection and force estimation on one time "
                    "axis (the paper's Figs. 7-8 and 10), contact shaded.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a folder written by mj-teleop run")
    p.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help=f"the PNG to write (default RUN_DIR/{PLOT_NAME})")
    p.set_defaults(func=plot_main)
    return p


def plot_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop plot``: draw a saved run's plot to ``--out`` (default
    RUN_DIR/plot.png); returns 0.  An ``--out`` that is not a .png file in an existing
    folder: SceneError, before anything is drawn."""
    import os
    import sys

    from mj_teleop import runfolder
    from mj_teleop.errors import SceneError

    scene, traj = runfolder.load_run(args.run_dir)
    out = args.out if args.out is not None else args.run_dir / PLOT_NAME
    if out.suffix.lower() != ".png":
        raise SceneError(f"--out {out}: expected a .png file name")
    if out.is_dir():
        raise SceneError(f"--out {out}: is a folder; give a file name")
    if not out.parent.is_dir():
        raise SceneError(f"--out {out}: the folder {out.parent} does not exist")
    if not traj.complete:
        print(f"mj-teleop: note: {args.run_dir} is a diverged run; plotting the part that was "
              "kept", file=sys.stderr)
    inside = os.path.abspath(out.parent) == os.path.abspath(args.run_dir)
    if not inside:  # the run folder is only read: no lock beside it (it may be read-only)
        with runfolder.output_errors("--out", out):
            write_plot(traj, scene, out)
    else:
        flag = "--out" if args.out is not None else "RUN_DIR"
        with runfolder.folder_lock(args.run_dir, "RUN_DIR"), runfolder.output_errors(flag, out):
            write_plot(traj, scene, out)
            if runfolder.read_status(args.run_dir):
                runfolder.add_files(args.run_dir, [out.name])
    print(f"wrote {out}")
    return 0
