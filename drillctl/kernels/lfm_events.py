"""Exact events of the LFM kernel: one lane's RK4 step cut at its events (a scalar path).

A fixed-step RK4 step across a point where the right-hand side jumps or kinks makes an error
of first or second order in the step, whatever the step.  With ``layout.EVENTS`` (the
automatic step, :mod:`drillctl.stepsize`) a lane's step that holds such a point is redone
here, from the state at the step start, as RK4 sub-steps that end on every event:

* **known events**, whose times are known before the step: a survey station's take time
  (the held measurement jumps), a ROP or formation change (the rates jump), the bit's depth
  plus the look-ahead passing a plan station (the reference's slope jumps; attitude
  guidance), and the end of the run (``layout.UNTIL_MD``).  A sub-step ends on them.
* **switches of the discrete mode**: the demand duty crossing 1 (the clip of a saturating
  controller) and, while clipped, an integrator's hold of the conditional anti-windup
  (e U changing sign).  Between switches the mode is frozen: each sub-step integrates one
  smooth right-hand side (the clipped one continued as U / |U|, the held one with a zero
  rate).  A switch is detected by the mode the values ask for at the sub-step's later
  stages and end, and located by the Illinois (modified regula falsi) iteration on the
  switching function phi of the frozen mode (the smallest margin of duty^2 - 1 and e_inc
  U_inc, e_azi U_azi to their switch, each taken with the sign that is positive in the
  frozen mode) evaluated at the end of a trial sub-step from the last event; the sub-step
  then ends on the located time, where the mode changes.  More than :data:`MAX_SWITCHES`
  switches in one step (a sliding regime of the anti-windup, where the hold chatters) and
  the rest of the step takes the mode the values ask for at each stage, as the vector path.

A lane without ``EVENTS`` comes here only for its last step, which ends on the end depth.

The sub-steps read the same things as the vector stages of :mod:`.lfm_simd` (the delayed
measurement from the stored history, :mod:`.lfm_history`; the held survey station; the
plan's reference at each stage's depth), with exact sin/cos; the position is integrated
over the same stages.  The history keeps its uniform grid: only the state at the step end
goes into it, as after any step.

The lane's state in a sub-step is ``Y_*``: attitude, integrators, the Smith model and
filter states, position (TVD, north, east).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import layout as L
from .control import control_law, plan_reference, sensor_time_min
from .guidance import next_station
from .lfm_guide import evaluate, guide_take, known_at
from .lfm_history import measure, measure_model, take_station
from .lfm_lanes import advance, md_at, time_at_drilled
from .lfm_simd import (
    JIT,
    LANES,
    X_AW,
    X_AZI,
    X_BIG,
    X_BIGA,
    X_BOUND,
    X_C,
    X_CA,
    X_CE,
    X_CQ,
    X_DEP,
    X_DUTY2,
    X_EA,
    X_EV,
    X_FS,
    X_G,
    X_GK,
    X_GS,
    X_GS0,
    X_GUIDE,
    X_INC,
    X_ISIN0,
    X_KDLS,
    X_KH,
    X_KIA,
    X_KII,
    X_KPA,
    X_KPI,
    X_MA_T,
    X_MD0,
    X_MI_T,
    X_MS_T,
    X_NO,
    X_OAZI,
    X_OEA,
    X_OINC,
    X_OK,
    X_ONO,
    X_OPA,
    X_OPI,
    X_OTV,
    X_OWA,
    X_OWI,
    X_OZA,
    X_OZI,
    X_PA,
    X_PI,
    X_RA_T,
    X_RA_T1,
    X_RI_T,
    X_RI_T1,
    X_S,
    X_SA,
    X_SAT,
    X_SIN0,
    X_TEND,
    X_TEV,
    X_TK1,
    X_TK2,
    X_TV,
    X_UA,
    X_UI,
    X_WA,
    X_WI,
    X_ZA,
    X_ZI,
    finite_ok,
    plant,
)

#: Switches located in one step before the rest of the step takes, at each stage, the mode
#: its values ask for (a sliding regime: the anti-windup hold chattering on e U = 0).
MAX_SWITCHES = 12
#: Iterations of the switch location, and its tolerance relative to the step.
LOCATE_ITER = 60
LOCATE_RTOL = 1e-13
#: Hysteresis of the switches (the switching functions duty^2 - 1, e U are O(0.1-1)): a
#: mode is left where its margin reaches -HYST, so that the state after a switch is HYST
#: inside the new mode (a clipped demand with both integrators held and a held measurement
#: is constant: without it, it would sit on duty = 1 to rounding, and the fixed-step stages
#: of the next step would flip between the modes).  The switch moves by HYST over the
#: function's rate (about 1e-9 min): an attitude error far below 1e-12 rad.
HYST = 1e-12

# the lane's state in a sub-step
Y_INC, Y_AZI, Y_ZI, Y_ZA, Y_PI, Y_PA, Y_WI, Y_WA, Y_TV, Y_NO, Y_EA = range(11)
N_Y = 11
# rows of the scratch array: the state at the last event, a trial end, the stage state, the
# four stage rates
R_Y, R_OUT, R_STAGE, R_K1 = 0, 1, 2, 3


#: The context of a lane's event step (:func:`event_step` builds it; one tuple instead of
#: two dozen arguments at every right-hand side): the histories (attitude, Smith model,
#: position), the run's ROP schedule and the lane's drilled depth at its segments, its plan
#: table and geometry, measurement mode, fixed delay, Smith delay scale and flags, initial
#: attitude, sensor offset, step index and step, plan row, plan pointer, look-ahead, azimuth
#: branch.
(C_HIST, C_HM, C_HP, C_ROP_T, C_ROP_V, C_DEPTH, C_PMD, C_PINC, C_PAZI, C_PGEOM, C_PN,
 C_MODE, C_FX, C_DSCALE, C_SMITH, C_FILT, C_INC0, C_AZI0, C_DT, C_I, C_H, C_J, C_KP, C_LOOK,
 C_SHIFT) = range(25)


@njit(**JIT)
def _deriv(z, o, tau, y, dy, code, free, v, alpha, vtr, kseg, ctx, out):
    """Rates ``dy`` of the lane's state ``y`` at time ``tau`` in mode ``code`` (or, ``free``,
    the mode the values ask for); ``out`` gets U_inc, U_azi, duty^2, the values' mode code,
    the switching function phi of ``code``, the measurement (inc, azi) the controller acted
    on, and with position guidance the closest point and its row.  ``v, alpha, vtr,
    kseg``: the sub-step's ROP, formation and ROP segment; ``ctx``: :data:`C_HIST` ..."""
    W = LANES
    md_mode = ctx[C_MODE]
    i = ctx[C_I]
    h = ctx[C_H]
    inc0 = ctx[C_INC0]
    azi0 = ctx[C_AZI0]
    rop_t = ctx[C_ROP_T]
    rop_v = ctx[C_ROP_V]
    depth = ctx[C_DEPTH]
    # the measurement at tau
    pdi = 0.0
    pda = 0.0
    itf = 0.0
    tm = tau
    if md_mode == 0:
        mi = y[Y_INC]
        ma = y[Y_AZI]
        ms = math.sin(mi)
    elif md_mode == 3:
        mi = z[X_MI_T * W + o]
        ma = z[X_MA_T * W + o]
        ms = z[X_MS_T * W + o]
    else:
        tm = tau - ctx[C_FX] if md_mode == 1 else sensor_time_min(
            tau, kseg, ctx[C_FX], ctx[C_DT], rop_t, rop_v, depth)
        mi, ma, ms = measure(tm, i, h, ctx[C_HIST], o, inc0, azi0, z[X_SIN0 * W + o])
        if ctx[C_SMITH]:
            dscale = ctx[C_DSCALE]
            pdi, pda = measure_model(tau - dscale * (tau - tm), i, h, ctx[C_HM], o)
            if ctx[C_FILT]:
                itf = 1.0 / (dscale * (tau - tm))
    # the reference at tau
    if ctx[C_J] >= 0:
        md_tau = md_at(tau, kseg, z[X_MD0 * W + o], depth, rop_t, rop_v)
        if z[X_GUIDE * W + o] > 0.5:
            x0, x1, x2 = known_at(z, o, md_tau, tm, i, h, ctx[C_HP], md_mode, mi, ma, y[Y_TV],
                                  y[Y_NO], y[Y_EA], rop_v[0], inc0, azi0)
            ri, ra, s_star, k_star, _, _ = evaluate(z, o, x0, x1, x2, ctx[C_PMD], ctx[C_PINC],
                                                    ctx[C_PAZI], ctx[C_PGEOM], ctx[C_PN])
            out[7] = s_star
            out[8] = k_star
        else:
            _, ri, ra = plan_reference(md_tau + ctx[C_LOOK], ctx[C_KP], ctx[C_PMD],
                                       ctx[C_PINC], ctx[C_PAZI], ctx[C_PN])
            ra += ctx[C_SHIFT]
    else:
        ri = z[X_RI_T * W + o]
        ra = z[X_RA_T * W + o]
    # the controller (Smith predictor and filter as in lfm_simd.stage1)
    fs = z[X_FS * W + o]
    pe_i = mi - pdi - y[Y_WI]
    pe_a = ma - pda - y[Y_WA]
    u_i, u_a, e_i, e_a = control_law(mi + ((y[Y_PI] - pdi) + fs * pe_i),
                                     ma + ((y[Y_PA] - pda) + fs * pe_a), ms, y[Y_ZI], y[Y_ZA],
                                     ri, ra, z[X_G * W + o], z[X_KPI * W + o],
                                     z[X_KII * W + o], z[X_KPA * W + o], z[X_KIA * W + o],
                                     z[X_CQ * W + o], z[X_CE * W + o], z[X_SIN0 * W + o],
                                     z[X_ISIN0 * W + o])
    duty2 = u_i * u_i + u_a * u_a
    sat = z[X_SAT * W + o] > 0.5
    aw = z[X_AW * W + o] > 0.5
    # the mode the values ask for: free, as lfm_simd._rhs decides it; frozen, with a
    # hysteresis of HYST (a component flips only once its margin is below -HYST, and a
    # located switch ends there: the new mode starts HYST inside, where rounding cannot
    # flip it back in the next step's stages)
    gi = e_i * u_i
    ga = e_a * u_a
    if free:
        clip_v = sat and duty2 > 1.0
        dv = math.sqrt(duty2) if clip_v else 1.0
        hi_v = clip_v and aw and e_i * (u_i / dv) > 0.0
        ha_v = clip_v and aw and e_a * (u_a / dv) > 0.0
        vcode = (1 if clip_v else 0) + (2 if hi_v else 0) + (4 if ha_v else 0)
        c = vcode
    else:
        c = int(code)
        vcode = c
        if sat:
            if (duty2 - 1.0 if c & 1 else 1.0 - duty2) < -HYST:  # the clip flips
                clip_v = not (c & 1)
                vcode = (1 + (2 if aw and gi > 0.0 else 0) + (4 if aw and ga > 0.0 else 0)
                         if clip_v else 0)
            elif aw and c & 1:
                if (gi if c & 2 else -gi) < -HYST:
                    vcode ^= 2
                if (ga if c & 4 else -ga) < -HYST:
                    vcode ^= 4
    d = math.sqrt(duty2) if c & 1 else 1.0
    s_inc = math.sin(y[Y_INC])
    dinc, dazi, dzi, dza, dpi, dpa = plant(u_i / d, u_a / d, e_i, e_a, (c & 2) != 0,
                                           (c & 4) != 0, s_inc, v, alpha, vtr,
                                           z[X_KDLS * W + o], z[X_ISIN0 * W + o],
                                           z[X_DEP * W + o], z[X_KH * W + o])
    dy[Y_INC] = dinc
    dy[Y_AZI] = dazi
    dy[Y_ZI] = dzi
    dy[Y_ZA] = dza
    dy[Y_PI] = dpi
    dy[Y_PA] = dpa
    dy[Y_WI] = pe_i * itf
    dy[Y_WA] = pe_a * itf
    dy[Y_TV] = v * math.cos(y[Y_INC])
    dy[Y_NO] = v * s_inc * math.cos(y[Y_AZI])
    dy[Y_EA] = v * s_inc * math.sin(y[Y_AZI])
    # phi: the smallest margin to a switch of the frozen mode plus HYST (positive inside
    # it, zero where it switches)
    phi = math.inf
    if sat:
        phi = duty2 - 1.0 if c & 1 else 1.0 - duty2
        if aw and c & 1:
            phi = min(phi, gi if c & 2 else -gi)
            phi = min(phi, ga if c & 4 else -ga)
        phi += HYST
    out[0] = u_i
    out[1] = u_a
    out[2] = duty2
    out[3] = vcode
    out[4] = phi
    out[5] = mi
    out[6] = ma


