"""The paper's experiments (section 5), redone in simulation as one report.

``write_paper(out, quick=False)`` runs, for each of two gain sets,

* ``table2``: the printed Table 2 gains on the Table 1 arm (``paper_table2``);
* ``scaled``: the same arm with K, B scaled by 1e-3 (``contact_wall``'s gains),

the experiments behind Figs. 5-11 and writes ``OUT/REPORT.md`` with the
figures (``OUT/figures/*.png``) and the run folders behind them
(``OUT/runs/<set>-pd``, ``OUT/runs/<set>-smc``: ordinary run folders that
``render``, ``plot`` and ``--rrd`` read; ``OUT/runs/<set>-theta``: a sweep
folder with its kept runs; ``OUT/runs/<set>-analyze``, ``<set>-identify``).

* Fig. 5: Llewellyn's conditions with and without the estimated force and for
  pd (``analyze_scene``'s variants, ``scene_analysis``; the scene's own-loop root
  search is left out: for ``paper_table2`` it is undetermined and costs half a
  minute, and the runs answer it);
* Fig. 6: the master's frequency response over the paper's band, measured in
  MuJoCo (``identify``) against the analysis;
* Figs. 7, 8: position tracking and force reflection, ``pd`` against ``smc``
  (θ of the scene), T1 = T2 = 0.5 s, an impedance operator whose intent goes
  into the wall, holds and comes back;
* Fig. 9: the settled contact error against θ (``mj_teleop.sweep``) under a
  held push, with the desired models' (1 − θ) f/K (eqs. (21), (28)) and pd's f/K;
* Figs. 10, 11: the estimated against the true torques in time and as
  spectra, with the observer's L/(s + L) (eq. (34)).

Every number in the report is computed here from those runs and analyses;
the verdicts of the claims table are comparisons of those numbers.  The
report's bytes depend on the package and the scenes only (no time, no path):
running it twice gives the same ``REPORT.md`` and PNGs (a sweep's ``sweep.csv``
has its ``wall_time`` column, which differs).  No argparse here
(``cli/paper.py``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.scene import Scene, load_scene

CONFIRMED, NOT_CONFIRMED, NOT_TESTABLE = "confirmed", "not confirmed", "not testable here"
#: The paper's band of Fig. 6 (rad/s), and the wide band Fig. 5 is drawn over.
PAPER_BAND = (1e-3, 0.5)
WIDE_BAND = (1e-3, 1e3)
#: Fig. 11: the spectra are compared where the true one is within this of its peak (dB).
SPECTRUM_RANGE_DB = 40.0
#: Fig. 9: the settled part of a run is its ticks in contact in the last third.
SETTLED_FRACTION = 1.0 / 3.0
#: Fig. 9 is checked, and the held-push claims measured, for θ up to this (at 0.9 the
#: Table 2 loop is still settling at the end of the run).
THETA_CHECKED = 0.8
#: The verdicts' tolerances (relative), quoted in the table's "why" from here.
TOL_TRACK, TOL_CLOSED, TOL_RATIO, TOL_REFLECT, TOL_CONST = 0.05, 0.05, 0.10, 0.05, 1e-3


@dataclass(frozen=True)
class GainSet:
    """One gain set: a shipped scene, the overrides every experiment shares, and
    those of each experiment (full length; ``quick`` the shortening for CI)."""

    key: str
    title: str
    base: str
    common: tuple[str, ...]
    tracking: tuple[str, ...]
    tracking_quick: tuple[str, ...]
    push: tuple[str, ...]
    push_quick: tuple[str, ...]
    identify_amplitude: float
    #: Locate the roots of the identify experiment's own loop (free, torque-source
    #: operator)?  Not for Table 2, whose hundreds of near-axis roots leave it undetermined.
    free_loop_roots: bool = False


# The operator of Figs. 7, 8, 10, 11: an impedance whose intended angle rises past the
# wall, is held, and returns (free motion, contact, free motion).  Fig. 9: a force that
# rises slowly enough for the sliding condition (20) (|e_h| ~ rate/L < K1) and is held,
# against a stiff wall close by, so every θ reaches its steady state within the run.
SETS: tuple[GainSet, ...] = (
    GainSet(
        key="table2", title="Table 2 gains (paper_table2)", base="paper_table2",
        common=(),
        tracking=("human.profile=ramp", "human.value=0.25", "human.t_start=1.0",
                  "human.rise=4.0", "human.t_stop=11.0", "sim.duration=20.0"),
        tracking_quick=("human.rise=2.0", "human.t_stop=6.0", "sim.duration=10.0"),
        push=("human.kind=force", "human.profile=ramp", "human.value=60.0",
              "human.t_start=0.5", "human.rise=6.0", "human.t_stop=-1.0",
              "wall.angle=0.02", "wall.stiffness=1000000.0", "wall.damping=1000.0",
              "sim.duration=20.0"),
        push_quick=("sim.duration=15.0",),
        identify_amplitude=5.0),
    GainSet(
        key="scaled", title="scaled gains (contact_wall, K and B x 1e-3)", base="contact_wall",
        common=("channel.T1=0.5", "channel.T2=0.5"),
        tracking=("human.kind=impedance", "human.K_h=5.0", "human.B_h=0.1",
                  "human.profile=ramp", "human.value=0.5", "human.t_start=1.0",
                  "human.rise=4.0", "human.t_stop=11.0", "sim.duration=20.0"),
        tracking_quick=("human.rise=2.0", "human.t_stop=6.0", "sim.duration=10.0"),
        push=("human.kind=force", "human.profile=ramp", "human.value=0.3",
              "human.t_start=0.5", "human.rise=1.0", "human.t_stop=-1.0",
              "wall.angle=0.05", "wall.stiffness=1000.0", "wall.damping=10.0",
              "sim.duration=20.0"),
        push_quick=("sim.duration=10.0",),
        identify_amplitude=0.005, free_loop_roots=True),
)
THETAS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
THETAS_QUICK = (0.0, 0.4, 0.8)
#: identify's band for Fig. 6: (w_min, w_max, lines, periods), full and quick.
IDENTIFY = (0.05, 0.5, 10, 3)
IDENTIFY_QUICK = (0.5, 1.0, 2, 2)
ANALYSIS_POINTS = 400


# ---------------------------------------------------------------------------
# Numbers from runs
# ---------------------------------------------------------------------------


def settled_mask(traj: Any) -> np.ndarray:
    """The settled part of a run: its ticks in contact in the last third."""
    t = traj["t"]
    late = t >= t[-1] - SETTLED_FRACTION * (t[-1] - t[0])
    return late & traj["contact"].astype(bool)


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


# ---------------------------------------------------------------------------
# One gain set
# ---------------------------------------------------------------------------


@dataclass
class SetResult:
    """What one gain set's experiments gave (the runs are in ``folders``)."""

    gs: GainSet
    base: Scene
    tracking: dict[str, tuple[Scene, Any]]
    push_pd: tuple[Scene, Any]
    sweep_rows: list[dict[str, Any]]
    analysis: Any
    paper_band: dict[float, Any]
    wide_band: dict[float, Any]
    ident: Any
    free_loop: str
    numbers: dict[str, Any]


