"""Position guidance, compiled: the line-of-sight law of :mod:`drillctl.wellpath.guidance`
(its equations G1-G4) on the kernels' plan tables, for the LFM and HFM kernels.

The plan is read from its table (:mod:`.layout`: ``plan_md_ft`` and ``plan_geom``, rows
every 1 ft and at every station): the position by cubic Hermite interpolation of the rows'
positions and tangents (P' = t; error below kappa^3 (1 ft)^4 / 384), the tangent and the
toolface frame linearly (the plan's curvature times (1 ft)^2 / 8); beyond the last row
(and before the first) the plan goes on straight along its end direction.  The closest
point is the fixed point of s <- s + (x^ - P(s)) . t(s) from the previous one.

Only :mod:`math`, :mod:`numba` and the kernel modules :mod:`.layout` and :mod:`.control`
are used.
"""

from __future__ import annotations

import math

from numba import njit

from . import layout as L
from .control import plan_row

#: Closest-point iterations per evaluation, and the step below which they stop [ft].
S_ITER = 8
S_TOL_FT = 1e-10


@njit(cache=True)
def plan_point(s, k, md, geom, n):
    """The plan's position, tangent, high-side and right vectors at plan MD ``s``; returns
    (row, P, t, h, r) with each vector a 3-tuple (TVD, north, east)."""
    k = plan_row(s, k, md, n)
    g = geom
    if s <= md[0] or s >= md[n - 1]:  # straight beyond the ends
        e = 0 if s <= md[0] else n - 1
        d = s - md[e]
        t = (g[e, L.G_T], g[e, L.G_T + 1], g[e, L.G_T + 2])
        p = (g[e, L.G_TVD] + d * t[0], g[e, L.G_NORTH] + d * t[1], g[e, L.G_EAST] + d * t[2])
        return (k, p, t, (g[e, L.G_H], g[e, L.G_H + 1], g[e, L.G_H + 2]),
                (g[e, L.G_R], g[e, L.G_R + 1], g[e, L.G_R + 2]))
    dm = md[k + 1] - md[k]
    th = (s - md[k]) / dm
    t2 = th * th
    t3 = t2 * th
    w00 = 2.0 * t3 - 3.0 * t2 + 1.0
    w10 = (t3 - 2.0 * t2 + th) * dm
    w01 = 3.0 * t2 - 2.0 * t3
    w11 = (t3 - t2) * dm
    a = g[k]
    b = g[k + 1]
    p = (w00 * a[L.G_TVD] + w10 * a[L.G_T] + w01 * b[L.G_TVD] + w11 * b[L.G_T],
         w00 * a[L.G_NORTH] + w10 * a[L.G_T + 1] + w01 * b[L.G_NORTH] + w11 * b[L.G_T + 1],
         w00 * a[L.G_EAST] + w10 * a[L.G_T + 2] + w01 * b[L.G_EAST] + w11 * b[L.G_T + 2])
    t = (a[L.G_T] + th * (b[L.G_T] - a[L.G_T]),
         a[L.G_T + 1] + th * (b[L.G_T + 1] - a[L.G_T + 1]),
         a[L.G_T + 2] + th * (b[L.G_T + 2] - a[L.G_T + 2]))
    h = (a[L.G_H] + th * (b[L.G_H] - a[L.G_H]),
         a[L.G_H + 1] + th * (b[L.G_H + 1] - a[L.G_H + 1]),
         a[L.G_H + 2] + th * (b[L.G_H + 2] - a[L.G_H + 2]))
    r = (a[L.G_R] + th * (b[L.G_R] - a[L.G_R]),
         a[L.G_R + 1] + th * (b[L.G_R + 1] - a[L.G_R + 1]),
         a[L.G_R + 2] + th * (b[L.G_R + 2] - a[L.G_R + 2]))
    return k, p, t, h, r


