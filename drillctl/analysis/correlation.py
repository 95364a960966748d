"""Spearman rank correlations of metrics with parameters.

Rank correlation measures monotone (not only linear) dependence and is insensitive to the
metrics' skew.  Pairs are taken over the rows where both values are finite; with fewer
than 3 such rows, or a column constant to :data:`~drillctl.analysis.spread.CONSTANT_RTOL`
(round-off is not a ranking), rho is NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from .spread import CONSTANT_RTOL, relative_spread

__all__ = ["spearman", "spearman_table"]


def spearman(x, y, rtol: float = CONSTANT_RTOL) -> tuple[int, float, float]:
    """(n finite pairs, rho, two-sided p-value) of two columns (rho NaN: see module)."""
    x = pd.to_numeric(pd.Series(x), errors="coerce").to_numpy(dtype=float)
    y = pd.to_numeric(pd.Series(y), errors="coerce").to_numpy(dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n < 3 or not relative_spread(x[ok]) >= rtol or not relative_spread(y[ok]) >= rtol:
        return n, math.nan, math.nan
    res = stats.spearmanr(x[ok], y[ok])
    return n, float(res.statistic), float(res.pvalue)


def spearman_table(frame: pd.DataFrame, metrics: Sequence[str], parameters: Sequence[str],
                   by: str, groups: Sequence) -> pd.DataFrame:
    """Spearman's rho of each metric with each parameter, per group.

    Returns
    -------
    DataFrame
        ``group, metric, parameter, n, rho, p_value``.
    """
    rows = []
    keys = frame[by].to_numpy()
    for g in groups:
        sub = frame[keys == g]
        for m in metrics:
            for p in parameters:
                n, rho, pval = spearman(sub[p], sub[m])
                rows.append({"group": g, "metric": m, "parameter": p, "n": n, "rho": rho,
                             "p_value": pval})
    return pd.DataFrame(rows, columns=["group", "metric", "parameter", "n", "rho", "p_value"])
