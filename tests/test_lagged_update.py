"""The paper's lagged shape update: each scheme's contraction bound, ab2's adaptive
extrapolation, the Anderson-accelerated fixed point past the bound, and the runs that
used to stop (docs/theory.md section 1)."""

import numpy as np
import pytest

from bemsweep.classify import classify_regime
from bemsweep.dynamics import FALLBACK_ITERATIONS, GrowingLagWatch, Rates, State, simulate
from bemsweep.fixed_point import Anderson
from bemsweep.scene import scene_from_dict
from bemsweep.timesteppers import AB2_ERROR_RADIUS, SCHEMES
from bemsweep.trajectory import make_trajectory


class LinearShapeMap:
    """A model whose shape update is u -> J u exactly (fixed point 0), with no motion: the
    schemes' lagged error recursions on their own, through the real stepper code."""

    def __init__(self, J, shape_contraction=0.0):
        self.J = np.atleast_2d(J)
        self.shape_contraction = shape_contraction

    def rates(self, state):
        return Rates(np.zeros(3), np.zeros(3), self.J @ state.displacement, None)

    def new_displacement(self, state, dt, traction_body, rate, rates):
        return traction_body, 0.0  # the "elastic response" is the identity

    def move(self, state, velocity, angular_velocity, dt, displacement):
        return State(state.time + dt, state.centroid, state.rotation, displacement)


def growth_per_step(scheme, J, shape_contraction=0.0, steps=100):
    model = LinearShapeMap(J, shape_contraction)
    n = len(model.J)
    state = State(0.0, np.zeros(3), np.eye(3), np.linspace(1.0, 2.0, n))
    previous = None
    for _ in range(steps):
        rates = model.rates(state)
        state, _ = SCHEMES[scheme](model, state, rates, 0.1, previous)
        previous = rates
    return (np.linalg.norm(state.displacement) / np.linalg.norm(np.linspace(1.0, 2.0, n))) ** (1.0 / steps)


def rotation_block(c, phi):
    """A real 2x2 map with the eigenvalues c exp(+-i phi)."""
    return c * np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])


@pytest.mark.parametrize("scheme", ["euler", "rk2"])
def test_euler_and_rk2_lagged_updates_are_stable_to_contraction_1(scheme):
    """e+ = J e (euler) and J^2 e (rk2: the shape from the predictor's traction)."""
    assert SCHEMES[scheme].lagged_contraction == 1.0
    power = {"euler": 1, "rk2": 2}[scheme]
    for c in (0.5, 0.95, 1.05):
        for phi in (0.0, 1.0, np.pi):
            rate = growth_per_step(scheme, rotation_block(c, phi))
            assert rate == pytest.approx(c**power, rel=1e-9)  # exact: the error is the map's power


def test_full_extrapolation_would_hold_only_to_one_third():
    """ab2 with its traction extrapolated in full (beta = 1): e+ = 2 J e - J e-, whose root
    reaches -1 at J = -1/3.  A zero measured contraction keeps beta = 1."""
    assert SCHEMES["ab2"].extrapolation(0.0) == 1.0
    assert growth_per_step("ab2", [[-0.32]]) < 0.99
    assert growth_per_step("ab2", [[-0.345]]) > 1.01
    assert growth_per_step("ab2", [[0.9]]) < 1.0  # positive eigenvalues stay stable to 1


def test_ab2_adapts_its_extrapolation_and_stays_stable_to_contraction_1():
    """With beta from the measured contraction c, the lagged error shrinks by max(rho, c)
    per step or faster, for an eigenvalue anywhere on the circle |lambda| = c (rho = 0.9):
    the roots of mu^2 - (1 + beta) lambda mu + beta lambda = 0 over the whole circle, and
    the real stepper on rotation blocks.  beta = 1 (second order) up to c = 0.289."""
    ab2 = SCHEMES["ab2"]
    assert ab2.lagged_contraction == 1.0
    rho = AB2_ERROR_RADIUS
    assert ab2.extrapolation(0.28) == 1.0 and 0.9 < ab2.extrapolation(0.3) < 1.0
    assert ab2.extrapolation(rho) == 0.0 and ab2.extrapolation(1.5) == 0.0
    for c in np.linspace(0.05, 0.99, 48):
        beta = ab2.extrapolation(c)
        radius = max(np.abs(np.roots([1.0, -(1 + beta) * lam, beta * lam])).max()
                     for lam in c * np.exp(1j * np.linspace(0.0, np.pi, 181)))
        assert radius <= max(rho, c) + 1e-9, (c, beta, radius)
        if c < rho:  # the bound is reached at lambda = -c: beta is as large as the radius allows
            assert radius == pytest.approx(rho, abs=1e-9) or beta == 1.0
    for c in (0.2, 0.5, 0.8, 0.97):
        for phi in (0.0, 2.0, np.pi):
            assert growth_per_step("ab2", rotation_block(c, phi), shape_contraction=c) <= max(rho, c) + 1e-3


