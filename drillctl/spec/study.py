"""The study sections of a file: ``[storage]`` and ``[stability]``.

A study file is a scenario file plus its design (``[sweep]`` / ``[montecarlo]``, read by
:mod:`drillctl.study.design`) and these two::

    [storage]
    timeseries = "all"        # "all" | "none" | "failed" | { every = N }

    [stability]
    include_drop_rate = true  # the linearised drop-rate pole in the inclination loop
    [stability.servo]         # servo parameter intervals for the Kharitonov analysis
    ta  = ["0.5 s", "3 s"]
    kvp = [0.25, 0.7]
    kvi = ["3 /s", "6 /s"]
    kp  = ["0.2 /s", "0.42 /s"]

:func:`parse_storage` returns a :class:`~drillctl.scenario.Storage`, :func:`parse_stability` a
:class:`~drillctl.scenario.StabilitySpec` (what ``drillctl stability`` and
:func:`drillctl.stability.study.study_stability_frame` analyse); a problem is a
:class:`~drillctl.errors.SpecError` naming the file, line and key and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..errors import SpecError
from ..scenario import StabilitySpec, Storage
from ..units import parse_quantity
from .source import Source

__all__ = ["SERVO_KEYS", "TIMESERIES_POLICIES", "parse_stability", "parse_storage"]

#: The named ``[storage] timeseries`` policies (besides ``{ every = N }``).
TIMESERIES_POLICIES = ("all", "none", "failed")

#: [stability.servo] key -> (interval name of servo_interval_report, kind, unit)
SERVO_KEYS = {
    "ta": ("ta_s", "time", "s"),
    "kvp": ("kvp", "float", None),
    "kvi": ("kvi_per_s", "rate", "1/s"),
    "kp": ("kp_per_s", "rate", "1/s"),
}


def parse_storage(raw: Mapping, source: Source) -> Storage:
    """Validate the ``[storage]`` section of a parsed TOML file (default: keep every run's
    time series)."""
    body = raw.get("storage", {})
    for k in body:
        if k != "timeseries":
            raise SpecError(
                "unknown key (valid: timeseries)", file=source.name, key=f"storage.{k}",
                line=source.line_of(f"storage.{k}"),
            )
    ts = body.get("timeseries", "all")
    where = {"file": source.name, "key": "storage.timeseries",
             "line": source.line_of("storage.timeseries")}
    if isinstance(ts, dict):
        if set(ts) != {"every"} or isinstance(ts["every"], bool) or not isinstance(
            ts["every"], int
        ) or ts["every"] < 1:
            raise SpecError("expected { every = N } with an integer N >= 1", **where)
        return Storage("every", ts["every"])
    if ts not in TIMESERIES_POLICIES:
        raise SpecError(
            f"expected one of {', '.join(map(repr, TIMESERIES_POLICIES))} or {{ every = N }}, "
            f"got {ts!r}",
            **where,
        )
    return Storage(ts)


def parse_stability(raw: Mapping, source: Source) -> StabilitySpec:
    """Validate the ``[stability]`` section of a parsed TOML file."""
    body = raw.get("stability", {})

    def err(key: str, msg: str) -> SpecError:
        return SpecError(msg, file=source.name, key=key, line=source.line_of(key))

    for k in body:
        if k not in ("servo", "include_drop_rate"):
            raise err(f"stability.{k}", "unknown key (valid: servo, include_drop_rate)")
    drop = body.get("include_drop_rate", False)
    if not isinstance(drop, bool):
        raise err("stability.include_drop_rate", f"expected true or false, got {drop!r}")
    servo = body.get("servo")
    if servo is None:
        return StabilitySpec(None, drop)
    if not isinstance(servo, dict):
        raise err("stability.servo", 'expected a table of intervals, e.g. ta = ["0.5 s", "3 s"]')
    intervals = {}
    for k, v in servo.items():
        key = f"stability.servo.{k}"
        if k not in SERVO_KEYS:
            raise err(key, f"unknown servo parameter (valid: {', '.join(SERVO_KEYS)})")
        name, kind, unit = SERVO_KEYS[k]
        if not isinstance(v, list) or len(v) != 2:
            raise err(key, "expected an interval [low, high]")
        vals = []
        for x in v:
            if kind == "float":
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise err(key, f"expected numbers, got {x!r}")
                vals.append(float(x))
            else:
                try:
                    vals.append(parse_quantity(x, kind, unit))
                except SpecError as exc:
                    raise err(key, exc.message) from None
        lo, hi = vals
        if not 0 < lo <= hi:
            raise err(key, f"expected 0 < low <= high, got [{lo:g}, {hi:g}] ({unit or '-'})")
        intervals[name] = (lo, hi)
    missing = [k for k, (n, _, _) in SERVO_KEYS.items() if n not in intervals]
    if missing:
        raise err("stability.servo", f"missing interval(s): {', '.join(missing)}")
    return StabilitySpec(intervals, drop)
