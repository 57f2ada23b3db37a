"""The paper's pair as the n = 1 case of arms with many joints (issue 29, "One loop for
every arm"): ``models/teleop.xml``'s master and slave written as a user's MJCF pair.

``as_mjcf_pair(single, folder)`` gives a single-link scene's arms as an MJCF pair in
``folder`` (``arms.model = "mjcf"``): Table 1's inertia as the single-link ``Plant``
builds it, each joint's damping, the operator in joint space (``arms.push_joints =
[1]``: the torque on the master's joint, or the hand's implicit impedance, as on the
single-link plant) and the wall's face where the single-link plant places it.  It is
what ``mt.run`` runs for the paper's pair (``n_joint_case``, its file and scene cached
per scene): the deleted single-link loop's arrays within 1e-12 of each column's peak
(``tests/test_one_plant.py``), and what the n-joint path reads from MuJoCo
(``jointed_analysis``: the contact's own constraint rows, the control tick's sampled
map) is the paper's pair's.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import functools
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mj_teleop.plant.engine import TIP_RADIUS, Plant
from mj_teleop.scene import Scene, blocks
from mj_teleop.scene.schema import PlantConfig, WallConfig

__all__ = ["as_mjcf_pair", "n_joint_case", "paper_pair_mjcf"]


def _inertial(plant: Plant, body: str) -> str:
    """The ``<inertial>`` of ``body`` as the single-link ``Plant`` compiled it (its link
    scaled so that the inertia about the joint is Table 1's m; the base's pedestal),
    every number written so that it reads back exactly."""
    b = plant.model.body(body)

    def numbers(a) -> str:
        return " ".join(repr(float(v)) for v in a)

    return (f'<inertial pos="{numbers(b.ipos)}" quat="{numbers(plant.model.body_iquat[b.id])}" '
            f'mass="{float(b.mass[0])!r}" diaginertia="{numbers(b.inertia)}"/>')


def paper_pair_mjcf(plant: Plant) -> str:
    """``models/teleop.xml``'s two arms as a user's MJCF pair: the bases where the
    single-link plant has them, each link's inertia and joint damping the plant's
    (``[plant]``, Table 1), the tip spheres and sites at the link length; only the
    slave's tip collides (the wall is the testbed's)."""
    p = plant.params

    def arm(side: str, damping: float, collides: int) -> str:
        base = plant.model.body(f"{side}_base").pos
        ell = repr(float(p.link_length))
        return f'''
    <body name="{side}_base" pos="{' '.join(repr(float(v)) for v in base)}">
      {_inertial(plant, f"{side}_base")}
      <body name="{side}_link">
        {_inertial(plant, f"{side}_link")}
        <joint name="{side}_hinge" type="hinge" axis="0 0 1" damping="{damping!r}"/>
        <geom name="{side}_tip" type="sphere" size="{TIP_RADIUS!r}" pos="{ell} 0 0"
              contype="{collides}" conaffinity="0"/>
        <site name="{side}_tip_site" pos="{ell} 0 0"/>
      </body>
    </body>'''

    return (f'<mujoco model="paper_pair">\n  <worldbody>{arm("master", p.c_m, 0)}'
            f'{arm("slave", p.c_s, 1)}\n  </worldbody>\n</mujoco>\n')


def as_mjcf_pair(single: Scene, folder: str | Path,
                 name: str | None = "paper_pair.xml") -> Scene:
    """``single`` (a single-link scene) with its arms a user's MJCF pair, the file
    ``name`` in ``folder`` (None: named by its text's SHA-256, written only when no such
    file is there): the operator in joint space, the wall's face where the
    single-link plant puts it (the slave's tip sphere touching it at ``wall.angle``, its
    normal the plant's), the single-link keys the MJCF now holds (``[plant]``,
    ``wall.angle``) at their defaults; ``[controller.nominal]`` as it is (left out: the
    MJCF's inertia and damping, which are ``[plant]``'s)."""
    plant = Plant(blocks.plant_params(single))
    text = paper_pair_mjcf(plant)
    named_by_text = name is None
    if named_by_text:
        name = f"paper_pair-{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml"
    path = Path(folder) / name
    if not (named_by_text and path.is_file()):
        path.write_text(text, encoding="utf-8")
    angle = single.wall.angle
    normal = plant.wall_normal_at(angle)
    face = plant.tip_at("slave", angle) + TIP_RADIUS * normal
    return single.with_overrides([
        'arms.model="mjcf"', f'arms.file="{path}"', 'arms.master_joints=["master_hinge"]',
        'arms.slave_joints=["slave_hinge"]', 'arms.master_tip="master_tip_site"',
        'arms.slave_tip="slave_tip_site"', f"arms.wall_position={face.tolist()}",
        f"arms.wall_normal={normal.tolist()}", "arms.push_joints=[1.0]",
        "arms.wall_half_size=0.05", f"wall.angle={WallConfig().angle!r}",
        *(f"plant.{k}={v!r}" for k, v in dataclasses.asdict(PlantConfig()).items())])


#: This process's folder of the pairs' MJCF files (``_folder``): its pid and path.
_FOLDER: dict[str, Any] = {}


def _folder() -> Path:
    """A folder of this process's own for the cached pairs' files, removed at its exit
    (by this process only: a forked worker inherits the name, not the removal)."""
    pid = os.getpid()
    if _FOLDER.get("pid") != pid or not os.path.isdir(_FOLDER["path"]):
        path = tempfile.mkdtemp(prefix="mj-teleop-pair-")
        _FOLDER.update(pid=pid, path=path)
        atexit.register(_remove, path, pid)
    return Path(_FOLDER["path"])


def _remove(path: str, pid: int) -> None:
    if os.getpid() == pid:
        shutil.rmtree(path, ignore_errors=True)


@functools.lru_cache(maxsize=64)
def _cached_pair(single: Scene, folder: Path) -> Scene:
    """``as_mjcf_pair`` of ``single`` in ``folder``, its file named by its text's
    SHA-256 (the same plant, the same file), the scene kept for the next run of it."""
    return as_mjcf_pair(single, folder, None)


@contextlib.contextmanager
def n_joint_case(scene: Scene) -> Iterator[Scene]:
    """``with n_joint_case(scene) as arms:`` the scene as arms with many joints: itself,
    or for the paper's pair its n = 1 case (``as_mjcf_pair``), its file in a folder of
    this process's, the scene cached for the next run of the same one (a file gone from
    under it is written again)."""
    if scene.arms.jointed:
        yield scene
        return
    pair = _cached_pair(scene, _folder())
    if not Path(pair.arms.file).is_file():  # the folder was emptied under us
        _cached_pair.cache_clear()
        pair = _cached_pair(scene, _folder())
    yield pair
