"""The Laplace-domain vocabulary every architecture's linear model is written in (section 4).

An architecture's linear model is its rows of the closed-loop equations: at
every s, one unknown per signal (F_h, V_s and the architecture's internal
signals), inputs (V_m, F_e).  A rows function

    rows(s, params) -> (M, R, i_fh, i_vs)

takes the flat complex frequencies s (N,) and the ``analysis.TwoPortParams``
and returns the batch M (N, n, n) of left-hand sides, R (N, n, 2) the
right-hand sides for the unit inputs (V_m = 1, F_e = 0) and (V_m = 0,
F_e = 1), and the indices of F_h and V_s among the unknowns; the hybrid
matrix (29) follows (``analysis.hybrid_matrix``).  It lives beside the
architecture's time-domain law (``controllers/<kind>.py``) and is declared in
its ``ControllerSpec.linear_models``.

The terms (``common_terms``): C = B + K/s each side's PD part; Z = m s + c the
true arm, eqs. (1)-(2); Ẑ = m̂ s + ĉ the nominal arm the controllers and
observers believe; G = L/(s + L) the observers' low-pass, eqs. (34)-(35);
e^{-sT} the channel.  Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mj_teleop.analysis.twoport import TwoPortParams

__all__ = ["common_terms", "empty_rows", "master_arm_row", "master_observer_row", "Rows",
           "RowsFunction", "slave_arm_row", "slave_observer_row"]

#: What a model's rows function returns: (M, R, index of F_h, index of V_s).
Rows = tuple[np.ndarray, np.ndarray, int, int]
#: A linear model: the rows of its closed-loop equations at each frequency, for the
#: two-port's parameters (``ControllerSpec.linear_models``' values, ``LINEAR_MODELS``).
RowsFunction = Callable[[np.ndarray, "TwoPortParams"], Rows]


def common_terms(s: np.ndarray, p: TwoPortParams) -> dict[str, np.ndarray]:
    """The transfer functions every model's rows use, at the frequencies s."""
    symbols = getattr(p, "delay_terms", None)
    if symbols is None:
        e1, e2 = np.exp(-s * p.T1), np.exp(-s * p.T2)              # channel, section 2.2
    else:  # the generic analysis reads the rows as polynomials in e1, e2
        e1, e2 = (np.broadcast_to(np.asarray(z, dtype=complex), s.shape) for z in symbols)
    return {
        "Cm": p.B_m + p.K_m / s, "Cs": p.B_s + p.K_s / s,          # PD parts of (14), (26)
        "Zm": p.m_m * s + p.c_m, "Zs": p.m_s * s + p.c_s,          # true arms (1), (2)
        "Zhm": p.mh_m * s + p.ch_m, "Zhs": p.mh_s * s + p.ch_s,    # nominal arms
        "Gh": p.L_h / (s + p.L_h), "Ge": p.L_e / (s + p.L_e),      # observers (34), (35)
        "e1": e1, "e2": e2,
    }


def empty_rows(n: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """Zeroed M (N, n, n) and R (N, n, 2) for n unknowns at N frequencies."""
    return np.zeros((N, n, n), dtype=complex), np.zeros((N, n, 2), dtype=complex)


# The rows every architecture shares: the true arms and the force observers.
# ``i`` is the row, the other arguments the unknowns' indices.


def master_arm_row(M, R, c, i: int, FH: int, UM: int) -> None:
    """Eq. (1): Z_m V_m = U_m + F_h."""
    M[:, i, UM] = 1.0
    M[:, i, FH] = 1.0
    R[:, i, 0] = c["Zm"]


def slave_arm_row(M, R, c, i: int, VS: int, US: int) -> None:
    """Eq. (2): Z_s V_s = U_s - F_e."""
    M[:, i, VS] = c["Zs"]
    M[:, i, US] = -1.0
    R[:, i, 1] = -1.0


def master_observer_row(M, R, c, i: int, FHH: int, UM: int) -> None:
    """Eqs. (4), (34): F̂_h = G_h (Ẑ_m V_m - U_m), the observer on the nominal arm."""
    M[:, i, FHH] = 1.0
    M[:, i, UM] = c["Gh"]
    R[:, i, 0] = c["Gh"] * c["Zhm"]


def slave_observer_row(M, R, c, i: int, FEH: int, US: int, VS: int) -> None:
    """Eq. (35): F̂_e = G_e (U_s - Ẑ_s V_s)."""
    M[:, i, FEH] = 1.0
    M[:, i, US] = -c["Ge"]
    M[:, i, VS] = c["Ge"] * c["Zhs"]
