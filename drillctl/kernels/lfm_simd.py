"""The LFM kernel's vector parts: the lanes' scratch-array layout, the right-hand side and
the RK4 stages (:mod:`.lfm` drives them).

Paper: Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling and Control of
Directional Drilling", eqs (2)-(3) and (56)-(61).

Implementation (SIMD over runs)
-------------------------------
A serial RK4 step of this system is a latency-bound chain (one division after another), so
the kernel integrates ``LANES`` runs side by side, structure-of-arrays: every per-lane
quantity lives in one flat scratch array ``z`` at offset ``X * LANES + lane`` (one base
pointer and constant offsets, so LLVM can prove that the lanes do not alias and vectorises
the lane loops into packed ``<4 x double>`` arithmetic, ``vdivpd``/``vsqrtpd`` included).
The right-hand side (:func:`_rhs`) is branch-free (compensator, saturation and
anti-windup are selects), and transcendental-free: sin(inc) at the step start is carried
from step to step by the angle-addition recurrence

    s' = s cos d + c sin d,    c' = c cos d - s sin d

with Taylor polynomials in the increment d (re-synchronised with an exact sin/cos every
``RESYNC`` steps), and sin(inc) at the RK4 stages is obtained from the same (s, c) by the
same series.  The series is accurate to 1e-16 for |d| <= 0.05 rad; a lane whose increment
is larger (only near divergence) has its step redone by the scalar path with exact sin/cos.
"""

from __future__ import annotations

import math

from numba import njit

from .control import control_law

#: Runs integrated side by side (SIMD lanes).
LANES = 8
#: Steps between exact re-synchronisations of the carried sin/cos of the inclination.
RESYNC = 256
#: Largest increment [rad] for which the Taylor series of sin/cos is used.
D_SERIES = 0.05
#: Base of the stages' mode codes kept as one number (codes are 0..7).
CODE_BASE = 8.0

FASTMATH = {"nsz", "arcp", "contract", "afn"}  # no nnan/ninf: divergence checks need isfinite
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy", "nogil": True}

