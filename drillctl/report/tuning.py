"""The report of a tuning (``drillctl tune``), from the run database alone.

:func:`tuning_section` reads a study's tunings file (:mod:`drillctl.store.tunings`) and
draws:

* the **convergence**: the objective of every simulated candidate in the order the tuning
  evaluated them (feasible ones as dots, coloured by phase; the others as crosses) and the
  best feasible objective so far;
* the **feasible region** of the first two tuned parameters (the others at the chosen
  values): the requirement boundaries (each margin requirement's contour at its required
  value, the stability boundary), computed by the tuning on a grid of margins, with the
  start, the simulated candidates and the optimum;
* the **trade-off**: the best objective the tuning found at each level of the required
  delay margin, what each foot (or minute) of margin costs.

The tables give the chosen values against the study's own, the requirements at the chosen
values and where the binding one binds, and the trade-off.  :func:`build_tuning_report`
writes a page of the tuning alone (a tuned study that was never swept); the study report
appends the section when the study has a tuning.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from ..store.tunings import read_tuning
from ..units import unit_factor
from .figures import new_figure
from .html import Plot, Section, Table, render_markdown, render_page, write_figures
from .paths import ReportPaths

__all__ = ["build_tuning_report", "tuning_section"]

#: Marker colour of each phase of a tuning in the figures.
PHASE_COLORS = {"start": "black", "closest": "#CC0000", "global": "#0072B2",
                "refine": "#D55E00", "tradeoff": "#999999"}
_REQUIREMENT_STYLES = {"delay_margin": ("#CC0000", "-"), "phase_margin": ("#009E73", "--"),
                       "gain_margin": ("#CC79A7", "-."), "stability": ("black", ":")}


def _shown(values: pd.Series, param: dict, column_unit: str) -> np.ndarray:
    """A tuned key's stored values (fixed unit) in the study's unit of the key."""
    f = unit_factor(column_unit, param["unit"]) if param.get("unit") else 1.0
    return pd.to_numeric(values, errors="coerce").to_numpy(dtype=float) * f


def _label(param: dict) -> str:
    return param["key"] + (f" [{param['unit']}]" if param.get("unit") else " [-]")


def convergence_figure(df: pd.DataFrame, objective: str):
    """Objective of every simulated candidate in evaluation order, best feasible so far."""
    fig, axes = new_figure(width_in=9.0, height_in=3.6)
    ax = axes[0, 0]
    sim = df[df["objective"].notna() & (df["phase"] != "tradeoff")].sort_values("candidate")
    n = np.arange(1, len(sim) + 1)
    feasible = sim["feasible"].fillna(False).astype(bool).to_numpy()
    y = sim["objective"].to_numpy(dtype=float)
    for phase, color in PHASE_COLORS.items():
        sel = (sim["phase"].to_numpy() == phase) & feasible
        if sel.any():
            ax.plot(n[sel], y[sel], "o", ms=4, color=color, label=phase)
    if (~feasible).any():
        ax.plot(n[~feasible], y[~feasible], "x", ms=5, color="0.6",
                label="misses a requirement")
    best = np.minimum.accumulate(np.where(feasible, y, np.inf))
    ok = np.isfinite(best)
    ax.step(n[ok], best[ok], where="post", color="black", lw=1.2, label="best feasible so far")
    ax.set_xlabel("Monte Carlo evaluation of the design")
    ax.set_ylabel(objective)
    if (y[np.isfinite(y)] > 0).all() and np.nanmax(y) > 10 * np.nanmin(y[y > 0]):
        ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title("Convergence of the tuning")
    return fig


def region_figure(df: pd.DataFrame, record: dict):
    """The feasible region of the first two tuned keys (module docstring)."""
    p0, p1 = record["params"][:2]
    units = df.attrs.get("units", {})
    sl = df[df["phase"] == "slice"]
    fig, axes = new_figure(width_in=7.5, height_in=5.6)
    ax = axes[0, 0]
    x = _shown(sl[p0["column"]], p0, units.get(p0["column"], ""))
    y = _shown(sl[p1["column"]], p1, units.get(p1["column"], ""))
    xs, ys = np.unique(x), np.unique(y)
    shape = (len(xs), len(ys))
    order = np.lexsort((y, x))
    handles = []
    ok = sl["margins_ok"].to_numpy(dtype=bool)[order].reshape(shape)
    ax.contourf(xs, ys, ok.T.astype(float), levels=[-0.5, 0.5, 1.5],
                colors=["#F2D7D5", "#E8F6EF"])
    requirements = [(r["name"], {"delay_margin": f"delay_margin_{r['unit']}",
                                 "phase_margin": "phase_margin_deg",
                                 "gain_margin": "gain_margin"}[r["name"]], r["value"])
                    for r in record["require"]]
    requirements.append(("stability", "stability", 0.0))
    for name, column, value in requirements:
        z = pd.to_numeric(sl[column], errors="coerce").to_numpy(dtype=float)[order]
        z = np.where(np.isfinite(z), z, 1e300).reshape(shape)
        if z.min() < value < z.max():
            color, style = _REQUIREMENT_STYLES[name]
            ax.contour(xs, ys, z.T, levels=[value], colors=[color], linestyles=[style])
            handles.append((color, style, "stability limit (a loop unstable with its "
                            "delay beyond)" if name == "stability" else
                            f"{name.replace('_', ' ')} = "
                            + next(r["text"] for r in record["require"] if r["name"] == name)))
    sim = df[df["objective"].notna() & df["phase"].isin(["global", "refine"])]
    if len(sim):
        sc = ax.scatter(_shown(sim[p0["column"]], p0, units.get(p0["column"], "")),
                        _shown(sim[p1["column"]], p1, units.get(p1["column"], "")),
                        c=sim["objective"], s=14, cmap="viridis", zorder=3)
        fig.colorbar(sc, ax=ax, label="objective of the simulated candidates")
    result = record["result"]
    start = df[df["phase"] == "start"]
    if len(start):
        ax.plot(_shown(start[p0["column"]], p0, units.get(p0["column"], "")),
                _shown(start[p1["column"]], p1, units.get(p1["column"], "")), "s",
                color="black", mfc="none", ms=9, label="the study's own values", zorder=4)
    if result["feasible"]:
        ax.plot([_magnitude(result["params"][p0["key"]])],
                [_magnitude(result["params"][p1["key"]])], "*", color="#FFD700", mec="black",
                ms=16, label="chosen", zorder=5)
    for color, style, label in handles:
        ax.plot([], [], color=color, ls=style, label=label)
    for axis, p in ((ax.set_xscale, p0), (ax.set_yscale, p1)):
        if p["scale"] == "log":
            axis("log")
    ax.set_xlim(p0["low"], p0["high"])
    ax.set_ylim(p1["low"], p1["high"])
    ax.set_xlabel(_label(p0))
    ax.set_ylabel(_label(p1))
    ax.legend(fontsize=8, loc="best")
    ax.set_title("Feasible region (green: every margin requirement at every design point)")
    return fig


def tradeoff_figure(record: dict, objective: str):
    """Best objective per required delay margin, the chosen candidate marked."""
    curve = record["result"]["tradeoff"]
    key = next(k for k in curve[0] if k.startswith("delay_margin"))
    unit = key.rsplit("_", 1)[1]
    levels = np.array([r[key] for r in curve], dtype=float)
    values = np.array([np.nan if r["objective"] is None else r["objective"] for r in curve])
    fig, axes = new_figure(width_in=7.5, height_in=4.0)
    ax = axes[0, 0]
    ax.plot(levels, values, "o-", color="#0072B2", label="best objective found")
    res = record["result"]
    if res["feasible"]:
        ax.plot([res["margins"][f"delay_margin_{unit}"]], [res["objective"]["value"]], "*",
                color="#FFD700", mec="black", ms=14, label="chosen")
    for r in record["require"]:
        if r["name"] == "delay_margin":
            ax.axvline(r["value"], color="#CC0000", ls="--", lw=1, label=f"required {r['text']}")
    ax.set_xlabel(f"required delay margin [{unit}]")
    ax.set_ylabel(objective)
    ax.legend(fontsize=8)
    ax.set_title("What the delay margin costs")
    return fig


def _magnitude(v) -> float:
    return float(v) if not isinstance(v, str) else float(v.split()[0])


def tuning_section(root: str | Path, study_id: str) -> Section:
    """The tuning of a study as a report section (module docstring).

    Raises
    ------
    StoreError
        Without a tuning of the study.
    """
    df, record = read_tuning(root, study_id)
    res = record["result"]
    obj = res["objective"]
    objective = f"{obj['statistic']}({obj['metric']})" + (f" [{obj['unit']}]" if obj["unit"]
                                                           else "")
    rows = []
    for p in record["params"]:
        rows.append({"key": p["key"], "study's value": str(obj["baseline_params"][p["key"]]),
                     "chosen" if res["feasible"] else "closest": str(res["params"][p["key"]]),
                     "bounds": (f"{p['low']:.6g} .. {p['high']:.6g}"
                                + (f" {p['unit']}" if p.get("unit") else "")
                                + f" ({p['scale']})") if "low" in p else f"= {p['same_as']}"})
    m = res["margins"]
    where = m["worst_point"] or {}
    at = ", ".join(f"{k} = {v}" for k, v in where.items() if k not in ("index", "loop"))
    req_rows = [{"requirement": r["requirement"],
                 "bound": (">= " + r["at_least"]) if "at_least" in r else ("<= " + r["at_most"]),
                 "at the chosen values" if res["feasible"] else "at the closest":
                 "-" if r["value"] is None else f"{r['value']:.6g} {r['unit']}".strip()}
                for r in res["requirements"]]
    margins = pd.DataFrame([{"delay margin [ft]": m["delay_margin_ft"],
                             "delay margin [min]": m["delay_margin_min"],
                             "phase margin [deg]": m["phase_margin_deg"],
                             "gain margin [-]": m["gain_margin"], "binding": m["binding"],
                             "design point": where.get("index"), "loop": where.get("loop"),
                             "design values there": at}])
    value = "-" if obj["value"] is None else f"{obj['value']:.6g}"
    base = "-" if obj["baseline"] is None else f"{obj['baseline']:.6g}"
    paras = [
        f"Objective {objective}: {value} at the {'chosen' if res['feasible'] else 'closest'} "
        f"values, {base} at the study's own"
        + ("" if obj["baseline_feasible"] else " (which miss a requirement)") + ". "
        f"{res['evaluations']} Monte Carlo evaluations of the design "
        f"({record['design_runs']} runs each, the same samples and seeds for every "
        f"candidate), {res['margin_evaluations']} evaluations of its closed-form margins, "
        f"{res['wall_s']:.1f} s.",
        "The requirements hold at every loop of every design point of the study's own design "
        "(the operating envelope); the margins are the smallest over both attitude loops and "
        "all points. The search maps the feasible region from the margins, evaluates the "
        "objective over it, refines on its boundary: it finds a good local optimum, it does "
        "not prove a global one (docs/tuning.md).",
    ]
    if not res["feasible"]:
        paras.insert(0, "No values within the bounds meet every requirement: "
                        + res["message"] + ".")
    tables = [Table(pd.DataFrame(rows), caption="Tuned keys", table_id="tuned-keys"),
              Table(pd.DataFrame(req_rows), caption="Requirements", table_id="requirements"),
              Table(margins, caption="Margins at the chosen values (smallest over the design)",
                    table_id="tuned-margins")]
    figs = [Plot(convergence_figure(df, objective),
                 caption="Objective of each simulated candidate in evaluation order (crosses: "
                         "a run not ok or a statistic requirement missed) and the best "
                         "feasible so far.")]
    if len(record["params"]) >= 2 and "low" in record["params"][1] and (
            df["phase"] == "slice").any():
        others = ", ".join(p["key"] for p in record["params"][2:] if "low" in p)
        figs.append(Plot(region_figure(df, record),
                         caption="Margins on a grid of the first two tuned keys"
                                 + (f" ({others} at the chosen values)" if others else "")
                                 + ": the requirement boundaries, the stability limit, the "
                                   "simulated candidates coloured by objective, start and "
                                   "optimum."))
    if res["tradeoff"]:
        unit_key = next(k for k in res["tradeoff"][0] if k.startswith("delay_margin"))
        curve = pd.DataFrame([{f"required {unit_key.replace('_', ' ')}": r[unit_key],
                               objective: r["objective"]} for r in res["tradeoff"]])
        tables.append(Table(curve, caption="Trade-off: the best objective found per required "
                                           "delay margin", table_id="tradeoff"))
        figs.append(Plot(tradeoff_figure(record, objective),
                         caption="The best objective found at each required delay margin "
                                 "(each level its own short refinement from the best "
                                 "candidate known to meet it)."))
    return Section("Tuning", paragraphs=paras, tables=tables, figures=figs, anchor="tuning")


def study_tuning_section(ctx) -> Section | None:
    """The tuning of a swept study as its report's section (a
    :data:`drillctl.report.registry.SECTIONS` builder): None when it was never tuned."""
    from ..store.tunings import has_tuning

    if not has_tuning(ctx.db.root, ctx.study_id):
        return None
    return tuning_section(ctx.db.root, ctx.study_id)


def build_tuning_report(root: str | Path, study_id: str, out_dir: Path):
    """Write the report of a tuning alone (``report.html``, ``summary.md``, the figures,
    and ``candidates.csv``: the stored candidates)."""

    out_dir = Path(out_dir)
    section = tuning_section(root, study_id)
    _, record = read_tuning(root, study_id)
    spec = Section("Study file", preformatted=(record.get("spec_text") or "",),
                   paragraphs=(f"Tuned {record.get('finished', '')} from {record.get('file')} "
                               f"(seed {record.get('seed')}), drillctl "
                               f"{record.get('drillctl_version')}.",), anchor="spec")
    sections = [section, spec]
    title = f"Tuning report: {record.get('name', study_id)}"
    subtitle = f"study id {study_id} — database {root}"
    files = write_figures(sections, out_dir)
    page = render_page(title, sections, subtitle=subtitle, figure_files=files)
    md = render_markdown(title, [dataclasses.replace(s, preformatted=()) for s in sections],
                         subtitle=subtitle, figure_files=files)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = ReportPaths(out_dir / "report.html", out_dir / "summary.md",
                        out_dir / "candidates.csv",
                        len(files), tuple(out_dir / f.png_name for f in files.values()))
    paths.html.write_text(page, encoding="utf-8")
    paths.markdown.write_text(md, encoding="utf-8")
    df, _ = read_tuning(root, study_id)
    paths.csv.write_text(df.to_csv(index=False), encoding="utf-8")
    for p in section.figures:
        p.figure.clear()
    return paths
