"""The rerun recording of a run of arms with many joints (issue 19): every joint's
signals, both whole arms in 3D, the force arrows.

``recording.write_rrd`` writes it for a scene whose ``arms.model`` is not
``single``, in the same file layout as the single-link pair (one
``sim_time`` timeline in seconds, whole columns through ``send_columns``, the
scene text and the optional video), every tick kept, and with the single-link
pair's world (``world/master``, ``world/slave``, their ``link`` and ``ghost``,
``world/wall_mount/plate``) and blueprint (``recording.blueprint``).  The world is
playback, as in the video (``render/jointed.py``): each kept tick's joints and plate are
put into the scene's ``ArmPlant`` (``set_pose``) and MuJoCo's body poses are logged,
each body one ``send_columns`` call; then a second pass puts the master at x_s^T and
the slave at x_m^T (what each side receives) for the ghosts, kinematics only
(``mj_kinematics``: a ghost makes no contact).  The geoms the video draws are logged
once, static, in their bodies' frames (twice for the ghosts' bodies), a ghost in the
other arm's colour.  A tick costs an ``mj_forward``, the contact point in contact and
an ``mj_kinematics``: 26 µs on planar2 (0.32 s for the 12 s of ``planar2_wall``) and
51 µs on OpenArm (0.21 s for the 8 s of ``openarm_table``), best of 3 with the other
core busy; so no tick is dropped.

Entities (``jointed_entity_paths``; ``recording.entity_paths(scene=...)``):

    signals/<group>/<column>/j<i>   each per-joint column (x_m ... s_s, h_m, h_s;
                               ``trajectory.JOINT_COLUMNS``) as one scalar series a
                               joint i = 0 .. n-1; the groups are the single-link
                               pair's (position, velocity, control, force,
                               sliding) and ``compensation`` for h_m, h_s
    signals/tip_position/<tip_m|tip_s>/<x|y|z>   the tips (m, world)
    signals/tip_force/<f_tip_h|f_tip_e>/<x|y|z>  the operator's force at the
                               master's tip and the slave's on the wall (N, world)
    signals/<group>/<column>   the one-a-tick columns as the single-link pair logs
                               them (wall_x, contact, channel_energy, the channel's
                               delays and new-packet flags)
    world                      right-handed, z up (MuJoCo's world frame)
    world/master, world/slave  the identity, static: the arms' bodies are posed in
                               the world's frame (``WorldLayout``: an arm is the subtree
                               holding its joints, base included)
    world/<side>/link/<body>   each body of the master's (slave's) arm: its pose (xpos,
                               xquat) a tick, static for a body fixed to the world (the
                               base)
    world/<side>/ghost/<body>  each body of the arm that its joints move, posed at the
                               other side's delayed joints (x_s^T on the master's side,
                               x_m^T on the slave's)
    world/wall_mount           the plate's mount (its pose, static; x along the wall's
                               normal)
    world/wall_mount/plate     the plate, in the mount's frame: (wall_x, 0, 0) a tick
    world/fixed/<body>         any other body (none in planar2 or OpenArm): its pose
    <body entity>/<geom>       each geom the video draws (``drawn_geoms``): its pose
                               in the body and its shape (Mesh3D, Boxes3D,
                               Capsules3D, Cylinders3D, Ellipsoids3D), static, in
                               MuJoCo's colour; a ghost's in the other arm's colour
                               (the slave's on the master) at alpha
                               ``recording.GHOST_OPACITY`` (90 of 255)
    world/operator_force       f_tip_h at the master's tip (Arrows3D, ARROW_M_PER_N)
    world/contact_force        the wall's force on the slave, -f_tip_e, at the
                               contact's force-weighted mean point (the slave's tip
                               when the pose at rest shows no contact); zero out of
                               contact, as in the video
    scene, video               as for the single-link pair
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from mj_teleop import recording
from mj_teleop.plant.jointed import ArmPlant
from mj_teleop.recording import _BLUE, _ORANGE, GHOST_OPACITY, TIMELINE, _colour, signal_path
from mj_teleop.recording import GROUPS as SINGLE_GROUPS
from mj_teleop.scene import Scene
from mj_teleop.trajectory import (
    ARM_COLUMNS,
    AXES,
    COLUMNS,
    JOINT_COLUMNS,
    TASK_COLUMNS,
    Trajectory,
    Widths,
    column_shape,
)

__all__ = ["CARTESIAN", "GROUPS", "PER_JOINT", "PLACES", "PLATE_PATHS", "TOOL_GHOSTS", "Playback",
           "WorldLayout", "axis_path", "blueprint", "drawn_geoms", "geom_rgba", "joint_path",
           "jointed_entity_paths", "log_signals", "log_world", "world_poses"]

#: The per-joint columns ((ticks, n)) and the Cartesian ones ((ticks, 3), world frame).
PER_JOINT: tuple[str, ...] = (*JOINT_COLUMNS, "h_m", "h_s")
CARTESIAN: tuple[str, ...] = tuple(c for c in ARM_COLUMNS if c not in PER_JOINT)

#: Which plot group each column is logged under (the single-link pair's, and more).
GROUPS: dict[str, str] = {**SINGLE_GROUPS, "h_m": "compensation", "h_s": "compensation",
                          "tip_m": "tip_position", "tip_s": "tip_position",
                          "f_tip_h": "tip_force", "f_tip_e": "tip_force",
                          "p_m": "tool_position", "p_s": "tool_position",
                          "y_m": "tool_position", "pd_m": "tool_velocity",
                          "pd_s": "tool_velocity", "F_h_hat": "tool_force",
                          "F_e_hat": "tool_force", "F_m": "tool_force", "F_s": "tool_force",
                          "sigma_m": "singularity", "sigma_s": "singularity",
                          "engaged": "clutch"}
#: A task-space run (issue 32): the columns one a task axis (the packets' and the laws'),
#: the scalar task columns, and the ghost tool points (the slave's target: the master's
#: colour; the slave's tool at the master: the slave's).
_PER_AXIS = ("x_m_T", "x_s_T", "v_m_T", "v_s_T", "f_h_hat_T", "f_e_hat_T", "s_m", "s_s")
_TASK_SCALARS = ("sigma_m", "sigma_s", "engaged")
TOOL_GHOSTS = ("world/slave/tool_ghost", "world/master/tool_ghost")


def _task_axes(scene: Scene | None) -> list[str]:
    """A task-space scene's axes' names ("x", "z")."""
    return list(scene.arms.task_axes) if scene is not None else list(AXES)


def _signal_path(column: str) -> str:
    """A one-a-tick column's series: ``recording.signal_path``, or a task column's
    (``signals/singularity/sigma_m``)."""
    return f"signals/{GROUPS[column]}/{column}" if column in _TASK_SCALARS else (
        signal_path(column))


def joint_path(column: str, joint: int) -> str:
    """Joint ``joint``'s series of a per-joint column, e.g. ``signals/force/f_e_hat/j0``."""
    return f"signals/{GROUPS[column]}/{column}/j{joint}"


