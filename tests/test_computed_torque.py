"""Computed torque on arms with many joints (issue 19, ``arms.computed_torque``,
``controllers.computed_torque``): the continuous n-joint loop decouples into section 4's
one-joint loops, the sampled map is what the tick does (the laws' own code on linear
arms, MuJoCo's response to a pulse), identify measures it, and a bad scene is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import free_pulse, map_pulses

import mj_teleop as mt
from mj_teleop.analysis.jointed import (
    JointedLoop,
    _matrix,
    _sampled_step,
    jointed_roots,
    sampled_roots,
)
from mj_teleop.analysis.terminated import terminated_roots
from mj_teleop.controllers.computed_torque import motor_command
from mj_teleop.errors import SceneError
from mj_teleop.jointed_analysis import free_loop, joint_twoport, start_arms
from mj_teleop.scene import blocks
from mj_teleop.simulate_jointed import arm_plant

ON = "arms.computed_torque=true"
MODELS = {"pd": "pd", "smc": "smc_boundary", "four_channel": "four_channel"}


def _free(scene: mt.Scene) -> tuple[JointedLoop, list, tuple]:
    """The scene's free loop about the start, its per-joint params, and (M_m, M_s, c_m,
    c_s)."""
    _, params, arms = start_arms(scene)
    return free_loop(scene, params, *arms), params, arms


def _one_joint_roots(scene: mt.Scene, params: list, arms: tuple) -> list[complex]:
    """Every joint's section-4 closed-form roots (its nominal arm, free motion), pooled."""
    out = []
    for i, p in enumerate(params):
        tp = joint_twoport(scene, p, *arms, i)
        out += list(terminated_roots(tp, MODELS[scene.controller.kind], None, None).rightmost)
    return out


def test_planar2s_free_loop_decouples_into_each_joints_closed_form():
    # With computed torque each arm's row is P ((M̂ s + Ĉ) V - U): det A factors joint by
    # joint, so the n-joint loop's rightmost roots are the pooled one-joint closed forms
    # (terminated_roots, section 4) of each joint's nominal arm.  Without it they are not
    # (the off-diagonal inertia couples them): the comparison can fail.  Measured: the
    # three rightmost roots within 2.6e-14, 9.3e-13, 7.1e-14 of the closed forms.  (The
    # root search needs the shipped delays here: in free motion each joint's drift puts
    # roots near s = 0 that it does not separate at others; the matrix test below covers
    # the rest.)
    scene = mt.load_scene("planar2_wall", [ON, 'controller.kind="smc"'])
    loop, params, arms = _free(scene)
    ref = _one_joint_roots(scene, params, arms)
    ours = [r for r in jointed_roots(loop) if abs(r) > 1e-6]
    assert len(ours) >= 3
    for r in ours:
        assert min(abs(r - x) for x in ref) < 1e-7 * max(1.0, abs(r)), r
    off = jointed_roots(dataclasses.replace(loop, computed_torque=False))
    assert max(min(abs(r - x) for x in ref) for r in off if abs(r) > 1e-6) > 1e-3


@pytest.mark.parametrize("name", ["planar2_wall", "openarm_table"])
@pytest.mark.parametrize("kind", ["pd", "smc", "four_channel"])
def test_the_free_loop_is_singular_at_every_joints_closed_form_roots(name, kind):
    # Root by root, for any law and OpenArm's seven joints a side too (whose
    # quasi-polynomial, delays up to 7 T1 + 7 T2, is out of the root search's reach): at
    # each one-joint closed-form root of each joint (its nominal arm, section 4), the
    # n-joint loop's matrix is singular (smallest singular value under 1e-9 of the
    # largest; measured 8e-17 to 1.6e-14), and it is not without computed torque
    # (3e-6 to 3e-3).
    scene = mt.load_scene(name, [ON, f'controller.kind="{kind}"'])
    loop, params, arms = _free(scene)
    ref = _one_joint_roots(scene, params, arms)
    assert len(ref) >= 2 * loop.n

    def ratio(lp, s):
        z1, z2 = np.exp(-s * lp.T1), np.exp(-s * lp.T2)
        sv = np.linalg.svd(_matrix(lp)(np.array([s]), z1, z2)[0], compute_uv=False)
        return sv[-1] / sv[0]

    worst = max(ratio(loop, s) for s in ref)
    assert worst < 1e-9, worst
    off = dataclasses.replace(loop, computed_torque=False)
    assert min(ratio(off, s) for s in ref) > 1e3 * worst


