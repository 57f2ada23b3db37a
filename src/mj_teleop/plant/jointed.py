"""The plant with many joints (issue 19): a master and a slave arm from MJCF, the wall
plate any slave link can touch, and MuJoCo's half of every control tick, per joint.

``ArmPlant(params)`` (``ArmsParams``) builds the pair of ``params.model``
(``plant.arms``: planar2, OpenArm, or a user's MJCF), and, with MuJoCo's spec editing:

* each paired joint's motor a general actuator with gain 1 and an affine bias
  -K q - B q̇ on its joint, so a joint's impedance is integrated implicitly as in
  the one-joint ``Plant`` (``engine``), and the torque applied over a step is
  ``actuator_force + b2 (v' - v)`` there too;
* the wall: a box plate on a slide joint along the wall's normal with a spring
  (N/m) and a damper (N·s/m), weightless (``gravcomp``), which collides with every
  geom of the slave and nothing else, its contact as stiff as the step allows; its
  contact force on the slave, ``Jᵀ f`` at
  each contact point (``arms.contact_torque``), is the slave's f_e, eq. (2);
* OpenArm's grippers fixed (their joints, actuators and mimic constraint removed:
  the fingers become part of the hand).

A tick is ``begin`` (``mj_step1``: the inertia M(q) and the bias torques h(q, q̇) =
``qfrc_bias`` at the tick's start, for the compensation and the observers), then
``finish`` (the motors' ctrl and the operator's force, ``mj_step2``, and any further
sub-steps with the command held).  The master's coordinates are ``sign * q``
(``ArmModel.master_signs``): the plant turns them, its torques and its M and h into
the master joints' own and back, so everything above sees mirrored arms alike.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from mj_teleop.plant.arms import (
    HAND,
    arm_dofs,
    contact_torque,
    mjcf_motors,
    mjcf_spec,
    openarm_package,
    openarm_spec,
    planar2_spec,
    stylus_openarm_spec,
)
from mj_teleop.plant.params import MIN_DIRECTION_LENGTH, ArmsParams
from mj_teleop.sums import dot, matvec, weighted_rows

__all__ = ["PLATE_HALF_THICKNESS", "SLAVE_GROUP", "ArmPlant", "OperatingPoint", "unit"]

#: The wall plate's half thickness along its normal (m).
PLATE_HALF_THICKNESS = 0.005
#: The plate's contact impedance, the single-link wall's (models/teleop.xml): d = 0.99,
#: so the contact enforces 99 % of what its rows ask.  MuJoCo's default (0.9-0.95) leaks
#: 5-10 % of a sticking point's slip through, a damper the linearised loop does not
#: hold (planar2 pd on an 8000 N/m wall with μ = 0.3 decayed 0.11 1/s faster than its
#: roots; with 0.99, 0.02).
PLATE_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
#: The collision bit the plate and the slave's geoms share (and nothing else).
SLAVE_GROUP = 4
#: Central-difference step (rad) of the geometric stiffness.
_DQ = 1e-6


def unit(v, what: str, size: int = 3) -> np.ndarray:
    """The direction ``v`` (``size`` numbers: three in space, one a joint in joint space)
    over its length: what the wall's normal and the operator's push (``push``,
    ``push_joints``) are used as.  Raises ``ValueError`` naming ``what`` for anything
    else (not ``size`` finite numbers, or shorter than ``MIN_DIRECTION_LENGTH``, whose
    division would give MuJoCo a NaN pose: a scene refuses it at load, this guards the
    blocks)."""
    a = np.asarray(v, dtype=float)
    length = np.linalg.norm(a) if a.shape == (size,) else 0.0
    if not (np.isfinite(a).all() and MIN_DIRECTION_LENGTH <= length < math.inf):
        raise ValueError(f"{what} = {a.tolist()}: must be a direction, {size} finite "
                         f"number{'s' * (size != 1)} of length at least "
                         f"{MIN_DIRECTION_LENGTH:g}")
    return a / length


def _spec(params: ArmsParams) -> mujoco.MjSpec:
    if params.model == "mjcf":  # a user's pair: its files, a motor on every paired joint
        arms = params.arms
        return mjcf_motors(mjcf_spec(arms.files, arms.offsets),
                           (*arms.master_joints, *arms.slave_joints))
    if params.model == "planar2":
        spec = planar2_spec()
        spec.delete(spec.pair("slave_wall"))
        spec.delete(spec.body("wall"))
        return spec
    # OpenArm's pair, or its follower led by the stylus (its left arm deleted)
    spec = stylus_openarm_spec() if params.model == "stylus_openarm" else openarm_spec()
    for eq in list(spec.equalities):
        if eq.name.endswith("_ee_finger_joint_mimic"):
            spec.delete(eq)
    for act in list(spec.actuators):
        if "finger" in act.name:
            spec.delete(act)
    for joint in list(spec.joints):
        if "finger_joint" in joint.name:
            spec.delete(joint)
    return spec


def _subtree_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody) -> list:
    out = list(body.geoms)
    for child in body.bodies:
        out += _subtree_geoms(spec, child)
    return out


def _frame_quat(normal: np.ndarray) -> list[float]:
    """A quaternion turning local +x onto ``normal`` (unit)."""
    quat = np.zeros(4)
    mujoco.mju_quatZ2Vec(quat, normal)  # local +z onto the normal
    # then local +x onto local +z: a quarter turn about local -y
    half = math.sqrt(0.5)
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, quat, np.array([half, 0.0, -half, 0.0]))
    return out.tolist()


@dataclass(frozen=True)
class OperatingPoint:
    """What the linearised loop needs from MuJoCo at a rest configuration (SI units):
    each arm's inertia (n, n, the master's in its coordinates), the contact's normal
    Jacobian J_n (n,; None: no contact) and the held forces' geometric stiffness
    K_gm, K_gs (n, n; -∂τ/∂q of the operator's torque, ∂f_e/∂q of the wall's)."""

    M_m: np.ndarray
    M_s: np.ndarray
    J_n: np.ndarray | None
    K_gm: np.ndarray
    K_gs: np.ndarray | None
    #: How far (m) the contact's points lie from their mean: 0 for one point.
    contact_spread: float = 0.0
    #: The largest |f_t| / (μ f_n) over the contact's points (0: frictionless): near 1 a
    #: point is about to slide, and sticking is not what it does.
    slip: float = 0.0
    #: The contact as MuJoCo's constraint rows (``ArmPlant.contact_rows``): (J, R, K, B),
    #: None without contact.
    rows: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None


def _slice_or(idx: np.ndarray):
    """``idx`` as a slice when it is consecutive (a cheaper read), else itself; either
    way, indexing with it and then a slice or ``np.ix_``-free 2-D read stays valid."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


