"""Cost of one closed-loop control tick against MuJoCo stepping the same physics, in one run.

    python scripts/bench.py [--scene contact_wall [contact_wall_jitter ...]] [--duration 60]
                            [--repeat 5]

``scripts/bench_jointed.py``'s measurement for any scenes, the paper's included (as the
n = 1 case ``mt.run`` runs, so the floor steps the model the run steps): the floor is
that model stepped with ``mj_step`` at the run's *own* controls (rebuilt from its
trajectory), so it meets the wall, slides the plate and integrates the same stiff bias
as the run does; only the controller layer (channel, observers, controllers, logging)
is missing.  The two loops are timed alternately, ``--repeat`` times each, scene after
scene, and the best of each is reported with their ratio: of ``mt.run`` whole, and of
its ticks alone.  The ratio of each scene's ratio to the first's says what its channel
costs (the issue 10 target: jitter and loss add at most 10 %).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_jointed as bj  # noqa: E402  (the scripts' folder, not a package)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", nargs="+", default=["contact_wall"],
                    help="one or more scenes, timed interleaved in one run")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = [bj.prepare(name, args.duration) for name in args.scene]
    for _ in range(args.repeat):  # interleaved: loop, floor, scene after scene
        for case in cases:
            whole, alone, _ = bj.time_loop(case.scene)
            case.loops.append(whole)
            case.ticks.append(alone)
            case.floors.append(bj.time_floor(case.scene, case.controls)[0])
    ratios = []
    for name, c in zip(args.scene, cases, strict=True):
        loop, alone, floor = min(c.loops), min(c.ticks), min(c.floors)
        ratios.append(alone / floor)
        # the lines scripts/bench_versions.py reads (its RATIO), then the ticks alone
        print(f"{name}, {c.scene.sim.n_steps} steps, best of {args.repeat}, interleaved")
        print(f"  closed loop (mj_teleop.run)            {loop * 1e6:8.2f} us/step")
        print(f"  floor: mj_step with the run's controls {floor * 1e6:8.2f} us/step")
        print(f"  ratio                                  {loop / floor:8.2f}x")
        print(f"  its ticks alone                        {alone * 1e6:8.2f} us/step, "
              f"{alone / floor:.2f}x")
        print(f"  (the floor replays the run: max |x_s - x_s(run)| = {c.x_err:.3g} rad, "
              f"contact {c.contact_loop:.3f}/{c.contact_floor:.3f} of the ticks)")
    for name, r in zip(args.scene[1:], ratios[1:], strict=True):
        print(f"{name}'s ratio (ticks) / {args.scene[0]}'s: {r / ratios[0]:.3f}")


if __name__ == "__main__":
    main()
