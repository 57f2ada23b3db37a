"""A single-link run folder written before the pair moved onto the one loop reads as
before (issue 29): ``tests/data/run_5c625cf`` is ``mj-teleop run contact_wall --set
sim.duration=2.0 --set human.t_start=0.2 --no-plot`` at 5c625cf (the single-link float
loop and its ``Plant``, mujoco 4.1.0 + numpy 2.4.6), left as that version wrote it.

It loads with its 1-D columns and today's names, its scene runs again to its arrays
(within 1e-12 of each column's peak: the loop moved only by the order of its sums), and
it plots and renders.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli

import mj_teleop as mt
from mj_teleop import runfolder

FOLDER = Path(__file__).resolve().parent / "data" / "run_5c625cf"
#: The deleted loop's columns within this of their peak (issue 29's bound).
TOLERANCE = 1e-12
#: Zero to rounding in both: the slave's estimate before contact (test_one_plant's).
ZERO = 1e-15


def test_a_folder_written_at_5c625cf_loads_and_its_scene_reruns_to_its_arrays():
    scene, traj = runfolder.load_run(FOLDER)
    assert not scene.arms.jointed and traj.joints == 1
    assert set(traj.columns) == set(mt.COLUMNS)
    assert all(np.asarray(traj[c]).ndim == 1 for c in traj.columns)
    assert traj.contact.sum() == 601  # the slave meets the wall in it
    again = mt.run(scene)
    assert set(again.columns) == set(traj.columns) and set(again.packets) == set(traj.packets)
    for name in traj.columns:
        a, b = np.asarray(traj[name]), np.asarray(again[name])
        assert a.shape == b.shape, name
        if a.dtype.kind != "f":
            np.testing.assert_array_equal(a, b, err_msg=name)
        elif np.abs(a).max() >= ZERO or np.abs(b).max() >= ZERO:
            assert np.abs(a - b).max() <= TOLERANCE * np.abs(a).max(), name
    for name, packets in traj.packets.items():
        np.testing.assert_array_equal(packets, again.packets[name], err_msg=name)


@pytest.mark.slow
def test_a_folder_written_at_5c625cf_plots_and_renders(tmp_path):
    import av

    run = tmp_path / "run"
    shutil.copytree(FOLDER, run)
    code, _, err = run_cli(["plot", str(run), "--out", str(tmp_path / "plot.png")])
    assert code == 0, err
    assert (tmp_path / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run_cli(["render", str(run), "--video", str(tmp_path / "run.mp4"),
                            "--width", "640", "--height", "480", "--fps", "5"])
    assert code == 0, err
    with av.open(str(tmp_path / "run.mp4")) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == 10 and frames[0].shape == (480, 640, 3)  # 2 s at 5 frames/s
    assert (frames[-1].astype(int).sum(axis=2) > 30).mean() > 0.01  # something is drawn
