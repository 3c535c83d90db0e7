"""Running a sweep's cases on dask.distributed (or in this process), with resumable records.

:func:`sweep` runs any :class:`~.grid.SweepCase` s given to it (a parameter grid's,
:func:`~.grid.grid_cases`, or a scene file's grid): each case is one task that builds its
:class:`~.pipeline.Case` and runs it through the one pipeline (:func:`case_record`); what
several cases share (:class:`~.grid.Shared`: a parameter grid's free equilibria and bead
packings) is computed once and handed to every task that needs it (dask keeps it on the
workers).  :func:`run_sweep` is the parameter grid from Python.

Every finished case becomes a record, ``OUT/records/<hash>.json`` (:mod:`~.records`), written
as it arrives; ``sweep.csv``, the figures and ``summary.json`` are rebuilt from the records
(:mod:`~.sweep_result`).  Running the same sweep again runs only the cases without a record;
a case that raised is recorded as failed, with its error, and runs again only with
``retry_failed``.
"""

import os
import platform
import time
import uuid
from dataclasses import replace
from datetime import datetime, timezone

from ..progress import StageProgress
from .grid import grid_cases
from .parameters import DEFAULT_BEAD_COUNTS, ConfinementParameters
from .pipeline import run_case
from .record import RunRecord
from .records import check_sweep_directory, package_version, read_records, write_record
from .sweep_result import GridSweepResult, write_sweep_tables

__all__ = ["worker_count", "case_record", "sweep", "run_sweep"]


def worker_count(n_tasks, jobs=None):
    """How many workers ``n_tasks`` get: ``jobs`` (default: every core), at most one per task."""
    return max(1, min(n_tasks, jobs or os.cpu_count() or 1))


def _where():
    return f"{platform.node()}:{os.getpid()}"


# -- the task (module-level: it runs in worker processes) -----------------------------------
def case_record(build, arguments, **shared):
    """Build one case (``build(*arguments, **shared)`` -> ``(Case, timings)``), run it (every
    stage it asks for, no files) and return its :class:`~.record.RunRecord`: ``status``
    "done", or "failed" with its ``error``.  Never raises for the case's own errors, so one
    bad case does not stop the others."""
    started = time.perf_counter()
    try:
        case, timings = build(*arguments, **shared)
        run = run_case(replace(case, outputs=()), progress=False, timings=timings, started=started)
    except Exception as err:  # recorded with its message: the other cases go on
        return RunRecord.failed(err, time.perf_counter() - started, _where())
    return replace(run.record(), seconds=time.perf_counter() - started, worker=_where())


# -- running --------------------------------------------------------------------------------
def _run_here(cases, on_record):
    """The cases in this process, one after another, sharing what they share."""
    computed = {}
    for case in cases:
        started = time.perf_counter()
        try:
            values = {}
            for shared in case.shared:
                if shared.key not in computed:
                    computed[shared.key] = shared.function(*shared.arguments)
                values[shared.name] = computed[shared.key]
        except Exception as err:
            on_record(case, RunRecord.failed(err, time.perf_counter() - started, _where()))
            continue
        on_record(case, case_record(case.build, case.arguments, **values))


