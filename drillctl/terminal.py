"""The terminal side of the command line: rich tables of results, JSON on stdout.

Only :mod:`drillctl.cli` imports this module; every function renders what a library call
returned (nothing here computes results).  Consoles are passed in, so that the CLI decides
where data (stdout) and messages (stderr) go.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .errors import SpecError


def fmt_value(v: object) -> str:
    """A value for the terminal: floats at 6 significant digits, NaN as '-'."""
    if isinstance(v, float):
        if math.isnan(v):
            return "-"
        return f"{v:.6g}"
    return str(v)


def _json_default(o: object):
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    return str(o)


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def print_json(obj: object) -> None:
    """One JSON document on stdout: numpy scalars and arrays as numbers and lists, non-finite
    floats as null."""
    obj = json.loads(json.dumps(obj, default=_json_default))
    sys.stdout.write(json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n")


#: The plan metrics `drillctl simulate` shows for a run that follows a plan: (column,
#: words); the true hole's and, with surveys, the surveyed one's.
_PLAN_ROWS = (("final_md_ft", "final MD \\[ft]"),
              ("max_plan_distance_ft", "max distance to the plan \\[ft]"),
              ("final_plan_distance_ft", "final distance to the plan \\[ft]"),
              ("max_dls_deg_per_100ft", "max DLS \\[deg/100ft]"),
              ("unwanted_curvature_pct_of_plan", "unwanted curvature \\[% of the plan's]"))


def _render_plan_metrics(console: Console, metrics: dict) -> None:
    """The well-path table of a plan-following run: the hole against the plan (the step
    metrics above measure the attitude against its reference)."""
    if metrics.get("max_plan_distance_ft") is None:
        return
    surveyed = metrics.get("surveyed_max_plan_distance_ft") is not None
    table = Table(title="the hole against the plan")
    table.add_column("metric")
    table.add_column("true hole", justify="right")
    if surveyed:
        table.add_column("surveyed", justify="right")
    for col, words in _PLAN_ROWS:
        if col not in metrics:
            continue
        row = [words, fmt_value(metrics[col])]
        if surveyed:
            other = metrics.get(f"surveyed_{col}")
            row.append("" if other is None else fmt_value(other))
        table.add_row(*row)
    console.print(table)


def render_summary(console: Console, summary: dict) -> None:
    """The metrics table of `drillctl simulate` (or the open-loop comparison)."""
    what = "open-loop model comparison" if summary["model"] == "openloop" else (
        f"{summary['model']}, {summary['controller']}, {summary['gain_basis']} gains")
    table = Table(title=f"{summary['name']} ({what})")
    if summary["model"] == "openloop":
        table.add_column("model")
        table.add_column("azimuth RMS diff vs nonlinear \\[rad]", justify="right")
        table.add_column("max |diff| \\[rad]", justify="right")
        for m, row in summary["models"].items():
            table.add_row(m, fmt_value(row["azi_rms_diff_rad"]), fmt_value(row["azi_max_diff_rad"]))
        console.print(table)
        return
    table.add_column("metric")
    table.add_column("inclination", justify="right")
    table.add_column("azimuth", justify="right")
    for name in summary["channel_metrics"]:
        table.add_row(
            name,
            fmt_value(summary["metrics"][f"inc_{name}"]),
            fmt_value(summary["metrics"][f"azi_{name}"]),
        )
    console.print(table)
    _render_plan_metrics(console, summary["metrics"])
    console.print(
        f"status: [bold]{summary['status']}[/]   delay: {summary['delay_min']:.4g} min   "
        f"plant gain a: {summary['plant_gain_per_min']:.4g} rad/min   "
        f"saturated share: {summary['metrics']['saturated_share']:.3g}   "
        f"max duty: {summary['max_duty']:.3g}"
    )
    for note in summary.get("notes", []):
        console.print(f"note: {note}", highlight=False)


def render_resolved(console: Console, file: str, blocks) -> None:
    """`drillctl validate`: the resolved scenario, section by section, labelled, in the
    study's units (:func:`drillctl.resolved.describe`)."""
    console.print(f"{file} is valid. Resolved scenario (in the file's units):",
                  markup=False, highlight=False)
    width = max((len(ln.key) for b in blocks for ln in b.lines), default=4)
    vwidth = min(max((len(ln.value) for b in blocks for ln in b.lines), default=8), 28)
    for b in blocks:
        console.print(f"  [{b.title}]", markup=False, highlight=False)
        for ln in b.lines:
            help_ = f"   {ln.help}" if ln.help else ""
            console.print(f"    {ln.key:<{width}} = {ln.value:<{vwidth}}{help_}".rstrip(),
                          markup=False, highlight=False)


