"""Stability in studies: the per-study ``stability/`` table.

What a file asks (``[stability]``: servo parameter intervals for the Kharitonov analysis,
``include_drop_rate``) is read by :func:`drillctl.spec.study.parse_stability` into a
:class:`~drillctl.scenario.StabilitySpec`.  In a sweep every run stores the exact
delay margin, phase and gain margin of both attitude loops at its own operating point
(:mod:`drillctl.stability.run_margins`), and the study's interval verdicts go to the
``stability/`` dataset (:func:`study_stability_frame`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..scenario import Scenario, StabilitySpec
from ..schema import STUDY_STABILITY
from .analysis import analyse, servo_interval_report

__all__ = ["STABILITY_UNITS", "study_stability_frame"]

#: Units of the numeric columns of a study's ``stability/`` table
#: (:data:`drillctl.schema.STUDY_STABILITY`; ``value`` has its own per row, in ``unit``).
#: The loop-margin columns are filled on the ``delay_margin`` and ``delay_margin_as_run``
#: rows, NaN on the others.
STABILITY_UNITS = {c.name: c.unit for c in STUDY_STABILITY if c.dtype == "float64"}


def study_stability_frame(scenario: Scenario, spec: StabilitySpec) -> pd.DataFrame:
    """The ``stability/`` table of a study: one row per analysis and verdict.

    Rows: the delay-free QBPI eigenvalues (eq 71), both controllers' loop margins at the base
    scenario (continuous measurement at the initial inclination: ``delay_margin``; as the
    loop runs, :func:`drillctl.stability.design_scan.as_run`: ``delay_margin_as_run``, its
    value the delay headroom in ft), and, with servo intervals, Kharitonov on the derived
    coefficient bounds, on the
    paper's printed bounds (when the intervals are the paper's), the parameter-box check and
    the conservatism of Kharitonov, for the velocity and position loops.
    """
    rep = analyse(scenario, include_drop_rate=spec.include_drop_rate)
    rows = []
    eig = rep.eigen
    rows.append({"analysis": "qbpi_eigenvalues_eq71", "loop": "attitude", "controller": "qbpi",
                 "verdict": "stable" if eig.exponentially_stable else "unstable",
                 "value": float(eig.max_real_part_per_min), "unit": "1/min",
                 "detail": "largest real part of the eigenvalues of A (eq 71), no delay"})
    for kind, m in rep.margins.items():
        for loop_name, loop in (("inclination", m.inclination), ("azimuth", m.azimuth)):
            rows.append({"analysis": "delay_margin", "loop": loop_name, "controller": kind,
                         "verdict": loop.verdict, "value": float(loop.delay_margin_min),
                         "unit": "min", "delay_min": float(loop.delay_min),
                         "delay_margin_min": float(loop.delay_margin_min),
                         "phase_margin_deg": float(math.degrees(loop.phase_margin_rad)),
                         "gain_margin": float(loop.gain_margin),
                         "crossover_rad_per_min": float(loop.critical_crossover_rad_per_min),
                         "detail": f"tau = {loop.delay_min:.4g} min; phase margin "
                                   f"{math.degrees(loop.phase_margin_rad):.3g} deg; gain margin "
                                   f"{loop.gain_margin:.3g}"})
    if scenario.model != "openloop":
        from .design_scan import as_run, method_words

        for r in as_run(scenario, spec.include_drop_rate):
            gains = ("-" if math.isnan(r.gain_margin) else
                     f"K_dls x {r.gain_margin_lower:.3g} .. {r.gain_margin:.3g}")
            rows.append({"analysis": "delay_margin_as_run", "loop": r.loop,
                         "controller": r.controller.split("/")[0], "verdict": r.verdict,
                         "value": r.delay_headroom_ft, "unit": "ft",
                         "delay_min": r.delay_margin_min - r.delay_headroom_min,
                         "delay_margin_min": r.delay_margin_min,
                         "phase_margin_deg": r.phase_margin_deg, "gain_margin": r.gain_margin,
                         "crossover_rad_per_min": r.crossover_rad_per_min,
                         "detail": f"the loop as it runs ({method_words(r.method)}), worst at "
                                   f"{r.at_inc_deg:.4g} deg and {r.at_rop_ft_per_hr:.4g} "
                                   f"ft/hr: delay margin {r.delay_margin_ft:.4g} ft, headroom "
                                   f"{r.delay_headroom_ft:.4g} ft (the value); stable for "
                                   f"{gains}"})
    if spec.servo_intervals is not None:
        srv = servo_interval_report(spec.servo_intervals)
        for loop in (srv.velocity, srv.position):
            k = loop.kharitonov
            rows.append({"analysis": "kharitonov_derived_bounds", "loop": loop.loop,
                         "controller": "servo",
                         "verdict": "stable" if k.robustly_stable else "unstable",
                         "value": float("nan"), "unit": "",
                         "detail": _kh_detail(k)})
            if loop.kharitonov_printed is not None:
                kp = loop.kharitonov_printed
                rows.append({"analysis": "kharitonov_paper_printed_bounds", "loop": loop.loop,
                             "controller": "servo",
                             "verdict": "stable" if kp.robustly_stable else "unstable",
                             "value": float("nan"), "unit": "", "detail": _kh_detail(kp)})
            b = loop.box
            rows.append({"analysis": "parameter_box_check", "loop": loop.loop,
                         "controller": "servo", "verdict": "stable" if b.stable else "unstable",
                         "value": float(b.max_real_part_per_s), "unit": "1/s",
                         "detail": f"largest real part over {b.n_vertices} vertices, "
                                   f"{b.n_edge_points} edge and {b.n_interior} interior points; "
                                   f"worst at {b.worst_point}"})
            if loop.conservatism is not None:
                c = loop.conservatism
                rows.append({"analysis": "kharitonov_conservatism", "loop": loop.loop,
                             "controller": "servo", "verdict": "",
                             "value": float(c.kharitonov_scale), "unit": "",
                             "detail": f"largest box scaling accepted: Kharitonov "
                                       f"{c.kharitonov_scale:.3g}, true box {c.box_scale:.3g}"})
    return pd.DataFrame(rows, columns=[c.name for c in STUDY_STABILITY])


def _kh_detail(k) -> str:
    return "; ".join(
        f"{name} = {np.array2string(k.polynomials[name], precision=4)}: {r.verdict}"
        for name, r in k.routh.items()
    )
