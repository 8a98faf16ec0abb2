"""The flow's boundaries, in a registry: the walls around the particle, if any.

A boundary owns every facet of its variant, so that outside this package nothing asks
which one a scene has:

- its kernels: ``images(operator)``, the parts it adds to an operator's free-space kernel,
  each an image kernel (an id of the kernel registry, ``bemsweep.operators``) and the
  mirror plane of its pole (the part is nearly singular near the target's image, so the
  near field is judged from there); ``point_source``, the unit source with no slip on it;
- its checks: ``validate(mesh)`` (the surface inside the fluid), ``check_placement`` (the
  scene's body clear of every wall, resolved by its mesh: one-line errors), ``gap(mesh)``,
  ``unresolved_gap`` (a stop once the gap outruns the mesh) and ``closes_gap`` (a shape
  update heading through a wall);
- ``invariant``: the operators do not move with the body (no wall), so a rigid body is
  solved once in its own frame; ``conserves_volume``: a body in it keeps its volume whatever
  its solid (the flux condition is zero flux);
- its cost (``cost_factor``: near-field work relative to unbounded flow, for the dry run's
  ordering; ``label`` in a cost class's description), its identity (``mesh_keys`` read
  only by it, ``revision``), and how it is drawn (``walls``, ``draw``).

:func:`boundary_of` builds the scene's; a new boundary is one module here and one line of
:data:`BOUNDARIES` (its kernels, if new, one more entry of the kernel registry).
"""

from dataclasses import dataclass

import numpy as np

from bemsweep.errors import InputError, MeshError


@dataclass(frozen=True)
class ImagePart:
    """One part of a boundary's kernel: an image kernel's id, the plane z = ``mirror`` in
    which its pole mirrors the target (``inf``: smooth in the fluid, always far), and the
    kernel's own parameters (a wall's position, a table; empty: the operator's)."""

    kernel: int
    mirror: float = 0.0
    params: tuple = ()


