"""Absolute stability and transparency of the delayed two-port (section 4, Appendix).

The closed loop is written as the hybrid two-port of eq. (29),

    [F_h; -V_s] = [[h11, h12], [h21, h22]] [V_m; F_e],

with velocities V and torques F in the Laplace domain, C = B + K/s for each
side's PD part, Z = m s + c the true arm (eqs. 1-2), Ẑ = m̂ s + ĉ the nominal
arm the controllers and observers believe, and G = L/(s + L) the observers'
low-pass (eqs. 34-35).  Three closed-loop models are offered:

``smc``
    The desired models that hold on the sliding surface, (21) and (28)::

        Ẑ_m V_m = C_m (e^{-sT2} V_s - V_m) + (1 - θ_m) F̂_h           (21)
        Ẑ_s V_s = C_s (e^{-sT1} V_m - V_s) - (1 - θ_s) F̂_e           (28)

    with the observers of eq. (4) on the nominal model and the true plant,
    f̂_h = G_h (m̂ ẍ_m + ĉ ẋ_m - u_m) and f̂_e = G_e (u_s - m̂ ẍ_s - ĉ ẋ_s),
    which with (1)-(2) give F̂_h = G_h (F_h + (Ẑ_m - Z_m) V_m) and
    F̂_e = G_e (F_e - (Ẑ_s - Z_s) V_s): the observer sees the model error as
    part of the force.  With nominal = true these are eqs. (34)-(35).
``pd``
    The comparison of Fig. 7: true forces, no observer, no θ::

        Z_m V_m = C_m (e^{-sT2} V_s - V_m) + F_h
        Z_s V_s = C_s (e^{-sT1} V_m - V_s) - F_e
``smc_boundary``
    The linear model the simulator runs while the switching term is inside
    its boundary layer (Remark 1, sat(S/φ) = S/φ, gain κ = K_sw/φ): the true
    plant (1)-(2) driven by (22)/(26), with the sliding variable of (16)-(17),
    (27): s·S = I, I = Ẑ V - C(...) - side·(1 - θ) F̂.  As κ → ∞ it tends
    to ``smc``.

``hybrid_matrix`` derives h numerically: at each s it writes the model's
closed-loop equations with the unknowns (F_h, V_s and the internal signals)
and solves the batch of small linear systems, one column per unit input
(V_m = 1, F_e = 0) and (V_m = 0, F_e = 1).  ``closed_form_hybrid`` gives the
same in closed form and ``appendix_hybrid`` the Appendix exactly as printed.
Every model reduces to one shape: with Γ the side's force transmission,
Γ = (1 - θ) G for ``smc``, Γ = [s² + (1 - θ) L (s + κ)] / ((s + L)(s + κ))
for ``smc_boundary`` and Γ = 1 for ``pd`` (which also has Ẑ = Z)::

    Γ_m (F_h + ΔZ_m V_m) = (Ẑ_m + C_m) V_m - C_m e^{-sT2} V_s,     ΔZ = Ẑ - Z
    (Ẑ_s + C_s) V_s - C_s e^{-sT1} V_m = -Γ_s (F_e - ΔZ_s V_s)

so that, with D_s = Ẑ_s + C_s - Γ_s ΔZ_s,

    h11 = (Ẑ_m + C_m)/Γ_m - ΔZ_m - C_m C_s e^{-s(T1+T2)} / (Γ_m D_s)
    h12 = C_m e^{-sT2} Γ_s / (Γ_m D_s)
    h21 = -C_s e^{-sT1} / D_s
    h22 = Γ_s / D_s

Discrepancies in the printed Appendix (checked in tests/test_stability.py):

* h21 is printed as -(-(B_s + K_s/s) e^{-sT1})/(Z_s + C_s): one minus sign
  too many.  The derivation gives h21 = -C_s e^{-sT1}/(Z_s + C_s), which
  tends to -1 as eq. (31) requires.
* h12 is printed without the factor (1 - θ_s)/(1 - θ_m); it is right only
  when θ_m = θ_s (the paper uses a single θ).
* h11 writes τ1 + τ2 for the delays T1 + T2.
* The Appendix has no nominal model: it assumes m̂ = m, ĉ = c.

Llewellyn's criteria (section 4.1) are in ``analyze_stability``; the
transparency measures (30), (32), (33) in ``transmitted_impedance``,
``z_tmin`` and ``z_twidth``.  Pure numpy: no MuJoCo, no I/O.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

from mj_teleop.errors import SceneError
from mj_teleop.scene import Scene

MODELS = ("smc", "pd", "smc_boundary")

#: Relative tolerance of the verdict: Re h ≥ -TOL·scale and η ≥ 1 - TOL.
TOL = 1e-9


# ---------------------------------------------------------------------------
# Parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TwoPortParams:
    """Every number the linear two-port depends on, unvalidated plain floats.

    True arms m, c (eqs. 1-2, Table 1); nominal arms mh, ch (what observers and
    sliding surfaces believe); gains K, B (Table 2); observer gains L_h, L_e
    (eqs. 34-35); θ_m, θ_s (eqs. 14, 26); delays T1, T2 (s, section 2.2);
    boundary-layer gains kappa = K_sw/φ (Remark 1, used by ``smc_boundary``).
    """

    m_m: float = 0.0018
    c_m: float = 0.002
    m_s: float = 0.0018
    c_s: float = 0.002
    mh_m: float = 0.0018
    ch_m: float = 0.002
    mh_s: float = 0.0018
    ch_s: float = 0.002
    K_m: float = 850.0
    B_m: float = 450.0
    K_s: float = 850.0
    B_s: float = 450.0
    L_h: float = 12.0
    L_e: float = 12.0
    theta_m: float = 0.6
    theta_s: float = 0.6
    T1: float = 0.5
    T2: float = 0.5
    kappa_m: float = 100.0
    kappa_s: float = 100.0

    def replace(self, **changes: float) -> TwoPortParams:
        return dataclasses.replace(self, **changes)


def params_from_scene(scene: Scene) -> TwoPortParams:
    """The two-port parameters of a scene (nominal defaults to the plant)."""
    p, c, ch, nom = scene.plant, scene.controller, scene.channel, scene.nominal
    return TwoPortParams(
        m_m=p.m_m, c_m=p.c_m, m_s=p.m_s, c_s=p.c_s,
        mh_m=nom.m_m, ch_m=nom.c_m, mh_s=nom.m_s, ch_s=nom.c_s,
        K_m=c.K_m, B_m=c.B_m, K_s=c.K_s, B_s=c.B_s, L_h=c.L_h, L_e=c.L_e,
        theta_m=c.theta_m, theta_s=c.theta_s, T1=ch.T1, T2=ch.T2,
        kappa_m=c.K1 / c.phi, kappa_s=c.K2 / c.phi,
    )


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise SceneError(f"model = {model!r}: must be one of {', '.join(MODELS)}")


def _check_theta(params: TwoPortParams, model: str) -> None:
    if model == "pd":
        return
    for key in ("theta_m", "theta_s"):
        value = getattr(params, key)
        if not 0.0 <= value < 1.0:
            raise SceneError(f"controller.{key} = {value!r}: must be in [0, 1): h11 divides "
                             "by 1 - theta_m and the desired models (21), (28) by 1 - theta")


def frequency_grid(w_min: float, w_max: float, points: int) -> np.ndarray:
    """Log-spaced ω (rad/s) from w_min to w_max, both included.

    Raises:
      SceneError: naming the flag (--w-min, --w-max, --points) and the value.
    """
    if not (isinstance(points, int) and points >= 2):
        raise SceneError(f"--points = {points!r}: need a whole number >= 2")
    if not (math.isfinite(w_min) and w_min > 0):
        raise SceneError(f"--w-min = {w_min!r}: must be > 0 rad/s on a log-spaced grid")
    if not (math.isfinite(w_max) and w_max > w_min):
        raise SceneError(f"--w-max = {w_max!r}: must be finite and > --w-min = {w_min!r}")
    return np.logspace(math.log10(w_min), math.log10(w_max), points)


# ---------------------------------------------------------------------------
# Hybrid matrix by solving the closed-loop equations (eq. 29)
# ---------------------------------------------------------------------------


def _as_s(s: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(s, dtype=complex))


def hybrid_matrix(s: Any, params: TwoPortParams, model: str = "smc") -> np.ndarray:
    """h(s) of eq. (29), derived by solving the closed-loop equations at each s.

    Args:
      s: complex frequencies, any shape (use ``1j * w`` for the response).
      params: the two-port's numbers.
      model: ``"smc"`` (desired models 21, 28 with observers 34, 35 on the
        nominal model), ``"pd"`` (Fig. 7) or ``"smc_boundary"``.

    Returns:
      Complex array of shape ``s.shape + (2, 2)``, ``[..., i, j] = h_{i+1, j+1}``.
    """
    _check_model(model)
    _check_theta(params, model)
    s = _as_s(s)
    shape = s.shape
    s = s.reshape(-1)
    builder = {"smc": _equations_smc, "pd": _equations_pd,
               "smc_boundary": _equations_boundary}[model]
    M, R, i_fh, i_vs = builder(s, params)
    X = np.linalg.solve(M, R)  # (N, n, 2): one column per unit input (V_m, F_e)
    h = np.empty((s.size, 2, 2), dtype=complex)
    h[:, 0, :] = X[:, i_fh, :]   # F_h = h11 V_m + h12 F_e
    h[:, 1, :] = -X[:, i_vs, :]  # -V_s = h21 V_m + h22 F_e
    return h.reshape(shape + (2, 2))


def _common(s: np.ndarray, p: TwoPortParams) -> dict[str, np.ndarray]:
    return {
        "Cm": p.B_m + p.K_m / s, "Cs": p.B_s + p.K_s / s,          # PD parts of (14), (26)
        "Zm": p.m_m * s + p.c_m, "Zs": p.m_s * s + p.c_s,          # true arms (1), (2)
        "Zhm": p.mh_m * s + p.ch_m, "Zhs": p.mh_s * s + p.ch_s,    # nominal arms
        "Gh": p.L_h / (s + p.L_h), "Ge": p.L_e / (s + p.L_e),      # observers (34), (35)
        "e1": np.exp(-s * p.T1), "e2": np.exp(-s * p.T2),          # channel, section 2.2
    }


def _system(n: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((N, n, n), dtype=complex), np.zeros((N, n, 2), dtype=complex)


def _equations_pd(s: np.ndarray, p: TwoPortParams):
    """Fig. 7: unknowns (F_h, V_s); inputs (V_m, F_e)."""
    c = _common(s, p)
    FH, VS = 0, 1
    M, R = _system(2, s.size)
    # Z_m V_m = C_m (e2 V_s - V_m) + F_h
    M[:, 0, FH] = 1.0
    M[:, 0, VS] = c["Cm"] * c["e2"]
    R[:, 0, 0] = c["Zm"] + c["Cm"]
    # Z_s V_s = C_s (e1 V_m - V_s) - F_e
    M[:, 1, VS] = c["Zs"] + c["Cs"]
    R[:, 1, 0] = c["Cs"] * c["e1"]
    R[:, 1, 1] = -1.0
    return M, R, FH, VS


def _equations_smc(s: np.ndarray, p: TwoPortParams):
    """Desired models (21), (28), observers (4) on the nominal model, true plant (1)-(2).

    Unknowns (F_h, U_m, F̂_h, V_s, U_s, F̂_e); inputs (V_m, F_e).
    """
    c = _common(s, p)
    FH, UM, FHH, VS, US, FEH = range(6)
    M, R = _system(6, s.size)
    # (1): Z_m V_m = U_m + F_h
    M[:, 0, UM] = 1.0
    M[:, 0, FH] = 1.0
    R[:, 0, 0] = c["Zm"]
    # (21): Ẑ_m V_m = C_m (e2 V_s - V_m) + (1 - θ_m) F̂_h
    M[:, 1, VS] = c["Cm"] * c["e2"]
    M[:, 1, FHH] = 1.0 - p.theta_m
    R[:, 1, 0] = c["Zhm"] + c["Cm"]
    # (4), (34): F̂_h = G_h (Ẑ_m V_m - U_m)
    M[:, 2, FHH] = 1.0
    M[:, 2, UM] = c["Gh"]
    R[:, 2, 0] = c["Gh"] * c["Zhm"]
    # (2): Z_s V_s = U_s - F_e
    M[:, 3, VS] = c["Zs"]
    M[:, 3, US] = -1.0
    R[:, 3, 1] = -1.0
    # (28): Ẑ_s V_s = C_s (e1 V_m - V_s) - (1 - θ_s) F̂_e
    M[:, 4, VS] = c["Zhs"] + c["Cs"]
    M[:, 4, FEH] = 1.0 - p.theta_s
    R[:, 4, 0] = c["Cs"] * c["e1"]
    # (35): F̂_e = G_e (U_s - Ẑ_s V_s)
    M[:, 5, FEH] = 1.0
    M[:, 5, US] = -c["Ge"]
    M[:, 5, VS] = c["Ge"] * c["Zhs"]
    return M, R, FH, VS


def _equations_boundary(s: np.ndarray, p: TwoPortParams):
    """True plant (1)-(2), controls (22), (26) with sat linear (κ = K_sw/φ), sliding
    variables (16)-(17), (27), observers (4) on the nominal model.

    Unknowns (F_h, U_m, S_m, F̂_h, V_s, U_s, S_s, F̂_e); inputs (V_m, F_e).
    """
    c = _common(s, p)
    FH, UM, SM, FHH, VS, US, SS, FEH = range(8)
    M, R = _system(8, s.size)
    # (1): Z_m V_m = U_m + F_h
    M[:, 0, UM] = 1.0
    M[:, 0, FH] = 1.0
    R[:, 0, 0] = c["Zm"]
    # (22): U_m = C_m (e2 V_s - V_m) - θ_m F̂_h - κ_m S_m
    M[:, 1, UM] = 1.0
    M[:, 1, VS] = -c["Cm"] * c["e2"]
    M[:, 1, FHH] = p.theta_m
    M[:, 1, SM] = p.kappa_m
    R[:, 1, 0] = -c["Cm"]
    # (16)-(17): s S_m = Ẑ_m V_m - C_m (e2 V_s - V_m) - (1 - θ_m) F̂_h
    M[:, 2, SM] = s
    M[:, 2, VS] = c["Cm"] * c["e2"]
    M[:, 2, FHH] = 1.0 - p.theta_m
    R[:, 2, 0] = c["Zhm"] + c["Cm"]
    # (4), (34): F̂_h = G_h (Ẑ_m V_m - U_m)
    M[:, 3, FHH] = 1.0
    M[:, 3, UM] = c["Gh"]
    R[:, 3, 0] = c["Gh"] * c["Zhm"]
    # (2): Z_s V_s = U_s - F_e
    M[:, 4, VS] = c["Zs"]
    M[:, 4, US] = -1.0
    R[:, 4, 1] = -1.0
    # (26): U_s = C_s (e1 V_m - V_s) + θ_s F̂_e - κ_s S_s
    M[:, 5, US] = 1.0
    M[:, 5, VS] = c["Cs"]
    M[:, 5, FEH] = -p.theta_s
    M[:, 5, SS] = p.kappa_s
    R[:, 5, 0] = c["Cs"] * c["e1"]
    # (27): s S_s = Ẑ_s V_s - C_s (e1 V_m - V_s) + (1 - θ_s) F̂_e
    M[:, 6, SS] = s
    M[:, 6, VS] = -(c["Zhs"] + c["Cs"])
    M[:, 6, FEH] = -(1.0 - p.theta_s)
    R[:, 6, 0] = -c["Cs"] * c["e1"]
    # (35): F̂_e = G_e (U_s - Ẑ_s V_s)
    M[:, 7, FEH] = 1.0
    M[:, 7, US] = -c["Ge"]
    M[:, 7, VS] = c["Ge"] * c["Zhs"]
    return M, R, FH, VS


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
    """The closed form of h (module docstring) as polynomials, for one model."""
    _check_model(model)
    _check_theta(params, model)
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
    """All poles of h11 and h22 (finite s), from the closed form's polynomials."""
    r = rational_hybrid(params, model)
    return (_poles("h11", r.p11, r.q11, r.T1 + r.T2, r.den11)
            + _poles("h22", r.n22, None, 0.0, (r.P,)))


