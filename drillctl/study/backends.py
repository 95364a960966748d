"""Where a study's batches run: in this thread, a thread pool, loky processes or dask.

:func:`execute` starts the batches on the backend that :class:`~drillctl.study.runner.RunOptions`
names and yields each batch's :class:`~drillctl.study.worker.BatchOutcome` as it finishes;
:class:`Results` wraps that stream so that closing it (Ctrl-C, disk full, ``--fail-fast``)
aborts the batches still queued; :func:`start_workers` starts and warms loky workers while
the parent plans.  The runner (:mod:`drillctl.study.runner`) decides what to run and stores
what comes back; this module only moves batches to workers and results back.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import warnings
from typing import TYPE_CHECKING

from ..errors import DrillctlError
from ..interrupt import ignore_in_worker
from ..kernels.registry import KERNELS, kernel
from ..simulate import simulate_batch
from .options import SCHEDULER_TIMEOUT_S
from .worker import BatchContext, run_batch

if TYPE_CHECKING:
    from .options import RunOptions
    from .plan import Study

__all__ = ["IN_PROCESS_BELOW_S", "Results", "execute", "n_workers", "start_workers"]

#: Worker processes ignore SIGINT: the parent's Ctrl-C stops them (the same parameters for
#: the warm-up and the sweep, so that loky reuses the warmed workers).
_BACKEND_PARAMS = {"loky": {"initializer": ignore_in_worker}}
_IN_PROCESS_BACKENDS = ("threads", "loky")


#: Below this much estimated kernel work a study runs in the parent process: starting
#: worker processes (and loading the compiled kernels there) costs seconds.
IN_PROCESS_BELOW_S = 2.0


def n_workers(jobs: int) -> int:
    """The number of workers for ``--jobs``: -1 or 0 is one per core, at most 4 per core."""
    n = os.cpu_count() or 1
    return n if jobs in (-1, 0) else max(1, min(jobs, 4 * n))


class Results:
    """The workers' results as they finish (the batches start running when it is made);
    :meth:`close` aborts the batches still queued without joblib's warning about batches it
    ran but nobody used (they are simply not stored: the next sweep runs them)."""

    def __init__(self, results):
        self._it = iter(results)

    def __iter__(self):
        return self

    def __next__(self):
        return next(self._it)

    def close(self) -> None:
        close = getattr(self._it, "close", None)
        if close is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                close()


def _warm_worker(scenario) -> None:
    """Import the library and load the compiled kernel in a worker (one tiny run)."""
    sv = scenario.solver
    tiny = dataclasses.replace(
        scenario, solver=dataclasses.replace(sv, duration_min=sv.record_every_min),
        disturbance=dataclasses.replace(scenario.disturbance, random=None),
    )
    simulate_batch([tiny])


def start_workers(study: Study, options: RunOptions):
    """Start and warm the loky workers in a background thread (None when the study will run
    in-process): process start-up, imports and kernel loading then overlap the planning."""
    import threading

    n_jobs = n_workers(options.jobs)
    if options.backend != "loky" or n_jobs == 1 or study.scenario.model not in KERNELS:
        return None
    sc = study.scenario
    if (options.jobs in (-1, 0)
            and kernel(sc.model).cost_s(sc.solver) * len(study) < IN_PROCESS_BELOW_S):
        return None

    def warm() -> None:
        from joblib import Parallel, delayed, parallel_config

        with parallel_config(backend="loky", n_jobs=n_jobs, **_BACKEND_PARAMS["loky"]):
            Parallel()(delayed(_warm_worker)(study.scenario) for _ in range(n_jobs))

    t = threading.Thread(target=warm, name="drillctl-warm-workers", daemon=True)
    t.start()
    return t


def execute(ctx: BatchContext, batches, n_jobs: int, options: RunOptions):
    """Start running the batches; an iterator of their
    :class:`~drillctl.study.worker.BatchOutcome` (status counts, kernel time, the encoded
    parts) as they finish.

    With threads or loky the first batches are dispatched before this returns, so the
    caller's remaining bookkeeping overlaps the simulations.  ``batches`` may be a
    generator.  One job (threads or loky): the batches run in this thread.
    """
    if n_jobs == 1 and options.backend in _IN_PROCESS_BACKENDS:
        return (run_batch(ctx, b) for b in batches)
    if options.backend == "threads":
        return _execute_threads(ctx, batches, n_jobs)
    if options.backend == "dask":
        return _execute_dask(ctx, batches, n_jobs, options)
    from joblib import Parallel, delayed, parallel_config

    with parallel_config(backend="loky", n_jobs=n_jobs, **_BACKEND_PARAMS["loky"]):
        par = Parallel(return_as="generator_unordered")
        return par(delayed(run_batch)(ctx, b) for b in batches)


#: Batches in flight per worker thread: one running, one queued (as joblib's pre-dispatch),
#: so a worker never waits for the parent to hand it the next batch.
IN_FLIGHT_PER_WORKER = 2


def _execute_threads(ctx: BatchContext, batches, n_jobs: int):
    """The ``threads`` backend: ``n_jobs`` threads (the kernels release the GIL), the first
    batches submitted before this returns, results yielded as they finish (unordered).

    The parent blocks on the batches' completion instead of polling for it (joblib's
    threading backend wakes the parent every 10 ms: CPU taken from the two workers of a
    two-core machine), and refills the queue as each batch finishes, before it writes the
    batch.  Closing the iterator (Ctrl-C, disk full, --fail-fast) cancels the queued
    batches; the running ones finish unseen (nothing of them is stored).
    """
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    pool = ThreadPoolExecutor(n_jobs, thread_name_prefix="drillctl-worker")
    todo = iter(batches)
    pending = set()

    def submit(k: int) -> None:
        for b in itertools.islice(todo, k):
            pending.add(pool.submit(run_batch, ctx, b))

    try:
        submit(IN_FLIGHT_PER_WORKER * n_jobs)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise

    def results():
        nonlocal pending
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                submit(len(done))
                for f in done:
                    yield f.result()
        finally:
            for f in pending:
                f.cancel()
            pool.shutdown(wait=False, cancel_futures=True)

    return results()


def _execute_dask(ctx: BatchContext, batches, n_jobs: int, options: RunOptions):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise DrillctlError(
            "the dask backend needs the optional extra: pip install 'drillctl[dask]'"
        ) from exc
    from joblib import Parallel, delayed, parallel_config

    cluster = None
    if options.scheduler:
        try:
            client = Client(options.scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise DrillctlError(
                f"cannot reach the dask scheduler at {options.scheduler} within "
                f"{SCHEDULER_TIMEOUT_S} s ({type(exc).__name__}: {exc}); is it running? "
                "Nothing was run.") from None
    else:
        cluster = LocalCluster(n_workers=n_jobs, threads_per_worker=1, host="127.0.0.1",
                               dashboard_address=None, processes=True)
        client = Client(cluster)
    try:
        with parallel_config(backend="dask", wait_for_workers_timeout=30):
            par = Parallel(return_as="generator_unordered")
            yield from par(delayed(run_batch)(ctx, b) for b in batches)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
