"""Position guidance in the LFM kernel: the known position, the survey polyline and the
law's evaluation (:mod:`.guidance`) for a lane with ``layout.GUIDANCE`` position.

Known position x^ (:mod:`drillctl.wellpath.guidance`, G1-G2):

* survey stations: at each take the station's measured attitude extends the polyline by
  minimum curvature (``X_GP*``, ``X_GT*``, ``X_GMD``: the last station's position,
  direction and MD; before the first take the start point with the initial attitude), and
  x^ = P_k + (MD_bit - MD_k) t_k;
* continuous: the position the bit had at the sensor's time t_m, read from the position
  history (values and rates every step, cubic Hermite as the attitude's), plus d_t along
  the measured direction; before the run the hole behind the start is straight along the
  initial attitude.

Evaluations.  With exact events (``EVENTS``) the law is evaluated at every RK4 stage.  With
a fixed step it is evaluated every ``X_GDT`` of time (:data:`GUIDE_FT` of hole at the start
ROP), and the reference of each step, held over it as the attitude guidance's, is the
plan's attitude at s*(t + h/2) + L from the table plus the law's correction delta = r -
plan: s* and delta extrapolated by the quadratic through the last three evaluations (an
error of the order of the third derivative of delta along the hole times GUIDE_FT cubed);
after a restart (t = 0, a survey station taken, where x^ jumps) the evaluations come one
step apart, then two, four ... up to X_GDT.  The plan's own kinks are thus read at the
step's depth as with attitude guidance.
"""

from __future__ import annotations

import math

from numba import njit

from . import layout as L
from .control import sensor_time_min
from .guidance import los, next_station, station_step
from .lfm_history import hermite_weights
from .lfm_lanes import advance
from .lfm_simd import (
    JIT,
    LANES,
    X_C,
    X_CA,
    X_DELTA,
    X_DT,
    X_EA,
    X_EA0,
    X_EV,
    X_G1A,
    X_G1I,
    X_G1S,
    X_G1T,
    X_G2A,
    X_G2I,
    X_G2S,
    X_G2T,
    X_G3A,
    X_G3I,
    X_G3S,
    X_G3T,
    X_GCA0,
    X_GCA1,
    X_GCA2,
    X_GCI0,
    X_GCI1,
    X_GCI2,
    X_GCS0,
    X_GCS1,
    X_GCS2,
    X_GDT,
    X_GGAP,
    X_GK,
    X_GMD,
    X_GN,
    X_GNEXT,
    X_GP0,
    X_GP1,
    X_GP2,
    X_GS,
    X_GS0,
    X_GT0,
    X_GT1,
    X_GT2,
    X_GUIDE,
    X_LOOK,
    X_MA_T,
    X_MA_T1,
    X_MA_TH,
    X_MD0,
    X_MI_T,
    X_MI_T1,
    X_MI_TH,
    X_NO,
    X_NO0,
    X_PSI,
    X_RA_T,
    X_RA_T1,
    X_RA_TH,
    X_RI_T,
    X_RI_T1,
    X_RI_TH,
    X_S,
    X_SA,
    X_SHIFT,
    X_TEV,
    X_TV,
    X_TV0,
)

#: Hole drilled between two evaluations of the law with a fixed step [ft].
GUIDE_FT = 2.0
# position history columns: TVD, north, east and their rates
P_TV, P_NO, P_EA, P_DTV, P_DNO, P_DEA = range(6)


@njit(**JIT)
def read_position(hp, tm, n_avail, h, o, x0, x1, x2, v0, d0, d1, d2):
    """The bit's position at time ``tm`` from the position history of lane ``o`` (rows up
    to ``n_avail``; cubic Hermite), or before the run the hole behind the start point
    (x0, x1, x2), straight along the initial direction (d0, d1, d2) drilled at ``v0``."""
    if tm <= 0.0 or n_avail <= 0:
        return x0 + v0 * tm * d0, x1 + v0 * tm * d1, x2 + v0 * tm * d2
    s = tm / h
    j = int(s)
    if j >= n_avail:
        j = n_avail - 1
    w00, w10, w01, w11 = hermite_weights(s - j, h)
    a = hp[j]
    b = hp[j + 1]
    return (w00 * a[P_TV, o] + w10 * a[P_DTV, o] + w01 * b[P_TV, o] + w11 * b[P_DTV, o],
            w00 * a[P_NO, o] + w10 * a[P_DNO, o] + w01 * b[P_NO, o] + w11 * b[P_DNO, o],
            w00 * a[P_EA, o] + w10 * a[P_DEA, o] + w01 * b[P_EA, o] + w11 * b[P_DEA, o])


