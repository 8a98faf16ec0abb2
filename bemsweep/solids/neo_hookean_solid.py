"""The neo-Hookean particle as a solid model of the full coupling (``bemsweep.solids``).

Coordinate: the body-frame displacement of the surface corners, the points where the
fluid returns its velocity (linear density, the same fluid unknowns as the linear
solid's, so a step costs about the same).  Every other node follows from the corners
by the body's equilibrium (:meth:`NeoHookeanBody.corner_driven`): the surface edge
nodes and the interior, loaded by a linear nominal traction on the reference surface
whose corner values the corner rows determine.  That traction, as the Cauchy traction
on the current surface (a linear density at the corners), is what the body exerts on
the fluid; the fluid's corner velocities, less the rigid motion, are the coordinate's
rate.  The gauge: the corner displacement has no rigid part on the reference surface
(int u dS0 = 0 and int X x u dS0 = 0), so the rotation R follows the material on average.
"""

from functools import cached_property

import numpy as np

from bemsweep.errors import MeshError
from bemsweep.geometry.volume import volume_mesh
from bemsweep.operators import Discretisation
from bemsweep.rigid_motion import rigid_modes
from bemsweep.solids.neo_hookean import NeoHookeanBody

#: equilibria kept per body (a step's stages revisit their states; two keys each)
KEPT_EQUILIBRIA = 8
#: an incompressible body's relative volume error, and the corner corrections allowed to reach it
VOLUME_TOLERANCE = 1e-10
VOLUME_ITERATIONS = 8