def _scenes(gs: GainSet, quick: bool) -> tuple[Scene, Scene, Scene]:
    base = load_scene(gs.base, gs.common)
    tracking = base.with_overrides(gs.tracking + (gs.tracking_quick if quick else ()))
    push = base.with_overrides(gs.push + (gs.push_quick if quick else ()))
    return base, tracking, push


def _with_kind(scene: Scene, kind: str) -> Scene:
    return scene.replace(controller=dataclasses.replace(scene.controller, kind=kind))


def plan(quick: bool) -> list[tuple[str, str]]:
    """The report's tasks, in order: (gain set, task); the progress bar counts them."""
    thetas = THETAS_QUICK if quick else THETAS
    tasks = []
    for gs in SETS:
        tasks += [(gs.key, "run pd"), (gs.key, "run smc"), (gs.key, "push pd")]
        tasks += [(gs.key, f"push smc theta={t:g}") for t in thetas]
        tasks += [(gs.key, "identify"), (gs.key, "analyze")]
    return tasks


def _run_set(gs: GainSet, quick: bool, runs: Path, tick: Callable[[], None]) -> SetResult:
    import importlib

    from mj_teleop import runfolder, simulate
    from mj_teleop.analysis import analyze_stability, frequency_grid, params_from_scene
    from mj_teleop.identify import identify
    from mj_teleop.plot import PLOT_NAME, write_plot

    # The package attribute mj_teleop.sweep is the function; the module by name.
    sweep_module = importlib.import_module("mj_teleop.sweep")
    base, tracking, push = _scenes(gs, quick)

    def keep(name: str, scene: Scene, traj: Any) -> None:
        folder = runs / name
        folder.mkdir(parents=True)
        runfolder.write_run(folder, scene, traj)
        write_plot(traj, scene, folder / PLOT_NAME, name=name)
        runfolder.write_status(folder, "paper", "ok")

    # Figs. 7, 8, 10, 11.
    track: dict[str, tuple[Scene, Any]] = {}
    for kind in ("pd", "smc"):
        sc = _with_kind(tracking, kind)
        traj = simulate.run(sc)
        keep(f"{gs.key}-{kind}", sc, traj)
        track[kind] = (sc, traj)
        tick()
    # Fig. 9: pd, and smc over θ (a sweep whose runs are kept).
    sc = _with_kind(push, "pd")
    push_pd = (sc, simulate.run(sc))
    keep(f"{gs.key}-theta-pd", *push_pd)
    tick()
    thetas = THETAS_QUICK if quick else THETAS
    theta_dir = runs / f"{gs.key}-theta"
    res = sweep_module.sweep(_with_kind(push, "smc"), {},
                             zip={"controller.theta_m": list(thetas),
                                  "controller.theta_s": list(thetas)},
                             out=theta_dir, keep_runs=True,
                             progress=lambda done, total, failed=0: tick() if done else None)
    for row in res.rows:
        if row["status"] != "ok":
            raise RuntimeError(f"paper: the θ sweep of {gs.key} point {row['point']}: "
                               f"{row['status']}: {row['error']}")
    runfolder.write_status(theta_dir, "sweep", "ok")
    rows = []
    K = push.controller.K_m
    for row in res.rows:
        sc_p, traj = runfolder.load_run(theta_dir / "runs" / row["hash"])
        m = settled_mask(traj)
        th = float(row["controller.theta_m"])
        f = float(traj["f_h"][m].mean())
        err = float((traj["x_m"] - traj["x_s"])[m].mean())
        rows.append({"theta": th, "hash": row["hash"], "err": err,
                     "f_h": f, "f_e": float(traj["f_e"][m].mean()),
                     "closed": (1 - th) * f / K, "settled_ticks": int(m.sum()),
                     "u_peak": float(max(np.abs(traj["u_m"]).max(), np.abs(traj["u_s"]).max())),
                     "reflect": abs(float(traj["f_h_hat"][m].mean() - traj["f_e_hat"][m].mean()))
                                / max(abs(float(traj["f_e_hat"][m].mean())), 1e-300),
                     "est_err": float(np.abs(traj["f_h"] - traj["f_h_hat"])[m].max()
                                      / max(abs(f), 1e-300)),
                     "settles": row.get("contact_settles")})
    # Fig. 6.
    w_min, w_max, lines, periods = IDENTIFY_QUICK if quick else IDENTIFY
    ident = identify(base.replace(controller=tracking.controller), None, w_min, w_max, lines,
                     periods, gs.identify_amplitude)
    _save_identification(ident, runs / f"{gs.key}-identify")
    tick()
    # Fig. 5 (analyze_scene's variants; the scene's own loop is what the runs test, so its
    # root search, undetermined for paper_table2, is not repeated here) and Llewellyn over θ.
    smc_scene = track["smc"][0]
    w_wide = frequency_grid(*WIDE_BAND, ANALYSIS_POINTS, dt=base.sim.dt)
    an = scene_analysis(smc_scene, w_wide)
    _save_analysis(an, runs / f"{gs.key}-analyze")
    params = params_from_scene(smc_scene)
    w_paper = frequency_grid(*PAPER_BAND, 400, dt=base.sim.dt)
    paper_band = {th: analyze_stability(params.replace(theta_m=th, theta_s=th), w_paper, "smc")
                  for th in thetas}
    wide_band = {th: analyze_stability(params.replace(theta_m=th, theta_s=th), w_wide, "smc")
                 for th in thetas}
    tick()
    free_loop = "not located (README: hundreds of roots near the axis; the runs answer)"
    if gs.free_loop_roots:
        from mj_teleop.analysis import scene_terminated_loops

        free_scene = base.replace(controller=tracking.controller,
                                  wall=dataclasses.replace(base.wall, enabled=False))
        free_loop = scene_terminated_loops(free_scene, ident.model)["free"].summary()
    result = SetResult(gs, base, track, push_pd, rows, an, paper_band, wide_band, ident,
                       free_loop, {})
    result.numbers = _numbers(result)
    return result


