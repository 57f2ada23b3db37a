"""Llewellyn's absolute-stability criteria and the transparency measures (section 4.1).

``analyze_stability`` checks Llewellyn's conditions on a band and returns a
frozen ``StabilityResult`` that saves, plots and exports itself;
``transmitted_impedance`` (30), ``z_tmin`` (32) and ``z_twidth`` (33) are
the transparency measures.  Pure numpy (matplotlib and python-control are
imported only by the methods that draw or export).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.analysis.twoport import (
    Pole,
    TwoPortParams,
    _as_s,
    hybrid_matrix,
    hybrid_poles,
)

__all__ = ["analyze_stability", "fig5_axes", "llewellyn_eta", "StabilityResult", "TOL",
           "transmitted_impedance", "wall_impedance", "z_tmin", "z_twidth"]

#: Relative tolerance of the verdict: Re h ≥ -TOL·scale and η ≥ 1 - TOL.
TOL = 1e-9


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
    """Z_t = (h11 + Δh Z_e) / (1 + h22 Z_e), Δh = h11 h22 - h12 h21 (eq. (30))."""
    dh = h[..., 0, 0] * h[..., 1, 1] - h[..., 0, 1] * h[..., 1, 0]
    return (h[..., 0, 0] + dh * z_e) / (1.0 + h[..., 1, 1] * z_e)


def z_tmin(h: np.ndarray) -> np.ndarray:
    """Z_tmin = Z_t at Z_e = 0 = h11 (eq. (32))."""
    return h[..., 0, 0]


def z_twidth(h: np.ndarray) -> np.ndarray:
    """Z_twidth = Z_t(Z_e → ∞) - Z_tmin = -h12 h21 / h22 (eq. (33))."""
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


@dataclass(frozen=True)
class StabilityResult:
    """Llewellyn's criteria over a band: per-ω arrays and one verdict (frozen).

    ``h[k, i, j] = h_{i+1, j+1}(j w[k])`` of eq. (29).  It saves
    (``save``), draws (``plot``) and exports (``to_frd``) itself.
    """

    model: str
    w: np.ndarray
    h: np.ndarray
    re_h11: np.ndarray
    re_h22: np.ndarray
    eta: np.ndarray
    absolutely_stable: bool | None
    min_eta: float
    w_at_min_eta: float
    min_re_h11: float
    w_at_min_re_h11: float
    min_re_h22: float
    w_at_min_re_h22: float
    poles: tuple[Pole, ...]
    rhp_poles: tuple[Pole, ...]
    bad_axis_poles: tuple[Pole, ...]
    w_first_re_h11_negative: float | None
    w_first_re_h22_negative: float | None
    w_first_eta_below_1: float | None
    reasons: tuple[str, ...] = ()
    #: Why a condition could not be decided (the poles of a model without a closed
    #: form, ``generic``); then ``absolutely_stable`` is None unless another fails.
    undetermined: tuple[str, ...] = ()

    @property
    def band(self) -> tuple[float, float]:
        """``(w_min, w_max)``, the first and last ω of the grid (rad/s)."""
        return float(self.w[0]), float(self.w[-1])

    def summary(self) -> str:
        """One line: the verdict and the band it holds on."""
        lo, hi = self.band
        band = f"{lo:g}-{hi:g} rad/s"
        eta = f"min eta {self.min_eta:.3g} at {self.w_at_min_eta:.3g} rad/s"
        if self.absolutely_stable:
            return f"absolutely stable over {band} ({eta})"
        if self.absolutely_stable is None:
            return (f"absolute stability over {band} undetermined: the frequency conditions "
                    f"hold ({eta}) but " + "; ".join(self.undetermined))
        return f"NOT absolutely stable over {band}: " + "; ".join(self.reasons)

    def to_json_dict(self) -> dict[str, Any]:
        """The verdict, the band, the minima, the poles and the reasons, as
        ``stability.json`` stores them (no per-ω arrays; a non-finite min η as a string)."""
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
            **({"undetermined": list(self.undetermined)} if self.undetermined else {}),
        }

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-ω arrays, as ``hybrid.npz`` stores them."""
        h = self.h
        return {"w": self.w, "h11": h[:, 0, 0], "h12": h[:, 0, 1], "h21": h[:, 1, 0],
                "h22": h[:, 1, 1], "eta": self.eta, "re_h11": self.re_h11,
                "re_h22": self.re_h22, "z_tmin": z_tmin(h), "z_twidth": z_twidth(h),
                "model": np.array(self.model)}

    def save(self, folder: str | Path) -> list[Path]:
        """Write ``hybrid.npz`` (``arrays``) and ``stability.json`` (``to_json_dict``)
        into ``folder``, each atomically; return their paths."""
        from mj_teleop.analysis._io import output_folder
        from mj_teleop.files import atomic_write_bytes, atomic_write_text, npz_bytes

        out = output_folder(folder)
        paths = [out / "hybrid.npz", out / "stability.json"]
        atomic_write_bytes(paths[0], npz_bytes(self.arrays()))
        atomic_write_text(paths[1], json.dumps(self.to_json_dict(), indent=2) + "\n")
        return paths

    def plot(self, fig: Any = None, *, axes: Any = None, label: str | None = None,
             style: str = "-") -> Any:
        """Draw Fig. 5's panels, Re h11, Re h22 and η(ω), and return the figure.

        Args:
          fig: a ``matplotlib.figure.Figure`` to draw on (default: a new one,
            made directly, not through pyplot).
          axes: three axes to add the curves to (to overlay results, as
            ``SceneAnalysis.plot`` does); they are then not set up again.
          label, style: the curves' legend label (default the model) and line style.
        """
        new = axes is None
        if new:
            if fig is None:
                from mj_teleop.analysis._io import new_figure

                fig = new_figure((7.5, 8.5))
            axes = fig.subplots(3, 1, sharex=True)
        for ax, y in zip(axes, (self.re_h11, self.re_h22, self.eta), strict=True):
            ax.plot(self.w, y, style, label=self.model if label is None else label)
        if new:
            fig5_axes(axes)
        return axes[0].figure

    def to_frd(self) -> Any:
        """The hybrid matrix as python-control ``FrequencyResponseData`` (2x2).

        Inputs (V_m, F_e), outputs (F_h, -V_s), as eq. (29) defines them:
        ``frd.frdata[i, j, k] = h[k, i, j]`` (``fresp`` before python-control
        0.10.2) at ``frd.omega = w`` (rad/s).  V are
        joint velocities (rad/s), F torques (N·m); F_h is the operator's torque
        on the master, F_e the environment's reaction on the slave (positive
        opposing +x), and the second output is the *negated* slave velocity.

        Raises:
          DependencyNotInstalled: python-control is missing
            (``pip install 'mj-teleop[export]'``).
        """
        from mj_teleop.analysis.export import hybrid_frd

        return hybrid_frd(self.h, self.w, name=f"hybrid_{self.model}")


