"""One side of the loop in real time against a peer (issue 20): ``mj-teleop serve``.

``run_side(scene, side, link)`` simulates one side of Fig. 1, its arm in MuJoCo with
its observer and its law exactly as the one loop's plain tick
(``simulate_jointed.run_jointed``) runs them, for every arm (the paper's pair as its
n = 1 case), while the
other side's packets come through ``link`` instead of the modelled channel: a
``PeerLink`` (the UDP bridge, ``mj_teleop.bridge.Peer``, paced by the monotonic clock
at the control tick) or a ``ReplayLink`` (the packets a real run held, tick by tick,
for the offline replay that a served run must equal).  A tick:

1. the arm's state from MuJoCo; this side's packet (x, v, f̂) goes to the peer;
2. the link delivers the newest packet the peer has sent that has arrived (the
   initial one, the other arm at rest where the scene starts, before the first);
   with ``modelled`` the scene's own channel model is put in front of it;
3. this side's law commands its motor toward what it holds; silent for more than
   ``timeout`` s, the side holds safe: no stiffness, the damping kept, toward the
   stale target (``hold`` column);
4. the operator (the master side: ``[human]``'s profile) and MuJoCo step;
5. the observer and the law advance; the tick is kept; then the loop sleeps to the
   next tick's deadline, counting a miss (never absorbing it).

The trajectory has the usual columns.  This side's are its own; the other side's
are what this side knows of it: its x, v, f̂ as held (so ``x_m`` = ``x_m_T`` on the
slave side), its u, f and s unknown here (0).  Per tick it adds the held packet's
``held_seq``, how long it has been held (``held_age``, s), ``hold``, the loop's time
(``loop_time``, s: from the tick's start to its sleep) and the deadline's slack
(``slack``, s).  Per packet, the arrivals (sequence, the peer's send time, the local
arrival, the echo of this side's packet: the clock offset's round trips,
``bridge.telemetry``).

Every field is an array a joint (one entry on the paper's pair, whose side is given
back in the pair's 1-D columns).

Pure numpy and the loop's blocks; the socket is ``bridge``'s.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.channel import make_link
from mj_teleop.controllers.base import MASTER, SLAVE
from mj_teleop.errors import ArgumentError, Interrupted
from mj_teleop.interrupts import raise_if_pending
from mj_teleop.plant import CTRL_LIMIT
from mj_teleop.scene import LIMITS, Scene, blocks, to_toml
from mj_teleop.trajectory import BOOL_COLUMNS, COLUMNS, Trajectory

__all__ = ["SIDES", "TELEMETRY", "TIMEOUT", "PeerLink", "ReplayLink", "SideRun", "check_side",
           "check_timeout", "load_ticks", "replay", "run_side", "served_joints", "wait_for_peer"]

SIDES = ("master", "slave")
#: Silence (s) after which a side holds safe (module docstring, step 3).
TIMEOUT = 0.25
#: The per-tick columns ``SideRun.ticks`` holds: the held packet's seq (-1: the initial
#: one) and values, how long it has been held (s), whether it is newer than the tick
#: before's, the safe hold, the loop's own time and the deadline's slack (s).
TICK_COLUMNS = ("held_seq", "held_x", "held_v", "held_f_hat", "held_age", "fresh", "hold",
                "loop_time", "slack")


class PeerLink:
    """The UDP bridge as a link: ``exchange(packet)`` sends this side's packet and
    returns the newest of the peer's that has arrived (``bridge.Peer``'s ``latest``),
    its seq and how long it has been held; ``telemetry`` (``bridge.Telemetry`` of the
    direction received) records every arrival and tick."""

    def __init__(self, peer: Any, direction: str, offset: float | None = None):
        from mj_teleop.bridge import Telemetry

        self.peer = peer
        self.telemetry = Telemetry(direction, offset=offset)

    def exchange(self, packet: tuple) -> tuple[tuple | None, int, float]:
        """Send ``packet`` (x, v, f̂); return ``(state or None, seq, held for s)``."""
        peer = self.peer
        peer.send(*packet)
        self.telemetry.add(peer.poll().arrivals)
        got = peer.latest()
        self.telemetry.tick(peer.clock(), got)
        if got is None:
            return None, -1, math.inf
        return tuple(got.packet.state), got.packet.seq, got.age


class ReplayLink:
    """A real run's held packets replayed: tick k gets ``states[k]`` with ``seqs[k]``
    (-1: none yet) held for ``ages[k]`` s; what this side sends is kept in ``sent``."""

    def __init__(self, states: list[tuple | None], seqs: np.ndarray, ages: np.ndarray):
        self.states, self.seqs, self.ages = states, seqs, ages
        self.sent: list[tuple] = []
        self.telemetry = None
        self._k = 0

    def exchange(self, packet: tuple) -> tuple[tuple | None, int, float]:
        """The next tick's held packet (``PeerLink.exchange``'s answer)."""
        self.sent.append(packet)
        k = self._k
        self._k += 1
        return self.states[k], int(self.seqs[k]), float(self.ages[k])


@dataclass(frozen=True)
class SideRun:
    """A served side: the ``trajectory``, the per-tick telemetry ``ticks`` (arrays of
    ``TICK_COLUMNS``), the reason the run ended before its duration (``stopped``: "" when
    it ran it all; a signal, or ``diverged`` with the value out of its bound) and the
    link's telemetry (the arrivals)."""

    trajectory: Trajectory
    ticks: dict[str, np.ndarray]
    side: str
    stopped: str = ""
    #: The link's ``bridge.Telemetry`` (None for a replay).
    telemetry: Any = field(default=None, repr=False)


