"""Quadrature on (curved) triangles, shared by the fluid and the elastic operators.

Reference triangle: ``(xi, eta)`` with ``xi, eta >= 0, xi + eta <= 1`` (area 1/2).
Six-node elements store their nodes as ``[v0, v1, v2, m01, m12, m20]``; a flat element
is the special case whose mid-edge nodes are the chord midpoints.

Three rules, picked per (target, element) pair by :func:`bemsweep.operators.assemble`:
- far: a fixed symmetric rule, precomputed per element;
- near: adaptive midpoint subdivision until every leaf is ``near_ratio`` of its own size
  away from the pole (the target, or its wall image);
- singular: polar coordinates about the target, which cancel the ``1/r``.
"""

from dataclasses import dataclass
from functools import lru_cache

import numba as nb
import numpy as np

from bemsweep.errors import InputError

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")


def radon_rule():
    """Radon's 7-point rule, exact to degree 5; weights sum to 1/2."""
    s = np.sqrt(15.0)
    a1, b1 = (6 - s) / 21, (9 + 2 * s) / 21
    a2, b2 = (6 + s) / 21, (9 - 2 * s) / 21
    w1, w2 = (155 - s) / 1200, (155 + s) / 1200
    bary = [(1 / 3, 1 / 3, 9 / 40)]
    for a, b, w in ((a1, b1, w1), (a2, b2, w2)):
        bary += [(a, a, w), (a, b, w), (b, a, w)]
    pts = np.array([(p, q) for p, q, _ in bary])
    return pts, 0.5 * np.array([w for *_, w in bary])


def collapsed_gauss_rule(n):
    """Conical product of Gauss rules, ``n*n`` points, exact to degree ``2n - 2``."""
    t, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * (t + 1.0)
    w = 0.5 * w
    u, v = np.meshgrid(t, t, indexing="ij")
    wu, wv = np.meshgrid(w, w, indexing="ij")
    pts = np.column_stack([u.ravel(), (v * (1.0 - u)).ravel()])
    return pts, (wu * wv * (1.0 - u)).ravel()


@lru_cache(maxsize=None)
def triangle_rule(degree):
    """A rule exact for polynomials up to ``degree`` on the reference triangle (cached:
    the arrays are read-only)."""
    if degree < 1:
        raise ValueError("quadrature degree must be >= 1")
    pts, w = radon_rule() if degree <= 5 else collapsed_gauss_rule((degree + 3) // 2)
    pts.setflags(write=False)
    w.setflags(write=False)
    return pts, w


def singular_rule(apex, n):
    """Polar rule for integrands ``~ 1/|x - apex|`` (``n*n`` points per sub-triangle).

    The triangle is cut into the sub-triangles (apex, v_i, v_i+1); on each, polar
    coordinates about the apex with ``r = u * rho(theta)`` make ``r dr dtheta`` cancel
    the singularity, and ``rho(theta) = d / cos(theta - theta_n)`` is smooth over the
    angular range, so Gauss rules in ``u`` and ``theta`` converge fast even for an
    interior apex.  ``apex`` may be a corner, an edge point or an interior point.
    """
    t, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * (t + 1.0)
    w = 0.5 * w
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    apex = np.asarray(apex, dtype=float)
    pts, wts = [], []
    for k in range(3):
        a, b = corners[k] - apex, corners[(k + 1) % 3] - apex
        cross = a[0] * b[1] - a[1] * b[0]
        if abs(cross) < 1e-14:
            continue  # apex on this edge: the sub-triangle is empty
        ta = np.arctan2(a[1], a[0])
        dtheta = np.arctan2(cross, a @ b)  # signed angle from a to b
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)
        d = a @ normal
        if d < 0:
            normal, d = -normal, -d
        tn = np.arctan2(normal[1], normal[0])
        theta = ta + dtheta * t
        rho = d / np.cos(theta - tn)
        uu, th = np.meshgrid(t, np.arange(n), indexing="ij")
        r = uu * rho[th]
        ang = theta[th]
        pts.append((apex + np.stack([r * np.cos(ang), r * np.sin(ang)], -1)).reshape(-1, 2))
        wts.append((np.outer(w, w) * uu * rho[th] ** 2 * abs(dtheta)).ravel())
    return np.vstack(pts), np.concatenate(wts)


