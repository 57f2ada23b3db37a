"""Write a synthetic one-way delay trace: ``scenes/traces/<name>.csv``.

    python scripts/make_delay_trace.py [--name wan_gamma] [--seed 1] [--duration 20]

No recorded trace can be downloaded here, so this *generates* one from a
documented model, in the form the measurement literature uses:

- **Delay: a shifted gamma.**  One-way delay = a fixed floor (propagation and
  transmission on the path) + a gamma-distributed queueing part.  The shifted
  gamma as a model of Internet packet delay is from A. Mukherjee, "On the
  dynamics and significance of low frequency components of Internet load",
  *Internetworking: Research and Experience* 5(4):163-205, 1994, who fitted it
  to round-trip times measured between Internet hosts.
- **Loss: a two-state (Gilbert) Markov chain over probes.**  From M. Yajnik,
  S. Moon, J. Kurose, D. Towsley, "Measurement and modelling of the temporal
  dependence in packet loss", *IEEE INFOCOM* 1999, who found a two-state
  Markov chain describes the loss bursts of most of their unicast and
  multicast traces.

The *numbers* are ours, not fitted values from either paper (their tables
could not be consulted here): a long one-way path with a 90 ms floor, gamma
shape 2 and scale 4 ms (mean queueing 8 ms, 99th percentile about 27 ms above
the floor), and Gilbert loss with P(good→bad) = 0.005, P(bad→good) = 0.4
(about 1.2 % of probes lost, bursts of 2.5 probes on average).  The trace is
synthetic: it has the shape of the measured data, not its values.

One probe every ``--interval`` s (10 ms, a rate such studies probe at); the
channel replays it sample-and-hold (each control packet takes the delay of the
latest probe sent at or before it).  Two files are written, ``<name>_1.csv``
(master→slave) and ``<name>_2.csv`` (slave→master), from independent streams.
Columns: ``send_time,delay`` in seconds; an empty delay is a lost probe.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mj_teleop.files import atomic_write_bytes

FLOOR = 0.090      # s, propagation + transmission
SHAPE = 2.0        # gamma shape of the queueing delay
SCALE = 0.004      # s, gamma scale
GE_P = 0.005       # P(good -> bad) per probe
GE_R = 0.4         # P(bad -> good) per probe


def make_trace(n: int, interval: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n probes: (send time s, one-way delay s or NaN if lost)."""
    t = np.arange(n) * interval
    delay = FLOOR + rng.gamma(SHAPE, SCALE, n)
    bad = np.empty(n, dtype=bool)
    state = rng.random() < GE_P / (GE_P + GE_R)  # stationary start
    u = rng.random(n)
    for i in range(n):
        bad[i] = state
        state = u[i] >= GE_R if state else u[i] < GE_P
    delay[bad] = np.nan  # in the bad state a probe is lost
    return t, delay


def to_csv(t: np.ndarray, delay: np.ndarray) -> bytes:
    lines = ["send_time,delay"]
    for ti, di in zip(t, delay, strict=True):
        lines.append(f"{ti:.3f}," + ("" if np.isnan(di) else f"{di:.5f}"))
    return ("\n".join(lines) + "\n").encode()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", default="wan_gamma")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=20.0, help="s of send times")
    ap.add_argument("--interval", type=float, default=0.010, help="s between probes")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "scenes" / "traces")
    args = ap.parse_args()
    n = int(round(args.duration / args.interval)) + 1
    for direction in (1, 2):
        rng = np.random.default_rng([args.seed, direction])
        t, d = make_trace(n, args.interval, rng)
        path = args.out / f"{args.name}_{direction}.csv"
        atomic_write_bytes(path, to_csv(t, d))
        got = d[~np.isnan(d)]
        print(f"{path}: {n} probes, lost {np.isnan(d).mean():.2%}, delay mean "
              f"{got.mean() * 1e3:.1f} ms, p50 {np.median(got) * 1e3:.1f}, "
              f"p99 {np.quantile(got, 0.99) * 1e3:.1f}, max {got.max() * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
