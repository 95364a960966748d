"""The stored position results of a study summarised per controller (the report's "where
the well is" section reads them).

:func:`position_summary` takes the runs table (:meth:`drillctl.store.RunDatabase.read_runs`)
and gives, per controller, over its runs that were simulated (ok or diverged):

* the target zone: runs with a zone, how many true holes passed through it and how many
  surveyed ones, and the mean of the probability the error model gives each run (its
  prediction of the share of true holes through the zone);
* the survey error at the last station: the root mean square of surveyed minus true
  (north, east, TVD) over the runs with survey stations;
* the offset wells: the smallest and the median of the runs' minimum separation factors,
  the runs whose minimum falls below 1 (the rule's minimum allowable separation) and the
  true holes' smallest centre-to-centre distance to an offset.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: The summary's columns (per controller) and their units.
SUMMARY_UNITS = {
    "runs": "", "zone_runs": "", "zone_hits": "", "zone_hits_surveyed": "",
    "zone_probability_mean": "", "rms_error_north_ft": "ft", "rms_error_east_ft": "ft",
    "rms_error_tvd_ft": "ft", "offset_runs": "", "min_separation_factor": "",
    "median_min_separation_factor": "", "runs_below_separation_1": "",
    "min_offset_distance_ft": "ft",
}


def _flag_count(col: pd.Series) -> int:
    return int(col.dropna().astype(bool).sum())


def position_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per-controller summary of the position columns (module docstring); an empty frame
    when no run has survey stations, a target zone or offset wells."""
    need = {"controller", "status", "target_zone_hit", "survey_error_north_ft",
            "min_separation_factor"}
    if runs.empty or not need <= set(runs.columns):
        return pd.DataFrame(columns=list(SUMMARY_UNITS))
    done = runs[runs["status"] != "failed"]
    has = (done["target_zone_hit"].notna() | done["survey_error_north_ft"].notna()
           | done["min_separation_factor"].notna())
    done = done[has]
    rows = {}
    for ctl, g in done.groupby("controller", sort=True):
        zone = g[g["target_zone_hit"].notna()]
        sv = g[g["survey_error_north_ft"].notna()]
        off = g[g["min_separation_factor"].notna()]
        sf = off["min_separation_factor"].to_numpy(float)
        rows[ctl] = {
            "runs": len(g),
            "zone_runs": len(zone),
            "zone_hits": _flag_count(zone["target_zone_hit"]),
            "zone_hits_surveyed": _flag_count(zone["target_zone_hit_surveyed"]),
            "zone_probability_mean": float(zone["target_zone_probability"].mean()),
            **{f"rms_error_{k}_ft": (float(np.sqrt(np.mean(sv[f"survey_error_{k}_ft"]
                                                            .to_numpy(float) ** 2)))
                                     if len(sv) else np.nan)
               for k in ("north", "east", "tvd")},
            "offset_runs": len(off),
            "min_separation_factor": float(sf.min()) if sf.size else np.nan,
            "median_min_separation_factor": float(np.median(sf)) if sf.size else np.nan,
            "runs_below_separation_1": int((sf < 1.0).sum()),
            "min_offset_distance_ft": float(off["min_offset_distance_ft"].min())
            if len(off) else np.nan,
        }
    out = pd.DataFrame.from_dict(rows, orient="index", columns=list(SUMMARY_UNITS))
    out.index.name = "controller"
    return out
