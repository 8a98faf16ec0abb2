"""Surface meshes of the particle and their placement in the lab frame."""

from bemsweep.geometry.mesh import Mesh
from bemsweep.geometry.shapes import (
    ellipsoid_mesh,
    icosphere,
    inclination_rotation,
    orientation_rotation,
    place,
    rotation_matrix,
    six_node_mesh,
    spheroid,
    spheroid_semi_axes,
)

__all__ = [
    "Mesh",
    "ellipsoid_mesh",
    "icosphere",
    "inclination_rotation",
    "orientation_rotation",
    "place",
    "rotation_matrix",
    "six_node_mesh",
    "spheroid",
    "spheroid_semi_axes",
]
