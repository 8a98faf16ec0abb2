"""The two-wall channel's kernels beyond the lower wall's Blake image: Blake's image in
the upper wall z = H (the lower wall's, mirrored in z = H / 2), and the smooth remainder
interpolated from its table (``bemsweep.boundaries.slit_fourier``).

The upper image: pair forms as in :mod:`bemsweep.kernels.stokes`, ``params`` [H].  The
remainder: an assembler of its own (:func:`assemble_remainder`, in the assembly registry of
``bemsweep.operators``), which narrows the table to the target's height once per target;
:func:`remainder_pair` is one pair of it, the reference for tests.  ``params`` of the
remainder: a table (:func:`table_params`): [H, n_rho, n_z, d_rho, d_z, then the field
point (rho, 0, z)'s components for the force at (0, 0, z0), rho-, z-, z0-major, the
non-zero ones of the velocity, the stress or the pressure].  A pair is rotated about z onto
that axis and back.
"""

import numba as nb
import numpy as np

from bemsweep.kernels.stokes import (
    double_layer_image_pair,
    single_layer_image_pair,
    single_layer_pressure_image_pair,
    stokeslet_traction_image_pair,
)

_JIT = dict(cache=True, nogil=True, fastmath=True, error_model="numpy")
#: points of the Lagrange stencil in each of rho, z, z0 (order 6; tests/test_channel.py)
STENCIL = 6
HEADER = 5


# ------------------------------------------------------------ the upper wall's image
@nb.njit(**_JIT)
def _mirrored(k):
    """A 9-tuple's entries times s_i s_j, s = (1, 1, -1): a tensor seen in the mirror z -> -z."""
    return (k[0], k[1], -k[2], k[3], k[4], -k[5], -k[6], -k[7], k[8])


@nb.njit(**_JIT)
def upper_single_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    H = params[0]
    return _mirrored(single_layer_image_pair(x0, x1, H - x2, y0, y1, H - y2, n0, n1, -n2, params, eps))


@nb.njit(**_JIT)
def upper_stokeslet_traction_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    H = params[0]
    return _mirrored(stokeslet_traction_image_pair(x0, x1, H - x2, y0, y1, H - y2, n0, n1, -n2, params, eps))


@nb.njit(**_JIT)
def upper_double_layer_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    H = params[0]
    return _mirrored(double_layer_image_pair(x0, x1, H - x2, y0, y1, H - y2, n0, n1, -n2, params, eps))