def axis_path(column: str, axis: str) -> str:
    """An axis's series of a Cartesian column, e.g. ``signals/tip_force/f_tip_e/z``."""
    return f"signals/{GROUPS[column]}/{column}/{axis}"


#: Where a body is drawn (``WorldLayout``, by ``ArmPlant.body_places``): in an arm
#: (``world/master/link/<body>``, ``world/slave/link/<body>``), in the plate
#: (``PLATE_PATHS``), or fixed (``world/fixed/<body>``: any other body).
PLACES: tuple[str, ...] = ArmPlant.PLACES
#: The plate's bodies (the names ``plant.jointed`` gives them; a user's model may not
#: hold them) and their entities, the single-link pair's: the mount, fixed to the world,
#: and the plate in the mount's frame, sliding by wall_x along its x (the wall's normal).
PLATE_PATHS: dict[str, str] = {"wall_mount": "world/wall_mount",
                               "wall": "world/wall_mount/plate"}


def _part(name: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(name)


@dataclass(frozen=True, eq=False)
class WorldLayout:
    """Where the recording draws each body of an ``ArmPlant``'s model (``of``).

    ``places[b]`` is body b's place (``ArmPlant.body_places``: ``"master"``,
    ``"slave"``, ``"wall_mount"``, ``"fixed"``; ``""`` for the world).  A fixed body (a
    stand both arms are mounted on, a table: fixed to the world in every model the
    testbed knows) is held where the model puts it in playback, which poses the arms'
    joints and the plate only."""

    model: mujoco.MjModel
    places: tuple[str, ...]
    moving: dict[str, tuple[int, ...]]
    #: Coupled in task space (issue 32): the packets hold tool points, so the ghosts are
    #: points (``TOOL_GHOSTS``), not arms.
    task: bool = False

    @classmethod
    def of(cls, plant, task: bool = False) -> WorldLayout:
        """The layout of ``plant``'s model: its bodies' places (``ArmPlant.body_places``)
        and those each arm's joints move (``ArmPlant.moving_bodies``); ``task``: a
        task-space run's (no ghost arms)."""
        return cls(plant.model, plant.body_places(),
                   {side: plant.moving_bodies(side) for side in ("master", "slave")}, task)

    def bodies(self, place: str) -> list[int]:
        """The bodies at ``place`` (one of ``PLACES``), in model order."""
        return [b for b, p in enumerate(self.places) if p == place]

    def ghost_bodies(self, side: str) -> list[int]:
        """The bodies of ``side``'s arm (``"master"``, ``"slave"``) its ghost draws: those
        its joints move (not welded to the world: a base would sit on its own ghost);
        none for the other places, nor in task space."""
        return [] if self.task else list(self.moving.get(side, ()))

    def frame(self, body: int) -> int:
        """The body whose frame ``body``'s entity pose is in: the mount for the plate,
        else the world (0): the entities above it are the identity."""
        return int(self.model.body_parentid[body]) if self.model.body(body).name == "wall" else 0

    def body_path(self, body: int, ghost: bool = False) -> str:
        """A body's entity: ``world/<side>/link/<body>`` in an arm
        (``world/<side>/ghost/<body>``: its ghost's), ``PLATE_PATHS`` for the plate's,
        ``world/fixed/<body>`` for the rest (``body_<id>`` when unnamed).

        Raises:
          ValueError: ``ghost`` for a body no ghost draws (``ghost_bodies``).
        """
        place = self.places[body]
        if ghost and body not in self.ghost_bodies(place):
            raise ValueError(f"body {body} ({self.model.body(body).name!r}) has no ghost")
        name = _part(self.model.body(body).name or f"body_{body}")
        if place in ("master", "slave"):
            return f"world/{place}/{'ghost' if ghost else 'link'}/{name}"
        if place == "wall_mount":
            return PLATE_PATHS[self.model.body(body).name]
        return f"world/fixed/{name}"

    def geom_path(self, geom: int, ghost: bool = False) -> str:
        """A geom's entity, below its body's (``body_path``; ``geom_<id>`` when unnamed)."""
        name = self.model.geom(geom).name or f"geom_{geom}"
        return f"{self.body_path(int(self.model.geom_bodyid[geom]), ghost)}/{_part(name)}"

    def paths(self) -> list[str]:
        """Every entity the bodies and the geoms the video draws make, the ghosts' after."""
        m, drawn = self.model, drawn_geoms(self.model)
        ghosts = [b for side in ("master", "slave") for b in self.ghost_bodies(side)]
        return [*(self.body_path(b) for b in range(1, m.nbody)),
                *(self.geom_path(g) for g in drawn),
                *(self.body_path(b, ghost=True) for b in ghosts),
                *(self.geom_path(g, ghost=True) for g in drawn
                  if int(m.geom_bodyid[g]) in ghosts)]


_G = mujoco.mjtGeom
_SHAPES = frozenset(int(g) for g in (_G.mjGEOM_MESH, _G.mjGEOM_BOX, _G.mjGEOM_CAPSULE,
                                     _G.mjGEOM_CYLINDER, _G.mjGEOM_SPHERE, _G.mjGEOM_ELLIPSOID))


def drawn_geoms(model: mujoco.MjModel) -> list[int]:
    """The geoms the video draws: those of the groups MuJoCo's default ``MjvOption``
    shows (0-2; OpenArm's collision meshes are group 3) of a shape the recording has
    (planes, height fields and SDFs are not drawn)."""
    shown = np.asarray(mujoco.MjvOption().geomgroup)
    return [g for g in range(model.ngeom)
            if shown[model.geom_group[g]] and int(model.geom_type[g]) in _SHAPES]


def jointed_entity_paths(scene: Scene, video: bool = False, plant=None) -> list[str]:
    """Every entity path the recording of a run of ``scene`` holds (``plant``: its
    ``ArmPlant``, built when None)."""
    if plant is None:
        from mj_teleop.simulate_jointed import arm_plant

        plant = arm_plant(scene)
    paths = [signal_path(c) for c in COLUMNS[1:] if c not in PER_JOINT]
    task = scene.arms.task
    wide = Widths(plant.n_m, plant.n, len(scene.arms.task_axes)) if task else (plant.n,)
    paths += [joint_path(c, i) for c in PER_JOINT
              for i in range(column_shape(c, 1, wide)[1])]
    paths += [axis_path(c, a) for c in CARTESIAN for a in AXES]
    if task:  # the packets' columns one an axis, and the task columns
        axes = _task_axes(scene)
        paths = [p for p in paths if not any(p.startswith(f"signals/{GROUPS[c]}/{c}/")
                                             for c in _PER_AXIS)]
        paths += [axis_path(c, a) for c in _PER_AXIS for a in axes]
        paths += [axis_path(c, a) if c not in _TASK_SCALARS else _signal_path(c)
                  for c in TASK_COLUMNS for a in (axes if c not in _TASK_SCALARS else "-")]
    paths += ["world", "world/master", "world/slave", *WorldLayout.of(plant, task).paths(),
              *(TOOL_GHOSTS if task else ()), "world/operator_force", "world/contact_force",
              "scene"]
    if video:
        paths.append("video")
    return paths


def _shade(rgb: tuple[int, int, int], i: int, n: int) -> tuple[int, int, int]:
    """Joint (or axis) ``i`` of ``n``: the side's colour, lighter for later ones."""
    a = 0.6 * i / max(n - 1, 1)
    return tuple(int(round(c + (255 - c) * a)) for c in rgb)


def log_signals(rec, traj: Trajectory, t: np.ndarray, scene: Scene | None = None) -> None:
    """Every column as scalar series on ``sim_time``: per joint, per axis, or one (a
    task-space run's packets and laws one a task axis, ``scene.arms.task_axes``, and its
    task columns)."""
    import rerun as rr

    index = [rr.TimeColumn(TIMELINE, duration=t)]
    task = "y_m" in traj.columns
    axes = _task_axes(scene) if task else ()
    for c in (*COLUMNS[1:], *ARM_COLUMNS, *(TASK_COLUMNS if task else ())):
        values = np.asarray(traj[c], dtype=np.float64)
        width = 1.0 if c.endswith("_T") or "hat" in c else 2.0
        if task and (c in _PER_AXIS or (c in TASK_COLUMNS and c not in _TASK_SCALARS)):
            series = [(axis_path(c, a), f"{c} {a}", _shade(_colour(c), i, len(axes)),
                       values[:, i]) for i, a in enumerate(axes)]
        elif c in PER_JOINT or c in CARTESIAN:
            parts = [f"j{i}" for i in range(values.shape[1])] if c in PER_JOINT else AXES
            series = [(joint_path(c, i) if c in PER_JOINT else axis_path(c, p),
                       f"{c} {p}", _shade(_colour(c), i, len(parts)), values[:, i])
                      for i, p in enumerate(parts)]
        else:
            series = [(_signal_path(c), c, _colour(c), values)]
        for entity, name, colour, column in series:
            rec.log(entity, rr.SeriesLines(colors=[colour], names=[name], widths=[width]),
                    static=True)
            rec.send_columns(entity, indexes=index,
                             columns=rr.Scalars.columns(scalars=np.ascontiguousarray(column)))


class Playback(NamedTuple):
    """A run played back in its scene's ``ArmPlant`` (``world_poses``): every body's world
    pose a tick, at the run's joints and at the delayed ones, and where the wall's force
    acts.  Positions (ticks, nbody, 3) in m, orientations (ticks, nbody, 4) MuJoCo's
    w, x, y, z."""

    #: The plant played back in (its model names the bodies).
    plant: object
    #: The arms at each tick's x_m, x_s and the plate at wall_x.
    xpos: np.ndarray
    xquat: np.ndarray
    #: The wall's force's point (ticks, 3): the contact's force-weighted mean point
    #: (``ArmPlant.contact_point``) in contact, else the slave's tip.
    contact: np.ndarray
    #: The ghosts' pass: the master at x_s_T (what it receives of the slave: the
    #: master's coordinates are the plant's logical ones), the slave at x_m_T.
    ghost_xpos: np.ndarray
    ghost_xquat: np.ndarray
    #: A task-space run's ghost tool points (ticks, 2, 3), at the slave and at the
    #: master (``render.jointed.tool_ghosts``); None for joint coupling.
    tool_ghosts: np.ndarray | None = None


def world_poses(traj: Trajectory, scene: Scene, plant=None) -> Playback:
    """Playback of ``traj`` in the scene's ``ArmPlant`` (``plant``; built when None): two
    passes a tick: ``ArmPlant.set_pose`` at the tick's x_m, x_s and wall_x, and the
    kinematics at x_s_T, x_m_T and wall_x for the ghosts (``Playback``).

    Raises:
      ValueError: ``traj`` lacks the arms' columns (``trajectory.ARM_COLUMNS``).
    """
    missing = [c for c in ARM_COLUMNS if c not in traj.columns]
    if missing:
        raise ValueError(f"the trajectory lacks the column(s) {', '.join(missing)} of a run "
                         "of arms with many joints: run the scene again")
    if plant is None:
        from mj_teleop.simulate_jointed import arm_plant

        plant = arm_plant(scene)
    m, d = plant.model, plant.data
    n = len(traj)
    xpos, xquat = np.empty((n, m.nbody, 3)), np.empty((n, m.nbody, 4))
    ghost_xpos, ghost_xquat = np.empty_like(xpos), np.empty_like(xquat)
    contact = np.array(traj["tip_s"], dtype=np.float64)
    x_m, x_s = np.asarray(traj["x_m"]), np.asarray(traj["x_s"])
    x_m_T, x_s_T = np.asarray(traj["x_m_T"]), np.asarray(traj["x_s_T"])
    wall_x, touching = np.asarray(traj["wall_x"]), np.asarray(traj["contact"])
    for k in range(n):
        plant.set_pose(x_m[k], x_s[k], float(wall_x[k]))
        xpos[k], xquat[k] = d.xpos, d.xquat
        if touching[k]:
            point = plant.contact_point()
            if point is not None:
                contact[k] = point[0]
    if "y_m" in traj.columns:  # task space: the ghosts are tool points, not arms
        from mj_teleop.render.jointed import tool_ghosts

        points = np.stack([tool_ghosts(traj, scene, k) for k in range(n)]) if n else (
            np.zeros((0, 2, 3)))
        return Playback(plant, xpos, xquat, contact, xpos, xquat, points)
    # the ghosts' poses need no contact: the joints and the plate set, then kinematics
    g = mujoco.MjData(m)
    for k in range(n):
        g.qpos[plant.q_m] = plant.signs * x_s_T[k]
        g.qpos[plant.q_s] = x_m_T[k]
        g.qpos[plant.wall_q] = wall_x[k]
        mujoco.mj_kinematics(m, g)
        ghost_xpos[k], ghost_xquat[k] = g.xpos, g.xquat
    return Playback(plant, xpos, xquat, contact, ghost_xpos, ghost_xquat)


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's w, x, y, z quaternions (..., 4) as rerun's x, y, z, w."""
    return np.ascontiguousarray(np.asarray(wxyz)[..., [1, 2, 3, 0]])


def geom_rgba(model: mujoco.MjModel, geom: int) -> tuple[int, int, int, int]:
    """The colour MuJoCo draws a geom in (0-255): its material's when it has one and
    its own rgba is the default (0.5, 0.5, 0.5, 1), else its rgba."""
    rgba = model.geom_rgba[geom]
    mat = int(model.geom_matid[geom])
    if mat >= 0 and np.array_equal(rgba, np.array([0.5, 0.5, 0.5, 1.0], dtype=rgba.dtype)):
        rgba = model.mat_rgba[mat]
    return tuple(int(round(255 * float(c))) for c in rgba)


def _shape(model: mujoco.MjModel, geom: int, ghost: tuple[int, int, int] | None = None):
    """The rerun archetype of a geom, in the geom's frame (``ghost``: the colour of its
    ghost, the other arm's, at ``recording.GHOST_OPACITY``, as the single-link pair's
    ghost and the video's)."""
    import rerun as rr
    import trimesh

    kind = mujoco.mjtGeom(int(model.geom_type[geom]))
    size, colour = model.geom_size[geom], geom_rgba(model, geom)
    if ghost is not None:
        colour = (*ghost, GHOST_OPACITY)
    solid = rr.components.FillMode.Solid
    if kind == _G.mjGEOM_MESH:
        mesh = int(model.geom_dataid[geom])
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        verts, faces = model.mesh_vert[v0:v0 + nv], model.mesh_face[f0:f0 + nf]
        normals = trimesh.Trimesh(verts, faces, process=False).vertex_normals
        return rr.Mesh3D(vertex_positions=verts, triangle_indices=faces,
                         vertex_normals=np.asarray(normals), albedo_factor=colour)
    if kind == _G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode=solid)
    if kind == _G.mjGEOM_CAPSULE:  # rerun's runs from 0 to +length along z; MuJoCo's ±h
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                             translations=[[0.0, 0.0, -size[1]]], colors=[colour],
                             fill_mode=solid)
    if kind == _G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[colour],
                              fill_mode=solid)
    half = [size[0]] * 3 if kind == _G.mjGEOM_SPHERE else size
    return rr.Ellipsoids3D(half_sizes=[half], colors=[colour], fill_mode=solid)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of (..., 4) w, x, y, z quaternions."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw],
                    axis=-1)


