"""Boundary integral operators: kernels x quadrature -> dense collocation matrices.

A :class:`Discretisation` fixes the unknowns on a mesh (the element type) and the
collocation points; :func:`assemble` integrates one kernel against every density
shape function, for every collocation point, choosing the singular, near or far rule
per pair.  A boundary's image kernels (``bemsweep.boundaries``) are separate parts, so
unbounded flow never evaluates them, and each part's near field is judged from the
target's image in the part's mirror plane; one pass takes up to two of them (the channel's
two walls), a kernel of the assembly registry (:data:`OWN_ASSEMBLIES`) its own routine.
"""

from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numba as nb
import numpy as np

from bemsweep.errors import InputError
from bemsweep.function_space import LOCAL_DOFS, dof_points
from bemsweep.kernels import channel
from bemsweep.kernels import (
    coulomb_pair,
    double_layer_image_pair,
    kelvin_traction_pair,
    single_layer_image_pair,
    single_layer_pair,
    single_layer_pressure_image_pair,
    single_layer_pressure_pair,
    stokeslet_traction_image_pair,
    stokeslet_traction_pair,
)
from bemsweep.quadrature import (
    QuadratureOptions,
    basis_coefficients,
    density_basis,
    map_coefficients,
    singular_rule,
    surface_point,
    triangle_rule,
)

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")

# Operators, by kernel id; each id names a kernel's pair form in
# bemsweep.kernels.  The assembler receives an id as the *length of a tuple*: a type, so
# every (kernel, image) pair gets its own cached machine code in which the id is a
# constant and the kernel is inlined into the quadrature loops (a runtime id costs 3x,
# and numba's literal dispatch re-resolves on every call).
SINGLE_LAYER = 0  # G_ij(x, y): velocity at x of a point force at y
SINGLE_LAYER_IMAGE = 1  # the Blake image part of G^W(x, y): the plane wall's (as the other *_IMAGE)
STOKESLET_TRACTION = 2  # T_ijk(y, x) n_k(y): stress on the surface of a point force at x
STOKESLET_TRACTION_IMAGE = 3
COULOMB = 4  # delta_ij / |x - y|
PRESSURE = 6  # row 0: P_j(x, y), the pressure of a point force (off-surface targets only)
PRESSURE_IMAGE = 7
DOUBLE_LAYER_IMAGE = 8  # STOKESLET_TRACTION_IMAGE with each block transposed (the free-space part is symmetric)
KELVIN_TRACTION = 5  # T_ij(x, y; n(y)), strongly singular: its diagonal comes from rigid modes
# the channel's (bemsweep.kernels.channel): Blake's image in the upper wall, and the smooth remainder
UPPER_SINGLE_LAYER = 9
UPPER_STOKESLET_TRACTION = 10
UPPER_DOUBLE_LAYER = 11
UPPER_PRESSURE = 12
REMAINDER_SINGLE_LAYER = 13
REMAINDER_STOKESLET_TRACTION = 14
REMAINDER_DOUBLE_LAYER = 15
REMAINDER_PRESSURE = 16
NO_KERNEL = -1
#: the assembly registry: kernels integrated by an assembler of their own, not pair by pair
#: (id -> (assembler, its kind)).  The channel's remainder is smooth in the slit (the far
#: rule everywhere) and its table is narrowed to a target's height once per target.
OWN_ASSEMBLIES = {
    REMAINDER_SINGLE_LAYER: (channel.assemble_remainder, channel.VELOCITY),
    REMAINDER_STOKESLET_TRACTION: (channel.assemble_remainder, channel.TRACTION),
    REMAINDER_DOUBLE_LAYER: (channel.assemble_remainder, channel.DOUBLE_LAYER),
    REMAINDER_PRESSURE: (channel.assemble_remainder, channel.PRESSURE),
}
#: operator name -> (free-space kernel id, near-field factor); a boundary names each one's
#: image kernels.  A 1/r^2 kernel needs its near field resolved further out than a 1/r one
#: for the same accuracy: its threshold is the quadrature's near_ratio times the factor.
OPERATORS = {
    "single_layer": (SINGLE_LAYER, 1.0),
    "stokeslet_traction": (STOKESLET_TRACTION, 1.5),
    # acting on a smooth velocity the double layer needs no wider near field: factor 1 and
    # 1.5 give a soft prolate's motion at h = 2 equal to 1e-7 (levels 1, 2), 15% cheaper
    "double_layer": (STOKESLET_TRACTION, 1.0),
    "coulomb": (COULOMB, 1.0),
    "kelvin_traction": (KELVIN_TRACTION, 1.5),
    "single_layer_pressure": (PRESSURE, 1.5),
}

