"""Stability analyses: Routh arrays, Kharitonov's theorem for the toolface servo
(Section 4), eq (71) eigenvalues and the exact delay margins of the attitude loops.

Modules: :mod:`.routh`, :mod:`.kharitonov`, :mod:`.servo_box` (the servo parameter box
beyond Kharitonov), :mod:`.margins` (any delayed loop),
:mod:`.attitude` (the attitude loops of a scenario), :mod:`.pi_margins` (their closed form,
vectorised), :mod:`.depth` (margins in feet, time- and depth-domain loops), :mod:`.smith`
(loops with a Smith predictor), :mod:`.run_margins` (per-run columns), :mod:`.study` (a
study's ``stability/`` table), :mod:`.analysis` (the front door: :func:`analyse`,
:func:`servo_interval_report`).
"""

from .analysis import (
    StabilityReport,
    analyse,
    qbpi_eigenvalues,
    qbpi_system_matrix,
    servo_interval_report,
)
from .attitude import attitude_margins, delay_margin_vs_inclination, pi_loop
from .kharitonov import kharitonov, kharitonov_polynomials
from .margins import loop_margins
from .routh import RouthResult, routh

__all__ = [
    "RouthResult",
    "StabilityReport",
    "analyse",
    "attitude_margins",
    "delay_margin_vs_inclination",
    "kharitonov",
    "kharitonov_polynomials",
    "loop_margins",
    "pi_loop",
    "qbpi_eigenvalues",
    "qbpi_system_matrix",
    "routh",
    "servo_interval_report",
]
