"""The resolved scenario as a reader reads it (``drillctl validate``).

:func:`describe` turns a :class:`~drillctl.scenario.Scenario` into labelled lines, section
by section, each value in the unit the study file wrote it in (or a drilling unit when the
file leaves the key at its default: ft, min, deg, deg/100ft, ft/hr), with six significant
digits and the key's help; only the sections the
model uses (no ``[servo]`` for the LFM, no ``[controller]`` for the open-loop comparison).
:func:`design_rows` shows the first points of a design the same way.

Which scenario attribute holds each key, in which unit, and what it is, is read from the
parameter declarations (:data:`drillctl.parameters.PARAMS`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .scenario import Scenario

__all__ = ["Block", "Line", "describe", "design_rows", "number_text"]

#: The shown unit of a quantity kind the file does not write (others: the declared unit,
#: e.g. the servo's seconds).
DEFAULT_UNITS = {"angle": "deg", "length": "ft", "curvature": "deg/100ft", "speed": "ft/hr",
                 "angular_rate": "deg/s"}

#: Sections shown per model, in order.
MODEL_SECTIONS = {
    "lfm": ("solver", "tool", "initial", "target", "plan", "survey", "disturbance",
            "controller"),
    "hfm": ("solver", "tool", "initial", "target", "plan", "survey", "disturbance",
            "controller", "servo"),
    "openloop": ("solver", "tool", "initial", "disturbance", "openloop"),
}
_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class Line:
    """One resolved key: its name, its value with unit, what it is."""

    key: str
    value: str
    help: str = ""


@dataclass(frozen=True)
class Block:
    """A section of the resolved scenario."""

    title: str
    lines: tuple[Line, ...]


def number_text(x: float) -> str:
    """Six significant digits, no trailing zeros (``0.00139626``, ``800``, ``-1.5e-07``)."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return str(x)
    if math.isnan(x):
        return "–"
    return f"{float(x):.6g}"


def _written_unit(raw: Mapping[str, Any], section: str, key: str) -> str | None:
    value = raw.get(section, {}).get(key) if isinstance(raw.get(section), Mapping) else None
    if isinstance(value, str):
        m = _NUMBER.match(value)
        if m and m.group(2):
            return m.group(2)
    return None


def _help(section: str, key: str) -> str:
    from .parameters import PARAMS

    p = PARAMS.get(f"{section}.{key}")
    return "" if p is None else re.sub(r',? e\.g\. "[^"]*"', "", p.help).strip()


def _quantity(value: float, internal: str, unit: str) -> str:
    from .units import unit_factor

    if value is None:
        return "–"
    return f"{number_text(value * unit_factor(internal, unit))} {unit}"


def _line(scenario: Scenario, raw, section: str, key: str) -> Line:
    """One key as declared (:func:`drillctl.parameters.param`): its scenario attribute in
    the unit the file wrote (or :data:`DEFAULT_UNITS` of its kind, or its declared unit)."""
    from .parameters import attr_of, param

    p = param(f"{section}.{key}")
    value = attr_of(scenario, p.attr)
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str) or not p.unit:
        text = number_text(value) if isinstance(value, float) else str(value)
    else:
        unit = _written_unit(raw, section, key) or DEFAULT_UNITS.get(p.kind, p.unit)
        text = _quantity(value, p.unit, unit)
    return Line(key, text, _help(section, key))


def _tool(s: Scenario, raw) -> list[Line]:
    from .units import unit_factor

    t = s.tool
    out = [_line(s, raw, "tool", "kdls")]
    rop_unit = _written_unit(raw, "tool", "rop") or DEFAULT_UNITS["speed"]
    if isinstance(raw.get("tool", {}).get("rop"), list):
        rop_unit = DEFAULT_UNITS["speed"]
    f = unit_factor("ft/min", rop_unit)
    if len(t.rop_schedule) == 1:
        rop = f"{number_text(t.rop_schedule[0][1] * f)} {rop_unit}"
    else:
        rop = ", ".join(f"from {number_text(t0)} min: {number_text(v * f)} {rop_unit}"
                        for t0, v in t.rop_schedule)
    out.append(Line("rop", rop, "rate of penetration" + (" (a schedule)" if len(
        t.rop_schedule) > 1 else "")))
    out.append(_line(s, raw, "tool", "sensor_offset"))
    if t.delay_min is None:
        out.append(Line("delay", f"{number_text(t.delay0_min)} min at t = 0",
                        "follows the ROP: sensor_offset / rop (eq 72)"))
    else:
        out.append(Line("delay", f"{number_text(t.delay_min)} min", "fixed measurement delay"))
    return out


def _plan(s: Scenario) -> list[Line]:
    p = s.plan
    md = p.md_ft
    out = [Line("stations", f"{len(md)} from {number_text(md[0])} ft to {number_text(md[-1])} "
                            "ft MD", "the plan's stations (drillctl plan lists it)"),
           Line("look_ahead", f"{number_text(p.look_ahead_ft)} ft",
                "the reference is the plan at the bit's MD + look-ahead")]
    if p.guidance == "position":
        out += [Line("guidance", "position", "3-D line of sight from the position the "
                     "controller knows (minimum curvature over what was measured)"),
                Line("convergence_length", f"{number_text(p.convergence_length_ft)} ft",
                     "an offset from the plan decays as exp(-MD / convergence_length)"),
                Line("max_intercept", f"{number_text(math.degrees(p.max_intercept_rad))} deg",
                     "the largest correction angle towards the plan")]
    else:
        out.append(Line("guidance", "attitude", "the plan's inclination and azimuth: an "
                        "offset from the plan is not steered back"))
    if not math.isnan(p.tie_md_ft):
        out.append(Line("tie_in", f"MD {number_text(p.tie_md_ft)} ft at (TVD, N, E) = "
                        + ", ".join(f"{number_text(v)} ft" for v in p.tie_pos_ft),
                        "where the plan is placed in space"))
    return out