@dataclass(frozen=True)
class QuadratureOptions:
    """Accuracy knobs of the boundary integrals (all dimensionless)."""

    far_degree: int = 5  # polynomial degree of the far-field rule
    near_ratio: float = 2.0  # subdivide while distance < near_ratio * size (1.5 is as accurate: bemsweep accuracy)
    singular_order: int = 8  # Gauss points per direction in the polar singular rule
    max_depth: int = 8  # subdivision levels at most (4**8 leaves)

    def __post_init__(self):
        checks = {
            "far_degree": (self.far_degree >= 1, ">= 1"),
            "near_ratio": (self.near_ratio >= 1.0, ">= 1"),
            "singular_order": (self.singular_order >= 2, ">= 2"),
            "max_depth": (0 <= self.max_depth <= 16, "in [0, 16]"),
        }
        for key, (ok, allowed) in checks.items():
            if not ok:
                raise InputError(f"quadrature.{key} = {getattr(self, key)!r}: must be {allowed}")


# ---------------------------------------------------------------- numba core


@nb.njit(**_JIT)
def quadratic_shape(xi, eta, N):
    """The six quadratic shape functions, node order [v0, v1, v2, m01, m12, m20]."""
    L0 = 1.0 - xi - eta
    N[0] = L0 * (2.0 * L0 - 1.0)
    N[1] = xi * (2.0 * xi - 1.0)
    N[2] = eta * (2.0 * eta - 1.0)
    N[3] = 4.0 * L0 * xi
    N[4] = 4.0 * xi * eta
    N[5] = 4.0 * eta * L0


@nb.njit(**_JIT)
def six_node_shape(xi, eta, N, dNxi, dNeta):
    """Quadratic shape functions of the six-node triangle and their derivatives."""
    L0 = 1.0 - xi - eta
    quadratic_shape(xi, eta, N)
    dNxi[0] = 1.0 - 4.0 * L0
    dNxi[1] = 4.0 * xi - 1.0
    dNxi[2] = 0.0
    dNxi[3] = 4.0 * (L0 - xi)
    dNxi[4] = 4.0 * eta
    dNxi[5] = -4.0 * eta
    dNeta[0] = 1.0 - 4.0 * L0
    dNeta[1] = 0.0
    dNeta[2] = 4.0 * eta - 1.0
    dNeta[3] = -4.0 * xi
    dNeta[4] = 4.0 * xi
    dNeta[5] = 4.0 * (L0 - eta)


@nb.njit(**_JIT)
def map_point(X, xi, eta, x, n, scratch):
    """Point ``x`` and unit normal ``n`` at ``(xi, eta)`` of the element with nodes ``X``
    (6, 3); returns the area Jacobian.  ``scratch`` is a (5, 6) work array."""
    N = scratch[0]
    dxi = scratch[1]
    deta = scratch[2]
    t0 = scratch[3]
    t1 = scratch[4]
    six_node_shape(xi, eta, N, dxi, deta)
    for d in range(3):
        xd = 0.0
        a = 0.0
        b = 0.0
        for k in range(6):
            xd += N[k] * X[k, d]
            a += dxi[k] * X[k, d]
            b += deta[k] * X[k, d]
        x[d] = xd
        t0[d] = a
        t1[d] = b
    n[0] = t0[1] * t1[2] - t0[2] * t1[1]
    n[1] = t0[2] * t1[0] - t0[0] * t1[2]
    n[2] = t0[0] * t1[1] - t0[1] * t1[0]
    J = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    n[0] /= J
    n[1] /= J
    n[2] /= J
    return J


#: the six-node shape functions as coefficients of the monomials (1, u, v, u^2, uv, v^2)
SHAPE_MONOMIALS = np.array([
    [1.0, -3.0, -3.0, 2.0, 4.0, 2.0],  # L0 (2 L0 - 1), L0 = 1 - u - v
    [0.0, -1.0, 0.0, 2.0, 0.0, 0.0],  # u (2u - 1)
    [0.0, 0.0, -1.0, 0.0, 0.0, 2.0],  # v (2v - 1)
    [0.0, 4.0, 0.0, -4.0, -4.0, 0.0],  # 4 L0 u
    [0.0, 0.0, 0.0, 0.0, 4.0, 0.0],  # 4 u v
    [0.0, 0.0, 4.0, 0.0, -4.0, -4.0],  # 4 v L0
])


