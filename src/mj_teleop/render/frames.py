"""The frames of a video: ``FrameRenderer`` composes the 3D view, its text and the panels.

Playback, not simulation (STYLE.md §4): a finished ``Trajectory`` is put back
into a ``Plant(plant_params(scene))`` frame by frame, at the states ``playback`` samples.
The parts are drawn elsewhere: the 3D view (``view3d``), its camera in the
split layout (``framing``), the labels and caption (``overlay``) and the
panels with their cursor (``panels``).
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from mj_teleop.plant import Plant
from mj_teleop.render import framing
from mj_teleop.render.overlay import Caption, draw_labels, make_labels
from mj_teleop.render.panels import Panels
from mj_teleop.render.playback import frame_states
from mj_teleop.render.settings import check_video_settings, split_view_height
from mj_teleop.render.view3d import SceneView
from mj_teleop.scene import Scene
from mj_teleop.scene.blocks import plant_params
from mj_teleop.trajectory import Trajectory

__all__ = ["FrameRenderer"]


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
        self.plant = Plant(plant_params(scene))
        m = self.model = self.plant.model
        self.data = self.plant.data
        check_video_settings(width, height, 1.0, camera, m, layout)
        if layout == "split" and traj is None:
            raise ValueError("the split layout needs the trajectory (its panels and framing)")
        self.width, self.height = width, height
        self.layout = layout
        self.view_height = split_view_height(height) if layout == "split" else height
        self.caption = caption
        self._scene_cfg = scene
        self.scene_view = SceneView(self.plant, scene.plant.link_length, width,
                                    self.view_height, camera)
        self.camera_id = self.scene_view.camera_id
        self._caption = Caption(scene, width, height) if caption else None
        self._band_h = self._caption.band_h if caption else 0
        if layout == "split":
            self.frame_camera(traj)
        mujoco.mj_forward(m, self.data)
        v = self.scene_view
        self._labels = make_labels({"master": v.base_m, "slave": v.base_s}, v.project,
                                   max(10, height // 36), self._band_h, width, self.view_height)
        self._panels = (Panels(traj, scene, width, height - self.view_height)
                        if layout == "split" else None)

    @property
    def panel_boxes(self) -> np.ndarray:
        """Split layout: each panel's box in the panel area's pixels, (x0, x1, top, bottom)."""
        return self._panels.boxes

    @property
    def panel_xlim(self) -> tuple[float, ...]:
        """Split layout: the panels' time-axis limits."""
        return self._panels.xlim

    def set_state(self, x_m: float, x_s: float, wall_x: float) -> None:
        """Pose the arms (rad) and the wall plate (m) for the next frame (``SceneView``)."""
        self.scene_view.set_state(x_m, x_s, wall_x)

    def render(self, t: float, x_m: float, x_s: float, x_m_T: float, x_s_T: float,
               wall_x: float, f_e: float, delay_m2s: float | None = None,
               delay_s2m: float | None = None, energy: float | None = None) -> np.ndarray:
        """One frame at sim time ``t`` (the values are the trajectory's at t).

        ``delay_m2s``, ``delay_s2m``: the age (s) of the sample each side uses, shown
        in the caption when given (``sample_held``); ``energy``: the channel energy of
        ``metrics.channel_energy``, captioned when given.
        """
        view = self.scene_view.draw(x_m, x_s, x_m_T, x_s_T, wall_x, f_e)
        if self.layout == "split":
            frame = self._panels.compose(view, t)
            view = frame[: self.view_height]
        else:
            frame = view
        draw_labels(view, self._labels)
        if self.caption:
            self._draw_caption(view, self._caption.text(t, f_e, delay_m2s, delay_s2m, energy))
        return frame

    def _draw_caption(self, frame: np.ndarray, text: str) -> None:
        self._caption.draw(frame, text)

    def frame_camera(self, traj: Trajectory) -> None:
        """Move the camera so the run's scene fills the view (``framing.frame_camera``)."""
        framing.frame_camera(self.scene_view, traj, self._band_h)

    def project(self, point: np.ndarray) -> tuple[float, float]:
        """Pixel (column, row) of a world point in the 3D view (``SceneView.project``)."""
        return self.scene_view.project(point)

    def cursor_column(self, t: float) -> np.ndarray:
        """The cursor's pixel column at time ``t`` in each panel (``Panels.cursor_column``)."""
        return self._panels.cursor_column(t)

    def frames(self, traj: Trajectory, fps: float) -> Iterator[np.ndarray]:
        """Every frame of the trajectory at ``fps`` (see the class docstring)."""
        for state in frame_states(traj, fps):
            yield self.render(*state)

    def close(self) -> None:
        """Free the GL context and its buffers (``SceneView.close``); safe to call twice."""
        self.scene_view.close()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
