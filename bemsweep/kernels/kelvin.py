"""Kelvin's solution of linear elastostatics (``physics.md`` section 2), unit shear modulus.

``x`` is the load point (the collocation target), ``y`` the integration point with the
outward normal ``n``, ``r = y - x``.  Boundary integral equation of the body:
``c_ij u_j(x) + PV int T_ij u_j dS = int U_ij t_j dS`` with
``U_ij = [(3 - 4 nu) delta_ij + rh_i rh_j] / (16 pi G (1 - nu) r)``.  The kernels take the
uniform signature of :mod:`bemsweep.kernels.stokes`, ``params = (poisson_ratio,)``; U is
assembled from :func:`coulomb` and the Stokeslet so that its incompressible part can be
corrected exactly (``bemsweep.elastic``).
"""

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")


@nb.njit(**_JIT)
def coulomb(x, y, n, params, out, work):
    """delta_ij / r.  With the Stokeslet it spells Kelvin's displacement kernel,
    16 pi G (1 - nu) U = 2 (1 - 2 nu) delta / r + G_stokes (see bemsweep.elastic)."""
    r0 = y[0] - x[0]
    r1 = y[1] - x[1]
    r2 = y[2] - x[2]
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    for i in range(3):
        for j in range(3):
            out[i, j] = inv if i == j else 0.0


@nb.njit(**_JIT)
def kelvin_traction(x, y, n, params, out, work):
    """T_ij = -[dr/dn ((1 - 2 nu) delta_ij + 3 rh_i rh_j) - (1 - 2 nu)(rh_i n_j - rh_j n_i)]
    / (8 pi (1 - nu) r^2)."""
    nu = params[0]
    r0 = y[0] - x[0]
    r1 = y[1] - x[1]
    r2 = y[2] - x[2]
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    rh = (r0 * inv, r1 * inv, r2 * inv)
    drdn = rh[0] * n[0] + rh[1] * n[1] + rh[2] * n[2]
    m = 1.0 - 2.0 * nu
    c = -inv * inv / (8.0 * np.pi * (1.0 - nu))
    for i in range(3):
        for j in range(3):
            v = drdn * 3.0 * rh[i] * rh[j] - m * (rh[i] * n[j] - rh[j] * n[i])
            if i == j:
                v += drdn * m
            out[i, j] = c * v
