"""The paper's comparison without estimated forces (Fig. 7): position-position PD.

    u_m = K_m (x_s^T - x_m) + B_m (ẋ_s^T - ẋ_m)
    u_s = K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s)

As an impedance command: ``(K, B, x_ref = x^T, v_ref = ẋ^T, tau_ff = 0)``.

Its linear model (``rows_pd``), true forces, no observer, no θ::

    Z_m V_m = C_m (e^{-sT2} V_s - V_m) + F_h
    Z_s V_s = C_s (e^{-sT1} V_m - V_s) - F_e

Pure Python and numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mj_teleop.controllers.base import ControllerParams, ControllerSpec, StatePacket
from mj_teleop.controllers.linear import Rows, common_terms, empty_rows

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams


__all__ = ["make", "PDController", "rows_pd", "SPEC"]

class PDController:
    """One side of the PD architecture: stiffness K, damping B toward the remote side."""

    __slots__ = ("K", "B", "s")
    Packet = StatePacket

    def __init__(self, K: float, B: float):
        self.K, self.B = K, B
        self.s = 0.0

    def initial_packet(self, x: float, v: float) -> tuple:
        """This side's state ``(x, v, 0)``, no force estimate yet (a ``StatePacket``'s fields)."""
        return (x, v, 0.0)  # a StatePacket's fields

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        """This side's ``(x, v, f_hat)``; the remote side uses only x, v (f_hat is logged)."""
        return (x, v, f_hat)  # a StatePacket's fields (a plain tuple: the hot path)

    def command(self, x: float, v: float, received: StatePacket, f_hat: float) -> tuple:
        """PD toward the received state: ``(K, B, x^T, ẋ^T, 0)``, no force term."""
        return (self.K, self.B, received[0], received[1], 0.0)

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        """Nothing: PD has no internal state (``s`` stays 0)."""
        pass


def make(p: ControllerParams) -> tuple[PDController, PDController]:
    """The (master, slave) ``PDController`` pair with each side's K, B from ``p``."""
    return PDController(p.master.K, p.master.B), PDController(p.slave.K, p.slave.B)


def rows_pd(s: np.ndarray, p: TwoPortParams) -> Rows:
    """Fig. 7: unknowns (F_h, V_s); inputs (V_m, F_e)."""
    c = common_terms(s, p)
    FH, VS = 0, 1
    M, R = empty_rows(2, s.size)
    # Z_m V_m = C_m (e2 V_s - V_m) + F_h
    M[:, 0, FH] = 1.0
    M[:, 0, VS] = c["Cm"] * c["e2"]
    R[:, 0, 0] = c["Zm"] + c["Cm"]
    # Z_s V_s = C_s (e1 V_m - V_s) - F_e
    M[:, 1, VS] = c["Zs"] + c["Cs"]
    R[:, 1, 0] = c["Cs"] * c["e1"]
    R[:, 1, 1] = -1.0
    return M, R, FH, VS


SPEC = ControllerSpec("pd", make, linear_models={"pd": rows_pd},
                      description="position-position PD, no estimated force (Fig. 7)")
