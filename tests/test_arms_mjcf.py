"""A user's own pair of arms from MJCF (``arms.model = "mjcf"``): planar2 through it is
planar2 bit for bit; a pair of two files (attached, with a mesh) runs and its observers
estimate the wall's torque; bad input is refused at load naming the file, the field
and the value; a run folder holds the model's files and reproduces the run."""

from __future__ import annotations

import dataclasses
import hashlib
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli, zoh_lowpass

import mj_teleop as mt
from mj_teleop import runfolder
from mj_teleop.errors import SceneError
from mj_teleop.plant.jointed import SLAVE_GROUP, ArmPlant
from mj_teleop.scene import blocks

ROOT = Path(__file__).resolve().parents[1]
ARM3 = Path(__file__).resolve().parent / "data" / "arm3"
SCENE = ARM3 / "arm3_wall.toml"


def planar2_arms(folder: Path) -> Path:
    """``models/planar2.xml`` without its own wall and contact pair (the testbed adds its
    wall): the file a user of planar2's arms would write, its arms byte for byte."""
    text = (ROOT / "models" / "planar2.xml").read_text(encoding="utf-8")
    text, walls = re.subn(r'\s*<body name="wall".*?</body>', "", text, flags=re.S)
    text, pairs = re.subn(r"\s*<contact>.*?</contact>", "", text, flags=re.S)
    assert walls == pairs == 1
    path = folder / "planar2_arms.xml"
    path.write_text(text, encoding="utf-8")
    return path


def as_mjcf(scene: mt.Scene, path: Path, *overrides: str) -> mt.Scene:
    """``scene`` (planar2) with its arms read from ``path`` through arms.model = "mjcf":
    the same joints (by prefix), tips, start, wall and push."""
    return scene.with_overrides(['arms.model="mjcf"', f'arms.file="{path}"',
                                 'arms.master_joints="master_"', 'arms.slave_joints="slave_"',
                                 'arms.master_tip="master_tip"', 'arms.slave_tip="slave_tip"',
                                 "arms.q0=[0.6, 0.6]", *overrides])


def test_planar2_through_mjcf_is_planar2_bit_for_bit(tmp_path):
    # The same arms, joints, tips, wall and push, from the user's file: every column of
    # the trajectory equal, through the contact (the slave meets the plate at 3.3 s).
    shipped = mt.load_scene("planar2_wall", ["sim.duration=3.5"])
    user = as_mjcf(shipped, planar2_arms(tmp_path))
    assert blocks.arm_model(user).slave_joints == ("slave_shoulder", "slave_elbow")
    a, b = mt.run(shipped), mt.run(user)
    assert a.contact.any()
    assert a.columns.keys() == b.columns.keys()
    for name, col in a.columns.items():
        np.testing.assert_array_equal(b.columns[name], col, err_msg=name)


@pytest.fixture(scope="module")
def arm3():
    scene = mt.load_scene(SCENE, ["sim.duration=3.0"])
    return scene, mt.run(scene)


def test_a_pair_of_two_files_estimates_the_walls_torque_on_every_joint(arm3):
    # As tests/test_jointed.py checks planar2: the momentum observers in the loop give
    # L/(s+L) of the wall's Jᵀ f and of the operator's, every joint, gravity on.
    scene, traj = arm3
    assert traj.joints == 3 and traj.contact.any() and traj.f_h.any()
    for est, true, L in ((traj.f_e_hat, traj.f_e, scene.controller.L_e),
                         (traj.f_h_hat, traj.f_h, scene.controller.L_h)):
        peak = np.abs(true).max()
        err = np.abs(est - zoh_lowpass(true, L, scene.sim.tick)).max(axis=0)
        assert np.all(err <= 1e-12 * peak), (err, peak)
    assert (np.abs(traj.f_e).max(axis=0) > 0.01 * np.abs(traj.f_e).max()).all()
    # The leader's base is master_pos behind the follower's: equal joints, tips 0.8 m apart.
    np.testing.assert_allclose(traj.tip_m[0] - traj.tip_s[0], [-0.8, 0.0, 0.0], atol=1e-12)


