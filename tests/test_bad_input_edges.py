"""The edges of a video's settings and of a user's MJCF read by absolute path (issue 28).

Video: every size, rate and layout the renderer, the encoder or the panels cannot draw
is refused before anything runs or is written, naming the flag, the value and the
limit; each limit is the one of the part that would fail (matplotlib's smallest panel
text, the GL's largest offscreen buffer, FFmpeg's largest picture and MP4's longest
frame), shown by that part failing just past it and drawing at it.
"""

from __future__ import annotations

import os
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from test_bad_input import snapshot

os.environ.setdefault("MUJOCO_GL", "egl")

from mj_teleop import render, runfolder  # noqa: E402
from mj_teleop.errors import SceneError  # noqa: E402

SCENES = Path(__file__).resolve().parents[1] / "scenes"
SHORT = ["--set", "sim.duration=0.3", "--no-plot", "-q"]


@pytest.fixture(scope="module")
def single(tmp_path_factory) -> Path:
    """A finished 0.3 s free_motion run folder (one link a side)."""
    out = tmp_path_factory.mktemp("single") / "run"
    code, _, err = run_cli(["run", str(SCENES / "free_motion.toml"), "--out", str(out), *SHORT])
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def jointed(tmp_path_factory) -> Path:
    """A finished 0.3 s planar2_wall run folder (two joints a side)."""
    out = tmp_path_factory.mktemp("jointed") / "run"
    code, _, err = run_cli(["run", str(SCENES / "planar2_wall.toml"), "--out", str(out),
                            *SHORT, "--set", "human.t_start=0.1"])
    assert code == 0, err
    return out


def refused(run_dir: Path, flags: list[str], *names: str) -> str:
    """``render RUN_DIR --video FLAGS`` exits 2 naming ``names``, the folder unchanged."""
    before = snapshot(run_dir)
    code, out, err = run_cli(["render", str(run_dir), "--video", "-q", *flags])
    assert code == 2, err
    assert "Traceback" not in err
    for name in names:
        assert name in err, (name, err)
    assert snapshot(run_dir) == before
    return err


def draws(run_dir: Path, tmp_path: Path, flags: list[str]) -> Path:
    video = tmp_path / "v.mp4"
    code, _, err = run_cli(["render", str(run_dir), "--video", str(video), "-q", *flags])
    assert code == 0, err
    assert video.stat().st_size > 0
    return video


# -- the split layout's narrowest frame: matplotlib's panel text ------------------------

@pytest.mark.parametrize("size", ["64x48", "64x64", "96x96", "102x102"])
def test_a_split_video_narrower_than_its_panels_text_is_refused(single, size):
    w, h = size.split("x")
    refused(single, ["--width", w, "--height", h, "--video-layout", "split"],
            f"--width {w}", "--video-layout split", f">= {render.SPLIT_MIN_WIDTH}",
            "--video-layout 3d")
    # The default layout of a single-link run is split: the same refusal without the flag.
    refused(single, ["--width", w, "--height", h], f"--width {w}", "split")


def test_the_split_layouts_minimum_is_matplotlibs(single):
    # Independent of the check: the panels themselves, just below the minimum and at it.
    from mj_teleop.render.panels import Panels

    assert render.SPLIT_MIN_WIDTH == 104
    scene, traj = runfolder.load_run(single)
    with pytest.raises(RuntimeError, match="invalid ppem"):
        Panels(traj, scene, render.SPLIT_MIN_WIDTH - 2, 64)
    assert Panels(traj, scene, render.SPLIT_MIN_WIDTH, 64).image.shape == (64, 104, 3)


def test_a_split_video_at_its_minimum_draws(single, tmp_path):
    draws(single, tmp_path, ["--width", "104", "--height", "40", "--video-layout", "split"])


def test_run_refuses_a_split_video_too_narrow_before_it_runs(tmp_path):
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(SCENES / "free_motion.toml"), "--out", str(out), *SHORT,
                            "--video", "--width", "64", "--height", "48"])
    assert code == 2 and "--width 64" in err and ">= 104" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("size", ["2x2", "64x48", "96x96"])
