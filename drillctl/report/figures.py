"""Report figures (matplotlib, Agg canvas; never a display).

Figures are built with :class:`matplotlib.figure.Figure` and an explicit
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, not with ``pyplot``: the Agg
raster backend is used whatever ``MPLBACKEND`` says, no GUI is touched and no global figure
registry holds on to figures (they are freed like any object).

Every controller has the same colour in every figure (:data:`CONTROLLER_COLORS`).  Angles
are shown in degrees (the database stores radians); every axis carries its unit.
"""

from __future__ import annotations

import base64
import io
import math
from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .labels import CONTROLLER_LABELS, controller_words

__all__ = [
    "CONTROLLER_COLORS",
    "CONTROLLER_LABELS",
    "Envelope",
    "legend_or_note",
    "controller_color",
    "convergence_figure",
    "ecdf_figure",
    "envelope_figure",
    "figure_png_base64",
    "histogram_figure",
    "new_figure",
]

#: Colour of each controller kind, the same in every figure (colour-blind safe pair).
CONTROLLER_COLORS = {"pi": "#0072B2", "qbpi": "#D55E00"}
_OTHER_COLOR = "#555555"
#: Colour of the stability-boundary contours in maps.
BOUNDARY_COLORS = {"converged": "black", "diverged": "#CC0000"}


def controller_color(kind: str) -> str:
    """Colour of a controller kind (grey for an unknown one)."""
    return CONTROLLER_COLORS.get(kind, _OTHER_COLOR)


def new_figure(nrows: int = 1, ncols: int = 1, *, width_in: float = 10.0,
               height_in: float | None = None, **subplot_kw) -> tuple[Figure, np.ndarray]:
    """A Figure on an Agg canvas with a (nrows, ncols) array of axes, constrained layout."""
    height_in = height_in if height_in is not None else 3.4 * nrows
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **subplot_kw)
    return fig, axes


