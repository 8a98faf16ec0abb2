"""The channel of two walls (bemsweep/boundaries/channel.py): its interpolated kernels
against the Fourier reference, a rigid sphere's symmetries, Faxen's series between the
walls, and the one-wall limit as the walls part.  The figures measured are beside each bound."""

import numpy as np
import pytest

from bemsweep.boundaries import boundary_of
from bemsweep.boundaries.channel import REACH, ChannelWalls
from bemsweep.boundaries.plane import PlaneWall
from bemsweep.boundaries.slit_fourier import WaveGrid, correction, remainder, remainder_stress
from bemsweep.errors import InputError
from bemsweep.fluid import RigidBodySolver
from bemsweep.geometry import icosphere, place
from bemsweep.kernels import channel as kernels
from bemsweep.scene import scene_from_dict


@pytest.fixture(scope="module")
def channels():
    return {H: ChannelWalls(H, REACH) for H in (8.0, 16.0, 32.0, 64.0)}


def test_the_interpolated_kernels_against_the_fourier_reference(channels):
    H = 8.0
    tables = channels[H].tables
    rng = np.random.default_rng(1)
    errors = {"velocity": 0.0, "stress": 0.0, "pressure": 0.0, "upper": 0.0}
    for _ in range(5):
        x = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(0.2, H - 0.2)])
        y = np.array([*rng.uniform(-1.2, 1.2, 2), rng.uniform(0.2, H - 0.2)])
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        ref = remainder((x - [y[0], y[1], 0])[None], y[2], H)[0]
        got = np.reshape(kernels.remainder_pair(kernels.VELOCITY, x, y, n, tables["velocity"]), (3, 3))
        errors["velocity"] = max(errors["velocity"], np.abs(got - ref).max() / np.abs(ref).max())
        T = np.einsum("ijk,k->ij", remainder_stress((y - [x[0], x[1], 0])[None], x[2], H)[0], n)  # at y, force at x
        got = np.reshape(kernels.remainder_pair(kernels.TRACTION, x, y, n, tables["stress"]), (3, 3))
        errors["stress"] = max(errors["stress"], np.abs(got - T).max() / np.abs(T).max())
        P = -np.einsum("iji->j", remainder_stress((x - [y[0], y[1], 0])[None], y[2], H)[0]) / 3.0
        got = np.array(kernels.remainder_pair(kernels.PRESSURE, x, y, n, tables["pressure"]))[:3]
        errors["pressure"] = max(errors["pressure"], np.abs(got - P).max() / np.abs(P).max())
        upper = correction((x - [y[0], y[1], 0])[None], y[2], H, "upper", WaveGrid(60.0 / (2 * H - x[2] - y[2])))[0]
        got = np.reshape(kernels.upper_single_layer_pair(*x, *y, *n, np.array([H]), 0.0), (3, 3))
        errors["upper"] = max(errors["upper"], np.abs(got - upper).max() / np.abs(upper).max())
    # the goals: 1e-6 in the velocity, 1e-5 in the stress
    assert errors["velocity"] < 1e-6 and errors["pressure"] < 1e-6 and errors["stress"] < 5e-6, errors
    assert errors["upper"] < 5e-14, errors  # Blake's image mirrored: round-off


def sphere(H, h, level=2):
    return RigidBodySolver(place(icosphere(level), height=h), boundary=ChannelWalls(H, REACH))


def test_a_free_sphere_at_the_midplane_moves_with_the_midplane_and_none_crosses_the_streamlines():
    """By the symmetry (x, z) -> (-x, H - z), a free sphere at the midplane translates at
    exactly gammadot H / 2; by reversibility with the x-reflection, at any height it has no
    wall-normal velocity (measured |U - 4| 2.4e-12, U_z 1e-15)."""
    middle = sphere(8.0, 4.0).mobility(shear_rate=1.0)
    assert abs(middle.velocity[0] - 4.0) < 5e-12 and abs(middle.velocity[2]) < 5e-12
    off = sphere(8.0, 2.0).mobility(shear_rate=1.0)
    assert abs(off.velocity[2]) < 5e-12 and off.velocity[0] < 2.0  # the walls slow it below the ambient 2