def test_a_3d_video_has_no_minimum_size(single, jointed, tmp_path, size):
    w, h = size.split("x")
    draws(single, tmp_path, ["--width", w, "--height", h, "--video-layout", "3d"])
    draws(jointed, tmp_path, ["--width", w, "--height", h, "--video-layout", "3d"])


def test_the_api_checks_the_settings_it_is_given(single, tmp_path):
    scene, traj = runfolder.load_run(single)
    path = tmp_path / "v.mp4"
    with pytest.raises(SceneError, match="--width 64: too narrow for --video-layout split"):
        render.write_video(traj, scene, path, render.VideoSettings(64, 48, layout="split"))
    with pytest.raises(SceneError, match="--width 63: must be a positive even number"):
        render.write_video(traj, scene, path, render.VideoSettings(63, 48, layout="3d"))
    assert list(tmp_path.iterdir()) == []


# -- the largest frame: the GL's offscreen buffer, FFmpeg's picture ---------------------

def test_a_side_beyond_the_gls_offscreen_buffer_is_refused(single, jointed):
    most = render.gl_max_size()
    assert most is not None and most >= 1920
    for run_dir in (single, jointed):
        refused(run_dir, ["--width", str(most + 2), "--height", "2", "--video-layout", "3d"],
                f"--width {most + 2}", f"GL_MAX_RENDERBUFFER_SIZE = {most}",
                f"--width {most} or less")
        refused(run_dir, ["--width", "2", "--height", "40000", "--video-layout", "3d"],
                "--height 40000", f"--height {most} or less")
    # A single-link frame within the GL's limit but beyond teleop.xml's buffer: the fix there.
    refused(single, ["--width", "4000", "--height", "2", "--video-layout", "3d"],
            '<global offwidth="4000"/>')


def test_a_jointed_frame_is_not_held_to_the_single_link_models_buffer(jointed, tmp_path):
    # The jointed view makes its buffer the frame's size: teleop.xml's 1920 x 1080 is not
    # its limit (it was refused with the hint to edit teleop.xml, which it does not read).
    video = draws(jointed, tmp_path, ["--width", "2048", "--height", "16", "--fps", "10",
                                      "--video-layout", "3d"])
    import av

    with av.open(str(video)) as c:
        frame = next(c.decode(video=0))
    assert (frame.width, frame.height) == (2048, 16)


def test_the_gls_limit_is_real(jointed, tmp_path):
    # Independent of the check: MuJoCo itself refuses a buffer one step past the GL's side.
    import mujoco

    from mj_teleop.render.jointed import JointedView

    most = render.gl_max_size()
    scene, traj = runfolder.load_run(jointed)
    with pytest.raises(mujoco.FatalError, match="framebuffer is not complete"):
        JointedView(scene, most + 2, 2, traj)


def test_a_picture_larger_than_ffmpeg_takes_is_refused(jointed):
    most = render.gl_max_size()
    side = min(most, 16384)
    if (side + 128) ** 2 <= render.ENCODER_MAX_AREA:
        pytest.skip("this GL's largest square frame is within FFmpeg's picture")
    refused(jointed, ["--width", str(side), "--height", str(side)],
            f"--width {side} --height {side}", "FFmpeg", str(render.ENCODER_MAX_AREA))


def _invalid_argument(exc: BaseException) -> bool:
    """FFmpeg's EINVAL as PyAV raises it: ``av.error.ArgumentError`` on newer releases (18.1.1),
    ``av.error.ValueError`` on the oldest supported 14.0.1; both ``FFmpegError``."""
    import errno

    import av

    return isinstance(exc, av.error.FFmpegError) and exc.errno == errno.EINVAL


def test_ffmpegs_picture_limit_is_real(tmp_path):
    # Independent of the check: FFmpeg opens the encoder at the largest even height the
    # limit allows at 16384 wide and refuses the next even one.
    import av

    tallest = render.ENCODER_MAX_AREA // (16384 + 128) - 128
    tallest -= tallest % 2
    assert tallest == 16128

    def opens(height: int) -> bool:
        c = av.open(str(tmp_path / "a.mp4"), "w", format="mp4")
        try:
            s = c.add_stream("libx264", rate=10)
            s.width, s.height, s.pix_fmt = 16384, height, "yuv420p"
            try:
                list(s.encode(None))  # opens the codec, encodes nothing
            except av.error.FFmpegError as exc:
                if not _invalid_argument(exc):
                    raise
                return False
            return True
        finally:
            c.close()

    assert opens(tallest) and not opens(tallest + 2)


