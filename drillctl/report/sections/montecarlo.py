"""Monte Carlo: distributions of the metrics, rank correlations with the sampled parameters,
Sobol' indices of a ``method = "saltelli"`` design.

Constant columns (:attr:`ReportContext.constants`) get neither a distribution nor a
correlation; identities (a metric that is another column times a sampled parameter,
:func:`drillctl.analysis.find_identity`) are left out of the correlation table with the
identity said, since their rank correlation with that parameter is 1 by construction.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import analysis as A
from ...analysis.runs import MARGIN_COLUMNS
from .. import text
from ..context import ReportContext
from ..figures import ecdf_figure, histogram_figure
from ..html import Plot, Section, Table
from ..labels import controller_words, key_words, metric_header, metric_words, shown_metric
from ..study_figures import sobol_bars_figure

__all__ = ["DIST_METRICS", "IDENTITY_SAMPLE", "PLAN_DIST_METRICS", "identities",
           "montecarlo_section"]

#: Distributions drawn for a study with a target (those that vary).
DIST_METRICS = (
    "inc_settling_time_min", "azi_settling_time_min", "inc_overshoot_pct", "azi_overshoot_pct",
    "inc_iae_rad_min", "azi_iae_rad_min",
)
#: Distributions drawn for a plan-following study.
PLAN_DIST_METRICS = ("max_plan_distance_ft", "final_plan_distance_ft",
                     "max_dls_deg_per_100ft", "unwanted_curvature_deg")
#: Identities are sought on this many ok runs of each controller (the context's fixed seeded
#: sample; an identity is exact algebra: a fixed subset finds it as well as every run).
IDENTITY_SAMPLE = 2000


def identities(ctx: ReportContext, metrics: list[str], parameters: list[str]
               ) -> dict[str, A.Identity]:
    """The metrics that are another column (or a constant) times a power of a parameter."""
    others = ctx.metric_columns
    sub = ctx.sample(IDENTITY_SAMPLE, columns=[*others, *parameters])
    out = {}
    for m in metrics:
        # only a column listed before it (the margin in minutes before the one in feet):
        # of a pair of columns proportional to each other, the first is kept
        before = others[:others.index(m)] if m in others else others
        ident = A.find_identity(sub, m, [o for o in before if o not in out], parameters,
                                by="controller")
        if ident is not None:
            out[m] = ident
    return out


def _identity_words(ident: A.Identity) -> str:
    if ident.power == 0:
        return f"{metric_words(ident.column)} = a constant x {metric_words(ident.other)}"
    power = "" if ident.power == 1 else "^-1"
    of = f"{metric_words(ident.other)} x " if ident.other else "a constant x "
    return f"{metric_words(ident.column)} = {of}{key_words(ident.parameter)}{power}"


def _distributions(ctx: ReportContext, ok: pd.DataFrame) -> list[Plot]:
    wanted = PLAN_DIST_METRICS if ctx.question.plan else DIST_METRICS
    mets = [c for c in wanted if c in ctx.varying_metrics]
    if not mets:
        return []
    shown = ok[["controller", *mets]].copy()
    labels = []
    for c in mets:
        shown[c] = pd.to_numeric(shown[c], errors="coerce") * shown_metric(c, ctx.units)[2]
        labels.append((c, metric_header(c, ctx.units)))
    return [Plot(histogram_figure(shown, labels, title="Metric distributions"),
                 caption="Histograms of the metrics (finite values), controllers overlaid."),
            Plot(ecdf_figure(shown, labels, title="Empirical CDFs"),
                 caption="ECDFs; a curve ending below 1 is the share of runs with a finite "
                         "value.")]


def _spearman(ctx: ReportContext, ok: pd.DataFrame, sampled: list[str]
              ) -> tuple[list[Table], list[str]]:
    mets = list(ctx.varying_metrics)
    ident = identities(ctx, mets, sampled)
    mets = [m for m in mets if m not in ident]
    sens = A.spearman_table(ok, mets, sampled, "controller", ctx.controllers)
    wide = sens.pivot_table(index="metric", columns=["group", "parameter"], values="rho",
                            sort=False, dropna=False)
    cols = [(k, p) for k in ctx.controllers for p in sampled if (k, p) in wide.columns]
    wide = wide.reindex(index=[m for m in mets if m in wide.index],
                        columns=pd.MultiIndex.from_tuples(cols))
    wide.columns = [f"{controller_words(k)}: ρ({key_words(p)}) [-]" for k, p in cols]
    wide.index = [metric_words(m) for m in wide.index]
    wide.index.name = "metric"
    tables = [Table(wide, caption="Spearman rank correlation of each metric with each "
                                  "sampled parameter (– : fewer than 3 finite pairs)",
                    table_id="spearman", formats={c: "{:.2f}" for c in wide.columns})]
    strong = sens[np.isfinite(sens["rho"])].copy()
    strong = strong.iloc[np.argsort(-strong["rho"].abs().to_numpy(), kind="stable")]
    strong = pd.DataFrame({
        "controller": [controller_words(k) for k in strong["group"]],
        "metric": [metric_words(m) for m in strong["metric"]],
        "parameter": [key_words(p) for p in strong["parameter"]],
        "n [runs]": strong["n"].to_numpy(),
        "ρ [-]": strong["rho"].to_numpy(),
        "p-value [-]": strong["p_value"].to_numpy(),
    })
    tables.append(Table(strong, caption="Finite rank correlations, strongest first, with n "
                                        "and p-values", table_id="spearman-long", max_rows=40,
                        formats={"ρ [-]": "{:.3f}"}))
    paras = [text.SPEARMAN]
    if ident:
        paras.append("Left out of the correlations as identities (exact within every "
                      "controller: a correlation with the parameter of 1 by construction, "
                      "or the other column's correlations again): " + "; ".join(_identity_words(i)
                                                    for i in ident.values()) + ".")
    return tables, paras


def montecarlo_section(ctx: ReportContext) -> Section | None:
    """Distributions and sensitivity of a study that samples parameters (None otherwise)."""
    sampled = ctx.numeric_keys("sampled")
    defn = ctx.definition
    if defn.n_samples <= 1 and not sampled:
        return None
    ok = ctx.runs(["controller", "status", *ctx.varying_metrics, *sampled], ok=True)
    figs = _distributions(ctx, ok)
    tables: list[Table] = []
    paras = [f"Distributions and correlations over the {len(ok)} ok run(s) of {ctx.n_runs}; "
             "diverged runs are counted under Runs by status. Constant metrics are under "
             "Constants."]
    if sampled and ctx.varying_metrics:
        t, p = _spearman(ctx, ok, sampled)
        tables += t
        paras += p
    available, reason = A.sobol_availability(defn.method, len(defn.keys("sampled")))
    if available:
        sobol_tables, sobol_paras, sobol_figs = _sobol(ctx)
        tables += sobol_tables
        paras += sobol_paras
        figs = sobol_figs + figs
    else:
        paras.append("Sobol indices: " + reason)
    if not (figs or tables):
        return None
    return Section("Monte Carlo", paragraphs=paras, tables=tables, figures=figs,
                   figures_first=True)


def _sobol(ctx: ReportContext) -> tuple[list[Table], list[str], list[Plot]]:
    """Sobol' indices of a ``method = "saltelli"`` study (:func:`drillctl.analysis.
    sobol_sensitivity`): bar charts with intervals, a wide table (one grid point per
    controller) and the long table with bootstrap intervals and the reasons for the
    missing ones."""
    keys = ctx.definition.keys("sampled")  # the design's column order
    n = ctx.definition.n_samples // (len(keys) + 2)
    # the loop margins are closed forms of the operating point: not a sampled response
    mets = [m for m in ctx.varying_metrics if m not in MARGIN_COLUMNS]
    runs = ctx.runs(["controller", "status", "grid_index", "sample_index", *mets])
    sob = A.sobol_sensitivity(runs, n, keys, metrics=mets)
    paras = [text.sobol_text(n, len(keys))]
    tables, figs = [], []
    per_ctl = sob.groupby("controller")["grid_index"].nunique()
    if len(sob) and (per_ctl <= 1).all():
        kinds = [k for k in ctx.controllers if k in set(sob["controller"])]
        index = list(dict.fromkeys(sob["metric"]))
        wide = pd.DataFrame(index=pd.Index([metric_words(m) for m in index], name="metric"))
        for k in kinds:
            for p in keys:
                for which, short in (("first_order", "S1"), ("total_order", "ST")):
                    sel = sob[(sob["controller"] == k) & (sob["parameter"] == p)]
                    wide[f"{controller_words(k)}: {short}({key_words(p)}) [-]"] = \
                        sel.set_index("metric")[which].reindex(index).to_numpy()
        tables.append(Table(wide, caption="Sobol' first-order (S1) and total (ST) indices of "
                                          "each metric per sampled parameter (– : not "
                                          "available, see the long table)",
                            table_id="sobol", formats={c: "{:.3f}" for c in wide.columns}))
        ok = sob[sob["note"] == ""]
        wanted = PLAN_DIST_METRICS if ctx.question.plan else DIST_METRICS
        shown = [m for m in wanted if m in set(ok["metric"])]
        if shown:
            fig = sobol_bars_figure(sob, [(m, metric_words(m)) for m in shown],
                                    [(p, key_words(p)) for p in keys],
                                    title="Sobol' indices with 95 % bootstrap intervals")
            figs.append(Plot(fig, caption="S1 (solid) and ST (hatched) per parameter and "
                                          "controller, with 95 % bootstrap intervals."))
    else:
        paras.append("The grid varies more than the controller: indices are given per grid "
                     "point (grid index) in the long table.")
    long = sob.copy()
    long["note"] = long["note"].replace("", "ok")
    long["controller"] = [controller_words(k) for k in long["controller"]]
    long["metric"] = [metric_words(m) for m in long["metric"]]
    long["parameter"] = [key_words(p) for p in long["parameter"]]
    long = long.rename(columns={"grid_index": "grid index", "n": "n [runs]",
                                "first_order": "S1 [-]", "first_low": "S1 low [-]",
                                "first_high": "S1 high [-]", "total_order": "ST [-]",
                                "total_low": "ST low [-]", "total_high": "ST high [-]"})
    tables.append(Table(long, caption="Sobol' indices per grid point with 95 % bootstrap "
                                      "intervals", table_id="sobol-long", max_rows=200,
                        formats={c: "{:.3f}" for c in long.columns if c.endswith("[-]")}))
    return tables, paras, figs