def _classify(pole: Pole) -> str:
    tol = 1e-9 * max(1.0, abs(pole.s))
    if pole.s.real > tol:
        return "rhp"
    if pole.s.real >= -tol:
        return "axis"
    return "lhp"


def _axis_pole_ok(pole: Pole) -> bool:
    """Llewellyn: simple, with a real positive residue."""
    if pole.order != 1 or pole.residue is None:
        return False
    res = pole.residue
    return res.real > 0 and abs(res.imag) <= 1e-8 * abs(res)


# ---------------------------------------------------------------------------
# Llewellyn's criteria and transparency (section 4.1)
# ---------------------------------------------------------------------------


def llewellyn_eta(h: np.ndarray) -> np.ndarray:
    """η(ω) = -cos∠(h12 h21) + 2 Re h11 Re h22 / |h12 h21| (section 4.1).

    Where h12 h21 = 0 the two-port is unilateral and η is +inf.
    """
    p = h[..., 0, 1] * h[..., 1, 0]
    mag = np.abs(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = -np.cos(np.angle(p)) + 2.0 * h[..., 0, 0].real * h[..., 1, 1].real / mag
    return np.where(mag == 0.0, np.inf, eta)


def transmitted_impedance(h: np.ndarray, z_e: Any) -> np.ndarray:
    """Z_t = (h11 + Δh Z_e) / (1 + h22 Z_e), Δh = h11 h22 - h12 h21 (eq. 30)."""
    dh = h[..., 0, 0] * h[..., 1, 1] - h[..., 0, 1] * h[..., 1, 0]
    return (h[..., 0, 0] + dh * z_e) / (1.0 + h[..., 1, 1] * z_e)


def z_tmin(h: np.ndarray) -> np.ndarray:
    """Z_tmin = Z_t at Z_e = 0 = h11 (eq. 32)."""
    return h[..., 0, 0]


def z_twidth(h: np.ndarray) -> np.ndarray:
    """Z_twidth = Z_t(Z_e → ∞) - Z_tmin = -h12 h21 / h22 (eq. 33)."""
    return -h[..., 0, 1] * h[..., 1, 0] / h[..., 1, 1]


def wall_impedance(s: Any, mass: float, stiffness: float, damping: float,
                   lever: float) -> np.ndarray:
    """The wall seen at the slave joint: Z_e = ℓ² (M_w s + b + k/s), N·m·s/rad.

    A plate of mass M_w (kg) on a spring k (N/m) and damper b (N·s/m), met at
    lever ℓ (m): torque = ℓ·force and tip velocity = ℓ·joint rate.  Valid
    while in contact (the wall is one-sided).
    """
    s = _as_s(s)
    return lever**2 * (mass * s + damping + stiffness / s)


def scene_wall_impedance(s: Any, scene: Scene) -> np.ndarray:
    """``wall_impedance`` with the scene's ``[wall]`` and ``plant.link_length``."""
    w = scene.wall
    return wall_impedance(s, w.mass, w.stiffness, w.damping, scene.plant.link_length)


@dataclass
class StabilityResult:
    """Llewellyn's criteria over a band: per-ω arrays and one verdict."""

    model: str
    w: np.ndarray
    h: np.ndarray
    re_h11: np.ndarray
    re_h22: np.ndarray
    eta: np.ndarray
    absolutely_stable: bool
    min_eta: float
    w_at_min_eta: float
    min_re_h11: float
    w_at_min_re_h11: float
    min_re_h22: float
    w_at_min_re_h22: float
    poles: list[Pole]
    rhp_poles: list[Pole]
    bad_axis_poles: list[Pole]
    w_first_re_h11_negative: float | None
    w_first_re_h22_negative: float | None
    w_first_eta_below_1: float | None
    reasons: list[str] = field(default_factory=list)

    @property
    def band(self) -> tuple[float, float]:
        return float(self.w[0]), float(self.w[-1])

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "absolutely_stable": self.absolutely_stable,
            "band": list(self.band),
            "points": int(self.w.size),
            "min_eta": _json_float(self.min_eta),
            "w_at_min_eta": self.w_at_min_eta,
            "min_re_h11": self.min_re_h11,
            "w_at_min_re_h11": self.w_at_min_re_h11,
            "min_re_h22": self.min_re_h22,
            "w_at_min_re_h22": self.w_at_min_re_h22,
            "w_first_re_h11_negative": self.w_first_re_h11_negative,
            "w_first_re_h22_negative": self.w_first_re_h22_negative,
            "w_first_eta_below_1": self.w_first_eta_below_1,
            "rhp_poles": [p.to_json_dict() for p in self.rhp_poles],
            "bad_imaginary_axis_poles": [p.to_json_dict() for p in self.bad_axis_poles],
            "poles": [p.to_json_dict() for p in self.poles],
            "reasons": list(self.reasons),
        }