def _disturbance(s: Scenario, raw) -> list[Line]:
    from .units import unit_factor

    d = s.disturbance
    out = [_line(s, raw, "disturbance", "drop_rate"), _line(s, raw, "disturbance", "turn_rate")]
    f = unit_factor("rad/ft", "deg/100ft")
    for st in d.steps:
        out.append(Line("step", f"from {number_text(st.t_min)} min: drop rate "
                        f"{number_text(st.drop_rate_rad_per_ft * f)} deg/100ft, turn rate "
                        f"{number_text(st.turn_rate_rad_per_ft * f)} deg/100ft",
                        "formation change"))
    if d.random is not None:
        r = d.random
        out.append(Line("random", f"every {number_text(r.interval_ft)} ft: drop rate std "
                        f"{number_text(r.drop_std_rad_per_ft * f)} deg/100ft, turn rate std "
                        f"{number_text(r.turn_std_rad_per_ft * f)} deg/100ft",
                        "random formation (new draws along the hole)"))
    return out


def _controller(s: Scenario, raw) -> list[Line]:
    c = s.controller
    keys = ["kind", "compensator", "kpi", "kii", "kpa", "kia", "gain_basis", "domain",
            "saturate", "antiwindup", "predictor"]
    if c.predictor != "none":
        keys += ["predictor_kdls_scale", "predictor_delay_scale"]
    out = []
    per = "1/ft" if c.domain == "depth" else "1/min"  # the kernel's unit of the domain
    for k in keys:
        if k in ("kii", "kia"):
            value = getattr(c, f"{k}_internal")
            out.append(Line(k, f"{number_text(value)} {per}",
                            _help("controller", k).split(" (")[0]))
        else:
            out.append(_line(s, raw, "controller", k))
    return out


def _initial(s: Scenario, raw) -> list[Line]:
    out = [_line(s, raw, "initial", "inc"), _line(s, raw, "initial", "azi")]
    for k in ("md", "tvd", "north", "east"):
        out.append(_line(s, raw, "initial", k))
    return out


def describe(scenario: Scenario, raw: Mapping[str, Any]) -> list[Block]:
    """The resolved scenario, section by section (module docstring).

    Parameters
    ----------
    scenario : Scenario
        The base scenario of a study (or a scenario file's).
    raw : mapping
        The parsed file (``--set`` overrides applied): which units it wrote.
    """
    s = scenario
    blocks = [Block("study", (Line("name", s.name), Line("model", s.model),
                              Line("seed", str(s.seed))))]
    for section in MODEL_SECTIONS.get(s.model, MODEL_SECTIONS["lfm"]):
        if section == "solver":
            keys = ["duration", "step", "record_every", "error_bound"]
            auto = s.solver.tolerance_rad is not None
            if auto:
                keys.insert(2, "tolerance")
            if s.model == "hfm":
                keys.append("servo_step")
            lines = [_line(s, raw, "solver", k) for k in keys]
            if auto:
                lines[1] = Line("step", f"auto ({lines[1].value} at the base scenario)",
                                "RK4 step chosen for the tolerance")
            if s.solver.until_md_ft is not None:
                lines.append(Line("until_md", f"{number_text(s.solver.until_md_ft)} ft",
                                  "the bit's MD at which a run ends (duration caps it)"))
        elif section == "tool":
            lines = _tool(s, raw)
        elif section == "initial":
            lines = _initial(s, raw)
        elif section == "target":
            if s.plan is not None:
                continue
            lines = [_line(s, raw, "target", "inc"), _line(s, raw, "target", "azi")]
        elif section == "plan":
            if s.plan is None:
                continue
            lines = _plan(s)
        elif section == "survey":
            if s.survey is None:
                continue
            lines = [_line(s, raw, "survey", k) for k in
                     ("interval", "inc_noise", "azi_noise", "inc_bias", "azi_bias")]
            model = (raw.get("survey", {}).get("error_model") or {}).get("model")
            if model:
                lines.append(Line("error_model", str(model), "the survey error model "
                                  "(drillctl plan lists its uncertainty; not drawn into the "
                                  "runs)"))
        elif section == "disturbance":
            lines = _disturbance(s, raw)
        elif section == "controller":
            lines = _controller(s, raw)
        else:
            from .parameters import section as declared

            lines = [_line(s, raw, section, k) for k in declared(section)]
        blocks.append(Block(section, tuple(lines)))
    return blocks


def design_rows(design, k: int = 5) -> list[str]:
    """The first ``k`` points of a design, one line each: ``point 0 (grid 0, sample 0):
    controller.kind = pi, tool.rop = 115 ft/hr`` (six significant digits)."""
    out = []
    for row in design.head(k):
        parts = []
        for p in design.parameters:
            v = row[p.key]
            m = _NUMBER.match(v) if isinstance(v, str) else None
            if m:
                v = f"{number_text(float(m.group(1)))} {m.group(2)}".strip()
            elif isinstance(v, float):
                v = number_text(v)
            parts.append(f"{p.key} = {v}")
        out.append(f"point {row['index']} (grid {row['grid_index']}, sample "
                   f"{row['sample_index']}): " + ", ".join(parts))
    return out
