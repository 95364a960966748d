"""Low-fidelity model (LFM) batch kernel: eqs (2)-(3) under continuous PI/QBPI control.

One compiled function, :func:`simulate_lfm_batch`, integrates a batch of closed-loop runs
with the classical fixed-step RK4 scheme.  The controller is continuous-time, as in the
paper's Simulink model (Fig 11): the PI integrators are states, and the delayed measurement
theta(t - tau) is evaluated wherever RK4 evaluates the right-hand side, by cubic Hermite
interpolation of the stored trajectory (values and derivatives at every step).  The Hermite
interpolant is O(h^4) accurate, so the scheme keeps fourth order for constant delays.

The state of one run is (inc, azi, zi, za): attitude [rad] and the integrals of the measured
inclination/azimuth errors [rad min].  With measured angles inc_m, azi_m (NOTES item 4):

    e_inc = r_inc - inc_m,          e_azi = r_azi - azi_m
    U_inc = g (k_pi e_inc + k_ii zi),   U~_azi = g (k_pa e_azi + k_ia za)        eqs (56)-(57)
    U_azi = U~_azi | U~_azi / x3 | U~_azi sin(inc_m)                            eq (60)
    x3    = 1/sin(inc0) - (pi/2) (sin(inc_m) - sin(inc0))                        eq (61), NOTES 4
    duty  = sqrt(U_inc^2 + U_azi^2), clipped at 1 if saturating (direction kept)
    inc'  = V (K_dls U_inc - alpha sin(inc))                                     eq (2), (4)
    azi'  = V / sin(inc) (K_dls U_azi - V_tr)                                    eq (3), (5)
    zi'   = e_inc,  za' = e_azi   (frozen by conditional anti-windup when saturated and the
                                   error has the sign of the channel's control)

with the control transform U_dls = K_dls duty, U_tf = atan2(U_azi, U_inc), which turns
eqs (2)-(3) into (4)-(5) exactly when unsaturated.

Within a step, sin(inc) at the RK4 stages is obtained from sin and cos at the step start
by the angle-addition formula with a Taylor series in the (tiny) increment: one sincos per
step instead of four, with error below 1e-15 for increments under 0.01 rad (checked, and
an exact sin is used beyond 0.05 rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import layout as L

HALF_PI = 0.5 * math.pi


@njit(cache=True, inline="always")
def _sin_near(s0, c0, d):
    """sin(x0 + d) from s0 = sin x0, c0 = cos x0 (series in d, exact sin for large d)."""
    if abs(d) > 0.05:
        return s0 * math.cos(d) + c0 * math.sin(d)
    d2 = d * d
    cd = 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    return s0 * cd + c0 * sd


@njit(cache=True, inline="always")
def _hermite(y0, y1, f0, f1, theta, h):
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * y0 + (t3 - 2.0 * t2 + theta) * h * f0
            + (3.0 * t2 - 2.0 * t3) * y1 + (t3 - t2) * h * f1)


@njit(cache=True)
def _advance(k, t, tarr, nseg):
    while k + 1 < nseg and tarr[k + 1] <= t:
        k += 1
    return k


@njit(cache=True)
def _delayed_time(t, k, fixed_delay, d_t, rop_t, rop_v, depth):
    """Time t_m at which the sensor's present position was drilled (eq 72 generalised)."""
    if fixed_delay >= 0.0:
        return t - fixed_delay
    target = depth[k] + rop_v[k] * (t - rop_t[k]) - d_t
    if target <= 0.0:
        return target / rop_v[0]
    j = k
    while j > 0 and depth[j] > target:
        j -= 1
    return rop_t[j] + (target - depth[j]) / rop_v[j]


