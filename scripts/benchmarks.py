"""Timings behind scripts/bench; prints one table per benchmark."""

import argparse
import os
import time

import numba
import numpy as np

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
            solver = RigidBodySolver(mesh, wall=wall)
            solver.disc.assemble("single_layer", wall=wall)  # compile / warm
            t_asm, (_, evals) = best_of(lambda: solver.disc.assemble("single_layer", wall=wall, count=True), repeat)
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
    return ec


def step_cost_table(levels, out_png):
    """Cost of one coupled step (wall + elasticity) against N, split into its parts, with
    the fitted exponent; the parts are timed separately on the same shape."""
    from bemsweep.dynamics import ParticleModel, simulate
    from bemsweep.scene import scene_from_dict

    print("\n## Coupled step (prolate r = 0.8, Ca = 0.1, h = 3, ab2): cost against N")
    print(f"{'level':>5} {'elements':>8} {'step s':>8} {'assembly':>9} {'LU':>7} {'elastic':>8} {'rest':>7}")
    rows = []
    for level in levels:
        order = 2 if level <= 3 else 1  # quadratic at level 4 needs ~20 GB
        sc = scene_from_dict({"particle": {"shape": "prolate", "aspect_ratio": 0.8}, "flow": {"capillary_number": 0.1},
                              "wall": {"height": 3.0}, "mesh": {"level": level, "elastic_order": order},
                              "time": {"t_end": 0.05, "dt": 0.05}})
        n = 3 if level <= 3 else 1
        simulate(sc)  # compile, warm
        t0 = time.perf_counter()
        simulate(sc)
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        simulate(sc.replace(**{"time.t_end": 0.05 * (1 + n)}))
        step = (time.perf_counter() - t0 - one) / n
        model = ParticleModel(sc)
        state = model.initial_state()
        mesh = model.surface(state)
        solver = RigidBodySolver(mesh, wall=True, center=state.centroid, validate=False)
        t_asm, _ = best_of(lambda: solver.disc.assemble("single_layer", wall=True), 2)
        solver.single_layer
        t_lu, _ = best_of(lambda: type(solver).mobility_lu.func(solver), 2)
        traction = solver.mobility().traction
        model.displacement(traction)  # build the compliance
        t_el, _ = best_of(lambda: model.displacement(traction), 3)
        rest = step - t_asm - t_lu - t_el
        rows.append((mesh.n_elements, step))
        print(f"{level:5d} {mesh.n_elements:8d} {step:8.3f} {t_asm:9.3f} {t_lu:7.3f} {t_el:8.3f} {rest:7.3f}")
    N, T = np.array(rows).T
    p = np.polyfit(np.log(N), np.log(T), 1)[0]
    print(f"fitted exponent: step time ~ N^{p:.2f}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.6), constrained_layout=True)
    ax.loglog(N, T, "o-", label=f"coupled step, ~N^{p:.2f}")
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="levels 2-3 only, one repeat")
    ap.add_argument("--plot", default="bench-step-cost.png", help="where to draw the step cost against N")
    args = ap.parse_args()
    repeat = 1 if args.quick else 3
    print(f"numba threads: {numba.get_num_threads()}, cores: {os.cpu_count()}")
    mobility_table((2, 3) if args.quick else (2, 3, 4), repeat)
    cases = [(2, 1), (2, 2), (3, 1)] if args.quick else [(2, 1), (2, 2), (3, 1), (3, 2), (4, 1)]
    compliance_table(cases, repeat)
    step_cost_table((1, 2, 3) if args.quick else (1, 2, 3, 4), args.plot)
    stokeslet_table(8000, repeat)


if __name__ == "__main__":
    main()
