"""Offsets from the plan (high/low, left/right) and the plan's landmarks.

References built here, apart from the code: the borehole frame as cross products (right =
down x tangent, high = right x tangent, in (TVD, north, east)), points placed at known
offsets from a straight plan and from a constant build in a vertical plane (a circle about
its centre of curvature), and the dogleg of a course from the SPE/ISCWSA minimum-curvature
formula cos(beta) = cos(i2 - i1) - sin i1 sin i2 (1 - cos(a2 - a1)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillctl.wellpath.landmarks import landmarks
from drillctl.wellpath.offsets import plan_offsets
from drillctl.wellpath.plan import WellPlan

DEG = math.pi / 180.0


def _frame(inc: float, azi: float):
    t = np.array([math.cos(inc), math.sin(inc) * math.cos(azi), math.sin(inc) * math.sin(azi)])
    down = np.array([1.0, 0.0, 0.0])
    r = np.cross(down, t)
    r /= np.linalg.norm(r)
    return t, np.cross(r, t), r


def test_offsets_from_a_straight_plan_are_the_placed_ones():
    inc, azi = 30 * DEG, 60 * DEG
    plan = WellPlan((0.0, 3000.0), (inc, inc), (azi, azi))
    t, h, r = _frame(inc, azi)
    s = np.array([100.0, 1200.0, 2900.0])
    a = np.array([12.0, -3.5, 0.0])   # high (+) / low (-)
    b = np.array([-7.0, 0.25, 40.0])  # right (+) / left (-)
    pts = s[:, None] * t + a[:, None] * h + b[:, None] * r
    got = plan_offsets(pts, plan)
    # 1e-9 ft: round-off of positions of a few thousand feet
    np.testing.assert_allclose(got["high_ft"], a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["right_ft"], b, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["plan_md_ft"], s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["distance_ft"], np.hypot(a, b), rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["along_ft"], 0.0, atol=1e-9)


def test_inside_a_build_is_the_high_side():
    """A build from vertical towards east at 3 deg/100 ft is a circle of radius R about
    (TVD 0, east R): a point delta closer to the centre than the plan is delta high."""
    dls = 3.0 * DEG / 100.0
    radius = 1.0 / dls
    plan = WellPlan((0.0, 1000.0), (0.0, 1000.0 * dls), (90 * DEG, 90 * DEG))
    theta = np.array([10.0, 20.0, 25.0]) * DEG
    delta = np.array([5.0, -8.0, 2.0])
    rho = radius - delta
    pts = np.stack([rho * np.sin(theta), np.zeros(3), radius - rho * np.cos(theta)], axis=1)
    got = plan_offsets(pts, plan)
    np.testing.assert_allclose(got["high_ft"], delta, rtol=0, atol=1e-8)
    np.testing.assert_allclose(got["right_ft"], 0.0, atol=1e-8)
    np.testing.assert_allclose(got["plan_md_ft"], radius * theta, rtol=0, atol=1e-8)


def _dogleg(i1, a1, i2, a2):
    return math.acos(math.cos(i2 - i1) - math.sin(i1) * math.sin(i2) * (1 - math.cos(a2 - a1)))


def test_landmarks_of_a_j_well_with_a_turn():
    """The shipped plan-following plan: KOP at 1500 ft, end of build at 2500 ft, a build
    and turn from 3000 to 3750 ft."""
    md = (0.0, 1500.0, 2500.0, 3000.0, 3750.0, 6000.0)
    inc = tuple(x * DEG for x in (0, 0, 35, 35, 40, 40))
    azi = tuple(x * DEG for x in (75, 75, 75, 75, 105, 105))
    got = landmarks(WellPlan(md, inc, azi))
    assert [(lm.md_ft, lm.short) for lm in got] == [
        (1500.0, "KOP"), (2500.0, "EOB"), (3000.0, "SOT"), (3750.0, "EOT")]
    assert [lm.name for lm in got] == ["KOP", "end of build", "start of build and turn",
                                      "end of build and turn"]
    assert got[0].dls_deg_per_100ft == pytest.approx(3.5, rel=1e-12)
    turn = _dogleg(inc[3], azi[3], inc[4], azi[4]) / DEG / 750.0 * 100.0
    assert got[2].dls_deg_per_100ft == pytest.approx(turn, rel=1e-9)
    assert turn == pytest.approx(2.50, abs=0.005)  # what drillctl plan prints


def test_landmarks_of_turns_drops_and_straight_plans():
    d = DEG
    turn = WellPlan((0.0, 500.0, 800.0), (40 * d, 40 * d, 40 * d), (90 * d, 90 * d, 120 * d))
    assert [(lm.md_ft, lm.name) for lm in landmarks(turn)] == [
        (500.0, "start of turn"), (800.0, "end of turn")]
    drop = WellPlan((0.0, 100.0, 700.0), (30 * d, 30 * d, 10 * d), (45 * d,) * 3)
    assert [lm.short for lm in landmarks(drop)] == ["SOD", "EOD"]
    # two courses of one build are one section; a build from the first station (not from
    # a vertical hole) is no kick-off
    build = WellPlan((0.0, 200.0, 400.0), (10 * d, 16 * d, 22 * d), (0.0,) * 3)
    assert [(lm.md_ft, lm.short) for lm in landmarks(build)] == [(0.0, "SOB"), (400.0, "EOB")]
    assert landmarks(WellPlan((0.0, 1000.0), (20 * d, 20 * d), (10 * d, 10 * d))) == []
