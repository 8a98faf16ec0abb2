"""Timings behind scripts/bench; prints one table per benchmark."""

import argparse
import os
import time

import bemsweep  # noqa: F401 - first: it sets the thread pools' wait policy, read when numpy loads
import numba
import numpy as np

from bemsweep.boundaries import UNBOUNDED
from bemsweep.boundaries.plane import PlaneWall
from bemsweep.elastic import elastic_compliance
from bemsweep.fluid import RigidBodySolver
from bemsweep.geometry import icosphere, place
from bemsweep.kernels import stokeslet_sum


def best_of(fun, repeat):
    """Minimum wall time of ``repeat`` calls and the last result."""
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        best = min(best, time.perf_counter() - t)
    return best, out


def mobility_table(levels, repeat):
    print("\n## Rigid mobility solve (sphere at h = 2, curved_linear, dense LU)")
    print(f"{'level':>5} {'elements':>8} {'unknowns':>8} {'wall':>5} {'assembly s':>10} {'LU s':>7} "
          f"{'solve s':>8} {'total s':>8} {'iters':>6} {'kernel evals':>12} {'evals/s':>9}")
    for level in levels:
        mesh = place(icosphere(level), height=2.0)
        for wall in (False, True):
            solver = RigidBodySolver(mesh, boundary=PlaneWall() if wall else UNBOUNDED)
            solver.disc.assemble("single_layer", boundary=solver.boundary)  # compile / warm
            t_asm, (_, evals) = best_of(lambda: solver.disc.assemble("single_layer", boundary=solver.boundary,
                                                                     count=True), repeat)
            solver.single_layer
            n = solver.single_layer.shape[0] + 7
            # the bordered system's build + factorisation, and one solve with it
            t_lu, _ = best_of(lambda: type(solver).mobility_lu.func(solver), repeat)
            solver.mobility_lu
            t_solve, _ = best_of(lambda: solver.mobility(1.0), repeat)
            total = t_asm + t_lu + t_solve
            print(f"{level:5d} {mesh.n_elements:8d} {n:8d} {str(wall):>5} {t_asm:10.3f} {t_lu:7.3f} "
                  f"{t_solve:8.4f} {total:8.3f} {'LU':>6} {evals:12.3g} {evals / t_asm:9.3g}")


def compliance_table(cases, repeat):
    print("\n## Elastic compliance (sphere, nu = 0.3): build once per particle, then per step")
    print(f"{'level':>5} {'elements':>8} {'order':>5} {'unknowns':>8} {'build s':>8} {'step ms':>8}")
    for level, order in cases:
        mesh = icosphere(level)
        elastic_compliance(icosphere(1), 0.3, order=order).displacement(np.zeros((42, 3)))  # compile
        t_build, ec = best_of(lambda: _built(mesh, order), 1 if level >= 3 else repeat)
        traction = np.random.default_rng(2).normal(size=(mesh.n_vertices, 3))
        t_step, _ = best_of(lambda: ec.displacement(traction, shear_modulus=10.0), max(repeat, 5))
        print(f"{level:5d} {mesh.n_elements:8d} {order:5d} {3 * ec.disc.ndof:8d} {t_build:8.3f} {1e3 * t_step:8.2f}")


def _built(mesh, order):
    ec = elastic_compliance(mesh, 0.3, order=order)
    ec._system
    if order == 2:
        ec.corner_response  # the per-step map from the fluid's corner traction
    return ec


class _SectionTimer:
    """Wall time spent inside some methods while active: wraps them, restores on exit.
    ``targets``: name -> (class, method name, key), key(args) -> the bucket of a call."""

    def __init__(self, **targets):
        self.targets = targets
        self.seconds = {}

    def __enter__(self):
        self._saved = []
        for name, (cls, attr, key) in self.targets.items():
            fun = getattr(cls, attr)
            self._saved.append((cls, attr, fun))

            def timed(*args, _fun=fun, _name=name, _key=key, **kwargs):
                t = time.perf_counter()
                try:
                    return _fun(*args, **kwargs)
                finally:
                    k = _key(args) if _key else _name
                    self.seconds[k] = self.seconds.get(k, 0.0) + time.perf_counter() - t

            setattr(cls, attr, timed)
        return self

    def __exit__(self, *exc):
        for cls, attr, fun in reversed(self._saved):
            setattr(cls, attr, fun)


