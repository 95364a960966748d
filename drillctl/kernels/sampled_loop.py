"""Margins of one sampled-and-held attitude loop, compiled and allocation-free (a workspace
from the caller): the modified z-transform of the loop, its crossovers over the fractional
delay, the delays at which a closed-loop root touches the unit circle, the Schur-Cohn
verdict and the gain margins.

The loop ``W(s) = num(s) / (s^r (s + c))`` (``num`` ascending, degree <= r, r = 1 or 2) is
fed the measurement sampled every ``T`` and held from ``tau = (l - mu) T`` after each sample.
At the sampling instants it is ``L_d(z) = z^-l B(1/z; mu) / A(1/z)``: ``A(w) = (1 - w)^r
(1 - e^{-cT} w)``, ``B = A H`` truncated, ``H(w) = sum_m h((m + mu) T) w^m`` the sampled
response to one held pulse.  Derivations in :mod:`drillctl.stability.sampled`.

Only :mod:`numpy`, :mod:`numba` and :mod:`math` are imported here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .polyroots import illinois_keep, illinois_point, roots3, schur_stable

TWO_PI = 2.0 * math.pi

#: Cells of the grid in the fractional delay ``mu`` over which the crossovers are followed.
MU_GRID = 8
#: Phase-crossover grid over theta in (0, pi]: cells per unit of ``l + r + 3``, after
#: :data:`LOG_CELLS` log-spaced cells below the first.
THETA_CELLS = 4
LOG_CELLS = 16
#: Touch brackets kept per loop, integer levels per cell and branch, touches below the
#: delay kept.
N_CAND = 64
MAX_LEVELS = 8
N_BELOW = 32

# workspace slots (float64, :data:`WS_SIZE`)
_F, _E, _Y, _B, _BR, _TA, _PA, _TB, _PB, _TR, _PR, _BM, _POLY = (
    0, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 64)
#: Closed-loop degrees tested in the workspace (larger ones allocate).
POLY_ROOM = 192
WS_SIZE = _POLY + POLY_ROOM


def workspace():
    """The scratch arrays of :func:`sampled_margins`: (floats, touch brackets, touches)."""
    return np.empty(WS_SIZE), np.empty((N_CAND, 7)), np.empty(N_BELOW)


@njit(cache=True, nogil=True)
def _phi(k, x):
    """``phi_k(x) = sum_{j >= 0} x^j / (j + k)!`` (``s^-k / (s + c)`` has the impulse
    response ``sigma^k phi_k(-c sigma)``): the series for |x| < 1, else the recurrence
    ``phi_k = (phi_{k-1} - 1/(k-1)!) / x`` from ``phi_0 = e^x``."""
    if x == 0.0:
        v = 1.0
        for j in range(2, k + 1):
            v /= j
        return v
    if abs(x) < 1.0:
        term = 1.0
        for j in range(2, k + 1):
            term /= j
        s = term
        for j in range(1, 60):
            term *= x / (j + k)
            s += term
            if abs(term) <= 1e-17 * abs(s):
                break
        return s
    v = math.exp(x)
    fact = 1.0
    for m in range(1, k + 1):
        v = (v - 1.0 / fact) / x
        fact *= m
    return v


@njit(cache=True, nogil=True)
def _step(sig, num, r, c):
    """Step response ``f(sigma)`` of ``num(s) / (s^r (s + c))``:
    ``sum_i num_i sigma^(r+1-i) phi_(r+1-i)(-c sigma)``, 0 for sigma <= 0."""
    if sig <= 0.0:
        return 0.0
    n = r + 1
    v = 0.0
    for i in range(r + 1):
        k = n - i
        v += num[i] * sig ** k * _phi(k, -c * sig)
    return v


@njit(cache=True, nogil=True)
def a_coeffs(r, rho, a):
    """``A(w) = (1 - w)^r (1 - rho w)``, ascending, into ``a`` (degree r + 1)."""
    if r == 1:
        a[0] = 1.0
        a[1] = -(1.0 + rho)
        a[2] = rho
    else:
        a[0] = 1.0
        a[1] = -(2.0 + rho)
        a[2] = 1.0 + 2.0 * rho
        a[3] = -rho


@njit(cache=True, nogil=True)
def b_coeffs(mu, num, r, c, period, a, b, ws):
    """``B(w; mu)`` (degree r + 1) into ``b``: ``A`` times the sampled pulse response
    ``h((m + mu) T) = f((m + mu) T) - f((m + mu - 1) T)``, truncated (exact: from m = 1 the
    pulse is over and ``h`` is a free response of ``A``'s modes)."""
    n = r + 1
    f = ws[_F:_F + n + 2]
    for m in range(-1, n + 1):
        f[m + 1] = _step((m + mu) * period, num, r, c)
    for k in range(n + 1):
        s = 0.0
        for i in range(k + 1):
            m = k - i
            s += a[i] * (f[m + 1] - f[m])
        b[k] = s


@njit(cache=True, nogil=True)
def _crossovers(mu, num, r, c, period, rho, omr, a, th, ph, b, ws):
    """Crossovers ``|A| = |B(mu)|`` on the unit circle: theta in (0, pi] into ``th``,
    ``arg(-B / A)`` in (0, 2 pi] into ``ph``, ``B`` into ``b``; returns how many.

    ``|A|^2 - |B|^2`` is a polynomial in ``y = 1 - cos theta`` of degree r + 1:
    ``|A|^2 = (2 y)^r ((1 - rho)^2 + 2 rho y)``, ``|B|^2 = sum_k w_k R_k T_k(1 - y)`` with
    the autocorrelations ``R_k`` of ``B`` (its constant term ``B(1)^2`` taken exactly)."""
    n = r + 1
    b_coeffs(mu, num, r, c, period, a, b, ws)
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    e3 = 0.0
    if r == 1:
        e1 = 2.0 * omr * omr
        e2 = 4.0 * rho
    else:
        e2 = 4.0 * omr * omr
        e3 = 8.0 * rho
    bsum = 0.0
    for i in range(n + 1):
        bsum += b[i]
    e0 -= bsum * bsum
    # T_1(1-y) = 1 - y; T_2 = 1 - 4y + 2y^2; T_3 = 1 - 9y + 12y^2 - 4y^3 (times 2 R_k)
    r1 = 0.0
    r2 = 0.0
    r3 = 0.0
    for i in range(n):
        r1 += b[i] * b[i + 1]
    for i in range(n - 1):
        r2 += b[i] * b[i + 2]
    if n >= 3:
        r3 = b[0] * b[3]
    e1 -= 2.0 * (-r1 - 4.0 * r2 - 9.0 * r3)
    e2 -= 2.0 * (2.0 * r2 + 12.0 * r3)
    e3 -= 2.0 * (-4.0 * r3)
    ys = ws[_Y:_Y + 4]
    k = roots3(e0, e1, e2, e3, 0.0, 2.0, ys)
    cnt = 0
    for i in range(k):
        y = ys[i]
        if y <= 0.0:
            continue  # theta = 0: |A| = 0, the integrators' pole
        theta = 2.0 * math.asin(math.sqrt(min(1.0, 0.5 * y)))
        q = _ratio(theta, r, rho, omr, b)
        p = math.atan2(-q.imag, -q.real)
        if p <= 0.0:
            p += TWO_PI
        th[cnt] = theta
        ph[cnt] = p
        cnt += 1
    return cnt


@njit(cache=True, nogil=True, inline="always")
def _ratio(theta, r, rho, omr, b):
    """``B(w) / A(w)`` at ``w = e^{-j theta}``, ``A`` from its factors."""
    s2 = 2.0 * math.sin(0.5 * theta) ** 2  # 1 - cos theta
    sn = math.sin(theta)
    one_w = complex(s2, sn)  # 1 - w
    aw = complex(omr + rho * s2, rho * sn)  # 1 - rho w
    for _ in range(r):
        aw *= one_w
    w = complex(1.0 - s2, -sn)
    bw = complex(b[r + 1], 0.0)
    for i in range(r, -1, -1):
        bw = bw * w + b[i]
    return bw / aw


@njit(cache=True, nogil=True)
def _branch(mu, theta_guess, phase_guess, num, r, c, period, rho, omr, a, ws):
    """The crossover at ``mu`` nearest ``theta_guess``, its phase unwrapped near
    ``phase_guess``: (theta, phase); theta nan without crossover."""
    th = ws[_TR:_TR + 4]
    ph = ws[_PR:_PR + 4]
    k = _crossovers(mu, num, r, c, period, rho, omr, a, th, ph, ws[_BR:_BR + 4], ws)
    if k == 0:
        return math.nan, math.nan
    j = 0
    for i in range(1, k):
        if abs(th[i] - theta_guess) < abs(th[j] - theta_guess):
            j = i
    return th[j], ph[j] + TWO_PI * round((phase_guess - ph[j]) / TWO_PI)


@njit(cache=True, nogil=True)
def _hit(mu_a, mu_b, th_a, th_b, ph_a, ph_b, level, num, r, c, period, rho, omr, a, ws):
    """``mu`` in [mu_a, mu_b] where the crossover branch's ``phase - level theta`` vanishes
    (the ends bracket it): Illinois steps."""
    ga = ph_a - level * th_a
    gb = ph_b - level * th_b
    lo, hi = mu_a, mu_b
    side = 0
    mu = lo
    prev = math.nan
    for _ in range(80):
        mu = illinois_point(lo, hi, ga, gb)
        f = (mu - mu_a) / (mu_b - mu_a)
        t, p = _branch(mu, th_a + f * (th_b - th_a), ph_a + f * (ph_b - ph_a), num, r, c,
                       period, rho, omr, a, ws)
        if math.isnan(t):
            return mu
        g = p - level * t
        if g == 0.0 or hi - lo <= 1e-15 or abs(mu - prev) <= 1e-13:
            return mu
        prev = mu
        lo, hi, ga, gb, side = illinois_keep(lo, hi, ga, gb, mu, g, side)
    return mu


@njit(cache=True, nogil=True, inline="always")
def _minus_one(p, deg):
    """``p(-1)`` of ascending coefficients."""
    v = 0.0
    sgn = 1.0
    for i in range(deg + 1):
        v += sgn * p[i]
        sgn = -sgn
    return v


@njit(cache=True, nogil=True)
def _minus_one_root(lo, hi, flo, fhi, sign, a_m1, num, r, c, period, a, ws):
    """``mu`` in [lo, hi] with ``A(-1) + sign B(-1; mu) = 0`` (bracketed): Illinois steps."""
    b = ws[_BM:_BM + 4]
    side = 0
    mu = lo
    prev = math.nan
    for _ in range(100):
        mu = illinois_point(lo, hi, flo, fhi)
        b_coeffs(mu, num, r, c, period, a, b, ws)
        f = a_m1 + sign * _minus_one(b, r + 1)
        if f == 0.0 or hi - lo <= 1e-15 or abs(mu - prev) <= 1e-15:
            return mu
        prev = mu
        lo, hi, flo, fhi, side = illinois_keep(lo, hi, flo, fhi, mu, f, side)
    return mu


@njit(cache=True, nogil=True)
def _touches(num, r, c, period, rho, omr, a, tau, ws, cand, below):
    """Delays at which a closed-loop root is on the unit circle: those up to ``tau`` into
    ``below`` (ascending; returns their count) and the smallest above ``tau`` (inf if none).

    Complex roots: the crossover branches ``theta(mu)`` are followed over :data:`MU_GRID`
    cells of ``mu``; where ``phase / theta`` (or its next turn) passes an integer ``l``
    within a cell, the cell brackets a touch at the delay ``(l - mu) T``.  The brackets are
    collected first and solved in order of their delays, so that only those that can be the
    first above ``tau`` or lie below it are solved.  Real roots through ``z = -1``:
    ``A(-1) + (-1)^l B(-1; mu) = 0``, then at every ``l`` of that parity."""
    th_a = ws[_TA:_TA + 4]
    ph_a = ws[_PA:_PA + 4]
    th_b = ws[_TB:_TB + 4]
    ph_b = ws[_PB:_PB + 4]
    b = ws[_B:_B + 4]
    nc = 0
    above = math.inf
    n_below = 0
    a_m1 = _minus_one(a, r + 1)
    na = _crossovers(0.0, num, r, c, period, rho, omr, a, th_a, ph_a, b, ws)
    b_a = _minus_one(b, r + 1)
    for j in range(1, MU_GRID + 1):
        mu_a = (j - 1) / MU_GRID
        mu_b = j / MU_GRID
        nb = _crossovers(mu_b, num, r, c, period, rho, omr, a, th_b, ph_b, b, ws)
        b_b = _minus_one(b, r + 1)
        for i in range(na):
            if nb == 0:
                break
            m = 0
            for q in range(1, nb):
                if abs(th_b[q] - th_a[i]) < abs(th_b[m] - th_a[i]):
                    m = q
            pa = ph_a[i]
            pb = ph_b[m] + TWO_PI * round((pa - ph_b[m]) / TWO_PI)
            for kk in range(2):  # the branch and the next turn of the phase
                qa = pa + TWO_PI * kk
                qb = pb + TWO_PI * kk
                la = qa / th_a[i]
                lb = qb / th_b[m]
                lo_l, hi_l = (la, lb) if la <= lb else (lb, la)
                first = max(1, int(math.floor(lo_l)) + 1)
                # the lowest levels only: a higher level of a cell is a longer delay
                last = min(int(math.floor(hi_l)), first + MAX_LEVELS - 1)
                for level in range(first, last + 1):
                    if nc < N_CAND:
                        cand[nc, 0] = mu_a
                        cand[nc, 1] = mu_b
                        cand[nc, 2] = th_a[i]
                        cand[nc, 3] = th_b[m]
                        cand[nc, 4] = qa
                        cand[nc, 5] = qb
                        cand[nc, 6] = level
                        nc += 1
        for sign in (1.0, -1.0):  # real roots through z = -1
            fa = a_m1 + sign * b_a
            fb = a_m1 + sign * b_b
            if fb == 0.0 or (fa != 0.0 and (fa > 0.0) != (fb > 0.0)):
                mu = mu_b if fb == 0.0 else _minus_one_root(mu_a, mu_b, fa, fb, sign, a_m1,
                                                            num, r, c, period, a, ws)
                level = 2 if sign > 0.0 else 1  # every l >= 1 with (-1)^l = sign
                while True:
                    t = (level - mu) * period
                    if t > tau:
                        above = min(above, t)
                        break
                    if n_below < below.size and t > 0.0:
                        below[n_below] = t
                        n_below += 1
                    level += 2
        for i in range(nb):
            th_a[i] = th_b[i]
            ph_a[i] = ph_b[i]
        na = nb
        b_a = b_b
    # solve the brackets in order of their smallest delay (l - mu_b) T
    lo_t = np.empty(nc)
    for q in range(nc):
        lo_t[q] = (cand[q, 6] - cand[q, 1]) * period
    order = np.argsort(lo_t)
    for q in range(nc):
        k = order[q]
        if lo_t[k] >= above:
            break
        if lo_t[k] + (cand[k, 1] - cand[k, 0]) * period <= tau and n_below >= below.size:
            continue
        mu = _hit(cand[k, 0], cand[k, 1], cand[k, 2], cand[k, 3], cand[k, 4], cand[k, 5],
                  cand[k, 6], num, r, c, period, rho, omr, a, ws)
        t = (cand[k, 6] - mu) * period
        if t > tau:
            above = min(above, t)
        elif n_below < below.size:
            below[n_below] = t
            n_below += 1
    below[:n_below].sort()
    return n_below, above


@njit(cache=True, nogil=True)
def split(tau, period):
    """``tau = (l - mu) T``: (l, mu) with ``mu`` in [0, 1)."""
    q = tau / period
    ell = int(math.ceil(q))
    mu = ell - q
    if mu >= 1.0:  # rounding
        ell -= 1
        mu = 0.0
    return ell, mu


@njit(cache=True, nogil=True)
def stable_at(tau, num, r, c, period, a, ws):
    """The closed loop at the delay ``tau`` Schur stable: ``z^l A^(z) + B^(z; mu)`` (the
    reversed ``A``, ``B``; degree l + r + 1)."""
    ell, mu = split(tau, period)
    n = r + 1
    b = ws[_BM:_BM + 4]
    b_coeffs(mu, num, r, c, period, a, b, ws)
    deg = ell + n
    poly = ws[_POLY:_POLY + deg + 1] if deg < POLY_ROOM else np.empty(deg + 1)
    poly[:] = 0.0
    for i in range(n + 1):
        poly[i] += a[i]
        poly[ell + i] += b[i]
    return schur_stable(poly, deg)


@njit(cache=True, nogil=True)
def _phase(theta, ell, r, rho, omr, b, ref_arg_b):
    """Unwrapped phase of ``L_d`` at ``theta`` plus ``r pi / 2`` (no constant offset near 0):
    ``-l theta + arg B + r theta / 2 - arg(1 - rho w)``, ``arg B`` continued from
    ``ref_arg_b``; returns (phase, arg B, |L_d|)."""
    s2 = 2.0 * math.sin(0.5 * theta) ** 2
    sn = math.sin(theta)
    w = complex(1.0 - s2, -sn)
    bw = complex(b[r + 1], 0.0)
    for i in range(r, -1, -1):
        bw = bw * w + b[i]
    arg_b = math.atan2(bw.imag, bw.real)
    arg_b += TWO_PI * round((ref_arg_b - arg_b) / TWO_PI)
    arg_rho = math.atan2(rho * sn, omr + rho * s2)
    phase = -ell * theta + arg_b + 0.5 * r * theta - arg_rho
    mag_a = (2.0 * abs(math.sin(0.5 * theta))) ** r * math.hypot(omr + rho * s2, rho * sn)
    return phase, arg_b, abs(bw) / mag_a


@njit(cache=True, nogil=True)
def _gain_margins(ell, r, rho, omr, b):
    """Upper and lower gain margins at the delay: ``1/|L_d|`` at every phase crossing of an
    odd multiple of pi over theta in (0, pi] (a log grid below the first cell, then
    :data:`THETA_CELLS` ``(l + r + 3)`` cells), the smallest above 1 and the largest below 1
    (inf / 0 if none)."""
    cells = THETA_CELLS * (ell + r + 3)
    top = math.pi / cells
    upper = math.inf
    lower = 0.0
    t_prev = top * 1e-6
    bsum = 0.0
    for i in range(r + 2):
        bsum += b[i]
    ph_prev, ab_prev, _ = _phase(t_prev, ell, r, rho, omr, b, 0.0 if bsum >= 0.0 else math.pi)
    off = math.pi + 0.5 * r * math.pi  # arg L_d = pi (mod 2 pi) in the shifted phase
    for step in range(1, LOG_CELLS + cells):
        if step <= LOG_CELLS:
            theta = top * 10.0 ** (-6.0 + 6.0 * step / LOG_CELLS)
        else:
            theta = min(top * (step - LOG_CELLS + 1), math.pi)
        ph, ab, _ = _phase(theta, ell, r, rho, omr, b, ab_prev)
        lo_p, hi_p = (ph_prev, ph) if ph_prev <= ph else (ph, ph_prev)
        for k in range(math.ceil((lo_p - off) / TWO_PI), math.floor((hi_p - off) / TWO_PI) + 1):
            level = off + TWO_PI * k
            if level == ph_prev:
                continue
            ta, tb = t_prev, theta
            fa = ph_prev - level
            fb = ph - level
            tm = ta
            mag = math.nan
            side = 0
            for _ in range(100):  # Illinois steps on the phase
                t_new = illinois_point(ta, tb, fa, fb)
                done = abs(t_new - tm) <= 1e-15 * t_new
                tm = t_new
                pm, _, mag = _phase(tm, ell, r, rho, omr, b, ab_prev)
                fm = pm - level
                if fm == 0.0 or done or tb - ta <= 1e-15 * tb:
                    break
                ta, tb, fa, fb, side = illinois_keep(ta, tb, fa, fb, tm, fm, side)
            kk = 1.0 / mag
            if kk > 1.0:
                upper = min(upper, kk)
            elif kk < 1.0:
                lower = max(lower, kk)
        t_prev, ph_prev, ab_prev = theta, ph, ab
    return upper, lower


@njit(cache=True, nogil=True)
def sampled_margins(num, r, c, tau, period, mode, ws, cand, below):
    """Margins of one sampled loop (the rows of :mod:`.loop_margins`): returns
    (delay margin, its lower end, phase margin [rad], upper and lower gain margins,
    crossover [rad per unit], stable with the delay 0, stable at ``tau``).  ``mode``: 0 the
    delay margins and verdicts (the rest nan), 1 everything, 2 the phase and gain margins
    and verdicts (the delay margins nan)."""
    n = r + 1
    cT = c * period
    rho = math.exp(-cT)
    omr = -math.expm1(-cT)
    a = np.empty(n + 1)
    a_coeffs(r, rho, a)
    stable0 = stable_at(0.0, num, r, c, period, a, ws)
    stable = stable_at(tau, num, r, c, period, a, ws)
    if mode == 2:
        dm = math.nan
        dm_low = math.nan
        if not stable:
            return dm, dm_low, math.nan, math.nan, math.nan, math.nan, stable0, stable
        return _phase_gain(num, r, c, tau, period, rho, omr, a, ws, stable0, stable, dm, dm_low)
    nbel, above = _touches(num, r, c, period, rho, omr, a, tau, ws, cand, below)
    if stable:
        dm = above
        dm_low = below[nbel - 1] if nbel > 0 else 0.0
    else:  # the nearest delay below tau with the loop stable just under it (0 if none)
        dm = 0.0
        dm_low = math.nan
        for j in range(nbel - 1, -1, -1):
            lo = below[j - 1] if j > 0 else 0.0
            if below[j] > lo and stable_at(0.5 * (lo + below[j]), num, r, c, period, a, ws):
                dm = below[j]
                dm_low = lo
                break
    if not stable or mode == 0:
        return dm, dm_low, math.nan, math.nan, math.nan, math.nan, stable0, stable
    return _phase_gain(num, r, c, tau, period, rho, omr, a, ws, stable0, stable, dm, dm_low)


@njit(cache=True, nogil=True)
def _phase_gain(num, r, c, tau, period, rho, omr, a, ws, stable0, stable, dm, dm_low):
    """:func:`sampled_margins`' tuple with the phase and gain margins at the delay."""
    ell, mu = split(tau, period)
    b = ws[_B:_B + 4]
    th = ws[_TA:_TA + 4]
    ph = ws[_PA:_PA + 4]
    k = _crossovers(mu, num, r, c, period, rho, omr, a, th, ph, b, ws)
    pm = math.inf
    wc = math.nan
    for j in range(k):
        # the extra lag that brings L_d to -1: arg L_d + pi = arg(-B/A) - l theta, (0, 2 pi]
        v = ph[j] - ell * th[j]
        v = v - TWO_PI * math.floor(v / TWO_PI)
        if v <= 0.0:
            v += TWO_PI
        if v < pm:
            pm = v
            wc = th[j] / period
    up, low = _gain_margins(ell, r, rho, omr, b)
    return dm, dm_low, pm, up, low, wc, stable0, stable
