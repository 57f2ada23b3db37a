"""The 3D view: one scene drawn offscreen by MuJoCo, with the ghosts and the force arrow.

A ``Plant(plant_params(scene))`` is put into each frame's state and drawn with the calls
``mujoco.Renderer`` makes (``mjv_updateScene``, ``mjr_render``,
``mjr_readPixels``) on the context of ``gl.gl_backend``, the frame buffer
allocated once.  Over the model's own geoms (the master in blue, the slave in
orange, the wall) it adds a translucent ghost of each arm's delayed
counterpart, drawn on its own base just under the arms' plane (x_s^T on the
master's, x_m^T on the slave's: what each side receives), and the contact
force f_e / link_length as an arrow at the slave's tip along the wall
normal, scaled ``ARROW_M_PER_N``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mj_teleop.errors import RenderError
from mj_teleop.plant import TIP_RADIUS, Plant
from mj_teleop.render.gl import gl_backend

__all__ = [
    "ARROW_M_PER_N",
    "ARROW_RGBA",
    "ARROW_WIDTH",
    "GHOST_ALPHA",
    "GHOST_DROP",
    "GHOST_TIP_RADIUS",
    "MASTER_RGBA",
    "SLAVE_RGBA",
    "SceneView",
    "add_arrow",
    "free_contexts",
]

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


class SceneView:
    """``plant`` drawn offscreen at ``width`` x ``height`` through the fixed ``camera``.

    ``draw`` returns an (height, width, 3) uint8 view into one buffer (top row
    first) that the next call overwrites.  The camera is the model's, moved
    only by writing ``model.cam_pos`` (``framing.frame_camera``).
    """

    def __init__(self, plant: Plant, link_length: float, width: int, height: int,
                 camera: str):
        _, ctx_cls = gl_backend()
        self.plant = plant
        m = self.model = plant.model
        self.data = plant.data
        self.width, self.height = width, height
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self.link_length = link_length
        self.base_m = m.body("master_base").pos.copy()
        self.base_s = m.body("slave_base").pos.copy()
        self.wall_normal = plant.wall_normal  # the arrow points back along it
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
        # The camera looks down on the floor: haze only costs fill rate under software GL.
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0

    def set_state(self, x_m: float, x_s: float, wall_x: float) -> None:
        """Set the arms' angles (rad) and the wall plate's displacement (m) in ``data`` and
        run ``mj_forward``, so that poses and ``project`` follow them."""
        d, p = self.data, self.plant
        d.qpos[p.qm], d.qpos[p.qs], d.qpos[p.qw] = x_m, x_s, wall_x
        mujoco.mj_forward(self.model, d)

    def draw(self, x_m: float, x_s: float, x_m_T: float, x_s_T: float, wall_x: float,
             f_e: float) -> np.ndarray:
        """The arms at (x_m, x_s), the wall at wall_x, the ghosts at the delayed angles and
        the arrow of f_e; a view into the buffer, top row first."""
        self.set_state(x_m, x_s, wall_x)
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        self._ghost(self.base_m, x_s_T, SLAVE_RGBA)
        self._ghost(self.base_s, x_m_T, MASTER_RGBA)
        self._arrow(f_e)
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        return self._buf[::-1]  # GL's first row is the bottom one

    def project(self, point: np.ndarray) -> tuple[float, float]:
        """Pixel (column, row) of a world point in the view: a pinhole from the camera's
        pose (``cam_xpos``, ``cam_xmat``) and ``fovy``, as MuJoCo renders a fixed camera."""
        m, d, cid = self.model, self.data, self.camera_id
        rot = d.cam_xmat[cid].reshape(3, 3)
        p = rot.T @ (np.asarray(point, dtype=float) - d.cam_xpos[cid])
        f = 0.5 * self.height / math.tan(0.5 * math.radians(m.cam_fovy[cid]))
        return 0.5 * self.width + f * p[0] / -p[2], 0.5 * self.height - f * p[1] / -p[2]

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
        tip = root + self.link_length * np.array([math.cos(angle), math.sin(angle), 0.0])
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
        force = f_e / self.link_length
        if force <= 0.0:
            return
        tip = self.data.site_xpos[self.plant.tip_site_s]
        back = -self.wall_normal
        start = tip + TIP_RADIUS * back
        end = start + ARROW_M_PER_N * force * back
        add_arrow(self._mjv, start, end, ARROW_WIDTH, ARROW_RGBA)

    def close(self) -> None:
        """Free the MuJoCo render context and the GL context; a second call does nothing."""
        self._gl, self._con = free_contexts(self._gl, self._con)


def add_arrow(mjv: mujoco.MjvScene, start: np.ndarray, end: np.ndarray, width: float,
              rgba: tuple) -> None:
    """A decoration arrow from ``start`` to ``end`` (world, m) in ``mjv``'s geoms."""
    if mjv.ngeom >= mjv.maxgeom:  # pragma: no cover - maxgeom leaves room for 16
        raise RenderError("renderer scene is full")
    g = mjv.geoms[mjv.ngeom]
    mjv.ngeom += 1
    mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_ARROW), np.zeros(3), np.zeros(3),
                        np.eye(3).ravel(), np.array(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, int(mujoco.mjtGeom.mjGEOM_ARROW), width,
                         np.asarray(start, dtype=float), np.asarray(end, dtype=float))
    g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)


def add_sphere(mjv: mujoco.MjvScene, centre: np.ndarray, radius: float, rgba: tuple) -> None:
    """A decoration sphere of ``radius`` (m) at ``centre`` (world) in ``mjv``'s geoms,
    casting no shadow (a ghost: where a packet puts a tool point)."""
    if mjv.ngeom >= mjv.maxgeom:  # pragma: no cover - maxgeom leaves room for 16
        raise RenderError("renderer scene is full")
    g = mjv.geoms[mjv.ngeom]
    mjv.ngeom += 1
    mujoco.mjv_initGeom(g, int(mujoco.mjtGeom.mjGEOM_SPHERE), np.full(3, radius),
                        np.asarray(centre, dtype=float), np.eye(3).ravel(),
                        np.array(rgba, dtype=np.float32))
    g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)
    g.castshadow = 0


def free_contexts(gl, con) -> tuple[None, None]:
    """Free a MuJoCo render context and its GL context (either may be None already);
    returns (None, None) to store back."""
    if con is not None:
        gl.make_current()
        con.free()
    if gl is not None:
        gl.free()
    return None, None
