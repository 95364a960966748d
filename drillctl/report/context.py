"""What every section of a study report is handed: one :class:`ReportContext`.

A section builder (:mod:`drillctl.report.registry`) takes the context and returns a
:class:`~drillctl.report.html.Section` or None (the study does not ask that question).  It
never opens the database itself: it asks the context for

* the columns it needs of the runs table (:meth:`ReportContext.runs`, design keys in the
  study's own unit under their dotted key, angles as stored);
* the runs to draw from their time series: always a fixed subset, the first runs of each
  controller in design order (:meth:`ReportContext.sample`), so that the same report draws
  the same runs and a figure never holds more than :data:`MAX_DRAWN_RUNS` per controller;
* the time series of those runs (:meth:`ReportContext.timeseries`), the stability table;
* what the study is (:attr:`ReportContext.definition`: roles, units, the plan, per-run
  targets; :attr:`ReportContext.question`: what it asks, its headline metrics; the
  :attr:`ReportContext.constants` of the ok runs).

Today the context reads the runs table once into a DataFrame and serves every request from
it.  Because sections only ever ask for named columns, per-group statistics and a fixed
sample, a later reader can serve the same requests from Parquet column by column (and
the statistics as aggregates), keeping a report of a million runs in bounded memory
without touching the sections.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import pandas as pd

from .. import analysis as A
from ..question import StudyQuestion, question_from_raw
from ..store.db import RunDatabase
from ..store.status import Completeness, completeness, require_planned_only
from .definition import StudyDefinition, read_definition, with_design_columns

__all__ = ["MAX_DRAWN_RUNS", "ReportContext", "open_context"]

#: At most this many runs per controller are drawn from their time series.
MAX_DRAWN_RUNS = 400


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
    criteria : object or None
        The study's acceptance criteria (``[criteria]``), None without them.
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
    _frame: pd.DataFrame = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ the runs table

    @property
    def n_runs(self) -> int:
        return len(self._frame)

    @cached_property
    def controllers(self) -> list[str]:
        """Controller kinds present, in the canonical order (pi, qbpi, others)."""
        return A.controller_order(self._frame[["controller"]])

    @property
    def columns(self) -> list[str]:
        """Every column of the runs table (design keys under their dotted key too)."""
        return list(self._frame.columns)

    def has(self, column: str) -> bool:
        return column in self._frame.columns

    def runs(self, columns: Sequence[str] | None = None, *, ok: bool = False) -> pd.DataFrame:
        """The runs table's ``columns`` (those present; all when None), every run or the ok
        runs only; ``attrs["units"]`` holds their units."""
        df = self._frame
        if ok:
            df = df[df["status"].astype(str) == "ok"]
        if columns is not None:
            df = df[[c for c in dict.fromkeys(columns) if c in df.columns]]
        out = df.copy()
        out.attrs["units"] = {c: u for c, u in self.units.items() if c in out.columns}
        return out

    def sample(self, per_controller: int = MAX_DRAWN_RUNS, *, ok: bool = True,
               rows: pd.Index | None = None, columns: Sequence[str] | None = None
               ) -> pd.DataFrame:
        """A fixed subset of runs to draw: the first ``per_controller`` of each controller
        in design order (``point_index``), ok runs only unless ``ok`` is False; ``rows``
        restricts it to those row labels first."""
        df = self._frame if rows is None else self._frame.loc[rows]
        if ok:
            df = df[df["status"].astype(str) == "ok"]
        order = "point_index" if "point_index" in df else "run_id"
        parts = [df[df["controller"] == k].sort_values(order).head(per_controller)
                 for k in self.controllers]
        parts = [p for p in parts if len(p)]
        out = pd.concat(parts) if parts else df.head(0)
        if columns is not None:
            keep = ["run_id", "controller", "status", *columns]
            out = out[[c for c in dict.fromkeys(keep) if c in out.columns]]
        return out

    def timeseries(self, run_ids: Sequence[str], columns: Sequence[str] | None = None
                   ) -> pd.DataFrame:
        """The stored time series of ``run_ids`` in (run, time) order (empty when the study
        stored none of them); ``columns`` (with ``run_id`` and ``t_min``) when given."""
        if not len(run_ids):
            return pd.DataFrame()
        ts = self.db.read_timeseries(self.study_id, run_ids=list(run_ids))
        if ts.empty:
            return ts
        if columns is not None:
            ts = ts[[c for c in dict.fromkeys(["run_id", "t_min", *columns]) if c in ts]]
        return ts.sort_values(["run_id", "t_min"]).reset_index(drop=True)

    def stability(self) -> tuple[pd.DataFrame, dict[str, str]]:
        """The study's stored stability table and its units (DrillctlError if unreadable)."""
        return (self.db.read_stability(self.study_id),
                self.db.column_units(self.study_id, "stability"))

    # ------------------------------------------------------------------ facts

    @cached_property
    def metric_columns(self) -> list[str]:
        """The metric and margin columns the report summarises: on a plan study without
        the step-response metrics (they refer to the scenario's fixed target)."""
        cols = A.metric_columns(self._frame)
        if self.question.plan:
            step = set(A.step_metric_columns(self._frame))
            cols = [c for c in cols if c not in step]
        return cols

    @cached_property
    def constants(self) -> dict[str, dict]:
        """Metric columns constant within every controller over the ok runs (relative
        spread below :data:`drillctl.analysis.CONSTANT_RTOL`, or never finite): column ->
        {controller: value (NaN: no finite value)}."""
        ok = self.runs(["controller", *self.metric_columns], ok=True)
        if not len(ok):
            return {}
        return A.constant_columns(ok, self.metric_columns, by="controller")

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
            if k in self._frame and k != "controller.kind":
                v = pd.to_numeric(self._frame[k], errors="coerce")
                if v.notna().all() and v.nunique() > 1:
                    out.append(k)
        return out

    def category_keys(self, role: str = "swept") -> list[str]:
        """Design keys of ``role`` that take words (``controller.domain``), controller
        kind left out, with more than one value."""
        out = []
        for k in self.definition.keys(role):
            if k in self._frame and k != "controller.kind":
                v = pd.to_numeric(self._frame[k], errors="coerce")
                if v.isna().any() and self._frame[k].nunique() > 1:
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
    runs = db.read_runs(study_id)
    defn = read_definition(record, runs)
    runs = with_design_columns(runs, defn)  # design values in the study's units
    raw = _raw(record)
    question = question_from_raw(raw, _design(record, raw)) if raw else StudyQuestion(
        plan=defn.plan is not None, model=str(runs["model"].iloc[0]) if len(runs) else "lfm")
    return ReportContext(db, study_id, record, defn, question,
                         dict(runs.attrs.get("units", {})), completeness(db, study_id, record),
                         raw=raw, _frame=runs)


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
