"""Stability analyses gathered: eq (71) eigenvalues, servo intervals, delay margins.

* :func:`qbpi_eigenvalues` - the delay-free QBPI closed loop of eqs (66)-(71).  Claim C6
  (eigenvalues in the left half plane for all positive a and gains) holds analytically: A
  is block diagonal, each block ``[[0, -1], [k_i a, -k_p a]]`` has the characteristic
  polynomial ``s^2 + k_p a s + k_i a``, and a monic quadratic is Hurwitz iff both lower
  coefficients are positive.
* :func:`servo_interval_report` - Kharitonov on the coefficient bounds derived from servo
  parameter intervals (eqs 26-31, 44-51), the parameter box itself and the conservatism.
* :func:`analyse` - everything above plus the delay margins of both attitude loops for the
  scenario's controller and for the other controller kind, as one JSON-ready report.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..gains import gain_scale
from ..plain import PlainData
from ..scenario import CONTROLLER_KINDS, Scenario
from .attitude import AttitudeMargins, attitude_margins, controller_variant
from .kharitonov import (
    LOOPS,
    PAPER_PARAMETER_INTERVALS,
    PAPER_PRINTED_BOUNDS,
    KharitonovResult,
    kharitonov,
)
from .servo_box import BoxCheck, Conservatism, largest_stable_scaling, parameter_box_check


# --------------------------------------------------------------------------------------
# Eq (71)
# --------------------------------------------------------------------------------------
def qbpi_system_matrix(
    kpi: float, kii_per_min: float, kpa: float, kia_per_min: float, a_per_min: float
) -> np.ndarray:
    """System matrix A of the delay-free QBPI loop, eq (71) [1/min].

    State ``x = [e_ai, theta_inc, e_aa, theta_azi]`` (eqs 66-69).
    """
    return np.array(
        [
            [0.0, -1.0, 0.0, 0.0],
            [kii_per_min * a_per_min, -kpi * a_per_min, 0.0, 0.0],
            [0.0, 0.0, 0.0, -1.0],
            [0.0, 0.0, kia_per_min * a_per_min, -kpa * a_per_min],
        ]
    )


def qbpi_eigenvalues(
    kpi: float, kii_per_min: float, kpa: float, kia_per_min: float, a_per_min: float
) -> np.ndarray:
    """Eigenvalues of eq (71) [1/min], shape (4,), sorted by real part."""
    ev = np.linalg.eigvals(qbpi_system_matrix(kpi, kii_per_min, kpa, kia_per_min, a_per_min))
    return ev[np.argsort(ev.real)]


@dataclass(frozen=True)
class EigenReport(PlainData):
    """Eigenvalues of eq (71) at the scenario's effective loop gain.

    Attributes
    ----------
    a_per_min : float
        The loop gain used as ``a`` in eq (71): the plant gain times the gain-basis
        multiplier (1/min under ``per-a``).
    eigenvalues_re, eigenvalues_im : tuple of float
        [1/min].
    max_real_part_per_min : float
    exponentially_stable : bool
    """

    a_per_min: float
    eigenvalues_re: tuple[float, ...]
    eigenvalues_im: tuple[float, ...]
    max_real_part_per_min: float
    exponentially_stable: bool


def eigen_report(scenario: Scenario) -> EigenReport:
    """Eq (71) for the scenario's gains at ``a`` times its gain-basis multiplier."""
    ctl = scenario.controller
    a = scenario.tool.plant_gain_per_min * gain_scale(scenario, domain="time")
    ev = qbpi_eigenvalues(ctl.kpi, ctl.kii_per_min, ctl.kpa, ctl.kia_per_min, a)
    mx = float(ev.real.max())
    return EigenReport(
        a_per_min=float(a),
        eigenvalues_re=tuple(float(v) for v in ev.real),
        eigenvalues_im=tuple(float(v) for v in ev.imag),
        max_real_part_per_min=mx,
        exponentially_stable=mx < 0.0,
    )


# --------------------------------------------------------------------------------------
# Servo intervals (Section 4)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ServoLoopReport(PlainData):
    """One servo loop over parameter intervals.

    Attributes
    ----------
    loop : {"velocity", "position"}
    kharitonov : KharitonovResult
        On the bounds derived from the intervals (eqs 26-31 or 44-51).
    box : BoxCheck
        The parameter box itself.
    conservatism : Conservatism or None
    kharitonov_printed : KharitonovResult or None
        On the bounds the paper prints (only when the intervals are the paper's).
    """

    loop: str
    kharitonov: KharitonovResult
    box: BoxCheck
    conservatism: Conservatism | None
    kharitonov_printed: KharitonovResult | None