def test_anderson_converges_where_plain_iteration_diverges():
    """x = A x + b, 40 unknowns, with three overshooting modes (eigenvalues -3, -1.5,
    -1.1: plain iteration grows by 3 per step), a slow one (0.9) and the rest within
    +-0.3, like the shape update's few dominant modes: Anderson's mixing (depth 5) reaches
    the solution of (I - A) x = b to a relative 1e-8 in 28 maps (measured; asserted <= 35)."""
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.standard_normal((40, 40)))
    A = Q @ np.diag(np.r_[-3.0, -1.5, -1.1, 0.9, np.linspace(-0.3, 0.3, 36)]) @ Q.T
    b = rng.standard_normal(40)
    exact = np.linalg.solve(np.eye(40) - A, b)
    scale = np.abs(exact).max()
    mixing, x = Anderson(), np.zeros(40)
    for k in range(100):
        fx = A @ x + b
        if np.abs(fx - x).max() < 1e-8 * scale:
            break
        x = mixing.step(x, fx)
    assert 1e-10 < np.abs(x - exact).max() / scale < 1e-7  # measured 4.6e-8
    assert 20 <= k <= 35, k
    plain = np.zeros(40)
    for _ in range(k):
        plain = A @ plain + b
    assert np.abs(plain - exact).max() > 1e3 * scale  # diverged


def run(tables):
    sc = scene_from_dict(tables)
    rec, status, reason, _ = simulate(sc)
    return make_trajectory(rec, sc, status, reason)


def test_default_numerics_run_the_thin_prolate_that_ab2_used_to_stop():
    """The issue's case at level 1: prolate r = 0.4, Ca = 0.1, h = 3, gammadot dt = 0.04.
    The lagged update contracts by up to 0.78 here (measured), where full extrapolation
    stopped at 1/3; with default numerics it tumbles.  Its period converges at order ~1.7
    where beta has fallen (9.7457 / 9.7263 / 9.7204 at dt 0.04 / 0.02 / 0.01: limit
    9.718), 0.28% off at dt 0.04, as rk2 there (9.7467, 0.29%) at 1.6x the time."""
    tables = {"particle": {"shape": "prolate", "aspect_ratio": 0.4}, "flow": {"capillary_number": 0.1},
              "wall": {"height": 3.0}, "mesh": {"level": 1}, "time": {"t_end": 40.0, "dt": 0.04}}
    tr = run(tables)
    assert tr.attrs["status"] == "completed", tr.attrs["reason"]
    contraction = tr.contraction.values
    assert 0.7 < np.nanmax(contraction) < 0.85  # past 1/3: beta fell, no fixed-point iteration needed
    assert np.all(tr.shape_iterations.values == 0)
    c = classify_regime(tr)
    assert c.regime == "tumbling"
    assert 0.002 < c.period / 9.718 - 1 < 0.0035


