"""The two error types the CLI turns into one line and exit 2: bad input, and the machine
refusing (an environment fault).  Anything else is a bug and keeps its traceback."""

from contextlib import contextmanager


class InputError(ValueError):
    """Invalid user input: a config value, a scene, a mesh.  The message names the key."""


class MeshError(InputError):
    """A surface mesh that the solvers cannot use (open, degenerate, crossing the wall)."""


class EnvironmentFault(Exception):
    """The environment, not the input, stopped the work: a folder that cannot be made or
    written, a full disk, an unreachable scheduler.  The message names the path or address
    and the reason."""


@contextmanager
def os_faults(what):
    """Turn an OSError inside the block into an EnvironmentFault "``what``: OS reason"."""
    try:
        yield
    except OSError as exc:
        raise EnvironmentFault(f"{what}: {exc.strerror or exc}") from None
