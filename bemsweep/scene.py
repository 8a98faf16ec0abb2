"""Scene files: TOML -> validated, frozen dataclasses.

Every problem with the input is an :class:`~bemsweep.errors.InputError` whose message
names the dotted key and the allowed values; the CLI prints it on one line and exits 2.
Units: lengths in a, times in 1/gammadot (radius, viscosity and shear rate are 1).
"""

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bemsweep.errors import InputError
from bemsweep.function_space import ELEMENT_TYPES
from bemsweep.geometry.shapes import orientation_rotation, rotation_matrix
from bemsweep.solids import MATERIALS, SPLIT_MATERIALS

SHAPES = ("sphere", "prolate", "oblate", "ellipsoid")
#: the thinnest body (minor over major axis) a scene may ask for
MIN_ASPECT_RATIO = 1e-3
#: an axis with a y component below this starts in the shear plane (round-off of the rotation)
IN_PLANE = 1e-9
#: the most time steps (time.t_end / time.dt) one run may take
MAX_STEPS = 10**7


def _number(key, value, lo=-math.inf, hi=math.inf, lo_open=False, hi_open=False, integer=False):
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        raise InputError(f"{key} = {value!r}: must be {kind}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an integer past the float range
        finite = False
    bad = not finite or value < lo or value > hi or (lo_open and value == lo) or (hi_open and value == hi)
    if bad:
        left = "(" if lo_open or lo == -math.inf else "["
        right = ")" if hi_open or hi == math.inf else "]"
        what = "in" if math.isfinite(lo) and math.isfinite(hi) else "a finite number in"
        raise InputError(f"{key} = {value!r}: must be {what} {left}{lo:g}, {hi:g}{right}")
    return value


def _name(key):
    """A table or key name for a one-line message (control characters escaped)."""
    return key if isinstance(key, str) and key.isprintable() else repr(key)


def _boolean(key, value):
    if not isinstance(value, bool):
        raise InputError(f"{key} = {value!r}: must be true or false")
    return value


def _choice(key, value, choices):
    # of the choice's kind too: true is not 1, nor 2.0 the integer 2 (and would change the point id)
    if not any(value == c and isinstance(value, bool) == isinstance(c, bool)
               and (not isinstance(c, numbers.Integral) or isinstance(value, numbers.Integral)) for c in choices):
        raise InputError(f"{key} = {value!r}: must be one of {', '.join(map(str, choices))}")
    return value


@dataclass(frozen=True)
class Particle:
    shape: str = "sphere"
    aspect_ratio: float = 1.0
    semi_axes: tuple = (1.0, 1.0, 1.0)
    poisson_ratio: float = 0.3
    material: str = "linear"  # the solid model (bemsweep.solids): "linear" (the paper's) or "neo_hookean"
    # the symmetry axis (body x): inclined by orientation (deg) in the shear plane from +x toward +z,
    # then turned by tilt (deg) out of it toward +y, the vorticity; or orientation a rotation vector
    # (deg: its length the angle, right-handed about its direction) of the body frame, for any 3-D start
    orientation: float | tuple = 0.0
    tilt: float = 0.0
    strain_limit: float = 0.1  # beyond this edge strain the run carries a small-strain warning

    def initial_rotation(self):
        """The body-to-lab rotation at t = 0."""
        if isinstance(self.orientation, tuple):
            return rotation_matrix(np.radians(self.orientation))
        return orientation_rotation(self.orientation, self.tilt)

    @property
    def starts_in_shear_plane(self):
        """Whether the body starts mirror-symmetric about the shear plane with its axis in
        it (a spheroid's symmetry axis in the x-z plane; a triaxial body's y axis along y),
        where the x-z section alone tells its orbit."""
        R = self.initial_rotation()
        if self.shape == "sphere":
            return True
        if self.shape == "ellipsoid":
            return abs(abs(R[1, 1]) - 1.0) < IN_PLANE
        return abs(R[1, 0]) < IN_PLANE

    def check(self):
        _choice("particle.shape", self.shape, SHAPES)
        _number("particle.aspect_ratio", self.aspect_ratio, 0.0, 1.0, lo_open=True)
        if self.aspect_ratio < MIN_ASPECT_RATIO:
            raise InputError(f"particle.aspect_ratio = {self.aspect_ratio!r}: must be at least {MIN_ASPECT_RATIO:g} "
                             "(a thinner body is past what the mesh resolves)")
        axes = self.semi_axes
        if not isinstance(axes, tuple) or len(axes) != 3:
            shown = list(axes) if isinstance(axes, tuple) else axes
            raise InputError(f"particle.semi_axes = {shown!r}: must be three positive numbers")
        for s in axes:
            _number("particle.semi_axes", s, 1e-6, 1e6)  # (its scale drops out: rescaled to unit volume)
        if min(axes) < MIN_ASPECT_RATIO * max(axes):
            raise InputError(f"particle.semi_axes = {list(axes)!r}: the smallest over the largest must be at least "
                             f"{MIN_ASPECT_RATIO:g} (a thinner body is past what the mesh resolves)")
        _choice("particle.material", self.material, MATERIALS)
        # a linear solid cannot be incompressible (its Kelvin kernels diverge); the mixed
        # neo-Hookean element can (0.5: J = 1 exactly)
        _number("particle.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=self.material == "linear")
        _number("particle.strain_limit", self.strain_limit, 0.0, 1.0, lo_open=True)
        if isinstance(self.orientation, tuple):
            if len(self.orientation) != 3:
                raise InputError("particle.orientation: must be a number (deg) or a 3-vector rotation (deg)")
            for v in self.orientation:
                _number("particle.orientation", v, -360.0, 360.0)
        else:
            _number("particle.orientation", self.orientation, -360.0, 360.0)
        _number("particle.tilt", self.tilt, -90.0, 90.0)
        if self.tilt != 0.0 and isinstance(self.orientation, tuple):
            raise InputError(f"particle.tilt = {self.tilt!r}: only with a number particle.orientation (a rotation "
                             "vector sets the whole 3-D orientation): must be 0 here")


@dataclass(frozen=True)
class Flow:
    capillary_number: float = 0.0  # Ca = mu * gammadot / G

    def check(self):
        _number("flow.capillary_number", self.capillary_number, 0.0, 10.0)


@dataclass(frozen=True)
class Wall:
    height: float | None = None  # centroid height above z = 0; None: unbounded

    def check(self):
        if self.height is not None:
            _number("wall.height", self.height, 0.0, 1e3, lo_open=True)


@dataclass(frozen=True)
class Effects:
    wall: bool = True
    elasticity: bool = True
    deformation_velocity: bool = False

    def check(self):
        for f in dataclasses.fields(self):
            _boolean(f"effects.{f.name}", getattr(self, f.name))


@dataclass(frozen=True)
class MeshSettings:
    level: int = 2
    elements: str = "curved_linear"
    elastic_order: int = 2
    gap_ratio: float = 2.0  # elements at most this many wall gaps wide (~1% in the gap force)

    def check(self):
        _number("mesh.level", self.level, 0, 5, integer=True)
        _number("mesh.gap_ratio", self.gap_ratio, 0.1, 100.0)
        _choice("mesh.elements", self.elements, tuple(ELEMENT_TYPES))
        _choice("mesh.elastic_order", self.elastic_order, (1, 2))


@dataclass(frozen=True)
class TimeSettings:
    t_end: float = 60.0
    dt: float = 0.02
    stop_when_decided: bool = False  # end once the regime is decided (bemsweep.classify.decision) ...
    t_max: float | None = None  # ... and go on past t_end to this while undecided (None: t_end)
    scheme: str | None = None  # None: ros2 with effects.deformation_velocity, else ab2 (Scene.time_scheme)
    fixed_point_iterations: int = 0  # 0: the paper's lagged shape update (iterated only past contraction_limit)
    fixed_point_tolerance: float = 1e-6
    contraction_limit: float = 0.9  # past this contraction the lagged update gives way to the iterated fixed point
    contraction_gap: float = 1.0  # below this wall gap (a) the lagged update measures its contraction every step
    contraction_every: int = 10  # elsewhere every this many steps (0: at the start only); one more solve each
    volume_tolerance: float = 0.1  # |V / V0 - 1| beyond this stops the run (a blow-up guard: a
    # compressible particle changes volume physically, by (1 - 2 nu) / E int X.t dS to first order)
    record_every: int = 1

    @property
    def longest(self):
        """The longest the run may go: t_max when it stops once decided, else t_end."""
        return self.t_max if self.stop_when_decided and self.t_max is not None else self.t_end

    def check(self):
        from bemsweep.timesteppers import SCHEMES

        _number("time.t_end", self.t_end, 0.0, 1e6)
        _number("time.dt", self.dt, 0.0, 10.0, lo_open=True)
        _boolean("time.stop_when_decided", self.stop_when_decided)
        if self.t_max is not None:
            _number("time.t_max", self.t_max, 0.0, 1e6)
            if self.t_max < self.t_end:
                raise InputError(f"time.t_max = {self.t_max!r}: must be >= time.t_end = {self.t_end!r} (the run "
                                 "goes past t_end to t_max while its regime is undecided)")
            if not self.stop_when_decided:
                raise InputError("time.t_max: only with time.stop_when_decided = true (a run that ends once its "
                                 "regime is decided, else at t_max); without it every run lasts time.t_end")
        end = "time.t_max" if self.longest != self.t_end else "time.t_end"
        steps = self.longest / self.dt  # (inf where it overflows)
        if steps > MAX_STEPS:
            raise InputError(f"{end} / time.dt = {self.longest!r} / {self.dt!r} = {steps:.3g} steps: at most "
                             f"{MAX_STEPS:.0e} (raise time.dt or lower {end})")
        if self.scheme is not None:
            _choice("time.scheme", self.scheme, tuple(SCHEMES))
        _number("time.fixed_point_iterations", self.fixed_point_iterations, 0, 100, integer=True)
        _number("time.fixed_point_tolerance", self.fixed_point_tolerance, 0.0, 1.0, lo_open=True)
        _number("time.contraction_limit", self.contraction_limit, 0.0, 1.0, lo_open=True)
        _number("time.contraction_gap", self.contraction_gap, 0.0, 1e3)
        _number("time.contraction_every", self.contraction_every, 0, 10**6, integer=True)
        _number("time.volume_tolerance", self.volume_tolerance, 0.0, 1.0, lo_open=True)
        _number("time.record_every", self.record_every, 1, 10**6, integer=True)


#: the time keys of the paper's lagged shape update (no other model reads them)
SHAPE_UPDATE_KEYS = ("fixed_point_iterations", "fixed_point_tolerance", "contraction_limit", "contraction_gap",
                     "contraction_every")

#: scene keys added after point ids were first stored -> the value that gives the results
#: from before the key existed: a point at that value keeps the id it had then (a new key
#: goes here; never change an entry)
KEYS_ADDED_LATER = {"time.stop_when_decided": False, "particle.material": "linear", "particle.tilt": 0.0}


@dataclass(frozen=True)
class Scene:
    particle: Particle = field(default_factory=Particle)
    flow: Flow = field(default_factory=Flow)
    wall: Wall = field(default_factory=Wall)
    effects: Effects = field(default_factory=Effects)
    mesh: MeshSettings = field(default_factory=MeshSettings)
    time: TimeSettings = field(default_factory=TimeSettings)

    @property
    def has_wall(self):
        return self.wall.height is not None and self.effects.wall

    @property
    def is_elastic(self):
        return self.effects.elasticity and self.flow.capillary_number > 0.0

    @property
    def full_coupling(self):
        """The deformation velocity is on (and the particle elastic): the solid's traction
        loads the fluid instead of the paper's rigid-shape split."""
        return self.is_elastic and self.effects.deformation_velocity

    @property
    def time_scheme(self):
        """time.scheme, or its default: the linearly implicit ros2 for the full coupling
        (stable at any step on the elastic relaxation), ab2 for the paper's split."""
        if self.time.scheme is not None:
            return self.time.scheme
        return "ros2" if self.full_coupling else "ab2"

    def check(self):
        for f in dataclasses.fields(self):
            getattr(self, f.name).check()
        if self.time.scheme == "ros2" and self.is_elastic and not self.effects.deformation_velocity:
            raise InputError("time.scheme = 'ros2': linearly implicit in the elastic relaxation of the full "
                             "coupling (effects.deformation_velocity = true); the paper's split takes euler, ab2 "
                             "or rk2")
        if self.particle.material == "neo_hookean" and self.is_elastic and self.mesh.elements != "curved_linear":
            raise InputError(f"mesh.elements = {self.mesh.elements!r}: the neo-Hookean solid couples at the curved "
                             "six-node surface with the fluid at its corners: must be curved_linear")
        if self.particle.material not in SPLIT_MATERIALS and self.is_elastic and not self.effects.deformation_velocity:
            raise InputError(f"particle.material = {self.particle.material!r}: needs the full coupling "
                             "(effects.deformation_velocity = true); the paper's split is for the linear solid")
        return self

    def to_dict(self):
        """Plain nested dict (TOML-able): the scene as stored in every output file."""
        out = {}
        for f in dataclasses.fields(self):
            table = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(getattr(self, f.name)).items()}
            out[f.name] = {k: v for k, v in table.items() if v is not None}
        return out

    def identity(self):
        """The scene less the keys that cannot change its result (a sweep point's
        identity): the elastic settings of a rigid run, the axes a shape ignores."""
        d = self.to_dict()
        d["time"]["scheme"] = self.time_scheme
        for key, default in KEYS_ADDED_LATER.items():  # at their default, as before they existed
            table, name = key.split(".")
            if d[table].get(name) == default:
                d[table].pop(name, None)
        t = d["time"]
        if self.time.stop_when_decided:  # the run ends when decided or at t_max: t_end is only t_max's default
            t["t_max"] = self.time.longest
            del t["t_end"]
        p = d["particle"]
        if self.particle.shape == "sphere":
            p.pop("aspect_ratio"), p.pop("semi_axes"), p.pop("orientation"), p.pop("tilt", None)
        elif self.particle.shape == "ellipsoid":
            p.pop("aspect_ratio")
        else:
            p.pop("semi_axes")
        p.pop("strain_limit")  # only decides a warning
        if not self.has_wall:
            d["mesh"].pop("gap_ratio")
        if not self.is_elastic or self.full_coupling:  # the split's shape update only
            for k in SHAPE_UPDATE_KEYS:
                d["time"].pop(k, None)  # (None: already out as a key added later)
        if self.particle.material != "linear":
            d["mesh"].pop("elastic_order")  # the linear solid's BEM order
        if not self.is_elastic:
            p.pop("poisson_ratio")
            p.pop("material", None)
            d["mesh"].pop("elastic_order", None)
            d["flow"].pop("capillary_number")
            d["effects"] = {"wall": self.has_wall}
        return d

    def replace(self, **dotted):
        """A copy with dotted keys changed, e.g. ``replace(**{"flow.capillary_number": 0.1})``."""
        return scene_from_dict(_merge(self.to_dict(), dotted))


TABLES = {
    "particle": Particle,
    "flow": Flow,
    "wall": Wall,
    "effects": Effects,
    "mesh": MeshSettings,
    "time": TimeSettings,
}


def _merge(base, dotted):
    out = {k: dict(v) for k, v in base.items()}
    for key, value in dotted.items():
        table, _, name = key.partition(".")
        if not name:
            raise InputError(f"{key}: must be a dotted scene key such as flow.capillary_number")
        out.setdefault(table, {})[name] = value
    return out


def _as_declared(cls, key, value):
    """An integer given for a float key as that float (3 and 3.0 are one scene, one point id)."""
    declared = next(f.type for f in dataclasses.fields(cls) if f.name == key)
    floats = declared is float or float in getattr(declared, "__args__", ())
    if floats and isinstance(value, int) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:  # past the float range: left for the range check to name
            return value
    return value


def scene_from_dict(data, source="scene"):
    """Build and validate a scene from nested tables; unknown keys are errors."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: must be a table of tables")
    tables = {}
    for name, values in data.items():
        if name not in TABLES:
            raise InputError(f"{_name(name)}: unknown table (allowed: {', '.join(TABLES)})")
        if not isinstance(values, dict):
            raise InputError(f"{name}: must be a table")
        cls = TABLES[name]
        allowed = {f.name for f in dataclasses.fields(cls)}
        for key in values:
            if key not in allowed:
                raise InputError(f"{name}.{_name(key)}: unknown key (allowed: {', '.join(sorted(allowed))})")
        kwargs = {k: _as_declared(cls, k, tuple(v) if isinstance(v, list) else v) for k, v in values.items()}
        tables[name] = cls(**kwargs)
    if "wall" not in tables:
        tables["wall"] = Wall(None)
    return Scene(**tables).check()


def read_toml(path):
    """A TOML file as a dict; a missing or malformed file is an InputError."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:  # a folder, no permission
        raise InputError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not valid TOML (not UTF-8 text: {exc.reason} at byte {exc.start})") from None
    except RecursionError:
        raise InputError(f"{path}: not valid TOML (arrays or tables nested too deeply)") from None
    except ValueError as exc:  # TOMLDecodeError, and an integer of over 4300 digits
        raise InputError(f"{path}: not valid TOML ({' '.join(str(exc).split())})") from None


def load_scene(path):
    """Read a scene TOML file."""
    return scene_from_dict(read_toml(path), str(path))
