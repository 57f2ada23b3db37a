"""The master and slave controllers: the paper's SMC (eqs. 14-28) and the PD comparison.

Each controller produces, at every tick, an *impedance command*

    u = K (x_ref - x) + B (v_ref - v) + tau_ff

with x_ref, v_ref the delayed remote position and velocity.  This is the
form joint-impedance motor drivers accept on real arms; in the simulator the
local -K x - B v part is integrated implicitly by MuJoCo (plant.py), which is
what keeps the paper's stiff gains (B/m ≈ 2.5e5 1/s) stable at 1 kHz.

SMC, master (eqs. 22, 16-17, 23-25) and slave (eqs. 26-27):

    u_m = K_m (x_s^T - x_m) + B_m (ẋ_s^T - ẋ_m) - θ_m f̂_h - K1 sat(s1/φ)      (22)
    u_s = K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s) + θ_s f̂_e - K2 sat(s2/φ)      (26)
    ż1 = ĉ_m ẋ_m - [K_m (x_s^T - x_m) + B_m (ẋ_s^T - ẋ_m)] - (1 - θ_m) f̂_h,
    s1 = z1 + m̂_m ẋ_m                                                         (25)
    ż2 = ĉ_s ẋ_s - [K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s)] + (1 - θ_s) f̂_e,
    s2 = z2 + m̂_s ẋ_s                                              (27, same form)

so that ṡ1 = I_m (17) and, on the true plant, ṡ1 = e_h - K1 sat(s1/φ) and
ṡ2 = -e_e - K2 sat(s2/φ).  (The paper's (18) writes ṡ1 + e_h + K1 sgn = 0;
substituting (15) into (17) gives +e_h.  The sliding condition (20) is the
same either way.)  On the sliding surface the desired models (21), (28) hold.

The bracketed PD part is taken as applied over the step, u - tau_ff, so the
update uses the damping at the step's new velocity exactly as the plant did.
Pure Python: no MuJoCo, no I/O.
"""

from __future__ import annotations


def sat(y: float) -> float:
    """The saturation of Remark 1: sat(y) = y for |y| <= 1, sgn(y) beyond."""
    return 1.0 if y > 1.0 else -1.0 if y < -1.0 else y


class SlidingModeController:
    """One side of the paper's SMC with the estimated force (eqs. 22/26, 25/27).

    Args:
      K, B: position (N·m/rad) and velocity (N·m·s/rad) gains.
      theta: coefficient of the estimated force, in [0, 1).
      K_sw: switching gain K1 or K2 (N·m).
      phi: boundary-layer thickness (N·m·s), Remark 1.
      m_nom, c_nom: the nominal inertia and damping of this arm.
      dt: sample time (s).
      side: +1 for the master (the human force enters as -θ f̂_h),
        -1 for the slave (the environment force enters as +θ f̂_e).
      v0: initial velocity (the sliding variable starts at 0).
    """

    __slots__ = ("K", "B", "theta", "K_sw", "phi", "m_nom", "c_nom", "dt", "side", "z", "s",
                 "tau_ff")
    kind = "smc"

    def __init__(self, K: float, B: float, theta: float, K_sw: float, phi: float,
                 m_nom: float, c_nom: float, dt: float, side: float, v0: float = 0.0):
        if not 0.0 <= theta < 1.0:
            raise ValueError(f"theta must be in [0, 1), got {theta}")
        if phi <= 0:
            raise ValueError(f"phi must be > 0, got {phi}")
        self.K, self.B, self.theta, self.K_sw, self.phi = K, B, theta, K_sw, phi
        self.m_nom, self.c_nom, self.dt, self.side = m_nom, c_nom, dt, float(side)
        self.z = -m_nom * v0  # (23): s = z + P, P = m̂ ẋ, and s(0) = 0
        self.s = 0.0
        self.tau_ff = 0.0

    def command(self, f_hat: float) -> float:
        """The feed-forward torque of (22)/(26): -side·θ f̂ - K_sw sat(s/φ).

        The PD part K (x_ref - x) + B (v_ref - v) is added by the caller (or
        by the implicit actuator), with x_ref, v_ref the delayed remote state.
        """
        self.tau_ff = -self.side * self.theta * f_hat - self.K_sw * sat(self.s / self.phi)
        return self.tau_ff

    def update(self, v_new: float, u_applied: float, f_hat: float) -> float:
        """Advance the sliding variable over the step just taken; return s.

        Args:
          v_new: velocity at the step's end.
          u_applied: total control torque applied over the step.
          f_hat: the force estimate that was used in this step's command.
        """
        pd = u_applied - self.tau_ff
        # Discrete (25)/(27): z += dt (ĉ v - PD - side (1 - θ) f̂).
        self.z += self.dt * (self.c_nom * v_new - pd - self.side * (1.0 - self.theta) * f_hat)
        self.s = self.z + self.m_nom * v_new
        return self.s


class PDController:
    """The paper's comparison without estimated forces (Fig. 7):

        u = K (x^T - x) + B (ẋ^T - ẋ)

    Same interface as ``SlidingModeController``; tau_ff and s stay 0.
    """

    __slots__ = ("K", "B", "s", "tau_ff")
    kind = "pd"

    def __init__(self, K: float, B: float):
        self.K, self.B = K, B
        self.s = 0.0
        self.tau_ff = 0.0

    def command(self, f_hat: float) -> float:
        return 0.0

    def update(self, v_new: float, u_applied: float, f_hat: float) -> float:
        return 0.0
