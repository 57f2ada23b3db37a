"""Offscreen video of a run: MuJoCo's OpenGL renderer, encoded to H.264 MP4 with PyAV.

Playback, not simulation (STYLE.md §4): a finished ``Trajectory`` is put back
into a ``Plant(scene)`` frame by frame.  Frame k shows sim time k / fps.  The
trajectory is sampled on the grid t_i = i dt, and k / fps is in general not on
it (dt = 1 ms, fps = 30: 33.33 ms), so every drawn quantity is interpolated
linearly between the two neighbouring ticks (``sample``); where k / fps is a
tick, the sample is that tick's value exactly.

What a frame shows: the master (blue) and the slave (orange) arms with their
wall; a translucent ghost of each arm's delayed counterpart, drawn on its own
base just under the arms' plane (x_s^T on the master's, x_m^T on the
slave's: what each side receives); the contact force f_e / link_length as
an arrow at the slave's tip along the wall normal, scaled
``ARROW_M_PER_N``; and a caption (time, controller, theta, delays, f_e).

The GL context.  ``import mujoco`` reads ``MUJOCO_GL`` once and picks its
backend then (glfw when unset, which needs a display), and this package
imports mujoco long before a video is asked for.  So the context is made
here, from ``mujoco.egl`` or ``mujoco.osmesa`` directly (``gl_backend``), and
the drawing uses the calls ``mujoco.Renderer`` makes (``mjv_updateScene``,
``mjr_render``, ``mjr_readPixels``) on that context, with the frame buffer
allocated once.

Encoding: libx264, yuv420p, a fixed thread count and no wall-clock metadata,
so identical input gives identical bytes on a given machine and library
build; the file is written to a temporary name in the target folder and
renamed at the end, so an error leaves no partial video.
"""

from __future__ import annotations

import importlib
import math
import os
import queue
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import mujoco
import numpy as np

from mj_teleop.errors import RenderError, SceneError
from mj_teleop.plant import TIP_RADIUS, Plant
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory, atomic_output

#: Headless GL backends tried in order when ``MUJOCO_GL`` is unset, and how to install each.
BACKENDS: tuple[str, ...] = ("egl", "osmesa")
INSTALL_HINT = {
    "egl": "apt-get install libegl1 libgl1-mesa-dri",
    "osmesa": "apt-get install libosmesa6",
}
#: Contact-force arrow length per newton (m/N): 3 N (0.3 N·m on a 0.1 m link) -> 6 cm.
ARROW_M_PER_N = 0.02
ARROW_WIDTH = 0.003
GHOST_ALPHA = 0.35
#: The ghosts are drawn this far (m) below the arms' plane, under the link (4 mm half-thick)
#: and above the floor (20 mm down): the real arm hides its ghost where they overlap, so the
#: ghost shows only where it differs, and never tints the arm itself.
GHOST_DROP = 0.009
GHOST_TIP_RADIUS = 0.005
#: Colours of the ghosts and the arrow (the arms' own come from the model's materials).
MASTER_RGBA = (0.20, 0.45, 0.80)
SLAVE_RGBA = (0.85, 0.40, 0.15)
ARROW_RGBA = (0.85, 0.10, 0.65, 1.0)
#: libx264 settings: speed over size (the scene is simple), fixed threads for determinism.
X264_OPTIONS = {"preset": "superfast", "crf": "20"}
X264_THREADS = 2

#: The columns playback reads (interpolated per frame).
PLAYBACK_COLUMNS = ("x_m", "x_s", "x_m_T", "x_s_T", "wall_x", "f_e")

_backend: tuple[str, Callable[..., object]] | None = None


# ---------------------------------------------------------------------------
# GL backend and the model's limits
# ---------------------------------------------------------------------------


