"""The generalized-momentum observer (issue 19's first block) against eqs. (5)-(7) and
against MuJoCo's contact torque on a two-link arm with gravity (``models/planar2.xml``)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import zoh_lowpass

from mj_teleop.observer import ForceObserver, MomentumObserver
from mj_teleop.plant.arms import arm_dofs, contact_torque, planar2_spec


def test_one_joint_of_constant_inertia_is_the_papers_observer():
    # Eqs. (5)-(7) in their acceleration-free z form and the momentum form's low-pass
    # of the implied torque are the same recursion: equal to rounding, on a random run.
    rng = np.random.default_rng(3)
    m, c, L, dt = 0.0018, 0.002, 12.0, 1e-3
    v = np.cumsum(rng.normal(0, 0.05, 2001))
    u = rng.normal(0, 0.2, 2000)
    for side in (1.0, -1.0):
        paper = ForceObserver(m, c, L, dt, side=side, v0=v[0])
        momentum = MomentumObserver(np.array([c]), L, dt, side=side)
        a = [paper.update(v[k], v[k + 1], u[k]) for k in range(2000)]
        b = [momentum.update(np.array([[m]]), np.zeros(1), v[k:k + 1], v[k + 1:k + 2],
                             u[k:k + 1])[0] for k in range(2000)]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))


def _press(gravity: bool, L: float = 40.0):
    """The slave of planar2 driven by gravity compensation and a joint PD toward a pose
    beyond the wall, 3 s at 1 kHz: its second link meets the plate at 0.1 s and presses.
    Returns the observer's estimates, MuJoCo's contact torque on the slave's joints
    (-qfrc_constraint of each step: positive opposing +q, as f_e in eq. (2)) and
    the plate's J^T f from ``mj_contactForce`` (``plant.arms.contact_torque``)."""
    spec = planar2_spec()
    if not gravity:
        spec.option.gravity = [0.0, 0.0, 0.0]
    m = spec.compile()
    d = mujoco.MjData(m)
    dofs = arm_dofs(m, ["slave_shoulder", "slave_elbow"])
    acts = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
            for n in ("slave_shoulder_motor", "slave_elbow_motor")]
    wall = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall_plate")
    d.qpos[dofs] = [0.6, 0.6]
    mujoco.mj_forward(m, d)
    q_d, K, B = np.array([0.1, 0.2]), np.array([20.0, 10.0]), np.array([2.0, 1.0])
    damping = m.dof_damping[dofs].copy()
    obs = MomentumObserver(damping, L, m.opt.timestep, side=-1.0)
    M_full = np.zeros((m.nv, m.nv))
    est, f_e, jtf = [], [], []
    for _ in range(3000):
        q, v = d.qpos[dofs].copy(), d.qvel[dofs].copy()
        d.ctrl[acts] = d.qfrc_bias[dofs] + K * (q_d - q) - B * v
        mujoco.mj_step(m, d)
        # After mj_step: the inertia, qfrc_bias, qfrc_constraint and the contacts are those of
        # the step's start; qvel is the new velocity.
        mujoco.mj_fullM(m, d, M_full)
        M = M_full[np.ix_(dofs, dofs)]
        u = d.qfrc_actuator[dofs].copy()
        est.append(obs.update(M, d.qfrc_bias[dofs], v, d.qvel[dofs], u).copy())
        f_e.append(-d.qfrc_constraint[dofs])
        jtf.append(contact_torque(m, d, wall, dofs))
    return np.array(est), np.array(f_e), np.array(jtf), L, m.opt.timestep


@pytest.mark.parametrize("gravity", [True, False], ids=["gravity", "horizontal"])
def test_each_joints_estimate_is_the_low_pass_of_the_walls_torque(gravity):
    est, f_e, jtf, L, dt = _press(gravity)
    contact = np.abs(f_e).sum(axis=1) > 0
    assert contact[:80].sum() == 0 and contact[200:].all()  # meets the wall at ~0.1 s
    peak = np.abs(f_e).max(axis=0)
    assert np.all(peak > 1.0)  # both joints feel the wall (N·m), with gravity or not
    # The ZOH low-pass L/(s + L) of MuJoCo's own contact torque, joint by joint.
    want = zoh_lowpass(f_e, L, dt)
    # est[k] is f̂ after step k, which has seen f_e[0..k]: shift by one to align.
    err = np.abs(est[:-1] - want[1:]).max(axis=0)
    # Exact to rounding (4e-16 of peak measured; the bound is 1 % of peak).
    assert np.all(err <= 1e-12 * peak), (err, peak)
    # qfrc_constraint on the joints is J^T f of the contact force MuJoCo reports.
    np.testing.assert_allclose(-jtf, f_e, rtol=0, atol=1e-9 * peak.max())
