"""Plots of the outputs: the regime map of a phase dataset with the located transition, and
a trajectory's inclination, deformation, gap and outline in the shear plane (a still or a GIF)."""

import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

from bemsweep.errors import InputError, os_faults  # noqa: E402
from bemsweep.regimes import NAMES as REGIMES  # noqa: E402
from bemsweep.regimes import REGISTRY  # noqa: E402
from bemsweep.solids import SOLIDS  # noqa: E402

COLOURS = {r.name: r.colour for r in REGISTRY}
MARKERS = {r.name: r.marker for r in REGISTRY}
BACKGROUND_ALPHA = 0.25  # the filled cells only hint at the regions; the markers are the data
LINESTYLES = ("-", "--", ":", "-.")
LEGEND_TITLE = "marker: a grid point's regime\nshading: the nearest point run"
LABELS = {"aspect_ratio": "aspect ratio r = minor/major axis", "tilt": "tilt of the axis toward the vorticity",
          "capillary_number": "capillary number Ca = μγ̇/G",
          "height": "centroid height h above the wall", "gap": "channel width H between the walls"}
DPI = 150


def plot_file(path, output, animate=None, rheology=None):
    """Plot the phase dataset or trajectory in ``path``: the still to ``output`` (if given),
    a trajectory's animation to ``animate``, a phase dataset's [eta], N1, N2 to
    ``rheology`` (if given).  Returns the paths written."""
    from bemsweep.trajectory import read_output

    ds = read_output(path)
    written = []
    if rheology:
        if "intrinsic_viscosity" not in ds or "regime" not in ds:
            raise InputError(f"--rheology: {path} is not a phase dataset with intrinsic_viscosity (rebuild an "
                             "older sweep's phase.nc with bemsweep classify DIR)")
        written.append(plot_rheology(ds, rheology))
    if "time" in ds.dims and "inclination" in ds:
        if output:
            written.append(plot_trajectory(ds, output))
        if animate:
            written.append(animate_trajectory(ds, animate))
        return written
    if "regime" in ds:
        if animate:
            raise InputError(f"--animate: {path} is a phase dataset; only a trajectory can be animated")
        return written + ([plot_phase(ds, output, refinement=_refinement(path))] if output else [])
    raise InputError(f"{path}: neither a phase dataset (no 'regime') nor a trajectory (no 'time' and 'inclination')")


# ---- what a figure holds fixed -------------------------------------------------------------

def _unit(attrs):
    """The unit to print for a variable: its scale where its CF units are "1" (a length in a,
    a time in 1/gammadot: bemsweep.trajectory.unit_label), else its units; "" without."""
    from bemsweep.trajectory import unit_label

    return str(unit_label(attrs)).replace("gammadot", "γ̇")


def _fixed_keys(ds):
    """(dotted scene key -> value for every key the dataset holds fixed, the swept keys): from
    a trajectory's ``scene`` attribute, or a phase dataset's ``config`` with the defaults
    filled in (its raw tables where they do not make a scene); ({}, swept) without either."""
    from bemsweep.sweep.config import scene_at

    swept = {ds[d].attrs.get("sweep_key", d) for d in ds["regime"].dims} if "regime" in ds else set()
    try:
        if "scene" in ds.attrs:
            tables = tomllib.loads(ds.attrs["scene"])
        elif "config" not in ds.attrs:
            return {}, swept
        else:
            tables = tomllib.loads(ds.attrs["config"])
            sweep = {k: v for k, v in tables.pop("sweep", {}).items() if k != "transition"}
            swept |= set(sweep)
            first = {k: (v["start"] if isinstance(v, dict) else v[0]) for k, v in sweep.items() if v}
            last = {k: (v.get("stop", v["start"]) if isinstance(v, dict) else v[-1]) for k, v in sweep.items() if v}
            try:  # at the first grid point: the defaults filled in (the swept keys are dropped below)
                raw, tables = tables, scene_at(tables, first).to_dict()
                at_first, at_last = _dotted(tables), _dotted(scene_at(raw, last).to_dict())
                swept |= {k for k in at_first if at_first[k] != at_last.get(k)}  # derived from a swept key
            except (InputError, KeyError, TypeError, ValueError):
                pass
    except (tomllib.TOMLDecodeError, TypeError):
        return {}, swept
    return {k: v for k, v in _dotted(tables).items() if k not in swept}, swept


def _config_keys(ds):
    """The dotted keys a phase dataset's config sets (its sweep's included)."""
    try:
        tables = tomllib.loads(ds.attrs.get("config", ""))
    except tomllib.TOMLDecodeError:
        return set()
    return set(_dotted(tables)) | set(tables.get("sweep", {}))


def _dotted(tables):
    return {f"{t}.{k}": v for t, table in tables.items() if isinstance(table, dict) for k, v in table.items()}