def _timed_run(scene, solid, sections):
    """(wall time, seconds per section, the model) of one simulate(scene); the solid
    (its operators built once per particle) is shared between runs, outside the timings."""
    from bemsweep.dynamics import ParticleModel, simulate

    models = []
    init = ParticleModel.__init__

    def keep(self, scene, _init=init):
        _init(self, scene)
        self.__dict__["solid"] = solid
        models.append(self)

    timer = _SectionTimer(**sections)
    ParticleModel.__init__ = keep
    try:
        with timer:
            t0 = time.perf_counter()
            simulate(scene)
            wall = time.perf_counter() - t0
    finally:
        ParticleModel.__init__ = init
    return wall, timer.seconds, models[0]


def _model_bytes(model):
    """Dense arrays a run keeps: the elastic operators, the coupling's matrices, the
    lagged LU (the per-evaluation operators come on top: see the caller)."""
    def size(obj):
        if isinstance(obj, np.ndarray):
            return obj.nbytes
        if isinstance(obj, (tuple, list)):
            return sum(size(o) for o in obj)
        return 0

    total = 0
    solid = model.__dict__.get("solid")
    ec = getattr(solid, "compliance", None)
    for holder in (ec, solid, model.__dict__.get("deformation"), model, model.fluid_lu):
        if holder is not None:
            total += sum(size(v) for v in vars(holder).values())
    return total


