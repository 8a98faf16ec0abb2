"""The elastic particle: displacement of a linear-elastic body under a surface traction.

Boundary integral equation of the body (Kelvin kernels, ``physics.md`` section 2):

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
from bemsweep.fluid import cross_matrix
from bemsweep.operators import Discretisation
from bemsweep.quadrature import QuadratureOptions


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
        H = d.assemble("kelvin_traction", params=(nu,))
        blocks = H.reshape(n, 3, n, 3)
        idx = np.arange(n)
        blocks[idx, :, idx, :] = 0.0
        # c + PV int T = 0 for a rigid translation: the diagonal block is minus the rest
        blocks[idx, :, idx, :] = -blocks.sum(axis=2)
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
        C = self._rigid
        n3 = H.shape[0]
        A = np.zeros((n3 + 6, n3 + 6))
        A[:n3, :n3] = H
        del H
        A[:n3, n3:] = C.T
        A[n3:, :n3] = C
        return sla.lu_factor(A, overwrite_a=True, check_finite=False), G

    def solve(self, traction):
        """Body-frame displacement (3n,) for G = 1 under a balanced body-frame traction (3n,):
        one matrix-vector product and one LU solve."""
        lu, G = self._system
        rhs = np.zeros(G.shape[0] + 6)
        rhs[: G.shape[0]] = G @ traction
        return sla.lu_solve(lu, rhs, check_finite=False)[: G.shape[0]]

    def _at_dofs(self, t):
        m = self.mesh
        if len(t) == self.disc.ndof:
            return t
        if len(t) == m.n_elements:  # constant per element -> area-weighted corner values
            t = m.element_to_vertex(t)
        if len(t) == m.n_vertices:  # linear corner field -> quadratic nodes
            return t if self.disc.order == 1 else m.edge_interpolate(t)
        if len(t) == len(m.nodes):  # quadratic node field -> the corners of a linear one
            return t[: m.n_vertices]
        raise ValueError(f"traction has {len(t)} rows; the mesh has {m.n_elements} elements, "
                         f"{m.n_vertices} corners, {len(m.nodes)} nodes")

    @cached_property
    def _rigid_modes(self):
        """Rigid-mode traction fields (3n, 6): uniform e_k and rotational e_k x r at the
        nodes, and the LU of their 6x6 loads C @ modes."""
        r = self.disc.targets - self.center
        n = len(r)
        modes = np.hstack([np.tile(np.eye(3), (n, 1)), -cross_matrix(r).reshape(3 * n, 3)])
        return modes, sla.lu_factor(self._rigid @ modes)

    def balance(self, traction):
        """Remove the net force and torque of a (n, 3) body-frame traction by subtracting
        a rigid-mode traction field (smooth: no node is singled out, unlike a correction
        weighted by nodal integrals, which vanish at the corners of six-node elements);
        returns (traction, Imbalance)."""
        modes, lu = self._rigid_modes
        t = np.asarray(traction, dtype=float).reshape(-1)
        load = self._rigid @ t
        t_bal = t - modes @ sla.lu_solve(lu, load)
        return t_bal.reshape(-1, 3), Imbalance(load[:3].copy(), load[3:].copy())

    def displacement(self, traction, shear_modulus=1.0, rotation=None):
        """Displacement (Nn, 3) at every mesh node under ``traction`` given at the
        corners (a linear field, as the fluid solver returns it) or at every node.

        With ``rotation`` (body -> lab, 3x3), traction and displacement are lab-frame
        vectors; without it both are in the body frame.  Returns (u, Imbalance), the
        imbalance in the frame of the input.
        """
        t = self._at_dofs(np.asarray(traction, dtype=float))
        if rotation is not None:
            t = t @ rotation  # lab -> body: R^T t, row-wise
        t_bal, imb = self.balance(t)
        u = self.solve(t_bal.reshape(-1)).reshape(-1, 3) / shear_modulus
        if self.disc.order == 1:
            u = self.mesh.edge_interpolate(u)
        if rotation is not None:
            u = u @ rotation.T
            imb = Imbalance(rotation @ imb.force, rotation @ imb.torque)
        return u, imb


def elastic_compliance(mesh, poisson_ratio, quadrature=None, order=2):
    """The compliance of a reference shape (see :class:`ElasticCompliance`)."""
    return ElasticCompliance(mesh, poisson_ratio, quadrature, order)