def check_timeout(timeout: float, name: str = "timeout") -> None:
    """``ArgumentError`` naming ``name`` unless ``timeout`` (the silence, s, before a side
    holds safe) is a finite number > 0: 0 would hold the side safe at every tick
    between packets, infinity never (the safe hold turned off)."""
    if not (isinstance(timeout, int | float) and math.isfinite(timeout) and timeout > 0):
        raise ArgumentError(f"{name} = {timeout!r}: must be a finite number of seconds > 0 "
                            f"(the silence before the side holds safe; default {TIMEOUT:g})")


def check_side(scene: Scene, side: str, timeout: float = TIMEOUT,
               timeout_name: str = "serve: timeout") -> None:
    """Everything ``run_side`` refuses in its arguments, checked before anything runs:
    an unknown side, a timeout ``check_timeout`` refuses, or ``arms.computed_torque``
    (served sides run the bias compensation only, for now).  ``ArgumentError``."""
    if side not in SIDES:
        raise ArgumentError(f"serve: side = {side!r}: must be one of {', '.join(SIDES)}")
    check_timeout(timeout, timeout_name)
    if scene.arms.computed_torque:
        raise ArgumentError(f"serve: {scene.path or scene.name}: arms.computed_torque = true "
                            "is not served yet (a served side runs the bias compensation "
                            "only): set arms.computed_torque = false, or run the scene "
                            "with `mj-teleop run`")


def served_joints(scene: Scene) -> int:
    """The joint count a packet of ``scene``'s side holds (1 for the single-link pair);
    ``ArgumentError`` naming the scene when it is more than the datagram's header holds
    (``bridge.MAX_JOINTS``, its one-byte joint count)."""
    if not scene.arms.jointed:
        return 1
    from mj_teleop.bridge.packet import MAX_JOINTS

    # in task space (arms.coupling = "task") a packet holds the tool point's axes
    n = len(scene.arms.task_axes) if scene.arms.task else blocks.arm_model(scene).n
    if n > MAX_JOINTS:
        raise ArgumentError(f"serve: {scene.path or scene.name}: arms.model = "
                            f"{scene.arms.model!r} pairs {n} joints; a served packet holds at "
                            f"most {MAX_JOINTS} (the datagram's joint count is one byte): "
                            "pair fewer joints (arms.master_joints, arms.slave_joints), or "
                            "run the scene with `mj-teleop run`")
    return n


