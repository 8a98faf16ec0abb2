"""The exact homogeneous-deformation theory of a neo-Hookean ellipsoid in shear
(bemsweep.ellipsoid_theory) against its limits: Eshelby's tensors (sphere values,
identities, a direct Stokeslet quadrature), Jeffery's orbit and Kim & Karrila's stresslet
(rigid limit), the small-Ca sphere, incompressibility, objectivity and the tumbling and
trembling of a prolate spheroid.  Each tolerance sits next to the error measured."""

import numpy as np
import pytest
from scipy.linalg import sqrtm
from scipy.stats import special_ortho_group

import reference_rheology as ref
from bemsweep import ellipsoid_theory as et
from bemsweep.geometry import inclination_rotation, spheroid_semi_axes
from bemsweep.reference import jeffery_angle, jeffery_period

TRIAXIAL = np.array([1.6, 1.0, 0.625])
VOLUME = 4.0 * np.pi / 3.0
DELTA = np.eye(3)


def _traceless_basis():
    basis = []
    for i, j in ((0, 1), (0, 2), (1, 2)):
        b = np.zeros((3, 3))
        b[i, j] = b[j, i] = 1.0
        basis.append(b)
    return basis + [np.diag([1.0, -1.0, 0.0]), np.diag([1.0, 1.0, -2.0])]


def _inclusion_gradient(axes, eigenstrain, n_u=64, n_phi=128):
    """Velocity gradient at the centre of an ellipsoid carrying the eigen-strain-rate D* in a
    fluid of unit viscosity, by quadrature of Stokeslets: the polarization -2 D* ends at
    the surface as the force density f = 2 D*.n, and v(x) = int G(x - y) f(y) dS_y."""
    u, wu = np.polynomial.legendre.leggauss(n_u)
    phi = 2.0 * np.pi * np.arange(n_phi) / n_phi
    U, P = np.meshgrid(u, phi, indexing="ij")
    rho = np.sqrt(1.0 - U**2)
    y = np.stack([axes[0] * rho * np.cos(P), axes[1] * rho * np.sin(P), axes[2] * U], axis=-1)
    n_dS = np.prod(axes) * y / axes**2 * (wu[:, None] * 2.0 * np.pi / n_phi)[..., None]
    f = n_dS @ (2.0 * eigenstrain)  # force on the fluid times dS
    r = -y
    d = np.linalg.norm(r, axis=-1)[..., None, None, None]
    rr = r[..., :, None, None], r[..., None, :, None], r[..., None, None, :]
    dG = (-DELTA[:, :, None] * rr[2] + DELTA[:, None, :] * rr[1] + DELTA[None, :, :] * rr[0]) / d**3 \
        - 3.0 * rr[0] * rr[1] * rr[2] / d**5  # dG_ij / dx_l, index order (i, j, l)
    return np.einsum("qijl,qj->il", dG.reshape(-1, 3, 3, 3), f.reshape(-1, 3)) / (8.0 * np.pi)


# ------------------------------------------------------------------------- (1) Eshelby
def test_sphere_eshelby_tensor():
    """nu = 1/2 sphere: S_ijkl = (d_ik d_jl + d_il d_jk + d_ij d_kl)/5 (2/5 on traceless
    tensors: D = 5/3 D_inf for an inviscid drop, relaxation rate 2G/3mu), Pi = 0."""
    S, Pi = et.eshelby_tensors(np.ones(3))
    exact = (np.einsum("ik,jl->ijkl", DELTA, DELTA) + np.einsum("il,jk->ijkl", DELTA, DELTA)
             + np.einsum("ij,kl->ijkl", DELTA, DELTA)) / 5.0
    assert np.abs(S - exact).max() < 1e-14  # measured 1.1e-16
    assert np.abs(Pi).max() == 0.0
    I, Iij = et.eshelby_integrals(np.ones(3))
    assert np.abs(I - 4.0 * np.pi / 3.0).max() < 1e-14  # measured 0
    assert np.abs(Iij - 4.0 * np.pi / 5.0).max() < 1e-13  # measured 0