def fixed_parameters(ds):
    """What the dataset holds fixed, in words ("" without a stored scene): :func:`_fixed_pieces`."""
    return ", ".join(_fixed_pieces(ds))


def _fixed_pieces(ds):
    """What the dataset holds fixed, a phrase each: the body, Ca, the wall (h or unbounded),
    the mesh level, the solid and its Poisson ratio, split or full coupling, the time step,
    and the orientation where it is not the default; the swept keys left out."""
    fixed, swept = _fixed_keys(ds)
    if not fixed:
        return []

    def get(key, default=None):
        return None if key in swept else fixed.get(key, default)

    out = []
    shape = get("particle.shape")
    if shape == "ellipsoid" and get("particle.semi_axes") is not None:
        out.append(f"ellipsoid {_numbers(get('particle.semi_axes'))} a")
    elif shape:
        out.append(shape)
    if shape != "sphere" and get("particle.aspect_ratio") is not None:
        out.append(f"r = {get('particle.aspect_ratio'):g}")
    if shape != "sphere":
        for key, symbol in (("particle.orientation", "orientation"), ("particle.tilt", "tilt")):
            v = get(key, 0.0)
            if v is not None and np.any(np.asarray(v, float) != 0.0):
                out.append(f"{symbol} = {_numbers(v)}°")
    if get("flow.capillary_number") is not None:
        out.append(f"Ca = {get('flow.capillary_number'):g}")
    height, wall_on = get("wall.height"), get("effects.wall", True)
    if "effects.wall" in swept:
        out += [f"h = {height:g} a where the wall is on"] if height is not None else []
    elif "wall.height" not in swept:
        out.append(f"h = {height:g} a" if height is not None and wall_on else "unbounded")
    elif "wall.gap" in swept and get("wall.kind") == "channel" and "wall.height" not in _config_keys(ds):
        out.append("at the centre plane")
    if get("wall.gap") is not None and wall_on and "wall.gap" not in swept:
        out.append(f"between walls {get('wall.gap'):g} a apart")
    if get("mesh.level") is not None:
        out.append(f"level {get('mesh.level')} ({20 * 4 ** get('mesh.level')} elements)")
    if get("effects.elasticity", True) is False or get("flow.capillary_number") == 0:
        out.append("rigid")
    else:
        if get("particle.material"):
            out.append(f"{get('particle.material').replace('_', '-').replace('hookean', 'Hookean')} solid")
        if get("particle.poisson_ratio") is not None:
            out.append(f"ν = {get('particle.poisson_ratio'):g}")
        coupling = get("effects.deformation_velocity", False)
        if coupling is not None:
            out.append("full coupling" if coupling else "split coupling (the paper's)")
    if get("time.dt") is not None:
        out.append(f"γ̇Δt = {get('time.dt'):g}")
    return out


def _numbers(v):
    return f"{float(v):g}" if np.ndim(v) == 0 else "[" + ", ".join(f"{float(x):g}" for x in v) + "]"


def _fixed_title(fig, ds, first, beside=0.0):
    """The figure's title: ``first``, then what is held fixed, wrapped to the figure less
    ``beside`` inches on either side (a legend outside the axes: the title is centred)."""
    pieces = _fixed_pieces(ds)
    width = int((fig.get_figwidth() - 2 * beside) * 12)  # characters of 9 pt text per inch, about
    rows = []
    for piece in ["held fixed: " + pieces[0]] + pieces[1:] if pieces else []:  # broken between the pieces only
        if rows and len(rows[-1]) + len(piece) + 2 <= width:
            rows[-1] += ", " + piece
        else:
            rows.append(piece)
    text = "\n".join(filter(None, [first, ",\n".join(rows)]))
    if text:
        fig.suptitle(text, fontsize=9)


# ---- the rheology --------------------------------------------------------------------------

RHEOLOGY = (("intrinsic_viscosity", "[η] = S_xz / (μγ̇V)"), ("normal_stress_1", "N₁ = (S_xx − S_zz) / (μγ̇V)"),
            ("normal_stress_2", "N₂ = (S_zz − S_yy) / (μγ̇V)"))


def plot_rheology(ds, out):
    """Write [eta], N1 and N2 of a phase dataset against Ca to ``out`` (:func:`_rheology_figure`)."""
    fig, _ = _rheology_figure(ds)
    return _save(fig, out)


def _neo_hookean_sphere_theory(axes, ca_max, points=10):
    """The exact steady sphere of an incompressible neo-Hookean solid (unbounded;
    bemsweep.ellipsoid_theory) on each panel."""
    from bemsweep.ellipsoid_theory import steady_sphere_rheology

    ca = np.linspace(ca_max / points, ca_max, points)
    values = np.array([steady_sphere_rheology(c) for c in ca]).T
    for ax, at_rest, y in zip(axes, (2.5, 0.0, 0.0), values):
        ax.plot(np.r_[0.0, ca], np.r_[at_rest, y], "k--", lw=1, label="neo-Hookean sphere, exact (unbounded)")


