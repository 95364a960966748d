"""Words and display units for the report's column keys.

The database stores angles in radians and names columns by key (``inc_settling_time_min``,
``tool.sensor_offset``).  A report shows words and one angle unit: every angle a study report
shows is in degrees (:data:`DISPLAY_UNITS` converts the stored radian units), every table
header and axis carries its unit.

* :func:`metric_words` -- ``inc_final_abs_error_rad`` -> ``inclination |final error|``;
* :func:`display_unit` -- stored unit -> (shown unit, factor): ``rad`` -> ``deg``;
* :func:`key_words` -- ``tool.sensor_offset`` -> ``sensor offset``;
* :func:`value_text` -- a design value with its unit, radians shown in degrees;
* :func:`controller_words` -- ``qbpi`` -> ``QBPI``;
* :func:`shown_metric` / :func:`metric_header` -- a metric column's words, shown unit and
  factor from its stored unit; its header ``words [unit]``.
"""

from __future__ import annotations

import math

__all__ = ["CONTROLLER_LABELS", "DISPLAY_UNITS", "column_words", "controller_words",
           "display_unit", "header", "key_words", "metric_header", "metric_words",
           "shown_metric", "value_text"]

#: How each controller kind is named in tables and legends.
CONTROLLER_LABELS = {"pi": "PI", "qbpi": "QBPI"}

CHANNEL_WORDS = {"inc": "inclination", "azi": "azimuth"}
#: Metric name (after the channel prefix) -> words.
METRIC_WORDS = {
    "settling_time_min": "settling time",
    "overshoot_pct": "overshoot",
    "rise_time_min": "rise time",
    "iae_rad_min": "IAE",
    "ise_rad2_min": "ISE",
    "final_abs_error_rad": "|final error|",
    "max_abs_error_rad": "max |error|",
    "converged": "converged",
    "oscillations": "oscillations",
    "delay_margin_min": "delay margin",
    "phase_margin_deg": "phase margin",
    "gain_margin": "gain margin",
    "crossover_rad_per_min": "crossover frequency",
    "delay_margin_ft": "delay margin as hole length",
}
_OTHER_WORDS = {"saturated_share": "saturated share", "loops_stable": "both loops stable",
                "max_duty": "max curvature demand / K_dls",
                "max_plan_distance_ft": "max distance to plan",
                "final_plan_distance_ft": "final distance to plan",
                "max_dls_deg_per_100ft": "max DLS over 100 ft",
                "unwanted_curvature_deg": "unwanted curvature (100 ft surveys)",
                "unwanted_curvature_pct_of_plan": "unwanted curvature / plan's curvature"}

_DEG = 180.0 / math.pi
#: Stored angle unit -> (shown unit, factor to multiply a stored value by).  Frequencies in
#: rad/min stay in rad/min (a crossover frequency is not an angle to read off a dial).
DISPLAY_UNITS = {
    "rad": ("deg", _DEG),
    "rad*min": ("deg*min", _DEG),
    "rad^2*min": ("deg^2*min", _DEG**2),
}

_SECTION_WORDS = {"tool": "", "initial": "initial", "target": "target", "disturbance": "",
                  "controller": "", "servo": "servo", "solver": "solver"}
_KEY_WORDS = {
    "inc": "inclination", "azi": "azimuth", "rop": "ROP", "kdls": "K_dls", "ta": "T_a",
    "kvp": "k_vp", "kvi": "k_vi", "kp": "k_p", "kpi": "k_p,inc", "kii": "k_i,inc",
    "kpa": "k_p,azi", "kia": "k_i,azi", "inc_offset": "inclination step",
    "azi_offset": "azimuth step",
}


def display_unit(unit: str) -> tuple[str, float]:
    """Shown unit and the factor from the stored unit (radians become degrees)."""
    return DISPLAY_UNITS.get(unit, (unit, 1.0))


def metric_words(column: str) -> str:
    """A metric column in words: ``azi_settling_time_min`` -> ``azimuth settling time``."""
    if column in _OTHER_WORDS:
        return _OTHER_WORDS[column]
    for c, word in CHANNEL_WORDS.items():
        if column.startswith(c + "_"):
            rest = column[len(c) + 1:]
            return f"{word} {METRIC_WORDS.get(rest, rest.replace('_', ' '))}"
    return column.replace("_", " ")


def key_words(key: str) -> str:
    """A dotted design key in words: ``tool.sensor_offset`` -> ``sensor offset``,
    ``initial.inc`` -> ``initial inclination``, ``controller.gain_basis`` -> ``gain basis``."""
    if "." not in key:
        return _KEY_WORDS.get(key, key.replace("_", " "))
    section, name = key.split(".", 1)
    word = _KEY_WORDS.get(name, name.replace("_", " ").replace(".", " "))
    if name == "kind" and section == "controller":
        return "controller"
    prefix = _SECTION_WORDS.get(section, section)
    return f"{prefix} {word}".strip()


_UNIT_SUFFIXES = ("_rad_per_min", "_per_min", "_per_s", "_rad2_min", "_rad_min", "_min", "_s",
                  "_rad", "_deg", "_pct", "_ft")


def column_words(column: str) -> str:
    """A stored column name in words without its unit suffix: ``delay_margin_min`` ->
    ``delay margin`` (the unit goes into the header's brackets)."""
    for suffix in _UNIT_SUFFIXES:
        if column.endswith(suffix) and len(column) > len(suffix):
            column = column[: -len(suffix)]
            break
    return column.replace("_", " ")


def header(words: str, unit: str) -> str:
    """A table header or axis label: ``words [unit]`` (``[-]`` for a dimensionless one)."""
    return f"{words} [{unit or '-'}]"


def value_text(value: object, unit: str) -> str:
    """A design value with its unit, 4 significant digits; radians are shown in degrees."""
    if isinstance(value, float | int) and not isinstance(value, bool):
        shown, f = display_unit(unit)
        text = f"{float(value) * f:.4g}"
        return f"{text} {shown}".strip()
    return str(value)


def controller_words(kind: str) -> str:
    """A controller kind as shown: ``pi`` -> ``PI`` (an unknown kind as it is)."""
    return CONTROLLER_LABELS.get(str(kind), str(kind))


def shown_metric(column: str, units: dict[str, str] | None = None) -> tuple[str, str, float]:
    """(words, shown unit, factor from the stored value) of a metric column."""
    from ..analysis import metric_unit

    unit, f = display_unit(metric_unit(column, units))
    return metric_words(column), unit, f


def metric_header(column: str, units: dict[str, str] | None = None) -> str:
    """``words [shown unit]`` of a metric column."""
    words, unit, _ = shown_metric(column, units)
    return header(words, unit)
