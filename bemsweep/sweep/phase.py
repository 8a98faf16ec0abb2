"""The phase dataset: one dimension per sweep axis, built from the point records."""

import datetime as _dt

import numpy as np
import xarray as xr

from bemsweep.errors import InputError
from bemsweep.observables import PHASE_FIELDS
from bemsweep.regimes import flag_attrs
from bemsweep.scene import schema
from bemsweep.sweep.config import TransitionSpec, point_id
from bemsweep.sweep.strategy import Bisection, Results
from bemsweep.trajectory import provenance, toml_dumps, unit_attrs

#: the phase dataset's status codes: "missing" (no record yet), then a record's status
STATUS = ("missing", "completed", "failed", "error")
#: units in the flow's scales, as declared (the file's attributes: bemsweep.trajectory.unit_attrs)
_SCHEMA = {dotted: spec for dotted, _, spec in schema()}


def axis_units(key):
    """CF units of a swept scene key, from its declaration (bemsweep.scene's schema): "deg"
    as CF's "degree", "1" for a count; None for a name or a switch."""
    spec = _SCHEMA.get(key)
    if spec is None or spec.boolean or (spec.choices is not None and not spec.integer):
        return None
    return {"deg": "degree"}.get(spec.units, spec.units) or "1"


FIELDS = {
    "period": ("1/gammadot", "time for theta and D to repeat (a tumble: 180 degrees)"),
    "inclination_mean": ("degree", "mean inclination after the transient"),
    "inclination_amplitude": ("degree", "half the peak-to-peak inclination range"),
    "inclination_least": ("degree", "least inclination after the transient"),
    "inclination_largest": ("degree", "largest inclination after the transient"),
    "deformation_mean": ("1", "mean Taylor deformation after the transient"),
    "deformation_amplitude": ("1", "half the peak-to-peak Taylor deformation range"),
    "height_drift": ("gammadot a", "mean vertical centroid velocity after the transient"),
    "vorticity_angle_mean": ("degree", "mean angle of the symmetry axis to the vorticity over the judged window "
                                       "(90: in the shear plane)"),
    "vorticity_angle_least": ("degree", "least angle of the symmetry axis to the vorticity over the judged window"),
    "vorticity_angle_largest": ("degree", "largest angle of the symmetry axis to the vorticity over the judged "
                                          "window"),
    "axis_drift": ("degree gammadot", "drift of the axis's per-orbit mean angle to the vorticity (> 0: toward the "
                                      "shear plane)"),
    "settle_time": ("1/gammadot", "time the axis took to settle into its orbit (0: settled from the start; NaN: "
                                  "not settled)"),
}


def build_phase(config, store, **classifier_options):
    """Classify every record and arrange the results on the sweep grid, with the
    transition along the bisected axis (or, without ``[sweep.transition]``, along the
    aspect ratio between grid values).  Returns (grid dataset, refinement dataset or None)."""
    results = Results(store, **classifier_options)
    shape = config.shape
    regime = np.zeros(shape, dtype=np.int8)
    status = np.zeros(shape, dtype=np.int8)
    values = {k: np.full(shape, np.nan) for k in VALUE_ATTRS}
    reasons = np.full(shape, "", dtype=object)
    ids = np.full(shape, "", dtype=object)
    for idx, scene in config.points():
        ids[idx] = point_id(scene)
        found = _point(results, ids[idx])
        if found is None:
            reasons[idx] = "not run"
            continue
        status[idx], regime[idx], reasons[idx], point_values = found
        for k, v in point_values.items():
            values[k][idx] = v
    dims = [a.name for a in config.axes]
    coords = {a.name: _axis_coord(a, a.values) for a in config.axes}
    data = {
        "regime": (dims, regime, REGIME_ATTRS),
        "status": (dims, status, STATUS_ATTRS),
        "reason": (dims, reasons.astype(str), {"long_name": "why a point is unclassified, failed or an error"}),
        "point_id": (dims, ids.astype(str), POINT_ID_ATTRS),
        **{k: (dims, v, VALUE_ATTRS[k]) for k, v in values.items()},
        **_vector_values(config.axes),
    }
    ds = xr.Dataset(data, coords=coords)
    spec = config.transition or _grid_transition(config)
    refinement = None
    if spec is not None:
        brackets = Bisection(config, spec).locate(results)
        ds.update(_transition(config, spec, brackets))
        if config.transition:
            refinement = _refinement(config, spec, brackets, results)
    attrs = provenance(config.base, f"bemsweep phase dataset: the regimes over {', '.join(dims)}",
                       config=toml_dumps(config.to_dict()),
                       date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                       classifier_options=repr(classifier_options))
    attrs.pop("scene", None)
    for part in (ds, refinement):
        if part is not None:
            part.attrs.update(attrs)
            if "capillary_number" in part.dims or "capillary_number" in part:
                part.attrs["capillary_number"] = "swept: see the capillary_number coordinate"
    return ds, refinement