def _json_float(x: float) -> float | str:
    return x if math.isfinite(x) else str(x)


def _first(w: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(w[idx[0]]) if idx.size else None


def analyze_stability(params: TwoPortParams, w: np.ndarray, model: str = "smc",
                      h: np.ndarray | None = None) -> StabilityResult:
    """Llewellyn's absolute-stability criteria (section 4.1) over the ω grid.

    Conditions: h11, h22 have no open-RHP poles, and poles on the imaginary
    axis are simple with real positive residues; Re h11 ≥ 0 and Re h22 ≥ 0;
    η(ω) ≥ 1.  The frequency conditions are checked on the grid only, with a
    relative tolerance ``TOL`` (η ≥ 1 - TOL; Re h ≥ -TOL·|h|).

    Args:
      params: the two-port's numbers.
      w: angular frequencies (rad/s), increasing, > 0.
      model: one of ``MODELS``.
      h: the hybrid matrix at 1j*w if already computed.
    """
    w = np.asarray(w, dtype=float)
    if h is None:
        h = hybrid_matrix(1j * w, params, model)
    re11, re22 = h[:, 0, 0].real, h[:, 1, 1].real
    eta = llewellyn_eta(h)
    neg11 = re11 < -TOL * np.abs(h[:, 0, 0])
    neg22 = re22 < -TOL * np.abs(h[:, 1, 1])
    low_eta = ~(eta >= 1.0 - TOL)  # NaN counts as a failure
    poles = hybrid_poles(params, model)
    rhp = [p for p in poles if _classify(p) == "rhp"]
    bad_axis = [p for p in poles if _classify(p) == "axis" and not _axis_pole_ok(p)]
    i_eta = int(np.nanargmin(np.where(np.isnan(eta), -np.inf, eta)))
    i11, i22 = int(np.argmin(re11)), int(np.argmin(re22))
    reasons = []
    if rhp:
        reasons.append("h11/h22 have poles in the open right half-plane: "
                       + ", ".join(f"{p.function} at s = {p.s:.4g}" for p in rhp))
    if bad_axis:
        reasons.append("imaginary-axis poles not simple with real positive residue: "
                       + ", ".join(f"{p.function} at s = {p.s:.4g}" for p in bad_axis))
    if neg11.any():
        reasons.append(f"Re h11 < 0 (min {re11[i11]:.4g} at {w[i11]:.4g} rad/s)")
    if neg22.any():
        reasons.append(f"Re h22 < 0 (min {re22[i22]:.4g} at {w[i22]:.4g} rad/s)")
    if low_eta.any():
        reasons.append(f"eta < 1 (min {eta[i_eta]:.4g} at {w[i_eta]:.4g} rad/s)")
    return StabilityResult(
        model=model, w=w, h=h, re_h11=re11, re_h22=re22, eta=eta,
        absolutely_stable=not reasons,
        min_eta=float(eta[i_eta]), w_at_min_eta=float(w[i_eta]),
        min_re_h11=float(re11[i11]), w_at_min_re_h11=float(w[i11]),
        min_re_h22=float(re22[i22]), w_at_min_re_h22=float(w[i22]),
        poles=poles, rhp_poles=rhp, bad_axis_poles=bad_axis,
        w_first_re_h11_negative=_first(w, neg11),
        w_first_re_h22_negative=_first(w, neg22),
        w_first_eta_below_1=_first(w, low_eta),
        reasons=reasons,
    )


# ---------------------------------------------------------------------------
# Stability maps over two scene keys
# ---------------------------------------------------------------------------

#: Map-axis aliases: one name that sets both sides.
MAP_ALIASES: dict[str, tuple[str, ...]] = {
    "controller.theta": ("controller.theta_m", "controller.theta_s"),
    "channel.T": ("channel.T1", "channel.T2"),
    "controller.K": ("controller.K_m", "controller.K_s"),
    "controller.B": ("controller.B_m", "controller.B_s"),
    "controller.L": ("controller.L_h", "controller.L_e"),
    "controller.K_sw": ("controller.K1", "controller.K2"),
}

_MAP_SECTIONS = ("plant", "channel", "controller")
_POSITIVE = {"plant.m_m", "plant.m_s", "controller.L_h", "controller.L_e", "controller.phi",
             "controller.nominal.m_m", "controller.nominal.m_s"}


def map_keys() -> list[str]:
    """Every scene key a stability map can vary (the analysis ignores the rest)."""
    keys = list(MAP_ALIASES)
    for sec in _MAP_SECTIONS:
        for f in dataclasses.fields(getattr(Scene(), sec)):
            if f.name in ("kind", "nominal"):
                continue
            keys.append(f"{sec}.{f.name}")
    keys += [f"controller.nominal.{k}" for k in ("m_m", "c_m", "m_s", "c_s")]
    return keys


def check_map_axis(key: str, values: np.ndarray, flag: str) -> None:
    """Refuse an unknown key or values outside what the key accepts."""
    keys = map_keys()
    if key not in keys:
        raise SceneError(f"{flag} = {key!r}: not a scene key the stability map can vary "
                         f"(valid keys: {', '.join(keys)})")
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        raise SceneError(f"{flag} range for {key}: values must be finite")
    lo, hi = float(values.min()), float(values.max())
    for k in MAP_ALIASES.get(key, (key,)):
        if k.endswith(("theta_m", "theta_s")) and not (lo >= 0.0 and hi < 1.0):
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: theta must be in [0, 1) "
                             "(h11 divides by 1 - theta)")
        if k in _POSITIVE and lo <= 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be > 0")
        if k not in _POSITIVE and lo < 0.0:
            raise SceneError(f"{flag} for {key} = {lo:g}..{hi:g}: {k} must be >= 0")


