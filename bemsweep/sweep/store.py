"""The on-disk store of a sweep: one record per point, written by the parent alone.

    DIR/sweep.toml        the config that made it (a different config is refused)
    DIR/runs/<id>.nc      one trajectory per point, its status in the attributes
    DIR/phase.nc          the phase dataset, rebuilt from the records

Every file is written atomically, so a killed sweep leaves only whole records, and a
rerun finds them by the point identity (``bemsweep.sweep.config.point_id``).  A folder
that cannot be made or written, or a write that fails (a full disk), is an
EnvironmentFault naming the path; the records already written stay.
"""

import fcntl
from contextlib import contextmanager
from pathlib import Path

import xarray as xr

from bemsweep.errors import InputError, os_faults
from bemsweep.interrupts import interrupt_deferred
from bemsweep.trajectory import TEMP_SUFFIX, atomic_write, read_dataset, toml_dumps, write_dataset


class SweepStore:
    def __init__(self, root):
        self.root = Path(root)
        self.runs = self.root / "runs"

    @property
    def config_file(self):
        return self.root / "sweep.toml"

    def check(self, config, update=False):
        """Refuse a DIR of another config (unless ``update``: its records stay) or a
        non-empty folder that is not a sweep; writes nothing."""
        text = toml_dumps(config.to_dict())
        with os_faults(f"--out {self.root}: cannot read the folder"):
            if self.config_file.exists():
                if self.config_file.read_text() != text and not update:
                    raise InputError(
                        f"--out {self.root}: holds a sweep of another config; use a new --out, or --update "
                        "to run the changed points there (existing records are kept)"
                    )
            elif self.root.exists() and any(p.name != ".lock" for p in self.root.iterdir()):
                raise InputError(f"--out {self.root}: exists and is not a bemsweep sweep folder")
        return text

    def claim(self, config, update=False):
        """Make DIR for ``config`` after :meth:`check`; the config file is (re)written."""
        text = self.check(config, update)
        with os_faults(f"--out {self.root}: cannot write in the folder"):
            self.runs.mkdir(parents=True, exist_ok=True)
            for tmp in self.runs.glob(f".*{TEMP_SUFFIX}"):  # left by a killed run; only a run writes here
                tmp.unlink()
        atomic_write(self.config_file, lambda tmp: Path(tmp).write_text(text))

    @contextmanager
    def lock(self):
        """Hold DIR for one run: a second ``bemsweep run`` on it is refused, not doubled."""
        with os_faults(f"--out {self.root}: cannot make the folder"):
            self.root.mkdir(parents=True, exist_ok=True)
        with os_faults(f"--out {self.root}: cannot write in the folder"):
            f = open(self.root / ".lock", "w")
        with f:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise InputError(f"--out {self.root}: another bemsweep run is using it") from None
            try:
                yield self
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def path(self, pid):
        return self.runs / f"{pid}.nc"

    def status(self, pid):
        """'completed', 'failed', 'error' or None (no record, or an unreadable one)."""
        p = self.path(pid)
        if not p.exists():
            return None
        try:
            with interrupt_deferred(), xr.open_dataset(p, engine="netcdf4") as ds:  # attributes only, no data
                return ds.attrs.get("status", "failed")
        except (OSError, ValueError):
            return None  # unreadable: run it again

    def write(self, pid, ds):
        write_dataset(ds, self.path(pid))

    def read(self, pid):
        return read_dataset(self.path(pid))

