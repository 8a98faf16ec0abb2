"""Sweeps: axes and point identity, the on-disk store, the strategies (grid, bisection),
the runners, the phase dataset."""

from bemsweep.sweep.config import load_sweep, point_id, sweep_from_dict
from bemsweep.sweep.phase import build_phase
from bemsweep.sweep.runner import run_sweep
from bemsweep.sweep.store import SweepStore

__all__ = ["SweepStore", "build_phase", "load_sweep", "point_id", "run_sweep", "sweep_from_dict"]
