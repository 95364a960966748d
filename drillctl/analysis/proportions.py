"""Binomial proportions with Wilson score intervals.

The Wilson score interval (Wilson 1927; Agresti & Coull 1998) keeps its coverage for small
n and for proportions near 0 or 1, where the normal ("Wald") interval collapses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

__all__ = ["proportion_table", "wilson_interval"]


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


def proportion_table(success: pd.Series, keys: pd.DataFrame, confidence: float = 0.95
                     ) -> pd.DataFrame:
    """The share of successes per combination of ``keys``, with its Wilson interval.

    Parameters
    ----------
    success : Series of bool
        One flag per row.
    keys : DataFrame
        The grouping columns, same index as ``success``.

    Returns
    -------
    DataFrame
        ``*keys, n, k, p, ci_low, ci_high`` sorted by the keys.
    """
    cols: Sequence[str] = list(keys.columns)
    frame = keys.assign(_k=np.asarray(success, dtype=bool))
    rows = []
    for key, sub in frame.groupby(list(cols), sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        n, k = len(sub), int(sub["_k"].sum())
        lo, hi = wilson_interval(k, n, confidence)
        rows.append({**dict(zip(cols, key, strict=True)), "n": n, "k": k,
                     "p": k / n if n else math.nan, "ci_low": lo, "ci_high": hi})
    return pd.DataFrame(rows, columns=[*cols, "n", "k", "p", "ci_low", "ci_high"])
