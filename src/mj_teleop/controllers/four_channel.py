"""Lawrence's four-channel architecture (Lawrence 1993), force sensors replaced by observers.

Position (velocity) and force travel both ways.  In the paper's signs (eqs. (1)-(2):
Z_m V_m = U_m + F_h, Z_s V_s = U_s - F_e, F_e opposing +x) and with the local
PD parts C_m = B_m + K_m/s, C_s = B_s + K_s/s of ``pd``::

    U_m = C_m (C4 e^{-sT2} V_s - V_m) + C6 F̂_h - C2 e^{-sT2} F̂_e
    U_s = C_s (C1 e^{-sT1} V_m - V_s) + C3 e^{-sT1} F̂_h - C5 F̂_e

that is Lawrence's channels C1 (master velocity to the slave), C2 (environment
force to the master), C3 (human force to the slave), C4 (slave velocity to the
master), with the local force feedback C5 (slave) and C6 (master) of
Hashtrudi-Zaad & Salcudean (2002).  Here the velocity channels are the local
PD acting on the remote position, scaled by the dimensionless keys C1, C4
(Lawrence's C1 = C1·C_s, C4 = -C4·C_m); C2, C3, C5, C6 are dimensionless.
F̂_h, F̂_e are the observers' estimates (eqs. (5)-(7)), F̂ = G F on the true
plant with G = L/(s + L), as in ``smc``'s model.

As an impedance command: ``(K, B, x_ref = C4 x_s^T, v_ref = C4 ẋ_s^T,
tau_ff = C6 f̂_h - C2 f̂_e^T)`` at the master, and its mirror at the slave.  The
packet is ``StatePacket`` (x, v, f̂): a force estimate crosses the channel.

Transparency (Lawrence 1993, with local force feedback: Hashtrudi-Zaad &
Salcudean 2002).  With no delay and F̂ = F, write α = 1 + C6, β = 1 + C5:

    α F_h - C2 F_e = (Z_m + C_m) V_m - C4 C_m V_s
    C3 F_h - β F_e = (Z_s + C_s) V_s - C1 C_s V_m

With C1 = C4 = 1, C2 = α, C3 = β (Lawrence's conditions C2 = 1 + C6,
C3 = 1 + C5; his C1 = Z_s + C_s, C4 = -(Z_m + C_m) reduced to the PD parts,
since the arms' own impedance needs accelerations) the two give
α (F_h - F_e) = Z_m V_m + C_m (V_m - V_s) and β (F_h - F_e) = Z_s V_s + C_s (V_s - V_m),
so with Z_m/α = Z_s/β (for the scene's arms: β/α = m_s/m_m = c_s/c_m):

    V_s = V_m,  F_h = F_e + (Z_m/α) V_m:   h = [[Z_m/α, 1], [-1, 0]]

exactly: h12 = 1 and h21 = -1 for any gains, and h11 = Z_m/(1 + C6) (the arm's
own impedance, scaled down by the local force feedback; ideal as C6 → ∞).
The defaults (C1 = C2 = C3 = C4 = 1, C5 = C6 = 0) satisfy the conditions for
identical arms (every shipped scene).  Other gains are accepted; they are
just not transparent.

Closed-form steady state (constant F_h, delays constant, any gains with
C1 = C4 = 1, C2 = α, C3 = β): V = 0, F̂ = F, so K_m (x_s - x_m) + α (F_h - F_e) = 0
and K_s (x_m - x_s) + β (F_h - F_e) = 0; for K_m/α + K_s/β ≠ 0 these give
x_s = x_m and F_e = F_h.  Against a wall of joint stiffness k_w at angle x_w:
x_s = x_m = x_w + F_h/k_w (``tests/test_architectures.py`` checks MuJoCo).

Its linear model (``rows_four_channel``): the laws above, the observers of
eq. (4) on the nominal model (F̂_h = G_h (Ẑ_m V_m - U_m), F̂_e = G_e (U_s - Ẑ_s V_s)),
the true plant (1)-(2).

Pure Python and numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from mj_teleop.controllers.base import ControllerParams, ControllerSpec, StatePacket
from mj_teleop.controllers.linear import (
    Rows,
    common_terms,
    empty_rows,
    master_arm_row,
    master_observer_row,
    slave_arm_row,
    slave_observer_row,
)

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams


__all__ = ["FourChannelConfig", "make", "rows_four_channel", "SPEC"]


@dataclass(frozen=True)
class FourChannelConfig:
    """``four_channel``'s own ``[controller]`` keys (dimensionless; module docstring).

    C1, C4: the velocity channels, as multiples of the local PD on the remote
    position; C2, C3: the force channels (environment to master, human to
    slave); C5, C6: local force feedback (slave, master).
    """

    C1: float = 1.0
    C2: float = 1.0
    C3: float = 1.0
    C4: float = 1.0
    C5: float = 0.0
    C6: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or abs(value) > 1e6:
                raise ValueError(f"{f.name} = {value!r}: must be finite, |{f.name}| <= 1e6")


class FourChannelSide:
    """One side of the four-channel law: PD on C_pos × the remote state, forces fed through.

    Args:
      K, B: this side's PD gains (N·m/rad, N·m·s/rad).
      c_pos: C4 (master) or C1 (slave).
      c_remote_force: C2 (master; enters with -) or C3 (slave; enters with +).
      c_local_force: C6 (master; enters with +) or C5 (slave; enters with -).
      master: True for the master side.
    """

    __slots__ = ("K", "B", "c_pos", "k_remote", "k_local", "s")
    Packet = StatePacket

    def __init__(self, K: float, B: float, c_pos: float, c_remote_force: float,
                 c_local_force: float, master: bool):
        self.K, self.B, self.c_pos = K, B, c_pos
        # Master: + C6 f̂_h - C2 f̂_e^T; slave: + C3 f̂_h^T - C5 f̂_e.
        self.k_remote = -c_remote_force if master else c_remote_force
        self.k_local = c_local_force if master else -c_local_force
        self.s = 0.0

    def initial_packet(self, x: float, v: float) -> tuple:
        return (x, v, 0.0)  # a StatePacket's fields

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        return (x, v, f_hat)

    def command(self, x: float, v: float, received: StatePacket, f_hat: float) -> tuple:
        c = self.c_pos
        return (self.K, self.B, c * received[0], c * received[1],
                self.k_local * f_hat + self.k_remote * received[2])

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        pass


def _config(options) -> FourChannelConfig:
    return options if options is not None else FourChannelConfig()


def make(p: ControllerParams) -> tuple[FourChannelSide, FourChannelSide]:
    """The (master, slave) ``FourChannelSide`` pair: each side's K, B from ``p``, the channel
    gains C1-C6 from ``p.options`` (a ``FourChannelConfig``, or the defaults)."""
    o = _config(p.options)
    return (FourChannelSide(p.master.K, p.master.B, o.C4, o.C2, o.C6, master=True),
            FourChannelSide(p.slave.K, p.slave.B, o.C1, o.C3, o.C5, master=False))


def rows_four_channel(s: np.ndarray, p: TwoPortParams) -> Rows:
    """The laws above, observers (4) on the nominal model, true plant (1)-(2).

    Unknowns (F_h, U_m, F̂_h, V_s, U_s, F̂_e); inputs (V_m, F_e).
    """
    o = _config(p.options)
    c = common_terms(s, p)
    FH, UM, FHH, VS, US, FEH = range(6)
    M, R = empty_rows(6, s.size)
    master_arm_row(M, R, c, 0, FH, UM)  # (1)
    # U_m = C_m (C4 e2 V_s - V_m) + C6 F̂_h - C2 e2 F̂_e
    M[:, 1, UM] = 1.0
    M[:, 1, VS] = -c["Cm"] * o.C4 * c["e2"]
    M[:, 1, FHH] = -o.C6
    M[:, 1, FEH] = o.C2 * c["e2"]
    R[:, 1, 0] = -c["Cm"]
    master_observer_row(M, R, c, 2, FHH, UM)  # (4), (34)
    slave_arm_row(M, R, c, 3, VS, US)  # (2)
    # U_s = C_s (C1 e1 V_m - V_s) + C3 e1 F̂_h - C5 F̂_e
    M[:, 4, US] = 1.0
    M[:, 4, VS] = c["Cs"]
    M[:, 4, FHH] = -o.C3 * c["e1"]
    M[:, 4, FEH] = o.C5
    R[:, 4, 0] = c["Cs"] * o.C1 * c["e1"]
    slave_observer_row(M, R, c, 5, FEH, US, VS)  # (4), (35)
    return M, R, FH, VS


SPEC = ControllerSpec("four_channel", make, config=FourChannelConfig,
                      linear_models={"four_channel": rows_four_channel},
                      description="Lawrence's four-channel (position and force both ways, "
                                  "observers for sensors)")
