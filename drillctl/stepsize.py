"""The automatic RK4 step of the LFM: ``solver.step = "auto"`` with ``solver.tolerance``.

:func:`resolve` turns a scenario whose solver asks for ``"auto"`` into one whose solver
holds the chosen fixed step (``Solver.step_min``) and the tolerance it was chosen for
(``Solver.tolerance_rad``); the kernels are unchanged, they still integrate at a fixed
step.  The rule is worked out once per run, in the spec layer, from the run's time
scales, so that the *global* attitude error (the largest difference, over the run and
both channels, between the kernel's attitude and the exact solution of the delayed
closed loop) stays below the tolerance.

The rule
--------
The step is the largest ``h = record_every / 2**k`` (k = 0, 1, ...; so ``record_every``
stays a whole multiple of the step and runs with similar time scales share a step, which
is what lets a study batch them) with ``h <= duration``, ``h <= tau_min`` when there is a
delay (the kernel's fourth-order constant-delay mode needs a delay of at least one step)
and an error estimate ``E(h) = E_rk4 + E_kink + E_break <= tolerance``:

* **RK4 truncation.**  Each attitude loop, delay left out, is the PI/QBPI loop on an
  integrator, ``s^2 + K k_p s + K k_i`` (eqs 63-71): ``K = g V K_dls`` for the inclination
  and ``K = g V K_dls c(inc)`` for the azimuth, ``g`` the gain scale (1, or ``1/a_ref`` for
  ``gain_basis = "per-a"``), ``c = 1/sin(inc)`` without compensator, ``1/(x3 sin inc)`` for
  the quasi-bilinear one (eq 60-61, ~1 near the operating point) and 1 for the exact one,
  taken at its largest over the inclinations the run moves between and the ROP at its
  largest over the schedule.  The loop's bandwidth is ``w = max |lambda|`` over its two
  closed-loop poles.  RK4 applied to a mode ``exp(lambda t)`` makes the relative error
  ``(h lambda)^5 / 120`` per step, so after ``t / h`` steps the relative error is
  ``w t (h w)^4 / 120``: the global error of a channel is ``C A w T (h w)^4`` with ``T``
  the duration (not the loop's decay time: a delay lowers the damping of the dominant
  poles, so ``T`` keeps the estimate an upper bound without a delay-margin computation),
  ``A`` the amplitude the loop is moved by (``|r - x0|`` plus the disturbance rate over the
  bandwidth, ``d / w``) and ``C`` the calibrated constant :data:`C_RK4`.
* **The delay's kink.**  The measurement ``x(t - tau)`` leaves the constant history at
  ``t = tau`` with the slope ``f(0)`` the attitude had at t = 0, so the right-hand side has a
  kink there of size ``J = K k_p |f(0)|``.  Unless ``tau`` is a whole multiple of ``h`` the
  step across it commits Simpson's error of a kink, at most ``J h^2 / 24`` (kink in mid
  step).  Later kinks (at 2 tau, 3 tau, ...) are in higher derivatives and smaller.
* **Schedule breakpoints.**  A ROP or formation change makes the right-hand side jump by
  ``Delta f``.  RK4 weighs its stages 1/6, 4/6, 1/6 across a step (Simpson), and the
  kernel reads the schedules right-continuously at every stage time: a change inside a
  step costs at most ``h |Delta f| / 3``, and a change on a step end is seen by the last
  stage of the step before it, ``h |Delta f| / 6`` (measured: 9.4e-5 rad for
  ``h |Delta f| / 6`` = 9.2e-5 rad), so no step grid avoids it.  The delayed loop's
  response to that error overshoots it (measured: 1.9 times), so the rule charges
  ``C_BREAK h (max |Delta f| + sqrt(sum Delta f^2))`` (:data:`C_BREAK` = 1, three times
  Simpson's bound) over the run's changes: one change counts twice its jump, a few of
  the same sign about their sum, the many draws of a random formation (every
  ``interval`` of depth, independent: their errors have random signs and offsets and add
  like a random walk) about their root-sum-square.  ``Delta f`` for a formation change is
  ``V |Delta alpha| sin(inc)`` and ``V |Delta V_tr| / sin(inc)`` (eqs 2-3); for a ROP change
  ``|Delta V|`` times the attitude rate per foot, bounded by its value at t = 0 plus the
  disturbance's.

* **Saturation.**  When the duty can reach 1 (its value at t = 0 plus the duty that
  cancels the disturbances, doubled for overshoot), the clip and the conditional
  anti-windup switch at times nobody knows in advance: the duty's kink and an integrator
  freezing make errors of first order in ``h``, bounded by a share of ``h`` times the
  largest attitude rate the tool can make, ``V K_dls / sin(inc)`` (the azimuth's, eq 3):
  ``E_sat = C_SAT h V K_dls / sin(inc)``
  (:data:`C_SAT_AW` with conditional anti-windup, :data:`C_SAT` without; calibrated: the
  kernel's own convergence measured 0.07 and 0.002 of ``h V K_dls``).  So a run that
  really saturates needs small steps for a tight tolerance (1e-6 rad: ~1e-3 min).

Only the LFM's RK4 step is chosen.  The HFM integrates its attitude with the toolface
servo at ``solver.servo_step`` (its drilling cycle, not an accuracy, sets that step) and
the open-loop model uses scipy's adaptive integrator: both refuse ``"auto"``
(:mod:`drillctl.spec`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .kernels import layout as L
from .scenario import Scenario

#: Smallest and largest tolerance accepted [rad].  Below 1e-10 rad the rounding error of
#: 10^5-10^7 RK4 steps and the reference solver's own accuracy (2e-10 rad) make the
#: promise unverifiable; above 0.1 rad the "error" is as large as the attitude changes
#: the controller is asked to make.
TOL_MIN_RAD = 1e-10
TOL_MAX_RAD = 0.1
#: Calibrated constant of the RK4 truncation estimate (1/120 from the local error of a
#: mode, times a safety factor; see the module docstring and docs/solver.md).
C_RK4 = 1.0 / 120.0
#: Calibrated constant of the delay-kink estimate ``C_KINK J h^2``: Simpson's error of a
#: kink in mid step is 1/24, which the per-a loops measure; the lightly damped loops of the
#: physical gains carry it further (measured up to 11 times 1/24), hence 1/2.
C_KINK = 0.5
#: Calibrated constant of a breakpoint's estimate ``C_BREAK h |Delta f|``: Simpson's bound
#: is 1/3; the delayed loop's response to that error overshoots it (measured 1.9 times
#: the bound on a formation step off the grid), hence 1.
C_BREAK = 1.0
#: Share of ``h V K_dls`` a saturating run's error is estimated at, with conditional
#: anti-windup (measured up to 0.07) and without (measured up to 0.002).
C_SAT_AW = 0.25
C_SAT = 0.01
#: Most halvings of ``record_every`` tried before giving up (2**-40 of it: far below any
#: step a tolerance in range needs).
MAX_HALVINGS = 40


@dataclass(frozen=True)
class TimeScales:
    """What the rule reads of a run (internal units: min, rad, ft).

    Attributes
    ----------
    bandwidth_per_min : tuple of float
        ``w`` of the inclination and azimuth loops [1/min].
    amplitude_rad : tuple of float
        ``A`` of the two loops [rad].
    kink_rad_per_min2 : tuple of float
        Jump ``J`` of the slope of the right-hand side at t = tau [rad/min^2].
    delay_min : float
        Smallest delay over the run [min] (0: none).
    delay_fixed : bool
        The delay is the same at every step (then it can fall on the step grid).
    breaks : tuple of (float, float)
        Schedule changes ``(t_min, |Delta f| [rad/min])`` (a random formation's draws
        included).
    duration_min : float
    saturation_rate_rad_per_min : float
        ``C_SAT V K_dls`` of a run whose duty can reach 1 [rad/min] (0: it cannot).
    """

    bandwidth_per_min: tuple[float, float]
    amplitude_rad: tuple[float, float]
    kink_rad_per_min2: tuple[float, float]
    delay_min: float
    delay_fixed: bool
    breaks: tuple[tuple[float, float], ...]
    duration_min: float
    saturation_rate_rad_per_min: float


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
        from .packing import pack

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
    from .gains import gain_scale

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
    v0, vmax = rops[0], max(rops)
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
    saturate = p[L.SAT] > 0.5
    sat_rate = 0.0
    if saturate and 2.0 * (duty + (a_max + v_max) / kd) >= 1.0:
        sat_rate = (C_SAT_AW if p[L.AW] > 0.5 else C_SAT) * (
            vmax * kd / sin_lo)  # the azimuth's rate is V K_dls / sin(inc)
    if saturate and duty > 1.0:
        u_inc, u_azi = u_inc / duty, u_azi / duty
    rate_per_ft = (abs(kd * u_inc) + abs(alphas[0]) * math.sin(inc0),
                   (abs(kd * u_azi) + abs(vtrs[0])) / math.sin(inc0))
    f0 = tuple(v0 * r for r in rate_per_ft)
    kink = (k_inc * kpi * f0[0], k_azi * kpa * f0[1])

    if math.isfinite(p[L.DELAY]):
        tau, fixed = p[L.DELAY], True
    else:
        tau, fixed = p[L.D_T] / vmax, len(rops) == 1

    breaks = []
    for k in range(1, len(rops)):
        jump = abs(rops[k] - rops[k - 1]) * max(
            r + dd / vmax for r, dd in zip(rate_per_ft, d, strict=True))
        breaks.append((rop_times[k], jump))
    for k in m[1:]:
        jump = max(vmax * abs(alphas[k] - alphas[k - 1]) * sin_hi,
                   vmax * abs(vtrs[k] - vtrs[k - 1]) / sin_lo)
        breaks.append((dist_t[k], jump))
    return TimeScales(w, amp, kink, tau, fixed, tuple(breaks), duration_min, sat_rate)


def _on_grid(t_min: float, h: float) -> bool:
    """Whether a time (the delay) falls on the step grid as the kernel computes it."""
    i = round(t_min / h)
    return i * h >= t_min and abs(i * h - t_min) <= 1e-9 * max(t_min, h)


def estimate_error_rad(ts: TimeScales, h: float) -> float:
    """The rule's estimate E(h) of the global attitude error at step ``h`` [rad]."""
    e_rk = max(C_RK4 * a * w * ts.duration_min * (h * w) ** 4
               for a, w in zip(ts.amplitude_rad, ts.bandwidth_per_min, strict=True))
    e_kink = 0.0
    if ts.delay_min > 0.0 and not (ts.delay_fixed and _on_grid(ts.delay_min, h)):
        e_kink = C_KINK * max(ts.kink_rad_per_min2) * h * h
    jumps = [jump for _, jump in ts.breaks]
    e_break = C_BREAK * h * (max(jumps) + math.sqrt(sum(j * j for j in jumps))) if jumps \
        else 0.0
    return e_rk + e_kink + e_break + ts.saturation_rate_rad_per_min * h


