"""The scene's own terminated loop: its characteristic roots (beyond Llewellyn).

Llewellyn's criteria are sufficient for every passive termination.  With the
scene's own operator Z_h and wall Z_e the loop is a linear system whose
characteristic function, by eliminating the two-port's internal signals (a
Schur complement of the closed-loop equations), is

    det = det(internal) · [h11 + Δh Z_e + Z_h (1 + h22 Z_e)],

and with the closed form (``twoport.rational_hybrid``; Δh = A n22 /
(s nΓ_m P), no delay: the delayed parts of h11 h22 and h12 h21 cancel) the
bracket's numerator is the quasi-polynomial

    D(s) = dZ_h [A Q + q11 dZ_e e^{-s(T1+T2)}] + nZ_h s nΓ_m Q,
    Q = P dZ_e + n22 nZ_e,

for Z_e = nZ_e/dZ_e, Z_h = nZ_h/dZ_h.  The factors cleared on the way (s,
s + L, s + κ, nΓ_m, whose roots are at the origin or in the open LHP for
0 ≤ θ < 1) are dropped.  For smc with nominal = true and Z_h = 0 this is
s²(s+L_h)(s+L_e)·{[(Z_s + C_s) + (1-θ_s) G_e Z_e](Z_m + C_m) - C_m C_s e^{-sτ}}.

Pure numpy/scipy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from numpy.polynomial import Polynomial

from mj_teleop.analysis.llewellyn import wall_impedance
from mj_teleop.analysis.roots import (
    QuasiPolynomial,
    _strip_s,
    count_rhp_roots,
    rightmost_roots,
)
from mj_teleop.analysis.twoport import (
    _S,
    MODELS,
    TwoPortParams,
    _gamma,
    rational_hybrid,
)
from mj_teleop.errors import SceneError

__all__ = ["characteristic_quasi_polynomial", "combined_stable", "Loads",
           "terminated_loops", "terminated_roots", "TerminatedLoop", "wall_operating_point"]


@dataclass(frozen=True)
class Loads:
    """What closes the two-port: the operator and the wall, as numbers.

    ``hand``: the operator's impedance (K_h N·m/rad, B_h N·m·s/rad), None for a torque
    source (Z_h = 0); ``held``: its held value (torque N·m, or intended angle rad);
    the wall: ``wall_enabled``, first contact at the slave angle ``wall_angle`` (rad),
    ``wall_mass`` (kg), ``wall_damping`` (N·s/m), ``wall_stiffness`` (N/m), met at the
    lever ``link_length`` (m).  ``mj_teleop.scene.analysis.loads(scene)`` makes them.
    """

    hand: tuple[float, float] | None
    held: float
    wall_enabled: bool
    wall_angle: float
    wall_mass: float
    wall_damping: float
    wall_stiffness: float
    link_length: float

    def wall_impedance(self, s: Any) -> Any:
        """The wall's Z_e(s) at the joint (``llewellyn.wall_impedance``)."""
        return wall_impedance(s, self.wall_mass, self.wall_stiffness, self.wall_damping,
                              self.link_length)


def characteristic_quasi_polynomial(
        params: TwoPortParams, model: str = "smc",
        z_e_poly: tuple[float, float, float, float] | None = None,
        z_h: tuple[float, float] | None = None) -> QuasiPolynomial:
    """D(s) of the two-port terminated by a wall and an operator (section comment).

    Args:
      params, model: the two-port (``rational_hybrid``).
      z_e_poly: (M_w kg, b N·s/m, k N/m, lever m): Z_e = ℓ²(M_w s + b + k/s)
        (``wall_impedance``), in contact; None: free motion (Z_e = 0).
      z_h: (K_h N·m/rad, B_h N·m·s/rad): an impedance operator
        F_h = F_h* - (B_h + K_h/s) V_m; None: a torque source (Z_h = 0).

    Returns:
      D = P_0 + P_1 e^{-s(T1+T2)} with the powers of s common to both removed.
    """
    r = rational_hybrid(params, model)
    if z_e_poly is None:
        n_ze, d_ze = Polynomial([0.0]), Polynomial([1.0])
    else:
        mass, damping, stiffness, lever = z_e_poly
        n_ze, d_ze = lever**2 * Polynomial([stiffness, damping, mass]), _S
    if z_h is None:
        n_zh, d_zh = Polynomial([0.0]), Polynomial([1.0])
    else:
        n_zh, d_zh = Polynomial([z_h[0], z_h[1]]), _S
    ng_m = _gamma(model, params.theta_m, params.L_h, params.kappa_m)[0]
    Q = r.P * d_ze + r.n22 * n_ze
    p0 = d_zh * r.A * Q + n_zh * _S * ng_m * Q
    p1 = d_zh * r.q11 * d_ze
    qp, _ = _strip_s(QuasiPolynomial((p0.trim(), p1.trim()), (0.0, r.T1 + r.T2)))
    return qp


