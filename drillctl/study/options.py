"""The options of a study run (``drillctl sweep``) and their checks, before anything runs.

:class:`RunOptions` (also :class:`drillctl.study.runner.RunOptions`); the ranges:
``jobs`` N >= 1 or :data:`ALL_CORES` (-1; 0 is not a number of workers), ``batch_size``
N >= 1, a lock wait >= 0 s, a known backend, and a dask scheduler address
(``tcp://HOST:PORT``) only with the dask backend.  The code below trusts them:
:func:`drillctl.study.backends.n_workers` turns ``jobs`` into the number of workers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..errors import SpecError

__all__ = ["ALL_CORES", "BACKENDS", "SCHEDULER_TIMEOUT_S", "RunOptions", "check_options"]

#: ``--jobs`` for one worker per core: the one accepted value below 1.
ALL_CORES = -1

#: joblib backends: ``threads`` (default: the compiled kernels release the GIL, so threads
#: run them on every core with no process start-up), ``loky`` (worker processes), ``dask``
#: (a dask.distributed cluster through joblib's dask backend).
BACKENDS = ("threads", "loky", "dask")

#: A dask scheduler address: ``tcp://HOST:PORT`` (or tls, ws, wss, ucx, inproc).
_SCHEDULER_RE = re.compile(r"^(tcp|tls|ws|wss|ucx|inproc)://[^\s/:]+(:\d{1,5})?/?$")
#: Seconds to wait for a dask scheduler before giving up with a message.
SCHEDULER_TIMEOUT_S = 5


@dataclass(frozen=True)
class RunOptions:
    """How to run a study.

    Attributes
    ----------
    jobs : int
        Parallel workers, N >= 1 or :data:`ALL_CORES` (-1: one per core; checked by
        :func:`check_options`): threads with ``threads``, processes with ``loky``, the
        processes of a local cluster with ``dask`` and no ``scheduler`` (a scheduler's
        cluster brings its own workers).  A study too small to gain from them runs
        in-process with ``loky`` and ``jobs = -1``
        (:data:`drillctl.study.backends.IN_PROCESS_BELOW_S`).
    backend : {"threads", "loky", "dask"}
        ``threads``: joblib's threading backend (the kernels run without the GIL);
        ``loky``: worker processes; ``dask``: a dask.distributed cluster.
    scheduler : str or None
        dask.distributed scheduler address (``tcp://HOST:PORT``); None with ``dask`` starts
        a LocalCluster.
    fresh : bool
        Delete the study's stored runs first.
    fail_fast : bool
        Stop at the first run that fails or diverges.
    batch_size : int or None
        Runs per batch (default: chosen from the number of runs and workers).
    lock_wait_s : float
        How long to wait for another process holding the study's lock.
    """

    jobs: int = ALL_CORES
    backend: str = "threads"
    scheduler: str | None = None
    fresh: bool = False
    fail_fast: bool = False
    batch_size: int | None = None
    lock_wait_s: float = 0.0


def check_options(options: RunOptions) -> None:
    """Reject options that make no sense, before anything runs.

    Raises
    ------
    SpecError
        ``jobs`` 0 or below -1 (:data:`ALL_CORES`), ``batch_size`` below 1, a negative
        lock wait, an unknown backend, a ``scheduler`` without the dask backend or one that
        is not an address ``tcp://HOST:PORT``.
    """
    if isinstance(options.jobs, bool) or not isinstance(options.jobs, int) or (
            options.jobs < 1 and options.jobs != ALL_CORES):
        raise SpecError(f"expected a number of workers >= 1, or -1 for all cores; got "
                        f"{options.jobs!r}", key="--jobs")
    if options.batch_size is not None and (isinstance(options.batch_size, bool)
                                           or options.batch_size < 1):
        raise SpecError(f"expected a number of runs per batch >= 1; got {options.batch_size!r}",
                        key="--batch-size")
    if not options.lock_wait_s >= 0:
        raise SpecError(f"expected seconds >= 0; got {options.lock_wait_s!r}", key="--wait")
    if options.backend not in BACKENDS:
        raise SpecError(f"unknown backend {options.backend!r}; expected one of "
                        f"{', '.join(BACKENDS)}", key="--backend")
    if options.scheduler is not None:
        if options.backend != "dask":
            raise SpecError("a scheduler address is for the dask backend: add --backend dask "
                            f"(the backend is {options.backend!r})", key="--scheduler")
        if not _SCHEDULER_RE.match(options.scheduler):
            raise SpecError(f"expected a dask scheduler address such as tcp://HOST:PORT; got "
                            f"{options.scheduler!r}", key="--scheduler")
