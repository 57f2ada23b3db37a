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

Only steps 1 and 4 touch MuJoCo.  ``reference_run`` is the same loop written
plainly, one statement per step and nothing cached; ``run`` is the fast
path, tested against it for identical arrays (as MuJoCo's rollout is tested
against a Python loop).  The run is deterministic: no randomness but the
scene's seed (multisine phases), no wall clock.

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
from mj_teleop.channel import DIRECTIONS, ConstantLink, make_channel, packet_fates
from mj_teleop.controllers.base import MASTER, SLAVE, check_controllers
from mj_teleop.errors import ArgumentError, DivergenceError, SceneError
from mj_teleop.interrupts import raise_if_pending
from mj_teleop.observer import ForceObserver, ObserverParams
from mj_teleop.operator import hand_commands
from mj_teleop.plant import CTRL_LIMIT, Plant
from mj_teleop.scene import LIMITS, Scene, blocks, to_toml
from mj_teleop.trajectory import BOOL_COLUMNS, CHANNEL_COLUMNS, COLUMNS, Trajectory

__all__ = ["RunLog", "channel_columns", "human_command", "reference_run", "run",
           "run_or_diverged", "warning_tick"]

_LIMIT_OF = {c: LIMITS["x"] for c in ("x_m", "x_s", "x_m_T", "x_s_T", "wall_x")}
_LIMIT_OF.update({c: LIMITS["v"] for c in ("v_m", "v_s", "v_m_T", "v_s_T")})
_LIMIT_OF.update({c: LIMITS["torque"] for c in ("u_m", "u_s", "f_h", "f_h_hat", "f_e",
                                                 "f_e_hat", "f_h_hat_T", "f_e_hat_T")})
_LIMIT_OF.update({"s_m": LIMITS["s"], "s_s": LIMITS["s"]})
# every column but t and the channel's (from the links' records, after the run), in row order
_LOGGED = tuple(c for c in COLUMNS[1:] if c not in CHANNEL_COLUMNS)
_LIMIT_ROW = np.array([_LIMIT_OF.get(c, np.inf) for c in _LOGGED])
_CHUNK = 1000  # ticks between conversions of logged rows to arrays (and progress calls)


def make_observers(params: tuple[ObserverParams, ObserverParams]
                   ) -> tuple[ForceObserver, ForceObserver]:
    """The human- and environment-torque observers (eqs. (5)-(7) and their slave twin)."""
    return ForceObserver.from_params(params[0]), ForceObserver.from_params(params[1])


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


# ---------------------------------------------------------------------------
# The fast path
# ---------------------------------------------------------------------------


