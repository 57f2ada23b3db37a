"""The task-space loop's own verdict in contact is MuJoCo's (issue 32).

``analyze`` linearises a scene coupled in task space where its run rests
(``jointed_analysis.own_loop``: the control tick's sampled map with MuJoCo's contact
rows, each side's task layer linearised by ``TaskSide.linearised``, at the run's rest
point, the means over the second before).  Checked here against MuJoCo three ways:

* the task layer's linear maps reproduce the torques and the force estimates the run's
  own ``TaskSide`` applied about its rest (1e-4 of their swing measured);
* the arm in contact, as the map steps it, moves as MuJoCo's step does from the rest
  pose turned at each joint (the contact's geometric stiffness held through the point
  MuJoCo's collision finds: planar2_planar3's capsule end rolls on the plate);
* the rightmost oscillation's rate against the rate the run itself shows
  (``metrics``' ``contact_growth_rate``: the Theil-Sen fit of the tool's swings'
  envelope over the run's last third, an independent measurement), within ``RATE``
  of it, the same sign, and the run's own verdict the same; the shipped scenes settle
  as their runs do.

Measured (mujoco 4.1.0; 1/s, predicted / the run's): planar2_planar3 -0.8087 / -0.8101,
pd -0.8823 / -0.8767, four_channel -0.797 / -0.801 (over 15 s: over 8 its two slowest
modes, -0.80 and -0.97 1/s, leave the envelope not one exponential), with T = 0.2 s
+0.0747 / +0.0755; stylus_openarm with B_m = 2 N·s/m, pd -0.0646 /
-0.0655, smc -1.0721 / -1.0715: the worst 1.4 %.  stylus_openarm itself settles at
-4.06 1/s, its run keeping no swing to fit.  (Linearised at the run's last tick
instead of its rest, stylus_openarm's pd rate moved from -0.074 to -0.054 1/s with the
tick of a 20 s run, its contact force swinging 4.5 N; with the contact's force held at
a point fixed in the link, the capsule end's turning stiffness r f it does not have
moved planar2_planar3's rates +0.006 1/s, 7 % at T = 0.15 s.)
"""

from __future__ import annotations

import functools
import json

import mujoco
import numpy as np
import pytest
from conftest import run_cli

import mj_teleop as mt
from mj_teleop.analysis.jointed import _soft_slave
from mj_teleop.jointed_analysis import (
    _linearised,
    analysis_tick,
    jointed_verdict,
    rest_point,
)
from mj_teleop.metrics import compute
from mj_teleop.simulate_jointed import arm_plant

#: The predicted rate within this fraction of the run's (the issue's acceptance).
RATE = 0.15

#: Each case: the scene, its overrides and the run's length (s).
CASES = {
    "planar2_planar3": ("planar2_planar3", (), 8.0),
    "planar2_planar3[pd]": ("planar2_planar3", ("controller.kind=pd",), 8.0),
    "planar2_planar3[four_channel]": ("planar2_planar3", ("controller.kind=four_channel",),
                                      15.0),
    "planar2_planar3[T=0.2]": ("planar2_planar3", ("channel.T1=0.2", "channel.T2=0.2"), 15.0),
    "stylus_openarm[pd,B_m=2]": ("stylus_openarm", ("controller.kind=pd", "controller.B_m=2"),
                                 15.0),
    "stylus_openarm[smc,B_m=2]": ("stylus_openarm", ("controller.B_m=2",), 15.0),
}


@functools.lru_cache(maxsize=8)
def _run(name: str, extra: tuple[str, ...], duration: float):
    scene = mt.load_scene(name, [*extra, f"sim.duration={duration}"])
    traj = mt.run(scene)
    return scene, traj, analysis_tick(scene, traj)


@pytest.mark.slow
def test_the_task_layer_linearised_is_the_runs_own_torque_and_estimate():
    # About the rest, the joints' torque each TaskSide applied (u_m, u_s) moves as
    # T dF - K dq - B dv and the estimate at the tool (F_h_hat, F_e_hat) as
    # κ (W df̂ + W_q dq), over the second before the analysis tick.
    scene, traj, k = _run(*CASES["planar2_planar3[T=0.2]"])
    loop, _ = _linearised(scene, traj, k)
    kappa = scene.arms.force_scale
    w = slice(k - 1000, k + 1)
    for maps, end, f, scale in ((loop.task[0], "m", "h", kappa), (loop.task[1], "s", "e", 1.0)):
        x, v, u = (traj.columns[f"{c}_{end}"] for c in ("x", "v", "u"))
        F, f_hat, F_hat = traj.columns[f"F_{end}"], traj.columns[f"f_{f}_hat"], \
            traj.columns[f"F_{f}_hat"]
        dq, dv = x[w] - x[k], v[w] - v[k]
        du = u[w] - u[k]
        pred = (F[w] - F[k]) / scale @ maps.T.T - dq @ maps.K.T - dv @ maps.B.T
        assert np.abs(du).max() > 1e-3  # a swing to compare (4e-3 N·m)
        assert np.abs(du - pred).max() < 2e-3 * np.abs(du).max(), end
        dF = F_hat[w] - F_hat[k]
        est = scale * ((f_hat[w] - f_hat[k]) @ maps.W.T + dq @ maps.W_q.T)
        assert np.abs(dF - est).max() < 2e-3 * np.abs(dF).max(), end


