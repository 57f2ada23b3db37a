"""``mj-teleop serve``: one side in real time against a peer over UDP (issue 20).

Each test runs real processes on loopback (no root): ``serve`` and a peer, the
example peer (``examples/udp_peer.py``) or a small scripted one.  What is checked is
never a time: the packets the served side held are the ones the peer sent, byte for
byte; its trajectory is its offline replay (``serve.replay``) bit for bit; bad
datagrams are counted and never reach the law; silence holds the side safe; a
signal ends the run with its folder written.  With root, ``ip netns`` and ``tc``
netem, the UDP path goes through netem and the telemetry's one-way delays match its
settings (KS test)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import wait_until_bound

import mj_teleop as mt
from mj_teleop import runfolder
from mj_teleop.bridge import free_udp_ports
from mj_teleop.serve import load_ticks, replay

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "examples" / "udp_peer.py"


def _serve(out: Path, serve_port: int, peer_port: int, *extra: str,
           scene: str = "contact_wall", prefix: tuple[str, ...] = ()) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    return subprocess.Popen(
        [*prefix, sys.executable, "-m", "mj_teleop.cli", "serve", scene, "--side", "slave",
         "--listen", f"127.0.0.1:{serve_port}", "--peer", f"127.0.0.1:{peer_port}",
         "--offset", "0", "--out", str(out), "--no-plot", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _held(out: Path) -> dict[str, np.ndarray]:
    return load_ticks(out)[0]  # telemetry.npz's tick_* arrays, checked as replay checks them


def _held_as_sent(out: Path, log: Path, joints: int) -> dict[str, np.ndarray]:
    """The served run's held packets (``_held``), each checked field for field to be one
    the peer logged sending (``log``), more than 99 % of the ticks holding one."""
    held = _held(out)
    sent = np.load(log)
    by_seq = {int(q): i for i, q in enumerate(sent["seq"])}
    used = held["held_seq"] >= 0
    assert used.mean() > 0.99
    rows = [by_seq[int(q)] for q in held["held_seq"][used]]
    for field in ("x", "v", "f_hat"):
        want = sent[field][rows] if joints > 1 else sent[field][rows, 0]
        np.testing.assert_array_equal(held[f"held_{field}"][used], want)
    return held


def _replays_to(scene, held: dict[str, np.ndarray], timeout: float, traj) -> None:
    """The served slave replayed offline from what it held is ``traj``, bit for bit."""
    again = replay(scene, "slave", held, timeout=timeout).trajectory
    for name, col in traj.columns.items():
        np.testing.assert_array_equal(again.columns[name], col, err_msg=name)


def _realtime() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The served side's flags and the peer's command prefix that put both under
    SCHED_FIFO, where this machine grants it (root, as CI runs): what a user of a
    loaded machine does (``--rt-priority``), and what keeps a session in real time while
    the suite's other workers load both cores. ``((), ())`` where it is not granted."""
    chrt = shutil.which("chrt")
    if chrt is None or not hasattr(os, "sched_setscheduler"):
        return (), ()
    probe = subprocess.run([chrt, "-f", "1", "true"], capture_output=True)
    if probe.returncode != 0:
        return (), ()
    return ("--rt-priority", "50"), (chrt, "-f", "49")


def _loopback_session(folder: Path, scene: str, joints: int, served_s: float = 5.0,
                      peer_s: float = 9.0, peer_args: tuple[str, ...] = ("--amplitude", "0.2")):
    """The example peer plays a 0.5 Hz sine for 9 s to a slave served 5 s, from ``folder``
    (``served_s``, ``peer_s``: other lengths; ``peer_args``: the peer's signal).
    The served side first, the peer once it is bound: started the other way round, a
    loaded machine's 4.5 s start-up of the served side left it the peer's last 4.5 s,
    and the peer ended mid-run (or before it: "no packet in --wait").  --wait 60: the
    peer's own start-up, not a measurement.  (A timeout of 2 s: on a loaded machine the
    peer itself can stall a quarter second.)"""
    folder.mkdir()
    serve_port, peer_port = free_udp_ports(2)
    out, log = folder / "served", folder / "sent.npz"
    flags, prefix = _realtime()
    served = _serve(out, serve_port, peer_port, "--duration", f"{served_s:g}", "--timeout",
                    "2.0", "--wait", "60", *flags, scene=scene)
    wait_until_bound(serve_port)
    peer = subprocess.Popen([*prefix, sys.executable, str(PEER),
                             "--listen", f"127.0.0.1:{peer_port}",
                             "--peer", f"127.0.0.1:{serve_port}", "--duration", f"{peer_s:g}",
                             "--joints", str(joints), *peer_args,
                             "--log", str(log)], stdout=subprocess.PIPE, text=True)
    _, err = served.communicate(timeout=60)
    peer.communicate(timeout=60)
    return out, log, served, err