def _value_attrs():
    """Every per-point number: the classifier's (FIELDS), then the observables' phase
    fields, each period mean with its spread."""
    out = {k: unit_attrs(units, long_name) for k, (units, long_name) in FIELDS.items()}
    for name, f in PHASE_FIELDS.items():
        out[name] = unit_attrs(f.units, f.long_name)
        if f.reduce == "period_mean":
            out[f"{name}_spread"] = unit_attrs(f.units, f"spread of {name} over the periods "
                                                        "(standard deviation of the period means)")
    return out


VALUE_ATTRS = _value_attrs()


REGIME_ATTRS = flag_attrs()
POINT_ID_ATTRS = {"long_name": "the point's record: runs/<point_id>.nc"}
STATUS_ATTRS = {"long_name": "run status", "units": "1", "flag_values": np.arange(len(STATUS), dtype=np.int8),
                "flag_meanings": " ".join(STATUS)}


def _point(results, pid):
    """(status code, regime code, reason, {value name: value}) of a point's record; None without one."""
    found = results.summary(pid)
    if found is None:
        return None
    run_status, c, reduced = found
    values = {k: getattr(c, k) for k in FIELDS}
    for name, (value, spread) in reduced.items():
        values[name] = value
        if f"{name}_spread" in VALUE_ATTRS:
            values[f"{name}_spread"] = spread
    return STATUS.index(run_status if run_status in STATUS[1:] else "failed"), c.regime_code, c.reason, values


def _axis_attrs(axis):
    return {"long_name": axis.key, "sweep_key": axis.key,
            **(unit_attrs(axis_units(axis.key), axis.key) if axis_units(axis.key) else {})}


def _axis_coord(axis, values):
    """The coordinate of a sweep axis: its values, or for vectors their index into the axis
    (the vectors are ``<name>_value``, :func:`_vector_values`)."""
    if axis.vector:
        return (axis.name, np.arange(len(values)), {"long_name": f"index into the {axis.key} values",
                                                    "sweep_key": axis.key, "units": "1"})
    return (axis.name, np.array(values), _axis_attrs(axis))


def _vector_values(axes):
    """``<name>_value`` for every vector axis: its vectors by index (component last)."""
    out = {}
    for a in axes:
        if a.vector:
            values = np.array(a.values, dtype=float)
            out[f"{a.name}_value"] = ((a.name, f"{a.name}_component"), values,
                                      {**_axis_attrs(a), "long_name": f"{a.key} at each index"})
    return out


def _grid_transition(config):
    """Without ``[sweep.transition]``: the tumbling-to-trembling change along the aspect
    ratio, between grid values (no refinement)."""
    axis = next((a for a in config.axes if a.key == "particle.aspect_ratio"), None)
    return TransitionSpec(axis.key) if axis is not None and len(axis.values) > 1 else None