def _rheology_figure(ds):
    """[eta], N1 and N2 against Ca (or the first axis), one line per combination of the
    other axes, the spread over the periods as error bars, markers by regime; beside them
    the sphere's small-Ca theory (docs/theory.md section 8): [eta] = 5/2, and N1 = 25 Ca / 2
    where the config has the full coupling."""
    dims = list(ds["regime"].dims)
    x = "capillary_number" if "capillary_number" in dims else dims[0]
    others = [d for d in dims if d != x]
    lines = list(np.ndindex(*(ds.sizes[d] for d in others)))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    xs = ds[x].values.astype(float)
    for k, at in enumerate(lines):
        sel = ds.isel(dict(zip(others, at)))
        label = ", ".join(_value(ds, d, sel[d].values) for d in others) or None
        colour = f"C{k % 10}"
        for ax, (name, _) in zip(axes, RHEOLOGY):
            y, err = sel[name].values, sel[f"{name}_spread"].values if f"{name}_spread" in sel else None
            ax.errorbar(xs, y, yerr=err, color=colour, lw=1.2, capsize=2, label=label)
            for code, regime in enumerate(REGIMES):
                hit = sel["regime"].values == code
                ax.plot(xs[hit], y[hit], ls="none", marker=MARKERS[regime], color=colour, mec="k", mew=0.4, ms=5)
    if x == "capillary_number":
        ca = np.linspace(0.0, xs.max(), 50)
        axes[0].plot(ca, np.full_like(ca, 2.5), "k:", lw=1, label="sphere, Ca → 0: 5/2 (Einstein)")
        fixed, _ = _fixed_keys(ds)
        solid = SOLIDS.get(fixed.get("particle.material"))
        if solid and solid.exact_theory and fixed.get("particle.poisson_ratio") == 0.5:
            _neo_hookean_sphere_theory(axes, xs.max())
        elif fixed.get("effects.deformation_velocity") is True:
            axes[1].plot(ca, 12.5 * ca, "k:", lw=1, label="elastic sphere, small Ca: 25 Ca / 2")
    for ax, (name, title) in zip(axes, RHEOLOGY):
        ax.set_xlabel(_label(ds, x))
        ax.set_title(title, fontsize=10)
    for ax in axes[1:]:  # the normal stress differences of a rigid particle average to zero
        ax.axhline(0.0, color="0.8", lw=0.6, zorder=0)
    _rheology_legend(fig, axes, ds, len(lines))
    _fixed_title(fig, ds, "particle stresslet per volume, averaged over whole periods", beside=2.6)
    return fig, axes


def _rheology_legend(fig, axes, ds, count):
    """One legend beside the panels (outside them: it covers no data): each measured line's
    colour, each regime's marker, each theory line, under a bold heading each."""
    from matplotlib.lines import Line2D

    headings = []

    def heading(text):
        headings.append(Line2D([], [], ls="none", label=text))
        return headings[-1]

    handles = [heading("measured (bars: spread over the periods)")]
    handles += [Line2D([], [], color=f"C{k % 10}", lw=1.2, label=label)
                for k, label in enumerate(c.get_label() for c in axes[0].containers[:count])]
    for h in handles[1:]:
        if h.get_label().startswith("_"):  # a sweep of Ca alone: its one line
            h.set_label("measured")
    present = np.unique(ds["regime"].values)
    handles += [heading("regime of the point (marker)")]
    handles += [Line2D([], [], ls="none", marker=MARKERS[r], color="0.75", mec="k", mew=0.4, ms=5,
                       label=r.replace("_", "-")) for code, r in enumerate(REGIMES) if code in present]
    theory = {line.get_label(): line for ax in axes for line in ax.get_lines()
              if not line.get_label().startswith("_") and line.get_linestyle() in (":", "--")}
    if theory:
        handles += [heading("theory")] + [Line2D([], [], color="k", ls=line.get_linestyle(), lw=1, label=label)
                                          for label, line in theory.items()]
    legend = fig.legend(handles=handles, loc="outside right upper", fontsize=7, handlelength=1.8)
    for text, h in zip(legend.get_texts(), handles):
        if h in headings:
            text.set_fontweight("bold")


def _refinement(path):
    """The optional "refinement" group of a phase file, or None where it is absent."""
    try:
        with xr.open_dataset(path, group="refinement", engine="netcdf4") as ref:
            return ref.load()
    except (OSError, KeyError):
        return None


def _save(fig, out):
    with os_faults(f"cannot write {out}"):
        fig.savefig(out, dpi=DPI)
    plt.close(fig)
    return out


