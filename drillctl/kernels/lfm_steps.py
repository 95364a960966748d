"""The LFM driver's call-free per-step pieces, inlined into :func:`.lfm.simulate_lfm_batch`.

1. :func:`keep_values` -- the history at t (values), the exact sin/cos re-synchronisation;
2. :func:`plan_targets` -- the plan's reference for the step;
3. :func:`keep_rates` -- the history's derivatives at t (the rates of RK4 stage 1);
4. :func:`keep_positions`, :func:`keep_position_rates` -- the position history (position
   guidance from the continuous measurement only).

Each loops over the ``LANES`` lanes of the chunk.  They are inlined by numba
(``inline="always"``), which passes their array arguments as copies: each copy is a
reference-count increment before the body and a decrement after it.  LLVM's reference-count
pruning removes such a pair only when the body between them is simple, so these pieces are
written with full indexing (no views) and call only functions that LLVM inlines; the per-step
work that calls larger functions (schedules, delayed reads, survey stations, the scalar redo,
restarts) stays in the driver's own loops, where no copies are made (the measured cost of
each layout: docs/solver.md, "The LFM kernel's driver").
"""

from __future__ import annotations

import math

from numba import njit

from . import layout as L
from .control import plan_reference
from .lfm_guide import P_DEA, P_DNO, P_DTV, P_EA, P_NO, P_TV, cadence_at
from .lfm_history import H_AZI, H_DAZI, H_DINC, H_DPA, H_DPI, H_DSIN, H_INC, H_PA, H_PI, H_SIN
from .lfm_lanes import advance, md_at
from .lfm_simd import (
    JIT,
    LANES,
    X_AZI,
    X_C,
    X_CA,
    X_DSIN,
    X_EA,
    X_EV,
    X_G1T,
    X_GCS0,
    X_GCS1,
    X_GCS2,
    X_GS0,
    X_GUIDE,
    X_INC,
    X_K1A,
    X_K1I,
    X_K1PA,
    X_K1PI,
    X_MD0,
    X_NO,
    X_PA,
    X_PI,
    X_RA_T,
    X_RA_T1,
    X_RA_TH,
    X_RI_T,
    X_RI_T1,
    X_RI_TH,
    X_S,
    X_SA,
    X_TV,
    X_V_T,
)


@njit(inline="always", **JIT)
def keep_values(z, hist, hm, i, hm_i, resync):
    """The history at t (step i): inc, azi, sin(inc) and the Smith model's states (row
    ``hm_i`` of ``hm``); at a ``resync`` step the carried sin/cos of inc and azi exactly."""
    W = LANES
    for o in range(W):
        if resync:
            x = z[X_INC * W + o]
            z[X_S * W + o] = math.sin(x)
            z[X_C * W + o] = math.cos(x)
            x = z[X_AZI * W + o]
            z[X_SA * W + o] = math.sin(x)
            z[X_CA * W + o] = math.cos(x)
        hist[i, H_INC, o] = z[X_INC * W + o]
        hist[i, H_AZI, o] = z[X_AZI * W + o]
        hist[i, H_SIN, o] = z[X_S * W + o]
        hm[hm_i, H_PI, o] = z[X_PI * W + o]
        hm[hm_i, H_PA, o] = z[X_PA * W + o]