def test_each_paired_joint_gets_a_motor_and_the_slave_its_mesh():
    # The follower's position servos become torque motors of their names; the leader's
    # joints without a motor get one; the follower's mesh tool (meshes/tool.obj) is
    # loaded and is among the geoms the plate touches (the slave's subtree, not its base).
    plant = ArmPlant(blocks.arms_params(mt.load_scene(SCENE)))
    m = plant.model
    names = [m.actuator(a).name for a in plant.act_s] + [m.actuator(a).name for a in plant.act_m]
    assert names == ["slave/shoulder_servo", "slave/elbow_servo", "slave/wrist_servo",
                     "master/shoulder_motor", "master/elbow_motor", "master/wrist_motor"]
    assert m.nu == 6 and (m.actuator_biastype[plant.act_s] == 1).all()  # affine: K, B
    assert m.nmesh == 1
    touching = {m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] & SLAVE_GROUP}
    assert touching == {"slave/upper_geom", "slave/fore_geom", "slave/hand_geom",
                        "slave/tool_geom"}


def _leader_with(tmp_path: Path, old: str, new: str, *overrides: str) -> list[str]:
    """Overrides reading an edited copy of leader.xml (``old`` replaced by ``new``)."""
    text = (ARM3 / "leader.xml").read_text(encoding="utf-8")
    assert old in text
    (tmp_path / "leader.xml").write_text(text.replace(old, new), encoding="utf-8")
    return [f'arms.master_file="{tmp_path / "leader.xml"}"', *overrides]


ALL3 = 'arms.master_joints=["shoulder", "elbow", "wrist"]'


BAD = {
    "missing file": (lambda t: ['arms.slave_file="nowhere.xml"'],
                     r"arms\.slave_file = '[^']*nowhere\.xml': cannot read the file: no such "
                     r"file"),
    "does not load": (lambda t: _leader_with(t, 'size="0.015"', 'size="a"'),
                      r"arms\.master_file = '[^']*leader\.xml': MuJoCo cannot load it: "
                      r"XML Error"),
    "joint not found": (lambda t: ['arms.slave_joints=["shoulder", "elbw", "wrist"]'],
                        r"arms\.slave_joints = \['shoulder', 'elbw', 'wrist'\]: no joint "
                        r"'elbw' in its file \(did you mean 'elbow'\?\); its file's hinge and "
                        r"slide joints: shoulder, elbow, wrist"),
    "no joint under a prefix": (lambda t: ['arms.master_joints="arm_"'],
                                r"arms\.master_joints = 'arm_': no hinge or slide joint's name "
                                r"starts with 'arm_'; its file's hinge and slide joints: "
                                r"shoulder, elbow, wrist"),
    "ball joint": (lambda t: _leader_with(t, '"wrist"/>', '"wrist" type="ball"/>', ALL3),
                   r"arms\.master_joints = \['shoulder', 'elbow', 'wrist'\]: 'wrist' is a "
                   r"ball joint; each paired joint must be a hinge or a slide \(one dof\)"),
    "free joint": (lambda t: _leader_with(t, '<body name="base">',
                                          '<body name="base"><freejoint name="float"/>',
                                          'arms.master_joints=["float", "shoulder", "elbow"]'),
                   r"arms\.master_joints = \['float', 'shoulder', 'elbow'\]: 'float' is a "
                   r"free joint"),
    "named twice": (lambda t: ['arms.slave_joints=["shoulder", "shoulder", "wrist"]'],
                    r"arms\.slave_joints = \['shoulder', 'shoulder', 'wrist'\]: 'shoulder' is "
                    r"named twice"),
    "count mismatch": (lambda t: ['arms.slave_joints=["shoulder", "elbow"]'],
                       r"arms\.slave_joints = \['shoulder', 'elbow'\]: 2 joints "
                       r"\(slave/shoulder, slave/elbow\), but master_joints has 3 "
                       r"\(master/shoulder, master/elbow, master/wrist\); master and slave "
                       r"joints pair one to one"),
    "tip not found": (lambda t: ['arms.slave_tip="tipp"'],
                      r"arms\.slave_tip = 'tipp': must name a site or a body of the arm .*"
                      r"the nearest: tip"),
    "signs": (lambda t: ["arms.master_signs=[1.0, 2.0, 1.0]"],
              r"arms\.master_signs = \[1\.0, 2\.0, 1\.0\]: must be 3 values, each 1 or -1"),
    "a list of numbers": (lambda t: ["arms.master_joints=[1, 2]"],
                          r"arms\.master_joints = \[1, 2\]: expected a list of joint names"),
    "wall required": (lambda t: ["arms.wall_position=[]"],
                      r"arms\.wall_position = \[\]: required with arms\.model = 'mjcf' \(a "
                      r"user's pair has no default\)"),
    "push required": (lambda t: ["arms.push=[]"], r"arms\.push = \[\]: required.* \(or "
                      r"arms\.push_joints, a direction in the master's joint space\)"),
    # the operator in joint space: one operator, one number a master joint, a direction
    "push and push_joints": (lambda t: ["arms.push_joints=[1.0, 0.0, 0.0]"],
                             r"arms\.push_joints = \[1\.0, 0\.0, 0\.0\]: the operator acts at "
                             r"the master's tip along arms\.push = \[1\.0, 0\.0, 0\.0\] or in "
                             r"the master's joint space along arms\.push_joints, not both"),
    "push_joints of the wrong length": (
        lambda t: ["arms.push=[]", "arms.push_joints=[1.0, 0.0]"],
        r"arms\.push_joints = \[1\.0, 0\.0\]: must be 3 finite numbers of at most 10, one "
        r"for each joint of the master \(master/shoulder, master/elbow, master/wrist\)"),
    "push_joints not finite": (lambda t: ["arms.push=[]", "arms.push_joints=[1.0, nan, 0.0]"],
                               r"arms\.push_joints = \[1\.0, nan, 0\.0\]: must be 3 finite"),
    "push_joints too short": (lambda t: ["arms.push=[]", "arms.push_joints=[1e-200, 0.0, 0.0]"],
                              r"arms\.push_joints = \[1e-200, 0\.0, 0\.0\]: must be a non-zero "
                              r"direction, of length at least 1e-09 .*\[1\.0, 0\.0, 0\.0\] for "
                              r"the first joint"),
    "one file and two": (lambda t: [f'arms.file="{ARM3 / "leader.xml"}"'],
                         r"arms\.master_file = '[^']*leader\.xml': give either arms\.file .* or "
                         r"arms\.master_file and arms\.slave_file"),
    "pinned file changed": (lambda t: [f'arms.slave_file_sha256="{"0" * 64}"'],
                            r"arms\.slave_file = '[^']*follower\.xml': the file changed since "
                            r"the scene was written"),
}


