"""The plot of a sweep: a metric against a swept key, one line per value of another.

``SweepResult.plot`` hands its drawing here in one line (STYLE.md §14, §17),
as python-control's ``NyquistResponseData.plot()`` returns
``nyquist_plot(self)``.  matplotlib is imported when a plot is drawn.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mj_teleop.sweep.result import SweepResult

__all__ = ["sweep_plot"]


def sweep_plot(result: SweepResult, y: str, x: str | None = None, hue: str | None = None,
               ax: Any = None, path: str | Path | None = None) -> Any:
    """``y`` (a metric) against the key ``x``, one line per value of ``hue``.

    Draws on ``ax`` or on a new ``matplotlib.figure.Figure`` (never pyplot),
    saves a PNG to ``path`` if given, and returns the figure.  Points that
    did not finish ``ok`` are gaps.  Keys not named must have one value.
    """
    from matplotlib.figure import Figure

    keys = [k for a in result.axes for k in a.keys]
    x = x or keys[0]
    for name, k in (("x", x), ("hue", hue)):
        if k is not None and k not in keys:
            raise ValueError(f"plot {name}={k!r}: not a swept key (swept: {', '.join(keys)})")
    if y not in result.columns or y in keys:
        raise ValueError(f"plot y={y!r}: not a column of the table")
    used = {a.keys[0] for a in result.axes if x in a.keys or (hue and hue in a.keys)}
    other = [a.keys[0] for a in result.axes if a.keys[0] not in used and len(a) > 1]
    if other:
        raise ValueError(f"plot: the axes {', '.join(other)} have several values; "
                         "give them as x or hue, or sweep them out")
    fig = ax.figure if ax is not None else Figure(figsize=(6.5, 4.0))
    ax = ax if ax is not None else fig.add_subplot()
    groups: dict[Any, list[tuple[Any, float]]] = {}
    for r in result.rows:
        v = r.get(y)
        yv = float(v) if (r["status"] == "ok" and v is not None) else np.nan
        groups.setdefault(r[hue] if hue else None, []).append((r[x], yv))
    for g, pts in groups.items():
        xs, ys = zip(*pts, strict=True)
        ax.plot(xs, ys, marker="o", label=f"{hue} = {g}" if hue else None)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.grid(True, alpha=0.3)
    if hue:
        ax.legend(fontsize="small")
    if path is not None:
        from mj_teleop.files import atomic_write_bytes, png_bytes

        atomic_write_bytes(Path(path), png_bytes(fig, dpi=120))
    return fig
