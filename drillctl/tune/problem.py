"""``[tune]`` of a study file -> :class:`TuneProblem`: what to choose, what to minimise, what
must hold.

::

    [tune]
    objective = { metric = "max_plan_distance_ft", statistic = "p95" }
    budget = 100            # optional: most Monte Carlo evaluations of the design
    tradeoff = 10           # optional: levels of the margin trade-off curve (0: none)
    loops = "as-run"        # optional: the margins required are the loops' as they run
                            # (default "continuous": the continuously measured loops)

    [tune.params]           # what to choose, within bounds (in the unit of low)
    controller.kpa = { low = 0.005, high = 0.5, scale = "log" }
    controller.kia = { low = "0.00001 /min", high = "0.01 /min", scale = "log" }
    controller.kpi = { tie = "controller.kpa" }     # kpi = kpa

    [tune.require]          # at every loop of every design point ...
    delay_margin = "30 ft"  # ... tau* at least (a length, or a time: "5 min")
    phase_margin = "30 deg"
    gain_margin = 2.0
    max_plan_distance_ft = { statistic = "p95", max = "10 ft" }   # over the design's runs

The objective is minimised.  A parameter's values are magnitudes in the unit of its
``low`` (``high`` converted to it); a candidate is the text ``"<repr(x)> <unit>"`` (a bare
float for dimensionless keys), parsed by the units layer as the study file is, so a value
written back into the file reproduces the candidate exactly.  ``scale = "log"`` searches
``log(x)`` (``low > 0``).

Everything is checked here, once: an unknown or untunable key, a key the design varies, a
tie to a key that is not tuned (or of another kind), ``low >= high``, a non-positive bound on
a log scale, a bound outside the key's valid values, a unit of the wrong dimension, an
unknown metric or statistic, a requirement without its unit: one
:class:`~drillctl.errors.SpecError` naming the file, the line and the key.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

from ..analysis.statistics import Statistic
from ..errors import SpecError
from ..scenario import Scenario
from ..spec.source import Source
from ..units import KINDS, parse_quantity
from .keys import TunableKey, scenario_value, tunable_key
from .requirements import (
    MarginRequirement,
    StatRequirement,
    metric_column,
    parse_requirements,
    statistic,
)

__all__ = ["MarginRequirement", "Objective", "StatRequirement", "Tie", "TuneProblem",
           "TunedParam", "parse_tuning"]  # the requirements: drillctl.tune.requirements

TUNE_KEYS = ("objective", "params", "require", "budget", "tradeoff", "loops")
#: Which loops the margin requirements hold on (:class:`TuneProblem`, ``loops``).
LOOP_SETS = ("continuous", "as-run")
PARAM_FIELDS = ("low", "high", "scale", "tie")
SCALES = ("linear", "log")
#: Default budget: Monte Carlo evaluations per free parameter, plus a base.
BUDGET_BASE, BUDGET_PER_PARAM = 40, 30
MIN_BUDGET, MAX_TRADEOFF = 10, 50
DEFAULT_TRADEOFF = 10
_NUMBER_UNIT = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class TunedParam:
    """A key the tuning chooses, within ``[low, high]`` on a linear or log scale.

    Attributes
    ----------
    key : str
    spec : TunableKey
    unit : str or None
        The unit of the magnitudes (that of ``low``), None for a dimensionless key.
    low, high : float
        Bounds in ``unit``.
    scale : {"linear", "log"}
    start : float
        The study's own value in ``unit`` (the starting point and the baseline).
    """

    key: str
    spec: TunableKey
    unit: str | None
    low: float
    high: float
    scale: str
    start: float

    def value(self, u: float) -> float:
        """The magnitude at ``0 <= u <= 1`` of the search box."""
        if self.scale == "log":
            return float(self.low * (self.high / self.low) ** u)
        return float(self.low + u * (self.high - self.low))

    def position(self, x: float) -> float:
        """The box coordinate of magnitude ``x`` (inverse of :meth:`value`, not clipped)."""
        if self.scale == "log":
            return math.log(x / self.low) / math.log(self.high / self.low) if x > 0 else -math.inf
        return (x - self.low) / (self.high - self.low)

    def toml(self, x: float) -> float | str:
        """The TOML value of magnitude ``x``: a float, or ``"<repr(x)> <unit>"``."""
        return float(x) if self.unit is None else f"{float(x)!r} {self.unit}"

    def internal(self, x: float) -> float:
        """Magnitude ``x`` in the internal unit, as the spec reads :meth:`toml` back."""
        return float(x) if self.unit is None else parse_quantity(self.toml(x), self.spec.kind)

    @property
    def factor(self) -> float:
        """Internal magnitude of one ``unit`` (1 for a dimensionless key)."""
        return 1.0 if self.unit is None else parse_quantity(f"1 {self.unit}", self.spec.kind)

    def text(self, x: float) -> str:
        """``x`` for display and JSON: a number as text, or with its unit."""
        return repr(float(x)) if self.unit is None else self.toml(x)


@dataclass(frozen=True)
class Tie:
    """``key`` takes the value of the tuned ``same_as`` (same kind, same text); ``start``
    is its own value in the study, in the unit of ``same_as``."""

    key: str
    same_as: str
    spec: TunableKey
    start: float


@dataclass(frozen=True)
class Objective:
    """The statistic of a runs metric over the design's runs (minimised)."""

    metric: str
    statistic: Statistic
    unit: str


