"""What a run of arms with many joints (``[arms] model = "planar2"``) writes and exports:
``mj-teleop run``'s folder, the trajectory's round trip and its xarray/pandas views, the
per-joint metrics recomputed from the columns with numpy, the plot's lines, ``sweep``
and ``compare`` on such a scene, and the commands that refuse it (exit 2, nothing
written).

One CLI run (1 s) is shared.  The plate is moved to 0.36 m (the shipped 0.46 m is met
after 3.3 s) and the push starts at once, so the slave is in contact for most of it
and the contact metrics are numbers, not nulls.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from conftest import SCENES_DIR, run_cli

import mj_teleop as mt
from mj_teleop import metrics
from mj_teleop.scene import load_scene
from mj_teleop.trajectory import ARM_COLUMNS, COLUMNS, JOINT_COLUMNS, UNITS, Trajectory

SCENE = str(SCENES_DIR / "planar2_wall.toml")
ARM3 = SCENES_DIR.parent / "tests" / "data" / "arm3" / "arm3_wall.toml"
JOINTS = 2  # planar2: shoulder, elbow
SHORT = ["sim.duration=1.0", "arms.wall_position=[0.36, 0.0, 0.1]", "human.t_start=0.0"]
CARTESIAN = ("tip_m", "tip_s", "f_tip_h", "f_tip_e")


def overrides(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


@pytest.fixture(scope="module")
def jointed_run(tmp_path_factory):
    """``mj-teleop run planar2_wall`` for 1 s: (exit code, folder, stdout, stderr)."""
    out = tmp_path_factory.mktemp("jointed") / "run"
    code, stdout, stderr = run_cli(["run", SCENE, "--out", str(out), "-q", *overrides(SHORT)])
    return code, out, stdout, stderr


@pytest.fixture(scope="module")
def traj(jointed_run) -> Trajectory:
    code, out, _, stderr = jointed_run
    assert code == 0, stderr
    return Trajectory.load(out / "trajectory.npz")


def test_run_writes_the_trajectory_the_metrics_and_the_plot(jointed_run):
    code, out, stdout, stderr = jointed_run
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "plot.png", "scene.toml",
                                                    "status.json", "trajectory.npz"]
    status = json.loads((out / "status.json").read_text(encoding="utf-8"))
    assert status["status"] == "ok" and status["command"] == "run"
    png = (out / "plot.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (900, 1296)  # 7.5 x 10.8 in at 120 dpi: five panels
    assert re.search(r"\n  per joint +j0 +j1\n", stdout) and "f_tip_e_peak" in stdout
    assert re.search(r"\n  pos_err_rms +\S+ +\S+\n", stdout)
    assert load_scene(out / "scene.toml").arms.model == "planar2"


def test_the_npz_holds_the_two_dimensional_columns_and_load_round_trips_them(jointed_run,
                                                                             traj, tmp_path):
    _, out, _, _ = jointed_run
    n = 1000
    assert len(traj) == n and traj.joints == JOINTS and traj.complete
    with np.load(out / "trajectory.npz", allow_pickle=False) as z:  # an independent reader
        for c in (*COLUMNS, *ARM_COLUMNS):
            want = ((n, JOINTS) if c in JOINT_COLUMNS or c in ("h_m", "h_s")
                    else (n, 3) if c in CARTESIAN else (n,))
            assert z[c].shape == want, c
            assert traj[c].dtype == z[c].dtype
            np.testing.assert_array_equal(traj[c], z[c], err_msg=c)
    again = traj.save(tmp_path / "again.npz")
    assert again.read_bytes() == (out / "trajectory.npz").read_bytes()
    back = Trajectory.load(again)
    for c in (*COLUMNS, *ARM_COLUMNS):
        np.testing.assert_array_equal(back[c], traj[c], err_msg=c)


def test_the_slave_meets_the_wall_in_the_shared_run(traj):
    assert 0.5 < np.mean(traj.contact) < 1.0
    assert np.linalg.norm(traj.f_tip_e, axis=1).max() > 1.0  # N
    # The operator's force is the ramp along arms.push = +x: 5 N after 0.5 s.
    np.testing.assert_allclose(traj.f_tip_h[-1], [5.0, 0.0, 0.0], rtol=0, atol=1e-12)


def rms(x: np.ndarray) -> float:
    return math.sqrt(sum(float(v) ** 2 for v in x) / len(x))


def test_per_joint_metrics_are_the_columns_recomputed(jointed_run, traj):
    _, out, _, _ = jointed_run
    m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert m == metrics.compute(traj)  # the file is compute's (JSON keeps a float exactly)
    c = traj.contact
    err = traj.x_m - traj.x_s
    for i in range(JOINTS):
        assert m[f"pos_err_rms_j{i}"] == pytest.approx(rms(err[:, i]), rel=1e-12)
        assert m[f"pos_err_final_j{i}"] == err[-1, i]
        assert m[f"f_h_est_err_rms_j{i}"] == pytest.approx(
            rms(traj.f_h[:, i] - traj.f_h_hat[:, i]), rel=1e-12)
        assert m[f"f_e_est_err_rms_j{i}"] == pytest.approx(
            rms(traj.f_e[:, i] - traj.f_e_hat[:, i]), rel=1e-12)
        assert m[f"f_e_peak_j{i}"] == max(abs(float(v)) for v in traj.f_e[:, i])
        assert m[f"x_s_max_j{i}"] == max(float(v) for v in traj.x_s[:, i])
        assert m[f"f_h_final_j{i}"] == traj.f_h[-1, i]
        assert m[f"f_e_final_j{i}"] == traj.f_e[-1, i]
    # Over the norm across the joints: sqrt(mean_k |e_k|^2) = sqrt(sum_i rms_i^2).
    for key, e, mask in (("pos_err_rms_free", err, ~c), ("pos_err_rms_contact", err, c),
                         ("f_e_est_err_rms", traj.f_e - traj.f_e_hat, np.ones_like(c)),
                         ("force_reflection_err_rms", traj.f_h - traj.f_e, c)):
        want = math.sqrt(sum(rms(e[mask, i]) ** 2 for i in range(JOINTS)))
        assert m[key] == pytest.approx(want, rel=1e-12), key
    assert m["contact_fraction"] == pytest.approx(np.count_nonzero(c) / len(c), rel=1e-15)
    assert m["f_e_peak"] == pytest.approx(max(math.hypot(*row) for row in traj.f_e), rel=1e-15)
    for col in ("f_tip_e", "f_tip_h"):
        size = [math.sqrt(sum(float(v) ** 2 for v in row)) for row in traj[col]]
        assert m[f"{col}_peak"] == pytest.approx(max(size), rel=1e-15)
        assert m[f"{col}_final"] == pytest.approx(size[-1], rel=1e-15)
    assert m["f_tip_h_final"] == pytest.approx(5.0, rel=1e-15)
    # The channel energy: minus the work of the law's torques, summed over the joints.
    work = sum(float(traj.u_m[k] @ (traj.x_m[k + 1] - traj.x_m[k])
                     + traj.u_s[k] @ (traj.x_s[k + 1] - traj.x_s[k])) for k in range(len(c) - 1))
    assert m["channel_energy_final"] == pytest.approx(-work, rel=1e-9)
    assert metrics.channel_energy_from_rows(traj)[-1] == pytest.approx(-work, rel=1e-12)
    rates = [m[f"contact_growth_rate_j{i}"] for i in range(JOINTS)]
    fitted = [r for r in rates if r is not None]
    assert m["contact_growth_rate"] == (max(fitted) if fitted else None)
    assert m["contact_settles"] == all(r < 0 for r in fitted)
    for gone in ("x_s_max", "pos_err_final", "f_h_final", "f_e_final"):  # per joint only
        assert gone not in m


def test_a_joint_column_of_its_own_gives_that_joints_single_link_numbers(traj):
    # Joint 1 as a single-link trajectory: the per-joint metrics are its own metrics.
    cols = {c: (traj[c][:, 1] if c in JOINT_COLUMNS else traj[c]) for c in COLUMNS}
    single = metrics.compute(Trajectory(columns=cols))
    jointed = metrics.compute(traj)
    assert jointed["pos_err_final_j1"] == single["pos_err_final"]
    assert jointed["f_e_peak_j1"] == single["f_e_peak"]
    assert jointed["x_s_max_j1"] == single["x_s_max"]
    assert jointed["f_e_est_err_rms_j1"] == single["f_e_est_err_rms"]
    assert jointed["contact_growth_rate_j1"] == single["contact_growth_rate"]
    assert jointed["contact_fraction"] == single["contact_fraction"]


def test_the_summary_table_prints_every_jointed_metric_once(traj):
    # a metric a line, then the per-joint ones as a table: a line a name, a column a joint
    # (issue 30: OpenArm's 7 joints printed 97 lines)
    import re

    m = metrics.compute(traj)
    lines = metrics.summary_table(m).splitlines()
    split = [line.split()[0] for line in lines].index("per")
    per_joint = [k for k in m if re.fullmatch(r".+_j\d+", k)]
    assert [line.split()[0] for line in lines[:split]] == [k for k in m if k not in per_joint]
    assert lines[split].split() == ["per", "joint", *(f"j{i}" for i in range(JOINTS))]
    printed = {}
    for line in lines[split + 1:]:
        name, *cells = line.split()
        assert len(cells) == JOINTS, line
        printed.update({f"{name}_j{i}": c for i, c in enumerate(cells)})
    assert set(printed) == set(per_joint) and len(lines) == split + 1 + len(per_joint) // JOINTS
    for k, text in printed.items():
        if m[k] is None:
            assert text == "-", k
        else:
            assert float(text) == pytest.approx(m[k], rel=1e-4, abs=1e-6), k


def test_to_xarray_puts_the_joint_columns_on_a_joint_dimension(traj):
    pytest.importorskip("xarray")
    ds = traj.to_xarray()
    assert dict(ds.sizes) == {"t": len(traj), "joint": JOINTS, "axis": 3}
    np.testing.assert_array_equal(ds["joint"].to_numpy(), np.arange(JOINTS))
    assert list(ds["axis"].to_numpy()) == ["x", "y", "z"]
    for c in (*COLUMNS[1:], *ARM_COLUMNS):
        want = (("t", "joint") if c in JOINT_COLUMNS or c in ("h_m", "h_s")
                else ("t", "axis") if c in CARTESIAN else ("t",))
        assert ds[c].dims == want, c
        np.testing.assert_array_equal(ds[c].to_numpy(), traj[c], err_msg=c)
        assert ds[c].attrs["units"] == UNITS[c]
    np.testing.assert_array_equal(ds["x_s"].sel(joint=1).to_numpy(), traj.x_s[:, 1])
    np.testing.assert_array_equal(ds["f_tip_e"].sel(axis="z").to_numpy(), traj.f_tip_e[:, 2])


def test_to_pandas_is_long_on_t_and_joint(traj):
    pytest.importorskip("pandas")
    df = traj.to_pandas()
    assert list(df.index.names) == ["t", "joint"] and len(df) == JOINTS * len(traj)
    for i in range(JOINTS):
        one = df.xs(i, level="joint")
        np.testing.assert_array_equal(one.index.to_numpy(), traj.t)
        for c in (*JOINT_COLUMNS, "h_m", "h_s"):
            np.testing.assert_array_equal(one[c].to_numpy(), traj[c][:, i], err_msg=c)
        for c in ("wall_x", "contact", "channel_energy", "delay_m2s"):
            np.testing.assert_array_equal(one[c].to_numpy(), traj[c], err_msg=c)
        for c in CARTESIAN:
            for a, axis in enumerate("xyz"):
                np.testing.assert_array_equal(one[f"{c}_{axis}"].to_numpy(), traj[c][:, a])
    assert df.attrs["units"]["f_tip_e_x"] == "N" and df.attrs["units"]["x_m"] == "rad"
    assert df.attrs["scene_toml"] == traj.scene_toml


def test_the_plot_draws_a_line_a_joint_and_the_tip_forces(jointed_run, traj):
    from mj_teleop.plot import JOINT_COLOURS, decimate_minmax, plot_run

    _, out, _, _ = jointed_run
    fig = plot_run(traj, load_scene(out / "scene.toml"))
    axes = fig.axes
    assert len(axes) == 5
    assert [len(ax.lines) for ax in axes] == [4 * JOINTS, 2 * JOINTS, 2 * JOINTS, 2 * JOINTS, 2]
    bins = int(fig.get_figwidth() * fig.dpi)
    for k, (col, i) in enumerate((c, i) for c in ("x_m", "x_s", "x_m_T", "x_s_T")
                                 for i in range(JOINTS)):
        line = axes[0].lines[k]
        np.testing.assert_array_equal(line.get_ydata(), decimate_minmax(traj.t, traj[col][:, i],
                                                                        bins)[1])
        assert line.get_color() == JOINT_COLOURS[i]
    f_tip_e = np.linalg.norm(traj.f_tip_e, axis=1)
    assert axes[4].lines[1].get_ydata().max() == f_tip_e.max()
    assert axes[4].get_ylabel() == "force (N)"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["joint 0", "joint 1"]


def test_plot_redraws_a_jointed_run_folder(jointed_run, tmp_path):
    _, out, _, _ = jointed_run
    code, _, stderr = run_cli(["plot", str(out), "--out", str(tmp_path / "again.png")])
    assert code == 0, stderr
    assert (tmp_path / "again.png").read_bytes() == (out / "plot.png").read_bytes()


def short_scene_args(seconds: float = 0.3) -> list[str]:
    return overrides([f"sim.duration={seconds}", *SHORT[1:]])


def test_sweep_runs_a_jointed_scene_and_tabulates_its_joint_metrics(tmp_path):
    out = tmp_path / "sw"
    code, _, stderr = run_cli(["sweep", SCENE, "--grid", "controller.K_m=20,40", "--jobs", "1",
                               "--out", str(out), "-q", *short_scene_args()])
    assert code == 0, stderr
    import csv

    with open(out / "sweep.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for r, k in zip(rows, ("20", "40"), strict=True):
        scene = load_scene(SCENE, ["sim.duration=0.3", *SHORT[1:], f"controller.K_m={k}"])
        from mj_teleop import simulate

        m = metrics.compute(simulate.run(scene))
        for key in ("pos_err_rms_j0", "f_e_peak_j1", "f_tip_e_peak", "pos_err_rms_free"):
            assert float(r[key]) == m[key], key


def test_metric_names_of_mixed_points_hold_each_key_once():
    from mj_teleop.sweep import metric_names

    single, jointed = metric_names(), metric_names([JOINTS])
    assert "pos_err_rms_j1" in jointed and "x_s_max" not in jointed
    both = metric_names([0, JOINTS])
    assert len(both) == len(set(both)) and set(both) == set(single) | set(jointed)


def test_a_sweep_of_a_one_joint_mjcf_pair_tabulates_every_metric_its_run_has(tmp_path):
    # issue 30: a one-joint MJCF pair's sweep took the single-link pair's metric names
    # (n = 1): four metrics came out None and the per-joint and tip ones were dropped.
    # The paper's pair written as a user's MJCF (paper_pair) is such a pair.
    from mj_teleop import simulate
    from mj_teleop.paper_pair import as_mjcf_pair
    from mj_teleop.sweep import sweep

    scene = as_mjcf_pair(mt.load_scene("contact_wall", ["sim.duration=3.0"]), tmp_path)
    m = metrics.compute(simulate.run(scene))
    result = sweep(scene, {"channel.T1": [0.1]})
    (row,) = result.rows
    assert row["status"] == "ok"
    assert [k for k in m if k in row] == list(m), set(m) - set(row)
    for key, value in m.items():
        if value is None:
            assert row[key] in (None, ""), key
        elif isinstance(value, float):
            assert float(row[key]) == value, key


def test_compare_runs_each_kind_on_every_joint(tmp_path):
    out = tmp_path / "cmp"
    code, stdout, stderr = run_cli(["compare", SCENE, "--kinds", "smc,pd", "--out", str(out),
                                    *short_scene_args()])
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["compare.csv", "compare.md",
                                                    "compare_planar2_wall.png", "status.json"]
    from mj_teleop.compare import compare

    result = compare([SCENE], ["smc", "pd"], ["sim.duration=0.3", *SHORT[1:]])
    assert [r["status"] for r in result.rows] == ["ok", "ok"]
    assert all(isinstance(r["pos_err_rms_free"], float) for r in result.rows)
    fig = result.figure("planar2_wall")
    assert len(fig.axes[0].lines) == 2 * JOINTS  # x_m, x_s: a line a joint
    assert [ln.get_label() for ln in fig.axes[0].lines] == ["x_m j0", "x_m j1", "x_s j0",
                                                            "x_s j1"]
    # a colour a joint, a style a signal, one legend for the figure outside every panel
    # (issue 30: OpenArm's 28 entries a panel's legend, repeated colours, over the data)
    lines = fig.axes[0].lines
    assert lines[0].get_color() == lines[2].get_color() != lines[1].get_color()
    assert (lines[0].get_linestyle(), lines[2].get_linestyle()) == ("-", "--")
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    box = fig.legends[0].get_window_extent(renderer)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        "j0", "j1", "x_m, f_h", "x_s, f_e"]
    assert not any(box.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes)


def test_analyze_of_jointed_arms_writes_the_linearised_loops_verdict(tmp_path):
    # analyze runs the scene and linearises where the push is held (its end, or --at);
    # stability.json holds what jointed_analysis says there.
    from mj_teleop.jointed_analysis import analysis_tick, jointed_verdict

    code, stdout, _ = run_cli(["analyze", SCENE, "--at", "9.0", "--out", str(tmp_path / "a")])
    assert code == 0
    result = json.loads((tmp_path / "a" / "stability.json").read_text())
    scene = mt.load_scene(SCENE)
    traj = mt.run(scene)
    k = analysis_tick(scene, traj, 9.0)
    assert result["at"] == traj.t[k] == 9.0
    assert analysis_tick(scene, traj) == len(traj) - 1  # the push never released: the end
    verdict = jointed_verdict(scene, traj, k)
    assert result["grows"] is verdict.grows is False and result["contact"] is True
    assert result["oscillation"] == [verdict.oscillation.real, verdict.oscillation.imag]
    assert "settles" in stdout and f"{verdict.oscillation.real:+.3g} 1/s" in stdout
    # each joint as section 4's two-port: its arms M_ii and damping read here from
    # MuJoCo's model at the start (mj_fullM, dof_damping), the hybrid matrix (29) the
    # closed form's at the folder's own frequencies
    import mujoco

    from mj_teleop.analysis import hybrid_matrix
    from mj_teleop.simulate_jointed import arm_plant

    plant = arm_plant(scene, visuals=False)
    plant.begin()  # the run's start pose
    m, d = plant.model, mujoco.MjData(plant.model)
    d.qpos[:] = plant.data.qpos
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    assert [j["name"] for j in result["joints"]["each"]] == ["slave_shoulder", "slave_elbow"]
    assert result["joints"]["model"] == "smc"
    for i, joint in enumerate(result["joints"]["each"]):
        folder = tmp_path / "a" / joint["folder"]
        assert folder.name == f"{i}-{joint['name']}"
        info = json.loads((folder / "stability.json").read_text())
        p = info["params"]
        for side, ids in (("m", plant.dofs_m), ("s", plant.dofs_s)):
            dof = ids[i]
            assert p[f"m_{side}"] == pytest.approx(M[dof, dof], rel=1e-12)
            assert p[f"c_{side}"] == pytest.approx(m.dof_damping[dof], rel=1e-12)
        h = np.load(folder / "hybrid.npz")
        tp = mt.analysis.TwoPortParams(**p, options=scene.controller.options)
        np.testing.assert_allclose(np.stack([h["h11"], h["h12"], h["h21"], h["h22"]], -1),
                                   hybrid_matrix(1j * h["w"], tp, "smc").reshape(-1, 4),
                                   rtol=1e-9)
        assert joint["absolutely_stable"] == info["absolutely_stable"]
    assert result["joints"]["n_joint_free_growth"] == pytest.approx(0.183, abs=0.01)
    assert "the 2-joint free loop" in stdout


def test_analyze_of_jointed_arms_refuses_a_kind_without_a_linear_model_before_running(
        tmp_path, monkeypatch):
    # tdpa has no linear model: refused at start (exit 2, nothing written), as on the
    # single-link pair; --model gives each joint's two-port, and the linearised loop says
    # why it has no verdict without running the scene (no run is made)
    from mj_teleop import simulate

    def no_run(scene):
        raise AssertionError("analyze ran the scene")

    monkeypatch.setattr(simulate, "run_or_diverged", no_run)
    base = [a for kv in [*SHORT, 'controller.kind="tdpa"'] for a in ("--set", kv)]
    code, _, stderr = run_cli(["analyze", SCENE, *base, "--out", str(tmp_path / "a"),
                               "--points", "50"])
    assert code == 2 and not (tmp_path / "a").exists()
    assert "controller.kind = 'tdpa': this architecture has no linear model" in stderr
    code, _, stderr = run_cli(["analyze", SCENE, *base, "--model", "pd", "--out",
                               str(tmp_path / "b"), "--points", "50"])
    assert code == 0, stderr
    result = json.loads((tmp_path / "b" / "stability.json").read_text())
    assert result["joints"]["model"] == "pd"
    assert len(list((tmp_path / "b" / "joints").iterdir())) == JOINTS
    assert result["grows"] is None and "tdpa" in result["reason"]  # no n-joint loop for it
    assert result["at"] is None and result["scene"] == "planar2_wall"


@pytest.mark.parametrize("flags, match", [
    (["--map", "--map-x", "plant.m_m"],
     r"--map-x = 'plant\.m_m': on arms with many joints \(arms\.model = 'planar2'\) each "
     r"joint's arm is MuJoCo's"),
    (["--at", "12.0"], r"--at = 12\.0: must be a time of the run, from 0 to below "
                       r"sim\.duration = 12 s"),
])
def test_analyze_refuses_what_jointed_arms_cannot_take(flags, match, tmp_path):
    code, _, stderr = run_cli(["analyze", SCENE, *flags, "--out", str(tmp_path / "a")])
    assert code == 2 and re.search(match, stderr), stderr
    assert not (tmp_path / "a").exists()


def test_analyze_at_linearises_the_single_link_pair_there_too(tmp_path):
    # --at on the paper's pair: 1 s into contact_wall, before the slave meets the wall,
    # the loop is linearised there (in free motion); out of the run, refused
    code, stdout, stderr = run_cli(["analyze", "contact_wall", "--at", "1.0", "--points", "40",
                                    "--out", str(tmp_path / "a")])
    assert code == 0, stderr
    own = json.loads((tmp_path / "a" / "stability.json").read_text())["own_loop"]
    assert own["at"] == 1.0 and own["contact"] is False
    assert "own loop in MuJoCo: " in stdout and " at t = 1 s (no contact)" in stdout
    code, _, stderr = run_cli(["analyze", "contact_wall", "--at", "12.0",
                               "--out", str(tmp_path / "b")])
    assert code == 2 and "--at = 12.0: must be a time of the run" in stderr
    assert not (tmp_path / "b").exists()


def test_render_adds_a_recording_to_a_jointed_run_and_leaves_the_rest_as_it_was(jointed_run,
                                                                                tmp_path):
    # (what the recording holds: tests/test_jointed_rerun.py)
    import shutil

    _, shared, _, _ = jointed_run
    out = tmp_path / "run"
    shutil.copytree(shared, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "status.json"}
    code, stdout, stderr = run_cli(["render", str(out), "--rrd"])
    assert code == 0, stderr
    assert stdout == f"wrote {out / 'run.rrd'}\n"
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "status.json"}
    assert after.pop("run.rrd")[:4] == b"RRF2"
    assert after == before
    status = json.loads((out / "status.json").read_text(encoding="utf-8"))
    assert "run.rrd" in status["files"]


def _frames(path) -> list[np.ndarray]:
    import av

    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


def test_a_jointed_video_draws_the_arms_moving_and_is_the_same_bytes_twice(tmp_path):
    # 2 s at 10 frames a second: 20 frames (t = 0 ... 1.9 s, the last tick 1.999 s) of
    # the whole arms, the same bytes when made twice.  Drawn (before the lossy encoding),
    # the arms pushed move (frames differ below the caption); the arms left alone
    # do not (every frame the first there).
    from mj_teleop.render.jointed import JointedView
    from mj_teleop.render.overlay import Caption

    pushed = ["sim.duration=2.0", "human.t_start=0.0", "arms.wall_position=[0.36, 0.0, 0.1]"]
    still = ["sim.duration=2.0", "human.value=0.0"]
    paths = {}
    for name in ("a", "b"):
        out = tmp_path / name
        code, _, stderr = run_cli(["run", SCENE, "--video", "--width", "320", "--height",
                                   "180", "--fps", "10", "--video-layout", "3d", "-q",
                                   "--out", str(out), *overrides(pushed)])
        assert code == 0, stderr
        paths[name] = out / "run.mp4"
    assert paths["a"].read_bytes() == paths["b"].read_bytes()
    frames = _frames(paths["a"])
    assert len(frames) == 20 and frames[0].shape == (180, 320, 3)

    def drawn(items):
        scene = load_scene(SCENE, items)
        traj = mt.run(scene)
        with JointedView(scene, 320, 180, traj) as view:
            out = [f.astype(int) for f in view.frames(traj, 10.0)]
        band = Caption(scene, 320, 180).band_h
        for f in out:
            f[:band] = 0  # the caption (the time, the forces, the energy)
        return out

    resting, moving = drawn(still), drawn(pushed)
    assert all(np.array_equal(f, resting[0]) for f in resting)
    assert np.abs(moving[-1] - moving[0]).max() > 50


@pytest.mark.slow
@pytest.mark.parametrize("name", ["planar2_wall", "openarm_table"])
def test_a_jointed_frame_larger_than_the_models_offscreen_buffer_is_drawn_whole(name):
    # The video's default 1280 x 720 is larger than the 640 x 480 offscreen buffer the
    # shipped models have: drawn at it, the frame is the 640 x 360 one, pixel for pixel
    # to antialiasing (each 2 x 2 block's mean), not a 640 x 480 corner and garbage.
    from mj_teleop.render.jointed import JointedView
    from mj_teleop.render.overlay import Caption

    scene = load_scene(name, ["sim.duration=1.0"])
    traj = mt.run(scene)
    k = len(traj) - 1
    frames = []
    for w, h in ((1280, 720), (640, 360)):
        with JointedView(scene, w, h, traj) as view:
            frame = view.draw(traj, k).astype(float)
        frame[:Caption(scene, 640, 360).band_h * h // 360] = 0  # the caption (its font's size)
        frames.append(frame)
    big, small = frames
    halved = big.reshape(360, 2, 640, 2, 3).mean(axis=(1, 3))
    assert (small > 30).any(axis=2).mean() > 0.01  # the arms are drawn
    # measured: 0.07 (planar2), 0.17 (OpenArm) of 255; a corner and garbage: 4.8
    assert np.abs(halved - small).mean() < 0.5, np.abs(halved - small).mean()


def test_a_jointed_video_refuses_a_camera_it_does_not_frame(tmp_path):
    out = tmp_path / "v"
    code, _, stderr = run_cli(["run", SCENE, "--video", "--camera", "side", "--out", str(out),
                               *overrides(SHORT)])
    assert code == 2 and re.search(
        r"--camera side: a video of arms with many joints frames its own cameras on the "
        r"run: 'overview' \(.*\), 'top' \(from straight above", stderr), stderr
    assert not out.exists()


def test_a_jointed_video_is_split_by_default_with_the_plots_panels_under_the_view(tmp_path):
    # issue 30: the split layout on every arm, the default as for the single-link pair.
    # The CLI's video is the frame size asked for; drawn, its lower rows are plot_run's
    # panels (panels.Panels, made here on their own) but for the cursor, which sits at
    # each frame's time and so moves between frames.
    from mj_teleop import render
    from mj_teleop.render.jointed import JointedView
    from mj_teleop.render.panels import CURSOR_RGB, Panels

    out = tmp_path / "v"
    w, h = render.SPLIT_MIN_WIDTH, 720
    code, _, stderr = run_cli(["run", SCENE, "--video", "--width", str(w), "--height",
                               str(h), "--fps", "5", "-q", "--out", str(out),
                               *overrides(SHORT)])
    assert code == 0, stderr
    frames = _frames(out / "run.mp4")
    assert len(frames) == 5 and frames[0].shape == (h, w, 3)
    scene = load_scene(SCENE, SHORT)
    traj = mt.run(scene)
    rows = h - render.split_view_height(h)
    panels = Panels(traj, scene, w, rows).image
    with JointedView(scene, w, h, traj, layout="split") as view:
        drawn = [view.draw(traj, k)[h - rows:].copy() for k in (0, len(traj) - 1)]
    cursor = [np.all(f == CURSOR_RGB, axis=2) for f in drawn]
    for f, c in zip(drawn, cursor, strict=True):
        assert c.sum() > 100  # a 2-pixel line down each panel
        assert np.array_equal(f[~c], panels[~c])
    assert not np.array_equal(cursor[0], cursor[1])


def _silhouette(frame: np.ndarray) -> np.ndarray:
    """The pixels something is drawn on (the background is black)."""
    return frame.astype(int).sum(axis=2) > 30


def test_a_jointed_frame_draws_the_ghosts_where_the_packets_put_the_arms():
    # issue 30: ghosts of the delayed arms on every arm. With each packet's pose set to
    # the arm's own, the ghosts lie on the arms: they only tint pixels the arms cover.
    # With the packets' poses moved by 0.3 rad a joint, the frame has drawn pixels
    # where the arms are not, and the ghost-less frame (_ghosts a no-op) has none there.
    from mj_teleop.render.jointed import JointedView

    scene = load_scene(SCENE, SHORT)
    traj = mt.run(scene)
    k = len(traj) - 1
    cols = {c: traj[c].copy() for c in traj.columns}
    with JointedView(scene, 320, 180, traj) as view:
        band = view._caption.band_h
        real = view._ghosts
        view._ghosts = lambda traj, k: None
        bare = view.draw(traj, k).copy()
        view._ghosts = real
        cols["x_s_T"][k], cols["x_m_T"][k] = traj["x_m"][k], traj["x_s"][k]
        on_arms = view.draw(dataclasses.replace(traj, columns=cols), k).copy()
        cols["x_s_T"][k], cols["x_m_T"][k] = traj["x_m"][k] + 0.3, traj["x_s"][k] + 0.3
        moved = view.draw(dataclasses.replace(traj, columns=cols), k).copy()
    arms = _silhouette(bare)
    arms[:band] = True
    changed = np.abs(on_arms.astype(int) - bare).sum(axis=2) > 0
    assert changed.any() and not (changed & ~_dilate(arms)).any()
    assert (_silhouette(moved) & ~_dilate(arms)).sum() > 200


def _dilate(mask: np.ndarray, r: int = 2) -> np.ndarray:
    """``mask`` grown by ``r`` pixels (antialiased edges)."""
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= np.roll(np.roll(mask, dy, axis=0), dx, axis=1)
    return out


def test_the_wall_arrow_is_not_hidden_by_a_tool_wider_than_it():
    # issue 30: on arm3 the wall's force on the tool points back along the hand, whose
    # capsule is wider than the arrow: drawn from the contact point only its head showed.
    # Moved toward the camera on its line of action it shows whole: the pixels the arrow
    # changes (the frame with it against the frame without) at 640 x 480 were 25 from
    # the contact point and 219 cleared (measured on mujoco 4.1.0).
    from mj_teleop.render import jointed
    from mj_teleop.render.jointed import JointedView

    scene = load_scene(str(ARM3))
    traj = mt.run(scene)
    k = len(traj) - 1
    assert traj.contact[k] and np.linalg.norm(traj.f_tip_e[k]) > 4.0
    shown = {}
    with JointedView(scene, 640, 480, traj) as view:
        for name, clear in (("at the contact", lambda p, f: p), ("cleared", view._clear)):
            view._clear = clear
            with_arrow = view.draw(traj, k).astype(int)
            rgba, jointed.WALL_RGBA = jointed.WALL_RGBA, (0.0, 0.0, 0.0, 0.0)
            try:
                without = view.draw(traj, k).astype(int)
            finally:
                jointed.WALL_RGBA = rgba
            shown[name] = int((np.abs(with_arrow - without).sum(axis=2) > 60).sum())
    assert shown["cleared"] > 4 * shown["at the contact"], shown


def test_a_jointed_videos_caption_is_the_single_link_videos(monkeypatch):
    # issue 30: the jointed video's caption was "t = ..." alone; it is the single-link
    # one's (overlay.Caption): kind, theta, delays, the held delays, the wall's force at
    # the tool (its magnitude, N) and the channel energy, at the frame's tick
    from mj_teleop.metrics import channel_energy
    from mj_teleop.render import overlay
    from mj_teleop.render.jointed import JointedView

    seen = []
    monkeypatch.setattr(overlay.Caption, "draw", lambda self, frame, text: seen.append(text))
    scene = load_scene(SCENE, ["sim.duration=2.0", "human.t_start=0.0",
                               "arms.wall_position=[0.36, 0.0, 0.1]"])
    traj = mt.run(scene)
    k = int(np.flatnonzero(traj.contact)[-1])
    with JointedView(scene, 320, 180, traj) as view:
        view.draw(traj, k)
    force = float(np.linalg.norm(traj.f_tip_e[k]))
    assert force > 0.1
    assert seen == [f"t = {traj.t[k]:6.3f} s   planar2_wall: smc  theta = (0.6, 0.6)  "
                    f"T1 = 0.1 s  T2 = 0.1 s   |f_e| = +{force:.3f} N   "
                    f"delay m->s +{traj.delay_m2s[k]:.3f} s  "
                    f"s->m +{traj.delay_s2m[k]:.3f} s   E_ch = "
                    f"{overlay.signed(channel_energy(traj)[k])} J"]


def test_a_jointed_video_draws_through_the_top_camera_from_above(tmp_path):
    # issue 30: --camera top was refused on arms with many joints; it looks straight down
    # (the camera's forward axis is -z), framed on the run as the overview is
    from mj_teleop.render.jointed import JointedView

    scene = load_scene(str(SCENES_DIR / "openarm_table.toml"), ["sim.duration=0.6"])
    traj = mt.run(scene)
    frames = {}
    for camera in ("overview", "top"):
        with JointedView(scene, 320, 180, traj, camera) as view:
            frames[camera] = view.draw(traj, len(traj) - 1).astype(int)
            cam = view._cam
        if camera == "top":
            assert (cam.azimuth, cam.elevation) == (90.0, -90.0)
    assert (frames["top"][40:] > 30).any(axis=2).mean() > 0.01  # the arms are drawn
    assert np.abs(frames["top"] - frames["overview"]).mean() > 5


def test_analyze_maps_each_joint_as_the_single_link_pairs_map(tmp_path):
    # issue 30: --map on every arm. On the paper's pair written as a user's MJCF (its
    # n = 1 case) the one joint's map over theta x L is the single-link scene's map:
    # the same verdict at every point, min eta to 1e-9 (M_11 is Table 1's m to rounding)
    from mj_teleop.analysis import frequency_grid
    from mj_teleop.jointed_analysis import joint_maps
    from mj_teleop.paper_pair import as_mjcf_pair
    from mj_teleop.scene.analysis import stability_map

    single = load_scene("contact_wall")
    pair = as_mjcf_pair(single, tmp_path)
    w = frequency_grid(1e-3, 5.0, 200, dt=single.sim.tick, dt_name="sim.dt")
    x, y = np.linspace(0.0, 0.95, 5), np.linspace(2.0, 40.0, 4)
    want = stability_map(single, "controller.theta", x, "controller.L", y, w, "smc")
    (got,) = joint_maps(pair, "controller.theta", x, "controller.L", y, w, "smc")
    assert want.stable.any() and not want.stable.all()  # the map has both sides
    np.testing.assert_array_equal(got.stable, want.stable)
    np.testing.assert_allclose(got.min_eta, want.min_eta, rtol=1e-9)
    # and the command writes each joint's map beside its two-port
    out = tmp_path / "a"
    code, stdout, stderr = run_cli(["analyze", SCENE, "--map", "--map-points", "3",
                                    "--points", "50", "--out", str(out),
                                    *(a for kv in SHORT for a in ("--set", kv))])
    assert code == 0, stderr
    for i, name in enumerate(["slave_shoulder", "slave_elbow"]):
        with np.load(out / "joints" / f"{i}-{name}" / "map.npz") as z:
            assert z["stable"].shape == (3, 3)
        assert f"joint {i} ({name}) map: " in stdout


def test_plot_titles_name_the_scene_and_a_run_folder_keeps_its_name(tmp_path):
    # issue 30: a plot's title named the output folder, and `plot RUN_DIR` the folder
    # (its scene.toml reads back as "scene"). The run's status records the scene's name:
    # load_run gives it back, `render` adding a video keeps it, and both plots are titled
    # with it; a folder written before (no name recorded) is named after the folder, as
    # its plot was titled before.
    import matplotlib.image

    from mj_teleop import plot, runfolder

    out = tmp_path / "some-folder"
    code, _, stderr = run_cli(["run", "contact_wall", "-q", "--out", str(out),
                               "--set", "sim.duration=0.6"])
    assert code == 0, stderr
    scene, traj = runfolder.load_run(out)
    assert scene.name == "contact_wall"
    assert plot._title(scene, None, traj).startswith("contact_wall: smc")
    fig = plot.plot_run(traj, scene)
    assert fig.get_suptitle().startswith("contact_wall: smc")
    before = matplotlib.image.imread(out / "plot.png")
    code, _, stderr = run_cli(["render", str(out), "--rrd"])
    assert code == 0, stderr
    assert runfolder.read_status(out)["scene"] == "contact_wall"
    code, _, stderr = run_cli(["plot", str(out)])
    assert code == 0, stderr
    assert np.array_equal(matplotlib.image.imread(out / "plot.png"), before)
    status = runfolder.read_status(out)
    del status["scene"]
    (out / "status.json").write_text(json.dumps(status), encoding="utf-8")
    assert runfolder.load_run(out)[0].name == "some-folder"


@pytest.mark.parametrize("value", [5, "", "a\nb", "x" * 201, ["contact_wall"]])
def test_a_tampered_scene_name_in_a_run_folders_status_is_refused_naming_it(tmp_path, value):
    from mj_teleop import runfolder
    from mj_teleop.errors import RunFolderError

    out = tmp_path / "run"
    code, _, stderr = run_cli(["run", "contact_wall", "-q", "--no-plot", "--out", str(out),
                               "--set", "sim.duration=0.6"])
    assert code == 0, stderr
    status = runfolder.read_status(out)
    status["scene"] = value
    (out / "status.json").write_text(json.dumps(status), encoding="utf-8")
    with pytest.raises(RunFolderError, match=r'status.json: "scene" is .*; expected the '
                                             r"name of the scene the run was made from"):
        runfolder.load_run(out)
    code, _, stderr = run_cli(["plot", str(out)])
    assert code != 0 and '"scene" is' in stderr and "Traceback" not in stderr, stderr
