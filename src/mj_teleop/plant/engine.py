"""The paper's single-link pair in MuJoCo: the master and slave arms of eqs. (1)-(2) and
the wall, as ``models/teleop.xml`` with the scene's numbers.

``Plant(params)`` (``PlantParams``) loads ``models/teleop.xml``, applies the numbers
(inertia, damping, the wall's pose and compliance, dt) and resolves every name to an
id once.  No run steps it (issue 29, one loop for every arm): it is the pair's model,
the source of its n = 1 MJCF pair (``paper_pair.as_mjcf_pair`` copies each link's
inertia and damping and places the plate where its wall is) and the scene its video
draws (``render``), with the geometry's one home (``wall_normal_at``, ``tip_at``).

**Inertia.** The links' mass and inertia are scaled so that the inertia about each
joint equals the params' m exactly (the mesh only sets the shape), so MuJoCo's mass
matrix is diag(m_m, m_s) plus the wall plate.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import mujoco
import numpy as np

from mj_teleop._resources import model_path
from mj_teleop.plant.params import PlantParams

__all__ = ["CTRL_LIMIT", "MESH_LENGTH", "PLATE_HALF_THICKNESS", "TIP_RADIUS", "Plant"]

#: Tip sphere radius and wall plate half-thickness (m); match models/teleop.xml.
TIP_RADIUS = 0.008
PLATE_HALF_THICKNESS = 0.003
#: The link length the mesh was made for (scripts/make_meshes.py).
MESH_LENGTH = 0.1
#: MuJoCo zeroes a control that is non-finite or beyond this, and only warns.
CTRL_LIMIT = float(mujoco.mjMAXVAL)


class Plant:
    """The MuJoCo model and data of one plant, with ids resolved once.

    Its attributes::

      params: the ``PlantParams`` it was built from.
      model, data: the ``mujoco.MjModel`` / ``MjData``.
      qm, qs, qw: qpos addresses of the master and slave hinges and the wall slide.
      dm, ds, dw: their dof addresses.
      act_m, act_s, act_h: actuator ids of the master motor, slave motor, human hand.
      b2_m, b2_s, b2_h: the velocity coefficients of their biases (-B_m, -B_s, -B_h).
    """

    def __init__(self, params: PlantParams):
        # Long: builds the model, then resolves every id, one lookup a line.
        self.params = params
        spec = mujoco.MjSpec.from_file(str(model_path()))
        ell = params.link_length
        scale = ell / MESH_LENGTH
        spec.mesh("link_mesh").scale = [scale, 1.0, 1.0]
        for side in ("master", "slave"):
            spec.geom(f"{side}_tip").pos = [ell, 0.0, 0.0]
            spec.site(f"{side}_tip_site").pos = [ell, 0.0, 0.0]
        self.model = model = spec.compile()
        self.data = mujoco.MjData(model)
        m, d = model, self.data

        def jid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

        def bid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)

        def aid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

        self.j_m, self.j_s, self.j_w = jid("master_hinge"), jid("slave_hinge"), jid("wall_slide")
        self.qm, self.qs = int(m.jnt_qposadr[self.j_m]), int(m.jnt_qposadr[self.j_s])
        self.dm, self.ds = int(m.jnt_dofadr[self.j_m]), int(m.jnt_dofadr[self.j_s])
        self.dw = int(m.jnt_dofadr[self.j_w])
        self.qw = int(m.jnt_qposadr[self.j_w])
        self.act_m, self.act_s = aid("master_motor"), aid("slave_motor")
        self.act_h = aid("human_hand")
        self.body_master, self.body_slave = bid("master_link"), bid("slave_link")
        self.body_wall, self.body_mount = bid("wall"), bid("wall_mount")
        self.tip_site_m = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "master_tip_site")
        self.tip_site_s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "slave_tip_site")

        p, w = params, params.wall
        m.opt.timestep = params.dt
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        # A bad state stays visible where it arises (the run stops there) instead of
        # MuJoCo resetting the data to zeros and carrying on.
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self._set_joint_inertia(self.body_master, self.dm, p.m_m)
        self._set_joint_inertia(self.body_slave, self.ds, p.m_s)
        m.dof_damping[self.dm] = p.c_m
        m.dof_damping[self.ds] = p.c_s
        # Eqs. (14)/(26): the local -K x - B xdot as the actuators' affine bias.
        m.actuator_biasprm[self.act_m, :3] = (0.0, -p.K_m, -p.B_m)
        m.actuator_biasprm[self.act_s, :3] = (0.0, -p.K_s, -p.B_s)
        if p.hand is not None:
            m.actuator_biasprm[self.act_h, :3] = (0.0, -p.hand[0], -p.hand[1])
        else:
            m.actuator_biasprm[self.act_h, :3] = (0.0, 0.0, 0.0)
        self.b2_m = float(m.actuator_biasprm[self.act_m, 2])
        self.b2_s = float(m.actuator_biasprm[self.act_s, 2])
        self.b2_h = float(m.actuator_biasprm[self.act_h, 2])

        # The wall: plate pose from the contact angle, spring-damper mount in N/m, N*s/m.
        a = w.angle
        self.wall_normal = self.wall_normal_at(a)
        tip = self.tip_at("slave", a)
        m.body_pos[self.body_mount] = tip + (TIP_RADIUS + PLATE_HALF_THICKNESS) * self.wall_normal
        half = 0.5 * (a + math.pi / 2)
        m.body_quat[self.body_mount] = (math.cos(half), 0.0, 0.0, math.sin(half))
        m.jnt_stiffness[self.j_w] = w.stiffness
        m.dof_damping[self.dw] = w.damping
        m.body_mass[self.body_wall] = w.mass
        # The tip-plate contact: as stiff as the step allows (time constant 2 dt).
        m.pair_solref[0, 0] = max(m.pair_solref[0, 0], 2.0 * params.dt)
        if not w.enabled:
            # No wall: no contact, and nothing drawn that the slave could seem to meet.
            m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
            for name in ("wall_plate", "wall_mount_geom"):
                m.geom_rgba[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name), 3] = 0.0
        mujoco.mj_setConst(m, d)
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)

    @staticmethod
    @contextlib.contextmanager
    def capture_warnings() -> Iterator[list[str]]:
        """Collect MuJoCo's warnings (instead of stderr and MUJOCO_LOG.TXT) while the block
        runs: the list fills with their messages (process-wide while it runs)."""
        caught: list[str] = []
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(caught.append)
        try:
            yield caught
        finally:
            mujoco.set_mju_user_warning(previous)

    # -- geometry: the one home of the wall normal and the tips --------------------

    @staticmethod
    def wall_normal_at(angle: float) -> np.ndarray:
        """The wall's normal (world, unit), pointing away from the slave: the tangent of the
        tip's circle at the contact angle.  The plate slides along it; the mount's local +x."""
        return np.array([-math.sin(angle), math.cos(angle), 0.0])

    def tip_at(self, side: str, angle: float | np.ndarray) -> np.ndarray:
        """World position of an arm's tip (``side`` "master" or "slave") at joint angle(s);
        (3,) for a scalar angle, (n, 3) for an array."""
        base = self.model.body(f"{side}_base").pos
        a = np.asarray(angle, dtype=float)
        ell = self.params.link_length
        tip = base + ell * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)
        return tip

    def _set_joint_inertia(self, body: int, dof: int, target: float) -> None:
        """Scale a link's mass and inertia so its inertia about the joint is ``target``."""
        m = self.model
        axis = m.jnt_axis[m.dof_jntid[dof]]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[body])
        rot = rot.reshape(3, 3)
        inertia = rot @ np.diag(m.body_inertia[body]) @ rot.T
        r = m.body_ipos[body] - m.jnt_pos[m.dof_jntid[dof]]
        r_perp = r - axis * (axis @ r)
        about_joint = axis @ inertia @ axis + m.body_mass[body] * (r_perp @ r_perp)
        k = target / about_joint
        m.body_mass[body] *= k
        m.body_inertia[body] *= k

    # -- state -----------------------------------------------------------------

    def mass_matrix(self) -> np.ndarray:
        """MuJoCo's dense joint-space mass matrix (nv x nv)."""
        out = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, out)
        return out

    def contact_torque(self) -> float:
        """f_e: the torque MuJoCo's contact exerts on the slave, positive opposing +x (eq. (2))."""
        return -float(self.data.qfrc_constraint[self.ds])

    def tip_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions of the master's and slave's tip sites (after ``mj_forward``)."""
        return (self.data.site_xpos[self.tip_site_m].copy(),
                self.data.site_xpos[self.tip_site_s].copy())

    def set_state(self, x_m: float, x_s: float, v_m: float = 0.0, v_s: float = 0.0) -> None:
        """Put the arms at the given angles and velocities (for playback and tests)."""
        d = self.data
        d.qpos[self.qm], d.qpos[self.qs] = x_m, x_s
        d.qvel[self.dm], d.qvel[self.ds] = v_m, v_s
        mujoco.mj_forward(self.model, d)