@dataclass(frozen=True)
class TuneProblem:
    """A study's ``[tune]``, validated (module docstring).

    Attributes
    ----------
    params : tuple of TunedParam
        The free parameters, in file order.
    ties : tuple of Tie
    objective : Objective
    margins : tuple of MarginRequirement
    stats : tuple of StatRequirement
    budget : int
        Most Monte Carlo evaluations of the design by the search.
    tradeoff : int
        Levels of the trade-off curve (0: none).
    loops : str
        ``"continuous"``: the margin requirements hold on the continuously measured attitude
        loops at each design point's initial operating point (the runs table's
        ``*_delay_margin_*`` columns); ``"as-run"``: on the loops as they run (``*_run_*``:
        surveys sampled and held, every ROP segment and the inclinations along the run).
    """

    params: tuple[TunedParam, ...]
    ties: tuple[Tie, ...]
    objective: Objective
    margins: tuple[MarginRequirement, ...]
    stats: tuple[StatRequirement, ...]
    budget: int
    tradeoff: int
    loops: str = "continuous"

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.key for p in self.params)

    def overrides(self, x) -> dict[str, float | str]:
        """The TOML values of the candidate with magnitudes ``x`` (one per free parameter),
        the tied keys included."""
        out = {p.key: p.toml(v) for p, v in zip(self.params, x, strict=True)}
        for t in self.ties:
            out[t.key] = out[t.same_as]
        return out

    def start_overrides(self) -> dict[str, float | str]:
        """The study's own values of the tuned and tied keys, as :meth:`overrides` writes
        them (the baseline)."""
        out = {p.key: p.toml(p.start) for p in self.params}
        by_key = {p.key: p for p in self.params}
        for t in self.ties:
            out[t.key] = by_key[t.same_as].toml(t.start)
        return out

    def requirement(self, name: str) -> MarginRequirement | None:
        return next((r for r in self.margins if r.name == name), None)


# ----------------------------------------------------------------------------- parsing


class _Where:
    """Errors naming the file, the line and a ``tune.`` key."""

    def __init__(self, source: Source):
        self.source = source

    def __call__(self, key: str, message: str) -> SpecError:
        return SpecError(message, file=self.source.name, key=key,
                         line=self.source.line_of(key))


def _flatten(table: Mapping, prefix: str = "") -> list[tuple[str, object]]:
    """Dotted keys of ``[tune.params]`` down to a parameter's table (one with its fields)."""
    out: list[tuple[str, object]] = []
    for name, value in table.items():
        key = f"{prefix}{name}"
        if isinstance(value, Mapping) and value and not set(value) & set(PARAM_FIELDS):
            out.extend(_flatten(value, key + "."))
        else:
            out.append((key, value))
    return out


