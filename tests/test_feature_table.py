"""The feature table of issue 30 ("one answer for every arm"), kept as a test: each of
``FEATURES`` on each of ``ARMS`` (the paper's single-link pair, planar2, OpenArm, a
user's three-joint MJCF pair, and unlike arms in task space: planar2_planar3, issue 32),
one cell a test, on short runs.

A cell works (exit 0 and what the feature writes, read back and checked) or refuses
clearly at start (``REFUSED``: exit 2, the reason named, no output folder left).  Only
tdpa's linear analysis refuses on every arm alike: tdpa's passivity controller has no
linear model (section 4's two-port needs one).  In task space two more refuse, by design
(``TASK_REFUSED``): ``--map`` (it varies a joint's two-port, and the arms meet at their
tools, not joint by joint) and a user's own law through ``mt.run`` (a law a joint; the
task layer runs the scene's kind per axis).  Each cell checks what the feature
makes, not how well: the numbers themselves are checked against closed forms and
MuJoCo elsewhere (``test_own_loop``, ``test_identify*``, ``test_jointed*``, ...).
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from conftest import SCENES_DIR, run_cli, tutorials_damped, wait_until_bound

import mj_teleop as mt
from mj_teleop import runfolder
from mj_teleop.bridge import free_udp_ports

ROOT = SCENES_DIR.parent
#: The four arms: a scene each, and its short run (a push from 0.1 s, held).
ARMS = {
    "paper_pair": "contact_wall",
    "planar2": str(SCENES_DIR / "planar2_wall.toml"),
    "openarm": str(SCENES_DIR / "openarm_table.toml"),
    "arm3": str(ROOT / "tests" / "data" / "arm3" / "arm3_wall.toml"),
    "task": str(SCENES_DIR / "planar2_planar3.toml"),
}
SHORT = ("sim.duration=0.6", "human.t_start=0.1")
#: The cells that refuse, on every arm: (feature, the reason's pattern).
REFUSED = {"analyze_tdpa": r"tdpa.*no linear model"}
#: What refuses in task space besides (``ARMS["task"]``): the feature and its reason.
TASK_REFUSED = {"analyze_map": r"arms.coupling = 'task': --map varies",
                "python_api": r"arms.coupling = 'task'"}


def _sets(*items: str) -> list[str]:
    return [a for s in (*SHORT, *items) for a in ("--set", s)]


def _frames(path: Path) -> list[np.ndarray]:
    import av

    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def _joints(arm: str) -> int:
    """The arm's paired joints (1: the single-link pair; in task space the master's)."""
    from mj_teleop.scene.blocks import arm_model

    scene = mt.load_scene(ARMS[arm])
    return arm_model(scene).n_m if scene.arms.jointed else 1


def _entries(arm: str) -> int:
    """What the arm's packet, identification and maps hold an entry of: its paired joints,
    or in task space its task axes."""
    scene = mt.load_scene(ARMS[arm])
    return len(scene.arms.task_axes) if scene.arms.task else _joints(arm)


class Cell(NamedTuple):
    """A cell's command (``argv``: ``ARM`` the scene, ``OUT`` the output folder, ``RUN``
    a finished run folder of the arm) and what it must have written (``check``)."""

    argv: tuple[str, ...]
    check: str


def _run_ok(out: Path, joints: int) -> None:
    assert {p.name for p in out.iterdir()} >= {"metrics.json", "scene.toml", "status.json",
                                               "trajectory.npz"}
    scene, traj = runfolder.load_run(out)
    assert traj.complete and len(traj) == scene.sim.n_logged
    assert traj.joints == joints
    for c in traj.columns:
        assert np.isfinite(np.asarray(traj[c], dtype=float)).all(), c
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics and all(v is None or isinstance(v, (int, float, str)) for v in
                           metrics.values())


def _video_ok(path: Path, width: int, height: int) -> None:
    frames = _frames(path)
    assert frames and frames[0].shape == (height, width, 3)
    assert (frames[-1].astype(int).sum(axis=2) > 30).mean() > 0.01  # something is drawn


W, H = 640, 480  # the split layout's panels need a width of at least 640
FEATURES = {
    "run": Cell(("run", "ARM", "--out", "OUT", "-q", *_sets()), "run"),
    "video_split": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot", "--video",
                         "--width", str(W), "--height", str(H), "--fps", "5",
                         *_sets()), "video"),
    "video_3d_top": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot", "--video",
                          "--video-layout", "3d", "--camera", "top", "--width", "320",
                          "--height", "240", "--fps", "5", *_sets()), "video"),
    "rerun": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot", "--rrd", *_sets()),
                  "rrd"),
    "plot_run_dir": Cell(("plot", "RUN", "--out", "OUT/plot.png"), "png"),
    "render_run_dir": Cell(("render", "RUN", "--video", "OUT/run.mp4", "--rrd",
                            "OUT/run.rrd", "--width", str(W), "--height", str(H), "--fps",
                            "5"), "render"),
    "analyze": Cell(("analyze", "ARM", "--out", "OUT", *_sets()), "analyze"),
    "analyze_map": Cell(("analyze", "ARM", "--out", "OUT", "--map", "--map-points", "3",
                         *_sets()), "map"),
    "analyze_at": Cell(("analyze", "ARM", "--out", "OUT", "--at", "0.5", *_sets()),
                       "analyze"),
    "analyze_tdpa": Cell(("analyze", "ARM", "--out", "OUT",
                          *_sets("controller.kind=tdpa")), "refused"),
    "identify": Cell(("identify", "ARM", "--out", "OUT", "--w-min", "6", "--w-max", "12",
                      "--lines", "2", "--periods", "2", *_sets()), "identify"),
    "sweep": Cell(("sweep", "ARM", "--out", "OUT", "-q", "--jobs", "1", "--grid",
                   "channel.T1=0.05,0.1", *_sets()), "sweep"),
    "compare": Cell(("compare", "ARM", "--out", "OUT", "--kinds", "smc,pd",
                     *_sets()), "compare"),
    "serve": Cell(("serve",), "serve"),
    "pd": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                *_sets("controller.kind=pd")), "run"),
    "four_channel": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                          *_sets("controller.kind=four_channel")), "run"),
    "wave": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                  *_sets("controller.kind=wave")), "run"),
    "tdpa": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                  *_sets("controller.kind=tdpa")), "run"),
    "jitter_loss": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot", *_sets(
        "channel.model=jitter", "channel.distribution=pareto", "channel.jitter=0.01",
        "channel.shape=1.5", "channel.ge_p=0.05", "channel.ge_r=0.2")), "run"),
    "trace": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot", *_sets(
        "channel.model=trace", 'channel.trace=["wan_gamma_1", "wan_gamma_2"]')), "run"),
    "substeps": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                      *_sets("sim.control_dt=CONTROL_DT")), "run"),
    "log_every": Cell(("run", "ARM", "--out", "OUT", "-q", "--no-plot",
                       *_sets("sim.log_every=5")), "run"),
    "python_api": Cell((), "api"),
}


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory) -> dict[str, Path]:
    """A finished run folder of each arm (the plot and render cells read one)."""
    out = {}
    for arm, scene in ARMS.items():
        folder = tmp_path_factory.mktemp("runs") / arm
        code, _, err = run_cli(["run", scene, "--out", str(folder), "-q", *_sets()])
        assert code == 0, err
        out[arm] = folder
    return out


def _serve_cell(arm: str, out: Path) -> None:
    """A served slave over UDP on loopback, fed by the example peer for its 1 s."""
    serve_port, peer_port = free_udp_ports(2)
    joints, entries = _joints(arm), _entries(arm)
    served = subprocess.Popen(
        [sys.executable, "-m", "mj_teleop.cli", "serve", ARMS[arm], "--side", "slave",
         "--listen", f"127.0.0.1:{serve_port}", "--peer", f"127.0.0.1:{peer_port}",
         "--offset", "0", "--out", str(out), "--no-plot", "--duration", "1",
         "--timeout", "2.0", "--wait", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_until_bound(serve_port)
        peer = subprocess.run(
            [sys.executable, str(ROOT / "examples" / "udp_peer.py"), "--listen",
             f"127.0.0.1:{peer_port}", "--peer", f"127.0.0.1:{serve_port}", "--duration",
             "3", "--joints", str(entries), "--amplitude", "0.1"],
            capture_output=True, text=True, timeout=120)
        _, err = served.communicate(timeout=120)
    finally:
        served.kill()
    assert served.returncode == 0, err
    assert peer.returncode == 0, peer.stderr
    scene, traj = runfolder.load_run(out)
    assert runfolder.read_status(out)["command"] == "serve"
    assert traj.joints == joints and len(traj) > 0
    assert np.isfinite(np.asarray(traj["x_s"], dtype=float)).all()


def _api_cell(arm: str) -> None:
    """The tutorial's own law through ``mt.run``, on this arm: a column a joint."""
    scene = mt.load_scene(ARMS[arm], list(SHORT))
    Damped = tutorials_damped()
    traj = mt.run(scene, controllers=(Damped(0.85, 0.45), Damped(0.85, 0.45)))
    assert traj.complete and traj.joints == _joints(arm)
    assert np.isfinite(traj.x_s).all() and np.abs(traj.x_s - traj.x_s[0]).max() > 0


