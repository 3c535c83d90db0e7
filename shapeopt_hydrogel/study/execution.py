"""Running independent tasks (a sweep's points) on a pool of worker processes."""

import os

__all__ = ["worker_count", "map_in_processes"]

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def worker_count(n_tasks, jobs=None):
    """How many workers ``n_tasks`` get: ``jobs`` (default: every core), at most one per task."""
    return max(1, min(n_tasks, jobs or os.cpu_count() or 1))


def map_in_processes(function, tasks, jobs, on_result=None):
    """``[function(t) for t in tasks]`` on ``jobs`` fresh (spawned) processes with one BLAS
    thread each: the cores are shared out across tasks, not oversubscribed inside each.

    ``function`` must be importable by the workers (a module-level function).  The results
    come back in the order they finish; ``on_result(r)`` is called as each arrives.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    saved = {k: os.environ.get(k) for k in _THREAD_VARIABLES}
    os.environ.update({k: "1" for k in _THREAD_VARIABLES})  # inherited by the spawned workers only
    results = []
    try:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(function, t) for t in tasks]
            for fut in as_completed(futures):
                results.append(fut.result())
                if on_result is not None:
                    on_result(results[-1])
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return results
