"""One closed-loop run: the block diagram of Fig. 1 ticked at the control tick.

One control tick k (DESIGN.md), through the controller interface
(``mj_teleop.controllers.base``):

1. read x_k, v_k of both arms from MuJoCo;
2. each side's controller says what it sends; the channel delivers what has
   arrived by now (T1 ticks master→slave, T2 slave→master, section 2.2);
3. each controller returns its impedance command (K, B, x_ref, v_ref, τ_ff):
   K, B go to the actuator's affine bias, integrated implicitly by MuJoCo
   (re-set only when they change), K x_ref + B v_ref + τ_ff to ctrl;
4. the human's hand actuator gets its profile value; MuJoCo steps once;
5. from the step's result, the torques actually applied over it and the new
   velocities, the observers (eqs. (5)-(7)) and the controllers (e.g. the sliding
   variables of eq. (25)) advance.  The tick is logged.

What the channel did (the age of the sample each side used, whether it was
new, each packet's fate) is not logged per tick: it is the links' own record
(``Link.record``), taken when the trajectory is built (``channel_columns``),
so the constant channel's inline FIFO costs nothing more.

Physics finer than control (``sim.control_dt`` = S x ``sim.dt``, S =
``sim.substeps``): at step 4 MuJoCo steps S times with the command held
(zero-order hold: ctrl and the bias's K, B unchanged, so the impedance acts
at every physics step); the tick's u, f_h and f_e are the means of their
per-step values, so m (v_end - v_start) = tick x (mean u - mean of the damping
and contact terms): the momentum the observers' discrete model (eqs. (5)-(7))
sees is the one MuJoCo integrated.  States are read at the tick's start;
delays, ``log_every`` and the trajectory count control ticks.  With S = 1 (the
default, ``control_dt`` = 0) the loop is the one-step loop, byte for byte.

One loop for every arm (issue 29): ``run`` and ``reference_run`` tick
``simulate_jointed``'s loop, on vectors (one entry a paired joint), for the paper's
single-link pair too, as its n = 1 case (``paper_pair.as_mjcf_pair``: Table 1's
inertia written into an MJCF pair), whose trajectory is handed back in the pair's own
1-D columns (``pair_trajectory``).  ``run`` takes the compiled tick for every shipped
kind (``compiled_tick``); ``reference_run`` the plain tick, the spec, which the
compiled one equals bit for bit.  Only steps 1 and 4 touch MuJoCo.  The run is
deterministic: no randomness but the scene's seed (multisine phases), no wall clock.

A run that diverges is stopped at the exact tick: a non-finite value or a
state past ``scene.LIMITS``, a control MuJoCo would silently zero (non-finite
or beyond ``mujoco.mjMAXVAL``; checked before each step), or any MuJoCo
warning.  ``DivergenceError`` names the time and the signal and carries the
trajectory up to (excluding) that tick.  MuJoCo's warnings are caught while
the run steps (no lines on stderr, no ``MUJOCO_LOG.TXT``) and MuJoCo's
automatic reset on a bad state is disabled, so a bad value shows where it
arises instead of being replaced by zeros.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np

from mj_teleop._text import excerpt
from mj_teleop.channel import DIRECTIONS, packet_fates
from mj_teleop.controllers.base import check_controllers
from mj_teleop.errors import ArgumentError, DivergenceError, SceneError
from mj_teleop.operator import hand_commands
from mj_teleop.scene import LIMITS, Scene, blocks, to_toml
from mj_teleop.trajectory import COLUMNS, Trajectory

__all__ = ["RunLog", "channel_columns", "human_command", "pair_names", "pair_trajectory",
           "reference_run", "run", "run_or_diverged", "warning_tick"]

def human_command(scene: Scene, t: np.ndarray) -> np.ndarray:
    """The human hand actuator's ctrl per tick: f_h(t), or K_h x_d(t) for an impedance."""
    return hand_commands(blocks.operator_params(scene), t, seed=scene.sim.seed)


