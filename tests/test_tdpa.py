"""Time-domain passivity over any architecture (``controllers/tdpa.py``): the two
passivity-controller rules against their own inequalities, the layer against the
architecture it wraps, and the channel energy (``metrics.channel_energy``) under a
varying delay, in MuJoCo.
"""

from __future__ import annotations

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop import metrics, simulate
from mj_teleop.controllers.base import StatePacket
from mj_teleop.controllers.tdpa import TDPASide
from mj_teleop.errors import SceneError
from mj_teleop.scene import from_dict, to_dict

BASES = ["pd", "smc", "wave", "four_channel"]


class _Fixed:
    """A base controller whose impedance command is fixed; it records its updates."""

    Packet = StatePacket

    def __init__(self, command):
        self._command, self.s, self.updates = command, 0.0, []

    def initial_packet(self, x, v):
        return (x, v, 0.0)

    def send(self, x, v, f_hat):
        return (x, v, f_hat)

    def command(self, x, v, received, f_hat):
        return self._command

    def update(self, v_new, u_applied, f_hat):
        self.updates.append(u_applied)


def _applied(cmd, x, v_new):
    K, B, x_ref, v_ref, tau_ff = cmd
    return K * (x_ref - x) + B * (v_ref - v_new) + tau_ff


def test_bound_mode_never_outputs_more_than_the_observed_energy_whatever_the_step_ends_with():
    # For random base commands, budgets W and velocities, the command the bound rule
    # gives makes the step's output u(v') v' dt <= W for EVERY v' (checked on a dense
    # grid of v' and at the worst v' of the parabola), W <= 0 included.
    rng = np.random.default_rng(7)
    dt = 1e-3
    v_new = np.linspace(-50.0, 50.0, 20001)
    n_limited = 0
    for _ in range(400):
        K, B = rng.uniform(0, 5), rng.uniform(0.01, 2)
        base_cmd = (K, B, rng.normal(), rng.normal(), rng.normal(scale=3))
        w = rng.choice([rng.uniform(-1e-3, 0), 0.0, rng.uniform(0, 1e-3),
                        rng.uniform(0, 1e-6)])
        side = TDPASide(_Fixed(base_cmd), dt, max_damping=rng.uniform(1, 100), mode="bound")
        x, v = rng.normal(), rng.normal()
        cmd = side.command(x, v, (0.0, 0.0, 0.0, w), 0.0)  # e_out = 0: W = the e_in received
        out = _applied(cmd, x, v_new) * v_new * dt
        K2, B2, xr, vr, ff = cmd
        a = K2 * (xr - x) + B2 * vr + ff
        worst = a / (2 * B2)
        assert out.max() <= max(w, 0.0) + 1e-15, (base_cmd, w, cmd)
        assert _applied(cmd, x, worst) * worst * dt <= max(w, 0.0) + 1e-15
        n_limited += cmd != base_cmd
    assert n_limited > 100  # the rule acted in many cases: the check is not vacuous


