"""The LFM kernel's delayed measurement: cubic Hermite reads of the stored trajectory.

The history holds, at every step, the value and the derivative of inc, azi and sin(inc)
(and, with a Smith predictor, of the model's states); a read at time t_m combines the two
rows around it with the Hermite weights of its position in the interval (O(h^4): the RK4
scheme keeps fourth order for constant delays).  Survey stations are read the same way.
"""

from __future__ import annotations

import math

from numba import njit

from .lfm_simd import (
    FASTMATH,
    JIT,
    LANES,
    X_MA_T,
    X_MA_T1,
    X_MA_TH,
    X_MI_T,
    X_MI_T1,
    X_MI_TH,
    X_MS_T,
    X_MS_T1,
    X_MS_TH,
    X_SIN0,
    X_TV,
)
from .survey_errors import measured_station

# history columns: value and derivative of inc, azi, sin(inc) at every step
H_INC, H_AZI, H_SIN, H_DINC, H_DAZI, H_DSIN = range(6)
# Smith-model history columns (a separate array, one row only for a batch without predictor)
H_PI, H_PA, H_DPI, H_DPA = range(4)


@njit(cache=True, fastmath=FASTMATH)
def hermite_weights(theta, h):
    t2 = theta * theta
    t3 = t2 * theta
    return (2.0 * t3 - 3.0 * t2 + 1.0, (t3 - 2.0 * t2 + theta) * h, 3.0 * t2 - 2.0 * t3,
            (t3 - t2) * h)


@njit(**JIT)
def measure(tm, n_avail, h, hist, lane, inc0, azi0, sin0):
    """Delayed measurement (inc, azi, sin inc) of one lane at time tm from its history.

    ``n_avail`` is the last stored index; times past it are extrapolated from the last
    interval (only when the delay is shorter than the step).
    """
    if tm <= 0.0 or n_avail <= 0:
        return inc0, azi0, sin0
    s = tm / h
    j = int(s)
    if j >= n_avail:
        j = n_avail - 1
    return weighted(hist, j, hermite_weights(s - j, h), lane)


@njit(**JIT)
def measure_model(tm, n_avail, h, hist, lane):
    """The Smith model's (inc, azi) of one lane at time tm from its history (0 before the
    run: the model starts at 0), as :func:`measure`."""
    if tm <= 0.0 or n_avail <= 0:
        return 0.0, 0.0
    s = tm / h
    j = int(s)
    if j >= n_avail:
        j = n_avail - 1
    return weighted_model(hist, j, hermite_weights(s - j, h), lane)


@njit(inline="always", **JIT)
def weighted_model(hist, j, w, lane):
    """Hermite combination (constant-delay mode) of the Smith model's inc, azi."""
    a = hist[j]
    b = hist[j + 1]
    return ((w[0] * a[H_PI, lane] + w[1] * a[H_DPI, lane] + w[2] * b[H_PI, lane]
             + w[3] * b[H_DPI, lane]),
            (w[0] * a[H_PA, lane] + w[1] * a[H_DPA, lane] + w[2] * b[H_PA, lane]
             + w[3] * b[H_DPA, lane]))


@njit(inline="always", **JIT)
def weighted(hist, j, w, lane):
    """Hermite combination (constant-delay mode) of inc, azi, sin at interval j of a lane."""
    a = hist[j]
    b = hist[j + 1]
    return ((w[0] * a[H_INC, lane] + w[1] * a[H_DINC, lane] + w[2] * b[H_INC, lane]
             + w[3] * b[H_DINC, lane]),
            (w[0] * a[H_AZI, lane] + w[1] * a[H_DAZI, lane] + w[2] * b[H_AZI, lane]
             + w[3] * b[H_DAZI, lane]),
            (w[0] * a[H_SIN, lane] + w[1] * a[H_DSIN, lane] + w[2] * b[H_SIN, lane]
             + w[3] * b[H_DSIN, lane]))


@njit(**JIT)
def take_station(z, o, n_avail, h, hist, sv, n_sv, k, t, inc0, azi0, t_pos, md0, depth, rop_t,
                 rop_v, rop_n, r, draw_ids, draw_n, draw_field, draw_values, stations):
    """Survey mode: the stations taken by time t, in order (read from the history's rows
    up to ``n_avail``); the latest becomes the measurement of every stage until the next;
    returns the next station's index.

    Each station reads the attitude the bit had at the station's time ``sv[k, 1]``; with
    drawn ISCWSA errors (``draw_n[r]`` > 0 weighting functions) its true depth (the ROP
    schedule's integral from ``md0`` and the lane's segment depths ``depth``) and attitude
    are turned into the measured ones by :func:`.survey_errors.measured_station` (station
    0, the tie-in, exact; its TVD the lane's TVD at ``t_pos`` projected along the station's
    direction to its depth), then the additive errors ``sv[k, 2:4]`` added.  Every station
    taken is written to ``stations[r, k]`` (measured MD [ft], inclination, azimuth
    [rad])."""
    W = LANES
    a = 0.0
    b = 0.0
    md_pos = _md_at_time(t_pos, md0, depth, rop_t, rop_v, rop_n)
    while k < n_sv and t >= sv[k, 0]:
        a, b, _ = measure(sv[k, 1], n_avail, h, hist, o, inc0, azi0, z[X_SIN0 * W + o])
        md_st = _md_at_time(sv[k, 1], md0, depth, rop_t, rop_v, rop_n)
        md_meas = md_st
        n_w = draw_n[r]
        if n_w > 0 and k > 0:
            course = md_st - _md_at_time(sv[k - 1, 1], md0, depth, rop_t, rop_v, rop_n)
            md_meas, a, b = measured_station(
                md_st, z[X_TV * W + o] - (md_pos - md_st) * math.cos(a), a, b, course,
                draw_ids[r, :n_w], draw_values[r, k, :n_w], draw_field[r])
        a += sv[k, 2]
        b += sv[k, 3]
        stations[r, k, 0] = md_meas
        stations[r, k, 1] = a
        stations[r, k, 2] = b
        k += 1
    c = math.sin(a)
    for x in (X_MI_T, X_MI_TH, X_MI_T1):
        z[x * W + o] = a
    for x in (X_MA_T, X_MA_TH, X_MA_T1):
        z[x * W + o] = b
    for x in (X_MS_T, X_MS_TH, X_MS_T1):
        z[x * W + o] = c
    return k


@njit(inline="always", **JIT)
def _md_at_time(t, md0, depth, rop_t, rop_v, rop_n):
    """The bit's measured depth [ft] at time t (the ROP schedule's exact integral; the
    segment searched from the first)."""
    k = 0
    while k + 1 < rop_n and rop_t[k + 1] <= t:
        k += 1
    return md0 + depth[k] + rop_v[k] * (t - rop_t[k])