def run_side(scene: Scene, side: str, link: Any, *, realtime: bool = True,
             clock: Callable[[], float] = time.monotonic, timeout: float = TIMEOUT,
             modelled: bool = False, duration: float | None = None) -> SideRun:
    """Run ``side`` ("master" or "slave") of ``scene`` against ``link`` (module
    docstring) for ``duration`` s (default ``sim.duration``); ``realtime``: pace each
    tick to the clock (False: as fast as it goes, for a replay).  SIGINT and SIGTERM end
    it at the tick they arrive, the run so far kept (``stopped`` says which).

    Every arm runs ``run_jointed``'s tick for the side (its ``ArmPlant``, momentum
    observer and law over arrays), a packet holding every joint; the paper's pair as its
    n = 1 case (``paper_pair.as_mjcf_pair``), given back in the pair's columns.

    Raises:
      ArgumentError: what ``check_side`` refuses.
    """
    check_side(scene, side, timeout)
    from mj_teleop.paper_pair import n_joint_case

    with n_joint_case(scene) as arms:  # the paper's pair: its n = 1 case
        served = _run_side_jointed(arms, side, link, realtime=realtime, clock=clock,
                                   timeout=timeout, modelled=modelled, duration=duration)
    return served if scene.arms.jointed else _pair_side(served, scene)


def _pair_side(served: SideRun, scene: Scene) -> SideRun:
    """A served side of the paper's pair's n = 1 case as the pair's: its trajectory in
    the pair's 1-D columns (``simulate.pair_trajectory``), its held values 1-D, the
    motor named as the pair's (``simulate.pair_names``)."""
    from mj_teleop.simulate import pair_names, pair_trajectory

    return SideRun(trajectory=pair_trajectory(served.trajectory, scene),
                   ticks={k: v.reshape(len(v)) for k, v in served.ticks.items()},
                   side=served.side, stopped=pair_names(served.stopped),
                   telemetry=served.telemetry)


class _Inbox:
    """One side's packets, for both loops: it sends through ``link`` and holds the
    newest packet the peer sent (a sequence number not seen before), between packets
    too; what the law receives is that packet, through the scene's own channel for the
    incoming direction first when ``modelled``; and how long the peer has been silent.
    ``initial``: the peer's initial packet, held until its first arrives."""

    def __init__(self, scene: Scene, master_side: bool, link: Any, initial: tuple,
                 modelled: bool, packet: Any):
        self.link, self.packet = link, packet
        self.held, self.held_seq = initial, -1
        self.channel = None
        if modelled:  # the scene's own channel for the incoming direction, before the socket
            self.channel = make_link(blocks.link_params(scene)[1 if master_side else 0],
                                     initial)

    def exchange(self, sent: tuple, k: int, dt: float) -> tuple[Any, bool, float]:
        """Send ``sent`` at tick ``k``; return (the packet the law receives, whether a
        new one arrived, the peer's silence in s: since its last packet, or since the
        start when none came)."""
        got, seq, age = self.link.exchange(tuple(sent))
        fresh = got is not None and seq != self.held_seq
        if fresh:
            self.held, self.held_seq = got, seq
        held = self.held
        received = self.packet._make(self.channel.transmit(held) if self.channel is not None
                                     else held)
        return received, fresh, age if got is not None else (k + 1) * dt


class _Diverged(Exception):
    """This side's simulation left its bounds: the run stops there (``_check``)."""


def _check(t: float, *values: tuple[str, Any, float]) -> None:
    """Stop the run (``_Diverged``) at the first of ``values`` ((name, value, bound): a
    float or an array) that is not finite or not within its bound, as ``run`` would;
    the rows before the tick are kept and nothing non-finite goes out to the peer."""
    for name, value, bound in values:
        if isinstance(value, float):
            if -bound < value < bound:  # NaN fails it too
                continue
        elif np.all(np.abs(np.asarray(value, dtype=float)) < bound):
            continue
        shown = np.asarray(value, dtype=float)  # one entry (the pair's joint): a number
        shown = shown.item() if shown.size == 1 else shown.tolist()
        raise _Diverged(f"at t = {t:.6g} s: {name} = {shown!r} "
                        f"(non-finite or beyond {bound:g})")


def _held_bounds(theirs: tuple[str, str]) -> tuple[tuple[str, float], ...]:
    """The names and bounds of the held packet's x, v, f̂: ``run``'s columns of what a
    side received (``x_m_T``, ``v_m_T``, ``f_h_hat_T`` on the slave side) and their
    ``LIMITS``, which ``run`` stops on too."""
    them, f_them = theirs
    return ((f"x{them}_T", LIMITS["x"]), (f"v{them}_T", LIMITS["v"]),
            (f"f_{f_them}_hat_T", LIMITS["torque"]))


