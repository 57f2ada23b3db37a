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

``mjcf_arms`` resolves a user's own pair (``arms.model = "mjcf"``: one MJCF holding
both arms, or the master's and the slave's, attached under the prefixes ``master/``
and ``slave/``) into an ``ArmModel``: the joints named (or every hinge and slide under
a prefix), each checked to be one; the tips; the slave's subtree; every file the
model reads and their SHA-256.  ``mjcf_spec`` builds that pair and ``mjcf_motors``
gives each paired joint a motor of its own.

``contact_torque``: the joint torques that the contacts with one geom (the wall,
the table) exert on an arm, Jᵀ f summed over those contacts, from
``mj_contactForce`` at each contact's point: MuJoCo's ``qfrc_constraint`` also
holds the joint limits' and the gripper's own contacts, which are not the
environment's.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np

from mj_teleop._resources import models_dir
from mj_teleop._text import MAX_MODEL_BYTES, check_regular_file, read_user_file
from mj_teleop.errors import DependencyNotInstalled, SceneError
from mj_teleop.plant.params import ArmModel

__all__ = ["HAND", "MJCF_PREFIXES", "OPENARM_EXTRA", "OPENARM_TCP", "RESERVED", "STYLUS_BASE",
           "STYLUS_PREFIX", "MjcfError",
           "absolute_refs", "absolute_rewrites", "add_table", "arm_dofs", "contact_torque",
           "joint_ranges",
           "mjcf_arms",
           "mjcf_motors", "mjcf_spec", "openarm_package", "openarm_spec", "planar2_spec",
           "shipped_spec", "stylus_openarm_spec", "stylus_spec", "torque_motors"]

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


#: OpenArm's tool point in its hand (``openarm_<side>_ee_base_link``'s frame, m): midway
#: between the closed fingertips' ends (each finger's collision meshes' farthest vertex
#: along the hand's -z: (-0.0099, ±0.0075, -0.170), tests/test_arms.py).
OPENARM_TCP = (-0.0099, 0.0, -0.170)


def openarm_spec(friction: bool = False) -> mujoco.MjSpec:
    """The OpenArm bimanual model with torque motors (``openarm_`` left: the leader,
    right: the follower), and a site ``openarm_<side>_tcp`` at each hand's tool point
    (``OPENARM_TCP``: between the fingertips, where the operator pushes and the hand
    presses); ``friction``: keep its joints' ``frictionloss``.

    Raises:
      DependencyNotInstalled: ``openarm-mujoco`` is missing (the message says how to
        install it).
    """
    v2 = openarm_package()
    spec = torque_motors(mujoco.MjSpec.from_file(str(v2.openarm_bimanual_xml())))
    if not friction:
        for joint in spec.joints:
            joint.frictionloss = 0.0
    for side in ("left", "right"):
        spec.body(f"openarm_{side}_ee_base_link").add_site(name=f"openarm_{side}_tcp",
                                                           pos=list(OPENARM_TCP))
    return spec


#: Where the stylus's base stands beside OpenArm's follower (m, world; ``stylus_openarm``):
#: its tool at its start (0.0, 0.8, -1.8) rad is then at (0.5108, 0.30, -0.4161), in
#: front of the follower's, and its geoms touch nothing (``models/stylus.xml``).
STYLUS_BASE = (0.35, 0.30, -0.45)
#: The prefix of the stylus's names in ``stylus_openarm``.
STYLUS_PREFIX = "leader/"


def stylus_spec() -> mujoco.MjSpec:
    """The desktop haptic stylus of ``models/stylus.xml`` (three actuated joints, the
    gimbal left out), as a spec."""
    return mujoco.MjSpec.from_file(str(models_dir() / "stylus.xml"))


def stylus_openarm_spec(friction: bool = False) -> mujoco.MjSpec:
    """The stylus leading OpenArm's follower (issue 32): ``openarm_spec`` without its left
    arm (the leader of ``openarm``: its bodies, its motors, its gripper's constraint), the
    stylus attached at ``STYLUS_BASE`` under ``STYLUS_PREFIX``.

    Raises:
      DependencyNotInstalled: ``openarm-mujoco`` is missing.
    """
    spec = openarm_spec(friction)
    spec.delete(spec.equality("openarm_left_ee_finger_joint_mimic"))
    for act in list(spec.actuators):
        if act.name.startswith("left_"):
            spec.delete(act)
    spec.delete(spec.body("openarm_left_base_link"))
    frame = spec.worldbody.add_frame(name="leader_attachment", pos=list(STYLUS_BASE))
    stylus = stylus_spec()
    stylus.option = spec.option  # OpenArm's options (the scene sets the step, gravity)
    spec.attach(stylus, prefix=STYLUS_PREFIX, frame=frame)
    return spec


def shipped_spec(name: str) -> mujoco.MjSpec:
    """A shipped pair's spec, as its file or package gives it (``ARM_MODELS[name]``)."""
    if name == "planar2":
        return planar2_spec()
    return stylus_openarm_spec() if name == "stylus_openarm" else openarm_spec()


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


