"""bemsweep: boundary element sweeps of elastic particles in Stokes shear flow above a wall."""

import os
from importlib.metadata import PackageNotFoundError, version

# numba's OpenMP threads otherwise spin after each parallel assembly and starve the BLAS
# threads of the LU that follows: twice the time of a coupled step on 2 cores
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:
    __version__ = version("bemsweep")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
