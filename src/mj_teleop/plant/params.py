"""The plant's numbers: eqs. (1)-(2) and Table 1's arms, the wall, the step (pure).

What ``Plant`` is built from.  ``mj_teleop.scene.blocks.plant_params(scene)``
makes one from a scene; a test or a real rig's model makes one directly.
Pure standard library: importing it imports no MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PlantParams", "WallParams"]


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
