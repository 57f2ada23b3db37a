"""``mj-teleop serve``'s bad input, refused before the real-time session (issue 28).

A served run cannot be run again: whatever can be checked before it is checked
before the side waits for its peer (every flag's value, the scene, the output
folder), exit 2, the working folder unchanged to the byte, in a small fraction of
``--wait`` (so no session began).  When the peer's packets are all refused, the
message says why from the Peer's counts (both sides masters, both slaves, another
joint count, another sending address), not that nothing came.  A peer's well-formed
packet beyond ``run``'s bounds stops the side as a divergence, as ``run`` stops
(exit 3, status "diverged", the rows before it kept, nothing non-finite sent); and
metrics.json is JSON whatever the peer's clock says.

Loopback UDP only (127.0.0.1); each case bounded in time.  The peers are threads of
this process around a ``bridge.Peer``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from test_bad_input import snapshot

from mj_teleop import runfolder
from mj_teleop.bridge import MAX_JOINTS, Peer, free_udp_ports

#: The --wait of the cases refused before the session: they must end in a fraction of it.
WAIT = 30.0
ARM3 = Path(__file__).resolve().parent / "data" / "arm3"


def _serve(scene: str, side: str, listen: int, peer: int, *extra: str
           ) -> tuple[int, str, float]:
    """``mj-teleop serve`` in this process: (exit code, stdout + stderr, seconds)."""
    start = time.monotonic()
    code, out, err = run_cli(["serve", scene, "--side", side, "--listen",
                              f"127.0.0.1:{listen}", "--peer", f"127.0.0.1:{peer}",
                              "--no-plot", *extra])
    return code, err + out, time.monotonic() - start


def _chain_scene(folder: Path, joints: int) -> Path:
    """arm3's scene with both arms a chain of ``joints`` hinges (a user's MJCF)."""
    body = '<site name="tip" pos="0.01 0 0" size="0.005"/>'
    for i in reversed(range(joints)):
        body = (f'<body name="l{i}" pos="{0.01 if i else 0} 0 0"><joint name="j{i}"/>'
                '<inertial pos="0.005 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>'
                f"{body}</body>")
    (folder / "chain.xml").write_text(
        f'<mujoco model="chain"><compiler angle="radian"/><default><joint type="hinge" '
        'axis="0 -1 0" damping="0.02"/><geom contype="0" conaffinity="0"/></default>'
        f'<worldbody><body name="base">{body}</body></worldbody></mujoco>')
    lines = [line for line in (ARM3 / "arm3_wall.toml").read_text().splitlines()
             if not line.startswith(("slave_joints", "q0"))]
    text = "\n".join(lines).replace('"leader.xml"', '"chain.xml"').replace(
        '"follower.xml"', '"chain.xml"')
    path = folder / "chain_wall.toml"
    path.write_text(text + "\n")
    return path


# (scene, side, flags, files in the folder, what the message names); {tmp}: the folder
BEFORE_THE_SESSION = {
    "--timeout 0": ("contact_wall", "slave", ["--timeout", "0"], {},
                    ["--timeout = 0.0", "finite number of seconds > 0"]),
    "--timeout nan": ("contact_wall", "slave", ["--timeout", "nan"], {},
                      ["--timeout = nan", "> 0"]),
    "--timeout inf": ("contact_wall", "slave", ["--timeout", "inf"], {},
                      ["--timeout = inf", "finite"]),
    "--offset nan": ("contact_wall", "slave", ["--offset", "nan"], {},
                     ["--offset = nan", "from -1e+10 to 1e+10"]),
    "--offset inf": ("contact_wall", "slave", ["--offset=-inf"], {},
                     ["--offset = -inf", "from -1e+10 to 1e+10"]),
    "--offset 1e300": ("contact_wall", "slave", ["--offset", "1e300"], {},
                       ["--offset = 1e+300", "from -1e+10 to 1e+10"]),
    "--wait negative": ("contact_wall", "slave", ["--wait", "-1"], {},
                        ["--wait = -1.0", ">= 0"]),
    "--wait inf": ("contact_wall", "slave", ["--wait", "inf"], {}, ["--wait = inf", "finite"]),
    "--duration 0": ("contact_wall", "slave", ["--duration", "0"], {},
                     ["--duration = 0.0", "> 0"]),
    "--duration inf": ("contact_wall", "slave", ["--duration", "inf"], {},
                       ["--duration (sim.duration) = inf", "finite"]),
    "--duration not whole ticks": ("contact_wall", "slave", ["--duration", "0.0001"], {},
                                   ["--duration (sim.duration) = 0.0001",
                                    "whole number of sim.dt"]),
    "--peer port 0": ("contact_wall", "slave", ["--peer", "127.0.0.1:0"], {},
                      ["--peer '127.0.0.1:0'", "port 0", "1 to 65535"]),
    "--peer is --listen": ("contact_wall", "slave", ["--peer", "127.0.0.1:{listen}"], {},
                           ["--peer '127.0.0.1:", "is --listen", "to itself"]),
    "--out where the kernel refuses": ("contact_wall", "slave", ["--out", "/proc/mj-x"], {},
                                       ["--out /proc/mj-x", "(ENOENT)",
                                        "nothing was written"]),
    "--out a user's folder": ("contact_wall", "slave", ["--out", "{tmp}/data"],
                              {"data/notes.txt": "mine"}, ["data", "not written by mj-teleop"]),
    "--out is a file": ("contact_wall", "slave", ["--out", "{tmp}/afile"], {"afile": "x"},
                        ["afile", "not a folder"]),
    "--out under a file": ("contact_wall", "slave", ["--out", "{tmp}/afile/sub"],
                           {"afile": "x"}, ["afile", "not a writable folder"]),
    "a computed-torque scene": ("planar2_wall", "slave",
                                ["--set", "arms.computed_torque=true"], {},
                                ["planar2_wall.toml", "arms.computed_torque = true",
                                 "not served"]),
    "more joints than a datagram holds": ("{chain}", "master", [], {},
                                          ["chain_wall.toml", f"{MAX_JOINTS + 1} joints",
                                           f"at most {MAX_JOINTS}", "one byte"]),
    "--rt-priority 0": ("contact_wall", "slave", ["--rt-priority", "0"], {},
                        ["--rt-priority = 0", "1 to 99"]),
}


@pytest.mark.parametrize("case", list(BEFORE_THE_SESSION), ids=list(BEFORE_THE_SESSION))
def test_bad_input_is_refused_before_the_side_waits_for_its_peer(case, tmp_path,
                                                                 monkeypatch):
    # No peer: a session would wait --wait = 30 s for it (and, before, a folder that
    # cannot be written was found only after the whole run).  Each case ends in a few
    # seconds (the scene's load), exit 2, its message naming the flag or key, the value
    # and what is accepted, and the folder exactly as it was.
    scene, side, flags, files, names = BEFORE_THE_SESSION[case]
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    if scene == "{chain}":
        scene = str(_chain_scene(tmp_path, MAX_JOINTS + 1))
    monkeypatch.chdir(tmp_path)  # the default folder, runs/..., would be here
    listen, peer = free_udp_ports(2)
    # (a case's own --peer comes after _serve's: argparse keeps the last)
    flags = [f.format(tmp=tmp_path, listen=listen) for f in flags]
    before = snapshot(tmp_path)
    code, text, seconds = _serve(scene, side, listen, peer, "--wait", str(WAIT), *flags)
    assert code == 2, text
    for name in names:
        assert name in text, (name, text)
    assert "Traceback" not in text
    assert seconds < WAIT / 3, seconds
    assert snapshot(tmp_path) == before


def _sender(port: int, to: int, seconds: float, *, joints: int = 1, master: bool = True,
            x=lambda k: 0.0, clock=time.monotonic) -> threading.Thread:
    """A peer in a thread: a ``Peer`` on ``port`` sending to ``to`` at 1 kHz for
    ``seconds`` (x from ``x(k)`` on every joint; ``clock`` stamps its sends), draining what
    comes back; the thread's ``.peer`` is the Peer, its stats after."""
    peer = Peer(("127.0.0.1", port), ("127.0.0.1", to), joints=joints, master=master,
                clock=clock)

    def run():
        end = time.monotonic() + seconds
        k = 0
        with peer:
            while time.monotonic() < end:
                value = x(k)
                row = value if joints == 1 else [value] * joints
                zero = 0.0 if joints == 1 else [0.0] * joints
                peer.send(row, zero, zero)
                peer.poll()
                k += 1
                time.sleep(0.001)

    thread = threading.Thread(target=run, daemon=True)
    thread.peer = peer
    thread.start()
    return thread


