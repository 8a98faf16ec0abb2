"""The particle stresslet and its rheology per point (docs/theory.md section 8), against
exact results: Einstein's sphere, a rigid spheroid on its Jeffery orbit (computed
independently in tests/reference_rheology.py from Kim & Karrila's resistance functions),
a homogeneous deformation rate, and the small-Ca elastic sphere."""

import numpy as np
import pytest

import reference_rheology as ref
from bemsweep.classify import classify_regime
from bemsweep.dynamics import simulate
from bemsweep.fluid import RigidBodySolver, stresslet
from bemsweep.geometry import inclination_rotation, place, spheroid
from bemsweep.observables import PHASE_FIELDS, reduce_field
from bemsweep.scene import scene_from_dict
from bemsweep.trajectory import make_trajectory

V = 4.0 * np.pi / 3.0


def rheology(S, volume=V):
    """([eta], N1, N2) of a stresslet (mu = gammadot = 1)."""
    return S[0, 2] / volume, (S[0, 0] - S[2, 2]) / volume, (S[2, 2] - S[1, 1]) / volume


def run(scene_dict):
    """A trajectory, its classification and its phase fields {name: (value, spread)}."""
    scene = scene_from_dict(scene_dict)
    rec, status, reason, _ = simulate(scene)
    ds = make_trajectory(rec, scene, status, reason)
    c = classify_regime(ds)
    return ds, c, {k: reduce_field(f, ds, c, 0.25) for k, f in PHASE_FIELDS.items()}


def test_a_rigid_sphere_has_einsteins_intrinsic_viscosity_at_third_order_in_the_mesh():
    """[eta] = 5/2 at any orientation, N1 = N2 = 0.  Measured errors -1.46e-2, -1.64e-3,
    -1.93e-4 at levels 1, 2, 3 (order 3.15, 3.09); N1, N2 below 1e-9."""
    errors = []
    for level in (1, 2, 3):
        mesh = place(spheroid("sphere", 1.0, level, True), inclination_rotation(30.0), 0.0)
        eta, n1, n2 = rheology(RigidBodySolver(mesh).mobility().stresslet)
        errors.append(eta - 2.5)
        assert abs(n1) < 1e-9 and abs(n2) < 1e-9  # measured 8e-12, 3e-10: round-off
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 3.1) < 0.15), orders
    assert -2.5e-4 < errors[-1] < -1.5e-4  # measured -1.93e-4


@pytest.mark.parametrize("shape, r, measured", [("prolate", 0.5, -4.5e-4), ("oblate", 0.5, -5.0e-4),
                                                ("prolate", 0.9, -5.0e-4)])
def test_a_rigid_spheroid_on_its_jeffery_orbit_has_the_period_averaged_rheology(shape, r, measured):
    """The trajectory's [eta], averaged over whole half turns after the transient (phase.nc's
    reduction), against the Jeffery-orbit average of Kim & Karrila's stresslet (r = 0.5:
    2.8185 prolate, 2.3059 oblate; 0.9: 2.5391); N1, N2 average to zero by symmetry.  Level
    2, rk2 at gammadot dt = 0.05: relative errors measured -4.5e-4, -5.0e-4, -5.0e-4; N1, N2
    within 4e-4."""
    half_turn = ref.jeffery_period(shape, r) / 2
    _, c, out = run({"particle": {"shape": shape, "aspect_ratio": r, "orientation": 0.0},
                     "flow": {"capillary_number": 0.0}, "mesh": {"level": 2},
                     "time": {"t_end": 3.0 * half_turn, "dt": 0.05, "scheme": "rk2"}})
    assert c.regime == "tumbling" and c.period == pytest.approx(half_turn, rel=2e-4)
    exact = ref.period_average(shape, r)
    eta, spread = out["intrinsic_viscosity"]
    assert abs(eta / exact["eta"] - 1 - measured) < 2e-4
    assert spread < 1e-4  # the whole half turns repeat: measured 6e-7 and below
    for name in ("normal_stress_1", "normal_stress_2"):
        assert abs(out[name][0]) < 6e-4  # measured 4.1e-4 and below; exact 0