def map_coefficients(element_nodes):
    """The six-node map of every element as a quadratic polynomial, (Ne, 3, 6):
    ``x_d(u, v) = G[e, d] . (1, u, v, u^2, uv, v^2)``.  Cheaper to evaluate than the
    shape functions, and loop-invariant per element."""
    return np.ascontiguousarray(np.einsum("ekd,km->edm", element_nodes, SHAPE_MONOMIALS))


@lru_cache(maxsize=None)
def basis_coefficients(order):
    """The density functions of an order as monomial coefficients in groups of three,
    (groups, 3, 6), zero-padded: the unit of :func:`bemsweep.operators.assemble`."""
    rows = {0: [[1.0, 0, 0, 0, 0, 0]], 1: [[1.0, -1, -1, 0, 0, 0], [0, 1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0]],
            2: SHAPE_MONOMIALS}[order]
    rows = np.asarray(rows, dtype=float)
    out = np.zeros((-(-len(rows) // 3), 3, 6))
    out.reshape(-1, 6)[: len(rows)] = rows
    out.setflags(write=False)
    return out


@nb.njit(**_JIT)
def surface_point(G, e, u, v):
    """Point and (unnormalised) normal ``x_u x x_v`` at (u, v) of element e of
    :func:`map_coefficients`; the normal's length is the area Jacobian."""
    y0 = G[e, 0, 0] + u * (G[e, 0, 1] + G[e, 0, 3] * u + G[e, 0, 4] * v) + v * (G[e, 0, 2] + G[e, 0, 5] * v)
    y1 = G[e, 1, 0] + u * (G[e, 1, 1] + G[e, 1, 3] * u + G[e, 1, 4] * v) + v * (G[e, 1, 2] + G[e, 1, 5] * v)
    y2 = G[e, 2, 0] + u * (G[e, 2, 1] + G[e, 2, 3] * u + G[e, 2, 4] * v) + v * (G[e, 2, 2] + G[e, 2, 5] * v)
    du0 = G[e, 0, 1] + 2.0 * G[e, 0, 3] * u + G[e, 0, 4] * v
    du1 = G[e, 1, 1] + 2.0 * G[e, 1, 3] * u + G[e, 1, 4] * v
    du2 = G[e, 2, 1] + 2.0 * G[e, 2, 3] * u + G[e, 2, 4] * v
    dv0 = G[e, 0, 2] + G[e, 0, 4] * u + 2.0 * G[e, 0, 5] * v
    dv1 = G[e, 1, 2] + G[e, 1, 4] * u + 2.0 * G[e, 1, 5] * v
    dv2 = G[e, 2, 2] + G[e, 2, 4] * u + 2.0 * G[e, 2, 5] * v
    return y0, y1, y2, du1 * dv2 - du2 * dv1, du2 * dv0 - du0 * dv2, du0 * dv1 - du1 * dv0


@nb.njit(**_JIT)
def density_basis(order, xi, eta, phi):
    """Density shape functions: order 0 is one constant, order 1 the three hat functions,
    order 2 the six quadratic ones (node order of the six-node element)."""
    if order == 0:
        phi[0] = 1.0
    elif order == 1:
        phi[0] = 1.0 - xi - eta
        phi[1] = xi
        phi[2] = eta
    else:
        quadratic_shape(xi, eta, phi)


@nb.njit(parallel=True, **_JIT)
def map_rule(element_nodes, rule_pts, rule_w):
    """Points, normals and weights (w * J) of one reference rule on every element."""
    ne = element_nodes.shape[0]
    q = rule_pts.shape[0]
    pts = np.empty((ne, q, 3))
    nrm = np.empty((ne, q, 3))
    wts = np.empty((ne, q))
    for e in nb.prange(ne):
        scratch = np.empty((5, 6))
        for k in range(q):
            J = map_point(element_nodes[e], rule_pts[k, 0], rule_pts[k, 1], pts[e, k], nrm[e, k], scratch)
            wts[e, k] = rule_w[k] * J
    return pts, nrm, wts