# -- the frame rate ----------------------------------------------------------------------

@pytest.mark.parametrize("fps", ["0", "-1", "nan", "inf", "-inf", "1e-320", "1e-7", "9e-06"])
def test_a_frame_rate_no_mp4_can_hold_is_refused(single, fps):
    refused(single, ["--width", "64", "--height", "64", "--video-layout", "3d", f"--fps={fps}"],
            "--fps", "at least 1e-05")


def test_the_slowest_frame_rate_writes_one_frame(single, tmp_path):
    import av

    video = draws(single, tmp_path, ["--width", "64", "--height", "64", "--video-layout", "3d",
                                     "--fps", "1e-05"])
    with av.open(str(video)) as c:
        assert len(list(c.decode(video=0))) == 1


def test_a_failure_in_the_encoders_flush_is_raised_not_hung(tmp_path):
    # MP4 cannot hold a frame of 131072 s (a 32-bit duration): the muxer fails when the
    # encoder flushes, after the producer's last frame.  Before, the encoder's thread then
    # waited for a second end-of-frames that never came, and the run hung.
    import av

    from mj_teleop.render import video

    c = av.open(str(tmp_path / "f.mp4"), "w", format="mp4")
    s = c.add_stream("libx264", rate=Fraction(1, 131072))
    s.width = s.height = 64
    s.pix_fmt = "yuv420p"
    s.time_base = Fraction(131072, 1)
    raised: list[BaseException] = []

    def encode() -> None:
        try:
            video._encode_all(c, s, iter([np.zeros((64, 64, 3), np.uint8)]), 1, None)
        except Exception as exc:  # noqa: BLE001 - the test looks at it
            raised.append(exc)

    worker = threading.Thread(target=encode, daemon=True)
    worker.start()
    worker.join(60)
    assert not worker.is_alive(), "the encoder hung on a failure in its flush"
    assert raised and _invalid_argument(raised[0]), raised


# -- a user's MJCF naming files by absolute path: copied, the values made relative -------

ARM3 = Path(__file__).resolve().parent / "data" / "arm3"


def _abs_model(tmp_path: Path, how: str) -> tuple[Path, Path, str, str]:
    """tests/data/arm3 in ``tmp_path/model`` with its follower naming a file outside that
    folder by absolute path (``how``); the scene, the outside folder, the follower's text
    and the exact text its copy must hold (only that attribute's value, made relative as
    MuJoCo resolves it, by os.path.relpath: independent of the rewrite)."""
    import shutil

    model, outside = tmp_path / "model", tmp_path / "outside" / "deep"
    shutil.copytree(ARM3, model)
    outside.mkdir(parents=True)
    follower = model / "follower.xml"
    text = follower.read_text(encoding="utf-8")
    if how == "mesh":  # relative to the compiler's meshdir (model/meshes)
        shutil.move(model / "meshes" / "tool.obj", outside / "tool.obj")
        old, new = 'file="tool.obj"', f'file="{outside / "tool.obj"}"'
        rel = f'file="{os.path.relpath(outside / "tool.obj", model / "meshes")}"'
    elif how == "meshdir":  # relative to the main file's folder
        shutil.move(model / "meshes" / "tool.obj", outside / "tool.obj")
        old, new = 'meshdir="meshes"', f'meshdir="{outside}"'
        rel = f'meshdir="{os.path.relpath(outside, model)}"'
    else:  # an include: relative to the main file's folder
        (outside / "opt.xml").write_text('<mujoco><option timestep="0.002"/></mujoco>\n')
        old, new = '<option timestep="0.002"/>', f'<include file="{outside / "opt.xml"}"/>'
        rel = f'<include file="{os.path.relpath(outside / "opt.xml", model)}"/>'
    assert text.count(old) == 1
    written = text.replace(old, new)
    follower.write_text(written, encoding="utf-8")
    return model / "arm3_wall.toml", outside, written, written.replace(new, rel)


