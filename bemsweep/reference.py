"""Published results that the solvers are checked against (``docs/theory.md`` section 6).

Each function returns the dimensionless number as published; the accuracy study and the
validation tests both read them from here.  The exact homogeneous theory of a
neo-Hookean ellipsoid in unbounded linear flow (Roscoe 1967; Gao, Hu & Ponte Castaneda
2011), which the finite-strain model is checked against, is a module of its own,
:mod:`bemsweep.ellipsoid_theory`; its entry points are named here too.
"""

import numpy as np

from bemsweep.ellipsoid_theory import (
    ellipsoid_stresslet,
    ellipsoid_trajectory,
    spheroid_orbit,
    steady_sphere,
    steady_sphere_rheology,
    tumbling_boundary,
)

__all__ = [
    "GOLDMAN_COX_BRENNER", "brenner_perpendicular", "faxen_parallel", "jeffery_rate", "jeffery_angle",
    "jeffery_period",
    # the finite-strain references (bemsweep.ellipsoid_theory)
    "ellipsoid_stresslet", "ellipsoid_trajectory", "spheroid_orbit", "steady_sphere", "steady_sphere_rheology",
    "tumbling_boundary",
]

#: Goldman, Cox & Brenner (1967) part II, sphere held fixed in shear near a wall:
#: h/a -> (F / (6 pi mu a h gammadot), T / (4 pi mu a^3 gammadot)).
GOLDMAN_COX_BRENNER = {
    10.0677: (1.0587, 0.9999),
    3.7622: (1.1671, 0.9972),
    2.3524: (1.2780, 0.9902),
    1.5431: (1.4391, 0.9743),
    1.1276: (1.6160, 0.9538),
}


def brenner_perpendicular(height, terms=200):
    """Brenner (1961): drag of a sphere moving toward a wall, F / (6 pi mu a U), h/a = cosh(alpha)."""
    alpha = np.arccosh(height)
    terms = max(1, min(terms, int((700.0 / alpha - 1.0) / 2.0)))  # the rest is below 1e-300
    n = np.arange(1, terms + 1, dtype=float)
    num = 2.0 * np.sinh((2 * n + 1) * alpha) + (2 * n + 1) * np.sinh(2 * alpha)
    den = 4.0 * np.sinh((n + 0.5) * alpha) ** 2 - (2 * n + 1) ** 2 * np.sinh(alpha) ** 2
    terms_ = n * (n + 1) / ((2 * n - 1) * (2 * n + 3)) * (num / den - 1.0)
    return 4.0 / 3.0 * np.sinh(alpha) * terms_.sum()


def faxen_parallel(height):
    """Faxen's far-field drag of a sphere moving parallel to a wall, F / (6 pi mu a U)."""
    s = 1.0 / height
    return 1.0 / (1.0 - 9 / 16 * s + s**3 / 8 - 45 / 256 * s**4 - s**5 / 16)


def jeffery_rate(aspect_ratio, phi):
    """Jeffery (1922): d(phi)/dt / gammadot for a spheroid with axis ratio r = minor/major,
    phi the angle of the major axis from the flow direction (toward the gradient)."""
    p = 1.0 / aspect_ratio
    return -(np.cos(phi) ** 2 + p**2 * np.sin(phi) ** 2) / (p**2 + 1.0)


def jeffery_angle(aspect_ratio, t):
    """Major-axis angle (radians) from phi = 0 at t = 0: tan(phi) = -(1/p) tan(w),
    w = gammadot t p / (p^2 + 1), continued through every half turn (decreasing)."""
    p = 1.0 / aspect_ratio
    w = np.asarray(t, dtype=float) * p / (p**2 + 1.0)
    # the branch from the reduced angle itself, so that the two agree at every half turn
    reduced = np.remainder(w + np.pi, 2.0 * np.pi) - np.pi
    branch = np.round((w - reduced) / (2.0 * np.pi))
    return -(np.arctan2(np.sin(reduced) / p, np.cos(reduced)) + 2.0 * np.pi * branch)


def jeffery_period(aspect_ratio):
    """Time for a 180-degree turn, pi (r + 1/r) / gammadot."""
    return np.pi * (aspect_ratio + 1.0 / aspect_ratio)