def step_cost_table(levels, out_png):
    """Cost of one step of the paper's split (rk2) and of the full coupling (its default,
    ros2) against N, split inside the same runs: assembly (every operator of the step),
    the fluid solve (GMRES on the lagged LU and the refactorisations it triggers, less the
    assembly it waits for), the elastic part (the split's displacement; the coupling's
    traction, rigid split, displacement and implicit solve), and the rest (bookkeeping)."""
    from bemsweep.deformation import SurfaceVelocitySolver
    from bemsweep.dynamics import ParticleModel
    from bemsweep.operators import Discretisation
    from bemsweep.scene import scene_from_dict
    from bemsweep.solids.linear import LinearSolid

    print("\n## Coupled step (prolate r = 0.8, Ca = 0.1, nu = 0.3, h = 3, gamma_dot dt = 0.05): "
          "the split (rk2) and the full coupling (ros2), split inside the run")
    print(f"{'level':>5} {'elements':>8} {'model':>6} {'step s':>8} {'assembly':>9} {'fluid':>7} {'elastic':>8} "
          f"{'rest':>7} {'GMRES it/solve':>14} {'LU every':>12} {'kept MB':>8} {'full/split':>10}")
    rows = []
    for level in levels:
        order = 2 if level <= 3 else 1  # quadratic at level 4 needs ~20 GB
        n = {1: 40, 2: 20, 3: 8}.get(level, 3)
        step_of = {}
        for full in (False, True) if level <= 3 else (False,):  # the coupling's dense Jacobian: levels 1-3
            sc = scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.8, "poisson_ratio": 0.3},
                                  "flow": {"capillary_number": 0.1}, "wall": {"height": 3.0},
                                  "effects": {"deformation_velocity": full},
                                  "mesh": {"level": level, "elastic_order": order},
                                  "time": {"t_end": 0.05, "dt": 0.05, **({} if full else {"scheme": "rk2"})}})
            longer = sc.replace(**{"time.t_end": 0.05 * (1 + n)})
            solid = ParticleModel(sc).solid
            solid.compliance._system  # noqa: B018 - build it once, outside the timings
            fluid = ((SurfaceVelocitySolver, "solve", None) if full
                     else (__import__("bemsweep.fluid").fluid.RigidBodySolver, "_solve_mobility", None))
            sections = dict(assembly=(Discretisation, "assemble", lambda a: "assembly " + a[1]), fluid=fluid)
            if full:
                sections.update(traction=(LinearSolid, "traction", None),
                                rigid=(LinearSolid, "split", None),
                                shape=(LinearSolid, "coordinate_displacement", None),
                                implicit=(ParticleModel, "relaxation_solve", None))
            else:
                sections.update(elastic=(LinearSolid, "response", None))
            _timed_run(sc, solid, sections)  # compile, warm
            best = None
            for _ in range(3 if level <= 3 else 1):
                (one, sec_one, _), (whole, sec_whole, model) = (_timed_run(s, solid, sections)
                                                                for s in (sc, longer))
                step = (whole - one) / n  # the difference removes the one-off work (first LU, first step)
                if best is None or step < best[0]:
                    best = (step, {k: (sec_whole[k] - sec_one.get(k, 0.0)) / n for k in sec_whole}, model)
            step, per, model = best
            assembly = sum(v for k, v in per.items() if k.startswith("assembly"))
            # the solve waits for the operators it assembles on first use
            fluid_s = per["fluid"] - sum(per.get("assembly " + k, 0.0) for k in ("single_layer", "double_layer"))
            elastic = sum(per.get(k, 0.0) for k in ("elastic", "traction", "rigid", "shape", "implicit"))
            lag = model.fluid_lu
            its = f"{lag.iterations / max(lag.solves, 1):.1f}"
            every = f"{lag.solves / max(lag.factorisations, 1):.1f} solves"
            kept = _model_bytes(model) / 2**20
            step_of[full] = step
            if not full:
                rows.append((model.body.n_elements, step))
            ratio = f"{step / step_of[False]:10.2f}" if full else f"{'':>10}"
            print(f"{level:5d} {model.body.n_elements:8d} {'full' if full else 'split':>6} {step:8.4f} "
                  f"{assembly:9.4f} {fluid_s:7.4f} {elastic:8.4f} {step - assembly - fluid_s - elastic:7.4f} "
                  f"{its:>14} {every:>12} {kept:8.1f} {ratio}")
    N, T = np.array(rows, float).T
    p = np.polyfit(np.log(N), np.log(T), 1)[0]
    print(f"fitted exponent (split): step time ~ N^{p:.2f}; per evaluation the full coupling also assembles "
          f"two (3 Nv)^2 operators (single and double layer)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6), constrained_layout=True)
    ax.loglog(N, T, "o-", label=f"split step (rk2), ~N^{p:.2f}")
    ax.set_xlabel("elements N")
    ax.set_ylabel("wall time per step (s)")
    ax.legend()
    fig.savefig(out_png, dpi=120)
    print(f"plot: {out_png}")


def stokeslet_table(n, repeat):
    print(f"\n## Free-space Stokeslet sum, {n} sources = targets (self term skipped)")
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (n, 3))
    f = rng.normal(size=(n, 3))
    stokeslet_sum(x[:10], x, f, False)
    t_ours, u = best_of(lambda: stokeslet_sum(x, x, f, False), repeat)
    pairs = float(n) * (n - 1)
    print(f"bemsweep.stokeslet_sum  {t_ours:8.4f} s  {pairs / t_ours:9.3g} pairs/s  ({numba.get_num_threads()} threads)")
    try:
        import fmm3dpy
    except ImportError:
        print("fmm3dpy not installed: pip install '.[bench]'")
        return
    src = np.ascontiguousarray(x.T)
    sig = np.ascontiguousarray(f.T)
    t_fmm, out = best_of(lambda: fmm3dpy.st3ddir(eps=1e-12, sources=src, stoklet=sig, targets=src, ifppregtarg=1), repeat)
    v = out.pottarg.reshape(3, n).T
    scale = np.vdot(v, u) / np.vdot(v, v)  # fmm3d's normalisation of G differs by a constant
    err = np.abs(scale * v - u).max() / np.abs(u).max()
    print(f"fmm3dpy.st3ddir         {t_fmm:8.4f} s  {pairs / t_fmm:9.3g} pairs/s  "
          f"(OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')})")
    print(f"speed-up {t_fmm / t_ours:.2f}x; same sum: max rel. difference {err:.1e} after the constant {scale:.4g}")


