"""Exact homogeneous-deformation theory of an incompressible neo-Hookean ellipsoid in an
unbounded linear Stokes flow: the reference the BEM is read against away from the wall.

Sources: Roscoe, J. Fluid Mech. 28 (1967) 273 (steady state of an initially spherical
particle); Gao, Hu & Ponte Castaneda, J. Fluid Mech. 687 (2011) 209 and Phys. Rev. Lett.
108 (2012) (time-dependent theory, initially spheroidal particles); Eshelby, Proc.
R. Soc. A 241 (1957) 376 and Mura, Micromechanics of Defects in Solids (1987) sec. 11 (the
tensors S and Pi); Jeffery, Proc. R. Soc. A 102 (1922) 161 (the rigid limit).

Units and frame: equal-volume radius a = 1, shear rate 1, fluid viscosity mu = 1, so the
shear modulus is G = 1/Ca.  Simple shear u = z e_x: L_inf = e_x e_z, D_inf its symmetric
and W_inf its antisymmetric part (flow x, gradient z, vorticity y).

Equations implemented (repeated indices not summed unless written):

1. Kinematics.  x = F X maps the reference body (semi-axes a0_i along the body axes, at
   rest) to the current particle.  F(0) = R0, the initial orientation, so B = F F^T = I at
   t = 0.  The current particle is the ellipsoid x^T M^-1 x = 1 with M = F A0 F^T,
   A0 = diag(a0_i^2); dF/dt = L F with L = D + W uniform; det F = 1 because tr L = 0.

2. Interior stress (incompressible neo-Hookean): sigma = -p I + G B; only the deviator
   G B' (B' = B - tr(B)/3 I) enters, the pressure being fixed by incompressibility.

3. Equivalent inclusion (Eshelby 1957; the polarization method of Gao et al. 2011).  Fill the particle with the
   fluid (viscosity mu) plus a uniform eigen-strain-rate D* (traceless).  The interior
   fields are then, in the principal axes of M,
       D = D_inf + S : D*,        W = W_inf + Pi : D*,
   and the interior stress -p I + 2 mu (D - D*) must be the elastic one, so
       D* = D - (G / 2mu) B',   i.e.   (I - S) : D* = D_inf - (G / 2mu) B'.
   Eliminating D*: D = D_inf + S:(I - S)^-1:[D_inf - (G/2mu) B'] and
   W = W_inf + Pi:S^-1:(D - D_inf), the form of Gao et al. (derived and checked here
   independently: tests/test_ellipsoid_theory.py).
   Rigid limit (Ca = 0, mode of its own): D = 0, D* = -S^-1 : D_inf, giving Jeffery's
   W_ij = W_inf_ij + (a_j^2 - a_i^2)/(a_i^2 + a_j^2) D_inf_ij.

4. Eshelby tensors for nu = 1/2, principal axes a_i, lam_i = a_i^2 (Mura sec. 11):
       I_i  = 2 pi a1 a2 a3 int_0^inf ds / ((lam_i + s) Delta(s)),   Delta^2 = prod_k (lam_k + s)
            = (4 pi / 3) a1 a2 a3 R_D(lam_j, lam_k, lam_i)          (Carlson; sum_i I_i = 4 pi)
       I_ij = 2 pi a1 a2 a3 int_0^inf ds / ((lam_i + s)(lam_j + s) Delta(s))   (i != j)
       I_ii = (4 pi / lam_i - sum_{j != i} I_ij) / 3
       S_iiii = 3 lam_i I_ii / (4 pi),   S_iijj = lam_j I_ij / (4 pi),
       S_ijij = S_ijji = (lam_i + lam_j) I_ij / (8 pi),
       Pi_ijij = -Pi_jiij = (I_j - I_i) / (8 pi)   (= Pi_ijji),   all other components 0.
   The I_ij are done by a 145-node exp-sinh rule (s = c exp(pi/2 sinh tau)): it matches
   the Carlson divided difference (I_j - I_i)/(lam_i - lam_j) to round-off for axis ratios
   up to 1000 and, unlike it, is exact through spheroids and spheres (equal axes).  At a
   sphere S_ijkl = (d_ik d_jl + d_il d_jk + d_ij d_kl)/5 and Pi = 0.  S and Pi are checked
   against a direct Stokeslet quadrature of the inclusion in the tests.

5. Stresslet (Batchelor 1970 with a uniform interior stress):
       S_p = V (G B' - 2 mu D) = -2 mu V D*   (deviatoric part),
   so the rigid limit is S_p = 2 mu V S^-1 : D_inf (Jeffery's particle), [eta] = S_xz / V.

6. Observables as in bemsweep.geometry.metrics: the shear-plane block M_xz of M (the
   second moments of a solid ellipsoid are V M / 5) has eigenvalues L^2 >= B^2; the Taylor
   deformation is D = (L - B)/(L + B) and the inclination theta is the angle of the L axis
   from +x toward +z, unwrapped (modulo pi) along the trajectory.

7. Regimes of an initially spheroidal particle (in-plane: its symmetry axis starts in the
   shear plane and stays there by the y -> -y mirror).  Twice the inclination is the
   angle of v = (M_xx - M_zz, 2 M_xz): tumbling when v winds round the origin, trembling
   when it oscillates.  The boundary is where the orbit of v passes through the origin (a
   momentarily round section), found as a sign change of the smallest (M_xx - M_zz)/tr
   where M_xz = 0.  Measured (prolate, bemsweep's aspect ratio r = minor/major):
   Ca_c = 0.5293 (r = 0.3), 0.2768 (0.5), 0.1394 (0.7), 0.0874 (0.8), 0.0416 (0.9).
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares
from scipy.special import elliprd

from bemsweep.geometry.metrics import axis_rank, principal_axis, vorticity_angle
from bemsweep.geometry.shapes import orientation_rotation, spheroid_semi_axes

#: velocity gradient of u = z e_x (unit shear rate)
SHEAR = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
#: a shear-plane section rounder than this (Taylor D) has no inclination
ROUND = 1e-12

# exp-sinh nodes for the integrals I_ij: s = exp(pi/2 sinh tau), tau = k h, |tau| <= 4.5
_TAU = np.arange(-72, 73) / 16.0
_NODES = np.exp(0.5 * np.pi * np.sinh(_TAU))
_WEIGHTS = 0.5 * np.pi * np.cosh(_TAU) * _NODES / 16.0
_PAIRS = ((0, 1), (0, 2), (1, 2))


def eshelby_integrals(semi_axes):
    """(I_i, I_ij) of Mura's sec. 11 for the ellipsoid with these semi-axes (any order);
    I_ij is symmetric with its diagonal from the identity 3 I_ii + sum_j I_ij = 4 pi/lam_i."""
    a = np.asarray(semi_axes, dtype=float)
    lam = a * a
    abc = np.prod(a)
    I = (4.0 * np.pi / 3.0) * abc * elliprd(lam[[1, 2, 0]], lam[[2, 0, 1]], lam)
    c = np.cbrt(np.prod(lam))  # the rule's scale: lengths enter as ratios
    s = c * _NODES
    f = c * _WEIGHTS / np.sqrt(np.prod(lam[:, None] + s, axis=0))
    Iij = np.zeros((3, 3))
    for i, j in _PAIRS:
        Iij[i, j] = Iij[j, i] = 2.0 * np.pi * abc * np.sum(f / ((lam[i] + s) * (lam[j] + s)))
    for i in range(3):
        Iij[i, i] = (4.0 * np.pi / lam[i] - Iij[i].sum()) / 3.0
    return I, Iij


def _eshelby_components(semi_axes):
    """The non-zero components in the principal axes: N[i, j] = S_iijj, H[i, j] = S_ijij
    (i != j; the diagonal is unused) and P[i, j] = Pi_ijij."""
    lam = np.asarray(semi_axes, dtype=float) ** 2
    I, Iij = eshelby_integrals(semi_axes)
    N = lam[None, :] * Iij / (4.0 * np.pi)
    N[np.diag_indices(3)] *= 3.0
    H = (lam[:, None] + lam[None, :]) * Iij / (8.0 * np.pi)
    P = (I[None, :] - I[:, None]) / (8.0 * np.pi)
    return N, H, P


def eshelby_tensors(semi_axes):
    """(S, Pi) as 3x3x3x3 arrays in the principal axes: the interior strain rate and spin
    that a uniform eigen-strain-rate D* gives are S : D* and Pi : D* (nu = 1/2)."""
    N, H, P = _eshelby_components(semi_axes)
    S = np.zeros((3, 3, 3, 3))
    Pi = np.zeros((3, 3, 3, 3))
    for i in range(3):
        for j in range(3):
            S[i, i, j, j] = N[i, j]
            if i != j:
                S[i, j, i, j] = S[i, j, j, i] = H[i, j]
                Pi[i, j, i, j] = Pi[i, j, j, i] = P[i, j]
    return S, Pi


def _eigenstrain(N, H, rhs, kappa):
    """Traceless D* with (kappa I - S) : D* = rhs (rhs traceless, principal axes).  The
    diagonal block gets 1 1^T added: it leaves traceless solutions alone and makes the
    3x3 system regular (S maps traceless tensors to traceless ones)."""
    denominator = kappa - 2.0 * H
    np.fill_diagonal(denominator, 1.0)  # the diagonal is replaced below
    Dstar = rhs / denominator
    Dstar[np.diag_indices(3)] = np.linalg.solve(kappa * np.eye(3) - N + 1.0, np.diag(rhs))
    return Dstar


def interior_rates(shape_matrix, elastic_stress, velocity_gradient=SHEAR, rigid=False):
    """(L, D*) in the lab frame: the interior velocity gradient of an ellipsoid
    x^T M^-1 x = 1 with the uniform elastic stress ``elastic_stress`` (G B, units mu
    gammadot; its trace is dropped) in the far field ``velocity_gradient``, and the
    equivalent eigen-strain-rate.  ``rigid``: the torque-free rigid particle (D = 0)."""
    lam, Q = np.linalg.eigh(shape_matrix)
    N, H, P = _eshelby_components(np.sqrt(lam))
    Lp = Q.T @ velocity_gradient @ Q
    Dinf, Winf = 0.5 * (Lp + Lp.T), 0.5 * (Lp - Lp.T)
    Dinf -= np.trace(Dinf) / 3.0 * np.eye(3)
    if rigid:
        Dstar = _eigenstrain(N, H, Dinf, 0.0)  # -S : D* = D_inf
        D = np.zeros((3, 3))
    else:
        tau = Q.T @ elastic_stress @ Q
        tau -= np.trace(tau) / 3.0 * np.eye(3)
        Dstar = _eigenstrain(N, H, Dinf - 0.5 * tau, 1.0)
        D = Dinf + 2.0 * H * Dstar
        D[np.diag_indices(3)] = Dinf.diagonal() + N @ Dstar.diagonal()
    W = Winf + 2.0 * P * Dstar
    return Q @ (D + W) @ Q.T, Q @ Dstar @ Q.T


def _shape_and_stress(F, reference_axes, capillary_number):
    A0 = np.diag(np.asarray(reference_axes, dtype=float) ** 2)
    B = F @ F.T
    G = 0.0 if capillary_number == 0 else 1.0 / capillary_number
    return F @ A0 @ F.T, G * (B - np.trace(B) / 3.0 * np.eye(3))


def ellipsoid_rates(F, reference_axes, capillary_number, velocity_gradient=SHEAR):
    """Interior velocity gradient L (dF/dt = L F) of the particle with deformation gradient
    F from the reference body with semi-axes ``reference_axes`` along the body axes.
    ``capillary_number`` = mu gammadot / G; 0 gives the rigid particle."""
    M, tau = _shape_and_stress(np.asarray(F, dtype=float), reference_axes, capillary_number)
    return interior_rates(M, tau, velocity_gradient, rigid=capillary_number == 0)[0]


def ellipsoid_stresslet(F, reference_axes, capillary_number, velocity_gradient=SHEAR):
    """Particle stresslet (deviatoric, units mu gammadot a^3): V (G B' - 2 mu D) = -2 mu V D*.
    Its xz component over V is the intrinsic viscosity; rigid (Ca = 0): 2 mu V S^-1 : D_inf."""
    M, tau = _shape_and_stress(np.asarray(F, dtype=float), reference_axes, capillary_number)
    Dstar = interior_rates(M, tau, velocity_gradient, rigid=capillary_number == 0)[1]
    volume = 4.0 * np.pi / 3.0 * np.sqrt(np.linalg.det(M))
    return -2.0 * volume * Dstar


def shear_plane_section(M):
    """(D, theta): Taylor deformation (L - B)/(L + B) of the x-z block of the shape matrix
    and the inclination of its L axis from +x toward +z, in (-pi/2, pi/2] (radians)."""
    lam, vec = np.linalg.eigh(M[np.ix_([0, 2], [0, 2])])
    L, B = np.sqrt(lam[1]), np.sqrt(lam[0])
    theta = np.arctan2(vec[1, 1], vec[0, 1])
    theta = theta + np.pi if theta <= -0.5 * np.pi else theta - np.pi if theta > 0.5 * np.pi else theta
    return (L - B) / (L + B), theta


def unwrap_inclination(theta, deformation):
    """theta continued through half turns (modulo pi); NaN while the section is round."""
    out = np.full(len(theta), np.nan)
    previous = None
    for k, (th, d) in enumerate(zip(theta, deformation)):
        if d < ROUND:
            continue
        if previous is not None:
            th = th + np.pi * np.round((previous - th) / np.pi)
        out[k] = previous = th
    return out


@dataclass(frozen=True)
class EllipsoidTrajectory:
    t: np.ndarray            # (n,)
    F: np.ndarray            # (n, 3, 3) deformation gradient from the body-frame reference
    semi_axes: np.ndarray    # (n, 3) current semi-axes, descending
    inclination: np.ndarray  # (n,) radians, unwrapped; NaN while the shear-plane section is round
    deformation: np.ndarray  # (n,) Taylor D in the shear plane
    # (n,) degrees: the symmetry axis's angle to the vorticity, the axis as the BEM records it
    # (bemsweep.geometry.metrics.principal_axis of M ranked as body x is in the reference)
    vorticity_angle: np.ndarray


def _equations(reference_axes, capillary_number, velocity_gradient):
    """(A0, rhs) of dF/dt = L F, F packed row-major."""
    A0 = np.diag(np.asarray(reference_axes, dtype=float) ** 2)
    rigid = capillary_number == 0
    G = 0.0 if rigid else 1.0 / capillary_number

    def rhs(_, y):
        F = y.reshape(3, 3)
        L = interior_rates(F @ A0 @ F.T, G * (F @ F.T), velocity_gradient, rigid)[0]
        return (L @ F).ravel()

    return A0, rhs


def _solve(reference_axes, capillary_number, t_end, orientation, n_out, rtol, atol, method,
           velocity_gradient, F0, events=None, tilt=0.0):
    A0, rhs = _equations(reference_axes, capillary_number, velocity_gradient)
    F_start = orientation_rotation(orientation, tilt) if F0 is None else np.asarray(F0, dtype=float)
    n = n_out if n_out is not None else int(max(200, 40 * t_end)) + 1
    sol = solve_ivp(rhs, (0.0, t_end), F_start.ravel(), method=method, t_eval=np.linspace(0.0, t_end, n),
                    rtol=rtol, atol=atol, events=events)
    if not sol.success:
        raise RuntimeError(f"ellipsoid theory: {method} failed: {sol.message}")
    F = sol.y.T.reshape(-1, 3, 3)
    M = F @ A0 @ np.swapaxes(F, 1, 2)
    semi = np.sqrt(np.linalg.eigvalsh(M))[:, ::-1]
    D, theta = np.array([shear_plane_section(m) for m in M]).T
    rank = axis_rank(reference_axes)
    alpha = np.array([vorticity_angle(principal_axis(m, rank)) for m in M])
    return EllipsoidTrajectory(sol.t, F, semi, unwrap_inclination(theta, D), D, alpha), sol, A0, rhs


def ellipsoid_trajectory(reference_axes, capillary_number, t_end, orientation=0.0, n_out=None,
                         rtol=1e-10, atol=1e-12, method="LSODA", velocity_gradient=SHEAR, F0=None, tilt=0.0):
    """Integrate dF/dt = L F from the stress-free body rotated by
    ``bemsweep.geometry.orientation_rotation(orientation, tilt)`` (degrees; body x toward +z,
    then toward +y: the scene's particle.orientation and particle.tilt), or from ``F0``, sampled at ``n_out`` (default 40 per unit time) equal steps.  LSODA by
    default: it switches to BDF where the elastic relaxation (rate 2/(3 Ca)) is stiff and
    needed ~10x fewer evaluations than Radau at rtol 1e-10.  The sampled inclination is
    unwrapped between samples, so a section that passes nearly round between two samples
    can lose or gain a half turn there: ``spheroid_orbit`` counts turns by root finding."""
    return _solve(reference_axes, capillary_number, t_end, orientation, n_out, rtol, atol, method,
                  velocity_gradient, F0, tilt=tilt)[0]


def _sphere_rate(b, capillary_number):
    """dB/dt = L B + B L^T of an initially spherical particle (M = B), B packed as
    (xx, yy, zz, xy, xz, yz)."""
    B = np.array([[b[0], b[3], b[4]], [b[3], b[1], b[5]], [b[4], b[5], b[2]]])
    L = interior_rates(B, B / capillary_number)[0]
    R = L @ B + B @ L.T
    return np.array([R[0, 0], R[1, 1], R[2, 2], R[0, 1], R[0, 2], R[1, 2]]), B


def steady_sphere_stretch(capillary_number, t_settle=None):
    """Left Cauchy-Green tensor B (= the shape matrix M) of the steady tank-treading state of
    an initially spherical particle: dB/dt = 0 with det B = 1, solved by least squares from
    the state reached after ``t_settle`` (F itself keeps rotating)."""
    ca = float(capillary_number)
    t_settle = 20.0 + 20.0 * ca if t_settle is None else t_settle
    F = ellipsoid_trajectory(np.ones(3), ca, t_settle, n_out=2, rtol=1e-8, atol=1e-10).F[-1]
    B = F @ F.T
    b0 = np.array([B[0, 0], B[1, 1], B[2, 2], B[0, 1], B[0, 2], B[1, 2]])

    def residual(b):
        r, Bm = _sphere_rate(b, ca)
        return np.append(r, np.linalg.det(Bm) - 1.0)

    fit = least_squares(residual, b0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if np.max(np.abs(fit.fun)) > 1e-10:
        raise RuntimeError(f"steady_sphere(Ca = {ca}): no steady state (residual {np.max(np.abs(fit.fun)):.2g})")
    return _sphere_rate(fit.x, ca)[1]


def steady_sphere_rheology(capillary_number):
    """([eta], N1, N2) of the steady tank-treading sphere: its stresslet over mu gamma_dot V
    (any F with F F^T = B gives the same: the shape and the stress are B's)."""
    B = steady_sphere_stretch(capillary_number)
    S = ellipsoid_stresslet(np.linalg.cholesky(B), np.ones(3), capillary_number) / (4.0 * np.pi / 3.0)
    return S[0, 2], S[0, 0] - S[2, 2], S[2, 2] - S[1, 1]


def steady_sphere(capillary_number, t_settle=None):
    """(D, theta): Taylor deformation and inclination (radians) of the steady tank-treading
    shape of an initially spherical particle (Roscoe 1967)."""
    return shear_plane_section(steady_sphere_stretch(capillary_number, t_settle))


@dataclass(frozen=True)
class SpheroidOrbit:
    regime: str               # "tumbling", "trembling" or "tank_treading"
    period: float             # tumbling: time of a half turn; trembling: of one theta oscillation
    theta_range: tuple        # (min, max) inclination (radians) after the transient; tumbling: wrapped
    deformation_range: tuple  # (min, max) of the Taylor deformation after the transient
    crossing_margin: float    # see spheroid_orbit; < 0 while the axis turns past the gradient direction
    trajectory: EllipsoidTrajectory


def spheroid_orbit(aspect_ratio, capillary_number, shape="prolate", orientation=0.0, t_end=None,
                   transient=0.5, steady_tolerance=1e-3, rtol=1e-9, atol=1e-11, n_out=None):
    """In-plane motion of an initially spheroidal particle (bemsweep's equal-volume
    semi-axes, symmetry axis along body x), judged after ``transient`` * ``t_end``.

    The section's axis is the half angle of v = (M_xx - M_zz, 2 M_xz).  Its half turns are
    the crossings of the ray M_xz = 0, M_xx < M_zz (theta = +-pi/2), found by root finding
    (so a section that passes nearly round between samples is still counted); a net
    crossing means tumbling, otherwise theta oscillates (trembling) or stays within
    ``steady_tolerance`` radians (tank-treading).  ``crossing_margin`` is the smallest
    (M_xx - M_zz)/(M_xx + M_zz) where M_xz = 0 (+1 if M_xz never vanishes): it changes
    sign, continuously, where the orbit passes through a round section, which is the
    tumbling-to-trembling boundary (``tumbling_boundary``)."""
    axes = spheroid_semi_axes(shape, aspect_ratio)
    if t_end is None:
        r = float(aspect_ratio)
        t_end = 8.0 * np.pi * (r + 1.0 / r) + 30.0 * capillary_number
    A0 = np.diag(axes**2)

    def section_xz(_, y):
        F = y.reshape(3, 3)
        return (F @ A0 @ F.T)[0, 2]

    traj, sol, A0, rhs = _solve(axes, capillary_number, t_end, orientation, n_out, rtol, atol, "LSODA",
                                SHEAR, None, events=section_xz)
    start = transient * t_end
    keep = traj.t >= start
    t, D = traj.t[keep], traj.deformation[keep]
    d_range = (float(D.min()), float(D.max()))
    late = sol.t_events[0] >= start
    t_cross, y_cross = sol.t_events[0][late], sol.y_events[0][late]
    margin, turns, t_turns = 1.0, 0, []
    for tc, yc in zip(t_cross, y_cross):
        F = yc.reshape(3, 3)
        M = F @ A0 @ F.T
        v1 = (M[0, 0] - M[2, 2]) / (M[0, 0] + M[2, 2])
        margin = min(margin, v1)
        if v1 < 0:  # through theta = +-pi/2: + when theta decreases
            dM = rhs(tc, yc).reshape(3, 3) @ A0 @ F.T
            turns += int(np.sign(dM[0, 2] + dM[2, 0]))
            t_turns.append(tc)
    M = traj.F[keep] @ A0 @ np.swapaxes(traj.F[keep], 1, 2)
    psi = np.arctan2(2.0 * M[:, 0, 2], M[:, 0, 0] - M[:, 2, 2])  # twice the inclination
    if turns != 0:
        period = float(np.mean(np.diff(t_turns))) if len(t_turns) > 1 else np.nan
        wrapped = 0.5 * psi
        return SpheroidOrbit("tumbling", period, (float(wrapped.min()), float(wrapped.max())), d_range,
                             margin, traj)
    mean = np.angle(np.mean(np.exp(1j * psi)))
    phi = np.angle(np.exp(1j * (psi - mean)))  # no wrap: the orbit does not go round
    theta = 0.5 * (mean + phi)
    theta_range = (float(theta.min()), float(theta.max()))
    if np.ptp(theta) / 2 < steady_tolerance:
        return SpheroidOrbit("tank_treading", np.nan, theta_range, d_range, margin, traj)
    y = theta - theta.mean()
    i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    ups = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    period = float(np.mean(np.diff(ups))) if len(ups) > 1 else np.nan
    return SpheroidOrbit("trembling", period, theta_range, d_range, margin, traj)


def tumbling_boundary(aspect_ratio, ca_low, ca_high, shape="prolate", xtol=1e-4, **orbit_options):
    """Ca of the tumbling-to-trembling boundary between ``ca_low`` (tumbling) and
    ``ca_high`` (not): the root of ``spheroid_orbit(...).crossing_margin``."""
    def margin(ca):
        return spheroid_orbit(aspect_ratio, ca, shape, **orbit_options).crossing_margin

    return brentq(margin, ca_low, ca_high, xtol=xtol)
