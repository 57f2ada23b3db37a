"""``mj-teleop serve``: one side of a scene in real time against a peer over UDP."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from mj_teleop.cli._common import add_scene_arguments, output_dir

__all__ = ["add_serve_parser", "serve_main"]

EXIT_OK, EXIT_DIVERGED = 0, 3


def add_serve_parser(sub) -> None:
    """Add ``serve`` to the CLI's subparsers; it runs ``serve_main``."""
    p = sub.add_parser("serve", help="run one side in real time against a peer over UDP")
    add_scene_arguments(p, "_serve")
    p.add_argument("--side", required=True, choices=("master", "slave"),
                   help="the side simulated here (the peer is the other)")
    p.add_argument("--listen", required=True, metavar="HOST:PORT",
                   help="the address this side receives on")
    p.add_argument("--peer", required=True, metavar="HOST:PORT",
                   help="the address of the peer's side")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="seconds to run (default sim.duration)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="silence before the side holds safe (default 0.25 s)")
    p.add_argument("--offset", type=float, default=None, metavar="S",
                   help="this side's clock minus the peer's, when known (0 for two "
                        "processes on one machine); default: estimated from round trips")
    p.add_argument("--modelled-channel", action="store_true",
                   help="put the scene's [channel] model in front of the socket")
    p.add_argument("--wait", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the peer's first packet before tick 0 "
                        "(default 10)")
    p.add_argument("--no-plot", action="store_true", help="do not draw DIR/plot.png")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="run under SCHED_FIFO at priority N (1-99; Linux, root or "
                        "CAP_SYS_NICE): the OS then wakes the loop on time")
    p.set_defaults(func=serve_main)


def serve_main(args: argparse.Namespace) -> int:
    """Run ``mj-teleop serve``: the side against its peer, then its run folder (the
    trajectory, metrics with the telemetry's, telemetry.npz, scene, plot, status);
    SIGINT/SIGTERM end the run and the folder is written all the same (exit 130/143)."""
    # Long: the checks of every flag, the scene and the folder, then the session.
    from mj_teleop import runfolder
    from mj_teleop.bridge import Peer
    from mj_teleop.bridge.peer import PeerError
    from mj_teleop.bridge.telemetry import check_offset
    from mj_teleop.errors import ArgumentError, renamed_parameters
    from mj_teleop.scene import load_scene
    from mj_teleop.serve import (
        TIMEOUT,
        PeerLink,
        check_side,
        run_side,
        served_joints,
        wait_for_peer,
    )

    # Everything that can be checked is checked before the session (before the wait for
    # the peer): the flags, the scene, the output folder; a real-time run is not lost.
    scene = load_scene(args.scene, args.overrides)
    listen, peer_at = _addresses(args)
    if not (math.isfinite(args.wait) and args.wait >= 0):
        raise ArgumentError(f"--wait = {args.wait!r}: must be a finite number of seconds >= 0 "
                            "(default 10)")
    if args.duration is not None and not args.duration > 0:
        raise ArgumentError(f"--duration = {args.duration!r}: must be > 0 s")
    timeout = TIMEOUT if args.timeout is None else args.timeout
    offset = args.offset
    if offset is not None:
        try:
            offset = check_offset(offset, "--offset")
        except ValueError as exc:
            raise ArgumentError(str(exc)) from None
    if args.duration is not None:  # the folder's scene says how long it ran
        with renamed_parameters({"sim.duration": "--duration (sim.duration)"}):
            scene = scene.with_overrides([f"sim.duration={args.duration!r}"])
    check_side(scene, args.side, timeout, "--timeout")
    joints = served_joints(scene)
    out = output_dir(args, scene.name)
    folder = runfolder.OutputFolder(out, "serve")
    if args.rt_priority is not None:
        _realtime(args.rt_priority)
    direction = "m2s" if args.side == "slave" else "s2m"
    master = args.side == "master"
    # The folder is entered (locked, its temporary made) before the session, as run does:
    # a folder that cannot be written is refused before the peer is waited for.
    with folder as tmp:
        # at most 64 datagrams a tick: a flood (3 µs each from a stranger) costs 0.2 ms,
        # not 3
        with Peer(listen, peer_at, joints=joints, master=master, max_datagrams=64) as peer:
            if not wait_for_peer(peer, args.wait):
                refused = peer.stats.refusals(joints, master)
                raise PeerError(
                    f"--peer {args.peer}: no packet from it in --wait = {args.wait} s "
                    f"(listening on {args.listen}): "
                    + (f"{refused}" if refused else
                       "nothing arrived; start the peer (sending to --listen's address), "
                       "or wait longer"))
            link = PeerLink(peer, direction, offset=offset)
            result = run_side(scene, args.side, link, timeout=timeout)
            stats = peer.stats.as_dict()
            refused = peer.stats.refusals(joints, master)
        signal, m = _write(args, folder, tmp, scene, result, stats, direction, timeout)
    traj = result.trajectory
    print(f"mj-teleop serve {scene.name}: the {args.side} side, {len(traj)} ticks"
          + (f" (stopped by {result.stopped})" if result.stopped else ""))
    print(json.dumps({k: m.get(k) for k in (
        f"packets_{direction}", f"delay_p50_{direction}", f"delay_p99_{direction}",
        "deadline_missed", "slack_p0.1", "hold_ticks")}))
    print(f"wrote {out}")
    if refused:
        print(f"mj-teleop: warning: the peer's datagrams: {refused}", file=sys.stderr)
    if signal is not None:
        return 130 if signal == 2 else 143
    if result.stopped:
        print(f"mj-teleop: error: the {args.side} side {result.stopped}; the trajectory up "
              "to that point was kept", file=sys.stderr)
        return EXIT_DIVERGED
    return EXIT_OK


