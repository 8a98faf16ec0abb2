"""Hard cases and invariances (issue 7, in progress): exact symmetries of the discrete
problem, checked on random placements."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bemsweep.dynamics import rotation_matrix
from bemsweep.fluid import RigidBodySolver
from bemsweep.geometry import Mesh, ellipsoid_mesh, place

BODY = ellipsoid_mesh((1.4, 1.0, 0.7), 1)
rotations = st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3)
heights = st.floats(1.8, 4.0)


def free_motion(mesh, shear_rate=1.0):
    m = RigidBodySolver(mesh, wall=True).mobility(shear_rate)
    return m.velocity, m.angular_velocity


def mirrored_y(mesh):
    """Reflection y -> -y; the element orientation is reversed so normals stay outward."""
    nodes = mesh.nodes * np.array([1.0, -1.0, 1.0])
    return Mesh(nodes, mesh.elements[:, [0, 2, 1, 5, 4, 3]], mesh.n_vertices, mesh.curved)


@settings(max_examples=4, deadline=None)
@given(rotations, heights)
def test_mirror_in_y_mirrors_the_motion(rotvec, h):
    mesh = place(BODY, rotation_matrix(rotvec), h)
    U, W = free_motion(mesh)
    Um, Wm = free_motion(mirrored_y(mesh))
    # U is a polar vector, Omega an axial one.  The mirrored elements list their nodes in
    # another order, so the quadrature points differ: equal to quadrature accuracy
    np.testing.assert_allclose(Um, U * [1, -1, 1], atol=1e-8)
    np.testing.assert_allclose(Wm, W * [-1, 1, -1], atol=1e-8)


@settings(max_examples=4, deadline=None)
@given(rotations, heights, st.floats(-5, 5), st.floats(-5, 5))
def test_translation_along_the_wall_changes_nothing(rotvec, h, dx, dy):
    mesh = place(BODY, rotation_matrix(rotvec), h)
    U, W = free_motion(mesh)
    U2, W2 = free_motion(mesh.transformed(translation=[dx, dy, 0.0]))
    np.testing.assert_allclose(U2, U, atol=1e-9)
    np.testing.assert_allclose(W2, W, atol=1e-9)


@settings(max_examples=3, deadline=None)
@given(rotations, heights)
def test_grand_resistance_matrix_is_symmetric(rotvec, h):
    """Lorentz reciprocity: the 6x6 map (U, Omega) -> -(F, T) is symmetric for any body
    and any wall distance; the discrete one to discretisation accuracy."""
    solver = RigidBodySolver(place(ellipsoid_mesh((1.4, 1.0, 0.7), 2), rotation_matrix(rotvec), h), wall=True)
    R = np.zeros((6, 6))
    for k in range(6):
        e = np.eye(6)[k]
        r = solver.resistance(e[:3], e[3:])
        R[:, k] = -np.concatenate([r.force, r.torque])
    assert np.all(np.linalg.eigvalsh(0.5 * (R + R.T)) > 0)  # dissipative
    assert np.abs(R - R.T).max() < 2e-3 * np.abs(R).max()


def test_soft_particles_report_their_strain_and_warn_beyond_the_limit():
    from bemsweep.dynamics import simulate
    from bemsweep.scene import scene_from_dict
    from bemsweep.trajectory import make_trajectory

    def run(ca, limit):
        sc = scene_from_dict({"particle": {"strain_limit": limit}, "flow": {"capillary_number": ca},
                              "mesh": {"level": 1}, "time": {"t_end": 1.0, "dt": 0.1}})
        rec, status, reason, _ = simulate(sc)
        return make_trajectory(rec, sc, status, reason)

    soft, stiff = run(0.2, 0.1), run(0.02, 0.1)
    # the sphere's principal strains are +-(5/4) Ca; an edge sees at most that much
    assert 0.5 * 1.25 * 0.2 < soft.attrs["max_strain"] <= 1.1 * 1.25 * 0.2
    assert soft.attrs["max_strain"] / stiff.attrs["max_strain"] > 8  # linear in Ca
    assert "particle.strain_limit" in soft.attrs["warning"] and "warning" not in stiff.attrs
    assert soft.max_strain.values[0] == 0.0
