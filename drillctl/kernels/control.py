"""What both batch kernels share: the attitude controller and the sensor's delayed time.

Kept in one place so that the LFM kernel (continuous controller, every RK4 stage) and the
HFM kernel (controller sampled once per drilling cycle) implement the same eqs (56)-(61)
and the same eq (72) delay.  Plain numba functions, inlined into their callers (the LFM
kernel vectorises them: no branches on the compensator, only arithmetic selects).
"""

from __future__ import annotations

import math

from numba import njit

HALF_PI = 0.5 * math.pi


@njit(cache=True, inline="always")
def control_law(inc_m, azi_m, sin_m, zi, za, r_i, r_a, g, kpi, kii, kpa, kia, cq, ce,
                sin0, inv_sin0):
    """PI / QBPI virtual controls from the measured attitude, eqs (56)-(61).

    Parameters
    ----------
    inc_m, azi_m : float
        Measured (delayed) inclination and azimuth [rad].
    sin_m : float
        sin(inc_m) (the LFM passes its interpolated value).
    zi, za : float
        Integrals of the inclination and azimuth errors [rad min].
    r_i, r_a : float
        Targets [rad].
    g : float
        Gain scale (1, or 1/(a 1 min) for gain_basis per-a).
    kpi, kii, kpa, kia : float
        Gains [-], [1/min].
    cq, ce : float
        1.0 selects the quasi-bilinear (U_azi = U~_azi / x3, docs/paper.md 3.4) or the exact
        (U_azi = U~_azi sin(inc_m)) compensator; both 0: none (Panchal's PI).
    sin0, inv_sin0 : float
        sin and 1/sin of the initial inclination (x3's operating point).

    Returns
    -------
    u_inc, u_azi, e_inc, e_azi : float
        Unsaturated virtual controls [-] and errors [rad].
    """
    e_i = r_i - inc_m
    e_a = r_a - azi_m
    u_i = g * (kpi * e_i + kii * zi)
    u_t = g * (kpa * e_a + kia * za)
    num = u_t * sin_m if ce > 0.5 else u_t
    x3 = inv_sin0 - HALF_PI * (sin_m - sin0)
    u_a = num / x3 if cq > 0.5 else num
    return u_i, u_a, e_i, e_a


@njit(cache=True)
def rop_segment(t, rop_t, n_seg):
    """Index of the piecewise-constant ROP segment in force at time ``t`` [min]."""
    k = 0
    for j in range(1, n_seg):
        if rop_t[j] <= t:
            k = j
    return k


@njit(cache=True)
def sensor_time_min(t, k, fixed_delay, d_t, rop_t, rop_v, depth):
    """Time t_m whose attitude the sensor reads at ``t`` [min] (eq 72 generalised).

    ``fixed_delay >= 0``: t - fixed_delay.  Otherwise depth-based: the t_m with
    depth(t) - depth(t_m) = d_t, for the piecewise-constant ROP ``rop_t``/``rop_v`` whose
    segment at ``t`` is ``k`` and whose depth at each segment start is ``depth``.  A
    non-positive result means "before the run": the sensor reads the initial attitude.
    """
    if fixed_delay >= 0.0:
        return t - fixed_delay
    target = depth[k] + rop_v[k] * (t - rop_t[k]) - d_t
    if target <= 0.0:
        return target / rop_v[0]
    j = k
    while j > 0 and depth[j] > target:
        j -= 1
    return rop_t[j] + (target - depth[j]) / rop_v[j]


@njit(cache=True, inline="always")
def plan_row(q, k, md, n):
    """The row of the table ``md`` (first ``n`` entries, increasing) whose interval holds
    ``q`` (md[k] <= q < md[k + 1], clamped to the table), walked from row ``k``: forward
    as the bit drills, back for the exact events of the LFM, which go back and forth in
    time."""
    while k > 0 and md[k] > q:
        k -= 1
    while k + 2 < n and md[k + 1] <= q:
        k += 1
    return k


@njit(cache=True, inline="always")
def plan_reference(q, k, md, inc, azi, n):
    """The tabulated plan's attitude at measured depth ``q`` [ft] (the reference).

    Linear interpolation between the table rows around ``q`` (:func:`drillctl.wellpath.
    plan.table`; constant before the first and beyond the last row).  ``k`` is the row the
    previous look-up ended in (:func:`plan_row` walks from it); returns (k, inc, azi).
    """
    k = plan_row(q, k, md, n)
    if q <= md[0]:
        return k, inc[0], azi[0]
    if q >= md[n - 1]:
        return k, inc[n - 1], azi[n - 1]
    f = (q - md[k]) / (md[k + 1] - md[k])
    return k, inc[k] + f * (inc[k + 1] - inc[k]), azi[k] + f * (azi[k + 1] - azi[k])
