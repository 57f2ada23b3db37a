"""Real-time: ``mj-teleop serve``'s 1 kHz loop against the example peer, its deadlines.

    python scripts/bench_serve.py [--scene contact_wall] [--duration 60] [--rate 1000]

The slave side of ``--scene`` is served here (``serve.run_side`` over a
``PeerLink``, as ``mj-teleop serve`` runs it) for ``--duration`` s while
``examples/udp_peer.py`` plays the master in a second process on loopback.  Each
tick's deadline is the start plus (k + 1) ticks on the monotonic clock; the slack
is that deadline less the time the tick's work ended (negative: missed).  Reported:
the fraction of deadlines kept (the issue's target: at least 99.9 % over 60 s on
this 2-core machine), the slack's percentiles (the low ones are the worst ticks)
and the loop's own time per tick, against the same side replayed offline from the
run's held packets (``serve.replay``, no socket, no pacing): the floor the real-time
loop adds its socket, telemetry and clock to.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import mj_teleop as mt
from mj_teleop.bridge import Peer, free_udp_ports
from mj_teleop.serve import PeerLink, replay, run_side, wait_for_peer

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="contact_wall")
    p.add_argument("--duration", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=1000.0, help="the peer's packets a second")
    p.add_argument("--rt-priority", type=int, default=None,
                   help="SCHED_FIFO priority for this process (and the peer it starts)")
    args = p.parse_args()
    if args.rt_priority is not None:
        import os

        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
    scene = mt.load_scene(args.scene, [f"sim.duration={args.duration}"])
    joints = 1
    if scene.arms.jointed:
        from mj_teleop.scene.blocks import arm_model

        joints = arm_model(scene).n
    mine, theirs = free_udp_ports(2)
    peer_proc = subprocess.Popen(
        [sys.executable, str(ROOT / "examples" / "udp_peer.py"), "--listen",
         f"127.0.0.1:{theirs}", "--peer", f"127.0.0.1:{mine}", "--duration",
         str(args.duration + 5), "--rate", str(args.rate), "--joints", str(joints),
         "--amplitude", "0.2"], stdout=subprocess.DEVNULL)
    with Peer(("127.0.0.1", mine), ("127.0.0.1", theirs), joints=joints, master=False,
              max_datagrams=64) as peer:
        if not wait_for_peer(peer, 10.0):
            raise SystemExit("bench_serve: no packet from the example peer in 10 s")
        served = run_side(scene, "slave", PeerLink(peer, "m2s", offset=0.0))
    peer_proc.terminate()
    peer_proc.wait()
    ticks = served.ticks
    slack, loop = ticks["slack"], ticks["loop_time"]
    t0 = time.perf_counter()
    again = replay(scene, "slave", ticks)
    floor = (time.perf_counter() - t0) / len(again.trajectory)
    same = all(np.array_equal(again.trajectory.columns[c], col)
               for c, col in served.trajectory.columns.items())
    kept = float(np.mean(slack >= 0))
    report = {
        "scene": args.scene, "ticks": int(len(slack)), "tick_s": scene.sim.tick,
        "deadlines_kept": kept, "deadlines_missed": int(np.count_nonzero(slack < 0)),
        "target_met (>= 99.9 %)": kept >= 0.999,
        "slack_ms": {f"p{q:g}": float(np.percentile(slack, q) * 1e3)
                     for q in (0.01, 0.1, 1, 5, 50)},
        "slack_min_ms": float(slack.min() * 1e3),
        "loop_us": {f"p{q:g}": float(np.percentile(loop, q) * 1e6) for q in (50, 99, 99.9)},
        "loop_max_us": float(loop.max() * 1e6),
        "replay_floor_us": floor * 1e6,
        "loop_p50_over_floor": float(np.percentile(loop, 50) / floor),
        "replay_identical": same,
        "hold_ticks": int(np.count_nonzero(ticks["hold"])),
        "telemetry": {k: served.telemetry.summary().get(k) for k in (
            "packets_m2s", "delay_p50_m2s", "delay_p99_m2s", "delay_max_m2s",
            "fresh_fraction_m2s")},
    }
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
