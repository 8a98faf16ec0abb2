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

from bemsweep.boundaries import BOUNDARIES, BOUNDARY_MESH_KEYS, WALL_KINDS
from bemsweep.errors import InputError
from bemsweep.function_space import ELEMENT_TYPES
from bemsweep.geometry.shapes import orientation_rotation, rotation_matrix
from bemsweep.solids import MATERIALS, SOLID_KEYS, SOLIDS, SPLIT_MATERIALS
from bemsweep.timesteppers import SCHEMES

SHAPES = ("sphere", "prolate", "oblate", "ellipsoid")
#: the thinnest body (minor over major axis) a scene may ask for
MIN_ASPECT_RATIO = 1e-3
#: an axis with a y component below this starts in the shear plane (round-off of the rotation)
IN_PLANE = 1e-9
#: the most time steps (time.t_end / time.dt) one run may take
MAX_STEPS = 10**7
#: time.dt when unset: the fixed step, and under step-size control the first and largest step
#: (accuracy then sets the step: README "Full coupling"); the records keep the fixed step's spacing
DEFAULT_DT, DEFAULT_CONTROLLED_DT = 0.02, 0.2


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
class Key:
    """One scene key's schema: its meaning, units and allowed values.  The same object checks
    a value and describes the key (``bemsweep keys``, ``bemsweep init``), so they cannot drift."""

    meaning: str
    units: str = ""  # "" for a name or a flag
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    choices: object = None  # a tuple, or a callable giving one (a registry read when checked)
    boolean: bool = False
    unset: str = ""  # what leaving the key out means, for a key whose default is None
    example: object = None  # a value to show for such a key
    allowed_text: str = ""  # the table checks the key itself (a vector, a bound set by another key)
    note: str = ""  # a further bound the table checks

    def values(self):
        return tuple(self.choices() if callable(self.choices) else self.choices)

    def check(self, key, value):
        if value is None and self.unset:
            return value
        if self.allowed_text:
            return value  # (checked by its table's check)
        if self.boolean:
            return _boolean(key, value)
        if self.choices is not None:
            return _choice(key, value, self.values())
        return _number(key, value, self.lo, self.hi, self.lo_open, self.hi_open, self.integer)

    def allowed(self):
        """The allowed values in words, as the error messages give them."""
        if self.allowed_text:
            text = self.allowed_text
        elif self.boolean:
            text = "true | false"
        elif self.choices is not None:
            text = " | ".join(map(_toml_value, self.values()))
        else:
            left = "(" if self.lo_open or self.lo == -math.inf else "["
            right = ")" if self.hi_open or self.hi == math.inf else "]"
            text = f"{'integer ' if self.integer else ''}{left}{self.lo:g}, {self.hi:g}{right}"
        return text + (f", {self.note}" if self.note else "") + (f"; unset: {self.unset}" if self.unset else "")


def key(default, meaning, **schema):
    """A dataclass field with its :class:`Key` schema."""
    return field(default=default, metadata={"key": Key(meaning, **schema)})


def _toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(map(_toml_value, value)) + "]"
    return repr(value)


def _check_keys(table, name):
    """Every key of a table against its schema, in the declared order."""
    for f in dataclasses.fields(table):
        f.metadata["key"].check(f"{name}.{f.name}", getattr(table, f.name))


