"""TOML scenario and study files -> validated :class:`~drillctl.scenario.Scenario`.

The only place where user input is checked: units are resolved (pint, via
:mod:`drillctl.units`), names and ranges validated, and every problem becomes one
:class:`~drillctl.errors.SpecError` naming the file, the dotted key, the line when it
can be found, and what was expected (with the closest valid key for a typo).

The contract of a file (keys, kinds, defaults) is :data:`SCHEMA`.  ``--set section.key=VALUE``
overrides are applied to the raw TOML before validation, so they are checked the same way.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import scenario as sc
from . import stepsize
from .errors import SpecError
from .units import parse_quantity
from .wellpath.plan import WellPlan, plan_at, plan_from_raw, reference_attitude
from .wellpath.survey import Survey

# --------------------------------------------------------------------------------------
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

#: Sections that belong to a study (design, storage, stability), checked elsewhere.
STUDY_SECTIONS = ("sweep", "montecarlo", "storage", "stability")

_SUB_FIELDS = {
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


# --------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class Source:
    """A file's text and name, to locate keys for error messages."""

    name: str
    text: str

    def line_of(self, dotted: str) -> int | None:
        """Best-effort 1-based line of a dotted key in the TOML text."""
        parts = dotted.split(".")
        lines = self.text.splitlines()
        leaf = re.escape(parts[-1])
        section = None
        for i, line in enumerate(lines, 1):
            stripped = line.strip()
            m = re.match(r"^\[+\s*([^\]]+?)\s*\]+", stripped)
            if m:
                section = m.group(1)
                if section == dotted:
                    return i
                continue
            m = re.match(r"^([A-Za-z0-9_.\"' -]+?)\s*=", stripped)
            if not m:
                continue
            key = m.group(1).replace('"', "").replace("'", "").replace(" ", "")
            full = f"{section}.{key}" if section else key
            if full == dotted or (re.fullmatch(leaf, key) and section == ".".join(parts[:-1])):
                return i
        return None


def read_toml(path: str | Path) -> tuple[dict, Source]:
    """Read a TOML file; syntax errors become :class:`SpecError` with the line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError("no such file", file=str(p)) from None
    except OSError as exc:
        raise SpecError(f"cannot read file ({exc.strerror})", file=str(p)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise SpecError(
            f"not valid TOML: {exc}", file=str(p), line=int(m.group(1)) if m else None
        ) from None
    return raw, Source(str(p), text)


def parse_set_value(text: str) -> Any:
    """Read a ``--set`` VALUE as a TOML value, or as a string when it isn't one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def apply_overrides(raw: dict, overrides: Mapping[str, Any]) -> dict:
    """Return ``raw`` with dotted-key overrides set (values already parsed).

    ``raw`` itself is not modified: the tables on the path of each override are copied, the
    others are shared with ``raw`` (a study applies every design point to the same file).
    """
    out = dict(raw)
    copied: set[tuple[str, ...]] = set()
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if len(parts) < 2 or not all(parts):
            raise SpecError(
                "expected section.key=VALUE, e.g. --set \"tool.rop=150 ft/hr\"",
                file="--set",
                key=dotted,
            )
        node = out
        for depth, part in enumerate(parts[:-1], start=1):
            nxt = node.get(part, {})
            if not isinstance(nxt, dict):
                raise SpecError(f"{part!r} is a value, not a section", file="--set", key=dotted)
            path = tuple(parts[:depth])
            if path not in copied:  # copy-on-write: raw's own tables stay as they are
                nxt = node[part] = dict(nxt)
                copied.add(path)
            node = nxt
        node[parts[-1]] = value
    return out


