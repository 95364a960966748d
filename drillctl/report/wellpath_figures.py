"""Where the hole went, drawn the way a driller shows it: plan vs drilled, offsets, DLS.

The figures of a :class:`~drillctl.report.wellpath.WellPathData` (a plan study's stored
positions) are

* plan vs drilled in vertical section (the horizontal displacement along the plan's final
  azimuth, :func:`~drillctl.report.wellpath.vertical_section_ft`, against TVD increasing
  downward) and in plan view
  (east vs north), at true scale: the plan's measured depth ticked along it, its landmarks
  (kick-off point, end of build, turns: :mod:`drillctl.wellpath.landmarks`) labelled, the
  survey stations of the drilled path marked;
* the offset from the plan over measured depth, high/low and left/right of it
  (:mod:`drillctl.wellpath.offsets`: the toolface frame of the plan at the nearest point),
  and the two together in the plane normal to the plan (the travelling-cylinder view,
  looking down the plan), where deviations of a few feet are visible that the true-scale
  views of a few thousand feet cannot show;
* the distance from the bit to the plan over measured depth (with the tolerance of
  ``[criteria]`` when the study has one);
* the ECDF of the runs' largest and final distance to the plan per controller (runs table);
* the dogleg severity along the hole over :data:`COURSE_FT` courses, by minimum curvature
  (:mod:`drillctl.wellpath.mincurve`) over the recorded attitude, against the plan's own.

Every depth axis marks the plan's landmarks.  A small study (every controller fewer than
:data:`~drillctl.report.responses.SMALL_GRID_RUNS` runs) gets one curve per ok run; a
larger one the median and the 5-95 % band per controller over its ok runs, on a common
measured-depth grid every :data:`GRID_STEP_FT` and only down to the depth at least half of
a controller's runs reach.  In the two position views the band is taken across the median
path (the offsets of the runs from the median path along its normal in the plane of the
view): a band in one coordinate alone would be thin where the path runs along that
coordinate.  The plan is drawn resampled every :data:`GRID_STEP_FT` by
:func:`drillctl.wellpath.plan.resample`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..analysis import controller_order
from . import figures as F
from .labels import controller_words
from .wellpath import COURSE_FT, GRID_STEP_FT, MIN_SHARE, WellPathData

__all__ = ["depth_figure", "md_tick_step", "offset_figure", "position_figure",
           "vertical_exaggeration"]

PLAN_COLOR = "black"
#: The vertical section is drawn with its TVD exaggerated when the TVD it spans is below
#: this share of its horizontal span (a near-horizontal hole, whose ups and downs of a few
#: feet vanish at true scale over thousands of feet of lateral).
EXAGGERATE_BELOW = 0.25
#: Measured-depth tick steps along the plan [ft]: the smallest giving at most 8 ticks.
_TICK_STEPS_FT = (50.0, 100.0, 200.0, 250.0, 500.0, 1000.0, 2000.0, 5000.0)


def vertical_exaggeration(vs_ft, tvd_ft) -> float:
    """The factor the vertical section's TVD is stretched by: 1 (true scale) unless the TVD
    span is below :data:`EXAGGERATE_BELOW` of the horizontal span, then the factor that
    makes the two spans equal, rounded down to 2, 5 or 10 times a power of ten."""
    v, t = np.asarray(vs_ft, float), np.asarray(tvd_ft, float)
    h, d = float(np.ptp(v)) if v.size else 0.0, float(np.ptp(t)) if t.size else 0.0
    if h <= 0.0 or d >= EXAGGERATE_BELOW * h:
        return 1.0
    want = h / max(d, 1e-9 * h)
    decade = 10.0 ** np.floor(np.log10(want))
    return float(max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= want))


def md_tick_step(lo_ft: float, hi_ft: float, most: int = 8) -> float:
    """The measured-depth tick step along the plan: the smallest of
    :data:`_TICK_STEPS_FT` giving at most ``most`` ticks between two depths."""
    span = max(hi_ft - lo_ft, 1.0)
    return next((s for s in _TICK_STEPS_FT if span / s <= most), _TICK_STEPS_FT[-1])


# ----------------------------------------------------------------------------- envelopes


def _gridded(frame: pd.DataFrame, cols: tuple[str, ...], kind: str
             ) -> tuple[np.ndarray, list[np.ndarray]]:
    """The runs of one controller on a common depth grid: (grid [m], [n_runs, m] per col);
    NaN outside a run's depths; grid cut where fewer than MIN_SHARE of the runs reach."""
    sub = frame[frame["controller"] == kind]
    groups = [g for _, g in sub.groupby("run_id", sort=False)]
    lo = min(float(g["md_ft"].min()) for g in groups)
    hi = max(float(g["md_ft"].max()) for g in groups)
    grid = np.arange(np.ceil(lo / GRID_STEP_FT), np.floor(hi / GRID_STEP_FT) + 1) * GRID_STEP_FT
    out = [np.full((len(groups), grid.size), np.nan) for _ in cols]
    for i, g in enumerate(groups):
        md = g["md_ft"].to_numpy(dtype=float)
        inside = (grid >= md[0]) & (grid <= md[-1])
        for arr, c in zip(out, cols, strict=True):
            arr[i, inside] = np.interp(grid[inside], md, g[c].to_numpy(dtype=float))
    reach = np.isfinite(out[0]).sum(axis=0) >= max(1.0, MIN_SHARE * len(groups))
    return grid[reach], [a[:, reach] for a in out]


