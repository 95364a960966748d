"""The Monte Carlo objective: a candidate's whole design run through the sweep's engine.

A candidate is the study with its tuned keys written into the file's TOML
(:func:`candidate_study`, as ``--set`` would: the same spec reading, so the same resolved
scenario as a study file holding those values); :func:`drillctl.study.plan.make_plan`
plans it exactly as ``drillctl sweep`` does, and its batches run through the sweep worker
(:func:`drillctl.study.worker.batch_rows`: the same packing, kernels, metrics, margins and
rows) in a pool of threads kept for the whole tuning (the compiled kernels release the GIL;
no process starts per candidate).  Nothing is written: the rows stay in memory and only the
columns the objective and the requirements read are kept.

Every candidate runs the same design points with the same seeds (common random numbers:
the design and its run seeds come from the study seed, not from the candidate), so two
candidates differ by their gains only, not by sampling noise.  The statistic is taken over
the runs in design order (``point_index``), which is what makes a sweep of the tuned study
reproduce it bit for bit (:func:`design_statistic`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from ..analysis.statistics import Statistic
from ..errors import DrillctlError
from ..kernels.lfm_simd import LANES
from ..run_status import OK
from ..scenario import Storage
from ..spec.scenario import scenario_from_raw
from ..spec.source import apply_overrides
from ..study.backends import n_workers
from ..study.plan import Study, make_plan
from ..study.runner import MAX_BATCH, batch_context
from ..study.worker import batch_rows
from .problem import TuneProblem

__all__ = ["Evaluation", "MonteCarlo", "candidate_study", "design_statistic"]


@dataclass(frozen=True)
class Evaluation:
    """A candidate's Monte Carlo result.

    Attributes
    ----------
    objective : float
        The objective's statistic over the design's runs (NaN: nothing ran).
    requirements : tuple of float
        The statistic of each ``[tune.require]`` metric requirement, in order.
    runs : int
        Runs of the design.
    not_ok : int
        Runs that diverged or failed (any makes the candidate infeasible).
    message : str
        Why the first run that is not ok is not ("" when all are).
    """

    objective: float
    requirements: tuple[float, ...]
    runs: int
    not_ok: int
    message: str = ""


def candidate_study(study: Study, overrides: dict) -> Study:
    """The study with ``overrides`` (dotted key -> TOML value) written into its file.

    Raises
    ------
    SpecError
        A value the spec refuses (named by its key).
    """
    raw = apply_overrides(study.raw, overrides)
    sections = frozenset(k.split(".", 1)[0] for k in overrides)
    scen = scenario_from_raw(raw, study.source, overridden=set(study.overrides),
                             base=study.scenario, changed=sections)
    return dataclasses.replace(study, raw=raw, scenario=scen)


def design_statistic(point_index, values, statistic: Statistic, worst: float = math.inf
                     ) -> float:
    """``statistic`` of a metric over a design's runs, taken in design order.

    Parameters
    ----------
    point_index : array_like of int [n]
    values : array_like of float [n]
        The metric of each run (NaN or None: counted as ``worst``).
    statistic : Statistic
    worst : float
        ``+inf`` for a metric to keep low (objective, ``max =`` requirements), ``-inf``
        for one to keep high.
    """
    order = np.argsort(np.asarray(point_index, dtype=np.int64), kind="stable")
    v = np.asarray(values, dtype=np.float64)[order]
    return statistic.of(v, worst)


class MonteCarlo:
    """Runs candidates' designs in memory on a pool of ``jobs`` threads (module docstring).

    Parameters
    ----------
    study : Study
    problem : TuneProblem
    jobs : int
        Worker threads (-1: one per core).

    Use as a context manager (the pool is shut down on exit).
    """

    def __init__(self, study: Study, problem: TuneProblem, jobs: int = -1):
        self.study = study
        self.problem = problem
        self.n_jobs = n_workers(jobs)
        self._pool = ThreadPoolExecutor(self.n_jobs, thread_name_prefix="drillctl-tune") \
            if self.n_jobs > 1 else None
        self._columns = ["point_index", "status", "message", problem.objective.metric,
                         *(r.metric for r in problem.stats)]

    def __enter__(self) -> MonteCarlo:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def evaluate(self, candidates: Sequence[Sequence[float]]) -> list[Evaluation]:
        """Run the design of every candidate (magnitudes of the free parameters) and take
        the statistics; all candidates' batches share the pool."""
        return self.run([self.problem.overrides(x) for x in candidates])

    def run(self, overrides: Sequence[dict]) -> list[Evaluation]:
        """:meth:`evaluate` of studies given by their overrides (``{}``: the study as
        written)."""
        jobs, evaluations, where = [], [None] * len(overrides), []
        split = max(1, -(-self.n_jobs // max(1, len(overrides))))
        for c, ov in enumerate(overrides):
            try:
                plan = make_plan(candidate_study(self.study, ov) if ov else self.study)
            except DrillctlError as exc:  # refused by the spec: no run of it can be made
                evaluations[c] = Evaluation(math.nan, (), 0, 1, str(exc))
                continue
            ctx = dataclasses.replace(batch_context(plan), storage=Storage("none"))
            n = len(plan)
            per_batch = -(-n // split)
            size = min(MAX_BATCH, max(LANES, -(-per_batch // LANES) * LANES))
            for start in range(0, n, size):
                b, _ = plan.batch(start, start + size)
                if b is not None:
                    jobs.append((ctx, b))
                    where.append(c)
        if self._pool is None:
            tables = [batch_rows(ctx, b) for ctx, b in jobs]
        else:
            tables = list(self._pool.map(lambda job: batch_rows(*job), jobs))
        per: dict[int, list[pa.Table]] = {}
        for c, t in zip(where, tables, strict=True):
            per.setdefault(c, []).append(t.select(self._columns))
        for c, parts in per.items():
            evaluations[c] = self._evaluation(pa.concat_tables(parts))
        return evaluations

    def _evaluation(self, t: pa.Table) -> Evaluation:
        p = self.problem
        idx = t.column("point_index").to_numpy()

        def values(name: str) -> np.ndarray:
            return t.column(name).cast(pa.float64()).to_numpy(zero_copy_only=False)

        status = np.array(t.column("status").to_pylist(), dtype=object)
        bad = np.flatnonzero(status != OK)
        message = ""
        if len(bad):
            i = bad[np.argmin(idx[bad])]
            message = (f"design point {int(idx[i])}: {status[i]} "
                       f"({t.column('message')[int(i)].as_py()})")
        objective = design_statistic(idx, values(p.objective.metric), p.objective.statistic)
        reqs = tuple(design_statistic(idx, values(r.metric), r.statistic,
                                      math.inf if r.sense == "max" else -math.inf)
                     for r in p.stats)
        return Evaluation(objective, reqs, t.num_rows, len(bad), message)
