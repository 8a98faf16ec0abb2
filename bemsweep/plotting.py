"""The regime map over Ca and aspect ratio, with the transition curve."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

from bemsweep.classify import REGIMES  # noqa: E402
from bemsweep.errors import InputError  # noqa: E402

COLOURS = {"unclassified": "#d9d9d9", "tank_treading": "#4daf4a", "tumbling": "#377eb8", "trembling": "#e41a1c"}


LABELS = {"aspect_ratio": "aspect ratio r = minor/major axis (1)",
          "capillary_number": "capillary number Ca = μγ̇/G (1)"}


def _pick_axes(dims):
    """x: the aspect ratio if swept; y: Ca if swept; else the sweep's other axes."""
    dims = list(dims)
    x = "aspect_ratio" if "aspect_ratio" in dims else dims[0]
    rest = [d for d in dims if d != x]
    y = "capillary_number" if "capillary_number" in rest else (rest[0] if rest else None)
    return x, y


def _label(ds, name):
    if name in LABELS:
        return LABELS[name]
    units = ds[name].attrs.get("units")
    return ds[name].attrs.get("sweep_key", name) + (f" ({units})" if units else "")


def plot_phase(ds, out):
    """Write the regime map of a phase dataset to ``out`` (PNG or PDF): aspect ratio
    across, Ca up where they are swept, any further axes at their first value."""
    reg = ds["regime"]
    if not reg.dims:
        raise InputError("plot: the phase dataset has no sweep axis")
    x, y = _pick_axes(reg.dims)
    others = [d for d in reg.dims if d not in (x, y)]
    reg = reg.isel({d: 0 for d in others})
    xs = ds[x].values.astype(float)
    if y is None:
        ys, grid = np.array([0.0]), reg.values[None, :]
    else:
        ys, grid = ds[y].values.astype(float), reg.transpose(y, x).values
    cmap = ListedColormap([COLOURS[r] for r in REGIMES])
    norm = BoundaryNorm(np.arange(len(REGIMES) + 1) - 0.5, cmap.N)
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    ax.pcolormesh(_edges(xs), _edges(ys), grid, cmap=cmap, norm=norm, shading="flat")
    handles = [plt.Rectangle((0, 0), 1, 1, color=COLOURS[r]) for r in REGIMES]
    labels = [r.replace("_", "-") for r in REGIMES]
    if "transition_aspect_ratio" in ds and y is not None and x == "aspect_ratio":
        tr = ds["transition_aspect_ratio"]
        tr = tr.isel({d: 0 for d in others if d in tr.dims})
        (line,) = ax.plot(tr.values, ys, "k-o", lw=2, ms=4)
        handles.append(line)
        labels.append("tumbling → trembling")
    ax.legend(handles, labels, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_xlabel(_label(ds, x))
    if y is not None:
        ax.set_ylabel(_label(ds, y))
    else:
        ax.set_yticks([])
    title = "regime map"
    if others:
        title += " at " + ", ".join(f"{d} = {ds[d].values[0]}" for d in others)
    ax.set_title(title)
    fig.savefig(out, dpi=150)
    plt.close(fig)
    return out


def _edges(v):
    """Cell edges around grid values (midpoints, half a step beyond the ends)."""
    if len(v) == 1:
        return np.array([v[0] - 0.5 * max(abs(v[0]), 1e-3) * 0.1, v[0] + 0.5 * max(abs(v[0]), 1e-3) * 0.1])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
