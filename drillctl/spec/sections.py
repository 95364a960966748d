"""The sections of a scenario file, one reader each: ``[solver]``, ``[tool]``, ``[target]``,
``[disturbance]``, ``[controller]``, ``[servo]``, ``[survey]`` (with its error model), ``[plan]``,
the start on a plan, ``[target_zone]`` and ``[[offset_wells]]``.

Each reader takes the :class:`~drillctl.spec.source.Context` (for errors naming file, line and
key) and the ``get`` accessor of :func:`drillctl.spec.scenario.scenario_from_raw`, and returns
the typed part of the :class:`~drillctl.scenario.Scenario`.  What a key is, its default and
its bounds are its declaration's (:mod:`drillctl.parameters`): :func:`value` reads one key so,
:func:`read_part` every key of a part of the scenario; the readers add what spans keys (the
ROP schedule, targets as offsets, the automatic step, gains per controller domain, a start
on a plan).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

from .. import parameters as P
from .. import scenario as sc
from .. import stepsize
from ..errors import SpecError
from ..parameters import MIN_INC_DEG, REQUIRED, Field
from ..wellpath.offset_wells import OffsetWell
from ..wellpath.plan import STRUCTURE_KEYS, WellPlan, plan_at, plan_from_raw, reference_attitude
from ..wellpath.survey import Survey
from ..wellpath.target import TargetZone
from ..wellpath.uncertainty.propagation import ErrorModel
from .fields import SUB_FIELDS, convert
from .source import Context, unknown_error

_DECLARED: Any = object()


def checked(ctx: Context, key: str, v: Any) -> Any:
    """``v`` when it lies within the key's declared bounds (None passes: absent)."""
    return _bounded(ctx, key, P.PARAMS[key], v)


def value(ctx: Context, get: Callable, key: str, default: Any = _DECLARED) -> Any:
    """A key's value: the file's, converted, or its declared default (``default`` instead
    when given); a required key that is missing and a value out of bounds are errors."""
    p = P.PARAMS[key]
    fallback = p.default if default is _DECLARED else default
    v = get(p.section, p.name, fallback)
    if v is REQUIRED:
        raise ctx.error(key, f"missing; expected {p.help}")
    return checked(ctx, key, v)


def read_part(ctx: Context, get: Callable, part: str, section: str | None = None,
              skip: frozenset[str] = frozenset()) -> dict[str, Any]:
    """The values of every key declared on a part of the scenario (``attr`` ``part.<field>``)
    by field name: the keyword arguments of the part's dataclass.  ``section``: only the
    keys of that section; ``skip``: keys the caller reads itself."""
    out = {}
    for p in P.PARAMS.values():
        head, _, name = p.attr.partition(".")
        if (head == part and name and "." not in name and p.key not in skip
                and (section is None or p.section == section)):
            out[name] = value(ctx, get, p.key)
    return out


def read_survey(ctx: Context, raw: Mapping, get: Callable, model: str,
                controller: sc.Controller) -> Survey | None:
    """``[survey]``: stations every ``interval`` with their errors and, with
    ``[survey.error_model]``, the stations' ISCWSA error model (drawn into them with
    ``draw = true``); None without stations."""
    body = raw.get("survey")
    if body is None:
        return None
    em, draw = read_error_model(ctx, raw)
    body = {k: v for k, v in body.items() if k != "error_model"}
    if not body:  # only [survey.error_model]: the measurement stays continuous
        if draw:
            raise ctx.error("survey.error_model.draw", "draw = true draws the errors into "
                            "survey stations: give [survey] interval, e.g. interval = "
                            "\"90 ft\" (without it the measurement is continuous)")
        return None
    for key in body:  # units and kinds first (a bare number names its unit)
        get("survey", key)
    if "interval" not in body:
        given = ", ".join(f"survey.{k}" for k in body) or "an empty [survey]"
        raise ctx.error("survey.interval", f"missing; {given} needs survey stations, e.g. "
                                           "interval = \"90 ft\" (without [survey] the "
                                           "measurement is continuous)")
    vals = read_part(ctx, get, "survey", skip=_ERROR_MODEL_DRAW)
    if model not in ("lfm", "hfm"):
        raise ctx.error("survey", f"survey stations need a closed-loop model (lfm or hfm); "
                                  f"study.model = {model!r}")
    if controller.predictor != "none":
        raise ctx.error("survey", "survey stations with a Smith predictor are not "
                                  "implemented; expected controller.predictor = \"none\"")
    return Survey(**vals, error_model=em, draw_errors=draw)