def _steady(out: Path) -> np.ndarray:
    """The ticks of a served run (after its first second) where the peer kept sending:
    the half second after a gap of more than 20 ms between new packets is left out (a
    loaded machine can stall the peer a quarter second, and the held target then jumps:
    0.26 rad once), and a silence that never ended."""
    _, traj = runfolder.load_run(out)
    seq = _held(out)["held_seq"]
    new_at = np.flatnonzero(np.diff(seq) != 0) + 1
    gaps = new_at[1:][np.diff(new_at) * traj.dt > 0.02]
    steady = traj.t > 1.0
    for k in gaps:
        steady &= ~((traj.t >= traj.t[k]) & (traj.t < traj.t[k] + 0.5))
    return steady & (traj.t <= traj.t[new_at[-1]] + 0.02)


@pytest.mark.parametrize("scene, joints", [
    ("contact_wall", 1), pytest.param("planar2_wall", 2, marks=pytest.mark.slow)])
def test_a_served_slave_holds_what_the_peer_sent_and_is_its_own_offline_replay(
        tmp_path, scene, joints):
    # The example peer plays a 0.5 Hz sine as the master for 9 s; the slave is served
    # 5 s.  Every packet the slave held is, field for field, one the peer logged sending;
    # replayed offline from what it held, the slave's run is the served one, bit for bit.
    # (planar2: a packet holds both joints.)
    # A loaded machine may not keep real time: the session is the measurement's premise,
    # so it is tried again (up to 3 times) when the served side missed more than 1 % of
    # its deadlines (82 % once, with both cores busy; with 5 % allowed, a session that
    # missed fewer still lagged 6 cm behind the sine once) or, with one joint, the peer kept
    # sending steadily less than half the run (``_steady``: 34 % once, at a load average
    # of 11 on 2 cores); the checks below are unchanged.
    for attempt in range(3):
        out, log, served, err = _loopback_session(tmp_path / f"try{attempt}", scene, joints)
        assert served.returncode == 0, err
        missed = json.loads((out / "metrics.json").read_text())["deadline_missed_fraction"]
        steady_fraction = _steady(out).mean() if joints == 1 else 1.0
        if missed <= 0.01 and steady_fraction > 0.5:
            break
    else:
        # The premise, not a finding: on this 2-CPU virtual machine even SCHED_FIFO did
        # not keep the served side in real time under load (26 % of planar2's deadlines
        # missed with a CI and a benchmark running), so the test says so (-ra lists the
        # skip and its reason) and does not judge what it could not measure.
        pytest.skip(f"the machine kept real time in none of 3 sessions ({missed:.1%} of the "
                    f"last one's deadlines missed, the peer steady {steady_fraction:.0%} of "
                    "it): no real-time session to check")
    assert served.returncode == 0, err
    assert json.loads((out / "status.json").read_text())["status"] == "ok"
    scene, traj = runfolder.load_run(out)
    assert len(traj) == 5000 and traj.complete
    held = _held_as_sent(out, log, joints)
    timeout = load_ticks(out)[1]
    assert timeout == 2.0
    _replays_to(scene, held, timeout, traj)
    # and the slave followed the sine the peer sent (its law did its job), where the
    # peer kept sending: a loaded machine can stall the peer a quarter second, and the
    # held target then jumps (0.26 rad once); the half second after a gap of more than
    # 20 ms between new packets is left out
    assert np.abs(traj.x_m_T).max() > 0.15
    if joints == 1:
        steady = _steady(out)
        assert steady.mean() > 0.5
        lag = np.abs(traj.x_s - traj.x_m_T)[steady].max()
        assert lag < 0.05, f"|x_s - x_m_T| = {lag:.3f} rad, {missed:.2%} of deadlines missed"
    m = json.loads((out / "metrics.json").read_text())
    # most of the 5000 the peer sent meanwhile (it skips the slots the OS held it past)
    assert m["packets_m2s"] > 3750 and m["hold_ticks"] == 0
    assert m["delay_p99_s2m"] is None  # measured at the peer, not here
    # compare sets it beside a simulated run, under the same metric names
    from mj_teleop.compare import COLUMNS, compare

    table = compare([], runs=[out])
    (row,) = table.rows
    assert row["kind"] == f"{scene.controller.kind} (served slave)"
    computed = mt.metrics.compute(traj)
    assert all(row[c] == computed[c] for c in COLUMNS)
    assert row["delay_p99_m2s"] == m["delay_p99_m2s"] > 0