@njit(**JIT)
def _substep(z, o, ta, hs, s, code, free, v, alpha, vtr, kseg, ctx, out):
    """One RK4 sub-step of length ``hs`` from ``s[R_Y]`` at ``ta`` into ``s[R_OUT]``, in mode
    ``code`` (or free).  Returns the mode code the values ask for at the first of stages
    2-4 and the end that differs from ``code`` (-1 if none) and the time it is at; ``out``
    holds what :func:`_deriv` gives at the end state."""
    y = s[R_Y]
    st = s[R_STAGE]
    yo = s[R_OUT]
    first = -1
    t_first = ta + hs
    # stage q: its time, the state it reads (y + c hs k_{q-1}), its rates
    for q in range(4):
        c = 0.0 if q == 0 else (0.5 if q < 3 else 1.0)
        if q > 0:
            kq = s[R_K1 + q - 1]
            for m in range(N_Y):
                st[m] = y[m] + c * hs * kq[m]
        _deriv(z, o, ta + c * hs, y if q == 0 else st, s[R_K1 + q], code, free, v, alpha,
               vtr, kseg, ctx, out)
        if q > 0 and first < 0 and int(out[3]) != code:
            first = int(out[3])
            t_first = ta + c * hs
    w = hs / 6.0
    for m in range(N_Y):
        yo[m] = y[m] + w * (s[R_K1, m] + 2.0 * (s[R_K1 + 1, m] + s[R_K1 + 2, m])
                            + s[R_K1 + 3, m])
    # the end state (its rates go to the scratch's stage row; only `out` is used)
    _deriv(z, o, ta + hs, yo, st, code, free, v, alpha, vtr, kseg, ctx, out)
    if int(out[3]) != code:  # the end decides when it differs (a stage is only a prediction)
        first = int(out[3])
        t_first = ta + hs
    elif first >= 0 and t_first == ta + hs:  # stage 4 only: its prediction, not the end
        first = -1
        t_first = ta + hs
    return first, t_first