@dataclass(frozen=True)
class Particle:
    shape: str = key("sphere", "the body: a sphere, a spheroid (prolate or oblate, by aspect_ratio) or a "
                     "triaxial ellipsoid (by semi_axes)", choices=SHAPES)
    aspect_ratio: float = key(1.0, "a spheroid's minor over major semi-axis", units="1", lo=0.0, hi=1.0,
                              lo_open=True, note=f"at least {MIN_ASPECT_RATIO:g}")
    semi_axes: tuple = key((1.0, 1.0, 1.0), "an ellipsoid's semi-axes along body x, y, z (rescaled to the "
                           "volume of the unit sphere)", units="a",
                           allowed_text=f"three positive numbers, the smallest at least {MIN_ASPECT_RATIO:g} "
                                        "of the largest")
    poisson_ratio: float = key(0.3, "the solid's Poisson ratio", units="1", lo=0.0, hi=0.5,
                               allowed_text="[0, 0.5); [0, 0.5] for a finite-element interior "
                                            "(neo_hookean, mooney_rivlin), where 0.5 is incompressible")
    material: str = key("linear", "the solid (bemsweep.solids): the paper's small-strain linear solid, or a "
                        "finite-element interior, neo-Hookean or Mooney-Rivlin (needs the full coupling)",
                        choices=lambda: MATERIALS)
    orientation: float | tuple = key(
        0.0, "the symmetry axis (body x) inclined in the shear plane from +x (flow) toward +z (gradient); or a "
        "rotation vector (its length the angle, right-handed about its direction) taking the body frame to the "
        "lab, for any 3-D start", units="deg", allowed_text="a number in [-360, 360], or three of them")
    tilt: float = key(0.0, "then turned out of the shear plane toward +y (the vorticity): 90 puts the axis "
                      "along y; only with a number orientation", units="deg", lo=-90.0, hi=90.0)
    strain_limit: float = key(0.1, "beyond this edge strain the run carries a small-strain warning", units="1",
                              lo=0.0, hi=1.0, lo_open=True)
    mooney_rivlin_ratio: float = key(0.0, "the mooney_rivlin solid's C2 / (C1 + C2), its second invariant's share "
                                     "of the shear modulus G = 2 (C1 + C2) = 1/Ca (0: neo-Hookean)", units="1",
                                     lo=0.0, hi=1.0, hi_open=True)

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
        _check_keys(self, "particle")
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
        # a linear solid cannot be incompressible (its Kelvin kernels diverge); the mixed
        # neo-Hookean element can (0.5: J = 1 exactly)
        solid = SOLIDS.get(self.material)
        _number("particle.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=not (solid and solid.incompressible))
        for name in (k for k in SOLID_KEYS if k not in SOLIDS[self.material].keys):  # another solid's: its default
            value, default = getattr(self, name), type(self).__dataclass_fields__[name].default
            if value != default:
                owner = next(m for m, solid in SOLIDS.items() if name in solid.keys)
                raise InputError(f"particle.{name} = {value!r}: only for particle.material = {owner!r}; must be "
                                 f"{default!r} for {self.material!r}")
        if isinstance(self.orientation, tuple):
            if len(self.orientation) != 3:
                raise InputError("particle.orientation: must be a number (deg) or a 3-vector rotation (deg)")
            for v in self.orientation:
                _number("particle.orientation", v, -360.0, 360.0)
        else:
            _number("particle.orientation", self.orientation, -360.0, 360.0)
        if self.tilt != 0.0 and isinstance(self.orientation, tuple):
            raise InputError(f"particle.tilt = {self.tilt!r}: only with a number particle.orientation (a rotation "
                             "vector sets the whole 3-D orientation): must be 0 here")


@dataclass(frozen=True)
class Flow:
    capillary_number: float = key(0.0, "Ca = mu gammadot / G, the shear stress over the shear modulus (0: rigid)",
                                  units="1", lo=0.0, hi=10.0)

    def check(self):
        _check_keys(self, "flow")


@dataclass(frozen=True)
class Wall:
    height: float | None = key(None, "the centroid's height above the wall z = 0", units="a", lo=0.0, hi=1e3,
                               lo_open=True, unset="unbounded flow (no wall); a channel's centre plane, wall.gap / 2",
                               example=3.0)
    kind: str = key("plane", "the walls (bemsweep.boundaries): one plane wall z = 0, or a channel of two, "
                    "z = 0 at rest and z = wall.gap moving at gammadot wall.gap", choices=WALL_KINDS)
    gap: float | None = key(None, "a channel's width, between its walls", units="a", lo=0.0, hi=1e3, lo_open=True,
                            unset="no second wall (wall.kind = \"plane\")", example=8.0)

    def check(self):
        _check_keys(self, "wall")
        if self.kind == "channel" and self.gap is None:
            raise InputError("wall.gap: a channel (wall.kind = \"channel\") needs its width, in (0, 1000] a")
        if self.kind != "channel" and self.gap is not None:
            raise InputError(f"wall.gap = {self.gap!r}: only a channel has a second wall "
                             "(wall.kind = \"channel\")")
        if self.gap is not None and self.height is not None and not self.height < self.gap:
            raise InputError(f"wall.height = {self.height:g}: the centroid must lie inside the channel, "
                             f"in (0, wall.gap = {self.gap:g})")


@dataclass(frozen=True)
class Effects:
    wall: bool = key(True, "the wall's effect on the flow (false: unbounded, whatever wall.height)", boolean=True)
    elasticity: bool = key(True, "the body deforms (false: rigid, whatever Ca)", boolean=True)
    deformation_velocity: bool = key(False, "the full coupling (beyond the paper): the solid's traction loads the "
                                     "fluid and the surface moves with it; false: the paper's split",
                                     boolean=True)

    def check(self):
        _check_keys(self, "effects")


@dataclass(frozen=True)
class MeshSettings:
    level: int = key(2, "the surface mesh's refinement: 20 * 4**level elements", lo=0, hi=5, integer=True)
    elements: str = key("curved_linear", "the boundary elements (a finite-element interior needs curved_linear)",
                        choices=tuple(ELEMENT_TYPES))
    elastic_order: int = key(2, "the linear solid's displacement: 1 linear, 2 quadratic", choices=(1, 2))
    gap_ratio: float = key(2.0, "elements at the wall gap at most this many gaps wide (~1% in the gap force); "
                           "else the run stops naming the level that resolves it", units="1", lo=0.1, hi=100.0)

    def check(self):
        _check_keys(self, "mesh")


@dataclass(frozen=True)
class TimeSettings:
    t_end: float = key(60.0, "the run's length", units="1/gammadot", lo=0.0, hi=1e6)
    dt: float | None = key(None, "the time step; under step-size control the first and largest",
                           units="1/gammadot", lo=0.0, hi=10.0, lo_open=True, note=f"at most {MAX_STEPS:.0e} steps in a run",
                           unset=f"{DEFAULT_DT:g} (fixed steps); {DEFAULT_CONTROLLED_DT:g} under control, the records then "
                                 f"every {DEFAULT_DT:g}", example=DEFAULT_DT)
    stop_when_decided: bool = key(False, "end once the regime is decided (two repeats equal to 1%, or steady for "
                                  "10/gammadot)", boolean=True)
    t_max: float | None = key(None, "with stop_when_decided: go on past t_end up to this while undecided",
                              units="1/gammadot", lo=0.0, hi=1e6, unset="t_end", example=120.0,
                              note="at least t_end")
    scheme: str | None = key(None, "the time stepper (bemsweep.timesteppers)", choices=lambda: SCHEMES,
                             unset="ros34pw2 with effects.deformation_velocity, else ab2", example="ab2")
    fixed_point_iterations: int = key(0, "the split's shape update: 0 the paper's lagged update (iterated only "
                                      "past contraction_limit); N the fixed point every step, at most N updates",
                                      lo=0, hi=100, integer=True)
    fixed_point_tolerance: float = key(1e-6, "the split's fixed point: converged at this relative change",
                                       units="1", lo=0.0, hi=1.0, lo_open=True)
    contraction_limit: float = key(0.9, "past this contraction the split's lagged update gives way to the "
                                   "iterated fixed point", units="1", lo=0.0, hi=1.0, lo_open=True)
    contraction_gap: float = key(1.0, "below this wall gap the lagged update measures its contraction every step",
                                 units="a", lo=0.0, hi=1e3)
    contraction_every: int = key(10, "elsewhere every this many steps (0: at the start only); one more solve "
                                 "each", lo=0, hi=10**6, integer=True)
    # a blow-up guard: a compressible particle changes volume physically, by (1 - 2 nu) / E int X.t dS
    volume_tolerance: float = key(0.1, "|V / V0 - 1| beyond this stops the run (a blow-up guard)", units="1",
                                  lo=0.0, hi=1.0, lo_open=True)
    record_every: int = key(1, "record every this many steps (fixed steps)", lo=1, hi=10**6, integer=True)
    tolerance: float | None = key(None, "the step-size controller's relative accuracy of the state per step "
                                  "(shape, orientation, position): time.dt is then the first and largest step; "
                                  "0: fixed steps of time.dt", units="1", lo=0.0, hi=1.0,
                                  unset="the scheme's default (ros34pw2: bemsweep.step_control.DEFAULT_TOLERANCE; "
                                        "schemes without an error estimate: fixed steps)", example=1e-4)
    record_interval: float | None = key(None, "with the controller: the spacing of the recorded times (the "
                                        "records are interpolated at the method's order between steps)",
                                        units="1/gammadot", lo=0.0, hi=1e3, lo_open=True,
                                        unset="time.dt x time.record_every", example=0.05)

    @property
    def longest(self):
        """The longest the run may go: t_max when it stops once decided, else t_end."""
        return self.t_max if self.stop_when_decided and self.t_max is not None else self.t_end

    @property
    def record_spacing(self):
        """The time between records."""
        return self.record_interval if self.record_interval is not None else self.dt * self.record_every

    def check(self):
        _check_keys(self, "time")
        if self.t_max is not None:
            if self.t_max < self.t_end:
                raise InputError(f"time.t_max = {self.t_max!r}: must be >= time.t_end = {self.t_end!r} (the run "
                                 "goes past t_end to t_max while its regime is undecided)")
            if not self.stop_when_decided:
                raise InputError("time.t_max: only with time.stop_when_decided = true (a run that ends once its "
                                 "regime is decided, else at t_max); without it every run lasts time.t_end")
        end = "time.t_max" if self.longest != self.t_end else "time.t_end"
        steps = self.longest / (self.dt or DEFAULT_DT)  # (inf where it overflows)
        if steps > MAX_STEPS:
            raise InputError(f"{end} / time.dt = {self.longest!r} / {self.dt!r} = {steps:.3g} steps: at most "
                             f"{MAX_STEPS:.0e} (raise time.dt or lower {end})")


#: the time keys of the paper's lagged shape update (no other model reads them)
SHAPE_UPDATE_KEYS = ("fixed_point_iterations", "fixed_point_tolerance", "contraction_limit", "contraction_gap",
                     "contraction_every")

#: scene keys added after point ids were first stored -> the value that gives the results
#: from before the key existed: a point at that value keeps the id it had then (a new key
#: goes here; never change an entry)
KEYS_ADDED_LATER = {"time.stop_when_decided": False, "particle.material": "linear", "particle.tilt": 0.0,
                    "time.tolerance": None, "time.record_interval": None, "particle.mooney_rivlin_ratio": 0.0,
                    "wall.kind": "plane"}


@dataclass(frozen=True)
class Scene:
    particle: Particle = field(default_factory=Particle)
    flow: Flow = field(default_factory=Flow)
    wall: Wall = field(default_factory=Wall)
    effects: Effects = field(default_factory=Effects)
    mesh: MeshSettings = field(default_factory=MeshSettings)
    time: TimeSettings = field(default_factory=TimeSettings)

    @property
    def boundary(self):
        """The name of the flow's boundary (``bemsweep.boundaries``): wall.kind where
        wall.height is set and effects.wall on, else none."""
        return self.wall.kind if self.wall.height is not None and self.effects.wall else "none"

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
        """time.scheme, or its default: for the full coupling the linearly implicit, stiffly
        accurate ros34pw2 (stable at any step on the elastic relaxation, no lag behind it,
        its step set by accuracy), ab2 for the paper's split."""
        if self.time.scheme is not None:
            return self.time.scheme
        return "ros34pw2" if self.full_coupling else "ab2"

    @property
    def step_tolerance(self):
        """The step-size controller's tolerance: time.tolerance, or the scheme's default
        (0: fixed steps of time.dt)."""
        from bemsweep.step_control import default_tolerance

        return default_tolerance(self.time_scheme) if self.time.tolerance is None else self.time.tolerance

    def check(self):
        for f in dataclasses.fields(self):
            getattr(self, f.name).check()
        if self.time.scheme is not None and SCHEMES[self.time.scheme].implicit and self.is_elastic \
                and not self.effects.deformation_velocity:
            raise InputError(f"time.scheme = {self.time.scheme!r}: linearly implicit in the elastic relaxation of "
                             "the full coupling (effects.deformation_velocity = true); the paper's split takes "
                             "euler, ab2 or rk2")
        from bemsweep.step_control import check_controller

        check_controller(self)
        elements = SOLIDS[self.particle.material].elements
        if elements and self.is_elastic and self.mesh.elements not in elements:
            raise InputError(f"mesh.elements = {self.mesh.elements!r}: particle.material = {self.particle.material!r} "
                             f"couples at the curved six-node surface with the fluid at its corners: must be "
                             f"{' or '.join(elements)}")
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
        if self.step_tolerance:  # the controller's settings, resolved; the fixed steps' record_every unread
            d["time"].update(tolerance=self.step_tolerance, record_interval=self.time.record_spacing)
            d["time"].pop("record_every")
        else:  # fixed steps, whether time.tolerance is 0 or unset
            d["time"].pop("tolerance", None)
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
        for name in set(BOUNDARY_MESH_KEYS) - set(BOUNDARIES[self.boundary].mesh_keys):
            d["mesh"].pop(name)  # another boundary's (the wall's gap resolution)
        if not self.is_elastic or self.full_coupling:  # the split's shape update only
            for k in SHAPE_UPDATE_KEYS:
                d["time"].pop(k, None)  # (None: already out as a key added later)
        for name in {k for s in SOLIDS.values() for k in s.mesh_keys} - set(SOLIDS[self.particle.material].mesh_keys):
            d["mesh"].pop(name)  # another solid's (the linear one's BEM order)
        owned = SOLIDS[self.particle.material].keys if self.is_elastic else ()
        for name in (k for k in SOLID_KEYS if k not in owned):  # the keys of solids not run
            p.pop(name, None)
        if not self.is_elastic:
            p.pop("poisson_ratio")
            p.pop("material", None)
            d["mesh"].pop("elastic_order", None)
            d["flow"].pop("capillary_number")
            d["effects"] = {"wall": self.effects.wall and self.wall.height is not None}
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
    wall = tables["wall"]
    if wall.kind == "channel" and wall.height is None and isinstance(wall.gap, (int, float)) and wall.gap > 0:
        tables["wall"] = dataclasses.replace(wall, height=wall.gap / 2)  # the centre plane, resolved
    return _with_default_step(Scene(**tables).check())


def _with_default_step(scene):
    """time.dt resolved when unset: DEFAULT_DT, or under step-size control
    DEFAULT_CONTROLLED_DT with the records every DEFAULT_DT x time.record_every."""
    t = scene.time
    if t.dt is not None:
        return scene
    if not scene.step_tolerance:
        return dataclasses.replace(scene, time=dataclasses.replace(t, dt=DEFAULT_DT))
    spacing = t.record_interval if t.record_interval is not None else DEFAULT_DT * t.record_every
    return dataclasses.replace(scene, time=dataclasses.replace(t, dt=DEFAULT_CONTROLLED_DT, record_interval=spacing))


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


UNITS_LINE = "Units: lengths in a (the equal-volume sphere's radius), times in 1/gammadot, stresses in mu gammadot."


def schema():
    """[(dotted key, default, its Key)] of every scene key, in the tables' order."""
    return [(f"{table}.{f.name}", f.default, f.metadata["key"])
            for table, cls in TABLES.items() for f in dataclasses.fields(cls)]


def describe_keys():
    """Every scene key with its default, allowed values, units and meaning (``bemsweep keys``)."""
    lines = [UNITS_LINE, ""]
    table = None
    for dotted, default, spec in schema():
        name = dotted.split(".")[0]
        if name != table:
            lines += [] if table is None else [""]
            lines.append(f"[{name}]")
            table = name
        shown = "unset" if default is None else _toml_value(default)
        lines.append(f"  {dotted:<28} = {shown:<16} {spec.units or '-':<11} {spec.allowed()}")
        lines.append(f"      {spec.meaning}")
    return "\n".join(lines)


def scene_template(values=None, header=()):
    """A scene TOML file listing every key, commented with its meaning and allowed values:
    at ``values`` ({dotted key: value}) where given (the default noted beside), else at its
    default; a key whose default is unset is written commented out with an example."""
    values = values or {}
    unknown = set(values) - {d for d, _, _ in schema()}
    if unknown:
        raise InputError(f"{sorted(unknown)[0]}: unknown scene key")
    lines = [f"# {h}" if h else "#" for h in header] + [f"# {UNITS_LINE}", "# bemsweep keys: every key, its range and units."]
    table = None
    for dotted, default, spec in schema():
        name, key_name = dotted.split(".")
        if name != table:
            lines += ["", f"[{name}]"]
            table = name
        units = f" ({spec.units})" if spec.units and spec.units != "1" else ""
        lines.append(f"# {spec.meaning}{units}: {spec.allowed()}")
        if dotted in values:
            value = values[dotted]
            note = f"  # default {'unset' if default is None else _toml_value(default)}" if value != default else ""
            lines.append(f"{key_name} = {_toml_value(value)}{note}")
        elif default is None:
            lines.append(f"# {key_name} = {_toml_value(spec.example)}")
        else:
            lines.append(f"{key_name} = {_toml_value(default)}")
    return "\n".join(lines) + "\n"
