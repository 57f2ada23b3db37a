"""Exports of a measured or computed hybrid matrix to python-control (optional ``[export]``).

The two-port of eq. (29) as a 2x2 frequency response: inputs (V_m, F_e),
outputs (F_h, -V_s), so that ``frd[i, j] = h_{i+1, j+1}``.  Signs are the
hybrid matrix's own: F_h the operator's torque on the master, F_e the
environment's reaction on the slave (positive opposing +x), V_m, V_s the
joint velocities; the second output is the *negated* slave velocity.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mj_teleop.errors import DependencyNotInstalled

__all__ = ["hybrid_frd", "INPUTS", "OUTPUTS"]

#: Names of the two-port's signals, as the hybrid matrix (29) orders them.
INPUTS = ("V_m", "F_e")
OUTPUTS = ("F_h", "-V_s")

INSTALL_EXPORT = "pip install 'mj-teleop[export]'"


def import_control() -> Any:
    """python-control, or ``DependencyNotInstalled`` naming the extra."""
    try:
        import control
    except ImportError as exc:
        raise DependencyNotInstalled(
            f"python-control is needed to export to FrequencyResponseData: {INSTALL_EXPORT} "
            f"(or pip install 'control>=0.10'); the import failed: {exc}") from None
    return control


def hybrid_frd(h: np.ndarray, w: np.ndarray, name: str | None = None) -> Any:
    """``control.FrequencyResponseData`` of h (N, 2, 2) at ω = w (N,) rad/s.

    ``frd.frdata[i, j, k] = h[k, i, j]`` exactly (``fresp`` before python-control
    0.10.2); inputs ``INPUTS``, outputs
    ``OUTPUTS`` (the sign convention of the module docstring).
    """
    control = import_control()
    fresp = np.ascontiguousarray(np.moveaxis(np.asarray(h, dtype=complex), 0, -1))
    kw = {} if name is None else {"name": name}
    return control.FrequencyResponseData(fresp, np.asarray(w, dtype=float),
                                         inputs=list(INPUTS), outputs=list(OUTPUTS), **kw)