def test_eshelby_identities_triaxial():
    """Identities not used to build the tensors: sum I_i = 4 pi; the quadrature's I_ij
    against the Carlson divided difference (I_j - I_i)/(lam_i - lam_j); Mura's
    sum_j S_iijj = 3 I_i/(4 pi); the symmetries; and tr(S : E) = tr E."""
    I, Iij = et.eshelby_integrals(TRIAXIAL)
    lam = TRIAXIAL**2
    assert abs(I.sum() / (4.0 * np.pi) - 1.0) < 1e-14  # measured 0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert abs(Iij[i, j] * (lam[i] - lam[j]) / (I[j] - I[i]) - 1.0) < 1e-13  # measured 2.2e-16
    S, Pi = et.eshelby_tensors(TRIAXIAL)
    row = np.einsum("iijj->ij", S).sum(axis=1)
    assert np.abs(row - 3.0 * I / (4.0 * np.pi)).max() < 1e-14  # measured 2.2e-16
    assert np.abs(np.einsum("iikl->kl", S) - DELTA).max() < 1e-14  # measured 2.2e-16
    assert np.abs(S - S.transpose(1, 0, 2, 3)).max() == 0.0
    assert np.abs(S - S.transpose(0, 1, 3, 2)).max() == 0.0
    assert np.abs(Pi + Pi.transpose(1, 0, 2, 3)).max() == 0.0
    assert np.abs(Pi - Pi.transpose(0, 1, 3, 2)).max() == 0.0


def test_eshelby_against_stokeslet_quadrature():
    """S : D* and Pi : D* are the symmetric and antisymmetric interior velocity gradient
    of a triaxial inclusion: checked against direct Stokeslet quadrature over its surface
    for each traceless D* (independent of Mura's formulas and of the rigid-limit sign)."""
    S, Pi = et.eshelby_tensors(TRIAXIAL)
    worst = 0.0
    for E in _traceless_basis():
        grad = _inclusion_gradient(TRIAXIAL, E)
        sym, skew = 0.5 * (grad + grad.T), 0.5 * (grad - grad.T)
        worst = max(worst, np.abs(sym - np.einsum("ijkl,kl->ij", S, E)).max(),
                    np.abs(skew - np.einsum("ijkl,kl->ij", Pi, E)).max())
    assert worst < 1e-12  # measured 8.3e-15 (64 x 128 nodes; 2.7e-10 with 32 x 64)


def test_eshelby_degenerate_limits():
    """Spheroids and spheres need no special case: transverse isotropy at a2 = a3
    (S_2323 = (S_2222 - S_2233)/2, Pi_2323 = 0) and continuity as two axes merge."""
    S, Pi = et.eshelby_tensors([2.0, 1.0, 1.0])
    assert abs(S[1, 2, 1, 2] - 0.5 * (S[1, 1, 1, 1] - S[1, 1, 2, 2])) < 1e-15  # measured 2.8e-17
    assert Pi[1, 2, 1, 2] == 0.0
    for base in ([2.0, 1.0, 1.0], [1.0, 1.0, 1.0]):
        S0, P0 = et.eshelby_tensors(base)
        S1, P1 = et.eshelby_tensors(np.array(base) + [0.0, 0.0, 1e-7])
        assert np.abs(S1 - S0).max() < 1e-7 and np.abs(P1 - P0).max() < 1e-7  # measured 3.4e-8, 2.3e-8


# ------------------------------------------------------------------------ (2) rigid limit
@pytest.mark.parametrize("r", [0.5, 0.3])
def test_rigid_limit_is_jeffery(r):
    """Ca = 0 (the torque-free rigid particle, D = 0): the inclination follows
    bemsweep.reference.jeffery_angle over a full turn and the half-turn time is
    jeffery_period.  (Samples avoid t = T/2: jeffery_angle jumps by -2 pi exactly there.)"""
    axes = spheroid_semi_axes("prolate", r)
    T = 2.0 * jeffery_period(r)
    traj = et.ellipsoid_trajectory(axes, 0.0, T, n_out=800)
    assert np.abs(traj.inclination - jeffery_angle(r, traj.t)).max() < 1e-8  # measured 1.9e-9
    assert abs(traj.inclination[-1] + 2.0 * np.pi) < 1e-8  # measured 1.9e-9
    orbit = et.spheroid_orbit(r, 0.0)
    assert orbit.regime == "tumbling"
    assert abs(orbit.period / jeffery_period(r) - 1.0) < 1e-8  # measured 2e-10 (r = 0.5), 1.4e-9 (0.3)


def test_small_ca_approaches_rigid_linearly():
    """The elastic equations go continuously to the rigid mode: over a half turn the
    inclination differs from the rigid one by c Ca, c = 1.82 (r = 0.5)."""
    axes = spheroid_semi_axes("prolate", 0.5)
    T = jeffery_period(0.5)
    rigid = et.ellipsoid_trajectory(axes, 0.0, T, n_out=400)
    dev = [np.abs(et.ellipsoid_trajectory(axes, ca, T, n_out=400, rtol=1e-9, atol=1e-11).inclination
                  - rigid.inclination).max() for ca in (1e-3, 2e-3)]
    assert abs(dev[1] / dev[0] - 2.0) < 0.01  # measured 1.9957
    assert 1.7e-3 < dev[0] < 1.95e-3  # measured 1.824e-3