def sweep_efficiency_table(configs, repeat):
    """Parallel efficiency of ``bemsweep run CONFIG -j 2``: whole commands timed (start-up,
    worker start, the parent's writes and phase.nc included), best of ``repeat``.

    E1 = T(-j 1, one thread) / (2 T(-j 2)): against the same points run one after another
    on one core, as each -j 2 worker runs them (one numba and one BLAS thread each).
    E2 = T(-j 1) / (2 T(-j 2)) with -j 1's default two threads: against the serial run
    that uses both cores inside each point.
    """
    import shutil
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    exe = str(Path(sys.executable).with_name("bemsweep"))
    one_thread = {"NUMBA_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    runs = (("-j 1, 1 thread", 1, one_thread), ("-j 1, 2 threads", 1, {}), ("-j 2", 2, {}))
    print("\n## Sweep parallel efficiency (whole `bemsweep run` commands)")
    print(f"{'config':>22} {'points':>6} {'-j 1, 1 thr s':>13} {'-j 1, 2 thr s':>13} {'-j 2 s':>8} {'E1':>6} {'E2':>6}")
    for config in configs:
        best = {}
        for _ in range(repeat):
            for label, jobs, env in runs:
                out = tempfile.mkdtemp(prefix="bench-sweep-")
                t = time.perf_counter()
                subprocess.run([exe, "run", config, "--out", out, "-j", str(jobs), "-q"], check=True,
                               env={**os.environ, **env}, stdout=subprocess.DEVNULL)
                best[label] = min(best.get(label, np.inf), time.perf_counter() - t)
                points = len(list(Path(out, "runs").glob("*.nc")))
                shutil.rmtree(out)
        t1, t2, tj = best["-j 1, 1 thread"], best["-j 1, 2 threads"], best["-j 2"]
        print(f"{config:>22} {points:6d} {t1:13.1f} {t2:13.1f} {tj:8.1f} {t1 / (2 * tj):6.1%} {t2 / (2 * tj):6.1%}")


def lagged_update_table(cas=(0.05, 0.15), dts=(0.08, 0.04, 0.02)):
    """The split's schemes: theta and D at t = 4 against ab2 at dt = 0.0025 (prolate
    r = 0.5, unbounded, level 1), the observed order and the time per step.  "ab2, beta 0"
    is ab2's motion with the paper's plain lag (no traction extrapolation)."""
    from bemsweep.dynamics import simulate
    from bemsweep.scene import scene_from_dict
    from bemsweep.timesteppers import AdamsBashforth2

    adaptive = AdamsBashforth2.__dict__["extrapolation"]  # the staticmethod itself

    def run(ca, dt, scheme):
        AdamsBashforth2.extrapolation = staticmethod(lambda c: 0.0) if scheme == "ab2, beta 0" else adaptive
        scene = scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.5},
                                 "flow": {"capillary_number": ca}, "mesh": {"level": 1},
                                 "time": {"t_end": 4.0, "dt": dt, "scheme": scheme.split(",")[0],
                                          "volume_tolerance": 0.5}})
        t = time.perf_counter()
        rec, status, reason, _ = simulate(scene)
        assert status == "completed", reason
        return (rec.inclination[-1], rec.taylor_deformation[-1], (time.perf_counter() - t) / len(rec.time),
                np.nanmax(rec.contraction))

    print("\n## The split's lagged shape update: error at t = 4 against ab2 at dt 0.0025 (prolate r = 0.5, level 1)")
    print(f"{'Ca':>5} {'scheme':>12} {'dt':>6} {'theta err deg':>13} {'D err':>9} {'ms/step':>8} {'max contraction':>15}")
    try:
        run(0.05, 0.1, "ab2")  # compile
        for ca in cas:
            theta_ref, d_ref, _, _ = run(ca, 0.0025, "ab2")
            for scheme in ("ab2", "ab2, beta 0", "euler", "rk2"):
                errors = []
                for dt in dts:
                    theta, d, per_step, contraction = run(ca, dt, scheme)
                    errors.append(abs(theta - theta_ref))
                    print(f"{ca:5.2f} {scheme:>12} {dt:6.3f} {theta - theta_ref:13.2e} {d - d_ref:9.2e} "
                          f"{1e3 * per_step:8.2f} {contraction:15.3f}")
                order = np.log2(errors[-2] / errors[-1])
                print(f"{'':5} {scheme:>12} observed order of theta {order:.2f}")
    finally:
        AdamsBashforth2.extrapolation = adaptive


