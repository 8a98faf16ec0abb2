"""Sweep configs: a scene plus a ``[sweep]`` table of dotted scene keys -> values.

``"flow.capillary_number" = [0.05, 0.1]`` is a list axis; ``{start, stop, num}`` a
linear range.  The grid is the outer product of the axes, in the order written.  Every
point's scene is validated before anything runs, so a bad value anywhere is one error.
"""

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass

import numpy as np

from bemsweep.errors import InputError
from bemsweep.scene import TABLES, read_toml, scene_from_dict

#: bump when a change to the numerics changes results: it is part of every point's identity
MODEL_REVISION = 4
#: the full coupling's own revision, in the identity of its points only (2: the corner-
#: traction state at linear density; the split's results, and ids, did not change)
FULL_COUPLING_REVISION = 2


@dataclass(frozen=True)
class Axis:
    key: str  # dotted scene key, e.g. "flow.capillary_number"
    values: tuple

    @property
    def name(self):
        """The output dimension: the last part of the key."""
        return self.key.rsplit(".", 1)[-1]


@dataclass(frozen=True)
class SweepConfig:
    base: dict  # scene tables without [sweep]
    axes: tuple

    @property
    def shape(self):
        return tuple(len(a.values) for a in self.axes)

    def points(self):
        """(grid index, scene) for every grid point, in C order."""
        for idx in itertools.product(*(range(n) for n in self.shape)):
            dotted = {a.key: a.values[i] for a, i in zip(self.axes, idx)}
            yield idx, _scene_at(self.base, dotted)

    def to_dict(self):
        return {**self.base, "sweep": {a.key: list(a.values) for a in self.axes}}

    def digest(self):
        return _digest(self.to_dict())


def _digest(obj):
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=float).encode()).hexdigest()


def point_id(scene):
    """Identity of a sweep point: the hash of everything that changes its result (the
    resolved scene and the model revision), 16 hex digits."""
    identity = {"scene": scene.identity(), "model_revision": MODEL_REVISION}
    if scene.full_coupling:
        identity["full_coupling_revision"] = FULL_COUPLING_REVISION
    return _digest(identity)[:16]


def _scene_at(base, dotted):
    data = {k: dict(v) for k, v in base.items()}
    for key, value in dotted.items():
        table, name = key.split(".", 1)
        data.setdefault(table, {})[name] = value
    try:
        return scene_from_dict(data)
    except InputError as exc:
        where = ", ".join(f"{k} = {v!r}" for k, v in dotted.items())
        raise InputError(f"{exc} (at sweep point {where})") from None


def _axis(key, spec):
    table, _, name = key.partition(".")
    if table not in TABLES or name not in {f.name for f in dataclasses.fields(TABLES[table])}:
        raise InputError(f"sweep.{key}: unknown scene key (use a dotted key such as flow.capillary_number)")
    if isinstance(spec, dict):
        extra = set(spec) - {"start", "stop", "num"}
        if extra or not {"start", "stop", "num"} <= set(spec):
            raise InputError(f"sweep.{key}: a range needs exactly start, stop and num")
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise InputError(f"sweep.{key}.num = {num!r}: must be an integer >= 1")
        for k in ("start", "stop"):
            if isinstance(spec[k], bool) or not isinstance(spec[k], (int, float)):
                raise InputError(f"sweep.{key}.{k} = {spec[k]!r}: must be a number")
        values = tuple(float(v) for v in np.round(np.linspace(spec["start"], spec["stop"], num), 12))
    elif isinstance(spec, list):
        if not spec:
            raise InputError(f"sweep.{key}: empty list; give at least one value")
        values = tuple(spec)
    else:
        raise InputError(f"sweep.{key} = {spec!r}: must be a list or a {{start, stop, num}} range")
    if len(set(map(repr, values))) != len(values):
        raise InputError(f"sweep.{key}: repeated values")
    return Axis(key, values)


def sweep_from_dict(data, source="config"):
    if "sweep" not in data or not isinstance(data["sweep"], dict) or not data["sweep"]:
        raise InputError(f"{source}: needs a [sweep] table with at least one axis")
    base = {k: v for k, v in data.items() if k != "sweep"}
    axes = tuple(_axis(k, v) for k, v in data["sweep"].items())
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError(f"sweep: two axes share the name {names!r}")
    config = SweepConfig(base, axes)
    from bemsweep.dynamics import ParticleModel

    for idx, scene in config.points():  # validate every point before anything runs
        try:
            ParticleModel(scene).initial_state()  # the placed body must clear the wall
        except InputError as exc:
            where = ", ".join(f"{a.key} = {a.values[i]!r}" for a, i in zip(axes, idx))
            raise InputError(f"{exc} (at sweep point {where})") from None
    return config


def load_sweep(path):
    return sweep_from_dict(read_toml(path), str(path))
