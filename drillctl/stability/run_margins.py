"""Per-run loop margins for a study's runs table (kept light: workers import it).

Two sets of columns:

* the margins of the *continuously measured attitude loop at the initial operating point*
  (:data:`MARGIN_COLUMNS`, the analysis of the paper's loops with the exact delay margin):
  time-domain runs without predictor from the closed form below; depth-domain and
  Smith-predictor runs their own loops (:mod:`drillctl.stability.depth`).  Every run also
  stores these delay margins as lengths of hole (``*_delay_margin_ft``); its delay is the
  ``delay_min`` parameter column (as a length: ``delay_min`` times the ROP);
* the margins of the *loop as it runs* (:data:`~drillctl.stability.design_margins.
  RUN_MARGIN_COLUMNS`, ``*_run_*``): surveys sampled and held, position guidance, worst over
  the ROP segments and the inclinations along the run, with the headroom over the actual
  delay (:func:`run_margin_columns`, :mod:`drillctl.stability.design_margins`).

Every run of a sweep stores the exact delay margin, phase margin, gain margin and gain
crossover of both attitude loops at its own operating point, and the verdict with its
delay.  They are the margins :func:`drillctl.stability.attitude.attitude_margins` defines,
computed for the whole batch at once in closed form
(:func:`drillctl.stability.pi_margins.pi_loop_margins`, about a microsecond a loop):
:func:`attitude_margin_columns` takes the loop parameters as arrays (one entry per run),
:func:`margin_columns` packs them from scenarios.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..gains import gain_scales
from ..scenario import Scenario
from ..schema import MARGINS
from .pi_margins import pi_loop_margins

#: The continuous-loop margin columns of the runs table and their units
#: (:data:`drillctl.schema.MARGINS`; those of the loops as they run:
#: :data:`drillctl.schema.RUN_MARGINS`).
MARGIN_COLUMNS = {c.name: c.unit for c in MARGINS}


def attitude_margin_columns(
    *, kpi, kii_per_min, kpa, kia_per_min, per_a, azimuth_compensated, kdls_rad_per_ft,
    rop_ft_per_min, inc_rad, delay_min, drop_rate_rad_per_ft=0.0,
    include_drop_rate: bool = False,
) -> dict[str, np.ndarray]:
    """Margin columns of both attitude loops of a batch of runs, from arrays.

    The loops (:mod:`drillctl.stability.attitude`): plant gain ``a = V_rop K_dls``
    [rad/min] (eq 7), gain scale ``k = 1 / (a * 1 min)`` with ``per_a`` else 1,
    ``g = a k``; inclination loop ``g (k_pi s + k_ii) / (s (s + c))`` (eq 67) with
    ``c = V_rop alpha cos(inc0)`` if ``include_drop_rate`` else 0; azimuth loop
    ``g_azi (k_pa s + k_ia) / s^2`` with ``g_azi = g`` when compensated (eqs 60, 69) and
    ``g / sin(inc0)`` without compensator (eq 58); both with the delay ``tau``.

    Parameters
    ----------
    kpi, kpa : array_like [n]
        Proportional gains [-].
    kii_per_min, kia_per_min : array_like [n]
        Integral gains [1/min].
    per_a : array_like of bool [n]
        ``controller.gain_basis == "per-a"``.
    azimuth_compensated : array_like of bool [n]
        ``controller.compensator != "none"``.
    kdls_rad_per_ft : array_like [n]
        Tool build rate K_dls [rad/ft].
    rop_ft_per_min : array_like [n]
        ROP at t = 0 [ft/min].
    inc_rad : array_like [n]
        Operating (initial) inclination, 0 < inc < pi [rad].
    delay_min : array_like [n]
        Measurement delay at t = 0 [min] (eq 72).
    drop_rate_rad_per_ft : array_like [n]
        Drop rate alpha (``disturbance.drop_rate``) [rad/ft]; used with
        ``include_drop_rate``.
    include_drop_rate : bool
        Put the linearised drop-rate pole into the inclination loop.

    Returns
    -------
    dict of str to ndarray [n]
        The columns of :data:`MARGIN_COLUMNS` (units there): ``inf`` delay and phase
        margins without gain crossover (delay margin 0 for a loop unstable without delay),
        ``nan`` crossover without one, ``inf`` gain margin without phase crossover.

    Raises
    ------
    ValueError
        An inclination outside (0, pi) (the azimuth loop is singular at inc = 0).
    """
    kpi, kii, kpa, kia, per_a, comp, kdls, rop, inc, tau, alpha = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v)) for v in (
            kpi, kii_per_min, kpa, kia_per_min, per_a, azimuth_compensated, kdls_rad_per_ft,
            rop_ft_per_min, inc_rad, delay_min, drop_rate_rad_per_ft)))
    inc = inc.astype(float)
    if not np.all((inc > 0.0) & (inc < math.pi)):
        raise ValueError("operating inclination outside (0, pi) rad: the azimuth loop "
                         "(eqs 3, 58) is singular at inc = 0")
    a = rop * kdls
    g = a * gain_scales(per_a.astype(bool), False, rop, kdls)  # time-domain loops
    g_azi = np.where(comp.astype(bool), g, g / np.sin(inc))
    c = rop * alpha * np.cos(inc) if include_drop_rate else np.zeros_like(g)
    two = pi_loop_margins(np.concatenate([g, g_azi]), np.concatenate([kpi, kpa]),
                          np.concatenate([kii, kia]), np.concatenate([c, np.zeros_like(c)]),
                          np.concatenate([tau, tau]))
    n = g.size
    inc_m = {k: v[:n] for k, v in two.items()}
    azi_m = {k: v[n:] for k, v in two.items()}
    return {
        "inc_delay_margin_min": inc_m["delay_margin_min"],
        "azi_delay_margin_min": azi_m["delay_margin_min"],
        "inc_phase_margin_deg": np.degrees(inc_m["phase_margin_rad"]),
        "azi_phase_margin_deg": np.degrees(azi_m["phase_margin_rad"]),
        "inc_gain_margin": inc_m["gain_margin"],
        "azi_gain_margin": azi_m["gain_margin"],
        "inc_crossover_rad_per_min": inc_m["crossover_rad_per_min"],
        "azi_crossover_rad_per_min": azi_m["crossover_rad_per_min"],
        "loops_stable": inc_m["stable"] & azi_m["stable"],
        # the delay as a length of hole (time-domain loops: minutes times V_rop)
        "inc_delay_margin_ft": inc_m["delay_margin_min"] * rop,
        "azi_delay_margin_ft": azi_m["delay_margin_min"] * rop,
    }


def run_margin_columns(pk, *, duration_min, survey_interval_ft, drop_rate_rad_per_ft,
                       convergence_length_ft=None) -> dict[str, np.ndarray]:
    """The ``*_run_*`` columns of a batch from its kernel arrays
    (:func:`drillctl.stability.operating.points_from_packed` for the arguments)."""
    from .design_margins import design_margins
    from .operating import points_from_packed

    return design_margins(points_from_packed(
        pk, duration_min=duration_min, survey_interval_ft=survey_interval_ft,
        drop_rate_rad_per_ft=drop_rate_rad_per_ft,
        convergence_length_ft=convergence_length_ft)).columns()


def batch_points(pk, group_scenarios: Sequence[Scenario], group_of: np.ndarray,
                 drop_rad_per_ft: np.ndarray, include_drop_rate: bool):
    """The design points of a sweep's batch: its kernel arrays, each run's group scenario
    (survey interval and duration are group settings) and base drop rate."""
    from .operating import points_from_packed

    survey = np.array([np.nan if s.survey is None else s.survey.interval_ft
                       for s in group_scenarios])[group_of]
    duration = np.array([s.solver.duration_min for s in group_scenarios])[group_of]
    drop = np.asarray(drop_rad_per_ft, dtype=float)
    return points_from_packed(pk, duration_min=duration, survey_interval_ft=survey,
                              drop_rate_rad_per_ft=drop if include_drop_rate
                              else np.zeros_like(drop))


def attitude_margin_columns_of(
    scenarios: Sequence[Scenario], include_drop_rate: bool = False
) -> dict[str, np.ndarray]:
    """:func:`attitude_margin_columns` of scenarios (:data:`MARGIN_COLUMNS`): each run's
    controller, K_dls, ROP and delay at t = 0, initial inclination and (with
    ``include_drop_rate``) drop rate; depth-domain and Smith-predictor runs their own loops."""
    from .depth import scenario_margin_columns

    n = len(scenarios)

    def col(get, dtype=float):
        return np.fromiter((get(s) for s in scenarios), dtype=dtype, count=n)

    cols = attitude_margin_columns(
        kpi=col(lambda s: s.controller.kpi),
        kii_per_min=col(lambda s: s.controller.kii_per_min),
        kpa=col(lambda s: s.controller.kpa),
        kia_per_min=col(lambda s: s.controller.kia_per_min),
        per_a=col(lambda s: s.controller.gain_basis == "per-a", bool),
        azimuth_compensated=col(lambda s: s.controller.compensator != "none", bool),
        kdls_rad_per_ft=col(lambda s: s.tool.kdls_rad_per_ft),
        rop_ft_per_min=col(lambda s: s.tool.rop_ft_per_min),
        inc_rad=col(lambda s: s.initial.inc_rad),
        delay_min=col(lambda s: s.tool.delay0_min),
        drop_rate_rad_per_ft=col(lambda s: s.disturbance.drop_rate_rad_per_ft),
        include_drop_rate=include_drop_rate,
    )
    return scenario_margin_columns(scenarios, cols, include_drop_rate)


def margin_columns(
    scenarios: Sequence[Scenario], include_drop_rate: bool = False
) -> dict[str, np.ndarray]:
    """Every margin column of scenarios: :func:`attitude_margin_columns_of` and the
    ``*_run_*`` columns of the loops as they run (:func:`run_margin_columns`)."""
    from ..packing import pack
    from .operating import scenario_extras

    cols = attitude_margin_columns_of(scenarios, include_drop_rate)
    return cols | run_margin_columns(pack(list(scenarios)),
                                     **scenario_extras(scenarios, include_drop_rate))
