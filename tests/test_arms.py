"""The OpenArm follower (issue 19): the momentum observer on its seven joints, with
gravity, against the table's contact torque that MuJoCo's contact produces."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest
from conftest import zoh_lowpass

from mj_teleop.errors import DependencyNotInstalled
from mj_teleop.observer import MomentumObserver
from mj_teleop.plant.arms import add_table, arm_dofs, contact_torque, openarm_spec

ARM = [f"openarm_right_joint{i}" for i in range(1, 8)]
FINGERS = ["openarm_right_finger_joint1", "openarm_right_finger_joint2"]
Q0 = np.array([0.3, 0.4, 0.0, 1.0, 0.0, 0.3, 0.0])  # away from every arm joint's limit
L = 40.0


def _qpos(m, joints):
    return [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)])
            for j in joints]


@pytest.fixture(scope="module")
def press():
    return _press()


def _press():
    """The follower at Q0, a table 8 cm below its hand, and a joint PD with gravity
    compensation toward the pose 14 cm lower (J⁺ Δx): 3 s at the model's 2 ms step.
    Every actuated joint of both arms and grippers gets the same law (the leader and
    the fingers hold still)."""
    spec = openarm_spec()
    probe = spec.compile()
    pd = mujoco.MjData(probe)
    pd.qpos[_qpos(probe, ARM)] = Q0
    mujoco.mj_forward(probe, pd)
    ee = mujoco.mj_name2id(probe, mujoco.mjtObj.mjOBJ_BODY, "openarm_right_ee_base_link")
    hand = [g for g in range(probe.ngeom) if probe.geom_bodyid[g] in (ee, ee + 1, ee + 2)]
    jac = np.zeros((3, probe.nv))
    mujoco.mj_jacBody(probe, pd, jac, None, ee)
    dq = np.linalg.pinv(jac[:, arm_dofs(probe, ARM)]) @ np.array([0.0, 0.0, -0.14])
    x, y, _ = pd.xpos[ee]
    low = min(pd.geom_xpos[g][2] for g in hand)
    m = add_table(spec, (x, y, low - 0.08), (0.15, 0.15, 0.02)).compile()
    d = mujoco.MjData(m)
    d.qpos[_qpos(m, ARM)] = Q0
    mujoco.mj_forward(m, d)
    target = d.qpos.copy()
    target[_qpos(m, ARM)] = Q0 + dq
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
    side = arm_dofs(m, ARM + FINGERS)  # the whole follower: its inertia couples them
    acts = [(a, int(m.jnt_dofadr[m.actuator_trnid[a, 0]]),
             int(m.jnt_qposadr[m.actuator_trnid[a, 0]])) for a in range(m.nu)]
    obs = MomentumObserver(m.dof_damping[side], L, m.opt.timestep, side=-1.0)
    M = np.zeros((m.nv, m.nv))
    est, total, tab = [], [], []
    for _ in range(1500):
        for a, dof, qa in acts:
            d.ctrl[a] = d.qfrc_bias[dof] + 20.0 * (target[qa] - d.qpos[qa]) - 4.0 * d.qvel[dof]
        v = d.qvel[side].copy()
        mujoco.mj_step(m, d)
        mujoco.mj_fullM(m, d, M)
        est.append(obs.update(M[np.ix_(side, side)], d.qfrc_bias[side], v, d.qvel[side],
                              d.qfrc_actuator[side]).copy())
        total.append(-d.qfrc_constraint[side])
        tab.append(-contact_torque(m, d, table, side))
    return np.array(est), np.array(total), np.array(tab), m.opt.timestep


def test_the_table_is_the_only_constraint_on_the_followers_arm_joints(press):
    _, total, tab, _ = press
    arm = slice(0, len(ARM))
    touching = np.abs(tab[:, arm]).sum(axis=1) > 0
    # The hand lands at 0.1 s, bounces, and rests on the table from 0.62 s (tick 310).
    assert not touching[:40].any() and touching[400:].all()
    # With frictionloss removed and the arm away from its limits, qfrc_constraint on the
    # arm's joints is the table's J^T f (the gripper's own contacts cancel there).
    np.testing.assert_allclose(tab[:, arm], total[:, arm], rtol=0,
                               atol=1e-12 * np.abs(total[:, arm]).max())
    steady = np.abs(tab[-1, arm])
    assert (steady > 0.1).sum() >= 5, steady  # gravity and the push load most joints


def test_each_arm_joints_estimate_is_the_low_pass_of_the_tables_torque(press):
    est, total, tab, dt = press
    arm = slice(0, len(ARM))
    want = zoh_lowpass(tab, L, dt)[1:, arm]
    peak = np.abs(tab[:, arm]).max(axis=0)
    err = np.abs(est[:-1, arm] - want).max(axis=0)
    # Exact to rounding on every joint (the bound is 1 % of each joint's peak).
    assert np.all(err <= 1e-9 * peak.max()), (err, peak)
    # On the fingers it also holds their own contacts and limits: the whole constraint.
    np.testing.assert_allclose(est[:-1], zoh_lowpass(total, L, dt)[1:], rtol=0,
                               atol=1e-9 * np.abs(total).max())


def test_without_openarm_mujoco_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "openarm_mujoco", None)
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'mj-teleop\[openarm\]'"):
        openarm_spec()


def test_each_hands_tool_point_is_midway_between_its_fingertips():
    # openarm_<side>_tcp (OPENARM_TCP in the hand's frame) against the fingers' own
    # collision meshes at the model's pose: each finger's farthest vertex along the
    # hand's -z, and the point midway between the two (within 0.5 mm), on both arms.
    m = openarm_spec().compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for side in ("left", "right"):
        hand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"openarm_{side}_ee_base_link")
        R, p = d.xmat[hand].reshape(3, 3), d.xpos[hand]
        ends = []
        for finger in ("inner", "outer"):
            low = []
            for g in range(m.ngeom):
                name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
                if name.startswith(f"finger_{finger}_{side}_collision"):
                    mesh = m.geom_dataid[g]
                    adr, num = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
                    world = (m.mesh_vert[adr:adr + num] @ d.geom_xmat[g].reshape(3, 3).T
                             + d.geom_xpos[g])
                    local = (world - p) @ R
                    low.append(local[np.argmin(local[:, 2])])
            assert low, (side, finger)
            ends.append(min(low, key=lambda v: v[2]))
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"openarm_{side}_tcp")
        tcp = (d.site_xpos[site] - p) @ R
        np.testing.assert_allclose(tcp, np.mean(ends, axis=0), rtol=0, atol=5e-4)