def _band_1d(ax, frame: pd.DataFrame, y: str, kind: str, x: str = "md_ft") -> None:
    grid, (v,) = _gridded(frame, (y,), kind)
    if not grid.size:
        return
    q = np.nanpercentile(v, (5.0, 50.0, 95.0), axis=0)
    c = F.controller_color(kind)
    lab = controller_words(kind)
    ax.fill_between(grid, q[0], q[2], color=c, alpha=0.22, lw=0, label=f"{lab} 5–95 %")
    ax.plot(grid, q[1], color=c, lw=1.8, label=f"{lab} median (n = {v.shape[0]})",
            gid=f"median-{kind}")


def _median_path(frame: pd.DataFrame, x: str, y: str, kind: str):
    grid, (xs, ys) = _gridded(frame, (x, y), kind)
    return grid, xs, ys, np.nanmedian(xs, axis=0), np.nanmedian(ys, axis=0)


def _band_2d(ax, frame: pd.DataFrame, x: str, y: str, kind: str) -> None:
    """Median path and the 5-95 % band of the runs' offsets across it (along its normal)."""
    grid, xs, ys, mx, my = _median_path(frame, x, y, kind)
    if grid.size < 2:
        return
    tx, ty = np.gradient(mx), np.gradient(my)
    n = np.hypot(tx, ty)
    n[n == 0.0] = 1.0
    nx, ny = -ty / n, tx / n
    d = (xs - mx) * nx + (ys - my) * ny
    lo, hi = np.nanpercentile(d, (5.0, 95.0), axis=0)
    c = F.controller_color(kind)
    lab = controller_words(kind)
    ax.fill(np.r_[mx + lo * nx, (mx + hi * nx)[::-1]], np.r_[my + lo * ny, (my + hi * ny)[::-1]],
            color=c, alpha=0.25, lw=0, label=f"{lab} 5–95 % across the path")
    ax.plot(mx, my, color=c, lw=1.6, label=f"{lab} median (n = {xs.shape[0]})",
            gid=f"median-{kind}")


def _per_run(ax, data: WellPathData, frame: pd.DataFrame, x: str, y: str) -> None:
    # the first controller drawn wide, the next ones narrower on top: coinciding paths
    # (PI and QBPI a few feet apart on a plot of a thousand) stay visible
    for j, kind in enumerate(controller_order(frame)):
        runs = list(dict.fromkeys(frame.loc[frame["controller"] == kind, "run_id"]))
        for i, rid in enumerate(runs):
            sub = frame[frame["run_id"] == rid]
            ax.plot(sub[x], sub[y], color=F.controller_color(kind), lw=max(3.2 - 1.6 * j, 1.0),
                    ls=("-", "--", "-.", ":")[i % 4], label=data.labels.get(rid, rid),
                    gid=f"run-{rid}")