# ---- the phase map -------------------------------------------------------------------------

def plot_phase(ds, out, refinement=None):
    """Write the regime map of a phase dataset to ``out`` (PNG or PDF)."""
    fig, _ = _phase_figure(ds, refinement)
    return _save(fig, out)


def _pick_axes(dims):
    """x: the aspect ratio if swept, else the tilt; y: Ca if swept; else the sweep's other axes."""
    dims = list(dims)
    x = next((d for d in ("aspect_ratio", "tilt") if d in dims), dims[0])
    rest = [d for d in dims if d != x]
    y = "capillary_number" if "capillary_number" in rest else (rest[0] if rest else None)
    return x, y


def _units(ds, name):
    units = _unit(ds[name].attrs)
    return f" ({units})" if units else ""


def _label(ds, name):
    return LABELS.get(name, ds[name].attrs.get("sweep_key", name)) + _units(ds, name)


def _value(ds, name, v):
    if ds[name].dtype == bool:  # a switch such as effects.wall: its key and TOML value
        return f"{ds[name].attrs.get('sweep_key', name)} = {'true' if v else 'false'}"
    if ds[name].dtype.kind in "USO":  # a choice such as particle.shape
        return f"{name} = {v}"
    if f"{name}_value" in ds:  # a vector axis: its index's vector
        return f"{name} = {list(ds[f'{name}_value'].values[int(v)])}"
    units = _unit(ds[name].attrs)
    return f"{name} = {float(v):g}" + (f" {units}" if units not in ("", "1") else "")


#: with two or more further axes of at most this many combinations, one panel each
MAX_PANELS = 6


def _phase_figure(ds, refinement=None):
    """The regime map: grid points as markers by regime over lightly filled cells, the located
    transition(s) with their brackets as error bars; aspect ratio (else the tilt) across and
    Ca up where swept.  Further axes: one panel per combination where there are two or more
    with at most MAX_PANELS combinations (returns the panels); else at their first value,
    with one transition line per value of a single short extra axis."""
    if not ds["regime"].dims:
        raise InputError("plot: the phase dataset has no sweep axis")
    x, y = _pick_axes(ds["regime"].dims)
    ds = ds.sortby([d for d in (x, y) if d])  # cell edges need increasing coordinates
    others = [d for d in ds["regime"].dims if d not in (x, y)]
    count = int(np.prod([ds.sizes[d] for d in others]))
    if len(others) < 2 or count > MAX_PANELS:
        fig, ax = plt.subplots(figsize=(7.6, 4.6), constrained_layout=True)
        _phase_panel(ax, ds, x, y, others, None, refinement)
        _fixed_title(fig, ds, "")
        return fig, ax
    columns = min(count, 2)
    rows = -(-count // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns + 2.2, 3.9 * rows), constrained_layout=True,
                             squeeze=False)
    for ax, index in zip(axes.flat, np.ndindex(*(ds.sizes[d] for d in others))):
        _phase_panel(ax, ds, x, y, others, dict(zip(others, index)), refinement, legend=False)
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    legend = {}  # one legend for every panel: what any of them draws, once
    for ax in axes.flat[:count]:
        legend.update({label: h for h, label in zip(*ax.get_legend_handles_labels())})
    fig.legend(legend.values(), legend.keys(), loc="outside right upper", fontsize=8, title=LEGEND_TITLE,
               title_fontsize=8)
    _fixed_title(fig, ds, "")
    return fig, axes