# --- offsets (times LANES) of the per-lane quantities in the scratch array z -----------
# Quantities read at an instant of the step carry it as a suffix: _T at t (RK4 stage 1),
# _TH at t + h/2 (stages 2 and 3), _T1 at t + h (stage 4), as the driver's t, th, t1.
# K1.., K2.., K3.. are the rates of RK4 stages 1, 2, 3 (stages 2 and 3 both at t + h/2).
(X_INC, X_AZI, X_ZI, X_ZA, X_S, X_C,  # state at the step start, sin/cos of inc
 X_OINC, X_OAZI, X_OZI, X_OZA,  # state at the step start (kept for the scalar redo)
 X_RI_T, X_RA_T, X_G, X_KPI, X_KII, X_KPA, X_KIA, X_KDLS,  # reference at t, controller, tool
 X_CQ, X_CE, X_SAT, X_AW, X_SIN0, X_ISIN0, X_M0,  # flags; sin(inc0), 1/sin(inc0)
 X_V_T, X_A_T, X_B_T,  # ROP, alpha, V_tr at t
 X_V_TH, X_A_TH, X_B_TH,  # ... at t + h/2
 X_V_T1, X_A_T1, X_B_T1,  # ... at t + h
 X_MI_T, X_MA_T, X_MS_T,  # measured inc, azi, sin(inc) at t
 X_MI_TH, X_MA_TH, X_MS_TH,  # ... at t + h/2
 X_MI_T1, X_MA_T1, X_MS_T1,  # ... at t + h
 X_K1I, X_K1A, X_K1ZI, X_K1ZA, X_UI, X_UA, X_DUTY2, X_DSIN,  # stage-1 results
 X_SATN, X_BIG, X_OK, X_BOUND,
 X_DEP, X_KH, X_PI, X_PA, X_OPI, X_OPA, X_K1PI, X_K1PA,  # depth domain, Smith model
 X_PDI_T, X_PDA_T, X_PDI_TH, X_PDA_TH, X_PDI_T1, X_PDA_T1,  # delayed model at t, t+h/2, t+h
 X_FS, X_WI, X_WA, X_OWI, X_OWA, X_K1WI, X_K1WA,  # filtered predictor: flag, filter states
 X_ITF_T, X_ITF_TH, X_ITF_T1,  # 1 / T_f (T_f = the model's delay) at t, t+h/2, t+h
 X_K2I, X_K2A, X_K3I, X_K3A,  # stage-2 and -3 attitude rates (for the position)
 X_OS, X_OC, X_SA, X_CA, X_BIGA,  # sin/cos inc, azi at the step start; largest increment
 X_VB,  # mean ROP over the step [ft/min] (the position's weight)
 X_TV, X_NO, X_EA,  # position at the step start: TVD, north, east [ft]
 X_OTV, X_ONO, X_OEA,  # position at the step start (kept for the scalar redo)
 X_MD0, X_TV0, X_NO0, X_EA0,  # measured depth and position at t = 0
 X_RI_TH, X_RA_TH, X_RI_T1, X_RA_T1,  # reference at t + h/2, t + h
 X_M1, X_SW,  # mode codes of stage 1 (:func:`_rhs`) and of stages 2-4 (:func:`switched`)
 X_EV, X_TEND, X_TEV,  # 1: exact events; the run's end time; the next known event's [min]
 X_TK1, X_TK2,  # the delayed reads' first kinks (measurement, Smith model) [min]
 # position guidance (lfm_guide): flag, Delta, psi_max, look-ahead, azimuth branch, d_t;
 # the polyline's last station (position, direction, MD); the closest point, its table
 # row, at the step start; the fixed step's cadence: three evaluations (X_G1*: the newest;
 # time, s*, the correction of inc and azi), how many there are, the next one's time, the
 # interval between them now and at most
 X_GUIDE, X_DELTA, X_PSI, X_LOOK, X_SHIFT, X_DT,
 X_GP0, X_GP1, X_GP2, X_GT0, X_GT1, X_GT2, X_GMD, X_GS, X_GK, X_GS0,
 X_G1T, X_G1S, X_G1I, X_G1A, X_G2T, X_G2S, X_G2I, X_G2A, X_G3T, X_G3S, X_G3I, X_G3A,
 X_GN, X_GNEXT, X_GGAP, X_GDT,
 # the cadence's polynomial in (t - X_G1T): constant, linear, quadratic coefficients of s*,
 # and of the corrections of inc and azi
 X_GCS0, X_GCS1, X_GCS2, X_GCI0, X_GCI1, X_GCI2, X_GCA0, X_GCA1, X_GCA2,
 N_X) = range(152)


@njit(cache=True, inline="always")
def _cos_sin_series(d):
    """(cos d, sin d) by their Taylor series (error < 1e-16 for |d| <= D_SERIES)."""
    d2 = d * d
    cd = 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    return cd, sd


@njit(cache=True, inline="always")
def _sin_near(s0, c0, d):
    """sin(x0 + d) from s0 = sin x0, c0 = cos x0 (series in d, exact sin for large d)."""
    if abs(d) > D_SERIES:
        return s0 * math.cos(d) + c0 * math.sin(d)
    cd, sd = _cos_sin_series(d)
    return s0 * cd + c0 * sd


@njit(cache=True, inline="always")
def _stage_sin(s0, c0, d, exact):
    """sin(inc + d) at an RK4 stage: branch-free series (vector path) or, for a lane whose
    increment is large (``exact``), :func:`_sin_near`."""
    if exact:
        return _sin_near(s0, c0, d)
    cd, sd = _cos_sin_series(d)
    return s0 * cd + c0 * sd


