"""Where the well is: the survey's position error, the target zone and the offset wells.

The data of the report's "Where the well is" section
(:func:`drillctl.report.sections.positions.positions_section`) for a study whose runs have
survey stations, a target zone or offset wells: the per-controller summary of
:func:`drillctl.wellpath.summary.position_summary` as two tables (:func:`position_tables`),

* **target zone and survey error**: runs through the zone (true and surveyed hole), the
  Monte Carlo share of true holes through it with its 95 % Wilson interval beside the
  error model's probability (the mean over the runs of the chance the model gives each
  run's true hole, given its surveyed path), and the root mean square survey error at the
  last station (surveyed minus true);
* **offset wells**: the smallest and the median of the runs' minimum ISCWSA separation
  factors (k = 3.5), the runs below 1, and the true holes' closest approach.

and the figures (:func:`position_plots`, drawn by
:mod:`drillctl.report.positions_figures`): the error model's ellipses at
:data:`~.positions_figures.ELLIPSE_K` sigma along the reference path (the plan, resampled
every survey interval from its first station; without a plan the first drawn run's hole,
its stations every interval from its start) with the target zone and the true and surveyed
paths of the first :data:`SAMPLE_RUNS` ok runs of each controller (design order); with
drawn errors, every run's surveyed minus true at its last station against the model's
ellipse of the drawn terms there (along the deepest drawn run's stations); with offset
wells, the separation factor over depth of the runs drawn.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..analysis import wilson_interval
from ..wellpath.summary import position_summary
from . import positions_figures as PF
from .html import Plot, Table
from .labels import header

#: Runs of each controller whose true and surveyed paths are drawn.
SAMPLE_RUNS = 3
_TRACK = ("md_ft", "tvd_ft", "north_ft", "east_ft", "inc_rad", "azi_rad", "surveyed_tvd_ft",
          "surveyed_north_ft", "surveyed_east_ft", "separation_factor")


def _reference(plan, em, interval_ft: float, first: dict):
    """(stations of the reference path, their covariance [m, 3, 3], the section azimuth)."""
    from ..wellpath.plan import resample
    from ..wellpath.uncertainty.propagation import station_covariance

    if plan is not None:
        cols = resample(plan, interval_ft)
        ref = {k: cols[k] for k in ("md_ft", "tvd_ft", "north_ft", "east_ft")}
        inc, azi = np.radians(cols["inc_deg"]), np.radians(cols["azi_deg"])
        vs_azi = float(plan.azi_rad[-1])
    else:
        md, inc, azi, pos = _true_stations(first, interval_ft, first["md_ft"][-1])
        ref = {"md_ft": md, "tvd_ft": pos[:, 0], "north_ft": pos[:, 1], "east_ft": pos[:, 2]}
        vs_azi = float(azi[-1])
    return ref, station_covariance(em, ref["md_ft"], inc, azi, ref["tvd_ft"]), vs_azi


def _true_stations(track: dict, interval_ft: float, last_md_ft: float):
    """A run's survey stations every ``interval_ft`` from its start down to
    ``last_md_ft``: true MD, inclination, azimuth and position off its time series."""
    from ..wellpath.survey import station_depths
    from ..wellpath.surveyed import true_at

    rec_md = track["md_ft"]
    keep = np.r_[True, np.diff(rec_md) > 0.0]  # a stopped bit's repeated depths
    md = station_depths(float(rec_md[0]), min(last_md_ft, float(rec_md[-1])), interval_ft)
    pos = np.stack([track[k][keep] for k in ("tvd_ft", "north_ft", "east_ft")], axis=1)
    inc, azi, at = true_at(md, rec_md[keep], pos, track["inc_rad"][keep],
                           track["azi_rad"][keep])
    return md, inc, azi, at


def _spread_plot(drawn: pd.DataFrame, tracks: dict, survey, vs_azi: float) -> Plot:
    """Every run's survey error at its last station against the model's covariance of the
    drawn terms there, along the deepest drawn run's stations."""
    from ..wellpath.uncertainty.draws import measurement_covariance

    deepest = max((tr for _, tr in tracks.values()), key=lambda tr: tr["md_ft"][-1])
    last = drawn["last_station_md_ft"].to_numpy(float)
    md, inc, azi, at = _true_stations(deepest, survey.interval_ft, float(last.max()))
    cov = measurement_covariance(survey.error_model, md, inc, azi, at[:, 0])
    at_last = cov[np.clip(np.rint((last - md[0]) / survey.interval_ft).astype(int), 0,
                          md.size - 1)]
    err = drawn[["survey_error_north_ft", "survey_error_east_ft",
                 "survey_error_tvd_ft"]].to_numpy(float)
    k = PF.ELLIPSE_K
    return Plot(PF.error_spread_figure(err, drawn["controller"].astype(str), at_last, vs_azi,
                                       k, "Survey error at the last station"),
                caption="Surveyed minus true at each ok run's last station against the "
                        f"model's {k:g}-sigma ellipse of the drawn terms.")


