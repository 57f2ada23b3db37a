"""Cost of one closed-loop control tick against MuJoCo stepping the same physics, in one run.

    python scripts/bench.py [--scene contact_wall [contact_wall_jitter ...]] [--duration 60]
                            [--repeat 5]

The floor is the same compiled model stepped with the run's *own* controls:
the closed loop's ctrl values are rebuilt from its trajectory (the impedance
command of each side, and the human's profile), so the floor meets the wall,
slides the plate and integrates the same stiff bias as the run does; only
the controller layer (channel, observers, controllers, logging) is missing.
The two loops are timed alternately, ``--repeat`` times each, and the best of
each is reported with their ratio.  Several scenes are timed in one run, each
block of one loop and one floor per scene in turn; the ratio of each scene's
ratio to the first's says what its channel costs (the issue 10 target: jitter
and loss add at most 10 %).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import mj_teleop as mt
from mj_teleop.plant import Plant
from mj_teleop.scene.blocks import plant_params
from mj_teleop.simulate import human_command


def recorded_controls(scene: mt.Scene, traj: mt.Trajectory) -> np.ndarray:
    """(n, 3) ctrl rows the run applied: K x_ref + B v_ref + tau_ff per motor, and the hand's."""
    c = scene.controller
    if c.kind == "smc":
        ff_m = -c.theta_m * traj.f_h_hat - c.K1 * np.clip(traj.s_m / c.phi, -1, 1)
        ff_s = c.theta_s * traj.f_e_hat - c.K2 * np.clip(traj.s_s / c.phi, -1, 1)
    else:
        ff_m = ff_s = np.zeros(len(traj))
    ctrl = np.empty((len(traj), 3))
    ctrl[:, 0] = c.K_m * traj.x_s_T + c.B_m * traj.v_s_T + ff_m
    ctrl[:, 1] = c.K_s * traj.x_m_T + c.B_s * traj.v_m_T + ff_s
    ctrl[:, 2] = human_command(scene, traj.t)
    return ctrl


def time_closed_loop(scene: mt.Scene) -> tuple[float, mt.Trajectory]:
    t0 = time.perf_counter()
    traj = mt.run(scene)
    return (time.perf_counter() - t0) / len(traj), traj


def _ctrl_rows(plant: Plant, ctrl: np.ndarray) -> list[list[float]]:
    """The recorded controls in ``d.ctrl``'s own actuator order."""
    rows = np.empty_like(ctrl)
    rows[:, [plant.act_m, plant.act_s, plant.act_h]] = ctrl
    return rows.tolist()


def time_floor(scene: mt.Scene, ctrl: np.ndarray) -> float:
    """Per-step cost of mj_step on the same model with the recorded controls."""
    plant = Plant(plant_params(scene))
    m, d = plant.model, plant.data
    rows = _ctrl_rows(plant, ctrl)
    dctrl, step = d.ctrl, mujoco.mj_step
    t0 = time.perf_counter()
    for row in rows:
        dctrl[:] = row
        step(m, d)
    return (time.perf_counter() - t0) / len(rows)


def replay_error(scene: mt.Scene, ctrl: np.ndarray, traj: mt.Trajectory) -> float:
    """Max |x_s| difference between the floor's replay and the run (untimed): same physics?"""
    plant = Plant(plant_params(scene))
    m, d = plant.model, plant.data
    xs = np.empty(len(traj))
    for k, row in enumerate(_ctrl_rows(plant, ctrl)):
        xs[k] = d.qpos[plant.qs]
        d.ctrl[:] = row
        mujoco.mj_step(m, d)
    return float(np.max(np.abs(xs - traj.x_s)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", nargs="+", default=["contact_wall"],
                    help="one or more scenes, timed interleaved in one run")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cases = []
    for name in args.scene:
        scene = mt.load_scene(name, [f"sim.duration={args.duration}"])
        _, traj = time_closed_loop(scene)
        ctrl = recorded_controls(scene, traj)
        cases.append((scene, ctrl, replay_error(scene, ctrl, traj), [], []))
    for _ in range(args.repeat):  # interleaved: loop, floor, scene after scene
        for scene, ctrl, _, loops, floors in cases:
            loops.append(time_closed_loop(scene)[0])
            floors.append(time_floor(scene, ctrl))
    ratios = []
    for scene, _, err, loops, floors in cases:
        loop, floor = min(loops), min(floors)
        ratios.append(loop / floor)
        print(f"{scene.name}, {scene.sim.n_steps} steps, best of {args.repeat}, interleaved")
        print(f"  closed loop (mj_teleop.run)            {loop * 1e6:8.2f} us/step")
        print(f"  floor: mj_step with the run's controls {floor * 1e6:8.2f} us/step")
        print(f"  ratio                                  {loop / floor:8.2f}x")
        print(f"  (the floor replays the run: max |x_s - x_s(run)| = {err:.3g} rad)")
    for (scene, *_), r in zip(cases[1:], ratios[1:], strict=True):
        print(f"{scene.name}'s ratio / {cases[0][0].name}'s: {r / ratios[0]:.3f}")

if __name__ == "__main__":
    main()