@njit(inline="always", **JIT)
def _rhs(inc_m, azi_m, sin_m, zi, za, sin_inc, v, alpha, vtr,
         r_i, r_a, g, kpi, kii, kpa, kia, kdls, cq, ce, satf, awf, sin0, inv_sin0, dep, kh):
    """Branch-free right-hand side: controller eqs (56)-(61), saturation, eqs (2)-(3).

    ``inc_m``, ``azi_m`` are what the controller acts on (with the Smith predictor: the
    measurement plus the model's x^(t) - x^(t - tau^)).  ``dep`` > 0.5: the integrators run
    over drilled length (derivative V e instead of e).  ``kh``: the Smith model's K_dls (0
    without predictor: the model states stay 0).

    Returns the derivatives of (inc, azi, zi, za), the unsaturated U_inc, U_azi, the
    demand duty^2, the derivatives of the Smith model's (inc, azi) and the mode code
    (:func:`mode_code`: which of clip and the two integrator holds are on).
    """
    u_i, u_a, e_i, e_a = control_law(inc_m, azi_m, sin_m, zi, za, r_i, r_a, g, kpi, kii, kpa,
                                     kia, cq, ce, sin0, inv_sin0)
    duty2 = u_i * u_i + u_a * u_a
    clip = (satf > 0.5) & (duty2 > 1.0)
    d = math.sqrt(duty2) if clip else 1.0
    us_i = u_i / d
    us_a = u_a / d
    hold = clip & (awf > 0.5)
    hold_i = hold & (e_i * us_i > 0.0)
    hold_a = hold & (e_a * us_a > 0.0)
    dinc, dazi, dzi, dza, dpi, dpa = plant(us_i, us_a, e_i, e_a, hold_i, hold_a, sin_inc, v,
                                            alpha, vtr, kdls, inv_sin0, dep, kh)
    return dinc, dazi, dzi, dza, u_i, u_a, duty2, dpi, dpa, mode_code(clip, hold_i, hold_a)


@njit(inline="always", **JIT)
def plant(us_i, us_a, e_i, e_a, hold_i, hold_a, sin_inc, v, alpha, vtr, kdls, inv_sin0, dep,
           kh):
    """Eqs (2)-(3) under the applied controls ``us_i``, ``us_a``, the integrators' rates
    (0 when held) and the Smith model's rates."""
    q = v if dep > 0.5 else 1.0
    dzi = 0.0 if hold_i else e_i * q
    dza = 0.0 if hold_a else e_a * q
    vk = v * kh
    return (v * (kdls * us_i - alpha * sin_inc), v * (kdls * us_a - vtr) / sin_inc, dzi, dza,
            vk * us_i, vk * us_a * inv_sin0)


@njit(cache=True, inline="always")
def mode_code(clip, hold_i, hold_a):
    """The discrete mode of the right-hand side as one number: 1 (demand clipped) + 2
    (inclination integrator held) + 4 (azimuth integrator held)."""
    return (1.0 if clip else 0.0) + (2.0 if hold_i else 0.0) + (4.0 if hold_a else 0.0)


@njit(inline="always", **JIT)
def _lane_rhs(z, o, inc_m, azi_m, sin_m, zi, za, sin_inc, v, alpha, vtr, r_i, r_a):
    """:func:`_rhs` with the lane's constants read from the scratch array (lane ``o``)."""
    W = LANES
    return _rhs(inc_m, azi_m, sin_m, zi, za, sin_inc, v, alpha, vtr, r_i, r_a,
                z[X_G * W + o], z[X_KPI * W + o],
                z[X_KII * W + o], z[X_KPA * W + o], z[X_KIA * W + o], z[X_KDLS * W + o],
                z[X_CQ * W + o], z[X_CE * W + o], z[X_SAT * W + o], z[X_AW * W + o],
                z[X_SIN0 * W + o], z[X_ISIN0 * W + o], z[X_DEP * W + o], z[X_KH * W + o])


@njit(inline="always", **JIT)
def stage1(z, h):
    """Vector part 1: the RK4 stage at the step start, for every lane."""
    W = LANES
    for o in range(W):
        fs = z[X_FS * W + o]
        mi = z[X_MI_T * W + o]
        ma = z[X_MA_T * W + o]
        pdi = z[X_PDI_T * W + o]
        pda = z[X_PDA_T * W + o]
        # prediction error e_p = y_m - x^(t - tau^) against the filter state w
        ri = mi - pdi - z[X_WI * W + o]
        ra = ma - pda - z[X_WA * W + o]
        k1i, k1a, k1zi, k1za, u_i, u_a, duty2, k1pi, k1pa, m1 = _lane_rhs(
            z, o, mi + ((z[X_PI * W + o] - pdi) + fs * ri),
            ma + ((z[X_PA * W + o] - pda) + fs * ra), z[X_MS_T * W + o],
            z[X_ZI * W + o], z[X_ZA * W + o], z[X_S * W + o], z[X_V_T * W + o],
            z[X_A_T * W + o], z[X_B_T * W + o], z[X_RI_T * W + o], z[X_RA_T * W + o])
        z[X_M1 * W + o] = m1
        z[X_K1WI * W + o] = ri * z[X_ITF_T * W + o]
        z[X_K1WA * W + o] = ra * z[X_ITF_T * W + o]
        z[X_K1I * W + o] = k1i
        z[X_K1A * W + o] = k1a
        z[X_K1ZI * W + o] = k1zi
        z[X_K1ZA * W + o] = k1za
        z[X_K1PI * W + o] = k1pi
        z[X_K1PA * W + o] = k1pa
        z[X_UI * W + o] = u_i
        z[X_UA * W + o] = u_a
        z[X_DUTY2 * W + o] = duty2
        z[X_DSIN * W + o] = z[X_C * W + o] * k1i
        z[X_SATN * W + o] += 1.0 if duty2 > 1.0 else 0.0


