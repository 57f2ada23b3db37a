"""Any architecture, per joint (issue 19): n copies of one side's law, one a joint.

With the arm's gravity, Coriolis and centrifugal torques compensated from the
model, each joint i of an n-joint arm is eqs. (1)-(2) with its own nominal m_i,
c_i (coupled to the others only through the off-diagonal inertia and the
contact).  Every built-in architecture (smc, pd, four_channel, wave, tdpa) is a
per-port law over scalars, so it runs per joint unchanged: ``make_jointwise``
builds the kind's (master, slave) pair once per joint, from that joint's
``ControllerParams``, and ``JointwiseController`` drives the n of one side:

* ``send`` returns one packet holding every joint's: a tuple of the law's packet
  fields, each an array over the joints (``(x, v, f_hat)`` for smc and pd); the
  channel delays, drops or reorders all joints at once, as one network packet
  would, and ``controllers.vector``'s laws over arrays send the same layout;
* ``command`` returns the impedance command as five arrays (n,);
* ``update`` gives joint i its own velocity, applied law torque and estimate.

It is a law over arrays (``joint_arrays = True``, ``controllers.base``); ``per_joint``
makes one of a user's one-joint law, n deep copies of it, so a law written over floats
for the single-link pair runs on any arm.

Pure Python and numpy: no MuJoCo.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mj_teleop.controllers.base import Controller, ControllerParams, is_array_law

__all__ = ["JointwiseController", "make_jointwise", "per_joint"]


class JointwiseController:
    """One side of an architecture on n joints: ``sides[i]`` runs joint i.

    ``s`` is the (n,) array of the joints' logged internal variables.
    """

    joint_arrays = True  # a law over arrays of joints (controllers.base)

    def __init__(self, sides: Sequence[Controller]):
        self.sides = tuple(sides)
        self.n = len(self.sides)
        self.joint_packet = self.sides[0].Packet
        self.Packet = self.joint_packet  # its fields, each an array over the joints

    @property
    def s(self) -> np.ndarray:
        """Each joint's logged internal variable (the sliding variable for smc)."""
        return np.array([c.s for c in self.sides])

    def initial_packet(self, x: np.ndarray, v: np.ndarray) -> tuple:
        """Each joint's initial packet, field by field."""
        return _by_field([c.initial_packet(x[i], v[i]) for i, c in enumerate(self.sides)])

    def send(self, x: np.ndarray, v: np.ndarray, f_hat: np.ndarray) -> tuple:
        """Each joint's packet, in one: field by field, each an array over the joints."""
        return _by_field([c.send(x[i], v[i], f_hat[i]) for i, c in enumerate(self.sides)])

    def command(self, x: np.ndarray, v: np.ndarray, received: tuple, f_hat: np.ndarray
                ) -> tuple[np.ndarray, ...]:
        """``(K, B, x_ref, v_ref, tau_ff)``, each (n,): joint i's command from its own
        state, the packet of joint i that arrived and its own estimate."""
        rows = [c.command(x[i], v[i], c.Packet._make(f[i] for f in received), f_hat[i])
                for i, c in enumerate(self.sides)]
        return tuple(np.array(col, dtype=float) for col in zip(*rows, strict=True))

    def update(self, v_new: np.ndarray, u_applied: np.ndarray, f_hat: np.ndarray) -> None:
        """Advance each joint's law over the step just taken (its own numbers)."""
        for i, c in enumerate(self.sides):
            c.update(v_new[i], u_applied[i], f_hat[i])


def _by_field(packets: list) -> tuple:
    """n per-joint packets as one: a tuple of their fields, each an array over joints."""
    return tuple(np.array(col, dtype=float) for col in zip(*packets, strict=True))


def make_jointwise(make: Callable[[ControllerParams], tuple[Any, Any]],
                   params: Sequence[ControllerParams]
                   ) -> tuple[JointwiseController, JointwiseController]:
    """The (master, slave) pair on n joints: ``make(params[i])`` for each joint i (an
    architecture's ``ControllerSpec.make``)."""
    pairs = [make(p) for p in params]
    return (JointwiseController([p[0] for p in pairs]),
            JointwiseController([p[1] for p in pairs]))


def per_joint(pair: tuple[Any, Any], n: int, where: str) -> tuple[Any, Any]:
    """``pair`` (checked by ``check_controllers``) for an arm with ``n`` joints: a side
    that is a law over arrays as it is, a one-joint law as a ``JointwiseController`` of
    ``n`` independent copies of it (``copy.deepcopy``; the object given stays untouched),
    for n = 1 the object itself (the paper's pair, its n = 1 case, runs the law it is given).

    Raises:
      ArgumentError: ``where``, naming the side whose law cannot be deep-copied.
    """
    from mj_teleop.errors import ArgumentError

    out = []
    for side, c in zip(("master", "slave"), pair, strict=True):
        if is_array_law(c):
            out.append(c)
            continue
        try:
            # one joint: the law itself, as the single-link pair runs it
            copies = [c] if n == 1 else [copy.deepcopy(c) for _ in range(n)]
        except Exception as exc:  # whatever the object's own copying raises, named
            raise ArgumentError(
                f"{where}: the {side} ({type(c).__name__}) is a one-joint law (no "
                f"joint_arrays = True) and the arm has {n} joints, so it runs as {n} "
                f"copies (copy.deepcopy), but it cannot be copied: {type(exc).__name__}: "
                f"{exc}; make it copyable (a __deepcopy__), or write it over arrays (n,) "
                "and set joint_arrays = True") from None
        out.append(JointwiseController(copies))
    return out[0], out[1]
