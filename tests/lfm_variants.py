"""Scenarios that exercise every path of the LFM kernel (an importable helper, not tests).

``VARIANTS``: the Table 3 case (15 deg / 15 deg, +0.015 rad, QBPI, eq (72) delay), 40 min,
step 0.01 min, and variants of it: compensators, saturation and anti-windup, the three
delay modes (none, constant >= h, general), ROP and formation schedules, divergence, a high
inclination.  ``ALL_VARIANTS`` adds the depth-domain controller, the Smith predictors (plain,
filtered, scaled model, on the general delay path), plan following and survey stations.
Used by ``test_lfm_kernel.py`` (a run alone = the run in any batch) and
``test_lfm_identity.py`` (the kernel's results, bit for bit, against a stored set).
"""

from __future__ import annotations

import dataclasses as dc
import math

from drillctl import scenario as sc
from drillctl.wellpath import plan as wp
from drillctl.wellpath.survey import Survey

DEG = math.pi / 180.0


def table3_case() -> sc.Scenario:
    """Table 3 case (15 deg / 15 deg, +0.015 rad, QBPI, eq (72) delay), 40 min, per-a."""
    v = 200.0 / 60.0
    return sc.Scenario(
        name="t3", model="lfm", seed=1,
        solver=sc.Solver(duration_min=40.0, step_min=0.01, record_every_min=0.5),
        tool=sc.Tool(kdls_rad_per_ft=8 * DEG / 100, rop_schedule=((0.0, v),),
                     sensor_offset_ft=14.997),
        initial=sc.Attitude(15 * DEG, 15 * DEG),
        target=sc.Attitude(15 * DEG + 0.015, 15 * DEG + 0.015),
        disturbance=sc.Disturbance(1 * DEG / 100, 0.5 * DEG / 100),
        controller=sc.Controller(gain_basis="per-a"),
    )


def _ctrl(s, **kw):
    return dc.replace(s, controller=dc.replace(s.controller, **kw))


def _tool(s, **kw):
    return dc.replace(s, tool=dc.replace(s.tool, **kw))


def _variants() -> dict[str, sc.Scenario]:
    b = table3_case()
    big = dc.replace(_ctrl(b, kpi=1.5, kpa=1.3, kii_per_min=0.1, kia_per_min=0.1),
                     target=sc.Attitude(15 * DEG + 0.1, 15 * DEG + 0.1))
    return {
        "qbpi_eq72": b,
        "qbpi_physical": _ctrl(b, gain_basis="physical"),
        "pi": _ctrl(b, kind="pi", compensator="none"),
        "exact": _ctrl(b, compensator="exact"),
        "sat_aw": _ctrl(big, saturate=True, antiwindup="conditional"),
        "sat_noaw_pi": _ctrl(big, saturate=True, kind="pi", compensator="none"),
        "delay0": _tool(b, delay_min=0.0),
        "delay_fixed": _tool(b, delay_min=1.234),
        "delay_small": _tool(big, delay_min=0.004),
        "rop_schedule": _tool(b, rop_schedule=((0.0, 200 / 60), (10.0, 100 / 60),
                                               (25.0, 300 / 60))),
        "formation_steps": dc.replace(b, disturbance=dc.replace(
            b.disturbance, steps=(sc.FormationStep(10.0, 2 * DEG / 100, -1 * DEG / 100),
                                  sc.FormationStep(20.005, -1 * DEG / 100, 0.0)))),
        "diverging": _ctrl(b, kpi=40.0, kpa=40.0, kii_per_min=5.0, kia_per_min=5.0),
        "high_inc": dc.replace(b, initial=sc.Attitude(70 * DEG, 70 * DEG),
                               target=sc.Attitude(70 * DEG + 0.015, 70 * DEG + 0.015)),
    }


def _more_variants() -> dict[str, sc.Scenario]:
    b = table3_case()
    sat = VARIANTS["sat_aw"]
    three = ((0.0, 200 / 60), (10.0, 100 / 60), (25.0, 300 / 60))
    build = wp.WellPlan(md_ft=(0.0, 1000.0, 2000.0, 3000.0),
                        inc_rad=(0.0, 0.0, 30 * DEG, 30 * DEG), azi_rad=(75 * DEG,) * 4,
                        look_ahead_ft=20.0)
    inc, azi, pos = wp.plan_at(build, [1050.0])
    r_inc, r_azi = wp.reference_attitude(build, [1050.0])
    plan = dc.replace(b, initial=sc.Attitude(float(inc[0]), float(azi[0])),
                      target=sc.Attitude(float(r_inc[0]), float(r_azi[0])),
                      start=sc.StartPoint(1050.0, *map(float, pos[0])), plan=build)
    return {
        "depth_domain": _ctrl(b, domain="depth", kii_per_ft=0.003, kia_per_ft=0.003),
        "depth_domain_physical": _ctrl(b, domain="depth", gain_basis="physical",
                                       kii_per_ft=0.003, kia_per_ft=0.003),
        "smith": _ctrl(b, predictor="smith"),
        "smith_filtered": _ctrl(b, predictor="filtered-smith"),
        "smith_scaled": _ctrl(b, predictor="smith", predictor_delay_scale=0.8,
                              predictor_kdls_scale=1.1),
        "smith_rop_schedule": _tool(_ctrl(b, predictor="filtered-smith"), rop_schedule=three),
        "smith_small_delay": _tool(_ctrl(b, predictor="smith"), delay_min=0.004),
        "depth_smith_sat": _ctrl(sat, domain="depth", kii_per_ft=0.03, kia_per_ft=0.03,
                                 predictor="smith"),
        "plan": plan,
        "plan_rop_schedule": _tool(plan, rop_schedule=three),
        "survey": dc.replace(b, survey=Survey(30.0, 0.1 * DEG, 0.2 * DEG, 0.01 * DEG, 0.0)),
        "survey_plan": dc.replace(plan, survey=Survey(20.0, 0.1 * DEG, 0.2 * DEG)),
    }


VARIANTS = _variants()
ALL_VARIANTS = {**VARIANTS, **_more_variants()}
