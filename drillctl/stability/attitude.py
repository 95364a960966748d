"""Margins of the attitude loops of a scenario (beyond the paper).

Each attitude loop of eqs (66)-(69), with the measurement delayed by ``tau`` (eq 72), is a
PI loop ``L(s) e^{-s tau}`` on an integrating plant of effective gain ``g``
[rad/min per unit control]

    L(s) = g (k_p s + k_i) / s^2,

or, with the linearised drop-rate term of eq (2) (``V_dr = alpha sin(inc)``), on the plant
``g / (s + c)`` with ``c = V_rop alpha cos(inc0)`` [1/min]:
``L(s) = g (k_p s + k_i) / (s (s + c))`` (:func:`pi_loop`).  Its margins come from the
generic delayed-loop analysis of :mod:`drillctl.stability.margins`.

Effective gains from a :class:`drillctl.scenario.Scenario` (:func:`loop_gains_per_min`):
``a = tool.plant_gain_per_min``; gain basis ``physical`` uses the gains as written, ``per-a``
multiplies the controller output by ``1 / (a * 1 min)``.  Inclination loop ``g = a`` (both
controllers, eq 67); azimuth loop without compensator (Panchal's PI, eq 58)
``g = a / sin(inc0)``; with the quasi-bilinear (eq 60) or the exact compensator
``g = a`` (x3 = 1/sin(inc0) at the operating point, eq 69).  The per-run columns of a
study use the closed form of :mod:`drillctl.stability.pi_margins` instead
(:mod:`drillctl.stability.run_margins`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..gains import gain_scale
from ..plain import PlainData
from ..scenario import DEFAULT_COMPENSATOR, Scenario
from .margins import LoopMargins, loop_margins, loop_margins_many


def pi_loop(
    g_per_min: float, kp: float, ki_per_min: float, c_per_min: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``L(s) = g (k_p s + k_i) / (s (s + c))``: PI on the plant ``g / (s + c)``.

    Parameters
    ----------
    g_per_min : float
        Effective plant gain g [rad/min per unit control].
    kp : float
        Proportional gain [-].
    ki_per_min : float
        Integral gain [1/min].
    c_per_min : float
        Drop-rate pole ``V_rop alpha cos(inc0)`` [1/min]; 0 for the integrating plant.

    Returns
    -------
    num, den : ndarray
        Highest power first, s in 1/min.
    """
    num = np.array([g_per_min * kp, g_per_min * ki_per_min])
    den = np.array([1.0, c_per_min, 0.0])
    return num, den


@dataclass(frozen=True)
class LoopGains(PlainData):
    """Effective loop gains of one controller setting at one operating point.

    Attributes
    ----------
    a_per_min : float
        Physical plant gain a = V_rop K_dls [rad/min] (eq 7).
    gain_scale_per_unit : float
        Controller output multiplier: 1 (physical) or 1/(a * 1 min) (per-a).
    g_inc_per_min, g_azi_per_min : float
        Effective gains of the inclination and azimuth loops [rad/min per unit control].
    drop_pole_per_min : float
        ``V_rop alpha cos(inc0)`` [1/min].
    """

    a_per_min: float
    gain_scale_per_unit: float
    g_inc_per_min: float
    g_azi_per_min: float
    drop_pole_per_min: float


def loop_gains_per_min(
    scenario: Scenario, compensator: str | None = None, inc_rad: float | None = None
) -> LoopGains:
    """Effective gains of both loops (see module docstring).

    Parameters
    ----------
    scenario : Scenario
    compensator : {"none", "quasi-bilinear", "exact"}, optional
        Defaults to the scenario's.
    inc_rad : float, optional
        Operating inclination [rad]; defaults to the initial one.
    """
    comp = scenario.controller.compensator if compensator is None else compensator
    inc0 = scenario.initial.inc_rad if inc_rad is None else inc_rad
    if not 0.0 < inc0 < math.pi:
        raise ValueError(
            f"operating inclination {inc0!r} rad: the azimuth loop (eqs 3, 58) needs "
            "0 < inc < pi (singular at inc = 0)"
        )
    a = scenario.tool.plant_gain_per_min
    k = gain_scale(scenario, domain="time")  # the loops here are in time (gains per min)
    g = a * k
    g_azi = g / math.sin(inc0) if comp == "none" else g
    c = scenario.tool.rop_ft_per_min * scenario.disturbance.drop_rate_rad_per_ft * math.cos(inc0)
    return LoopGains(a, k, g, g_azi, c)


@dataclass(frozen=True)
class AttitudeMargins(PlainData):
    """Margins of both attitude loops of one controller at the scenario's operating point.

    Attributes
    ----------
    kind : {"pi", "qbpi"}
    compensator : str
    gain_basis : str
    inc_rad : float
        Operating inclination [rad].
    gains : LoopGains
    inclination, azimuth : LoopMargins
    rop_ft_per_min : float
    critical_sensor_offset_ft : dict of str to float
        ``tau* V_rop`` per loop (:func:`critical_sensor_offset_ft`).
    stable : bool
        Both loops stable with the scenario's delay.
    """

    kind: str
    compensator: str
    gain_basis: str
    inc_rad: float
    gains: LoopGains
    inclination: LoopMargins
    azimuth: LoopMargins
    rop_ft_per_min: float
    critical_sensor_offset_ft: dict[str, float]
    stable: bool