def _check_held(t: float, bounds: tuple[tuple[str, float], ...], received: Any) -> None:
    """Stop the run at a held packet beyond ``run``'s bounds (``_held_bounds``): a peer's
    well-formed packet can hold x = 1e12, whose command MuJoCo would zero."""
    (nx, bx), (nv, bv), (nf, bf) = bounds
    _check(t, (nx, received.x, bx), (nv, received.v, bv), (nf, received.f_hat, bf))


def _warned(t: float, warned: list[str]) -> None:
    """MuJoCo warned in this tick's step (a bad state or control it would have reset):
    stop there, as ``run`` does."""
    raise _Diverged(f"at t = {t:.6g} s: MuJoCo warning: {warned[0].strip()}")


class _Ticks:
    """What both loops keep a tick and how they end: the telemetry ``TICK_COLUMNS`` (the
    held values (n,) per tick with ``joints``), the pacing to each deadline, no garbage
    collection while they run (a full pass over a long run's objects stalls a loop for
    tens of ms: a burst of missed deadlines), and the signal that stopped them."""

    def __init__(self, n: int, joints: int | None, dt: float, clock: Callable[[], float],
                 realtime: bool):
        held = (n, joints) if joints else n
        self.cols = {name: (np.zeros(held) if name in ("held_x", "held_v", "held_f_hat")
                            else np.zeros(n, dtype=bool if name in ("fresh", "hold")
                                          else float))
                     for name in TICK_COLUMNS}
        self.dt, self.clock, self.realtime = dt, clock, realtime
        self.done, self.stopped = 0, ""
        self._collecting = gc.isenabled()
        gc.collect()
        gc.disable()
        self.t_start = clock()

    def end(self, k: int, t_tick: float, held_seq: int, silent: float, held: tuple,
            fresh: bool, hold: bool) -> None:
        """Tick ``k`` is done (it began at ``t_tick``): keep its telemetry, then sleep to
        its deadline (when real time); a pending signal raises here."""
        c = self.cols
        c["held_seq"][k], c["held_age"][k] = held_seq, min(silent, 1e9)
        c["held_x"][k], c["held_v"][k], c["held_f_hat"][k] = held[:3]
        c["fresh"][k], c["hold"][k] = fresh, hold
        self.done = k + 1
        raise_if_pending()
        t_end = self.clock()
        c["loop_time"][k] = t_end - t_tick
        deadline = self.t_start + (k + 1) * self.dt
        c["slack"][k] = deadline - t_end
        if self.realtime:
            _sleep_until(deadline, self.clock)

    @contextlib.contextmanager
    def running(self) -> Iterator[None]:
        """Around the loop: SIGINT/SIGTERM end it (``stopped`` says which), and the
        garbage collector is on again after."""
        try:
            yield
        except _Diverged as exc:
            self.stopped = f"diverged: {exc}"
        except KeyboardInterrupt:
            self.stopped = "SIGINT"
        except Interrupted as exc:
            self.stopped = f"signal {exc.signum}"
        finally:
            if self._collecting:
                gc.enable()

    def result(self, scene: Scene, cols: dict[str, np.ndarray], side: str,
               link: Any) -> SideRun:
        """The run so far as a ``SideRun``: its kept ticks, complete unless stopped."""
        k = self.done
        cols["t"] = np.arange(len(cols["t"])) * self.dt
        traj = Trajectory(columns={name: col[:k] for name, col in cols.items()},
                          scene_toml=to_toml(scene), complete=not self.stopped)
        return SideRun(trajectory=traj, ticks={name: v[:k] for name, v in self.cols.items()},
                       side=side, stopped=self.stopped, telemetry=link.telemetry)


def _peer_task_row(cols: dict, k: int, received: Any, master_side: bool, kappa: float
                   ) -> None:
    """Tick ``k``'s task columns (``trajectory.TASK_COLUMNS``) of the peer of a side served
    in task space, as its packet says (on the slave, the master's tool in the slave's
    coordinates ``y_m`` and its estimate times the force scale ``kappa``; on the master,
    the slave's tool); what no packet holds is 0 (this side's own:
    ``simulate_jointed.log_task_side``)."""
    if master_side:
        cols["p_s"][k], cols["pd_s"][k], cols["F_e_hat"][k] = (received.x, received.v,
                                                               received.f_hat)
    else:
        cols["y_m"][k] = received.x
        cols["F_h_hat"][k] = kappa * received.f_hat


