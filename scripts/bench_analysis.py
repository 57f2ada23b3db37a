"""Time the stability analysis: 10^4 frequencies, and a 20 x 20 map.

Usage: PYTHONPATH=src python scripts/bench_analysis.py [SCENE]
Prints the best of a few repeats (wall-clock seconds).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from mj_teleop.analysis import analyze_stability, frequency_grid
from mj_teleop.scene import load_scene
from mj_teleop.scene.analysis import stability_map
from mj_teleop.scene.blocks import twoport_params


def best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str]) -> int:
    scene = load_scene(argv[0] if argv else "paper_table2")
    params = twoport_params(scene)
    w = frequency_grid(1e-3, 1e3, 10_000)
    for model in ("pd", "smc", "smc_boundary"):
        t = best_of(lambda m=model: analyze_stability(params, w, m), 5)
        print(f"{scene.name}: analyze_stability, {w.size} frequencies, {model}: {t:.3f} s")
    wm = frequency_grid(1e-3, 1e3, 2000)  # the CLI's default --points
    x, y = np.linspace(0.0, 0.95, 20), np.linspace(0.0, 1.0, 20)
    t = best_of(lambda: stability_map(scene, "controller.theta", x, "channel.T", y, wm), 2)
    print(f"{scene.name}: 20 x 20 map (controller.theta x channel.T), {wm.size} frequencies "
          f"each, {scene.controller.kind}: {t:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
