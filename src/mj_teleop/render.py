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
``ARROW_M_PER_N``; the arms' names under their bases; and a caption (time,
controller, theta, the nominal delays T1, T2, f_e, each direction's current
delay, the age of the sample in use, held from the last tick: ``sample_held``,
and the channel energy E_ch of ``metrics.channel_energy`` (all
signed so that zero reads +0.000).

Layouts (``VideoSettings.layout``): ``"split"`` (the default) puts the 3D view
in the top half, its camera moved to frame the run (``frame_camera``), and
plot.py's four panels below, drawn once by matplotlib; each frame copies them
and draws a 2-pixel cursor at the frame's time, so the panels cost a copy
per frame, not a redraw.  ``"3d"`` is the 3D view alone through the model
camera as it is.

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
from mj_teleop.files import atomic_output
from mj_teleop.plant import TIP_RADIUS, Plant
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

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

#: Video layouts: "split" is the 3D view above the panels of plot.py with a cursor at the
#: frame's time; "3d" is the 3D view alone, through the model camera as it is.
LAYOUTS: tuple[str, ...] = ("split", "3d")
DEFAULT_LAYOUT = "split"
#: Split layout: the 3D view's share of the frame height (the panels have the rest).
SPLIT_VIEW_FRACTION = 0.5
#: Split layout: the panels are drawn at this many inches wide (fonts scale with the frame).
SPLIT_PANEL_INCHES = 12.8
SPLIT_PANEL_FONT = 8.0
#: ... and need at least this many inches of height (half the frame) for their text.
SPLIT_MIN_PANEL_INCHES = 2.4
CURSOR_RGB = (200, 20, 60)
#: Split layout: the framed arms, wall and labels fill this share of the 3D view.
FRAME_FILL = 0.92
#: Labels under each arm's base: this far (m) from the hinge toward the viewer.
LABEL_OFFSET = 0.03
LABEL_RGB = {"master": (25, 60, 120), "slave": (130, 55, 15)}

_backend: tuple[str, Callable[..., object]] | None = None


# ---------------------------------------------------------------------------
# GL backend and the model's limits
# ---------------------------------------------------------------------------


