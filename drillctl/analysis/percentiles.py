"""Percentiles over the finite values of a column, per group.

numpy's default ("linear") interpolation, as :meth:`pandas.Series.quantile` does, over the
*finite* values only; the ``n`` of each row says how many values that is (a settling time
is NaN when a run never settles, so its percentiles describe the runs that did settle).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

__all__ = ["DEFAULT_PERCENTILES", "finite", "grouped_percentiles", "percentile_name"]

DEFAULT_PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)


def finite(values) -> np.ndarray:
    """The finite values of ``values`` as float64 (non-numbers become NaN and drop out)."""
    v = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(dtype=float)
    return v[np.isfinite(v)]


def percentile_name(p: float) -> str:
    """Column name of a percentile: 5 -> ``p5``, 2.5 -> ``p2.5``."""
    return f"p{p:g}"


def grouped_percentiles(frame: pd.DataFrame, columns: Sequence[str], by: str,
                        groups: Sequence, percentiles: Sequence[float] = DEFAULT_PERCENTILES
                        ) -> pd.DataFrame:
    """Percentiles of each column per group, over the finite values.

    Parameters
    ----------
    frame : DataFrame
        Holds ``by`` and ``columns``.
    columns : sequence of str
    by : str
        The grouping column.
    groups : sequence
        The groups, in the order of the rows.
    percentiles : sequence of float
        In percent.

    Returns
    -------
    DataFrame
        One row per (column, group): ``column, group, n, p5, ...`` (``n`` finite values;
        percentiles NaN when n = 0).
    """
    q = np.asarray(percentiles, dtype=float)
    names = [percentile_name(p) for p in q]
    rows = []
    keys = frame[by].to_numpy()
    for c in columns:
        for g in groups:
            v = finite(frame.loc[keys == g, c])
            vals = np.percentile(v, q) if v.size else np.full(q.shape, np.nan)
            rows.append({"column": c, "group": g, "n": int(v.size),
                         **dict(zip(names, map(float, vals), strict=True))})
    return pd.DataFrame(rows, columns=["column", "group", "n", *names])
