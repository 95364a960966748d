"""Acceptance criteria of a study's runs: ``[criteria]``, evaluated for every run.

::

    [criteria]
    max_plan_distance = "10 ft"      # at most (a metric)
    max_dls = "6 deg/100ft"
    delay_margin = "30 ft"           # at least (a margin: the smaller of the two loops')

A run is *accepted* when its status is ok and it meets every criterion: a metric at most
its bound, a margin at least its bound (over both attitude loops).  A metric that is not a
number (a settling time of a run that never settles) fails its criterion.  Every run stores
``accepted`` and ``failed_criteria`` (the names of the criteria it fails, comma-separated,
in the file's order; ``status`` for a run that diverged or failed; empty when accepted);
without ``[criteria]`` a run is accepted when its status is ok (no value is ever null, so
every engine reads the same values).  :data:`CRITERIA` lists the
criteria, the runs columns they read and the kinds of quantity their bounds take;
:func:`acceptance_columns` evaluates them over a batch's columns (numpy only: the study
workers import this module).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .run_status import OK

__all__ = ["CRITERIA", "Criterion", "CriterionKind", "acceptance_columns"]


@dataclass(frozen=True)
class CriterionKind:
    """What a criterion's name means.

    Attributes
    ----------
    columns : dict of str to tuple of str
        Per kind of bound (a :data:`drillctl.units.KINDS` name, or ``"float"``): the runs
        columns it reads (the worst of them counts).
    sense : {"max", "min"}
        ``max``: the value must be at most the bound; ``min``: at least.
    needs_plan : bool
        A well-path metric (null without a ``[plan]``).
    """

    columns: Mapping[str, tuple[str, ...]]
    sense: str
    needs_plan: bool = False


def _metric(column: str, kind: str, plan: bool = False) -> CriterionKind:
    return CriterionKind({kind: (column,)}, "max", plan)


#: Criterion name -> its meaning.
CRITERIA: dict[str, CriterionKind] = {
    "max_plan_distance": _metric("max_plan_distance_ft", "length", True),
    "final_plan_distance": _metric("final_plan_distance_ft", "length", True),
    "max_dls": _metric("max_dls_deg_per_100ft", "curvature", True),
    "unwanted_curvature": _metric("unwanted_curvature_deg", "angle", True),
    "inc_settling_time": _metric("inc_settling_time_min", "time"),
    "azi_settling_time": _metric("azi_settling_time_min", "time"),
    "inc_final_abs_error": _metric("inc_final_abs_error_rad", "angle"),
    "azi_final_abs_error": _metric("azi_final_abs_error_rad", "angle"),
    "inc_max_abs_error": _metric("inc_max_abs_error_rad", "angle"),
    "azi_max_abs_error": _metric("azi_max_abs_error_rad", "angle"),
    "saturated_share": _metric("saturated_share", "float"),
    "delay_margin": CriterionKind({"length": ("inc_delay_margin_ft", "azi_delay_margin_ft"),
                                   "time": ("inc_delay_margin_min", "azi_delay_margin_min")},
                                  "min"),
    "phase_margin": CriterionKind({"angle": ("inc_phase_margin_deg", "azi_phase_margin_deg")},
                                  "min"),
    "gain_margin": CriterionKind({"float": ("inc_gain_margin", "azi_gain_margin")}, "min"),
}


@dataclass(frozen=True)
class Criterion:
    """One criterion of a study, resolved.

    Attributes
    ----------
    name : str
        A key of :data:`CRITERIA`.
    columns : tuple of str
        The runs columns it reads.
    sense : {"max", "min"}
    bound : float
        In the columns' stored unit.
    text : str
        As written.
    """

    name: str
    columns: tuple[str, ...]
    sense: str
    bound: float
    text: str

    def passes(self, cols: Mapping[str, np.ndarray]) -> np.ndarray:
        """Whether each run meets it (NaN fails)."""
        v = np.stack([np.asarray(cols[c], dtype=np.float64) for c in self.columns])
        worst = np.max(v, axis=0) if self.sense == "max" else np.min(v, axis=0)
        with np.errstate(invalid="ignore"):
            ok = worst <= self.bound if self.sense == "max" else worst >= self.bound
        return ok & ~np.isnan(worst)


def acceptance_columns(criteria: tuple[Criterion, ...], cols: Mapping[str, np.ndarray],
                       status) -> dict[str, np.ndarray]:
    """``accepted`` and ``failed_criteria`` of a batch's runs (without criteria: status ok).

    Parameters
    ----------
    criteria : tuple of Criterion
    cols : mapping of str to ndarray [n]
        The batch's metric and margin columns.
    status : sequence of str [n]
    """
    ok = np.array([s == OK for s in status], dtype=bool)
    passes = [c.passes(cols) if ok.any() else np.zeros(len(ok), dtype=bool) for c in criteria]
    accepted = ok & np.logical_and.reduce(passes)
    failed = np.empty(len(ok), dtype=object)
    for i in range(len(ok)):
        failed[i] = "status" if not ok[i] else ",".join(
            c.name for c, p in zip(criteria, passes, strict=True) if not p[i])
    return {"accepted": accepted, "failed_criteria": failed}