@njit(inline="always", **JIT)
def plan_targets(z, t, h, run, kr, prow, kp, depth, params, rop_t, rop_v, rop_n, plan_md,
                 plan_inc, plan_azi, plan_n):
    """The references of the lanes that follow a plan: the plan's attitude at the bit's
    measured depth (+ look-ahead) at th = t + h/2, held over the step; with exact events
    (``X_EV``) at t, t + h/2 and t + h, each for its stages.  Position guidance with a
    fixed step: the plan's attitude at s*(th) + L plus the law's correction, s* and the
    correction from the cadence (:func:`.lfm_guide.cadence_at`); with exact events the law
    itself (:mod:`.lfm_guide`)."""
    W = LANES
    for o in range(W):
        j = prow[o]
        if j >= 0 and z[X_GUIDE * W + o] > 0.5:
            if z[X_EV * W + o] < 0.5:  # position guidance, fixed step: from the cadence
                r = run[o]
                d0 = t - z[X_G1T * W + o]  # s* at t, for the event path's station search
                z[X_GS0 * W + o] = z[X_GCS0 * W + o] + d0 * (
                    z[X_GCS1 * W + o] + d0 * z[X_GCS2 * W + o])
                s_h, d_i, d_a = cadence_at(z, o, t + 0.5 * h)
                k, ip, ap = plan_reference(s_h + params[r, L.LOOK_AHEAD], kp[o], plan_md[j],
                                           plan_inc[j], plan_azi[j], plan_n[j])
                kp[o] = k
                ri = ip + d_i
                ra = ap + params[r, L.PLAN_AZI_SHIFT] + d_a
                z[X_RI_T * W + o] = ri
                z[X_RA_T * W + o] = ra
                z[X_RI_TH * W + o] = ri
                z[X_RA_TH * W + o] = ra
                z[X_RI_T1 * W + o] = ri
                z[X_RA_T1 * W + o] = ra
        elif j >= 0:
            r = run[o]
            ev = z[X_EV * W + o] > 0.5
            for q in range(3 if ev else 1):
                tq = t + 0.5 * h * (q if ev else 1)
                md = md_at(tq, advance(kr[o], tq, rop_t[r], rop_n[r]), z[X_MD0 * W + o],
                           depth[o], rop_t[r], rop_v[r]) + params[r, L.LOOK_AHEAD]
                k, ri, ra = plan_reference(md, kp[o], plan_md[j], plan_inc[j], plan_azi[j],
                                           plan_n[j])
                kp[o] = k
                ra += params[r, L.PLAN_AZI_SHIFT]
                if not ev or q == 0:
                    z[X_RI_T * W + o] = ri
                    z[X_RA_T * W + o] = ra
                if not ev or q == 1:
                    z[X_RI_TH * W + o] = ri
                    z[X_RA_TH * W + o] = ra
                if not ev or q == 2:
                    z[X_RI_T1 * W + o] = ri
                    z[X_RA_T1 * W + o] = ra


@njit(inline="always", **JIT)
def keep_rates(z, hist, hm, i, hm_i):
    """The history's derivatives at t (step i): the rates of RK4 stage 1."""
    W = LANES
    for o in range(W):
        hist[i, H_DINC, o] = z[X_K1I * W + o]
        hist[i, H_DAZI, o] = z[X_K1A * W + o]
        hist[i, H_DSIN, o] = z[X_DSIN * W + o]
        hm[hm_i, H_DPI, o] = z[X_K1PI * W + o]
        hm[hm_i, H_DPA, o] = z[X_K1PA * W + o]




@njit(inline="always", **JIT)
def keep_positions(z, hp, i):
    """The position history at t (step i, position guidance from the continuous
    measurement): TVD, north, east and, after RK4 stage 1, their rates (V times the
    direction at t, from the carried sin/cos: :func:`keep_position_rates`).  Pieces of their
    own, called only for a batch that needs them (an array argument of an inlined piece is
    not free)."""
    W = LANES
    for o in range(W):
        hp[i, P_TV, o] = z[X_TV * W + o]
        hp[i, P_NO, o] = z[X_NO * W + o]
        hp[i, P_EA, o] = z[X_EA * W + o]


@njit(inline="always", **JIT)
def keep_position_rates(z, hp, i):
    """The position history's rates at t (step i): see :func:`keep_positions`."""
    W = LANES
    for o in range(W):
        v = z[X_V_T * W + o]
        s = z[X_S * W + o]
        hp[i, P_DTV, o] = v * z[X_C * W + o]
        hp[i, P_DNO, o] = v * s * z[X_CA * W + o]
        hp[i, P_DEA, o] = v * s * z[X_SA * W + o]
