"""Frames per second of rendering + encoding a run's video, end to end.

    MUJOCO_GL=egl python scripts/bench_render.py [--duration 20] [--width 1280 --height 720]

Simulates a ``contact_wall`` run of the given length (not timed), then times
``render.write_video`` on it and prints frames/s.  Issue 4's target: >= 60
frames/s for a 20 s run at 1280x720, 30 fps on a 2-core machine.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mj_teleop as mt
from mj_teleop import render


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default="contact_wall")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--camera", default="overview")
    p.add_argument("--repeat", type=int, default=1)
    args = p.parse_args()

    scene = mt.load_scene(args.scene, [f"sim.duration={args.duration}"])
    traj = mt.run(scene)
    settings = render.VideoSettings(args.width, args.height, args.fps, args.camera)
    n = len(render.frame_times(traj, args.fps))
    backend, _ = render.gl_backend()
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            out = render.write_video(traj, scene, Path(tmp) / "bench.mp4", settings)
            elapsed = time.perf_counter() - t0
            print(f"{n} frames {args.width}x{args.height} in {elapsed:.2f} s: "
                  f"{n / elapsed:.1f} frames/s end to end (GL backend {backend}, "
                  f"{out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
