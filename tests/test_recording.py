"""Rerun recordings (recording.py): the file verifies and holds every signal and the 3D scene.

Checked by reading the .rrd back with rerun's own CLI (``rerun rrd verify``,
``rerun rrd print``), run with its analytics switched off in a private config
folder: nothing is sent, no viewer, no port.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from conftest import console_script  # noqa: E402

from mj_teleop import cli  # noqa: E402
from mj_teleop import recording as record  # noqa: E402
from mj_teleop.trajectory import COLUMNS, Trajectory  # noqa: E402

RERUN = console_script("rerun")
pytestmark = pytest.mark.skipif(RERUN is None, reason="the rerun CLI (rerun-sdk) is not installed")
RUN = ["run", "contact_wall", "--set", "sim.duration=3.0", "-q"]
_CHUNK = re.compile(r"with (\d+) rows .* - (/\S*) - data columns: \[(.*)\]")


def contents(path: Path, env: dict[str, str]) -> dict[str, dict[str, int]]:
    """Entity path -> component -> rows, from ``rerun rrd print`` (recording store only)."""
    out = subprocess.run([RERUN, "rrd", "print", str(path)], env=env, capture_output=True,
                         text=True, timeout=60, check=True).stdout
    recording = out[out.index("Recording"):]  # the blueprint store comes first
    found: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for rows, entity, cols in _CHUNK.findall(recording):
        for col in cols.split():
            found[entity][col] += int(rows)
    return found


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run")
    rc = cli.main([*RUN, "--out", str(out), "--rrd", "--video", "--width", "160",
                   "--height", "90"])
    assert rc == 0
    return out


@pytest.mark.slow
def test_rrd_verifies(run_dir, rerun_env):
    r = subprocess.run([RERUN, "rrd", "verify", str(run_dir / "run.rrd")], env=rerun_env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_every_signal_is_a_series_with_every_tick(run_dir, rerun_env):
    n = len(Trajectory.load(run_dir / "trajectory.npz"))
    found = contents(run_dir / "run.rrd", rerun_env)
    for c in COLUMNS[1:]:
        entity = "/" + record.signal_path(c)
        assert found[entity]["Scalars:scalars"] == n, entity


def test_the_3d_scene_and_the_video_are_there(run_dir, rerun_env):
    n = len(Trajectory.load(run_dir / "trajectory.npz"))
    found = contents(run_dir / "run.rrd", rerun_env)
    for side in ("master", "slave"):
        for child in ("link", "ghost"):
            e = found[f"/world/{side}/{child}"]
            assert e["Mesh3D:vertex_positions"] == 1
            assert e["Transform3D:quaternion"] == n
        assert found[f"/world/{side}"]["Transform3D:translation"] == 1
    assert found["/world/wall_mount/plate"]["Boxes3D:half_sizes"] == 1
    assert found["/world/wall_mount/plate"]["Transform3D:translation"] == n
    assert found["/world/contact_force"]["Arrows3D:vectors"] == n
    assert found["/scene"]["TextDocument:text"] == 1
    assert found["/video"]["AssetVideo:blob"] == 1
    assert found["/video"]["VideoFrameReference:timestamp"] == 90  # 3 s at 30 fps
    expected = {"/" + p for p in record.entity_paths(video=True)}
    assert expected <= set(found)


def test_rrd_without_video_has_no_video_entity(tmp_path, rerun_env):
    rc = cli.main([*RUN, "--out", str(tmp_path), "--rrd"])
    assert rc == 0
    assert not (tmp_path / "run.mp4").exists()
    found = contents(tmp_path / "run.rrd", rerun_env)
    assert "/video" not in found
    assert "/signals/force/f_e_hat" in found


def test_unwritable_rrd_path_exits_2_and_writes_nothing(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc = cli.main([*RUN, "--out", str(tmp_path / "out"), "--rrd", str(blocker / "x.rrd")])
    assert rc == 2
    assert "is not a folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