# -- a user's pair from MJCF (arms.model = "mjcf") --------------------------------------

#: The prefixes of the master's and the slave's names when each arm is a file of its own.
MJCF_PREFIXES = ("master/", "slave/")
#: The human's hand of ``arms.push_joints``: the fixed tendon over the master's joints and
#: the actuator on it that ``jointed._model`` adds, as ``models/teleop.xml``'s hand.
HAND = "human_hand"
#: The names ``jointed._model`` gives what it adds (the wall, the hand): a user's model
#: must not hold them.
RESERVED = {"body": ("wall_mount", "wall"), "joint": ("wall_slide",), "geom": ("wall_plate",),
            "tendon": (HAND,), "actuator": (HAND,)}
_OBJ = {"body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT,
        "geom": mujoco.mjtObj.mjOBJ_GEOM, "tendon": mujoco.mjtObj.mjOBJ_TENDON,
        "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR}
_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


class MjcfError(ValueError):
    """A user's pair that cannot be used: ``key`` is the ``[arms]`` key at fault
    (``master_joints``), ``value`` its value, ``accepted`` what is wrong and what would do."""

    def __init__(self, key: str, value: object, accepted: str):
        super().__init__(f"{key} = {value!r}: {accepted}")
        self.key, self.value, self.accepted = key, value, accepted


def mjcf_spec(files: Sequence[str], offsets: Sequence[Sequence[float]] = ()) -> mujoco.MjSpec:
    """A user's pair as one spec: the one file holding both arms, or ``(master's,
    slave's)`` attached to the world under ``MJCF_PREFIXES`` with their bases at
    ``offsets`` (m; default the origin).  With two files the options (``<option>``) are
    the master file's.  Raises ``ValueError`` (MuJoCo's message) for a file it cannot
    parse."""
    if len(files) == 1:
        return mujoco.MjSpec.from_file(str(files[0]))
    spec = mujoco.MjSpec()
    for i, (prefix, path) in enumerate(zip(MJCF_PREFIXES, files, strict=True)):
        child = mujoco.MjSpec.from_file(str(path))
        if i == 0:
            spec.option = child.option  # the master's options; the slave's then agree
        else:
            child.option = spec.option
        frame = spec.worldbody.add_frame(name=f"{prefix[:-1]}_attachment",
                                         pos=list(offsets[i]) if offsets else [0.0, 0.0, 0.0])
        spec.attach(child, prefix=prefix, frame=frame)
    return spec


def mjcf_motors(spec: mujoco.MjSpec, joints: Sequence[str]) -> mujoco.MjSpec:
    """Each of ``joints`` gets one actuator of its own, the last of ``spec``'s, in order
    (``jointed._model`` makes them the impedance motors): the file's actuators on the
    joint are removed, the first one's name kept (else ``<joint>_motor``).  Returns
    ``spec``, edited in place."""
    on_joint = (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT)
    names: dict[str, str] = {}
    for act in list(spec.actuators):
        if act.trntype in on_joint and act.target in joints:
            names.setdefault(act.target, act.name)
            spec.delete(act)
    taken = {a.name for a in spec.actuators}
    for j in joints:
        name = names.get(j) or f"{j}_motor"
        while name in taken:
            name += "_"
        taken.add(name)
        spec.add_actuator(name=name, target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          dyntype=mujoco.mjtDyn.mjDYN_NONE)
    return spec


def mjcf_arms(files: Sequence[tuple[str, str]], offsets: Sequence[Sequence[float]],
              master_joints: str | Sequence[str], slave_joints: str | Sequence[str],
              master_tip: str, slave_tip: str, master_signs: Sequence[float],
              wall_position: Sequence[float], wall_normal: Sequence[float],
              wall_half_size: float, push: Sequence[float],
              pinned: Mapping[str, str] | None = None, task: bool = False) -> ArmModel:
    """A user's pair resolved: ``files`` is ``(("file", path),)`` or ``(("master_file",
    path), ("slave_file", path))`` (absolute paths); joints a list of names or a prefix
    (every hinge and slide joint whose name starts with it, in model order; with two
    files the names are each file's own, and an empty prefix is all of them); tips a
    site or else a body.  ``q0`` is the slave joints' ``qpos0``.  ``pinned``: the SHA-256
    of every file the MJCF files read (absolute path: hash; a run folder's), checked
    before MuJoCo compiles them.

    Raises:
      MjcfError: naming the key, the value and what is wrong: a file MuJoCo cannot load
        (its message), a name it holds that the wall takes (``RESERVED``), a joint not
        found (the nearest names and the model's hinge and slide joints), a ball or
        free joint, a joint twice or on both sides, a count mismatch (both lists;
        with ``task``, the pair coupled at the tool point, the counts may differ and
        ``master_q0`` is the master's ``qpos0``, in its coordinates), a
        tip not found or not moved by its arm's joints, the master's joints inside the
        slave's subtree or the slave's joints in no one arm.
    """
    from mj_teleop.plant.engine import Plant

    paths = tuple(str(p) for _, p in files)
    # MuJoCo's parser warns of a NaN (then refused, _check_numbers), not into MUJOCO_LOG.TXT
    with Plant.capture_warnings():
        assets = tuple(_model_files(key, str(path)) for key, path in files)
        if pinned:
            for (key, main), group in zip(files, assets, strict=True):
                for path in group:
                    _check_pinned(key, str(main), path, pinned.get(path, ""))
        read = [(key, main, main) for key, main in zip((k for k, _ in files), paths, strict=True)]
        read += [(key, main, a) for (key, _), main, group in zip(files, paths, assets, strict=True)
                 for a in group]
        digest = hashlib.sha256()
        for key, main, path in read:
            digest.update(f"{_file_sha256(key, main, path)} {os.path.basename(path)}\n".encode())
        sha = digest.hexdigest()
        m = _pair_model(tuple(files), tuple(tuple(o) for o in offsets), sha)
    two = len(files) == 2
    prefixes = MJCF_PREFIXES if two else ("", "")
    sides = [_joints(m, key, value, prefix, two)
             for key, value, prefix in (("master_joints", master_joints, prefixes[0]),
                                        ("slave_joints", slave_joints, prefixes[1]))]
    (mj, master_shown), (sj, slave_shown) = sides
    both = set(mj) & set(sj)
    if both:
        raise MjcfError("slave_joints", slave_shown,
                        f"{sorted(both)[0]!r} is also in master_joints; a joint is paired "
                        "on one side only")
    if len(mj) != len(sj) and not task:
        raise MjcfError("slave_joints", slave_shown,
                        f"{len(sj)} joint{'s' * (len(sj) != 1)} ({', '.join(sj)}), but "
                        f"master_joints has {len(mj)} ({', '.join(mj)}); master and slave "
                        "joints pair one to one under arms.coupling = \"joint\"; arms "
                        "of different joint counts couple at the tool point with "
                        "arms.coupling = \"task\"")
    n = len(mj)
    if master_signs and (len(master_signs) != n or any(s not in (1.0, -1.0)
                                                      for s in master_signs)):
        raise MjcfError("master_signs", list(master_signs),
                        f"must be {n} values, each 1 or -1 (one a joint of master_joints: "
                        f"{', '.join(mj)}), or empty (all 1)")
    tips = [_tip(m, key, name, prefix, joints)
            for key, name, prefix, joints in (("master_tip", master_tip, prefixes[0], mj),
                                              ("slave_tip", slave_tip, prefixes[1], sj))]
    slave_root = _one_arm(m, "slave_joints", sj, mj, slave_shown)
    _one_arm(m, "master_joints", mj, sj, master_shown)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in sj]
    return ArmModel(
        name="mjcf", master_joints=mj, slave_joints=sj,
        master_signs=tuple(float(s) for s in master_signs) or (1.0,) * n,
        master_tip=tips[0][0], slave_tip=tips[1][0], slave_body=tips[1][1],
        q0=tuple(float(m.qpos0[m.jnt_qposadr[j]]) for j in jid),
        master_q0=tuple(float(sign * m.qpos0[m.jnt_qposadr[mujoco.mj_name2id(
            m, mujoco.mjtObj.mjOBJ_JOINT, j)]]) for j, sign in zip(
                mj, tuple(master_signs) or (1.0,) * n, strict=True)) if task else (),
        wall_position=tuple(wall_position), wall_normal=tuple(wall_normal),
        wall_half_size=float(wall_half_size), push=tuple(push), files=paths,
        offsets=tuple(tuple(float(x) for x in o) for o in offsets), assets=assets,
        sha256=sha, slave_root=slave_root)


