"""The requirements of a tuning: ``[tune.require]`` read, and evaluated on candidates.

Two kinds (:mod:`drillctl.tune.problem` reads the section):

* **margin requirements** (:class:`MarginRequirement`): ``delay_margin`` (a length, tau*
  V_rop, or a time, tau*), ``phase_margin`` (an angle), ``gain_margin`` (a factor): lower
  bounds on the smallest margin over both loops of every design point, evaluated on the
  closed-form margins before anything is simulated;
* **statistic requirements** (:class:`StatRequirement`): ``<metric> = { statistic, max |
  min }``, a bound on a statistic of a runs metric over the design's runs (after the Monte
  Carlo).

Every loop must also be stable with its delay (``stability``), always.  :func:`slacks`
gives each margin requirement's slack (>= 0: met), :func:`violation` how far a simulated
candidate is from feasible.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .. import schema
from ..analysis.statistics import Statistic, parse_statistic
from ..errors import SpecError
from ..units import parse_quantity, unit_factor
from .envelope import Margins

__all__ = ["MARGIN_REQUIREMENTS", "MarginRequirement", "StatRequirement", "metric_column",
           "parse_requirements", "slacks", "smallest", "statistic", "violation"]

MARGIN_REQUIREMENTS = ("delay_margin", "phase_margin", "gain_margin")
_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class MarginRequirement:
    """A lower bound on a loop margin at every loop of every design point.

    Attributes
    ----------
    name : {"delay_margin", "phase_margin", "gain_margin"}
    value : float
        In ``unit``: ft or min (delay margin), deg (phase margin), a factor (gain margin).
    unit : str
        ``"ft"``, ``"min"``, ``"deg"`` or ``""``.
    text : str
        As written.
    """

    name: str
    value: float
    unit: str
    text: str

    @property
    def column(self) -> str:
        """The runs column suffix the requirement reads (``delay_margin_ft``)."""
        return {"delay_margin": f"delay_margin_{self.unit}", "phase_margin": "phase_margin_deg",
                "gain_margin": "gain_margin"}[self.name]


@dataclass(frozen=True)
class StatRequirement:
    """``statistic(metric) <= bound`` (``sense = "max"``) or ``>=`` (``"min"``), the bound
    in the metric's stored unit."""

    metric: str
    statistic: Statistic
    sense: str
    bound: float
    text: str


def metric_column(name: object, full: str, err, also: tuple[str, ...] = ()) -> schema.Column:
    """A numeric runs metric (or margin, or ``accepted``) by name; ``also``: the other names
    valid where it is read (the margin requirements), offered as hints too."""
    numeric = [c for c in schema.RUNS if c.role in ("metric", "margin", "acceptance")
               and c.dtype in ("float64", "int64", "bool")]
    names = [c.name for c in numeric]
    if not isinstance(name, str) or name not in names:
        import difflib

        hint = difflib.get_close_matches(str(name), [*also, *names], n=1, cutoff=0.6)
        did = f"; did you mean {hint[0]!r}?" if hint else ""
        either = f"one of {', '.join(also)} or " if also else ""
        raise err(full, f"unknown metric {name!r}{did}; expected {either}a numeric metric or "
                        "margin column of the runs table (drillctl.schema.RUNS)")
    return schema.column(name)


def statistic(text: object, full: str, err) -> Statistic:
    try:
        return parse_statistic(text)
    except ValueError as exc:
        raise err(full, str(exc)) from None


def _in_column_unit(value: object, col: schema.Column, full: str, err) -> float:
    """A bound on a metric in the metric's stored unit (a number for a dimensionless one)."""
    if not col.unit or col.dtype == "bool":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise err(full, f"expected a number ({col.name} is dimensionless), got {value!r}")
        return float(value)
    m = _NUMBER_UNIT.match(value) if isinstance(value, str) else None
    if not (m and m[2]):
        raise err(full, f"expected a value with its unit, e.g. \"10 {col.unit}\" "
                        f"({col.name} is in {col.unit}), got {value!r}")
    import pint

    try:
        return float(m[1]) * unit_factor(m[2], col.unit)
    except pint.DimensionalityError:
        raise err(full, f"{value!r} is not of the dimension of {col.name} "
                        f"({col.unit})") from None
    except Exception as exc:  # noqa: BLE001 - pint raises many kinds for a bad unit
        raise err(full, f"cannot read {value!r} as a quantity ({exc})") from None