def _check_env_torque(env_torque: np.ndarray | None, n: int) -> np.ndarray | None:
    if env_torque is None:
        return None
    try:
        env_torque = np.asarray(env_torque, dtype=float)
    except (TypeError, ValueError):
        raise SceneError(f"run: env_torque = {excerpt(env_torque)}: expected {n} numbers "
                         "(one per tick)") from None
    if env_torque.shape != (n,) or not np.all(np.isfinite(env_torque)):
        raise SceneError(f"run: env_torque must be {n} finite values (one per tick), "
                         f"got shape {env_torque.shape}")
    if np.max(np.abs(env_torque), initial=0.0) > LIMITS["torque"]:
        raise SceneError(f"run: env_torque exceeds the torque bound {LIMITS['torque']:g} N*m")
    return env_torque


def _arguments(scene: Any, progress: Any, controllers: Any, where: str) -> tuple:
    """``run``'s and ``reference_run``'s arguments checked at the door: the scene, the
    progress callback and the (master, slave) pair (the scene's kind when None)."""
    if not isinstance(scene, Scene):
        raise ArgumentError(f"{where}: scene = {excerpt(scene)}: expected a Scene "
                            "(mj_teleop.load_scene(path or name))")
    if progress is not None and not callable(progress):
        raise ArgumentError(f"{where}: progress = {excerpt(progress)}: expected a callable "
                            "progress(done, total), or None")
    if controllers == ():  # a jointed run checks its own
        return ()
    if controllers is None:
        return check_controllers(blocks.controllers_for(scene),
                                 f"controller.kind = {scene.controller.kind!r}: its make")
    return check_controllers(controllers, f"{where}: controllers")


def run(scene: Scene, progress: Callable[[int, int], None] | None = None,
        env_torque: np.ndarray | None = None,
        controllers: tuple | None = None) -> Trajectory:
    """Simulate the scene's closed loop for ``scene.sim.duration`` seconds.

    Every arm runs the one loop (``simulate_jointed.run_jointed``: the compiled tick for
    every shipped kind); the paper's single-link pair is its n = 1 case
    (``paper_pair.as_mjcf_pair``), its trajectory given back in the single-link pair's
    columns, 1-D (``pair_trajectory``).

    Args:
      scene: a validated scene (``load_scene``).
      progress: called as ``progress(ticks_done, ticks_total)`` now and then.
      env_torque: optional, one value per tick: an environment torque on the
        slave besides the wall's (N·m, positive opposing +x like f_e, eq. (2)),
        applied through ``qfrc_applied``; the ``f_e`` column then holds the
        contact torque plus this one.  For identification experiments.  On arms with
        many joints a row a tick, a column a joint (``run_jointed``'s).
      controllers: optional ``(master, slave)`` objects implementing the
        controller interface (``mj_teleop.controllers.base.Controller``), used
        instead of the scene's ``controller.kind`` (a one-joint law runs on every
        joint, a copy a joint).

    Returns:
      The complete ``Trajectory``, every ``sim.log_every``-th tick.

    Raises:
      DivergenceError: with ``.trajectory`` holding the run up to the bad tick.
    """
    return _one_loop(scene, progress, controllers, env_torque, "run", reference=False)


def reference_run(scene: Scene, controllers: tuple | None = None) -> Trajectory:
    """The same closed loop as ``run``, the plain tick: ``run_jointed``'s five steps
    written to be read (docs/explanation/code-architecture.md), on vectors, never the
    compiled tick, which must give identical arrays (``tests/test_compiled_tick.py``)."""
    return _one_loop(scene, None, controllers, None, "reference_run", reference=True)


def _one_loop(scene: Any, progress: Any, controllers: Any, env_torque: Any, where: str,
              reference: bool) -> Trajectory:
    """``run``'s and ``reference_run``'s one loop, for every arm: arms with many joints
    as they are, the paper's pair as its n = 1 case, its trajectory (and a divergence's)
    in the pair's columns."""
    from mj_teleop.paper_pair import n_joint_case
    from mj_teleop.simulate_jointed import run_jointed

    _arguments(scene, progress, (), where)
    if scene.arms.jointed:
        return run_jointed(scene, progress, controllers, env_torque=env_torque,
                           reference=reference)
    env = _check_env_torque(env_torque, scene.sim.n_steps)
    with n_joint_case(scene) as arms:
        try:
            traj = run_jointed(arms, progress, controllers,
                               env_torque=None if env is None else env[:, None],
                               reference=reference)
        except DivergenceError as exc:
            raise DivergenceError(exc.time, _pair_signal(exc.signal), exc.value,
                                  pair_trajectory(exc.trajectory, scene)) from None
    return pair_trajectory(traj, scene)


