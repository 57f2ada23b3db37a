"""Per-tick cost of one channel direction, interleaved in one process, as ratios.

    python scripts/bench_channel.py [--ticks 100000] [--repeat 5]

Times ``transmit`` of: the constant model's ``ConstantLink`` (the reference), its
FIFO as the fast loop uses it inline (``fifo``), and a ``Link`` with Pareto
jitter, Bernoulli and Gilbert-Elliott loss and a packet every tick (the heaviest
case: most packets, reordering).  Each round runs all three in turn; the best
of ``--repeat`` rounds is reported, with each as a ratio to ``ConstantLink``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mj_teleop.channel import (
    BernoulliLoss,
    ConstantLink,
    GilbertElliott,
    JitterDelay,
    Link,
)


def jitter_link() -> Link:
    rngs = [np.random.default_rng([0, i]) for i in range(6)]
    return Link(JitterDelay(100, 0.001, "pareto", 0.01, 1.5, rngs[0]),
                [BernoulliLoss(0.05, rngs[1]), GilbertElliott(0.01, 0.1, 0.0, 1.0, rngs[2:6])],
                period=1, initial=(0.0, 0.0, 0.0))


def inline_fifo(T: int, initial):
    """An object whose ``transmit`` is the fast loop's push-then-pop on the link's FIFO."""
    push, pop = ConstantLink(T, initial).fifo()

    class Inline:
        @staticmethod
        def transmit(sample):
            push(sample)
            return pop()

    return Inline


def per_tick(make, n: int) -> float:
    line = make()
    tx = line.transmit
    sample = (0.1, 0.2, 0.3)
    t0 = time.perf_counter()
    for _ in range(n):
        tx(sample)
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = {
        "ConstantLink": lambda: ConstantLink(100, (0.0, 0.0, 0.0)),
        "its FIFO, inline": lambda: inline_fifo(100, (0.0, 0.0, 0.0)),
        "Link: pareto jitter + loss": jitter_link,
    }
    best = {k: float("inf") for k in cases}
    for _ in range(args.repeat):
        for name, make in cases.items():
            best[name] = min(best[name], per_tick(make, args.ticks))
    ref = best["ConstantLink"]
    print(f"{args.ticks} ticks, best of {args.repeat} interleaved rounds")
    for name, t in best.items():
        print(f"  {name:28s} {t * 1e9:7.1f} ns/tick  {t / ref:5.2f}x")


if __name__ == "__main__":
    main()
