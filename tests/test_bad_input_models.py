"""A user's MJCF pair at its edges (issue 28): every file MuJoCo will read for the model
(each include at any depth, every mesh, texture, height field and skin) is checked a
regular file of bounded size before MuJoCo opens it, so a named pipe cannot hang a load;
a run folder pins every such file and refuses an edited one; a sweep of such a pair
resumes from its own sweep.toml without re-running a finished point; a compile error of
the slave's file is said against the slave's key."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from test_bad_input import snapshot

import mj_teleop as mt
from mj_teleop import runfolder
from mj_teleop.errors import SceneError

ARM3 = Path(__file__).resolve().parent / "data" / "arm3"
ACCEPTED = ("MuJoCo reads each include, mesh, texture, height field and skin of the model "
            "as a regular file of at most 256 MiB")


def arm3_copy(folder: Path) -> Path:
    """tests/data/arm3 copied into ``folder``; its scene file."""
    shutil.copytree(ARM3, folder)
    return folder / "arm3_wall.toml"


def add_include(xml: Path, name: str, before: str = "<asset>") -> None:
    """``<include file=name/>`` put into ``xml`` before ``before``."""
    text = xml.read_text(encoding="utf-8")
    assert before in text
    xml.write_text(text.replace(before, f'<include file="{name}"/>{before}', 1),
                   encoding="utf-8")


def run_bounded(argv: list[str], cwd: Path, timeout: float = 90.0) -> tuple[int, str]:
    """``mj-teleop ARGV`` in a child process that is killed after ``timeout`` s: a load
    that blocks on a named pipe fails this test rather than hanging it."""
    try:
        proc = subprocess.run([sys.executable, "-m", "mj_teleop.cli", *map(str, argv)],
                              cwd=cwd, capture_output=True, text=True, timeout=timeout,
                              env=dict(os.environ, MUJOCO_GL="egl"), stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        pytest.fail(f"mj-teleop {' '.join(map(str, argv))} still running after {timeout} s "
                    "(blocked on a file it should have refused)")
    return proc.returncode, proc.stderr + proc.stdout


# -- class 2: every file MuJoCo reads is checked before it opens it ---------------------


@pytest.mark.parametrize("where", ["include", "nested include", "mesh", "flexcomp"])
def test_a_named_pipe_the_model_reads_is_refused_without_blocking(tmp_path, where):
    model = tmp_path / "model"
    scene = arm3_copy(model)
    follower = model / "follower.xml"
    if where == "include":
        add_include(follower, "extra.xml")
        fifo, element = model / "extra.xml", "<include file='extra.xml'>"
        holder = follower
    elif where == "nested include":
        # MuJoCo 4 finds a nested include beside the file that includes it
        (model / "parts").mkdir()
        add_include(follower, "parts/outer.xml")
        (model / "parts" / "outer.xml").write_text('<mujoco><include file="inner.xml"/>'
                                                   "</mujoco>\n", encoding="utf-8")
        fifo, element = model / "parts" / "inner.xml", "<include file='inner.xml'>"
        holder = model / "parts" / "outer.xml"
    elif where == "flexcomp":  # read while MuJoCo parses, under the compiler's meshdir
        text = follower.read_text(encoding="utf-8")
        follower.write_text(text.replace("<worldbody>", '<worldbody>\n    <flexcomp name='
                                         '"cloth" type="mesh" file="cloth.obj" dim="2"/>'),
                            encoding="utf-8")
        fifo, element = model / "meshes" / "cloth.obj", "<flexcomp file='cloth.obj'>"
        holder = follower
    else:
        (model / "meshes" / "tool.obj").unlink()
        fifo, element = model / "meshes" / "tool.obj", "<mesh name='tool' file='tool.obj'>"
        holder = follower
    os.mkfifo(fifo)
    work = tmp_path / "work"
    work.mkdir()
    before = snapshot(work)
    code, message = run_bounded(["run", scene, "--out", "out", "-q"], work)
    assert code == 2, message
    assert (f"{scene}: arms.slave_file = '{follower}': {element} of {holder}: {fifo} is a "
            f"named pipe (FIFO), not a regular file; {ACCEPTED}") in message, message
    assert snapshot(work) == before


def _texture_model(model: Path) -> tuple[Path, Path]:
    """follower.xml given a texture under ``<compiler texturedir>`` and a height field
    under its ``meshdir``; (the texture's path, the height field's)."""
    follower = model / "follower.xml"
    text = follower.read_text(encoding="utf-8")
    text = text.replace('meshdir="meshes"', 'meshdir="meshes" texturedir="tex"')
    text = text.replace('<mesh name="tool" file="tool.obj"/>',
                        '<mesh name="tool" file="tool.obj"/>\n    <texture name="skin" '
                        'type="2d" file="skin.png"/>\n    <hfield name="ground" '
                        'file="ground.png" size="1 1 0.1 0.1"/>')
    follower.write_text(text, encoding="utf-8")
    (model / "tex").mkdir()
    return model / "tex" / "skin.png", model / "meshes" / "ground.png"


@pytest.mark.parametrize("kind", ["folder", "device", "missing", "too large"])
def test_an_asset_that_is_not_a_bounded_regular_file_is_refused_naming_it(
        tmp_path, monkeypatch, kind):
    model = tmp_path / "model"
    scene = arm3_copy(model)
    texture, hfield = _texture_model(model)
    png = bytes.fromhex("89504e470d0a1a0a")  # never decoded: refused before
    hfield.write_bytes(png)
    if kind == "folder":
        texture.mkdir()
        said = f"{texture} is a folder, not a regular file"
    elif kind == "device":
        texture.symlink_to("/dev/zero")
        said = f"{texture} is a character device, not a regular file"
    elif kind == "missing":
        said = f"cannot read {texture}: no such file"
    else:
        from mj_teleop.plant import arms

        texture.write_bytes(png * 1000)
        monkeypatch.setattr(arms, "MAX_MODEL_BYTES", 6000)  # more than the MJCF files
        said = (f"{texture} is 8000 bytes, too large; MuJoCo reads each include, mesh, "
                "texture, height field and skin of the model as a regular file of at most "
                "6000 bytes")
    with pytest.raises(SceneError) as info:
        mt.load_scene(scene)
    follower = model / "follower.xml"
    assert (f"{scene}: arms.slave_file = '{follower}': <texture name='skin' "
            f"file='skin.png'> of {follower}: {said}") in str(info.value), str(info.value)
    if kind != "too large":
        assert str(info.value).endswith(ACCEPTED)


def test_the_height_field_is_found_under_meshdir_and_checked(tmp_path):
    model = tmp_path / "model"
    scene = arm3_copy(model)
    texture, hfield = _texture_model(model)
    texture.write_bytes(b"")
    hfield.mkdir()
    with pytest.raises(SceneError, match=re.escape(
            f"<hfield name='ground' file='ground.png'> of {model / 'follower.xml'}: "
            f"{hfield} is a folder")):
        mt.load_scene(scene)


def test_an_includes_mesh_is_found_where_mujoco_reads_it(tmp_path):
    # A mesh named in an include in a subfolder: MuJoCo 4 reads it beside the include
    # when it is there (not under the main file's meshdir); it is found, checked and
    # listed there, where MuJoCo's own parse names it.
    model = tmp_path / "model"
    scene = arm3_copy(model)
    (model / "parts").mkdir()
    text = (model / "follower.xml").read_text(encoding="utf-8")
    text = text.replace('<mesh name="tool" file="tool.obj"/>', "")
    (model / "follower.xml").write_text(text.replace("<asset>", '<include file="parts/'
                                                     'tool.xml"/><asset>'), encoding="utf-8")
    (model / "parts" / "tool.xml").write_text('<mujoco><asset><mesh name="tool" '
                                              'file="tool.obj"/></asset></mujoco>\n')
    (model / "meshes" / "tool.obj").rename(model / "parts" / "tool.obj")
    s = mt.load_scene(scene)
    files = {k: v for k, v in s.outside_files().items() if ":" in k}
    assert sorted(map(str, files.values())) == [str(model / "parts" / "tool.obj"),
                                                str(model / "parts" / "tool.xml")]
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model / "follower.xml"))
    assert [m.file for m in spec.meshes] == [str(model / "parts" / "tool.obj")]  # MuJoCo's own


# -- item 6: a compile error of the slave's file is the slave's ------------------------


@pytest.mark.parametrize("what, cause", [
    ("zero mass", "mass and inertia of moving bodies must be larger than mjMINVAL; "
                  "Element name 'hand'"),
    ("negative mass", "mass and inertia of moving bodies must be larger than mjMINVAL; "
                      "Element name 'hand'"),
    ("invalid mesh", "at least 4 vertices required; Element name 'tool'")])
def test_a_compile_error_of_the_slaves_file_names_the_slave_key(tmp_path, what, cause):
    model = tmp_path / "model"
    scene = arm3_copy(model)
    follower = model / "follower.xml"
    if what == "invalid mesh":
        (model / "meshes" / "tool.obj").write_text("not a mesh\n", encoding="utf-8")
    else:
        text = follower.read_text(encoding="utf-8")
        mass = "0" if what == "zero mass" else "-1"
        follower.write_text(text.replace('mass="0.3"', f'mass="{mass}"'), encoding="utf-8")
    with pytest.raises(SceneError) as info:
        mt.load_scene(scene)
    message = str(info.value)
    assert message.startswith(f"{scene}: arms.slave_file = '{follower}': MuJoCo cannot "
                              "compile it: Error: "), message
    assert cause in message and "\n" not in message and "master_file" not in message


# -- class 5: a run folder pins every file its model reads ------------------------------


def _short_run(scene: Path, out: Path) -> Path:
    """``out``: a 0.3 s run of ``scene``'s folder, written by the command."""
    code, _, stderr = run_cli(["run", str(scene), "--out", str(out), "-q", "--no-plot",
                               "--set", "sim.duration=0.3"])
    assert code == 0, stderr
    return out


