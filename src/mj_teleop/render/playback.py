"""Playback: which state each frame of a video shows (numpy only).

Frame k shows sim time k / fps.  The trajectory is sampled on the grid
t_i = i dt, and k / fps is in general not on it (dt = 1 ms, fps = 30:
33.33 ms), so every drawn quantity is interpolated linearly between the two
neighbouring ticks (``sample``); where k / fps is a tick, the sample is that
tick's value exactly.  The channel delays are held from the last tick
instead (``sample_held``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from fractions import Fraction

import numpy as np

from mj_teleop.trajectory import Trajectory

__all__ = [
    "HELD_COLUMNS",
    "PLAYBACK_COLUMNS",
    "fps_fraction",
    "frame_states",
    "frame_times",
    "sample",
    "sample_held",
]

#: The columns playback reads (interpolated per frame).
PLAYBACK_COLUMNS = ("x_m", "x_s", "x_m_T", "x_s_T", "wall_x", "f_e")

#: The caption's channel delays: held from the last tick at or before the frame's time
#: (an age is a sawtooth; interpolating it would show delays no sample had).
HELD_COLUMNS = ("delay_m2s", "delay_s2m")


def fps_fraction(fps: float) -> Fraction:
    """``fps`` as an exact fraction (30 -> 30, 29.97 -> 2997/100)."""
    return Fraction(str(fps)).limit_denominator(1_000_000)


def frame_times(traj: Trajectory, fps: float) -> np.ndarray:
    """Sim times k / fps of the frames, k = 0, 1, ... up to the last tick (inclusive)."""
    t = traj["t"]
    if len(t) == 0:
        return np.zeros(0)
    rate = fps_fraction(fps)
    # floor(t_last * fps) with a nano-tick of slack so a frame exactly on the last tick counts.
    n = int(math.floor(float(t[-1]) * float(rate) + 1e-9)) + 1
    k = np.arange(n)
    return k * (rate.denominator / rate.numerator)


def sample(traj: Trajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    """``PLAYBACK_COLUMNS`` at ``times``, linear between ticks, exact on them."""
    t = traj["t"]
    return {c: np.interp(times, t, traj[c]) for c in PLAYBACK_COLUMNS}


def sample_held(traj: Trajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    """``HELD_COLUMNS`` at ``times``: each the value of the last tick at or before it."""
    t = traj["t"]
    i = np.clip(np.searchsorted(t, times + 1e-6 * traj.dt, side="right") - 1,
                0, max(len(t) - 1, 0))
    return {c: np.asarray(traj[c])[i] for c in HELD_COLUMNS}


def frame_states(traj: Trajectory, fps: float) -> Iterator[tuple]:
    """Each frame's arguments to ``FrameRenderer.render``: ``(t, x_m, x_s, x_m_T, x_s_T,
    wall_x, f_e, delay_m2s, delay_s2m, energy)``, the last the channel energy of
    ``metrics.channel_energy`` interpolated like the columns."""
    from mj_teleop.metrics import channel_energy

    times = frame_times(traj, fps)
    s = sample(traj, times)
    h = sample_held(traj, times)
    energy = np.interp(times, traj["t"], channel_energy(traj)) if len(times) else times
    for k, t in enumerate(times):
        yield (float(t), s["x_m"][k], s["x_s"][k], s["x_m_T"][k], s["x_s_T"][k],
               s["wall_x"][k], s["f_e"][k], float(h["delay_m2s"][k]),
               float(h["delay_s2m"][k]), float(energy[k]))
