"""A scenario file -> validated :class:`~drillctl.scenario.Scenario`.

:func:`load_scenario` reads a file, applies ``--set`` overrides and validates it with
:func:`scenario_from_raw`, which checks the sections and keys against
:data:`~drillctl.spec.fields.SCHEMA` and hands each section to its reader
(:mod:`drillctl.spec.sections`).  A study re-resolves its design points through
:func:`scenario_from_raw` with ``base``/``changed``, validating only the parts a point changes.
:func:`load_plan` reads a file's ``[plan]`` alone, :func:`load_plan_and_error_model` with its
``[survey.error_model]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import scenario as sc
from ..wellpath.plan import WellPlan
from ..wellpath.uncertainty.propagation import ErrorModel
from .fields import SCHEMA, STUDY_SECTIONS, WELL_SECTIONS
from .sections import (
    auto_step,
    check_lfm_only,
    plan_reference,
    read_controller,
    read_disturbance,
    read_error_model,
    read_offset_wells,
    read_part,
    read_plan,
    read_servo,
    read_solver,
    read_survey,
    read_target,
    read_target_zone,
    read_tool,
    start_on_plan,
    value,
)
from .source import Context, Source, apply_overrides, read_toml, unknown_error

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
    "target_zone": frozenset({"target_zone", "plan", "target"}),
    "offset_wells": frozenset({"offset_wells", "study", "survey", "controller"}),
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
        Accept the study sections (:data:`~drillctl.spec.fields.STUDY_SECTIONS`: the design is
        read by :mod:`drillctl.study.design`, the others by :mod:`drillctl.spec.study`).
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
    ctx = Context(source, overridden or set())

    def stale(part: str) -> bool:
        return base is None or not changed.isdisjoint(_DEPENDS[part])

    valid_sections = (list(SCHEMA) + list(WELL_SECTIONS)  # well paths: checked by wellpath
                      + (list(STUDY_SECTIONS) if allow_study_sections else []))
    for section, body in raw.items():
        if base is not None and section not in changed:
            continue
        if section not in valid_sections:
            raise unknown_error(ctx, section, valid_sections, "section")
        if section == "offset_wells":
            continue  # an array of tables: read_offset_wells
        if not isinstance(body, dict):
            raise ctx.error(section, "expected a [section] table")
        if section in SCHEMA:
            for key in body:
                if key not in SCHEMA[section]:
                    raise unknown_error(ctx, f"{section}.{key}", list(SCHEMA[section]), "key")

    def get(section: str, key: str, default: Any = None) -> Any:
        body = raw.get(section, {})
        if key not in body:
            return default
        return ctx.value(f"{section}.{key}", body[key], SCHEMA[section][key])

    if stale("study"):
        name = value(ctx, get, "study.name", Path(source.name).stem)
        model = value(ctx, get, "study.model")
        seed = value(ctx, get, "study.seed")
    else:
        name, model, seed = base.name, base.model, base.seed
    if run_seed is not None:
        seed = run_seed

    solver = read_solver(ctx, get, model, raw.get("solver", {})) if stale("solver") else base.solver
    tool = read_tool(ctx, raw, get) if stale("tool") else base.tool
    if stale("plan"):
        plan = read_plan(ctx, raw) if "plan" in raw else None
    else:
        plan = base.plan
    if stale("initial") and plan is not None:
        initial, start = start_on_plan(ctx, get, plan)
    elif stale("initial"):
        initial = sc.Attitude(**read_part(ctx, get, "initial"))
        start = sc.StartPoint(**read_part(ctx, get, "start"))
    else:
        initial, start = base.initial, base.start
    if not stale("target"):
        target = base.target
    elif plan is not None:
        target = plan_reference(plan, start.md_ft)
    else:
        target = read_target(ctx, raw, get, initial)
    disturbance = (read_disturbance(ctx, raw, get, solver) if stale("disturbance")
                   else base.disturbance)
    controller = read_controller(ctx, raw, get) if stale("controller") else base.controller
    if (model == "hfm" and controller.predictor != "none"
            and (stale("controller") or stale("study"))):
        raise ctx.error("controller.predictor", "the Smith predictors are implemented in the "
                        "LFM only; expected predictor = \"none\" with study.model = \"hfm\"")
    check_lfm_only(ctx, model, solver, plan, start)
    survey = read_survey(ctx, raw, get, model, controller) if stale("survey") else base.survey
    if stale("target_zone"):
        target_zone = read_target_zone(ctx, get, plan) if "target_zone" in raw else None
    else:
        target_zone = base.target_zone
    offsets = (read_offset_wells(ctx, raw, survey) if stale("offset_wells")
               else base.offset_wells)
    servo = read_servo(ctx, get) if stale("servo") else base.servo
    openloop = (sc.OpenLoop(**read_part(ctx, get, "openloop")) if stale("openloop")
                else base.openloop)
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
        target_zone=target_zone,
        offset_wells=offsets,
    )
    return auto_step(ctx, scen) if solver.tolerance_rad is not None else scen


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
    return read_plan(Context(source, set(overrides)), raw)


def load_plan_and_error_model(path: str | Path, overrides: Mapping[str, Any] | None = None
                              ) -> tuple[WellPlan, ErrorModel | None]:
    """:func:`load_plan` and the file's ``[survey.error_model]`` (None without one).

    Raises
    ------
    SpecError
        As :func:`load_plan`, and a bad error model (named by file, line and key).
    """
    raw, source = read_toml(path)
    overrides = dict(overrides or {})
    raw = apply_overrides(raw, overrides)
    ctx = Context(source, set(overrides))
    return read_plan(ctx, raw), read_error_model(ctx, raw)[0]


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