def fig5_axes(axes: Any) -> None:
    """Scales, reference lines and titles of Fig. 5's three panels (after the curves)."""
    titles = ("a  Re h11 (N·m·s/rad)", "b  Re h22 (rad/(N·m·s))", "c  η(ω)")
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xscale("log")
        ax.axhline(1.0 if ax is axes[2] else 0.0, color="k", lw=0.8, ls="--")
        ax.set_title(title, loc="left", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_yscale("symlog", linthresh=1e-2)
    axes[1].set_yscale("symlog", linthresh=1e-6)
    axes[2].set_xlabel("ω (rad/s)")


def _json_float(x: float) -> float | str:
    return x if math.isfinite(x) else str(x)


def _first(w: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(w[idx[0]]) if idx.size else None


def analyze_stability(params: TwoPortParams, w: np.ndarray, model: str = "smc",
                      h: np.ndarray | None = None) -> StabilityResult:
    """Llewellyn's absolute-stability criteria (section 4.1) over the ω grid.

    Conditions (section 4.1, eq. (29)): h11, h22 have no open-RHP poles, and poles on the imaginary
    axis are simple with real positive residues; Re h11 ≥ 0 and Re h22 ≥ 0;
    η(ω) ≥ 1.  The frequency conditions are checked on the grid only, with a
    relative tolerance ``TOL`` (η ≥ 1 - TOL; Re h ≥ -TOL·|h|).

    Args:
      params: the two-port's numbers.
      w: angular frequencies (rad/s), increasing, > 0.
      model: a name in ``LINEAR_MODELS``: the poles from the closed form for
        ``MODELS``, from the rows otherwise (``generic``; the right half-plane's
        only, and ``absolutely_stable`` None when they cannot be decided).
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
    undetermined = []
    try:
        poles = hybrid_poles(params, model)
    except ArithmeticError as e:  # a model without a closed form: never guess (generic)
        poles = []
        undetermined.append(f"the poles of h11/h22 are undetermined ({e})")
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
        absolutely_stable=False if reasons else (None if undetermined else True),
        min_eta=float(eta[i_eta]), w_at_min_eta=float(w[i_eta]),
        min_re_h11=float(re11[i11]), w_at_min_re_h11=float(w[i11]),
        min_re_h22=float(re22[i22]), w_at_min_re_h22=float(w[i22]),
        poles=tuple(poles), rhp_poles=tuple(rhp), bad_axis_poles=tuple(bad_axis),
        w_first_re_h11_negative=_first(w, neg11),
        w_first_re_h22_negative=_first(w, neg22),
        w_first_eta_below_1=_first(w, low_eta),
        reasons=tuple(reasons), undetermined=tuple(undetermined),
    )


