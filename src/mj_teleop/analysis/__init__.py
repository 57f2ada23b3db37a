"""Section 4 of the paper: the delayed two-port, Llewellyn's criteria, the scene's own loop.

One concept a module (numpy and scipy only; matplotlib and python-control
are imported by the methods that draw or export, never at import):

``models``
    each linear model's rows of the closed-loop equations, by name
    (``LINEAR_MODELS``, a view of the architectures' ``ControllerSpec.linear_models``).
``twoport``
    ``TwoPortParams``, the hybrid matrix (29) solved from a model's rows, its
    closed form, the Appendix as printed, the poles.
``llewellyn``
    Llewellyn's absolute-stability criteria and the transparency measures
    Z_t (30), Z_tmin (32), Z_twidth (33); ``StabilityResult``.
``roots``
    roots of a retarded quasi-polynomial: argument principle, Newton.
``terminated``
    the loop closed by its own operator and wall (``Loads``; necessary and
    sufficient for that termination), the wall's operating point.
``generic``
    the poles and the terminated loop of a model without a closed form, from
    its rows (their determinants fitted as quasi-polynomials).
``maps``
    Llewellyn's verdict over a grid of two of the two-port's numbers.
``delays``
    one constant delay per direction for a varying channel (nominal, mean, max).
``report``
    what ``mj-teleop analyze`` computes and saves for a loop.

The analysis runs on numbers, never on a scene: ``mj_teleop.scene.analysis``
turns a scene into them (``analyze_scene``, ``scene_terminated_loops``,
``stability_map`` over scene keys).
"""

from mj_teleop.analysis.export import INPUTS, OUTPUTS
from mj_teleop.analysis.llewellyn import (
    TOL,
    StabilityResult,
    analyze_stability,
    llewellyn_eta,
    transmitted_impedance,
    wall_impedance,
    z_tmin,
    z_twidth,
)
from mj_teleop.analysis.maps import StabilityMap, stability_map
from mj_teleop.analysis.models import LINEAR_MODELS, Rows, RowsFunction, linear_model
from mj_teleop.analysis.report import SceneAnalysis, analyze, check_analysis_size
from mj_teleop.analysis.roots import (
    QuasiPolynomial,
    count_rhp_roots,
    newton_root,
    rightmost_roots,
)
from mj_teleop.analysis.terminated import (
    Loads,
    TerminatedLoop,
    characteristic_quasi_polynomial,
    combined_stable,
    terminated_loops,
    terminated_roots,
    wall_operating_point,
)
from mj_teleop.analysis.twoport import (
    MODELS,
    Pole,
    RationalHybrid,
    TwoPortParams,
    appendix_hybrid,
    closed_form_hybrid,
    frequency_grid,
    hybrid_matrix,
    hybrid_poles,
    nyquist_rate,
    rational_hybrid,
)

__all__ = [
    "INPUTS", "LINEAR_MODELS", "MODELS", "OUTPUTS", "TOL",
    "Loads", "Pole", "QuasiPolynomial", "RationalHybrid", "Rows", "RowsFunction", "SceneAnalysis",
    "StabilityMap",
    "StabilityResult", "TerminatedLoop", "TwoPortParams",
    "analyze", "analyze_stability", "appendix_hybrid", "characteristic_quasi_polynomial",
    "check_analysis_size", "closed_form_hybrid", "combined_stable", "count_rhp_roots",
    "frequency_grid", "hybrid_matrix", "hybrid_poles", "linear_model", "llewellyn_eta",
    "newton_root", "nyquist_rate", "rational_hybrid", "rightmost_roots", "stability_map",
    "terminated_loops", "terminated_roots", "transmitted_impedance", "wall_impedance",
    "wall_operating_point", "z_tmin", "z_twidth",
]
