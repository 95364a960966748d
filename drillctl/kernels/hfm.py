"""High-fidelity model (HFM) batch kernel: drilling cycle + toolface servo + attitude.

Paper Section 4 (eqs 10-13, Fig 5) and Section 7.2, read as in docs/paper.md 3.7-3.8.  Units: the
attitude in minutes, radians, feet; the servo in seconds (converted at the boundary
between the two: the servo's integrals are in seconds, divided by 60).

The drilling cycle, as implemented
----------------------------------
* Cycle ``k`` starts at ``t_k``: with ``CYCLE_MODE = CYCLE_FIXED`` at ``t_k = k t_cycle``
  (fixed starts, every cycle ``t_cycle`` long); with ``CYCLE_DRIFT`` the bias phase keeps
  ``t_bias = duty t_cycle`` and the next cycle starts when it ends, so the cycle length
  (switch time + t_bias) changes from cycle to cycle and the starts drift.  At ``t_k`` the
  attitude controller is sampled once on the *delayed*
  measurement and gives ``U_inc``, ``U_azi``; the duty is ``sqrt(U_inc^2 + U_azi^2)``,
  clipped at 1 (a real tool; the clip keeps the direction and is counted in
  ``sat_cycles``); the toolface demand is ``Uhat_tf(k) = atan2(U_azi, U_inc)``.
* ``t_bias = t_cycle duty`` (eq 10), ``t_neutral = t_cycle - t_bias``.  The neutral phase
  comes first (servo in velocity mode at the nutate rate ``w_hat``), then the bias phase
  (servo in position mode, demand ``Uhat_tf(k)``).
* The switch is at ``t_k + t_neutral - Delta t_neutral`` (eqs 11-13):
  ``alpha_tf = w_hat t_neutral - Uhat_tf(k) + Uhat_tf(k-1)``,
  ``dU = alpha_tf - 2 pi floor(alpha_tf / (2 pi) + 1/2)`` (in [-pi, pi), the interval the
  paper states for eq 12), ``Delta t_neutral = dU / w_hat``; the switch is clipped into
  ``[t_k, t_k + t_cycle]`` and rounded to the servo step grid.  A negative ``dU``
  lengthens the neutral phase.  The bias phase therefore lasts
  ``t_bias + Delta t_neutral`` (before clipping), not ``t_bias``: the delivered duty
  differs from the demanded one by up to ``pi / (w_hat t_cycle)``.
* ``Uhat_tf(-1)`` is the initial toolface, 0 rad; the servo starts at rest
  (``w = z = phi = 0``).
* Attitude, eqs (2)-(3) with the *actual* toolface ``phi(t)`` and the full ``K_dls`` in
  both phases: ``inc' = V (K cos phi - alpha sin inc)``,
  ``azi' = V / sin(inc) (K sin phi - V_tr)``.  The servo loop accumulates the trapezoid
  integrals of ``cos phi`` and ``sin phi`` over each step; the attitude is advanced with
  them at the end of every chunk of steps (chunks end at every event and at least every
  second), the slow factors ``sin(inc)``, ``1/sin(inc)`` evaluated at the chunk midpoint.
  This equals a per-step trapezoid update up to ``O(chunk^2)`` terms in the attitude rate
  (below 1e-9 rad per chunk for tool rates up to 1e-4 rad/s).
* Delayed measurement: the attitude is stored every second (``HIST_S``) and interpolated
  linearly at ``t_m``; ``t_m = t - params[DELAY]`` if that is finite, else the depth-based
  ``t_m`` with ``depth(t) - depth(t_m) = D_T`` from the piecewise-constant ROP; the initial
  attitude for ``t_m <= 0``.
* The attitude controller is the LFM's, sampled once per cycle (``dt`` = the coming
  cycle's length in min: ``t_cycle`` in fixed mode, switch time + t_bias in drift mode):
  ``U_inc = g (KPI e_inc + KII zi)``, ``Ut_azi = g (KPA e_azi + KIA za)``, compensator
  none / quasi-bilinear (``U_azi = Ut_azi / x3``,
  ``x3 = 1/sin(inc0) - (pi/2)(sin(inc_m) - sin(inc0))``) / exact (``Ut_azi sin(inc_m)``);
  then ``zi += e_inc dt``, ``za += e_azi dt``, except, with ``AW = 1`` and the duty clipped,
  for an integrator whose error has the sign of its channel's control.
* ROP and formation changes take effect at the servo step nearest to their time.
* Position (measured depth, TVD, north, east from ``MD0``, ``TVD0``, ``NORTH0``, ``EAST0``,
  NaN read as 0): dMD/dt = V, dTVD/dMD = cos inc, dN/dMD = sin inc cos azi,
  dE/dMD = sin inc sin azi, advanced with the attitude over every chunk by the midpoint
  rule on the chunk's mean attitude.

Only :mod:`numpy`, :mod:`numba`, :mod:`math` and the kernel modules :mod:`.layout`,
:mod:`.control`, :mod:`.cycle` and :mod:`.servo` are used.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import layout as L
from .control import control_law, plan_reference, rop_segment, sensor_time_min
from .cycle import cycle_switch_s
from .servo import TWO_PI, servo_advance, servo_matrices, wrap_angle
from .survey_errors import FIELD_SIZE, measured_station

#: Spacing of the stored attitude history used for the delayed measurement [s].
HIST_S = 1.0


@nb.njit(cache=True)
def _run_one(
    p,
    rop_t,
    rop_v,
    n_rop,
    dist_t,
    dist_a,
    dist_v,
    n_dist,
    duration_min,
    step_s,
    rec_every_min,
    rec,
    plan_md,
    plan_inc,
    plan_azi,
    plan_geom,
    n_plan,
    survey,
    n_surv,
    draw_ids,
    n_draw,
    draw_field,
    draw_values,
    stations,
):
    """Simulate one run into ``rec`` [n_rec, N_SIGNALS]; returns (status, sat_cycles).

    ``survey`` [S, 4], ``n_surv``: the run's survey stations (layout ``SV_*``; 0: continuous
    measurement): at each cycle start the controller takes the latest station the sensor
    has reached (the history at SV_MEAS plus the errors) and holds it until the next.
    With drawn ISCWSA errors (``n_draw`` > 0 weighting functions ``draw_ids``, the header
    ``draw_field``, the values ``draw_values`` [S, W]) the station's true depth and attitude
    are first turned into the measured ones
    (:func:`drillctl.kernels.survey_errors.measured_station`; station 0, the tie-in, exact),
    then its additive errors added.  Every station taken is written to ``stations`` [S, 3]
    (measured MD [ft], inclination, azimuth [rad]).

    ``plan_*``: the run's tabulated plan (used if ``p[PLAN] >= 0``): the reference is the
    table at the bit's depth + LOOK_AHEAD at each cycle start, held over the cycle."""
    inc0 = p[L.INC0]
    azi0 = p[L.AZI0]
    r_inc = p[L.R_INC]
    r_azi = p[L.R_AZI]
    kdls = p[L.KDLS]
    d_t = p[L.D_T]
    delay = p[L.DELAY]
    kpi = p[L.KPI]
    kii = p[L.KII]
    kpa = p[L.KPA]
    kia = p[L.KIA]
    g = p[L.GAIN_SCALE]
    depth_domain = p[L.DEPTH_DOMAIN] > 0.5  # integrate e over the cycle's drilled length
    comp = int(p[L.COMP])
    cq = 1.0 if comp == L.COMP_QB else 0.0
    ce = 1.0 if comp == L.COMP_EXACT else 0.0
    # fixed delay, or -1: depth-based (drillctl.kernels.control.sensor_time_min)
    fixed_delay = delay if math.isfinite(delay) else -1.0
    aw = p[L.AW] == 1.0
    bound = p[L.ERR_BOUND]
    cycle_s = p[L.CYCLE_S]
    nutate = p[L.NUTATE_S]
    dt_ctrl_min = cycle_s / 60.0
    drift = p[L.CYCLE_MODE] == L.CYCLE_DRIFT
    n_cycle = 1
    sin_inc0 = math.sin(inc0)
    inv_sin_inc0 = 1.0 / sin_inc0
    follow = p[L.PLAN] >= 0.0
    k_plan = 0
    k_surv = 0

    phi_vel, gam_vel, phi_pos, gam_pos = servo_matrices(
        p[L.TA_S], p[L.KP_S], p[L.KVP], p[L.KVI_S], step_s
    )

    # ROP: cumulative depth at segment starts (exact times, for the depth-based delay)
    cum = np.zeros(max(n_rop, 1))
    for j in range(1, n_rop):
        cum[j] = cum[j - 1] + rop_v[j - 1] * (rop_t[j] - rop_t[j - 1])

    n_total = int(round(duration_min * 60.0 / step_s))
    n_hist_every = max(1, int(round(HIST_S / step_s)))
    hist_dt_min = n_hist_every * step_s / 60.0
    n_hist_max = n_total // n_hist_every + 2
    hist_inc = np.empty(n_hist_max)
    hist_azi = np.empty(n_hist_max)
    n_hist = 0
    n_rec = rec.shape[0]

    # state
    inc = inc0
    azi = azi0
    md = p[L.MD0] if math.isfinite(p[L.MD0]) else 0.0
    md0 = md
    md_prev = md  # the previous survey station's true depth
    tvd = p[L.TVD0] if math.isfinite(p[L.TVD0]) else 0.0
    north = p[L.NORTH0] if math.isfinite(p[L.NORTH0]) else 0.0
    east = p[L.EAST0] if math.isfinite(p[L.EAST0]) else 0.0
    w = 0.0
    z = 0.0
    phi = 0.0
    c = 1.0
    s = 0.0
    r = 0.0
    position = False
    zi = 0.0
    za = 0.0
    inc_m = inc0
    azi_m = azi0
    u_inc = 0.0
    u_azi = 0.0
    duty = 0.0
    tf_prev = 0.0
    sat_cycles = 0
    status = L.STATUS_OK
    v = rop_v[0]
    alpha = dist_a[0]
    vtr = dist_v[0]
    i_rop = 1
    i_dist = 1
    next_rop = n_total + 1
    if n_rop > 1:
        next_rop = int(round(rop_t[1] * 60.0 / step_s))
    next_dist = n_total + 1
    if n_dist > 1:
        next_dist = int(round(dist_t[1] * 60.0 / step_s))

    k_cycle = 0
    next_cycle = 0
    next_switch = -1
    next_hist = 0
    next_rec = 0
    j_rec = 0
    n = 0
    while True:
        t_min = n * step_s / 60.0
        # --- divergence
        if (
            not (math.isfinite(inc) and math.isfinite(azi) and math.isfinite(phi))
            or abs(r_inc - inc) > bound
            or abs(r_azi - azi) > bound
            or not (1e-9 < inc < math.pi - 1e-9)
        ):
            status = L.STATUS_DIVERGED
            break
        # --- piecewise-constant ROP and formation
        while n >= next_rop:
            v = rop_v[i_rop]
            i_rop += 1
            next_rop = n_total + 1
            if i_rop < n_rop:
                next_rop = int(round(rop_t[i_rop] * 60.0 / step_s))
        while n >= next_dist:
            alpha = dist_a[i_dist]
            vtr = dist_v[i_dist]
            i_dist += 1
            next_dist = n_total + 1
            if i_dist < n_dist:
                next_dist = int(round(dist_t[i_dist] * 60.0 / step_s))
        # --- attitude history
        if n == next_hist:
            hist_inc[n_hist] = inc
            hist_azi[n_hist] = azi
            n_hist += 1
            next_hist += n_hist_every
        # --- cycle start: sample the controller on the delayed measurement
        if n == next_cycle:
            if n_surv > 0:  # survey stations: the latest taken, held until the next
                while k_surv < n_surv and t_min >= survey[k_surv, L.SV_TAKE]:
                    t_s = survey[k_surv, L.SV_MEAS]
                    a, b = _delayed(t_s, t_min, inc, azi, hist_inc, hist_azi, n_hist,
                                    hist_dt_min, inc0, azi0)
                    k_s = rop_segment(t_s, rop_t, n_rop)
                    md_st = md0 + cum[k_s] + rop_v[k_s] * (t_s - rop_t[k_s])
                    md_meas = md_st
                    if n_draw > 0 and k_surv > 0:
                        # the station's TVD: the bit's, back along the station's direction
                        md_meas, a, b = measured_station(
                            md_st, tvd - (md - md_st) * math.cos(a), a, b, md_st - md_prev,
                            draw_ids[:n_draw], draw_values[k_surv, :n_draw], draw_field)
                    md_prev = md_st
                    a += survey[k_surv, L.SV_DINC]
                    b += survey[k_surv, L.SV_DAZI]
                    stations[k_surv, 0] = md_meas
                    stations[k_surv, 1] = a
                    stations[k_surv, 2] = b
                    inc_m = a
                    azi_m = b
                    k_surv += 1
            else:
                t_m = sensor_time_min(t_min, rop_segment(t_min, rop_t, n_rop), fixed_delay,
                                      d_t, rop_t, rop_v, cum)
                inc_m, azi_m = _delayed(t_m, t_min, inc, azi, hist_inc, hist_azi, n_hist,
                                        hist_dt_min, inc0, azi0)
            if follow:
                k_plan, r_inc, r_azi = plan_reference(md + p[L.LOOK_AHEAD], k_plan, plan_md,
                                                      plan_inc, plan_azi, n_plan)
                r_azi += p[L.PLAN_AZI_SHIFT]
            u_inc, u_azi, e_inc, e_azi = control_law(
                inc_m, azi_m, math.sin(inc_m), zi, za, r_inc, r_azi, g, kpi, kii, kpa, kia,
                cq, ce, sin_inc0, inv_sin_inc0)
            duty = math.sqrt(u_inc * u_inc + u_azi * u_azi)
            if not math.isfinite(duty):
                status = L.STATUS_DIVERGED
                break
            clipped = duty > 1.0
            if clipped:
                u_inc /= duty
                u_azi /= duty
                duty = 1.0
                sat_cycles += 1
            tf_now = math.atan2(u_azi, u_inc)
            n_sw = int(round(cycle_switch_s(cycle_s, nutate, duty, tf_prev, tf_now) / step_s))
            if drift:
                # bias phase keeps t_bias = duty t_cycle (eq 10); the cycle start drifts
                n_cycle = max(1, n_sw + int(round(duty * cycle_s / step_s)))
                dt_ctrl_min = n_cycle * step_s / 60.0
            # depth domain: the coming cycle's drilled length at the cycle start's ROP
            dl = dt_ctrl_min * v if depth_domain else dt_ctrl_min
            if not (clipped and aw and e_inc * u_inc > 0.0):
                zi += e_inc * dl
            if not (clipped and aw and e_azi * u_azi > 0.0):
                za += e_azi * dl
            # keep phi small (the servo is invariant to a 2 pi shift of phi and r)
            shift = TWO_PI * math.floor(phi / TWO_PI + 0.5)
            phi -= shift
            r -= shift
            c = math.cos(phi)
            s = math.sin(phi)
            k_cycle += 1
            cycle_start = next_cycle
            if drift:
                next_cycle = cycle_start + n_cycle
            else:
                next_cycle = int(round(k_cycle * cycle_s / step_s))
            next_switch = min(cycle_start + n_sw, next_cycle)
            tf_prev = tf_now
            position = False
            r = nutate
        # --- neutral -> bias switch
        if n == next_switch:
            position = True
            r = phi + wrap_angle(tf_prev - phi)
            next_switch = -1
        # --- records
        if n == next_rec and j_rec < n_rec:
            rec[j_rec, L.S_T] = t_min
            rec[j_rec, L.S_INC] = inc
            rec[j_rec, L.S_AZI] = azi
            rec[j_rec, L.S_INC_M] = inc_m
            rec[j_rec, L.S_AZI_M] = azi_m
            rec[j_rec, L.S_U_INC] = u_inc
            rec[j_rec, L.S_U_AZI] = u_azi
            rec[j_rec, L.S_TF] = wrap_angle(phi)
            rec[j_rec, L.S_DLS] = duty * kdls
            rec[j_rec, L.S_PHASE] = 1.0 if position else 0.0
            rec[j_rec, L.S_MD] = md
            rec[j_rec, L.S_TVD] = tvd
            rec[j_rec, L.S_NORTH] = north
            rec[j_rec, L.S_EAST] = east
            j_rec += 1
            next_rec = int(round(j_rec * rec_every_min * 60.0 / step_s))
        if n >= n_total:
            break
        # --- next event
        n_next = min(next_cycle, next_hist, next_rop, next_dist, n_total)
        if j_rec < n_rec:
            n_next = min(n_next, next_rec)
        if next_switch >= 0:
            n_next = min(n_next, next_switch)
        m = n_next - n
        if position:
            w, z, phi, r, c, s, ic, is_ = servo_advance(
                phi_pos, gam_pos, w, z, phi, r, True, m, step_s, c, s
            )
        else:
            w, z, phi, r, c, s, ic, is_ = servo_advance(
                phi_vel, gam_vel, w, z, phi, r, False, m, step_s, c, s
            )
        # --- attitude over the chunk, eqs (2)-(3), toolface integrals in s -> min
        dt_min = m * step_s / 60.0
        ic_min = ic / 60.0
        is_min = is_ / 60.0
        d_inc = v * (kdls * ic_min - alpha * math.sin(inc) * dt_min)
        sin_mid = math.sin(inc + 0.5 * d_inc)
        inc_new = inc + v * (kdls * ic_min - alpha * sin_mid * dt_min)
        d_azi = v / sin_mid * (kdls * is_min - vtr * dt_min)
        # position over the chunk: midpoint rule on the chunk's mean attitude (the attitude
        # scheme's own order; it does not feed back)
        ds = v * dt_min
        inc_c = 0.5 * (inc + inc_new)
        azi_c = azi + 0.5 * d_azi
        sin_c = math.sin(inc_c)
        md += ds
        tvd += ds * math.cos(inc_c)
        north += ds * sin_c * math.cos(azi_c)
        east += ds * sin_c * math.sin(azi_c)
        azi += d_azi
        inc = inc_new
        n = n_next
    return status, sat_cycles