@pytest.mark.parametrize("case", ["both masters", "both slaves", "another joint count",
                                  "another address", "nothing"])
def test_a_peer_whose_packets_are_all_refused_is_named_by_the_cause(case, tmp_path,
                                                                    monkeypatch):
    # The Peer counts each refused datagram by its reason; the message says which (and
    # what to change), not "no packet from it": that is for a peer that sent nothing.
    monkeypatch.chdir(tmp_path)
    listen, peer_port, other = free_udp_ports(3)
    side, scene, names = "slave", "contact_wall", []
    if case == "both masters":
        side, names = "master", ["came from a master", "both sides are masters"]
        thread = _sender(peer_port, listen, 4.0, master=True)
    elif case == "both slaves":
        names = ["came from a slave", "both sides are slaves"]
        thread = _sender(peer_port, listen, 4.0, master=False)
    elif case == "another joint count":
        scene, names = "planar2_wall", ["held 1 joint where this side's arms have 2",
                                        "differ in joint count"]
        thread = _sender(peer_port, listen, 4.0, joints=1)
    elif case == "another address":  # it sends from `other`, --peer says peer_port
        names = [f"came from 127.0.0.1:{other}", "not from the peer's address"]
        thread = _sender(other, listen, 4.0)
    else:
        names, thread = ["no packet from it", "nothing arrived"], None
    before = snapshot(tmp_path)
    code, text, seconds = _serve(scene, side, listen, peer_port, "--wait", "1.5",
                                 "--out", str(tmp_path / "o"))
    if thread is not None:
        thread.join(10)
    assert code == 2, text
    # said as itself: not as a folder the system refused to write (the wait is inside
    # the output folder's block, and PeerError is an OSError)
    assert text.startswith(f"mj-teleop: error: --peer 127.0.0.1:{peer_port}: no packet "
                           "from it in --wait = 1.5 s"), text
    for name in names:
        assert name in text, (name, text)
    if thread is not None:
        assert "datagrams refused" in text and "nothing arrived" not in text
    assert seconds < 10
    assert snapshot(tmp_path) == before