def _row_setter(cols: dict, mine: tuple, theirs: tuple, task: bool = False
                ) -> Callable[..., None]:
    """``row(k, ...)``: tick ``k``'s row into ``cols``: this side's own columns, the other
    side's as known here (its x, v, f̂ as held; what the peer holds of this side is
    unknown here: what was sent); in task space (``task``) the packets hold the tool
    points, so the other side's joints are unknown here (0)."""
    me, f_me = mine
    them, f_them = theirs
    x_me, v_me, u_me = cols[f"x{me}"], cols[f"v{me}"], cols[f"u{me}"]
    f_ext, fh_me, s_me = cols[f"f_{f_me}"], cols[f"f_{f_me}_hat"], cols[f"s{me}"]
    x_them, xT_them = cols[f"x{them}"], cols[f"x{them}_T"]
    v_them, vT_them = cols[f"v{them}"], cols[f"v{them}_T"]
    fh_them, fhT_them = cols[f"f_{f_them}_hat"], cols[f"f_{f_them}_hat_T"]
    xT_me, vT_me, fhT_me = cols[f"x{me}_T"], cols[f"v{me}_T"], cols[f"f_{f_me}_hat_T"]
    wall, energy, contact, f_e = (cols["wall_x"], cols["channel_energy"], cols["contact"],
                                  cols["f_e"])

    def row(k: int, x: float, v: float, u: float, f: float, f_hat: float, s_now: float,
            received: Any, wall_x: float, work: float, sent: Any) -> None:
        x_me[k], v_me[k], u_me[k], f_ext[k], fh_me[k], s_me[k] = x, v, u, f, f_hat, s_now
        xT_them[k], vT_them[k], fhT_them[k] = received.x, received.v, received.f_hat
        if not task:
            x_them[k], v_them[k], fh_them[k] = received.x, received.v, received.f_hat
        xT_me[k], vT_me[k], fhT_me[k] = sent.x, sent.v, sent.f_hat
        wall[k], energy[k] = wall_x, work
        if not jointed:  # (a jointed loop sets it from the row of f_e)
            contact[k] = f_e[k] != 0.0

    jointed = f_e.ndim == 2
    return row


def _sleep_until(deadline: float, clock: Callable[[], float]) -> None:
    """Sleep to ``deadline`` on ``clock``: the OS's sleep to 0.2 ms before, then a spin
    (a sleep wakes 0.05-0.1 ms late on Linux)."""
    left = deadline - clock()
    if left > 2e-4:
        time.sleep(left - 2e-4)
    while clock() < deadline:
        pass


def wait_for_peer(peer: Any, seconds: float, clock: Callable[[], float] = time.monotonic,
                  ) -> bool:
    """Poll ``peer`` (a ``bridge.Peer``) until its first good packet, at most ``seconds``;
    whether one came.  What it read stays the Peer's (its stats, its newest packet)."""
    end = clock() + seconds
    while True:
        peer.poll()
        if peer.latest() is not None:
            return True
        if clock() >= end:
            return False
        time.sleep(0.001)


def replay(scene: Scene, side: str, ticks: dict[str, np.ndarray], *,
           timeout: float = TIMEOUT) -> SideRun:
    """A served side again, offline: ``run_side`` fed, tick by tick, the packets the
    served run held (``SideRun.ticks``' ``held_*``, or telemetry.npz's ``tick_held_*``:
    ``load_ticks``)
    and how long it had held them, as fast as it goes.  It gives the served run's
    trajectory bit for bit: the real time and the socket change nothing but which packet
    a tick holds (``tests/test_serve.py``).

    Raises:
      ArgumentError: ``ticks`` is not what a served run keeps (``_check_ticks``): a
        ``held_*`` array missing, not numeric, not finite, of another shape than
        (ticks,) (the single-link pair) or (ticks, n) (the scene's n joints), or
        the arrays of different lengths; nothing is replayed.
    """
    _check_ticks(scene, ticks)
    seqs = np.asarray(ticks["held_seq"]).astype(np.int64)
    if np.ndim(ticks["held_x"]) == 2:  # arms with many joints: arrays a joint
        states = [None if q < 0 else (np.array(x), np.array(v), np.array(f))
                  for q, x, v, f in zip(seqs, ticks["held_x"], ticks["held_v"],
                                        ticks["held_f_hat"], strict=True)]
    else:
        states = [None if q < 0 else (float(x), float(v), float(f))
                  for q, x, v, f in zip(seqs, ticks["held_x"], ticks["held_v"],
                                        ticks["held_f_hat"], strict=True)]
    link = ReplayLink(states, seqs, np.asarray(ticks["held_age"], dtype=float))
    return run_side(scene, side, link, realtime=False, timeout=timeout,
                    duration=len(seqs) * scene.sim.tick)