def render_demand(console: Console, d) -> None:
    """The curvature demand of the runs without saturation
    (:func:`drillctl.analysis.curvature_demand`), one line."""
    if d.n_over == 0:
        top = "" if math.isnan(d.max_duty) else f"; largest demand {d.max_duty:.3g} x K_dls"
        console.print(f"note: saturation is off in {d.n_unclipped} LFM run(s); none demanded "
                      f"more than K_dls{top}", markup=False, highlight=False)
        return
    div = f" ({d.n_over_diverged} diverged)" if d.n_over_diverged else ""
    top = ("largest demand not stored (an older format)" if math.isnan(d.max_duty) else
           f"largest recorded demand {d.max_duty:.3g} x K_dls (run {d.run_id}, {d.status})")
    console.print(f"note: saturation is off in {d.n_unclipped} LFM run(s): {d.n_over}{div} "
                  f"demanded more curvature than K_dls; {top}; a real tool delivers at most "
                  "K_dls (controller.saturate = true clips the demand)",
                  markup=False, highlight=False)


def render_frame(console: Console, note: Console, df, fmt: str, title: str,
                 limit: int = 0, total: int | None = None) -> None:
    """A frame as a rich table (floats at 4 digits; numbers never folded; a run whose
    status is not ok marked ``*``), CSV with units or JSON at full precision
    (:mod:`drillctl.export`); ``total``: the rows of which ``df`` holds the first (a table
    says so), default ``len(df)``."""
    from .export import records, to_csv

    if fmt == "csv":
        sys.stdout.write(to_csv(df))
    elif fmt == "json":
        print_json(records(df))
    elif fmt == "table":
        shown = df if not limit else df.head(limit)
        marked = 0
        if "status" in shown.columns:
            bad = shown["status"].astype(str).isin(["diverged", "failed"])
            marked = int(bad.sum())
            shown = shown.assign(status=shown["status"].astype(str).where(
                ~bad, shown["status"].astype(str) + "*"))
        cells = [[_cell(v) for v in row] for row in shown.itertuples(index=False)]
        styles = ["bold red" if str(r[list(shown.columns).index("status")]).endswith("*")
                  else None for r in cells] if "status" in shown.columns else None
        total = len(df) if total is None else total
        _print_table(console, title, list(df.columns), df.attrs.get("units", {}), cells,
                     total, styles)
        if marked:
            note.print(f"* {marked} run(s) not ok: a diverged run's metrics cover only the "
                       "records before it left solver.error_bound (its distance to a plan "
                       "stops growing there); a failed run has none", highlight=False)
        _more_rows(note, len(cells), total)
    else:
        raise SpecError(f"unknown format {fmt!r}; expected table, csv or json", key="--format")


def render_records(console: Console, note: Console, rows: Sequence[dict],
                   columns: Sequence[str], fmt: str, title: str) -> None:
    """Records (dicts of plain values) as :func:`render_frame` renders a frame of them,
    without building one (``drillctl runs list`` imports no pandas)."""
    if fmt == "csv":
        import csv

        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([["" if r.get(c) is None else r.get(c) for c in columns]
                          for r in rows])
    elif fmt == "json":
        print_json([{c: r.get(c) for c in columns} for r in rows])
    elif fmt == "table":
        _print_table(console, title, list(columns), {},
                     [[_cell(r.get(c)) for c in columns] for r in rows], len(rows))
    else:
        raise SpecError(f"unknown format {fmt!r}; expected table, csv or json", key="--format")


