"""Margins of one continuously measured attitude loop, compiled: ``W(j w) e^{-j w tau}`` with
``W(s) = g (kp s + ki) (g1 s + g0)^[r = 2] / (s^r (s + c))``.

One crossover (``|W|`` falls strictly with w for these loops: a product of positive falling
factors), the delay margin from its phase, the gain margins at the phase crossings of odd
multiples of pi nearest to it on each side (over the phase's monotone pieces: its stationary
points are the positive roots of a cubic in ``w^2``), stability without delay by Routh.
Derivations in :mod:`drillctl.stability.sampled`.

Only :mod:`numpy`, :mod:`numba` and :mod:`math` are imported here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .polyroots import illinois_keep, illinois_point, roots3

TWO_PI = 2.0 * math.pi


@njit(cache=True, nogil=True)
def _cont_phase(w, g, kp, ki, c, g1, g0, r, tau):
    """Unwrapped phase of ``W(j w) e^{-j w tau}`` (w > 0)."""
    p = math.atan2(kp * w, ki) - 0.5 * r * math.pi - math.atan2(w, c) - w * tau
    if r == 2:
        p += math.atan2(g1 * w, g0)
    if g < 0.0:
        p += math.pi
    return p


@njit(cache=True, nogil=True)
def _cont_mag(w, g, kp, ki, c, g1, g0, r):
    m = abs(g) * math.hypot(ki, kp * w) / (w ** r * math.hypot(w, c))
    if r == 2:
        m *= math.hypot(g0, g1 * w)
    return m


@njit(cache=True, nogil=True)
def _cont_level_root(u, v, level, g, kp, ki, c, g1, g0, r, tau):
    """w in [u, v] with phase = level (the ends bracket it): Illinois steps in log w."""
    fu = _cont_phase(u, g, kp, ki, c, g1, g0, r, tau) - level
    fv = _cont_phase(v, g, kp, ki, c, g1, g0, r, tau) - level
    if fu == 0.0:
        return u
    if fv == 0.0:
        return v
    lu, lv = math.log(u), math.log(v)
    lm = lu
    side = 0
    for _ in range(200):  # Illinois steps in log w
        ln = illinois_point(lu, lv, fu, fv)
        done = abs(ln - lm) <= 1e-15 * max(1.0, abs(ln))
        lm = ln
        fm = _cont_phase(math.exp(lm), g, kp, ki, c, g1, g0, r, tau) - level
        if fm == 0.0 or done or lv - lu <= 1e-15 * max(1.0, abs(lv)):
            break
        lu, lv, fu, fv, side = illinois_keep(lu, lv, fu, fv, lm, fm, side)
    return math.exp(lm)


@njit(cache=True, nogil=True)
def _cont_stationary(kp, ki, c, g1, g0, r, tau, out):
    """Positive w where the phase is stationary, ascending, into ``out``; returns how many.

    ``psi' = kp ki / D1 + g1 g0 / D2 - c / D3 - tau`` with ``D1 = ki^2 + kp^2 x``,
    ``D2 = g0^2 + g1^2 x`` (r = 2; else 1 and no term), ``D3 = c^2 + x``, ``x = w^2``;
    times ``D1 D2 D3``: a cubic in x."""
    u0, u1 = ki * ki, kp * kp
    if r == 2:
        v0, v1 = g0 * g0, g1 * g1
    else:
        v0, v1 = 1.0, 0.0
    w0, w1 = c * c, 1.0
    # products of the linear factors (ascending)
    d23_0, d23_1, d23_2 = v0 * w0, v0 * w1 + v1 * w0, v1 * w1
    d13_0, d13_1, d13_2 = u0 * w0, u0 * w1 + u1 * w0, u1 * w1
    d12_0, d12_1, d12_2 = u0 * v0, u0 * v1 + u1 * v0, u1 * v1
    d123_0 = d12_0 * w0
    d123_1 = d12_0 * w1 + d12_1 * w0
    d123_2 = d12_1 * w1 + d12_2 * w0
    d123_3 = d12_2 * w1
    kk = kp * ki
    gg = g1 * g0 if r == 2 else 0.0
    q0 = kk * d23_0 + gg * d13_0 - c * d12_0 - tau * d123_0
    q1 = kk * d23_1 + gg * d13_1 - c * d12_1 - tau * d123_1
    q2 = kk * d23_2 + gg * d13_2 - c * d12_2 - tau * d123_2
    q3 = -tau * d123_3
    lead = q3 if q3 != 0.0 else (q2 if q2 != 0.0 else q1)
    if lead == 0.0:
        return 0
    bound = 1.0 + max(abs(q0), abs(q1), abs(q2), abs(q3)) / abs(lead)
    xs = np.empty(3)
    k = roots3(q0, q1, q2, q3, 0.0, bound, xs)
    cnt = 0
    for i in range(k):
        if xs[i] > 0.0:
            out[cnt] = math.sqrt(xs[i])
            cnt += 1
    return cnt


@njit(cache=True, nogil=True)
def _first_level(p_from, p_to):
    """The first odd multiple of pi strictly beyond ``p_from`` towards ``p_to`` if it is
    reached (at most ``p_to``), else nan."""
    if p_to < p_from:
        lv = math.pi + TWO_PI * (math.ceil((p_from - math.pi) / TWO_PI) - 1.0)
        return lv if lv >= p_to else math.nan
    if p_to > p_from:
        lv = math.pi + TWO_PI * (math.floor((p_from - math.pi) / TWO_PI) + 1.0)
        return lv if lv <= p_to else math.nan
    return math.nan


@njit(cache=True, nogil=True)
def _phase_limit(up, g, kp, ki, c, g1, g0, r, tau):
    """The limit of the unwrapped phase as w -> infinity (``up``) or w -> 0+."""
    if up:
        if tau > 0.0:
            return -math.inf
        p = (0.5 * math.pi if kp > 0.0 else (-0.5 * math.pi if kp < 0.0 else
                                                 math.atan2(0.0, ki)))
        if r == 2:
            p += 0.5 * math.pi if g1 > 0.0 else (-0.5 * math.pi if g1 < 0.0 else
                                                 math.atan2(0.0, g0))
        p -= 0.5 * r * math.pi + 0.5 * math.pi
    else:
        p = math.atan2(0.0, ki) if ki != 0.0 else math.copysign(0.5 * math.pi, kp)
        if r == 2:
            p += math.atan2(0.0, g0) if g0 != 0.0 else math.copysign(0.5 * math.pi, g1)
        p -= 0.5 * r * math.pi + (0.0 if c > 0.0 else (0.5 * math.pi if c == 0.0 else math.pi))
    if g < 0.0:
        p += math.pi
    return p


@njit(cache=True, nogil=True)
def _cont_scan(w0, up, st, ns, g, kp, ki, c, g1, g0, r, tau):
    """``1/|W|`` at the first phase crossing of an odd multiple of pi from ``w0`` upward
    (``up``) or downward, over the monotone pieces between the stationary points ``st``;
    nan if there is none (the end piece followed to 1e12 w0, or down to 1e-12 w0)."""
    a = w0
    pa = _cont_phase(a, g, kp, ki, c, g1, g0, r, tau)
    for j in range(ns):
        b = st[j] if up else st[ns - 1 - j]
        if (up and b <= a) or (not up and b >= a):
            continue
        pb = _cont_phase(b, g, kp, ki, c, g1, g0, r, tau)
        lv = _first_level(pa, pb)
        if not math.isnan(lv):
            w = _cont_level_root(min(a, b), max(a, b), lv, g, kp, ki, c, g1, g0, r, tau)
            return 1.0 / _cont_mag(w, g, kp, ki, c, g1, g0, r)
        a, pa = b, pb
    # the end piece: monotone towards the phase's limit at 0 or infinity
    limit = _phase_limit(up, g, kp, ki, c, g1, g0, r, tau)
    lv = _first_level(pa, limit)
    if math.isnan(lv) or lv == limit:  # not reached (a level at the limit: only at 0 or inf)
        return math.nan
    f = 2.0 if up else 0.5
    b = a * f
    pb = _cont_phase(b, g, kp, ki, c, g1, g0, r, tau)
    for _ in range(100):
        if (pb < pa and pb <= lv) or (pb > pa and pb >= lv):
            w = _cont_level_root(min(a, b), max(a, b), lv, g, kp, ki, c, g1, g0, r, tau)
            return 1.0 / _cont_mag(w, g, kp, ki, c, g1, g0, r)
        b *= f
        if b > 1e12 * w0 or b < 1e-12 * w0:
            return math.nan
        pb = _cont_phase(b, g, kp, ki, c, g1, g0, r, tau)
    return math.nan


@njit(cache=True, nogil=True)
def _cont_gain_margins(wc, g, kp, ki, c, g1, g0, r, tau):
    """Upper and lower gain margins of the continuous loop (``|W|`` falls strictly with w):
    ``1/|W|`` at the first phase crossing of an odd multiple of pi above the crossover ``wc``
    and at the last one below it (inf / 0 if none)."""
    st = np.empty(4)
    ns = _cont_stationary(kp, ki, c, g1, g0, r, tau, st)
    upper = _cont_scan(wc, True, st, ns, g, kp, ki, c, g1, g0, r, tau)
    lower = _cont_scan(wc, False, st, ns, g, kp, ki, c, g1, g0, r, tau)
    return (math.inf if math.isnan(upper) else upper), (0.0 if math.isnan(lower) else lower)


@njit(cache=True, nogil=True)
def continuous_margins(g, kp, ki, c, g1, g0, r, tau, mode):
    """Margins of one continuous loop (the rows of :mod:`.loop_margins`): returns
    (delay margin, its lower end, phase margin [rad], upper and lower gain margins,
    crossover [rad per unit], stable without delay, stable at ``tau``); ``mode`` as in
    :func:`.sampled_loop.sampled_margins` (the delay margins cost nothing here: always given).

    Every crossing of the imaginary axis as the delay grows is at the one crossover, in the
    destabilising direction (``d(|D|^2 - |N|^2)/d(w^2) > 0`` there), so the loop is stable
    exactly for ``tau`` below the first crossing, and only if stable without delay."""
    n0 = g * ki * (g0 if r == 2 else 1.0)
    if r == 1:
        n1 = g * kp
        n2 = 0.0
        stable0 = (c + n1 > 0.0) and (n0 > 0.0)
    else:
        n2 = g * kp * g1
        n1 = g * (kp * g0 + ki * g1)
        a2 = c + n2
        stable0 = a2 > 0.0 and n1 > 0.0 and n0 > 0.0 and a2 * n1 > n0
    # crossovers: x^r (x + c^2) = |num(j w)|^2 = (n0 - n2 x)^2 + n1^2 x, x = w^2
    if r == 1:
        p0, p1, p2, p3 = -n0 * n0, c * c - n1 * n1, 1.0, 0.0
    else:
        p0, p1, p2, p3 = -n0 * n0, -(n1 * n1 - 2.0 * n0 * n2), c * c - n2 * n2, 1.0
    bound = 1.0 + max(abs(p0), abs(p1), abs(p2))
    xs = np.empty(3)
    k = roots3(p0, p1, p2, p3, 0.0, bound, xs)
    dm = math.inf
    pm = math.inf
    wc = math.nan
    for j in range(k):
        if xs[j] <= 0.0:
            continue
        w = math.sqrt(xs[j])
        psi0 = _cont_phase(w, g, kp, ki, c, g1, g0, r, 0.0)
        d = (psi0 + math.pi) % TWO_PI
        if d <= 0.0:
            d = TWO_PI
        dm = min(dm, d / w)
        v = psi0 - w * tau + math.pi  # the extra lag that brings W to -1, in (0, 2 pi]
        v = v - TWO_PI * math.floor(v / TWO_PI)
        if v <= 0.0:
            v += TWO_PI
        if v < pm:
            pm = v
            wc = w
    if not stable0:
        dm = 0.0
    stable = stable0 and tau < dm
    dm_low = 0.0 if stable else math.nan
    if not stable or mode == 0:
        return dm, dm_low, math.nan, math.nan, math.nan, math.nan, stable0, stable
    if math.isnan(wc):
        return dm, dm_low, pm, math.inf, 0.0, wc, stable0, stable
    up, low = _cont_gain_margins(wc, g, kp, ki, c, g1, g0, r, tau)
    return dm, dm_low, pm, up, low, wc, stable0, stable
