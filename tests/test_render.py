"""Video of a run (render.py, cli/render.py): properties, not golden pixels (STYLE.md §11).

A short contact_wall run at a small size; the slave is checked to be where
the physics puts it by projecting its tip through the camera.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

import av  # noqa: E402
import mujoco  # noqa: E402

from mj_teleop import cli, render  # noqa: E402
from mj_teleop.plant import Plant  # noqa: E402
from mj_teleop.scene import load_scene  # noqa: E402
from mj_teleop.scene.blocks import plant_params  # noqa: E402
from mj_teleop.trajectory import Trajectory  # noqa: E402

W, H, FPS = 320, 180, 30  # 16:9, the aspect the cameras are framed for
RUN = ["run", "contact_wall", "--set", "sim.duration=3.0", "-q"]


def decode(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run")
    rc = cli.main([*RUN, "--out", str(out), "--video", "--width", str(W), "--height", str(H),
                   "--video-layout", "3d"])
    assert rc == 0
    return out


@pytest.fixture(scope="module")
def frames(run_dir) -> list[np.ndarray]:
    return decode(run_dir / "run.mp4")


@pytest.mark.slow
def test_video_has_one_frame_per_1_over_fps_at_the_requested_size(run_dir, frames):
    traj = Trajectory.load(run_dir / "trajectory.npz")
    # Frames at k / fps for every k whose time is within the run (the last tick is t[-1]).
    expected = sum(1 for k in range(10 * len(traj)) if k / FPS <= traj["t"][-1] + 1e-12)
    assert len(frames) == expected == 90
    assert all(f.shape == (H, W, 3) for f in frames)


def test_frames_are_not_blank_and_change(frames):
    assert all(f.std() > 10 for f in frames)
    diffs = [np.abs(f.astype(int) - frames[0].astype(int)).mean() for f in frames]
    assert max(diffs) > 1.0


def _project(plant: Plant, camera: str, point: np.ndarray) -> tuple[int, int]:
    """Pixel (column, row) of a world point: pinhole from fovy, pose from cam_xpos/cam_xmat."""
    m, d = plant.model, plant.data
    cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    rot = d.cam_xmat[cid].reshape(3, 3)  # columns: camera x (right), y (up), z (backward)
    p = rot.T @ (point - d.cam_xpos[cid])
    f = 0.5 * H / math.tan(0.5 * math.radians(m.cam_fovy[cid]))
    return int(round(0.5 * W + f * p[0] / -p[2])), int(round(0.5 * H - f * p[1] / -p[2]))


def _is_slave_orange(frame: np.ndarray, col: int, row: int) -> bool:
    r, g, b = np.median(frame[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3), axis=0)
    return r - b > 80 and r - g > 40


def test_slave_is_drawn_where_the_physics_puts_it(run_dir, frames):
    scene = load_scene(run_dir / "scene.toml")
    traj = Trajectory.load(run_dir / "trajectory.npz")
    times = np.arange(len(frames)) / FPS
    x_s = np.interp(times, traj["t"], traj["x_s"])
    k_a, k_b = 0, int(np.argmax(x_s))
    assert x_s[k_b] - x_s[k_a] > 0.2  # the tip moves ~2 cm: well clear of itself
    plant = Plant(plant_params(scene))
    pixels = []
    for k in (k_a, k_b):
        x_m = np.interp(times[k], traj["t"], traj["x_m"])
        plant.set_state(x_m, x_s[k])
        pixels.append(_project(plant, "overview", plant.data.site_xpos[plant.tip_site_s].copy()))
    (ca, ra), (cb, rb) = pixels
    assert abs(ca - cb) + abs(ra - rb) > 6
    assert _is_slave_orange(frames[k_a], ca, ra)
    assert _is_slave_orange(frames[k_b], cb, rb)
    assert not _is_slave_orange(frames[k_b], ca, ra)
    assert not _is_slave_orange(frames[k_a], cb, rb)


def test_render_of_a_saved_run_gives_the_same_frames(run_dir, frames):
    again = run_dir / "again.mp4"
    rc = cli.main(["render", str(run_dir), "--video", str(again), "--width", str(W),
                   "--height", str(H), "--video-layout", "3d", "-q"])
    assert rc == 0
    other = decode(again)
    assert len(other) == len(frames)
    assert all(np.array_equal(a, b) for a, b in zip(frames, other, strict=True))
    # The encoder is run with fixed threads and no timestamps: the bytes agree too.
    assert again.read_bytes() == (run_dir / "run.mp4").read_bytes()
    assert not (run_dir / "run.rrd").exists()  # only what was asked for


def test_interpolation_is_exact_on_ticks_and_linear_between():
    t = np.arange(0, 1.001, 0.001)
    cols = {c: np.zeros_like(t) for c in
            ("x_m", "x_s", "v_m", "v_s", "x_m_T", "x_s_T", "v_m_T", "v_s_T", "u_m", "u_s", "f_h",
             "f_h_hat", "f_e", "f_e_hat", "f_h_hat_T", "f_e_hat_T", "s_m", "s_s", "wall_x",
             "channel_energy", "delay_m2s", "delay_s2m")}
    cols["x_s"] = t ** 2
    cols["delay_m2s"] = 0.1 + (np.arange(len(t)) % 7) * 0.001  # a sawtooth of ages
    flags = {c: np.zeros(len(t), bool) for c in ("contact", "fresh_m2s", "fresh_s2m")}
    traj = Trajectory(columns={"t": t, **flags, **cols})
    times = render.frame_times(traj, 30)
    assert len(times) == 31 and times[-1] == pytest.approx(1.0)
    s = render.sample(traj, times)
    i = np.floor(times / 0.001 + 1e-9).astype(int)
    i = np.minimum(i, len(t) - 2)
    w = times / 0.001 - i
    assert np.allclose(s["x_s"], (1 - w) * t[i] ** 2 + w * t[i + 1] ** 2, rtol=0, atol=1e-15)
    assert s["x_s"][3] == t[100] ** 2  # 0.1 s is a tick: no interpolation error at all
    # The caption's delays are held from the last tick at or before the frame, never mixed.
    held = render.sample_held(traj, times)
    i = np.floor(times / 0.001 + 1e-9).astype(int)
    np.testing.assert_array_equal(held["delay_m2s"], cols["delay_m2s"][i])
    assert held["delay_m2s"][3] == cols["delay_m2s"][100]


@pytest.mark.parametrize("flags, message", [
    (["--camera", "side"], "cameras: overview, top"),
    (["--width", "4000"], 'offwidth="4000"'),
    (["--height", "2000"], 'offheight="2000"'),
    (["--width", "321"], "even"),
    (["--fps", "0"], "--fps"),
])
def test_bad_video_flags_exit_2_and_write_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "out"
    rc = cli.main([*RUN, "--out", str(out), "--video", *flags])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_unwritable_video_path_exits_2_and_writes_nothing(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = tmp_path / "out"
    rc = cli.main([*RUN, "--out", str(out), "--video", str(blocker / "run.mp4")])
    assert rc == 2
    assert "is not a folder" in capsys.readouterr().err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_no_gl_backend_exits_2_with_the_install_command(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(render.gl, "_backend", None)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # not installed here
    # Keep PyOpenGL on EGL for the rest of the session: mujoco.osmesa then refuses at once.
    monkeypatch.setenv("PYOPENGL_PLATFORM", os.environ.get("PYOPENGL_PLATFORM", "egl"))
    out = tmp_path / "out"
    rc = cli.main([*RUN, "--out", str(out), "--video"])
    assert rc == 2
    assert "apt-get install libosmesa6" in capsys.readouterr().err
    assert not out.exists()


def test_a_failure_while_rendering_leaves_no_partial_video(run_dir, tmp_path, monkeypatch):
    scene = load_scene(run_dir / "scene.toml")
    traj = Trajectory.load(run_dir / "trajectory.npz")
    real = render.FrameRenderer.render
    calls = []

    def failing(self, *args):
        calls.append(1)
        if len(calls) > 20:
            raise RuntimeError("boom")
        return real(self, *args)

    monkeypatch.setattr(render.FrameRenderer, "render", failing)
    with pytest.raises(RuntimeError, match="boom"):
        render.write_video(traj, scene, tmp_path / "v.mp4", render.VideoSettings(W, H))
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------
# The split layout: the 3D view above plot.py's panels, a cursor at the frame's time
# ---------------------------------------------------------------------------

SW, SH = 640, 360  # split frames are checked at a size where the panels' pixels are distinct


@pytest.fixture(scope="module")
def split(run_dir):
    scene = load_scene(run_dir / "scene.toml")
    traj = Trajectory.load(run_dir / "trajectory.npz")
    fr = render.FrameRenderer(scene, SW, SH, "overview", layout="split", traj=traj)
    yield fr, traj
    fr.close()


def _frame_at(fr, traj, t: float) -> np.ndarray:
    s = render.sample(traj, np.array([t]))
    return fr.render(t, *(float(s[c][0]) for c in render.PLAYBACK_COLUMNS)).copy()


def _cursor_columns(frame: np.ndarray, top: int, box) -> list[int]:
    """Columns of one panel box where a vertical run of cursor-coloured pixels spans the box."""
    x0, x1, r0, r1 = box
    rows = frame[top + int(math.ceil(r0)) + 1:top + int(r1) - 1, int(x0):int(x1) + 1].astype(int)
    hit = np.all(np.abs(rows - np.array(render.CURSOR_RGB)) <= 2, axis=2).mean(axis=0) > 0.9
    return [int(x0) + int(c) for c in np.flatnonzero(hit)]


def test_split_frame_size_and_its_panels_are_drawn(split):
    fr, traj = split
    frame = _frame_at(fr, traj, 1.0)
    assert frame.shape == (SH, SW, 3)
    assert fr.view_height == SH // 2
    view, panels = frame[:fr.view_height], frame[fr.view_height:]
    assert view.std() > 10 and panels.std() > 10
    # The panels carry the plot's lines: the master's blue and the slave's orange (thin and
    # anti-aliased at this size, so by hue, not by exact colour).
    r, g, b = (panels[:, :, i].astype(int) for i in range(3))
    assert np.sum(b - r > 60) > 500 and np.sum(r - b > 60) > 500
    # The boxes are the axes: each box's left edge is a spine, darker than the pixels just
    # inside it and outside it (an anti-aliased grey at this size).
    for x0, _, r0, r1 in fr.panel_boxes:
        rows = slice(int(math.ceil(r0)) + 2, int(r1) - 2)
        col = int(math.floor(x0))
        spine = panels[rows, col:col + 2].min(axis=1).mean()
        assert spine < 170
        assert spine < 0.7 * panels[rows, col + 4].mean()
        assert spine < 0.7 * panels[rows, col - 3].mean()


def test_split_cursor_sits_at_the_frames_time_on_every_panel(split):
    fr, traj = split
    t_first, t_last = float(traj["t"][0]), float(traj["t"][-1])
    found = {}
    for t in (0.5, 2.4):
        frame = _frame_at(fr, traj, t)
        for i, box in enumerate(fr.panel_boxes):
            x0, x1 = box[0], box[1]
            expected = x0 + (t - t_first) / (t_last - t_first) * (x1 - x0)  # the axis' linear map
            cols = _cursor_columns(frame, fr.view_height, box)
            assert len(cols) == 2, (t, i, cols)  # 2 pixels wide, nowhere else
            assert abs(np.mean(cols) - expected) <= 1.0, (t, i, cols, expected)
            found[t, i] = np.mean(cols)
    for i in range(len(fr.panel_boxes)):
        x0, x1 = fr.panel_boxes[i][:2]
        moved = found[2.4, i] - found[0.5, i]
        assert moved == pytest.approx(1.9 / (t_last - t_first) * (x1 - x0), abs=1.0)


def _pinhole(fr, point: np.ndarray) -> tuple[int, int]:
    """The test's own pinhole through the renderer's (moved) camera, on the 3D view's size."""
    m, d = fr.model, fr.data
    cid = fr.camera_id
    rot = d.cam_xmat[cid].reshape(3, 3)
    p = rot.T @ (point - d.cam_xpos[cid])
    f = 0.5 * fr.view_height / math.tan(0.5 * math.radians(m.cam_fovy[cid]))
    return (int(round(0.5 * SW + f * p[0] / -p[2])),
            int(round(0.5 * fr.view_height - f * p[1] / -p[2])))


