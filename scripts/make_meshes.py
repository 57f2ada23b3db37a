"""Regenerate the link mesh of both arms with trimesh and print its inertia.

    python scripts/make_meshes.py [--length 0.1] [--out models/meshes]

The link is a tapered bar along +x from the hinge (x = 0) to the tip
(x = length): the convex hull of a hub disc and a tip disc.  The script prints
what trimesh computes for it (mass, centre of mass, inertia about the hinge
axis) at the density given.  At run time mj-teleop scales the link's mass and
inertia so that the inertia about the joint equals the scene's m exactly
(plant.py), so the density only sets the shape's proportions, not m.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[1]


def make_link(length: float, hub_radius: float, tip_radius: float, thickness: float,
              sections: int = 48) -> trimesh.Trimesh:
    """A tapered link of the given length (m), its hinge at the origin, lying along +x."""
    hub = trimesh.creation.cylinder(radius=hub_radius, height=thickness, sections=sections)
    tip = trimesh.creation.cylinder(radius=tip_radius, height=thickness, sections=sections)
    tip.apply_translation([length, 0.0, 0.0])
    mesh = trimesh.convex.convex_hull(np.vstack([hub.vertices, tip.vertices]))
    mesh.merge_vertices()
    return mesh


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--length", type=float, default=0.1, help="link length, m (default 0.1)")
    ap.add_argument("--density", type=float, default=2700.0, help="kg/m^3 (default: aluminium)")
    ap.add_argument("--out", type=Path, default=ROOT / "models" / "meshes")
    args = ap.parse_args()

    mesh = make_link(args.length, hub_radius=0.012, tip_radius=0.007, thickness=0.008)
    mesh.density = args.density
    assert mesh.is_watertight and mesh.is_volume
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "link.stl"
    tmp = path.with_suffix(".stl.tmp")
    mesh.export(tmp, file_type="stl")
    tmp.replace(path)

    com = mesh.center_mass
    # Inertia about the hinge axis (z through the origin): parallel-axis theorem
    # on trimesh's inertia about the centre of mass.
    izz_joint = mesh.moment_inertia[2, 2] + mesh.mass * (com[0] ** 2 + com[1] ** 2)
    print(f"wrote {path} ({len(mesh.faces)} faces)")
    print(f"mass            {mesh.mass:.6g} kg")
    print(f"centre of mass  {com[0]:.6g} {com[1]:.6g} {com[2]:.6g} m")
    print(f"I_zz about COM  {mesh.moment_inertia[2, 2]:.6g} kg m^2")
    print(f"I about hinge   {izz_joint:.6g} kg m^2  (scaled to the scene's m at run time)")


if __name__ == "__main__":
    main()