class NeoHookeanSolid:
    """A neo-Hookean body on the ten-node tetrahedral mesh of its reference surface
    ``body``; G in units of mu gamma_dot (= 1/Ca)."""

    name = "neo_hookean"
    supports_split = False

    def __init__(self, body, shear_modulus, poisson_ratio):
        self.body = body
        self.shear_modulus = float(shear_modulus)
        self.poisson_ratio = float(poisson_ratio)
        self.incompressible = self.poisson_ratio == 0.5
        self.volume_mesh = volume_mesh(body)
        # incompressible: the volume-free body, whose corners are then held to the volume
        self.fem = NeoHookeanBody(self.volume_mesh, self.shear_modulus, self.poisson_ratio,
                                  relax_volume=self.incompressible)
        self._equilibria = {}  # corner positions' bytes -> equilibrium, newest last
        self._slope_factor = 1.0  # the volume's response to a normal shift of the corners, over its estimate

    @property
    def coordinate_size(self):
        return 3 * self.body.n_vertices

    # ------------------------------------------------------------ the body's equilibrium
    def equilibrium(self, displacement):
        """The equilibrium whose corners sit at X + u (cached: the stages and the records of
        a step ask for the same states), warm-started from the newest one."""
        corners = self.body.vertices + np.asarray(displacement, float)[: self.body.n_vertices]
        key = corners.tobytes()
        eq = self._equilibria.pop(key, None)
        if eq is None:
            warm = next(reversed(self._equilibria.values()), None)
            eq = self.fem.corner_driven(corners, warm=warm)
            if self.incompressible:
                eq = self._hold_volume(eq)
        self._equilibria[key] = eq
        # the settled state's own corners find it too
        self._equilibria[eq.surface_positions[: self.body.n_vertices].tobytes()] = eq
        while len(self._equilibria) > KEPT_EQUILIBRIA:
            self._equilibria.pop(next(iter(self._equilibria)))
        return eq

    def _hold_volume(self, eq):
        """An incompressible body's corners moved along the surface normal until its volume
        is the reference one.  The fluid's zero flux holds the volume of the corners'
        linear motion; the settled edge nodes change it at the discretisation's order, and
        no corner motion may change it at all.  Secant steps in the amplitude of a normal
        shift w (the volume gradient of the corners with the edge nodes at their edges'
        midpoints)."""
        nv = self.body.n_vertices
        g = self.fem.pressure_load(eq.surface_positions)
        edge, ends = self._edge_ends
        w = g[:nv].copy()
        np.add.at(w, ends.ravel(), np.repeat(0.5 * g[edge], 2, axis=0))  # an edge node's gradient, half to each end
        corners = eq.surface_positions[:nv]
        # d mu / d amplitude: the last secant's ratio to |w|^2 / V0 (it changes slowly along a run)
        estimate = float((w * w).sum()) / self.volume_mesh.volume
        amplitude = 0.0
        for _ in range(VOLUME_ITERATIONS):
            mu = eq.volume_mismatch
            if abs(mu) <= VOLUME_TOLERANCE:
                return eq
            step = -mu / (self._slope_factor * estimate)
            amplitude += step
            moved = self.fem.corner_driven(corners + amplitude * w, warm=eq)
            self._slope_factor = (moved.volume_mismatch - mu) / (step * estimate)
            eq = moved
        raise MeshError(f"the incompressible body's volume could not be held: (V - V0)/V0 = {eq.volume_mismatch:.2g} "
                        f"after {VOLUME_ITERATIONS} corrections of its corners")

    @cached_property
    def _edge_ends(self):
        """Every edge node (Ne,) and its two corners (Ne, 2)."""
        el = self.body.elements
        nodes = np.concatenate([el[:, 3], el[:, 4], el[:, 5]])
        ends = np.concatenate([el[:, [0, 1]], el[:, [1, 2]], el[:, [2, 0]]])
        nodes, first = np.unique(nodes, return_index=True)
        return nodes, ends[first]

    def settle(self, displacement):
        """The displacement at every surface node: the corners', the edge nodes' from the
        equilibrium."""
        return self.equilibrium(displacement).surface_positions - self.body.nodes

    def largest_stretch(self, displacement):
        """The largest principal stretch over the body's quadrature points."""
        return self.equilibrium(displacement).largest_stretch

    def coordinate_displacement(self, increment):
        """A corner increment at every node, linear along the edges (the edge nodes are
        then settled by the equilibrium): (3 Nv,) -> (Nn, 3), (3 Nv, k) -> (3 Nn, k)."""
        nv = self.body.n_vertices
        if np.ndim(increment) == 1:
            return self.body.edge_interpolate(np.reshape(increment, (nv, 3)))
        k = increment.shape[1]
        return self.body.edge_interpolate(increment.reshape(nv, 3, k)).reshape(-1, k)

    # ------------------------------------------------------------ traction
    def traction(self, displacement):
        """The body-frame Cauchy traction (3 Nv,) at the corners that holds the body at
        ``displacement``: the fluid's traction on it."""
        eq = self.equilibrium(displacement)
        return self.fem.cauchy_traction(eq.surface_positions, eq.nominal_traction, eq.uniform_pressure).reshape(-1)

    def traction_jacobian(self, displacement):
        """d(traction) / d(corner displacement), (3 Nv, 3 Nv): the nominal traction's and
        the uniform pressure's tangents carried to the current surface (the change of the
        surface's own metric, O(traction x strain), left out: a W-method's Jacobian)."""
        eq = self.equilibrium(displacement)
        dT, _, dlam = self.fem.corner_tangent(eq)
        nv = self.body.n_vertices
        xs = eq.surface_positions
        dt = self.fem.cauchy_traction(xs, dT.reshape(nv, -1), 0.0).reshape(nv, 3, -1)
        if np.any(dlam):
            dt += self.fem.cauchy_traction(xs, np.zeros((nv, 3)), 1.0)[:, :, None] * dlam
        return dt.reshape(3 * nv, -1)

    # ------------------------------------------------------------ rigid motion and gauge
    @cached_property
    def _gauge(self):
        """Rows (6, 3 Nv): the net displacement and its moment about the centroid on the
        reference surface, for a linear corner field."""
        return Discretisation(self.body, 1).rigid_functionals(np.zeros(3))[0]

    def split(self, displacement, w):
        """Body-frame corner velocities w (3 Nv, k) -> the rigid motion (6, k) (U, Omega, body
        frame, about the reference centroid) and the corner displacement rate (3 Nv, k):
        u_dot + M(u) (U, Omega) = w with the gauge B u_dot = 0, M(u) the rigid modes of the
        deformed corners."""
        nv = self.body.n_vertices
        M = rigid_modes(self.body.vertices + np.asarray(displacement, float)[:nv], np.zeros(3))
        B = self._gauge
        coef = np.linalg.solve(B @ M, B @ w)
        return coef, w - M @ coef
