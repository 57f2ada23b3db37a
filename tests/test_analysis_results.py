"""Results that save, draw and export themselves; the model registry; the analysis's edges.

References: the result's own arrays (to_frd must carry them exactly), the
files ``save`` writes read back, python-control's own ``bode_plot``, and the
documented limits (the Nyquist rate π/dt, the memory budget).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys

import numpy as np
import pytest

from mj_teleop.analysis import (
    INPUTS,
    OUTPUTS,
    TerminatedLoop,
    analyze_stability,
    combined_stable,
    frequency_grid,
    hybrid_matrix,
    linear_model,
    rational_hybrid,
    twoport,
)
from mj_teleop.analysis.models import rows_pd
from mj_teleop.errors import DependencyNotInstalled, SceneError
from mj_teleop.identify import Identification
from mj_teleop.scene import Scene, load_scene
from mj_teleop.scene.analysis import analyze_scene
from mj_teleop.scene.blocks import twoport_params

W = frequency_grid(1e-2, 1e2, 37)
PARAMS = twoport_params(Scene())


@pytest.fixture(scope="module")
def result():
    return analyze_stability(PARAMS, W, "smc")


def _identification() -> Identification:
    rng = np.random.default_rng(3)
    h = rng.normal(size=(6, 2, 2)) + 1j * rng.normal(size=(6, 2, 2))
    w = np.geomspace(0.1, 3.0, 6)
    return Identification(w=w, h_measured=h, h_model=hybrid_matrix(1j * w, PARAMS, "smc"),
                          coherence_a=np.full((6, 2), 0.999), coherence_b=np.full((6, 2), 0.999),
                          model="smc", max_sliding=0.1, params=PARAMS, scene_name="synthetic")


# -- frozen -------------------------------------------------------------------


def test_results_are_frozen(result):
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.model = "pd"
    with pytest.raises(dataclasses.FrozenInstanceError):
        _identification().model = "pd"


# -- to_frd -------------------------------------------------------------------


def _response(frd) -> np.ndarray:
    """The FRD's (outputs, inputs, frequencies) array: ``frdata`` (python-control 0.10.2),
    ``fresp`` before (0.10.1, the oldest supported)."""
    return frd.frdata if "frdata" in vars(frd) else frd.fresp


def test_stability_result_to_frd_carries_h_exactly_with_the_signal_names(result):
    frd = result.to_frd()
    assert list(frd.input_labels) == ["V_m", "F_e"] == list(INPUTS)
    assert list(frd.output_labels) == ["F_h", "-V_s"] == list(OUTPUTS)
    np.testing.assert_array_equal(frd.omega, result.w)
    for k, wk in enumerate(result.w):  # frd[i, j](jω_k) = h_{i+1, j+1}(jω_k), bit for bit
        np.testing.assert_array_equal(_response(frd)[:, :, k], result.h[k])
        np.testing.assert_array_equal(frd.eval(wk), result.h[k])


def test_identification_to_frd_carries_measured_and_model_h_exactly():
    ident = _identification()
    for which, h in (("measured", ident.h_measured), ("model", ident.h_model)):
        frd = ident.to_frd(which)
        assert list(frd.input_labels) == list(INPUTS)
        assert list(frd.output_labels) == list(OUTPUTS)
        np.testing.assert_array_equal(frd.omega, ident.w)
        np.testing.assert_array_equal(np.moveaxis(_response(frd), -1, 0), h)
    with pytest.raises(ValueError, match="which"):
        ident.to_frd("both")


def test_bode_plot_of_python_control_draws_the_export(result):
    import control
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)  # python-control lays out with the canvas's renderer
    axes = fig.subplots(4, 2, squeeze=False)  # (magnitude, phase) x 2 outputs, 2 inputs
    cplt = control.bode_plot(result.to_frd(), ax=axes)
    line = cplt.lines[0, 0][0]  # |h11| on the first axes
    np.testing.assert_allclose(line.get_ydata(), np.abs(result.h[:, 0, 0]), rtol=1e-12)


def test_to_frd_without_python_control_names_the_extra(result, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'mj-teleop\[export\]'"):
        result.to_frd()
    with pytest.raises(DependencyNotInstalled, match=r"mj-teleop\[export\]"):
        _identification().to_frd()


# -- save and plot ------------------------------------------------------------


def test_stability_result_saves_what_it_holds(result, tmp_path):
    paths = result.save(tmp_path / "r")
    assert [p.name for p in paths] == ["hybrid.npz", "stability.json"]
    with np.load(paths[0]) as z:
        np.testing.assert_array_equal(z["h12"], result.h[:, 0, 1])
        np.testing.assert_array_equal(z["eta"], result.eta)
        assert str(z["model"]) == "smc"
    assert json.loads(paths[1].read_text()) == json.loads(json.dumps(result.to_json_dict()))
    assert not list((tmp_path / "r").glob(".*"))  # no temporary file left


@pytest.mark.slow
def test_plots_draw_on_their_own_figure_not_pyplot(result):
    import matplotlib
    from matplotlib.figure import Figure

    backend = matplotlib.rcParams["backend"]
    pyplot_loaded = "matplotlib.pyplot" in sys.modules
    fig = result.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    np.testing.assert_array_equal(fig.axes[2].lines[0].get_ydata(), result.eta)
    given = Figure()
    assert result.plot(given) is given
    ident_fig = _identification().plot()
    assert len(ident_fig.axes) == 12
    assert matplotlib.rcParams["backend"] == backend  # no matplotlib.use
    assert ("matplotlib.pyplot" in sys.modules) == pyplot_loaded


# -- the registry -------------------------------------------------------------


def test_unknown_model_lists_the_registered_ones():
    with pytest.raises(SceneError, match=r"model = 'smc2'.*smc, smc_boundary, pd"):
        hybrid_matrix(1j, PARAMS, "smc2")
    with pytest.raises(SceneError, match="registered models"):
        linear_model("nope")


def test_a_registered_model_is_solved_without_edits_to_the_solver(linear_model_named):
    # The same rows under a new name give the same h, bit for bit; the solver
    # finds it by name.  A model without a closed form says so for its poles.
    linear_model_named("pd_again", rows_pd)
    s = 1j * W
    np.testing.assert_array_equal(hybrid_matrix(s, PARAMS, "pd_again"),
                                  hybrid_matrix(s, PARAMS, "pd"))
    # No closed form for the new name; Llewellyn's pole condition then comes from
    # its rows (analysis.generic) and gives pd's verdict.
    with pytest.raises(SceneError, match="no closed form"):
        rational_hybrid(PARAMS, "pd_again")
    again, pd = analyze_stability(PARAMS, W, "pd_again"), analyze_stability(PARAMS, W, "pd")
    assert again.absolutely_stable == pd.absolutely_stable
    assert again.reasons == pd.reasons and not again.undetermined
    # One registry: a name is one model, whichever architecture declared it first.
    with pytest.raises(ValueError, match="linear model 'pd_again' is already"):
        linear_model_named("pd_again", rows_pd, kind="another_kind")
    with pytest.raises(ValueError, match="linear model 'smc' is already 'smc'"):
        linear_model_named("smc", rows_pd)


def test_solving_in_chunks_changes_nothing(monkeypatch):
    s = 1j * frequency_grid(1e-3, 1e3, 101)
    whole = hybrid_matrix(s, PARAMS, "smc_boundary")
    monkeypatch.setattr(twoport, "SOLVE_CHUNK", 7)
    np.testing.assert_array_equal(hybrid_matrix(s, PARAMS, "smc_boundary"), whole)
    assert hybrid_matrix(s.reshape(1, 101), PARAMS, "smc").shape == (1, 101, 2, 2)


# -- the verdict on the scene's own loop is three-valued ----------------------


def _loop(stable: bool | None) -> TerminatedLoop:
    if stable is None:
        return TerminatedLoop("x", "smc", 4, 0, (), (), located=False)
    root = complex(-1.0 if stable else 1.0, 3.0)
    return TerminatedLoop("x", "smc", 0 if stable else 2, 0, () if stable else (root,), (root,))


@pytest.mark.parametrize(("verdicts", "expect"), [
    ((True, True), True), ((True, None), None), ((None, None), None),
    ((False, None), False), ((True, False), False)])
def test_combined_verdict_is_three_valued(verdicts, expect):
    assert [_loop(v).stable for v in verdicts] == list(verdicts)
    assert combined_stable(_loop(v) for v in verdicts) is expect


def test_stability_json_says_null_when_a_loop_is_undetermined():
    report = analyze_scene(load_scene("free_motion"), W)
    assert report.stable is True and report.to_json_dict()["stable"] is True
    undecided = dataclasses.replace(report, terminated={"free": _loop(None)})
    info = json.loads(json.dumps(undecided.to_json_dict()))
    assert info["stable"] is None and info["terminated_loop"]["stable"] is None
    unstable = dataclasses.replace(report, terminated={"contact": _loop(False),
                                                       "free": _loop(None)})
    assert unstable.to_json_dict()["stable"] is False


# -- the command's edges: band, size, names ----------------------------------


def _cli(argv):
    from mj_teleop.cli import main

    return main(argv)


@pytest.mark.parametrize(("argv", "match"), [
    (["--w-max", "5000"], r"--w-max = 5000.0: above what sim.dt resolves; accepted: "
                          r"0 < --w-min < --w-max <= 3141.59 rad/s"),
    (["--w-max", "100", "--set", "sim.dt=0.05"], r"--w-max = 100.0: .*<= 62.8319 rad/s"),
    (["--w-min", "nan"], r"--w-min = nan"),
    (["--w-max", "inf"], r"--w-max = inf"),
    (["--w-min", "-1"], r"--w-min = -1.0"),
    (["--points", "1.5"], r"--points"),
    (["--points", str(10**13)], r"--points = 10000000000000: .* GiB.*use --points <= \d+"),
    (["--map", "--map-points", str(10**7)], r"--map-points = 10000000: .* GiB.*"
                                            r"use --map-points <= \d+"),
])
def test_analyze_refuses_bands_and_sizes_naming_the_flag(tmp_path, capsys, argv, match):
    import re

    out = tmp_path / "bad"
    assert _cli(["analyze", "free_motion", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert "w_max" not in err and "w_min" not in err  # the flags, not the library's names
    assert not out.exists()


@pytest.mark.parametrize(("argv", "match"), [
    (["--w-max", "4000"], r"--w-max = 4000.0: above what sim.dt resolves; .*< 3141.59 rad/s"),
    # 2π/0.5 s is an even number of ticks: a w_max just below π/dt rounds to the π/dt line
    (["--w-min", "0.5", "--w-max", repr(math.nextafter(math.pi / 1e-3, 0))],
     r"--w-max = 3141.59265358979\d*: the top multisine line"),
    (["--w-min", "inf"], r"--w-min = inf"),
    (["--w-max", "nan"], r"--w-max = nan"),
    (["--w-min", "1e-9"], r"--w-min = 1e-09 rad/s, --periods = 3: .* GiB.*raise --w-min"),
    (["--lines", "1"], r"--lines = 1"),
    (["--lines", str(10**12)], r"--lines = 1000000000000: more than the 62832 harmonics"),
    (["--periods", str(10**9)], r"--periods = 1000000000: .* GiB.*lower --periods or --lines"),
    (["--amplitude", "inf"], r"--amplitude"),
])
def test_identify_refuses_bands_and_sizes_naming_the_flag(tmp_path, capsys, argv, match):
    import re

    out = tmp_path / "bad"
    assert _cli(["identify", "free_motion", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert not out.exists()


def test_band_at_the_nyquist_rate_is_accepted():
    # The edge itself: π/dt is resolved by the grid (analyze), so it is accepted.
    w = frequency_grid(1.0, math.pi / 1e-3, 3, dt=1e-3)
    assert w[-1] == pytest.approx(math.pi / 1e-3, rel=1e-12)


def test_importing_the_analysis_loads_no_mujoco_matplotlib_or_control():
    import subprocess

    code = ("import sys, mj_teleop.analysis, mj_teleop.cli.analyze; "
            "bad = [m for m in ('mujoco', 'matplotlib', 'control', 'pandas', 'xarray') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_analyze_says_an_architecture_has_no_linear_model(tmp_path, capsys):
    from mj_teleop import controllers
    from mj_teleop.controllers import pd

    controllers.register(controllers.ControllerSpec("pd_no_model", pd.SPEC.make))
    try:
        out = tmp_path / "none"
        assert _cli(["analyze", "free_motion", "--out", str(out),
                     "--set", 'controller.kind="pd_no_model"']) == 2
        err = capsys.readouterr().err
        assert "controller.kind = 'pd_no_model': this architecture has no linear model" in err
        assert "--model one of smc, smc_boundary, pd" in err
        assert not out.exists()
    finally:
        controllers.unregister("pd_no_model")


@pytest.mark.slow
def test_analyze_writes_null_when_the_own_loop_is_undetermined(tmp_path, monkeypatch):
    # paper_table2's loops are undetermined (test_analysis.py checks that, 40 s);
    # here the command's plumbing from such loops to stability.json, in 1 s.
    from mj_teleop.analysis import report

    monkeypatch.setattr(report, "terminated_loops",
                        lambda params, loads, model: {"contact": _loop(None),
                                                      "free": _loop(True)})
    out = tmp_path / "null"
    assert _cli(["analyze", "contact_wall", "--out", str(out), "--points", "20"]) == 0
    info = json.loads((out / "stability.json").read_text())
    # the closed form's verdict null; the scene's is MuJoCo's, which the run's rest gives
    assert info["terminated_loop"]["stable"] is None
    assert info["terminated_loop"]["free"]["stable"] is True
    assert '"stable": null' in (out / "stability.json").read_text()
    assert info["stable"] is True and info["stable_from"] == "sampled"
    # where MuJoCo's linearised loop gives no verdict, the scene's is the closed form's
    from mj_teleop import jointed_analysis

    monkeypatch.setattr(jointed_analysis, "own_loop", lambda scene, at=None, progress=None:
                        jointed_analysis.OwnLoop(jointed_analysis.JointedVerdict(
                            (), None, reason="a reason")))
    out = tmp_path / "none"
    assert _cli(["analyze", "contact_wall", "--out", str(out), "--points", "20"]) == 0
    info = json.loads((out / "stability.json").read_text())
    assert info["stable"] is None and info["stable_from"] == "closed form"
    assert info["own_loop"]["grows"] is None and info["own_loop"]["reason"] == "a reason"