@njit(cache=True)
def los(x0, x1, x2, s, k, look, delta, psi_max, md, inc, azi, geom, n, shift):
    """The line-of-sight reference for the known position (x0, x1, x2) [ft] (G2-G4).

    ``s``, ``k``: the previous closest point [ft] and its row; ``look``, ``delta``,
    ``psi_max``: L, Delta [ft] and the intercept cap [rad]; ``md``, ``inc``, ``azi``,
    ``geom``, ``n``: the plan's table row; ``shift``: the run's azimuth branch.

    Returns (r_inc, r_azi, s*, row of s*, inc_p, azi_p): the reference [rad], the closest
    point and the plan's own attitude at s* + L (the table's, on the run's branch).
    """
    for _ in range(S_ITER):
        k, p, t, h, r = plan_point(s, k, md, geom, n)
        ds = (x0 - p[0]) * t[0] + (x1 - p[1]) * t[1] + (x2 - p[2]) * t[2]
        s += ds
        if abs(ds) <= S_TOL_FT:
            break
    k, p, t, h, r = plan_point(s, k, md, geom, n)
    e0 = x0 - p[0]
    e1 = x1 - p[1]
    e2 = x2 - p[2]
    e_hs = e0 * h[0] + e1 * h[1] + e2 * h[2]
    e_rt = e0 * r[0] + e1 * r[1] + e2 * r[2]
    mag = math.sqrt(e_hs * e_hs + e_rt * e_rt)
    scale = 1.0
    if mag > delta * math.tan(psi_max):  # atan(|e| / Delta) above the cap
        scale = math.tan(psi_max) * delta / mag
    ka, _, ta, _, _ = plan_point(s + look, k, md, geom, n)
    kq = plan_row(s + look, ka, md, n)
    q = s + look
    if q <= md[0]:
        inc_p, azi_p = inc[0], azi[0]
    elif q >= md[n - 1]:
        inc_p, azi_p = inc[n - 1], azi[n - 1]
    else:
        f = (q - md[kq]) / (md[kq + 1] - md[kq])
        inc_p = inc[kq] + f * (inc[kq + 1] - inc[kq])
        azi_p = azi[kq] + f * (azi[kq + 1] - azi[kq])
    azi_p += shift
    v0 = delta * ta[0] - scale * (e_hs * h[0] + e_rt * r[0])
    v1 = delta * ta[1] - scale * (e_hs * h[1] + e_rt * r[1])
    v2 = delta * ta[2] - scale * (e_hs * h[2] + e_rt * r[2])
    r_inc = math.atan2(math.sqrt(v1 * v1 + v2 * v2), v0)
    a = math.atan2(v2, v1)
    # the azimuth on the branch of the plan's (a difference in [-pi, pi))
    r_azi = azi_p + ((a - azi_p + math.pi) % (2.0 * math.pi) - math.pi)
    return r_inc, r_azi, s, k, inc_p, azi_p


@njit(cache=True)
def station_step(p0, p1, p2, t0, t1, t2, dmd, inc_m, azi_m):
    """Minimum curvature from a station (position p, direction t) over ``dmd`` [ft] to a
    measured station (inc_m, azi_m) [rad] (G1); returns its position and direction."""
    si = math.sin(inc_m)
    u0 = math.cos(inc_m)
    u1 = si * math.cos(azi_m)
    u2 = si * math.sin(azi_m)
    c0 = u0 - t0
    c1 = u1 - t1
    c2 = u2 - t2
    beta = 2.0 * math.asin(min(1.0, 0.5 * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)))
    if beta < 1e-4:
        rf = 1.0 + beta * beta / 12.0
    else:
        rf = 2.0 / beta * math.tan(0.5 * beta)
    w = 0.5 * dmd * rf
    return p0 + w * (t0 + u0), p1 + w * (t1 + u1), p2 + w * (t2 + u2), u0, u1, u2


@njit(cache=True)
def next_station(q, md, geom, n):
    """The MD of the first plan station deeper than ``q`` [ft] (+inf: none), from the
    table's ``G_NEXT_STATION`` column."""
    r = plan_row(q, 0, md, n)
    nxt = geom[r, L.G_NEXT_STATION]
    while nxt <= q:  # q on or past a station row: the one after it
        r += 1
        if r >= n:
            return math.inf
        nxt = geom[r, L.G_NEXT_STATION]
    return nxt
