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
it receives, y_k = a y_k-1 + (1 - a) w_k, a = exp(-ω_c dt), against wave
reflections.  Its gain is ≤ 1 at every frequency and it is causal, so over
every prefix of the run Σ y² ≤ Σ w²: the channel stays passive.

The law is a damper toward the remote velocity, no stiffness: positions drift
apart (the wave carries no position), and free-motion position tracking is
the price of passivity.  Closed-form steady state (constant F_h, arms at rest):
every wave is constant, v_m = -u_m, U_m = -F_h and U_s = -U_m, so F_e = F_h
exactly: the operator feels the wall's force; x_m - x_s is whatever the
history left.

The packet carries the wave and, for the run's logging only, the sender's
x, v, f̂ (``WavePacket``).

Its linear model (``rows_wave``), constant delays, true forces: the equations
above in the Laplace domain, the filter as ω_c/(s + ω_c); the one tick by which
a wave leaves after the velocity it carries is left out (0.3° at 5 rad/s for
dt = 1 ms).

Pure Python and numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from mj_teleop.controllers.base import ControllerSpec
from mj_teleop.controllers.linear import (
    Rows,
    common_terms,
    empty_rows,
    master_arm_row,
    slave_arm_row,
)

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams
    from mj_teleop.scene import Scene


@dataclass(frozen=True)
class WaveConfig:
    """``wave``'s own ``[controller]`` keys.

    b: the wave impedance (N·m·s/rad), > 0.
    filter_cutoff: the received waves' low-pass cutoff (rad/s); 0 = no filter.
    """

    b: float = 0.45
    filter_cutoff: float = 0.0

    def __post_init__(self):
        if not (math.isfinite(self.b) and 1e-9 <= self.b <= 1e9):
            raise ValueError(f"b = {self.b!r}: the wave impedance must be in [1e-09, 1e+09] "
                             "N*m*s/rad")
        if not (math.isfinite(self.filter_cutoff) and 0.0 <= self.filter_cutoff <= 1e9):
            raise ValueError(f"filter_cutoff = {self.filter_cutoff!r}: must be in [0, 1e+09] "
                             "rad/s (0: no filter)")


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
      dt: sample time (s).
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


def _config(options) -> WaveConfig:
    return options if options is not None else WaveConfig()


def make(scene: Scene) -> tuple[WaveSide, WaveSide]:
    o, dt = _config(scene.controller.options), scene.sim.dt
    return WaveSide(o.b, dt, o.filter_cutoff), WaveSide(o.b, dt, o.filter_cutoff)


def rows_wave(s: np.ndarray, p: TwoPortParams) -> Rows:
    """The wave transforms at both joints, the delayed channel, true plant (1)-(2).

    Unknowns (F_h, U_m, u_m, v_m, V_s, U_s, u_s, v_s); inputs (V_m, F_e).
    """
    o = _config(getattr(p, "options", None))
    c = common_terms(s, p)
    r2b = math.sqrt(2.0 * o.b)
    filt = o.filter_cutoff / (s + o.filter_cutoff) if o.filter_cutoff > 0 else np.ones_like(s)
    FH, UM, WU, WVM, VS, US, WUS, WV = range(8)
    M, R = empty_rows(8, s.size)
    master_arm_row(M, R, c, 0, FH, UM)  # (1)
    # U_m = √(2b) v_m - b V_m   (v_m: the filtered arriving wave)
    M[:, 1, UM] = 1.0
    M[:, 1, WVM] = -r2b
    R[:, 1, 0] = -o.b
    # u_m = √(2b) V_m - v_m
    M[:, 2, WU] = 1.0
    M[:, 2, WVM] = 1.0
    R[:, 2, 0] = r2b
    # v_m = filter · e2 v_s
    M[:, 3, WVM] = 1.0
    M[:, 3, WV] = -filt * c["e2"]
    slave_arm_row(M, R, c, 4, VS, US)  # (2)
    # U_s = √(2b) u_s - b V_s
    M[:, 5, US] = 1.0
    M[:, 5, WUS] = -r2b
    M[:, 5, VS] = o.b
    # v_s = √(2b) V_s - u_s
    M[:, 6, WV] = 1.0
    M[:, 6, VS] = -r2b
    M[:, 6, WUS] = 1.0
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