def _write(args: argparse.Namespace, folder, tmp, scene, result, stats: dict,
           direction: str, timeout: float) -> tuple[int | None, dict]:
    """The served run's folder into ``tmp`` (``folder``'s temporary): the trajectory,
    metrics with the telemetry's and ``stats`` (the Peer's), telemetry.npz, scene, plot,
    status; returns the signal that ended the run (None) and the metrics."""
    from mj_teleop import interrupts, metrics, runfolder
    from mj_teleop.bridge.telemetry import deadline
    from mj_teleop.files import atomic_write_bytes, npz_bytes
    from mj_teleop.serve import TELEMETRY

    signal = interrupts.consume()
    traj, tick = result.trajectory, scene.sim.tick
    m = metrics.compute(traj)
    # the direction this side sends is measured at the peer, not here: unknown
    other = "s2m" if direction == "m2s" else "m2s"
    m.update({k: None for k in m if k.endswith(f"_{other}")})
    tele = result.telemetry.summary()
    slack = result.ticks["slack"]
    m.update(tele)
    m.update(deadline(tick - slack, tick, percentiles=(0.1, 1, 50)))
    m.update({(k if k.startswith("dropped_") else f"peer_{k}"): v
              for k, v in stats.items() if k != "last_send_error"})
    m["hold_ticks"] = int(np.count_nonzero(result.ticks["hold"]))
    # JSON has no NaN nor infinity: a value a peer's clock made non-finite (a delay
    # beyond any float, say) is not measured: null
    m = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
         for k, v in m.items()}
    runfolder.write_run(tmp, scene, traj, m)
    arrays = {f"tick_{k}": v for k, v in result.ticks.items()}
    arrays.update(result.telemetry.arrays())
    arrays["timeout"] = np.array(timeout)  # what a replay needs besides the ticks
    atomic_write_bytes(tmp / TELEMETRY, npz_bytes(arrays))
    if not args.no_plot and len(traj):
        from mj_teleop.plot import (
            PLOT_NAME,
            TELEMETRY_PLOT_NAME,
            write_plot,
            write_telemetry_plot,
        )

        write_plot(traj, scene, tmp / PLOT_NAME)
        write_telemetry_plot(arrays, tick, direction, tmp / TELEMETRY_PLOT_NAME)
    status = ("ok" if not result.stopped else "diverged"
              if result.stopped.startswith("diverged") else "interrupted")
    runfolder.write_status(tmp, "serve", status, result.stopped, scene=scene.name)
    return signal, m


def _addresses(args: argparse.Namespace) -> tuple[tuple[str, int], tuple[str, int]]:
    """``--listen`` and ``--peer`` as (host, port); ``ArgumentError`` naming the flag when
    one is not HOST:PORT, when --peer's port is 0 (no peer listens there) or when --peer
    is --listen's own address (this side would hear only itself)."""
    from mj_teleop.bridge import parse_address
    from mj_teleop.errors import ArgumentError

    try:
        listen = parse_address(args.listen, "--listen")
        peer = parse_address(args.peer, "--peer")
    except ValueError as exc:
        raise ArgumentError(str(exc)) from None
    if peer[1] == 0:
        raise ArgumentError(f"--peer {args.peer!r}: port 0 is no peer's: give the port the "
                            "peer listens on, 1 to 65535")
    wildcard = listen[0] in ("0.0.0.0", "::")
    if listen[1] == peer[1] and (listen[0] == peer[0] or (wildcard and peer[0] in (
            "127.0.0.1", "localhost", "::1"))):
        raise ArgumentError(f"--peer {args.peer!r} is --listen {args.listen!r}: this side "
                            "would send its packets to itself; give the peer's own address")
    return listen, peer


def _realtime(priority: int) -> None:
    """This process under SCHED_FIFO at ``priority``; ``ArgumentError`` naming the flag
    and what the system said when it cannot."""
    import os

    from mj_teleop.errors import ArgumentError, os_error_text

    if not 1 <= priority <= 99:
        raise ArgumentError(f"--rt-priority = {priority}: must be from 1 to 99")
    if not hasattr(os, "sched_setscheduler"):
        raise ArgumentError("--rt-priority: this platform has no SCHED_FIFO")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        raise ArgumentError(f"--rt-priority = {priority}: cannot run under SCHED_FIFO: "
                            f"{os_error_text(exc)} (it needs root or CAP_SYS_NICE)") from None