@njit(**JIT)
def polyline_start(z, o, x0, x1, x2, md0, inc0, azi0):
    """The survey polyline before the first take: the start point, the initial attitude."""
    W = LANES
    z[X_GP0 * W + o] = x0
    z[X_GP1 * W + o] = x1
    z[X_GP2 * W + o] = x2
    si = math.sin(inc0)
    z[X_GT0 * W + o] = math.cos(inc0)
    z[X_GT1 * W + o] = si * math.cos(azi0)
    z[X_GT2 * W + o] = si * math.sin(azi0)
    z[X_GMD * W + o] = md0


@njit(**JIT)
def polyline_take(z, o, md_station, inc_m, azi_m):
    """A station taken: the polyline extended to it by minimum curvature (G1)."""
    W = LANES
    p0, p1, p2, t0, t1, t2 = station_step(
        z[X_GP0 * W + o], z[X_GP1 * W + o], z[X_GP2 * W + o], z[X_GT0 * W + o],
        z[X_GT1 * W + o], z[X_GT2 * W + o], md_station - z[X_GMD * W + o], inc_m, azi_m)
    z[X_GP0 * W + o] = p0
    z[X_GP1 * W + o] = p1
    z[X_GP2 * W + o] = p2
    z[X_GT0 * W + o] = t0
    z[X_GT1 * W + o] = t1
    z[X_GT2 * W + o] = t2
    z[X_GMD * W + o] = md_station


@njit(**JIT)
def surveyed_position(z, o, md_bit):
    """(G1): the last measured station projected straight to the bit at ``md_bit``."""
    W = LANES
    d = md_bit - z[X_GMD * W + o]
    return (z[X_GP0 * W + o] + d * z[X_GT0 * W + o], z[X_GP1 * W + o] + d * z[X_GT1 * W + o],
            z[X_GP2 * W + o] + d * z[X_GT2 * W + o])


@njit(**JIT)
def sensed_position(z, o, sx0, sx1, sx2, inc_m, azi_m):
    """(G2): the sensor's position (sx0, sx1, sx2) projected over d_t along the measured
    direction."""
    W = LANES
    d = z[X_DT * W + o]
    si = math.sin(inc_m)
    return (sx0 + d * math.cos(inc_m), sx1 + d * si * math.cos(azi_m),
            sx2 + d * si * math.sin(azi_m))


@njit(**JIT)
def evaluate(z, o, x0, x1, x2, md, inc, azi, geom, n):
    """The law at the known position (x0, x1, x2) from the lane's last closest point;
    returns (r_inc, r_azi, s*, row, inc_p, azi_p) (:func:`.guidance.los`)."""
    W = LANES
    return los(x0, x1, x2, z[X_GS * W + o], int(z[X_GK * W + o]), z[X_LOOK * W + o],
               z[X_DELTA * W + o], z[X_PSI * W + o], md, inc, azi, geom, n,
               z[X_SHIFT * W + o])


@njit(**JIT)
def keep_evaluation(z, o, t, s, k, d_inc, d_azi):
    """The fixed step's cadence: the evaluation at ``t`` becomes the newest of its three
    points, the next one is due one interval later (the interval doubling from one step up
    to ``X_GDT`` after a restart)."""
    W = LANES
    for a, b in ((X_G3T, X_G2T), (X_G3S, X_G2S), (X_G3I, X_G2I), (X_G3A, X_G2A),
                 (X_G2T, X_G1T), (X_G2S, X_G1S), (X_G2I, X_G1I), (X_G2A, X_G1A)):
        z[a * W + o] = z[b * W + o]
    z[X_G1T * W + o] = t
    z[X_G1S * W + o] = s
    z[X_G1I * W + o] = d_inc
    z[X_G1A * W + o] = d_azi
    z[X_GN * W + o] = min(3.0, z[X_GN * W + o] + 1.0)
    _fit_cadence(z, o)
    gap = z[X_GGAP * W + o]
    z[X_GNEXT * W + o] = t + gap
    z[X_GGAP * W + o] = min(2.0 * gap, z[X_GDT * W + o])
    z[X_GS * W + o] = s
    z[X_GK * W + o] = k


@njit(**JIT)
def restart_cadence(z, o, h):
    """The cadence from scratch (t = 0, a survey station taken: x^ jumps): evaluate now,
    then one step later, two, four ... up to ``X_GDT``."""
    W = LANES
    z[X_GN * W + o] = 0.0
    z[X_GNEXT * W + o] = -math.inf
    z[X_GGAP * W + o] = h


@njit(**JIT)
def _newton(t1, t2, t3, v1, v2, v3, n):
    """The polynomial through the cadence's ``n`` newest points (t1, v1), (t2, v2),
    (t3, v3) (the value of one, the line through two, the quadratic through three) as
    coefficients (c0, c1, c2) in powers of (t - t1) (Newton's divided differences)."""
    if n < 1.5:
        return v1, 0.0, 0.0
    f12 = (v1 - v2) / (t1 - t2)
    if n < 2.5:
        return v1, f12, 0.0
    f123 = (f12 - (v2 - v3) / (t2 - t3)) / (t1 - t3)
    return v1, f12 + f123 * (t1 - t2), f123


