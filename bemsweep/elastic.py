"""The elastic particle: displacement of a linear-elastic body under a surface traction.

Boundary integral equation of the body (Kelvin kernels, ``docs/theory.md`` section 2):

    c u(x) + PV int_S T u dS = int_S U t dS,

collocated at the nodes of a six-node mesh with quadratic displacement and traction
(order 2: the deformed shape stays a curved six-node surface).  The strongly singular
diagonal comes from the rigid-body identity (a translation has no traction).  The
pure-traction problem fixes the 6 rigid modes with the constraints int u dS = 0 and
int (x - x_c) x u dS = 0, as a bordered system.

Frames.  :class:`ElasticCompliance` lives in the *body frame*: it is built once on the
reference (undeformed) shape, and maps a body-frame traction to a body-frame
displacement.  :meth:`ElasticCompliance.displacement` takes and returns *lab-frame*
vectors together with the body-to-lab rotation, so the caller never rotates by hand.
Small strain: the operator depends only on the reference shape, not on the deformation,
so it is assembled and LU-factorised once per particle.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg as sla

from bemsweep.errors import InputError
from bemsweep.function_space import convert, order_of
from bemsweep.operators import Discretisation
from bemsweep.quadrature import QuadratureOptions
from bemsweep.rigid_motion import rigid_modes


# ------------------------------------------------------------ pure material functions
def check_poisson_ratio(nu):
    if not 0.0 <= nu < 0.5:
        raise InputError(f"particle.poisson_ratio = {nu!r}: must be in [0, 0.5)")
    return float(nu)


def lame_parameters(shear_modulus, poisson_ratio):
    """(lambda, mu) of an isotropic solid."""
    nu = check_poisson_ratio(poisson_ratio)
    return 2.0 * shear_modulus * nu / (1.0 - 2.0 * nu), float(shear_modulus)


def linear_stress(strain, shear_modulus, poisson_ratio):
    """sigma = lambda tr(eps) I + 2 mu eps."""
    lam, mu = lame_parameters(shear_modulus, poisson_ratio)
    eps = np.asarray(strain, dtype=float)
    return lam * np.trace(eps) * np.eye(3) + 2.0 * mu * eps


def linear_strain(stress, shear_modulus, poisson_ratio):
    """eps = [sigma - nu/(1 + nu) tr(sigma) I] / (2 G), the inverse of :func:`linear_stress`."""
    nu = check_poisson_ratio(poisson_ratio)
    s = np.asarray(stress, dtype=float)
    return (s - nu / (1.0 + nu) * np.trace(s) * np.eye(3)) / (2.0 * shear_modulus)


# ------------------------------------------------------------ shared collocation helpers
def rigid_translation_diagonal(A, row_sum):
    """Set the diagonal 3x3 blocks of a square collocation matrix (3n, 3n) in place so
    that every block row sums to ``row_sum`` (3, 3): the rigid-body trick.  A constant
    field is then mapped exactly to ``row_sum`` times itself, which fixes the strongly
    singular (principal-value) self term without integrating it."""
    n = A.shape[0] // 3
    blocks = A.reshape(n, 3, n, 3)
    idx = np.arange(n)
    blocks[idx, :, idx, :] = 0.0
    blocks[idx, :, idx, :] = np.asarray(row_sum, dtype=float) - blocks.sum(axis=2)
    return A


def remove_rigid_part(field, functionals, modes):
    """Split a flat field (3n,) or (3n, k) into ``modes @ coef`` and a rest with
    ``functionals @ rest = 0``; returns (coef, rest).  ``functionals`` (6, 3n) are the
    rigid functionals (int f dS, int r x f dS) of the field's discretisation."""
    coef = np.linalg.solve(functionals @ modes, functionals @ field)
    return coef, field - modes @ coef


def _bordered(M, C, sign):
    """[[M, sign C^T], [C, 0]]: M with the six rigid constraints and their multipliers."""
    n3 = M.shape[0]
    A = np.zeros((n3 + 6, n3 + 6))
    A[:n3, :n3] = M
    A[:n3, n3:] = sign * C.T
    A[n3:, :n3] = C
    return A


@dataclass(frozen=True)
class Imbalance:
    """Net force and torque removed from a traction before the elastic solve."""

    force: np.ndarray
    torque: np.ndarray

    def relative(self, scale):
        return float(max(np.linalg.norm(self.force), np.linalg.norm(self.torque)) / scale)


