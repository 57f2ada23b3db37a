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
MuJoCo's contact force).

Arms with many joints (issue 19): ``MomentumObserver``, the generalized-momentum
observer (De Luca and Mattone 2003), r = K_O (p - ∫(τ + Cᵀq̇ - g - D q̇ + r) dt),
p = M(q) q̇, which for one joint of constant m is eqs. (5)-(7).  Its discrete form
here is the same ZOH low-pass per joint, of the torque the model implies over step k,

    f̂_{k+1} = α f̂_k + (1 - α) side (M_k (v_{k+1} - v_k)/dt + h_k + D v_{k+1} - u_k),

with M_k and h_k = C(q_k, v_k) v_k + g(q_k) the inertia and bias torques at the
step's start (MuJoCo's ``mj_fullM`` and ``qfrc_bias`` after ``mj_step``), D the joint
damping taken at the new velocity as in the one-joint case.  (M_k Δv = Δp - ΔM v:
the momentum form, without the acceleration.)  For n = 1 it is ``ForceObserver``'s
recursion expanded (the z form above; a test compares them to 1e-12).  No MuJoCo, no I/O: the caller
passes M_k and h_k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mj_teleop.sums import matvec

__all__ = ["ForceObserver", "MomentumObserver", "ObserverParams"]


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


class MomentumObserver:
    """The generalized-momentum disturbance observer for n joints (module docstring).

    Args:
      c: each joint's viscous coefficient (N·m·s/rad), shape (n,).
      L: the observer gain (1/s), one for all joints or one a joint.
      dt: sample time (s).
      side: +1 for a torque on the master (the human's), -1 for the environment's on the
        slave (the sign convention of eq. (2), as ``ForceObserver``).

    ``f_hat`` (n,) starts at 0.
    """

    def __init__(self, c: np.ndarray, L: float | np.ndarray, dt: float, side: float = 1.0):
        c = np.asarray(c, dtype=float)
        L = np.broadcast_to(np.asarray(L, dtype=float), c.shape)
        if c.ndim != 1 or not np.all(L > 0) or dt <= 0:
            raise ValueError(f"need c of shape (n,), L > 0, dt > 0; got c={c}, L={L}, dt={dt}")
        self.c, self.L, self.dt, self.side = c, L, dt, float(side)
        self.alpha = np.exp(-L * dt)
        self.f_hat = np.zeros_like(c)

    def update(self, M: np.ndarray, h: np.ndarray, v_old: np.ndarray, v_new: np.ndarray,
               u: np.ndarray) -> np.ndarray:
        """Advance over one step; return f̂ (n,) at the step's end.

        Args:
          M: the inertia matrix at the step's start (n, n).
          h: the bias torques there, Coriolis/centrifugal and gravity (n,).
          v_old, v_new: the joint velocities at the step's start and end (n,).
          u: the torques actually applied over the step (n,).
        """
        implied = matvec(M, (v_new - v_old) / self.dt) + h + self.c * v_new - u
        self.f_hat = self.alpha * self.f_hat + (1.0 - self.alpha) * (self.side * implied)
        return self.f_hat