def pair_trajectory(traj: Trajectory, scene: Scene) -> Trajectory:
    """A run of the paper's pair's n = 1 case as the single-link pair's trajectory:
    ``COLUMNS`` only, each 1-D (a (ticks, 1) column squeezed), the single-link
    ``scene``'s TOML."""
    cols = {c: np.asarray(traj[c]).reshape(-1) for c in COLUMNS}
    return Trajectory(columns=cols, scene_toml=to_toml(scene), complete=traj.complete,
                      packets=dict(traj.packets))


def pair_names(text: str) -> str:
    """``text`` (a divergence's signal or message) of the n = 1 case with its motors named
    as the single-link pair's (``ctrl of the slave's motors``: ``ctrl of slave_motor``)."""
    for side in ("master", "slave"):
        text = text.replace(f"ctrl of the {side}'s motors", f"ctrl of {side}_motor")
    return text


def _pair_signal(name: str) -> str:
    """A signal of the n = 1 case as the single-link pair names it (``x_s[0]``: x_s)."""
    return pair_names(name).removesuffix("[0]")


def run_or_diverged(scene: Scene, progress: Callable[[int, int], None] | None = None
                    ) -> tuple[Trajectory, DivergenceError | None]:
    """``run``, with a divergence returned instead of raised: ``(trajectory, None)``, or
    the trajectory up to the bad tick and the ``DivergenceError`` (what a sweep's point
    and a comparison's cell record)."""
    try:
        return run(scene, progress=progress), None
    except DivergenceError as exc:
        return exc.trajectory, exc


def warning_tick(message: str, dt: float, k_end: int) -> int:
    """The control tick a MuJoCo warning names ("Time = t": the tick the physics time
    falls in, a physics step's end when sub-stepping), within 0 ... ``k_end``; ``k_end``
    when it names none."""
    match = re.search(r"Time = ([0-9.eE+-]+)", message)
    k = int(math.floor(float(match.group(1)) / dt + 1e-6)) if match else k_end
    return max(0, min(k, k_end))


def channel_columns(links: tuple, ticks: int, every: int, dt: float
                    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The channel's columns at the kept ticks 0, every, ... < ticks, and the packets.

    ``links``: (master→slave, slave→master), as ``make_channel`` returns them.
    delay_<d> = the held packet's age (ticks) x dt, fresh_<d> = ``LinkRecord.fresh``;
    packets: each sent before tick ``ticks``, its send tick and ``packet_fates``.
    """
    cols, packets = {}, {}
    for d, link in zip(DIRECTIONS.values(), links, strict=True):
        rec = link.record(ticks)
        cols[f"delay_{d}"] = rec.age[::every] * dt
        cols[f"fresh_{d}"] = rec.fresh[::every].astype(bool)
        packets[f"packet_send_{d}"] = rec.packet_send.astype(np.int64)
        packets[f"packet_fate_{d}"] = packet_fates(rec)
    return cols, packets


class RunLog:
    """A run's kept rows and how it stops: ``n`` rows so far, every ``every``-th tick of
    ``scene``; a subclass gives ``trajectory(complete, ticks)``.  ``diverged`` and
    ``diverged_warning`` raise ``DivergenceError`` carrying the rows before the tick."""

    scene: Scene
    every: int
    n: int

    def trajectory(self, complete: bool, ticks: int) -> Trajectory:  # pragma: no cover
        """The rows so far as a ``Trajectory``."""
        raise NotImplementedError

    def diverged(self, k: int, bad: tuple[str, float]) -> None:
        """Stop at tick ``k``: keep the logged rows before it."""
        keep = -(-k // self.every)  # rows of ticks < k
        self.n = min(self.n, keep)
        name, value = bad
        raise DivergenceError(k * self.scene.sim.tick, name, value,
                              self.trajectory(complete=False, ticks=k))

    def diverged_warning(self, message: str, k_end: int) -> None:
        """MuJoCo warned (with every signal still in bounds): stop at the tick it names."""
        dt = self.scene.sim.tick
        k = warning_tick(message, dt, k_end)
        self.n = min(self.n, -(-k // self.every))
        raise DivergenceError(k * dt, f"MuJoCo warning: {message.strip()}", math.nan,
                              self.trajectory(complete=False, ticks=k))
