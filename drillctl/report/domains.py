"""Controller domain and predictor: margins over ROP (or the swept delay), attitude vs depth.

For a study that sweeps ``controller.domain`` (time or depth) or ``controller.predictor``
(none, smith, ...) -- columns of the runs table, named by the dotted key when the design
sweeps them (``controller.domain``) or by the bare name (``domain``) when a runner stores
them so -- :func:`domain_section` draws

* the delay margins in minutes and in feet (``inc/azi_delay_margin_min``,
  ``inc/azi_delay_margin_ft``, stored with every run) against the rate of penetration, one
  line per domain (or predictor) x controller: a loop whose margin in feet is flat over the
  ROP is invariant to it (a depth-domain loop: its delay is the sensor offset, a length).
  When the study holds the ROP and sweeps the delay instead (``tool.delay`` or
  ``tool.sensor_offset``), the margins are drawn against that key.  Each point is the
  median of the runs at that value (the Monte Carlo samples), with 5-95 % bars when there
  are several;
* the attitude against measured depth (time series ``md_ft``) for the study's ROPs on one
  figure, one panel per controller and channel, the ROP in colour and the domain as line
  style: depth-domain curves at different ROPs lie on one another, time-domain ones do not.
"""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..analysis import controller_order
from ..run_status import OK
from . import figures as F
from .context import ReportContext
from .definition import StudyDefinition
from .html import Plot, Section
from .labels import controller_words, display_unit, header, key_words, value_text

__all__ = ["ATTITUDE_MAX_RUNS", "MARGIN_PANELS", "domain_keys", "domain_section",
           "margin_axis", "margin_figure", "margin_points"]

#: Column names of the controller domain and the predictor when the study varies them: the
#: dotted design keys of :func:`drillctl.report.definition.with_design_columns` (the stored
#: ``domain`` and ``predictor`` columns are in every study).
DOMAIN_COLUMNS = {"domain": ("controller.domain",),
                  "predictor": ("controller.predictor",)}
#: (column, row title, axis label) of the margin panels: rows minutes and feet, columns
#: inclination and azimuth.
MARGIN_PANELS = (
    (("inc_delay_margin_min", "Inclination loop", "delay margin [min]"),
     ("azi_delay_margin_min", "Azimuth loop", "delay margin [min]")),
    (("inc_delay_margin_ft", "Inclination loop", "delay margin [ft]"),
     ("azi_delay_margin_ft", "Azimuth loop", "delay margin [ft]")),
)
#: Keys a study may sweep instead of the ROP (the delay itself).
DELAY_KEYS = ("tool.delay", "tool.sensor_offset")
#: At most this many runs in the attitude-vs-depth figure (the first sample of each point).
ATTITUDE_MAX_RUNS = 48
_STYLES = ("-", "--", "-.", ":")
#: Colours of the domain/predictor lines when the study has a single controller.
_COMBO_COLORS = ("#0072B2", "#009E73", "#CC79A7", "#E69F00")
def own_delay(runs: pd.DataFrame, unit: str) -> pd.Series | None:
    """The runs' own delay at t = 0 beside their margins, in the margin's ``unit``: minutes
    (``delay_min``) or feet (``delay_min`` times the ROP at t = 0, tau V_rop: the sensor
    offset for the eq (72) delay); None without the columns."""
    if "delay_min" not in runs or (unit == "ft" and "rop_ft_per_hr" not in runs):
        return None
    tau = pd.to_numeric(runs["delay_min"], errors="coerce")
    return tau if unit == "min" else tau * pd.to_numeric(runs["rop_ft_per_hr"],
                                                         errors="coerce") / 60.0


def domain_keys(runs: pd.DataFrame) -> list[str]:
    """The runs table's domain / predictor columns (those present)."""
    out = []
    for names in DOMAIN_COLUMNS.values():
        col = next((c for c in names if c in runs), None)
        if col is not None:
            out.append(col)
    return out


