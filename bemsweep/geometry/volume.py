"""A volume mesh of ten-node (quadratic) tetrahedra filling a closed six-node surface.

The boundary is the fluid's surface mesh node for node: the first ``len(surface.nodes)``
volume nodes are the surface nodes in the same order (corners, then edge nodes), and the
boundary faces, as six-node triangles, are exactly ``surface.elements``.  The interior
nodes follow: the corners of the inner layers, the centre, then the interior edge nodes.

Node order of a tetrahedron (that of scikit-fem's ``ElementTetP2``, whose reference
domain ``RefTet`` lists the edges (0,1), (1,2), (0,2), (0,3), (1,3), (2,3); the same as
VTK's quadratic tetra): the four corners, positively oriented (``det[x1-x0, x2-x0,
x3-x0] > 0``), then the six edge nodes in that edge order.  A future finite-element
interior can hand the mesh over as ``skfem.MeshTet2(nodes.T, tets.T)``; scikit-fem then
renumbers the nodes (corners first), so map fields through ``tets`` and not by index.

Construction.  The bodies are star-shaped about their volume centroid ``c`` (checked).
Layer 0 is the surface itself; each inner layer is a copy of one of the surface's corner
triangulations scaled about ``c`` by ``s < 1`` (corners ``c + s (x - c)``).  Between two
layers of the same triangulation each triangle spans a prism (a frustum of the cone from
``c``: its side quadrilaterals are planar and it is convex), split into 3 tetrahedra
along side diagonals chosen by one global order of the vertices: each side's diagonal
leaves the top copy of its earlier corner.  Neighbouring prisms thus cut their shared
side alike, and an order never closes a cycle of diagonals, so every prism splits and
the mesh conforms.  The order is by distance from ``c`` (ties by index), which picks the
shorter diagonal of every side (``|a - s b| < |b - s a|`` iff ``|a| < |b|``).

The shape meshes are midpoint subdivisions of the icosahedron
(:func:`bemsweep.geometry.shapes.subdivide`), and :func:`subdivision_hierarchy` recovers
that hierarchy from the triangle order; the layers then coarsen inward, one level at a
time, through a transition layer whose cell spans a parent triangle (inside) and its
four children (outside): 3 corner tetrahedra and an octahedron, cut into 4 along the one
of its three diagonals whose worst tetrahedron is best (its faces are fixed, so any
choice conforms).  The cell's side faces are cut canonically, from the edge's midpoint
vertex to the two inner corners, a rule symmetric in the edge's ends.  The innermost
layer, at the icosahedron, is closed by a cone of 20 tetrahedra from ``c``, nearly
regular.  Without a hierarchy (a surface of any other origin) the layers stay at the
surface's resolution down to ``CORE_FRACTION`` and the cone closes them (its
tetrahedra are then needles of aspect ~ radius / edge, and there are ~6 times more
elements at level 2).

Layer spacing (:func:`radial_plan`): a layer sits below the one above it by its own edge
length, ``s_next = s / (1 + eta)``, with ``eta`` the median edge over radius of its
triangulation, so that the layers' elements are about as thick as they are wide; the
layers coarsen as soon as the coarser level's edge ``s eta_coarse`` is within sqrt(2) of
the surface's (element size then stays within a factor ~2 of the surface's all through
the body).

Edge nodes: boundary edges use the surface's own edge nodes (on the true surface for
curved meshes); interior edges by default sit at straight midpoints, so only the
elements touching the boundary are curved and every interior element is affine.  The
alternative (``interior_edges="scaled"``: the scaled copies of the surface's curved edge
nodes) keeps every layer as curved as the surface; both keep every Jacobian positive,
but the straight one has a larger minimum relative det J (see tests/test_volume_mesh.py).
"""

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from bemsweep.errors import InputError, MeshError
from bemsweep.geometry.mesh import Mesh

#: local edges of the ten-node tetrahedron, nodes 4..9 (scikit-fem RefTet.edges)
TET_EDGES = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])
#: local faces (scikit-fem RefTet.facets); face i does not contain corner 3 - i
TET_FACES = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])
#: the six-node triangle's edges (0,1), (1,2), (2,0): its nodes 3, 4, 5 (bemsweep.quadrature)
TRI_EDGES = np.array([[0, 1], [1, 2], [2, 0]])
#: coarsen when the coarser layer's edge is within this factor of the surface's
COARSEN_RATIO = np.sqrt(2.0)
#: a transition layer's thickness over its (coarse) inner edge (0.5 to 1.2 tried: none
#: better for all four test shapes at levels 1-3)
TRANSITION = 1.0
#: without a subdivision hierarchy, the layers go down to this scale before the cone
CORE_FRACTION = 1.0 / 3.0


