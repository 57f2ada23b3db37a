"""The closed loop in MuJoCo against the paper's equations and MuJoCo's own contact force.

References used here, all independent of the code under test:
  * scipy's ZOH discretisation of L/(s + L) (eqs. 34-35) applied to the true
    torques (f_h as applied by the hand actuator, f_e as MuJoCo's contact
    constraint force on the slave joint);
  * the error transfer s/(s + L) implied by (34) for a sine;
  * the steady states of the desired models (21), (28), and of the PD loop;
  * the definition of the delay, x^T(t) = x(t - T).
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import zoh_lowpass
from scipy import signal

import mj_teleop as mt
from mj_teleop.scene.blocks import link_params
from mj_teleop.trajectory import CHANNEL_COLUMNS, COLUMNS, PACKET_ARRAYS

SCENES = sorted((Path(__file__).resolve().parents[1] / "scenes").glob("*.toml"))


def run(name: str, *overrides: str) -> mt.Trajectory:
    return mt.run(mt.load_scene(name, list(overrides)))


def test_at_rest_with_no_human_torque_everything_stays_exactly_zero():
    traj = run("contact_wall", "human.value=0.0", "sim.duration=2.0")
    for name in COLUMNS:
        if name != "t" and name not in CHANNEL_COLUMNS:
            assert np.all(traj[name] == 0), name
    # The channel's columns are the constant channel's: age min(k + 1, T) ticks, new from T.
    k, T = np.arange(len(traj)), 100
    np.testing.assert_array_equal(traj.delay_m2s, np.minimum(k + 1, T) * 0.001)
    np.testing.assert_array_equal(traj.fresh_s2m, k >= T)


def test_constant_human_torque_is_estimated_to_one_ppm_within_3_s():
    traj = run("free_motion", "human.profile=constant", "human.value=0.2", "sim.duration=3.0")
    rel = np.abs(traj.f_h - traj.f_h_hat) / 0.2
    assert np.all(traj.f_h == 0.2)
    assert rel[-1] < 1e-6
    # Eq. (9) with f' = 0: the error decays as exp(-L t), sample for sample.
    k = np.arange(len(traj))
    alpha = np.exp(-12.0 * traj.dt)
    np.testing.assert_allclose(rel[:1000], alpha ** k[:1000], rtol=1e-6)


def test_sine_estimation_error_has_the_amplitude_of_s_over_s_plus_L():
    A, freq, L = 0.2, 0.5, 12.0
    traj = run("free_motion", f"human.amplitude={A}", f"human.frequency={freq}",
               "sim.duration=12.0")
    w = 2 * np.pi * freq
    steady = traj.t >= 4.0  # 48 observer time constants
    t, e = traj.t[steady], (traj.f_h - traj.f_h_hat)[steady]
    # Least-squares fit of e = a sin(wt) + b cos(wt) over whole periods.
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])
    (a, b), *_ = np.linalg.lstsq(basis, e, rcond=None)
    expected = A * w / np.sqrt(w**2 + L**2)
    assert np.hypot(a, b) == pytest.approx(expected, rel=0.02)


def test_environment_estimate_is_the_lowpass_of_mujocos_contact_torque():
    traj = run("contact_wall")
    scene = mt.load_scene("contact_wall")
    assert traj.contact.any() and (~traj.contact).any()
    ref = zoh_lowpass(traj.f_e, scene.controller.L_e, scene.sim.dt)
    peak = np.abs(traj.f_e).max()
    assert np.abs(traj.f_e_hat - ref).max() <= 0.01 * peak
    # And, while the push is held (t_stop = 8 s) and the contact settled, it reaches it.
    held = (traj.t > 7.0) & (traj.t < 8.0)
    assert traj.contact[held].all()
    assert np.all(np.abs(traj.f_e_hat[held] - traj.f_e[held]) <= 0.01 * np.abs(traj.f_e[held]))


def test_human_estimate_is_the_lowpass_of_the_applied_torque_under_stiff_gains():
    """paper_table2: an impedance hand (implicit B_h) on a master with B/m = 2.5e5 1/s.

    Using ``actuator_force`` (evaluated at the old velocity) instead of the
    torque actually applied would be off by B dv, some 250 times the inertial term.
    """
    traj = run("paper_table2", "sim.duration=10.0")
    ref = zoh_lowpass(traj.f_h, 12.0, 1e-3)
    assert np.abs(traj.f_h_hat - ref).max() <= 1e-6 * np.abs(traj.f_h).max()


@pytest.mark.parametrize("kind, theta", [("smc", 0.6), ("smc", 0.3), ("pd", 0.0)])
def test_contact_steady_state_follows_the_desired_models_21_28(kind, theta):
    f_h = 0.3
    traj = run("contact_wall", f"controller.kind={kind}", f"controller.theta_m={theta}",
               f"controller.theta_s={theta}", "human.t_stop=-1.0", "sim.duration=15.0")
    K = 0.85
    assert traj.contact[-1] and traj.f_h[-1] == f_h
    gap = traj.x_m[-1] - traj.x_s[-1]
    expected_gap = (1 - theta) * f_h / K if kind == "smc" else f_h / K
    assert gap == pytest.approx(expected_gap, rel=0.02)
    assert traj.f_e[-1] == pytest.approx(f_h, rel=0.02)


def test_delays_are_exact_sample_for_sample_with_T1_not_T2():
    traj = run("free_motion", "channel.T1=0.137", "channel.T2=0.3", "sim.duration=2.0")
    n1, n2 = 137, 300
    np.testing.assert_array_equal(traj.x_m_T[n1:], traj.x_m[:-n1])
    np.testing.assert_array_equal(traj.v_m_T[n1:], traj.v_m[:-n1])
    np.testing.assert_array_equal(traj.f_h_hat_T[n1:], traj.f_h_hat[:-n1])
    np.testing.assert_array_equal(traj.x_s_T[n2:], traj.x_s[:-n2])
    np.testing.assert_array_equal(traj.f_e_hat_T[n2:], traj.f_e_hat[:-n2])
    # Before the first sample arrives the receiver sees the sender's initial state.
    assert np.all(traj.x_m_T[:n1] == traj.x_m[0]) and np.all(traj.x_s_T[:n2] == traj.x_s[0])
    assert np.abs(traj.x_m).max() > 0.01  # the signals do move


def test_paper_table2_runs_its_full_duration_finite_and_bounded():
    scene = mt.load_scene("paper_table2")
    traj = mt.run(scene)
    assert traj.complete and len(traj) == scene.sim.n_steps
    for name in COLUMNS:
        assert np.all(np.isfinite(traj[name].astype(float))), name
    amplitude = scene.human.amplitude
    assert np.abs(traj.x_m).max() < 1.5 * amplitude
    assert np.abs(traj.x_s).max() < 1.5 * amplitude
    # The slave follows the master (delayed by T1) through the whole run.
    assert np.sqrt(np.mean((traj.x_s - traj.x_m_T) ** 2)) < 0.2 * amplitude
    # No growing oscillation (the analysis cannot decide this loop, so the run
    # must): content above 2 Hz, far above the 0.05 Hz intent, compared over
    # two windows one intent period (20 s) apart.
    b, a = signal.butter(4, 2.0, "highpass", fs=1.0 / scene.sim.dt)
    fast = np.abs(signal.filtfilt(b, a, traj.x_s))
    early, late = fast[(traj.t >= 10) & (traj.t < 20)], fast[(traj.t >= 30) & (traj.t < 40)]
    assert early.max() > 0  # there is fast content to compare
    assert late.max() < 1.25 * early.max()


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_shipped_scene_runs_finite_and_bit_identically(path, tmp_path):
    scene = mt.load_scene(path)
    a = mt.run(scene).save(tmp_path / "a.npz")
    b = mt.run(mt.load_scene(path)).save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    traj = mt.Trajectory.load(a)
    assert len(traj) == scene.sim.n_steps
    for name in COLUMNS:
        assert np.all(np.isfinite(traj[name].astype(float))), name


# ---------------------------------------------------------------------------
# The fast loop against the plain reference loop; the controller interface
# ---------------------------------------------------------------------------

REFERENCE_CASES = [(p.stem, ()) for p in SCENES] + [
    ("contact_wall", ("controller.kind=pd",)),
    ("contact_wall", ("controller.nominal.m_s=0.0025", "channel.T2=0.037")),
]


@pytest.mark.parametrize("name, overrides", REFERENCE_CASES,
                         ids=[f"{n}{'+' + ','.join(o) if o else ''}" for n, o in REFERENCE_CASES])
def test_run_gives_the_reference_loops_arrays_exactly(name, overrides):
    from mj_teleop.simulate import reference_run

    scene = mt.load_scene(name, ["sim.duration=2.5", *overrides])
    fast, ref = mt.run(scene), reference_run(scene)
    assert len(fast) == len(ref) == scene.sim.n_steps
    for c in COLUMNS:
        np.testing.assert_array_equal(fast[c], ref[c], err_msg=c)
    assert set(fast.packets) == set(ref.packets) == set(PACKET_ARRAYS)
    for k in PACKET_ARRAYS:
        np.testing.assert_array_equal(fast.packets[k], ref.packets[k], err_msg=k)


class VaryingDamping:
    """A user controller: PD whose damping doubles while the arm moves fast (varies K, B)."""

    from mj_teleop.controllers.base import StatePacket as Packet

    def __init__(self, K, B):
        self.K, self.B, self.s = K, B, 0.0

    def initial_packet(self, x, v):
        return self.Packet(x, v, 0.0)

    def send(self, x, v, f_hat):
        return self.Packet(x, v, f_hat)

    def command(self, x, v, received, f_hat):
        B = 2.0 * self.B if abs(v) > 0.05 else self.B
        return (self.K, B, received.x, received.v, 0.01 * f_hat)

    def update(self, v_new, u_applied, f_hat):
        self.s += u_applied * 1e-3  # some internal state, logged as s


def test_user_controllers_run_and_their_gain_changes_are_applied():
    """Gains that change are re-set in the bias: the fast loop equals the reference loop,
    which sets them every tick; and the varied damping does change the run."""
    from mj_teleop.simulate import reference_run

    scene = mt.load_scene("contact_wall", ["sim.duration=3.0"])
    c = scene.controller

    def pair():
        return VaryingDamping(c.K_m, c.B_m), VaryingDamping(c.K_s, c.B_s)

    fast = mt.run(scene, controllers=pair())
    ref = reference_run(scene, controllers=pair())
    for col in COLUMNS:
        np.testing.assert_array_equal(fast[col], ref[col], err_msg=col)
    assert np.any(np.abs(fast.v_m) > 0.05) and np.any(np.abs(fast.v_m) < 0.05)
    plain = mt.run(scene.replace(controller=dataclasses.replace(c, kind="pd")))
    assert not np.array_equal(plain.x_s, fast.x_s)
    np.testing.assert_array_equal(fast.s_m[1:], np.cumsum(fast.u_m * 1e-3)[:-1])


def test_divergence_is_reported_at_the_same_tick_whatever_log_every(write_scene):
    """Rows kept or not, the run stops at the first bad tick and names the same signal."""
    from test_cli import DIVERGING

    path = write_scene(DIVERGING.format(m_hat=1.0))
    seen = []
    for every in (1, 3, 7):
        with pytest.raises(mt.DivergenceError) as exc:
            mt.run(mt.load_scene(path, [f"sim.log_every={every}"]))
        traj = exc.value.trajectory
        assert not traj.complete and np.all(traj.t < exc.value.time)
        assert len(traj) == -(-round(exc.value.time / 0.001) // every)
        seen.append((exc.value.time, exc.value.signal))
    assert seen[0] == seen[1] == seen[2], seen
    assert seen[0][1] == "v_m"


@pytest.mark.parametrize("every", [1, 3])
def test_a_diverged_run_keeps_the_channels_record_up_to_the_bad_tick(write_scene, every):
    """Over a jittery, lossy channel: the channel columns and packets of the partial
    trajectory are the links' own record over the ticks before the divergence."""
    from test_cli import DIVERGING

    from mj_teleop.channel import make_channel, packet_fates

    path = write_scene(DIVERGING.format(m_hat=1.0))
    scene = mt.load_scene(path, [f"sim.log_every={every}", 'channel.model="jitter"',
                                 "channel.jitter=0.02", "channel.loss=0.3"])
    with pytest.raises(mt.DivergenceError) as exc:
        mt.run(scene)
    traj, k = exc.value.trajectory, round(exc.value.time / scene.sim.dt)
    assert k > 200
    for d, link in zip(("m2s", "s2m"), make_channel(link_params(scene), 0.0, 0.0), strict=True):
        for _ in range(k):
            link.transmit(0.0)
        rec = link.record()
        np.testing.assert_array_equal(traj[f"delay_{d}"], rec.age[::every] * scene.sim.dt)
        np.testing.assert_array_equal(traj[f"fresh_{d}"], rec.fresh[::every])
        np.testing.assert_array_equal(traj.packets[f"packet_send_{d}"], rec.packet_send)
        np.testing.assert_array_equal(traj.packets[f"packet_fate_{d}"], packet_fates(rec))
        assert rec.lost.any() and rec.packet_send.max() < k


