"""Stokes flow kernels: the free-space Stokeslet and the Blake (1971) wall image system.

Conventions (``docs/theory.md`` section 2): ``x`` is the field point, ``y`` the pole
(the point force), ``r = x - y``.  A force ``f`` at ``y`` gives the velocity
``u_i = G_ij f_j / (8 pi mu)``, the pressure ``p = P_j f_j / (8 pi)`` and the stress
``sigma_ik = T_ijk f_j / (8 pi)``.  The wall is the plane ``z = 0``; the image of the
pole is ``y* = (y1, y2, -y3)`` and ``R = x - y*``.

Every kernel writes into a caller-owned array so that the hot loops allocate nothing.
The free-space kernels are singular at ``x = y``; the image kernels are smooth on a
surface above the wall and only nearly singular where the surface approaches its own
image, so quadrature treats the two parts separately.
"""

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")


@nb.njit(**_JIT)
def separation(x0, x1, x2, y0, y1, y2, eps):
    """``r = x - y`` and ``1 / sqrt(r^2 + eps)`` (eps: see the pair forms below)."""
    r0 = x0 - y0
    r1 = x1 - y1
    r2 = x2 - y2
    return r0, r1, r2, 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + eps)


@nb.njit(**_JIT)
def stokeslet9(x0, x1, x2, y0, y1, y2, eps):
    """Free-space Stokeslet ``G_ij = delta_ij / r + r_i r_j / r^3`` as a row-major 9-tuple.
    ``eps`` is added to r^2: 0 for a real pair, 1 for a masked vector lane (finite, unused)."""
    r0, r1, r2, inv = separation(x0, x1, x2, y0, y1, y2, eps)
    inv3 = inv * inv * inv
    g01 = r0 * r1 * inv3
    g02 = r0 * r2 * inv3
    g12 = r1 * r2 * inv3
    return (inv + r0 * r0 * inv3, g01, g02, g01, inv + r1 * r1 * inv3, g12, g02, g12, inv + r2 * r2 * inv3)


@nb.njit(**_JIT)
def store9(k, out):
    """A row-major 9-tuple into ``out`` (3, 3)."""
    out[0, 0], out[0, 1], out[0, 2] = k[0], k[1], k[2]
    out[1, 0], out[1, 1], out[1, 2] = k[3], k[4], k[5]
    out[2, 0], out[2, 1], out[2, 2] = k[6], k[7], k[8]


@nb.njit(**_JIT)
def stokeslet(x, y, out):
    """Free-space Stokeslet ``G_ij = delta_ij / r + r_i r_j / r^3`` into ``out`` (3, 3)."""
    store9(stokeslet9(x[0], x[1], x[2], y[0], y[1], y[2], 0.0), out)


@nb.njit(**_JIT)
def stokeslet_pressure(x, y, out):
    """Pressure vector ``P_j = 2 r_j / r^3`` of the Stokeslet into ``out`` (3,)."""
    k = single_layer_pressure_pair(x[0], x[1], x[2], y[0], y[1], y[2], 0.0, 0.0, 0.0, out, 0.0)
    out[0], out[1], out[2] = k[0], k[1], k[2]


@nb.njit(**_JIT)
def stokeslet_stress(x, y, out):
    """Stress tensor ``T_ijk = -6 r_i r_j r_k / r^5`` into ``out`` (3, 3, 3)."""
    r = np.empty(3)
    r[0] = x[0] - y[0]
    r[1] = x[1] - y[1]
    r[2] = x[2] - y[2]
    rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    c = -6.0 / (rr * rr * np.sqrt(rr))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                out[i, j, k] = c * r[i] * r[j] * r[k]


@nb.njit(**_JIT)
def _blake_entry(Ri, Rj, diag, i3, j3, inv, inv3, inv5, x3, h2):
    """Entry (i, j) of the image tensor; ``diag``, ``i3``, ``j3`` are the constants
    delta_ij, delta_i3, delta_j3 (0 or 1), folded away where the call is inlined."""
    rr = Ri * Rj
    g = -rr * inv3 - diag * inv
    w = -x3 * (3.0 * rr * inv5 - diag * inv3) - i3 * Rj * inv3  # -x3 phi_ij + delta_i3 phi_j
    w = (1.0 - 2.0 * j3) * w - j3 * Ri * inv3  # - delta_j3 phi_i, then s_j
    return g - h2 * w


