"""A user's controller package, found by its entry point and run from a scene file.

``examples/pos_force`` is a small installable package declaring
``mj_teleop.controllers: pos_force``.  Instead of pip-installing it, the test
puts its source and a ``.dist-info`` with the same ``entry_points.txt`` on the
path: ``importlib.metadata`` finds the entry point exactly as it finds an
installed one.  The physics is checked against the architecture's closed-form
steady state: in held contact the master balances f_h = k_f f_e.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop import controllers
from mj_teleop.errors import SceneError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pos_force"
SCENE = EXAMPLE / "pos_force.toml"


@pytest.fixture
def plugin_path(tmp_path, monkeypatch) -> list[str]:
    """The example's source and a dist-info declaring its entry point, on sys.path."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text(encoding="utf-8"))
    eps = project["project"]["entry-points"]["mj_teleop.controllers"]
    info = tmp_path / "mj_teleop_pos_force-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mj-teleop-pos-force\n"
                                   "Version: 0.1.0\n", encoding="utf-8")
    (info / "entry_points.txt").write_text(
        "[mj_teleop.controllers]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()),
        encoding="utf-8")
    paths = [str(EXAMPLE / "src"), str(tmp_path)]
    for p in paths:
        monkeypatch.syspath_prepend(p)
    monkeypatch.setattr(controllers, "_plugins", None)  # rediscover entry points
    yield paths
    controllers._plugins = None


def test_entry_point_kind_runs_from_a_scene_file_with_its_own_keys(plugin_path):
    assert "pos_force" in controllers.specs()
    scene = mt.load_scene(SCENE)
    assert scene.controller.kind == "pos_force"
    assert scene.controller.options.force_gain == 1.0
    traj = mt.run(scene)
    # Held contact, settled (10-12 s): the master's equilibrium is f_h = k_f f_e (its
    # local damping vanishes at rest), with f_e MuJoCo's contact torque; the slave's
    # PD holds x_m - x_s = f_e / K_s.
    held = (traj.t > 10.0) & (traj.t < 12.0)
    assert traj.contact[held].all()
    k_f, K_s = scene.controller.options.force_gain, scene.controller.K_s
    np.testing.assert_allclose(k_f * traj.f_e[held], traj.f_h[held], rtol=0.01)
    np.testing.assert_allclose(traj.x_m[held] - traj.x_s[held], traj.f_e[held] / K_s,
                               rtol=0.01)
    # The resolved scene writes the architecture's keys and loads back equal.
    again = mt.load_scene(SCENE.parent / "pos_force.toml")
    assert mt.to_toml(again) == mt.to_toml(scene) and "force_gain = 1.0" in mt.to_toml(scene)


def test_entry_point_kind_keys_are_validated_by_its_config(plugin_path):
    with pytest.raises(SceneError, match=r"unknown key 'controller\.force_gian'.*force_gain"):
        mt.load_scene(SCENE, ["controller.force_gian=2.0"])
    with pytest.raises(SceneError, match=r"force_gain = -1\.0: must be >= 0"):
        mt.load_scene(SCENE, ["controller.force_gain=-1.0"])
    with pytest.raises(SceneError, match=r"controller\.force_gain = 'x': expected a number"):
        mt.load_scene(SCENE, ["controller.force_gain='x'"])


def test_a_kind_that_is_not_installed_is_refused_naming_the_kinds():
    with pytest.raises(SceneError, match=r"controller\.kind = 'pos_force': must be one of smc, pd"):
        mt.load_scene(SCENE)


@pytest.mark.slow
def test_the_cli_runs_and_renders_the_user_kind(plugin_path, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [*plugin_path, os.environ.get("PYTHONPATH", "")]), MUJOCO_GL="egl")
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "mj_teleop.cli", "run", str(SCENE), "--out", str(out), "-q",
           "--set", "sim.duration=2.0", "--video", "--width", "320", "--height", "180"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "trajectory.npz").is_file() and (out / "run.mp4").stat().st_size > 0


@pytest.mark.slow
def test_analyze_says_it_has_no_linear_model_and_identify_still_measures_it(plugin_path,
                                                                             tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [*plugin_path, os.environ.get("PYTHONPATH", "")]))
    base = [sys.executable, "-m", "mj_teleop.cli"]
    proc = subprocess.run([*base, "analyze", str(SCENE), "--out", str(tmp_path / "a")],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 2 and "has no linear model" in proc.stderr, proc.stderr
    assert not (tmp_path / "a").exists()
    out = tmp_path / "i"
    proc = subprocess.run([*base, "identify", str(SCENE), "--out", str(out), "--w-min", "0.5",
                           "--w-max", "5", "--lines", "5", "--periods", "2"],
                          capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    import json

    summary = json.loads((out / "identify.json").read_text())
    assert summary["model"] == "none"
    assert all(summary[h]["max_abs_db_error"] is None for h in ("h11", "h21", "h12", "h22"))
    with np.load(out / "identify.npz") as z:
        h, w = z["h_measured"], z["w"]
    assert np.all(np.isfinite(h))
    # The slave is a plain PD on the delayed master position, as in pd, so its column of
    # the two-port is pd's: h21 = -C_s e^{-sT1} / (Z_s + C_s) (Fig. 7's model).
    from mj_teleop.analysis import hybrid_matrix
    from mj_teleop.scene import load_scene
    from mj_teleop.scene.blocks import twoport_params

    scene = load_scene(SCENE)
    h21 = hybrid_matrix(1j * w, twoport_params(scene), "pd")[:, 1, 0]
    ratio = h[:, 1, 0] / h21
    assert np.all(np.abs(20 * np.log10(np.abs(ratio))) < 1.0), ratio
    assert np.all(np.abs(np.degrees(np.angle(ratio))) < 5.0), ratio