def gl_backend() -> tuple[str, Callable[..., object]]:
    """The headless GL backend: ``(name, GLContext class)``, probed once per process.

    ``MUJOCO_GL`` set: that backend only (``egl``, ``osmesa``, or mujoco's own
    choice for any other value).  Unset: ``egl``, then ``osmesa``; the one that
    works is written back to ``MUJOCO_GL`` for child processes.

    Raises:
      RenderError: no backend could make a context; the message has the fix.
    """
    global _backend
    if _backend is not None:
        return _backend
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    names = (requested,) if requested else BACKENDS
    failures = []
    for name in names:
        try:
            if name in INSTALL_HINT:
                cls = importlib.import_module(f"mujoco.{name}").GLContext
            else:
                cls = mujoco.GLContext
            ctx = cls(16, 16)
            ctx.make_current()
            ctx.free()
        except Exception as exc:  # noqa: BLE001 - any failure means "not this backend"
            failures.append(f"{name}: {type(exc).__name__}: {exc}")
            continue
        if not requested:
            os.environ["MUJOCO_GL"] = name
        _backend = (name, cls)
        return _backend
    fixes = "; ".join(f"for {n}: {INSTALL_HINT[n]}" for n in names if n in INSTALL_HINT)
    raise RenderError(
        "no working headless OpenGL backend for the video "
        f"(MUJOCO_GL={requested or 'unset'}; tried {', '.join(names)}). "
        f"Install one ({fixes or 'or set MUJOCO_GL=egl or osmesa'}), "
        "or leave out --video. Details: " + " | ".join(failures))


def model_limits(model: mujoco.MjModel | None = None) -> tuple[list[str], int, int]:
    """The model's camera names and offscreen buffer size (offwidth, offheight)."""
    if model is None:
        from mj_teleop._resources import model_path

        model = mujoco.MjModel.from_xml_path(str(model_path()))
    cams = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    g = model.vis.global_
    return cams, int(g.offwidth), int(g.offheight)


def check_video_settings(width: int, height: int, fps: float, camera: str,
                         model: mujoco.MjModel | None = None) -> None:
    """Refuse settings the renderer or the encoder cannot honour (``SceneError``, exit 2)."""
    cams, offw, offh = model_limits(model)
    if camera not in cams:
        raise SceneError(f"--camera {camera!r}: no such camera in models/teleop.xml "
                         f"(cameras: {', '.join(cams)})")
    for flag, value in (("--width", width), ("--height", height)):
        if value <= 0 or value % 2:
            raise SceneError(f"{flag} {value}: must be a positive even number "
                             "(H.264 with yuv420p halves the colour planes)")
    if width > offw or height > offh:
        attr, limit, value = (("offwidth", offw, width) if width > offw
                              else ("offheight", offh, height))
        raise SceneError(
            f"--{'width' if attr == 'offwidth' else 'height'} {value} is larger than the model's "
            f"offscreen framebuffer ({offw}x{offh}). Use a smaller size, or raise it in "
            f'models/teleop.xml: <visual><global {attr}="{value}"/></visual>')
    if not (fps > 0 and math.isfinite(fps)):
        raise SceneError(f"--fps {fps}: must be > 0 (frames per second)")


# ---------------------------------------------------------------------------
# Playback: which state each frame shows
# ---------------------------------------------------------------------------


def fps_fraction(fps: float) -> Fraction:
    """``fps`` as an exact fraction (30 -> 30, 29.97 -> 2997/100)."""
    return Fraction(str(fps)).limit_denominator(1_000_000)


def frame_times(traj: Trajectory, fps: float) -> np.ndarray:
    """Sim times k / fps of the frames, k = 0, 1, ... up to the last tick (inclusive)."""
    t = traj["t"]
    if len(t) == 0:
        return np.zeros(0)
    rate = fps_fraction(fps)
    # floor(t_last * fps) with a nano-tick of slack so a frame exactly on the last tick counts.
    n = int(math.floor(float(t[-1]) * float(rate) + 1e-9)) + 1
    k = np.arange(n)
    return k * (rate.denominator / rate.numerator)