@nb.njit(**_JIT)
def blake_image9(x0, x1, x2, y0, y1, y2, eps):
    """Image part of Blake's tensor, ``G^W - G``, as a row-major 9-tuple.

    With ``phi = 1/R`` and ``s = (1, 1, -1)`` (the matrix ``M``), the formula of
    ``docs/theory.md`` reduces to
    ``-G_ij(R) - 2 h s_j (-x3 phi_ij + delta_i3 phi_j - delta_j3 phi_i)``, ``h = y3``.
    Scalars only: this is the innermost call of every wall assembly.
    """
    R0 = x0 - y0
    R1 = x1 - y1
    R2 = x2 + y2
    inv = 1.0 / np.sqrt(R0 * R0 + R1 * R1 + R2 * R2 + eps)
    inv3 = inv * inv * inv
    inv5 = inv3 * inv * inv
    h2 = 2.0 * y2
    c = (inv, inv3, inv5, x2, h2)
    return (
        _blake_entry(R0, R0, 1.0, 0.0, 0.0, *c), _blake_entry(R0, R1, 0.0, 0.0, 0.0, *c),
        _blake_entry(R0, R2, 0.0, 0.0, 1.0, *c), _blake_entry(R1, R0, 0.0, 0.0, 0.0, *c),
        _blake_entry(R1, R1, 1.0, 0.0, 0.0, *c), _blake_entry(R1, R2, 0.0, 0.0, 1.0, *c),
        _blake_entry(R2, R0, 0.0, 1.0, 0.0, *c), _blake_entry(R2, R1, 0.0, 1.0, 0.0, *c),
        _blake_entry(R2, R2, 1.0, 1.0, 1.0, *c),
    )


@nb.njit(**_JIT)
def blake_image(x, y, out):
    """Image part of Blake's tensor, ``G^W - G``, into ``out`` (3, 3)."""
    store9(blake_image9(x[0], x[1], x[2], y[0], y[1], y[2], 0.0), out)


@nb.njit(**_JIT)
def blake_image_pressure(x, y, out):
    """Pressure vector of the image system, ``-2 R_j / R^3 + 4 h s_j phi_j3``, into ``out`` (3,)."""
    k = single_layer_pressure_image_pair(x[0], x[1], x[2], y[0], y[1], y[2], 0.0, 0.0, 0.0, out, 0.0)
    out[0], out[1], out[2] = k[0], k[1], k[2]