def _draw(ax, data: WellPathData, frame: pd.DataFrame, x: str, y: str, two_d: bool) -> None:
    if data.per_run:
        _per_run(ax, data, frame, x, y)
        return
    for kind in controller_order(frame):
        (_band_2d(ax, frame, x, y, kind) if two_d else _band_1d(ax, frame, y, kind))


def _draw_stations(ax, data: WellPathData, x: str, y: str) -> bool:
    """Survey stations on the drilled paths (per run) or on the median paths (envelopes),
    at the depths of the first run of each controller; True when any is drawn."""
    st = data.stations
    if st.empty:
        return False
    for kind in controller_order(st):
        sub = st[st["controller"] == kind]
        c = F.controller_color(kind)
        if data.per_run:
            px, py = sub[x].to_numpy(float), sub[y].to_numpy(float)
        else:
            first = sub[sub["run_id"] == sub["run_id"].iloc[0]]
            grid, _, _, mx, my = _median_path(data.tracks, x, y, kind)
            if grid.size < 2:
                continue
            at = first["md_ft"].to_numpy(float)
            at = at[(at >= grid[0]) & (at <= grid[-1])]
            px, py = np.interp(at, grid, mx), np.interp(at, grid, my)
        ax.plot(px, py, ls="", marker="o", ms=3.2, mfc="white", mec=c, mew=1.0, zorder=6,
                gid=f"stations-{kind}")
    return True


def _station_handle() -> Line2D:
    return Line2D([], [], ls="", marker="o", ms=4, mfc="white", mec="0.3",
                  label="survey stations (where the sensor measured)")


def _plan_marks(ax, data: WellPathData, x: str, y: str) -> None:
    """The plan's MD ticks (labelled) and landmarks (labelled) along the plan line."""
    md = data.plan["md_ft"]
    if md.size < 2:
        return
    step = md_tick_step(float(md[0]), float(md[-1]))
    ticks = np.arange(np.ceil(md[0] / step), np.floor(md[-1] / step) + 1) * step
    px, py = np.interp(ticks, md, data.plan[x]), np.interp(ticks, md, data.plan[y])
    ax.plot(px, py, ls="", marker="|", ms=9, mew=1.4, color=PLAN_COLOR, zorder=6,
            gid="plan-md-ticks")
    at_mark = {round(lm.md_ft) for lm in data.landmarks}
    for t, a, b in zip(ticks, px, py, strict=True):
        if round(t) in at_mark:
            continue  # the landmark's label says its depth
        ax.annotate(f"{t:.0f}", (a, b), xytext=(5, 3), textcoords="offset points",
                    fontsize="x-small", color="0.35")
    for lm in data.landmarks:
        a = float(np.interp(lm.md_ft, md, data.plan[x]))
        b = float(np.interp(lm.md_ft, md, data.plan[y]))
        ax.plot([a], [b], ls="", marker="D", ms=5, color=PLAN_COLOR, zorder=7)
        ax.annotate(f"{lm.short} {lm.md_ft:.0f} ft", (a, b), xytext=(-6, -3),
                    textcoords="offset points", ha="right", va="top", fontsize="x-small",
                    fontweight="bold", gid=f"landmark-{lm.short}")


def _landmark_lines(ax, data: WellPathData, label: bool = True) -> None:
    lo, hi = data.md_drawn_ft
    for lm in (m for m in data.landmarks if lo <= m.md_ft <= hi):
        ax.axvline(lm.md_ft, color="0.45", ls=":", lw=1.0, zorder=1)
        if label:
            ax.annotate(lm.short, (lm.md_ft, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -2), textcoords="offset points", ha="left", va="top",
                        fontsize="x-small", color="0.3")