def test_a_peer_commanding_x_beyond_runs_bound_stops_the_side_as_a_divergence(
        tmp_path, monkeypatch):
    # Well-formed packets: x = 0 for 50 packets, then x = 1e12 rad (50, not 500: at a
    # load average of 11 on 2 cores the sending thread got 222 packets out in the 4 s
    # served, and the bad one never came).  Before, the slave's
    # command K_s * 1e12 went past 1e10, MuJoCo zeroed it ("bad ctrl") and the run went
    # on to exit 0, status ok.  Now it stops at the first tick holding x_m_T beyond run's
    # bound (1e3 rad) as run stops: exit 3, status "diverged" naming it, every row kept
    # before that tick finite and holding x = 0, and everything it sent finite.
    monkeypatch.chdir(tmp_path)
    listen, peer_port = free_udp_ports(2)
    thread = _sender(peer_port, listen, 6.0, x=lambda k: 0.0 if k < 50 else 1e12)
    out = tmp_path / "served"
    code, text, _ = _serve("contact_wall", "slave", listen, peer_port, "--duration", "4",
                           "--timeout", "2", "--offset", "0", "--out", str(out))
    thread.join(10)
    assert code == 3, text
    assert "diverged: at t = " in text and "x_m_T = 1000000000000.0" in text
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "diverged" and "x_m_T = 1000000000000.0" in status["message"]
    scene, traj = runfolder.load_run(out)
    assert 0 < len(traj) < 4000 and not traj.complete
    for name, col in traj.columns.items():
        assert np.isfinite(np.asarray(col, dtype=float)).all(), name
    assert np.all(traj.x_m_T == 0.0)
    t = np.load(out / "telemetry.npz")
    assert len(t["tick_held_x"]) == len(traj) and np.all(t["tick_held_x"] == 0.0)
    stats = thread.peer.stats
    assert stats.accepted > 0 and sum(stats.dropped.values()) == 0  # no NaN came back


def test_metrics_json_is_json_whatever_the_peers_clock_says(tmp_path, monkeypatch):
    # A peer whose clock reads -1.7e308 s: with --offset 0 each one-way delay is about
    # 1.7e308 s and their mean overflows to infinity, which json.dumps wrote as
    # `Infinity` (not JSON).  The file parses with a strict reader; the delays that no
    # float holds are null.  (And the run itself is not disturbed: exit 0.)
    monkeypatch.chdir(tmp_path)
    listen, peer_port = free_udp_ports(2)
    thread = _sender(peer_port, listen, 5.0, clock=lambda: -1.7e308)
    out = tmp_path / "served"
    code, text, _ = _serve("contact_wall", "slave", listen, peer_port, "--duration", "1",
                           "--timeout", "2", "--offset", "0", "--out", str(out))
    thread.join(10)
    assert code == 0, text

    def refuse(constant):
        raise AssertionError(f"metrics.json holds {constant}")

    m = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
    assert m["one_way_delay_mean_m2s"] is None
    assert m["packets_m2s"] > 0



def test_a_listen_address_in_use_is_said_as_itself_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    listen = taken.getsockname()[1]
    before = snapshot(tmp_path)
    with taken:
        code, text, seconds = _serve("contact_wall", "slave", listen, free_udp_ports(1)[0],
                                     "--wait", str(WAIT), "--out", str(tmp_path / "o"))
    assert code == 2, text
    assert text.startswith(f"mj-teleop: error: listen address 127.0.0.1:{listen}: cannot "
                           "bind: "), text
    assert "(EADDRINUSE)" in text and seconds < WAIT / 3
    assert snapshot(tmp_path) == before


