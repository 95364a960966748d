"""What a run's ``status`` can be: the names declared once, for the code that writes them
(:mod:`drillctl.simulate`, :mod:`drillctl.study.worker`) and the code that counts or reads
them (the study runner, the store, the time-series policy, the CLI).

``ok``
    The run reached its end with a finite state and its attitude error within
    ``solver.error_bound``.
``diverged``
    Its state went non-finite or its error beyond ``solver.error_bound``: a result (its
    metrics and time series up to there are stored), not an error.
``failed``
    Its kernel raised; the run's ``message`` says why, and only its parameters are stored.

No imports: every layer may read it (the kernels' own status codes are
:data:`drillctl.kernels.layout.STATUS_OK` and ``STATUS_DIVERGED``; a failed run never
leaves a kernel).
"""

from __future__ import annotations

__all__ = ["DIVERGED", "FAILED", "OK", "STATUSES"]

OK = "ok"
DIVERGED = "diverged"
FAILED = "failed"
#: Every status, in the order the store counts them (``n_ok``, ``n_diverged``, ``n_failed``).
STATUSES = (OK, DIVERGED, FAILED)
