"""The rigid particle in Stokes flow: mobility and resistance from one single-layer operator.

Single layer of the first kind (``physics.md`` section 3a), for x on the surface S:

    -(1/(8 pi mu)) int_S G^W(x, y) f(y) dS(y) = U + Omega x (x - x_c) - u_inf(x)

with f = sigma . n the traction on the particle (n out of the body).  The operator has
the null space f = n (a surface pressure does nothing to a rigid body); the constraint
int f . n dS = 0 with a multiplier in the velocity rows removes it.  The mobility
problem adds U, Omega as unknowns and the force- and torque-free conditions.

One :class:`RigidBodySolver` per placed mesh: the operator is assembled once and each
bordered system is LU-factorised on first use, then reused for every right-hand side.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from bemsweep.operators import DEFAULT_ELEMENTS, Discretisation, element_type
from bemsweep.quadrature import QuadratureOptions


def cross_matrix(r):
    """``[r]_x`` with ``[r]_x v = r x v``, for (..., 3) arrays."""
    r = np.asarray(r, dtype=float)
    z = np.zeros(r.shape[:-1])
    return np.stack(
        [
            np.stack([z, -r[..., 2], r[..., 1]], -1),
            np.stack([r[..., 2], z, -r[..., 0]], -1),
            np.stack([-r[..., 1], r[..., 0], z], -1),
        ],
        -2,
    )


def shear_flow(points, shear_rate):
    """Ambient simple shear ``u = shear_rate * z e_x`` at (n, 3) points."""
    u = np.zeros_like(points)
    u[:, 0] = shear_rate * points[:, 2]
    return u


@dataclass(frozen=True)
class RigidMotion:
    """Result of a mobility or resistance solve (lab frame, flow units)."""

    velocity: np.ndarray  # U of the reference point
    angular_velocity: np.ndarray  # Omega
    force: np.ndarray  # hydrodynamic force on the particle
    torque: np.ndarray  # about the reference point
    traction: np.ndarray  # (ndof, 3) f = sigma . n at the collocation points, p = 0 at infinity
    stresslet: np.ndarray  # (3, 3), symmetric and traceless
    null_multiplier: float  # coefficient of the null-space column; ~0 for a consistent solve
    interior_pressure: float  # the density's constant pressure part, removed from the traction


class RigidBodySolver:
    """Mobility and resistance of one rigid body shape at one position.

    ``wall`` puts the plane no-slip wall at z = 0 (Blake's image system).  ``center`` is
    the reference point for rotations and torques (default: the volume centroid).
    """

    def __init__(self, mesh, *, wall=False, viscosity=1.0, elements=DEFAULT_ELEMENTS,
                 quadrature=None, center=None, validate=True):
        curved, order = element_type(elements)
        if curved != mesh.curved:
            raise ValueError(f"elements = {elements!r} needs a {'curved' if curved else 'flat'} mesh")
        if validate:
            mesh.validate(wall=wall)
        self.mesh = mesh
        self.wall = bool(wall)
        self.viscosity = float(viscosity)
        self.disc = Discretisation(mesh, order, quadrature or QuadratureOptions())
        self.center = mesh.centroid if center is None else np.asarray(center, dtype=float)

    @cached_property
    def single_layer(self):
        """``-(1/(8 pi mu)) int G^W phi_a`` as a (3 ndof, 3 ndof) matrix."""
        return self.disc.assemble("single_layer", wall=self.wall) * (-1.0 / (8.0 * np.pi * self.viscosity))

    # ------------------------------------------------------------ functionals
    @cached_property
    def _functionals(self):
        """Rows F (3, 3n), T (3, 3n), Q (1, 3n) with F f = int f, T f = int r x f,
        Q f = int f . n, r = x - center."""
        C, M = self.disc.rigid_functionals(self.center)
        return C[:3], C[3:], self.disc.normal_weights.reshape(1, -1), M

    @cached_property
    def _rigid_columns(self):
        """Velocity at the targets of U (3n, 3) and of Omega (3n, 3)."""
        r = self.disc.targets - self.center
        n = len(r)
        cu = np.tile(np.eye(3), (n, 1))
        co = -cross_matrix(r).reshape(3 * n, 3)  # Omega x r = -[r]_x Omega
        return cu, co

    @cached_property
    def _null_column(self):
        return self.disc.target_normals.reshape(-1, 1)

    @cached_property
    def mobility_lu(self):
        S = self.single_layer
        n3 = S.shape[0]
        F, T, Q, _ = self._functionals
        cu, co = self._rigid_columns
        A = np.zeros((n3 + 7, n3 + 7))
        A[:n3, :n3] = S
        A[:n3, n3 : n3 + 3] = -cu
        A[:n3, n3 + 3 : n3 + 6] = -co
        A[:n3, n3 + 6 :] = self._null_column
        A[n3 : n3 + 3, :n3] = F
        A[n3 + 3 : n3 + 6, :n3] = T
        A[n3 + 6 :, :n3] = Q
        return sla.lu_factor(A, overwrite_a=True, check_finite=False)

    @cached_property
    def resistance_lu(self):
        S = self.single_layer
        n3 = S.shape[0]
        _, _, Q, _ = self._functionals
        A = np.zeros((n3 + 1, n3 + 1))
        A[:n3, :n3] = S
        A[:n3, n3:] = self._null_column
        A[n3:, :n3] = Q
        return sla.lu_factor(A, overwrite_a=True, check_finite=False)

    @cached_property
    def _interior_pressure_row(self):
        """Row r with r . f = pressure of the single layer inside the body (a constant)."""
        A = self.disc.assemble("single_layer_pressure", wall=self.wall, targets=self.center[None, :])
        return A[0] * (-1.0 / (8.0 * np.pi))

    def _motion(self, density, U, Om, lam):
        """The single-layer density is the traction jump across S: the fluid traction plus
        the pressure of the (rigid) interior flow, whose level the null-space constraint
        fixed arbitrarily.  Subtracting that interior pressure leaves the traction of the
        fluid with zero pressure at infinity, which is what loads an elastic body."""
        F, T, _, M = self._functionals
        p_in = float(self._interior_pressure_row @ density.reshape(-1))
        f = density - p_in * self.disc.target_normals
        fv = f.reshape(-1)
        first = f.T @ M  # int f_i r_j dS
        sym = 0.5 * (first + first.T)
        stresslet = sym - np.trace(sym) / 3.0 * np.eye(3)
        return RigidMotion(np.asarray(U, float), np.asarray(Om, float), F @ fv, T @ fv, f, stresslet, float(lam), p_in)

    def ambient(self, shear_rate):
        return shear_flow(self.disc.targets, shear_rate).reshape(-1)

    def mobility(self, shear_rate=1.0, force=np.zeros(3), torque=np.zeros(3), ambient=None):
        """Free motion in shear (force- and torque-free unless ``force``/``torque`` are the
        external load that the fluid must balance).  ``ambient`` (ndof, 3), if given,
        replaces the shear flow at the collocation points: any ambient flow in this
        solver's frame, less a prescribed surface (deformation) velocity."""
        n3 = 3 * self.disc.ndof
        rhs = np.zeros(n3 + 7)
        rhs[:n3] = -(self.ambient(shear_rate) if ambient is None else np.asarray(ambient, float).reshape(-1))
        rhs[n3 : n3 + 3] = -np.asarray(force, float)
        rhs[n3 + 3 : n3 + 6] = -np.asarray(torque, float)
        x = sla.lu_solve(self.mobility_lu, rhs, check_finite=False)
        return self._motion(x[:n3].reshape(-1, 3), x[n3 : n3 + 3], x[n3 + 3 : n3 + 6], x[n3 + 6])

    def resistance(self, velocity=np.zeros(3), angular_velocity=np.zeros(3), shear_rate=0.0):
        """Force, torque and traction for a prescribed rigid motion in the ambient shear."""
        U = np.asarray(velocity, float)
        Om = np.asarray(angular_velocity, float)
        cu, co = self._rigid_columns
        n3 = 3 * self.disc.ndof
        rhs = np.zeros(n3 + 1)
        rhs[:n3] = cu @ U + co @ Om - self.ambient(shear_rate)
        x = sla.lu_solve(self.resistance_lu, rhs, check_finite=False)
        return self._motion(x[:n3].reshape(-1, 3), U, Om, x[n3])
