"""Step-response metrics of a simulated run against the analytic response (scipy.signal).

Per-a gains, no delay, no disturbance, inclination step only: the inclination loop is then
exactly linear, theta/r = (k_pi s + k_ii) / (s^2 + k_pi s + k_ii) (time in minutes), so its
step response is known in closed form.  The metrics are recomputed here from that response
on a fine grid, with their definitions written out independently of drillctl.metrics.
Tolerances: times to one record interval (the metrics are computed on the recorded grid),
overshoot to 0.5 %-points (a peak sampled at 0.5 min), integrals to 1e-3 relative
(trapezoidal rule on a 0.5 min grid of a smooth response).
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from drillctl import metrics as M
from drillctl.simulate import simulate
from drillctl.spec import load_scenario

STUDIES = Path(__file__).resolve().parents[1] / "studies"
REC_MIN = 0.5


@pytest.fixture(scope="module", params=[(0.15, 0.01), (0.3, 0.05)], ids=["table3", "faster"])
def case(request):
    kpi, kii = request.param
    s = load_scenario(STUDIES / "paper-table3-lfm.toml")[0]
    s = dc.replace(
        s,
        tool=dc.replace(s.tool, sensor_offset_ft=0.0),
        disturbance=dc.replace(s.disturbance, drop_rate_rad_per_ft=0.0, turn_rate_rad_per_ft=0.0),
        target=dc.replace(s.target, azi_rad=s.initial.azi_rad),
        controller=dc.replace(s.controller, gain_basis="per-a", kpi=kpi, kii_per_min=kii),
        solver=dc.replace(s.solver, duration_min=300.0, record_every_min=REC_MIN),
    )
    res = simulate(s)
    step = s.target.inc_rad - s.initial.inc_rad
    t = np.linspace(0.0, 300.0, 300_001)
    _, y = signal.step(signal.lti([kpi, kii], [1.0, kpi, kii]), T=t)
    return res, t, step * (1.0 - y), step, kpi  # error e(t) = r - theta


def _analytic(t, e, step):
    band = 0.02 * abs(step)
    outside = np.nonzero(np.abs(e) > band)[0]
    settle = t[outside[-1] + 1]
    overshoot = max(0.0, np.max(-e * np.sign(step)) / abs(step) * 100)
    prog = 1 - e / step
    rise = t[np.argmax(prog >= 0.9)] - t[np.argmax(prog >= 0.1)]
    iae = np.trapezoid(np.abs(e), t)
    ise = np.trapezoid(e**2, t)
    s = np.sign(np.where(np.abs(e) > band, e, 0.0))
    s = s[s != 0]
    reversals = int(np.sum(s[1:] != s[:-1]))
    return settle, overshoot, rise, iae, ise, reversals // 2


def test_metrics_match_analytic_step_response(case):
    res, t, e, step, kpi = case
    settle, overshoot, rise, iae, ise, osc = _analytic(t, e, step)
    m = {k: v[0] for k, v in res.metrics.items()}
    assert m["inc_settling_time_min"] == pytest.approx(settle, abs=REC_MIN)
    assert m["inc_overshoot_pct"] == pytest.approx(overshoot, abs=0.5)
    assert m["inc_rise_time_min"] == pytest.approx(rise, abs=2 * REC_MIN)
    assert m["inc_iae_rad_min"] == pytest.approx(iae, rel=1e-3)
    # trapezoidal rule on the record grid: error ~ h^2/12 |f'(T) - f'(0)| with f = e^2,
    # f'(0) = 2 e e' = -2 k_pi step^2 [1/min] (the fast start dominates); bound with a factor 2
    assert m["inc_ise_rad2_min"] == pytest.approx(ise, abs=REC_MIN**2 / 3 * abs(kpi) * step**2)
    assert m["inc_oscillations"] == osc
    assert bool(m["inc_converged"]) is True
    assert m["inc_final_abs_error_rad"] < 0.02 * abs(step)
    assert m["inc_max_abs_error_rad"] == pytest.approx(abs(step), rel=1e-12)


def test_hold_channel_uses_floor_band(case):
    """The azimuth has a zero step (attitude hold): its band is the floor, it stays there."""
    res, *_ = case
    assert res.metrics["azi_max_abs_error_rad"][0] < M.BAND_FLOOR_RAD
    assert bool(res.metrics["azi_converged"][0])
    assert np.isnan(res.metrics["azi_overshoot_pct"][0])


def test_diverged_run_is_not_converged():
    t = np.arange(0, 10.5, 0.5)
    theta = np.where(t < 5, 0.1 * t, np.nan)[None, :]
    out = M.channel_metrics(t, theta, np.array([0.3]), np.array([0.0]))
    assert not out["converged"][0] and np.isnan(out["settling_time_min"][0])
    assert out["max_abs_error_rad"][0] == pytest.approx(0.3)


def _reversals_loop(e_row, band):
    """Straightforward per-sample count of side changes with hysteresis (the definition)."""
    prev, rev = 0, 0
    for x in e_row:
        s = 0 if not np.isfinite(x) else (1 if x > band else (-1 if x < -band else 0))
        if s != 0 and prev != 0 and s != prev:
            rev += 1
        if s != 0:
            prev = s
    return rev


@pytest.mark.parametrize("seed", range(5), ids=lambda s: f"seed{s}")
def test_oscillation_count_matches_its_definition(seed):
    """The vectorised count equals a plain loop over the samples, on noisy damped
    oscillations (noise of the order of the band), with and without a divergence tail."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 400.5, 0.5)
    n = 40
    period = rng.uniform(5, 60, n)[:, None]
    theta = 0.015 * (1 - np.exp(-t / 80) * np.cos(2 * np.pi * t / period))
    theta = theta + rng.normal(0, 3e-4, theta.shape)
    theta[::3, 500:] = np.nan
    out = M.channel_metrics(t, theta, np.full(n, 0.015), np.zeros(n))
    band = 0.02 * 0.015
    expected = [_reversals_loop(0.015 - theta[i], band) // 2 for i in range(n)]
    assert list(out["oscillations"]) == expected