def _margin_requirement(name: str, value: object, full: str, err) -> MarginRequirement:
    if name == "gain_margin":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 1:
            raise err(full, f"expected a factor >= 1 (e.g. 2.0), got {value!r}")
        return MarginRequirement(name, float(value), "", repr(value))
    kinds = ("length", "time") if name == "delay_margin" else ("angle",)
    what = ("a length or a time with its unit, e.g. \"30 ft\" or \"5 min\""
            if name == "delay_margin" else "an angle with its unit, e.g. \"30 deg\"")
    if isinstance(value, bool) or not isinstance(value, str):
        raise err(full, f"expected {what}; got {value!r} (a bare number has no unit)")
    for kind in kinds:
        try:
            internal = parse_quantity(value, kind)
        except SpecError:
            continue
        if not internal >= 0:
            raise err(full, f"expected a margin >= 0, got {value!r}")
        unit = {"length": "ft", "time": "min", "angle": "deg"}[kind]
        mag = math.degrees(internal) if kind == "angle" else internal
        return MarginRequirement(name, mag, unit, value)
    raise err(full, f"expected {what}, got {value!r}")


def parse_requirements(body: object, err) -> tuple[tuple, tuple]:
    if body is None:
        return (), ()
    if not isinstance(body, Mapping):
        raise err("tune.require", "expected a [tune.require] table")
    margins, stats = [], []
    for name, value in body.items():
        full = f"tune.require.{name}"
        if name in MARGIN_REQUIREMENTS:
            margins.append(_margin_requirement(name, value, full, err))
            continue
        col = metric_column(name, full, err, MARGIN_REQUIREMENTS)
        if not isinstance(value, Mapping) or "statistic" not in value or len(
                set(value) & {"max", "min"}) != 1 or set(value) - {"statistic", "max", "min"}:
            raise err(full, "expected { statistic = \"p95\", max = <bound> } (or min = ...): a "
                            "statistic of the metric over the design's runs and one bound "
                            f"(the margins: {', '.join(MARGIN_REQUIREMENTS)}), got {value!r}")
        sense = "max" if "max" in value else "min"
        stat = statistic(value["statistic"], full, err)
        bound = _in_column_unit(value[sense], col, full, err)
        stats.append(StatRequirement(col.name, stat, sense, bound, str(value[sense])))
    return tuple(margins), tuple(stats)


def slacks(problem, m: Margins, level: float | None = None,
           level_unit: str = "ft") -> dict[str, np.ndarray]:
    """Each requirement's slack (>= 0: met) for the candidates of ``m``: stability
    (``m.stability``) and each margin requirement ``value / required - 1`` capped at 1
    (1 for a requirement of 0).  ``level`` replaces (or adds) the delay-margin requirement
    (in ``level_unit``)."""
    out = {"stability": m.stability}
    reqs = [(r.name, r.column, r.value) for r in problem.margins
            if not (level is not None and r.name == "delay_margin")]
    if level is not None:
        reqs.append(("delay_margin", f"delay_margin_{level_unit}", level))
    for name, column, required in reqs:
        value = m.field(column)
        if required > 0:
            with np.errstate(invalid="ignore"):
                s = np.minimum(1.0, (value - required) / required)
            out[name] = np.where(np.isnan(s), -1.0, s)
        else:
            out[name] = np.ones(len(m))
    return out


def smallest(s: dict[str, np.ndarray]) -> np.ndarray:
    """The smallest slack of each candidate (>= 0: the margin requirements hold)."""
    return np.min(np.stack(list(s.values())), axis=0)


def violation(problem, c, level: float | None = None,
              level_unit: str = "ft") -> float:
    """How far a candidate is from feasible (0: feasible): the margin slacks below 0, the
    share of its runs not ok, the statistic requirements' relative excess (1 for a
    non-finite statistic or objective); 1 more when it was not simulated."""
    s = slacks(problem, c.margins, level, level_unit)
    v = float(sum(max(0.0, -float(x[0])) for x in s.values()))
    ev = c.evaluation
    if ev is None:
        return v + 1.0
    v += ev.not_ok / max(ev.runs, 1)
    for r, stat in zip(problem.stats, ev.requirements, strict=True):
        over = (stat - r.bound) if r.sense == "max" else (r.bound - stat)
        v += max(0.0, over / max(abs(r.bound), 1e-12)) if math.isfinite(over) else 1.0
    if not math.isfinite(ev.objective):
        v += 1.0
    return v