def _magnitude(value: object, spec: TunableKey, unit: str | None, what: str
               ) -> tuple[float, str | None]:
    """(magnitude in ``unit`` or in the value's own unit when ``unit`` is None, that unit)
    of a bound; ValueError with what is expected."""
    if spec.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{what}: expected a number ({spec.help} is dimensionless), "
                             f"got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{what}: expected a finite number, got {value!r}")
        return float(value), None
    try:
        internal = parse_quantity(value, spec.kind)
    except SpecError as exc:
        raise ValueError(f"{what}: {exc.message}") from None
    m = _NUMBER_UNIT.match(value)
    own = m[2] if m and m[2] else str(value).strip()
    if unit is None:
        if not (m and m[2]):
            raise ValueError(f"{what}: expected a number with its unit, e.g. "
                             f"\"{KINDS[spec.kind][1]}\", got {value!r}")
        return float(m[1]), own
    if own == unit:
        return float(m[1]), unit
    return internal / parse_quantity(f"1 {unit}", spec.kind), unit


def _param(key: str, body: object, scenario: Scenario, err) -> TunedParam | tuple:
    full = f"tune.params.{key}"
    try:
        spec = tunable_key(key, scenario)
    except SpecError as exc:
        raise err(full, exc.message) from None
    if not isinstance(body, Mapping):
        raise err(full, "expected { low = ..., high = ..., scale = \"linear\" | \"log\" } "
                        f"or {{ tie = \"<tuned key>\" }}, got {body!r}")
    extra = sorted(set(body) - set(PARAM_FIELDS))
    if extra:
        raise err(full, f"unknown field(s) {', '.join(extra)}; expected low, high, scale "
                        "(or tie alone)")
    if "tie" in body:
        if set(body) != {"tie"}:
            raise err(full, "a tie takes no bounds: { tie = \"<tuned key>\" } alone")
        if not isinstance(body["tie"], str):
            raise err(full, f"tie: expected the name of a tuned key, got {body['tie']!r}")
        return (key, body["tie"], spec)
    missing = [f for f in ("low", "high") if f not in body]
    if missing:
        raise err(full, f"missing {', '.join(missing)}; expected {{ low, high, scale }}")
    scale = body.get("scale", "linear")
    if scale not in SCALES:
        raise err(full, f"scale: expected one of {', '.join(map(repr, SCALES))}, got {scale!r}")
    try:
        low, unit = _magnitude(body["low"], spec, None, "low")
        high, _ = _magnitude(body["high"], spec, unit, "high")
    except ValueError as exc:
        raise err(full, str(exc)) from None
    u = f" {unit}" if unit else ""
    if not low < high:
        raise err(full, f"expected low < high, got low = {low!r}{u}, high = {high!r}{u}")
    if scale == "log" and not low > 0.0:
        raise err(full, f"a log scale needs bounds > 0, got low = {low!r}{u}")
    factor = 1.0 if unit is None else parse_quantity(f"1 {unit}", spec.kind)
    lowest = spec.minimum / factor
    if low < lowest or (spec.strict and low == lowest):
        raise err(full, f"low = {low!r}{u} is outside the valid values of {key} "
                        f"({'>' if spec.strict else '>='} {lowest:g}{u}: {spec.help})")
    start = scenario_value(key, scenario) / factor
    return TunedParam(key, spec, unit, low, high, scale, start)


