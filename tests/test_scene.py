"""Scene files: loading, the TOML round trip, every error path, ticks, and the human profiles.

The expected values are written out by hand or read from the raw TOML with
``tomllib``, never taken from what the code under test prints.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mj_teleop.errors import SceneError
from mj_teleop.operator import profile_values
from mj_teleop.scene import (
    HumanConfig,
    NominalConfig,
    Scene,
    load_scene,
    load_trace,
    to_dict,
    to_toml,
)

# ---------------------------------------------------------------------------
# Shipped scenes and the round trip
# ---------------------------------------------------------------------------


def test_shipped_scenes_are_the_expected_ones(scenes_dir):
    # A scene that vanished (or a typo in its name) would silently shrink the parametrization.
    assert {p.stem for p in scenes_dir.glob("*.toml")} >= {"contact_wall", "free_motion",
                                                            "paper_table2"}


def test_shipped_scene_loads_with_the_values_in_the_file(shipped_scene):
    scene = load_scene(shipped_scene)
    assert scene.path == shipped_scene
    assert scene.name == shipped_scene.stem
    raw = tomllib.loads(shipped_scene.read_text(encoding="utf-8"))
    assert raw, "empty scene file"
    for section, table in raw.items():
        for key, value in table.items():
            got = getattr(getattr(scene, section), key)
            if isinstance(value, list):
                value = tuple(value)
            if section == "arms" and key in scene.arms.file_keys:  # resolved at load
                value = str((shipped_scene.parent / value).resolve())
            assert got == value, f"{section}.{key}: file says {value!r}, scene has {got!r}"
    # By bare name too (the CLI's ``mj-teleop run contact_wall``): the installed package's
    # copy, whose MJCF file (a user's pair's, resolved next to the scene file) is the
    # package's copy of the same bytes
    by_name = load_scene(shipped_scene.stem)
    keys = scene.arms.file_keys
    for key in keys:
        assert (Path(getattr(by_name.arms, key)).read_bytes()
                == Path(getattr(scene.arms, key)).read_bytes()), key
    if keys:
        by_name = by_name.replace(arms=dataclasses.replace(
            by_name.arms, **{k: getattr(scene.arms, k) for k in keys}))
    assert by_name == scene


def test_shipped_scene_round_trips(shipped_scene, tmp_path):
    scene = load_scene(shipped_scene)
    out = tmp_path / "again.toml"
    out.write_text(to_toml(scene), encoding="utf-8")
    again = load_scene(out)
    assert again == scene
    assert again.T1_ticks == scene.T1_ticks and again.T2_ticks == scene.T2_ticks


OVERRIDES = [
    "channel.T1=0.3",
    "channel.T2=0.007",
    "controller.kind=pd",  # a bare word is taken as a string
    "controller.K_m=12.5",
    "human.profile=multisine",
    "human.frequencies=[0.1, 0.35, 2]",
    "wall.enabled=false",
    "sim.seed=7",
    "plant.m_m=0.30000000000000004",  # needs the full repr to round-trip
    "controller.nominal={m_m=0.002, c_m=0.001, m_s=0.0015, c_s=0.003}",
]


def test_overrides_apply_and_round_trip(tmp_path, scenes_dir):
    scene = load_scene("contact_wall", OVERRIDES)
    raw = tomllib.loads((scenes_dir / "contact_wall.toml").read_text(encoding="utf-8"))
    assert scene.channel.T1 == 0.3 and scene.channel.T2 == 0.007
    assert scene.controller.kind == "pd" and scene.controller.K_m == 12.5
    assert scene.human.profile == "multisine"
    assert scene.human.frequencies == (0.1, 0.35, 2.0)
    assert scene.wall.enabled is False
    assert scene.sim.seed == 7
    assert scene.plant.m_m == 0.30000000000000004
    assert scene.controller.nominal == NominalConfig(m_m=0.002, c_m=0.001, m_s=0.0015, c_s=0.003)
    assert scene.nominal == scene.controller.nominal
    # Values not overridden keep the file's.
    assert scene.wall.stiffness == raw["wall"]["stiffness"]
    assert scene.human.value == raw["human"]["value"]

    text = to_toml(scene)
    assert "[controller.nominal]" in text
    out = tmp_path / "again.toml"
    out.write_text(text, encoding="utf-8")
    assert load_scene(out) == scene
    # ``Scene.with_overrides`` is the same as overriding at load.
    assert load_scene("contact_wall").with_overrides(OVERRIDES) == scene


def test_nominal_defaults_to_the_plant(write_scene):
    scene = load_scene(write_scene("""
        [plant]
        m_m = 0.003
        c_m = 0.004
        m_s = 0.0007
        c_s = 0.0
    """))
    assert scene.controller.nominal is None
    assert scene.nominal == NominalConfig(m_m=0.003, c_m=0.004, m_s=0.0007, c_s=0.0)
    assert "[controller.nominal]" not in to_toml(scene)


def test_trace_scene_round_trips_from_another_folder(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "push.csv").write_text("t,value\n0,0\n1,0.2\n", encoding="utf-8")
    src = tmp_path / "a" / "scene.toml"
    src.write_text('[human]\nprofile = "trace"\nfile = "push.csv"\n', encoding="utf-8")
    scene = load_scene(src)
    assert scene.trace_path() == tmp_path / "a" / "push.csv"
    # The written scene lives elsewhere (an --out folder): the trace must still resolve.
    out = tmp_path / "b" / "scene.toml"
    out.write_text(to_toml(scene), encoding="utf-8")
    again = load_scene(out)
    assert again.trace_path() == scene.trace_path()
    # The file is resolved once, at load (absolute), and written so: the copies are equal.
    assert scene.human.file == again.human.file == str(tmp_path / "a" / "push.csv")
    assert again.human == scene.human
    assert to_dict(again) == to_dict(scene)


# ---------------------------------------------------------------------------
# Error paths: each message names the file and the field
# ---------------------------------------------------------------------------

ERRORS = {
    "unknown key": ("[sim]\ndtt = 0.001\n", r"sim\.dtt.*did you mean 'sim\.dt'"),
    "unknown section": ("[wal]\nangle = 0.3\n", r"'wal'.*did you mean 'wall'"),
    "unknown controller key": ("[controller]\nK_1 = 0.1\n",
                               r"controller\.K_1.*did you mean 'controller\.K1'"),
    "unknown nominal key": ("[controller.nominal]\nm_m = 1.0\nc_m = 0.0\nm_s = 1.0\nc_s = 0.0\n"
                            "mm = 1.0\n", r"controller\.nominal\.mm"),
    "top-level key": ("dt = 0.001\n", r"unknown key 'dt'"),
    "string for a number": ('[plant]\nm_m = "heavy"\n', r"plant\.m_m = 'heavy': expected a number"),
    "bool for a number": ("[sim]\ndt = true\n", r"sim\.dt = True: expected a number"),
    "number for a bool": ("[wall]\nenabled = 1\n", r"wall\.enabled = 1: expected true or false"),
    "float for an int": ("[sim]\nseed = 1.5\n", r"sim\.seed = 1\.5: expected a whole number"),
    "number for a string": ("[controller]\nkind = 3\n", r"controller\.kind = 3: expected a string"),
    "string for a list": ('[human]\nfrequencies = "1, 2"\n',
                          r"human\.frequencies.*expected a list of numbers"),
    "infinite number": ("[wall]\nstiffness = inf\n", r"wall\.stiffness = inf: expected a finite"),
    "nan": ("[controller]\nK1 = nan\n", r"controller\.K1 = nan: expected a finite"),
    "section not a table": ("sim = 3\n", r"\[sim\] must be a table"),
    "negative T1": ("[channel]\nT1 = -0.1\n", r"channel\.T1 = -0\.1: a delay must be >= 0"),
    "negative T2": ("[channel]\nT2 = -0.001\n", r"channel\.T2 = -0\.001: a delay must be >= 0"),
    "T1 not whole ticks": ("[sim]\ndt = 0.001\n[channel]\nT1 = 0.0005\n",
                           r"channel\.T1 = 0\.0005: must be a whole number of sim\.dt"),
    "T2 not whole ticks": ("[sim]\ndt = 0.002\n[channel]\nT1 = 0.5\nT2 = 0.003\n",
                           r"channel\.T2 = 0\.003: must be a whole number of sim\.dt"),
    "theta_m = 1": ("[controller]\ntheta_m = 1.0\n",
                    r"controller\.theta_m = 1\.0: must be in \[0, 1\)"),
    "theta_s = -0.1": ("[controller]\ntheta_s = -0.1\n", r"controller\.theta_s = -0\.1"),
    "m_m = 0": ("[plant]\nm_m = 0.0\n", r"plant\.m_m = 0\.0: must be > 0"),
    "m_s < 0": ("[plant]\nm_s = -0.001\n", r"plant\.m_s = -0\.001: must be > 0"),
    "c_m < 0": ("[plant]\nc_m = -0.001\n", r"plant\.c_m = -0\.001: must be >= 0"),
    "nominal m = 0": ("[controller.nominal]\nm_m = 0.0\nc_m = 0.0\nm_s = 1.0\nc_s = 0.0\n",
                      r"controller\.nominal\.m_m = 0\.0: must be > 0"),
    "link_length = 0": ("[plant]\nlink_length = 0.0\n", r"plant\.link_length = 0\.0: must be > 0"),
    "L_h = 0": ("[controller]\nL_h = 0.0\n", r"controller\.L_h = 0\.0: must be > 0"),
    "L_e < 0": ("[controller]\nL_e = -12.0\n", r"controller\.L_e = -12\.0: must be > 0"),
    "phi = 0": ("[controller]\nphi = 0.0\n", r"controller\.phi = 0\.0: must be > 0"),
    "dt = 0": ("[sim]\ndt = 0.0\n", r"sim\.dt = 0\.0: must be > 0"),
    "dt < 0": ("[sim]\ndt = -0.001\n", r"sim\.dt = -0\.001: must be > 0"),
    "duration not whole": ("[sim]\ndt = 0.001\nduration = 1.0005\n",
                           r"sim\.duration = 1\.0005: must be a whole number of sim\.dt"),
    "duration = 0": ("[sim]\nduration = 0.0\n", r"sim\.duration = 0\.0: must be > 0"),
    "controller kind": ('[controller]\nkind = "lqr"\n', r"controller\.kind = 'lqr'.*smc, pd"),
    "human kind": ('[human]\nkind = "robot"\n', r"human\.kind = 'robot'.*force, impedance"),
    "profile": ('[human]\nprofile = "sinus"\n',
                r"human\.profile = 'sinus'.*constant, step, ramp, sine, multisine, chirp, trace"
                r".*did you mean 'sine'"),
    "impedance without K_h": ('[human]\nkind = "impedance"\n', r"human\.K_h = 0\.0"),
    "empty multisine": ('[human]\nprofile = "multisine"\n', r"human\.frequencies = \[\]"),
    "nominal not a table": ("[controller]\nnominal = 1.0\n",
                            r"\[controller\.nominal\] must be a table"),
    "wall angle": ("[wall]\nangle = 0.0\n", r"wall\.angle = 0\.0: must be > 0"),
    "wall stiffness": ("[wall]\nstiffness = -1.0\n", r"wall\.stiffness = -1\.0: must be > 0"),
}


@pytest.mark.parametrize("text, match", ERRORS.values(), ids=ERRORS.keys())
def test_bad_scene_is_refused_naming_file_and_field(write_scene, text, match):
    path = write_scene(text)
    with pytest.raises(SceneError, match=match) as exc:
        load_scene(path)
    assert str(path) in str(exc.value)
    assert isinstance(exc.value, ValueError)


TRACES = {
    "missing file": (None, r"human\.file = '[^']*nowhere\.csv': cannot read the trace"),
    "non-numeric row": ("t,value\n0,0\nabc,1\n", r"human\.file = .*: row 3: not numbers"),
    "one column": ("0,0\n1\n", r"human\.file = .*: row 2: expected two columns"),
    "times not increasing": ("0,0\n1,1\n1,2\n", r"human\.file = .*times must increase strictly "
                                                r"\(row 3"),
    "times decreasing": ("0,0\n2,1\n1,2\n", r"row 3 does not"),
    "non-finite": ("0,0\n1,nan\n", r"human\.file = .*row 2: non-finite"),
    "a single row": ("0,0\n", r"human\.file = .*at least two rows"),
    "not text": (b"\xff\xfe\x00\x01", r"human\.file = .*not a text CSV"),
}


@pytest.mark.parametrize("content, match", TRACES.values(), ids=TRACES.keys())
def test_bad_trace_is_refused_at_load(write_scene, tmp_path, content, match):
    name = "nowhere.csv"
    if content is not None:
        name = "trace.csv"
        target = tmp_path / name
        if isinstance(content, bytes):
            target.write_bytes(content)
        else:
            target.write_text(content, encoding="utf-8")
    path = write_scene(f'[human]\nprofile = "trace"\nfile = "{name}"\n')
    with pytest.raises(SceneError, match=match) as exc:
        load_scene(path)
    assert str(path) in str(exc.value)


def test_trace_with_a_byte_order_mark_keeps_its_first_row(tmp_path):
    csv = tmp_path / "excel.csv"
    csv.write_bytes(b"\xef\xbb\xbf0,0.5\n1,1\n2,0\n")
    t, v = load_trace(csv)
    np.testing.assert_array_equal(t, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(v, [0.5, 1.0, 0.0])


def test_trace_without_file_is_refused(write_scene):
    path = write_scene('[human]\nprofile = "trace"\n')
    with pytest.raises(SceneError, match=r"human\.file = '': a trace profile needs file") as exc:
        load_scene(path)
    assert str(path) in str(exc.value)


SET_ERRORS = {
    "no equals sign": ("sim.dt", r"--set 'sim\.dt': expected section\.key=value"),
    "no section": ("dt=0.001", r"--set 'dt=0\.001': expected section\.key=value"),
    "into a value": ("sim.dt.x=1", r"--set 'sim\.dt\.x=1': dt is not a table"),
    "into a section": ("sim.x.y=1", r"unknown key 'sim\.x'"),
    "unknown key": ("sim.dtt=0.001", r"sim\.dtt.*did you mean 'sim\.dt'"),
    "bare word for a number": ("sim.dt=fast", r"sim\.dt = 'fast': expected a number"),
    "empty value": ("channel.T1=", r"channel\.T1 = '': expected a number"),
    "bad delay": ("channel.T1=0.0005", r"channel\.T1 = 0\.0005: must be a whole number"),
}


@pytest.mark.parametrize("item, match", SET_ERRORS.values(), ids=SET_ERRORS.keys())
def test_bad_override_is_refused(write_scene, item, match):
    path = write_scene("[sim]\ndt = 0.001\n")
    with pytest.raises(SceneError, match=match) as exc:
        load_scene(path, [item])
    assert str(path) in str(exc.value)


def test_bad_override_on_a_scene_object_is_refused():
    scene = load_scene("contact_wall")
    with pytest.raises(SceneError, match=r"contact_wall\.toml.*sim\.dtt.*did you mean 'sim\.dt'"):
        scene.with_overrides(["sim.dtt=1"])


def test_missing_scene_files_are_refused(tmp_path, scenes_dir):
    missing = tmp_path / "missing.toml"
    with pytest.raises(SceneError, match=re.escape(f"{missing}: no such scene file")):
        load_scene(missing)
    choices = ", ".join(sorted(p.stem for p in scenes_dir.glob("*.toml")))
    with pytest.raises(SceneError, match=r"contact_wal: no such scene file.*"
                                         + re.escape(f"(shipped scenes: {choices})")):
        load_scene("contact_wal")


def test_invalid_toml_is_refused(write_scene):
    path = write_scene("[sim\ndt = 0.001\n")
    with pytest.raises(SceneError, match=re.escape(f"{path}: not valid TOML")):
        load_scene(path)


# ---------------------------------------------------------------------------
# Ticks
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("dt, T1, T2, ticks1, ticks2", [
    (0.001, 0.25, 0.25, 250, 250),
    (0.001, 0.3, 0.2, 300, 200),          # 0.3/0.001 = 299.99999999999994 in floats
    (0.001, 0.0, 0.007, 0, 7),
    (0.0005, 0.3, 0.5, 600, 1000),
    (0.002, 0.5, 0.004, 250, 2),
    (0.0001, 0.0003, 0.0007, 3, 7),      # 0.0003/0.0001 = 2.9999999999999996
    (0.001, 0.1 + 0.2, 1.0, 300, 1000),  # 0.30000000000000004
])
def test_delays_convert_to_whole_ticks(write_scene, dt, T1, T2, ticks1, ticks2):
    scene = load_scene(write_scene(f"[sim]\ndt = {dt!r}\nduration = 2.0\n"
                                   f"[channel]\nT1 = {T1!r}\nT2 = {T2!r}\n"))
    assert (scene.T1_ticks, scene.T2_ticks) == (ticks1, ticks2)
    assert type(scene.T1_ticks) is int and type(scene.T2_ticks) is int
    assert scene.sim.n_steps == round(2.0 / dt)


def test_default_scene_is_valid():
    scene = Scene()
    assert (scene.T1_ticks, scene.T2_ticks, scene.sim.n_steps) == (500, 500, 10000)


# ---------------------------------------------------------------------------
# Human profiles (operator.profile_values) against their closed forms
# ---------------------------------------------------------------------------

T = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.3, 2.0, 7.9, 8.0, 8.2, 8.5, 9.0, 12.0])


def test_constant_profile():
    h = HumanConfig(profile="constant", value=0.7)
    np.testing.assert_array_equal(profile_values(h, T), np.full(len(T), 0.7))


def test_step_profile():
    h = HumanConfig(profile="step", value=-0.2, t_start=0.75)
    expected = [0, 0, 0, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2, -0.2]
    np.testing.assert_array_equal(profile_values(h, T), expected)


def test_ramp_profile_push_hold_release():
    # 0 until 0.5, up to 0.3 over 0.5 s, held, down from 8.0 over 0.5 s, then 0.
    h = HumanConfig(profile="ramp", value=0.3, t_start=0.5, rise=0.5, t_stop=8.0)
    expected = [0, 0, 0, 0.15, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3 * 0.6, 0, 0, 0]
    np.testing.assert_allclose(profile_values(h, T), expected, rtol=0, atol=1e-15)


def test_ramp_profile_without_release():
    h = HumanConfig(profile="ramp", value=2.0, t_start=1.0, rise=2.0, t_stop=-1.0)
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.0, 100.0])
    np.testing.assert_allclose(profile_values(h, t), [0, 0, 0.5, 1.0, 2.0, 2.0], atol=1e-15)


def test_sine_profile():
    h = HumanConfig(profile="sine", amplitude=0.2, frequency=0.25, offset=0.05, phase=0.5)
    # frequency 0.25 Hz: a quarter period is 1 s.
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    ph = 0.5
    expected = 0.05 + 0.2 * np.array([math.sin(ph), math.cos(ph), -math.sin(ph), -math.cos(ph),
                                      math.sin(ph)])
    np.testing.assert_allclose(profile_values(h, t), expected, rtol=0, atol=1e-14)


def test_multisine_profile_is_reproducible_by_seed_and_has_only_its_frequencies():
    h = HumanConfig(profile="multisine", amplitude=0.1, frequencies=(0.5, 1.5, 4.0), offset=0.2)
    t = np.arange(4000) * 0.001  # 4 s: a whole number of periods of every component
    a = profile_values(h, t, seed=3)
    np.testing.assert_array_equal(a, profile_values(h, t, seed=3))
    b = profile_values(h, t, seed=4)
    assert np.max(np.abs(a - b)) > 0.01
    for x in (a, b):
        assert abs(x.mean() - 0.2) < 1e-12
        spectrum = np.abs(np.fft.rfft(x - 0.2)) * 2 / len(t)
        freqs = np.fft.rfftfreq(len(t), 0.001)
        lines = np.isin(np.round(freqs, 9), [0.5, 1.5, 4.0])
        np.testing.assert_allclose(spectrum[lines], 0.1, rtol=1e-9)
        assert spectrum[~lines].max() < 1e-9


def test_chirp_profile_starts_at_the_offset_and_sweeps_linearly():
    h = HumanConfig(profile="chirp", amplitude=0.3, f0=0.1, f1=2.1, t1=10.0, offset=-0.05)
    t = np.array([0.0, 0.7, 3.3, 5.0, 10.0])
    # Linear chirp from f0 to f1 over t1, starting at phase 0 (a sine):
    # phase(t) = 2 pi (f0 t + (f1 - f0) t^2 / (2 t1)).
    phase = 2 * np.pi * (0.1 * t + (2.1 - 0.1) * t ** 2 / (2 * 10.0))
    np.testing.assert_allclose(profile_values(h, t), -0.05 + 0.3 * np.sin(phase), atol=1e-12)
    assert profile_values(h, np.array([0.0]))[0] == pytest.approx(-0.05, abs=1e-15)


def test_trace_profile_interpolates_linearly_and_holds_the_ends(tmp_path):
    csv = tmp_path / "trace.csv"
    csv.write_text("time,torque\n0.0,0.0\n1.0,2.0\n\n3.0,-2.0\n3.5,-2.0\n", encoding="utf-8")
    trace = load_trace(csv)
    np.testing.assert_array_equal(trace[0], [0.0, 1.0, 3.0, 3.5])
    np.testing.assert_array_equal(trace[1], [0.0, 2.0, -2.0, -2.0])
    h = HumanConfig(profile="trace", file=str(csv))
    t = np.array([-1.0, 0.0, 0.25, 1.0, 1.5, 2.0, 2.75, 3.2, 10.0])
    expected = [0.0, 0.0, 0.5, 2.0, 1.0, 0.0, -1.5, -2.0, -2.0]
    np.testing.assert_allclose(profile_values(h, t, trace=trace), expected, atol=1e-15)


def test_a_typo_in_the_first_trace_row_is_an_error_not_a_header(tmp_path, write_scene):
    trace = tmp_path / "typo.csv"
    trace.write_text("O,0.5\n1,1\n2,0\n")
    path = write_scene(f'[human]\nprofile = "trace"\nfile = "{trace.name}"\n', "typo")
    with pytest.raises(SceneError, match=r"human\.file.*row 1"):
        load_scene(path)


def test_a_partial_nominal_takes_the_rest_from_the_plant(write_scene):
    """``--set controller.nominal.m_m=...`` alone: the unset nominal values are the true arm's."""
    scene = load_scene("contact_wall", ["controller.nominal.m_m=0.003"])
    p = scene.plant
    assert scene.nominal == NominalConfig(m_m=0.003, c_m=p.c_m, m_s=p.m_s, c_s=p.c_s)
    path = write_scene("[plant]\nc_s = 0.01\n[controller.nominal]\nm_s = 0.002\n")
    scene = load_scene(path)
    assert scene.nominal == NominalConfig(m_m=scene.plant.m_m, c_m=scene.plant.c_m,
                                          m_s=0.002, c_s=0.01)
    # Written whole, it loads back equal.
    again = write_scene(to_toml(scene), name="again.toml")
    assert load_scene(again) == scene
