"""The sections of a scenario file, one reader each: ``[solver]``, ``[tool]``, ``[target]``,
``[disturbance]``, ``[controller]``, ``[servo]``, ``[survey]``, ``[plan]`` and the start on a plan.

Each reader takes the :class:`~drillctl.spec.source.Context` (for errors naming file, line and
key) and the ``get``/``require`` accessors of :func:`drillctl.spec.scenario.scenario_from_raw`,
checks ranges and combinations, and returns the typed part of the
:class:`~drillctl.scenario.Scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from .. import scenario as sc
from .. import stepsize
from ..errors import SpecError
from ..wellpath.plan import WellPlan, plan_at, plan_from_raw, reference_attitude
from ..wellpath.survey import Survey
from ..wellpath.uncertainty.header import error_model_from_raw
from ..wellpath.uncertainty.propagation import ErrorModel
from .fields import MIN_INC_DEG, SUB_FIELDS, Field, convert
from .source import Context, unknown_error


def read_survey(ctx: Context, raw: Mapping, get: Callable, model: str,
                controller: sc.Controller) -> Survey | None:
    """``[survey]``: stations every ``interval`` with their errors; None without one."""
    body = raw.get("survey")
    if body is None:
        return None
    read_error_model(ctx, raw)  # validated; the kernels do not draw it yet
    body = {k: v for k, v in body.items() if k != "error_model"}
    if not body:
        return None  # only [survey.error_model]: the measurement stays continuous
    for key in body:  # units and kinds first (a bare number names its unit)
        get("survey", key)
    if "interval" not in body:
        given = ", ".join(f"survey.{k}" for k in body) or "an empty [survey]"
        raise ctx.error("survey.interval", f"missing; {given} needs survey stations, e.g. "
                                           "interval = \"90 ft\" (without [survey] the "
                                           "measurement is continuous)")
    interval = positive(ctx, "survey.interval", get("survey", "interval"))
    vals = {k: positive(ctx, f"survey.{k}", get("survey", k, 0.0), allow_zero=True)
            for k in ("inc_noise", "azi_noise")}
    if model not in ("lfm", "hfm"):
        raise ctx.error("survey", f"survey stations need a closed-loop model (lfm or hfm); "
                                  f"study.model = {model!r}")
    if controller.predictor != "none":
        raise ctx.error("survey", "survey stations with a Smith predictor are not "
                                  "implemented; expected controller.predictor = \"none\"")
    return Survey(interval, vals["inc_noise"], vals["azi_noise"],
                  get("survey", "inc_bias", 0.0), get("survey", "azi_bias", 0.0))


def read_error_model(ctx: Context, raw: Mapping) -> ErrorModel | None:
    """``[survey.error_model]`` (:mod:`drillctl.wellpath.uncertainty.header`); None without
    one."""
    body = raw.get("survey", {})
    if not isinstance(body, Mapping) or "error_model" not in body:
        return None
    return error_model_from_raw(body["error_model"], ctx.error)


def positive(ctx: Context, key: str, value: float, *, allow_zero: bool = False) -> float:
    if value < 0 or (value == 0 and not allow_zero):
        raise ctx.error(key, f"expected a {'non-negative' if allow_zero else 'positive'} value")
    return value


def read_solver(ctx: Context, get: Callable, model: str, body: Mapping) -> sc.Solver:
    d = sc.Solver()
    duration = positive(ctx, "solver.duration", get("solver", "duration", d.duration_min))
    tolerance = _tolerance(ctx, get, model, body)
    if tolerance is not None:
        rec = positive(ctx, "solver.record_every",
                       get("solver", "record_every", d.record_every_min))
        if rec > duration:
            raise ctx.error("solver.record_every",
                            f"record_every ({rec:g} min) exceeds duration ({duration:g} min)")
        bound = positive(ctx, "solver.error_bound",
                         get("solver", "error_bound", d.error_bound_rad))
        servo_step = positive(ctx, "solver.servo_step",
                              get("solver", "servo_step", d.servo_step_s))
        # step_min is chosen once the whole scenario is known (auto_step)
        return sc.AutoSolver(duration, rec, rec, bound, servo_step, tolerance)
    step = positive(ctx, "solver.step", get("solver", "step", d.step_min))
    if step > duration:
        raise ctx.error("solver.step", f"step ({step} min) exceeds duration ({duration} min)")
    rec = positive(ctx, "solver.record_every", get("solver", "record_every", d.record_every_min))
    ratio = rec / step
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise ctx.error(
            "solver.record_every",
            f"expected a whole multiple of solver.step ({step:g} min), got {rec:g} min",
        )
    bound = positive(ctx, "solver.error_bound", get("solver", "error_bound", d.error_bound_rad))
    servo_step = positive(ctx, "solver.servo_step", get("solver", "servo_step", d.servo_step_s))
    return sc.Solver(duration, step, rec, bound, servo_step)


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
    tol = get("solver", "tolerance")
    if not stepsize.TOL_MIN_RAD <= tol <= stepsize.TOL_MAX_RAD:
        raise ctx.error("solver.tolerance", f"expected an angle between "
                        f"{stepsize.TOL_MIN_RAD:g} rad and {stepsize.TOL_MAX_RAD:g} rad, got "
                        f"{tol:g} rad")
    return tol


def auto_step(ctx: Context, scen: sc.Scenario) -> sc.Scenario:
    """The scenario with its ``step = "auto"`` chosen (:func:`drillctl.stepsize.resolve`)."""
    try:
        return stepsize.resolve(scen)
    except ValueError as exc:
        raise ctx.error("solver.tolerance", f"{exc}; expected a looser tolerance") from None


def read_tool(ctx: Context, raw: Mapping, require: Callable, get: Callable) -> sc.Tool:
    kdls = positive(ctx, "tool.kdls", require("tool", "kdls"))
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
        rop = positive(ctx, "tool.rop", get("tool", "rop"))
        rop_schedule = ((0.0, rop),)
    offset = positive(
        ctx, "tool.sensor_offset", get("tool", "sensor_offset", 0.0), allow_zero=True
    )
    delay = get("tool", "delay", None)
    if delay is not None:
        positive(ctx, "tool.delay", delay, allow_zero=True)
    return sc.Tool(kdls, rop_schedule, offset, delay)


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


def check_inclination(ctx: Context, key: str, inc_rad: float) -> None:
    lo, hi = math.radians(MIN_INC_DEG), math.radians(180.0 - MIN_INC_DEG)
    if not lo <= inc_rad <= hi:
        raise ctx.error(
            key,
            f"inclination {math.degrees(inc_rad):.4g} deg is outside [{MIN_INC_DEG:g}, "
            f"{180 - MIN_INC_DEG:g}] deg: eq (3) has 1/sin(inc), singular at 0 and 180 deg",
        )


def read_target(ctx: Context, raw: Mapping, get: Callable, initial: sc.Attitude) -> sc.Attitude:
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
    check_inclination(ctx, key, out["inc"])
    return sc.Attitude(out["inc"], out["azi"])


def read_disturbance(ctx: Context, raw: Mapping, get: Callable,
                     solver: sc.Solver) -> sc.Disturbance:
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
        vals = _sub_table(ctx, key, st, SUB_FIELDS["disturbance.steps"], required=("t",))
        if vals["t"] <= prev_t and i > 0 or vals["t"] < 0:
            raise ctx.error(key + ".t", "formation steps must be at increasing times >= 0")
        prev_drop = vals.get("drop_rate", prev_drop)
        prev_turn = vals.get("turn_rate", prev_turn)
        prev_t = vals["t"]
        steps.append(sc.FormationStep(prev_t, prev_drop, prev_turn))
    random = None
    if "random" in body:
        vals = _sub_table(
            ctx, "disturbance.random", body["random"], SUB_FIELDS["disturbance.random"],
            required=("interval",),
        )
        positive(ctx, "disturbance.random.interval", vals["interval"])
        for k in ("drop_std", "turn_std"):
            positive(ctx, f"disturbance.random.{k}", vals.get(k, 0.0), allow_zero=True)
        random = sc.RandomFormation(
            vals["interval"], vals.get("drop_std", 0.0), vals.get("turn_std", 0.0)
        )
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


def read_controller(ctx: Context, raw: Mapping, get: Callable) -> sc.Controller:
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


def read_servo(ctx: Context, get: Callable) -> sc.Servo:
    d = sc.Servo()
    vals = {}
    for key, default in (("ta", d.ta_s), ("kp", d.kp_per_s), ("kvp", d.kvp), ("kvi", d.kvi_per_s),
                         ("cycle", d.cycle_s), ("nutate_rate", d.nutate_rate_rad_per_s)):
        vals[key] = positive(ctx, f"servo.{key}", get("servo", key, default))
    return sc.Servo(
        vals["ta"], vals["kp"], vals["kvp"], vals["kvi"], vals["cycle"], vals["nutate_rate"],
        get("servo", "cycle_mode", d.cycle_mode),
    )


def read_plan(ctx: Context, raw: Mapping[str, Any]) -> WellPlan:
    body = raw.get("plan")
    if not isinstance(body, dict):
        raise ctx.error("plan", "missing a [plan] section (stations = [{md, inc, azi}, ...] "
                                "or file = \"plan.csv\")")
    if "target" in raw:
        raise ctx.error("target", "a file with [plan] takes its attitude reference from the "
                                  "plan: remove [target] (one reference)")
    return plan_from_raw(body, ctx.error, ctx.source.name, ctx.source.text)


def start_on_plan(ctx: Context, get: Callable, plan: WellPlan
                  ) -> tuple[sc.Attitude, sc.StartPoint]:
    """``[initial]`` with a plan: ``md`` (default: the tie-in) on the plan; ``inc``, ``azi``,
    ``tvd``, ``north``, ``east`` when given (absolute, as without a plan) start the run off
    the plan, the others are the plan's at that depth."""
    md0, md1 = plan.start_md_ft, plan.end_md_ft
    tie = md0 if math.isnan(plan.tie_md_ft) else plan.tie_md_ft
    md = positive(ctx, "initial.md", get("initial", "md", tie), allow_zero=True)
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
    pos = [get("initial", k, float(pos_p[0, j])) for j, k in enumerate(("tvd", "north", "east"))]
    return sc.Attitude(inc, azi), sc.StartPoint(md, *pos)


def plan_reference(plan: WellPlan, md_ft: float) -> sc.Attitude:
    """The plan's reference attitude for a bit at ``md_ft`` (bit + look-ahead)."""
    inc, azi = reference_attitude(plan, [md_ft])
    return sc.Attitude(float(inc[0]), float(azi[0]))