def _print_table(console: Console, title: str, columns: list, units: dict,
                 cells: list[list[str]], total: int, styles: list | None = None) -> None:
    """A rich table of some cells, the first of ``total`` rows (``units``: column -> unit,
    shown for a design key's column; ``styles``: one per row)."""
    table = Table(title=f"{title} ({total} rows)")
    names = [str(c) for c in columns]
    # numbers never fold: a column is at least as wide as its widest cell (whole run
    # ids, to copy); long headers wrap instead, the longest first, to about half their
    # length (after an underscore where one falls in the line), as far as the table
    # needs to fit the terminal
    widths = [max((len(r[j]) for r in cells), default=1) for j in range(len(names))]
    caps = _header_caps(widths, [len(h) for h in names], console.width)
    for c, name, width, cap in zip(columns, names, widths, caps, strict=True):
        unit = units.get(c)
        text = _wrapped(name, cap) if cap is not None and cap < len(name) else name
        head = f"{text} \\[{unit}]" if unit and "." in name else escape(text)
        table.add_column(head, min_width=width, overflow="fold", max_width=cap)
    for r, style in zip(cells, styles or [None] * len(cells), strict=True):
        table.add_row(*r, style=style)
    console.print(table)


def _more_rows(note: Console, shown: int, total: int) -> None:
    if shown < total:
        note.print(f"({total - shown} more rows: --limit 0 shows all, --format csv exports)")