def margin_axis(runs: pd.DataFrame, defn: StudyDefinition) -> tuple[str, str] | None:
    """(column, unit) the margins are drawn against: the ROP when it varies, else a swept
    delay key; None when neither varies."""
    rop = pd.to_numeric(runs.get("rop_ft_per_hr"), errors="coerce")
    if rop is not None and rop.notna().all() and rop.nunique() > 1:
        return "rop_ft_per_hr", "ft/hr"
    unit = {p.key: p.unit for p in defn.parameters}
    for k in DELAY_KEYS:
        if k in defn.keys("swept") and k in runs and runs[k].nunique() > 1:
            return k, unit.get(k, "")
    return None


def margin_points(runs: pd.DataFrame, x: str, col: str, keys: list[str]) -> pd.DataFrame:
    """Median and 5-95 % of a margin column per group and value of ``x`` (finite margins).

    Returns
    -------
    DataFrame
        ``*keys, controller, x, n, median, p5, p95`` (``x`` under its own name).
    """
    df = runs[[*keys, "controller", x]].copy()
    df["_m"] = pd.to_numeric(runs[col], errors="coerce").where(
        np.isfinite(pd.to_numeric(runs[col], errors="coerce")))
    g = df.dropna(subset=["_m"]).groupby([*keys, "controller", x], sort=True)["_m"]
    out = pd.DataFrame({"n": g.size(), "median": g.median(), "p5": g.quantile(0.05),
                        "p95": g.quantile(0.95)})
    return out.reset_index()


def _combo_words(keys: list[str], combo) -> str:
    """"time domain", "smith predictor", "no predictor" (for the value "none")."""
    return ", ".join(f"no {key_words(k).split(' ')[-1]}" if str(v) == "none" else
                     f"{v} {key_words(k).split(' ')[-1]}"
                     for k, v in zip(keys, combo, strict=True))


def _group_label(key_vals: tuple, keys: list[str]) -> str:
    *vals, kind = key_vals
    parts = _combo_words(keys, vals)
    return controller_words(kind) + (", " + parts if parts else "")


def _style_of(keys: list[str], runs: pd.DataFrame) -> dict:
    """Line style per combination of the domain/predictor values, in design order."""
    if "point_index" in runs:
        runs = runs.sort_values("point_index", kind="stable")
    combos = list(dict.fromkeys(tuple(r) for r in runs[keys].astype(str).to_numpy()))
    return {c: _STYLES[i % len(_STYLES)] for i, c in enumerate(combos)}


def margin_figure(runs: pd.DataFrame, x: str, x_label: str, keys: list[str],
                  x_factor: float = 1.0, title: str = "") -> Figure:
    """Delay margins (rows: minutes, feet; columns: inclination, azimuth) over ``x``, one
    line per domain/predictor x controller (colour: controller; style: domain/predictor)."""
    rows = [r for r in MARGIN_PANELS if all(c in runs for c, _, _ in r)]
    fig, axes = F.new_figure(len(rows), 2, width_in=11.5, height_in=3.3 * len(rows) + 1.0,
                             sharex=True)
    style = _style_of(keys, runs)
    for r, row in enumerate(rows):
        for c, (col, name, ylab) in enumerate(row):
            ax = axes[r, c]
            pts = margin_points(runs, x, col, keys)
            kinds = controller_order(runs)
            groups = sorted(pts.groupby([*keys, "controller"], sort=False),
                            key=lambda g: (list(style).index(tuple(map(str, g[0][:-1]))),
                                           kinds.index(g[0][-1])))
            for key_vals, sub in groups:
                kind = key_vals[-1]
                # the first controller wide, the next narrower on top: coinciding lines
                # (PI and QBPI often share a margin) stay visible
                wide = kinds.index(kind) == 0 and len(kinds) > 1
                xs = sub[x].to_numpy(float) * x_factor
                med = sub["median"].to_numpy(float)
                combo = tuple(map(str, key_vals[:-1]))
                ls = style.get(combo, "-")
                color = (F.controller_color(kind) if len(kinds) > 1 else
                         _COMBO_COLORS[list(style).index(combo) % len(_COMBO_COLORS)])
                ax.plot(xs, med, color=color, ls=ls, marker="o",
                        ms=7 if wide else 3.5, lw=3.2 if wide else 1.4,
                        label=_group_label(key_vals, keys), gid=f"{col}|{key_vals}")
                if int(sub["n"].max()) > 1:
                    err = np.vstack([med - sub["p5"].to_numpy(float),
                                     sub["p95"].to_numpy(float) - med])
                    ax.errorbar(xs, med, yerr=np.clip(err, 0, None), fmt="none", capsize=2,
                                ecolor=color, lw=0.8, alpha=0.7)
            unit = col.rsplit("_", 1)[-1]
            delay = own_delay(runs, unit)
            if delay is not None:
                d = delay.groupby(runs[x]).median()
                ax.plot(d.index.to_numpy(float) * x_factor, d.to_numpy(float), color="0.25",
                        ls=":", lw=1.4, label="the runs' own delay (a loop is stable while "
                                              "it lies below its margin)",
                        gid=f"own-delay-{unit}")
            ax.set_title(f"{name}: delay margin in {ylab.split('[')[1][:-1]}",
                         fontsize="medium")
            ax.set_ylabel(ylab)
            ax.set_ylim(bottom=0.0)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(x_label)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize="small",
               ncols=min(5, max(1, len(labels))), frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def _attitude_runs(runs: pd.DataFrame) -> pd.DataFrame:
    ok = runs[runs["status"].astype(str) == OK]
    if "sample_index" in ok:
        ok = ok[ok["sample_index"] == ok["sample_index"].min()]
    order = "point_index" if "point_index" in ok else "run_id"
    return ok.sort_values(order).head(ATTITUDE_MAX_RUNS)


