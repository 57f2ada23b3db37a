"""The delayed two-port of section 4: its hybrid matrix (29), closed form and poles.

The closed loop is written as the hybrid two-port of eq. (29),

    [F_h; -V_s] = [[h11, h12], [h21, h22]] [V_m; F_e],

with velocities V and torques F in the Laplace domain.  ``hybrid_matrix``
derives h numerically: at each s it writes the model's closed-loop equations
(its rows in ``models.LINEAR_MODELS``) with the unknowns (F_h, V_s and the
internal signals) and solves the batch of small linear systems, one column
per unit input (V_m = 1, F_e = 0) and (V_m = 0, F_e = 1).
``closed_form_hybrid`` gives the same in closed form and ``appendix_hybrid``
the Appendix exactly as printed.  Every built-in model reduces to one shape:
with Γ the side's force transmission, Γ = (1 - θ) G for ``smc``,
Γ = [s² + (1 - θ) L (s + κ)] / ((s + L)(s + κ)) for ``smc_boundary`` and
Γ = 1 for ``pd`` (which also has Ẑ = Z)::

    Γ_m (F_h + ΔZ_m V_m) = (Ẑ_m + C_m) V_m - C_m e^{-sT2} V_s,     ΔZ = Ẑ - Z
    (Ẑ_s + C_s) V_s - C_s e^{-sT1} V_m = -Γ_s (F_e - ΔZ_s V_s)

so that, with D_s = Ẑ_s + C_s - Γ_s ΔZ_s,

    h11 = (Ẑ_m + C_m)/Γ_m - ΔZ_m - C_m C_s e^{-s(T1+T2)} / (Γ_m D_s)
    h12 = C_m e^{-sT2} Γ_s / (Γ_m D_s)
    h21 = -C_s e^{-sT1} / D_s
    h22 = Γ_s / D_s

Discrepancies in the printed Appendix (checked in tests/test_analysis.py):

* h21 is printed as -(-(B_s + K_s/s) e^{-sT1})/(Z_s + C_s): one minus sign
  too many.  The derivation gives h21 = -C_s e^{-sT1}/(Z_s + C_s), which
  tends to -1 as eq. (31) requires.
* h12 is printed without the factor (1 - θ_s)/(1 - θ_m); it is right only
  when θ_m = θ_s (the paper uses a single θ).
* h11 writes τ1 + τ2 for the delays T1 + T2.
* The Appendix has no nominal model: it assumes m̂ = m, ĉ = c.

Pure numpy: no MuJoCo, no I/O.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

from mj_teleop.analysis.models import check_theta, linear_model
from mj_teleop.errors import SceneError

__all__ = ["appendix_hybrid", "closed_form_hybrid", "frequency_grid", "hybrid_matrix",
           "hybrid_poles", "MODELS", "nyquist_rate", "Pole", "rational_hybrid",
           "RationalHybrid", "SOLVE_CHUNK", "TwoPortParams"]

#: The built-in models (``LINEAR_MODELS`` may hold more).
MODELS = ("smc", "pd", "smc_boundary")

#: Frequencies solved at once by ``hybrid_matrix``: bounds its temporary
#: memory (about 2 KiB a frequency for ``smc_boundary``) whatever the grid.
SOLVE_CHUNK = 8192


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TwoPortParams:
    """Every number the linear two-port depends on, unvalidated plain floats.

    True arms m, c (eqs. (1)-(2), Table 1); nominal arms mh, ch (what observers and
    sliding surfaces believe); gains K, B (Table 2); observer gains L_h, L_e
    (eqs. (34)-(35)); θ_m, θ_s (eqs. (14), (26)); delays T1, T2 (s, section 2.2);
    boundary-layer gains kappa = K_sw/φ (Remark 1, used by ``smc_boundary``).

    No defaults here: the defaults are the scene's (``scene.blocks.twoport_params``,
    e.g. ``twoport_params(Scene())``), defined once in ``scene/``.
    """

    m_m: float
    c_m: float
    m_s: float
    c_s: float
    mh_m: float
    ch_m: float
    mh_s: float
    ch_s: float
    K_m: float
    B_m: float
    K_s: float
    B_s: float
    L_h: float
    L_e: float
    theta_m: float
    theta_s: float
    T1: float
    T2: float
    kappa_m: float
    kappa_s: float
    #: The architecture's own ``[controller]`` keys (``scene.controller.options``,
    #: its ``ControllerSpec.config`` instance), for the rows that need them; None if none.
    options: Any = None
    #: The channel terms (e^{-sT1}, e^{-sT2}) replaced by given values (arrays the shape
    #: of s, or scalars) for ``controllers.linear.common_terms``: the generic analysis
    #: (``analysis.generic``) reads a model's rows as polynomials in these two symbols.
    #: None (always, outside that analysis): the exponentials themselves.
    delay_terms: Any = None

    def replace(self, **changes: float) -> TwoPortParams:
        """A copy with the named fields changed (``dataclasses.replace``; unvalidated)."""
        return dataclasses.replace(self, **changes)


def nyquist_rate(dt: float) -> float:
    """π/dt (rad/s): the highest ω a signal sampled every dt seconds resolves."""
    return math.pi / dt


def frequency_grid(w_min: float, w_max: float, points: int,
                   dt: float | None = None, dt_name: str = "sim.dt") -> np.ndarray:
    """Log-spaced ω (rad/s) from w_min to w_max, both included.

    Args:
      w_min, w_max: the band (rad/s), 0 < w_min < w_max, finite.
      points: how many frequencies, a whole number >= 2.
      dt: the scene's control tick: if given, w_max may not exceed the Nyquist
        rate π/dt (a band the simulated loop cannot resolve).
      dt_name: the key ``dt`` comes from, for the message (``sim.dt`` or
        ``sim.control_dt``).

    Raises:
      SceneError: naming the parameter (``w_min``, ``w_max``, ``points``),
        its value and the accepted range.
    """
    if isinstance(points, bool) or not (isinstance(points, numbers.Integral) and points >= 2):
        raise SceneError(f"points = {points!r}: need a whole number >= 2")
    top = math.inf if dt is None else nyquist_rate(dt)
    accepted = ("accepted: 0 < w_min < w_max, finite" if dt is None else
                f"accepted: 0 < w_min < w_max <= {top:g} rad/s (the Nyquist rate "
                f"pi/{dt_name}, {dt_name} = {dt:g} s)")
    if not (isinstance(w_min, numbers.Real) and math.isfinite(w_min) and w_min > 0):
        raise SceneError(f"w_min = {w_min!r}: must be finite and > 0 rad/s on a log-spaced "
                         f"grid; {accepted}")
    if not (isinstance(w_max, numbers.Real) and math.isfinite(w_max) and w_max > w_min):
        raise SceneError(f"w_max = {w_max!r}: must be finite and > w_min = {w_min!r}; "
                         f"{accepted}")
    if w_max > top:
        raise SceneError(f"w_max = {w_max!r}: above what {dt_name} resolves; {accepted}")
    return np.logspace(math.log10(w_min), math.log10(w_max), int(points))


# ---------------------------------------------------------------------------
# Hybrid matrix by solving the closed-loop equations (eq. (29))
# ---------------------------------------------------------------------------


def _as_s(s: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(s, dtype=complex))


def hybrid_matrix(s: Any, params: TwoPortParams, model: str = "smc") -> np.ndarray:
    """h(s) of eq. (29), derived by solving the closed-loop equations at each s.

    Args:
      s: complex frequencies, any shape (use ``1j * w`` for the response).
      params: the two-port's numbers.
      model: a name in ``models.LINEAR_MODELS``: ``"smc"`` (desired models 21,
        28 with observers 34, 35 on the nominal model), ``"pd"`` (Fig. 7),
        ``"smc_boundary"``, or one registered since.

    Returns:
      Complex array of shape ``s.shape + (2, 2)``, ``[..., i, j] = h_{i+1, j+1}``.
      Frequencies are solved ``SOLVE_CHUNK`` at a time, so memory beyond the
      result stays bounded.
    """
    rows = linear_model(model)
    s = _as_s(s)
    shape = s.shape
    s = s.reshape(-1)
    h = np.empty((s.size, 2, 2), dtype=complex)
    for start in range(0, max(s.size, 1), SOLVE_CHUNK):
        part = s[start:start + SOLVE_CHUNK]
        M, R, i_fh, i_vs = rows(part, params)
        X = np.linalg.solve(M, R)  # (N, n, 2): one column per unit input (V_m, F_e)
        h[start:start + part.size, 0, :] = X[:, i_fh, :]   # F_h = h11 V_m + h12 F_e
        h[start:start + part.size, 1, :] = -X[:, i_vs, :]  # -V_s = h21 V_m + h22 F_e
    return h.reshape(shape + (2, 2))


# ---------------------------------------------------------------------------
# Closed form as rational functions (also used for the poles)
# ---------------------------------------------------------------------------

_S = Polynomial([0.0, 1.0])


@dataclass(frozen=True)
class RationalHybrid:
    """h of eq. (29) as polynomials in s (ascending coefficients).

    h11 = (p11 + q11 e^{-s(T1+T2)}) / (s · nΓ_m · P)
    h12 = n12 e^{-sT2} / (nΓ_m · P),   h21 = n21 e^{-sT1} / P,   h22 = n22 / P
    with Γ = nΓ/dΓ each side's force transmission and P = s·dΓ_s·D_s.
    """

    p11: Polynomial
    q11: Polynomial
    den11: tuple[Polynomial, ...]
    n12: Polynomial
    den12: Polynomial
    n21: Polynomial
    n22: Polynomial
    P: Polynomial
    T1: float
    T2: float
    A: Polynomial  # p11 = A · P, A = s dΓ_m (Ẑ_m + C_m - Γ_m ΔZ_m)


def _gamma(model: str, theta: float, L: float, kappa: float) -> tuple[Polynomial, Polynomial]:
    """Force transmission Γ = n/d of one side (see the module docstring)."""
    if model == "pd":
        return Polynomial([1.0]), Polynomial([1.0])
    if model == "smc":  # (1 - θ) G, eqs. (21)/(28) with (34)/(35)
        return Polynomial([(1.0 - theta) * L]), Polynomial([L, 1.0])
    # smc_boundary: 1 - θG - κ(1 - G)/(s + κ) = [s² + (1-θ)L(s+κ)] / ((s+L)(s+κ))
    return (Polynomial([(1.0 - theta) * L * kappa, (1.0 - theta) * L, 1.0]),
            Polynomial([L, 1.0]) * Polynomial([kappa, 1.0]))


def rational_hybrid(params: TwoPortParams, model: str = "smc") -> RationalHybrid:
    """The closed form of h (module docstring) as polynomials, for a built-in model.

    Raises:
      SceneError: an unknown model, or a registered one without a closed form
        here (its poles, Llewellyn's first condition, need one).
    """
    if model not in MODELS:
        linear_model(model)  # an unknown name: the error lists the registered ones
        raise SceneError(f"model = {model!r}: no closed form for it here, so its poles "
                         f"(Llewellyn's first condition) cannot be found; closed forms: "
                         f"{', '.join(MODELS)}")
    if model != "pd":
        check_theta(params)
    p = params
    if model == "pd":  # true forces: the "nominal" arm is the true one
        mh_m, ch_m, mh_s, ch_s = p.m_m, p.c_m, p.m_s, p.c_s
    else:
        mh_m, ch_m, mh_s, ch_s = p.mh_m, p.ch_m, p.mh_s, p.ch_s
    ng_m, dg_m = _gamma(model, p.theta_m, p.L_h, p.kappa_m)
    ng_s, dg_s = _gamma(model, p.theta_s, p.L_e, p.kappa_s)
    nz_m = Polynomial([p.K_m, ch_m + p.B_m, mh_m])  # s (Ẑ_m + C_m)
    nz_s = Polynomial([p.K_s, ch_s + p.B_s, mh_s])  # s (Ẑ_s + C_s)
    cp_m = Polynomial([p.K_m, p.B_m])               # s C_m
    cp_s = Polynomial([p.K_s, p.B_s])               # s C_s
    dz_m = Polynomial([ch_m - p.c_m, mh_m - p.m_m])  # ΔZ_m = Ẑ_m - Z_m
    dz_s = Polynomial([ch_s - p.c_s, mh_s - p.m_s])
    P = dg_s * nz_s - _S * ng_s * dz_s  # s dΓ_s D_s
    A = nz_m * dg_m - _S * ng_m * dz_m
    return RationalHybrid(
        p11=A * P,
        q11=-(cp_m * cp_s * dg_m * dg_s),
        den11=(_S, ng_m, P),
        n12=cp_m * dg_m * ng_s,
        den12=ng_m * P,
        n21=-(cp_s * dg_s),
        n22=_S * ng_s,
        P=P,
        T1=p.T1,
        T2=p.T2,
        A=A,
    )


def closed_form_hybrid(s: Any, params: TwoPortParams, model: str = "smc") -> np.ndarray:
    """h(s) from the corrected closed form (module docstring); same shape as
    ``hybrid_matrix``."""
    s = _as_s(s)
    r = rational_hybrid(params, model)
    P = r.P(s)
    den11 = np.prod([d(s) for d in r.den11], axis=0)
    h = np.empty(s.shape + (2, 2), dtype=complex)
    h[..., 0, 0] = (r.p11(s) + r.q11(s) * np.exp(-s * (r.T1 + r.T2))) / den11
    h[..., 0, 1] = r.n12(s) * np.exp(-s * r.T2) / r.den12(s)
    h[..., 1, 0] = r.n21(s) * np.exp(-s * r.T1) / P
    h[..., 1, 1] = r.n22(s) / P
    return h


def appendix_hybrid(s: Any, params: TwoPortParams) -> np.ndarray:
    """The Appendix's h-parameters exactly as printed (a reference, not the truth).

    Uses the true arms only (the Appendix has no nominal model), θ_m in h11,
    θ_s in h22 (the paper has one θ), and T1 + T2 for the printed τ1 + τ2.
    Known errors, kept on purpose: h21 carries a doubled minus sign (it
    should be -C_s e^{-sT1}/(Z_s + C_s)); h12 lacks (1 - θ_s)/(1 - θ_m).
    """
    s = _as_s(s)
    p = params
    Cm, Cs = p.B_m + p.K_m / s, p.B_s + p.K_s / s
    Zs_Cs = p.m_s * s + p.c_s + p.B_s + p.K_s / s
    h = np.empty(s.shape + (2, 2), dtype=complex)
    h[..., 0, 0] = ((s + p.L_h) * ((p.m_m * s + p.c_m + p.B_m + p.K_m / s)
                                   - np.exp(-s * (p.T1 + p.T2)) * Cm * Cs / Zs_Cs)
                    / (p.L_h * (1.0 - p.theta_m)))
    h[..., 0, 1] = p.L_e * (s + p.L_h) * Cm * np.exp(-s * p.T2) / (p.L_h * (s + p.L_e) * Zs_Cs)
    h[..., 1, 0] = -(-Cs * np.exp(-s * p.T1)) / Zs_Cs
    h[..., 1, 1] = (1.0 - p.theta_s) * p.L_e / ((s + p.L_e) * Zs_Cs)
    return h


# ---------------------------------------------------------------------------
# Poles of h11 and h22 (Llewellyn's first condition)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Pole:
    """A pole of h11 or h22: location, order and (for a simple pole) residue."""

    function: str
    s: complex
    order: int
    residue: complex | None

    def to_json_dict(self) -> dict[str, Any]:
        """The pole for JSON: complex ``s`` and ``residue`` as ``[re, im]`` (residue None
        if the pole is not simple)."""
        res = None if self.residue is None else [self.residue.real, self.residue.imag]
        return {"function": self.function, "s": [self.s.real, self.s.imag],
                "order": self.order, "residue": res}


def _taylor(poly: Polynomial, r: complex, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The first n Taylor coefficients of poly about r, and a bound on their
    rounding error (the same coefficients of |poly| about |r|)."""
    out = np.zeros(n, dtype=complex)
    bound = np.zeros(n)
    d, a = poly, Polynomial(np.abs(poly.coef))
    fact = 1.0
    for j in range(n):
        out[j] = d(r) / fact
        bound[j] = a(abs(r)) / fact
        d, a = d.deriv(), a.deriv()
        fact *= j + 1
    return out, bound


def _cluster_roots(factors: Sequence[Polynomial]) -> list[tuple[complex, int]]:
    roots: list[complex] = []
    for f in factors:
        f = f.trim()
        if f.degree() >= 1:
            roots.extend(complex(x) for x in f.roots())
    out: list[list[complex]] = []
    for r in roots:
        for cl in out:
            if abs(cl[0] - r) <= 1e-6 * max(1.0, abs(r)):
                cl.append(r)
                break
        else:
            out.append([r])
    return [(complex(np.mean(cl)) if len(cl) > 1 else cl[0], len(cl)) for cl in out]


def _poles(name: str, p: Polynomial, q: Polynomial | None, tau: float,
           factors: Sequence[Polynomial]) -> list[Pole]:
    """Poles of (p(s) + q(s) e^{-sτ}) / Π factors(s).

    The exponential is entire and never zero, so the candidates are the roots
    of the factors; a candidate of multiplicity k in the denominator is a pole
    of order k - z, z the order of the numerator's zero there (the K/s terms
    of h11 cancel this way at s = 0).  The numerator's Taylor coefficients
    about r are divided by max(1, |e^{-rτ}|) so that far-left roots do not
    overflow; a coefficient counts as zero below 1e-12 of its rounding bound
    (1e-6 at a repeated root, which np.roots finds less accurately).
    """
    den = Polynomial([1.0])
    for f in factors:
        den = den * f
    out = []
    for r, k in _cluster_roots(factors):
        a, scale = _taylor(p, r, k + 1)
        log_e = (-r * tau).real  # log |e^{-rτ}|
        norm = max(0.0, log_e)   # divide everything by e^{norm}
        a, scale = a * math.exp(-norm), scale * math.exp(-norm)
        if q is not None:
            qt, qb = _taylor(q, r, k + 1)
            et = np.array([(-tau) ** j / math.factorial(j) for j in range(k + 1)])
            et = et * np.exp(-r * tau - norm)
            a = a + np.array([np.sum(qt[: j + 1] * et[j::-1]) for j in range(k + 1)])
            scale = scale + np.array([np.sum(qb[: j + 1] * np.abs(et[j::-1]))
                                      for j in range(k + 1)])
        # A simple root is accurate to rounding; a k-fold one only to ~eps^(1/k).
        tol = 1e-12 if k == 1 else 1e-6
        z = 0
        while z < k and abs(a[z]) <= tol * scale[z]:
            z += 1
        order = k - z
        if order <= 0:
            continue  # removable
        residue = None  # only where Llewellyn needs it: on the axis (or right of it)
        if order == 1 and r.real >= -1e-9 * max(1.0, abs(r)):
            with np.errstate(over="ignore", invalid="ignore"):
                res = complex(a[k - 1] * math.exp(min(norm, 700.0))
                              / _taylor(den, r, k + 1)[0][k])
            residue = res if norm < 700.0 and np.isfinite(res) else None
        out.append(Pole(name, r, order, residue))
    return out


def hybrid_poles(params: TwoPortParams, model: str = "smc") -> list[Pole]:
    """All poles of h11 and h22 (finite s), from the closed form's polynomials.

    A model without a closed form (not in ``MODELS``) goes through its rows
    (``generic.generic_hybrid_poles``): only its poles in the closed right
    half-plane are listed, and ``ArithmeticError`` says they are undetermined.
    """
    if model not in MODELS:
        linear_model(model)  # an unknown name: the error lists the registered ones
        from mj_teleop.analysis.generic import generic_hybrid_poles

        return generic_hybrid_poles(params, model)
    r = rational_hybrid(params, model)
    return (_poles("h11", r.p11, r.q11, r.T1 + r.T2, r.den11)
            + _poles("h22", r.n22, None, 0.0, (r.P,)))