def _pair_with_include(model: Path) -> Path:
    """arm3 whose follower takes its mesh from an include in a subfolder."""
    scene = arm3_copy(model)
    follower = model / "follower.xml"
    text = follower.read_text(encoding="utf-8")
    follower.write_text(text.replace('<mesh name="tool" file="tool.obj"/>', ""),
                        encoding="utf-8")
    add_include(follower, "assets.xml")
    (model / "assets.xml").write_text('<mujoco><asset><mesh name="tool" file="tool.obj"/>'
                                      "</asset></mujoco>\n", encoding="utf-8")
    return scene


def test_a_run_folder_pins_every_file_and_refuses_an_edited_mesh(tmp_path):
    scene = _pair_with_include(tmp_path / "model")
    work = tmp_path / "work"
    work.mkdir()
    out = work / "run"
    code, _, stderr = run_cli(["run", str(scene), "--out", str(out), "-q", "--no-plot",
                               "--set", "sim.duration=0.3"])
    assert code == 0, stderr
    text = (out / "scene.toml").read_text(encoding="utf-8")
    pins = re.search(r"^reads_sha256 = (.*)$", text, flags=re.M).group(1)
    want = [f"{hashlib.sha256((out / name).read_bytes()).hexdigest()}  {name}"
            for name in ("arms/slave/assets.xml", "arms/slave/meshes/tool.obj")]
    assert sorted(eval(pins)) == sorted(want)  # a TOML list of strings is a Python one
    for name in ("assets.xml", "meshes/tool.obj"):
        assert (out / "arms/slave" / name).read_bytes() == (tmp_path / "model" / name
                                                            ).read_bytes()
    # The folder re-runs from its copies, to the same arrays.
    shutil.rmtree(tmp_path / "model")
    s, traj = runfolder.load_run(out)
    again = mt.run(s)
    for name, col in traj.columns.items():
        np.testing.assert_array_equal(again.columns[name], col, err_msg=name)
    # An edited mesh in the copy: refused, naming it and both hashes; nothing written.
    mesh = out / "arms/slave/meshes/tool.obj"
    recorded = hashlib.sha256(mesh.read_bytes()).hexdigest()
    with open(mesh, "a", encoding="utf-8") as f:
        f.write("# edited\n")
    actual = hashlib.sha256(mesh.read_bytes()).hexdigest()
    before = snapshot(work)
    code, stdout, stderr = run_cli(["run", str(out / "scene.toml"), "--out",
                                    str(work / "again"), "-q"])
    assert code == 2 and stdout == ""
    assert (f"arms.slave_file = '{out / 'arms/slave/follower.xml'}': the file it reads, "
            f"{mesh}, changed since the scene was written (its SHA-256 is {actual}, "
            f"arms.reads_sha256 records {recorded}); restore it or clear "
            "arms.reads_sha256") in stderr, stderr
    assert snapshot(work) == before
    with pytest.raises(Exception, match="changed since the scene was written"):
        runfolder.load_run(out)