def set_scene_value(scene: Scene, key: str, value: float) -> Scene:
    """A copy of the scene with one map key (or alias) set, *not* re-validated.

    The analysis is continuous-time, so a map over ``channel.T`` may use
    delays that are not whole multiples of ``sim.dt`` (a run would refuse
    them).  A nominal left to default follows the plant, as at load.
    """
    for k in MAP_ALIASES.get(key, (key,)):
        parts = k.split(".")
        if parts[:2] == ["controller", "nominal"]:
            nom = dataclasses.replace(scene.nominal, **{parts[2]: float(value)})
            scene = scene.replace(controller=dataclasses.replace(scene.controller, nominal=nom))
        else:
            sec, name = parts
            scene = scene.replace(**{sec: dataclasses.replace(getattr(scene, sec),
                                                              **{name: float(value)})})
    return scene


@dataclass
class StabilityMap:
    """Llewellyn's verdict over a grid of two scene keys; arrays are (ny, nx)."""

    model: str
    x_key: str
    x: np.ndarray
    y_key: str
    y: np.ndarray
    w: np.ndarray
    stable: np.ndarray
    min_eta: np.ndarray
    min_re_h11: np.ndarray
    min_re_h22: np.ndarray
    rhp: np.ndarray


def stability_map(scene: Scene, x_key: str, x: np.ndarray, y_key: str, y: np.ndarray,
                  w: np.ndarray, model: str | None = None) -> StabilityMap:
    """``analyze_stability`` at every (x, y) of the grid (each vectorised over ω)."""
    model = model or scene.controller.kind
    check_map_axis(x_key, x, "--map-x")
    check_map_axis(y_key, y, "--map-y")
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    shape = (y.size, x.size)
    stable = np.zeros(shape, dtype=bool)
    rhp = np.zeros(shape, dtype=bool)
    min_eta, min11, min22 = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    for iy, yv in enumerate(y):
        sy = set_scene_value(scene, y_key, yv)
        for ix, xv in enumerate(x):
            res = analyze_stability(params_from_scene(set_scene_value(sy, x_key, xv)), w, model)
            stable[iy, ix] = res.absolutely_stable
            rhp[iy, ix] = bool(res.rhp_poles)
            min_eta[iy, ix], min11[iy, ix], min22[iy, ix] = (res.min_eta, res.min_re_h11,
                                                             res.min_re_h22)
    return StabilityMap(model, x_key, x, y_key, y, np.asarray(w), stable, min_eta, min11,
                        min22, rhp)