def test_the_deformation_velocity_part_is_exact_for_a_homogeneous_rate_at_second_order():
    """u = L x on the surface: -mu int (u n + n u) dS = -mu V (L + L^T) exactly (int x n dS
    = V I); the rate's antisymmetric part adds nothing.  The density interpolates u at the
    corners of the curved elements: relative errors measured 4.30e-2, 1.13e-2, 2.87e-3 at
    levels 1-3 (order 1.93, 1.98), the same for a prolate spheroid."""
    L = np.array([[0.3, -0.2, 0.5], [0.1, -0.4, 0.0], [0.7, 0.2, 0.1]])
    for shape, r in (("sphere", 1.0), ("prolate", 0.5)):
        errors = []
        for level in (1, 2, 3):
            mesh = spheroid(shape, r, level, True)
            disc = RigidBodySolver(mesh).disc
            u = disc.targets @ L.T
            S = stresslet(disc, np.zeros(3), np.zeros_like(u), u)
            exact = -mesh.volume * (L + L.T)
            exact -= np.trace(exact) / 3 * np.eye(3)
            errors.append(np.abs(S - exact).max() / np.abs(exact).max())
            rotation = stresslet(disc, np.zeros(3), np.zeros_like(u), disc.targets @ (L - L.T).T)
            assert np.abs(rotation).max() < 3e-3 * np.abs(exact).max()  # measured 1e-3 at level 1
        orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all(np.abs(orders - 1.95) < 0.1), orders
        assert 2.5e-3 < errors[-1] < 3.2e-3  # measured 2.87e-3


ELASTIC_SPHERE = {"particle": {"shape": "sphere", "poisson_ratio": 0.3}, "flow": {"capillary_number": 0.02},
                  "mesh": {"level": 1}}


def test_an_elastic_sphere_at_small_ca_has_the_exact_first_normal_stress_difference():
    """Tank-treading at small Ca (docs/theory.md section 8): the homogeneous strain, D = 5Ca/4
    at theta = pi/4 - 3Ca/4, makes the interior stress's S_xx - S_zz = 15/2 Ca, and the
    material rotating at gammadot/2 through the steady shape adds -mu int (u n + n u) dS:
    5 Ca; N1 = 25/2 Ca, and [eta] = 5/2 + O(Ca^2).  The full coupling, level 1, rk2 at
    gammadot dt = 0.0125 (within its stable step; converged: 12.470 at half the step):
    N1/Ca measured 12.469, [eta] - 5/2 = -0.0116 (the level's -0.0146 for a rigid sphere).
    (ros2, stiff at this step, loses an order on the rotating forcing: 14.5 at 0.0125.)
    The paper's split sees a rigid shape at theta = 45 degrees: N1 measured 1e-5 ~ Ca^2,
    no first-order N1 at all."""
    ds, c, full = run({**ELASTIC_SPHERE, "effects": {"deformation_velocity": True},
                       "time": {"t_end": 3.0, "dt": 0.0125, "scheme": "rk2"}})
    assert c.regime == "tank_treading"
    ca = ELASTIC_SPHERE["flow"]["capillary_number"]
    assert 12.35 < full["normal_stress_1"][0] / ca < 12.6  # theory 12.5 + O(Ca)
    assert -0.013 < full["intrinsic_viscosity"][0] - 2.5 < -0.010
    # N2 at O(Ca) also holds the strain-times-stress terms that a linear model leaves open:
    # regression value (this code, level 1, rk2 at dt 0.0125, 2026-12): N2/Ca = -3.56
    assert -3.65 < full["normal_stress_2"][0] / ca < -3.47
    _, c, split = run({**ELASTIC_SPHERE, "time": {"t_end": 10.0, "dt": 0.05}})
    assert c.regime == "tank_treading"
    assert abs(split["normal_stress_1"][0]) < 5e-3 * ca  # measured 1e-5
    assert -0.012 < split["intrinsic_viscosity"][0] - 2.5 < -0.004  # measured -0.0076


def test_a_rigid_sphere_run_is_steady_and_its_phase_value_is_einsteins():
    """A rigid sphere's shape has no axes (D at round-off, 1e-15): the classifier calls it
    steady with no inclination, so its point has a rheology (measured [eta] = 2.5 -
    1.28e-3: the level-2 mesh's error, -1.64e-3 with the mesh turned by 30 degrees)."""
    ds, c, out = run({"particle": {"shape": "sphere"}, "flow": {"capillary_number": 0.0}, "mesh": {"level": 2},
                      "time": {"t_end": 2.0, "dt": 0.1, "scheme": "rk2"}})
    assert c.regime == "tank_treading" and np.isnan(c.inclination_mean) and float(ds.taylor_deformation.max()) < 1e-12
    assert -1.4e-3 < out["intrinsic_viscosity"][0] - 2.5 < -1.2e-3
    assert abs(out["normal_stress_1"][0]) < 1e-9 and abs(out["normal_stress_2"][0]) < 1e-9  # measured ~1e-11