def test_a_file_the_pinned_model_reads_that_the_folder_does_not_pin_is_refused(tmp_path):
    scene = _pair_with_include(tmp_path / "model")
    out = _short_run(scene, tmp_path / "run")
    # The include (pinned) now reads another mesh than the one pinned.
    copy = out / "arms/slave"
    shutil.copy(copy / "meshes/tool.obj", copy / "meshes/other.obj")
    text = (out / "scene.toml").read_text(encoding="utf-8")
    sha = hashlib.sha256((copy / "assets.xml").read_bytes()).hexdigest()
    (copy / "assets.xml").write_text((copy / "assets.xml").read_text().replace(
        "tool.obj", "other.obj"))
    new = hashlib.sha256((copy / "assets.xml").read_bytes()).hexdigest()
    (out / "scene.toml").write_text(text.replace(sha, new))
    with pytest.raises(SceneError, match=re.escape(
            f"it reads {copy / 'meshes/other.obj'}, which arms.reads_sha256 does not pin")):
        mt.load_scene(out / "scene.toml")


def test_a_folder_written_before_the_pins_still_loads(tmp_path):
    scene = arm3_copy(tmp_path / "model")
    out = _short_run(scene, tmp_path / "run")
    text = (out / "scene.toml").read_text(encoding="utf-8")
    old = re.sub(r"^reads_sha256 = .*\n", "", text, flags=re.M)
    assert old != text
    (out / "scene.toml").write_text(old)
    s = mt.load_scene(out / "scene.toml")
    assert s.arms.reads_sha256 == ()
    assert mt.run(s).complete


