"""Sweep figures: maps of a metric over two swept keys, lines over one.

:func:`sweep_map_figure` draws a metric's median per grid cell, one panel per controller
(and a row of panels per facet: a value of a key not on the axes), with the boundaries of
the runs' outcome along cell edges (:func:`boundary_segments`); :func:`sweep_line_figure`
draws metrics over one swept key, a line per controller and facet.  A key swept at uneven
steps is drawn as equal cells labelled with its values (:func:`grid_axis`).  Canvas,
colours and legends as in :mod:`drillctl.report.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..analysis import controller_order
from ..run_status import OK
from .figures import BOUNDARY_COLORS, controller_color, legend_or_note, new_figure
from .labels import controller_words

__all__ = ["Facet", "boundary_segments", "cell_edges", "grid_axis", "sweep_line_figure",
           "sweep_map_figure"]


def cell_edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres (midpoints; end cells mirrored)."""
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        w = abs(c[0]) * 0.1 or 0.5
        return np.array([c[0] - w, c[0] + w])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def grid_axis(values) -> tuple[np.ndarray, np.ndarray, list[str] | None]:
    """Where a map draws the values of a swept key: (cell centres, cell edges, tick labels).

    Evenly spaced values are drawn at their values (labels None: the axis' own ticks);
    unevenly spaced ones (a gain swept 1e-5, 5e-5, 1e-4 ...) as equal cells at positions
    0, 1, 2 ... labelled with their values, so no cell is a sliver beside a wide one.
    """
    v = np.asarray(values, dtype=float)
    d = np.diff(v)
    if v.size < 3 or np.ptp(d) <= 1e-6 * np.abs(d).max():
        return v, cell_edges(v), None
    pos = np.arange(v.size, dtype=float)
    return pos, np.arange(v.size + 1) - 0.5, [f"{x:.3g}" for x in v]


def _pivot(df: pd.DataFrame, x: str, y: str, col: str, how: str = "median") -> pd.DataFrame:
    return df.pivot_table(index=y, columns=x, values=col, aggfunc=how, dropna=False)


Facet = tuple[str, np.ndarray]


def _facets(runs: pd.DataFrame, facets: Sequence[Facet] | None) -> list[Facet]:
    return list(facets) if facets else [("", np.ones(len(runs), dtype=bool))]


