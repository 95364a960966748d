"""Drawn ISCWSA survey errors: the compiled station against the linear model, and a Monte
Carlo of a fixed path against the model's covariance.

The Monte Carlo (no control loop): a J-shaped path with a turn, surveyed every 95 ft from a
tie-in at 1000 ft to 8600 ft; each run draws its terms from its own seed, the measured
stations come from the compiled kernel, and the surveyed position at TD is minimum
curvature over the measured stations from the tie-in.  The model is first order in the
errors; minimum curvature is not: surveyed-minus-true has a second-order mean of the
order of sigma^2 / L (measured: 0.4 ft along the minor axis of a 60 x 22 x 7 ft
ellipsoid), which with 2000 runs is 2-4 standard errors along the 7 ft axis.  So each
seed's draws are used twice, as z and -z (antithetic pairs): the odd part
(e(z) - e(-z)) / 2 is the first-order response (third-order error), the even part
(e(z) + e(-z)) / 2 the second-order bias.

H0: the odd part is N(0, Sigma), Sigma the model's covariance of the drawn terms.  Over
N = 1000 pairs (S = sum e e^T / N about the known mean 0):

* covariance: the likelihood-ratio statistic N (tr(S Sigma^-1) - ln det(S Sigma^-1) - 3),
  asymptotically chi^2 with 6 degrees of freedom;
* mean: N ebar^T Sigma^-1 ebar, chi^2 with 3 degrees of freedom.

Each is refused above its 0.999 quantile (22.46 and 16.27): the false-alarm rate of a
correct implementation is 0.1 % per statistic and seed set (the seeds are fixed, so the
test is deterministic; measured: LR 2.7 and 5.6, T2 2.9 and 2.4 for Rev4 and Rev5.11).
The relative sampling error of the variances is sqrt(2/N) = 4.5 %.  The even part's mean
is checked against its second-order scale: below 2 sigma_major^2 / L.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from spread import CHI2_3_0999, CHI2_6_0999, spread_statistics

from drillctl.kernels import survey_errors as kse
from drillctl.wellpath import mincurve as mc
from drillctl.wellpath.plan import WellPlan, resample
from drillctl.wellpath.uncertainty import draws
from drillctl.wellpath.uncertainty.propagation import ErrorModel, station_covariance
from drillctl.wellpath.uncertainty.terms import MODELS

HEADER = dict(latitude_rad=math.radians(58.0), b_total_nT=51000.0,
              dip_rad=math.radians(71.0), declination_rad=math.radians(2.5),
              convergence_rad=math.radians(-0.8), gravity_m_per_s2=9.8156)


def fixed_path():
    plan = WellPlan((1000.0, 1500.0, 2500.0, 4000.0, 5000.0, 8600.0),
                    tuple(map(math.radians, (5.0, 5.0, 40.0, 40.0, 55.0, 55.0))),
                    tuple(map(math.radians, (30.0, 30.0, 30.0, 30.0, 80.0, 80.0))))
    cols = resample(plan, 95.0)
    return (cols["md_ft"], np.radians(cols["inc_deg"]), np.radians(cols["azi_deg"]),
            cols["tvd_ft"])


def test_station_errors_are_the_linear_model():
    """One term at a time at a thousandth of its sigma: (dMD, dI, dA sin I) of the compiled
    station equal the value times the weights, to the second-order part (the angles are
    below 1e-5 rad: 1e-5 relative)."""
    md, inc, azi, tvd = fixed_path()
    for model in MODELS:
        em = ErrorModel(model, **HEADER)
        ids, field = draws.kernel_arrays(em)
        for j, wid in enumerate(ids):
            values = np.zeros(ids.size)
            values[j] = 1e-3 * draws.measurement_terms(em)[j].magnitude
            k = 40
            m, i, a = kse.measured_station(md[k], tvd[k], inc[k], azi[k], md[k] - md[k - 1],
                                           ids, values, field)
            w = kse.term_weight(wid, md[k] * 0.3048, tvd[k] * 0.3048, inc[k],
                                azi[k] + field[kse.CONVERGENCE],
                                azi[k] + field[kse.CONVERGENCE] - field[kse.DECLINATION],
                                (md[k] - md[k - 1]) * 0.3048, field[kse.GRAVITY],
                                field[kse.B_TOTAL], field[kse.DIP])
            got = np.array([(m - md[k]) * 0.3048, i - inc[k], (a - azi[k]) * math.sin(inc[k])])
            np.testing.assert_allclose(got, values[j] * np.array(w), rtol=1e-4, atol=1e-10)  # phi^2


def test_a_vertical_station_stays_defined():
    """XYM3 at a vertical station tilts the hole by its value towards true north, which
    is at grid azimuth -convergence (its weights (cos A_true, -sin A_true) with the grid
    azimuth of a vertical station taken as 0)."""
    em = ErrorModel("ISCWSA MWD Rev4", **HEADER)
    ids, field = draws.kernel_arrays(em)
    values = np.zeros(ids.size)
    values[[t.code for t in draws.measurement_terms(em)].index("XYM3")] = 0.002
    m, i, a = kse.measured_station(100.0, 100.0, 0.0, 1.3, 90.0, ids, values, field)
    assert m == 100.0
    assert i == pytest.approx(0.002, rel=1e-14)
    assert a == pytest.approx(-HEADER["convergence_rad"], abs=1e-15)


def test_draws_are_per_run_per_station_and_reproducible():
    em = ErrorModel("ISCWSA MWD Rev5.11", **HEADER)
    terms = draws.measurement_terms(em)
    v = draws.draw_terms(em, 7, 30)
    corr = np.array([t.correlated for t in terms])
    assert v.shape == (30, len(terms))
    np.testing.assert_array_equal(v[:, corr], np.broadcast_to(v[0, corr], v[:, corr].shape))
    assert np.all(np.std(v[:, ~corr], axis=0) > 0.0)
    np.testing.assert_array_equal(draws.draw_terms(em, 7, 10), v[:10])  # prefix-stable
    assert not np.array_equal(draws.draw_terms(em, 8, 30), v)
    batch = draws.draw_batch(em, [7, 8], 30)
    assert batch.flags["C_CONTIGUOUS"] and batch.dtype == np.float64
    np.testing.assert_array_equal(batch[0], v)


@pytest.mark.parametrize("model", list(MODELS))
def test_monte_carlo_spread_at_td_is_the_model_covariance(model):
    md, inc, azi, tvd = fixed_path()
    em = ErrorModel(model, **HEADER)
    ids, field = draws.kernel_arrays(em)
    true_pos = mc.positions(md, inc, azi)[0][-1]
    n_pairs = 1000
    odd = np.empty((n_pairs, 3))
    even = np.empty((n_pairs, 3))
    for r in range(n_pairs):
        values = draws.draw_terms(em, 1000 + r, md.size)
        e = []
        for sign in (1.0, -1.0):
            m, i, a = kse.measured_stations(md, tvd, inc, azi, ids, sign * values, field)
            e.append((mc.positions(m, i, a)[0][-1] - true_pos)[[1, 2, 0]])  # -> (N, E, V)
        odd[r] = 0.5 * (e[0] - e[1])
        even[r] = 0.5 * (e[0] + e[1])
    sigma = draws.measurement_covariance(em, md, inc, azi, tvd)[-1]
    full = station_covariance(em, md, inc, azi, tvd)[-1]
    if model == "ISCWSA MWD Rev4":  # nothing left out: no curvature terms, MD 0 not reached
        np.testing.assert_allclose(sigma, full, rtol=1e-12)
    else:
        assert np.trace(sigma) < np.trace(full)  # the curvature terms are not drawn
    lr, t2 = spread_statistics(odd, sigma)
    assert lr < CHI2_6_0999, lr
    assert t2 < CHI2_3_0999, t2
    major = np.linalg.eigvalsh(sigma)[-1]
    assert np.linalg.norm(even.mean(axis=0)) < 2.0 * major / (md[-1] - md[0])
