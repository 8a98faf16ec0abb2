"""The deformation-velocity building blocks against identities and exact Stokes/elastic results."""

import numpy as np
import pytest

from bemsweep.deformation import DeformationModel, SurfaceVelocitySolver, double_layer, point_source
from bemsweep.elastic import elastic_compliance
from bemsweep.fluid import RigidBodySolver
from bemsweep.geometry import ellipsoid_mesh, icosphere, inclination_rotation, place
from bemsweep.operators import Discretisation
from bemsweep.timesteppers import SCHEMES, largest_stable_dt

NU = 0.3


def rigid_velocity_error(level, wall, height):
    """Max |v - (U + Omega x r)| / max |U + Omega x r| for a free tilted triaxial ellipsoid:
    the rigid mobility's traction must give back the rigid motion."""
    mesh = place(ellipsoid_mesh((1.3, 1.0, 0.8), level), inclination_rotation(30.0), height=height)
    m = RigidBodySolver(mesh, wall=wall).mobility()
    sv = SurfaceVelocitySolver(mesh, wall=wall)
    rigid = m.velocity + np.cross(m.angular_velocity, sv.disc.targets - mesh.centroid)
    return np.abs(sv.surface_velocity(m.traction) - rigid).max() / np.abs(rigid).max()


@pytest.mark.parametrize("wall, height", [(False, 0.4), (True, 1.5), (True, 3.0)])
def test_rigid_mobility_traction_gives_back_the_rigid_motion(wall, height):
    errs = [rigid_velocity_error(L, wall, height) for L in (1, 2)]
    assert errs[1] < 5e-3, errs
    assert errs[0] / errs[1] > 3.0, errs  # O(h^2): a factor 4 per level


def test_uniform_traction_on_a_sphere_is_stokes_drag():
    """A sphere translating at U in fluid at rest carries f = -(3 mu / 2a) U (drag 6 pi mu a U)."""
    sv = SurfaceVelocitySolver(icosphere(2))
    U = np.array([0.3, -0.2, 0.5])
    still = np.zeros((sv.disc.ndof, 3))
    v = sv.surface_velocity(np.tile(-1.5 * U, (sv.disc.ndof, 1)), ambient=still)
    np.testing.assert_allclose(v, np.broadcast_to(U, v.shape), atol=2e-4)


@pytest.mark.parametrize("wall", [False, True])
def test_double_layer_identities(wall):
    """Raw principal value of the stress kernel: -4 pi per block row, to O(h^2); the
    operator then maps a translation to -1/2 of it exactly and a rotation to -1/2 of it
    to discretisation accuracy (with the wall this checks the block transpose)."""
    errs = []
    for level in (1, 2):
        mesh = place(icosphere(level), inclination_rotation(20.0), height=1.4 if wall else 0.0)
        disc = Discretisation(mesh, 1)
        n = disc.ndof
        raw = disc.assemble("stress_flux", wall=wall).reshape(n, 3, n, 3).sum(axis=2)
        errs.append(np.abs(raw + 4 * np.pi * np.eye(3)).max() / (4 * np.pi))
        K = double_layer(disc, wall)
        c = np.array([0.2, -0.7, 0.4])
        np.testing.assert_allclose(K @ np.tile(c, n), -0.5 * np.tile(c, n), atol=1e-12)
        rot = np.cross([0.3, 1.0, -0.5], disc.targets - mesh.centroid).reshape(-1)
        rel = np.abs(K @ rot + 0.5 * rot).max() / np.abs(rot).max()
        assert rel < (3e-2 if level == 1 else 8e-3), (level, rel)
    assert errs[1] < 5e-3 and errs[0] / errs[1] > 3.0, errs


