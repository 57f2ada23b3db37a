"""REPORT.md, and ``write_paper``: the whole report written into one output folder.

``report_text`` is its sections in order (header, scenes, claims, the two gain sets,
Figs. 5-11, reproducibility), each a small function of the results; the figure
sections are data (``FIGURE_SECTIONS``: title, text, caption template).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mj_teleop.paper.claim_table import CONSTANTS, Claim, claims
from mj_teleop.paper.figures import png, set_figures
from mj_teleop.paper.runs import SetResult, run_set
from mj_teleop.paper.sets import SETS, plan
from mj_teleop.paper.templates import fill, number
from mj_teleop.scene import load_scene

__all__ = ["FIGURE_SECTIONS", "FigureSection", "PaperReport", "report_text", "write_paper"]


def _identify_caption(n: dict[str, Any]) -> str:
    """Fig. 6's caption: the fit over the coherent lines, or that there is none."""
    if n["ident_used"]:
        fit = ("max |measured/analysis| over the {ident_used:plain} of {ident_lines:plain} "
               "lines with coherence ≥ 0.99: h11 {ident_h11_db} dB, h21 {ident_h21_db} dB")
    else:
        fit = "no line of {ident_lines:plain} has coherence ≥ 0.99 (min {ident_min_coh:.4f})"
    return fill(fit + ". The experiment's own loop (slave free, torque-source operator), "
                "{free_loop:plain}.", n)


@dataclass(frozen=True)
class FigureSection:
    """One figure's section: its ``## title``, the text under it (a template of the
    constants), and the caption under each gain set's figure (a template of the set's
    numbers and the constants, or a function of the numbers)."""

    key: str
    title: str
    text: str
    caption: str | Callable[[dict[str, Any]], str]


FIGURE_SECTIONS: tuple[FigureSection, ...] = (
    FigureSection(
        "fig5", "Fig. 5: Llewellyn's conditions with and without the estimated force",
        "Re h11, Re h22 and η over {WIDE_BAND[0]:g}-{WIDE_BAND[1]:g} rad/s for smc with θ, "
        "smc with θ = 0 and pd (`runs/<set>-analyze`).",
        "at {w0} rad/s Re h11 {h11_with:sig4} with, {h11_without:sig4} without; Re h22 "
        "{h22_with:sig4} with, {h22_without:sig4} without; max |Δη| {eta_diff}; Re h11 < 0 "
        "from {wide_first_h11_neg} rad/s."),
    FigureSection(
        "fig6", "Fig. 6: the master's frequency response over the paper's band",
        "h11 = F_h/V_m measured in MuJoCo with a multisine (`identify`, `runs/<set>-identify`)"
        " against the analysis.",
        _identify_caption),
    FigureSection(
        "fig7", "Fig. 7: without estimated forces (pd)",
        "Position tracking (a) and force reflection (b), at the delays above "
        "(`runs/<set>-pd`).",
        "x_m − x_s in held contact {pd_hold_err} rad = {pd_hold_err_fK} f_e/K."),
    FigureSection(
        "fig8", "Fig. 8: with the estimated forces (smc)",
        "The same operator with smc (`runs/<set>-smc`).",
        "x_m − x_s in held contact {smc_hold_err} rad = {smc_hold_err_fK} f_e/K."),
    FigureSection(
        "fig9", "Fig. 9: position error in contact against θ",
        "A held push against a stiff wall; the mean of x_m − x_s over the ticks in contact in "
        "the last third of each run (`runs/<set>-theta`, `runs/<set>-theta-pd`).",
        "max |simulated/closed form − 1| for θ ≤ {THETA_CHECKED:g}: {fig9_max_rel}; "
        "pd against f/K: {pd_push_rel}."),
    FigureSection(
        "fig10", "Fig. 10: estimated against true torques", "The smc run of Fig. 8.",
        "max |f_h − f̂_h| {est_h_max} of a peak {est_h_peak} N·m; max |f_e − f̂_e| "
        "{est_e_max} of {est_e_peak} N·m."),
    FigureSection(
        "fig11", "Fig. 11: their spectra",
        "Periodograms of the whole smc run (it starts and ends at rest).",
        "max deviation: human {spec_h_db} dB, environment {spec_e_db} dB."),
)


def report_text(results: Sequence[SetResult], quick: bool, figures: dict[str, str]) -> str:
    """REPORT.md."""
    return "\n".join(_header(quick) + _scenes_table(results, quick) + _claims_table(results)
                     + _gain_sets(results) + _figure_sections(results, figures)
                     + _reproducibility())


def _header(quick: bool) -> list[str]:
    """The title, the version, the build and the command."""
    from mj_teleop.versions import VERSION as __version__
    from mj_teleop.versions import describe

    return ["# The paper's experiments, redone in simulation", "",
            f"- mj-teleop {__version__}",
            f"- build: {describe()} (the numbers hold on these versions; another mujoco "
            "or numpy moves their last bits)",
            f"- command: `mj-teleop paper{' --quick' if quick else ''}` (the report does not "
            "depend on `--out`)",
            "- scenes (base scene + overrides; SHA-256 of the resolved scene, "
            "`Scene.content_hash()`):", ""]


