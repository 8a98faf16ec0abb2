"""The one error type for bad input; the CLI turns it into a one-line message and exit 2."""


class InputError(ValueError):
    """Invalid user input: a config value, a scene, a mesh.  The message names the key."""


class MeshError(InputError):
    """A surface mesh that the solvers cannot use (open, degenerate, crossing the wall)."""