def run(scene: Scene, progress: Callable[[int, int], None] | None = None,
        env_torque: np.ndarray | None = None,
        controllers: tuple | None = None) -> Trajectory:
    """Simulate the scene's closed loop for ``scene.sim.duration`` seconds.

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
        instead of the scene's ``controller.kind``.

    Returns:
      The complete ``Trajectory``, every ``sim.log_every``-th tick.

    Raises:
      DivergenceError: with ``.trajectory`` holding the run up to the bad tick.
    """
    # Long: the fast path, inlined: a call in the tick loop costs; reference_run is the
    # plain five steps and gives identical arrays.
    if isinstance(scene, Scene) and scene.arms.jointed:  # arms with many joints (issue 19)
        return _run_jointed(scene, progress, controllers, env_torque, "run")
    con_m, con_s = _arguments(scene, progress, controllers, "run")
    plant = Plant(blocks.plant_params(scene))
    n, dt, every = scene.sim.n_steps, scene.sim.tick, scene.sim.log_every
    ctrl_h_all = human_command(scene, np.arange(n) * dt)
    env_all = _check_env_torque(env_torque, n)
    obs_h, obs_e = make_observers(blocks.observer_params(scene))
    state, step, set_impedance = plant.state, plant.step, plant.set_impedance
    x_m, v_m, x_s, v_s, wall_x = state()
    init_m, init_s = con_m.initial_packet(x_m, v_m), con_s.initial_packet(x_s, v_s)
    link_s, link_m = make_channel(blocks.link_params(scene), init_m, init_s)
    tx_s, tx_m = link_s.transmit, link_m.transmit
    # Two constant delays (the paper's channel) run inline: the links' own FIFOs, a
    # packet pushed at tick k popped at tick k + T, without a method call per tick.
    inline = isinstance(link_s, ConstantLink) and isinstance(link_m, ConstantLink)
    if inline:
        (push_s, pop_s), (push_m, pop_m) = link_s.fifo(), link_m.fifo()
    ix_m, iv_m, if_m = _received_fields(con_m)
    ix_s, iv_s, if_s = _received_fields(con_s)
    send_m, send_s = con_m.send, con_s.send
    command_m, command_s = con_m.command, con_s.command
    update_m, update_s = con_m.update, con_s.update
    update_h, update_e = obs_h.update, obs_e.update
    x_lim, v_lim, c_lim = LIMITS["x"], LIMITS["v"], CTRL_LIMIT
    check_state = every > 1
    gK_m = gB_m = gK_s = gB_s = math.nan  # the K, B now in each motor's bias (nan: none yet)
    log = _Log(scene, n, (link_s, link_m))
    # The channel energy (metrics module docstring): the work done at both ports, summed
    # tick by tick whatever is kept; u_m, u_s hold the previous tick's torques.
    work = 0.0
    u_m = u_s = 0.0
    x_pm, x_ps = x_m, x_s

    with plant.capture_warnings() as warned:
        for k0 in range(0, n, _CHUNK):
            k1 = min(n, k0 + _CHUNK)
            ctrl_h = ctrl_h_all[k0:k1].tolist()
            env = (-env_all[k0:k1]).tolist() if env_all is not None else None
            rows: list[tuple] = []
            append = rows.append
            for k in range(k0, k1):
                # 1. The arms' state (as Python floats: cheaper arithmetic than numpy
                # scalars): read before the first tick, then what the last step read.
                work += u_m * (x_m - x_pm) + u_s * (x_s - x_ps)
                x_pm, x_ps = x_m, x_s
                # Every row is checked at the chunk's end, to the tick; rows not kept
                # (log_every > 1) are checked here, by their state.
                if check_state and not (-x_lim < x_m < x_lim and -x_lim < x_s < x_lim
                                        and -v_lim < v_m < v_lim and -v_lim < v_s < v_lim):
                    log.extend(rows, k0)
                    log.diverged(k, _first_bad_state(x_m, x_s, v_m, v_s))
                fh_hat, fe_hat = obs_h.f_hat, obs_e.f_hat
                s_m, s_s = con_m.s, con_s.s
                # 2. The channel (section 2.2): what each side sends, what has arrived.
                if inline:
                    push_s(send_m(x_m, v_m, fh_hat))
                    push_m(send_s(x_s, v_s, fe_hat))
                    rm, rs = pop_s(), pop_m()  # what the slave, the master hold now
                else:
                    rm = tx_s(send_m(x_m, v_m, fh_hat))
                    rs = tx_m(send_s(x_s, v_s, fe_hat))
                # 3. The impedance commands, e.g. eqs. (22), (26).
                K_m, B_m, xr_m, vr_m, ff_m = command_m(x_m, v_m, rs, fh_hat)
                K_s, B_s, xr_s, vr_s, ff_s = command_s(x_s, v_s, rm, fe_hat)
                if K_m != gK_m or B_m != gB_m:  # re-set the bias only when the gains change
                    gK_m, gB_m = K_m, B_m
                    set_impedance(MASTER, K_m, B_m)
                if K_s != gK_s or B_s != gB_s:
                    gK_s, gB_s = K_s, B_s
                    set_impedance(SLAVE, K_s, B_s)
                c_m = K_m * xr_m + B_m * vr_m + ff_m
                c_s = K_s * xr_s + B_s * vr_s + ff_s
                c_h = ctrl_h[k - k0]
                if not (-c_lim < c_m < c_lim and -c_lim < c_s < c_lim):
                    log.extend(rows, k0)
                    name, value = ("ctrl of master_motor", c_m) if not -c_lim < c_m < c_lim \
                        else ("ctrl of slave_motor", c_s)
                    log.diverged(k, (name, value))
                # 4. Physics: sim.substeps steps, the command held; 5. what was applied over
                # them (their means), and the observers and controllers advance.
                if env is None:
                    u_m, u_s, f_h, f_c, x_m1, v_m1, x_s1, v_s1, wall_x1 = step(
                        c_m, c_s, c_h, None, v_m, v_s)
                else:
                    u_m, u_s, f_h, f_c, x_m1, v_m1, x_s1, v_s1, wall_x1 = step(
                        c_m, c_s, c_h, env[k - k0], v_m, v_s)
                f_e = f_c if env is None else f_c - env[k - k0]
                update_h(v_m, v_m1, u_m)
                update_e(v_s, v_s1, u_s)
                update_m(v_m1, u_m, fh_hat)
                update_s(v_s1, u_s, fe_hat)
                if k % every == 0:
                    append((x_m, x_s, v_m, v_s, rm[ix_m], rs[ix_s], rm[iv_m], rs[iv_s], u_m,
                            u_s, f_h, fh_hat, f_e, fe_hat, rm[if_m], rs[if_s], s_m, s_s, wall_x,
                            f_c != 0.0, -work))
                x_m, v_m, x_s, v_s, wall_x = x_m1, v_m1, x_s1, v_s1, wall_x1
            log.extend(rows, k0)
            if warned:
                log.diverged_warning(warned[0], k1)
            raise_if_pending()  # a signal a callback swallowed still stops the run
            if progress is not None:
                progress(k1, n)
    return log.trajectory(complete=True, ticks=n)


