"""Exact identities of the Stokes kernels, free space and with the Blake wall."""

import numpy as np
import pytest

from bemsweep.geometry import icosphere, place
from bemsweep.kernels import (
    blake_image,
    blake_image_pressure,
    blake_image_stress,
    stokeslet,
    stokeslet_pressure,
    stokeslet_stress,
    stokeslet_sum,
)
from bemsweep.operators import Discretisation

@pytest.fixture
def rng():
    """Each test its own seeded points: none depends on which tests ran before it."""
    return np.random.default_rng(7)


def above_wall(rng, n):
    p = rng.uniform(-2, 2, (n, 3))
    p[:, 2] = rng.uniform(0.2, 3.0, n)
    return p


def blake(x, y):
    G = np.empty((3, 3))
    I = np.empty((3, 3))
    stokeslet(x, y, G)
    blake_image(x, y, I)
    return G + I


def blake_pressure(x, y):
    P = np.empty(3)
    Q = np.empty(3)
    stokeslet_pressure(x, y, P)
    blake_image_pressure(x, y, Q)
    return P + Q


def blake_stress(x, y):
    T = np.empty((3, 3, 3))
    U = np.empty((3, 3, 3))
    stokeslet_stress(x, y, T)
    blake_image_stress(x, y, U)
    return T + U


def gradient(fun, x, y, h=1e-5):
    """d fun(x, y) / d x_k as the last axis, by central differences."""
    cols = []
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        cols.append((fun(x + d, y) - fun(x - d, y)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_blake_vanishes_on_the_wall(rng):
    for y in above_wall(rng, 20):
        x = np.append(rng.uniform(-3, 3, 2), 0.0)
        assert np.abs(blake(x, y)).max() < 1e-13 * np.abs(blake(x + [0, 0, 1], y)).max()


def test_blake_reciprocity(rng):
    for x, y in zip(above_wall(rng, 20), above_wall(rng, 20)):
        np.testing.assert_allclose(blake(x, y), blake(y, x).T, rtol=1e-12, atol=1e-13)


def test_blake_is_divergence_free_and_solves_stokes(rng):
    for x, y in zip(above_wall(rng, 10), above_wall(rng, 10)):
        grad = gradient(blake, x, y)  # grad[i, j, k] = d_k G_ij
        div = np.einsum("iji->j", grad)
        assert np.abs(div).max() < 1e-6 * np.abs(grad).max()
        # mu lap u = grad p  <=>  lap G_ij = d_i P_j
        lap = sum(gradient(lambda a, b: gradient(blake, a, b, 1e-3)[..., k], x, y, 1e-3)[..., k] for k in range(3))
        dP = gradient(blake_pressure, x, y)  # dP[j, i] = d_i P_j
        np.testing.assert_allclose(lap, dP.T, atol=1e-4 * np.abs(dP).max())


def test_blake_stress_is_the_newtonian_stress_of_its_velocity_and_pressure(rng):
    for x, y in zip(above_wall(rng, 10), above_wall(rng, 10)):
        grad = gradient(blake, x, y)
        T = -np.einsum("ik,j->ijk", np.eye(3), blake_pressure(x, y)) + grad + np.einsum("kji->ijk", grad)
        np.testing.assert_allclose(blake_stress(x, y), T, atol=1e-7 * np.abs(T).max())


def test_blake_tends_to_the_free_stokeslet_far_from_the_wall():
    rel = []
    for H in (10.0, 100.0, 1000.0):
        x, y = np.array([0.3, -0.2, H]), np.array([-0.4, 0.5, H + 0.3])
        G = np.empty((3, 3))
        stokeslet(x, y, G)
        rel.append(np.abs(blake(x, y) - G).max() / np.abs(G).max())
    # the image is a Stokeslet at distance ~2H: relative size ~ r / (2H)
    assert rel[0] < 0.2 and rel[1] < rel[0] / 8 and rel[2] < rel[1] / 8 and rel[2] < 2e-3


@pytest.mark.parametrize("wall", [False, True])
def test_stress_identity_inside_on_and_outside(wall):
    mesh = place(icosphere(3), height=1.6)
    disc = Discretisation(mesh, 1)
    inside = np.array([[0, 0, 1.6], [0.3, -0.2, 1.9], [-0.5, 0.1, 1.4]])
    outside = np.array([[0, 0, 3.0], [1.5, 0.4, 1.6], [0.2, 0.0, 0.3]])

    def total(targets=None):
        A = disc.assemble("stress_flux", wall=wall, targets=targets)
        # sum over all nodes of the 3x3 blocks: the integral of T_ijk n_k
        return A.reshape(A.shape[0] // 3, 3, -1, 3).sum(axis=2)

    eye = np.eye(3)
    np.testing.assert_allclose(total(inside), np.broadcast_to(-8 * np.pi * eye, (3, 3, 3)), atol=1e-6)
    np.testing.assert_allclose(total(outside), 0.0, atol=1e-6)
    on = total()
    err = np.abs(on + 4 * np.pi * eye).max()
    assert err < 2e-3 * 4 * np.pi  # principal value on the surface, O(h^2) from the mesh


def test_stokeslet_sum_matches_pairwise_kernels(rng):
    src = above_wall(rng, 30)
    tgt = above_wall(rng, 7)
    f = rng.normal(size=(30, 3))
    for wall in (False, True):
        ref = np.array([sum((blake(x, y) if wall else _free(x, y)) @ fj for y, fj in zip(src, f)) for x in tgt])
        np.testing.assert_allclose(stokeslet_sum(tgt, src, f, wall), ref / (8 * np.pi), rtol=1e-12)


def _free(x, y):
    G = np.empty((3, 3))
    stokeslet(x, y, G)
    return G
