"""What a video is asked to be, and the checks that refuse what cannot be honoured.

``VideoSettings`` (size, frame rate, camera, layout), the layouts and the
split layout's geometry.  ``check_video_settings`` and ``check_fps`` raise a
``SceneError`` (exit 2) naming the flag, the value and what is accepted, before
anything runs: they read the model and probe the headless GL backend once (its
largest offscreen buffer), never render.  Each limit is the one the part that would
fail has: MuJoCo's offscreen buffer (the model's ``offwidth``/``offheight``, and the
GL's GL_MAX_RENDERBUFFER_SIZE), FFmpeg's largest picture, matplotlib's smallest
panel text, ``fps_fraction``'s finest rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from mj_teleop.errors import SceneError
from mj_teleop.render.gl import gl_max_size, model_limits

__all__ = [
    "DEFAULT_LAYOUT",
    "ENCODER_MAX_AREA",
    "LAYOUTS",
    "MIN_FPS",
    "SPLIT_MIN_DPI",
    "SPLIT_MIN_PANEL_INCHES",
    "SPLIT_MIN_WIDTH",
    "SPLIT_PANEL_INCHES",
    "SPLIT_VIEW_FRACTION",
    "VideoSettings",
    "check_fps",
    "check_video_settings",
    "split_view_height",
]

#: Video layouts: "split" is the 3D view above the panels of plot.py with a cursor at the
#: frame's time; "3d" is the 3D view alone, through the model camera as it is.
LAYOUTS: tuple[str, ...] = ("split", "3d")
DEFAULT_LAYOUT = "split"
#: Split layout: the 3D view's share of the frame height (the panels have the rest).
SPLIT_VIEW_FRACTION = 0.5
#: Split layout: the panels are drawn at this many inches wide (fonts scale with the frame).
SPLIT_PANEL_INCHES = 12.8
#: ... and need at least this many inches of height (half the frame) for their text.
SPLIT_MIN_PANEL_INCHES = 2.4
#: Split layout: the panels' dots per inch (width / SPLIT_PANEL_INCHES) must be at least
#: this.  matplotlib hands FreeType the dpi as a whole number, and at 7 the panels'
#: smallest text is under one pixel: FreeType refuses it ("invalid ppem value").
SPLIT_MIN_DPI = 8
#: ... so the split layout's narrowest frame (even): 104 pixels (102 fails, measured).
SPLIT_MIN_WIDTH = 2 * math.ceil(SPLIT_MIN_DPI * SPLIT_PANEL_INCHES / 2)
#: FFmpeg refuses a picture unless 8 (width + 128) (height + 128) < 2**31 - 1
#: (av_image_check_size): this is the largest (width + 128) (height + 128).
ENCODER_MAX_AREA = (2**31 - 2) // 8
#: The slowest frame rate, one frame in 100000 s.  FFmpeg's MP4 muxer counts a frame's
#: duration in 32 bits of a 10000-20000 a second timescale, so a frame longer than about
#: 107000 s cannot be written (measured: 1/131072 frames a second fails, 1/131071 works;
#: 3e-6 fails, and before the fix hung the encoder's thread); and ``fps_fraction``
#: (denominators up to 10**6) would round a rate below 5e-7 to 0.
MIN_FPS = 1e-5


@dataclass(frozen=True)
class VideoSettings:
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    camera: str = "overview"
    layout: str = DEFAULT_LAYOUT


def split_view_height(height: int) -> int:
    """Rows of the 3D view in the split layout (even, so the panels' rows are even too)."""
    return max(2, 2 * round(0.5 * SPLIT_VIEW_FRACTION * height))


def check_video_settings(width: int, height: int, fps: float, camera: str,
                         model: mujoco.MjModel | None = None, layout: str = "3d",
                         jointed: bool = False) -> None:
    """Refuse settings the renderer or the encoder cannot honour (``SceneError``, exit 2).

    ``jointed``: a scene of arms with many joints, drawn by ``render.jointed`` with its
    own model and camera (its offscreen buffer is made the frame's size); the single-link
    model's cameras and buffer are not its limits.  Raises ``RenderError`` if no headless
    GL backend works (the size limit is the backend's).
    """
    if layout not in LAYOUTS:
        raise SceneError(f"--video-layout {layout!r}: not a layout (layouts: {', '.join(LAYOUTS)})")
    if not jointed:
        cams, offw, offh = model_limits(model)
        if camera not in cams:
            raise SceneError(f"--camera {camera!r}: no such camera in models/teleop.xml "
                             f"(cameras: {', '.join(cams)})")
    for flag, value in (("--width", width), ("--height", height)):
        if value <= 0 or value % 2:
            raise SceneError(f"{flag} {value}: must be a positive even number "
                             "(H.264 with yuv420p halves the colour planes)")
    if (width + 128) * (height + 128) > ENCODER_MAX_AREA:
        raise SceneError(
            f"--width {width} --height {height}: a larger picture than the video encoder "
            f"(FFmpeg) takes; it needs (width + 128) x (height + 128) <= {ENCODER_MAX_AREA}")
    most = gl_max_size()
    if most is not None and max(width, height) > most:
        flag, value = ("--width", width) if width >= height else ("--height", height)
        raise SceneError(f"{flag} {value}: larger than this machine's OpenGL can draw "
                         f"offscreen (GL_MAX_RENDERBUFFER_SIZE = {most} pixels a side); "
                         f"use {flag} {most} or less")
    if not jointed and (width > offw or height > offh):
        attr, limit, value = (("offwidth", offw, width) if width > offw
                              else ("offheight", offh, height))
        raise SceneError(
            f"--{'width' if attr == 'offwidth' else 'height'} {value} is larger than the model's "
            f"offscreen framebuffer ({offw}x{offh}). Use a smaller size, or raise it in "
            f'models/teleop.xml: <visual><global {attr}="{value}"/></visual>')
    if layout == "split" and width < SPLIT_MIN_WIDTH:
        raise SceneError(
            f"--width {width}: too narrow for --video-layout split (the panels' text needs "
            f"--width >= {SPLIT_MIN_WIDTH}); use a wider frame or --video-layout 3d")
    if layout == "split" and height * SPLIT_PANEL_INCHES < SPLIT_MIN_PANEL_INCHES * 2 * width:
        raise SceneError(
            f"--height {height}: too low for --video-layout split at --width {width} (the "
            f"panels need height >= {2 * SPLIT_MIN_PANEL_INCHES / SPLIT_PANEL_INCHES:g} x "
            "width); use a taller frame or --video-layout 3d")
    if not (math.isfinite(fps) and fps >= MIN_FPS):
        raise SceneError(f"--fps {fps:g}: must be a finite number of frames a second, at "
                         f"least {MIN_FPS:g}")


def check_fps(fps: float, sample_period: float) -> None:
    """A video shows the trajectory's kept ticks: more frames a second than it has ticks
    would only repeat interpolated states (``SceneError``, exit 2)."""
    most = 1.0 / sample_period
    if fps > most * (1 + 1e-9):
        raise SceneError(f"--fps {fps:g}: more frames a second than the run keeps ticks "
                         f"({most:g} a second: the control tick x sim.log_every = "
                         f"{sample_period:g} s); use --fps {most:g} or less")
