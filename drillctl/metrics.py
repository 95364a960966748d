"""Per-run step-response metrics from recorded time series, vectorised over a batch.

For each channel c in (inc, azi) the step is s = r - theta(0) and the error e(t) = r - theta(t)
[rad].  The settling band is b = max(0.02 |s|, BAND_FLOOR_RAD) (2 % of the step; the floor
keeps a zero step, i.e. attitude hold, meaningful).  On the recorded grid:

``settling_time_min``
    first time after which |e| stays <= b to the end of the run; NaN if |e| > b at the end.
``overshoot_pct``
    max over t of -e sign(s) / |s| * 100, clipped at 0 (how far past the target); NaN for s = 0.
``rise_time_min``
    time from 10 % to 90 % of the step (first crossings); NaN if 90 % is never reached.
``iae_rad_min``, ``ise_rad2_min``
    integral of |e| and of e^2 over the run (trapezoidal rule on the recorded grid).
``final_abs_error_rad``, ``max_abs_error_rad``
    |e| at the last sample, and its maximum.
``converged``
    |e| <= b over at least the final CONVERGED_TAIL fraction of the run.
``oscillations``
    number of full oscillations: half the count of sign reversals of e between -b and +b
    (a reversal is counted only when e leaves the band on the other side: hysteresis b).

All metrics of a diverged run are computed on its finite part; ``converged`` is then False.
"""

from __future__ import annotations

import numpy as np

from .kernels import layout as L

BAND_FRACTION = 0.02
BAND_FLOOR_RAD = 1e-5
CONVERGED_TAIL = 0.1
CHANNELS = (("inc", L.S_INC), ("azi", L.S_AZI))
METRIC_NAMES = (
    "settling_time_min",
    "overshoot_pct",
    "rise_time_min",
    "iae_rad_min",
    "ise_rad2_min",
    "final_abs_error_rad",
    "max_abs_error_rad",
    "converged",
    "oscillations",
)
#: Unit of each metric column (stored as Parquet field metadata).
METRIC_UNITS = {
    "settling_time_min": "min",
    "overshoot_pct": "%",
    "rise_time_min": "min",
    "iae_rad_min": "rad*min",
    "ise_rad2_min": "rad^2*min",
    "final_abs_error_rad": "rad",
    "max_abs_error_rad": "rad",
    "converged": "",
    "oscillations": "",
}
#: Per-run well-path columns (:func:`drillctl.wellpath.metrics.run_metrics`; NaN for a run
#: without a plan) and their units; DLS and tortuosity over 100 ft courses.
PLAN_METRIC_UNITS = {
    "max_plan_distance_ft": "ft",
    "final_plan_distance_ft": "ft",
    "max_dls_deg_per_100ft": "deg/100ft",
    "unwanted_curvature_deg": "deg",
    "unwanted_curvature_pct_of_plan": "%",
}


def _first_true(mask: np.ndarray) -> np.ndarray:
    """Index of the first True per row, -1 where none."""
    idx = np.argmax(mask, axis=1)
    return np.where(mask.any(axis=1), idx, -1)