# ---------------------------------------------------------------------------
# Physics finer than control: sim.control_dt = S x sim.dt
# ---------------------------------------------------------------------------

FINE = ["sim.dt=0.0002", "sim.control_dt=0.001"]  # S = 5 physics steps per control tick


def _recording_mj_step(monkeypatch, plant_ids):
    """Wrap MuJoCo's physics steps (``mj_step``, and ``mj_step2``, which ends the step
    ``mj_step1`` began: the loop reads the arms between the two): per physics step, the
    command MuJoCo was given (ctrl, and the motors' bias K, B) and, after the step, the
    slave's contact torque."""
    import mujoco

    seen = []

    def recording(real):
        def step(m, d, *args, **kwargs):
            seen.append((d.ctrl.copy(), m.actuator_biasprm[:, 1:3].copy()))
            real(m, d, *args, **kwargs)
            seen[-1] += (-float(d.qfrc_constraint[plant_ids]),)
        return step

    for name in ("mj_step", "mj_step2"):
        monkeypatch.setattr(mujoco, name, recording(getattr(mujoco, name)))
    return seen


def test_control_dt_holds_the_command_over_each_five_physics_steps(monkeypatch, tmp_path):
    from mj_teleop.paper_pair import as_mjcf_pair
    from mj_teleop.simulate_jointed import arm_plant

    scene = mt.load_scene("contact_wall", ["sim.duration=3.0", *FINE])
    assert scene.sim.substeps == 5 and scene.sim.n_steps == 3000 and scene.T1_ticks == 100
    # the run is the n = 1 case of the one loop: the slave's joint in that pair's model
    slave = arm_plant(as_mjcf_pair(scene, tmp_path), visuals=False).dofs_s[0]
    seen = _recording_mj_step(monkeypatch, slave)
    traj = mt.run(scene)
    assert len(seen) == 5 * len(traj) == 15000
    ctrl = np.array([c for c, _, _ in seen]).reshape(len(traj), 5, -1)
    bias = np.array([b for _, b, _ in seen]).reshape(len(traj), 5, -1)
    for held in (ctrl, bias):  # constant within each control tick ...
        np.testing.assert_array_equal(held, np.repeat(held[:, :1], 5, axis=1))
    # ... and, once the push starts (t_start = 0.5 s), it changes at every tick.
    changes = np.any(np.diff(ctrl[:, 0], axis=0) != 0, axis=1)
    assert changes[500:].all() and not changes[:499].any()
    # The tick's f_e is the mean of MuJoCo's contact torque over its five steps.
    f_c = np.array([f for _, _, f in seen]).reshape(len(traj), 5)
    assert traj.contact.any()
    np.testing.assert_allclose(traj.f_e, f_c.mean(axis=1), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(traj.t, np.arange(3000) * 0.001)


def test_control_dt_fast_loop_equals_the_reference_loop_and_equal_dt_is_the_default():
    from mj_teleop.simulate import reference_run

    scene = mt.load_scene("contact_wall_jitter", ["sim.duration=2.0", *FINE])
    fast, ref = mt.run(scene), reference_run(scene)
    for c in COLUMNS:
        np.testing.assert_array_equal(fast[c], ref[c], err_msg=c)
    default = mt.run(mt.load_scene("contact_wall", ["sim.duration=1.0"]))
    same = mt.run(mt.load_scene("contact_wall", ["sim.duration=1.0", "sim.control_dt=0.001"]))
    for c in COLUMNS:
        np.testing.assert_array_equal(same[c], default[c], err_msg=c)


def test_control_dt_observer_is_the_zoh_lowpass_of_the_contact_torque_at_the_control_tick():
    scene = mt.load_scene("contact_wall", FINE)
    traj = mt.run(scene)
    assert traj.contact.any() and (~traj.contact).any()
    ref = zoh_lowpass(traj.f_e, scene.controller.L_e, scene.sim.control_dt)
    peak = np.abs(traj.f_e).max()
    assert np.abs(traj.f_e_hat - ref).max() <= 0.01 * peak
    # Not at the physics step: the observer runs at the control tick.
    wrong = zoh_lowpass(traj.f_e, scene.controller.L_e, scene.sim.dt)
    assert np.abs(traj.f_e_hat - wrong).max() > 0.05 * peak


@pytest.mark.parametrize("value, match", [
    ("0.0015", "sim.control_dt = 0.0015: must be 0 .* a whole multiple of sim.dt"),
    ("0.0005", "sim.control_dt = 0.0005"), ("-0.001", "sim.control_dt = -0.001"),
])
def test_control_dt_must_be_a_whole_multiple_of_dt(value, match):
    with pytest.raises(mt.SceneError, match=match):
        mt.load_scene("contact_wall", [f"sim.control_dt={value}"])


def test_delays_and_duration_count_control_ticks():
    with pytest.raises(mt.SceneError, match=r"channel.T1 = 0.0502: must be a whole number of "
                                             r"sim.control_dt = 0.001"):
        mt.load_scene("contact_wall", [*FINE, "channel.T1=0.0502"])
    with pytest.raises(mt.SceneError, match="sim.duration = 1.0005: must be a whole number of "
                                            "sim.control_dt"):
        mt.load_scene("contact_wall", [*FINE, "sim.duration=1.0005"])


def test_the_channel_energy_column_is_the_port_work_summed_at_every_tick_whatever_is_kept():
    # With every tick kept the column is the sum recomputed from the rows (the metric's
    # definition, metrics.channel_energy_from_rows); with every 7th tick kept it is the
    # every-tick column at those ticks, bit for bit, where the rows alone (u held over
    # 7 ticks) only approximate it.
    from mj_teleop import metrics

    sets = ["controller.kind=wave", "sim.duration=6"]
    full = mt.run(mt.load_scene("contact_wall_jitter", sets))
    e = full["channel_energy"]
    np.testing.assert_array_equal(e, metrics.channel_energy_from_rows(full))
    assert np.ptp(e) > 1e-2 and e.min() < 0  # it moved, and the check can see a deficit
    kept = mt.run(mt.load_scene("contact_wall_jitter", [*sets, "sim.log_every=7"]))
    np.testing.assert_array_equal(kept["channel_energy"], e[::7])
    rows = metrics.channel_energy_from_rows(kept)
    assert np.abs(rows - e[::7]).max() > 1e-6 * np.abs(e).max()  # the rows differ
