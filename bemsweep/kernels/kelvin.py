"""Kelvin's solution of linear elastostatics (``docs/theory.md`` section 2), unit shear modulus.

``x`` is the load point (the collocation target), ``y`` the integration point with the
outward normal ``n``, ``r = y - x``.  Boundary integral equation of the body:
``c_ij u_j(x) + PV int T_ij u_j dS = int U_ij t_j dS`` with
``U_ij = [(3 - 4 nu) delta_ij + rh_i rh_j] / (16 pi G (1 - nu) r)``.  The kernels take the
pair form of :mod:`bemsweep.kernels.stokes`, ``params = (poisson_ratio,)``; U is
assembled from :func:`coulomb_pair` (delta_ij / r) and the Stokeslet, 16 pi G (1 - nu) U =
2 (1 - 2 nu) delta / r + G_stokes, so that its incompressible part can be corrected
exactly (``bemsweep.elastic``).
"""

import numba as nb
import numpy as np

from bemsweep.kernels.stokes import separation

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")


@nb.njit(**_JIT)
def coulomb_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """delta_ij / r as a 9-tuple (the pair form of bemsweep.kernels.stokes)."""
    inv = separation(y0, y1, y2, x0, x1, x2, eps)[3]
    return (inv, 0.0, 0.0, 0.0, inv, 0.0, 0.0, 0.0, inv)


@nb.njit(**_JIT)
def _kelvin_entry(ri, rj, ni, nj, diag, drdn, m):
    return drdn * (3.0 * ri * rj + diag * m) - m * (ri * nj - rj * ni)


@nb.njit(**_JIT)
def kelvin_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    """T_ij = -[dr/dn ((1 - 2 nu) delta_ij + 3 rh_i rh_j) - (1 - 2 nu)(rh_i n_j - rh_j n_i)]
    / (8 pi (1 - nu) r^2)."""
    nu = params[0]
    r0, r1, r2, inv = separation(y0, y1, y2, x0, x1, x2, eps)
    h0 = r0 * inv
    h1 = r1 * inv
    h2 = r2 * inv
    d = h0 * n0 + h1 * n1 + h2 * n2
    m = 1.0 - 2.0 * nu
    c = -inv * inv / (8.0 * np.pi * (1.0 - nu))
    return (
        c * _kelvin_entry(h0, h0, n0, n0, 1.0, d, m), c * _kelvin_entry(h0, h1, n0, n1, 0.0, d, m),
        c * _kelvin_entry(h0, h2, n0, n2, 0.0, d, m), c * _kelvin_entry(h1, h0, n1, n0, 0.0, d, m),
        c * _kelvin_entry(h1, h1, n1, n1, 1.0, d, m), c * _kelvin_entry(h1, h2, n1, n2, 0.0, d, m),
        c * _kelvin_entry(h2, h0, n2, n0, 0.0, d, m), c * _kelvin_entry(h2, h1, n2, n1, 0.0, d, m),
        c * _kelvin_entry(h2, h2, n2, n2, 1.0, d, m),
    )
