"""Values a scene may not hold (issue 28, class 1 and the scene items of class 6).

A direction is divided by its length: [1e-200, 0, 0]'s squared length underflows to 0,
the wall's pose became NaN and MuJoCo crashed (SIGSEGV, the lock and temporary folder
left behind); a tiny push gave NaN torques.  Every direction is now refused at load
below ``MIN_DIRECTION_LENGTH``, every number of a user's MJCF must be finite, and its
joints' damping (armature, dry friction, stiffness) not negative.  Keys the arms with many
joints do not read ([plant], [controller.nominal], wall.angle) are refused when set, a
``q0`` outside a limited joint's range too, and the loaders refuse what is not theirs.

Each CLI case checks the exit code, the message (file, key, value, what is accepted) and
that the working folder is as it was, byte for byte (tests/test_bad_input.py's helpers).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_bad_input import Case, _fill, run_cli, scene_text, snapshot

import mj_teleop as mt
from mj_teleop.errors import ArgumentError, SceneError
from mj_teleop.plant.params import MIN_DIRECTION_LENGTH, MIN_FRICTION
from mj_teleop.scene import from_dict, to_dict, to_toml

ROOT = Path(__file__).resolve().parents[1]
PLANAR2 = ROOT / "scenes" / "planar2_wall.toml"
ARM3 = Path(__file__).resolve().parent / "data" / "arm3"
RUN = ["run", "{scene}", "--out", "{out}", "-q"]
PLANAR2_RUN = ["run", PLANAR2, "--out", "{out}", "-q", "--set", "sim.duration=1.0"]


def planar2_text(**arms: str) -> str:
    """A scene file of planar2's arms, with ``[arms]`` keys as given (TOML values)."""
    return scene_text(sim="duration = 1.0", arms='model = "planar2"\n' + "\n".join(
        f"{k} = {v}" for k, v in arms.items()))