@pytest.mark.parametrize("how", ["mesh", "meshdir", "include"])
def test_a_model_naming_a_file_by_absolute_path_re_runs_from_its_copy(tmp_path, how):
    import shutil

    import mj_teleop as mt
    from mj_teleop.plant.arms import absolute_refs

    scene, outside, written, expected = _abs_model(tmp_path, how)
    out = tmp_path / "run"
    code, _, err = run_cli(["run", str(scene), "--out", str(out), "-q", "--no-plot",
                            "--set", "sim.duration=0.3"])
    assert code == 0, err
    s, traj = runfolder.load_run(out)
    copy = Path(s.arms.slave_file)
    assert copy.is_relative_to(out / "arms")
    # Only the attribute's value changed, byte for byte, and the copy names nothing outside.
    assert copy.read_text(encoding="utf-8") == expected != written
    assert absolute_refs("slave_file", str(copy)) == ()
    assert "FILES.sha256" not in {p.name for p in (out / "arms").rglob("*")}
    assert s.content_hash() == mt.load_scene(scene, ["sim.duration=0.3"]).content_hash()
    # The original gone (and the scene's folder with it), the folder re-runs bit for bit.
    shutil.rmtree(outside.parent)
    shutil.rmtree(scene.parent)
    s, traj = runfolder.load_run(out)
    again = mt.run(s)
    assert again.columns.keys() == traj.columns.keys()
    for name, col in traj.columns.items():
        np.testing.assert_array_equal(again.columns[name], col, err_msg=name)
    # An edit of the copied file it read is refused, naming the copy.
    read = next(p for p in (out / "arms").rglob("*")
                if p.is_file() and p.name in ("tool.obj", "opt.xml") and p != copy)
    before = snapshot(tmp_path)
    with open(read, "a", encoding="utf-8") as f:
        f.write("<!-- edited -->\n" if read.suffix == ".xml" else "# edited\n")
    before[str(read.relative_to(tmp_path))] = snapshot(tmp_path)[str(read.relative_to(tmp_path))]
    code, _, err = run_cli(["run", str(out / "scene.toml"), "--out", str(tmp_path / "again"),
                            "-q"])
    assert code == 2, err
    assert f"the file it reads, {read}, changed since" in err and "arms.reads_sha256" in err
    assert snapshot(tmp_path) == before  # nothing written


def test_a_sweep_of_a_model_naming_a_file_by_absolute_path_resumes_running_nothing(tmp_path):
    scene, _, _, _ = _abs_model(tmp_path, "mesh")
    out = tmp_path / "sw"
    code, _, err = run_cli(["sweep", str(scene), "--grid", "controller.K_m=15,20", "--jobs",
                            "1", "--out", str(out), "-q", "--set", "sim.duration=0.3"])
    assert code == 0, err
    first = (out / "sweep.csv").read_text()
    code, stdout, err = run_cli(["sweep", str(out / "sweep.toml"), "--jobs", "1", "--out",
                                 str(out), "--resume"])
    assert code == 0, err
    assert "(2 resumed, 0 run)" in stdout, stdout
    assert (out / "sweep.csv").read_text() == first


def test_the_rewrite_changes_attributes_only_never_a_comment(tmp_path):
    # The text is scanned as the XML parser reads it: a path in a comment is not a value.
    from mj_teleop.plant.arms import absolute_rewrites

    scene, outside, written, _ = _abs_model(tmp_path, "mesh")
    follower = scene.parent / "follower.xml"
    assert absolute_rewrites("slave_file", str(follower)) is not None
    comment = written.replace("<mujoco model", f'<!-- <mesh file="{outside}/x.obj"/> -->\n'
                              "<mujoco model", 1)
    follower.write_text(comment, encoding="utf-8")
    texts, _ = absolute_rewrites("slave_file", str(follower))
    assert f'<!-- <mesh file="{outside}/x.obj"/> -->' in texts[str(follower)].decode()


# -- found by the hostile-input sweep ----------------------------------------------------

