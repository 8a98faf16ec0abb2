"""Anderson acceleration of a fixed-point iteration x = F(x).

The paper's shape update u -> F(u) (elastic response to the traction of the shape u)
converges by plain iteration only while it contracts.  Anderson's mixing (type II,
Walker & Ni, SIAM J. Numer. Anal. 49 (2011)) takes the next iterate from the last few
residuals g = F(x) - x: it is GMRES on the linearised map, so it converges where the
map's Jacobian J has eigenvalues past -1 (an overshooting update) as long as 1 is not one
of them, and far faster than plain iteration near 1.
"""

import numpy as np


class Anderson:
    """Mixing of depth ``depth`` (the residuals kept); ``step(x, fx)`` returns the next x."""

    def __init__(self, depth=5):
        self.depth = depth
        self._x = []
        self._g = []

    def step(self, x, fx):
        x = np.ravel(x)
        g = np.ravel(fx) - x
        self._x.append(x)
        self._g.append(g)
        if len(self._x) > self.depth + 1:
            self._x.pop(0)
            self._g.pop(0)
        if len(self._x) == 1:
            return x + g  # no history yet: one plain step
        dX = np.diff(np.array(self._x), axis=0).T
        dG = np.diff(np.array(self._g), axis=0).T
        gamma = np.linalg.lstsq(dG, g, rcond=1e-12)[0]
        return x + g - (dX + dG) @ gamma