def _phase_panel(ax, ds, x, y, others, at, refinement, legend=True):
    """One regime map on ``ax``: the other axes at the indices ``at`` (None: their first
    values, with a transition line per value of a single short extra axis)."""
    fixed = at if at is not None else {d: 0 for d in others}
    reg = ds["regime"].isel(fixed)
    xs = ds[x].values.astype(float)
    ys = ds[y].values.astype(float) if y else np.zeros(1)
    grid = reg.transpose(y, x).values if y else reg.values[None, :]
    logx, logy = _log_spaced(xs), _log_spaced(ys)
    ran = _ran(ds, fixed, x, y)
    _shade(ax, (xs, logx), (ys, logy) if y else None, grid, ran)
    gx, gy = np.meshgrid(xs, ys)
    ref = _refinement_points(refinement, ds, x, y, fixed)
    present = set(np.unique(grid[ran])) | (set(np.unique(ref[2])) if ref else set())
    for code, name in enumerate(REGIMES):  # the legend names only the regimes drawn
        sel = (grid == code) & ran
        ax.plot(gx[sel], gy[sel], ls="none", marker=MARKERS[name], color=COLOURS[name], mec="k", mew=0.5, ms=7,
                label=name.replace("_", "-") if code in present else "_nolegend_")
    if not ran.all():
        ax.plot(gx[~ran], gy[~ran], ls="none", marker="o", mfc="none", mec="0.5", ms=5, gid="not run",
                label="not run (no record yet)")
    if ref:
        rx, ry, rr = ref
        for code, name in enumerate(REGIMES):
            sel = rr == code
            ax.plot(rx[sel], ry[sel], ls="none", marker=MARKERS[name], color=COLOURS[name], mec="k", mew=0.3,
                    ms=3.5, gid="refinement")
        ax.plot([], [], ls="none", marker="o", color="0.4", ms=3.5, label="refinement runs (small, marker by regime)")
    # one transition line per value of a single short extra axis; else only the panel's values
    steps = (range(ds.sizes[others[0]]) if at is None and len(others) == 1 and ds.sizes[others[0]] <= len(LINESTYLES)
             else [None])
    for axis in (x, y):
        name = f"transition_{axis}"
        if not axis or name not in ds:
            continue
        for k in steps:
            where = fixed if k is None else {others[0]: k}
            _transition(ax, ds, name, axis == x, xs if axis == y else ys, where, LINESTYLES[k or 0],
                        None if k is None else _value(ds, others[0], ds[others[0]].values[k]))
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), borderaxespad=0, fontsize=8, title=LEGEND_TITLE,
                  title_fontsize=8)
    ax.set_xlabel(_label(ds, x))
    if logx:
        ax.set_xscale("log")
    if y:
        ax.set_ylabel(_label(ds, y))
        if logy:
            ax.set_yscale("log")
    else:
        ax.set_yticks([])
    title = "regime map"
    if others:
        title += " at " + ", ".join(_value(ds, d, ds[d].values[i]) for d, i in fixed.items())
        if len(steps) > 1:
            title += f";\ntransition at each {others[0]}"
    ax.set_title(title, fontsize=10)


def _refinement_points(ref, ds, x, y, fixed):
    """The refinement runs in the plotted slice (the other axes at the indices ``fixed``) as
    (x, y, regime) arrays, or None."""
    if ref is None or x not in ref or "regime" not in ref:
        return None
    keep = np.ones(ref["regime"].shape, bool)
    for d, i in fixed.items():
        if d in ref:
            keep &= ref[d].values == ds[d].values[i]
    rx = ref[x].values.astype(float)[keep]
    ry = ref[y].values.astype(float)[keep] if y and y in ref else np.zeros(keep.sum())
    return rx, ry, ref["regime"].values[keep]


def _transition(ax, ds, name, along_x, across, at, ls, suffix):
    """One transition line with its bracket (``<name>_bounds``, if any) as error bars."""
    tr = ds[name]
    tr = tr.isel({d: i for d, i in at.items() if d in tr.dims})
    value = np.broadcast_to(tr.values.astype(float), across.shape)
    err = None
    bounds = tr.attrs.get("bounds", f"{name}_bounds")
    if bounds in ds:
        b = ds[bounds].isel({d: i for d, i in at.items() if d in ds[bounds].dims}).values.astype(float)
        b = np.broadcast_to(b, across.shape + (2,))
        err = np.clip(np.stack([value - b[..., 0], b[..., 1] - value]), 0, None)  # NaN stays NaN
    label = f"transition in {name[len('transition_'):].replace('_', ' ')}"
    label += (" ± bracket" if err is not None else "") + (f", {suffix}" if suffix else "")
    px, py = (value, across) if along_x else (across, value)
    grid = f"{name}_grid_bounds"
    if grid in ds and int(ds[f"{name}_runs"].sum()) > 0:  # refined: the grid-only answer beside it
        g = ds[grid].isel({d: i for d, i in at.items() if d in ds[grid].dims}).values.astype(float)
        g = np.broadcast_to(g, across.shape + (2,)).mean(axis=-1)
        gx, gy = (g, across) if along_x else (across, g)
        ax.plot(gx, gy, color="0.45", ls=ls, lw=1, marker="d", ms=3,
                label="grid only (midpoint of neighbours)" + (f", {suffix}" if suffix else ""))
    ax.errorbar(px, py, xerr=err if along_x else None, yerr=None if along_x else err, color="k", ls=ls, lw=1.6,
                marker="o", ms=3.5, capsize=3, elinewidth=1, label=label)


def _log_spaced(v):
    """Whether sweep values look geometric (a decade or more, steadier ratios than steps)."""
    v = np.sort(v)
    if len(v) < 3 or v[0] <= 0 or v[-1] / v[0] < 10:
        return False
    lin, log = np.diff(v), np.diff(np.log(v))
    return np.std(log) / np.mean(log) < np.std(lin) / np.mean(lin)


