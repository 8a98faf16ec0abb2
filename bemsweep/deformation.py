"""The deformation velocity: the surface velocity of a body under a prescribed traction,
and the rate of change of its elastic displacement (beyond the paper's split).

Model (quasi-static elasticity, viscous fluid).  The elastic state u (body-frame
displacement of the reference nodes) sets the traction on the surface, the one that
produces u: f = G A u (:meth:`ElasticCompliance.traction`).  The fluid then gives the
surface velocity v for that traction from the direct boundary integral equation of the
exterior flow (Green's representation, x0 on S, n out of the body, f = sigma . n the
traction of the fluid on the body, p = 0 at infinity):

    1/2 v(x0) - K v(x0) = u_inf(x0) - (1/(8 pi mu)) int_S G^W(x0, y) f(y) dS(y),
    K v(x0) = (1/(8 pi)) PV int_S v_i(y) T^W_ijk(y, x0) n_k(y) dS(y),

with Blake's kernels for G and T when there is a wall (their images lie outside the
body, so the stress identity K 1 = -1/2 holds unchanged).  It is of the second kind,
but 1/2 - K has a null vector: the trace of an exterior flow whose traction is normal
and uniform (a source flow for a sphere), since int G^W n dS = 0.  A traction cannot
tell that flow from a change of the pressure at infinity, so the equation is closed
by the reciprocal theorem with the unit point source at an interior point c
(no-slip at the wall), u' and its traction f':

    int_S v . f' dS = int_S u' . f dS,

which fixes the volume flux int v . n dS (a compressible particle breathes through it).

Then v = U + Omega x (x - c) + R u_dot, the rigid part fixed by the compliance's gauge
C u_dot = 0 (int u_dot dS = 0, int (X - X_c) x u_dot dS = 0 on the reference shape), gives
the body-frame rate u_dot.  The map u -> u_dot is a relaxation at a rate ~ G / mu;
an explicit step of it is stable only for gamma_dot dt <~ Ca (see :func:`largest_stable_dt`).

Units: lengths a, times 1/gamma_dot, stresses mu gamma_dot (so G = 1/Ca and mu = 1
by default).  Fields are (n, 3) at the collocation points of the fluid (lab frame) or
at the mesh nodes (body frame), as each function says.
"""

from dataclasses import dataclass
from functools import cached_property

import numba as nb
import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import eigs

from bemsweep.elastic import remove_rigid_part, rigid_modes, rigid_translation_diagonal
from bemsweep.errors import InputError
from bemsweep.fluid import RigidBodySolver, shear_flow
from bemsweep.kernels import blake_image_pressure, stokeslet_pressure
from bemsweep.operators import DEFAULT_ELEMENTS, element_type


# ------------------------------------------------------------ fields between dofs and nodes
def to_nodes(mesh, order, values):
    """A field (n_dofs, ...) of density order 0, 1 or 2 at every mesh node (Nn, ...)."""
    if order == 2:
        return values
    if order == 0:
        values = mesh.element_to_vertex(values)
    return mesh.edge_interpolate(values)


def from_nodes(mesh, order, values):
    """A node field (Nn, ...) at the dofs of density order 0, 1 or 2."""
    if order == 2:
        return values
    if order == 1:
        return values[: mesh.n_vertices]
    # six-node shape functions at the element centroid: corners -1/9, edge nodes 4/9
    e = mesh.elements
    return (4.0 * values[e[:, 3:]].sum(axis=1) - values[e[:, :3]].sum(axis=1)) / 9.0


# ------------------------------------------------------------ the double layer
def double_layer(disc, wall=False):
    """Matrix K (3 ndof, 3 ndof) at the collocation points of ``disc`` with
    ``(K v)_j(x_i) = (1/(8 pi)) PV int v_l(y) T_ljk(y, x_i) n_k(y) dS(y)``.

    ``stress_flux`` integrates ``T_ljk(y, x_i) n_k`` with l (the stress component) as the
    row and j (the point force at x_i) as the column of each 3x3 block; the double layer
    sums over l, so every block is transposed (this matters only for the non-symmetric
    wall image).  The principal-value self term comes from the rigid-body identity
    K 1 = -1/2 (physics.md section 2), exact for a translation by construction.
    """
    n = disc.ndof
    A = disc.assemble("stress_flux", wall=wall).reshape(n, 3, n, 3)
    K = np.ascontiguousarray(A.transpose(0, 3, 2, 1)).reshape(3 * n, 3 * n)
    K /= 8.0 * np.pi
    return rigid_translation_diagonal(K, -0.5 * np.eye(3))


