"""Arms with many joints from MJCF (issue 19): the shipped two-link planar pair, the
OpenArm leader and follower, and what the observers are checked against.

``planar2_spec()`` is ``models/planar2.xml`` (its comment states every mass, inertia
and damping).  ``openarm_spec()`` is the OpenArm bimanual model from the
``openarm-mujoco`` package (Apache-2.0; ``pip install 'mj-teleop[openarm]'``): the
left arm is the leader, the right the follower; its position actuators become
torque motors (``torque_motors``), and its joints' dry friction (``frictionloss``,
0.04-0.2 N·m) is removed unless asked for, because eqs. (1)-(2) model a viscous arm:
kept, it is a constraint torque like the contact's, and an observer estimates it as
part of f_e.  ``add_table`` puts a box in the follower's workspace.

``contact_torque``: the joint torques that the contacts with one geom (the wall,
the table) exert on an arm, Jᵀ f summed over those contacts, from
``mj_contactForce`` at each contact's point: MuJoCo's ``qfrc_constraint`` also
holds the joint limits' and the gripper's own contacts, which are not the
environment's.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mj_teleop._resources import models_dir
from mj_teleop.errors import DependencyNotInstalled

__all__ = ["OPENARM_EXTRA", "add_table", "arm_dofs", "contact_torque", "openarm_package",
           "openarm_spec", "planar2_spec", "torque_motors"]

#: What installs the OpenArm model.
OPENARM_EXTRA = "pip install 'mj-teleop[openarm]'"


def planar2_spec() -> mujoco.MjSpec:
    """The two-link planar pair of ``models/planar2.xml``, as a spec to edit or compile."""
    return mujoco.MjSpec.from_file(str(models_dir() / "planar2.xml"))


def torque_motors(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Every actuator of ``spec`` made a torque motor: ctrl is the joint torque (gain 1,
    no bias, no control or force limit).  Returns ``spec``, edited in place."""
    for act in spec.actuators:
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[:3] = [1.0, 0.0, 0.0]
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.biasprm[:3] = [0.0, 0.0, 0.0]
        act.ctrllimited = 0
        act.forcelimited = 0
    return spec


def openarm_spec(friction: bool = False) -> mujoco.MjSpec:
    """The OpenArm bimanual model with torque motors (``openarm_`` left: the leader,
    right: the follower); ``friction``: keep its joints' ``frictionloss``.

    Raises:
      DependencyNotInstalled: ``openarm-mujoco`` is missing (the message says how to
        install it).
    """
    v2 = openarm_package()
    spec = torque_motors(mujoco.MjSpec.from_file(str(v2.openarm_bimanual_xml())))
    if not friction:
        for joint in spec.joints:
            joint.frictionloss = 0.0
    return spec


def openarm_package():
    """``openarm_mujoco.v2``, the package holding the OpenArm MJCF and meshes.

    Raises:
      DependencyNotInstalled: it is missing (the message says how to install it).
    """
    try:
        from openarm_mujoco import v2
    except ImportError:
        raise DependencyNotInstalled(
            f"the OpenArm model needs the openarm-mujoco package: {OPENARM_EXTRA}") from None
    return v2


def add_table(spec: mujoco.MjSpec, pos: tuple[float, float, float],
              half_size: tuple[float, float, float], name: str = "table") -> mujoco.MjSpec:
    """A fixed box ``name`` at ``pos`` (m, world) of ``half_size`` (m) that every
    colliding geom of the arms can touch.  Returns ``spec``, edited in place."""
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(pos),
                            size=list(half_size), rgba=[0.55, 0.45, 0.35, 1.0],
                            contype=1, conaffinity=1)
    return spec


def arm_dofs(model: mujoco.MjModel, joints: list[str]) -> list[int]:
    """The dof addresses of the named joints, in that order."""
    return [int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])
            for j in joints]


def contact_torque(model: mujoco.MjModel, data: mujoco.MjData, geom: int,
                   dofs: list[int]) -> np.ndarray:
    """Σ Jᵀ f over the active contacts with ``geom``: the torques (N·m) they exert on
    ``dofs``, f the force on the other geom's body at the contact point (what
    ``mj_contactForce`` reports, turned from the contact frame to the world)."""
    tau = np.zeros(len(dofs))
    wrench = np.zeros(6)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for i in range(data.ncon):
        con = data.contact[i]
        if geom not in (con.geom1, con.geom2):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        frame = con.frame.reshape(3, 3).T
        # geom1's force and torque on geom2 (the torque is the torsional and rolling
        # friction of condim 4 and 6), in the world frame.
        f, t = frame @ wrench[:3], frame @ wrench[3:]
        other, sign = (con.geom1, -1.0) if con.geom2 == geom else (con.geom2, 1.0)
        mujoco.mj_jac(model, data, jacp, jacr, con.pos, int(model.geom_bodyid[other]))
        tau += sign * (jacp[:, dofs].T @ f + jacr[:, dofs].T @ t)
    return tau