def critical_sensor_offset_ft(delay_margin_min: float, rop_ft_per_min: float) -> float:
    """Largest sensor offset behind the bit that keeps the loop stable: ``tau* V_rop`` [ft].

    From eq (72), ``tau = d_t / V_rop``.
    """
    return float(delay_margin_min * rop_ft_per_min)


def controller_variant(scenario: Scenario, kind: str) -> Scenario:
    """The scenario with its controller switched to ``kind`` and that kind's default
    compensator (PI: none; QBPI: quasi-bilinear, eq 60); gains and basis unchanged."""
    ctl = replace(scenario.controller, kind=kind, compensator=DEFAULT_COMPENSATOR[kind])
    return replace(scenario, controller=ctl)


def attitude_margins(
    scenario: Scenario, *, include_drop_rate: bool = False, delay_min: float | None = None
) -> AttitudeMargins:
    """Margins of the inclination (eq 67) and azimuth (eq 69 / eq 58) loops of a scenario.

    Parameters
    ----------
    scenario : Scenario
        Its controller (kind, compensator, gains, gain basis), tool (a, delay at t = 0)
        and initial inclination (operating point) are used.
    include_drop_rate : bool
        Put the linearised drop-rate pole ``c = V_rop alpha cos(inc0)`` into the
        inclination plant (``g / (s + c)``).
    delay_min : float, optional
        Delay for the verdict; the scenario's ``tool.delay0_min`` by default.

    Returns
    -------
    AttitudeMargins
    """
    return attitude_margins_many([scenario], include_drop_rate=include_drop_rate,
                                 delay_min=delay_min)[0]


def attitude_margins_many(
    scenarios, *, include_drop_rate: bool = False, delay_min: float | None = None
) -> list[AttitudeMargins]:
    """:func:`attitude_margins` of several scenarios, the phase crossovers of all their
    loops found in one compiled call."""
    loops, parts = [], []
    for scenario in scenarios:
        ctl = scenario.controller
        gains = loop_gains_per_min(scenario)
        tau = scenario.tool.delay0_min if delay_min is None else delay_min
        c = gains.drop_pole_per_min if include_drop_rate else 0.0
        loops.append((*pi_loop(gains.g_inc_per_min, ctl.kpi, ctl.kii_per_min, c), tau))
        loops.append((*pi_loop(gains.g_azi_per_min, ctl.kpa, ctl.kia_per_min), tau))
        parts.append((scenario, gains))
    margins = loop_margins_many(loops)
    out = []
    for k, (scenario, gains) in enumerate(parts):
        ctl, rop = scenario.controller, scenario.tool.rop_ft_per_min
        inc, azi = margins[2 * k], margins[2 * k + 1]
        out.append(AttitudeMargins(
            kind=ctl.kind,
            compensator=ctl.compensator,
            gain_basis=ctl.gain_basis,
            inc_rad=scenario.initial.inc_rad,
            gains=gains,
            inclination=inc,
            azimuth=azi,
            rop_ft_per_min=rop,
            critical_sensor_offset_ft={
                "inclination": critical_sensor_offset_ft(inc.delay_margin_min, rop),
                "azimuth": critical_sensor_offset_ft(azi.delay_margin_min, rop),
            },
            stable=inc.stable and azi.stable,
        ))
    return out


@dataclass(frozen=True)
class DelayMarginCurve(PlainData):
    """Azimuth-loop delay margin over operating inclinations, PI vs QBPI.

    Attributes
    ----------
    inc_rad : tuple of float
    pi_delay_margin_min, qbpi_delay_margin_min : tuple of float
        tau* [min] without compensator (Panchal's PI) and with the scenario's QBPI
        compensator (quasi-bilinear unless the scenario says exact).
    delay_min : float
        The scenario's delay [min], for comparison.
    """

    inc_rad: tuple[float, ...]
    pi_delay_margin_min: tuple[float, ...]
    qbpi_delay_margin_min: tuple[float, ...]
    delay_min: float


def azimuth_delay_margin(scenario: Scenario, inc_rad: float, compensator: str) -> float:
    """Exact delay margin [min] of the azimuth loop at operating inclination ``inc_rad``."""
    g = loop_gains_per_min(scenario, compensator, inc_rad).g_azi_per_min
    ctl = scenario.controller
    return loop_margins(*pi_loop(g, ctl.kpa, ctl.kia_per_min)).delay_margin_min


def delay_margin_vs_inclination(scenario: Scenario, inc_rad) -> DelayMarginCurve:
    """Azimuth delay margin as a function of the operating inclination, PI vs QBPI.

    The QBPI margin does not depend on the inclination (g = a, eq 69); the PI margin
    shrinks as the inclination drops (g = a / sin(inc), eq 58).
    """
    incs = np.atleast_1d(np.asarray(inc_rad, dtype=float))
    qb = "exact" if scenario.controller.compensator == "exact" else "quasi-bilinear"
    return DelayMarginCurve(
        inc_rad=tuple(float(v) for v in incs),
        pi_delay_margin_min=tuple(azimuth_delay_margin(scenario, v, "none") for v in incs),
        qbpi_delay_margin_min=tuple(azimuth_delay_margin(scenario, v, qb) for v in incs),
        delay_min=scenario.tool.delay0_min,
    )
