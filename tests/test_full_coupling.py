"""The full coupling's time integration: ROS2's order, its stiff limit, its stability where
explicit steps are refused, and the default scheme (bemsweep.timesteppers.Rosenbrock2)."""

import numpy as np
import pytest

from bemsweep.dynamics import simulate
from bemsweep.errors import InputError
from bemsweep.scene import scene_from_dict
from bemsweep.timesteppers import ROS2_GAMMA, SCHEMES, largest_stable_dt


def sphere(dt, Ca=0.05, nu=0.3, t_end=0.8, **time):
    return scene_from_dict({"particle": {"shape": "sphere", "poisson_ratio": nu}, "flow": {"capillary_number": Ca},
                            "mesh": {"level": 1}, "effects": {"deformation_velocity": True},
                            "time": {"t_end": t_end, "dt": dt, "volume_tolerance": 0.9, **time}})


def final_shape(scene):
    rec, status, reason, shapes = simulate(scene, save_shapes=1)
    assert status == "completed", reason
    return rec, shapes[-1][1]


def theory(Ca):
    """The linear sphere's steady tilt (deg) and D under the full coupling: the uniform-strain
    mode relaxes at 2/(3 Ca) and is turned by the vorticity."""
    return 45.0 - 0.5 * np.degrees(np.arctan(1.5 * Ca)), 1.25 * Ca / np.sqrt(1.0 + (1.5 * Ca) ** 2)


def test_ros2_is_the_full_couplings_default_and_refused_for_the_split():
    assert sphere(0.1).time_scheme == "ros2"
    split = scene_from_dict({"flow": {"capillary_number": 0.1}})
    assert split.time_scheme == "ab2"
    assert sphere(0.1).identity()["time"]["scheme"] == "ros2"
    with pytest.raises(InputError, match="time.scheme = 'ros2'.*deformation_velocity"):
        scene_from_dict({"flow": {"capillary_number": 0.1}, "time": {"scheme": "ros2"}})
    # rigid: no stiff part, ROS2 is exactly Heun
    rigid = {"particle": {"shape": "prolate", "aspect_ratio": 0.5}, "time": {"t_end": 1.0, "dt": 0.1}}
    a = simulate(scene_from_dict({**rigid, "time": {**rigid["time"], "scheme": "ros2"}}))[0]
    b = simulate(scene_from_dict({**rigid, "time": {**rigid["time"], "scheme": "rk2"}}))[0]
    np.testing.assert_array_equal(np.array(a.inclination), np.array(b.inclination))


def test_ros2_converges_at_second_order_on_the_spheres_relaxation():
    """The shape at t = 0.8 (the relaxation transient, relaxation time 1.5 Ca = 0.075)
    against gamma_dot dt = 1/800.  Measured errors 4.0e-4, 1.3e-4, 3.5e-5 at dt = 0.02,
    0.01, 0.005: observed order 1.66, then 1.86 (order 2 once dt is below the relaxation
    time; the W-method is second order for any Jacobian, here frozen at t = 0)."""
    _, ref = final_shape(sphere(0.00125))
    errs = np.array([np.abs(final_shape(sphere(dt))[1] - ref).max() for dt in (0.02, 0.01, 0.005)])
    rates = np.log2(errs[:-1] / errs[1:])
    assert 1.55 < rates[0] < 1.8 and 1.75 < rates[1] < 2.0, (errs, rates)


@pytest.mark.parametrize("dt", [0.2, 0.1])
def test_stiff_limit_lags_a_tank_treading_shape_by_ros2s_known_fraction_of_a_step(dt):
    """Ca = 0.01: gamma_dot dt is 13-27x the relaxation time.  In that limit ROS2 slaves the
    elastic state to an equilibrium that the body's rotation moves by Omega dt per step,
    and lags it by (1 - 1/(2 gamma)) = 0.707 of that move: theta is low by 0.707 Omega dt.
    Measured -4.031 deg (dt 0.2) and -1.971 deg (dt 0.1) against -4.051 and -2.026."""
    rec, _ = final_shape(sphere(dt, Ca=0.01, t_end=4.0))
    theta, D = theory(0.01)
    lag = np.degrees((1.0 - 0.5 / ROS2_GAMMA) * 0.5 * dt)
    assert rec.inclination[-1] - theta == pytest.approx(-lag, rel=0.04)
    assert rec.taylor_deformation[-1] / D - 1 == pytest.approx(-0.0097 if dt == 0.2 else -0.0058, abs=1.5e-3)