def _run_jointed(scene: Scene, progress: Any, controllers: Any, env_torque: Any,
                 where: str) -> Trajectory:
    """A scene of arms with many joints: ``simulate_jointed``'s loop, its arguments
    checked here first."""
    from mj_teleop.simulate_jointed import run_jointed

    _arguments(scene, progress, (), where)
    return run_jointed(scene, progress, controllers, env_torque=env_torque)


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


def _received_fields(controller) -> tuple[int, int, int]:
    """Where x, v, f_hat sit in the packets this controller sends (logged as x_m_T, ...)."""
    fields = getattr(controller.Packet, "_fields", ())
    try:
        return fields.index("x"), fields.index("v"), fields.index("f_hat")
    except ValueError:
        raise TypeError(f"{type(controller).__name__}.Packet has fields {fields}; the run "
                        "logs the received x, v and f_hat, so its packets need them") from None


def _first_bad_state(x_m: float, x_s: float, v_m: float, v_s: float) -> tuple[str, float]:
    for name, value, lim in (("x_m", x_m, LIMITS["x"]), ("x_s", x_s, LIMITS["x"]),
                             ("v_m", v_m, LIMITS["v"]), ("v_s", v_s, LIMITS["v"])):
        if not -lim < value < lim:
            return name, value
    raise AssertionError("no bad state")  # pragma: no cover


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


class _Log(RunLog):
    """The run's columns, preallocated; rows arrive a chunk at a time and are checked."""

    def __init__(self, scene: Scene, n: int, links: tuple):
        self.scene = scene
        self.links = links
        self.every = scene.sim.log_every
        self.data = np.empty((len(_LOGGED), scene.sim.n_logged))
        self.n = 0  # logged rows so far

    def extend(self, rows: list[tuple], k0: int) -> None:
        """Store a chunk's rows; raise ``DivergenceError`` at the first bad value in them."""
        if not rows:
            return
        chunk = np.array(rows, dtype=float).T
        bad = ~np.isfinite(chunk) | (np.abs(chunk) > _LIMIT_ROW[:, None])
        if bad.any():
            i = int(np.flatnonzero(bad.any(axis=0))[0])
            j = int(np.flatnonzero(bad[:, i])[0])
            self.data[:, self.n:self.n + i] = chunk[:, :i]
            self.n += i
            self.diverged(self._tick(self.n), (_LOGGED[j], float(chunk[j, i])))
        self.data[:, self.n:self.n + chunk.shape[1]] = chunk
        self.n += chunk.shape[1]
        rows.clear()

    def _tick(self, row: int) -> int:
        return row * self.every

    def trajectory(self, complete: bool, ticks: int) -> Trajectory:
        """The rows so far; ``ticks``: the ticks run (the channel's record covers them)."""
        n, dt = self.n, self.scene.sim.tick
        cols = {"t": (np.arange(n) * self.every) * dt}  # t_k = k tick, tick k
        for j, name in enumerate(_LOGGED):
            cols[name] = self.data[j, :n]
        cols["contact"] = cols["contact"].astype(bool)
        chan, packets = channel_columns(self.links, ticks, self.every, dt)
        cols.update({c: v[:n] for c, v in chan.items()})
        cols = {c: cols[c] for c in COLUMNS}
        return Trajectory(columns=cols, scene_toml=to_toml(self.scene), complete=complete,
                          packets=packets)


# ---------------------------------------------------------------------------
# The plain reference loop
# ---------------------------------------------------------------------------


