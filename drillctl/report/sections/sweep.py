"""The sweep: the study's headline metrics against the keys it sweeps.

One question per swept key: what does it do to the headline metrics (plan metrics on a
plan study, settling times and final errors on a study with a target)?

* Two or more numeric swept keys: a map of each headline metric over the two with the
  most values, one panel per controller; each further key (and each key that takes words,
  such as ``controller.domain``) gives its own row of panels when there are at most
  :data:`MAX_FACETS` of them, else it is pooled (said in the text).  With the sensor
  offset among the two, the delay-margin map first (:mod:`drillctl.report.study_figures`).
* One numeric swept key: the headline metrics as lines over it, a line per controller and
  value of the word keys.
* A table of the headline metrics per value of every swept key (pooled over the rest), and
  one per grid point when the grid is small.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ... import analysis as A
from ...run_status import DIVERGED, OK
from ..context import ReportContext
from ..html import Plot, Section, Table
from ..labels import (
    controller_words,
    display_unit,
    header,
    key_words,
    metric_header,
    shown_metric,
    value_text,
)
from ..study_figures import MARGIN_COLUMNS, OFFSET_KEY, delay_margin_map_figure
from ..sweep_figures import sweep_line_figure, sweep_map_figure

__all__ = ["MAX_FACETS", "METRIC_RESOLUTION", "sweep_section", "sweep_tables"]

#: At most this many rows of map panels (values of the keys not on the axes).
MAX_FACETS = 4
#: Resolution of a metric in its stored unit: log colour maps start there (smaller values
#: are round-off of float64 attitudes integrated over 1e4-1e5 steps, about 1e-11 rad).
METRIC_RESOLUTION = {"final_abs_error_rad": 1e-9}
#: A table per grid point when it has at most this many rows (points x controllers).
MAX_POINT_ROWS = 40
#: Metrics whose missing value means "never" (a run that never settles): a median counts
#: them as infinitely late, so a median over runs most of which never settle is missing.
NEVER_METRICS = ("settling_time_min", "rise_time_min")


#: A positive metric whose cell medians span more than this factor gets a log colour scale
#: (one outlying cell would otherwise leave every other cell the same colour).
LOG_SPAN = 20.0


def _log_metric(col: str) -> bool:
    return col.split("_", 1)[-1] in METRIC_RESOLUTION


def _wide(values) -> bool:
    v = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(float)
    v = v[np.isfinite(v)]
    return bool(v.size) and v.min() > 0 and v.max() / v.min() > LOG_SPAN


def _never(col: str) -> bool:
    return col.split("_", 1)[-1] in NEVER_METRICS


def median_of_ok(values, ok, never: bool) -> float:
    """Median over the ok runs; with ``never``, a missing value counts as +inf (the run
    never got there), and a median that is +inf is NaN (shown as –)."""
    v = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(float)[np.asarray(ok)]
    if never:
        v = np.where(np.isnan(v), np.inf, v)
    v = v[~np.isnan(v)]
    if not v.size:
        return np.nan
    m = float(np.median(v))
    return m if np.isfinite(m) else np.nan


def _shown(ctx: ReportContext, df: pd.DataFrame, cols) -> pd.DataFrame:
    """A copy with metric and design columns scaled to their shown units (degrees)."""
    out = df.copy()
    for c in cols:
        if c in out:
            unit = ctx.unit_of(c) if "." in c else A.metric_unit(c, ctx.units)
            out[c] = pd.to_numeric(out[c], errors="coerce") * display_unit(unit)[1]
    return out


def _facets(ctx: ReportContext, df: pd.DataFrame, keys: list[str]
            ) -> tuple[list[tuple[str, np.ndarray]] | None, list[str]]:
    """Rows of panels for the keys not on the axes: (facets or None, keys pooled)."""
    if not keys:
        return None, []
    combos = df[keys].astype(str).drop_duplicates()
    if len(combos) > MAX_FACETS:
        return None, keys
    facets = []
    vals = df[keys].astype(str).to_numpy()
    for combo in combos.to_numpy():
        mask = (vals == combo).all(axis=1)
        first = df.loc[mask, keys].iloc[0]
        label = ", ".join(f"{key_words(k)} {value_text(first[k], ctx.unit_of(k))}"
                          for k in keys)
        facets.append((label, mask))
    return facets, []


def _axis(ctx: ReportContext, key: str) -> str:
    return header(key_words(key), display_unit(ctx.unit_of(key))[0])


def _maps(ctx: ReportContext, df: pd.DataFrame, x: str, y: str, facets, pooled: list[str]
          ) -> tuple[list[Plot], list[str]]:
    figs, paras = [], []
    facet_keys = [k for k in ctx.numeric_keys("swept") + ctx.category_keys()
                  if k not in (x, y) and k not in pooled]
    if OFFSET_KEY in (x, y) and all(c in df for c in MARGIN_COLUMNS):
        other = y if x == OFFSET_KEY else x
        fig = delay_margin_map_figure(
            df, other, x_label=header(key_words(OFFSET_KEY), "ft"), y_label=_axis(ctx, other),
            y_factor=1.0, title=f"Delay margin over sensor offset x {key_words(other)}")
        figs.append(Plot(fig, caption="The exact delay margin τ* of the runs against the "
                                      "analytic critical sensor offset τ* V_rop (black)."))
        paras.append(
            "Delay-margin map: a loop with delay τ = d_t / V_rop (eq 72) is stable while "
            "τ < τ*, the smaller of its two loops' exact delay margins (stored with every "
            "run), so the critical sensor offset is τ* V_rop (black line). When τ* varies "
            "over the map its colour is τ* and the red staircase is where the simulated runs "
            "start to diverge (where they coincide, theory and simulation agree); when τ* is "
            "the same in every run of a controller (it does not depend on the swept keys) "
            "the panel says its value and the cells show what the runs did.")
    conv = not ctx.question.plan
    for col in ctx.headline:
        words, unit, f = shown_metric(col, ctx.units)
        floor = METRIC_RESOLUTION.get(col.split("_", 1)[-1])
        cells = df.groupby([x, y, "controller", *facet_keys])[col].median()
        log = _log_metric(col) or _wide(cells)
        fig = sweep_map_figure(
            df, x, y, col, x_label=_axis(ctx, x), y_label=_axis(ctx, y),
            metric_label=header(words, unit), log_color=log,
            log_floor=floor * f if floor else None, facets=facets, converged_boundary=conv,
            title=f"{words} over {key_words(x)} x {key_words(y)}")
        figs.append(Plot(fig, caption=f"{words} [{unit or '-'}] over {key_words(x)} and "
                                      f"{key_words(y)}, median of each cell's ok runs."))
    pool = [*pooled, *(["the Monte Carlo samples"] if ctx.definition.n_samples > 1 else [])]
    paras.append(
        f"Maps over {key_words(x)} x {key_words(y)}, one panel per controller"
        + (" and one row per value of " + ", ".join(map(key_words, facet_keys))
           if facets else "")
        + "; each cell is the median of its ok runs"
        + (f" (pooled over {', '.join(key_words(k) if '.' in k else k for k in pool)})"
           if pool else "")
        + ". Grey cells: no finite value (never settled, or every run diverged). "
        + ("Black line: converged / not converged boundary; " if conv else "")
        + "red dashed line: ok / diverged boundary (along cell edges: a cell is on a side "
          "when at least half its runs are); x: most runs of the cell diverged. A key swept "
          "at uneven steps is drawn as equal cells labelled with its values. Final errors "
          "use a logarithmic colour scale from the metric's resolution (1e-9 rad = 5.7e-8 "
          "deg): smaller values are round-off and drawn at the floor; exact zeros are "
          f"white. A metric whose cells span more than a factor {LOG_SPAN:g} is coloured on "
          "a logarithmic scale too.")
    return figs, paras


def _lines(ctx: ReportContext, df: pd.DataFrame, x: str, facets, pooled: list[str]
           ) -> tuple[list[Plot], list[str]]:
    mets = [(c, metric_header(c, ctx.units)) for c in ctx.headline]
    fig = sweep_line_figure(df, x, mets, x_label=_axis(ctx, x), facets=facets,
                            log_metrics=[c for c in ctx.headline if _log_metric(c)],
                            title=f"Headline metrics over {key_words(x)}")
    caption = (f"Median over the ok runs at each {key_words(x)} (5–95 % bars when several "
               "runs share a value)")
    pool = [*(key_words(k) for k in pooled),
            *(["the Monte Carlo samples"] if ctx.definition.n_samples > 1 else [])]
    text = (f"The study sweeps {key_words(x)}: each headline metric over it, one line per "
            "controller" + (" and value of " + ", ".join(
                key_words(k) for k in ctx.category_keys() if k not in pooled)
                if facets else "")
            + (f", pooled over {', '.join(pool)}" if pool else "")
            + ". An open red ring: most runs at that value diverged (their metrics are left "
              "out). Final errors on a logarithmic axis.")
    return [Plot(fig, caption=caption + ".")], [text]


def sweep_tables(ctx: ReportContext) -> list[Table]:
    """The headline metrics per value of each swept key (pooled over the others), and per
    grid point when the grid is small."""
    keys = ctx.numeric_keys("swept") + ctx.category_keys("swept")
    mets = ctx.headline
    runs = ctx.runs(["controller", "status", "grid_index", *keys, *mets])
    runs["_ok"] = runs["status"].astype(str) == OK
    tables = []
    groupings = [[k] for k in keys]
    n_rows = runs.groupby([*keys, "controller"]).ngroups if len(runs) and keys else 0
    if len(keys) > 1 and n_rows <= MAX_POINT_ROWS:
        groupings.append(keys)
    for by in groupings:
        rows = []
        for vals, sub in runs.groupby([*by, "controller"], sort=True, dropna=False):
            *vals, kind = vals if isinstance(vals, tuple) else (vals,)
            row = {key_words(k): value_text(v, ctx.unit_of(k))
                   for k, v in zip(by, vals, strict=True)}
            row.update({"controller": controller_words(kind), "runs": len(sub),
                        "diverged [runs]": int((sub["status"].astype(str) == DIVERGED).sum())})
            for m in mets:
                words, unit, f = shown_metric(m, ctx.units)
                row[f"{words} median [{unit or '-'}]"] = \
                    median_of_ok(sub[m], sub["_ok"], _never(m)) * f
            rows.append(row)
        if not rows:
            continue
        frame = pd.DataFrame(rows)
        never = (" – : no ok run, or most never settled" if any(map(_never, mets))
                 else " – : no ok run")
        if len(by) == 1:
            caption = (f"Headline metrics per {key_words(by[0])} (medians of the ok runs, "
                       f"pooled over the other keys and samples;{never})")
            tid = f"sweep-{by[0]}"
        else:
            caption = f"Headline metrics per grid point (medians of the ok runs;{never})"
            tid = "sweep-points"
        tables.append(Table(frame, caption=caption, table_id=tid))
    return tables


def sweep_section(ctx: ReportContext) -> Section | None:
    """Maps or lines of the headline metrics over the swept keys, and their tables."""
    numeric = ctx.numeric_keys("swept")
    words = ctx.category_keys("swept")
    if not (numeric or words) or not ctx.n_runs:
        return None
    figs, paras = [], []
    if ctx.headline and numeric:
        cols = ["controller", "status", *numeric, *words, *ctx.headline, *MARGIN_COLUMNS,
                "rop_ft_per_hr", "inc_converged", "azi_converged"]
        df = ctx.runs(cols)
        df = _shown(ctx, df, [*numeric, *ctx.headline])
        df["_converged"] = A.converged_mask(df).to_numpy()
        df["_conv"] = df["_converged"]
        ok = df["status"].astype(str) == OK
        for m in ctx.headline:  # what a cell's median is taken over (see median_of_ok)
            v = pd.to_numeric(df[m], errors="coerce")
            df[m] = v.fillna(np.inf).where(ok) if _never(m) else v.where(ok)
        by_size = sorted(numeric, key=lambda k: -df[k].nunique())
        if len(numeric) >= 2:
            x, y = by_size[0], by_size[1]
            facets, pooled = _facets(ctx, df, [k for k in numeric if k not in (x, y)] + words)
            f, p = _maps(ctx, df, x, y, facets, pooled)
        else:
            facets, pooled = _facets(ctx, df, words)
            f, p = _lines(ctx, df, numeric[0], facets, pooled)
        figs += f
        paras += p
    elif not ctx.headline:
        paras.append("Every headline metric is constant over the study (see Constants): "
                     "nothing to draw against the swept keys.")
    tables = sweep_tables(ctx) if ctx.headline else []
    if not numeric:
        paras.append("The study sweeps only keys that take words ("
                     + ", ".join(key_words(k) for k in words)
                     + "): the tables give the headline metrics per value.")
    return Section("Sweep", paragraphs=paras, tables=tables, figures=figs,
                   figures_first=True)