# ------------------------------------------------------------ the point source at c
@nb.njit(cache=True)
def _blake_pressure_rows(c, points, wall, out):
    """out[q] = P_j(c, y_q) (+ the wall image): the pressure at c of a unit point force
    at each point.  As a function of y it is -2 times the unit source flow at c."""
    P = np.empty(3)
    for q in range(points.shape[0]):
        stokeslet_pressure(c, points[q], out[q])
        if wall:
            blake_image_pressure(c, points[q], P)
            out[q, 0] += P[0]
            out[q, 1] += P[1]
            out[q, 2] += P[2]


def point_source(center, points, normals, wall=False, viscosity=1.0):
    """Unit point source at ``center`` (flux 4 pi), no-slip at the wall z = 0 with
    ``wall``: velocity u' (n, 3) and traction f' = sigma' . n (n, 3) at the points.

    u' = -1/2 P^W(c, y) (the reciprocal of the Stokeslet's pressure); free space:
    u' = r / r^3, zero pressure.  The wall image is
    u'_j = -phi_j(R) - 2 y3 s_j phi_j3(R) with phi = 1/R, R = c - y*, s = (1, 1, -1),
    its pressure p' = 4 mu phi_33(R) (from lap(y3 grad chi) = 2 grad d3 chi, chi harmonic).
    """
    y = np.ascontiguousarray(points, dtype=float)
    c = np.asarray(center, dtype=float)
    P = np.empty_like(y)
    _blake_pressure_rows(c, y, bool(wall), P)
    u = -0.5 * P
    r = y - c
    inv = 1.0 / np.linalg.norm(r, axis=1)
    eye = np.eye(3)
    grad = eye * inv[:, None, None] ** 3 - 3.0 * r[:, :, None] * r[:, None, :] * inv[:, None, None] ** 5  # d_k u_j
    p = np.zeros(len(y))
    if wall:
        s = np.array([1.0, 1.0, -1.0])
        R = c - y * s
        iR = 1.0 / np.linalg.norm(R, axis=1)
        phi2 = 3.0 * R[:, :, None] * R[:, None, :] * iR[:, None, None] ** 5 - eye * iR[:, None, None] ** 3
        phi3 = -15.0 * np.einsum("qi,qj,qk->qijk", R, R, R) * iR[:, None, None, None] ** 7
        dR = np.einsum("ij,qk->qijk", eye, R)
        phi3 += 3.0 * (dR + dR.transpose(0, 1, 3, 2) + np.einsum("qk,ij->qkij", R, eye)) * iR[:, None, None, None] ** 5
        # d_k of the image velocity (dR_m / dy_k = -s_k delta_mk)
        grad += s[None, None, :] * phi2
        grad[:, :, 2] -= 2.0 * s * phi2[:, :, 2]
        grad += 2.0 * y[:, 2, None, None] * s[None, :, None] * s[None, None, :] * phi3[:, :, 2, :]
        p = 4.0 * phi2[:, 2, 2]
    strain = grad + grad.transpose(0, 2, 1)
    f = viscosity * (np.einsum("qjk,qk->qj", strain, normals) - p[:, None] * normals)
    return u, f


