"""Low-fidelity model (LFM) batch kernel: eqs (2)-(3) under continuous PI/QBPI control.

One compiled function, :func:`simulate_lfm_batch`, integrates a batch of closed-loop runs
with the classical fixed-step RK4 scheme.  The controller is continuous-time, as in the
paper's Simulink model (Fig 11): the PI integrators are states, and the delayed measurement
theta(t - tau) is evaluated wherever RK4 evaluates the right-hand side, by cubic Hermite
interpolation of the stored trajectory (values and derivatives at every step).  The Hermite
interpolant is O(h^4) accurate, so the scheme keeps fourth order for constant delays.

The state of one run is (inc, azi, zi, za): attitude [rad] and the integrals of the measured
inclination/azimuth errors [rad min].  With measured angles inc_m, azi_m (docs/paper.md 3.4):

    e_inc = r_inc - inc_m,          e_azi = r_azi - azi_m
    U_inc = g (k_pi e_inc + k_ii zi),   U~_azi = g (k_pa e_azi + k_ia za)        eqs (56)-(57)
    U_azi = U~_azi | U~_azi / x3 | U~_azi sin(inc_m)                            eq (60)
    x3    = 1/sin(inc0) - (pi/2) (sin(inc_m) - sin(inc0))                        eq (61) as read
    duty  = sqrt(U_inc^2 + U_azi^2), clipped at 1 if saturating (direction kept)
    inc'  = V (K_dls U_inc - alpha sin(inc))                                     eq (2), (4)
    azi'  = V / sin(inc) (K_dls U_azi - V_tr)                                    eq (3), (5)
    zi'   = e_inc,  za' = e_azi   (frozen by conditional anti-windup when saturated and the
                                   error has the sign of the channel's control)

with the control transform U_dls = K_dls duty, U_tf = atan2(U_azi, U_inc), which turns
eqs (2)-(3) into (4)-(5) exactly when unsaturated.

Depth-domain controller (``DEPTH_DOMAIN``): zi' = V e_inc, za' = V e_azi (integrals over
drilled length, KII/KIA per ft), a per-lane select in the same right-hand side.

Smith predictor (``SMITH``; docs/depth-and-smith.md): model states x^ = (pi, pa) with
pi' = V K^ U_inc, pa' = V K^ U_azi / sin(inc0) (applied controls), their own history
(values and derivatives, read with the same Hermite interpolation at the model's delayed
time t - s_tau (t - t_m)), and the controller acting on inc_m + (pi - pi_d) + f (e_p - w)
(azimuth alike), e_p = inc_m - pi_d; f = 1 and the filter state w' = (e_p - w) / tau^ for
the filtered predictor, f = 0 for the plain one.  A lane without predictor has K^ = 0 and
f = 0: its model and filter states stay exactly 0 and the corrections add exactly 0, so its
arithmetic (and result) is that of the kernel without predictor.  Predictor lanes with a
constant delay use precomputed Hermite weights for the model too; otherwise the general
per-stage path.

Position along the hole is integrated with the attitude over the same RK4 stages:

    TVD' = V cos(inc),   N' = V sin(inc) cos(azi),   E' = V sin(inc) sin(azi)

(dTVD/dMD = cos inc, ...; from ``layout.TVD0, NORTH0, EAST0``), and the measured depth is the
exact integral of the piecewise-constant ROP from ``layout.MD0``.  The position does not feed
back into the attitude, whose signals are bit for bit what they are without it.  It has its
own vector loop (:func:`.lfm_simd.position_all`): the stage attitudes are rebuilt from the
step start, the stage rates and the carried sin/cos of inc and azi, by short Taylor series
(a lane whose stage increment exceeds ``lfm_simd.D_POS`` has its position redone with exact
sin/cos).

Survey mode (``survey_n > 0``): the controller sees MWD stations, not a continuous
measurement: each station's attitude (from the stored history at the time the bit was at
the station's depth) plus its errors, held from the step at which the sensor reaches it.
With drawn ISCWSA errors the station's true depth and attitude are first turned into the
measured ones (:func:`.survey_errors.measured_station`, as the HFM's stations).

With a well plan (``layout.PLAN`` >= 0) the targets r_inc, r_azi are the plan's attitude at
the bit's measured depth plus ``layout.LOOK_AHEAD``, read from the tabulated plan once per
step at the step's midpoint depth and held over the stages (:func:`.control.plan_reference`).

Implementation (SIMD over runs)
-------------------------------
The kernel integrates ``LANES`` runs side by side in one scratch array; the vector parts
(the right-hand side, the RK4 stages, the position) and that layout are in
:mod:`.lfm_simd`, the delayed measurement from the stored history in :mod:`.lfm_history`.
The driver here calls, at every step, the per-step pieces of :mod:`.lfm_steps` (history,
schedules, measurements, plan reference, divergence) around the vector stages; the chunk
loading and records are in :mod:`.lfm_lanes`.  The driver is compiled with the pipeline of
:mod:`.lfm_pipeline` so that the inlined pieces cost no reference counting.

Per-lane work that does not vectorise (segment pointers of the piecewise-constant ROP and
formation schedules, the delayed-measurement gathers from the stored history with per-lane
offsets, records every ``rec_every`` steps, the divergence check) runs in small scalar
loops over the lanes between the vector parts.  A run's result does not depend on which
runs share its chunk: lanes never exchange data, padding lanes (batch size not a multiple
of ``LANES``) are simulated but not written, and a diverged lane is restarted from its
initial state every step so that it stays finite without affecting its neighbours.

Measurement modes per run: no delay (the stage state is measured), a constant delay >= h
(fixed ``DELAY``, or eq (72) with a constant ROP: the Hermite weights are then the same at
every step and are computed once; the measurement for the step end is reused at the next
step start), and the general case (depth-based delay of a piecewise-constant ROP schedule,
or a constant delay shorter than the step), where the delayed time is found per stage.
"""


