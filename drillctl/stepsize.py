"""The automatic RK4 step of the LFM: ``solver.step = "auto"`` with ``solver.tolerance``.

:func:`resolve` turns a scenario whose solver asks for ``"auto"`` into one whose solver
holds the chosen fixed step (``Solver.step_min``) and the tolerance it was chosen for
(``Solver.tolerance_rad``); the kernel integrates at that step and makes the run's events
exact (below).  The rule is worked out for every run from the run's time scales, so that the
*global* attitude error (the largest difference, over the run and both channels, between
the kernel's attitude and the exact solution of the delayed closed loop) stays below the
tolerance: in the spec layer for one scenario (:func:`resolve`), and by a study's workers
for a whole batch at once, from its kernel arrays (:func:`steps_for_rows`, numpy over the
runs: the same steps as run by run).

The rule
--------
The step is the largest ``h = record_every / 2**k`` (k = 0, 1, ...; so ``record_every``
stays a whole multiple of the step and runs with similar time scales share a step, which
is what lets a study batch them) with ``h <= duration``, ``h <= tau_min`` when there is a
delay (the kernel's fourth-order constant-delay mode needs a delay of at least one step)
and an error estimate ``E(h) = E_rk4 + E_image <= tolerance``.

The kernel makes the run's events exact (``layout.EVENTS``, :mod:`drillctl.kernels.
lfm_events`): it steps onto the known ones (survey station take times, ROP and formation
changes, the plan stations, the delay's first kink at t = tau, the end depth) and locates
the switches of saturation and of the conditional anti-windup, so that no RK4 step
straddles a jump or a kink of the right-hand side.  The step is then chosen by the
smoothness between events:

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
* **A jump's image in the delayed measurement.**  A ROP or formation change makes the
  attitude's rate jump by ``Delta f``; the step ends on it, but the stored history keeps
  only the step grid, and the cubic Hermite read of the interval that holds the change
  misses the kink by up to about ``Delta f h / 8`` for one step, ``tau`` later.  Through
  the proportional path ``G = K k_p`` (the larger of the two loops) that is an attitude
  error of second order, ``C_IMAGE G h^2 (max |Delta f| + sqrt(sum Delta f^2))``
  (:data:`C_IMAGE`; one change counts twice its jump, a few of the same sign about their
  sum, the many independent draws of a random formation about their root-sum-square),
  with a continuous delayed measurement only (without a delay nothing is read from the
  history).  ``Delta f`` for a formation change is ``V |Delta alpha| sin(inc)`` and
  ``V |Delta V_tr| / sin(inc)`` (eqs 2-3); for a ROP change ``|Delta V|`` times the attitude
  rate per foot, bounded by its value at t = 0 plus the disturbance's.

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

#: Calibrated constant of the RK4 truncation estimate (1/120 from the local error of a
#: mode, times a safety factor; see the module docstring and docs/solver.md).
C_RK4 = 1.0 / 120.0
#: Calibrated constant of a jump's image ``C_IMAGE G h^2 |Delta f|``: the Hermite read's
#: miss (about 1/8) times an overshoot of the delayed loop (about 2) is 1/4 (measured 0.03
#: to 0.05 on formation steps and a random formation; docs/solver.md).
C_IMAGE = 0.25
#: Most halvings of ``record_every`` tried before giving up (2**-40 of it: far below any
#: step a tolerance in range needs).
MAX_HALVINGS = 40


@dataclass(frozen=True)
class TimeScales:
    """What the rule reads of a batch of runs (internal units: min, rad, ft), one entry per run.

    Attributes
    ----------
    bandwidth_per_min : float64 [n, 2]
        ``w`` of the inclination and azimuth loops [1/min].
    amplitude_rad : float64 [n, 2]
        ``A`` of the two loops [rad].
    gain_per_min : float64 [n]
        ``G = K k_p``, the larger of the two loops' proportional gains [1/min].
    delay_min : float64 [n]
        Smallest delay over the run [min] (0: none).
    break_max_rad_per_min : float64 [n]
        Largest jump ``|Delta f|`` of the right-hand side at a schedule change [rad/min]
        (0: no change; a random formation's draws included).
    break_sumsq : float64 [n]
        Sum of the squared jumps, summed in schedule order (ROP changes, then formation
        changes) [rad^2/min^2].
    duration_min : float
    """

    bandwidth_per_min: np.ndarray
    amplitude_rad: np.ndarray
    gain_per_min: np.ndarray
    delay_min: np.ndarray
    break_max_rad_per_min: np.ndarray
    break_sumsq: np.ndarray
    duration_min: float

    def __len__(self) -> int:
        return self.delay_min.shape[0]


def _bandwidth(gain_per_min, kp, ki_per_min):
    """Largest |pole| of s^2 + K k_p s + K k_i [1/min] (eqs 63-71, delay left out)."""
    b, c = gain_per_min * kp, gain_per_min * ki_per_min
    disc = b * b - 4.0 * c
    real = 0.5 * (b + np.sqrt(np.maximum(disc, 0.0)))
    return np.where(disc >= 0.0, real, np.sqrt(c))  # complex pair: |lambda|^2 = c


def _comp_factor(comp, inc, inc0):
    """Azimuth loop-gain factor c(inc) of the compensator code ``comp`` (eq 3 with eq 60)."""
    s, s0 = np.sin(inc), np.sin(inc0)
    x3 = 1.0 / s0 - 0.5 * math.pi * (s - s0)
    return np.where(comp == L.COMP_NONE, 1.0 / s,
                    np.where(comp == L.COMP_EXACT, 1.0, 1.0 / np.abs(x3 * s)))


def time_scales(scen: Scenario) -> TimeScales:
    """The time scales of one LFM run (a batch of one) that :func:`estimate_error_rad`
    reads: the scenario as the kernel gets it (:func:`drillctl.packing.pack`)."""
    from .packing import pack

    return time_scales_rows(pack([scen]), scen.solver.duration_min)


def time_scales_rows(packed, duration_min: float) -> TimeScales:
    """The time scales of every run of a batch given in kernel arrays.

    Parameters
    ----------
    packed : drillctl.packing.Packed
        ``params``, ``rop_*``, ``dist_*`` arrays of :mod:`drillctl.kernels.layout` (a random
        formation's draws are in the formation schedule; schedules ascending in time).
    duration_min : float
        Simulated time, shared by the runs [min].
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # in the branches np.where drops
        return _scales_rows(packed, duration_min)


def _scales_rows(packed, duration_min: float) -> TimeScales:
    p = packed.params
    rops, rop_n = packed.rop_ft_per_min, packed.rop_n
    used = np.arange(rops.shape[1]) < rop_n[:, None]
    vmax = np.where(used, rops, -np.inf).max(axis=1)
    kd, g = p[:, L.KDLS], p[:, L.GAIN_SCALE]
    kpi, kii, kpa, kia = p[:, L.KPI], p[:, L.KII], p[:, L.KPA], p[:, L.KIA]
    depth = p[:, L.DEPTH_DOMAIN] == 1.0  # integral gains per ft: over time they act as k_i V
    kii, kia = np.where(depth, kii * vmax, kii), np.where(depth, kia * vmax, kia)
    comp = p[:, L.COMP]
    inc0, r_inc = p[:, L.INC0], p[:, L.R_INC]
    s0 = np.sin(inc0)
    sin_lo, sin_hi = np.minimum(s0, np.sin(r_inc)), np.maximum(s0, np.sin(r_inc))
    k_inc = g * vmax * kd
    k_azi = k_inc * np.maximum(_comp_factor(comp, inc0, inc0), _comp_factor(comp, r_inc, inc0))
    w = (_bandwidth(k_inc, kpi, kii), _bandwidth(k_azi, kpa, kia))

    # the formation over the run (a random formation's draws included): the entries from
    # t = 0 up to the end of the run
    dist_t, dist_a, dist_v = (packed.dist_t_min, packed.dist_alpha_rad_per_ft,
                              packed.dist_vtr_rad_per_ft)
    k = np.arange(dist_t.shape[1])
    form = (k < packed.dist_n[:, None]) & ((k == 0) | (dist_t < duration_min))
    a_max = np.where(form, np.abs(dist_a), 0.0).max(axis=1)
    v_max = np.where(form, np.abs(dist_v), 0.0).max(axis=1)
    d = (vmax * a_max * sin_hi, vmax * v_max / sin_lo)  # disturbance rates [rad/min]
    e0 = (np.abs(r_inc - inc0), np.abs(p[:, L.R_AZI] - p[:, L.AZI0]))
    amp = tuple(e + np.where(ww > 0.0, dd / ww, dd * duration_min)
                for e, dd, ww in zip(e0, d, w, strict=True))

    # the right-hand side at t = 0 (measurement = initial attitude, integrals 0)
    u_inc = g * kpi * e0[0]
    u_azi = g * kpa * e0[1] * _comp_factor(comp, inc0, inc0) * s0
    duty = np.hypot(u_inc, u_azi)
    clip = (p[:, L.SAT] > 0.5) & (duty > 1.0)
    u_inc, u_azi = np.where(clip, u_inc / duty, u_inc), np.where(clip, u_azi / duty, u_azi)
    rate_per_ft = (np.abs(kd * u_inc) + np.abs(dist_a[:, 0]) * s0,
                   (np.abs(kd * u_azi) + np.abs(dist_v[:, 0])) / s0)
    gain = np.maximum(k_inc * kpi, k_azi * kpa)

    fixed = np.isfinite(p[:, L.DELAY])
    tau = np.where(fixed, p[:, L.DELAY], p[:, L.D_T] / vmax)

    # schedule changes, in order (ROP changes, then formation changes)
    jump_max, sumsq = np.zeros(len(p)), np.zeros(len(p))
    rate_rop = np.maximum(rate_per_ft[0] + d[0] / vmax, rate_per_ft[1] + d[1] / vmax)
    jumps = [np.where(used[:, j], np.abs(rops[:, j] - rops[:, j - 1]) * rate_rop, 0.0)
             for j in range(1, rops.shape[1])]
    jumps += [np.where(form[:, j], np.maximum(
        vmax * np.abs(dist_a[:, j] - dist_a[:, j - 1]) * sin_hi,
        vmax * np.abs(dist_v[:, j] - dist_v[:, j - 1]) / sin_lo), 0.0)
        for j in range(1, dist_t.shape[1])]
    for jump in jumps:
        jump_max = np.maximum(jump_max, jump)
        sumsq = sumsq + jump * jump
    return TimeScales(np.stack(w, axis=1), np.stack(amp, axis=1), gain, tau, jump_max, sumsq,
                      float(duration_min))


def estimate_error_rad(ts: TimeScales, h: float) -> np.ndarray:
    """The rule's estimate E(h) of the global attitude error of each run at step ``h`` [rad].

    ``(h w)^4`` is squared twice (no ``pow``: its SIMD versions round differently from one
    machine to another), so the estimate agrees with the same rule in plain floats to a
    few units in the last place.
    """
    w, a = ts.bandwidth_per_min, ts.amplitude_rad
    hw2 = np.square(h * w)
    e_rk = (C_RK4 * a * w * ts.duration_min * np.square(hw2)).max(axis=1)
    e_image = np.where(ts.delay_min > 0.0, C_IMAGE * ts.gain_per_min * (h * h) * (
        ts.break_max_rad_per_min + np.sqrt(ts.break_sumsq)), 0.0)
    return e_rk + e_image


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
    sv = scen.solver
    return float(_ladder(time_scales(scen), sv.record_every_min, tolerance_rad)[0])


def steps_for_rows(packed, duration_min: float, record_every_min: float,
                   tolerance_rad: float) -> np.ndarray:
    """The auto step of every run of a batch given in kernel arrays [min], vectorised over
    the batch.

    For a campaign that packs its runs straight from design columns (no scenarios): the
    runs of one kernel call must share a step, so split the rows by the returned steps.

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

    Raises
    ------
    ValueError
        If no step down to ``record_every / 2**MAX_HALVINGS`` meets the tolerance for a row.
    """
    return _ladder(time_scales_rows(packed, duration_min), record_every_min, tolerance_rad)


def _ladder(ts: TimeScales, record_every_min: float, tolerance_rad: float) -> np.ndarray:
    """Each run's largest ``record_every / 2**k`` that meets the constraints and the
    tolerance (k = 0, 1, ... tried in turn over the runs still without a step)."""
    out = np.full(len(ts), np.nan)
    todo = np.ones(len(ts), dtype=bool)
    for k in range(MAX_HALVINGS + 1):
        h = record_every_min / 2.0**k
        if h > ts.duration_min:
            continue
        ok = todo & ~((ts.delay_min > 0.0) & (h > ts.delay_min * (1.0 + 1e-12)))
        ok &= estimate_error_rad(ts, h) <= tolerance_rad
        out[ok] = h
        todo &= ~ok
        if not todo.any():
            return out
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
