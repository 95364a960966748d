"""Metrics per controller: medians side by side and percentiles, over the ok runs."""

from __future__ import annotations

import pandas as pd

from ... import analysis as A
from .. import text
from ..context import ReportContext
from ..html import Section, Table
from ..labels import controller_words, shown_metric

__all__ = ["metrics_section", "percentile_table"]


def percentile_table(ctx: ReportContext, metrics: list[str]) -> pd.DataFrame:
    """Percentiles of ``metrics`` per controller over the ok runs, in the shown units:
    ``metric, unit, controller, n [runs], p5, ..., p95`` (words, not column names)."""
    ok = ctx.runs(["controller", *metrics], ok=True)
    pct = A.grouped_percentiles(ok, metrics, "controller", ctx.controllers)
    qcols = [c for c in pct.columns if c.startswith("p")]
    factor = pct["column"].map(lambda m: shown_metric(m, ctx.units)[2]).to_numpy(float)
    pct[qcols] = pct[qcols].to_numpy(float) * factor[:, None]
    out = pd.DataFrame({
        "metric": [shown_metric(m, ctx.units)[0] for m in pct["column"]],
        "unit": [shown_metric(m, ctx.units)[1] or "-" for m in pct["column"]],
        "controller": [controller_words(k) for k in pct["group"]],
        "n [runs]": pct["n"].to_numpy(),
    })
    for c in qcols:
        out[c] = pct[c].to_numpy(float)
    return out


def metrics_section(ctx: ReportContext) -> Section | None:
    """Medians side by side per controller, and the percentiles of every metric that
    varies (the constant ones are in the Constants section)."""
    mets = ctx.varying_metrics
    if not mets or not ctx.n_runs:
        return None
    pct = percentile_table(ctx, mets)
    words = [shown_metric(m, ctx.units)[0] for m in mets]
    side = pd.DataFrame({"metric": words,
                         "unit": [shown_metric(m, ctx.units)[1] or "-" for m in mets]})
    for k in ctx.controllers:
        lab = controller_words(k)
        sel = pct[pct["controller"] == lab].set_index("metric").reindex(words)
        side[f"median {lab}"] = sel["p50"].to_numpy(float)
        side[f"n {lab} [runs]"] = sel["n [runs]"].fillna(0).astype(int).to_numpy()
    if {"pi", "qbpi"} <= set(ctx.controllers):
        side["QBPI − PI"] = side["median QBPI"] - side["median PI"]
    return Section(
        "Metrics per controller", paragraphs=(text.PERCENTILES,),
        tables=(Table(side, caption="PI vs QBPI side by side (medians, in the row's unit)",
                      table_id="side-by-side"),
                Table(pct, caption="Metric percentiles per controller",
                      table_id="metric-percentiles")))
