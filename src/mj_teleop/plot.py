"""The plot of a run: position tracking, force reflection and force estimation on one time axis.

The layout is the paper's Figs. 7-8 (a: position tracking, b: force
reflection) and Fig. 10 (a: human, b: environment force estimation), one
panel each, sharing the time axis, with the contact interval(s) shaded:

    (a) x_m, x_s and the delayed counterparts x_m^T (at the slave), x_s^T (at the master)
    (b) f_h and f_e                                 force reflection, eqs. (21), (28)
    (c) f̂_h against f_h                            the master observer, eqs. (5)-(7)
    (d) f̂_e against f_e                            the slave observer

A run of arms with many joints (``traj.joints`` > 1: the per-joint columns are
(ticks, n)) has the same four panels with one line per joint, the colour
naming the joint (``JOINT_COLOURS``, "joint i" in the figure's legend) and the
line style the signal (each panel's legend), and a fifth panel:

    (e) |f_tip_h| and |f_tip_e|                    the forces at the tips (N): the
                                                   operator's at the master's, the
                                                   wall's on the slave

A run coupled in task space (issue 32, ``trajectory.TASK_COLUMNS``) draws the tool
points instead, a line an axis (the colour naming it, "x", "z" in the legend):

    (a) y_m, p_s, x_m^T                            the master's tool in the slave's
                                                   coordinates, the slave's, and the
                                                   target the slave holds (m, from
                                                   the slave tool's start)
    (b) F_h and κ F_e                              force reflection at the tools (N)
    (c) F̂_h against F_h                            the master's tool estimate, J⁺ᵀ f̂_h
    (d) F̂_e against F_e                            the slave's, J⁺ᵀ f̂_e
    (e) σ_min of each tool Jacobian                near a singularity (m/rad)

with F_h, F_e the operator's force at the master's tool and the wall's force on the
slave (``f_tip_h``, ``f_tip_e`` along the axes) and κ the force scale.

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

__all__ = ["CONTACT_RGBA", "contact_spans", "decimate_minmax", "DPI", "JOINT_COLOURS",
           "JOINT_PANELS", "PANELS", "PLOT_NAME", "TASK_PANELS", "plot_run", "rgb_array",
           "write_plot"]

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

#: A run of arms with many joints: the figure's size (one panel more) and each joint's
#: colour (joint i: ``JOINT_COLOURS[i % len]``; the signal is the line style).
JOINT_FIGSIZE = (7.5, 10.8)
JOINT_COLOURS = ("#1b9e77", "#7570b3", "#d95f02", "#e7298a", "#66a61e", "#e6ab02",
                 "#a6761d", "#666666")
#: Its panels: ``PANELS`` with a style for each signal, then the forces at the tips
#: (columns of |·| over the three axes, ``TIP_COLUMNS``).
JOINT_PANELS: tuple[tuple[str, str, tuple[tuple[str, str, str, str], ...]], ...] = (
    ("position tracking", "angle (rad)", (
        ("x_m", r"$x_m$", "0.2", "-"), ("x_s", r"$x_s$", "0.2", "--"),
        ("x_m_T", r"$x_m^T$", "0.2", ":"), ("x_s_T", r"$x_s^T$", "0.2", "-."))),
    ("force reflection", "torque (N·m)", (
        ("f_h", r"$f_h$", "0.2", "-"), ("f_e", r"$f_e$", "0.2", "--"))),
    ("human force estimation", "torque (N·m)", (
        ("f_h", r"$f_h$", "0.2", "-"), ("f_h_hat", r"$\hat f_h$", "0.2", ":"))),
    ("environment force estimation", "torque (N·m)", (
        ("f_e", r"$f_e$", "0.2", "--"), ("f_e_hat", r"$\hat f_e$", "0.2", ":"))),
    ("forces at the tips", "force (N)", (
        ("f_tip_h", r"$|f_{tip,h}|$ (operator, master)", MASTER, "-"),
        ("f_tip_e", r"$|f_{tip,e}|$ (wall, slave)", SLAVE, "-"))),
)
#: The Cartesian columns a panel of ``JOINT_PANELS`` draws as their magnitude.
TIP_COLUMNS = ("f_tip_h", "f_tip_e")
#: A task-space run's panels (module docstring): a line an axis; ``F_h``, ``F_e`` and
#: ``kF_e`` are the tips' forces along the axes (κ F_e: times the force scale).
TASK_PANELS: tuple[tuple[str, str, tuple[tuple[str, str, str, str], ...]], ...] = (
    ("tool tracking (from the slave tool's start)", "displacement (m)", (
        ("y_m", r"$y_m$ (master, scaled)", "0.2", "-"), ("p_s", r"$p_s$", "0.2", "--"),
        ("x_m_T", r"$y_m^T$ (at the slave)", "0.2", ":"))),
    ("force reflection at the tools", "force (N)", (
        ("F_h", r"$F_h$", "0.2", "-"), ("kF_e", r"$\kappa F_e$", "0.2", "--"))),
    ("human force estimation at the tool", "force (N)", (
        ("F_h", r"$F_h$", "0.2", "-"), ("F_h_hat", r"$\hat F_h$", "0.2", ":"))),
    ("environment force estimation at the tool", "force (N)", (
        ("F_e", r"$F_e$", "0.2", "--"), ("F_e_hat", r"$\hat F_e$", "0.2", ":"))),
    ("the tool Jacobians' least singular values", "m/rad", (
        ("sigma_m", r"$\sigma_m$ (master)", MASTER, "-"),
        ("sigma_s", r"$\sigma_s$ (slave)", SLAVE, "-"))),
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


def uses_theta(scene: Scene) -> bool:
    """Whether the scene's law weighs the estimated force by θ (smc, or tdpa over smc)."""
    c = scene.controller
    return c.kind == "smc" or (c.kind == "tdpa" and getattr(c.options, "base", "") == "smc")