def test_past_the_contraction_limit_the_step_iterates_the_shape_to_its_fixed_point():
    """A lowered time.contraction_limit sends every step past it to the Anderson-iterated
    fixed point: the run completes and equals one that iterates every step (to the
    fixed-point tolerance 1e-6 of u, which moves theta by under 1e-4 degree), where the
    plain lagged update lags by Omega dt."""
    base = {"flow": {"capillary_number": 0.05}, "wall": {"height": 2.0}, "mesh": {"level": 1},
            "time": {"t_end": 1.0, "dt": 0.1, "scheme": "euler", "contraction_every": 1}}
    past = run({**base, "time": {**base["time"], "contraction_limit": 0.01}})
    every = run({**base, "time": {**base["time"], "fixed_point_iterations": FALLBACK_ITERATIONS}})
    lagged = run(base)
    assert past.attrs["status"] == every.attrs["status"] == lagged.attrs["status"] == "completed"
    iterations = past.shape_iterations.values[1:]
    assert np.all((iterations >= 2) & (iterations <= 6)), iterations  # measured 3-4 per step
    assert np.all(lagged.shape_iterations.values == 0)
    assert np.all(np.isfinite(past.contraction.values[:-1]))  # still measured and reported
    theta_past, theta_every = past.inclination.values[-1], every.inclination.values[-1]
    assert abs(theta_past - theta_every) < 1e-3
    lag = theta_every - lagged.inclination.values[-1]
    assert lag == pytest.approx(np.degrees(0.5 * 0.1), rel=0.1)  # Omega dt, removed by the iteration


def test_the_watch_alarms_on_a_growing_overshoot_only():
    """Smooth motion keeps the second difference's sign (an inflection flips it once); an
    error of ratio -1.2 per step on top of it flips it every step and grows: alarm within a
    few steps of the error passing the smooth part, then every step; a decaying one (-0.8)
    stays quiet, and so does an inflection (sin 2t at t = pi/2)."""
    t = np.arange(60) * 0.05
    smooth = np.stack([np.sin(0.5 * t), 0.3 * t**2, np.cos(0.2 * t)], axis=1)

    def alarms(ratio, motion=smooth):
        watch = GrowingLagWatch()
        error = 1e-6 * ratio ** np.arange(60)
        return [k for k in range(60) if watch.growth(motion[k] + error[k] * np.array([1.0, -1.0, 0.5]))]

    inflecting = np.stack([np.sin(2.0 * t), 0.0 * t, 0.0 * t], axis=1)  # one flip, growing: a one-flip rule alarms
    assert alarms(0.0, inflecting) == []
    assert alarms(0.0) == []
    assert alarms(-0.8) == []
    found = alarms(-1.2)
    # the error's second difference (3.4 |e| along the 1.5-long direction) passes the smooth one (1.5e-3) at step 31
    assert 28 <= found[0] <= 36, found  # measured: 33, then every step
    assert found[-10:] == list(range(50, 60))


def test_a_contraction_that_outgrows_its_measurement_is_caught():
    """Prolate r = 0.5 at Ca = 0.2, h = 3 (the paper's second row): while it tumbles the
    contraction swings between 0.1 and 0.8 within a period.  Measured only every 10 steps,
    ab2's beta fell behind it at t = 4 and the volume jumped by +59% (measured, level 1);
    the watch measures when the error starts to grow, and the volume keeps the linear
    model's own -14% ... 0 (measured -0.140 ... +0.001)."""
    tr = run({"particle": {"shape": "prolate", "aspect_ratio": 0.5}, "flow": {"capillary_number": 0.2},
              "wall": {"height": 3.0}, "mesh": {"level": 1},
              "time": {"t_end": 8.0, "dt": 0.05, "volume_tolerance": 0.9}})
    assert tr.attrs["status"] == "completed"
    dv = tr.volume.values / tr.volume.values[0] - 1
    assert -0.15 < dv.min() < -0.13 and dv.max() < 0.01
    measured = np.isfinite(tr.contraction.values).sum()
    assert 17 < measured < 80  # more than every 10th step (16), far fewer than every step: 31 measured


@pytest.mark.parametrize("scheme", ["euler", "ab2"])
def test_the_contraction_of_a_growing_root_inverts_the_recursion(scheme):
    """For J = -c the lagged error's negative root -mu, fed back through
    contraction_of_root, gives c again (exact identity), at every beta ab2 may run at."""
    stepper = SCHEMES[scheme]
    for run_at in (0.0, 0.3, 0.5, 0.8):
        beta = stepper.extrapolation(run_at) if scheme == "ab2" else 0.0
        for c in (0.2, 0.4, 0.7, 0.95):
            roots = np.roots([1.0, (1 + beta) * c, -beta * c])  # mu^2 - (1 + beta) J mu + beta J, J = -c
            mu = -roots.real.min()  # the negative root's size
            assert stepper.contraction_of_root(mu, run_at) == pytest.approx(c, rel=1e-12)
