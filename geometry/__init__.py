"""Geometry adapters: meshes in metres, primitives, sample planter parts, packing, kinematics.

Knows nothing of the solver: everything returned is numpy or trimesh, in SI units.
"""

from geometry import kinematics, parts, primitives
from geometry.errors import MeshError
from geometry.mesh_io import load_mesh, save_stl
from geometry.packing import ASSEMBLIES, PACKINGS, Packing, bond_candidates, fill_solid
from geometry.pose import Pose
from geometry.units import UNITS
from geometry.validate import MeshReport, inspect_mesh, repair_mesh, require_watertight

__all__ = [
    "ASSEMBLIES", "MeshError", "MeshReport", "PACKINGS", "Packing", "Pose", "UNITS", "bond_candidates",
    "fill_solid",
    "inspect_mesh", "kinematics", "load_mesh", "parts", "primitives", "repair_mesh", "require_watertight",
    "save_stl",
]