def scene_analysis(scene: Scene, w: np.ndarray) -> Any:
    """Fig. 5's ``SceneAnalysis`` (``analysis.analyze_scene``'s variants: with the estimated
    force, without it, pd, and Z_t against the wall) without the terminated-loop roots."""
    from mj_teleop.analysis import (
        SceneAnalysis,
        analyze_stability,
        params_from_scene,
        scene_wall_impedance,
        transmitted_impedance,
    )

    params = params_from_scene(scene)
    variants = {"with": analyze_stability(params, w, "smc"),
                "without": analyze_stability(params.replace(theta_m=0.0, theta_s=0.0), w, "smc"),
                "pd": analyze_stability(params, w, "pd")}
    z_e = scene_wall_impedance(1j * w, scene)
    return SceneAnalysis(scene=scene, model="smc", params=params, result=variants["with"],
                         variants=variants, z_e_wall=z_e,
                         z_t_wall=transmitted_impedance(variants["with"].h, z_e), terminated={})


def _save_analysis(an: Any, folder: Path) -> None:
    """hybrid.npz and stability.json, as ``analyze`` writes them (the figure is Fig. 5)."""
    import json

    from mj_teleop.files import atomic_write_bytes, atomic_write_text, npz_bytes
    from mj_teleop.runfolder import write_status

    folder.mkdir(parents=True)
    atomic_write_bytes(folder / "hybrid.npz", npz_bytes(an.arrays()))
    atomic_write_text(folder / "stability.json", json.dumps(an.to_json_dict(), indent=2) + "\n")
    write_status(folder, "analyze", "ok")


def _save_identification(ident: Any, folder: Path) -> None:
    """identify.npz and identify.json, as ``identify`` writes them (the figure is Fig. 6)."""
    import json

    from mj_teleop.files import atomic_write_bytes, atomic_write_text, npz_bytes
    from mj_teleop.runfolder import write_status

    folder.mkdir(parents=True)
    atomic_write_bytes(folder / "identify.npz", npz_bytes(ident.arrays()))
    atomic_write_text(folder / "identify.json", json.dumps(ident.summary(), indent=2) + "\n")
    write_status(folder, "identify", "ok")