@dataclass(frozen=True)
class ServoIntervalReport(PlainData):
    """Both servo loops over parameter intervals.

    Attributes
    ----------
    intervals : dict of str to (float, float)
        ``ta_s`` [s], ``kp_per_s`` [1/s], ``kvp`` [-], ``kvi_per_s`` [1/s].
    velocity, position : ServoLoopReport
    """

    PLAIN_PROPERTIES = ("robustly_stable",)

    intervals: dict[str, tuple[float, float]]
    velocity: ServoLoopReport
    position: ServoLoopReport

    @property
    def robustly_stable(self) -> bool:
        """Both parameter boxes stable (sampled check), whatever Kharitonov says."""
        return self.velocity.box.stable and self.position.box.stable


def _is_paper_box(intervals: Mapping[str, tuple[float, float]]) -> bool:
    return all(
        k in intervals and tuple(map(float, intervals[k])) == v
        for k, v in PAPER_PARAMETER_INTERVALS.items()
    )


def servo_interval_report(
    intervals: Mapping[str, tuple[float, float]],
    *,
    conservatism: bool = True,
    n_interior: int = 4096,
    edge_samples: int = 16,
    seed: int = 0,
) -> ServoIntervalReport:
    """Robust stability of the toolface servo loops over parameter intervals (Section 4).

    Parameters
    ----------
    intervals : mapping
        ``{"ta_s": (lo, hi), "kp_per_s": (lo, hi), "kvp": (lo, hi), "kvi_per_s": (lo, hi)}``,
        all positive (eqs 25, 43); seconds as in the paper.
    conservatism : bool
        Also find the largest box scaling accepted by Kharitonov and by the box check.
    n_interior, edge_samples, seed
        Sampling of the parameter box (:func:`~drillctl.stability.servo_box.box_points`).

    Returns
    -------
    ServoIntervalReport
    """
    box = {k: (float(v[0]), float(v[1])) for k, v in intervals.items()}
    paper = _is_paper_box(box)
    loops = {}
    for name, (_, _, bounds_fn) in LOOPS.items():
        loops[name] = ServoLoopReport(
            loop=name,
            kharitonov=kharitonov(*bounds_fn(box)),
            box=parameter_box_check(
                name, box, edge_samples=edge_samples, n_interior=n_interior, seed=seed
            ),
            conservatism=largest_stable_scaling(name, box, seed=seed) if conservatism else None,
            kharitonov_printed=kharitonov(*PAPER_PRINTED_BOUNDS[name]) if paper else None,
        )
    return ServoIntervalReport(
        intervals=box, velocity=loops["velocity"], position=loops["position"]
    )


# --------------------------------------------------------------------------------------
# Everything for one scenario
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StabilityReport(PlainData):
    """Stability of one scenario.

    Attributes
    ----------
    scenario : str
        Scenario name.
    delay_min : float
        The scenario's measurement delay at t = 0 [min].
    eigen : EigenReport
        Eq (71), delay-free.
    margins : dict of str to AttitudeMargins
        ``"pi"`` and ``"qbpi"``: the scenario's own controller under its kind, the other
        kind with its default compensator, same gains and gain basis.
    controller_kind : str
        The scenario's own kind (key into ``margins``).
    servo : ServoIntervalReport or None
    """

    scenario: str
    delay_min: float
    eigen: EigenReport
    margins: dict[str, AttitudeMargins]
    controller_kind: str
    servo: ServoIntervalReport | None


def analyse(
    scenario: Scenario,
    servo_intervals: Mapping[str, tuple[float, float]] | None = None,
    *,
    include_drop_rate: bool = False,
) -> StabilityReport:
    """All stability analyses of a scenario.

    Parameters
    ----------
    scenario : Scenario
    servo_intervals : mapping, optional
        Servo parameter intervals for :func:`servo_interval_report`.
    include_drop_rate : bool
        Linearised drop-rate pole in the inclination loop (see
        :func:`~drillctl.stability.attitude.attitude_margins`).

    Returns
    -------
    StabilityReport
    """
    own = scenario.controller.kind
    margins = {}
    for kind in CONTROLLER_KINDS:
        sc = scenario if kind == own else controller_variant(scenario, kind)
        margins[kind] = attitude_margins(sc, include_drop_rate=include_drop_rate)
    return StabilityReport(
        scenario=scenario.name,
        delay_min=float(scenario.tool.delay0_min),
        eigen=eigen_report(scenario),
        margins=margins,
        controller_kind=own,
        servo=None if servo_intervals is None else servo_interval_report(servo_intervals),
    )