def _ties(raw_ties: list[tuple], params: tuple[TunedParam, ...], scenario: Scenario,
          err) -> tuple[Tie, ...]:
    by_key = {p.key: p for p in params}
    out = []
    for key, target, spec in raw_ties:
        full = f"tune.params.{key}"
        if target not in by_key:
            tied = {t[0] for t in raw_ties}
            why = "is itself tied" if target in tied else "is not tuned with bounds"
            raise err(full, f"tie: {target!r} {why}; a tie names a key of [tune.params] "
                            f"with low and high (tuned: {', '.join(by_key) or 'none'})")
        if by_key[target].spec.kind != spec.kind:
            raise err(full, f"tie: {key} ({spec.kind}) cannot take the value of {target} "
                            f"({by_key[target].spec.kind}): a tie joins keys of one kind")
        q = by_key[target]
        out.append(Tie(key, target, spec, scenario_value(key, scenario) / q.factor))
    return tuple(out)


def _objective(body: object, err) -> Objective:
    full = "tune.objective"
    if not isinstance(body, Mapping) or set(body) != {"metric", "statistic"}:
        raise err(full, "expected { metric = \"<runs metric>\", statistic = \"mean\" | "
                        f"\"median\" | \"max\" | \"min\" | \"pNN\" }}, got {body!r}")
    col = metric_column(body["metric"], full, err)
    return Objective(col.name, statistic(body["statistic"], full, err), col.unit)


def _count(body: Mapping, key: str, default: int, low: int, high: int | None, err) -> int:
    v = body.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and
                                                                     v > high):
        rng = f">= {low}" if high is None else f"from {low} to {high}"
        raise err(f"tune.{key}", f"expected an integer {rng}, got {v!r}")
    return v


def parse_tuning(raw: Mapping, source: Source, scenario: Scenario,
                 design_keys: frozenset[str] = frozenset()) -> TuneProblem:
    """Validate the ``[tune]`` section of a study (module docstring).

    Parameters
    ----------
    raw : mapping
        The parsed study file (overrides applied).
    source : Source
    scenario : Scenario
        The study's base scenario (start values, the controller's domain, the plan).
    design_keys : frozenset of str
        The keys the study's design varies (they cannot be tuned).

    Raises
    ------
    SpecError
        For anything wrong in ``[tune]`` (file, line and key named).
    """
    err = _Where(source)
    body = raw.get("tune")
    if not isinstance(body, Mapping):
        raise SpecError("no [tune] section: `drillctl tune` needs [tune] with objective = "
                        "{ metric, statistic } and [tune.params]", file=source.name, key="tune")
    for k in body:
        if k not in TUNE_KEYS:
            raise err(f"tune.{k}", f"unknown key (valid: {', '.join(TUNE_KEYS)})")
    if "objective" not in body:
        raise err("tune", "missing objective = { metric = ..., statistic = ... }")
    objective = _objective(body["objective"], err)
    table = body.get("params")
    if not isinstance(table, Mapping) or not table:
        raise err("tune.params" if "params" in body else "tune",
                  "expected [tune.params] with at least one key = { low, high, scale }")
    params, raw_ties = [], []
    for key, entry in _flatten(table):
        if key in design_keys:
            raise err(f"tune.params.{key}", f"{key} is varied by the study's design "
                                            "([sweep]/[montecarlo]): the design is the "
                                            "operating envelope, a key it varies cannot be "
                                            "tuned")
        p = _param(key, entry, scenario, err)
        (raw_ties if isinstance(p, tuple) else params).append(p)
    if not params:
        raise err("tune.params", "every key is tied: give at least one key low and high")
    params = tuple(params)
    ties = _ties(raw_ties, params, scenario, err)
    margins, stats = parse_requirements(body.get("require"), err)
    default_budget = BUDGET_BASE + BUDGET_PER_PARAM * len(params)
    budget = _count(body, "budget", default_budget, MIN_BUDGET, None, err)
    tradeoff = _count(body, "tradeoff", DEFAULT_TRADEOFF, 0, MAX_TRADEOFF, err)
    loops = body.get("loops", LOOP_SETS[0])
    if loops not in LOOP_SETS:
        raise err("tune.loops", f"expected one of {', '.join(map(repr, LOOP_SETS))} (the "
                                f"loops the margin requirements hold on), got {loops!r}")
    return TuneProblem(params, ties, objective, margins, stats, budget, tradeoff, loops)