# ------------------------------------------------------------ the fluid under a traction
class SurfaceVelocitySolver:
    """Surface velocity of one placed shape under a prescribed traction (lab frame).

    One per placed mesh: K, the single layer and the bordered LU are built on first use
    and reused for every right-hand side.  The discretisation and the single layer are
    those of a :class:`RigidBodySolver` on the same mesh (``rigid``, to share one assembly
    with the mobility solve; otherwise built from the keywords).  ``source`` is the
    interior point of the flux condition (default: the volume centroid; it must lie well
    inside the body).
    """

    def __init__(self, mesh, *, wall=False, viscosity=1.0, elements=DEFAULT_ELEMENTS, quadrature=None,
                 source=None, validate=True, rigid=None):
        if rigid is None:
            rigid = RigidBodySolver(mesh, wall=wall, viscosity=viscosity, elements=elements, quadrature=quadrature,
                                    validate=validate)
        elif rigid.mesh is not mesh:
            raise ValueError("rigid: a RigidBodySolver on this mesh")
        self.rigid = rigid
        self.mesh = mesh
        self.wall = rigid.wall
        self.viscosity = rigid.viscosity
        self.disc = rigid.disc
        self.source = mesh.centroid if source is None else np.asarray(source, dtype=float)

    @cached_property
    def double_layer(self):
        return double_layer(self.disc, self.wall)

    @property
    def single_layer(self):
        """``-(1/(8 pi mu)) int G^W f`` as a (3 ndof, 3 ndof) matrix (the rigid solver's)."""
        return self.rigid.single_layer

    @cached_property
    def flux_rows(self):
        """Rows (a, b), each (3 ndof,), of the flux condition a . v = b . f:
        a = int phi f' dS, b = int phi u' dS for the unit point source at ``source``."""
        pts, nrm, _ = self.mesh.rule(8)
        u, f = point_source(self.source, pts.reshape(-1, 3), nrm.reshape(-1, 3), self.wall, self.viscosity)
        shape = pts.shape
        return self.disc.project(f.reshape(shape)).reshape(-1), self.disc.project(u.reshape(shape)).reshape(-1)

    @cached_property
    def lu(self):
        """LU of [[1/2 - K, n], [a, 0]]: the normal column takes up the discrete equation's
        tiny inconsistency along its left null vector (the normal), the flux row fixes v."""
        n3 = 3 * self.disc.ndof
        A = np.zeros((n3 + 1, n3 + 1))
        A[:n3, :n3] = -self.double_layer
        A[np.arange(n3), np.arange(n3)] += 0.5
        A[:n3, n3] = self.disc.target_normals.reshape(-1)
        A[n3, :n3] = self.flux_rows[0]
        return sla.lu_factor(A, overwrite_a=True, check_finite=False)

    def solve(self, traction, ambient):
        """v (3 ndof, k) for flat tractions (3 ndof, k) and ambient velocities (3 ndof, k)."""
        n3 = 3 * self.disc.ndof
        rhs = np.empty((n3 + 1,) + traction.shape[1:])
        rhs[:n3] = ambient + self.single_layer @ traction
        rhs[n3] = self.flux_rows[1] @ traction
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


# ------------------------------------------------------------ explicit stability
def _ab2_amplification(z):
    """Largest root modulus of zeta^2 - (1 + 3z/2) zeta + z/2 = 0."""
    return np.abs(np.roots([1.0, -(1.0 + 1.5 * z), 0.5 * z])).max()


#: |amplification| of one step of each scheme on y' = lambda y, as a function of z = lambda dt
AMPLIFICATION = {
    "euler": lambda z: abs(1.0 + z),
    "rk2": lambda z: abs(1.0 + z + 0.5 * z * z),  # Heun
    "ab2": _ab2_amplification,
}


def largest_stable_dt(eigenvalues, scheme="euler", tolerance=1e-8):
    """Largest dt for which every eigenvalue's z = lambda dt lies in the scheme's region
    of absolute stability.  On the negative real axis that is dt = 2/|lambda| (euler,
    rk2) and 1/|lambda| (ab2); off it, the first exit along the ray of each lambda is
    found by a scan and bisection.  Eigenvalues within ``tolerance`` of the spectral
    radius of zero (the gauge modes) are ignored; a growing mode gives 0."""
    try:
        amp = AMPLIFICATION[scheme]
    except KeyError:
        raise InputError(f"time.scheme = {scheme!r}: no stability region for it ({', '.join(AMPLIFICATION)})") from None
    lam = np.asarray(eigenvalues, dtype=complex)
    rho = np.abs(lam).max()
    best = np.inf
    for z in lam[np.abs(lam) > tolerance * rho]:
        if z.real >= 0.0:
            return 0.0
        taus = np.linspace(0.0, 4.0, 401)[1:] / abs(z)
        stable = np.array([amp(t * z) <= 1.0 + 1e-12 for t in taus])
        if stable.all():
            continue
        hi = taus[np.argmin(stable)]
        lo = hi - taus[0]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if amp(mid * z) <= 1.0 + 1e-12 else (lo, mid)
        best = min(best, lo)
    return best


