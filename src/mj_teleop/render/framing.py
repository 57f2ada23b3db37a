"""The split layout's camera: the model camera moved so that the run fills the 3D view.

The camera keeps its orientation and field of view; only its position is
solved for, in closed form (``frame_camera``), from the world points the view
must show over the whole run (``framed_points``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mj_teleop.errors import RenderError
from mj_teleop.plant import TIP_RADIUS
from mj_teleop.render.overlay import label_anchor
from mj_teleop.render.view3d import ARROW_M_PER_N, SceneView
from mj_teleop.trajectory import Trajectory

__all__ = ["FRAME_FILL", "frame_camera", "framed_points"]

#: Split layout: the framed arms, wall and labels fill this share of the 3D view.
FRAME_FILL = 0.92


def frame_camera(view: SceneView, traj: Trajectory, band_h: int) -> None:
    """Move ``view``'s camera (same orientation and fovy) so the run's scene fills the view.

    What must be seen (``framed_points``): the bases, every tip position the
    arms and ghosts take over the run, the wall and its mount, the contact
    arrow at its longest (up to a link's length) and the labels.  Each image
    axis is solved in closed form (pinhole): along camera axis a with image
    bounds [lo, hi] (tangents), a point q is inside iff
    lo <= (q_a - c_a) / (c_z - q_z) <= hi, which is linear in (c_a, c_z);
    the least c_z meeting both bounds for every point is
    (A + B) / (hi - lo), A = max(q_a + hi q_z), B = max(-q_a - lo q_z).  The
    axis needing the larger c_z binds; the other is centred at that c_z.
    The caption band (``band_h`` rows at the top) is kept clear.
    """
    m, cid = view.model, view.camera_id
    mujoco.mj_forward(m, view.data)
    rot = view.data.cam_xmat[cid].reshape(3, 3)  # columns: right, up, backward
    q = framed_points(view, traj) @ rot  # rows: points in camera axes
    ty = math.tan(0.5 * math.radians(m.cam_fovy[cid]))
    tx = ty * view.width / view.height
    band = 2.0 * band_h / view.height  # the caption's share of [-1, 1]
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
    mujoco.mj_forward(m, view.data)


def framed_points(view: SceneView, traj: Trajectory) -> np.ndarray:
    """World points the split view must show (see ``frame_camera``).

    A run that touches the wall puts ``view`` in its peak-force state (for the arrow's tip),
    then leaves it at the zero state.
    """
    m, d, ell = view.model, view.data, view.link_length
    pts = []
    pad = TIP_RADIUS
    for base, cols in ((view.base_m, ("x_m", "x_s_T")), (view.base_s, ("x_s", "x_m_T"))):
        angles = np.concatenate([traj[c] for c in cols]) if len(traj) else np.zeros(1)
        arc = np.linspace(float(np.min(angles)), float(np.max(angles)), 25)
        r = ell + pad
        pts.append(base + np.stack([r * np.cos(arc), r * np.sin(arc), 0 * arc], axis=1))
        for dx, dy in ((-1, 0), (1, 0), (0, 1), (0, -1)):
            pts.append((base + 0.02 * np.array([dx, dy, 0.0]))[None])
        pts.append(label_anchor(base)[None] + np.array([[0.0, -0.02, 0.0]]))
    for name in ("wall_mount_geom", "wall_plate"):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if m.geom_rgba[gid, 3] == 0.0:
            continue  # a disabled wall is not drawn
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)]) * m.geom_size[gid]
        pts.append(d.geom_xpos[gid] + corners @ d.geom_xmat[gid].reshape(3, 3).T)
    if len(traj) and np.max(traj["f_e"]) > 0:
        k = int(np.argmax(traj["f_e"]))
        view.set_state(float(traj["x_m"][k]), float(traj["x_s"][k]), float(traj["wall_x"][k]))
        tip = d.site_xpos[view.plant.tip_site_s]
        # At most a link long: a stiff wall's arrow (paper_table2: ~10 m) would shrink the
        # arms to dots; it leaves the picture instead.
        length = TIP_RADIUS + min(ARROW_M_PER_N * float(traj["f_e"][k]) / ell, ell)
        pts.append((tip - length * view.wall_normal)[None])
        view.set_state(0.0, 0.0, 0.0)
    return np.concatenate(pts)
