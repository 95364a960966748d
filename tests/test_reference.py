"""Validation of the independent LFM reference (tests/reference.py) against analytic
solutions and an independent fixed-step DDE integrator written here.

Tolerances: the reference integrates with DOP853 at rtol 1e-11 / atol 1e-13 on states of
order 1 rad over some hundreds of steps, so its global error is ~1e-10; 1e-9 (analytic
comparisons) leaves a 10x margin, 1e-8 (against RK4) also covers RK4's own error, which
is checked separately by step halving.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference import reference_lfm

from drillctl.scenario import Attitude, Controller, Disturbance, Scenario, Solver, Tool

KDLS = np.deg2rad(8.0) / 100.0  # Table 3: 8 deg/100 ft
ROP = 200.0 / 60.0  # Table 3: 200 ft/hr in ft/min
A_REF = KDLS * ROP  # 4.65e-3 rad/min


INC0_DEFAULT = np.deg2rad(30.0)


def scenario(*, inc0=INC0_DEFAULT, azi0=1.0, d_inc=0.0, d_azi=0.0, delay_min=0.0,
             sensor_offset_ft=0.0, alpha=0.0, vtr=0.0, **controller):
    return Scenario(
        name="ref",
        model="lfm",
        seed=0,
        solver=Solver(),
        tool=Tool(kdls_rad_per_ft=KDLS, rop_schedule=((0.0, ROP),), delay_min=delay_min,
                  sensor_offset_ft=sensor_offset_ft),
        initial=Attitude(inc0, azi0),
        target=Attitude(inc0 + d_inc, azi0 + d_azi),
        disturbance=Disturbance(drop_rate_rad_per_ft=alpha, turn_rate_rad_per_ft=vtr),
        controller=Controller(**controller),
    )


def pi_step_closed_form(t, e0, k, kp, ki):
    """Error e(t) and integral z(t) of y' = k (kp e + ki z), z' = e, e = r - y, z(0) = 0.

    e'' + k kp e' + k ki e = 0, e(0) = e0, e'(0) = -k kp e0; z = -(e'/k + kp e) / ki.
    """
    b, c = k * kp, k * ki
    disc = b * b - 4 * c
    if disc == 0.0:
        lam = -b / 2
        c2 = (-b - lam) * e0
        e = (e0 + c2 * t) * np.exp(lam * t)
        de = (c2 + lam * (e0 + c2 * t)) * np.exp(lam * t)
    else:
        sq = np.sqrt(complex(disc))
        l1, l2 = (-b + sq) / 2, (-b - sq) / 2
        c1 = (-b - l2) * e0 / (l1 - l2)
        c2 = e0 - c1
        e = (c1 * np.exp(l1 * t) + c2 * np.exp(l2 * t)).real
        de = (c1 * l1 * np.exp(l1 * t) + c2 * l2 * np.exp(l2 * t)).real
    return e, -(de / k + kp * e) / ki


# --- (a) delay-free inclination loop: s^2 + k kpi s + k kii --------------------------


@pytest.mark.parametrize(
    "basis, kpi, kii, duration",
    [
        ("per-a", 0.15, 0.01, 200.0),  # Table 3 gains per unit a: underdamped (zeta 0.75)
        ("per-a", 1.0, 0.1, 60.0),  # overdamped
        ("per-a", 1.0, 0.25, 60.0),  # critically damped: b^2 = 4c exactly
        ("physical", 0.15, 0.01, 3000.0),  # literal Table 3: zeta 0.05, period ~900 min
    ],
    ids=["per-a-underdamped", "per-a-overdamped", "per-a-critical", "physical-table3"],
)
def test_inclination_loop_delay_free_matches_closed_form(basis, kpi, kii, duration):
    e0 = 0.05
    sc = scenario(d_inc=e0, kind="pi", compensator="none", kpi=kpi, kii_per_min=kii,
                  gain_basis=basis)
    t = np.linspace(0.0, duration, 301)
    r = reference_lfm(sc, t)
    k = 1.0 if basis == "per-a" else A_REF  # loop gain a * g [1/min]
    e, z = pi_step_closed_form(t, e0, k, kpi, kii)
    np.testing.assert_allclose(sc.target.inc_rad - r["inc_rad"], e, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r["zi"], z, rtol=0, atol=1e-9 * max(1.0, duration / 100))
    # azimuth target = initial azimuth: U_azi = 0 and the azimuth never moves
    np.testing.assert_array_equal(r["azi_rad"], sc.initial.azi_rad)
    np.testing.assert_array_equal(r["inc_meas_rad"], r["inc_rad"])


# --- (b) with delay: linear loops against a fixed-step RK4 of the same DDE ----------------


def rk4_pi_dde(y0, r, k, kp, ki, tau, t_end, n_per_tau):
    """RK4 for y' = k (kp (r - y(t - tau)) + ki z), z' = r - y(t - tau), y = y0 for t <= 0.

    Step h = tau / n_per_tau, so the delayed stages fall on grid points (c = 0, 1) or on
    step midpoints (c = 1/2), the latter by cubic Hermite interpolation from y and y' at
    the step's ends (O(h^4), as RK4).  The DDE's breakpoints m tau are grid points; y' is
    continuous for t > 0 (its jump is at t = 0, where the right derivative is used).
    The right-hand side depends on z and the delayed y only, so the stages are explicit.
    Returns the grid and y, z on it.
    """
    h = tau / n_per_tau
    n = int(round(t_end / h))
    y = np.empty(n + 1)
    z = np.empty(n + 1)
    f = np.empty(n + 1)  # y' on the grid
    y[0], z[0] = y0, 0.0

    def rhs(yd, zz):
        e = r - yd
        return k * (kp * e + ki * zz), e

    for i in range(n):
        j = i - n_per_tau  # the step [t_j, t_j+1] is the delayed image of [t_i, t_i+1]
        y_a = y[max(j, 0)]  # history: y = y0 = y[0] for t <= 0
        y_b = y[max(j + 1, 0)]
        if j >= 0:
            y_m = 0.5 * (y[j] + y[j + 1]) + h * (f[j] - f[j + 1]) / 8.0
        else:
            y_m = y0
        k1y, k1z = rhs(y_a, z[i])
        f[i] = k1y
        k2y, k2z = rhs(y_m, z[i] + 0.5 * h * k1z)
        k3y, k3z = rhs(y_m, z[i] + 0.5 * h * k2z)
        k4y, k4z = rhs(y_b, z[i] + h * k3z)
        y[i + 1] = y[i] + h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y)
        z[i + 1] = z[i] + h / 6 * (k1z + 2 * k2z + 2 * k3z + k4z)
    return np.arange(n + 1) * h, y, z


DDE_CASES = [
    # channel, kp, ki, tau [min], t_end [min], inc0 [deg]
    ("inc", 0.15, 0.01, 4.5, 120.0, 30.0),  # Table 3 gains per a with the paper's delay
    ("inc", 0.5, 0.05, 2.0, 60.0, 30.0),
    ("azi", 0.13, 0.01, 4.5, 90.0, 15.0),  # PI at 15 deg: loop gain 3.9, delay-unstable
]


@pytest.mark.parametrize(
    "channel, kp, ki, tau, t_end, inc0_deg", DDE_CASES,
    ids=["inc-table3-4.5min", "inc-fast-2min", "azi-pi-15deg-unstable"],
)
def test_delayed_linear_loop_matches_rk4(channel, kp, ki, tau, t_end, inc0_deg):
    step = 0.015  # rad, the paper's step
    inc0 = np.deg2rad(inc0_deg)
    if channel == "inc":
        sc = scenario(inc0=inc0, d_inc=step, delay_min=tau, kind="pi", compensator="none",
                      kpi=kp, kii_per_min=ki, gain_basis="per-a")
        k = 1.0
    else:
        # inclination at its target with no drop rate stays exactly constant, so the PI
        # azimuth loop is linear with loop gain 1/sin(inc0) (per-a)
        sc = scenario(inc0=inc0, d_azi=step, delay_min=tau, kind="pi", compensator="none",
                      kpa=kp, kia_per_min=ki, gain_basis="per-a")
        k = 1.0 / np.sin(inc0)
    t, y, z = rk4_pi_dde(0.0, step, k, kp, ki, tau, t_end, 200)
    t2, y2, z2 = rk4_pi_dde(0.0, step, k, kp, ki, tau, t_end, 400)
    # RK4 converged: halving the step changes y by far less than the 1e-8 tolerance
    assert np.max(np.abs(y2[::2] - y)) < 1e-10 * max(1.0, np.max(np.abs(y)) / step)
    ref = reference_lfm(sc, t[::50])
    got = ref["inc_rad"] - inc0 if channel == "inc" else ref["azi_rad"] - sc.initial.azi_rad
    scale = max(1.0, np.max(np.abs(y)))  # [rad]; the unstable case grows to ~29 rad
    np.testing.assert_allclose(got, y2[::100], rtol=0, atol=1e-8 * scale)
    zz = ref["zi"] if channel == "inc" else ref["za"]
    np.testing.assert_allclose(zz, z2[::100], rtol=0, atol=1e-8 * scale * t_end)
    # measured = delayed state
    m = ref["t_min"] >= tau
    meas = ref["inc_meas_rad"] if channel == "inc" else ref["azi_meas_rad"]
    ref_d = reference_lfm(sc, ref["t_min"][m] - tau)
    act = ref_d["inc_rad"] if channel == "inc" else ref_d["azi_rad"]
    np.testing.assert_allclose(meas[m], act, rtol=0, atol=1e-12)


def test_eq72_delay_from_sensor_offset_equals_fixed_delay():
    # tau = d_t / V_rop (eq 72): 15 ft at 200 ft/hr = 4.5 min
    common = dict(d_inc=0.015, d_azi=0.015, gain_basis="per-a",
                  alpha=np.deg2rad(1) / 100, vtr=np.deg2rad(0.5) / 100)
    a = reference_lfm(scenario(delay_min=None, sensor_offset_ft=15.0, **common),
                      np.linspace(0, 72, 73))
    b = reference_lfm(scenario(delay_min=4.5, **common), np.linspace(0, 72, 73))
    for key in ("inc_rad", "azi_rad", "zi", "za"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-12)


@pytest.mark.parametrize("compensator", ["none", "quasi-bilinear", "exact"])
def test_constant_disturbances_steady_state_integrators(compensator):
    # Delay-free per-a loop with Table 3 disturbances (alpha = 1, V_tr = 0.5 deg/100 ft):
    # at equilibrium inc = r_inc, azi = r_azi and eqs (2)-(3) need K U_inc = alpha sin(r_inc)
    # and K U_azi = V_tr, with U_inc = g kii zi and U_azi = g kia za * c(r_inc), c the
    # compensator factor.  The loop settles as exp(-0.075 t) (zeta 0.75, wn 0.1 /min), so
    # after 800 min the transient is e^-60: the 1e-9 tolerance is the reference's own.
    alpha, vtr = np.deg2rad(1.0) / 100, np.deg2rad(0.5) / 100
    sc = scenario(inc0=np.deg2rad(15.0), d_inc=0.015, d_azi=0.015, alpha=alpha, vtr=vtr,
                  compensator=compensator, gain_basis="per-a")
    r = reference_lfm(sc, np.array([0.0, 800.0]))
    r_inc = sc.target.inc_rad
    c = {"none": 1.0, "exact": np.sin(r_inc),
         "quasi-bilinear": 1.0 / (1.0 / np.sin(sc.initial.inc_rad)
                                  - np.pi / 2 * (np.sin(r_inc) - np.sin(sc.initial.inc_rad)))}
    g = 1.0 / A_REF
    assert r["inc_rad"][-1] == pytest.approx(r_inc, abs=1e-9)
    assert r["azi_rad"][-1] == pytest.approx(sc.target.azi_rad, abs=1e-9)
    zi_ss = alpha * np.sin(r_inc) / (KDLS * g * 0.01)
    za_ss = vtr / (KDLS * g * 0.01 * c[compensator])
    # zi, za ~ 1 rad min: relative 1e-9
    assert r["zi"][-1] == pytest.approx(zi_ss, rel=1e-9)
    assert r["za"][-1] == pytest.approx(za_ss, rel=1e-9)


# --- (c) C2 flavour: compensated azimuth response independent of the inclination ---------

INCS_DEG = (15.0, 30.0, 60.0, 90.0, 120.0)


@pytest.mark.parametrize("compensator", ["exact", "quasi-bilinear"], ids=["exact", "qb"])
@pytest.mark.parametrize("delay_min", [0.0, 4.5], ids=["no-delay", "delay-4.5min"])
def test_compensated_azimuth_invariant_over_inclination(compensator, delay_min):
    # At a fixed inclination (target = initial, no drop rate) sin(inc_m) = sin(inc0) and
    # the QB x3 = 1/sin(inc0) exactly, so both compensators cancel 1/sin(inc) of eq (3).
    t = np.linspace(0.0, 120.0, 121)
    resp = []
    for inc_deg in INCS_DEG:
        sc = scenario(inc0=np.deg2rad(inc_deg), d_azi=0.015, delay_min=delay_min,
                      kind="qbpi", compensator=compensator, gain_basis="per-a")
        r = reference_lfm(sc, t)
        np.testing.assert_allclose(r["inc_rad"], sc.initial.inc_rad, rtol=0, atol=1e-15)
        resp.append(r["azi_rad"] - sc.initial.azi_rad)
    for other in resp[1:]:
        np.testing.assert_allclose(other, resp[0], rtol=0, atol=1e-9)
    if delay_min == 0.0:
        e, _ = pi_step_closed_form(t, 0.015, 1.0, 0.13, 0.01)
        np.testing.assert_allclose(resp[0], 0.015 - e, rtol=0, atol=1e-9)


def test_uncompensated_azimuth_depends_on_inclination():
    # the counter-check: the PI's loop gain is 1/sin(inc), so its responses differ
    t = np.linspace(0.0, 60.0, 61)
    r15, r90 = (
        reference_lfm(scenario(inc0=np.deg2rad(d), d_azi=0.015, kind="pi", compensator="none",
                               gain_basis="per-a"), t)["azi_rad"]
        for d in (15.0, 90.0)
    )
    assert np.max(np.abs(r15 - r90)) > 1e-3


# --- saturation and anti-windup -------------------------------------------------------------


@pytest.mark.parametrize("antiwindup", ["none", "conditional"])
def test_saturated_inclination_ramp_closed_form(antiwindup):
    # per-a, e0 = 0.2 rad: U_inc = (kpi e + kii zi)/a >> 1, so the duty is clipped to 1 and
    # inc = inc0 + a t exactly (alpha = 0); zi = e0 t - a t^2 / 2 without anti-windup, and
    # frozen at 0 with conditional anti-windup (error and control both positive).
    e0 = 0.2
    sc = scenario(d_inc=e0, kind="pi", compensator="none", saturate=True,
                  antiwindup=antiwindup, gain_basis="per-a")
    t = np.linspace(0.0, 30.0, 61)
    r = reference_lfm(sc, t)
    assert r["saturated"].all()
    np.testing.assert_allclose(r["u_inc"], 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["inc_rad"], sc.initial.inc_rad + A_REF * t, rtol=0, atol=1e-9)
    want_z = np.zeros_like(t) if antiwindup == "conditional" else e0 * t - A_REF * t**2 / 2
    np.testing.assert_allclose(r["zi"], want_z, rtol=0, atol=1e-9)


def test_saturation_limits_curvature_and_antiwindup_reduces_overshoot():
    # a step in both channels large enough to saturate, with the paper's delay
    t = np.linspace(0.0, 200.0, 401)
    out = {}
    for aw in ("none", "conditional"):
        sc = scenario(d_inc=0.1, d_azi=0.1, delay_min=4.5, saturate=True, antiwindup=aw,
                      gain_basis="per-a")
        out[aw] = reference_lfm(sc, t)
        duty = np.hypot(out[aw]["u_inc"], out[aw]["u_azi"])
        assert out[aw]["saturated"].any()
        assert np.all(duty <= 1 + 1e-12)
    overshoot = {aw: np.max(r["inc_rad"]) - (np.deg2rad(30.0) + 0.1) for aw, r in out.items()}
    assert overshoot["conditional"] < overshoot["none"]


def test_reference_rejects_unsupported_cases():
    sc = scenario()
    bad = dataclasses.replace(
        sc, tool=dataclasses.replace(sc.tool, rop_schedule=((0.0, ROP), (10.0, ROP / 2)))
    )
    with pytest.raises(ValueError, match="constant ROP"):
        reference_lfm(bad, np.linspace(0, 1, 3))
