"""The run as data: save/load round trip, deterministic bytes, exports, and pure imports."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop.errors import DependencyNotInstalled
from mj_teleop.trajectory import COLUMNS, UNITS, Trajectory


@pytest.fixture(scope="module")
def traj() -> Trajectory:
    return mt.run(mt.load_scene("contact_wall", ["sim.duration=2.0"]))


def test_save_load_round_trips_exactly_and_bytes_depend_on_data_only(traj, tmp_path):
    a, b = traj.save(tmp_path / "a.npz"), traj.save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    back = Trajectory.load(a)
    assert back.scene_toml == traj.scene_toml and back.complete
    for c in COLUMNS:
        np.testing.assert_array_equal(back[c], traj[c])
        assert back[c].dtype == traj[c].dtype


def test_log_every_keeps_every_nth_tick_of_the_same_run(traj):
    sparse = mt.run(mt.load_scene("contact_wall", ["sim.duration=2.0", "sim.log_every=7"]))
    assert len(sparse) == -(-2000 // 7)
    np.testing.assert_array_equal(sparse.t, np.arange(0, 2000, 7) * 0.001)
    for c in COLUMNS:
        np.testing.assert_array_equal(sparse[c], traj[c][::7], err_msg=c)


def test_to_pandas_is_the_columns_indexed_by_t_with_units(traj):
    df = traj.to_pandas()
    assert df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), traj.t)
    assert list(df.columns) == list(COLUMNS[1:])
    for c in COLUMNS[1:]:
        np.testing.assert_array_equal(df[c].to_numpy(), traj[c])
    assert df.attrs["units"] == UNITS and df.attrs["units"]["f_e"] == "N*m"
    assert df.attrs["complete"] is True and df.attrs["scene_toml"] == traj.scene_toml


def test_to_xarray_is_one_variable_per_signal_on_t(traj):
    ds = traj.to_xarray()
    np.testing.assert_array_equal(ds["t"].to_numpy(), traj.t)
    for c in COLUMNS[1:]:
        np.testing.assert_array_equal(ds[c].to_numpy(), traj[c])
        assert ds[c].attrs["units"] == UNITS[c]
        assert ds[c].dims == ("t",)


def test_exports_without_the_extra_name_the_extra(traj, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name in ("pandas", "xarray"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    monkeypatch.delitem(sys.modules, "pandas", raising=False)
    monkeypatch.delitem(sys.modules, "xarray", raising=False)
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'mj-teleop\[export\]'"):
        traj.to_pandas()
    with pytest.raises(DependencyNotInstalled, match=r"xarray.*mj-teleop\[export\]"):
        traj.to_xarray()


def test_run_loads_mujoco_on_first_use():
    code = ("import sys, mj_teleop as mt; assert 'mujoco' not in sys.modules; "
            "mt.run(mt.load_scene('contact_wall', ['sim.duration=0.01', "
            "'human.t_start=0.0'])); assert 'mujoco' in sys.modules")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_packets_round_trip_and_incomplete_packets_are_refused(tmp_path):
    from mj_teleop.errors import RunFolderError
    from mj_teleop.trajectory import PACKET_ARRAYS

    jit = mt.run(mt.load_scene("contact_wall_jitter", ["sim.duration=1.0"]))
    back = Trajectory.load(jit.save(tmp_path / "j.npz"))
    assert set(back.packets) == set(PACKET_ARRAYS)
    for k in PACKET_ARRAYS:
        np.testing.assert_array_equal(back.packets[k], jit.packets[k])
        assert back.packets[k].dtype == jit.packets[k].dtype
    assert back["fresh_m2s"].dtype == bool and back["fresh_m2s"].any()
    partial = {k: v for k, v in jit.packets.items() if k != "packet_fate_s2m"}
    with pytest.raises(ValueError, match="packets must hold"):
        Trajectory(columns=jit.columns, packets=partial)
    with np.load(tmp_path / "j.npz") as z:
        arrays = {k: z[k] for k in z.files if k != "packet_fate_s2m"}
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(RunFolderError, match="packet arrays are incomplete"):
        Trajectory.load(tmp_path / "bad.npz")


def test_save_makes_missing_folders_and_removes_them_when_the_write_fails(traj, tmp_path,
                                                                          monkeypatch):
    import mj_teleop.trajectory as trajectory

    out = traj.save(tmp_path / "a" / "b" / "t.npz")
    np.testing.assert_array_equal(Trajectory.load(out).x_s, traj.x_s)

    def full_disk(path, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(trajectory, "atomic_write_bytes", full_disk)
    with pytest.raises(OSError, match="No space"):
        traj.save(tmp_path / "c" / "d" / "t.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