def test_the_base_advances_with_the_torque_its_own_law_commanded():
    # smc's sliding variable (eq. (25)) integrates its own PD part: the base's update
    # must get u_base(v') = K (x_ref - x) + B (v_ref - v') + tau_ff, not the torque that
    # the passivity controller's damping and force shedding left.
    base_cmd = (2.0, 0.3, 0.5, 0.1, 0.7)
    for mode in ("predict", "bound"):
        base = _Fixed(base_cmd)
        side = TDPASide(base, 1e-3, max_damping=50.0, mode=mode)
        x, v, v_new = 0.0, 0.8, 0.75
        cmd = side.command(x, v, (0.0, 0.0, 0.0, 1e-7), 0.0)  # a small budget: it acts
        assert cmd != base_cmd
        u = _applied(cmd, x, v_new)
        side.update(v_new, u, 0.0)
        assert base.updates[-1] == pytest.approx(_applied(base_cmd, x, v_new), rel=1e-12)
        # The port's energy: what the torque applied put into the channel.
        assert side.e_in - side.e_out == pytest.approx(-u * v_new * 1e-3, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("base", ["smc", "pd", "four_channel"])
def test_tdpa_is_its_base_bit_for_bit_while_the_passivity_controller_is_idle(base):
    # The layer adds damping up to max(max_damping, B).  On Table 2's scene B = 450 is
    # above the default max_damping = 100, so the layer adds nothing, even at the ticks
    # where the observer asks for damping (o > W on 1556 / 2280 / 7411 side-ticks for
    # smc / pd / four_channel): it must then be invisible, every column equal.
    plain = simulate.run(mt.load_scene("paper_table2", [f"controller.kind={base}"]))
    layered = simulate.run(mt.load_scene("paper_table2", ["controller.kind=tdpa",
                                                          f"controller.base={base}"]))
    assert (layered.s_m == 0).all() and (layered.s_s == 0).all()
    for name in plain.columns:
        if name not in ("s_m", "s_s"):  # tdpa logs its added damping there
            np.testing.assert_array_equal(plain[name], layered[name], err_msg=name)


@pytest.mark.slow
def test_wave_loses_passivity_under_a_varying_delay_and_tdpa_bound_restores_it():
    # The acceptance of issue 11: with the delay varied as in the network issue (the
    # jitter scene: jitter, Gilbert-Elliott loss, a packet every 10 ticks), wave
    # variables generate energy; the same waves under tdpa's bound rule keep the channel
    # energy >= 0 at every tick.
    for b in (0.1, 0.45, 1.0):
        sets = ["sim.duration=20", f"controller.b={b}"]
        wave = simulate.run(mt.load_scene("contact_wall_jitter",
                                          ["controller.kind=wave", *sets]))
        e, scale = metrics.channel_energy(wave), metrics.channel_energy_scale(wave)
        assert e.min() < -1e-3 * scale, (b, e.min(), scale)
        traj = simulate.run(mt.load_scene("contact_wall_jitter", [
            "controller.kind=tdpa", "controller.base=wave", "controller.mode=bound", *sets]))
        e, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert scale > 1e-2
        assert e.min() >= -1e-9 * scale, (b, e.min(), scale)
        assert (traj.s_m > 0).any() or (traj.s_s > 0).any()  # it acted


@pytest.mark.slow
def test_predict_mode_is_not_enough_for_wave_under_a_varying_delay():
    # What the README says of the predict rule: on waves over the jitter channel its
    # one-step prediction misses (the wave's command jumps with each packet) and the
    # channel energy goes below 0 by more than 1% of the port work.
    traj = simulate.run(mt.load_scene("contact_wall_jitter", [
        "controller.kind=tdpa", "controller.base=wave", "sim.duration=20"]))
    e, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
    assert e.min() < -1e-2 * scale


SCENES = ["contact_wall", "contact_wall_jitter", "contact_wall_trace", "free_motion",
          "paper_table2"]


@pytest.mark.slow
@pytest.mark.parametrize("base", BASES)
def test_bound_mode_is_passive_at_every_tick_on_every_base_and_channel(base):
    for name in SCENES:
        traj = simulate.run(mt.load_scene(name, ["controller.kind=tdpa", f"controller.base={base}",
                                                 "controller.mode=bound", "sim.duration=12"]))
        e, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert scale > 1e-3, (name, base)
        assert e.min() >= -1e-9 * scale, (name, base, e.min(), scale)


@pytest.mark.slow
def test_four_channel_generates_energy_under_jitter_and_tdpa_removes_it():
    plain = simulate.run(mt.load_scene("contact_wall_jitter", ["controller.kind=four_channel",
                                                               "sim.duration=20"]))
    e, scale = metrics.channel_energy(plain), metrics.channel_energy_scale(plain)
    assert e.min() < -1e-3 * scale
    for mode in ("predict", "bound"):
        traj = simulate.run(mt.load_scene("contact_wall_jitter", [
            "controller.kind=tdpa", "controller.base=four_channel", f"controller.mode={mode}",
            "sim.duration=20"]))
        e, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert e.min() >= -1e-9 * scale, (mode, e.min())


def test_fast_and_reference_loops_agree_on_a_layered_architecture():
    scene = mt.load_scene("contact_wall_jitter", ["controller.kind=tdpa", "controller.base=smc",
                                                  "controller.mode=bound", "sim.duration=3"])
    fast, ref = simulate.run(scene), simulate.reference_run(scene)
    for name in fast.columns:
        np.testing.assert_array_equal(fast[name], ref[name], err_msg=name)


def test_the_base_and_its_keys_round_trip_through_the_scene_file(tmp_path):
    scene = mt.load_scene("contact_wall", ["controller.kind=tdpa", "controller.base=wave",
                                           "controller.b=2", "controller.mode=bound"])
    o = scene.controller.options
    assert (o.base, o.mode, o.base_options.b) == ("wave", "bound", 2.0)
    again = from_dict(to_dict(scene), name=scene.name)
    assert again.controller == scene.controller
    # The default base (pd) has no keys of its own; wave's defaults fill in when unset.
    assert mt.load_scene("contact_wall", ["controller.kind=tdpa"]).controller.options.base_options \
        is None
    w = mt.load_scene("contact_wall", ["controller.kind=tdpa", "controller.base=wave"])
    from mj_teleop.controllers.wave import WaveConfig

    assert w.controller.options.base_options == WaveConfig()


@pytest.mark.parametrize("sets, named", [
    (["controller.base=tdpa"], "controller.base = 'tdpa'"),
    (["controller.base=nope"], "controller.base = 'nope'"),
    (["controller.mode=exact"], "mode = 'exact'"),
    (["controller.base=wave", "controller.b=0"], "b = 0.0"),
    (["controller.b=2"], "unknown key 'controller.b'"),  # b is wave's key, base is pd
    (["controller.max_damping=0"], "max_damping = 0.0"),
])
def test_bad_tdpa_keys_are_refused_naming_the_key(sets, named):
    with pytest.raises(SceneError, match=named.replace("(", r"\(")):
        mt.load_scene("contact_wall", ["controller.kind=tdpa", *sets])


def test_compare_takes_a_layered_kind_with_its_keys_as_a_column(tmp_path):
    import csv

    from mj_teleop.cli import main

    out = tmp_path / "cmp"
    assert main(["compare", "contact_wall", "--kinds", "smc, tdpa(base=smc, mode=bound)",
                 "--set", "sim.duration=3", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "compare.csv").open()))
    assert [r["kind"] for r in rows] == ["smc", "tdpa(base=smc,mode=bound)"]
    direct = metrics.compute(simulate.run(mt.load_scene("contact_wall", [
        "sim.duration=3", "controller.kind=tdpa", "controller.base=smc",
        "controller.mode=bound"])))
    for key in ("force_reflection_err_rms", "pos_err_rms_contact", "f_e_peak"):
        assert float(rows[1][key]) == pytest.approx(direct[key], rel=1e-12)


@pytest.mark.parametrize("kinds, named", [("smc,tdpa(base=smc", "'(' without its ')'"),
                                          ("smc)", "')' without its '('"),
                                          ("tdpa(base)", "'base' is not key=value"),
                                          ("smc,,pd", "an empty item"),
                                          ("tdpa(base=nope)", "controller.base = 'nope'")])
def test_compare_refuses_a_bad_kinds_list_and_writes_nothing(tmp_path, capsys, kinds, named):
    from mj_teleop.cli import main

    out = tmp_path / "cmp"
    assert main(["compare", "--kinds", kinds, "--set", "sim.duration=1", "--out", str(out)]) == 2
    assert named in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("base", ["smc", "four_channel"])
def test_predict_mode_is_passive_on_every_shipped_scene_for_a_smooth_base(base):
    # pd's case is tests/test_architectures.py's; wave under jitter is the exception above.
    for name in SCENES:
        traj = simulate.run(mt.load_scene(name, ["controller.kind=tdpa",
                                                 f"controller.base={base}"]))
        e, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert scale > 1e-3, (name, base)
        assert e.min() >= -1e-9 * scale, (name, base, e.min(), scale)
