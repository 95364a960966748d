"""MWD surveys: station depths, the sensor offset, and measurement noise.

A survey station is taken every ``interval`` of hole from the run's start depth (the start
included).  The D&I sensor sits ``sensor_offset`` behind the bit, so the station at depth D
is taken when the *bit* is at D + sensor_offset and it measures the attitude at D.  Each
measurement is the true attitude plus a constant bias plus zero-mean normal noise:

    inc_meas_j = inc(D_j) + inc_bias + inc_noise * N(0, 1)
    azi_meas_j = azi(D_j) + azi_bias + azi_noise * N(0, 1)

(``inc_noise``, ``azi_noise``: 1 sigma).  The noise comes from the run's own seed, through
a stream of its own (:data:`SURVEY_STREAM`, a spawn key of ``SeedSequence(run seed)``), so
that it does not shift the other draws of the run (the random formation uses
``default_rng(run seed)`` itself).  A study gives every Monte Carlo sample its own run seed
and every grid point the same ones: survey noise is independent between samples and shared
across grid points (common random numbers), like every other random input.

:func:`draw_batch` returns the draws for a batch of runs as C-contiguous float64 arrays
[n_runs, n_stations], ready for a kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..hash_omit import HASH_OMIT

if TYPE_CHECKING:
    from .uncertainty.propagation import ErrorModel

#: Spawn key of the survey-noise stream under a run's seed.
SURVEY_STREAM = 0x5E5E


@dataclass(frozen=True)
class Survey:
    """Survey programme and MWD error model (internal units: ft, rad).

    Attributes
    ----------
    interval_ft : float
        Hole drilled between stations (e.g. 90 ft, one stand).
    inc_noise_rad, azi_noise_rad : float
        1-sigma random error of each measurement.
    inc_bias_rad, azi_bias_rad : float
        Constant error of every measurement.
    error_model : ErrorModel or None
        The ISCWSA error model of the stations (``[survey.error_model]``): the covariance of
        the run's surveyed positions; None: none.
    draw_errors : bool
        Draw the error model's terms into the stations (``draw = true``,
        :mod:`drillctl.wellpath.uncertainty.draws`), on top of the noise and bias above.
    """

    interval_ft: float
    inc_noise_rad: float = 0.0
    azi_noise_rad: float = 0.0
    inc_bias_rad: float = 0.0
    azi_bias_rad: float = 0.0
    error_model: ErrorModel | None = field(default=None, metadata={HASH_OMIT: None})
    draw_errors: bool = field(default=False, metadata={HASH_OMIT: False})


def station_depths(start_md_ft: float, end_md_ft: float, interval_ft: float) -> np.ndarray:
    """Depths [ft] of the stations start, start + interval, ... up to ``end_md_ft``."""
    if not interval_ft > 0.0:
        raise ValueError("interval_ft must be positive")
    n = int(math.floor((end_md_ft - start_md_ft) / interval_ft * (1.0 + 1e-12))) + 1
    return start_md_ft + interval_ft * np.arange(max(n, 0))


def bit_depths_at_stations(station_md_ft, sensor_offset_ft: float) -> np.ndarray:
    """Bit depths [ft] at which the stations are taken (the sensor is behind the bit)."""
    return np.asarray(station_md_ft, dtype=float) + sensor_offset_ft


def noise_rng(run_seed: int) -> np.random.Generator:
    """The survey-noise generator of a run (its own stream under the run's seed)."""
    return np.random.default_rng(np.random.SeedSequence(run_seed, spawn_key=(SURVEY_STREAM,)))


def draw(survey: Survey, run_seed: int, n_stations: int) -> tuple[np.ndarray, np.ndarray]:
    """Measurement errors (bias + noise) [rad] of one run's ``n_stations`` stations.

    Returns
    -------
    inc_err_rad, azi_err_rad : ndarray [n_stations]
    """
    # one (inc, azi) pair per station, in station order: station j's errors do not depend
    # on how many stations are drawn
    z = noise_rng(run_seed).standard_normal((n_stations, 2))
    return (survey.inc_bias_rad + survey.inc_noise_rad * z[:, 0],
            survey.azi_bias_rad + survey.azi_noise_rad * z[:, 1])


def draw_batch(surveys, run_seeds, n_stations: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`draw` for a batch of runs: C-contiguous float64 [n_runs, n_stations] each.

    Parameters
    ----------
    surveys : sequence of Survey [n_runs]
    run_seeds : sequence of int [n_runs]
    n_stations : int
        Stations per run (the largest any run of the batch can reach).
    """
    n = len(run_seeds)
    inc = np.empty((n, n_stations))
    azi = np.empty((n, n_stations))
    for r, (sv, seed) in enumerate(zip(surveys, run_seeds, strict=True)):
        inc[r], azi[r] = draw(sv, int(seed), n_stations)
    return inc, azi
