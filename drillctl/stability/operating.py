"""The operating points along a run: which ROPs and inclinations its loops are analysed at.

A run's attitude loops change along it: the time-domain loop gain ``V_rop K_dls`` with every
ROP segment, the azimuth loop gain with the inclination (``1 / sin(inc)`` without
compensator; the quasi-bilinear compensator is linearised at the initial inclination).  The
loops are analysed frozen at (:mod:`drillctl.stability.design_margins`):

* every ROP segment the run drills in (those starting before ``solver.duration``);
* the inclinations the run passes: with a plan, the range of the plan's inclination over the
  measured depths the reference is read at (the start to the depth drilled in the run's
  duration, plus the look-ahead), and the initial inclination; without a plan, the range
  from the initial inclination to the target.  The range is sampled at its ends and its
  middle (:data:`INCLINATION_SAMPLES` points): the loop gains are monotone in the
  inclination over (0, 90 deg] for PI and the exact compensator, and the quasi-bilinear
  compensator's gain has one extremum, so the ends carry the extremes of the gain; the
  middle sample guards a margin that is not monotone in the gain.

Built from a batch's kernel arrays (:func:`points_from_packed`, what a sweep's worker has) or
from scenarios (:func:`points_from_scenarios`, through :func:`drillctl.packing.pack`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..kernels import layout as L
from ..packing import Packed, schedule_time_at_depth
from .design_margins import DesignPoints

#: Inclinations sampled over a run's range (its ends and, between them, evenly spaced).
INCLINATION_SAMPLES = 3


def end_time_min(pk: Packed, duration_min) -> np.ndarray:
    """When each run ends [min]: ``duration_min``, or earlier where its bit reaches
    ``solver.until_md`` (``layout.UNTIL_MD``) first (its piecewise-constant ROP)."""
    dur = np.array(np.broadcast_to(np.asarray(duration_min, dtype=float),
                                   (pk.params.shape[0],)), dtype=float)
    until = pk.params[:, L.UNTIL_MD] - pk.params[:, L.MD0]
    for i in np.flatnonzero(np.isfinite(until)):
        k = int(pk.rop_n[i])
        sched = list(zip(pk.rop_t_min[i, :k], pk.rop_ft_per_min[i, :k], strict=True))
        dur[i] = min(dur[i], schedule_time_at_depth(sched, float(until[i])))
    return dur


def drilled_ft(pk: Packed, duration_min) -> np.ndarray:
    """Hole drilled by each run in ``duration_min`` [ft] (its piecewise-constant ROP)."""
    t = pk.rop_t_min
    v = pk.rop_ft_per_min
    k = t.shape[1]
    dur = np.broadcast_to(np.asarray(duration_min, dtype=float), (t.shape[0],))[:, None]
    used = np.arange(k)[None, :] < pk.rop_n[:, None]
    nxt = np.concatenate([t[:, 1:], np.full((t.shape[0], 1), np.inf)], axis=1)
    nxt = np.where(np.arange(k)[None, :] + 1 < pk.rop_n[:, None], nxt, np.inf)
    span = np.clip(np.minimum(nxt, dur) - t, 0.0, None)
    return np.sum(np.where(used, v * np.where(np.isfinite(span), span, 0.0), 0.0), axis=1)


def rop_segments(pk: Packed, duration_min) -> np.ndarray:
    """The ROP [ft/min] of every segment each run drills in, [n, K] (nan beyond)."""
    t = pk.rop_t_min
    k = t.shape[1]
    dur = np.broadcast_to(np.asarray(duration_min, dtype=float), (t.shape[0],))[:, None]
    used = (np.arange(k)[None, :] < pk.rop_n[:, None]) & ((t < dur) | (np.arange(k) == 0))
    return np.where(used, pk.rop_ft_per_min, np.nan)


def inclination_range(pk: Packed, md_end_ft) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest operating inclination of each run [rad] (module docstring):
    plan runs over the plan from the start depth to ``md_end_ft`` plus the look-ahead."""
    p = pk.params
    inc0 = p[:, L.INC0]
    lo = np.minimum(inc0, p[:, L.R_INC])
    hi = np.maximum(inc0, p[:, L.R_INC])
    plan = p[:, L.PLAN]
    md_end = np.broadcast_to(np.asarray(md_end_ft, dtype=float), inc0.shape)
    for row in np.unique(plan[plan >= 0]).astype(np.int64).tolist():  # the runs of each plan
        runs = np.flatnonzero(plan == row)
        n = int(pk.plan_n[row])
        md = pk.plan_md_ft[row, :n]
        inc = pk.plan_inc_rad[row, :n]
        a = p[runs, L.MD0] + p[runs, L.LOOK_AHEAD]
        b = md_end[runs] + p[runs, L.LOOK_AHEAD]
        r_lo = np.minimum(np.minimum(np.interp(a, md, inc), np.interp(b, md, inc)), inc0[runs])
        r_hi = np.maximum(np.maximum(np.interp(a, md, inc), np.interp(b, md, inc)), inc0[runs])
        # the table rows strictly inside (a, b): [first, stop) of the sorted depths
        first = np.searchsorted(md, a, side="right")
        stop = np.searchsorted(md, b, side="left")
        inside = stop > first
        if inside.any():
            bounds = np.stack([first[inside], stop[inside]], axis=1).ravel()
            padded = np.append(inc, inc[-1])  # reduceat may start at n
            r_lo[inside] = np.minimum(r_lo[inside], np.minimum.reduceat(padded, bounds)[::2])
            r_hi[inside] = np.maximum(r_hi[inside], np.maximum.reduceat(padded, bounds)[::2])
        lo[runs], hi[runs] = r_lo, r_hi
    return lo, hi


