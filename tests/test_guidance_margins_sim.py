"""Margins of the position-guidance loop (drillctl.stability.sampled, as the sweep's
``*_run_*`` columns compute them) against an independent simulation of the guidance law's
linearised loop, written literally (tests/guidance_reference.py: the survey stations, their
linearised minimum-curvature position projected over MD_bit - MD_station, or the
continuously measured position; the delay read from the history).

For each case, at 0.9 and 1.1 times the delay margin (a longer measurement delay, the
projection over the sensor offset unchanged: what a fixed ``tool.delay`` does), the upper
gain margin and the lower gain margin (the guidance loop is a triple integrator: too little
gain destabilises it too), the loop's state envelope (attitude error and known position)
decays inside and grows outside.  Near the lower gain margin the slow guidance mode moves
by a factor of about 2 over the run, so its thresholds are 0.7 / 1.3; elsewhere 0.1 / 1.5.

The LFM kernel does not implement position guidance yet in this tree; when it does, the
same cases run through drillctl.simulate (see tests/test_run_margins_sim.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from guidance_reference import simulate_guidance

from drillctl.kernels import layout as L
from drillctl.stability.design_margins import DesignPoints, design_margins

V = 200.0 / 60.0  # ft/min
KDLS = 8 * math.pi / 180 / 100  # rad/ft
PER_A_TIME = 1.0 / (V * KDLS)  # the per-a gain scale: G = 1 /min
PER_A_DEPTH = 1.0 / KDLS  # G = 1 /ft

# (domain, survey interval [ft] or None, controller, inclination [deg], kp, ki, Delta [ft])
CASES = {
    "depth-surveys-qbpi": ("depth", 90.0, L.COMP_QB, 30.0, 0.02, 1e-4, 400.0),
    "depth-continuous-pi": ("depth", None, L.COMP_NONE, 30.0, 0.01, 2.5e-5, 400.0),
    "time-continuous-qbpi": ("time", None, L.COMP_QB, 30.0, 0.15, 0.01, 600.0),
    "time-surveys-pi": ("time", 10.0, L.COMP_NONE, 30.0, 0.075, 0.0025, 600.0),
}
D_T = 15.0  # sensor offset [ft]


def _points(case):
    domain, interval, comp, inc_deg, kp, ki, delta = case
    depth = domain == "depth"
    inc = math.radians(inc_deg)
    return DesignPoints.of(
        depth_domain=depth, compensator=comp, kpi=kp, kii=ki, kpa=kp, kia=ki,
        gain_scale=PER_A_DEPTH if depth else PER_A_TIME, kdls_rad_per_ft=KDLS,
        rop_ft_per_min=V, inc_rad=inc, inc0_rad=inc, sensor_offset_ft=D_T,
        survey_interval_ft=np.nan if interval is None else interval,
        convergence_length_ft=delta)


def _simulate(case, *, gain=1.0, tau=None):
    domain, interval, comp, inc_deg, kp, ki, delta = case
    depth = domain == "depth"
    g = 1.0 / (1.0 if comp == L.COMP_QB else math.sin(math.radians(inc_deg)))
    v = 1.0 if depth else V
    tau = (D_T if depth else D_T / V) if tau is None else tau
    length, h = (20000.0, 1.0) if depth else (4000.0, 0.2)
    return simulate_guidance(g * gain, kp, ki, 0.0, tau, delta, D_T, v=v, interval=interval,
                             length=length, h=h)


def _ratio(x):
    m = len(x)
    return np.max(x[3 * m // 4:]) / np.max(x[m // 4: m // 2])


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_guidance_loop_margins_separate_decay_from_growth(name):
    case = CASES[name]
    m = design_margins(_points(case)).azimuth
    assert bool(m.stable[0])
    depth = case[0] == "depth"
    dm = m.delay_margin_ft[0] if depth else m.delay_margin_min[0]
    gm, low = m.gain_margin[0], m.gain_margin_lower[0]
    assert 1.1 < gm < 20.0 and 0.01 < low < 0.5
    for f, grows in ((0.9, False), (1.1, True)):
        r = _ratio(_simulate(case, tau=f * dm))
        assert (r > 1.5) if grows else (r < 0.1), ("delay", f, r)
        r = _ratio(_simulate(case, gain=f * gm))
        assert (r > 1.5) if grows else (r < 0.1), ("gain", f, r)
    if name in ("depth-surveys-qbpi", "time-continuous-qbpi"):
        for f, grows in ((0.9, True), (1.1, False)):  # below the lower margin: unstable
            r = _ratio(_simulate(case, gain=f * low))
            assert (r > 1.3) if grows else (r < 0.7), ("lower gain", f, r)
