"""Tests of mj_teleop.analysis and the analyze command against independent math.

References: the closed-loop equations written out here (eqs. 1-2, 4, 16-17,
21-22, 26-28, 34-35), hand-worked numbers, limits of eq. (31), the DC limit
of h worked by hand, and the Appendix where it is right.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mj_teleop.analysis import (
    MODELS,
    TwoPortParams,
    analyze_stability,
    appendix_hybrid,
    closed_form_hybrid,
    frequency_grid,
    hybrid_matrix,
    hybrid_poles,
    llewellyn_eta,
    transmitted_impedance,
    wall_impedance,
    z_twidth,
)
from mj_teleop.errors import SceneError
from mj_teleop.scene import Scene, load_scene
from mj_teleop.scene.analysis import stability_map
from mj_teleop.scene.blocks import twoport_params

# The scene's defaults (Tables 1-2, T = 0.5 s, κ = K_sw/φ = 100), defined once in scene.py.
DEFAULT = twoport_params(Scene())

# Everything different on the two sides, and nominal != true.
ASYM = TwoPortParams(
    m_m=0.002, c_m=0.003, m_s=0.0015, c_s=0.001,
    mh_m=0.0025, ch_m=0.001, mh_s=0.001, ch_s=0.004,
    K_m=3.0, B_m=0.7, K_s=1.5, B_s=0.3, L_h=12.0, L_e=30.0,
    theta_m=0.6, theta_s=0.3, T1=0.2, T2=0.35, kappa_m=80.0, kappa_s=150.0,
)
# The Appendix assumes nominal = true.
ASYM_TRUE_NOMINAL = ASYM.replace(mh_m=ASYM.m_m, ch_m=ASYM.c_m, mh_s=ASYM.m_s, ch_s=ASYM.c_s)


def _random_s(n: int = 7, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-2, 2, n) + 1j * rng.uniform(-30, 30, n)


# ---------------------------------------------------------------------------
# The h-parameters satisfy the closed-loop equations
# ---------------------------------------------------------------------------


def _residuals(model: str, s: complex, p: TwoPortParams, Vm: complex, Fe: complex,
               Fh: complex, Vs: complex) -> list[tuple[complex, float]]:
    """(residual, scale) of each closed-loop equation, written from the paper."""
    Cm, Cs = p.B_m + p.K_m / s, p.B_s + p.K_s / s
    Zm, Zs = p.m_m * s + p.c_m, p.m_s * s + p.c_s
    Zhm, Zhs = p.mh_m * s + p.ch_m, p.mh_s * s + p.ch_s
    Gh, Ge = p.L_h / (s + p.L_h), p.L_e / (s + p.L_e)
    e1, e2 = np.exp(-s * p.T1), np.exp(-s * p.T2)
    pd_m, pd_s = Cm * (e2 * Vs - Vm), Cs * (e1 * Vm - Vs)

    def r(*terms):
        return sum(terms), sum(abs(t) for t in terms)

    if model == "pd":
        return [r(Zm * Vm, -pd_m, -Fh), r(Zs * Vs, -pd_s, Fe)]
    Um = Zm * Vm - Fh                # (1)
    Us = Zs * Vs + Fe                # (2)
    Fhh = Gh * (Zhm * Vm - Um)       # (4) on the nominal model
    Feh = Ge * (Us - Zhs * Vs)       # (4) for the slave
    if model == "smc":
        return [r(Zhm * Vm, -pd_m, -(1 - p.theta_m) * Fhh),      # (21)
                r(Zhs * Vs, -pd_s, (1 - p.theta_s) * Feh)]       # (28)
    # smc_boundary: the controls (22), (26) with sat(S/φ) = S/φ give κS ...
    Sm = (pd_m - p.theta_m * Fhh - Um) / p.kappa_m
    Ss = (pd_s + p.theta_s * Feh - Us) / p.kappa_s
    # ... which must obey the sliding variables' dynamics (16)-(17), (27).
    return [r(s * Sm, -Zhm * Vm, pd_m, (1 - p.theta_m) * Fhh),
            r(s * Ss, -Zhs * Vs, pd_s, -(1 - p.theta_s) * Feh)]


@pytest.mark.parametrize("model", MODELS)
def test_h_satisfies_the_closed_loop_equations(model):
    s = _random_s()
    h = hybrid_matrix(s, ASYM, model)
    rng = np.random.default_rng(7)
    for k, sk in enumerate(s):
        Vm, Fe = rng.normal(size=2) + 1j * rng.normal(size=2)
        Fh = h[k, 0, 0] * Vm + h[k, 0, 1] * Fe
        Vs = -(h[k, 1, 0] * Vm + h[k, 1, 1] * Fe)
        for res, scale in _residuals(model, sk, ASYM, Vm, Fe, Fh, Vs):
            assert abs(res) <= 1e-12 * scale


@pytest.mark.parametrize("model", MODELS)
def test_numeric_solve_matches_closed_form(model):
    s = np.concatenate([_random_s(), 1j * np.logspace(-3, 3, 13)])
    a = hybrid_matrix(s, ASYM, model)
    b = closed_form_hybrid(s, ASYM, model)
    np.testing.assert_allclose(a, b, rtol=1e-11, atol=0)


def test_shapes_follow_s():
    s = _random_s(6).reshape(2, 3)
    assert hybrid_matrix(s, ASYM).shape == (2, 3, 2, 2)
    assert closed_form_hybrid(s, ASYM).shape == (2, 3, 2, 2)


def test_boundary_model_tends_to_sliding_model_as_kappa_grows():
    s = _random_s()
    p = ASYM.replace(kappa_m=1e9, kappa_s=1e9)
    np.testing.assert_allclose(hybrid_matrix(s, p, "smc_boundary"), hybrid_matrix(s, p, "smc"),
                               rtol=1e-6)
    # and at the scene's κ they differ (the boundary layer matters)
    far = np.abs(hybrid_matrix(s, ASYM, "smc_boundary") - hybrid_matrix(s, ASYM, "smc"))
    assert far.max() > 1e-3 * np.abs(hybrid_matrix(s, ASYM, "smc")).max()


# ---------------------------------------------------------------------------
# Limits: eq. (31) and DC
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_ideal_limit_approaches_eq31_as_far_as_physics_allows(model):
    # T = 0, θ = 0, L → ∞, gains large against the arms: h12 → 1, h21 → -1,
    # h22 → 0; h11 → Z_m + Z_s (moving both arms), not the 0 of (31).
    p = DEFAULT.replace(T1=0.0, T2=0.0, theta_m=0.0, theta_s=0.0, L_h=1e9, L_e=1e9,
                      K_m=1e8, K_s=1e8, B_m=1e6, B_s=1e6, kappa_m=1e9, kappa_s=1e9)
    s = 1j * np.array([1.0, 10.0, 100.0])
    h = hybrid_matrix(s, p, model)
    Zm, Zs = p.m_m * s + p.c_m, p.m_s * s + p.c_s
    # first-order corrections are |Z/C| ≲ 1e-5 and |s/L| ≤ 1e-7
    np.testing.assert_allclose(h[:, 0, 1], 1.0, atol=1e-5)
    np.testing.assert_allclose(h[:, 1, 0], -1.0, atol=1e-5)
    assert np.all(np.abs(h[:, 1, 1]) < 1e-5 / np.abs(Zs + Zm))
    np.testing.assert_allclose(h[:, 0, 0], Zm + Zs, rtol=1e-4)


def test_dc_limit_worked_by_hand():
    # As s → 0: h11 → [c_m + K_m (T1 + T2 + c_s/K_s)] / (1 - θ_m) for smc (1 for pd),
    # h12 → (K_m/K_s)(1-θ_s)/(1-θ_m), h21 → -1, h22 → 0 (K_s > 0 makes a zero at s = 0).
    p = ASYM_TRUE_NOMINAL
    s = np.array([1e-7j])
    tau = p.T1 + p.T2
    base = p.c_m + p.K_m * (tau + p.c_s / p.K_s)
    for model, g11, g12 in (("pd", 1.0, 1.0),
                            ("smc", 1 / (1 - p.theta_m), (1 - p.theta_s) / (1 - p.theta_m))):
        h = hybrid_matrix(s, p, model)[0]
        assert h[0, 0] == pytest.approx(base * g11, rel=1e-5)
        assert h[0, 1] == pytest.approx(p.K_m / p.K_s * g12, rel=1e-5)
        assert h[1, 0] == pytest.approx(-1.0, rel=1e-5)
        assert abs(h[1, 1]) < 1e-5


# ---------------------------------------------------------------------------
# η and transparency
# ---------------------------------------------------------------------------


def test_eta_on_hand_numbers():
    # h12 h21 = (1j)(-1) = -1j: angle -π/2, cos = 0, |.| = 1; η = 2·1·2/1 = 4.
    h = np.array([[1 + 1j, 1j], [-1, 2 - 1j]])
    assert llewellyn_eta(h) == pytest.approx(4.0)
    # h12 h21 = -1: -cos π = 1; η = 1 + 2·0.5·0.25 = 1.25.
    h = np.array([[0.5 + 3j, 1.0], [-1.0, 0.25 - 7j]])
    assert llewellyn_eta(h) == pytest.approx(1.25)


def test_eta_of_a_pd_loop_worked_by_hand():
    # PD, m = 1, c = 0, K = 0, B = 1 on both sides, at ω = 1: Z = j, C = 1.
    p = DEFAULT.replace(m_m=1, c_m=0, m_s=1, c_s=0, K_m=0, B_m=1, K_s=0, B_s=1, T1=0, T2=0)
    h = hybrid_matrix(1j, p, "pd")[0]
    # h22 = 1/(Z+C) = (1-j)/2, h21 = -(1-j)/2, h12 = (1-j)/2, h11 = j + 1 - (1-j)/2
    np.testing.assert_allclose(h, [[0.5 + 1.5j, 0.5 - 0.5j], [-0.5 + 0.5j, 0.5 - 0.5j]],
                               atol=1e-15)
    # h12 h21 = j/2: cos = 0; η = 2·0.5·0.5/0.5 = 1
    assert llewellyn_eta(h) == pytest.approx(1.0)
    # With T1 = T2 = π/2 (e^{-jωT} = -j): h21 = (1+j)/2, h12 = -(1+j)/2,
    # h11 = 1 + j + (1-j)/2 = 1.5 + 0.5j; h12 h21 = -j/2, so η = 2·1.5·0.5/0.5 = 3.
    h = hybrid_matrix(1j, p.replace(T1=math.pi / 2, T2=math.pi / 2), "pd")[0]
    np.testing.assert_allclose(h, [[1.5 + 0.5j, -0.5 - 0.5j], [0.5 + 0.5j, 0.5 - 0.5j]],
                               atol=1e-15)
    assert llewellyn_eta(h) == pytest.approx(3.0)


def test_eta_is_inf_for_a_unilateral_two_port():
    h = np.array([[1.0, 0.0], [-1.0, 1.0]], dtype=complex)
    assert llewellyn_eta(h) == np.inf


def test_transmitted_impedance_matches_the_terminated_loop():
    # PD with the environment F_e = Z_e V_s: (Z_s + C_s + Z_e) V_s = C_s e1 V_m and
    # F_h = (Z_m + C_m) V_m - C_m e2 V_s, so Z_t = Z_m + C_m - C_m C_s e12 / (Z_s + C_s + Z_e).
    p = ASYM
    s = _random_s()
    z_e = wall_impedance(s, mass=0.01, stiffness=300.0, damping=1.0, lever=0.1)
    Cm, Cs = p.B_m + p.K_m / s, p.B_s + p.K_s / s
    Zm, Zs = p.m_m * s + p.c_m, p.m_s * s + p.c_s
    expect = Zm + Cm - Cm * Cs * np.exp(-s * (p.T1 + p.T2)) / (Zs + Cs + z_e)
    h = hybrid_matrix(s, p, "pd")
    np.testing.assert_allclose(transmitted_impedance(h, z_e), expect, rtol=1e-12)
    # (32) and (33): Z_t(0) = h11, Z_t(∞) - h11 = Z_twidth
    np.testing.assert_allclose(transmitted_impedance(h, 0.0), h[:, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(transmitted_impedance(h, 1e14) - h[:, 0, 0], z_twidth(h),
                               rtol=1e-6)


def test_wall_impedance_in_joint_space_by_hand():
    # ℓ² (M s + b + k/s) at s = 2j: 0.01 (0.02j + 1 + 300/(2j)) = 0.01 - 1.4998j
    assert wall_impedance(2j, 0.01, 300.0, 1.0, 0.1)[0] == pytest.approx(0.01 - 1.4998j)


# ---------------------------------------------------------------------------
# The Appendix, as printed
# ---------------------------------------------------------------------------


def test_appendix_agrees_where_it_is_right_and_not_where_documented():
    s = _random_s()
    p = ASYM_TRUE_NOMINAL  # θ_m = 0.6 ≠ θ_s = 0.3, T1 ≠ T2, K, B, L unequal
    ours, app = hybrid_matrix(s, p, "smc"), appendix_hybrid(s, p)
    np.testing.assert_allclose(ours[:, 0, 0], app[:, 0, 0], rtol=1e-11)
    np.testing.assert_allclose(ours[:, 1, 1], app[:, 1, 1], rtol=1e-11)
    # h21: the printed one has a doubled minus sign
    np.testing.assert_allclose(ours[:, 1, 0], -app[:, 1, 0], rtol=1e-11)
    # h12: the printed one lacks (1 - θ_s)/(1 - θ_m), so it is off when θ_m ≠ θ_s ...
    ratio = (1 - p.theta_s) / (1 - p.theta_m)
    np.testing.assert_allclose(ours[:, 0, 1], ratio * app[:, 0, 1], rtol=1e-11)
    # off by 1 - 0.4/0.7 = 43 %
    assert np.all(np.abs(ours[:, 0, 1] - app[:, 0, 1]) > 0.4 * np.abs(ours[:, 0, 1]))
    # ... and right when they are equal
    q = p.replace(theta_s=p.theta_m)
    np.testing.assert_allclose(hybrid_matrix(s, q)[:, 0, 1], appendix_hybrid(s, q)[:, 0, 1],
                               rtol=1e-11)


def test_printed_h21_tends_to_plus_one_instead_of_minus_one():
    p = DEFAULT.replace(T1=0.0, T2=0.0, theta_m=0.0, theta_s=0.0, K_s=1e8, B_s=1e6)
    s = np.array([1j])
    assert hybrid_matrix(s, p)[0, 1, 0] == pytest.approx(-1.0, abs=1e-5)
    assert appendix_hybrid(s, p)[0, 1, 0] == pytest.approx(+1.0, abs=1e-5)


def test_theta_scales_h11_and_h22_and_leaves_eta_alone():
    # With nominal = true: h11 ∝ 1/(1-θ_m), h22 ∝ (1-θ_s), and with θ_m = θ_s
    # η is the same for every θ (Fig. 5c cannot separate the two cases).
    w = np.logspace(-2, 1, 9)
    p = DEFAULT
    a = hybrid_matrix(1j * w, p)
    b = hybrid_matrix(1j * w, p.replace(theta_m=0.0, theta_s=0.0))
    np.testing.assert_allclose(a[:, 0, 0], b[:, 0, 0] / (1 - p.theta_m), rtol=1e-10)
    np.testing.assert_allclose(a[:, 1, 1], b[:, 1, 1] * (1 - p.theta_s), rtol=1e-10)
    np.testing.assert_allclose(llewellyn_eta(a), llewellyn_eta(b), rtol=1e-9)


# ---------------------------------------------------------------------------
# Poles
# ---------------------------------------------------------------------------


def test_k_over_s_pole_of_h11_cancels_at_zero():
    # K_m/s in C_m is cancelled by C_m C_s/(Z_s + C_s) → K_m/s: h11(0) is finite.
    for model in MODELS:
        poles = hybrid_poles(DEFAULT, model)
        assert not [q for q in poles if abs(q.s) < 1e-9]
        assert all(q.s.real < 0 for q in poles)


def test_negative_damping_gives_rhp_poles_at_the_quadratic_roots():
    # Constructed directly: the scene loader refuses c < 0.
    p = DEFAULT.replace(c_s=-500.0)
    res = analyze_stability(p, frequency_grid(1e-3, 1.0, 50), "pd")
    assert not res.absolutely_stable
    assert any("right half-plane" in r for r in res.reasons)
    # h22 = 1/(Z_s + C_s) = s / (m s² + (c + B) s + K): roots by the quadratic formula
    a, b, c = p.m_s, p.c_s + p.B_s, p.K_s
    disc = math.sqrt(b * b - 4 * a * c)
    roots = sorted([(-b + disc) / (2 * a), (-b - disc) / (2 * a)])
    got = sorted(q.s.real for q in res.rhp_poles if q.function == "h22")
    np.testing.assert_allclose(got, roots, rtol=1e-9)
    # the residue against a numeric one, ε h22(r + ε), from the linear solve
    pole = min((q for q in res.rhp_poles if q.function == "h22"), key=lambda q: q.s.real)
    eps = 1e-6 * abs(pole.s)
    numeric = eps * hybrid_matrix(pole.s + eps, p, "pd")[0, 1, 1]
    assert pole.residue == pytest.approx(numeric, rel=1e-4)
    assert {q.function for q in res.rhp_poles} == {"h11", "h22"}


def test_pole_at_zero_with_positive_residue_is_allowed():
    # PD with K_s = 0: h11 ≈ (K_m/s) c_s/(c_s + B_s) near 0 (worked by hand).
    p = DEFAULT.replace(K_s=0.0)
    poles = [q for q in hybrid_poles(p, "pd") if abs(q.s) < 1e-9]
    assert [(q.function, q.order) for q in poles] == [("h11", 1)]
    assert poles[0].residue == pytest.approx(p.K_m * p.c_s / (p.c_s + p.B_s), rel=1e-9)
    res = analyze_stability(p, frequency_grid(1e-3, 0.5, 50), "pd")
    assert not res.rhp_poles and not res.bad_axis_poles


def test_pole_at_zero_with_negative_residue_is_flagged():
    # PD, slave with no gains: h11 = Z_m + B_m + K_m/s, residue K_m < 0 here.
    p = DEFAULT.replace(K_m=-10.0, K_s=0.0, B_s=0.0)
    res = analyze_stability(p, frequency_grid(1e-3, 0.5, 50), "pd")
    assert [(q.function, q.order) for q in res.bad_axis_poles] == [("h11", 1)]
    assert res.bad_axis_poles[0].residue == pytest.approx(-10.0)
    assert not res.absolutely_stable


# ---------------------------------------------------------------------------
# Verdict, maps, bad input
# ---------------------------------------------------------------------------


def test_verdict_fields_agree_with_the_arrays():
    w = frequency_grid(1e-3, 1e3, 400)
    res = analyze_stability(DEFAULT, w, "pd")
    h = hybrid_matrix(1j * w, DEFAULT, "pd")
    assert res.min_re_h11 == h[:, 0, 0].real.min()
    assert res.min_eta == llewellyn_eta(h).min()
    assert res.w_at_min_eta == w[np.argmin(llewellyn_eta(h))]
    first = w[np.flatnonzero(h[:, 0, 0].real < 0)[0]]
    assert res.w_first_re_h11_negative == first
    assert res.absolutely_stable is False
    d = res.to_json_dict()
    json.dumps(d)
    for key in ("absolutely_stable", "min_eta", "w_at_min_eta", "min_re_h11", "min_re_h22",
                "rhp_poles", "band"):
        assert key in d


def test_passive_pd_without_delay_is_absolutely_stable():
    # T = 0: Re h11 = c_m + Re[C_m Z_s/(Z_s + C_s)] ≥ 0 etc.: a passive two-port.
    p = DEFAULT.replace(T1=0.0, T2=0.0)
    res = analyze_stability(p, frequency_grid(1e-3, 1e3, 500), "pd")
    assert res.absolutely_stable, res.reasons


def test_map_matches_pointwise_analysis_and_allows_off_grid_delays():
    scene = load_scene("contact_wall")
    w = frequency_grid(1e-3, 0.5, 40)
    x, y = np.array([0.0, 0.6]), np.array([0.0, 0.1234567])  # not a multiple of dt
    m = stability_map(scene, "controller.theta", x, "channel.T", y, w)
    assert m.stable.shape == (2, 2)
    ref = analyze_stability(twoport_params(scene).replace(
        T1=y[1], T2=y[1], theta_m=x[1], theta_s=x[1]), w, "smc")
    assert m.min_eta[1, 1] == ref.min_eta and m.stable[1, 1] == ref.absolutely_stable


def test_nominal_follows_the_plant_in_a_map():
    # Varying plant.m_s moves the nominal arm with it (the scene's nominal is the plant's)
    # until a nominal key is set; then the nominal stays where it was put.
    scene = load_scene("contact_wall")
    w = frequency_grid(1e-3, 0.5, 40)
    base = twoport_params(scene)

    def cell(m):
        return m.stable[0, 0], m.min_eta[0, 0], m.min_re_h11[0, 0], m.min_re_h22[0, 0]

    def ref(p):
        r = analyze_stability(p, w, "smc")
        return r.absolutely_stable, r.min_eta, r.min_re_h11, r.min_re_h22

    follows = ref(base.replace(m_s=0.004, mh_s=0.004, T1=0.1, T2=0.1))
    assert cell(stability_map(scene, "plant.m_s", [0.004], "channel.T", [0.1], w)) == follows
    held = ref(base.replace(m_s=0.004, mh_s=0.003))
    assert held != follows  # min Re h11 tells the two apart
    assert cell(stability_map(scene, "plant.m_s", [0.004], "controller.nominal.m_s",
                              [0.003], w)) == held


@pytest.mark.parametrize(("args", "match"), [
    ((1.0, 1.0, 10), "w_max = 1.0"),
    ((0.0, 1.0, 10), "w_min = 0.0"),
    ((-1.0, 1.0, 10), "w_min = -1.0"),
    ((math.nan, 1.0, 10), "w_min = nan"),
    ((1e-3, math.inf, 10), "w_max = inf"),
    ((1e-3, 1.0, 1), "points = 1"),
    ((1e-3, 1.0, 2.5), "points = 2.5"),
    ((1e-3, 1.0, True), "points = True"),
])
def test_bad_frequency_grid(args, match):
    """The library names its own parameters (the CLI maps them to its flags)."""
    with pytest.raises(SceneError, match=match):
        frequency_grid(*args)


def test_frequency_grid_stops_at_the_nyquist_rate_of_dt():
    # π/dt = 3141.59 rad/s at dt = 1 ms: the band up to it is accepted, beyond refused.
    w = frequency_grid(1e-3, math.pi / 1e-3, 5, dt=1e-3)
    assert w[-1] == pytest.approx(math.pi / 1e-3, rel=1e-12)
    with pytest.raises(SceneError, match=r"w_max = 4000.0: above .*<= 3141.59 rad/s"):
        frequency_grid(1e-3, 4000.0, 5, dt=1e-3)
    assert frequency_grid(1e-3, 4000.0, 5, dt=1e-4)[-1] == pytest.approx(4000.0)


def test_theta_one_is_refused():
    with pytest.raises(SceneError, match="controller.theta_m"):
        hybrid_matrix(1j, DEFAULT.replace(theta_m=1.0))
    with pytest.raises(SceneError, match="controller.theta_s"):
        hybrid_poles(DEFAULT.replace(theta_s=1.0))


def test_bad_map_axes():
    scene = load_scene("contact_wall")
    w = frequency_grid(1e-3, 0.5, 10)
    with pytest.raises(SceneError, match=r"x_key = 'controller.thet'.*controller\.theta"):
        stability_map(scene, "controller.thet", [0.0, 0.5], "channel.T", [0.0, 1.0], w)
    with pytest.raises(SceneError, match="y_key .*theta must be in"):
        stability_map(scene, "channel.T", [0.0, 0.5], "controller.theta", [0.0, 1.0], w)
    with pytest.raises(SceneError, match="x_key .*channel.T1 must be >= 0"):
        stability_map(scene, "channel.T", [-0.1, 0.5], "controller.theta", [0.0, 0.5], w)


# ---------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------


def _cli(argv):
    from mj_teleop.cli import main

    return main(argv)


@pytest.mark.slow
def test_analyze_command_writes_consistent_outputs(tmp_path, capsys):
    out = tmp_path / "an"
    assert _cli(["analyze", "contact_wall", "--out", str(out), "--points", "60",
                 "--paper-band"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    for name in ("hybrid.npz", "stability.json", "llewellyn.png", "transparency.png"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))
    info = json.loads((out / "stability.json").read_text())
    assert info["band"] == [0.001, 0.5]
    verdict = "absolutely stable" if info["absolutely_stable"] else "NOT absolutely stable"
    assert line.startswith(f"contact_wall (smc): {verdict} over 0.001-0.5 rad/s")
    with np.load(out / "hybrid.npz") as z:
        w = z["w"]
        h = hybrid_matrix(1j * w, twoport_params(load_scene("contact_wall")), "smc")
        np.testing.assert_array_equal(z["h11"], h[:, 0, 0])
        np.testing.assert_array_equal(z["eta"], llewellyn_eta(h))
        assert info["min_eta"] == z["eta"].min()
        assert (out / "llewellyn.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_analyze_map_mode(tmp_path, capsys):
    out = tmp_path / "m"
    assert _cli(["analyze", "--out", str(out), "--points", "30", "--paper-band", "--map",
                 "--map-points", "3", "--map-y-range", "0", "0.5"]) == 0
    assert "map: " in capsys.readouterr().out
    with np.load(out / "map.npz") as z:
        assert z["stable"].shape == (3, 3)
        assert str(z["x_key"]) == "controller.theta" and str(z["y_key"]) == "channel.T"
        np.testing.assert_allclose(z["y"], [0.0, 0.25, 0.5])
    assert (out / "map.png").stat().st_size > 0


@pytest.mark.parametrize(("argv", "match"), [
    (["--w-min", "2", "--w-max", "1"], "--w-max"),
    (["--w-min", "0"], "--w-min"),
    (["--points", "1"], "--points"),
    (["--set", "controller.theta_m=1.0"], "controller.theta_m"),
    (["--paper-band", "--w-max", "3"], "--paper-band"),
    (["--map", "--map-x", "controller.nope"], "--map-x = 'controller.nope'"),
    (["--map", "--map-points", "1"], "--map-points"),
])
def test_analyze_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, match):
    out = tmp_path / "bad"
    assert _cli(["analyze", "--out", str(out), *argv]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


# ---------------------------------------------------------------------------
# The scene's own terminated loop: characteristic roots
# ---------------------------------------------------------------------------

from numpy.polynomial import Polynomial  # noqa: E402
from scipy.special import lambertw  # noqa: E402

from mj_teleop.analysis import (  # noqa: E402
    QuasiPolynomial,
    characteristic_quasi_polynomial,
    count_rhp_roots,
    rightmost_roots,
    terminated_roots,
)
from mj_teleop.scene.analysis import (  # noqa: E402
    scene_terminated_loops,
    wall_operating_point,
)


@pytest.mark.parametrize(("a", "b", "tau"), [
    (-1.0, -2.0, 1.0), (0.5, -1.0, 0.3), (0.0, -1.0, 2.0), (-0.2, -3.0, 1.0),
    (1.0, -0.5, 1.0), (-1.0, -50.0, 1.0), (0.3, -20.0, 0.5), (2.0, 1.0, 1.0)])
def test_first_order_delay_roots_are_lambert_w(a, b, tau):
    # ẋ = a x + b x(t - τ): s - a - b e^{-sτ} = 0, s = a + W_k(b τ e^{-aτ})/τ
    qp = QuasiPolynomial((Polynomial([-a, 1.0]), Polynomial([-b])), (0.0, tau))
    exact = [a + complex(lambertw(b * tau * math.exp(-a * tau), k)) / tau
             for k in range(-40, 41)]
    assert count_rhp_roots(qp)[0] == sum(z.real > 0 for z in exact)
    upper = sorted((z for z in exact if z.imag >= -1e-12), key=lambda z: -z.real)
    found = rightmost_roots(qp, 3)
    np.testing.assert_allclose(found[:3], [complex(z.real, abs(z.imag)) for z in upper[:3]],
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("roots", [
    [-1.0, -0.5 + 3j, -0.5 - 3j, -4.0],
    [1.0, 0.1 + 2j, 0.1 - 2j, -3.0, -0.5 + 3j, -0.5 - 3j],
    [-0.01 + 40j, -0.01 - 40j, 2.0, 0.3]])
def test_polynomial_without_delay_matches_numpy_roots(roots):
    qp = QuasiPolynomial((Polynomial(3.0 * np.poly(roots)[::-1].real),), (0.0,))
    assert count_rhp_roots(qp) == (sum(np.real(roots) > 0), 0)
    exact = sorted((complex(z) for z in np.roots(np.poly(roots)) if z.imag >= -1e-12),
                   key=lambda z: -z.real)
    found = rightmost_roots(qp, len(exact), sigma_min=-50)
    np.testing.assert_allclose(found, [complex(z.real, abs(z.imag)) for z in exact],
                               rtol=1e-8, atol=1e-8)


def test_origin_root_is_reported_not_counted():
    # s (s + 1 - e^{-s}) / s-factor: D = s + 1 - e^{-s} has D(0) = 0 and no RHP root
    qp = QuasiPolynomial((Polynomial([1.0, 1.0]), Polynomial([-1.0])), (0.0, 1.0))
    assert count_rhp_roots(qp) == (0, 1)
    assert all(abs(z) > 1e-6 for z in rightmost_roots(qp, 2))


def test_characteristic_function_is_the_papers_for_smc_with_true_nominal():
    # [(Z_s + C_s) + (1-θ_s) G_e Z_e](Z_m + C_m) - C_m C_s e^{-s(T1+T2)}, times the
    # cleared factors s² (s + L_h)(s + L_e) (s³ cleared, one common s stripped).
    p = ASYM_TRUE_NOMINAL
    wall = (0.01, 2.0, 150.0, 0.1)
    qp = characteristic_quasi_polynomial(p, "smc", wall)
    s = _random_s(9)
    Cm, Cs = p.B_m + p.K_m / s, p.B_s + p.K_s / s
    Zm, Zs = p.m_m * s + p.c_m, p.m_s * s + p.c_s
    Ge = p.L_e / (s + p.L_e)
    Ze = wall_impedance(s, wall[0], wall[2], wall[1], wall[3])
    paper = (((Zs + Cs) + (1 - p.theta_s) * Ge * Ze) * (Zm + Cm)
             - Cm * Cs * np.exp(-s * (p.T1 + p.T2)))
    ratio = qp(s) / (paper * s**2 * (s + p.L_h) * (s + p.L_e))
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(("z_e", "z_h"), [(None, None), ((0.01, 1.0, 100.0, 0.1), None),
                                          ((0.01, 1.0, 100.0, 0.1), (0.5, 0.02))])
def test_located_roots_close_the_terminated_two_port(model, z_e, z_h):
    # Each root makes the terminated hybrid two-port singular:
    # (h11 + Z_h)(1 + h22 Z_e) - h12 h21 Z_e = 0, with h from the numeric solve.
    p = ASYM.replace(T1=0.25, T2=0.25, K_m=0.85, K_s=0.85, B_m=0.45, B_s=0.45)
    loop = terminated_roots(p, model, z_e, z_h, n_rightmost=3)
    n_located = sum(1 if abs(z.imag) < 1e-9 else 2 for z in loop.rhp_roots)
    assert n_located == loop.rhp_count
    for z in loop.rightmost:
        h = hybrid_matrix(np.array([z]), p, model)[0]
        ze = 0.0 if z_e is None else wall_impedance(z, z_e[0], z_e[2], z_e[1], z_e[3])[0]
        zh = 0.0 if z_h is None else z_h[1] + z_h[0] / z
        a, b = (h[0, 0] + zh) * (1 + h[1, 1] * ze), h[0, 1] * h[1, 0] * ze
        size = abs(a) + abs(b) + abs(p.B_m + p.K_m / z)  # h11's terms are ~ C_m/Γ_m
        assert abs(a - b) <= 1e-7 * size


@pytest.mark.slow
def test_scene_loop_lists_rhp_roots_as_the_count_says():
    scene = load_scene("contact_wall", ["channel.T1=0.25", "channel.T2=0.25",
                                        "wall.damping=1.0"])
    loops = scene_terminated_loops(scene, "smc")
    assert set(loops) == {"contact", "free"}
    c = loops["contact"]
    assert not c.stable and c.growth_rate > 0 and c.rhp_roots[0] == c.rightmost[0]
    # free, a torque source: the common position is an origin root, reported apart
    assert loops["free"].origin_order == 1


def test_wall_operating_point_by_hand():
    # 0.3 N·m held on ℓ²k = 1 N·m/rad: sin 2Δ0 = 0.6; h12(0) = 1 (same K, same θ)
    scene = load_scene("contact_wall")
    M, b, k, ell, d0 = wall_operating_point(scene)
    assert d0 == pytest.approx(0.5 * math.asin(0.6), rel=1e-12)
    assert (M, b, k, ell) == pytest.approx((0.01 * math.cos(d0)**2, 10 * math.cos(d0)**2,
                                           100 * math.cos(2 * d0), 0.1), rel=1e-12)
    with pytest.raises(SceneError, match="human.value"):
        wall_operating_point(load_scene("contact_wall", ["human.value=0.6"]))


# -- simulation against theory ------------------------------------------------


def _contact_run(overrides, duration):
    import mj_teleop

    scene = load_scene("contact_wall", ["human.t_stop=-1.0", f"sim.duration={duration}",
                                        *overrides])
    return scene, mj_teleop.run(scene)


def _mode_fit(traj, w0, t0, t1):
    """Growth rate (1/s) of x_m - x_s in a ±20 % band around w0, from the log of its
    Hilbert envelope; and the FFT peak (rad/s) of the whole window."""
    from scipy.signal import hilbert

    c = traj.columns
    m = (c["t"] >= t0) & (c["t"] < t1)
    t, y = c["t"][m], (c["x_m"] - c["x_s"])[m]
    y = y - np.polyval(np.polyfit(t, y, 1), t)
    w = 2 * np.pi * np.fft.rfftfreq(t.size, t[1] - t[0])
    peak = w[1:][np.argmax(np.abs(np.fft.rfft(y * np.hanning(t.size)))[1:])]
    Y = np.fft.rfft(y)
    Y[(w < 0.8 * w0) | (w > 1.2 * w0)] = 0.0
    env = np.abs(hilbert(np.fft.irfft(Y, t.size)))
    cut = t.size // 10  # the band-pass rings at the window's ends
    return np.polyfit(t[cut:-cut], np.log(env[cut:-cut]), 1)[0], peak


def _window_spreads(traj, edges):
    c = traj.columns
    e = c["x_m"] - c["x_s"]
    return [np.ptp(e[(c["t"] >= a) & (c["t"] < b)])
            for a, b in zip(edges[:-1], edges[1:], strict=True)]


@pytest.mark.slow
@pytest.mark.parametrize(("overrides", "dt", "stable"), [
    ([], 0.001, True),  # (a) shipped: T = 0.1 s, 100 N/m, 10 N·s/m
    (["channel.T1=0.25", "channel.T2=0.25", "wall.damping=1.0"], 0.0005, False),  # (b)
])
def test_simulated_contact_mode_matches_the_rightmost_root(overrides, dt, stable):
    # smc θ = 0.6; in the boundary layer the simulator runs model smc_boundary exactly.
    scene, traj = _contact_run([*overrides, f"sim.dt={dt}"], 60.0)
    assert traj.columns["contact"][traj.columns["t"] > 5].all()  # linear while in contact
    loop = scene_terminated_loops(scene, "smc_boundary")["contact"]
    assert loop.stable is stable
    rate, peak = _mode_fit(traj, loop.frequency, 10.0, 60.0)
    assert bool(rate < 0) == stable
    assert rate == pytest.approx(loop.growth_rate, rel=0.25)
    assert peak == pytest.approx(loop.frequency, rel=0.10)


@pytest.mark.slow
def test_simulated_growth_converges_to_theory_as_dt_shrinks():
    # Case (b): the growth rate carries an O(dt) error (0.039/s at 1 ms, 0.035/s
    # at 0.5 ms); Richardson's 2 r(dt/2) - r(dt) removes it.
    base = ["channel.T1=0.25", "channel.T2=0.25", "wall.damping=1.0"]
    rates = []
    for dt in (0.001, 0.0005):
        scene, traj = _contact_run([*base, f"sim.dt={dt}"], 60.0)
        loop = scene_terminated_loops(scene, "smc_boundary")["contact"]
        rates.append(_mode_fit(traj, loop.frequency, 10.0, 60.0)[0])
    assert 2 * rates[1] - rates[0] == pytest.approx(loop.growth_rate, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize(("overrides", "edges"), [
    (["controller.kind=pd"], (3.0, 8.0, 13.0)),
    (["controller.kind=pd", "channel.T1=0.25", "channel.T2=0.25", "wall.damping=1.0"],
     (10.0, 30.0, 50.0)),
])
def test_pd_contact_settles_as_its_roots_say(overrides, edges):
    scene, traj = _contact_run(overrides, edges[-1])
    assert scene_terminated_loops(scene, "pd")["contact"].stable
    a, b = _window_spreads(traj, edges)
    assert b < 0.5 * a


@pytest.mark.slow
def test_analyze_reports_the_scenes_own_loop(tmp_path, capsys):
    out = tmp_path / "own"
    assert _cli(["analyze", "contact_wall", "--out", str(out), "--points", "40",
                 "--set", "channel.T1=0.25", "--set", "channel.T2=0.25",
                 "--set", "wall.damping=1.0"]) == 0
    lines = capsys.readouterr().out.splitlines()
    line = lines[1]
    assert line.startswith("contact_wall (smc), this scene's own loop, the continuous closed "
                           "form: in contact")
    everything = json.loads((out / "stability.json").read_text())
    info = everything["terminated_loop"]
    loops = scene_terminated_loops(load_scene("contact_wall", [
        "channel.T1=0.25", "channel.T2=0.25", "wall.damping=1.0"]), "smc")
    assert info["stable"] is False and info["contact"]["stable"] is False
    assert info["contact"]["growth_rate"] == loops["contact"].growth_rate > 0
    assert "UNSTABLE" in line
    # and MuJoCo's own loop, where the run rests before the release (test_own_loop.py
    # checks its rates against the runs')
    own = everything["own_loop"]
    assert everything["stable"] is False and everything["stable_from"] == "sampled"
    assert own["grows"] is True and own["contact"] is True and own["oscillation"][0] > 0
    assert lines[2].startswith("contact_wall (smc), this scene's own loop in MuJoCo: grows "
                               "at t = 7.998 s (in contact)")


def _pade_rightmost(qp, n: int = 14) -> complex:
    """The rightmost root of D = P_0 + P_1 e^{-sτ} with the delay replaced by its [n/n]
    Padé approximant, roots by numpy: an independent method (no argument principle,
    no Newton), accurate where |s|τ is well below n."""
    p0, p1 = qp.polys
    tau = qp.delays[1]
    c = [math.factorial(2 * n - k) * math.factorial(n)
         / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
         for k in range(n + 1)]
    num = Polynomial([ck * (-tau) ** k for k, ck in enumerate(c)])  # e^{-sτ} ≈ num/den
    den = Polynomial([ck * tau ** k for k, ck in enumerate(c)])
    roots = (p0 * den + p1 * num).roots()
    roots = roots[np.abs(roots) > 1e-9]  # an origin root is reported apart
    top = roots[np.argmax(roots.real)]
    return complex(top.real, abs(top.imag))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "expect"), [
    ("contact_wall", {"contact": True, "free": True}),
    ("free_motion", {"free": True}),
    # Hundreds of roots hug the imaginary axis (B/m = 2.5e5 1/s, a 1 s round trip,
    # a stiff hand and wall): the count cannot be confirmed by located roots, so the
    # verdict is "undetermined".  MuJoCo answers instead: the run does not grow
    # (README; test_simulate.py::test_paper_table2_runs_its_full_duration_finite_and_bounded).
    ("paper_table2", {"contact": None, "free": None}),
])
def test_every_shipped_scene_gets_a_verdict_on_its_own_loop(name, expect):
    """Each shipped scene's loop gets the verdict an independent method gives: the sign
    of the rightmost root of the Padé-approximated characteristic function."""
    scene = load_scene(name)
    model = "smc_boundary" if scene.controller.kind == "smc" else "pd"
    loops = scene_terminated_loops(scene, model)
    assert {k: loop.stable for k, loop in loops.items()} == expect
    params = twoport_params(scene)
    h = scene.human
    z_h = (h.K_h, h.B_h) if h.kind == "impedance" else None
    for key, loop in loops.items():
        json.dumps(loop.to_json_dict())  # finite or null, never NaN in the report
        if expect[key] is None:
            assert not loop.located and "undetermined" in loop.summary()
            continue
        z_e = tuple(wall_operating_point(scene, model)[:4]) if key == "contact" else None
        pade = _pade_rightmost(characteristic_quasi_polynomial(params, model, z_e, z_h))
        assert (pade.real < 0) == expect[key]
        assert loop.rightmost[0] == pytest.approx(pade, rel=1e-8)


# ---------------------------------------------------------------------------
# analyze over a varying channel: one constant delay per direction (--delay)
# ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("choice", ["nominal", "mean", "max"])
def test_analyze_over_a_varying_channel_says_which_delay_and_what_it_does_not_prove(
        tmp_path, capsys, choice):
    from mj_teleop.scene.analysis import analysis_delays

    out = tmp_path / "an"
    assert _cli(["analyze", "contact_wall_jitter", "--out", str(out), "--points", "40",
                 "--delay", choice]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    scene = load_scene("contact_wall_jitter")
    T1, T2 = analysis_delays(scene, choice)
    assert f"[{choice} delay T1 = {T1:.4g} s, T2 = {T2:.4g} s" in line
    assert "absolute stability under a time-varying delay is not what it proves" in line
    info = json.loads((out / "stability.json").read_text())
    assert info["delay"] == {"choice": choice, "channel_varies": True, "T1": T1, "T2": T2}
    assert info["params"]["T1"] == T1 and info["params"]["T2"] == T2
    with np.load(out / "hybrid.npz") as z:  # the matrix is the one with those delays
        h = hybrid_matrix(1j * z["w"], twoport_params(scene).replace(T1=T1, T2=T2), "smc")
        np.testing.assert_array_equal(z["h11"], h[:, 0, 0])


@pytest.mark.slow
def test_analyze_defaults_to_the_max_delay_and_the_constant_channel_has_no_note(tmp_path,
                                                                               capsys):
    assert _cli(["analyze", "contact_wall_jitter", "--out", str(tmp_path / "j"),
                 "--points", "40"]) == 0
    assert "[max delay T1 = 1.099 s" in capsys.readouterr().out  # hand value: test_channel
    assert _cli(["analyze", "contact_wall", "--out", str(tmp_path / "c"), "--points", "40",
                 "--delay", "max"]) == 0
    text = capsys.readouterr().out
    assert "delay" not in text.splitlines()[0]
    info = json.loads((tmp_path / "c" / "stability.json").read_text())
    assert info["delay"]["channel_varies"] is False and info["delay"]["T1"] == 0.1


def test_analyze_mean_delay_of_a_pareto_without_a_mean_exits_2(tmp_path, capsys):
    out = tmp_path / "bad"
    assert _cli(["analyze", "contact_wall_jitter", "--out", str(out), "--points", "40",
                 "--set", "channel.shape=1.0", "--delay", "mean"]) == 2
    err = capsys.readouterr().err
    assert "channel.shape = 1.0" in err and "--delay max" in err
    assert not out.exists()
