"""Numbers that summarise a run, each one a user can recompute from ``trajectory.npz``.

    pos_err_rms_free          rms(x_m - x_s) over ticks without contact (rad)
    pos_err_rms_contact       rms(x_m - x_s) over ticks in contact (rad)
    f_h_est_err_rms           rms(f_h - f̂_h) over the run (N·m), eqs. (8), (13)
    f_e_est_err_rms           rms(f_e - f̂_e) over the run (N·m)
    force_reflection_err_rms  rms(f_h - f_e) over ticks in contact (N·m): the
                              desired models (21), (28) give f_e = f_h in steady contact
    contact_fraction          fraction of ticks in contact
    f_e_peak                  max |f_e| (N·m)
    x_s_max                   max x_s (rad)
    pos_err_final, f_h_final, f_e_final    the last tick's x_m - x_s, f_h, f_e

A metric over an empty set of ticks (no contact) is ``None`` (JSON null).
Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

from mj_teleop.trajectory import Trajectory


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def compute(traj: Trajectory) -> dict[str, float | None]:
    """The metrics of a run (see the module docstring for definitions)."""
    return {k: (v + 0.0 if v is not None else None) for k, v in _compute(traj).items()}


def _compute(traj: Trajectory) -> dict[str, float | None]:
    c = traj["contact"].astype(bool)
    err = traj["x_m"] - traj["x_s"]
    n = len(traj)
    return {
        "pos_err_rms_free": _rms(err[~c]),
        "pos_err_rms_contact": _rms(err[c]),
        "f_h_est_err_rms": _rms(traj["f_h"] - traj["f_h_hat"]),
        "f_e_est_err_rms": _rms(traj["f_e"] - traj["f_e_hat"]),
        "force_reflection_err_rms": _rms((traj["f_h"] - traj["f_e"])[c]),
        "contact_fraction": float(np.mean(c)) if n else 0.0,
        "f_e_peak": float(np.max(np.abs(traj["f_e"]))) if n else 0.0,
        "x_s_max": float(np.max(traj["x_s"])) if n else 0.0,
        "pos_err_final": float(err[-1]) if n else None,
        "f_h_final": float(traj["f_h"][-1]) if n else None,
        "f_e_final": float(traj["f_e"][-1]) if n else None,
    }


def summary_table(metrics: dict[str, float | None]) -> str:
    """A short aligned table for stdout."""
    width = max(len(k) for k in metrics)
    lines = []
    for k, v in metrics.items():
        if v is None:
            text = "-"
        elif isinstance(v, float) and (v == 0 or 1e-3 <= abs(v) < 1e4):
            text = f"{v:.6f}"
        elif isinstance(v, float) and math.isfinite(v):
            text = f"{v:.4e}"
        else:
            text = str(v)
        lines.append(f"  {k:<{width}}  {text}")
    return "\n".join(lines)
