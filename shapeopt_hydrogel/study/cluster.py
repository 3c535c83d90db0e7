"""Where a sweep's cases run: a dask.distributed client, on an in-process ``LocalCluster``
sized to the machine (the default: nothing to start) or on an existing cluster given by its
scheduler's address (``dask scheduler`` / ``dask worker``, dask-jobqueue on HPC)."""

import logging
import os
from contextlib import contextmanager

from shapeopt.errors import ParameterError

__all__ = ["ClusterError", "dask_client"]

# one BLAS/OpenMP thread per worker process: the cores are shared out across cases, not
# oversubscribed inside each
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class ClusterError(ParameterError):
    """A dask scheduler that cannot be reached (the message names the address)."""


@contextmanager
def _quiet_distributed():
    """distributed logs every worker start and stop at INFO; a sweep shows its own progress."""
    loggers = [logging.getLogger(name) for name in ("distributed", "distributed.nanny", "distributed.scheduler",
                                                    "distributed.worker", "distributed.core")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.WARNING)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


@contextmanager
def dask_client(scheduler=None, n_workers=None, timeout=10):
    """A ``distributed.Client`` for a sweep, closed (with its cluster) on exit.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``): the cases run on its workers.
        None: an in-process ``LocalCluster`` of ``n_workers`` worker processes with one
        thread each, no dashboard (no web server, no port to clash), shut down on exit.
    n_workers : int, optional
        Local workers (default: every core).
    timeout : float
        Seconds to wait for the scheduler.
    """
    from distributed import Client, LocalCluster

    with _quiet_distributed():
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as err:
                reason = (str(err).splitlines() or [type(err).__name__])[0]
                raise ClusterError(f"--scheduler {scheduler}: cannot reach a dask scheduler there ({reason}); start one "
                                   f"with `dask scheduler` and its workers with `dask worker {scheduler}`, or leave "
                                   f"--scheduler out to run on this machine") from None
            try:
                yield client
            finally:
                client.close()
            return
        cluster = LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None, env={k: "1" for k in _THREAD_VARIABLES})
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()
