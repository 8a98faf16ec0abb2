"""Sweep strategies: which scenes to run next, given the records so far.

A strategy's ``propose(results)`` returns the (point id, scene) pairs it wants run next,
and none once it is done; the runner runs them and asks again.  Two entries:

- :class:`Grid`: every point of the config's grid, once;
- :class:`Bisection` (``[sweep.transition]``): along one axis, for every combination of
  the other axes, the neighbouring grid values whose regimes are the two asked for
  bracket a transition; its midpoint is run and replaces the end of the same regime,
  until the bracket is no wider than the tolerance.

A proposal is a pure function of the records (:meth:`Bisection.locate` replays every
bracket from them), so a killed sweep resumes where it stopped and nothing is redone,
and the phase dataset is built from the same replay.
"""

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from bemsweep.classify import ClassifierOptions, classify_regime
from bemsweep.errors import InputError
from bemsweep.observables import PHASE_FIELDS, reduce_field
from bemsweep.sweep.config import point_id, scene_at

#: refinement values are rounded to this many decimals (stable point ids)
DECIMALS = 12
GRID_NOT_DONE = "the grid is not complete"


class SweepStrategy(Protocol):
    def propose(self, results: "Results") -> list:
        """The (point id, scene) pairs to run next, given the records so far; [] once done."""


class Results:
    """What the records say, as the strategies ask it: ``classification(pid)`` is the
    point's classification, or None while the point still needs a run.  With ``rerun``
    (a running sweep) an error record, or a failed one with ``retry_failed``, needs one
    more run, unless it was run in this sweep (``ran``)."""

    def __init__(self, store, rerun=False, retry_failed=False, **classifier_options):
        self.store, self.rerun, self.retry_failed = store, rerun, retry_failed
        self.options = classifier_options
        self.ran = set()
        self._read = {}
        self._status = {}  # a record's status, read once: only this run writes the store

    def needs_run(self, pid):
        if pid in self.ran:
            return False
        if pid not in self._status:
            self._status[pid] = self.store.status(pid)
        status = self._status[pid]
        return status is None or (self.rerun and (status == "error" or (status == "failed" and self.retry_failed)))

    def summary(self, pid):
        """(run status, classification, {phase field: (value, spread)}) of the point's
        record (bemsweep.observables.PHASE_FIELDS); None while it needs a run."""
        if pid not in self._read:
            if self.needs_run(pid):
                return None
            ds = self.store.read(pid)
            c = classify_regime(ds, **self.options)
            transient = self.options.get("transient", ClassifierOptions.transient)
            self._read[pid] = (ds.attrs.get("status", "failed"), c,
                               {name: reduce_field(f, ds, c, transient) for name, f in PHASE_FIELDS.items()})
        return self._read[pid]

    def classification(self, pid):
        found = self.summary(pid)
        return None if found is None else found[1]

    def record(self, pid):
        """The point has just been run (and its record written)."""
        self.ran.add(pid)
        self._read.pop(pid, None)
        self._status.pop(pid, None)


class Grid:
    """Every point of the grid (points with the same identity once)."""

    def __init__(self, config):
        self.config = config

    def point_ids(self):
        return {point_id(scene) for _, scene in self.config.points()}

    def propose(self, results):
        todo = {}
        for _, scene in self.config.points():
            pid = point_id(scene)
            if pid not in todo and results.needs_run(pid):
                todo[pid] = scene
        return list(todo.items())


@dataclass
class Bracket:
    """One line of the bisection: the other axes' grid indices, and what the records say."""

    index: tuple  # grid indices of the other axes (in the config's order, the bisected one left out)
    lower: float = np.nan  # the bracket's ends: lower holds lower_regime, upper upper_regime
    upper: float = np.nan
    lower_regime: str = ""
    upper_regime: str = ""
    grid_bounds: tuple = (np.nan, np.nan)  # the bracketing grid values, before any refinement
    changes: int = 0  # neighbouring grid values with the two regimes on this line
    runs: list = field(default_factory=list)  # (value, point id) of the refinement points, in order
    next: tuple | None = None  # (point id, scene) to run next; None once done
    note: str = ""

    @property
    def midpoint(self):
        return 0.5 * (self.lower + self.upper)


