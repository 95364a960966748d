"""The keys a tuning may choose: the controller's gains and continuous settings.

A tunable key is a design choice of the engineer (a gain, a predictor's model scale, the
plan's look-ahead), never a fact of the well (ROP, formation, tool).  :data:`TUNABLE` lists
them with what a value must satisfy (the rules the spec loader applies to the same keys:
non-negative gains, positive model scales, a non-negative look-ahead), the stored column
of the tunings dataset that holds a candidate's value in fixed units
(:data:`drillctl.schema.TUNING`), and how the value enters the closed-form loop margins.

This module is the one seam between the tuner and the declaration of the study's keys
(their kinds agree with :data:`drillctl.spec.fields.SCHEMA` and :mod:`drillctl.wellpath.plan`,
a test checks it): :func:`tunable_key` and :func:`scenario_value` are all the tuner asks.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from ..errors import SpecError
from ..scenario import Scenario

__all__ = ["TUNABLE", "TunableKey", "scenario_value", "tunable_key"]


@dataclass(frozen=True)
class TunableKey:
    """What the tuner knows of one tunable key.

    Attributes
    ----------
    key : str
        Dotted TOML key (``controller.kpa``).
    kind : str
        ``"float"`` (a bare number) or a :data:`drillctl.units.KINDS` name.
    minimum : float
        Smallest valid value [internal unit of ``kind``]; ``strict``: excluded.
    column : str
        Column of :data:`drillctl.schema.TUNING` holding a candidate's value (fixed unit).
    controller_field : str or None
        The :class:`~drillctl.scenario.Controller` field it sets (``kpa``,
        ``kia_per_min``, ``kia_per_ft``, ...): what the loop margins read; None for a key
        that does not enter the attitude loops (the look-ahead).
    help : str
    """

    key: str
    kind: str
    minimum: float
    strict: bool
    column: str
    controller_field: str | None
    help: str


def _integral(key: str, loop: str) -> dict[str, TunableKey]:
    """An integral gain per controller domain (its unit follows ``controller.domain``)."""
    return {
        "time": TunableKey(f"controller.{key}", "rate", 0.0, False, f"{key}_per_min",
                           f"{key}_per_min", f"{loop} integral gain, time domain"),
        "depth": TunableKey(f"controller.{key}", "per_length", 0.0, False, f"{key}_per_ft",
                            f"{key}_per_ft", f"{loop} integral gain, depth domain"),
    }


#: Tunable key -> its declaration (integral gains: one per controller domain).
TUNABLE: dict[str, TunableKey | dict[str, TunableKey]] = {
    "controller.kpi": TunableKey("controller.kpi", "float", 0.0, False, "kpi", "kpi",
                                 "inclination proportional gain"),
    "controller.kii": _integral("kii", "inclination"),
    "controller.kpa": TunableKey("controller.kpa", "float", 0.0, False, "kpa", "kpa",
                                 "azimuth proportional gain"),
    "controller.kia": _integral("kia", "azimuth"),
    "controller.predictor_kdls_scale": TunableKey(
        "controller.predictor_kdls_scale", "float", 0.0, True, "predictor_kdls_scale",
        "predictor_kdls_scale", "Smith predictor's model K_dls / true K_dls"),
    "controller.predictor_delay_scale": TunableKey(
        "controller.predictor_delay_scale", "float", 0.0, True, "predictor_delay_scale",
        "predictor_delay_scale", "Smith predictor's model delay / true delay"),
    "plan.look_ahead": TunableKey("plan.look_ahead", "length", 0.0, False, "look_ahead_ft",
                                  None, "distance ahead of the bit the reference is read at"),
}

def tunable_key(key: str, scenario: Scenario) -> TunableKey:
    """The declaration of a tunable key for a study's base scenario.

    Raises
    ------
    SpecError
        (without file or line) For a key that is not tunable, with the closest tunable
        one; for a key that has no effect on the study (the predictor's scales without a
        predictor, the look-ahead without a plan).
    """
    entry = TUNABLE.get(key)
    if entry is None:
        hint = difflib.get_close_matches(key, list(TUNABLE), n=1, cutoff=0.6)
        did = f"; did you mean {hint[0]!r}?" if hint else ""
        raise SpecError(f"{key!r} cannot be tuned{did} (tunable: {', '.join(TUNABLE)}; "
                        "the tool, the formation and the design's own keys are facts of the "
                        "well, not choices)")
    if isinstance(entry, dict):
        entry = entry[scenario.controller.domain]
    if key.startswith("controller.predictor_") and scenario.controller.predictor == "none":
        raise SpecError(f"{key} changes nothing with controller.predictor = \"none\"")
    if key.startswith("plan.") and scenario.plan is None:
        raise SpecError(f"{key} needs a [plan] (the study follows a fixed target)")
    return entry


def scenario_value(key: str, scenario: Scenario) -> float:
    """The value a scenario has for a tunable key [internal unit of its kind]."""
    c = scenario.controller
    if key == "plan.look_ahead":
        return scenario.plan.look_ahead_ft
    name = key.split(".", 1)[1]
    if name in ("kii", "kia"):
        return c.kii_internal if name == "kii" else c.kia_internal
    return float(getattr(c, name))
