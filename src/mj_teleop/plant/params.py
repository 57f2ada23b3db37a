"""The plant's numbers: eqs. (1)-(2) and Table 1's arms, the wall, the step (pure).

What ``Plant`` is built from.  ``mj_teleop.scene.blocks.plant_params(scene)``
makes one from a scene; a test or a real rig's model makes one directly.
Pure standard library: importing it imports no MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ARM_MODELS", "MIN_DIRECTION_LENGTH", "MIN_FRICTION", "MJCF_WALL_HALF_SIZE",
           "ArmModel", "ArmsParams", "PlantParams", "WallParams"]

#: The least length of a direction (``wall_normal``, ``push``; no unit: it is divided by
#: its length).  Below about 1.5e-154 the square of the length underflows to 0, the
#: division gives inf and nan, and MuJoCo, given the wall's NaN pose, crashed
#: (SIGSEGV in ``mj_forward``; MuJoCo 3 and 4 compile a NaN position or quaternion
#: without a word).  1e-9 is far above that and far below any direction one writes.
MIN_DIRECTION_LENGTH = 1e-9
#: The least non-zero Coulomb friction MuJoCo keeps (its ``mjMINMU``): a contact's friction
#: below it is raised to it, silently (tests/test_bad_input_values.py checks the value).
MIN_FRICTION = 1e-5


@dataclass(frozen=True)
class WallParams:
    """The compliant wall the slave's tip meets: first contact at the slave angle
    ``angle`` (rad), a plate of ``mass`` (kg) on a spring ``stiffness`` (N/m) and a damper
    ``damping`` (N·s/m) at the contact point; ``enabled = False``: no wall."""

    enabled: bool = True
    angle: float = 0.3
    stiffness: float = 100.0
    damping: float = 1.0
    mass: float = 0.01


@dataclass(frozen=True)
class PlantParams:
    """The two arms of eqs. (1)-(2) (inertia m in kg·m², damping c in N·m·s/rad, link
    length in m), the wall, the physics step ``dt`` (s) and ``substeps`` physics steps per
    control tick (the command held over them).

    ``K_m``, ``B_m``, ``K_s``, ``B_s``: the motors' impedance (N·m/rad, N·m·s/rad) until
    the first command sets it.  ``hand``: the human hand's impedance (K_h, B_h) when the
    operator is an impedance, None for a torque source.
    """

    m_m: float
    c_m: float
    m_s: float
    c_s: float
    link_length: float
    wall: WallParams
    dt: float
    substeps: int = 1
    K_m: float = 0.0
    B_m: float = 0.0
    K_s: float = 0.0
    B_s: float = 0.0
    hand: tuple[float, float] | None = None


@dataclass(frozen=True)
class ArmModel:
    """What the testbed knows of a pair of arms with many joints (issue 19: shipped, or a
    user's MJCF), as plain numbers: which joints of master and slave pair one to one, and
    where things are.

    ``master_joints``/``slave_joints``: joint names, paired in order.  ``master_signs``:
    the master's joint coordinate is ``sign * q`` of its joint (OpenArm's leader is the
    left arm, the mirror image of the right: the same coordinates mirror the pose).
    ``master_tip``/``slave_tip``: the tool point, a site or else a body's origin (the
    operator pushes there; the tips are logged); ``slave_body``: a body of the slave arm
    (its whole tree, from below the world, is what touches the wall).  ``q0``: the start
    of both arms, in the
    slave's coordinates.  ``wall_position``: the centre of the wall plate's face at
    rest (m, world); ``wall_normal``: its normal, pointing away from the slave;
    ``wall_half_size``: the plate's half width and height (m); ``push``: the direction of
    the operator's force at the master's tip (world).
    """

    name: str
    master_joints: tuple[str, ...]
    slave_joints: tuple[str, ...]
    master_signs: tuple[float, ...]
    master_tip: str
    slave_tip: str
    slave_body: str
    q0: tuple[float, ...]
    wall_position: tuple[float, float, float]
    wall_normal: tuple[float, float, float]
    wall_half_size: float
    push: tuple[float, float, float]
    extra: str = ""
    #: A user's pair (``arms.model = "mjcf"``, ``plant.arms.mjcf_arms``): its MJCF files,
    #: one holding both arms or ``(master's, slave's)`` attached under the prefixes
    #: ``master/`` and ``slave/`` with the bases at ``offsets`` (m, world); ``assets``:
    #: each file's other files it reads (includes, meshes, textures, height fields,
    #: skins); ``sha256``: of all of them, so an edited file is another model;
    #: ``slave_root``: the body whose subtree is the slave arm (empty: the tree below the
    #: world holding ``slave_body``).
    files: tuple[str, ...] = ()
    offsets: tuple[tuple[float, float, float], ...] = ()
    assets: tuple[tuple[str, ...], ...] = ()
    sha256: str = ""
    slave_root: str = ""
    #: The master's start in its coordinates when the arms couple in task space (their
    #: joint counts may differ); empty: ``q0``, the joints paired one to one.
    master_q0: tuple[float, ...] = ()

    @property
    def n(self) -> int:
        """The number of paired joints (the slave's joints; in task space, where the
        counts may differ, see ``n_m``)."""
        return len(self.slave_joints)

    @property
    def n_m(self) -> int:
        """The master's joints: ``n`` but for a pair coupled in task space
        (``arms.coupling = "task"``), whose arms may have different counts."""
        return len(self.master_joints)


def _openarm_joints(side: str) -> tuple[str, ...]:
    return tuple(f"openarm_{side}_joint{i}" for i in range(1, 8))


#: The wall plate's half width and height (m) for a user's pair (``arms.model = "mjcf"``)
#: unless ``arms.wall_half_size`` gives one.
MJCF_WALL_HALF_SIZE = 0.3

#: The shipped pairs: ``models/planar2.xml`` and the OpenArm of ``openarm-mujoco``.
ARM_MODELS: dict[str, ArmModel] = {
    "planar2": ArmModel(
        name="planar2",
        master_joints=("master_shoulder", "master_elbow"),
        slave_joints=("slave_shoulder", "slave_elbow"),
        master_signs=(1.0, 1.0), master_tip="master_tip", slave_tip="slave_tip",
        slave_body="slave_link2",
        q0=(0.6, 0.6), wall_position=(0.46, 0.0, 0.1), wall_normal=(1.0, 0.0, 0.0),
        wall_half_size=0.3, push=(1.0, 0.0, 0.0)),
    "openarm": ArmModel(
        name="openarm",
        master_joints=_openarm_joints("left"), slave_joints=_openarm_joints("right"),
        # The mirror of the right arm's coordinates (checked: every link's position
        # mirrors across y = 0 at the same coordinates, tests/test_arm_loop.py).
        master_signs=(-1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0),
        # the tool points between the fingertips (plant.arms.OPENARM_TCP)
        master_tip="openarm_left_tcp", slave_tip="openarm_right_tcp",
        slave_body="openarm_right_ee_base_link",
        q0=(0.3, 0.4, 0.0, 1.0, 0.0, 0.3, 0.0),
        # the plate's face 2 cm under the follower's tool point at q0
        wall_position=(0.3998, -0.3377, -0.3525), wall_normal=(0.0, 0.0, -1.0),
        wall_half_size=0.15, push=(0.0, 0.0, -1.0), extra="openarm"),
    # issue 32: the stylus of models/stylus.xml (three joints) leads OpenArm's follower
    # (seven) in task space (arms.coupling = "task"); the follower and its table are
    # openarm's
    "stylus_openarm": ArmModel(
        name="stylus_openarm",
        master_joints=tuple(f"leader/stylus_{j}" for j in ("yaw", "shoulder", "elbow")),
        slave_joints=_openarm_joints("right"),
        master_signs=(1.0, 1.0, 1.0), master_tip="leader/stylus_tip",
        slave_tip="openarm_right_tcp", slave_body="openarm_right_ee_base_link",
        q0=(0.3, 0.4, 0.0, 1.0, 0.0, 0.3, 0.0), master_q0=(0.0, 0.8, -1.8),
        wall_position=(0.3998, -0.3377, -0.3525), wall_normal=(0.0, 0.0, -1.0),
        wall_half_size=0.15, push=(0.0, 0.0, -1.0), extra="openarm"),
}


@dataclass(frozen=True)
class ArmsParams:
    """A pair of arms with many joints (``ARM_MODELS[model]``, or for ``model = "mjcf"``
    a user's pair resolved into ``mjcf``) and what they meet.

    ``gravity``: on (the arms in a vertical plane for planar2) or off; ``compensate``:
    each motor adds MuJoCo's bias torque (gravity, Coriolis, centrifugal; ``qfrc_bias``
    at the tick's start) to the law's torque, so each joint sees eqs. (1)-(2) (``False``:
    the law alone); ``computed_torque``: the motors also undo the full inertia
    (``controllers.computed_torque``; needs ``compensate``). ``q0``: the start (the
    model's when empty). The wall: a plate on a spring along ``wall_normal`` at
    ``wall_position`` (the model's when empty), with ``wall``'s stiffness (N/m), damping
    (N·s/m) and mass, touched by any link of the slave, with Coulomb ``wall_friction``
    (0: frictionless). ``push``: the unit direction of the operator's force at the
    master's tip. ``K_m`` ... ``B_s``: each joint's first impedance in the motors' bias.

    ``push_joints``: the operator in joint space instead (one number a paired master
    joint, master coordinates; empty: at the tip along ``push``): the human's hand is an
    actuator on the fixed tendon w·x of the master's joints, w = push_joints over its
    length, as the single-link ``Plant``'s hand is on its joint: the profile its ctrl
    (a torque along w, N·m), and with ``hand = (K_h, B_h)`` (N·m/rad, N·m·s/rad) the
    impedance K_h (x_d - w·(x - x(0))) - B_h w·ẋ in its affine bias, integrated
    implicitly by MuJoCo (``ArmPlant.set_hand``).
    """

    model: str
    gravity: bool
    compensate: bool
    q0: tuple[float, ...]
    wall: WallParams
    wall_position: tuple[float, float, float]
    wall_normal: tuple[float, float, float]
    wall_friction: float
    push: tuple[float, float, float]
    dt: float
    substeps: int = 1
    K_m: tuple[float, ...] = ()
    B_m: tuple[float, ...] = ()
    K_s: tuple[float, ...] = ()
    B_s: tuple[float, ...] = ()
    mjcf: ArmModel | None = None
    computed_torque: bool = False
    push_joints: tuple[float, ...] = ()
    hand: tuple[float, float] | None = None
    #: ``arms.coupling = "task"``: the master's start (its coordinates; empty: the
    #: model's), its joint count the master's own.
    master_q0: tuple[float, ...] = ()

    @property
    def arms(self) -> ArmModel:
        """The pair: a user's (``mjcf``), or the shipped model's table entry."""
        return self.mjcf if self.mjcf is not None else ARM_MODELS[self.model]