def test_split_view_is_framed_on_the_arms_and_shows_the_slave_where_it_is(split):
    fr, traj = split
    t = 2.0
    frame = _frame_at(fr, traj, t)
    x_m, x_s = (float(np.interp(t, traj["t"], traj[c])) for c in ("x_m", "x_s"))
    cfg = fr._scene_cfg
    plant = Plant(plant_params(load_scene(Path(cfg.path)) if cfg.path else cfg))
    plant.set_state(x_m, x_s)
    col, row = _pinhole(fr, plant.data.site_xpos[plant.tip_site_s].copy())
    assert _is_slave_orange(frame, col, row)
    # The arms fill the view: what is not floor spans most of its width.
    view = frame[fr._band_h:fr.view_height].astype(int)
    floor = np.median(view.reshape(-1, 3), axis=0)
    drawn = np.abs(view - floor).max(axis=2) > 40
    cols = np.flatnonzero(drawn.any(axis=0))
    assert cols[0] < 0.12 * SW and cols[-1] > 0.88 * SW
    rows = np.flatnonzero(drawn.any(axis=1))
    assert rows[-1] - rows[0] > 0.6 * view.shape[0]


def test_arms_are_labelled_under_their_bases(split, monkeypatch):
    fr, traj = split
    frame = _frame_at(fr, traj, 1.0)
    assert len(fr._labels) == 2
    monkeypatch.setattr(fr, "_labels", [])
    bare = _frame_at(fr, traj, 1.0)
    changed = np.any(frame != bare, axis=2)
    under = np.zeros_like(changed)
    for text, body in (("master", "master_base"), ("slave", "slave_base")):
        anchor = fr.model.body(body).pos + np.array([0.0, -render.LABEL_OFFSET, 0.0])
        col, row = _pinhole(fr, anchor)
        box = (slice(row - 1, row + 20), slice(col - 30, col + 30))
        rgb = np.array(render.LABEL_RGB[text])
        ink = [np.all(np.abs(f[box].astype(int) - rgb) <= 40, axis=2).sum() for f in (frame, bare)]
        assert ink[0] >= 10 and ink[1] == 0, (text, ink)
        under[box] = True
    # The labels change the frame under the projected anchors and nowhere else.
    assert changed.sum() > 40 and not np.any(changed & ~under)