def channel_models(scene: Scene) -> list[str]:
    """``channel.model`` of each direction (master→slave, slave→master)."""
    return [str(m) for m in np.broadcast_to(np.asarray(scene.channel.model, dtype=object),
                                            (2,))]


def channel_text(scene: Scene, traj: Trajectory | None = None) -> str:
    """The channel that runs, in words: two constant delays as T1, T2; over jitter, a
    trace, loss or a packet period each direction's model and the delay its receiver
    held, mean/max over the run's kept ticks (``delay_m2s``, ``delay_s2m``; the scene's
    T1, T2 when there is no trajectory)."""
    from mj_teleop.scene.analysis import channel_varies_in

    ch = scene.channel
    if not channel_varies_in(scene):
        return f"T1 = {ch.T1:g} s, T2 = {ch.T2:g} s"
    models = channel_models(scene)
    same = models[0] == models[1]
    held = traj is not None and len(traj) and all(
        f"delay_{d}" in traj.columns for d in ("m2s", "s2m"))
    parts = []
    for d, label, T, model in (("m2s", "m→s", ch.T1, models[0]),
                               ("s2m", "s→m", ch.T2, models[1])):
        label = label if same else f"{label} ({model})"
        if held:
            a = np.asarray(traj[f"delay_{d}"], dtype=float)
            parts.append(f"{label} {a.mean():.3g}/{a.max():.3g} s")
        else:
            parts.append(f"{label} T = {T:g} s")
    what = "delay mean/max" if held else "about"
    return (f"{models[0]}, " if same else "") + f"{what} " + ", ".join(parts)


def _title(scene: Scene, name: str | None = None, traj: Trajectory | None = None) -> str:
    """``name`` (or the scene's), the law, θ where it has one and the channel that ran
    (``channel_text``)."""
    c = scene.controller
    theta = f", θ = {c.theta_m:g}/{c.theta_s:g}" if uses_theta(scene) else ""
    return f"{name or scene.name}: {c.kind}{theta}, {channel_text(scene, traj)}"


