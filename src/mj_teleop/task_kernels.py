"""The task-space layer's arithmetic (issue 32), compiled: one home for both ticks.

``controllers.task.TaskSide`` (the plain tick, and ``serve``'s sides) and
``compiled_tick`` (the fast path) call these same functions, so the two ticks give the
same numbers bit for bit whatever BLAS or LAPACK numpy is built with: every product is
rounded one by one and every sum runs left to right (``mj_teleop.sums``' order), no
fused multiply-add (numba does not contract without ``fastmath``).

* ``cho_solve``: A⁻¹ B for a symmetric positive definite A (Cholesky, A = L Lᵀ), the
  one solver of the layer (J Jᵀ + λ² I, the arm's inertia M, J M⁻¹ Jᵀ + λ² I); a pivot
  that is not positive (an exactly singular A: λ = 0 at a singular pose) gives NaN,
  which the loop's bounds stop and report, never a blow-up;
* ``least_singular``: J's least singular value, √ of the least eigenvalue of J Jᵀ
  (cyclic Jacobi rotations on the d × d matrix, d ≤ 3 axes);
* ``tool_read``: a side's tool along the axes (p, J, ṗ = J v), the damped pseudo-
  inverse of its wrench rows J_w⁺ = J_wᵀ (J_w J_wᵀ + λ² I)⁻¹ and the estimate at the
  tool F̂ = (J_w⁺ᵀ τ̂) along the axes (``controllers.task``'s docstring);
* ``tool_torque``: the joints' torque of a force at the tool, Jᵀ F, the orientation
  hold's moment J_rotᵀ (K_o e_o - B_o ω) and the posture in the dynamically consistent
  null space, τ₀ - J_nᵀ (J_n M⁻¹ J_nᵀ + λ² I)⁻¹ J_n M⁻¹ τ₀.

Pure arithmetic on arrays: no MuJoCo, no I/O; numba caches the compiled code beside
this file (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["cho_solve", "gram", "least_singular", "matvec", "tool_read", "tool_torque"]


@njit(cache=True)
def cho_solve(A, B, out):
    """``out`` = A⁻¹ B (A (r, r) symmetric positive definite, read; B (r, c)): the
    Cholesky factor L of A (its lower triangle), then L y = b and Lᵀ x = y for each
    column.  A pivot that is not positive makes every entry NaN."""
    r, c = B.shape
    L = np.zeros((r, r))
    for j in range(r):
        s = A[j, j]
        for q in range(j):
            s = s - L[j, q] * L[j, q]
        if not s > 0.0:
            out[:, :] = np.nan
            return
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, r):
            s = A[i, j]
            for q in range(j):
                s = s - L[i, q] * L[j, q]
            L[i, j] = s / L[j, j]
    for col in range(c):
        for i in range(r):  # L y = b
            s = B[i, col]
            for q in range(i):
                s = s - L[i, q] * out[q, col]
            out[i, col] = s / L[i, i]
        for i in range(r - 1, -1, -1):  # Lᵀ x = y
            s = out[i, col]
            for q in range(i + 1, r):
                s = s - L[q, i] * out[q, col]
            out[i, col] = s / L[i, i]


@njit(cache=True)
def matvec(A, x, out):
    """``out`` = A x (A (r, c)), each row's sum left to right (``sums.matvec``)."""
    r, c = A.shape
    for i in range(r):
        s = A[i, 0] * x[0]
        for j in range(1, c):
            s = s + A[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def gram(J, lam):
    """J Jᵀ + λ² I (J (r, n)), each entry's sum left to right."""
    r, n = J.shape
    G = np.empty((r, r))
    for a in range(r):
        for b in range(r):
            s = J[a, 0] * J[b, 0]
            for j in range(1, n):
                s = s + J[a, j] * J[b, j]
            G[a, b] = s + lam * lam if a == b else s
    return G


@njit(cache=True)
def least_singular(J):
    """J's least singular value (J (d, n), d ≤ n): √ of the least eigenvalue of G = J Jᵀ
    by cyclic Jacobi rotations (each sweep zeroes every off-diagonal entry in turn; the
    sweeps stop when they are all zero, or after 30)."""
    d = J.shape[0]
    G = gram(J, 0.0)
    for _ in range(30):
        off = 0.0
        for p in range(d):
            for q in range(p + 1, d):
                off = off + G[p, q] * G[p, q]
        if off == 0.0:
            break
        for p in range(d):
            for q in range(p + 1, d):
                if G[p, q] == 0.0:
                    continue
                theta = (G[q, q] - G[p, p]) / (2.0 * G[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta
                                                                                 + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(d):  # G <- Gᵀ rotated: columns p, q then rows p, q
                    gp, gq = G[k, p], G[k, q]
                    G[k, p] = c * gp - s * gq
                    G[k, q] = s * gp + c * gq
                for k in range(d):
                    gp, gq = G[p, k], G[q, k]
                    G[p, k] = c * gp - s * gq
                    G[q, k] = s * gp + c * gq
                G[p, q] = 0.0
                G[q, p] = 0.0
    low = G[0, 0]
    for a in range(1, d):
        if G[a, a] < low:
            low = G[a, a]
    return math.sqrt(low) if low > 0.0 else 0.0


@njit(cache=True)
def tool_read(J6, p6, axes, rows, lam, v, f_hat, p, J, Jp, pd, F_hat):
    """One side's tool at the tick's start: ``p`` (d,) and ``J`` (d, n) the axes' entries
    of the tool point ``p6`` (3,) and of the rows of its Jacobian ``J6`` (6, n), ṗ = J v
    into ``pd``, ``Jp`` (n, r) = J_w⁺ of the wrench rows J_w = J6[rows] damped by λ
    (``lam``), and ``F_hat`` (d,) = (J_w⁺ᵀ τ̂)'s first d entries (the axes'; τ̂ =
    ``f_hat``, the joints' estimates).  Returns σ_min of J (``least_singular``)."""
    d, n, r = axes.size, J6.shape[1], rows.size
    for a in range(d):
        p[a] = p6[axes[a]]
        for j in range(n):
            J[a, j] = J6[axes[a], j]
    matvec(J, v, pd)
    Jw = np.empty((r, n))
    for a in range(r):
        for j in range(n):
            Jw[a, j] = J6[rows[a], j]
    X = np.empty((r, n))
    cho_solve(gram(Jw, lam), Jw, X)
    for j in range(n):
        for a in range(r):
            Jp[j, a] = X[a, j]
    for a in range(d):
        s = Jp[0, a] * f_hat[0]
        for j in range(1, n):
            s = s + Jp[j, a] * f_hat[j]
        F_hat[a] = s
    return least_singular(J)


@njit(cache=True)
def tool_torque(J, J6, R, R0, K_o, B_o, K_p, B_p, q0, x, v, M, lam, force, tau):
    """``tau`` (n,) = the joints' torque of ``force`` (d,, N) at the tool, J (d, n) the
    axes' rows: Jᵀ force; with ``K_o`` or ``B_o`` the orientation hold's moment about the
    tool, J_rotᵀ (K_o e_o - B_o J_rot v), J_rot = J6[3:], e_o = ½ Σ_i r_i × r0_i (r_i,
    r0_i the columns of the tool body's orientation ``R`` now and ``R0`` held, (3, 3));
    with ``K_p`` or ``B_p`` the posture τ₀ = K_p (q0 - x) - B_p v in the dynamically
    consistent null space of J (and J_rot when the orientation is held): τ₀ - J_nᵀ b,
    b = (J_n M⁻¹ J_nᵀ + λ² I)⁻¹ (J_n M⁻¹ τ₀)."""
    d, n = J.shape
    for j in range(n):
        s = J[0, j] * force[0]
        for a in range(1, d):
            s = s + J[a, j] * force[a]
        tau[j] = s
    orient = K_o != 0.0 or B_o != 0.0
    r = d + 3 if orient else d
    Jn = np.empty((r, n))
    for a in range(d):
        for j in range(n):
            Jn[a, j] = J[a, j]
    if orient:
        for a in range(3):
            for j in range(n):
                Jn[d + a, j] = J6[3 + a, j]
        _hold_orientation(J6, R, R0, K_o, B_o, v, tau)
    if not (K_p != 0.0 or B_p != 0.0):
        return
    tau0 = np.empty((n, 1))
    for j in range(n):
        tau0[j, 0] = K_p * (q0[j] - x[j]) - B_p * v[j]
    Y = np.empty((n, r))  # M⁻¹ J_nᵀ
    cho_solve(M, np.ascontiguousarray(Jn.T), Y)
    A = np.empty((r, r))
    a_vec = np.empty((r, 1))
    for a in range(r):
        for b in range(r):
            s = Jn[a, 0] * Y[0, b]
            for j in range(1, n):
                s = s + Jn[a, j] * Y[j, b]
            A[a, b] = s + lam * lam if a == b else s
        s = Y[0, a] * tau0[0, 0]
        for j in range(1, n):
            s = s + Y[j, a] * tau0[j, 0]
        a_vec[a, 0] = s
    b_vec = np.empty((r, 1))
    cho_solve(A, a_vec, b_vec)
    for j in range(n):
        s = Jn[0, j] * b_vec[0, 0]
        for a in range(1, r):
            s = s + Jn[a, j] * b_vec[a, 0]
        tau[j] = tau[j] + (tau0[j, 0] - s)


@njit(cache=True)
def _hold_orientation(J6, R, R0, K_o, B_o, v, tau):
    """``tau`` += J_rotᵀ (K_o e_o - B_o J_rot v): ``tool_torque``'s orientation hold,
    e_o = ½ Σ_i r_i × r0_i (the columns' cross products summed in turn)."""
    n = J6.shape[1]
    turn = np.zeros(3)
    for i in range(3):
        cx = R[1, i] * R0[2, i] - R[2, i] * R0[1, i]
        cy = R[2, i] * R0[0, i] - R[0, i] * R0[2, i]
        cz = R[0, i] * R0[1, i] - R[1, i] * R0[0, i]
        turn[0] = cx if i == 0 else turn[0] + cx
        turn[1] = cy if i == 0 else turn[1] + cy
        turn[2] = cz if i == 0 else turn[2] + cz
    moment = np.empty(3)
    for a in range(3):
        w = J6[3 + a, 0] * v[0]
        for j in range(1, n):
            w = w + J6[3 + a, j] * v[j]
        moment[a] = K_o * (0.5 * turn[a]) - B_o * w
    for j in range(n):
        s = J6[3, j] * moment[0]
        s = s + J6[4, j] * moment[1]
        s = s + J6[5, j] * moment[2]
        tau[j] = tau[j] + s
