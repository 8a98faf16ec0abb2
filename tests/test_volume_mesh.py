"""The volume mesh of quadratic tetrahedra under the fluid's surface mesh
(bemsweep.geometry.volume): the node order, conformity, the boundary node for node, the
exact volume, positive Jacobians and the element quality (regression values)."""

import re
from dataclasses import replace
from functools import lru_cache
from math import factorial

import numpy as np
import pytest

from bemsweep.errors import InputError, MeshError
from bemsweep.geometry import Mesh, ellipsoid_mesh, icosphere, inclination_rotation, place, spheroid
from bemsweep.geometry.volume import (
    TET_EDGES,
    TET_REFERENCE_NODES,
    VolumeMesh,
    subdivision_hierarchy,
    tet_rule,
    tet_shape,
    volume_mesh,
)

SHAPES = {
    "sphere": lambda level, curved: icosphere(level, curved),
    "prolate": lambda level, curved: spheroid("prolate", 0.2, level, curved),
    "oblate": lambda level, curved: spheroid("oblate", 0.2, level, curved),
    "triaxial": lambda level, curved: ellipsoid_mesh((3.0, 2.0, 1.0), level, curved),
}
CASES = [(shape, level) for shape in SHAPES for level in (0, 1, 2)]


@lru_cache(maxsize=None)
def surface(shape, level, curved=True):
    return SHAPES[shape](level, curved)


@lru_cache(maxsize=None)
def mesh(shape, level, curved=True):
    return volume_mesh(surface(shape, level, curved))


def shuffled(s):
    """The same surface with its elements in another order: no subdivision hierarchy."""
    perm = np.random.default_rng(0).permutation(s.n_elements)
    return Mesh(s.nodes, s.elements[perm], s.n_vertices, s.curved)


# ---------------------------------------------------------------- the element


def test_tet_rule_is_exact_to_its_degree():
    """int over the reference tetrahedron of x^a y^b z^c = a! b! c! / (a + b + c + 3)!."""
    for degree in (1, 3, 5):
        pts, w = tet_rule(degree)
        err = max(
            abs(np.sum(w * pts[:, 0] ** a * pts[:, 1] ** b * pts[:, 2] ** c)
                / (factorial(a) * factorial(b) * factorial(c) / factorial(a + b + c + 3)) - 1)
            for a in range(degree + 1) for b in range(degree + 1 - a) for c in range(degree + 1 - a - b))
        assert err < 1e-13  # measured <= 2.3e-15: round-off


def test_node_order_is_scikit_fems():
    """Corners, then the edges (0,1), (1,2), (0,2), (0,3), (1,3), (2,3): scikit-fem's
    RefTet.edges, the order of ElementTetP2's edge dofs (and VTK's quadratic tetra).  The
    shape functions are nodal in that order and sum to one."""
    assert TET_EDGES.tolist() == [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]]
    corners = TET_REFERENCE_NODES[:4]
    assert np.array_equal(TET_REFERENCE_NODES[4:], 0.5 * (corners[TET_EDGES[:, 0]] + corners[TET_EDGES[:, 1]]))
    N, dN = tet_shape(TET_REFERENCE_NODES)
    assert np.abs(N - np.eye(10)).max() < 1e-15
    pts, _ = tet_rule(5)
    N, dN = tet_shape(pts)
    assert np.abs(N.sum(axis=1) - 1).max() < 1e-14 and np.abs(dN.sum(axis=1)).max() < 1e-13  # 4e-16, 7e-16
    # the gradients against central differences of the shape functions
    h = 1e-6
    fd = np.stack([(tet_shape(pts + h * e)[0] - tet_shape(pts - h * e)[0]) / (2 * h) for e in np.eye(3)], axis=2)
    assert np.abs(fd - dN).max() < 1e-8  # measured 2e-10


def test_scikit_fem_reads_the_mesh_as_is():
    """Where scikit-fem is installed (it is no dependency): ``MeshTet2(nodes.T, tets.T)``
    puts every element's ten dofs at our ten nodes, with the same volume.  (Run with
    scikit-fem 12.0.2: positions equal exactly, volumes to 1e-15.)"""
    skfem = pytest.importorskip("skfem")
    vm = mesh("prolate", 1)
    m = skfem.MeshTet2(vm.nodes.T.copy(), vm.tets.T.copy())
    basis = skfem.Basis(m, skfem.ElementTetP2(), intorder=4)
    assert np.array_equal(basis.doflocs[:, basis.element_dofs], vm.element_nodes.transpose(2, 1, 0))
    one = skfem.Functional(lambda w: 1.0 + 0.0 * w.x[0])
    assert skfem.asm(one, basis) == pytest.approx(vm.volume, rel=1e-13)