@nb.njit(**_JIT)
def image_stress9(x0, x1, x2, y0, y1, y2, n0, n1, n2, eps):
    """``sum_k T_ijk(x; y) n_k`` of the image system (field point x, source y) as a 9-tuple.

    ``T_ijk = -delta_ik P_j + d_k G_ij + d_i G_kj`` of the image tensor (the derivative of
    :func:`blake_image9` in x, x3 explicit in it) contracted with n reduces, with
    ``R = x - y*``, ``h = y3``, ``s = (1, 1, -1)``, to
    ``6 R_i R_j (R.n) / R^5 + 4 h s_j [x3 phi_ijk n_k + 3 (delta_j3 R_i (R.n) - n_i R_j R_3) / R^5]``,
    ``phi_ijk n_k = -15 R_i R_j (R.n) / R^7 + 3 (delta_ij R.n + n_j R_i + n_i R_j) / R^5``
    (the pressure's and the gradients' 1/R^3 terms cancel).  Scalars only, so the far
    field vectorises; tests check it against the stress identity and finite differences."""
    R0 = x0 - y0
    R1 = x1 - y1
    R2 = x2 + y2
    inv = 1.0 / np.sqrt(R0 * R0 + R1 * R1 + R2 * R2 + eps)
    inv2 = inv * inv
    inv5 = inv2 * inv2 * inv
    Rn = R0 * n0 + R1 * n1 + R2 * n2
    a = 6.0 * Rn * inv5  # free-space-like part
    b = -15.0 * x2 * Rn * inv5 * inv2  # x3 phi_ijk n_k: the R_i R_j part
    c = 3.0 * x2 * inv5  # and the part with one R
    d = 3.0 * inv5
    h4 = 4.0 * y2
    # entry (i, j): a R_i R_j + h4 s_j [b R_i R_j + c (delta_ij Rn + n_j R_i + n_i R_j) + d (delta_j3 R_i Rn - n_i R_j R_3)]
    e00 = a * R0 * R0 + h4 * (b * R0 * R0 + c * (Rn + 2.0 * n0 * R0) - d * n0 * R0 * R2)
    e01 = a * R0 * R1 + h4 * (b * R0 * R1 + c * (n1 * R0 + n0 * R1) - d * n0 * R1 * R2)
    e02 = a * R0 * R2 - h4 * (b * R0 * R2 + c * (n2 * R0 + n0 * R2) + d * (R0 * Rn - n0 * R2 * R2))
    e10 = a * R1 * R0 + h4 * (b * R1 * R0 + c * (n0 * R1 + n1 * R0) - d * n1 * R0 * R2)
    e11 = a * R1 * R1 + h4 * (b * R1 * R1 + c * (Rn + 2.0 * n1 * R1) - d * n1 * R1 * R2)
    e12 = a * R1 * R2 - h4 * (b * R1 * R2 + c * (n2 * R1 + n1 * R2) + d * (R1 * Rn - n1 * R2 * R2))
    e20 = a * R2 * R0 + h4 * (b * R2 * R0 + c * (n0 * R2 + n2 * R0) - d * n2 * R0 * R2)
    e21 = a * R2 * R1 + h4 * (b * R2 * R1 + c * (n1 * R2 + n2 * R1) - d * n2 * R1 * R2)
    e22 = a * R2 * R2 - h4 * (b * R2 * R2 + c * (Rn + 2.0 * n2 * R2) + d * (R2 * Rn - n2 * R2 * R2))
    return (e00, e01, e02, e10, e11, e12, e20, e21, e22)