def plot_run(traj: Trajectory, scene: Scene, fig: Any = None, *, ncols: int = 1,
             fontsize: float = 9.0, title: bool = True, name: str | None = None) -> Any:
    """Draw the four panels of a run on ``fig`` (a new ``Figure`` if None) and return it;
    a run of arms with many joints: a line a joint, and the tips' forces (module docstring).

    Args:
      traj: the run.
      scene: the scene that made it (the title names controller, θ and delays).
      fig: a ``matplotlib.figure.Figure`` to draw on (it is cleared), or None.
      ncols: 1 stacks the panels (``plot.png``); 2 puts them in a 2 x 2 grid
        (the video's split layout).
      fontsize: the text size, in points.
      title: whether to put the scene, controller and delays above the panels.
      name: the name the title gives the run, instead of ``scene.name`` (which
        ``runfolder.load_run`` reads back from the folder's status: the scene's own
        name; the folder's for a folder that records none).

    Shaded: the ticks in contact (the ``contact`` column).  All panels share
    the time axis, from the first to the last tick.
    """
    from matplotlib.figure import Figure

    joints = traj["x_m"].shape[1] if traj["x_m"].ndim == 2 else 0  # 0: the single-link pair
    task = "y_m" in traj.columns  # coupled in task space: a line an axis
    panels = TASK_PANELS if task else _panels(traj, joints)
    if fig is None:
        fig = Figure(figsize=JOINT_FIGSIZE if joints else FIGSIZE, dpi=DPI)
    fig.clear()
    nrows = -(-len(panels) // ncols)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, sharex=True, squeeze=False)).ravel()
    for ax in axes[len(panels):]:  # a grid with a slot to spare
        ax.remove()
    axes = axes[:len(panels)]
    t = traj["t"]
    width_px = fig.get_figwidth() * fig.dpi / ncols
    bins = max(16, int(width_px))
    spans = contact_spans(t, traj["contact"]) if len(t) else []
    series = ({col: _task_series(traj, scene, col) for _, _, lines in panels
               for col, *_ in lines} if task else
              {col: _series(traj, col, joints) for _, _, lines in panels for col, *_ in lines})
    # A panel whose lines are flat to within MIN_SPAN of the run's scale for that unit (f_e and
    # its estimate in free motion: 0 and 1e-17 noise) is drawn flat, not blown up to the noise.
    scale: dict[str, float] = {}
    for _, unit, lines in panels:
        for col, *_ in lines:
            for _, y in series[col]:
                peak = float(np.max(np.abs(y))) if len(t) else 0.0
                scale[unit] = max(scale.get(unit, 0.0), peak)
    for ax, panel in zip(axes, panels, strict=True):
        _draw_panel(ax, panel, t, series, spans, bins, scale, fontsize, nrows)
    if len(t) > 1:
        axes[0].set_xlim(float(t[0]), float(t[-1]))
    for ax in axes[-ncols:]:
        ax.set_xlabel("t (s)", fontsize=fontsize)
        ax.xaxis.set_tick_params(labelbottom=True)
    if spans:
        axes[-1].annotate("shaded: in contact", xy=(1.0, 0.0), xycoords="axes fraction",
                          xytext=(0, -2.6 * fontsize), textcoords="offset points",
                          ha="right", fontsize=fontsize * 0.85, color="0.35",
                          annotation_clip=False)
    if title:
        fig.suptitle(_title(scene, name, traj), fontsize=fontsize * 1.1,
                     y=1.0 - 0.35 * fontsize / 72 / fig.get_figheight(), va="top")
    if task:
        from mj_teleop.controllers.task import axes_index

        axes_used = axes_index(scene.arms.task_axes)
        _joint_legend(fig, len(axes_used), fontsize, title,
                      [(i, f"axis {'xyz'[i]}") for i in axes_used])
    elif joints:
        _joint_legend(fig, joints, fontsize, title)
    _fixed_layout(fig, fontsize, ncols, title, len(panels), joints > 0 or task)
    return fig


def _panels(traj: Trajectory, joints: int) -> tuple:
    """``PANELS``, or for arms with many joints ``JOINT_PANELS`` (without the tips' panel
    when the trajectory has no tip forces)."""
    if not joints:
        return PANELS
    if all(c in traj.columns for c in TIP_COLUMNS):
        return JOINT_PANELS
    return JOINT_PANELS[:-1]


def _series(traj: Trajectory, col: str, joints: int) -> list[tuple[int | None, np.ndarray]]:
    """What one line spec of a panel draws: ``[(None, column)]`` for the single-link pair or
    a Cartesian column's magnitude, ``[(i, joint i's column), ...]`` for one a joint."""
    if col in TIP_COLUMNS:
        return [(None, np.linalg.norm(traj[col], axis=1))]
    if not joints:
        return [(None, traj[col])]
    return [(i, traj[col][:, i]) for i in range(joints)]


def _task_series(traj: Trajectory, scene: Scene, col: str
                 ) -> list[tuple[int | None, np.ndarray]]:
    """A task-space panel's line spec: ``[(axis, its column), ...]`` (the axis's index
    into x, y, z: its colour), the scalars (σ) as one line; ``F_h``, ``F_e``, ``kF_e`` the
    tips' forces along the axes (times the force scale for ``kF_e``)."""
    from mj_teleop.controllers.task import axes_index

    axes = axes_index(scene.arms.task_axes)
    if col in ("sigma_m", "sigma_s"):
        return [(None, traj[col])]
    if col in ("F_h", "F_e", "kF_e"):
        y = traj["f_tip_h" if col == "F_h" else "f_tip_e"][:, list(axes)]
        y = scene.arms.force_scale * y if col == "kF_e" else y
    elif col in ("y_m", "p_s", "x_m_T"):  # the slave's coordinates, from its tool's start
        y = traj[col] - traj["p_s"][:1]
    else:
        y = traj[col]
    return [(a, y[:, i]) for i, a in enumerate(axes)]


def _draw_panel(ax: Any, panel: tuple, t: np.ndarray, series: dict, spans: list,
                bins: int, scale: dict[str, float], fontsize: float, nrows: int) -> None:
    """One panel: the contact shading, the lines (decimated), the limits, text and legend."""
    title, ylabel, lines = panel
    fig = ax.figure
    for a, b in spans:
        ax.axvspan(a, b, color=CONTACT_RGBA, lw=0)
    lo, hi = math.inf, -math.inf
    handles = []
    for col, label, colour, style in lines:
        for joint, y in series[col]:
            td, yd = decimate_minmax(t, y, bins)
            if joint is None:
                ax.plot(td, yd, style, color=colour, lw=1.0, label=label)
            else:
                ax.plot(td, yd, style, color=JOINT_COLOURS[joint % len(JOINT_COLOURS)], lw=1.0)
            if len(yd):
                lo, hi = min(lo, float(yd.min())), max(hi, float(yd.max()))
        if series[col][0][0] is not None:  # one line a joint: the legend shows the style
            from matplotlib.lines import Line2D

            handles.append(Line2D([], [], linestyle=style, color=colour, lw=1.0, label=label))
    floor = MIN_SPAN * (scale[ylabel] or 1.0)
    if hi - lo < floor:
        mid = 0.5 * (lo + hi) if hi >= lo else 0.0
        ax.set_ylim(mid - floor, mid + floor)
    ax.ticklabel_format(axis="y", useOffset=False)
    # A text, not set_title: a title re-measures the axes' ticks to keep clear of them.
    ax.text(0.0, 1.0 + 0.25 * fontsize / 72 / (fig.get_figheight() / nrows), title,
            transform=ax.transAxes, fontsize=fontsize, ha="left", va="bottom")
    ax.set_ylabel(ylabel, fontsize=fontsize)
    ax.tick_params(labelsize=fontsize * 0.9)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(**({"handles": handles} if handles else {}),
              fontsize=fontsize * 0.85, loc="lower right", bbox_to_anchor=(1.0, 1.0),
              ncols=len(lines), frameon=False, handlelength=1.6, columnspacing=1.0,
              borderaxespad=0.0, borderpad=0.1)
    ax.margins(x=0)


def _joint_legend(fig: Any, joints: int, fontsize: float, title: bool,
                  names: list[tuple[int, str]] | None = None) -> None:
    """The joints' colours, "joint 0", "joint 1", ..., under the title (``names``: each
    colour's index and name instead, a task-space run's axes)."""
    from matplotlib.lines import Line2D

    em = fontsize / 72.0 / fig.get_figheight()
    names = names or [(i, f"joint {i}") for i in range(joints)]
    handles = [Line2D([], [], color=JOINT_COLOURS[i % len(JOINT_COLOURS)], lw=2.0,
                      label=label) for i, label in names]
    fig.legend(handles=handles, loc="upper center", ncols=joints, frameon=False,
               fontsize=fontsize * 0.9, bbox_to_anchor=(0.5, 1.0 - (2.0 if title else 0.3) * em),
               handlelength=1.6, columnspacing=1.2, borderaxespad=0.0, borderpad=0.1)


def _fixed_layout(fig: Any, fontsize: float, ncols: int, title: bool,
                  panels: int = len(PANELS), joint_legend: bool = False) -> None:
    """Margins from the font size, in inches (a layout engine costs more than the drawing);
    ``joint_legend``: room for the joints' legend under the title."""
    w, h = fig.get_figwidth(), fig.get_figheight()
    em = fontsize / 72.0
    top = (4.0 if title else 2.4) + (2.0 if joint_legend else 0.0)
    fig.subplots_adjust(left=5.6 * em / w, right=1.0 - 1.2 * em / w,
                        bottom=3.6 * em / h, top=1.0 - top * em / h,
                        hspace=3.4 * em / (h / (-(-panels // ncols))),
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


#: A served run's telemetry plot (``mj-teleop serve``).
TELEMETRY_PLOT_NAME = "telemetry.png"


def plot_telemetry(arrays: dict[str, np.ndarray], tick: float, direction: str,
                   fig: Any = None) -> Any:
    """A served run's telemetry (``telemetry.npz``'s arrays) on ``fig``: each packet's
    one-way delay (ms, on the receiver's clock less the clock offset given or 0) at its
    arrival, the age of the packet each tick held (ms; shaded: the safe hold), and the
    deadline's slack per tick (ms; below 0: missed), against the run's time (s)."""
    from matplotlib.figure import Figure

    if fig is None:
        fig = Figure(figsize=(9.0, 6.5), dpi=DPI)
    fig.clear()
    axes = fig.subplots(3, 1, sharex=True)
    n = len(arrays["tick_slack"])
    t = np.arange(n) * tick
    t0 = float(arrays["tick_time"][0]) if len(arrays["tick_time"]) else 0.0
    seq, first = np.unique(arrays["seq"], return_index=True)
    recv, sent = arrays["received"][first], arrays["send_time"][first]
    axes[0].plot(recv - t0, (recv - sent) * 1e3, ".", ms=1.5, color="#3373cc")
    axes[0].set_ylabel(f"one-way delay\n{direction} (ms)")
    held = arrays["tick_held_seq"] >= 0
    age = np.where(held, arrays["tick_time"][:n] - arrays["tick_send_time"][:n], np.nan)
    axes[1].plot(t, age * 1e3, lw=0.7, color="#d96626")
    for a, b in contact_spans(t, arrays["tick_hold"].astype(bool)):
        axes[1].axvspan(a, b, color="0.85", lw=0)
    axes[1].set_ylabel("age at use (ms)\nshaded: safe hold")
    slack = arrays["tick_slack"] * 1e3
    axes[2].plot(t, slack, lw=0.6, color="0.3")
    missed = slack < 0
    axes[2].plot(t[missed], slack[missed], "v", ms=3, color="#c0392b",
                 label=f"missed: {int(missed.sum())} of {n}")
    axes[2].axhline(0.0, color="#c0392b", lw=0.6)
    axes[2].set_ylabel("deadline slack (ms)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend(loc="lower right", fontsize=8)
    for ax in axes:
        ax.grid(True, lw=0.3)
    fig.tight_layout()
    return fig


def write_telemetry_plot(arrays: dict[str, np.ndarray], tick: float, direction: str,
                         path: str | Path) -> Path:
    """``plot_telemetry`` to a PNG at ``path`` (temporary file, then rename)."""
    from mj_teleop.files import png_bytes

    path = Path(path)
    atomic_write_bytes(path, png_bytes(plot_telemetry(arrays, tick, direction)))
    return path
