"""Responses: attitude, error and control of the runs (:mod:`drillctl.report.responses`),
over time, or over measured depth for a plan study; a large grid without samples is cut
into slices along its swept key with the fewest values."""

from __future__ import annotations

import pandas as pd

from ..context import ReportContext
from ..html import Plot, Section
from ..labels import key_words, value_text
from ..responses import SMALL_GRID_RUNS, read_responses, response_figure

__all__ = ["MAX_RESPONSE_FIGURES", "responses_section"]

#: At most this many response figures (slices of a large grid).
MAX_RESPONSE_FIGURES = 8


def _grid_slices(ctx: ReportContext) -> list[tuple[str, pd.Index]]:
    """A large grid without Monte Carlo samples, cut along its swept key with the fewest
    values until every slice has fewer than SMALL_GRID_RUNS runs per controller (at most
    MAX_RESPONSE_FIGURES slices): (title, row labels) per slice."""
    keys = ctx.numeric_keys("swept")
    runs = ctx.runs(["controller", *keys])
    keys.sort(key=lambda k: runs[k].nunique())
    slices = [("", runs.index)]
    for k in keys:
        if all(runs.loc[ix].groupby("controller").size().max() < SMALL_GRID_RUNS
               for _, ix in slices):
            break
        slices = [(f"{t}{', ' if t else ''}{key_words(k)} {value_text(v, ctx.unit_of(k))}",
                   ix[runs.loc[ix, k].to_numpy() == v])
                  for t, ix in slices for v in sorted(runs.loc[ix, k].unique())]
    return slices[:MAX_RESPONSE_FIGURES]


def responses_section(ctx: ReportContext) -> Section | None:
    """One figure of responses (or one per slice of a large grid)."""
    if not ctx.n_runs:
        return None
    slices: list[tuple[str, pd.Index | None]] = [("", None)]
    per_ctl = ctx.runs(["controller"]).groupby("controller").size().max()
    if ctx.definition.n_samples <= 1 and per_ctl >= SMALL_GRID_RUNS:
        slices = _grid_slices(ctx)
    figs, text = [], ""
    heading = "Responses over measured depth" if ctx.question.plan else "Time responses"
    for name, ix in slices:
        resp = read_responses(ctx, subset=ix)
        if isinstance(resp, str):
            return Section(heading, paragraphs=(resp,))
        text = resp.text
        what = "one curve per run" if resp.per_run else "median and 5–95 % band per controller"
        fig = response_figure(resp, title=heading + (f" at {name}" if name else ""))
        ref = "plan reference" if resp.plan else "target"
        figs.append(Plot(fig, caption=f"Attitude with {ref}, error and control ({what})"
                                      + (f", {name}." if name else ".")))
    paras = [text]
    if len(slices) > 1:
        paras.insert(0, f"A grid of {ctx.n_runs} runs without Monte Carlo samples: one figure "
                        "per value of its swept key with the fewest values, one curve per "
                        f"run in each (at most {MAX_RESPONSE_FIGURES} figures).")
    return Section(heading, paragraphs=paras, figures=figs)