# ---------------------------------------------------------------- reference element


def tet_shape(points):
    """The ten quadratic shape functions (Q, 10) and their reference gradients (Q, 10, 3)
    at reference points (Q, 3) of the tetrahedron (0,0,0), (1,0,0), (0,1,0), (0,0,1)."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    lam = np.column_stack([1.0 - p.sum(axis=1), p])  # barycentric (Q, 4)
    dlam = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    N = np.empty((len(p), 10))
    dN = np.empty((len(p), 10, 3))
    N[:, :4] = lam * (2.0 * lam - 1.0)
    dN[:, :4] = (4.0 * lam - 1.0)[:, :, None] * dlam[None]
    a, b = TET_EDGES.T
    N[:, 4:] = 4.0 * lam[:, a] * lam[:, b]
    dN[:, 4:] = 4.0 * (lam[:, a, None] * dlam[b][None] + lam[:, b, None] * dlam[a][None])
    return N, dN


#: the reference nodes in the node order above
TET_REFERENCE_NODES = np.array(
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0], [0, 0, 0.5],
     [0.5, 0, 0.5], [0, 0.5, 0.5]], dtype=float)


@lru_cache(maxsize=None)
def tet_rule(degree):
    """Points (Q, 3) and weights (Q,) (summing to 1/6) exact for polynomials of degree
    ``degree`` on the reference tetrahedron: the conical (collapsed) product of Gauss
    rules, ``n**3`` points with ``n = ceil((degree + 3) / 2)`` (the collapse adds degree 2
    in the outer variable).  Cached: the arrays are read-only."""
    if degree < 1:
        raise ValueError("quadrature degree must be >= 1")
    n = -(-(degree + 3) // 2)
    t, w = np.polynomial.legendre.leggauss(n)
    t, w = 0.5 * (t + 1.0), 0.5 * w
    u, v, x = np.meshgrid(t, t, t, indexing="ij")
    wu, wv, wx = np.meshgrid(w, w, w, indexing="ij")
    pts = np.column_stack([u.ravel(), (v * (1 - u)).ravel(), (x * (1 - u) * (1 - v)).ravel()])
    wts = (wu * wv * wx * (1 - u) ** 2 * (1 - v)).ravel()
    pts.setflags(write=False)
    wts.setflags(write=False)
    return pts, wts


# ---------------------------------------------------------------- quality


@dataclass(frozen=True)
class MeshQuality:
    """Shape figures of a volume mesh.  ``radius_ratio`` is ``3 r_in / r_circ`` of each
    element's corner tetrahedron (1 for the regular one, 0 for a flat one);
    ``relative_jacobian`` the least det J over the quadrature points over the element's
    mean det J (1 for an affine element); ``layers`` the layers of corners, the surface
    included (the centre not); ``n_vertices`` the corner nodes."""

    n_tets: int
    n_nodes: int
    n_vertices: int
    layers: int
    min_radius_ratio: float
    median_radius_ratio: float
    min_relative_jacobian: float

    def row(self):
        return (f"{self.layers:6d} {self.n_tets:7d} {self.n_nodes:7d} {self.min_radius_ratio:9.3f} "
                f"{self.median_radius_ratio:9.3f} {self.min_relative_jacobian:9.3f}")


def radius_ratios(corners):
    """``3 r_in / r_circ`` of tetrahedra given by their corners (Nt, 4, 3); signed like
    the volume, so an inverted one is negative."""
    a, b, c = (corners[:, k] - corners[:, 0] for k in (1, 2, 3))
    bc, ca, ab = np.cross(b, c), np.cross(c, a), np.cross(a, b)
    six_v = np.einsum("ij,ij->i", a, bc)
    centre = (np.einsum("ij,ij->i", a, a)[:, None] * bc + np.einsum("ij,ij->i", b, b)[:, None] * ca
              + np.einsum("ij,ij->i", c, c)[:, None] * ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        r_circ = np.linalg.norm(centre, axis=1) / (2.0 * np.abs(six_v))
        faces = corners[:, TET_FACES]
        area2 = np.linalg.norm(np.cross(faces[:, :, 1] - faces[:, :, 0], faces[:, :, 2] - faces[:, :, 0]), axis=2)
        r_in = six_v / area2.sum(axis=1)  # 3 V / (sum of areas), signed
        return np.nan_to_num(3.0 * r_in / r_circ)


# ---------------------------------------------------------------- the mesh


@dataclass(frozen=True, eq=False)
class VolumeMesh:
    """Ten-node tetrahedra (``tets`` (Nt, 10) in the node order of the module docstring)
    on ``nodes`` (N, 3), whose boundary is ``surface`` node for node.  ``plan`` records
    the layers, outermost first, as (scale about the centroid, subdivision level below
    the surface's)."""

    nodes: np.ndarray
    tets: np.ndarray
    surface: Mesh
    plan: tuple = ()
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n_tets(self):
        return self.tets.shape[0]

    @property
    def n_boundary_nodes(self):
        return len(self.surface.nodes)

    @cached_property
    def element_nodes(self):
        """Node coordinates per element, (Nt, 10, 3)."""
        return np.ascontiguousarray(self.nodes[self.tets])

    @cached_property
    def vertex_indices(self):
        """The nodes that are corners of some element, ascending."""
        return np.unique(self.tets[:, :4])

    @cached_property
    def boundary_faces(self):
        """The faces owned by a single element as six-node triangles, (Ne, 6) in volume
        node indices, in the surface's element order and corner rotation, oriented with
        the outward normal: equal to ``surface.elements`` for a mesh built here (a
        MeshError where the boundary is not the surface)."""
        tets = self.tets
        # every face's corners and edge nodes, oriented with the normal out of its element
        # (face (0,2,1) is opposite corner 3, etc.: each seen from outside counter-clockwise)
        local = np.array([[0, 2, 1, 6, 5, 4], [0, 1, 3, 4, 8, 7], [0, 3, 2, 7, 9, 6], [1, 2, 3, 5, 9, 8]])
        faces = tets[:, local].reshape(-1, 6)
        key = np.sort(faces[:, :3], axis=1)
        _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        inv = inv.ravel()
        once = faces[counts[inv] == 1]
        tri = self.surface.triangles
        if len(once) != len(tri):
            raise MeshError(f"volume mesh: {len(once)} boundary faces, the surface has {len(tri)} elements")
        found, where = _lookup(*_face_codes(once, tri))
        if not np.all(found):
            raise MeshError(f"volume mesh: surface element {np.flatnonzero(~found)[0]} is not a boundary face")
        match = once[where]
        # rotate each matched face so that its first corner is the element's first
        out = np.empty_like(match)
        for r in range(3):
            sel = match[:, r] == tri[:, 0]
            cyc = [(r + k) % 3 for k in range(3)] + [3 + (r + k) % 3 for k in range(3)]
            out[sel] = match[sel][:, cyc]
        return out

    # ------------------------------------------------------------ the quadratic map
    def jacobians(self, order=3):
        """det J of the quadratic map at the points of a degree-``order`` rule, (Nt, Q);
        cached per order."""
        key = ("jac", order)
        if key not in self._cache:
            pts, _ = tet_rule(order)
            self._cache[key] = self._det(pts)
        return self._cache[key]

    def _det(self, ref_points):
        _, dN = tet_shape(ref_points)
        J = np.einsum("eki,qkj->eqij", self.element_nodes, dN)
        return np.linalg.det(J)

    @cached_property
    def element_volumes(self):
        """Volumes of the curved elements: det J is cubic, a degree-3 rule is exact."""
        _, w = tet_rule(3)
        return self.jacobians(3) @ w

    @cached_property
    def volume(self):
        return float(self.element_volumes.sum())

    @cached_property
    def corner_volumes(self):
        """Volumes of the corner (straight) tetrahedra, signed."""
        p = self.element_nodes[:, :4]
        return np.linalg.det(p[:, 1:] - p[:, :1]) / 6.0

    @cached_property
    def radius_ratios(self):
        return radius_ratios(self.element_nodes[:, :4])

    def relative_jacobians(self, order=5):
        """Least det J over a degree-``order`` rule's points over the element's mean."""
        jac = self.jacobians(order)
        return jac.min(axis=1) / (self.element_volumes * 6.0)

    def quality(self, order=5):
        rr = self.radius_ratios
        return MeshQuality(
            n_tets=self.n_tets,
            n_nodes=len(self.nodes),
            n_vertices=len(self.vertex_indices),
            layers=len(self.plan),
            min_radius_ratio=float(rr.min()),
            median_radius_ratio=float(np.median(rr)),
            min_relative_jacobian=float(self.relative_jacobians(order).min()),
        )

    # ------------------------------------------------------------ validation
    def validate(self, order=5, min_radius_ratio=1e-6):
        """Raise :class:`MeshError` naming the first element that is degenerate (a
        corner tetrahedron of radius ratio below ``min_radius_ratio``) or inverted
        (negative corner volume, or det J <= 0 at a node or a degree-``order``
        quadrature point), or a boundary that is not the surface node for node."""
        tets = self.tets
        if tets.ndim != 2 or tets.shape[1] != 10:
            raise MeshError(f"volume mesh: tets must be (Nt, 10), got {tets.shape}")
        if tets.min() < 0 or tets.max() >= len(self.nodes):
            raise MeshError("volume mesh: node index out of range")
        if not np.all(np.isfinite(self.nodes)):
            raise MeshError("volume mesh: non-finite coordinates")
        nb = self.n_boundary_nodes
        if not np.array_equal(self.nodes[:nb], self.surface.nodes):
            raise MeshError("volume mesh: the first nodes are not the surface nodes")
        vol = self.corner_volumes
        inverted = np.flatnonzero(vol < 0)
        if inverted.size:
            e = inverted[0]
            raise MeshError(f"volume mesh: inverted element {e} (corner volume {vol[e]:.3g} < 0)")
        rr = self.radius_ratios
        flat = np.flatnonzero(~(rr > min_radius_ratio))
        if flat.size:
            e = flat[0]
            raise MeshError(f"volume mesh: degenerate element {e} (radius ratio {rr[e]:.3g}, "
                            f"corner volume {vol[e]:.3g})")
        jac = np.hstack([self.jacobians(order), self._det(TET_REFERENCE_NODES)])
        bad = np.flatnonzero(jac.min(axis=1) <= 0)
        if bad.size:
            e = bad[0]
            raise MeshError(f"volume mesh: inverted curved element {e} (det J = {jac[e].min():.3g} "
                            f"at a quadrature point or node, mean {6 * self.element_volumes[e]:.3g})")
        if not np.array_equal(self.boundary_faces, self.surface.elements):
            raise MeshError("volume mesh: the boundary faces are not the surface elements")
        return self


# ---------------------------------------------------------------- construction


def subdivision_hierarchy(triangles, n_vertices):
    """The coarser triangulations a midpoint subdivision came from, as recorded by the
    triangle order of :func:`bemsweep.geometry.shapes.subdivide` (children grouped as
    ``(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)``, old vertices numbered
    first).  Returns ``[(triangles, n_vertices, mids), ...]`` from the given level down
    to the coarsest one found: level k's triangles (F_k, 3) on the vertices
    ``0 .. n_vertices - 1`` and, for k > 0, ``mids`` (F_k, 3), the vertices of level
    k - 1 at the midpoints of each triangle's edges (ab, bc, ca) (None at k = 0).  Every
    structural condition is checked, so another surface's triangulation gives a list of
    one entry."""
    levels = [(np.asarray(triangles), int(n_vertices), None)]
    while (parent := _coarsen(*levels[-1][:2])) is not None:
        levels.append(parent)
    return levels


def _coarsen(tri, nv):
    ne = len(tri)
    if ne % 4 or ne < 8:
        return None
    n = ne // 4
    A, B, C, D = tri[:n], tri[n:2 * n], tri[2 * n:3 * n], tri[3 * n:]
    ab, ca, bc = A[:, 1], A[:, 2], B[:, 2]
    if not (np.array_equal(B[:, 0], ab) and np.array_equal(C[:, 0], ca) and np.array_equal(C[:, 1], bc)
            and np.array_equal(D, np.column_stack([ab, bc, ca]))):
        return None
    if (3 * n) % 2:
        return None
    nc = nv - 3 * n // 2  # a closed triangulation of F faces has 3F/2 edges
    parent = np.column_stack([A[:, 0], B[:, 1], C[:, 2]])
    mids = np.column_stack([ab, bc, ca])
    if nc < 4 or parent.max() >= nc or mids.min() < nc or np.unique(parent).size != nc:
        return None
    # each coarse edge has one midpoint vertex, and each midpoint one edge
    pairs = np.sort(parent[:, TRI_EDGES].reshape(-1, 2), axis=1)
    keys = pairs[:, 0].astype(np.int64) * nv + pairs[:, 1]
    ukeys, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    m = mids.ravel()
    if len(ukeys) != 3 * n // 2 or not np.array_equal(m[first][inv.ravel()], m) or np.unique(m).size != len(ukeys):
        return None
    return parent, nc, mids


def _relative_edge(rel, tri):
    """Median over the edges of a triangulation of edge length over distance to the
    centre (vertex positions ``rel`` relative to it)."""
    e = np.unique(np.sort(tri[:, TRI_EDGES].reshape(-1, 2), axis=1), axis=0)
    length = np.linalg.norm(rel[e[:, 0]] - rel[e[:, 1]], axis=1)
    radius = 0.5 * (np.linalg.norm(rel[e[:, 0]], axis=1) + np.linalg.norm(rel[e[:, 1]], axis=1))
    return float(np.median(length / radius))


def radial_plan(eta, layers=None):
    """The layers as (scale, level) from the surface (1, 0) inward; ``eta[k]`` is the
    median edge over radius of level ``k`` (0 the surface's, increasing coarser).

    ``layers``: the number of copies at the surface's own level, the surface included,
    before the first coarsening (without coarser levels: before the cone); None:
    automatic.  A layer sits below the one above it by its own edge length; the
    plan coarsens as soon as the coarser level's edge is within sqrt(2) of the
    surface's, and ends (the cone) at the coarsest level once the scale is within
    sqrt(2) of the surface's edge over radius (without coarser levels: at
    ``CORE_FRACTION``)."""
    if layers is not None and not (isinstance(layers, (int, np.integer)) and layers >= 1):
        raise InputError(f"volume mesh layers = {layers!r}: must be a positive integer or None")
    target = COARSEN_RATIO * eta[0]
    coarsest = len(eta) - 1
    core = target if coarsest > 0 else max(target, CORE_FRACTION)
    plan = [(1.0, 0)]
    s, k = 1.0, 0
    while True:
        if k == 0 and layers is not None:
            if len(plan) < layers:
                s /= 1.0 + eta[0]
                plan.append((s, 0))
                continue
            if coarsest == 0:
                return plan
            s /= 1.0 + TRANSITION * eta[1]
            plan.append((s, 1))
            k = 1
            continue
        if k < coarsest and s / (1.0 + TRANSITION * eta[k + 1]) * eta[k + 1] <= target:
            s /= 1.0 + TRANSITION * eta[k + 1]
            k += 1
            plan.append((s, k))
            continue
        if k == coarsest and s <= core:
            return plan
        s /= 1.0 + eta[k]
        plan.append((s, k))


def volume_mesh(surface, layers=None, interior_edges="straight"):
    """The volume mesh of quadratic tetrahedra filling ``surface`` (a closed six-node
    :class:`~bemsweep.geometry.mesh.Mesh`, star-shaped about its centroid), its boundary
    the surface node for node; validated (a MeshError otherwise).

    ``layers``: copies of the surface's triangulation, the surface included, before the
    first coarsening or the cone (None: automatic, see :func:`radial_plan`).  ``interior_edges``:
    "straight" (interior edge nodes at the chord midpoints: affine interior elements) or
    "scaled" (the scaled copies of the surface's edge nodes: curved layers)."""
    if interior_edges not in ("straight", "scaled"):
        raise InputError(f"volume mesh interior_edges = {interior_edges!r}: must be straight or scaled")
    tri = np.asarray(surface.triangles, dtype=np.int64)
    nv = surface.n_vertices
    nb = len(surface.nodes)
    hierarchy = subdivision_hierarchy(tri, nv)
    centre = surface.centroid
    rel = surface.vertices - centre
    seen = np.einsum("ij,ij->i", rel[tri[:, 0]], np.cross(rel[tri[:, 1]], rel[tri[:, 2]]))
    if not np.all(seen > 0):
        e = np.flatnonzero(~(seen > 0))[0]
        raise MeshError(f"volume mesh: the surface is not star-shaped about its centroid (element {e} "
                        "does not face away from it)")
    eta = [_relative_edge(rel, t) for t, _, _ in hierarchy]
    plan = radial_plan(eta, layers)

    # corner nodes: layer 0 is the surface's corners; layer j > 0 holds the first n_k
    # surface vertices (those of its level) scaled about the centre; then the centre
    offsets = [0]
    nxt = nb
    for _, k in plan[1:]:
        offsets.append(nxt)
        nxt += hierarchy[k][1]
    apex = nxt
    n_corner_nodes = apex + 1
    corner_pos = np.empty((n_corner_nodes, 3))
    corner_pos[:nv] = surface.vertices
    for (s, k), off in zip(plan[1:], offsets[1:]):
        corner_pos[off:off + hierarchy[k][1]] = centre + s * rel[: hierarchy[k][1]]
    corner_pos[apex] = centre
    corner_pos[nv:nb] = np.nan  # the surface's edge nodes are not corners

    # the prisms' side diagonals leave the corner nearer the centre (the shorter diagonal
    # of the planar side: |a - s b| < |b - s a| iff |a| < |b|), ties by index
    radius = np.linalg.norm(rel, axis=1)
    priority = np.empty(nv, dtype=np.int64)
    priority[np.lexsort((np.arange(nv), np.round(radius / radius.max(), 9)))] = np.arange(nv)
    cells = []
    for j in range(len(plan) - 1):
        (_, k0), (_, k1) = plan[j], plan[j + 1]
        top, bot = offsets[j], offsets[j + 1]
        if k0 == k1:
            t = _by_priority(hierarchy[k0][0], priority)  # p < q < r: the diagonals from the first corner
            p, q, r = (t[:, i] + top for i in range(3))
            P, Q, R = (t[:, i] + bot for i in range(3))
            cells += [np.column_stack(x) for x in ((p, q, r, R), (p, q, Q, R), (p, P, Q, R))]
        else:
            coarse, _, mids = hierarchy[k1]
            a, b, c = (coarse[:, i] + top for i in range(3))
            ab, bc, ca = (mids[:, i] + top for i in range(3))
            A, B, C = (coarse[:, i] + bot for i in range(3))
            cells += [np.column_stack(x) for x in ((a, ab, ca, A), (b, bc, ab, B), (c, ca, bc, C))]
            cells.append(_octahedron(corner_pos, ab, bc, ca, A, B, C))
    t = hierarchy[plan[-1][1]][0]
    cells.append(np.column_stack([t + offsets[-1], np.full(len(t), apex)]))
    corners = np.vstack(cells).astype(np.int64)

    # positive orientation
    x = corner_pos[corners]
    det = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]))
    flip = det < 0
    corners[flip] = corners[flip][:, [0, 2, 1, 3]]

    # edge nodes: the surface's own on its edges, new ones inside
    edges = np.sort(corners[:, TET_EDGES].reshape(-1, 2), axis=1)
    M = np.int64(n_corner_nodes)
    keys = edges[:, 0] * M + edges[:, 1]
    ukeys, inv = np.unique(keys, return_inverse=True)
    inv = inv.ravel()
    el = np.asarray(surface.elements, dtype=np.int64)
    s_keys = _pair_keys(el[:, TRI_EDGES].reshape(-1, 2), M)
    s_nodes = el[:, 3:].reshape(-1)
    on_surface, where = _lookup(s_keys, ukeys)
    edge_node = np.empty(len(ukeys), dtype=np.int64)
    edge_node[on_surface] = s_nodes[where[on_surface]]
    inner = np.flatnonzero(~on_surface)
    edge_node[inner] = n_corner_nodes + np.arange(len(inner))
    u, v = ukeys[inner] // M, ukeys[inner] % M
    mid = 0.5 * (corner_pos[u] + corner_pos[v])
    if interior_edges == "scaled":
        mid = _scaled_midpoints(mid, u, v, surface, hierarchy, plan, offsets, apex, centre)
    nodes = np.vstack([corner_pos, mid])
    nodes[:nb] = surface.nodes
    tets = np.column_stack([corners, edge_node[inv].reshape(-1, 6)])
    mesh = VolumeMesh(np.ascontiguousarray(nodes), np.ascontiguousarray(tets), surface, tuple(plan))
    return mesh.validate()