def _run_on_cluster(client, cases, on_record, progress_update):
    """The cases as dask tasks: one task per shared input (a parameter grid's free state per
    gel and mesh, packing per ``(N_b, R_b, R, seed)``), one task per case depending on its."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]  # keys of this run only: a shared scheduler may hold another sweep's
    computed, futures = {}, {}
    for case in cases:
        values = {}
        for shared in case.shared:
            if shared.key not in computed:
                computed[shared.key] = client.submit(shared.function, *shared.arguments,
                                                     key=f"{shared.name}-{len(computed)}-{token}", pure=False)
            values[shared.name] = computed[shared.key]
        fut = client.submit(case_record, case.build, case.arguments, key=f"case-{case.hash}-{token}", pure=False,
                            retries=0, **values)
        futures[fut] = case
    try:
        for fut in as_completed(list(futures)):
            case = futures[fut]
            started = time.perf_counter()
            if fut.status == "finished":
                record = fut.result()
            else:  # an input it shares raised, or its worker died
                err = fut.exception()
                record = RunRecord.failed(err, time.perf_counter() - started, _where())
                record.error = f"{type(err).__name__}: {err} (in the case or a state it shares)"
            on_record(case, record)
            fut.release()
            # the scheduler queues tasks on the workers ahead of time: running is at most one per thread
            queued = sum(1 for keys in client.processing().values() for k in keys if str(k).startswith("case-"))
            progress_update(min(queued, sum(client.nthreads().values())))
    finally:
        client.cancel(list(futures) + list(computed.values()))


def sweep(cases, out_dir=None, *, parameters=None, axes=None, scheduler=None, jobs=None, retry_failed=False,
          progress=True):
    """Run ``cases`` (:class:`~.grid.SweepCase` s: :func:`~.grid.grid_cases`, or a scene
    file's grid); returns a :class:`~.sweep_result.GridSweepResult`.

    Parameters
    ----------
    cases : list of SweepCase
    out_dir : str or Path, optional
        The sweep's directory (:func:`~.records.check_sweep_directory`, checked first): a
        record per finished case in ``records/``, written as it finishes, and the tables
        rebuilt from them.  Cases with a record are not run again.  None: nothing is written
        and every case runs.
    parameters : ConfinementParameters, optional
        The base parameters (for the summary).
    axes : list of str, optional
        The varied names (default: the keys of the first case's grid).
    scheduler : str, optional
        Address of a running dask scheduler; None: a ``LocalCluster`` of ``jobs`` worker
        processes on this machine (``jobs=1``: the cases run in this process, no cluster).
    jobs : int, optional
        Local worker processes (default: every core, at most one per case).
    retry_failed : bool
        Run the cases whose record says they failed again (by default they are skipped).
    progress : bool
        A progress bar on stderr: done / failed / running.

    Ctrl-C cancels the remaining cases, shuts the cluster down, rewrites the tables from the
    records finished so far and raises ``KeyboardInterrupt``.
    """
    started = time.perf_counter()
    axes = list(axes if axes is not None else (cases[0].grid if cases else []))
    if out_dir is not None:
        check_sweep_directory(out_dir)  # before any work
    existing = read_records(out_dir) if out_dir is not None else {}
    seen, unique = set(), []
    for case in cases:  # the same case twice in a grid (e.g. a repeated value) runs once
        if case.hash not in seen:
            seen.add(case.hash)
            unique.append(case)
    cases = unique

    def wanted(case):
        record = existing.get(case.hash)
        return record is None or (retry_failed and record.status == "failed")

    pending = [c for c in cases if wanted(c)]
    finished = {c.hash: existing[c.hash] for c in cases if c.hash in existing}
    counts = {"done": 0, "failed": 0}
    with StageProgress("sweep", len(pending), progress) as bar:
        def on_record(case, record):
            before = existing.get(case.hash)
            record = replace(record, hash=case.hash, version=package_version(), grid=case.grid,
                             identity=case.identity, finished=datetime.now(timezone.utc).isoformat(timespec="seconds"),
                             attempts=(0 if before is None else int(before.attempts or 0)) + 1)
            if out_dir is not None:
                write_record(out_dir, record)
            finished[case.hash] = record
            counts[record.status] += 1
            bar.update(1, **counts, running=status["running"])

        status = {"running": 0}

        def progress_update(running):
            status["running"] = running
            bar.update(0, **counts, running=running)

        try:
            if pending and scheduler is None and jobs == 1:
                _run_here(pending, on_record)
            elif pending:
                from .cluster import dask_client

                with dask_client(scheduler, n_workers=worker_count(len(pending), jobs)) as client:
                    _run_on_cluster(client, pending, on_record, progress_update)
        except KeyboardInterrupt:
            if out_dir is not None:
                _result(parameters, axes, cases, finished, counts, len(cases) - len(pending), started, out_dir)
            raise
    return _result(parameters, axes, cases, finished, counts, len(cases) - len(pending), started, out_dir)


def _result(parameters, axes, cases, finished, counts, skipped, started, out_dir):
    records = [finished.get(c.hash) for c in cases]
    result = GridSweepResult(parameters, axes, cases, records, ran=counts["done"] + counts["failed"],
                             skipped=skipped, seconds=time.perf_counter() - started)
    if out_dir is not None:
        result.files = write_sweep_tables(result, out_dir)
    return result


def run_sweep(bead_counts=DEFAULT_BEAD_COUNTS, params=None, jobs=None, out_dir=None, progress=True, *,
              bead_radii=None, swelling_ratios=None, mesh_sizes=None, seeds=None, networks=None, quality=None,
              scheduler=None, retry_failed=False, bead_stiffnesses=None):
    """Swelling suppression ``c`` over a grid of cases (by default against ``N_b``, the
    paper's Fig. 3G); returns a :class:`~.sweep_result.GridSweepResult` (``rows``, ``c``,
    ``table()``, ``summary()``).

    Each of ``bead_counts``, ``bead_radii``, ``swelling_ratios``, ``mesh_sizes``, ``seeds``,
    ``networks`` and ``bead_stiffnesses`` (tethered beads) is a list, a range text
    ``"start:stop:step"`` (both ends included) or None (``params``' value); the cases are
    their product (:func:`~.grid.grid_cases`).  The free equilibrium is computed once per
    gel and mesh and the bead packing once per ``(N_b, R_b, seed)``; the cases run on
    dask.distributed: a ``LocalCluster`` of ``jobs`` worker processes (default: all cores;
    ``jobs=1`` runs in this process), or the cluster whose scheduler is at ``scheduler``.

    With ``out_dir``, every finished case is a record ``out_dir/records/<hash>.json`` and
    ``sweep.csv``, ``sweep.png`` and ``summary.json`` are rebuilt from the records; a case
    with a record is not run again (one that failed only with ``retry_failed``).  See
    :func:`sweep`.
    """
    axes = dict(beads=bead_counts, bead_radius=bead_radii, swelling_ratio=swelling_ratios, mesh_size=mesh_sizes,
                seed=seeds, network=networks, bead_stiffness=bead_stiffnesses)
    axes = {name: values for name, values in axes.items() if values is not None}
    params = params or ConfinementParameters()
    cases = grid_cases(params, quality=quality, **axes)
    return sweep(cases, out_dir, parameters=params, axes=list(axes), scheduler=scheduler, jobs=jobs,
                 retry_failed=retry_failed, progress=progress)