def _header_caps(cells: list[int], heads: list[int], width: int | None) -> list[int | None]:
    """Column widths that fold the longest headers first (each onto two lines at most, never
    narrower than its cells) until a table of ``cells``/``heads`` widths fits ``width``
    columns; None: no cap."""
    caps = [max(c, h) for c, h in zip(cells, heads, strict=True)]
    floor = [max(c, -(-h // 2)) for c, h in zip(cells, heads, strict=True)]
    if width is None:
        return [None] * len(caps)
    for k in sorted(range(len(caps)), key=lambda i: -heads[i]):
        excess = sum(caps) + 3 * len(caps) + 1 - width
        if excess <= 0:
            break
        caps[k] -= min(excess, caps[k] - floor[k])
    return caps


def _wrapped(name: str, width: int) -> str:
    """A column name on lines of at most ``width`` characters, broken after underscores (a
    part longer than the line folds)."""
    lines, line = [], ""
    for part in name.split("_"):
        piece = part if not line else "_" + part
        if line and len(line) + len(piece) > width:
            lines.append(line + "_")
            line = part
        else:
            line += piece
    return "\n".join([*lines, line])


def _cell(v: object) -> str:
    """A table cell: floats at 4 significant digits (csv and json keep full precision)."""
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return escape(str(v))


def render_margin_curve(console: Console, curve, rop_ft_per_min: float) -> None:
    """The azimuth-loop delay margin against the operating inclination, PI vs QBPI."""
    import numpy as np

    t = Table(title=f"azimuth-loop delay margin vs operating inclination "
                    f"(the scenario's delay: {curve.delay_min:.4g} min)")
    for c in ("inclination [deg]", "PI delay margin [min]", "QBPI delay margin [min]",
              "PI critical sensor offset [ft]", "QBPI critical sensor offset [ft]"):
        t.add_column(c.replace("[", "\\["), justify="right")
    for inc, p, q in zip(curve.inc_rad, curve.pi_delay_margin_min, curve.qbpi_delay_margin_min,
                         strict=True):
        t.add_row(f"{np.degrees(inc):.4g}", fmt_value(p), fmt_value(q),
                  fmt_value(p * rop_ft_per_min), fmt_value(q * rop_ft_per_min))
    console.print(t)


def render_stability(console: Console, rep, main_table=None) -> None:
    """`drillctl stability`: eq (71), ``main_table()`` (the loops as they run), the paper's
    loop margins, Kharitonov/Routh of the servo loops."""
    import numpy as np
    sc = rep.margins[rep.controller_kind]
    console.print(
        f"[bold]{rep.scenario}[/]: delay {rep.delay_min:.4g} min at inclination "
        f"{np.degrees(sc.inc_rad):.4g} deg, ROP {sc.rop_ft_per_min * 60:.4g} ft/hr, "
        f"gain basis {sc.gain_basis}"
    )
    eig = rep.eigen
    ev = ", ".join(f"{r:.4g}{i:+.4g}j" for r, i in zip(eig.eigenvalues_re, eig.eigenvalues_im,
                                                     strict=True))
    console.print(f"eq (71), no delay, a = {eig.a_per_min:.4g} /min: eigenvalues {ev} -> "
              f"{'exponentially stable' if eig.exponentially_stable else 'NOT stable'}",
              highlight=False)
    if main_table is not None:
        main_table()
    t = Table(title="the paper's loops: continuous measurement, attitude reference, at the "
                    "initial inclination (exact margins; no predictor)")
    for c in ("controller", "loop", "loop gain [1/min]", "crossover [rad/min]",
              "phase margin, no delay [deg]", "delay margin [min]", "gain margin",
              "critical sensor offset [ft]", "verdict"):
        t.add_column(escape(c), justify="right" if "[" in c or c == "gain margin" else "left")
    for kind, m in rep.margins.items():
        for name, loop in (("inclination", m.inclination), ("azimuth", m.azimuth)):
            g = m.gains.g_inc_per_min if name == "inclination" else m.gains.g_azi_per_min
            ok = loop.stable
            t.add_row(f"{kind}/{m.compensator}", name, fmt_value(float(g)),
                      fmt_value(loop.critical_crossover_rad_per_min),
                      fmt_value(float(np.degrees(loop.phase_margin_rad)) if ok else math.nan),
                      fmt_value(loop.delay_margin_min),
                      fmt_value(loop.gain_margin if ok else math.nan),
                      fmt_value(m.critical_sensor_offset_ft[name]),
                      "stable" if ok else "[bold red]UNSTABLE[/]")
    console.print(t)
    if rep.servo is None:
        console.print("no [stability.servo] intervals in the file: servo loops not analysed",
                  markup=False)
        return
    srv = rep.servo
    iv = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in srv.intervals.items())
    console.print(f"servo parameter box: {iv}", highlight=False)
    for loop in (srv.velocity, srv.position):
        for label, kh in (("derived bounds", loop.kharitonov),
                          ("paper's printed bounds", loop.kharitonov_printed)):
            if kh is None:
                continue
            verdict = "robustly stable" if kh.robustly_stable else "NOT robustly stable"
            bt = Table(title=f"{loop.loop} loop, Kharitonov on the {label}: {verdict}")
            bt.add_column("polynomial")
            bt.add_column("coefficients (s^n ... s^0)")
            bt.add_column("Routh first column")
            bt.add_column("verdict")
            for name, r in kh.routh.items():
                bt.add_row(name, " ".join(f"{c:.4g}" for c in kh.polynomials[name]),
                           " ".join(f"{c:.4g}" for c in r.first_column), r.verdict)
            console.print(bt)
        b = loop.box
        console.print(
            f"{loop.loop} loop, parameter box itself: "
            f"{'stable' if b.stable else 'UNSTABLE'}, largest real part "
            f"{b.max_real_part_per_s:.4g} /s at {b.worst_point} ({b.n_vertices} vertices, "
            f"{b.n_edge_points} edge and {b.n_interior} interior points)", highlight=False)
        if loop.conservatism is not None:
            c = loop.conservatism
            console.print(f"  largest box scaling about its centre accepted: Kharitonov "
                      f"{c.kharitonov_scale:.3g}, true box {c.box_scale:.3g}", highlight=False)


def _gain_range(lower: float, upper: float) -> str:
    """The K_dls factors a loop stays stable for: ``0.12 .. 1.9`` ("-" if unstable)."""
    if math.isnan(lower) or math.isnan(upper):
        return "-"
    return f"{lower:.3g} .. {upper:.3g}" if lower > 0.0 else f"< {upper:.3g}"


def render_as_run(console: Console, rows, describe) -> None:
    """`drillctl stability`'s main table: the loops as they run
    (:func:`drillctl.stability.design_scan.as_run`); ``describe`` turns a method token into
    words (the legend under the table)."""
    t = Table(title="attitude loops as they run (the loop that runs: surveys, guidance, "
                    "predictor; the worst point along the run)")
    for c in ("controller", "loop", "analysis", "worst at", "phase margin [deg]",
              "delay margin [min]", "delay margin [ft]", "headroom [ft]", "stable for K_dls x",
              "verdict"):
        t.add_column(escape(c), justify="right" if "[" in c else "left")
    for r in rows:
        t.add_row(r.controller, r.loop, r.method,
                  f"{r.at_inc_deg:.4g} deg, {r.at_rop_ft_per_hr:.4g} ft/hr",
                  fmt_value(r.phase_margin_deg), fmt_value(r.delay_margin_min),
                  fmt_value(r.delay_margin_ft), fmt_value(r.delay_headroom_ft),
                  _gain_range(r.gain_margin_lower, r.gain_margin),
                  "stable" if r.stable else "[bold red]UNSTABLE[/]")
    console.print(t)
    _legend(console, [r.method for r in rows], describe)
    for r in rows:
        if r.stable and r.delay_margin_lower_ft > 0.0:
            console.print(f"{r.controller} {r.loop}: unstable with a sensor offset below "
                          f"{r.delay_margin_lower_ft:.4g} ft as well (the hold of a sampled "
                          "loop)", highlight=False)


def _legend(console: Console, methods, describe) -> None:
    tokens = dict.fromkeys(t for m in methods for t in m.split("+"))
    if tokens:
        console.print("analysis: " + "; ".join(f"{t} = {describe(t)}" for t in tokens),
                      markup=False, highlight=False)


def render_design_scan(console: Console, scan, describe) -> None:
    """The worst margins over a study's design (:func:`drillctl.stability.design_scan.
    scan_design`), the design points they are at, and what the analysis does not cover."""
    if scan.points > 1 and scan.worst:
        t = Table(title=f"over the study's design ({scan.points} points): the least delay "
                        "headroom and where it is, the worst phase and gain margins")
        for c in ("controller", "loop", "stable", "least headroom [ft]", "[min]", "at point",
                  "along its run", "analysis", "phase margin [deg]", "gain margin",
                  "lower gain margin"):
            t.add_column(escape(c), justify="right" if "[" in c or "margin" in c else "left")

        def at(v, k):
            return fmt_value(v) + (f" #{k}" if k >= 0 and v > 0 else "")

        for w in scan.worst:
            t.add_row(w.controller, w.loop, f"{w.stable_points}/{w.points}",
                      fmt_value(w.delay_headroom_ft), fmt_value(w.delay_headroom_min),
                      f"#{w.point_index}",
                      f"{w.at_inc_deg:.4g} deg, {w.at_rop_ft_per_hr:.4g} ft/hr", w.method,
                      at(w.phase_margin_deg, w.phase_margin_point),
                      at(w.gain_margin, w.gain_margin_point),
                      at(w.gain_margin_lower, w.gain_margin_lower_point))
        console.print(t)
        _legend(console, [w.method for w in scan.worst], describe)
        named = {w.point_index: w.design for w in scan.worst}
        for k, values in sorted(named.items()):
            if values:
                console.print(f"#{k}: " + ", ".join(f"{a} = {v}" for a, v in values.items()),
                              markup=False, highlight=False)
    for w in scan.warnings:
        console.print(f"not covered: {w}", markup=False, highlight=False)


def render_domains(console: Console, feet: dict) -> None:
    """The scenario's controller in the time and the depth domain: delay margins in minutes
    and feet (:func:`drillctl.stability.depth.domain_margins`)."""
    t = Table(title="the scenario's controller in both domains (equal at its ROP), "
                    "continuous measurement: delay margins in minutes and feet")
    for c in ("domain", "loop", "delay margin [min]", "delay margin [ft]",
              "phase margin [deg]", "sensor offset [ft]"):
        t.add_column(escape(c), justify="left" if c in ("domain", "loop") else "right")
    for dom in ("time", "depth"):
        row = feet[dom]
        for loop in ("inc", "azi"):
            t.add_row(dom, loop, fmt_value(row[f"{loop}_delay_margin_min"]),
                      fmt_value(row[f"{loop}_delay_margin_ft"]),
                      fmt_value(row[f"{loop}_phase_margin_deg"]),
                      fmt_value(row["sensor_offset_ft"]))
    console.print(t)
    console.print(feet["note"], markup=False, highlight=False)