@functools.lru_cache(maxsize=8)
def _model(params: ArmsParams, visuals: bool = True) -> mujoco.MjModel:
    """The compiled model of ``params`` (its arms, motors, wall, options), built once
    per process; ``_compiled`` hands out copies (a run changes its biases).
    ``visuals=False``: without the meshes only drawn (``_drop_visual_meshes``)."""
    # Long: the model's edits with MjSpec, one a few lines, in the order MuJoCo needs.
    arms = params.arms
    spec = _spec(params)
    spec.option.timestep = params.dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Elliptic friction cones: a contact's rows are its force in the contact frame.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.gravity = [0.0, 0.0, -9.81] if params.gravity else [0.0, 0.0, 0.0]
    # Each paired joint's motor: gain 1, the impedance as its affine bias.
    joints = (*arms.master_joints, *arms.slave_joints)
    by_joint = {a.target: a for a in spec.actuators}
    for j in joints:
        act = by_joint[j]
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[:3] = [1.0, 0.0, 0.0]
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[:3] = [0.0, 0.0, 0.0]
        act.gear[:] = [1.0, 0, 0, 0, 0, 0]
        act.ctrllimited = 0
        act.forcelimited = 0
    if params.push_joints:
        _add_hand(spec, params)
    # The wall: a weightless plate on a spring along its normal, facing the slave.
    w = params.wall
    normal = unit(params.wall_normal, "wall_normal")
    mount = spec.worldbody.add_body(
        name="wall_mount",
        pos=(np.asarray(params.wall_position) + PLATE_HALF_THICKNESS * normal).tolist(),
        quat=_frame_quat(normal))
    plate = mount.add_body(name="wall", gravcomp=1.0)
    plate.add_joint(name="wall_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0],
                    stiffness=w.stiffness, damping=w.damping)
    plate.add_geom(name="wall_plate", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[PLATE_HALF_THICKNESS, arms.wall_half_size, arms.wall_half_size],
                   mass=w.mass, rgba=[0.45, 0.70, 0.45, 1.0 if w.enabled else 0.0],
                   contype=0, conaffinity=SLAVE_GROUP if w.enabled else 0,
                   condim=3 if params.wall_friction > 0 else 1,
                   friction=[params.wall_friction, 0.005, 0.0001],
                   # as stiff as the physics step allows (time constant 2 sim.dt, not
                   # the control tick's: sub-stepping refines the contact), as in Plant:
                   # the wall's compliance is its spring, not the contact's softness;
                   # its priority, above every geom's of the arms (OpenArm's are 1),
                   # makes these the contact's parameters and friction (MuJoCo mixes
                   # them otherwise: the arm's friction 1 won over wall_friction)
                   solref=[2.0 * params.dt, 1.0],
                   solimp=list(PLATE_SOLIMP),
                   priority=1 + max((int(g.priority) for g in spec.geoms), default=0))
    slave_root = spec.body(arms.slave_root or arms.slave_body)
    while not arms.slave_root and slave_root.parent.name != "world":
        slave_root = slave_root.parent
    geoms = _subtree_geoms(spec, slave_root)
    colliding = [g for g in geoms if g.contype or g.conaffinity] or geoms
    for g in colliding:  # the slave's collision geoms (all, when it has none: planar2)
        g.contype = int(g.contype) | SLAVE_GROUP
    if not visuals:
        _drop_visual_meshes(spec)
    return spec.compile()


