"""Offscreen video of a run: MuJoCo's OpenGL renderer, encoded to H.264 MP4 with PyAV.

Playback, not simulation (STYLE.md §4): a finished ``Trajectory`` is put back
into a ``Plant(plant_params(scene))`` frame by frame; frame k shows sim time k / fps.

What a frame shows: the master (blue) and the slave (orange) arms with their
wall; a translucent ghost of each arm's delayed counterpart; the contact
force as an arrow at the slave's tip; the arms' names under their bases; and
a caption (time, the scene's name, controller, theta, T1, T2, f_e, each direction's
current delay, the channel energy E_ch).

Layouts (``VideoSettings.layout``): ``"split"`` (the default) puts the 3D view
in the top half, its camera moved to frame the run, and plot.py's four
panels below with a cursor at the frame's time.  ``"3d"`` is the 3D view
alone through the model camera as it is.

One concept a module (mujoco and numpy at import; Pillow, matplotlib and
PyAV are imported when a frame, a panel or a video is first made):

``gl``
    the headless GL context (``gl_backend``), its largest offscreen buffer
    (``gl_max_size``), the model's cameras and offscreen buffer size
    (``model_limits``).
``settings``
    ``VideoSettings``, the layouts, and the checks that refuse a bad flag
    (``check_video_settings``, ``check_fps``).
``playback``
    which state each frame shows: ``frame_times``, ``sample`` (linear
    between ticks), ``sample_held`` (the delays, held).
``view3d``
    the MuJoCo scene drawn offscreen (``SceneView``): the arms, the wall,
    the ghosts and the force arrow.
``framing``
    the split layout's camera, moved in closed form so the run fills the view.
``overlay``
    the text over the 3D view: the arms' labels and the caption.
``panels``
    the split layout's plot panels, drawn once, and the cursor.
``frames``
    ``FrameRenderer``: one frame from those parts, and every frame of a run.
``video``
    ``write_video``: the frames encoded to an MP4 (libx264, deterministic).
"""

from mj_teleop.render.frames import FrameRenderer
from mj_teleop.render.framing import FRAME_FILL
from mj_teleop.render.gl import BACKENDS, INSTALL_HINT, gl_backend, gl_max_size, model_limits
from mj_teleop.render.overlay import LABEL_OFFSET, LABEL_RGB, signed
from mj_teleop.render.panels import CURSOR_RGB, SPLIT_PANEL_FONT
from mj_teleop.render.playback import (
    HELD_COLUMNS,
    PLAYBACK_COLUMNS,
    fps_fraction,
    frame_times,
    sample,
    sample_held,
)
from mj_teleop.render.settings import (
    DEFAULT_LAYOUT,
    ENCODER_MAX_AREA,
    LAYOUTS,
    MIN_FPS,
    SPLIT_MIN_DPI,
    SPLIT_MIN_PANEL_INCHES,
    SPLIT_MIN_WIDTH,
    SPLIT_PANEL_INCHES,
    SPLIT_VIEW_FRACTION,
    VideoSettings,
    check_fps,
    check_video_settings,
    split_view_height,
)
from mj_teleop.render.video import X264_OPTIONS, X264_THREADS, write_video
from mj_teleop.render.view3d import (
    ARROW_M_PER_N,
    ARROW_RGBA,
    ARROW_WIDTH,
    GHOST_ALPHA,
    GHOST_DROP,
    GHOST_TIP_RADIUS,
    MASTER_RGBA,
    SLAVE_RGBA,
)

__all__ = [
    "ARROW_M_PER_N",
    "ARROW_RGBA",
    "ARROW_WIDTH",
    "BACKENDS",
    "CURSOR_RGB",
    "DEFAULT_LAYOUT",
    "ENCODER_MAX_AREA",
    "FRAME_FILL",
    "GHOST_ALPHA",
    "GHOST_DROP",
    "GHOST_TIP_RADIUS",
    "HELD_COLUMNS",
    "INSTALL_HINT",
    "LABEL_OFFSET",
    "LABEL_RGB",
    "LAYOUTS",
    "MASTER_RGBA",
    "MIN_FPS",
    "PLAYBACK_COLUMNS",
    "SLAVE_RGBA",
    "SPLIT_MIN_DPI",
    "SPLIT_MIN_PANEL_INCHES",
    "SPLIT_MIN_WIDTH",
    "SPLIT_PANEL_FONT",
    "SPLIT_PANEL_INCHES",
    "SPLIT_VIEW_FRACTION",
    "X264_OPTIONS",
    "X264_THREADS",
    "FrameRenderer",
    "VideoSettings",
    "check_fps",
    "check_video_settings",
    "fps_fraction",
    "frame_times",
    "gl_backend",
    "gl_max_size",
    "model_limits",
    "sample",
    "sample_held",
    "signed",
    "split_view_height",
    "write_video",
]
