"""Time-steppers: one class each, with its order, stability and source, in one registry.

A stepper advances a particle state by one step from the rates of that state (and,
for multistep schemes, those of the step before).  It talks to the model through a few
methods only (:class:`bemsweep.dynamics.ParticleModel`): ``rates(state)``,
``new_displacement(state, dt, traction_body, rate, rates)``, ``move(...)`` and, for the
linearly implicit scheme, ``relaxation_solve(dt, vector)`` and ``coordinate_displacement``.

Stability is stated once per scheme, as the amplification |R(z)| of one step on
y' = lambda y (z = lambda dt); :func:`largest_stable_dt` turns a spectrum into the
largest stable step.  The paper's split also has a lagged shape update whose error
obeys its own recursion: ``lagged_contraction`` is the largest contraction of the shape
update u -> F(u) for which the scheme keeps it stable (the run measures the contraction,
``ParticleModel.shape_contraction``, and iterates the shape to its fixed point beyond
``time.contraction_limit``).
"""

from abc import ABC, abstractmethod

import numpy as np

from bemsweep.errors import InputError

SCHEMES = {}


def register(cls):
    SCHEMES[cls.name] = cls()
    return cls


class TimeStepper(ABC):
    name = ""
    order = 0
    implicit = False  # True: stable on the elastic relaxation at any step (no step refusal)
    lagged_contraction = 1.0  # euler, rk2; ab2 by adapting its extrapolation
    source = ""

    @abstractmethod
    def amplification(self, z):
        """|R(z)| of one step on y' = lambda y, z = lambda dt."""

    @abstractmethod
    def __call__(self, model, state, rates, dt, previous):
        """(new state, relative traction imbalance removed)."""

    def contraction_of_root(self, root, shape_contraction):
        """The contraction |J| of the shape update whose lagged error grows by -``root``
        per step (an overshooting mode, J < 0), for a scheme run at ``shape_contraction``:
        the lagged error's recursion inverted.  Euler: e+ = J e."""
        return root


def _blend(a, wa, b, wb):
    return None if a is None else wa * a + wb * b


@register
class Euler(TimeStepper):
    name, order = "euler", 1
    source = "forward Euler on (c, R, u); the paper's split takes the new shape from the current traction"

    def amplification(self, z):
        return abs(1.0 + z)

    def __call__(self, model, state, rates, dt, previous):
        u, imbalance = model.new_displacement(state, dt, rates.traction_body, rates.displacement_rate, rates)
        return model.move(state, rates.velocity, rates.angular_velocity, dt, u), imbalance


#: ab2 keeps the lagged shape error shrinking by at least this factor per step
AB2_ERROR_RADIUS = 0.9


@register
class AdamsBashforth2(TimeStepper):
    """Adams-Bashforth 2 on the motion; the split's traction extrapolated to the step's end.

    The shape at t + dt wants the traction at t + dt: t_n + beta (t_n - t_n-1) with
    beta = 1 is second order, and without it a rotating body's shape lags by
    Omega dt.  The extrapolation also feeds the lagged shape error back,
    e+ = (1 + beta) J e - beta J e-: for a contraction |J| = c the worst eigenvalue is
    -c (checked over the whole circle in the tests), whose roots stay inside radius rho
    for beta <= rho (rho - c) / ((1 + rho) c).  So beta = 1 while c <= 0.29, then
    less, down to the paper's lagged update (beta = 0, stable to c = 1) from c = rho:
    :meth:`extrapolation`.  Full extrapolation alone would be stable to c = 1/3 only."""

    name, order = "ab2", 2
    source = ("Adams-Bashforth 2 (first step Euler); the split's traction extrapolated to the step's end "
              "as far as the measured contraction of the shape update allows")

    def amplification(self, z):
        return np.abs(np.roots([1.0, -(1.0 + 1.5 * z), 0.5 * z])).max()

    @staticmethod
    def extrapolation(contraction, radius=AB2_ERROR_RADIUS):
        """The weight beta in [0, 1] that keeps the lagged error's roots within ``radius``."""
        c = float(contraction) if np.isfinite(contraction) else 0.0
        if c <= 0.0:
            return 1.0
        return float(np.clip(radius * (radius - c) / ((1.0 + radius) * c), 0.0, 1.0))

    def contraction_of_root(self, root, shape_contraction):
        """mu^2 - (1 + beta) J mu + beta J = 0 at mu = -root: |J| = root^2 / ((1 + beta) root + beta)."""
        beta = self.extrapolation(shape_contraction)
        return root**2 / ((1.0 + beta) * root + beta)

    def __call__(self, model, state, rates, dt, previous):
        if previous is None:
            return SCHEMES["euler"](model, state, rates, dt, None)
        U = 1.5 * rates.velocity - 0.5 * previous.velocity
        W = 1.5 * rates.angular_velocity - 0.5 * previous.angular_velocity
        beta = self.extrapolation(model.shape_contraction)
        u, imbalance = model.new_displacement(
            state, dt, _blend(rates.traction_body, 1.0 + beta, previous.traction_body, -beta),
            _blend(rates.displacement_rate, 1.5, previous.displacement_rate, -0.5), rates)
        return model.move(state, U, W, dt, u), imbalance


