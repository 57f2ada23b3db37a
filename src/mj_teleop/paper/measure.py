"""Measurements on the report's runs and analyses: every number the report quotes.

The masks (settled, held), the spectra against the observer's L/(s + L) (eq. (34)),
the residuals of eq. (18), one row of Fig. 9's θ sweep, and ``numbers``: the dict of
named numbers per gain set that the claims and the captions read.  numpy here; scipy
and the analysis are imported where used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from mj_teleop.metrics import settled_window
from mj_teleop.scene import Scene

if TYPE_CHECKING:
    from mj_teleop.paper.runs import SetResult

__all__ = [
    "SPECTRUM_RANGE_DB",
    "THETA_CHECKED",
    "eq18_residuals",
    "hold_mask",
    "numbers",
    "observer_gain",
    "settled_mask",
    "spectra",
    "spectrum_check",
    "theta_row",
]

#: Fig. 11: the spectra are compared where the true one is within this of its peak (dB).
SPECTRUM_RANGE_DB = 40.0
#: Fig. 9 is checked, and the held-push claims measured, for θ up to this (at 0.9 the
#: Table 2 loop is still settling at the end of the run).
THETA_CHECKED = 0.8


def settled_mask(traj: Any) -> np.ndarray:
    """The settled part of a run: its ticks in contact in the settled window (the last
    third, ``metrics.settled_window``)."""
    return settled_window(traj["t"]) & traj["contact"].astype(bool)


def hold_mask(scene: Scene, traj: Any) -> np.ndarray:
    """The held part of a tracking run: in contact, from two round trips (2 (T1 + T2))
    after the intent stops rising until it starts to fall."""
    h, ch = scene.human, scene.channel
    t = traj["t"]
    start = h.t_start + h.rise + 2 * (ch.T1 + ch.T2)
    return (t >= start) & (t < h.t_stop) & traj["contact"].astype(bool)


def spectra(traj: Any, true_col: str, est_col: str) -> tuple[np.ndarray, ...]:
    """(ω, |F|, |F̂|) amplitude spectra of a true torque and its estimate: periodograms
    over the whole run (``scipy.signal.periodogram``, no window: the runs start and end
    at rest, so the record holds the whole response and F̂ = H F holds bin by bin)."""
    from scipy import signal

    fs = 1.0 / traj.dt
    f, p_true = signal.periodogram(traj[true_col], fs=fs, window="boxcar", detrend=False)
    _, p_est = signal.periodogram(traj[est_col], fs=fs, window="boxcar", detrend=False)
    return 2 * np.pi * f, np.sqrt(p_true), np.sqrt(p_est)


def observer_gain(w: np.ndarray, L: float) -> np.ndarray:
    """|L/(jω + L)| (eq. (34))."""
    return np.abs(L / (1j * w + L))


def spectrum_check(w: np.ndarray, true: np.ndarray, est: np.ndarray,
                   L: float) -> tuple[np.ndarray, float]:
    """(mask, max dB deviation) of |F̂| from |L/(jω+L)| |F| where |F| is within
    ``SPECTRUM_RANGE_DB`` of its peak (ω > 0)."""
    with np.errstate(divide="ignore"):
        db_true = 20 * np.log10(true)
    mask = (w > 0) & (db_true >= db_true[w > 0].max() - SPECTRUM_RANGE_DB)
    dev = 20 * np.log10(est[mask] / (observer_gain(w[mask], L) * true[mask]))
    return mask, float(np.abs(dev).max())


def eq18_residuals(traj: Any, scene: Scene) -> tuple[float, float]:
    """The master's sliding variable against ṡ1 = e_h − K1 sat(s1/φ) (our derivation from
    (15), (17)) and against the printed (18), ṡ1 = −e_h − K1 sat(s1/φ): each the largest
    |Δs − dt·(rhs)| over the run, relative to the largest |Δs|."""
    c, dt = scene.controller, traj.dt
    s = traj["s_m"]
    e = (traj["f_h"] - traj["f_h_hat"])[:-1]
    sat = c.K1 * np.clip(s[:-1] / c.phi, -1.0, 1.0)
    ds = np.diff(s)
    scale = float(np.abs(ds).max()) or 1.0
    ours = float(np.abs(ds - dt * (e - sat)).max()) / scale
    printed = float(np.abs(ds - dt * (-e - sat)).max()) / scale
    return ours, printed


def theta_row(row: dict[str, Any], traj: Any, K: float) -> dict[str, Any]:
    """One point of Fig. 9's θ sweep (``row``: its sweep row; ``traj``: its kept run;
    ``K``: the master's gain): the settled means and the desired models' (1 − θ) f/K."""
    m = settled_mask(traj)
    th = float(row["controller.theta_m"])
    f = float(traj["f_h"][m].mean())
    err = float((traj["x_m"] - traj["x_s"])[m].mean())
    return {"theta": th, "hash": row["hash"], "err": err,
            "f_h": f, "f_e": float(traj["f_e"][m].mean()),
            "closed": (1 - th) * f / K, "settled_ticks": int(m.sum()),
            "u_peak": float(max(np.abs(traj["u_m"]).max(), np.abs(traj["u_s"]).max())),
            "reflect": abs(float(traj["f_h_hat"][m].mean() - traj["f_e_hat"][m].mean()))
                       / max(abs(float(traj["f_e_hat"][m].mean())), 1e-300),
            "est_err": float(np.abs(traj["f_h"] - traj["f_h_hat"])[m].max()
                             / max(abs(f), 1e-300)),
            "settles": row.get("contact_settles")}


def numbers(r: SetResult) -> dict[str, Any]:
    """Every number the report quotes for one set, from its runs and analyses."""
    n: dict[str, Any] = {}
    _tracking_numbers(r, n)
    _estimation_numbers(r, n)
    _theta_numbers(r, n)
    _fig5_numbers(r, n)
    _stability_numbers(r, n)
    _identification_numbers(r, n)
    return n


def _tracking_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Figs. 7, 8: tracking and reflection of the pd and smc runs, over the run and held."""
    K = r.base.controller.K_m
    for kind, (_, traj) in r.tracking.items():
        c = traj["contact"].astype(bool)
        err = traj["x_m"] - traj["x_s"]
        lag = traj["x_s"] - traj["x_m_T"]
        n[f"{kind}_free_rms"] = float(np.sqrt(np.mean(err[~c] ** 2)))
        n[f"{kind}_free_lag_rms"] = float(np.sqrt(np.mean(lag[~c] ** 2)))
        n[f"{kind}_contact_rms"] = float(np.sqrt(np.mean(err[c] ** 2)))
        n[f"{kind}_reflect_rms"] = float(np.sqrt(np.mean((traj["f_h"] - traj["f_e"])[c] ** 2)))
        n[f"{kind}_fe_rms"] = float(np.sqrt(np.mean(traj["f_e"][c] ** 2)))
        n[f"{kind}_reflect_rel"] = n[f"{kind}_reflect_rms"] / n[f"{kind}_fe_rms"]
        n[f"{kind}_contact_fraction"] = float(c.mean())
        n[f"{kind}_x_range"] = float(np.ptp(traj["x_m"]))
    for kind, (sc, traj) in r.tracking.items():
        hold = hold_mask(sc, traj)
        fe = float(traj["f_e"][hold].mean())
        n[f"{kind}_hold_reflect"] = abs(float(traj["f_h"][hold].mean()) - fe) / abs(fe)
        n[f"{kind}_hold_err"] = float((traj["x_m"] - traj["x_s"])[hold].mean())
        n[f"{kind}_hold_f"] = fe
        # The held error in units of f_e/K (pd: 1; smc: 1 − θ, eqs. (21), (28)).
        n[f"{kind}_hold_err_fK"] = n[f"{kind}_hold_err"] * K / fe


