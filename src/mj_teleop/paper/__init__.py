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

One concept a module, in the order the report is made:

* ``sets.py``: the gain sets, the θ grid, the bands, ``plan`` (the task list);
* ``runs.py``: one set's runs, analyses and identification (``run_set``, ``SetResult``);
* ``measure.py``: the masks, spectra and residuals, and ``numbers``: every number quoted;
* ``figures.py``: Figs. 5-11, each on a ``Figure`` of its own;
* ``claim_table.py``: the claims as data (``CLAIMS``, ``ClaimSpec``, ``Check``) and the
  one evaluator (``evaluate``, ``claims``) that turns them into the table's rows;
* ``templates.py``: how a number is written, and the templates the claims and captions
  are in;
* ``report.py``: REPORT.md (``report_text``) and ``write_paper``.
"""

from __future__ import annotations

from mj_teleop.paper.claim_table import (
    CLAIMS,
    CONFIRMED,
    NOT_CONFIRMED,
    NOT_TESTABLE,
    TOL_CLOSED,
    TOL_CONST,
    TOL_RATIO,
    TOL_REFLECT,
    TOL_TRACK,
    Check,
    Claim,
    ClaimSpec,
    claims,
    evaluate,
)
from mj_teleop.paper.figures import (
    fig_estimation,
    fig_identify,
    fig_spectra,
    fig_theta,
    fig_tracking,
)
from mj_teleop.paper.measure import (
    SPECTRUM_RANGE_DB,
    THETA_CHECKED,
    eq18_residuals,
    hold_mask,
    observer_gain,
    settled_mask,
    spectra,
    spectrum_check,
)
from mj_teleop.paper.report import PaperReport, report_text, write_paper
from mj_teleop.paper.runs import SetResult, run_set, scene_analysis
from mj_teleop.paper.sets import (
    ANALYSIS_POINTS,
    IDENTIFY,
    IDENTIFY_QUICK,
    PAPER_BAND,
    SETS,
    THETAS,
    THETAS_QUICK,
    WIDE_BAND,
    GainSet,
    plan,
)

__all__ = [
    "ANALYSIS_POINTS",
    "CLAIMS",
    "CONFIRMED",
    "IDENTIFY",
    "IDENTIFY_QUICK",
    "NOT_CONFIRMED",
    "NOT_TESTABLE",
    "PAPER_BAND",
    "SETS",
    "SPECTRUM_RANGE_DB",
    "THETAS",
    "THETAS_QUICK",
    "THETA_CHECKED",
    "TOL_CLOSED",
    "TOL_CONST",
    "TOL_RATIO",
    "TOL_REFLECT",
    "TOL_TRACK",
    "WIDE_BAND",
    "Check",
    "Claim",
    "ClaimSpec",
    "GainSet",
    "PaperReport",
    "SetResult",
    "claims",
    "eq18_residuals",
    "evaluate",
    "fig_estimation",
    "fig_identify",
    "fig_spectra",
    "fig_theta",
    "fig_tracking",
    "hold_mask",
    "observer_gain",
    "plan",
    "report_text",
    "run_set",
    "scene_analysis",
    "settled_mask",
    "spectra",
    "spectrum_check",
    "write_paper",
]