@pytest.mark.parametrize("scene", ["free_motion", "planar2_wall"])
@pytest.mark.parametrize("value, names", [
    ("sim.duration=1e308", ["sim.duration = 1e+308", "must be at most 9.0072e+12 s",
                            "9007199254740992"]),
    ("sim.duration=1e13", ["sim.duration = 10000000000000.0", "at most 9.0072e+12 s"]),
    ("sim.control_dt=1e308", ["sim.control_dt = 1e+308", "whole multiple of sim.dt",
                              "at most 0.1 s"]),
])
def test_a_duration_past_the_ticks_a_run_counts_is_refused(tmp_path, scene, value, names):
    # 1e308 s / 1 ms overflowed to inf and round(inf) was an OverflowError (a traceback).
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(SCENES / f"{scene}.toml"), "--out", str(out), "-q",
                            "--set", value])
    assert code == 2 and "Traceback" not in err, err
    assert str(SCENES / f"{scene}.toml") in err
    for name in names:
        assert name in err, (name, err)
    assert list(tmp_path.iterdir()) == []


def test_is_whole_of_an_overflowing_quotient_is_false():
    from mj_teleop.ticks import is_whole

    assert not is_whole(1e308, 1e-3) and not is_whole(float("inf"), 1.0)
    assert is_whole(0.3, 1e-3)


def test_a_jointed_run_checks_the_controllers_it_is_given():
    # The single-link runner checked them; the jointed one called 1.initial_packet.
    import mj_teleop as mt
    from mj_teleop.errors import ArgumentError

    scene = mt.load_scene("planar2_wall", ["sim.duration=0.2", "human.t_start=0.05"])
    with pytest.raises(ArgumentError, match=r"run: controllers: the master \(int\) has no "
                                            "method initial_packet, send, command, update"):
        mt.run(scene, controllers=(1, 2))
    with pytest.raises(ArgumentError, match=r"run: controllers = \(1,\): expected \(master, "
                                            "slave\\)"):
        mt.run(scene, controllers=(1,))


def test_a_value_the_rewrite_cannot_place_leaves_the_model_pinned_where_it_is(tmp_path):
    # A <model file> resolves under its own folders: not rewritten (None), so the run
    # folder names the pair where it is, pinned, as before absolute values were rewritten.
    from mj_teleop.plant.arms import absolute_rewrites
    from mj_teleop.runfolder import _arms_copies

    scene, outside, written, _ = _abs_model(tmp_path, "mesh")
    (outside / "sub.xml").write_text('<mujoco model="sub"><worldbody/></mujoco>\n')
    follower = scene.parent / "follower.xml"
    follower.write_text(written.replace(
        "<asset>", f'<asset>\n    <model name="sub" file="{outside / "sub.xml"}"/>', 1),
        encoding="utf-8")
    assert absolute_rewrites("slave_file", str(follower)) is None
    names, texts, dirs = _arms_copies({"arms.slave_file": follower})
    assert names == {"arms.slave_file": ""} and texts == {} and dirs == []


def test_a_joint_named_with_a_slash_names_one_file(tmp_path):
    # A two-file pair's joints are slave/shoulder: identify wrote identify_slave/shoulder.png
    # into a folder that is not there (ENOENT after minutes of experiments; nothing kept).
    from types import SimpleNamespace

    from matplotlib.figure import Figure

    from mj_teleop.files import file_part
    from mj_teleop.identify_jointed import JointedIdentification

    assert file_part("slave/shoulder") == "slave_shoulder"
    assert [file_part(n) for n in ("..", ".", "", "a\0b", "ok")] == ["_", "_", "_", "a_b", "ok"]
    fake = SimpleNamespace(names=("slave/shoulder", "slave/elbow"),
                           arrays=lambda: {"w": np.zeros(1)}, summary=lambda: {},
                           plot=lambda i: Figure(figsize=(1, 1)))
    out = tmp_path / "id"
    paths = JointedIdentification.save(fake, out)
    assert sorted(p.name for p in out.iterdir()) == [
        "identify.json", "identify.npz", "identify_slave_elbow.png",
        "identify_slave_shoulder.png"]
    assert all(p.parent == out for p in paths)