from __future__ import annotations

import numpy as np
from numba import njit

from . import layout as L
from .lfm_lanes import lane_arrays, load_chunk, record_lanes
from .lfm_pipeline import KernelCompiler
from .lfm_simd import (
    JIT,
    LANES,
    N_X,
    RESYNC,
    X_SATN,
    keep_step_start,
    position_all,
    stage1,
    stage234_all,
)
from .lfm_steps import (
    check_lanes,
    keep_rates,
    keep_values,
    measure_ahead,
    plan_targets,
    step_start,
    survey_stations,
)
from .survey_errors import FIELD_SIZE


@njit(pipeline_class=KernelCompiler, **JIT)
def simulate_lfm_batch(params, rop_t_min, rop_ft_per_min, rop_n, dist_t_min,
                       dist_alpha_rad_per_ft, dist_vtr_rad_per_ft, dist_n,
                       plan_md_ft, plan_inc_rad, plan_azi_rad, plan_n, survey, survey_n,
                       step_min, n_steps, rec_every, draw_ids=None, draw_n=None,
                       draw_field=None, draw_values=None, stations=None):
    """Integrate a batch of closed-loop LFM runs (RK4, continuous controller, delay).

    Parameters
    ----------
    params : float64 [n, layout.N_PARAMS]
    rop_t_min, rop_ft_per_min : float64 [n, K]; rop_n : int64 [n]
        Piecewise-constant ROP schedule per run.
    dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft : float64 [n, M]; dist_n : int64 [n]
        Piecewise-constant formation (alpha of V_dr = alpha sin inc, and V_tr).
    plan_md_ft, plan_inc_rad, plan_azi_rad : float64 [P, Q]; plan_n : int64 [P]
        Tabulated well plans (row ``params[i, PLAN]``, -1: none): the reference of a run
        with a plan is the table at the bit's depth + LOOK_AHEAD at each step's midpoint,
        held over the step (the midpoint rule: second order in h).
    survey : float64 [n, S, 4]; survey_n : int64 [n]
        Survey stations of each run (layout: t_take, t_meas, inc error, azi error); a run
        with ``survey_n > 0`` measures only at stations: from the first step starting at or
        after t_take, the controller holds the attitude the bit had at t_meas plus the
        errors, until the next station (before the first: the initial attitude).
    step_min : float
        RK4 step h [min].
    n_steps : int
        Number of steps (duration = n_steps h).
    rec_every : int
        Record every this many steps (t = 0 included).
    draw_ids : int64 [n, W]; draw_n : int64 [n]; draw_field : float64 [n, FIELD_SIZE];
    draw_values : float64 [n, S, W], optional
        The drawn ISCWSA survey errors (:class:`drillctl.packing.SurveyDraws`: weighting
        functions, their count, the header's field, the values per station); each station
        of a run with ``draw_n > 0`` is the compiled station of the true one
        (:func:`.lfm_history.take_station`) before its additive errors.  None: none.
    stations : float64 [n, S, 3], optional
        Filled with each run's stations as taken (measured MD [ft], inclination, azimuth
        [rad]; rows not taken untouched).

    Returns
    -------
    rec : float64 [n, n_steps // rec_every + 1, layout.N_SIGNALS]
        NaN after divergence.
    status : int64 [n]
    sat_steps : int64 [n]
        Steps at whose start the demand duty exceeded 1 (saturated, or would have been).

    Notes
    -----
    Runs are integrated ``LANES`` at a time (see the module docstring); the result of a run
    does not depend on the other runs of the batch.
    """
    W = LANES
    n = params.shape[0]
    h = step_min
    n_rec = n_steps // rec_every + 1
    rec = np.full((n, n_rec, L.N_SIGNALS), np.nan)
    status = np.zeros(n, dtype=np.int64)
    sat_steps = np.zeros(n, dtype=np.int64)
    if n == 0:
        return rec, status, sat_steps
    if draw_n is None:  # no drawn errors (a compile-time branch: the argument's type)
        d_ids = np.zeros((n, 1), np.int64)
        d_n = np.zeros(n, np.int64)
        d_field = np.zeros((n, FIELD_SIZE))
        d_values = np.zeros((n, 1, 1))
    else:
        d_ids, d_n, d_field, d_values = draw_ids, draw_n, draw_field, draw_values
    if stations is None:
        taken = np.empty((n, max(1, survey.shape[1]), 3))
    else:
        taken = stations
    hist = np.zeros((n_steps + 2, 6, W))
    hm_on = 0  # 1: some run of the batch has the Smith predictor (its model history is kept)
    for r in range(n):
        if params[r, L.SMITH] > 0.5:
            hm_on = 1
    hm = np.zeros(((n_steps + 2) * hm_on + 1 - hm_on, 4, W))
    z = np.zeros(N_X * W)
    (run, live, mode, fixed, inc0, azi0, kr, kd, nxt, cj, cw, pj, pw, prow, kp, ks, smith,
     filtered, dscale, depth) = lane_arrays(rop_t_min.shape[1])
    for first in range(0, n, W):
        n_live = load_chunk(z, run, live, mode, fixed, inc0, azi0, kr, kd, nxt, cj, cw, pj, pw,
                             prow, kp, ks, smith, filtered, dscale, depth, first, n, params,
                             rop_t_min, rop_ft_per_min, rop_n, survey_n, h)
        # ---- time steps (the pieces: lfm_steps; the vector stages: lfm_simd) ---------
        for i in range(n_steps + 1):
            t = i * h
            th = t + 0.5 * h
            t1 = t + h
            keep_values(z, hist, hm, i, i * hm_on, i % RESYNC == 0)
            step_start(z, hist, hm, i, t, h, run, live, mode, fixed, inc0, azi0, kr, kd, nxt, ks,
                       smith, filtered, dscale, depth, params, rop_t_min, rop_ft_per_min, rop_n,
                       dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft, dist_n)
            survey_stations(z, hist, i, t, h, run, mode, ks, inc0, azi0, depth, rop_t_min,
                            rop_ft_per_min, rop_n, survey, survey_n, d_ids, d_n, d_field,
                            d_values, taken)
            plan_targets(z, th, run, kr, prow, kp, depth, params, rop_t_min, rop_ft_per_min,
                         rop_n, plan_md_ft, plan_inc_rad, plan_azi_rad, plan_n)
            stage1(z, h)
            keep_rates(z, hist, hm, i, i * hm_on)
            if i % rec_every == 0:
                record_lanes(rec, i // rec_every, z, run, live, kr, depth, t, rop_t_min,
                             rop_ft_per_min)
            if i == n_steps:
                break
            measure_ahead(z, hist, hm, i, th, t1, h, run, live, mode, fixed, inc0, azi0, kr,
                          cj, cw, pj, pw, smith, filtered, dscale, depth, params, rop_t_min,
                          rop_ft_per_min, rop_n)
            keep_step_start(z)
            stage234_all(z, h)
            position_all(z, h)
            n_live = check_lanes(z, rec, status, sat_steps, i, t1, h, rec_every, n_rec, n_live,
                                 run, live, inc0, azi0, kr, depth, rop_t_min, rop_ft_per_min,
                                 rop_n)
            if n_live == 0:
                break
        for o in range(W):
            if live[o]:
                sat_steps[run[o]] = int(z[X_SATN * W + o])
    return rec, status, sat_steps
