"""The paper's claims as data, and the one evaluator that turns them into the table.

Each claim is a ``ClaimSpec``: its number in the table, the paper's statement, where
the paper makes it, what the table shows of the measurement (``measured``, a template:
``templates.py``), the rule (``Check``s, all of which must hold for ``CONFIRMED``)
and why the rule is what it is (``why``, a template of the constants only).  A check
compares a measurement (a name in ``SetResult.numbers`` or a function of those numbers)
with a bound in a direction; ``evaluate`` applies the records, in order, to each gain
set's numbers and gives the rows ``report.py`` prints (``Claim``).

The module is named ``claim_table`` because ``mj_teleop.paper.claims`` is the function
(the package attribute would hide a submodule of that name).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from mj_teleop.paper.measure import SPECTRUM_RANGE_DB, THETA_CHECKED
from mj_teleop.paper.sets import PAPER_BAND, WIDE_BAND
from mj_teleop.paper.templates import fill

if TYPE_CHECKING:
    from mj_teleop.paper.runs import SetResult

__all__ = [
    "CLAIMS",
    "CONFIRMED",
    "CONSTANTS",
    "NOT_CONFIRMED",
    "NOT_TESTABLE",
    "TOL_CLOSED",
    "TOL_CONST",
    "TOL_RATIO",
    "TOL_REFLECT",
    "TOL_TRACK",
    "Check",
    "Claim",
    "ClaimSpec",
    "claims",
    "evaluate",
    "verdict",
]

CONFIRMED, NOT_CONFIRMED, NOT_TESTABLE = "confirmed", "not confirmed", "not testable here"
#: The verdicts' tolerances (relative), quoted in the table's "why" from here.
TOL_TRACK, TOL_CLOSED, TOL_RATIO, TOL_REFLECT, TOL_CONST = 0.05, 0.05, 0.10, 0.05, 1e-3
#: The constants the templates may name (beside a set's numbers).
CONSTANTS: dict[str, Any] = {
    "PAPER_BAND": PAPER_BAND, "WIDE_BAND": WIDE_BAND, "THETA_CHECKED": THETA_CHECKED,
    "SPECTRUM_RANGE_DB": SPECTRUM_RANGE_DB, "TOL_TRACK": TOL_TRACK, "TOL_CLOSED": TOL_CLOSED,
    "TOL_RATIO": TOL_RATIO, "TOL_REFLECT": TOL_REFLECT, "TOL_CONST": TOL_CONST,
}

Numbers = Mapping[str, Any]
#: A measurement or a bound: the name of a number, a function of the numbers, or a constant.
Operand = str | float | Callable[[Numbers], Any]

#: Comparisons of a measurement with a bound, and tests of a measurement alone.
_BINARY: dict[str, Callable[[Any, Any], bool]] = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt}
_UNARY: dict[str, Callable[[Any], bool]] = {
    "true": bool, "false": operator.not_, "finite": math.isfinite}


def _value(x: Operand, n: Numbers) -> Any:
    if isinstance(x, str):
        return n[x]
    if callable(x):
        return x(n)
    return x


@dataclass(frozen=True)
class Check:
    """One rule of a claim: ``measure op scale·bound`` ("<", "<=", ">"), or ``measure``
    alone "true", "false" or "finite" (no bound, no scale)."""

    measure: Operand
    op: str
    bound: Operand | None = None
    #: The bound times this (a tolerance relative to another number), if given.
    scale: float | None = None

    def __post_init__(self) -> None:
        if self.op in _BINARY:
            if self.bound is None:
                raise ValueError(f"Check {self.measure!r} {self.op}: needs a bound")
        elif self.op in _UNARY:
            if self.bound is not None or self.scale is not None:
                raise ValueError(f"Check {self.measure!r} {self.op}: takes no bound or scale")
        else:
            raise ValueError(f"Check {self.measure!r}: op {self.op!r} is none of "
                             f"{', '.join(sorted([*_BINARY, *_UNARY]))}")

    def holds(self, n: Numbers) -> bool:
        """Whether the rule holds for one gain set's numbers ``n``."""
        value = _value(self.measure, n)
        if self.op in _UNARY:
            return bool(_UNARY[self.op](value))
        bound = _value(self.bound, n)
        if self.scale is not None:
            bound = self.scale * bound
        return bool(_BINARY[self.op](value, bound))