#: What ``replay`` reads of a served run's ticks.
_REPLAYED = ("held_seq", "held_x", "held_v", "held_f_hat", "held_age")
#: The telemetry file of a served run folder (per tick, ``tick_<TICK_COLUMNS>``, and per
#: packet; ``timeout``, the safe hold's): ``mj-teleop serve`` writes it.
TELEMETRY = "telemetry.npz"


def load_ticks(run_dir: str | Path, scene: Scene | None = None
               ) -> tuple[dict[str, np.ndarray], float]:
    """A served run folder's ticks and timeout, for ``replay``: ``TELEMETRY``'s
    ``tick_*`` arrays (without the prefix) checked as ``replay`` checks them
    (``_check_ticks``) against ``scene`` (default: the folder's scene.toml), and its
    ``timeout`` (s, > 0).

    Raises:
      RunFolderError: naming the file and the array: missing, truncated, not an .npz
        (``trajectory.open_npz``), or an array ``replay`` cannot replay.
    """
    from mj_teleop.errors import RunFolderError, SceneError
    from mj_teleop.scene import load_scene
    from mj_teleop.trajectory import open_npz

    path = Path(run_dir) / TELEMETRY
    if scene is None:
        try:
            scene = load_scene(Path(run_dir) / "scene.toml")
        except SceneError as exc:
            raise RunFolderError(f"{run_dir}: its scene.toml does not load: {exc}") from None
    with open_npz(path, "telemetry") as z:
        ticks = {k[len("tick_"):]: z[k] for k in z.files if k.startswith("tick_")}
        timeout = z["timeout"] if "timeout" in z.files else None
    _check_ticks(scene, ticks, str(path), lambda k: f"{path}: tick_{k}", RunFolderError)
    if timeout is None or timeout.shape != () or not np.issubdtype(timeout.dtype, np.floating) \
            or not 0 < float(timeout) < math.inf:
        shown = "none" if timeout is None else f"{timeout.tolist()!r} (dtype {timeout.dtype})"
        raise RunFolderError(f"{path}: timeout = {shown}; expected the safe hold's timeout, "
                             "one number of seconds > 0")
    return ticks, float(timeout)


