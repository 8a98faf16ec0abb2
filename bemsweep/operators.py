"""Boundary integral operators: kernels x quadrature -> dense collocation matrices.

A :class:`Discretisation` fixes the unknowns on a mesh (the element type) and the
collocation points; :func:`assemble` integrates one kernel against every density
shape function, for every collocation point, choosing the singular, near or far rule
per pair.  The wall image of a kernel is a separate part, so a scene without a wall
never evaluates it, and its near field is judged from the image of the target.
"""

from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numba as nb
import numpy as np

from bemsweep.errors import InputError
from bemsweep.kernels import (
    coulomb,
    kelvin_traction,
    single_layer,
    single_layer_image,
    single_layer_pressure,
    single_layer_pressure_image,
    stress_flux,
    stress_flux_image,
)
from bemsweep.quadrature import (
    QuadratureOptions,
    density_basis,
    singular_rule,
    map_point,
    triangle_rule,
)

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")

# Operators, by kernel id; each id names a kernel of the uniform signature in
# bemsweep.kernels.  The assembler receives an id as the *length of a tuple*: a type, so
# every (kernel, image) pair gets its own cached machine code in which the id is a
# constant and the kernel is inlined into the quadrature loops (a runtime id costs 3x,
# and numba's literal dispatch re-resolves on every call).
SINGLE_LAYER = 0  # G_ij(x, y): velocity at x of a point force at y
SINGLE_LAYER_IMAGE = 1  # the Blake image part of G^W(x, y)
STRESS_FLUX = 2  # T_ijk(y, x) n_k(y): stress on the surface of a point force at x
STRESS_FLUX_IMAGE = 3
COULOMB = 4  # delta_ij / |x - y|
PRESSURE = 6  # row 0: P_j(x, y), the pressure of a point force (off-surface targets only)
PRESSURE_IMAGE = 7
KELVIN_TRACTION = 5  # T_ij(x, y; n(y)), strongly singular: its diagonal comes from rigid modes
NO_KERNEL = -1
#: operator name -> (kernel id, its wall image id, near-field factor).  A 1/r^2 kernel
#: needs its near field resolved further out than a 1/r one for the same accuracy: its
#: threshold is the quadrature's near_ratio times the factor.
OPERATORS = {
    "single_layer": (SINGLE_LAYER, SINGLE_LAYER_IMAGE, 1.0),
    "stress_flux": (STRESS_FLUX, STRESS_FLUX_IMAGE, 1.5),
    "coulomb": (COULOMB, NO_KERNEL, 1.0),
    "kelvin_traction": (KELVIN_TRACTION, NO_KERNEL, 1.5),
    "single_layer_pressure": (PRESSURE, PRESSURE_IMAGE, 1.5),
}

#: operator assemblies so far in this process, by name (a wall adds "+image"): lets a
#: test prove that an effect a scene does not ask for is never computed
ASSEMBLY_COUNTS = Counter()

#: element types: name -> (curved geometry, density order)
ELEMENT_TYPES = {
    "flat_constant": (False, 0),
    "flat_linear": (False, 1),
    "curved_linear": (True, 1),
    "curved_quadratic": (True, 2),
}
DEFAULT_ELEMENTS = "curved_linear"


def element_type(name):
    try:
        return ELEMENT_TYPES[name]
    except KeyError:
        raise InputError(f"mesh.elements = {name!r}: must be one of {', '.join(ELEMENT_TYPES)}") from None


@nb.njit(**_JIT)
def evaluate_kernel(kernel, x, y, n, params, out, work):
    """The kernel of a :func:`kernel_marker` at one pair.  Each marker type compiles its
    own copy of this function, in which the id is a constant and the branches fold away."""
    kid = len(kernel) - 1
    if kid == SINGLE_LAYER:
        single_layer(x, y, n, params, out, work)
    elif kid == SINGLE_LAYER_IMAGE:
        single_layer_image(x, y, n, params, out, work)
    elif kid == STRESS_FLUX:
        stress_flux(x, y, n, params, out, work)
    elif kid == STRESS_FLUX_IMAGE:
        stress_flux_image(x, y, n, params, out, work)
    elif kid == COULOMB:
        coulomb(x, y, n, params, out, work)
    elif kid == KELVIN_TRACTION:
        kelvin_traction(x, y, n, params, out, work)
    elif kid == PRESSURE:
        single_layer_pressure(x, y, n, params, out, work)
    elif kid == PRESSURE_IMAGE:
        single_layer_pressure_image(x, y, n, params, out, work)


@nb.njit(**_JIT)
def _accumulate(row, dofs, e, phi, q, c, K):
    """row[:, dof block of local node a] += c phi[q, a] K, for the nodes of element e.
    Indices instead of views: a view per call costs an atomic refcount pair."""
    for a in range(dofs.shape[1]):
        ca = c * phi[q, a]
        col = 3 * dofs[e, a]
        for i in range(3):
            for j in range(3):
                row[i, col + j] += ca * K[i, j]