_FAKE_PEER = textwrap.dedent('''
    """A scripted master: good packets at 1 kHz for --good s (then silence), and with
    --bad a bad datagram of each kind every 10 ms from the same address."""
    import math, socket, struct, sys, time
    from mj_teleop.bridge.packet import encode
    port, peer = int(sys.argv[1]), int(sys.argv[2])
    good, bad = float(sys.argv[3]), sys.argv[4] == "1"
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    def bads(seq, t):
        ok = bytearray(encode(seq, t, 0.1, 0.0, 0.0, master=True))
        wrong_version = bytearray(ok); wrong_version[4] ^= 0x7F
        nan = bytearray(ok); nan[-8:] = struct.pack("<d", math.nan)
        return [bytes(wrong_version), bytes(nan), bytes(ok[:-3]), b"garbage" * 5,
                bytes(encode(seq, t, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0], master=True))]
    print("sending", flush=True)  # the test's marker: the peer's start-up is done
    start, seq, k = time.monotonic(), 0, 0
    while time.monotonic() - start < good + 3.0:
        t = time.monotonic()
        if t - start < good:
            s.sendto(encode(seq, t, 0.2 * math.sin(t - start), 0.0, 0.0, master=True),
                     ("127.0.0.1", peer))
            seq += 1
            if bad and k % 10 == 0:
                for b in bads(seq, t):
                    s.sendto(b, ("127.0.0.1", peer))
        k += 1
        time.sleep(max(0.0, start + k * 0.001 - time.monotonic()))
''')


def _fake_peer(tmp_path: Path, port: int, serve_port: int, good: float, bad: bool):
    script = tmp_path / "fake_peer.py"
    script.write_text(_FAKE_PEER)
    return subprocess.Popen([sys.executable, str(script), str(port), str(serve_port),
                             str(good), "1" if bad else "0"], stdout=subprocess.PIPE, text=True)


@pytest.mark.slow
def test_bad_datagrams_are_dropped_counted_and_never_reach_the_law(tmp_path):
    # Among the good packets: a wrong version, a NaN field, a short one, garbage, two
    # joints where one is expected, every 10 ms; and a flood from a third socket.  Each
    # kind is counted; every packet the slave held is one of the good ones (x = 0.2
    # sin t, never the bad ones' 0.1 nor NaN); the deadline misses are reported.
    serve_port, peer_port = free_udp_ports(2)
    out = tmp_path / "served"
    served = _serve(out, serve_port, peer_port, "--duration", "3")
    wait_until_bound(serve_port)
    peer = _fake_peer(tmp_path, peer_port, serve_port, 5.0, bad=True)
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # into the run: once the peer sends, not 1.5 s after starting it (a start-up that
    # took longer under load put the flood before the run, for the kernel to drop)
    assert peer.stdout.readline() == "sending\n"
    time.sleep(0.5)
    for _ in range(100_000):  # as fast as this process sends: about 10^5 a second
        flood.sendto(b"MJTP flood", ("127.0.0.1", serve_port))
    flood.close()
    _, err = served.communicate(timeout=60)
    peer.wait(timeout=30)
    assert served.returncode == 0, err
    m = json.loads((out / "metrics.json").read_text())
    for reason in ("version", "nonfinite", "short", "magic", "joints", "source"):
        assert m[f"dropped_{reason}"] > 0, reason
    assert m["dropped_source"] > 1000  # the flood, what the kernel did not drop itself
    assert m["deadline_missed"] is not None and m["ticks"] == 3000
    held = _held(out)
    x = held["held_x"][held["held_seq"] >= 0]
    assert np.isfinite(x).all() and not np.any(x == 0.1)