@functools.lru_cache(maxsize=8)
def _pair_model(files: tuple[tuple[str, str], ...], offsets: tuple, sha: str) -> mujoco.MjModel:
    """The pair compiled as its files give it (``sha``: of every file it reads, the cache's
    key), its names checked against ``RESERVED``."""
    for key, path in files:  # parse each alone first: an error names its file
        try:
            mujoco.MjSpec.from_file(path)
        except ValueError as exc:
            raise MjcfError(key, path, f"MuJoCo cannot load it: {_one_line(exc)}") from None
    try:
        m = mjcf_spec([p for _, p in files], offsets).compile()
    except ValueError as exc:
        # The error is a file's own (a missing mesh, a massless body) unless each compiles
        # alone: name the file that does not.
        for key, path in files if len(files) > 1 else ():
            try:
                mujoco.MjSpec.from_file(path).compile()
            except ValueError as own:
                raise MjcfError(key, path, f"MuJoCo cannot compile it: {_one_line(own)}"
                                ) from None
        whose = "" if len(files) == 1 else (
            f" (the pair: {files[0][0]} with {files[1][0]} = {files[1][1]!r} attached)")
        raise MjcfError(files[0][0], files[0][1],
                        f"MuJoCo cannot compile it{whose}: {_one_line(exc)}") from None
    _check_numbers(m, files)
    for kind, names in RESERVED.items():
        for name in names:
            if mujoco.mj_name2id(m, _OBJ[kind], name) >= 0:
                taken = "; ".join(f"{k} {', '.join(map(repr, v))}" for k, v in RESERVED.items())
                raise MjcfError(files[0][0], files[0][1],
                                f"the model has a {kind} named {name!r}, a name the testbed "
                                f"gives its wall plate or the operator's hand ({taken}); "
                                "rename it, or remove the model's own wall")
    return m