@nb.njit(**_JIT)
def _integrate_points(kernel, x, params, X, dofs, e, order, pts, wts, scale, row, buf):
    """Add the rule (pts, wts) on element e with nodes X; ``scale`` multiplies wts."""
    K, work, scratch, y, n, phi = buf
    for q in range(pts.shape[0]):
        J = map_point(X, pts[q, 0], pts[q, 1], y, n, scratch)
        density_basis(order, pts[q, 0], pts[q, 1], phi[0])
        evaluate_kernel(kernel, x, y, n, params, K, work)
        _accumulate(row, dofs, e, phi, 0, scale * wts[q] * J, K)
    return pts.shape[0]


@nb.njit(**_JIT)
def _integrate_adaptive(kernel, x, params, pole, X, dofs, e, order, size, ratio, max_depth, base_pts, base_w, row, buf,
                        stack, sub):
    """Midpoint subdivision of the reference triangle until each leaf lies ``ratio`` of
    its size away from ``pole``; the base rule on every leaf."""
    K, work, scratch, y, n, phi = buf
    stack[0, 0] = 0.0
    stack[0, 1] = 0.0
    stack[0, 2] = 1.0
    stack[0, 3] = 0.0
    stack[0, 4] = 0.0
    stack[0, 5] = 1.0
    stack[0, 6] = 0.0
    top = 1
    count = 0
    while top > 0:
        top -= 1
        a0, a1, b0, b1, c0, c1, depth = stack[top]
        cx = (a0 + b0 + c0) / 3.0
        cy = (a1 + b1 + c1) / 3.0
        map_point(X, cx, cy, y, n, scratch)
        d = np.sqrt((pole[0] - y[0]) ** 2 + (pole[1] - y[1]) ** 2 + (pole[2] - y[2]) ** 2)
        leaf_size = size * 0.5**depth
        if d >= ratio * leaf_size or depth >= max_depth:
            for q in range(base_pts.shape[0]):
                s = base_pts[q, 0]
                t = base_pts[q, 1]
                sub[q, 0] = a0 + s * (b0 - a0) + t * (c0 - a0)
                sub[q, 1] = a1 + s * (b1 - a1) + t * (c1 - a1)
            count += _integrate_points(kernel, x, params, X, dofs, e, order, sub, base_w, 0.25**depth, row, buf)
        else:
            ab0, ab1 = 0.5 * (a0 + b0), 0.5 * (a1 + b1)
            bc0, bc1 = 0.5 * (b0 + c0), 0.5 * (b1 + c1)
            ca0, ca1 = 0.5 * (c0 + a0), 0.5 * (c1 + a1)
            children = (
                (a0, a1, ab0, ab1, ca0, ca1),
                (ab0, ab1, b0, b1, bc0, bc1),
                (ca0, ca1, bc0, bc1, c0, c1),
                (ab0, ab1, bc0, bc1, ca0, ca1),
            )
            for ch in children:
                for k in range(6):
                    stack[top, k] = ch[k]
                stack[top, 6] = depth + 1.0
                top += 1
    return count


@nb.njit(**_JIT)
def _integrate_far(kernel, x, params, e, dofs, far_pts, far_nrm, far_w, far_phi, row, K, work, y, n):
    for q in range(far_pts.shape[1]):
        for k in range(3):
            y[k] = far_pts[e, q, k]
            n[k] = far_nrm[e, q, k]
        evaluate_kernel(kernel, x, y, n, params, K, work)
        _accumulate(row, dofs, e, far_phi, q, far_w[e, q], K)
    return far_pts.shape[1]


@nb.njit(**_JIT)
def _is_far(pole, c, e, limit):
    d2 = (pole[0] - c[e, 0]) ** 2 + (pole[1] - c[e, 1]) ** 2 + (pole[2] - c[e, 2]) ** 2
    return d2 >= limit * limit


