"""The trajectory dataset: names, units and attributes, written and read in one place.

Files are NetCDF (xarray) with dims ``time`` and ``component`` (x, y, z); the full scene
(as TOML), the capillary number, its definition, the run status and the package version
are global attributes.  Writes are atomic (:func:`atomic_write`).
"""

import datetime as _dt
import os
import re
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from bemsweep import __version__
from bemsweep.errors import EnvironmentFault, InputError, os_faults
from bemsweep.interrupts import interrupt_deferred
from bemsweep.observables import DIMENSIONS, OBSERVABLES

CA_DEFINITION = "mu*gammadot/G"
#: the ending of the temporary files of atomic writes (never read as results)
TEMP_SUFFIX = ".tmp"
_UMASK = os.umask(0o022)  # read once (changing it per write would race with other threads)
os.umask(_UMASK)

#: variable -> (dims, units, long_name): the observables (bemsweep.observables), over time
VARIABLES = {o.name: (("time", *o.dims), o.units, o.long_name) for o in OBSERVABLES.values()}


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(text):
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_key(k):
    return k if _BARE_KEY.fullmatch(k) else _toml_string(k)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):  # an inline table
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (_dt.datetime, _dt.date, _dt.time)):
        return v.isoformat()
    return repr(float(v)) if isinstance(v, float) else str(v)


def toml_dumps(data):
    """TOML of a dict: its non-table values first, then one [table] per dict value, tables
    within those inline (the scene and sweep configs are tables of scalars and lists)."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    if lines:
        lines.append("")
    for table, entries in data.items():
        if not isinstance(entries, dict):
            continue
        lines.append(f"[{_toml_key(table)}]")
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in entries.items()]
        lines.append("")
    return "\n".join(lines)


def provenance(scene_dict, **extra):
    """Global attributes every output file carries."""
    attrs = {
        "Conventions": "CF-1.10",
        "source": f"bemsweep {__version__}",
        "bemsweep_version": __version__,
        "scene": toml_dumps(scene_dict),
        "capillary_number": float(scene_dict.get("flow", {}).get("capillary_number", 0.0)),
        "ca_definition": CA_DEFINITION,
        "units_note": "lengths in a (equal-volume sphere radius), times in 1/gammadot, stresses in mu*gammadot",
        "history": f"{_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} created by bemsweep",
    }
    attrs.update(extra)
    return attrs


def make_trajectory(record, scene, status, reason="", shapes=()):
    """xarray Dataset of one run from a :class:`bemsweep.observables.Record`."""
    t = np.array(record.time, dtype=float)
    data = {}
    for name, (dims, units, long_name) in VARIABLES.items():
        values = np.array(getattr(record, name), dtype=float)
        if values.size == 0:
            values = values.reshape((0, *(len(DIMENSIONS[d]) for d in dims[1:])))
        data[name] = (dims, values, {"units": units, "long_name": long_name})
    coords = {"time": ("time", t, {"units": "1/gammadot", "long_name": "time", "standard_name": "time"})}
    for d in {d for dims, *_ in VARIABLES.values() for d in dims[1:]}:
        coords[d] = (d, np.array(DIMENSIONS[d]), {"long_name": "Cartesian component"})
    if shapes:
        ts, nodes = zip(*shapes)
        coords["shape_time"] = ("shape_time", np.array(ts), {"units": "1/gammadot", "long_name": "time of saved shapes"})
        data["nodes"] = (("shape_time", "node", "component"), np.stack(nodes),
                         {"units": "a", "long_name": "lab-frame positions of the mesh nodes"})
    attrs = provenance(scene.to_dict(), status=status, reason=reason)
    strain = data["max_strain"][1]
    limit = scene.particle.strain_limit
    attrs["max_strain"] = float(strain.max()) if strain.size else 0.0
    if strain.size and strain.max() > limit and scene.particle.material == "linear":
        first = t[np.argmax(strain > limit)]
        attrs["warning"] = (f"max strain {strain.max():.3g} exceeds particle.strain_limit = {limit:g} "
                            f"(first at t = {first:.4g}): beyond the small-strain range of the linear model")
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_dataset(ds, path, groups=None):
    """Atomic NetCDF write (:func:`atomic_write`); ``groups`` (name -> dataset) are written
    as NetCDF groups of the same file."""
    groups = groups or {}

    def write(tmp):
        try:
            ds.to_netcdf(tmp, engine="netcdf4")
            for name, group in groups.items():
                group.to_netcdf(tmp, mode="a", group=name, engine="netcdf4")
        except (OSError, RuntimeError):
            # netCDF reports a failed write() as "NetCDF: HDF error": ask the disk for its reason
            _check_room(tmp, ds.nbytes + sum(g.nbytes for g in groups.values()) + 2**20)
            raise

    return atomic_write(path, write)


def atomic_write(path, write):
    """Write ``path`` atomically: ``write(tmp)`` fills a temporary file beside it, which is
    synced and renamed over ``path``, so a reader never sees half a file and a failure never
    clobbers an old one.  A failed write removes the temporary file; an OSError (a full disk,
    no permission) becomes an EnvironmentFault naming ``path`` and the reason."""
    path = Path(path)
    with interrupt_deferred(), os_faults(f"cannot write {path}"):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
        os.close(fd)
        try:
            write(tmp)
            _fsync(tmp)  # a deferred write error (NFS, a full disk) surfaces here, before the rename
            os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual mode
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return path


def check_writable(path):
    """Fail now, not after a long run, if ``path`` cannot be written (EnvironmentFault)."""
    path = Path(path)
    with os_faults(f"cannot write {path}"):
        path.parent.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path.parent).close()


def _fsync(path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_room(path, nbytes):
    """Raise the OSError the file system gives when ``path`` cannot grow by ``nbytes``."""
    with open(path, "ab", buffering=0) as f:
        f.write(bytes(nbytes))
        os.fsync(f.fileno())


def is_trajectory(path):
    """Whether ``path`` is a trajectory file that bemsweep wrote (a readable NetCDF file
    with a time series of the inclination and bemsweep as its source)."""
    try:
        ds = read_dataset(path)
    except (OSError, ValueError):
        return False
    return "inclination" in ds and "time" in ds.dims and str(ds.attrs.get("source", "")).startswith("bemsweep")


def read_output(path):
    """A NetCDF file a user named, read whole: no permission is an EnvironmentFault, a file
    that is not NetCDF an InputError, each naming it in one line."""
    try:
        return read_dataset(path)
    except PermissionError as exc:
        raise EnvironmentFault(f"cannot read {path}: {exc.strerror}") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable NetCDF file ({' '.join(str(exc).split())})") from None


def read_trajectory(path):
    """A trajectory file, read whole; anything else (not NetCDF, a phase dataset) is an
    InputError naming it."""
    ds = read_output(path)
    if "inclination" not in ds or "time" not in ds.dims:
        kind = ("a phase dataset: classify its sweep folder instead" if "regime" in ds
                else "no time series of the inclination")
        raise InputError(f"{path}: not a trajectory ({kind})")
    return ds


def read_dataset(path, group=None):
    """Load a file (or one of its groups) fully into memory, and close it so that it can be replaced."""
    with interrupt_deferred(), xr.open_dataset(path, engine="netcdf4", group=group) as ds:
        return ds.load()