def _scenes_table(results: Sequence[SetResult], quick: bool) -> list[str]:
    """Each run folder's base scene, overrides and scene hash."""
    lines = ["| run folder | base scene | overrides | hash |", "|---|---|---|---|"]
    for r in results:
        gs = r.gs
        for kind, (sc, _) in r.tracking.items():
            ov = gs.common + gs.tracking_overrides(quick)
            lines.append(f"| runs/{gs.key}-{kind} | {gs.base} | `{' '.join(ov)} "
                         f"controller.kind={kind}` | `{sc.content_hash()[:16]}` |")
        sc = r.push_pd[0]
        ov = gs.common + gs.push_overrides(quick)
        lines.append(f"| runs/{gs.key}-theta-pd | {gs.base} | `{' '.join(ov)} "
                     f"controller.kind=pd` | `{sc.content_hash()[:16]}` |")
        thetas = ", ".join(f"{x['theta']:g}" for x in r.sweep_rows)
        lines.append(f"| runs/{gs.key}-theta/runs/<hash> | {gs.base} | the same, smc, "
                     f"θ_m = θ_s ∈ {{{thetas}}} | see sweep.csv |")
        lines.append(f"| {gs.base} itself | {gs.base} | - | "
                     f"`{load_scene(gs.base).content_hash()[:16]}` |")
    return lines


def _verdict(vs: Sequence[str], keys: Sequence[str]) -> str:
    """One verdict if the gain sets agree, else each set's."""
    if len(set(vs)) == 1:
        return vs[0]
    return "; ".join(f"{k}: {v}" for k, v in zip(keys, vs, strict=True))


def _claims_table(results: Sequence[SetResult]) -> list[str]:
    """## Claims: one row a claim (``claim_table.CLAIMS``), a column a gain set."""
    keys = [r.gs.key for r in results]
    lines = ["", "## Claims", "",
             "Numbers per gain set: "
             + ", ".join(f"**{r.gs.key}** = {r.gs.title}" for r in results) + ".",
             "", "| # | claim | where | " + " | ".join(keys) + " | verdict | why |",
             "|---|---|---|" + "---|" * len(keys) + "---|---|"]
    rows: list[Claim] = claims(results)
    for i, c in enumerate(rows, 1):
        lines.append(f"| {i} | {c.text} | {c.where} | " + " | ".join(c.numbers)
                     + f" | {_verdict(c.verdicts, keys)} | {c.why} |")
    return lines


def _gain_sets(results: Sequence[SetResult]) -> list[str]:
    """## The two gain sets: what differs between Table 2's and the scaled gains."""
    t2, sc_ = results[0], results[-1]
    k2, ks = t2.base.controller, sc_.base.controller
    ht2, hsc = t2.tracking["smc"][0], sc_.tracking["smc"][0]
    return ["", "## The two gain sets", "",
            f"Both use the Table 1 arm (m = {t2.base.plant.m_m:g} kg·m², c = "
            f"{t2.base.plant.c_m:g} N·m·s/rad) and T1 = T2 = {ht2.channel.T1:g} s. "
            f"{t2.gs.key} has Table 2's K = {k2.K_m:g}, B = {k2.B_m:g}; {sc_.gs.key} has "
            f"K = {ks.K_m:g}, B = {ks.B_m:g}, {k2.K_m / ks.K_m:g} times smaller, and its "
            f"operator (K_h {ht2.human.K_h / hsc.human.K_h:g} times, B_h "
            f"{ht2.human.B_h / hsc.human.B_h:g} times) and wall "
            f"({ht2.wall.stiffness / hsc.wall.stiffness:g} times) are softer alike. "
            f"With the printed gains the closed-loop pole −B/m is at "
            f"{-k2.B_m / t2.base.plant.m_m:.3g} rad/s, and the held push of Fig. 9 is "
            f"{number(t2.numbers['pd_push_f'])} N·m against "
            f"{number(sc_.numbers['pd_push_f'])} N·m: "
            f"a human cannot move an arm of {t2.base.plant.m_m:g} kg·m² against K = "
            f"{k2.K_m:g} N·m/rad quickly, which is "
            "why the shipped scenes use the scaled set (README, \"The default gains are "
            "scaled\"). Where only the ratios matter (the desired models (21), (28): "
            "(1 − θ) f/K; the observer) the two sets give the same relative numbers; where "
            "the arm's own m and c matter against K and B (the free loop's roots, the "
            "contact mode) they differ.", ""]


def _figure_sections(results: Sequence[SetResult], figures: dict[str, str]) -> list[str]:
    """## Fig. 5 ... ## Fig. 11: each set's figure and its caption (``FIGURE_SECTIONS``)."""
    lines: list[str] = []
    for s in FIGURE_SECTIONS:
        lines += [f"## {s.title}", "", fill(s.text, CONSTANTS), ""]
        for r in results:
            if callable(s.caption):
                caption = s.caption(r.numbers)
            else:
                caption = fill(s.caption, r.numbers, CONSTANTS)
            lines += [f"![{s.key} {r.gs.key}]({figures[f'{s.key}_{r.gs.key}']})", "",
                      f"{r.gs.key}: {caption}".rstrip(": "), ""]
    return lines


def _reproducibility() -> list[str]:
    return ["## Reproducibility", "",
            "Every number above is computed from the run folders under `runs/` (each is a "
            "normal run folder: `mj-teleop render`, `mj-teleop plot` read it). Running the "
            "same command again gives the same REPORT.md and figures, byte for byte "
            "(the sweeps' `wall_time` column is the only thing that differs).", ""]


@dataclass(frozen=True)
class PaperReport:
    """What ``write_paper`` wrote: the folder, the figures (relative paths) and the table."""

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
        results = [run_set(gs, quick, runs, tick) for gs in SETS]
        figs = tmp / "figures"
        figs.mkdir()
        names: dict[str, str] = {}
        for r in results:
            for key, fig in set_figures(r).items():
                name = f"figures/{key}_{r.gs.key}.png"
                atomic_write_bytes(tmp / name, png(fig))
                names[f"{key}_{r.gs.key}"] = name
        atomic_write_text(tmp / "REPORT.md", report_text(results, quick, names))
        write_status(tmp, "paper", "ok")
        table = tuple(claims(results))
    return PaperReport(folder.out, quick, tuple(sorted(names.values())), table)
