"""The paper's solid: small-strain isotropic elasticity, its surface response by the Kelvin
boundary integral (:class:`bemsweep.elastic.ElasticCompliance`, built once on the
reference shape).

Its coupling coordinate is the balanced body-frame traction t at the mesh corners (the
fluid's linear density): the displacement at every node is its elastic response
u = C t / G (C the compliance's corner response, quadratic displacement for
``mesh.elastic_order = 2``), so the shape is as smooth as the split's.  A piecewise-linear
displacement would instead kink at every edge, and its elastic traction would load the
fluid with spurious stiff modes.
"""

from functools import cached_property

import numpy as np
import scipy.linalg as sla

from bemsweep.rigid_motion import cross_matrix, rigid_modes


class LinearSolid:
    """The linear-elastic body of a reference shape: ``compliance`` (body frame) and the
    shear modulus G in units of mu gamma_dot (= 1/Ca)."""

    name = "linear"
    incompressible = False  # (nu < 1/2: the Kelvin kernels)

    def __init__(self, compliance, shear_modulus):
        self.compliance = compliance
        self.body = compliance.mesh
        self.shear_modulus = float(shear_modulus)

    @property
    def coordinate_size(self):
        return 3 * self.body.n_vertices

    # ------------------------------------------------------------ the paper's split
    def response(self, traction_body, order):
        """The displacement (Nn, 3) under a body-frame traction of density order ``order``,
        and the relative imbalance its projection removed."""
        ec = self.compliance
        u, imb = ec.displacement(traction_body, shear_modulus=self.shear_modulus, order=order)
        scale = np.abs(traction_body).max() * ec.disc.weights.sum() + 1e-300
        return u, imb.relative(scale)

    # ------------------------------------------------------------ the full coupling
    @cached_property
    def _corner_system(self):
        """C (3 Nn, 3 Nv), G = 1, and the LU of [[C_cc, M0], [B, 0]]: C_cc the corner rows of
        C, M0 the reference rigid modes at the corners (the rotations about X_c), B (6, 3 Nv)
        the balance of a corner traction (the functionals C's own projection uses)."""
        ec = self.compliance
        C = ec.corner_response
        nv3 = self.coordinate_size
        A = np.zeros((nv3 + 6, nv3 + 6))
        A[:nv3, :nv3] = C[:nv3]
        A[:nv3, nv3:] = rigid_modes(self.body.vertices, ec.center)
        A[nv3:, :nv3] = ec.corner_balance
        return C, sla.lu_factor(A, check_finite=False)

    def settle(self, displacement):
        """The displacement at every node of a state (the response C t / G is exact already)."""
        return displacement

    def coordinate_displacement(self, coordinate):
        """Node displacement of a coordinate (corner traction) increment: (3 Nv,) -> (Nn, 3),
        (3 Nv, k) -> (3 Nn, k); u = C t / G."""
        C, _ = self._corner_system
        u = C @ coordinate / self.shear_modulus
        return u.reshape(-1, 3) if np.ndim(coordinate) == 1 else u

    def traction(self, displacement):
        """The balanced body-frame corner traction (3 Nv,) whose response is ``displacement``
        (Nn, 3) (in the range of C; its corner values decide)."""
        _, lu = self._corner_system
        nv3 = self.coordinate_size
        rhs = np.zeros(nv3 + 6)
        rhs[:nv3] = self.shear_modulus * np.asarray(displacement, float)[: self.body.n_vertices].reshape(-1)
        return sla.lu_solve(lu, rhs, check_finite=False)[:nv3]

    def traction_jacobian(self, displacement):
        """d(corner traction) / d(coordinate): the coordinate is the traction."""
        return np.eye(self.coordinate_size)

    def split(self, displacement, w):
        """Body-frame corner velocities w (3 Nv, k) -> rigid (6, k) (U, Omega, body frame)
        and the coordinate rate t_dot (3 Nv, k): C_cc t_dot / G + M(u) (U, Omega) = w,
        B t_dot = 0, with M(u) the rigid modes of the deformed corners.  M(u) = M0 + D(u),
        D in the rotation columns only: one LU of the reference system and a 6x6 correction
        (Woodbury)."""
        _, lu = self._corner_system
        nv = self.body.n_vertices
        nv3 = 3 * nv
        D = np.zeros((nv3 + 6, 6))
        D[:nv3, 3:] = -cross_matrix(np.asarray(displacement, float)[:nv]).reshape(nv3, 3)  # e_k x u
        rhs = np.zeros((nv3 + 6, w.shape[1]))
        rhs[:nv3] = w
        x0 = sla.lu_solve(lu, rhs, check_finite=False)
        Z = sla.lu_solve(lu, D, check_finite=False)
        coef = np.linalg.solve(np.eye(6) + Z[nv3:], x0[nv3:])
        x = x0 - Z @ coef
        return coef, self.shear_modulus * x[:nv3]

    def largest_stretch(self, displacement):
        """Not measured: the small-strain solid's figure is the edge strain."""
        return np.nan
