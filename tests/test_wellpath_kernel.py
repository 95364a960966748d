"""Position in the kernels: measured depth, TVD, north, east integrated with the attitude.

References: the closed form of a straight hold; the ROP schedule's depth (piecewise
linear); and minimum curvature over the kernel's own recorded attitude.  Minimum curvature
takes each course between records as a circular arc; on a path whose curvature changes
along the hole its error is second order in the course length (per course ~ ds^3 |dk/ds|,
summed over L / ds courses: ~ L ds^2 |dk/ds|), so the check is made at two record spacings
and the difference must shrink by ~4x when the spacing halves, besides being small.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest

from drillctl import scenario as sc
from drillctl.packing import depth_at
from drillctl.simulate import simulate
from drillctl.wellpath import mincurve as mc

DEG = math.pi / 180.0


def _scenario(model="lfm", **kw) -> sc.Scenario:
    """Table 3 tool and QBPI gains, a 3 deg inclination and 6 deg azimuth step, 60 min."""
    v = 200.0 / 60.0
    base = sc.Scenario(
        name="pos", model=model, seed=1,
        solver=sc.Solver(duration_min=60.0, step_min=0.01, record_every_min=0.5),
        tool=sc.Tool(kdls_rad_per_ft=8 * DEG / 100, rop_schedule=((0.0, v), (20.0, 100 / 60)),
                     sensor_offset_ft=14.997),
        initial=sc.Attitude(30 * DEG, 40 * DEG),
        target=sc.Attitude(33 * DEG, 46 * DEG),
        disturbance=sc.Disturbance(1 * DEG / 100, 0.5 * DEG / 100),
        controller=sc.Controller(kpi=2.0, kpa=2.0, kii_per_min=0.05, kia_per_min=0.05),
        start=sc.StartPoint(1000.0, 950.0, -20.0, 35.0),
    )
    return dc.replace(base, **kw)


def _series(res):
    ts = res.timeseries_frame(0)
    return ts, np.column_stack([ts.tvd_ft, ts.north_ft, ts.east_ft])


def test_straight_hold_is_a_straight_line():
    # no error, no formation: the LFM's controls stay 0 and its attitude constant (the HFM's
    # toolface keeps turning in the neutral phase: its hold wiggles, checked below)
    s = _scenario("lfm", target=sc.Attitude(30 * DEG, 40 * DEG),
                  disturbance=sc.Disturbance(0.0, 0.0),
                  solver=sc.Solver(duration_min=30.0, step_min=0.01, record_every_min=0.5))
    ts, pos = _series(simulate(s))
    assert np.ptp(ts.inc_rad) == 0.0 and np.ptp(ts.azi_rad) == 0.0
    md = np.array([depth_at(s, t) for t in ts.t_min])
    np.testing.assert_allclose(ts.md_ft, 1000.0 + md, rtol=1e-13)
    t = mc.direction(30 * DEG, 40 * DEG)
    np.testing.assert_allclose(pos, np.array([950.0, -20.0, 35.0]) + md[:, None] * t,
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", ["lfm", "hfm"])
def test_md_follows_the_rop_schedule(model):
    # MD is the ROP schedule's exact integral (LFM), or its sum over the HFM's chunks (which
    # end at every ROP change): equal to the schedule's depth to rounding (1e-11 relative:
    # sums of ~4,000 chunk increments)
    s = _scenario(model)
    ts, _ = _series(simulate(s))
    md = np.array([depth_at(s, t) for t in ts.t_min])
    np.testing.assert_allclose(ts.md_ft, 1000.0 + md, rtol=1e-11)


def _mincurve_gap(s):
    ts, pos = _series(simulate(s))
    assert ts.inc_rad.iloc[-1] - ts.inc_rad.iloc[0] > 0.5 * DEG  # the path does curve
    ref, _ = mc.positions(ts.md_ft, ts.inc_rad, ts.azi_rad, start=pos[0])
    return np.max(np.linalg.norm(pos - ref, axis=1))


def test_lfm_positions_agree_with_minimum_curvature_of_its_records():
    # records every 0.5 min (1.7 ft at 200 ft/hr) and every 0.25 min; curvature <= K_dls
    # = 1.4e-3 rad/ft changing over tens of feet: L ds^2 |dk/ds| ~ 150 * 2.8 * 1e-4 ~ 4e-2
    # ft is a generous bound; RK4's own error (h^4) is far below it
    s = _scenario()
    coarse = _mincurve_gap(s)
    fine = _mincurve_gap(dc.replace(s, solver=dc.replace(s.solver, record_every_min=0.25)))
    assert coarse < 1e-3
    assert 3.0 < coarse / fine < 5.0  # second order in the record spacing


def test_hfm_positions_agree_with_minimum_curvature_of_its_records():
    # within each drilling cycle the HFM's attitude stands still in the neutral phase (the
    # toolface spins) and turns in the bias phase, so the hole's mean direction over a
    # course differs from the uniform turn that minimum curvature assumes between records,
    # by at most half the turn of one cycle, K_dls V t_cycle / 2; over the drilled length
    # that bounds the gap (the midpoint rule's own error per <= 1 s chunk is ~1e-12 ft)
    s = _scenario("hfm", solver=sc.Solver(duration_min=20.0, step_min=0.01,
                                          record_every_min=0.5, servo_step_s=1e-3))
    ts, pos = _series(simulate(s))
    ref, _ = mc.positions(ts.md_ft, ts.inc_rad, ts.azi_rad, start=pos[0])
    gap = np.linalg.norm(pos - ref, axis=1)
    v = s.tool.rop_schedule[0][1]
    bound = s.tool.kdls_rad_per_ft * v * s.servo.cycle_s / 60.0 / 2.0 * (ts.md_ft - 1000.0)
    assert np.all(gap <= bound)
    assert ts.md_ft.iloc[-1] - 1000.0 == pytest.approx(v * 20.0, rel=1e-11)


def test_rop_change_inside_a_step_keeps_the_hole_straight():
    # a segment change at t = 10.005 min, half-way through a 0.01 min step: the position
    # uses the step's mean ROP, so a straight hold stays exactly on its line
    s = _scenario("lfm", target=sc.Attitude(30 * DEG, 40 * DEG),
                  disturbance=sc.Disturbance(0.0, 0.0),
                  tool=sc.Tool(kdls_rad_per_ft=8 * DEG / 100,
                               rop_schedule=((0.0, 200 / 60), (10.005, 90 / 60)),
                               sensor_offset_ft=14.997),
                  solver=sc.Solver(duration_min=20.0, step_min=0.01, record_every_min=0.5))
    ts, pos = _series(simulate(s))
    md = np.array([depth_at(s, t) for t in ts.t_min])
    np.testing.assert_allclose(ts.md_ft, 1000.0 + md, rtol=1e-13)
    t = mc.direction(30 * DEG, 40 * DEG)
    np.testing.assert_allclose(pos, np.array([950.0, -20.0, 35.0]) + md[:, None] * t,
                               rtol=0, atol=1e-9)


def test_fast_azimuth_turn_near_vertical_takes_the_exact_path():
    # at 2 deg inclination the azimuth turns at V K_dls U / sin(inc): with a 0.1 min step
    # its stage increments exceed the position series' range (D_POS), so the position is
    # redone with exact sin/cos; it must still agree with minimum curvature of the records
    # (a wrong restore or a doubled increment would be off by feet).  The path is twisted:
    # curvature ~K_dls in a plane that turns with the azimuth (torsion tau <= dazi/ds), and
    # minimum curvature's planar arcs then err by ~ k tau ds^3 / 12 per course, summed:
    # ~ K_dls tau ds^2 L / 12 = 1.6e-5 ft here; 5e-5 ft leaves a factor 3
    from drillctl.kernels.lfm_simd import D_POS

    s = _scenario("lfm", initial=sc.Attitude(2 * DEG, 40 * DEG),
                  target=sc.Attitude(2.5 * DEG, 80 * DEG),
                  controller=sc.Controller(kind="pi", compensator="none", kpi=5.0, kpa=5.0,
                                           kii_per_min=0.0, kia_per_min=0.0, saturate=True),
                  solver=sc.Solver(duration_min=10.0, step_min=0.1, record_every_min=0.1))
    ts, pos = _series(simulate(s))
    assert np.max(np.abs(np.diff(ts.azi_rad))) > D_POS  # the exact path was needed
    ref, _ = mc.positions(ts.md_ft, ts.inc_rad, ts.azi_rad, start=pos[0])
    assert np.max(np.linalg.norm(pos - ref, axis=1)) < 5e-5
