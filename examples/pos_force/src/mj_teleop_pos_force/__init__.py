"""Position-force bilateral teleoperation, as an mj-teleop user controller.

    master:  u_m = -B_loc ẋ_m - k_f f̂_e^T             (force feedback, local damping)
    slave:   u_s = K_s (x_m^T - x_s) + B_s (ẋ_m^T - ẋ_s)   (position tracking)

f̂_e is the slave's observer estimate of the environment torque (it opposes
+x, eq. (2) of the paper), so the master is pushed back by k_f f̂_e^T: the
operator feels the wall through the estimate, delayed by T2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from mj_teleop.controllers import ControllerSpec


@dataclass(frozen=True)
class Config:
    """This architecture's own ``[controller]`` keys (validated by mj-teleop)."""

    force_gain: float = 1.0      # k_f, dimensionless
    master_damping: float = 0.5  # B_loc, N*m*s/rad

    def __post_init__(self):
        if not self.force_gain >= 0:
            raise ValueError(f"force_gain = {self.force_gain!r}: must be >= 0")
        if not self.master_damping >= 0:
            raise ValueError(f"master_damping = {self.master_damping!r}: must be >= 0")


class Packet(NamedTuple):
    x: float
    v: float
    f_hat: float


class Master:
    Packet = Packet

    def __init__(self, k_f: float, b_loc: float):
        self.k_f, self.b_loc, self.s = k_f, b_loc, 0.0

    def initial_packet(self, x, v):
        return Packet(x, v, 0.0)

    def send(self, x, v, f_hat):
        return Packet(x, v, f_hat)

    def command(self, x, v, received, f_hat):
        # K = 0, B = B_loc toward v_ref = 0, and the reflected force as feed-forward.
        return (0.0, self.b_loc, 0.0, 0.0, -self.k_f * received.f_hat)

    def update(self, v_new, u_applied, f_hat):
        pass


class Slave(Master):
    def __init__(self, K: float, B: float):
        self.K, self.B, self.s = K, B, 0.0

    def command(self, x, v, received, f_hat):
        return (self.K, self.B, received.x, received.v, 0.0)


def make(params):
    """The pair, from mj-teleop's ``ControllerParams``: each side's numbers (``params.slave.K``,
    ``.B``, ...) and this kind's own keys (``params.options``, a ``Config``)."""
    own = params.options
    return Master(own.force_gain, own.master_damping), Slave(params.slave.K, params.slave.B)


SPEC = ControllerSpec("pos_force", make, config=Config,
                      description="position-force: slave PD, master feels k_f f_e_hat")