def finite_strain_step_table(levels, steps=20, repeat=3):
    """One full-coupled step (ros2) of the neo-Hookean solid against the linear one on the
    same run (prolate r = 0.8 at h = 3, Ca = 0.1, gamma_dot dt = 0.05), after the one-off
    work (the difference of a 1-step and a (1 + steps)-step run, the least of ``repeat``
    rounds that time the three cases in turn: the VM's timings wander by +-20%), with
    the finite-element body's size and its kept LU."""
    from bemsweep.dynamics import ParticleModel, simulate
    from bemsweep.scene import scene_from_dict

    print("\n## Finite strain: a full-coupled step (ros2), neo-Hookean against linear "
          f"(prolate r = 0.8, Ca = 0.1, h = 3, gamma_dot dt = 0.05; least of {repeat} rounds)")
    print(f"{'level':>5} {'material':>12} {'nu':>5} {'step ms':>8} {'/ linear':>8} {'FEM unknowns':>12} "
          f"{'LU MiB':>7} {'one-off s':>9}")
    cases = (("linear", 0.3), ("neo_hookean", 0.3), ("neo_hookean", 0.5))
    for level in levels:
        def scene(n, material, nu):
            return scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.8, "poisson_ratio": nu,
                                                 "material": material},
                                    "flow": {"capillary_number": 0.1}, "wall": {"height": 3.0},
                                    "effects": {"deformation_velocity": True}, "mesh": {"level": level},
                                    "time": {"t_end": 0.05 * n, "dt": 0.05}})

        def timed(n, case):
            t = time.perf_counter()
            _, status, reason, _ = simulate(scene(n, *case))
            assert status == "completed", reason
            return time.perf_counter() - t

        for case in cases:
            timed(1, case)  # compile, caches
        one = {case: [] for case in cases}
        many = {case: [] for case in cases}
        for _ in range(repeat):
            for case in cases:
                one[case].append(timed(1, case))
                many[case].append(timed(1 + steps, case))
        linear_step = None
        for case in cases:
            material, nu = case
            step = (min(many[case]) - min(one[case])) / steps
            linear_step = linear_step or step
            size = lu = ""
            if material != "linear":
                solid = ParticleModel(scene(1, *case)).solid
                solid.traction_jacobian(np.zeros_like(solid.body.nodes))  # factorises the tangent, as a run does
                stats = solid.fem.stats()
                size, lu = stats["unknowns"], f"{8 * (stats['lu_nnz'] or 0) / 2**20:.0f}"  # float32 value + index
            print(f"{level:5d} {material:>12} {nu:5.2f} {1e3 * step:8.1f} {step / linear_step:8.2f} {size!s:>12} "
                  f"{lu:>7} {min(one[case]) - step:9.2f}")


#: the channel table's cases: (label, wall table); the body: a neo-Hookean prolate r = 0.8
CHANNEL_CASES = (("plane wall, h 3", {"height": 3.0}),
                 ("channel H 6 (2a/H 0.33), centre", {"kind": "channel", "gap": 6.0, "height": 3.0}),
                 ("channel H 3.33 (2a/H 0.6), centre", {"kind": "channel", "gap": 3.33, "height": 1.665}))


def _channel_case_step(wall, level, steps):
    """Seconds per step of one case, the least of two rounds (run in a process of its own)."""
    from bemsweep.dynamics import simulate
    from bemsweep.scene import scene_from_dict

    def seconds(n):
        scene = scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.8, "poisson_ratio": 0.5,
                                              "material": "neo_hookean"},
                                 "flow": {"capillary_number": 0.1}, "wall": wall,
                                 "effects": {"deformation_velocity": True}, "mesh": {"level": level},
                                 "time": {"t_end": 0.05 * n, "dt": 0.05}})
        t = time.perf_counter()
        _, status, reason, _ = simulate(scene)
        assert status == "completed", reason
        return time.perf_counter() - t

    seconds(1)  # compile, read the table
    return min((seconds(1 + steps) - seconds(1)) / steps for _ in range(2))