class Boundary:
    """Unbounded flow, and what every boundary shares: its checks are written once here,
    in terms of ``distance`` (a point's distance to the nearest wall)."""

    name = "none"
    label = ""  # in a cost class's description
    revision = None  # in its points' identity; None: none (its ids predate boundary revisions)
    mesh_keys = ()  # the mesh keys only it reads: out of other boundaries' identity
    invariant = True  # the operators do not move with the body
    conserves_volume = False  # a body keeps its volume whatever its solid: zero flux, not the point source's
    cost_factor = 1.0  # a step's near-field work relative to unbounded flow (the runner's ordering)
    walls = ()  # the heights z of its walls (planes z = const)

    @classmethod
    def build(cls, scene):
        """The component of ``scene`` (the registry's entry point)."""
        return cls()

    def images(self, operator):
        """The :class:`ImagePart` s it adds to ``operator``'s free-space kernel."""
        return ()

    def distance(self, z):
        """The distance of points at heights ``z`` to the nearest wall (inf without one)."""
        return np.full(np.shape(z), np.inf)

    def point_source(self, center, points, normals, viscosity=1.0):
        """Unit point source at ``center`` (flux 4 pi), no slip on the walls: its velocity
        u' (n, 3) and traction f' = sigma' . n (n, 3) at the points."""
        from bemsweep.kernels import source_field

        return source_field(center, points, normals, viscosity)

    # ------------------------------------------------------------ the gap
    def gap(self, mesh):
        """The surface's least distance to a wall (NaN without one): nodes, then the curved
        elements through a fine rule."""
        if not self.walls:
            return np.nan
        pts, _, _ = mesh.rule(8)
        return float(min(self.distance(mesh.nodes[:, 2]).min(), self.distance(pts[..., 2]).min()))

    def gap_element_size(self, mesh):
        """(gap, size): the gap and the longest edge of the elements that bound it (a
        corner within twice the gap of a wall).  The error of a near-wall solve follows
        size / gap (``tests/test_hard_cases.py``)."""
        gap = self.gap(mesh)
        lowest = self.distance(mesh.nodes[mesh.triangles][..., 2]).min(axis=1)
        near = lowest <= 2.0 * gap
        if not near.any():
            near = lowest == lowest.min()
        return gap, float(mesh.sizes[near].max())

    def validate(self, mesh, min_gap=0.0):
        """Raise :class:`MeshError` where the surface reaches a wall (a gap <= ``min_gap``)."""
        if self.walls:
            gap = self.gap(mesh)
            if not gap > min_gap:
                raise MeshError(f"wall.height: the surface's gap to {self.describe_walls()} is {gap:.4g} a "
                                f"(negative: through it); it must stay > {min_gap:g}")

    def unresolved_gap(self, mesh, settings):
        """Why the mesh cannot resolve its gap to a wall ("" if it can): the error of a
        near-wall solve follows (element size at the gap) / gap, at most
        ``mesh.gap_ratio`` (``settings``; 2: about 1% in the lubrication force of a
        sphere)."""
        if not self.walls:
            return ""
        gap, size = self.gap_element_size(mesh)
        ratio = settings.gap_ratio
        if size <= ratio * gap:
            return ""
        need = settings.level + int(np.ceil(np.log2(size / (ratio * gap))))
        return (f"the gap {gap:.3g} a is below what mesh.level = {settings.level} resolves (elements {size:.2g} a "
                f"wide at the gap; mesh.gap_ratio = {ratio:g} needs a gap >= {size / ratio:.3g} a); "
                f"mesh.level = {need} would resolve it")

    def check_placement(self, mesh, scene):
        """The scene's placed body, clear of every wall and its gap resolved, else a
        one-line :class:`InputError` naming wall.height."""
        if not self.walls:
            return
        height = scene.wall.height
        try:
            self.validate(mesh)
        except MeshError as exc:
            raise InputError(f"wall.height = {height:g}: the particle touches the wall ({exc})") from None
        unresolved = self.unresolved_gap(mesh, scene.mesh)
        if unresolved:
            raise InputError(f"wall.height = {height:g}: {unresolved}")

    def closes_gap(self, mesh0, mesh1, contraction):
        """Whether updates contracting by ``contraction`` and summed (Aitken) from the step
        ``mesh0 -> mesh1`` take the surface through a wall."""
        if not self.walls or contraction >= 1.0:
            return False
        gap0, gap1 = self.gap(mesh0), self.gap(mesh1)
        return gap1 - max(gap0 - gap1, 0.0) * contraction / (1.0 - contraction) <= 0.0

    # ------------------------------------------------------------ words and pictures
    def describe_walls(self):
        return " and ".join(f"the wall z = {z:g}" for z in self.walls) or "no wall"

    def draw(self, ax, lo, hi):
        """Each wall as a line, the solid beyond it shaded, on x-z axes spanning z in
        [lo, hi] (which :meth:`extent` widened to hold the walls)."""
        for z in self.walls:
            below = z <= 0.5 * (lo + hi)  # a wall under the body shades downward
            ax.axhspan(lo if below else z, z if below else hi, color="0.85", zorder=0)
            ax.axhline(z, color="k", lw=1.5, label=f"wall z = {z:g}")

    def extent(self, lo, hi, pad):
        """The z range [lo, hi] of a drawing widened to show the walls, ``pad`` beyond."""
        if not self.walls:
            return lo, hi
        return min(lo, min(self.walls) - pad), max(hi, max(self.walls) + pad)


from bemsweep.boundaries.channel import ChannelWalls  # noqa: E402 - the entries need the base above
from bemsweep.boundaries.plane import PlaneWall  # noqa: E402

#: the scene's boundary name -> its component (built by ``build(scene)``)
BOUNDARIES = {"none": Boundary, "plane": PlaneWall, "channel": ChannelWalls}
#: the choices of wall.kind: every boundary with a wall
WALL_KINDS = tuple(name for name in BOUNDARIES if name != "none")
#: the mesh keys some boundary owns
BOUNDARY_MESH_KEYS = tuple(dict.fromkeys(k for b in BOUNDARIES.values() for k in b.mesh_keys))
#: unbounded flow (the default of every solver)
UNBOUNDED = Boundary()


def boundary_of(scene):
    """The scene's boundary component (``Scene.boundary`` names it)."""
    return BOUNDARIES[scene.boundary].build(scene)
