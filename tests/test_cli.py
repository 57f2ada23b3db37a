"""The command line: ``mj-teleop run`` outputs, exit codes 0/2/3, and ``--help``."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest
from conftest import assert_names_its_build, console_script, run_cli

from mj_teleop.cli import main
from mj_teleop.scene import load_scene
from mj_teleop.trajectory import COLUMNS, Trajectory

DURATION, DT = 3.0, 0.001  # long enough for the slave to reach the wall in contact_wall
METRICS = ("pos_err_rms_free", "pos_err_rms_contact", "f_h_est_err_rms", "f_e_est_err_rms",
           "force_reflection_err_rms", "contact_fraction")


@pytest.fixture(scope="module")
def contact_run(tmp_path_factory):
    """One ``mj-teleop run contact_wall`` shared by the tests that read its outputs."""
    out = tmp_path_factory.mktemp("cli") / "run1"  # does not exist yet: run creates it
    code, stdout, stderr = run_cli(["run", "contact_wall", "--out", str(out),
                                    "--set", f"sim.duration={DURATION}", "-q"])
    return code, out, stdout, stderr


def test_run_writes_trajectory_metrics_and_scene(contact_run):
    code, out, stdout, stderr = contact_run
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "scene.toml",
                                                    "status.json", "trajectory.npz"]
    status = json.loads((out / "status.json").read_text(encoding="utf-8"))
    assert status["status"] == "ok" and status["command"] == "run"
    assert status["files"] == ["metrics.json", "plot.png", "scene.toml", "trajectory.npz"]
    assert_names_its_build(status)
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    n = round(DURATION / DT)
    with np.load(out / "trajectory.npz", allow_pickle=False) as z:
        assert set(COLUMNS) <= set(z.files)
        for c in COLUMNS:
            assert z[c].shape == (n,), c
        assert bool(z["complete"])
        np.testing.assert_allclose(z["t"], np.arange(n) * DT, rtol=0, atol=1e-12)
        assert z["contact"].dtype == bool and z["contact"].any() and not z["contact"].all()
        for c in COLUMNS:
            assert np.all(np.isfinite(z[c].astype(float))), c
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    for key in METRICS:
        assert isinstance(metrics[key], float) and math.isfinite(metrics[key]), key
    assert 0.0 < metrics["contact_fraction"] < 1.0
    # The scene written is the scene that ran.
    assert load_scene(out / "scene.toml") == load_scene(
        "contact_wall", [f"sim.duration={DURATION}"])


def test_run_prints_the_summary_table(contact_run):
    code, out, stdout, _ = contact_run
    assert code == 0
    assert "mj-teleop run contact_wall" in stdout
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    table = {line.split(None, 1)[0]: line.split(None, 1)[1] for line in stdout.splitlines()
             if line.startswith("  ") and len(line.split(None, 1)) == 2}
    assert set(metrics) <= set(table)
    for key, value in metrics.items():
        if isinstance(value, (bool, str)):  # contact_settles, contact_verdict(_why)
            assert table[key] == str(value), key
        elif value is not None:
            assert float(table[key]) == pytest.approx(value, rel=1e-3, abs=1e-6), key
    assert f"wrote {out}/trajectory.npz" in stdout


def test_main_prints_to_sys_stdout(tmp_path, capsys):
    code = main(["run", "free_motion", "--out", str(tmp_path / "o"), "--set",
                 "sim.duration=0.2", "-q"])
    assert code == 0
    out = capsys.readouterr().out
    assert "mj-teleop run free_motion" in out and "pos_err_rms_free" in out


def rerun(contact_run, tmp_path):
    _, out, _, _ = contact_run
    code, _, stderr = run_cli(["run", str(out / "scene.toml"), "--out", str(tmp_path / "run2"),
                               "-q"])
    assert code == 0, stderr
    return out / "trajectory.npz", tmp_path / "run2" / "trajectory.npz"


def test_written_scene_reproduces_every_column_bit_for_bit(contact_run, tmp_path):
    first, second = rerun(contact_run, tmp_path)
    with np.load(first) as a, np.load(second) as b:
        assert a.files == b.files
        for c in COLUMNS:
            assert a[c].dtype == b[c].dtype and a[c].tobytes() == b[c].tobytes(), c
        # The embedded scenes are the same scene (their header comments name the source).
        strip = lambda s: "\n".join(x for x in str(s).splitlines() if not x.startswith("#"))  # noqa: E731
        assert strip(a["scene_toml"]) == strip(b["scene_toml"])


def test_written_scene_reproduces_trajectory_npz_bytes(contact_run, tmp_path):
    first, second = rerun(contact_run, tmp_path)
    assert first.read_bytes() == second.read_bytes()


# ---------------------------------------------------------------------------
# Bad input: exit 2, the message names the file and the field, nothing written
# ---------------------------------------------------------------------------

BAD = {
    "unknown key": ("[wall]\nstifness = 10.0\n", [], "wall.stifness",
                    "did you mean 'wall.stiffness'"),
    "wrong type": ('[channel]\nT1 = "fast"\n', [], "channel.T1", "expected a number"),
    "negative delay": ("[channel]\nT2 = -0.1\n", [], "channel.T2", ">= 0"),
    "delay not whole ticks": ("[channel]\nT1 = 0.0005\n", [], "channel.T1",
                              "whole number of sim.dt"),
    "theta = 1": ("[controller]\ntheta_s = 1.0\n", [], "controller.theta_s", "[0, 1)"),
    "theta < 0": ("[controller]\ntheta_m = -0.1\n", [], "controller.theta_m", "[0, 1)"),
    "m = 0": ("[plant]\nm_s = 0.0\n", [], "plant.m_s", "> 0"),
    "m < 0": ("[plant]\nm_m = -1.0\n", [], "plant.m_m", "> 0"),
    "L_h = 0": ("[controller]\nL_h = 0.0\n", [], "controller.L_h", "> 0"),
    "link length = 0": ("[plant]\nlink_length = 0.0\n", [], "plant.link_length", "> 0"),
    "dt = 0": ("[sim]\ndt = 0.0\n", [], "sim.dt", "> 0"),
    "missing trace": ('[human]\nprofile = "trace"\nfile = "nowhere.csv"\n', [], "human.file",
                      "nowhere.csv"),
    "bad trace rows": ('[human]\nprofile = "trace"\nfile = "bad.csv"\n', [], "human.file",
                       "not numbers"),
    "bad --set value": ("[sim]\nduration = 1.0\n", ["channel.T1=-0.25"], "channel.T1", ">= 0"),
    "--set unknown key": ("[sim]\nduration = 1.0\n", ["sim.durration=1.0"], "sim.durration",
                          "did you mean 'sim.duration'"),
    "--set syntax": ("[sim]\nduration = 1.0\n", ["channel.T1"], "--set 'channel.T1'",
                     "section.key=value"),
}


@pytest.mark.parametrize("text, overrides, field, detail", BAD.values(), ids=BAD.keys())
def test_bad_scene_exits_2_and_writes_nothing(write_scene, tmp_path, text, overrides, field,
                                              detail):
    (tmp_path / "bad.csv").write_text("0,0\n1,x\n", encoding="utf-8")
    path = write_scene(text)
    out = tmp_path / "out"
    argv = ["run", str(path), "--out", str(out), "-q"]
    for item in overrides:
        argv += ["--set", item]
    code, stdout, stderr = run_cli(argv)
    assert code == 2
    assert str(path) in stderr and field in stderr and detail in stderr, stderr
    assert not out.exists()
    assert stdout == ""


def test_unknown_scene_name_exits_2_listing_the_shipped_scenes(tmp_path, scenes_dir):
    out = tmp_path / "out"
    code, _, stderr = run_cli(["run", "contact_wal", "--out", str(out), "-q"])
    assert code == 2
    choices = ", ".join(sorted(p.stem for p in scenes_dir.glob("*.toml")))
    assert "contact_wal" in stderr and f"shipped scenes: {choices}" in stderr, stderr
    assert not out.exists()


def test_bad_override_of_a_shipped_scene_names_its_file(tmp_path):
    # The shipped file is the installed package's copy (site-packages after
    # ``pip install .``, the repository's scenes/ in an editable install).
    from mj_teleop.scene import resolve_scene_path

    out = tmp_path / "out"
    code, _, stderr = run_cli(["run", "free_motion", "--out", str(out), "--set",
                               "controller.theta_m=1.5", "-q"])
    assert code == 2
    shipped = resolve_scene_path("free_motion")
    assert shipped.name == "free_motion.toml" and shipped.is_file()
    assert str(shipped) in stderr and "controller.theta_m" in stderr
    assert not out.exists()


def test_out_that_is_a_file_exits_2(tmp_path):
    out = tmp_path / "taken"
    out.write_text("not a folder", encoding="utf-8")
    code, _, stderr = run_cli(["run", "free_motion", "--out", str(out), "--set",
                               "sim.duration=0.1", "-q"])
    assert code == 2 and f"--out {out}" in stderr
    assert out.read_text(encoding="utf-8") == "not a folder"


def test_usage_error_exits_2():
    code, _, stderr = run_cli(["run", "--no-such-flag"])
    assert code == 2 and "--no-such-flag" in stderr


# ---------------------------------------------------------------------------
# Divergence: exit 3, the time and the signal named, the trajectory kept
# ---------------------------------------------------------------------------
#
# The master's observer believes an inertia m̂_m far ABOVE the true m_m.  The
# discrete observer (observer.py) adds β m̂ (v_{k+1} - v_k) to f̂ every tick, and
# the controller feeds -θ f̂ back into the torque (eq. 22), which changes v by
# -θ f̂ dt / m_eff the next tick (m_eff = m + dt (B + c): MuJoCo's implicit
# damping).  With m̂ = m the two cancel; with m̂ ≫ m the loop gain per tick is
# about (1 - α) θ m̂ / m_eff and the loop has a real eigenvalue below -1: the
# master's velocity and f̂_h flip sign and grow every tick until v_m passes
# simulate.LIMITS["v"].  (A nominal m̂ far BELOW m does not diverge: the
# effective inertia m - θ (m - m̂) stays positive.)  ``growth_eigenvalue`` is the
# linearised map of (v_m, f̂_h), neglecting the slow position and delayed terms;
# for these numbers it is -2.38 and the threshold is m̂ ≈ 0.56 kg·m² (~300 m).

DIVERGING = """
[sim]
dt = 0.001
duration = 1.0
[plant]
m_m = 0.0018
c_m = 0.002
m_s = 0.0018
c_s = 0.002
[channel]
T1 = 0.1
T2 = 0.1
[controller]
kind = "smc"
K_m = 0.85
B_m = 0.45
K_s = 0.85
B_s = 0.45
L_h = 12.0
L_e = 12.0
K1 = 0.1
K2 = 0.1
theta_m = 0.6
theta_s = 0.6
phi = 0.001
[controller.nominal]
m_m = {m_hat}
c_m = 0.002
m_s = 0.0018
c_s = 0.002
[human]
kind = "force"
profile = "step"
value = 0.1
t_start = 0.2
[wall]
enabled = false
"""


def growth_eigenvalue(m, c, B, L, theta, m_hat, c_hat, dt):
    """The eigenvalue of largest modulus of the per-tick map of (v_m, f̂_h)."""
    alpha = math.exp(-L * dt)
    beta = (1 - alpha) / dt
    m_eff = m + dt * (B + c)
    p, q = 1 - dt * (B + c) / m_eff, -dt * theta / m_eff  # v' = p v + q f̂
    r = (1 - alpha) * (c_hat + B) + beta * m_hat          # f̂' = α f̂ + (1-α)(ĉ v' - u) + β m̂ Δv
    A = np.array([[p, q], [r * p - beta * m_hat, alpha + (1 - alpha) * theta + r * q]])
    eig = np.linalg.eigvals(A)
    return eig[np.argmax(np.abs(eig))]


def test_diverging_run_exits_3_and_keeps_the_trajectory(write_scene, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working folder
    path = write_scene(DIVERGING.format(m_hat=1.0))
    out = tmp_path / "out"
    code, _, stderr = run_cli(["run", str(path), "--out", str(out), "-q"])
    assert code == 3, stderr
    traj = Trajectory.load(out / "trajectory.npz")
    assert not traj.complete
    assert 0 < len(traj) < 1000
    for c in COLUMNS:
        assert np.all(np.isfinite(traj[c].astype(float))), c
    assert not (out / "metrics.json").exists()
    assert load_scene(out / "scene.toml") == load_scene(path)
    # The message names the time (that of the first sample not kept) and the signal.
    t_bad = len(traj) * 0.001
    assert f"t = {t_bad:.6g} s" in stderr and "v_m = " in stderr, stderr
    assert 0.2 < t_bad < 0.3  # after the step at 0.2 s, within a hundred ticks
    # The physics: v_m flips sign every tick and grows by the predicted eigenvalue.
    lam = growth_eigenvalue(m=0.0018, c=0.002, B=0.45, L=12.0, theta=0.6, m_hat=1.0,
                            c_hat=0.002, dt=0.001)
    assert lam.real < -2.0 and abs(lam.imag) < 1e-12
    v = traj["v_m"][-10:]
    np.testing.assert_allclose(v[1:] / v[:-1], lam.real, rtol=2e-3)
    assert abs(v[-1]) > 1e4


def test_below_the_threshold_the_same_scene_runs(write_scene, tmp_path):
    lam = growth_eigenvalue(m=0.0018, c=0.002, B=0.45, L=12.0, theta=0.6, m_hat=0.4,
                            c_hat=0.002, dt=0.001)
    assert abs(lam) < 1.0
    path = write_scene(DIVERGING.format(m_hat=0.4))
    code, _, stderr = run_cli(["run", str(path), "--out", str(tmp_path / "out"), "-q"])
    assert code == 0, stderr


# ---------------------------------------------------------------------------
# Help
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"]])
def test_help_exits_0(argv):
    code, stdout, _ = run_cli(argv)
    assert code == 0 and "usage: mj-teleop" in stdout


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"]])
def test_console_script_help_exits_0(argv):
    exe = console_script("mj-teleop")
    if exe is None:
        pytest.skip("the mj-teleop console script is not on PATH")
    proc = subprocess.run([exe, *argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "usage: mj-teleop" in proc.stdout


@pytest.mark.parametrize(("command", "argv"), [
    ("run", ["-q", "--no-plot"]), ("analyze", ["--points", "20"])])
def test_the_out_help_names_the_folder_the_command_writes_by_default(command, argv,
                                                                       tmp_path, monkeypatch):
    # issue 30: analyze's --out help named runs/<scene name> where it wrote
    # runs/<scene name>-analyze (identify's and serve's likewise: one suffix now gives
    # both the help and the folder, _common.add_scene_arguments)
    import re

    from mj_teleop.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices[command]
    action = next(a for a in sub._actions if "--out" in a.option_strings)
    shown = re.fullmatch(r"output folder \(default: runs/<scene name>(.*)\)", action.help)
    assert shown, action.help
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli([command, "contact_wall", *argv, "--set", "sim.duration=1.0"])
    assert code == 0, err
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [f"contact_wall{shown.group(1)}"]


@pytest.mark.parametrize(("scene", "overrides"), [
    ("contact_wall_trace", ["sim.duration=2.0"]),
    ("contact_wall", ["sim.duration=2.0", "controller.kind=wave"])])
def test_the_run_header_describes_the_channel_that_ran(scene, overrides, tmp_path):
    # issue 30: over a trace the header said "T1 = 0.1 s" while the held delays reached
    # 0.14 s, and it gave theta to kinds that have none
    argv = ["run", scene, "-q", "--no-plot", "--out", str(tmp_path / "r")]
    code, stdout, err = run_cli([*argv, *(a for kv in overrides for a in ("--set", kv))])
    assert code == 0, err
    header = stdout.splitlines()[0]
    traj = Trajectory.load(tmp_path / "r" / "trajectory.npz")
    if scene == "contact_wall_trace":
        m2s, s2m = traj["delay_m2s"], traj["delay_s2m"]
        assert (f"trace, delay mean/max m→s {m2s.mean():.3g}/{m2s.max():.3g} s, "
                f"s→m {s2m.mean():.3g}/{s2m.max():.3g} s") in header
        assert "T1 = " not in header and "theta = (0.6, 0.6)" in header
    else:
        assert "T1 = 0.1 s, T2 = 0.1 s" in header and "theta" not in header
