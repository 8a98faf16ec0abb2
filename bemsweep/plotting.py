"""The regime map over Ca and aspect ratio, with the transition curve."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

from bemsweep.classify import REGIMES  # noqa: E402
from bemsweep.errors import InputError  # noqa: E402

COLOURS = {"unclassified": "#d9d9d9", "tank_treading": "#4daf4a", "tumbling": "#377eb8", "trembling": "#e41a1c"}


def plot_phase(ds, out, x="aspect_ratio", y="capillary_number"):
    """Write the regime map of a phase dataset to ``out`` (PNG or PDF)."""
    for name in (x, y):
        if name not in ds.dims:
            raise InputError(f"plot: the phase dataset has no {name} axis (axes: {', '.join(ds.dims)})")
    reg = ds["regime"]
    others = [d for d in reg.dims if d not in (x, y)]
    reg = reg.isel({d: 0 for d in others}).transpose(y, x)
    xs, ys = ds[x].values.astype(float), ds[y].values.astype(float)
    cmap = ListedColormap([COLOURS[r] for r in REGIMES])
    norm = BoundaryNorm(np.arange(len(REGIMES) + 1) - 0.5, cmap.N)
    fig, ax = plt.subplots(figsize=(6.4, 4.6), constrained_layout=True)
    ax.pcolormesh(_edges(xs), _edges(ys), reg.values, cmap=cmap, norm=norm, shading="flat")
    if "transition_aspect_ratio" in ds:
        tr = ds["transition_aspect_ratio"].isel({d: 0 for d in others if d in ds["transition_aspect_ratio"].dims})
        ax.plot(tr.values, ys, "k-o", lw=2, ms=4, label="tumbling → trembling")
    handles = [plt.Rectangle((0, 0), 1, 1, color=COLOURS[r]) for r in REGIMES]
    labels = [r.replace("_", "-") for r in REGIMES]
    if "transition_aspect_ratio" in ds:
        handles.append(ax.lines[0])
        labels.append("transition")
    ax.legend(handles, labels, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_xlabel("aspect ratio r = minor/major axis (1)")
    ax.set_ylabel("capillary number Ca = μγ̇/G (1)")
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
