"""What every section of a study report is handed: one :class:`ReportContext`.

A section builder (:mod:`drillctl.report.registry`) takes the context and returns a
:class:`~drillctl.report.html.Section` or None (the study does not ask that question).  It
never opens the database itself: it asks the context for

* the columns it needs of the runs table (:meth:`ReportContext.runs`, design keys in the
  study's own unit under their dotted key, angles as stored);
* the runs to draw from their time series: always a fixed subset, seeded and spread over
  the design (:meth:`ReportContext.sample`, :func:`sample_order`), so that the same report
  draws the same runs and a figure never holds more than :data:`MAX_DRAWN_RUNS` per
  controller;
* the time series of those runs (:meth:`ReportContext.timeseries`), the stability table;
* what the study is (:attr:`ReportContext.definition`: roles, units, the plan, per-run
  targets; :attr:`ReportContext.question`: what it asks, its headline metrics; the
  :attr:`ReportContext.constants` of the ok runs).

The context reads the runs table column by column (:class:`~drillctl.report.runs_columns.
StudyRuns`): a column is read from the parts the first time a section asks for it and kept,
so a report holds only the columns its sections ask for (8 MB per numeric column at a
million runs), never the whole table.  The statistics are computed exactly over those
columns (:mod:`drillctl.analysis`), and the runs drawn from their time series are a fixed,
seeded subset (:meth:`ReportContext.sample`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from .. import analysis as A
from ..question import StudyQuestion, question_from_raw
from ..run_status import OK
from ..store.db import RunDatabase
from ..store.status import Completeness, require_planned_only
from .definition import StudyDefinition, read_definition
from .runs_columns import StudyRuns

__all__ = ["MAX_DRAWN_RUNS", "SAMPLE_SEED", "ReportContext", "open_context", "sample_order"]

#: At most this many runs per controller are drawn from their time series.
MAX_DRAWN_RUNS = 400
#: Columns read when the study is opened, in one pass over its parts (with the metric
#: columns and the design keys): those the sections ask for.
PREFETCH = ("controller", "status", "model", "message", "point_index", "grid_index",
            "sample_index", "saturate", "inc_converged", "azi_converged", "rop_ft_per_hr",
            "delay_min")
#: Seed of the subset of runs drawn (:func:`sample_order`).
SAMPLE_SEED = 0


def sample_order(point_index, seed: int = SAMPLE_SEED) -> np.ndarray:
    """A fixed pseudo-random priority of each run from its design point index: the
    SplitMix64 finaliser (Steele, Lea & Flood, "Fast splittable pseudorandom number
    generators", OOPSLA 2014) of ``point_index + seed * golden gamma``, as uint64.

    The runs drawn are those of smallest priority: a fixed subset of the design, spread
    over it (not its first points), the same whatever order the runs were stored in and
    whether or not the study is complete (a run added later joins the subset only by
    displacing one of larger priority).
    """
    z = np.asarray(point_index, dtype=np.int64).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = z + np.uint64(seed + 1) * np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


@dataclass(frozen=True)
class ReportContext:
    """One study, as every report section sees it.

    Attributes
    ----------
    db : RunDatabase
    study_id : str
    record : dict
        The study record (:meth:`RunDatabase.read_study`).
    definition : StudyDefinition
        The stored design: roles, units, definitions, the plan, per-run targets.
    question : StudyQuestion
        What the study asks (:mod:`drillctl.question`).
    units : dict
        Column -> unit of the runs table (design keys: the study's unit).
    done : Completeness
        Planned and stored runs.
    raw : dict
        The study's TOML with its overrides (empty when the record has none).
    criteria : dict or None
        The study's acceptance criteria as written (``[criteria]``: key -> bound), None
        without them.
    """

    db: RunDatabase
    study_id: str
    record: dict
    definition: StudyDefinition
    question: StudyQuestion
    units: dict
    done: Completeness
    raw: dict = field(default_factory=dict)
    criteria: Any = None
    _runs: StudyRuns = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ the runs table

    @property
    def n_runs(self) -> int:
        return self._runs.n

    @cached_property
    def controllers(self) -> list[str]:
        """Controller kinds present, in the canonical order (pi, qbpi, others)."""
        return A.controller_order(self._runs.frame(["controller"]))

    @property
    def columns(self) -> list[str]:
        """Every column of the runs table (design keys under their dotted key too)."""
        return self._runs.columns

    def has(self, column: str) -> bool:
        return self._runs.has(column)

    @cached_property
    def _ok_rows(self) -> np.ndarray:
        return np.flatnonzero((self._runs.column("status") == OK).to_numpy(bool))

    def runs(self, columns: Sequence[str] | None = None, *, ok: bool = False) -> pd.DataFrame:
        """The runs table's ``columns`` (those present; all when None), every run or the ok
        runs only; ``attrs["units"]`` holds their units.  A new frame: the caller may
        change it."""
        return self._runs.frame(columns, rows=self._ok_rows if ok else None)

    def run_ids(self, rows) -> list[str]:
        """The run ids of some rows (labels of :meth:`runs`)."""
        return self._runs.frame(["run_id"], rows=np.asarray(rows, dtype=np.int64))[
            "run_id"].tolist()

    def sample(self, per_controller: int = MAX_DRAWN_RUNS, *, ok: bool = True,
               rows: pd.Index | None = None, columns: Sequence[str] | None = None
               ) -> pd.DataFrame:
        """A fixed subset of runs to draw: per controller, all its runs when it has at most
        ``per_controller``, else the ``per_controller`` of smallest :func:`sample_order`
        (seed :data:`SAMPLE_SEED`); ok runs only unless ``ok`` is False; ``rows``
        restricts it to those row labels first.  In design order (``point_index``)."""
        order = "point_index" if self.has("point_index") else None
        df = self._runs.frame(["controller", "status", *([order] if order else [])])
        if rows is not None:
            df = df.loc[rows]
        if ok:
            df = df[df["status"].astype(str) == OK]
        keys = df[order].to_numpy() if order else np.arange(len(df))
        prio = sample_order(keys)
        ctl = df["controller"].to_numpy()
        picked = []
        for k in self.controllers:
            at = np.flatnonzero(ctl == k)
            if at.size > per_controller:  # distinct indices: distinct priorities
                at = at[np.argpartition(prio[at], per_controller - 1)[:per_controller]]
            picked.append(at[np.argsort(keys[at], kind="stable")])
        labels = df.index.to_numpy()[np.concatenate(picked)] if picked else np.array([], int)
        keep = ["run_id", "controller", "status",
                *(self.columns if columns is None else columns)]
        return self._runs.frame(keep, rows=labels)

    def timeseries(self, run_ids: Sequence[str], columns: Sequence[str] | None = None
                   ) -> pd.DataFrame:
        """The stored time series of ``run_ids`` in (run, time) order (empty when the study
        stored none of them); ``columns`` (with ``run_id`` and ``t_min``) when given."""
        if not len(run_ids) or not self._runs.has_timeseries():
            return pd.DataFrame()
        ts = self.db.read_timeseries(self.study_id, run_ids=list(run_ids))
        if ts.empty:
            return ts
        if columns is not None:
            ts = ts[[c for c in dict.fromkeys(["run_id", "t_min", *columns]) if c in ts]]
        return ts.sort_values(["run_id", "t_min"]).reset_index(drop=True)

    def write_csv(self, path) -> None:
        """Write the whole runs table to ``path`` as CSV, one part at a time
        (:meth:`~drillctl.report.runs_columns.StudyRuns.write_csv`)."""
        self._runs.write_csv(path)

    def stability(self) -> tuple[pd.DataFrame, dict[str, str]]:
        """The study's stored stability table and its units (DrillctlError if unreadable)."""
        return (self.db.read_stability(self.study_id),
                self.db.column_units(self.study_id, "stability"))

    # ------------------------------------------------------------------ facts

    @cached_property
    def metric_columns(self) -> list[str]:
        """The metric and margin columns the report summarises: on a plan study without
        the step-response metrics (they refer to the scenario's fixed target)."""
        cand = self._runs.frame(A.metric_candidates(self._runs.columns))
        cols = A.metric_columns(cand)
        if self.question.plan:
            step = set(A.step_metric_columns(cand))
            cols = [c for c in cols if c not in step]
        self._runs.forget([c for c in cand.columns if c not in cols])  # (null plan metrics)
        return cols

    @cached_property
    def constants(self) -> dict[str, dict]:
        """Metric columns constant within every controller over the ok runs (relative
        spread below :data:`drillctl.analysis.CONSTANT_RTOL`, or never finite): column ->
        {controller: value (NaN: no finite value)}."""
        ok = self.runs(["controller", *self.metric_columns], ok=True)
        if not len(ok):
            return {}
        out = A.constant_columns(ok, self.metric_columns, by="controller")
        del ok
        self._runs.forget(list(out))  # a constant is shown by its value only
        return out

    @cached_property
    def varying_metrics(self) -> list[str]:
        """The metric columns that are not :attr:`constants`."""
        return [c for c in self.metric_columns if c not in self.constants]

    @cached_property
    def headline(self) -> list[str]:
        """The study's headline metrics (:attr:`StudyQuestion.headline`) that vary."""
        return [c for c in self.question.headline if c in self.varying_metrics]

    def numeric_keys(self, role: str) -> list[str]:
        """Design keys of ``role`` ("swept", "sampled") with numbers that vary."""
        out = []
        for k in self.definition.keys(role):
            if self.has(k) and k != "controller.kind":
                v = pd.to_numeric(self._runs.column(k), errors="coerce")
                if v.notna().all() and v.nunique() > 1:
                    out.append(k)
        return out

    def category_keys(self, role: str = "swept") -> list[str]:
        """Design keys of ``role`` that take words (``controller.domain``), controller
        kind left out, with more than one value."""
        out = []
        for k in self.definition.keys(role):
            if self.has(k) and k != "controller.kind":
                col = self._runs.column(k)
                v = pd.to_numeric(col, errors="coerce")
                if v.isna().any() and col.nunique() > 1:
                    out.append(k)
        return out

    def unit_of(self, key: str) -> str:
        """The study's unit of a design key (``""`` for none)."""
        return next((p.unit for p in self.definition.parameters if p.key == key), "")


def open_context(db: RunDatabase, study_id: str) -> ReportContext:
    """Read one study for its report.

    Raises
    ------
    StoreError
        Unknown study, a study without a record, or one holding runs beyond its plan.
    """
    record = db.read_study(study_id)
    require_planned_only(db, study_id)  # never two kernels' runs mixed in one report
    runs = StudyRuns(db, study_id)
    defn = read_definition(record, lambda cols: runs.frame(cols))
    runs.set_design(defn.parameters)  # design values in the study's units
    runs.prefetch([*PREFETCH, *A.metric_candidates(runs.columns),
                   *(p.key for p in defn.parameters)])
    raw = _raw(record)
    model = runs.frame(["model"], rows=[0])["model"].iloc[0] if runs.n else "lfm"
    question = question_from_raw(raw, _design(record, raw)) if raw else StudyQuestion(
        plan=defn.plan is not None, model=str(model))
    return ReportContext(db, study_id, record, defn, question, runs.units,
                         _completeness(runs, study_id, record), raw=raw,
                         criteria=raw.get("criteria") or None, _runs=runs)


def _completeness(runs: StudyRuns, study_id: str, record: dict) -> Completeness:
    """:func:`drillctl.store.status.completeness` from the columns read (not again)."""
    def counts(column: str) -> dict[str, int]:
        vc = runs.column(column).dropna().value_counts()
        return {str(k): int(v) for k, v in vc.items()}

    planned = record.get("planned_runs")
    return Completeness(
        study_id=study_id, planned=None if planned is None else int(planned), stored=runs.n,
        by_status=counts("status"),
        planned_by_controller={str(k): int(v) for k, v in dict(
            record.get("planned_by_controller") or {}).items()},
        stored_by_controller=counts("controller"),
        finished=bool(record.get("finished")) and not record.get("stopped_early", False))


def _raw(record: dict) -> dict:
    import tomllib

    from ..errors import DrillctlError
    from ..study.stored import stored_raw

    try:
        return stored_raw(record)
    except (DrillctlError, KeyError, TypeError, ValueError, tomllib.TOMLDecodeError):
        return {}


def _design(record: dict, raw: dict):
    import tomllib

    from ..errors import DrillctlError
    from ..study.stored import stored_design

    try:
        return stored_design(record, raw)
    except (DrillctlError, KeyError, TypeError, ValueError, tomllib.TOMLDecodeError):
        return None  # the definition says why it was inferred