@njit(inline="always", **JIT)
def _stages234(z, o, h, exact):
    """RK4 stages 2-4 and the update of one lane; ``exact``: exact sin for large increments.

    Returns the new state (inc, azi, zi, za), the largest increment used in a series and
    the new Smith model and filter states (inc, azi each), the stage-2 and -3 rates
    (k2i, k2a, k3i, k3a) that :func:`_position` needs, and the mode codes of stages 2-4 as
    one number, m2 + 8 m3 + 64 m4 (:func:`switched` compares it with stage 1's).
    """
    W = LANES
    inc = z[X_INC * W + o]
    azi = z[X_AZI * W + o]
    zi = z[X_ZI * W + o]
    za = z[X_ZA * W + o]
    s = z[X_S * W + o]
    c = z[X_C * W + o]
    m0 = z[X_M0 * W + o] > 0.5
    k1i = z[X_K1I * W + o]
    k1a = z[X_K1A * W + o]
    pi_ = z[X_PI * W + o]
    pa = z[X_PA * W + o]
    k1pi = z[X_K1PI * W + o]
    k1pa = z[X_K1PA * W + o]
    fs = z[X_FS * W + o]
    wi = z[X_WI * W + o]
    wa = z[X_WA * W + o]
    k1wi = z[X_K1WI * W + o]
    k1wa = z[X_K1WA * W + o]
    itf_th = z[X_ITF_TH * W + o]
    hh = 0.5 * h
    # stage 2
    d2 = hh * k1i
    s2 = _stage_sin(s, c, d2, exact)
    im = inc + d2 if m0 else z[X_MI_TH * W + o]
    am = azi + hh * k1a if m0 else z[X_MA_TH * W + o]
    sm = s2 if m0 else z[X_MS_TH * W + o]
    pdi = z[X_PDI_TH * W + o]
    pda = z[X_PDA_TH * W + o]
    ri = im - pdi - (wi + hh * k1wi)
    ra = am - pda - (wa + hh * k1wa)
    k2wi = ri * itf_th
    k2wa = ra * itf_th
    k2i, k2a, k2zi, k2za, _, _, _, k2pi, k2pa, m2 = _lane_rhs(
        z, o, im + ((pi_ + hh * k1pi - pdi) + fs * ri),
        am + ((pa + hh * k1pa - pda) + fs * ra), sm,
        zi + hh * z[X_K1ZI * W + o], za + hh * z[X_K1ZA * W + o], s2,
        z[X_V_TH * W + o], z[X_A_TH * W + o], z[X_B_TH * W + o], z[X_RI_TH * W + o],
        z[X_RA_TH * W + o])
    # stage 3
    d3 = hh * k2i
    s3 = _stage_sin(s, c, d3, exact)
    im = inc + d3 if m0 else z[X_MI_TH * W + o]
    am = azi + hh * k2a if m0 else z[X_MA_TH * W + o]
    sm = s3 if m0 else z[X_MS_TH * W + o]
    ri = im - pdi - (wi + hh * k2wi)
    ra = am - pda - (wa + hh * k2wa)
    k3wi = ri * itf_th
    k3wa = ra * itf_th
    k3i, k3a, k3zi, k3za, _, _, _, k3pi, k3pa, m3 = _lane_rhs(
        z, o, im + ((pi_ + hh * k2pi - pdi) + fs * ri),
        am + ((pa + hh * k2pa - pda) + fs * ra), sm,
        zi + hh * k2zi, za + hh * k2za, s3,
        z[X_V_TH * W + o], z[X_A_TH * W + o], z[X_B_TH * W + o], z[X_RI_TH * W + o],
        z[X_RA_TH * W + o])
    # stage 4
    d4 = h * k3i
    s4 = _stage_sin(s, c, d4, exact)
    im = inc + d4 if m0 else z[X_MI_T1 * W + o]
    am = azi + h * k3a if m0 else z[X_MA_T1 * W + o]
    sm = s4 if m0 else z[X_MS_T1 * W + o]
    pdi = z[X_PDI_T1 * W + o]
    pda = z[X_PDA_T1 * W + o]
    ri = im - pdi - (wi + h * k3wi)
    ra = am - pda - (wa + h * k3wa)
    k4wi = ri * z[X_ITF_T1 * W + o]
    k4wa = ra * z[X_ITF_T1 * W + o]
    k4i, k4a, k4zi, k4za, _, _, _, k4pi, k4pa, m4 = _lane_rhs(
        z, o, im + ((pi_ + h * k3pi - pdi) + fs * ri),
        am + ((pa + h * k3pa - pda) + fs * ra), sm, zi + h * k3zi, za + h * k3za, s4,
        z[X_V_T1 * W + o], z[X_A_T1 * W + o], z[X_B_T1 * W + o], z[X_RI_T1 * W + o],
        z[X_RA_T1 * W + o])
    w = h / 6.0
    inc_n = inc + w * (k1i + 2.0 * (k2i + k3i) + k4i)
    azi_n = azi + w * (k1a + 2.0 * (k2a + k3a) + k4a)
    zi_n = zi + w * (z[X_K1ZI * W + o] + 2.0 * (k2zi + k3zi) + k4zi)
    za_n = za + w * (z[X_K1ZA * W + o] + 2.0 * (k2za + k3za) + k4za)
    pi_n = pi_ + w * (k1pi + 2.0 * (k2pi + k3pi) + k4pi)
    pa_n = pa + w * (k1pa + 2.0 * (k2pa + k3pa) + k4pa)
    wi_n = wi + w * (k1wi + 2.0 * (k2wi + k3wi) + k4wi)
    wa_n = wa + w * (k1wa + 2.0 * (k2wa + k3wa) + k4wa)
    big = max(max(abs(d2), abs(d3)), abs(d4))
    return (inc_n, azi_n, zi_n, za_n, big, pi_n, pa_n, wi_n, wa_n, k2i, k2a, k3i, k3a,
            m2 + CODE_BASE * m3 + CODE_BASE * CODE_BASE * m4)