@pytest.mark.slow
def test_silence_holds_the_side_safe_and_a_signal_ends_the_run_with_its_folder(tmp_path):
    # The peer stops after 2 s: --timeout 1 s later the slave holds safe (no stiffness,
    # its damping kept, so its law's torque is -B v after each step); SIGTERM once the
    # peer has ended (its 3 s of silence after the 2 s, so the hold has begun however
    # long the peer took to start) ends the run there, the folder written, status
    # "interrupted", exit 143.  (A timeout of 1 s: on a loaded machine the peer itself
    # can stall a quarter second.)
    serve_port, peer_port = free_udp_ports(2)
    out = tmp_path / "served"
    served = _serve(out, serve_port, peer_port, "--duration", "20", "--timeout", "1.0")
    wait_until_bound(serve_port)  # its start-up done: it waits for the peer's first packet
    peer = _fake_peer(tmp_path, peer_port, serve_port, 2.0, bad=False)
    peer.wait(timeout=60)  # not a sleep: the peer's start-up under load took seconds
    served.send_signal(signal.SIGTERM)
    _, err = served.communicate(timeout=60)
    assert served.returncode == 143, err
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "interrupted"
    scene, traj = runfolder.load_run(out)
    assert 3500 < len(traj) < 20000 and not traj.complete
    held = _held(out)
    hold = held["hold"].astype(bool)
    first = int(np.argmax(hold))
    assert hold[first:].all() and traj.t[first] > 1.5
    # the hold begins at the first tick whose silence (the last packet's age) passes the
    # timeout; and that silence is the side's own clock since the packet came: each
    # tick's start is its deadline less its slack and its loop time, and the exchange
    # lies within its loop time.  (Counted in ticks it held only while the loop kept
    # time: a loaded machine stalled it and the hold began 1012 ticks after, not 1000.)
    last = int(np.flatnonzero(held["fresh"][:first])[-1])
    age, loop = held["held_age"], held["loop_time"]
    assert age[first - 1] <= 1.0 < age[first], (age[first - 1], age[first])
    start = (np.arange(len(age)) + 1) * traj.dt - held["slack"] - loop
    off = (age[first] - age[last]) - (start[first] - start[last])
    assert -loop[last] <= off <= loop[first], (off, loop[last], loop[first])
    B = scene.controller.B_s
    v_next = traj.v_s[first + 1:]
    np.testing.assert_allclose(traj.u_s[first:-1], -B * v_next, rtol=0, atol=1e-12)


def test_serve_refuses_bad_flags_naming_them(tmp_path):
    from conftest import run_cli

    for argv, text in (
            (["--listen", "nonsense", "--peer", "127.0.0.1:9"], "--listen"),
            (["--listen", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--duration", "-1"],
             "--duration = -1.0"),
            (["--listen", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--wait", "0"],
             "no packet from it"),
            (["--listen", "127.0.0.1:0", "--peer", "127.0.0.1:9", "--rt-priority", "0"],
             "--rt-priority = 0: must be from 1 to 99"),
    ):
        scene = argv.pop(0) if not argv[0].startswith("-") else "contact_wall"
        code, _, stderr = run_cli(["serve", scene, "--side", "slave",
                                   "--out", str(tmp_path / "o"), *argv])
        assert code == 2 and text in stderr, stderr
        assert not (tmp_path / "o").exists()


def _netns_ok() -> str:
    if os.geteuid() != 0:
        return "needs root"
    for tool in ("ip", "tc"):
        if shutil.which(tool) is None:
            return f"needs {tool} (iproute2)"
    ns = f"mjt_probe{os.getpid()}"
    probe = subprocess.run(["ip", "netns", "add", ns], capture_output=True)
    if probe.returncode:
        return f"ip netns add failed: {probe.stderr.decode().strip()}"
    try:
        netem = subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", "lo",
                                "root", "netem", "delay", "1ms"], capture_output=True)
        if netem.returncode:
            return f"tc netem is not available: {netem.stderr.decode().strip()}"
    finally:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)
    return ""