@nb.njit(parallel=True, **_JIT)
def assemble(kernel, image_kernel, params, targets, geom, sing, far, opts):
    """Dense matrix A (3 n_targets, 3 ndof) with
    ``A[3i:3i+3, 3a:3a+3] = int K(x_i, y) phi_a(y) dS(y)`` (+ the image kernel).

    ``kernel`` and ``image_kernel`` are :func:`kernel_marker` tuples (the image one empty
    without a wall).

    Target ``i`` is singular on the elements ``sing_elem[sing_ptr[i]:sing_ptr[i+1]]``
    at their local node ``sing_local``, where the singular rule ``sing_pts[local]`` applies.
    """
    X, dofs, centroids, sizes = geom
    sing_ptr, sing_elem, sing_local, sing_pts, sing_w = sing
    far_pts, far_nrm, far_w, far_phi, base_pts, base_w = far
    order, ndof, ratio, max_depth = opts
    nt = targets.shape[0]
    ne = X.shape[0]
    A = np.zeros((3 * nt, 3 * ndof))
    evaluations = np.zeros(nt, dtype=np.int64)  # kernel calls per target, for the cost model
    for i in nb.prange(nt):
        x = targets[i]
        image = np.empty(3)
        image[0] = x[0]
        image[1] = x[1]
        image[2] = -x[2]
        K = np.empty((3, 3))
        work = np.empty((3, 3, 3))
        y = np.empty(3)
        n = np.empty(3)
        buf = (K, work, np.empty((5, 6)), y, n, np.empty((1, dofs.shape[1])))
        stack = np.empty((3 * max_depth + 2, 7))
        sub = np.empty((base_pts.shape[0], 2))
        row = A[3 * i : 3 * i + 3]
        lo = sing_ptr[i]
        hi = sing_ptr[i + 1]
        count = 0
        for s in range(lo, hi):
            e = sing_elem[s]
            loc = sing_local[s]
            count += _integrate_points(kernel, x, params, X[e], dofs, e, order, sing_pts[loc], sing_w[loc], 1.0, row, buf)
        for e in range(ne):
            limit = ratio * sizes[e]
            singular = False
            for s in range(lo, hi):
                if sing_elem[s] == e:
                    singular = True
            if not singular:
                if _is_far(x, centroids, e, limit):
                    count += _integrate_far(kernel, x, params, e, dofs, far_pts, far_nrm, far_w, far_phi, row, K, work, y, n)
                else:
                    count += _integrate_adaptive(kernel, x, params, x, X[e], dofs, e, order, sizes[e], ratio, max_depth,
                                        base_pts, base_w, row, buf, stack, sub)
            if len(image_kernel) > 0:
                if _is_far(image, centroids, e, limit):
                    count += _integrate_far(image_kernel, x, params, e, dofs, far_pts, far_nrm, far_w, far_phi, row, K, work, y, n)
                else:
                    count += _integrate_adaptive(image_kernel, x, params, image, X[e], dofs, e, order, sizes[e], ratio, max_depth,
                                        base_pts, base_w, row, buf, stack, sub)
        evaluations[i] = count
    return A, evaluations


@lru_cache(maxsize=None)
def _singular_rule(apex, order):
    return singular_rule(apex, order)


@lru_cache(maxsize=None)
def _triangle_rule(degree):
    return triangle_rule(degree)


def kernel_marker(kid):
    """The kernel id as a type: a tuple of ``kid + 1`` zeros (NO_KERNEL: the empty tuple)."""
    return (0,) * (kid + 1)


def _stack_rules(rules):
    """Rules of different lengths as (k, q, 2) points and (k, q) weights, zero-padded."""
    q = max(len(w) for _, w in rules)
    pts = np.full((len(rules), q, 2), 1.0 / 3.0)
    wts = np.zeros((len(rules), q))
    for k, (p, w) in enumerate(rules):
        pts[k, : len(w)] = p
        wts[k, : len(w)] = w
    return pts, wts


