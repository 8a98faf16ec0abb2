"""bemsweep: boundary element sweeps of elastic particles in Stokes shear flow above a wall."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("bemsweep")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
