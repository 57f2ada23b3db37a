"""Wave variables (Niemeyer & Slotine 1991, 2004): a channel passive for any constant delay.

Each side's port is its joint: velocity ẋ and the torque F the channel exerts
on the arm through a damping b (the wave impedance) toward the velocity the
arriving wave asks for.  With the paper's signs (eqs. (1)-(2)) and w the
waves (u forward, v back; u, v in √(N·m·rad/s)):

    master:  U_m = √(2b) v_m - b ẋ_m,     u_m = √(2b) ẋ_m - v_m   (sent)
    slave:   U_s = √(2b) u_s - b ẋ_s,     v_s = √(2b) ẋ_s - u_s   (sent)
    channel: u_s(t) = u_m(t - T1),        v_m(t) = v_s(t - T2)

These are Niemeyer and Slotine's transform u = (b ẋ + F)/√(2b),
v = (b ẋ - F)/√(2b) with F = -U_m the force the master pushes into the channel
and F = U_s the force the channel delivers to the slave, so that the power
into the channel at the master, -U_m ẋ_m = (u_m² - v_m²)/2, and out at the
slave, U_s ẋ_s = (u_s² - v_s²)/2.  The energy in the channel is then the
energy of the waves in flight, Σ u² + Σ v² over the last T1, T2 seconds (/2),
never negative, for any constant delay and any b.

Discrete time, exactly.  As an impedance command, U = b (√(2/b) w - ẋ):
``(K = 0, B = b, x_ref = 0, v_ref = √(2/b) w, tau_ff = 0)``, whose damping
MuJoCo integrates at the step's new velocity ẋ_k+1, the velocity by which the
joint moves over the step (x_k+1 - x_k = dt ẋ_k+1).  The wave a side sends is
computed from that velocity and the wave it received, so it leaves on the
next tick: u_m,k+1 = √(2b) ẋ_m,k+1 - v_m,k.  Then each step's port work is
exactly (u² - v²) dt/2 of waves that cross the channel, and the channel
energy of ``metrics.channel_energy`` is ≥ 0 at every tick to rounding
(``tests/test_architectures.py``), whatever the delay (the channel's own:
constant here; the margin with a varying delay is not guaranteed).

Wave filter (``filter_cutoff`` ω_c > 0, rad/s): each side low-passes the wave
it receives, y_k = a y_k-1 + (1 - a) w_k, a = exp(-ω_c dt) (dt the control
tick), against wave reflections.  Its gain is ≤ 1 at every frequency and it
is causal, so over every prefix of the run Σ y² ≤ Σ w²: the channel stays
passive.

The law is a damper toward the remote velocity, no stiffness: positions drift
apart (the wave carries no position), and free-motion position tracking is
the price of passivity.  Closed-form steady state (constant F_h, arms at rest):
every wave is constant, v_m = -u_m, U_m = -F_h and U_s = -U_m, so F_e = F_h
exactly: the operator feels the wall's force; x_m - x_s is whatever the
history left.

Local PD (``local = "pd"``; Niemeyer & Slotine 2004, position tracking; the
default ``"damper"`` is the law above).  The slave's port moves to a massless
point x_sd between the channel and the arm; the channel's force on it is the
torque F_s applied to the arm, and the scene's PD (K_s, B_s) joins it to the
joint:

    ẋ_sd = (√(2b) u_s - F_s)/b,        F_s = K_s (x_sd - x_s) + B_s (ẋ_sd - ẋ_s),
    v_s = (b ẋ_sd - F_s)/√(2b),         x_sd,k+1 = x_sd,k + dt ẋ_sd,k.

The pair (F_s, ẋ_sd) is the solution of two linear equations, solved exactly
each tick (``WavePDSide``): the joint receives the command
(b K_s/(b + B_s), b B_s/(b + B_s), x_sd, √(2/b) u_s, 0), the PD in series
with b, and after the step ẋ_sd and v_s follow from the torque MuJoCo
applied.  So the port (ẋ_sd, F_s) meets the wave transform exactly, and the
waves' energy is ≥ 0 as above.  ``master_local = "pd"`` is the mirror image
at the master (x_md, K_m, B_m; port force -U_m; the same formulas): a spring
between the hand and the channel, which the operator feels in series with
the remote side (h11 the softer for it), and which holds x_md - x_m instead
of letting the master coast.  ``s`` logs x_sd (x_md at the master), in rad.

What ``metrics.channel_energy`` then measures, at the joints: the waves'
energy plus the PD element's.  With e = x_sd - x_s, the PD absorbs each tick
F_s Δe = (K_s e_k + B_s Δe/dt) Δe = K_s (e_k+1² - e_k²)/2 + (B_s/dt - K_s/2) Δe²
(its spring acts at x_k, the step's start; its damper at ẋ_k+1), so

    E_joint,k = E_waves,k + K_s e_k²/2 + (B_s/dt - K_s/2) Σ_j<k Δe_j²   (e_0 = 0),

≥ 0 at every tick when B_s ≥ K_s dt/2 (Colgate's condition for a sampled
spring; every shipped scene meets it by orders of magnitude); below it the
sampled spring can make energy and the joint-port energy can go negative
while the waves' stays ≥ 0 (``tests/test_wave.py``).  The master's PD adds
its own such terms.  Exact with one physics step a tick (``sim.substeps``
= 1); with S > 1 the held command's work over the sub-steps is not the
logged mean torque times the tick's displacement.

Drift.  The wave still carries no absolute position: without the filter,
x_sd(t) = x_m(t - T1) + (1/b) ∫ (F_m(t - T1) - F_s) dt + x_sd(0) - x_m(0)
(F_m = -U_m; x_md for x_m with the master PD), so
every transient of force mismatch (contact, the wave filter, lost packets)
leaves a lasting offset between x_sd and x_m; the PD only makes the slave
hold x_sd (to F_s/K_s).  The known remedy, sending the wave integrals or the
master's position and correcting x_sd within the energy the channel holds
(Niemeyer & Slotine 2004; Chopra, Spong, Ortega & Barabanov 2006), is not
built: it needs an energy reserve to stay passive.

Observer force (``force = "observer"``).  The slave encodes (and, with the
PD, decodes) with F = F̂_e, the environment observer's estimate of eqs.
(5)-(7) (the ``f_hat`` the controller receives, from the steps before), in
place of the torque it applies: a force-sensor wave scheme, the sensor
replaced by the observer.

    damper:  U_s = √(2b) u_s - b ẋ_s,   v_s = (b ẋ_s,k+1 - F̂_e)/√(2b)
    pd:      ẋ_sd = (√(2b) u_s - F̂_e)/b,   v_s = (b ẋ_sd - F̂_e)/√(2b),
             command (K_s, B_s, x_sd, ẋ_sd, 0)   (F̂_e known: no algebraic loop)

What remains.  With the PD the slave decodes and encodes with the same F̂_e,
so the transform is exact in the port variables it uses, (ẋ_sd, F̂_e): the
channel alone stores Σ (F̂_e ẋ_sd at the slave, -U_m ẋ_m at the master) dt
≥ 0, the waves in flight (``tests/test_wave.py``).  But F̂_e is not the
torque at the joint, and the loop through the observer (its lag
G_e = L_e/(s + L_e), its nominal model) is outside that argument.  With the
damper the slave decodes with the torque it applies (the damper's law) and
encodes F̂_e, so no port meets the transform: the wave sent differs from the
damper's exact one by (U_s - F̂_e)/√(2b), the arm's own inertial and damping
torque as the lagging observer sees it; there is no passivity statement.
Either way the joint-port energy can go negative (it does, by a few % of the
port work, on ``contact_wall`` with the damper and on ``free_motion`` with
either local loop; README), and the contact settles more slowly.  The
master always encodes its own command: an F̂_h-encoding master would send the
operator's force forward, another causality, not this option.

Closed-form steady state, every option (constant F_h, arms and x_sd, x_md at
rest, the observer converged: at rest F̂_e = U_s whatever its nominal model):
all waves constant with u = -v at both ends, so F_e = F_h exactly; with the
slave PD K_s (x_sd - x_s) = F_e; with the master PD K_m (x_m - x_md) = F_h.

The packet carries the wave and, for the run's logging only, the sender's
x, v, f̂ (``WavePacket``).

Its linear model (``rows_wave``), constant delays, true forces: the equations
above in the Laplace domain, the PD as C = B + K/s, the observer as eq. (35),
the filter as ω_c/(s + ω_c); the one tick by which a wave leaves after the
velocity it carries is left out (0.3° at 5 rad/s for dt = 1 ms).

Pure Python and numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from mj_teleop.controllers.base import ControllerParams, ControllerSpec
from mj_teleop.controllers.linear import (
    Rows,
    common_terms,
    empty_rows,
    master_arm_row,
    slave_arm_row,
    slave_observer_row,
)

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams


__all__ = ["make", "rows_wave", "SPEC", "WaveConfig", "WavePacket"]

#: ``local``, ``master_local``: what sits between the joint and the channel's port.
LOCALS = ("damper", "pd")
#: ``force``: the force the slave encodes in its wave.
FORCES = ("command", "observer")


@dataclass(frozen=True)
class WaveConfig:
    """``wave``'s own ``[controller]`` keys.

    b: the wave impedance (N·m·s/rad), > 0.
    filter_cutoff: the received waves' low-pass cutoff (rad/s); 0 = no filter.
    local: the slave's local loop, "damper" (the joint is the port) or "pd"
      (the scene's K_s, B_s track the decoded position x_sd).
    master_local: the same at the master ("pd": K_m, B_m track x_md).
    force: the force F the slave encodes, "command" (the torque it applies)
      or "observer" (the environment observer's F̂_e, eqs. (5)-(7)).
    """

    b: float = 0.45
    filter_cutoff: float = 0.0
    local: str = "damper"
    master_local: str = "damper"
    force: str = "command"

    def __post_init__(self):
        if not (math.isfinite(self.b) and 1e-9 <= self.b <= 1e9):
            raise ValueError(f"b = {self.b!r}: the wave impedance must be in [1e-09, 1e+09] "
                             "N*m*s/rad")
        if not (math.isfinite(self.filter_cutoff) and 0.0 <= self.filter_cutoff <= 1e9):
            raise ValueError(f"filter_cutoff = {self.filter_cutoff!r}: must be in [0, 1e+09] "
                             "rad/s (0: no filter)")
        for key, allowed in (("local", LOCALS), ("master_local", LOCALS), ("force", FORCES)):
            value = getattr(self, key)
            if value not in allowed:
                raise ValueError(f"{key} = {value!r}: must be one of "
                                 + ", ".join(repr(a) for a in allowed))


class WavePacket(NamedTuple):
    """A wave, and the sender's state for the run's log (x_m_T, ... columns)."""

    x: float
    v: float
    f_hat: float
    w: float


class WaveSide:
    """One side's wave transform: damper b toward √(2/b) × the received (filtered) wave.

    Args:
      b: wave impedance (N·m·s/rad).
      dt: the control tick (s): the filter runs once a tick.
      cutoff: wave filter cutoff (rad/s), 0 for none.
    """

    __slots__ = ("b", "k_ref", "k_out", "a", "w_in", "w_out", "s")
    Packet = WavePacket

    def __init__(self, b: float, dt: float, cutoff: float = 0.0):
        self.b = b
        self.k_ref = math.sqrt(2.0 / b)   # v_ref = √(2/b) w, so b v_ref = √(2b) w
        self.k_out = math.sqrt(2.0 * b)
        self.a = math.exp(-cutoff * dt) if cutoff > 0 else 0.0
        self.w_in = 0.0   # the wave used in this tick's command (after the filter)
        self.w_out = 0.0  # the wave to send at the next tick
        self.s = 0.0

    def initial_packet(self, x: float, v: float) -> tuple:
        return (x, v, 0.0, 0.0)  # a WavePacket's fields

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        return (x, v, f_hat, self.w_out)

    def command(self, x: float, v: float, received: WavePacket, f_hat: float) -> tuple:
        a = self.a
        self.w_in = w = a * self.w_in + (1.0 - a) * received[3]
        return (0.0, self.b, 0.0, self.k_ref * w, 0.0)

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        # The wave out of this port over the step just taken: √(2b) ẋ_k+1 - w_in.
        self.w_out = self.k_out * v_new - self.w_in


class WaveObserverSide(WaveSide):
    """The slave's damper of ``WaveSide``, encoding F = F̂_e (``force = "observer"``).

    The command is the damper's; the wave sent back is (b ẋ_s,k+1 - F̂_e)/√(2b),
    F̂_e the environment observer's estimate (eqs. (5)-(7)) the command used.
    """

    __slots__ = ("k_f",)

    def __init__(self, b: float, dt: float, cutoff: float = 0.0):
        super().__init__(b, dt, cutoff)
        self.k_f = 1.0 / self.k_out

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        # v_s = (b ẋ_s - F̂_e)/√(2b)
        self.w_out = self.k_f * (self.b * v_new - f_hat)


class _WavePDPort:
    """What both local-PD sides share: the wave port's state, the packet, the filter.

    ``s`` logs x_d, the port's position, which starts at the joint's position at
    the first command.
    """

    __slots__ = ("b", "dt", "k_out", "a", "K", "B", "w_in", "w_out", "s", "started")
    Packet = WavePacket

    def __init__(self, K: float, B: float, b: float, dt: float, cutoff: float):
        self.b, self.dt = b, dt
        self.k_out = math.sqrt(2.0 * b)
        self.a = math.exp(-cutoff * dt) if cutoff > 0 else 0.0
        self.K, self.B = K, B
        self.w_in = 0.0
        self.w_out = 0.0
        self.s = 0.0  # x_d
        self.started = False

    def initial_packet(self, x: float, v: float) -> tuple:
        return (x, v, 0.0, 0.0)  # a WavePacket's fields

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        return (x, v, f_hat, self.w_out)

    def _arrived(self, x: float, received: WavePacket) -> float:
        """The arriving wave, filtered (kept as ``w_in``); x_d starts at x."""
        if not self.started:
            self.s, self.started = x, True
        a = self.a
        self.w_in = w = a * self.w_in + (1.0 - a) * received[3]
        return w


class WavePDSide(_WavePDPort):
    """One side's local PD (K, B) toward the position x_d the wave port decodes.

    The port is a massless point x_d between the channel and the PD; the
    channel's force F on it and its velocity ẋ_d meet the wave transform
    (w the arriving, filtered wave, F = the torque applied to the joint):

        ẋ_d = (√(2b) w - F)/b,   F = K (x_d - x) + B (ẋ_d - ẋ_k+1),
        sent = (b ẋ_d - F)/√(2b) = w - √(2/b) F,   x_d,k+1 = x_d,k + dt ẋ_d.

    The two equations in (F, ẋ_d) are linear: solved, the joint receives the
    impedance command (K b/(b + B), B b/(b + B), x_d, √(2/b) w, 0): the PD's
    spring in series with the wave damper b.  The same at both sides (at the
    master the port force is -U_m and the wave names swap; the formulas do not
    change).  ``s`` logs x_d (rad).

    Args:
      K, B: the local PD (N·m/rad, N·m·s/rad).
      b: wave impedance (N·m·s/rad).
      dt: the control tick (s).
      cutoff: wave filter cutoff (rad/s), 0 for none.

    x_d starts at the joint's position at the first command.
    """

    __slots__ = ("k_ref",)

    def __init__(self, K: float, B: float, b: float, dt: float, cutoff: float = 0.0):
        super().__init__(K * b / (b + B), B * b / (b + B), b, dt, cutoff)  # PD in series with b
        self.k_ref = math.sqrt(2.0 / b)

    def command(self, x: float, v: float, received: WavePacket, f_hat: float) -> tuple:
        w = self._arrived(x, received)
        return (self.K, self.B, self.s, self.k_ref * w, 0.0)

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        # The port over the step: ẋ_d from the wave and the force applied, exactly.
        v_d = (self.k_out * self.w_in - u_applied) / self.b
        self.w_out = (self.b * v_d - u_applied) / self.k_out
        self.s += self.dt * v_d


class WaveObserverPDSide(_WavePDPort):
    """The slave's local PD (K_s, B_s) toward x_sd decoded with F = F̂_e (``force = "observer"``).

        ẋ_sd = (√(2b) u_s - F̂_e)/b,   sent v_s = (b ẋ_sd - F̂_e)/√(2b),
        command (K_s, B_s, x_sd, ẋ_sd, 0),   x_sd,k+1 = x_sd,k + dt ẋ_sd.

    F̂_e is known before the step, so there is no algebraic loop; ``s`` logs x_sd.
    """

    __slots__ = ("v_d",)

    def __init__(self, K: float, B: float, b: float, dt: float, cutoff: float = 0.0):
        super().__init__(K, B, b, dt, cutoff)
        self.v_d = 0.0

    def command(self, x: float, v: float, received: WavePacket, f_hat: float) -> tuple:
        w = self._arrived(x, received)
        self.v_d = v_d = (self.k_out * w - f_hat) / self.b
        self.w_out = (self.b * v_d - f_hat) / self.k_out  # leaves at the next tick
        return (self.K, self.B, self.s, v_d, 0.0)

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        self.s += self.dt * self.v_d


def _config(options) -> WaveConfig:
    return options if options is not None else WaveConfig()


def make(p: ControllerParams) -> tuple:
    """The (master, slave) wave sides from ``p``: impedance b, filter cutoff and the
    ``local``, ``master_local``, ``force`` options of ``p.options`` (a ``WaveConfig`` or the
    defaults); a local PD side takes its K, B from ``p``."""
    o, dt = _config(p.options), p.dt
    b, cut = o.b, o.filter_cutoff
    master = (WavePDSide(p.master.K, p.master.B, b, dt, cut) if o.master_local == "pd"
              else WaveSide(b, dt, cut))
    if o.local == "pd":
        slave = (WaveObserverPDSide if o.force == "observer" else WavePDSide)(
            p.slave.K, p.slave.B, b, dt, cut)
    else:
        slave = (WaveObserverSide if o.force == "observer" else WaveSide)(b, dt, cut)
    return master, slave


def rows_wave(s: np.ndarray, p: TwoPortParams) -> Rows:
    """The wave transforms at both ports, the delayed channel, true plant (1)-(2).

    Unknowns (F_h, U_m, u_m, v_m, V_s, U_s, u_s, v_s), then V_md if
    ``master_local = "pd"``, V_sd if ``local = "pd"``, F̂_e if
    ``force = "observer"``; inputs (V_m, F_e).  The PD parts are C = B + K/s
    (``common_terms``), the observer row eq. (35).
    """
    # Long: one system of equations, a row a line as in the paper; split, it would no longer
    # read as one.
    o = _config(p.options)
    c = common_terms(s, p)
    b, r2b = o.b, math.sqrt(2.0 * o.b)
    filt = o.filter_cutoff / (s + o.filter_cutoff) if o.filter_cutoff > 0 else np.ones_like(s)
    FH, UM, WU, WVM, VS, US, WUS, WV = range(8)
    n = 8
    VMD = VSD = FEH = -1
    if o.master_local == "pd":
        VMD, n = n, n + 1
    if o.local == "pd":
        VSD, n = n, n + 1
    if o.force == "observer":
        FEH, n = n, n + 1
    M, R = empty_rows(n, s.size)
    extra = iter(range(8, n))  # the rows of the extra unknowns' equations
    master_arm_row(M, R, c, 0, FH, UM)  # (1)
    if VMD < 0:
        # U_m = √(2b) v_m - b V_m   (v_m: the filtered arriving wave)
        M[:, 1, UM] = 1.0
        M[:, 1, WVM] = -r2b
        R[:, 1, 0] = -b
        # u_m = √(2b) V_m - v_m
        M[:, 2, WU] = 1.0
        M[:, 2, WVM] = 1.0
        R[:, 2, 0] = r2b
    else:
        # the port at x_md, force -U_m: b V_md = √(2b) v_m - U_m
        M[:, 1, VMD] = b
        M[:, 1, WVM] = -r2b
        M[:, 1, UM] = 1.0
        # √(2b) u_m = b V_md - U_m
        M[:, 2, WU] = r2b
        M[:, 2, VMD] = -b
        M[:, 2, UM] = 1.0
        # the PD: U_m = C_m (V_md - V_m)
        i = next(extra)
        M[:, i, UM] = 1.0
        M[:, i, VMD] = -c["Cm"]
        R[:, i, 0] = -c["Cm"]
    # v_m = filter · e2 v_s
    M[:, 3, WVM] = 1.0
    M[:, 3, WV] = -filt * c["e2"]
    slave_arm_row(M, R, c, 4, VS, US)  # (2)
    # The port's velocity V (V_s, or V_sd with the PD); the force that decodes it, F_d
    # (F̂_e only with the PD: the damper's law is U_s whatever the slave encodes).
    V = VSD if VSD >= 0 else VS
    F_d = FEH if FEH >= 0 and VSD >= 0 else US
    # b V = √(2b) u_s - F_d
    M[:, 5, V] = b
    M[:, 5, WUS] = -r2b
    M[:, 5, F_d] = 1.0
    if FEH < 0:
        # v_s = √(2b) V - u_s   (= (b V - U_s)/√(2b) by the row above)
        M[:, 6, WV] = 1.0
        M[:, 6, V] = -r2b
        M[:, 6, WUS] = 1.0
    else:
        # √(2b) v_s = b V - F̂_e
        M[:, 6, WV] = r2b
        M[:, 6, V] = -b
        M[:, 6, FEH] = 1.0
    if VSD >= 0:
        # the PD: U_s = C_s (V_sd - V_s)
        i = next(extra)
        M[:, i, US] = 1.0
        M[:, i, VSD] = -c["Cs"]
        M[:, i, VS] = c["Cs"]
    if FEH >= 0:
        i = next(extra)
        slave_observer_row(M, R, c, i, FEH, US, VS)  # (35)
    # u_s = filter · e1 u_m
    M[:, 7, WUS] = 1.0
    M[:, 7, WU] = -filt * c["e1"]
    return M, R, FH, VS


def _rows_wave_poles(p: TwoPortParams) -> list[float]:
    """The poles of ``rows_wave``'s entries besides common_terms' (0, -L): the wave
    filter's -ω_c (the generic analysis clears them, ``analysis.generic``)."""
    o = _config(getattr(p, "options", None))
    return [-o.filter_cutoff] if o.filter_cutoff > 0 else []


rows_wave.poles = _rows_wave_poles


SPEC = ControllerSpec("wave", make, config=WaveConfig, linear_models={"wave": rows_wave},
                      description="wave variables (Niemeyer & Slotine): passive for any "
                                  "constant delay")