@dataclass(eq=False)
class Discretisation:
    """Unknowns on a mesh: constant densities collocated at element centroids, or linear
    densities collocated at the corners.  Integral functionals of a density come out of
    :attr:`weights`, :attr:`first_moments` and :attr:`normal_weights`."""

    mesh: object
    order: int
    quadrature: QuadratureOptions = field(default_factory=QuadratureOptions)

    def __post_init__(self):
        m = self.mesh
        if self.order == 0:
            self.dofs = np.arange(m.n_elements).reshape(-1, 1)
            self.ndof = m.n_elements
            sing_elem = np.arange(m.n_elements)
            sing_local = np.zeros(m.n_elements, dtype=np.int64)
            owner = sing_elem
            apexes = [(1 / 3, 1 / 3)]
        elif self.order == 1:
            self.dofs = np.ascontiguousarray(m.triangles)
            self.ndof = m.n_vertices
            ne = m.n_elements
            sing_elem = np.tile(np.arange(ne), 3)
            sing_local = np.repeat(np.arange(3), ne)
            owner = m.triangles.T.ravel()
            apexes = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
        elif self.order == 2:
            self.dofs = np.ascontiguousarray(m.elements)
            self.ndof = len(m.nodes)
            ne = m.n_elements
            sing_elem = np.tile(np.arange(ne), 6)
            sing_local = np.repeat(np.arange(6), ne)
            owner = m.elements.T.ravel()
            apexes = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.0), (0.5, 0.5), (0.0, 0.5)]
        else:
            raise InputError(f"density order {self.order!r}: must be 0, 1 or 2")
        perm = np.argsort(owner, kind="stable")
        rules = [_singular_rule(a, self.quadrature.singular_order) for a in apexes]
        # target i is singular on elements sing_elem[ptr[i]:ptr[i+1]] at local node sing_local
        self._singular = (
            np.concatenate([[0], np.cumsum(np.bincount(owner, minlength=self.ndof))]).astype(np.int64),
            np.ascontiguousarray(sing_elem[perm]),
            np.ascontiguousarray(sing_local[perm]).astype(np.int64),
            *_stack_rules(rules),
        )
        self.base_pts, self.base_w = _triangle_rule(self.quadrature.far_degree)

    @cached_property
    def targets(self):
        """Collocation points (ndof, 3)."""
        return {0: self.mesh.centroids, 1: self.mesh.vertices.copy(), 2: self.mesh.nodes}[self.order]

    @cached_property
    def target_normals(self):
        return {0: self.mesh.normals, 1: self.mesh.vertex_normals}.get(self.order, self.mesh.node_normals)

    def _basis_at(self, pts):
        phi = np.empty((len(pts), self.dofs.shape[1]))
        for q, (s, t) in enumerate(pts):
            density_basis(self.order, s, t, phi[q])
        return phi

    @cached_property
    def far_rule(self):
        pts, nrm, w = self.mesh.rule(self.quadrature.far_degree)
        return pts, nrm, w, self._basis_at(self.base_pts)

    def _project(self, values_per_point, degree=8):
        """``int phi_a v dS`` per dof for point values v (Ne, Q, k) of a fine rule."""
        pts, _ = triangle_rule(degree)
        phi = self._basis_at(pts)
        _, _, w = self.mesh.rule(degree)
        local = np.einsum("eq,qa,eqk->eak", w, phi, values_per_point)
        out = np.zeros((self.ndof, values_per_point.shape[-1]))
        np.add.at(out, self.dofs.ravel(), local.reshape(-1, values_per_point.shape[-1]))
        return out

    @cached_property
    def weights(self):
        """``int phi_a dS`` (ndof,): the integral of a density is ``weights @ f``."""
        pts, _, w = self.mesh.rule(8)
        return self._project(np.ones(pts.shape[:2] + (1,)))[:, 0]

    @cached_property
    def first_moments(self):
        """``int phi_a x dS`` (ndof, 3), about the origin."""
        pts, _, _ = self.mesh.rule(8)
        return self._project(pts)

    @cached_property
    def normal_weights(self):
        """``int phi_a n dS`` (ndof, 3)."""
        _, nrm, _ = self.mesh.rule(8)
        return self._project(nrm)

    def rigid_functionals(self, center):
        """Rows (6, 3 ndof) with rows @ f = (int f dS, int (x - center) x f dS) for a nodal
        density f, and the first moments M_a = int phi_a (x - center) dS (ndof, 3)."""
        W = self.weights
        M = self.first_moments - W[:, None] * np.asarray(center, float)
        C = np.zeros((6, 3 * self.ndof))
        for k in range(3):
            C[k, k::3] = W
        # int r x f = sum_a M_a x f_a = sum_a [M_a]_x f_a
        C[3, 1::3], C[3, 2::3] = -M[:, 2], M[:, 1]
        C[4, 0::3], C[4, 2::3] = M[:, 2], -M[:, 0]
        C[5, 0::3], C[5, 1::3] = -M[:, 1], M[:, 0]
        return C, M

    def assemble(self, operator, wall=False, targets=None, count=False, params=(0.0,)):
        """Matrix of the operator named in :data:`OPERATORS`, at the collocation points
        or at other ``targets`` (n, 3).  ``wall`` adds the image part; without it the
        image kernel is never evaluated.  With ``count``, also the number of kernel
        evaluations it took."""
        q = self.quadrature
        m = self.mesh
        if targets is None:
            targets, sing = self.targets, self._singular
        else:  # off-surface targets: no singular pairs
            sing = (np.zeros(len(targets) + 1, dtype=np.int64),) + self._singular[1:]
        geom = (m.element_nodes, self.dofs, np.ascontiguousarray(m.centroids), m.sizes)
        far = self.far_rule + (self.base_pts, self.base_w)
        kid, image, factor = OPERATORS[operator]
        opts = (self.order, self.ndof, float(q.near_ratio * factor), int(q.max_depth))
        ASSEMBLY_COUNTS[operator + ("+image" if wall else "")] += 1
        targets = np.ascontiguousarray(targets, dtype=float)
        params = np.asarray(params, dtype=float)
        A, evaluations = assemble(kernel_marker(kid), kernel_marker(image if wall else NO_KERNEL), params,
                                  targets, geom, sing, far, opts)
        return (A, int(evaluations.sum())) if count else A