#: operators whose free-space kernel takes params of its own (a boundary part with params
#: then gets a pass of its own)
PARAMETRISED = {"kelvin_traction"}

#: operator assemblies so far in this process, by name (a boundary's images add "+image"):
#: lets a test prove that an effect a scene does not ask for is never computed
ASSEMBLY_COUNTS = Counter()


@nb.njit(**_JIT)
def evaluate_pair(kernel, x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """The kernel of a :func:`kernel_marker` at one pair, as a row-major 9-tuple (the pair
    form of bemsweep.kernels).  Each marker type compiles its own copy, in which the id
    is a constant and the branches fold away."""
    kid = len(kernel) - 1
    if kid == SINGLE_LAYER:
        return single_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == SINGLE_LAYER_IMAGE:
        return single_layer_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == STOKESLET_TRACTION:
        return stokeslet_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == STOKESLET_TRACTION_IMAGE:
        return stokeslet_traction_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == COULOMB:
        return coulomb_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == KELVIN_TRACTION:
        return kelvin_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == PRESSURE:
        return single_layer_pressure_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == PRESSURE_IMAGE:
        return single_layer_pressure_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == DOUBLE_LAYER_IMAGE:
        return double_layer_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == UPPER_SINGLE_LAYER:
        return channel.upper_single_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == UPPER_STOKESLET_TRACTION:
        return channel.upper_stokeslet_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == UPPER_DOUBLE_LAYER:
        return channel.upper_double_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    elif kid == UPPER_PRESSURE:
        return channel.upper_pressure_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@nb.njit(**_JIT)
def _madd9(acc, c, k):
    return (acc[0] + c * k[0], acc[1] + c * k[1], acc[2] + c * k[2], acc[3] + c * k[3], acc[4] + c * k[4],
            acc[5] + c * k[5], acc[6] + c * k[6], acc[7] + c * k[7], acc[8] + c * k[8])


@nb.njit(**_JIT)
def _poly(B, a, u, v):
    """The quadratic ``B[a] . (1, u, v, u^2, uv, v^2)``."""
    return B[a, 0] + u * (B[a, 1] + B[a, 3] * u + B[a, 4] * v) + v * (B[a, 2] + B[a, 5] * v)


@nb.njit(**_JIT)
def _integrate_rule(kernel, params, x, G, e, B, u, v, w, npts):
    """``int K(x, y) phi_a(y) dS(y)`` on element e (map coefficients G) for the three
    density functions of B (3, 6) by the rule (u, v, w)[:npts], as a 27-tuple
    ``[9a + 3i + j]``.  Sums in scalars only, so the loop over points vectorises."""
    z = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    s0 = z
    s1 = z
    s2 = z
    for p in range(npts):
        uu = u[p]
        vv = v[p]
        y0, y1, y2, m0, m1, m2 = surface_point(G, e, uu, vv)
        J = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        iJ = 1.0 / J
        k = evaluate_pair(kernel, x[0], x[1], x[2], y0, y1, y2, m0 * iJ, m1 * iJ, m2 * iJ, params, 0.0)
        c = w[p] * J
        s0 = _madd9(s0, c * _poly(B, 0, uu, vv), k)
        s1 = _madd9(s1, c * _poly(B, 1, uu, vv), k)
        s2 = _madd9(s2, c * _poly(B, 2, uu, vv), k)
    return s0 + s1 + s2


@nb.njit(**_JIT)
def _add_rule(kernel, params, x, G, e, bases, dofs, u, v, w, npts, A, r0):
    """A[r0:r0+3, dof blocks of element e] += the rule's integrals; returns the kernel
    evaluations.  Density functions go in groups of three (two for quadratic elements)."""
    nloc = dofs.shape[1]
    for g in range(bases.shape[0]):
        s = _integrate_rule(kernel, params, x, G, e, bases[g], u, v, w, npts)
        for a in range(min(3, nloc - 3 * g)):
            col = 3 * dofs[e, 3 * g + a]
            for i in range(3):
                for j in range(3):
                    A[r0 + i, col + j] += s[9 * a + 3 * i + j]
    return npts * bases.shape[0]


@nb.njit(**_JIT)
def _add_adaptive(kernel, params, x, pole, G, e, bases, dofs, size, ratio, max_depth, base_pts, base_w, A, r0,
                  stack, pu, pv, pw):
    """Midpoint subdivision of the reference triangle until each leaf lies ``ratio`` of
    its size away from ``pole``; the base rule on every leaf.  Leaf points are gathered
    in (pu, pv, pw) and integrated in batches."""
    stack[0, 0] = 0.0
    stack[0, 1] = 0.0
    stack[0, 2] = 1.0
    stack[0, 3] = 0.0
    stack[0, 4] = 0.0
    stack[0, 5] = 1.0
    stack[0, 6] = 0.0  # depth
    stack[0, 7] = 1.0  # 0.5 ** depth
    top = 1
    npts = 0
    count = 0
    nq = base_pts.shape[0]
    while top > 0:
        top -= 1
        a0, a1, b0, b1 = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        c0, c1, depth, h = stack[top, 4], stack[top, 5], stack[top, 6], stack[top, 7]
        y0, y1, y2, _, _, _ = surface_point(G, e, (a0 + b0 + c0) / 3.0, (a1 + b1 + c1) / 3.0)
        d = np.sqrt((pole[0] - y0) ** 2 + (pole[1] - y1) ** 2 + (pole[2] - y2) ** 2)
        if d >= ratio * size * h or depth >= max_depth:
            if npts + nq > pu.shape[0]:
                count += _add_rule(kernel, params, x, G, e, bases, dofs, pu, pv, pw, npts, A, r0)
                npts = 0
            for q in range(nq):
                s = base_pts[q, 0]
                t = base_pts[q, 1]
                pu[npts] = a0 + s * (b0 - a0) + t * (c0 - a0)
                pv[npts] = a1 + s * (b1 - a1) + t * (c1 - a1)
                pw[npts] = base_w[q] * h * h
                npts += 1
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
                stack[top, 7] = 0.5 * h
                top += 1
    if npts > 0:
        count += _add_rule(kernel, params, x, G, e, bases, dofs, pu, pv, pw, npts, A, r0)
    return count


@nb.njit(**_JIT)
def _is_far(pole, c, e, limit):
    d2 = (pole[0] - c[e, 0]) ** 2 + (pole[1] - c[e, 1]) ** 2 + (pole[2] - c[e, 2]) ** 2
    return d2 >= limit * limit


#: targets per chunk of the far field: the vector lanes of its inner loops
LANES = 8
NEAR, FAR, SINGULAR = 0, 1, 2  # the rule of one (element, target) pair


@nb.njit(**_JIT)
def _far_lanes(kernel, image_kernel, second_kernel, params, xs, e, far_pts, far_nrm, far_w, far_phi, mf, mi, ms,
               KB, KBf, Lf):
    """``L[a, 3i + j, t] = sum_q w_q phi_a(q) K_ij(x_t, y_q)`` (``Lf`` flat) over the far
    rule of element e for the chunk's targets ``xs`` (3, lanes), kernel and images summed,
    each weighted by its lane mask (1 far, 0 not).  The inner loops are the vector loops:
    over lanes for the kernel, over a node's 9 x lanes block for the sums."""
    image = len(image_kernel) > 0
    second = len(second_kernel) > 0
    lanes = mf.shape[0]  # a run-time trip count: LLVM fully unrolls a constant one and then fails to vectorise
    block = 9 * lanes  # KBf is KB (9, lanes) flat: 2-D for the kernel loop, which vectorises only so
    Lf[:] = 0.0
    for q in range(far_pts.shape[1]):
        y0, y1, y2 = far_pts[e, q, 0], far_pts[e, q, 1], far_pts[e, q, 2]
        n0, n1, n2 = far_nrm[e, q, 0], far_nrm[e, q, 1], far_nrm[e, q, 2]
        w = far_w[e, q]
        for t in range(lanes):
            k = evaluate_pair(kernel, xs[0, t], xs[1, t], xs[2, t], y0, y1, y2, n0, n1, n2, params, 1.0 - mf[t])
            k = _madd9((0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), w * mf[t], k)
            if image:
                g = evaluate_pair(image_kernel, xs[0, t], xs[1, t], xs[2, t], y0, y1, y2, n0, n1, n2, params,
                                  1.0 - mi[t])
                k = _madd9(k, w * mi[t], g)
            if second:
                g = evaluate_pair(second_kernel, xs[0, t], xs[1, t], xs[2, t], y0, y1, y2, n0, n1, n2, params,
                                  1.0 - ms[t])
                k = _madd9(k, w * ms[t], g)
            KB[0, t] = k[0]
            KB[1, t] = k[1]
            KB[2, t] = k[2]
            KB[3, t] = k[3]
            KB[4, t] = k[4]
            KB[5, t] = k[5]
            KB[6, t] = k[6]
            KB[7, t] = k[7]
            KB[8, t] = k[8]
        for a in range(far_phi.shape[1]):
            p = far_phi[q, a]
            base = a * block
            for m in range(block):
                Lf[base + m] += p * KBf[m]


@nb.njit(**_JIT)
def _classify(targets, t0, nl, centroids, sizes, ratio, mirrors, sing_ptr, sing_elem, rule, rule_image):
    """Rule of every (element, lane) pair of the chunk starting at target t0, for the
    kernel (``rule``) and for each image part (``rule_image[m]``, its pole the target
    mirrored in z = ``mirrors[m]``); lanes past the last target (nl of them are real) are
    NEAR, which the far field masks out and the near field never visits."""
    pole = np.empty(3)
    ne = centroids.shape[0]
    for t in range(rule.shape[1]):
        if t >= nl:
            rule[:, t] = NEAR
            rule_image[:, :, t] = NEAR
            continue
        i = t0 + t
        for k in range(3):
            pole[k] = targets[i, k]
        for e in range(ne):
            rule[e, t] = FAR if _is_far(pole, centroids, e, ratio * sizes[e]) else NEAR
        for m in range(rule_image.shape[0]):
            pole[2] = 2.0 * mirrors[m] - targets[i, 2]  # the image of the target
            for e in range(ne):
                rule_image[m, e, t] = FAR if _is_far(pole, centroids, e, ratio * sizes[e]) else NEAR
        for s in range(sing_ptr[i], sing_ptr[i + 1]):
            rule[sing_elem[s], t] = SINGULAR


@nb.njit(parallel=True, **_JIT)
def assemble(kernel, images, params, targets, geom, sing, far, opts):
    """Dense matrix A (3 n_targets, 3 ndof) with
    ``A[3i:3i+3, 3a:3a+3] = int K(x_i, y) phi_a(y) dS(y)`` (+ the image kernels).

    ``kernel`` and the two of ``images`` are :func:`kernel_marker` tuples (any may be empty:
    no image part, or image parts alone); image part m's pole is the target mirrored in the
    plane z = ``opts[3 + m]``, and each part's near field is judged and refined from its own
    pole.

    Target ``i`` is singular on the elements ``sing_elem[sing_ptr[i]:sing_ptr[i+1]]``
    at their local node ``sing_local``, where the singular rule ``sing_*[local]`` applies.

    Targets go in chunks of LANES.  The far field (most pairs) is vectorised over the
    targets of a chunk, with a per-lane mask for the pairs that are not far; the
    singular and adaptive near rules then run per target, vectorised over their points.
    """
    G, dofs, centroids, sizes, bases = geom
    sing_ptr, sing_elem, sing_local, sing_u, sing_v, sing_w, sing_n = sing
    far_pts, far_nrm, far_w, far_phi, base_pts, base_w = far
    ndof, ratio, max_depth, mirror, second_mirror = opts
    # the kernels' one parameter (a material constant, a wall's height) as a value: read from an
    # array, which might alias the blocks the far field writes, it was reloaded in the vector
    # loop and the upper wall's image cost 6x the lower one's
    params = (params[0],)
    image_kernel, second_kernel = images
    mirrors = np.array([mirror, second_mirror])
    nt = targets.shape[0]
    ne = G.shape[0]
    nq = far_pts.shape[1]
    nloc = dofs.shape[1]
    main = len(kernel) > 0
    wall = len(image_kernel) > 0
    second = len(second_kernel) > 0
    A = np.zeros((3 * nt, 3 * ndof))
    evaluations = np.zeros(nt, dtype=np.int64)  # kernel calls per target, for the cost model
    for c in nb.prange((nt + LANES - 1) // LANES):
        t0 = c * LANES
        nl = min(LANES, nt - t0)
        rule = np.empty((ne, LANES), dtype=np.int8)
        rule_image = np.empty((2 if second else 1, ne, LANES), dtype=np.int8)
        _classify(targets, t0, nl, centroids, sizes, ratio, mirrors, sing_ptr, sing_elem, rule, rule_image)
        xs = np.empty((3, LANES))
        for t in range(LANES):
            for k in range(3):
                xs[k, t] = targets[t0 + min(t, nl - 1), k]
        mf = np.empty(LANES)
        mi = np.empty(LANES)
        ms = np.zeros(LANES)
        KB = np.empty((9, LANES))
        KBf = KB.reshape(-1)
        Lf = np.empty(9 * LANES * nloc)
        for e in range(ne):
            active = 0
            for t in range(LANES):
                mf[t] = 1.0 if main and rule[e, t] == FAR else 0.0
                mi[t] = 1.0 if wall and rule_image[0, e, t] == FAR else 0.0
                if second:
                    ms[t] = 1.0 if rule_image[1, e, t] == FAR else 0.0
                active += int(mf[t] + mi[t] + ms[t])
            if active == 0:
                continue
            _far_lanes(kernel, image_kernel, second_kernel, params, xs, e, far_pts, far_nrm, far_w, far_phi, mf, mi,
                       ms, KB, KBf, Lf)
            for t in range(nl):
                r = 3 * (t0 + t)
                evaluations[t0 + t] += nq * int(mf[t] + mi[t] + ms[t])
                for a in range(nloc):
                    col = 3 * dofs[e, a]
                    for i in range(3):
                        for j in range(3):
                            A[r + i, col + j] += Lf[(9 * a + 3 * i + j) * LANES + t]
        # per target: the singular and the adaptive near rules
        stack = np.empty((3 * max_depth + 2, 8))
        pu = np.empty(32 * base_pts.shape[0])
        pv = np.empty_like(pu)
        pw = np.empty_like(pu)
        image = np.empty(3)
        second_image = np.empty(3)
        for t in range(nl):
            i = t0 + t
            x = targets[i]
            image[0] = x[0]
            image[1] = x[1]
            image[2] = 2.0 * mirror - x[2]
            second_image[0] = x[0]
            second_image[1] = x[1]
            second_image[2] = 2.0 * second_mirror - x[2]
            count = 0
            for s in range(sing_ptr[i], sing_ptr[i + 1] if main else sing_ptr[i]):
                loc = sing_local[s]
                count += _add_rule(kernel, params, x, G, sing_elem[s], bases, dofs, sing_u[loc], sing_v[loc],
                                   sing_w[loc], sing_n[loc], A, 3 * i)
            for e in range(ne):
                if main and rule[e, t] == NEAR:
                    count += _add_adaptive(kernel, params, x, x, G, e, bases, dofs, sizes[e], ratio, max_depth,
                                           base_pts, base_w, A, 3 * i, stack, pu, pv, pw)
                if wall and rule_image[0, e, t] == NEAR:
                    count += _add_adaptive(image_kernel, params, x, image, G, e, bases, dofs, sizes[e], ratio,
                                           max_depth, base_pts, base_w, A, 3 * i, stack, pu, pv, pw)
                if second and rule_image[1, e, t] == NEAR:
                    count += _add_adaptive(second_kernel, params, x, second_image, G, e, bases, dofs, sizes[e], ratio,
                                           max_depth, base_pts, base_w, A, 3 * i, stack, pu, pv, pw)
            evaluations[i] += count
    return A, evaluations


@lru_cache(maxsize=None)
def _singular_rule(apex, order):
    return singular_rule(apex, order)


@lru_cache(maxsize=None)
def _basis(order, degree):
    """The density functions of an order at the points of the degree rule, (Q, a)."""
    pts, _ = triangle_rule(degree)
    phi = np.empty((len(pts), LOCAL_DOFS[order]))
    for q, (s, t) in enumerate(pts):
        density_basis(order, s, t, phi[q])
    phi.setflags(write=False)
    return phi


def kernel_marker(kid):
    """The kernel id as a type: a tuple of ``kid + 1`` zeros (NO_KERNEL: the empty tuple)."""
    return (0,) * (kid + 1)


def _stack_rules(rules):
    """Rules of different lengths as (k, q) coordinates u, v and weights, zero-padded, and
    the length of each."""
    q = max(len(w) for _, w in rules)
    u = np.full((len(rules), q), 1.0 / 3.0)
    v = np.full((len(rules), q), 1.0 / 3.0)
    wts = np.zeros((len(rules), q))
    for k, (p, w) in enumerate(rules):
        u[k, : len(w)] = p[:, 0]
        v[k, : len(w)] = p[:, 1]
        wts[k, : len(w)] = w
    return u, v, wts, np.array([len(w) for _, w in rules], dtype=np.int64)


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
        self.base_pts, self.base_w = triangle_rule(self.quadrature.far_degree)

    @cached_property
    def targets(self):
        """Collocation points (ndof, 3)."""
        return dof_points(self.mesh, self.order)

    @cached_property
    def target_normals(self):
        return {0: self.mesh.normals, 1: self.mesh.vertex_normals}.get(self.order, self.mesh.node_normals)

    @cached_property
    def far_rule(self):
        pts, nrm, w = self.mesh.rule(self.quadrature.far_degree)
        return pts, nrm, w, _basis(self.order, self.quadrature.far_degree)

    @cached_property
    def _map(self):
        """The elements' polynomial maps, shared by every assembly on this mesh."""
        return map_coefficients(self.mesh.element_nodes)

    def project(self, values, degree=8):
        """``int phi_a g dS`` per dof, (ndof, k), for a field g given at the points of the
        mesh's degree-``degree`` rule, ``values`` (Ne, Q, k)."""
        _, _, w = self.mesh.rule(degree)
        wphi = w[:, :, None] * _basis(self.order, degree)[None]  # (Ne, Q, a)
        k = values.shape[-1]
        local = np.matmul(wphi.transpose(0, 2, 1), values).reshape(-1, k)  # (Ne * a, k)
        idx = self.dofs.ravel()
        return np.stack([np.bincount(idx, local[:, j], minlength=self.ndof) for j in range(k)], axis=1)

    @cached_property
    def _moments(self):
        """``int phi_a (1, x, n) dS`` per dof, (ndof, 7): one projection for all of
        :attr:`weights`, :attr:`first_moments`, :attr:`normal_weights`."""
        pts, nrm, _ = self.mesh.rule(8)
        return self.project(np.concatenate([np.ones(pts.shape[:2] + (1,)), pts, nrm], axis=2))

    @property
    def weights(self):
        """``int phi_a dS`` (ndof,): the integral of a density is ``weights @ f``."""
        return self._moments[:, 0]

    @property
    def first_moments(self):
        """``int phi_a x dS`` (ndof, 3), about the origin."""
        return self._moments[:, 1:4]

    @property
    def normal_weights(self):
        """``int phi_a n dS`` (ndof, 3)."""
        return self._moments[:, 4:7]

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

    def assemble(self, operator, boundary=None, targets=None, count=False, params=(0.0,)):
        """Matrix of the operator named in :data:`OPERATORS`, at the collocation points
        or at other ``targets`` (n, 3).  ``boundary`` adds its image parts (none: unbounded
        flow, whose assembly never evaluates an image kernel).  With ``count``, also the
        number of kernel evaluations it took."""
        q = self.quadrature
        m = self.mesh
        if targets is None:
            targets, sing = self.targets, self._singular
        else:  # off-surface targets: no singular pairs
            sing = (np.zeros(len(targets) + 1, dtype=np.int64),) + self._singular[1:]
        geom = (self._map, self.dofs, np.ascontiguousarray(m.centroids), m.sizes, basis_coefficients(self.order))
        far = self.far_rule + (self.base_pts, self.base_w)
        kid, factor = OPERATORS[operator]
        parts = boundary.images(operator) if boundary is not None else ()
        ASSEMBLY_COUNTS[operator + ("+image" if parts else "")] += 1
        targets = np.ascontiguousarray(targets, dtype=float)
        params = np.asarray(params, dtype=float)

        def run(kernel, slots, own):  # the kernel with up to two image parts, or image parts alone
            mirrors = [float(part.mirror) for part in slots] + [0.0] * (2 - len(slots))
            opts = (self.ndof, float(q.near_ratio * factor), int(q.max_depth), *mirrors)
            markers = tuple(kernel_marker(part.kernel) for part in slots) + ((),) * (2 - len(slots))
            return assemble(kernel_marker(kernel), markers, own, targets, geom, sing, far, opts)

        def own_assembly(part):
            assembler, kind = OWN_ASSEMBLIES[part.kernel]
            pts, nrm, w, phi = self.far_rule
            return assembler(kind, np.asarray(part.params, dtype=float), targets, pts, nrm, w, phi, self.dofs, self.ndof)

        # one pass takes the free kernel and the first two image parts of the quadrature; it has
        # one params array, which the free kernel reads too: parts with params of their own
        # share it only with equal params and an operator that takes none
        shared = [part for part in parts if part.kernel not in OWN_ASSEMBLIES][:2]
        own = {tuple(part.params) for part in shared if len(part.params)}
        if len(own) > 1 or (own and operator in PARAMETRISED):
            shared, own = [part for part in shared if not len(part.params)], set()
        A, evaluations = run(kid, shared, np.asarray(own.pop(), dtype=float) if own else params)
        evaluations = int(evaluations.sum())
        for part in parts:
            if any(part is other for other in shared):
                continue
            if part.kernel in OWN_ASSEMBLIES:
                B, more = own_assembly(part)
            else:
                B, more = run(NO_KERNEL, [part], np.asarray(part.params, dtype=float) if len(part.params) else params)
            A += B
            evaluations += int(more.sum())
        return (A, evaluations) if count else A