@nb.njit(cache=True, inline="always")
def _delayed(t_m, t_min, inc, azi, hist_inc, hist_azi, n_hist, hist_dt_min, inc0, azi0):
    """The attitude at time t_m [min] from the stored history (linear between samples; the
    initial attitude before the run, the current one's segment after the last sample)."""
    if t_m <= 0.0:
        return inc0, azi0
    f = t_m / hist_dt_min
    j0 = int(math.floor(f))
    if j0 + 1 < n_hist:
        fr = f - j0
        return (hist_inc[j0] + fr * (hist_inc[j0 + 1] - hist_inc[j0]),
                hist_azi[j0] + fr * (hist_azi[j0 + 1] - hist_azi[j0]))
    # between the last stored sample and now
    j0 = n_hist - 1
    t0 = j0 * hist_dt_min
    fr = 0.0
    if t_min > t0:
        fr = (t_m - t0) / (t_min - t0)
    return hist_inc[j0] + fr * (inc - hist_inc[j0]), hist_azi[j0] + fr * (azi - hist_azi[j0])


@nb.njit(cache=True, nogil=True)
def _run_index(
    i, params, rop_t, rop_v, rop_n, dist_t, dist_a, dist_v, dist_n, duration_min, step_s,
    rec_every, rec, status, sat, plan_md, plan_inc, plan_azi, plan_geom, plan_n, survey,
    survey_n, draw_ids, draw_n, draw_field, draw_values, stations,
):  # fmt: skip
    """Run ``i`` of the batch into ``rec[i]``, ``status[i]``, ``sat[i]`` (its plan row, or
    row 0 unused)."""
    j = int(params[i, L.PLAN]) if params[i, L.PLAN] >= 0.0 else 0
    st, sc = _run_one(
        params[i], rop_t[i], rop_v[i], rop_n[i], dist_t[i], dist_a[i], dist_v[i], dist_n[i],
        duration_min, step_s, rec_every, rec[i], plan_md[j], plan_inc[j], plan_azi[j],
        plan_geom[j], plan_n[j], survey[i], survey_n[i], draw_ids[i], draw_n[i],
        draw_field[i], draw_values[i], stations[i],
    )  # fmt: skip
    status[i] = st
    sat[i] = sc


