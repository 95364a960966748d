"""Where the well is: the survey's position error, the target zone and the offset wells.

One section (:func:`positions_section`) for a study whose runs have survey stations, a
target zone or offset wells: the per-controller summary of
:func:`drillctl.wellpath.summary.position_summary` as two tables,

* **target zone and survey error**: runs through the zone (true and surveyed hole), the
  Monte Carlo share of true holes through it with its 95 % Wilson interval beside the
  error model's probability (the mean over the runs of the chance the model gives each
  run's true hole, given its surveyed path), and the root mean square survey error at the
  last station (surveyed minus true);
* **offset wells**: the smallest and the median of the runs' minimum ISCWSA separation
  factors (k = 3.5), the runs below 1, and the true holes' closest approach.
"""

from __future__ import annotations

import pandas as pd

from ..wellpath.summary import position_summary
from .html import Section, Table
from .labels import header
from .tables import wilson_interval


def positions_section(runs: pd.DataFrame) -> Section | None:
    """The section (module docstring), or None when no run has positions to show."""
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
             "chance the ISCWSA model gives each run's true hole, given its surveyed path. "
             "The separation factor is taken at the bit's known position at every record "
             "(Sawaryn et al., SPE Drilling & Completion 2019).",)
    return Section("Where the well is", paragraphs=paras, tables=tuple(tables),
                   anchor="positions")
