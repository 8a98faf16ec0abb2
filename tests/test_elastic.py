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
        assert patch_error(ec, load) < 1e-2, name


@pytest.mark.parametrize("shape", ["sphere", "prolate", "oblate"])
def test_quadratic_elements_pass_the_patch_test_at_320_elements(shape):
    for nu in (0.0, 0.3, 0.49, 0.499):
        ec = elastic_compliance(body(shape, 2), nu)
        for name, load in LOADS.items():
            assert patch_error(ec, load) < 2e-4, (nu, name)


@pytest.mark.parametrize("order, levels, minimum", [(1, (1, 2, 3), 1.8), (2, (1, 2), 3.5)])
def test_patch_test_convergence_order(order, levels, minimum):
    errs = [patch_error(elastic_compliance(spheroid("prolate", 0.5, L), 0.3, order=order), LOADS["random"])
            for L in levels]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert rates.min() >= minimum, rates


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.49, 0.499])
def test_sphere_under_uniform_pressure(nu):
    p = 0.7
    ec = elastic_compliance(icosphere(2), nu)
    x = ec.mesh.nodes
    u, _ = ec.displacement(-p * ec.mesh.node_normals, shear_modulus=2.0)
    E = 2 * 2.0 * (1 + nu)
    ur = np.einsum("ij,ij->i", u, x / np.linalg.norm(x, axis=1, keepdims=True))
    exact = -p * (1 - 2 * nu) / E * np.linalg.norm(x, axis=1)
    assert np.abs(ur - exact).max() < 5e-3 * np.abs(exact).max()


def test_results_are_continuous_toward_incompressibility():
    """The shear response depends on nu only through nothing (traceless load): it must
    be identical for nu = 0.45, 0.49 and 0.499."""
    t = icosphere(2).node_normals @ LOADS["shear"]
    u = [elastic_compliance(icosphere(2), nu).displacement(t)[0] for nu in (0.45, 0.49, 0.499)]
    scale = np.abs(u[0]).max()
    assert np.abs(u[1] - u[0]).max() < 1e-4 * scale
    assert np.abs(u[2] - u[0]).max() < 1e-4 * scale


def test_rigid_body_identity_of_the_traction_kernel():
    disc = Discretisation(icosphere(3), 2)
    inside = np.array([[0.0, 0.0, 0.0], [0.4, -0.3, 0.2]])
    outside = np.array([[1.6, 0.0, 0.0], [0.0, 0.9, 1.2]])
    for targets, expected in ((inside, -np.eye(3)), (outside, np.zeros((3, 3)))):
        A = disc.assemble("kelvin_traction", targets=targets, params=(0.3,))
        total = A.reshape(len(targets), 3, -1, 3).sum(axis=2)
        np.testing.assert_allclose(total, np.broadcast_to(expected, total.shape), atol=1e-6)


def test_unbalanced_traction_is_projected_and_the_imbalance_reported():
    ec = elastic_compliance(icosphere(2), 0.3)
    t = ec.mesh.node_normals @ LOADS["random"]
    push = np.array([0.2, -0.1, 0.4])
    twist = 0.05 * np.cross([0.3, 1.0, -0.2], ec.mesh.nodes - ec.mesh.centroid)  # a net torque
    u0, imb0 = ec.displacement(t)
    u1, imb1 = ec.displacement(t + push)
    np.testing.assert_allclose(imb0.force, 0.0, atol=1e-12)
    np.testing.assert_allclose(imb1.force, push * ec.disc.weights.sum(), rtol=1e-12)
    np.testing.assert_allclose(imb1.torque, 0.0, atol=1e-10)
    np.testing.assert_allclose(u1, u0, atol=1e-10)
    u2, imb2 = ec.displacement(t + twist)
    assert np.linalg.norm(imb2.torque) > 0.1
    # a rigid-mode traction is removed whole: no node singled out, the response unchanged
    np.testing.assert_allclose(u2, u0, atol=1e-9 * np.abs(u0).max())


def test_lab_frame_displacement_is_the_rotated_body_frame_one():
    ec = elastic_compliance(spheroid("oblate", 0.5, 2), 0.3)
    R = inclination_rotation(35.0) @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    for load in LOADS.values():
        assert patch_error(ec, load, rotation=R) < 2e-4


