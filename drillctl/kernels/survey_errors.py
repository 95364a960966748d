"""Survey errors of one station, compiled: the measured depth, inclination and azimuth from
the true ones and a run's drawn ISCWSA error terms.

A run draws its error terms once (:mod:`drillctl.wellpath.uncertainty.draws`): for term j
the value v_j = sigma_j z_j (z_j standard normal; one z for the run for a systematic or
global term, a new one at every station for a random term).  The station's errors are

    dMD = sum_j v_j w_md,j        dI = sum_j v_j w_inc,j        dA sin I = sum_j v_j w_azi,j sin I

with the weights of :func:`drillctl.kernels.survey_weights.term_weight`.  The measured
direction is the true unit direction t turned, by the angle phi = hypot(dI, dA sin I),
towards u = (dI h + (dA sin I) l) / phi, h the high side and l the lateral unit:

    t_meas = cos(phi) t + sin(phi) u

which is exactly (I + dI, A) for an inclination error alone, (I + dI, A + dA) to first
order otherwise, and stays defined at a vertical station (where the azimuth errors of
XYM3, XYM4 and ABXY-TI2 are infinite and the direction error is not).
The azimuth returned is the one nearest the true azimuth (no 2 pi jump); a vertical
station (inclination exactly 0) is taken with azimuth 0, as the covariance takes it.

Units: ft and rad in and out (drillctl's internal units); the weights are evaluated in SI.
``field`` is (gravity [m/s^2], total field [nT], dip [rad], declination [rad],
convergence [rad]); azimuths are grid azimuths (true = grid + convergence).

Nothing here imports the rest of drillctl.
"""

from __future__ import annotations

import math

from numba import njit

from .survey_weights import term_weight as _term_weight_py

M_PER_FT = 0.3048

#: Slots of the ``field`` array.
GRAVITY, B_TOTAL, DIP, DECLINATION, CONVERGENCE = range(5)
FIELD_SIZE = 5

term_weight = njit(cache=True)(_term_weight_py)


@njit(cache=True)
def measured_station(md_ft, tvd_ft, inc, azi, course_ft, weight_ids, values, field):
    """The measured (MD [ft], inclination [rad], azimuth [rad]) of one survey station.

    Parameters
    ----------
    md_ft, tvd_ft : float
        True measured and vertical depth of the station.
    inc, azi : float
        True inclination and (grid) azimuth.
    course_ft : float
        MD from the previous station (> 0; the XYM3E/XYM4E weights).
    weight_ids : int64 [T]
        Weighting-function id of each drawn term.
    values : float64 [T]
        The drawn values v_j of the terms at this station (1 sigma times a standard normal).
    field : float64 [FIELD_SIZE]
        Gravity, total field, dip, declination, convergence.
    """
    a = azi if inc != 0.0 else 0.0
    azi_true = a + field[CONVERGENCE]
    azi_mag = azi_true - field[DECLINATION]
    md_m = md_ft * M_PER_FT
    tvd_m = tvd_ft * M_PER_FT
    course_m = course_ft * M_PER_FT
    d_md = 0.0
    d_inc = 0.0
    d_azs = 0.0
    for j in range(weight_ids.size):
        w_md, w_inc, w_azs = term_weight(weight_ids[j], md_m, tvd_m, inc, azi_true, azi_mag,
                                         course_m, field[GRAVITY], field[B_TOTAL], field[DIP])
        d_md += values[j] * w_md
        d_inc += values[j] * w_inc
        d_azs += values[j] * w_azs
    si, ci = math.sin(inc), math.cos(inc)
    sa, ca = math.sin(a), math.cos(a)
    phi = math.hypot(d_inc, d_azs)
    c = math.cos(phi)
    s = math.sin(phi) / phi if phi > 0.0 else 1.0
    v_n = c * si * ca + s * (d_inc * ci * ca - d_azs * sa)
    v_e = c * si * sa + s * (d_inc * ci * sa + d_azs * ca)
    v_v = c * ci - s * d_inc * si
    inc_meas = math.atan2(math.hypot(v_n, v_e), v_v)
    turn = math.atan2(v_e, v_n) - azi
    turn -= 2.0 * math.pi * math.floor(turn / (2.0 * math.pi) + 0.5)
    return md_ft + d_md / M_PER_FT, inc_meas, azi + turn


@njit(cache=True)
def measured_stations(md_ft, tvd_ft, inc, azi, weight_ids, values, field):
    """:func:`measured_station` at stations 1 .. n-1 of a run; station 0 (the tie-in) is
    exact.

    Parameters
    ----------
    md_ft, tvd_ft, inc, azi : float64 [n]
        True stations.
    weight_ids : int64 [T]
    values : float64 [n, T]
        Drawn values per station (row 0 unused).
    field : float64 [FIELD_SIZE]

    Returns
    -------
    md_ft, inc, azi : float64 [n]
        Measured stations.
    """
    n = md_ft.size
    md_out = md_ft.copy()
    inc_out = inc.copy()
    azi_out = azi.copy()
    for k in range(1, n):
        md_out[k], inc_out[k], azi_out[k] = measured_station(
            md_ft[k], tvd_ft[k], inc[k], azi[k], md_ft[k] - md_ft[k - 1], weight_ids,
            values[k], field)
    return md_out, inc_out, azi_out

