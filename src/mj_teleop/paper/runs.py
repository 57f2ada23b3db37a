"""The report's experiments for one gain set: its runs, analyses and identification.

``run_set`` runs the tasks of ``sets.plan`` for one set in order, writes each one's
folder under ``OUT/runs`` (ordinary run folders, a sweep folder, an ``analyze`` and an
``identify`` folder), and returns them as a ``SetResult`` with its ``measure.numbers``.
MuJoCo, the sweep and the analysis are imported where used.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.paper.measure import numbers, theta_row
from mj_teleop.paper.sets import (
    ANALYSIS_POINTS,
    PAPER_BAND,
    WIDE_BAND,
    GainSet,
    identify_band,
    theta_grid,
)
from mj_teleop.scene import Scene

__all__ = ["SetResult", "run_set", "scene_analysis"]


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


def _scene_with_controller_kind(scene: Scene, kind: str) -> Scene:
    """The scene with only its controller's ``kind`` replaced (gains, θ and options kept):
    the same experiment under pd or smc."""
    return scene.replace(controller=dataclasses.replace(scene.controller, kind=kind))


def run_set(gs: GainSet, quick: bool, runs: Path, tick: Callable[[], None]) -> SetResult:
    """Run one gain set's tasks (``plan``'s order; ``tick()`` after each), their folders
    under ``runs``."""
    base, tracking, push = gs.scenes(quick)
    track = _tracking_runs(gs, tracking, runs, tick)
    push_pd, rows = _theta_runs(gs, push, quick, runs, tick)
    ident = _identification(gs, base, tracking, quick, runs, tick)
    an, paper_band, wide_band = _analyses(gs, base, track["smc"][0], quick, runs, tick)
    free_loop = _free_loop(gs, base, tracking, ident)
    result = SetResult(gs, base, track, push_pd, rows, an, paper_band, wide_band, ident,
                       free_loop, {})
    result.numbers = numbers(result)
    return result


def _keep(runs: Path, name: str, scene: Scene, traj: Any) -> None:
    """``runs/name``: an ordinary run folder, with its plot."""
    from mj_teleop import runfolder
    from mj_teleop.plot import PLOT_NAME, write_plot

    folder = runs / name
    folder.mkdir(parents=True)
    runfolder.write_run(folder, scene, traj)
    write_plot(traj, scene, folder / PLOT_NAME, name=name)
    runfolder.write_status(folder, "paper", "ok")


def _tracking_runs(gs: GainSet, tracking: Scene, runs: Path,
                   tick: Callable[[], None]) -> dict[str, tuple[Scene, Any]]:
    """Figs. 7, 8, 10, 11: the tracking experiment under pd and smc."""
    from mj_teleop import simulate

    track: dict[str, tuple[Scene, Any]] = {}
    for kind in ("pd", "smc"):
        sc = _scene_with_controller_kind(tracking, kind)
        traj = simulate.run(sc)
        _keep(runs, f"{gs.key}-{kind}", sc, traj)
        track[kind] = (sc, traj)
        tick()
    return track


def _theta_runs(gs: GainSet, push: Scene, quick: bool, runs: Path,
                tick: Callable[[], None]) -> tuple[tuple[Scene, Any], list[dict[str, Any]]]:
    """Fig. 9: the held push under pd, and under smc over θ (a sweep whose runs are kept);
    (pd's scene and run, one ``measure.theta_row`` per θ)."""
    import importlib

    from mj_teleop import runfolder, simulate

    # The package attribute mj_teleop.sweep is the function; the module by name.
    sweep_module = importlib.import_module("mj_teleop.sweep")
    sc = _scene_with_controller_kind(push, "pd")
    push_pd = (sc, simulate.run(sc))
    _keep(runs, f"{gs.key}-theta-pd", *push_pd)
    tick()
    thetas = theta_grid(quick)
    theta_dir = runs / f"{gs.key}-theta"
    res = sweep_module.sweep(_scene_with_controller_kind(push, "smc"), {},
                             zip={"controller.theta_m": list(thetas),
                                  "controller.theta_s": list(thetas)},
                             out=theta_dir, keep_runs=True,
                             progress=lambda done, total, failed=0: tick() if done else None)
    for row in res.rows:
        if row["status"] != "ok":
            raise RuntimeError(f"paper: the θ sweep of {gs.key} point {row['point']}: "
                               f"{row['status']}: {row['error']}")
    runfolder.write_status(theta_dir, "sweep", "ok")
    K = push.controller.K_m
    rows = [theta_row(row, runfolder.load_run(theta_dir / "runs" / row["hash"])[1], K)
            for row in res.rows]
    return push_pd, rows


def _identification(gs: GainSet, base: Scene, tracking: Scene, quick: bool, runs: Path,
                    tick: Callable[[], None]) -> Any:
    """Fig. 6: the master's frequency response measured in MuJoCo (``identify``)."""
    from mj_teleop.identify import identify

    w_min, w_max, lines, periods = identify_band(quick)
    ident = identify(base.replace(controller=tracking.controller), None, w_min, w_max, lines,
                     periods, gs.identify_amplitude)
    _save_identification(ident, runs / f"{gs.key}-identify")
    tick()
    return ident


def _analyses(gs: GainSet, base: Scene, smc_scene: Scene, quick: bool, runs: Path,
              tick: Callable[[], None]) -> tuple[Any, dict[float, Any], dict[float, Any]]:
    """Fig. 5 (``analyze_scene``'s variants; the scene's own loop is what the runs test, so
    its root search, undetermined for paper_table2, is not repeated here) and Llewellyn
    over θ on the paper band and the wide band: (analysis, paper band, wide band)."""
    from mj_teleop.analysis import analyze_stability, frequency_grid
    from mj_teleop.scene.blocks import twoport_params

    thetas = theta_grid(quick)
    w_wide = frequency_grid(*WIDE_BAND, ANALYSIS_POINTS, dt=base.sim.dt)
    an = scene_analysis(smc_scene, w_wide)
    _save_analysis(an, runs / f"{gs.key}-analyze")
    params = twoport_params(smc_scene)
    w_paper = frequency_grid(*PAPER_BAND, 400, dt=base.sim.dt)
    paper_band = {th: analyze_stability(params.replace(theta_m=th, theta_s=th), w_paper, "smc")
                  for th in thetas}
    wide_band = {th: analyze_stability(params.replace(theta_m=th, theta_s=th), w_wide, "smc")
                 for th in thetas}
    tick()
    return an, paper_band, wide_band


def _free_loop(gs: GainSet, base: Scene, tracking: Scene, ident: Any) -> str:
    """The identify experiment's own loop (slave free, torque-source operator), where
    ``gs.free_loop_roots`` says to locate its roots."""
    if not gs.free_loop_roots:
        return "not located (README: hundreds of roots near the axis; the runs answer)"
    from mj_teleop.scene.analysis import scene_terminated_loops

    free_scene = base.replace(controller=tracking.controller,
                              wall=dataclasses.replace(base.wall, enabled=False))
    return scene_terminated_loops(free_scene, ident.model)["free"].summary()


def scene_analysis(scene: Scene, w: np.ndarray) -> Any:
    """Fig. 5's ``SceneAnalysis`` (``scene.analysis.analyze_scene``'s variants: with the estimated
    force, without it, pd, and Z_t against the wall) without the terminated-loop roots."""
    from mj_teleop.analysis import (
        SceneAnalysis,
        analyze_stability,
        transmitted_impedance,
    )
    from mj_teleop.scene.analysis import loads
    from mj_teleop.scene.blocks import twoport_params

    params, ld = twoport_params(scene), loads(scene)
    variants = {"with": analyze_stability(params, w, "smc"),
                "without": analyze_stability(params.replace(theta_m=0.0, theta_s=0.0), w, "smc"),
                "pd": analyze_stability(params, w, "pd")}
    z_e = ld.wall_impedance(1j * w)
    return SceneAnalysis(name=scene.name, path=str(scene.path) if scene.path else None,
                         model="smc", params=params, loads=ld, result=variants["with"],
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
