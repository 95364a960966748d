"""Baseline for the LFM kernel benchmark: a straightforward per-step Python loop.

The same equations and scheme as :mod:`drillctl.kernels.lfm` (eqs (2)-(3), (56)-(61), RK4
with the delayed measurement by cubic Hermite interpolation of the stored trajectory), for
one run with a constant ROP and a constant delay (eq (72): tau = d_t / ROP), written with
plain Python floats and :mod:`math` -- no numpy, no numba.  Used by ``bench_lfm.py`` for the
speedup figure only.
"""

from __future__ import annotations

import math

HALF_PI = 0.5 * math.pi


def _hermite(y0, y1, f0, f1, theta, h):
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + theta) * h * f0
            + (3.0 * t2 - 2.0 * t3) * y1 + (t3 - t2) * h * f1)


def simulate_loop(inc0, azi0, r_inc, r_azi, kdls, rop, delay_min, kpi, kii, kpa, kia, g,
                  alpha, vtr, step_min, n_steps, qb=True):
    """One closed-loop LFM run (no saturation); returns the final (inc, azi) [rad].

    Parameters are in internal units (rad, ft, min); ``g`` is the gain scale.
    """
    h = step_min
    sin0 = math.sin(inc0)
    hist_inc, hist_azi, hist_sin = [], [], []
    hist_dinc, hist_dazi, hist_dsin = [], [], []

    def measure(tm):
        if tm <= 0.0 or len(hist_dinc) < 2:
            return inc0, azi0, sin0
        s = tm / h
        j = min(int(s), len(hist_dinc) - 2)
        th = s - j
        return (_hermite(hist_inc[j], hist_inc[j + 1], hist_dinc[j], hist_dinc[j + 1], th, h),
                _hermite(hist_azi[j], hist_azi[j + 1], hist_dazi[j], hist_dazi[j + 1], th, h),
                _hermite(hist_sin[j], hist_sin[j + 1], hist_dsin[j], hist_dsin[j + 1], th, h))

    def rhs(inc, zi, za, im, am, sm):
        e_i = r_inc - im
        e_a = r_azi - am
        u_i = g * (kpi * e_i + kii * zi)
        u_a = g * (kpa * e_a + kia * za)
        if qb:
            u_a = u_a / (1.0 / sin0 - HALF_PI * (sm - sin0))
        s = math.sin(inc)
        return (rop * (kdls * u_i - alpha * s), rop * (kdls * u_a - vtr) / s, e_i, e_a)

    inc, azi, zi, za = inc0, azi0, 0.0, 0.0
    for i in range(n_steps):
        t = i * h
        hist_inc.append(inc)
        hist_azi.append(azi)
        hist_sin.append(math.sin(inc))
        m1 = measure(t - delay_min)
        k1 = rhs(inc, zi, za, *m1)
        hist_dinc.append(k1[0])
        hist_dazi.append(k1[1])
        hist_dsin.append(math.cos(inc) * k1[0])
        m2 = measure(t + 0.5 * h - delay_min)
        m3 = measure(t + h - delay_min)
        k2 = rhs(inc + 0.5 * h * k1[0], zi + 0.5 * h * k1[2], za + 0.5 * h * k1[3], *m2)
        k3 = rhs(inc + 0.5 * h * k2[0], zi + 0.5 * h * k2[2], za + 0.5 * h * k2[3], *m2)
        k4 = rhs(inc + h * k3[0], zi + h * k3[2], za + h * k3[3], *m3)
        w = h / 6.0
        inc += w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        azi += w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        zi += w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        za += w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
    return inc, azi