def _by_priority(tri, priority):
    """Each triangle's corners reordered by ascending ``priority``."""
    order = np.argsort(priority[tri], axis=1)
    return np.take_along_axis(tri, order, axis=1)


def _face_codes(*face_arrays):
    """Integer codes of triangles (the first 3 columns) that equal where the corner sets
    do, one array per input."""
    f = [np.sort(np.asarray(a)[:, :3], axis=1) for a in face_arrays]
    _, inv = np.unique(np.vstack(f), axis=0, return_inverse=True)
    return np.split(inv.ravel().astype(np.int64), np.cumsum([len(a) for a in f])[:-1])


def _pair_keys(pairs, M):
    p = np.sort(np.asarray(pairs, dtype=np.int64), axis=1)
    return p[:, 0] * M + p[:, 1]


def _lookup(table, keys):
    """(found, index into ``table``) of each key."""
    order = np.argsort(table, kind="stable")
    pos = np.minimum(np.searchsorted(table[order], keys), len(order) - 1)
    return table[order][pos] == keys, order[pos]


def _octahedron(pos, ab, bc, ca, A, B, C):
    """The 4 tetrahedra of the octahedron between a parent's inner corners A, B, C and its
    central child (ab, bc, ca), cut along one of its diagonals ab-C, bc-A, ca-B (the four
    other corners around it in cycle): the one whose worst tetrahedron has the largest
    radius ratio.  Its faces are fixed, so any choice conforms."""
    options = [(ab, C, (bc, ca, A, B)), (bc, A, (ca, ab, B, C)), (ca, B, (ab, bc, C, A))]
    cand = np.stack([np.stack([np.column_stack([d0, d1, ring[m], ring[(m + 1) % 4]]) for m in range(4)], axis=1)
                     for d0, d1, ring in options], axis=1)  # (F, 3 options, 4 tets, 4)
    score = np.abs(radius_ratios(pos[cand.reshape(-1, 4)])).reshape(len(ab), 3, 4).min(axis=2)
    return cand[np.arange(len(ab)), np.argmax(score, axis=1)].reshape(-1, 4)


