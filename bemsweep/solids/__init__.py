"""Solid models of the particle's interior, in a registry that ``particle.material`` picks
from.

What a coupling asks of a solid (``bemsweep.deformation.DeformationModel``; the
``bemsweep.dynamics.ParticleModel`` asks the same through it):

- ``body``: the reference surface mesh (body frame, centroid at the origin);
- the coupling coordinate, of ``coordinate_size`` values, whose rate the full coupling
  integrates: ``coordinate_displacement(dq)`` is the node displacement of an increment,
  ``settle(u)`` the displacement at every node of a state;
- ``traction(u)``: the body-frame traction (3 Nv,) that the body in state ``u`` exerts on
  the fluid at the mesh corners (the fluid's linear density), and
  ``traction_jacobian(u)``, its derivative with respect to the coordinate;
- ``split(u, w)``: body-frame corner velocities -> the rigid motion and the coordinate
  rate, in the solid's gauge (the rigid modes);
- ``incompressible``: the fluid then holds the volume flux at zero;
- ``largest_stretch(u)``: the finite-strain figure (NaN where the solid has none);
- for the paper's split, the solids of ``SPLIT_MATERIALS`` only: ``response(traction_body,
  order)``, the displacement under a traction and the relative imbalance removed.

Each entry builds its solid from the scene, the reference mesh and the shear modulus;
the modules load on first use, so the scene validates names without them.
"""


def _linear(scene, body, shear_modulus):
    from bemsweep.elastic import elastic_compliance
    from bemsweep.solids.linear import LinearSolid

    compliance = elastic_compliance(body, scene.particle.poisson_ratio, order=scene.mesh.elastic_order)
    return LinearSolid(compliance, shear_modulus)


def _neo_hookean(scene, body, shear_modulus):
    from bemsweep.solids.neo_hookean_solid import NeoHookeanSolid

    return NeoHookeanSolid(body, shear_modulus, scene.particle.poisson_ratio)


#: particle.material -> builder(scene, body, shear_modulus)
SOLIDS = {"linear": _linear, "neo_hookean": _neo_hookean}
MATERIALS = tuple(SOLIDS)
#: the solids with a response to a given traction (the paper's split needs one)
SPLIT_MATERIALS = ("linear",)


def solid_model(scene, body, shear_modulus):
    """The scene's solid on the reference mesh ``body``."""
    return SOLIDS[scene.particle.material](scene, body, shear_modulus)