def _ran(ds, fixed, x, y):
    """Which grid points of the slice ran (a record; status not "missing"), as the (y, x) grid."""
    if "status" not in ds:
        shape = (ds.sizes[y] if y else 1, ds.sizes[x])
        return np.ones(shape, bool)
    meanings = ds["status"].attrs.get("flag_meanings", "missing").split()
    missing = meanings.index("missing") if "missing" in meanings else -1
    status = ds["status"].isel(fixed)
    status = status.transpose(y, x).values if y else status.values[None, :]
    return status != missing


def _shade(ax, x, y, grid, ran):
    """The regions lightly filled, each grid point's cell in its regime's colour, only for
    points that ran: the cells end at the midpoints between neighbours and at the outermost
    values themselves, so the shading claims no regime past what ran (half a step beyond the
    last Ca would be an extrapolation); an axis of one value gets markers only.  ``x``, ``y``:
    (values, log-spaced?); ``y`` None without a y axis."""
    if len(x[0]) < 2 or (y is not None and len(y[0]) < 2):
        return None
    ex = _edges(*x)
    ey = _edges(*y) if y is not None else np.array([-1.0, 1.0])  # no y axis: a band
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_where(~ran, grid), shading="flat", alpha=BACKGROUND_ALPHA,
                         cmap=matplotlib.colors.ListedColormap([COLOURS[r] for r in REGIMES]), vmin=-0.5,
                         vmax=len(REGIMES) - 0.5)
    mesh.sticky_edges.x.clear()  # margins beyond the outermost points: their markers whole, unshaded
    mesh.sticky_edges.y.clear()
    return mesh


def _edges(v, log=False):
    """Cell edges around increasing grid values: the (geometric) midpoints, and the end values themselves."""
    mid = np.sqrt(v[1:] * v[:-1]) if log else 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0]], mid, [v[-1]]])


# ---- trajectories --------------------------------------------------------------------------

def _xz(da):
    """The x and z components of a (..., component) array."""
    if "component" in da.coords and da["component"].dtype.kind in "US":
        return da.sel(component="x").values, da.sel(component="z").values
    return da.isel(component=0).values, da.isel(component=2).values


def _boundary(ds):
    """A trajectory's boundary component, from its scene (unbounded without one)."""
    from bemsweep.boundaries import UNBOUNDED, boundary_of
    from bemsweep.scene import scene_from_dict

    try:
        return boundary_of(scene_from_dict(tomllib.loads(ds.attrs["scene"])))
    except (KeyError, InputError, tomllib.TOMLDecodeError):
        return UNBOUNDED


def _uses_nodes(ds):
    return "nodes" in ds and ds.sizes.get("shape_time", 0) > 0


def _ellipse(D, theta, n=100):
    """The shear-plane section of equal area π (the equal-volume sphere's) with axes ratio
    L/B = (1 + D)/(1 - D), its major axis at theta (degree) from +x toward +z."""
    L = np.sqrt((1 + D) / (1 - D))
    phi = np.linspace(0, 2 * np.pi, n)
    a, b, th = L * np.cos(phi), np.sin(phi) / L, np.radians(theta)
    return a * np.cos(th) - b * np.sin(th), a * np.sin(th) + b * np.cos(th)


def _outlines(ds, count, period=np.nan):
    """Up to ``count`` outlines (t, x - x_c, z) at the times :func:`_outline_picks` gives: the
    convex hull of the saved mesh nodes projected on x-z, else the equivalent ellipse from D
    and theta.  x is taken from the centroid so that the drift along the flow does not
    stretch the view."""
    from scipy.spatial import ConvexHull

    nodes = _uses_nodes(ds)
    t = ds["time"].values.astype(float)
    times = ds["shape_time"].values.astype(float) if nodes else t
    cx, cz = _xz(ds["centroid"])
    out = []
    for i in _outline_picks(times, count, period):
        xc, zc = np.interp(times[i], t, cx), np.interp(times[i], t, cz)
        if nodes:
            px, pz = _xz(ds["nodes"].isel(shape_time=i))
            p = np.column_stack([px, pz])
            v = p[ConvexHull(p).vertices]
            x, z = np.append(v[:, 0], v[0, 0]) - xc, np.append(v[:, 1], v[0, 1])
        else:
            D, theta = ds["taylor_deformation"].values[i], ds["inclination"].values[i]
            if not (np.isfinite(D) and np.isfinite(theta) and 0 <= D < 1):
                continue
            x, z = _ellipse(D, theta)
            z = z + zc
        if np.isfinite(zc):
            out.append((times[i], x, z))
    return out


#: outlines whose phases are this close (a fraction of the period) count as the same phase
PHASE_TIE = 0.02