def _legend_below(fig: Figure, axes, extra: list[Line2D]) -> None:
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    handles += extra
    labels += [h.get_label() for h in extra]
    fig.legend(handles, labels, loc="outside lower center", fontsize="small",
               ncols=min(3, len(labels)), frameon=False)


def _plan_handle(what: str = "plan") -> Line2D:
    return Line2D([], [], color=PLAN_COLOR, lw=1.4, ls="--", label=what)


def _landmark_handle() -> Line2D:
    return Line2D([], [], ls="", marker="D", ms=5, color=PLAN_COLOR,
                  label="plan landmarks (KOP kick-off, EOB end of build, SOT/EOT turn)")


def position_figure(data: WellPathData, title: str = "") -> Figure:
    """Vertical section (VS vs TVD, TVD down) and plan view (east vs north), true scale;
    the plan's MD ticked and its landmarks labelled, survey stations marked."""
    fig, axes = F.new_figure(1, 2, width_in=11.5, height_in=6.0)
    vs_deg = np.degrees(data.vs_azi_rad) % 360.0
    vex = vertical_exaggeration(np.r_[data.tracks["vs_ft"], data.plan["vs_ft"]],
                                np.r_[data.tracks["tvd_ft"], data.plan["tvd_ft"]])
    views = (("vs_ft", "tvd_ft", f"vertical section along {vs_deg:.0f}° [ft]", "TVD [ft]",
              "Vertical section (" + ("true scale" if vex == 1.0 else
                                      f"vertical exaggeration x{vex:g}") + ")"),
             ("east_ft", "north_ft", "east [ft]", "north [ft]", "Plan view (true scale)"))
    stations = False
    for ax, (x, y, xl, yl, name) in zip(axes[0], views, strict=True):
        _draw(ax, data, data.tracks, x, y, two_d=True)
        ax.plot(data.plan[x], data.plan[y], color=PLAN_COLOR, lw=1.4, ls="--", gid="plan",
                zorder=5)
        stations = _draw_stations(ax, data, x, y) or stations
        _plan_marks(ax, data, x, y)
        ax.set_aspect(1.0 / vex if y == "tvd_ft" else 1.0, adjustable="datalim")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(name, fontsize="medium")
        ax.grid(alpha=0.3)
    axes[0, 0].invert_yaxis()
    extra = [_plan_handle("plan (MD ticked in ft)")]
    if data.landmarks:
        extra.append(_landmark_handle())
    if stations:
        extra.append(_station_handle())
    _legend_below(fig, axes[0], extra)
    if title:
        fig.suptitle(title)
    return fig


def offset_figure(data: WellPathData, title: str = "") -> Figure:
    """The offset from the plan: high/low and left/right over measured depth, and the two in
    the plane normal to the plan (looking down the hole: right to the right, high up)."""
    fig = Figure(figsize=(11.5, 7.2), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3)
    ax_hs = fig.add_subplot(grid[0, :2])
    ax_rt = fig.add_subplot(grid[1, :2], sharex=ax_hs)
    ax_x = fig.add_subplot(grid[:, 2])
    for ax, y, name in ((ax_hs, "high_ft", "high (+) / low (−) of the plan [ft]"),
                        (ax_rt, "right_ft", "right (+) / left (−) of the plan [ft]")):
        _draw(ax, data, data.tracks, "md_ft", y, two_d=False)
        ax.axhline(0.0, color=PLAN_COLOR, lw=1.2, ls="--", zorder=5)
        if data.tolerance_ft is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * data.tolerance_ft, color="#CC0000", lw=1.2, ls="-.")
        _landmark_lines(ax, data, label=ax is ax_hs)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.set_xlim(*data.md_drawn_ft)
    ax_rt.set_xlabel("measured depth [ft]")
    ax_hs.set_title("Offset from the plan over measured depth", fontsize="medium")
    # looking down the plan: each run's offset path in the plane normal to the plan
    if data.per_run:
        _per_run(ax_x, data, data.tracks, "right_ft", "high_ft")
    else:
        for kind in controller_order(data.tracks):
            _band_path(ax_x, data, kind)
    ax_x.axhline(0.0, color="0.6", lw=0.8)
    ax_x.axvline(0.0, color="0.6", lw=0.8)
    ax_x.plot([0.0], [0.0], marker="+", ms=14, mew=2, color=PLAN_COLOR, zorder=6,
              gid="plan-axis")
    if data.tolerance_ft is not None:
        th = np.linspace(0, 2 * np.pi, 200)
        ax_x.plot(data.tolerance_ft * np.cos(th), data.tolerance_ft * np.sin(th),
                  color="#CC0000", ls="-.", lw=1.2)
    ax_x.set_aspect("equal", adjustable="datalim")
    ax_x.set_xlabel("right (+) / left (−) [ft]")
    ax_x.set_ylabel("high (+) / low (−) [ft]")
    ax_x.set_title("Looking down the plan (+: the plan)", fontsize="medium")
    ax_x.grid(alpha=0.3)
    extra = [_plan_handle("plan")]
    if data.tolerance_ft is not None:
        extra.append(Line2D([], [], color="#CC0000", ls="-.", lw=1.2,
                            label=f"tolerance {data.tolerance_ft:g} ft ([criteria])"))
    _legend_below(fig, [ax_hs, ax_x], extra)
    if title:
        fig.suptitle(title)
    return fig


