"""Kinematic models (eqs 2-9) and the open-loop comparison of Fig 3 (claim C1).

References used here: the models' own equations evaluated by hand, the closed-form
open-loop solutions under a constant input (derived below), and the pointwise bound on
the quasi-bilinear x3 (module docstring of drillctl.models.kinematic).

Closed forms for constant U_inc != 0 and no disturbance (inc moves linearly in time and
d azi / d inc = (U_azi / U_inc) * x3(inc) for every model):
    nonlinear:      azi - azi0 = r (ln tan(inc/2) - ln tan(inc0/2))
    linear:         azi - azi0 = r (inc - inc0) / sin(inc0)
    quasi-bilinear: azi - azi0 = r ((1/s0 + (pi/2) s0)(inc - inc0) + (pi/2)(cos inc - cos inc0))
with r = U_azi / U_inc, s0 = sin(inc0).  These hold for any ROP profile.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drillctl.errors import SimulationError
from drillctl.models import kinematic as km
from drillctl.models.openloop import MODEL_NAMES, run_openloop
from drillctl.scenario import Attitude, Controller, OpenLoop, Scenario, Solver, Tool

#: Fig 3 parameters: K_dls = 10 deg/100 ft, V_rop = 100 ft/hr, azi0 = 2.5 rad.
KDLS_FIG3 = np.deg2rad(10.0) / 100.0
ROP_FIG3 = 100.0 / 60.0
A_FIG3 = KDLS_FIG3 * ROP_FIG3  # 2.909e-3 rad/min
#: Where the quasi-bilinear dx3 is exact: 1/sin^2(inc) = pi/2 (52.9 deg, 127.1 deg).
INC_EXACT_DEG = np.rad2deg(np.arcsin(np.sqrt(2 / np.pi)))


def fig3_scenario(inc0_deg, u_inc, u_azi=0.5, duration_min=600.0, *, saturate=False,
                  rop_schedule=((0.0, ROP_FIG3),)):
    return Scenario(
        name="fig3",
        model="openloop",
        seed=0,
        solver=Solver(duration_min=duration_min, record_every_min=1.0),
        tool=Tool(kdls_rad_per_ft=KDLS_FIG3, rop_schedule=rop_schedule),
        initial=Attitude(np.deg2rad(inc0_deg), 2.5),
        target=Attitude(np.deg2rad(inc0_deg), 2.5),
        controller=Controller(saturate=saturate),
        openloop=OpenLoop(u_inc=u_inc, u_azi=u_azi),
    )


def closed_form_azi(inc, inc0, azi0, u_inc, u_azi):
    r = u_azi / u_inc
    s0 = np.sin(inc0)
    return {
        "nonlinear": azi0 + r * (np.log(np.tan(inc / 2)) - np.log(np.tan(inc0 / 2))),
        "linear": azi0 + r * (inc - inc0) / s0,
        "quasi-bilinear": azi0
        + r * ((1 / s0 + np.pi / 2 * s0) * (inc - inc0) + np.pi / 2 * (np.cos(inc) - np.cos(inc0))),
    }


# --- eqs (2)-(5): control transform and nonlinear model -------------------------------

RNG_U = np.random.default_rng(12345).uniform(-1.5, 1.5, size=(2, 200))


def test_control_transform_unsaturated_reproduces_virtual_controls():
    u_inc, u_azi = RNG_U
    dls, tf, sat = km.control_transform(u_inc, u_azi, KDLS_FIG3, saturate=False)
    # U_dls cos U_tf = K_dls U_inc and U_dls sin U_tf = K_dls U_azi (eq 4-5): rounding only
    np.testing.assert_allclose(dls * np.cos(tf), KDLS_FIG3 * u_inc, rtol=0, atol=1e-15)
    np.testing.assert_allclose(dls * np.sin(tf), KDLS_FIG3 * u_azi, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sat, np.hypot(u_inc, u_azi) > 1)


def test_control_transform_saturation_clips_duty_keeps_direction():
    u_inc, u_azi = RNG_U
    dls, tf, sat = km.control_transform(u_inc, u_azi, KDLS_FIG3, saturate=True)
    duty = np.hypot(u_inc, u_azi)
    assert sat.any() and (~sat).any()
    np.testing.assert_allclose(dls, KDLS_FIG3 * np.minimum(duty, 1.0), rtol=1e-15)
    np.testing.assert_allclose(tf, np.arctan2(u_azi, u_inc), rtol=0, atol=0)
    assert np.all(dls <= KDLS_FIG3 * (1 + 1e-15))


def test_nonlinear_equals_decoupled_model_without_disturbance():
    inc = np.linspace(0.1, 3.0, 200)
    u_inc, u_azi = RNG_U * 0.5  # duty < 1.07; saturate off so eq (4)-(5) is exact
    dls, tf, _ = km.control_transform(u_inc, u_azi, KDLS_FIG3, saturate=False)
    got = km.nonlinear_rhs(inc, dls, tf, ROP_FIG3)
    want = km.decoupled_rhs(inc, u_inc, u_azi, A_FIG3)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-13, atol=1e-18)


def test_nonlinear_disturbance_terms_signs():
    # eq (2): V_dr = alpha sin(inc) drops the inclination; eq (3): V_tr turns left
    inc = np.deg2rad(30.0)
    alpha, vtr = np.deg2rad(1.0) / 100, np.deg2rad(0.5) / 100
    dinc, dazi = km.nonlinear_rhs(inc, 0.0, 0.0, ROP_FIG3, alpha, vtr)
    assert dinc == pytest.approx(-ROP_FIG3 * alpha * 0.5, rel=1e-14)
    assert dazi == pytest.approx(-ROP_FIG3 * vtr / 0.5, rel=1e-14)


def test_linear_model_freezes_operating_point():
    dinc, dazi = km.linear_rhs(0.3, 0.4, A_FIG3, np.deg2rad(30.0))
    assert dinc == pytest.approx(A_FIG3 * 0.3, rel=1e-15)
    assert dazi == pytest.approx(A_FIG3 * 0.4 / 0.5, rel=1e-14)


# --- eqs (6)-(9): quasi-bilinear model --------------------------------------------------


def test_quasi_bilinear_matrices_reproduce_eq8():
    rng = np.random.default_rng(7)
    A, B, M3, M4, M5 = km.quasi_bilinear_matrices(A_FIG3)
    assert A.shape == (5, 5) and all(M.shape == (5, 2) for M in (B, M3, M4, M5))
    assert not A.any()
    for _ in range(50):
        x = rng.normal(size=5)
        u = rng.normal(size=2)
        got = km.bilinear_form_rhs(x, u, A, B, M3, M4, M5)
        want = km.quasi_bilinear_rhs(x, u[0], u[1], A_FIG3)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-18)


def test_quasi_bilinear_m5_is_ma_plus_mb():
    # the paper's M_A carries the x3 row, M_B the x4 row of the x5 term; M5 = M_A + M_B
    _, _, _, _, M5 = km.quasi_bilinear_matrices(1.0)
    m_a = np.zeros((5, 2))
    m_a[2, 0] = -np.pi / 2
    m_b = np.zeros((5, 2))
    m_b[3, 0] = 1.0
    np.testing.assert_array_equal(M5, m_a + m_b)


@pytest.mark.parametrize(
    "inc_deg, exact",
    [(INC_EXACT_DEG, True), (180 - INC_EXACT_DEG, True), (20.0, False), (90.0, False)],
    ids=["52.9deg-exact", "127.1deg-exact", "20deg", "90deg"],
)
def test_quasi_bilinear_derivatives_on_true_manifold(inc_deg, exact):
    inc = np.deg2rad(inc_deg)
    u_inc, u_azi = 0.6, -0.3
    x = km.qb_state(inc, 1.0)
    dx = km.quasi_bilinear_rhs(x, u_inc, u_azi, A_FIG3)
    dinc = A_FIG3 * u_inc
    true = np.array([dinc, A_FIG3 * u_azi / np.sin(inc), -np.cos(inc) / np.sin(inc) ** 2 * dinc,
                     np.cos(inc) * dinc, -np.sin(inc) * dinc])
    keep = [0, 1, 3, 4]  # x1, x2, x4, x5 are exact (chain rule); x3 only where sin^2 = 2/pi
    np.testing.assert_allclose(dx[keep], true[keep], rtol=1e-13, atol=1e-20)
    assert (abs(dx[2] - true[2]) <= 1e-13 * abs(true[2]) + 1e-20) == exact


def test_qb_x3_pointwise_closer_than_frozen():
    # |x3_QB - 1/sin| = |1 - (pi/2) sin sin0| |1/sin - 1/sin0| < |1/sin - 1/sin0| on (0, pi)
    inc = np.deg2rad(np.linspace(1, 179, 357))
    i, i0 = np.meshgrid(inc, inc)
    true = 1 / np.sin(i)
    err_qb = np.abs(km.qb_x3(i, i0) - true)
    err_lin = np.abs(1 / np.sin(i0) - true)
    off = np.abs(np.sin(i) - np.sin(i0)) > 1e-9  # elsewhere both errors are 0
    assert np.all(err_qb[off] < err_lin[off])
    np.testing.assert_allclose(
        err_qb, np.abs(1 - np.pi / 2 * np.sin(i) * np.sin(i0)) * err_lin, rtol=1e-9, atol=1e-12
    )


# --- Fig 3: open-loop comparison ---------------------------------------------------------


@pytest.mark.parametrize(
    "inc0_deg, u_inc, rop_schedule",
    [
        (30.0, 0.5, ((0.0, ROP_FIG3),)),
        (80.0, -0.5, ((0.0, ROP_FIG3),)),
        (60.0, 1.0, ((0.0, ROP_FIG3), (200.0, 0.5 * ROP_FIG3), (333.5, 2 * ROP_FIG3))),
    ],
    ids=["30deg-up", "80deg-down", "60deg-through-90-rop-schedule"],
)
def test_openloop_matches_closed_forms(inc0_deg, u_inc, rop_schedule):
    sc = fig3_scenario(inc0_deg, u_inc, duration_min=450.0, rop_schedule=rop_schedule)
    r = run_openloop(sc)
    inc = r.inc_rad["nonlinear"]
    for name in MODEL_NAMES[1:]:
        # eq (4) is exact: all inclinations coincide (solver rtol 1e-10 on ~1 rad)
        np.testing.assert_allclose(r.inc_rad[name], inc, rtol=0, atol=1e-9)
    want = closed_form_azi(inc, r.inc0_rad, r.azi0_rad, r.u_inc, r.u_azi)
    for name in MODEL_NAMES:
        # rtol 1e-10 of DOP853 on azimuths of a few rad over ~500 steps -> 1e-8 bound
        np.testing.assert_allclose(r.azi_rad[name], want[name], rtol=0, atol=1e-8)
    assert r.t_min[0] == 0.0 and r.t_min[-1] == pytest.approx(450.0)


#: Cases where C1 holds (RMS and max difference).  600 min: with a = 2.9e-3 rad/min and
#: U_inc = 0.5 the inclination moves 50 deg, enough for 1/sin(inc) to change by ~2x.
C1_HOLDS = [
    (30.0, 0.5, 600.0),  # recommended default: 30 -> 80 deg
    (15.0, 0.5, 600.0),  # 15 -> 65 deg
    (80.0, -0.5, 600.0),  # 80 -> 30 deg, dropping
    (127.0, 0.1, 600.0),  # 127 -> 137 deg near the other exact point
    (60.0, 1.0, 600.0),  # 60 -> 160 deg, through horizontal
]


@pytest.mark.parametrize(
    "inc0_deg, u_inc, duration_min", C1_HOLDS,
    ids=["30deg-default", "15deg", "80deg-down", "127deg", "60-160deg"],
)
def test_c1_holds_unsaturated(inc0_deg, u_inc, duration_min):
    r = run_openloop(fig3_scenario(inc0_deg, u_inc, duration_min=duration_min))
    assert r.qb_closer
    assert r.azi_rms_diff_rad["quasi-bilinear"] < r.azi_rms_diff_rad["linear"]
    assert r.azi_max_diff_rad["quasi-bilinear"] < r.azi_max_diff_rad["linear"]
    # the effect is visible: the linear model's azimuth is off by more than 0.01 rad
    assert r.azi_max_diff_rad["linear"] > 1e-2


@pytest.mark.parametrize(
    "inc0_deg, u_inc, duration_min",
    [(15.0, 0.5, 600.0), (5.0, 0.1, 400.0), (100.0, 0.5, 600.0), (170.0, -0.5, 600.0)],
    ids=["15-65deg", "5-12deg-near-tie", "100-150deg", "170-120deg"],
)
def test_c1_ratio_within_pointwise_bound(inc0_deg, u_inc, duration_min):
    # On a path on one side of 90 deg, Delta = 1/sin(inc) - 1/sin(inc0) keeps its sign and
    # the QB x3 error is (1 - c) Delta with c = (pi/2) sin(inc) sin(inc0) in (0, pi/2), the
    # linear one is Delta.  So |azi error QB| <= max|1 - c| |azi error linear| at every t,
    # and, where c < 1 throughout, also >= (1 - c_max) |azi error linear|.  The advantage
    # vanishes as inc -> 0 (the QB x3 then barely moves).
    r = run_openloop(fig3_scenario(inc0_deg, u_inc, duration_min=duration_min))
    inc = r.inc_rad["nonlinear"]
    assert np.all(inc < np.pi / 2) or np.all(inc > np.pi / 2)
    c = np.pi / 2 * np.sin(inc) * np.sin(r.inc0_rad)
    ratio = r.azi_rms_diff_rad["quasi-bilinear"] / r.azi_rms_diff_rad["linear"]
    assert ratio <= np.max(np.abs(1 - c)) + 1e-9
    if c.max() < 1:
        assert ratio >= 1 - c.max() - 1e-9


def test_c1_fails_in_max_difference_on_long_path_through_90deg():
    # 50 -> 170 deg (U_inc = 1 for 720 min): the frozen model's x3 error changes sign and
    # partly cancels in the azimuth integral; the QB RMS is still smaller, its maximum not.
    r = run_openloop(fig3_scenario(50.0, 1.0, duration_min=720.0))
    assert r.azi_rms_diff_rad["quasi-bilinear"] < r.azi_rms_diff_rad["linear"]
    assert r.azi_max_diff_rad["quasi-bilinear"] > r.azi_max_diff_rad["linear"]


def test_c1_fails_with_saturation():
    # duty sqrt(2) clipped to 1 in the nonlinear model only: eqs (4)-(5) and (8) do not
    # model saturation, and here the frozen linear model happens to be closer.
    r = run_openloop(fig3_scenario(80.0, -1.0, 1.0, 600.0, saturate=True))
    assert r.saturated
    assert r.azi_rms_diff_rad["quasi-bilinear"] > r.azi_rms_diff_rad["linear"]


def test_c1_tie_without_inclination_input():
    # U_inc = 0: the inclination is constant, all three models coincide
    r = run_openloop(fig3_scenario(40.0, 0.0, 0.5, 400.0))
    for name in MODEL_NAMES[1:]:
        np.testing.assert_allclose(r.azi_rad[name], r.azi_rad["nonlinear"], rtol=0, atol=1e-9)
    want = 2.5 + A_FIG3 * 0.5 * r.t_min / np.sin(np.deg2rad(40.0))
    np.testing.assert_allclose(r.azi_rad["nonlinear"], want, rtol=0, atol=1e-9)


def test_openloop_to_frame():
    r = run_openloop(fig3_scenario(30.0, 0.5, duration_min=100.0))
    df = r.to_frame()
    assert list(df.columns) == [
        "t_min", "inc_nonlinear_rad", "azi_nonlinear_rad", "inc_linear_rad", "azi_linear_rad",
        "inc_qb_rad", "azi_qb_rad",
    ]
    assert len(df) == 101
    np.testing.assert_array_equal(df["azi_qb_rad"].to_numpy(), r.azi_rad["quasi-bilinear"])


def test_openloop_result_is_frozen():
    r = run_openloop(fig3_scenario(30.0, 0.5, duration_min=10.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.u_inc = 1.0  # type: ignore[misc]


def test_openloop_singularity_is_an_error():
    # 170 deg + 0.5 * a * 600 min passes 180 deg where eq (3) is singular
    with pytest.raises(SimulationError, match="singular"):
        run_openloop(fig3_scenario(170.0, 0.5, duration_min=600.0))