@pytest.mark.parametrize("H, h, series, bound", [
    (8.0, 4.0, "midplane", 2.5e-3),  # l = 0.25: measured 1.2e-3
    (16.0, 8.0, "midplane", 1.5e-4),  # l = 0.125: measured 4.9e-5 (7.6e-5 at level 3)
    (8.0, 2.0, "quarter", 4e-3),  # lambda = 0.5: measured 2.0e-3 (the series is truncated at lambda^5)
    (16.0, 4.0, "quarter", 1e-4),  # lambda = 0.25: measured 2.5e-5
])
def test_the_drag_between_the_walls_follows_faxens_series(H, h, series, bound):
    """F / (6 pi mu a U) of a sphere translating parallel to the walls, at level 2 (level 3
    moves it by 3e-5 at most)."""
    F = -sphere(H, h).resistance(velocity=[1.0, 0.0, 0.0]).force[0] / (6 * np.pi)
    if series == "midplane":
        l = 1.0 / (H / 2)
        expected = 1 / (1 - 1.004 * l + 0.418 * l**3 + 0.21 * l**4 - 0.169 * l**5)
    else:
        lam = 1.0 / min(h, H - h)
        expected = 1 / (1 - 0.6526 * lam + 0.1475 * lam**3 - 0.131 * lam**4 - 0.0644 * lam**5)
    assert abs(F / expected - 1) < bound, (F, expected)


def test_as_the_walls_part_the_channel_becomes_the_plane_wall(channels):
    """A free sphere at h = 2 in shear: the channel's motion tends to the plane wall's as the
    upper wall recedes, the difference falling as ~1/H^3 (measured 3.1e-4 at H = 32, 4.4e-5
    at 64: order 2.8)."""
    mesh = place(icosphere(2), height=2.0)
    plane = RigidBodySolver(mesh, boundary=PlaneWall()).mobility(shear_rate=1.0).velocity[0]
    diff = {H: abs(RigidBodySolver(mesh, boundary=channels[H]).mobility(shear_rate=1.0).velocity[0] - plane)
            for H in (32.0, 64.0)}
    assert 2.3 < np.log2(diff[32.0] / diff[64.0]) < 3.3 and diff[64.0] < 1e-4, diff


def test_the_scene_names_a_channel_and_its_errors_name_the_keys():
    scene = scene_from_dict({"wall": {"kind": "channel", "gap": 8.0, "height": 4.0}})
    walls = boundary_of(scene)
    assert isinstance(walls, ChannelWalls) and walls.walls == (0.0, 8.0)
    for tables, message in (({"wall": {"kind": "channel", "height": 2.0}}, r"^wall.gap: a channel"),
                            ({"wall": {"gap": 8.0, "height": 2.0}}, r"^wall.gap = 8.0: only a channel"),
                            ({"wall": {"kind": "channel", "gap": 4.0, "height": 4.5}}, r"^wall.height = 4.5: the centroid")):
        with pytest.raises(InputError, match=message):
            scene_from_dict(tables)
    centred = scene_from_dict({"wall": {"kind": "channel", "gap": 5.0}})  # no height: the centre plane
    assert centred.wall.height == 2.5 and centred.to_dict()["wall"]["height"] == 2.5
    from bemsweep.dynamics import ParticleModel

    with pytest.raises(InputError, match=r"^wall.height = 7.5: the particle touches the wall"):  # the upper one
        ParticleModel(scene_from_dict({"wall": {"kind": "channel", "gap": 8.0, "height": 7.5}})).initial_state()


def test_both_walls_are_drawn_around_the_outlines():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    from bemsweep.plotting import _shape_axes

    ds = xr.Dataset(attrs={"scene": '[wall]\nkind = "channel"\ngap = 6.0\nheight = 2.0\n'})
    fig, ax = plt.subplots()
    _shape_axes(ax, ds, [(0.0, np.array([-1.0, 1.0]), np.array([1.0, 3.0]))])
    lines = {line.get_label() for line in ax.get_lines()}
    low, high = ax.get_ylim()
    plt.close(fig)
    assert {"wall z = 0", "wall z = 6"} <= lines and low < 0.0 and high > 6.0


@pytest.mark.parametrize("operator, kind, table", [("single_layer", kernels.VELOCITY, "velocity"),
                                                   ("double_layer", kernels.DOUBLE_LAYER, "stress"),
                                                   ("stokeslet_traction", kernels.TRACTION, "stress")])