@dataclass(frozen=True)
class ClaimSpec:
    """One claim of the paper and how the report judges it (module docstring)."""

    number: int
    statement: str
    where: str
    measured: str
    rule: tuple[Check, ...]
    why: str


@dataclass(frozen=True)
class Claim:
    """One row of the claims table: a number and a verdict per gain set."""

    text: str
    where: str
    numbers: tuple[str, ...]
    verdicts: tuple[str, ...]
    why: str


def verdict(spec: ClaimSpec, n: Numbers) -> str:
    """``CONFIRMED`` if every check of the claim holds for the numbers ``n``."""
    return CONFIRMED if all(c.holds(n) for c in spec.rule) else NOT_CONFIRMED


def evaluate(specs: Sequence[ClaimSpec], results: Sequence[SetResult]) -> list[Claim]:
    """The table's rows, in the order of ``specs``: each claim's measurement shown and
    judged on each gain set's numbers."""
    return [Claim(s.statement, s.where,
                  tuple(fill(s.measured, r.numbers, CONSTANTS) for r in results),
                  tuple(verdict(s, r.numbers) for r in results),
                  fill(s.why, CONSTANTS))
            for s in specs]


def claims(results: Sequence[SetResult]) -> list[Claim]:
    """The claims table: one row a claim (``CLAIMS``), one number and verdict per gain set."""
    return evaluate(CLAIMS, results)


