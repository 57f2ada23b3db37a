"""The paper's sliding-mode controller with estimated forces, eqs. (14)-(28), whole.

Master (eqs. (22), (16)-(17), (23)-(25)) and slave (eqs. (26)-(27)):

    u_m = K_m (x_s^T - x_m) + B_m (ẋ_s^T - ẋ_m) - θ_m f̂_h - K1 sat(s1/φ)      (22)
    u_s = K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s) + θ_s f̂_e - K2 sat(s2/φ)      (26)
    ż1 = ĉ_m ẋ_m - [K_m (x_s^T - x_m) + B_m (ẋ_s^T - ẋ_m)] - (1 - θ_m) f̂_h,
    s1 = z1 + m̂_m ẋ_m                                                         (25)
    ż2 = ĉ_s ẋ_s - [K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s)] + (1 - θ_s) f̂_e,
    s2 = z2 + m̂_s ẋ_s                                              (27, same form)

so that ṡ1 = I_m (17) and, on the true plant, ṡ1 = e_h - K1 sat(s1/φ) and
ṡ2 = -e_e - K2 sat(s2/φ).  (The paper's eq. (18) writes ṡ1 + e_h + K1 sgn = 0;
substituting (15) into (17) gives +e_h.  The sliding condition (20) is the
same either way.)  On the sliding surface the desired models (21), (28) hold.

As an impedance command: ``(K, B, x_ref = x^T, v_ref = ẋ^T,
tau_ff = ∓θ f̂ - K_sw sat(s/φ))``.  The bracketed PD part of eqs. (25), (27)
is taken as applied over the step, u - tau_ff, so the update uses the damping
at the step's new velocity exactly as the plant did.

Its linear models (``controllers.linear`` for the terms):

``smc`` (``rows_smc``)
    The desired models that hold on the sliding surface, (21) and (28)::

        Ẑ_m V_m = C_m (e^{-sT2} V_s - V_m) + (1 - θ_m) F̂_h           (21)
        Ẑ_s V_s = C_s (e^{-sT1} V_m - V_s) - (1 - θ_s) F̂_e           (28)

    with the observers of eq. (4) on the nominal model and the true plant,
    f̂_h = G_h (m̂ ẍ_m + ĉ ẋ_m - u_m) and f̂_e = G_e (u_s - m̂ ẍ_s - ĉ ẋ_s),
    which with (1)-(2) give F̂_h = G_h (F_h + (Ẑ_m - Z_m) V_m) and
    F̂_e = G_e (F_e - (Ẑ_s - Z_s) V_s): the observer sees the model error as
    part of the force.  With nominal = true these are eqs. (34)-(35).
``smc_boundary`` (``rows_smc_boundary``)
    The linear loop the simulator runs while the switching term is inside its
    boundary layer (Remark 1, sat(S/φ) = S/φ, gain κ = K_sw/φ): the true plant
    (1)-(2) driven by (22)/(26), with the sliding variable of (16)-(17),
    (27): s·S = I, I = Ẑ V - C(...) - side·(1 - θ) F̂.  As κ → ∞ it tends to
    ``smc``.  It is what ``identify`` compares the simulation with.

Pure Python and numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mj_teleop.controllers.base import (
    MASTER,
    SLAVE,
    ControllerParams,
    ControllerSpec,
    StatePacket,
    sat,
)
from mj_teleop.controllers.linear import (
    Rows,
    common_terms,
    empty_rows,
    master_arm_row,
    master_observer_row,
    slave_arm_row,
    slave_observer_row,
)
from mj_teleop.errors import SceneError

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams


__all__ = ["check_theta", "make", "rows_smc", "rows_smc_boundary", "SlidingModeController",
           "SPEC", "theta_problem"]

def theta_problem(theta: float) -> str | None:
    """Why a θ of eqs. (14), (26) is not accepted, or None: it must lie in [0, 1).

    The one home of this bound: the scene, this controller and the analysis use it.
    """
    if 0.0 <= theta < 1.0:
        return None
    return "must be in [0, 1): the desired models (21), (28) divide by 1 - theta"


class SlidingModeController:
    """One side of the paper's SMC with the estimated force (eqs. (22)/(26), (25)/(27)).

    Args:
      K, B: position (N·m/rad) and velocity (N·m·s/rad) gains.
      theta: coefficient of the estimated force, in [0, 1).
      K_sw: switching gain K1 or K2 (N·m).
      phi: boundary-layer thickness (N·m·s), Remark 1.
      m_nom, c_nom: the nominal inertia and damping of this arm.
      dt: sample time (s).
      side: ``MASTER`` (+1: the human force enters as -θ f̂_h) or ``SLAVE``
        (-1: the environment force enters as +θ f̂_e).
      v0: initial velocity (the sliding variable starts at 0).
    """

    __slots__ = ("K", "B", "theta", "K_sw", "phi", "m_nom", "c_nom", "dt", "side", "z", "s",
                 "tau_ff", "_ff_theta", "_s_theta")
    Packet = StatePacket

    def __init__(self, K: float, B: float, theta: float, K_sw: float, phi: float,
                 m_nom: float, c_nom: float, dt: float, side: float, v0: float = 0.0):
        problem = theta_problem(theta)
        if problem:
            raise ValueError(f"theta = {theta!r}: {problem}")
        if not phi > 0:
            raise ValueError(f"phi = {phi!r}: must be > 0")
        self.K, self.B, self.theta, self.K_sw, self.phi = K, B, theta, K_sw, phi
        self.m_nom, self.c_nom, self.dt, self.side = m_nom, c_nom, dt, float(side)
        self.z = -m_nom * v0  # (23): s = z + P, P = m̂ ẋ, and s(0) = 0
        self.s = 0.0
        self.tau_ff = 0.0
        # Constants of (22)/(26) and (25)/(27), grouped as the expressions group them.
        self._ff_theta = -self.side * theta
        self._s_theta = self.side * (1.0 - theta)

    def initial_packet(self, x: float, v: float) -> tuple:
        """This side's state ``(x, v, 0)``, no force estimate yet (a ``StatePacket``'s fields)."""
        return (x, v, 0.0)  # a StatePacket's fields

    def send(self, x: float, v: float, f_hat: float) -> tuple:
        """This side's ``(x, v, f_hat)``: position, velocity and force estimate (Fig. 1)."""
        return (x, v, f_hat)  # a StatePacket's fields (a plain tuple: the hot path)

    def command(self, x: float, v: float, received: StatePacket, f_hat: float) -> tuple:
        """Eq. (22)/(26) as an impedance command; tau_ff = -side·θ f̂ - K_sw sat(s/φ)."""
        self.tau_ff = tau = self._ff_theta * f_hat - self.K_sw * sat(self.s / self.phi)
        return (self.K, self.B, received[0], received[1], tau)

    def update(self, v_new: float, u_applied: float, f_hat: float) -> None:
        """Advance the sliding variable over the step just taken (discrete (25)/(27)).

        Args:
          v_new: velocity at the step's end.
          u_applied: total control torque applied over the step.
          f_hat: the force estimate that was used in this step's command.
        """
        pd = u_applied - self.tau_ff
        # z += dt (ĉ v - PD - side (1 - θ) f̂).
        self.z += self.dt * (self.c_nom * v_new - pd - self._s_theta * f_hat)
        self.s = self.z + self.m_nom * v_new