def _estimation_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Figs. 10, 11 and eq. (18), from the smc tracking run."""
    sc, traj = r.tracking["smc"]
    L = sc.controller.L_h
    for side, (true, est) in (("h", ("f_h", "f_h_hat")), ("e", ("f_e", "f_e_hat"))):
        e = traj[true] - traj[est]
        rate = float(np.abs(np.diff(traj[true])).max() / traj.dt)
        n[f"est_{side}_max"] = float(np.abs(e).max())
        n[f"est_{side}_bound"] = rate / L
        n[f"est_{side}_peak"] = float(np.abs(traj[true]).max())
        w, ft, fe = spectra(traj, true, est)
        _, dev = spectrum_check(w, ft, fe, L)
        n[f"spec_{side}_db"] = dev
    n["eq18_ours"], n["eq18_printed"] = eq18_residuals(traj, sc)
    n["sliding_max"] = float(np.abs(traj["s_m"]).max() / sc.controller.phi)


def _theta_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Fig. 9 and the held-push claims: the θ sweep against (1 − θ) f/K, pd against f/K."""
    K = r.base.controller.K_m
    rows = r.sweep_rows
    checked = [x for x in rows if x["theta"] <= THETA_CHECKED]
    n["fig9_max_rel"] = max(abs(x["err"] / x["closed"] - 1) for x in checked)
    psc, ptraj = r.push_pd
    m = settled_mask(ptraj)
    n["pd_push_err"] = float((ptraj["x_m"] - ptraj["x_s"])[m].mean())
    n["pd_push_f"] = float(ptraj["f_h"][m].mean())
    n["pd_push_rel"] = abs(n["pd_push_err"] / (n["pd_push_f"] / K) - 1)
    errs = [x["err"] for x in rows]
    n["fig9_monotone"] = bool(all(b < a for a, b in zip(errs, errs[1:], strict=False)))
    n["theta_lo"], n["theta_hi"] = rows[0]["theta"], rows[-1]["theta"]
    n["err_lo"], n["err_hi"] = rows[0]["err"], rows[-1]["err"]
    n["u_lo"], n["u_hi"] = rows[0]["u_peak"], rows[-1]["u_peak"]
    n["reflect_max"] = max(x["reflect"] for x in checked)
    n["est_const_max"] = max(x["est_err"] for x in checked)
    smc6 = min(rows, key=lambda x: abs(x["theta"] - r.tracking["smc"][0].controller.theta_m))
    n["push_theta"] = smc6["theta"]
    n["push_ratio"] = smc6["err"] / n["pd_push_err"]