def sample(traj: Trajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    """``PLAYBACK_COLUMNS`` at ``times``, linear between ticks, exact on them."""
    t = traj["t"]
    return {c: np.interp(times, t, traj[c]) for c in PLAYBACK_COLUMNS}


# ---------------------------------------------------------------------------
# Drawing
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoSettings:
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    camera: str = "overview"


class FrameRenderer:
    """Draws frames of one scene offscreen; ``render(state)`` returns an (H, W, 3) uint8 view.

    The returned array is a view into one buffer (top row first) that the next
    call overwrites; copy it to keep it.
    """

    def __init__(self, scene: Scene, width: int = 1280, height: int = 720,
                 camera: str = "overview", caption: bool = True):
        self.plant = Plant(scene)
        m = self.model = self.plant.model
        self.data = self.plant.data
        check_video_settings(width, height, 1.0, camera, m)
        _, ctx_cls = gl_backend()
        self.width, self.height = width, height
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.caption = caption
        self._scene_cfg = scene
        self._qw = self.plant.qw
        self._ell = scene.plant.link_length
        self._base_m = m.body("master_base").pos.copy()
        self._base_s = m.body("slave_base").pos.copy()
        self._gl = ctx_cls(width, height)
        self._gl.make_current()
        self._mjv = mujoco.MjvScene(m, maxgeom=m.ngeom + 16)
        self._con = mujoco.MjrContext(m, int(mujoco.mjtFontScale.mjFONTSCALE_100.value))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value), self._con)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.camera_id
        self._opt = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), dtype=np.uint8)
        c, ch = scene.controller, scene.channel
        self._caption_head = (f"{c.kind}  theta = ({c.theta_m:g}, {c.theta_s:g})  "
                              f"T1 = {ch.T1:g} s  T2 = {ch.T2:g} s")
        self._tangent = self._wall_tangent()
        # The camera looks down on the floor: haze only costs fill rate under software GL.
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0
        if caption:
            from PIL import ImageFont

            size = max(10, height // 40)
            self._font = ImageFont.load_default(size=size)
            self._band_h = int(size * 1.6)

    def _wall_tangent(self) -> np.ndarray:
        """The wall normal the tip pushes along (world): the mount's local +x."""
        m = self.model
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, m.body_quat[self.plant.body_mount])
        return mat.reshape(3, 3)[:, 0].copy()

    def set_state(self, x_m: float, x_s: float, wall_x: float) -> None:
        d = self.data
        d.qpos[self.plant.qm], d.qpos[self.plant.qs], d.qpos[self._qw] = x_m, x_s, wall_x
        mujoco.mj_forward(self.model, d)

    def render(self, t: float, x_m: float, x_s: float, x_m_T: float, x_s_T: float,
               wall_x: float, f_e: float) -> np.ndarray:
        """One frame at sim time ``t`` (the values are the trajectory's at t)."""
        self.set_state(x_m, x_s, wall_x)
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        self._ghost(self._base_m, x_s_T, SLAVE_RGBA)
        self._ghost(self._base_s, x_m_T, MASTER_RGBA)
        self._arrow(f_e)
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        frame = self._buf[::-1]  # GL's first row is the bottom one
        if self.caption:
            self._draw_caption(frame, f"t = {t:6.3f} s   {self._caption_head}   "
                                      f"f_e = {f_e:+.3f} N m")
        return frame

    def _draw_caption(self, frame: np.ndarray, text: str) -> None:
        """Text on a dark band across the top, drawn on the CPU into that band only.

        (``mjr_overlay`` costs more than the whole scene under software GL.)
        """
        from PIL import Image, ImageDraw

        band = frame[: self._band_h]
        img = Image.fromarray(np.ascontiguousarray(band))
        draw = ImageDraw.Draw(img)
        draw.rectangle((0, 0, self.width, self._band_h), fill=(30, 30, 34))
        draw.text((self._band_h // 4, self._band_h // 6), text, fill=(235, 235, 235),
                  font=self._font)
        band[...] = np.asarray(img)

    def _add_geom(self) -> mujoco.MjvGeom:
        s = self._mjv
        if s.ngeom >= s.maxgeom:  # pragma: no cover - maxgeom leaves room for 16
            raise RenderError("renderer scene is full")
        g = s.geoms[s.ngeom]
        s.ngeom += 1
        return g

    def _ghost(self, base: np.ndarray, angle: float, rgb: tuple[float, float, float]) -> None:
        """A translucent capsule and tip of the other arm at its delayed angle (under the arm)."""
        root = base - np.array([0.0, 0.0, GHOST_DROP])
        tip = root + self._ell * np.array([math.cos(angle), math.sin(angle), 0.0])
        rgba = np.array([*rgb, GHOST_ALPHA], dtype=np.float32)
        g = self._add_geom()
        mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_CAPSULE), np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba)
        mujoco.mjv_connector(g, int(mujoco.mjtGeom.mjGEOM_CAPSULE), 0.4 * TIP_RADIUS,
                             root, tip)
        g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)
        g = self._add_geom()
        mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_SPHERE), np.full(3, GHOST_TIP_RADIUS), tip,
                            np.eye(3).ravel(), rgba)
        g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)

    def _arrow(self, f_e: float) -> None:
        """The contact force on the slave's tip, f_e / link_length, pushing back off the wall.

        Its tail is on the tip sphere's far side from the wall, so the tip itself stays visible.
        """
        force = f_e / self._ell
        if force <= 0.0:
            return
        tip = self.data.site_xpos[self.plant.tip_site_s]
        back = -self._tangent
        start = tip + TIP_RADIUS * back
        end = start + ARROW_M_PER_N * force * back
        g = self._add_geom()
        mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_ARROW), np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), np.array(ARROW_RGBA, dtype=np.float32))
        mujoco.mjv_connector(g, int(mujoco.mjtGeom.mjGEOM_ARROW), ARROW_WIDTH, start, end)
        g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)

    def frames(self, traj: Trajectory, fps: float) -> Iterator[np.ndarray]:
        """Every frame of the trajectory at ``fps`` (views; see the class docstring)."""
        times = frame_times(traj, fps)
        s = sample(traj, times)
        for k, t in enumerate(times):
            yield self.render(float(t), s["x_m"][k], s["x_s"][k], s["x_m_T"][k],
                              s["x_s_T"][k], s["wall_x"][k], s["f_e"][k])

    def close(self) -> None:
        if self._con is not None:
            self._gl.make_current()
            self._con.free()
            self._con = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------
