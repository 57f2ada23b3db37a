"""What a video is asked to be, and the checks that refuse what cannot be honoured.

``VideoSettings`` (size, frame rate, camera, layout), the layouts and the
split layout's geometry.  ``check_video_settings`` and ``check_fps`` raise a
``SceneError`` (exit 2) naming the flag, before anything runs and without a
GL context: they read the model, not the renderer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from mj_teleop.errors import SceneError
from mj_teleop.render.gl import model_limits

__all__ = [
    "DEFAULT_LAYOUT",
    "LAYOUTS",
    "SPLIT_MIN_PANEL_INCHES",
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
