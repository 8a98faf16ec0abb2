"""The phase dataset: one dimension per sweep axis, built from the point records."""

import datetime as _dt

import numpy as np
import xarray as xr

from bemsweep.classify import REGIMES, classify_regime
from bemsweep.sweep.config import point_id
from bemsweep.trajectory import toml_dumps, provenance

#: the phase dataset's status codes: "missing" (no record yet), then a record's status
STATUS = ("missing", "completed", "failed", "error")
AXIS_UNITS = {"capillary_number": "1", "aspect_ratio": "1", "height": "a", "poisson_ratio": "1",
              "orientation": "degree", "level": "1", "dt": "1/gammadot", "t_end": "1/gammadot"}
FIELDS = {
    "period": ("1/gammadot", "time for theta and D to repeat (a tumble: 180 degrees)"),
    "inclination_mean": ("degree", "mean inclination after the transient"),
    "inclination_amplitude": ("degree", "half the peak-to-peak inclination range"),
    "deformation_mean": ("1", "mean Taylor deformation after the transient"),
    "deformation_amplitude": ("1", "half the peak-to-peak Taylor deformation range"),
    "height_drift": ("gammadot a", "mean vertical centroid velocity after the transient"),
}


def build_phase(config, store, **classifier_options):
    """Classify every record and arrange the results on the sweep grid."""
    shape = config.shape
    regime = np.zeros(shape, dtype=np.int8)
    status = np.zeros(shape, dtype=np.int8)
    fields = {k: np.full(shape, np.nan) for k in FIELDS}
    reasons = np.full(shape, "", dtype=object)
    strain = np.full(shape, np.nan)
    for idx, scene in config.points():
        pid = point_id(scene)
        if store.status(pid) is None:
            reasons[idx] = "not run"
            continue
        ds = store.read(pid)
        run_status = ds.attrs.get("status")
        status[idx] = STATUS.index(run_status if run_status in STATUS[1:] else "failed")
        c = classify_regime(ds, **classifier_options)
        regime[idx] = c.regime_code
        for k in FIELDS:
            fields[k][idx] = getattr(c, k)
        reasons[idx] = c.reason
        strain[idx] = ds.attrs.get("max_strain", np.nan)
    dims = [a.name for a in config.axes]
    coords = {}
    for a in config.axes:
        values = np.array(a.values)
        coords[a.name] = (a.name, values, {"long_name": a.key, "sweep_key": a.key,
                                           **({"units": AXIS_UNITS[a.name]} if a.name in AXIS_UNITS else {})})
    data = {
        "regime": (dims, regime, {"long_name": "flow regime", "units": "1",
                                  "flag_values": np.arange(len(REGIMES), dtype=np.int8),
                                  "flag_meanings": " ".join(REGIMES)}),
        "status": (dims, status, {"long_name": "run status", "units": "1",
                                  "flag_values": np.arange(len(STATUS), dtype=np.int8),
                                  "flag_meanings": " ".join(STATUS)}),
        "reason": (dims, reasons.astype(str), {"long_name": "why a point is unclassified, failed or an error"}),
    }
    for k, (units, long_name) in FIELDS.items():
        data[k] = (dims, fields[k], {"units": units, "long_name": long_name})
    data["max_strain"] = (dims, strain, {"units": "1", "long_name": "largest element-edge strain of the run"})
    ds = xr.Dataset(data, coords=coords)
    transition = transition_aspect_ratio(ds)
    if transition is not None:
        ds["transition_aspect_ratio"] = transition
    ds.attrs.update(provenance(config.base, config=toml_dumps(config.to_dict()),
                               date=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                               classifier_options=repr(classifier_options)))
    ds.attrs.pop("scene", None)
    if "capillary_number" in ds.dims:
        ds.attrs["capillary_number"] = "swept: see the capillary_number coordinate"
    return ds


def transition_aspect_ratio(ds):
    """Aspect ratio where tumbling gives way to trembling, along every other axis: the
    midpoint between the largest tumbling and the next (trembling) grid value; NaN where
    the sweep shows no such change.  None without an aspect_ratio axis."""
    if "aspect_ratio" not in ds.dims or ds.sizes["aspect_ratio"] < 2:
        return None
    tumble, tremble = REGIMES.index("tumbling"), REGIMES.index("trembling")
    reg = ds["regime"].sortby("aspect_ratio")
    r = reg["aspect_ratio"].values.astype(float)

    def along(v):
        for i in range(len(v) - 1):
            if v[i] == tumble and v[i + 1] == tremble:
                return 0.5 * (r[i] + r[i + 1])
        return np.nan

    out = xr.apply_ufunc(along, reg, input_core_dims=[["aspect_ratio"]], vectorize=True, output_dtypes=[float])
    out.attrs = {"units": "1", "long_name": "aspect ratio of the tumbling-to-trembling transition "
                                            "(midpoint of the bracketing grid values)"}
    return out