def parse_set_options(items: list[str] | None) -> dict[str, Any]:
    """Parse ``--set`` strings ``section.key=VALUE`` into a dict of dotted keys."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SpecError(
                f"expected section.key=VALUE, got {item!r}", file="--set", key=item.strip()
            )
        key, value = item.split("=", 1)
        out[key.strip()] = parse_set_value(value)
    return out


# --------------------------------------------------------------------------------------
# Validation helpers


class _Ctx:
    """Carries the source for error messages and reads typed values from a section."""

    def __init__(self, source: Source, overridden: set[str]):
        self.source = source
        self.overridden = overridden

    def error(self, key: str, message: str) -> SpecError:
        # a key, or a section that exists only because --set created it
        line = self.source.line_of(key)
        if key in self.overridden or (
            line is None and any(o.startswith(key + ".") for o in self.overridden)
        ):
            return SpecError(message, file="--set", key=key)
        return SpecError(message, file=self.source.name, key=key, line=line)

    def value(self, key: str, raw: Any, f: Field) -> Any:
        try:
            return convert(raw, f)
        except SpecError as exc:
            raise self.error(key, exc.message) from None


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


def _unknown(ctx: _Ctx, key: str, valid: list[str], what: str) -> SpecError:
    leaf = key.rsplit(".", 1)[-1]
    hint = difflib.get_close_matches(leaf, valid, n=1, cutoff=0.5)
    did = f"; did you mean {hint[0]!r}?" if hint else ""
    return ctx.error(key, f"unknown {what}{did} (valid: {', '.join(valid)})")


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
    if len(parts) == 3 and ".".join(parts[:2]) in _SUB_FIELDS:
        sub = _SUB_FIELDS[".".join(parts[:2])]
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


# --------------------------------------------------------------------------------------
# Scenario


#: The sections each part of a :class:`Scenario` is read from (the solver needs the model,
#: the disturbance the solver, the target the initial attitude).
_DEPENDS: dict[str, frozenset[str]] = {
    "study": frozenset({"study"}),
    "solver": frozenset({"study", "solver"}),
    "tool": frozenset({"tool"}),
    "initial": frozenset({"initial", "plan", "target"}),
    "target": frozenset({"initial", "target", "plan"}),
    "disturbance": frozenset({"study", "solver", "disturbance"}),
    "controller": frozenset({"controller"}),
    "servo": frozenset({"servo"}),
    "openloop": frozenset({"openloop"}),
    "plan": frozenset({"plan", "target"}),
    "survey": frozenset({"study", "survey", "controller"}),
}


def scenario_from_raw(
    raw: Mapping[str, Any],
    source: Source,
    *,
    overridden: set[str] | None = None,
    allow_study_sections: bool = True,
    base: sc.Scenario | None = None,
    changed: frozenset[str] = frozenset(),
    run_seed: int | None = None,
) -> sc.Scenario:
    """Validate a raw TOML mapping into a :class:`Scenario`.

    Parameters
    ----------
    raw : mapping
        Parsed TOML (overrides already applied).
    source : Source
        For error messages.
    overridden : set of str, optional
        Dotted keys that came from ``--set`` (errors name ``--set`` instead of the file).
    allow_study_sections : bool
        Accept ``[sweep]``, ``[montecarlo]``, ``[storage]``, ``[stability]`` (checked elsewhere).
    base : Scenario, optional
        The scenario this function returned for a ``raw`` that differs from this one only in
        the sections named in ``changed``.  Only those sections, and the parts that depend on
        them (:data:`_DEPENDS`), are validated again; the other parts are taken from
        ``base``.  A study resolves thousands of design points that each change one or two
        keys of the same file this way.
    changed : frozenset of str
        Sections of ``raw`` that differ from the raw ``base`` was built from (with ``base``).
    run_seed : int, optional
        The run's seed in place of ``study.seed`` (a design point's own seed).
    """
    ctx = _Ctx(source, overridden or set())

    def stale(part: str) -> bool:
        return base is None or not changed.isdisjoint(_DEPENDS[part])

    valid_sections = (list(SCHEMA) + ["plan"]  # [plan]: checked by wellpath.plan
                      + (list(STUDY_SECTIONS) if allow_study_sections else []))
    for section, body in raw.items():
        if base is not None and section not in changed:
            continue
        if section not in valid_sections:
            raise _unknown(ctx, section, valid_sections, "section")
        if not isinstance(body, dict):
            raise ctx.error(section, "expected a [section] table")
        if section in SCHEMA:
            for key in body:
                if key not in SCHEMA[section]:
                    raise _unknown(ctx, f"{section}.{key}", list(SCHEMA[section]), "key")

    def get(section: str, key: str, default: Any = None) -> Any:
        body = raw.get(section, {})
        if key not in body:
            return default
        return ctx.value(f"{section}.{key}", body[key], SCHEMA[section][key])

    def require(section: str, key: str) -> Any:
        body = raw.get(section, {})
        if key not in body:
            f = SCHEMA[section][key]
            raise ctx.error(f"{section}.{key}", f"missing; expected {f.help}")
        return get(section, key)

    if stale("study"):
        name = get("study", "name", Path(source.name).stem)
        model = get("study", "model", "lfm")
        seed = get("study", "seed", 0)
        if seed < 0:
            raise ctx.error("study.seed", f"expected a non-negative integer, got {seed}")
    else:
        name, model, seed = base.name, base.model, base.seed
    if run_seed is not None:
        seed = run_seed

    solver = _solver(ctx, get, model, raw.get("solver", {})) if stale("solver") else base.solver
    tool = _tool(ctx, raw, require, get) if stale("tool") else base.tool
    if stale("plan"):
        plan = _plan(ctx, raw) if "plan" in raw else None
    else:
        plan = base.plan
    if stale("initial") and plan is not None:
        initial, start = _start_on_plan(ctx, get, plan)
    elif stale("initial"):
        initial = sc.Attitude(require("initial", "inc"), require("initial", "azi"))
        _check_inclination(ctx, "initial.inc", initial.inc_rad)
        start = sc.StartPoint(
            _positive(ctx, "initial.md", get("initial", "md", 0.0), allow_zero=True),
            get("initial", "tvd", 0.0), get("initial", "north", 0.0), get("initial", "east", 0.0))
    else:
        initial, start = base.initial, base.start
    if not stale("target"):
        target = base.target
    elif plan is not None:
        target = _plan_reference(plan, start.md_ft)
    else:
        target = _target(ctx, raw, get, initial)
    disturbance = (_disturbance(ctx, raw, get, solver) if stale("disturbance")
                   else base.disturbance)
    controller = _controller(ctx, raw, get) if stale("controller") else base.controller
    if (model == "hfm" and controller.predictor != "none"
            and (stale("controller") or stale("study"))):
        raise ctx.error("controller.predictor", "the Smith predictors are implemented in the "
                        "LFM only; expected predictor = \"none\" with study.model = \"hfm\"")
    survey = _survey(ctx, raw, get, model, controller) if stale("survey") else base.survey
    servo = _servo(ctx, get) if stale("servo") else base.servo
    openloop = (sc.OpenLoop(get("openloop", "u_inc", 0.5), get("openloop", "u_azi", 0.5))
                if stale("openloop") else base.openloop)
    scen = sc.Scenario(
        name=name,
        model=model,
        seed=seed,
        solver=solver,
        tool=tool,
        initial=initial,
        target=target,
        disturbance=disturbance,
        controller=controller,
        servo=servo,
        openloop=openloop,
        start=start,
        plan=plan,
        survey=survey,
    )
    return _auto_step(ctx, scen) if solver.tolerance_rad is not None else scen


def _survey(ctx: _Ctx, raw: Mapping, get: Callable, model: str,
            controller: sc.Controller) -> Survey | None:
    """``[survey]``: stations every ``interval`` with their errors; None without one."""
    body = raw.get("survey")
    if body is None:
        return None
    for key in body:  # units and kinds first (a bare number names its unit)
        get("survey", key)
    if "interval" not in body:
        given = ", ".join(f"survey.{k}" for k in body) or "an empty [survey]"
        raise ctx.error("survey.interval", f"missing; {given} needs survey stations, e.g. "
                                           "interval = \"90 ft\" (without [survey] the "
                                           "measurement is continuous)")
    interval = _positive(ctx, "survey.interval", get("survey", "interval"))
    vals = {k: _positive(ctx, f"survey.{k}", get("survey", k, 0.0), allow_zero=True)
            for k in ("inc_noise", "azi_noise")}
    if model not in ("lfm", "hfm"):
        raise ctx.error("survey", f"survey stations need a closed-loop model (lfm or hfm); "
                                  f"study.model = {model!r}")
    if controller.predictor != "none":
        raise ctx.error("survey", "survey stations with a Smith predictor are not "
                                  "implemented; expected controller.predictor = \"none\"")
    return Survey(interval, vals["inc_noise"], vals["azi_noise"],
                  get("survey", "inc_bias", 0.0), get("survey", "azi_bias", 0.0))


def _positive(ctx: _Ctx, key: str, value: float, *, allow_zero: bool = False) -> float:
    if value < 0 or (value == 0 and not allow_zero):
        raise ctx.error(key, f"expected a {'non-negative' if allow_zero else 'positive'} value")
    return value


def _solver(ctx: _Ctx, get: Callable, model: str, body: Mapping) -> sc.Solver:
    d = sc.Solver()
    duration = _positive(ctx, "solver.duration", get("solver", "duration", d.duration_min))
    tolerance = _tolerance(ctx, get, model, body)
    if tolerance is not None:
        rec = _positive(ctx, "solver.record_every",
                        get("solver", "record_every", d.record_every_min))
        if rec > duration:
            raise ctx.error("solver.record_every",
                            f"record_every ({rec:g} min) exceeds duration ({duration:g} min)")
        bound = _positive(ctx, "solver.error_bound",
                          get("solver", "error_bound", d.error_bound_rad))
        servo_step = _positive(ctx, "solver.servo_step",
                               get("solver", "servo_step", d.servo_step_s))
        # step_min is chosen once the whole scenario is known (_auto_step)
        return sc.AutoSolver(duration, rec, rec, bound, servo_step, tolerance)
    step = _positive(ctx, "solver.step", get("solver", "step", d.step_min))
    if step > duration:
        raise ctx.error("solver.step", f"step ({step} min) exceeds duration ({duration} min)")
    rec = _positive(ctx, "solver.record_every", get("solver", "record_every", d.record_every_min))
    ratio = rec / step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ctx.error(
            "solver.record_every",
            f"expected a whole multiple of solver.step ({step:g} min), got {rec:g} min",
        )
    bound = _positive(ctx, "solver.error_bound", get("solver", "error_bound", d.error_bound_rad))
    servo_step = _positive(ctx, "solver.servo_step", get("solver", "servo_step", d.servo_step_s))
    return sc.Solver(duration, step, rec, bound, servo_step)


def _tolerance(ctx: _Ctx, get: Callable, model: str, body: Mapping) -> float | None:
    """The tolerance of ``step = "auto"``, None for a fixed step (checks the pair)."""
    auto = isinstance(body.get("step"), str) and body["step"].strip() == "auto"
    if not auto:
        if "tolerance" in body:
            get("solver", "tolerance")  # its unit first, then the pair
            raise ctx.error("solver.tolerance", 'a tolerance needs step = "auto" (a fixed '
                            "step is not chosen for an accuracy); remove it or set step = "
                            '"auto"')
        return None
    if model != "lfm":
        raise ctx.error("solver.step", f'step = "auto" chooses the LFM\'s RK4 step; the '
                        f"{model} model takes a fixed step (expected a time, e.g. "
                        '"0.01 min"; the HFM\'s own step is solver.servo_step)')
    if "tolerance" not in body:
        raise ctx.error("solver.step", 'step = "auto" needs solver.tolerance, the global '
                        'attitude error to stay below, e.g. tolerance = "1e-6 rad"')
    tol = get("solver", "tolerance")
    if not stepsize.TOL_MIN_RAD <= tol <= stepsize.TOL_MAX_RAD:
        raise ctx.error("solver.tolerance", f"expected an angle between "
                        f"{stepsize.TOL_MIN_RAD:g} rad and {stepsize.TOL_MAX_RAD:g} rad, got "
                        f"{tol:g} rad")
    return tol


def _auto_step(ctx: _Ctx, scen: sc.Scenario) -> sc.Scenario:
    """The scenario with its ``step = "auto"`` chosen (:func:`drillctl.stepsize.resolve`)."""
    try:
        return stepsize.resolve(scen)
    except ValueError as exc:
        raise ctx.error("solver.tolerance", f"{exc}; expected a looser tolerance") from None


def _tool(ctx: _Ctx, raw: Mapping, require: Callable, get: Callable) -> sc.Tool:
    kdls = _positive(ctx, "tool.kdls", require("tool", "kdls"))
    rop_raw = raw.get("tool", {}).get("rop")
    if rop_raw is None:
        raise ctx.error("tool.rop", "missing; expected a speed, e.g. \"200 ft/hr\"")
    if isinstance(rop_raw, list):
        schedule = []
        for i, seg in enumerate(rop_raw):
            key = f"tool.rop[{i}]"
            vals = _sub_table(ctx, key, seg, _SUB_FIELDS["tool.rop"], required=("t", "rop"))
            schedule.append((vals["t"], _positive(ctx, key + ".rop", vals["rop"])))
        if not schedule:
            raise ctx.error("tool.rop", "empty ROP schedule")
        if schedule[0][0] != 0.0:
            raise ctx.error("tool.rop", "the ROP schedule must start at t = \"0 min\"")
        times = [t for t, _ in schedule]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ctx.error("tool.rop", "schedule times must increase strictly")
        rop_schedule = tuple(schedule)
    else:
        rop = _positive(ctx, "tool.rop", get("tool", "rop"))
        rop_schedule = ((0.0, rop),)
    offset = _positive(
        ctx, "tool.sensor_offset", get("tool", "sensor_offset", 0.0), allow_zero=True
    )
    delay = get("tool", "delay", None)
    if delay is not None:
        _positive(ctx, "tool.delay", delay, allow_zero=True)
    return sc.Tool(kdls, rop_schedule, offset, delay)


def _sub_table(
    ctx: _Ctx, key: str, body: Any, fields: dict[str, Field], required: tuple[str, ...]
) -> dict:
    if not isinstance(body, dict):
        raise ctx.error(key, f"expected a table {{{', '.join(fields)}}}, got {body!r}")
    out = {}
    for k, v in body.items():
        if k not in fields:
            raise _unknown(ctx, f"{key}.{k}", list(fields), "key")
        out[k] = ctx.value(f"{key}.{k}", v, fields[k])
    for k in required:
        if k not in out:
            raise ctx.error(f"{key}.{k}", f"missing; expected {fields[k].help}")
    return out


def _check_inclination(ctx: _Ctx, key: str, inc_rad: float) -> None:
    lo, hi = math.radians(MIN_INC_DEG), math.radians(180.0 - MIN_INC_DEG)
    if not lo <= inc_rad <= hi:
        raise ctx.error(
            key,
            f"inclination {math.degrees(inc_rad):.4g} deg is outside [{MIN_INC_DEG:g}, "
            f"{180 - MIN_INC_DEG:g}] deg: eq (3) has 1/sin(inc), singular at 0 and 180 deg",
        )


def _target(ctx: _Ctx, raw: Mapping, get: Callable, initial: sc.Attitude) -> sc.Attitude:
    body = raw.get("target", {})
    out = {}
    for ch in ("inc", "azi"):
        if ch in body and f"{ch}_offset" in body:
            raise ctx.error(f"target.{ch}", f"give target.{ch} or target.{ch}_offset, not both")
        base = getattr(initial, f"{ch}_rad")
        out[ch] = get("target", ch, None)
        if out[ch] is None:
            out[ch] = base + get("target", f"{ch}_offset", 0.0)
    key = "target.inc" if "inc" in body else "target.inc_offset"
    _check_inclination(ctx, key, out["inc"])
    return sc.Attitude(out["inc"], out["azi"])


def _disturbance(ctx: _Ctx, raw: Mapping, get: Callable, solver: sc.Solver) -> sc.Disturbance:
    body = raw.get("disturbance", {})
    drop = get("disturbance", "drop_rate", 0.0)
    turn = get("disturbance", "turn_rate", 0.0)
    steps = []
    steps_raw = body.get("steps", [])
    if not isinstance(steps_raw, list):
        raise ctx.error("disturbance.steps", "expected a list of {t, drop_rate, turn_rate} tables")
    prev_drop, prev_turn, prev_t = drop, turn, 0.0
    for i, st in enumerate(steps_raw):
        key = f"disturbance.steps[{i}]"
        vals = _sub_table(ctx, key, st, _SUB_FIELDS["disturbance.steps"], required=("t",))
        if vals["t"] <= prev_t and i > 0 or vals["t"] < 0:
            raise ctx.error(key + ".t", "formation steps must be at increasing times >= 0")
        prev_drop = vals.get("drop_rate", prev_drop)
        prev_turn = vals.get("turn_rate", prev_turn)
        prev_t = vals["t"]
        steps.append(sc.FormationStep(prev_t, prev_drop, prev_turn))
    random = None
    if "random" in body:
        vals = _sub_table(
            ctx, "disturbance.random", body["random"], _SUB_FIELDS["disturbance.random"],
            required=("interval",),
        )
        _positive(ctx, "disturbance.random.interval", vals["interval"])
        for k in ("drop_std", "turn_std"):
            _positive(ctx, f"disturbance.random.{k}", vals.get(k, 0.0), allow_zero=True)
        random = sc.RandomFormation(
            vals["interval"], vals.get("drop_std", 0.0), vals.get("turn_std", 0.0)
        )
    return sc.Disturbance(drop, turn, tuple(steps), random)


#: The integral-gain field of each controller domain (what the value's unit must be).
_INTEGRAL_GAIN = {
    "time": Field("rate", "integral gain per time for domain = \"time\""),
    "depth": Field("per_length", "integral gain per drilled length for domain = \"depth\""),
}


def _integral_gain(ctx: _Ctx, raw: Mapping, key: str, domain: str, default: float) -> float:
    """An integral gain in the unit its domain needs (1/min or 1/ft), with a message that
    names the domain when the unit belongs to the other one."""
    body = raw.get("controller", {})
    if key not in body:
        return default
    try:
        return convert(body[key], _INTEGRAL_GAIN[domain])
    except SpecError as exc:
        other = "depth" if domain == "time" else "time"
        try:
            convert(body[key], _INTEGRAL_GAIN[other])
        except SpecError:
            raise ctx.error(f"controller.{key}", exc.message) from None
        unit = '"0.07 /ft" or "0.2 /m"' if domain == "depth" else '"0.01 /min"'
        raise ctx.error(
            f"controller.{key}",
            f"controller.domain = {domain!r} needs an integral gain per "
            f"{'length' if domain == 'depth' else 'time'}, e.g. {unit}; got {body[key]!r} "
            f"(a gain for domain = {other!r})") from None


def _controller(ctx: _Ctx, raw: Mapping, get: Callable) -> sc.Controller:
    d = sc.Controller()
    kind = get("controller", "kind", d.kind)
    comp = get("controller", "compensator", sc.DEFAULT_COMPENSATOR[kind])
    domain = get("controller", "domain", d.domain)
    gains = {}
    for key, default in (("kpi", d.kpi), ("kii", d.kii_per_min), ("kpa", d.kpa),
                         ("kia", d.kia_per_min)):
        if key in ("kii", "kia"):
            # depth-domain defaults: the time defaults over a drilled length of 1 min at
            # 200 ft/hr (the paper's ROP), i.e. 0.01 /min -> 0.003 /ft
            gains[key] = _integral_gain(ctx, raw, key, domain,
                                        default if domain == "time" else default * 0.3)
        else:
            gains[key] = get("controller", key, default)
        if gains[key] < 0:
            raise ctx.error(f"controller.{key}", "expected a non-negative gain")
    scales = {}
    for key in ("predictor_kdls_scale", "predictor_delay_scale"):
        scales[key] = get("controller", key, 1.0)
        if not scales[key] > 0.0:
            raise ctx.error(f"controller.{key}",
                            f"expected a positive scale (1: nominal model), got {scales[key]!r}")
    depth = domain == "depth"
    return sc.Controller(
        kind=kind,
        compensator=comp,
        kpi=gains["kpi"],
        kii_per_min=0.0 if depth else gains["kii"],
        kpa=gains["kpa"],
        kia_per_min=0.0 if depth else gains["kia"],
        saturate=get("controller", "saturate", d.saturate),
        antiwindup=get("controller", "antiwindup", d.antiwindup),
        gain_basis=get("controller", "gain_basis", d.gain_basis),
        domain=domain,
        kii_per_ft=gains["kii"] if depth else 0.0,
        kia_per_ft=gains["kia"] if depth else 0.0,
        predictor=get("controller", "predictor", d.predictor),
        predictor_kdls_scale=scales["predictor_kdls_scale"],
        predictor_delay_scale=scales["predictor_delay_scale"],
    )


def _servo(ctx: _Ctx, get: Callable) -> sc.Servo:
    d = sc.Servo()
    vals = {}
    for key, default in (("ta", d.ta_s), ("kp", d.kp_per_s), ("kvp", d.kvp), ("kvi", d.kvi_per_s),
                         ("cycle", d.cycle_s), ("nutate_rate", d.nutate_rate_rad_per_s)):
        vals[key] = _positive(ctx, f"servo.{key}", get("servo", key, default))
    return sc.Servo(
        vals["ta"], vals["kp"], vals["kvp"], vals["kvi"], vals["cycle"], vals["nutate_rate"],
        get("servo", "cycle_mode", d.cycle_mode),
    )


def _plan(ctx: _Ctx, raw: Mapping[str, Any]) -> WellPlan:
    body = raw.get("plan")
    if not isinstance(body, dict):
        raise ctx.error("plan", "missing a [plan] section (stations = [{md, inc, azi}, ...] "
                                "or file = \"plan.csv\")")
    if "target" in raw:
        raise ctx.error("target", "a file with [plan] takes its attitude reference from the "
                                  "plan: remove [target] (one reference)")
    return plan_from_raw(body, ctx.error, ctx.source.name, ctx.source.text)


def _start_on_plan(ctx: _Ctx, get: Callable, plan: WellPlan
                   ) -> tuple[sc.Attitude, sc.StartPoint]:
    """``[initial]`` with a plan: ``md`` (default: the tie-in) on the plan; ``inc``, ``azi``,
    ``tvd``, ``north``, ``east`` when given (absolute, as without a plan) start the run off
    the plan, the others are the plan's at that depth."""
    md0, md1 = plan.start_md_ft, plan.end_md_ft
    tie = md0 if math.isnan(plan.tie_md_ft) else plan.tie_md_ft
    md = _positive(ctx, "initial.md", get("initial", "md", tie), allow_zero=True)
    if not md0 <= md <= md1:
        raise ctx.error("initial.md", f"the plan does not reach the run's start depth "
                                      f"{md:.6g} ft (its stations span [{md0:.6g}, "
                                      f"{md1:.6g}] ft)")
    inc_p, azi_p, pos_p = plan_at(plan, [md])
    inc = get("initial", "inc", None)
    if inc is None:
        inc = float(inc_p[0])
        lo = math.radians(MIN_INC_DEG)
        if not lo <= inc <= math.pi - lo:
            raise ctx.error("initial.md", f"the plan's inclination at {md:.6g} ft is "
                                          f"{math.degrees(inc):.4g} deg, outside "
                                          f"[{MIN_INC_DEG:g}, {180 - MIN_INC_DEG:g}] deg "
                                          "(eq (3) has 1/sin(inc)): start deeper or give "
                                          "initial.inc")
    else:
        _check_inclination(ctx, "initial.inc", inc)
    azi = get("initial", "azi", None)
    azi = float(azi_p[0]) if azi is None else azi
    pos = [get("initial", k, float(pos_p[0, j])) for j, k in enumerate(("tvd", "north", "east"))]
    return sc.Attitude(inc, azi), sc.StartPoint(md, *pos)