def sweep_map_figure(
    runs: pd.DataFrame,
    x: str,
    y: str,
    metric: str,
    *,
    x_label: str,
    y_label: str,
    metric_label: str,
    log_color: bool = False,
    log_floor: float | None = None,
    title: str = "",
    facets: Sequence[Facet] | None = None,
    converged_boundary: bool = True,
) -> Figure:
    """Map of a metric over two swept keys, one panel per controller (and facet), with the
    boundaries of the runs' outcome drawn.

    Cells show the median of ``metric`` over the runs at a grid cell (Monte Carlo samples
    and the swept keys not drawn pooled; NaN values left out, +inf counted as "never", so a
    cell whose median is +inf has no finite value); grey cells have no finite value.  The
    black line separates cells where at least half the runs converged from the others
    (``converged_boundary``: a study with a fixed target), the red dashed one cells where
    at least half diverged (:func:`boundary_segments`, along cell edges).  The
    legend lists only what is drawn.

    Parameters
    ----------
    runs : DataFrame
        Needs ``controller``, ``x``, ``y``, ``metric``, ``status`` and, with
        ``converged_boundary``, the boolean ``_converged`` column (added by the caller, see
        :func:`drillctl.analysis.converged_mask`).
    log_color, log_floor : bool, float
        A logarithmic colour scale from ``log_floor`` (the metric's resolution, in the
        metric's unit): smaller positive values are drawn at the floor, exact zeros white.
    facets : sequence of (title, row mask), optional
        One row of panels per facet (the runs of a value of a key not drawn).
    """
    kinds = controller_order(runs)
    rows = _facets(runs, facets)
    fig, axes = new_figure(len(rows), len(kinds), width_in=5.2 * len(kinds) + 0.8,
                           height_in=3.9 * len(rows) + 0.6)
    df = runs.copy()
    df["_metric"] = pd.to_numeric(df[metric], errors="coerce").astype(float)
    df["_diverged"] = (df["status"].astype(str) != OK).astype(float)
    if converged_boundary:
        df["_conv"] = df["_converged"].astype(float)
    vals = df["_metric"].to_numpy()
    fin = vals[np.isfinite(vals)]
    norm = vmin = vmax = None
    if log_color:
        # a floor at the metric's resolution: finite values below it (round-off) are drawn
        # at the floor, exact zeros in their own colour (the colour bar's "under" end)
        floor = log_floor if log_floor is not None else (fin[fin > 0].min() if
                                                         (fin > 0).any() else 1.0)
        top = max(float(fin.max()) if fin.size else floor, floor * 10.0)
        norm = LogNorm(vmin=floor, vmax=top)
        df["_metric"] = np.where(df["_metric"] == 0.0, floor * 1e-3,
                                 np.where(df["_metric"] > 0, np.maximum(df["_metric"], floor),
                                          df["_metric"]))
    elif fin.size:
        vmin, vmax = float(fin.min()), float(fin.max())
        if vmin == vmax:
            vmin, vmax = vmin - 0.5, vmax + 0.5
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d9d9d9", under="#ffffff")
    mesh = None
    handles: dict[str, object] = {}
    bounds = (("_conv", "converged", "-"),) if converged_boundary else ()
    bounds += (("_diverged", "diverged", "--"),)
    for r, (facet, mask) in enumerate(rows):
        for ax, kind in zip(axes[r], kinds, strict=True):
            sub = df[mask & (df["controller"] == kind).to_numpy()]
            z = _pivot(sub, x, y, "_metric")
            z = z.where(np.isfinite(z))  # a median of "never": no finite value
            xs, x_edges, x_ticks = grid_axis(z.columns)
            ys, y_edges, y_ticks = grid_axis(z.index)
            data = np.ma.masked_invalid(z.to_numpy(dtype=float))
            if log_color:
                data = np.ma.masked_where(~(data > 0), data)
                if np.any(data <= floor * 1e-3 * 1.0001):
                    handles["zero"] = Patch(facecolor="#ffffff", edgecolor="0.5",
                                            label="exactly 0")
            if np.isnan(z.to_numpy(dtype=float)).any():
                handles["grey"] = Patch(color="#d9d9d9", label="no finite value")
            mesh = ax.pcolormesh(x_edges, y_edges, data, cmap=cmap, norm=norm,
                                 vmin=None if norm else vmin, vmax=None if norm else vmax,
                                 shading="flat")
            for ticks, pos, axis in ((x_ticks, xs, ax.xaxis), (y_ticks, ys, ax.yaxis)):
                if ticks is not None:
                    axis.set_ticks(pos, ticks)
            for col, key, ls in bounds:
                share = _pivot(sub, x, y, col, "mean").to_numpy(dtype=float)
                segs = boundary_segments(x_edges, y_edges, share >= 0.5)
                for (x0, y0), (x1, y1) in segs:
                    ax.plot([x0, x1], [y0, y1], color=BOUNDARY_COLORS[key], lw=2.4, ls=ls,
                            solid_capstyle="butt", zorder=4)
                if segs:
                    handles[key] = Line2D([], [], color=BOUNDARY_COLORS[key], lw=2.4, ls=ls,
                                          label=f"{key} / not {key} boundary")
            div = _pivot(sub, x, y, "_diverged", "mean")
            yy, xx = np.nonzero(div.to_numpy(dtype=float) >= 0.5)
            if yy.size:
                ax.scatter(xs[xx], ys[yy], marker="x", color=BOUNDARY_COLORS["diverged"],
                           s=36, linewidths=1.5, zorder=5)
                handles["x"] = Line2D([], [], marker="x", ls="",
                                      color=BOUNDARY_COLORS["diverged"],
                                      label="cell: most runs diverged")
            ax.set_xlabel(x_label)
            ax.set_ylabel(y_label)
            ax.set_title(controller_words(kind) + (f", {facet}" if facet else ""),
                         color=controller_color(kind), fontweight="bold")
    if handles:
        fig.legend(handles=list(handles.values()), loc="outside lower center",
                   ncols=len(handles), fontsize="small", frameon=False)
    if mesh is not None:
        floored = log_color and log_floor is not None
        cb = fig.colorbar(mesh, ax=list(axes.flat), shrink=0.9,
                          extend="min" if floored else "neither")
        cb.set_label(metric_label + (f" (floor {floor:.2g})" if floored else ""))
    if title:
        fig.suptitle(title)
    return fig