# -- class 5: --resume from a sweep's own sweep.toml ----------------------------------


def test_a_sweep_of_a_users_pair_resumes_from_its_own_sweep_toml_running_nothing(
        tmp_path, capsys):
    scene = _pair_with_include(tmp_path / "model")
    out = tmp_path / "sw"
    code, _, stderr = run_cli(["sweep", str(scene), "--grid", "controller.K_m=15,20",
                               "--jobs", "1", "--out", str(out), "-q",
                               "--set", "sim.duration=0.3"])
    assert code == 0, stderr
    first = (out / "sweep.csv").read_text()
    code, stdout, stderr = run_cli(["sweep", str(out / "sweep.toml"), "--jobs", "1",
                                    "--out", str(out), "--resume"])
    assert code == 0, stderr
    assert "(2 resumed, 0 run)" in stdout, stdout
    assert (out / "sweep.csv").read_text() == first
    # The points' identity is the content they read, not where the copies lie.
    from mj_teleop.sweep import load_sweep_toml

    base, _ = load_sweep_toml(out / "sweep.toml")
    assert base.content_hash() == mt.load_scene(scene, ["sim.duration=0.3"]).content_hash()


def test_a_model_naming_a_mesh_by_absolute_path_is_copied_with_the_value_relative(tmp_path):
    # The copy's value is made relative (test_bad_input_edges has the class: the mesh, the
    # meshdir and an include outside the model's folder, re-run with the originals gone):
    # the copy reads the copy, pinned; an edit of the original no longer reaches a re-run.
    model = tmp_path / "model"
    scene = arm3_copy(model)
    follower = model / "follower.xml"
    mesh = model / "meshes" / "tool.obj"
    follower.write_text(follower.read_text(encoding="utf-8").replace(
        'file="tool.obj"', f'file="{mesh}"'), encoding="utf-8")
    out = _short_run(scene, tmp_path / "run")
    text = (out / "scene.toml").read_text(encoding="utf-8")
    sha = hashlib.sha256(mesh.read_bytes()).hexdigest()
    assert 'slave_file = "arms/slave/follower.xml"\nslave_file_sha256 = "' in text
    assert f'reads_sha256 = ["{sha}  arms/slave/meshes/tool.obj"]' in text
    assert 'file="tool.obj"' in (out / "arms" / "slave" / "follower.xml").read_text()
    s, traj = runfolder.load_run(out)
    with open(mesh, "a", encoding="utf-8") as f:
        f.write("# edited\n")
    again = mt.run(s)
    for name, col in traj.columns.items():
        np.testing.assert_array_equal(again.columns[name], col, err_msg=name)


