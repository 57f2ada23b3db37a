"""What ``mj-teleop analyze`` computes for a loop, as one frozen result that saves itself.

``analyze`` gathers, from the two-port's numbers and its loads, the main
``StabilityResult``, Fig. 5's variants (with the estimated force, without it,
PD), the transmitted impedance (30) against the wall and the loop's own
terminations; ``SceneAnalysis.save`` writes ``hybrid.npz``, ``stability.json``,
``llewellyn.png`` and ``transparency.png``.  ``mj_teleop.scene.analysis.
analyze_scene`` runs it on a scene.  Pure numpy at import.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.analysis.llewellyn import (
    StabilityResult,
    analyze_stability,
    fig5_axes,
    transmitted_impedance,
    z_tmin,
)
from mj_teleop.analysis.terminated import (
    Loads,
    TerminatedLoop,
    combined_stable,
    terminated_loops,
)
from mj_teleop.analysis.twoport import TwoPortParams
from mj_teleop.budget import memory_budget
from mj_teleop.errors import SceneError

__all__ = ["BYTES_PER_MAP_CELL", "BYTES_PER_POINT", "SceneAnalysis", "analyze",
           "check_analysis_size"]


@dataclass(frozen=True)
class SceneAnalysis:
    """Section 4 for one loop: Llewellyn, Fig. 5's variants, Z_t, its own terminations.

    Attributes:
      name: the scene's name (for titles and ``stability.json``).
      path: the scene's file.
      model: the linear model analysed.
      params: the two-port's parameters analysed.
      loads: the loads analysed.
      result: Llewellyn's criteria for ``model``.
      variants: Fig. 5: ``"with"`` (smc, the scene's θ), ``"without"`` (smc,
        θ = 0), ``"pd"``.
      z_e_wall: the wall's impedance at the joint.
      z_t_wall: Z_t (30) against the wall.
      terminated: ``"contact"`` (if the wall is enabled) and ``"free"``: this
        operator and this wall only (necessary and sufficient).
      delay: which constant delay stands for the channel (``analysis.delays.DELAY_CHOICES``;
        ``params.T1``, ``params.T2`` hold it); varying: the channel is not two
        constant delays (jitter, trace, loss or a packet period), so every verdict
        is for that constant delay, not for the time-varying one.
      own_loop: the scene's own loop where its run rests, linearised on MuJoCo's numbers
        (``jointed_analysis.OwnLoop.to_json_dict``: the control tick's sampled map with
        MuJoCo's contact rows; ``at``, ``contact``, ``grows``, ``reason``,
        ``oscillation``, ``roots``), or None when not asked for.  Where it gives a
        verdict, that is the scene's own-loop verdict (``stable``); the continuous closed
        form of ``terminated`` is the paper's idealisation of the same loop.
    """

    name: str
    path: str | None
    model: str
    params: TwoPortParams
    loads: Loads
    result: StabilityResult
    variants: Mapping[str, StabilityResult]
    z_e_wall: np.ndarray
    z_t_wall: np.ndarray
    terminated: Mapping[str, TerminatedLoop]
    delay: str = "nominal"
    varying: bool = False
    own_loop: Mapping[str, Any] | None = None

    @property
    def stable(self) -> bool | None:
        """Is this scene's own loop stable: True, False, or None (undetermined).  MuJoCo's
        verdict where the run rests (``own_loop``) where it gives one, else the closed
        form's over every termination (None: the roots of some termination could not be
        located)."""
        if self.stable_from == "sampled":
            return not self.own_loop["grows"]
        return combined_stable(self.terminated.values())

    @property
    def stable_from(self) -> str:
        """Which model gave ``stable``: ``"sampled"`` (MuJoCo's, ``own_loop``) or
        ``"closed form"`` (``terminated``)."""
        if self.own_loop is not None and self.own_loop["grows"] is not None:
            return "sampled"
        return "closed form"

    def summary_lines(self) -> list[str]:
        """Llewellyn's verdict (noting a varying channel's stand-in delay) and this
        scene's own terminated loops in closed form; with ``own_loop``, a third line:
        MuJoCo's verdict and how far the closed form's rate is from it."""
        name = f"{self.name} ({self.model})"
        note = ""
        if self.varying:
            p = self.params
            note = (f" [{self.delay} delay T1 = {p.T1:.4g} s, T2 = {p.T2:.4g} s: the channel "
                    "varies, and this is the loop with that constant delay; absolute stability "
                    "under a time-varying delay is not what it proves]")
        lines = [f"{name}: {self.result.summary()}{note}",
                 f"{name}, this scene's own loop"
                 + (", the continuous closed form" if self.own_loop is not None else "")
                 + ": " + "; ".join(loop.summary() for loop in self.terminated.values())]
        if self.own_loop is not None:
            lines.append(f"{name}, this scene's own loop in MuJoCo: {self._own_line()}")
        return lines

    def _own_line(self) -> str:
        """``own_loop`` in words, and how far the closed form of the same termination is."""
        own = self.own_loop
        where = ("" if own["at"] is None else
                 f" at t = {own['at']:g} s ({'in' if own['contact'] else 'no'} contact)")
        if own["grows"] is None:
            return (f"no verdict{where} ({own['reason']}); the verdict is the closed "
                    "form's")
        if own["reason"]:  # a verdict with a reason: the run itself diverged
            return f"{'grows' if own['grows'] else 'settles'}{where} ({own['reason']})"
        text = (f"{'grows' if own['grows'] else 'settles'}{where}, the control tick's "
                "sampled map with MuJoCo's contact rows")
        if own["oscillation"] is not None:
            re, im = own["oscillation"]
            text += f": rightmost oscillation {re:+.3g} 1/s at {im:.4g} rad/s"
            loop = self.terminated.get("contact" if own["contact"] else "free")
            if loop is not None and loop.located and loop.rightmost:
                r = loop.rightmost[0]
                gap = abs(r.real - re) / abs(re) if re else math.inf
                text += (f"; the closed form's {loop.label}: {r.real:+.3g} 1/s at "
                         f"{r.imag:.4g} rad/s ({gap:.0%} from MuJoCo's rate)")
        return text

    def arrays(self) -> dict[str, np.ndarray]:
        """``hybrid.npz``: the main result's arrays, Z_e and Z_t, each variant's h and η."""
        arrays = self.result.arrays()
        model = arrays.pop("model")
        arrays.update({"z_e_wall": self.z_e_wall, "z_t_wall": self.z_t_wall, "model": model})
        for name, v in self.variants.items():
            for key in ("h11", "h12", "h21", "h22"):
                i, j = int(key[1]) - 1, int(key[2]) - 1
                arrays[f"{name}_{key}"] = v.h[:, i, j]
            arrays[f"{name}_eta"] = v.eta
        return arrays

    def to_json_dict(self) -> dict[str, Any]:
        """``stability.json``.  ``stable`` (top level) is the scene's own loop: true,
        false, or null when undetermined; ``stable_from`` which model said it (``stable``);
        ``terminated_loop.stable`` the closed form's, ``own_loop`` MuJoCo's, if made."""
        info = self.result.to_json_dict()
        info.update({
            "scene": self.name,
            "scene_path": self.path,
            "params": {k: float(v) for k, v in vars(self.params).items()
                       if k not in ("options", "delay_terms")},
            "fig5": {name: {"absolutely_stable": v.absolutely_stable,
                            "min_eta": v.to_json_dict()["min_eta"],
                            "min_re_h11": v.min_re_h11, "min_re_h22": v.min_re_h22,
                            "w_first_re_h11_negative": v.w_first_re_h11_negative}
                     for name, v in self.variants.items()},
            "stable": self.stable,
            "stable_from": self.stable_from,
            "delay": {"choice": self.delay, "channel_varies": self.varying,
                      "T1": float(self.params.T1), "T2": float(self.params.T2)},
            "terminated_loop": {
                "stable": combined_stable(self.terminated.values()),
                **{k: t.to_json_dict() for k, t in self.terminated.items()}},
        })
        if self.own_loop is not None:
            info["own_loop"] = dict(self.own_loop)
        return info

    def save(self, folder: str | Path) -> list[Path]:
        """Write hybrid.npz, stability.json, llewellyn.png (Fig. 5) and transparency.png
        into ``folder``, each atomically; return their paths."""
        from mj_teleop.analysis._io import DPI, output_folder
        from mj_teleop.files import atomic_write_bytes, atomic_write_text, npz_bytes, png_bytes

        out = output_folder(folder)
        paths = [out / "hybrid.npz", out / "stability.json", out / "llewellyn.png",
                 out / "transparency.png"]
        atomic_write_bytes(paths[0], npz_bytes(self.arrays()))
        atomic_write_text(paths[1], json.dumps(self.to_json_dict(), indent=2) + "\n")
        atomic_write_bytes(paths[2], png_bytes(self.plot(), DPI))
        atomic_write_bytes(paths[3], png_bytes(self.plot_transparency(), DPI))
        return paths

    def plot(self, fig: Any = None) -> Any:
        """Fig. 5: Re h11, Re h22 and η of the three variants; returns the figure."""
        from mj_teleop.analysis._io import new_figure

        c = self.params
        labels = {"with": f"with estimated force (smc, θ = {c.theta_m:g}/{c.theta_s:g})",
                  "without": "without (smc, θ = 0)", "pd": "PD, true forces (Fig. 7)"}
        styles = {"with": "-", "without": "--", "pd": ":"}  # η "with" = "without" if θ_m = θ_s
        fig = new_figure((7.5, 8.5)) if fig is None else fig
        axes = fig.subplots(3, 1, sharex=True)
        for name, v in self.variants.items():
            v.plot(axes=axes, label=labels[name], style=styles[name])
        fig5_axes(axes)
        finite = np.concatenate([v.eta[np.isfinite(v.eta)] for v in self.variants.values()])
        if finite.size:  # clip the plot (not the data) to where the η = 1 line is readable
            axes[2].set_ylim(max(min(finite.min(), 0.0), -5.0) - 0.1,
                             min(max(finite.max(), 2.0), 10.0) + 0.1)
        axes[0].legend(fontsize=8)
        p = self.params  # the delays analysed (the channel's nominal ones unless it varies)
        fig.suptitle(f"Llewellyn's conditions, {self.name}: T1 = {p.T1:g} s, "
                     f"T2 = {p.T2:g} s, K = {c.K_m:g}/{c.K_s:g}, B = {c.B_m:g}/{c.B_s:g}",
                     fontsize=10)
        fig.tight_layout()
        return fig

    def plot_transparency(self, fig: Any = None) -> Any:
        """|Z_t| (30) in free motion (= |Z_tmin|, 32) and against the wall; returns the figure."""
        from mj_teleop.analysis._io import new_figure

        res, wall = self.result, self.loads
        fig = new_figure((7.5, 4.5)) if fig is None else fig
        ax = fig.subplots()
        ax.loglog(res.w, np.abs(z_tmin(res.h)), label="|Z_t|, free motion (Z_e = 0) = |Z_tmin|")
        ax.loglog(res.w, np.abs(self.z_t_wall),
                  label=f"|Z_t|, wall (k = {wall.wall_stiffness:g} N/m, b = "
                        f"{wall.wall_damping:g} N·s/m, M = {wall.wall_mass:g} kg)"
                        + ("" if wall.wall_enabled else " [wall disabled]"))
        ax.loglog(res.w, np.abs(self.z_e_wall), ls="--", label="|Z_e|, wall at the joint")
        ax.set_xlabel("ω (rad/s)")
        ax.set_ylabel("|Z| (N·m·s/rad)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(f"Transmitted impedance (30), {self.name}, {self.model}",
                     fontsize=10)
        fig.tight_layout()
        return fig


def analyze(params: TwoPortParams, loads: Loads, w: np.ndarray, model: str = "smc", *,
            name: str = "loop", path: str | None = None, delay: str = "nominal",
            varying: bool = False) -> SceneAnalysis:
    """Everything ``analyze`` reports for a loop over the ω grid ``w`` (rad/s).

    ``params`` hold the constant delays that stand for the channel (``delay`` says which,
    ``analysis.delays.DELAY_CHOICES``; ``varying``: the channel is not two constant
    delays); ``name``, ``path``: the scene's, for the titles and ``stability.json``.
    """
    variants = {
        # Fig. 5: "with" = the scene's θ, "without" = the same gains with θ = 0.
        "with": analyze_stability(params, w, "smc"),
        "without": analyze_stability(params.replace(theta_m=0.0, theta_s=0.0), w, "smc"),
        "pd": analyze_stability(params, w, "pd"),
    }
    # The main result is one of the variants unless the model is another one.
    same = {"smc": "with", "pd": "pd"}.get(model)
    res = variants[same] if same else analyze_stability(params, w, model)
    z_e = loads.wall_impedance(1j * w)
    return SceneAnalysis(name=name, path=path, model=model, params=params, loads=loads,
                         result=res, variants=variants, z_e_wall=z_e,
                         z_t_wall=transmitted_impedance(res.h, z_e),
                         terminated=terminated_loops(params, loads, model),
                         delay=delay, varying=varying)


#: Memory of an analysis per frequency (bytes).  tracemalloc measures a peak of
#: 1.2 KiB a frequency at 2·10^5 points (contact_wall, smc_boundary, with the
#: figures); it does not see Agg's own C++ buffers, so the estimate takes 4 KiB.
BYTES_PER_POINT = 4096
#: A map keeps five (ny, nx) arrays: two bool, three float64.
BYTES_PER_MAP_CELL = 26

def check_analysis_size(points: int, map_points: int | None = None) -> None:
    """Refuse a grid of ``points`` frequencies (and a ``map_points`` x ``map_points`` map)
    whose analysis would not fit in ``memory_budget()``, with the estimate.

    Raises:
      SceneError: naming ``points`` or ``map_points``, the estimate and what fits.
    """
    budget = memory_budget()
    need = points * BYTES_PER_POINT
    if need > budget:
        raise SceneError(
            f"points = {points}: the analysis would hold about {need / 2**30:.3g} GiB "
            f"({BYTES_PER_POINT} bytes a frequency), more than the {budget / 2**30:.3g} GiB "
            f"budget (half this machine's memory); use points <= {budget // BYTES_PER_POINT}")
    if map_points is not None:
        cells = map_points ** 2
        need = cells * BYTES_PER_MAP_CELL + points * BYTES_PER_POINT
        if need > budget:
            limit = int(((budget - points * BYTES_PER_POINT) / BYTES_PER_MAP_CELL) ** 0.5)
            raise SceneError(
                f"map_points = {map_points}: a {map_points} x {map_points} map would hold "
                f"about {need / 2**30:.3g} GiB, more than the {budget / 2**30:.3g} GiB budget "
                f"(half this machine's memory); use map_points <= {limit}")