@pytest.mark.slow
def test_the_arm_in_contact_steps_as_mujoco_does_from_a_turned_pose():
    # The slave and the plate over one step from the rest pose turned by 1e-5 rad at one
    # joint, the motors holding the rest's torques plus the compensation: the map's step
    # (_soft_slave, with the contact's rows and its geometric stiffness) against
    # mj_step.  Held at the contact point fixed in the link, the wrist's response was
    # 5 % off; held where the collision puts it, 0.02 %.
    scene, traj, k = _run(*CASES["planar2_planar3[T=0.2]"])
    loop, _ = _linearised(scene, traj, k)
    rest = rest_point(traj, k)
    plant = arm_plant(scene, visuals=False)
    m, d = plant.model, plant.data
    dt, n = m.opt.timestep, loop.n
    plate = int(m.jnt_dofadr[plant._wall_joint])
    soft = _soft_slave(loop, dt, np.zeros((n, n)))

    def mujoco_step(dq: np.ndarray) -> np.ndarray:
        plant.set_pose(rest.x_m, rest.x_s + dq, float(rest.wall_x))
        mujoco.mj_forward(m, d)
        d.ctrl[plant.act_s] = rest.u_s + d.qfrc_bias[plant.dofs_s]
        d.ctrl[plant.act_m] = rest.u_m + d.qfrc_bias[plant.dofs_m]
        d.qfrc_applied[plant.dofs_m] = rest.f_h
        mujoco.mj_step(m, d)
        return np.concatenate([d.qvel[plant.dofs_s], [d.qvel[plate]]])

    def map_step(dq: np.ndarray) -> np.ndarray:
        q, v, q1, v1 = [np.zeros(0), dq], [np.zeros(0), np.zeros(n)], \
            [np.zeros(0), np.zeros(n)], [np.zeros(0), np.zeros(n)]
        p, p1 = np.zeros(2), np.zeros(2)
        soft(-loop.K_gs @ dq, q, v, q1, v1, p, p1)
        return np.concatenate([v1[1], [p1[1]]])

    base = mujoco_step(np.zeros(n))
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = 1e-5
        got, want = map_step(dq), mujoco_step(dq) - base
        assert np.abs(got - want).max() < 5e-3 * np.abs(want).max(), (j, got, want)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_the_task_own_loop_rate_in_contact_is_the_runs(case):
    scene, traj, k = _run(*CASES[case])
    verdict = jointed_verdict(scene, traj, k)
    metrics = compute(traj)
    root, rate = verdict.oscillation, metrics["contact_growth_rate"]
    assert root is not None and rate is not None, verdict.reason
    assert traj.contact[k] and metrics["contact_verdict"] in ("settles", "grows")
    assert (root.real > 0) == (rate > 0) == (metrics["contact_verdict"] == "grows")
    assert verdict.grows == (rate > 0)
    assert abs(root.real - rate) <= RATE * abs(rate), (root, rate)


@pytest.mark.slow
def test_stylus_openarm_settles_as_its_run_does():
    # its contact oscillation decays fast (-4.06 1/s predicted): the run keeps no swing to
    # fit, and MuJoCo's verdict is "settles", the linearisation's too
    scene, traj, k = _run("stylus_openarm", (), mt.load_scene("stylus_openarm").sim.duration)
    verdict = jointed_verdict(scene, traj, k)
    assert verdict.grows is False and verdict.oscillation.real < -1.0, verdict
    assert compute(traj)["contact_verdict"] == "settles"


@pytest.mark.slow
def test_analyze_gives_a_task_scenes_own_verdict_and_refuses_a_map(tmp_path):
    code, stdout, stderr = run_cli(["analyze", "planar2_planar3", "--points", "40",
                                    "--out", str(tmp_path / "a")])
    assert code == 0, stderr
    info = json.loads((tmp_path / "a" / "stability.json").read_text())
    assert info["grows"] is False and info["contact"] is True and info["reason"] == ""
    assert info["oscillation"][0] < 0 and info["joints"]["each"] == []
    assert "no joint's two-port" in info["joints"]["reason"]
    assert not (tmp_path / "a" / "joints").exists()
    assert "the linearised loop at t = 7.999 s (in contact): settles" in stdout
    code, _, stderr = run_cli(["analyze", "planar2_planar3", "--map",
                               "--out", str(tmp_path / "b")])
    assert code == 2 and "--map varies a joint's two-port numbers" in stderr, stderr
    assert not (tmp_path / "b").exists()


def test_the_clutch_released_or_just_engaged_gives_no_verdict_and_says_why():
    # planar2_planar3's clutch released over 2-3 s: the master's law is off there, and
    # over the 0.1 s after it engages its force is blended in; the sides are then not the
    # loop the map couples
    scene = mt.load_scene("planar2_planar3", ["arms.clutch=[2.0, 3.0]", "sim.duration=3.05"])
    traj = mt.run(scene)
    released = jointed_verdict(scene, traj, analysis_tick(scene, traj, 2.5))
    assert released.grows is None
    assert released.reason.startswith("the clutch is released at t = 2.5 s"), released.reason
    blended = jointed_verdict(scene, traj, analysis_tick(scene, traj))
    assert blended.grows is None and "the clutch engaged within 0.1 s" in blended.reason