def boundary_segments(x_edges: np.ndarray, y_edges: np.ndarray,
                      inside: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """Cell edges separating ``inside`` cells from outside ones on a rectilinear grid.

    Parameters
    ----------
    x_edges, y_edges : ndarray [nx + 1], [ny + 1]
    inside : ndarray of bool [ny, nx]
        Class of each cell (row = y index); cells with NaN data count as outside.

    Returns
    -------
    list of ((x0, y0), (x1, y1))
        One segment per shared edge whose two cells differ (a staircase boundary that
        follows the grid: no interpolation between grid points is implied).
    """
    a = np.asarray(inside, dtype=bool)
    segs = []
    ny, nx = a.shape
    for j in range(ny):
        for i in range(nx - 1):
            if a[j, i] != a[j, i + 1]:
                segs.append(((x_edges[i + 1], y_edges[j]), (x_edges[i + 1], y_edges[j + 1])))
    for j in range(ny - 1):
        for i in range(nx):
            if a[j, i] != a[j + 1, i]:
                segs.append(((x_edges[i], y_edges[j + 1]), (x_edges[i + 1], y_edges[j + 1])))
    return segs


def sweep_line_figure(
    runs: pd.DataFrame,
    x: str,
    metrics: Sequence[tuple[str, str]],
    *,
    x_label: str,
    title: str = "",
    facets: Sequence[Facet] | None = None,
    log_metrics: Sequence[str] = (),
) -> Figure:
    """Metrics over one swept key, a line per controller (and facet: line style), the
    median over the runs at each value with the 5-95 % range as error bars when several
    runs share a value; values where most runs diverged get an open red ring.

    Parameters
    ----------
    metrics : sequence of (column, axis label)
    facets : sequence of (label, row mask), optional
        Groups drawn as their own lines (a value of a key not on the axis).
    log_metrics : sequence of str
        Metrics drawn on a logarithmic axis (values spanning decades, e.g. final errors).
    """
    n = len(metrics)
    nc = min(n, 3)
    nr = -(-n // nc)
    fig, axes = new_figure(nr, nc, width_in=min(5.0 * nc, 15.0), height_in=3.5 * nr + 0.5)
    kinds = controller_order(runs)
    groups = _facets(runs, facets)
    for ax, (col, label) in zip(axes.flat, metrics, strict=False):
        for j, (facet, mask) in enumerate(groups):
            for kind in kinds:
                sub = runs[mask & (runs["controller"] == kind).to_numpy()]
                if not len(sub):
                    continue
                g = sub.groupby(x)
                xs = np.asarray(list(g.groups), dtype=float)
                # +inf ("never": a run that never settled) is not drawn; a median that is
                # +inf leaves the point out
                med, lo, hi = (np.where(np.isfinite(v), v, np.nan) for v in (
                    g[col].median().to_numpy(dtype=float),
                    g[col].quantile(0.05).to_numpy(dtype=float),
                    g[col].quantile(0.95).to_numpy(dtype=float)))
                div = g["status"].apply(lambda s: float((s.astype(str) != OK).mean()))
                c = controller_color(kind)
                first = kind == kinds[0] and len(kinds) > 1  # wider, below: stays visible
                lab = controller_words(kind) + (f", {facet}" if facet else "")
                err = np.nan_to_num(np.clip([med - lo, hi - med], 0, None))
                ax.errorbar(xs, med, yerr=err, color=c,
                            marker="o", capsize=3, lw=3.2 if first else 1.5,
                            ms=7 if first else 5, zorder=2 if first else 3, label=lab,
                            ls=("-", "--", "-.", ":")[j % 4], gid=f"{col}|{kind}|{facet}")
                bad = div.to_numpy() >= 0.5
                if bad.any():
                    ax.plot(xs[bad], np.nan_to_num(med[bad]), ls="", marker="o", ms=11,
                            mfc="none", mec=BOUNDARY_COLORS["diverged"], mew=1.6)
        if col in log_metrics and ax.has_data():
            ax.set_yscale("log")
        ax.set_xlabel(x_label)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if not ax.has_data():
            legend_or_note(ax)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if any(ln.get_markeredgecolor() == BOUNDARY_COLORS["diverged"]
           for ax in axes.flat for ln in ax.get_lines()):
        handles.append(Line2D([], [], ls="", marker="o", ms=10, mfc="none",
                              mec=BOUNDARY_COLORS["diverged"]))
        labels.append("most runs at this value diverged")
    if handles:  # one legend below the panels: it covers no curve
        fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 4),
                   fontsize="small", frameon=False)
    if title:
        fig.suptitle(title)
    return fig