@pytest.mark.parametrize("kind", ["pd", "smc"])
def test_the_sampled_loop_tends_to_the_continuous_one_as_the_tick_shrinks(kind):
    # planar2's free loop with computed torque (T = 20 ms, a small map): the sampled
    # map's root nearest the rightmost continuous one (the pooled closed forms, which the
    # tests above show are the continuous loop's) is off by O(dt): measured smc 10.7
    # rad/s at 1 ms, 2.32 at 0.2 ms (x4.62), pd 11.6 and 2.61 (x4.43), of |s| = 136.
    # (At the shipped 0.1 s the map is 4016 states at 0.2 ms: smc measured 0.338, 0.0679.)
    scene = mt.load_scene("planar2_wall", [ON, f'controller.kind="{kind}"',
                                           "channel.T1=0.02", "channel.T2=0.02"])
    loop, params, arms = _free(scene)
    ref = max((r for r in _one_joint_roots(scene, params, arms) if r.imag > 1.0),
              key=lambda r: r.real)
    err = []
    for dt in (1e-3, 2e-4):
        roots = [r for r in sampled_roots(loop, dt, 12) if r.imag > 1.0]
        err.append(min(abs(r - ref) for r in roots))
    assert err[1] < 0.03 * abs(ref) and 4.0 < err[0] / err[1] < 6.0, err


#: The laws the slow reference steps (their options change their equations).
MAP_KINDS = {
    "pd": ['controller.kind="pd"'],
    "smc": ['controller.kind="smc"'],
    "four_channel": ['controller.kind="four_channel"', "controller.C5=0.5",
                     "controller.C6=0.3", "controller.C2=1.3", "controller.C3=1.5"],
    "wave": ['controller.kind="wave"'],
    "wave pd observer": ['controller.kind="wave"', 'controller.force="observer"',
                         'controller.local="pd"', "controller.b=1.5"],
}


