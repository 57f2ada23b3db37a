"""Stability maps: Llewellyn's verdict over a grid of two of the two-port's numbers.

The grid's points are given as a function from (x, y) to ``TwoPortParams``;
``mj_teleop.scene.analysis.stability_map`` makes it from two scene keys (and
their aliases: ``controller.theta`` sets θ_m and θ_s, ...).  Pure numpy;
``StabilityMap.plot`` imports matplotlib when called.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.analysis.llewellyn import analyze_stability
from mj_teleop.analysis.twoport import TwoPortParams

__all__ = ["StabilityMap", "stability_map"]


@dataclass(frozen=True)
class StabilityMap:
    """Llewellyn's verdict over a grid of two scene keys; arrays are (ny, nx) (frozen)."""

    model: str
    x_key: str
    x: np.ndarray
    y_key: str
    y: np.ndarray
    w: np.ndarray
    stable: np.ndarray
    min_eta: np.ndarray
    min_re_h11: np.ndarray
    min_re_h22: np.ndarray
    rhp: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        """The grid and its verdicts, as ``map.npz`` stores them."""
        return {"x": self.x, "y": self.y, "w": self.w, "stable": self.stable,
                "min_eta": self.min_eta, "min_re_h11": self.min_re_h11,
                "min_re_h22": self.min_re_h22, "rhp_poles": self.rhp,
                "x_key": np.array(self.x_key), "y_key": np.array(self.y_key),
                "model": np.array(self.model)}

    def plot(self, fig: Any = None) -> Any:
        """Draw the absolutely-stable region (green) on a ``matplotlib.figure.Figure``
        (default: a new one, made without pyplot) and return the figure."""
        from matplotlib.colors import ListedColormap

        from mj_teleop.analysis._io import new_figure

        fig = new_figure((6.5, 5)) if fig is None else fig
        ax = fig.subplots()
        ax.pcolormesh(self.x, self.y, self.stable.astype(float), shading="nearest",
                      cmap=ListedColormap(["#f4c7c3", "#b7e1cd"]), vmin=0, vmax=1)
        ax.set_xlabel(self.x_key)
        ax.set_ylabel(self.y_key)
        lo, hi = float(self.w[0]), float(self.w[-1])
        ax.set_title(f"Absolutely stable (green) over {lo:g}-{hi:g} rad/s, {self.model}",
                     fontsize=10)
        fig.tight_layout()
        return fig

    def save(self, folder: str | Path) -> list[Path]:
        """Write ``map.npz`` (``arrays``) and ``map.png`` (``plot``) into ``folder``."""
        from mj_teleop.analysis._io import DPI, output_folder
        from mj_teleop.files import atomic_write_bytes, npz_bytes, png_bytes

        out = output_folder(folder)
        paths = [out / "map.npz", out / "map.png"]
        atomic_write_bytes(paths[0], npz_bytes(self.arrays()))
        atomic_write_bytes(paths[1], png_bytes(self.plot(), DPI))
        return paths


def stability_map(params_at: Callable[[float, float], TwoPortParams], x_key: str,
                  x: np.ndarray, y_key: str, y: np.ndarray, w: np.ndarray,
                  model: str = "smc") -> StabilityMap:
    """``analyze_stability`` at every (x, y) of the grid (each vectorised over ω).

    ``params_at(xv, yv)``: the two-port's numbers at a point (``x_key``, ``y_key`` name
    the axes; ``mj_teleop.scene.analysis.stability_map`` maps a scene's keys).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    shape = (y.size, x.size)
    stable = np.zeros(shape, dtype=bool)
    rhp = np.zeros(shape, dtype=bool)
    min_eta, min11, min22 = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    for iy, yv in enumerate(y):
        for ix, xv in enumerate(x):
            res = analyze_stability(params_at(float(xv), float(yv)), w, model)
            stable[iy, ix] = res.absolutely_stable is True  # undetermined: not shown stable
            rhp[iy, ix] = bool(res.rhp_poles)
            min_eta[iy, ix], min11[iy, ix], min22[iy, ix] = (res.min_eta, res.min_re_h11,
                                                             res.min_re_h22)
    return StabilityMap(model, x_key, x, y_key, y, np.asarray(w), stable, min_eta, min11,
                        min22, rhp)

