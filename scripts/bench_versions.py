"""``scripts/bench.py`` on two checkouts, interleaved in one run: did a change cost time?

    python scripts/bench_versions.py BEFORE_DIR [AFTER_DIR] [--rounds 4]
        [--scene contact_wall contact_wall_jitter] [--duration 20] [--repeat 3]

BEFORE_DIR and AFTER_DIR (default: this checkout) are source trees of mj-teleop
(e.g. ``git worktree add /tmp/before HEAD~3``).  Each round runs each tree's own
``scripts/bench.py`` in a fresh interpreter with that tree's ``src`` first on the
path, in alternating order, so the two see the same machine.  Each bench reports
its closed loop as a ratio to MuJoCo replaying the same controls on the same model
(its floor), which cancels most of the machine's drift; the best ratio of each tree
per scene is kept, and after/before is printed (1.00 = no change; the issue-18
budget was 5 %).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

RATIO = re.compile(r"^(\S+), \d+ steps.*?closed loop \(mj_teleop.run\)\s+([0-9.]+) us/step"
                   r".*?floor: mj_step with the run's controls\s+([0-9.]+) us/step"
                   r".*?ratio\s+([0-9.]+)x", re.S | re.M)
FIELDS = ("loop", "floor", "ratio")


def bench_once(tree: Path, args: argparse.Namespace) -> dict[str, dict[str, float]]:
    """``{scene: {"loop": us, "floor": us, "ratio": r}}`` from one run of ``tree``'s
    ``scripts/bench.py``."""
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    cmd = [sys.executable, str(tree / "scripts" / "bench.py"), "--scene", *args.scene,
           "--duration", str(args.duration), "--repeat", str(args.repeat)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: bench.py failed:\n{done.stderr[-2000:]}")
    blocks = re.split(r"\n(?=\S+, \d+ steps)", done.stdout)
    out = {}
    for block in blocks:
        m = RATIO.search(block)
        if m:
            out[m.group(1)] = dict(zip(FIELDS, map(float, m.groups()[1:]), strict=True))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path, nargs="?", default=Path(__file__).resolve().parents[1])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--scene", nargs="+", default=["contact_wall", "contact_wall_jitter"])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    best: dict[str, dict[tuple[str, str], float]] = {"before": {}, "after": {}}
    for k in range(args.rounds):
        order = ["before", "after"] if k % 2 == 0 else ["after", "before"]
        for name in order:
            for scene, got in bench_once(trees[name], args).items():
                for field, value in got.items():
                    key = (scene, field)
                    best[name][key] = min(value, best[name].get(key, float("inf")))
        print(f"round {k + 1}/{args.rounds} done", flush=True)
    print(f"best of {args.rounds} rounds x {args.repeat} repeats (us/step; the floor is the "
          "same MuJoCo code in both trees, so its after/before is the machine's noise):")
    for scene in args.scene:
        for field in FIELDS:
            b, a = best["before"][scene, field], best["after"][scene, field]
            print(f"  {scene:22s} {field:6s} before {b:7.3f}  after {a:7.3f}  "
                  f"after/before {a / b:6.3f}")

if __name__ == "__main__":
    main()