def test_a_signal_while_waiting_for_the_peer_writes_nothing(tmp_path):
    # The folder is entered before the wait (its lock and temporary beside it): SIGTERM
    # while waiting takes them back, and the parents made for --out n1/n2/o too.
    listen, peer = free_udp_ports(2)
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    before = snapshot(tmp_path)
    proc = subprocess.Popen(
        [sys.executable, "-m", "mj_teleop.cli", "serve", "contact_wall", "--side", "slave",
         "--listen", f"127.0.0.1:{listen}", "--peer", f"127.0.0.1:{peer}", "--wait",
         str(WAIT), "--out", "n1/n2/o", "--no-plot"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + WAIT
        while not (tmp_path / "n1" / "n2").exists() and time.monotonic() < end:
            time.sleep(0.05)  # the lock's parents: it is in the folder's block, waiting
        assert (tmp_path / "n1" / "n2").exists()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    assert "nothing was written" in err
    assert snapshot(tmp_path) == before


def _held_state(joints: int, x: float) -> tuple:
    if joints == 1:
        return (x, 0.0, 0.0)
    return (np.full(joints, x), np.zeros(joints), np.zeros(joints))


# (scene, joints, where both arms start: the held master at rest there; overrides; the
# bad packet's x; what the stop names).  The ctrl case on planar2 would need a stiffness
# (K_s x > 1e10 with x < 1e3) its 1 ms tick cannot hold: it diverges at once.
STOPS = {
    # the held x itself past run's bound on x_m_T (1e3 rad)
    "held x, one joint": ("contact_wall", 1, 0.0, [], 1e12, ["x_m_T = 1000000000000.0",
                                                             "beyond 1000"]),
    "held x, planar2": ("planar2_wall", 2, 0.6, [], 1e12, ["x_m_T = [1000000000000.0, ",
                                                           "beyond 1000"]),
    # x within it, but K_s x past MuJoCo's 1e10, where it would zero the ctrl
    "ctrl, one joint": ("contact_wall", 1, 0.0, ["controller.K_s=1e8"], 999.0,
                        ["ctrl of slave_motor = ", "beyond 1e+10"]),
}


@pytest.mark.parametrize("case", list(STOPS), ids=list(STOPS))
def test_a_served_side_stops_where_run_would_at_the_tick_of_the_bad_packet(case):
    # Replayed (no socket): 300 ticks holding the master at rest, then the bad packet.
    # Both loops (one joint, and arrays a joint) stop at tick 300 exactly, the rows
    # before it kept, all finite, and nothing non-finite sent.
    from mj_teleop.scene import load_scene
    from mj_teleop.serve import ReplayLink, run_side

    scene, joints, rest, overrides, x, names = STOPS[case]
    s = load_scene(scene, ["sim.duration=1.0", *overrides])
    n, k = s.sim.n_steps, 300
    states = [_held_state(joints, rest)] * k + [_held_state(joints, x)] * (n - k)
    link = ReplayLink(states, np.arange(n), np.zeros(n))
    result = run_side(s, "slave", link, realtime=False)
    assert result.stopped.startswith(f"diverged: at t = {k * s.sim.tick:.6g} s: "), \
        result.stopped
    for name in names:
        assert name in result.stopped, (name, result.stopped)
    traj = result.trajectory
    assert len(traj) == k and not traj.complete
    for name, col in traj.columns.items():
        assert np.isfinite(np.asarray(col, dtype=float)).all(), name
    assert all(np.isfinite(np.asarray(f, dtype=float)).all() for p in link.sent for f in p)


def test_a_mujoco_warning_in_a_served_step_stops_the_side_there():
    # Every value in its bounds, the ctrl too (9e9 < 1e10), but an arm of 0.01 kg m^2:
    # MuJoCo warns of its acceleration (9e11 > 1e10) and would reset the state; run stops
    # on any MuJoCo warning, and so does the served side, at that tick.
    from mj_teleop.scene import load_scene
    from mj_teleop.serve import ReplayLink, run_side

    s = load_scene("contact_wall", ["sim.duration=1.0", "controller.K_s=1e7",
                                    "plant.m_s=0.01"])
    n, k = s.sim.n_steps, 200
    link = ReplayLink([(0.0, 0.0, 0.0)] * k + [(900.0, 0.0, 0.0)] * (n - k), np.arange(n),
                      np.zeros(n))
    result = run_side(s, "slave", link, realtime=False)
    assert result.stopped.startswith(f"diverged: at t = {k * s.sim.tick:.6g} s: MuJoCo "
                                     "warning: Nan, Inf or huge value in QACC"), result.stopped
    assert len(result.trajectory) == k
