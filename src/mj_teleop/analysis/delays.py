"""One constant delay per direction for the analysis of a varying channel (issue 10).

The analysis of section 4 is for two constant delays.  Over a varying channel
``mj-teleop analyze --delay`` takes one constant delay per direction:

  nominal  T1, T2 (the scene's [channel] T1, T2).
  mean     the mean age of the sample the receiver holds, without loss: the
           packet's mean one-way delay (T + E[jitter]; a trace's mean delay over
           the rows the run replays, lost rows left out) plus the packet period's
           sample-and-hold, (N - 1)/2 ticks.
  max      the same with the delay's largest value: T + jitter for uniform;
           T + the ``MAX_QUANTILE`` quantile for the unbounded normal, gamma and
           pareto; a trace's largest delay over the rows the run replays; plus
           the hold's N - 1 ticks.

Loss is not in these: a burst of lost packets holds a sample for as long as it
lasts.  The values are continuous (the simulator rounds each packet's delay up
to a whole tick, adding less than one).  The jitter laws are ``channel.py``'s
(``channel.DISTRIBUTIONS``).  numpy and scipy only; ``channel`` is imported
where it is used (the analysis imports no other part of the package at load).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.special import erfinv, gammaincinv

from mj_teleop.errors import SceneError
from mj_teleop.ticks import TICK_TOL

__all__ = ["channel_varies", "DELAY_CHOICES", "jitter_mean", "jitter_quantile",
           "link_delay", "MAX_QUANTILE"]

#: The delays ``analysis_delays`` can take.
DELAY_CHOICES = ("nominal", "mean", "max")
#: The quantile ``max`` takes of an unbounded jitter distribution (normal, gamma, pareto).
MAX_QUANTILE = 0.999


def jitter_mean(distribution: str, jitter: float, shape: float) -> float:
    """E[jitter] (s) of the named distribution (``DISTRIBUTIONS``); inf for a pareto
    tail of index <= 1 (its mean does not exist)."""
    if distribution == "uniform":
        return jitter / 2.0
    if distribution == "normal":  # half-normal: σ √(2/π)
        return jitter * math.sqrt(2.0 / math.pi)
    if distribution == "gamma":
        return shape * jitter
    if distribution == "pareto":  # Lomax: scale/(α - 1)
        return jitter / (shape - 1.0) if shape > 1.0 else (math.inf if jitter > 0 else 0.0)
    raise ValueError(f"unknown jitter distribution {distribution!r}")


def jitter_quantile(distribution: str, jitter: float, shape: float, q: float) -> float:
    """The q-quantile (s) of the named jitter distribution, 0 <= q < 1."""
    if distribution == "uniform":
        return q * jitter
    if distribution == "normal":  # |N(0, σ²)| <= x with probability erf(x/(σ√2))
        return jitter * math.sqrt(2.0) * float(erfinv(q))
    if distribution == "gamma":
        return jitter * float(gammaincinv(shape, q))
    if distribution == "pareto":  # invert 1 - (1 + x/scale)^(-α) = q
        return jitter * ((1.0 - q) ** (-1.0 / shape) - 1.0)
    raise ValueError(f"unknown jitter distribution {distribution!r}")


def channel_varies(links: tuple[Any, Any]) -> bool:
    """Whether either direction (``channel.LinkParams``) is not the paper's constant
    delay (``make_link`` would build a ``Link``: jitter, a trace, loss or a packet period
    above 1)."""
    return not all(link.constant for link in links)


def link_delay(link: Any, T: float, choice: str, run_end: float) -> float:
    """One direction's constant delay (s) for the analysis: ``choice`` in
    ``DELAY_CHOICES`` (see the module docstring).

    Args:
      link: the direction's ``channel.LinkParams``.
      T: its constant delay (s), as the scene states it (T1 or T2).
      run_end: the run's last control tick (s): a trace's rows beyond it are not replayed.

    Raises:
      SceneError: ``mean`` of a pareto jitter whose tail index is <= 1 (no mean); a trace
        whose replayed rows are all lost; a delay beyond ``channel.MAX_DELAY``.
    """
    from mj_teleop.channel import DIRECTION_LABELS, MAX_DELAY

    if choice not in DELAY_CHOICES:
        raise ValueError(f"delay choice {choice!r}: one of {', '.join(DELAY_CHOICES)}")
    if choice == "nominal":
        return float(T)
    hold = (link.packet_period - 1) * link.dt * (0.5 if choice == "mean" else 1.0)
    if link.model == "constant":
        out = float(T) + hold
    elif link.model == "jitter":
        dist, jit, shape = link.distribution, link.jitter, link.shape
        if choice == "mean":
            m = jitter_mean(dist, jit, shape)
            if not math.isfinite(m):
                raise SceneError(
                    f"channel.shape = {shape!r}: a pareto jitter with tail index <= 1 has no "
                    f"mean ({DIRECTION_LABELS[link.direction]}); use --delay max (the "
                    f"{MAX_QUANTILE:g} quantile) or --delay nominal")
            out = float(T) + m + hold
        else:
            out = float(T) + jitter_quantile(dist, jit, shape, 1.0 if dist == "uniform"
                                             else MAX_QUANTILE) + hold
    else:
        t, d = link.trace
        used = (t - t[0] <= run_end * (1 + TICK_TOL)) & ~np.isnan(d)
        if not used.any():
            raise SceneError(f"channel.trace ({DIRECTION_LABELS[link.direction]}): every row "
                             "the run replays is lost; no delay to analyse (use --delay "
                             "nominal)")
        out = float(np.mean(d[used]) if choice == "mean" else np.max(d[used])) + hold
    if not (math.isfinite(out) and out <= MAX_DELAY):
        raise SceneError(
            f"--delay {choice}: the {DIRECTION_LABELS[link.direction]} delay would be "
            f"{out:g} s (channel.jitter = {link.jitter!r}, channel.shape = {link.shape!r}), "
            f"beyond the {MAX_DELAY:g} s the analysis takes; use --delay nominal or a smaller "
            "jitter")
    return out
