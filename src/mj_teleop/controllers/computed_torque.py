"""Computed torque for arms with many joints (issue 19, ``arms.computed_torque``): each
joint the paper's eq. (1) with its nominal inertia, the arm's full inertia undone.

With only the bias torques h(q, q̇) compensated, joint i of an arm obeys
M(q) q̈ + D q̇ = τ - h + τ_ext: the off-diagonal inertia couples the joints' loops.
The motors instead apply

    τ = P (u - Ĉ q̇) + Ĉ q̇ + h,   P = M(q) M̂⁻¹,

with M̂ = diag(m̂_i), Ĉ = diag(ĉ_i) the nominal inertia and damping the laws use and
u = K (x_ref - q) + B (v_ref - q̇) + τ_ff the law's torque (its impedance command).
With the joints' damping D = Ĉ that is

    M̂ q̈ + Ĉ q̇ = u + M̂ M⁻¹ τ_ext,

eq. (1) (eq. (2) on the slave) joint by joint with m̂_i, ĉ_i in free motion: the loops
decouple; an outside torque still reaches the other joints through M̂ M⁻¹.

How MuJoCo integrates it (``implicitfast``): an actuator's bias is affine in its own
joint only, so only the diagonal of the velocity feedback can be implicit.  With
P = P_d + P_o (diagonal, off-diagonal) and W = B + Ĉ, τ - h = P (c - K q) - P W q̇ + Ĉ q̇
(c = K x_ref + B v_ref + τ_ff) splits into

* each motor's affine bias (evaluated within the step, its velocity term implicitly):
  -P_ii K_i q_i - (P_ii W_i - ĉ_i) q̇_i;
* its ctrl (held over the tick, explicit): (P c)_i - (P_o (K q + W q̇))_i + h_i, at the
  tick's q, q̇ and P(q).

So the torque applied over a step is ctrl - P_d K q - (P_d W - Ĉ) q̇', q̇' the step's
new velocity, and the joint's whole velocity term is implicit only for P_o = 0 (a
diagonal M).  ``analysis.jointed._arms`` models exactly that split.

The products P c and P (K q + W q̇) sum left to right (``sums.matvec``), as the compiled
tick (``compiled_tick.tick_command``) does, bit for bit; BLAS's order would differ in the
last bits from one machine to the next.

Pure numpy.
"""

from __future__ import annotations

import numpy as np

from mj_teleop.sums import matvec

__all__ = ["inertia_ratio", "motor_command"]


def inertia_ratio(M: np.ndarray, m_nom: np.ndarray) -> np.ndarray:
    """P = M M̂⁻¹ (n, n): the arm's inertia over the diagonal nominal one, column by
    column (M̂ = diag(``m_nom``))."""
    return M / np.asarray(m_nom, dtype=float)[None, :]


def motor_command(M: np.ndarray, m_nom: np.ndarray, c_nom: np.ndarray, K: np.ndarray,
                  B: np.ndarray, c: np.ndarray, q: np.ndarray, v: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The computed-torque motor command of one arm (module docstring): ``(ctrl, K_b,
    B_b)``, the ctrl to hold over the tick (without h) and the impedance to put in the
    motors' biases (``ArmPlant.set_impedance``: bias -K_b q - B_b q̇).

    ``M`` (n, n): the arm's inertia at the tick's q; ``m_nom``, ``c_nom``: the nominal
    m̂_i, ĉ_i; ``K``, ``B``: the law's impedance (n,); ``c`` = K x_ref + B v_ref + τ_ff,
    the law's ctrl; ``q``, ``v``: the joints now.
    """
    P = inertia_ratio(M, m_nom)
    p = np.diag(P).copy()
    W = B + c_nom
    explicit = K * q + W * v
    ctrl = matvec(P, c) - (matvec(P, explicit) - p * explicit)  # P c - P_o (K q + W q̇)
    return ctrl, p * K, p * W - c_nom
