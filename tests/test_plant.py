"""The plant: the MJCF model and the physics it integrates, against eqs. (1)-(2) and statics.

The expectations are the scene's numbers (m, c, wall stiffness and angle) and
closed forms from the geometry; the plant's outputs are only ever measured.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from mj_teleop._resources import model_path
from mj_teleop.plant import Plant
from mj_teleop.scene import Scene, load_scene
from mj_teleop.scene.blocks import plant_params

# (object type, count attribute) of every kind of MJCF element MuJoCo names.
OBJECTS = [
    (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
    (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
    (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
    (mujoco.mjtObj.mjOBJ_CAMERA, "ncam"),
    (mujoco.mjtObj.mjOBJ_LIGHT, "nlight"),
    (mujoco.mjtObj.mjOBJ_MESH, "nmesh"),
    (mujoco.mjtObj.mjOBJ_MATERIAL, "nmat"),
    (mujoco.mjtObj.mjOBJ_TEXTURE, "ntex"),
    (mujoco.mjtObj.mjOBJ_PAIR, "npair"),
    (mujoco.mjtObj.mjOBJ_EXCLUDE, "nexclude"),
    (mujoco.mjtObj.mjOBJ_EQUALITY, "neq"),
    (mujoco.mjtObj.mjOBJ_TENDON, "ntendon"),
    (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
    (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
    (mujoco.mjtObj.mjOBJ_HFIELD, "nhfield"),
    (mujoco.mjtObj.mjOBJ_SKIN, "nskin"),
    (mujoco.mjtObj.mjOBJ_FLEX, "nflex"),
    (mujoco.mjtObj.mjOBJ_KEY, "nkey"),
    (mujoco.mjtObj.mjOBJ_NUMERIC, "nnumeric"),
    (mujoco.mjtObj.mjOBJ_TEXT, "ntext"),
    (mujoco.mjtObj.mjOBJ_TUPLE, "ntuple"),
]


def scene_with(**sections) -> Scene:
    """The contact_wall scene with fields replaced: ``scene_with(wall={"stiffness": 1e3})``."""
    scene = load_scene("contact_wall")
    changes = {sec: dataclasses.replace(getattr(scene, sec), **kv) for sec, kv in sections.items()}
    return scene.replace(**changes)


def damping_only(plant: Plant) -> None:
    """Turn the slave motor into a pure torque source with 0.45 N*m*s/rad of (implicit) damping."""
    plant.model.actuator_biasprm[plant.act_s, :3] = (0.0, 0.0, -0.45)


# ---------------------------------------------------------------------------
# The MJCF
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("compiled", ["xml", "plant"])
def test_every_mjcf_element_is_named(compiled):
    model = (mujoco.MjModel.from_xml_path(str(model_path())) if compiled == "xml"
             else Plant(plant_params(load_scene("contact_wall"))).model)
    seen = 0
    for obj, count in OBJECTS:
        names = [mujoco.mj_id2name(model, obj, i) for i in range(getattr(model, count))]
        assert all(names), f"unnamed {obj.name}: ids {[i for i, n in enumerate(names) if not n]}"
        assert len(set(names)) == len(names), f"duplicate {obj.name} names: {names}"
        seen += len(names)
    assert model.nbody >= 5 and model.npair == 1 and model.nu == 3 and seen > 30


def test_plant_resolves_every_id():
    p = Plant(plant_params(load_scene("contact_wall")))
    ids = [p.j_m, p.j_s, p.j_w, p.act_m, p.act_s, p.act_h, p.body_master, p.body_slave,
           p.body_wall, p.body_mount, p.tip_site_m, p.tip_site_s]
    assert min(ids) >= 0
    assert len({p.dm, p.ds, p.dw}) == 3 and p.model.nv == 3
    assert p.model.actuator_trnid[p.act_m, 0] == p.j_m
    assert p.model.actuator_trnid[p.act_h, 0] == p.j_m
    assert p.model.actuator_trnid[p.act_s, 0] == p.j_s


# ---------------------------------------------------------------------------
# Eqs. (1)-(2): inertia, damping, nothing else on the hinges
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("m_m, m_s, ell, wall_mass", [
    (0.0018, 0.0018, 0.1, 0.01),   # Table 1
    (0.003, 0.0007, 0.15, 0.02),
    (0.0009, 0.05, 0.05, 0.005),
])
def test_inertia_about_each_joint_is_the_scenes_m(m_m, m_s, ell, wall_mass):
    plant = Plant(plant_params(scene_with(plant={"m_m": m_m, "m_s": m_s, "link_length": ell},
                             wall={"mass": wall_mass})))
    for x_m, x_s in [(0.0, 0.0), (0.7, -0.4), (-2.0, 0.29)]:
        plant.set_state(x_m, x_s)
        M = plant.mass_matrix()
        assert M[plant.dm, plant.dm] == pytest.approx(m_m, rel=1e-12)
        assert M[plant.ds, plant.ds] == pytest.approx(m_s, rel=1e-12)
        assert M[plant.dw, plant.dw] == pytest.approx(wall_mass, rel=1e-12)
        off = M - np.diag(np.diag(M))
        assert np.all(off == 0.0), off


@pytest.mark.parametrize("ell", [0.1, 0.15, 0.05])
def test_tips_are_link_length_from_the_joints_at_the_joint_angle(ell):
    plant = Plant(plant_params(scene_with(plant={"link_length": ell})))
    m = plant.model
    for x_m, x_s in [(0.0, 0.0), (0.5, 0.3), (-1.0, 1.2)]:
        plant.set_state(x_m, x_s)
        tips = plant.tip_positions()
        for side, x, tip in (("master", x_m, tips[0]), ("slave", x_s, tips[1])):
            base = plant.data.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_base")]
            # Counter-clockwise from +x seen from above (angles positive toward the wall).
            expected = base + ell * np.array([math.cos(x), math.sin(x), 0.0])
            np.testing.assert_allclose(tip, expected, atol=1e-14)


def test_hinges_have_damping_c_and_nothing_else():
    scene = scene_with(plant={"c_m": 0.005, "c_s": 0.0})
    plant = Plant(plant_params(scene))
    m = plant.model
    assert m.dof_damping[plant.dm] == 0.005 and m.dof_damping[plant.ds] == 0.0
    for j, dof in ((plant.j_m, plant.dm), (plant.j_s, plant.ds)):
        assert m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        assert not m.jnt_limited[j]
        assert m.jnt_stiffness[j] == 0.0
        assert m.dof_frictionloss[dof] == 0.0
        assert m.dof_armature[dof] == 0.0
    # The only passive torque on a hinge is -c v (eqs. 1-2).
    plant.set_state(0.2, -0.1, v_m=0.7, v_s=-1.3)
    assert plant.data.qfrc_passive[plant.dm] == pytest.approx(-0.005 * 0.7, rel=1e-14)
    assert plant.data.qfrc_passive[plant.ds] == 0.0
    plant = Plant(plant_params(scene_with(plant={"c_m": 0.0, "c_s": 0.003})))
    plant.set_state(0.0, 0.1, v_m=0.0, v_s=2.0)
    assert plant.data.qfrc_passive[plant.ds] == pytest.approx(-0.006, rel=1e-14)


def test_gravity_exerts_no_torque_on_the_hinges():
    plant = Plant(plant_params(load_scene("contact_wall")))
    m = plant.model
    assert np.linalg.norm(m.opt.gravity) > 9.0  # gravity is on; the axes make it harmless
    for j in (plant.j_m, plant.j_s):
        np.testing.assert_array_equal(np.abs(m.jnt_axis[j]), [0.0, 0.0, 1.0])
    for x_m, x_s, v_m, v_s in [(0, 0, 0, 0), (0.4, 0.25, 0, 0), (-1.2, 2.0, 3.0, -5.0),
                               (math.pi / 2, -math.pi / 3, 0.1, 0.2)]:
        plant.set_state(x_m, x_s, v_m, v_s)
        assert abs(plant.data.qfrc_bias[plant.dm]) < 1e-15
        assert abs(plant.data.qfrc_bias[plant.ds]) < 1e-15


# ---------------------------------------------------------------------------
# The wall
# ---------------------------------------------------------------------------


def static_push(stiffness: float, tau: float) -> tuple[Plant, float]:
    """Push the slave into the wall with a constant torque until it is at rest."""
    plant = Plant(plant_params(scene_with(wall={"stiffness": stiffness})))
    damping_only(plant)
    m, d = plant.model, plant.data
    a = plant.params.wall.angle
    plant.set_state(0.0, a - 0.01)
    d.ctrl[plant.act_s] = tau
    for _ in range(20000):
        mujoco.mj_step(m, d)
        if (abs(d.qvel[plant.ds]) < 1e-10 and abs(d.qvel[plant.dw]) < 1e-10
                and d.qpos[plant.qs] > a):
            break
    else:
        pytest.fail(f"the slave did not come to rest: v_s = {d.qvel[plant.ds]}")
    return plant, float(d.qpos[plant.qs])


@pytest.mark.parametrize("stiffness", [300.0, 1000.0])
@pytest.mark.parametrize("tau", [0.05, 0.2])
def test_wall_stiffness_is_physical(stiffness, tau):
    plant, x_s = static_push(stiffness, tau)
    a, ell = plant.params.wall.angle, plant.params.link_length
    f_e = plant.contact_torque()
    # At rest the contact holds the motor's torque (eq. 2 with x'' = x' = 0), and f_e > 0
    # opposes +x.
    assert f_e == pytest.approx(tau, rel=1e-6)
    # Force along the wall normal (the tip's direction of motion at first contact) and
    # the tip's displacement along it past first contact.
    force = f_e / (ell * math.cos(x_s - a))
    penetration = ell * math.sin(x_s - a)
    assert penetration > 0
    assert force / penetration == pytest.approx(stiffness, rel=0.05)


@pytest.mark.parametrize("angle, ell", [(0.3, 0.1), (0.6, 0.15), (0.1, 0.05)])
def test_first_contact_is_at_the_wall_angle(angle, ell):
    plant = Plant(plant_params(scene_with(wall={"angle": angle}, plant={"link_length": ell})))
    damping_only(plant)
    m, d = plant.model, plant.data
    plant.set_state(0.0, angle - 0.01)
    d.ctrl[plant.act_s] = 0.45 * 0.02  # creeps at 0.02 rad/s: 2e-5 rad per step
    first = None
    for _ in range(1500):
        x_before = float(d.qpos[plant.qs])
        mujoco.mj_step(m, d)  # the constraint force is computed at the state before the step
        if plant.contact_torque() != 0.0:
            first = x_before
            break
    assert first is not None, "no contact within 0.02 rad past the wall angle"
    # The creep moves 2e-5 rad per step: contact starts within a few steps of the angle,
    # never before it.
    assert angle - 1e-9 <= first < angle + 1e-4


def test_disabled_wall_exerts_no_force():
    plant = Plant(plant_params(scene_with(wall={"enabled": False})))
    damping_only(plant)
    m, d = plant.model, plant.data
    a = plant.params.wall.angle
    plant.set_state(0.0, a - 0.05)
    d.ctrl[plant.act_s] = 0.45 * 1.0  # 1 rad/s
    for _ in range(300):
        mujoco.mj_step(m, d)
        assert d.ncon == 0
        assert plant.contact_torque() == 0.0
        assert not np.any(d.qfrc_constraint)
    assert d.qpos[plant.qs] > a + 0.2


# ---------------------------------------------------------------------------
# The torque applied over a step: implicit Euler of eqs. (1)-(2)
# ---------------------------------------------------------------------------


def test_master_step_is_implicit_euler_of_eq1_with_an_impedance_hand():
    K_h, B_h = 5.0, 0.3
    scene = scene_with(human={"kind": "impedance", "K_h": K_h, "B_h": B_h},
                       plant={"m_m": 0.0025, "c_m": 0.004})
    plant = Plant(plant_params(scene))
    m, d = plant.model, plant.data
    dt, mm, cm = scene.sim.dt, scene.plant.m_m, scene.plant.c_m
    K_m, B_m = scene.controller.K_m, scene.controller.B_m
    plant.set_state(0.05, 0.0, v_m=0.3)
    rng = np.random.default_rng(0)
    for _ in range(50):
        x_old, v_old = float(d.qpos[plant.qm]), float(d.qvel[plant.dm])
        u_cmd, x_d = rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5)
        d.ctrl[plant.act_m] = u_cmd
        d.ctrl[plant.act_h] = K_h * x_d
        mujoco.mj_step(m, d)
        v_new = float(d.qvel[plant.dm])
        dv = v_new - v_old
        u_m = d.actuator_force[plant.act_m] + (-B_m) * dv
        f_h = d.actuator_force[plant.act_h] + (-B_h) * dv
        # The local impedances act at the new velocity (implicit) and the old angle.
        assert u_m == pytest.approx(u_cmd - K_m * x_old - B_m * v_new, abs=1e-12)
        assert f_h == pytest.approx(K_h * (x_d - x_old) - B_h * v_new, abs=1e-12)
        # Eq. (1): m (v' - v)/dt + c v' = u_m + f_h.
        assert u_m == pytest.approx(mm * dv / dt + cm * v_new - f_h, abs=1e-10)


def test_slave_step_in_contact_is_implicit_euler_of_eq2():
    scene = scene_with(plant={"m_s": 0.0012, "c_s": 0.003}, wall={"stiffness": 500.0})
    plant = Plant(plant_params(scene))
    m, d = plant.model, plant.data
    dt, ms, cs = scene.sim.dt, scene.plant.m_s, scene.plant.c_s
    K_s, B_s = scene.controller.K_s, scene.controller.B_s
    w = scene.wall
    a = w.angle
    plant.set_state(0.0, a - 0.005, v_s=0.2)
    in_contact = 0
    for _ in range(300):
        x_old, v_old = float(d.qpos[plant.qs]), float(d.qvel[plant.ds])
        xw_old = float(d.qpos[m.jnt_qposadr[plant.j_w]])
        vw_old = float(d.qvel[plant.dw])
        d.ctrl[plant.act_s] = K_s * (a + 0.1)  # drive the slave 0.1 rad into the wall
        mujoco.mj_step(m, d)
        v_new, vw_new = float(d.qvel[plant.ds]), float(d.qvel[plant.dw])
        dv = v_new - v_old
        u_s = d.actuator_force[plant.act_s] + (-B_s) * dv
        f_e = -float(d.qfrc_constraint[plant.ds])
        assert f_e == plant.contact_torque()
        in_contact += f_e != 0.0
        assert u_s == pytest.approx(K_s * (a + 0.1 - x_old) - B_s * v_new, abs=1e-12)
        # Eq. (2): m (v' - v)/dt + c v' = u_s - f_e.
        assert u_s == pytest.approx(ms * dv / dt + cs * v_new + f_e, abs=1e-9)
        # The plate: mass, mount spring (explicit) and damper (implicit), pushed by the contact.
        assert w.mass * (vw_new - vw_old) / dt == pytest.approx(
            -w.stiffness * xw_old - w.damping * vw_new + d.qfrc_constraint[plant.dw], abs=1e-9)
    assert in_contact > 200
    assert plant.contact_torque() > 0.0  # the wall pushes back, against +x


def test_a_disabled_wall_is_not_drawn(write_scene):
    """Nothing the slave could seem to meet: plate and mount are fully transparent."""
    plant = Plant(plant_params(load_scene(write_scene("[wall]\nenabled = false\n"))))
    for name in ("wall_plate", "wall_mount_geom"):
        gid = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        assert plant.model.geom_rgba[gid, 3] == 0.0
    shown = Plant(plant_params(load_scene(write_scene("[wall]\nenabled = true\n", "on.toml"))))
    gid = mujoco.mj_name2id(shown.model, mujoco.mjtObj.mjOBJ_GEOM, "wall_plate")
    assert shown.model.geom_rgba[gid, 3] > 0.0
