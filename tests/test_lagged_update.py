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
            assert rate == pytest.approx(c**power, rel=1e-13)  # exact: the map's power; measured 2.2e-16


def test_full_extrapolation_would_hold_only_to_one_third():
    """ab2 with its traction extrapolated in full (beta = 1): e+ = 2 J e - J e-, whose root
    reaches -1 at J = -1/3.  A zero measured contraction keeps beta = 1."""
    assert SCHEMES["ab2"].extrapolation(0.0) == 1.0
    # the Euler first step puts e1 = J e0 midway: e_n = (mu1^n + mu2^n) / 2 e0, exactly.  |mu| =
    # 0.970 (decays), 1 (J = -1/3: held, 2^(-1/100) per step), 1.026 (grows), 0.949 (J = 0.9: stable)
    for J in (-0.32, -1.0 / 3.0, -0.345, 0.9):
        mu = np.roots([1.0, -2.0 * J, J])
        exact = abs(np.sum(mu**100) / 2) ** 0.01
        assert abs(growth_per_step("ab2", [[J]]) / exact - 1) < 1e-13, J  # measured 2.2e-16, round-off


def recursion_growth(J, beta, steps=100):
    """growth_per_step's answer from the recursion e+ = (1 + beta) J e - beta J e- alone,
    after the Euler first step e1 = J e0."""
    e0 = np.linspace(1.0, 2.0, len(J))
    previous, e = e0, J @ e0
    for _ in range(steps - 1):
        previous, e = e, (1 + beta) * (J @ e) - beta * (J @ previous)
    return (np.linalg.norm(e) / np.linalg.norm(e0)) ** (1.0 / steps)


def test_ab2_adapts_its_extrapolation_and_stays_stable_to_contraction_1():
    """With beta from the measured contraction c, the lagged error shrinks by max(rho, c)
    per step or faster, for an eigenvalue anywhere on the circle |lambda| = c (rho = 0.9):
    the roots of mu^2 - (1 + beta) lambda mu + beta lambda = 0 over the whole circle, and
    the real stepper follows that recursion on rotation blocks.  beta = 1 (second order)
    up to c = 0.289."""
    ab2 = SCHEMES["ab2"]
    assert ab2.lagged_contraction == 1.0
    rho = AB2_ERROR_RADIUS
    assert ab2.extrapolation(0.28) == 1.0
    # the largest beta whose root at lambda = -c is -rho: rho (rho - c) / ((1 + rho) c)
    assert abs(ab2.extrapolation(0.3) - 0.9 * 0.6 / (1.9 * 0.3)) < 1e-15  # measured 2.2e-16, round-off
    assert ab2.extrapolation(rho) == 0.0 and ab2.extrapolation(1.5) == 0.0
    for c in np.linspace(0.05, 0.99, 48):
        beta = ab2.extrapolation(c)
        radius = max(np.abs(np.roots([1.0, -(1 + beta) * lam, beta * lam])).max()
                     for lam in c * np.exp(1j * np.linspace(0.0, np.pi, 181)))
        assert radius <= max(rho, c) + 1e-13, (c, beta, radius)
        # the worst eigenvalue is -c: there |mu| = c + sqrt(c^2 + c) at beta = 1, else max(rho, c)
        # (beta is as large as the radius allows; beta = 0 from c = rho: e+ = J e)
        expected = c + np.sqrt(c * c + c) if beta == 1.0 else max(rho, c)
        assert abs(radius - expected) < 1e-13, (c, beta, radius)  # measured 4.4e-16, round-off
    for c in (0.2, 0.5, 0.8, 0.97):
        for phi in (0.0, 2.0, np.pi):
            block = rotation_block(c, phi)
            growth = growth_per_step("ab2", block, shape_contraction=c)
            # exact: the stepper's lagged error is the recursion's; measured 0 (the same arithmetic)
            assert abs(growth / recursion_growth(block, ab2.extrapolation(c)) - 1) < 1e-13, (c, phi)


def test_anderson_converges_where_plain_iteration_diverges():
    """x = A x + b, 40 unknowns, with three overshooting modes (eigenvalues -3, -1.5,
    -1.1: plain iteration grows by 3 per step), a slow one (0.9) and the rest within
    +-0.3, like the shape update's few dominant modes: Anderson's mixing (depth 5) reaches
    the solution of (I - A) x = b, its residual to a relative 1e-8, in 28 maps."""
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
    # regression values (this code, 2026-12, 2-core VM): error 4.6e-8 (the residual's 1e-8
    # times up to ||(I - A)^-1|| = 10), 28 maps
    assert 4.2e-8 < np.abs(x - exact).max() / scale < 5.0e-8
    assert 27 <= k <= 29, k
    plain = np.zeros(40)
    for _ in range(k):
        plain = A @ plain + b
    # plain - exact = -A^k exact: the -3 mode alone, grown 3^k = 2e13 (the -1.5 one adds 2^-2k)
    grown = np.linalg.norm(plain - exact) / (3.0**k * abs(Q[:, 0] @ exact))
    assert abs(grown - 1) < 1e-13  # measured 2.9e-15, round-off


def run(tables):
    sc = scene_from_dict(tables)
    rec, status, reason, _ = simulate(sc)
    return make_trajectory(rec, sc, status, reason)


