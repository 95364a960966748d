"""The stored margins of the loops as they run (``*_run_*`` columns) against the LFM kernel.

For each case the critical sensor offset ``azi_run_delay_margin_ft`` and the gain margin
``azi_run_gain_margin`` are read from :func:`drillctl.stability.run_margins.margin_columns`
(what a sweep stores); the run is then simulated with the sensor offset at 0.9 and 1.1 times
the critical one, and with the azimuth gains (k_pa, k_ia) at 0.9 and 1.1 times the gain
margin.  Inside, the azimuth error envelope decays (below 0.1 of its earlier value, or to
round-off); outside it grows (above 1.5 times) or the run leaves the error bound (diverged).

The azimuth loop is isolated as in tests/test_delay_margin_sim.py: no disturbance, an
azimuth step of 0.015 rad, the inclination at its operating point (the case
``time-continuous-pi-inclination-step`` steps it to 15 deg first: its binding point is the
target, where 1/sin(inc) is largest).  Per-a gains, 3,000 min, step 0.02 min (a station is
picked up at most one step late: 0.07 ft at 200 ft/hr, under 1 % of a critical offset).
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest

from drillctl.simulate import simulate_batch
from drillctl.spec import load_scenario
from drillctl.stability.run_margins import margin_columns
from drillctl.wellpath.survey import Survey

STUDIES = Path(__file__).resolve().parents[1] / "studies"
STEP_RAD = 0.015


def _case(kind, domain, survey_ft, *, kp=0.15, ki=0.01, inc_deg=30.0, rop=200.0,
          schedule=None, target_inc_deg=None):
    s = load_scenario(STUDIES / "paper-table3-lfm.toml")[0]
    inc = math.radians(inc_deg)
    time_ki = ki if domain == "time" else 0.0
    depth_ki = ki if domain == "depth" else 0.0
    ctl = dc.replace(s.controller, kind=kind, gain_basis="per-a", domain=domain,
                     compensator="none" if kind == "pi" else "quasi-bilinear",
                     kpi=kp, kpa=kp, kii_per_min=time_ki, kia_per_min=time_ki,
                     kii_per_ft=depth_ki, kia_per_ft=depth_ki)
    target = math.radians(target_inc_deg) if target_inc_deg is not None else inc
    rops = schedule or ((0.0, rop / 60.0),)
    s = dc.replace(
        s, controller=ctl,
        initial=dc.replace(s.initial, inc_rad=inc),
        target=dc.replace(s.target, inc_rad=target, azi_rad=s.initial.azi_rad + STEP_RAD),
        disturbance=dc.replace(s.disturbance, drop_rate_rad_per_ft=0.0,
                               turn_rate_rad_per_ft=0.0),
        tool=dc.replace(s.tool, rop_schedule=rops, delay_min=None),
        survey=None if survey_ft is None else Survey(interval_ft=survey_ft),
        solver=dc.replace(s.solver, duration_min=3000.0, step_min=0.02, record_every_min=1.0,
                          error_bound_rad=10.0))
    # the base run at half its critical sensor offset (a loop without guidance: the
    # critical offset does not depend on the offset itself)
    d_star = float(margin_columns([s])["azi_run_delay_margin_ft"][0])
    return dc.replace(s, tool=dc.replace(s.tool, sensor_offset_ft=0.5 * d_star))


CASES = {
    "time-continuous-pi": dict(kind="pi", domain="time", survey_ft=None),
    "time-continuous-qbpi": dict(kind="qbpi", domain="time", survey_ft=None),
    "time-surveys-pi": dict(kind="pi", domain="time", survey_ft=10.0),
    "time-surveys-qbpi": dict(kind="qbpi", domain="time", survey_ft=20.0),
    "depth-continuous-pi": dict(kind="pi", domain="depth", survey_ft=None, kp=0.05, ki=5e-4),
    "depth-continuous-qbpi": dict(kind="qbpi", domain="depth", survey_ft=None, kp=0.05,
                                  ki=5e-4),
    "depth-surveys-pi": dict(kind="pi", domain="depth", survey_ft=30.0, kp=0.02, ki=1e-4),
    "depth-surveys-qbpi": dict(kind="qbpi", domain="depth", survey_ft=30.0, kp=0.02, ki=1e-4),
    # the depth-domain loop with surveys is the same loop at every ROP: exact under a schedule
    "depth-surveys-pi-rop-schedule": dict(kind="pi", domain="depth", survey_ft=30.0, kp=0.02,
                                          ki=1e-4,
                                          schedule=((0.0, 5.0), (200.0, 1.0), (600.0, 10 / 3))),
    # time domain under a schedule: the frozen-ROP worst case (its long 100 ft/hr segment)
    "time-continuous-pi-rop-schedule": dict(kind="pi", domain="time", survey_ft=None,
                                            schedule=((0.0, 5.0), (200.0, 5 / 3))),
    # the inclination along the run: 30 deg -> 15 deg, the azimuth loop binds at 15 deg
    "time-continuous-pi-inclination-step": dict(kind="pi", domain="time", survey_ft=None,
                                                target_inc_deg=15.0),
}


def _envelope(res, i, target):
    """(max |error| over the last quarter / over the second quarter, the last quarter's)."""
    e = np.abs(res.rec[i, :, 2] - target)
    m = len(e)
    late = np.max(e[3 * m // 4:])
    return late / np.max(e[m // 4: m // 2]), late


def _converges(res, i, target):
    ratio, late = _envelope(res, i, target)
    return res.status[i] == "ok" and (ratio < 0.1 or late < 1e-10)


def _grows(res, i, target):
    ratio, _ = _envelope(res, i, target)
    return res.status[i] == "diverged" or ratio > 1.5


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_runs_converge_inside_and_diverge_outside_the_run_margins(name):
    base = _case(**CASES[name])
    m = margin_columns([base])
    assert bool(m["run_loops_stable"][0])
    d_star = float(m["azi_run_delay_margin_ft"][0])
    gm = float(m["azi_run_gain_margin"][0])
    assert 1.2 < gm < 20.0 and 2.0 < d_star < 200.0
    runs = [dc.replace(base, tool=dc.replace(base.tool, sensor_offset_ft=f * d_star))
            for f in (0.9, 1.1)]
    c = base.controller
    runs += [dc.replace(base, controller=dc.replace(
        c, kpa=c.kpa * f * gm, kia_per_min=c.kia_per_min * f * gm,
        kia_per_ft=c.kia_per_ft * f * gm)) for f in (0.9, 1.1)]
    res = simulate_batch(runs)
    target = base.target.azi_rad
    assert _converges(res, 0, target), ("delay 0.9", _envelope(res, 0, target))
    assert _grows(res, 1, target), ("delay 1.1", _envelope(res, 1, target))
    assert _converges(res, 2, target), ("gain 0.9", _envelope(res, 2, target))
    assert _grows(res, 3, target), ("gain 1.1", _envelope(res, 3, target))


def test_the_analysis_at_the_start_inclination_misses_what_the_run_does():
    """The continuous-loop columns analyse the initial inclination (30 deg): at 1.1 times
    the critical offset at 15 deg they call the loop stable; the run diverges."""
    base = _case(**CASES["time-continuous-pi-inclination-step"])
    d_star = float(margin_columns([base])["azi_run_delay_margin_ft"][0])
    run = dc.replace(base, tool=dc.replace(base.tool, sensor_offset_ft=1.1 * d_star))
    m = margin_columns([run])
    assert bool(m["loops_stable"][0]) and not bool(m["run_loops_stable"][0])
    assert m["azi_run_margin_inc_deg"][0] == pytest.approx(15.0, abs=1e-9)
    assert _grows(simulate_batch([run]), 0, run.target.azi_rad)