@njit(**JIT)
def next_known_event(z, o, ta, s_now, md_mode, rop_t, rop_n, depth, rop_v, dist_t, dist_n,
                     sv, n_sv, ks, j, look, plan_md, plan_geom, plan_n):
    """The first known event of lane ``o`` after ``ta`` [min]: the end of the run, and with
    ``EVENTS`` the next ROP or formation change, the next survey station's take time, the
    first kink of the delayed measurement (the sensor leaving the constant history before
    the run, ``X_TK1``; with a Smith predictor its model's, ``X_TK2``) and the reference's
    kinks at the plan's stations: with attitude guidance the bit's depth plus the
    look-ahead reaching the next one; with position guidance the closest point ``s_now``
    (at ``ta``) plus the look-ahead, or itself, reaching one, predicted at the ROP in
    force (a second-order prediction: the error it leaves is of fourth order)."""
    W = LANES
    t_ev = z[X_TEND * W + o]
    if z[X_EV * W + o] < 0.5:
        return t_ev
    for x in (X_TK1, X_TK2):
        if z[x * W + o] > ta:
            t_ev = min(t_ev, z[x * W + o])
    for k in range(1, rop_n):
        if rop_t[k] > ta:
            t_ev = min(t_ev, rop_t[k])
            break
    for k in range(1, dist_n):
        if dist_t[k] > ta:
            t_ev = min(t_ev, dist_t[k])
            break
    if md_mode == 3 and ks < n_sv:
        t_ev = min(t_ev, sv[ks, L.SV_TAKE])
    if j >= 0:
        k = advance(0, ta, rop_t, rop_n)
        md0 = z[X_MD0 * W + o]
        guided = z[X_GUIDE * W + o] > 0.5
        q = (s_now if guided else md_at(ta, k, md0, depth, rop_t, rop_v)) + look
        for which in range(2 if guided else 1):
            qq = q if which == 0 else s_now
            nxt = next_station(qq, plan_md, plan_geom, plan_n)
            if math.isfinite(nxt):
                if guided:
                    t_ev = min(t_ev, ta + (nxt - qq) / rop_v[k])
                else:
                    t_ev = min(t_ev, time_at_drilled(nxt - look - md0, rop_t, rop_v, rop_n,
                                                     depth))
    return t_ev