def _trapezoids(y: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """``0.5 * (y[:, 1:] + y[:, :-1]) * dt``, computed in one array: [n, m - 1]."""
    out = np.add(y[:, 1:], y[:, :-1])
    out *= 0.5
    out *= dt
    return out


def channel_metrics(
    t_min: np.ndarray, theta_rad: np.ndarray, target_rad: np.ndarray, initial_rad: np.ndarray
) -> dict[str, np.ndarray]:
    """Metrics of one channel for a batch.

    Parameters
    ----------
    t_min : ndarray [m]
        Record times [min] (common to the batch).
    theta_rad : ndarray [n, m]
        Angle time series [rad]; NaN after divergence.
    target_rad, initial_rad : ndarray [n]
        Target and initial angle [rad].

    Returns
    -------
    dict of ndarray [n]
        Keys of :data:`METRIC_NAMES`.
    """
    n, m = theta_rad.shape
    step = target_rad - initial_rad
    band = np.maximum(BAND_FRACTION * np.abs(step), BAND_FLOOR_RAD)
    e = target_rad[:, None] - theta_rad
    finite = np.isfinite(e)
    n_fin = finite.sum(axis=1)
    last = np.maximum(n_fin - 1, 0)
    rows = np.arange(n)
    abs_e = np.abs(e)
    a0 = np.where(finite, abs_e, 0.0)  # |e|, 0 where not finite (the integrals')
    abs_e[~finite] = np.nan
    complete = n_fin == m

    outside = np.where(finite, abs_e > band[:, None], True)
    # last index outside the band; settled after it
    rev = outside[:, ::-1]
    last_out = np.where(rev.any(axis=1), m - 1 - np.argmax(rev, axis=1), -1)
    settle_idx = last_out + 1
    settling = np.where(settle_idx < m, t_min[np.minimum(settle_idx, m - 1)], np.nan)
    settling = np.where(complete, settling, np.nan)

    sgn = np.sign(step)
    # a maximum over the finite samples (-inf where none: NaN, as nanmax would give)
    peak = np.max(np.where(finite, -e * sgn[:, None], -np.inf), axis=1)
    peak[np.isneginf(peak)] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        over = peak / np.abs(step)
    overshoot = np.where(step != 0, np.clip(over * 100.0, 0.0, None), np.nan)

    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(finite, 1.0 - e / step[:, None], -np.inf)  # progress 0 -> 1
    i10 = _first_true(frac >= 0.1)
    i90 = _first_true(frac >= 0.9)
    rise = np.where((i10 >= 0) & (i90 >= 0) & (step != 0), t_min[i90] - t_min[i10], np.nan)

    dt = np.diff(t_min)
    iae = np.sum(_trapezoids(a0, dt), axis=1)
    ise = np.sum(_trapezoids(np.square(a0, out=a0), dt), axis=1)

    final = abs_e[rows, last]
    max_err = np.max(np.where(finite, abs_e, -np.inf), axis=1)

    tail_start = t_min[-1] * (1.0 - CONVERGED_TAIL)
    converged = complete & np.isfinite(settling) & (settling <= tail_start)

    # oscillations: sign reversals with hysteresis +-band
    state = (e > band[:, None]).view(np.int8) - (e < -band[:, None]).view(np.int8)
    state[~finite] = 0
    # carry the last side left (+1/-1) through the in-band samples, count the side changes
    last = np.maximum.accumulate(np.where(state != 0, np.arange(m), 0), axis=1)
    side = np.take_along_axis(state, last, axis=1)
    flip = (side[:, 1:] != side[:, :-1]) & (side[:, 1:] != 0) & (side[:, :-1] != 0)
    reversals = flip.sum(axis=1).astype(np.int64)
    return {
        "settling_time_min": settling,
        "overshoot_pct": overshoot,
        "rise_time_min": rise,
        "iae_rad_min": iae,
        "ise_rad2_min": ise,
        "final_abs_error_rad": final,
        "max_abs_error_rad": max_err,
        "converged": converged,
        "oscillations": reversals // 2,
    }


def batch_metrics(
    t_min: np.ndarray, rec: np.ndarray, target: np.ndarray, initial: np.ndarray
) -> dict[str, np.ndarray]:
    """Metrics of both channels for a batch, keys ``"{channel}_{metric}"``.

    Parameters
    ----------
    t_min : ndarray [m]
        Record times [min].
    rec : ndarray [n, m, layout.N_SIGNALS]
        Recorded signals (layout.S_*).
    target, initial : ndarray [n, 2]
        (inc, azi) target and initial attitude [rad].
    """
    t = np.asarray(t_min, dtype=float)
    out: dict[str, np.ndarray] = {}
    for c, (name, col) in enumerate(CHANNELS):
        for k, v in channel_metrics(t, rec[:, :, col], target[:, c], initial[:, c]).items():
            out[f"{name}_{k}"] = v
    return out


def max_duty(rec: np.ndarray, kdls_rad_per_ft: np.ndarray) -> np.ndarray:
    """Largest recorded curvature demand of each run as a multiple of K_dls, U_dls / K_dls.

    Above 1 only for an LFM run whose demand is not clipped (``controller.saturate =
    false``): it is what the controller asked of a tool that delivers at most K_dls.  The
    HFM clips the duty in every cycle (at most 1).  Taken at the records (the kernels'
    ``saturated_share`` counts every step); NaN for a run without a finite record.

    Parameters
    ----------
    rec : ndarray [n, m, layout.N_SIGNALS]
    kdls_rad_per_ft : ndarray [n]
    """
    duty = rec[:, :, L.S_DLS] / np.asarray(kdls_rad_per_ft, dtype=float)[:, None]
    duty = np.where(np.isfinite(duty), duty, -np.inf)
    top = duty.max(axis=1, initial=-np.inf)
    return np.where(np.isfinite(top), top, np.nan)