# ---------------------------------------------------------------------------
# The scene's own terminated loop: characteristic roots (beyond Llewellyn)
# ---------------------------------------------------------------------------
#
# Llewellyn's criteria are sufficient for every passive termination.  With the
# scene's own operator Z_h and wall Z_e the loop is a linear system whose
# characteristic function, by eliminating the two-port's internal signals
# (a Schur complement of the closed-loop equations), is
#
#     det = det(internal) · [h11 + Δh Z_e + Z_h (1 + h22 Z_e)],
#
# and with the closed form above (Δh = A n22 / (s nΓ_m P), no delay: the
# delayed parts of h11 h22 and h12 h21 cancel) the bracket's numerator is the
# quasi-polynomial
#
#     D(s) = dZ_h [A Q + q11 dZ_e e^{-s(T1+T2)}] + nZ_h s nΓ_m Q,
#     Q = P dZ_e + n22 nZ_e,
#
# for Z_e = nZ_e/dZ_e, Z_h = nZ_h/dZ_h.  The factors cleared on the way (s,
# s + L, s + κ, nΓ_m, whose roots are at the origin or in the open LHP for
# 0 ≤ θ < 1) are dropped.  For smc with nominal = true and Z_h = 0 this is
# s²(s+L_h)(s+L_e)·{[(Z_s + C_s) + (1-θ_s) G_e Z_e](Z_m + C_m) - C_m C_s e^{-sτ}}.


