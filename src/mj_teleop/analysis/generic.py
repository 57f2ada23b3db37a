"""Section 4 for any model that has rows: its characteristic quasi-polynomials, numerically.

The closed form (``twoport.rational_hybrid``) exists for ``smc``, ``pd`` and
``smc_boundary`` only.  Every other model (``four_channel``, ``wave``, a user's
architecture's ``linear_models``) is its rows of the closed-loop equations
(``controllers.linear``), M(s) x = R(s) [V_m; F_e].  Its hybrid matrix (29)
is M⁻¹R, so by Cramer's rule

    h11 = det M_{F_h←R_0} / det M,    h22 = -det M_{V_s←R_1} / det M,

and the loop closed by an operator F_h = F_h* - Z_h V_m and a wall
F_e = Z_e V_s (section 4's terminations) has the characteristic function
det A(s), A the rows with V_m and F_e as two more unknowns and those two
equations as two more rows.  Each is a quasi-polynomial (``roots.QuasiPolynomial``)
once every row i is multiplied by the polynomial d_i(s) that clears its
entries' poles (s from C = B + K/s, s + L from the observers (34)-(35), and
whatever a model declares: ``rows.poles(params)``, e.g. ``wave``'s filter):

* the delay symbols: the rows are evaluated with e^{-sT1}, e^{-sT2} replaced
  by z1, z2 (``TwoPortParams.delay_terms``); each row is affine in each, so the
  determinant is a polynomial in (z1, z2) of degree at most the number of rows
  containing the symbol; its coefficients come from z1, z2 at roots of unity (a
  discrete Fourier transform), the coefficient of z1^a z2^b being the term of
  delay a T1 + b T2 (equal delays merged);
* the polynomials in s: each coefficient sampled on circles |s| = ρ from 1e-6
  to 1e7 rad/s (another DFT per circle); a coefficient of s^k is taken from the
  circle where its term is largest against the others (coefficients span many
  decades: L = 1000, K = 400, m = 0.01), and is exactly zero when it is below
  ``ZERO_TOL`` of the largest term on every circle;
* the check: the quasi-polynomial is evaluated against the determinant with
  the true exponentials at points of the right half-plane and just left of the
  axis, and must agree to ``CHECK_TOL`` of the size of its terms; otherwise
  ``ArithmeticError`` (the analysis then says "undetermined", never a verdict
  from a bad fit).

The poles of h11, h22 in the closed right half-plane are the zeros of det M
there that the numerators do not cancel; they are counted by the argument
principle and located by Newton's method (``roots``).  A quasi-polynomial of
neutral type (a delayed term of full degree, as for ``wave`` without its
filter: the waves' reflection tends to -1 at high frequency, so chains of
roots approach the imaginary axis) cannot be counted that way: ArithmeticError.

The factors d_i add roots only at the cleared poles (the origin, -L, a
filter's -ω_c) and the powers of s common to every term are dropped, as the
closed form drops its cleared factors (``terminated``).

Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

from mj_teleop.analysis.models import linear_model
from mj_teleop.analysis.roots import (
    QuasiPolynomial,
    _strip_s,
    count_rhp_roots,
    rightmost_roots,
)
from mj_teleop.analysis.twoport import Pole, TwoPortParams

__all__ = ["dc_gains", "generic_characteristic_quasi_polynomial", "generic_hybrid_poles",
           "MAX_POINTS", "retarded_or_raise"]

#: The circles |s| = ρ (rad/s) the polynomials are sampled on.
RADII = np.logspace(-6.0, 7.0, 14)
#: A coefficient below this fraction of the largest term on every circle is zero.
ZERO_TOL = 1e-11
#: The fitted quasi-polynomial must reproduce det at random s to this fraction of
#: the size of its terms (``QuasiPolynomial.magnitude``).
CHECK_TOL = 1e-8
#: The largest number of samples per circle (the degree in s must be below half of it).
MAX_POINTS = 512

#: (s (N,), params) -> a matrix (N, n, m) of rows (the entries may have poles).
MatrixFunction = Callable[[np.ndarray, TwoPortParams], np.ndarray]


# ---------------------------------------------------------------------------
# Row denominators
# ---------------------------------------------------------------------------


def _candidate_poles(params: TwoPortParams, rows: Any) -> list[complex]:
    """Where a row's entries may have poles: C = B + K/s at 0, the observers'
    G = L/(s + L) at -L_h, -L_e (``controllers.linear.common_terms``), and
    whatever the rows function declares (``rows.poles(params)``)."""
    out: list[complex] = []
    declared = getattr(rows, "poles", None)
    extra = list(declared(params)) if declared is not None else []
    for p in [0.0, -params.L_h, -params.L_e, *extra]:
        p = complex(p)
        if all(abs(p - q) > 1e-9 * max(1.0, abs(p)) for q in out):
            out.append(p)
    return out


_Z_PROBE = (np.exp(0.7j), np.exp(-1.9j))  # delay symbols while probing (any |z| = 1)


def _row_denominators(matrix: MatrixFunction, params: TwoPortParams,
                      candidates: Sequence[complex]) -> list[Polynomial]:
    """d_i(s) = Π (s - p)^k: each candidate's order k as a pole of row i, from how a
    random combination of the row's entries grows at p + ε (by 10^k when ε → ε/10)."""
    rng = np.random.default_rng(0)
    p = params.replace(delay_terms=_Z_PROBE)
    orders: dict[complex, np.ndarray] = {}
    n = None
    for c in candidates:
        eps = 1e-4 * max(1.0, abs(c))
        ang = np.exp(1j * np.array([0.3, 2.1, -1.2]))
        s = np.concatenate([c + eps * ang, c + 0.1 * eps * ang])
        A = matrix(s, p)
        if n is None:
            n = A.shape[1]
            alpha = rng.standard_normal(A.shape[2]) + 1j * rng.standard_normal(A.shape[2])
        f = np.abs(A @ alpha)  # (2·3, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.log10(f[3:] / f[:3]).mean(axis=0)
        orders[c] = np.clip(np.round(np.nan_to_num(ratio, nan=0.0, posinf=0.0)), 0, 8)
    dens = []
    for i in range(n or 0):
        roots = [c for c in candidates for _ in range(int(orders[c][i]))]
        d = Polynomial.fromroots(roots) if roots else Polynomial([1.0])
        dens.append(Polynomial(d.coef.real))
    return dens