# ------------------------------------------------------------ the deformation rate
@dataclass(frozen=True)
class DeformationRate:
    """What one evaluation of the deformation-velocity model on a state gives."""

    velocity: np.ndarray  # U (3,), lab frame: of the body point c + R X_c
    angular_velocity: np.ndarray  # Omega (3,), lab frame
    displacement_rate: np.ndarray  # u_dot (Nn, 3), body frame, C u_dot = 0
    traction: np.ndarray  # (ndof, 3) lab frame, the balanced elastic traction on the fluid dofs
    surface_velocity: np.ndarray  # (ndof, 3) lab frame
    imbalance: float  # |net force, torque| of the elastic traction on the placed shape, removed


class DeformationModel:
    """The deformation-velocity coupling of one particle.

    ``compliance`` is the body's :class:`ElasticCompliance` (reference shape in the body
    frame); ``shear_modulus`` G in units of mu gamma_dot (= 1/Ca).  A state is
    (centroid c, rotation R body -> lab, displacement u (Nn, 3) body frame); its surface
    is x = c + R (X + u).  ``elements`` (the fluid's) defaults to the density order of
    the compliance: a linear velocity cannot move a quadratic displacement consistently,
    and the elastic traction of its kinks at the edge nodes is a spurious stiff load.
    """

    def __init__(self, compliance, shear_modulus, *, wall=False, viscosity=1.0, elements=None, quadrature=None):
        if not shear_modulus > 0:
            raise InputError(f"shear modulus {shear_modulus!r}: must be > 0 (Ca = 0 is a rigid body)")
        self.compliance = compliance
        self.body = compliance.mesh
        self.shear_modulus = float(shear_modulus)
        self.wall = bool(wall)
        self.viscosity = float(viscosity)
        if elements is None:
            curved = compliance.mesh.curved
            elements = {1: "curved_linear" if curved else "flat_linear", 2: "curved_quadratic"}[compliance.disc.order]
        self.elements = elements
        self.quadrature = quadrature

    def surface(self, centroid, rotation, displacement):
        return self.body.moved(np.asarray(centroid, float) + (self.body.nodes + displacement) @ np.asarray(rotation).T)

    def fluid(self, mesh, validate=True):
        return SurfaceVelocitySolver(mesh, wall=self.wall, viscosity=self.viscosity, elements=self.elements,
                                     quadrature=self.quadrature, validate=validate)

    # ------------------------------------------------------------ linear pieces, batched over columns
    def _traction(self, fluid, rotation, u_dofs):
        """Balanced lab traction (3 nf, k) on the fluid dofs of body displacements (3 nd, k)
        at the compliance dofs, and the removed imbalance (6, k)."""
        ec = self.compliance
        k = u_dofs.shape[1]
        t = (self.shear_modulus * ec.traction_operator) @ u_dofs
        t = from_nodes(fluid.mesh, fluid.disc.order, to_nodes(self.body, ec.disc.order, t.reshape(-1, 3, k)))
        f = np.einsum("ij,njk->nik", rotation, t).reshape(-1, k)
        # the linear model balances t on the reference shape; the fluid needs it force-
        # and torque-free on the placed one, else the body drifts by O(Ca) spuriously
        C, _ = fluid.disc.rigid_functionals(fluid.source)
        load, f = remove_rigid_part(f, C, rigid_modes(fluid.disc.targets, fluid.source))
        return f, load

    def _split(self, rotation, displacement, v):
        """Lab velocities (3 nf, k) on the fluid dofs -> rigid (6, k) body-frame (U, Omega)
        and the body-frame rate (3 nd, k) at the compliance dofs, in its gauge."""
        ec = self.compliance
        k = v.shape[1]
        order = element_type(self.elements)[1]
        w = np.einsum("ji,njk->nik", rotation, v.reshape(-1, 3, k))  # R^T v
        w = from_nodes(self.body, ec.disc.order, to_nodes(self.body, order, w)).reshape(-1, k)
        # the rigid motions of the *deformed* body: e_k and e_k x (X + u - X_c)
        modes = rigid_modes(from_nodes(self.body, ec.disc.order, self.body.nodes + displacement), ec.center)
        return remove_rigid_part(w, ec.constraints, modes)

    def _dofs(self, displacement):
        return from_nodes(self.body, self.compliance.disc.order, np.asarray(displacement, float)).reshape(-1, 1)

    # ------------------------------------------------------------ evaluations
    def rate(self, centroid, rotation, displacement, shear_rate=1.0, ambient=None, fluid=None):
        """:class:`DeformationRate` of a state in the ambient shear (or ``ambient`` (nf, 3)
        at the fluid dofs, lab frame).  ``fluid``: a :class:`SurfaceVelocitySolver` on
        this state's surface, to reuse its LU."""
        R = np.asarray(rotation, float)
        if fluid is None:
            fluid = self.fluid(self.surface(centroid, R, displacement))
        if ambient is None:
            ambient = shear_flow(fluid.disc.targets, shear_rate)
        f, load = self._traction(fluid, R, self._dofs(displacement))
        v = fluid.solve(f, np.asarray(ambient, float).reshape(-1, 1))
        coef, udot = self._split(R, displacement, v)
        udot = to_nodes(self.body, self.compliance.disc.order, udot.reshape(-1, 3))
        scale = np.abs(f).max() * fluid.disc.weights.sum() + 1e-300
        return DeformationRate(R @ coef[:3, 0], R @ coef[3:, 0], udot, f.reshape(-1, 3), v.reshape(-1, 3),
                               float(np.abs(load).max() / scale))

    def jacobian(self, centroid, rotation, displacement, fluid=None):
        """Matrix (3 nf, 3 nf) on the fluid dofs whose nonzero eigenvalues are those of the
        linear map u -> u_dot at this state's shape (the elastic relaxation; the ambient
        flow and the shape's own dependence on u, both O(gamma_dot), are left out).
        The map is X Y with Y: u -> v (nodes to fluid dofs) and X: v -> u_dot; this is
        Y X, of the fluid's smaller size."""
        R = np.asarray(rotation, float)
        if fluid is None:
            fluid = self.fluid(self.surface(centroid, R, displacement))
        n3 = 3 * fluid.disc.ndof
        _, X = self._split(R, displacement, np.eye(n3))
        f, _ = self._traction(fluid, R, X)
        return fluid.solve(f, np.zeros_like(f))

    def spectrum(self, centroid, rotation, displacement, count=None, fluid=None):
        """Eigenvalues (rates, units gamma_dot) of the relaxation u -> u_dot: all of them
        (dense), or the ``count`` largest in magnitude (Arnoldi, ARPACK), which are the
        ones that limit an explicit step when the spectrum lies near the negative axis."""
        J = self.jacobian(centroid, rotation, displacement, fluid)
        if count is None or count >= len(J) - 1:
            return np.linalg.eigvals(J)
        # the shape modes cluster near -G/mu: a wide Krylov space converges in few restarts
        return eigs(J, k=count, which="LM", ncv=min(len(J) - 1, max(6 * count, 40)), tol=1e-9,
                    return_eigenvectors=False)

    def largest_stable_dt(self, centroid, rotation, displacement, scheme="euler", count=8, fluid=None):
        """Largest stable explicit step (units 1/gamma_dot) of u_dot on this state, for a
        scheme of :data:`AMPLIFICATION` (see :func:`largest_stable_dt`), from the
        ``count`` largest eigenvalues (None: all)."""
        return largest_stable_dt(self.spectrum(centroid, rotation, displacement, count, fluid), scheme)