CASES: dict[str, Case] = {
    # Directions: the crash (wall_normal) and the NaN run (push), by --set and in a file.
    "wall_normal tiny by --set": Case(
        None, [*PLANAR2_RUN, "--set", "arms.wall_normal=[1e-200,0,0]"],
        [f"{PLANAR2}: arms.wall_normal = [1e-200, 0.0, 0.0]", "non-zero direction",
         "at least 1e-09"]),
    "push tiny by --set": Case(
        None, [*PLANAR2_RUN, "--set", "arms.push=[1e-200,0,0]"],
        [f"{PLANAR2}: arms.push = [1e-200, 0.0, 0.0]", "at least 1e-09"]),
    "wall_normal tiny in a file": Case(
        planar2_text(wall_normal="[0.0, 1e-200, 1e-200]"), RUN,
        ["{scene}: arms.wall_normal = [0.0, 1e-200, 1e-200]", "at least 1e-09"]),
    "push a denormal": Case(planar2_text(push="[5e-324, 0.0, 0.0]"), RUN,
                            ["{scene}: arms.push = [5e-324, 0.0, 0.0]", "non-zero direction"]),
    "push just under the bound": Case(planar2_text(push="[0.0, 0.0, 9.9e-10]"), RUN,
                                      ["{scene}: arms.push", "at least 1e-09"]),
    # A friction MuJoCo would raise to its least.
    "wall_friction under MuJoCo's least": Case(
        None, [*PLANAR2_RUN, "--set", "arms.wall_friction=1e-7"],
        [f"{PLANAR2}: arms.wall_friction = 1e-07", "0 (frictionless) or from 1e-05"]),
    # Single-link keys arms with many joints do not read.
    "plant.m_m on planar2": Case(
        None, [*PLANAR2_RUN, "--set", "plant.m_m=0.5"],
        [f"{PLANAR2}: plant.m_m = 0.5", "no effect on arms with many joints", "arms.m_nom"]),
    "wall.angle on planar2": Case(
        planar2_text() + "[wall]\nangle = 0.2\n", RUN,
        ["{scene}: wall.angle = 0.2", "arms.wall_position and arms.wall_normal"]),
    "controller.nominal on planar2": Case(
        planar2_text() + "[controller.nominal]\nc_s = 0.1\n", RUN,
        ["{scene}: controller.nominal = {'c_s': 0.1}: lacks m_m, c_m, m_s",
         "gives all of m_m, c_m, m_s, c_s", "the MJCF's damping"]),
    "controller.nominal with arms.m_nom": Case(
        planar2_text(m_nom="[0.1, 0.1]")
        + "\n[controller.nominal]\nm_m = 0.1\nc_m = 0.1\nm_s = 0.1\nc_s = 0.1\n", RUN,
        ["{scene}: arms.m_nom = [0.1, 0.1]", "both set the laws' nominal inertia; set one"]),
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_a_bad_value_exits_2_naming_it_and_leaves_the_folder_as_it_was(case, tmp_path, capsys,
                                                                       monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    if case.scene is not None:
        (tmp_path / "scene.toml").write_text(case.scene, encoding="utf-8")
    before = snapshot(tmp_path)
    code, message = run_cli([_fill(a, tmp_path) for a in case.argv], capsys)
    assert code == case.code, message
    for name in case.names:
        assert _fill(name, tmp_path) in message, message
    assert "Traceback" not in message and len(message) < 2000, message
    assert snapshot(tmp_path) == before  # no lock, no temporary folder, no MUJOCO_LOG.TXT


def test_the_bounds_are_mujocos_and_the_underflow_is_why():
    # The least friction is MuJoCo's own; the direction's bound is far above the length
    # whose square underflows to 0 (what made the normal inf and nan).
    assert MIN_FRICTION == mujoco.mjMINMU
    assert np.linalg.norm([1e-200, 0.0, 0.0]) == 0.0  # the crash's first step
    assert np.linalg.norm([MIN_DIRECTION_LENGTH, 0.0, 0.0]) == MIN_DIRECTION_LENGTH


@pytest.mark.parametrize("key", ["wall_normal", "push"])
def test_the_python_api_refuses_a_tiny_direction_before_mujoco(key):
    # from_dict (parsed TOML) and Scene.replace: the library's SceneError naming the key,
    # before any run (the run of such a scene crashed the interpreter).
    scene = mt.load_scene("planar2_wall", ["sim.duration=1.0"])
    data = to_dict(scene)
    data["arms"][key] = [1e-200, 0.0, 0.0]
    with pytest.raises(SceneError, match=rf"^<scene>: arms\.{key} = \[1e-200, 0\.0, 0\.0\]: "
                                         r"must be a non-zero direction, of length at least "
                                         r"1e-09"):
        from_dict(data)
    with pytest.raises(SceneError, match=rf"planar2_wall\.toml: arms\.{key} = \[1e-200"):
        scene.replace(arms=dataclasses.replace(scene.arms, **{key: (1e-200, 0.0, 0.0)}))


def test_the_blocks_refuse_a_direction_that_would_give_mujoco_a_nan_pose():
    # ArmPlant built from its own numbers (no scene) refuses the direction with a
    # ValueError instead of compiling a NaN pose.
    from mj_teleop.plant.jointed import ArmPlant, unit
    from mj_teleop.scene import blocks

    np.testing.assert_array_equal(unit([3.0, 4.0, 0.0], "push"), [0.6, 0.8, 0.0])
    params = blocks.arms_params(mt.load_scene("planar2_wall"))
    for bad in ((1e-200, 0.0, 0.0), (0.0, 0.0, 0.0), (np.nan, 0.0, 1.0)):
        with pytest.raises(ValueError, match=r"wall_normal = .*must be a direction"):
            ArmPlant(dataclasses.replace(params, wall_normal=bad))


def test_a_direction_at_the_bound_is_the_unit_direction_bit_for_bit():
    # [1e-9, 0, 0] is accepted, and its run is the run of [1, 0, 0] to the last bit: the
    # division gives the same unit vector (the bound refuses no direction one means).
    base = mt.load_scene("planar2_wall", ["sim.duration=0.5", "human.t_start=0.0"])
    tiny = base.with_overrides([f"arms.wall_normal=[{MIN_DIRECTION_LENGTH!r}, 0.0, 0.0]",
                                f"arms.push=[{MIN_DIRECTION_LENGTH!r}, 0.0, 0.0]"])
    a, b = mt.run(base), mt.run(tiny)
    assert np.abs(a.f_h).max() > 0  # the push acted
    for name, col in a.columns.items():
        np.testing.assert_array_equal(b.columns[name], col, err_msg=name)


@pytest.mark.parametrize("override, key", [
    ("plant.m_s=0.01", "plant.m_s"), ("plant.c_m=0.5", "plant.c_m"),
    ("plant.link_length=0.2", "plant.link_length"), ("wall.angle=0.1", "wall.angle")])
@pytest.mark.parametrize("arms", ["planar2_wall", "openarm_table"])
def test_a_single_link_key_set_on_arms_with_many_joints_is_refused(arms, override, key):
    with pytest.raises(SceneError, match=rf"{arms}\.toml: {key} = .*no effect "
                                         r"on arms with many joints"):
        mt.load_scene(arms, [override])


def test_single_link_keys_at_their_defaults_load_so_a_run_folders_scene_reloads(tmp_path):
    # A jointed scene's scene.toml writes [plant] and wall.angle at their defaults: it
    # loads back equal; so does a file setting them to the defaults by hand.
    scene = mt.load_scene("planar2_wall")
    text = to_toml(scene)
    assert "[plant]" in text and "angle = 0.3" in text
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    assert mt.load_scene(tmp_path / "s.toml") == scene
    assert mt.load_scene("planar2_wall", ["plant.m_m=0.0018", "wall.angle=0.3"]) == scene


def test_a_q0_outside_a_joints_range_is_refused_naming_the_joint_and_the_range():
    # OpenArm's follower joint 4 is limited to MuJoCo's compiled range (read here from
    # the model itself); -0.5 rad is below it.
    from mj_teleop.plant.arms import openarm_spec

    m = openarm_spec().compile()
    lo, hi = (float(v) for v in m.joint("openarm_right_joint4").range)
    q0 = [0.3, 0.4, 0.0, lo - 0.5, 0.0, 0.3, 0.0]
    with pytest.raises(SceneError) as info:
        mt.load_scene("openarm_table", [f"arms.q0={q0}"])
    text = str(info.value)
    for part in ("openarm_table.toml: arms.q0 = [0.3, 0.4", "value 3", "openarm_right_joint4",
                 f"at {lo - 0.5:g} rad", f"outside its range [{lo:g}, {hi:g}] rad"):
        assert part in text, text
    inside = [0.3, 0.4, 0.0, hi, 0.0, 0.3, 0.0]  # at the limit: accepted
    assert mt.load_scene("openarm_table", [f"arms.q0={inside}"]).arms.q0 == tuple(inside)


def _arm3(tmp_path: Path, file: str, old: str, new: str) -> Path:
    """A copy of tests/data/arm3 in ``tmp_path`` with ``old`` replaced by ``new`` in ``file``."""
    folder = tmp_path / "arm3"
    shutil.copytree(ARM3, folder)
    text = (folder / file).read_text(encoding="utf-8")
    assert old in text
    (folder / file).write_text(text.replace(old, new), encoding="utf-8")
    return folder / "arm3_wall.toml"


def test_a_q0_outside_the_masters_range_names_the_masters_joint(tmp_path):
    scene = _arm3(tmp_path, "leader.xml", '<joint name="elbow"/>',
                  '<joint name="elbow" range="-0.5 0.5"/>')
    with pytest.raises(SceneError, match=r"arms\.q0 = \[0\.6, -0\.6, -0\.4\]: value 1, -0\.6, "
                                         r"puts joint 'master/elbow' at -0\.6 rad, outside its "
                                         r"range \[-0\.5, 0\.5\] rad"):
        mt.load_scene(scene)


@pytest.mark.parametrize("file, old, new, key, names", [
    ("leader.xml", '<joint name="elbow"/>', '<joint name="elbow" damping="-0.1"/>',
     "master_file", ["joint 'master/elbow' has damping = -0.1", "must be >= 0"]),
    ("follower.xml", 'name="wrist"', 'name="wrist" armature="-0.01"', "slave_file",
     ["joint 'slave/wrist' has armature = -0.01"]),
    ("follower.xml", '<body name="fore" pos="0.25 0 0">', '<body name="fore" pos="nan 0 0">',
     "slave_file", ["body_pos of body 'slave/fore' is [nan, 0.0, 0.0]", "must be finite"]),
])
def test_a_users_mjcf_with_a_nan_or_a_negative_damping_exits_2_naming_the_file(
        tmp_path, capsys, monkeypatch, file, old, new, key, names):
    # MuJoCo compiles both (a NaN with a warning it would write to MUJOCO_LOG.TXT) and
    # crashes on the NaN pose: refused at load, naming the file and the element.
    scene = _arm3(tmp_path, file, old, new)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    before = snapshot(tmp_path)
    code, message = run_cli(["run", scene, "--out", tmp_path / "out", "-q"], capsys)
    assert code == 2, message
    for part in (f"{scene}: arms.{key} = '{scene.parent / file}'", *names):
        assert part in message, message
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("call, names", [
    (lambda: mt.load_scene({"sim": {"duration": 1.0}}),
     ["load_scene: path = {'sim': {'duration': 1.0}}", "mj_teleop.scene.from_dict"]),
    (lambda: mt.load_scene(3), ["load_scene: path = 3", "a scene file's path"]),
    (lambda: mt.load_scene("contact_wall", "wall.stiffness=1"),
     ["load_scene: overrides = 'wall.stiffness=1'", "a list of 'section.key=value'"]),
    (lambda: mt.load_scene("contact_wall", [1.0]), ["load_scene: overrides: 1.0"]),
    (lambda: from_dict("contact_wall"), ["from_dict: data = 'contact_wall'",
                                         "mj_teleop.load_scene(path)"]),
    (lambda: from_dict({}, path=3), ["from_dict: path = 3"]),
    (lambda: mt.load_scene("contact_wall").with_overrides("wall.stiffness=1"),
     ["Scene.with_overrides: overrides = 'wall.stiffness=1'"]),
])
def test_the_loaders_refuse_what_is_not_theirs_with_the_librarys_error(call, names):
    # ArgumentError (a TypeError, as run's for a scene name), never pathlib's TypeError.
    with pytest.raises(ArgumentError) as info:
        call()
    for part in names:
        assert part in str(info.value), str(info.value)


def test_a_whole_nominal_table_on_arms_with_many_joints_is_what_the_observers_believe():
    # [controller.nominal] on planar2: every joint of a side believes m̂, ĉ.  The slave's
    # estimate is then eqs. (5)-(7) on that constant inertia, computed here from the run's
    # own logged columns (f̂_k+1 = α f̂_k + (1 - α)(-(m̂ Δv/dt + ĉ v_k+1 - u_k)), the motors'
    # compensation h cancelling the bias term), to rounding; on the arm's own M(q) it is
    # not.
    nominal = ["controller.nominal.m_m=0.02", "controller.nominal.c_m=0.05",
               "controller.nominal.m_s=0.03", "controller.nominal.c_s=0.04"]
    scene = mt.load_scene("planar2_wall", ["sim.duration=5.0", *nominal])
    traj = mt.run(scene)
    assert traj.contact.any()
    dt, alpha = scene.sim.tick, np.exp(-scene.controller.L_e * scene.sim.tick)
    v, u, f = traj.v_s, traj.u_s, traj.f_e_hat
    implied = 0.03 * np.diff(v, axis=0) / dt + 0.04 * v[1:] - u[:-1]
    want = alpha * f[:-1] + (1 - alpha) * -implied
    assert np.abs(f[1:] - want).max() <= 1e-9 * np.abs(f).max()
    own = mt.run(mt.load_scene("planar2_wall", ["sim.duration=5.0"]))
    assert np.abs(own.f_e_hat - f).max() > 0.01 * np.abs(f).max()
