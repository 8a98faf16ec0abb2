"""Meshes of the particle shapes, all mapped from one icosphere.

Lengths are in units of ``a``, the radius of the sphere of equal volume; every body
generated here encloses ``(4/3) pi a^3`` (exactly for the true surface; the mesh
volume converges to it).  The body frame has the symmetry axis of a spheroid along x.
"""

import numpy as np

from bemsweep.errors import InputError
from bemsweep.geometry.mesh import Mesh


def icosahedron():
    """The 12 unit vertices and 20 outward-oriented faces."""
    t = (1.0 + np.sqrt(5.0)) / 2.0
    v = np.array(
        [
            [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
            [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
            [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
        ],
        dtype=float,
    )
    f = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ]
    )
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _edge_table(tri):
    """Unique undirected edges and, per element, the edge index of (01, 12, 20)."""
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges, inverse = np.unique(np.sort(e, axis=1), axis=0, return_inverse=True)
    return edges, inverse.reshape(3, -1).T


def subdivide(vertices, tri):
    """One midpoint refinement of a unit-sphere triangulation (4 children per face)."""
    edges, elem_edges = _edge_table(tri)
    mid = vertices[edges].mean(axis=1)
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    nv = len(vertices)
    m = elem_edges + nv
    a, b, c = tri.T
    ab, bc, ca = m.T
    children = np.concatenate(
        [np.column_stack(x) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
    )
    return np.vstack([vertices, mid]), children


def icosphere_triangles(level):
    """Unit-sphere vertices and ``20 * 4**level`` faces."""
    if not (isinstance(level, (int, np.integer)) and 0 <= level <= 7):
        raise InputError(f"mesh.level = {level!r}: must be an integer in [0, 7]")
    v, f = icosahedron()
    for _ in range(level):
        v, f = subdivide(v, f)
    return v, f


def six_node_mesh(vertices, tri, surface_map=None, curved=True):
    """Six-node mesh from corner triangles.

    ``surface_map`` maps unit-sphere points onto the body surface (a callable on (n, 3)
    arrays); with ``curved`` the edge nodes are the mapped arc midpoints, otherwise the
    chord midpoints of the mapped corners.
    """
    surface_map = surface_map or (lambda p: p)
    edges, elem_edges = _edge_table(tri)
    if curved:
        mid_sphere = vertices[edges].mean(axis=1)
        mid_sphere /= np.linalg.norm(mid_sphere, axis=1, keepdims=True)
        mid = surface_map(mid_sphere)
        corners = surface_map(vertices)
    else:
        corners = surface_map(vertices)
        mid = corners[edges].mean(axis=1)
    nodes = np.ascontiguousarray(np.vstack([corners, mid]))
    elements = np.ascontiguousarray(np.column_stack([tri, elem_edges + len(vertices)]))
    return Mesh(nodes, elements, len(vertices), curved)


def spheroid_semi_axes(shape, aspect_ratio):
    """Semi-axes (a1, a2, a2) of the equal-volume spheroid; a1 is the symmetry axis."""
    r = float(aspect_ratio)
    if not 0.0 < r <= 1.0:
        raise InputError(f"particle.aspect_ratio = {aspect_ratio!r}: must be in (0, 1]")
    if shape == "prolate":
        return np.array([r ** (-2 / 3), r ** (1 / 3), r ** (1 / 3)])
    if shape == "oblate":
        return np.array([r ** (2 / 3), r ** (-1 / 3), r ** (-1 / 3)])
    if shape == "sphere":
        return np.ones(3)
    raise InputError(f"particle.shape = {shape!r}: must be one of sphere, prolate, oblate, ellipsoid")


def equal_volume_semi_axes(semi_axes):
    s = np.asarray(semi_axes, dtype=float)
    if s.shape != (3,) or not np.all(s > 0):
        raise InputError(f"particle.semi_axes = {list(semi_axes)!r}: must be three positive numbers")
    return s / np.cbrt(np.prod(s))


def ellipsoid_mesh(semi_axes, level, curved=True):
    """Ellipsoid ``sum (x_i / s_i)^2 = 1`` in the body frame, rescaled to unit volume.

    The scaled sphere crowds nodes where the curvature is high (a prolate's tips, an
    oblate's rim); its element quality stays bounded under refinement (~1.45 / r for
    aspect ratio r).  A map that equalises element shapes was tried: at the same N it
    lost accuracy (Jeffery period at r = 0.2, level 1: 11% against 0.8%)."""
    s = equal_volume_semi_axes(semi_axes)
    v, f = icosphere_triangles(level)
    return six_node_mesh(v, f, lambda p: p * s, curved)


def icosphere(level, curved=True):
    return ellipsoid_mesh((1.0, 1.0, 1.0), level, curved)


def spheroid(shape, aspect_ratio, level, curved=True):
    return ellipsoid_mesh(spheroid_semi_axes(shape, aspect_ratio), level, curved)


def inclination_rotation(theta_deg):
    """Rotation taking the body x axis to ``(cos t, 0, sin t)``: inclination ``t`` in the
    shear plane, measured from +x toward +z."""
    t = np.deg2rad(theta_deg)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def rotation_matrix(rotvec):
    """Rodrigues: rotation by |w| about w/|w| (radians)."""
    w = np.asarray(rotvec, float)
    a = np.linalg.norm(w)
    if a < 1e-300:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)


def orientation_rotation(inclination_deg, tilt_deg=0.0):
    """Rotation taking the body x axis (a spheroid's symmetry axis) to
    ``(cos t cos b, sin b, sin t cos b)``: inclined by ``t`` in the shear plane from +x
    toward +z, then turned by ``b`` out of the plane toward +y (the vorticity) about the
    in-plane normal ``(-sin t, 0, cos t)``, which stays body z.  b = 90 puts it along +y."""
    R = inclination_rotation(inclination_deg)
    b = np.deg2rad(tilt_deg)
    p, y = R[:, 0].copy(), R[:, 1].copy()
    R[:, 0] = np.cos(b) * p + np.sin(b) * y
    R[:, 1] = np.cos(b) * y - np.sin(b) * p
    return R


def place(mesh, rotation=np.eye(3), height=0.0):
    """Rotate a body-frame mesh about its centroid and put the centroid at ``(0, 0, height)``."""
    body = mesh.transformed(translation=-mesh.centroid)
    return body.transformed(rotation, np.array([0.0, 0.0, height]))
