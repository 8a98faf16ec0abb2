"""Rigid motions sampled at points: the cross-product matrix and the six rigid modes, which
the fluid (the rigid body's velocity), the elastic solid (its gauge) and the coupling
(the deformed body's rotation modes) all need."""

import numpy as np


def cross_matrix(r):
    """``[r]_x`` with ``[r]_x v = r x v``, for (..., 3) arrays."""
    r = np.asarray(r, dtype=float)
    z = np.zeros(r.shape[:-1])
    return np.stack(
        [
            np.stack([z, -r[..., 2], r[..., 1]], -1),
            np.stack([r[..., 2], z, -r[..., 0]], -1),
            np.stack([-r[..., 1], r[..., 0], z], -1),
        ],
        -2,
    )


def rigid_modes(points, center):
    """(3n, 6) nodal fields of the six rigid motions at (n, 3) points: the translations
    e_k and the rotations e_k x (x - center) (Omega x r = -[r]_x Omega)."""
    r = np.asarray(points, dtype=float) - center
    n = len(r)
    return np.hstack([np.tile(np.eye(3), (n, 1)), -cross_matrix(r).reshape(3 * n, 3)])
