"""The plot of a run: position tracking, force reflection and force estimation on one time axis.

The layout is the paper's Figs. 7-8 (a: position tracking, b: force
reflection) and Fig. 10 (a: human, b: environment force estimation), one
panel each, sharing the time axis, with the contact interval(s) shaded:

    (a) x_m, x_s and the delayed counterparts x_m^T (at the slave), x_s^T (at the master)
    (b) f_h and f_e                                 force reflection, eqs. (21), (28)
    (c) f̂_h against f_h                            the master observer, eqs. (5)-(7)
    (d) f̂_e against f_e                            the slave observer

``plot_run`` draws on a ``matplotlib.figure.Figure`` (its own, or the
caller's) through the Agg canvas: no pyplot, no global backend switch
(STYLE.md §14).  ``write_plot`` writes the PNG atomically, with the PNG's
"Software" text chunk left out, so the same run gives the same bytes.

Drawing 20 000 ticks per line costs more than the picture can show, so each
line is decimated for drawing to the minimum and the maximum of every pixel
column (``decimate_minmax``), in the order they occur: every peak stays.
The video's split layout (render.py) draws these panels once and moves a
cursor over them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.files import atomic_write_bytes
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

__all__ = ["CONTACT_RGBA", "contact_spans", "decimate_minmax", "DPI", "PANELS", "PLOT_NAME",
           "plot_run", "rgb_array", "write_plot"]

#: Size and resolution of ``plot.png``: 7.5 x 9 in at 120 dpi is 900 x 1080 pixels.
FIGSIZE = (7.5, 9.0)
DPI = 120
PLOT_NAME = "plot.png"
#: The line colours: the master's and the slave's as in the video, true against estimate.
MASTER, SLAVE = "#3373cc", "#d96626"
CONTACT_RGBA = (0.45, 0.70, 0.45, 0.22)  # the wall's green, faint
#: A panel spans at least this share of the largest value of its unit over the run.
MIN_SPAN = 0.05
#: (column, label, colour, line style) per panel; the panel titles follow the paper's figures.
PANELS: tuple[tuple[str, str, tuple[tuple[str, str, str, str], ...]], ...] = (
    ("position tracking", "angle (rad)", (
        ("x_m", r"$x_m$", MASTER, "-"), ("x_s", r"$x_s$", SLAVE, "-"),
        ("x_m_T", r"$x_m^T$ (at the slave)", MASTER, ":"),
        ("x_s_T", r"$x_s^T$ (at the master)", SLAVE, ":"))),
    ("force reflection", "torque (N·m)", (
        ("f_h", r"$f_h$", MASTER, "-"), ("f_e", r"$f_e$", SLAVE, "-"))),
    ("human force estimation", "torque (N·m)", (
        ("f_h", r"$f_h$", MASTER, "-"), ("f_h_hat", r"$\hat f_h$", "black", "--"))),
    ("environment force estimation", "torque (N·m)", (
        ("f_e", r"$f_e$", SLAVE, "-"), ("f_e_hat", r"$\hat f_e$", "black", "--"))),
)


def decimate_minmax(t: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced to each bin's minimum and maximum, in time order.

    The samples are split into ``bins`` runs of equal length (the last one
    padded with its own last sample); each run contributes its smallest and
    its largest sample, at their own times, the earlier first.  So every
    local extreme that a pixel column can show is kept, and a line drawn
    through the result covers the same pixels as the full one.  Short
    inputs (``len(t) <= 2 * bins``) are returned unchanged.
    """
    n = len(t)
    if n <= 2 * bins:
        return t, y
    size = -(-n // bins)
    pad = size * bins - n
    idx = np.arange(size * bins).reshape(bins, size)
    idx = np.minimum(idx, n - 1) if pad else idx
    block = y[idx]
    lo = idx[np.arange(bins), np.argmin(block, axis=1)]
    hi = idx[np.arange(bins), np.argmax(block, axis=1)]
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    keep = np.stack([first, second], axis=1).ravel()
    return t[keep], y[keep]


def contact_spans(t: np.ndarray, contact: np.ndarray) -> list[tuple[float, float]]:
    """The intervals ``[t_on, t_off)`` of the run in contact (``t_off``: the first tick out)."""
    c = np.asarray(contact, dtype=bool)
    if not c.any():
        return []
    edges = np.diff(c.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    stops = list(np.flatnonzero(edges == -1) + 1)
    if c[0]:
        starts.insert(0, 0)
    if c[-1]:
        stops.append(len(c) - 1)
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, stops, strict=True)]


def _title(scene: Scene, name: str | None = None) -> str:
    c, ch = scene.controller, scene.channel
    theta = "" if c.kind == "pd" else f", θ = {c.theta_m:g}/{c.theta_s:g}"
    return f"{name or scene.name}: {c.kind}{theta}, T1 = {ch.T1:g} s, T2 = {ch.T2:g} s"