def test_wall_point_source_is_a_no_slip_stokes_source():
    """Flux 4 pi, divergence-free, Stokes equations (lap u = grad p, by differences), zero on the wall."""
    c = np.array([0.2, -0.1, 1.3])
    pts = np.array([[0.9, 0.4, 0.7], [-0.5, 0.3, 2.0], [0.1, -0.8, 0.4]])
    h = 1e-3
    n = np.tile([0.0, 0.6, 0.8], (3, 1))

    def velocity(p):
        return point_source(c, p, n[: len(p)], wall=True)[0]

    def gradient(p, step):
        g = np.empty((len(p), 3, 3))
        for k in range(3):
            e = np.eye(3)[k] * step
            g[:, :, k] = (velocity(p + e) - velocity(p - e)) / (2 * step)
        return g

    def pressure(p):  # from the traction's normal part: f = (grad u + grad u^T) n - p n
        g = gradient(p, 1e-4)
        f = point_source(c, p, n, wall=True)[1]
        return np.einsum("qjk,qk,qj->q", g + g.transpose(0, 2, 1), n, n) - np.einsum("qj,qj->q", f, n)

    g = gradient(pts, h)
    assert np.abs(np.einsum("qkk->q", g)).max() < 1e-5
    lap = sum((velocity(pts + h * e) - 2 * velocity(pts) + velocity(pts - h * e)) / h**2 for e in np.eye(3))
    grad_p = np.stack([(pressure(pts + h * e) - pressure(pts - h * e)) / (2 * h) for e in np.eye(3)], axis=1)
    assert np.abs(lap - grad_p).max() < 1e-4 * np.abs(lap).max()
    assert np.abs(point_source(c, np.array([[0.3, 0.5, 0.0], [-2.0, 1.0, 0.0]]), np.zeros((2, 3)), True)[0]).max() < 1e-15
    pts_, nrm, w = icosphere(3).transformed(translation=c).rule(8)
    for wall in (False, True):
        u, _ = point_source(c, pts_.reshape(-1, 3), nrm.reshape(-1, 3), wall)
        flux = np.sum(np.einsum("qk,qk->q", u, nrm.reshape(-1, 3)) * w.reshape(-1))
        assert flux == pytest.approx(4 * np.pi, rel=1e-9)


def sphere_modes(x):
    """Exact relaxation modes of an elastic sphere (radius 1) in viscous fluid, with lambda Ca:
    - uniform strain E.x: elastic traction 2G E.n, the fluid's -3 mu A.n for v = A.x: -2/3;
    - toroidal l = 2, x x grad(xy): traction G (l - 1) u, the fluid's -mu (l + 2) v: -1/4;
    - breathing x: traction 3K n, a source flow's -4 mu Q n: -3K/(4G) = -(1 + nu)/(2 (1 - 2 nu))."""
    shear = np.array([[0, 0, 1.0], [0, 0, 0], [1.0, 0, 0]])
    toroidal = np.stack([-x[:, 0] * x[:, 2], x[:, 1] * x[:, 2], x[:, 0] ** 2 - x[:, 1] ** 2], axis=1)
    return {"strain": (x @ shear.T, -2 / 3), "toroidal": (toroidal, -0.25),
            "breathing": (x, -(1 + NU) / (2 * (1 - 2 * NU)))}


@pytest.fixture(scope="module")
def sphere_models():
    """Level-1 sphere, quadratic displacement, the fluid at linear density (corners)."""
    body = icosphere(1)
    ec = elastic_compliance(body, NU)
    return {Ca: DeformationModel(ec, 1.0 / Ca) for Ca in (0.05, 0.1)}


def mode_rates(model, fluid=None):
    """Rayleigh quotient lambda Ca of each exact mode and the residual |u_dot - lambda u| / |lambda u|."""
    body = model.body
    fluid = fluid or model.fluid(body)
    out = {}
    for name, (u, exact) in sphere_modes(body.nodes).items():
        u = 1e-3 * u
        r = model.rate(np.zeros(3), np.eye(3), u, shear_rate=0.0, fluid=fluid)
        lam = np.sum(r.displacement_rate * u) / np.sum(u * u)
        out[name] = (lam / model.shear_modulus, exact, np.abs(r.displacement_rate - lam * u).max() / np.abs(lam * u).max())
        np.testing.assert_allclose(r.velocity, 0.0, atol=1e-9)  # a pure deformation does not move the body
        np.testing.assert_allclose(r.angular_velocity, 0.0, atol=1e-9)
    return out