#: A compiled model's arrays whose rows are objects of a kind (``_check_numbers`` names the
#: object): the prefix of the array's name and the object's type.
_ROWS = {"body": mujoco.mjtObj.mjOBJ_BODY, "jnt": mujoco.mjtObj.mjOBJ_JOINT,
         "geom": mujoco.mjtObj.mjOBJ_GEOM, "site": mujoco.mjtObj.mjOBJ_SITE,
         "cam": mujoco.mjtObj.mjOBJ_CAMERA, "light": mujoco.mjtObj.mjOBJ_LIGHT,
         "mesh": mujoco.mjtObj.mjOBJ_MESH, "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
         "tendon": mujoco.mjtObj.mjOBJ_TENDON, "eq": mujoco.mjtObj.mjOBJ_EQUALITY,
         "sensor": mujoco.mjtObj.mjOBJ_SENSOR, "mat": mujoco.mjtObj.mjOBJ_MATERIAL}
_COUNTS = {"body": "nbody", "jnt": "njnt", "geom": "ngeom", "site": "nsite", "cam": "ncam",
           "light": "nlight", "mesh": "nmesh", "actuator": "nu", "tendon": "ntendon",
           "eq": "neq", "sensor": "nsensor", "mat": "nmat"}


def _check_numbers(m: mujoco.MjModel, files: tuple[tuple[str, str], ...]) -> None:
    """No NaN or infinity anywhere in the compiled pair (MuJoCo compiles one with a
    warning and then crashes in ``mj_forward`` on a NaN pose), and no negative damping,
    armature, dry friction or stiffness on a joint (it would feed the arm energy, and the
    laws take the joints' damping as their nominal one).  Raises ``MjcfError`` naming
    the file, the element and the value."""
    def where(name: str) -> tuple[str, str]:
        for (key, path), prefix in zip(files, MJCF_PREFIXES, strict=False):
            if len(files) == 1 or name.startswith(prefix):
                return key, path
        return files[0]

    fields = [(f"opt.{k}", getattr(m.opt, k)) for k in dir(m.opt) if not k.startswith("_")]
    fields += [(k, getattr(m, k)) for k in dir(m) if not k.startswith("_")]
    # What a file gives (body_pos) before what the compiler derives from it (the *0 arrays:
    # body_invweight0, actuator_acc0), so the message names the number written
    fields.sort(key=lambda f: (f[0].endswith("0"), f[0].split("_")[0] not in _ROWS, f[0]))
    for field, value in fields:
        a = np.asarray(value) if isinstance(value, (float, np.ndarray)) else None
        if a is None or a.dtype.kind != "f" or np.isfinite(a).all():
            continue
        rows = a.reshape(len(a), -1) if a.ndim else a.reshape(1, 1)
        row = int(np.flatnonzero(~np.isfinite(rows).all(axis=1))[0])
        kind, name = field.split("_")[0], ""
        if kind in _ROWS and a.ndim and len(a) == getattr(m, _COUNTS[kind]):
            name = mujoco.mj_id2name(m, _ROWS[kind], row) or f"#{row}"
        what = (f"{field} of {kind} {name!r}" if name else f"{field}[{row}]" if a.ndim
                else field)
        key, path = where(name)
        raise MjcfError(key, path, f"{what} is {rows[row].tolist()}: every number of the "
                        "model must be finite (MuJoCo runs a NaN pose into a crash)")
    for j in range(m.njnt):
        adr = int(m.jnt_dofadr[j])
        dofs = slice(adr, adr + _JOINT_DOFS[int(m.jnt_type[j])])
        for attr, low in (("damping", m.dof_damping[dofs].min()),
                          ("armature", m.dof_armature[dofs].min()),
                          ("frictionloss", m.dof_frictionloss[dofs].min()),
                          ("stiffness", m.jnt_stiffness[j])):
            if low < 0:
                name = m.joint(j).name or f"#{j}"
                key, path = where(name)
                raise MjcfError(key, path, f"joint {name!r} has {attr} = {float(low):g}: a "
                                f"joint's {attr} must be >= 0 (negative, it feeds the arm "
                                "energy)")


#: The dofs of each joint type (free, ball, slide, hinge).
_JOINT_DOFS = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3,
               int(mujoco.mjtJoint.mjJNT_SLIDE): 1, int(mujoco.mjtJoint.mjJNT_HINGE): 1}