_ERROR_MODEL_DRAW = frozenset({"survey.error_model.draw"})
#: The header keys of an error model (``[survey.error_model]`` but ``draw``).
_HEADER = {k: f for k, f in SUB_FIELDS["survey.error_model"].items() if k != "draw"}


def read_error_model(ctx: Context, raw: Mapping) -> tuple[ErrorModel | None, bool]:
    """``[survey.error_model]`` as its declarations read it (:mod:`drillctl.parameters`):
    the error model (None without one) and ``draw``."""
    body = raw.get("survey", {})
    if not isinstance(body, Mapping) or "error_model" not in body:
        return None, False
    vals = _table(ctx, "survey.error_model", body["error_model"])
    return error_model_of(vals), vals["draw"]


def error_model_of(vals: Mapping[str, Any]) -> ErrorModel:
    """The :class:`ErrorModel` of an error-model table's values by key name."""
    return ErrorModel(**{P.param(f"survey.error_model.{k}").attr.rsplit(".", 1)[1]: v
                         for k, v in vals.items() if k in _HEADER})


def read_target_zone(ctx: Context, get: Callable, plan: WellPlan | None) -> TargetZone:
    """``[target_zone]``: the centre as (tvd, north, east) or as the plan's position at
    ``md``, and a positive radius."""
    vals = read_part(ctx, get, "target_zone")
    names = ("tvd", "north", "east")
    given = [k for k in names if vals[f"{k}_ft"] is not None]
    if vals["md_ft"] is not None:
        if given:
            raise ctx.error(f"target_zone.{given[0]}", "give the centre as target_zone.md "
                                                       "(on the plan) or as tvd, north, "
                                                       "east, not both")
        if plan is None:
            raise ctx.error("target_zone.md", "a centre given by measured depth is the "
                                              "plan's position there: it needs [plan] (or "
                                              "give tvd, north, east)")
        _, _, pos = plan_at(plan, [vals["md_ft"]])
        centre = [float(v) for v in pos[0]]
    else:
        missing = [k for k in names if k not in given]
        if missing:
            raise ctx.error(f"target_zone.{missing[0]}",
                            "missing; the zone's centre needs tvd, north and east (lengths, "
                            "e.g. \"5000 ft\"), or md on the plan")
        centre = [vals[f"{k}_ft"] for k in names]
    return TargetZone(*centre, vals["radius_ft"], vals["md_ft"])


def read_offset_wells(ctx: Context, raw: Mapping, survey: Survey | None
                      ) -> tuple[OffsetWell, ...]:
    """``[[offset_wells]]`` (:mod:`drillctl.wellpath.offset_wells`): each entry's well path (read
    as ``[plan]`` is), name, hole diameter and error model (default: the run's)."""
    body = raw.get("offset_wells")
    if body is None:
        return ()
    if not isinstance(body, list) or not all(isinstance(e, Mapping) for e in body):
        raise ctx.error("offset_wells", "expected an array of tables [[offset_wells]], each "
                                        "with stations (or file and units) and an optional "
                                        "tie_in, name, hole_diameter, error_model")
    if survey is None or survey.error_model is None:
        raise ctx.error("offset_wells", "the separation factor needs the run's survey "
                                        "stations and their error model: give [survey] "
                                        "interval and [survey.error_model]")
    declared = P.section("offset_wells")
    accepted = STRUCTURE_KEYS + tuple(declared)
    out = []
    for i, entry in enumerate(body):
        key = f"offset_wells[{i}]"
        for k in entry:
            if k not in accepted:
                raise unknown_error(ctx, f"{key}.{k}", list(accepted), "key")
        span = ctx.source.entry_span("offset_wells", i)
        lines = ctx.source.text.splitlines()
        text = "\n".join(line if span and span[0] <= n <= span[1] else ""
                          for n, line in enumerate(lines, 1))  # its stations' lines only
        path = plan_from_raw({k: v for k, v in entry.items() if k in STRUCTURE_KEYS},
                             ctx.error, ctx.source.name, text, key=key,
                             accepted=STRUCTURE_KEYS)
        vals = {}
        for name, p in declared.items():
            v = p.default if name not in entry or p.kind == "table" else ctx.value(
                f"{key}.{name}", entry[name], p)
            vals[name] = _bounded(ctx, f"{key}.{name}", p, v)
        em = survey.error_model
        if "error_model" in entry:
            em = error_model_of(_table(ctx, f"{key}.error_model", entry["error_model"],
                                       _HEADER))
        name = vals["name"] if vals["name"] is not None else f"offset {i + 1}"
        out.append(OffsetWell(name, path, em, vals["hole_diameter"]))
    return tuple(out)


