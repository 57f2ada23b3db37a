"""The plant: eqs. (1)-(2)'s arms and the wall, as numbers and in MuJoCo.

    params.py   PlantParams, WallParams: what a plant is built from (pure)
    engine.py   Plant: the MuJoCo model, and MuJoCo's half of a control tick

``from mj_teleop.plant import PlantParams`` imports no MuJoCo; ``Plant`` and
the engine's constants are loaded on first use (PEP 562).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mj_teleop.plant.params import PlantParams, WallParams

if TYPE_CHECKING:
    from mj_teleop.plant.engine import (
        CTRL_LIMIT,
        MESH_LENGTH,
        PLATE_HALF_THICKNESS,
        TIP_RADIUS,
        Plant,
    )

__all__ = ["CTRL_LIMIT", "MESH_LENGTH", "PLATE_HALF_THICKNESS", "TIP_RADIUS", "Plant",
           "PlantParams", "WallParams"]
_ENGINE = {"CTRL_LIMIT", "MESH_LENGTH", "PLATE_HALF_THICKNESS", "TIP_RADIUS", "Plant"}


def __getattr__(name: str) -> Any:
    if name in _ENGINE:
        from mj_teleop.plant import engine

        return getattr(engine, name)
    raise AttributeError(f"module 'mj_teleop.plant' has no attribute {name!r}")
