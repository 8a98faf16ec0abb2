"""The elastic interior solver against exact solutions of linear elasticity."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bemsweep.elastic import elastic_compliance, lame_parameters, linear_strain, linear_stress
from bemsweep.errors import InputError
from bemsweep.fluid import RigidBodySolver
from bemsweep.rigid_motion import rigid_modes
from bemsweep.geometry import icosphere, inclination_rotation, spheroid
from bemsweep.geometry.metrics import taylor_deformation
from bemsweep.operators import Discretisation

_R = np.random.default_rng(3).normal(size=(3, 3))
LOADS = {
    "uniaxial": np.diag([1.0, 0.0, 0.0]),
    "shear": np.array([[0, 0, 1.0], [0, 0, 0], [1.0, 0, 0]]),
    "hydrostatic": -np.eye(3),
    "random": _R + _R.T,
}


def body(shape, level):
    return icosphere(level) if shape == "sphere" else spheroid(shape, 0.5, level)


def patch_error(ec, stress, rotation=None):
    """Relative error of u against eps.x after removing the best rigid motion."""
    mesh = ec.mesh
    x = mesh.nodes - mesh.centroid
    n = mesh.node_normals
    eps = linear_strain(stress, 1.0, ec.poisson_ratio)
    if rotation is not None:  # the same load seen in a rotated lab frame
        stress, eps = rotation @ stress @ rotation.T, rotation @ eps @ rotation.T
        x, n = x @ rotation.T, n @ rotation.T
    u, _ = ec.displacement(n @ stress, rotation=rotation)
    d = (u - x @ eps.T).reshape(-1)
    rigid = rigid_modes(x, np.zeros(3))
    coef, *_ = np.linalg.lstsq(rigid, d, rcond=None)
    return np.linalg.norm(d - rigid @ coef) / np.linalg.norm(x @ eps.T)


@pytest.mark.parametrize("shape", ["sphere", "prolate", "oblate"])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.49])
def test_patch_test_at_1280_elements(shape, nu):
    # linear displacement elements: the cheaper, lower-order option must already pass
    ec = elastic_compliance(body(shape, 3), nu, order=1)
    assert ec.mesh.n_elements == 1280
    for name, load in LOADS.items():
        # measured 3.4e-3 (oblate, shear, nu 0) ... 7.8e-3 (prolate, hydrostatic, nu 0)
        assert 2.5e-3 < patch_error(ec, load) < 1e-2, name


@pytest.mark.parametrize("shape", ["sphere", "prolate", "oblate"])
def test_quadratic_elements_pass_the_patch_test_at_320_elements(shape):
    for nu in (0.0, 0.3, 0.49, 0.499):
        ec = elastic_compliance(body(shape, 2), nu)
        for name, load in LOADS.items():
            # measured 4.1e-5 (prolate, uniaxial, nu 0.3) ... 1.49e-4 (oblate, uniaxial, nu 0)
            assert 3e-5 < patch_error(ec, load) < 2e-4, (nu, name)


#: order -> levels, expected rate +- eps, cap on the finest error.  Linear: O(h^2), measured
#: 1.86, 1.95; finest 5.4e-3.  Quadratic: levels 1-2 are pre-asymptotic, 4.41 measured (a
#: regression value, bemsweep 0.1.0, 2026-12); levels 2-3 give 3.36, toward the elements'
#: O(h^3), but level 3 costs 7 s; finest 5.1e-5
PATCH_RATES = {1: ((1, 2, 3), 2.0, 0.2, 6e-3), 2: ((1, 2), 4.41, 0.05, 6e-5)}


@pytest.mark.parametrize("order", sorted(PATCH_RATES))
def test_patch_test_convergence_order(order):
    levels, expected, eps, finest = PATCH_RATES[order]
    errs = [patch_error(elastic_compliance(spheroid("prolate", 0.5, L), 0.3, order=order), LOADS["random"])
            for L in levels]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - expected) < eps), rates
    assert errs[-1] < finest, errs


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.49, 0.499])
def test_sphere_under_uniform_pressure(nu):
    p = 0.7
    ec = elastic_compliance(icosphere(2), nu)
    x = ec.mesh.nodes
    u, _ = ec.displacement(-p * ec.mesh.node_normals, shear_modulus=2.0)
    E = 2 * 2.0 * (1 + nu)
    ur = np.einsum("ij,ij->i", u, x / np.linalg.norm(x, axis=1, keepdims=True))
    exact = -p * (1 - 2 * nu) / E * np.linalg.norm(x, axis=1)
    assert 3e-5 < np.abs(ur - exact).max() / np.abs(exact).max() < 8e-5  # measured 4.7e-5 (nu 0.49) ... 5.1e-5 (nu 0)


def test_results_are_continuous_toward_incompressibility():
    """A traceless load's exact response (u = S.x / 2G) does not depend on nu; the discrete
    one for nu = 0.45, 0.49 and 0.499 moves by 1e-6 of it, a small part of its 4.6e-5 patch
    error, and less for the step nearest 1/2: no locking."""
    t = icosphere(2).node_normals @ LOADS["shear"]
    u = [elastic_compliance(icosphere(2), nu).displacement(t)[0] for nu in (0.45, 0.49, 0.499)]
    scale = np.abs(u[0]).max()
    assert 4e-7 < np.abs(u[1] - u[0]).max() / scale < 2e-6  # measured 8.1e-7
    assert 5e-7 < np.abs(u[2] - u[0]).max() / scale < 2e-6  # measured 1.0e-6
    assert 1e-7 < np.abs(u[2] - u[1]).max() / scale < 4e-7  # measured 1.9e-7


def test_rigid_body_identity_of_the_traction_kernel():
    disc = Discretisation(icosphere(3), 2)
    inside = np.array([[0.0, 0.0, 0.0], [0.4, -0.3, 0.2]])
    outside = np.array([[1.6, 0.0, 0.0], [0.0, 0.9, 1.2]])
    # exact on a closed surface: the quadrature's error, measured 4.0e-9 inside, 3.1e-8 outside
    cases = ((inside, -np.eye(3), (1e-9, 1.2e-8)), (outside, np.zeros((3, 3)), (1e-8, 1e-7)))
    for targets, expected, (low, high) in cases:
        A = disc.assemble("kelvin_traction", targets=targets, params=(0.3,))
        total = A.reshape(len(targets), 3, -1, 3).sum(axis=2)
        assert low < np.abs(total - expected).max() < high


def test_unbalanced_traction_is_projected_and_the_imbalance_reported():
    ec = elastic_compliance(icosphere(2), 0.3)
    t = ec.mesh.node_normals @ LOADS["random"]
    push = np.array([0.2, -0.1, 0.4])
    twist = 0.05 * np.cross([0.3, 1.0, -0.2], ec.mesh.nodes - ec.mesh.centroid)  # a net torque
    u0, imb0 = ec.displacement(t)
    u1, imb1 = ec.displacement(t + push)
    np.testing.assert_allclose(imb0.force, 0.0, atol=1e-14)  # measured 6.4e-16, round-off
    np.testing.assert_allclose(imb1.force, push * ec.disc.weights.sum(), rtol=1e-14)  # measured 4.4e-16
    # n.S has no torque on the sphere: 4.4e-11 on the discrete one; the push adds none
    assert 1e-11 < np.linalg.norm(imb0.torque) < 1e-10  # measured 4.4e-11
    np.testing.assert_allclose(imb1.torque, imb0.torque, atol=1e-14)  # measured 1.7e-15, round-off
    np.testing.assert_allclose(u1, u0, atol=1e-13 * np.abs(u0).max())  # measured 1.2e-15, round-off
    u2, imb2 = ec.displacement(t + twist)
    # the twist's torque: 0.05 int x x (w x x) dS = 0.05 (8 pi / 3) w on the unit sphere
    exact = 0.05 * 8 * np.pi / 3 * np.array([0.3, 1.0, -0.2])
    assert 9e-5 < np.abs(imb2.torque - imb0.torque - exact).max() / np.linalg.norm(exact) < 4e-4  # measured 1.8e-4
    # a rigid-mode traction is removed whole: no node singled out, the response unchanged
    np.testing.assert_allclose(u2, u0, atol=1e-13 * np.abs(u0).max())  # measured 1.1e-15, round-off


def test_lab_frame_displacement_is_the_rotated_body_frame_one():
    ec = elastic_compliance(spheroid("oblate", 0.5, 2), 0.3)
    R = inclination_rotation(35.0) @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    for load in LOADS.values():
        lab, body_frame = patch_error(ec, load, rotation=R), patch_error(ec, load)
        assert abs(lab / body_frame - 1) < 5e-12  # measured 4.3e-13 at most, round-off
        assert 7e-5 < lab < 1.3e-4  # the body frame's patch error, measured 8.1e-5 ... 9.9e-5


def test_rigid_sphere_traction_in_shear_makes_a_45_degree_ellipsoid():
    mesh = icosphere(2)
    f = RigidBodySolver(mesh).mobility(shear_rate=1.0).traction
    Ca = 0.05
    u, imbalance = elastic_compliance(mesh, 0.3).displacement(f, shear_modulus=1.0 / Ca)
    assert imbalance.relative(1.0) < 1e-12  # measured 2.7e-14: the rigid traction is balanced
    deformed = mesh.moved(mesh.nodes + u)
    D, theta = taylor_deformation(deformed)
    assert 3e-4 < 1 - D / (1.25 * Ca) < 7e-4  # measured 4.8e-4 at level 2
    assert 8e-6 < abs(theta - 45.0) < 3.5e-5  # measured 1.7e-5 degree
    # no first-order volume change (int x.t dS = 0 for this traction): only the geometric
    # -D^2 of the ellipsoid the linear displacement makes (measured dV + D^2 = 9.8e-7)
    dV = deformed.volume / mesh.volume - 1.0
    assert 5e-7 < abs(dV + D**2) < 2e-6  # measured 9.8e-7


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=6, max_size=6), st.floats(0.0, 0.499), st.floats(0.1, 10))
def test_linear_stress_and_strain_are_inverse(vals, nu, G):
    e = np.zeros((3, 3))
    e[np.triu_indices(3)] = vals
    e = e + np.triu(e, 1).T
    # round-off, times up to 1 / (1 - 2 nu) = 500: measured 2.4e-13 over 20000 draws
    np.testing.assert_allclose(linear_strain(linear_stress(e, G, nu), G, nu), e, atol=2e-12 * (1 + np.abs(e).max()))
    lam, mu = lame_parameters(G, nu)
    # the textbook form in Young's modulus, other arithmetic: round-off apart (abs: subnormal nu)
    E = 2 * G * (1 + nu)
    assert mu == G and lam == pytest.approx(E * nu / ((1 + nu) * (1 - 2 * nu)), rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("nu", [0.5, -0.1, 0.7])
def test_poisson_ratio_out_of_range_is_refused(nu):
    with pytest.raises(InputError, match=r"particle.poisson_ratio .* \[0, 0.5\)"):
        elastic_compliance(icosphere(1), nu)


#: nu -> measured relative error of the discrete volume change (it changes sign past 0.3)
@pytest.mark.parametrize("nu, measured", [(0.0, 3.0e-5), (0.3, 6.1e-6), (0.45, -1.2e-6)])
def test_volume_change_obeys_bettis_reciprocal_theorem(nu, measured):
    """For any balanced traction t, int u.n dS = (1 - 2 nu) / E int x.t dS (reciprocity with
    the uniform-tension solution).  This is why a compressible particle in shear changes
    volume at first order in Ca when its shape makes int x.t nonzero."""
    mesh = spheroid("prolate", 0.5, 2)
    ec = elastic_compliance(mesh, nu)
    x = mesh.nodes - mesh.centroid
    n = mesh.node_normals
    # a smooth load that is not a constant stress: pressure ~ x^2 plus a shear
    t = (0.7 * x[:, :1] ** 2 - 0.2 * x[:, 2:] ** 2) * n + n @ LOADS["shear"] * x[:, 1:2]
    t_bal, _ = ec.balance(t)
    u, _ = ec.displacement(t_bal, shear_modulus=1.5)
    dV = np.sum(u * ec.disc.normal_weights)  # int u.n dS, the linear volume change
    xt = np.trace(t_bal.T @ (ec.disc.first_moments - ec.disc.weights[:, None] * mesh.centroid))
    E = 2 * 1.5 * (1 + nu)
    assert 6.8 < xt < 6.9  # measured 6.860: the load's int x.t dS, not zero (the check is not 0 = 0)
    assert 0.5 < (dV / ((1 - 2 * nu) / E * xt) - 1) / measured < 2


@pytest.mark.parametrize("order", [1, 2])
def test_traction_is_the_inverse_of_displacement_on_the_balanced_subspace(order):
    ec = elastic_compliance(spheroid("prolate", 0.6, 1), 0.3, order=order)
    t = np.random.default_rng(5).normal(size=ec.mesh.nodes.shape)
    R = inclination_rotation(25.0)
    u, _ = ec.displacement(t, shear_modulus=2.0, rotation=R)
    t_bal, _ = ec.balance(ec._at_dofs(t @ R))
    back = ec.traction(u, shear_modulus=2.0, rotation=R)
    # exact inverses: round-off, measured 1.2e-14 and 5.2e-15 (quadratic), 5.3e-15, 2.5e-15 (linear)
    np.testing.assert_allclose(ec._at_dofs(back @ R), t_bal, atol=1e-13 * np.abs(t_bal).max())
    np.testing.assert_allclose(ec.displacement(back, shear_modulus=2.0, rotation=R)[0], u, atol=1e-13 * np.abs(u).max())
    # a rigid motion needs no load (u and the load are lab-frame here)
    x = (ec.mesh.nodes - ec.mesh.centroid) @ R.T
    rigid = np.array([0.1, -0.3, 0.2]) + np.cross([0.4, 0.1, -0.2], x)
    np.testing.assert_allclose(ec.traction(u + rigid, shear_modulus=2.0, rotation=R), back,
                               atol=1e-13 * np.abs(back).max())  # measured 2.7e-15, round-off


def test_traction_of_a_uniform_strain_is_the_patch_traction():
    """u = eps.x is exact elasticity: its traction is sigma(eps).n on any shape."""
    ec = elastic_compliance(spheroid("oblate", 0.6, 2), 0.3)
    eps = np.array([[0.1, 0.2, 0.0], [0.2, -0.3, 0.05], [0.0, 0.05, 0.2]])
    t = ec.traction((ec.mesh.nodes - ec.mesh.centroid) @ eps.T, shear_modulus=1.5)
    exact = ec.mesh.node_normals @ linear_stress(eps, 1.5, 0.3)
    assert 3e-4 < np.abs(t - exact).max() / np.abs(exact).max() < 1.3e-3  # measured 6.5e-4
