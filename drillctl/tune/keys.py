"""The keys a tuning may choose: the parameters declared ``tunable`` in
:data:`drillctl.parameters.PARAMS`.

A tunable key is a design choice of the engineer (a gain, a predictor's model scale, the
plan's look-ahead), never a fact of the well (ROP, formation, tool).  Everything the tuner
knows of one (:class:`TunableKey`) is read from its declaration: its kind and the smallest
valid value (its bounds), the scenario attribute that holds the study's own value, and the
stored column that keeps a candidate's value in fixed units (the tunings dataset,
:data:`drillctl.schema.TUNING`).  The one rule written here: an integral gain's kind, unit
and column follow the controller's domain (``/min`` in the time domain, ``/ft`` in the
depth domain), as the spec reads it.

This module is the tuner's one seam to the declaration of the study's keys:
:func:`tunable_key` and :func:`scenario_value` are all the tuner asks.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from .. import parameters as P
from ..errors import SpecError
from ..scenario import Scenario

__all__ = ["TUNABLE", "TunableKey", "scenario_value", "tunable_key", "value_column"]

#: The tunable keys, in declaration order.
TUNABLE: tuple[str, ...] = tuple(k for k, p in P.PARAMS.items() if p.tunable)
#: Integral gains: kind and stored column per controller domain.
_INTEGRAL = {"time": ("rate", "_per_min"), "depth": ("per_length", "_per_ft")}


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


def value_column(p: P.Param, domain: str = "time") -> str:
    """The column that keeps a tunable key's value (:func:`drillctl.parameters.value_columns`;
    an integral gain's: its controller domain's)."""
    cols = P.value_columns(p)
    if p.key in ("controller.kii", "controller.kia"):
        return next(c.name for c in cols if c.name.endswith(_INTEGRAL[domain][1]))
    return cols[0].name


def tunable_key(key: str, scenario: Scenario) -> TunableKey:
    """The declaration of a tunable key for a study's base scenario.

    Raises
    ------
    SpecError
        (without file or line) For a key that is not tunable, with the closest tunable
        one; for a key that has no effect on the study (the predictor's scales without a
        predictor, the look-ahead without a plan).
    """
    if key not in TUNABLE:
        hint = difflib.get_close_matches(key, list(TUNABLE), n=1, cutoff=0.6)
        did = f"; did you mean {hint[0]!r}?" if hint else ""
        raise SpecError(f"{key!r} cannot be tuned{did} (tunable: {', '.join(TUNABLE)}; "
                        "the tool, the formation and the design's own keys are facts of the "
                        "well, not choices)")
    p = P.param(key)
    if key.startswith("controller.predictor_") and scenario.controller.predictor == "none":
        raise SpecError(f"{key} changes nothing with controller.predictor = \"none\"")
    if p.section == "plan" and scenario.plan is None:
        raise SpecError(f"{key} needs a [plan] (the study follows a fixed target)")
    domain = scenario.controller.domain
    column = value_column(p, domain)
    kind = _INTEGRAL[domain][0] if key in ("controller.kii", "controller.kia") else p.kind
    field = None
    if p.section == "controller":
        field = column if kind != "float" else p.attr.split(".", 1)[1]
    low = p.bounds.low if p.bounds is not None and p.bounds.low is not None else float("-inf")
    strict = bool(p.bounds is not None and p.bounds.low_open)
    return TunableKey(key, kind, float(low), strict, column, field, p.help)


def scenario_value(key: str, scenario: Scenario) -> float:
    """The value a scenario has for a tunable key [internal unit of its kind]."""
    return float(P.attr_of(scenario, P.param(key).attr))
