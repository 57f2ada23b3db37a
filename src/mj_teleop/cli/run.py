"""``mj-teleop run``: simulate a scene into a run folder (trajectory, metrics, scene, plot)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mj_teleop.cli import render
from mj_teleop.cli._common import add_scene_arguments, output_dir, progress
from mj_teleop.errors import DivergenceError

__all__ = ["add_run_parser", "run_main"]

EXIT_OK, EXIT_DIVERGED = 0, 3


def add_run_parser(sub) -> None:
    """Add ``run`` (the scene flags, ``-q``, ``--no-plot`` and the video/recording flags)
    to the CLI's subparsers; it runs ``run_main``."""
    p_run = sub.add_parser("run", help="simulate a scene and write trajectory, metrics, scene")
    add_scene_arguments(p_run)
    p_run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p_run.add_argument("--no-plot", action="store_true",
                       help="do not draw DIR/plot.png (position, force reflection, estimation)")
    render.add_run_arguments(p_run)
    p_run.set_defaults(func=run_main)


def run_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop run``: simulate the scene into its run folder; returns 0, or 3 when
    it diverged (the partial trajectory, the scene and the status are kept)."""
    from mj_teleop import metrics, runfolder, simulate
    from mj_teleop.scene import load_scene

    scene = load_scene(args.scene, args.overrides)
    out = output_dir(args, scene.name)
    folder = runfolder.OutputFolder(out, "run")  # checked before anything runs
    p = render.plan(args, out, scene)  # validates --video/--rrd before anything runs
    with folder as tmp:
        try:
            with progress(args, f"run {scene.name}") as bar:
                traj = simulate.run(scene, progress=bar)
        except DivergenceError as exc:
            # The folder holds the partial trajectory, the scene and a status; no metrics.
            runfolder.write_run(tmp, scene, exc.trajectory)
            if not args.no_plot and len(exc.trajectory):
                _write_plot(exc.trajectory, scene, tmp)
            runfolder.write_status(tmp, "run", "diverged", str(exc), scene=scene.name)
            print(f"mj-teleop: error: {exc} ({len(exc.trajectory)} ticks in "
                  f"{out / runfolder.TRAJECTORY})", file=sys.stderr)
            return EXIT_DIVERGED
        m = metrics.compute(traj)
        runfolder.write_run(tmp, scene, traj, m)
        if not args.no_plot:
            _write_plot(traj, scene, tmp)
        written = p.write(traj, scene, folder=tmp)
        runfolder.write_status(tmp, "run", "ok", scene=scene.name)
    from mj_teleop.plot import channel_text, uses_theta

    c = scene.controller
    theta = f", theta = ({c.theta_m}, {c.theta_s})" if uses_theta(scene) else ""
    print(f"mj-teleop run {scene.name}: {c.kind}, {channel_text(scene, traj)}{theta}, "
          f"{scene.sim.duration} s at dt = {scene.sim.dt} s"
          + (f", control every {scene.sim.tick} s" if scene.sim.substeps > 1 else ""))
    print(metrics.summary_table(m))
    print(f"wrote {out}/trajectory.npz, metrics.json, scene.toml"
          + ("" if args.no_plot else ", plot.png"))
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


def _write_plot(traj, scene, folder: Path) -> None:
    from mj_teleop.plot import PLOT_NAME, write_plot

    write_plot(traj, scene, folder / PLOT_NAME)
