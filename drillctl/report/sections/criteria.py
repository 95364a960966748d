"""Acceptance: the share of runs meeting the study's ``[criteria]`` per controller, and which
criteria the others fail.

Read from the runs' stored ``accepted`` and ``failed_criteria`` (:mod:`drillctl.acceptance`);
a study without ``[criteria]`` (:attr:`ReportContext.criteria` None) has no such section (its
runs are accepted when ok: the status table says it).  Shares carry a 95 % Wilson score
interval (:func:`drillctl.analysis.proportions.wilson_interval`).
"""

from __future__ import annotations

import pandas as pd

from ...analysis.proportions import wilson_interval
from ...analysis.runs import controller_order
from ..context import ReportContext
from ..html import Section, Table
from ..labels import CONTROLLER_LABELS

__all__ = ["criteria_section"]


def criteria_section(ctx: ReportContext) -> Section | None:
    """Accepted share per controller and failures per criterion (None without criteria)."""
    if not ctx.criteria or not ctx.has("accepted"):
        return None
    runs = ctx.runs(["controller", "accepted", "failed_criteria"])
    rows, fails = [], []
    for kind in controller_order(runs):
        sub = runs[runs["controller"] == kind]
        n, k = len(sub), int(sub["accepted"].fillna(False).astype(bool).sum())
        lo, hi = wilson_interval(k, n)
        label = CONTROLLER_LABELS.get(kind, kind)
        rows.append({"controller": label, "runs": n, "accepted [runs]": k,
                     "accepted share [-]": k / n if n else float("nan"),
                     "95 % low [-]": lo, "95 % high [-]": hi})
        names = sub["failed_criteria"].dropna().astype(str).str.split(",").explode()
        counts = names[names != ""].value_counts()
        for name, count in counts.items():
            fails.append({"controller": label, "criterion": name, "failed [runs]": int(count),
                          "share of runs [-]": count / n})
    tables = [Table(pd.DataFrame(rows), caption="Runs meeting every criterion, per "
                                                "controller (95 % Wilson score interval)",
                    table_id="acceptance")]
    if fails:
        tables.append(Table(pd.DataFrame(fails), caption="Criteria failed (a run may fail "
                                                         "several; status: diverged or "
                                                         "failed)", table_id="criteria-failed"))
    written = ", ".join(f"{k} = {v}" for k, v in ctx.criteria.items())
    paras = ["A run is accepted when its status is ok and it meets every criterion of the "
             "study's [criteria]: a metric at most its bound, a margin (the smaller of the "
             "two attitude loops') at least its bound; a metric that is not a number (never "
             "settled) fails.", f"Criteria: {written}."]
    return Section("Acceptance", paragraphs=paras, tables=tables, anchor="acceptance")