def _in_frame(pos: np.ndarray, quat: np.ndarray, frame_pos: np.ndarray,
              frame_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses (ticks, 3), (ticks, 4) as poses in the frames (ticks, 3), (ticks, 4)."""
    inverse = frame_quat * np.array([1.0, -1.0, -1.0, -1.0])
    offset = np.concatenate([np.zeros((len(pos), 1)), pos - frame_pos], axis=1)
    return _quat_mul(_quat_mul(inverse, offset), frame_quat)[:, 1:], _quat_mul(inverse, quat)


def _log_pose(rec, entity: str, pos: np.ndarray, quat: np.ndarray, fixed: bool,
              index: list) -> None:
    """A body's pose (ticks, 3), (ticks, 4; w, x, y, z): static when ``fixed``, else a tick."""
    import rerun as rr

    if fixed:
        rec.log(entity, rr.Transform3D(translation=pos[0], quaternion=_xyzw(quat[0])),
                static=True)
    else:
        rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(
            translation=np.ascontiguousarray(pos), quaternion=_xyzw(quat)))


def log_world(rec, traj: Trajectory, poses: Playback, t: np.ndarray) -> None:
    """The bodies' poses, their geoms, the ghosts and the two force arrows
    (``world_poses``' output), where ``WorldLayout`` puts them."""
    import rerun as rr

    from mj_teleop.render.jointed import ARROW_M_PER_N, ARROW_WIDTH, HAND_RGBA, WALL_RGBA

    m = poses.plant.model
    layout = WorldLayout.of(poses.plant, poses.tool_ghosts is not None)
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for side in ("master", "slave"):  # the arms' bodies are posed in the world's frame
        rec.log(f"world/{side}", rr.Transform3D(translation=[0.0, 0.0, 0.0],
                                                quaternion=[0.0, 0.0, 0.0, 1.0]), static=True)
    for b in range(1, m.nbody):
        pos, quat = poses.xpos[:, b], poses.xquat[:, b]
        parent = layout.frame(b)
        if parent:
            pos, quat = _in_frame(pos, quat, poses.xpos[:, parent], poses.xquat[:, parent])
        _log_pose(rec, layout.body_path(b), pos, quat, m.body_weldid[b] == 0, index)
    ghosts = {b for side in ("master", "slave") for b in layout.ghost_bodies(side)}
    for b in sorted(ghosts):
        _log_pose(rec, layout.body_path(b, ghost=True), poses.ghost_xpos[:, b],
                  poses.ghost_xquat[:, b], False, index)
    for g in drawn_geoms(m):
        for ghost in (False, True) if int(m.geom_bodyid[g]) in ghosts else (False,):
            entity = layout.geom_path(g, ghost)
            rec.log(entity, rr.Transform3D(translation=m.geom_pos[g],
                                           quaternion=_xyzw(m.geom_quat[g])), static=True)
            side = layout.places[int(m.geom_bodyid[g])]
            rec.log(entity, _shape(m, g, (_ORANGE if side == "master" else _BLUE)
                                   if ghost else None), static=True)
    if poses.tool_ghosts is not None:  # task space: the tool points the packets hold
        from mj_teleop.render.jointed import TOOL_GHOST_RADIUS

        for j, (entity, colour) in enumerate(zip(TOOL_GHOSTS, (_BLUE, _ORANGE), strict=True)):
            rec.log(entity, rr.Points3D.from_fields(
                colors=[(*colour, GHOST_OPACITY)], radii=[TOOL_GHOST_RADIUS]), static=True)
            rec.send_columns(entity, indexes=index, columns=rr.Points3D.columns(
                positions=np.ascontiguousarray(poses.tool_ghosts[:, j], dtype=np.float64)))
    touching = np.asarray(traj["contact"], dtype=bool)[:, None]
    for entity, rgba, origins, vectors in (
            ("world/operator_force", HAND_RGBA, traj["tip_m"], traj["f_tip_h"]),
            ("world/contact_force", WALL_RGBA, poses.contact,
             np.where(touching, -np.asarray(traj["f_tip_e"]), 0.0))):
        colour = tuple(int(round(255 * c)) for c in rgba)
        rec.log(entity, rr.Arrows3D.from_fields(colors=[colour], radii=[0.5 * ARROW_WIDTH]),
                static=True)
        rec.send_columns(entity, indexes=index, columns=rr.Arrows3D.columns(
            vectors=ARROW_M_PER_N * np.asarray(vectors, dtype=np.float64),
            origins=np.ascontiguousarray(origins, dtype=np.float64)))


def blueprint(video: bool = False):
    """``recording.blueprint``'s views, each plot a line a joint (or axis), and after
    them the tip forces beside the plots and the compensation and the tips as tabs."""
    return recording.blueprint(
        video, contents=lambda c: f"signals/{GROUPS[c]}/{c}/**",
        extra_plots=(("tip forces", "tip_force"),),
        extra_tabs=(("compensation", "compensation"), ("tips", "tip_position")))