# The claims, in the table's order.  "§5" is the paper's section 5 (experimental
# results); Figs. 5-11 are its figures; the equations are numbered as printed.
CLAIMS: tuple[ClaimSpec, ...] = (
    ClaimSpec(
        1, "Position tracking in free motion (the slave follows the delayed master)",
        "abstract; §5, Figs. 7a, 8a",
        "rms(x_s − x_m^T) free = {smc_free_lag_rms} rad over a {smc_x_range} rad motion",
        (Check("smc_free_lag_rms", "<", "smc_x_range", scale=TOL_TRACK),),
        "smc run of Fig. 8; confirmed when below {TOL_TRACK:.0%} of the motion"),
    ClaimSpec(
        2, "The estimated force improves free-motion tracking",
        "abstract",
        "rms(x_m − x_s) free: smc {smc_free_rms}, pd {pd_free_rms} rad",
        (Check("smc_free_rms", "<", "pd_free_rms"),),
        "Figs. 7, 8 runs; x_m − x_s in free motion is mostly the delay's lag, the same for "
        "both"),
    ClaimSpec(
        3, "Position error in contact is smaller with the estimated force",
        "abstract; §5, Figs. 8a, 9",
        "settled x_m − x_s, θ = {push_theta}: {push_ratio} × pd's; Fig. 8 rms: smc "
        "{smc_contact_rms}, pd {pd_contact_rms} rad",
        (Check("push_ratio", "<", 1), Check("smc_contact_rms", "<", "pd_contact_rms")),
        "held push at equal force (Fig. 9) and the tracking runs"),
    ClaimSpec(
        4, "The error reduction grows with θ, as (1 − θ) f/K",
        "§5, Fig. 9",
        "max |sim/(1 − θ)f/K − 1| for θ ≤ {THETA_CHECKED:g}: {fig9_max_rel}; "
        "decreasing in θ: {fig9_monotone:yes/no}",
        (Check("fig9_max_rel", "<", TOL_CLOSED), Check("fig9_monotone", "true")),
        "θ sweep; confirmed within {TOL_CLOSED:.0%}: the desired models (21), (28) hold"),
    ClaimSpec(
        5, "As θ → 1 the contact error goes to 0",
        "§5, Fig. 9",
        "θ = {theta_lo}: {err_lo} rad; θ = {theta_hi}: {err_hi} rad",
        # How far the ratio of the errors is from the ratio of the (1 − θ).
        (Check(lambda n: abs(n["err_hi"] / n["err_lo"] * (1 - n["theta_lo"])
                             / (1 - n["theta_hi"]) - 1), "<", TOL_RATIO),),
        "θ sweep; confirmed when the ratio is (1 − θ) within {TOL_RATIO:.0%}: the error is "
        "∝ (1 − θ), 0 only at θ = 1"),
    ClaimSpec(
        6, "... but the control input grows with θ",
        "§5",
        "peak |u|: θ = {theta_lo}: {u_lo}, θ = {theta_hi}: {u_hi} N·m",
        (Check("u_hi", ">", "u_lo", scale=1.1),),
        "θ sweep; in steady contact u_s = f_e whatever θ (u = K(x^T − x) + θ f̂)"),
    ClaimSpec(
        7, "... and Llewellyn's conditions fail as θ → 1",
        "§5",
        "absolutely stable on {PAPER_BAND[1]:g} rad/s band at every θ swept: "
        "{paper_band_all_stable:yes/no}; min Re h22 θ = {theta_lo}: {h22_min_at_lo}, "
        "θ = {theta_hi}: {h22_min_at_hi}",
        (Check("paper_band_all_stable", "false"),),
        "η does not depend on θ when θ_m = θ_s; Re h22 ∝ (1 − θ) → 0 only at θ = 1"),
    ClaimSpec(
        8, "Fig. 5: Re h11 → 0 with the estimate",
        "§5, Fig. 5a",
        "Re h11 at {w0} rad/s: with {h11_with:sig4}, without {h11_without:sig4}",
        (Check(lambda n: abs(n["h11_with"]), "<", lambda n: abs(n["h11_without"])),),
        "with the estimate Re h11 is 1/(1 − θ) times larger, not closer to 0"),
    ClaimSpec(
        9, "Fig. 5: Re h22 → 0 with the estimate",
        "§5, Fig. 5b",
        "Re h22 at {w0} rad/s: with {h22_with:sig4}, without {h22_without:sig4}",
        (Check(lambda n: abs(n["h22_with"]), "<", lambda n: abs(n["h22_without"])),),
        "Re h22 shrinks by (1 − θ)"),
    ClaimSpec(
        10, "Fig. 5: η → 1 with the estimate",
        "§5, Fig. 5c",
        "max |η_with − η_without| = {eta_diff}",
        (Check("eta_diff", ">", 1e-6),),
        "η is the same with and without θ when θ_m = θ_s"),
    ClaimSpec(
        11, "Constant forces are estimated asymptotically",
        "abstract; eqs. (9)-(13)",
        "max |f_h − f̂_h|/f_h in settled contact (held push, θ ≤ {THETA_CHECKED:g}): "
        "{est_const_max}",
        (Check("est_const_max", "<", TOL_CONST),),
        "θ sweep runs; confirmed below {TOL_CONST:g}"),
    ClaimSpec(
        12, "Time-varying forces: the estimation error stays bounded (13)",
        "abstract; §3.1, Fig. 10",
        "max |e_h| {est_h_max} ≤ max|ḟ_h|/L {est_h_bound}; "
        "max |e_e| {est_e_max} ≤ {est_e_bound} N·m",
        (Check("est_h_max", "<=", "est_h_bound"), Check("est_e_max", "<=", "est_e_bound")),
        "smc run of Fig. 10; bound of ė = ḟ − L e (9)"),
    ClaimSpec(
        13, "Fig. 11: the estimates are right in frequency too",
        "§5, Fig. 11",
        "max dev. from |L/(jω+L)|·true: human {spec_h_db} dB, environment {spec_e_db} dB",
        (Check("spec_h_db", "<", 1), Check("spec_e_db", "<", 1)),
        "where the true spectrum is within {SPECTRUM_RANGE_DB:g} dB of its peak: f̂ is "
        "L/(s+L) f (34)"),
    ClaimSpec(
        14, "The estimated human force converges to the estimated environment force",
        "§5",
        "max over θ ≤ {THETA_CHECKED:g} of |mean f̂_h − mean f̂_e|/f̂_e, settled contact: "
        "{reflect_max}",
        (Check("reflect_max", "<", TOL_REFLECT),),
        "θ sweep runs (held push); confirmed within {TOL_REFLECT:.0%}"),
    ClaimSpec(
        15, "Force reflection in contact (Figs. 7b, 8b)",
        "§5",
        "held contact, |f_h − f_e|/f_e: pd {pd_hold_reflect}, smc {smc_hold_reflect}; "
        "whole contact rms(f_h − f_e)/rms f_e: pd {pd_reflect_rel}, smc {smc_reflect_rel}",
        (Check(lambda n: max(n["smc_hold_reflect"], n["pd_hold_reflect"]), "<",
               TOL_REFLECT),),
        "tracking runs; confirmed within {TOL_REFLECT:.0%} while the intent is held; while "
        "it moves, the delay's drag, about 2KT·ẋ, is felt as well"),
    ClaimSpec(
        16, "Transparency improves with the estimate (Z_twidth grows)",
        "§5; (33)",
        "|Z_twidth| with/without {ztwidth_ratio}; |Z_tmin| with/without {ztmin_ratio}",
        (Check("ztwidth_ratio", ">", 1), Check("ztmin_ratio", "<=", 1)),
        "Z_twidth grows by 1/(1 − θ), but so does Z_tmin = h11 (worse); good needs both"),
    ClaimSpec(
        17, "Stable at the chosen gains (Llewellyn, Fig. 5-6 band)",
        "§5; abstract",
        "{PAPER_BAND[0]:g}-{PAPER_BAND[1]:g} rad/s: min η {paper_band_min_eta:sig7}; "
        "{WIDE_BAND[0]:g}-{WIDE_BAND[1]:g}: Re h11 < 0 from {wide_first_h11_neg} rad/s",
        (Check("paper_band_all_stable", "true"),),
        "absolutely stable on the paper's band only; the runs stay bounded "
        "(the simulation is the test beyond it)"),
    ClaimSpec(
        18, "The runs stay bounded with time-varying forces",
        "abstract",
        "{n_runs:plain} runs, max |x_s| {runs_bounded_x} rad",
        (Check("runs_bounded_x", "finite"),),
        "every run of the report finished without divergence"),
    ClaimSpec(
        19, "Eq. (18): ṡ1 + e_h + K1 sgn(s1) = 0",
        "§3.2",
        "residual, printed (18): {eq18_printed}; ṡ1 = e_h − K1 sat: {eq18_ours}",
        (Check("eq18_printed", "<", "eq18_ours"),),
        "smc run, relative to max |Δs|; tests/test_controller.py::"
        "test_master_sliding_variable_obeys_sdot_equals_e_minus_K1_sat"),
    ClaimSpec(
        20, "Appendix h21 (→ −1 as (31) requires)",
        "Appendix",
        "at {ident_w0} rad/s measured {h21_measured}, printed {h21_printed}",
        (Check(lambda n: abs(n["h21_measured"] - n["h21_printed"]), "<",
               lambda n: abs(n["h21_measured"]), scale=0.1),),
        "doubled minus sign; tests/test_analysis.py::"
        "test_printed_h21_tends_to_plus_one_instead_of_minus_one"),
    ClaimSpec(
        21, "Appendix h12 for θ_m ≠ θ_s",
        "Appendix",
        "printed/solved at θ_s = {h12_theta_s}: {h12_ratio}",
        (Check(lambda n: abs(n["h12_ratio"] - 1), "<", 1e-6),),
        "lacks (1 − θ_s)/(1 − θ_m); tests/test_analysis.py::"
        "test_appendix_agrees_where_it_is_right_and_not_where_documented"),
)


def _check_numbering(specs: Sequence[ClaimSpec]) -> None:
    """The records' numbers are the table's rows, 1, 2, ... in order."""
    got = [s.number for s in specs]
    if got != list(range(1, len(specs) + 1)):
        raise RuntimeError(f"claim_table: CLAIMS are numbered {got}, not 1..{len(specs)}")


_check_numbering(CLAIMS)