# Encoding
# ---------------------------------------------------------------------------


def write_video(traj: Trajectory, scene: Scene, path: str | Path,
                settings: VideoSettings = VideoSettings(),
                progress: Callable[[int, int], None] | None = None) -> Path:
    """Render ``traj`` and write an H.264 MP4 to ``path`` (temp file, then rename).

    Rendering (this thread, plus Mesa's) and encoding (a worker thread, libx264's
    own threads) overlap through a short queue of frame copies.

    Returns the path.  Raises ``RenderError`` if GL is unavailable.
    """
    import av

    path = Path(path)
    times = frame_times(traj, settings.fps)
    total = len(times)
    rate = fps_fraction(settings.fps)
    with atomic_output(path, suffix=".mp4") as tmp:
        with FrameRenderer(scene, settings.width, settings.height, settings.camera) as fr:
            container = av.open(str(tmp), mode="w", format="mp4")
            try:
                stream = container.add_stream("libx264", rate=rate)
                stream.width, stream.height = settings.width, settings.height
                stream.pix_fmt = "yuv420p"
                stream.time_base = Fraction(rate.denominator, rate.numerator)
                stream.options = dict(X264_OPTIONS)
                stream.codec_context.thread_count = X264_THREADS
                _encode_all(container, stream, fr.frames(traj, settings.fps), total, progress)
            finally:
                container.close()
    return path


_DONE = object()


def _encode_all(container, stream, frames: Iterator[np.ndarray], total: int,
                progress: Callable[[int, int], None] | None) -> None:
    import av

    q: queue.Queue = queue.Queue(maxsize=4)
    failure: list[BaseException] = []

    def encoder() -> None:
        try:
            while True:
                item = q.get()
                if item is _DONE:
                    break
                k, rgb = item
                frame = av.VideoFrame.from_ndarray(rgb, format="rgb24")
                frame.pts = k
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
            failure.append(exc)
            while q.get() is not _DONE:  # drain so the producer never blocks
                pass

    worker = threading.Thread(target=encoder, name="mj-teleop-encoder", daemon=True)
    worker.start()
    try:
        for k, rgb in enumerate(frames):
            if failure:
                break
            q.put((k, np.ascontiguousarray(rgb)))
            if progress is not None and ((k + 1) % 10 == 0 or k + 1 == total):
                progress(k + 1, total)
    finally:
        q.put(_DONE)
        worker.join()
    if failure:
        raise failure[0]
