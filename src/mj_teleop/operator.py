"""The human operator: a torque profile on the master, or an impedance tracking an intent.

    force:      f_h(t) = profile(t)                                  (N·m)
    impedance:  f_h = K_h (x_d(t) - x_m) - B_h ẋ_m,  x_d(t) = profile(t)  (rad)

Profiles are evaluated for the whole run at once (``profile_values``,
``hand_commands``), so the control loop only indexes an array.  In the
simulator the impedance operator's -K_h x_m - B_h ẋ_m part is integrated
implicitly like the controllers' (the human's hand is an actuator, plant.py).
Built from ``OperatorParams`` (``mj_teleop.scene.blocks.operator_params(scene)`` makes
one from a scene's ``[human]``).  Pure numpy (scipy for the chirp).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["OperatorParams", "hand_commands", "multisine_phases", "profile_values"]


@dataclass(frozen=True)
class OperatorParams:
    """The operator: ``kind`` "force" (the profile is f_h(t), N·m) or "impedance" (the
    profile is the intended angle x_d(t), rad, and f_h = K_h (x_d - x_m) - B_h ẋ_m), and
    the profile with its keys (the scene's ``[human]`` section lists them).  ``trace``:
    the (t, value) arrays of a ``trace`` profile.  No defaults: a scene's ``[human]``
    (``scene.schema.HumanConfig``) is where a default lives."""

    kind: str
    profile: str
    value: float
    t_start: float
    rise: float
    t_stop: float
    amplitude: float
    frequency: float
    offset: float
    phase: float
    frequencies: tuple[float, ...]
    f0: float
    f1: float
    t1: float
    K_h: float
    B_h: float
    trace: tuple[np.ndarray, np.ndarray] | None = field(default=None, compare=False,
                                                        repr=False)


def hand_commands(op: OperatorParams, t: np.ndarray, seed: int = 0) -> np.ndarray:
    """The human hand actuator's ctrl at the times ``t``: f_h(t), or K_h x_d(t) for an
    impedance (its -K_h x_m - B_h ẋ_m is the actuator's bias)."""
    values = profile_values(op, t, seed=seed, trace=op.trace)
    return op.K_h * values if op.kind == "impedance" else values


def multisine_phases(n: int, seed: int) -> np.ndarray:
    """Random phases for an n-component multisine, fixed by the scene's seed."""
    return np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, size=n)


def profile_values(human: OperatorParams, t: np.ndarray, seed: int = 0,
                   trace: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The human profile (torque, or intended angle) at the times ``t``.

    Args:
      human: the operator's parameters (or a scene's ``[human]``, which has their keys).
      t: sample times (s).
      seed: the scene's seed (multisine phases).
      trace: the (t, value) arrays of a ``trace`` profile (linear
        interpolation, held at the ends).
    """
    h = human
    t = np.asarray(t, dtype=float)
    if h.profile == "constant":
        return np.full_like(t, h.value)
    if h.profile == "step":
        return np.where(t >= h.t_start, h.value, 0.0)
    if h.profile == "ramp":
        up = np.clip((t - h.t_start) / h.rise, 0.0, 1.0) if h.rise > 0 else (t >= h.t_start) * 1.0
        if h.t_stop >= 0:
            down = (np.clip(1.0 - (t - h.t_stop) / h.rise, 0.0, 1.0) if h.rise > 0
                    else (t < h.t_stop) * 1.0)
            up = np.minimum(up, down)
        return h.value * up
    if h.profile == "sine":
        return h.offset + h.amplitude * np.sin(2.0 * np.pi * h.frequency * t + h.phase)
    if h.profile == "multisine":
        f = np.asarray(h.frequencies)
        ph = multisine_phases(len(f), seed)
        return h.offset + h.amplitude * np.sin(2.0 * np.pi * f[None, :] * t[:, None]
                                               + ph[None, :]).sum(axis=1)
    if h.profile == "chirp":
        from scipy.signal import chirp

        return h.offset + h.amplitude * chirp(t, f0=h.f0, t1=h.t1, f1=h.f1, method="linear",
                                              phi=-90.0)
    if h.profile == "trace":
        if trace is None:
            raise ValueError("a trace profile needs the trace's (t, value) arrays")
        return np.interp(t, trace[0], trace[1])
    raise ValueError(f"unknown profile {h.profile!r}")  # scene.py validates first
