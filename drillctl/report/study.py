"""The study report, built from the run database alone.

:func:`build_report` reads one study (record, runs, time series, stability table) from a
:class:`~drillctl.store.db.RunDatabase` and writes into ``out_dir``:

``report.html``
    Self-contained page (figures embedded as base64 PNG): provenance, parameter space, run
    counts by status, metric percentiles per controller, PI vs QBPI side by side, time
    responses (one curve per run for a small grid, 5-95 % envelopes for a Monte Carlo
    study, :mod:`drillctl.report.responses`), sweep maps with the stability boundary
    (2-D sweeps; the delay-margin map with the analytic critical sensor offset when the
    sensor offset is swept) or metric curves (1-D sweeps), Monte Carlo distributions,
    probability of convergence with Wilson intervals, rank-correlation sensitivity, Sobol'
    indices with their intervals for a ``method = "saltelli"`` design, stability tables.
``fig-NN-<section>.png`` / ``.svg``
    Every figure of the page as files.
``summary.md``
    The same sections' text and tables in Markdown, with the PNG figures linked.
``metrics.csv``
    The runs table exactly as :meth:`~drillctl.store.db.RunDatabase.read_runs` returns it.

Angles are shown in degrees throughout the page (the database stores radians); metric and
parameter names read as words (:mod:`drillctl.report.labels`).  The sections that concern
sensitivity and the stability table are in :mod:`drillctl.report.sections`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..export import to_csv
from ..store.db import RunDatabase
from ..store.status import completeness, require_planned_only
from . import figures as F
from . import sections as S
from . import tables as T
from .definition import StudyDefinition, read_definition, with_design_columns
from .domains import domain_section
from .html import Plot, Section, Table, render_markdown, render_page, write_figures
from .labels import display_unit, header, key_words, metric_words, value_text
from .positions import positions_section
from .responses import SMALL_GRID_RUNS, read_responses, response_figure
from .study_figures import MARGIN_COLUMNS, OFFSET_KEY, delay_margin_map_figure
from .wellpath import wellpath_section

__all__ = ["MIN_RUNS_FOR_PROBABILITY", "ReportPaths", "build_report"]

#: P(converged) is drawn as bars only when every controller has at least this many runs:
#: below it the 95 % Wilson interval is wider than about +-0.2 at p = 1/2 (0.31-0.69 at
#: n = 20), so a bar says less than the table's counts.
MIN_RUNS_FOR_PROBABILITY = 20
#: Resolution of a metric in its stored unit: log colour maps start there (smaller values
#: are round-off of float64 attitudes integrated over 1e4-1e5 steps, about 1e-11 rad).
METRIC_RESOLUTION = {"final_abs_error_rad": 1e-9}
#: At most this many time-response figures (slices of a large grid).
MAX_RESPONSE_FIGURES = 8


@dataclass(frozen=True)
class ReportPaths:
    """Files written by :func:`build_report`.

    Attributes
    ----------
    html, markdown, csv : Path
        ``report.html``, ``summary.md``, ``metrics.csv``.
    n_figures : int
        Figures embedded in the HTML page.
    figures : tuple of Path
        The PNG files of the figures (an SVG beside each).
    """

    html: Path
    markdown: Path
    csv: Path
    n_figures: int
    figures: tuple = ()


# ----------------------------------------------------------------------------- sections


def _provenance_section(study_id: str, record: dict, runs: pd.DataFrame) -> Section:
    rows = []
    for k, v in record.items():
        if k in ("spec_text", "study_id"):
            continue
        if isinstance(v, dict):
            v = ", ".join(f"{a}={b}" for a, b in v.items()) or "(none)"
        elif isinstance(v, list):
            v = ", ".join(map(str, v))
        rows.append({"field": k.replace("_", " "), "value": "" if v is None else str(v)})
    models = ", ".join(sorted(map(str, pd.unique(runs["model"].dropna())))) \
        if "model" in runs else "?"
    paras = [f"Study {study_id!r}: {len(runs)} stored run(s), model {models}."]
    return Section(
        "Provenance", paragraphs=paras,
        tables=(Table(pd.DataFrame(rows, columns=["field", "value"]),
                      caption="Study record", table_id="provenance"),),
        preformatted=(record.get("spec_text") or "(no spec text stored)",),
        anchor="provenance",
    )


def _parameter_section(defn: StudyDefinition, runs: pd.DataFrame) -> Section:
    rows = []
    for p in defn.parameters:
        col = runs[p.key] if p.key in runs else pd.Series(dtype=object)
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
    df = pd.DataFrame(rows, columns=["parameter", "key", "role", "unit", "distinct values",
                                     "min", "max", "definition"])
    return Section("Parameter space", paragraphs=paras,
                   tables=(Table(df, caption="Design parameters", table_id="parameters"),),
                   anchor="parameters")


def _status_section(runs: pd.DataFrame) -> Section:
    counts = T.status_counts(runs)
    counts.index = [F.CONTROLLER_LABELS.get(k, k) for k in counts.index]
    counts.index.name = "controller"
    counts.columns = [f"{c} [runs]" for c in counts.columns]
    tables = [Table(counts, caption="Runs by controller and status", table_id="status")]
    paras = ["ok: ran to the end within the error bound; diverged: state non-finite or "
             "error beyond solver.error_bound; failed: the kernel raised (message kept)."]
    bad = runs[runs["status"].astype(str) == "failed"]
    if len(bad):
        msgs = bad.groupby("message")["run_id"].agg(["size", "first"]).reset_index()
        msgs.columns = ["message", "runs", "first run id"]  # the whole id, to copy
        tables.append(Table(msgs.sort_values("runs", ascending=False),
                            caption="Messages of failed runs", table_id="failures"))
    return Section("Runs by status", paragraphs=paras, tables=tables, anchor="status")


def shown_metric(col: str, units: dict[str, str]) -> tuple[str, str, float]:
    """(words, shown unit, factor from the stored value) of a metric column."""
    unit, f = display_unit(T.metric_unit(col, units))
    return metric_words(col), unit, f


def _metric_label(col: str, units: dict[str, str]) -> str:
    words, unit, _ = shown_metric(col, units)
    return header(words, unit)


def _ok(runs: pd.DataFrame) -> pd.DataFrame:
    return runs[runs["status"].astype(str) == "ok"]


def _percentile_section(runs: pd.DataFrame, units: dict[str, str],
                        plan: bool = False) -> Section:
    runs = _ok(runs)
    pct = T.metric_percentiles(runs, units=units)
    qcols = [c for c in pct.columns if c.startswith("p")]
    for i, m in enumerate(pct["metric"]):
        words, unit, f = shown_metric(m, units)
        pct.loc[pct.index[i], "unit"] = unit or "-"
        pct.loc[pct.index[i], qcols] = pct.loc[pct.index[i], qcols].astype(float) * f
    order = list(dict.fromkeys(pct["metric"]))
    kinds = T.group_keys(runs)
    side = pct.pivot_table(index="metric", columns="controller", values="p50", sort=False)
    side = side.reindex(index=order, columns=kinds)
    n_side = pct.pivot_table(index="metric", columns="controller", values="n", sort=False)
    n_side = n_side.reindex(index=order, columns=kinds)
    out = pd.DataFrame({"metric": [metric_words(m) for m in order],
                        "unit": [shown_metric(m, units)[1] or "-" for m in order]})
    for k in kinds:
        lab = F.CONTROLLER_LABELS.get(k, k)
        out[f"median {lab}"] = side[k].to_numpy()
        out[f"n {lab} [runs]"] = n_side[k].fillna(0).astype(int).to_numpy()
    if {"pi", "qbpi"} <= set(kinds):
        out["QBPI − PI"] = out["median QBPI"] - out["median PI"]
    pct["metric"] = [metric_words(m) for m in pct["metric"]]
    pct["controller"] = [F.CONTROLLER_LABELS.get(k, k) for k in pct["controller"]]
    pct = pct.rename(columns={"n": "n [runs]"})
    paras = ["Over the runs with status ok (a diverged run's metrics describe only its "
             "finite part and are left out; see Runs by status). "
             "Percentiles over the runs with a finite value (n); a settling or rise time is "
             "missing when the run never settles or never reaches 90 % of the step, so "
             "compare n before comparing percentiles. Percentiles (in the row's unit; angles "
             "in degrees): linear interpolation (numpy default)."]
    if plan:
        paras.append("The study follows a well plan: the step-response metrics (settling, "
                     "rise, overshoot, errors, IAE/ISE, convergence) are measured against the "
                     "scenario's fixed target, not against the plan, so they are left out "
                     "here and in the sections below; the well-path metrics (distance to "
                     "the plan, max DLS, unwanted curvature) are shown instead.")
    return Section(
        "Metrics per controller", paragraphs=paras,
        tables=(Table(out, caption="PI vs QBPI side by side (medians, in the row's unit)",
                      table_id="side-by-side"),
                Table(pct, caption="Metric percentiles per controller",
                      table_id="metric-percentiles")),
        anchor="metrics",
    )


def _grid_slices(runs: pd.DataFrame, defn: StudyDefinition) -> list[tuple[str, pd.Index]]:
    """A large grid without Monte Carlo samples, cut along its swept key with the fewest
    values until every slice has fewer than SMALL_GRID_RUNS runs per controller (at most
    MAX_RESPONSE_FIGURES slices): (title, row labels) per slice."""
    keys = [k for k in _numeric_keys(defn.keys("swept"), runs)]
    keys.sort(key=lambda k: runs[k].nunique())
    unit = {p.key: p.unit for p in defn.parameters}
    slices = [("", runs.index)]
    for k in keys:
        if all(runs.loc[ix].groupby("controller").size().max() < SMALL_GRID_RUNS
               for _, ix in slices):
            break
        slices = [(f"{t}{', ' if t else ''}{key_words(k)} {value_text(v, unit.get(k, ''))}",
                   ix[runs.loc[ix, k].to_numpy() == v])
                  for t, ix in slices for v in sorted(runs.loc[ix, k].unique())]
    return slices[:MAX_RESPONSE_FIGURES]


def _responses_section(db: RunDatabase, study_id: str, runs: pd.DataFrame,
                       defn: StudyDefinition) -> Section:
    slices = [("", None)]
    if defn.n_samples <= 1 and runs.groupby("controller").size().max() >= SMALL_GRID_RUNS:
        slices = _grid_slices(runs, defn)
    figs, text = [], ""
    for name, ix in slices:
        resp = read_responses(db, study_id, runs, defn, subset=ix)
        if isinstance(resp, str):
            return Section("Time responses", paragraphs=(resp,), anchor="responses")
        text = resp.text
        what = "one curve per run" if resp.per_run else "median and 5–95 % band per controller"
        fig = response_figure(resp, title="Time responses" + (f" at {name}" if name else ""))
        ref = "plan reference" if resp.plan else "target"
        figs.append(Plot(fig, caption=f"Attitude with {ref}, error and control ({what})"
                                      + (f", {name}." if name else ".")))
    paras = [text]
    if len(slices) > 1:
        paras.insert(0, f"A grid of {len(runs)} runs without Monte Carlo samples: one figure "
                        "per value of its swept key with the fewest values, one curve per "
                        f"run in each (at most {MAX_RESPONSE_FIGURES} figures).")
    return Section("Time responses", paragraphs=paras, figures=figs, anchor="responses")


def _numeric_keys(keys: list[str], runs: pd.DataFrame) -> list[str]:
    out = []
    for k in keys:
        if k in runs and k != "controller.kind":
            v = pd.to_numeric(runs[k], errors="coerce")
            if v.notna().all() and v.nunique() > 1:
                out.append(k)
    return out


_MAP_METRICS = (
    ("inc_settling_time_min", False),
    ("azi_settling_time_min", False),
    ("inc_final_abs_error_rad", True),
    ("azi_final_abs_error_rad", True),
)


def _display_frame(df: pd.DataFrame, cols, units: dict[str, str],
                   unit_of: dict[str, str]) -> pd.DataFrame:
    """A copy with metric and parameter columns scaled to their shown units (deg)."""
    out = df.copy()
    for c in cols:
        if c in out:
            u = unit_of.get(c, T.metric_unit(c, units))
            out[c] = pd.to_numeric(out[c], errors="coerce") * display_unit(u)[1]
    return out


def _sweep_section(runs: pd.DataFrame, defn: StudyDefinition,
                   units: dict[str, str]) -> Section | None:
    swept = _numeric_keys(defn.keys("swept"), runs)
    if not swept:
        return None
    unit_of = {p.key: p.unit for p in defn.parameters}
    shown_unit = {k: display_unit(u)[0] for k, u in unit_of.items()}
    df = _display_frame(runs, [c for c, _ in _MAP_METRICS] + swept, units, unit_of)
    df["_converged"] = T.converged_mask(runs)
    figs = []
    paras = []
    if len(swept) >= 2:
        y, x = swept[0], swept[1]
        if OFFSET_KEY in swept[:2] and all(c in runs for c in MARGIN_COLUMNS):
            other = swept[0] if swept[1] == OFFSET_KEY else swept[1]
            fig = delay_margin_map_figure(
                runs, other, x_label=header(key_words(OFFSET_KEY), "ft"),
                y_label=header(key_words(other), shown_unit.get(other, "")),
                y_factor=display_unit(unit_of.get(other, ""))[1],
                title=f"Delay margin over sensor offset x {key_words(other)}")
            figs.append(Plot(fig, caption="Stored delay margin of every run, with the analytic "
                                          "critical sensor offset τ* V_rop (black) over the "
                                          "simulated bounded/diverged boundary (red dashed)."))
            paras.append("Delay-margin map: the colour is the smaller of the two loops' exact "
                         "delay margins τ* (stored with every run); a loop with delay τ = "
                         "d_t / V_rop (eq 72) is stable while τ < τ*, so the critical sensor "
                         "offset is τ* V_rop. The red staircase is where the simulated runs "
                         "start to diverge: where they coincide, theory and simulation agree.")
            x, y = OFFSET_KEY, other
        paras.append(
            f"Maps over {key_words(x)} x {key_words(y)}, one panel per controller; each cell "
            "is the median over the runs it holds"
            + (f" (pooled over {', '.join(map(key_words, swept[2:]))} and the Monte Carlo "
               "samples)" if len(swept) > 2 else
               " (pooled over the Monte Carlo samples)" if defn.n_samples > 1 else "")
            + ". Grey cells: no finite value (never settled, or diverged). Black line: "
            "converged/not-converged boundary; red dashed line: ok/diverged boundary "
            "(drawn along cell edges: a cell is on the converged side when at least half "
            "its runs converged); x: most runs of the cell diverged. The final errors use a "
            "logarithmic colour scale from the metric's resolution (1e-9 rad = 5.7e-8 deg): "
            "smaller values are round-off and drawn at the floor; exact zeros are white.")
        for col, log in _MAP_METRICS:
            if col not in df:
                continue
            words, unit, f = shown_metric(col, units)
            floor = METRIC_RESOLUTION.get(col.split("_", 1)[1])
            fig = F.sweep_map_figure(
                df, x, y, col, x_label=header(key_words(x), shown_unit.get(x, "")),
                y_label=header(key_words(y), shown_unit.get(y, "")),
                metric_label=header(words, unit), log_color=log,
                log_floor=floor * f if floor else None,
                title=f"{words} over {key_words(x)} x {key_words(y)}")
            figs.append(Plot(fig, caption=f"{words} [{unit}] over {key_words(x)} and "
                                          f"{key_words(y)}; stability boundaries drawn."))
    else:
        x = swept[0]
        mets = [(c, _metric_label(c, units)) for c, _ in _MAP_METRICS if c in df]
        fig = F.sweep_line_figure(df, x, mets,
                                  x_label=header(key_words(x), shown_unit.get(x, "")),
                                  title=f"Metrics over {key_words(x)}")
        figs.append(Plot(fig, caption=f"Median (5–95 % bars) over {key_words(x)}; open red "
                                      "circles: most runs at that value diverged."))
        paras.append("One numeric swept key: metrics are drawn as curves over it.")
    return Section("Sweep", paragraphs=paras, figures=figs, anchor="sweep")


def _convergence_section(runs: pd.DataFrame, defn: StudyDefinition) -> Section:
    prob = T.convergence_probability(runs)
    shown = prob.assign(controller=[F.CONTROLLER_LABELS.get(k, k) for k in prob["controller"]])
    shown = shown.rename(columns={"n": "n [runs]", "converged": "converged [runs]",
                                  "p_converged": "P(converged) [-]", "ci_low": "95 % low [-]",
                                  "ci_high": "95 % high [-]"})
    tables = [Table(shown, caption="Probability of convergence per controller "
                                   "(95 % Wilson score interval)", table_id="convergence")]
    swept = [k for k in defn.keys("swept") if k in runs and k != "controller.kind"]
    if swept and defn.n_samples > 1:
        by = T.convergence_probability(runs, by=swept)
        by = by.rename(columns={k: key_words(k) for k in swept})
        tables.append(Table(by, caption="Probability of convergence per grid point",
                            table_id="convergence-by-point"))
    paras = ["A run converged when its status is ok and both channels stay within the 2 % "
             "band over the last 10 % of the run (drillctl.metrics)."]
    figs = []
    if len(prob) and int(prob["n"].min()) >= MIN_RUNS_FOR_PROBABILITY:
        figs.append(Plot(F.convergence_figure(prob),
                         caption="P(converged) with 95 % Wilson interval"))
    else:
        paras.append(f"No bar chart: a probability is drawn only with at least "
                     f"{MIN_RUNS_FOR_PROBABILITY} runs per controller (below that the 95 % "
                     "interval spans more than ±0.2); the counts are in the table.")
    return Section("Convergence", paragraphs=paras, tables=tables, figures=figs,
                   anchor="convergence")


# ----------------------------------------------------------------------------- entry point


def build_report(db: RunDatabase, study_id: str, out_dir: Path) -> ReportPaths:
    """Write the report of one study (``report.html``, ``summary.md``, ``metrics.csv`` and
    the figures as ``fig-*.png`` / ``fig-*.svg``).

    Parameters
    ----------
    db : RunDatabase
    study_id : str
    out_dir : Path
        Created if missing; the files are overwritten.

    Returns
    -------
    ReportPaths

    Raises
    ------
    StoreError
        Unknown study, or a study without a record.
    """
    out_dir = Path(out_dir)
    record = db.read_study(study_id)
    require_planned_only(db, study_id)  # never two kernels' runs mixed in one report
    runs = db.read_runs(study_id)
    defn = read_definition(record, runs)
    runs = with_design_columns(runs, defn)  # design values in the study's units
    units = dict(runs.attrs.get("units", {}))
    sections: list[Section] = [
        _provenance_section(study_id, record, runs),
        _parameter_section(defn, runs),
        _status_section(runs),
    ]
    if len(runs):
        # A plan-following run's step-response metrics (settling, overshoot, errors,
        # converged) are measured against the scenario's fixed target, not the plan: they
        # say nothing of the run and are left out; the well-path metrics stand for them.
        plan = defn.plan is not None
        mruns = runs.drop(columns=T.step_metric_columns(runs)) if plan else runs
        sections.append(_percentile_section(mruns, units, plan))
        sections.append(_responses_section(db, study_id, runs, defn))
        for s in (wellpath_section(db, study_id, runs, defn),
                  domain_section(db, study_id, runs, defn),
                  _sweep_section(mruns, defn, units),
                  None if plan else _convergence_section(runs, defn),
                  S.montecarlo_section(mruns, defn, units),
                  positions_section(runs, db, study_id, defn)):
            if s is not None:
                sections.append(s)
    sections.append(S.stability_section(db, study_id))
    done = completeness(db, study_id, record)
    if not done.complete:  # said on top: the figures show only the runs stored
        sections.insert(0, Section("Incomplete study", anchor="incomplete", paragraphs=(
            f"This report covers only part of the study: {done.summary()}. Run the study's "
            "`drillctl sweep` again to complete it.",)))
    title = f"Study report: {record.get('name', study_id)}"
    subtitle = f"study id {study_id} — database {db.root}"
    files = write_figures(sections, out_dir)
    page = render_page(title, sections, subtitle=subtitle, figure_files=files)
    md_sections = [dataclasses.replace(s, preformatted=()) if s.anchor == "provenance" else s
                   for s in sections]
    md = render_markdown(title, md_sections, subtitle=subtitle, figure_files=files)
    paths = ReportPaths(out_dir / "report.html", out_dir / "summary.md",
                        out_dir / "metrics.csv", len(files),
                        tuple(out_dir / f.png_name for f in files.values()))
    paths.html.write_text(page, encoding="utf-8")
    paths.markdown.write_text(md, encoding="utf-8")
    paths.csv.write_text(to_csv(runs, runs.attrs.get("units")), encoding="utf-8")
    for s in sections:
        for p in s.figures:
            (p.figure if isinstance(p, Plot) else p).clear()
    return paths