def _check_ticks(scene: Scene, ticks: Any, where: str = "serve.replay: ticks",
                 name: Callable[[str], str] | None = None,
                 error: type[Exception] = ArgumentError) -> None:
    """Refuse (``error``, naming ``where`` and each array by ``name``, default
    ``where[key]``) ticks ``replay`` cannot replay on ``scene``: each of ``_REPLAYED``
    present, numeric and finite; ``held_seq`` and ``held_age`` (ticks,), ``held_seq``
    whole numbers from -1 (none yet), ``held_age`` >= 0; the held values (ticks,) for the
    single-link pair, (ticks, n) for the scene's n joints; at least one tick."""
    from collections.abc import Mapping

    if name is None:
        def name(k: str) -> str:
            return f"{where}[{k!r}]"
    if not isinstance(ticks, Mapping):
        raise error(f"{where} = {type(ticks).__name__}: expected a mapping of the "
                    f"served run's arrays ({', '.join(_REPLAYED)}: SideRun.ticks, or "
                    f"{TELEMETRY}'s tick_* without the prefix, load_ticks)")
    missing = [k for k in _REPLAYED if k not in ticks]
    if missing:
        raise error(f"{', '.join(map(name, missing))}: missing; expected all of "
                    f"{', '.join(_REPLAYED)} (SideRun.ticks, or {TELEMETRY}'s tick_* without "
                    "the prefix, load_ticks)")
    arrays = {k: np.asarray(ticks[k]) for k in _REPLAYED}
    n = arrays["held_seq"].shape[0] if arrays["held_seq"].ndim else 0
    if scene.arms.jointed:
        joints = served_joints(scene)
        wide, what = (n, joints), (f"one a task axis of the scene's {joints}"
                                   if scene.arms.task else
                                   f"one a joint of the scene's {joints} joints")
    else:
        wide, what = (n,), "the scene's single-link pair"
    for k, a in arrays.items():
        held = k in ("held_x", "held_v", "held_f_hat")
        want, rule = (wide, what) if held else ((n,), "one a tick")
        numeric = np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)
        if not numeric or a.shape != want:
            ticks_of = "" if k == "held_seq" else f"; held_seq has {n} ticks"
            raise error(f"{name(k)} has dtype {a.dtype} and shape {a.shape}; expected "
                        f"numbers of shape {want} ({rule}{ticks_of})")
        if not np.all(np.isfinite(a)):
            i = int(np.flatnonzero(~np.isfinite(a).reshape(n, -1).all(axis=1))[0])
            raise error(f"{name(k)} is not finite at tick {i} ({a[i].tolist()!r}); a served "
                        "run keeps finite values")
    if not n:
        raise error(f"{name('held_seq')}: no ticks; expected the served run's, at least one")
    seq, age = arrays["held_seq"], arrays["held_age"]
    bad = np.flatnonzero((seq != np.round(seq)) | (seq < -1))
    if bad.size:
        raise error(f"{name('held_seq')} = {seq[bad[0]].tolist()!r} at tick {bad[0]}; "
                    "expected whole numbers from -1 (no packet yet)")
    bad = np.flatnonzero(age < 0)
    if bad.size:
        raise error(f"{name('held_age')} = {age[bad[0]].tolist()!r} at tick {bad[0]}; "
                    "expected seconds >= 0")


