"""The frames of a run of arms with many joints (issue 19): both whole arms in 3D.

Playback, not simulation: each frame puts the kept tick at or before its time
(both arms' joints and the wall plate) into a fresh ``ArmPlant`` of the scene and
draws MuJoCo's model offscreen (the arms' own meshes and colours, the plate)
through a free camera framed once on the arms' sweep over the run and the wall,
with two arrows: the operator's force at the master's tip (``f_tip_h``) and the
wall's force on the slave at the contact's mean point (``-f_tip_e``), scaled
``ARROW_M_PER_N``; across the top the single-link video's caption (``overlay.Caption``:
the time, kind, θ, delays, the held delays, the wall's force at the tool and the channel
energy).  The layout is the 3D view only (the single-link video's split panels draw one
joint).
"""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from mj_teleop.render.gl import gl_backend
from mj_teleop.render.playback import frame_times
from mj_teleop.render.view3d import add_arrow, free_contexts
from mj_teleop.scene import Scene
from mj_teleop.trajectory import Trajectory

__all__ = ["ARROW_M_PER_N", "CAMERAS", "HAND_RGBA", "WALL_RGBA", "JointedView", "frame_ticks"]

#: The cameras a video of arms with many joints is drawn through, framed on the run
#: (``--camera``), as the single-link model's two.
CAMERAS = {"overview": "from the front and a little above (the default)",
           "top": "from straight above, looking down"}
#: Force-arrow length per newton (m/N): 5 N -> 20 cm.
ARROW_M_PER_N = 0.04
ARROW_WIDTH = 0.008
#: The operator's arrow and the wall's.
HAND_RGBA = (0.15, 0.55, 0.95, 1.0)
WALL_RGBA = (0.85, 0.10, 0.65, 1.0)


def frame_ticks(traj: Trajectory, fps: float) -> np.ndarray:
    """Each frame's kept tick: the last at or before the frame's time."""
    times = frame_times(traj, fps)
    t = traj["t"]
    i = np.searchsorted(t, times + 1e-6 * max(traj.dt, 1e-12), side="right") - 1
    return np.clip(i, 0, max(len(t) - 1, 0))


class JointedView:
    """The scene's arms drawn offscreen at ``width`` x ``height``; a context manager.

    ``frames(traj, fps)`` yields (height, width, 3) uint8 views into one buffer (top
    row first) that the next frame overwrites.
    """

    def __init__(self, scene: Scene, width: int, height: int, traj: Trajectory,
                 camera: str = "overview"):
        _, ctx_cls = gl_backend()
        from mj_teleop.simulate_jointed import arm_plant

        self.plant = arm_plant(scene)
        m = self.model = self.plant.model
        self.data = self.plant.data
        # A brighter headlight than the models' own light (which grazes the plate).
        m.vis.headlight.ambient[:] = 0.35
        m.vis.headlight.diffuse[:] = 0.6
        # An offscreen buffer the frame's size (a user's MJCF may keep MuJoCo's 640 x 480,
        # and GL then draws only that corner of a larger frame; or ask for more than the
        # GL makes, which check_video_settings checks the frame against).
        m.vis.global_.offwidth = width
        m.vis.global_.offheight = height
        self.width, self.height = width, height
        self._gl = ctx_cls(width, height)
        self._gl.make_current()
        self._mjv = mujoco.MjvScene(m, maxgeom=m.ngeom + 16)
        self._con = mujoco.MjrContext(m, int(mujoco.mjtFontScale.mjFONTSCALE_150.value))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value), self._con)
        self._opt = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._buf = np.empty((height, width, 3), dtype=np.uint8)
        self._mjv.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0
        self._cam = self._frame_camera(traj, camera)
        # the single-link video's caption band: kind, theta, delays, the held delays, the
        # wall's force at the tool and the channel energy at the frame's tick
        from mj_teleop.metrics import channel_energy
        from mj_teleop.render.overlay import Caption

        self._caption = Caption(scene, width, height)
        self._energy = channel_energy(traj) if len(traj) else np.zeros(0)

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
        """Kept tick ``k``: the arms, the plate, the two force arrows and the caption."""
        self._pose(traj, k)
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, self.data, self._opt, None, self._cam,
                               int(mujoco.mjtCatBit.mjCAT_ALL.value), self._mjv)
        tip_m = self.plant.tips()[0]
        self._arrow(tip_m, np.asarray(traj["f_tip_h"][k]), HAND_RGBA)
        if traj["contact"][k]:
            contact = self.plant.contact_point()
            if contact is not None:
                self._arrow(contact[0], -np.asarray(traj["f_tip_e"][k]), WALL_RGBA)
        mujoco.mjr_render(self._rect, self._mjv, self._con)
        mujoco.mjr_readPixels(self._buf, None, self._rect, self._con)
        frame = self._buf[::-1]
        held = [float(traj[c][k]) if c in traj.columns else None
                for c in ("delay_m2s", "delay_s2m")]
        self._caption.draw(frame, self._caption.text(
            float(traj["t"][k]), float(np.linalg.norm(traj["f_tip_e"][k])), *held,
            float(self._energy[k])))
        return frame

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


def _thin_azimuth(points: np.ndarray) -> float:
    """The free camera's azimuth (degrees, in [90, 270)) looking along the horizontal
    direction the ``points`` (world, m) spread least along: a planar pair is seen across
    its plane, arms side by side from the front (planar2's 90 and OpenArm's 180)."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    az = float(np.degrees(np.arctan2(vecs[1, 0], vecs[0, 0]))) % 360.0
    return az if 90.0 <= az < 270.0 else (az + 180.0) % 360.0

