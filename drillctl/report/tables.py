"""Report tables computed from the runs table: counts, percentiles, convergence, sensitivity.

Every function takes the DataFrame of :meth:`drillctl.store.RunDatabase.read_runs` (one row
per run, metric columns ``inc_*`` / ``azi_*`` of :data:`drillctl.metrics.METRIC_NAMES`) and
returns a plain DataFrame; nothing here reads files or draws.

Conventions
-----------
* Percentiles use numpy's default ("linear") interpolation, as :meth:`pandas.Series.quantile`
  does, over the *finite* values of a metric; the ``n`` column says how many runs that is
  (a settling time is NaN when a run never settles, so its percentiles describe the runs
  that did settle).
* A run *converged* when its status is ``ok`` and both channels' ``converged`` metric is
  True (the error stays in the 2 % band over the last 10 % of the run, see
  :mod:`drillctl.metrics`).
* Probabilities carry a Wilson score interval (Wilson 1927; Agresti & Coull 1998), which
  keeps its coverage for small n and for proportions near 0 or 1 where the normal
  ("Wald") interval collapses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from ..metrics import METRIC_NAMES, METRIC_UNITS
from ..stability.study import MARGIN_COLUMNS

__all__ = [
    "CHANNELS",
    "DEFAULT_PERCENTILES",
    "convergence_probability",
    "converged_mask",
    "metric_columns",
    "metric_percentiles",
    "sobol_availability",
    "spearman_sensitivity",
    "status_counts",
    "wilson_interval",
]

CHANNELS = ("inc", "azi")
DEFAULT_PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)
#: Metrics that are not summarised by percentiles (booleans: see convergence_probability).
_NOT_PERCENTILED = ("converged",)


def metric_columns(runs: pd.DataFrame, *, numeric_only: bool = True) -> list[str]:
    """Metric columns present in ``runs``, channel-major (``inc_*`` then ``azi_*``), then
    ``saturated_share``; booleans left out when ``numeric_only``."""
    names = [n for n in METRIC_NAMES if not (numeric_only and n in _NOT_PERCENTILED)]
    cols = [f"{c}_{n}" for c in CHANNELS for n in names]
    cols.append("saturated_share")
    cols += [c for c in MARGIN_COLUMNS if c != "loops_stable"]
    return [c for c in cols if c in runs.columns]


def metric_unit(column: str, units: dict[str, str] | None = None) -> str:
    """Unit of a metric column: from the database's units metadata, else from METRIC_UNITS."""
    if units and column in units:
        return units[column]
    if column in MARGIN_COLUMNS:
        return MARGIN_COLUMNS[column]
    for c in CHANNELS:
        if column.startswith(c + "_"):
            return METRIC_UNITS.get(column[len(c) + 1 :], "")
    return ""


def group_keys(runs: pd.DataFrame) -> list[str]:
    """Controller kinds present, in the canonical order (pi, qbpi, then any other)."""
    if "controller" not in runs.columns:
        return []
    present = [str(k) for k in pd.unique(runs["controller"].dropna())]
    order = [k for k in ("pi", "qbpi") if k in present]
    return order + sorted(k for k in present if k not in order)


