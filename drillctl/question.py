"""What a study asks: the metrics that answer it, the keys it varies, the defaults it uses.

A study that follows a well plan (``[plan]``) is judged by where the hole went: the
distance to the plan, the dogleg severity and the unwanted curvature (its step-response
metrics are measured against the scenario's fixed target, not the plan).  A study with a
``[target]`` is judged by how its attitude settles on the target.  :func:`question_from_raw`
reads that from a study's TOML (the file, or the spec stored in its database record:
:func:`stored_question`), with the keys the design varies and two defaults a study may
rely on without saying so:

* gains left out of ``[controller]``: the study runs drillctl's defaults, the paper's Table 3
  gains (:data:`TABLE3_GAINS`), which under ``gain_basis = "physical"`` overshoot by about
  85 % and do not settle within 400 min at 15/15 deg (docs/paper.md);
* ``controller.saturate`` left at false: the LFM's curvature demand is not clipped at
  K_dls, so a run may demand more than the tool can deliver (the HFM always clips).

``drillctl runs show`` (:meth:`StudyQuestion.show_columns`), ``drillctl validate`` and the
study report (:mod:`drillctl.report`) all read it from here.  Light on purpose: no pandas,
no matplotlib.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .scenario import Controller

__all__ = ["GAIN_KEYS", "PLAN_HEADLINE", "STEP_HEADLINE", "TABLE3_GAINS", "StudyQuestion",
           "question_from_raw", "stored_question"]

#: The metrics that answer a plan-following study (runs-table columns).
PLAN_HEADLINE = ("max_plan_distance_ft", "final_plan_distance_ft", "max_dls_deg_per_100ft",
                 "unwanted_curvature_deg")
#: The metrics that answer a study with a fixed target.
STEP_HEADLINE = ("inc_settling_time_min", "azi_settling_time_min", "inc_final_abs_error_rad",
                 "azi_final_abs_error_rad")
#: The attitude gains of ``[controller]``.
GAIN_KEYS = ("kpi", "kii", "kpa", "kia")
_DEFAULT = Controller()
#: drillctl's default gains: the paper's Table 3 (time domain), as the words a reader reads.
TABLE3_GAINS = {"kpi": f"{_DEFAULT.kpi:g}", "kii": f"{_DEFAULT.kii_per_min:g} /min",
                "kpa": f"{_DEFAULT.kpa:g}", "kia": f"{_DEFAULT.kia_per_min:g} /min"}
#: Columns every ``runs show`` table has around the design's.
_SHOW_FIRST = ("run_id",)
_SHOW_AFTER = ("controller", "status")


@dataclass(frozen=True)
class StudyQuestion:
    """What a study asks.

    Attributes
    ----------
    plan : bool
        The runs follow a well plan.
    model : str
        ``lfm``, ``hfm`` or ``openloop``.
    design_keys : tuple of str
        Dotted keys the design varies, in design order.
    design_columns : tuple of str
        Their stored runs columns (:func:`drillctl.schema.key_column`).
    gains_defaulted : tuple of str
        Gain keys (``kpi``, ...) the file leaves out and the design does not vary: the run
        uses :data:`TABLE3_GAINS`.
    gain_basis : str
        The base scenario's ``controller.gain_basis`` (``""`` when the design varies it).
    saturation_off : bool
        An LFM study whose curvature demand is not clipped in some runs (``saturate``
        false in the base scenario, or varied by the design).
    saturate_stated : bool
        The file gives ``controller.saturate`` (or the design varies it).
    headline : tuple of str
        The metrics that answer it (:data:`PLAN_HEADLINE` or :data:`STEP_HEADLINE`).
    """

    plan: bool
    model: str
    design_keys: tuple[str, ...] = ()
    design_columns: tuple[str, ...] = ()
    gains_defaulted: tuple[str, ...] = ()
    gain_basis: str = "physical"
    saturation_off: bool = False
    saturate_stated: bool = False
    headline: tuple[str, ...] = STEP_HEADLINE

    def show_columns(self, available: Sequence[str]) -> list[str]:
        """The default columns of a ``runs show`` table: run id, the design's columns,
        controller, status, the headline metrics and, when saturation is off, the largest
        curvature demand ``max_duty``; each once, those present in ``available``."""
        sat = ("max_duty",) if self.saturation_off else ()
        chosen = (*_SHOW_FIRST, *self.design_columns, *_SHOW_AFTER, *self.headline, *sat)
        have = set(available)
        return [c for c in dict.fromkeys(chosen) if c in have]

    def defaults_said(self) -> list[str]:
        """Sentences on the defaults the study relies on (empty when it states them)."""
        out = []
        if self.gains_defaulted:
            keys = ", ".join(f"controller.{k}" for k in self.gains_defaulted)
            vals = ", ".join(f"{k} = {TABLE3_GAINS[k]}" for k in self.gains_defaulted)
            if self.gain_basis == "physical":
                why = (' under gain_basis = "physical" (the default): read literally, on the '
                       "plant gain a = V_rop K_dls, they make a slow loop (the paper's own "
                       "Table 3 study does not settle within 400 min under this reading, "
                       "docs/reproduction.md)")
            elif self.gain_basis:
                why = f' under gain_basis = "{self.gain_basis}"'
            else:
                why = " under the gain bases the design varies"
            out.append(f"The study leaves {keys} out: it runs the paper's Table 3 gains "
                       f"({vals}){why}. Give the gains in [controller] to run others.")
        if self.saturation_off:
            how = ("controller.saturate is false" if self.saturate_stated else
                   "controller.saturate is false (the default)")
            out.append(f"{how}: the LFM does not clip the curvature demand at K_dls, so a "
                       "run may demand more curvature than the tool delivers; set "
                       'controller.saturate = true (with antiwindup = "conditional") for a '
                       "tool that delivers at most K_dls.")
        return out


def _design_keys(design) -> tuple[tuple[str, ...], tuple[str, ...]]:
    from .schema import key_column

    if design is None:
        return (), ()
    keys = tuple(p.key for p in design.parameters)
    cols = tuple(key_column(p.key, p.unit).name for p in design.parameters)
    return keys, cols


def question_from_raw(raw: Mapping[str, Any], design=None) -> StudyQuestion:
    """What the study of raw TOML ``raw`` (``--set`` overrides applied) asks.

    Parameters
    ----------
    raw : mapping
        The parsed study file.
    design : drillctl.study.points.Design, optional
        Its design (None: a single scenario).
    """
    keys, cols = _design_keys(design)
    varied = set(keys)
    model = str(raw.get("study", {}).get("model", "lfm"))
    ctl = raw.get("controller", {}) or {}
    defaulted = tuple(k for k in GAIN_KEYS if k not in ctl and f"controller.{k}" not in varied)
    basis = "" if "controller.gain_basis" in varied else str(ctl.get("gain_basis",
                                                                     _DEFAULT.gain_basis))
    sat_varied = "controller.saturate" in varied
    saturate = bool(ctl.get("saturate", _DEFAULT.saturate))
    models = {model} if "study.model" not in varied else {"lfm", "hfm"}
    sat_off = "lfm" in models and (sat_varied or not saturate)
    plan = "plan" in raw
    return StudyQuestion(plan=plan, model=model, design_keys=keys, design_columns=cols,
                         gains_defaulted=defaulted if model != "openloop" else (),
                         gain_basis=basis, saturation_off=sat_off and model != "openloop",
                         saturate_stated=sat_varied or "saturate" in ctl,
                         headline=PLAN_HEADLINE if plan else STEP_HEADLINE)


def stored_question(record: Mapping[str, Any]) -> StudyQuestion | None:
    """The question of a stored study, from the spec in its record (None when the record
    has no spec this drillctl can read back)."""
    import tomllib

    from .errors import DrillctlError
    from .study.stored import stored_design, stored_raw

    try:
        raw = stored_raw(dict(record))
        return question_from_raw(raw, stored_design(dict(record), raw))
    except (DrillctlError, KeyError, TypeError, ValueError, tomllib.TOMLDecodeError):
        return None
