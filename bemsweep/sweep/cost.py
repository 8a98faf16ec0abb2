"""The cost model behind ``bemsweep run --dry-run``: calibrate, then extrapolate.

Points fall into cost classes (mesh, elements, the solid, wall or not, the coupling); one
short run of each class on this machine gives its time per step, and a point costs its
number of steps times that, plus the one-off build.  Memory per worker is the dense
matrices (and a neo-Hookean interior's sparse LU) a point holds at once.
"""

import math
import time
from dataclasses import dataclass

import numpy as np

from bemsweep.dynamics import reference_body, simulate
from bemsweep.function_space import element_type, ndof


@dataclass(frozen=True)
class Estimate:
    points: int
    pending: int  # distinct grid points to run
    refinement: int  # refinement runs expected (the bisection)
    seconds_per_point: dict  # cost class -> seconds
    total_seconds: float  # serial
    wall_seconds: float  # with the jobs
    memory_bytes: float  # per worker, the largest class


def cost_class(scene):
    """(level, elements, solid, wall, full coupling): the solid is its material and, for
    the linear one, its elastic order (an incompressible neo-Hookean body costs more); ""
    when rigid."""
    solid = ""
    if scene.is_elastic:
        material = scene.particle.material
        if material == "linear":
            solid = f"{material}, elastic order {scene.mesh.elastic_order}"
        else:
            solid = f"{material}{', incompressible' if scene.particle.poisson_ratio == 0.5 else ''}"
    return (scene.mesh.level, scene.mesh.elements, solid, scene.has_wall, scene.full_coupling)


def relative_cost(scene):
    """A calibration-free ordering key: steps x N^1.4 (the measured step exponent, 80 to
    1280 elements), twice that with a wall; a rigid body in unbounded flow only solves
    (steps x N).  Only the order matters: the runner starts the longest points first."""
    steps = round(scene.time.longest / scene.time.dt)  # (at most, with stop_when_decided)
    n = 20 * 4 ** scene.mesh.level  # elements of the icosphere-based mesh
    if not scene.has_wall and not scene.is_elastic:
        return steps * n
    return steps * n ** 1.4 * (2.0 if scene.has_wall else 1.0)


#: the interior's LU nonzeros over unknowns^1.5 (measured at level 2, single precision with
#: diagonal pivots: 2.27e6 for 4157 unknowns at nu = 0.3 and 1/2)
LU_FILL = 8.5


def memory_per_point(scene):
    body = reference_body(scene)
    _, order = element_type(scene.mesh.elements)
    nf = ndof(body, order)
    fluid = 3 * (3 * nf + 7) ** 2 * 8  # operator, bordered copy, LU
    elastic = 0
    if scene.is_elastic and scene.particle.material == "linear":
        ne = body.n_vertices if scene.mesh.elastic_order == 1 else len(body.nodes)
        elastic = 3 * (3 * ne + 6) ** 2 * 8  # while building: H, G and the bordered LU
    elif scene.is_elastic:  # the interior's float32 LU (value + index), its response to the corners, the tangent
        from bemsweep.geometry.volume import volume_mesh

        vm = volume_mesh(body)
        unknowns = 3 * len(vm.nodes) + len(vm.vertex_indices)
        nc = 3 * body.n_vertices
        elastic = 8 * LU_FILL * unknowns**1.5 + (8 + 4) * unknowns * nc + 3 * nc**2 * 8  # response: float64 + float32
    return fluid + elastic


def calibrate(scene, steps=4):
    """(seconds per step, one-off seconds) of a scene on this machine, after compilation:
    a one-step run holds every one-off build, a (1 + steps)-step run adds the steps."""
    dt = scene.time.dt

    def timed(n):
        t = time.perf_counter()
        simulate(scene.replace(**{"time.t_end": n * dt, "time.stop_when_decided": False, "time.t_max": None}))
        return time.perf_counter() - t

    timed(1)  # compile / load the caches
    one = timed(1)
    per_step = max(timed(1 + steps) - one, 0.0) / steps
    return per_step, max(one - per_step, 0.0)


def estimate(config, pending, jobs, refinement=()):
    """Estimate the sweep from one calibration per cost class: the grid's ``pending``
    points spread over the jobs, then the bisection's rounds (``refinement``: a list of
    runs per line; a round runs one point of every line still open)."""
    scenes = [s for _, s in pending] + [s for line in refinement for _, s in line]
    classes = {}
    for scene in scenes:
        classes.setdefault(cost_class(scene), scene)
    rates = {k: calibrate(s) for k, s in classes.items()}
    per_point = {}

    def seconds(scene):
        per_step, setup = rates[cost_class(scene)]
        per_point[cost_class(scene)] = sec = setup + per_step * round(scene.time.longest / scene.time.dt)
        return sec

    grid = [seconds(s) for _, s in pending]
    total, wall = sum(grid), sum(grid) / max(1, min(jobs, len(grid)))
    for r in range(max(map(len, refinement), default=0)):
        round_ = [seconds(line[r][1]) for line in refinement if len(line) > r]
        total += sum(round_)
        wall += math.ceil(len(round_) / jobs) * max(round_)
    memory = max((memory_per_point(s) for s in classes.values()), default=0.0)
    return Estimate(int(np.prod(config.shape)), len(pending), sum(map(len, refinement)), per_point, total, wall,
                    memory)
