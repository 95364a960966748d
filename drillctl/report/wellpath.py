"""Where the hole went: the stored positions of a plan study's runs, ready to draw.

:func:`read_wellpath` reads, for a study whose runs follow a well plan (``[plan]``,
:mod:`drillctl.wellpath.plan`) and store their positions (time series ``md_ft, tvd_ft,
north_ft, east_ft`` and ``plan_distance_ft``), a fixed sample of its ok runs
(:meth:`ReportContext.sample`) into a :class:`WellPathData`: the tracks with their vertical
section and their offsets from the plan (high/low, left/right:
:mod:`drillctl.wellpath.offsets`), the DLS along the hole over :data:`COURSE_FT` courses
(:func:`dls_along_hole`, minimum curvature over the recorded attitude), the plan resampled
over the drilled depths, its landmarks (:mod:`drillctl.wellpath.landmarks`), the survey
stations the runs took, and the tolerance of ``[criteria]`` when a study has one.  The
figures are in :mod:`drillctl.report.wellpath_figures`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..wellpath import mincurve as mc
from ..wellpath import plan as wp
from ..wellpath.landmarks import Landmark, landmarks
from ..wellpath.metrics import RUN_COURSE_FT
from ..wellpath.offsets import plan_offsets
from ..wellpath.survey import station_depths
from .context import ReportContext
from .responses import MAX_ENVELOPE_RUNS, SMALL_GRID_RUNS, run_labels

__all__ = ["COURSE_FT", "GRID_STEP_FT", "MIN_SHARE", "RUN_COLUMNS", "WellPathData",
           "dls_along_hole", "read_wellpath", "vertical_section_ft"]

#: Course length [ft] of the DLS along the hole: that of the runs' ``max_dls_deg_per_100ft``.
COURSE_FT = RUN_COURSE_FT
#: Spacing [ft] of the common measured-depth grid of the envelopes and of the drawn plan.
GRID_STEP_FT = 10.0
#: Depths that fewer than this share of a controller's runs reach are not drawn as a band.
MIN_SHARE = 0.5
_TS_COLUMNS = ("md_ft", "tvd_ft", "north_ft", "east_ft")
#: Per-run well-path columns shown for a small study.
RUN_COLUMNS = ("max_plan_distance_ft", "final_plan_distance_ft", "max_dls_deg_per_100ft",
               "unwanted_curvature_deg", "unwanted_curvature_pct_of_plan")


@dataclass(frozen=True)
class WellPathData:
    """Stored positions of the runs to draw, and the plan over the drilled depths.

    Attributes
    ----------
    tracks : DataFrame
        Long format, the time series as stored: ``run_id, controller, md_ft, tvd_ft,
        north_ft, east_ft, vs_ft, plan_distance_ft`` (``vs_ft`` from north and east) and the
        offsets from the plan ``high_ft, right_ft`` (:func:`drillctl.wellpath.offsets.
        plan_offsets`).
    dls : DataFrame
        ``run_id, controller, md_ft, dls_deg_per_100ft``: DLS of the course of
        :data:`COURSE_FT` ending at each recorded depth (:func:`dls_along_hole`).
    plan : dict
        :func:`drillctl.wellpath.plan.resample` of the plan, cut to the drilled depths,
        with ``vs_ft`` added.
    vs_azi_rad : float
        Azimuth of the vertical section.
    per_run : bool
    labels : dict
        run_id -> legend label (per-run figures).
    n_left_out : int
        Runs not drawn (status not ok).
    md_drawn_ft : (float, float)
        Measured depths the curves span (a band ends where half the runs end).
    landmarks : tuple of Landmark
        The plan's landmarks in the depths drawn.
    stations : DataFrame
        The survey stations of the runs drawn (empty without ``[survey]``): ``run_id,
        controller, md_ft, tvd_ft, north_ft, east_ft, vs_ft``, one row per station the
        sensor passed.
    tolerance_ft : float or None
        The largest distance to the plan ``[criteria]`` accepts (None: no criteria).
    """

    tracks: pd.DataFrame
    dls: pd.DataFrame
    plan: dict
    vs_azi_rad: float
    per_run: bool
    labels: dict
    n_left_out: int
    md_drawn_ft: tuple[float, float] = (0.0, 0.0)
    landmarks: tuple[Landmark, ...] = ()
    stations: pd.DataFrame = field(default_factory=pd.DataFrame)
    tolerance_ft: float | None = None


def vertical_section_ft(north_ft, east_ft, azi_rad: float) -> np.ndarray:
    """Vertical section [ft]: the horizontal displacement from the origin projected on the
    azimuth ``azi_rad``, ``VS = N cos(azi) + E sin(azi)``."""
    return np.asarray(north_ft) * np.cos(azi_rad) + np.asarray(east_ft) * np.sin(azi_rad)


def dls_along_hole(md_ft, inc_rad, azi_rad, course_ft: float = COURSE_FT
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Dogleg severity [deg/100 ft] of the course of ``course_ft`` ending at each station.

    The attitude ``course_ft`` back is interpolated on the minimum-curvature arcs between
    the recorded stations (:func:`drillctl.wellpath.mincurve.interpolate`); the dogleg
    between it and the station's attitude over ``course_ft`` is the DLS.  Stations less
    than ``course_ft`` below the first are left out; repeated depths (a stopped bit) are
    dropped.

    Returns
    -------
    md_ft, dls_deg_per_100ft : ndarray
        Depth at the end of each course, and its DLS.
    """
    md = np.asarray(md_ft, dtype=float)
    keep = np.r_[True, np.diff(md) > 0.0]
    md, inc, azi = md[keep], np.asarray(inc_rad, float)[keep], np.asarray(azi_rad, float)[keep]
    end = md >= md[0] + course_ft if md.size else md.astype(bool)
    if md.size < 2 or not end.any():
        return np.array([]), np.array([])
    pos, _ = mc.positions(md, inc, azi)
    i0, a0, _ = mc.interpolate(md[end] - course_ft, md, inc, azi, pos)
    beta = mc.dogleg(i0, a0, inc[end], azi[end])
    return md[end], mc.dls_deg_per_100ft(beta / course_ft)


