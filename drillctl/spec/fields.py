"""The contract of a scenario file: its sections, keys, kinds, units and help (:data:`SCHEMA`).

:func:`convert` turns one raw TOML value into its field's typed value (units through
:mod:`drillctl.units`), :func:`kind_of` and :func:`field_unit` tell the design layer what a
dotted key holds.  Errors here carry no file or key; :class:`drillctl.spec.source.Context`
adds them.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from .. import scenario as sc
from ..errors import SpecError
from ..units import parse_quantity

# Schema: section -> key -> Field.  kind is a units.KINDS name, or float/int/bool/str/
# enum/list; `unit` the magnitude's unit after parsing (None: the kind's internal unit).


@dataclass(frozen=True)
class Field:
    """One key of a scenario file: its kind, target unit, allowed values and help."""

    kind: str
    help: str
    unit: str | None = None
    choices: tuple[str, ...] = ()


_ANGLE = "angle"
SCHEMA: dict[str, dict[str, Field]] = {
    "study": {
        "name": Field("str", "study name (used as study_id in the database)"),
        "model": Field("enum", "simulation model", choices=sc.MODELS),
        "seed": Field("int", "root seed of every random draw (0 is a seed)"),
        "description": Field("str", "free text"),
    },
    "solver": {
        "duration": Field("time", "simulated time, e.g. \"400 min\""),
        "step": Field("time", "integration step, e.g. \"0.01 min\", or \"auto\" (LFM)"),
        "tolerance": Field(_ANGLE, "global attitude error of step = \"auto\", e.g. \"1e-6 rad\""),
        "record_every": Field("time", "time-series decimation, e.g. \"0.5 min\""),
        "error_bound": Field(_ANGLE, "attitude error beyond which a run is diverged"),
        "servo_step": Field("time", "HFM toolface-servo step, e.g. \"1 ms\"", unit="s"),
    },
    "tool": {
        "kdls": Field("curvature", "open-loop curvature capability K_dls, e.g. \"8 deg/100ft\""),
        "rop": Field("speed", "rate of penetration, or a schedule [{t, rop}, ...]"),
        "sensor_offset": Field("length", "D&I sensor distance behind the bit d_t"),
        "delay": Field("time", "fixed measurement delay (default: sensor_offset / rop, eq 72)"),
    },
    "initial": {
        "inc": Field(_ANGLE, "initial inclination"),
        "azi": Field(_ANGLE, "initial azimuth"),
        "md": Field("length", "measured depth of the bit at t = 0 (default 0 ft)"),
        "tvd": Field("length", "true vertical depth at t = 0 (default 0 ft)"),
        "north": Field("length", "north at t = 0 (default 0 ft)"),
        "east": Field("length", "east at t = 0 (default 0 ft)"),
    },
    "target": {
        "inc": Field(_ANGLE, "absolute inclination target"),
        "azi": Field(_ANGLE, "absolute azimuth target"),
        "inc_offset": Field(_ANGLE, "inclination target relative to initial"),
        "azi_offset": Field(_ANGLE, "azimuth target relative to initial"),
    },
    "disturbance": {
        "drop_rate": Field("curvature", "alpha in V_dr = alpha sin(inc), e.g. \"1 deg/100ft\""),
        "turn_rate": Field("curvature", "turn-rate bias V_tr, e.g. \"0.5 deg/100ft\""),
        "steps": Field("list", "formation changes [{t, drop_rate, turn_rate}, ...]"),
        "random": Field("table", "random formation {interval, drop_std, turn_std}"),
    },
    "controller": {
        "kind": Field("enum", "attitude controller", choices=sc.CONTROLLER_KINDS),
        "compensator": Field("enum", "azimuth compensator", choices=sc.COMPENSATORS),
        "kpi": Field("float", "inclination proportional gain [-]"),
        "kii": Field("rate", "inclination integral gain, e.g. \"0.01 /min\" (domain = "
                     "\"depth\": per length, e.g. \"0.07 /ft\")"),
        "kpa": Field("float", "azimuth proportional gain [-]"),
        "kia": Field("rate", "azimuth integral gain, e.g. \"0.01 /min\" (domain = "
                     "\"depth\": per length, e.g. \"0.07 /ft\")"),
        "saturate": Field("bool", "clip U_dls at K_dls"),
        "antiwindup": Field("enum", "integrator anti-windup", choices=sc.ANTIWINDUP),
        "gain_basis": Field(
            "enum", "physical gains, or gains per unit of a", choices=sc.GAIN_BASES
        ),
        "domain": Field("enum", "integrate over time or over drilled length",
                        choices=sc.DOMAINS),
        "predictor": Field("enum", "Smith predictor for the sensor delay",
                           choices=sc.PREDICTORS),
        "predictor_kdls_scale": Field("float", "model K_dls / true K_dls (> 0)"),
        "predictor_delay_scale": Field("float", "model delay / true delay (> 0)"),
    },
    "servo": {
        "ta": Field("time", "actuator lag T_a, e.g. \"0.05 s\"", unit="s"),
        "kp": Field("rate", "position-loop gain k_p, e.g. \"1 /s\"", unit="1/s"),
        "kvp": Field("float", "velocity-loop proportional gain k_vp [-]"),
        "kvi": Field("rate", "velocity-loop integral gain k_vi, e.g. \"6 /s\"", unit="1/s"),
        "cycle": Field("time", "drilling cycle t_cycle, e.g. \"10 s\"", unit="s"),
        "nutate_rate": Field("angular_rate", "neutral-phase toolface rate", unit="rad/s"),
        "cycle_mode": Field("enum", "how Delta t_neutral is absorbed (eqs 11-13)",
                            choices=sc.CYCLE_MODES),
    },
    "survey": {
        "interval": Field("length", "hole between MWD survey stations, e.g. \"90 ft\" "
                                    "(default: continuous measurement)"),
        "inc_noise": Field(_ANGLE, "1-sigma inclination error of a station"),
        "azi_noise": Field(_ANGLE, "1-sigma azimuth error of a station"),
        "inc_bias": Field(_ANGLE, "constant inclination error of every station"),
        "azi_bias": Field(_ANGLE, "constant azimuth error of every station"),
    },
    "openloop": {
        "u_inc": Field("float", "constant virtual control U_inc [-] (Fig 3)"),
        "u_azi": Field("float", "constant virtual control U_azi [-] (Fig 3)"),
    },
}

#: Sections that belong to a study (design, storage, stability, criteria, tuning): the design
#: is checked by :mod:`drillctl.study.design`, ``[storage]`` and ``[stability]`` by
#: :mod:`drillctl.spec.study`, ``[criteria]`` by :mod:`drillctl.spec.criteria`, ``[tune]`` by
#: :mod:`drillctl.tune.problem`.
STUDY_SECTIONS = ("sweep", "montecarlo", "storage", "stability", "criteria", "tune")

#: The keys of the tables inside a key: ROP schedule segments, formation steps, random formation.
SUB_FIELDS = {
    "tool.rop": {"t": Field("time", "segment start"), "rop": Field("speed", "ROP from t on")},
    "disturbance.steps": {
        "t": Field("time", "time of the change"),
        "drop_rate": Field("curvature", "drop rate from t on"),
        "turn_rate": Field("curvature", "turn rate from t on"),
    },
    "disturbance.random": {
        "interval": Field("length", "depth between new draws, e.g. \"30 ft\""),
        "drop_std": Field("curvature", "std of the drop-rate draws"),
        "turn_std": Field("curvature", "std of the turn-rate draws"),
    },
}

MIN_INC_DEG = 1.0  # eq (3) has 1/sin(inc): keep away from 0 and 180 deg


def convert(raw: Any, f: Field) -> Any:
    """Convert one raw TOML value according to its field (no file/key in errors)."""
    if f.kind == "float":
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise SpecError(f"expected a number ({f.help}), got {raw!r}")
        if not math.isfinite(raw):
            raise SpecError(f"expected a finite number, got {raw!r}")
        return float(raw)
    if f.kind == "int":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise SpecError(f"expected an integer ({f.help}), got {raw!r}")
        return int(raw)
    if f.kind == "bool":
        if not isinstance(raw, bool):
            raise SpecError(f"expected true or false, got {raw!r}")
        return raw
    if f.kind == "str":
        if not isinstance(raw, str):
            raise SpecError(f"expected a string ({f.help}), got {raw!r}")
        return raw
    if f.kind == "enum":
        if raw not in f.choices:
            hint = difflib.get_close_matches(str(raw), f.choices, n=1)
            did = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SpecError(
                f"expected one of {', '.join(map(repr, f.choices))}, got {raw!r}{did}"
            )
        return raw
    return parse_quantity(raw, f.kind, f.unit)


def kind_of(dotted: str) -> str:
    """Kind of a scenario key, for design parameters (``"tool.rop"`` -> ``"speed"``).

    Raises
    ------
    SpecError
        For an unknown key (with the closest valid one), or a key that cannot be swept.
    """
    parts = dotted.split(".")
    valid = [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]
    if len(parts) == 2 and parts[0] in SCHEMA and parts[1] in SCHEMA[parts[0]]:
        f = SCHEMA[parts[0]][parts[1]]
        if parts[0] == "study" and parts[1] != "model":  # names the study, or seeds all runs
            raise SpecError(f"{dotted} belongs to the study as a whole and cannot be swept or "
                            "sampled (each run's seed derives from study.seed)")
        if f.kind in ("list", "table"):
            raise SpecError(f"{dotted} is a {f.kind} and cannot be swept or sampled")
        if f.kind == "enum":
            return "str"
        return f.kind
    if len(parts) == 3 and ".".join(parts[:2]) in SUB_FIELDS:
        sub = SUB_FIELDS[".".join(parts[:2])]
        if parts[2] in sub and parts[:2] == ["disturbance", "random"]:
            return sub[parts[2]].kind
    hint = difflib.get_close_matches(dotted, valid, n=1, cutoff=0.6)
    did = f"; did you mean {hint[0]!r}?" if hint else ""
    raise SpecError(f"unknown scenario key{did}")


def field_unit(dotted: str) -> str | None:
    """Unit a key's magnitude is stored in (servo keys in s-based units), or None."""
    parts = dotted.split(".")
    if len(parts) == 2 and parts[0] in SCHEMA:
        return SCHEMA[parts[0]].get(parts[1], Field("str", "")).unit
    return None

