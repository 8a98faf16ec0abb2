"""Assembly: the effects a scene does not ask for cost nothing, and quadrature converges."""

import numpy as np
import pytest

from bemsweep.geometry import icosphere, place
from bemsweep.operators import Discretisation
from bemsweep.quadrature import QuadratureOptions


def count(mesh, wall):
    return Discretisation(mesh, 1).assemble("single_layer", wall=wall, count=True)[1]


def test_without_a_wall_no_image_term_is_evaluated():
    body = icosphere(1)
    near, far = place(body, height=1.05), place(body, height=6.0)
    free = count(near, False)
    # the free-space work does not depend on where the body is; the image work does,
    # and a near-wall body needs more of it (adaptive subdivision about its image)
    assert count(far, False) == free
    assert count(far, True) > free
    assert count(near, True) - free > count(far, True) - free


def test_no_wall_matrix_is_translation_invariant_and_wall_matrix_is_not():
    body = icosphere(1)
    A = Discretisation(place(body, height=1.2), 1).assemble("single_layer")
    B = Discretisation(place(body, height=4.0), 1).assemble("single_layer")
    np.testing.assert_allclose(A, B, atol=1e-12 * np.abs(A).max())
    C = Discretisation(place(body, height=1.2), 1).assemble("single_layer", wall=True)
    assert np.abs(C - A).max() > 1e-2 * np.abs(A).max()


@pytest.mark.parametrize("wall", [False, True])
def test_matrix_converges_with_the_quadrature_settings(wall):
    mesh = place(icosphere(2), height=1.1)  # gap 0.1: the image is close
    fine = Discretisation(mesh, 1, QuadratureOptions(near_ratio=6.0, singular_order=16, far_degree=8, max_depth=10))
    ref = fine.assemble("single_layer", wall=wall)
    errs = []
    for ratio in (1.5, 3.0):
        A = Discretisation(mesh, 1, QuadratureOptions(near_ratio=ratio)).assemble("single_layer", wall=wall)
        errs.append(np.abs(A - ref).max() / np.abs(ref).max())
    assert errs[1] < errs[0] and errs[1] < 1e-5
