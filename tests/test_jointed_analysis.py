"""The n-joint loop's own-loop roots (issue 19, ``analysis.jointed``): for one joint they
are section 4's closed form; for two they are what a plain simulation of the same linear
equations does; and on planar2 in contact they say what MuJoCo's run does."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import free_pulse, map_pulses

import mj_teleop as mt
from mj_teleop.analysis.jointed import JointedLoop, jointed_roots, sampled_roots
from mj_teleop.analysis.terminated import terminated_roots
from mj_teleop.jointed_analysis import (
    SLOW_MODE,
    _linearised,
    four_channel_gains,
    jointed_verdict,
    linearised_loop,
)
from mj_teleop.metrics import oscillation_growth_rate
from mj_teleop.scene import blocks


def _one_joint(scene: mt.Scene, wall: bool) -> JointedLoop:
    p, w, ell = blocks.twoport_params(scene), scene.wall, scene.plant.link_length

    def a(x):
        return np.array([x])

    return JointedLoop(
        kind=scene.controller.kind, M_m=np.array([[p.m_m]]), M_s=np.array([[p.m_s]]),
        D_m=np.array([[p.c_m]]), D_s=np.array([[p.c_s]]), K_m=a(p.K_m), B_m=a(p.B_m),
        K_s=a(p.K_s), B_s=a(p.B_s), T1=p.T1, T2=p.T2, J_n=a(ell) if wall else None,
        wall=(w.mass, w.damping, w.stiffness), theta_m=p.theta_m, theta_s=p.theta_s,
        kappa_m=p.kappa_m, kappa_s=p.kappa_s, m_nom_m=a(p.mh_m), m_nom_s=a(p.mh_s),
        c_nom_m=a(p.ch_m), c_nom_s=a(p.ch_s), L_h=p.L_h, L_e=p.L_e,
        channels=four_channel_gains(scene.controller.options))


#: four_channel with every channel gain off its default (each enters the loop).
FOUR_CHANNEL_GAINS = ["controller.C1=0.9", "controller.C2=1.3", "controller.C3=1.5",
                      "controller.C4=1.1", "controller.C5=0.5", "controller.C6=0.3"]


@pytest.mark.parametrize("kind, model, extra", [
    ("pd", "pd", []), ("smc", "smc_boundary", []), ("four_channel", "four_channel", []),
    ("four_channel", "four_channel", FOUR_CHANNEL_GAINS)],
    ids=["pd", "smc", "four_channel", "four_channel-gains"])
@pytest.mark.parametrize("wall", [False, True], ids=["free", "contact"])
def test_one_joint_is_section_4s_closed_form(kind, model, extra, wall):
    # n = 1, the true arm as the nominal (the momentum observer is then eqs. (5)-(7)):
    # the determinant's roots are the closed form's (terminated.characteristic_...).
    scene = mt.load_scene("contact_wall").with_overrides([f'controller.kind="{kind}"',
                                                          *extra])
    w, ell = scene.wall, scene.plant.link_length
    ref = terminated_roots(blocks.twoport_params(scene), model,
                           (w.mass, w.damping, w.stiffness, ell) if wall else None, None)
    ours = jointed_roots(_one_joint(scene, wall))
    np.testing.assert_allclose(ours[:len(ref.rightmost)], ref.rightmost, rtol=1e-7)


@pytest.mark.slow
def test_two_joints_roots_are_what_the_linear_equations_do():
    # The 2-joint pd loop linearised against planar2's wall (M full, the wall through
    # J_n, geometric stiffness), simulated plainly (explicit Euler at 0.1 ms, the delay
    # in steps) from a kick: its slowest-decaying oscillation has the rightmost
    # oscillatory root's frequency and rate.
    scene = mt.load_scene("planar2_wall").with_overrides(
        ['controller.kind="pd"', "human.t_stop=-1.0", 'human.profile="step"',
         "sim.duration=8.0"])
    traj = mt.run(scene)
    lp = linearised_loop(scene, traj, len(traj) - 1)
    roots = [r for r in jointed_roots(lp, n_levels=4) if r.imag > 1.0]
    n, dt = lp.n, 1e-4
    T = int(round(lp.T1 / dt))
    JJ = np.outer(lp.J_n, lp.J_n)
    m_p, b, k = lp.wall
    M_s = lp.M_s + m_p * JJ
    K_m, B_m, K_s, B_s = (np.diag(getattr(lp, a)) for a in ("K_m", "B_m", "K_s", "B_s"))
    steps = int(10.0 / dt)
    q = np.zeros((steps + 1, 2, n))
    v = np.zeros((steps + 1, 2, n))
    v[0, 1] = [0.05, -0.05]
    inv_m, inv_s = np.linalg.inv(lp.M_m), np.linalg.inv(M_s)
    for i in range(steps):
        j = max(i - T, 0)
        u_m = K_m @ (q[j, 1] - q[i, 0]) + B_m @ (v[j, 1] - v[i, 0])
        u_s = K_s @ (q[j, 0] - q[i, 1]) + B_s @ (v[j, 0] - v[i, 1])
        v[i + 1, 0] = v[i, 0] + dt * inv_m @ (u_m - lp.D_m @ v[i, 0] - lp.K_gm @ q[i, 0])
        v[i + 1, 1] = v[i, 1] + dt * inv_s @ (u_s - lp.D_s @ v[i, 1]
                                              - JJ @ (b * v[i, 1] + k * q[i, 1])
                                              - lp.K_gs @ q[i, 1])
        q[i + 1] = q[i] + dt * v[i + 1]
    t = np.arange(steps + 1) * dt
    late = t > 6.0
    y = v[late, 1, 1]
    freq = np.fft.rfftfreq(y.size, dt)[1:] * 2 * np.pi
    peak = freq[np.argmax(np.abs(np.fft.rfft(y - y.mean()))[1:])]
    nearest = min(roots, key=lambda r: abs(r.imag - peak))
    assert abs(nearest.imag - peak) < 0.03 * peak, (nearest, peak)
    # the plain simulation's rate: measured -0.407 1/s against the root's -0.416
    assert abs(oscillation_growth_rate(t[late], y) - nearest.real) < 0.05, nearest


@pytest.mark.parametrize("kind, extra", [
    ("pd", []), ("smc", []),
    # at half the delay: a map of 1.5x the states (f̂ crosses the channel) costs 3.4x
    ("four_channel", [*FOUR_CHANNEL_GAINS, "channel.T1=0.05", "channel.T2=0.05"])],
    ids=["pd", "smc", "four_channel-gains"])
def test_the_sampled_loop_tends_to_the_continuous_one_as_the_tick_shrinks(kind, extra):
    # The control tick's own map (sampled_map) against section 4's closed form for one
    # joint in contact: its root nearest the rightmost continuous one is off by O(dt)
    # (measured 0.29 1/s at 1 ms and 0.058 at 0.2 ms: five times the tick, five times
    # the error, for pd, smc and four_channel alike).
    scene = mt.load_scene("contact_wall").with_overrides([f'controller.kind="{kind}"',
                                                          *extra])
    loop = _one_joint(scene, True)
    ref = next(r for r in jointed_roots(loop) if r.imag > 1.0)
    err = []
    for dt in (1e-3, 2e-4):
        roots = [r for r in sampled_roots(loop, dt, 12) if r.imag > 1.0]
        err.append(min(abs(r - ref) for r in roots))
    assert err[1] < 0.1 and 4.0 < err[0] / err[1] < 6.0, err


#: (overrides, MuJoCo settles or grows, the time to linearise at): planar2_wall's smc
#: (L = 12) and variants; the growing one early, while its swing is still small.
CASES = {
    "smc L=12 (shipped)": ([], False, 7.0),
    "smc T=0.05": (["channel.T1=0.05", "channel.T2=0.05"], False, 7.0),
    "pd": (['controller.kind="pd"'], False, 7.0),
    "pd T=0.2": (['controller.kind="pd"', "channel.T1=0.2", "channel.T2=0.2"], True, 5.0),
    "pd 8000 N/m": (['controller.kind="pd"', "wall.stiffness=8000.0"], False, 7.0),
    # with friction the sticking contact holds the slave's sliding (JointedLoop.G): the
    # rate within 0.0078 and 0.0005 1/s, and 0.019 on an 8000 N/m wall with mu = 0.3
    "pd mu=1": (['controller.kind="pd"', "arms.wall_friction=1.0"], False, 7.0),
    "pd 8000 N/m mu=0.3": (['controller.kind="pd"', "wall.stiffness=8000.0",
                            "arms.wall_friction=0.3"], False, 7.0),
    "pd T=0.2 mu=1": (['controller.kind="pd"', "channel.T1=0.2", "channel.T2=0.2",
                       "arms.wall_friction=1.0"], False, 5.0),
    # four_channel grows at T = 0.2 s, until the slave bounces off the plate (from 10 s;
    # after it, the loop is not the linearised one): compared up to 10 s
    "four_channel T=0.2": (['controller.kind="four_channel"', "channel.T1=0.2",
                            "channel.T2=0.2", "sim.duration=10.0"], True, 5.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_on_planar2_against_the_wall_the_roots_say_what_mujoco_does(case):
    # A push held against the wall; the sampled loop linearised at 7 s (5 s), against
    # MuJoCo's run from there to 14 s: the verdict (settles or grows) is MuJoCo's, and the root at
    # MuJoCo's frequency has its frequency within 3 % and its rate within 0.05 1/s
    # (measured with the contact as MuJoCo's rows: 0.0004 to 0.019 1/s; held rigid
    # 0.0003 to 0.023; the one-joint analysis: 0.005 on contact_wall).
    overrides, grows, at = CASES[case]
    scene = mt.load_scene("planar2_wall").with_overrides(
        ["human.t_stop=-1.0", 'human.profile="step"', "sim.duration=14.0", *overrides])
    traj = mt.run(scene)
    k = int(np.searchsorted(traj.t, at))
    verdict = jointed_verdict(scene, traj, k)
    assert verdict.grows is grows, verdict
    window = traj.t >= at
    j = int(np.argmax(np.abs(traj.v_s[window]).max(axis=0)))
    y = traj.v_s[window, j]
    freq = np.fft.rfftfreq(y.size, traj.dt)[1:] * 2 * np.pi
    peak = freq[np.argmax(np.abs(np.fft.rfft(y - y.mean()))[1:])]
    rate = oscillation_growth_rate(traj.t[window], y)
    assert (rate > 0) is grows
    waves = [r for r in sampled_roots(linearised_loop(scene, traj, k), scene.sim.tick, 16)
             if r.imag > 1.0]
    nearest = min(waves, key=lambda r: abs(r.imag - peak))
    assert abs(nearest.imag - peak) < 0.03 * peak, (nearest, peak)
    assert abs(nearest.real - rate) < 0.05, (nearest, rate)
    assert all(abs(r.real) < SLOW_MODE for r in verdict.roots if r.imag <= 1.0)


@pytest.mark.slow
def test_four_channel_on_planar2_each_mode_decays_at_its_roots_rate():
    # Shipped planar2_wall as four_channel: MuJoCo's slave swings hold several modes of
    # like size (28, 62, 92, 123 rad/s), so its swing's one rate is a mix.  Each of the
    # four rightmost oscillatory roots against MuJoCo's slave velocity band-passed about
    # its frequency (0.8-1.25x): the rate within 0.03 1/s (measured 0.0005-0.0097, and
    # at most 0.011 with the push at 4 N, the wall at 1700 N/m or L = 10).
    from scipy import signal

    scene = mt.load_scene("planar2_wall").with_overrides(
        ["human.t_stop=-1.0", 'human.profile="step"', "sim.duration=14.0",
         'controller.kind="four_channel"'])
    traj = mt.run(scene)
    k = int(np.searchsorted(traj.t, 7.0))
    verdict = jointed_verdict(scene, traj, k)
    assert verdict.grows is False, verdict
    waves = [r for r in sampled_roots(linearised_loop(scene, traj, k), scene.sim.tick, 16)
             if r.imag > 1.0][:4]
    window = traj.t >= traj.t[k]
    t = traj.t[window]
    mid = (t > t[0] + 1.0) & (t < t[-1] - 1.0)  # the filter's ends left out
    for r in waves:
        band = [0.8 * r.imag / (2 * np.pi), 1.25 * r.imag / (2 * np.pi)]
        sos = signal.butter(4, band, btype="bandpass", fs=1.0 / traj.dt, output="sos")
        y = signal.sosfiltfilt(sos, traj.v_s[window], axis=0)[mid]
        j = int(np.argmax(np.abs(y).max(axis=0)))
        rate = oscillation_growth_rate(t[mid], y[:, j])
        assert abs(rate - r.real) < 0.03, (r, rate)


#: wave on planar2 against the wall, with options that change its loop: its slow
#: oscillation (6-7 rad/s, the wave's round trip through the arms) and its rate.
WAVE_CASES = {
    "local pd": ['controller.local="pd"'],
    "filter": ["controller.filter_cutoff=20.0"],
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(WAVE_CASES))
def test_wave_on_planar2_settles_at_its_roots_rate(case):
    # The sampled map's rightmost oscillation against MuJoCo's slave velocity band-passed
    # about it (0.7-1.4x, second order: at 7 rad/s a narrower, steeper band rings for
    # as long as the window): the rate within 0.05 1/s (measured: local pd -0.374
    # against -0.371, filter -0.312 against -0.318; with both sides' pd 0.022 off, the
    # push at 4 N 0.016, b = 1 0.019).
    from scipy import signal

    scene = mt.load_scene("planar2_wall").with_overrides(
        ["human.t_stop=-1.0", 'human.profile="step"', "sim.duration=14.0",
         'controller.kind="wave"', *WAVE_CASES[case]])
    traj = mt.run(scene)
    k = int(np.searchsorted(traj.t, 7.0))
    verdict = jointed_verdict(scene, traj, k)
    r = verdict.oscillation
    assert verdict.grows is False and 1.0 < r.imag < 20.0, verdict
    window = traj.t >= traj.t[k]
    t = traj.t[window]
    mid = (t > t[0] + 1.0) & (t < t[-1] - 1.0)
    band = [0.7 * r.imag / (2 * np.pi), 1.4 * r.imag / (2 * np.pi)]
    sos = signal.butter(2, band, btype="bandpass", fs=1.0 / traj.dt, output="sos")
    y = signal.sosfiltfilt(sos, traj.v_s[window], axis=0)[mid]
    for j in range(2):
        assert abs(oscillation_growth_rate(t[mid], y[:, j]) - r.real) < 0.05, (j, r)


def test_no_verdict_where_the_linearisation_does_not_hold():
    scene = mt.load_scene("planar2_wall").with_overrides(["sim.duration=1.0",
                                                          'controller.kind="tdpa"'])
    traj = mt.run(scene)
    assert jointed_verdict(scene, traj, len(traj) - 1).reason.startswith(
        "controller.kind = 'tdpa'")
    jitter = mt.load_scene("planar2_wall_jitter").with_overrides(["sim.duration=1.0"])
    assert "not constant" in jointed_verdict(jitter, mt.run(jitter), 10).reason
    moving = mt.load_scene("planar2_wall").with_overrides(["sim.duration=1.0"])
    traj = mt.run(moving)
    assert "not a rest point" in jointed_verdict(moving, traj, len(traj) - 1).reason


@pytest.mark.slow
def test_no_verdict_where_the_sliding_mode_leaves_its_boundary_layer():
    # L = 40: the contact oscillation grows until sat(s/phi) saturates (by 14 s |s| is
    # up to 4.7 phi, a limit cycle): the linear gain kappa no longer describes the law.
    scene = mt.load_scene("planar2_wall").with_overrides(
        ["controller.L_h=40.0", "controller.L_e=40.0", "sim.duration=14.0"])
    traj = mt.run(scene)
    verdict = jointed_verdict(scene, traj, len(traj) - 1)
    assert verdict.grows is None and "out of the boundary layer" in verdict.reason


#: OpenArm's hand on the table, a pulse on the leader's push (N): each kind's sampled map
#: against MuJoCo (bounds on each window's error, as a fraction of its peak).
OPENARM_CONTACT_PULSES = {"smc": (0.5, (2e-3, 5e-3, 0.03)), "pd": (2.0, (0.01, 0.02, 0.05))}


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(OPENARM_CONTACT_PULSES))
def test_openarms_hand_on_the_table_answers_a_pulse_as_its_sampled_map_does(kind, tmp_path):
    # openarm_table: by 4 s the follower's fingertips rest on the plate, one point, its
    # friction 0.10 (smc) or 0.27 (pd) of mu f_n.  At 8 s a 40 ms pulse of 0.5 N (2 N)
    # on the leader's 10 N push: MuJoCo's response (the run with it less the run
    # without) against the sampled map linearised just before, with the contact as
    # MuJoCo's rows, driven by the pulse through the Jacobian there (the map's K_gm
    # holds the rest of J(q)^T f), every joint of both arms over 4 s.  Measured: smc
    # 0.02 / 0.08 / 0.5 %, pd 0.18 / 0.33 / 0.83 % (held rigid, smc was 2.3 / 4.7 / 13 %).
    # smc's verdict there: its contact oscillation decays (-1.80 1/s at 29.8 rad/s);
    # the hand's slow pivot on its fingertip (+0.017 1/s, along the plate) is listed,
    # not judged.  pd's arms still drift at 0.0106 rad/s: no verdict, the map still holds.
    from mj_teleop.analysis.jointed import _sampled_step

    value, bounds = OPENARM_CONTACT_PULSES[kind]
    push, at = 10.0, 8.0

    def trace(name: str, a: float) -> str:
        path = tmp_path / name
        points = [(0.0, 0.0), (0.5, 0.0), (1.0, push), (at, push), (at + 0.01, push + a),
                  (at + 0.04, push + a), (at + 0.05, push), (at + 10.0, push)]
        path.write_text("t,value\n" + "".join(f"{t},{v}\n" for t, v in points))
        return f'human.file="{path}"'

    base = [f'controller.kind="{kind}"', f"sim.duration={at + 4.0}", 'human.profile="trace"']
    still = mt.load_scene("openarm_table").with_overrides([*base, trace("still.csv", 0.0)])
    pushed = still.with_overrides([trace("pushed.csv", value)])
    tr0, tr = mt.run(still), mt.run(pushed)
    k0 = int(np.searchsorted(tr0.t, at - 0.02))
    loop, op = _linearised(still, tr0, k0)
    assert loop.rows is not None and op.contact_spread == 0.0 and op.slip < 0.3
    verdict = jointed_verdict(still, tr0, k0)
    if kind == "smc":
        r = verdict.oscillation
        assert verdict.grows is False and r.real < -1.0 and abs(r.imag - 29.8) < 1.0, verdict
        assert all(x.real < SLOW_MODE for x in verdict.roots)
    n = loop.n
    step, size = _sampled_step(loop, still.sim.tick)
    down = np.asarray(still.arms.push, dtype=float)
    X, f = np.zeros(size), np.zeros((2, n))
    dv = np.concatenate([tr.v_m - tr0.v_m, tr.v_s - tr0.v_s], axis=1)
    pred = np.zeros_like(dv)
    for k in range(k0, len(tr) - 1):
        f[0] = ((tr.f_tip_h[k] - tr0.f_tip_h[k]) @ down) / push * tr0.f_h[k0]
        X = step(X, f)
        pred[k + 1] = X[2 * n:4 * n]
    for (a, b), bound in zip(((at, at + 0.5), (at + 0.5, at + 1.5), (at + 1.5, at + 4.0)),
                             bounds, strict=True):
        w = (tr.t >= a) & (tr.t < b)
        peak = np.abs(dv[w]).max()
        assert peak > 0 and np.abs(pred[w] - dv[w]).max() < bound * peak, (a, b)
    if kind == "smc":  # inside the boundary layer from a second before the pulse
        w = tr.t >= at - 1.0
        assert max(np.abs(tr.s_m[w]).max(), np.abs(tr.s_s[w]).max()) < still.controller.phi


@pytest.mark.slow
def test_no_verdict_where_the_hand_needs_nearly_all_its_friction():
    # openarm_table with mu = 0.05: the fingertip point's friction is 0.97 of mu f_n,
    # the linearisation holds it sticking, and says so (SLIP).
    scene = mt.load_scene("openarm_table").with_overrides(["arms.wall_friction=0.05",
                                                           "sim.duration=8.0"])
    traj = mt.run(scene)
    verdict = jointed_verdict(scene, traj, len(traj) - 1)
    assert verdict.grows is None and "may slide" in verdict.reason, verdict


def test_the_plates_friction_and_stiffness_are_the_contacts_on_every_model():
    # The plate's priority is above every geom's of the arms (OpenArm's are 1), so
    # MuJoCo's contact takes arms.wall_friction and the plate's solref, not a mix.
    for name, duration in (("planar2_wall", 5.0), ("openarm_table", 3.0)):
        scene = mt.load_scene(name).with_overrides(["arms.wall_friction=0.3",
                                                    f"sim.duration={duration}"])
        traj = mt.run(scene)
        from mj_teleop.simulate_jointed import arm_plant

        plant = arm_plant(scene)
        k = int(np.flatnonzero(traj.contact)[-1])
        plant.set_pose(traj.x_m[k], traj.x_s[k], traj.wall_x[k])
        d, m = plant.data, plant.model
        cons = [d.contact[i] for i in range(d.ncon)
                if plant.wall_geom in (d.contact[i].geom1, d.contact[i].geom2)]
        assert cons, name
        for con in cons:
            assert con.friction[0] == con.friction[1] == 0.3, (name, con.friction)
            np.testing.assert_array_equal(con.solref, m.geom_solref[plant.wall_geom])


@pytest.mark.parametrize("name, extra", [
    ("planar2_wall", ["arms.wall_friction=0.5"]), ("planar2_wall", []),
    ("openarm_table", [])], ids=["planar2-friction", "planar2-frictionless", "openarm"])
def test_the_contacts_rows_give_mujocos_contact_force(name, extra):
    # ContactRows, the sampled map's contact: at a run's state in contact (with the
    # tick's motor and operator torques, and velocities off rest), the rows' soft
    # constraint f = (J M^-1 J^T + R)^-1 (a_ref - J a_0), a_ref = -B J v - K (pos -
    # margin), is MuJoCo's efc_force (its solver's answer while every point sticks),
    # and the rows touch no joint outside the slave's and the plate's slide.
    from mj_teleop.simulate_jointed import arm_plant

    scene = mt.load_scene(name).with_overrides(["sim.duration=7.0", *extra])
    traj = mt.run(scene)
    k = int(np.flatnonzero(traj.contact)[-1])
    plant = arm_plant(scene)
    plant.set_pose(traj.x_m[k], traj.x_s[k], traj.wall_x[k],
                   (traj.u_m[k] + traj.h_m[k], traj.u_s[k] + traj.h_s[k], traj.f_h[k]))
    m, d = plant.model, plant.data
    d.qvel[:] = 0.01 * np.random.default_rng(0).standard_normal(m.nv)
    mujoco.mj_forward(m, d)
    J, R, K, B = plant.contact_rows()
    rows = [r for i in range(d.ncon) for r in range(d.contact[i].efc_address,
                                                     d.contact[i].efc_address + d.contact[i].dim)
            if plant.wall_geom in (d.contact[i].geom1, d.contact[i].geom2)]
    assert len(rows) == J.shape[0] and J.shape[1] == plant.n + 1
    full = np.zeros((d.nefc, m.nv))
    mujoco.mju_sparse2dense(full, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind
                            ) if mujoco.mj_isSparse(m) else full.__setitem__(
        slice(None), d.efc_J.reshape(d.nefc, m.nv))
    plate = int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "wall_slide")])
    cols = [*plant.dofs_s, plate]
    others = np.setdiff1d(np.arange(m.nv), cols)
    assert np.abs(full[rows][:, others]).max(initial=0.0) == 0.0
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    Mb = M[np.ix_(cols, cols)]
    assert np.abs(M[np.ix_(cols, others)]).max(initial=0.0) == 0.0  # the block is whole
    v = d.qvel[cols]
    a_ref = -B * (J @ v) - K * (d.efc_pos[rows] - d.efc_margin[rows])
    np.testing.assert_allclose(a_ref, d.efc_aref[rows], rtol=0, atol=1e-9)
    f = np.linalg.solve(J @ np.linalg.solve(Mb, J.T) + np.diag(R),
                        a_ref - J @ d.qacc_smooth[cols])
    np.testing.assert_allclose(f, d.efc_force[rows], rtol=0,
                               atol=1e-9 * np.abs(d.efc_force[rows]).max())


#: Every law the sampled map writes, with options that change its equations.
MAP_KINDS = {
    "pd": ['controller.kind="pd"'],
    "smc": ['controller.kind="smc"'],
    "four_channel": ['controller.kind="four_channel"', *FOUR_CHANNEL_GAINS],
    "wave": ['controller.kind="wave"'],
    "wave filter pd both": ['controller.kind="wave"', "controller.filter_cutoff=40.0",
                            'controller.local="pd"', 'controller.master_local="pd"'],
    "wave observer": ['controller.kind="wave"', 'controller.force="observer"'],
    "wave pd observer": ['controller.kind="wave"', 'controller.force="observer"',
                         'controller.local="pd"', "controller.b=1.5"],
}


@pytest.mark.parametrize("case", list(MAP_KINDS))
def test_the_sampled_map_is_the_laws_own_code_on_the_linear_arms(case):
    # A slow reference: the architecture's own controller objects (one a joint, as
    # run_jointed builds them), the momentum observers and a delay line of packets,
    # stepping the linear arms as the map's docstring integrates them (a wall through
    # J_n, the held forces' stiffness K_g), driven by torque pulses on both sides.  The
    # map (state q, v, f̂, the law's own, the registers) gives the same velocities.
    from mj_teleop.controllers import specs
    from mj_teleop.controllers.jointwise import make_jointwise
    from mj_teleop.jointed_analysis import free_loop
    from mj_teleop.observer import MomentumObserver

    scene = mt.load_scene("planar2_wall").with_overrides(
        [*MAP_KINDS[case], "channel.T1=0.01", "channel.T2=0.02", "controller.K_s=30.0",
         "controller.B_s=3.0", "controller.L_e=15.0"])  # each side its own numbers
    dt, n = scene.sim.tick, 2
    M_m, M_s = np.array([[0.05, 0.012], [0.012, 0.02]]), np.array([[0.06, 0.015], [0.015, 0.025]])
    c_m, c_s = np.array([0.2, 0.1]), np.array([0.25, 0.12])
    params = blocks.joint_controller_params(scene, (np.diag(M_m), np.diag(M_s)), (c_m, c_s))
    J_n, (m_p, b_w, k_w) = np.array([0.3, 0.15]), (0.05, 20.0, 2000.0)
    K_gm, K_gs = np.array([[0.3, 0.1], [0.1, 0.2]]), np.array([[-0.2, 0.05], [0.05, 0.1]])
    loop = dataclasses.replace(free_loop(scene, params, M_m, M_s, c_m, c_s), J_n=J_n,
                               wall=(m_p, b_w, k_w), K_gm=K_gm, K_gs=K_gs)
    f_in, mapped = map_pulses(loop, dt)  # the operator's torque pulse, then the environment's
    ticks = len(f_in)

    con_m, con_s = make_jointwise(specs()[scene.controller.kind].make, params)
    c = scene.controller
    obs_h = MomentumObserver(c_m, c.L_h, dt, side=1.0)
    obs_e = MomentumObserver(c_s, c.L_e, dt, side=-1.0)
    JJ = np.outer(J_n, J_n)
    x_m, v_m, x_s, v_s = (np.zeros(n) for _ in range(4))
    sent_m, sent_s = [], []
    first_m, first_s = con_m.initial_packet(x_m, v_m), con_s.initial_packet(x_s, v_s)
    T1, T2 = scene.T1_ticks, scene.T2_ticks
    ref = []
    for k in range(ticks):
        fh, fe = obs_h.f_hat.copy(), obs_e.f_hat.copy()
        sent_m.append(con_m.send(x_m, v_m, fh))
        sent_s.append(con_s.send(x_s, v_s, fe))
        rm = sent_m[k - T1] if k >= T1 else first_m  # what the slave receives
        rs = sent_s[k - T2] if k >= T2 else first_s
        K, B, xr, vr, ff = con_m.command(x_m, v_m, rs, fh)
        cm, Km, Bm = K * xr + B * vr + ff, np.diag(K), np.diag(B)
        v_m1 = np.linalg.solve(M_m + dt * (Bm + np.diag(c_m)),
                               M_m @ v_m + dt * (cm - Km @ x_m - K_gm @ x_m + f_in[k, 0]))
        K, B, xr, vr, ff = con_s.command(x_s, v_s, rm, fe)
        cs, Ks, Bs = K * xr + B * vr + ff, np.diag(K), np.diag(B)
        Me = M_s + m_p * JJ
        v_s1 = np.linalg.solve(Me + dt * (Bs + np.diag(c_s) + b_w * JJ),
                               Me @ v_s + dt * (cs - Ks @ x_s - (K_gs + k_w * JJ) @ x_s
                                                - f_in[k, 1]))
        u_m, u_s = cm - Km @ x_m - Bm @ v_m1, cs - Ks @ x_s - Bs @ v_s1
        obs_h.update(M_m, np.zeros(n), v_m, v_m1, u_m)
        obs_e.update(M_s, np.zeros(n), v_s, v_s1, u_s)
        con_m.update(v_m1, u_m, fh)
        con_s.update(v_s1, u_s, fe)
        x_m, x_s, v_m, v_s = x_m + dt * v_m1, x_s + dt * v_s1, v_m1, v_s1
        ref.append(np.concatenate([v_m, v_s]))
        if c.kind == "smc":  # inside the boundary layer, where the map's κ is the law
            assert np.abs(np.concatenate([con_m.s, con_s.s])).max() < c.phi
    ref, mapped = np.array(ref), np.array(mapped)
    assert np.abs(ref).max() > 1e-3  # the pulses moved the arms
    np.testing.assert_allclose(mapped, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


#: OpenArm in free motion, a pulse at the leader's tool (N): each kind's sampled map
#: against MuJoCo (bound on each window's error, as a fraction of that window's peak).
OPENARM_PULSES = {"pd": (2.0, 0.03), "smc": (0.2, 1e-3), "four_channel": (2.0, 0.03),
                  "wave": (1.0, 0.03)}


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(OPENARM_PULSES))
def test_openarms_free_loop_answers_a_pulse_as_its_sampled_map_does(kind):
    # OpenArm at rest in free motion (the table off), a 40 ms push at the leader's tool:
    # MuJoCo's response (the run with the pulse less the run without) against the sampled
    # map linearised just before it and driven by the same joint torques (the run's
    # f_h), every joint of both arms.  Measured, as a fraction of each window's peak,
    # with the push at the tool point between the fingertips: pd 0.05-0.19 %,
    # four_channel 0.13-0.5 %, wave 0.07-1.0 % (the pulse's own nonlinearity: at 2 N
    # 0.15-2.0 %), smc 1e-5 to 3.4e-5 at 0.2 N (its sliding variables within 0.38 phi:
    # inside the boundary layer, the law is linear; at 0.5 N they reach 0.94 phi).
    value, bound = OPENARM_PULSES[kind]
    _, errors, layer = free_pulse("openarm_table", kind, value)
    assert max(errors) < bound, errors
    if kind == "smc":
        assert layer < 1.0