def inclination_samples(lo, hi, n: int = INCLINATION_SAMPLES) -> np.ndarray:
    """``n`` inclinations evenly over [lo, hi] per run, [runs, n]; one where lo == hi (the
    others nan)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    f = np.linspace(0.0, 1.0, n)[None, :]
    out = lo[:, None] + f * (hi - lo)[:, None]
    out[:, 1:] = np.where((hi > lo)[:, None], out[:, 1:], np.nan)
    return out


def points_from_packed(pk: Packed, *, duration_min, survey_interval_ft,
                       drop_rate_rad_per_ft=0.0, convergence_length_ft=None
                       ) -> DesignPoints:
    """The design points of a batch from its kernel arrays.

    Parameters
    ----------
    pk : Packed
        The batch in kernel layout (:mod:`drillctl.kernels.layout`).
    duration_min : array_like [n]
        Each run's ``solver.duration`` [min].
    survey_interval_ft : array_like [n]
        Survey interval [ft]; nan without ``[survey]``.
    drop_rate_rad_per_ft : array_like [n]
        The drop-rate pole of the inclination loop (``[stability] include_drop_rate``: the
        run's base drop rate; else 0).
    convergence_length_ft : array_like [n], optional
        Position guidance's convergence length; nan with the attitude reference.  Default:
        the packed runs' own (``layout.CONV_LEN`` where ``layout.GUIDANCE`` is position).
    """
    p = pk.params
    duration_min = end_time_min(pk, duration_min)
    if convergence_length_ft is None:
        convergence_length_ft = np.where(p[:, L.GUIDANCE] == L.GUIDE_POSITION,
                                         p[:, L.CONV_LEN], np.nan)
    drilled = drilled_ft(pk, duration_min)
    lo, hi = inclination_range(pk, p[:, L.MD0] + drilled)
    return DesignPoints.of(
        depth_domain=p[:, L.DEPTH_DOMAIN] > 0.5,
        compensator=p[:, L.COMP],
        kpi=p[:, L.KPI], kii=p[:, L.KII], kpa=p[:, L.KPA], kia=p[:, L.KIA],
        gain_scale=p[:, L.GAIN_SCALE],
        kdls_rad_per_ft=p[:, L.KDLS],
        rop_ft_per_min=rop_segments(pk, duration_min),
        inc_rad=inclination_samples(lo, hi),
        inc0_rad=p[:, L.INC0],
        sensor_offset_ft=p[:, L.D_T],
        delay_min=p[:, L.DELAY],
        survey_interval_ft=survey_interval_ft,
        drop_rate_rad_per_ft=drop_rate_rad_per_ft,
        convergence_length_ft=convergence_length_ft,
        predictor=p[:, L.SMITH],
        predictor_kdls_scale=p[:, L.SMITH_KDLS] / p[:, L.KDLS],
        predictor_delay_scale=p[:, L.SMITH_DELAY_SCALE],
    )


def scenario_extras(scenarios: Sequence, include_drop_rate: bool) -> dict:
    """The per-run arguments of :func:`points_from_packed` that the kernel arrays do not
    hold, from the runs' scenarios."""
    return {
        "duration_min": np.array([s.solver.duration_min for s in scenarios]),
        "survey_interval_ft": np.array([np.nan if s.survey is None else s.survey.interval_ft
                                        for s in scenarios]),
        "drop_rate_rad_per_ft": np.array([s.disturbance.drop_rate_rad_per_ft
                                          if include_drop_rate else 0.0 for s in scenarios]),
    }


def points_from_scenarios(scenarios: Sequence, include_drop_rate: bool = False
                          ) -> DesignPoints:
    """:func:`points_from_packed` of scenarios (packed by :func:`drillctl.packing.pack`)."""
    from ..packing import pack

    return points_from_packed(pack(list(scenarios)),
                              **scenario_extras(scenarios, include_drop_rate))