def _scaled_midpoints(mid, u, v, surface, hierarchy, plan, offsets, apex, centre):
    """Interior edge nodes as scaled copies of the surface's: an edge joining copies of
    two vertices that share an edge at some level gets that edge's surface midpoint (the
    surface's edge node at its own level; at a coarser level the midpoint vertex, or the
    chord midpoint for a flat surface) scaled about the centre by the mean of the two
    scales.  Other edges (radial ones, the centre's, octahedron diagonals) stay straight."""
    nv = surface.n_vertices
    starts = np.array(offsets[1:] + [np.iinfo(np.int64).max])
    scales = np.array([s for s, _ in plan])

    def layer_of(i):
        j = np.where(i < nv, 0, np.searchsorted(starts, i, side="right"))
        return j, i - np.asarray(offsets)[j]

    j1, v1 = layer_of(u)
    j2, v2 = layer_of(v)
    M = np.int64(nv)
    table, points = [], []
    el = surface.elements
    table.append(_pair_keys(el[:, TRI_EDGES].reshape(-1, 2), M))
    points.append(surface.nodes[el[:, 3:].reshape(-1)])
    for coarse, _, mids in hierarchy[1:]:
        table.append(_pair_keys(coarse[:, TRI_EDGES].reshape(-1, 2), M))
        m = mids.reshape(-1)
        if surface.curved:
            points.append(surface.vertices[m])
        else:
            pr = coarse[:, TRI_EDGES].reshape(-1, 2)
            points.append(0.5 * (surface.vertices[pr[:, 0]] + surface.vertices[pr[:, 1]]))
    table, points = np.concatenate(table), np.vstack(points)
    ok = (u != apex) & (v != apex) & (v1 != v2)
    found, where = _lookup(table, _pair_keys(np.column_stack([v1, v2]), M))
    ok &= found
    out = mid.copy()
    s = 0.5 * (scales[j1] + scales[j2])
    out[ok] = centre + s[ok, None] * (points[where[ok]] - centre)
    return out
