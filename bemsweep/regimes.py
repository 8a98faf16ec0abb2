"""The regimes a trajectory can be given: one registry entry each.

An entry owns its variant: its name and code (codes only ever grow: a stored phase.nc
keeps its meaning), how it is drawn (colour, marker), what it means (its CF
``flag_meanings`` word, and a line in the variable's ``comment``), and when a
run that stops once decided (``time.stop_when_decided``) may end on it.  The judges that
give a trajectory its regime are ``bemsweep.classify``; nothing outside this module
compares a regime's name to choose what to do.
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np


def _held_steady(c, span, options):
    """A steady state held for ``options.steady_span`` (the late half of the judged window;
    ``span``: the run's length since its orbit settled)."""
    held = (1.0 - options.transient) * span / 2.0
    return f"steady for {held:.3g}/gammadot" if held >= options.steady_span else ""


def _repeats(what):
    def decide(c, span, options):
        if c.period_spread <= options.period_tolerance:
            return f"{options.repeats} {what} agree to {c.period_spread:.1e}"
        return ""

    return decide


def _never(c, span, options):
    return ""


@dataclass(frozen=True)
class Regime:
    name: str
    code: int  # in phase.nc's regime variable; never reused or renumbered
    colour: str
    marker: str
    meaning: str
    steady: bool  # a steady state (its phase fields are late means), else periodic (means over whole periods)
    decide: Callable = _never  # (Classification, run span, ClassifierOptions) -> why it is decided, or ""


# a warm grey for unclassified: anti-aliased black text makes neutral greys, not this one
REGISTRY = (
    Regime("unclassified", 0, "#a6937c", "X", "no regime (yet): see the reason", False),
    Regime("tank_treading", 1, "#4daf4a", "o", "steady shape and inclination in the shear plane, the material "
           "rotating", True, _held_steady),
    Regime("tumbling", 2, "#377eb8", "s", "the axis turns through 180 degrees in the shear plane, periodically",
           False, _repeats("half turns")),
    Regime("trembling", 3, "#e41a1c", "^", "the axis oscillates in the shear plane without turning over", False,
           _repeats("oscillations")),
    Regime("kayaking", 4, "#984ea3", "D", "a closed orbit off the shear plane: the axis precesses about the "
           "vorticity at a settled angle range (a rigid Jeffery orbit with 0 < C < inf)", False,
           _repeats("orbits")),
    Regime("rolling", 5, "#ff7f00", "v", "the axis along the vorticity: a prolate log-rolling, an oblate spinning",
           True, _held_steady),
)
REGIMES = {r.name: r for r in REGISTRY}
assert [r.code for r in REGISTRY] == list(range(len(REGISTRY)))  # codes are the positions: they only grow
#: the regime names in code order (the CF flag_meanings)
NAMES = tuple(r.name for r in REGISTRY)


def flag_attrs():
    """CF attributes of a regime code variable."""
    return {"long_name": "flow regime", "units": "1", "flag_values": np.arange(len(REGISTRY), dtype=np.int8),
            "flag_meanings": " ".join(NAMES), "comment": "; ".join(f"{r.name}: {r.meaning}" for r in REGISTRY)}
