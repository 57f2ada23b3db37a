"""The rerun recording of a run of arms with many joints (issue 19): every joint's
signals, both whole arms in 3D, the force arrows.

``recording.write_rrd`` writes it for a scene whose ``arms.model`` is not
``single``, in the same file layout as the single-link pair (one
``sim_time`` timeline in seconds, whole columns through ``send_columns``, the
scene text and the optional video), every tick kept.  The world is playback,
as in the video (``render/jointed.py``): each kept tick's joints and plate are
put into the scene's ``ArmPlant`` (``set_pose``) and MuJoCo's body poses are
logged, each body one ``send_columns`` call; the geoms the video draws are
logged once, static, in their bodies' frames.  A tick costs one ``mj_forward``
and, in contact, the contact point: 36 µs a tick on planar2 (0.44 s for the 12 s of
``planar2_wall``), about 70 µs on OpenArm, so no tick is dropped.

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
    world/bodies/<body>        each body of the model but the world: its pose
                               (xpos, xquat) a tick, static for bodies fixed to the
                               world (the bases, ``wall_mount``); ``wall`` is the
                               plate, sliding by wall_x along the wall's normal
    world/bodies/<body>/<geom> each geom the video draws (``drawn_geoms``): its pose
                               in the body and its shape (Mesh3D, Boxes3D,
                               Capsules3D, Cylinders3D, Ellipsoids3D), static, in
                               MuJoCo's colour
    world/operator_force       f_tip_h at the master's tip (Arrows3D, ARROW_M_PER_N)
    world/contact_force        the wall's force on the slave, -f_tip_e, at the
                               contact's force-weighted mean point (the slave's tip
                               when the pose at rest shows no contact); zero out of
                               contact, as in the video
    scene, video               as for the single-link pair
"""

from __future__ import annotations

import mujoco
import numpy as np

from mj_teleop.recording import GROUPS as SINGLE_GROUPS
from mj_teleop.recording import TIMELINE, _colour, signal_path
from mj_teleop.scene import Scene
from mj_teleop.trajectory import ARM_COLUMNS, AXES, COLUMNS, JOINT_COLUMNS, Trajectory

__all__ = ["CARTESIAN", "GROUPS", "PER_JOINT", "axis_path", "blueprint", "body_path",
           "drawn_geoms", "geom_path", "geom_rgba", "joint_path", "jointed_entity_paths",
           "log_signals", "log_world", "world_poses"]

#: The per-joint columns ((ticks, n)) and the Cartesian ones ((ticks, 3), world frame).
PER_JOINT: tuple[str, ...] = (*JOINT_COLUMNS, "h_m", "h_s")
CARTESIAN: tuple[str, ...] = tuple(c for c in ARM_COLUMNS if c not in PER_JOINT)

#: Which plot group each column is logged under (the single-link pair's, and more).
GROUPS: dict[str, str] = {**SINGLE_GROUPS, "h_m": "compensation", "h_s": "compensation",
                          "tip_m": "tip_position", "tip_s": "tip_position",
                          "f_tip_h": "tip_force", "f_tip_e": "tip_force"}


def joint_path(column: str, joint: int) -> str:
    """Joint ``joint``'s series of a per-joint column, e.g. ``signals/force/f_e_hat/j0``."""
    return f"signals/{GROUPS[column]}/{column}/j{joint}"


def axis_path(column: str, axis: str) -> str:
    """An axis's series of a Cartesian column, e.g. ``signals/tip_force/f_tip_e/z``."""
    return f"signals/{GROUPS[column]}/{column}/{axis}"


def body_path(model: mujoco.MjModel, body: int) -> str:
    """``world/bodies/<name>`` of a body (``body_<id>`` when unnamed)."""
    import rerun as rr

    return f"world/bodies/{rr.escape_entity_path_part(model.body(body).name or f'body_{body}')}"


def geom_path(model: mujoco.MjModel, geom: int) -> str:
    """``world/bodies/<body>/<geom>`` of a geom (``geom_<id>`` when unnamed)."""
    import rerun as rr

    name = model.geom(geom).name or f"geom_{geom}"
    return f"{body_path(model, int(model.geom_bodyid[geom]))}/{rr.escape_entity_path_part(name)}"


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
    m = plant.model
    paths = [signal_path(c) for c in COLUMNS[1:] if c not in PER_JOINT]
    paths += [joint_path(c, i) for c in PER_JOINT for i in range(plant.n)]
    paths += [axis_path(c, a) for c in CARTESIAN for a in AXES]
    paths += ["world", *(body_path(m, b) for b in range(1, m.nbody)),
              *(geom_path(m, g) for g in drawn_geoms(m)),
              "world/operator_force", "world/contact_force", "scene"]
    if video:
        paths.append("video")
    return paths


def _shade(rgb: tuple[int, int, int], i: int, n: int) -> tuple[int, int, int]:
    """Joint (or axis) ``i`` of ``n``: the side's colour, lighter for later ones."""
    a = 0.6 * i / max(n - 1, 1)
    return tuple(int(round(c + (255 - c) * a)) for c in rgb)


