"""High-fidelity model kernel: drilling cycle (eqs 10-13), servo (Fig 5), attitude (eqs 2-3).

References: the cycle's switch time recomputed from eqs (10)-(13); the switched servo
ODE of Fig 5 written out here and solved with scipy's DOP853 at tight tolerance; the
continuous-time low-fidelity model (controller continuous, delay by the method of steps)
solved with scipy as well.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drillctl.kernels import layout as L
from drillctl.kernels.control import rop_segment, sensor_time_min
from drillctl.kernels.cycle import cycle_switch_s, hfm_cycle_openloop
from drillctl.kernels.hfm import simulate_hfm_batch

DEG = math.pi / 180.0
ROP_FT_PER_MIN = 200.0 / 60.0  # Table 4: 200 ft/hr
KDLS = 8.0 * DEG / 100.0  # Table 4: 8 deg/100 ft
ALPHA = 1.0 * DEG / 100.0  # Table 4: V_dr = 1 deg/100 ft read as alpha (docs/paper.md 3.11)
VTR = 0.5 * DEG / 100.0  # Table 4: V_tr = 0.5 deg/100 ft
TABLE4_SERVO = (0.05, 1.0, 0.5, 6.0)  # T_a [s], k_p [1/s], k_vp, k_vi [1/s]
W_HAT = 2.0 * math.pi  # rad/s


def table4_params(n=1, **columns):
    """Table 4 case (70 deg / 70 deg, +0.015 rad steps, QBPI), per-a gains, params rows."""
    p = np.full((n, L.N_PARAMS), np.nan)
    p[:, L.INC0] = p[:, L.AZI0] = 70.0 * DEG
    p[:, L.R_INC] = p[:, L.R_AZI] = 70.0 * DEG + 0.015
    p[:, L.KDLS] = KDLS
    p[:, L.D_T] = 14.997
    p[:, L.DELAY] = np.nan
    p[:, L.KPI], p[:, L.KII], p[:, L.KPA], p[:, L.KIA] = 0.15, 0.01, 0.13, 0.01
    p[:, L.GAIN_SCALE] = 1.0 / (ROP_FT_PER_MIN * KDLS * 1.0)  # per-a: 1/(a * 1 min)
    p[:, L.COMP] = L.COMP_QB
    p[:, L.SAT] = 1.0
    p[:, L.AW] = 1.0
    p[:, L.ERR_BOUND] = 1.0
    p[:, L.TA_S], p[:, L.KP_S], p[:, L.KVP], p[:, L.KVI_S] = TABLE4_SERVO
    p[:, L.CYCLE_S] = 10.0
    p[:, L.NUTATE_S] = W_HAT
    for name, value in columns.items():
        p[:, getattr(L, name)] = value
    return p


def schedules(n, rop=((0.0, ROP_FT_PER_MIN),), dist=((0.0, ALPHA, VTR),)):
    rop_t = np.tile([r[0] for r in rop], (n, 1))
    rop_v = np.tile([r[1] for r in rop], (n, 1))
    dist_t = np.tile([d[0] for d in dist], (n, 1))
    dist_a = np.tile([d[1] for d in dist], (n, 1))
    dist_v = np.tile([d[2] for d in dist], (n, 1))
    return (
        rop_t, rop_v, np.full(n, len(rop), np.int64),
        dist_t, dist_a, dist_v, np.full(n, len(dist), np.int64),
    )  # fmt: skip


def run(params, duration_min, step_s, rec_every_min=0.5, **sched):
    return simulate_hfm_batch(
        params, *schedules(params.shape[0], **sched), duration_min, step_s, rec_every_min
    )


# --- one drilling cycle ------------------------------------------------------------------

# (duty, Uhat_tf(k-1), Uhat_tf(k), t_cycle [s])
CYCLES = {
    "half": (0.5, 0.0, 1.0, 10.0),
    "low-duty": (0.2, 0.3, -2.5, 10.0),
    "high-duty": (0.8, -1.0, 2.0, 10.0),
    "tiny-duty": (0.05, 0.0, 3.0, 10.0),
    "near-full": (0.97, 0.0, -3.0, 10.0),
    "same-toolface": (0.5, 1.0, 1.0, 10.0),
    "long-cycle": (0.5, 0.0, 1.0, 40.0),
    "full-clipped-at-start": (1.0, 2.0, 0.0, 10.0),
    "zero-clipped-at-end": (0.0, 0.0, 1.0, 10.0),
}


def _switch_reference(duty, tf_prev, tf_now, cycle_s, w_hat):
    t_neutral = cycle_s * (1.0 - duty)  # eq (10)
    alpha_tf = w_hat * t_neutral - tf_now + tf_prev  # eq (13)
    du = (alpha_tf + math.pi) % (2 * math.pi) - math.pi  # eq (12), in [-pi, pi)
    return float(np.clip(t_neutral - du / w_hat, 0.0, cycle_s)), du  # eq (11), clipped


@pytest.mark.parametrize("case", list(CYCLES.values()), ids=list(CYCLES))
def test_switch_time_eqs_10_to_13(case):
    duty, tf_prev, tf_now, cycle_s = case
    expected, du = _switch_reference(duty, tf_prev, tf_now, cycle_s, W_HAT)
    assert cycle_switch_s(cycle_s, W_HAT, duty, tf_prev, tf_now) == pytest.approx(
        expected, abs=1e-12
    )
    # unclipped: an ideal toolface spun at w_hat from Uhat(k-1) arrives at Uhat(k)
    if 0.0 < expected < cycle_s:
        arrival = tf_prev + W_HAT * expected - tf_now
        assert abs(math.remainder(arrival, 2 * math.pi)) < 1e-9


def _servo_reference(duty, tf_prev, tf_now, cycle_s, switch_s):
    """Fig 5 written out, solved by DOP853; states w, z, phi, int cos, int sin."""
    ta, kp, kvp, kvi = TABLE4_SERVO

    def rhs(_t, y, position, target):
        w, z, phi = y[:3]
        wd = kp * (target - phi) if position else W_HAT
        u = kvp * (wd - w) + kvi * z
        return [(u - w) / ta, wd - w, w, math.cos(phi), math.sin(phi)]

    opts = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-12, "dense_output": True}
    y0 = [0.0, 0.0, tf_prev, 0.0, 0.0]
    sols = []
    if switch_s > 0.0:
        sols.append(solve_ivp(rhs, (0.0, switch_s), y0, args=(False, 0.0), **opts))
        y0 = sols[-1].y[:, -1]
    phi_sw = y0[2]
    target = phi_sw + math.remainder(tf_now - phi_sw, 2 * math.pi)  # unwrapped demand
    if switch_s < cycle_s:
        sols.append(solve_ivp(rhs, (switch_s, cycle_s), y0, args=(True, target), **opts))
    y_end = sols[-1].y[:, -1]
    # transient: int |phi - phi_ideal| dt, phi_ideal = Uhat(k-1) + w_hat t, then Uhat(k)
    t = np.linspace(0.0, cycle_s, 200001)
    phi = np.concatenate([s.sol(t[(t >= s.t[0]) & (t < s.t[-1])])[2] for s in sols])
    phi = np.append(phi, y_end[2])
    # neutral phase: against the ideal ramp delayed by the velocity loop's steady ramp lag
    # w_hat / k_vi (eq 19: 1 - G(s) ~ s / k_vi), which turns the partial revolution
    # but does not change its bound; bias phase: against Uhat(k)
    lag = W_HAT / kvi
    ideal = np.where(t < switch_s, tf_prev + W_HAT * t - lag, tf_now)
    dev = np.abs(np.remainder(phi - ideal + math.pi, 2 * math.pi) - math.pi)
    transient = float(np.sum(0.5 * (dev[1:] + dev[:-1]) * np.diff(t)))
    in_range = all(np.all(np.abs(target - s.y[2]) < math.pi) for s in sols[1:])
    return y_end[3] / cycle_s, y_end[4] / cycle_s, transient, in_range


@pytest.mark.parametrize("case", list(CYCLES.values()), ids=list(CYCLES))
def test_cycle_net_curvature(case):
    """Net curvature of a cycle = duty * K_dls towards Uhat(k), within a justified bound.

    Ideal toolface (perfect servo): the neutral phase spins from Uhat(k-1) for ``sw`` s
    (partial revolution: |int e^{i phi}| <= 2 / w_hat) and the bias phase lasts
    ``t_cycle - sw``, which differs from t_bias by |t_neutral - sw| <= |dU| / w_hat
    (eq 11, or less when clipped).  So |mean - duty e^{i Uhat}| <= (2 + |dU|)/(w_hat
    t_cycle) [note: the 2/(w_hat t_cycle) partial revolution *plus* the Delta t_neutral
    change of the bias length].  The real servo adds at most (1/t_cycle) int |phi -
    phi_cmp| dt (|e^{ia} - e^{ib}| <= |a - b|), computed from the independent ODE solution,
    with phi_cmp the ideal ramp lagging by w_hat/k_vi in the neutral phase (a constant lag
    only turns the partial revolution) and Uhat(k) in the bias phase: the spin-up and
    stopping transients.  Measured for Table 4 at 10 s: errors 0.003-0.18 against bounds
    0.025-0.26 (partial revolution 0.01-0.08 + transients 0.01-0.2).  The kernel's
    trapezoid integrals match the ODE solution to (h w_hat)^2 / 12 (measured <= 5e-8).
    """
    duty, tf_prev, tf_now, cycle_s = case
    step_s = 1e-3
    out = hfm_cycle_openloop(*TABLE4_SERVO, cycle_s, W_HAT, duty, tf_prev, tf_now, step_s)
    sw_ref, du = _switch_reference(duty, tf_prev, tf_now, cycle_s, W_HAT)
    assert abs(out["switch_s"] - sw_ref) <= 0.5 * step_s + 1e-12  # rounded to the step grid

    ref_cos, ref_sin, transient, in_range = _servo_reference(
        duty, tf_prev, tf_now, cycle_s, out["switch_s"]
    )
    assert in_range  # the position-error wrap was not needed by the reference
    trapezoid_tol = (step_s * W_HAT) ** 2 / 12.0 + 1e-9
    assert abs(out["mean_cos"] - ref_cos) < trapezoid_tol
    assert abs(out["mean_sin"] - ref_sin) < trapezoid_tol

    err = math.hypot(
        out["mean_cos"] - duty * math.cos(tf_now), out["mean_sin"] - duty * math.sin(tf_now)
    )
    bound = (2.0 + abs(du)) / (W_HAT * cycle_s) + transient / cycle_s + trapezoid_tol
    assert err <= bound


# --- convergence to the continuous-time LFM ---------------------------------------------


def continuous_lfm(p, duration_min, delay_min, t_eval):
    """Eqs (2)-(3) with the continuous QBPI (eqs 56-61, docs/paper.md 3.4), delayed measurement.

    Method of steps: on [k tau, (k+1) tau] the measurement comes from the dense output of
    the previous interval (initial attitude for t - tau <= 0).  DOP853, rtol 1e-11.
    """
    g, k, inc0, azi0 = p[L.GAIN_SCALE], p[L.KDLS], p[L.INC0], p[L.AZI0]
    pieces = []

    def measured(t):
        tm = t - delay_min
        if tm <= 0.0:
            return inc0, azi0
        for a, b, sol in pieces:
            if a <= tm <= b:
                y = sol(tm)
                return y[0], y[1]
        raise AssertionError("history gap")

    def rhs(t, y):
        inc, _azi, zi, za = y
        inc_m, azi_m = measured(t)
        e_inc, e_azi = p[L.R_INC] - inc_m, p[L.R_AZI] - azi_m
        u_inc = g * (p[L.KPI] * e_inc + p[L.KII] * zi)
        x3 = 1.0 / math.sin(inc0) - 0.5 * math.pi * (math.sin(inc_m) - math.sin(inc0))
        u_azi = g * (p[L.KPA] * e_azi + p[L.KIA] * za) / x3
        v = ROP_FT_PER_MIN
        return [
            v * (k * u_inc - ALPHA * math.sin(inc)),
            v / math.sin(inc) * (k * u_azi - VTR),
            e_inc,
            e_azi,
        ]

    y0, t0 = [inc0, azi0, 0.0, 0.0], 0.0
    while t0 < duration_min - 1e-12:
        t1 = min(t0 + delay_min, duration_min)
        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=1e-11, atol=1e-13,
                        dense_output=True)  # fmt: skip
        pieces.append((t0, t1, sol.sol))
        y0, t0 = sol.y[:, -1], t1
    out = np.empty((len(t_eval), 2))
    for i, t in enumerate(t_eval):
        out[i] = next(sol(t)[:2] for a, b, sol in pieces if a <= t <= b)
    return out


CYCLES_S = np.array([40.0, 20.0, 10.0, 5.0])
# Servo time-scale factor for the convergence study: T_a / F, k_p F, k_vi F, w_hat F keeps
# the servo's shape (same damping) and shrinks its transients and the eq (11) duty
# quantum pi/w_hat by F, so that the sample-and-hold error O(t_cycle) dominates.
FAST = 30.0
DURATION_MIN = 120.0  # the largest deviation is in the first hour (the step response)
STEP_S = 2e-3  # exact ZOH servo; trapezoid error (h w_hat F)^2/12 ~ 1e-2 relative per
# step on the nutating part only, which averages out over whole revolutions


@pytest.fixture(scope="module")
def convergence_runs():
    delay_min = 4.5
    n = len(CYCLES_S)
    p = table4_params(2 * n, DELAY=delay_min)
    p[:, L.CYCLE_S] = np.concatenate([CYCLES_S, CYCLES_S])
    fast = slice(n, 2 * n)
    p[fast, L.TA_S] /= FAST
    p[fast, L.KP_S] *= FAST
    p[fast, L.KVI_S] *= FAST
    p[fast, L.NUTATE_S] *= FAST
    rec, status, sat = run(p, DURATION_MIN, STEP_S)
    ref = continuous_lfm(p[0], DURATION_MIN, delay_min, rec[0, :, L.S_T])
    return rec, status, sat, ref


def test_hfm_converges_to_continuous_lfm_first_order(convergence_runs):
    """Sample-and-hold of the controller over t_cycle: error O(t_cycle) (first order).

    Measured (F = 30): max errors 1.87e-3, 9.36e-4, 2.93e-4, 1.46e-4 rad for 40/20/10/5 s,
    pairwise orders 1.00, 1.67, 1.00, least-squares order 1.27.
    """
    rec, status, sat, ref = convergence_runs
    n = len(CYCLES_S)
    assert np.all(status == L.STATUS_OK) and np.all(sat == 0)  # reference is unsaturated
    err = np.max(np.abs(rec[n:, :, L.S_INC : L.S_AZI + 1] - ref), axis=(1, 2))
    assert np.all(np.diff(err) < 0.0)
    order = np.polyfit(np.log(CYCLES_S), np.log(err), 1)[0]
    assert order >= 0.9
    assert err[-1] < 0.02 * 0.015  # 2 % of the 0.015 rad step at t_cycle = 5 s


def test_table4_servo_sets_an_error_floor(convergence_runs):
    """With the Table 4 servo the HFM's extra error grows as the cycle shortens.

    Each cycle carries a servo transient of fixed length (~1 s) and the eq (11) duty
    quantum pi/w_hat = 0.5 s, so their share of the cycle grows like 1/t_cycle: the
    difference between the Table 4 and the 30x faster servo must grow from 20 s down.
    Measured: 6.2e-4, 6.9e-4, 1.31e-3, 2.20e-3 rad (40/20/10/5 s).
    """
    rec, status, _, _ = convergence_runs
    n = len(CYCLES_S)
    assert np.all(status == L.STATUS_OK)
    diff = np.max(np.abs(rec[:n, :, 1:3] - rec[n:, :, 1:3]), axis=(1, 2))
    assert np.all(np.diff(diff[1:]) > 0.0)
    assert np.polyfit(np.log(CYCLES_S), np.log(diff), 1)[0] < -0.3


# --- delay, records, saturation, divergence ---------------------------------------------


def test_depth_based_delay_equals_fixed_delay_for_constant_rop():
    # eq (72): tau = d_t / V_rop; same attitude up to the step resolution of t_m
    v = ROP_FT_PER_MIN
    p = table4_params(2, D_T=4.5 * v)
    p[1, L.DELAY] = 4.5
    rec, status, _ = run(p, 30.0, 5e-3)
    assert np.all(status == L.STATUS_OK)
    np.testing.assert_allclose(rec[0], rec[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "t_min,expected",
    [(2.0, None), (10.0, 10.0 - 12.0 / 3.0), (21.0, 20.0 - (12.0 - 1.0 * 6.0) / 3.0)],
    ids=["before-first-reading", "first-segment", "across-rop-change"],
)
def test_depth_based_measurement_time(t_min, expected):
    # ROP 3 ft/min until 20 min, then 6 ft/min; sensor 12 ft behind the bit.  At 21 min
    # the bit is 6 ft past the 60 ft drilled by 20 min; the sensor sits 6 ft before, at
    # depth 54 ft, drilled at 18 min.  Before depth 12 ft (t = 4 min) t_m <= 0.
    rop_t = np.array([0.0, 20.0])
    rop_v = np.array([3.0, 6.0])
    cum = np.array([0.0, 60.0])
    got = sensor_time_min(t_min, rop_segment(t_min, rop_t, 2), -1.0, 12.0, rop_t, rop_v, cum)
    if expected is None:  # before the first reading: any t_m <= 0 (the initial attitude)
        assert got <= 0.0
    else:
        assert got == pytest.approx(expected, abs=1e-12)


def test_records_layout_and_saturation():
    # Table 4 with physical gains x 400: the duty saturates; the clipped duty never
    # exceeds 1 and the records follow the layout.
    p = table4_params(1, GAIN_SCALE=400.0)
    rec, status, sat = run(p, 20.0, 5e-3, rec_every_min=0.25)
    r = rec[0]
    assert r.shape == (81, L.N_SIGNALS)
    np.testing.assert_allclose(r[:, L.S_T], np.arange(81) * 0.25, atol=1e-12)
    assert status[0] == L.STATUS_OK and sat[0] > 0
    assert np.all(r[:, L.S_DLS] <= KDLS * (1 + 1e-12))
    duty = np.hypot(r[:, L.S_U_INC], r[:, L.S_U_AZI])
    np.testing.assert_allclose(r[:, L.S_DLS], duty * KDLS, rtol=1e-12)
    assert np.all((r[:, L.S_TF] >= -math.pi) & (r[:, L.S_TF] < math.pi))
    assert set(np.unique(r[:, L.S_PHASE])) <= {0.0, 1.0}
    assert r[0, L.S_INC_M] == r[0, L.S_INC] == p[0, L.INC0]


@pytest.mark.parametrize(
    "columns,dist",
    [
        ({"ERR_BOUND": 0.05}, ((0.0, 3.0 * KDLS, VTR),)),  # drop rate beyond the tool
        ({"KPI": np.nan}, ((0.0, ALPHA, VTR),)),  # non-finite control
    ],
    ids=["disturbance-beyond-capability", "non-finite"],
)
def test_divergence_is_flagged(columns, dist):
    p = table4_params(2)
    for name, value in columns.items():
        p[0, getattr(L, name)] = value
    rec, status, _ = run(p, 60.0, 5e-3, dist=dist)
    assert status[0] == L.STATUS_DIVERGED and status[1] == L.STATUS_OK
    t = rec[0, :, L.S_T]
    last = np.flatnonzero(np.isfinite(t))[-1] if np.isfinite(t).any() else -1
    assert last < rec.shape[1] - 1  # stopped early
    assert np.all(np.isnan(rec[0, last + 1 :]))
    assert np.all(np.isfinite(rec[1]))


def test_parallel_batch_equals_serial():
    p = table4_params(3)
    p[:, L.CYCLE_S] = [5.0, 10.0, 20.0]
    sched = schedules(3)
    serial = simulate_hfm_batch(p, *sched, 10.0, 5e-3, 0.5)
    parallel = simulate_hfm_batch(p, *sched, 10.0, 5e-3, 0.5, parallel=True)
    for a, b in zip(serial, parallel, strict=True):
        np.testing.assert_array_equal(a, b)


def test_drift_cycle_mode_keeps_bias_length():
    """CYCLE_DRIFT: the bias phase lasts duty x t_cycle exactly (eq 10), so the time share of
    the bias phase over many cycles equals the demanded duty better than with fixed cycles,
    whose bias phase absorbs Delta t_neutral (duty quantised by the nutation period)."""
    import dataclasses as dc
    from pathlib import Path

    from drillctl.kernels import layout as L
    from drillctl.packing import pack
    from drillctl.spec import load_scenario

    s = load_scenario(Path(__file__).resolve().parents[1] / "studies" / "paper-table4-hfm.toml")[0]
    s = dc.replace(s, controller=dc.replace(s.controller, gain_basis="per-a"),
                   solver=dc.replace(s.solver, duration_min=20.0, record_every_min=0.001))
    shares = {}
    for mode in ("fixed", "drift"):
        sc = dc.replace(s, servo=dc.replace(s.servo, cycle_mode=mode))
        pk = pack([sc])
        rec, status, _ = simulate_hfm_batch(
            pk.params, pk.rop_t_min, pk.rop_ft_per_min, pk.rop_n, pk.dist_t_min,
            pk.dist_alpha_rad_per_ft, pk.dist_vtr_rad_per_ft, pk.dist_n, 20.0, 1e-3, 0.001)
        assert status[0] == L.STATUS_OK
        late = rec[0, :, L.S_T] > 10.0
        bias_share = np.mean(rec[0, late, L.S_PHASE])
        duty = np.mean(rec[0, late, L.S_DLS]) / sc.tool.kdls_rad_per_ft
        shares[mode] = abs(bias_share - duty)
    # drift: only the sampling of a 0.06 s record grid; fixed: up to half a nutation period
    assert shares["drift"] < 0.01 and shares["drift"] < shares["fixed"]
