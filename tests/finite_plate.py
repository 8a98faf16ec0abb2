"""A reference for the channel that nobody tuned: the upper wall as a finite square plate,
meshed and solved with the body by the single layer over the lower wall's Blake kernel,
then extrapolated in the plate's size (tests/test_channel.py).

The plate z = H moves with the ambient flow (gammadot H e_x), so the shear already has no
slip on it and the plate's density cancels only the body's disturbance there.  Its mesh
is a square of half-width L, graded from squares of side ``fine`` over the body outward
by the ratio ``growth``, each cell two flat six-node triangles."""

import numpy as np

from bemsweep.boundaries.plane import PlaneWall
from bemsweep.fluid import shear_flow
from bemsweep.geometry.mesh import Mesh
from bemsweep.operators import Discretisation


def graded_nodes(half, fine, core, growth):
    """Node positions on [-half, half], symmetric: spacing ``fine`` for |x| <= core, then
    each interval ``growth`` times the last (the last one absorbs a short remainder)."""
    xs = list(np.arange(0.0, core + 1e-9, fine))
    step = fine
    while xs[-1] < half:
        step *= growth
        xs.append(xs[-1] + step if half - xs[-1] > 1.5 * step else half)
    xs = np.array(xs)
    return np.concatenate([-xs[:0:-1], xs])


def plate(height, half, fine=0.25, core=1.5, growth=1.3):
    """Corners (n, 3) and corner triangles of the graded square plate at z = ``height``."""
    g = graded_nodes(half, fine, core, growth)
    X, Y = np.meshgrid(g, g, indexing="ij")
    corners = np.stack([X.ravel(), Y.ravel(), np.full(X.size, float(height))], axis=1)
    idx = np.arange(X.size).reshape(X.shape)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    # the diagonals alternate, so the mesh has the square's mirror symmetries
    even = ((np.add.outer(np.arange(len(g) - 1), np.arange(len(g) - 1))) % 2 == 0)
    first = np.where(even[..., None], np.stack([a, b, c], -1), np.stack([a, b, d], -1))
    second = np.where(even[..., None], np.stack([a, c, d], -1), np.stack([b, c, d], -1))
    return corners, np.concatenate([first.reshape(-1, 3), second.reshape(-1, 3)])


def _edge_nodes(corners, triangles):
    """Chord midpoints, one per edge, numbered after the corners, and the six-node elements."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    unique, number = np.unique(edges, axis=0, return_inverse=True)
    number = number.reshape(3, -1).T + len(corners)
    return 0.5 * (corners[unique[:, 0]] + corners[unique[:, 1]]), np.concatenate([triangles, number], axis=1)


def with_plate(body, corners, triangles):
    """One mesh of the body and the plate, corners first (the Mesh convention)."""
    nb, nv = body.n_vertices, len(corners)
    mids, elements = _edge_nodes(corners, triangles)
    on_body = np.where(body.elements < nb, body.elements, body.elements + nv)
    on_plate = np.where(elements < nv, elements + nb, elements - nv + len(body.nodes) + nv)
    nodes = np.concatenate([body.nodes[:nb], corners, body.nodes[nb:], mids])
    return Mesh(np.ascontiguousarray(nodes), np.ascontiguousarray(np.concatenate([on_body, on_plate])), nb + nv)


def mobility_under_plate(body, gap, half, shear_rate=1.0, **grading):
    """U and Omega of the free rigid ``body`` in shear over the wall z = 0 under the plate
    z = ``gap`` of half-width ``half``: the velocity is the body's rigid motion on it and
    the ambient flow's on the plate; no force, no torque, and no normal density on the
    body (the single layer's null space there)."""
    mesh = with_plate(body, *plate(gap, half, **grading))
    disc = Discretisation(mesh, 1)
    n, nb = disc.ndof, body.n_vertices
    system = np.zeros((3 * n + 7, 3 * n + 7))
    system[:3 * n, :3 * n] = -disc.assemble("single_layer", boundary=PlaneWall()) / (8 * np.pi)
    r = disc.targets[:nb] - body.centroid
    for i in range(nb):  # - U - Omega x r on the body's rows
        rows = slice(3 * i, 3 * i + 3)
        system[rows, 3 * n:3 * n + 3] = -np.eye(3)
        system[rows, 3 * n + 3:3 * n + 6] = [[0, -r[i, 2], r[i, 1]], [r[i, 2], 0, -r[i, 0]], [-r[i, 1], r[i, 0], 0]]
    system[:3 * nb, 3 * n + 6] = disc.target_normals[:nb].ravel()
    on_body = np.arange(3 * n) < 3 * nb
    C, _ = disc.rigid_functionals(body.centroid)
    system[3 * n:3 * n + 6, :3 * n] = C * on_body
    system[3 * n + 6, :3 * n] = disc.normal_weights.reshape(-1) * on_body
    rhs = np.zeros(3 * n + 7)
    rhs[:3 * nb] = -shear_flow(disc.targets[:nb], shear_rate).ravel()
    solution = np.linalg.solve(system, rhs)
    return solution[3 * n:3 * n + 3], solution[3 * n + 3:3 * n + 6]


def extrapolated(values):
    """Aitken's limit of a sequence of three (plates doubling in size), and the ratio of
    its successive differences."""
    v0, v1, v2 = (np.asarray(v, dtype=float) for v in values)
    d1, d2 = v1 - v0, v2 - v1
    return v2 + d2 * d2 / (d1 - d2), d1 / d2
