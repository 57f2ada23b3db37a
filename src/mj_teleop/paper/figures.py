"""The report's figures (Figs. 5-11 per gain set), each drawn on a ``Figure`` it creates.

Never pyplot, never the caller's backend (matplotlib is imported inside the functions,
so importing ``mj_teleop.paper`` does not import it).  Fig. 5 is the analysis's own
``SceneAnalysis.plot()``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mj_teleop.paper.measure import SPECTRUM_RANGE_DB, observer_gain, spectra, spectrum_check
from mj_teleop.scene import Scene

if TYPE_CHECKING:
    from mj_teleop.paper.runs import SetResult

__all__ = [
    "fig_estimation",
    "fig_identify",
    "fig_spectra",
    "fig_theta",
    "fig_tracking",
    "png",
    "set_figures",
]


def set_figures(r: SetResult) -> dict[str, Any]:
    """One gain set's figures, by key (fig5 ... fig11), titled with the set's title."""
    t = r.gs.title
    theta = r.tracking["smc"][0].controller.theta_m
    return {
        "fig5": r.analysis.plot(),
        "fig6": fig_identify(r, f"Fig. 6, {t}: master frequency response"),
        "fig7": fig_tracking(*r.tracking["pd"], f"Fig. 7, {t}: pd (no estimated force)"),
        "fig8": fig_tracking(*r.tracking["smc"], f"Fig. 8, {t}: smc, θ = {theta:g}"),
        "fig9": fig_theta(r, f"Fig. 9, {t}: contact error against θ"),
        "fig10": fig_estimation(*r.tracking["smc"], f"Fig. 10, {t}: force estimation"),
        "fig11": fig_spectra(*r.tracking["smc"], f"Fig. 11, {t}: spectra"),
    }


def _fig(size: tuple[float, float]) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=100)


def _shade(ax: Any, traj: Any) -> None:
    from mj_teleop.plot import CONTACT_RGBA, contact_spans

    for a, b in contact_spans(traj["t"], traj["contact"]):
        ax.axvspan(a, b, color=CONTACT_RGBA, lw=0)


def _lines(ax: Any, traj: Any, cols: Sequence[tuple[str, str, str, str]]) -> None:
    from mj_teleop.plot import decimate_minmax

    for col, label, colour, style in cols:
        td, yd = decimate_minmax(traj["t"], traj[col], 700)
        ax.plot(td, yd, style, color=colour, lw=1.0, label=label)
    ax.legend(fontsize=7, loc="best")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.margins(x=0)


def _two_panels(traj: Any, title: str, top: tuple, bottom: tuple) -> Any:
    """Two time-series panels over the contact shading; ``top``, ``bottom``:
    (``_lines`` columns, y label)."""
    fig = _fig((7.0, 5.0))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (cols, ylabel) in zip(axes, (top, bottom), strict=True):
        _shade(ax, traj)
        _lines(ax, traj, cols)
        ax.set_ylabel(ylabel)
    axes[1].set_xlabel("t (s)  (shaded: in contact)")
    fig.suptitle(title, fontsize=9)
    _layout(fig)
    return fig


def fig_tracking(sc: Scene, traj: Any, title: str) -> Any:
    """Figs. 7, 8: (a) position tracking, (b) force reflection."""
    from mj_teleop.plot import MASTER, SLAVE

    return _two_panels(
        traj, title,
        ((("x_m", "$x_m$", MASTER, "-"), ("x_s", "$x_s$", SLAVE, "-"),
          ("x_m_T", "$x_m^T$", MASTER, ":")), "(a) angle (rad)"),
        ((("f_h", "$f_h$", MASTER, "-"), ("f_e", "$f_e$", SLAVE, "-")), "(b) torque (N·m)"))


def fig_estimation(sc: Scene, traj: Any, title: str) -> Any:
    """Fig. 10: (a) human, (b) environment torque, estimated against true."""
    from mj_teleop.plot import MASTER, SLAVE

    return _two_panels(
        traj, title,
        ((("f_h", "$f_h$", MASTER, "-"), ("f_h_hat", r"$\hat f_h$", "black", "--")),
         "(a) torque (N·m)"),
        ((("f_e", "$f_e$", SLAVE, "-"), ("f_e_hat", r"$\hat f_e$", "black", "--")),
         "(b) torque (N·m)"))


def fig_spectra(sc: Scene, traj: Any, title: str) -> Any:
    """Fig. 11: amplitude spectra of the true and estimated torques, with |L/(jω+L)|."""
    fig = _fig((7.0, 5.5))
    axes = fig.subplots(2, 1, sharex=True)
    L = sc.controller.L_h
    for ax, (true, est, name) in zip(axes, (("f_h", "f_h_hat", "(a) human"),
                                            ("f_e", "f_e_hat", "(b) environment")),
                                     strict=True):
        w, ft, fe = spectra(traj, true, est)
        mask, dev = spectrum_check(w, ft, fe, L)
        top = np.flatnonzero(mask).max()
        sel = (w > 0) & (w <= w[top] * 3)
        ref = ft[w > 0].max()
        def db(y: np.ndarray, ref: float = ref) -> np.ndarray:
            return 20 * np.log10(np.maximum(y, 1e-300) / ref)

        ax.semilogx(w[sel], db(ft[sel]), "-", lw=1.0, label="true")
        ax.semilogx(w[sel], db(fe[sel]), "-", lw=1.0, label="estimated")
        ax.semilogx(w[sel], db(observer_gain(w[sel], L) * ft[sel]), "k:", lw=1.0,
                    label="|L/(jω+L)| × true")
        ax.semilogx(w[sel], 20 * np.log10(observer_gain(w[sel], L)), color="0.5", lw=1.0,
                    label=f"|L/(jω+L)|, L = {L:g}")
        ax.axhline(-SPECTRUM_RANGE_DB, color="0.7", lw=0.6, ls="--")
        ax.set_ylim(-SPECTRUM_RANGE_DB - 30, 10)
        ax.set_ylabel(f"{name} (dB re true peak)", fontsize=8)
        ax.grid(True, which="both", lw=0.4, alpha=0.5)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title(f"max |estimated − |L/(jω+L)|·true| within {SPECTRUM_RANGE_DB:g} dB "
                     f"of the peak: {dev:.3f} dB", fontsize=8)
    axes[-1].set_xlabel("ω (rad/s)")
    fig.suptitle(title, fontsize=9)
    _layout(fig)
    return fig


def fig_theta(r: SetResult, title: str) -> Any:
    """Fig. 9: settled contact error against θ, with (1 − θ) f/K and pd's f/K."""
    fig = _fig((7.0, 4.2))
    ax = fig.subplots()
    rows = r.sweep_rows
    K = r.base.controller.K_m
    th = np.array([x["theta"] for x in rows])
    f = np.mean([x["f_h"] for x in rows])
    grid = np.linspace(0.0, 1.0, 101)
    ax.plot(grid, (1 - grid) * f / K, "k-", lw=1.0,
            label=f"(1 − θ) f/K (desired models (21), (28)), f = {f:.4g} N·m")
    ax.plot(th, [x["err"] for x in rows], "o", color="#d96626", label="smc, simulated")
    n = r.numbers
    ax.plot([0.0], [n["pd_push_err"]], "s", color="#3373cc", ms=7, mfc="none",
            label=f"pd, simulated (f/K = {n['pd_push_f'] / K:.4g} rad)")
    ax.set_xlabel(r"$\theta$ ($\theta_m = \theta_s$)")
    ax.set_ylabel(r"$x_m - x_s$ in settled contact (rad)")
    ax.set_xlim(-0.02, 1.0)
    ax.set_ylim(bottom=0)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    _layout(fig)
    return fig