def test_reads_sha256_is_checked_where_it_is_read(tmp_path):
    scene = arm3_copy(tmp_path / "model")
    with pytest.raises(SceneError, match=re.escape(
            f"{scene}: arms.reads_sha256: entry 'abc  meshes/tool.obj': expected '<SHA-256, "
            "64 hex digits>  <path>'")):
        mt.load_scene(scene, ['arms.reads_sha256=["abc  meshes/tool.obj"]'])
    with pytest.raises(SceneError, match=r"arms\.reads_sha256 = .*applies to a user's MJCF "
                                         "only"):
        mt.load_scene("planar2_wall", [f'arms.reads_sha256=["{"0" * 64}  x.obj"]'])
    # A new file for a key drops the pins of the old one's files, as it drops its SHA-256.
    out = _short_run(scene, tmp_path / "run")
    pinned = mt.load_scene(out / "scene.toml")
    assert pinned.arms.reads_sha256
    moved = pinned.with_overrides([f'arms.slave_file="{tmp_path / "model" / "follower.xml"}"'])
    assert moved.arms.reads_sha256 == () and moved.arms.slave_file_sha256 == ""


def test_a_sweep_reading_a_trace_resumes_from_its_own_sweep_toml_running_nothing(tmp_path):
    # The same class as the MJCF pair's: the folder's copy of the trace is the same point.
    (tmp_path / "push.csv").write_text("0,0\n0.1,0.2\n5,0.2\n")
    scene = tmp_path / "s.toml"
    scene.write_text('[sim]\nduration = 0.3\n\n[human]\nprofile = "trace"\n'
                     'file = "push.csv"\n')
    out = tmp_path / "sw"
    code, _, stderr = run_cli(["sweep", str(scene), "--grid", "wall.stiffness=100,200",
                               "--jobs", "1", "--out", str(out), "-q"])
    assert code == 0, stderr
    assert (out / "human_trace.csv").exists()
    first = (out / "sweep.csv").read_text()
    code, stdout, stderr = run_cli(["sweep", str(out / "sweep.toml"), "--jobs", "1",
                                    "--out", str(out), "--resume"])
    assert code == 0, stderr
    assert "(2 resumed, 0 run)" in stdout, stdout
    assert (out / "sweep.csv").read_text() == first
