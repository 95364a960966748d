"""What the runs table holds: its metric columns, its controllers, convergence.

Every function takes the columns of :meth:`drillctl.store.RunDatabase.read_runs` it needs
(one row per run; metric columns ``inc_*`` / ``azi_*`` of
:data:`drillctl.metrics.METRIC_NAMES`, the plan metrics, the loop margins) and returns
plain data.

A run *converged* when its status is ``ok`` and both channels' ``converged`` metric is
True (the error stays in the 2 % band over the last 10 % of the run, see
:mod:`drillctl.metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..metrics import METRIC_NAMES, METRIC_UNITS, PLAN_METRIC_UNITS
from ..run_status import OK
from ..schema import MARGINS
from .proportions import proportion_table

__all__ = ["CHANNELS", "DEMAND_COLUMNS", "CurvatureDemand", "controller_order",
           "convergence_probability", "converged_mask", "curvature_demand",
           "metric_candidates", "metric_columns",
           "metric_unit", "status_counts", "step_metric_columns"]

CHANNELS = ("inc", "azi")
#: The per-run loop margin columns and their units (the
#: :data:`drillctl.stability.run_margins.MARGIN_COLUMNS`, from the schema: reading them
#: needs no margin kernel).
MARGIN_COLUMNS = {c.name: c.unit for c in MARGINS}
#: Metrics that are not summarised by percentiles (booleans: see convergence_probability).
_NOT_PERCENTILED = ("converged",)
#: Controller kinds in the order every table and legend shows them (others after them).
CONTROLLER_ORDER = ("pi", "qbpi")


def metric_candidates(columns: Sequence[str], *, numeric_only: bool = True) -> list[str]:
    """The columns among ``columns`` that :func:`metric_columns` may return (the plan
    metrics whether or not they hold a value), in its order."""
    names = [n for n in METRIC_NAMES if not (numeric_only and n in _NOT_PERCENTILED)]
    cols = [f"{c}_{n}" for c in CHANNELS for n in names]
    cols += ["saturated_share", "max_duty"]
    cols += [c for c in MARGIN_COLUMNS if c != "loops_stable"]
    cols += list(PLAN_METRIC_UNITS)
    present = set(columns)
    return [c for c in cols if c in present]


def metric_columns(runs: pd.DataFrame, *, numeric_only: bool = True) -> list[str]:
    """Metric columns present in ``runs``, channel-major (``inc_*`` then ``azi_*``), then
    ``saturated_share``, ``max_duty``, the loop margins and the plan metrics when some are
    finite (they are null without a plan); booleans left out when ``numeric_only``."""
    return [c for c in metric_candidates(runs.columns, numeric_only=numeric_only)
            if c not in PLAN_METRIC_UNITS
            or pd.to_numeric(runs[c], errors="coerce").notna().any()]


def step_metric_columns(runs: pd.DataFrame) -> list[str]:
    """The step-response metric columns of ``runs`` (``inc_*`` / ``azi_*`` of
    :data:`drillctl.metrics.METRIC_NAMES`): measured against the scenario's fixed target."""
    return [f"{c}_{n}" for c in CHANNELS for n in METRIC_NAMES if f"{c}_{n}" in runs.columns]


def metric_unit(column: str, units: dict[str, str] | None = None) -> str:
    """Unit of a metric column: from the database's units metadata, else from the metric
    declarations."""
    if units and column in units:
        return units[column]
    if column in MARGIN_COLUMNS:
        return MARGIN_COLUMNS[column]
    if column in PLAN_METRIC_UNITS:
        return PLAN_METRIC_UNITS[column]
    for c in CHANNELS:
        if column.startswith(c + "_"):
            return METRIC_UNITS.get(column[len(c) + 1:], "")
    return ""


def controller_order(runs: pd.DataFrame) -> list[str]:
    """Controller kinds present, in the canonical order (pi, qbpi, then any other)."""
    if "controller" not in runs.columns:
        return []
    present = [str(k) for k in pd.unique(runs["controller"].dropna())]
    order = [k for k in CONTROLLER_ORDER if k in present]
    return order + sorted(k for k in present if k not in order)


