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
)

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
def take_station(z, o, n_avail, h, hist, sv, n_sv, k, t, inc0, azi0):
    """Survey mode: the latest station taken by time t becomes the measurement of every
    stage until the next (read from the history's rows up to ``n_avail``); returns the next
    station's index."""
    W = LANES
    while k + 1 < n_sv and t >= sv[k + 1, 0]:
        k += 1
    a, b, _ = measure(sv[k, 1], n_avail, h, hist, o, inc0, azi0, z[X_SIN0 * W + o])
    a += sv[k, 2]
    b += sv[k, 3]
    c = math.sin(a)
    for x in (X_MI_T, X_MI_TH, X_MI_T1):
        z[x * W + o] = a
    for x in (X_MA_T, X_MA_TH, X_MA_T1):
        z[x * W + o] = b
    for x in (X_MS_T, X_MS_TH, X_MS_T1):
        z[x * W + o] = c
    return k + 1