def _fig5_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Fig. 5 and transparency (33), at the lowest frequency of the wide band."""
    from mj_teleop.analysis import z_twidth

    v = r.analysis.variants
    w = v["with"].w
    k0 = 0
    n["w0"] = float(w[k0])
    n["h11_with"], n["h11_without"] = float(v["with"].re_h11[k0]), float(v["without"].re_h11[k0])
    n["h22_with"], n["h22_without"] = float(v["with"].re_h22[k0]), float(v["without"].re_h22[k0])
    fin = np.isfinite(v["with"].eta) & np.isfinite(v["without"].eta)
    n["eta_diff"] = float(np.abs(v["with"].eta[fin] - v["without"].eta[fin]).max())
    zw = np.abs(z_twidth(v["with"].h[k0])) / np.abs(z_twidth(v["without"].h[k0]))
    n["ztwidth_ratio"] = float(zw)
    n["ztmin_ratio"] = float(abs(v["with"].h[k0, 0, 0]) / abs(v["without"].h[k0, 0, 0]))


def _stability_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Llewellyn on the paper band and the wide band for every θ of the sweep; the runs'
    bound."""
    rows = r.sweep_rows
    n["paper_band_all_stable"] = all(x.absolutely_stable for x in r.paper_band.values())
    n["paper_band_min_eta"] = min(x.min_eta for x in r.paper_band.values())
    n["wide_band_none_stable"] = not any(x.absolutely_stable for x in r.wide_band.values())
    firsts = [x.w_first_re_h11_negative for x in r.wide_band.values()
              if x.w_first_re_h11_negative is not None]
    n["wide_first_h11_neg"] = min(firsts) if firsts else None
    n["h22_min_at_hi"] = float(r.paper_band[rows[-1]["theta"]].re_h22.min())
    n["h22_min_at_lo"] = float(r.paper_band[rows[0]["theta"]].re_h22.min())
    peaks = [float(np.abs(t["x_s"]).max()) for _, t in r.tracking.values()]
    n["runs_bounded_x"] = max(peaks)
    n["n_runs"] = len(r.tracking) + 1 + len(rows)


def _identification_numbers(r: SetResult, n: dict[str, Any]) -> None:
    """Fig. 6, measured against the analysis, and the Appendix's h21, h12."""
    from mj_teleop.analysis import appendix_hybrid, hybrid_matrix

    summ = r.ident.summary()
    n["ident_h11_db"] = summ["h11"]["max_abs_db_error"]
    n["ident_h21_db"] = summ["h21"]["max_abs_db_error"]
    n["ident_lines"] = len(r.ident.w)
    n["ident_used"] = summ["h11"]["lines_used"]
    n["ident_min_coh"] = float(min(r.ident.coherence_a.min(), r.ident.coherence_b.min()))
    n["free_loop"] = r.free_loop
    n["h21_measured"] = complex(r.ident.h_measured[0, 1, 0])
    n["h21_printed"] = complex(appendix_hybrid(np.array([1j * r.ident.w[0]]),
                                               r.ident.params)[0, 1, 0])
    n["ident_w0"] = float(r.ident.w[0])
    p = r.ident.params
    q = p.replace(theta_s=p.theta_m / 2)
    s0 = np.array([1j * r.ident.w[0]])
    n["h12_ratio"] = float(abs(appendix_hybrid(s0, q)[0, 0, 1] / hybrid_matrix(s0, q)[0, 0, 1]))
    n["h12_theta_s"] = q.theta_s
