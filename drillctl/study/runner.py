"""Run a study: slices of the design -> threads, processes or dask -> kernels -> the database.

The parent validates the whole design first (:func:`drillctl.study.plan.make_plan`), then
cuts it into slices of design points as the workers ask for them (each slice's run ids
hashed in bulk on the way; runs already committed in the database are skipped; the last
batches shrink so that the workers finish together) and hands them to the workers: a
thread pool (``threads``), joblib's loky processes or dask (``return_as="generator_unordered"``),
results taken as they finish.  Nothing in the parent holds the design whole: its
memory does not grow with the number of runs.  A worker simulates its batch and encodes it for the
database (:func:`drillctl.store.batch.encode_batch`); the encoded batches stream back as
they finish and the parent only writes their bytes, one Parquet part each, so memory stays
bounded whatever the campaign size.  A batch whose kernel raises is retried run by run; a
run that still raises is recorded with status ``failed`` and its message.  Progress is
reported through a callback.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from .. import __version__, schema
from ..errors import SpecError, StoreError
from ..kernels.layout import N_SIGNALS
from ..kernels.lfm_simd import LANES
from ..kernels.registry import KERNELS, kernel
from ..plain import PlainData
from ..run_status import DIVERGED, FAILED, OK
from ..stability.study import STABILITY_UNITS, study_stability_frame
from ..store.db import RunDatabase
from ..store.parquet import part_files
from ..store.provenance import provenance
from ..store.records import override_texts
from ..store.upgrade import older_studies, study_files, upgrade_study
from .backends import (
    DaskPool,
    Results,
    execute,
    in_process,
    n_workers,
    start_workers,
)
from .extension import check_same_spec
from .options import RunOptions, check_options
from .plan import Plan, Study, make_plan
from .worker import BatchContext


@dataclass
class Progress:
    """Progress of a study run, handed to the progress callback after every batch.

    ``already_stored`` counts the runs the database held when the run started (a resumed
    study), ``skipped`` those of them met so far in the design, ``done`` the runs stored
    since.
    """

    total: int
    skipped: int
    already_stored: int = 0
    done: int = 0
    ok: int = 0
    diverged: int = 0
    failed: int = 0
    started_s: float = field(default_factory=time.perf_counter)

    @property
    def to_run(self) -> int:
        return self.total - self.skipped

    @property
    def stored(self) -> int:
        """Runs of the study in the database now (stored before, and by this run)."""
        return min(self.already_stored + self.done, max(self.total, 0))

    @property
    def elapsed_s(self) -> float:
        return time.perf_counter() - self.started_s

    @property
    def rate_per_s(self) -> float:
        return self.done / self.elapsed_s if self.elapsed_s > 0 else 0.0

    @property
    def eta_s(self) -> float:
        r = self.rate_per_s
        return (self.to_run - self.done) / r if r > 0 else float("nan")


@dataclass(frozen=True)
class StudySummary(PlainData):
    """What ``drillctl sweep`` reports at the end."""

    study_id: str
    db_root: str
    planned: int
    skipped: int
    ran: int
    ok: int
    diverged: int
    failed: int
    wall_s: float
    kernel_s: float
    stopped_early: bool
    #: One line when the sweep moved an older drillctl's parts to quarantine, else empty.
    healed: str = ""
    #: One line when the sweep rewrote files of an older format version (no simulation) or
    #: other studies of the database are in one, else empty.
    upgraded: str = ""

    @property
    def exit_code(self) -> int:
        return 0 if (self.failed == 0 and not self.stopped_early) else 1


# ----------------------------------------------------------------------------- parent


def batch_context(plan: Plan) -> BatchContext:
    """What the workers need of a study (sent with every batch instead of the study)."""
    study = plan.study
    return BatchContext(study.study_id, plan.layout, study.storage,
                        study.stability.include_drop_rate, schema.runs_units(), study.criteria)


#: Full-size batches per worker: few, so that per-batch costs (packing, the metrics' and
#: the rows' per-call overheads, two Parquet parts) stay small beside the runs; the last
#: batches shrink (:func:`_tail_size`), so the workers still end together (docs/solver.md,
#: "Measured": the worker CPU of 4 and of 12 batches per worker).
BATCHES_PER_WORKER = 4
#: Kernel time a batch aims at [s] on one core: cheap runs go in large batches (per-batch
#: costs are then small beside the runs), expensive ones in batches of a few lanes.
BATCH_KERNEL_S = 0.25
#: Largest batch (runs): bounds a worker's memory (Arrow rows, metrics) per batch.
MAX_BATCH = 4096
#: Records a batch holds at most [bytes]: a worker simulating a batch holds about twice
#: its records (the kernel's output per step and the batch's in run order) and the
#: metrics' temporaries, so this bounds a sweep's memory per worker whatever the runs'
#: record counts (``solver.record_every``) -- a batch of 4096 runs of 801 records each
#: held 4096 x 801 x 14 x 8 bytes = 367 MB of records alone.
BATCH_RECORD_BYTES = 24 * 2 ** 20


def _batch_size(n_runs: int, n_jobs: int, cost_per_run_s: float = 0.01,
                record_bytes_per_run: int = 0) -> int:
    """Runs per batch: about BATCHES_PER_WORKER batches per worker, a multiple of the
    kernel's lanes, at most 256 or (cheap runs) what takes BATCH_KERNEL_S of kernel time,
    never more than MAX_BATCH, and never more records than BATCH_RECORD_BYTES (but at
    least one lane's worth of runs)."""
    size = -(-n_runs // (BATCHES_PER_WORKER * n_jobs))
    cap = max(256, int(BATCH_KERNEL_S / max(cost_per_run_s, 1e-12)))
    if record_bytes_per_run > 0:
        cap = min(cap, max(LANES, BATCH_RECORD_BYTES // record_bytes_per_run // LANES * LANES))
    return max(1, min(MAX_BATCH, cap, -(-size // LANES) * LANES))


def _record_bytes_per_run(plan: Plan) -> int:
    """Bytes of one run's records (``rec``: records x ``layout.N_SIGNALS`` float64), the
    largest over the plan's groups."""
    return max((kernel(g.scenario.model).n_records(g.scenario.solver) for g in plan.groups
                if g.scenario.model in KERNELS), default=0) * N_SIGNALS * 8


def _tail_size(size: int, remaining: int, n_jobs: int) -> int:
    """Size of the next batch when ``remaining`` runs are left (guided self-scheduling).

    ``size`` until fewer than two batches per worker are left (two per worker are kept
    queued); then an equal share of what is left over those ``2 * n_jobs`` batches, a
    multiple of the kernel's lanes.  The last batches are small, so no worker idles long
    at the end while another one finishes a full batch.  One worker: always ``size``.
    """
    if n_jobs <= 1:
        return size
    guided = -(-remaining // (2 * n_jobs))
    return max(min(size, LANES), min(size, -(-guided // LANES) * LANES))


def _head_size(size: int, k: int, n_jobs: int) -> int:
    """Size of batch ``k`` of the first ``n_jobs - 1``: ``(k + 1) / n_jobs`` of ``size``
    (a multiple of the kernel's lanes), so the workers start out of step.

    Batches of equal cost started together end together, and the workers then do their
    Python part of a batch (packing, metrics, rows) at the same time and wait for each
    other's GIL; that contention keeps them in step.  Started ``1 / n_jobs`` of a batch
    apart, one worker's Python part falls in the others' kernel calls (which release the
    GIL).
    """
    return max(LANES, -(-(size * (k + 1) // n_jobs) // LANES) * LANES)


def _todo_batches(plan: Plan, done: frozenset, size: int, prog: Progress, n_jobs: int = 1):
    """Batches of the runs still to do, hashed on the fly as the workers ask (generator).

    Runs already stored (``done``) are counted in ``prog.skipped`` as they are met; repeated
    grid points are not runs of their own (``prog.total`` counts them out up front).
    The first batches are staggered (:func:`_head_size`); batches shrink towards the end of
    the study (:func:`_tail_size`).
    """
    n = len(plan)
    start = 0
    k = 0
    while start < n:
        step = _tail_size(size, n - start, n_jobs)
        if k < n_jobs - 1:
            step = min(step, _head_size(size, k, n_jobs))
        k += 1
        stop = start + step
        batch, n_done = plan.batch(start, stop, done)
        prog.skipped += n_done
        start = stop
        if batch is not None:
            yield batch


def run_study(
    study: Study,
    db: RunDatabase,
    options: RunOptions = RunOptions(),  # noqa: B008 - frozen (study.options)
    progress: Callable[[Progress], None] | None = None,
) -> StudySummary:
    """Plan, skip what is stored, run the rest, store it.

    Parameters
    ----------
    study : Study
    db : RunDatabase
    options : RunOptions
    progress : callable, optional
        Called with a :class:`Progress` after planning and after every stored batch.

    Raises
    ------
    SpecError
        If a design point is invalid (before anything runs).
    LockedError
        If another process writes the same study.
    """
    check_options(options)
    if study.scenario.model not in KERNELS:  # the open-loop model comparison
        raise SpecError(
            "an open-loop model comparison is one run: use `drillctl simulate` for it",
            file=study.file, key="study.model",
        )
    t_start = time.perf_counter()
    warm = start_workers(study, options)  # workers start while the parent plans
    pool = warm if isinstance(warm, DaskPool) else None
    try:
        plan = make_plan(study)  # validates the whole design before anything runs
    except BaseException:
        if pool is not None:
            pool.close()
        raise
    finally:
        if warm is not None and pool is None:
            warm.join()
    sid = study.study_id
    # the cleanup closes the results on any way out (Ctrl-C, disk full, an error before the
    # first batch is stored): the queued batches are aborted before the lock is released
    with contextlib.ExitStack() as cleanup:
        if pool is not None:
            cleanup.callback(pool.close)
            pool.join()  # connected (or the LocalCluster started), workers warmed
        cleanup.enter_context(db.lock(sid, wait=options.lock_wait_s))
        study_files(db, sid)  # a study of a newer drillctl: refused before anything is done
        effective = _same_spec(study, db, options.fresh)
        if options.fresh:
            db.delete_study(sid)
        left = db.open_for_writing(sid)
        healed = _heal(db, sid, plan)  # before planning what to compute
        upgraded = _upgrade(db, sid, left)
        done = db.done_run_ids(sid)
        prog = Progress(total=plan.n_unique, skipped=0, already_stored=len(done))
        n_jobs = n_workers(options.jobs) if pool is None else pool.threads
        cost = plan.cost_per_run_s
        if options.backend == "loky" and in_process(options.jobs, cost * len(plan)):
            n_jobs = 1
        size = options.batch_size or _batch_size(len(plan), n_jobs, cost,
                                                 _record_bytes_per_run(plan))
        # identified (hashed) lazily as the workers ask for batches: hashing overlaps the
        # simulations instead of preceding them; the design was validated above
        batches = _todo_batches(plan, done, size, prog, n_jobs)
        record = {
            "name": study.name,
            "file": study.file,
            "spec_text": study.text,
            "spec_hash": study.spec_hash,
            "spec_effective": effective,
            "seed": study.seed,
            "overrides": override_texts(study.overrides),
            "planned_runs": plan.n_unique,
            "planned_by_controller": plan.runs_by_controller(),
            # the study's first start: a resumed or no-op re-sweep keeps it (--fresh resets)
            "started": _first_started(db, sid) or dt.datetime.now(dt.UTC).isoformat(
                timespec="seconds"),
            "finished": None,
            "stopped_early": False,
            "drillctl_version": __version__,
        }
        results = cleanup.enter_context(contextlib.closing(
            Results(execute(batch_context(plan), batches, n_jobs, options, pool))))
        # written while the first batches run (before any run is stored)
        record.update(provenance())
        db.write_study(sid, record)
        db.write_stability(sid, study_stability_frame(study.scenario, study.stability),
                           STABILITY_UNITS)
        if progress:
            progress(prog)
        kernel_s = 0.0
        stopped = False
        for out in results:
            try:  # the workers encoded it: only bytes to write here
                db.write_encoded(out.encoded)
            except StoreError as exc:  # disk full ...: the batch left nothing behind
                raise StoreError(f"{exc}. {prog.stored} of {prog.total} runs of study {sid!r} "
                                 "are stored; free space and run the same command to "
                                 "resume") from exc
            prog.done += len(out)
            prog.ok += out.counts.get(OK, 0)
            prog.diverged += out.counts.get(DIVERGED, 0)
            prog.failed += out.counts.get(FAILED, 0)
            kernel_s += out.kernel_s
            if progress:
                progress(prog)
            if options.fail_fast and (prog.failed or prog.diverged):
                stopped = True
                results.close()  # joblib: abort the batches still queued
                break
        record["planned_runs"] = prog.total  # repeated design points counted once
        record["finished"] = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        # this sweep's outcome: stopped with runs of the design still not run
        stopped = stopped and prog.done < prog.to_run
        record["stopped_early"] = stopped
        db.write_study(sid, record)
    return StudySummary(
        study_id=sid,
        db_root=str(db.root),
        planned=prog.total,
        # every planned run was stored before or ran now (exact; prog.skipped is counted as
        # the workers are fed and may lag behind with joblib's dispatch thread)
        skipped=prog.skipped if stopped else prog.total - prog.done,
        ran=prog.done,
        ok=prog.ok,
        diverged=prog.diverged,
        failed=prog.failed,
        wall_s=time.perf_counter() - t_start,
        kernel_s=kernel_s,
        stopped_early=stopped,
        healed=healed,
        upgraded=upgraded,
    )


def _heal(db: RunDatabase, sid: str, plan: Plan) -> str:
    """Move the study's superseded and old-format runs parts to quarantine (the study lock
    held); one line saying so, or empty (:mod:`drillctl.store.heal`)."""
    if not part_files(db.partition("runs", sid)):
        return ""  # a new study: nothing to hash the plan for
    healed = db.heal(sid, frozenset(plan.run_ids_all()))
    return healed.summary() if healed else ""


def _upgrade(db: RunDatabase, sid: str, cleanup) -> str:
    """Rewrite the study's files of an older format version in this drillctl's (no
    simulation; the study lock held, :mod:`drillctl.store.upgrade`); one line saying so,
    and naming the other studies of the database still in an older version, or empty."""
    done = upgrade_study(db, sid, cleanup)
    lines = [done.summary()] if done else []
    others = older_studies(db, but=sid)
    if others:
        shown = ", ".join(others[:5]) + (f" and {len(others) - 5} more" if len(others) > 5
                                         else "")
        many = len(others) > 1
        lines.append(f"{len(others)} other stud{'ies' if many else 'y'} of this database in "
                     f"an older format version ({shown}): `drillctl db upgrade` rewrites "
                     f"{'them' if many else 'it'} without simulating")
    return "\n".join(lines)


def _same_spec(study: Study, db: RunDatabase, fresh: bool) -> dict:
    """The study's effective spec; raises SpecError if the database holds the study under
    another spec that this one does not extend (:mod:`drillctl.study.extension`)."""
    record = None
    if not fresh and db.has_study_record(study.study_id):
        try:
            record = db.read_study(study.study_id)
        except StoreError:  # unreadable record (quarantined): rewritten below
            record = None
    return check_same_spec(record or {}, study.study_id, str(db.root), study.text, study.overrides,
                           study.file)


def _first_started(db: RunDatabase, study_id: str) -> str | None:
    """``started`` of the study's stored record (None without one or without the field)."""
    try:
        return db.read_study(study_id).get("started") or None
    except StoreError:
        return None
