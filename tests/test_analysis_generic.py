"""The generic rows path of the analysis (mj_teleop.analysis.generic) against independent math.

References: the closed form (``terminated.characteristic_quasi_polynomial``,
``twoport.hybrid_poles``) on the models that have one, a four-channel loop
without delay worked by hand, MuJoCo's contact oscillation for
four_channel, and the analyze command on four_channel and wave.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.polynomial import Polynomial

import mj_teleop as mt
from mj_teleop.analysis import (
    MODELS,
    TwoPortParams,
    characteristic_quasi_polynomial,
    count_rhp_roots,
    generic,
    hybrid_poles,
    rightmost_roots,
)
from mj_teleop.metrics import oscillation_growth_rate
from mj_teleop.scene import Scene, load_scene
from mj_teleop.scene.analysis import scene_terminated_loops
from mj_teleop.scene.blocks import twoport_params

CONTACT = twoport_params(load_scene("contact_wall"))
# Everything different on the two sides, nominal != true, T1 != T2 (test_analysis.ASYM).
ASYM = TwoPortParams(
    m_m=0.002, c_m=0.003, m_s=0.0015, c_s=0.001,
    mh_m=0.0025, ch_m=0.001, mh_s=0.001, ch_s=0.004,
    K_m=3.0, B_m=0.7, K_s=1.5, B_s=0.3, L_h=12.0, L_e=30.0,
    theta_m=0.6, theta_s=0.3, T1=0.2, T2=0.35, kappa_m=80.0, kappa_s=150.0,
)
WALL = (0.05, 1.0, 100.0, 0.1)  # (M kg, b N·s/m, k N/m, lever m): Z_e = ℓ²(M s + b + k/s)
STIFF_WALL = (0.01, 0.5, 2000.0, 0.1)


def _close(a: complex, roots: list[complex], rtol: float = 1e-6) -> bool:
    return min(abs(a - b) for b in roots) <= rtol * max(1.0, abs(a))


# -- against the closed form ----------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(("params", "z_e", "z_h"), [
    (CONTACT, None, None),
    (CONTACT.replace(T1=0.25, T2=0.25), WALL, None),
    (ASYM, WALL, (2.0, 0.05)),
    (ASYM.replace(T1=0.05), STIFF_WALL, None),
], ids=["contact_wall-free", "T0.25-wall", "asym-wall-impedance", "asym-stiff-wall"])
def test_terminated_loop_matches_the_closed_form(model, params, z_e, z_h):
    closed = characteristic_quasi_polynomial(params, model, z_e, z_h)
    fitted = generic.generic_characteristic_quasi_polynomial(params, model, z_e, z_h)
    assert fitted.delays == closed.delays
    n_closed = count_rhp_roots(closed)
    assert count_rhp_roots(fitted) == n_closed
    want = rightmost_roots(closed, 2, at_least=n_closed[0])
    got = rightmost_roots(fitted, 2, at_least=n_closed[0])
    assert want and all(_close(r, got) for r in want), (want, got)


@pytest.mark.parametrize(("model", "params"), [
    ("pd", CONTACT.replace(c_s=-500.0)),            # h11, h22: the slave's quadratic roots
    ("pd", CONTACT.replace(K_s=0.0)),               # h11: a simple pole at 0, residue > 0
    ("pd", CONTACT.replace(K_m=-10.0, K_s=0.0, B_s=0.0)),  # ... with residue < 0
    ("smc", ASYM.replace(c_s=-0.5)),
    ("smc_boundary", ASYM.replace(c_s=-0.5)),
    ("smc_boundary", ASYM.replace(mh_s=0.01, ch_s=-0.2)),  # a nominal mismatch
    ("smc", ASYM),                                   # none
])
def test_poles_in_the_closed_right_half_plane_match_the_closed_form(model, params):
    want = [q for q in hybrid_poles(params, model) if q.s.real >= -1e-9 * max(1, abs(q.s))]
    got = generic.generic_hybrid_poles(params, model)
    key = sorted((q.function, q.order) for q in want)
    assert sorted((q.function, q.order) for q in got) == key
    for q in want:
        match = [g for g in got if g.function == q.function and g.order == q.order
                 and abs(g.s - q.s) <= 1e-6 * max(1.0, abs(q.s))]
        assert match, (q, got)
        if q.residue is not None:
            assert match[0].residue == pytest.approx(q.residue, rel=1e-6)


# -- worked by hand ---------------------------------------------------------------


def test_four_channel_without_delay_has_the_roots_worked_by_hand():
    # Defaults C1 = ... = C4 = 1, C5 = C6 = 0, nominal = true, T1 = T2 = 0, a torque
    # source (F_h = 0).  The observers' errors decay alone: (s + L_h) F̂_h = L_h F_h = 0,
    # and free motion F_e = 0 gives (s + L_e) F̂_e = 0.  The arms then obey
    #   (Z_m + C_m) V_m = C_m V_s,   (Z_s + C_s) V_s = C_s V_m,
    # so, times s², a b - (K_m + B_m s)(K_s + B_s s) = 0 with a = m_m s² + (c_m + B_m) s
    # + K_m, b likewise: a root at 0 (K_m K_s - K_m K_s), stripped, and three others.
    p = CONTACT.replace(T1=0.0, T2=0.0, K_s=1.3, B_s=0.2, L_e=30.0)
    a = Polynomial([p.K_m, p.c_m + p.B_m, p.m_m])
    b = Polynomial([p.K_s, p.c_s + p.B_s, p.m_s])
    arms = (a * b - Polynomial([p.K_m, p.B_m]) * Polynomial([p.K_s, p.B_s])).coef[1:]
    free = generic.generic_characteristic_quasi_polynomial(p, "four_channel")
    assert free.delays == (0.0,)
    want = np.sort_complex(np.concatenate([Polynomial(arms).roots(), [-p.L_h, -p.L_e]]))
    np.testing.assert_allclose(np.sort_complex(free.polys[0].roots()), want, rtol=1e-9)
    # Against the wall F_e = Z_e V_s, F̂_e = G_e Z_e V_s: the master's C2 F̂_e stays,
    #   (Z_m + C_m) V_m = (C_m - G_e Z_e) V_s,  (Z_s + C_s + Z_e) V_s = C_s V_m,
    # times s² (s + L_e): (s + L_e) a b' - (K_s + B_s s)[(s + L_e)(K_m + B_m s)
    # - L_e w], w = ℓ² (M s² + b_w s + k), b' = b + w; and F̂_h's -L_h.
    mass, damping, stiffness, lever = WALL
    w = lever**2 * Polynomial([stiffness, damping, mass])
    sl = Polynomial([p.L_e, 1.0])
    char = sl * a * (b + w) - Polynomial([p.K_s, p.B_s]) * (
        sl * Polynomial([p.K_m, p.B_m]) - p.L_e * w)
    contact = generic.generic_characteristic_quasi_polynomial(p, "four_channel", WALL)
    want = np.sort_complex(np.concatenate([char.roots(), [-p.L_h]]))
    np.testing.assert_allclose(np.sort_complex(contact.polys[0].roots()), want, rtol=1e-9)


def test_a_fit_that_does_not_reproduce_its_rows_is_refused(linear_model_named):
    # Rows with a pole they do not declare (a filter at -7): not a polynomial once
    # 0, -L_h, -L_e are cleared, so ArithmeticError (undetermined), never a wrong fit.
    from mj_teleop.analysis import terminated_roots
    from mj_teleop.controllers.pd import rows_pd

    def rows(s, p):
        M, R, i_fh, i_vs = rows_pd(s, p)
        M[:, 1, i_vs] += 1.0 / (s + 7.0)
        return M, R, i_fh, i_vs

    linear_model_named("pd_filtered", rows)
    with pytest.raises(ArithmeticError, match=r"rows\.poles"):
        generic.generic_characteristic_quasi_polynomial(CONTACT, "pd_filtered")
    loop = terminated_roots(CONTACT, "pd_filtered")
    assert loop.stable is None and "rows.poles" in loop.reason
    rows.poles = lambda p: [-7.0]  # declared: the fit now reproduces the rows
    qp = generic.generic_characteristic_quasi_polynomial(CONTACT, "pd_filtered")
    assert qp.delays == (0.0, CONTACT.T1 + CONTACT.T2)
    assert terminated_roots(CONTACT, "pd_filtered").stable is not None


@pytest.mark.slow
def test_wave_without_its_filter_is_neutral_and_undetermined():
    # The waves' reflection at each arm tends to -1 at high frequency: a delayed
    # term of full degree, root chains approaching the axis.  Not counted: None.
    scene = load_scene("contact_wall", ['controller.kind="wave"'])
    loops = scene_terminated_loops(scene)
    assert all(loop.stable is None and "neutral" in loop.reason for loop in loops.values())
    filtered = load_scene("contact_wall", ['controller.kind="wave"',
                                           "controller.filter_cutoff=20"])
    assert all(loop.stable is True for loop in scene_terminated_loops(filtered).values())


# -- against MuJoCo --------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("T", "stable"), [(0.1, True), (0.2, False)])
def test_four_channel_contact_grows_or_decays_as_its_roots_say(T, stable):
    # contact_wall, push held, a 1 N·s/m wall: four_channel's contact mode decays at
    # T = 0.1 s (-0.059/s predicted) and grows at 0.2 s (+0.025/s).  The simulated rate
    # (metrics' swing fit over the last 40 s) agrees in sign and within 0.01/s (the
    # O(dt) error of 1 ms steps is about 0.007/s, README).
    scene = load_scene("contact_wall", [f"channel.T1={T}", f"channel.T2={T}",
                                        "wall.damping=1", "human.t_stop=-1",
                                        "sim.duration=60", 'controller.kind="four_channel"'])
    loop = scene_terminated_loops(scene)["contact"]
    assert loop.stable is stable
    traj = mt.run(scene)
    c = traj.columns
    keep = c["t"] >= 20.0
    assert c["contact"][keep].all()
    rate = oscillation_growth_rate(c["t"][keep], c["x_s"][keep])
    assert (rate < 0) == stable
    assert rate == pytest.approx(loop.growth_rate, abs=0.01)


@pytest.mark.slow
def test_filtered_wave_contact_decays_at_its_roots_rate():
    # wave, filter_cutoff 20 rad/s (retarded, so decided): contact_wall's held push
    # decays at -0.61/s, 3.16 rad/s predicted; simulated -0.52/s over 2-12 s (the
    # model leaves out the tick by which each wave leaves: wave.py).
    scene = load_scene("contact_wall", ["human.t_stop=-1", "sim.duration=12",
                                        'controller.kind="wave"', "controller.filter_cutoff=20"])
    loop = scene_terminated_loops(scene)["contact"]
    assert loop.stable is True
    c = mt.run(scene).columns
    keep = c["t"] > 2.0
    assert c["contact"][keep].all()
    rate = oscillation_growth_rate(c["t"][keep], c["x_s"][keep])
    assert rate == pytest.approx(loop.growth_rate, rel=0.25)


@pytest.mark.slow
@pytest.mark.parametrize("options", [["controller.local=pd"],
                                     ["controller.local=pd", "controller.force=observer"]])
def test_wave_over_a_pd_loop_decays_at_its_roots_rate(options):
    # The wave options' rows (a PD toward the decoded position, the observer's estimate
    # as F) through the generic path: -0.81/s and -0.51/s predicted; MuJoCo's held
    # contact decays at -0.83/s and -0.49/s over the last third of 30 s (the contact
    # metric; the decay is fast against the 2.5 s period, so the early swings mix modes).
    from mj_teleop import metrics

    scene = load_scene("contact_wall", ["human.t_stop=-1", "sim.duration=30",
                                        'controller.kind="wave"', "controller.filter_cutoff=20",
                                        *options])
    loop = scene_terminated_loops(scene)["contact"]
    assert loop.stable is True
    traj = mt.run(scene)
    assert traj.contact[traj.t > 2.0].all()
    m = metrics.compute(traj)
    assert m["contact_settles"] is True
    assert m["contact_growth_rate"] == pytest.approx(loop.growth_rate, rel=0.1)


# -- the command ------------------------------------------------------------------


def _cli(argv):
    from mj_teleop.cli import main

    return main(argv)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "stable"), [("four_channel", True), ("wave", True)])
def test_analyze_reports_a_rows_only_architecture(tmp_path, capsys, kind, stable):
    out = tmp_path / kind
    assert _cli(["analyze", "contact_wall", "--out", str(out), "--points", "60",
                 "--set", f'controller.kind="{kind}"']) == 0
    text = capsys.readouterr().out
    assert f"contact_wall ({kind})" in text and "this scene's own loop" in text
    info = json.loads((out / "stability.json").read_text())
    # the scene's own loop is MuJoCo's (the sampled map where the run rests); wave's
    # closed form is neutral (below), its sampled loop at the tick is not
    assert info["model"] == kind and info["stable"] is stable
    assert info["stable_from"] == "sampled" and info["own_loop"]["grows"] is False
    assert set(info["terminated_loop"]) == {"stable", "contact", "free"}
    for name in ("hybrid.npz", "llewellyn.png", "transparency.png"):
        assert (out / name).stat().st_size > 0
    if kind == "wave":  # neutral, so neither its poles nor its closed form are decided
        assert info["absolutely_stable"] is None and info["undetermined"]
        assert "undetermined" in text and "neutral" in text
        assert info["terminated_loop"]["contact"]["rhp_count"] is None
        assert info["terminated_loop"]["stable"] is None
    else:
        assert info["terminated_loop"]["contact"]["growth_rate"] < 0


def test_analyze_still_refuses_an_architecture_without_rows(tmp_path, capsys):
    out = tmp_path / "tdpa"
    assert _cli(["analyze", "contact_wall", "--out", str(out),
                 "--set", 'controller.kind="tdpa"']) == 2
    assert "controller.kind = 'tdpa': this architecture has no linear model" in \
        capsys.readouterr().err
    assert not out.exists()


def test_default_params_are_untouched_by_the_delay_symbols():
    assert twoport_params(Scene()).delay_terms is None


@pytest.mark.slow
def test_a_registered_model_gets_its_own_loop_from_its_rows(linear_model_named):
    # pd's rows under a new name have no closed form: the generic path gives pd's loop.
    from mj_teleop.analysis import terminated_roots
    from mj_teleop.controllers.pd import rows_pd

    linear_model_named("pd_rows_only", rows_pd)
    got = terminated_roots(CONTACT, "pd_rows_only", WALL, n_rightmost=2)
    want = terminated_roots(CONTACT, "pd", WALL, n_rightmost=2)
    assert (got.rhp_count, got.stable) == (want.rhp_count, want.stable)
    assert got.growth_rate == pytest.approx(want.growth_rate, rel=1e-6)
    assert got.frequency == pytest.approx(want.frequency, rel=1e-9)
