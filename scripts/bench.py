"""Cost of one closed-loop control tick against a bare ``mj_step`` loop, in one process.

    python scripts/bench.py [--duration 60] [--repeat 3]

Runs ``contact_wall`` for ``--duration`` simulated seconds through the full
controller layer (channel, observers, SMC, logging: ``mj_teleop.run``), then
a bare ``mj_step`` loop on the same compiled model for the same number of
steps (ctrl set once before it, so the arm still meets the wall), and prints the
per-step cost of each and their ratio. Best of ``--repeat`` for each.
"""

from __future__ import annotations

import argparse
import time

import mujoco

import mj_teleop as mt
from mj_teleop.plant import Plant


def bench_closed_loop(scene: mt.Scene) -> float:
    t0 = time.perf_counter()
    traj = mt.run(scene)
    elapsed = time.perf_counter() - t0
    assert traj.complete
    return elapsed / len(traj)


def bench_bare(scene: mt.Scene) -> float:
    plant = Plant(scene)
    m, d = plant.model, plant.data
    n = scene.sim.n_steps
    d.ctrl[plant.act_h] = 0.3  # the human's push, set once, so the bare loop meets the wall too
    step = mujoco.mj_step
    t0 = time.perf_counter()
    for _ in range(n):
        step(m, d)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    scene = mt.load_scene("contact_wall", [f"sim.duration={args.duration}"])
    loop = min(bench_closed_loop(scene) for _ in range(args.repeat))
    bare = min(bench_bare(scene) for _ in range(args.repeat))
    print(f"contact_wall, {scene.sim.n_steps} steps, best of {args.repeat}")
    print(f"  closed loop (mj_teleop.run)  {loop * 1e6:8.2f} us/step")
    print(f"  bare mj_step loop            {bare * 1e6:8.2f} us/step")
    print(f"  ratio                        {loop / bare:8.2f}x")


if __name__ == "__main__":
    main()
