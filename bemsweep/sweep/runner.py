"""Running the points of a sweep: locally through joblib, or on a Dask cluster.

Workers only compute: each returns its trajectory dataset, and the parent writes it at
once (atomically) as the point's record, so a killed sweep loses at most the points that
were running.  A point that raises is returned as a failed record with the reason; it
never stops the sweep.
"""

import os
import time
import traceback

import numpy as np

from bemsweep.dynamics import Record, simulate
from bemsweep.scene import scene_from_dict
from bemsweep.sweep.config import point_id
from bemsweep.sweep.cost import relative_cost
from bemsweep.sweep.store import SweepStore
from bemsweep.trajectory import make_trajectory


def run_point(scene_dict, threads=1):
    """Simulate one point (in a worker); returns (point id, trajectory dataset)."""
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    scene = scene_from_dict(scene_dict)
    t0 = time.perf_counter()
    try:
        record, status, reason, _ = simulate(scene)
    except Exception as exc:  # noqa: BLE001 - a point's failure is data, not a crash
        record, status = Record.empty(), "failed"
        reason = f"{type(exc).__name__}: {exc} ({traceback.extract_tb(exc.__traceback__)[-1].name})"
    ds = make_trajectory(record, scene, status, reason)
    ds.attrs["wall_time_s"] = time.perf_counter() - t0
    return point_id(scene), ds


def pending_points(config, store, retry_failed=False):
    """Points without a usable record: missing, unreadable, or failed (with retry),
    longest first (the last points to start are then the short ones, which balances
    the workers).  Grid points with the same identity (an axis the scene ignores) run once."""
    todo = {}
    for idx, scene in config.points():
        pid = point_id(scene)
        if pid in todo:
            continue
        status = store.status(pid)
        if status is None or (status != "completed" and retry_failed):
            todo[pid] = scene
    return sorted(todo.items(), key=lambda item: -relative_cost(item[1]))  # stable: ties keep the grid order


def run_sweep(config, out, jobs=None, scheduler=None, retry_failed=False, update=False, progress=True):
    """Run every pending point of ``config`` into ``out``; returns the store and counts."""
    store = SweepStore(out)
    store.check(config, update=update)  # before the lock file is made in a foreign folder
    with store.lock():
        store.claim(config, update=update)
        return store, _run_pending(config, store, jobs, scheduler, retry_failed, progress)


def _run_pending(config, store, jobs, scheduler, retry_failed, progress):
    from tqdm import tqdm

    todo = pending_points(config, store, retry_failed)
    total = len({point_id(scene) for _, scene in config.points()})
    counts = {"total": total, "skipped": total - len(todo), "completed": 0, "failed": 0}
    if not todo:
        return counts
    jobs = jobs or os.cpu_count() or 1
    threads = max(1, (os.cpu_count() or 1) // jobs)
    bar = tqdm(total=len(todo), unit="point", disable=not progress, desc="sweep")
    results = (_dask_results(todo, scheduler, threads) if scheduler
               else _joblib_results(todo, jobs, threads))
    for pid, ds in results:
        store.write(pid, ds)
        counts[ds.attrs["status"] if ds.attrs["status"] == "completed" else "failed"] += 1
        bar.update(1)
        running = min(jobs if not scheduler else len(todo), len(todo) - bar.n)
        bar.set_postfix(running=running, failed=counts["failed"])
    bar.close()
    return counts


def _joblib_results(todo, jobs, threads):
    if jobs == 1:
        return (run_point(scene.to_dict(), threads) for _, scene in todo)
    from joblib import Parallel, delayed

    # one point per task, dispatched in the (longest first) order of ``todo``
    return Parallel(n_jobs=jobs, return_as="generator_unordered", batch_size=1)(
        delayed(run_point)(scene.to_dict(), threads) for _, scene in todo
    )


def _dask_results(todo, scheduler, threads):
    from distributed import Client, as_completed

    client = Client(scheduler)
    try:
        futures = client.map(run_point, [s.to_dict() for _, s in todo], threads=threads, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