@pytest.mark.parametrize("Ca", [0.01, 0.1, 1.0])
@pytest.mark.parametrize("nu", [0.3, 0.499])
def test_ros2_is_stable_at_gamma_dt_02_where_explicit_steps_are_refused(Ca, nu):
    """gamma_dot dt = 0.2 is up to 40000x (Ca = 0.01, nu = 0.499: the breathing mode) past
    the explicit stability limit, which rk2 refuses wherever it is below 0.2 (all but
    Ca = 1, nu = 0.3).  Up to t = 1.4 (before the linear model itself inverts an element at
    Ca = 1, t ~ 1.6), D is 0.54-1.44% below the gamma_dot dt = 0.025 run (measured)."""
    coarse, _ = final_shape(sphere(0.2, Ca=Ca, nu=nu, t_end=1.4))
    fine, _ = final_shape(sphere(0.025, Ca=Ca, nu=nu, t_end=1.4))
    D_coarse, D_fine = coarse.taylor_deformation[-1], fine.taylor_deformation[-1]
    assert -0.018 < D_coarse / D_fine - 1 < -0.004, (D_coarse, D_fine)
    assert np.all(np.isfinite(np.array(coarse.centroid)))
    explicit = simulate(sphere(0.2, Ca=Ca, nu=nu, t_end=1.4, scheme="rk2"))
    # rk2's bound 2 / |lambda| on the breathing rate (level 1: 3.3% above (1 + nu) / (2 (1 - 2 nu) Ca)), 10% margin
    bound = 0.9 * 2.0 / (1.033 * (1 + nu) / (2 * (1 - 2 * nu) * Ca))
    assert (explicit[1] == "failed" and "largest stable step" in explicit[2]) == (0.2 > bound), explicit[1:3]


def test_a_stiff_prolate_tumbles_at_the_wall_at_gamma_dt_02():
    """Ca = 0.01, nu = 0.499 (breathing rate 37000 gamma_dot), aspect ratio 0.6 at h = 2:
    ten time units at gamma_dot dt = 0.2 complete and keep the volume of a near-incompressible body."""
    sc = scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.6, "poisson_ratio": 0.499},
                          "flow": {"capillary_number": 0.01}, "wall": {"height": 2.0}, "mesh": {"level": 1},
                          "effects": {"deformation_velocity": True}, "time": {"t_end": 10.0, "dt": 0.2}})
    rec, status, reason, _ = simulate(sc)
    assert status == "completed", reason
    volume = np.array(rec.volume)
    assert np.abs(volume / volume[0] - 1).max() < 2e-3
    assert rec.inclination[-1] < -180.0  # it turned past a half-turn: tumbling


def test_stability_regions_of_the_registered_schemes():
    for s, real_axis in (("euler", 2.0), ("rk2", 2.0), ("ab2", 1.0)):
        assert largest_stable_dt([-1.0, 0.0], s) == pytest.approx(real_axis, rel=1e-9)
        assert largest_stable_dt([-4.0, -0.5], s) == pytest.approx(real_axis / 4, rel=1e-9)
        assert largest_stable_dt([0.1, -1.0], s) == 0.0  # a growing mode: no stable step
    # off the axis: euler's disc |1 + z| <= 1 meets the ray of -1 + i at dt = 1
    assert largest_stable_dt([-1 + 1j], "euler") == pytest.approx(1.0, rel=1e-9)
    # Heun's along it: |1 + z + z^2/2|^2 = (1 - t)^2 (1 + t^2) = 1, t^3 - 2t^2 + 2t - 2 = 0
    root = np.roots([1.0, -2.0, 2.0, -2.0])
    assert largest_stable_dt([-1 + 1j], "rk2") == pytest.approx(root[np.isreal(root)].real[0], rel=1e-9)
    # ROS2: L-stable, R(z) -> 0 as z -> -inf, |R| <= 1 on the whole left half plane sampled
    ros2 = SCHEMES["ros2"]
    assert largest_stable_dt([-1.0, -1e6, -3 + 40j], "ros2") == np.inf
    assert ros2.amplification(-1e9) < 1e-8
    z = -np.logspace(-3, 6, 200)[:, None] * np.exp(1j * np.linspace(-1.5, 1.5, 31))[None, :]
    assert max(ros2.amplification(v) for v in z.ravel()) <= 1.0 + 1e-12
    for name, stepper in SCHEMES.items():
        assert stepper.order in (1, 2) and stepper.source, name