_NETEM = _netns_ok()


@pytest.mark.slow
@pytest.mark.skipif(bool(_NETEM), reason=_NETEM or "netem available")
def test_through_netem_the_measured_delays_are_netems(tmp_path):
    # Two network namespaces joined by a veth pair, netem on the peer's side: 20 ms
    # +- 5 ms (uniform: netem's without a distribution table) and 2 % loss on the
    # master's packets.  The slave's one-way delays (its clock and the peer's are one
    # CLOCK_MONOTONIC) are netem's plus the wait for the next poll (uniform over a tick):
    # a two-sample KS test against that model; the loss within 1 % of 2 %.
    from scipy import stats

    tag = f"mjt{os.getpid() % 10000}"
    a, b = f"{tag}a", f"{tag}b"

    def sh(*cmd: str) -> None:
        subprocess.run(cmd, check=True, capture_output=True)

    try:
        sh("ip", "netns", "add", a)
        sh("ip", "netns", "add", b)
        sh("ip", "link", "add", f"{tag}0", "type", "veth", "peer", "name", f"{tag}1")
        sh("ip", "link", "set", f"{tag}0", "netns", a)
        sh("ip", "link", "set", f"{tag}1", "netns", b)
        sh("ip", "-n", a, "addr", "add", "10.77.0.1/24", "dev", f"{tag}0")
        sh("ip", "-n", b, "addr", "add", "10.77.0.2/24", "dev", f"{tag}1")
        for ns, dev in ((a, f"{tag}0"), (b, f"{tag}1")):
            sh("ip", "-n", ns, "link", "set", dev, "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
        sh("ip", "netns", "exec", b, "tc", "qdisc", "add", "dev", f"{tag}1", "root",
           "netem", "delay", "20ms", "5ms", "loss", "2%", "limit", "100000")
        out = tmp_path / "served"
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        peer = subprocess.Popen(["ip", "netns", "exec", b, sys.executable, str(PEER),
                                 "--listen", "10.77.0.2:9001", "--peer", "10.77.0.1:9000",
                                 "--duration", "12"], stdout=subprocess.PIPE, env=env)
        served = subprocess.run(
            ["ip", "netns", "exec", a, sys.executable, "-m", "mj_teleop.cli", "serve",
             "contact_wall", "--side", "slave", "--listen", "10.77.0.1:9000", "--peer",
             "10.77.0.2:9001", "--offset", "0", "--duration", "8", "--out", str(out),
             "--no-plot"], capture_output=True, text=True, env=env, timeout=120)
        peer.communicate(timeout=60)
        assert served.returncode == 0, served.stderr
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
    t = np.load(out / "telemetry.npz")
    seq, first = np.unique(t["seq"], return_index=True)
    delay = t["received"][first] - t["send_time"][first]
    rng = np.random.default_rng(0)
    model = rng.uniform(0.015, 0.025, 200_000) + rng.uniform(0.0, 0.001, 200_000)
    assert stats.ks_2samp(delay, model).pvalue > 0.01, (np.percentile(delay, [1, 50, 99]))
    m = json.loads((out / "metrics.json").read_text())
    assert abs((1 - m["received_fraction_m2s"]) - 0.02) < 0.01


def test_a_side_that_diverges_stops_there_and_keeps_only_finite_rows():
    # Fed a master at rest for 1 s, then 10^6 rad away (replayed: no socket): the run
    # stops at the first tick holding the packet beyond run's bound on x_m_T (1e3 rad),
    # as run does, its rows before that tick kept, none of them non-finite (and nothing
    # non-finite was sent).  Past the bound, the slave's command K_s x_m_T would go on
    # toward MuJoCo's 1e10, above which it silently zeroes it.
    from mj_teleop.serve import ReplayLink, run_side

    scene = mt.load_scene("contact_wall", ["sim.duration=2.0"])
    n = scene.sim.n_steps
    half = n // 2
    link = ReplayLink([(0.0, 0.0, 0.0)] * half + [(1e6, 0.0, 0.0)] * (n - half),
                      np.arange(n), np.zeros(n))
    result = run_side(scene, "slave", link, realtime=False)
    assert result.stopped.startswith(f"diverged: at t = {half * scene.sim.tick:.6g} s: "
                                     "x_m_T = 1000000.0")
    traj = result.trajectory
    assert len(traj) == half and not traj.complete
    for name, col in traj.columns.items():
        assert np.isfinite(np.asarray(col, dtype=float)).all(), name
    assert all(np.isfinite(np.asarray(p, dtype=float)).all() for p in link.sent)


def test_a_served_master_applies_the_operator_in_joint_space_as_run_does():
    # arms.push_joints on planar2, the master served offline (replay): the hand's
    # actuator gets the profile, and the logged f_h is its torque along w, w times the
    # ramp's torque exactly (a force operator: no bias, so the actuator's force is its
    # ctrl); no force at the tip.
    from mj_teleop.operator import hand_commands
    from mj_teleop.scene import blocks

    scene = mt.load_scene("planar2_wall", ["sim.duration=0.3", "arms.push=[]",
                                           "arms.push_joints=[3.0, 4.0]", "human.value=-2.0",
                                           "human.t_start=0.0", "human.rise=0.2"])
    n = scene.sim.n_steps
    seq = np.arange(n, dtype=float)
    ticks = {"held_seq": seq, "held_x": np.full((n, 2), 0.6), "held_v": np.zeros((n, 2)),
             "held_f_hat": np.zeros((n, 2)), "held_age": np.full(n, 0.001),
             "fresh": np.ones(n, dtype=bool)}
    traj = replay(scene, "master", ticks).trajectory
    torque = hand_commands(blocks.operator_params(scene), np.arange(n) * scene.sim.tick)
    assert np.abs(torque).max() > 1.0
    np.testing.assert_array_equal(traj.f_h, torque[:, None] * np.array([0.6, 0.8]))
    assert not traj.f_tip_h.any()


@pytest.mark.slow
def test_a_served_task_space_slave_holds_the_tool_points_the_peer_sent(tmp_path):
    # planar2_planar3 in task space: the example peer plays a tool-point trace (x, z in
    # the slave's coordinates, 1 cm about its tool's start at 0.5 Hz) to a slave served
    # 3 s over UDP on loopback.  Every packet it held (two axes a packet) is one the peer
    # logged sending, the slave's tool follows it, and replayed offline the slave's run is
    # the served one, bit for bit.  A session whose deadlines the machine did not keep is
    # tried again, as above.
    t = np.linspace(0.0, 12.0, 1201)
    trace = tmp_path / "tool.csv"
    x = 0.4635 + 0.01 * np.sin(np.pi * t)
    z = np.full_like(t, -0.0359)
    trace.write_text("".join(f"{a:.6f},{b:.6f},{c:.6f}\n" for a, b, c in zip(t, x, z, strict=True)))
    for attempt in range(3):
        out, log, served, err = _loopback_session(
            tmp_path / f"try{attempt}", "planar2_planar3", 2, served_s=3.0, peer_s=7.0,
            peer_args=("--trace", str(trace)))
        assert served.returncode == 0, err
        missed = json.loads((out / "metrics.json").read_text())["deadline_missed_fraction"]
        if missed <= 0.01:
            break
    else:
        pytest.skip(f"the machine kept real time in none of 3 sessions ({missed:.1%} of the "
                    "last one's deadlines missed): no real-time session to check")
    scene, traj = runfolder.load_run(out)
    assert scene.arms.task and traj["x_m_T"].shape == (3000, 2)
    assert traj["x_s"].shape == (3000, 3) and traj["x_m"].shape == (3000, 2)
    held = _held_as_sent(out, log, 2)
    _replays_to(scene, held, load_ticks(out)[1], traj)
    # the slave's tool followed the trace (1 cm swings) to within 3 mm after its first second
    late = traj.t > 1.0
    assert np.ptp(traj["p_s"][late, 0]) > 0.01
    assert np.abs(traj["p_s"] - traj["y_m"])[late].max() < 3e-3