@njit(inline="always", **JIT)
def finite_ok(inc, azi, zi, za, r_i, r_a, bound):
    return (math.isfinite(inc) & math.isfinite(azi) & math.isfinite(zi) & math.isfinite(za)
            & (abs(r_i - inc) <= bound) & (abs(r_a - azi) <= bound)
            & (inc > 1e-9) & (inc < math.pi - 1e-9))


#: Largest stage increment [rad] for which the position uses its short series (sin to d^5,
#: cos to d^4: errors below d^7/5040 = 2e-18 and d^6/720 = 1.4e-15 at 0.01 rad); larger
#: increments (near divergence, or a near-vertical hole turning fast) are redone exactly.
D_POS = 0.01


@njit(cache=True, inline="always")
def _pos_sc(s0, c0, d, exact):
    """(sin, cos) of x0 + d for the position: short series, or exact for ``exact``."""
    if exact:
        cd = math.cos(d)
        sd = math.sin(d)
    else:
        d2 = d * d
        cd = 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0)
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@njit(inline="always", **JIT)
def keep_step_start(z):
    """Vector part 2a: keep the state at the step start (for the scalar redo, the position)."""
    W = LANES
    for o in range(W):
        z[X_OINC * W + o] = z[X_INC * W + o]
        z[X_OAZI * W + o] = z[X_AZI * W + o]
        z[X_OZI * W + o] = z[X_ZI * W + o]
        z[X_OZA * W + o] = z[X_ZA * W + o]
        z[X_OS * W + o] = z[X_S * W + o]
        z[X_OC * W + o] = z[X_C * W + o]
        z[X_OTV * W + o] = z[X_TV * W + o]
        z[X_ONO * W + o] = z[X_NO * W + o]
        z[X_OEA * W + o] = z[X_EA * W + o]