def _symbol_degrees(matrix: MatrixFunction, params: TwoPortParams) -> tuple[int, int]:
    """How many rows contain e^{-sT1}, e^{-sT2}: the determinant's degree bound in each."""
    s = np.array([0.37 + 1.3j, 2.9 - 0.4j, 41.0 + 7.0j])
    base = matrix(s, params.replace(delay_terms=_Z_PROBE))
    out = []
    for k in range(2):
        z = list(_Z_PROBE)
        z[k] = z[k] * np.exp(1.1j)
        other = matrix(s, params.replace(delay_terms=tuple(z)))
        diff = np.abs(other - base).max(axis=(0, 2))
        size = np.abs(base).max(axis=(0, 2)) + np.abs(other).max(axis=(0, 2))
        out.append(int(np.sum(diff > 1e-14 * size)))
    return out[0], out[1]


# ---------------------------------------------------------------------------
# The fit of a determinant as a quasi-polynomial
# ---------------------------------------------------------------------------


def fit_quasi_polynomial(value: Callable[[np.ndarray, Any, Any], tuple[np.ndarray, np.ndarray]],
                         degrees: tuple[int, int], T1: float, T2: float,
                         what: str = "det") -> QuasiPolynomial:
    """D(s) = Σ P_ab(s) e^{-s(a T1 + b T2)} from samples of D(s; z1, z2) (module docstring).

    Args:
      value: (s (N,), z1, z2) -> (sign, log|D|), the function at s with the delay
        symbols z1, z2 (scalars, or arrays like s), as ``numpy.linalg.slogdet`` gives.
      degrees: the degree bounds in z1, z2.
      T1, T2: the delays (s) the symbols stand for.
      what: named in errors.

    Raises:
      ArithmeticError: the degree in s exceeds what ``MAX_POINTS`` resolves, or the
        fit does not reproduce the function (``CHECK_TOL``).
    """
    # Long: one algorithm (sample on circles, solve, check the fit) whose steps share every array.
    q1, q2 = degrees[0] + 1, degrees[1] + 1
    n_r = RADII.size
    P = 64
    while True:
        u = np.exp(2j * np.pi * np.arange(P) / P)
        s = (RADII[:, None] * u[None, :]).ravel()
        sign = np.empty((q1, q2, n_r, P), dtype=complex)
        logv = np.empty((q1, q2, n_r, P))
        for a in range(q1):
            for b in range(q2):
                sg, lg = value(s, np.exp(2j * np.pi * a / q1), np.exp(2j * np.pi * b / q2))
                sign[a, b], logv[a, b] = sg.reshape(n_r, P), lg.reshape(n_r, P)
        finite = np.where(np.isfinite(logv), logv, -np.inf)
        log_scale = finite.max(axis=(0, 1, 3))  # per circle
        if not np.all(np.isfinite(log_scale)):
            raise ArithmeticError(f"{what}: zero or not finite on a whole circle |s| = ρ")
        V = sign * np.exp(finite - log_scale[None, None, :, None])
        C = np.fft.fft(np.fft.fft(np.fft.fft(V, axis=0), axis=1), axis=3) / (q1 * q2 * P)
        mag = np.abs(C)
        rel = mag / mag.max(axis=(0, 1, 3))[None, None, :, None]
        if rel[..., P // 2:].max() <= ZERO_TOL:
            break
        if 2 * P > MAX_POINTS:
            raise ArithmeticError(f"{what}: not a polynomial in s of degree <= "
                                  f"{MAX_POINTS // 2 - 1} once the rows' poles at 0, -L_h, "
                                  "-L_e and those they declare (rows.poles) are cleared")
        P *= 2
    half = P // 2
    best = rel[..., :half].argmax(axis=2)  # (q1, q2, half): the circle for each coefficient
    k = np.arange(half)
    r_best = RADII[best]
    c_best = np.take_along_axis(C[..., :half], best[:, :, None, :], axis=2)[:, :, 0, :]
    s_best = np.take_along_axis(np.broadcast_to(log_scale[None, None, :, None],
                                                (q1, q2, n_r, half)),
                                best[:, :, None, :], axis=2)[:, :, 0, :]
    keep = np.take_along_axis(rel[..., :half], best[:, :, None, :], axis=2)[:, :, 0, :]
    with np.errstate(over="ignore", under="ignore"):
        coef = np.where(keep > ZERO_TOL,
                        (c_best * np.exp(s_best - k * np.log(r_best))).real, 0.0)
    # Group the terms by delay a T1 + b T2 (equal delays merged).
    groups: list[tuple[float, np.ndarray]] = []
    for a in range(q1):
        for b in range(q2):
            tau = a * T1 + b * T2
            for i, (t, c) in enumerate(groups):
                if abs(t - tau) <= 1e-12 * max(1.0, tau):
                    groups[i] = (t, c + coef[a, b])
                    break
            else:
                groups.append((tau, coef[a, b].copy()))
    groups.sort(key=lambda g: g[0])
    if groups[0][0] != 0.0 and abs(groups[0][0]) > 1e-15:
        raise ArithmeticError(f"{what}: no delay-free term")
    polys, delays = [], []
    for i, (t, c) in enumerate(groups):
        if i and not np.any(c):
            continue
        polys.append(Polynomial(c).trim())
        delays.append(float(t) if i else 0.0)
    if not np.any(polys[0].coef):
        raise ArithmeticError(f"{what}: its delay-free term is zero")
    qp = QuasiPolynomial(tuple(polys), tuple(delays))
    _check(qp, value, T1, T2, what)
    return qp


def _check(qp: QuasiPolynomial, value, T1: float, T2: float, what: str) -> None:
    """Compare the fit with the function itself, true exponentials, at fixed random s."""
    rng = np.random.default_rng(20261213)
    tau = max(max(qp.delays), T1, T2, 1e-12)
    r = 10.0 ** rng.uniform(-3.0, 6.0, 48)
    th = rng.uniform(-0.5 * math.pi, 0.5 * math.pi, 48)
    s = np.concatenate([r * np.exp(1j * th),
                        -rng.uniform(0.0, 1.0 / tau, 16) + 1j * 10.0 ** rng.uniform(-2, 4, 16)])
    sign, logv = value(s, np.exp(-s * T1), np.exp(-s * T2))
    direct = sign * np.exp(logv)
    fit = qp(s)
    err = np.abs(fit - direct) / qp.magnitude(s)
    if not np.all(err <= CHECK_TOL):
        i = int(np.nanargmax(np.where(np.isfinite(err), err, np.inf)))
        raise ArithmeticError(f"{what}: the fitted quasi-polynomial does not reproduce it "
                              f"(relative error {err[i]:.2g} at s = {s[i]:.4g}); its rows may "
                              "have poles other than 0, -L_h, -L_e that they do not declare "
                              "(rows.poles), or delay terms not from common_terms")


def _det_function(matrix: MatrixFunction, params: TwoPortParams, dens: Sequence[Polynomial],
                  column: int | None = None, rhs: int | None = None, sign: float = 1.0):
    """(s, z1, z2) -> slogdet of the row-cleared matrix (optionally with column
    ``column`` replaced by column ``rhs`` of the extra right-hand sides)."""
    def value(s, z1, z2):
        A = matrix(s, params.replace(delay_terms=(z1, z2)))
        d = np.stack([den(s) for den in dens], axis=1)[:, :, None]
        A = A * d
        n = A.shape[1]
        B = A[:, :, :n].copy()
        if column is not None:
            B[:, :, column] = A[:, :, n + rhs]
        A = B
        sg, lg = np.linalg.slogdet(A)
        return sign * sg, lg
    return value


def _quasi_polynomial(matrix: MatrixFunction, params: TwoPortParams, rows: Any,
                      what: str, column: int | None = None, rhs: int | None = None,
                      sign: float = 1.0) -> QuasiPolynomial:
    dens = _row_denominators(matrix, params, _candidate_poles(params, rows))
    value = _det_function(matrix, params, dens, column, rhs, sign)
    return fit_quasi_polynomial(value, _symbol_degrees(matrix, params), params.T1, params.T2,
                                what)


# ---------------------------------------------------------------------------
# The terminated loop (section 4: the two-port closed by Z_h and Z_e)
# ---------------------------------------------------------------------------


def terminated_matrix(rows: Any, z_e_poly: tuple[float, float, float, float] | None,
                      z_h: tuple[float, float] | None) -> MatrixFunction:
    """The rows with V_m, F_e as unknowns and the terminations as two more rows:
    F_h + Z_h V_m = F_h* (Z_h = B_h + K_h/s; 0 for a torque source) and
    F_e - Z_e V_s = 0 (Z_e = ℓ²(M s + b + k/s); F_e = 0 in free motion)."""
    def matrix(s: np.ndarray, p: TwoPortParams) -> np.ndarray:
        M, R, i_fh, i_vs = rows(s, p)
        N, n = M.shape[0], M.shape[1]
        A = np.zeros((N, n + 2, n + 2), dtype=complex)
        A[:, :n, :n] = M
        A[:, :n, n] = -R[:, :, 0]
        A[:, :n, n + 1] = -R[:, :, 1]
        A[:, n, i_fh] = 1.0
        if z_h is not None:
            A[:, n, n] = z_h[1] + z_h[0] / s
        A[:, n + 1, n + 1] = 1.0
        if z_e_poly is not None:
            mass, damping, stiffness, lever = z_e_poly
            A[:, n + 1, i_vs] = -lever**2 * (mass * s + damping + stiffness / s)
        return A
    return matrix


def generic_characteristic_quasi_polynomial(
        params: TwoPortParams, model: str,
        z_e_poly: tuple[float, float, float, float] | None = None,
        z_h: tuple[float, float] | None = None) -> QuasiPolynomial:
    """det of the terminated rows (``terminated_matrix``), row-cleared, as a
    quasi-polynomial, with the powers of s common to every term removed (the
    same loop as ``terminated.characteristic_quasi_polynomial``; for a closed-form
    model the same roots, plus roots at the cleared poles -L, -κ, ...).

    Raises:
      ArithmeticError: the fit fails its check (module docstring).
    """
    rows = linear_model(model)
    qp = _quasi_polynomial(terminated_matrix(rows, z_e_poly, z_h), params, rows,
                           f"model {model!r}, terminated loop")
    return _strip_s(qp)[0]


# ---------------------------------------------------------------------------
# Poles of h11, h22 (Llewellyn's first condition)
# ---------------------------------------------------------------------------


def _taylor(qp: QuasiPolynomial, r: complex, n: int, norm: float) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """The first n Taylor coefficients of D about r, times e^{-norm}, and their
    rounding scale (the same sums of absolute values)."""
    out = np.zeros(n, dtype=complex)
    scale = np.zeros(n)
    x = Polynomial([r, 1.0])
    xa = Polynomial([abs(r), 1.0])
    fact = np.array([math.factorial(j) for j in range(n)], dtype=float)
    for p, t in zip(qp.polys, qp.delays, strict=True):
        pc = Polynomial(p.coef.astype(complex))(x).coef
        pa = Polynomial(np.abs(p.coef))(xa).coef
        a = np.zeros(n, dtype=complex)
        b = np.zeros(n)
        a[: min(n, pc.size)] = pc[:n]
        b[: min(n, pa.size)] = pa[:n]
        e = np.exp(-r * t - norm) * (-t) ** np.arange(n) / fact
        out += np.convolve(a, e)[:n]
        scale += np.convolve(b, np.abs(e))[:n]
    return out, scale


def _order(coef: np.ndarray, scale: np.ndarray, tol: float) -> int:
    k = 0
    while k < coef.size and abs(coef[k]) <= tol * max(scale[k], 1e-300):
        k += 1
    return k


def _pole_at(name: str, num: QuasiPolynomial, den: QuasiPolynomial, r: complex,
             k_den: int) -> Pole | None:
    """The pole of num/den at r (den has a zero of order k_den there), or None if
    the numerator cancels it."""
    norm = max(0.0, *[(-r * t).real for t in num.delays + den.delays])
    n = k_den + 1
    a, sa = _taylor(num, r, n, norm)
    d, _ = _taylor(den, r, n, norm)
    z = _order(a, sa, 1e-7)
    order = k_den - z
    if order <= 0:
        return None
    residue = complex(a[z] / d[k_den]) if order == 1 else None
    return Pole(name, complex(r), order, residue)


def internal_quasi_polynomials(params: TwoPortParams, model: str
                               ) -> tuple[QuasiPolynomial, QuasiPolynomial, QuasiPolynomial]:
    """(det M, det M_{F_h←R_0}, -det M_{V_s←R_1}), row-cleared: h11 and h22 are the
    second and third over the first (Cramer's rule on the rows; module docstring)."""
    rows = linear_model(model)
    s0 = np.array([1.0 + 1.0j])
    _, _, i_fh, i_vs = rows(s0, params)

    def matrix(s, p):
        M, R, _, _ = rows(s, p)
        return np.concatenate([M, R], axis=2)

    return (_quasi_polynomial(matrix, params, rows, f"model {model!r}, det of its rows"),
            _quasi_polynomial(matrix, params, rows, f"model {model!r}, h11's numerator",
                              column=i_fh, rhs=0),
            _quasi_polynomial(matrix, params, rows, f"model {model!r}, h22's numerator",
                              column=i_vs, rhs=1, sign=-1.0))


def retarded_or_raise(qp: QuasiPolynomial, what: str) -> None:
    """ArithmeticError for a neutral-type quasi-polynomial (the counts need a retarded one)."""
    n = qp.polys[0].degree()
    for p in qp.polys[1:]:
        if p.degree() >= n:
            x = _neutral_abscissa(qp)
            x = 0.0 if abs(x) < 1e-9 else x
            raise ArithmeticError(
                f"{what} is of neutral type (a delayed term of degree {p.degree()} >= {n}: "
                f"chains of roots approach the vertical line Re s = {x:.3g}), so its roots "
                "right of the axis cannot be counted")


def _neutral_abscissa(qp: QuasiPolynomial) -> float:
    """Re s of the neutral chains for D = P_0 + P_1 e^{-sτ} (one delayed term of full
    degree): ln|a_1/a_0|/τ, a the leading coefficients; NaN for several delays."""
    n = qp.polys[0].degree()
    full = [(p, t) for p, t in zip(qp.polys[1:], qp.delays[1:], strict=True)
            if p.degree() >= n]
    if len(full) != 1 or full[0][0].degree() > n:
        return math.nan
    p, t = full[0]
    return math.log(abs(p.coef[n] / qp.polys[0].coef[n])) / t


def generic_hybrid_poles(params: TwoPortParams, model: str) -> list[Pole]:
    """The poles of h11 and h22 in the closed right half-plane, from the rows (module
    docstring): the zeros of det M there (argument principle, Newton) that the
    numerators do not cancel, each with its order and (if simple) residue.  The
    left half-plane's poles, infinitely many with a delay, are not listed.

    Raises:
      ArithmeticError: undetermined (a fit fails its check, det M is of neutral
        type, a zero lies on the imaginary axis away from the origin, or the count
        and the located zeros disagree).
    """
    D, N11, N22 = internal_quasi_polynomials(params, model)
    what = f"model {model!r}: det of its rows"
    retarded_or_raise(D, what)
    n_rhp, m = count_rhp_roots(D)
    zeros: list[tuple[complex, int]] = [(0j, m)] if m else []
    if n_rhp:
        if len(D.polys) == 1:  # no delay left (e.g. pd's det): the polynomial's own roots
            found = [complex(z) for z in D.polys[0].roots() if z.imag >= 0]
        else:
            found = rightmost_roots(D, n_levels=1, at_least=n_rhp)
        rhp = [z for z in found if z.real > 0]
        for z in rhp:
            zeros.append((z, 1))
            if abs(z.imag) > 1e-9 * abs(z):
                zeros.append((z.conjugate(), 1))
        if len(zeros) - (1 if m else 0) != n_rhp:
            raise ArithmeticError(f"{what}: {n_rhp} zeros right of the axis, "
                                  f"{len(zeros) - (1 if m else 0)} located")
    poles = []
    for name, num in (("h11", N11), ("h22", N22)):
        for r, k in zeros:
            pole = _pole_at(name, num, D, r, k)
            if pole is not None:
                poles.append(pole)
    return poles


# ---------------------------------------------------------------------------
# DC gains (the wall's operating point)
# ---------------------------------------------------------------------------


def dc_gains(params: TwoPortParams, model: str, position: bool = True,
             eps: float = 1e-8) -> tuple[float, float, float]:
    """(h12(0), h21(0), lim h22(s)/s) from the rows, at s = eps (rad/s).

    At rest V_m = 0 gives F_h = h12(0) F_e; positions X = V/s give
    x_s = -h21(0) x_m - [h22/s](0) f_e (for ``smc``: x_m - x_s = (1 - θ_s) f_e/K_s).

    Raises:
      ArithmeticError: h12(0) is not finite, or (``position``: the positions are
        wanted, for an impedance operator) h21(0) = 0 or [h22/s](0) is not finite:
        no static position, so the operating point is not determined.
    """
    from mj_teleop.analysis.twoport import hybrid_matrix

    h = hybrid_matrix(np.array([eps + 0j]), params, model)[0]
    h12, h21, k22 = h[0, 1].real, h[1, 0].real, h[1, 1].real / eps
    if not math.isfinite(h12) or position and not (
            math.isfinite(h21) and math.isfinite(k22) and abs(h21) > 1e-6):
        raise ArithmeticError(f"model {model!r}: no finite static gain (h12(0) = {h12:.4g}, "
                              f"h21(0) = {h21:.4g}, h22/s at 0 = {k22:.4g}), so the held "
                              "contact's operating point is not determined")
    return h12, h21, k22