def _numbers(r: SetResult) -> dict[str, Any]:
    """Every number the report quotes for one set, from its runs and analyses."""
    n: dict[str, Any] = {}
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
        n[f"{kind}_contact_fraction"] = float(c.mean())
        n[f"{kind}_x_range"] = float(np.ptp(traj["x_m"]))
    for kind, (sc, traj) in r.tracking.items():
        hold = hold_mask(sc, traj)
        fe = float(traj["f_e"][hold].mean())
        n[f"{kind}_hold_reflect"] = abs(float(traj["f_h"][hold].mean()) - fe) / abs(fe)
        n[f"{kind}_hold_err"] = float((traj["x_m"] - traj["x_s"])[hold].mean())
        n[f"{kind}_hold_f"] = fe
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
    # Fig. 9.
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
    # Fig. 5 / transparency, at the lowest frequency of the wide band.
    v = r.analysis.variants
    w = v["with"].w
    k0 = 0
    n["w0"] = float(w[k0])
    n["h11_with"], n["h11_without"] = float(v["with"].re_h11[k0]), float(v["without"].re_h11[k0])
    n["h22_with"], n["h22_without"] = float(v["with"].re_h22[k0]), float(v["without"].re_h22[k0])
    fin = np.isfinite(v["with"].eta) & np.isfinite(v["without"].eta)
    n["eta_diff"] = float(np.abs(v["with"].eta[fin] - v["without"].eta[fin]).max())
    from mj_teleop.analysis import z_twidth

    zw = np.abs(z_twidth(v["with"].h[k0])) / np.abs(z_twidth(v["without"].h[k0]))
    n["ztwidth_ratio"] = float(zw)
    n["ztmin_ratio"] = float(abs(v["with"].h[k0, 0, 0]) / abs(v["without"].h[k0, 0, 0]))
    # Stability: Llewellyn on the paper band and the wide band, for every θ of the sweep.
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
    # Fig. 6: measured against the analysis.
    summ = r.ident.summary()
    n["ident_h11_db"] = summ["h11"]["max_abs_db_error"]
    n["ident_h21_db"] = summ["h21"]["max_abs_db_error"]
    n["ident_lines"] = len(r.ident.w)
    n["ident_used"] = summ["h11"]["lines_used"]
    n["ident_min_coh"] = float(min(r.ident.coherence_a.min(), r.ident.coherence_b.min()))
    n["free_loop"] = r.free_loop
    from mj_teleop.analysis import appendix_hybrid

    n["h21_measured"] = complex(r.ident.h_measured[0, 1, 0])
    n["h21_printed"] = complex(appendix_hybrid(np.array([1j * r.ident.w[0]]),
                                               r.ident.params)[0, 1, 0])
    n["ident_w0"] = float(r.ident.w[0])
    from mj_teleop.analysis import hybrid_matrix

    p = r.ident.params
    q = p.replace(theta_s=p.theta_m / 2)
    s0 = np.array([1j * r.ident.w[0]])
    n["h12_ratio"] = float(abs(appendix_hybrid(s0, q)[0, 0, 1] / hybrid_matrix(s0, q)[0, 0, 1]))
    n["h12_theta_s"] = q.theta_s
    return n


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------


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


def _png(fig: Any) -> bytes:
    from mj_teleop.files import png_bytes

    return png_bytes(fig)


# ---------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------


def _g(x: Any, digits: int = 3) -> str:
    if x is None:
        return "-"
    if isinstance(x, complex):
        return f"{x.real:.{digits}g}{x.imag:+.{digits}g}j"
    return f"{x:.{digits}g}"


@dataclass(frozen=True)
class Claim:
    text: str
    where: str
    numbers: tuple[str, ...]
    verdicts: tuple[str, ...]
    why: str