@pytest.mark.parametrize("value, text", [
    (-0.0, "+0.000"), (-1e-12, "+0.000"), (-0.0004, "+0.000"), (0.0004, "+0.000"),
    (-0.0006, "-0.001"), (0.2974, "+0.297"), (-1.5, "-1.500"),
])
def test_signed_never_prints_minus_zero(value, text):
    assert render.signed(value) == text


def test_caption_shows_plus_zero_for_a_tiny_negative_force(split, monkeypatch):
    fr, traj = split
    seen = []
    monkeypatch.setattr(fr, "_draw_caption", lambda frame, text: seen.append(text))
    fr.render(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3e-7)
    assert "f_e = +0.000 N m" in seen[0] and "-0.000" not in seen[0]


def test_the_caption_names_the_scene_as_the_plots_title_does():
    # issue 30: "the caption with scene, kind and delays"; a run folder records the name,
    # so a video made by `run` and one made by `render` of its folder caption alike
    from mj_teleop.render.overlay import Caption

    scene = load_scene("contact_wall")
    assert Caption(scene, 640, 360).text(1.0, 0.5).startswith(
        "t =  1.000 s   contact_wall: smc  theta = (0.6, 0.6)  T1 = 0.1 s  T2 = 0.1 s")


def test_caption_shows_each_directions_current_delay(split, monkeypatch):
    fr, traj = split
    seen = []
    monkeypatch.setattr(fr, "_draw_caption", lambda frame, text: seen.append(text))
    fr.render(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1234, 0.0)
    assert "delay m->s +0.123 s  s->m +0.000 s" in seen[0]


@pytest.mark.slow
def test_split_video_of_a_run_and_of_its_render_are_the_same_bytes(run_dir, tmp_path):
    a, b = tmp_path / "run" , tmp_path / "b.mp4"
    assert cli.main([*RUN, "--out", str(a), "--video", "--width", str(W), "--height",
                     str(H)]) == 0  # split is the default
    assert cli.main(["render", str(a), "--video", str(b), "--width", str(W), "--height",
                     str(H), "--video-layout", "split", "-q"]) == 0
    assert b.read_bytes() == (a / "run.mp4").read_bytes()
    frames = decode(b)
    assert frames[0].shape == (H, W, 3)
    assert not np.array_equal(decode(run_dir / "run.mp4")[0], frames[0])  # not the 3d layout


@pytest.mark.parametrize("flags, message", [
    (["--video-layout", "side"], "layouts: split, 3d"),
    (["--video-layout", "split", "--width", "640", "--height", "200"], "too low"),
])
def test_bad_layout_flags_exit_2_and_write_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "out"
    assert cli.main([*RUN, "--out", str(out), "--video", *flags]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()