#: measured relative errors of the relaxation rates, quadratic displacement with the fluid
#: at linear density (strain, toroidal, breathing): level 1 3.4e-4, 4.7e-2, 2.3e-2;
#: level 2 1.2e-3, 1.3e-2, 8.7e-3.  The shear (strain) mode, which sets the tank-treading
#: shape, is exact to 1e-3; the others converge at O(h^2) with the linear density.
RATE_ERRORS = {1: (3.4e-4, 4.7e-2, 2.3e-2), 2: (1.2e-3, 1.3e-2, 8.7e-3)}


def test_sphere_relaxation_rates_are_the_exact_ones_and_scale_with_1_over_ca(sphere_models):
    rates = {Ca: mode_rates(m) for Ca, m in sphere_models.items()}
    fine = mode_rates(DeformationModel(elastic_compliance(icosphere(2), NU), 20.0))
    for k, name in enumerate(("strain", "toroidal", "breathing")):
        lam_ca, exact, resid = rates[0.05][name]
        for level, (lam, ex, res) in ((1, (lam_ca, exact, resid)), (2, fine[name])):
            err = abs(lam / ex - 1)
            measured = RATE_ERRORS[level][k]
            assert 0.7 * measured < err < 1.3 * measured, (name, level, err)
            assert res < 6e-2 if level == 1 else 3e-2, (name, level, res)  # an eigenvector, not just a quotient
        assert rates[0.1][name][0] == pytest.approx(lam_ca, rel=1e-10)  # lambda Ca independent of Ca
    # O(h^2) where it is not exact: toroidal 3.7x, breathing 2.6x per level
    assert abs(rates[0.05]["toroidal"][0] / -0.25 - 1) / abs(fine["toroidal"][0] / -0.25 - 1) > 3.0


def test_relaxation_rates_converge_with_linear_elements():
    """Linear displacement and velocity, levels 1 and 2: the errors fall at O(h^2)."""
    errs = []
    for level in (1, 2):
        model = DeformationModel(elastic_compliance(icosphere(level), NU, order=1), 20.0)
        errs.append([abs(lam / exact - 1) for lam, exact, _ in mode_rates(model).values()])
    errs = np.array(errs)
    assert errs[1, :2].max() < 4e-2, errs
    assert (errs[0, :2] / errs[1, :2]).min() > 2.5, errs  # strain and toroidal; breathing is exact to 1e-3
    assert errs[:, 2].max() < 1e-3, errs


def test_largest_stable_dt_is_set_by_the_breathing_mode_and_scales_with_ca(sphere_models):
    # every eigenvalue (dense, linear elements, 126 unknowns): relaxation only, no growing mode
    small = DeformationModel(elastic_compliance(icosphere(1), NU, order=1), 20.0)
    u0 = np.zeros_like(small.body.nodes)
    ev = small.spectrum(np.zeros(3), np.eye(3), u0)
    assert ev.real.max() < 1e-8 * np.abs(ev).max()
    assert np.abs(ev.imag).max() < 1e-2 * np.abs(ev).max()
    top = small.spectrum(np.zeros(3), np.eye(3), u0, count=8)  # Arnoldi = dense where it matters
    assert np.abs(top).max() == pytest.approx(np.abs(ev).max(), rel=1e-8)
    for s in SCHEMES:
        assert largest_stable_dt(top, s) == pytest.approx(largest_stable_dt(ev, s), rel=1e-8)
    dts = {}
    fluid = sphere_models[0.05].fluid(sphere_models[0.05].body)  # the same shape for both
    for Ca, m in sphere_models.items():
        ev = m.spectrum(np.zeros(3), np.eye(3), np.zeros_like(m.body.nodes), count=8, fluid=fluid)
        assert np.all(ev.real < 0) and np.abs(ev.imag).max() < 1e-2 * np.abs(ev).max()
        rho = np.abs(ev).max()
        # the stiffest mode is the breathing one, -3K/(4 mu): 3.27% high at level 1 (measured;
        # the linear density's O(h^2), see RATE_ERRORS)
        assert 1.030 < rho * Ca / ((1 + NU) / (2 * (1 - 2 * NU))) < 1.036
        dts[Ca] = {s: largest_stable_dt(ev, s) for s in SCHEMES}
        assert m.largest_stable_dt(np.zeros(3), np.eye(3), np.zeros_like(m.body.nodes), fluid=fluid) == \
            pytest.approx(dts[Ca]["euler"], rel=1e-6)
        assert dts[Ca]["euler"] == pytest.approx(2 / rho, rel=1e-6)
        assert dts[Ca]["ab2"] == pytest.approx(1 / rho, rel=1e-6)
        assert dts[Ca]["rk2"] == pytest.approx(2 / rho, rel=1e-6)
    for s in SCHEMES:
        assert dts[0.1][s] == pytest.approx(2 * dts[0.05][s], rel=1e-8)