def test_rigid_sphere_traction_in_shear_makes_a_45_degree_ellipsoid():
    mesh = icosphere(2)
    f = RigidBodySolver(mesh).mobility(shear_rate=1.0).traction
    Ca = 0.05
    u, imbalance = elastic_compliance(mesh, 0.3).displacement(f, shear_modulus=1.0 / Ca)
    assert imbalance.relative(1.0) < 1e-10
    deformed = mesh.moved(mesh.nodes + u)
    D, theta = taylor_deformation(deformed)
    assert D == pytest.approx(1.25 * Ca, rel=1.5e-3)  # measured -4.8e-4 at level 2
    assert theta == pytest.approx(45.0, abs=1e-4)  # measured 1.7e-5 degree
    # no first-order volume change (int x.t dS = 0 for this traction): only the geometric
    # -D^2 of the ellipsoid the linear displacement makes (measured dV + D^2 = 9.8e-7)
    dV = deformed.volume / mesh.volume - 1.0
    assert abs(dV + D**2) < 5e-6


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=6, max_size=6), st.floats(0.0, 0.499), st.floats(0.1, 10))
def test_linear_stress_and_strain_are_inverse(vals, nu, G):
    e = np.zeros((3, 3))
    e[np.triu_indices(3)] = vals
    e = e + np.triu(e, 1).T
    np.testing.assert_allclose(linear_strain(linear_stress(e, G, nu), G, nu), e, atol=1e-9 * (1 + np.abs(e).max()))
    lam, mu = lame_parameters(G, nu)
    assert mu == G and lam == pytest.approx(2 * G * nu / (1 - 2 * nu))


@pytest.mark.parametrize("nu", [0.5, -0.1, 0.7])
def test_poisson_ratio_out_of_range_is_refused(nu):
    with pytest.raises(InputError, match=r"particle.poisson_ratio .* \[0, 0.5\)"):
        elastic_compliance(icosphere(1), nu)


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45])
def test_volume_change_obeys_bettis_reciprocal_theorem(nu):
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
    assert abs(xt) > 0.5
    assert dV == pytest.approx((1 - 2 * nu) / E * xt, rel=1e-2)


@pytest.mark.parametrize("order", [1, 2])
def test_traction_is_the_inverse_of_displacement_on_the_balanced_subspace(order):
    ec = elastic_compliance(spheroid("prolate", 0.6, 1), 0.3, order=order)
    t = np.random.default_rng(5).normal(size=ec.mesh.nodes.shape)
    R = inclination_rotation(25.0)
    u, _ = ec.displacement(t, shear_modulus=2.0, rotation=R)
    t_bal, _ = ec.balance(ec._at_dofs(t @ R))
    back = ec.traction(u, shear_modulus=2.0, rotation=R)
    np.testing.assert_allclose(ec._at_dofs(back @ R), t_bal, atol=1e-10 * np.abs(t_bal).max())
    np.testing.assert_allclose(ec.displacement(back, shear_modulus=2.0, rotation=R)[0], u, atol=1e-10 * np.abs(u).max())
    # a rigid motion needs no load (u and the load are lab-frame here)
    x = (ec.mesh.nodes - ec.mesh.centroid) @ R.T
    rigid = np.array([0.1, -0.3, 0.2]) + np.cross([0.4, 0.1, -0.2], x)
    np.testing.assert_allclose(ec.traction(u + rigid, shear_modulus=2.0, rotation=R), back, atol=1e-9 * np.abs(back).max())


def test_traction_of_a_uniform_strain_is_the_patch_traction():
    """u = eps.x is exact elasticity: its traction is sigma(eps).n on any shape."""
    ec = elastic_compliance(spheroid("oblate", 0.6, 2), 0.3)
    eps = np.array([[0.1, 0.2, 0.0], [0.2, -0.3, 0.05], [0.0, 0.05, 0.2]])
    t = ec.traction((ec.mesh.nodes - ec.mesh.centroid) @ eps.T, shear_modulus=1.5)
    exact = ec.mesh.node_normals @ linear_stress(eps, 1.5, 0.3)
    assert np.abs(t - exact).max() < 2e-3 * np.abs(exact).max()