def _transition(config, spec, brackets):
    """transition_<axis> (the bracket's midpoint) with its CF bounds, refinement runs and
    why each line stopped, over the other axes."""
    name = f"transition_{spec.name}"
    others = [a for a in config.axes if a.key != spec.axis]
    dims = [a.name for a in others]
    shape = tuple(len(a.values) for a in others)
    bounds, grid_bounds = np.full(shape + (2,), np.nan), np.full(shape + (2,), np.nan)
    runs, changes = np.zeros(shape, dtype=np.int32), np.zeros(shape, dtype=np.int32)
    notes = np.full(shape, "", dtype=object)
    for b in brackets:
        bounds[b.index] = (b.lower, b.upper)
        grid_bounds[b.index] = b.grid_bounds
        runs[b.index], changes[b.index] = len(b.runs), b.changes
        notes[b.index] = b.note
    how = (f"bisected to within {spec.tolerance:g}" if np.isfinite(spec.tolerance)
           else "between the bracketing grid values")
    what = f"{spec.axis} of the {spec.regimes[0]}-{spec.regimes[1]} transition"

    def described(long_name):
        units = axis_units(spec.axis)
        return unit_attrs(units, long_name) if units else {"long_name": long_name}

    coords = {a.name: _axis_coord(a, a.values) for a in others}
    return xr.Dataset({
        name: (dims, bounds.mean(axis=-1), {**described(f"{what} (midpoint of its bracket, {how})"),
                                            "bounds": f"{name}_bounds"}),
        # CF: a bounds variable shares its variable's units and needs no attributes of its own
        f"{name}_bounds": (dims + ["bound"], bounds, {"comment": f"bracket of the {what}"}),
        f"{name}_grid_bounds": (dims + ["bound"], grid_bounds,
                                described(f"bracketing grid values of the {what} (before refinement)")),
        f"{name}_runs": (dims, runs, {"units": "1", "long_name": f"refinement runs along {spec.axis}"}),
        f"{name}_changes": (dims, changes, {"units": "1", "long_name": "neighbouring grid values with the two "
                                                                       "regimes (the first is located)"}),
        f"{name}_reason": (dims, notes.astype(str), {"long_name": "where the bracket stands"}),
    }, coords=coords)


def _refinement(config, spec, brackets, results):
    """The refinement points: their coordinates, regime, status and fields (dimension points)."""
    rows = []
    for b in brackets:
        for value, pid in b.runs:
            rows.append((b.index, value, pid, _point(results, pid)))
    n = len(rows)
    others = [a for a in config.axes if a.key != spec.axis]
    data = {}
    for i, a in enumerate(others):
        _, values, attrs = _axis_coord(a, a.values)
        data[a.name] = ("points", values[np.array([idx[i] for idx, *_ in rows], dtype=int)], attrs)
    axis = next(a for a in config.axes if a.key == spec.axis)
    data[axis.name] = ("points", np.array([v for _, v, *_ in rows], dtype=float), _axis_attrs(axis))
    data["point_id"] = ("points", np.array([pid for _, _, pid, _ in rows], dtype=str), POINT_ID_ATTRS)
    data["regime"] = ("points", np.array([f[1] for *_, f in rows], dtype=np.int8), REGIME_ATTRS)
    data["status"] = ("points", np.array([f[0] for *_, f in rows], dtype=np.int8), STATUS_ATTRS)
    for k, attrs in VALUE_ATTRS.items():
        data[k] = ("points", np.array([f[3][k] for *_, f in rows], dtype=float), attrs)
    data["reason"] = ("points", np.array([f[2] for *_, f in rows], dtype=str),
                      {"long_name": "why a point is unclassified, failed or an error"})
    return xr.Dataset(data)


def find_point(phase, pairs):
    """The grid index of the point of ``phase`` (a grid phase dataset) that ``pairs``
    ({axis: value}, an axis by its name or its sweep key, a value as written in TOML or a
    bare word) names; an axis with one value may be left out.  A missing or unknown axis or
    value is an InputError naming the axis and its values."""
    import tomllib

    dims = list(phase["regime"].dims)
    names = {d: d for d in dims} | {phase[d].attrs.get("sweep_key", d): d for d in dims}
    chosen = {}
    for key, text in pairs.items():
        if key not in names:
            raise InputError(f"{key}: not an axis of this sweep (axes: {', '.join(dims)})")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text  # a bare word: a choice such as prolate
        chosen[names[key]] = value
    index = {}
    for d in dims:
        values = phase[d].values
        shown = ", ".join(map(str, values))
        if d not in chosen:
            if len(values) > 1:
                raise InputError(f"{d}: give its value (one of {shown})")
            index[d] = 0
            continue
        hits = [i for i, v in enumerate(values) if _same_value(v, chosen[d])]
        if not hits:
            raise InputError(f"{d} = {chosen[d]!r}: not a grid value (one of {shown})")
        index[d] = hits[0]
    return index


def _same_value(grid_value, value):
    if isinstance(value, bool) or isinstance(grid_value, (bool, np.bool_)):
        return bool(grid_value) == value if isinstance(value, bool) else False
    if isinstance(value, (int, float)) and np.issubdtype(np.asarray(grid_value).dtype, np.number):
        return bool(np.isclose(float(grid_value), float(value), rtol=1e-12, atol=0.0))
    return str(grid_value) == str(value)