def gl_backend() -> tuple[str, Callable[..., object]]:
    """The headless GL backend: ``(name, GLContext class)``, probed once per process.

    ``MUJOCO_GL`` set: that backend only (``egl``, ``osmesa``, or mujoco's own
    choice for any other value).  Unset: ``egl``, then ``osmesa``.  The
    environment is never written (no process-wide side effects).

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
                         model: mujoco.MjModel | None = None, layout: str = "3d") -> None:
    """Refuse settings the renderer or the encoder cannot honour (``SceneError``, exit 2)."""
    if layout not in LAYOUTS:
        raise SceneError(f"--video-layout {layout!r}: not a layout (layouts: {', '.join(LAYOUTS)})")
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
    if layout == "split" and height * SPLIT_PANEL_INCHES < SPLIT_MIN_PANEL_INCHES * 2 * width:
        raise SceneError(
            f"--height {height}: too low for --video-layout split at --width {width} (the "
            f"panels need height >= {2 * SPLIT_MIN_PANEL_INCHES / SPLIT_PANEL_INCHES:g} x "
            "width); use a taller frame or --video-layout 3d")
    if not (fps > 0 and math.isfinite(fps)):
        raise SceneError(f"--fps {fps}: must be > 0 (frames per second)")


def check_fps(fps: float, sample_period: float) -> None:
    """A video shows the trajectory's kept ticks: more frames a second than it has ticks
    would only repeat interpolated states (``SceneError``, exit 2)."""
    most = 1.0 / sample_period
    if fps > most * (1 + 1e-9):
        raise SceneError(f"--fps {fps:g}: more frames a second than the run keeps ticks "
                         f"({most:g} a second: the control tick x sim.log_every = "
                         f"{sample_period:g} s); use --fps {most:g} or less")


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


#: The caption's channel delays: held from the last tick at or before the frame's time
#: (an age is a sawtooth; interpolating it would show delays no sample had).
HELD_COLUMNS = ("delay_m2s", "delay_s2m")


def sample_held(traj: Trajectory, times: np.ndarray) -> dict[str, np.ndarray]:
    """``HELD_COLUMNS`` at ``times``: each the value of the last tick at or before it."""
    t = traj["t"]
    i = np.clip(np.searchsorted(t, times + 1e-6 * traj.dt, side="right") - 1,
                0, max(len(t) - 1, 0))
    return {c: np.asarray(traj[c])[i] for c in HELD_COLUMNS}


# ---------------------------------------------------------------------------
# Drawing
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoSettings:
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    camera: str = "overview"
    layout: str = DEFAULT_LAYOUT


def signed(value: float, digits: int = 3) -> str:
    """``value`` with an explicit sign and ``digits`` decimals; a value that rounds to zero
    is ``+0.000``, never ``-0.000``."""
    return f"{round(float(value), digits) + 0.0:+.{digits}f}"


def split_view_height(height: int) -> int:
    """Rows of the 3D view in the split layout (even, so the panels' rows are even too)."""
    return max(2, 2 * round(0.5 * SPLIT_VIEW_FRACTION * height))


class FrameRenderer:
    """Draws frames of one scene offscreen; ``render(state)`` returns an (H, W, 3) uint8 array.

    Layout ``"3d"``: the returned array is a view into one buffer (top row
    first) that the next call overwrites; copy it to keep it.  Layout
    ``"split"`` (which needs ``traj``, for its panels and its framing): a new
    array each call, the 3D view in the top ``view_height`` rows and the
    panels of ``plot.plot_run`` below, drawn once; per frame only a cursor
    moves over them (``cursor_column``).

    Both layouts label the arms ("master", "slave") under their bases.  In
    the split layout the camera keeps the model camera's orientation and
    field of view and is moved (``frame_camera``) so that the arms' sweep over
    the run, the wall and the labels fill the view.
    """

    def __init__(self, scene: Scene, width: int = 1280, height: int = 720,
                 camera: str = "overview", caption: bool = True, layout: str = "3d",
                 traj: Trajectory | None = None):
        self.plant = Plant(scene)
        m = self.model = self.plant.model
        self.data = self.plant.data
        check_video_settings(width, height, 1.0, camera, m, layout)
        if layout == "split" and traj is None:
            raise ValueError("the split layout needs the trajectory (its panels and framing)")
        _, ctx_cls = gl_backend()
        self.width, self.height = width, height
        self.layout = layout
        self.view_height = split_view_height(height) if layout == "split" else height
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.caption = caption
        self._scene_cfg = scene
        self._qw = self.plant.qw
        self._ell = scene.plant.link_length
        self._base_m = m.body("master_base").pos.copy()
        self._base_s = m.body("slave_base").pos.copy()
        vh = self.view_height
        self._gl = ctx_cls(width, vh)
        self._gl.make_current()
        self._mjv = mujoco.MjvScene(m, maxgeom=m.ngeom + 16)
        self._con = mujoco.MjrContext(m, int(mujoco.mjtFontScale.mjFONTSCALE_100.value))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value), self._con)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.camera_id
        self._opt = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, vh)
        self._buf = np.empty((vh, width, 3), dtype=np.uint8)
        c, ch = scene.controller, scene.channel
        self._caption_head = (f"{c.kind}  theta = ({c.theta_m:g}, {c.theta_s:g})  "
                              f"T1 = {ch.T1:g} s  T2 = {ch.T2:g} s")
        self._tangent = self.plant.wall_normal
        # The camera looks down on the floor: haze only costs fill rate under software GL.
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0
        if caption:
            from PIL import ImageFont

            size = max(10, height // 40)
            self._font = ImageFont.load_default(size=size)
            self._band_h = int(size * 1.6)
        else:
            self._band_h = 0
        if layout == "split":
            self.frame_camera(traj)
        mujoco.mj_forward(m, self.data)
        self._labels = self._make_labels(max(10, height // 36))
        if layout == "split":
            self._make_panels(traj, scene)

    def set_state(self, x_m: float, x_s: float, wall_x: float) -> None:
        d = self.data
        d.qpos[self.plant.qm], d.qpos[self.plant.qs], d.qpos[self._qw] = x_m, x_s, wall_x
        mujoco.mj_forward(self.model, d)

    def render(self, t: float, x_m: float, x_s: float, x_m_T: float, x_s_T: float,
               wall_x: float, f_e: float, delay_m2s: float | None = None,
               delay_s2m: float | None = None, energy: float | None = None) -> np.ndarray:
        """One frame at sim time ``t`` (the values are the trajectory's at t).

        ``delay_m2s``, ``delay_s2m``: the age (s) of the sample each side uses, shown
        in the caption when given (``sample_held``); ``energy``: the channel energy of
        ``metrics.channel_energy``, captioned when given.
        """
        self.set_state(x_m, x_s, wall_x)
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        self._ghost(self._base_m, x_s_T, SLAVE_RGBA)
        self._ghost(self._base_s, x_m_T, MASTER_RGBA)
        self._arrow(f_e)
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        view = self._buf[::-1]  # GL's first row is the bottom one
        if self.layout == "split":
            frame = np.empty((self.height, self.width, 3), dtype=np.uint8)
            frame[: self.view_height] = view
            frame[self.view_height:] = self._panels
            self._draw_cursor(frame, t)
            view = frame[: self.view_height]
        else:
            frame = view
        self._draw_labels(view)
        if self.caption:
            delays = ("" if delay_m2s is None or delay_s2m is None else
                      f"   delay m->s {signed(delay_m2s)} s  s->m {signed(delay_s2m)} s")
            self._draw_caption(view, f"t = {t:6.3f} s   {self._caption_head}   "
                                     f"f_e = {signed(f_e)} N m{delays}"
                                     + ("" if energy is None else
                                        f"   E_ch = {signed(energy)} J"))
        return frame

    # -- the camera, the labels, the panels -------------------------------------------

    def frame_camera(self, traj: Trajectory) -> None:
        """Move the camera (same orientation and fovy) so the run's scene fills the view.

        What must be seen (``_framed_points``): the bases, every tip position the
        arms and ghosts take over the run, the wall and its mount, the contact
        arrow at its longest (up to a link's length) and the labels.  Each image
        axis is solved in closed form (pinhole): along camera axis a with image
        bounds [lo, hi] (tangents), a point q is inside iff
        lo <= (q_a - c_a) / (c_z - q_z) <= hi, which is linear in (c_a, c_z);
        the least c_z meeting both bounds for every point is
        (A + B) / (hi - lo), A = max(q_a + hi q_z), B = max(-q_a - lo q_z).  The
        axis needing the larger c_z binds; the other is centred at that c_z.
        The caption band is kept clear.
        """
        m, cid = self.model, self.camera_id
        mujoco.mj_forward(m, self.data)
        rot = self.data.cam_xmat[cid].reshape(3, 3)  # columns: right, up, backward
        q = self._framed_points(traj) @ rot  # rows: points in camera axes
        ty = math.tan(0.5 * math.radians(m.cam_fovy[cid]))
        tx = ty * self.width / self.view_height
        band = 2.0 * self._band_h / self.view_height  # the caption's share of [-1, 1]
        mid, half = -0.5 * band * ty, (1.0 - 0.5 * band) * ty  # the rows under the caption
        bounds = ((-FRAME_FILL * tx, FRAME_FILL * tx),
                  (mid - FRAME_FILL * half, mid + FRAME_FILL * half))
        need = []
        for axis, (lo, hi) in enumerate(bounds):
            a = np.max(q[:, axis] + hi * q[:, 2])
            b = np.max(-q[:, axis] - lo * q[:, 2])
            need.append((a + b) / (hi - lo))
        cz = max(need)
        c = np.zeros(3)
        c[2] = cz
        for axis, (lo, hi) in enumerate(bounds):
            depth = cz - q[:, 2]
            c_min = np.max(q[:, axis] - hi * depth)
            c_max = np.min(q[:, axis] - lo * depth)
            c[axis] = 0.5 * (c_min + c_max)
        parent = m.cam_bodyid[cid]
        if parent != 0:  # pragma: no cover - the model's cameras are in the world body
            raise RenderError(f"camera {cid} is not fixed in the world; cannot frame it")
        m.cam_pos[cid] = rot @ c
        mujoco.mj_forward(m, self.data)

    def _framed_points(self, traj: Trajectory) -> np.ndarray:
        """World points the split view must show (see ``frame_camera``)."""
        m, d, ell = self.model, self.data, self._ell
        pts = []
        pad = TIP_RADIUS
        for base, cols in ((self._base_m, ("x_m", "x_s_T")), (self._base_s, ("x_s", "x_m_T"))):
            angles = np.concatenate([traj[c] for c in cols]) if len(traj) else np.zeros(1)
            arc = np.linspace(float(np.min(angles)), float(np.max(angles)), 25)
            r = ell + pad
            pts.append(base + np.stack([r * np.cos(arc), r * np.sin(arc), 0 * arc], axis=1))
            for dx, dy in ((-1, 0), (1, 0), (0, 1), (0, -1)):
                pts.append((base + 0.02 * np.array([dx, dy, 0.0]))[None])
            pts.append(self._label_anchor(base)[None] + np.array([[0.0, -0.02, 0.0]]))
        for name in ("wall_mount_geom", "wall_plate"):
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
            if m.geom_rgba[gid, 3] == 0.0:
                continue  # a disabled wall is not drawn
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                                for sz in (-1, 1)]) * m.geom_size[gid]
            pts.append(d.geom_xpos[gid] + corners @ d.geom_xmat[gid].reshape(3, 3).T)
        if len(traj) and np.max(traj["f_e"]) > 0:
            k = int(np.argmax(traj["f_e"]))
            self.set_state(float(traj["x_m"][k]), float(traj["x_s"][k]),
                           float(traj["wall_x"][k]))
            tip = d.site_xpos[self.plant.tip_site_s]
            # At most a link long: a stiff wall's arrow (paper_table2: ~10 m) would shrink the
            # arms to dots; it leaves the picture instead.
            length = TIP_RADIUS + min(ARROW_M_PER_N * float(traj["f_e"][k]) / ell, ell)
            pts.append((tip - length * self._tangent)[None])
            self.set_state(0.0, 0.0, 0.0)
        return np.concatenate(pts)

    def _label_anchor(self, base: np.ndarray) -> np.ndarray:
        """Where an arm's label hangs: under its base, toward the viewer (world -y)."""
        return base + np.array([0.0, -LABEL_OFFSET, 0.0])

    def project(self, point: np.ndarray) -> tuple[float, float]:
        """Pixel (column, row) of a world point in the 3D view: a pinhole from the camera's
        pose (``cam_xpos``, ``cam_xmat``) and ``fovy``, as MuJoCo renders a fixed camera."""
        m, d, cid = self.model, self.data, self.camera_id
        rot = d.cam_xmat[cid].reshape(3, 3)
        p = rot.T @ (np.asarray(point, dtype=float) - d.cam_xpos[cid])
        f = 0.5 * self.view_height / math.tan(0.5 * math.radians(m.cam_fovy[cid]))
        return 0.5 * self.width + f * p[0] / -p[2], 0.5 * self.view_height - f * p[1] / -p[2]

    def _make_labels(self, size: int) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
        """The arms' names, drawn once as alpha masks: (row, col, mask, colour) each."""
        from PIL import Image, ImageDraw, ImageFont

        font = ImageFont.load_default(size=size)
        labels = []
        for text, base in (("master", self._base_m), ("slave", self._base_s)):
            x0, y0, x1, y1 = font.getbbox(text)
            img = Image.new("L", (x1 - x0 + 2, y1 - y0 + 2), 0)
            ImageDraw.Draw(img).text((1 - x0, 1 - y0), text, fill=255, font=font)
            mask = np.asarray(img, dtype=np.uint16)[:, :, None]
            col, row = self.project(self._label_anchor(base))
            r0, c0 = int(round(row)), int(round(col - 0.5 * mask.shape[1]))
            h, w = mask.shape[:2]
            if r0 < self._band_h or c0 < 0 or r0 + h > self.view_height or c0 + w > self.width:
                continue  # off the picture (a camera that does not show this base)
            labels.append((r0, c0, mask, np.array(LABEL_RGB[text], dtype=np.uint16)))
        return labels

    def _draw_labels(self, view: np.ndarray) -> None:
        for r0, c0, mask, rgb in self._labels:
            h, w = mask.shape[:2]
            region = view[r0:r0 + h, c0:c0 + w]
            region[...] = (region * (255 - mask) + rgb * mask + 127) // 255

    def _make_panels(self, traj: Trajectory, scene: Scene) -> None:
        """Draw plot.py's panels once at the panel area's size; keep where their time axes are."""
        from matplotlib.figure import Figure

        from mj_teleop import plot

        rows = self.height - self.view_height
        dpi = self.width / SPLIT_PANEL_INCHES
        fig = Figure(figsize=(SPLIT_PANEL_INCHES, rows / dpi), dpi=dpi)
        plot.plot_run(traj, scene, fig, ncols=2, fontsize=SPLIT_PANEL_FONT, title=False)
        img = plot.rgb_array(fig)
        if img.shape != (rows, self.width, 3):  # pragma: no cover - Agg rounds the size
            raise RenderError(f"panel image is {img.shape}, expected {(rows, self.width, 3)}")
        self._panels = img
        # Each axes' box in pixels (matplotlib's origin is the bottom left): x0, x1, top, bottom.
        boxes = []
        for ax in fig.axes:
            b = ax.bbox
            boxes.append((b.x0, b.x1, rows - b.y1, rows - b.y0))
        self.panel_boxes = np.array(boxes)
        self.panel_xlim = tuple(float(v) for v in fig.axes[0].get_xlim())

    def cursor_column(self, t: float) -> np.ndarray:
        """The cursor's pixel column at time ``t`` in each panel (the axes' linear x map)."""
        x0, x1 = self.panel_boxes[:, 0], self.panel_boxes[:, 1]
        a, b = self.panel_xlim
        frac = (t - a) / (b - a) if b > a else 0.0
        return np.floor(x0 + frac * (x1 - x0)).astype(int)

    def _draw_cursor(self, frame: np.ndarray, t: float) -> None:
        """A 2-pixel vertical line at ``t`` across each panel."""
        top = self.view_height
        for col, (_, x1, r0, r1) in zip(self.cursor_column(t), self.panel_boxes, strict=True):
            c = min(int(col), int(x1) - 2)
            frame[top + int(math.ceil(r0)):top + int(r1), c:c + 2] = CURSOR_RGB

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
        """Every frame of the trajectory at ``fps`` (see the class docstring)."""
        from mj_teleop.metrics import channel_energy

        times = frame_times(traj, fps)
        s = sample(traj, times)
        h = sample_held(traj, times)
        energy = np.interp(times, traj["t"], channel_energy(traj)) if len(times) else times
        for k, t in enumerate(times):
            yield self.render(float(t), s["x_m"][k], s["x_s"][k], s["x_m_T"][k],
                              s["x_s_T"][k], s["wall_x"][k], s["f_e"][k],
                              float(h["delay_m2s"][k]), float(h["delay_s2m"][k]),
                              float(energy[k]))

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
    if len(traj) > 1:
        check_fps(settings.fps, float(traj.t[1] - traj.t[0]))
    times = frame_times(traj, settings.fps)
    total = len(times)
    rate = fps_fraction(settings.fps)
    with atomic_output(path, suffix=".mp4") as tmp:
        with FrameRenderer(scene, settings.width, settings.height, settings.camera,
                           layout=settings.layout, traj=traj) as fr:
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