@pytest.mark.parametrize("make, match", BAD.values(), ids=BAD.keys())
def test_bad_input_is_refused_at_load_naming_the_file_the_field_and_the_value(
        tmp_path, make, match):
    with pytest.raises(SceneError, match=match) as info:
        mt.load_scene(SCENE, make(tmp_path))
    assert str(info.value).startswith(f"{SCENE}: arms.")


ONE_FILE = {
    "a joint on both sides": (['arms.master_joints=["master_shoulder", "slave_elbow"]'],
                              r"arms\.slave_joints = 'slave_': 'slave_elbow' is also in "
                              r"master_joints; a joint is paired on one side only"),
    "joints of both arms": (['arms.master_joints=["master_shoulder", "slave_shoulder"]',
                             'arms.slave_joints=["slave_elbow", "master_elbow"]'],
                            r"arms\.slave_joints = \['slave_elbow', 'master_elbow'\]: "
                            r"these joints are not one arm"),
    "a tip the arm does not move": (['arms.slave_tip="master_tip"'],
                                    r"arms\.slave_tip = 'master_tip': is on body "
                                    r"'master_link2', which none of the slave's joints "
                                    r"\(slave_shoulder, slave_elbow\) moves"),
    "joints required": (['arms.master_joints=""'],
                        r"arms\.master_joints = '': required with arms\.file .*; the model's "
                        r"hinge and slide joints: master_shoulder, master_elbow, "
                        r"slave_shoulder, slave_elbow"),
}


@pytest.mark.parametrize("overrides, match", ONE_FILE.values(), ids=ONE_FILE.keys())
def test_one_file_holding_both_arms_is_checked_naming_the_field(tmp_path, overrides, match):
    with pytest.raises(SceneError, match=match) as info:
        as_mjcf(mt.load_scene("planar2_wall"), planar2_arms(tmp_path), *overrides)
    assert "planar2_wall.toml: arms." in str(info.value)