def channel_step_table(level=2, steps=10, rounds=3):
    """A full-coupled neo-Hookean step (ros2) between two walls against the plane wall's, each
    case in a fresh process (run in turn in one process, the cases slow each other by up to
    50%), and the remainder's table built from an empty cache."""
    import concurrent.futures
    import multiprocessing
    import tempfile

    from bemsweep.boundaries.channel import REACH, ChannelWalls

    print(f"\n## Channel: a full-coupled step (ros2) at level {level} between two walls against the plane "
          "wall's (neo-Hookean prolate r = 0.8, Ca = 0.1, nu = 0.5, gamma_dot dt = 0.05)")
    print(f"{'case':>36} {'step ms':>8} {'/ plane':>8}   (least of {rounds} rounds that run the cases in turn: "
          "the VM's speed wanders by 20%)")
    best = {label: np.inf for label, _ in CHANNEL_CASES}
    for _ in range(rounds):
        for label, wall in CHANNEL_CASES:
            with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
                best[label] = min(best[label], pool.submit(_channel_case_step, wall, level, steps).result())
    plane = best[CHANNEL_CASES[0][0]]
    for label, _ in CHANNEL_CASES:
        print(f"{label:>36} {1e3 * best[label]:8.1f} {best[label] / plane:8.2f}")
    print(f"{'gap H':>8} {'table build s':>14}")
    for gap in (6.0, 3.33):
        with tempfile.TemporaryDirectory() as cache:
            old = os.environ.get("BEMSWEEP_CACHE_DIR")
            os.environ["BEMSWEEP_CACHE_DIR"] = cache
            try:
                t = time.perf_counter()
                ChannelWalls(gap, REACH * 0.8 ** (-2 / 3)).tables  # noqa: B018 - build it (a prolate r = 0.8's reach)
                print(f"{gap:8.2f} {time.perf_counter() - t:14.1f}")
            finally:
                if old is None:
                    del os.environ["BEMSWEEP_CACHE_DIR"]
                else:
                    os.environ["BEMSWEEP_CACHE_DIR"] = old


#: the cases of the accuracy-against-cost table: (name, scene tables, t_end, what is measured)
ACCURACY_CASES = {
    "neo-Hookean sphere, Ca 0.1": ({"particle": {"material": "neo_hookean", "poisson_ratio": 0.5},
                                    "flow": {"capillary_number": 0.1}}, 3.0, "rheology"),
    "tumbling prolate r 0.5, Ca 0.1, h 3": ({"particle": {"shape": "prolate", "aspect_ratio": 0.5},
                                             "flow": {"capillary_number": 0.1}, "wall": {"height": 3.0}}, 20.0, "orbit"),
    "trembling prolate r 0.9, Ca 0.1, h 3": ({"particle": {"shape": "prolate", "aspect_ratio": 0.9},
                                              "flow": {"capillary_number": 0.1}, "wall": {"height": 3.0}}, 20.0, "orbit"),
    "finite-strain row r 0.7 (neo-Hookean, Ca 0.2, h 3)": (
        {"particle": {"shape": "prolate", "aspect_ratio": 0.7, "material": "neo_hookean", "poisson_ratio": 0.5},
         "flow": {"capillary_number": 0.2}, "wall": {"height": 3.0}}, 20.0, "orbit"),
}
#: (label, time settings) of the runs compared against the gamma_dot dt = 0.003 reference
ACCURACY_RUNS = ([(f"ros2 dt {dt:g}", {"scheme": "ros2", "dt": dt}) for dt in (0.05, 0.025, 0.0125, 0.00625)]
                 + [(f"ros34pw2 dt {dt:g}", {"scheme": "ros34pw2", "tolerance": 0.0, "dt": dt})
                    for dt in (0.2, 0.1, 0.05)]
                 + [(f"ros34pw2 tol {tol:g}", {"scheme": "ros34pw2", "tolerance": tol, "dt": 0.2, "record_interval": 0.05})
                    for tol in (1e-2, 1e-3, 1e-4)])


