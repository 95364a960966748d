"""Constant columns and identities: what a table of statistics should not repeat.

A column whose finite values differ by less than :data:`CONSTANT_RTOL` of their magnitude
is constant to the precision of the simulation (a closed-form margin evaluated at the same
operating point in every run varies by ~1e-14 relative from round-off): percentiles or
correlations of it describe round-off, so a report names it once with its value.

An *identity* is a column that is another column (or a constant) times a power of a design
parameter, exactly, within every group of runs: the delay margin as a length of hole is
the margin in minutes times the ROP, the loops' delay as a length is the sensor offset.
Its correlation with that parameter is 1 by construction and says nothing about the model;
a column that is another times a constant (the margin in feet at one ROP) repeats the
other's correlations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["CONSTANT_RTOL", "Identity", "constant_columns", "find_identity",
           "relative_spread"]

#: Relative spread (max - min) / max(|max|, |min|) below which a column is constant.
CONSTANT_RTOL = 1e-9
#: Fewest finite rows per group for an identity to be claimed.
MIN_IDENTITY_ROWS = 3


def _floats(values) -> np.ndarray:
    if isinstance(values, np.ndarray) and values.dtype.kind == "f":
        return values.astype(float, copy=False)  # numbers already (no pandas round trip)
    return pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(dtype=float)


def relative_spread(values) -> float:
    """``(max - min) / max(|max|, |min|)`` over the finite values (0 when all are 0; NaN
    without finite values)."""
    v = _floats(values)
    v = v[np.isfinite(v)]
    if not v.size:
        return math.nan
    lo, hi = float(v.min()), float(v.max())
    scale = max(abs(lo), abs(hi))
    return 0.0 if scale == 0.0 else (hi - lo) / scale


def constant_columns(frame: pd.DataFrame, columns: Sequence[str], by: str | None = None,
                     rtol: float = CONSTANT_RTOL) -> dict[str, dict]:
    """The columns that are constant within every group (or have no finite value in any).

    A column is constant in a group when every row of the group is finite and their
    :func:`relative_spread` is below ``rtol``, or when no row is finite.  A column finite in
    some rows only is not constant (its missing values mean something: a run that never
    settled).

    Returns
    -------
    dict
        column -> {group: value} for the constant columns, in the order of ``columns``;
        the value is the median (NaN: no finite value in the group).  Without ``by`` the
        one group is ``None``.
    """
    keys = frame[by].to_numpy() if by is not None else np.full(len(frame), None)
    groups = list(dict.fromkeys(keys.tolist()))
    out: dict[str, dict] = {}
    for c in columns:
        v = _floats(frame[c])
        values = {}
        for g in groups:
            x = v[keys == g]
            fin = np.isfinite(x)
            if not fin.any():
                values[g] = math.nan
            elif fin.all() and relative_spread(x) < rtol:
                values[g] = float(np.median(x))
            else:
                break
        else:
            out[c] = values
    return out


@dataclass(frozen=True)
class Identity:
    """``column = factor * other * parameter**power`` within every group (``other`` empty:
    ``column = factor * parameter**power``; ``power`` 0 and ``parameter`` empty:
    ``column = factor * other``); ``factor`` is per group."""

    column: str
    other: str
    parameter: str
    power: int
    factors: dict


def find_identity(frame: pd.DataFrame, column: str, others: Sequence[str],
                  parameters: Sequence[str], by: str | None = None,
                  rtol: float = CONSTANT_RTOL) -> Identity | None:
    """The first identity ``column = c * other * parameter**(+-1)`` or ``column = c *
    other`` that holds in every group (constant ``c`` per group to ``rtol``), trying a
    constant ``other`` first; None when there is none.

    Only rows where every factor is finite and non-zero count, and each group needs
    :data:`MIN_IDENTITY_ROWS` of them and a parameter that varies in it (a constant
    parameter makes every constant column an "identity").
    """
    keys = frame[by].to_numpy() if by is not None else np.full(len(frame), None)
    groups = list(dict.fromkeys(keys.tolist()))
    y = _floats(frame[column])
    for other in ("", *[o for o in others if o != column]):
        q = _floats(frame[other]) if other else np.ones(len(frame))
        # another column times a constant (no parameter) first, then times a parameter
        tries = [("", 0)] if other else []
        tries += [(p, power) for p in parameters for power in (1, -1)]
        for p, power in tries:
            x = _floats(frame[p]) if p else np.full(len(frame), 2.0)
            factors = {}
            for g in groups:
                sel = keys == g
                xs, qs, ys = x[sel], q[sel], y[sel]
                ok = (np.isfinite(xs) & np.isfinite(qs) & np.isfinite(ys) & (xs != 0)
                      & (qs != 0))
                flat = bool(p) and not relative_spread(xs[ok]) > rtol
                if ok.sum() < MIN_IDENTITY_ROWS or flat:
                    break
                ratio = ys[ok] / (qs[ok] * xs[ok] ** power)
                if not relative_spread(ratio) < rtol:
                    break
                factors[g] = float(np.median(ratio))
            else:
                return Identity(column, other, p, power, factors)
    return None