@nb.njit(**_JIT)
def upper_pressure_pair(x0, x1, x2, y0, y1, y2, n0, n1, n2, params, eps):
    H = params[0]
    p = single_layer_pressure_image_pair(x0, x1, H - x2, y0, y1, H - y2, n0, n1, -n2, params, eps)
    return (p[0], p[1], -p[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


# ------------------------------------------------------------ the remainder's table
#: the components that do not vanish with the field point on +x (an even count of y
#: indices), row-major: the table keeps only these, contiguous per node
VELOCITY_COMPS = (0, 2, 4, 6, 8)  # xx, xz, yy, zx, zz
PRESSURE_COMPS = (0, 2)  # P_x, P_z
STRESS_COMPS = tuple(i * 9 + j * 3 + k for i in range(3) for j in range(3) for k in range(3)
                     if ((i == 1) + (j == 1) + (k == 1)) % 2 == 0)  # 14 of T_ijk


def table_params(H, d_rho, values, comps):
    """The params array of a remainder table: ``values`` (n_rho, n_z, n_z0, C) on rho = i d_rho
    and z, z0 = j H / (n_z - 1), of which the components ``comps`` are kept."""
    n_rho, n_z = values.shape[:2]
    head = np.array([H, n_rho, n_z, d_rho, H / (n_z - 1)])
    return np.ascontiguousarray(np.concatenate([head, values[..., list(comps)].reshape(-1)]))


@nb.njit(**_JIT)
def _stencil(x, h, n):
    """First index and weights of the 6-point Lagrange rule at x on the grid i h, i < n
    (one-sided at the ends).  Scalars and tuples only: a kernel call allocates nothing."""
    i = min(max(int(np.floor(x / h)) - 2, 0), n - STENCIL)
    t = x / h - i
    t1, t2, t3, t4, t5 = t - 1.0, t - 2.0, t - 3.0, t - 4.0, t - 5.0
    return i, (t1 * t2 * t3 * t4 * t5 / -120.0, t * t2 * t3 * t4 * t5 / 24.0, t * t1 * t3 * t4 * t5 / -12.0,
               t * t1 * t2 * t4 * t5 / 12.0, t * t1 * t2 * t3 * t5 / -24.0, t * t1 * t2 * t3 * t4 / 120.0)


#: what a remainder assembly integrates (:func:`assemble_remainder`)
VELOCITY, PRESSURE, TRACTION, DOUBLE_LAYER = 0, 1, 2, 3


#: the narrowed table's components per node, padded to whole vectors (AVX-512: 8 doubles)
PAD = 8


@nb.njit(**_JIT)
def _width(params):
    """Stored components per node, and the narrowed table's (padded to PAD)."""
    n_rho, n_z = int(params[1]), int(params[2])
    C = (params.shape[0] - HEADER) // (n_rho * n_z * n_z)
    return C, (C + PAD - 1) // PAD * PAD


@nb.njit(**_JIT)
def _narrowed(params, height, at_source, out, n_used):
    """The table at one height by the 6-point rule, (other height, rho, padded component)
    flat in ``out``: the field point's height (``at_source`` False) or the force's.  An
    assembly's target fixes one of the two heights, so this is done once per target and
    each pair interpolates in two dimensions only (36 nodes, not 216: the same sums,
    reordered).  Only the first ``n_used`` rho nodes are filled (those the pairs reach)."""
    n_rho, n_z = int(params[1]), int(params[2])
    C, P = _width(params)
    i, w = _stencil(height, params[4], n_z)
    out[:] = 0.0
    for j in range(n_z):
        for r in range(min(n_used, n_rho)):
            o = (j * n_rho + r) * P
            for b in range(STENCIL):
                if at_source:  # z = j, z0 = i + b
                    at = HEADER + ((r * n_z + j) * n_z + i + b) * C
                else:  # z = i + b, z0 = j
                    at = HEADER + ((r * n_z + i + b) * n_z + j) * C
                for c in range(C):
                    out[o + c] += w[b] * params[at + c]


@nb.njit(**_JIT)
def _interpolated(params, narrow, rho, height, row, vals):
    """``vals`` (P) = the narrowed table (:func:`_narrowed`) at (rho, the other height).  The
    six rho nodes of a height are one contiguous block of 6 P numbers: the sum over the six
    heights is a vector loop over it (into ``row``), then the six rho weights.  Indices are
    unsigned: numba wraps a negative signed index, and that per-element select turned the
    vector loads into gathers (a pair 2x slower, measured)."""
    n_rho, n_z = int(params[1]), int(params[2])
    ir, wr = _stencil(rho, params[3], n_rho)
    iz, wz = _stencil(height, params[4], n_z)
    P = np.uint64(vals.shape[0])
    s = np.uint64(n_rho) * P
    at = np.uint64(iz * n_rho + ir) * P
    two, three, four, five = np.uint64(2), np.uint64(3), np.uint64(4), np.uint64(5)
    for k in range(np.uint64(STENCIL) * P):
        row[k] = ((wz[0] * narrow[at + k] + wz[1] * narrow[at + s + k])
                  + (wz[2] * narrow[at + two * s + k] + wz[3] * narrow[at + three * s + k])
                  + (wz[4] * narrow[at + four * s + k] + wz[5] * narrow[at + five * s + k]))
    for c in range(P):
        vals[c] = ((wr[0] * row[c] + wr[1] * row[P + c]) + (wr[2] * row[two * P + c] + wr[3] * row[three * P + c])
                   + (wr[4] * row[four * P + c] + wr[5] * row[five * P + c]))


@nb.njit(**_JIT)
def _axis(dx, dy):
    rho = np.sqrt(dx * dx + dy * dy)
    if rho > 0.0:
        return rho, dx / rho, dy / rho
    return 0.0, 1.0, 0.0


@nb.njit(**_JIT)
def _rotated(A, c, s):
    """Q A Q^T for a row-major 9-tuple A and Q the rotation by (c, s) about z."""
    # rows of Q A, then times Q^T
    r00, r01, r02 = c * A[0] - s * A[3], c * A[1] - s * A[4], c * A[2] - s * A[5]
    r10, r11, r12 = s * A[0] + c * A[3], s * A[1] + c * A[4], s * A[2] + c * A[5]
    r20, r21, r22 = A[6], A[7], A[8]
    return (c * r00 - s * r01, s * r00 + c * r01, r02,
            c * r10 - s * r11, s * r10 + c * r11, r12,
            c * r20 - s * r21, s * r20 + c * r21, r22)


@nb.njit(**_JIT)
def _remainder(kind, params, narrow, row, vals, x0, x1, y0, y1, y2, n0, n1, n2):
    """The remainder of ``kind`` at the pair (x; y) (y on the surface, n its normal) from the
    table narrowed to the target x's height, as a row-major 9-tuple:
    VELOCITY R_ij(x; y), the velocity at x of the force at y; PRESSURE, row 0: P_j(x; y);
    TRACTION T_ijk(y; x) n_k, the stress at y of the force at x; DOUBLE_LAYER, its transpose."""
    if kind == VELOCITY or kind == PRESSURE:
        rho, c, s = _axis(x0 - y0, x1 - y1)
    else:
        rho, c, s = _axis(y0 - x0, y1 - x1)
    _interpolated(params, narrow, rho, y2, row, vals)
    if kind == VELOCITY:
        return _rotated((vals[0], 0.0, vals[1], 0.0, vals[2], 0.0, vals[3], 0.0, vals[4]), c, s)
    if kind == PRESSURE:
        return (c * vals[0], s * vals[0], vals[1], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # B_ab = sum_c T_abc m_c on the axis, m the normal in the axis frame; STRESS_COMPS:
    # xxx xxz xyy xzx xzz yxy yyx yyz yzy zxx zxz zyy zzx zzz
    m0, m1, m2 = c * n0 + s * n1, -s * n0 + c * n1, n2
    B = _rotated((vals[0] * m0 + vals[1] * m2, vals[2] * m1, vals[3] * m0 + vals[4] * m2,
                  vals[5] * m1, vals[6] * m0 + vals[7] * m2, vals[8] * m1,
                  vals[9] * m0 + vals[10] * m2, vals[11] * m1, vals[12] * m0 + vals[13] * m2), c, s)
    if kind == TRACTION:
        return B
    return (B[0], B[3], B[6], B[1], B[4], B[7], B[2], B[5], B[8])


@nb.njit(**_JIT)
def remainder_pair(kind, x, y, n, params):
    """One pair of :func:`_remainder` (x, y, n 3-vectors): the kernel as a reference, for
    tests; an assembly narrows the table once per target instead."""
    n_rho, n_z = int(params[1]), int(params[2])
    _, P = _width(params)
    narrow = np.empty(n_rho * n_z * P)
    _narrowed(params, x[2], kind >= TRACTION, narrow, n_rho)
    return _remainder(kind, params, narrow, np.empty(STENCIL * P), np.empty(P), x[0], x[1], y[0], y[1], y[2], n[0], n[1], n[2])


@nb.njit(parallel=True, **_JIT)
def assemble_remainder(kind, params, targets, far_pts, far_nrm, far_w, far_phi, dofs, ndof):
    """Dense matrix A (3 n_targets, 3 ndof), ``A[3i:3i+3, 3a:3a+3] = int R(x_i, y) phi_a(y)
    dS(y)`` of the remainder of ``kind`` by the far rule (the remainder is smooth in the
    slit: no pair is near), and the kernel evaluations per target."""
    n_rho, n_z = int(params[1]), int(params[2])
    _, P = _width(params)
    nt = targets.shape[0]
    ne, nq = far_w.shape
    nloc = far_phi.shape[1]
    # the rho nodes any pair's stencil reads: the points' horizontal extent, plus the stencil
    lo0 = hi0 = targets[0, 0]
    lo1 = hi1 = targets[0, 1]
    for t in range(nt):
        lo0, hi0 = min(lo0, targets[t, 0]), max(hi0, targets[t, 0])
        lo1, hi1 = min(lo1, targets[t, 1]), max(hi1, targets[t, 1])
    for e in range(ne):
        for q in range(nq):
            lo0, hi0 = min(lo0, far_pts[e, q, 0]), max(hi0, far_pts[e, q, 0])
            lo1, hi1 = min(lo1, far_pts[e, q, 1]), max(hi1, far_pts[e, q, 1])
    n_used = int(np.ceil(np.hypot(hi0 - lo0, hi1 - lo1) / params[3])) + STENCIL
    A = np.zeros((3 * nt, 3 * ndof))
    for t in nb.prange(nt):
        narrow = np.empty(n_rho * n_z * P)
        row = np.empty(STENCIL * P)
        vals = np.empty(P)
        acc = np.empty((nloc, 9))
        x0, x1, x2 = targets[t, 0], targets[t, 1], targets[t, 2]
        _narrowed(params, x2, kind >= TRACTION, narrow, n_used)
        for e in range(ne):
            acc[:] = 0.0
            for q in range(nq):
                k = _remainder(kind, params, narrow, row, vals, x0, x1, far_pts[e, q, 0], far_pts[e, q, 1],
                               far_pts[e, q, 2], far_nrm[e, q, 0], far_nrm[e, q, 1], far_nrm[e, q, 2])
                for a in range(nloc):
                    wq = far_w[e, q] * far_phi[q, a]
                    for m in range(9):
                        acc[a, m] += wq * k[m]
            for a in range(nloc):
                col = 3 * dofs[e, a]
                for i in range(3):
                    for j in range(3):
                        A[3 * t + i, col + j] += acc[a, 3 * i + j]
    return A, np.full(nt, ne * nq, dtype=np.int64)