def choose_step_min(scen: Scenario, tolerance_rad: float) -> float:
    """The auto step of an LFM run [min] (see the module docstring for the rule).

    Returns
    -------
    float
        ``record_every / 2**k`` for the smallest k whose step satisfies every constraint.

    Raises
    ------
    ValueError
        If no step down to ``record_every / 2**MAX_HALVINGS`` meets the tolerance.
    """
    return _ladder(time_scales(scen), scen.solver.record_every_min, tolerance_rad)


def steps_for_rows(packed, duration_min: float, record_every_min: float,
                   tolerance_rad: float) -> np.ndarray:
    """The auto step of every run of a batch given in kernel arrays [min].

    For a campaign that packs its runs straight from design columns (no scenarios): the
    runs of one batch must share a step, so split the rows by the returned steps.

    Parameters
    ----------
    packed : drillctl.packing.Packed
        ``params``, ``rop_*``, ``dist_*`` arrays of :mod:`drillctl.kernels.layout`.
    duration_min, record_every_min, tolerance_rad : float
        The (auto) solver's settings, shared by the rows.

    Returns
    -------
    float64 [n]
        Each row's step, equal to ``choose_step_min`` of the scenario it was packed from.
    """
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


def resolve(scen: Scenario) -> Scenario:
    """The scenario with its auto step chosen; unchanged if its step is fixed.

    A solver asks for the auto step when ``tolerance_rad`` is set (the spec loader allows
    a tolerance only with ``step = "auto"``).
    """
    tol = scen.solver.tolerance_rad
    if tol is None:
        return scen
    h = choose_step_min(scen, tol)
    if h == scen.solver.step_min:
        return scen
    return dataclasses.replace(scen, solver=dataclasses.replace(scen.solver, step_min=h))
