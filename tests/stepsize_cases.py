"""Scenarios of the automatic-step tests (an importable helper, not tests): ``case`` builds a
Table 3-like LFM run with ``step = "auto"``; ``EVENT_CASES`` are the runs whose events the
kernel makes exact (surveys, saturation and anti-windup, a plan, schedules and an end depth),
used by ``test_stepsize.py`` and ``benchmarks/bench_autostep.py``.
"""

from __future__ import annotations

import dataclasses
import math

from drillctl.scenario import (
    Attitude,
    AutoSolver,
    Controller,
    Disturbance,
    FormationStep,
    Scenario,
    StartPoint,
    Tool,
)
from drillctl.wellpath import plan as wp
from drillctl.wellpath.survey import Survey

KDLS = math.radians(8.0) / 100.0  # Table 3: 8 deg/100 ft [rad/ft]
DEG100 = math.radians(1.0) / 100.0  # 1 deg/100 ft [rad/ft]


def case(tol, *, inc=15.0, basis="per-a", kind="qbpi", comp=None, delay=None, offset=14.997,
         rop=((0.0, 200.0),), alpha=1.0, vtr=0.5, steps=(), random=None, sat=False,
         aw="none", dur=200.0, kp=(0.15, 0.13), ki=(0.01, 0.01), d=(0.015, 0.015)):
    comp = comp or {"pi": "none", "qbpi": "quasi-bilinear"}[kind]
    inc0 = math.radians(inc)
    return Scenario(
        name="auto", model="lfm", seed=7,
        solver=AutoSolver(dur, 1.0, 1.0, 1.0, 1e-3, tol),
        tool=Tool(KDLS, tuple((t, v / 60.0) for t, v in rop), offset, delay),
        initial=Attitude(inc0, 0.3), target=Attitude(inc0 + d[0], 0.3 + d[1]),
        disturbance=Disturbance(alpha * DEG100, vtr * DEG100, tuple(steps), random),
        controller=Controller(kind, comp, kp[0], ki[0], kp[1], ki[1], sat, aw, basis),
    )


def _with(scen: Scenario, *, survey=None, plan_md=None, domain=None, until_md=None):
    """A case with MWD surveys, a plan to follow from ``plan_md`` (started on it), the
    depth-domain integrators (gains per ft: k_ii given per min, divided by the ROP) or an
    end depth."""
    if survey is not None:
        scen = dataclasses.replace(scen, survey=survey)
    if domain == "depth":
        c, v = scen.controller, scen.tool.rop_ft_per_min
        scen = dataclasses.replace(scen, controller=dataclasses.replace(
            c, domain="depth", kii_per_ft=c.kii_per_min / v, kia_per_ft=c.kia_per_min / v,
            kii_per_min=0.0, kia_per_min=0.0))
    if plan_md is not None:
        plan = EVENT_PLAN
        inc, azi, pos = wp.plan_at(plan, [plan_md])
        r_inc, r_azi = wp.reference_attitude(plan, [plan_md])
        scen = dataclasses.replace(
            scen, plan=plan, start=StartPoint(plan_md, *map(float, pos[0])),
            initial=Attitude(float(inc[0]), float(azi[0])),
            target=Attitude(float(r_inc[0]), float(r_azi[0])))
    if until_md is not None:
        scen = dataclasses.replace(scen, solver=dataclasses.replace(scen.solver,
                                                                    until_md_ft=until_md))
    return scen


#: A build (3 deg/100 ft) then a turn and drop of the build (azimuth +20 deg over 600 ft):
#: the reference's slope jumps where the bit's depth plus the look-ahead passes a station.
EVENT_PLAN = wp.WellPlan((0.0, 1000.0, 2000.0, 2600.0, 5000.0),
                         (0.0, 0.0, 30.0 * math.pi / 180, 35.0 * math.pi / 180,
                          35.0 * math.pi / 180),
                         (1.3, 1.3, 1.3, 1.65, 1.65), look_ahead_ft=30.0)
MWD = Survey(90.0, 0.1 * math.pi / 180, 0.5 * math.pi / 180)

#: The runs whose events the kernel makes exact (layout.EVENTS): checked against
#: tests/reference_events.py (switches located by solve_ivp, the known events as piece
#: ends), at the tolerance a new user would ask for.
EVENT_CASES = {
    # MWD surveys every 90 ft at 250 ft/hr, the sensor 40 ft behind the bit, saturation
    # with conditional anti-windup: the held measurement jumps at every take (off the step
    # grid), the clip and the holds switch between stations
    "surveys-90ft-250fthr-40ft-sat-antiwindup": _with(
        case(1e-6, inc=30.0, offset=40.0, rop=((0.0, 250.0),), sat=True, aw="conditional",
             d=(0.2, -0.2), kp=(0.02, 0.02), ki=(1e-3, 1e-3), dur=300.0), survey=MWD),
    # a depth-domain QBPI following the plan (continuous measurement 15 ft behind the bit)
    "depth-domain-qbpi-plan": _with(
        case(1e-6, kp=(0.02, 0.02), ki=(0.01 / 3.0, 0.01 / 3.0), dur=150.0),
        plan_md=1300.0, domain="depth"),
    # saturated, conditional anti-windup, the Table 3 delay, a tight tolerance
    "saturated-antiwindup-1e-6": case(1e-6, inc=30.0, delay=1.3, sat=True, aw="conditional",
                                      d=(0.3, 0.3), kp=(1.0, 1.0), ki=(0.1, 0.1), dur=100.0),
    # a ROP schedule and formation steps off the grid, the run ending at an end depth
    "schedules-until-md": _with(
        case(1e-6, inc=30.0, rop=((0.0, 200.0), (37.3, 120.0)), steps=(
            FormationStep(50.3, 2.0 * DEG100, 0.5 * DEG100),)), until_md=330.0),
}


