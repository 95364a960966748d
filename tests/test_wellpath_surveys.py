"""MWD surveys in the LFM kernel: stations every interval, taken when the sensor reaches
them, each the attitude the bit had at the station's depth plus bias and noise, held by the
controller until the next.

References: the run's own recorded attitude (recorded every step, interpolated linearly to
the station's time: the error is |inc''| h^2 / 8 ~ 1e-10 rad at h = 0.01 min), the ROP
schedule's closed-form depth for the times, and the survey stream's draws.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest

from drillctl import scenario as sc
from drillctl.errors import SpecError
from drillctl.kernels import layout as L
from drillctl.packing import survey_stations
from drillctl.simulate import simulate
from drillctl.spec import Source, scenario_from_raw
from drillctl.wellpath.survey import Survey, draw

DEG = math.pi / 180.0
H = 0.01


def _scenario(survey: Survey | None, seed: int = 3, **kw) -> sc.Scenario:
    base = sc.Scenario(
        name="surv", model="lfm", seed=seed,
        solver=sc.Solver(duration_min=90.0, step_min=H, record_every_min=H),
        tool=sc.Tool(kdls_rad_per_ft=8 * DEG / 100,
                     rop_schedule=((0.0, 200 / 60), (40.0, 120 / 60)), sensor_offset_ft=15.0),
        initial=sc.Attitude(20 * DEG, 40 * DEG), target=sc.Attitude(23 * DEG, 44 * DEG),
        disturbance=sc.Disturbance(1 * DEG / 100, 0.5 * DEG / 100),
        controller=sc.Controller(kpi=0.1, kii_per_min=0.005, kpa=0.1, kia_per_min=0.005,
                                 gain_basis="per-a"),
        start=sc.StartPoint(1000.0), survey=survey)
    return dc.replace(base, **kw)


def _held(rec):
    """(record index where the controller's measurement changes, the new value) of a run."""
    m = rec[:, L.S_INC_M]
    j = np.flatnonzero(np.diff(m) != 0.0) + 1
    return j, rec[j, L.S_INC_M], rec[j, L.S_AZI_M]


@pytest.mark.parametrize("noise", [False, True])
def test_stations_are_the_attitude_at_their_depth_plus_the_errors(noise):
    sv = Survey(40.0, 0.1 * DEG, 0.5 * DEG, 0.05 * DEG, -0.2 * DEG) if noise else Survey(40.0)
    s = _scenario(sv)
    rec = simulate(s).rec[0]
    st = survey_stations(s)
    # stations from the start depth every 40 ft that the sensor reaches: drilled
    # 200 ft/hr * 40 min + 120 ft/hr * 50 min = 233.3 ft, minus the 15 ft offset
    assert np.all(simulate(s).status == "ok")
    assert st.shape[0] == int((233.333 - 15.0) // 40.0) + 1
    # the sensor reaches station j (depth 40 j ft drilled) with the bit 15 ft deeper
    np.testing.assert_allclose(st[:, L.SV_TAKE], [(40 * j + 15) / (200 / 60) if
                                                  40 * j + 15 <= 8000 / 60 else
                                                  40 + (40 * j + 15 - 8000 / 60) / 2.0
                                                  for j in range(st.shape[0])], rtol=1e-12)
    t = rec[:, L.S_T]
    # each station is held from the first step starting at or after its time, until the next
    j = np.round(np.ceil(st[:, L.SV_TAKE] / H - 1e-9)).astype(int)
    inc_m, azi_m = rec[j, L.S_INC_M], rec[j, L.S_AZI_M]
    changes, _, _ = _held(rec)
    # (without noise station 0 reads the attitude at t = 0, the initial one: no change)
    np.testing.assert_array_equal(changes, j[1:] if not noise else j)
    inc_true = np.interp(st[:, L.SV_MEAS], t, rec[:, L.S_INC])
    azi_true = np.interp(st[:, L.SV_MEAS], t, rec[:, L.S_AZI])
    d_inc, d_azi = draw(sv, s.seed, st.shape[0])
    np.testing.assert_allclose(inc_m - inc_true, d_inc, rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(azi_m - azi_true, d_azi, rtol=0.0, atol=1e-8)
    # before the first station the controller holds the initial attitude
    assert (rec[: j[0], L.S_INC_M] == s.initial.inc_rad).all()
    assert (rec[: j[0], L.S_AZI_M] == s.initial.azi_rad).all()


def test_noise_is_the_runs_own_stream():
    sv = Survey(30.0, 0.1 * DEG, 0.5 * DEG)
    a = simulate(_scenario(sv, seed=5)).rec[0]
    b = simulate(_scenario(sv, seed=5)).rec[0]
    c = simulate(_scenario(sv, seed=6)).rec[0]
    np.testing.assert_array_equal(a, b)  # same file and seed: bit for bit
    assert not np.array_equal(a[:, L.S_INC_M], c[:, L.S_INC_M])
    # the random formation's draws (default_rng(seed)) do not move with the survey stream
    rnd = sc.Disturbance(random=sc.RandomFormation(20.0, 0.5 * DEG / 100, 0.5 * DEG / 100))
    from drillctl.packing import formation_schedule
    assert formation_schedule(_scenario(sv, disturbance=rnd)) == \
        formation_schedule(_scenario(None, disturbance=rnd))


def test_a_run_in_a_batch_is_the_run_alone():
    sv = Survey(30.0, 0.1 * DEG, 0.5 * DEG)
    runs = [_scenario(sv, seed=k) for k in range(3)] + [_scenario(None)]
    batch = simulate.__globals__["simulate_batch"](runs).rec
    for k, s in enumerate(runs):
        np.testing.assert_array_equal(batch[k], simulate(s).rec[0])


def _raw(**survey):
    return {"tool": {"kdls": "8 deg/100ft", "rop": "200 ft/hr"},
            "initial": {"inc": "20 deg", "azi": "40 deg"}, "survey": survey}


def test_survey_section_parses():
    s = scenario_from_raw(_raw(interval="90 ft", inc_noise="0.1 deg", azi_noise="0.5 deg",
                               azi_bias="-0.2 deg"), Source("s.toml", ""))
    assert s.survey == Survey(90.0, 0.1 * DEG, 0.5 * DEG, 0.0, -0.2 * DEG)
    assert scenario_from_raw({k: v for k, v in _raw().items() if k != "survey"},
                             Source("s.toml", "")).survey is None


@pytest.mark.parametrize("extra, key, words", [
    ({"inc_noise": "0.1 deg"}, "survey.interval", "needs survey stations"),
    ({"interval": "0 ft"}, "survey.interval", "positive"),
    ({"interval": "90 deg"}, "survey.interval", "length"),
    ({"interval": "90 ft", "azi_noise": "-1 deg"}, "survey.azi_noise", "non-negative"),
    ({"interval": "90 ft", "inc_noise": "0.1"}, "survey.inc_noise", "unit"),
    ({"interval": "90 ft", "azi_nois": "1 deg"}, "survey.azi_nois", "azi_noise"),
])
def test_bad_survey_input(extra, key, words):
    with pytest.raises(SpecError) as exc:
        scenario_from_raw(_raw(**extra), Source("s.toml", ""))
    assert exc.value.key == key and words in str(exc.value), str(exc.value)


def test_hfm_cycles_take_the_latest_station():
    sv = Survey(40.0, 0.1 * DEG, 0.5 * DEG, 0.05 * DEG, -0.2 * DEG)
    s = _scenario(sv, model="hfm", solver=sc.Solver(duration_min=60.0, step_min=1 / 60,
                                                     record_every_min=1 / 60,
                                                     servo_step_s=1e-3))
    rec = simulate(s).rec[0]
    assert np.isfinite(rec[:, L.S_T]).all()
    st = survey_stations(s)
    t = rec[:, L.S_T]
    # held from the first 10 s cycle start at or after the take (records every 1 s: the
    # cycle start is a record), until the next station
    j = np.round(np.ceil(st[:, L.SV_TAKE] * 6.0 - 1e-9) * 10.0).astype(int)  # record index
    changes, _, _ = _held(rec)
    np.testing.assert_array_equal(changes, j)
    # the kernel's history is sampled every 1 s, at the records: the same linear reading
    inc_true = np.interp(st[:, L.SV_MEAS], t, rec[:, L.S_INC])
    azi_true = np.interp(st[:, L.SV_MEAS], t, rec[:, L.S_AZI])
    d_inc, d_azi = draw(sv, s.seed, st.shape[0])
    np.testing.assert_allclose(rec[j, L.S_INC_M] - inc_true, d_inc, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(rec[j, L.S_AZI_M] - azi_true, d_azi, rtol=0.0, atol=1e-10)


def test_survey_is_refused_open_loop_and_with_a_predictor():
    raw = _raw(interval="90 ft")
    for extra, words in (({"study": {"model": "openloop"}}, "closed-loop model"),
                         ({"controller": {"predictor": "smith"}}, "Smith predictor")):
        with pytest.raises(SpecError) as exc:
            scenario_from_raw({**raw, **extra}, Source("s.toml", ""))
        assert exc.value.key == "survey" and words in exc.value.message


def test_the_shipped_plan_following_study_shares_noise_across_controllers():
    from pathlib import Path

    from drillctl.simulate import simulate_batch
    from drillctl.study.plan import load_study, point_scenarios

    study = load_study(Path(__file__).resolve().parents[1] / "studies" / "plan-following.toml")
    assert len(study) >= 500
    n_samples = study.design.n_samples
    by_sample: dict[int, list] = {}
    for i, s in enumerate(point_scenarios(study)):  # point = grid_index * n_samples + sample
        if i % n_samples > 1:
            continue  # samples 0 and 1 of each controller
        assert s.plan is not None and s.survey.interval_ft == 90.0
        by_sample.setdefault(i % n_samples, []).append(s)
    pair = by_sample[0]
    assert sorted((s.controller.kind, s.plan.guidance) for s in pair) == [
        ("pi", "attitude"), ("pi", "position"), ("qbpi", "attitude"), ("qbpi", "position")]
    # grid points (the controllers and guidance laws) share the sample's seed, hence its
    # survey noise
    a, *rest = (survey_stations(s) for s in pair)
    for b in rest:
        np.testing.assert_array_equal(a, b)
    other = survey_stations(by_sample[1][0])
    n = min(len(a), len(other))
    assert not np.array_equal(a[:n, L.SV_DINC], other[:n, L.SV_DINC])  # samples: independent
    short = [dc.replace(s, solver=dc.replace(s.solver, duration_min=100.0)) for s in pair]
    assert (simulate_batch(short).status == "ok").all()
