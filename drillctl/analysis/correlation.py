"""Spearman rank correlations of metrics with parameters.

Rank correlation measures monotone (not only linear) dependence and is insensitive to the
metrics' skew.  Pairs are taken over the rows where both values are finite; with fewer
than 3 such rows, or a column constant to :data:`~drillctl.analysis.spread.CONSTANT_RTOL`
(round-off is not a ranking), rho is NaN.

:func:`spearman_table` ranks each column of a group once (average ranks of ties,
:func:`average_ranks`, equal to ``scipy.stats.rankdata``) and takes Pearson's r of the
ranks for every pair of columns that are finite in every row, which is what
``scipy.stats.spearmanr`` computes pair by pair (rho and its two-sided p-value from
Student's t with n - 2 degrees of freedom); a pair with missing values is ranked over its
finite rows as :func:`spearman` does.  The two agree to round-off of the sums over n ranks
(tests: within 1e-12 in rho); ranking a million-run column once instead of once per pair
is what keeps a Monte Carlo report fast.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from .spread import CONSTANT_RTOL, relative_spread

__all__ = ["average_ranks", "spearman", "spearman_table"]


def average_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 1..n of finite ``values``, ties given the average of their ranks: the same
    numbers as ``scipy.stats.rankdata(values)`` (method "average"), from one unstable sort
    (ties share a rank whatever their order), which is what a million-run column needs.
    """
    v = np.asarray(values, dtype=float)
    order = np.argsort(v)
    sv = v[order]
    first = np.empty(v.size, dtype=bool)  # the first of each run of equal values
    first[:1] = True
    np.not_equal(sv[1:], sv[:-1], out=first[1:])
    del sv
    group = np.cumsum(first)  # 1-based group of each sorted value
    starts = np.r_[np.flatnonzero(first), v.size]  # group g holds sorted ranks starts[g-1]+1
    del first  # .. starts[g]
    r = starts[group].astype(float)
    group -= 1
    r += starts[group]
    r += 1.0
    r *= 0.5
    ranks = np.empty(v.size)
    ranks[order] = r
    return ranks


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
        at = np.flatnonzero(keys == g)
        ranked = _Ranked(frame, at)
        for m in metrics:
            for p in parameters:
                n, rho, pval = ranked.spearman(p, m)
                rows.append({"group": g, "metric": m, "parameter": p, "n": n, "rho": rho,
                             "p_value": pval})
            ranked.forget(m)  # a metric's ranks serve its row of pairs only
    return pd.DataFrame(rows, columns=["group", "metric", "parameter", "n", "rho", "p_value"])


class _Ranked:
    """The columns of some rows of a frame, each ranked once when it is finite in every
    row (see the module docstring)."""

    def __init__(self, frame: pd.DataFrame, rows: np.ndarray):
        self.frame, self.rows = frame, rows
        self._values: dict[str, np.ndarray] = {}
        self._ranks: dict[str, np.ndarray | None] = {}

    def forget(self, c: str) -> None:
        self._values.pop(c, None)
        self._ranks.pop(c, None)

    def values(self, c: str) -> np.ndarray:
        if c not in self._values:
            col = self.frame[c]
            if len(self.rows) != len(col):  # every row: the column itself, no copy
                col = col.iloc[self.rows]
            self._values[c] = pd.to_numeric(col, errors="coerce").to_numpy(dtype=float)
        return self._values[c]

    def ranks(self, c: str) -> np.ndarray | None:
        """Centred ranks of a column finite in every row and not constant, else None."""
        if c not in self._ranks:
            v = self.values(c)
            r = None
            if v.size >= 3 and np.isfinite(v).all() and relative_spread(v) >= CONSTANT_RTOL:
                r = average_ranks(v)
                r -= r.mean()
            self._ranks[c] = r
        return self._ranks[c]

    def spearman(self, x: str, y: str) -> tuple[int, float, float]:
        rx, ry = self.ranks(x), self.ranks(y)
        if rx is None or ry is None:  # ranked over the pair's finite rows (spearman)
            vx, vy = self.values(x), self.values(y)
            ok = np.isfinite(vx) & np.isfinite(vy)
            n = int(ok.sum())
            if (n < 3 or not relative_spread(vx[ok]) >= CONSTANT_RTOL
                    or not relative_spread(vy[ok]) >= CONSTANT_RTOL):
                return n, math.nan, math.nan
            rx, ry = average_ranks(vx[ok]), average_ranks(vy[ok])
            rx -= rx.mean()
            ry -= ry.mean()
        return _rank_correlation(rx, ry)


def _rank_correlation(rx: np.ndarray, ry: np.ndarray) -> tuple[int, float, float]:
    """(n, rho, two-sided p) from centred ranks: Pearson's r and Student's t, n - 2 dof,
    as ``scipy.stats.spearmanr``."""
    n = rx.size
    rho = float(np.dot(rx, ry) / math.sqrt(np.dot(rx, rx) * np.dot(ry, ry)))
    rho = max(-1.0, min(1.0, rho))
    t = (rho * math.sqrt((n - 2) / ((1.0 + rho) * (1.0 - rho))) if abs(rho) < 1
         else math.copysign(math.inf, rho))
    return n, rho, float(2.0 * stats.t.sf(abs(t), n - 2))