@njit(cache=True)
def _measure(tm, n_avail, h, h_inc, h_azi, h_sin, h_dinc, h_dazi, h_dsin, inc0, azi0, sin0):
    """Delayed measurement (inc, azi, sin inc) at time tm from the stored trajectory.

    ``n_avail`` is the last stored index; times past it are extrapolated from the last
    interval (only when the delay is shorter than the step).
    """
    if tm <= 0.0 or n_avail <= 0:
        return inc0, azi0, sin0
    s = tm / h
    j = int(s)
    if j >= n_avail:
        j = n_avail - 1
    th = s - j
    return (_hermite(h_inc[j], h_inc[j + 1], h_dinc[j], h_dinc[j + 1], th, h),
            _hermite(h_azi[j], h_azi[j + 1], h_dazi[j], h_dazi[j + 1], th, h),
            _hermite(h_sin[j], h_sin[j + 1], h_dsin[j], h_dsin[j + 1], th, h))


_FM = {"nsz", "arcp", "contract", "afn"}  # no nnan/ninf: divergence checks need isfinite


@njit(cache=True, fastmath=_FM)
def _control(inc_m, azi_m, sin_m, zi, za, r_i, r_a, g, kpi, kii, kpa, kia, comp, sin0):
    """Controller eqs (56)-(61): returns U_inc, U_azi, e_inc, e_azi, duty^2 (unclipped)."""
    e_i = r_i - inc_m
    e_a = r_a - azi_m
    u_i = g * (kpi * e_i + kii * zi)
    u_t = g * (kpa * e_a + kia * za)
    if comp == L.COMP_QB:
        u_a = u_t / (1.0 / sin0 - HALF_PI * (sin_m - sin0))
    elif comp == L.COMP_EXACT:
        u_a = u_t * sin_m
    else:
        u_a = u_t
    return u_i, u_a, e_i, e_a, u_i * u_i + u_a * u_a


@njit(cache=True, fastmath=_FM)
def _plant(sin_inc, u_i, u_a, e_i, e_a, duty2, sat, aw, v, alpha, vtr, kdls):
    """Saturation, anti-windup and eqs (2)-(3): derivatives of (inc, azi, zi, za)."""
    dzi = e_i
    dza = e_a
    if sat and duty2 > 1.0:
        d = math.sqrt(duty2)
        u_i /= d
        u_a /= d
        if aw:
            if e_i * u_i > 0.0:
                dzi = 0.0
            if e_a * u_a > 0.0:
                dza = 0.0
    return v * (kdls * u_i - alpha * sin_inc), v * (kdls * u_a - vtr) / sin_inc, dzi, dza


@njit(cache=True, fastmath=_FM)
def _hermite_weights(theta, h):
    t2 = theta * theta
    t3 = t2 * theta
    return (2.0 * t3 - 3.0 * t2 + 1.0, (t3 - 2.0 * t2 + theta) * h, 3.0 * t2 - 2.0 * t3,
            (t3 - t2) * h)


