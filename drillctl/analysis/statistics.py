"""A named statistic of a metric over the runs of a design: ``mean``, ``median``, ``min``,
``max`` or a percentile ``pNN`` (``p95``, ``p99.5``).

Percentiles are numpy's default (``method = "linear"``: for ``n`` sorted values ``v`` the
q-th percentile is ``v[i] + (h - i) (v[i + 1] - v[i])`` with ``h = (n - 1) q / 100`` and
``i = floor(h)``), ``median`` the 50th.  A value that is not a number (a settling time of
a run that never settles) counts as the worst value: ``+inf`` for a statistic to keep low,
``-inf`` for one to keep high; a percentile that interpolates towards an infinite value is
infinite.  The mean sums the values in the order given: callers pass the runs in design
order (``point_index``), so that the same runs give the same number bit for bit.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

__all__ = ["STATISTICS", "Statistic", "parse_statistic"]

#: The statistics by name (``pNN`` stands for any percentile 0 <= NN <= 100).
STATISTICS = ("mean", "median", "min", "max", "pNN")
_PERCENTILE = re.compile(r"^p(\d+(?:\.\d+)?)$")


@dataclass(frozen=True)
class Statistic:
    """A statistic of a sample.

    Attributes
    ----------
    name : str
        As written (``"p95"``, ``"mean"``).
    q : float or None
        The percentile 0..100 (``median``: 50), None for mean, min and max.
    """

    name: str
    q: float | None = None

    def of(self, values, worst: float = math.inf) -> float:
        """The statistic of ``values`` (1-D, in design order), NaN counted as ``worst``.

        Parameters
        ----------
        values : array_like [n]
        worst : float
            ``+inf`` (the statistic is to be kept low) or ``-inf`` (kept high).
        """
        v = np.asarray(values, dtype=np.float64)
        if v.size == 0:
            return math.nan
        if np.isnan(v).any():
            v = np.where(np.isnan(v), worst, v)
        if self.name == "mean":
            return float(np.mean(v))
        if self.name == "min":
            return float(np.min(v))
        if self.name == "max":
            return float(np.max(v))
        if np.isfinite(v).all():
            return float(np.percentile(v, self.q))
        s = np.sort(v)
        h = (s.size - 1) * self.q / 100.0
        i = math.floor(h)
        if h == i:
            return float(s[i])
        if not (np.isfinite(s[i]) and np.isfinite(s[i + 1])):  # towards an infinite value
            return float(s[i + 1]) if np.isinf(s[i + 1]) else float(s[i])
        return float(np.percentile(s, self.q))


def parse_statistic(text: object) -> Statistic:
    """A :class:`Statistic` from its name.

    Raises
    ------
    ValueError
        For anything but mean, median, min, max or pNN with 0 <= NN <= 100 (the message
        says what is expected).
    """
    expected = "expected mean, median, min, max or a percentile pNN (p95, p99.5)"
    if not isinstance(text, str):
        raise ValueError(f"{expected}, got {text!r}")
    if text in ("mean", "min", "max"):
        return Statistic(text)
    if text == "median":
        return Statistic(text, 50.0)
    m = _PERCENTILE.match(text)
    if m and 0.0 <= float(m[1]) <= 100.0:
        return Statistic(text, float(m[1]))
    raise ValueError(f"unknown statistic {text!r}; {expected}")