def test_a_model_holding_the_testbeds_wall_names_is_refused_saying_so():
    with pytest.raises(SceneError, match=r"planar2_wall\.toml: arms\.file = '[^']*planar2\.xml'"
                                         r": the model has a body named 'wall'"):
        as_mjcf(mt.load_scene("planar2_wall"), ROOT / "models" / "planar2.xml")


def test_a_model_holding_the_testbeds_hand_name_is_refused_saying_so(tmp_path):
    # the hand of arms.push_joints is a tendon and an actuator named human_hand
    path = planar2_arms(tmp_path)
    path.write_text(path.read_text(encoding="utf-8").replace(
        "</mujoco>", '<tendon><fixed name="human_hand"><joint joint="master_shoulder" '
        'coef="1"/></fixed></tendon></mujoco>'), encoding="utf-8")
    with pytest.raises(SceneError, match=r"arms\.file = '[^']*planar2_arms\.xml': the model "
                                         r"has a tendon named 'human_hand', a name the testbed "
                                         r"gives its wall plate or the operator's hand"):
        as_mjcf(mt.load_scene("planar2_wall"), path)


def test_the_blocks_refuse_a_joint_direction_that_is_not_one(tmp_path):
    # ArmPlant from its own numbers (no scene): push_joints one finite number a joint,
    # not of zero length, else a ValueError naming it (a scene refuses it at load).
    params = blocks.arms_params(mt.load_scene("planar2_wall"))
    for bad in ((1.0, 0.0, 0.0), (0.0, 0.0), (np.nan, 1.0)):
        with pytest.raises(ValueError, match=r"push_joints = .*must be a direction, 2 finite "
                                             r"numbers of length at least 1e-09"):
            ArmPlant(dataclasses.replace(params, push=(), push_joints=bad))


def test_mjcf_keys_are_refused_on_a_shipped_pair():
    with pytest.raises(SceneError, match=r"planar2_wall\.toml: arms\.master_tip = 'tip': "
                                         r"applies to a user's MJCF only"):
        mt.load_scene("planar2_wall", ['arms.master_tip="tip"'])


def test_a_bad_pair_exits_2_from_the_cli_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(["run", str(SCENE), "--out", str(out), "-q",
                                    "--set", 'arms.slave_joints=["shoulder"]'])
    assert code == 2 and stdout == ""
    assert f"{SCENE}: arms.slave_joints = ['shoulder']: 1 joint" in stderr, stderr
    assert not out.exists()


def test_a_run_folder_holds_the_pair_and_reproduces_the_run(tmp_path):
    # The MJCF files and the mesh are copied under arms/ (as they lie relative to each
    # other), scene.toml names the copies with their SHA-256, and the folder alone
    # re-runs to the same arrays, from any working folder; an edited copy is refused.
    out = tmp_path / "run"
    code, _, stderr = run_cli(["run", str(SCENE), "--out", str(out), "-q", "--no-plot",
                               "--set", "sim.duration=2.5"])
    assert code == 0, stderr
    for copy, original in (("arms/master/leader.xml", "leader.xml"),
                           ("arms/slave/follower.xml", "follower.xml"),
                           ("arms/slave/meshes/tool.obj", "meshes/tool.obj")):
        assert (out / copy).read_bytes() == (ARM3 / original).read_bytes()
    text = (out / "scene.toml").read_text(encoding="utf-8")
    sha = hashlib.sha256((ARM3 / "follower.xml").read_bytes()).hexdigest()
    assert f'slave_file = "arms/slave/follower.xml"\nslave_file_sha256 = "{sha}"' in text
    assert "arms" in runfolder.read_status(out)["files"]
    scene, traj = runfolder.load_run(out)
    assert traj.contact.any()
    again = mt.run(scene)
    for name, col in traj.columns.items():
        np.testing.assert_array_equal(again.columns[name], col, err_msg=name)
    follower = out / "arms/slave/follower.xml"
    follower.write_text(follower.read_text() + "\n", encoding="utf-8")
    with pytest.raises(SceneError, match=r"arms\.slave_file = '[^']*follower\.xml': the file "
                                         r"changed since the scene was written"):
        mt.load_scene(out / "scene.toml")