def status_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Runs per controller and status (columns ok, diverged, failed, any other, total; a
    last row "all"); index ``controller``, integer counts."""
    statuses = ["ok", "diverged", "failed"]
    statuses += sorted(set(runs["status"].dropna().astype(str)) - set(statuses))
    rows = []
    for ctl in [*controller_order(runs), "all"]:
        sub = runs if ctl == "all" else runs[runs["controller"] == ctl]
        vc = sub["status"].astype(str).value_counts()
        rows.append({"controller": ctl, **{s: int(vc.get(s, 0)) for s in statuses},
                     "total": int(len(sub))})
    return pd.DataFrame(rows).set_index("controller")


def converged_mask(runs: pd.DataFrame) -> pd.Series:
    """Whether each run converged: status ok and every channel's ``converged`` True."""
    ok = runs["status"].astype(str) == OK
    for c in CHANNELS:
        col = f"{c}_converged"
        if col in runs.columns:
            ok &= runs[col].fillna(False).astype(bool)
    return ok


def convergence_probability(runs: pd.DataFrame, by: Sequence[str] = (),
                            confidence: float = 0.95) -> pd.DataFrame:
    """Probability of convergence per controller (and per ``by`` columns), Wilson interval.

    Returns
    -------
    DataFrame
        ``controller, *by, n, converged, p_converged, ci_low, ci_high``, controllers in
        :func:`controller_order`.
    """
    keys = ["controller", *by]
    df = proportion_table(converged_mask(runs), runs[keys], confidence)
    df = df.rename(columns={"k": "converged", "p": "p_converged"})
    order = {k: i for i, k in enumerate(controller_order(runs))}
    df = df.sort_values(keys, key=lambda s: s.map(order) if s.name == "controller" else s,
                        kind="stable")
    return df.reset_index(drop=True)


#: The runs columns :func:`curvature_demand` reads.
DEMAND_COLUMNS = ("run_id", "model", "status", "saturate", "saturated_share", "max_duty")


@dataclass(frozen=True)
class CurvatureDemand:
    """How much curvature the runs without saturation demanded.

    Attributes
    ----------
    n_unclipped : int
        LFM runs whose demand is not clipped at K_dls (``saturate`` false).
    n_over : int
        Of those, the runs whose demand exceeded K_dls at some step
        (``saturated_share`` > 0).
    n_over_diverged : int
        Of those, the runs that diverged.
    max_duty : float
        The largest recorded demand U_dls / K_dls of the unclipped runs (NaN: none finite).
    run_id, status : str
        The run that demanded it, and its status.
    """

    n_unclipped: int
    n_over: int
    n_over_diverged: int
    max_duty: float
    run_id: str = ""
    status: str = ""


def curvature_demand(runs: pd.DataFrame) -> CurvatureDemand | None:
    """The curvature demand of the LFM runs with saturation off (None when every run is
    clipped: saturated LFM runs, HFM runs, failed runs)."""
    lfm = runs["model"].astype(str) == "lfm"
    free = lfm & ~runs["saturate"].fillna(True).astype(bool) & \
        runs["status"].astype(str).isin(["ok", "diverged"])
    sub = runs[free]
    if not len(sub):
        return None
    over = pd.to_numeric(sub["saturated_share"], errors="coerce").fillna(0.0) > 0.0
    duty = pd.to_numeric(sub["max_duty"], errors="coerce").to_numpy(dtype=float)
    if np.isfinite(duty).any():
        i = int(np.nanargmax(duty))
        top, rid, status = float(duty[i]), str(sub["run_id"].iloc[i]), str(
            sub["status"].iloc[i])
    else:
        top, rid, status = math.nan, "", ""
    diverged = int((over & (sub["status"].astype(str) == "diverged")).sum())
    return CurvatureDemand(len(sub), int(over.sum()), diverged, top, rid, status)
