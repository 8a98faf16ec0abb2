"""Stokes flow kernels: the free-space Stokeslet and the Blake (1971) wall image system.

Conventions (``shared/physics.md`` section 2): ``x`` is the field point, ``y`` the pole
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
def stokeslet(x, y, out):
    """Free-space Stokeslet ``G_ij = delta_ij / r + r_i r_j / r^3`` into ``out`` (3, 3)."""
    r0 = x[0] - y[0]
    r1 = x[1] - y[1]
    r2 = x[2] - y[2]
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    inv3 = inv * inv * inv
    out[0, 0] = inv + r0 * r0 * inv3
    out[1, 1] = inv + r1 * r1 * inv3
    out[2, 2] = inv + r2 * r2 * inv3
    out[0, 1] = out[1, 0] = r0 * r1 * inv3
    out[0, 2] = out[2, 0] = r0 * r2 * inv3
    out[1, 2] = out[2, 1] = r1 * r2 * inv3


@nb.njit(**_JIT)
def stokeslet_pressure(x, y, out):
    """Pressure vector ``P_j = 2 r_j / r^3`` of the Stokeslet into ``out`` (3,)."""
    r0 = x[0] - y[0]
    r1 = x[1] - y[1]
    r2 = x[2] - y[2]
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    c = 2.0 * inv * inv * inv
    out[0] = c * r0
    out[1] = c * r1
    out[2] = c * r2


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
def _image_derivatives(x, y, R, phi1, phi2):
    """``R = x - y*`` and the first two derivatives of ``1/R``; returns ``1/R``."""
    R[0] = x[0] - y[0]
    R[1] = x[1] - y[1]
    R[2] = x[2] + y[2]
    inv = 1.0 / np.sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2])
    inv3 = inv * inv * inv
    inv5 = inv3 * inv * inv
    for i in range(3):
        phi1[i] = -R[i] * inv3
        for j in range(3):
            phi2[i, j] = 3.0 * R[i] * R[j] * inv5
        phi2[i, i] -= inv3
    return inv


@nb.njit(**_JIT)
def blake_image(x, y, out):
    """Image part of Blake's tensor, ``G^W - G``, into ``out`` (3, 3).

    With ``phi = 1/R`` and ``s = (1, 1, -1)`` (the matrix ``M``), the formula of
    ``physics.md`` reduces to
    ``-G_ij(R) - 2 h s_j (-x3 phi_ij + delta_i3 phi_j - delta_j3 phi_i)``, ``h = y3``.
    Written with scalars only: this is the innermost call of every wall assembly.
    """
    R = (x[0] - y[0], x[1] - y[1], x[2] + y[2])
    inv = 1.0 / np.sqrt(R[0] * R[0] + R[1] * R[1] + R[2] * R[2])
    inv3 = inv * inv * inv
    inv5 = inv3 * inv * inv
    h2 = 2.0 * y[2]
    x3 = x[2]
    for i in range(3):
        Ri = R[i]
        for j in range(3):
            Rj = R[j]
            rr = Ri * Rj
            g = -rr * inv3
            phi_ij = 3.0 * rr * inv5
            if i == j:
                g -= inv
                phi_ij -= inv3
            w = -x3 * phi_ij
            if i == 2:
                w -= Rj * inv3  # + phi_j
            if j == 2:
                w = -(w + Ri * inv3)  # - phi_i, then s_3 = -1
            out[i, j] = g - h2 * w


@nb.njit(**_JIT)
def blake_image_pressure(x, y, out):
    """Pressure vector of the image system, ``-2 R_j / R^3 + 4 h s_j phi_j3``."""
    R = np.empty(3)
    phi1 = np.empty(3)
    phi2 = np.empty((3, 3))
    _image_derivatives(x, y, R, phi1, phi2)
    h = y[2]
    for j in range(3):
        s = -1.0 if j == 2 else 1.0
        out[j] = 2.0 * phi1[j] + 4.0 * h * s * phi2[j, 2]


@nb.njit(**_JIT)
def blake_image_stress(x, y, out):
    """Stress of the image system, ``T_ijk = -delta_ik P_j + d_k G_ij + d_i G_kj``.

    The velocity gradient is the derivative of :func:`blake_image` in the field point;
    ``x3`` appears explicitly there, which gives the ``-delta_k3 phi_ij`` term.
    """
    R = np.empty(3)
    phi1 = np.empty(3)
    phi2 = np.empty((3, 3))
    _image_derivatives(x, y, R, phi1, phi2)
    rr = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    inv = 1.0 / np.sqrt(rr)
    inv5 = inv ** 5
    inv7 = inv5 * inv * inv
    h = y[2]
    x3 = x[2]
    phi3 = np.empty((3, 3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                v = -15.0 * R[i] * R[j] * R[k] * inv7
                if i == j:
                    v += 3.0 * R[k] * inv5
                if i == k:
                    v += 3.0 * R[j] * inv5
                if j == k:
                    v += 3.0 * R[i] * inv5
                phi3[i, j, k] = v
    grad = np.empty((3, 3, 3))  # grad[i, j, k] = d G_img_ij / d x_k
    for i in range(3):
        for j in range(3):
            s = -1.0 if j == 2 else 1.0
            for k in range(3):
                dg = -R[j] * phi2[i, k]  # d_k G_ij(R) = d_ij phi_k - d_jk phi_i - R_j phi_ik
                if i == j:
                    dg += phi1[k]
                if j == k:
                    dg -= phi1[i]
                w = -x3 * phi3[i, j, k]
                if k == 2:
                    w -= phi2[i, j]
                if i == 2:
                    w += phi2[j, k]
                if j == 2:
                    w -= phi2[i, k]
                grad[i, j, k] = -dg - 2.0 * h * s * w
    P = np.empty(3)
    for j in range(3):
        s = -1.0 if j == 2 else 1.0
        P[j] = 2.0 * phi1[j] + 4.0 * h * s * phi2[j, 2]
    for i in range(3):
        for j in range(3):
            for k in range(3):
                v = grad[i, j, k] + grad[k, j, i]
                if i == k:
                    v -= P[j]
                out[i, j, k] = v


# ------------------------------------------------------------ uniform signature
# K(x target, y integration point, n normal at y, params, out (3, 3), work (3, 3, 3)):
# the form that bemsweep.operators.assemble integrates; ``params`` holds material
# constants (unused by the Stokes kernels).  The free-space ones are singular at
# y = x; the image ones are nearly singular at y = x* only.


@nb.njit(**_JIT)
def single_layer(x, y, n, params, out, work):
    """G_ij(x, y): velocity at the target of a point force at the integration point."""
    stokeslet(x, y, out)


@nb.njit(**_JIT)
def single_layer_image(x, y, n, params, out, work):
    blake_image(x, y, out)


@nb.njit(**_JIT)
def single_layer_pressure(x, y, n, params, out, work):
    """Row 0: the pressure vector P_j(x, y) of a point force at y (rows 1, 2 zero)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    stokeslet_pressure(x, y, out[0])


@nb.njit(**_JIT)
def single_layer_pressure_image(x, y, n, params, out, work):
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    blake_image_pressure(x, y, out[0])


@nb.njit(**_JIT)
def _contract_normal(T, n, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = T[i, j, 0] * n[0] + T[i, j, 1] * n[1] + T[i, j, 2] * n[2]


@nb.njit(**_JIT)
def stress_flux(x, y, n, params, out, work):
    """T_ijk(y, x) n_k(y): stress on the surface of a point force at the target."""
    stokeslet_stress(y, x, work)
    _contract_normal(work, n, out)


@nb.njit(**_JIT)
def stress_flux_image(x, y, n, params, out, work):
    blake_image_stress(y, x, work)
    _contract_normal(work, n, out)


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