@functools.lru_cache(maxsize=8)
def joint_ranges(arms: ArmModel) -> dict[str, tuple[float, float, str]]:
    """The limited joints of the pair's paired joints: name -> ``(low, high, unit)`` (rad
    for a hinge, m for a slide), the compiled model's ``jnt_range``.  Compiles the pair
    (OpenArm's once a process, 0.3 s).

    Raises:
      DependencyNotInstalled: for OpenArm without ``openarm-mujoco``.
    """
    if arms.files:
        key = "master_file" if len(arms.files) == 2 else "file"
        keys = (key, "slave_file")[:len(arms.files)]
        m = _pair_model(tuple(zip(keys, arms.files, strict=True)), arms.offsets, arms.sha256)
    else:
        m = shipped_spec(arms.name).compile()
    out = {}
    for name in (*arms.master_joints, *arms.slave_joints):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if m.jnt_limited[j]:
            hinge = m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
            out[name] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]),
                         "rad" if hinge else "m")
    return out


def _one_line(exc: Exception) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def _joints(m: mujoco.MjModel, key: str, value: str | Sequence[str], prefix: str,
            two: bool) -> tuple[tuple[str, ...], object]:
    """The joints ``value`` names (``prefix`` + each name: the model's full names) and the
    value as shown in messages."""
    one_dof = [m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] in _ONE_DOF
               and m.joint(j).name.startswith(prefix)]
    own = [j[len(prefix):] for j in one_dof]
    listed = ", ".join(own) or "none"
    where, model = ("its file's", "its file") if two else ("the model's", "the model")
    if isinstance(value, str):
        if not value and not two:
            raise MjcfError(key, value, "required with arms.file (which joints are this "
                            "arm's): a list of joint names, or a prefix of their names; "
                            f"{where} hinge and slide joints: {listed}")
        found = tuple(prefix + j for j in own if j.startswith(value))
        if not found:
            raise MjcfError(key, value, f"no hinge or slide joint's name starts with "
                            f"{value!r}; {where} hinge and slide joints: {listed}")
        return found, value
    shown = list(value)
    if not value:
        raise MjcfError(key, shown, "an empty list: name the arm's joints (or give a "
                        f"prefix of their names); {where} hinge and slide joints: {listed}")
    for i, name in enumerate(value):
        if name in value[:i]:
            raise MjcfError(key, shown, f"{name!r} is named twice; each joint pairs once")
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
        if j < 0:
            close = difflib.get_close_matches(name, own, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise MjcfError(key, shown, f"no joint {name!r} in {model}{hint}; {where} hinge "
                            f"and slide joints: {listed}")
        if m.jnt_type[j] not in _ONE_DOF:
            kind = mujoco.mjtJoint(m.jnt_type[j]).name.removeprefix("mjJNT_").lower()
            raise MjcfError(key, shown, f"{name!r} is a {kind} joint; each paired joint must "
                            f"be a hinge or a slide (one dof); {where} hinge and slide "
                            f"joints: {listed}")
    return tuple(prefix + name for name in value), shown


def _ancestors(m: mujoco.MjModel, body: int) -> list[int]:
    """``body`` and the bodies above it, up to the world (0)."""
    out = [body]
    while body:
        body = int(m.body_parentid[body])
        out.append(body)
    return out


def _tip(m: mujoco.MjModel, key: str, name: str, prefix: str,
         joints: tuple[str, ...]) -> tuple[str, str]:
    """The tip's full name and its body's, checked: a site or a body, moved by ``joints``."""
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, prefix + name) if name else -1
    body = (int(m.site_bodyid[site]) if site >= 0
            else mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, prefix + name) if name else -1)
    if body < 0:
        names = [m.site(i).name for i in range(m.nsite)] + [m.body(i).name
                                                           for i in range(1, m.nbody)]
        own = [x[len(prefix):] for x in names if x and x.startswith(prefix)]
        close = difflib.get_close_matches(name, own, n=3)
        hint = f"; the nearest: {', '.join(close)}" if close else ""
        raise MjcfError(key, name, "must name a site or a body of the arm (where the "
                        f"operator pushes, and what is logged){hint}")
    above = set(_ancestors(m, body))
    if not any(int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) in above
               for j in joints):
        side = key.split("_")[0]
        raise MjcfError(key, name, f"is on body {m.body(body).name!r}, which none of the "
                        f"{side}'s joints ({', '.join(joints)}) moves")
    return prefix + name, m.body(body).name


