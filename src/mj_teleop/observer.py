"""Disturbance observers that estimate the human and environment torques.

The paper's observer (eq. (4)) is a first-order filter of the force implied by
the dynamics, f̂' = -L f̂ + L (m ẍ + c ẋ - u).  Eqs. (5)-(7) remove the
acceleration with the auxiliary variable z = f̂ - P, dP/dt = L m ẍ:

    ż = -L z + L (c ẋ - u - P),   P = L m ẋ                              (7)

so that f̂ = L/(s + L) f (eq. (34)) and the error obeys ė = ḟ - L e (eq. (9)).
For the slave, f_e = u_s - m_s ẍ_s - c_s ẋ_s (eq. (2)), the same form with the
sign of the measured force flipped (eq. (35)): ``side`` is ``MASTER`` (+1) or ``SLAVE`` (-1),
the one flag the controllers use too (``mj_teleop.controllers.base``).

Discretisation.  The torque is held over each step (zero-order hold), and the
plant is integrated with the damping at the step's new velocity (MuJoCo's
implicit integration; a real arm's velocity loop behaves the same way at the
sample instants).  The exact ZOH discretisation of L/(s+L) is

    f̂_{k+1} = α f̂_k + (1 - α) f_k,   α = exp(-L dt)

and, with β = (1 - α)/dt (→ L as dt → 0) and z = f̂ - side·β m v, its
acceleration-free form, the discrete counterpart of (7), is

    z_{k+1} = α z_k + (1 - α) side (c v_{k+1} - u_k - β m v_k).

Given the torque actually applied over step k, f̂ is therefore exactly the
ZOH first-order low-pass of the true torque (a test checks this against
MuJoCo's contact force).  Pure Python: no MuJoCo, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ForceObserver", "ObserverParams"]


@dataclass(frozen=True)
class ObserverParams:
    """One observer's numbers: the nominal inertia m (kg·m²) and viscous coefficient c
    (N·m·s/rad) it believes, its gain L (1/s), the sample time dt (s) and ``side`` (+1
    the human torque on the master, -1 the environment torque on the slave)."""

    m: float
    c: float
    L: float
    dt: float
    side: float = 1.0


class ForceObserver:
    """The acceleration-free disturbance observer of eqs. (5)-(7).

    Args:
      m: nominal inertia the observer believes (kg·m²).
      c: nominal viscous coefficient (N·m·s/rad).
      L: observer gain (1/s), L_h or L_e.
      dt: sample time (s).
      side: +1 (``MASTER``) for the human torque on the master (f_h = m ẍ + c ẋ - u, eq. (3)),
        -1 for the environment torque on the slave (f_e = u - m ẍ - c ẋ, eq. (2)).
      v0: the arm's initial velocity (the estimate starts at 0).
    """

    __slots__ = ("m", "c", "L", "dt", "side", "alpha", "beta", "z", "f_hat", "_sb", "_k1",
                 "_k2")

    @classmethod
    def from_params(cls, p: ObserverParams, v0: float = 0.0) -> ForceObserver:
        """The observer of ``p`` (an arm starting at velocity ``v0``)."""
        return cls(p.m, p.c, p.L, p.dt, side=p.side, v0=v0)

    def __init__(self, m: float, c: float, L: float, dt: float, side: float = 1.0,
                 v0: float = 0.0):
        if m <= 0 or L <= 0 or dt <= 0:
            raise ValueError(f"need m > 0, L > 0, dt > 0; got m={m}, L={L}, dt={dt}")
        self.m, self.c, self.L, self.dt, self.side = m, c, L, dt, float(side)
        self.alpha = math.exp(-L * dt)
        self.beta = (1.0 - self.alpha) / dt
        self.z = -self.side * self.beta * m * v0  # so that f̂_0 = 0
        self.f_hat = 0.0
        # The update's constants, grouped exactly as its expression groups them.
        a = self.alpha
        self._sb = self.side * self.beta * m
        self._k1 = (1.0 - a) * self.side
        self._k2 = (1.0 - a) * self._sb

    def update(self, v_old: float, v_new: float, u: float) -> float:
        """Advance over one step; return f̂ at the step's end.

        Args:
          v_old: velocity at the start of the step.
          v_new: velocity at its end.
          u: the control torque actually applied over the step.
        """
        # Discrete eq. (7): z_{k+1} = α z_k + (1-α) side (c v_{k+1} - u_k - β m v_k).
        self.z = z = self.alpha * self.z + self._k1 * (self.c * v_new - u) - self._k2 * v_old
        # Eq. (5): f̂ = z + P, with P = side·β m v (eq. (6) integrated).
        self.f_hat = f = z + self._sb * v_new
        return f