class Bisection:
    """Narrows every regime change of ``spec.regimes`` along ``spec.axis`` to ``spec.tolerance``."""

    def __init__(self, config, spec):
        self.config, self.spec = config, spec
        self.k = next(i for i, a in enumerate(config.axes) if a.key == spec.axis)
        self.others = [a for i, a in enumerate(config.axes) if i != self.k]

    def _scene(self, other_index, value):
        dotted = {a.key: a.values[i] for a, i in zip(self.others, other_index)}
        return scene_at(self.config.base, {**dotted, self.spec.axis: value})

    def lines(self):
        return list(np.ndindex(*(len(a.values) for a in self.others)))

    def locate(self, results):
        """Every line's bracket, replayed from the records."""
        return [self._bracket(index, results) for index in self.lines()]

    def _bracket(self, index, results):
        b = Bracket(index)
        values = sorted(self.config.axes[self.k].values)
        regimes = []
        for v in values:
            c = results.classification(point_id(self._scene(index, v)))
            if c is None:
                b.note = GRID_NOT_DONE
                return b
            regimes.append(c.regime)
        pair = set(self.spec.regimes)
        changes = [i for i in range(len(values) - 1) if {regimes[i], regimes[i + 1]} == pair]
        b.changes = len(changes)
        if not changes:
            b.note = f"no {' | '.join(self.spec.regimes)} change between neighbouring grid values"
            return b
        i = changes[0]
        b.lower, b.upper, b.lower_regime, b.upper_regime = values[i], values[i + 1], regimes[i], regimes[i + 1]
        b.grid_bounds = (b.lower, b.upper)
        while _wider(b.upper - b.lower, self.spec.tolerance):
            mid = round(b.midpoint, DECIMALS)
            if not b.lower < mid < b.upper:  # the float resolution of the axis
                b.note = f"stopped at the resolution of the axis values ({DECIMALS} decimals)"
                return b
            try:
                scene = self._scene(index, mid)
            except InputError as exc:
                b.note = f"stopped: {exc}"
                return b
            pid = point_id(scene)
            c = results.classification(pid)
            if c is None:
                b.next = (pid, scene)
                b.note = f"refining: {self.spec.axis} = {mid:.12g} has no record yet (bemsweep run goes on)"
                return b
            b.runs.append((mid, pid))
            if c.regime == b.lower_regime:
                b.lower = mid
            elif c.regime == b.upper_regime:
                b.upper = mid
            else:
                b.note = (f"stopped: {self.spec.axis} = {mid:.12g} is {c.regime}"
                          + (f" ({c.reason})" if c.reason else "") + ", neither regime of the bracket")
                if c.reason.startswith("too short") and not scene.time.stop_when_decided:
                    b.note += "; time.stop_when_decided = true with a time.t_max lets such a run go on"
                return b
        b.note = f"located to within {self.spec.tolerance:g}"
        return b

    def propose(self, results):
        return [b.next for b in self.locate(results) if b.next is not None]

    def expected_runs(self, results):
        """Per line, (point id or None, scene) for each refinement run still to come, for an
        estimate: exact in number where a bracket is known; where the grid is not done yet,
        one change per line assumed, between the widest-spaced neighbours, run at the middle
        of the axis."""
        values = sorted(self.config.axes[self.k].values)
        widest = max(np.diff(values))
        out = []
        for b in self.locate(results):
            if b.next is not None:
                out.append([b.next] * _halvings(b.upper - b.lower, self.spec.tolerance))
            elif b.note == GRID_NOT_DONE:
                middle = (None, self._scene(b.index, 0.5 * (values[0] + values[-1])))
                out.append([middle] * _halvings(widest, self.spec.tolerance))
        return out


def _wider(width, tolerance):
    """``width`` > ``tolerance`` past rounding (0.3 - 0.2 is not wider than 0.1)."""
    return width > tolerance * (1.0 + 1e-9)


def _halvings(width, tolerance):
    """Bisection steps that take a bracket of ``width`` to ``tolerance``."""
    n = 0
    while _wider(width / 2**n, tolerance):
        n += 1
    return n
