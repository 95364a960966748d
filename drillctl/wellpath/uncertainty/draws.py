"""One run's drawn survey errors: the ISCWSA error terms as a Monte Carlo draws them.

For a run, every measurement term of the model (all terms but the Rev5 curvature terms
XCLA and XCLH) gets a value v = sigma z, z standard normal: one z for the whole run for a
systematic or global term, a new z at every survey station for a random term.  The kernels
turn the true station into the measured one with
:func:`drillctl.kernels.survey_errors.measured_station` (``weight_ids`` and ``field`` from
:func:`kernel_arrays`, the station's row of :func:`draw_terms`).

The curvature terms are left out: they model how far the minimum-curvature arc between
two stations lies from the hole really drilled, which a simulated run has itself (its true
path is integrated, its surveyed path is minimum curvature over the measured stations).
The covariance of what is drawn is :func:`measurement_covariance`.  The slot allowance of
a surface-rooted Rev5 well (:mod:`.propagation`) is not drawn either: runs start from a
tie-in, whose position and attitude are exact.

Randomness: the draws come from the run's seed through a stream of their own,
``SeedSequence(run seed, spawn_key=(ERROR_STREAM,))``, beside the MWD noise stream of
:mod:`drillctl.wellpath.survey`, so that neither moves the other draws of a run.  The
correlated terms are drawn first, then the random ones station by station: station j's
values do not depend on how many stations are drawn.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ...kernels import survey_errors as kse
from .propagation import ErrorModel, station_covariance
from .terms import Term

#: Spawn key of the error-model stream under a run's seed.
ERROR_STREAM = 0x15C5


def measurement_terms(em: ErrorModel) -> tuple[Term, ...]:
    """The terms a run draws (every term with a weighting function)."""
    return tuple(t for t in em.terms if t.weight >= 0)


def kernel_arrays(em: ErrorModel) -> tuple[np.ndarray, np.ndarray]:
    """(weight_ids int64 [T], field float64 [kse.FIELD_SIZE]) for the compiled station."""
    ids = np.array([t.weight for t in measurement_terms(em)], dtype=np.int64)
    field = np.empty(kse.FIELD_SIZE)
    field[kse.GRAVITY] = em.gravity_m_per_s2
    field[kse.B_TOTAL] = em.b_total_nT
    field[kse.DIP] = em.dip_rad
    field[kse.DECLINATION] = em.declination_rad
    field[kse.CONVERGENCE] = em.convergence_rad
    return ids, field


def error_rng(run_seed: int) -> np.random.Generator:
    """The error-model generator of a run (its own stream under the run's seed)."""
    return np.random.default_rng(np.random.SeedSequence(run_seed, spawn_key=(ERROR_STREAM,)))


def draw_terms(em: ErrorModel, run_seed: int, n_stations: int) -> np.ndarray:
    """Drawn term values v [n_stations, T] of one run (units of each term's magnitude).

    Columns follow :func:`measurement_terms`; a systematic or global column is constant.
    """
    terms = measurement_terms(em)
    sigma = np.array([t.magnitude for t in terms])
    corr = np.array([t.correlated for t in terms], dtype=bool)
    rng = error_rng(run_seed)
    z_corr = rng.standard_normal(int(corr.sum()))
    z_rand = rng.standard_normal((n_stations, int((~corr).sum())))
    values = np.empty((n_stations, len(terms)))
    values[:, corr] = z_corr
    values[:, ~corr] = z_rand
    values *= sigma
    return values


def draw_batch(em: ErrorModel, run_seeds, n_stations: int) -> np.ndarray:
    """:func:`draw_terms` for a batch of runs: C-contiguous float64 [n_runs, n_stations, T]."""
    return np.ascontiguousarray(np.stack([draw_terms(em, int(s), n_stations)
                                          for s in run_seeds]))


def measurement_covariance(em: ErrorModel, md_ft, inc_rad, azi_rad, tvd_ft=None
                           ) -> np.ndarray:
    """Covariance [n, 3, 3] (ft^2, north-east-vertical) of what a run draws: the model
    without its curvature terms and without the slot allowance."""
    return station_covariance(replace(em, slot_allowance=False), md_ft, inc_rad, azi_rad,
                              tvd_ft, terms=measurement_terms(em))


def station_values(em: ErrorModel, run_seed: int, n_stations: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """A run's drawn errors as the compiled station takes them, one column per weighting
    function: (weight_ids int64 [W], values float64 [n_stations, W]).

    The terms that share a weighting function (the declination terms, the field terms) act
    on a station as the sum of their values (the station's errors are linear in the
    values), so their drawn values are summed: W is the number of distinct weighting
    functions of the model (25 for the 27 terms of Rev4 and for the 33 drawn of Rev5.11).
    """
    values = draw_terms(em, run_seed, n_stations)
    ids = np.array([t.weight for t in measurement_terms(em)], dtype=np.int64)
    distinct, col = np.unique(ids, return_inverse=True)
    out = np.zeros((n_stations, distinct.size))
    for j in range(distinct.size):
        out[:, j] = values[:, col == j].sum(axis=1)
    return distinct, out