def _one_arm(m: mujoco.MjModel, key: str, joints: tuple[str, ...], others: tuple[str, ...],
             shown: object) -> str:
    """The body whose subtree holds ``joints`` (their common ancestor), checked to hold
    none of ``others`` (the other arm's) and to have a name."""
    bodies = [int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)])
              for j in joints]
    common = set(_ancestors(m, bodies[0]))
    for b in bodies[1:]:
        common &= set(_ancestors(m, b))
    root = max(common, key=lambda b: len(_ancestors(m, b)))
    if root == 0:
        raise MjcfError(key, shown, "these joints are not one arm: no body but the world holds "
                        "them all")
    for j in others:
        if root in _ancestors(m, int(m.jnt_bodyid[mujoco.mj_name2id(
                m, mujoco.mjtObj.mjOBJ_JOINT, j)])):
            raise MjcfError(key, shown, f"their arm (the subtree of body "
                            f"{m.body(root).name!r}) also holds {j!r} of the other side; "
                            "master and slave must be separate arms")
    if not m.body(root).name:
        raise MjcfError(key, shown, f"the body holding them all (body {root}) has no name; "
                        "name it in the MJCF (the testbed finds the arm's geoms below it)")
    return m.body(root).name


#: The ``<asset>`` (and ``<deformable>``) elements whose files MuJoCo reads when it compiles,
#: each with its file attributes in ``MjSpec``'s order (a texture's six cube faces).
_ASSET_FILES = {"mesh": ("file",), "hfield": ("file",), "skin": ("file",),
                "texture": ("file", "fileright", "fileleft", "fileup", "filedown",
                            "filefront", "fileback")}


def _accepted() -> str:
    """What a file a model reads must be (the messages' "accepted")."""
    size = (f"{MAX_MODEL_BYTES >> 20} MiB" if MAX_MODEL_BYTES % (1 << 20) == 0
            else f"{MAX_MODEL_BYTES} bytes")
    return ("MuJoCo reads each include, mesh, texture, height field and skin of the model "
            f"as a regular file of at most {size}")


def _model_files(key: str, path: str) -> tuple[str, ...]:
    """Every file the MJCF at ``path`` reads besides itself, absolute: its includes (at any
    depth), the ``<model>`` files of its ``<asset>``, and the meshes, textures, height
    fields and skins its spec names, where MuJoCo finds them (``compiler`` ``meshdir``,
    ``texturedir``, ``assetdir``, ``strippath`` honoured).

    Each is checked before MuJoCo opens it: the includes (which MuJoCo reads while parsing)
    found by parsing the XML here, the assets (read when compiling) from MuJoCo's parse.

    Raises:
      MjcfError: naming ``key``, the MJCF file, its element and attribute, and the path: a
        file missing, not a regular file (a named pipe, a device, a folder) or too large
        (``MAX_MODEL_BYTES``), an XML file that does not parse, or one MuJoCo cannot load.
    """
    elements: list[tuple[str, str, ET.Element]] = []  # (tag, its MJCF file, element)
    parsed = _parse_includes(key, path, Path(path), Path(path).parent, [path], elements,
                             "the MJCF file")
    # A <flexcomp file> is read while parsing: under the compiler's meshdir (else assetdir).
    meshdir = next((e.get("meshdir") or e.get("assetdir") or "" for t, _, e in
                    reversed(elements) if t == "compiler" and ({"meshdir", "assetdir"}
                                                               & set(e.attrib))), "")
    flex = []
    for tag, xml, elem in elements:
        if tag == "flexcomp" and elem.get("file"):
            p = os.path.abspath(Path(path).parent / meshdir / elem.get("file"))
            _check_model_file(key, path, p, f"<flexcomp file={elem.get('file')!r}> of {xml}")
            flex.append(p)
    try:
        spec = mujoco.MjSpec.from_file(path)
    except ValueError as exc:
        raise MjcfError(key, path, f"MuJoCo cannot load it: {_one_line(exc)}") from None
    base = Path(spec.modelfiledir or Path(path).parent)
    out = [p for p in dict.fromkeys([*parsed, *flex]) if p != path]

    def full(file: str, folder: str) -> str:
        f = Path(os.path.basename(file) if spec.strippath else file)
        if not f.is_absolute():
            d = Path(folder)
            f = (d if d.is_absolute() else base / d) / f
        return os.path.abspath(f)

    listed = {tag: [e for t, _, e in elements if t == tag] for tag in _ASSET_FILES}
    where = {id(e): f for _, f, e in elements}
    for tag, items, folder in (("mesh", spec.meshes, spec.meshdir),
                               ("texture", spec.textures, spec.texturedir),
                               ("hfield", spec.hfields, spec.meshdir),
                               ("skin", spec.skins, spec.meshdir)):
        own: list[ET.Element | None] = list(listed[tag])
        if len(own) != len(items) or any(e.get("name") not in (None, i.name)
                                         for e, i in zip(own, items, strict=True)):
            own = [None] * len(items)  # not the spec's order (an attached <model>)
        for item, elem in zip(items, own, strict=True):
            files = (item.file, *item.cubefiles) if tag == "texture" else (item.file,)
            for attr, file in zip(_ASSET_FILES[tag], files, strict=False):
                if not file:
                    continue
                shown = elem.get(attr, file) if elem is not None else file
                name = f" name={item.name!r}" if item.name else ""
                p = full(file, folder)
                xml = where.get(id(elem), path)
                _check_model_file(key, path, p, f"<{tag}{name} {attr}={shown!r}> of {xml}")
                if p not in out:
                    out.append(p)
    return tuple(out)


