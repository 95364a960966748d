"""The compiled LFM kernel against an independent tight-tolerance reference.

Reference: ``tests/reference.py`` (scipy DOP853, rtol 1e-11, method of steps for the delay),
written from the closed-loop equations, not from the kernel.  The kernel must agree
to better than 1e-5 rad at the default step (0.01 min) on the Table 3 case and five others,
and its error must shrink at the scheme's order as the step shrinks.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

import numpy as np
import pytest
from reference import reference_lfm

from drillctl.kernels import layout as L
from drillctl.simulate import simulate_batch
from drillctl.spec import load_scenario

STUDIES = Path(__file__).resolve().parents[1] / "studies"
TOL_RAD = 1e-5  # the kernel's accuracy target: better than 1e-5 rad at the default step


@pytest.fixture(scope="module")
def table3():
    scen, _raw, _src = load_scenario(STUDIES / "paper-table3-lfm.toml")
    return scen


def _with(s, **kw):
    """Replace nested fields: _with(s, tool__rop=..., controller__kind=...)."""
    groups: dict[str, dict] = {}
    top = {}
    for k, v in kw.items():
        if "__" in k:
            a, b = k.split("__")
            groups.setdefault(a, {})[b] = v
        else:
            top[k] = v
    for a, fields in groups.items():
        top[a] = dc.replace(getattr(s, a), **fields)
    return dc.replace(s, **top)


def _cases(s):
    deg = math.radians
    fpm = 1.0 / 60.0  # ft/hr -> ft/min
    qb = {"controller__kind": "qbpi", "controller__compensator": "quasi-bilinear"}
    pi = {"controller__kind": "pi", "controller__compensator": "none"}
    return {
        "table3-qbpi": s,
        "table3-pi": _with(s, **pi),
        "delay-10min-exact": _with(s, tool__delay_min=10.0, controller__compensator="exact"),
        "rop-100fph-inc40": _with(
            s, tool__rop_schedule=((0.0, 100 * fpm),), initial__inc_rad=deg(40),
            target__inc_rad=deg(40) + 0.015, **qb,
        ),
        "inc-75-no-delay": _with(
            s, tool__sensor_offset_ft=0.0, initial__inc_rad=deg(75),
            target__inc_rad=deg(75) + 0.015,
        ),
        "fast-gains-per-a-qbpi": _with(s, controller__gain_basis="per-a", **qb),
        "fast-gains-per-a-pi-unstable": _with(
            s, controller__gain_basis="per-a", solver__duration_min=40.0, **pi
        ),
        "saturated-aw": _with(
            s, controller__gain_basis="per-a", controller__saturate=True,
            controller__antiwindup="conditional", target__azi_rad=s.initial.azi_rad + 0.3,
            target__inc_rad=s.initial.inc_rad + 0.2, solver__error_bound_rad=2.0,
        ),
    }


def _compare(scen, res, i):
    t = res.t_min
    ref = reference_lfm(scen, t)
    inc = res.rec[i, :, L.S_INC]
    azi = res.rec[i, :, L.S_AZI]
    return max(np.max(np.abs(inc - ref["inc_rad"])), np.max(np.abs(azi - ref["azi_rad"])))


@pytest.mark.slow
def test_kernel_matches_reference_at_default_step(table3):
    cases = _cases(table3)
    by_solver: dict = {}
    for name, sc in cases.items():
        by_solver.setdefault(sc.solver, []).append((name, sc))
    errors = {}
    for group in by_solver.values():
        res = simulate_batch([sc for _, sc in group])
        assert list(res.status) == ["ok"] * len(group)
        for i, (name, sc) in enumerate(group):
            errors[name] = _compare(sc, res, i)
    bad = {k: f"{v:.2e}" for k, v in errors.items() if not v < TOL_RAD}
    assert not bad, f"kernel vs reference beyond {TOL_RAD} rad: {bad}"


def _sample_and_hold(scen, h):
    """Naive scheme: controller evaluated once per step on the delayed grid value and held
    over the RK4 stages of the plant (no compensator/saturation: PI per-a, fixed delay)."""
    c, tool = scen.controller, scen.tool
    g = 1.0 / tool.plant_gain_per_min
    v, k = tool.rop_ft_per_min, tool.kdls_rad_per_ft
    alpha, vtr = scen.disturbance.drop_rate_rad_per_ft, scen.disturbance.turn_rate_rad_per_ft
    m = round(tool.delay_min / h)
    n = round(scen.solver.duration_min / h)
    hist = np.empty((n + 1, 2))
    y = np.array([scen.initial.inc_rad, scen.initial.azi_rad, 0.0, 0.0])
    for i in range(n + 1):
        hist[i] = y[:2]
        if i == n:
            break
        meas = hist[max(i - m, 0)]
        e = np.array([scen.target.inc_rad, scen.target.azi_rad]) - meas
        u_i = g * (c.kpi * e[0] + c.kii_per_min * y[2])
        u_a = g * (c.kpa * e[1] + c.kia_per_min * y[3])

        def f(z, u_i=u_i, u_a=u_a, e=e):
            return np.array([v * (k * u_i - alpha * math.sin(z[0])),
                             v * (k * u_a - vtr) / math.sin(z[0]), e[0], e[1]])

        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.arange(n + 1) * h, hist


def test_sample_and_hold_is_first_order(table3):
    """A controller sampled and held at each step (what a naive loop does) makes a
    first-order error: halving the step halves it (observed order within 0.3 of 1), while the
    continuous-controller kernel on the same case is orders of magnitude more accurate."""
    scen = _with(table3, controller__kind="pi", controller__compensator="none",
                 controller__gain_basis="per-a", tool__delay_min=4.8, solver__duration_min=48.0)
    errs = []
    for h in (0.2, 0.1):
        t, hist = _sample_and_hold(scen, h)
        ref = reference_lfm(scen, t)
        errs.append(np.max(np.abs(hist[:, 0] - ref["inc_rad"])))
    order = math.log2(errs[0] / errs[1])
    assert 0.7 <= order <= 1.3, (errs, order)
    s = _with(scen, solver__step_min=0.1, solver__record_every_min=0.1)
    kernel_err = _compare(s, simulate_batch([s]), 0)
    assert kernel_err < errs[1] / 1000, (kernel_err, errs[1])


def test_error_shrinks_at_fourth_order(table3):
    """RK4 with Hermite-interpolated delay keeps order 4 when the delay is a multiple of the
    step (the DDE's derivative breakpoints at k*tau then fall on step boundaries).

    Fast per-a gains make the truncation error visible (1e-7 rad at h = 1.6 min, 2e-12 at
    0.1 min) far above the reference's error (DOP853 at rtol 1e-11: below 1e-15 rad on this
    case, the floor the slow physical-gain case reaches).  Five steps halving from 1.6 min:
    the error must fall at every halving, each observed order log2(e(h) / e(h/2)) must be
    within 0.1 of 4, and so must the least-squares slope of log e against log h.  Why 0.1:
    in the asymptotic regime e = C h^4 (1 + c h + ...), the observed order deviates from 4 by
    about c h / (2 ln 2), measured at 0.004 for h = 1.6 min here; the reference's error
    shifts an order by at most log2(1 + 1e-15 / 2e-12) = 7e-4.  A scheme one order lower
    would miss the band by
    far more than 0.1 (its observed order would be near 3)."""
    scen = _with(table3, controller__gain_basis="per-a", tool__delay_min=4.8,
                 solver__duration_min=96.0)
    hs = (1.6, 0.8, 0.4, 0.2, 0.1)
    errs = []
    for h in hs:
        s = _with(scen, solver__step_min=h, solver__record_every_min=1.6)
        errs.append(_compare(s, simulate_batch([s]), 0))
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert np.all(np.abs(orders - 4.0) <= 0.1), (errs, orders)
    assert abs(slope - 4.0) <= 0.1, (errs, slope)


def test_depth_based_delay_follows_a_rop_schedule(table3):
    """With a piecewise-constant ROP the sensor reads, at time t, the attitude the bit had at
    the time t_m when it was where the sensor now is: depth(t) - depth(t_m) = d_t (eq 72
    generalised).  Checked on the kernel's own records: inc_meas(t) equals the recorded
    inclination interpolated at t_m (computed independently from the schedule), to the
    interpolation error of a 0.05 min record grid of a slow signal."""
    from drillctl.packing import depth_at, time_at_depth

    fpm = 1.0 / 60.0
    sched = ((0.0, 200 * fpm), (60.0, 50 * fpm), (120.0, 300 * fpm))
    s = _with(table3, tool__rop_schedule=sched, controller__gain_basis="per-a",
              solver__duration_min=200.0, solver__record_every_min=0.05)
    res = simulate_batch([s])
    t = res.t_min
    inc, inc_m = res.rec[0, :, L.S_INC], res.rec[0, :, L.S_INC_M]
    d_t = s.tool.sensor_offset_ft
    tm = np.array([time_at_depth(s, depth_at(s, x) - d_t) if depth_at(s, x) > d_t else 0.0
                   for x in t])
    expected = np.interp(tm, t, inc)
    # delay d_t / V once the sensor is past the change: 4.5 min at 200 ft/hr, 18 min at 50
    window = (t > 80) & (t < 120)
    assert np.max(tm[window] - t[window]) == pytest.approx(-d_t / (50 * fpm), abs=1e-9)
    assert np.max(np.abs(inc_m - expected)) < 1e-6


def test_random_formation_is_seeded_and_drawn_per_depth(table3):
    """disturbance.random: a new normal draw every interval_ft of drilled depth, from the run's
    seed; the same seed gives the same formation, another seed another one."""
    from drillctl.packing import formation_schedule
    from drillctl.scenario import RandomFormation

    rnd = RandomFormation(interval_ft=10.0, drop_std_rad_per_ft=1e-4, turn_std_rad_per_ft=2e-4)
    s = _with(table3, disturbance__random=rnd, solver__duration_min=3000.0)
    a, b = formation_schedule(s), formation_schedule(s)
    c = formation_schedule(dc.replace(s, seed=s.seed + 1))
    assert a == b and a != c
    t = np.array([x[0] for x in a])
    # 200 ft/hr over 3000 min = 10,000 ft: 1,001 draws, every 10 ft = 3 min
    assert len(a) == 1001 and np.allclose(np.diff(t), 3.0)
    drops = np.array([x[1] for x in a]) - s.disturbance.drop_rate_rad_per_ft
    turns = np.array([x[2] for x in a]) - s.disturbance.turn_rate_rad_per_ft
    # sample std within 5 standard errors (se of a std estimate ~ std / sqrt(2n))
    n = len(a)
    assert abs(drops.std() / 1e-4 - 1) < 5 / math.sqrt(2 * n)
    assert abs(turns.std() / 2e-4 - 1) < 5 / math.sqrt(2 * n)
    res = simulate_batch([s])
    assert res.status[0] == "ok"
