"""Regime classification of a trajectory (``docs/theory.md`` section 5).

The orbit comes first (:func:`judge_orbit`): the body's symmetry axis, recorded in 3-D,
either settles in the shear plane, along the vorticity (``rolling``), on a closed orbit
off the plane (``kayaking``), or is still drifting between them (unclassified, with where
it is and how fast it moves).  Only an axis settled in the shear plane is judged from the
x-z section, by an in-plane classifier of a registry: ``classify_regime`` picks one by
name; register a new one with ``@register_classifier("name")`` and the test-suite runs it
on the reference cases.  The regimes themselves are ``bemsweep.regimes``.
"""

import tomllib
from dataclasses import asdict, dataclass, replace

import numpy as np

from bemsweep.errors import InputError
from bemsweep.regimes import NAMES as REGIMES
from bemsweep.regimes import REGIMES as REGIME_ENTRIES
from bemsweep.scene import scene_from_dict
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
    # the 3-D orbit over the judged window: the symmetry axis's angle to the vorticity (degrees;
    # 90 in the shear plane), the drift of its per-orbit means (degree gammadot, > 0 toward the
    # plane) and when the axis settled (1/gammadot from the start; NaN: not settled or not recorded)
    vorticity_angle_mean: float = np.nan
    vorticity_angle_least: float = np.nan
    vorticity_angle_largest: float = np.nan
    axis_drift: float = np.nan
    settle_time: float = np.nan

    @property
    def regime_code(self):
        return REGIME_ENTRIES[self.regime].code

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
    # the 3-D orbit: an axis within axis_tolerance (degrees) of the shear plane (or of the
    # vorticity) for steady_span is settled there; an orbit between them whose mean angle
    # moves slower than drift_tolerance (degree gammadot) is settled (kayaking)
    axis_tolerance: float = 1.0
    drift_tolerance: float = 1e-2

    def __post_init__(self):
        if not 0.0 <= self.transient < 1.0:
            raise InputError(f"classify.transient = {self.transient!r}: must be in [0, 1)")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int) or self.repeats < 1:
            raise InputError(f"classify.repeats = {self.repeats!r}: must be an integer >= 1")
        for key in ("steady_tolerance", "deformation_tolerance", "min_periods", "period_tolerance", "steady_span",
                    "axis_tolerance", "drift_tolerance"):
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
    """Means of ``y`` (samples at times ``t``; any trailing shape) over the whole periods
    that fit after ``start``, and the mid time of each: the trapezoid rule's integral
    between the period's ends (interpolated between samples, so a window that ends between
    samples takes no sample's weight whole: a periodic ``y`` gives equal means to O(dt^2))."""
    n = int((t[-1] - start) // period) if np.isfinite(period) and period > 0 else 0
    if n <= 0:
        return np.array([]), np.array([])
    first = max(int(np.searchsorted(t, start)) - 1, 0)  # (an earlier NaN would spoil the running sum)
    t = t[first:]
    flat = np.asarray(y, dtype=float)[first:].reshape(len(t), -1)
    running = np.vstack([np.zeros(flat.shape[1]),
                         np.cumsum(0.5 * (flat[1:] + flat[:-1]) * np.diff(t)[:, None], axis=0)])
    edges = start + period * np.arange(n + 1)
    at = np.column_stack([np.interp(edges, t, running[:, j]) for j in range(flat.shape[1])])
    means = (np.diff(at, axis=0) / period).reshape((n, *np.shape(y)[1:]))
    return means, edges[:-1] + 0.5 * period


def height_drift(ds, start, period=np.nan):
    """Mean vertical velocity of the centroid after ``start`` (NaN if not recorded): the
    slope of the per-period mean heights when the motion repeats (end points would carry
    the oscillation within a period), else the least-squares slope."""
    if "centroid" not in ds or ds["time"].size < 2:
        return np.nan
    t = ds["time"].values
    z = ds["centroid"].values[:, 2]
    means, mids = period_means(t, z, period, start)
    if len(means) >= 2:
        return float(np.polyfit(mids, means, 1)[0])
    keep = t >= start
    return float(np.polyfit(t[keep], z[keep], 1)[0]) if keep.sum() > 1 else np.nan


#: what the classifier reads of a trajectory (the run-time decision builds these from its record)
JUDGED = ("inclination", "taylor_deformation", "vorticity_angle", "orbit_constant")


def classify_regime(ds, method="inclination", **options):
    """Classify a trajectory dataset; ``options`` are :class:`ClassifierOptions` fields."""
    if method not in CLASSIFIERS:
        raise InputError(f"classify.method = {method!r}: must be one of {', '.join(CLASSIFIERS)}")
    opts = ClassifierOptions(**options)
    result = judge_orbit(ds, opts, CLASSIFIERS[method])
    return replace(result, height_drift=height_drift(ds, judged_start(ds, result, opts.transient), result.period))


def judged_start(ds, c, transient):
    """Where the judged window of ``c`` begins: past the transient of the part of the run
    after the orbit settled (the whole run where it started settled)."""
    t = ds["time"].values
    if not t.size:  # an error record
        return np.nan
    settled = t[0] + (c.settle_time if np.isfinite(c.settle_time) else 0.0)
    return settled + transient * (t[-1] - settled)


def decision(c, span, options=ClassifierOptions()):
    """Why the run so far decides its regime ("" while it does not), from its
    classification ``c`` and the length ``span`` (1/gammadot) of the run: the same
    classification as at any later time (bemsweep.regimes: a period measured to
    ``options.period_tolerance``, a steady state held for ``options.steady_span`` since
    the orbit settled)."""
    settled = span - (c.settle_time if np.isfinite(c.settle_time) else 0.0)
    return REGIME_ENTRIES[c.regime].decide(c, settled, options)


# ---- the 3-D orbit ------------------------------------------------------------------------

def _started_in_plane(ds):
    """Whether the record's scene starts with the axis in the shear plane (a record or a
    dataset without a readable scene is taken to)."""
    try:
        return scene_from_dict(tomllib.loads(ds.attrs["scene"])).particle.starts_in_shear_plane
    except (KeyError, TypeError, ValueError, InputError):
        return True


def _settled(t, near, span):
    """The time from which every sample is ``near`` (a boolean per sample) to the end, if
    that holds from the start or for at least ``span``; else None."""
    if not near[-1]:
        return None
    off = np.flatnonzero(~near)
    start = t[off[-1] + 1] if off.size else t[0]
    return start if start == t[0] or t[-1] - start >= span else None


def _orbit_period(t, alpha):
    """The oscillation intervals of the axis's angle: between its upward crossings of its
    mean (a level fixed in time: a periodic angle crosses it exactly once a period)."""
    return np.diff(_upward_crossings(t, alpha - alpha.mean()))


def _drift(t, alpha, intervals):
    """d(angle)/dt of the per-orbit means (the mean over a whole orbit carries no phase);
    the least-squares slope of an angle that does not oscillate; NaN where it oscillates
    but fewer than two orbits fit (a slope through part of an orbit is its phase)."""
    above = alpha >= alpha.mean()
    if np.count_nonzero(above[1:] != above[:-1]) <= 1:  # through its mean once at most: a trend
        return float(np.polyfit(t, alpha, 1)[0])
    if not len(intervals):
        return np.nan
    means, mids = period_means(t, alpha, float(np.mean(intervals)), t[0])
    return float(np.polyfit(mids, means, 1)[0]) if len(means) >= 2 else np.nan


def _angle_stats(alpha):
    a = alpha[np.isfinite(alpha)]
    if not a.size:
        return {}
    return dict(vorticity_angle_mean=float(a.mean()), vorticity_angle_least=float(a.min()),
                vorticity_angle_largest=float(a.max()))


def judge_orbit(ds, options, in_plane):
    """The trajectory's regime from its 3-D orbit (module docstring); ``in_plane`` judges
    the shear-plane section once the axis has settled in the plane."""
    status = ds.attrs.get("status", "completed")
    if status != "completed":
        return _unclassified(f"run {status}: {ds.attrs.get('reason', '')}".strip())
    if "vorticity_angle" not in ds:  # a record from before the axis was recorded
        if not _started_in_plane(ds):
            return _unclassified("started off the shear plane, recorded before the 3-D axis was: its x-z section "
                                 "cannot tell its orbit (run it again)")
        return in_plane(ds, options)
    t = ds["time"].values
    if len(t) < 20 or t[-1] <= 0:
        return _unclassified(f"too short: {len(t)} samples")
    # a round shape (NaN) has no axis to leave the plane
    alpha = np.nan_to_num(ds["vorticity_angle"].values, nan=90.0)
    tol = options.axis_tolerance
    plane = _settled(t, alpha >= 90.0 - tol, options.steady_span)
    if plane is not None:
        keep = t >= plane
        c = in_plane(ds.isel(time=keep), options)
        window = t[keep] >= t[keep][0] + options.transient * (t[-1] - plane)
        return replace(c, settle_time=float(plane - t[0]), axis_drift=float(np.polyfit(t[keep], alpha[keep], 1)[0]),
                       **_angle_stats(alpha[keep][window]))
    rolling = _settled(t, alpha <= tol, options.steady_span)
    if rolling is not None:
        keep = t >= rolling
        D = ds["taylor_deformation"].values[keep]
        return Classification("rolling", np.nan, np.nan, np.nan, float(np.mean(D)), float(np.ptp(D) / 2), np.nan, 1.0,
                              f"the axis within axis_tolerance = {tol:g} deg of the vorticity from t = {rolling:.4g}",
                              settle_time=float(rolling - t[0]), axis_drift=float(np.polyfit(t[keep], alpha[keep], 1)[0]),
                              **_angle_stats(alpha[keep]))
    keep = t >= t[0] + options.transient * (t[-1] - t[0])
    tw, aw, D = t[keep], alpha[keep], ds["taylor_deformation"].values[keep]
    intervals = _orbit_period(tw, aw)
    drift = _drift(tw, aw, intervals)
    stats = _angle_stats(aw)
    where = (f"the axis {stats['vorticity_angle_least']:.3g}-{stats['vorticity_angle_largest']:.3g} degrees from "
             "the vorticity")
    orbit = dict(axis_drift=drift, **stats)
    if abs(drift) > options.drift_tolerance:
        toward = "the shear plane" if drift > 0 else "the vorticity"
        return replace(_unclassified(f"the orbit has not settled: {where}, drifting toward {toward} at "
                                     f"{abs(drift):.2g} degrees per 1/gammadot"), **orbit)
    if not np.isfinite(drift) or len(intervals) < max(options.min_periods, 1):
        return replace(_unclassified(f"too short: {len(intervals)} orbits of the axis observed, two tell its drift "
                                     f"({where})"), **orbit)
    # a rigid spheroid's orbit is closed (Jeffery); any other body's may drift too slowly to see in a
    # few orbits (a soft prolate near log-rolling leaves it exponentially): settled only once the
    # mean angle has moved less than axis_tolerance over axis_tolerance / drift_tolerance
    horizon = options.axis_tolerance / options.drift_tolerance
    jeffery = "orbit_constant" in ds and bool(np.isfinite(ds["orbit_constant"].values).any())
    if not jeffery and tw[-1] - tw[0] < horizon:
        return replace(_unclassified(f"too short: a settled orbit off the plane needs a judged span of {horizon:.3g}"
                                     f"/gammadot, {tw[-1] - tw[0]:.3g} so far ({where}, drifting at "
                                     f"{drift:+.2g} degrees per 1/gammadot)"), **orbit)
    period = float(intervals.mean())
    return Classification("kayaking", period, np.nan, np.nan, float(D.mean()), float(np.ptp(D) / 2),
                          float(len(intervals)), _regularity(intervals), where,
                          period_spread=_spread(intervals, options.repeats), settle_time=0.0, **orbit)
