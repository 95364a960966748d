"""Position guidance (3-D line-of-sight, Breivik & Fossen 2005) against a literal reference.

The reference law below is written from its definition (docs/wellpath.md, "Position
guidance"), apart from drillctl's two implementations (``drillctl.wellpath.guidance`` and
the kernels' ``drillctl.kernels.guidance``): the closest point s* as the root of its
first-order condition (x^ - P(s)) . t(s) = 0 (scipy's brentq, to 1e-12 ft), the plan's
position and attitude from ``plan_at`` (the minimum-curvature plan, tested against closed
forms in test_wellpath_mincurve.py), the toolface frame of the attitude there, and the
commanded direction with the intercept cap.  The closed loop with it is integrated by
``tests/reference_events.py`` (DOP853, rtol 1e-11, the known position rebuilt from the
measured stations or the sensor's measured history at every call).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from reference_events import reference_events
from scipy.optimize import brentq
from stepsize_cases import EVENT_PLAN, MWD, _with, case
from typer.testing import CliRunner

from drillctl import stepsize
from drillctl.cli import app
from drillctl.kernels import guidance as kg
from drillctl.kernels import layout as L
from drillctl.scenario import Solver, StartPoint
from drillctl.simulate import simulate
from drillctl.wellpath import guidance as wg
from drillctl.wellpath import plan as wp

DEG = math.pi / 180.0


def _frame(inc, azi):
    t = np.array([math.cos(inc), math.sin(inc) * math.cos(azi), math.sin(inc) * math.sin(azi)])
    h = np.array([-math.sin(inc), math.cos(inc) * math.cos(azi), math.cos(inc) * math.sin(azi)])
    r = np.array([0.0, -math.sin(azi), math.cos(azi)])
    return t, h, r


def literal_los(plan, delta_ft, psi_max_rad):
    """The line-of-sight law, literally: ``los(x_hat, bit_md) -> (r_inc, r_azi)``."""
    look = plan.look_ahead_ft

    def at(s):
        inc, azi, pos = wp.plan_at(plan, [s])
        return float(inc[0]), float(azi[0]), pos[0]

    def g(s, x):
        inc, azi, p = at(s)
        return float((x - p) @ _frame(inc, azi)[0])

    def los(x_hat, bit_md):
        x = np.asarray(x_hat, dtype=float)
        s = brentq(g, bit_md - 300.0, bit_md + 300.0, args=(x,), xtol=1e-12, rtol=1e-15)
        inc, azi, p = at(s)
        _, h, r = _frame(inc, azi)
        e_hs, e_rt = float((x - p) @ h), float((x - p) @ r)
        corr = e_hs * h + e_rt * r
        mag = math.hypot(e_hs, e_rt)
        if math.atan2(mag, delta_ft) > psi_max_rad:  # the correction angle capped
            corr = corr * (delta_ft * math.tan(psi_max_rad) / mag)
        inc_a, azi_a, _ = at(s + look)
        v = delta_ft * _frame(inc_a, azi_a)[0] - corr
        r_inc = math.atan2(math.hypot(v[1], v[2]), v[0])
        r_azi = math.atan2(v[2], v[1])
        return r_inc, azi_a + (r_azi - azi_a + math.pi) % (2.0 * math.pi) - math.pi

    return los


def _guided(scen, delta_ft=150.0, psi_deg=10.0, offset=(8.0, -6.0, 10.0)):
    """``scen`` (started on the plan) started ``offset`` (TVD, N, E) [ft] off it, with
    position guidance."""
    st = scen.start
    plan = dataclasses.replace(scen.plan, guidance="position", convergence_length_ft=delta_ft,
                               max_intercept_rad=psi_deg * DEG)
    return dataclasses.replace(scen, plan=plan, start=StartPoint(
        st.md_ft, st.tvd_ft + offset[0], st.north_ft + offset[1], st.east_ft + offset[2]))


_BASE = case(1e-6, kp=(0.05, 0.05), ki=(0.002, 0.002), dur=60.0)
_CONT = _guided(_with(_BASE, plan_md=2100.0))
_SURV = _guided(_with(_BASE, plan_md=2100.0, survey=MWD))
_FIXED = Solver(60.0, 0.01, 0.5, 1.0, 1e-3)

CASES = {
    # exact events: the law at every RK4 stage (tolerance 1e-6 rad)
    "continuous-auto": (stepsize.resolve(_CONT), 1e-6),
    "surveys-auto": (stepsize.resolve(_SURV), 1e-6),
    # the correction capped most of the run (|e| = 14 ft, Delta tan 2 deg = 5.2 ft)
    "continuous-capped-auto": (stepsize.resolve(_guided(_with(_BASE, plan_md=2100.0),
                                                        psi_deg=2.0)), 1e-6),
    # a fixed step: the law every 2 ft of hole, its correction extrapolated in between
    # (a fixed step promises no tolerance; the bounds are 0.3 % and 1.7 % of the MWD
    # inclination noise, 0.1 deg: continuously the extrapolation's error, 1.6e-6 rad
    # measured, where attitude guidance's step error is 3e-8; with surveys the fixed step
    # takes a station at the first step after it is taken, 1.3e-5 rad with attitude
    # guidance, 1.2e-5 here, where the known position jumps at the same late take)
    "continuous-fixed": (dataclasses.replace(_CONT, solver=_FIXED), 5e-6),
    "surveys-fixed": (dataclasses.replace(_SURV, solver=_FIXED), 3e-5),
}


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_kernel_follows_the_literal_law(name):
    scen, bound = CASES[name]
    res = simulate(scen)
    rec = res.rec[0]
    t = rec[np.isfinite(rec[:, L.S_T]), L.S_T]
    p = scen.plan
    ref = reference_events(scen, t, los=literal_los(p, p.convergence_length_ft,
                                                    p.max_intercept_rad))
    assert str(res.status[0]) == "ok"
    err = max(np.max(np.abs(rec[: t.size, L.S_INC] - ref["inc_rad"])),
              np.max(np.abs(rec[: t.size, L.S_AZI] - ref["azi_rad"])))
    assert err <= bound, f"{name}: {err:.3g} rad > {bound:g} rad"


def _points(plan, n, rng):
    """``n`` known positions within 40 ft of the plan between 1200 and 4800 ft."""
    md = rng.uniform(1200.0, 4800.0, n)
    _, _, pos = wp.plan_at(plan, md)
    return md, pos + rng.uniform(-40.0, 40.0, (n, 3))


def test_the_law_as_implemented_twice_is_the_literal_one():
    """drillctl.wellpath.guidance (numpy) and the kernels' compiled law on the 1 ft plan
    table against the literal law, at 40 points up to 40 ft off the plan, capped and not.
    Bounds: numpy 1e-11 rad (both solve the closest point to 1e-10 ft, an angle of
    1e-10 / Delta); the table 2e-7 rad (its tangent linear over 1 ft rows: kappa (1 ft)^2
    / 8 = 3e-7 of a unit vector at the plan's 3 deg/100 ft, the position cubic)."""
    rng = np.random.default_rng(5)
    plan = EVENT_PLAN
    md_t, inc_t, azi_t = wp.table(plan)
    geom = wp.table_geometry(plan, md_t)
    for psi in (10.0 * DEG, 1.0 * DEG):
        ref = literal_los(plan, 120.0, psi)
        for md, x in zip(*_points(plan, 20, rng), strict=True):
            ri, ra = ref(x, md)
            a = wg.los_reference(plan, x, md, 120.0, psi)
            assert abs(a.inc_rad - ri) < 1e-11 and abs(a.azi_rad - ra) < 1e-11
            k_inc, k_azi, s, *_ = kg.los(x[0], x[1], x[2], md, 0, plan.look_ahead_ft, 120.0,
                                         psi, md_t, inc_t, azi_t, geom, md_t.size, 0.0)
            assert abs(s - a.s_star_ft) < 1e-6
            assert abs(k_inc - ri) < 2e-7 and abs(k_azi - ra) < 2e-7


def test_linearised_law_is_the_first_order_of_the_law():
    """(G5) against the law for offsets of 0.1 to 1 ft at Delta = 200 ft, no look-ahead:
    the difference is second order in |e| / Delta (bound (|e| / Delta)^2 / sin^2 inc)."""
    plan = dataclasses.replace(EVENT_PLAN, look_ahead_ft=0.0)
    for md, e_hs, e_rt in ((3000.0, 1.0, 0.0), (3000.0, 0.0, 1.0), (2300.0, -0.3, 0.5),
                           (4000.0, 0.1, -0.1)):
        inc, azi, pos = wp.plan_at(plan, [md])
        _, h, r = wg.frame(inc[0], azi[0])
        x = pos[0] + e_hs * h + e_rt * r
        a = wg.los_reference(plan, x, md, 200.0, math.pi / 2)
        li, la = wg.linearised_reference(inc[0], azi[0], e_hs, e_rt, 200.0)
        bound = (math.hypot(e_hs, e_rt) / 200.0) ** 2 / math.sin(inc[0]) ** 2
        assert abs(a.s_star_ft - md) < 1e-9
        assert abs(a.e_hs_ft - e_hs) < 1e-9 and abs(a.e_rt_ft - e_rt) < 1e-9
        assert abs(a.inc_rad - li) <= bound and abs(a.azi_rad - la) <= bound


# ------------------------------------------------------------------- bad input

_STUDY = Path(__file__).resolve().parents[1] / "studies" / "plan-following.toml"
_GUIDED = 'guidance = "position"\nconvergence_length = "150 ft"'
BAD = [  # (a line of the study, what replaces it, the key named, the message)
    ('guidance = "position"', 'guidance = "sideways"', "plan.guidance",
     "expected one of 'attitude'"),
    ('convergence_length = "150 ft"', 'convergence_length = "-30 ft"',
     "plan.convergence_length", "positive length"),
    (_GUIDED, 'guidance = "position"', "plan.guidance", "needs plan.convergence_length"),
    ('convergence_length = "150 ft"', 'max_intercept = "95 deg"\nconvergence_length = "150 ft"',
     "plan.max_intercept", "(0, 90] deg"),
    ('until_md = "3800 ft"', 'until_md = "1500 ft"', "solver.until_md",
     "not deeper than the start"),
    ('until_md = "3800 ft"', 'until_md = "1500 s"', "solver.until_md", "expected a length"),
]


def _bad_file(tmp_path, old, new):
    text = _STUDY.read_text()
    assert old in text
    text = text.replace(old, new, 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p, text


@pytest.mark.parametrize(("old", "new", "key", "expected"), BAD,
                         ids=["unknown-guidance", "negative-convergence", "missing-convergence",
                              "intercept-over-90",
                              "until-md-shallow", "until-md-unit"])
def test_bad_guidance_and_end_depth_exit_2_nothing_written(tmp_path, old, new, key, expected):
    p, text = _bad_file(tmp_path, old, new)
    line = text.splitlines().index(new.splitlines()[0]) + 1
    db = tmp_path / "db"
    result = CliRunner().invoke(app, ["sweep", str(p), "--db", str(db), "--jobs", "1"])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1
    assert f"{p}:{line}: {key}: " in err and expected in err, err
    assert not db.exists()


def test_position_guidance_without_stations_or_on_the_hfm_exit_2(tmp_path):
    text = ('[study]\nmodel = "lfm"\n[tool]\nkdls = "8 deg/100ft"\nrop = "150 ft/hr"\n'
            '[initial]\ninc = "20 deg"\nazi = "10 deg"\n'
            '[plan]\nguidance = "position"\nconvergence_length = "300 ft"\n')
    p = tmp_path / "s.toml"
    p.write_text(text)
    result = CliRunner().invoke(app, ["validate", str(p)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert f"{p}:10: plan.guidance: " in result.stderr and "plan.stations" in result.stderr
    p2, _ = _bad_file(tmp_path, 'model = "lfm"', 'model = "hfm"')
    result = CliRunner().invoke(app, ["validate", str(p2)])
    assert result.exit_code == 2 and "runs in the LFM only" in result.stderr


def test_kernel_agrees_with_the_linearised_guidance_loop_of_the_margins():
    """The kernel on a straight 30 deg plan, the bit started 1e-3 rad above it (a linear
    regime), QBPI per-a k_p = 0.15, k_i = 0.01 /min, Delta = 600 ft, sensor 15 ft behind at
    200 ft/hr: the loop state |p^| / Delta + |theta| of tests/guidance_reference.py (the
    margins' independent simulation of the contract's linearised loop, time domain,
    continuous measurement) over 4000 min.  Bound 1 % of its peak: the two differ where
    the known position reads the hole behind the start (the kernel's is straight along the
    initial attitude, the reference's on the plan: d theta0 / Delta = 2.5 % of theta0 for
    the first tau = 4.5 min; measured 0.57 %) and by the nonlinearity, O(theta0)."""
    from guidance_reference import simulate_guidance

    from drillctl.scenario import Attitude, Controller, Disturbance, Scenario, Tool

    v, kdls, d_t, th0, delta, length = 200.0 / 60.0, 8 * DEG / 100, 15.0, 1e-3, 600.0, 4000.0
    inc_p, azi_p = 30.0 * DEG, 40.0 * DEG
    plan = wp.WellPlan((0.0, 20000.0), (inc_p, inc_p), (azi_p, azi_p), guidance="position",
                       convergence_length_ft=delta, max_intercept_rad=80.0 * DEG)
    p0 = wp.plan_at(plan, [1000.0])[2][0]
    scen = Scenario(name="lin", model="lfm", seed=1, solver=Solver(length, 0.05, 0.2, 1.0),
                    tool=Tool(kdls, ((0.0, v),), d_t, None),
                    initial=Attitude(inc_p + th0, azi_p), target=Attitude(inc_p, azi_p),
                    disturbance=Disturbance(0.0, 0.0, (), None),
                    controller=Controller("qbpi", "quasi-bilinear", 0.15, 0.01, 0.15, 0.01,
                                          False, "none", "per-a"),
                    start=StartPoint(1000.0, *map(float, p0)), plan=plan)
    rec = simulate(scen).rec[0]
    t = rec[:, L.S_T]
    theta = rec[:, L.S_INC] - inc_p
    _, h, _ = wg.frame(inc_p, azi_p)
    e = (rec[:, L.S_TVD:L.S_EAST + 1] - p0) @ h
    tm = t - d_t / v  # the sensor's time; the hole behind the start is on the plan here
    p_hat = np.where(tm > 0.0, np.interp(tm, t, e), 0.0) + d_t * np.interp(
        np.maximum(tm, 0.0), t, theta)
    ref = simulate_guidance(1.0, 0.15, 0.01, 0.0, d_t / v, delta, d_t, v=v, length=length,
                            h=0.2, theta0=th0)
    n = int(round(length / 0.2))
    s = 0.2 * (1 + np.arange(0, n, max(1, n // 400)))  # the reference's sample points
    ours = np.interp(s, t, np.abs(p_hat) / delta + np.abs(theta))
    assert np.max(np.abs(ours - ref)) <= 1e-2 * np.max(ref)
    assert ours[-1] < 1e-6 * ours[0]  # and it converges, as the reference


def test_validate_prints_the_end_depth_and_the_guidance_law():
    """validate shows what a plan study's runs do: where they end and how they steer, in
    the file's units (plan-following: 3800 ft, position guidance over 150 ft, the default
    10 deg cap)."""
    import re

    result = CliRunner().invoke(app, ["validate", str(_STUDY)])
    assert result.exit_code == 0, result.output
    for key, value in (("until_md", "3800 ft"), ("guidance", "position"),
                       ("convergence_length", "150 ft"), ("max_intercept", "10 deg")):
        assert re.search(rf"^\s+{key}\s+= {value}\s", result.stdout, re.M), key


def test_simulate_shows_the_hole_against_the_plan():
    """simulate of a plan study prints its well-path metrics, the values of its --json (the
    true hole and the surveyed one), not only the attitude's step metrics."""
    import json

    from drillctl.terminal import fmt_value

    text = CliRunner().invoke(app, ["simulate", str(_STUDY)])
    data = CliRunner().invoke(app, ["simulate", str(_STUDY), "--json"])
    assert text.exit_code == 0 and data.exit_code == 0, text.output
    m = json.loads(data.stdout)["metrics"]
    assert m["final_md_ft"] == pytest.approx(3800.0, abs=1e-6)
    rows = {ln.split("│")[1].strip(): [c.strip() for c in ln.split("│")[2:-1]]
            for ln in text.stdout.splitlines() if ln.startswith("│") and "[" in ln}
    assert rows["max distance to the plan [ft]"] == [
        fmt_value(m["max_plan_distance_ft"]), fmt_value(m["surveyed_max_plan_distance_ft"])]
    assert rows["max DLS [deg/100ft]"][0] == fmt_value(m["max_dls_deg_per_100ft"])
