"""Two plane no-slip walls, z = 0 and z = H (``wall.gap``), moving so that the ambient flow
is u = gammadot z e_x: the kernel is free space + Blake's image in each wall + a remainder
smooth in the slit (``bemsweep.boundaries.slit_fourier``), interpolated from a table built
once per gap and body size and cached on disk."""

import hashlib
import os
from functools import cached_property

import numpy as np

from bemsweep.boundaries import Boundary, ImagePart
from bemsweep.errors import MeshError
from bemsweep.user_cache import cache_root

#: table nodes across the gap (z and z0), and the spacing in rho is the same: with the
#: 6-point stencil the velocity is interpolated to ~5e-7 and the stress to ~2e-6 of their
#: size (tests/test_channel.py)
NODES = 21
#: bumped with any change of the tables (it is in the cache's name)
TABLE_REVISION = 1
#: the tables reach this many of the body's largest semi-axes: a body stretched to 2.25x
#: both ends (a neo-Hookean prolate at Ca 0.3 in a channel reached 1.64; at Ca 0.4 above one
#: wall 2.2)
REACH = 4.5


class ChannelWalls(Boundary):
    name = "channel"
    label = "channel"
    revision = 2  # 2: the tables reach 4.5 largest semi-axes, not 3.2
    mesh_keys = ("gap_ratio",)
    invariant = False
    # a step against unbounded flow's (the runner's ordering only): a level-2 neo-Hookean step
    # takes ~2.5x the plane wall's (0.26 s against 0.11 s), whose factor is 2
    cost_factor = 5.0

    def __init__(self, gap, reach):
        self.gap_width = float(gap)
        self.reach = float(reach)  # the largest horizontal distance between surface points the table serves
        self.walls = (0.0, self.gap_width)

    @classmethod
    def build(cls, scene):
        from bemsweep.dynamics import reference_semi_axes

        return cls(scene.wall.gap, REACH * float(np.max(reference_semi_axes(scene.particle))))

    def distance(self, z):
        z = np.asarray(z, dtype=float)
        return np.minimum(z, self.gap_width - z)

    def validate(self, mesh, min_gap=0.0):
        super().validate(mesh, min_gap)
        span = np.ptp(mesh.nodes[:, :2], axis=0)
        if np.hypot(*span) > self.reach:
            raise MeshError(f"wall.gap: the body spans {np.hypot(*span):.3g} a across, past the "
                            f"{self.reach:.3g} a the channel's kernel table was built for")

    # A body changing its volume between the walls would push fluid to infinity through the slit,
    # a Hele-Shaw flow whose pressure grows as -(6 mu Q / (pi H^3)) ln(rho): no finite traction
    # does it, so the volume is conserved, and the pressure level by the body is the solid's
    # own (the point source, whose pressure diverges so, is never needed)
    conserves_volume = True

    def point_source(self, center, points, normals, viscosity=1.0):
        raise NotImplementedError("between two walls a body's volume is conserved (conserves_volume): "
                                  "the point source's flux condition does not apply")

    # ------------------------------------------------------------ the kernels
    def images(self, operator):
        from bemsweep import operators as op

        parts = {"single_layer": (op.SINGLE_LAYER_IMAGE, op.UPPER_SINGLE_LAYER, op.REMAINDER_SINGLE_LAYER, "velocity"),
                 "stokeslet_traction": (op.STOKESLET_TRACTION_IMAGE, op.UPPER_STOKESLET_TRACTION,
                                        op.REMAINDER_STOKESLET_TRACTION, "stress"),
                 "double_layer": (op.DOUBLE_LAYER_IMAGE, op.UPPER_DOUBLE_LAYER, op.REMAINDER_DOUBLE_LAYER, "stress"),
                 "single_layer_pressure": (op.PRESSURE_IMAGE, op.UPPER_PRESSURE, op.REMAINDER_PRESSURE, "pressure")}
        if operator not in parts:
            return ()
        lower, upper, remainder, table = parts[operator]
        H = self.gap_width
        return (ImagePart(lower, 0.0), ImagePart(upper, H, (H,)), ImagePart(remainder, np.inf, self.tables[table]))

    @property
    def spacing(self):
        return self.gap_width / (NODES - 1)

    @cached_property
    def tables(self):
        """The remainder's tables as kernel params, by kind: built once (seconds) and cached."""
        from bemsweep.kernels import channel as kernels

        n_rho = int(np.ceil(self.reach / self.spacing)) + kernels.STENCIL
        arrays = _cached_tables(self.gap_width, self.spacing, n_rho)
        comps = {"velocity": kernels.VELOCITY_COMPS, "stress": kernels.STRESS_COMPS, "pressure": kernels.PRESSURE_COMPS}
        return {kind: kernels.table_params(self.gap_width, self.spacing, values, comps[kind])
                for kind, values in arrays.items()}

    def describe_walls(self):
        return f"the walls z = 0 and z = {self.gap_width:g}"


def _cached_tables(H, spacing, n_rho):
    """The remainder's velocity (.., 9), stress (.., 27) and pressure (.., 3) tables on
    rho = i spacing (n_rho of them), z, z0 = j H / (NODES - 1): read from the cache, else
    built and written there (best effort: an unwritable cache only costs the next build)."""
    from bemsweep.boundaries.slit_fourier import remainder_on_grid

    key = hashlib.sha256(repr((TABLE_REVISION, float(H), NODES, float(spacing), int(n_rho))).encode()).hexdigest()[:16]
    path = cache_root() / "channel" / f"remainder-H{H:g}-{key}.npz"
    try:
        with np.load(path) as data:
            return {k: data[k] for k in ("velocity", "stress", "pressure")}
    except (OSError, KeyError, ValueError):
        pass
    velocity, stress = remainder_on_grid(H, np.arange(n_rho) * spacing, np.linspace(0.0, H, NODES))
    pressure = -np.einsum("...iji->...j", stress) / 3.0  # T_iji = -3 P_j + 2 d_i G_ij, divergence-free
    arrays = {"velocity": velocity.reshape(velocity.shape[:3] + (9,)), "stress": stress.reshape(stress.shape[:3] + (27,)),
              "pressure": pressure}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    except OSError:
        pass
    return arrays