def claims(results: Sequence[SetResult]) -> list[Claim]:
    """The claims table: one row a claim, one number and verdict per gain set."""
    out = []

    def row(text: str, where: str, fn: Callable[[SetResult], tuple[str, str]], why: str) -> None:
        pairs = [fn(r) for r in results]
        out.append(Claim(text, where, tuple(p[0] for p in pairs), tuple(p[1] for p in pairs),
                         why))

    def ok(cond: bool) -> str:
        return CONFIRMED if cond else NOT_CONFIRMED

    N = lambda r: r.numbers  # noqa: E731
    row("Position tracking in free motion (the slave follows the delayed master)",
        "abstract; §5, Figs. 7a, 8a",
        lambda r: (f"rms(x_s − x_m^T) free = {_g(N(r)['smc_free_lag_rms'])} rad over a "
                   f"{_g(N(r)['smc_x_range'])} rad motion",
                   ok(N(r)["smc_free_lag_rms"] < TOL_TRACK * N(r)["smc_x_range"])),
        f"smc run of Fig. 8; confirmed when below {TOL_TRACK:.0%} of the motion")
    row("The estimated force improves free-motion tracking",
        "abstract",
        lambda r: (f"rms(x_m − x_s) free: smc {_g(N(r)['smc_free_rms'])}, pd "
                   f"{_g(N(r)['pd_free_rms'])} rad",
                   ok(N(r)["smc_free_rms"] < N(r)["pd_free_rms"])),
        "Figs. 7, 8 runs; x_m − x_s in free motion is mostly the delay's lag, the same for both")
    row("Position error in contact is smaller with the estimated force",
        "abstract; §5, Figs. 8a, 9",
        lambda r: (f"settled x_m − x_s, θ = {_g(N(r)['push_theta'])}: "
                   f"{_g(N(r)['push_ratio'])} × pd's; Fig. 8 rms: smc "
                   f"{_g(N(r)['smc_contact_rms'])}, pd {_g(N(r)['pd_contact_rms'])} rad",
                   ok(N(r)["push_ratio"] < 1 and N(r)["smc_contact_rms"] < N(r)["pd_contact_rms"])),
        "held push at equal force (Fig. 9) and the tracking runs")
    row("The error reduction grows with θ, as (1 − θ) f/K",
        "§5, Fig. 9",
        lambda r: (f"max |sim/(1 − θ)f/K − 1| for θ ≤ {THETA_CHECKED:g}: "
                   f"{_g(N(r)['fig9_max_rel'])}; "
                   f"decreasing in θ: {'yes' if N(r)['fig9_monotone'] else 'no'}",
                   ok(N(r)["fig9_max_rel"] < TOL_CLOSED and N(r)["fig9_monotone"])),
        f"θ sweep; confirmed within {TOL_CLOSED:.0%}: the desired models (21), (28) hold")
    row("As θ → 1 the contact error goes to 0",
        "§5, Fig. 9",
        lambda r: (f"θ = {_g(N(r)['theta_lo'])}: {_g(N(r)['err_lo'])} rad; "
                   f"θ = {_g(N(r)['theta_hi'])}: {_g(N(r)['err_hi'])} rad",
                   ok(abs(N(r)["err_hi"] / N(r)["err_lo"] * (1 - N(r)["theta_lo"])
                          / (1 - N(r)["theta_hi"]) - 1) < TOL_RATIO)),
        f"θ sweep; confirmed when the ratio is (1 − θ) within {TOL_RATIO:.0%}: the error is "
        "∝ (1 − θ), "
        "0 only at θ = 1")
    row("... but the control input grows with θ",
        "§5",
        lambda r: (f"peak |u|: θ = {_g(N(r)['theta_lo'])}: {_g(N(r)['u_lo'])}, "
                   f"θ = {_g(N(r)['theta_hi'])}: {_g(N(r)['u_hi'])} N·m",
                   ok(N(r)["u_hi"] > 1.1 * N(r)["u_lo"])),
        "θ sweep; in steady contact u_s = f_e whatever θ (u = K(x^T − x) + θ f̂)")
    row("... and Llewellyn's conditions fail as θ → 1",
        "§5",
        lambda r: (f"absolutely stable on {PAPER_BAND[1]:g} rad/s band at every θ swept: "
                   f"{'yes' if N(r)['paper_band_all_stable'] else 'no'}; min Re h22 "
                   f"θ = {_g(N(r)['theta_lo'])}: {_g(N(r)['h22_min_at_lo'])}, θ = "
                   f"{_g(N(r)['theta_hi'])}: {_g(N(r)['h22_min_at_hi'])}",
                   ok(not N(r)["paper_band_all_stable"])),
        "η does not depend on θ when θ_m = θ_s; Re h22 ∝ (1 − θ) → 0 only at θ = 1")
    row("Fig. 5: Re h11 → 0 with the estimate",
        "§5, Fig. 5a",
        lambda r: (f"Re h11 at {_g(N(r)['w0'])} rad/s: with {_g(N(r)['h11_with'], 4)}, "
                   f"without {_g(N(r)['h11_without'], 4)}",
                   ok(abs(N(r)["h11_with"]) < abs(N(r)["h11_without"]))),
        "with the estimate Re h11 is 1/(1 − θ) times larger, not closer to 0")
    row("Fig. 5: Re h22 → 0 with the estimate",
        "§5, Fig. 5b",
        lambda r: (f"Re h22 at {_g(N(r)['w0'])} rad/s: with {_g(N(r)['h22_with'], 4)}, "
                   f"without {_g(N(r)['h22_without'], 4)}",
                   ok(abs(N(r)["h22_with"]) < abs(N(r)["h22_without"]))),
        "Re h22 shrinks by (1 − θ)")
    row("Fig. 5: η → 1 with the estimate",
        "§5, Fig. 5c",
        lambda r: (f"max |η_with − η_without| = {_g(N(r)['eta_diff'])}",
                   ok(N(r)["eta_diff"] > 1e-6)),
        "η is the same with and without θ when θ_m = θ_s")
    row("Constant forces are estimated asymptotically",
        "abstract; eqs. (9)-(13)",
        lambda r: (f"max |f_h − f̂_h|/f_h in settled contact (held push, θ ≤ "
                   f"{THETA_CHECKED:g}): "
                   f"{_g(N(r)['est_const_max'])}",
                   ok(N(r)["est_const_max"] < TOL_CONST)),
        f"θ sweep runs; confirmed below {TOL_CONST:g}")
    row("Time-varying forces: the estimation error stays bounded (13)",
        "abstract; §3.1, Fig. 10",
        lambda r: (f"max |e_h| {_g(N(r)['est_h_max'])} ≤ max|ḟ_h|/L {_g(N(r)['est_h_bound'])}; "
                   f"max |e_e| {_g(N(r)['est_e_max'])} ≤ {_g(N(r)['est_e_bound'])} N·m",
                   ok(N(r)["est_h_max"] <= N(r)["est_h_bound"]
                      and N(r)["est_e_max"] <= N(r)["est_e_bound"])),
        "smc run of Fig. 10; bound of ė = ḟ − L e (9)")
    row("Fig. 11: the estimates are right in frequency too",
        "§5, Fig. 11",
        lambda r: (f"max dev. from |L/(jω+L)|·true: human {_g(N(r)['spec_h_db'])} dB, "
                   f"environment {_g(N(r)['spec_e_db'])} dB",
                   ok(N(r)["spec_h_db"] < 1 and N(r)["spec_e_db"] < 1)),
        f"where the true spectrum is within {SPECTRUM_RANGE_DB:g} dB of its peak: f̂ is "
        "L/(s+L) f (34)")
    row("The estimated human force converges to the estimated environment force",
        "§5",
        lambda r: (f"max over θ ≤ {THETA_CHECKED:g} of |mean f̂_h − mean f̂_e|/f̂_e, "
                   "settled contact: "
                   f"{_g(N(r)['reflect_max'])}",
                   ok(N(r)["reflect_max"] < TOL_REFLECT)),
        f"θ sweep runs (held push); confirmed within {TOL_REFLECT:.0%}")
    row("Force reflection in contact (Figs. 7b, 8b)",
        "§5",
        lambda r: (f"held contact, |f_h − f_e|/f_e: pd {_g(N(r)['pd_hold_reflect'])}, smc "
                   f"{_g(N(r)['smc_hold_reflect'])}; whole contact rms(f_h − f_e)/rms f_e: pd "
                   f"{_g(N(r)['pd_reflect_rms'] / N(r)['pd_fe_rms'])}, smc "
                   f"{_g(N(r)['smc_reflect_rms'] / N(r)['smc_fe_rms'])}",
                   ok(max(N(r)["smc_hold_reflect"], N(r)["pd_hold_reflect"]) < TOL_REFLECT)),
        f"tracking runs; confirmed within {TOL_REFLECT:.0%} while the intent is held; while "
        "it moves, the delay's drag, about 2KT·ẋ, is felt as well")
    row("Transparency improves with the estimate (Z_twidth grows)",
        "§5; (33)",
        lambda r: (f"|Z_twidth| with/without {_g(N(r)['ztwidth_ratio'])}; "
                   f"|Z_tmin| with/without {_g(N(r)['ztmin_ratio'])}",
                   ok(N(r)["ztwidth_ratio"] > 1 and N(r)["ztmin_ratio"] <= 1)),
        "Z_twidth grows by 1/(1 − θ), but so does Z_tmin = h11 (worse); good needs both")
    row("Stable at the chosen gains (Llewellyn, Fig. 5-6 band)",
        "§5; abstract",
        lambda r: (f"{PAPER_BAND[0]:g}-{PAPER_BAND[1]:g} rad/s: min η "
                   f"{_g(N(r)['paper_band_min_eta'], 7)}; {WIDE_BAND[0]:g}-{WIDE_BAND[1]:g}: "
                   f"Re h11 < 0 from {_g(N(r)['wide_first_h11_neg'])} rad/s",
                   ok(N(r)["paper_band_all_stable"])),
        "absolutely stable on the paper's band only; the runs stay bounded "
        "(the simulation is the test beyond it)")
    row("The runs stay bounded with time-varying forces",
        "abstract",
        lambda r: (f"{N(r)['n_runs']} runs, max |x_s| {_g(N(r)['runs_bounded_x'])} rad",
                   ok(math.isfinite(N(r)["runs_bounded_x"]))),
        "every run of the report finished without divergence")
    row("Eq. (18): ṡ1 + e_h + K1 sgn(s1) = 0",
        "§3.2",
        lambda r: (f"residual, printed (18): {_g(N(r)['eq18_printed'])}; "
                   f"ṡ1 = e_h − K1 sat: {_g(N(r)['eq18_ours'])}",
                   ok(N(r)["eq18_printed"] < N(r)["eq18_ours"])),
        "smc run, relative to max |Δs|; tests/test_controller.py::"
        "test_master_sliding_variable_obeys_sdot_equals_e_minus_K1_sat")
    row("Appendix h21 (→ −1 as (31) requires)",
        "Appendix",
        lambda r: (f"at {_g(N(r)['ident_w0'])} rad/s measured {_g(N(r)['h21_measured'])}, "
                   f"printed {_g(N(r)['h21_printed'])}",
                   ok(abs(N(r)["h21_measured"] - N(r)["h21_printed"])
                      < 0.1 * abs(N(r)["h21_measured"]))),
        "doubled minus sign; tests/test_analysis.py::"
        "test_printed_h21_tends_to_plus_one_instead_of_minus_one")
    row("Appendix h12 for θ_m ≠ θ_s",
        "Appendix",
        lambda r: (f"printed/solved at θ_s = {_g(N(r)['h12_theta_s'])}: "
                   f"{_g(N(r)['h12_ratio'])}",
                   ok(abs(N(r)["h12_ratio"] - 1) < 1e-6)),
        "lacks (1 − θ_s)/(1 − θ_m); tests/test_analysis.py::"
        "test_appendix_agrees_where_it_is_right_and_not_where_documented")
    return out