@njit(**JIT)
def _fit_cadence(z, o):
    """The cadence's polynomials (:func:`_newton`) after a new evaluation: kept in the
    lane's ``X_GC*`` so that every step reads them with two multiply-adds each."""
    W = LANES
    n = z[X_GN * W + o]
    t1, t2, t3 = z[X_G1T * W + o], z[X_G2T * W + o], z[X_G3T * W + o]
    for v1, v2, v3, c in ((X_G1S, X_G2S, X_G3S, X_GCS0), (X_G1I, X_G2I, X_G3I, X_GCI0),
                          (X_G1A, X_G2A, X_G3A, X_GCA0)):
        c0, c1, c2 = _newton(t1, t2, t3, z[v1 * W + o], z[v2 * W + o], z[v3 * W + o], n)
        z[c * W + o] = c0
        z[(c + 1) * W + o] = c1
        z[(c + 2) * W + o] = c2


@njit(cache=True, inline="always")
def cadence_at(z, o, t):
    """(s*, delta_inc, delta_azi) at time t extrapolated from the cadence's points: the
    quadratic through the three newest (the line through two, the value of one, after a
    restart), from the coefficients :func:`_fit_cadence` keeps."""
    W = LANES
    d = t - z[X_G1T * W + o]
    return (z[X_GCS0 * W + o] + d * (z[X_GCS1 * W + o] + d * z[X_GCS2 * W + o]),
            z[X_GCI0 * W + o] + d * (z[X_GCI1 * W + o] + d * z[X_GCI2 * W + o]),
            z[X_GCA0 * W + o] + d * (z[X_GCA1 * W + o] + d * z[X_GCA2 * W + o]))


@njit(**JIT)
def known_at(z, o, md_bit, tm, n_avail, h, hp, md_mode, inc_m, azi_m, c0, c1, c2, v0, inc0,
             azi0):
    """x^ of lane ``o`` for a bit at ``md_bit`` whose sensor reads at time ``tm``: surveys
    (mode 3) :func:`surveyed_position`; no delay (mode 0) the bit's current position (c0,
    c1, c2); else the position history at ``tm`` (rows up to ``n_avail``) projected along
    the measured (inc_m, azi_m) (:func:`sensed_position`)."""
    W = LANES
    if md_mode == 3:
        return surveyed_position(z, o, md_bit)
    if md_mode == 0:
        return c0, c1, c2
    si = math.sin(inc0)
    s0, s1, s2 = read_position(hp, tm, n_avail, h, o, z[X_TV0 * W + o], z[X_NO0 * W + o],
                               z[X_EA0 * W + o], v0, math.cos(inc0), si * math.cos(azi0),
                               si * math.sin(azi0))
    return sensed_position(z, o, s0, s1, s2, inc_m, azi_m)


@njit(**JIT)
def guide_init(z, o, p, md0, inc0, azi0, v0, h):
    """A position-guidance lane at t = 0: the law's constants, the survey polyline at the
    start and the cadence of a fixed step (its first evaluation at t = 0)."""
    W = LANES
    z[X_GUIDE * W + o] = 1.0
    z[X_DELTA * W + o] = p[L.CONV_LEN]
    z[X_PSI * W + o] = p[L.MAX_INTERCEPT]
    z[X_LOOK * W + o] = p[L.LOOK_AHEAD]
    z[X_SHIFT * W + o] = p[L.PLAN_AZI_SHIFT]
    z[X_DT * W + o] = p[L.D_T]
    polyline_start(z, o, z[X_TV0 * W + o], z[X_NO0 * W + o], z[X_EA0 * W + o], md0, inc0,
                   azi0)
    z[X_GS * W + o] = md0
    z[X_GS0 * W + o] = md0
    z[X_GK * W + o] = 0.0
    z[X_GDT * W + o] = max(1.0, math.floor(GUIDE_FT / (v0 * h))) * h
    restart_cadence(z, o, h)


@njit(**JIT)
def guide_take(z, o, t_meas, k_seg, md0, depth, rop_t, rop_v, h):
    """A survey station taken (its measurement in the lane's X_MI_T, X_MA_T): the polyline
    extended to the station (its MD: the bit's when it was there, at ``t_meas``) and, with a
    fixed step, the cadence restarted."""
    W = LANES
    k = k_seg
    while k > 0 and rop_t[k] > t_meas:
        k -= 1
    md_st = md0 + depth[k] + rop_v[k] * (t_meas - rop_t[k])
    polyline_take(z, o, md_st, z[X_MI_T * W + o], z[X_MA_T * W + o])
    restart_cadence(z, o, h)