def test_default_numerics_run_the_thin_prolate_that_ab2_used_to_stop():
    """The issue's case at level 1: prolate r = 0.4, Ca = 0.1, h = 3, gammadot dt = 0.04.
    The lagged update contracts by up to 0.76 here (measured), where full extrapolation
    stopped at 1/3; with default numerics it tumbles.  Its period converges at order ~1.7
    where beta has fallen (9.7457 / 9.7263 / 9.7204 at dt 0.04 / 0.02 / 0.01: limit
    9.718), 0.28% off at dt 0.04, as rk2 there (9.7467, 0.29%) at 1.6x the time."""
    tables = {"particle": {"shape": "prolate", "aspect_ratio": 0.4}, "flow": {"capillary_number": 0.1},
              "wall": {"height": 3.0}, "mesh": {"level": 1}, "time": {"t_end": 40.0, "dt": 0.04}}
    tr = run(tables)
    assert tr.attrs["status"] == "completed", tr.attrs["reason"]
    contraction = tr.contraction.values
    # past 1/3: beta fell, no fixed-point iteration needed.  Regression values (this code,
    # level 1, 2026-12, 2-core VM): largest contraction 0.7577, period 9.74568 (+0.285%)
    assert 0.754 < np.nanmax(contraction) < 0.762
    assert np.all(tr.shape_iterations.values == 0)
    c = classify_regime(tr)
    assert c.regime == "tumbling"
    assert c.period == pytest.approx(9.7457, rel=1e-4)


def test_past_the_contraction_limit_the_step_iterates_the_shape_to_its_fixed_point():
    """A lowered time.contraction_limit sends every step past it to the Anderson-iterated
    fixed point: the run completes and equals one that iterates every step (the same
    iteration from the same start), where the plain lagged update lags by Omega dt, Omega
    the particle's rotation rate (0.482 at h = 2, not the vorticity's 1/2)."""
    base = {"flow": {"capillary_number": 0.05}, "wall": {"height": 2.0}, "mesh": {"level": 1},
            "time": {"t_end": 1.0, "dt": 0.1, "scheme": "euler", "contraction_every": 1}}
    past = run({**base, "time": {**base["time"], "contraction_limit": 0.01}})
    every = run({**base, "time": {**base["time"], "fixed_point_iterations": FALLBACK_ITERATIONS}})
    lagged = run(base)
    assert past.attrs["status"] == every.attrs["status"] == lagged.attrs["status"] == "completed"
    iterations = past.shape_iterations.values[1:]
    assert np.all((iterations >= 3) & (iterations <= 5)), iterations  # regression value: 4 every step
    assert np.all(lagged.shape_iterations.values == 0)
    assert np.all(np.isfinite(past.contraction.values[:-1]))  # still measured and reported
    theta_past, theta_every = past.inclination.values, every.inclination.values
    assert np.abs(theta_past - theta_every).max() < 1e-10  # measured 2.2e-12 degree (0 at the end)
    lag = theta_every[-1] - lagged.inclination.values[-1]
    omega = every.angular_velocity.values[-1, 1]
    assert lag == pytest.approx(np.degrees(omega * 0.1), rel=1.2e-2)  # measured -7.3e-3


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
        growth = [watch.growth(motion[k] + error[k] * np.array([1.0, -1.0, 0.5])) for k in range(60)]
        return {k: g for k, g in enumerate(growth) if g}

    inflecting = np.stack([np.sin(2.0 * t), 0.0 * t, 0.0 * t], axis=1)  # one flip, growing: a one-flip rule alarms
    assert alarms(0.0, inflecting) == {}
    assert alarms(0.0) == {}
    assert alarms(-0.8) == {}
    found = alarms(-1.2)
    # by construction: the error's second difference (3.4 |e| along the 1.5-long direction) is
    # 0.92, 1.10, 1.32 of the smooth one's (1.56e-3) centred on steps 30, 31, 32, the three the
    # watch holds at step 33: the first with two sign flips running, then every step
    assert list(found) == list(range(33, 60)), found
    # the growth reported is the error's ratio, less the smooth part's share: measured -1.3e-3 at the end
    assert abs(found[59] / 1.2 - 1) < 2e-3


def test_a_contraction_that_outgrows_its_measurement_is_caught():
    """Prolate r = 0.5 at Ca = 0.2, h = 3 (the paper's second row): while it tumbles the
    contraction swings between 0.1 and 0.8 within a period.  Measured only every 10 steps,
    ab2's beta fell behind it at t = 4 and the volume jumped by +59% (measured, level 1);
    the watch measures when the error starts to grow, and the volume keeps the linear
    model's own -14% ... 0."""
    tr = run({"particle": {"shape": "prolate", "aspect_ratio": 0.5}, "flow": {"capillary_number": 0.2},
              "wall": {"height": 3.0}, "mesh": {"level": 1},
              "time": {"t_end": 8.0, "dt": 0.05, "volume_tolerance": 0.9}})
    assert tr.attrs["status"] == "completed"
    dv = tr.volume.values / tr.volume.values[0] - 1
    # regression values (this code, level 1, 2026-12, 2-core VM): dV/V -0.1403 ... +2.2e-4;
    # contraction measured 24 times, 16 every 10th step and 8 where the watch alarmed
    assert -0.1410 < dv.min() < -0.1396 and 1.5e-4 < dv[1:].max() < 3e-4
    measured = np.isfinite(tr.contraction.values).sum()
    assert 22 <= measured <= 26, measured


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
            assert stepper.contraction_of_root(mu, run_at) == pytest.approx(c, rel=1e-13)  # measured 4.4e-16