def fig_identify(r: SetResult, title: str) -> Any:
    """Fig. 6: |h11|, ∠h11 (master) measured in MuJoCo against the analysis."""
    from mj_teleop.analysis import hybrid_matrix

    ident = r.ident
    fig = _fig((7.0, 5.0))
    a, b = fig.subplots(2, 1, sharex=True)
    wf = np.geomspace(ident.w[0] / 1.5, ident.w[-1] * 1.2, 300)
    h = hybrid_matrix(1j * wf, ident.params, ident.model)[:, 0, 0]
    a.loglog(wf, np.abs(h), "-", label=f"analysis ({ident.model})")
    a.loglog(ident.w, np.abs(ident.h_measured[:, 0, 0]), "o", label="MuJoCo (identify)")
    ph = np.degrees(np.unwrap(np.angle(h)))
    b.semilogx(wf, ph, "-")
    ref = np.interp(ident.w, wf, ph)
    meas = np.degrees(np.angle(ident.h_measured[:, 0, 0]))
    b.semilogx(ident.w, ref + (meas - ref + 180) % 360 - 180, "o")
    a.set_ylabel("|h11| = |F_h/V_m| (N·m·s/rad)", fontsize=8)
    b.set_ylabel("∠h11 (deg)", fontsize=8)
    b.set_xlabel("ω (rad/s)")
    for ax in (a, b):
        ax.grid(True, which="both", lw=0.4, alpha=0.5)
    a.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    _layout(fig)
    return fig


def _layout(fig: Any) -> None:
    """Fixed margins (tight_layout costs more than the drawing)."""
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.1, top=0.9, hspace=0.3)


def png(fig: Any) -> bytes:
    """The figure's PNG bytes (``files.png_bytes``)."""
    from mj_teleop.files import png_bytes

    return png_bytes(fig)