def plot_run(traj: Trajectory, scene: Scene, fig: Any = None, *, ncols: int = 1,
             fontsize: float = 9.0, title: bool = True, name: str | None = None) -> Any:
    """Draw the four panels of a run on ``fig`` (a new ``Figure`` if None) and return it.

    Args:
      traj: the run.
      scene: the scene that made it (the title names controller, θ and delays).
      fig: a ``matplotlib.figure.Figure`` to draw on (it is cleared), or None.
      ncols: 1 stacks the panels (``plot.png``); 2 puts them in a 2 x 2 grid
        (the video's split layout).
      fontsize: the text size, in points.
      title: whether to put the scene, controller and delays above the panels.
      name: the name the title gives the run, instead of ``scene.name`` (a scene read
        back from a run folder is called after its file, "scene").

    Shaded: the ticks in contact (the ``contact`` column).  All panels share
    the time axis, from the first to the last tick.
    """
    from matplotlib.figure import Figure

    if fig is None:
        fig = Figure(figsize=FIGSIZE, dpi=DPI)
    fig.clear()
    nrows = -(-len(PANELS) // ncols)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    t = traj["t"]
    width_px = fig.get_figwidth() * fig.dpi / ncols
    bins = max(16, int(width_px))
    spans = contact_spans(t, traj["contact"]) if len(t) else []
    # A panel whose lines are flat to within MIN_SPAN of the run's scale for that unit (f_e and
    # its estimate in free motion: 0 and 1e-17 noise) is drawn flat, not blown up to the noise.
    scale: dict[str, float] = {}
    for _, unit, lines in PANELS:
        for col, *_ in lines:
            peak = float(np.max(np.abs(traj[col]))) if len(t) else 0.0
            scale[unit] = max(scale.get(unit, 0.0), peak)
    for ax, (panel, ylabel, lines) in zip(axes, PANELS, strict=True):
        for a, b in spans:
            ax.axvspan(a, b, color=CONTACT_RGBA, lw=0)
        lo, hi = math.inf, -math.inf
        for col, label, colour, style in lines:
            td, yd = decimate_minmax(t, traj[col], bins)
            ax.plot(td, yd, style, color=colour, lw=1.0, label=label)
            if len(yd):
                lo, hi = min(lo, float(yd.min())), max(hi, float(yd.max()))
        floor = MIN_SPAN * (scale[ylabel] or 1.0)
        if hi - lo < floor:
            mid = 0.5 * (lo + hi) if hi >= lo else 0.0
            ax.set_ylim(mid - floor, mid + floor)
        ax.ticklabel_format(axis="y", useOffset=False)
        # A text, not set_title: a title re-measures the axes' ticks to keep clear of them.
        ax.text(0.0, 1.0 + 0.25 * fontsize / 72 / (fig.get_figheight() / nrows), panel,
                transform=ax.transAxes, fontsize=fontsize, ha="left", va="bottom")
        ax.set_ylabel(ylabel, fontsize=fontsize)
        ax.tick_params(labelsize=fontsize * 0.9)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(fontsize=fontsize * 0.85, loc="lower right", bbox_to_anchor=(1.0, 1.0),
                  ncols=len(lines), frameon=False, handlelength=1.6, columnspacing=1.0,
                  borderaxespad=0.0, borderpad=0.1)
        ax.margins(x=0)
    if len(t) > 1:
        axes[0].set_xlim(float(t[0]), float(t[-1]))
    for ax in axes[-ncols:]:
        ax.set_xlabel("t (s)", fontsize=fontsize)
    if spans:
        axes[-1].annotate("shaded: in contact", xy=(1.0, 0.0), xycoords="axes fraction",
                          xytext=(0, -2.6 * fontsize), textcoords="offset points",
                          ha="right", fontsize=fontsize * 0.85, color="0.35",
                          annotation_clip=False)
    if title:
        fig.suptitle(_title(scene, name), fontsize=fontsize * 1.1,
                     y=1.0 - 0.35 * fontsize / 72 / fig.get_figheight(), va="top")
    _fixed_layout(fig, fontsize, ncols, title)
    return fig


def _fixed_layout(fig: Any, fontsize: float, ncols: int, title: bool) -> None:
    """Margins from the font size, in inches (a layout engine costs more than the drawing)."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    em = fontsize / 72.0
    fig.subplots_adjust(left=5.6 * em / w, right=1.0 - 1.2 * em / w,
                        bottom=3.6 * em / h, top=1.0 - (4.0 if title else 2.4) * em / h,
                        hspace=3.4 * em / (h / (-(-len(PANELS) // ncols))),
                        wspace=(7.0 * em / (w / ncols)) if ncols > 1 else 0.2)


def rgb_array(fig: Any) -> np.ndarray:
    """The figure drawn by Agg as an (H, W, 3) uint8 array, top row first."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def write_plot(traj: Trajectory, scene: Scene, path: str | Path, name: str | None = None) -> Path:
    """Draw ``plot_run`` to a PNG at ``path`` (temporary file, then rename). Returns the path."""
    path = Path(path)
    from mj_teleop.files import png_bytes

    atomic_write_bytes(path, png_bytes(plot_run(traj, scene, name=name)))
    return path


# ---------------------------------------------------------------------------
# mj-teleop plot RUN_DIR
# ---------------------------------------------------------------------------