def test_the_papers_steady_state_is_the_small_ca_limit_of_the_coupled_model():
    """A sphere in shear holding the paper's displacement (rigid-body traction, D = 5Ca/4)
    deforms no further to leading order: |u_dot| / |u_dot(u = 0)| = O(Ca), and it turns
    at Omega = 1/2 without translating."""
    body = icosphere(1)
    ec = elastic_compliance(body, NU)
    f = RigidBodySolver(body).mobility().traction  # at the corners: the coupling's own traction space
    ratios = []
    for Ca in (0.01, 0.04):
        m = DeformationModel(ec, 1.0 / Ca)
        u, _ = ec.displacement(f, shear_modulus=1.0 / Ca)
        start = m.rate(np.zeros(3), np.eye(3), np.zeros_like(u))
        steady = m.rate(np.zeros(3), np.eye(3), u)
        ratios.append(np.abs(steady.displacement_rate).max() / np.abs(start.displacement_rate).max())
        # Omega = 1/2 to the O(h^2) of fitting the rigid part at the corners: 2.08e-2 at level 1
        # (measured; 5.6e-3, 1.4e-3 at levels 2, 3), unchanged by the steady deformation
        assert 0.0200 < steady.angular_velocity[1] / 0.5 - 1 < 0.0215, steady.angular_velocity
        assert steady.angular_velocity[1] == pytest.approx(start.angular_velocity[1], abs=1e-5)
        np.testing.assert_allclose(steady.angular_velocity[[0, 2]], 0.0, atol=1e-8)
        np.testing.assert_allclose(steady.velocity, 0.0, atol=1e-8)
    # measured 5.84e-3 and 2.31e-2: the residual rate is O(Ca)
    assert 0.005 < ratios[0] < 0.007 and ratios[1] / ratios[0] == pytest.approx(4.0, rel=0.02), ratios


def test_the_wall_slows_the_breathing_mode_and_the_unbounded_rate_returns_far_from_it(sphere_models):
    """The source flow of a breathing sphere is hindered by the no-slip wall: its rate, the
    stiffest, falls below -3K/(4 mu) near the wall and returns to it far away (so does
    the largest stable step)."""
    Ca = 0.05
    m = DeformationModel(sphere_models[Ca].compliance, 1.0 / Ca, wall=True)
    u0 = np.zeros_like(m.body.nodes)
    free = (1 + NU) / (2 * (1 - 2 * NU))
    rho = {}
    for h in (1.5, 10.0):
        c = np.array([0.0, 0.0, h])
        ev = m.spectrum(c, np.eye(3), u0, count=8)
        assert np.all(ev.real < 0) and np.abs(ev.imag).max() < 1e-2 * np.abs(ev).max()
        rho[h] = np.abs(ev).max() * Ca
        assert largest_stable_dt(ev, "euler") == pytest.approx(2 * Ca / rho[h], rel=1e-6)
    # level 1: 1.5806 at h = 1.5, 1.6777 at h = 10 (measured), the free value 1.6782 there
    # (3.27% above the exact one at this level, see RATE_ERRORS)
    free_l1 = 1.0327 * free
    assert 0.93 * free_l1 < rho[1.5] < 0.95 * free_l1, rho
    assert rho[10.0] == pytest.approx(free_l1, rel=1e-3), rho
    r = m.rate(np.array([0.0, 0.0, 1.5]), np.eye(3), u0)
    assert r.velocity[0] > 0 and r.angular_velocity[1] > 0  # carried and turned by the shear