@nb.njit(**_JIT)
def blake_image_stress(x, y, out):
    """Stress of the image system, ``T_ijk = -delta_ik P_j + d_k G_ij + d_i G_kj``, into
    ``out`` (3, 3, 3): the velocity gradient is the derivative of :func:`blake_image` in the
    field point x."""
    for k in range(3):
        e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
        t = image_stress9(x[0], x[1], x[2], y[0], y[1], y[2], e[0], e[1], e[2], 0.0)
        for m in range(9):
            out[m // 3, m % 3, k] = t[m]


# ------------------------------------------------------------ the integrated kernels
# ``K_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps)``: x the target, y the
# integration point, n the normal at y; the kernel as a row-major 9-tuple of scalars, the
# form bemsweep.operators.assemble integrates (inlined into a loop over targets it
# vectorises).  ``params`` holds material constants (unused by the Stokes kernels);
# ``eps`` is added to the squared distance: 0 for a real pair, 1 for a masked lane (a
# finite value, multiplied by 0).  The free-space kernels are singular at y = x; the
# image ones are nearly singular at y = x* only.


@nb.njit(**_JIT)
def single_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """G_ij(x, y): velocity at the target of a point force at the integration point."""
    return stokeslet9(x0, x1, x2, y0, y1, y2, eps)


@nb.njit(**_JIT)
def single_layer_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """Blake's image system of that point force (the wall z = 0)."""
    return blake_image9(x0, x1, x2, y0, y1, y2, eps)


@nb.njit(**_JIT)
def single_layer_pressure_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """Row 0: the pressure vector P_j(x, y) = 2 r_j / r^3 of a point force at y."""
    r0, r1, r2, inv = separation(x0, x1, x2, y0, y1, y2, eps)
    c = 2.0 * inv * inv * inv
    return (c * r0, c * r1, c * r2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@nb.njit(**_JIT)
def single_layer_pressure_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """Row 0: the image system's pressure, 2 phi_j + 4 h s_j phi_j3 (phi = 1/R)."""
    R0 = x0 - y0
    R1 = x1 - y1
    R2 = x2 + y2
    inv = 1.0 / np.sqrt(R0 * R0 + R1 * R1 + R2 * R2 + eps)
    inv3 = inv * inv * inv
    c = 12.0 * y2 * R2 * inv3 * inv * inv  # 4 h * 3 R_j R_3 / R^5, over R_j
    return (R0 * (c - 2.0 * inv3), R1 * (c - 2.0 * inv3), -(R2 * c - 4.0 * y2 * inv3) - 2.0 * R2 * inv3,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@nb.njit(**_JIT)
def stokeslet_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """T_ijk(y, x) n_k(y) = -6 r_i r_j (r . n) / r^5, r = y - x."""
    r0, r1, r2, inv = separation(y0, y1, y2, x0, x1, x2, eps)
    c = -6.0 * (r0 * n0 + r1 * n1 + r2 * n2) * inv**5
    t01 = c * r0 * r1
    t02 = c * r0 * r2
    t12 = c * r1 * r2
    return (c * r0 * r0, t01, t02, t01, c * r1 * r1, t12, t02, t12, c * r2 * r2)


@nb.njit(**_JIT)
def stokeslet_traction_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    return image_stress9(y0, y1, y2, x0, x1, x2, n0, n1, n2, eps)


@nb.njit(**_JIT)
def double_layer_image_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """The transpose of :func:`stokeslet_traction_image_pair`: the double layer sums over the
    stress component, so its block is (point force, stress component); the free-space
    part is symmetric and needs no such twin."""
    k = image_stress9(y0, y1, y2, x0, x1, x2, n0, n1, n2, eps)
    return (k[0], k[3], k[6], k[1], k[4], k[7], k[2], k[5], k[8])


@nb.njit(parallel=True, **_JIT)
def stokeslet_sum(targets, sources, forces, wall):
    """Velocity ``sum_j G(x_i, y_j) f_j / (8 pi)`` at every target (unit viscosity).

    Parallel over targets; with ``wall`` the Blake images are added, without it they are
    never evaluated.  A source that coincides with a target is skipped (self term).
    """
    nt = targets.shape[0]
    ns = sources.shape[0]
    out = np.zeros((nt, 3))
    c = 1.0 / (8.0 * np.pi)
    for i in nb.prange(nt):
        x0 = targets[i, 0]
        x1 = targets[i, 1]
        x2 = targets[i, 2]
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(ns):
            r0 = x0 - sources[j, 0]
            r1 = x1 - sources[j, 1]
            r2 = x2 - sources[j, 2]
            rr = r0 * r0 + r1 * r1 + r2 * r2
            if rr == 0.0:
                continue
            inv = 1.0 / np.sqrt(rr)
            f0 = forces[j, 0]
            f1 = forces[j, 1]
            f2 = forces[j, 2]
            rf = (r0 * f0 + r1 * f1 + r2 * f2) * inv * inv * inv
            u0 += f0 * inv + r0 * rf
            u1 += f1 * inv + r1 * rf
            u2 += f2 * inv + r2 * rf
        if wall:
            G = np.empty((3, 3))
            for j in range(ns):
                blake_image(targets[i], sources[j], G)
                f0 = forces[j, 0]
                f1 = forces[j, 1]
                f2 = forces[j, 2]
                u0 += G[0, 0] * f0 + G[0, 1] * f1 + G[0, 2] * f2
                u1 += G[1, 0] * f0 + G[1, 1] * f1 + G[1, 2] * f2
                u2 += G[2, 0] * f0 + G[2, 1] * f1 + G[2, 2] * f2
        out[i, 0] = c * u0
        out[i, 1] = c * u1
        out[i, 2] = c * u2
    return out