def positive(ctx: Context, key: str, value: float, *, allow_zero: bool = False) -> float:
    """``value`` when positive (``allow_zero``: non-negative): the bound of an entry of a
    list key (an ROP of the schedule)."""
    if value < 0 or (value == 0 and not allow_zero):
        raise ctx.error(key, f"expected a {'non-negative' if allow_zero else 'positive'} value")
    return value


def read_solver(ctx: Context, get: Callable, model: str, body: Mapping) -> sc.Solver:
    vals = read_part(ctx, get, "solver", skip=frozenset({"solver.step", "solver.tolerance"}))
    duration, rec = vals["duration_min"], vals["record_every_min"]
    tolerance = _tolerance(ctx, get, model, body)
    if tolerance is not None:
        if rec > duration:
            raise ctx.error("solver.record_every",
                            f"record_every ({rec:g} min) exceeds duration ({duration:g} min)")
        # step_min is chosen once the whole scenario is known (auto_step)
        return sc.AutoSolver(**{**vals, "step_min": rec}, tolerance_rad=tolerance)
    step = value(ctx, get, "solver.step")
    if step > duration:
        raise ctx.error("solver.step", f"step ({step} min) exceeds duration ({duration} min)")
    ratio = rec / step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ctx.error(
            "solver.record_every",
            f"expected a whole multiple of solver.step ({step:g} min), got {rec:g} min",
        )
    return sc.Solver(**vals, step_min=step)


def _tolerance(ctx: Context, get: Callable, model: str, body: Mapping) -> float | None:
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
    return value(ctx, get, "solver.tolerance")


def auto_step(ctx: Context, scen: sc.Scenario) -> sc.Scenario:
    """The scenario with its ``step = "auto"`` chosen (:func:`drillctl.stepsize.resolve`)."""
    try:
        return stepsize.resolve(scen)
    except ValueError as exc:
        raise ctx.error("solver.tolerance", f"{exc}; expected a looser tolerance") from None


def read_tool(ctx: Context, raw: Mapping, get: Callable) -> sc.Tool:
    kdls = value(ctx, get, "tool.kdls")
    rop_raw = raw.get("tool", {}).get("rop")
    if rop_raw is None:
        raise ctx.error("tool.rop", "missing; expected a speed, e.g. \"200 ft/hr\"")
    if isinstance(rop_raw, list):
        schedule = []
        for i, seg in enumerate(rop_raw):
            key = f"tool.rop[{i}]"
            vals = _sub_table(ctx, key, seg, SUB_FIELDS["tool.rop"], required=("t", "rop"))
            schedule.append((vals["t"], positive(ctx, key + ".rop", vals["rop"])))
        if not schedule:
            raise ctx.error("tool.rop", "empty ROP schedule")
        if schedule[0][0] != 0.0:
            raise ctx.error("tool.rop", "the ROP schedule must start at t = \"0 min\"")
        times = [t for t, _ in schedule]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ctx.error("tool.rop", "schedule times must increase strictly")
        rop_schedule = tuple(schedule)
    else:
        rop_schedule = ((0.0, value(ctx, get, "tool.rop")),)
    return sc.Tool(kdls, rop_schedule, value(ctx, get, "tool.sensor_offset"),
                   value(ctx, get, "tool.delay"), value(ctx, get, "tool.hole_diameter"))


def _sub_table(
    ctx: Context, key: str, body: Any, fields: dict[str, Field], required: tuple[str, ...]
) -> dict:
    if not isinstance(body, dict):
        raise ctx.error(key, f"expected a table {{{', '.join(fields)}}}, got {body!r}")
    out = {}
    for k, v in body.items():
        if k not in fields:
            raise unknown_error(ctx, f"{key}.{k}", list(fields), "key")
        out[k] = ctx.value(f"{key}.{k}", v, fields[k])
    for k in required:
        if k not in out:
            raise ctx.error(f"{key}.{k}", f"missing; expected {fields[k].help}")
    return out


def _table(ctx: Context, key: str, body: Any,
           fields: Mapping[str, P.Param] | None = None) -> dict:
    """A table key's declared entries (``disturbance.random``: interval, drop_std,
    turn_std) by name, with their defaults and bounds; ``fields``: the declarations to read
    it by (those of another key, e.g. an offset well's error model)."""
    fields = SUB_FIELDS[key] if fields is None else fields
    required = tuple(k for k, f in fields.items() if f.default is REQUIRED)
    vals = _sub_table(ctx, key, body, fields, required)
    return {k: _bounded(ctx, f"{key}.{k}", f, vals.get(k, f.default))
            for k, f in fields.items()}


