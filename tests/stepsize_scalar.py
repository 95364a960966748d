"""The automatic step's rule as it was written run by run (plain floats, before the rule was
vectorised over a batch): the oracle the batch rule of :mod:`drillctl.stepsize` is checked
against (tests/test_stepsize.py: the same steps, bit for bit, on the shipped studies and on
random scenarios).  The constants are the library's, so a recalibration moves both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drillctl.kernels import layout as L
from drillctl.scenario import Scenario
from drillctl.stepsize import C_IMAGE, C_RK4, MAX_HALVINGS


@dataclass(frozen=True)
class TimeScales:
    """What the rule reads of a run (internal units: min, rad, ft).

    Attributes
    ----------
    bandwidth_per_min : tuple of float
        ``w`` of the inclination and azimuth loops [1/min].
    amplitude_rad : tuple of float
        ``A`` of the two loops [rad].
    gain_per_min : float
        ``G = K k_p``, the larger of the two loops' proportional gains [1/min].
    delay_min : float
        Smallest delay over the run [min] (0: none).
    breaks : tuple of (float, float)
        Schedule changes ``(t_min, |Delta f| [rad/min])`` (a random formation's draws
        included).
    duration_min : float
    """

    bandwidth_per_min: tuple[float, float]
    amplitude_rad: tuple[float, float]
    gain_per_min: float
    delay_min: float
    breaks: tuple[tuple[float, float], ...]
    duration_min: float


def _bandwidth(gain_per_min: float, kp: float, ki_per_min: float) -> float:
    """Largest |pole| of s^2 + K k_p s + K k_i [1/min] (eqs 63-71, delay left out)."""
    b, c = gain_per_min * kp, gain_per_min * ki_per_min
    disc = b * b - 4.0 * c
    if disc >= 0.0:
        return 0.5 * (b + math.sqrt(disc))
    return math.sqrt(c)  # complex pair: |lambda|^2 = c


def _comp_factor(compensator: str, inc: float, inc0: float) -> float:
    """Azimuth loop-gain factor c(inc) of the compensator (eq 3 with eq 60)."""
    s = math.sin(inc)
    if compensator == "none":
        return 1.0 / s
    if compensator == "exact":
        return 1.0
    x3 = 1.0 / math.sin(inc0) - 0.5 * math.pi * (s - math.sin(inc0))
    return 1.0 / abs(x3 * s)


def time_scales(scen: Scenario) -> TimeScales:
    """The time scales of one LFM run that :func:`estimate_error_rad` reads."""
    tool, dist, c = scen.tool, scen.disturbance, scen.controller
    if dist.random is not None:  # the draws: read the run as the kernel gets it
        from drillctl.packing import pack

        pk = pack([scen])
        return time_scales_row(pk.params[0], pk.rop_t_min[0], pk.rop_ft_per_min[0],
                               int(pk.rop_n[0]), pk.dist_t_min[0],
                               pk.dist_alpha_rad_per_ft[0], pk.dist_vtr_rad_per_ft[0],
                               int(pk.dist_n[0]), scen.solver.duration_min)
    p = [math.nan] * L.N_PARAMS
    p[L.INC0], p[L.AZI0] = scen.initial.inc_rad, scen.initial.azi_rad
    p[L.R_INC], p[L.R_AZI] = scen.target.inc_rad, scen.target.azi_rad
    p[L.KDLS], p[L.D_T] = tool.kdls_rad_per_ft, tool.sensor_offset_ft
    p[L.DELAY] = math.nan if tool.delay_min is None else tool.delay_min
    from drillctl.gains import gain_scale

    p[L.KPI], p[L.KII], p[L.KPA], p[L.KIA] = c.kpi, c.kii_internal, c.kpa, c.kia_internal
    p[L.DEPTH_DOMAIN] = float(c.domain == "depth")
    # layout.GAIN_SCALE: 1, or per-a: 1/(a_ref * 1 min) (time), 1/(K_dls * 1 ft) (depth)
    p[L.GAIN_SCALE] = gain_scale(scen)
    p[L.SAT], p[L.AW] = float(c.saturate), float(c.antiwindup == "conditional")
    form = [(0.0, dist.drop_rate_rad_per_ft, dist.turn_rate_rad_per_ft)]
    for st in dist.steps:  # each step holds the values from its time on
        row = (st.t_min, st.drop_rate_rad_per_ft, st.turn_rate_rad_per_ft)
        if st.t_min == 0.0:
            form[0] = row
        else:
            form.append(row)
    return _scales(p, c.compensator, [t for t, _ in tool.rop_schedule],
                   [v for _, v in tool.rop_schedule], [f[0] for f in form],
                   [f[1] for f in form], [f[2] for f in form], scen.solver.duration_min)


_COMPENSATORS = {L.COMP_NONE: "none", L.COMP_QB: "quasi-bilinear", L.COMP_EXACT: "exact"}


def time_scales_row(params, rop_t_min, rop_ft_per_min, rop_n, dist_t_min,
                    dist_alpha_rad_per_ft, dist_vtr_rad_per_ft, dist_n,
                    duration_min) -> TimeScales:
    """:func:`time_scales` of one run given as a row of the kernel arrays.

    Parameters
    ----------
    params : float64 [layout.N_PARAMS]
    rop_t_min, rop_ft_per_min : float64 [K]; rop_n : int
    dist_t_min, dist_alpha_rad_per_ft, dist_vtr_rad_per_ft : float64 [M]; dist_n : int
        One row of the arrays of :mod:`drillctl.kernels.layout` (a random formation's
        draws are in the formation schedule).
    duration_min : float
    """
    p = np.asarray(params, dtype=float).tolist()
    return _scales(p, _COMPENSATORS[int(p[L.COMP])], np.asarray(rop_t_min[:rop_n]).tolist(),
                   np.asarray(rop_ft_per_min[:rop_n]).tolist(),
                   np.asarray(dist_t_min[:dist_n]).tolist(),
                   np.asarray(dist_alpha_rad_per_ft[:dist_n]).tolist(),
                   np.asarray(dist_vtr_rad_per_ft[:dist_n]).tolist(), float(duration_min))


def _scales(p, comp, rop_times, rops, dist_t, dist_a, dist_v, duration_min) -> TimeScales:
    """The rule's reading of a run from plain floats (``p`` indexed by layout columns)."""
    vmax = max(rops)
    kd = p[L.KDLS]
    g = p[L.GAIN_SCALE]
    kpi, kii, kpa, kia = p[L.KPI], p[L.KII], p[L.KPA], p[L.KIA]
    if p[L.DEPTH_DOMAIN] == 1.0:  # integral gains per ft: over time they act as k_i V
        kii, kia = kii * vmax, kia * vmax
    inc0, r_inc = p[L.INC0], p[L.R_INC]
    incs = (inc0, r_inc)
    sin_lo = min(math.sin(x) for x in incs)
    sin_hi = max(math.sin(x) for x in incs)
    k_inc = g * vmax * kd
    k_azi = k_inc * max(_comp_factor(comp, x, inc0) for x in incs)
    w = (_bandwidth(k_inc, kpi, kii), _bandwidth(k_azi, kpa, kia))

    # the formation over the run (a random formation's draws included)
    m = [k for k in range(len(dist_t)) if k == 0 or dist_t[k] < duration_min]
    alphas = [dist_a[k] for k in m]
    vtrs = [dist_v[k] for k in m]
    a_max, v_max = max(abs(a) for a in alphas), max(abs(v) for v in vtrs)
    d = (vmax * a_max * sin_hi, vmax * v_max / sin_lo)  # disturbance rates [rad/min]
    e0 = (abs(r_inc - inc0), abs(p[L.R_AZI] - p[L.AZI0]))
    amp = tuple(e + (dd / ww if ww > 0.0 else dd * duration_min)
                for e, dd, ww in zip(e0, d, w, strict=True))

    # the right-hand side at t = 0 (measurement = initial attitude, integrals 0)
    u_inc = g * kpi * e0[0]
    u_azi = g * kpa * e0[1] * _comp_factor(comp, inc0, inc0) * math.sin(inc0)
    duty = math.hypot(u_inc, u_azi)
    if p[L.SAT] > 0.5 and duty > 1.0:
        u_inc, u_azi = u_inc / duty, u_azi / duty
    rate_per_ft = (abs(kd * u_inc) + abs(alphas[0]) * math.sin(inc0),
                   (abs(kd * u_azi) + abs(vtrs[0])) / math.sin(inc0))

    tau = p[L.DELAY] if math.isfinite(p[L.DELAY]) else p[L.D_T] / vmax
    breaks = []
    for k in range(1, len(rops)):
        jump = abs(rops[k] - rops[k - 1]) * max(
            r + dd / vmax for r, dd in zip(rate_per_ft, d, strict=True))
        breaks.append((rop_times[k], jump))
    for k in m[1:]:
        jump = max(vmax * abs(alphas[k] - alphas[k - 1]) * sin_hi,
                   vmax * abs(vtrs[k] - vtrs[k - 1]) / sin_lo)
        breaks.append((dist_t[k], jump))
    return TimeScales(w, amp, max(k_inc * kpi, k_azi * kpa), tau, tuple(breaks), duration_min)