def attitude_figure(ts: pd.DataFrame, sel: pd.DataFrame, keys: list[str],
                    target_deg: tuple[float, float] | None = None, title: str = "") -> Figure:
    """Inclination and azimuth vs measured depth: one column per domain/predictor, one row
    per controller and channel, one curve per run coloured by its ROP (``rop_ft_per_hr``).

    Curves are drawn widest for the lowest ROP and narrower on top, so curves that coincide
    (a controller invariant to the ROP) stay visible as nested lines.
    """
    kinds = controller_order(sel)
    combos = list(_style_of(keys, sel))
    rows = [(k, ch) for k in kinds for ch in ("inc", "azi")]
    fig, axes = F.new_figure(len(rows), len(combos), width_in=5.6 * len(combos) + 0.6,
                             height_in=2.5 * len(rows) + 1.2, sharex=True,
                             sharey="row")
    rops = sorted(pd.unique(sel["rop_ft_per_hr"].astype(float)))
    cmap = matplotlib.colormaps["viridis"]
    colour = {r: cmap(0.05 + 0.85 * i / max(1, len(rops) - 1)) for i, r in enumerate(rops)}
    width = dict(zip(rops, np.linspace(3.6, 1.0, len(rops)) if len(rops) > 1 else [1.8],
                     strict=True))
    meta = sel.set_index(sel["run_id"].astype(str))
    runs = sorted(ts["run_id"].astype(str).unique(),
                  key=lambda r: float(meta.loc[r, "rop_ft_per_hr"]))
    for rid in runs:
        sub = ts[ts["run_id"].astype(str) == rid]
        row = meta.loc[rid]
        col = combos.index(tuple(str(row[k]) for k in keys))
        rop = float(row["rop_ft_per_hr"])
        for ch in ("inc", "azi"):
            ax = axes[rows.index((row["controller"], ch)), col]
            ax.plot(sub["md_ft"], np.degrees(sub[f"{ch}_rad"]), lw=width[rop],
                    color=colour[rop], gid=f"run-{rid}-{ch}")
    for r, (kind, ch) in enumerate(rows):
        for c, combo in enumerate(combos):
            ax = axes[r, c]
            if target_deg is not None:
                ax.axhline(target_deg[0 if ch == "inc" else 1], color="0.3", ls=":", lw=1.0)
            what = _combo_words(keys, combo)
            name = "inclination" if ch == "inc" else "azimuth"
            ax.set_title(f"{controller_words(kind)}, {what}: {name}",
                         color=F.controller_color(kind), fontsize="medium")
            ax.set_ylabel(f"{name} [deg]")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("measured depth [ft]")
    handles = [Line2D([], [], color=colour[r], lw=width[r], label=f"ROP {r:g} ft/hr")
               for r in rops]
    if target_deg is not None:
        handles.append(Line2D([], [], color="0.3", ls=":", lw=1.0, label="target"))
    fig.legend(handles=handles, loc="outside lower center", fontsize="small",
               ncols=min(7, len(handles)), frameon=False)
    if title:
        fig.suptitle(title)
    return fig