def _outline_picks(times, count, period=np.nan):
    """Indices into ``times`` of up to ``count`` outlines, in time order.  With a ``period``
    the record covers: the times nearest the phases k/count of one period before the last
    (the latest of near ties: the settled orbit), since outlines spread evenly over a run
    of nearly whole periods all catch one phase, and a large swing of D looks steady; else
    evenly in time."""
    if len(times) <= count:
        return np.arange(len(times))
    even = np.unique([np.argmin(np.abs(times - p)) for p in np.linspace(times[0], times[-1], count)])
    if not (np.isfinite(period) and 0 < period <= times[-1] - times[0]):
        return even
    phase = _phase(times, times[-1], period)
    picks = set()
    for k in range(count):
        d = np.abs(phase - k / count)
        d = np.minimum(d, 1 - d)
        picks.add(int(np.flatnonzero(d <= d.min() + PHASE_TIE)[-1]))
    for i in even[::-1]:  # saved shapes about a period apart have fewer phases: the latest even times too
        if len(picks) >= count:
            break
        picks.add(int(i))
    return np.array(sorted(picks))


def _phase(t, t_ref, period):
    """(t - t_ref) / period mod 1."""
    return np.mod((np.asarray(t, float) - t_ref) / period, 1.0)


def _period(ds):
    """The trajectory's period (1/gammadot): its stored classification's, else classified now;
    NaN where steady or unknown."""
    from bemsweep.classify import classify_regime

    if "classification_period" in ds.attrs:
        try:
            return float(ds.attrs["classification_period"])  # "nan" where steady
        except (TypeError, ValueError):
            return np.nan
    try:
        return float(classify_regime(ds).period)
    except (InputError, KeyError, ValueError, IndexError):
        return np.nan


def _outline_title(ds):
    return ("convex hull of the mesh nodes" if _uses_nodes(ds) else "equivalent ellipse from D and θ") + \
        " in the shear plane"


def _shape_axes(ax, ds, shapes):
    """Equal-aspect x-z axes around ``shapes``, with the boundary's walls drawn."""
    xs = np.concatenate([s[1] for s in shapes]) if shapes else np.array([-1.0, 1.0])
    zs = np.concatenate([s[2] for s in shapes]) if shapes else np.array([-1.0, 1.0])
    boundary = _boundary(ds)
    pad = 0.2 * max(np.ptp(zs), 1.0)  # from the height only: a strip of outlines is wide
    lo, hi = boundary.extent(zs.min() - pad, zs.max() + pad, pad)
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(lo, hi)
    boundary.draw(ax, lo, hi)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x − x_c (a)")
    ax.set_ylabel("z (a)")


def _check_trajectory(ds):
    if ds.sizes["time"] == 0:
        raise InputError("plot: the trajectory has no time steps")


def plot_trajectory(ds, out):
    """Write a trajectory's θ(t), D(t), gap(t) (where there is a wall) and its outline at a
    few times to ``out`` (PNG or PDF)."""
    fig, _ = _trajectory_figure(ds)
    return _save(fig, out)


def _has_axis(ds):
    """Whether the record has the body's 3-D axis (records from before it do not)."""
    return "symmetry_axis" in ds and bool(np.isfinite(ds["symmetry_axis"].values).any())


def _axis_view(ax, ds, along):
    """The symmetry axis's path on the unit sphere, seen orthographically along ``along``
    ("y": from the vorticity, the shear plane face on; "x": from the flow), in the sense
    that faces the viewer (a sense flip breaks the line), its start and end marked."""
    p = ds["symmetry_axis"].values
    k = {"x": 0, "y": 1}[along]
    p = p * np.where(p[:, k:k + 1] < 0, -1.0, 1.0)
    u, v = (p[:, 0], p[:, 2]) if along == "y" else (p[:, 1], p[:, 2])
    flip = np.flatnonzero(np.abs(np.diff(u)) + np.abs(np.diff(v)) > 0.5) + 1
    circle = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(circle), np.sin(circle), color="0.6", lw=0.8)
    ax.plot(np.insert(u, flip, np.nan), np.insert(v, flip, np.nan), color="k", lw=0.8)
    finite = np.flatnonzero(np.isfinite(p).all(axis=1))
    if finite.size:
        ax.plot(u[finite[0]], v[finite[0]], "o", color="C2", ms=5, label="start")
        ax.plot(u[finite[-1]], v[finite[-1]], "s", color="C3", ms=5, label="end")
    if along == "y":
        ax.set_xlabel("x (flow)", fontsize=8)
        ax.set_title("axis seen from the vorticity\n(rim: in the shear plane)", fontsize=8)
    else:
        ax.set_xlabel("y (vorticity)", fontsize=8)
        ax.set_title("axis seen from the flow\n(centre: along the flow)", fontsize=8)
    ax.set_ylabel("z (gradient)", fontsize=8)
    ax.set_xlim(-1.1, 1.1)
    ax.set_ylim(-1.1, 1.1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)  # off the sphere