def test_a_model_too_large_to_copy_is_named_where_it_is_and_listed(tmp_path, monkeypatch):
    monkeypatch.setattr(runfolder, "MAX_ARMS_COPY_BYTES", 100)
    scene = mt.load_scene(SCENE)
    captured, names = runfolder.capture_files(tmp_path, scene)
    assert names == ["arms"] and sorted(p.name for p in (tmp_path / "arms").iterdir()) == [
        "FILES.sha256"]
    listed = (tmp_path / "arms" / "FILES.sha256").read_text().splitlines()
    files = [ARM3 / "leader.xml", ARM3 / "follower.xml", ARM3 / "meshes" / "tool.obj"]
    assert listed == [f"{hashlib.sha256(f.read_bytes()).hexdigest()}  {f}" for f in files]
    text = mt.to_toml(scene, captured)
    assert f'master_file = "{ARM3 / "leader.xml"}"\nmaster_file_sha256 = "' in text


def test_an_edited_file_is_another_model(tmp_path):
    # The compiled model is cached by the files' content: an edit is rebuilt, and the
    # scene's content hash changes with any file the model reads (the mesh included).
    for f in ("leader.xml", "follower.xml", "arm3_wall.toml", "meshes"):
        src = ARM3 / f
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / f)
    path = tmp_path / "arm3_wall.toml"
    before = mt.load_scene(path)
    mass = ArmPlant(blocks.arms_params(before)).model.body("slave/hand").mass[0]
    hashes = {before.content_hash()}
    follower = tmp_path / "follower.xml"
    follower.write_text(follower.read_text().replace('mass="0.3"', 'mass="0.35"'))
    after = mt.load_scene(path)
    assert mass == 0.3
    assert ArmPlant(blocks.arms_params(after)).model.body("slave/hand").mass[0] == 0.35
    hashes.add(after.content_hash())
    mesh = tmp_path / "meshes" / "tool.obj"
    mesh.write_text(mesh.read_text() + "# edited\n")
    hashes.add(mt.load_scene(path).content_hash())
    assert len(hashes) == 3


def test_a_pair_built_in_python_takes_a_list_of_names():
    scene = mt.load_scene(SCENE)
    arms = dataclasses.replace(scene.arms, master_joints=["shoulder", "elbow", "wrist"])
    assert scene.replace(arms=arms).arms.master_joints == ("shoulder", "elbow", "wrist")


def test_a_sweep_over_a_users_pair_tabulates_each_of_its_joints(tmp_path):
    out = tmp_path / "sw"
    code, _, stderr = run_cli(["sweep", str(SCENE), "--grid", "controller.K_m=15,20",
                               "--jobs", "1", "--out", str(out), "-q",
                               "--set", "sim.duration=0.5"])
    assert code == 0, stderr
    import csv

    with open(out / "sweep.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert "pos_err_rms_j2" in rows[0]  # three joints


@pytest.mark.slow
def test_a_video_of_a_users_pair_draws_both_arms_and_the_plate_whole(tmp_path):
    # At the video's default 1280 x 720, larger than the offscreen buffer MuJoCo gives a
    # model that does not set one (640 x 480): every part is drawn, in its colour.
    import av

    from mj_teleop.plant.arms import mjcf_spec

    assert mjcf_spec((str(ARM3 / "leader.xml"),), ()).visual.global_.offwidth < 1280
    out = tmp_path / "run"
    code, _, stderr = run_cli(["run", str(SCENE), "--out", str(out), "--video",
                               "--video-layout", "3d", "--set", "sim.duration=0.5"])
    assert code == 0, stderr
    with av.open(str(out / "run.mp4")) as c:
        frame = next(c.decode(video=0)).to_ndarray(format="rgb24").astype(int)
    assert frame.shape == (720, 1280, 3)
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    colours = {"master": (b > 150) & (r < 100), "slave": (r > 150) & (b < 100),
               "plate": (g > r + 20) & (g > b + 20)}
    for name, mask in colours.items():
        assert mask.sum() > 500, name
    # the slave and the plate right of the master (x to the right: seen across the plane)
    cols = {name: np.flatnonzero(mask.any(axis=0)).mean() for name, mask in colours.items()}
    assert cols["master"] < cols["slave"] < cols["plate"]
