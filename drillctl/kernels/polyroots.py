"""Small root-finding tools of the loop-margin kernels, compiled and allocation-free: real
roots of a cubic in an interval, the Schur-Cohn test of a polynomial, and the two steps of
the Illinois method (regula falsi with the stale end's value halved; Dowell & Jarratt, BIT
11, 1971) that the kernels' own solvers share.

Only :mod:`numba` and :mod:`math` are imported here.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True, inline="always")
def peval3(p0, p1, p2, p3, x):
    """``p0 + p1 x + p2 x^2 + p3 x^3``."""
    return ((p3 * x + p2) * x + p1) * x + p0


@njit(cache=True, nogil=True)
def _refine3(p0, p1, p2, p3, a, b, fa):
    """The root of the cubic in [a, b] (``fa = p(a)`` and ``p(b)`` of opposite signs, the
    cubic monotone there): Newton steps, bisection when a step leaves the bracket."""
    x = 0.5 * (a + b)
    for _ in range(200):
        f = peval3(p0, p1, p2, p3, x)
        if f == 0.0:
            return x
        if (f > 0.0) == (fa > 0.0):
            a, fa = x, f
        else:
            b = x
        d = (3.0 * p3 * x + 2.0 * p2) * x + p1
        xn = x - f / d if d != 0.0 else 0.5 * (a + b)
        if not (a < xn < b):
            xn = 0.5 * (a + b)
        if abs(xn - x) <= 2e-16 * max(abs(x), 1e-300) or b - a <= 2e-16 * max(abs(b), 1e-300):
            return xn
        x = xn
    return x


@njit(cache=True, nogil=True, inline="always")
def _append(out, k, x):
    """``x`` appended to the ascending ``out[:k]`` unless it is its last entry."""
    if k == 0 or out[k - 1] < x:
        out[k] = x
        return k + 1
    return k


@njit(cache=True, nogil=True)
def _piece(p0, p1, p2, p3, a, b, out, k):
    """The root of the cubic on its monotone piece [a, b], appended to ``out[k:]`` if there
    is one (once, if the previous piece ended on it); returns the new count."""
    fb = peval3(p0, p1, p2, p3, b)
    fa = peval3(p0, p1, p2, p3, a)
    if fb == 0.0 or fa == 0.0:
        return _append(out, k, b if fb == 0.0 else a)
    if (fa > 0.0) != (fb > 0.0):
        out[k] = _refine3(p0, p1, p2, p3, a, b, fa)
        return k + 1
    return k


@njit(cache=True, nogil=True)
def roots3(p0, p1, p2, p3, lo, hi, out):
    """Real roots of ``p0 + p1 x + p2 x^2 + p3 x^3`` in [lo, hi], ascending, into ``out``
    (room for 3); returns how many.  The monotone pieces lie between the roots of the
    derivative (a quadratic, solved in its cancellation-free form), each piece solved by
    safeguarded Newton steps; a double root counts once."""
    b1 = math.nan
    b2 = math.nan
    if p3 != 0.0:
        qa, qb, qc = 3.0 * p3, 2.0 * p2, p1
        disc = qb * qb - 4.0 * qa * qc
        if disc > 0.0:
            q = -0.5 * (qb + math.copysign(math.sqrt(disc), qb))
            x1 = q / qa
            x2 = qc / q if q != 0.0 else x1
            b1, b2 = (x1, x2) if x1 <= x2 else (x2, x1)
    elif p2 != 0.0:
        b1 = -p1 / (2.0 * p2)
    elif p1 != 0.0:
        x = -p0 / p1
        if lo <= x <= hi:
            out[0] = x
            return 1
        return 0
    else:
        return 0
    k = 0
    a = lo
    for bb in (b1, b2):
        if math.isnan(bb) or bb <= a or bb >= hi:
            continue
        k = _piece(p0, p1, p2, p3, a, bb, out, k)
        a = bb
    return _piece(p0, p1, p2, p3, a, hi, out, k)


@njit(cache=True, nogil=True)
def schur_stable(p, deg):
    """All roots of ``p`` (highest power first, degree ``deg``, ``p[0] != 0``) strictly
    inside the unit circle: the Schur-Cohn step-down, ``k = p_m / p_0`` and
    ``q_i = p_i - k p_(m-i)`` (degree m - 1), stable iff every ``|k| < 1``
    (Jury, *Theory and Application of the z-Transform Method*, 1964).  ``p`` is overwritten."""
    for m in range(deg, 0, -1):
        k = p[m] / p[0]
        if not abs(k) < 1.0:
            return False
        q0 = p[0] - k * p[m]
        for i in range(1, (m + 1) // 2):
            a = p[i]
            b = p[m - i]
            p[i] = a - k * b
            p[m - i] = b - k * a
        if m % 2 == 0:
            p[m // 2] *= 1.0 - k
        p[0] = q0
    return True


@njit(cache=True, nogil=True, inline="always")
def illinois_point(lo, hi, flo, fhi):
    """The next Illinois point in the bracket [lo, hi] (``f`` of opposite signs at its ends):
    the secant through the ends, bisection if it falls outside."""
    x = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    return x


@njit(cache=True, nogil=True, inline="always")
def illinois_keep(lo, hi, flo, fhi, x, fx, side):
    """The bracket after ``f(x) = fx``: ``x`` replaces the end of its sign; the other end's
    value is halved when the same end moved twice (``side``: the end that moved last, +1 hi,
    -1 lo).  Returns (lo, hi, flo, fhi, side)."""
    if (fx > 0.0) == (fhi > 0.0):
        if side == 1:
            flo *= 0.5
        return lo, x, flo, fx, 1
    if side == -1:
        fhi *= 0.5
    return x, hi, fx, fhi, -1