def _control_dt(arm: str) -> str:
    return repr(5 * mt.load_scene(ARMS[arm]).sim.dt)


@pytest.mark.slow
@pytest.mark.parametrize("arm", list(ARMS))
@pytest.mark.parametrize("feature", list(FEATURES))
def test_a_feature_works_or_refuses_at_start_on_every_arm(feature, arm, run_dirs,
                                                         tmp_path):
    cell = FEATURES[feature]
    out = tmp_path / "out"
    refused = REFUSED.get(feature) or (TASK_REFUSED.get(feature) if arm == "task" else None)
    if cell.check == "api" and refused:
        with pytest.raises(mt.errors.ArgumentError, match=refused):
            _api_cell(arm)
        return None
    if cell.check == "api":
        return _api_cell(arm)
    if cell.check == "serve":
        return _serve_cell(arm, out)
    if feature in ("plot_run_dir", "render_run_dir"):
        out.mkdir()
        run = tmp_path / "run"
        shutil.copytree(run_dirs[arm], run)
    else:
        run = None
    argv = [a.replace("ARM", ARMS[arm]).replace("OUT", str(out))
            .replace("CONTROL_DT", _control_dt(arm)) for a in cell.argv]
    argv = [str(run) if a == "RUN" else a for a in argv]
    code, stdout, stderr = run_cli(argv)
    if refused:
        assert code == 2 and re.search(refused, stderr), stderr
        assert "Traceback" not in stderr and not out.exists()
        return
    assert code == 0, stderr
    joints, entries = _joints(arm), _entries(arm)
    if cell.check == "run":
        _run_ok(out, joints)
    elif cell.check == "video":
        _run_ok(out, joints)
        size = (W, H) if feature == "video_split" else (320, 240)
        _video_ok(out / "run.mp4", *size)
    elif cell.check == "rrd":
        _run_ok(out, joints)
        assert (out / "run.rrd").stat().st_size > 1000
    elif cell.check == "png":
        assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    elif cell.check == "render":
        _video_ok(out / "run.mp4", W, H)
        assert (out / "run.rrd").stat().st_size > 1000
    elif cell.check in ("analyze", "map"):
        assert "stable" in stdout.lower() or "verdict" in stdout.lower(), stdout
        assert runfolder.read_status(out)["command"] == "analyze"
        assert json.loads((out / "stability.json").read_text(encoding="utf-8"))
        if cell.check == "map":
            maps = list(out.rglob("map.npz"))
            assert len(maps) == entries, maps
    elif cell.check == "identify":
        assert runfolder.read_status(out)["command"] == "identify"
        # what it simulates, said before it starts: two experiments a joint, each one
        # settling and two analysed periods of 2 pi / 6 rad/s (whole ticks)
        period = round(2 * np.pi / 6 / mt.load_scene(ARMS[arm]).sim.tick) \
            * mt.load_scene(ARMS[arm]).sim.tick
        assert (f"{2 * entries} experiments of {round(3 * period, 9):g} s simulated"
                in stderr)
        report = json.loads((out / "identify.json").read_text(encoding="utf-8"))
        assert len(report.get("joints", [report])) == entries
        assert np.load(out / "identify.npz")["w"].size > 0
    elif cell.check == "sweep":
        with open(out / "sweep.csv", encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
        assert [r["status"] for r in rows] == ["ok", "ok"], rows
    elif cell.check == "compare":
        assert runfolder.read_status(out)["command"] == "compare"
        assert any(out.glob("*.png")), list(out.iterdir())
    else:  # pragma: no cover - a cell without a check
        raise AssertionError(f"no check for {cell.check!r}")