def domain_section(ctx: ReportContext) -> Section | None:
    """The domain / predictor section (None for a study that sweeps neither)."""
    defn = ctx.definition
    keys = domain_keys(ctx.runs(list(dict.fromkeys(n for v in DOMAIN_COLUMNS.values()
                                                    for n in v))))
    if not keys or not ctx.n_runs:
        return None
    cols = ["run_id", "point_index", "sample_index", "controller", "status", "rop_ft_per_hr",
            "delay_min", *keys, *DELAY_KEYS,
            *(c for row in MARGIN_PANELS for c, _, _ in row)]
    runs = ctx.runs(cols)
    figs, paras = [], []
    what = " and ".join(key_words(k) for k in keys)
    axis = margin_axis(runs, defn)
    if axis is not None and all(c in runs for c, _, _ in MARGIN_PANELS[0]):
        x, unit = axis
        shown, f = display_unit(unit)
        name = "ROP" if x == "rop_ft_per_hr" else key_words(x)
        figs.append(Plot(
            margin_figure(runs, x, header(name, shown), keys, f,
                          title=f"Delay margins over {name}, per {what} and controller"),
            caption=f"Stored delay margins (median over the runs at each value; 5–95 % "
                    f"bars when there are several) over {name}."))
        n_inf = int(sum((~np.isfinite(pd.to_numeric(runs[c], errors="coerce"))).sum()
                        for c, _, _ in MARGIN_PANELS[0]))
        paras.append(
            f"Delay margins of every run (the exact delay margin τ* of each loop, in minutes "
            f"and as a length of hole in feet) over {name}, one line per {what} and "
            "controller, with the runs' own delay (delay_min, times the ROP in feet; "
            "dotted): a loop is stable while its delay lies below its margin. A loop whose "
            "margin in feet stays flat over the ROP tolerates the same sensor offset at every "
            "ROP: it is invariant to the ROP. "
            + (f"{n_inf} loop margin(s) without a finite value are not drawn."
               if n_inf else ""))
    sel = _attitude_runs(runs)
    ts = ctx.timeseries(sel["run_id"].tolist()) if len(sel) else None
    if ts is not None and not ts.empty and "md_ft" in ts:
        sel = sel[sel["run_id"].astype(str).isin(set(ts["run_id"].astype(str)))]
        target = None
        if defn.target_inc_rad is not None and defn.plan is None:
            inc, azi = np.unique(defn.target_inc_rad), np.unique(defn.target_azi_rad)
            if inc.size == 1 and azi.size == 1:
                target = (float(np.degrees(inc[0])), float(np.degrees(azi[0])))
        rops = sorted(pd.unique(sel["rop_ft_per_hr"].astype(float)))
        figs.append(Plot(
            attitude_figure(ts, sel, keys, target, title="Attitude over measured depth"),
            caption="Attitude vs measured depth, colour: ROP ("
                    + ", ".join(value_text(r, "ft/hr") for r in rops)
                    + f"), one column per {what}."))
        paras.append(
            f"Attitude against measured depth for {len(sel)} ok run(s) that store a time "
            f"series (the first Monte Carlo sample of each grid point, at most "
            f"{ATTITUDE_MAX_RUNS}): where the formation acts "
            "per foot drilled, a controller invariant to the ROP drills the same attitude "
            "over depth at every ROP, so its curves lie on one another."
            + (" The ROP is the run's stored rop_ft_per_hr (for a schedule, the value the "
               "runs table holds)." if len(rops) == 1 else ""))
    if not figs:
        return None
    return Section(f"Controller {what}", paragraphs=paras, figures=figs)