@njit(inline="always", **JIT)
def _position(z, o, h, exact):
    """RK4 update of a lane's position over the attitude stages of its step.

    dTVD/dt = V cos(inc), dN/dt = V sin(inc) cos(azi), dE/dt = V sin(inc) sin(azi), with
    the attitude of stages 1-4 rebuilt from the step start's (inc, azi), their sin/cos and
    the stage rates (the values the attitude stages used), the direction weighted by the
    mean ROP over the step (the ROP is piecewise constant: the hole drilled in the step is
    then exact, also across a segment change; the measured depth itself is the schedule's
    exact integral, :func:`_md_at`).  The position does not feed back: the attitude is what
    it was without it.
    """
    W = LANES
    hh = 0.5 * h
    s = z[X_OS * W + o]
    c = z[X_OC * W + o]
    sa = z[X_SA * W + o]
    ca = z[X_CA * W + o]
    d2 = hh * z[X_K1I * W + o]
    d3 = hh * z[X_K2I * W + o]
    d4 = h * z[X_K3I * W + o]
    a2 = hh * z[X_K1A * W + o]
    a3 = hh * z[X_K2A * W + o]
    a4 = h * z[X_K3A * W + o]
    s2, c2 = _pos_sc(s, c, d2, exact)
    s3, c3 = _pos_sc(s, c, d3, exact)
    s4, c4 = _pos_sc(s, c, d4, exact)
    sa2, ca2 = _pos_sc(sa, ca, a2, exact)
    sa3, ca3 = _pos_sc(sa, ca, a3, exact)
    sa4, ca4 = _pos_sc(sa, ca, a4, exact)
    w = h / 6.0 * z[X_VB * W + o]
    z[X_TV * W + o] = z[X_OTV * W + o] + w * (c + 2.0 * (c2 + c3) + c4)
    z[X_NO * W + o] = z[X_ONO * W + o] + w * (s * ca + 2.0 * (s2 * ca2 + s3 * ca3) + s4 * ca4)
    z[X_EA * W + o] = z[X_OEA * W + o] + w * (s * sa + 2.0 * (s2 * sa2 + s3 * sa3) + s4 * sa4)


@njit(inline="always", **JIT)
def position_all(z, h):
    """Vector part 2c: the position update of every lane, then the sin/cos of the azimuth
    carried to the step end (series) and the largest stage increment of the step (beyond
    ``D_POS`` the driver redoes the position exactly).  Two loops: one loop with all the
    stores would exceed what LLVM's dependence analysis takes, and not vectorise."""
    W = LANES
    for o in range(W):
        _position(z, o, h, False)
    hh = 0.5 * h
    for o in range(W):
        sa = z[X_SA * W + o]
        ca = z[X_CA * W + o]
        da = z[X_AZI * W + o] - z[X_OAZI * W + o]
        cd, sd = _cos_sin_series(da)
        z[X_SA * W + o] = sa * cd + ca * sd
        z[X_CA * W + o] = ca * cd - sa * sd
        big = max(max(abs(hh * z[X_K1A * W + o]), abs(hh * z[X_K2A * W + o])),
                  abs(h * z[X_K3A * W + o]))
        big = max(max(max(big, abs(hh * z[X_K1I * W + o])), abs(hh * z[X_K2I * W + o])),
                  abs(h * z[X_K3I * W + o]))
        # the carried sin/cos of azi takes the full series (valid to D_SERIES): scaled so
        # that one comparison with D_POS checks both
        z[X_BIGA * W + o] = max(big, abs(da) * (D_POS / D_SERIES))