def figure_png_base64(fig: Figure, dpi: int = 110) -> str:
    """The figure as a PNG, base64-encoded (ASCII), for a ``data:image/png`` URI."""
    if fig.canvas is None or not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    buf = io.BytesIO()
    with matplotlib.rc_context({"savefig.dpi": dpi}):
        fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def legend_or_note(ax, **kw) -> None:
    """A legend only when something is labelled (an empty panel says so instead)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)
    elif not ax.has_data():
        ax.text(0.5, 0.5, "no finite values", transform=ax.transAxes, ha="center",
                va="center", color="0.4")


# ----------------------------------------------------------------------------- envelopes


class Envelope:
    """Error time series of one controller's runs on a common time grid.

    Attributes
    ----------
    t_min : ndarray [m]
        Times [min].
    inc_err_deg, azi_err_deg : ndarray [n, m]
        Attitude error r - theta [deg] of n runs (NaN where a run has no sample).
    """

    __slots__ = ("t_min", "inc_err_deg", "azi_err_deg")

    def __init__(self, t_min: np.ndarray, inc_err_deg: np.ndarray, azi_err_deg: np.ndarray):
        self.t_min = np.asarray(t_min, dtype=float)
        self.inc_err_deg = np.asarray(inc_err_deg, dtype=float)
        self.azi_err_deg = np.asarray(azi_err_deg, dtype=float)

    @property
    def n_runs(self) -> int:
        return self.inc_err_deg.shape[0]

    def band(self, which: str, q: Sequence[float] = (5.0, 50.0, 95.0)) -> np.ndarray:
        """Percentiles over runs at each time, shape (len(q), m) [deg]."""
        e = self.inc_err_deg if which == "inc" else self.azi_err_deg
        out = np.full((len(q), e.shape[1]), np.nan)
        have = np.isfinite(e).any(axis=0)
        if have.any():
            out[:, have] = np.nanpercentile(e[:, have], q, axis=0)
        return out


def envelope_figure(envelopes: Mapping[str, Envelope], title: str = "") -> Figure:
    """Median and 5-95 % band of the inclination and azimuth errors, per controller.

    Parameters
    ----------
    envelopes : mapping
        Controller kind -> :class:`Envelope`.
    """
    fig, axes = new_figure(1, 2, width_in=11.0, height_in=4.0)
    names = {"inc": "Inclination error $r_{inc} - \\theta_{inc}$",
             "azi": "Azimuth error $r_{azi} - \\theta_{azi}$"}
    for ax, which in zip(axes[0], ("inc", "azi"), strict=True):
        for kind, env in envelopes.items():
            if env.n_runs == 0:
                continue
            lo, med, hi = env.band(which)
            c = controller_color(kind)
            ax.fill_between(env.t_min, lo, hi, color=c, alpha=0.22, linewidth=0,
                            label=f"{controller_words(kind)} 5–95 %")
            ax.plot(env.t_min, med, color=c, lw=1.8,
                    label=f"{controller_words(kind)} median (n = {env.n_runs})")
        ax.axhline(0.0, color="0.4", lw=0.8, ls=":")
        ax.set_xlabel("time [min]")
        ax.set_ylabel("error [deg]")
        ax.set_title(names[which])
        ax.grid(alpha=0.3)
        legend_or_note(ax, fontsize="small", loc="best")
    if title:
        fig.suptitle(title)
    return fig


# ----------------------------------------------------------------------------- Monte Carlo


def _metric_grid(runs: pd.DataFrame, n_metrics: int):
    """A grid of panels for ``n_metrics`` metrics (3 a row) and the controllers of ``runs``
    in legend order: (fig, axes, kinds)."""
    nc = min(3, n_metrics)
    nr = math.ceil(n_metrics / nc)
    fig, axes = new_figure(nr, nc, width_in=4.2 * nc, height_in=3.0 * nr)
    present = set(pd.unique(runs["controller"]))
    kinds = [k for k in CONTROLLER_COLORS if k in present]
    kinds += sorted(present - set(kinds))
    return fig, axes, kinds


def _finish_grid(fig: Figure, axes, n_metrics: int, title: str) -> Figure:
    """Hide the panels of the grid left without a metric; add the title."""
    for ax in list(axes.flat)[n_metrics:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return fig


def histogram_figure(runs: pd.DataFrame, metrics: Sequence[tuple[str, str]],
                     title: str = "") -> Figure:
    """Histograms of metrics (finite values), controllers overlaid with common bins
    (light fill plus an outline in the controller's colour, so overlaps stay legible).

    Parameters
    ----------
    metrics : sequence of (column, axis label)
    """
    fig, axes, kinds = _metric_grid(runs, len(metrics))
    for ax, (col, label) in zip(axes.flat, metrics, strict=False):
        v = pd.to_numeric(runs[col], errors="coerce").to_numpy(dtype=float)
        fin = v[np.isfinite(v)]
        bins = np.histogram_bin_edges(fin, bins="auto") if fin.size else 10
        if isinstance(bins, np.ndarray) and bins.size > 41:
            bins = np.linspace(bins[0], bins[-1], 41)
        data = {}
        for kind in kinds:
            x = pd.to_numeric(runs.loc[runs["controller"] == kind, col], errors="coerce")
            x = x.to_numpy(dtype=float)
            data[kind] = x[np.isfinite(x)]
        for kind, x in data.items():  # fills first, then outlines (the first kind on top)
            if x.size:
                ax.hist(x, bins=bins, color=controller_color(kind), alpha=0.25,
                        histtype="stepfilled")
        for kind, x in reversed(data.items()):
            if x.size:
                ax.hist(x, bins=bins, color=controller_color(kind), histtype="step",
                        linewidth=1.8, label=f"{controller_words(kind)} (n = {x.size})")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        legend_or_note(ax, fontsize="x-small")
        ax.grid(alpha=0.3)
    return _finish_grid(fig, axes, len(metrics), title)


#: An ECDF of more values than this is drawn through this many of its order statistics.
ECDF_POINTS = 2000


def ecdf_points(x: np.ndarray, n: int, points: int = ECDF_POINTS
                ) -> tuple[np.ndarray, np.ndarray]:
    """The steps of the ECDF of the sorted finite values ``x`` over ``n`` runs: (value,
    share of runs at or below it).  With more than ``points`` values, only the order
    statistics at ``points`` evenly spaced ranks (the first and last included): the curve
    drawn through them is the exact ECDF at those values, and between them it is off by
    less than 1/(``points`` - 1) + 1/``n`` of the share of runs (0.05 % for 2000, below a
    pixel)."""
    k = np.arange(x.size)
    if x.size > points:
        k = np.unique(np.round(np.linspace(0, x.size - 1, points)).astype(np.int64))
    return x[k], (k + 1) / n


def ecdf_figure(runs: pd.DataFrame, metrics: Sequence[tuple[str, str]],
                title: str = "") -> Figure:
    """Empirical CDFs of metrics per controller.  A run with a NaN value (e.g. never
    settled) counts in the denominator, so a curve ending below 1 shows that share; a
    controller with more than :data:`ECDF_POINTS` values is drawn through that many of
    them (:func:`ecdf_points`)."""
    fig, axes, kinds = _metric_grid(runs, len(metrics))
    for ax, (col, label) in zip(axes.flat, metrics, strict=False):
        for kind in kinds:
            x = pd.to_numeric(runs.loc[runs["controller"] == kind, col], errors="coerce")
            x = x.to_numpy(dtype=float)
            n = x.size
            x = np.sort(x[np.isfinite(x)])
            if x.size:
                xs, y = ecdf_points(x, n)
                ax.step(np.r_[xs[0], xs], np.r_[0.0, y], where="post",
                        color=controller_color(kind), lw=1.6,
                        label=f"{controller_words(kind)} ({x.size}/{n} finite)")
        ax.set_xlabel(label)
        ax.set_ylabel("share of runs")
        ax.set_ylim(0, 1.02)
        legend_or_note(ax, fontsize="x-small", loc="best")
        ax.grid(alpha=0.3)
    return _finish_grid(fig, axes, len(metrics), title)


def convergence_figure(prob: pd.DataFrame, title: str = "") -> Figure:
    """Probability of convergence per controller with its confidence interval.

    Parameters
    ----------
    prob : DataFrame
        :func:`drillctl.analysis.convergence_probability` per controller only.
    """
    fig, axes = new_figure(1, 1, width_in=5.0, height_in=3.0)
    ax = axes[0, 0]
    for i, row in enumerate(prob.itertuples(index=False)):
        c = controller_color(row.controller)
        ax.bar(i, row.p_converged, color=c, alpha=0.8, width=0.6)
        ax.errorbar(i, row.p_converged,
                    yerr=[[row.p_converged - row.ci_low], [row.ci_high - row.p_converged]],
                    color="black", capsize=6)
        ax.text(i, min(row.ci_high + 0.03, 1.06), f"{row.converged}/{row.n}", ha="center",
                fontsize="small")
    ax.set_xticks(range(len(prob)), [controller_words(k) for k in prob["controller"]])
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("P(converged) [-]")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title or "Probability of convergence (95 % Wilson interval)")
    return fig
