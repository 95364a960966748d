"""The sections that say what a study is: summary, design, status, constants, provenance.

Each is a section builder of :mod:`drillctl.report.registry`: ``build(ctx) -> Section |
None``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from ... import analysis as A
from ...run_status import DIVERGED, FAILED
from .. import text
from ..context import ReportContext
from ..html import Section, Table
from ..labels import controller_words, display_unit, key_words, shown_metric

__all__ = ["constants_section", "incomplete_section", "parameter_section",
           "provenance_section", "status_section", "summary_section"]


def incomplete_section(ctx: ReportContext) -> Section | None:
    """Said on top when the study holds fewer runs than it planned."""
    if ctx.done.complete:
        return None
    return Section("Incomplete study", paragraphs=(
        f"This report covers only part of the study: {ctx.done.summary()}. Run the study's "
        "`drillctl sweep` again to complete it.",))


#: Headline metrics whose missing value means "never" (a run that never settles).
NEVER = ("inc_settling_time_min", "azi_settling_time_min")
_NEVER_VALUE = 1e300


def _percentiles_never(values, never: bool) -> tuple[float, float, float, int]:
    """(p5, median, p95, finite count) over the ok runs; with ``never`` a missing value is
    +inf (the run never got there), and a percentile that is not finite is NaN."""
    v = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(float)
    n = int(np.isfinite(v).sum())
    # "never" as a finite stand-in far above any time (numpy's interpolation would make
    # 0 x inf = NaN of an order statistic that is finite); anything that reaches up
    # towards it is a percentile among the runs that never settled
    v = np.where(np.isnan(v), _NEVER_VALUE, v) if never else v[np.isfinite(v)]
    if not v.size:
        return math.nan, math.nan, math.nan, n
    q = np.percentile(v, (5.0, 50.0, 95.0))
    q = np.where(q < _NEVER_VALUE * 1e-6, q, np.nan)
    return float(q[0]), float(q[1]), float(q[2]), n


def headline_table(ctx: ReportContext) -> pd.DataFrame:
    """Median and 5-95 % of each headline metric per controller, over the ok runs (a run
    that never settled counts as infinitely late: a percentile beyond the runs that
    settled is missing)."""
    ok = ctx.runs(["controller", *ctx.headline], ok=True)
    out = pd.DataFrame({"metric": [shown_metric(m, ctx.units)[0] for m in ctx.headline],
                        "unit": [shown_metric(m, ctx.units)[1] or "-" for m in ctx.headline]})
    for k in ctx.controllers:
        sub = ok[ok["controller"] == k]
        rows = [_percentiles_never(sub[m], m in NEVER) for m in ctx.headline]
        f = np.array([shown_metric(m, ctx.units)[2] for m in ctx.headline])
        lab = controller_words(k)
        out[f"{lab} median"] = np.array([r[1] for r in rows]) * f
        out[f"{lab} 5 %"] = np.array([r[0] for r in rows]) * f
        out[f"{lab} 95 %"] = np.array([r[2] for r in rows]) * f
        out[f"{lab} finite [runs]"] = [r[3] for r in rows]
        out[f"{lab} ok [runs]"] = len(sub)
    return out


def demand_sentence(ctx: ReportContext) -> str | None:
    """The curvature demand of the runs without saturation (None: every run clipped)."""
    runs = ctx.runs([c for c in A.DEMAND_COLUMNS if c != "run_id"])
    d = A.curvature_demand(runs.assign(run_id=runs.index))  # a row label stands for its id
    if d is None:
        return None
    if d.run_id:
        d = dataclasses.replace(d, run_id=ctx.run_ids([int(d.run_id)])[0])
    return text.demand_text(d.n_unclipped, d.n_over, d.n_over_diverged, d.max_duty,
                            d.run_id, d.status)


def summary_section(ctx: ReportContext) -> Section:
    """What the study asks, what it stored, its headline answer, and the defaults it ran."""
    defn = ctx.definition
    model = ", ".join(sorted(map(str, pd.unique(ctx.runs(["model"])["model"].dropna()))))
    paras = [text.runs_text(ctx.study_id, model or "?", ctx.n_runs, ctx.done.planned,
                            dict(ctx.done.by_status)),
             text.design_text(defn.n_grid, defn.n_samples, defn.method,
                              [key_words(k) for k in defn.keys("swept")],
                              [key_words(k) for k in defn.keys("sampled")]),
             text.PLAN_QUESTION if ctx.question.plan else text.STEP_QUESTION]
    tables = []
    if ctx.headline:
        pooled = [key_words(k) for k in defn.keys("swept") + defn.keys("sampled")
                  if k != "controller.kind"]
        over = f", pooled over {', '.join(pooled)}" if pooled else ""
        never = any(m in NEVER for m in ctx.headline)
        tables.append(Table(headline_table(ctx), caption="Headline metrics per controller "
                            f"(ok runs{over}: median and 5-95 %, in the row's unit"
                            + ("; a run that never settled counts as infinitely late, – : a "
                               "percentile beyond the runs that settled" if never else "")
                            + ")", table_id="headline"))
    else:
        paras.append("Every headline metric is constant over the study or has no finite "
                     "value (see Constants).")
    if int(ctx.done.by_status.get(DIVERGED, 0)):
        paras.append(text.DIVERGED_LEFT_OUT
                     + (text.DIVERGED_PLAN if ctx.question.plan else ""))
    paras += ctx.question.defaults_said()
    demand = demand_sentence(ctx)
    if demand:
        paras.append(demand)
    return Section("Summary", paragraphs=paras, tables=tables)


def parameter_section(ctx: ReportContext) -> Section:
    """The design's parameters: role, unit, range, definition in the study file."""
    defn = ctx.definition
    rows = []
    for p in defn.parameters:
        col = ctx.runs([p.key])[p.key] if ctx.has(p.key) else pd.Series(dtype=object)
        num = pd.to_numeric(col, errors="coerce")
        is_num = num.notna().all() and len(col) > 0
        unit, f = display_unit(p.unit)
        rows.append({
            "parameter": key_words(p.key), "key": p.key, "role": p.role,
            "unit": unit or "-",
            "distinct values": int(col.nunique()),
            "min": float(num.min()) * f if is_num else math.nan,
            "max": float(num.max()) * f if is_num else math.nan,
            "definition": p.definition or (", ".join(map(str, pd.unique(col)[:8]))
                                           if not is_num else ""),
        })
    paras = [f"{defn.n_grid} grid point(s) x {defn.n_samples} Monte Carlo sample(s)"
             + (f" (method {defn.method})." if defn.method else ".")
             + " Min and max in the unit of the row (angles in degrees); the definition as "
               "written in the study file."]
    if defn.note:
        paras.append("Note: " + defn.note)
    if not rows:
        paras.append("The study varies no parameter (a single scenario).")
        return Section("Parameter space", paragraphs=paras)
    df = pd.DataFrame(rows, columns=["parameter", "key", "role", "unit", "distinct values",
                                     "min", "max", "definition"])
    return Section("Parameter space", paragraphs=paras,
                   tables=(Table(df, caption="Design parameters", table_id="parameters"),))