def _band_path(ax, data: WellPathData, kind: str) -> None:
    """Envelopes looking down the plan: the median offset path and each run's final
    offset."""
    frame = data.tracks
    grid, (hs, rt) = _gridded(frame, ("high_ft", "right_ft"), kind)
    c = F.controller_color(kind)
    lab = controller_words(kind)
    if grid.size:
        ax.plot(np.nanmedian(rt, axis=0), np.nanmedian(hs, axis=0), color=c, lw=1.8,
                label=f"{lab} median (n = {hs.shape[0]})", gid=f"median-path-{kind}")
    last = frame[frame["controller"] == kind].groupby("run_id").tail(1)
    ax.plot(last["right_ft"], last["high_ft"], ls="", marker=".", ms=4, color=c, alpha=0.6,
            label=f"{lab}: each run's final offset", gid=f"final-{kind}")


def depth_figure(data: WellPathData, which: str, title: str = "") -> Figure:
    """Distance to the plan (``which = "distance"``, with the tolerance of ``[criteria]``)
    or DLS along the hole (``"dls"``, with the plan's own DLS) over measured depth; the
    plan's landmarks marked."""
    fig, axes = F.new_figure(1, 1, width_in=11.0, height_in=4.2)
    ax = axes[0, 0]
    if which == "distance":
        frame, y, ylab = data.tracks, "plan_distance_ft", "distance to the plan [ft]"
        extra = []
        if data.tolerance_ft is not None:
            ax.axhline(data.tolerance_ft, color="#CC0000", ls="-.", lw=1.2)
            extra.append(Line2D([], [], color="#CC0000", ls="-.", lw=1.2,
                                label=f"tolerance {data.tolerance_ft:g} ft ([criteria])"))
    else:
        frame, y = data.dls, "dls_deg_per_100ft"
        ylab = f"DLS over {COURSE_FT:.0f} ft [deg/100ft]"
        ax.plot(data.plan["md_ft"], data.plan["dls_deg_per_100ft"], color=PLAN_COLOR, lw=1.4,
                ls="--", drawstyle="steps-post", gid="plan", zorder=5)
        extra = [_plan_handle("plan (its own DLS, course by course)")]
    _draw(ax, data, frame, "md_ft", y, two_d=False)
    _landmark_lines(ax, data)
    ax.set_xlabel("measured depth [ft]")
    ax.set_ylabel(ylab)
    ax.set_ylim(bottom=0.0)
    ax.set_xlim(*data.md_drawn_ft)
    ax.grid(alpha=0.3)
    _legend_below(fig, axes[0], extra)
    if title:
        fig.suptitle(title)
    return fig
