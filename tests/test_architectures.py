"""The field's other architectures (four_channel, wave, tdpa) in MuJoCo, against their
closed forms, their linear models and the passivity of the channel energy (metrics.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_names_its_build
from verdicts import STIFF_WALL_PD  # delayed PD that generates energy on a stiff wall

import mj_teleop as mt
from mj_teleop import metrics, runfolder, simulate
from mj_teleop._resources import scenes_dir
from mj_teleop.analysis import hybrid_matrix
from mj_teleop.errors import SceneError
from mj_teleop.identify import identify
from mj_teleop.scene.blocks import twoport_params

# ---------------------------------------------------------------------------
# four_channel
# ---------------------------------------------------------------------------

#: Ideal forces: no delay, observers so fast (L dt = 100) that f̂ is the torque of the
#: step before; local force feedback C6 = C5 = 99 with Lawrence's C2 = 1 + C6, C3 = 1 + C5.
IDEAL_4C = ["controller.kind=four_channel", "channel.T1=0", "channel.T2=0",
            "controller.L_h=100000", "controller.L_e=100000", "controller.C5=99",
            "controller.C6=99", "controller.C2=100", "controller.C3=100"]


@pytest.mark.slow
def test_four_channel_with_ideal_forces_is_transparent_in_mujoco():
    scene = mt.load_scene("contact_wall", IDEAL_4C)
    # h11 = Z_m/100: the master feels 1/100 of its own arm, so a tiny torque moves it far.
    r = identify(scene, w_min=0.05, w_max=5.0, n_lines=8, periods=2, amplitude=1e-6)
    assert r.coherence_a.min() > 0.99 and r.coherence_b.min() > 0.99
    h = r.h_measured
    z_m = scene.plant.m_m * 1j * r.w + scene.plant.c_m
    z_s = scene.plant.m_s * 1j * r.w + scene.plant.c_s
    assert np.abs(h[:, 0, 1] - 1.0).max() < 0.02
    assert np.abs(h[:, 1, 0] + 1.0).max() < 0.02
    assert (np.abs(h[:, 0, 0]) / np.abs(z_m)).max() <= 0.02
    assert (np.abs(h[:, 1, 1]) * np.abs(z_s)).max() <= 0.02
    # Without the local force feedback (C6 = 0) h11 is the arm itself: the test can fail.
    plain = mt.load_scene("contact_wall", IDEAL_4C[:5])
    h_plain = hybrid_matrix(1j * r.w, twoport_params(plain), "four_channel")
    assert np.abs(h_plain[:, 0, 0] / z_m).min() > 0.9


@pytest.mark.slow
def test_four_channel_with_delay_matches_its_linear_model(agrees_with_model):
    scene = mt.load_scene("contact_wall", ["controller.kind=four_channel"])
    assert scene.channel.T1 == 0.1
    r = identify(scene, w_min=0.05, w_max=5.0, n_lines=8, periods=2)
    assert r.model == "four_channel"
    agrees_with_model(r)


@pytest.mark.parametrize("gains", [[], ["controller.C5=1", "controller.C6=1",
                                        "controller.C2=2", "controller.C3=2"]])
def test_four_channel_steady_contact_matches_the_closed_form(gains):
    # Module docstring: at rest K_m (x_s - x_m) + α (F_h - F_e) = 0 and
    # K_s (x_m - x_s) + β (F_h - F_e) = 0, so x_s = x_m and F_e = F_h, for any gains.
    scene = mt.load_scene("contact_wall", ["controller.kind=four_channel", *gains])
    traj = mt.run(scene)
    held = (traj.t > 7.0) & (traj.t < 8.0)  # the push is held until t_stop = 8 s
    assert traj.contact[held].all()
    f_h = scene.human.value
    np.testing.assert_allclose(traj.f_e[held], f_h, rtol=0.02)      # MuJoCo's contact torque
    np.testing.assert_allclose(traj.f_e_hat[held], f_h, rtol=0.02)  # the observer's
    np.testing.assert_allclose(traj.x_s[held] - traj.x_m[held], 0.0,
                               atol=0.02 * (traj.x_s[held].mean() - scene.wall.angle))
    # The linear model's DC: F_h = h12(0) F_e and V_s = V_m.
    h0 = hybrid_matrix(np.array([1e-9j]), twoport_params(scene), "four_channel")[0]
    assert h0[0, 1] == pytest.approx(1.0, rel=1e-6)
    assert h0[1, 0] == pytest.approx(-1.0, rel=1e-6)


def test_four_channel_keys_are_validated():
    with pytest.raises(SceneError, match="C2"):
        mt.load_scene("contact_wall", ["controller.kind=four_channel", "controller.C2=inf"])
    with pytest.raises(SceneError, match="C7"):
        mt.load_scene("contact_wall", ["controller.kind=four_channel", "controller.C7=1"])


# ---------------------------------------------------------------------------
# Every new architecture: the fast loop is the plain one
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["four_channel", "wave", "tdpa"])
def test_fast_and_reference_loops_agree(kind):
    scene = mt.load_scene("contact_wall", [f"controller.kind={kind}", "sim.duration=2.5"])
    fast, ref = simulate.run(scene), simulate.reference_run(scene)
    for name in fast.columns:
        np.testing.assert_array_equal(fast[name], ref[name], err_msg=name)
    assert metrics.compute(fast) == metrics.compute(ref)


# ---------------------------------------------------------------------------
# wave
# ---------------------------------------------------------------------------

#: The single-link scenes (the arms with many joints have their own tests: test_jointed).
SCENES = sorted(p.stem for p in scenes_dir().glob("*.toml") if "[arms]" not in p.read_text())
#: The scene's own T1, T2 as a constant delay: no jitter, no loss, a packet every tick.
CONSTANT_CHANNEL = ["channel.model=constant", "channel.loss=0", "channel.ge_p=0",
                    "channel.packet_period=1"]


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_wave_channel_is_passive_at_every_tick_under_a_constant_delay(name):
    for b, cutoff in ((0.05, 0.0), (0.45, 20.0), (5.0, 0.0)):
        scene = mt.load_scene(name, ["controller.kind=wave", *CONSTANT_CHANNEL,
                                     f"controller.b={b}", f"controller.filter_cutoff={cutoff}"])
        traj = simulate.run(scene)
        energy, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert scale > 1e-3, (name, b)  # the ports did work: the check is not vacuous
        assert energy.min() >= -1e-9 * scale, (name, b, cutoff, energy.min())


def test_the_same_channel_energy_goes_negative_for_delayed_pd_and_varying_delay_wave():
    # The check above can fail: PD's channel generates energy while the slave bounces
    # on a stiff, lightly damped wall, and wave variables lose passivity when the delay
    # varies, packets are lost and waves are held between packets (the jitter scene's
    # channel: jitter, loss bursts, a packet every 10 ticks).
    pd_scene = mt.load_scene("contact_wall", STIFF_WALL_PD)
    assert metrics.compute(simulate.run(pd_scene))["channel_energy_min"] < 0
    jitter = mt.load_scene("contact_wall_jitter", ["controller.kind=wave"])
    assert metrics.compute(simulate.run(jitter))["channel_energy_min"] < 0


@pytest.mark.slow
def test_wave_matches_its_linear_model_and_reflects_the_force_in_steady_contact(
        agrees_with_model):
    scene = mt.load_scene("contact_wall", ["controller.kind=wave", "controller.b=2",
                                           "controller.filter_cutoff=20"])
    r = identify(scene, w_min=0.2, w_max=5.0, n_lines=8, periods=2)
    assert r.model == "wave"
    agrees_with_model(r)
    # Module docstring: at rest F_e = F_h exactly; the model's DC says the same.
    traj = mt.run(mt.load_scene("contact_wall", ["controller.kind=wave"]))
    held = (traj.t > 7.5) & (traj.t < 8.0)
    assert traj.contact[held].all()
    np.testing.assert_allclose(traj.f_e[held], scene.human.value, rtol=0.02)
    h0 = hybrid_matrix(np.array([1e-9j]), twoport_params(scene), "wave")[0]
    assert h0[0, 1] == pytest.approx(1.0, rel=1e-6)


def test_wave_keys_are_validated():
    with pytest.raises(SceneError, match="b = 0"):
        mt.load_scene("contact_wall", ["controller.kind=wave", "controller.b=0"])
    with pytest.raises(SceneError, match="filter_cutoff"):
        mt.load_scene("contact_wall", ["controller.kind=wave", "controller.filter_cutoff=-1"])


# ---------------------------------------------------------------------------
# tdpa
# ---------------------------------------------------------------------------


# Delayed PD generating energy on stiff walls and tdpa over it (passive at every tick;
# settled, bounded, or, on the 1000 N/m wall with little damping, bursting without
# settling: that loop is chaotic, a 1e-9 nudge of the wall moves x_s by 1e-3 rad
# within 15 s): claims of tests/verdicts.py, checked on nudged runs by test_verdicts.py.


@pytest.mark.parametrize("name", SCENES)
def test_tdpa_channel_is_passive_on_every_shipped_scene(name):
    traj = simulate.run(mt.load_scene(name, ["controller.kind=tdpa"]))
    energy, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
    assert scale > 1e-3
    assert energy.min() >= -1e-9 * scale, (name, energy.min())


def test_tdpa_has_no_linear_model_and_is_still_identified():
    from mj_teleop.controllers import get_spec

    assert get_spec("tdpa").linear_models == {}
    r = identify(mt.load_scene("contact_wall", ["controller.kind=tdpa"]), w_min=0.5,
                 w_max=5.0, n_lines=4, periods=1)
    assert r.model == "none" and np.isfinite(r.h_measured).all()


# ---------------------------------------------------------------------------
# mj-teleop compare
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_compare_writes_the_table_and_figures_with_a_user_kind(tmp_path):
    import csv

    from mj_teleop import controllers
    from mj_teleop.cli import main
    from mj_teleop.controllers import ControllerSpec, pd

    user = ControllerSpec("user_pd", pd.make, description="a user's kind (pd's law)")
    controllers.register(user)
    try:
        out = tmp_path / "cmp"
        code = main(["compare", "contact_wall", "free_motion", "--kinds", "wave,tdpa,user_pd",
                     "--set", "sim.duration=3", "--out", str(out)])
        assert code == 0
        rows = list(csv.DictReader((out / "compare.csv").open()))
        assert [(r["scene"], r["kind"]) for r in rows] == [
            (s, k) for s in ("contact_wall", "free_motion") for k in ("wave", "tdpa", "user_pd")]
        # Each row is metrics.compute of the same run made directly.
        scene = mt.load_scene("contact_wall", ["sim.duration=3", "controller.kind=wave"])
        direct = metrics.compute(simulate.run(scene))
        assert float(rows[0]["pos_err_rms_free"]) == direct["pos_err_rms_free"]
        assert float(rows[0]["channel_energy_generated"]) == direct["channel_energy_generated"]
        # The user's kind is pd's law: the same numbers as pd.
        pd_direct = metrics.compute(simulate.run(mt.load_scene(
            "contact_wall", ["sim.duration=3", "controller.kind=pd"])))
        assert float(rows[2]["pos_err_rms_free"]) == pd_direct["pos_err_rms_free"]
        assert "| contact_wall | tdpa | ok |" in (out / "compare.md").read_text()
        assert_names_its_build(runfolder.read_status(out))
        for name in ("contact_wall", "free_motion"):
            assert (out / f"compare_{name}.png").stat().st_size > 20_000
    finally:
        controllers.unregister("user_pd")


def test_compare_refuses_an_unknown_kind_and_writes_nothing(tmp_path, capsys):
    from mj_teleop.cli import main

    out = tmp_path / "cmp"
    assert main(["compare", "--kinds", "pd,nope", "--out", str(out)]) == 2
    assert "'nope'" in capsys.readouterr().err
    assert not out.exists()
