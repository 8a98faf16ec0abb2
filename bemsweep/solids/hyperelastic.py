"""Pure material laws of the compressible / incompressible neo-Hookean solid, mixed form.

Stored energy per reference volume, as a function of the deformation gradient F and an
independent pressure field p (the perturbed Lagrangian of the volumetric constraint):

    W(F, p) = (G/2) (I1bar - 3) + p (J - 1) - p^2 / (2 K),
    J = det F,  I1bar = J^(-2/3) tr(F^T F),  K = 2 G (1 + nu) / (3 (1 - 2 nu)).

Stationarity in p gives J - 1 = p / K: eliminating p returns the familiar compressible
neo-Hookean W = (G/2)(I1bar - 3) + (K/2)(J - 1)^2, and at nu = 1/2 (1/K = 0) the exact
constraint J = 1 with p its multiplier.  The code only ever uses 1/K (``bulk_compliance``),
so the incompressible body is the same formula with 1/K = 0, not a limit.

Linearised about F = I (F = I + grad u, p = K tr eps) the Cauchy stress is
2 G dev(eps) + K tr(eps) I: isotropic linear elasticity with the same G and nu.  p is the
mean Cauchy stress (tension positive); at nu = 1/2 it is the whole isotropic part.

Stresses (H = F^-T, cof F = J H):
    P     = dW/dF = G J^(-2/3) (F - (I1/3) H) + p J H               (first Piola)
    sigma = P F^T / J = G J^(-5/3) (B - (I1/3) I) + p I,  B = F F^T   (Cauchy)
    dW/dp = J - 1 - p / K
Consistent tangent dP/dF (A_iJkL = dP_iJ / dF_kL), written as four tensor products
that the assembly uses directly (``tangent_coefficients``):
    A = c1 d_ik d_JL + c2 (F_iJ H_kL + H_iJ F_kL) + c3 H_iJ H_kL + c4 H_iL H_kJ,
    c1 = G J^(-2/3),  c2 = -(2/3) c1,  c3 = (2/9) c1 I1 + p J,  c4 = (1/3) c1 I1 - p J;
and dP/dp = J H, d^2W/dp^2 = -1/K.

All functions are vectorised over leading axes: F (..., 3, 3), p (...).
"""

import numpy as np

from bemsweep.errors import InputError


def check_poisson_ratio(nu):
    """nu in [0, 1/2]; 1/2 is the exactly incompressible solid (the mixed form allows it)."""
    if not 0.0 <= nu <= 0.5:
        raise InputError(f"particle.poisson_ratio = {nu!r}: must be in [0, 0.5] for the neo-Hookean solid")
    return float(nu)


def bulk_compliance(shear_modulus, poisson_ratio):
    """1/K = 3 (1 - 2 nu) / (2 G (1 + nu)); exactly 0 at nu = 1/2."""
    nu = check_poisson_ratio(poisson_ratio)
    if not shear_modulus > 0:
        raise InputError(f"shear modulus {shear_modulus!r}: must be > 0")
    return 3.0 * (1.0 - 2.0 * nu) / (2.0 * shear_modulus * (1.0 + nu))


def determinant_and_cofactor(F):
    """(J, cof F) with cof F = J F^-T, by cross products of the columns (cheaper and
    better vectorised than a batched inverse; well defined for J <= 0 too)."""
    f0, f1, f2 = F[..., :, 0], F[..., :, 1], F[..., :, 2]
    cof = np.stack([np.cross(f1, f2), np.cross(f2, f0), np.cross(f0, f1)], axis=-1)
    J = np.einsum("...i,...i->...", f0, cof[..., :, 0])
    return J, cof


def kinematics(F):
    """(J, H = F^-T, I1 = tr F^T F) at each point."""
    J, cof = determinant_and_cofactor(F)
    H = cof / J[..., None, None]
    I1 = np.einsum("...ij,...ij->...", F, F)
    return J, H, I1


def energy(F, p, shear_modulus, kinv):
    """W(F, p) per reference volume (``kinv`` = 1/K)."""
    J, _, I1 = kinematics(F)
    return 0.5 * shear_modulus * (J ** (-2.0 / 3.0) * I1 - 3.0) + p * (J - 1.0) - 0.5 * kinv * p * p


def first_piola(F, p, shear_modulus):
    """P = dW/dF (..., 3, 3)."""
    J, H, I1 = kinematics(F)
    c1 = shear_modulus * J ** (-2.0 / 3.0)
    return c1[..., None, None] * (F - (I1 / 3.0)[..., None, None] * H) + (p * J)[..., None, None] * H


def pressure_residual(F, p, kinv):
    """dW/dp = J - 1 - p/K."""
    return np.linalg.det(F) - 1.0 - kinv * p


def cauchy_stress(F, p, shear_modulus):
    """sigma = P F^T / J = G J^(-5/3) (B - (I1/3) I) + p I (..., 3, 3), symmetric."""
    J = np.linalg.det(F)
    B = np.einsum("...iJ,...kJ->...ik", F, F)
    I1 = np.trace(B, axis1=-2, axis2=-1)
    dev = B - (I1 / 3.0)[..., None, None] * np.eye(3)
    return (shear_modulus * J ** (-5.0 / 3.0))[..., None, None] * dev + np.asarray(p)[..., None, None] * np.eye(3)


def tangent_coefficients(J, I1, p, shear_modulus):
    """(c1, c2, c3, c4) of dP/dF's decomposition (module docstring)."""
    c1 = shear_modulus * J ** (-2.0 / 3.0)
    pJ = p * J
    return c1, -2.0 / 3.0 * c1, 2.0 / 9.0 * c1 * I1 + pJ, c1 * I1 / 3.0 - pJ


def tangent(F, p, shear_modulus):
    """The consistent tangent dP/dF as (..., 9, 9): row iJ (= 3 i + J), column kL."""
    J, H, I1 = kinematics(F)
    c1, c2, c3, c4 = tangent_coefficients(J, I1, p, shear_modulus)
    e = lambda c: np.asarray(c)[..., None, None, None, None]
    d = np.einsum("ik,JL->iJkL", np.eye(3), np.eye(3))
    A = (e(c1) * d + e(c2) * (np.einsum("...iJ,...kL->...iJkL", F, H) + np.einsum("...iJ,...kL->...iJkL", H, F))
         + e(c3) * np.einsum("...iJ,...kL->...iJkL", H, H) + e(c4) * np.einsum("...iL,...kJ->...iJkL", H, H))
    return A.reshape(A.shape[:-4] + (9, 9))


def pressure_coupling(F):
    """dP/dp = J F^-T = cof F (..., 3, 3)."""
    return determinant_and_cofactor(F)[1]