def _verdict(vs: Sequence[str], keys: Sequence[str]) -> str:
    if len(set(vs)) == 1:
        return vs[0]
    return "; ".join(f"{k}: {v}" for k, v in zip(keys, vs, strict=True))


def report_text(results: Sequence[SetResult], quick: bool, figures: dict[str, str]) -> str:
    """REPORT.md."""
    from mj_teleop import __version__
    from mj_teleop.versions import describe

    keys = [r.gs.key for r in results]
    lines = ["# The paper's experiments, redone in simulation", "",
             f"- mj-teleop {__version__}",
             f"- build: {describe()} (the numbers hold on these versions; another mujoco "
             "or numpy moves their last bits)",
             f"- command: `mj-teleop paper{' --quick' if quick else ''}` (the report does not "
             "depend on `--out`)",
             "- scenes (base scene + overrides; SHA-256 of the resolved scene, "
             "`Scene.content_hash()`):", ""]
    lines += ["| run folder | base scene | overrides | hash |", "|---|---|---|---|"]
    for r in results:
        gs = r.gs
        for kind, (sc, _) in r.tracking.items():
            ov = gs.common + gs.tracking + (gs.tracking_quick if quick else ())
            lines.append(f"| runs/{gs.key}-{kind} | {gs.base} | `{' '.join(ov)} "
                         f"controller.kind={kind}` | `{sc.content_hash()[:16]}` |")
        sc = r.push_pd[0]
        ov = gs.common + gs.push + (gs.push_quick if quick else ())
        lines.append(f"| runs/{gs.key}-theta-pd | {gs.base} | `{' '.join(ov)} "
                     f"controller.kind=pd` | `{sc.content_hash()[:16]}` |")
        thetas = ", ".join(f"{x['theta']:g}" for x in r.sweep_rows)
        lines.append(f"| runs/{gs.key}-theta/runs/<hash> | {gs.base} | the same, smc, "
                     f"θ_m = θ_s ∈ {{{thetas}}} | see sweep.csv |")
        lines.append(f"| {gs.base} itself | {gs.base} | - | "
                     f"`{load_scene(gs.base).content_hash()[:16]}` |")
    lines += ["", "## Claims", "",
              "Numbers per gain set: "
              + ", ".join(f"**{r.gs.key}** = {r.gs.title}" for r in results) + ".",
              "", "| # | claim | where | " + " | ".join(keys) + " | verdict | why |",
              "|---|---|---|" + "---|" * len(keys) + "---|---|"]
    for i, c in enumerate(claims(results), 1):
        lines.append(f"| {i} | {c.text} | {c.where} | " + " | ".join(c.numbers)
                     + f" | {_verdict(c.verdicts, keys)} | {c.why} |")
    t2, sc_ = results[0], results[-1]
    k2, ks = t2.base.controller, sc_.base.controller
    ht2, hsc = t2.tracking["smc"][0], sc_.tracking["smc"][0]
    lines += ["", "## The two gain sets", "",
              f"Both use the Table 1 arm (m = {t2.base.plant.m_m:g} kg·m², c = "
              f"{t2.base.plant.c_m:g} N·m·s/rad) and T1 = T2 = {ht2.channel.T1:g} s. "
              f"{t2.gs.key} has Table 2's K = {k2.K_m:g}, B = {k2.B_m:g}; {sc_.gs.key} has "
              f"K = {ks.K_m:g}, B = {ks.B_m:g}, {k2.K_m / ks.K_m:g} times smaller, and its "
              f"operator (K_h {ht2.human.K_h / hsc.human.K_h:g} times, B_h "
              f"{ht2.human.B_h / hsc.human.B_h:g} times) and wall "
              f"({ht2.wall.stiffness / hsc.wall.stiffness:g} times) are softer alike. "
              f"With the printed gains the closed-loop pole −B/m is at "
              f"{-k2.B_m / t2.base.plant.m_m:.3g} rad/s, and the held push of Fig. 9 is "
              f"{_g(t2.numbers['pd_push_f'])} N·m against {_g(sc_.numbers['pd_push_f'])} N·m: "
              f"a human cannot move an arm of {t2.base.plant.m_m:g} kg·m² against K = "
              f"{k2.K_m:g} N·m/rad quickly, which is "
              "why the shipped scenes use the scaled set (README, \"The default gains are "
              "scaled\"). Where only the ratios matter (the desired models (21), (28): "
              "(1 − θ) f/K; the observer) the two sets give the same relative numbers; where "
              "the arm's own m and c matter against K and B (the free loop's roots, the "
              "contact mode) they differ.", ""]
    sections = [
        ("fig5", "Fig. 5: Llewellyn's conditions with and without the estimated force",
         "Re h11, Re h22 and η over {lo:g}-{hi:g} rad/s for smc with θ, smc with θ = 0 and pd "
         "(`runs/<set>-analyze`)."),
        ("fig6", "Fig. 6: the master's frequency response over the paper's band",
         "h11 = F_h/V_m measured in MuJoCo with a multisine (`identify`, `runs/<set>-identify`)"
         " against the analysis."),
        ("fig7", "Fig. 7: without estimated forces (pd)",
         "Position tracking (a) and force reflection (b), at the delays above "
         "(`runs/<set>-pd`)."),
        ("fig8", "Fig. 8: with the estimated forces (smc)",
         "The same operator with smc (`runs/<set>-smc`)."),
        ("fig9", "Fig. 9: position error in contact against θ",
         "A held push against a stiff wall; the mean of x_m − x_s over the ticks in contact in "
         "the last third of each run (`runs/<set>-theta`, `runs/<set>-theta-pd`)."),
        ("fig10", "Fig. 10: estimated against true torques", "The smc run of Fig. 8."),
        ("fig11", "Fig. 11: their spectra",
         "Periodograms of the whole smc run (it starts and ends at rest)."),
    ]
    for key, title, text in sections:
        lines += [f"## {title}", "", text.format(lo=WIDE_BAND[0], hi=WIDE_BAND[1]), ""]
        for r in results:
            n = r.numbers
            extra = {
                "fig6": (f"max |measured/analysis| over the {n['ident_used']} of "
                         f"{n['ident_lines']} lines with coherence ≥ 0.99: h11 "
                         f"{_g(n['ident_h11_db'])} dB, h21 {_g(n['ident_h21_db'])} dB"
                         if n["ident_used"] else
                         f"no line of {n['ident_lines']} has coherence ≥ 0.99 (min "
                         f"{n['ident_min_coh']:.4f})") + f". The experiment's own loop (slave "
                        f"free, torque-source operator), {n['free_loop']}.",
                "fig9": f"max |simulated/closed form − 1| for θ ≤ {THETA_CHECKED:g}: "
                        f"{_g(n['fig9_max_rel'])};"
                        f" pd against f/K: {_g(n['pd_push_rel'])}.",
                "fig11": f"max deviation: human {_g(n['spec_h_db'])} dB, environment "
                         f"{_g(n['spec_e_db'])} dB.",
                "fig5": f"at {_g(n['w0'])} rad/s Re h11 {_g(n['h11_with'], 4)} with, "
                        f"{_g(n['h11_without'], 4)} without; Re h22 {_g(n['h22_with'], 4)} "
                        f"with, {_g(n['h22_without'], 4)} without; max |Δη| "
                        f"{_g(n['eta_diff'])}; Re h11 < 0 from "
                        f"{_g(n['wide_first_h11_neg'])} rad/s.",
                "fig7": f"x_m − x_s in held contact {_g(n['pd_hold_err'])} rad = "
                        f"{_g(n['pd_hold_err'] * r.base.controller.K_m / n['pd_hold_f'])} "
                        "f_e/K.",
                "fig8": f"x_m − x_s in held contact {_g(n['smc_hold_err'])} rad = "
                        f"{_g(n['smc_hold_err'] * r.base.controller.K_m / n['smc_hold_f'])} "
                        "f_e/K.",
                "fig10": f"max |f_h − f̂_h| {_g(n['est_h_max'])} of a peak "
                         f"{_g(n['est_h_peak'])} N·m; max |f_e − f̂_e| {_g(n['est_e_max'])} "
                         f"of {_g(n['est_e_peak'])} N·m.",
            }.get(key, "")
            lines += [f"![{key} {r.gs.key}]({figures[f'{key}_{r.gs.key}']})", "",
                      f"{r.gs.key}: {extra}".rstrip(": "), ""]
    lines += ["## Reproducibility", "",
              "Every number above is computed from the run folders under `runs/` (each is a "
              "normal run folder: `mj-teleop render`, `mj-teleop plot` read it). Running the "
              "same command again gives the same REPORT.md and figures, byte for byte "
              "(the sweeps' `wall_time` column is the only thing that differs).", ""]
    return "\n".join(lines)


