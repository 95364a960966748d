"""What a tuning leaves behind: its candidates and record in the run database.

:func:`store_tuning` writes every candidate of a :class:`~drillctl.tune.tuning.TuneResult`
(the study's own values, the map, the simulated candidates, the trade-off searches, the
report's feasible-region grid) as the rows of :data:`drillctl.schema.TUNING`, and the
tuning's record (spec text, seed, problem, result) into the study's tunings file
(:mod:`drillctl.store.tunings`, one atomic write, under the study's lock).
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from .. import __version__
from ..store.db import RunDatabase
from ..store.provenance import provenance
from ..store.tunings import write_tuning
from .envelope import LOOPS, Margins
from .requirements import slacks, smallest, violation
from .tuning import TuneResult

__all__ = ["candidate_columns", "params_rows", "store_tuning", "tuning_record"]

#: How long a tuning waits for a sweep of its study holding the study's lock [s].
LOCK_WAIT_S = 30.0


def candidate_columns(result: TuneResult) -> dict[str, np.ndarray]:
    """The :data:`drillctl.schema.TUNING` columns of every candidate of a tuning."""
    s = result.search
    p = result.problem
    cands = s.candidates
    n = len(cands)
    cols: dict[str, object] = {
        "candidate": np.array([c.number for c in cands], dtype=np.int64),
        "phase": np.array([c.phase for c in cands], dtype=object),
    }
    specs = {q.key: q for q in p.params}
    for key, spec in [(q.key, q.spec) for q in p.params] + [(t.key, t.spec) for t in p.ties]:
        unit_of = specs[key] if key in specs else specs[next(t.same_as for t in p.ties
                                                              if t.key == key)]
        factor = unit_of.factor
        cols[spec.column] = np.array([_magnitude(c.overrides[key]) * factor for c in cands])
    m = Margins.concat([c.margins for c in cands])
    for f in ("delay_margin_ft", "delay_margin_min", "phase_margin_deg", "gain_margin",
              "stability"):
        cols[f] = m.field(f)
    sl = {c.number: slacks(p, c.margins) for c in cands}
    cols["margins_ok"] = np.array([bool(smallest(sl[c.number])[0] >= 0.0) for c in cands])
    binding, point, loop = [], [], []
    for c in cands:
        name = min(sl[c.number], key=lambda k: (float(sl[c.number][k][0]), k))
        column = "stability" if name == "stability" else p.requirement(name).column
        pos = int(c.margins.worst[column][0])
        binding.append(name)
        point.append(int(result.envelope.point_index[pos]))
        loop.append(LOOPS[int(c.margins.worst_loop[column][0])])
    cols["binding"] = np.array(binding, dtype=object)
    cols["worst_point_index"] = np.array(point, dtype=np.int64)
    cols["worst_loop"] = np.array(loop, dtype=object)
    sim = [c.evaluation is not None for c in cands]
    cols["objective"] = np.array([c.evaluation.objective if ok else np.nan
                                  for c, ok in zip(cands, sim, strict=True)])
    cols["runs_not_ok"] = [c.evaluation.not_ok if ok else None
                           for c, ok in zip(cands, sim, strict=True)]
    viol = [violation(p, c, c.level, s.tradeoff_unit) if ok else None
            for c, ok in zip(cands, sim, strict=True)]
    cols["violation"] = viol
    cols["feasible"] = [None if v is None else v == 0.0 for v in viol]
    level = np.array([np.nan if c.level is None else c.level for c in cands])
    for unit in ("ft", "min"):
        cols[f"level_delay_margin_{unit}"] = level if s.tradeoff_unit == unit \
            else np.full(n, np.nan)
    return cols


def _magnitude(value: float | str) -> float:
    return float(value) if not isinstance(value, str) else float(value.split()[0])


def params_rows(result: TuneResult) -> list[dict]:
    """The tuned keys (key, unit, low, high, scale, start, column) then the tied ones (key,
    same_as, column), as the record keeps them."""
    p = result.problem
    return ([{"key": q.key, "unit": q.unit, "low": q.low, "high": q.high, "scale": q.scale,
              "start": q.start, "column": q.spec.column} for q in p.params]
            + [{"key": x.key, "same_as": x.same_as, "column": x.spec.column} for x in p.ties])


def tuning_record(result: TuneResult, finished: str) -> dict:
    """The tuning's record: the study (file, spec text, seed), the problem, the result."""
    t = result.tuning
    p = result.problem
    return {
        "study_id": t.study.study_id,
        "name": t.study.name,
        "file": t.study.file,
        "spec_text": t.study.text,
        "overrides": {k: str(v) for k, v in t.study.overrides.items()},
        "seed": t.study.seed,
        "design_runs": len(result.envelope),
        "params": params_rows(result),
        "objective": {"metric": p.objective.metric, "statistic": p.objective.statistic.name,
                      "unit": p.objective.unit},
        "require": [{"name": r.name, "value": r.value, "unit": r.unit, "text": r.text}
                    for r in p.margins],
        "require_statistics": [{"metric": r.metric, "statistic": r.statistic.name,
                                "sense": r.sense, "bound": r.bound, "text": r.text}
                               for r in p.stats],
        "budget": p.budget,
        "tradeoff_levels": p.tradeoff,
        "loops": p.loops,
        "result": result.to_dict(),
        "started": result.started,
        "finished": finished,
        "drillctl_version": __version__,
        **provenance(),
    }


def store_tuning(db: RunDatabase, result: TuneResult) -> Path:
    """Write a tuning's candidates and record into the database (atomically, under the
    study's lock); returns the file's path."""
    sid = result.tuning.study.study_id
    finished = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    units = {"objective": result.problem.objective.unit}
    with db.lock(sid, wait=LOCK_WAIT_S):
        return write_tuning(db.root, sid, candidate_columns(result), units,
                            tuning_record(result, finished))
