"""Well path: plan vs drilled, offsets from the plan, distance, DLS (the data of
:mod:`drillctl.report.wellpath`, the figures of :mod:`drillctl.report.wellpath_figures`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import figures as F
from ..context import ReportContext
from ..html import Plot, Section, Table
from ..labels import controller_words, header, metric_words
from ..wellpath import COURSE_FT, GRID_STEP_FT, RUN_COLUMNS, read_wellpath
from ..wellpath_figures import depth_figure, offset_figure, position_figure

__all__ = ["wellpath_section"]


def wellpath_section(ctx: ReportContext) -> Section | None:
    """The well-path section (None for a study without a plan or without positions)."""
    data = read_wellpath(ctx)
    if data is None:
        return None
    how = ("one curve per ok run" if data.per_run else
           "median and 5–95 % band per controller over the ok runs, on a measured-depth grid "
           f"every {GRID_STEP_FT:.0f} ft, down to the depth half of a controller's runs reach")
    vs = np.degrees(data.vs_azi_rad) % 360.0
    n = data.tracks.groupby("controller")["run_id"].nunique()
    counts = ", ".join(f"{controller_words(k)} {n[k]}" for k in ctx.controllers if k in n)
    marks = ", ".join(f"{lm.name} at {lm.md_ft:.0f} ft ({lm.dls_deg_per_100ft:.2f} "
                      "deg/100 ft)" for lm in data.landmarks)
    paras = [f"Positions as stored in the time series (md, TVD, north, east) of the runs "
             f"that store one ({counts} run(s)); {how}."
             + (f" {data.n_left_out} run(s) with a status other than ok are left out."
                if data.n_left_out else ""),
             f"Vertical section: horizontal displacement along the plan's final azimuth "
             f"({vs:.1f}°), VS = N cos(azimuth) + E sin(azimuth), against TVD increasing "
             "downward; both views at true scale, the plan (dashed) resampled every "
             f"{GRID_STEP_FT:.0f} ft by minimum curvature over the drilled depths, its "
             "measured depth ticked along it."
             + (f" Plan landmarks: {marks}." if marks else "")
             + (" Circles: the survey stations, where the sensor measured the attitude the "
                "controller holds until the next one." if not data.stations.empty else ""),
             "Offset from the plan: the bit's position from the nearest point of the plan, "
             "resolved in the plan's toolface frame there: high (+) or low (−) along the "
             "high side of the plan, right (+) or left (−) across it. At true scale a few "
             "tens of feet vanish in a few thousand; here they are drawn at their own "
             "scale, over measured depth and looking down the plan (the travelling-cylinder "
             "view, the plan at the centre)."
             + ("" if data.tolerance_ft is not None else " The study has no [criteria]: no "
                "tolerance is drawn."),
             f"DLS along the hole: the dogleg over the {COURSE_FT:.0f} ft course ending at "
             "each recorded depth, by minimum curvature over the recorded attitude (the "
             "course of the runs' max DLS metric); the plan's DLS is that of its station-to-"
             "station arcs."]
    figs = [Plot(position_figure(data, "Plan vs drilled"),
                 caption="Plan (dashed, MD ticked) vs drilled: vertical section and plan "
                         "view, landmarks labelled."),
            Plot(offset_figure(data, "Offset from the plan"),
                 caption="High/low and left/right of the plan over measured depth, and "
                         "looking down the plan."),
            Plot(depth_figure(data, "distance", "Distance to the plan over measured depth"),
                 caption="Distance from the bit to the nearest point of the plan (stored "
                         "plan_distance_ft).")]
    mets = [(c, lab) for c, lab in (("max_plan_distance_ft", "max distance to plan [ft]"),
                                    ("final_plan_distance_ft", "final distance to plan [ft]"))
            if ctx.has(c) and pd.to_numeric(ctx.runs([c])[c], errors="coerce").notna().any()]
    ok = ctx.runs(["run_id", "controller", *RUN_COLUMNS], ok=True)
    tables = []
    if mets and data.per_run:
        cols = [c for c in RUN_COLUMNS if c in ok]
        df = pd.DataFrame({"run": [data.labels.get(str(r), str(r)) for r in ok["run_id"]]})
        for c in cols:
            df[header(metric_words(c), ctx.units.get(c, ""))] = ok[c].to_numpy(float)
        tables.append(Table(df, caption="Well-path metrics of each ok run (runs table)",
                            table_id="wellpath-runs"))
    elif mets:
        figs.append(Plot(F.ecdf_figure(ok, mets, title="Distance to the plan per run"),
                         caption="ECDF per controller of the runs' largest and final distance "
                                 "to the plan (runs table, ok runs: all of them, not only "
                                 "those that store a time series)."))
    figs.append(Plot(depth_figure(data, "dls", "Dogleg severity along the hole"),
                     caption=f"DLS over {COURSE_FT:.0f} ft courses, drilled vs plan "
                             "(dashed)."))
    return Section("Well path", paragraphs=paras, tables=tables, figures=figs,
                   figures_first=True)