@dataclass(frozen=True)
class TerminatedLoop:
    """Stability of one terminated loop: its RHP roots and rightmost roots (frozen)."""

    label: str
    model: str
    rhp_count: int
    origin_order: int
    rhp_roots: tuple[complex, ...]
    rightmost: tuple[complex, ...]
    located: bool = True
    #: Why the roots are undetermined when it is not the count's disagreement
    #: (a rows-only model: a neutral-type loop, a fit that fails its check); "" if not.
    reason: str = ""

    @property
    def stable(self) -> bool | None:
        """No root in the open RHP (roots at s = 0 are reported separately).

        None when the roots could not be located: the count alone is then not
        trusted (a loop with very many roots hugging the imaginary axis, such
        as Table 2's gains against a stiff hand and wall).
        """
        if not self.located:
            return None
        return self.rhp_count == 0

    @property
    def growth_rate(self) -> float:
        """Re of the rightmost root (1/s): > 0 grows, < 0 decays (NaN if not located)."""
        return self.rightmost[0].real if self.rightmost else math.nan

    @property
    def frequency(self) -> float:
        """Im of the rightmost root (rad/s) (NaN if not located)."""
        return self.rightmost[0].imag if self.rightmost else math.nan

    def summary(self) -> str:
        """One line: the label, stable / UNSTABLE / undetermined (why) and the rightmost root."""
        if not self.located and self.reason:
            return f"{self.label}: undetermined: {self.reason}; simulate to find out"
        if not self.located:
            return (f"{self.label}: undetermined: the argument principle counts "
                    f"{self.rhp_count} roots right of the axis but they could not be located "
                    "(very many roots lie near the imaginary axis); simulate to find out")
        verdict = "stable" if self.stable else f"UNSTABLE ({self.rhp_count} RHP roots)"
        r = self.rightmost[0]
        text = (f"{self.label}: {verdict}, rightmost root {r.real:.4g} 1/s at "
                f"{r.imag:.4g} rad/s")
        if self.origin_order:
            text += f" (and {self.origin_order} at s = 0)"
        return text

    def to_json_dict(self) -> dict[str, Any]:
        """The verdict, counts and roots for JSON (complex roots as ``[re, im]``); counts None
        when not counted, growth rate and frequency None when not located."""
        located = self.located
        counted = not self.reason  # a reason: not even counted
        return {"label": self.label, "model": self.model, "stable": self.stable,
                "located": located,
                **({"reason": self.reason} if self.reason else {}),
                "rhp_count": self.rhp_count if counted else None,
                "origin_roots": self.origin_order if counted else None,
                "growth_rate": self.growth_rate if located else None,
                "frequency": self.frequency if located else None,
                "rhp_roots": [[z.real, z.imag] for z in self.rhp_roots],
                "rightmost_roots": [[z.real, z.imag] for z in self.rightmost]}


def terminated_roots(params: TwoPortParams, model: str = "smc",
                     z_e_poly: tuple[float, float, float, float] | None = None,
                     z_h: tuple[float, float] | None = None, n_rightmost: int = 3,
                     label: str = "") -> TerminatedLoop:
    """Roots of the two-port closed by its own wall and operator.

    The characteristic quasi-polynomial (``characteristic_quasi_polynomial``)
    has ``rhp_count`` roots in Re s > 0 by the argument principle; they and
    the ``n_rightmost`` rightmost root levels are located by
    ``rightmost_roots`` (Im ≥ 0 only; conjugates implied).  Unlike Llewellyn's
    absolute stability this is necessary and sufficient, for this
    termination only.

    A model without a closed form (not in ``MODELS``) goes through its rows
    (``generic.generic_characteristic_quasi_polynomial``); when that cannot be
    decided (a neutral-type loop, a fit failing its check) the loop is
    undetermined with the reason, never a guessed verdict.
    """
    if model in MODELS:
        qp = characteristic_quasi_polynomial(params, model, z_e_poly, z_h)
        n_rhp, m = count_rhp_roots(qp)
    else:
        from mj_teleop.analysis.generic import (
            generic_characteristic_quasi_polynomial,
            retarded_or_raise,
        )

        try:
            qp = generic_characteristic_quasi_polynomial(params, model, z_e_poly, z_h)
            retarded_or_raise(qp, "the loop's characteristic quasi-polynomial")
            n_rhp, m = count_rhp_roots(qp)
        except ArithmeticError as e:
            return TerminatedLoop(label, model, 0, 0, (), (), located=False, reason=str(e))
    try:
        roots = rightmost_roots(qp, n_rightmost, at_least=n_rhp)
    except ArithmeticError:  # counts and located roots disagree: report, do not guess
        return TerminatedLoop(label, model, n_rhp, m, (), (), located=False)
    rhp = tuple(z for z in roots if z.real > 0)
    return TerminatedLoop(label, model, n_rhp, m, rhp, tuple(roots))


