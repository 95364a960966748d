"""Depth-domain controller and Smith predictor: ROP invariance, margins in feet, and the
exact margins of the mismatched Smith loop against simulation.

References are independent of the code under test: the LFM kernel (RK4, Hermite delay) for
the analysis of :mod:`drillctl.stability.smith` and :mod:`drillctl.stability.depth`, the
closed-form time-domain margins of :mod:`drillctl.stability.pi_margins` for the
depth-domain loop, the delay-free Routh test for the nominal predictor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillctl.kernels import layout as L
from drillctl.simulate import simulate_batch
from drillctl.spec import load_scenario
from drillctl.stability.depth import loop_margin_row
from drillctl.stability.pi_margins import pi_loop_margins
from drillctl.stability.smith import smith_margins, steady_offset

TABLE3 = "studies/paper-table3-lfm.toml"
TAU = 14.997 / (200.0 / 60.0)  # Table 3 delay [min]
A = 200.0 / 60.0 * math.radians(8.0) / 100.0  # Table 3 plant gain [rad/min]
LENGTH_FT = 600.0


def _by_depth(rop, domain, kii):
    """Attitude every foot over LENGTH_FT at a constant ROP, step 0.05 min at both ROPs."""
    every = 60.0 / rop
    s = load_scenario(TABLE3, {
        "tool.rop": f"{rop} ft/hr", "solver.duration": f"{LENGTH_FT * every} min",
        "solver.step": "0.05 min", "solver.record_every": f"{every} min",
        "controller.domain": domain, "controller.kpi": 10.0, "controller.kpa": 10.0,
        "controller.kii": kii, "controller.kia": kii})[0]
    r = simulate_batch([s])
    assert list(r.status) == ["ok"]
    return s, r.rec[0]


def test_depth_domain_drills_the_same_attitude_vs_md_at_every_rop():
    _, a = _by_depth(60, "depth", "0.03 /ft")
    _, b = _by_depth(240, "depth", "0.03 /ft")
    np.testing.assert_array_equal(a[:, L.S_MD], b[:, L.S_MD])  # md_ft: the same 1-ft grid
    assert a[-1, L.S_MD] == LENGTH_FT
    # Integration error only: the depth step is 0.05 ft at 60 ft/hr and 0.2 ft at 240; the
    # difference measured is 1.8e-10 rad and halves with the step (first order, from the
    # kink of the measurement where the delay first elapses), so 1e-8 rad is 50x above it
    # and 5e5x below the time-domain controller's 5e-3 rad (next test).
    assert np.abs(a[:, 1] - b[:, 1]).max() < 1e-8
    assert np.abs(a[:, 2] - b[:, 2]).max() < 1e-8


def test_time_domain_controller_does_not():
    _, a = _by_depth(60, "time", "0.1 /min")
    _, b = _by_depth(240, "time", "0.1 /min")
    assert np.abs(a[:, 1] - b[:, 1]).max() > 1e-3
    assert np.abs(a[:, 2] - b[:, 2]).max() > 1e-3


@pytest.mark.parametrize("basis", ["physical", "per-a"])
def test_depth_margins_in_feet_are_rop_invariant_and_match_the_time_loop(basis):
    rows = {}
    for rop in (60.0, 240.0):
        s = load_scenario(TABLE3, {"tool.rop": f"{rop} ft/hr", "controller.domain": "depth",
                                   "controller.gain_basis": basis, "controller.kii": "0.03 /ft",
                                   "controller.kia": "0.03 /ft", "controller.kpi": 10.0,
                                   "controller.kpa": 10.0})[0]
        rows[rop] = loop_margin_row(s)
        # the same loop in time (s_t = V s, k_i per min = k_i per ft * V, g = V g_d): its
        # closed-form delay margin in min is the depth loop's ft / V
        v = rop / 60.0
        gd = 1.0 if basis == "per-a" else s.tool.kdls_rad_per_ft
        m = pi_loop_margins(np.array([v * gd]), np.array([10.0]), np.array([0.03 * v]),
                            np.array([0.0]), np.array([s.tool.delay0_min]))
        assert rows[rop]["inc_delay_margin_min"] == pytest.approx(m["delay_margin_min"][0],
                                                                  rel=1e-12)
        assert rows[rop]["sensor_offset_ft"] == pytest.approx(14.997, rel=1e-14)
    assert rows[60.0]["inc_delay_margin_ft"] == pytest.approx(rows[240.0]["inc_delay_margin_ft"],
                                                              rel=1e-13)
    assert rows[60.0]["inc_delay_margin_min"] == pytest.approx(
        4.0 * rows[240.0]["inc_delay_margin_min"], rel=1e-13)


def test_time_domain_margin_in_feet_is_minutes_times_rop():
    s = load_scenario(TABLE3)[0]
    from drillctl.stability.run_margins import margin_columns
    c = margin_columns([s])
    assert c["inc_delay_margin_ft"][0] == pytest.approx(
        c["inc_delay_margin_min"][0] * 200.0 / 60.0, rel=1e-15)


# ------------------------------------------------------------------------ Smith predictor

def _step_response(plant_delay_min, model_delay_min, kdls_factor=1.0, model_scale=1.0,
                   duration="2000 min", predictor="smith"):
    """Inclination loop only (azimuth gains 0), small step, no formation: the linear loop.
    The plant's K_dls is ``kdls_factor`` times Table 3's, the model's ``model_scale`` times
    the plant's; physical gains equal to the per-a Table 3 PI at Table 3's K_dls
    (g k_p = 0.15 /min, g k_i = 0.01 /min^2)."""
    s = load_scenario(TABLE3, {
        "controller.kind": "pi", "controller.kpi": 0.15 / A, "controller.kii": f"{0.01 / A} /min",
        "controller.kpa": 0.0, "controller.kia": "0 /min", "controller.predictor": predictor,
        "controller.predictor_kdls_scale": model_scale,
        "controller.predictor_delay_scale": model_delay_min / plant_delay_min,
        "tool.kdls": f"{8.0 * kdls_factor} deg/100ft", "tool.delay": f"{plant_delay_min} min",
        "target.inc_offset": "0.0001 rad", "target.azi_offset": "0 rad",
        "disturbance.drop_rate": "0 deg/100ft", "disturbance.turn_rate": "0 deg/100ft",
        "solver.duration": duration, "solver.step": "0.05 min", "solver.record_every": "1 min"})[0]
    r = simulate_batch([s])
    return r.status[0], s.target.inc_rad - r.rec[0, :, 1]


def test_nominal_predictor_is_the_delay_free_loop():
    # s^2 + 0.15 s + 0.01: Hurwitz; with the model equal to the plant the delay drops out
    m = smith_margins(1.0, 0.15, 0.01, 0.0, TAU, 1.0, TAU)
    assert m.stable and m.rhp_roots == 0
    # a destabilising PI (k_i < 0 fails Routh) stays unstable whatever the delay
    assert not smith_margins(1.0, 0.15, -0.01, 0.0, TAU, 1.0, TAU).stable


@pytest.mark.parametrize("predictor", ["smith", "filtered-smith"])
@pytest.mark.parametrize(("model_gain", "model_delay"), [(1.0, TAU), (1.3, 0.6 * TAU)])
def test_smith_delay_margin_against_simulation(model_gain, model_delay, predictor):
    m = smith_margins(1.0, 0.15, 0.01, 0.0, TAU, model_gain, model_delay,
                      filtered=predictor == "filtered-smith")
    assert m.stable
    # 10 % either side of the exact critical plant delay: the simulated loop decays (by
    # more than 10x over the last half) below it and diverges above it
    st, e = _step_response(0.9 * m.delay_margin, model_delay, model_scale=model_gain,
                           predictor=predictor)
    assert st == "ok" and np.abs(e[-500:]).max() < 0.1 * np.abs(e[1000:1500]).max()
    st, _ = _step_response(1.1 * m.delay_margin, model_delay, model_scale=model_gain,
                           predictor=predictor)
    assert st == "diverged"


@pytest.mark.parametrize("predictor", ["smith", "filtered-smith"])
def test_smith_gain_margin_against_simulation(predictor):
    m = smith_margins(1.0, 0.15, 0.01, 0.0, TAU, 1.0, TAU, filtered=predictor != "smith")
    k = 0.9 * m.gain_margin
    st, e = _step_response(TAU, TAU, k, 1.0 / k, predictor=predictor)
    assert st == "ok" and np.abs(e[-500:]).max() < 1e-12
    k = 1.1 * m.gain_margin
    st, _ = _step_response(TAU, TAU, k, 1.0 / k, predictor=predictor)
    assert st == "diverged"


def test_filtered_predictor_nominal_is_delay_free_and_less_robust():
    plain = smith_margins(1.0, 0.15, 0.01, 0.0, TAU, 1.0, TAU)
    filt = smith_margins(1.0, 0.15, 0.01, 0.0, TAU, 1.0, TAU, filtered=True)
    assert filt.stable and filt.rhp_roots == 0
    assert not smith_margins(1.0, 0.15, -0.01, 0.0, TAU, 1.0, TAU, filtered=True).stable
    # the price of removing the offset: smaller margins to plant delay and gain
    assert filt.delay_margin < plain.delay_margin and filt.gain_margin < plain.gain_margin


def test_predictor_rescues_table3_per_a_pi_but_leaves_the_integrating_plant_offset():
    sets = {"controller.kind": "pi", "controller.gain_basis": "per-a"}
    none = load_scenario(TABLE3, sets)[0]
    smith = load_scenario(TABLE3, {**sets, "controller.predictor": "smith"})[0]
    r = simulate_batch([none, smith])
    assert list(r.status) == ["diverged", "ok"]
    inc, azi = r.rec[1, -1, 1], r.rec[1, -1, 2]
    # the offset of the plain Smith predictor: d_t x rate (steady_offset); the inclination's
    # rate alpha sin(inc) at the final inclination, the azimuth's V_tr / sin(inc0) (the model
    # is linearised at inc0); the transient has decayed to < 1e-6 rad by 400 min
    d = smith.disturbance
    off_i = steady_offset(14.997, d.drop_rate_rad_per_ft * math.sin(inc))
    off_a = steady_offset(14.997, -d.turn_rate_rad_per_ft / math.sin(smith.initial.inc_rad))
    assert inc - smith.target.inc_rad == pytest.approx(off_i, rel=1e-3)
    assert azi - smith.target.azi_rad == pytest.approx(-off_a, rel=1e-3)


def test_filtered_predictor_removes_the_offset():
    s = load_scenario(TABLE3, {"controller.kind": "pi", "controller.gain_basis": "per-a",
                               "controller.predictor": "filtered-smith",
                               "solver.duration": "600 min"})[0]
    r = simulate_batch([s])
    assert list(r.status) == ["ok"]
    # measured 1.8e-14 rad after 600 min (plain predictor: 7.1e-4 and 5.1e-3 rad)
    assert abs(r.rec[0, -1, 1] - s.target.inc_rad) < 1e-9
    assert abs(r.rec[0, -1, 2] - s.target.azi_rad) < 1e-9


@pytest.mark.parametrize("predictor", ["smith", "filtered-smith"])
def test_smith_general_delay_path_matches_the_constant_delay_path(predictor):
    # a ROP "schedule" of two equal segments takes the kernel's general (per-stage sensor
    # time) path, a constant ROP the precomputed-weights path: the same physics, so equal
    # to the interpolation's rounding (measured 1e-15 rad; 1e-11 allows for the different
    # but equivalent delayed-time arithmetic)
    sets = {"controller.kind": "pi", "controller.gain_basis": "per-a",
            "controller.predictor": predictor, "controller.predictor_delay_scale": 0.8,
            "controller.predictor_kdls_scale": 1.2, "solver.duration": "200 min"}
    const = load_scenario(TABLE3, sets)[0]
    sched = load_scenario(TABLE3, {**sets, "tool.rop": [{"t": "0 min", "rop": "200 ft/hr"},
                                                         {"t": "50 min", "rop": "200 ft/hr"}]})[0]
    r = simulate_batch([const, sched])
    assert list(r.status) == ["ok", "ok"]
    np.testing.assert_allclose(r.rec[0, :, 1:3], r.rec[1, :, 1:3], rtol=0, atol=1e-11)


def test_stability_cli_reports_both_domains():
    import json

    from typer.testing import CliRunner

    from drillctl.cli import app
    res = CliRunner().invoke(app, ["stability", "studies/paper-kharitonov.toml", "--json"])
    assert res.exit_code == 0, res.output
    feet = json.loads(res.output)["margins_by_domain"]
    # the depth-domain controller equal to the time-domain one at the scenario's ROP has
    # the same loop there: the same margins (to the rounding of the gain conversion)
    for key in ("inc_delay_margin_ft", "azi_delay_margin_min", "azi_phase_margin_deg"):
        assert feet["depth"][key] == pytest.approx(feet["time"][key], rel=1e-9)
    assert "invariant to the ROP" in feet["note"]
    text = CliRunner().invoke(app, ["stability", "studies/paper-kharitonov.toml"]).output
    assert "delay margin in ft is invariant to the ROP" in text


# ------------------------------------------------------------------- HFM, md_ft

@pytest.mark.parametrize("model", ["lfm", "hfm"])
def test_depth_domain_equals_the_equivalent_time_controller_at_constant_rop(model):
    # with V constant, k_i [1/ft] int e ds = (k_i / V) V int e dt: the depth-domain run with
    # kii = 0.01 /min / V equals the time-domain run (to rounding; 1e-12 rad is ~1e4 ulp of
    # the 0.26 rad attitude, the integrals being summed in a different order of factors)
    f = "studies/paper-table4-hfm.toml" if model == "hfm" else TABLE3
    base = {"solver.duration": "60 min", "tool.rop": "150 ft/hr"}
    v = 150.0 / 60.0
    t = load_scenario(f, base)[0]
    kii, kia = t.controller.kii_per_min, t.controller.kia_per_min
    d = load_scenario(f, {**base, "controller.domain": "depth",
                          "controller.kii": f"{kii / v!r} /ft",
                          "controller.kia": f"{kia / v!r} /ft"})[0]
    r = simulate_batch([t, d])
    assert list(r.status) == ["ok", "ok"]
    np.testing.assert_allclose(r.rec[1, :, 1:3], r.rec[0, :, 1:3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("model", ["lfm", "hfm"])
def test_md_ft_follows_the_rop_schedule(model):
    f = "studies/paper-table4-hfm.toml" if model == "hfm" else TABLE3
    s = load_scenario(f, {"solver.duration": "40 min", "solver.record_every": "1 min",
                          "tool.rop": [{"t": "0 min", "rop": "120 ft/hr"},
                                       {"t": "15 min", "rop": "240 ft/hr"}]})[0]
    r = simulate_batch([s])
    t = r.rec[0, :, 0]
    md = np.where(t <= 15.0, 2.0 * t, 30.0 + 4.0 * (t - 15.0))  # ft, by hand
    np.testing.assert_allclose(r.rec[0, :, L.S_MD], md, rtol=1e-12, atol=1e-9)
    assert "md_ft" in r.timeseries_frame(0).columns


def test_a_run_does_not_depend_on_its_chunk_mates():
    # the kernel integrates 8 runs side by side; predictor, depth-domain and plain runs mixed
    # in one chunk (and over two chunks) give each run exactly what it gives alone
    sets = {"solver.duration": "60 min", "controller.kind": "pi",
            "controller.gain_basis": "per-a"}
    plain = load_scenario(TABLE3, sets)[0]
    smith = load_scenario(TABLE3, {**sets, "controller.predictor": "filtered-smith",
                                   "controller.predictor_delay_scale": 0.9})[0]
    depth = load_scenario(TABLE3, {**sets, "controller.domain": "depth",
                                   "controller.kii": "0.003 /ft", "controller.kia": "0.003 /ft"})[0]
    alone = {k: simulate_batch([s]).rec[0] for k, s in
             (("plain", plain), ("smith", smith), ("depth", depth))}
    mix = [plain, smith, depth] * 4
    r = simulate_batch(mix)
    for i, s in enumerate(mix):
        key = "smith" if s is smith else "depth" if s is depth else "plain"
        np.testing.assert_array_equal(r.rec[i], alone[key])