def log_signals(rec, traj: Trajectory, t: np.ndarray) -> None:
    """Every column as scalar series on ``sim_time``: per joint, per axis, or one."""
    import rerun as rr

    index = [rr.TimeColumn(TIMELINE, duration=t)]
    for c in (*COLUMNS[1:], *ARM_COLUMNS):
        values = np.asarray(traj[c], dtype=np.float64)
        width = 1.0 if c.endswith("_T") or "hat" in c else 2.0
        if c in PER_JOINT or c in CARTESIAN:
            parts = [f"j{i}" for i in range(values.shape[1])] if c in PER_JOINT else AXES
            series = [(joint_path(c, i) if c in PER_JOINT else axis_path(c, p),
                       f"{c} {p}", _shade(_colour(c), i, len(parts)), values[:, i])
                      for i, p in enumerate(parts)]
        else:
            series = [(signal_path(c), c, _colour(c), values)]
        for entity, name, colour, column in series:
            rec.log(entity, rr.SeriesLines(colors=[colour], names=[name], widths=[width]),
                    static=True)
            rec.send_columns(entity, indexes=index,
                             columns=rr.Scalars.columns(scalars=np.ascontiguousarray(column)))


def world_poses(traj: Trajectory, scene: Scene, plant=None) -> tuple:
    """Playback of ``traj`` in the scene's ``ArmPlant``: ``(plant, xpos, xquat,
    contact)``, every body's world position (ticks, nbody, 3) and orientation (ticks,
    nbody, 4; MuJoCo's w, x, y, z) with the arms at each tick's x_m, x_s and the plate
    at wall_x (``ArmPlant.set_pose``), and where the wall's force acts (ticks, 3): the
    contact's force-weighted mean point (``ArmPlant.contact_point``) on the ticks in
    contact, else the slave's tip.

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
    contact = np.array(traj["tip_s"], dtype=np.float64)
    x_m, x_s = np.asarray(traj["x_m"]), np.asarray(traj["x_s"])
    wall_x, touching = np.asarray(traj["wall_x"]), np.asarray(traj["contact"])
    for k in range(n):
        plant.set_pose(x_m[k], x_s[k], float(wall_x[k]))
        xpos[k], xquat[k] = d.xpos, d.xquat
        if touching[k]:
            point = plant.contact_point()
            if point is not None:
                contact[k] = point[0]
    return plant, xpos, xquat, contact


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


def _shape(model: mujoco.MjModel, geom: int):
    """The rerun archetype of a geom, in the geom's frame."""
    import rerun as rr
    import trimesh

    kind = mujoco.mjtGeom(int(model.geom_type[geom]))
    size, colour = model.geom_size[geom], geom_rgba(model, geom)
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


def log_world(rec, traj: Trajectory, poses: tuple, t: np.ndarray) -> None:
    """The bodies' poses, their geoms and the two force arrows (``world_poses``' output)."""
    import rerun as rr

    from mj_teleop.render.jointed import ARROW_M_PER_N, ARROW_WIDTH, HAND_RGBA, WALL_RGBA

    plant, xpos, xquat, contact = poses
    m = plant.model
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for b in range(1, m.nbody):
        entity = body_path(m, b)
        if m.body_weldid[b] == 0:  # fixed to the world
            rec.log(entity, rr.Transform3D(translation=xpos[0, b], quaternion=_xyzw(xquat[0, b])),
                    static=True)
        else:
            rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(
                translation=np.ascontiguousarray(xpos[:, b]), quaternion=_xyzw(xquat[:, b])))
    for g in drawn_geoms(m):
        entity = geom_path(m, g)
        rec.log(entity, rr.Transform3D(translation=m.geom_pos[g],
                                       quaternion=_xyzw(m.geom_quat[g])), static=True)
        rec.log(entity, _shape(m, g), static=True)
    touching = np.asarray(traj["contact"], dtype=bool)[:, None]
    for entity, rgba, origins, vectors in (
            ("world/operator_force", HAND_RGBA, traj["tip_m"], traj["f_tip_h"]),
            ("world/contact_force", WALL_RGBA, contact,
             np.where(touching, -np.asarray(traj["f_tip_e"]), 0.0))):
        colour = tuple(int(round(255 * c)) for c in rgba)
        rec.log(entity, rr.Arrows3D.from_fields(colors=[colour], radii=[0.5 * ARROW_WIDTH]),
                static=True)
        rec.send_columns(entity, indexes=index, columns=rr.Arrows3D.columns(
            vectors=ARROW_M_PER_N * np.asarray(vectors, dtype=np.float64),
            origins=np.ascontiguousarray(origins, dtype=np.float64)))


def blueprint(video: bool = False):
    """Opens on the 3D view; position tracking, force reflection, force estimation and
    the tip forces beside it, a line a joint (or axis)."""
    import rerun.blueprint as rrb

    def paths(*columns: str) -> list[str]:
        return [f"signals/{GROUPS[c]}/{c}/**" for c in columns]

    left = [rrb.Spatial3DView(name="arms", origin="world")]
    if video:
        left.append(rrb.Spatial2DView(name="video", origin="video"))
    plots = [
        rrb.TimeSeriesView(name="position tracking",
                           contents=paths("x_m", "x_s", "x_m_T", "x_s_T")),
        rrb.TimeSeriesView(name="force reflection", contents=paths("f_h", "f_e")),
        rrb.TimeSeriesView(name="force estimation",
                           contents=paths("f_h", "f_h_hat", "f_e", "f_e_hat")),
        rrb.TimeSeriesView(name="tip forces", origin="signals/tip_force"),
    ]
    rest = rrb.Tabs(*(rrb.TimeSeriesView(name=name, origin=f"signals/{group}") for name, group in (
        ("velocity", "velocity"), ("control", "control"), ("compensation", "compensation"),
        ("sliding variables", "sliding"), ("tips", "tip_position"), ("wall", "wall"),
        ("channel", "channel"), ("channel energy", "energy"))),
        rrb.TextDocumentView(name="scene", origin="scene"))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left), rrb.Vertical(*plots, rest)),
        collapse_panels=True,
    )
