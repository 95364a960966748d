"""Plan distance, max DLS over a course, tortuosity: against closed forms and brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillctl.wellpath import metrics as M
from drillctl.wellpath import mincurve as mc
from drillctl.wellpath.plan import WellPlan, plan_at

RAD = math.radians


def _plan(md, inc_deg, azi_deg):
    return WellPlan(tuple(map(float, md)), tuple(RAD(x) for x in inc_deg),
                    tuple(RAD(x) for x in azi_deg))


def test_distance_to_a_straight_line():
    plan = _plan([0, 1000], [30, 30], [60, 60])
    t = np.array([math.cos(RAD(30)), math.sin(RAD(30)) * math.cos(RAD(60)),
                  math.sin(RAD(30)) * math.sin(RAD(60))])
    e = np.cross(t, [0.0, 0.0, 1.0])
    e /= np.linalg.norm(e)
    pts = np.array([400.0 * t + 25.0 * e,       # beside the line: 25 ft
                    1000.0 * t + 30.0 * t,      # 30 ft beyond the end: on its continuation
                    1300.0 * t + 20.0 * e,      # 20 ft beside the continuation
                    -40.0 * t + 30.0 * e,       # before the start: 30 ft beside it
                    700.0 * t])                 # on the line
    d, near = M.distance_to_plan(pts, plan)
    np.testing.assert_allclose(d, [25.0, 0.0, 20.0, 30.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(near, [400.0, 1030.0, 1300.0, -40.0, 700.0], atol=1e-9)


def test_plan_distance_past_the_last_station_is_to_the_straight_continuation():
    """A plan ending (3000 ft) before the bit does (about 4000 ft): the distance past its
    last station is to the straight continuation, as the attitude reference follows it.
    The bit here drills exactly that continuation 12 ft east of it (a copy of the plan
    shifted 12 ft, with stations on to 4000 ft): the shift's part across the hold, 12 ft
    sqrt(1 - (sin 35 sin 75)^2), all the way, where the distance to the last station's
    point grows to about 1000 ft."""
    plan = _plan([0, 1500, 2500, 3000], [0, 0, 35, 35], [75, 75, 75, 75])
    longer = _plan([0, 1500, 2500, 3000, 4000], [0, 0, 35, 35, 35], [75] * 5)
    md = np.arange(1800.0, 4001.0, 10.0)
    inc, azi, pos = plan_at(longer, md)
    pos = pos + np.array([0.0, 0.0, 12.0])
    out, dist = M.run_metrics(md[None], pos[None], inc[None], azi[None], [plan])
    across = 12.0 * math.sqrt(1.0 - (math.sin(RAD(35.0)) * math.sin(RAD(75.0))) ** 2)
    np.testing.assert_allclose(dist[0, md > 3100.0], across, rtol=1e-9)
    assert out["final_plan_distance_ft"][0] == pytest.approx(across, rel=1e-9)
    assert out["max_plan_distance_ft"][0] <= 12.0 + 1e-9
    end = plan_at(plan, [3000.0])[2][0]
    assert np.linalg.norm(pos[-1] - end) > 990.0  # what was reported before


def test_distance_from_the_centre_of_an_arc_is_the_radius():
    # a 90 deg build due north from vertical at 5 deg/100 ft: the arc's centre is R north
    # of the kick-off point (TVD 0), and every point of the arc is R from it
    r = 100.0 / RAD(5.0)
    plan = _plan([0, 90 * 100 / 5.0], [0, 90], [0, 0])
    d, _ = M.distance_to_plan(np.array([[0.0, r, 0.0]]), plan)
    assert d[0] == pytest.approx(r, rel=1e-12)


def _s_plan():
    # vertical, build 3.5 deg/100 ft, hold, a build-and-turn: courses of every kind
    return _plan([0, 1500, 2500, 3500, 4300, 4400],
                 [0, 0, 35, 35, 60, 60], [75, 75, 75, 75, 110, 110])


def test_distance_to_an_arc_chain_against_dense_sampling():
    plan = _s_plan()
    step = 0.01  # ft: the brute force overestimates by at most step / 2
    q = np.arange(plan.start_md_ft - 400.0, plan.end_md_ft + 400.0 + step / 2, step)
    _, _, dense = plan_at(plan, q)
    rng = np.random.default_rng(7)
    md_pts = rng.uniform(-200.0, 4600.0, 60)
    _, _, base = plan_at(plan, md_pts)
    pts = base + rng.normal(0.0, 40.0, (60, 3))
    d, near = M.distance_to_plan(pts, plan)
    brute = np.array([np.sqrt(np.min(np.sum((dense - p) ** 2, axis=1))) for p in pts])
    assert np.all(d <= brute + 1e-9)          # ours is the true minimum
    assert np.all(brute - d <= step / 2)      # and the sampled one is within half a step
    _, _, at_near = plan_at(plan, near)        # the nearest point is where it says
    np.testing.assert_allclose(np.linalg.norm(at_near - pts, axis=1), d, atol=1e-8)


def test_max_dls_of_a_constant_arc_and_of_a_short_dogleg():
    md = np.arange(0.0, 2001.0, 1.0)
    inc = RAD(10.0) + RAD(3.0) / 100.0 * md  # 3 deg/100 ft build
    azi = np.full(md.size, RAD(45.0))
    assert M.max_dls_deg_per_100ft(md, inc, azi, 100.0) == pytest.approx(3.0, rel=1e-9)
    # a 50 ft dogleg at 6 deg/100 ft between holds: over any 100 ft course at most 3 deg
    inc = np.full(md.size, RAD(20.0))
    bend = (md >= 1000.0) & (md <= 1050.0)
    inc[bend] += RAD(6.0) / 100.0 * (md[bend] - 1000.0)
    inc[md > 1050.0] = RAD(23.0)
    assert M.max_dls_deg_per_100ft(md, inc, azi, 100.0) == pytest.approx(3.0, rel=1e-9)
    assert M.max_dls_deg_per_100ft(md, inc, azi, 50.0) == pytest.approx(6.0, rel=1e-9)


def test_tortuosity_of_a_constant_arc_is_zero():
    md = np.arange(0.0, 1001.0, 5.0)
    inc = RAD(30.0) + RAD(2.5) / 100.0 * md
    azi = np.full(md.size, RAD(10.0))
    tor = M.tortuosity(md, inc, azi, course_ft=100.0)
    assert tor.unwanted_curvature_deg == pytest.approx(0.0, abs=1e-9)
    assert tor.total_curvature_deg == pytest.approx(25.0, rel=1e-10)
    assert tor.absolute_deg_per_100ft == pytest.approx(2.5, rel=1e-10)


def test_tortuosity_of_a_known_course_sequence():
    # 100 ft courses with DLS 0, 3, 3, 0, 2 deg/100 ft (builds in one plane): the DLS
    # changes by 3, 0, 3, 2 deg/100 ft, each times 100 ft: U = 8 deg; total curvature 8 deg
    dls = [0.0, 3.0, 3.0, 0.0, 2.0]
    inc_deg = np.concatenate([[10.0], 10.0 + np.cumsum(dls)])
    md = 100.0 * np.arange(inc_deg.size)
    azi = np.full(md.size, RAD(200.0))
    tor = M.tortuosity(md, np.radians(inc_deg), azi, course_ft=100.0,
                       reference_curvature_deg=4.0, resample=False)
    assert tor.unwanted_curvature_deg == pytest.approx(8.0, rel=1e-10)
    assert tor.total_curvature_deg == pytest.approx(8.0, rel=1e-10)
    assert tor.absolute_deg_per_100ft == pytest.approx(8.0 / 5.0, rel=1e-10)
    assert tor.percent_of_reference == pytest.approx(200.0, rel=1e-10)
    # the same path recorded densely and resampled at its 100 ft stations gives the same
    pos_md = np.arange(0.0, 500.0 + 1e-9, 2.5)
    pos, _ = mc.positions(md, np.radians(inc_deg), azi)
    i_d, a_d, _ = mc.interpolate(pos_md, md, np.radians(inc_deg), azi, pos)
    dense = M.tortuosity(pos_md, i_d, a_d, course_ft=100.0)
    assert dense.unwanted_curvature_deg == pytest.approx(8.0, rel=1e-9)
