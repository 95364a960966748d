"""Margins at design points (drillctl.stability.design_margins, .operating): the frozen
operating points along a run, the binding point, units, and the per-loop gains, each against
:func:`drillctl.stability.sampled.loop_margins` (or smith_margins) called on the loop by hand."""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest

from drillctl.kernels import layout as L
from drillctl.spec import load_scenario
from drillctl.stability.design_margins import (
    RUN_MARGIN_COLUMNS,
    DesignPoints,
    design_margins,
)
from drillctl.stability.operating import points_from_scenarios
from drillctl.stability.sampled import loop_margins
from drillctl.stability.smith import smith_margins
from drillctl.study.plan import load_study, point_scenarios
from drillctl.wellpath.survey import Survey

STUDIES = Path(__file__).resolve().parents[1] / "studies"
DEG = math.pi / 180.0


def _points(**kw):
    base = dict(kpi=0.15, kii=0.01, kpa=0.15, kia=0.01, kdls_rad_per_ft=8 * DEG / 100,
                rop_ft_per_min=200 / 60, inc_rad=30 * DEG, inc0_rad=30 * DEG,
                sensor_offset_ft=15.0)
    return DesignPoints.of(**{**base, **kw})


def test_time_domain_schedule_binds_at_the_smallest_critical_offset():
    """Per-a time-domain PI, ROP 300 then 100 ft/hr: each segment's loop by hand; the
    stored margin is the smallest critical sensor offset over the segments, in min at it."""
    v = np.array([5.0, 5.0 / 3.0])
    kdls = 8 * DEG / 100
    scale = 1.0 / (v[0] * kdls)
    p = _points(rop_ft_per_min=v[None, :], gain_scale=scale, compensator=L.COMP_NONE)
    m = design_margins(p)
    g = v * kdls * scale / math.sin(30 * DEG)
    tau = 15.0 / v
    each = loop_margins(g, 0.15, 0.01, delay=tau)
    d_star = each.delay_margin * v  # [ft]
    k = int(np.argmin(d_star - 15.0))
    assert m.azimuth.delay_margin_ft[0] == pytest.approx(d_star[k], rel=1e-12)
    assert m.azimuth.delay_margin_min[0] == pytest.approx(each.delay_margin[k], rel=1e-12)
    assert m.azimuth.delay_headroom_ft[0] == pytest.approx(d_star[k] - 15.0, rel=1e-12)
    assert m.azimuth.rop_ft_per_min[0] == v[k]
    assert m.azimuth.gain_margin[0] == pytest.approx(each.gain_margin.min(), rel=1e-12)
    assert math.degrees(float(np.min(each.phase_margin_rad))) == pytest.approx(
        m.azimuth.phase_margin_deg[0], rel=1e-12)
    assert m.method[0] == "continuous+frozen-rop"


def test_a_fixed_delay_binds_in_minutes():
    v = np.array([5.0, 5.0 / 3.0])
    p = _points(rop_ft_per_min=v[None, :], delay_min=3.0)
    m = design_margins(p)
    each = loop_margins(v * 8 * DEG / 100 / math.sin(30 * DEG), 0.15, 0.01, delay=3.0)
    k = int(np.argmin(each.delay_margin))
    assert m.azimuth.delay_headroom_min[0] == pytest.approx(each.delay_margin[k] - 3.0,
                                                            rel=1e-12)
    assert m.azimuth.delay_margin_ft[0] == pytest.approx(each.delay_margin[k] * v[k],
                                                         rel=1e-12)


def test_depth_domain_loops_do_not_depend_on_the_rop():
    kw = dict(depth_domain=True, kii=1e-4, kia=1e-4, kpi=0.02, kpa=0.02,
              gain_scale=1.0 / (8 * DEG / 100), survey_interval_ft=30.0)
    a = design_margins(_points(rop_ft_per_min=1.0, **kw))
    b = design_margins(_points(rop_ft_per_min=np.array([[5.0, 1.0, 10 / 3]]), **kw))
    for x, y in ((a.azimuth, b.azimuth), (a.inclination, b.inclination)):
        assert x.delay_margin_ft[0] == pytest.approx(y.delay_margin_ft[0], rel=1e-14)
        assert x.gain_margin[0] == pytest.approx(y.gain_margin[0], rel=1e-14)
    assert b.method[0] == "sampled"
    # a sampled depth loop by hand: G = K_dls k / sin(inc), T = 30 ft, tau = 15 ft
    ref = loop_margins(1.0 / math.sin(30 * DEG), 0.02, 1e-4, delay=15.0, period=30.0)
    assert a.azimuth.delay_margin_ft[0] == pytest.approx(float(ref.delay_margin), rel=1e-14)


@pytest.mark.parametrize("comp", [L.COMP_NONE, L.COMP_QB, L.COMP_EXACT],
                         ids=["pi", "quasi-bilinear", "exact"])
