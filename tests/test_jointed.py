"""Arms with many joints in the loop (issue 19): the observers per joint against MuJoCo's
contact torque, steady contact against its closed form, free motion with delay, every
architecture per joint, one packet for all joints, and the scene's [arms] at the door."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import zoh_lowpass

import mj_teleop as mt
from mj_teleop.errors import SceneError
from mj_teleop.plant.jointed import ArmPlant
from mj_teleop.scene import blocks, to_toml

SCENES = {"planar2": "planar2_wall", "openarm": "openarm_table"}


def _scene(arms: str, *overrides: str) -> mt.Scene:
    return mt.load_scene(SCENES[arms]).with_overrides(list(overrides))


@pytest.fixture(scope="module")
def pressed():
    """Each shipped jointed scene run to its release (the operator still pushing)."""
    return {arms: (s := _scene(arms, f"sim.duration={d}"), mt.run(s))
            for arms, d in (("planar2", 5.0), ("openarm", 3.0))}


@pytest.mark.parametrize("arms", ["planar2", "openarm"])
def test_each_joints_estimates_are_the_low_pass_of_the_torques_mujoco_applied(pressed, arms):
    # The momentum observer in the loop: on every joint, f_e_hat is L/(s+L) of the wall's
    # Jᵀ f (mj_contactForce at each contact point) and f_h_hat of the operator's Jᵀ f,
    # with gravity on and the inertia coupling the joints.
    scene, traj = pressed[arms]
    dt = scene.sim.tick
    assert traj.joints == len(scene.arms.q0 or blocks.arms_params(scene).arms.q0)
    assert traj.contact.any() and traj.f_h.any()
    for est, true, L in ((traj.f_e_hat, traj.f_e, scene.controller.L_e),
                         (traj.f_h_hat, traj.f_h, scene.controller.L_h)):
        peak = np.abs(true).max()
        err = np.abs(est - zoh_lowpass(true, L, dt)).max(axis=0)
        # The bound is 1 % of peak; measured: 1e-16 to 6e-16 of peak.
        assert np.all(err <= 1e-12 * peak), (err, peak)
    # Most joints feel the contact: it is the arm's, not one joint's.
    assert (np.abs(traj.f_e).max(axis=0) > 0.01 * np.abs(traj.f_e).max()).sum() >= 2


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pd", "smc"])
def test_steady_contact_balances_the_operators_push_through_the_coupling(kind):
    # A constant push held on planar2 until the arms rest against the wall. The closed
    # form at rest (v = 0, estimates converged, gravity compensated): the slave's law
    # torques balance the wall's Jᵀ f (eq. (2): u_s = f_e), the master's balance the
    # operator's Jᵀ f_h (eq. (1): u_m = -f_h), and the coupling passes the push across:
    # for pd u_m = -u_s by (14)/(26) with equal gains; for smc the sliding variables decay
    # to 0 in the boundary layer, so K (x_m - x_s) = (1 - θ) f̂ on both sides and again
    # f_e = f_h.  The plate's spring holds the force the slave pushes it with: k x_wall.
    scene = _scene("planar2", f"controller.kind=\"{kind}\"", "human.t_stop=-1.0",
                   "sim.duration=12.0")
    traj = mt.run(scene)
    # Nearly at rest: a slow mode along the frictionless wall is still decaying (the
    # velocity's envelope halves in about 3 s), and its damping torque c v is 1e-4 N·m.
    end = traj.t > traj.t[-1] - 0.5
    assert np.abs(traj.v_s[end]).max() < 5e-3 and np.abs(traj.v_m[end]).max() < 5e-3
    _assert_held_contact_balances(scene, traj)



def _assert_held_contact_balances(scene: mt.Scene, traj) -> None:
    """At the run's last tick, within 2 %: the slave's law torques are the wall's Jᵀ f,
    the master's the operator's Jᵀ f_h (of the largest), the two equal each other
    through the coupling, and the plate's spring k x_wall holds the contact's normal
    force."""
    f_e, f_h = traj.f_e[-1], traj.f_h[-1]
    scale = np.abs(f_h).max()
    assert scale > 1.0  # N·m: a real load
    np.testing.assert_allclose(traj.u_s[-1], f_e, rtol=0, atol=0.02 * scale)
    np.testing.assert_allclose(-traj.u_m[-1], f_h, rtol=0, atol=0.02 * scale)
    np.testing.assert_allclose(f_e, f_h, rtol=0, atol=0.02 * scale)
    normal = np.asarray(scene.arms.wall_normal) / np.linalg.norm(scene.arms.wall_normal)
    spring = scene.wall.stiffness * traj.wall_x[-1]
    assert abs(traj.f_tip_e[-1] @ normal - spring) <= 0.02 * spring, (traj.f_tip_e[-1], spring)

@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pd", "smc"])
def test_openarms_hand_held_on_the_table_balances_each_side(kind):
    # openarm_table held 30 s, the fingertips on the plate: each side's law torques
    # balance its external torques, the slave's the table's Jᵀ f and the master's the
    # operator's Jᵀ f_h (measured within 0.24-0.26 % (pd) and 0.03 % (smc) of the push's
    # largest joint torque), the two equal each other through the coupling (1.6 % and
    # 0.52 %; with the push at 8 or 12 N, mu = 1 or T = 0.15 s: 1.3-1.7 % and 0.5-0.7 %),
    # and the plate's spring holds the force (6e-7).
    scene = _scene("openarm", f"controller.kind=\"{kind}\"", "sim.duration=30.0")
    traj = mt.run(scene)
    _assert_held_contact_balances(scene, traj)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pd", "smc"])
def test_free_motion_the_slave_follows_the_master_one_delay_behind(kind):
    # No wall; the operator swings the master's tip back and forth (10 N at 0.2 Hz). Each of the
    # slave's joints follows the master's joint delayed by T1, to a small fraction of the
    # motion (measured: 0.10-0.55 % of each joint's swing, pd and smc).
    scene = _scene("planar2", f"controller.kind=\"{kind}\"", "wall.enabled=false",
                   'human.profile="sine"', "human.amplitude=10.0", "human.frequency=0.2",
                   "sim.duration=8.0")
    traj = mt.run(scene)
    T = scene.T1_ticks
    x_m, x_s = traj.x_m, traj.x_s
    motion = (x_m.max(axis=0) - x_m.min(axis=0))
    assert np.all(motion > 0.1), motion  # rad: both joints swing
    lag = np.abs(x_s[T:] - x_m[:-T]).max(axis=0)
    assert np.all(lag < 0.02 * motion), (lag, motion)
    assert not traj.contact.any()


@pytest.mark.parametrize("kind", ["smc", "four_channel"])
def test_the_hand_in_joint_space_is_its_impedance_along_w_at_the_new_velocity(kind):
    # arms.push_joints = w on planar2 (the compiled tick for smc, the reference loop for
    # four_channel): the operator's joint torque is w (K_h (x_d - w·(x - x(0))) -
    # B_h w·ẋ'), its damping at the velocity the step ends with (MuJoCo integrates the
    # hand's bias implicitly, as the single-link hand's), to rounding (measured 6.6e-16
    # and 8.9e-16 of peak); the explicit form (ẋ at the tick's start) is off by
    # B_h w·(ẋ' - ẋ), 5.8e-4 and 6.3e-3 of peak.  The master's momentum observer sees
    # that torque: f_h_hat is L/(s+L) of f_h (eqs. (5)-(7)) to 4e-16 and 6e-16 of peak,
    # as for the operator at the tip.
    from mj_teleop.operator import profile_values

    scene = _scene("planar2", "arms.push=[]", "arms.push_joints=[1.0, 0.3]",
                   'human.kind="impedance"', "human.K_h=20.0", "human.B_h=2.0",
                   "human.value=-0.5", "sim.duration=3.0", f'controller.kind="{kind}"')
    traj = mt.run(scene)
    assert traj.contact.any()
    h = scene.human
    w = np.array([1.0, 0.3]) / np.hypot(1.0, 0.3)
    x_d = profile_values(blocks.operator_params(scene), traj.t)
    wx, wv = traj.x_m @ w, traj.v_m @ w
    pull = h.K_h * (x_d[:-1] - (wx[:-1] - wx[0]))
    implicit = (pull - h.B_h * wv[1:])[:, None] * w
    explicit = (pull - h.B_h * wv[:-1])[:, None] * w
    peak = np.abs(traj.f_h).max()
    assert peak > 1.0  # N·m: the hand pulls
    np.testing.assert_allclose(traj.f_h[:-1], implicit, rtol=0, atol=1e-12 * peak)
    assert np.abs(traj.f_h[:-1] - explicit).max() > 1e-4 * peak
    assert not traj.f_tip_h.any()  # no force at the tip: the operator is in joint space
    err = np.abs(traj.f_h_hat - zoh_lowpass(traj.f_h, scene.controller.L_h,
                                            scene.sim.tick)).max()
    assert err <= 1e-12 * peak, err


@pytest.mark.parametrize("kind", ["smc", "pd", "four_channel", "wave", "tdpa"])
def test_every_architecture_runs_per_joint_with_one_packet_for_all_joints(kind):
    # Each per-port law runs on every joint; the channel carries one packet a tick
    # holding every joint (a lost packet loses all joints at once).
    scene = _scene("planar2", f"controller.kind=\"{kind}\"", "sim.duration=1.0",
                   'channel.model="jitter"', "channel.jitter=0.01", "channel.loss=0.2")
    traj = mt.run(scene)
    n = scene.sim.n_steps
    assert len(traj.packets["packet_send_m2s"]) == n
    lost = traj.packets["packet_fate_m2s"] == 1
    assert 0.1 < lost.mean() < 0.3
    # What the slave holds at tick k is the master's state sent delay_m2s ago, every joint.
    age = np.rint(traj.delay_m2s / scene.sim.tick).astype(int)
    k = np.arange(n)
    sent = k - age
    ok = sent >= 0
    np.testing.assert_array_equal(traj.x_m_T[ok], traj.x_m[sent[ok]])


def test_the_leaders_coordinates_mirror_the_followers_pose():
    # OpenArm's leader is the left arm: ArmModel.master_signs make equal coordinates
    # mirror images across y = 0, every link (what a user pairing them expects).
    plant = ArmPlant(blocks.arms_params(_scene("openarm")))
    m, d = plant.model, plant.data
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.3, 0.3, plant.n) + np.array([0, 0, 0, 1.0, 0, 0, 0])
    d.qpos[plant.q_m] = plant.signs * q
    d.qpos[plant.q_s] = q
    mujoco.mj_forward(m, d)
    for i in range(1, 7):
        left = d.body(f"openarm_left_link{i}").xpos
        right = d.body(f"openarm_right_link{i}").xpos
        np.testing.assert_allclose(left, right * [1, -1, 1], atol=1e-3)


def test_a_single_link_scene_writes_no_arms_section():
    # The single-link pair is today's scene, file and bytes: [arms] is not written.
    scene = mt.load_scene("contact_wall")
    assert "[arms]" not in to_toml(scene)
    assert "[arms]" in to_toml(_scene("planar2"))
    assert mt.load_scene("planar2_wall").arms.model == "planar2"


@pytest.mark.parametrize("overrides, match", [
    (["arms.model=\"planar3\""], r"arms\.model = 'planar3': must be one of single, planar2, "
                                 r"openarm, stylus_openarm; did you mean 'planar2'"),
    (["arms.q0=[0.1, 0.2]"], r"arms\.q0 = \[0\.1, 0\.2\]: applies to arms with many joints"),
    (["arms.model=\"planar2\"", "arms.q0=[0.1]"],
     r"arms\.q0 = \[0\.1\]: must be 2 values, one for each joint of planar2 "
     r"\(slave_shoulder, slave_elbow\)"),
    (["arms.model=\"planar2\"", "arms.K_s=[1.0, -2.0]"], r"arms\.K_s = .*from 0 to"),
    (["arms.model=\"planar2\"", "arms.push=[0.0, 0.0, 0.0]"], r"arms\.push .*non-zero"),
    (["arms.model=\"planar2\"", "arms.wall_normal=[1.0, 0.0]"],
     r"arms\.wall_normal = \[1\.0, 0\.0\]: must be \[x, y, z\]"),
    (["arms.model=\"planar2\"", "arms.wall_friction=-1.0"], r"arms\.wall_friction"),
])
def test_arms_keys_are_checked_at_load_naming_the_field(overrides, match):
    with pytest.raises(SceneError, match=match) as info:
        mt.load_scene("contact_wall").with_overrides(overrides)
    assert "contact_wall.toml" in str(info.value)


@pytest.mark.parametrize("torque, match", [
    (lambda n: np.zeros(n), r"run: env_torque has shape \(\d+,\); expected \(\d+, 2\) \(a row "
                            r"a tick, a column a joint\)"),
    (lambda n: np.full((n, 2), np.nan), r"run: env_torque has shape .* and a non-finite value"),
    (lambda n: np.full((n, 2), 1e9), r"run: env_torque exceeds the torque bound"),
    (lambda n: "abc", r"run: env_torque = 'abc': expected an array of shape"),
])
def test_a_jointed_runs_environment_torque_is_checked_naming_it(torque, match):
    # issue 29: the single-link pair's env_torque (identification's input) on every arm,
    # a column a joint; a wrong one is refused before the run, naming what it expects
    scene = _scene("planar2", "sim.duration=0.01", "human.t_start=0.0")
    with pytest.raises(mt.errors.ArgumentError, match=match):
        mt.run(scene, env_torque=torque(scene.sim.n_steps))


@pytest.mark.parametrize("arms, kind", [("planar2", "smc"), ("planar2", "pd"),
                                        ("openarm", "smc")])
def test_the_laws_over_arrays_are_the_scalar_laws_joint_by_joint(arms, kind):
    # controllers.vector's smc and pd (what run uses) against one scalar law a joint
    # (controllers.jointwise over smc.py, pd.py): identical arrays, every column.
    from mj_teleop.simulate_jointed import jointed_controllers, run_jointed

    scene = _scene(arms, f'controller.kind="{kind}"', "sim.duration=3.0", "human.t_start=0.0")
    fast = mt.run(scene)
    plain = run_jointed(scene, controllers=jointed_controllers(
        scene, ArmPlant(blocks.arms_params(scene)), vector=False))
    assert fast.contact.any()
    for name, col in fast.columns.items():
        np.testing.assert_array_equal(col, plain.columns[name], err_msg=name)


def test_without_openarm_mujoco_a_run_names_the_scene_the_field_and_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "openarm_mujoco", None)
    scene = _scene("openarm", "sim.duration=1.0")
    with pytest.raises(mt.errors.DependencyNotInstalled,
                       match=r"openarm_table\.toml: arms\.model = 'openarm': the OpenArm "
                             r"model needs the openarm-mujoco package: "
                             r"pip install 'mj-teleop\[openarm\]'"):
        mt.run(scene)


@pytest.mark.parametrize("arms", ["planar2", "openarm"])
def test_a_runs_model_without_the_drawn_meshes_has_the_same_physics(arms):
    # A run's ArmPlant drops the meshes only drawn (visuals=False): the same bodies,
    # masses and inertias, and, stepped with the same controls, the same states and
    # contact forces bit for bit.
    params = blocks.arms_params(_scene(arms))
    full, bare = ArmPlant(params), ArmPlant(params, visuals=False)
    if arms == "openarm":
        assert bare.model.nmeshvert < 0.2 * full.model.nmeshvert
    for name in ("body_mass", "body_inertia", "body_ipos", "dof_damping", "jnt_range"):
        np.testing.assert_array_equal(getattr(full.model, name), getattr(bare.model, name))
    rng = np.random.default_rng(3)
    n = full.n
    for plant in (full, bare):
        plant.set_impedance(+1.0, np.full(n, 20.0), np.full(n, 2.0))
        plant.set_impedance(-1.0, np.full(n, 20.0), np.full(n, 2.0))
    x0 = full.begin_stacked()[0].copy()
    touched = 0
    for _ in range(600):
        # the slave pulled toward the wall's side, the master driven at random
        c = np.concatenate([x0[:n], x0[n:] - 0.3]) * 20.0 + rng.normal(0, 1.0, 2 * n)
        f_h = rng.normal(0, 1.0, n)
        out = [plant.finish_stacked(c, f_h, plant.begin_stacked()[1])
               for plant in (full, bare)]
        for a, b in zip(*out, strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(full.data.qpos, bare.data.qpos)
        touched += bool(out[0][2].any())
    assert touched  # the comparison covers the wall's contact too


@pytest.fixture(scope="module")
def hand_pressed():
    """planar2_wall with the operator an impedance along the push (200 N/m toward 12 cm
    past the master tip's start), held until the arms rest against the wall."""
    scene = _scene("planar2", 'human.kind="impedance"', "human.K_h=200.0", "human.B_h=10.0",
                   "human.value=0.12", 'controller.kind="pd"', "sim.duration=12.0")
    return scene, mt.run(scene)


def test_an_impedance_operator_pulls_the_tip_toward_its_target(hand_pressed):
    # The logged hand force against the law recomputed from the logged joints: MuJoCo's
    # tip and Jacobian at each kept pose, ṗ = J q̇, f = (K_h (x_d - (p - p0)·n) - B_h ṗ·n) n.
    scene, traj = hand_pressed
    plant = ArmPlant(blocks.arms_params(scene))
    n = np.asarray(scene.arms.push) / np.linalg.norm(scene.arms.push)
    x_d = mt.operator.profile_values(blocks.operator_params(scene), traj.t)
    jac = np.zeros((3, plant.model.nv))
    body, point = plant.tip_m
    p0 = traj.tip_m[0]
    for k in np.linspace(0, len(traj) - 1, 40).astype(int):
        plant.set_pose(traj.x_m[k], traj.x_s[k], traj.wall_x[k])
        np.testing.assert_array_equal(point(), traj.tip_m[k])
        mujoco.mj_jac(plant.model, plant.data, jac, None, point(), body)
        vel = jac[:, plant.dofs_m] @ traj.v_m[k]
        want = (scene.human.K_h * (x_d[k] - (point() - p0) @ n) - scene.human.B_h * vel @ n) * n
        np.testing.assert_allclose(traj.f_tip_h[k], want, rtol=0, atol=1e-12 * 30.0)
    assert traj.contact.any()


def test_an_impedance_operator_held_on_the_wall_balances_it_through_the_coupling(hand_pressed):
    # At rest against the wall: the hand's spring holds K_h (x_d - (p - p0)·n), the slave's
    # law torques balance the wall's Jᵀ f and the two arms' joint torques each other (the
    # closed form of the force push's steady contact, with this force).
    scene, traj = hand_pressed
    end = traj.t > traj.t[-1] - 0.5
    assert np.abs(traj.v_m[end]).max() < 1e-3 and np.abs(traj.v_s[end]).max() < 1e-3
    n = np.asarray(scene.arms.push) / np.linalg.norm(scene.arms.push)
    spring = scene.human.K_h * (scene.human.value - (traj.tip_m[-1] - traj.tip_m[0]) @ n)
    assert spring > 1.0  # N: the target is past the wall, the hand still pulls
    assert abs(traj.f_tip_h[-1] @ n - spring) <= 0.01 * spring
    f_e, f_h = traj.f_e[-1], traj.f_h[-1]
    scale = np.abs(f_h).max()
    np.testing.assert_allclose(traj.u_s[-1], f_e, rtol=0, atol=0.02 * scale)
    np.testing.assert_allclose(f_e, f_h, rtol=0, atol=0.02 * scale)


@pytest.mark.parametrize("arms", ["planar2", "openarm"])
def test_the_plates_contact_time_constant_is_the_physics_steps_whatever_the_sub_steps(arms):
    # The plant makes the tip-plate contact as stiff as the physics step allows: MuJoCo's
    # time constant 2 sim.dt, so sub-stepping (sim.control_dt = S sim.dt) refines the
    # contact rather than softening it S times (the n-joint plate took 2 dt S until issue
    # 29 found it: with S = 5, 33 % off in s_s against the single-link loop).
    for S in (1, 2, 5):
        scene = _scene(arms)
        dt = scene.sim.dt
        scene = scene.with_overrides([f"sim.control_dt={S * dt!r}", "channel.T1=0",
                                      "channel.T2=0"])
        assert scene.sim.substeps == S
        plant = ArmPlant(blocks.arms_params(scene), visuals=False)
        plate = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, "wall_plate")
        assert plant.model.geom_solref[plate, 0] == 2.0 * dt


def test_the_single_link_two_port_of_a_jointed_scene_is_refused_naming_the_per_joint_one():
    # On arms with many joints [plant] is not the arm: the single-link functions of
    # section 4 analysed it anyway (issue 30: arm3 came out "UNSTABLE (+0.124 1/s)" while
    # each of its joints is stable); they refuse, naming what analyses these arms.
    from mj_teleop.errors import ArgumentError
    from mj_teleop.scene import analysis

    scene = _scene("planar2")
    w = np.logspace(-1, 2, 20)
    calls = {
        "analyze_scene": lambda: analysis.analyze_scene(scene, w),
        "twoport_params": lambda: blocks.twoport_params(scene),
        "scene_terminated_loops": lambda: analysis.scene_terminated_loops(scene),
        "wall_operating_point": lambda: analysis.wall_operating_point(scene),
        "stability_map": lambda: analysis.stability_map(
            scene, "controller.K", np.array([1.0, 2.0]), "channel.T", np.array([0.1]), w),
    }
    for call in calls.values():
        with pytest.raises(ArgumentError, match=r"arms.model = 'planar2'.*joint_twoports"):
            call()
    single = mt.load_scene("contact_wall")
    assert blocks.twoport_params(single).m_m == single.plant.m_m
