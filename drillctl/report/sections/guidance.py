"""Attitude vs position guidance: the distance to the plan over measured depth of a study
that sweeps ``plan.guidance`` (docs/wellpath.md, "Position guidance")."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import figures as F
from ..context import ReportContext
from ..html import Plot, Section, Table
from ..labels import controller_words
from ..wellpath import GRID_STEP_FT, read_wellpath

__all__ = ["guidance_section"]

_STYLE = {"position": "-", "attitude": "--"}


def _bands(tracks: pd.DataFrame) -> dict[tuple[str, str], tuple[np.ndarray, ...]]:
    """(controller, guidance) -> (md grid, 5 %, median, 95 %) of the distance to the plan
    [ft] on a common grid every GRID_STEP_FT, down to the depth every run of the group
    reaches."""
    out = {}
    for (kind, law), g in tracks.groupby(["controller", "guidance"]):
        runs = [r.sort_values("md_ft") for _, r in g.groupby("run_id")]
        lo = max(r["md_ft"].iloc[0] for r in runs)
        hi = min(r["md_ft"].iloc[-1] for r in runs)
        if hi <= lo:
            continue
        grid = np.arange(lo, hi + 0.5 * GRID_STEP_FT, GRID_STEP_FT)
        ys = np.array([np.interp(grid, r["md_ft"].to_numpy(float),
                                 r["plan_distance_ft"].to_numpy(float)) for r in runs])
        out[(kind, law)] = (grid, *np.nanpercentile(ys, [5.0, 50.0, 95.0], axis=0))
    return out


def guidance_section(ctx: ReportContext) -> Section | None:
    """Distance to the plan over MD, attitude vs position guidance (None unless the study's
    ok runs that store positions have both)."""
    if not ctx.has("guidance"):
        return None
    runs = ctx.runs(["run_id", "guidance", "max_plan_distance_ft",
                     "final_plan_distance_ft", "controller"], ok=True)
    if runs["guidance"].dropna().nunique() < 2:
        return None
    data = read_wellpath(ctx)
    if data is None:
        return None
    law = dict(zip(runs["run_id"].astype(str), runs["guidance"], strict=True))
    tracks = data.tracks.assign(guidance=data.tracks["run_id"].astype(str).map(law))
    bands = _bands(tracks.dropna(subset=["guidance", "plan_distance_ft"]))
    if not bands:
        return None
    fig, axes = F.new_figure(1, 1, width_in=11.0, height_in=4.2)
    ax = axes[0, 0]
    for (kind, g), (grid, p5, p50, p95) in sorted(bands.items()):
        c = F.controller_color(kind)
        ax.fill_between(grid, p5, p95, color=c, alpha=0.12 if g == "position" else 0.06,
                        lw=0)
        ax.plot(grid, p50, color=c, ls=_STYLE.get(g, ":"), lw=1.6,
                label=f"{controller_words(kind)}, {g} guidance (median, 5–95 %)",
                gid=f"guidance-{kind}-{g}")
    ax.set_xlabel("measured depth [ft]")
    ax.set_ylabel("distance to the plan [ft]")
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    fig.suptitle("Distance to the plan: attitude vs position guidance")
    summary = (runs.groupby(["controller", "guidance"])[["max_plan_distance_ft",
                                                         "final_plan_distance_ft"]]
               .median().reset_index())
    summary.columns = ["controller", "guidance", "median max distance [ft]",
                       "median final distance [ft]"]
    summary["controller"] = summary["controller"].map(controller_words)
    n = tracks.groupby("guidance")["run_id"].nunique()
    counts = ", ".join(f"{k} {v}" for k, v in n.items())
    para = ("Attitude guidance reads the reference off the plan at the bit's depth plus the "
            "look-ahead and never steers an offset back; position guidance steers back onto "
            "the plan from the position the measurements give, over the convergence length "
            f"(docs/wellpath.md). Bands from the stored time series ({counts} run(s)); the "
            "table's medians over every ok run (runs table).")
    return Section("Attitude vs position guidance", paragraphs=[para],
                   tables=[Table(summary, caption="Median distance to the plan per controller "
                                                  "and guidance (ok runs)",
                                 table_id="guidance-medians")],
                   figures=[Plot(fig, caption="Distance from the bit to the nearest point of "
                                              "the plan over measured depth, per controller "
                                              "and guidance law.")],
                   figures_first=True)