class ElasticCompliance:
    """Traction -> displacement map of one reference shape (body frame, G = 1).

    ``mesh`` is the reference shape in the body frame (centroid at the origin).  Build it
    once per particle; each :meth:`displacement` is then one matrix-vector product.
    """

    def __init__(self, mesh, poisson_ratio, quadrature=None, order=2):
        self.poisson_ratio = check_poisson_ratio(poisson_ratio)
        self.mesh = mesh
        if order not in (1, 2):
            raise InputError(f"elastic order {order!r}: must be 1 (linear) or 2 (quadratic)")
        self.disc = Discretisation(mesh, order, quadrature or QuadratureOptions())
        self.center = mesh.centroid

    @cached_property
    def _rigid(self):
        """Constraint rows C (6, 3n): C u = (int u dS, int r x u dS); the rigid modes'
        tractions for the balance projection are the same weighted functionals."""
        return self.disc.rigid_functionals(self.center)[0]

    def assemble(self):
        """(H, G): H u = G t at the nodes (G = 1).

        H carries its diagonal from the rigid-body identity.  G is assembled as
        ``[2 (1 - 2 nu) int delta/r + int G_stokes] / (16 pi (1 - nu))``; the Stokeslet part
        integrates a normal field to zero on S, and the discrete operator is corrected
        to do so exactly.  Without that, its O(h^p) error on a pressure load would be
        amplified by 1/(1 - 2 nu) near incompressibility.
        """
        d = self.disc
        nu = self.poisson_ratio
        n = d.ndof
        # c + PV int T = 0 for a rigid translation
        H = rigid_translation_diagonal(d.assemble("kelvin_traction", params=(nu,)), np.zeros((3, 3)))
        idx = np.arange(n)
        S = d.assemble("single_layer")
        normals = d.target_normals
        flux = (S @ normals.reshape(-1)).reshape(n, 3)  # discrete int G_stokes . n, exactly 0 in theory
        S.reshape(n, 3, n, 3)[idx, :, idx, :] -= flux[:, :, None] * normals[:, None, :]
        G = S
        G += 2.0 * (1.0 - 2.0 * nu) * d.assemble("coulomb")
        G /= 16.0 * np.pi * (1.0 - nu)
        return H, G

    @cached_property
    def _system(self):
        """LU of the bordered system [[H, C^T], [C, 0]] and G.  The rigid modes are removed
        by int u = 0, int r x u = 0; the multipliers absorb what H cannot reach.  H is
        dropped once factorised, so a particle keeps two dense matrices, not three."""
        H, G = self.assemble()
        A = _bordered(H, self._rigid, 1.0)
        del H
        return sla.lu_factor(A, overwrite_a=True, check_finite=False), G

    def solve(self, traction):
        """Body-frame displacement (3n,) for G = 1 under a balanced body-frame traction (3n,):
        one matrix-vector product and one LU solve."""
        lu, G = self._system
        rhs = np.zeros(G.shape[0] + 6)
        rhs[: G.shape[0]] = G @ traction
        return sla.lu_solve(lu, rhs, check_finite=False)[: G.shape[0]]

    def _at_dofs(self, t, order=None):
        """A traction of density order ``order`` (a function space of bemsweep.function_space;
        None: the one its row count names) at this discretisation's values."""
        return convert(self.mesh, t, self.disc.order, order)

    @property
    def constraints(self):
        """Rows C (6, 3 ndof) of the gauge: C u = (int u dS, int (X - center) x u dS) = 0 for
        every displacement this compliance returns, and C t = 0 for a balanced traction."""
        return self._rigid

    @cached_property
    def _rigid_modes(self):
        """Rigid-mode fields (3n, 6) at the reference dofs: uniform e_k and rotational e_k x r."""
        return rigid_modes(self.disc.targets, self.center)

    def balance(self, traction):
        """Remove the net force and torque of a (n, 3) body-frame traction by subtracting
        a rigid-mode traction field (smooth: no node is singled out, unlike a correction
        weighted by nodal integrals, which vanish at the corners of six-node elements);
        returns (traction, Imbalance)."""
        t = np.asarray(traction, dtype=float).reshape(-1)
        load = self._rigid @ t
        _, t_bal = remove_rigid_part(t, self._rigid, self._rigid_modes)
        return t_bal.reshape(-1, 3), Imbalance(load[:3].copy(), load[3:].copy())

    def displacement(self, traction, shear_modulus=1.0, rotation=None, order=None):
        """Displacement (Nn, 3) at every mesh node under ``traction`` of density order
        ``order`` (0 per element, 1 at the corners as the fluid solver returns it, 2 at
        every node; None: the one its row count names).

        With ``rotation`` (body -> lab, 3x3), traction and displacement are lab-frame
        vectors; without it both are in the body frame.  Returns (u, Imbalance), the
        imbalance in the frame of the input.
        """
        t = np.asarray(traction, dtype=float)
        if rotation is not None:
            t = t @ rotation  # lab -> body: R^T t, row-wise
        order = order_of(self.mesh, len(t)) if order is None else order
        if order == 1 and self.disc.order == 2:  # the fluid's corner traction: one product
            load = self._rigid @ self._at_dofs(t, order).reshape(-1)
            imb = Imbalance(load[:3].copy(), load[3:].copy())
            u = (self.corner_response @ t.reshape(-1)).reshape(-1, 3) / shear_modulus
        else:
            t_bal, imb = self.balance(self._at_dofs(t, order))
            u = self.solve(t_bal.reshape(-1)).reshape(-1, 3) / shear_modulus
            if self.disc.order == 1:
                u = self.mesh.edge_interpolate(u)
        if rotation is not None:
            u = u @ rotation.T
            imb = Imbalance(rotation @ imb.force, rotation @ imb.torque)
        return u, imb


    @cached_property
    def _corner_columns(self):
        """A corner field (3 Nv,) at the dofs: (3 ndof, 3 Nv)."""
        m = self.mesh
        nv3 = 3 * m.n_vertices
        return self._at_dofs(np.eye(nv3).reshape(m.n_vertices, 3, nv3)).reshape(-1, nv3)

    @cached_property
    def corner_balance(self):
        """Rows B (6, 3 Nv): the net force and torque (about the centroid) of a body-frame
        corner traction, as :attr:`corner_response` measures them before removing them."""
        return self._rigid @ self._corner_columns

    @cached_property
    def corner_response(self):
        """Matrix C (3 Nn, 3 Nv), G = 1: a body-frame corner traction (the linear field the
        fluid returns) -> the displacement at every node, balance projection included.
        Built by one LU solve with 3 Nv right-hand sides (a quarter of 3 Nn for quadratic
        displacement), so that a step of the split is one product instead of a product
        with G and an LU solve of the larger system (8x fewer operations; for linear
        displacement the two cost the same, and the split keeps the generic path)."""
        m = self.mesh
        nv3 = 3 * m.n_vertices
        _, columns = remove_rigid_part(self._corner_columns, self._rigid, self._rigid_modes)
        lu, G = self._system
        n3 = G.shape[0]
        rhs = np.zeros((n3 + 6, nv3))
        rhs[:n3] = G @ columns
        u = sla.lu_solve(lu, rhs, overwrite_b=True, check_finite=False)[:n3]
        if self.disc.order == 1:
            u = m.edge_interpolate(u.reshape(m.n_vertices, 3, nv3)).reshape(-1, nv3)
        return u

    @cached_property
    def traction_operator(self):
        """Matrix (3 ndof, 3 ndof), G = 1: the balanced traction t = A u at the dofs that
        produces a constrained displacement u (C u = 0), the inverse of :meth:`solve` on
        that subspace.  From H u + C^T lam = G t, C u = 0, C t = 0: t solves the bordered
        system [[G, -C^T], [C, 0]] [t; lam] = [H u; 0].  Built once per body, from its own
        assembly, so that a compliance used only for displacements keeps two matrices."""
        H, G = self.assemble()
        B = _bordered(G, self._rigid, -1.0)
        del G
        n3 = H.shape[0]
        rhs = np.zeros((n3 + 6, n3))
        rhs[:n3] = H
        del H
        return sla.solve(B, rhs, overwrite_a=True, overwrite_b=True, check_finite=False)[:n3]

    def traction(self, displacement, shear_modulus=1.0, rotation=None):
        """Balanced traction (Nn, 3) at every mesh node that produces ``displacement``
        (given at every node or at the dofs): the inverse of :meth:`displacement`.  Its
        rigid part is removed first (the gauge C u = 0; a rigid motion needs no load).
        Frames as in :meth:`displacement`.  Units: traction in those of ``shear_modulus``
        times displacement / length."""
        u = self._at_dofs(np.asarray(displacement, dtype=float))
        if rotation is not None:
            u = u @ rotation
        _, u = remove_rigid_part(u.reshape(-1), self._rigid, self._rigid_modes)
        t = (self.traction_operator @ u).reshape(-1, 3) * shear_modulus
        if self.disc.order == 1:
            t = self.mesh.edge_interpolate(t)
        return t if rotation is None else t @ rotation.T


def elastic_compliance(mesh, poisson_ratio, quadrature=None, order=2):
    """The compliance of a reference shape (see :class:`ElasticCompliance`)."""
    return ElasticCompliance(mesh, poisson_ratio, quadrature, order)
