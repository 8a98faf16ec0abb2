"""Regime classification of a trajectory (``docs/theory.md`` section 5), as a registry.

A classifier takes a trajectory dataset and options and returns a
:class:`Classification`.  ``classify_regime`` picks one by name; register a new one with
``@register_classifier("name")`` and the test-suite runs it on the reference cases.
"""

from dataclasses import asdict, dataclass, replace

import numpy as np

from bemsweep.errors import InputError

REGIMES = ("unclassified", "tank_treading", "tumbling", "trembling")
#: below this Taylor deformation the shape is a sphere to round-off and its inclination noise
SPHERE_DEFORMATION = 1e-9
CLASSIFIERS = {}


def register_classifier(name):
    def deco(fun):
        CLASSIFIERS[name] = fun
        return fun

    return deco


@dataclass(frozen=True)
class Classification:
    regime: str
    period: float  # time for theta and D to repeat (a tumble: a 180 degree turn); NaN if steady
    inclination_mean: float  # degrees; NaN while tumbling
    inclination_amplitude: float  # half the peak-to-peak range, degrees
    deformation_mean: float
    deformation_amplitude: float
    periods_observed: float
    confidence: float  # 0..1: regularity of the repeats the period rests on
    reason: str = ""
    height_drift: float = np.nan  # mean d(z_c)/dt over the judged window: lift (> 0) or approach
    period_spread: float = np.nan  # relative spread (max - min) / mean of the last ``repeats`` intervals
    # the inclination's range after the transient, degrees (trembling and steady; NaN while tumbling):
    # its middle, not inclination_mean (a time mean), is the centre of a trembling oscillation
    inclination_least: float = np.nan
    inclination_largest: float = np.nan

    @property
    def regime_code(self):
        return REGIMES.index(self.regime)

    def as_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class ClassifierOptions:
    transient: float = 0.25  # fraction of the run dropped before judging
    steady_tolerance: float = 0.5  # degrees: a smaller inclination amplitude is steady
    deformation_tolerance: float = 0.01  # relative D amplitude that counts as steady
    min_periods: float = 1.0  # repeats needed before a period is reported
    # a run that stops once decided (time.stop_when_decided) needs its last ``repeats``
    # intervals (half turns, or oscillations) to agree to ``period_tolerance``, or a steady
    # state held for ``steady_span`` (1/gammadot)
    repeats: int = 2
    period_tolerance: float = 1e-2
    steady_span: float = 10.0

    def __post_init__(self):
        if not 0.0 <= self.transient < 1.0:
            raise InputError(f"classify.transient = {self.transient!r}: must be in [0, 1)")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int) or self.repeats < 1:
            raise InputError(f"classify.repeats = {self.repeats!r}: must be an integer >= 1")
        for key in ("steady_tolerance", "deformation_tolerance", "min_periods", "period_tolerance", "steady_span"):
            if not getattr(self, key) > 0:
                raise InputError(f"classify.{key} = {getattr(self, key)!r}: must be > 0")


def _unclassified(reason, theta=None, D=None):
    """No regime; the statistics of what there is, if anything."""
    def stats(v):
        v = np.asarray(v if v is not None else [], dtype=float)
        v = v[np.isfinite(v)]
        return (float(v.mean()), float(np.ptp(v) / 2)) if v.size else (np.nan, np.nan)

    return Classification("unclassified", np.nan, *stats(theta), *stats(D), 0.0, 0.0, reason)


def _upward_crossings(t, y):
    """Times where y crosses zero upward, linearly interpolated."""
    i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def _regularity(intervals):
    if len(intervals) < 2:
        return 0.5
    return float(np.clip(1.0 - np.std(intervals) / np.mean(intervals), 0.0, 1.0))


def _spread(intervals, n):
    """(max - min) / mean of the last ``n`` intervals; NaN with fewer."""
    if len(intervals) < n:
        return np.nan
    last = np.asarray(intervals[-n:])
    return float(np.ptp(last) / np.mean(last))


