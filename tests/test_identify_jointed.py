"""``identify`` on arms with many joints (``identify_jointed``): each paired joint's hybrid
matrix measured in MuJoCo against its one-joint two-port and the n-joint loop's.

The experiment loop is ``run_jointed``'s tick (bit for bit, fed the run's f_h); the n-joint
models reduce to section 4's two-port for one joint (to 1e-13) and the sampled one tends
to it at first order in the tick.  The identifications run planar2 with K = 10 on every
joint: the shipped K = 40 (``planar2_wall``) makes the free loop grow (its rightmost root
+0.18 1/s for smc, +0.08 for pd), and a growing loop has no frequency response to measure.

Bounds, from what was measured (planar2, 1-5 rad/s, two analysed periods; the one-joint
``identify`` tests hold 1 dB and 5 degrees):

* against the one-joint model: every line within the one-joint bound, and within 3 %
  (the largest measured, 1.1 % for smc, 0.6 % for pd, is the tick's: the continuous
  n-joint loop is no closer, the sampled one is);
* against the sampled n-joint loop (the control tick linearised, the full M): 1e-3 for smc
  (measured 2e-4), 1e-2 for pd (4.9e-3: its slowest mode decays at 0.08 1/s, and 0.6 of
  its start is left after the settling period);
* the other joints' velocities (the inertia's coupling): within 3 % of the sampled loop's
  (measured 0.7 %), and for pd above 2 % of the driven joint's (measured 5-7 %).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import SCENES_DIR, run_cli

import mj_teleop as mt
from mj_teleop.analysis import hybrid_matrix
from mj_teleop.analysis.jointed import JointedLoop
from mj_teleop.identify import Identification, hybrid_from_responses, identify
from mj_teleop.identify_jointed import (
    JointedIdentification,
    coupled_responses,
    free_growth,
    free_loop,
    joint_experiment,
    sampled_responses,
)
from mj_teleop.scene import blocks
from mj_teleop.scene.blocks import twoport_params
from mj_teleop.simulate_jointed import arm_plant, jointed_controllers, run_jointed

SCENE = str(SCENES_DIR / "planar2_wall.toml")
STABLE = ["controller.K_m=10", "controller.K_s=10"]  # the free loop decays (module docstring)
ENTRIES = ((0, 0), (1, 0), (0, 1), (1, 1))


@pytest.mark.parametrize("kind", ["smc", "pd"])
def test_the_experiment_loop_is_the_runs_tick_bit_for_bit(kind):
    # Fed the joint torques a run's operator applied (its f_h column), the experiment's
    # loop gives that run's velocities: the same controllers, channel and observers.
    scene = mt.load_scene(SCENE, [f"controller.kind={kind}", "sim.duration=0.4",
                                  "human.t_start=0.0", "human.rise=0.2"])
    traj = run_jointed(scene, controllers=jointed_controllers(scene, arm_plant(scene)))
    assert np.abs(traj.v_m).max() > 0.05  # the arms moved
    v_m, v_s, _ = joint_experiment(scene, f_h=traj.f_h)
    np.testing.assert_array_equal(v_m, traj.v_m)
    np.testing.assert_array_equal(v_s, traj.v_s)


def test_finish_leaves_the_slaves_applied_torque_to_the_environment():
    # joint_experiment's B puts the environment's torque in qfrc_applied of the slave's
    # dofs before finish, which writes the master's entries only.
    scene = mt.load_scene(SCENE)
    plant = arm_plant(scene)
    x_m, v_m, x_s, v_s, *_ = plant.begin()
    plant.data.qfrc_applied[plant.dofs_s] = [0.3, -0.2]
    plant.finish(np.zeros(2), np.zeros(2), np.array([0.1, 0.05]), v_m, v_s)
    np.testing.assert_array_equal(plant.data.qfrc_applied[plant.dofs_s], [0.3, -0.2])
    np.testing.assert_array_equal(plant.data.qfrc_applied[plant.dofs_m], [0.1, 0.05])
    assert np.count_nonzero(plant.data.qfrc_applied) == 4


def _one_joint_loop(kind: str, T: float, extra: tuple = ()) -> tuple[JointedLoop, object]:
    from mj_teleop.jointed_analysis import four_channel_gains, wave_config

    scene = mt.load_scene("contact_wall", [f"controller.kind={kind}", f"channel.T1={T}",
                                           f"channel.T2={T}", *extra])
    p = twoport_params(scene)

    def one(x):
        return np.array([x], dtype=float)

    loop = JointedLoop(
        kind=kind, M_m=np.array([[p.m_m]]), M_s=np.array([[p.m_s]]),
        D_m=np.array([[p.c_m]]), D_s=np.array([[p.c_s]]), K_m=one(p.K_m), B_m=one(p.B_m),
        K_s=one(p.K_s), B_s=one(p.B_s), T1=p.T1, T2=p.T2, theta_m=p.theta_m,
        theta_s=p.theta_s, kappa_m=p.kappa_m, kappa_s=p.kappa_s, m_nom_m=one(p.mh_m),
        m_nom_s=one(p.mh_s), c_nom_m=one(p.ch_m), c_nom_s=one(p.ch_s), L_h=p.L_h, L_e=p.L_e,
        channels=four_channel_gains(scene.controller.options),
        wave=wave_config(scene.controller.options))
    return loop, p


@pytest.mark.parametrize("kind, model, extra", [
    ("smc", "smc_boundary", ()), ("pd", "pd", ()),
    ("four_channel", "four_channel", ("controller.C5=0.5", "controller.C6=0.3",
                                      "controller.C2=1.5", "controller.C3=1.2")),
    ("wave", "wave", ('controller.local="pd"',))], ids=["smc", "pd", "four_channel", "wave"])
def test_the_n_joint_models_of_one_joint_are_section_4s_two_port(kind, model, extra):
    # The experiments' inputs added to analysis.jointed's rows: for one joint the
    # continuous loop is the two-port (eq. (29)) to rounding; the sampled loop tends to it
    # at first order in the tick (the error 5x smaller at a 5x finer tick).  wave has no
    # continuous n-joint loop (neutral type); its sampled one tends to rows_wave alike.
    w = np.array([0.1, 1.0, 5.0, 20.0])
    loop, p = _one_joint_loop(kind, 0.01, extra)
    h = hybrid_matrix(1j * w, p, model)
    if kind != "wave":
        hc = hybrid_from_responses(*(r[:, 0] for r in coupled_responses(loop, w, 0)))
        np.testing.assert_allclose(hc, h, rtol=1e-11)
    errors = []
    for dt in (5e-4, 1e-4):
        R = sampled_responses(loop, dt, w)  # [line, (v_m, v_s), (f_h, f_e)]
        hs = hybrid_from_responses(R[:, 0, 0], R[:, 1, 0], R[:, 0, 1], R[:, 1, 1])
        errors.append(np.abs(hs - h).max(axis=0) / np.abs(h).max(axis=0))
    assert errors[0].max() < 0.2
    np.testing.assert_allclose(errors[0] / errors[1], 5.0, rtol=0.05)


def test_the_shipped_planar2_free_loop_grows_and_the_stable_one_does_not():
    # Why the identifications below use K = 10: with the wall off, planar2_wall's delayed
    # coupling (K = 40, T = 0.1 s) grows at 30 rad/s.
    def growth(overrides):
        scene = mt.load_scene(SCENE, ["wall.enabled=false", *overrides])
        plant = arm_plant(scene)
        start = plant.begin()
        M_m, M_s = start[5].copy(), start[6].copy()
        c = (plant.damping_m, plant.damping_s)
        params = blocks.joint_controller_params(scene, (np.diag(M_m), np.diag(M_s)), c)
        return free_growth(free_loop(scene, params, M_m, M_s, *c), scene.sim.tick)

    assert growth([]) == pytest.approx(0.183, abs=0.01)
    assert growth(STABLE) == pytest.approx(-0.103, abs=0.01)


@pytest.fixture(scope="module", params=["smc", "pd"])
def planar2(request) -> tuple[str, JointedIdentification]:
    """(kind, planar2's identification): K = 10, 1-5 rad/s, two analysed periods."""
    scene = mt.load_scene(SCENE, [f"controller.kind={request.param}", *STABLE])
    return request.param, identify(scene, w_min=1.0, w_max=5.0, n_lines=5, periods=2)


@pytest.mark.slow
def test_each_joint_matches_its_one_joint_model(planar2, agrees_with_model):
    kind, result = planar2
    assert isinstance(result, JointedIdentification) and len(result.joints) == 2
    assert result.growth < 0
    for i, ident in enumerate(result.joints):
        assert isinstance(ident, Identification)
        assert ident.model == {"smc": "smc_boundary", "pd": "pd"}[kind]
        if kind == "smc":  # inside its boundary layer: the loop is linear
            assert ident.max_sliding < 1.0
        agrees_with_model(ident)  # 1 dB, 5 degrees at every line, coherence > 0.99
        mask, rel = result.relative_errors(i, "model")
        assert mask.all() and rel.max() < 0.03, rel.max(axis=0)


@pytest.mark.slow
def test_each_joint_matches_the_sampled_n_joint_loop(planar2):
    kind, result = planar2
    for i in range(2):
        mask, rel = result.relative_errors(i, "sampled")
        assert mask.all() and rel.max() < {"smc": 1e-3, "pd": 1e-2}[kind], rel.max(axis=0)


@pytest.mark.slow
def test_the_cross_coupling_is_the_inertias(planar2):
    kind, result = planar2
    for i in range(2):
        measured, model = result.cross_coupling(i), result.cross_coupling(i, "sampled")
        for key in measured:
            assert measured[key] == pytest.approx(model[key], rel=0.03), (i, key)
        if kind == "pd":  # pd does not hold the other joint: its reaction is real
            assert min(measured.values()) > 0.02


def test_identify_refuses_a_free_loop_that_grows_before_any_experiment(tmp_path,
                                                                       monkeypatch):
    # The shipped scene: its free loop grows (+0.183 1/s, above), so it has no frequency
    # response; it was measured for 40 s with the default band, then reported diverged.
    # Refused with exit 2, nothing run, nothing written.
    from mj_teleop import identify_jointed

    def no_experiment(*args, **kwargs):
        raise AssertionError("an experiment ran")

    monkeypatch.setattr(identify_jointed, "joint_experiment", no_experiment)
    out = tmp_path / "id"
    code, _, stderr = run_cli(["identify", SCENE, "--out", str(out)])
    assert code == 2 and not out.exists()
    assert re.search(r"planar2_wall\.toml: identify's experiments run the loop in free motion "
                     r".*grows: its sampled map's rightmost root is \+0\.18\d 1/s", stderr)
    assert "lower controller.K_m, K_s or the delays" in stderr


@pytest.mark.slow
def test_identify_command_writes_each_joints_report(tmp_path):
    out = tmp_path / "id"
    code, stdout, stderr = run_cli(["identify", SCENE, "--out", str(out), "--lines", "2",
                                    "--periods", "2", "--w-min", "4", "--w-max", "8",
                                    *(a for kv in STABLE for a in ("--set", kv))])
    assert code == 0, stderr
    names = ["slave_shoulder", "slave_elbow"]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["identify.json", "identify.npz", "status.json",
         *(f"identify_{n}.png" for n in names)])
    summary = json.loads((out / "identify.json").read_text())
    assert [j["name"] for j in summary["joints"]] == names
    assert summary["free_loop_growth"] == pytest.approx(-0.103, abs=0.01)
    for joint in summary["joints"]:
        assert joint["h11"]["lines_used"] >= 1
        assert set(joint["max_rel_error_sampled"]) == {"h11", "h21", "h12", "h22"}
    with np.load(out / "identify.npz") as z:
        N = len(z["w"])
        assert z["h_measured"].shape == z["h_sampled"].shape == (2, N, 2, 2)
        assert z["response_a"].shape == (2, N, 2, 2)
        assert list(z["joints"]) == names
    assert all((out / f"identify_{n}.png").stat().st_size > 10_000 for n in names)
    for i, name in enumerate(names):
        assert f"joint {i} ({name})" in stdout