@dataclass(frozen=True)
class PaperReport:
    out: Path
    quick: bool
    figures: tuple[str, ...]
    claims: tuple[Claim, ...]


def write_paper(out: str | Path, quick: bool = False,
                progress: Callable[..., None] | None = None) -> PaperReport:
    """Run the report's experiments and write ``out`` (replaced as a whole, with
    ``status.json``): REPORT.md, ``figures/``, ``runs/``.  ``progress(done, total)``
    is called after each task of ``plan(quick)``."""
    from mj_teleop.files import atomic_write_bytes, atomic_write_text
    from mj_teleop.runfolder import OutputFolder, write_status

    folder = OutputFolder(out, "paper")
    total = len(plan(quick))
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    if progress is not None:
        progress(0, total)
    with folder as tmp:
        runs = tmp / "runs"
        runs.mkdir()
        results = [_run_set(gs, quick, runs, tick) for gs in SETS]
        figs = tmp / "figures"
        figs.mkdir()
        names: dict[str, str] = {}
        for r in results:
            k, t = r.gs.key, r.gs.title
            theta = r.tracking["smc"][0].controller.theta_m
            made = {
                "fig5": r.analysis.plot(),
                "fig6": fig_identify(r, f"Fig. 6, {t}: master frequency response"),
                "fig7": fig_tracking(*r.tracking["pd"], f"Fig. 7, {t}: pd (no estimated force)"),
                "fig8": fig_tracking(*r.tracking["smc"],
                                     f"Fig. 8, {t}: smc, θ = {theta:g}"),
                "fig9": fig_theta(r, f"Fig. 9, {t}: contact error against θ"),
                "fig10": fig_estimation(*r.tracking["smc"], f"Fig. 10, {t}: force estimation"),
                "fig11": fig_spectra(*r.tracking["smc"], f"Fig. 11, {t}: spectra"),
            }
            for key, fig in made.items():
                name = f"figures/{key}_{k}.png"
                atomic_write_bytes(tmp / name, _png(fig))
                names[f"{key}_{k}"] = name
        atomic_write_text(tmp / "REPORT.md", report_text(results, quick, names))
        write_status(tmp, "paper", "ok")
        table = tuple(claims(results))
    return PaperReport(folder.out, quick, tuple(sorted(names.values())), table)