def _parse_includes(key: str, main: str, xml: Path, root: Path, seen: list[str],
                    elements: list[tuple[str, str, ET.Element]], shown: str) -> list[str]:
    """The MJCF files MuJoCo reads while parsing ``xml`` (itself first), each checked
    (``_check_model_file``) and parsed here before MuJoCo opens it: its ``<include file>``s
    at any depth, found as MuJoCo 4 finds them (relative to the main file's folder
    ``root``, else to the including file's), and its ``<asset>``'s ``<model file>``s
    (relative to ``root``).  ``elements``: the asset elements met, in document order with
    each include in place (what ``MjSpec`` lists them in), with the file each is in;
    ``shown``: how ``xml`` is named in messages (its element)."""
    text = _read_model_file(key, main, str(xml), shown)
    try:
        tree = ET.fromstring(text)
    except ET.ParseError as exc:
        raise MjcfError(key, main, f"{xml} is not well-formed XML ({exc}); an MJCF file is "
                        "XML") from None
    out = [str(xml)]

    def visit(parent: ET.Element) -> None:
        for elem in parent:
            tag = elem.tag
            if tag in ("include", "model") and (tag == "include" or parent.tag == "asset"):
                value = elem.get("file", "")
                f = Path(value)
                if f.is_absolute():
                    found = f
                else:
                    near = [root / f] + ([xml.parent / f] if tag == "include" else [])
                    found = next((c for c in near if os.path.exists(c)), near[0])
                shown = f"<{tag} file={value!r}> of {xml}"
                p = os.path.abspath(found)
                _check_model_file(key, main, p, shown)
                if p in seen:
                    continue  # MuJoCo refuses a file included twice, saying so
                seen.append(p)
                out.extend(_parse_includes(key, main, Path(p), root if tag == "include"
                                           else Path(p).parent, seen, elements, shown))
                continue
            if (tag in _ASSET_FILES and parent.tag in ("asset", "deformable")) or tag in (
                    "compiler", "flexcomp"):
                elements.append((tag, str(xml), elem))
            visit(elem)

    visit(tree)
    return out


#: The attributes of an MJCF that name a file or a folder MuJoCo reads from.
_PATH_ATTRIBUTES = frozenset({"file", "meshdir", "texturedir", "assetdir",
                              *_ASSET_FILES["texture"]})


def absolute_refs(key: str, path: str) -> tuple[str, ...]:
    """The absolute paths the MJCF at ``path`` and the MJCF files it reads (its includes,
    its ``<model>``s) name in a file or folder attribute (``<mesh file="/...">``,
    ``<compiler meshdir="/...">``): what a copy of the files would still read from where
    they are.

    Raises:
      MjcfError: as ``_model_files``.
    """
    out: list[str] = []
    for xml in _parse_includes(key, path, Path(path), Path(path).parent, [path], [],
                               "the MJCF file"):
        tree = ET.fromstring(_read_model_file(key, path, xml, xml))
        for elem in tree.iter():
            out += [v for a, v in elem.attrib.items()
                    if a in _PATH_ATTRIBUTES and os.path.isabs(v) and v not in out]
    return tuple(out)


#: A start tag of an XML text (a comment, CDATA, a processing instruction or a declaration
#: matched whole so that what they hold is not taken for a tag), and one attribute in it.
_XML_TOKEN = re.compile(r"<!--.*?-->|<!\[CDATA\[.*?\]\]>|<\?.*?\?>|<![^>]*>"
                        r"|<([A-Za-z_][\w.:-]*)((?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)"
                        r"\s*/?>", re.S)
_XML_ATTR = re.compile(r"([^\s=/>]+)\s*=\s*(?:\"([^\"]*)\"|'([^']*)')")
_XML_ESCAPES = {"&": "&amp;", "<": "&lt;", '"': "&quot;", "'": "&apos;"}