@pytest.mark.parametrize("shape,r", [("prolate", 0.5), ("oblate", 0.5), ("prolate", 0.3)])
def test_rigid_stresslet_is_kim_karrila(shape, r):
    """Rigid stresslet 2 mu V S^-1 : D_inf against Kim & Karrila's resistance functions
    with Jeffery's rotation (tests/reference_rheology.py, route A) at several inclinations."""
    axes = spheroid_semi_axes(shape, r)
    for deg in (0.0, 30.0, -61.0, 90.0):
        S = et.ellipsoid_stresslet(inclination_rotation(deg), axes, 0.0)
        reference = ref.stresslet(shape, r, np.radians(deg))
        assert np.abs(S - reference).max() < 1e-12 * np.abs(reference).max()  # measured 1.7e-15


# ------------------------------------------------------------------- (3) small-Ca sphere
def test_small_ca_sphere():
    """D = 5Ca/4 and theta = pi/4 - 3Ca/4.  The next terms are O(Ca^3), not O(Ca^2): the
    mirror z -> -z maps Ca to -Ca, so D and theta - pi/4 are odd in Ca.  Measured:
    D = 5Ca/4 - 1.100 Ca^3, theta = pi/4 - 3Ca/4 + 0.526 Ca^3 (the linear Jeffreys-type
    model of docs/theory.md gives -45/32 and +9/16)."""
    errors = []
    for ca in (0.01, 0.02):
        D, theta = et.steady_sphere(ca)
        errors.append((D - 1.25 * ca, theta - (np.pi / 4.0 - 0.75 * ca)))
    (eD1, eT1), (eD2, eT2) = errors
    assert abs(eD2 / eD1 / 8.0 - 1.0) < 0.1  # measured ratio 7.996
    assert abs(eT2 / eT1 / 8.0 - 1.0) < 0.1  # measured ratio 7.997
    assert -1.15 < eD1 / 0.01**3 < -1.05  # measured -1.100
    assert 0.50 < eT1 / 0.01**3 < 0.55  # measured 0.526


def test_small_ca_sphere_rheology():
    """N1 = 25 Ca/2 (docs/theory.md section 8), [eta] = 5/2 + O(Ca^2), and the first-order
    N2, which a linear model cannot fix: N2/Ca -> -25/7."""
    values = []
    for ca in (0.01, 0.02):
        B = et.steady_sphere_stretch(ca)
        S = et.ellipsoid_stresslet(np.real(sqrtm(B)), np.ones(3), ca) / VOLUME
        values.append(((S[0, 0] - S[2, 2]) / ca - 12.5, S[0, 2] - 2.5, (S[2, 2] - S[1, 1]) / ca + 25.0 / 7.0))
    (n1a, eta_a, n2a), (n1b, eta_b, n2b) = values
    assert abs(n1a) < 1.2e-3 and abs(n1b / n1a / 4.0 - 1.0) < 0.01  # measured -9.42e-4, ratio 3.998
    assert -5.5e-4 < eta_a < -5.0e-4 and abs(eta_b / eta_a / 4.0 - 1.0) < 0.01  # measured -5.229e-4, 3.999
    assert abs(n2a) < 1e-3 and abs(n2b / n2a / 4.0 - 1.0) < 0.01  # measured 3.9e-4, ratio 4.0


def test_rigid_sphere_einstein():
    S = et.ellipsoid_stresslet(special_ortho_group.rvs(3, random_state=3), np.ones(3), 0.0) / VOLUME
    assert abs(S[0, 2] - 2.5) < 1e-14 and np.abs(S - 2.5 * (et.SHEAR + et.SHEAR.T)).max() < 1e-14  # measured 8.9e-16


# ---------------------------------------------------------------- (4) incompressibility
def test_incompressible():
    """det F = 1 to the integrator's tolerance (tr L = 0 to round-off) for a triaxial
    particle through large strain (D up to 0.7)."""
    traj = et.ellipsoid_trajectory(TRIAXIAL, 0.3, 20.0, orientation=30.0, n_out=201)
    L = et.ellipsoid_rates(traj.F[-1], TRIAXIAL, 0.3)
    assert abs(np.trace(L)) < 1e-14  # measured 2.2e-16
    assert np.abs(np.linalg.det(traj.F) - 1.0).max() < 5e-9  # measured 2.4e-9 (~24 rtol: 1.3e-8 at 1e-9)
    assert 0.73 < traj.deformation.max() < 0.76  # measured 0.747