def reference_run(scene: Scene, controllers: tuple | None = None) -> Trajectory:
    """The same closed loop as ``run``, written to be read: the tick's five steps
    (docs/explanation/code-architecture.md), plainly.

    No chunking, no cached lookups, no inline channel, no divergence checks: each step one
    statement, MuJoCo's half of it the plant's (``state``, ``set_impedance`` at every
    tick, ``step``), as in ``run``, which must give identical arrays (test_simulate.py).
    """
    # Long: the five steps written out, one statement each, to be read beside run's.
    if isinstance(scene, Scene) and scene.arms.jointed:  # its one loop is plain already
        return _run_jointed(scene, None, controllers, None, "reference_run")
    master, slave = _arguments(scene, None, controllers, "reference_run")
    plant = Plant(blocks.plant_params(scene))
    n, dt = scene.sim.n_steps, scene.sim.tick
    human = human_command(scene, np.arange(n) * dt)
    observer_h, observer_e = make_observers(blocks.observer_params(scene))
    x_m, v_m, x_s, v_s, _ = plant.state()
    to_slave, to_master = make_channel(blocks.link_params(scene),
                                       master.initial_packet(x_m, v_m),
                                       slave.initial_packet(x_s, v_s))
    rows = []
    work = 0.0  # the work done at both ports so far (the channel energy is its negative)
    for k in range(n):
        # 1. Read the arms.
        x_m, v_m, x_s, v_s, wall_x = plant.state()
        if rows:  # the torques of the tick before, over the motion since
            before = rows[-1]
            work += before["u_m"] * (x_m - before["x_m"]) + before["u_s"] * (x_s - before["x_s"])
        f_h_hat, f_e_hat = observer_h.f_hat, observer_e.f_hat
        s_m, s_s = master.s, slave.s
        # 2. Send; receive what has arrived.
        at_slave = master.Packet._make(to_slave.transmit(master.send(x_m, v_m, f_h_hat)))
        at_master = slave.Packet._make(to_master.transmit(slave.send(x_s, v_s, f_e_hat)))
        # 3. Impedance commands: K, B in the bias (implicit), the rest in ctrl.
        ctrl = []
        for side, flag, x, v, received, f_hat in (
                (master, MASTER, x_m, v_m, at_master, f_h_hat),
                (slave, SLAVE, x_s, v_s, at_slave, f_e_hat)):
            K, B, x_ref, v_ref, tau_ff = side.command(x, v, received, f_hat)
            plant.set_impedance(flag, K, B)
            ctrl.append(K * x_ref + B * v_ref + tau_ff)
        # 4. The human's hand, then physics: sim.substeps steps, the command held; 5. the
        # torques applied over the tick (their means), the velocities at its end.
        u_m, u_s, f_h, f_e, _, v_m1, _, v_s1, _ = plant.step(ctrl[0], ctrl[1], human[k])
        observer_h.update(v_m, v_m1, u_m)
        observer_e.update(v_s, v_s1, u_s)
        master.update(v_m1, u_m, f_h_hat)
        slave.update(v_s1, u_s, f_e_hat)
        rows.append({"x_m": x_m, "x_s": x_s, "v_m": v_m, "v_s": v_s,
                     "x_m_T": at_slave.x, "x_s_T": at_master.x,
                     "v_m_T": at_slave.v, "v_s_T": at_master.v,
                     "u_m": u_m, "u_s": u_s, "f_h": f_h, "f_h_hat": f_h_hat,
                     "f_e": f_e, "f_e_hat": f_e_hat,
                     "f_h_hat_T": at_slave.f_hat, "f_e_hat_T": at_master.f_hat,
                     "s_m": s_m, "s_s": s_s, "wall_x": wall_x,
                     "contact": f_e != 0.0, "channel_energy": -work})
        # What the channel did at this tick: the age of each held sample, whether it is new.
        for d, link in zip(DIRECTIONS.values(), (to_slave, to_master), strict=True):
            rows[-1].update({f"delay_{d}": link.age * dt, f"fresh_{d}": link.fresh})
    columns = {"t": np.arange(n) * dt}
    for name in COLUMNS[1:]:
        columns[name] = np.array([row[name] for row in rows],
                                 dtype=bool if name in BOOL_COLUMNS else float)
    packets = {}
    for d, link in zip(DIRECTIONS.values(), (to_slave, to_master), strict=True):
        rec = link.record()
        packets[f"packet_send_{d}"] = rec.packet_send.astype(np.int64)
        packets[f"packet_fate_{d}"] = packet_fates(rec)
    return Trajectory(columns=columns, scene_toml=to_toml(scene), complete=True,
                      packets=packets)
