"""A UDP peer: a leader device's driver, played from a trace or a sine
=====================================================================

An example peer: the master side of a bridged run, played from a trace or a sine.

It stands where a real leader device's driver would: it sends the master's packets
(x, v, f_hat for every joint) at a fixed rate, paced by the monotonic clock, to a
simulation serving the slave side (``mj-teleop serve SCENE --side slave``), drains
the slave's packets between sends, and prints its own stats and the network's at
the end::

    python examples/udp_peer.py --listen 127.0.0.1:9001 --peer 127.0.0.1:9000 \\
        --joints 1 --duration 10 --rate 1000
    python examples/udp_peer.py ... --trace leader.csv

The operator is either a recorded leader trajectory, ``--trace CSV`` with the columns
t, x_1 .. x_n[, v_1 .. v_n] (s, rad, rad/s; a header row is allowed; between rows x
is interpolated linearly, and v is x's slope when the file has none), or a sine on
every joint, x = A sin(2π f t) (``--amplitude``, ``--frequency``).  f_hat, the
operator's force estimate, is 0: a driver with a force observer sends its own.

Standard library, numpy and ``mj_teleop.bridge`` only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable

import numpy as np

from mj_teleop.bridge import Peer, Telemetry, parse_address

__all__ = ["main", "operator_from_trace", "sine_operator"]


def sine_operator(joints: int, amplitude: float,
                  frequency: float) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """x = A sin(2π f t) on every joint and its velocity, at time t (s) since the start."""
    w = 2.0 * math.pi * frequency

    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        return (np.full(joints, amplitude * math.sin(w * t)),
                np.full(joints, amplitude * w * math.cos(w * t)))

    return at


def operator_from_trace(path: str,
                        joints: int) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """The trace's x (and v) at time t (s) since its first row, held after its last;
    ``ValueError`` naming the row for a file that is not such a trace."""
    rows: list[list[float]] = []
    header = False
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rows.append([float(c) for c in line.split(",")])
            except ValueError:
                if rows or header:  # one header row, before the numbers
                    raise ValueError(f"--trace {path}:{number}: not numbers: "
                                     f"{line.strip()!r}") from None
                header = True
    if len({len(r) for r in rows}) > 1:
        raise ValueError(f"--trace {path}: rows of different lengths")
    data = np.array(rows, dtype=float)
    if data.ndim != 2 or data.shape[1] not in (1 + joints, 1 + 2 * joints) or len(data) < 2:
        raise ValueError(f"--trace {path}: expected at least 2 rows of t, x_1..x_{joints}"
                         f"[, v_1..v_{joints}] ({1 + joints} or {1 + 2 * joints} columns); "
                         f"got shape {data.shape}")
    t = data[:, 0] - data[0, 0]
    if not np.all(np.diff(t) > 0) or not np.all(np.isfinite(data)):
        raise ValueError(f"--trace {path}: t must increase strictly and every value be finite")
    x = data[:, 1:1 + joints]
    v = data[:, 1 + joints:] if data.shape[1] == 1 + 2 * joints else np.gradient(x, t, axis=0)

    def at(s: float) -> tuple[np.ndarray, np.ndarray]:
        xs = np.array([np.interp(s, t, x[:, i]) for i in range(joints)])
        vs = np.array([np.interp(s, t, v[:, i]) for i in range(joints)])
        return xs, vs

    return at


def _parser() -> argparse.ArgumentParser:
    # The docstring's first paragraph is its title (the gallery's page); the second says
    # what the script does.
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    p.add_argument("--listen", default="127.0.0.1:9001", help="HOST:PORT to bind")
    p.add_argument("--peer", default="127.0.0.1:9000", help="HOST:PORT of the slave side")
    p.add_argument("--joints", type=int, default=1)
    p.add_argument("--duration", type=float, default=10.0, help="seconds to run")
    p.add_argument("--rate", type=float, default=1000.0, help="packets a second")
    p.add_argument("--trace", help="CSV of t, x_1..x_n[, v_1..v_n]; default: a sine")
    p.add_argument("--amplitude", type=float, default=0.3, help="the sine's (rad)")
    p.add_argument("--frequency", type=float, default=0.5, help="the sine's (Hz)")
    p.add_argument("--log", help="write what was sent to this .npz (seq, x, v, f_hat)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the peer for ``--duration`` s and print its stats as JSON; 2 for a bad flag."""
    args = _parser().parse_args(argv)
    if args.rate <= 0 or args.duration < 0 or args.joints < 1:
        print("udp_peer: --rate must be > 0, --duration >= 0 and --joints >= 1",
              file=sys.stderr)
        return 2
    try:
        listen = parse_address(args.listen, "--listen")
        peer_at = parse_address(args.peer, "--peer")
        operator = (operator_from_trace(args.trace, args.joints) if args.trace else
                    sine_operator(args.joints, args.amplitude, args.frequency))
        peer = Peer(listen, peer_at, args.joints, master=True)
    except (ValueError, OSError) as exc:  # a bad flag or trace, an address not to bind
        print(f"udp_peer: {exc}", file=sys.stderr)
        return 2
    telemetry = Telemetry("s2m")
    log: list | None = [] if args.log else None
    period, skipped = 1.0 / args.rate, 0
    with peer:
        start = time.monotonic()
        k, total = 0, int(args.duration * args.rate)
        while k < total:
            due = start + k * period
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif wait < -period:  # behind (the OS held us): skip the slots missed, as a
                behind = int(-wait // period)  # device would, rather than send a burst
                skipped += behind
                k += behind
            k += 1
            now = time.monotonic()
            telemetry.add(peer.poll().arrivals)
            telemetry.tick(now, peer.latest())
            x, v = operator(now - start)
            f_hat = np.zeros(args.joints)
            seq = peer.send(x, v, f_hat)
            if log is not None:
                log.append((seq, x, v, f_hat))
        telemetry.add(peer.poll().arrivals)
        report = {"peer": peer.stats.as_dict(), "skipped_sends": skipped,
                  "network": telemetry.summary()}
    if log is not None:
        np.savez(args.log, seq=np.array([r[0] for r in log], dtype=np.int64),
                 x=np.array([r[1] for r in log]).reshape(len(log), args.joints),
                 v=np.array([r[2] for r in log]).reshape(len(log), args.joints),
                 f_hat=np.array([r[3] for r in log]).reshape(len(log), args.joints))
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