def position_plots(ctx) -> tuple[list[Plot], str]:
    """The section's figures (module docstring) and a paragraph saying what they show, from
    a :class:`~drillctl.report.context.ReportContext`; none for a study without an error
    model or without stored positions."""
    defn = ctx.definition
    base = getattr(defn, "base", None)
    survey = getattr(base, "survey", None)
    em = getattr(survey, "error_model", None)
    sample = ctx.sample(SAMPLE_RUNS) if em is not None and ctx.n_runs else None
    if sample is None or not len(sample):
        return [], ""
    ts = ctx.timeseries(sample["run_id"].astype(str).tolist(), _TRACK)
    if ts.empty or not set(_TRACK) <= set(ts.columns):
        return [], ""
    from .responses import run_labels

    labels = run_labels(sample, defn)
    kind = dict(zip(sample["run_id"].astype(str), sample["controller"].astype(str),
                    strict=True))
    groups = dict(tuple(ts.groupby(ts["run_id"].astype(str))))
    tracks = {}  # in the sample's order: the first is the first run of the first controller
    for rid in sample["run_id"].astype(str):
        if rid in groups:
            g = groups[rid].sort_values("t_min")
            g = g[np.isfinite(g["md_ft"].to_numpy(float))]
            tracks[labels.get(rid, rid)] = (kind[rid], {c: g[c].to_numpy(float)
                                                        for c in _TRACK})
    first = next(iter(tracks.values()))[1]
    k = PF.ELLIPSE_K
    ref, cov, vs_azi = _reference(defn.plan, em, survey.interval_ft, first)
    zone = base.target_zone
    plots = [Plot(PF.uncertainty_figure(ref, cov, vs_azi, tracks, zone, k,
                                        "Uncertainty along the well"),
                  caption=f"The error model's {k:g}-sigma ellipses along the "
                          f"{'plan' if defn.plan is not None else 'first drawn run'}"
                          + (", the target zone" if zone is not None else "")
                          + ", true (solid) and surveyed (dotted) paths.")]
    words = (f"The ellipses are the {k:g}-sigma contours of the {em.model} position "
             "covariance in each view's plane (the ellipsoid's shadow: a 2D normal puts "
             f"{1.0 - np.exp(-0.5 * k * k):.1%} inside), along "
             + ("the plan, every survey interval from its first station"
                if defn.plan is not None else
                "the first drawn run's hole, every survey interval from its start")
             + f"; the true and surveyed (known) paths of the first {SAMPLE_RUNS} ok runs "
             "of each controller.")
    done = ctx.runs(["controller", "survey_error_north_ft", "survey_error_east_ft",
                     "survey_error_tvd_ft", "last_station_md_ft"], ok=True)
    drawn = done[done["survey_error_north_ft"].notna()]
    if survey.draw_errors and len(drawn):
        plots.append(_spread_plot(drawn, tracks, survey, vs_azi))
        extra = [w for w, on in (("noise", survey.inc_noise_rad or survey.azi_noise_rad),
                                 ("bias", survey.inc_bias_rad or survey.azi_bias_rad)) if on]
        words += (f" The survey errors at the last station are those of every ok run "
                  f"({len(drawn)}), each against the model's covariance of the drawn terms at "
                  "its own last station (along the deepest drawn run's stations)"
                  + (f"; they also hold the survey's {' and '.join(extra)}, which the "
                     "ellipse leaves out" if extra else "") + ".")
    sep = {lab: tr for lab, tr in tracks.items()
           if np.isfinite(tr[1]["separation_factor"]).any()}
    if sep:
        plots.append(Plot(PF.separation_figure(sep, "Separation from the offset wells"),
                          caption="ISCWSA separation factor (k = 3.5) at the bit's known "
                                  "position over measured depth."))
    return plots, words


def position_tables(runs: pd.DataFrame) -> tuple[list[Table], tuple[str, ...]] | None:
    """The section's tables and paragraph (module docstring) from the runs table, or None
    when no run has positions to show."""
    summary = position_summary(runs)
    if summary.empty:
        return None
    tables = []
    zone = summary[summary["zone_runs"] > 0]
    surveyed = summary[summary["rms_error_north_ft"].notna()]
    if len(zone) or len(surveyed):
        rows = []
        for ctl, r in summary.iterrows():
            n, k = int(r["zone_runs"]), int(r["zone_hits"])
            lo, hi = wilson_interval(k, n)
            rows.append({
                "controller": ctl,
                "runs": int(r["runs"]),
                "through the zone (true hole)": k if n else None,
                "through the zone (surveyed)": int(r["zone_hits_surveyed"]) if n else None,
                header("Monte Carlo share", ""): k / n if n else None,
                "95 % interval": f"{lo:.3f} - {hi:.3f}" if n else "",
                header("error-model probability", ""): r["zone_probability_mean"],
                header("RMS survey error north", "ft"): r["rms_error_north_ft"],
                header("RMS survey error east", "ft"): r["rms_error_east_ft"],
                header("RMS survey error TVD", "ft"): r["rms_error_tvd_ft"],
            })
        tables.append(Table(pd.DataFrame(rows), caption="Target zone and survey error "
                            "at the last station, per controller", table_id="positions"))
    off = summary[summary["offset_runs"] > 0]
    if len(off):
        frame = pd.DataFrame({
            "controller": off.index,
            "runs": off["offset_runs"].astype(int).to_numpy(),
            header("min separation factor", ""): off["min_separation_factor"].to_numpy(),
            header("median of the runs' minima", ""):
                off["median_min_separation_factor"].to_numpy(),
            "runs below 1": off["runs_below_separation_1"].astype(int).to_numpy(),
            header("closest true approach", "ft"): off["min_offset_distance_ft"].to_numpy(),
        })
        tables.append(Table(frame, caption="Separation from the offset wells (ISCWSA rule, "
                            "k = 3.5), per controller", table_id="separation"))
    paras = ("The surveyed path is minimum curvature over what the survey stations "
             "measured; surveyed minus true is the position error the survey leaves. The "
             "Monte Carlo share counts the runs whose true hole passed within the target "
             "zone's radius; the error-model probability is the mean over the runs of the "
             "chance the ISCWSA model gives each run's true hole, given its surveyed path; "
             "the two agree when the loop holds the surveyed path where it steers it, and "
             "differ when the formation, not the controller, decides where the hole goes. "
             "The separation factor is taken at the bit's known position at every record "
             "(Sawaryn et al., SPE Drilling & Completion 2019).",)
    return tables, paras