@register_classifier("inclination")
def classify_by_inclination(ds, options):
    """Judge from the unwrapped inclination theta(t) and the Taylor deformation D(t)."""
    status = ds.attrs.get("status", "completed")
    if status != "completed":
        return _unclassified(f"run {status}: {ds.attrs.get('reason', '')}".strip())
    t = ds["time"].values
    if len(t) < 20 or t[-1] <= 0:
        return _unclassified(f"too short: {len(t)} samples")
    keep = t >= t[0] + options.transient * (t[-1] - t[0])
    t, theta, D = t[keep], ds["inclination"].values[keep], ds["taylor_deformation"].values[keep]
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(D))):
        return _unclassified("non-finite inclination or deformation", theta, D)
    if np.all(D < SPHERE_DEFORMATION):  # a rigid sphere: a steady shape whose axes are round-off
        return Classification("tank_treading", np.nan, np.nan, np.nan, float(D.mean()), float(np.ptp(D) / 2),
                              np.nan, 1.0, "a sphere to round-off (D < 1e-9): steady, with no inclination")
    turn = theta[-1] - theta[0]
    d_mean, d_amp = float(D.mean()), float(np.ptp(D) / 2)
    rate = np.diff(theta)
    if abs(turn) >= 180.0:
        s = np.sign(turn) * theta  # increasing while it tumbles
        backwards = np.max(np.maximum.accumulate(s) - s)
        if backwards > options.steady_tolerance:
            return _unclassified(f"inclination turned through 180 degrees but went {backwards:.2g} degrees "
                                 "back on the way: not a monotonic tumble", theta, D)
        # the times of successive half turns give the period and its regularity
        levels = s[0] + 180.0 * np.arange(int((s[-1] - s[0]) // 180.0) + 1)
        marks = np.interp(levels, np.maximum.accumulate(s), t)  # interp needs increasing x
        period = float(np.mean(np.diff(marks)))
        return Classification("tumbling", period, np.nan, 90.0, d_mean, d_amp, abs(turn) / 180.0,
                              _regularity(np.diff(marks)), period_spread=_spread(np.diff(marks), options.repeats))
    if abs(turn) > 90.0 and np.all(np.sign(rate) == np.sign(turn)):
        return _unclassified(f"too short: the axis turned {abs(turn):.0f} degrees monotonically, not yet 180", theta, D)
    th_mean, th_amp = float(theta.mean()), float(np.ptp(theta) / 2)
    half = len(t) // 2
    late_amp = np.ptp(theta[half:]) / 2
    steady = late_amp < options.steady_tolerance and np.ptp(D[half:]) / 2 <= options.deformation_tolerance * max(d_mean, 1e-12)
    if steady:
        return Classification("tank_treading", np.nan, float(theta[half:].mean()), float(late_amp),
                              float(D[half:].mean()), float(np.ptp(D[half:]) / 2), np.nan, 1.0,
                              inclination_least=float(theta[half:].min()), inclination_largest=float(theta[half:].max()))
    ups = _upward_crossings(t, theta - th_mean)
    if len(ups) < options.min_periods + 1:
        return _unclassified(f"too short: {max(len(ups) - 1, 0)} oscillation periods of theta observed", theta, D)
    if np.ptp(theta[:half]) > 4.0 * np.ptp(theta[half:]):
        return _unclassified("not converged: the oscillation is still decaying", theta, D)
    intervals = np.diff(ups)
    return Classification("trembling", float(intervals.mean()), th_mean, th_amp, d_mean, d_amp,
                          float(len(intervals)), _regularity(intervals),
                          period_spread=_spread(intervals, options.repeats),
                          inclination_least=float(theta.min()), inclination_largest=float(theta.max()))


def period_means(t, y, period, start):
    """Means of ``y`` (uniform samples at times ``t``) over the whole periods that fit
    after ``start``, and the mid time of each."""
    n = int((t[-1] - start) // period) if np.isfinite(period) and period > 0 else 0
    means, mids = [], []
    for k in range(n):
        window = (t >= start + k * period) & (t < start + (k + 1) * period)
        means.append(y[window].mean(axis=0))
        mids.append(start + (k + 0.5) * period)
    return np.array(means), np.array(mids)


def height_drift(ds, transient, period=np.nan):
    """Mean vertical velocity of the centroid after the transient (NaN if not recorded):
    the slope of the per-period mean heights when the motion repeats (end points would
    carry the oscillation within a period), else the least-squares slope."""
    if "centroid" not in ds or ds["time"].size < 2:
        return np.nan
    t = ds["time"].values
    start = t[0] + transient * (t[-1] - t[0])
    z = ds["centroid"].values[:, 2]
    means, mids = period_means(t, z, period, start)
    if len(means) >= 2:
        return float(np.polyfit(mids, means, 1)[0])
    keep = t >= start
    return float(np.polyfit(t[keep], z[keep], 1)[0]) if keep.sum() > 1 else np.nan


def classify_regime(ds, method="inclination", **options):
    """Classify a trajectory dataset; ``options`` are :class:`ClassifierOptions` fields."""
    if method not in CLASSIFIERS:
        raise InputError(f"classify.method = {method!r}: must be one of {', '.join(CLASSIFIERS)}")
    opts = ClassifierOptions(**options)
    result = CLASSIFIERS[method](ds, opts)
    return replace(result, height_drift=height_drift(ds, opts.transient, result.period))


def decision(c, span, options=ClassifierOptions()):
    """Why the run so far decides its regime ("" while it does not), from its
    classification ``c`` and the length ``span`` (1/gammadot) of the run: the same
    classification as at any later time, and the period measured to
    ``options.period_tolerance`` (a steady state: held for ``options.steady_span``)."""
    if c.regime == "tank_treading":
        held = (1.0 - options.transient) * span / 2.0  # the late half of the judged window
        return f"steady for {held:.3g}/gammadot" if held >= options.steady_span else ""
    if c.regime in ("tumbling", "trembling") and c.period_spread <= options.period_tolerance:
        what = "half turns" if c.regime == "tumbling" else "oscillations"
        return f"{options.repeats} {what} agree to {c.period_spread:.1e}"
    return ""
