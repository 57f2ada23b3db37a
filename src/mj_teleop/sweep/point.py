"""One point of a sweep: its run in a worker, its row of the table and its run folder.

Each point runs ``simulate.run`` and ``metrics.compute`` in a worker
(``run_point``, what the executor is given) and becomes a row (``point_row``):
the point's values, every metric, ``status`` (``ok``, ``diverged``, ``error``),
the error message, the divergence time, the run's wall time and the scene's
content hash.  A run's result depends on its scene only (the seed is
``sim.seed``), so a row is the same whatever the executor and the number of
workers.  With ``keep_runs`` a point's run is also a folder
(``write_point_run``) that ``render``, ``plot`` and ``--rrd`` accept.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mj_teleop.scene import Scene, to_toml
from mj_teleop.sweep.grid import Point

__all__ = [
    "INFO_COLUMNS",
    "STATUSES",
    "metric_names",
    "point_row",
    "run_point",
    "scene_joints",
    "write_point_run",
]

STATUSES = ("ok", "diverged", "error")
#: The columns every row has besides the axis keys and the metrics.
INFO_COLUMNS = ("status", "error", "diverged_at", "wall_time", "hash")


def metric_names(joints: Sequence[int] = (0,)) -> list[str]:
    """The keys of ``metrics.json``, in order (a row of a failed point has them empty).

    ``joints``: the points' ``scene_joints``: 0 for the single-link pair, n for arms of n
    paired joints (one included: a user's one-joint MJCF pair has the arms' metrics, per
    joint and at the tips), ``(n_m, n_s, axes)`` for arms coupled in task space; the keys
    of each, in order, each key once.
    """
    from mj_teleop import metrics
    from mj_teleop.trajectory import (
        ARM_COLUMNS,
        COLUMNS,
        JOINT_COLUMNS,
        TASK_COLUMNS,
        Trajectory,
        Widths,
        column_shape,
    )

    names: dict[str, None] = {}
    for n in joints:
        if isinstance(n, tuple):  # task space: (master's joints, slave's, the axes)
            n_m, n_s, axes = n
            wide = Widths(n_m, n_s, len(axes))
            cols = {c: np.zeros(column_shape(c, 3, wide))
                    for c in (*COLUMNS, *ARM_COLUMNS, *TASK_COLUMNS)}
            traj = Trajectory(columns=cols, scene_toml=f'[arms]\ntask_axes = "{axes}"\n')
            names.update(dict.fromkeys(metrics.compute(traj)))
            continue
        cols = {c: np.zeros((3, n) if n > 0 and c in JOINT_COLUMNS else 3) for c in COLUMNS}
        if n > 0:
            cols.update({c: np.zeros((3, n if c in ("h_m", "h_s") else 3)) for c in ARM_COLUMNS})
        names.update(dict.fromkeys(metrics.compute(Trajectory(columns=cols))))
    return list(names)


def scene_joints(scene: Scene) -> int | tuple[int, int, str]:
    """The scene's paired joints for ``metric_names``: 0 for the single-link pair (its
    metrics have no joint axis), n for ``arms.model``'s arms, and for arms coupled in task
    space ``(master's joints, slave's, arms.task_axes)``."""
    if not scene.arms.jointed:
        return 0
    from mj_teleop.scene.blocks import arm_model

    model = arm_model(scene)
    return (model.n_m, model.n, scene.arms.task_axes) if scene.arms.task else model.n


def run_point(scene: Scene, keep_trajectory: bool = False) -> dict[str, Any]:
    """Run one scene; never raises for a run that diverges or fails.

    Returns ``{"status", "error", "diverged_at", "wall_time", "metrics",
    "trajectory"}`` (the trajectory only with ``keep_trajectory``; a diverged
    run's is the part before the divergence).
    """
    from mj_teleop import metrics, simulate

    t0 = time.perf_counter()
    out: dict[str, Any] = {"status": "ok", "error": None, "diverged_at": None,
                           "metrics": None, "trajectory": None}
    try:
        traj, exc = simulate.run_or_diverged(scene)
        if exc is None:
            out["metrics"] = metrics.compute(traj)
        else:
            out.update(status="diverged", error=str(exc), diverged_at=float(exc.time))
        if keep_trajectory:
            out["trajectory"] = traj
    except Exception as exc:  # a sweep reports a failed point as a row, never crashes
        out.update(status="error", error=f"{type(exc).__name__}: {exc}")
    out["wall_time"] = time.perf_counter() - t0
    return out


def point_row(point: Point, result: Mapping[str, Any], names: Sequence[str]) -> dict[str, Any]:
    """The point's row: ``point``, its values, the metrics ``names`` (empty for a point
    that did not finish) and ``INFO_COLUMNS``."""
    row: dict[str, Any] = {"point": point.index}
    row.update(dict(point.values))
    m = result.get("metrics") or {}
    row.update({k: m.get(k) for k in names})
    row.update({k: result.get(k) for k in INFO_COLUMNS if k != "hash"})
    row["hash"] = point.hash
    return row


def write_point_run(folder: Path, scene: Scene, result: Mapping[str, Any]) -> Path:
    """A point's run folder, written as ``mj-teleop run`` writes one (``runfolder.write_run``):
    ``trajectory.npz``, ``scene.toml``, ``metrics.json`` when it finished, and
    ``status.json`` (``ok``, ``diverged`` or ``error`` with the message), so
    ``render``, ``plot`` and ``--rrd`` accept it like any other.
    """
    from mj_teleop import runfolder
    from mj_teleop.files import atomic_write_text

    # Whole or not at all, like any run folder: a full disk leaves no half-written point.
    with runfolder.OutputFolder(folder, "sweep", flag="") as tmp:
        traj = result.get("trajectory")
        if traj is not None:
            runfolder.write_run(tmp, scene, traj, result.get("metrics"))
        else:  # the point raised before it had a trajectory
            atomic_write_text(tmp / runfolder.SCENE, to_toml(scene))
        runfolder.write_status(tmp, "sweep", result.get("status", "error"),
                               result.get("error") or "", scene=scene.name)
    return folder