def _stations(sel: pd.DataFrame, tracks: pd.DataFrame) -> pd.DataFrame:
    """Survey stations of the runs drawn: every ``survey_interval_ft`` from the run's start
    depth that its sensor (``tool_sensor_offset_ft`` behind the bit) passed, at the run's
    recorded position there (linear between records)."""
    if "survey_interval_ft" not in sel:
        return pd.DataFrame()
    parts = []
    meta = sel.set_index(sel["run_id"].astype(str))
    for rid, sub in tracks.groupby("run_id", sort=False):
        interval = float(meta.loc[rid, "survey_interval_ft"])
        if not np.isfinite(interval) or interval <= 0:
            continue
        md = sub["md_ft"].to_numpy(float)
        offset = float(meta.loc[rid, "tool_sensor_offset_ft"])
        at = station_depths(md[0], md[-1] - offset, interval)
        if not at.size:
            continue
        part = pd.DataFrame({"run_id": rid, "controller": sub["controller"].iloc[0],
                             "md_ft": at})
        for c in ("tvd_ft", "north_ft", "east_ft", "vs_ft", "high_ft", "right_ft",
                  "plan_distance_ft"):
            part[c] = np.interp(at, md, sub[c].to_numpy(float))
        parts.append(part)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def read_wellpath(ctx: ReportContext) -> WellPathData | None:
    """The positions to draw, or None when the study has no plan or no stored positions."""
    defn = ctx.definition
    if defn.plan is None or not ctx.n_runs:
        return None
    n_ctl = ctx.runs(["controller"]).groupby("controller").size()
    per_run = int(n_ctl.max()) < SMALL_GRID_RUNS
    extra = ["point_index", "survey_interval_ft", "tool_sensor_offset_ft",
             *(p.key for p in defn.parameters)]
    sel = ctx.sample(MAX_ENVELOPE_RUNS, columns=extra)
    if not len(sel):
        return None
    ts = ctx.timeseries(sel["run_id"].tolist())
    if ts.empty or not set(_TS_COLUMNS) <= set(ts.columns):
        return None
    plan = defn.plan
    azi_vs = float(plan.azi_rad[-1])
    tracks = pd.DataFrame({"run_id": ts["run_id"].astype(str)})
    tracks["controller"] = tracks["run_id"].map(
        sel.set_index(sel["run_id"].astype(str))["controller"].astype(str))
    for c in _TS_COLUMNS:
        tracks[c] = ts[c].to_numpy(dtype=float)
    tracks["vs_ft"] = vertical_section_ft(tracks["north_ft"], tracks["east_ft"], azi_vs)
    tracks["plan_distance_ft"] = (ts["plan_distance_ft"].to_numpy(dtype=float)
                                  if "plan_distance_ft" in ts else np.nan)
    off = plan_offsets(tracks[["tvd_ft", "north_ft", "east_ft"]].to_numpy(), plan)
    tracks["high_ft"], tracks["right_ft"] = off["high_ft"], off["right_ft"]
    parts = []
    for rid, sub in ts.groupby(ts["run_id"].astype(str), sort=False):
        md, dls = dls_along_hole(sub["md_ft"], sub["inc_rad"], sub["azi_rad"])
        parts.append(pd.DataFrame({"run_id": rid, "md_ft": md, "dls_deg_per_100ft": dls}))
    dls = pd.concat(parts, ignore_index=True)
    dls.insert(1, "controller", dls["run_id"].map(tracks.drop_duplicates("run_id")
                                                  .set_index("run_id")["controller"]))
    full = wp.resample(plan, GRID_STEP_FT)
    lo = float(tracks["md_ft"].min())
    deepest = tracks.groupby(["controller", "run_id"])["md_ft"].max()
    # the plan is drawn to the deepest curve drawn: a band ends where half the runs end
    hi = float(deepest.max() if per_run else
               deepest.groupby(level="controller").quantile(1.0 - MIN_SHARE).max())
    pad = max(0.05 * (hi - lo), 2 * COURSE_FT)
    cut = (full["md_ft"] >= lo - pad) & (full["md_ft"] <= hi + pad)
    shown = {k: v[cut] for k, v in full.items()}
    shown["vs_ft"] = vertical_section_ft(shown["north_ft"], shown["east_ft"], azi_vs)
    labels = run_labels(sel, defn) if per_run else {}
    marks = tuple(lm for lm in landmarks(plan) if lo - pad <= lm.md_ft <= hi + pad)
    n_bad = int(ctx.n_runs - len(ctx.runs(["status"], ok=True)))
    return WellPathData(tracks, dls, shown, azi_vs, per_run, labels, n_bad, (lo, hi), marks,
                        _stations(sel, tracks), _tolerance(ctx))


def _tolerance(ctx: ReportContext) -> float | None:
    """The largest distance to the plan the study's acceptance criteria allow (None
    without ``[criteria]``)."""
    crit = ctx.criteria
    return None if crit is None else getattr(crit, "max_plan_distance_ft", None)
