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
    console.print(
        f"status: [bold]{summary['status']}[/]   delay: {summary['delay_min']:.4g} min   "
        f"plant gain a: {summary['plant_gain_per_min']:.4g} rad/min   "
        f"saturated share: {summary['metrics']['saturated_share']:.3g}   "
        f"max duty: {summary['max_duty']:.3g}"
    )
    for note in summary.get("notes", []):
        console.print(f"note: {note}", highlight=False)


def default_show_columns(df, default: Sequence[str], design: Sequence[str] = ()) -> list[str]:
    """The narrow default columns of a `runs show` table: ``default[0]`` (the run id), the
    stored columns of the study's design parameters (``design``: ``rop_ft_per_hr`` for
    ``tool.rop``, :func:`drillctl.schema.key_column`), then ``default[1:]``, each once."""
    chosen = [c for c in (default[0], *design, *default[1:]) if c in df.columns]
    return list(dict.fromkeys(chosen))


def render_frame(console: Console, note: Console, df, fmt: str, title: str,
                 limit: int = 0, total: int | None = None) -> None:
    """A frame as a rich table (floats at 4 digits; numbers never folded), CSV with units or
    JSON at full precision (:mod:`drillctl.export`); ``total``: the rows of which ``df``
    holds the first (a table says so), default ``len(df)``."""
    from .export import records, to_csv

    if fmt == "csv":
        sys.stdout.write(to_csv(df))
    elif fmt == "json":
        print_json(records(df))
    elif fmt == "table":
        shown = df if not limit else df.head(limit)
        units = df.attrs.get("units", {})
        heads = []
        for c in df.columns:
            unit = units.get(c)
            heads.append(f"{c} \\[{unit}]" if unit and "." in str(c) else escape(str(c)))
        cells = [[_cell(v) for v in row] for row in shown.itertuples(index=False)]
        _print_table(console, note, title, heads, cells, len(df) if total is None else total)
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
        _print_table(console, note, title, [escape(str(c)) for c in columns],
                     [[_cell(r.get(c)) for c in columns] for r in rows], len(rows))
    else:
        raise SpecError(f"unknown format {fmt!r}; expected table, csv or json", key="--format")


def _print_table(console: Console, note: Console, title: str, heads: list[str],
                 cells: list[list[str]], total: int) -> None:
    """A rich table of some cells (the first of ``total`` rows; a note says how many more)."""
    table = Table(title=f"{title} ({total} rows)")
    # numbers never fold: a column is at least as wide as its widest cell (whole run
    # ids, to copy); long headers fold instead, the longest first, onto two lines at
    # most, as far as the table needs to fit the terminal
    widths = [max((len(r[j]) for r in cells), default=1) for j in range(len(heads))]
    caps = _header_caps(widths, [len(h) for h in heads], console.width)
    for head, width, cap in zip(heads, widths, caps, strict=True):
        table.add_column(head, min_width=width, overflow="fold", max_width=cap)
    for r in cells:
        table.add_row(*r)
    console.print(table)
    if len(cells) < total:
        note.print(f"({total - len(cells)} more rows: --limit 0 shows all, --format csv "
                   "exports)")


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


def render_stability(console: Console, rep) -> None:
    """`drillctl stability`: eq (71), the loop margins, Kharitonov/Routh of the servo loops."""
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
    t = Table(title="attitude loops with the measurement delay (exact margins)")
    for c in ("controller", "loop", "loop gain [1/min]", "crossover [rad/min]",
              "phase margin [deg]", "delay margin [min]", "gain margin",
              "critical sensor offset [ft]", "verdict"):
        t.add_column(escape(c), justify="right" if "[" in c or c == "gain margin" else "left")
    for kind, m in rep.margins.items():
        for name, loop in (("inclination", m.inclination), ("azimuth", m.azimuth)):
            g = m.gains.g_inc_per_min if name == "inclination" else m.gains.g_azi_per_min
            t.add_row(f"{kind}/{m.compensator}", name, fmt_value(float(g)),
                      fmt_value(loop.critical_crossover_rad_per_min),
                      fmt_value(float(np.degrees(loop.phase_margin_rad))),
                      fmt_value(loop.delay_margin_min), fmt_value(loop.gain_margin),
                      fmt_value(m.critical_sensor_offset_ft[name]),
                      "stable" if loop.stable else "[bold red]UNSTABLE[/]")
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


def render_domains(console: Console, feet: dict) -> None:
    """The scenario's controller in the time and the depth domain: delay margins in minutes
    and feet (:func:`drillctl.stability.depth.domain_margins`)."""
    t = Table(title="the scenario's controller in both domains (equal at its ROP): "
                    "delay margins in minutes and feet")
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
