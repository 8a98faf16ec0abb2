"""The deformation velocity: the surface velocity of a body under a prescribed traction,
and the rate of change of its elastic displacement (beyond the paper's split).

Model (quasi-static elasticity, viscous fluid).  The elastic state u (body-frame
displacement of the reference nodes) sets the traction on the surface, the one that
holds the body in that state (the solid model's, ``bemsweep.solids``: linear or
neo-Hookean).  The fluid then gives the surface velocity v for that traction from the
direct boundary integral equation of the exterior flow (Green's representation, x0 on
S, n out of the body, f = sigma . n the traction of the fluid on the body, p = 0 at
infinity):

    1/2 v(x0) - K v(x0) = u_inf(x0) - (1/(8 pi mu)) int_S G^W(x0, y) f(y) dS(y),
    K v(x0) = (1/(8 pi)) PV int_S v_i(y) T^W_ijk(y, x0) n_k(y) dS(y),

with the boundary's kernels for G and T (``bemsweep.boundaries``: free space, or Blake's
with a wall; the images lie outside the body, so the stress identity K 1 = -1/2 holds unchanged).  It is of the second kind,
but 1/2 - K has a null vector: the trace of an exterior flow whose traction is normal
and uniform (a source flow for a sphere), since int G^W n dS = 0.  A traction cannot
tell that flow from a change of the pressure at infinity, so the equation is closed
by the reciprocal theorem with the unit point source at an interior point c
(no slip on the walls: the boundary's point source), u' and its traction f':

    int_S v . f' dS = int_S u' . f dS,

which fixes the volume flux int v . n dS (a compressible particle breathes through it).

Then v = U + Omega x (x - c) + R u_dot, the rigid part fixed by the solid's gauge
(six functionals of u_dot on the reference shape), gives the body-frame rate u_dot.
The map u -> u_dot is a relaxation at a rate ~ G / mu; an explicit step of it is stable
only for gamma_dot dt <~ Ca (see :func:`largest_stable_dt`).

Units: lengths a, times 1/gamma_dot, stresses mu gamma_dot (so G = 1/Ca and mu = 1
by default).  Fields are (n, 3) at the collocation points of the fluid (lab frame) or
at the mesh nodes (body frame), as each function says.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import eigs

from bemsweep.elastic import remove_rigid_part, rigid_translation_diagonal
from bemsweep.boundaries import UNBOUNDED
from bemsweep.errors import InputError
from bemsweep.fluid import RigidBodySolver, shear_flow, stresslet
from bemsweep.function_space import DEFAULT_ELEMENTS
from bemsweep.rigid_motion import rigid_modes
from bemsweep.timesteppers import largest_stable_dt


# ------------------------------------------------------------ the double layer
def double_layer(disc, boundary=UNBOUNDED):
    """Matrix K (3 ndof, 3 ndof) at the collocation points of ``disc`` with
    ``(K v)_j(x_i) = (1/(8 pi)) PV int v_l(y) T_ljk(y, x_i) n_k(y) dS(y)``.

    The "double_layer" operator integrates ``T_ljk(y, x_i) n_k`` with j (the point force at
    x_i) as the row and l (the stress component) as the column of each 3x3 block (the
    transpose of "stokeslet_traction", which matters only for the non-symmetric wall image).
    The principal-value self term comes from the rigid-body identity K 1 = -1/2
    (the stress identity), exact for a translation by construction.
    """
    K = disc.assemble("double_layer", boundary=boundary)
    K *= 1.0 / (8.0 * np.pi)
    return rigid_translation_diagonal(K, -0.5 * np.eye(3))


# ------------------------------------------------------------ the fluid under a traction
#: rule of the flux rows: degree 5 is 1% off degree 12 on a slender r = 0.3 prolate at
#: level 1, degree 8 5e-4 (measured)
FLUX_DEGREE = 8

class SurfaceVelocitySolver:
    """Surface velocity of one placed shape under a prescribed traction (lab frame).

    One per placed mesh: K, the single layer and the bordered LU are built on first use
    and reused for every right-hand side.  The discretisation and the single layer are
    those of a :class:`RigidBodySolver` on the same mesh (``rigid``, to share one assembly
    with the mobility solve; otherwise built from the keywords).  ``source`` is the
    interior point of the flux condition (default: the volume centroid; it must lie well
    inside the body).
    """

    def __init__(self, mesh, *, boundary=UNBOUNDED, viscosity=1.0, elements=DEFAULT_ELEMENTS, quadrature=None,
                 source=None, validate=True, rigid=None, recycled_lu=None, frame=None, incompressible=False):
        if rigid is None:
            rigid = RigidBodySolver(mesh, boundary=boundary, viscosity=viscosity, elements=elements, quadrature=quadrature,
                                    validate=validate)
        elif rigid.mesh is not mesh:
            raise ValueError("rigid: a RigidBodySolver on this mesh")
        self.rigid = rigid
        self.mesh = mesh
        self.boundary = rigid.boundary
        self.viscosity = rigid.viscosity
        self.disc = rigid.disc
        self.source = mesh.centroid if source is None else np.asarray(source, dtype=float)
        self.incompressible = bool(incompressible)
        # a RecycledLU solves single right-hand sides by GMRES; frame: this body's rotation
        self.recycled_lu = recycled_lu
        self.frame = np.eye(3) if frame is None else np.asarray(frame, dtype=float)

    @cached_property
    def double_layer(self):
        return double_layer(self.disc, self.boundary)

    @property
    def single_layer(self):
        """``-(1/(8 pi mu)) int G^W f`` as a (3 ndof, 3 ndof) matrix (the rigid solver's)."""
        return self.rigid.single_layer

    def single_layer_product(self, traction):
        """``single_layer @ traction`` without the scaled copy of the operator."""
        return self.rigid.single_layer_product(traction)

    @cached_property
    def flux_rows(self):
        """Rows (a, b), each (3 ndof,), of the flux condition a . v = b . f:
        a = int phi f' dS, b = int phi u' dS for the unit point source at ``source``.
        An incompressible body's flux is zero instead, whatever its traction's uniform
        pressure (which the fluid cannot tell from its own pressure level): a = int phi n dS,
        b = 0; so is any body's where the boundary conserves volume (between two walls)."""
        if self.incompressible or self.boundary.conserves_volume:
            return self.disc.normal_weights.reshape(-1), np.zeros(3 * self.disc.ndof)
        pts, nrm, _ = self.mesh.rule(FLUX_DEGREE)
        u, f = self.boundary.point_source(self.source, pts.reshape(-1, 3), nrm.reshape(-1, 3), self.viscosity)
        shape = pts.shape
        return (self.disc.project(f.reshape(shape), FLUX_DEGREE).reshape(-1),
                self.disc.project(u.reshape(shape), FLUX_DEGREE).reshape(-1))

    def _factorised(self):
        """LU of [[1/2 - K, n], [a, 0]]: the normal column takes up the discrete equation's
        tiny inconsistency along its left null vector (the normal), the flux row fixes v."""
        n3 = 3 * self.disc.ndof
        A = np.zeros((n3 + 1, n3 + 1))
        A[:n3, :n3] = -self.double_layer
        A[np.arange(n3), np.arange(n3)] += 0.5
        A[:n3, n3] = self.disc.target_normals.reshape(-1)
        A[n3, :n3] = self.flux_rows[0]
        return sla.lu_factor(A, overwrite_a=True, check_finite=False)

    @cached_property
    def lu(self):
        return self._factorised()

    def _matvec(self, x):
        """The bordered system times x, without forming it."""
        n3 = 3 * self.disc.ndof
        out = np.empty_like(x)
        out[:n3] = 0.5 * x[:n3] - self.double_layer @ x[:n3] + self.disc.target_normals.reshape(-1) * x[n3]
        out[n3] = self.flux_rows[0] @ x[:n3]
        return out

    def solve(self, traction, ambient):
        """v (3 ndof, k) for flat tractions (3 ndof, k) and ambient velocities (3 ndof, k):
        one column by GMRES on the recycled LU when there is one, else the direct LU."""
        n3 = 3 * self.disc.ndof
        rhs = np.empty((n3 + 1,) + traction.shape[1:])
        rhs[:n3] = ambient + self.single_layer_product(traction)
        rhs[n3] = self.flux_rows[1] @ traction
        if self.recycled_lu is not None and rhs.ndim == 2 and rhs.shape[1] == 1:
            x = self.recycled_lu.solve(self._matvec, lambda: (*self._factorised(), 0), rhs[:, 0], self.frame)
            return x[:n3, None]
        return sla.lu_solve(self.lu, rhs, check_finite=False)[:n3]

    def surface_velocity(self, traction, ambient=None, shear_rate=1.0):
        """Velocity (ndof, 3) at the collocation points of the surface loaded by
        ``traction`` (ndof, 3), the fluid's traction on the body (sigma . n, n out of the
        body, p = 0 at infinity), in the ambient flow ``ambient`` (ndof, 3; default the
        shear ``shear_rate * z e_x``)."""
        if ambient is None:
            ambient = shear_flow(self.disc.targets, shear_rate)
        f = np.asarray(traction, dtype=float).reshape(-1)
        return self.solve(f, np.asarray(ambient, dtype=float).reshape(-1)).reshape(-1, 3)


# ------------------------------------------------------------ the deformation rate
@dataclass(frozen=True)
class DeformationRate:
    """What one evaluation of the deformation-velocity model on a state gives."""

    velocity: np.ndarray  # U (3,), lab frame: of the body point c + R X_c
    angular_velocity: np.ndarray  # Omega (3,), lab frame
    coordinate_rate: np.ndarray  # q_dot, the solid's coordinate (linear: the corner traction, body frame)
    displacement_rate: np.ndarray  # u_dot (Nn, 3), body frame, at every node
    traction: np.ndarray  # (Nv, 3) lab frame, the balanced elastic traction on the fluid's corners
    surface_velocity: np.ndarray  # (Nv, 3) lab frame
    imbalance: float  # |net force, torque| of the elastic traction on the placed shape, removed
    stresslet: np.ndarray  # (3, 3) lab frame, traceless, with the deformation velocity's part


class DeformationModel:
    """The deformation-velocity coupling of one particle: the traction its solid exerts,
    the fluid's answer, and the rate of the solid's coordinate.

    ``solid`` is the body's solid model (``bemsweep.solids``: the reference shape, the
    traction of a state, the split of a velocity into the rigid motion and the
    coordinate's rate).  The fluid solves the direct equation at linear density for the
    velocity v at the corners; the solid turns its body-frame value R^T v into
    (U, Omega) and the coordinate rate.  A state is (centroid c, rotation R body -> lab,
    displacement u (Nn, 3) body frame); its surface is x = c + R (X + u).
    ``recycled_lu``: a :class:`RecycledLU` for the fluid's single right-hand sides along a
    trajectory.
    """

    def __init__(self, solid, *, boundary=UNBOUNDED, viscosity=1.0, quadrature=None, recycled_lu=None):
        if not solid.shear_modulus > 0:
            raise InputError(f"shear modulus {solid.shear_modulus!r}: must be > 0 (Ca = 0 is a rigid body)")
        self.solid = solid
        self.body = solid.body
        self.shear_modulus = solid.shear_modulus
        self.boundary = boundary
        self.viscosity = float(viscosity)
        self.elements = "curved_linear" if self.body.curved else "flat_linear"
        self.quadrature = quadrature
        self.recycled_lu = recycled_lu

    def surface(self, centroid, rotation, displacement):
        return self.body.moved(np.asarray(centroid, float) + (self.body.nodes + displacement) @ np.asarray(rotation).T)

    def fluid(self, mesh, validate=True, frame=None):
        return SurfaceVelocitySolver(mesh, boundary=self.boundary, viscosity=self.viscosity, elements=self.elements,
                                     quadrature=self.quadrature, validate=validate, recycled_lu=self.recycled_lu,
                                     frame=frame, incompressible=self.solid.incompressible)

    def _traction(self, fluid, rotation, t_body):
        """Balanced lab traction (3 Nv, k) on the fluid's corners of body-frame corner
        tractions (3 Nv, k), and the removed imbalance (6, k)."""
        k = t_body.shape[1]
        f = np.einsum("ij,njk->nik", rotation, t_body.reshape(-1, 3, k)).reshape(-1, k)
        # the traction is balanced on the reference shape; the fluid needs it force- and
        # torque-free on the placed one, else the body drifts by O(Ca) spuriously
        C, _ = fluid.disc.rigid_functionals(fluid.source)
        load, f = remove_rigid_part(f, C, rigid_modes(fluid.disc.targets, fluid.source))
        return f, load

    def _body_velocity(self, rotation, v):
        k = v.shape[1]
        return np.einsum("ji,njk->nik", rotation, v.reshape(-1, 3, k)).reshape(-1, k)  # R^T v

    # ------------------------------------------------------------ evaluations
    def rate(self, centroid, rotation, displacement, shear_rate=1.0, ambient=None, fluid=None):
        """:class:`DeformationRate` of a state in the ambient shear (or ``ambient`` (Nv, 3)
        at the corners, lab frame).  ``fluid``: a :class:`SurfaceVelocitySolver` on this
        state's surface, to reuse its operators."""
        R = np.asarray(rotation, float)
        if fluid is None:
            fluid = self.fluid(self.surface(centroid, R, displacement), frame=R)
        if ambient is None:
            ambient = shear_flow(fluid.disc.targets, shear_rate)
        f, load = self._traction(fluid, R, self.solid.traction(displacement)[:, None])
        v = fluid.solve(f, np.asarray(ambient, float).reshape(-1, 1))
        coef, qdot = self.solid.split(displacement, self._body_velocity(R, v))
        scale = np.abs(f).max() * fluid.disc.weights.sum() + 1e-300
        udot = self.solid.coordinate_displacement(qdot[:, 0])
        # the corners' deformation velocity, lab frame (the corners are the first nodes)
        S = stresslet(fluid.disc, centroid, f.reshape(-1, 3), udot[: self.body.n_vertices] @ R.T, self.viscosity)
        return DeformationRate(R @ coef[:3, 0], R @ coef[3:, 0], qdot[:, 0], udot, f.reshape(-1, 3), v.reshape(-1, 3),
                               float(np.abs(load).max() / scale), S)

    def jacobian(self, centroid, rotation, displacement, fluid=None):
        """Matrix (n, n), n the solid's coordinate size: the linear map q -> q_dot of the
        elastic relaxation at this state's shape (the ambient flow and the shape's own
        dependence on q, both O(gamma_dot), left out).  Its nonzero eigenvalues are the
        relaxation rates."""
        R = np.asarray(rotation, float)
        if fluid is None:
            fluid = self.fluid(self.surface(centroid, R, displacement), frame=R)
        n3 = 3 * self.body.n_vertices
        f, _ = self._traction(fluid, R, self.solid.traction_jacobian(displacement))
        v = sla.lu_solve(fluid.lu, np.vstack([fluid.single_layer_product(f), fluid.flux_rows[1] @ f]),
                         check_finite=False)[:n3]
        return self.solid.split(displacement, self._body_velocity(R, v))[1]

    def spectrum(self, centroid, rotation, displacement, count=None, fluid=None):
        """Eigenvalues (rates, units gamma_dot) of the relaxation q -> q_dot: all of them
        (dense), or the ``count`` largest in magnitude (Arnoldi, ARPACK), which are the
        ones that limit an explicit step when the spectrum lies near the negative axis."""
        J = self.jacobian(centroid, rotation, displacement, fluid)
        if count is None or count >= len(J) - 1:
            return np.linalg.eigvals(J)
        # the shape modes cluster near -G/mu: a wide Krylov space converges in few restarts
        return eigs(J, k=count, which="LM", ncv=min(len(J) - 1, max(6 * count, 40)), tol=1e-9,
                    return_eigenvectors=False)

    def largest_stable_dt(self, centroid, rotation, displacement, scheme="euler", count=8, fluid=None):
        """Largest stable step (units 1/gamma_dot) of an explicit scheme on the relaxation
        of this state (see :func:`bemsweep.timesteppers.largest_stable_dt`), from the
        ``count`` largest eigenvalues (None: all)."""
        return largest_stable_dt(self.spectrum(centroid, rotation, displacement, count, fluid), scheme)