def _bounded(ctx: Context, key: str, p: P.Param, v: Any) -> Any:
    """``v`` when within the declared bounds of ``p`` (None passes), the error naming
    ``key``."""
    if v is not None and p.bounds is not None:
        problem = p.bounds.violation(v)
        if problem is not None:
            raise ctx.error(key, problem)
    return v


def check_inclination(ctx: Context, key: str, inc_rad: float) -> None:
    """An inclination within the bounds of ``initial.inc`` (eq (3) is singular at 0 and
    180 deg), the error naming ``key``."""
    problem = P.param("initial.inc").bounds.violation(inc_rad)
    if problem is not None:
        raise ctx.error(key, problem)


def read_target(ctx: Context, raw: Mapping, get: Callable, initial: sc.Attitude) -> sc.Attitude:
    body = raw.get("target", {})
    out = {}
    for ch in ("inc", "azi"):
        if ch in body and f"{ch}_offset" in body:
            raise ctx.error(f"target.{ch}", f"give target.{ch} or target.{ch}_offset, not both")
        base = getattr(initial, f"{ch}_rad")
        out[ch] = get("target", ch, None)
        if out[ch] is None:
            out[ch] = base + value(ctx, get, f"target.{ch}_offset")
    key = "target.inc" if "inc" in body else "target.inc_offset"
    check_inclination(ctx, key, out["inc"])
    return sc.Attitude(out["inc"], out["azi"])


def read_disturbance(ctx: Context, raw: Mapping, get: Callable,
                     solver: sc.Solver) -> sc.Disturbance:
    body = raw.get("disturbance", {})
    drop = value(ctx, get, "disturbance.drop_rate")
    turn = value(ctx, get, "disturbance.turn_rate")
    steps = []
    steps_raw = body.get("steps", [])
    if not isinstance(steps_raw, list):
        raise ctx.error("disturbance.steps", "expected a list of {t, drop_rate, turn_rate} tables")
    prev_drop, prev_turn, prev_t = drop, turn, 0.0
    for i, st in enumerate(steps_raw):
        key = f"disturbance.steps[{i}]"
        vals = _sub_table(ctx, key, st, SUB_FIELDS["disturbance.steps"], required=("t",))
        if vals["t"] <= prev_t and i > 0 or vals["t"] < 0:
            raise ctx.error(key + ".t", "formation steps must be at increasing times >= 0")
        prev_drop = vals.get("drop_rate", prev_drop)
        prev_turn = vals.get("turn_rate", prev_turn)
        prev_t = vals["t"]
        steps.append(sc.FormationStep(prev_t, prev_drop, prev_turn))
    random = None
    if "random" in body:
        vals = _table(ctx, "disturbance.random", body["random"])
        random = sc.RandomFormation(vals["interval"], vals["drop_std"], vals["turn_std"])
    return sc.Disturbance(drop, turn, tuple(steps), random)


#: The integral-gain field of each controller domain (what the value's unit must be).
_INTEGRAL_GAIN = {
    "time": Field("rate", "integral gain per time for domain = \"time\""),
    "depth": Field("per_length", "integral gain per drilled length for domain = \"depth\""),
}


def _integral_gain(ctx: Context, raw: Mapping, key: str, domain: str, default: float) -> float:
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


#: The factor from a time-domain integral-gain default [1/min] to the depth domain's
#: [1/ft]: the time default over a drilled length of 1 min at 200 ft/hr (the paper's ROP),
#: i.e. 0.01 /min -> 0.003 /ft.
_DEPTH_DEFAULT_PER_FT = 0.3


def read_controller(ctx: Context, raw: Mapping, get: Callable) -> sc.Controller:
    kind = value(ctx, get, "controller.kind")
    vals = read_part(ctx, get, "controller", skip=frozenset(
        {"controller.compensator", "controller.kii", "controller.kia"}))
    vals["compensator"] = value(ctx, get, "controller.compensator",
                                sc.DEFAULT_COMPENSATOR[kind])
    domain = vals["domain"]
    depth = domain == "depth"
    for ch in ("i", "a"):
        key = f"controller.ki{ch}"
        d = P.default(key)
        gain = checked(ctx, key, _integral_gain(
            ctx, raw, key.split(".")[1], domain, d * _DEPTH_DEFAULT_PER_FT if depth else d))
        vals[f"ki{ch}_per_min"] = 0.0 if depth else gain
        vals[f"ki{ch}_per_ft"] = gain if depth else 0.0
    return sc.Controller(**vals)


