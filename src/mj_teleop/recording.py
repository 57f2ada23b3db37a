"""A rerun recording (``.rrd``) of a run: every signal, the 3D scene, the video.

Compute first, then present (STYLE.md §4): everything is logged from a
finished ``Trajectory`` as whole columns (``send_columns``), one call per
entity, on a ``sim_time`` timeline in seconds; every tick is kept.

Entities:

    signals/<group>/<column>   each column of trajectory.npz as a scalar series
                               (groups: position, velocity, control, force,
                               sliding, wall, channel: the delay each side's
                               sample had and whether the tick got a new packet)
    signals/energy/channel_energy   the channel energy E_k (J): the trajectory's
                               ``channel_energy`` column (``metrics.channel_energy``)
    world/master, world/slave  the arms' bases (static); .../link the link mesh
                               rotating about z by x_m / x_s; .../ghost the
                               delayed counterpart (x_s^T on the master's base,
                               x_m^T on the slave's), translucent
    world/wall_mount/plate     the wall plate (a box), sliding by wall_x
    world/contact_force        the force f_e / link_length on the slave's tip
    scene                      the resolved scene TOML (a text document)
    video                      the MP4, if one was made, in step with sim_time

A scene of arms with many joints (``arms.model`` other than ``single``) is
recorded by ``recording_jointed`` in the same file, the same world and blueprint:
its entities (every joint's series, the whole arms' bodies and geoms under
``world/<side>/link`` and ``.../ghost``, the force arrows) are listed there.

Nothing is sent anywhere: the stream's only sink is the file (no viewer is
spawned, no port is opened).  Rerun's usage analytics live in its viewer,
which this never starts.  The file is written under a temporary name in the
target folder and renamed when complete.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from mj_teleop.files import atomic_output
from mj_teleop.scene import Scene
from mj_teleop.trajectory import COLUMNS, Trajectory

__all__ = ["blueprint", "entity_paths", "link_mesh", "signal_path", "write_rrd"]

TIMELINE = "sim_time"

#: Which plot group each trajectory column is logged under.
GROUPS: dict[str, str] = {
    "x_m": "position", "x_s": "position", "x_m_T": "position", "x_s_T": "position",
    "v_m": "velocity", "v_s": "velocity", "v_m_T": "velocity", "v_s_T": "velocity",
    "u_m": "control", "u_s": "control",
    "f_h": "force", "f_h_hat": "force", "f_e": "force", "f_e_hat": "force",
    "f_h_hat_T": "force", "f_e_hat_T": "force",
    "s_m": "sliding", "s_s": "sliding",
    "wall_x": "wall", "contact": "wall", "channel_energy": "energy",
    "delay_m2s": "channel", "delay_s2m": "channel", "fresh_m2s": "channel",
    "fresh_s2m": "channel",
}

_BLUE, _ORANGE = (51, 115, 204), (217, 102, 38)
_COLOURS = {"_m": _BLUE, "_s": _ORANGE, "f_h": _BLUE, "f_e": _ORANGE}


#: The channel energy E_k (J): the trajectory's ``channel_energy`` column.
ENERGY_PATH = "signals/energy/channel_energy"
#: A ghost's alpha (0-255): the delayed counterpart, translucent.
GHOST_OPACITY = 90


def signal_path(column: str) -> str:
    """The entity path of a trajectory column, e.g. ``signals/force/f_e_hat``."""
    return f"signals/{GROUPS[column]}/{column}"


def entity_paths(video: bool = False, scene: Scene | None = None) -> list[str]:
    """Every entity path a recording holds (the tests read these back from the file):
    the single-link pair's, or with a ``scene`` of arms with many joints, theirs
    (``recording_jointed.jointed_entity_paths``)."""
    if scene is not None and scene.arms.jointed:
        from mj_teleop.recording_jointed import jointed_entity_paths

        return jointed_entity_paths(scene, video)
    paths = [signal_path(c) for c in COLUMNS if c != "t"]  # ENERGY_PATH among them
    paths += ["world/master", "world/master/link", "world/master/ghost",
              "world/slave", "world/slave/link", "world/slave/ghost",
              "world/wall_mount", "world/wall_mount/plate", "world/contact_force", "scene"]
    if video:
        paths.append("video")
    return paths


def write_rrd(traj: Trajectory, scene: Scene, path: str | Path,
              video: str | Path | None = None) -> Path:
    """Write the recording of ``traj`` to ``path`` (temp file, then rename).

    Args:
      traj: the run.
      scene: the scene that made it (for the model's geometry and the caption).
      video: an MP4 of the same run (``render.write_video``) to embed, or None.

    A scene of arms with many joints is recorded by ``recording_jointed`` (its
    world is played back through the scene's ``ArmPlant`` before the file is opened).
    """
    import rerun as rr

    path = Path(path)
    jointed = scene.arms.jointed
    if jointed:
        from mj_teleop import recording_jointed

        poses = recording_jointed.world_poses(traj, scene)
    with atomic_output(path, suffix=".rrd") as tmp:
        rec = rr.RecordingStream("mj_teleop", recording_id=f"{scene.name}",
                                 send_properties=False)
        rec.save(str(tmp), default_blueprint=(recording_jointed.blueprint(video is not None)
                                              if jointed else blueprint(video is not None)))
        t = np.asarray(traj["t"], dtype=np.float64)
        if jointed:
            recording_jointed.log_signals(rec, traj, t, scene)
            recording_jointed.log_world(rec, traj, poses, t)
        else:
            _log_signals(rec, traj, t)
            _log_world(rec, traj, scene, t)
        rec.log("scene", rr.TextDocument(_scene_text(traj, scene),
                                         media_type=rr.MediaType.MARKDOWN), static=True)
        if video is not None:
            _log_video(rec, Path(video))
        rec.flush()
        rec.disconnect()
    return path


def _colour(column: str) -> tuple[int, int, int]:
    for key in ("f_h", "f_e"):
        if column.startswith(key):
            return _COLOURS[key]
    return _BLUE if "_m" in column else _ORANGE if "_s" in column else (90, 90, 90)


def _log_signals(rec, traj: Trajectory, t: np.ndarray) -> None:
    import rerun as rr

    index = [rr.TimeColumn(TIMELINE, duration=t)]
    for c in COLUMNS:
        if c == "t":
            continue
        entity = signal_path(c)
        delayed = c.endswith("_T")
        rec.log(entity, rr.SeriesLines(colors=[_colour(c)], names=[c],
                                       widths=[1.0 if delayed or "hat" in c else 2.0]),
                static=True)
        rec.send_columns(entity, indexes=index,
                         columns=rr.Scalars.columns(
                             scalars=np.asarray(traj[c], dtype=np.float64)))


def _z_quaternions(angle: np.ndarray) -> np.ndarray:
    """Rotations about +z by ``angle`` as rerun's xyzw quaternions, one row per tick."""
    q = np.zeros((len(angle), 4))
    q[:, 2] = np.sin(0.5 * angle)
    q[:, 3] = np.cos(0.5 * angle)
    return q


def link_mesh(link_length: float):
    """models/meshes/link.stl scaled along x to ``link_length``, as plant.py scales it."""
    import trimesh

    from mj_teleop._resources import models_dir
    from mj_teleop.plant import MESH_LENGTH

    mesh = trimesh.load(str(models_dir() / "meshes" / "link.stl"), force="mesh")
    mesh.apply_scale([link_length / MESH_LENGTH, 1.0, 1.0])
    return mesh


def _log_world(rec, traj: Trajectory, scene: Scene, t: np.ndarray) -> None:
    import mujoco
    import rerun as rr

    from mj_teleop.plant import TIP_RADIUS, Plant
    from mj_teleop.render import ARROW_M_PER_N
    from mj_teleop.scene.blocks import plant_params

    plant = Plant(plant_params(scene))
    m = plant.model
    ell = scene.plant.link_length
    mesh = link_mesh(ell)
    verts, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    normals = np.asarray(mesh.vertex_normals)
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for side, own, other, rgb, other_rgb in (("master", "x_m", "x_s_T", _BLUE, _ORANGE),
                                             ("slave", "x_s", "x_m_T", _ORANGE, _BLUE)):
        base = m.body(f"{side}_base").pos
        rec.log(f"world/{side}", rr.Transform3D(translation=base), static=True)
        for child, column, colour in (("link", own, (*rgb, 255)),
                                      ("ghost", other, (*other_rgb, GHOST_OPACITY))):
            entity = f"world/{side}/{child}"
            rec.log(entity, rr.Mesh3D(vertex_positions=verts, triangle_indices=faces,
                                      vertex_normals=normals, albedo_factor=colour), static=True)
            rec.send_columns(entity, indexes=index,
                             columns=rr.Transform3D.columns(
                                 quaternion=_z_quaternions(np.asarray(traj[column]))))
    # The wall: the mount's pose (set from [wall] angle), the plate sliding along its x.
    mount = plant.body_mount
    wxyz = m.body_quat[mount]
    rec.log("world/wall_mount", rr.Transform3D(translation=m.body_pos[mount],
                                               quaternion=[*wxyz[1:], wxyz[0]]), static=True)
    plate = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall_plate")
    rec.log("world/wall_mount/plate",
            rr.Boxes3D(half_sizes=[m.geom_size[plate]],
                       colors=[(115, 179, 115, 255 if scene.wall.enabled else 0)],
                       fill_mode=rr.components.FillMode.Solid), static=True)
    wall_x = np.asarray(traj["wall_x"])
    rec.send_columns("world/wall_mount/plate", indexes=index,
                     columns=rr.Transform3D.columns(
                         translation=np.column_stack([wall_x, np.zeros_like(wall_x),
                                                      np.zeros_like(wall_x)])))
    # The contact force on the slave's tip: f_e / link_length along the wall normal,
    # pushing the tip back (-x of the mount), tail at the tip.
    normal = plant.wall_normal
    tip = plant.tip_at("slave", np.asarray(traj["x_s"]))
    force = np.maximum(np.asarray(traj["f_e"]) / ell, 0.0)
    vectors = -ARROW_M_PER_N * force[:, None] * normal[None, :]
    origins = tip - TIP_RADIUS * normal[None, :]
    rec.log("world/contact_force", rr.Arrows3D.from_fields(colors=[(217, 26, 166)],
                                                            radii=[0.0015]), static=True)
    rec.send_columns("world/contact_force", indexes=index,
                     columns=rr.Arrows3D.columns(vectors=vectors, origins=origins))


def _scene_text(traj: Trajectory, scene: Scene) -> str:
    from mj_teleop.scene import to_toml

    toml = traj.scene_toml or to_toml(scene)
    return f"# Scene `{scene.name}`\n\n```toml\n{toml}\n```\n"


def _log_video(rec, video: Path) -> None:
    import rerun as rr

    asset = rr.AssetVideo(path=video)
    rec.log("video", asset, static=True)
    ts = asset.read_frame_timestamps_nanos()
    # The video's time 0 is sim time 0 and its frames are k / fps (render.frame_times).
    seconds = ts.astype(np.float64) * 1e-9
    rec.send_columns("video", indexes=[rr.TimeColumn(TIMELINE, duration=seconds)],
                     columns=rr.VideoFrameReference.columns_nanos(ts))


def blueprint(video: bool = False, contents: Callable[[str], str] = signal_path,
              extra_plots: Sequence[tuple[str, str]] = (),
              extra_tabs: Sequence[tuple[str, str]] = ()):
    """Opens on the 3D view (and the video); position tracking, force reflection and force
    estimation beside it, the other groups as tabs.  The recording of arms with many
    joints (``recording_jointed.blueprint``) has the same views in the same places.

    Args:
      video: whether the recording holds the video.
      contents: what a plot shows of a column (default ``signal_path``: its one series;
        ``signals/<group>/<column>/**`` shows a line a joint).
      extra_plots: ``(name, group)``: a plot of ``signals/<group>`` each, after the three.
      extra_tabs: ``(name, group)``: a tab of ``signals/<group>`` each, after the others.
    """
    import rerun.blueprint as rrb

    def plot(name: str, *columns: str):
        return rrb.TimeSeriesView(name=name, contents=[contents(c) for c in columns])

    def group(name: str, of: str):
        return rrb.TimeSeriesView(name=name, origin=f"signals/{of}")

    left = [rrb.Spatial3DView(name="arms", origin="world")]
    if video:
        left.append(rrb.Spatial2DView(name="video", origin="video"))
    plots = [
        plot("position tracking", "x_m", "x_s", "x_m_T", "x_s_T"),
        plot("force reflection", "f_h", "f_e"),
        plot("force estimation", "f_h", "f_h_hat", "f_e", "f_e_hat"),
        *(group(*p) for p in extra_plots),
    ]
    rest = rrb.Tabs(
        *(group(*g) for g in (("velocity", "velocity"), ("control", "control"),
                              ("sliding variables", "sliding"), ("wall", "wall"),
                              ("channel", "channel"), ("channel energy", "energy"))),
        rrb.TextDocumentView(name="scene", origin="scene"),
        *(group(*g) for g in extra_tabs),
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left), rrb.Vertical(*plots, rest)),
        collapse_panels=True,
    )
