"""CLI glue for what is made from a finished run: ``--video``, ``--rrd``, ``mj-teleop render``.

``run`` and ``render`` share one path: ``plan`` checks the flags before
anything is simulated or written (bad input is a ``SceneError``, exit 2), and
``write`` makes the files from a trajectory and its scene.  ``render`` reads
``RUN_DIR/trajectory.npz`` and ``RUN_DIR/scene.toml`` instead of simulating.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from mj_teleop.errors import SceneError

__all__ = ["add_render_parser", "add_run_arguments", "DEFAULT", "plan", "write"]

#: ``--video`` / ``--rrd`` given without a path: ``DIR/run.mp4`` / ``DIR/run.rrd``.
DEFAULT = "<DIR>/run.*"
VIDEO_NAME, RRD_NAME = "run.mp4", "run.rrd"


def _output_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--video", nargs="?", const=DEFAULT, default=None, metavar="PATH",
                   help=f"write an H.264 MP4 of the run (default PATH: DIR/{VIDEO_NAME})")
    p.add_argument("--rrd", nargs="?", const=DEFAULT, default=None, metavar="PATH",
                   help=f"write a rerun recording (default PATH: DIR/{RRD_NAME})")
    p.add_argument("--width", type=int, default=1280, help="video width in pixels (default 1280)")
    p.add_argument("--height", type=int, default=720, help="video height in pixels (default 720)")
    p.add_argument("--fps", type=float, default=30.0, help="video frames per second (default 30)")
    p.add_argument("--camera", default="overview",
                   help="camera for the video (default overview; also: top); on arms with "
                        "many joints both are framed on the run")
    # Checked by render.check_video_settings (LAYOUTS there), so that the parser loads no GL.
    p.add_argument("--video-layout", default=None, metavar="LAYOUT",
                   help="split (default): the 3D view above the plot's panels, with a cursor "
                        "at the frame's time; 3d: the 3D view alone")


def add_run_arguments(p_run: argparse.ArgumentParser) -> None:
    """``--video``, ``--rrd``, ``--width``, ``--height``, ``--fps``, ``--camera`` for ``run``."""
    _output_flags(p_run)


def add_render_parser(subparsers) -> None:
    """``mj-teleop render RUN_DIR``: video and/or recording of a saved run, without simulating."""
    p = subparsers.add_parser(
        "render", help="make the video and/or rerun recording of a saved run",
        description="Re-render a saved run (RUN_DIR/trajectory.npz, RUN_DIR/scene.toml) "
                    "without simulating. With neither --video nor --rrd, makes both.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a folder written by mj-teleop run")
    _output_flags(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_render)


@dataclass(frozen=True)
class Plan:
    """What to write: checked paths (or None) and the video settings."""

    video: Path | None
    rrd: Path | None
    width: int
    height: int
    fps: float
    camera: str
    quiet: bool = False
    out: Path = Path(".")
    layout: str | None = None  # None: render.DEFAULT_LAYOUT

    def write(self, traj, scene, folder: Path | None = None) -> list[Path]:
        """``write(self, ...)``: make the planned files."""
        return write(self, traj, scene, folder)


def plan(args: argparse.Namespace, out: Path, scene=None) -> Plan:
    """Resolve and check the output flags against folder ``out`` (which may not exist yet).

    Raises:
      SceneError: unwritable path, unknown camera, size above the offscreen
        buffer or odd, fps <= 0, a video layout or camera a scene of arms with many
        joints does not draw.  RenderError: no working GL backend.
    """
    video = _resolve(args.video, out, VIDEO_NAME, "--video")
    rrd = _resolve(args.rrd, out, RRD_NAME, "--rrd")
    if video is not None and rrd is not None and video.resolve() == rrd.resolve():
        raise SceneError(f"--video and --rrd are the same file: {video}")
    p = Plan(video, rrd, args.width, args.height, args.fps, args.camera,
             quiet=getattr(args, "quiet", False), out=Path(out),
             layout=getattr(args, "video_layout", None))
    if video is not None:
        from mj_teleop import render

        jointed = scene is not None and scene.arms.jointed
        if p.layout is None:
            p = dataclasses.replace(p, layout=render.DEFAULT_LAYOUT)
        render.check_video_settings(p.width, p.height, p.fps, p.camera, layout=p.layout,
                                    jointed=jointed)
        if jointed:
            from mj_teleop.render.video import check_jointed_settings

            check_jointed_settings(scene, render.VideoSettings(p.width, p.height, p.fps,
                                                               p.camera, p.layout))
        if scene is not None:
            render.check_fps(p.fps, scene.sim.tick * scene.sim.log_every)
        render.gl_backend()
    if rrd is not None:
        _require("rerun", "rerun-sdk")
    if video is not None:
        _require("av", "av")
    return p


def _require(module: str, package: str) -> None:
    import importlib.util

    from mj_teleop.errors import DependencyNotInstalled

    if importlib.util.find_spec(module) is None:
        raise DependencyNotInstalled(f"{module} is not installed: pip install '{package}'")


def _resolve(value: str | None, out: Path, name: str, flag: str) -> Path | None:
    if value is None:
        return None
    path = out / name if value == DEFAULT else Path(value)
    if path.is_dir():
        raise SceneError(f"{flag} {path}: is a folder; give a file name")
    if path.suffix.lower() != Path(name).suffix:
        raise SceneError(f"{flag} {path}: expected a {Path(name).suffix} file name")
    parent = path.parent
    if value == DEFAULT or _same(parent, out):
        # The output folder is created by the command; check what it will be made in.
        probe = parent
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
            raise SceneError(f"{flag} {path}: cannot create the folder {parent} "
                             f"({probe} is not a writable folder)")
        return path
    if not parent.exists():
        raise SceneError(f"{flag} {path}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise SceneError(f"{flag} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise SceneError(f"{flag} {path}: the folder {parent} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise SceneError(f"{flag} {path}: the file exists and is not writable")
    return path


def _same(a: Path, b: Path) -> bool:
    return os.path.abspath(a) == os.path.abspath(b)


def write(p: Plan, traj, scene, folder: Path | None = None) -> list[Path]:
    """Make the planned files from a run; the video first (the rrd embeds it).

    ``folder``: where the files planned inside the output folder go instead
    (``run`` writes into a temporary sibling that then replaces the folder).
    Files planned elsewhere are written there, each through a temporary file.
    Returns the planned paths.
    """
    from mj_teleop.progress import ProgressBar
    from mj_teleop.runfolder import output_errors

    def target(path: Path) -> Path:
        return folder / path.name if folder is not None and _same(path.parent, p.out) else path

    written = []
    if p.video is not None:
        from mj_teleop import render

        with ProgressBar.context(None if p.quiet else f"video {p.video.name}") as bar, \
                output_errors("--video", p.video):
            render.write_video(traj, scene, target(p.video),
                               render.VideoSettings(p.width, p.height, p.fps, p.camera,
                                                    p.layout or render.DEFAULT_LAYOUT),
                               progress=bar)
        written.append(p.video)
    if p.rrd is not None:
        from mj_teleop import recording

        video = target(p.video) if p.video is not None else None
        with output_errors("--rrd", p.rrd):
            recording.write_rrd(traj, scene, target(p.rrd), video=video)
        written.append(p.rrd)
    return written


def _cmd_render(args: argparse.Namespace) -> int:
    from mj_teleop import runfolder

    run_dir: Path = args.run_dir
    scene, traj = runfolder.load_run(run_dir)
    if args.video is None and args.rrd is None:
        args.video = args.rrd = DEFAULT
    p = plan(args, run_dir, scene)
    if not traj.complete:
        print(f"mj-teleop: note: {run_dir / runfolder.TRAJECTORY} is a diverged run; "
              "rendering the part that was kept", file=sys.stderr)
    with runfolder.folder_lock(run_dir, "RUN_DIR"):
        written = write(p, traj, scene)
        inside = [path.name for path in written if _same(path.parent, run_dir)]
        if inside and runfolder.read_status(run_dir):
            runfolder.add_files(run_dir, inside)
    for path in written:
        print(f"wrote {path}")
    return 0