@dataclass(frozen=True)
class QuasiPolynomial:
    """D(s) = Σ_k P_k(s) e^{-s τ_k} (Bellman & Cooke, ch. 13; Michiels & Niculescu,
    *Stability and Stabilization of Time-Delay Systems*, ch. 1).

    ``polys[0]`` is the delay-free term (τ = 0).  The quasi-polynomial is of
    retarded type when every delayed term has lower degree than ``polys[0]``:
    then only finitely many roots lie right of any vertical line and, for
    large |s| in the closed RHP, D ≈ P_0.
    """

    polys: tuple[Polynomial, ...]
    delays: tuple[float, ...]

    def __call__(self, s: Any) -> np.ndarray:
        s = np.asarray(s, dtype=complex)
        return sum(p(s) * np.exp(-s * t) for p, t in zip(self.polys, self.delays, strict=True))

    def derivative(self, s: Any) -> np.ndarray:
        """D'(s) = Σ (P_k' - τ_k P_k) e^{-sτ_k}."""
        s = np.asarray(s, dtype=complex)
        return sum((p.deriv()(s) - t * p(s)) * np.exp(-s * t)
                   for p, t in zip(self.polys, self.delays, strict=True))

    def magnitude(self, s: Any) -> np.ndarray:
        """Σ_k Σ_i |p_ki| |s|^i |e^{-sτ_k}|: the size of the terms, against which
        D is small (its rounding scale)."""
        s = np.asarray(s, dtype=complex)
        return sum(Polynomial(np.abs(p.coef))(np.abs(s)) * np.abs(np.exp(-s * t))
                   for p, t in zip(self.polys, self.delays, strict=True))

    def shifted(self, sigma: float) -> QuasiPolynomial:
        """D(s + σ) = Σ [P_k(s + σ) e^{-στ_k}] e^{-sτ_k}."""
        x = Polynomial([sigma, 1.0])
        return QuasiPolynomial(tuple(p(x) * math.exp(-sigma * t)
                                     for p, t in zip(self.polys, self.delays, strict=True)),
                               self.delays)

    def taylor_at_zero(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The first n Taylor coefficients of D about 0, and a rounding scale
        for each (the same sums of absolute values)."""
        c, scale = np.zeros(n), np.zeros(n)
        for p, t in zip(self.polys, self.delays, strict=True):
            a = np.zeros(n)
            a[: min(n, p.coef.size)] = p.coef[:n]
            for j in range(n):
                terms = np.array([a[i] * (-t) ** (j - i) / math.factorial(j - i)
                                  for i in range(j + 1)])
                c[j] += terms.sum()
                scale[j] += np.abs(terms).sum()
        return c, scale


def _check_retarded(qp: QuasiPolynomial) -> int:
    n = qp.polys[0].degree()
    for p, t in zip(qp.polys[1:], qp.delays[1:], strict=True):
        if t <= 0.0:
            raise ValueError("quasi-polynomial: only polys[0] may have delay 0, got "
                             f"delays {qp.delays}")
        if p.degree() >= n and np.any(p.coef != 0):
            raise ValueError(f"quasi-polynomial of neutral type (a delayed term of degree "
                             f"{p.degree()} >= {n}): the RHP count needs a retarded one")
    return n


def _origin_order(qp: QuasiPolynomial, tol: float = 1e-10) -> int:
    """Order of the zero of D at s = 0 (0 if D(0) ≠ 0)."""
    n = qp.polys[0].degree() + 1
    c, scale = qp.taylor_at_zero(n + 1)
    m = 0
    while m < n and abs(c[m]) <= tol * max(scale[m], 1e-300):
        m += 1
    return m


def _mag2_poly(p: Polynomial) -> Polynomial:
    """|p(jω)|² as a polynomial in ω (p real)."""
    q = p * Polynomial(p.coef * (-1.0) ** np.arange(p.coef.size))  # p(s) p(-s), even
    c = np.zeros(q.coef.size)
    c[::2] = q.coef[::2] * (-1.0) ** np.arange((q.coef.size + 1) // 2)
    return Polynomial(c)


def _crossover(qp: QuasiPolynomial) -> float:
    """An ω_c beyond which Σ_{k≥1} |P_k(jω)| < |P_0(jω)| / 2 (so arg D = arg P_0 + a
    winding-free correction): the last real root of 4 n Σ|P_k|² - |P_0|²."""
    k = len(qp.polys) - 1
    if k == 0:
        return 0.0
    e = -_mag2_poly(qp.polys[0])
    for p in qp.polys[1:]:
        e = e + 4.0 * k * _mag2_poly(p)
    e = e.trim()
    if e.degree() < 1:
        return 0.0
    r = e.roots()
    real = r[(np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r))) & (r.real > 0)].real
    return float(real.max()) * 1.01 if real.size else 0.0


def _root_angle(w: np.ndarray, r: complex) -> np.ndarray:
    """arg(jω - r), continuous in ω for Re r ≠ 0."""
    if r.real < 0:
        return np.arctan2(w - r.imag, -r.real)
    return np.arctan2(r.imag - w, r.real) + math.pi


def _strip_s(qp: QuasiPolynomial) -> tuple[QuasiPolynomial, int]:
    """Divide out the power of s common to every P_k (an exact origin root)."""
    k = 0
    polys = [p.trim() for p in qp.polys]
    while all(p.coef.size > 1 and p.coef[0] == 0.0 for p in polys if np.any(p.coef != 0)):
        polys = [Polynomial(p.coef[1:]) if p.coef.size > 1 else p for p in polys]
        k += 1
    return QuasiPolynomial(tuple(polys), qp.delays), k


def _axis_phase(qp: QuasiPolynomial, m: int, max_depth: int = 40) -> float:
    """Δ_{ω: 0→∞} arg g(jω), g = D/s^m (m = order of D's zero at 0, P_0(0) ≠ 0 or m = 0).

    A uniform grid where the delayed terms can dominate (ω < ω_c), refined by
    bisection until every phase step is below π/4; beyond ω_c,
    arg D = arg P_0 + arg(1 + R) with |R| < 1/2, which cannot wind, and
    arg P_0 changes by Σ_roots [π/2 - arg(jω_c - r)] up to ω = ∞.
    """
    w_c = _crossover(qp)
    tau = max(qp.delays)
    phase = 0.0
    if w_c > 0:
        c_m = qp.taylor_at_zero(m + 1)[0][m]  # g(0), real and nonzero

        def g(w: np.ndarray) -> np.ndarray:
            s = 1j * w
            return qp(s) / s**m

        n_grid = int(min(64 + 16.0 * w_c * tau / math.pi, 200_000))
        w = np.linspace(0.0, w_c, n_grid)
        vals = np.empty(w.size, dtype=complex)
        vals[0] = c_m
        vals[1:] = g(w[1:])
        for _ in range(max_depth):
            bad = np.flatnonzero(~(np.abs(np.angle(vals[1:] / vals[:-1])) < math.pi / 4))
            if bad.size == 0:
                break
            mid = 0.5 * (w[bad] + w[bad + 1])
            w = np.insert(w, bad + 1, mid)
            vals = np.insert(vals, bad + 1, g(mid))
        else:
            raise ArithmeticError("argument principle: the phase of D(jω) does not resolve "
                                  f"near ω = {w[bad[0]]:.6g} rad/s (a root on the axis)")
        phase = float(np.sum(np.angle(vals[1:] / vals[:-1])))
    p0 = qp.polys[0]
    s_c = complex(0.0, w_c)
    if m > 0 and w_c == 0.0:
        raise ArithmeticError("D has a zero at s = 0 that P_0 shares: strip it first")
    phase -= float(np.angle(qp(np.array([s_c]))[0] / p0(s_c)))  # arg(1 + R) → 0 at ∞
    for r in (p0.roots() if p0.degree() >= 1 else ()):
        if abs(r.real) <= 1e-12 * abs(r):
            if abs(r.imag) < w_c:
                continue  # arg(jω - r) = π/2 all along ω > ω_c
            raise ArithmeticError("P_0 has a root on the imaginary axis past ω_c")
        phase += math.pi / 2 - float(_root_angle(np.array([w_c]), complex(r))[0])
    return phase


def count_rhp_roots(qp: QuasiPolynomial, sigma: float = 0.0) -> tuple[int, int]:
    """Roots of D with Re s > σ, by the argument principle (Michiels & Niculescu,
    *Stability and Stabilization of Time-Delay Systems*, 2nd ed., sec. 1.2;
    Stépán, *Retarded Dynamical Systems*, 1989, ch. 2).

    Along Re s = σ (shifted to the axis): N = (n - m)/2 - Δ_{ω:0→∞} arg g(jω)/π,
    g = D/s^m, n = deg P_0 (the big semicircle contributes (n - m)π for a
    retarded D), m the order of a zero of D exactly at s = σ (not in the open
    half-plane; reported instead).

    Returns:
      (N, m).

    Raises:
      ArithmeticError: a root on (or too near) the line: the count would not
        be an integer.
    """
    q = qp if sigma == 0.0 else qp.shifted(sigma)
    q, k = _strip_s(q)
    n = _check_retarded(q)
    m = _origin_order(q)
    x = (n - m) / 2.0 - _axis_phase(q, m) / math.pi
    N = int(round(x))
    if abs(x - N) > 0.05:
        raise ArithmeticError(f"argument principle gave {x:.3f} roots: a root on or near "
                              f"Re s = {sigma:g}")
    return N, m + k


def newton_root(qp: QuasiPolynomial, s0: complex, max_iter: int = 100) -> complex | None:
    """A root of D by Newton's iteration from s0 (steps capped at |s0|/2 + 1),
    or None if it does not converge to |D| ≤ 1e-10 Σ|terms|."""
    s = complex(s0)
    for _ in range(max_iter):
        d = complex(qp(np.array([s]))[0])
        dd = complex(qp.derivative(np.array([s]))[0])
        if dd == 0:
            return None
        step = d / dd
        cap = 0.5 * abs(s) + 1.0
        if abs(step) > cap:
            step *= cap / abs(step)
        s -= step
        if abs(step) <= 1e-14 * max(1.0, abs(s)):
            break
    if not np.isfinite(s):
        return None
    mag = float(qp.magnitude(np.array([s]))[0])
    return s if abs(complex(qp(np.array([s]))[0])) <= 1e-10 * mag else None


def _line_seeds(qp: QuasiPolynomial, sigma: float, n_seeds: int = 8) -> list[complex]:
    """Starting points on Re s = σ where |D|/Σ|terms| has its deepest local minima."""
    w_c = _crossover(qp.shifted(sigma))
    p0 = qp.polys[0]
    w_p = float(np.abs(p0.roots()).max()) if p0.degree() >= 1 else 0.0
    w_max = 2.0 * max(w_c, w_p) + 10.0
    n = int(min(400 + 40.0 * w_max * max(qp.delays) / math.pi, 100_000))
    w = np.linspace(0.0, w_max, n)
    s = sigma + 1j * w
    rel = np.abs(qp(s)) / qp.magnitude(s)
    i = np.flatnonzero((rel[1:-1] <= rel[:-2]) & (rel[1:-1] <= rel[2:])) + 1
    i = np.concatenate([[0], i]) if rel[0] <= rel[1] else i
    i = i[np.argsort(rel[i])][:n_seeds]
    return [complex(x) for x in s[i]]


def _count_at(qp: QuasiPolynomial, sigma: float) -> int:
    """N(Re s > σ), nudging σ by a hair when a root sits on the line."""
    for nudge in (0.0, 1e-7, -1e-7, 1e-5, -1e-5):
        try:
            return count_rhp_roots(qp, sigma + nudge * max(1.0, abs(sigma)))[0]
        except ArithmeticError:
            continue
    raise ArithmeticError(f"cannot count roots right of Re s = {sigma:g}")


def rightmost_roots(qp: QuasiPolynomial, n_levels: int = 3, sigma_min: float = -200.0,
                    at_least: int = 0) -> list[complex]:
    """The rightmost roots of D (Im ≥ 0, by decreasing real part).

    The spectral abscissa is bracketed by root counts (``count_rhp_roots``
    right of a line) and bisected; Newton's iteration from the deepest minima
    of |D|/Σ|terms| just left of it then locates the root(s).  This repeats
    for the next real part, ``n_levels`` times or until ``at_least`` roots
    (counting conjugates) are found; each level is confirmed by the count.
    A root at s = 0 is counted but not listed (``count_rhp_roots`` reports it).
    """
    found: list[complex] = []
    origin: list[complex] = []  # a root at s = 0 (count_rhp_roots' m): not listed
    n_found = 0
    hi = 0.0
    while _count_at(qp, hi) > 0:
        hi = 2.0 * hi + 1.0
    for _ in range(max(n_levels, 1) + at_least):
        if len(found) >= n_levels and n_found >= at_least:
            break
        lo = hi - 1.0
        while _count_at(qp, lo) <= n_found:
            if lo < sigma_min:
                return found
            lo = 2.0 * lo - 1.0 if lo < 0 else lo - 1.0
        for _ in range(60):  # bisect N(σ) > n_found to the next real part
            mid = 0.5 * (lo + hi)
            if _count_at(qp, mid) > n_found:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-9 * max(1.0, abs(lo)):
                break
        level = []
        for seed in _line_seeds(qp, lo - 1e-3 * max(1.0, abs(lo))):
            r = newton_root(qp, seed)
            if r is None or r.real < lo - 1e-6 * max(1.0, abs(r)):
                continue
            r = complex(r.real, abs(r.imag))
            if all(abs(r - x) > 1e-7 * max(1.0, abs(r)) for x in found + origin + level):
                level.append(r)
        if not level:
            raise ArithmeticError(f"no root located near Re s = {lo:.6g} "
                                  "although the count says one is there")
        origin += [z for z in level if abs(z) <= 1e-9]  # counted, reported apart
        found += sorted((z for z in level if abs(z) > 1e-9), key=lambda z: -z.real)
        n_found = sum(1 if abs(z.imag) <= 1e-9 * max(1.0, abs(z)) else 2
                      for z in found + origin)
        hi = min(z.real for z in level) - 1e-6 * max(1.0, abs(lo))
        if _count_at(qp, hi) != n_found:
            raise ArithmeticError(f"located {n_found} roots right of Re s = {hi:.6g} but "
                                  f"the argument principle counts {_count_at(qp, hi)}")
    return found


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


@dataclass
class TerminatedLoop:
    """Stability of one terminated loop: its RHP roots and rightmost roots."""

    label: str
    model: str
    rhp_count: int
    origin_order: int
    rhp_roots: list[complex]
    rightmost: list[complex]
    located: bool = True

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
        located = self.located
        return {"label": self.label, "model": self.model, "stable": self.stable,
                "located": located,
                "rhp_count": self.rhp_count, "origin_roots": self.origin_order,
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
    """
    qp = characteristic_quasi_polynomial(params, model, z_e_poly, z_h)
    n_rhp, m = count_rhp_roots(qp)
    try:
        roots = rightmost_roots(qp, n_rightmost, at_least=n_rhp)
    except ArithmeticError:  # counts and located roots disagree: report, do not guess
        return TerminatedLoop(label, model, n_rhp, m, [], [], located=False)
    rhp = [z for z in roots if z.real > 0]
    return TerminatedLoop(label, model, n_rhp, m, rhp, roots)


def _held_profile_value(scene: Scene) -> float:
    """The operator's held value: what the profile settles to (its mean if periodic)."""
    h = scene.human
    if h.profile in ("constant", "step", "ramp"):
        return h.value  # a ramp's release comes after the held contact
    return h.offset  # sine, multisine, chirp: the mean; a trace: its offset is 0


def wall_operating_point(scene: Scene, model: str | None = None,
                         held: float | None = None) -> tuple[float, float, float, float, float]:
    """The wall linearised where the held push leaves the slave (a static solve).

    The plate slides along the tip's tangent at first contact, so a slave
    rotated Δ past the contact angle moves it d = ℓ sin Δ and the contact
    torque is τ = ℓ cos Δ (M d̈ + b ḋ + k d).  About Δ0 the small-signal
    wall is Z_e = ℓ² [cos²Δ0 (M s + b) + k cos 2Δ0 / s] (the k sin²Δ0 part is
    the lever's geometric softening).  Δ0 solves the statics of the loop at
    DC: F_h = h12(0) f_e, f_e = ℓ² k sin Δ0 cos Δ0, and for an impedance
    operator F_h = K_h (x_d - x_m), x_m = x_s + g f_e / K_s with g = 1 - θ_s
    (smc, eq. 28) or 1 (pd), x_s = angle + Δ0.

    Args:
      held: the operator's held value (torque, or intended angle); default
        the profile's settled value.

    Returns:
      (M_eff, b_eff, k_eff, lever, Δ0): ``z_e_poly`` for ``terminated_roots``
      with M_eff = M cos²Δ0, b_eff = b cos²Δ0, k_eff = k cos 2Δ0.

    Raises:
      SceneError: when the push exceeds what the lever can hold (2 f_e > ℓ² k).
    """
    from scipy.optimize import brentq

    model = model or scene.controller.kind
    w, c, ell = scene.wall, scene.controller, scene.plant.link_length
    h = scene.human
    held = _held_profile_value(scene) if held is None else held
    g_s = 1.0 if model == "pd" else 1.0 - c.theta_s
    g_m = 1.0 if model == "pd" else 1.0 - c.theta_m
    h12_0 = c.K_m / c.K_s * g_s / g_m  # DC of h12 (tests: test_dc_limit_worked_by_hand)
    k_j = ell**2 * w.stiffness

    def f_e(d: float) -> float:
        return k_j * math.sin(d) * math.cos(d)

    if h.kind == "force":
        fe0 = held / h12_0
        if not abs(2.0 * fe0) <= k_j:
            raise SceneError(f"human.value = {held:g}: the held push f_e = {fe0:g} N·m is "
                             f"more than the wall's lever can hold (ℓ²k/2 = {k_j / 2:g} N·m)")
        d0 = 0.5 * math.asin(2.0 * fe0 / k_j) if k_j > 0 else 0.0
    else:
        def balance(d: float) -> float:
            x_m = w.angle + d + g_s * f_e(d) / c.K_s
            return h.K_h * (held - x_m) - h12_0 * f_e(d)

        if balance(0.0) <= 0.0:
            d0 = 0.0  # the intent does not reach the wall
        else:
            d0 = brentq(balance, 0.0, math.pi / 4)
    c2 = math.cos(d0) ** 2
    return (w.mass * c2, w.damping * c2, w.stiffness * math.cos(2.0 * d0), ell, d0)


def scene_terminated_loops(scene: Scene, model: str | None = None) -> dict[str, TerminatedLoop]:
    """``terminated_roots`` with the scene's operator, in contact with its wall
    (if enabled; linearised at the held push, ``wall_operating_point``) and
    free.  A ``force`` operator is a torque source (Z_h = 0); an
    ``impedance`` one is Z_h = B_h + K_h/s."""
    model = model or scene.controller.kind
    params = params_from_scene(scene)
    h = scene.human
    z_h = (h.K_h, h.B_h) if h.kind == "impedance" else None
    out = {}
    if scene.wall.enabled:
        *z_e, d0 = wall_operating_point(scene, model)
        out["contact"] = terminated_roots(
            params, model, tuple(z_e), z_h,
            label=f"in contact (held {d0:.3g} rad into the wall)")
    out["free"] = terminated_roots(params, model, None, z_h, label="free motion")
    return out
