"""The words of the study report, apart from its layout.

Every paragraph and caption a section shows is written here, as a constant or a function of
the numbers it states; the sections (:mod:`drillctl.report.sections`) decide what goes on
the page and in which order.  Numbers carry their units; angles are in degrees.
"""

from __future__ import annotations

import math

from ..analysis import CONSTANT_RTOL

__all__ = [
    "CONSTANTS", "CONVERGED", "DIVERGED_LEFT_OUT", "DIVERGED_PLAN", "PERCENTILES", "PLAN_QUESTION",
    "SPEARMAN", "STABILITY", "STATUS", "STEP_QUESTION", "demand_text", "design_text",
    "runs_text", "sobol_text",
]

STATUS = ("ok: ran to the end within the error bound; diverged: state non-finite or error "
          "beyond solver.error_bound; failed: the kernel raised (message kept).")

PLAN_QUESTION = (
    "The study follows a well plan, so it asks where the hole went: its headline metrics "
    "are the largest and the final distance from the bit to the plan, the largest dogleg "
    "severity over 100 ft and the unwanted curvature. The step-response metrics (settling, "
    "overshoot, errors, convergence) are measured against the scenario's fixed target, not "
    "the plan: they say nothing of a plan run and are left out of this report.")

STEP_QUESTION = (
    "The study steps the attitude towards a target, so it asks how the attitude settles: "
    "its headline metrics are the settling times (2 % band) and the final errors of both "
    "channels.")

DIVERGED_LEFT_OUT = (
    "A diverged run's metrics describe only the part before it left the error bound: every "
    "statistic of this report is over the ok runs, and the diverged ones are counted under "
    "Runs by status.")
DIVERGED_PLAN = (
    " (A diverged run stops recording where it leaves the bound, so its largest distance to "
    "the plan can be smaller than a healthy run's.)")

PERCENTILES = (
    "Over the runs with status ok. Percentiles over the runs with a finite value (n); a "
    "settling or rise time is missing when the run never settles or never reaches 90 % of "
    "the step, so compare n before comparing percentiles. Percentiles in the row's unit "
    "(angles in degrees), linear interpolation (numpy default). Columns constant over the "
    "study are under Constants, not here.")

CONSTANTS = (
    f"These columns take one value over the ok runs of each controller (their values differ "
    f"by less than {CONSTANT_RTOL:g} of their magnitude: round-off of a closed form "
    "evaluated at one operating point, or a quantity the design does not move). They are "
    "named once here and left out of the percentiles, maps and correlations below. – : no "
    "finite value in any run (a settling time of runs that never settle).")

SPEARMAN = ("Rank correlations rho in [-1, 1] over the runs where both values are finite; "
            "|rho| near 1 means the metric moves monotonically with the parameter. p-values "
            "are unadjusted for the number of pairs tested.")

STABILITY = ("Verdicts and margins as stored in the study's stability dataset: the "
             "delay-free eigenvalues (eq 71), both controllers' delay margins at the base "
             "scenario and, with servo intervals, the Kharitonov and parameter-box verdicts.")

CONVERGED = ("A run converged when its status is ok and both channels stay within the 2 % "
             "band over the last 10 % of the run (drillctl.metrics).")


def runs_text(study_id: str, model: str, stored: int, planned: int | None,
              by_status: dict) -> str:
    """One line: what is stored of the study."""
    of = "" if planned is None else f" of {planned} planned"
    counts = ", ".join(f"{by_status.get(s, 0)} {s}" for s in ("ok", "diverged", "failed"))
    return f"Study {study_id!r} (model {model}): {stored} run(s){of} stored: {counts}."


def design_text(n_grid: int, n_samples: int, method: str | None, swept: list[str],
                sampled: list[str]) -> str:
    """One line: the design's grid and samples, in words."""
    parts = []
    if swept:
        parts.append(f"a grid of {n_grid} point(s) over {', '.join(swept)}")
    if n_samples > 1:
        over = f" over {', '.join(sampled)}" if sampled else ""
        parts.append(f"{n_samples} Monte Carlo sample(s){over}"
                     + (f" (method {method})" if method else ""))
    if not parts:
        return "Design: a single scenario."
    return "Design: " + " x ".join(parts) + "."


def demand_text(n_unclipped: int, n_over: int, n_over_diverged: int, max_duty: float,
                run_id: str, status: str) -> str:
    """The curvature demand of the runs without saturation."""
    if n_over == 0:
        top = ("" if math.isnan(max_duty) else
               f" (the largest recorded demand is {max_duty:.3g} x K_dls)")
        return (f"Saturation is off in {n_unclipped} LFM run(s) and none demanded more "
                f"curvature than K_dls{top}.")
    div = f", {n_over_diverged} of them diverged" if n_over_diverged else ""
    top = ("Their largest demand is not stored (runs of an older drillctl's format)"
           if math.isnan(max_duty) else
           f"The largest recorded demand is {max_duty:.3g} x K_dls (run {run_id}, {status})")
    return (f"Saturation is off in {n_unclipped} LFM run(s): {n_over} demanded more curvature "
            f"than K_dls at some step{div}. {top}: a real tool delivers at most K_dls, so "
            "these runs show what the controller asked, not what a tool would drill.")


def sobol_text(n: int, d: int) -> str:
    """How the Sobol' indices of a Saltelli design of ``n`` base samples, ``d`` parameters,
    are estimated and read."""
    return (
        f"Sobol' indices (scipy.stats.sobol_indices, Saltelli 2010 / Jansen estimators) from "
        f"the design's A, B and AB_i blocks: n = {n} base samples x ({d} + 2) blocks per grid "
        "point. The first-order index S1 of a parameter is the share of the metric's "
        "variance explained by that parameter alone (its main effect); the total index ST "
        "adds every interaction it takes part in, so ST - S1 measures interactions and ST "
        "near 0 means the parameter can be fixed anywhere in its range. Both are estimates: "
        "the 95 % percentile-bootstrap intervals (error bars, long table) shrink as "
        "1/sqrt(n). Each run has its own seed, so any run-level randomness adds noise to the "
        "indices. A metric is left out at a grid point where an evaluation is not ok or not "
        "finite.")
