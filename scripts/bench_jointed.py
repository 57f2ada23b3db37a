"""Cost of one n-joint closed-loop tick against MuJoCo stepping the same arms, in one run.

    python scripts/bench_jointed.py [--arms planar2 openarm] [--duration S] [--repeat 5]
                                    [--kinds smc wave ...] [--no-profile] [--top 15]

The jointed twin of ``bench.py`` (issue 19).  The floor is the same compiled
``ArmPlant`` model stepped with ``mj_step`` at the run's *own* controls: each
tick's motor ctrl is rebuilt from the trajectory, so the floor's slave meets the
plate, and integrates the same bias, as the run's does.  The motor input is
``c = K x_ref + B v_ref + tau_ff + h``; with the impedance implicit in the
motor's affine bias the torque it applies over a step is ``c - K x - B v'``
(v' the velocity after the step), and the law's torque is that less h, so

    c = u + h + K x + B v'      (u, h, x, v the columns u_s/h_s/x_s/v_s, and _m)

per joint, K, B each joint's gains (``blocks.joint_gains``; none for arms coupled in task
space, whose motors hold no impedance: ``c = u + h``).  The master's ctrl
is ``signs * c_m`` and the operator's torque ``signs * f_h`` goes through
``qfrc_applied``, as ``ArmPlant.finish`` does.  Only the controller layer
(channel, observers, laws, M and Jacobians read back, contact torques, logging)
is missing from the floor.  An untimed replay checks that it is the same physics:
the fraction of ticks the slave touches the plate (the run's ``contact`` column)
and the largest |x_s| difference.

The loop is ``mj_teleop.run`` whole (its ``ArmPlant`` build and the trajectory's
columns included, as ``bench.py`` times it) and, from its progress calls (every
1000 ticks), its ticks alone.  The loop and the floor are timed alternately,
``--repeat`` times each, arms after arms; the best of each is reported.  Then one
run of each is profiled (cProfile, by tottime and by cumtime): where the tick's
time goes (cProfile's own cost per call inflates the many small calls).

Beside the floor, the C-level rate: the same steps in MuJoCo's own loop
(``mujoco.rollout``, the recorded controls open loop), which a loop calling MuJoCo's C
functions from compiled code could approach; it is checked to end where the floor does.

``--kinds``: each arms' scene once per ``controller.kind`` (``tdpa`` over its default
base, or ``tdpa:smc`` for ``controller.base = "smc"``), all interleaved; the column
``/smc`` is the loop's best per-tick cost over the first kind's (smc's) on the same
arms.  The floor replays a kind's ctrl from ``K x + B v'`` with the scene's gains, which
is its physics only for the kinds whose impedance those are (smc, pd, four_channel):
for wave and tdpa it is a floor of MuJoCo's cost only (its contact column says so).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

import mj_teleop as mt
from mj_teleop import paper_pair
from mj_teleop.plant.arms import contact_torque
from mj_teleop.plant.jointed import ArmPlant
from mj_teleop.scene.blocks import arms_params

ROOT = Path(__file__).resolve().parents[1]
#: Each arms' scene, and its default duration (s).
#: ``pair`` is the paper's ``contact_wall`` as its n = 1 case (``paper_pair.as_mjcf_pair``:
#: the single-link pair written as an MJCF pair, run through the compiled tick).
SCENES = {"planar2": "planar2_wall", "openarm": "openarm_table", "pair": "contact_wall"}
DURATIONS = {"planar2": 10.0, "openarm": 5.0, "pair": 10.0}
#: Where ``pair``'s MJCF file is written, for the benchmark's life.
_PAIR_FOLDER = tempfile.TemporaryDirectory(prefix="bench-jointed-pair-")
#: The openarm scene from planar2_wall's when scenes/openarm_table.toml is absent.
OPENARM_OVERRIDES = ['arms.model="openarm"', "arms.push=[0.0, 0.0, -1.0]",
                     "arms.wall_position=[]", "arms.wall_normal=[]", "sim.dt=0.002",
                     "controller.K_m=20.0", "controller.K_s=20.0", "controller.B_m=4.0",
                     "controller.B_s=4.0"]


def load(arms: str, duration: float, kind: str | None = None) -> mt.Scene:
    """``arms`` (a key of ``SCENES``, or any scene's name or path) for ``duration`` s,
    ``kind`` its controller's; a single-link scene as its n = 1 case (what ``mt.run``
    runs), so the floor steps the model the run steps."""
    name = SCENES.get(arms, arms)
    sets = [f"sim.duration={duration}"]
    if kind is not None:
        kind, _, base = kind.partition(":")
        sets.append(f'controller.kind="{kind}"')
        if base:
            sets.append(f'controller.base="{base}"')
    path = ROOT / "scenes" / f"{name}.toml"
    if name == "openarm_table" and not path.exists():
        scene = mt.load_scene(ROOT / "scenes" / "planar2_wall.toml")
        return scene.with_overrides([*OPENARM_OVERRIDES, *sets])
    scene = mt.load_scene(path if path.exists() else name, sets)
    if not scene.arms.jointed:
        return paper_pair.as_mjcf_pair(scene, _PAIR_FOLDER.name,
                                       f"{Path(str(name)).stem}.xml")
    return scene


@dataclass
class Controls:
    """What the run put into MuJoCo each tick, in ``d.ctrl`` / ``d.qfrc_applied`` order."""

    ctrl: np.ndarray      # (ticks, nu)
    applied: np.ndarray   # (ticks, nv)
    gains: dict[str, np.ndarray]


def recorded_controls(scene: mt.Scene, traj: mt.Trajectory, plant: ArmPlant) -> Controls:
    """Each tick's motor ctrl, ``c = u + h + K x + B v'``, and the operator's joint torques."""
    if scene.sim.log_every != 1:
        raise SystemExit("bench_jointed: needs every tick logged (sim.log_every = 1)")
    # the impedance the motors hold: each joint's gains, none in task space (arms_params)
    params = arms_params(scene)
    g = {k: np.asarray(getattr(params, k), dtype=float) for k in ("K_m", "B_m", "K_s", "B_s")}

    def motor(side: str) -> np.ndarray:
        x, v = traj[f"x_{side}"], traj[f"v_{side}"]
        v_next = np.vstack([v[1:], v[-1:]])  # the velocity after the step (last: as before)
        return traj[f"u_{side}"] + traj[f"h_{side}"] + g[f"K_{side}"] * x + g[f"B_{side}"] * v_next

    m = plant.model
    ctrl = np.zeros((len(traj), m.nu))
    ctrl[:, plant.act_m] = plant.signs * motor("m")
    ctrl[:, plant.act_s] = motor("s")
    applied = np.zeros((len(traj), m.nv))
    applied[:, plant.dofs_m] = plant.signs * traj["f_h"]
    return Controls(ctrl, applied, g)