@njit(cache=True, fastmath=_FM)
def simulate_lfm_batch(params, rop_t_min, rop_ft_per_min, rop_n, dist_t_min,
                       dist_alpha_rad_per_ft, dist_vtr_rad_per_ft, dist_n,
                       step_min, n_steps, rec_every):
    """Integrate a batch of closed-loop LFM runs (RK4, continuous controller, delay).

    Parameters
    ----------
    params : float64 [n, layout.N_PARAMS]
    rop_t_min, rop_ft_per_min : float64 [n, K]; rop_n : int64 [n]
        Piecewise-constant ROP schedule per run.
    dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft : float64 [n, M]; dist_n : int64 [n]
        Piecewise-constant formation (alpha of V_dr = alpha sin inc, and V_tr).
    step_min : float
        RK4 step h [min].
    n_steps : int
        Number of steps (duration = n_steps h).
    rec_every : int
        Record every this many steps (t = 0 included).

    Returns
    -------
    rec : float64 [n, n_steps // rec_every + 1, layout.N_SIGNALS]
    status : int64 [n]
    sat_steps : int64 [n]
        Steps at whose start the demand duty exceeded 1 (saturated, or would have been).

    Notes
    -----
    Three measurement modes per run: no delay (the stage state is measured), a constant
    delay (fixed ``DELAY``, or eq (72) with a constant ROP: the Hermite weights are then
    the same at every step and are computed once), and the depth-based delay of a
    piecewise-constant ROP schedule (delayed time found per stage).
    """
    n = params.shape[0]
    h = step_min
    n_rec = n_steps // rec_every + 1
    rec = np.full((n, n_rec, L.N_SIGNALS), np.nan)
    status = np.zeros(n, dtype=np.int64)
    sat_steps = np.zeros(n, dtype=np.int64)
    h_inc = np.zeros(n_steps + 2)
    h_azi = np.zeros(n_steps + 2)
    h_sin = np.zeros(n_steps + 2)
    h_dinc = np.zeros(n_steps + 2)
    h_dazi = np.zeros(n_steps + 2)
    h_dsin = np.zeros(n_steps + 2)
    kmax = rop_t_min.shape[1]
    depth = np.empty(kmax)
    stage_off = np.array([0.0, 0.5, 1.0])
    cj = np.zeros(3, dtype=np.int64)
    cw = np.zeros((3, 4))
    for r in range(n):
        p = params[r]
        inc0 = p[L.INC0]
        azi0 = p[L.AZI0]
        inc = inc0
        azi = azi0
        sin0 = math.sin(inc)
        kdls = p[L.KDLS]
        r_i = p[L.R_INC]
        r_a = p[L.R_AZI]
        g = p[L.GAIN_SCALE]
        kpi = p[L.KPI]
        kii = p[L.KII]
        kpa = p[L.KPA]
        kia = p[L.KIA]
        comp = int(p[L.COMP])
        sat = p[L.SAT] > 0.5
        aw = p[L.AW] > 0.5
        bound = p[L.ERR_BOUND]
        rt = rop_t_min[r]
        rv = rop_ft_per_min[r]
        nr = rop_n[r]
        dt_ = dist_t_min[r]
        da = dist_alpha_rad_per_ft[r]
        dv = dist_vtr_rad_per_ft[r]
        nd = dist_n[r]
        depth[0] = 0.0
        for k in range(1, nr):
            depth[k] = depth[k - 1] + rv[k - 1] * (rt[k] - rt[k - 1])
        fixed = p[L.DELAY]
        d_t = p[L.D_T]
        if not math.isfinite(fixed):
            fixed = -1.0
            if nr == 1:
                fixed = d_t / rv[0]
        # measurement mode: 0 none, 1 constant delay >= h, 2 general
        mode = 2
        if fixed == 0.0:
            mode = 0
        elif fixed >= h:
            mode = 1
            m = fixed / h
            if abs(m - round(m)) < 1e-9:
                m = round(m)
            for q in range(3):
                sq = stage_off[q] - m
                fl = math.floor(sq)
                cj[q] = int(fl)
                w00, w10, w01, w11 = _hermite_weights(sq - fl, h)
                cw[q, 0] = w00
                cw[q, 1] = w10
                cw[q, 2] = w01
                cw[q, 3] = w11
        zi = 0.0
        za = 0.0
        kr = 0
        kd = 0
        rec_count = 0
        im1 = inc0
        am1 = azi0
        sm1 = sin0
        for i in range(n_steps + 1):
            t = i * h
            kr = _advance(kr, t, rt, nr)
            kd = _advance(kd, t, dt_, nd)
            v1 = rv[kr]
            a1 = da[kd]
            b1 = dv[kd]
            s = math.sin(inc)
            c = math.cos(inc)
            h_inc[i] = inc
            h_azi[i] = azi
            h_sin[i] = s
            # measurements at t, t + h/2, t + h
            if mode == 0:
                im1, am1, sm1 = inc, azi, s
            elif mode == 1:
                j = i + cj[0]
                if j >= 0:
                    im1 = (cw[0, 0] * h_inc[j] + cw[0, 1] * h_dinc[j] + cw[0, 2] * h_inc[j + 1]
                           + cw[0, 3] * h_dinc[j + 1])
                    am1 = (cw[0, 0] * h_azi[j] + cw[0, 1] * h_dazi[j] + cw[0, 2] * h_azi[j + 1]
                           + cw[0, 3] * h_dazi[j + 1])
                    sm1 = (cw[0, 0] * h_sin[j] + cw[0, 1] * h_dsin[j] + cw[0, 2] * h_sin[j + 1]
                           + cw[0, 3] * h_dsin[j + 1])
            else:
                tm = _delayed_time(t, kr, fixed, d_t, rt, rv, depth)
                # the derivative at t_i is not known yet: intervals up to [i-2, i-1]
                im1, am1, sm1 = _measure(tm, i - 1, h, h_inc, h_azi, h_sin, h_dinc, h_dazi,
                                         h_dsin, inc0, azi0, sin0)
            u_i, u_a, e_i, e_a, duty2 = _control(im1, am1, sm1, zi, za, r_i, r_a, g, kpi, kii,
                                                 kpa, kia, comp, sin0)
            k1i, k1a, k1zi, k1za = _plant(s, u_i, u_a, e_i, e_a, duty2, sat, aw, v1, a1, b1,
                                          kdls)
            h_dinc[i] = k1i
            h_dazi[i] = k1a
            h_dsin[i] = c * k1i
            if duty2 > 1.0:
                sat_steps[r] += 1
            if rec_count == 0:
                rec_count = rec_every
                duty = math.sqrt(duty2)
                if sat and duty > 1.0:
                    u_i /= duty
                    u_a /= duty
                    duty = 1.0
                o = rec[r, i // rec_every]
                o[L.S_T] = t
                o[L.S_INC] = inc
                o[L.S_AZI] = azi
                o[L.S_INC_M] = im1
                o[L.S_AZI_M] = am1
                o[L.S_U_INC] = u_i
                o[L.S_U_AZI] = u_a
                o[L.S_TF] = math.atan2(u_a, u_i)
                o[L.S_DLS] = kdls * duty
                o[L.S_PHASE] = 1.0
            rec_count -= 1
            if i == n_steps:
                break
            th = t + 0.5 * h
            t1 = t + h
            kr2 = _advance(kr, th, rt, nr)
            kd2 = _advance(kd, th, dt_, nd)
            kr3 = _advance(kr2, t1, rt, nr)
            kd3 = _advance(kd2, t1, dt_, nd)
            if mode == 1:
                im2, am2, sm2 = inc0, azi0, sin0
                im3, am3, sm3 = inc0, azi0, sin0
                j = i + cj[1]
                if j >= 0:
                    im2 = (cw[1, 0] * h_inc[j] + cw[1, 1] * h_dinc[j] + cw[1, 2] * h_inc[j + 1]
                           + cw[1, 3] * h_dinc[j + 1])
                    am2 = (cw[1, 0] * h_azi[j] + cw[1, 1] * h_dazi[j] + cw[1, 2] * h_azi[j + 1]
                           + cw[1, 3] * h_dazi[j + 1])
                    sm2 = (cw[1, 0] * h_sin[j] + cw[1, 1] * h_dsin[j] + cw[1, 2] * h_sin[j + 1]
                           + cw[1, 3] * h_dsin[j + 1])
                j = i + cj[2]
                if j >= 0:
                    im3 = (cw[2, 0] * h_inc[j] + cw[2, 1] * h_dinc[j] + cw[2, 2] * h_inc[j + 1]
                           + cw[2, 3] * h_dinc[j + 1])
                    am3 = (cw[2, 0] * h_azi[j] + cw[2, 1] * h_dazi[j] + cw[2, 2] * h_azi[j + 1]
                           + cw[2, 3] * h_dazi[j + 1])
                    sm3 = (cw[2, 0] * h_sin[j] + cw[2, 1] * h_dsin[j] + cw[2, 2] * h_sin[j + 1]
                           + cw[2, 3] * h_dsin[j + 1])
            elif mode == 2:
                tm2 = _delayed_time(th, kr2, fixed, d_t, rt, rv, depth)
                im2, am2, sm2 = _measure(tm2, i, h, h_inc, h_azi, h_sin, h_dinc, h_dazi,
                                         h_dsin, inc0, azi0, sin0)
                tm3 = _delayed_time(t1, kr3, fixed, d_t, rt, rv, depth)
                im3, am3, sm3 = _measure(tm3, i, h, h_inc, h_azi, h_sin, h_dinc, h_dazi,
                                         h_dsin, inc0, azi0, sin0)
            # stage 2
            d2 = 0.5 * h * k1i
            s2 = _sin_near(s, c, d2)
            z2i = zi + 0.5 * h * k1zi
            z2a = za + 0.5 * h * k1za
            if mode == 0:
                im2, am2, sm2 = inc + d2, azi + 0.5 * h * k1a, s2
            u_i, u_a, e_i, e_a, duty2 = _control(im2, am2, sm2, z2i, z2a, r_i, r_a, g, kpi, kii,
                                                 kpa, kia, comp, sin0)
            k2i, k2a, k2zi, k2za = _plant(s2, u_i, u_a, e_i, e_a, duty2, sat, aw, rv[kr2],
                                          da[kd2], dv[kd2], kdls)
            # stage 3
            d3 = 0.5 * h * k2i
            s3 = _sin_near(s, c, d3)
            z3i = zi + 0.5 * h * k2zi
            z3a = za + 0.5 * h * k2za
            if mode == 0:
                im2, am2, sm2 = inc + d3, azi + 0.5 * h * k2a, s3
            u_i, u_a, e_i, e_a, duty2 = _control(im2, am2, sm2, z3i, z3a, r_i, r_a, g, kpi, kii,
                                                 kpa, kia, comp, sin0)
            k3i, k3a, k3zi, k3za = _plant(s3, u_i, u_a, e_i, e_a, duty2, sat, aw, rv[kr2],
                                          da[kd2], dv[kd2], kdls)
            # stage 4
            d4 = h * k3i
            s4 = _sin_near(s, c, d4)
            z4i = zi + h * k3zi
            z4a = za + h * k3za
            if mode == 0:
                im3, am3, sm3 = inc + d4, azi + h * k3a, s4
            u_i, u_a, e_i, e_a, duty2 = _control(im3, am3, sm3, z4i, z4a, r_i, r_a, g, kpi, kii,
                                                 kpa, kia, comp, sin0)
            k4i, k4a, k4zi, k4za = _plant(s4, u_i, u_a, e_i, e_a, duty2, sat, aw, rv[kr3],
                                          da[kd3], dv[kd3], kdls)
            w = h / 6.0
            inc += w * (k1i + 2.0 * (k2i + k3i) + k4i)
            azi += w * (k1a + 2.0 * (k2a + k3a) + k4a)
            zi += w * (k1zi + 2.0 * (k2zi + k3zi) + k4zi)
            za += w * (k1za + 2.0 * (k2za + k3za) + k4za)
            ok = (math.isfinite(inc) and math.isfinite(azi) and math.isfinite(zi)
                  and math.isfinite(za) and abs(r_i - inc) <= bound and abs(r_a - azi) <= bound
                  and 1e-9 < inc < math.pi - 1e-9)
            if not ok:
                status[r] = L.STATUS_DIVERGED
                j = (i + 1) // rec_every
                if (i + 1) % rec_every == 0 and j < n_rec:
                    rec[r, j, L.S_T] = t1
                    rec[r, j, L.S_INC] = inc
                    rec[r, j, L.S_AZI] = azi
                break
    return rec, status, sat_steps