def _plan_reference(plan: WellPlan, md_ft: float) -> sc.Attitude:
    """The plan's reference attitude for a bit at ``md_ft`` (bit + look-ahead)."""
    inc, azi = reference_attitude(plan, [md_ft])
    return sc.Attitude(float(inc[0]), float(azi[0]))


def load_plan(path: str | Path, overrides: Mapping[str, Any] | None = None) -> WellPlan:
    """Read a file's ``[plan]`` (with ``--set`` overrides) into a :class:`WellPlan`.

    Raises
    ------
    SpecError
        A bad plan (named by file, station or CSV line, and key), no ``[plan]``, or a
        ``[target]`` beside it.
    """
    raw, source = read_toml(path)
    overrides = dict(overrides or {})
    raw = apply_overrides(raw, overrides)
    return _plan(_Ctx(source, set(overrides)), raw)


def load_scenario(
    path: str | Path, overrides: Mapping[str, Any] | None = None
) -> tuple[sc.Scenario, dict, Source]:
    """Read, override and validate a scenario file.

    Returns
    -------
    scenario : Scenario
    raw : dict
        The raw TOML with overrides applied (designs re-resolve points from it).
    source : Source
    """
    raw, source = read_toml(path)
    overrides = dict(overrides or {})
    raw = apply_overrides(raw, overrides)
    scen = scenario_from_raw(raw, source, overridden=set(overrides))
    return scen, raw, source