def test_the_azimuth_loop_gain_follows_the_inclination(comp):
    """From 40 deg down to 15 deg (QBPI's x3 linearised at 40 deg): the smallest headroom
    over three inclinations, each loop by hand."""
    incs = np.array([15, 27.5, 40]) * DEG
    m = design_margins(_points(inc_rad=incs[None, :], inc0_rad=40 * DEG, compensator=comp,
                               gain_scale=1.0 / (200 / 60 * 8 * DEG / 100)))
    s, s0 = np.sin(incs), math.sin(40 * DEG)
    factor = {L.COMP_NONE: 1 / s, L.COMP_EXACT: np.ones(3),
              L.COMP_QB: 1 / (s * (1 / s0 - math.pi / 2 * (s - s0)))}[comp]
    each = loop_margins(factor, 0.15, 0.01, delay=15 / (200 / 60))
    k = int(np.argmin(each.delay_margin))
    assert m.azimuth.delay_margin_min[0] == pytest.approx(each.delay_margin[k], rel=1e-12)
    assert m.azimuth.inc_rad[0] == pytest.approx(incs[k], rel=1e-15)
    if comp == L.COMP_EXACT:  # inclination-invariant
        assert np.ptp(each.delay_margin) < 1e-12 * each.delay_margin[0]
    # the inclination loop does not follow the inclination (no drop-rate pole)
    inc_loop = loop_margins(1.0, 0.15, 0.01, delay=4.5)
    assert m.inclination.delay_margin_min[0] == pytest.approx(float(inc_loop.delay_margin),
                                                              rel=1e-12)


def test_guidance_loop_parameters():
    """Position guidance with surveys: g1 = 1 + (d + T/2)/Delta, g0 = V/Delta (time)."""
    m = design_margins(_points(survey_interval_ft=10.0, convergence_length_ft=300.0,
                               gain_scale=1.0 / (200 / 60 * 8 * DEG / 100),
                               compensator=L.COMP_EXACT))
    v = 200 / 60
    ref = loop_margins(1.0, 0.15, 0.01, delay=15 / v, period=10 / v,
                       guidance_g1=1 + (15 + 5) / 300, guidance_g0=v / 300)
    assert bool(ref.stable) and 0.05 < float(ref.gain_margin_lower) < 1.0
    assert m.azimuth.delay_margin_min[0] == pytest.approx(float(ref.delay_margin), rel=1e-12)
    assert m.azimuth.gain_margin_lower[0] == pytest.approx(float(ref.gain_margin_lower),
                                                           rel=1e-12)
    assert m.method[0] == "sampled+guidance"


def test_smith_predictor_model_gain_is_linearised_at_the_start():
    """The predictor's azimuth model divides by sin(inc0): at 15 deg (start 30 deg) the
    model-to-plant gain ratio is scale sin(15)/sin(30)."""
    incs = np.array([[30 * DEG, 15 * DEG]])
    p = _points(inc_rad=incs, predictor=1, predictor_kdls_scale=1.2, predictor_delay_scale=0.8,
                gain_scale=1.0 / (200 / 60 * 8 * DEG / 100))
    m = design_margins(p)
    tau = 15 / (200 / 60)
    ref = [smith_margins(1 / math.sin(i), 0.15, 0.01, 0.0, tau,
                         1 / math.sin(i) * 1.2 * math.sin(i) / math.sin(30 * DEG), 0.8 * tau)
           for i in incs[0]]
    k = int(np.argmin([r.delay_margin for r in ref]))
    assert m.azimuth.delay_margin_min[0] == pytest.approx(ref[k].delay_margin, rel=1e-12)
    assert m.method[0] == "smith"


def test_unstable_points_have_no_phase_or_gain_margin():
    m = design_margins(_points(sensor_offset_ft=60.0, gain_scale=1.0 / (200 / 60 * 8 * DEG / 100)))
    assert not m.loops_stable[0]
    a = m.azimuth
    assert a.delay_headroom_ft[0] < 0.0
    assert np.isnan(a.phase_margin_deg[0]) and np.isnan(a.gain_margin[0])
    cols = m.columns()
    assert set(cols) == set(RUN_MARGIN_COLUMNS)
    assert not cols["run_loops_stable"][0]


def test_design_points_broadcast_and_refuse_missing_fields():
    p = _points(kpa=np.array([0.1, 0.2, 0.3]))
    assert len(p) == 3 and p.rop_ft_per_min.shape == (3, 1)
    with pytest.raises(TypeError, match="missing"):
        DesignPoints.of(kpi=1.0)


def test_plan_runs_follow_the_plan_inclination_over_the_drilled_depths():
    """plan-following: from 1800 ft (10.5 deg) to its end depth 3800 ft (until_md, before
    the 1500 min cap at 100 ft/hr) + the look-ahead: 10.5 deg to 40 deg; the PI azimuth
    loop binds at the start (largest 1/sin), QBPI's where its compensated gain is largest."""
    study = load_study(STUDIES / "plan-following.toml")
    first = next(point_scenarios(study, 0, 1))
    scen = dc.replace(first, tool=dc.replace(first.tool, rop_schedule=((0.0, 100 / 60),)))
    p = points_from_scenarios([scen])
    from drillctl.wellpath.plan import reference_attitude
    md = np.linspace(1800.0, scen.solver.until_md_ft, 4001)  # the bit; + look-ahead inside
    inc = np.array([reference_attitude(scen.plan, x)[0] for x in md])
    assert np.nanmin(p.inc_rad) == pytest.approx(min(inc.min(), scen.initial.inc_rad), abs=1e-7)
    assert np.nanmax(p.inc_rad) == pytest.approx(inc.max(), abs=1e-7)


def test_surveyed_studies_store_sampled_margins(tmp_path):
    """A surveyed scenario's margins are the sampled loop's, not the continuous one's."""
    s = load_scenario(STUDIES / "paper-table3-lfm.toml")[0]
    cont = design_margins(points_from_scenarios([s]))
    samp = design_margins(points_from_scenarios([dc.replace(s, survey=Survey(30.0))]))
    assert samp.method[0] == "sampled" and cont.method[0] == "continuous"
    assert samp.azimuth.delay_margin_min[0] < cont.azimuth.delay_margin_min[0]
