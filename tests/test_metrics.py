"""Metrics of a run (metrics.py), each against a hand computation on a 4-tick trajectory.

    tick        0      1      2      3
    x_m         0      0.2    0.5    0.43
    x_s         0      0.1    0.45   0.4      err = x_m - x_s = 0, 0.1, 0.05, 0.03
    contact     no     no     yes    yes
    f_h         0      1      2      2
    f_h_hat     0      0.5    2      3        f_h - f_h_hat = 0, 0.5, 0, -1
    f_e         0     -4      1.5    3        (a pull on tick 1: the peak is |-4|)
    f_e_hat     0     -4      1      2        f_e - f_e_hat = 0, 0, 0.5, 1
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mj_teleop import metrics
from mj_teleop.scene.blocks import link_params
from mj_teleop.trajectory import COLUMNS, Trajectory

TABLE = {
    "x_m": [0.0, 0.2, 0.5, 0.43],
    "x_s": [0.0, 0.1, 0.45, 0.4],
    "contact": [False, False, True, True],
    "f_h": [0.0, 1.0, 2.0, 2.0],
    "f_h_hat": [0.0, 0.5, 2.0, 3.0],
    "f_e": [0.0, -4.0, 1.5, 3.0],
    "f_e_hat": [0.0, -4.0, 1.0, 2.0],
}


def trajectory(**overrides) -> Trajectory:
    cols = {**TABLE, **overrides}
    n = len(cols["x_m"])
    data = {c: np.zeros(n) for c in COLUMNS}
    data["t"] = np.arange(n) * 1e-3
    for name, values in cols.items():
        data[name] = np.array(values, dtype=bool if name == "contact" else float)
    return Trajectory(columns=data)


# Hand computations from the table in the module docstring.
EXPECTED = {
    "pos_err_rms_free": math.sqrt((0.0 ** 2 + 0.1 ** 2) / 2),           # ticks 0, 1
    "pos_err_rms_contact": math.sqrt((0.05 ** 2 + 0.03 ** 2) / 2),      # ticks 2, 3
    "f_h_est_err_rms": math.sqrt((0.5 ** 2 + 1.0 ** 2) / 4),            # all four ticks
    "f_e_est_err_rms": math.sqrt((0.5 ** 2 + 1.0 ** 2) / 4),
    "force_reflection_err_rms": math.sqrt(((2 - 1.5) ** 2 + (2 - 3) ** 2) / 2),  # ticks 2, 3
    "contact_fraction": 0.5,
    "f_e_peak": 4.0,
    "x_s_max": 0.45,
    "pos_err_final": 0.03,
    "f_h_final": 2.0,
    "f_e_final": 3.0,
    # u_m = u_s = 0 in the table: the controllers did no work, the channel energy stays 0.
    "channel_energy_min": 0.0,
    "channel_energy_generated": 0.0,
    "channel_energy_final": 0.0,
}


# The settling metrics of the table: its last third (t >= 2 ms, ticks 2 and 3) is all in
# contact, and two ticks hold no swing, so no oscillation is left: it settles, rate None.
SETTLING = {"contact_growth_rate": None, "contact_settles": True,
            "contact_growth_rate_err": None, "contact_verdict": "settles"}
# The channel's metrics of the table: no packets (None); its delay columns are zeros.
CHANNEL = {f"{k}_{d}": (0.0 if k.startswith("delay") else None) for d in ("m2s", "s2m")
           for k in ("received_fraction", "loss_burst_mean", "loss_burst_max", "stale_drops",
                     "delay_mean", "delay_p50", "delay_p99", "delay_max")}


def test_every_metric_matches_the_hand_computation():
    m = metrics.compute(trajectory())
    assert set(m) == set(EXPECTED) | set(SETTLING) | {"contact_verdict_why"} | set(CHANNEL)
    for name, value in SETTLING.items():
        assert m[name] == value and type(m[name]) is type(value), name
    assert m["contact_verdict_why"].startswith("no oscillation left")
    for name, value in CHANNEL.items():
        assert m[name] == value and type(m[name]) is type(value), name
    for name, value in EXPECTED.items():
        assert m[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
        assert type(m[name]) is float, name


def test_channel_energy_is_the_negated_work_of_the_control_torques():
    # u_m = 1, 2, 0, 0 and u_s = 0, -1, 1, 0 over the table's x_m, x_s:
    # work_0 = 1 (0.2) + 0 (0.1) = 0.2; work_1 = 2 (0.3) - 1 (0.35) = 0.25;
    # work_2 = 0 (-0.07) + 1 (-0.05) = -0.05; E = 0, -0.2, -0.45, -0.40.
    traj = trajectory(u_m=[1.0, 2.0, 0.0, 0.0], u_s=[0.0, -1.0, 1.0, 0.0])
    np.testing.assert_allclose(metrics.channel_energy_from_rows(traj),
                               [0.0, -0.2, -0.45, -0.40], rtol=0, atol=1e-15)
    # The metrics read the loop's column (tests/test_simulate.py: it is the same sum).
    traj = trajectory(u_m=[1.0, 2.0, 0.0, 0.0], u_s=[0.0, -1.0, 1.0, 0.0],
                      channel_energy=metrics.channel_energy_from_rows(traj))
    np.testing.assert_array_equal(metrics.channel_energy(traj), traj["channel_energy"])
    m = metrics.compute(traj)
    assert m["channel_energy_min"] == pytest.approx(-0.45)
    assert m["channel_energy_generated"] == pytest.approx(0.45)
    assert m["channel_energy_final"] == pytest.approx(-0.40)
    assert metrics.channel_energy_scale(traj) == pytest.approx(0.2 + 0.6 + 0.35 + 0.05)


def test_no_contact_gives_none_for_the_contact_metrics():
    m = metrics.compute(trajectory(contact=[False] * 4))
    assert m["pos_err_rms_contact"] is None
    assert m["force_reflection_err_rms"] is None
    assert m["contact_fraction"] == 0.0
    # Free motion is then the whole run: err = 0, 0.1, 0.05, 0.03.
    assert m["pos_err_rms_free"] == pytest.approx(math.sqrt((0.01 + 0.0025 + 0.0009) / 4))
    assert json.loads(json.dumps(m))["pos_err_rms_contact"] is None  # JSON null


def test_contact_throughout_gives_none_for_free_motion():
    m = metrics.compute(trajectory(contact=[True] * 4))
    assert m["pos_err_rms_free"] is None
    assert m["contact_fraction"] == 1.0
    # f_h - f_e over all four ticks: 0 - 0, 1 - (-4), 2 - 1.5, 2 - 3.
    expected = math.sqrt((0 + 5 ** 2 + 0.5 ** 2 + 1 ** 2) / 4)
    assert m["force_reflection_err_rms"] == pytest.approx(expected)


def test_an_empty_trajectory_has_no_rms_and_no_final_values():
    m = metrics.compute(trajectory(**{k: [] for k in TABLE}))
    for name in ("pos_err_rms_free", "pos_err_rms_contact", "f_h_est_err_rms",
                 "f_e_est_err_rms", "force_reflection_err_rms", "pos_err_final", "f_h_final",
                 "f_e_final", "channel_energy_min", "channel_energy_generated",
                 "channel_energy_final"):
        assert m[name] is None, name
    assert m["contact_fraction"] == 0.0 and m["f_e_peak"] == 0.0 and m["x_s_max"] == 0.0


def test_a_negative_zero_is_reported_as_zero():
    m = metrics.compute(trajectory(f_h=[0.0, 1.0, 2.0, -0.0], f_e=[0.0, -4.0, 1.5, -0.0]))
    for name in ("f_h_final", "f_e_final"):
        assert m[name] == 0.0 and math.copysign(1.0, m[name]) == 1.0, name


def test_the_peak_is_of_the_magnitude_and_x_s_max_is_signed():
    m = metrics.compute(trajectory(x_s=[-0.5, -0.4, -0.3, -0.2], x_m=[0, 0, 0, 0]))
    assert m["x_s_max"] == -0.2  # the largest angle reached, not the largest |angle|
    assert m["f_e_peak"] == 4.0


def test_summary_table_prints_each_metric_once_and_none_as_a_dash():
    text = metrics.summary_table(metrics.compute(trajectory(contact=[False] * 4)))
    rows = dict(line.split(None, 1) for line in text.splitlines())
    assert set(rows) == set(EXPECTED) | set(SETTLING) | {"contact_verdict_why"} | set(CHANNEL)
    assert rows["pos_err_rms_contact"] == "-" and rows["contact_verdict"] == "-"
    assert rows["contact_verdict_why"] == "the slave is not in contact for most of the last third"
    assert rows["f_e_peak"] == "4.000000"
    assert float(rows["pos_err_final"]) == pytest.approx(0.03, rel=1e-4)


# ---------------------------------------------------------------------------
# The settling metrics against closed forms and against the analysis of a MuJoCo loop
# ---------------------------------------------------------------------------


def _traj(t, x_s, contact=True):
    cols = {c: np.zeros_like(t) for c in COLUMNS}
    cols["t"], cols["x_s"] = t, x_s
    cols["contact"] = np.full(t.shape, contact, dtype=bool)
    return Trajectory(columns=cols)


@pytest.mark.parametrize("sigma", [0.1, -0.1, 0.5, -0.5])
@pytest.mark.parametrize("omega", [12.4, 30.0])
def test_growth_rate_of_a_damped_sine_is_its_exponent(sigma, omega):
    # y = c + A e^{σt} sin(ωt + φ): ln of the half swings is linear in t with slope σ.
    t = np.arange(30000) * 1e-3
    y = 0.3 + 1e-3 * np.exp(sigma * t) * np.sin(omega * t + 0.4)
    m = metrics.compute(_traj(t, y))
    assert m["contact_growth_rate"] == pytest.approx(sigma, abs=1e-3)
    assert m["contact_settles"] is bool(sigma < 0)


def test_a_creep_faster_than_the_oscillation_does_not_hide_it():
    # The held push creeps at 1.7e-3 rad/s, faster than the oscillation's 1.2e-3 rad/s
    # peak velocity: x_s itself has no turns, x_s less its cubic has them all.
    t = np.arange(30000) * 1e-3
    creep = 0.3 + 0.05 * t / 30.0 + 0.01 * np.exp(-t / 5.0)
    y = creep + 1e-4 * np.exp(-0.1 * t) * np.sin(12.0 * t)
    assert np.all(np.diff(y[t >= 20.0]) > 0)
    m = metrics.compute(_traj(t, y))
    assert m["contact_growth_rate"] == pytest.approx(-0.1, abs=2e-3)


def test_odd_tiny_wiggles_do_not_move_the_rate():
    # A second, fast, small mode adds pairs of tiny swings near each turn (outliers in
    # ln a): the pairwise median ignores them; a least-squares fit of the same swings
    # gives +0.36/s here.
    t = np.arange(30000) * 1e-3
    y = 0.3 + 1e-3 * np.exp(0.1 * t) * np.sin(12.0 * t) + 1e-4 * np.sin(200.0 * t)
    rate = metrics.oscillation_growth_rate(t[t >= 20.0], y[t >= 20.0])
    assert rate == pytest.approx(0.1, abs=2e-3)


def test_the_rate_is_fitted_over_the_last_third_only():
    # The envelope grows at +1/s for 20 s, then decays at -0.1/s: the last third sees -0.1.
    t = np.arange(30000) * 1e-3
    env = np.where(t < 20.0, np.exp(t - 20.0), np.exp(-0.1 * (t - 20.0)))
    m = metrics.compute(_traj(t, 0.3 + 1e-3 * env * np.sin(20.0 * t)))
    assert m["contact_growth_rate"] == pytest.approx(-0.1, abs=1e-3)


def test_no_oscillation_settles_and_no_contact_is_undefined():
    t = np.arange(6000) * 1e-3
    still = metrics.compute(_traj(t, 0.3 + 1e-12 * np.sin(20.0 * t)))  # below the floor
    assert still["contact_growth_rate"] is None and still["contact_settles"] is True
    monotone = metrics.compute(_traj(t, 0.3 - 0.01 * np.exp(-t)))
    assert monotone["contact_growth_rate"] is None and monotone["contact_settles"] is True
    free = metrics.compute(_traj(t, np.sin(20.0 * t), contact=False))
    assert free["contact_growth_rate"] is None and free["contact_settles"] is None


def test_the_existing_metrics_are_unchanged_and_the_new_ones_come_last():
    t = np.arange(3000) * 1e-3
    m = metrics.compute(_traj(t, 0.3 + 1e-3 * np.sin(20.0 * t)))
    assert list(m)[11:16] == ["contact_growth_rate", "contact_settles",
                              "contact_growth_rate_err", "contact_verdict",
                              "contact_verdict_why"]
    assert list(m)[16:19] == ["channel_energy_min", "channel_energy_generated",
                              "channel_energy_final"]
    assert list(m)[:11] == list(metrics._compute(_traj(t, t)))
    assert list(m)[19:] == list(metrics.channel_metrics(_traj(t, t)))  # the channel's last


@pytest.mark.slow
def test_mujoco_contact_growth_matches_the_scenes_own_loop():
    # contact_wall with a held push, T = 0.25 s, 1 N·s/m wall, θ = 0: the contact mode
    # grows; the analysis of the scene's own loop (smc_boundary) predicts +0.087/s and
    # 1 ms steps add about +0.007/s (README).  The shipped scene decays (-0.11 predicted).
    import mj_teleop
    from mj_teleop.scene.analysis import scene_terminated_loops

    for extra, stable in (([], True), (["channel.T1=0.25", "channel.T2=0.25",
                                        "wall.damping=1.0", "controller.theta_m=0",
                                        "controller.theta_s=0"], False)):
        scene = mj_teleop.load_scene("contact_wall", ["human.t_stop=-1.0",
                                                      "sim.duration=24.0", *extra])
        m = mj_teleop.compute_metrics(mj_teleop.run(scene))
        loop = scene_terminated_loops(scene, "smc_boundary")["contact"]
        assert loop.stable is stable and m["contact_settles"] is stable
        assert m["contact_growth_rate"] == pytest.approx(loop.growth_rate, abs=0.015)


# ---------------------------------------------------------------------------
# The channel's metrics: a hand computation, and a run against the channel's own record
# ---------------------------------------------------------------------------


def test_channel_metrics_match_the_hand_computation():
    # fates in send order: used, lost, lost, used, stale, lost, late (m2s); s2m all used.
    fate = np.array([0, 1, 1, 0, 2, 1, 3], dtype=np.int8)
    packets = {"packet_send_m2s": np.arange(7) * 10, "packet_fate_m2s": fate,
               "packet_send_s2m": np.arange(3), "packet_fate_s2m": np.zeros(3, np.int8)}
    traj = trajectory()
    cols = dict(traj.columns)
    cols["delay_m2s"] = np.array([0.003, 0.1, 0.001, 0.002])
    cols["delay_s2m"] = np.array([0.1, 0.1, 0.1, 0.1])
    m = metrics.compute(Trajectory(columns=cols, packets=packets))
    assert m["received_fraction_m2s"] == pytest.approx(4 / 7)  # 3 of 7 lost
    assert m["loss_burst_mean_m2s"] == 1.5 and m["loss_burst_max_m2s"] == 2.0  # bursts 2, 1
    assert m["stale_drops_m2s"] == 1.0
    assert m["received_fraction_s2m"] == 1.0 and m["loss_burst_max_s2m"] == 0.0
    assert m["loss_burst_mean_s2m"] == 0.0 and m["stale_drops_s2m"] == 0.0
    # sorted delays 0.001, 0.002, 0.003, 0.1: p50 is the 2nd (2 of 4 at or below), p99 the 4th.
    assert m["delay_mean_m2s"] == pytest.approx((0.003 + 0.1 + 0.001 + 0.002) / 4)
    assert m["delay_p50_m2s"] == 0.002 and m["delay_p99_m2s"] == 0.1
    assert m["delay_max_m2s"] == 0.1 and m["delay_p50_s2m"] == 0.1


def test_channel_metrics_of_a_jittery_lossy_run_match_the_links_own_record():
    import mj_teleop as mt
    from mj_teleop.channel import loss_bursts, make_channel

    scene = mt.load_scene("contact_wall_jitter", ["sim.duration=6.0"])
    traj = mt.run(scene)
    m = metrics.compute(traj)
    n = scene.sim.n_steps
    for d, link in zip(("m2s", "s2m"), make_channel(link_params(scene), 0.0, 0.0), strict=True):
        for _ in range(n):  # the same channel, driven alone: its draws depend on the seed only
            link.transmit(0.0)
        rec = link.record()
        assert rec.lost.any() and rec.stale.any(), d  # the scene shows both
        bursts = loss_bursts(rec.lost)
        assert m[f"received_fraction_{d}"] == pytest.approx(1 - rec.lost.mean(), abs=1e-15)
        assert m[f"loss_burst_mean_{d}"] == pytest.approx(bursts.mean())
        assert m[f"loss_burst_max_{d}"] == bursts.max()
        assert m[f"stale_drops_{d}"] == rec.stale.sum()
        age = np.sort(rec.age * scene.sim.dt)
        assert m[f"delay_mean_{d}"] == pytest.approx(age.mean(), rel=1e-12)
        assert m[f"delay_max_{d}"] == age[-1]
        for p in (50, 99):  # the smallest value with at least p % of the ticks at or below it
            assert m[f"delay_p{p}_{d}"] == age[int(math.ceil(p / 100 * n)) - 1], p
        np.testing.assert_array_equal(traj[f"delay_{d}"], rec.age * scene.sim.dt)
        np.testing.assert_array_equal(traj[f"fresh_{d}"], rec.fresh)