# ---------------------------------------------------------------- structure


def test_subdivision_hierarchy_is_recovered_from_the_triangle_order():
    s = icosphere(3)
    levels = subdivision_hierarchy(s.triangles, s.n_vertices)
    assert [len(t) for t, _, _ in levels] == [1280, 320, 80, 20]
    assert [n for _, n, _ in levels] == [642, 162, 42, 12]
    assert len(subdivision_hierarchy(shuffled(s).triangles, s.n_vertices)) == 1


@pytest.mark.parametrize("shape, level", CASES + [("sphere", 3)])
def test_mesh_is_conforming(shape, level):
    """Every triangular face is shared by two elements, or is a surface triangle and
    belongs to one; every edge has one node, the same in all elements around it, and no
    two edges share one; boundary edges carry the surface's edge nodes."""
    m = mesh(shape, level)
    tets = m.tets
    faces = np.sort(tets[:, [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]].reshape(-1, 3), axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    assert set(counts.tolist()) == {1, 2}
    assert np.array_equal(uniq[counts == 1], np.unique(np.sort(m.surface.triangles, axis=1), axis=0))
    pairs = np.sort(tets[:, TET_EDGES], axis=2).reshape(-1, 2)
    table = np.unique(np.column_stack([pairs, tets[:, 4:].reshape(-1)]), axis=0)
    assert len(table) == len(np.unique(pairs, axis=0))  # one node per edge
    assert len(np.unique(table[:, 2])) == len(table)  # one edge per node
    el = m.surface.elements
    surface_edges = np.sort(el[:, [[0, 1], [1, 2], [2, 0]]], axis=2).reshape(-1, 2)
    lookup = {(a, b): n for a, b, n in table.tolist()}
    assert [lookup[a, b] for a, b in surface_edges.tolist()] == el[:, 3:].reshape(-1).tolist()
    # corners and edge nodes are apart, and every node is used
    assert np.intersect1d(tets[:, :4], tets[:, 4:]).size == 0
    assert np.array_equal(np.unique(tets), np.arange(len(m.nodes)))


@pytest.mark.parametrize("shape, level", CASES)
@pytest.mark.parametrize("curved", [True, False])
def test_boundary_is_the_surface_node_for_node(shape, level, curved):
    m = mesh(shape, level, curved)
    s = m.surface
    assert m.n_boundary_nodes == len(s.nodes)
    assert np.array_equal(m.nodes[: m.n_boundary_nodes], s.nodes)  # exactly, not to round-off
    assert np.array_equal(m.boundary_faces, s.elements)  # from the tets: corners, rotation, edge nodes
    # and the elements behind them see those faces counter-clockwise from outside
    assert np.all(m.corner_volumes > 0)


# ---------------------------------------------------------------- volume


@pytest.mark.parametrize("shape, level", CASES)
@pytest.mark.parametrize("curved", [True, False])
def test_volume_equals_the_surface_volume(shape, level, curved):
    """Exact, not converging: the sum over elements of int det J is, element by element,
    the divergence theorem's int x.n / 3 over the element's quadratic faces; an interior
    face enters twice with opposite normals and the same quadratic map (the same six
    nodes: conformity), so it cancels, and the boundary faces are the surface's own
    six-node triangles, whose int x.n / 3 is ``surface.volume`` (degree 4, integrated
    exactly by its degree-8 rule).  det J is cubic and the degree-3 rule exact, so the
    two agree to round-off, for curved and flat surfaces alike."""
    m = mesh(shape, level, curved)
    assert abs(m.volume / m.surface.volume - 1) < 2e-14  # measured <= 3.8e-15
    assert np.all(m.element_volumes > 0)


def test_volume_of_a_placed_body():
    """A rotated, lifted body (centroid away from the origin) meshes the same way."""
    s = place(spheroid("prolate", 0.2, 1), inclination_rotation(30.0), height=3.0)
    m = volume_mesh(s)
    assert abs(m.volume / s.volume - 1) < 2e-14  # measured 3.7e-15
    assert np.array_equal(m.boundary_faces, s.elements)


# ---------------------------------------------------------------- Jacobians and quality

#: regression values, measured: (layers, tets, nodes, min / median radius ratio, min det J
#: over its element's mean at the degree-5 points).  The radius ratio is 3 r_in / r_circ of
#: the corner tetrahedron (1 regular).  The spheroids' and the ellipsoid's meshes are the
#: sphere's stretched (the surfaces are the icosphere's, scaled), so their least radius
#: ratio follows the surface's own least triangle radius ratio 2 r_in / r_circ (prolate
#: 0.21, 0.15, 0.14, 0.14 at levels 0-3; oblate 0.41, 0.41, 0.29, 0.22; triaxial 0.57,
#: 0.56, 0.46, 0.43); the relative det J is affine-invariant and the same for all four
#: at level 0 (the 20-element cone with the icosahedron's curved faces).
QUALITY = {
    ("sphere", 0): (1, 20, 55, 0.996, 0.996, 0.712),
    ("sphere", 1): (2, 160, 309, 0.738, 0.908, 0.831),
    ("sphere", 2): (3, 720, 1313, 0.732, 0.846, 0.932),
    ("sphere", 3): (6, 7760, 11725, 0.633, 0.755, 0.960),
    ("prolate", 0): (1, 20, 55, 0.155, 0.259, 0.712),
    ("prolate", 1): (2, 160, 309, 0.132, 0.230, 0.845),
    ("prolate", 2): (3, 720, 1313, 0.102, 0.210, 0.928),
    ("oblate", 0): (1, 20, 55, 0.217, 0.396, 0.712),
    ("oblate", 1): (2, 160, 309, 0.135, 0.330, 0.828),
    ("oblate", 2): (3, 720, 1313, 0.118, 0.307, 0.931),
    ("triaxial", 0): (1, 20, 55, 0.544, 0.676, 0.712),
    ("triaxial", 1): (2, 160, 309, 0.414, 0.664, 0.831),
    ("triaxial", 2): (3, 720, 1313, 0.320, 0.602, 0.931),
}


@pytest.mark.parametrize("shape, level", list(QUALITY))
def test_no_inverted_element_and_quality(shape, level):
    m = mesh(shape, level)
    jac = m.jacobians(5)
    assert jac.shape == (m.n_tets, 64)
    assert jac.min() > 0  # measured 0.87 (level 0), 0.05-0.10, 0.014-0.025, 1.8e-3 (sphere, level 3): ~ size cubed
    m.validate()  # det J > 0 also at the ten nodes, no degenerate corner tetrahedron
    q = m.quality()
    layers, n_tets, n_nodes, rr_min, rr_median, rel_jac = QUALITY[shape, level]
    print(f"\n{shape:9s} {level} {q.row()}")
    assert (q.layers, q.n_tets, q.n_nodes) == (layers, n_tets, n_nodes)
    assert q.min_radius_ratio == pytest.approx(rr_min, abs=2e-3)  # regression value
    assert q.median_radius_ratio == pytest.approx(rr_median, abs=2e-3)  # regression value
    assert q.min_relative_jacobian == pytest.approx(rel_jac, abs=2e-3)  # regression value


def test_the_hierarchical_core_beats_the_cone():
    """Coarsening inward through the icosphere's own hierarchy, against the cone from the
    centre under layers kept at the surface's resolution (what a surface without the
    hierarchy gets): 5.8 times fewer elements and a better least radius ratio (sphere,
    level 2: 720 against 4160 elements, 0.732 against 0.449)."""
    s = surface("sphere", 2)
    fine, cone = mesh("sphere", 2), volume_mesh(shuffled(s))
    assert cone.plan[-1][1] == 0 and len(cone.plan) == 5  # measured: five copies, then the cone
    assert (fine.n_tets, cone.n_tets) == (720, 4160)
    assert fine.quality().min_radius_ratio == pytest.approx(0.732, abs=2e-3)
    assert cone.quality().min_radius_ratio == pytest.approx(0.449, abs=2e-3)
    assert abs(cone.volume / s.volume - 1) < 2e-14


@pytest.mark.parametrize("shape", ["sphere", "prolate"])
def test_straight_interior_edges_beat_scaled_ones(shape):
    """Interior edge nodes at chord midpoints leave only the elements at the boundary
    curved; scaled copies of the surface's edge nodes curve every layer as much as the
    surface (and the coarse layers as much as the icosahedron): both keep det J > 0, the
    straight ones by a wider margin (least relative det J at level 2: sphere 0.932
    against 0.314, prolate 0.928 against 0.361)."""
    straight = mesh(shape, 2)
    scaled = volume_mesh(surface(shape, 2), interior_edges="scaled")
    assert scaled.jacobians(5).min() > 0
    measured = {"sphere": (0.932, 0.314), "prolate": (0.928, 0.361)}[shape]
    assert straight.quality().min_relative_jacobian == pytest.approx(measured[0], abs=2e-3)
    assert scaled.quality().min_relative_jacobian == pytest.approx(measured[1], abs=2e-3)
    assert abs(scaled.volume / scaled.surface.volume - 1) < 2e-14
    # flat surfaces: every element affine
    flat = mesh(shape, 2, curved=False)
    assert flat.quality().min_relative_jacobian == pytest.approx(1.0, abs=1e-12)


def test_layers_sets_the_copies_at_the_surfaces_level():
    s = surface("sphere", 2)
    m = volume_mesh(s, layers=3)
    assert [k for _, k in m.plan] == [0, 0, 0, 1, 2]
    assert abs(m.volume / s.volume - 1) < 2e-14
    # the scales: each layer one edge below the last (s / (1 + eta), eta = 0.298 measured)
    assert [round(x, 3) for x, _ in m.plan] == [1.0, 0.77, 0.592, 0.374, 0.183]
    with pytest.raises(InputError, match="layers"):
        volume_mesh(s, layers=0)


# ---------------------------------------------------------------- validation


def test_validate_names_an_inverted_element():
    m = mesh("sphere", 1)
    e = 17
    tets = m.tets.copy()
    # swap corners 1 and 2, with the edge nodes that go with them: (0,1) <-> (0,2), (1,3) <-> (2,3)
    tets[e] = tets[e][[0, 2, 1, 3, 6, 5, 4, 7, 9, 8]]
    with pytest.raises(MeshError, match=rf"inverted element {e} \(corner volume"):
        replace(m, tets=tets, _cache={}).validate()


def test_validate_names_an_inverted_curved_element():
    """Corners in place, an interior edge node pushed past its edge's far neighbour: the
    quadratic map folds over."""
    m = mesh("sphere", 1)
    nodes = m.nodes.copy()
    node = m.tets[40, 9]  # an interior edge node (the edge (2, 3) of element 40)
    assert node >= m.n_boundary_nodes
    a, b = m.tets[40, 2], m.tets[40, 3]
    nodes[node] = nodes[a] + 3.0 * (nodes[b] - nodes[a])
    with pytest.raises(MeshError, match=r"inverted curved element (\d+)") as err:
        replace(m, nodes=nodes, _cache={}).validate()
    named = int(re.search(r"element (\d+)", str(err.value)).group(1))
    assert node in m.tets[named]


def test_validate_names_a_degenerate_element():
    """Level 0 is the cone of 20 elements from the centre; the centre moved to within
    1e-9 of face 0's plane flattens the element on face 0 alone."""
    m = mesh("sphere", 0)
    nodes = m.nodes.copy()
    apex = m.tets[0, 3]
    face = m.surface.vertices[m.surface.triangles[0]]
    normal = np.cross(face[1] - face[0], face[2] - face[0])
    normal /= np.linalg.norm(normal)
    nodes[apex] = face.mean(axis=0) - 1e-9 * normal
    # the cone's edge nodes stay at the midpoints of the moved edges
    for k, (i, j) in enumerate(TET_EDGES):
        sel = m.tets[:, 4 + k] >= m.n_boundary_nodes
        nodes[m.tets[sel, 4 + k]] = 0.5 * (nodes[m.tets[sel, i]] + nodes[m.tets[sel, j]])
    with pytest.raises(MeshError, match=r"degenerate element 0 \(radius ratio"):
        replace(m, nodes=nodes, _cache={}).validate()


def test_a_surface_not_star_shaped_about_its_centroid_is_refused():
    s = icosphere(1)
    nodes = s.nodes.copy()
    nodes[0] *= -0.5  # a corner pulled through the centre
    with pytest.raises(MeshError, match="not star-shaped about its centroid"):
        volume_mesh(s.moved(nodes))


def test_volume_mesh_type():
    m = mesh("oblate", 1)
    assert isinstance(m, VolumeMesh)
    assert m.tets.dtype == np.int64 and m.tets.shape == (m.n_tets, 10)
    assert m.nodes.shape == (len(m.nodes), 3)
    with pytest.raises(Exception):
        m.nodes = None  # frozen