def status_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Runs per controller and status (columns ok, diverged, failed, total; a row "all").

    Returns
    -------
    DataFrame
        Index ``controller``; integer counts.
    """
    statuses = ["ok", "diverged", "failed"]
    extra = sorted(set(runs["status"].dropna().astype(str)) - set(statuses))
    statuses += extra
    rows = []
    for ctl in [*group_keys(runs), "all"]:
        sub = runs if ctl == "all" else runs[runs["controller"] == ctl]
        vc = sub["status"].astype(str).value_counts()
        rows.append({"controller": ctl, **{s: int(vc.get(s, 0)) for s in statuses},
                     "total": int(len(sub))})
    return pd.DataFrame(rows).set_index("controller")


def metric_percentiles(
    runs: pd.DataFrame,
    metrics: Sequence[str] | None = None,
    percentiles: Sequence[float] = DEFAULT_PERCENTILES,
    units: dict[str, str] | None = None,
) -> pd.DataFrame:
    """Percentiles of each metric per controller, over the finite values.

    Parameters
    ----------
    runs : DataFrame
        The runs table.
    metrics : sequence of str, optional
        Metric columns (default :func:`metric_columns`).
    percentiles : sequence of float
        In percent, e.g. (5, 50, 95).
    units : dict, optional
        Column -> unit (``runs.attrs["units"]``), for the ``unit`` column.

    Returns
    -------
    DataFrame
        One row per (metric, controller): ``metric, unit, controller, n, p5, ...``
        (``n`` finite values; percentiles NaN when n = 0).
    """
    metrics = list(metrics) if metrics is not None else metric_columns(runs)
    units = units if units is not None else runs.attrs.get("units", {})
    q = np.asarray(percentiles, dtype=float)
    rows = []
    for m in metrics:
        for ctl in group_keys(runs):
            v = pd.to_numeric(runs.loc[runs["controller"] == ctl, m], errors="coerce")
            v = v.to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            vals = np.percentile(v, q) if v.size else np.full(q.shape, np.nan)
            row = {"metric": m, "unit": metric_unit(m, units), "controller": ctl, "n": v.size}
            row.update({_pname(p): float(x) for p, x in zip(q, vals, strict=True)})
            rows.append(row)
    cols = ["metric", "unit", "controller", "n", *(_pname(p) for p in q)]
    return pd.DataFrame(rows, columns=cols)


def _pname(p: float) -> str:
    return f"p{p:g}"


def converged_mask(runs: pd.DataFrame) -> pd.Series:
    """Whether each run converged: status ok and every channel's ``converged`` True."""
    ok = runs["status"].astype(str) == "ok"
    for c in CHANNELS:
        col = f"{c}_converged"
        if col in runs.columns:
            ok &= runs[col].fillna(False).astype(bool)
    return ok


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n.

    Parameters
    ----------
    k, n : int
        Successes and trials (n = 0 gives (nan, nan)).
    confidence : float
        Two-sided confidence level.

    Returns
    -------
    (low, high) : tuple of float
        ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with
        ``z = Phi^-1((1 + confidence)/2)``.
    """
    if n <= 0:
        return (math.nan, math.nan)
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends (rounding would miss them)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def convergence_probability(
    runs: pd.DataFrame, by: Sequence[str] = (), confidence: float = 0.95
) -> pd.DataFrame:
    """Probability of convergence per controller (and per ``by`` columns) with Wilson CI.

    Returns
    -------
    DataFrame
        Columns ``controller, *by, n, converged, p_converged, ci_low, ci_high``.
    """
    conv = converged_mask(runs)
    keys = ["controller", *by]
    rows = []
    for key, sub in runs.groupby(keys, sort=True, dropna=False):
        n = len(sub)
        k = int(conv.loc[sub.index].sum())
        lo, hi = wilson_interval(k, n, confidence)
        rows.append({**dict(zip(keys, key, strict=True)), "n": n, "converged": k,
                     "p_converged": k / n if n else math.nan, "ci_low": lo, "ci_high": hi})
    df = pd.DataFrame(rows, columns=[*keys, "n", "converged", "p_converged", "ci_low", "ci_high"])
    order = {k: i for i, k in enumerate(group_keys(runs))}
    df = df.sort_values(["controller", *by], key=lambda s: s.map(order) if s.name ==
                        "controller" else s, kind="stable")
    return df.reset_index(drop=True)


def spearman_sensitivity(
    runs: pd.DataFrame, parameters: Sequence[str], metrics: Sequence[str] | None = None
) -> pd.DataFrame:
    """Spearman rank correlation of each metric with each sampled parameter, per controller.

    Rank correlation measures monotone (not only linear) dependence and is insensitive to
    the metrics' skew.  Pairs are taken over the runs where both values are finite; with
    fewer than 3 such runs, or a constant column, rho is NaN.

    Returns
    -------
    DataFrame
        Columns ``controller, metric, parameter, n, rho, p_value``.
    """
    metrics = list(metrics) if metrics is not None else metric_columns(runs)
    rows = []
    for ctl in group_keys(runs):
        sub = runs[runs["controller"] == ctl]
        for m in metrics:
            y = pd.to_numeric(sub[m], errors="coerce").to_numpy(dtype=float)
            for p in parameters:
                x = pd.to_numeric(sub[p], errors="coerce").to_numpy(dtype=float)
                ok = np.isfinite(x) & np.isfinite(y)
                n = int(ok.sum())
                rho = pval = math.nan
                if n >= 3 and np.ptp(x[ok]) > 0 and np.ptp(y[ok]) > 0:
                    res = stats.spearmanr(x[ok], y[ok])
                    rho, pval = float(res.statistic), float(res.pvalue)
                rows.append({"controller": ctl, "metric": m, "parameter": p, "n": n,
                             "rho": rho, "p_value": pval})
    return pd.DataFrame(rows, columns=["controller", "metric", "parameter", "n", "rho",
                                       "p_value"])


def sobol_availability(method: str | None, n_sampled: int) -> tuple[bool, str]:
    """Whether Sobol indices (``scipy.stats.sobol_indices``) can be computed from a design.

    ``scipy.stats.sobol_indices`` estimates first-order and total indices with the
    Saltelli/Jansen estimators, which need the function evaluated on two independent sample
    matrices A and B *and* on the d hybrid matrices AB_i (A with column i taken from B):
    n (d + 2) evaluations in that structure.  drillctl's designs
    (:mod:`drillctl.study.design`, methods random, lhs and sobol) draw a single n x d sample
    matrix, so the indices are not available from a stored study; the rank correlations
    are reported instead.

    Returns
    -------
    (available, reason) : tuple of (bool, str)
    """
    if n_sampled == 0:
        return False, "the study samples no parameter (no [montecarlo.params])."
    how = f"method = {method!r}" if method else "its sampling method"
    return False, (
        "not available for this design: scipy.stats.sobol_indices needs the model evaluated "
        "on two independent sample matrices A, B and the hybrid matrices AB_i "
        f"(n (d + 2) runs in the Saltelli structure, here d = {n_sampled}); the study's "
        f"design ({how}) draws a single sample matrix. Spearman rank correlations are "
        "shown instead."
    )
