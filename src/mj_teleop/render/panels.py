"""The split layout's lower half: plot.py's panels, drawn once, and a cursor at each frame's time.

matplotlib draws ``plot.plot_run``'s four panels once at the panel area's
size (imported here, when a split video is made, never at import); each
frame copies them under the 3D view and draws a 2-pixel cursor at the
frame's time (``Panels.compose``), so the panels cost a copy per frame, not
a redraw.
"""

from __future__ import annotations

import math

import numpy as np

from mj_teleop.errors import RenderError
from mj_teleop.render.settings import SPLIT_PANEL_INCHES
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

__all__ = ["CURSOR_RGB", "SPLIT_PANEL_FONT", "Panels"]

#: Split layout: the panels' font size (points, at ``SPLIT_PANEL_INCHES`` wide).
SPLIT_PANEL_FONT = 8.0
CURSOR_RGB = (200, 20, 60)


class Panels:
    """``traj``'s panels as a (rows, width, 3) image, and where their time axes are.

    ``boxes``: each axes' box in pixels of the image, (x0, x1, top, bottom) a
    row; ``xlim``: the time axes' limits (the panels share them).
    """

    def __init__(self, traj: Trajectory, scene: Scene, width: int, rows: int):
        from matplotlib.figure import Figure

        from mj_teleop import plot

        dpi = width / SPLIT_PANEL_INCHES
        fig = Figure(figsize=(SPLIT_PANEL_INCHES, rows / dpi), dpi=dpi)
        plot.plot_run(traj, scene, fig, ncols=2, fontsize=SPLIT_PANEL_FONT, title=False)
        img = plot.rgb_array(fig)
        if img.shape != (rows, width, 3):  # pragma: no cover - Agg rounds the size
            raise RenderError(f"panel image is {img.shape}, expected {(rows, width, 3)}")
        self.image = img
        # Each axes' box in pixels (matplotlib's origin is the bottom left): x0, x1, top, bottom.
        boxes = []
        for ax in fig.axes:
            b = ax.bbox
            boxes.append((b.x0, b.x1, rows - b.y1, rows - b.y0))
        self.boxes = np.array(boxes)
        self.xlim = tuple(float(v) for v in fig.axes[0].get_xlim())

    def cursor_column(self, t: float) -> np.ndarray:
        """The cursor's pixel column at time ``t`` in each panel (the axes' linear x map)."""
        x0, x1 = self.boxes[:, 0], self.boxes[:, 1]
        a, b = self.xlim
        frac = (t - a) / (b - a) if b > a else 0.0
        return np.floor(x0 + frac * (x1 - x0)).astype(int)

    def draw_cursor(self, frame: np.ndarray, top: int, t: float) -> None:
        """A 2-pixel vertical line at ``t`` across each panel, the panels from row ``top``."""
        for col, (_, x1, r0, r1) in zip(self.cursor_column(t), self.boxes, strict=True):
            c = min(int(col), int(x1) - 2)
            frame[top + int(math.ceil(r0)):top + int(r1), c:c + 2] = CURSOR_RGB

    def compose(self, view: np.ndarray, t: float) -> np.ndarray:
        """A new frame: the 3D ``view`` on top, the panels below with the cursor at ``t``."""
        top = view.shape[0]
        frame = np.empty((top + self.image.shape[0], self.image.shape[1], 3), dtype=np.uint8)
        frame[:top] = view
        frame[top:] = self.image
        self.draw_cursor(frame, top, t)
        return frame
