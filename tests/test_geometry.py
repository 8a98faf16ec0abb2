"""Meshes, placement, validation and the quadrature rules they rest on."""

import numpy as np
import pytest

from bemsweep.errors import MeshError
from bemsweep.geometry import Mesh, ellipsoid_mesh, icosphere, inclination_rotation, place, spheroid
from bemsweep.geometry.shapes import spheroid_semi_axes
from bemsweep.quadrature import collapsed_gauss_rule, singular_rule, radon_rule

SPHERE_VOLUME = 4.0 / 3.0 * np.pi


def monomial_integral(p, q):
    """Exact int over the reference triangle of xi^p eta^q = p! q! / (p + q + 2)!."""
    from math import factorial

    return factorial(p) * factorial(q) / factorial(p + q + 2)


@pytest.mark.parametrize("rule, degree", [(radon_rule(), 5), (collapsed_gauss_rule(4), 6), (collapsed_gauss_rule(6), 10)])
def test_triangle_rules_are_exact_to_their_degree(rule, degree):
    pts, w = rule
    for p in range(degree + 1):
        for q in range(degree + 1 - p):
            approx = np.sum(w * pts[:, 0] ** p * pts[:, 1] ** q)
            assert approx == pytest.approx(monomial_integral(p, q), rel=1e-12)
    # and not beyond: a degree+2 monomial is not integrated exactly by the Radon rule
    if degree == 5:
        assert np.sum(w * pts[:, 0] ** 6) != pytest.approx(monomial_integral(6, 0), rel=1e-10)


@pytest.mark.parametrize("apex", [(0.0, 0.0), (1.0, 0.0), (0.5, 0.5), (1 / 3, 1 / 3)])
def test_singular_rule_integrates_the_coulomb_singularity(apex):
    pts, w = singular_rule(apex, 10)
    assert w.sum() == pytest.approx(0.5, rel=1e-5)
    r = np.linalg.norm(pts - np.asarray(apex), axis=1)
    if apex == (0.0, 0.0):
        # int dA / r over the triangle from its right-angle corner: sqrt(2) ln(1 + sqrt(2))
        assert np.sum(w / r) == pytest.approx(np.sqrt(2) * np.log(1 + np.sqrt(2)), rel=1e-7)
    fine = singular_rule(apex, 24)
    assert fine[1].sum() == pytest.approx(0.5, rel=1e-12)
    assert np.sum(w / r) == pytest.approx(np.sum(fine[1] / np.linalg.norm(fine[0] - apex, axis=1)), rel=1e-6)


@pytest.mark.parametrize("level", [0, 1, 2, 3])
def test_icosphere_counts_and_is_a_closed_oriented_surface(level):
    m = icosphere(level)
    assert m.n_elements == 20 * 4**level
    assert m.n_vertices == 10 * 4**level + 2
    assert len(m.nodes) == m.n_vertices + 30 * 4**level
    m.validate()
    np.testing.assert_allclose(np.linalg.norm(m.nodes, axis=1), 1.0, rtol=1e-14)
    # outward normals
    assert np.all(np.einsum("ij,ij->i", m.normals, m.centroids) > 0)


def test_volume_converges_at_the_geometry_order():
    curved = [icosphere(L).volume for L in (1, 2, 3)]
    flat = [icosphere(L, curved=False).volume for L in (1, 2, 3)]
    order = lambda v: np.log2(abs(v[1] - SPHERE_VOLUME) / abs(v[2] - SPHERE_VOLUME))
    assert order(flat) == pytest.approx(2.0, abs=0.1)
    assert order(curved) >= 3.8  # quadratic elements: O(h^4) for the volume
    assert abs(curved[2] / SPHERE_VOLUME - 1) < 1e-5


@pytest.mark.parametrize("shape, r", [("prolate", 0.5), ("oblate", 0.5), ("prolate", 0.87)])
def test_spheroids_have_equal_volume_and_the_aspect_ratio(shape, r):
    s = spheroid_semi_axes(shape, r)
    assert np.prod(s) == pytest.approx(1.0, rel=1e-14)
    assert min(s) / max(s) == pytest.approx(r, rel=1e-14)
    assert (s[0] > s[1]) == (shape == "prolate")
    m = spheroid(shape, r, 3).validate()
    assert m.volume == pytest.approx(SPHERE_VOLUME, rel=1e-4)
    extent = m.nodes.max(axis=0)
    np.testing.assert_allclose(extent, s, rtol=1e-12)


def test_triaxial_ellipsoid_and_placement():
    m = ellipsoid_mesh((3.0, 2.0, 1.0), 3).validate()
    assert m.volume == pytest.approx(SPHERE_VOLUME, rel=1e-4)
    R = inclination_rotation(30.0)
    np.testing.assert_allclose(R @ [1, 0, 0], [np.cos(np.pi / 6), 0, np.sin(np.pi / 6)], atol=1e-15)
    p = place(m, R, height=2.5)
    np.testing.assert_allclose(p.centroid, [0, 0, 2.5], atol=1e-12)
    assert p.volume == pytest.approx(m.volume, rel=1e-12)
    np.testing.assert_allclose(np.sort(p.areas), np.sort(m.areas), rtol=1e-12)


def test_validation_rejects_an_open_surface():
    m = icosphere(1)
    open_ = Mesh(m.nodes, m.elements[1:], m.n_vertices)
    with pytest.raises(MeshError, match="not closed"):
        open_.validate()


def test_validation_rejects_a_degenerate_element():
    m = icosphere(1)
    nodes = m.nodes.copy()
    e = m.elements[0]
    nodes[e[1]] = nodes[e[0]]  # collapse one edge: zero area
    with pytest.raises(MeshError, match="degenerate"):
        m.moved(nodes).validate()


def test_validation_rejects_inverted_orientation_and_wall_crossing():
    m = icosphere(1)
    flipped = Mesh(m.nodes, m.elements[:, [0, 2, 1, 5, 4, 3]], m.n_vertices)
    with pytest.raises(MeshError, match="inward"):
        flipped.validate()
    with pytest.raises(MeshError, match="wall.height"):
        place(m, height=0.9).validate(wall=True)
    place(m, height=1.05).validate(wall=True)