def wall_operating_point(params: TwoPortParams, loads: Loads, model: str = "smc",
                         held: float | None = None
                         ) -> tuple[float, float, float, float, float]:
    """The wall linearised where the held push leaves the slave (a static solve).

    The plate slides along the tip's tangent at first contact, so a slave
    rotated Δ past the contact angle moves it d = ℓ sin Δ and the contact
    torque is τ = ℓ cos Δ (M d̈ + b ḋ + k d).  About Δ0 the small-signal
    wall is Z_e = ℓ² [cos²Δ0 (M s + b) + k cos 2Δ0 / s] (the k sin²Δ0 part is
    the lever's geometric softening).  Δ0 solves the statics of the loop at
    DC: F_h = h12(0) f_e, f_e = ℓ² k sin Δ0 cos Δ0, and for an impedance
    operator F_h = K_h (x_d - x_m), x_m = x_s + g f_e / K_s with g = 1 - θ_s
    (smc, eq. (28)) or 1 (pd), x_s = angle + Δ0.

    Args:
      held: the operator's held value (torque, or intended angle); default
        ``loads.held``, the profile's settled value.

    Returns:
      (M_eff, b_eff, k_eff, lever, Δ0): ``z_e_poly`` for ``terminated_roots``
      with M_eff = M cos²Δ0, b_eff = b cos²Δ0, k_eff = k cos 2Δ0.

    Raises:
      SceneError: when the push exceeds what the lever can hold (2 f_e > ℓ² k).
    """
    from scipy.optimize import brentq

    c, ell = params, loads.link_length
    held = loads.held if held is None else held
    g_s = 1.0 if model == "pd" else 1.0 - c.theta_s
    g_m = 1.0 if model == "pd" else 1.0 - c.theta_m
    h12_0 = c.K_m / c.K_s * g_s / g_m  # DC of h12 (tests: test_dc_limit_worked_by_hand)
    if model not in MODELS:  # from the rows: x_s = -h21(0) x_m - [h22/s](0) f_e
        from mj_teleop.analysis.generic import dc_gains

        h12_0, h21_0, k22 = dc_gains(params, model, loads.hand is not None)
    k_j = ell**2 * loads.wall_stiffness

    def f_e(d: float) -> float:
        return k_j * math.sin(d) * math.cos(d)

    if loads.hand is None:
        fe0 = held / h12_0
        if not abs(2.0 * fe0) <= k_j:
            raise SceneError(f"human.value = {held:g}: the held push f_e = {fe0:g} N·m is "
                             f"more than the wall's lever can hold (ℓ²k/2 = {k_j / 2:g} N·m)")
        d0 = 0.5 * math.asin(2.0 * fe0 / k_j) if k_j > 0 else 0.0
    else:
        K_h = loads.hand[0]

        def balance(d: float) -> float:
            if model in MODELS:
                x_m = loads.wall_angle + d + g_s * f_e(d) / c.K_s
            else:
                x_m = (loads.wall_angle + d + k22 * f_e(d)) / -h21_0
            return K_h * (held - x_m) - h12_0 * f_e(d)

        if balance(0.0) <= 0.0:
            d0 = 0.0  # the intent does not reach the wall
        else:
            d0 = brentq(balance, 0.0, math.pi / 4)
    c2 = math.cos(d0) ** 2
    return (loads.wall_mass * c2, loads.wall_damping * c2,
            loads.wall_stiffness * math.cos(2.0 * d0), ell, d0)


def terminated_loops(params: TwoPortParams, loads: Loads, model: str = "smc"
                     ) -> dict[str, TerminatedLoop]:
    """``terminated_roots`` with this operator, in contact with this wall (if enabled;
    linearised at the held push, ``wall_operating_point``) and free.  A torque-source
    operator is Z_h = 0; an impedance one Z_h = B_h + K_h/s."""
    z_h = loads.hand
    out = {}
    if loads.wall_enabled:
        try:
            *z_e, d0 = wall_operating_point(params, loads, model)
        except ArithmeticError as e:  # a rows-only model without a static position
            out["contact"] = TerminatedLoop("in contact", model, 0, 0, (), (), located=False,
                                            reason=str(e))
        else:
            out["contact"] = terminated_roots(
                params, model, tuple(z_e), z_h,
                label=f"in contact (held {d0:.3g} rad into the wall)")
    out["free"] = terminated_roots(params, model, None, z_h, label="free motion")
    return out


def combined_stable(loops: Iterable[TerminatedLoop]) -> bool | None:
    """One verdict for several terminations of the same loop, three-valued.

    False if any loop is unstable (that is decided whatever the others are);
    else None if any is undetermined (``TerminatedLoop.stable`` is None);
    else True.
    """
    verdicts = [loop.stable for loop in loops]
    if any(v is False for v in verdicts):
        return False
    if any(v is None for v in verdicts):
        return None
    return True