def check_theta(params: TwoPortParams) -> None:
    """θ_m, θ_s ∈ [0, 1) (``theta_problem``, the bound's one home):
    h11 divides by 1 - θ_m, (21) and (28) by 1 - θ."""
    for key in ("theta_m", "theta_s"):
        value = getattr(params, key)
        problem = theta_problem(value)
        if problem:
            raise SceneError(f"controller.{key} = {value!r}: {problem}")


def rows_smc(s: np.ndarray, p: TwoPortParams) -> Rows:
    """Desired models (21), (28), observers (4) on the nominal model, true plant (1)-(2).

    Unknowns (F_h, U_m, F̂_h, V_s, U_s, F̂_e); inputs (V_m, F_e).
    """
    check_theta(p)
    c = common_terms(s, p)
    FH, UM, FHH, VS, US, FEH = range(6)
    M, R = empty_rows(6, s.size)
    master_arm_row(M, R, c, 0, FH, UM)  # (1)
    # (21): Ẑ_m V_m = C_m (e2 V_s - V_m) + (1 - θ_m) F̂_h
    M[:, 1, VS] = c["Cm"] * c["e2"]
    M[:, 1, FHH] = 1.0 - p.theta_m
    R[:, 1, 0] = c["Zhm"] + c["Cm"]
    master_observer_row(M, R, c, 2, FHH, UM)  # (4), (34)
    slave_arm_row(M, R, c, 3, VS, US)  # (2)
    # (28): Ẑ_s V_s = C_s (e1 V_m - V_s) - (1 - θ_s) F̂_e
    M[:, 4, VS] = c["Zhs"] + c["Cs"]
    M[:, 4, FEH] = 1.0 - p.theta_s
    R[:, 4, 0] = c["Cs"] * c["e1"]
    slave_observer_row(M, R, c, 5, FEH, US, VS)  # (35)
    return M, R, FH, VS