def estimate_error_rad(ts: TimeScales, h: float) -> float:
    """The rule's estimate E(h) of the global attitude error at step ``h`` [rad]."""
    e_rk = max(C_RK4 * a * w * ts.duration_min * (h * w) ** 4
               for a, w in zip(ts.amplitude_rad, ts.bandwidth_per_min, strict=True))
    jumps = [jump for _, jump in ts.breaks]
    e_image = 0.0
    if ts.delay_min > 0.0 and jumps:
        e_image = C_IMAGE * ts.gain_per_min * (h * h) * (
            max(jumps) + math.sqrt(sum(j * j for j in jumps)))
    return e_rk + e_image


def choose_step_min(scen: Scenario, tolerance_rad: float) -> float:
    """The auto step of one run [min] (ValueError: none meets the tolerance)."""
    return _ladder(time_scales(scen), scen.solver.record_every_min, tolerance_rad)


def steps_for_rows(packed, duration_min: float, record_every_min: float,
                   tolerance_rad: float) -> np.ndarray:
    """The auto step of every run of a batch in kernel arrays [min], row by row."""
    n = packed.params.shape[0]
    out = np.empty(n)
    for i in range(n):
        ts = time_scales_row(packed.params[i], packed.rop_t_min[i], packed.rop_ft_per_min[i],
                             int(packed.rop_n[i]), packed.dist_t_min[i],
                             packed.dist_alpha_rad_per_ft[i], packed.dist_vtr_rad_per_ft[i],
                             int(packed.dist_n[i]), duration_min)
        out[i] = _ladder(ts, record_every_min, tolerance_rad)
    return out


def _ladder(ts: TimeScales, record_every_min: float, tolerance_rad: float) -> float:
    for k in range(MAX_HALVINGS + 1):
        h = record_every_min / 2.0**k
        if h > ts.duration_min:
            continue
        if ts.delay_min > 0.0 and h > ts.delay_min * (1.0 + 1e-12):
            continue
        if estimate_error_rad(ts, h) <= tolerance_rad:
            return h
    raise ValueError(
        f"no step down to record_every / 2**{MAX_HALVINGS} meets the tolerance "
        f"{tolerance_rad:g} rad"
    )