def floor_plant(scene: mt.Scene, controls: Controls) -> ArmPlant:
    """A fresh plant of the scene, the motors' impedance set as the loop sets it."""
    plant = ArmPlant(arms_params(scene), visuals=False)  # the run's own model
    g = controls.gains
    plant.set_impedance(+1.0, g["K_m"], g["B_m"])
    plant.set_impedance(-1.0, g["K_s"], g["B_s"])
    return plant


def time_floor(scene: mt.Scene, controls: Controls) -> tuple[float, np.ndarray]:
    """Per-tick cost of mj_step (``substeps`` a tick) on the same model, the recorded
    controls held; and the final qpos (to check the untimed replay is this run)."""
    plant = floor_plant(scene, controls)
    m, d = plant.model, plant.data
    dctrl, dapplied, step = d.ctrl, d.qfrc_applied, mujoco.mj_step
    sub = range(scene.sim.substeps)
    rows = zip(controls.ctrl, controls.applied, strict=True)
    t0 = time.perf_counter()
    for c, a in rows:
        dctrl[:] = c
        dapplied[:] = a
        for _ in sub:
            step(m, d)
    return (time.perf_counter() - t0) / len(controls.ctrl), d.qpos.copy()


def time_rollout(scene: mt.Scene, controls: Controls) -> tuple[float, np.ndarray]:
    """Per-tick cost of the same steps in MuJoCo's own C loop (``mujoco.rollout``: the
    recorded ctrl and applied torques as open-loop controls, each held ``substeps``
    steps), and the final qpos (to check it ends where the floor does, bit for bit)."""
    plant = floor_plant(scene, controls)
    m, d = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, start, spec)
    sub = scene.sim.substeps
    control = np.repeat(np.hstack([controls.ctrl, controls.applied]), sub, axis=0)[None]
    control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
    t0 = time.perf_counter()
    state, _ = rollout.rollout(m, d, start[None], control, control_spec=control_spec)
    cost = (time.perf_counter() - t0) / len(controls.ctrl)
    return cost, state[0, -1, 1:1 + m.nq]  # FULLPHYSICS: time, then qpos