@njit(**JIT)
def event_step(z, o, i, t, h, hist, hm, hp, md_mode, fx, dscale, smith, filtered, inc0, azi0,
               p, rop_t, rop_v, rop_n, depth, dist_t, dist_a, dist_v, dist_n, j, kp, ks,
               plan_md, plan_inc, plan_azi, plan_geom, plan_n, sv, n_sv, scratch, out, r,
               draw_ids, draw_n, draw_field, draw_values, stations):
    """Redo lane ``o``'s step i from t (its kept step-start state) to t + h, or to the end of
    the run if that comes first, cut at its events (module docstring).

    The new state goes into the lane's slots (sin/cos exact, the divergence flag set); the
    survey pointer ``ks[o]`` advances over the stations taken (and with position guidance
    the survey polyline; the stations into ``stations[r]``, through the run's drawn ISCWSA
    errors if any: :func:`.lfm_history.take_station`).  Returns True if the run ended
    (then the lane's measurement,
    controls and demand at the end are in its slots for the last record, and its time is
    ``z[X_TEND]``)."""
    W = LANES
    s = scratch
    y = s[R_Y]
    y[Y_INC] = z[X_OINC * W + o]
    y[Y_AZI] = z[X_OAZI * W + o]
    y[Y_ZI] = z[X_OZI * W + o]
    y[Y_ZA] = z[X_OZA * W + o]
    y[Y_PI] = z[X_OPI * W + o]
    y[Y_PA] = z[X_OPA * W + o]
    y[Y_WI] = z[X_OWI * W + o]
    y[Y_WA] = z[X_OWA * W + o]
    y[Y_TV] = z[X_OTV * W + o]
    y[Y_NO] = z[X_ONO * W + o]
    y[Y_EA] = z[X_OEA * W + o]
    t1 = t + h
    t_end = z[X_TEND * W + o]
    stop = min(t1, t_end)
    ended = t_end <= t1
    look = p[L.LOOK_AHEAD]
    free = z[X_EV * W + o] < 0.5
    ctx = (hist, hm, hp, rop_t, rop_v, depth, plan_md, plan_inc, plan_azi, plan_geom, plan_n,
           md_mode, fx, dscale, smith, filtered, inc0, azi0, p[L.D_T], i, h, j, kp[o], look,
           p[L.PLAN_AZI_SHIFT])
    ta = t
    s_now = z[X_GS0 * W + o]  # the closest point at t (position guidance)
    # the mode at the step start (the values decide; later, the located switches)
    k_seg = advance(0, t, rop_t, rop_n)
    m_seg = advance(0, t, dist_t, dist_n)
    _deriv(z, o, t, y, s[R_K1], 0, True, rop_v[k_seg], dist_a[m_seg], dist_v[m_seg], k_seg,
           ctx, out)
    code = int(out[3])
    n_sw = 0
    tol = LOCATE_RTOL * max(h, 1.0)
    while ta < stop:
        tb = min(stop, next_known_event(z, o, ta, s_now, md_mode, rop_t, rop_n, depth, rop_v,
                                        dist_t, dist_n, sv, n_sv, ks[o], j, look, plan_md,
                                        plan_geom, plan_n))
        if tb <= ta:  # an event at ta itself (already applied): the stop or the next one
            tb = stop
        tm = 0.5 * (ta + tb)  # the segments in force over the sub-step
        k_seg = advance(0, tm, rop_t, rop_n)
        m_seg = advance(0, tm, dist_t, dist_n)
        v = rop_v[k_seg]
        al = dist_a[m_seg]
        vt = dist_v[m_seg]
        first, t_first = _substep(z, o, ta, tb - ta, s, code, free, v, al, vt, k_seg, ctx,
                                  out)
        if first >= 0 and not free:
            # a switch in (ta, tb]: bracket it and locate it on phi of the frozen mode
            phi_lo = 0.0
            lo = ta
            hi = t_first
            if t_first < tb:  # seen at a stage: is the mode there another one?
                _substep(z, o, ta, hi - ta, s, code, free, v, al, vt, k_seg, ctx, out)
                if int(out[3]) == code:  # a stage's prediction only: no switch
                    first = -1
                    _substep(z, o, ta, tb - ta, s, code, free, v, al, vt, k_seg, ctx, out)
            if first >= 0:
                phi_hi = min(out[4], -1e-300)
                new_code = int(out[3])
                side = 0
                for _ in range(LOCATE_ITER):
                    if hi - lo <= tol:
                        break
                    if phi_lo > 0.0:
                        tq = hi - phi_hi * (hi - lo) / (phi_hi - phi_lo)
                    else:
                        tq = 0.5 * (lo + hi)
                    if not (lo < tq < hi):
                        tq = 0.5 * (lo + hi)
                    _substep(z, o, ta, tq - ta, s, code, free, v, al, vt, k_seg, ctx, out)
                    if int(out[3]) != code:
                        hi = tq
                        phi_hi = min(out[4], -1e-300)
                        new_code = int(out[3])
                        if side == -1:
                            phi_lo *= 0.5
                        side = -1
                    else:
                        lo = tq
                        phi_lo = max(out[4], 0.0)
                        if side == 1:
                            phi_hi *= 0.5
                        side = 1
                # end the sub-step on the located switch (the trial at hi), change the mode
                _substep(z, o, ta, hi - ta, s, code, free, v, al, vt, k_seg, ctx, out)
                for q in range(N_Y):
                    y[q] = s[R_OUT, q]
                ta = hi
                s_now = out[7]
                code = new_code
                n_sw += 1
                if n_sw >= MAX_SWITCHES:
                    free = True
                continue
        for q in range(N_Y):
            y[q] = s[R_OUT, q]
        ta = tb
        s_now = out[7]
        # a survey station taken at ta: the held measurement jumps (mode from the values)
        taken = False
        if md_mode == 3 and ks[o] < n_sv and sv[ks[o], L.SV_TAKE] <= ta:
            ks[o] = take_station(z, o, i, h, hist, sv, n_sv, ks[o], ta, inc0, azi0, t,
                                 z[X_MD0 * W + o], depth, rop_t, rop_v, rop_n, r, draw_ids,
                                 draw_n, draw_field, draw_values, stations)
            if z[X_GUIDE * W + o] > 0.5:
                guide_take(z, o, sv[ks[o] - 1, L.SV_MEAS], advance(0, ta, rop_t, rop_n),
                           z[X_MD0 * W + o], depth, rop_t, rop_v, h)
            taken = True
        if ta < stop or taken:
            k_seg = advance(0, ta, rop_t, rop_n)
            m_seg = advance(0, ta, dist_t, dist_n)
            _deriv(z, o, ta, y, s[R_K1], 0, True, rop_v[k_seg], dist_a[m_seg], dist_v[m_seg],
                   k_seg, ctx, out)
            s_now = out[7]
            code = int(out[3])
    # the new state
    z[X_INC * W + o] = y[Y_INC]
    z[X_AZI * W + o] = y[Y_AZI]
    z[X_ZI * W + o] = y[Y_ZI]
    z[X_ZA * W + o] = y[Y_ZA]
    z[X_PI * W + o] = y[Y_PI]
    z[X_PA * W + o] = y[Y_PA]
    z[X_WI * W + o] = y[Y_WI]
    z[X_WA * W + o] = y[Y_WA]
    z[X_TV * W + o] = y[Y_TV]
    z[X_NO * W + o] = y[Y_NO]
    z[X_EA * W + o] = y[Y_EA]
    z[X_S * W + o] = math.sin(y[Y_INC])
    z[X_C * W + o] = math.cos(y[Y_INC])
    z[X_SA * W + o] = math.sin(y[Y_AZI])
    z[X_CA * W + o] = math.cos(y[Y_AZI])
    z[X_BIG * W + o] = 0.0
    z[X_BIGA * W + o] = 0.0
    ok = finite_ok(y[Y_INC], y[Y_AZI], y[Y_ZI], y[Y_ZA], z[X_RI_T1 * W + o],
                   z[X_RA_T1 * W + o], z[X_BOUND * W + o])
    z[X_OK * W + o] = 1.0 if ok else 0.0
    if z[X_GUIDE * W + o] > 0.5:
        z[X_GS * W + o] = s_now
        z[X_GK * W + o] = out[8]
    if ended:
        # what the last record shows: the controls and the measurement at the end
        z[X_UI * W + o] = out[0]
        z[X_UA * W + o] = out[1]
        z[X_DUTY2 * W + o] = out[2]
        z[X_MI_T * W + o] = out[5]
        z[X_MA_T * W + o] = out[6]
    z[X_TEV * W + o] = next_known_event(z, o, stop, s_now, md_mode, rop_t, rop_n, depth, rop_v,
                                        dist_t, dist_n, sv, n_sv, ks[o], j, look, plan_md,
                                        plan_geom, plan_n)
    return ended


@njit(**JIT)
def new_scratch():
    """The scratch rows :func:`event_step` works in, and its ``out`` vector."""
    return np.zeros((R_K1 + 4, N_Y)), np.zeros(9)