def _trajectory_figure(ds, count=5):
    """Time series in a row on top; below, the outlines side by side in time order (overlaid,
    a tumbling particle's outlines one period apart would hide each other); with the 3-D axis,
    its angle to the vorticity over time and its path on the unit sphere seen from the
    vorticity and from the flow."""
    _check_trajectory(ds)
    t = ds["time"].values
    series = [("inclination", "inclination θ (degree)"), ("taylor_deformation", "Taylor deformation D (1)")]
    axis = _has_axis(ds)
    if axis:
        series.append(("vorticity_angle", "axis to the vorticity (degree)"))
    if _boundary(ds).walls:
        series.append(("gap", "gap to the wall (a)"))
    names = [s for s, _ in series]
    top, bottom = names + (["view_y"] if axis else []), ["shape"] * len(names) + (["view_x"] if axis else [])
    fig, axes = plt.subplot_mosaic([top, bottom], figsize=(11 + 2.6 * axis, 6.6), constrained_layout=True,
                                   height_ratios=[1, 1.3])
    period = _period(ds)
    shapes = _outlines(ds, count, period)
    phased = len(shapes) > 1 and np.isfinite(period) and period <= t[-1] - t[0]
    colours = plt.cm.viridis(np.linspace(0, 0.85, max(len(shapes), 1)))
    for name, label in series:
        ax = axes[name]
        ax.plot(t, ds[name].values, color="k", lw=1.2)
        for (ts, _, _), c in zip(shapes, colours):  # where the outlines below were taken
            ax.axvline(ts, color=c, lw=0.8, alpha=0.8)
        ax.set_ylabel(label, fontsize=9)
        ax.set_xlabel("time t (1/γ̇)", fontsize=9)
    if axis:
        axes["vorticity_angle"].set_ylim(-3, 93)
        _axis_view(axes["view_y"], ds, "y")
        _axis_view(axes["view_x"], ds, "x")
    ax = axes["shape"]
    step = 1.3 * max([np.ptp(x) for _, x, _ in shapes] + [2.0])
    strip = [(ts, x + k * step, z) for k, (ts, x, z) in enumerate(shapes)]
    _shape_axes(ax, ds, strip)
    for (ts, x, z), c in zip(strip, colours):
        phase = f", phase {_phase(ts, shapes[0][0], period):.2f}" if phased else ""
        ax.plot(x, z, color=c, lw=1.5, label=f"t = {ts:.3g}{phase}" + _off_plane(ds, ts))
    ax.set_xticks(step * np.arange(len(shapes)), [f"{ts:.3g}" for ts, _, _ in shapes])
    ax.set_xlabel("outline at time t (1/γ̇), side by side, each about its centroid; lengths in a as on z")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_title(_outline_title(ds) + (f",\nspread over one period P = {period:.3g}/γ̇ (phase: (t − t₁)/P mod 1)"
                                       if phased else ", evenly in time"), fontsize=10)
    regime = ds.attrs.get("classification_regime")
    first = "trajectory" + (f", classified {regime}" if regime else "")
    if not _fixed_pieces(ds):  # no stored scene: the Ca the file states
        ca = ds.attrs.get("capillary_number")
        first += f", Ca = {float(ca):g}" if isinstance(ca, (int, float, np.number)) else ""
    _fixed_title(fig, ds, first)
    return fig, axes


#: an axis farther than this (degrees) from the shear plane makes an outline a shadow: said so
OFF_PLANE = 1.0


def _off_plane(ds, ts):
    """", axis 52° out of the plane" where the body's axis is off the shear plane at ``ts``."""
    if "vorticity_angle" not in ds:
        return ""
    alpha = float(np.interp(ts, ds["time"].values, ds["vorticity_angle"].values))
    return f", axis {90 - alpha:.0f}° out of the plane" if 90 - alpha > OFF_PLANE else ""


def animate_trajectory(ds, out, max_frames=120, fps=15):
    """Write the outline over time as a GIF (Pillow): at most ``max_frames`` frames, evenly
    subsampled from the saved shapes, or from the time steps for the equivalent ellipse."""
    _check_trajectory(ds)
    shapes = _outlines(ds, max_frames)
    if not shapes:
        raise InputError("--animate: the trajectory has no finite outline to draw")
    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    _shape_axes(ax, ds, shapes)
    (line,) = ax.plot([], [], color="C0", lw=2)
    what = _outline_title(ds)

    def frame(k):
        ts, x, z = shapes[k]
        line.set_data(x, z)
        ax.set_title(f"t = {ts:.3g} (1/γ̇)\n{what}", fontsize=9)
        return (line,)

    anim = FuncAnimation(fig, frame, frames=len(shapes), blit=False)
    with os_faults(f"cannot write {out}"):
        anim.save(out, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return out
