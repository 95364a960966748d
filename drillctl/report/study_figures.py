"""Figures picked by what a study is: the delay-margin map and the Sobol' index bars.

* :func:`delay_margin_map_figure` -- for a study that sweeps the sensor offset against a
  second key: the stored delay margin of each run (the smaller of its two loops' exact
  delay margins tau*, :mod:`drillctl.stability.margins`) as a map, with the analytic
  critical sensor offset ``d_crit = tau* V_rop`` (eq 72, ``tau = d_t / V_rop``) drawn over
  the simulated boundary between runs that stayed bounded and runs that diverged;
* :func:`sobol_bars_figure` -- first-order and total Sobol' indices with their bootstrap
  intervals, one panel per metric, bars per parameter and controller.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..analysis import controller_order
from ..run_status import OK
from .figures import BOUNDARY_COLORS, controller_color, new_figure
from .labels import CONTROLLER_LABELS
from .sweep_figures import boundary_segments, grid_axis

__all__ = ["critical_offsets", "delay_margin_map_figure", "sobol_bars_figure"]

OFFSET_KEY = "tool.sensor_offset"
MARGIN_COLUMNS = ("inc_delay_margin_min", "azi_delay_margin_min")


def critical_offsets(runs: pd.DataFrame, y: str) -> pd.DataFrame:
    """The analytic critical sensor offset per value of ``y`` and controller.

    ``d_crit = min(tau*_inc, tau*_azi) V_rop`` [ft] from the stored delay margins of the runs
    (which do not depend on the sensor offset: the margin is the delay the loop tolerates),
    median over the runs that share the value.

    Returns
    -------
    DataFrame
        Columns ``controller, <y>, delay_margin_min, critical_offset_ft``.
    """
    df = runs[["controller", y, "rop_ft_per_hr", *MARGIN_COLUMNS]].copy()
    df["delay_margin_min"] = df[list(MARGIN_COLUMNS)].min(axis=1)
    df["critical_offset_ft"] = df["delay_margin_min"] * df["rop_ft_per_hr"] / 60.0
    out = df.groupby(["controller", y], sort=True)[["delay_margin_min",
                                                    "critical_offset_ft"]].median()
    return out.reset_index()


#: Cell colours of the outcome map (a delay margin constant over the map).
OUTCOME_COLORS = {"converged": "#4daf4a", "bounded": "#fee08b", "diverged": "#d73027"}
_OUTCOME_WORDS = {"converged": "converged (2 % band)", "bounded": "bounded, not converged",
                  "diverged": "diverged"}


def _outcome(df: pd.DataFrame) -> np.ndarray:
    """0 converged, 1 bounded, 2 diverged per run (``_conv`` absent: 1 for every ok run)."""
    div = df["status"].astype(str).to_numpy() != OK
    conv = df["_conv"].to_numpy(bool) if "_conv" in df else np.zeros(len(df), bool)
    return np.where(div, 2.0, np.where(conv, 0.0, 1.0))


def delay_margin_map_figure(runs: pd.DataFrame, y: str, *, x_label: str, y_label: str,
                            y_factor: float = 1.0, title: str = "") -> Figure:
    """The stored delay margin over sensor offset x ``y``, one panel per controller, with
    the analytic critical sensor offset ``tau* V_rop`` (black line with dots) over what the
    simulated runs did.

    When the margin varies over a controller's panel, the colours are min(tau*_inc,
    tau*_azi) [min] of each cell's runs (median) and the red dashed staircase is the
    simulated boundary (cells where at least half the runs diverged on one side).  When it
    is the same in every run of the controller (the margin does not depend on the swept
    keys: a colour map would be one colour), its cells show the runs' outcome instead
    (converged, bounded, diverged: the most common in the cell), the margin is in the panel
    title, and the black line shows where theory puts the limit.  A key swept at uneven
    steps is drawn as equal cells (:func:`~drillctl.report.sweep_figures.grid_axis`).  The legend
    lists only what is drawn.

    Parameters
    ----------
    runs : DataFrame
        The runs table with ``controller``, ``tool.sensor_offset`` [ft], ``y``,
        ``status``, ``rop_ft_per_hr`` and the delay-margin columns; a boolean ``_conv``
        column (converged runs) for the outcome colours of a study with a target.
    y_factor : float
        Multiplies ``y`` for display (radians to degrees).
    """
    from ..analysis import CONSTANT_RTOL, relative_spread

    kinds = controller_order(runs)
    fig, axes = new_figure(1, len(kinds), width_in=5.4 * len(kinds) + 0.8, height_in=4.6)
    df = runs.copy()
    df[y] = pd.to_numeric(df[y]) * y_factor
    df["_tau"] = df[list(MARGIN_COLUMNS)].min(axis=1)
    df["_div"] = (df["status"].astype(str) != OK).astype(float)
    df["_outcome"] = _outcome(df)
    crit = critical_offsets(df, y)
    fin = df["_tau"].to_numpy(dtype=float)
    fin = fin[np.isfinite(fin)]
    vmax = float(fin.max()) if fin.size else 1.0
    constant = {k: relative_spread(df.loc[df["controller"] == k, "_tau"]) < CONSTANT_RTOL
                for k in kinds}
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d9d9d9")
    outcome_cmap = matplotlib.colors.ListedColormap(list(OUTCOME_COLORS.values()))
    mesh = None
    seen: set[str] = set()
    for ax, kind in zip(axes[0], kinds, strict=True):
        sub = df[df["controller"] == kind]
        value = "_outcome" if constant[kind] else "_tau"
        how = (lambda v: v.round().mode().min()) if constant[kind] else "median"
        z = sub.pivot_table(index=y, columns=OFFSET_KEY, values=value, aggfunc=how)
        xs, xe, x_ticks = grid_axis(z.columns)
        ys, ye, y_ticks = grid_axis(z.index)
        data = np.ma.masked_invalid(z.to_numpy(float))
        for ticks, pos, axis in ((x_ticks, xs, ax.xaxis), (y_ticks, ys, ax.yaxis)):
            if ticks is not None:
                axis.set_ticks(pos, ticks)
        if constant[kind]:
            ax.pcolormesh(xe, ye, data, cmap=outcome_cmap, vmin=-0.5, vmax=2.5,
                          shading="flat")
            seen |= {list(OUTCOME_COLORS)[int(v)] for v in np.unique(data.compressed())}
            tau = float(sub["_tau"].median())
            name = f"{CONTROLLER_LABELS.get(kind, kind)}: τ* = {tau:.3g} min in every run"
        else:
            mesh = ax.pcolormesh(xe, ye, data, cmap=cmap, vmin=0.0, vmax=vmax,
                                 shading="flat")
            name = CONTROLLER_LABELS.get(kind, kind)
            if np.ma.getmaskarray(data).any():
                seen.add("no margin")
            div = sub.pivot_table(index=y, columns=OFFSET_KEY, values="_div", aggfunc="mean")
            div = div.reindex(index=z.index, columns=z.columns).to_numpy(float)
            for (x0, y0), (x1, y1) in boundary_segments(xe, ye, div >= 0.5):
                ax.plot([x0, x1], [y0, y1], color=BOUNDARY_COLORS["diverged"], lw=2.6,
                        ls="--", zorder=4)
                seen.add("boundary")
        c = crit[crit["controller"] == kind]
        # in the axes' positions (a key at uneven steps is drawn as equal cells, where a
        # value between two steps is placed between their cells)
        cx = c["critical_offset_ft"].to_numpy(float) if x_ticks is None else np.interp(
            c["critical_offset_ft"], np.asarray(z.columns, float), xs)
        cy = c[y].to_numpy(float) if y_ticks is None else np.interp(
            c[y], np.asarray(z.index, float), ys)
        ax.plot(np.clip(cx, xe[0], xe[-1]), cy, color="black", marker="o", ms=4, lw=1.8,
                zorder=5, gid=f"critical-{kind}")
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        ax.set_title(name, color=controller_color(kind), fontweight="bold",
                     fontsize="medium")
    handles = [Line2D([], [], color="black", marker="o", ms=4, lw=1.8,
                      label="analytic critical offset τ* V_rop (eq 72)")]
    if "boundary" in seen:
        handles.append(Line2D([], [], color=BOUNDARY_COLORS["diverged"], lw=2.6, ls="--",
                              label="simulated: bounded / diverged boundary"))
    if "no margin" in seen:
        handles.append(Patch(color="#d9d9d9", label="no finite margin"))
    handles += [Patch(color=c, label=f"cell: {_OUTCOME_WORDS[k]}")
                for k, c in OUTCOME_COLORS.items() if k in seen]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(4, len(handles)),
               fontsize="small", frameon=False)
    if mesh is not None:
        cb = fig.colorbar(mesh, ax=list(axes[0]), shrink=0.9)
        cb.set_label("delay margin min(τ*_inc, τ*_azi) [min]")
    if title:
        fig.suptitle(title)
    return fig


def sobol_bars_figure(sob: pd.DataFrame, metrics: Sequence[tuple[str, str]],
                      parameters: Sequence[tuple[str, str]], title: str = "") -> Figure:
    """Bars of S1 (solid) and ST (hatched) per parameter and controller, with the 95 %
    bootstrap intervals as error bars; one panel per metric (2 a row).

    Parameters
    ----------
    sob : DataFrame
        :func:`drillctl.analysis.sobol_sensitivity` (one grid point per controller).
    metrics, parameters : sequence of (key, label)
    """
    nc = 2
    nr = max(1, -(-len(metrics) // nc))
    fig, axes = new_figure(nr, nc, width_in=11.5, height_in=2.9 * nr + 0.8)
    kinds = controller_order(sob)
    nb = 2 * len(kinds)
    w = 0.8 / nb
    x = np.arange(len(parameters))
    for ax, (m, label) in zip(axes.flat, metrics, strict=False):
        ends: list[np.ndarray] = []
        for j, kind in enumerate(kinds):
            sel = sob[(sob["controller"] == kind) & (sob["metric"] == m)]
            sel = sel.set_index("parameter").reindex([p for p, _ in parameters])
            for k, (which, lo, hi, hatch) in enumerate(
                    (("first_order", "first_low", "first_high", None),
                     ("total_order", "total_low", "total_high", "//"))):
                v = sel[which].to_numpy(float)
                err = np.vstack([v - sel[lo].to_numpy(float), sel[hi].to_numpy(float) - v])
                pos = x - 0.4 + w * (2 * j + k + 0.5)
                c = controller_color(kind)
                ax.bar(pos, v, width=w, color=c if hatch is None else "white",
                       edgecolor=c, hatch=hatch, lw=1.2)
                # a percentile-bootstrap interval need not hold the estimate: clip at it
                err = np.clip(np.where(np.isfinite(err), err, 0.0), 0.0, None)
                ax.errorbar(pos, v, yerr=err, fmt="none", ecolor="black", capsize=2, lw=0.9)
                ends += [v - err[0], v + err[1]]
        ax.axhline(0.0, color="0.3", lw=0.7)
        ax.set_xticks(x, [lab for _, lab in parameters], fontsize="small")
        e = np.concatenate(ends) if ends else np.array([0.0])
        e = e[np.isfinite(e)]
        # indices live in [0, 1]; wide intervals are shown up to [-1, 2] and cut there
        ax.set_ylim(max(-1.0, min(-0.1, float(e.min(initial=0.0)) - 0.05)),
                    min(2.0, max(1.1, float(e.max(initial=1.0)) + 0.05)))
        ax.set_ylabel("index [-]")
        ax.set_title(label, fontsize="medium")
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    handles = []
    for kind in kinds:
        c = controller_color(kind)
        lab = CONTROLLER_LABELS.get(kind, kind)
        handles += [Patch(facecolor=c, edgecolor=c, label=f"{lab} S1 (first order)"),
                    Patch(facecolor="white", edgecolor=c, hatch="//",
                          label=f"{lab} ST (total)")]
    handles.append(Line2D([], [], color="black", marker="_", ls="", ms=10,
                          label="95 % bootstrap interval"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles),
               fontsize="small", frameon=False)
    if title:
        fig.suptitle(title)
    return fig