@njit(**JIT)
def _set_ref(z, o, x_i, x_a, ri, ra):
    W = LANES
    z[x_i * W + o] = ri
    z[x_a * W + o] = ra


@njit(**JIT)
def guide_step_start(z, o, i, t, h, hp, hp_every, md_mode, fx, d_t, k_seg, rop_t, rop_v,
                     rop_n, depth,
                     md, inc, azi, geom, n, inc0, azi0):
    """The law at the step start t of a position-guidance lane (its measurement at t
    already in X_MI_T, X_MA_T): with exact events the stage-1 reference (t + h/2 and t + h
    follow in :func:`guide_ahead`); with a fixed step, called at the cadence's time
    (``X_GNEXT``), its next point (the step's reference is then
    :func:`.lfm_steps.plan_targets`', from the cadence)."""
    W = LANES
    md0 = z[X_MD0 * W + o]
    md_t = md0 + depth[k_seg] + rop_v[k_seg] * (t - rop_t[k_seg])
    tm = t - fx if md_mode == 1 else sensor_time_min(t, k_seg, fx, d_t, rop_t, rop_v, depth)
    x0, x1, x2 = known_at(z, o, md_t, tm, (i - 1) // hp_every, h * hp_every, hp, md_mode,
                          z[X_MI_T * W + o],
                          z[X_MA_T * W + o], z[X_TV * W + o], z[X_NO * W + o],
                          z[X_EA * W + o], rop_v[0], inc0, azi0)
    if z[X_EV * W + o] > 0.5:
        ri, ra, s, k, _, _ = evaluate(z, o, x0, x1, x2, md, inc, azi, geom, n)
        z[X_GS * W + o] = s
        z[X_GS0 * W + o] = s
        z[X_GK * W + o] = k
        _set_ref(z, o, X_RI_T, X_RA_T, ri, ra)
        # the reference's kinks ahead: s* + L and s* reaching a plan station, predicted at
        # the ROP in force (lfm_events steps onto them)
        for q in (s + z[X_LOOK * W + o], s):
            nxt = next_station(q, md, geom, n)
            if math.isfinite(nxt):
                z[X_TEV * W + o] = min(z[X_TEV * W + o], t + (nxt - q) / rop_v[k_seg])
        if md_mode == 0:  # x^ is the bit's own position: every stage's, by the event path
            z[X_TEV * W + o] = t
        return
    ri, ra, s, k, ip, ap = evaluate(z, o, x0, x1, x2, md, inc, azi, geom, n)
    keep_evaluation(z, o, t, s, k, ri - ip, ra - ap)


@njit(**JIT)
def guide_ahead(z, o, i, th, t1, h, hp, hp_every, md_mode, fx, d_t, k_seg, rop_t, rop_v,
                rop_n, depth,
                md, inc, azi, geom, n, inc0, azi0):
    """With exact events: the law at t + h/2 and t + h (the references of stages 2-4), from
    the measurements there."""
    W = LANES
    md0 = z[X_MD0 * W + o]
    k = k_seg
    for q in range(2):
        tq = th if q == 0 else t1
        k = advance(k, tq, rop_t, rop_n)
        md_q = md0 + depth[k] + rop_v[k] * (tq - rop_t[k])
        tm = tq - fx if md_mode == 1 else sensor_time_min(tq, k, fx, d_t, rop_t, rop_v, depth)
        mi = z[(X_MI_TH if q == 0 else X_MI_T1) * W + o]
        ma = z[(X_MA_TH if q == 0 else X_MA_T1) * W + o]
        # (without a delay the step is redone by the event path, which reads the stages'
        # positions; this first pass carries the step-start position along its direction)
        vq = rop_v[k] * (tq - th + 0.5 * h)
        x0, x1, x2 = known_at(z, o, md_q, tm, i // hp_every, h * hp_every, hp, md_mode, mi,
                              ma,
                              z[X_TV * W + o] + vq * z[X_C * W + o],
                              z[X_NO * W + o] + vq * z[X_S * W + o] * z[X_CA * W + o],
                              z[X_EA * W + o] + vq * z[X_S * W + o] * z[X_SA * W + o],
                              rop_v[0], inc0, azi0)
        ri, ra, s, kk, _, _ = evaluate(z, o, x0, x1, x2, md, inc, azi, geom, n)
        if q == 0:
            _set_ref(z, o, X_RI_TH, X_RA_TH, ri, ra)
        else:
            _set_ref(z, o, X_RI_T1, X_RA_T1, ri, ra)
            z[X_GS * W + o] = s
            z[X_GK * W + o] = kk
