"""Where a study's batches run: in this thread, a thread pool, loky processes or dask.

:func:`execute` starts the batches on the backend that :class:`~drillctl.study.runner.RunOptions`
names and yields each batch's :class:`~drillctl.study.worker.BatchOutcome` as it finishes;
:class:`Results` wraps that stream so that closing it (Ctrl-C, disk full, ``--fail-fast``)
aborts the batches still queued; :func:`start_workers` starts and warms loky workers, or
connects to a dask cluster (starting a LocalCluster without ``--scheduler``) and warms its
workers, while the parent plans.  The runner (:mod:`drillctl.study.runner`) decides what to
run and stores what comes back; this module only moves batches to workers and results back.

On dask a task is a batch (:func:`~drillctl.study.worker.run_batch` of one
:class:`~drillctl.study.columns.RunBatch`), never a run: a campaign is as many tasks as it
has batches, and at most :data:`IN_FLIGHT_PER_WORKER` per worker thread are submitted at a
time (the next one as each finishes), so the scheduler and the client hold a bounded number
of tasks and results whatever the campaign's size.  What every batch needs of the study
(:class:`~drillctl.study.worker.BatchContext`) is sent to the workers once.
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
from .options import ALL_CORES, SCHEDULER_TIMEOUT_S
from .worker import BatchContext, run_batch

if TYPE_CHECKING:
    from .options import RunOptions
    from .plan import Study

__all__ = ["IN_PROCESS_BELOW_S", "DaskPool", "Results", "execute", "in_process", "n_workers",
           "start_workers"]

#: Worker processes ignore SIGINT: the parent's Ctrl-C stops them (the same parameters for
#: the warm-up and the sweep, so that loky reuses the warmed workers).
_BACKEND_PARAMS = {"loky": {"initializer": ignore_in_worker}}
_IN_PROCESS_BACKENDS = ("threads", "loky")


#: Below this much estimated kernel work a study runs in the parent process: starting
#: worker processes (and loading the compiled kernels there) costs seconds.
IN_PROCESS_BELOW_S = 2.0


def in_process(jobs: int, work_s: float) -> bool:
    """Whether a study of ``work_s`` estimated seconds of kernel work runs in the parent
    process: with ``--jobs`` left at all cores and less than :data:`IN_PROCESS_BELOW_S`
    of work (an explicit ``--jobs`` is obeyed)."""
    return jobs == ALL_CORES and work_s < IN_PROCESS_BELOW_S


def n_workers(jobs: int) -> int:
    """The number of workers for ``--jobs`` as :func:`~drillctl.study.options.check_options`
    accepts it: :data:`~drillctl.study.options.ALL_CORES` is one per core, N >= 1 is N, at
    most 4 per core."""
    n = os.cpu_count() or 1
    return n if jobs == ALL_CORES else min(jobs, 4 * n)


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
    """Start the workers while the parent plans: loky workers started and warmed in a
    background thread (process start-up, imports and kernel loading overlap the planning),
    or a :class:`DaskPool` (connected or started, its workers warmed, in the background).
    None when the study runs on threads or in-process.  The caller calls ``join()`` before
    it runs batches (a :class:`DaskPool` raises there what went wrong) and passes a
    DaskPool on to :func:`execute`, which closes it."""
    import threading

    if options.backend == "dask":
        return DaskPool(options, n_workers(options.jobs), study.scenario)
    n_jobs = n_workers(options.jobs)
    if options.backend != "loky" or n_jobs == 1 or study.scenario.model not in KERNELS:
        return None
    sc = study.scenario
    if in_process(options.jobs, kernel(sc.model).cost_s(sc.solver) * len(study)):
        return None

    def warm() -> None:
        from joblib import Parallel, delayed, parallel_config

        with parallel_config(backend="loky", n_jobs=n_jobs, **_BACKEND_PARAMS["loky"]):
            Parallel()(delayed(_warm_worker)(study.scenario) for _ in range(n_jobs))

    t = threading.Thread(target=warm, name="drillctl-warm-workers", daemon=True)
    t.start()
    return t


class DaskPool:
    """A dask.distributed client, connected (``--scheduler``) or on a LocalCluster of
    ``n_jobs`` worker processes (one thread each) started here, in a background thread;
    every worker then loads the study's kernel (one tiny run), so that the first batches do
    not wait for imports and compilation caches.

    Attributes
    ----------
    client : distributed.Client or None
        Set once :meth:`join` returned.
    threads : int
        Worker threads of the cluster (what the batches are sized and submitted for).
    """

    def __init__(self, options: RunOptions, n_jobs: int, scenario):
        import threading

        self.client = None
        self.threads = n_jobs
        self._cluster = None
        self._config = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._start, name="drillctl-dask-start",
                                        args=(options, n_jobs, scenario), daemon=True)
        self._thread.start()

    def _start(self, options: RunOptions, n_jobs: int, scenario) -> None:
        try:
            try:
                import dask
                from dask.distributed import Client, LocalCluster
            except ImportError as exc:  # pragma: no cover - depends on the extra
                raise DrillctlError("the dask backend needs the optional extra: pip install "
                                    "'drillctl[dask]'") from exc
            # distributed keeps its last messages of every stream for debugging (1000 by
            # default), each submitted batch among them: a client would hold every batch of
            # a campaign of up to 1000 batches.  A few are kept while the pool is open.
            self._config = dask.config.set({"distributed.admin.low-level-log-length":
                                            MESSAGES_KEPT})
            if options.scheduler:
                try:
                    self.client = Client(options.scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s")
                except (OSError, TimeoutError, ValueError) as exc:
                    raise DrillctlError(
                        f"cannot reach the dask scheduler at {options.scheduler} within "
                        f"{SCHEDULER_TIMEOUT_S} s ({type(exc).__name__}: {exc}); is it "
                        "running? Nothing was run.") from None
            else:
                with dask.config.set({"distributed.nanny.pre-spawn-environ":
                                      _worker_environ(dask.config)}):
                    self._cluster = LocalCluster(n_workers=n_jobs, threads_per_worker=1,
                                                 host="127.0.0.1", dashboard_address=None,
                                                 processes=True)
                self.client = Client(self._cluster)
            self.client.wait_for_workers(1, timeout=WAIT_FOR_WORKERS_S)
            self.threads = max(1, sum(self.client.nthreads().values()))
            if scenario.model in KERNELS:
                self.client.run(_warm_worker, scenario)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller by join()
            self._error = exc

    def join(self) -> None:
        """Wait until the client is ready; raises what went wrong (the pool closed)."""
        self._thread.join()
        if self._error is not None:
            self.close()
            raise self._error

    def close(self) -> None:
        """Close the client and the LocalCluster started here (if any)."""
        self._thread.join()
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None


#: Seconds to wait for the first worker of a dask cluster.
WAIT_FOR_WORKERS_S = 30
#: Messages of each stream distributed keeps for debugging while a pool is open.
MESSAGES_KEPT = 10


def _worker_environ(config) -> dict:
    """The environment dask sets in the worker processes it spawns, without
    ``MALLOC_TRIM_THRESHOLD_``: with it set, glibc stops adapting its mmap threshold, and
    every large temporary array of a batch (the metrics' reductions over the records) is
    mapped and unmapped again (page faults, system time), whatever its value.  Kept: the
    one-thread limits of the numerical libraries (``OMP_NUM_THREADS`` ...)."""
    environ = config.get("distributed.nanny.pre-spawn-environ", default={}) or {}
    return {k: v for k, v in environ.items() if not k.startswith("MALLOC_")}


def execute(ctx: BatchContext, batches, n_jobs: int, options: RunOptions,
            pool: DaskPool | None = None):
    """Start running the batches; an iterator of their
    :class:`~drillctl.study.worker.BatchOutcome` (status counts, kernel time, the encoded
    parts) as they finish.

    The first batches are dispatched before this returns, so the caller's remaining
    bookkeeping overlaps the simulations.  ``batches`` may be a generator.  One job
    (threads or loky): the batches run in this thread.  ``pool``: the dask backend's
    (:func:`start_workers`, joined), closed when the iterator is.
    """
    if n_jobs == 1 and options.backend in _IN_PROCESS_BACKENDS:
        return (run_batch(ctx, b) for b in batches)
    if options.backend == "threads":
        return _execute_threads(ctx, batches, n_jobs)
    if options.backend == "dask":
        return _execute_dask(ctx, batches, pool)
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


def _execute_dask(ctx: BatchContext, batches, pool: DaskPool):
    """The ``dask`` backend: one task per batch, ``IN_FLIGHT_PER_WORKER`` per worker thread
    submitted at a time (the next as each finishes), results yielded as they finish
    (unordered) and released; the context sent to every worker once.  Closing the
    iterator cancels the tasks not finished and closes the pool."""
    from dask.distributed import as_completed

    client = pool.client
    todo = iter(batches)
    running = as_completed()

    def submit(k: int) -> None:
        for b in itertools.islice(todo, k):
            running.add(client.submit(run_batch, shared, b, pure=False))

    try:
        shared = client.scatter(ctx, broadcast=True, hash=False)
        submit(IN_FLIGHT_PER_WORKER * pool.threads)
    except BaseException:
        pool.close()
        raise

    def results():
        try:
            for future in running:
                out = future.result()
                future.release()
                submit(1)
                yield out
        finally:
            client.cancel(list(running.futures))
            pool.close()

    return results()