def _add_hand(spec: mujoco.MjSpec, params: ArmsParams) -> None:
    """The human's hand in joint space (``ArmsParams.push_joints``): a fixed tendon of
    length w·x over the master's joints (coefficient w_i sign_i on joint i, so that its
    length is in the master's coordinates) and a general actuator on it, gain 1 and an
    affine bias, as ``models/teleop.xml``'s ``human_hand`` on the single-link master's
    joint (its bias set by ``ArmPlant.set_hand``)."""
    arms = params.arms
    w = unit(params.push_joints, "push_joints", arms.n)
    tendon = spec.add_tendon(name=HAND)
    for joint, coef in zip(arms.master_joints, w * np.asarray(arms.master_signs),
                           strict=True):
        tendon.wrap_joint(joint, float(coef))
    spec.add_actuator(name=HAND, target=HAND, trntype=mujoco.mjtTrn.mjTRN_TENDON,
                      dyntype=mujoco.mjtDyn.mjDYN_NONE, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                      gainprm=[1.0] + [0.0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                      biasprm=[0.0] * 10, ctrllimited=0, forcelimited=0)


def _drop_visual_meshes(spec: mujoco.MjSpec) -> None:
    """Delete the geoms that are meshes only drawn (no collision bits, in a body whose
    inertia is its own ``<inertial>``, so they weigh nothing) and the meshes only they
    use: OpenArm's visual meshes are 108k of its 128k vertices, 40 of its 48 MB, and a
    model copy (``_compiled``) takes 55-80 ms with them, 1.2 without.  The physics is
    the same, bit for bit (``tests/test_jointed.py``)."""
    kept = set()
    drawn = []
    for geom in spec.geoms:
        body = geom.parent
        if (geom.type == mujoco.mjtGeom.mjGEOM_MESH and not geom.contype
                and not geom.conaffinity and body.explicitinertial):
            drawn.append(geom)
        elif geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            kept.add(geom.meshname)
    unused = {g.meshname for g in drawn} - kept
    for geom in drawn:
        spec.delete(geom)
    for mesh in list(spec.meshes):
        if mesh.name in unused:
            spec.delete(mesh)


def _compiled(params: ArmsParams, visuals: bool = True) -> mujoco.MjModel:
    """A fresh copy of ``_model(params, visuals)`` (compiling OpenArm takes 0.3 s, a copy
    0.05 s with its visual meshes, 0.001 s without)."""
    return copy.copy(_model(params, visuals))


class ArmPlant:
    """A pair of jointed arms and the wall in MuJoCo, ids resolved once; ``visuals``:
    with the meshes only drawn (a video's), or without (a run's: the same physics).

    Attributes:
      params: the ``ArmsParams``; arms: its ``ArmModel``; n: the paired joints.
      model, data: the ``mujoco.MjModel`` / ``MjData``.
      dofs_m, dofs_s: the paired joints' dof addresses (master, slave).
      signs: the master's coordinate signs (n,).
      damping_m, damping_s: the joints' viscous coefficients (N·m·s/rad), as built.
      wall_geom: the plate's geom id.
      hand_w: the operator's direction in the master's joint space (n,, unit;
        ``params.push_joints``), None when the operator pushes at the tip (``push``);
        act_h: the hand's actuator on the tendon w·x (-1: none); hand_length0: w·x at
        the start (the tendon's length).
    """

    def __init__(self, params: ArmsParams, visuals: bool = True):
        # Long: builds the model (the arms, the motors' biases, the wall), then binds
        # every id the tick touches.
        self.params = params
        self.arms = arms = params.arms
        self.n = arms.n  # the slave's joints; the master's n_m (unlike only in task space)
        self.n_m = n_m = arms.n_m
        if arms.extra == "openarm":  # the package, even when its model is compiled already
            openarm_package()
        self.model = m = _compiled(dataclasses.replace(
            params, q0=(), K_m=(), B_m=(), K_s=(), B_s=(), computed_torque=False,
            hand=None, master_q0=()), visuals)
        self.data = d = mujoco.MjData(m)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)

        def jid(name: str) -> int:
            return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)

        self.dofs_m = np.array(arm_dofs(m, list(arms.master_joints)))
        self.dofs_s = np.array(arm_dofs(m, list(arms.slave_joints)))
        self.q_m = np.array([m.jnt_qposadr[jid(j)] for j in arms.master_joints])
        self.q_s = np.array([m.jnt_qposadr[jid(j)] for j in arms.slave_joints])
        self.signs = np.asarray(arms.master_signs, dtype=float)
        act_of = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)
                  if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
        self.act_m = np.array([act_of[jid(j)] for j in arms.master_joints])
        self.act_s = np.array([act_of[jid(j)] for j in arms.slave_joints])
        self.wall_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall_plate")
        self._wall_joint = jid("wall_slide")
        self.wall_q = int(m.jnt_qposadr[self._wall_joint])
        self.tip_m, self.tip_s = self._tip(arms.master_tip), self._tip(arms.slave_tip)
        self.wall_normal = unit(params.wall_normal, "wall_normal")
        self.damping_m = m.dof_damping[self.dofs_m].copy()
        self.damping_s = m.dof_damping[self.dofs_s].copy()
        q0 = np.asarray(params.q0 or arms.q0, dtype=float)
        d.qpos[self.q_m] = self.signs * np.asarray(
            params.master_q0 or arms.master_q0 or q0, dtype=float)
        d.qpos[self.q_s] = q0
        self._bias = m.actuator_biasprm
        # the velocity coefficients now in the motors' biases, [master; slave]
        # (set_impedance keeps them)
        self._b2_2 = np.zeros(n_m + self.n)
        self.set_impedance(+1.0, np.asarray(params.K_m or [0.0] * n_m),
                           np.asarray(params.B_m or [0.0] * n_m))
        self.set_impedance(-1.0, np.asarray(params.K_s or [0.0] * self.n),
                           np.asarray(params.B_s or [0.0] * self.n))
        mujoco.mj_forward(m, d)
        self.joint_hand = bool(params.push_joints)
        self.act_h = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, HAND) \
            if self.joint_hand else -1
        self.hand_w = unit(params.push_joints, "push_joints", n_m) \
            if self.joint_hand else None
        self.hand_length0 = float(d.ten_length[m.actuator_trnid[self.act_h, 0]]) \
            if self.joint_hand else 0.0
        self.b2_h = 0.0  # the hand's velocity coefficient (-B_h), set_hand's
        if self.joint_hand:
            self.set_hand(*(params.hand or (0.0, 0.0)))
        self._M = np.zeros((m.nv, m.nv))
        self._jac = np.zeros((3, m.nv))
        self._jac6 = np.zeros((6, m.nv))  # tool_state's: translation, rotation
        self._ix_m = np.ix_(self.dofs_m, self.dofs_m)
        self._ix_s = np.ix_(self.dofs_s, self.dofs_s)
        # Fast reads: a slice where the dofs (qpos addresses) run in order, else the list.
        self._dm, self._ds = _slice_or(self.dofs_m), _slice_or(self.dofs_s)
        self._mirrored = bool(np.any(self.signs != 1.0))
        self._Mm = (self._dm, self._dm) if isinstance(self._dm, slice) else self._ix_m
        self._Ms = (self._ds, self._ds) if isinstance(self._ds, slice) else self._ix_s
        self._dense = not mujoco.mj_isSparse(m)
        self._q2 = np.concatenate([self.q_m, self.q_s])
        self._d2 = np.concatenate([self.dofs_m, self.dofs_s])
        self._act2 = np.concatenate([self.act_m, self.act_s])
        self._S2 = np.concatenate([self.signs, np.ones(self.n)])
        self._ss = np.outer(self.signs, self.signs)
        self._zero_n, self._zero3 = np.zeros(self.n), np.zeros(3)

    # -- MuJoCo's half of the control tick ------------------------------------------

    def set_impedance(self, side: float, K: np.ndarray, B: np.ndarray) -> None:
        """Each joint's impedance (N·m/rad, N·m·s/rad, arrays (n,)) in its motor's affine
        bias; ``side`` +1 the master's, -1 the slave's."""
        act = self.act_m if side > 0 else self.act_s
        self._bias[act, 1] = -K
        self._bias[act, 2] = -B
        self._b2_2[slice(0, self.n_m) if side > 0 else slice(self.n_m, None)] = (
            self._bias[act, 2])

    def set_hand(self, K_h: float, B_h: float) -> None:
        """The human's hand in joint space (``hand_w``), as the single-link ``Plant``'s:
        the impedance K_h (N·m/rad), B_h (N·m·s/rad) in its actuator's affine bias,
        K_h (w·x(0) - w·x) - B_h w·ẋ, integrated implicitly by MuJoCo; its ctrl
        (``finish``'s ``c_h``) is the profile: K_h x_d, or a torque along w with
        ``set_hand(0, 0)``."""
        if not self.joint_hand:
            raise ValueError("set_hand: the operator pushes at the master's tip (arms.push); "
                             "the hand in joint space needs arms.push_joints")
        self._bias[self.act_h, :3] = (K_h * self.hand_length0, -K_h, -B_h)
        self.b2_h = float(self._bias[self.act_h, 2])

    def begin(self) -> tuple[np.ndarray, ...]:
        """The tick's start (``mj_step1``): ``(x_m, v_m, x_s, v_s, wall_x, M_m, M_s, h_m,
        h_s)``, the joint coordinates and velocities (n,), the plate's displacement (m),
        each arm's inertia matrix (n, n, the armature on its diagonal) and bias torques
        (n,), the master's in its own coordinates: ``begin_stacked``'s, split."""
        n = self.n_m
        x, v, wall_x, M_m, M_s, h = self.begin_stacked()
        return x[:n], v[:n], x[n:], v[n:], wall_x, M_m, M_s, h[:n], h[n:]

    def operator_torque(self, force: np.ndarray) -> np.ndarray:
        """Jᵀ f (n,, master coordinates): the joint torques of a force ``force`` (N, world)
        at the master's tip, at the configuration ``begin`` read."""
        body, point = self.tip_m
        mujoco.mj_jac(self.model, self.data, self._jac, None, point(), body)
        tau = weighted_rows(self._jac[:, self._dm], force)
        return self.signs * tau if self._mirrored else tau

    def tool_state(self, side: float) -> tuple[np.ndarray, ...]:
        """The tool point of a side (+1 the master's tip, -1 the slave's) at the
        configuration ``begin`` read: ``(p, J, M, R)``, its world position (3,, m), its
        Jacobian (6, n_side: the translational rows, then the rotational), the arm's
        inertia (n_side, n_side), in that arm's coordinates (the master's times its
        signs), so ṗ = J[:3] ẋ and a wrench (F, τ) there is the torques Jᵀ (F, τ), and
        the orientation of the tool's body (3, 3, world) (task space,
        ``controllers.task``); copies."""
        body, point = self.tip_m if side > 0 else self.tip_s
        dofs = self._dm if side > 0 else self._ds
        p = point()
        jac6 = self._jac6
        mujoco.mj_jac(self.model, self.data, jac6[:3], jac6[3:], p, body)
        J = jac6[:, dofs]
        M = self._M[self._Mm] if side > 0 else self._M[self._Ms]
        if side > 0 and self._mirrored:
            J, M = J * self.signs, self._ss * M
        R = self.data.xmat[body].reshape(3, 3)
        return p.copy(), J.copy(), M.copy(), R.copy()

    def hand_force(self, K_h: float, B_h: float, p0: np.ndarray, x_d: float,
                   push: np.ndarray) -> np.ndarray:
        """The operator as an impedance along ``push`` (unit) at the master's tip (N,
        world): (K_h (x_d - (p - p0)·push) - B_h ṗ·push) push, p the tip and ṗ = J q̇ its
        velocity at the configuration ``begin`` read (K_h N/m, B_h N·s/m, ``x_d`` m from
        the start ``p0``); held over the tick (explicit)."""
        body, point = self.tip_m
        mujoco.mj_jac(self.model, self.data, self._jac, None, point(), body)
        vel = dot(matvec(self._jac[:, self._dm], self.data.qvel[self._dm]), push)
        return (K_h * (x_d - dot(point() - p0, push)) - B_h * vel) * push

    def finish(self, c_m: np.ndarray, c_s: np.ndarray, f_h: np.ndarray | None,
               v_m: np.ndarray, v_s: np.ndarray, c_h: float = 0.0) -> tuple[np.ndarray, ...]:
        """Hold the motors' ctrl ``c_m``, ``c_s`` (master coordinates for the master) and
        the operator over the tick's sub-steps: its joint torques ``f_h`` (n,, applied as
        given; None: none), and with ``hand_w`` the hand actuator's ctrl ``c_h``.
        Return ``(u_m, u_s, f_e, f_wall, f_h)``: the torques the motors applied (their
        means, each step's bias damping at its new velocity), the wall's contact torque
        on the slave (Jᵀ f, positive opposing +q as in eq. (2)), the force (N, world) the
        slave pushes the wall with, and the operator's joint torques: with ``hand_w`` the
        hand's applied (its bias damping at the new velocity, as the motors'), else
        ``f_h`` as given; ``v_m``, ``v_s``: the velocities ``begin`` read
        (``finish_stacked``'s, split)."""
        u, _, f_e, f_wall, f_h = self.finish_stacked(np.concatenate((c_m, c_s)), f_h,
                                                     np.concatenate((v_m, v_s)), c_h)
        return u[:self.n_m], u[self.n_m:], f_e, f_wall, f_h

    # -- the tick on both arms stacked ([master; slave], 2n): one home, both loops' -----

    def begin_stacked(self) -> tuple:
        """``begin`` with both arms in one vector each: ``(x, v, wall_x, M_m, M_s, h)``,
        x = [x_m; x_s] (2n,) and so v and h, each a fresh array (M_m, M_s views of the
        inertia ``begin`` rewrites at the next tick)."""
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        M = self._M
        mujoco.mj_fullM(m, d, M)
        q2, d2 = self._q2, self._d2
        if self._mirrored:
            S2 = self._S2
            return (S2 * d.qpos[q2], S2 * d.qvel[d2], float(d.qpos[self.wall_q]),
                    self._ss * M[self._Mm], M[self._Ms], S2 * d.qfrc_bias[d2])
        return (d.qpos[q2], d.qvel[d2], float(d.qpos[self.wall_q]), M[self._Mm],
                M[self._Ms], d.qfrc_bias[d2])

    def finish_stacked(self, c: np.ndarray, f_h: np.ndarray | None, v: np.ndarray,
                       c_h: float = 0.0) -> tuple:
        """``finish`` on stacked vectors: ctrl ``c`` = [c_m; c_s] and the operator (its
        torques ``f_h`` (n,, None: none), and the hand's ctrl ``c_h`` with ``hand_w``)
        held over the tick's sub-steps, ``v`` the velocities ``begin_stacked`` read; returns ``(u,
        v_new, f_e, f_wall, f_h)``, u (the means over the steps) and v_new stacked, f_h
        the operator's joint torques applied (the hand's: w times the mean of its
        actuator's force, each step's bias damping at its new velocity, as ``Plant``'s)."""
        m, d = self.model, self.data
        mirrored, S2, act2, d2, b2 = self._mirrored, self._S2, self._act2, self._d2, self._b2_2
        d.ctrl[act2] = S2 * c if mirrored else c
        hand = self.joint_hand
        if hand:
            n, w, ah, b2_h = self.n_m, self.hand_w, self.act_h, self.b2_h
            d.ctrl[ah] = c_h
            w_v = dot(w, v[:n])
        if f_h is not None:
            d.qfrc_applied[self._dm] = self.signs * f_h if mirrored else f_h
        sub = self.params.substeps
        for j in range(sub):  # sums from the first step's values
            if j == 0:
                mujoco.mj_step2(m, d)
            else:
                mujoco.mj_step(m, d)
            v1 = S2 * d.qvel[d2] if mirrored else d.qvel[d2]
            force = S2 * d.actuator_force[act2] if mirrored else d.actuator_force[act2]
            u_j = force + b2 * (v1 - v)
            f_e_j, f_wall_j = self._wall_contact()
            if hand:  # the hand's force along w, its damping at the new velocity (Plant's)
                w_v1 = dot(w, v1[:n])
                f_j = float(d.actuator_force[ah]) + b2_h * (w_v1 - w_v)
                w_v = w_v1
            if j == 0:
                u, f_e, f_wall = u_j, f_e_j, f_wall_j
                if hand:
                    f_sum = f_j
            else:
                u, f_e, f_wall = u + u_j, f_e + f_e_j, f_wall + f_wall_j
                if hand:
                    f_sum = f_sum + f_j
            v = v1
        if sub > 1:
            u, f_e, f_wall = u / sub, f_e / sub, f_wall / sub
            if hand:
                f_sum = f_sum / sub
        return u, v1, f_e, f_wall, (w * f_sum if hand else f_h)

    def velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' velocities now (after ``finish``: the step's end), master's in its
        coordinates."""
        v = self._S2 * self.data.qvel[self._d2] if self._mirrored else self.data.qvel[self._d2]
        return v[:self.n_m], v[self.n_m:]

    def _wall_contact(self) -> tuple[np.ndarray, np.ndarray]:
        """The plate's contacts over the step just taken: the wall's torque on the slave,
        f_e (n,, positive opposing +q: -Jᵀ f, the contact rows of ``qfrc_constraint``),
        and the total force the slave exerts on the plate (N, world; each contact's
        force in its frame, the elliptic cone's rows ``mj_contactForce`` reads)."""
        d = self.data
        if not d.ncon:
            return self._zero_n, self._zero3
        if not self._dense:  # a sparse constraint Jacobian: each contact's Jᵀ f
            m = self.model
            tau = contact_torque(m, d, self.wall_geom, list(self.dofs_s))
            return -tau, self._plate_force()
        con = d.contact
        geom = con.geom
        hit = np.flatnonzero((geom[:, 0] == self.wall_geom) | (geom[:, 1] == self.wall_geom))
        if not hit.size:
            return self._zero_n, self._zero3
        adr, dim = con.efc_address[hit], con.dim[hit]
        active = adr >= 0  # excluded or beyond the margin: no constraint rows
        if not active.all():
            hit, adr, dim = hit[active], adr[active], dim[active]
            if not hit.size:
                return self._zero_n, self._zero3
        k = int(dim[0])
        if not (dim == k).all():  # mixed dimensions (another geom's condim): one by one
            tau = contact_torque(self.model, d, self.wall_geom, list(self.dofs_s))
            return -tau, self._plate_force()
        rows = (adr[:, None] + np.arange(k)).ravel()
        J = d.efc_J.reshape(d.nefc, self.model.nv)
        fc = d.efc_force[rows]
        tau = weighted_rows(J[rows][:, self._ds], fc)
        # each contact's force in the world, on geom2; the plate's share signed
        kk = min(k, 3)
        frames = con.frame[hit].reshape(-1, 3, 3)[:, :kk]
        sign = np.where(geom[hit, 1] == self.wall_geom, 1.0, -1.0)
        weights = (fc.reshape(-1, k)[:, :kk] * sign[:, None]).ravel()
        f = weighted_rows(frames.reshape(-1, 3), weights)
        return -tau, f

    def _plate_force(self) -> np.ndarray:
        """The total force on the plate from its contacts (N, world), ``mj_contactForce``."""
        m, d = self.model, self.data
        f, wrench = np.zeros(3), np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            if self.wall_geom not in (con.geom1, con.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            f_world = con.frame.reshape(3, 3).T @ wrench[:3]  # geom1's force on geom2
            f += f_world if con.geom2 == self.wall_geom else -f_world
        return f

    def tips(self, out_m: np.ndarray | None = None, out_s: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """World positions of the master's and slave's tips (the last ``begin``'s pose),
        copied (into ``out_m``, ``out_s`` when given)."""
        if out_m is None or out_s is None:
            return self.tip_m[1]().copy(), self.tip_s[1]().copy()
        out_m[:] = self.tip_m[1]()
        out_s[:] = self.tip_s[1]()
        return out_m, out_s

    def _tip(self, name: str):
        """``(body id, the tip's world position now)`` of a site, or else a body's origin."""
        m, d = self.model, self.data
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        if site >= 0:
            return int(m.site_bodyid[site]), lambda: d.site_xpos[site]
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        return body, lambda: d.xpos[body]

    # -- the linearisation's numbers (``jointed_analysis``) ------------------------

    def set_pose(self, x_m: np.ndarray, x_s: np.ndarray, wall_x: float,
                 torques: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """Put the arms at rest at ``x_m`` (master coordinates), ``x_s`` and the plate at
        ``wall_x`` (m), and run ``mj_forward`` (for playback and the linearisation);
        ``torques``: ``(τ_m, τ_s, f_h)``, what the motors apply at rest (the law's torque
        plus the compensation, master coordinates for the master) and the operator's joint
        torques, so the contact's forces are the run's (else no motor torque)."""
        d = self.data
        d.qpos[self.q_m] = self.signs * x_m
        d.qpos[self.q_s] = x_s
        d.qpos[self.wall_q] = wall_x
        d.qvel[:] = 0.0
        if torques is not None:  # at rest a motor applies ctrl - K q (its bias)
            tau_m, tau_s, f_h = (np.asarray(t, dtype=float) for t in torques)
            bias = self.model.actuator_biasprm
            d.ctrl[self.act_m] = self.signs * tau_m - bias[self.act_m, 1] * d.qpos[self.q_m]
            d.ctrl[self.act_s] = tau_s - bias[self.act_s, 1] * d.qpos[self.q_s]
            d.qfrc_applied[self._dm] = self.signs * f_h
        if self.joint_hand:  # the hand's torque is f_h's (or none): its actuator's force 0
            b = self.model.actuator_biasprm[self.act_h]
            d.ctrl[self.act_h] = -(b[0] + b[1] * dot(self.hand_w, np.asarray(x_m, float)))
        mujoco.mj_forward(self.model, d)

    def operating_point(self, x_m: np.ndarray, x_s: np.ndarray, wall_x: float,
                        f_tip_h: np.ndarray, f_tip_e: np.ndarray | None,
                        torques: tuple | None = None) -> OperatingPoint:
        """Each arm's inertia, the contact's normal Jacobian and the geometric stiffness
        of the forces held (the operator's ``f_tip_h`` at the master's tip, the slave's
        ``f_tip_e`` on the wall, None: no contact) with the arms at rest at ``x_m``,
        ``x_s`` (master coordinates for the master) and the plate at ``wall_x``.

        The contact is the plate's contacts' force-weighted mean point; a held force's
        joint torque Jᵀ(q) f is differentiated by central differences (``_DQ``) with
        its point fixed in its link.  ``torques``: the motors' and the operator's at that
        tick (``set_pose``), for the contact's forces point by point (its friction)."""
        m, d = self.model, self.data
        s = self.signs
        self.set_pose(x_m, x_s, wall_x, torques)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        M_m = s[:, None] * M[self._ix_m] * s[None, :]
        body_m, point_m = self.tip_m
        local_m = d.xmat[body_m].reshape(3, 3).T @ (point_m() - d.xpos[body_m])
        K_gm = self._geometric_stiffness(body_m, local_m, np.asarray(f_tip_h), self.q_m,
                                         self.dofs_m, s)
        J_n = K_gs = None
        slip = 0.0
        contact = self.contact_point() if f_tip_e is not None else None
        if contact is not None:
            point, body = contact
            local = d.xmat[body].reshape(3, 3).T @ (point - d.xpos[body])
            J_n = self.wall_normal @ self._point_jacobian(body, local, self.dofs_s)
            points = self._contact_points()
            slip = self._contact_slip(points)
            if len(points) == 1:  # the wall's force on the slave is F = -f_tip_e
                points = [(*points[0][:3], -np.asarray(f_tip_e, dtype=float))]
            K_gs = self._contact_stiffness(points)
        rows = self.contact_rows() if contact is not None else None
        return OperatingPoint(M_m=M_m, M_s=M[self._ix_s].copy(), J_n=J_n, K_gm=K_gm,
                              K_gs=K_gs, contact_spread=self._contact_spread(),
                              slip=slip, rows=rows)

    def contact_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """The plate's loaded contacts as MuJoCo's constraint rows at the pose now
        (after ``mj_forward``): ``(J, R, K, B)``, J (r, n + 1) each row's Jacobian over
        the slave's joints and the plate's slide (last), R its regulariser
        (``efc_R``), K, B the reference acceleration's gains (a_ref = -B J v - K J q
        about the pose: ``efc_KBIP``'s stiffness times impedance, and damping).  A
        contact without normal force is left out (it holds nothing); None: none left.
        While every point sticks, f = (J M⁻¹ Jᵀ + R)⁻¹ (a_ref - J a_0) is MuJoCo's
        ``efc_force`` (tested)."""
        m, d = self.model, self.data
        rows = []
        for i in range(d.ncon):
            con = d.contact[i]
            if (self.wall_geom not in (con.geom1, con.geom2) or con.efc_address < 0
                    or d.efc_force[con.efc_address] <= 0.0):
                continue
            rows += range(con.efc_address, con.efc_address + con.dim)
        if not rows:
            return None
        rows = np.asarray(rows)
        J = np.zeros((d.nefc, m.nv))
        if self._dense:
            J[:] = d.efc_J.reshape(d.nefc, m.nv)
        else:
            mujoco.mju_sparse2dense(J, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr,
                                    d.efc_J_colind)
        plate = int(m.jnt_dofadr[self._wall_joint])
        J = J[rows][:, [*self.dofs_s, plate]]
        kbip = d.efc_KBIP[rows]
        return J, d.efc_R[rows].copy(), kbip[:, 0] * kbip[:, 2], kbip[:, 1].copy()

    def _contact_points(self) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
        """The plate's loaded contacts at the pose now, each ``(body, local point, frame,
        force)``: the slave's body, the point in it, the contact frame's rows (normal
        first) and the force (N, world) the plate exerts on the slave there
        (``mj_contactForce``).  A contact within the margin that carries no normal force
        (below 1e-6 of the largest) holds nothing and is left out."""
        m, d = self.model, self.data
        out = []
        wrench = np.zeros(6)
        for i in self._loaded_contacts():
            con = d.contact[i]
            mujoco.mj_contactForce(m, d, i, wrench)
            frame = con.frame.reshape(3, 3)
            on_geom2 = frame.T @ wrench[:3]  # geom1's force on geom2, world
            on_slave = on_geom2 if con.geom1 == self.wall_geom else -on_geom2
            other = con.geom1 if con.geom2 == self.wall_geom else con.geom2
            body = int(m.geom_bodyid[other])
            local = d.xmat[body].reshape(3, 3).T @ (con.pos - d.xpos[body])
            out.append((body, local, frame.copy(), on_slave))
        return out

    def _plate_contacts(self) -> list[tuple[int, float]]:
        """The plate's contacts at the pose now, each ``(index, |f_n|)``: its index in
        ``data.contact`` and its normal force (``mj_contactForce``), in MuJoCo's order."""
        m, d = self.model, self.data
        out = []
        wrench = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            if self.wall_geom not in (con.geom1, con.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, wrench)
            out.append((i, abs(wrench[0])))
        return out

    def _loaded_contacts(self) -> list[int]:
        """The indices of the plate's contacts at the pose now that carry a normal force
        (above 1e-6 of the largest), in MuJoCo's order."""
        found = self._plate_contacts()
        top = max((f_n for _, f_n in found), default=0.0)
        return [i for i, f_n in found if f_n > 1e-6 * top]

    def _contact_stiffness(self, points: list) -> np.ndarray:
        """K_gs = -∂(Σ J_c(q)ᵀ f)/∂q (n, n) of the contact's ``points``' forces f (N,
        world, ``_contact_points``'), held while the slave moves, each at the point where
        MuJoCo's collision puts that contact at the moved pose: a rolling contact's point
        moves over its surface (a capsule's end on the plate: its force holds through the
        end's centre, and held at a point fixed in the link it would add a turning
        stiffness r f the contact does not have: 5 % of planar2_planar3's wrist response
        to a turn, 0.02 % so).  Central differences (``_DQ``); a contact MuJoCo does not
        find again at a moved pose (its pairs' count changes) is held at its point fixed
        in the link instead."""
        m, d = self.model, self.data
        n = self.n
        pairs = [(d.contact[i].geom1, d.contact[i].geom2) for i in self._loaded_contacts()]

        def torque() -> np.ndarray:
            mujoco.mj_forward(m, d)
            found = [(d.contact[i].geom1, d.contact[i].geom2) for i in range(d.ncon)]
            moved = [i for i in range(d.ncon) if found[i] in pairs]
            same = [found[i] for i in moved] == pairs
            tau = np.zeros(n)
            for k, (body, local, _, f) in enumerate(points):
                point = (d.contact[moved[k]].pos if same
                         else d.xpos[body] + d.xmat[body].reshape(3, 3) @ local)
                at = d.xmat[body].reshape(3, 3).T @ (point - d.xpos[body])
                tau += self._point_jacobian(body, at, self.dofs_s).T @ f
            return tau

        return self._stiffness(self.q_s, np.ones(n), torque)

    def _stiffness(self, qadr: np.ndarray, signs: np.ndarray,
                   torque: Callable[[], np.ndarray]) -> np.ndarray:
        """-∂τ/∂q̃ (n, n) by central differences (``_DQ``) of ``torque()``, the torque at
        the pose in ``data`` (which it brings up to date itself), in the arm's coordinates
        q̃ = signs q at the addresses ``qadr``; ``data`` is put back where it was."""
        m, d = self.model, self.data
        n = len(qadr)
        K = np.zeros((n, n))
        q0 = d.qpos.copy()
        for j in range(n):
            cols = []
            for h in (+_DQ, -_DQ):
                d.qpos[:] = q0
                d.qpos[qadr[j]] += signs[j] * h
                cols.append(torque())
            K[:, j] = -(cols[0] - cols[1]) / (2 * _DQ)
        d.qpos[:] = q0
        mujoco.mj_forward(m, d)
        return K

    def _contact_slip(self, points: list) -> float:
        """``OperatingPoint.slip`` of the contact's ``points``: the largest |f_t| / (μ f_n)."""
        mu = self.params.wall_friction
        if mu <= 0:
            return 0.0
        slip = 0.0
        for _, _, frame, force in points:
            f_n = abs(float(frame[0] @ force))
            f_t = float(np.linalg.norm(frame[1:] @ force))
            slip = max(slip, f_t / (mu * f_n) if f_n > 0 else np.inf)
        return slip

    def _contact_spread(self) -> float:
        """How far the plate's loaded contact points (``_contact_points``) lie from their
        mean (m), at the pose now."""
        d = self.data
        points = [d.xpos[b] + d.xmat[b].reshape(3, 3) @ lp
                  for b, lp, _, _ in self._contact_points()]
        if len(points) < 2:
            return 0.0
        p = np.asarray(points)
        return float(np.linalg.norm(p - p.mean(axis=0), axis=1).max())

    #: What ``body_places`` calls each body: in the master's or the slave's arm, in the
    #: plate (its mount, fixed to the world, and the plate sliding on it), or fixed (any
    #: other body: a stand both arms are mounted on, a table).
    PLACES: tuple[str, ...] = ("master", "slave", "wall_mount", "fixed")

    def body_places(self) -> tuple[str, ...]:
        """Each body's place (``PLACES``; ``""`` for the world), the one answer to "whose
        body is it" that the video and the recording draw by: ``"master"`` (``"slave"``)
        for the subtree of the highest body whose subtree holds the master's (slave's)
        joints and none of the other's, its base included; ``"wall_mount"`` for the
        plate's two bodies (``wall_mount``, ``wall``); ``"fixed"`` for every other.  An
        arm's bodies its joints move are those of its place not welded to the world
        (``model.body_weldid`` not 0)."""
        m = self.model
        holds = np.zeros((m.nbody, 2), dtype=bool)  # body b's subtree holds a side's joint
        for side, dofs in enumerate((self.dofs_m, self.dofs_s)):
            for b in m.dof_bodyid[np.asarray(dofs, dtype=int)]:
                while not holds[b, side]:
                    holds[b, side] = True
                    b = m.body_parentid[b]
        places = [""]
        for b in range(1, m.nbody):
            place = "wall_mount" if m.body(b).name in ("wall_mount", "wall") else "fixed"
            a = b
            while a and place == "fixed":  # the nearest ancestor holding one side's only
                if holds[a, 0] != holds[a, 1]:
                    place = "master" if holds[a, 0] else "slave"
                a = m.body_parentid[a]
            places.append(place)
        return tuple(places)

    def moving_bodies(self, side: str) -> tuple[int, ...]:
        """The bodies of ``side``'s arm (``"master"``, ``"slave"``: ``body_places``) that
        its joints move (not welded to the world): what a ghost of the arm draws."""
        m = self.model
        return tuple(b for b, place in enumerate(self.body_places())
                     if place == side and m.body_weldid[b] != 0)

    def contact_point(self) -> tuple[np.ndarray, int] | None:
        """The force-weighted mean of the plate's contact points (world, m) and the slave's
        body there, at the pose last put in ``data`` (None: no contact)."""
        m, d = self.model, self.data
        points, weights, body = [], [], -1
        for i, f_n in self._plate_contacts():
            con = d.contact[i]
            other = con.geom1 if con.geom2 == self.wall_geom else con.geom2
            points.append(con.pos.copy())
            weights.append(f_n + 1e-300)
            body = int(m.geom_bodyid[other])
        if not points:
            return None
        w = np.asarray(weights)
        return (np.asarray(points) * w[:, None]).sum(axis=0) / w.sum(), body

    def _point_jacobian(self, body: int, local: np.ndarray, dofs: np.ndarray) -> np.ndarray:
        """The translational Jacobian (3, n) of the point fixed at ``local`` in ``body``."""
        m, d = self.model, self.data
        jac = np.zeros((3, m.nv))
        point = d.xpos[body] + d.xmat[body].reshape(3, 3) @ local
        mujoco.mj_jac(m, d, jac, None, point, body)
        return jac[:, dofs]

    def _geometric_stiffness(self, body: int, local: np.ndarray, force: np.ndarray,
                             qadr: np.ndarray, dofs: np.ndarray, signs: np.ndarray
                             ) -> np.ndarray:
        """-∂(Jᵀ f)/∂q̃ in the arm's coordinates q̃ = signs q: the force held, the point
        fixed in its link."""
        m, d = self.model, self.data

        def torque() -> np.ndarray:
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            return signs * (self._point_jacobian(body, local, dofs).T @ force)

        return self._stiffness(qadr, signs, torque)

    @staticmethod
    def capture_warnings():
        """As ``Plant.capture_warnings``."""
        from mj_teleop.plant.engine import Plant

        return Plant.capture_warnings()