@pytest.mark.parametrize("case", list(MAP_KINDS))
def test_the_sampled_map_is_the_laws_own_code_on_the_linear_arms(case):
    # A slow reference: the architecture's own controller objects (one a joint), the
    # momentum observers, a delay line of packets and the tick's own computed torque
    # (controllers.computed_torque.motor_command, as run_jointed calls it), stepping
    # linear arms (constant M, a wall through J_n, held forces' stiffness K_g) with the
    # motors' biases implicit as MuJoCo's implicitfast does.  The map gives the same
    # velocities, to 1e-10 of their peak.
    from mj_teleop.controllers import specs
    from mj_teleop.controllers.jointwise import make_jointwise
    from mj_teleop.observer import MomentumObserver

    scene = mt.load_scene("planar2_wall").with_overrides(
        [ON, *MAP_KINDS[case], "channel.T1=0.01", "channel.T2=0.02", "controller.K_s=30.0",
         "controller.B_s=3.0", "controller.L_e=15.0"])
    dt, n = scene.sim.tick, 2
    M_m, M_s = np.array([[0.05, 0.012], [0.012, 0.02]]), np.array([[0.06, 0.015], [0.015, 0.025]])
    c_m, c_s = np.array([0.2, 0.1]), np.array([0.25, 0.12])
    nom_m, nom_s = np.array([0.045, 0.022]), np.array([0.065, 0.02])  # not M's diagonal
    params = blocks.joint_controller_params(scene, (nom_m, nom_s), (c_m, c_s))
    J_n, (m_p, b_w, k_w) = np.array([0.3, 0.15]), (0.05, 20.0, 2000.0)
    K_gm, K_gs = np.array([[0.3, 0.1], [0.1, 0.2]]), np.array([[-0.2, 0.05], [0.05, 0.1]])
    loop = dataclasses.replace(free_loop(scene, params, M_m, M_s, c_m, c_s), J_n=J_n,
                               wall=(m_p, b_w, k_w), K_gm=K_gm, K_gs=K_gs)
    assert loop.computed_torque
    f_in, mapped = map_pulses(loop, dt)  # the operator's torque pulse, then the environment's
    ticks = len(f_in)

    con_m, con_s = make_jointwise(specs()[scene.controller.kind].make, params)
    c = scene.controller
    obs = (MomentumObserver(c_m, c.L_h, dt, side=1.0), MomentumObserver(c_s, c.L_e, dt, side=-1.0))
    JJ = np.outer(J_n, J_n)
    # the nominal damping ĉ is the joints' (joint_controller_params' c_nom)
    arms = [dict(M=M_m, Me=M_m, D=c_m, m=nom_m, c=c_m, K_g=K_gm, b=0.0, sign=1.0),
            dict(M=M_s, Me=M_s + m_p * JJ, D=c_s, m=nom_s, c=c_s, K_g=K_gs + k_w * JJ,
                 b=b_w, sign=-1.0)]
    x, v = [np.zeros(n), np.zeros(n)], [np.zeros(n), np.zeros(n)]
    laws = (con_m, con_s)
    sent: list[list] = [[], []]
    first = (con_m.initial_packet(x[0], v[0]), con_s.initial_packet(x[1], v[1]))
    delay = (scene.T1_ticks, scene.T2_ticks)  # master -> slave, slave -> master
    ref = []
    for k in range(ticks):
        f_hat = [o.f_hat.copy() for o in obs]
        for i in range(2):
            sent[i].append(laws[i].send(x[i], v[i], f_hat[i]))
        new = []
        for i, a in enumerate(arms):
            T = delay[1 - i]
            got = sent[1 - i][k - T] if k >= T else first[1 - i]
            K, B, xr, vr, ff = laws[i].command(x[i], v[i], got, f_hat[i])
            law = K * xr + B * vr + ff
            ctrl, bK, bB = motor_command(a["M"], a["m"], a["c"], K, B, law, x[i], v[i])
            damp = np.diag(bB) + np.diag(a["D"]) + a["b"] * (JJ if i else 0.0)
            v1 = np.linalg.solve(a["Me"] + dt * damp,
                                 a["Me"] @ v[i] + dt * (ctrl - bK * x[i] - a["K_g"] @ x[i]
                                                        + a["sign"] * f_in[k, i]))
            applied = ctrl - bK * x[i] - bB * v1
            obs[i].update(a["M"], np.zeros(n), v[i], v1, applied)
            laws[i].update(v1, law - K * x[i] - B * v1, f_hat[i])
            new.append(v1)
        for i in range(2):
            x[i], v[i] = x[i] + dt * new[i], new[i]
        ref.append(np.concatenate(v))
        if c.kind == "smc":  # inside the boundary layer, where the map's κ is the law
            assert np.abs(np.concatenate([con_m.s, con_s.s])).max() < c.phi
    ref, mapped = np.array(ref), np.array(mapped)
    assert np.abs(ref).max() > 1e-3  # the pulses moved the arms
    np.testing.assert_allclose(mapped, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
    plain = dataclasses.replace(loop, computed_torque=False)  # the option is in the map
    step0, size = _sampled_step(plain, dt)
    X = np.zeros(size)
    for k in range(ticks):
        X = step0(X, f_in[k])
    assert np.abs(X[2 * n:4 * n] - mapped[-1]).max() > 1e-6 * np.abs(ref).max()


#: A pulse at the leader's tool in free motion (N), each law's MuJoCo response against
#: its sampled map: (pulse, bound on each window's error as a fraction of its peak), per
#: model.  The errors grow with the pulse in proportion (the response's own nonlinearity:
#: planar2's pd 5.2e-4 at 0.2 N, 5.2e-5 at 0.02 N), so the pulses are small.
PULSES = {
    "planar2_wall": {"pd": (0.2, 5e-3), "smc": (0.05, 5e-4), "four_channel": (0.2, 6e-3),
                     "wave": (0.02, 5e-3)},
    "openarm_table": {"pd": (2.0, 1.5e-3), "smc": (0.2, 2e-4), "four_channel": (2.0, 1.5e-3),
                      "wave": (1.0, 1.5e-3)},
}


@pytest.mark.slow
@pytest.mark.parametrize("name, kind", [(m, k) for m in PULSES for k in PULSES[m]])
def test_mujoco_answers_a_pulse_as_the_sampled_map_does(name, kind):
    # The arms at rest in free motion (the wall off), a 40 ms push at the leader's tool:
    # MuJoCo's response with computed torque (the run with the pulse less the run without)
    # against the sampled map linearised just before it, driven by the same joint torques
    # (the run's f_h), every joint of both arms.  Measured, the largest of the three
    # windows as a fraction of its peak: planar2 pd 1.4e-3, smc 1.2e-4, four_channel
    # 1.8e-3, wave 1.3e-3 (0.02 N); OpenArm, pushed at the tool point between the
    # fingertips, pd 4.7e-4, smc 1.1e-5 (0.2 N: at 0.5 N its sliding variables leave the
    # boundary layer, 1.25 phi), four_channel 2.9e-4, wave 7.3e-4 (1 N; 1.5e-3 at 2 N).
    value, bound = PULSES[name][kind]
    loop, errors, layer = free_pulse(name, kind, value, (ON,))
    assert loop.computed_torque
    assert max(errors) < bound, errors
    if kind == "smc":
        assert layer < 1.0


@pytest.mark.parametrize("overrides, match", [
    (["arms.compensate=false", ON], "arms.computed_torque"),
    (['arms.computed_torque="yes"'], "arms.computed_torque"),
])
def test_a_bad_computed_torque_is_refused_naming_the_key(overrides, match):
    with pytest.raises(SceneError, match=match) as err:
        mt.load_scene("planar2_wall", overrides)
    assert "compensate" in str(err.value) or "yes" in str(err.value)


def test_computed_torque_on_the_single_link_pair_is_refused():
    with pytest.raises(SceneError, match="arms.computed_torque.*many joints"):
        mt.load_scene("contact_wall", [ON])


def test_the_scene_file_says_it_only_when_on():
    # Off (the default), the written scene is the bytes it was before the key existed.
    plain = mt.load_scene("planar2_wall")
    assert "computed_torque" not in mt.scene.to_toml(plain)
    on = plain.with_overrides([ON])
    text = mt.scene.to_toml(on)
    assert "computed_torque = true" in text
    assert mt.scene.from_dict(mt.scene.to_dict(on)).arms.computed_torque
    assert not mt.scene.from_dict(mt.scene.to_dict(plain)).arms.computed_torque


@pytest.mark.slow
def test_identify_measures_each_joint_as_the_computed_torque_loops_say():
    # planar2 (K = 10, the free loop decays; smc's grows with computed torque at K = 10,
    # 0.059 1/s, so pd), identify per joint (1-5 rad/s).  With computed torque joint i is
    # its nominal arm whose outside torque enters as m̂_i (M⁻¹)_ii of itself (2.37 on
    # planar2 at the start): the one-joint loop of that arm (a one-joint JointedLoop with
    # computed torque, inertia 1/(M⁻¹)_ii) is the continuous n-joint loop's response at
    # joint i exactly, and measured against it the gap is the tick's: measured 2.7 % (the
    # sampled n-joint loop, whose off-diagonal velocity feedback is explicit, 0.16-0.86 %).
    # Without computed torque the one-joint two-port's gap is 0.54-0.62 % for pd (smc
    # 0.88-1.09 %); section 4's two-port with m̂ (no input gain) is off by up to 138 %.
    from mj_teleop.identify import hybrid_from_responses
    from mj_teleop.identify_jointed import coupled_responses, identify_joints

    scene = mt.load_scene("planar2_wall", ["controller.kind=pd", "controller.K_m=10",
                                           "controller.K_s=10", ON])
    result = identify_joints(scene, w_min=1.0, w_max=5.0, n_lines=5, periods=2)
    assert result.growth < 0
    loop, _, (M_m, M_s, c_m, c_s) = _free(scene)
    for i in range(2):
        mask, rel = result.relative_errors(i, "sampled")
        assert mask.all() and rel.max() < 0.02, rel.max(axis=0)

        def pick(a, i=i):
            return np.array([a[i]])

        one = dataclasses.replace(
            loop, M_m=np.array([[1.0 / np.linalg.inv(M_m)[i, i]]]),
            M_s=np.array([[1.0 / np.linalg.inv(M_s)[i, i]]]), D_m=np.diag(pick(c_m)),
            D_s=np.diag(pick(c_s)), K_m=pick(loop.K_m), B_m=pick(loop.B_m),
            K_s=pick(loop.K_s), B_s=pick(loop.B_s), m_nom_m=pick(loop.m_nom_m),
            m_nom_s=pick(loop.m_nom_s), c_nom_m=pick(loop.c_nom_m), c_nom_s=pick(loop.c_nom_s))
        w = result.joints[i].w
        h_one = hybrid_from_responses(*(r[:, 0] for r in coupled_responses(one, w, 0)))
        np.testing.assert_allclose(h_one, result.h_coupled[i], rtol=1e-9)
        gap = np.abs(result.joints[i].h_measured - h_one) / np.abs(h_one)
        assert gap.max() < 0.05, gap.max(axis=0)


def test_the_observers_see_the_torque_really_applied():
    # With computed torque the motors' biases change every tick; the momentum observers
    # are fed actuator_force + b2 (v' - v) with b2 the bias of that tick.  In free motion
    # that is exact: the slave's estimate stays at rounding (measured 5e-16 N·m) and the
    # master's is the operator's torque through eq. (7)'s first-order filter, the
    # discrete L/(s + L) (measured 1.8e-15 of a 2.4 N·m torque).  The logged u are the
    # law's torques: K (x_ref - x) + B (v_ref - v') + τ_ff, which smc's sliding variable
    # integrates, not the motors' whole torque.
    scene = mt.load_scene("planar2_wall", ["wall.enabled=false", "sim.duration=2.0",
                                           "controller.kind=pd", ON])
    tr = mt.run(scene)
    a = np.exp(-scene.controller.L_h * scene.sim.tick)
    filt = np.zeros_like(tr.f_h)
    for k in range(1, len(tr)):
        filt[k] = a * filt[k - 1] + (1 - a) * tr.f_h[k - 1]
    assert np.abs(tr.f_h).max() > 1.0
    assert np.abs(tr.f_e_hat).max() < 1e-12
    np.testing.assert_allclose(tr.f_h_hat, filt, rtol=0, atol=1e-12)
    # pd's law torque from the logged, delayed states: K (x_s^T - x_m) + B (v_s^T - v_m')
    K, B = scene.controller.K_m, scene.controller.B_m
    law = K * (tr.x_s_T[:-1] - tr.x_m[:-1]) + B * (tr.v_s_T[:-1] - tr.v_m[1:])
    np.testing.assert_allclose(tr.u_m[:-1], law, rtol=0, atol=1e-12 * np.abs(law).max())


def test_identifys_experiment_is_the_runs_computed_torque_tick_bit_for_bit():
    # identify's experiment duplicates run_jointed's tick (computed torque there too):
    # fed a run's f_h it gives that run's velocities bit for bit.
    from mj_teleop.identify_jointed import joint_experiment

    scene = mt.load_scene("planar2_wall", ["sim.duration=1.5", ON])
    traj = mt.run(scene)
    v_m, v_s, _ = joint_experiment(scene, f_h=traj.f_h)
    np.testing.assert_array_equal(v_m, traj.v_m)
    np.testing.assert_array_equal(v_s, traj.v_s)


def test_serve_refuses_computed_torque_naming_the_key():
    from mj_teleop.errors import ArgumentError
    from mj_teleop.serve import run_side

    with pytest.raises(ArgumentError, match="arms.computed_torque"):
        run_side(mt.load_scene("planar2_wall", [ON]), "master", None)


@pytest.mark.parametrize("name", ["planar2_wall", "openarm_table"])
def test_the_held_torques_stiffness_is_the_motors_torques_derivative(name):
    # About a pose where the law holds u*, the motors' static torque P(q) (c - K q) (the
    # tick's own motor_command at rest, c held, M(q) from MuJoCo at each pose) varies as
    # -(P K + K_P) (q - q*): K_P, which jointed_analysis measures for the linear loop
    # (the master's in its mirrored coordinates on OpenArm), is that derivative's share.
    from types import SimpleNamespace

    from mj_teleop.controllers.computed_torque import inertia_ratio
    from mj_teleop.jointed_analysis import _inertia_stiffness
    from mj_teleop.simulate_jointed import joint_nominal

    scene = mt.load_scene(name, [ON])
    plant = arm_plant(scene, visuals=False)
    nominal = joint_nominal(scene, plant)
    n = plant.n
    rng = np.random.default_rng(3)
    q0 = np.asarray(plant.params.q0)
    x = (q0 + 0.2 * rng.standard_normal(n), q0 + 0.2 * rng.standard_normal(n))
    u = (rng.standard_normal(n), rng.standard_normal(n))  # N·m, the held law torques
    rest = SimpleNamespace(x_m=x[0], x_s=x[1], u_m=u[0], u_s=u[1], wall_x=0.0)
    K_p = _inertia_stiffness(plant, rest, (nominal[0], nominal[1]))
    K, B = np.full(n, 20.0), np.full(n, 3.0)
    for i, key in ((0, "K_pm"), (1, "K_ps")):
        c = u[i] + K * x[i]

        def torque(q, i=i, c=c):
            pose = [x[0].copy(), x[1].copy()]
            pose[i] = q
            plant.set_pose(pose[0], pose[1], 0.0)
            M = plant.begin()[5 + i].copy()
            ctrl, bK, _ = motor_command(M, nominal[i], nominal[2 + i], K, B, c, q, np.zeros(n))
            return ctrl - bK * q, M

        _, M = torque(x[i])
        d = 1e-6
        dT = np.column_stack([(torque(x[i] + d * e)[0] - torque(x[i] - d * e)[0]) / (2 * d)
                              for e in np.eye(n)])
        expect = inertia_ratio(M, nominal[i]) * K[None, :] + K_p[key]
        np.testing.assert_allclose(-dT, expect, rtol=0, atol=1e-6 * np.abs(expect).max())
        # K_P is resolved: dropping it fails the check 100 times over
        assert np.abs(K_p[key]).max() > 1e-4 * np.abs(expect).max()