@njit(inline="always", **JIT)
def stage234_all(z, h):
    """Vector part 2b: stages 2-4, the update and the sin/cos recurrence, for every lane."""
    W = LANES
    for o in range(W):
        inc = z[X_INC * W + o]
        s = z[X_S * W + o]
        c = z[X_C * W + o]
        (inc_n, azi_n, zi_n, za_n, big, pi_n, pa_n, wi_n, wa_n, k2i, k2a, k3i,
         k3a, codes) = _stages234(z, o, h, False)
        z[X_SW * W + o] = codes
        z[X_OPI * W + o] = z[X_PI * W + o]
        z[X_OPA * W + o] = z[X_PA * W + o]
        z[X_PI * W + o] = pi_n
        z[X_PA * W + o] = pa_n
        z[X_OWI * W + o] = z[X_WI * W + o]
        z[X_OWA * W + o] = z[X_WA * W + o]
        z[X_WI * W + o] = wi_n
        z[X_WA * W + o] = wa_n
        z[X_K2I * W + o] = k2i
        z[X_K2A * W + o] = k2a
        z[X_K3I * W + o] = k3i
        z[X_K3A * W + o] = k3a
        dd = inc_n - inc
        cd, sd = _cos_sin_series(dd)
        z[X_S * W + o] = s * cd + c * sd
        z[X_C * W + o] = c * cd - s * sd
        z[X_INC * W + o] = inc_n
        z[X_AZI * W + o] = azi_n
        z[X_ZI * W + o] = zi_n
        z[X_ZA * W + o] = za_n
        z[X_BIG * W + o] = max(big, abs(dd))
        z[X_OK * W + o] = 1.0 if finite_ok(inc_n, azi_n, zi_n, za_n, z[X_RI_T1 * W + o],
                                            z[X_RA_T1 * W + o], z[X_BOUND * W + o]) else 0.0


@njit(cache=True, inline="always")
def switched(z, o):
    """Whether a later stage of lane ``o``'s step asked for another mode than stage 1 (the
    clip or a hold switched within the step; :mod:`.lfm_events` then locates it).  The
    stages' codes are kept as one number (a comparison of each in the stages' loop would
    keep LLVM from vectorising it)."""
    W = LANES
    return z[X_SW * W + o] != z[X_M1 * W + o] * (1.0 + CODE_BASE + CODE_BASE * CODE_BASE)


@njit(**JIT)
def redo_exact(z, o, h):
    """Redo a lane's stages 2-4 from the step start with exact sin for large increments."""
    W = LANES
    z[X_INC * W + o] = z[X_OINC * W + o]
    z[X_AZI * W + o] = z[X_OAZI * W + o]
    z[X_ZI * W + o] = z[X_OZI * W + o]
    z[X_ZA * W + o] = z[X_OZA * W + o]
    z[X_PI * W + o] = z[X_OPI * W + o]
    z[X_PA * W + o] = z[X_OPA * W + o]
    z[X_WI * W + o] = z[X_OWI * W + o]
    z[X_WA * W + o] = z[X_OWA * W + o]
    # the carried sin/cos (what the vector path used) is kept for the stages
    (inc_n, azi_n, zi_n, za_n, _, pi_n, pa_n, wi_n, wa_n, k2i, k2a, k3i,
     k3a, _) = _stages234(z, o, h, True)
    z[X_PI * W + o] = pi_n
    z[X_PA * W + o] = pa_n
    z[X_WI * W + o] = wi_n
    z[X_WA * W + o] = wa_n
    z[X_INC * W + o] = inc_n
    z[X_AZI * W + o] = azi_n
    z[X_ZI * W + o] = zi_n
    z[X_ZA * W + o] = za_n
    z[X_S * W + o] = math.sin(inc_n)
    z[X_C * W + o] = math.cos(inc_n)
    z[X_K2I * W + o] = k2i
    z[X_K2A * W + o] = k2a
    z[X_K3I * W + o] = k3i
    z[X_K3A * W + o] = k3a
    redo_position(z, o, h)
    ok = finite_ok(inc_n, azi_n, zi_n, za_n, z[X_RI_T1 * W + o], z[X_RA_T1 * W + o],
                    z[X_BOUND * W + o])
    z[X_OK * W + o] = 1.0 if ok else 0.0
    z[X_BIG * W + o] = 0.0


@njit(**JIT)
def redo_position(z, o, h):
    """Redo a lane's position update from the step start with exact sin/cos for large
    increments (the azimuth's sin/cos at the step start taken exactly)."""
    W = LANES
    z[X_SA * W + o] = math.sin(z[X_OAZI * W + o])
    z[X_CA * W + o] = math.cos(z[X_OAZI * W + o])
    _position(z, o, h, True)
    z[X_SA * W + o] = math.sin(z[X_AZI * W + o])
    z[X_CA * W + o] = math.cos(z[X_AZI * W + o])
    z[X_BIGA * W + o] = 0.0
