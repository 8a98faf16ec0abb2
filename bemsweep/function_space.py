"""Element types and where a field's values sit on a mesh: the function spaces.

A mesh is six-node triangles (corners first, then the edge nodes; flat elements keep
their edge nodes at the midpoints).  A field of density order

- 0 has one value per element, at its reference centroid (1/3, 1/3);
- 1 has one per corner, linear on each element;
- 2 has one per node, quadratic (the six-node shape functions).

Every layer that asks how many unknowns a field has, where they sit, or how to carry a
field from one space to another asks here.  The shape functions themselves, evaluated
inside the compiled assembly, are ``bemsweep.quadrature.density_basis`` and
``six_node_shape``.  Numpy only: the scene validates its names here without loading any
compiled kernel.
"""

from bemsweep.errors import InputError

#: element types: name -> (curved geometry, density order)
ELEMENT_TYPES = {
    "flat_constant": (False, 0),
    "flat_linear": (False, 1),
    "curved_linear": (True, 1),
    "curved_quadratic": (True, 2),
}
DEFAULT_ELEMENTS = "curved_linear"
#: values per element of each density order
LOCAL_DOFS = {0: 1, 1: 3, 2: 6}
#: the six-node shape functions at the reference centroid (1/3, 1/3): corners, edge nodes
CENTROID_WEIGHTS = (-1.0 / 9.0, 4.0 / 9.0)


def element_type(name):
    """(curved, density order) of an element type's name."""
    try:
        return ELEMENT_TYPES[name]
    except (KeyError, TypeError):
        raise InputError(f"mesh.elements = {name!r}: must be one of {', '.join(ELEMENT_TYPES)}") from None


def ndof(mesh, order):
    """The number of values of an order-``order`` field on ``mesh``."""
    return {0: mesh.n_elements, 1: mesh.n_vertices, 2: len(mesh.nodes)}[order]


def dof_points(mesh, order):
    """Where the values sit (ndof, 3): centroids, corners or nodes."""
    return {0: mesh.centroids, 1: mesh.vertices.copy(), 2: mesh.nodes}[order]


def at_centroids(element_nodes):
    """A six-node field (Ne, 6, ...) at each element's reference centroid (Ne, ...)."""
    corner, edge = CENTROID_WEIGHTS
    return corner * element_nodes[:, :3].sum(axis=1) + edge * element_nodes[:, 3:].sum(axis=1)


def to_nodes(mesh, order, values):
    """An order-``order`` field (ndof, ...) at every node (Nn, ...): a constant one is
    first carried to the corners (area-weighted), then linear along each edge."""
    if order == 2:
        return values
    if order == 0:
        values = mesh.element_to_vertex(values)
    return mesh.edge_interpolate(values)


def from_nodes(mesh, order, values):
    """A node field (Nn, ...) at the values of an order-``order`` field."""
    if order == 2:
        return values
    if order == 1:
        return values[: mesh.n_vertices]
    return at_centroids(values[mesh.elements])


def order_of(mesh, rows):
    """The density order of a field given with ``rows`` values on ``mesh`` (a ValueError
    if none fits)."""
    for order in (0, 1, 2):
        if rows == ndof(mesh, order):
            return order
    raise ValueError(f"a field of {rows} values: the mesh has {mesh.n_elements} elements, {mesh.n_vertices} "
                     f"corners, {len(mesh.nodes)} nodes")


def convert(mesh, values, order, given=None):
    """A field of density order ``given`` (None: the one its row count names) carried to
    ``order``'s values: up through the nodes (to_nodes), down by restriction (from_nodes)."""
    given = order_of(mesh, len(values)) if given is None else given
    if len(values) != ndof(mesh, given):
        raise ValueError(f"a field of {len(values)} values is not of order {given} ({ndof(mesh, given)} values)")
    if given == order:
        return values
    if given == 2 or (given == 1 and order == 0):
        return from_nodes(mesh, order, to_nodes(mesh, given, values))
    if given == 0 and order == 1:
        return mesh.element_to_vertex(values)
    return to_nodes(mesh, given, values)
