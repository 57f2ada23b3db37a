"""The contact verdict (metrics.py, "The verdict"): a fitted growth rate carries its
uncertainty, and the metric says undetermined where it cannot tell (STYLE.md §20).

First the rule on closed forms (an exponential, bursts, a constant envelope; the arm's
joints together) and what the tables that read it make of the text; then, on MuJoCo runs
nudged by 1e-9 (``tests/verdicts.py``), the calibration: the chaotic case (the passivity
layer over a delayed PD on a stiff, lightly damped wall), whose nudged runs fit rates of
both signs, is undetermined on every one of them; every shipped scene, and a stiff,
lightly damped wall under every kind, gives one verdict on all its nudged runs, the
rate's sign wherever the envelope is exponential.
"""

from __future__ import annotations

import csv
import glob
import math
from pathlib import Path

import numpy as np
import pytest
from verdicts import NUDGES, STIFF_WALL_PD, _run, nudged, walls

from mj_teleop import metrics
from mj_teleop.metrics import GrowthFit, oscillation_growth_fit, oscillation_growth_rate
from mj_teleop.trajectory import ARM_COLUMNS, COLUMNS, JOINT_COLUMNS, Trajectory

T = np.arange(30000) * 1e-3  # 30 s at 1 ms: the window is the last 10 s


def _traj(x_s: np.ndarray, contact: bool = True) -> Trajectory:
    cols = {c: np.zeros(x_s.shape if c in JOINT_COLUMNS else T.shape) for c in COLUMNS}
    if x_s.ndim == 2:
        cols.update({c: np.zeros((T.size, x_s.shape[1] if c in ("h_m", "h_s") else 3))
                     for c in ARM_COLUMNS})
        cols["x_m"] = np.zeros_like(x_s)
    cols["t"], cols["x_s"] = T, x_s
    cols["contact"] = np.full(T.shape, contact, dtype=bool)
    return Trajectory(columns=cols)


def decaying(sigma: float = -0.1) -> np.ndarray:
    return 0.3 + 1e-3 * np.exp(sigma * T) * np.sin(12.4 * T + 0.4)


def bursts() -> np.ndarray:
    # ln(envelope) swings by ±1.5 every 4 s around no trend: the bursts of the layer.
    return 0.3 + 1e-3 * np.exp(1.5 * np.sin(2 * np.pi * T / 4.0)) * np.sin(20.0 * T)


# -- the rule on closed forms ---------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.1, -0.1, 0.5, -0.5])
def test_an_exponential_keeps_its_rate_bit_for_bit_and_gets_its_sign(sigma):
    y = 0.3 + 1e-3 * np.exp(sigma * T) * np.sin(30.0 * T + 0.4)
    w = T >= 20.0
    fit = oscillation_growth_fit(T[w], y[w])
    assert fit.rate == oscillation_growth_rate(T[w], y[w])  # the same number as before
    assert fit.rate == pytest.approx(sigma, abs=1e-3)
    # the two halves fit the same exponential: the error is the sampling of the extrema
    assert fit.err < 1e-3 and fit.envelope_ratio < 1e-2
    m = metrics.compute(_traj(y))
    assert m["contact_verdict"] == ("grows" if sigma > 0 else "settles")
    assert m["contact_settles"] is (sigma < 0)
    assert m["contact_growth_rate_err"] == fit.err
    assert m["contact_verdict_why"] == f"rate {fit.rate:+.3g} ± {fit.err:.2g} 1/s"


def test_bursts_are_not_an_exponential_whatever_the_rate():
    m = metrics.compute(_traj(bursts()))
    assert m["contact_growth_rate"] is not None  # a number is still fitted ...
    assert m["contact_settles"] is None and m["contact_verdict"] == "undetermined"
    assert m["contact_verdict_why"].startswith("the envelope is not exponential")


def test_a_sustained_cycle_neither_settles_nor_grows():
    # A constant envelope: the rate is 0 to within the sampling, its sign the last bit's.
    m = metrics.compute(_traj(0.3 + 1e-3 * np.sin(20.0 * T)))
    assert abs(m["contact_growth_rate"]) < 1e-4
    assert m["contact_verdict"] == "undetermined" and m["contact_settles"] is None


def test_a_rate_within_twice_its_error_is_undetermined_and_says_so():
    fit = GrowthFit(rate=0.003, err=0.01, scatter=0.0, span=10.0, swings=40)
    assert fit.verdict() == ("undetermined", "rate +0.003 ± 0.01 1/s: the sign is within 2 "
                             "times the fit's uncertainty (the halves' rates disagree)")
    assert GrowthFit(rate=-0.021, err=0.01, scatter=0.0, span=10.0, swings=40).verdict()[0] \
        == "settles"
    ratio = GrowthFit(rate=-0.1, err=0.0, scatter=0.11, span=10.0, swings=40)  # 0.11 of 1.0
    assert ratio.verdict()[0] == "undetermined" and "0.11 of the change" in ratio.verdict()[1]