# The same loop over :func:`_run_index` compiled twice: serially (releasing the GIL, for
# callers that parallelise over threads or processes) and with numba's ``prange``.
@nb.njit(cache=True, nogil=True)
def _batch_serial(*args):
    for i in range(args[0].shape[0]):
        _run_index(i, *args)


@nb.njit(cache=True, parallel=True)
def _batch_parallel(*args):
    for i in nb.prange(args[0].shape[0]):
        _run_index(i, *args)


def simulate_hfm_batch(
    params,
    rop_t_min,
    rop_ft_per_min,
    rop_n,
    dist_t_min,
    dist_alpha_rad_per_ft,
    dist_vtr_rad_per_ft,
    dist_n,
    duration_min,
    servo_step_s=1e-3,
    rec_every_min=0.5,
    parallel=False,
    plan=None,
    survey=None,
    draws=None,
    stations=None,
):
    """Simulate a batch of HFM runs (drilling cycle, toolface servo, eqs 2-3, 10-13).

    Parameters
    ----------
    params : float64 [n, layout.N_PARAMS]
        One row per run (:mod:`drillctl.kernels.layout`); used: INC0, AZI0, R_INC, R_AZI,
        KDLS, D_T, DELAY, KPI, KII, KPA, KIA, GAIN_SCALE, COMP, AW, ERR_BOUND, TA_S, KP_S,
        KVP, KVI_S, CYCLE_S, NUTATE_S, CYCLE_MODE, DEPTH_DOMAIN, MD0, TVD0, NORTH0, EAST0,
        PLAN, LOOK_AHEAD, PLAN_AZI_SHIFT.  SAT is ignored: the HFM always clips the duty
        at 1.
    rop_t_min, rop_ft_per_min : float64 [n, K]
        Piecewise-constant ROP segment starts [min] and values [ft/min].
    rop_n : int64 [n]
    dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft : float64 [n, M]
        Piecewise-constant formation: start [min], drop-rate constant alpha [rad/ft],
        turn-rate bias V_tr [rad/ft].
    dist_n : int64 [n]
    duration_min : float
        Simulated time [min].
    servo_step_s : float
        Servo step [s] (exact ZOH; sets the switch-time and toolface-integral resolution).
    rec_every_min : float
        Record spacing [min].
    parallel : bool
        Run the batch with numba ``prange`` (off by default: callers parallelise over
        processes).
    plan : tuple, optional
        (plan_md_ft, plan_inc_rad, plan_azi_rad, plan_geom, plan_n) of
        :mod:`drillctl.kernels.layout`
        (runs with PLAN >= 0 follow their row); None: no plan (PLAN taken as -1).
    survey : tuple, optional
        (survey [n, S, 4], survey_n [n]) of :mod:`drillctl.kernels.layout`; None: every run
        measures continuously.
    draws : tuple, optional
        The drawn ISCWSA survey errors (weight_ids int64 [n, W], n_weights int64 [n],
        field float64 [n, FIELD_SIZE], values float64 [n, S, W]:
        :class:`drillctl.packing.SurveyDraws`); None: none.
    stations : float64 [n, S, 3], optional
        Filled with each run's stations as taken (measured MD [ft], inclination, azimuth
        [rad]; rows not taken untouched).

    Returns
    -------
    rec : float64 [n, n_rec, layout.N_SIGNALS]
        Time series, t = 0 included; NaN after a divergence.
    status : int64 [n]
        STATUS_OK or STATUS_DIVERGED.
    sat_cycles : int64 [n]
        Number of cycles whose duty was clipped at 1.
    """
    params = np.ascontiguousarray(params, dtype=np.float64)
    if plan is None:
        plan = (np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)),
                np.zeros((1, 2, L.N_GEOM)), np.zeros(1, np.int64))
    n = params.shape[0]
    if survey is None:
        survey = (np.zeros((n, 1, 4)), np.zeros(n, np.int64))
    if draws is None:
        draws = (np.zeros((n, 1), np.int64), np.zeros(n, np.int64),
                 np.zeros((n, FIELD_SIZE)), np.zeros((n, 1, 1)))
    if stations is None:
        stations = np.full((n, max(1, survey[0].shape[1]), 3), np.nan)
    n_rec = L.n_records(duration_min, rec_every_min)
    rec = np.full((n, n_rec, L.N_SIGNALS), np.nan)
    status = np.zeros(n, dtype=np.int64)
    sat = np.zeros(n, dtype=np.int64)
    args = (
        params,
        np.ascontiguousarray(rop_t_min, dtype=np.float64),
        np.ascontiguousarray(rop_ft_per_min, dtype=np.float64),
        np.ascontiguousarray(rop_n, dtype=np.int64),
        np.ascontiguousarray(dist_t_min, dtype=np.float64),
        np.ascontiguousarray(dist_alpha_rad_per_ft, dtype=np.float64),
        np.ascontiguousarray(dist_vtr_rad_per_ft, dtype=np.float64),
        np.ascontiguousarray(dist_n, dtype=np.int64),
        float(duration_min),
        float(servo_step_s),
        float(rec_every_min),
        rec,
        status,
        sat,
        *(np.ascontiguousarray(a, dtype=np.float64) for a in plan[:4]),
        np.ascontiguousarray(plan[4], dtype=np.int64),
        np.ascontiguousarray(survey[0], dtype=np.float64),
        np.ascontiguousarray(survey[1], dtype=np.int64),
        np.ascontiguousarray(draws[0], dtype=np.int64),
        np.ascontiguousarray(draws[1], dtype=np.int64),
        np.ascontiguousarray(draws[2], dtype=np.float64),
        np.ascontiguousarray(draws[3], dtype=np.float64),
        np.ascontiguousarray(stations, dtype=np.float64),
    )
    if parallel:
        _batch_parallel(*args)
    else:
        _batch_serial(*args)
    return rec, status, sat
