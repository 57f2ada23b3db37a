"""wave's options (controllers/wave.py): the local PD at either side, the observer's
estimate as the slave's wave force, against MuJoCo, closed forms and the channel energy.

The damper law itself is tested in test_architectures.py ("wave").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop import metrics, simulate
from mj_teleop._resources import scenes_dir
from mj_teleop.analysis import hybrid_matrix
from mj_teleop.controllers import wave
from mj_teleop.errors import SceneError
from mj_teleop.identify import identify
from mj_teleop.scene.blocks import controller_params, twoport_params

#: The single-link scenes (the arms with many joints have their own tests: test_jointed).
SCENES = sorted(p.stem for p in scenes_dir().glob("*.toml") if "[arms]" not in p.read_text())
#: The scene's own T1, T2 as a constant delay: no jitter, no loss, a packet every tick.
CONSTANT_CHANNEL = ["channel.model=constant", "channel.loss=0", "channel.ge_p=0",
                    "channel.packet_period=1"]
PD = ["controller.local=pd"]
BOTH_PD = ["controller.local=pd", "controller.master_local=pd"]
MASTER_PD = ["controller.master_local=pd"]
OBSERVER = ["controller.force=observer"]
PD_OBSERVER = ["controller.local=pd", "controller.force=observer"]


def _scene(name: str, *overrides: str):
    return mt.load_scene(name, ["controller.kind=wave", *overrides])


# ---------------------------------------------------------------------------
# The defaults are the damper, byte for byte: the golden cases ``wave[damper]`` and
# ``wave[damper,b=2,fc=20]`` (tests/golden/make_golden.py), whose arrays hash, on
# mujoco 4.0.0, to the sums taken on a5870a2 before the options existed.
# ---------------------------------------------------------------------------


def test_the_wave_filter_runs_at_the_control_tick():
    # A step of the arriving wave through y_k = a y_k-1 + (1 - a) w, a = exp(-w_c tick):
    # after n ticks y = 1 - exp(-w_c n tick), the first-order low-pass the model assumes.
    for opts in ([], PD):
        scene = _scene("contact_wall", "sim.control_dt=0.002", "controller.filter_cutoff=20",
                       *opts)
        _, slave = wave.make(controller_params(scene))
        for _ in range(25):
            slave.command(0.0, 0.0, (0.0, 0.0, 0.0, 1.0), 0.0)
        assert slave.w_in == pytest.approx(1.0 - math.exp(-20.0 * 25 * 0.002), rel=1e-12)


# ---------------------------------------------------------------------------
# The linear model against closed forms (no delay, no filter)
# ---------------------------------------------------------------------------


def _closed_form(scene, w):
    """h at zero delay.  With the joint's own force encoded the channel is a rigid
    link between the two ports, so the chain is master arm, the master PD, the slave PD,
    slave arm (the PDs in series, a damper side adding none); with F = F̂_e exact
    (L_e -> inf, true nominal) and the slave PD, the master feels F_e itself."""
    p, c, o = scene.plant, scene.controller, scene.controller.options
    s = 1j * w
    z_m, z_s = p.m_m * s + p.c_m, p.m_s * s + p.c_s
    c_m, c_s, b = c.B_m + c.K_m / s, c.B_s + c.K_s / s, o.b
    if o.force == "command":
        inv = (1 / c_m if o.master_local == "pd" else 0) + (1 / c_s if o.local == "pd" else 0)
        if o.master_local == o.local == "damper":  # rigid: h = [[Z_m + Z_s, 1], [-1, 0]]
            h12, h22 = np.ones_like(s), np.zeros_like(s)
        else:  # the PDs in series, k, between the master and the slave arm
            k = 1 / inv
            h12, h22 = k / (z_s + k), 1 / (z_s + k)
        return np.array([[z_m + z_s * h12, h12], [-h12, h22]]).transpose(2, 0, 1)
    if o.local == "pd":  # master damper: V_m = V_sd, F_h = Z_m V_m + F_e
        return np.array([[z_m, np.ones_like(s)], [-c_s / (z_s + c_s), 1 / (z_s + c_s)]]
                        ).transpose(2, 0, 1)
    # damper decoding U_s, encoding F_e: Z_s V_s = 2b (V_m - V_s), F_h = (Z_m + b) V_m - b V_s + F_e
    g = 2 * b / (z_s + 2 * b)
    return np.array([[z_m + b - b * g, np.ones_like(s)], [-g, np.zeros_like(s)]]
                    ).transpose(2, 0, 1)


@pytest.mark.parametrize("opts", [[], PD, MASTER_PD, BOTH_PD, OBSERVER, PD_OBSERVER],
                         ids=["damper", "pd", "master_pd", "both_pd", "observer", "pd_observer"])
def test_the_linear_model_without_delay_is_the_closed_form(opts):
    scene = _scene("contact_wall", "channel.T1=0", "channel.T2=0", "controller.b=2",
                   "controller.K_s=3", *opts)
    w = np.logspace(-1, 2, 7)
    h = hybrid_matrix(1j * w, twoport_params(scene).replace(L_e=1e12), "wave")
    np.testing.assert_allclose(h, _closed_form(scene, w), rtol=1e-6, atol=1e-9)


# ---------------------------------------------------------------------------
# MuJoCo against the linear model, and the steady state
# ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("opts", [PD, MASTER_PD, OBSERVER, PD_OBSERVER],
                         ids=["pd", "master_pd", "observer", "pd_observer"])
def test_each_option_matches_its_linear_model_in_mujoco(opts, agrees_with_model):
    scene = _scene("contact_wall", "controller.b=2", "controller.filter_cutoff=20", *opts)
    r = identify(scene, w_min=0.2, w_max=5.0, n_lines=8, periods=2)
    assert r.model == "wave"
    agrees_with_model(r)
    # The damper's model misses the same measurement: the option's rows are what matched.
    damper = hybrid_matrix(1j * r.w, twoport_params(_scene(
        "contact_wall", "controller.b=2", "controller.filter_cutoff=20")), "wave")
    ratio = damper / r.h_measured
    assert (np.abs(20 * np.log10(np.abs(ratio))).max() > 1.0
            or np.degrees(np.abs(np.angle(ratio))).max() > 5.0)


@pytest.mark.parametrize("opts", [PD, BOTH_PD, MASTER_PD, OBSERVER, PD_OBSERVER],
                         ids=["pd", "both_pd", "master_pd", "observer", "pd_observer"])
def test_steady_contact_matches_the_closed_form(opts):
    # Module docstring: at rest F_e = F_h; K_s (x_sd - x_s) = F_e with the slave PD;
    # K_m (x_m - x_md) = F_h with the master's (x_sd, x_md logged as s_s, s_m).  The
    # observer's loop settles more slowly: the push is held to 20 s.
    scene = _scene("contact_wall", "sim.duration=20", "human.t_stop=20", *opts)
    traj = mt.run(scene)
    held = (traj.t > 19.0) & (traj.t < 20.0)
    assert traj.contact[held].all()
    c, f_h = scene.controller, scene.human.value
    np.testing.assert_allclose(traj.f_h[held], f_h, rtol=1e-9)
    np.testing.assert_allclose(traj.f_e[held], f_h, rtol=0.02)  # MuJoCo's contact torque
    if "controller.local=pd" in opts:
        np.testing.assert_allclose(c.K_s * (traj.s_s - traj.x_s)[held], traj.f_e[held],
                                   rtol=0.02)
    if "controller.master_local=pd" in opts:
        np.testing.assert_allclose(c.K_m * (traj.x_m - traj.s_m)[held], f_h, rtol=0.02)
    else:
        assert not traj.s_m.any()
    h0 = hybrid_matrix(np.array([1e-9j]), twoport_params(scene), "wave")[0]
    assert h0[0, 1] == pytest.approx(1.0, rel=1e-6)


# ---------------------------------------------------------------------------
# Channel energy with the local PD
# ---------------------------------------------------------------------------


def _pd_energy(x, x_d, K: float, B: float, dt: float) -> np.ndarray:
    """The PD element's stored plus dissipated energy at each tick (module docstring):
    K e_k^2/2 + (B/dt - K/2) sum_{j<k} (e_j+1 - e_j)^2, less K e_0^2/2, e = x_d - x."""
    e = x_d - x
    dissipated = np.concatenate(([0.0], np.cumsum(np.diff(e) ** 2)))
    return K * e ** 2 / 2 + (B / dt - K / 2) * dissipated - K * e[0] ** 2 / 2


def _wave_energy(scene, traj) -> np.ndarray:
    """The joint-port energy less the PD elements': what the waves themselves hold."""
    c, o, dt = scene.controller, scene.controller.options, scene.sim.tick
    e = metrics.channel_energy(traj)
    if o.local == "pd":
        e = e - _pd_energy(traj.x_s, traj.s_s, c.K_s, c.B_s, dt)
    if o.master_local == "pd":
        e = e - _pd_energy(-traj.x_m, -traj.s_m, c.K_m, c.B_m, dt)
    return e


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_pd_channel_is_passive_at_every_tick_under_a_constant_delay(name):
    for opts in (PD, BOTH_PD):
        scene = _scene(name, *CONSTANT_CHANNEL, *opts)
        traj = simulate.run(scene)
        energy, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert scale > 1e-3, (name, opts)
        assert energy.min() >= -1e-9 * scale, (name, opts, energy.min())
        # The joints' energy less the PDs' (x_sd, x_md from s): the waves', >= 0 too.
        assert _wave_energy(scene, traj).min() >= -1e-9 * scale, (name, opts)