def test_the_remainders_assembly_is_its_pair_form_summed_by_the_far_rule(channels, operator, kind, table):
    """An exact identity: the assembler narrows the table once per target and reorders the
    sums, nothing else (measured 2e-16 of the largest entry)."""
    from bemsweep.operators import Discretisation

    channel = channels[8.0]
    disc = Discretisation(place(icosphere(1), height=2.0), 1)
    part = channel.images(operator)[-1]
    A = disc.assemble(operator, boundary=type("Remainder", (), {"images": lambda self, op: (part,)})())
    A -= disc.assemble(operator)  # the free-space kernel, which an image part alone is assembled with
    pts, nrm, w, phi = disc.far_rule
    params = np.asarray(part.params)
    expected = np.zeros_like(A)
    for t, x in enumerate(disc.targets[:12]):
        for e in range(disc.mesh.n_elements):
            for q in range(w.shape[1]):
                k = np.reshape(kernels.remainder_pair(kind, x, pts[e, q], nrm[e, q], params), (3, 3))
                for a, dof in enumerate(disc.dofs[e]):
                    expected[3 * t:3 * t + 3, 3 * dof:3 * dof + 3] += w[e, q] * phi[q, a] * k
    rows = slice(0, 36)
    assert np.abs(A[rows] - expected[rows]).max() < 1e-13 * np.abs(expected[rows]).max()


def soft_sphere(gap, height, t_end=2.0, poisson_ratio=0.5):
    """A soft sphere (neo-Hookean at nu 0.5, else the linear solid; Ca 0.1, full coupling) at
    level 1, gammadot dt 0.05, between walls ``gap`` apart (None: unbounded) at ``height``
    (None: the centre plane): the recorded series the tests read, as arrays."""
    from bemsweep.dynamics import simulate

    particle = ({"material": "neo_hookean", "poisson_ratio": 0.5} if poisson_ratio == 0.5
                else {"poisson_ratio": poisson_ratio})
    wall = {} if gap is None else {"kind": "channel", "gap": gap, **({} if height is None else {"height": height})}
    scene = scene_from_dict({"particle": particle, "flow": {"capillary_number": 0.1}, "wall": wall,
                             "effects": {"deformation_velocity": True}, "mesh": {"level": 1},
                             "time": {"t_end": t_end, "dt": 0.05}})
    record, status, reason, _ = simulate(scene)
    assert status == "completed", reason
    return {name: np.array(getattr(record, name))
            for name in ("time", "velocity", "centroid", "taylor_deformation", "inclination", "volume")}


#: the soft runs of this module by test, (gap, height, t_end, poisson_ratio) each, 4-8 s apiece
SOFT_RUNS = {
    "test_a_soft_sphere_migrates_to_the_centre_plane_and_one_on_it_stays_there":
        [(4.0, h, 2.0, 0.5) for h in (1.6, 2.0, 2.4)],
    "test_confinement_deforms_the_soft_sphere_more_and_tilts_it_less_as_a_over_H_cubed":
        [(None, None, 2.0, 0.5), (8.0, None, 2.0, 0.5), (16.0, None, 2.0, 0.5)],
    "test_a_compressible_body_between_the_walls_keeps_its_volume": [(8.0, None, 3.0, 0.3)],
}


@pytest.fixture(scope="module", autouse=True)
def soft(request):
    """The selected tests' soft runs, one at a time beside the test process (tests/background.py),
    started with the module's first test: one worker, as the module's other tests keep the
    other core (two made its kernel checks 2x slower on 2 cores)."""
    from background import Background, selected_items

    keys = [key for item in selected_items(request) for key in SOFT_RUNS.get(item.originalname, [])]
    background = Background(soft_sphere, keys, workers=1)
    yield background
    background.close()


def test_a_soft_sphere_migrates_to_the_centre_plane_and_one_on_it_stays_there(soft):
    """Deformation breaks the reversibility that holds a rigid sphere on its streamline: a
    soft one drifts to the centre plane (2a/H = 0.5); on the plane it stays by the symmetry
    (x, z) -> (-x, H - z), which also makes the drifts from h and H - h opposite."""
    migration = {h: soft[4.0, h, 2.0, 0.5] for h in (1.6, 2.0, 2.4)}
    below, centre, above = (migration[h]["velocity"][:, 2] for h in (1.6, 2.0, 2.4))
    heights = migration[1.6]["centroid"][:, 2]
    settled = migration[1.6]["time"] >= 0.5
    assert np.all(below[settled] > 0.0) and np.all(np.diff(heights) >= 0.0)
    # regression value (this code at level 1, b9699c5): 0.01987 gammadot a at t = 2
    assert 0.018 < below[-1] < 0.022, below[-1]
    # the symmetry holds to the solid's Newton tolerance (1e-6 of the residual), where the
    # solver's path puts it: |U_z| on the plane 4.8e-10 and the two drifts opposite to 8e-8
    # on a warm numba cache, 6.4e-6 and 4.4e-5 on a cold one (a fresh clone: its runs differ from
    # a warm cache's at the solver's tolerance, not traced): all against the drift's 2e-2
    assert np.abs(centre).max() < 2e-5, np.abs(centre).max()
    assert np.abs(migration[2.0]["centroid"][:, 2] - 2.0).max() < 5e-5
    assert np.abs(above + below).max() < 1e-4, np.abs(above + below).max()