def test_no_oscillation_settles_and_no_contact_has_no_verdict():
    still = metrics.compute(_traj(np.full(T.shape, 0.3)))
    assert still["contact_verdict"] == "settles" and still["contact_settles"] is True
    assert still["contact_growth_rate_err"] is None
    assert still["contact_verdict_why"].startswith("no oscillation left")
    free = metrics.compute(_traj(decaying(), contact=False))
    assert free["contact_verdict"] is None and free["contact_settles"] is None
    assert "not in contact" in free["contact_verdict_why"]


def test_the_arm_grows_if_a_joint_grows_and_is_undetermined_if_one_cannot_tell():
    settled = metrics.compute(_traj(np.stack([decaying(-0.1), decaying(-0.3)], axis=1)))
    assert settled["contact_verdict"] == "settles" and settled["contact_settles"] is True
    assert settled["contact_growth_rate"] == settled["contact_growth_rate_j0"]  # the slowest
    assert settled["contact_growth_rate_err"] == settled["contact_growth_rate_err_j0"]
    assert settled["contact_verdict_why"].startswith("every joint settles (j0, the slowest")
    mixed = metrics.compute(_traj(np.stack([decaying(), bursts()], axis=1)))
    assert mixed["contact_verdict"] == "undetermined" and mixed["contact_settles"] is None
    assert mixed["contact_verdict_why"].startswith("j1: the envelope is not exponential")
    grows = metrics.compute(_traj(np.stack([decaying(0.2), bursts()], axis=1)))
    assert grows["contact_verdict"] == "grows" and grows["contact_settles"] is False
    assert grows["contact_verdict_why"].startswith("j0: rate +0.2")


def test_the_tables_keep_the_verdict_as_text_and_the_flag_as_three_values():
    from mj_teleop.compare import _fmt
    from mj_teleop.sweep.table import _read_cell, csv_text, dataframe

    rows = [metrics.compute(_traj(y)) for y in (decaying(-0.1), decaying(0.1), bursts())]
    names = ["contact_settles", "contact_verdict", "contact_verdict_why", "contact_growth_rate"]
    df = dataframe(names, rows)
    assert str(df["contact_settles"].dtype) == "boolean"  # true, false, <NA>
    assert df["contact_settles"].isna().tolist() == [False, False, True]
    assert list(df["contact_settles"][:2]) == [True, False]
    assert list(df["contact_verdict"]) == ["settles", "grows", "undetermined"]
    # the CSV reads back what was written, the text (commas and all) as text
    lines = csv_text(names, rows).splitlines()[1:]
    back = [[_read_cell(v, n) for v, n in zip(r, names, strict=True)]
            for r in csv.reader(lines)]
    assert back == [[r[n] for n in names] for r in rows]
    assert [_fmt(r["contact_verdict"]) for r in rows] == ["settles", "grows", "undetermined"]


# -- calibration on nudged MuJoCo runs ---------------------------------------------------

#: The chaotic case of issue 28: the layer over STIFF_WALL_PD's PD on a 1000 N/m wall with
#: 0.1 N*s/m, T = 0.1 s, 40 s (verdicts.py's "1000 N/m wall with little damping").
CHAOTIC = (*walls(0.1, 3, 0.01, 3, 1000), "sim.duration=40")
#: More nudges of the wall's stiffness than NUDGES: x (1 + k 1e-9).
STIFFNESS_STEPS = (-3, -2, 2, 3)


def _stiffness_nudged(overrides: tuple[str, ...], k: int):
    from mj_teleop import simulate
    from mj_teleop.errors import DivergenceError

    base = nudged("contact_wall", overrides, "nominal")
    scene = base.with_overrides([f"wall.stiffness={base.wall.stiffness * (1 + k * 1e-9)!r}"])
    try:
        return simulate.run(scene)
    except DivergenceError as exc:
        return exc.trajectory


@pytest.mark.slow
@pytest.mark.verdict
def test_the_chaotic_wall_is_undetermined_on_every_nudged_run():
    runs = [_run("contact_wall", CHAOTIC, n) for n in NUDGES]
    runs += [_stiffness_nudged(CHAOTIC, k) for k in STIFFNESS_STEPS]
    got = [metrics.compute(r) for r in runs]
    rates = [m["contact_growth_rate"] for m in got]
    # The runs themselves cannot tell: the fitted rate takes both signs across 1e-9 nudges
    # (measured: +0.18, +0.083, -0.017, +0.15 on NUDGES) ...
    assert min(rates) < 0 < max(rates), rates
    # ... and the metric says so on every one, because the envelope is bursts.
    for m in got:
        assert m["contact_verdict"] == "undetermined" and m["contact_settles"] is None, m
        assert m["contact_verdict_why"].startswith("the envelope is not exponential"), m


def _nudged_verdicts(scene: str, overrides: tuple[str, ...]) -> list[dict]:
    return [metrics.compute(_run(scene, overrides, n)) for n in NUDGES]