def status_section(ctx: ReportContext) -> Section:
    """Runs per controller and status; the messages of failed runs."""
    runs = ctx.runs(["controller", "status", "message"])
    counts = A.status_counts(runs)
    counts.index = [controller_words(k) for k in counts.index]
    counts.index.name = "controller"
    counts.columns = [f"{c} [runs]" for c in counts.columns]
    tables = [Table(counts, caption="Runs by controller and status", table_id="status")]
    bad = runs[runs["status"].astype(str) == FAILED]
    if len(bad):
        bad = bad.assign(run_id=ctx.run_ids(bad.index))
        msgs = bad.groupby("message")["run_id"].agg(["size", "first"]).reset_index()
        msgs.columns = ["message", "runs", "first run id"]  # the whole id, to copy
        tables.append(Table(msgs.sort_values("runs", ascending=False),
                            caption="Messages of failed runs", table_id="failures"))
    return Section("Runs by status", paragraphs=(text.STATUS,), tables=tables)


def constants_section(ctx: ReportContext) -> Section | None:
    """The metric columns constant within every controller, named once with their value."""
    if not ctx.constants:
        return None
    rows = []
    for col, values in ctx.constants.items():
        words, unit, f = shown_metric(col, ctx.units)
        row = {"quantity": words, "column": col, "unit": unit or "-"}
        for k in ctx.controllers:
            row[controller_words(k)] = values.get(k, math.nan) * f
        rows.append(row)
    df = pd.DataFrame(rows)
    return Section("Constants", paragraphs=(text.CONSTANTS,),
                   tables=(Table(df, caption="Constant over the ok runs of each controller "
                                 "(in the row's unit)", table_id="constants"),))


def _record_value(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{a} = {b}" for a, b in v.items()) or "(none)"
    if isinstance(v, list):
        return ", ".join(map(str, v))
    return "" if v is None else str(v)


def provenance_section(ctx: ReportContext) -> Section:
    """The study record (how, where and with what it was run) and its spec text."""
    rows = [{"field": k.replace("_", " "), "value": _record_value(v)}
            for k, v in ctx.record.items()
            if k not in ("spec_text", "study_id", "spec_effective")]
    return Section(
        "Provenance",
        paragraphs=("The study record as stored with the runs, and the study file as it was "
                    "swept (its --set overrides are listed in the record).",),
        tables=(Table(pd.DataFrame(rows, columns=["field", "value"]),
                      caption="Study record", table_id="provenance"),),
        preformatted=(ctx.record.get("spec_text") or "(no spec text stored)",),
    )
