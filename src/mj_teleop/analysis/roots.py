"""Roots of a retarded quasi-polynomial: the argument principle and Newton's method.

D(s) = Σ_k P_k(s) e^{-s τ_k} is the characteristic function of a linear loop
with delays (``terminated.characteristic_quasi_polynomial``).
``count_rhp_roots`` counts its roots right of a vertical line by the
argument principle; ``rightmost_roots`` brackets the spectral abscissa by
such counts and locates the roots by Newton's iteration.  Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial

__all__ = ["count_rhp_roots", "newton_root", "QuasiPolynomial", "rightmost_roots"]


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

