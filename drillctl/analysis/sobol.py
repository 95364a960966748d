"""Sobol' indices of a ``method = "saltelli"`` design, with bootstrap intervals.

:func:`sobol_availability` says whether a design has the structure the estimators need;
:func:`sobol_sensitivity` computes first-order and total indices per grid point from the
runs table (``scipy.stats.sobol_indices`` on the design's A, B and AB_i blocks) with a
percentile-bootstrap interval over the rows of the blocks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from ..run_status import OK
from .runs import MARGIN_COLUMNS, controller_order, metric_columns

__all__ = ["SOBOL_COLUMNS", "sobol_availability", "sobol_sensitivity"]


def sobol_availability(method: str | None, n_sampled: int) -> tuple[bool, str]:
    """Whether Sobol indices (``scipy.stats.sobol_indices``) can be computed from a design.

    ``scipy.stats.sobol_indices`` estimates first-order and total indices with the
    Saltelli/Jansen estimators, which need the function evaluated on two independent sample
    matrices A and B *and* on the d hybrid matrices AB_i (A with column i taken from B):
    n (d + 2) evaluations in that structure.  Only ``method = "saltelli"``
    (:mod:`drillctl.study.design`) plans that structure (see :func:`sobol_sensitivity`);
    methods random, lhs and sobol draw a single n x d sample matrix, so the indices are not
    available from such a study and the rank correlations are reported instead.

    Returns
    -------
    (available, reason) : tuple of (bool, str)
        The reason is empty when available.
    """
    if n_sampled == 0:
        return False, "the study samples no parameter (no [montecarlo.params])."
    if method == "saltelli":
        return True, ""
    how = f"method = {method!r}" if method else "its sampling method"
    return False, (
        "not available for this design: scipy.stats.sobol_indices needs the model evaluated "
        "on two independent sample matrices A, B and the hybrid matrices AB_i "
        f"(n (d + 2) runs in the Saltelli structure, here d = {n_sampled}); the study's "
        f"design ({how}) draws a single sample matrix. Spearman rank correlations are "
        "shown instead."
    )


#: Columns of :func:`sobol_sensitivity`.
SOBOL_COLUMNS = ("controller", "grid_index", "metric", "parameter", "n", "first_order",
                 "first_low", "first_high", "total_order", "total_low", "total_high", "note")


def sobol_sensitivity(
    runs: pd.DataFrame,
    n: int,
    parameters: Sequence[str],
    metrics: Sequence[str] | None = None,
    confidence: float | None = 0.95,
    n_resamples: int = 999,
    seed: int = 0,
) -> pd.DataFrame:
    """Sobol' first-order and total indices of each metric, per grid point, from a
    ``method = "saltelli"`` study.

    The runs of one grid point, ordered by ``sample_index``, are the blocks A (samples
    ``[0, n)``), B (``[n, 2n)``) and AB_i (``[(2 + i) n, (3 + i) n)``) of
    :mod:`drillctl.study.design`; for each metric they give ``f_A`` (1, n), ``f_B`` (1, n)
    and ``f_AB`` (d, 1, n), passed to ``scipy.stats.sobol_indices(func=..., n=n)``
    (estimators ``saltelli_2010``: first order S_i = mean(f_B (f_AB_i - f_A)) / V, Saltelli
    et al. 2010; total S_Ti = mean((f_A - f_AB_i)^2) / 2V, Jansen 1999; V the variance of
    f_A and f_B pooled).  A grid point fixes the controller and every swept key, so the
    indices are per grid point; when the grid varies only the controller that is one set of
    indices per controller.  Grid points are never pooled: a mixture over swept keys is not
    a Saltelli structure in the sampled keys.

    A metric is left out (NaN indices and a ``note``) at a grid point where any of the
    n (d + 2) evaluations is missing, not ``ok`` or non-finite (a settling time of a run that
    never settles), or where it is constant over A and B (V = 0): the estimators need every
    evaluation of the structure.

    Parameters
    ----------
    runs : DataFrame
        The runs table (``grid_index``, ``sample_index``, ``status``, ``controller``, the
        metric columns).
    n : int
        Base sample size (:attr:`drillctl.study.points.Design.saltelli`).
    parameters : sequence of str
        The d sampled keys, in the design's column order.
    metrics : sequence of str, optional
        Default :func:`metric_columns`.
    confidence : float or None
        Level of a percentile bootstrap interval over the n rows of the blocks (resampling
        rows of A, B and every AB_i together, as ``SobolResult.bootstrap`` does); None for
        no interval.
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Seed of the bootstrap generator (``numpy.random.default_rng(seed)``), so that a
        report is reproducible.

    Returns
    -------
    DataFrame
        Columns :data:`SOBOL_COLUMNS`, one row per (grid point, metric, parameter); ``n`` is
        the number of evaluations used, n (d + 2).
    """
    if metrics is None:  # loop margins are closed-form functions of the operating point
        metrics = [m for m in metric_columns(runs) if m not in MARGIN_COLUMNS]
    metrics = list(metrics)
    d = len(parameters)
    total = n * (d + 2)
    order = {k: i for i, k in enumerate(controller_order(runs))}
    groups = sorted(runs.groupby("grid_index", sort=True),
                    key=lambda gs: (order.get(_controller(gs[1]), len(order)), gs[0]))
    rows = []
    for g, sub in groups:
        ctl = _controller(sub)
        sub = sub.drop_duplicates("sample_index").set_index("sample_index")
        sub = sub.reindex(np.arange(total))
        ok = (sub["status"].astype(str) == OK).to_numpy()
        for m in metrics:
            y = pd.to_numeric(sub[m], errors="coerce").to_numpy(dtype=float)
            bad = int(np.sum(~(ok & np.isfinite(y))))
            base = {"controller": ctl, "grid_index": int(g), "metric": m}
            if bad:
                note = f"not available: {bad} non-finite evaluations"
                rows += [_sobol_row(base, p, total, note=note) for p in parameters]
                continue
            f_a, f_b = y[None, :n], y[None, n:2 * n]
            f_ab = y[2 * n:].reshape(d, 1, n)
            if not np.var(np.concatenate([f_a, f_b])) > 0:
                note = "not available: the metric is constant over A and B"
                rows += [_sobol_row(base, p, total, note=note) for p in parameters]
                continue
            res = stats.sobol_indices(func={"f_A": f_a, "f_B": f_b, "f_AB": f_ab}, n=n)
            s1 = np.asarray(res.first_order, dtype=float).reshape(d)
            st = np.asarray(res.total_order, dtype=float).reshape(d)
            ci = (_sobol_bootstrap(f_a[0], f_b[0], f_ab[:, 0], confidence, n_resamples, seed)
                  if confidence is not None else np.full((4, d), math.nan))
            for i, p in enumerate(parameters):
                rows.append(_sobol_row(base, p, total, s1[i], st[i], ci[:, i]))
    return pd.DataFrame(rows, columns=list(SOBOL_COLUMNS))


def _controller(sub: pd.DataFrame) -> str:
    if "controller" not in sub.columns or sub["controller"].isna().all():
        return ""
    return str(sub["controller"].dropna().iloc[0])


def _sobol_row(base: dict, parameter: str, n: int, s1: float = math.nan,
               st: float = math.nan, ci=(math.nan,) * 4, note: str = "") -> dict:
    return {**base, "parameter": parameter, "n": n, "first_order": float(s1),
            "first_low": float(ci[0]), "first_high": float(ci[1]), "total_order": float(st),
            "total_low": float(ci[2]), "total_high": float(ci[3]), "note": note}


def _sobol_bootstrap(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray, confidence: float,
                     n_resamples: int, seed: int) -> np.ndarray:
    """Percentile bootstrap interval of the saltelli_2010 indices: rows first_low,
    first_high, total_low, total_high; one column per parameter.

    The same estimators as ``scipy.stats.sobol_indices(method="saltelli_2010")``,
    vectorised over the resamples (``SobolResult.bootstrap`` calls the estimator once per
    resample and draws from the global numpy generator).
    """
    n = f_a.size
    idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))
    a, b, ab = f_a[idx], f_b[idx], f_ab[:, idx]  # (R, n), (R, n), (d, R, n)
    var = np.var(np.concatenate([a, b], axis=1), axis=1)  # (R,)
    with np.errstate(divide="ignore", invalid="ignore"):  # a resample may be constant
        s1 = np.mean(b * (ab - a), axis=-1) / var
        st = 0.5 * np.mean((a - ab) ** 2, axis=-1) / var
    tail = 50.0 * (1.0 - confidence)
    q = (tail, 100.0 - tail)
    out = np.empty((4, f_ab.shape[0]))
    for k, est in enumerate((s1, st)):  # (d, R)
        for i, row in enumerate(est):
            row = row[np.isfinite(row)]
            out[2 * k:2 * k + 2, i] = np.percentile(row, q) if row.size else math.nan
    return out