@register
class Heun(TimeStepper):
    name, order = "rk2", 2
    source = "Heun (explicit trapezoid); the split's shape from the predictor's traction"

    def amplification(self, z):
        return abs(1.0 + z + 0.5 * z * z)

    def contraction_of_root(self, root, shape_contraction):
        """e+ = J^2 e (a negative root needs a complex J)."""
        return np.sqrt(root)

    def __call__(self, model, state, rates, dt, previous):
        u_pred, _ = model.new_displacement(state, dt, rates.traction_body, rates.displacement_rate, rates)
        pred = model.move(state, rates.velocity, rates.angular_velocity, dt, u_pred)
        r2 = model.rates(pred)
        U = 0.5 * (rates.velocity + r2.velocity)
        W = 0.5 * (rates.angular_velocity + r2.angular_velocity)
        u, imbalance = model.new_displacement(state, dt, r2.traction_body,
                                              _blend(rates.displacement_rate, 0.5, r2.displacement_rate, 0.5), r2)
        return model.move(state, U, W, dt, u), imbalance


#: ROS2's gamma: 1 + 1/sqrt(2) makes it L-stable
ROS2_GAMMA = 1.0 + 1.0 / np.sqrt(2.0)


@register
class Rosenbrock2(TimeStepper):
    """Linearly implicit in the elastic relaxation, explicit in the rigid motion.

    With W = I - gamma dt J, J an approximation of the relaxation Jacobian d(q_dot)/dq
    (q the solid's coordinate, ``bemsweep.solids``; :meth:`ParticleModel.relaxation_solve`):
        W k1 = f(y),  W k2 = f(y + dt k1) - 2 k1,  y+ = y + dt (3/2 k1 + 1/2 k2).
    Second order for *any* W (a W-method), so J may be frozen: it is computed once per
    run.  L-stable with the exact J; with J = J_true / s the stiff limit is
    R = 1 - 2 s / gamma + s^2 / (2 gamma^2), inside the unit disc for 0 < s < 4 gamma
    (6.8): a Jacobian that misjudges the stiffness by a factor of several keeps the step
    stable.  The rigid motion has W = I there, where the scheme is exactly Heun."""

    name, order, implicit = "ros2", 2, True
    source = ("ROS2, Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20 (1999); "
              "a W-method: order 2 for any Jacobian approximation")

    def amplification(self, z):
        a = 1.0 / (1.0 - ROS2_GAMMA * z)
        return abs(1.0 + 2.0 * z * a + 0.5 * (z * a) ** 2 - z * a * a)

    def __call__(self, model, state, rates, dt, previous):
        if rates.coordinate_rate is None:  # rigid: no stiff part, W = I
            return SCHEMES["rk2"](model, state, rates, dt, previous)
        k1 = model.relaxation_solve(dt, rates.coordinate_rate)
        stage = model.move(state, rates.velocity, rates.angular_velocity, dt,
                           state.displacement + dt * model.coordinate_displacement(k1))
        r2 = model.rates(stage)
        k2 = model.relaxation_solve(dt, r2.coordinate_rate - 2.0 * k1)
        u = state.displacement + dt * model.coordinate_displacement(1.5 * k1 + 0.5 * k2)
        U = 0.5 * (rates.velocity + r2.velocity)
        W = 0.5 * (rates.angular_velocity + r2.angular_velocity)
        return model.move(state, U, W, dt, u), r2.imbalance


def largest_stable_dt(eigenvalues, scheme="euler", tolerance=1e-8):
    """Largest dt for which every eigenvalue's z = lambda dt lies in the scheme's region
    of absolute stability.  On the negative real axis that is dt = 2/|lambda| (euler,
    rk2) and 1/|lambda| (ab2); off it, the first exit along the ray of each lambda is
    found by a scan and bisection; inf for an implicit scheme.  Eigenvalues within
    ``tolerance`` of the spectral radius of zero (the gauge modes) are ignored; a
    growing mode gives 0."""
    try:
        stepper = SCHEMES[scheme]
    except KeyError:
        raise InputError(f"time.scheme = {scheme!r}: must be one of {', '.join(SCHEMES)}") from None
    amp = stepper.amplification
    lam = np.asarray(eigenvalues, dtype=complex)
    rho = np.abs(lam).max()
    best = np.inf
    for z in lam[np.abs(lam) > tolerance * rho]:
        if z.real >= 0.0:
            return 0.0
        if stepper.implicit:
            continue
        taus = np.linspace(0.0, 4.0, 401)[1:] / abs(z)
        stable = np.array([amp(t * z) <= 1.0 + 1e-12 for t in taus])
        if stable.all():
            continue
        hi = taus[np.argmin(stable)]
        lo = hi - taus[0]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if amp(mid * z) <= 1.0 + 1e-12 else (lo, mid)
        best = min(best, lo)
    return best