def _agree(ms: list[dict]) -> str | None:
    """The one verdict of the nudged runs (asserted to be one)."""
    verdicts = {m["contact_verdict"] for m in ms}
    assert len(verdicts) == 1, [(m["contact_verdict"], m["contact_growth_rate"]) for m in ms]
    return verdicts.pop()


def _sign_agrees(ms: list[dict]) -> bool:
    """Do the nudged runs' rates agree to 4 digits (not chaotic: those differ in the first)?"""
    rates = [m["contact_growth_rate"] for m in ms]
    if any(r is None for r in rates):
        return all(r is None for r in rates)
    return max(rates) - min(rates) <= 1e-4 * max(abs(r) for r in rates)


SCENES = sorted(Path(p).stem for p in glob.glob(str(Path(__file__).parents[1] / "scenes"
                                                     / "*.toml")))
#: Each shipped scene's verdict (None: no contact over the last third).  Every one is the
#: old bool's, but planar2_wall_jitter's: its shoulder's swing holds at e^-8.9 rad about
#: the jittered push (rate +0.0004 1/s, the median's pick), a sustained cycle; and
#: planar2_planar3_jitter's: its tool's swing along the wall's normal falls at -7.5 1/s
#: to the jitter's own (ln(swing) scatters 1.4 about the fit), where the constant
#: channel's settles at -0.79 1/s (the slave's tool, issue 32's verdict).
SHIPPED = {"contact_wall": None, "contact_wall_jitter": "settles", "contact_wall_trace": None,
           "free_motion": None, "openarm_table": "settles", "paper_table2": None,
           "planar2_wall": "settles", "planar2_wall_jitter": "undetermined",
           "planar2_planar3": "settles", "planar2_planar3_jitter": "undetermined",
           "stylus_openarm": "settles"}


@pytest.mark.slow
@pytest.mark.verdict
@pytest.mark.parametrize("scene", SCENES)
def test_every_shipped_scene_gives_one_verdict_on_its_nudged_runs(scene):
    ms = _nudged_verdicts(scene, ())
    assert _agree(ms) == SHIPPED[scene]
    assert _sign_agrees(ms)
    m = ms[0]
    if m["contact_verdict"] in ("settles", "grows") and m["contact_growth_rate"] is not None:
        assert (m["contact_growth_rate"] < 0) is (m["contact_verdict"] == "settles")


#: A stiff, lightly damped wall under every kind (STIFF_WALL_PD's loop, 40 s), and what the
#: verdict is on every nudged run.  The undetermined ones, each with a reason measured:
#: smc holds a sustained cycle (rate ±6e-6 1/s: settles, settles, grows by the old sign);
#: wave's 0.01 N*s/m walls carry two modes whose swings scatter e^±2.5 about the fit;
#: tdpa's 300 N/m wall bursts (scatter 0.26-0.31, 38-67 % of the rate's change).
STIFF = {
    ("smc", 300, 0.1): "undetermined", ("smc", 1000, 0.01): "undetermined",
    ("smc", 1000, 0.1): "undetermined", ("smc", 3000, 0.01): "settles",
    ("pd", 300, 0.1): None, ("pd", 1000, 0.01): "settles", ("pd", 1000, 0.1): "settles",
    ("pd", 3000, 0.01): "settles",
    ("four_channel", 300, 0.1): None, ("four_channel", 1000, 0.01): None,
    ("four_channel", 1000, 0.1): "grows", ("four_channel", 3000, 0.01): "settles",
    ("wave", 300, 0.1): "settles", ("wave", 1000, 0.01): "undetermined",
    ("wave", 1000, 0.1): "settles", ("wave", 3000, 0.01): "undetermined",
    ("tdpa", 300, 0.1): "undetermined", ("tdpa", 1000, 0.01): "settles",
    ("tdpa", 1000, 0.1): "settles", ("tdpa", 3000, 0.01): "settles",
}


@pytest.mark.slow
@pytest.mark.verdict
@pytest.mark.parametrize("case", list(STIFF), ids=[f"{k}-{s:g}-{b:g}" for k, s, b in STIFF])
def test_a_stiff_lightly_damped_wall_gives_one_verdict_under_every_kind(case):
    kind, stiffness, damping = case
    ms = _nudged_verdicts("contact_wall", (*STIFF_WALL_PD, f"controller.kind={kind}",
                                           f"wall.stiffness={stiffness}",
                                           f"wall.damping={damping}", "sim.duration=40"))
    verdict = _agree(ms)
    assert verdict == STIFF[case]
    rate = ms[0]["contact_growth_rate"]
    if verdict == "undetermined":
        assert all(m["contact_verdict_why"].startswith("the envelope is not exponential")
                   for m in ms)
    elif verdict is not None and rate is not None:  # the rate's sign, as the old bool said
        assert _sign_agrees(ms) and (rate < 0) is (verdict == "settles")
        assert abs(rate) > 2 * ms[0]["contact_growth_rate_err"]
    assert not math.isnan(ms[0]["f_e_peak"])
