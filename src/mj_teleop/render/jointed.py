"""The frames of a run of arms with many joints (issue 19): both whole arms in 3D.

Playback, not simulation: each frame puts the kept tick at or before its time
(both arms' joints and the wall plate) into a fresh ``ArmPlant`` of the scene and
draws MuJoCo's model offscreen (the arms' own meshes and colours, the plate)
through a free camera framed once on the arms' sweep over the run and the wall, with:

* the ghosts of the delayed arms, as the single-link video's: each arm drawn again,
  translucent (``GHOST_ALPHA``), casting no shadow and in the other arm's colour, where
  the packet it holds puts the other (the master at x_s^T, the slave at x_m^T: what
  each side receives); arms coupled in task space (issue 32: the packets hold tool
  points, not joints) get a translucent sphere (``TOOL_GHOST_RADIUS``) at each tool
  point a packet holds: the master's target at the slave (x_m^T), and the slave's tool
  at the master, mapped back by the scale and offset (p_m + (x_s^T - y_m) / scale);
* two arrows, scaled ``ARROW_M_PER_N``: the operator's force at the master's tip
  (``f_tip_h``) and the wall's force on the slave (``-f_tip_e``) on its line of action
  through the contact's mean point, moved toward the camera until the slave's geoms no
  longer cover it (``_clear``: a tool wider than the arrow hid it);
* the arms' names under their bases and, across the top, the single-link video's
  caption (``overlay.Caption``: the time, the scene, kind, θ, delays, the held delays,
  the wall's force at the tool and the channel energy).

Layouts, as the single-link pair's (``settings.LAYOUTS``): ``"split"`` (the default)
puts the 3D view in the top rows and ``plot.plot_run``'s panels below, a cursor at the
frame's time (``panels.Panels``: a line a joint); ``"3d"`` is the 3D view alone.
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from mj_teleop.render.gl import gl_backend
from mj_teleop.render.playback import frame_times
from mj_teleop.render.settings import split_view_height
from mj_teleop.render.view3d import (
    GHOST_ALPHA,
    MASTER_RGBA,
    SLAVE_RGBA,
    add_arrow,
    add_sphere,
    free_contexts,
)
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

__all__ = ["ARROW_M_PER_N", "CAMERAS", "HAND_RGBA", "TOOL_GHOST_RADIUS", "WALL_RGBA", "JointedView",
           "frame_ticks", "tool_ghosts"]

#: The cameras a video of arms with many joints is drawn through, framed on the run
#: (``--camera``), as the single-link model's two.
CAMERAS = {"overview": "from the front and a little above (the default)",
           "top": "from straight above, looking down"}
#: The radius (m) of a task-space run's ghost tool points.
TOOL_GHOST_RADIUS = 0.012
#: Force-arrow length per newton (m/N): 5 N -> 20 cm.
ARROW_M_PER_N = 0.04
ARROW_WIDTH = 0.008
#: The operator's arrow and the wall's.
HAND_RGBA = (0.15, 0.55, 0.95, 1.0)
WALL_RGBA = (0.85, 0.10, 0.65, 1.0)
#: How far (m) past the slave's geoms the wall's arrow is drawn toward the camera, and
#: how far it is moved at most (a geom that deep is not the tool).
CLEARANCE, MAX_CLEAR = 0.004, 0.5


def frame_ticks(traj: Trajectory, fps: float) -> np.ndarray:
    """Each frame's kept tick: the last at or before the frame's time."""
    times = frame_times(traj, fps)
    t = traj["t"]
    i = np.searchsorted(t, times + 1e-6 * max(traj.dt, 1e-12), side="right") - 1
    return np.clip(i, 0, max(len(t) - 1, 0))


class JointedView:
    """The scene's arms drawn offscreen at ``width`` x ``height``; a context manager.

    ``frames(traj, fps)`` yields (height, width, 3) uint8 frames: in the ``"3d"``
    layout views into one buffer (top row first) that the next frame overwrites; in
    the ``"split"`` layout a new array each frame, the 3D view in its top
    ``view_height`` rows and the panels below.
    """

    def __init__(self, scene: Scene, width: int, height: int, traj: Trajectory,
                 camera: str = "overview", layout: str = "3d"):
        _, ctx_cls = gl_backend()
        from mj_teleop.simulate_jointed import arm_plant

        self.plant = arm_plant(scene)
        m = self.model = self.plant.model
        self.data = self.plant.data
        self.layout = layout
        self.view_height = split_view_height(height) if layout == "split" else height
        full_height, height = height, self.view_height
        # the ghosts' pose: a second data, its arms at the packets each side holds
        self._ghost_data = mujoco.MjData(m)
        p = self.plant
        self._ghost_q = (p.q_m, p.q_s, p.wall_q, p.signs)
        # each geom's ghost colour: the other arm's (the master's ghost shows the slave's
        # delayed pose), as the single-link video's, for the bodies an arm's joints move
        # (ArmPlant.body_places, as the recording's ghosts); none for the plate's and the
        # world's
        self._slave_body = {b for b, place in enumerate(p.body_places()) if place == "slave"}
        moving = {"master": set(p.moving_bodies("master")),
                  "slave": set(p.moving_bodies("slave"))}
        self._ghost_rgb = np.full((m.ngeom, 3), np.nan, dtype=np.float32)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b in moving["master"] or b in moving["slave"]:
                self._ghost_rgb[g] = SLAVE_RGBA if b in moving["master"] else MASTER_RGBA
        # A brighter headlight than the models' own light (which grazes the plate).
        m.vis.headlight.ambient[:] = 0.35
        m.vis.headlight.diffuse[:] = 0.6
        # An offscreen buffer the frame's size (a user's MJCF may keep MuJoCo's 640 x 480,
        # and GL then draws only that corner of a larger frame; or ask for more than the
        # GL makes, which check_video_settings checks the frame against).
        m.vis.global_.offwidth = width
        m.vis.global_.offheight = height
        self.width, self.height = width, full_height
        self._gl = ctx_cls(width, height)
        self._gl.make_current()
        self._mjv = mujoco.MjvScene(m, maxgeom=2 * m.ngeom + 16)
        self._con = mujoco.MjrContext(m, int(mujoco.mjtFontScale.mjFONTSCALE_150.value))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value), self._con)
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), dtype=np.uint8)
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0
        self._cam = self._frame_camera(traj, camera)
        self._scene = scene  # a task-space run's ghosts (tool_ghosts)
        # the single-link video's caption band: kind, theta, delays, the held delays, the
        # wall's force at the tool and the channel energy at the frame's tick
        from mj_teleop.metrics import channel_energy
        from mj_teleop.render.overlay import Caption

        self._caption = Caption(scene, width, full_height)
        self._energy = channel_energy(traj) if len(traj) else np.zeros(0)
        self._labels = self._make_labels(full_height)
        self._panels = None
        if layout == "split":
            from mj_teleop.render.panels import Panels

            self._panels = Panels(traj, scene, width, full_height - height)

    def __enter__(self) -> JointedView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _frame_camera(self, traj: Trajectory, camera: str = "overview") -> mujoco.MjvCamera:
        """A free camera looking at the centre of the arms' bodies over the run and the
        plate, far enough that all of it fits: from the front and a little above
        (``camera = "overview"``) or from straight above (``"top"``, ``CAMERAS``)."""
        m, d = self.model, self.data
        points = []
        arm_bodies = [b for b in range(1, m.nbody) if m.body_rootid[b] != m.body_rootid[
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "wall")]]
        for k in np.unique(np.linspace(0, len(traj) - 1, 9).astype(int)):
            self._pose(traj, int(k))
            points.append(d.xpos[arm_bodies].copy())
        points.append(np.asarray(self.plant.params.wall_position)[None, :])
        pts = np.concatenate(points)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = 0.5 * (lo + hi)
        radius = 0.5 * float(np.linalg.norm(hi - lo)) + 0.1
        fovy = float(m.vis.global_.fovy)
        cam.distance = 0.8 * radius / np.sin(np.radians(0.5 * fovy))
        # planar2 from -y (its arms' plane); OpenArm from the front, the arms side by side;
        # a user's pair across the horizontal direction the arms spread least along
        model = self.plant.params.model
        cam.azimuth = (90.0 if model == "planar2" else 180.0 if model == "openarm"
                       else _thin_azimuth(pts))
        cam.elevation = -15.0
        if camera == "top":  # looking down -z, the scene's x to the right
            cam.azimuth, cam.elevation = 90.0, -90.0
        return cam

    def _pose(self, traj: Trajectory, k: int) -> None:
        self.plant.set_pose(traj["x_m"][k], traj["x_s"][k], float(traj["wall_x"][k]))

    def draw(self, traj: Trajectory, k: int) -> np.ndarray:
        """Kept tick ``k``: the arms, their ghosts, the plate, the two force arrows, the
        labels and the caption (and the panels with their cursor, in the split layout)."""
        self._pose(traj, k)
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        if "y_m" in traj.columns:  # task space: the packets hold tool points
            self._tool_ghosts(traj, k)
        else:
            self._ghosts(traj, k)
        tip_m = self.plant.tips()[0]
        self._arrow(tip_m, np.asarray(traj["f_tip_h"][k]), HAND_RGBA)
        if traj["contact"][k]:
            contact = self.plant.contact_point()
            if contact is not None:
                force = -np.asarray(traj["f_tip_e"][k])
                self._arrow(self._clear(contact[0], force), force, WALL_RGBA)
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        view = self._buf[::-1]
        t = float(traj["t"][k])
        frame = view if self._panels is None else self._panels.compose(view, t)
        view = frame[: self.view_height]
        from mj_teleop.render.overlay import draw_labels

        draw_labels(view, self._labels)
        held = [float(traj[c][k]) if c in traj.columns else None
                for c in ("delay_m2s", "delay_s2m")]
        self._caption.draw(view, self._caption.text(
            t, float(np.linalg.norm(traj["f_tip_e"][k])), *held, float(self._energy[k])))
        return frame

    def _ghosts(self, traj: Trajectory, k: int) -> None:
        """Both arms again, translucent and shadowless, where the packets each side holds
        at kept tick ``k`` put the other arm: the master at x_s^T in the slave's colour,
        the slave at x_m^T in the master's (the plate's and the world's geoms are not
        repeated)."""
        m, g, scn = self.model, self._ghost_data, self._mjv
        q_m, q_s, wall_q, signs = self._ghost_q
        g.qpos[:] = self.data.qpos
        g.qpos[q_m] = signs * np.asarray(traj["x_s_T"][k])
        g.qpos[q_s] = np.asarray(traj["x_m_T"][k])
        mujoco.mj_kinematics(m, g)
        first = scn.ngeom
        mujoco.mjv_addGeoms(m, g, self._opt, self._pert,
                            int(mujoco.mjtCatBit.mjCAT_DYNAMIC.value), scn)
        kept = first
        for i in range(first, scn.ngeom):
            geom = scn.geoms[i]
            if not (geom.objtype == int(mujoco.mjtObj.mjOBJ_GEOM)
                    and not np.isnan(self._ghost_rgb[geom.objid, 0])):
                continue
            if kept != i:
                _copy_geom(scn.geoms[kept], geom)
            out = scn.geoms[kept]
            out.rgba[:] = (*self._ghost_rgb[geom.objid], GHOST_ALPHA)
            out.matid = -1  # the colour, not the arm's material (OpenArm's are grey)
            out.castshadow = 0
            out.transparent = 1
            kept += 1
        scn.ngeom = kept

    def _tool_ghosts(self, traj: Trajectory, k: int) -> None:
        """A task-space run's ghosts (``tool_ghosts``): a sphere at the master's tool
        target the slave holds (the master's colour) and one at the slave's tool the
        master holds (the slave's)."""
        at_slave, at_master = tool_ghosts(traj, self._scene, k)
        add_sphere(self._mjv, at_slave, TOOL_GHOST_RADIUS, (*MASTER_RGBA, GHOST_ALPHA))
        add_sphere(self._mjv, at_master, TOOL_GHOST_RADIUS, (*SLAVE_RGBA, GHOST_ALPHA))

    def _clear(self, point: np.ndarray, force: np.ndarray) -> np.ndarray:
        """The wall arrow's start: ``point`` moved toward the camera until the arrow from
        it along ``force`` (scaled ``ARROW_M_PER_N``) is past every slave geom that lies
        between it and the camera, plus ``CLEARANCE`` (the arrow stays on its line of
        action on the picture); ``point`` itself when nothing covers it or the cover is
        deeper than ``MAX_CLEAR``."""
        m, d = self.model, self.data
        cam = np.asarray(self._mjv.camera[0].pos, dtype=float)
        toward = cam - point
        toward /= float(np.linalg.norm(toward))
        end = point + ARROW_M_PER_N * force
        depth = 0.0
        geomid = np.zeros(1, dtype=np.int32)
        for f in np.linspace(0.0, 1.0, 9):
            p = (1.0 - f) * point + f * end
            x = 0.0
            while True:  # the ray's crossings of slave geoms, each from the last one on
                hit = mujoco.mj_ray(m, d, p + (x + 1e-6) * toward, toward, None, 0, -1, geomid)
                if hit < 0 or int(m.geom_bodyid[geomid[0]]) not in self._slave_body:
                    break
                x += hit + 1e-6
                if x > MAX_CLEAR:
                    return point
            depth = max(depth, x)
        return point + (depth + CLEARANCE) * toward if depth > 0.0 else point

    def _make_labels(self, full_height: int) -> list:
        """The arms' names under their bases (the body of each arm's first joint: arms
        on one torso share their parent), as the single-link video's, projected through
        the free camera."""
        from mj_teleop.render.overlay import make_labels

        m, d = self.model, self.data
        mujoco.mjv_updateScene(m, d, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        bases = {}
        for name, dofs in (("master", self.plant.dofs_m), ("slave", self.plant.dofs_s)):
            bases[name] = d.xpos[int(m.dof_bodyid[dofs[0]])].copy()
        return make_labels(bases, self._project, max(10, full_height // 36),
                           self._caption.band_h, self.width, self.view_height)

    def _project(self, point: np.ndarray) -> tuple[float, float]:
        """Pixel (column, row) of a world point in the 3D view: the free camera's pinhole
        as ``mjv_updateScene`` set it (the left eye's pose and frustum)."""
        c = self._mjv.camera[0]
        forward, up = np.asarray(c.forward, float), np.asarray(c.up, float)
        right = np.cross(forward, up)
        p = np.asarray(point, dtype=float) - np.asarray(c.pos, float)
        z = float(forward @ p)
        half = 0.5 * (c.frustum_top - c.frustum_bottom)
        f = 0.5 * self.view_height * c.frustum_near / half
        centre = 0.5 * (c.frustum_top + c.frustum_bottom) / c.frustum_near
        return (0.5 * self.width + f * float(right @ p) / z,
                0.5 * self.view_height - f * (float(up @ p) / z - centre))

    def frames(self, traj: Trajectory, fps: float) -> Iterator[np.ndarray]:
        """The video's frames, one per ``1/fps`` of the run."""
        for k in frame_ticks(traj, fps):
            yield self.draw(traj, int(k))

    def _arrow(self, start: np.ndarray, force: np.ndarray, rgba: tuple) -> None:
        if float(np.linalg.norm(force)) > 0.0:
            add_arrow(self._mjv, start, np.asarray(start) + ARROW_M_PER_N * force,
                      ARROW_WIDTH, rgba)

    def close(self) -> None:
        """Free the MuJoCo render context and the GL context; a second call does nothing."""
        self._gl, self._con = free_contexts(self._gl, self._con)


def tool_ghosts(traj: Trajectory, scene: Scene, k: int) -> np.ndarray:
    """A task-space run's ghost tool points at kept tick ``k`` (2, 3; world, m): the
    master's target the slave holds (x_m^T) and the slave's tool the master holds, in
    the master's workspace (p_m + (x_s^T - y_m) / scale), each along the task axes, its
    other coordinates its own tool's (``tip_s``, ``tip_m``)."""
    from mj_teleop.controllers.task import axes_index

    axes = list(axes_index(scene.arms.task_axes))
    out = np.array([traj["tip_s"][k], traj["tip_m"][k]], dtype=np.float64)
    out[0, axes] = traj["x_m_T"][k]
    out[1, axes] = traj["p_m"][k] + (traj["x_s_T"][k] - traj["y_m"][k]) / scene.arms.scale
    return out


def _copy_geom(dst: mujoco.MjvGeom, src: mujoco.MjvGeom) -> None:
    """Copy every field of one of a scene's geoms into another."""
    for name in _GEOM_FIELDS:
        value = getattr(src, name)
        if isinstance(value, np.ndarray):
            getattr(dst, name)[...] = value
        else:
            setattr(dst, name, value)


_GEOM_FIELDS = tuple(a for a in dir(mujoco.MjvGeom) if not a.startswith("_"))


def _thin_azimuth(points: np.ndarray) -> float:
    """The free camera's azimuth (degrees, in [90, 270)) looking along the horizontal
    direction the ``points`` (world, m) spread least along: a planar pair is seen across
    its plane, arms side by side from the front (planar2's 90 and OpenArm's 180)."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    az = float(np.degrees(np.arctan2(vecs[1, 0], vecs[0, 0]))) % 360.0
    return az if 90.0 <= az < 270.0 else (az + 180.0) % 360.0