def _measured(scene, kind):
    """(the measured quantities, right-hand sides evaluated, wall seconds) of one run."""
    from bemsweep.classify import classify_regime
    from bemsweep.dynamics import ParticleModel, simulate
    from bemsweep.trajectory import make_trajectory

    calls = {"n": 0}
    rates = ParticleModel.rates

    def counted(self, state):
        calls["n"] += 1
        return rates(self, state)

    ParticleModel.rates = counted
    try:
        t = time.perf_counter()
        rec, status, reason, _ = simulate(scene)
        seconds = time.perf_counter() - t
    finally:
        ParticleModel.rates = rates
    if status != "completed":
        return {"failed": reason}, calls["n"], seconds
    if kind == "rheology":
        S = np.array(rec.stresslet[-1]) / rec.volume[-1]
        out = {"N1": S[0, 0] - S[2, 2], "N2": S[2, 2] - S[1, 1], "theta": float(rec.inclination[-1])}
    else:
        c = classify_regime(make_trajectory(rec, scene, status, reason))
        out = {"period": c.period, "theta": c.inclination_mean if np.isfinite(c.inclination_mean)
               else float(rec.inclination[-1])}
    return out, calls["n"], seconds


def accuracy_cost_table(cases=None, level=1):
    """The full coupling's time integration: error against a gamma_dot dt = 0.003 run
    (ros34pw2, fixed) against right-hand sides evaluated and wall time, for ros2 at fixed
    steps and ros34pw2 fixed and controlled (first and largest step 0.2)."""
    from bemsweep.scene import scene_from_dict

    print("\n## Accuracy against cost: the full coupling's time steps (level %d; relative errors, theta in deg)" % level)
    for name in cases or ACCURACY_CASES:
        tables, t_end, kind = ACCURACY_CASES[name]

        def scene(time_):
            return scene_from_dict({**tables, "effects": {"deformation_velocity": True}, "mesh": {"level": level},
                                    "time": {"t_end": t_end, **time_}})

        ref, n_ref, s_ref = _measured(scene({"scheme": "ros34pw2", "tolerance": 0.0, "dt": 0.003}), kind)
        print(f"\n### {name}: reference {ref} ({n_ref} evaluations, {s_ref:.0f} s)")
        keys = [k for k in ref if k != "theta"]
        print(f"{'run':<20} " + " ".join(f"{k + ' err':>10}" for k in keys) + f" {'theta err':>10} {'evals':>7} {'wall s':>7}")
        for label, time_ in ACCURACY_RUNS:
            got, n, sec = _measured(scene(time_), kind)
            if "failed" in got:
                print(f"{label:<20} failed: {got['failed']}")
                continue
            errs = " ".join(f"{got[k] / ref[k] - 1:+10.2e}" for k in keys)
            print(f"{label:<20} {errs} {got['theta'] - ref['theta']:+10.3f} {n:7d} {sec:7.1f}", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="levels 2-3 only, one repeat")
    ap.add_argument("--plot", default="bench-step-cost.png", help="where to draw the step cost against N")
    ap.add_argument("--sweep", nargs="*", default=["configs/quick.toml"], metavar="CONFIG",
                    help="sweeps whose 2-job parallel efficiency to measure (configs/paper.toml: ~8 min)")
    ap.add_argument("--only", choices=("step", "lagged", "finite-strain", "accuracy", "skfem", "channel"),
                    help="run only the coupled-step table (levels 1-3), the split's lagged-update table or the "
                         "neo-Hookean step against the linear one (levels 1-2), or the channel's step")
    args = ap.parse_args()
    repeat = 1 if args.quick else 3
    if args.only == "step":
        return step_cost_table((1, 2, 3), args.plot)
    if args.only == "lagged":
        return lagged_update_table()
    if args.only == "finite-strain":
        return finite_strain_step_table((1, 2))
    if args.only == "accuracy":
        return accuracy_cost_table()
    if args.only == "channel":
        return channel_step_table()
    if args.only == "skfem":
        from bench_skfem import skfem_assembly_table

        return skfem_assembly_table((1, 2))
    print(f"numba threads: {numba.get_num_threads()}, cores: {os.cpu_count()}")
    mobility_table((2, 3) if args.quick else (2, 3, 4), repeat)
    cases = [(2, 1), (2, 2), (3, 1)] if args.quick else [(2, 1), (2, 2), (3, 1), (3, 2), (4, 1)]
    compliance_table(cases, repeat)
    step_cost_table((1, 2, 3) if args.quick else (1, 2, 3, 4), args.plot)
    lagged_update_table()
    finite_strain_step_table((1, 2))
    channel_step_table()
    accuracy_cost_table()
    stokeslet_table(8000, repeat)
    sweep_efficiency_table(args.sweep, 1 if args.quick else 2)


if __name__ == "__main__":
    main()