def _run_side_jointed(scene: Scene, side: str, link: Any, *, realtime: bool,
                      clock: Callable[[], float], timeout: float, modelled: bool,
                      duration: float | None) -> SideRun:
    """``run_side`` on arms with many joints: ``simulate_jointed.run_jointed``'s tick for
    one side (its ``ArmPlant``, its momentum observer and its law over arrays), a packet
    holding every joint; the other arm is left in MuJoCo without motor torques."""
    # Long: the five steps of the jointed tick for one side, then the pacing.
    from mj_teleop.simulate_jointed import (
        _operator,
        arm_plant,
        joint_observers,
        jointed_controllers,
        log_task_side,
        task_controllers,
    )
    from mj_teleop.trajectory import ARM_COLUMNS, TASK_COLUMNS, Widths, column_shape

    dt = scene.sim.tick
    n = scene.sim.n_steps if duration is None else max(1, int(round(duration / dt)))
    master_side = side == "master"
    flag = MASTER if master_side else SLAVE
    plant = arm_plant(scene, visuals=False)
    task = scene.arms.task  # the tool points cross (controllers.task): a packet an axis
    laws = task_controllers(scene, plant) if task else jointed_controllers(scene, plant)
    me, other = (laws[0], laws[1]) if master_side else (laws[1], laws[0])
    observers, believe = joint_observers(scene, plant)  # run_jointed's: the inertia they believe
    observer = observers[0] if master_side else observers[1]
    M_believed = None if believe is None else believe[0 if master_side else 1]
    force, push, hand = _operator(scene, plant)
    if plant.joint_hand and not master_side:  # the operator is the master side's
        plant.set_hand(0.0, 0.0)
    nj = plant.n_m if master_side else plant.n  # this side's joints
    zero = np.zeros(nj)
    x_m, v_m, x_s, v_s, *_ = plant.begin()
    inbox = _Inbox(scene, master_side, link,
                   tuple(other.initial_packet(*((x_s, v_s) if master_side else (x_m, v_m)))),
                   modelled, me.Packet)
    idle = np.zeros(plant.n if master_side else plant.n_m)  # the other arm's motors
    plant.set_impedance(-flag, idle, idle)
    wide = Widths(plant.n_m, plant.n, len(scene.arms.task_axes)) if task else (nj,)
    cols = {name: np.zeros(column_shape(name, n, wide),
                           dtype=bool if name in BOOL_COLUMNS else float)
            for name in (*COLUMNS, *ARM_COLUMNS, *(TASK_COLUMNS if task else ()))}
    if task:
        cols["engaged"][:] = True  # the master's clutch (a served slave knows no other)
    row = _row_setter(cols, ("_m", "h") if master_side else ("_s", "e"),
                      ("_s", "e") if master_side else ("_m", "h"), task)
    compensate = plant.params.compensate
    work, prev = 0.0, None
    ticks = _Ticks(n, served_joints(scene), dt, clock, realtime)
    held_bounds = _held_bounds(("_s", "e") if master_side else ("_m", "h"))
    motors = f"ctrl of the {side}'s motors"
    with ticks.running():
        with plant.capture_warnings() as warned:
            for k in range(n):
                t_tick = clock()
                # 1. The arms now; this side's packet (every joint) to the peer.
                x_m, v_m, x_s, v_s, wall_x, M_m, M_s, h_m, h_s = plant.begin()
                x, v, M, h = (x_m, v_m, M_m, h_m) if master_side else (x_s, v_s, M_s, h_s)
                _check(k * dt, ("x", x, LIMITS["x"]), ("v", v, LIMITS["v"]))
                if prev is not None:
                    work += float(prev[0] @ (x - prev[1]))
                f_hat, s_now = observer.f_hat, me.s
                sent = me.Packet._make(me.send(x, v, f_hat))
                # 2. What the peer's packets say.
                received, fresh, silent = inbox.exchange(sent, k, dt)
                _check_held(k * dt, held_bounds, received)
                # 3. The command per joint, plus the compensation; safe hold.
                hold = silent > timeout
                if task:  # the hold is the law's (its damping alone)
                    K, B, x_ref, v_ref, ff = me.command(x, v, received, f_hat, hold)
                else:
                    K, B, x_ref, v_ref, ff = me.command(x, v, received, f_hat)
                if hold and not task:
                    K, v_ref, ff = zero, zero, zero
                plant.set_impedance(flag, K, B)
                g = h if compensate else zero
                ctrl = K * x_ref + B * v_ref + ff + g
                _check(k * dt, (motors, ctrl, CTRL_LIMIT))  # MuJoCo would zero it
                # 4. The operator's force at the master's tip, or its hand in joint
                # space (master side); physics.
                f_tip_h, f_h, c_h = np.zeros(3), None, 0.0
                if plant.joint_hand:
                    c_h = force[k] if master_side else 0.0
                else:
                    if master_side:
                        f_tip_h = (force[k] * push if hand is None
                                   else plant.hand_force(*hand, force[k], push))
                    f_h = plant.operator_torque(f_tip_h)
                tips = plant.tips()
                c_m, c_s = (ctrl, idle) if master_side else (idle, ctrl)
                u_m, u_s, f_e, f_tip_e, f_h = plant.finish(c_m, c_s, f_h, v_m, v_s, c_h)
                if warned:
                    _warned(k * dt, warned)
                v_m1, v_s1 = plant.velocities()
                ua, v1, f_ext = ((u_m, v_m1, f_h) if master_side else (u_s, v_s1, f_e))
                # 5. Observer (the motor's whole torque) and law (the law's torque).
                observer.update(M if M_believed is None else M_believed, h, v, v1, ua)
                u = ua - g
                me.update(v1, u, f_hat)
                _check(k * dt, ("u", u, LIMITS["torque"]),
                       ("f_hat", f_hat, LIMITS["torque"]))
                prev = (u, x)
                row(k, x, v, u, f_ext, f_hat, s_now, received, wall_x, -work, sent)
                cols["contact"][k] = bool(np.any(cols["f_e"][k]))
                cols["tip_m"][k], cols["tip_s"][k] = tips
                cols["f_tip_h"][k], cols["f_tip_e"][k] = f_tip_h, f_tip_e
                cols["h_m" if master_side else "h_s"][k] = g
                if task:  # this side's task columns, and the peer's as its packet says
                    log_task_side(cols, k, me, master_side)
                    _peer_task_row(cols, k, received, master_side, laws[0].kappa)
                ticks.end(k, t_tick, inbox.held_seq, silent, inbox.held, fresh, hold)
    return ticks.result(scene, cols, side, link)