# ----------------------------------------------------------------------- (5) objectivity
def test_frame_indifference():
    """Rotating the particle and the far field together rotates L: L(QF; Q L_inf Q^T) =
    Q L(F; L_inf) Q^T, for a triaxial particle far from any symmetry."""
    rng = np.random.default_rng(7)
    F = sqrtm(np.eye(3) + 0.4 * (lambda a: a + a.T)(rng.normal(size=(3, 3)))).real
    F = F @ special_ortho_group.rvs(3, random_state=5) / np.cbrt(np.linalg.det(F))
    Q = special_ortho_group.rvs(3, random_state=11)
    for ca in (0.0, 0.3):
        L = et.ellipsoid_rates(F, TRIAXIAL, ca)
        LQ = et.ellipsoid_rates(Q @ F, TRIAXIAL, ca, velocity_gradient=Q @ et.SHEAR @ Q.T)
        assert np.abs(LQ - Q @ L @ Q.T).max() < 1e-13  # measured 2.0e-15


def test_rotated_sphere_reaches_the_same_steady_state():
    """A sphere whose reference is rotated arbitrarily (in 3D) tank-treads to the steady
    state of steady_sphere."""
    ca = 0.2
    D, theta = et.steady_sphere(ca)
    for seed in (1, 2):
        R = special_ortho_group.rvs(3, random_state=seed)
        traj = et.ellipsoid_trajectory(np.ones(3), ca, 30.0, n_out=31, F0=R, rtol=1e-9, atol=1e-11)
        assert abs(traj.deformation[-1] - D) < 1e-7  # measured 2.1e-8
        assert abs(traj.inclination[-1] - theta) < 1e-7  # measured 1.3e-8


# ------------------------------------------------------ (7) prolate spheroid, r = 0.5
def test_prolate_tumbles_at_small_ca_and_trembles_at_large():
    """Gao et al. (2012): an initially prolate spheroid tumbles at small Ca and trembles
    at larger Ca; for r = 0.5 the boundary is near Ca = 0.277 (tumbling_boundary)."""
    low = et.spheroid_orbit(0.5, 0.1)
    assert low.regime == "tumbling"
    assert -0.55 < low.crossing_margin < -0.45  # measured -0.510
    assert 0.01 < low.period / jeffery_period(0.5) - 1.0 < 0.016  # measured 0.0133: slower than Jeffery
    high = et.spheroid_orbit(0.5, 0.5)
    assert high.regime == "trembling"
    lo, hi = high.theta_range
    assert 8.7 < np.degrees(lo) < 9.7 and 44.7 < np.degrees(hi) < 45.7, np.degrees([lo, hi])  # measured 9.2, 45.2
    assert 0.18 < high.deformation_range[0] < 0.21  # measured 0.194
    assert 9.5 < high.period < 10.5  # measured 9.983


@pytest.mark.parametrize("aspect_ratio", [0.25, 0.3, 0.5, 0.6, 0.8, 0.9])
def test_jefferys_angle_is_minus_k_pi_at_every_half_turn(aspect_ratio):
    """The reference's branch follows its reduced angle: at t = k T_half it is -k pi to
    round-off (it once jumped by 2 pi where w rounded just below pi: r = 0.8, k = 1)."""
    T = jeffery_period(aspect_ratio)
    k = np.arange(1, 6)
    np.testing.assert_allclose(jeffery_angle(aspect_ratio, k * T), -k * np.pi, rtol=0, atol=1e-12)  # measured <= 9e-16


def test_the_steady_spheres_rheology_has_its_small_ca_limits():
    """[eta] -> 5/2 - 5.23 Ca^2, N1 -> 25 Ca / 2, N2 -> -25 Ca / 7, the normal stresses' relative
    errors O(Ca^2) (measured at Ca = 0.01 and 0.02: [eta] - 5/2 = -5.229 and -5.227 Ca^2;
    N1 -7.5e-5, -3.0e-4; N2 -1.08e-4, -4.32e-4: ratios 4.0)."""
    out = {ca: et.steady_sphere_rheology(ca) for ca in (0.01, 0.02)}
    for ca, (eta, n1, n2) in out.items():
        assert -5.26 < (eta - 2.5) / ca**2 < -5.20, eta
    e1 = {ca: n1 / (12.5 * ca) - 1 for ca, (_, n1, _) in out.items()}
    e2 = {ca: n2 / (-25 * ca / 7) - 1 for ca, (_, _, n2) in out.items()}
    assert 3.8 < e1[0.02] / e1[0.01] < 4.2 and 3.8 < e2[0.02] / e2[0.01] < 4.2, (e1, e2)
    assert -1e-4 < e1[0.01] < -5e-5 and -1.3e-4 < e2[0.01] < -0.9e-4, (e1, e2)
