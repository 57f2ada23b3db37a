"""The paper's laws on every joint at once (issue 19): ``smc`` and ``pd`` over arrays.

``JointwiseController`` runs any architecture per joint, n scalar laws a side,
n Python calls a method; on a seven-joint arm at 500 Hz that is most of the
loop's time.  These are the same laws written over arrays (one entry a joint),
each expression in the scalar law's order, so joint i's numbers are the scalar
law's bit for bit (IEEE arithmetic is elementwise: ``tests/test_jointed.py``
checks the whole run against the per-joint path for identical arrays).

Their packets are those of ``JointwiseController``: one tuple of fields, each
field an array over the joints (``StatePacket``'s x, v, f_hat).

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mj_teleop.controllers.base import MASTER, SLAVE, ControllerParams, StatePacket
from mj_teleop.controllers.smc import theta_problem

__all__ = ["VECTOR_KINDS", "VectorPD", "VectorSMC", "make_vector"]


class _StateSender:
    """What smc and pd send over arrays: ``StatePacket``'s (x, v, f_hat) of every joint."""

    Packet = StatePacket
    joint_arrays = True  # a law over arrays of joints (controllers.base)
    K: np.ndarray

    def initial_packet(self, x: np.ndarray, v: np.ndarray) -> tuple:
        """``(x, v, 0)``: no force estimate yet."""
        return (x, v, np.zeros(self.K.shape))

    def send(self, x: np.ndarray, v: np.ndarray, f_hat: np.ndarray) -> tuple:
        """``(x, v, f_hat)``, every joint's (Fig. 1)."""
        return (x, v, f_hat)


class VectorPD(_StateSender):
    """``pd.PDController`` on n joints: K, B (n,) toward the received state."""

    def __init__(self, K: np.ndarray, B: np.ndarray):
        self.K, self.B = np.asarray(K, dtype=float), np.asarray(B, dtype=float)
        self.s = np.zeros(self.K.shape)
        self._zero = np.zeros(self.K.shape)

    def command(self, x: np.ndarray, v: np.ndarray, received: tuple, f_hat: np.ndarray
                ) -> tuple:
        """``(K, B, x^T, ẋ^T, 0)``."""
        return (self.K, self.B, received[0], received[1], self._zero)

    def update(self, v_new: np.ndarray, u_applied: np.ndarray, f_hat: np.ndarray) -> None:
        """Nothing: PD has no internal state."""


class VectorSMC(_StateSender):
    """``smc.SlidingModeController`` on n joints (its docstring): K, B, θ, K_sw, m̂, ĉ
    arrays (n,), φ and dt shared, ``side`` the side's flag."""

    def __init__(self, K, B, theta, K_sw, phi: float, m_nom, c_nom, dt: float, side: float):
        arr = [np.asarray(a, dtype=float) for a in (K, B, theta, K_sw, m_nom, c_nom)]
        self.K, self.B, self.theta, self.K_sw, self.m_nom, self.c_nom = arr
        for t in self.theta:
            problem = theta_problem(float(t))
            if problem:
                raise ValueError(f"theta = {float(t)!r}: {problem}")
        if not phi > 0:
            raise ValueError(f"phi = {phi!r}: must be > 0")
        self.phi, self.dt, self.side = phi, dt, float(side)
        self.z = -self.m_nom * 0.0  # (23): s = z + P, P = m̂ ẋ, s(0) = 0 at rest
        self.s = np.zeros(self.K.shape)
        self.tau_ff = np.zeros(self.K.shape)
        self._ff_theta = -self.side * self.theta
        self._s_theta = self.side * (1.0 - self.theta)

    def command(self, x: np.ndarray, v: np.ndarray, received: tuple, f_hat: np.ndarray
                ) -> tuple:
        """Eq. (22)/(26) per joint: tau_ff = -side·θ f̂ - K_sw sat(s/φ)."""
        self.tau_ff = tau = (self._ff_theta * f_hat
                             - self.K_sw * np.clip(self.s / self.phi, -1.0, 1.0))
        return (self.K, self.B, received[0], received[1], tau)

    def update(self, v_new: np.ndarray, u_applied: np.ndarray, f_hat: np.ndarray) -> None:
        """Discrete (25)/(27) per joint: z += dt (ĉ v - PD - side (1 - θ) f̂)."""
        pd = u_applied - self.tau_ff
        self.z = self.z + self.dt * (self.c_nom * v_new - pd - self._s_theta * f_hat)
        self.s = self.z + self.m_nom * v_new


#: The kinds with a law over arrays.
VECTOR_KINDS = ("smc", "pd")


def make_vector(kind: str, params: Sequence[ControllerParams]) -> tuple:
    """The (master, slave) laws of ``kind`` (``VECTOR_KINDS``) over the joints of
    ``params`` (one ``ControllerParams`` a joint, as ``make_jointwise`` takes)."""
    def side(name: str, key: str) -> np.ndarray:
        return np.array([getattr(getattr(p, name), key) for p in params])

    if kind == "pd":
        return (VectorPD(side("master", "K"), side("master", "B")),
                VectorPD(side("slave", "K"), side("slave", "B")))
    if kind != "smc":
        raise ValueError(f"no law over arrays for kind {kind!r} ({', '.join(VECTOR_KINDS)})")
    p0 = params[0]
    return tuple(VectorSMC(side(name, "K"), side(name, "B"), side(name, "theta"),
                           side(name, "K_sw"), p0.phi, side(name, "m_nom"),
                           side(name, "c_nom"), p0.dt, flag)
                 for name, flag in (("master", MASTER), ("slave", SLAVE)))