def replay(scene: mt.Scene, controls: Controls) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The floor again, untimed: the slave's x each tick, whether it touched the plate
    (the run's ``contact``: a nonzero contact torque), and the final qpos."""
    plant = floor_plant(scene, controls)
    m, d = plant.model, plant.data
    n = len(controls.ctrl)
    xs, touch = np.empty((n, plant.n)), np.zeros(n, dtype=bool)
    dofs = list(plant.dofs_s)
    for k in range(n):
        xs[k] = d.qpos[plant.q_s]
        d.ctrl[:] = controls.ctrl[k]
        d.qfrc_applied[:] = controls.applied[k]
        for _ in range(scene.sim.substeps):
            mujoco.mj_step(m, d)
            touch[k] |= bool(contact_torque(m, d, plant.wall_geom, dofs).any())
    return xs, touch, d.qpos.copy()


def time_loop(scene: mt.Scene) -> tuple[float, float, mt.Trajectory]:
    """Per-tick cost of ``mj_teleop.run`` whole, and of its ticks alone (between its
    first and last progress calls)."""
    stamps: list[tuple[int, float]] = []

    def progress(done: int, total: int) -> None:
        stamps.append((done, time.perf_counter()))

    t0 = time.perf_counter()
    traj = mt.run(scene, progress=progress)
    whole = (time.perf_counter() - t0) / scene.sim.n_steps
    ticks = [s for s in stamps if s[0] > 0]
    if len(ticks) >= 2 and ticks[-1][0] > ticks[0][0]:
        (k0, t_a), (k1, t_b) = ticks[0], ticks[-1]
        alone = (t_b - t_a) / (k1 - k0)
    else:
        alone = float("nan")
    return whole, alone, traj


@dataclass
class Case:
    arms: str
    kind: str
    scene: mt.Scene
    controls: Controls
    contact_loop: float
    contact_floor: float
    x_err: float
    same_final: bool
    loops: list[float] = field(default_factory=list)
    ticks: list[float] = field(default_factory=list)
    floors: list[float] = field(default_factory=list)
    rollouts: list[float] = field(default_factory=list)
    same_rollout: bool = True


def prepare(arms: str, duration: float, kind: str | None = None) -> Case:
    scene = load(arms, duration, kind)
    _, _, traj = time_loop(scene)
    controls = recorded_controls(scene, traj, ArmPlant(arms_params(scene), visuals=False))
    xs, touch, q_end = replay(scene, controls)
    _, q_floor = time_floor(scene, controls)
    return Case(arms, kind or scene.controller.kind, scene, controls,
                float(np.mean(traj["contact"])), float(np.mean(touch)),
                float(np.max(np.abs(xs - traj["x_s"]))), bool(np.array_equal(q_end, q_floor)))


def profile(case: Case, top: int) -> str:
    """cProfile of one run: the ``top`` functions by tottime, then the project's and
    MuJoCo's by cumtime (which phase of the tick holds them)."""
    prof = cProfile.Profile()
    prof.enable()
    mt.run(case.scene)
    prof.disable()
    out = io.StringIO()
    stats = pstats.Stats(prof, stream=out)
    stats.sort_stats("tottime").print_stats(top)
    stats.sort_stats("cumulative").print_stats(r"mj_teleop|mujoco", top)
    return out.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="+", default=["planar2", "openarm"],
                    help=f"{', '.join(sorted(SCENES))} or any scene's name or path")
    ap.add_argument("--duration", type=float, default=None,
                    help="s (default: 10 for planar2, 5 for openarm)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--top", type=int, default=15, help="profile rows (by tottime)")
    ap.add_argument("--kinds", nargs="+", default=None,
                    help="controller kinds to time on each arms (tdpa:BASE for tdpa over BASE)")
    ap.add_argument("--no-profile", action="store_true")
    args = ap.parse_args()
    cases = [prepare(a, args.duration or DURATIONS.get(a, 10.0), k) for a in args.arms
             for k in (args.kinds or [None])]
    for _ in range(args.repeat):  # interleaved: loop, floor, arms after arms
        for case in cases:
            whole, alone, _ = time_loop(case.scene)
            case.loops.append(whole)
            case.ticks.append(alone)
            floor, q_floor = time_floor(case.scene, case.controls)
            case.floors.append(floor)
            cost, q_rollout = time_rollout(case.scene, case.controls)
            case.rollouts.append(cost)
            case.same_rollout &= bool(np.array_equal(q_rollout, q_floor))
    print(f"best of {args.repeat}, interleaved; us per control tick")
    print(f"{'arms':8} {'kind':16} {'ticks':>6} {'loop':>8} {'loop':>8} {'floor':>7} "
          f"{'ratio':>6} {'ratio':>6} {'/smc':>6}  {'contact':>11}  {'max|dx_s|':>9} "
          f"{'C':>6}")
    print(f"{'':8} {'':16} {'':>6} {'(run)':>8} {'(ticks)':>8} {'':>7} {'(run)':>6} "
          f"{'(tick)':>6} {'(tick)':>6}  {'loop/floor':>11}  {'rad':>9} {'rollout':>6}")
    first = {}
    for c in cases:
        loop, alone, floor = min(c.loops), min(c.ticks), min(c.floors)
        own = first.setdefault(c.arms, alone)
        print(f"{c.arms:8} {c.kind:16} {c.scene.sim.n_steps:6d} {loop * 1e6:8.1f} "
              f"{alone * 1e6:8.1f} {floor * 1e6:7.1f} {loop / floor:6.2f} {alone / floor:6.2f}"
              f" {alone / own:6.2f}  {c.contact_loop:5.3f}/{c.contact_floor:5.3f}"
              f"  {c.x_err:9.2g} {min(c.rollouts) * 1e6:6.1f}")
    for c in cases:
        if not c.same_final:
            print(f"  ({c.arms}: the timed floor ended elsewhere than its untimed replay)")
        if not c.same_rollout:
            print(f"  ({c.arms}: MuJoCo's rollout ended elsewhere than the floor)")
    print("loop (run): mj_teleop.run whole, plant build and trajectory columns included;"
          " (ticks): its ticks alone, between its progress calls; ratios to the floor;"
          " C rollout: the floor's steps in MuJoCo's own C loop (mujoco.rollout), us a"
          " tick, beside the floor called from Python")
    if args.no_profile:
        return
    for c in cases:
        print(f"\n== profile: {c.arms} ({c.scene.name}, {c.scene.sim.n_steps} ticks), "
              f"top {args.top} by tottime, then by cumtime ==")
        print(profile(c, args.top))


if __name__ == "__main__":
    main()