def read_servo(ctx: Context, get: Callable) -> sc.Servo:
    return sc.Servo(**read_part(ctx, get, "servo"))


def read_plan(ctx: Context, raw: Mapping[str, Any]) -> WellPlan:
    body = raw.get("plan")
    if not isinstance(body, dict):
        raise ctx.error("plan", "missing a [plan] section (stations = [{md, inc, azi}, ...] "
                                "or file = \"plan.csv\")")
    if "target" in raw:
        raise ctx.error("target", "a file with [plan] takes its attitude reference from the "
                                  "plan: remove [target] (one reference)")
    declared = P.section("plan")  # the plan's settings; its stations are wellpath.plan's
    if body.get("guidance") == "position" and not ("stations" in body or "file" in body):
        raise ctx.error("plan.guidance", "guidance = \"position\" steers the bit back onto a "
                        "plan: give its plan.stations (a list of {md, inc, azi}) or plan.file")
    plan = plan_from_raw(body, ctx.error, ctx.source.name, ctx.source.text)

    def get(section: str, key: str, default: Any = None) -> Any:
        if key not in body:
            return default
        return ctx.value(f"plan.{key}", body[key], declared[key])

    plan = dataclasses.replace(plan, **read_part(ctx, get, "plan", section="plan"))
    if plan.guidance == "attitude":  # the position law's settings unused (a design may
        # sweep the guidance over a file that sets them): left at None, out of the run id
        return dataclasses.replace(plan, convergence_length_ft=None, max_intercept_rad=None)
    if plan.convergence_length_ft is None:
        raise ctx.error("plan.guidance", "guidance = \"position\" needs "
                        "plan.convergence_length, the length over which an offset from the "
                        "plan is taken back, e.g. convergence_length = \"300 ft\"")
    if plan.max_intercept_rad is None:
        plan = dataclasses.replace(plan, max_intercept_rad=math.radians(
            P.DEFAULT_MAX_INTERCEPT_DEG))
    return plan


def check_lfm_only(ctx: Context, model: str, solver: sc.Solver, plan: WellPlan | None,
                   start: sc.StartPoint) -> None:
    """What only the LFM kernel runs (position guidance, an end depth), and an end depth
    deeper than the start."""
    if plan is not None and plan.guidance == "position" and model != "lfm":
        raise ctx.error("plan.guidance", f"position guidance runs in the LFM only; expected "
                        f"guidance = \"attitude\" with study.model = {model!r}")
    until = solver.until_md_ft
    if until is None:
        return
    if model != "lfm":
        raise ctx.error("solver.until_md", f"an end depth runs in the LFM only; remove it "
                        f"with study.model = {model!r} (solver.duration ends the run)")
    if until <= start.md_ft:
        raise ctx.error("solver.until_md", f"{until:g} ft is not deeper than the start depth "
                        f"initial.md = {start.md_ft:g} ft")


def start_on_plan(ctx: Context, get: Callable, plan: WellPlan
                  ) -> tuple[sc.Attitude, sc.StartPoint]:
    """``[initial]`` with a plan: ``md`` (default: the tie-in) on the plan; ``inc``, ``azi``,
    ``tvd``, ``north``, ``east`` when given (absolute, as without a plan) start the run off
    the plan, the others are the plan's at that depth."""
    md0, md1 = plan.start_md_ft, plan.end_md_ft
    tie = md0 if math.isnan(plan.tie_md_ft) else plan.tie_md_ft
    md = value(ctx, get, "initial.md", tie)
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
        check_inclination(ctx, "initial.inc", inc)
    azi = get("initial", "azi", None)
    azi = float(azi_p[0]) if azi is None else azi
    pos = [value(ctx, get, f"initial.{k}", float(pos_p[0, j]))
           for j, k in enumerate(("tvd", "north", "east"))]
    return sc.Attitude(inc, azi), sc.StartPoint(md, *pos)


def plan_reference(plan: WellPlan, md_ft: float) -> sc.Attitude:
    """The plan's reference attitude for a bit at ``md_ft`` (bit + look-ahead)."""
    inc, azi = reference_attitude(plan, [md_ft])
    return sc.Attitude(float(inc[0]), float(azi[0]))