def absolute_rewrites(key: str, path: str) -> tuple[dict[str, bytes], tuple[str, ...]] | None:
    """How a copy of the model at ``path`` reads no file where it is: for each MJCF file of
    it (itself, its includes) that names a file or folder by an absolute path, its bytes
    with exactly those attribute values replaced by the path relative to where MuJoCo
    resolves that attribute (``<include>``, ``<compiler meshdir>``: the main file's folder;
    a mesh, height field, skin or ``<flexcomp>``: the compiler's meshdir; a texture: its
    texturedir), every other byte as it is; and the folders those relative values pass
    through (the copy must have them).  A copy laid out as the files lie relative to each
    other then compiles to the same model, and hashes as the model does (the bytes of the
    copy are these).

    ``({}, ())`` when nothing is named by an absolute path; None when a value cannot be
    rewritten so (an attribute of an element not listed, a ``<model>`` file, an entity or
    a tag the text scanner does not find as the XML parser does): the model is then read
    where it is, pinned.

    Raises:
      MjcfError: as ``_model_files``.
    """
    if not absolute_refs(key, path):
        return {}, ()
    root = Path(path).parent
    elements: list[tuple[str, str, ET.Element]] = []
    xmls = _parse_includes(key, path, Path(path), root, [path], elements, "the MJCF file")
    spec = mujoco.MjSpec.from_file(path)

    def folder(d: str) -> str:
        return os.path.abspath(d if os.path.isabs(d) else root / d)

    meshdir, texturedir = folder(spec.meshdir), folder(spec.texturedir)
    out: dict[str, bytes] = {}
    through: list[str] = []
    for xml in xmls:
        raw = _read_model_file(key, path, xml, xml)
        tree = ET.fromstring(raw)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            return None
        tags = [(m, m.group(1)) for m in _XML_TOKEN.finditer(text) if m.group(1)]
        parsed = list(tree.iter())
        if [t for _, t in tags] != [e.tag for e in parsed]:
            return None  # the scanner and the parser disagree: leave the file alone
        parents = {c: e for e in parsed for c in e}
        edits: list[tuple[int, int, str]] = []
        for (m, tag), elem in zip(tags, parsed, strict=True):
            attrs = list(_XML_ATTR.finditer(m.group(2) or ""))
            if [a.group(1) for a in attrs] != list(elem.attrib):
                return None
            parent = parents.get(elem)
            if tag == "model" and parent is not None and parent.tag == "asset":
                return None  # a model of its own, resolving under its own folders
            for a in attrs:
                name, value = a.group(1), elem.attrib[a.group(1)]
                if name not in _PATH_ATTRIBUTES or not os.path.isabs(value):
                    continue
                if tag == "include" or (tag == "compiler" and name != "file"):
                    base = str(root)
                elif tag == "flexcomp" or (tag in _ASSET_FILES and name in _ASSET_FILES[tag]
                                           and parent is not None
                                           and parent.tag in ("asset", "deformable")):
                    if spec.strippath:
                        continue  # MuJoCo reads its base name under the folder: copied there
                    base = texturedir if tag == "texture" else meshdir
                else:
                    return None  # a <model file>, or an attribute not known to be a path
                rel = Path(os.path.relpath(value, base)).as_posix()
                quoted = "".join(_XML_ESCAPES.get(c, c) for c in rel)
                group = 2 if a.group(2) is not None else 3
                start = m.start(2) + a.start(group)
                edits.append((start, m.start(2) + a.end(group), quoted))
                if base not in through:
                    through.append(base)
        for start, end, value in reversed(edits):
            text = text[:start] + value + text[end:]
        if edits:
            out[xml] = text.encode("utf-8")
    return out, tuple(through)


def _check_model_file(key: str, main: str, path: str, shown: str) -> None:
    """``path``, which the model ``main`` (the value of ``key``) reads as ``shown`` (its
    element and the MJCF file holding it), is a regular file of at most
    ``MAX_MODEL_BYTES``: checked before MuJoCo opens it, so a named pipe or a device
    cannot hang or flood the load.

    Raises:
      MjcfError: naming all of them and what is accepted.
    """
    try:
        size = check_regular_file(path, shown, path)
    except SceneError as exc:
        raise MjcfError(key, main, f"{exc}; {_accepted()}") from None
    if size > MAX_MODEL_BYTES:
        raise MjcfError(key, main, f"{shown}: {path} is {size} bytes, "
                        f"too large; {_accepted()}")


def _check_pinned(key: str, main: str, path: str, pinned: str) -> None:
    """``path``, a file the model ``main`` reads, has the SHA-256 ``pinned`` (a run folder's
    ``arms.reads_sha256`` records one for every file the model reads).

    Raises:
      MjcfError: naming the file and both hashes, or that it is not pinned.
    """
    sha = _file_sha256(key, main, path)
    if not pinned:
        raise MjcfError(key, main, f"it reads {path}, which arms.reads_sha256 does not pin "
                        "(a pinned scene names every file its model reads, with its "
                        "SHA-256); restore the files the scene was written with, or clear "
                        "arms.reads_sha256")
    if sha != pinned:
        raise MjcfError(key, main, f"the file it reads, {path}, changed since the scene was "
                        f"written (its SHA-256 is {sha}, arms.reads_sha256 records "
                        f"{pinned}); restore it or clear arms.reads_sha256")


def _read_model_file(key: str, main: str, path: str, shown: str) -> bytes:
    """The bytes of ``path``, a file the model ``main`` reads as ``shown``, bounded.

    Raises:
      MjcfError: as ``_check_model_file``.
    """
    try:
        return read_user_file(path, shown, MAX_MODEL_BYTES, path)
    except SceneError as exc:
        raise MjcfError(key, main, f"{exc}; {_accepted()}") from None


def _file_sha256(key: str, main: str, path: str) -> str:
    """The SHA-256 of a file the model ``main`` reads (checked, read bounded), computed once
    per version of the file (its size and modification time)."""
    st = os.stat(path)
    return _sha256_of(key, main, path, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=256)
def _sha256_of(key: str, main: str, path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(_read_model_file(key, main, path, path)).hexdigest()