def test_a_sampled_spring_below_colgates_damping_makes_energy_the_waves_do_not():
    # K_s = 100, tick 1 ms: B_s >= K_s dt/2 = 0.05 keeps the joint-port energy >= 0;
    # B_s = 0 lets the sampled spring generate energy against the paper's stiff wall,
    # while the waves' own energy stays >= 0 (the port is still the exact transform).
    for B, passive in ((0.0, False), (0.05, True)):
        scene = _scene("paper_table2", *CONSTANT_CHANNEL, *PD, "controller.K_s=100",
                       f"controller.B_s={B}", "sim.duration=9")
        traj = simulate.run(scene)
        energy, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert bool(energy.min() >= -1e-9 * scale) is passive, (B, energy.min())
        assert _wave_energy(scene, traj).min() >= -1e-9 * scale, B


def test_the_observers_force_loses_the_joint_port_guarantee():
    # force = "observer": the wave transform is exact in (velocity, F̂_e), not in the
    # torque at the joint; the joint-port energy goes negative (module docstring).
    for opts in (OBSERVER, PD_OBSERVER):
        traj = simulate.run(_scene("free_motion", *CONSTANT_CHANNEL, *opts))
        energy, scale = metrics.channel_energy(traj), metrics.channel_energy_scale(traj)
        assert energy.min() < -1e-3 * scale, opts


