"""MuJoCo against the analysis: hybrid parameters identified from runs vs section 4.

Short runs (two analysed periods of the 0.05 rad/s fundamental) with a
multisine small enough to keep the switching term inside its boundary layer.
The acceptance bound: at every line over 0.05-5 rad/s the coherence exceeds
0.99 and the magnitude is within 1 dB and the phase within 5 degrees of the
analytic h11, h21, h12 and h22.
"""

import json
import math

import numpy as np
import pytest

import mj_teleop as mt
from mj_teleop.cli import main
from mj_teleop.identify import identify, multisine_lines


@pytest.mark.slow
@pytest.mark.parametrize("kind, model", [("smc", "smc"), ("smc", "smc_boundary"), ("pd", "pd")])
def test_identified_h11_h21_match_the_analysis(kind, model, agrees_with_model):
    scene = mt.load_scene("contact_wall", [f"controller.kind={kind}"])
    result = identify(scene, model=model, w_min=0.05, w_max=5.0, n_lines=15, periods=2)
    assert result.w[0] == pytest.approx(0.05, rel=1e-3)
    assert result.w[-1] == pytest.approx(5.0, rel=1e-2)
    if kind == "smc":  # linear: the switching never left its boundary layer
        assert result.max_sliding < 1.0
    else:  # pd has no sliding variable: nothing to report
        assert math.isnan(result.max_sliding)
    # Every line coherent (> 0.99) and within the bound, for h11, h21 (experiment A)
    # and h12, h22 (A and B): one good line cannot carry the check.
    agrees_with_model(result)


@pytest.mark.slow
def test_identification_distinguishes_the_controllers():
    """The comparison can fail: smc measured against the pd model is far off."""
    scene = mt.load_scene("contact_wall", ["controller.kind=smc"])
    result = identify(scene, model="pd", w_min=0.05, w_max=5.0, n_lines=6, periods=2)
    mask, db, _ = result.errors(0, 0)
    assert np.abs(db[mask]).max() > 3.0  # h11 differs by 1/(1 - θ) = 2.5: ~8 dB


@pytest.mark.slow
def test_identify_command_writes_its_report(tmp_path):
    out = tmp_path / "id"
    code = main(["identify", "contact_wall", "--out", str(out), "--lines", "5",
                 "--periods", "2", "--w-min", "0.2", "--w-max", "2"])
    assert code == 0
    summary = json.loads((out / "identify.json").read_text())
    assert summary["h11"]["lines_used"] >= 4
    with np.load(out / "identify.npz") as z:
        assert z["h_measured"].shape == (len(z["w"]), 2, 2)
        w = z["w"]
    assert (out / "identify.png").stat().st_size > 10_000
    # The report's lines are the multisine's, harmonics of one whole-tick period.
    scene = mt.load_scene("contact_wall")
    period, k = multisine_lines(0.2, 2.0, 5, scene.sim.dt)
    np.testing.assert_allclose(w, 2 * np.pi * k / period, rtol=1e-12)


@pytest.mark.parametrize("argv, field", [
    (["--w-min", "5", "--w-max", "1"], "w-min"),
    (["--lines", "1"], "lines"),
    (["--periods", "1"], "periods"),
    (["--amplitude", "0"], "amplitude"),
])
def test_identify_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, field):
    out = tmp_path / "id"
    assert main(["identify", "--out", str(out), *argv]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


def test_the_nyquist_messages_name_the_control_tick_when_it_is_set(tmp_path, capsys):
    # With sim.control_dt the profile and the identification sample at the tick, not at
    # sim.dt: the refusal names the key the limit comes from.
    from mj_teleop.errors import SceneError

    with pytest.raises(SceneError, match=r"sim.control_dt = 0.005 s.*1/\(2 x sim.control_dt\)"):
        mt.load_scene("contact_wall", ["sim.control_dt=0.005", "human.profile=sine",
                                       "human.frequency=150"])
    scene = mt.load_scene("contact_wall", ["sim.control_dt=0.005"])
    with pytest.raises(SceneError, match=r"pi/sim.control_dt, sim.control_dt = 0.005 s"):
        identify(scene, w_min=1.0, w_max=700.0)
    out = tmp_path / "an"
    assert main(["analyze", "contact_wall", "--set", "sim.control_dt=0.005", "--w-max", "700",
                 "--out", str(out)]) == 2
    assert "above what sim.control_dt resolves" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_scene_that_keeps_every_other_tick_is_identified_as_one_that_keeps_all():
    # The experiments keep every tick whatever sim.log_every says: their spectra are at
    # the tick's rate (kept at every other tick, h22 was 56 dB off).
    scene = mt.load_scene("contact_wall")
    kw = dict(n_lines=3, periods=1, w_min=1.0)
    every = identify(scene, **kw)
    other = identify(scene.with_overrides(["sim.log_every=2"]), **kw)
    np.testing.assert_array_equal(other.h_measured, every.h_measured)


def test_identify_refuses_a_growing_free_loop_of_the_paper_pair_before_any_run(monkeypatch):
    # free_motion with T1 = T2 = 0.25 s: the delayed coupling grows in free motion
    # (+0.0133 1/s in the n = 1 pair's sampled map), a factor of 813 over the default
    # band's 502.656 s experiment; refused before either experiment runs
    import mj_teleop as mt
    from mj_teleop import identify as module
    from mj_teleop.errors import SceneError

    def no_run(*args, **kwargs):
        raise AssertionError("an experiment ran")

    monkeypatch.setattr(module.simulate, "run", no_run)
    scene = mt.load_scene("free_motion", ["channel.T1=0.25", "channel.T2=0.25"])
    with pytest.raises(SceneError, match=r"free_motion\.toml: identify's experiments .* "
                                         r"rightmost root is \+0\.0133 1/s, a factor of 8\d\d "
                                         r"over each 502\.656 s experiment"):
        module.identify(scene)


@pytest.mark.parametrize("scene", ["contact_wall", "planar2_wall"])
def test_identify_reports_its_progress_over_every_experiment(scene):
    # issue 30: identify ran minutes with no progress; its bar runs over every experiment
    # (two; two a joint on arms), up and to the end
    import mj_teleop as mt
    from mj_teleop import identify as module

    calls = []
    s = mt.load_scene(scene, [] if scene == "contact_wall" else  # planar2: a free loop
                      ["controller.K_m=10", "controller.K_s=10"])   # that decays
    module.identify(s, None, 4.0, 8.0, 2, 2, progress=lambda d, t: calls.append((d, t)))
    total = calls[-1][1]
    experiments = 2 * (1 if scene == "contact_wall" else 2)
    assert total % experiments == 0 and calls[-1] == (total, total)
    assert {t for _, t in calls} == {total}
    assert all(a < b for (a, _), (b, _) in zip(calls, calls[1:], strict=False))