def test_confinement_deforms_the_soft_sphere_more_and_tilts_it_less_as_a_over_H_cubed(soft):
    """At the centre plane, D rises and the inclination falls with confinement 2a/H and both
    tend to the unbounded values as H grows, as (a/H)^3 (measured at 2a/H = 0.125, 0.25:
    D + 4.2e-4, + 3.26e-3 on the unbounded 0.1234; the inclination - 0.026, - 0.205 degree)."""
    free = soft[None, None, 2.0, 0.5]
    runs = {H: soft[H, None, 2.0, 0.5] for H in (8.0, 16.0)}
    dD = {H: float(r["taylor_deformation"][-1] - free["taylor_deformation"][-1]) for H, r in runs.items()}
    dtheta = {H: float(r["inclination"][-1] - free["inclination"][-1]) for H, r in runs.items()}
    assert all(v > 0 for v in dD.values()) and all(v < 0 for v in dtheta.values())
    orders = np.log2(dD[8.0] / dD[16.0]), np.log2(dtheta[8.0] / dtheta[16.0])  # measured 2.96, 2.98
    assert all(2.5 < p < 3.5 for p in orders), orders


@pytest.mark.parametrize("H, h", [(4.0, 1.5), (4.0, 2.5), (8.0, 2.0), (8.0, 5.0)])
def test_a_free_sphere_moves_as_under_a_finite_plate_extrapolated_in_its_size(H, h):
    """The upper wall as a meshed square plate of half-width 6, 12, 24 a (tests/finite_plate.py),
    extrapolated (Aitken; the differences shrink 2.3-3x a doubling): U and Omega of a free
    level-2 sphere in shear agree with the channel's kernel to 1.4e-4 at most (U: 8.7e-5,
    4.6e-5, 9.0e-5, 2.6e-5; Omega: 3.4e-5, 1.4e-4, 8.4e-5, 2.5e-6), against the issue's 0.5%."""
    from finite_plate import extrapolated, mobility_under_plate

    body = place(icosphere(2), height=h)
    channel = RigidBodySolver(body, boundary=ChannelWalls(H, REACH)).mobility(shear_rate=1.0)
    plates = [mobility_under_plate(body, H, half) for half in (6.0, 12.0, 24.0)]
    U, ratio_U = extrapolated([p[0][0] for p in plates])
    Omega, ratio_Omega = extrapolated([p[1][1] for p in plates])
    assert 2.0 < ratio_U < 3.5 and 2.0 < ratio_Omega < 3.5, (ratio_U, ratio_Omega)
    assert abs(U / channel.velocity[0] - 1) < 2e-4, (U, channel.velocity[0])
    assert abs(Omega / channel.angular_velocity[1] - 1) < 3e-4, (Omega, channel.angular_velocity[1])


def test_a_compressible_body_between_the_walls_keeps_its_volume(soft):
    """Between two walls a volume change would drive a Hele-Shaw flow whose pressure grows as
    ln(rho), so the flux condition is zero flux whatever the solid: a compressible linear
    sphere (nu 0.3, Ca 0.1, full coupling) keeps its volume to the corner flux's
    discretisation (measured -2.1e-4 by t = 3, level 1; above one wall it loses 1%)."""
    volume = soft[8.0, None, 3.0, 0.3]["volume"]
    assert abs(volume[-1] / volume[0] - 1) < 4e-4, volume[-1] / volume[0] - 1


def test_a_map_across_channel_widths_says_the_body_sits_at_the_centre_plane():
    """The centroid's height follows the swept gap (wall.height unset in a channel: H / 2), so
    the title names the centre plane instead of the first point's height."""
    import xarray as xr

    from bemsweep.plotting import _fixed_pieces

    config = '[wall]\nkind = "channel"\ngap = 8.0\n[sweep]\n"wall.gap" = [16.0, 4.0]\n"flow.capillary_number" = [0.1, 0.2]\n'
    ds = xr.Dataset({"regime": (("gap", "capillary_number"), np.zeros((2, 2), np.int8))}, attrs={"config": config})
    ds["gap"].attrs["sweep_key"] = "wall.gap"
    pieces = _fixed_pieces(ds)
    assert "at the centre plane" in pieces and not any(p.startswith("h = ") for p in pieces), pieces