def rows_smc_boundary(s: np.ndarray, p: TwoPortParams) -> Rows:
    """True plant (1)-(2), controls (22), (26) with sat linear (κ = K_sw/φ), sliding
    variables (16)-(17), (27), observers (4) on the nominal model.

    Unknowns (F_h, U_m, S_m, F̂_h, V_s, U_s, S_s, F̂_e); inputs (V_m, F_e).
    """
    check_theta(p)
    c = common_terms(s, p)
    FH, UM, SM, FHH, VS, US, SS, FEH = range(8)
    M, R = empty_rows(8, s.size)
    master_arm_row(M, R, c, 0, FH, UM)  # (1)
    # (22): U_m = C_m (e2 V_s - V_m) - θ_m F̂_h - κ_m S_m
    M[:, 1, UM] = 1.0
    M[:, 1, VS] = -c["Cm"] * c["e2"]
    M[:, 1, FHH] = p.theta_m
    M[:, 1, SM] = p.kappa_m
    R[:, 1, 0] = -c["Cm"]
    # (16)-(17): s S_m = Ẑ_m V_m - C_m (e2 V_s - V_m) - (1 - θ_m) F̂_h
    M[:, 2, SM] = s
    M[:, 2, VS] = c["Cm"] * c["e2"]
    M[:, 2, FHH] = 1.0 - p.theta_m
    R[:, 2, 0] = c["Zhm"] + c["Cm"]
    master_observer_row(M, R, c, 3, FHH, UM)  # (4), (34)
    slave_arm_row(M, R, c, 4, VS, US)  # (2)
    # (26): U_s = C_s (e1 V_m - V_s) + θ_s F̂_e - κ_s S_s
    M[:, 5, US] = 1.0
    M[:, 5, VS] = c["Cs"]
    M[:, 5, FEH] = -p.theta_s
    M[:, 5, SS] = p.kappa_s
    R[:, 5, 0] = c["Cs"] * c["e1"]
    # (27): s S_s = Ẑ_s V_s - C_s (e1 V_m - V_s) + (1 - θ_s) F̂_e
    M[:, 6, SS] = s
    M[:, 6, VS] = -(c["Zhs"] + c["Cs"])
    M[:, 6, FEH] = -(1.0 - p.theta_s)
    R[:, 6, 0] = -c["Cs"] * c["e1"]
    slave_observer_row(M, R, c, 7, FEH, US, VS)  # (35)
    return M, R, FH, VS


def make(p: ControllerParams) -> tuple[SlidingModeController, SlidingModeController]:
    """The (master, slave) ``SlidingModeController`` pair: each side's K, B, θ, K_sw and
    nominal m̂, ĉ from ``p``, the shared boundary layer φ and control tick dt."""
    m, s = p.master, p.slave
    return (SlidingModeController(m.K, m.B, m.theta, m.K_sw, p.phi, m.m_nom, m.c_nom, p.dt,
                                  side=MASTER),
            SlidingModeController(s.K, s.B, s.theta, s.K_sw, p.phi, s.m_nom, s.c_nom, p.dt,
                                  side=SLAVE))


SPEC = ControllerSpec("smc", make,
                      linear_models={"smc": rows_smc, "smc_boundary": rows_smc_boundary},
                      exact_model="smc_boundary",
                      description="the paper's sliding-mode control with estimated forces, "
                                  "eqs. (14)-(28)")
