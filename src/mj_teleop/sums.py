"""Sums of products in one fixed order, for the loop of arms with many joints.

A matrix-vector product through numpy's ``@`` is BLAS's: its order of summation and
its use of fused multiply-adds depend on the BLAS build and the CPU it selects its
kernel for, so the same run can differ in the last bits from one machine to the next
(on this one, ``M @ a`` for a 7 x 7 inertia differs from the plain left-to-right sum
in 1991 cases of 2000).  These sum left to right, each product rounded, then each
partial sum: what a plain loop does, and what the compiled tick
(``simulate_kernels``) does, bit for bit.  ``np.cumsum`` (``add.accumulate``) is that
sum by definition: each partial sum is the one before plus the next term.

Pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["dot", "matvec", "weighted_rows"]


def matvec(M: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``M @ a`` (M (n, m), a (m,)): row i is ``((M[i,0] a[0] + M[i,1] a[1]) + ...)``."""
    return np.cumsum(M * a, axis=1)[:, -1]


def weighted_rows(A: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``A.T @ w`` (A (r, n), w (r,)): ``((A[0] w[0] + A[1] w[1]) + ...)``, row by row."""
    return np.cumsum(A * w[:, None], axis=0)[-1]


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a @ b`` of two vectors, left to right."""
    return float(np.cumsum(a * b)[-1])