@pytest.mark.parametrize("name", SCENES)
def test_with_the_pd_the_observers_channel_is_passive_in_its_own_port_variables(name):
    # force = "observer", local = "pd": the slave's port is (x_sd, F̂_e), x_sd logged as
    # s_s and F̂_e as f_e_hat (the estimate the command used); the master's its joint.
    traj = simulate.run(_scene(name, *CONSTANT_CHANNEL, *PD_OBSERVER))
    work = traj.u_m[:-1] * np.diff(traj.x_m) + traj.f_e_hat[:-1] * np.diff(traj.s_s)
    energy = np.concatenate(([0.0], -np.cumsum(work)))
    scale = float(np.abs(work).sum())
    assert scale > 1e-3
    assert energy.min() >= -1e-9 * scale, (name, energy.min())


@pytest.mark.parametrize("opts", [BOTH_PD, PD_OBSERVER], ids=["both_pd", "pd_observer"])
def test_fast_and_reference_loops_agree(opts):
    scene = _scene("contact_wall", "sim.duration=2.5", *opts)
    fast, ref = simulate.run(scene), simulate.reference_run(scene)
    for name in fast.columns:
        np.testing.assert_array_equal(fast[name], ref[name], err_msg=name)


# ---------------------------------------------------------------------------
# Bad keys
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("key, value, accepted", [
    ("local", "pid", "'damper', 'pd'"),
    ("master_local", "spring", "'damper', 'pd'"),
    ("force", "sensor", "'command', 'observer'"),
])
def test_bad_option_values_name_the_key_the_value_and_the_choices(key, value, accepted):
    with pytest.raises(SceneError, match=f"{key} = '{value}': must be one of {accepted}"):
        _scene("contact_wall", f"controller.{key}={value}")
    with pytest.raises(SceneError, match=f"controller.{key}"):
        _scene("contact_wall", f"controller.{key}=3")
