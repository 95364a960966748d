"""The surveyed path of a run and its position error: closed forms and a Monte Carlo.

* A straight hold drilled open loop (all gains 0, no formation): the stations' measured
  attitude is the true one plus the survey's bias, so the surveyed path is straight along
  the biased direction and surveyed minus true at depth D below the start is
  D (t(I + dI, A + dA) - t(I, A)) exactly; the bit's known position is the start plus the
  drilled length along the biased direction once the first station is taken.
* Drawn ISCWSA errors on a path the measurement does not steer (open loop with a constant
  formation build and turn: every run drills the same curving hole): over 300 antithetic
  pairs of runs the spread of surveyed minus true at the last station is the model's
  covariance of the drawn terms along the true stations.  Statistic (H0: the pairs' odd
  part e ~ N(0, Sigma), N pairs, S = sum e e^T / N): the likelihood-ratio statistic
  N (tr(S Sigma^-1) - ln det(S Sigma^-1) - 3) ~ chi^2(6) and the mean's
  N ebar^T Sigma^-1 ebar ~ chi^2(3), each refused above its 0.999 quantile: a false-alarm
  rate of 0.1 % per statistic for a correct implementation (the seeds are fixed:
  deterministic).  The pairs' even part, minimum curvature's second-order mean (about
  sigma^2 / L, 0.05 of the smallest sigma here), is bounded by 2 sigma_major^2 / L.
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from spread import CHI2_3_0999, CHI2_6_0999, spread_statistics

from drillctl.kernels import layout as L
from drillctl.packing import pack
from drillctl.scenario import (
    Attitude,
    Controller,
    Disturbance,
    Scenario,
    Solver,
    StartPoint,
    Tool,
)
from drillctl.simulate import simulate_batch, simulate_packed
from drillctl.wellpath import mincurve as mc
from drillctl.wellpath.positioning import Positioning
from drillctl.wellpath.survey import Survey
from drillctl.wellpath.surveyed import true_at
from drillctl.wellpath.uncertainty import draws
from drillctl.wellpath.uncertainty.propagation import ErrorModel

DEG = math.pi / 180.0
EM = ErrorModel("ISCWSA MWD Rev5.11", 58.0 * DEG, 51000.0, 71.0 * DEG, 2.5 * DEG,
                -0.8 * DEG, 9.8156)
OPEN_LOOP = Controller(kpi=0.0, kii_per_min=0.0, kpa=0.0, kia_per_min=0.0)


def open_loop(survey: Survey, *, minutes: float = 300.0, seed: int = 1,
              disturbance: Disturbance | None = None) -> Scenario:
    """An open-loop LFM run at 200 ft/hr from 1000 ft MD, inclination 30 deg, azimuth
    40 deg, surveyed by ``survey`` with the sensor 30 ft behind the bit."""
    return Scenario("open", "lfm", seed, Solver(duration_min=minutes, step_min=0.1,
                                                record_every_min=0.5),
                    Tool(8.0 * DEG / 100.0, ((0.0, 200.0 / 60.0),), 30.0),
                    Attitude(30.0 * DEG, 40.0 * DEG), Attitude(30.0 * DEG, 40.0 * DEG),
                    disturbance=disturbance or Disturbance(), controller=OPEN_LOOP,
                    start=StartPoint(1000.0, 900.0), survey=survey)


def test_a_biased_survey_of_a_straight_hold():
    bias = Survey(90.0, inc_bias_rad=0.5 * DEG, azi_bias_rad=-0.3 * DEG)
    res = simulate_batch([open_loop(bias)])
    met = res.metrics
    rec = res.rec[0]
    start = rec[0, L.S_TVD:L.S_EAST + 1]
    t_true = mc.direction(30.0 * DEG, 40.0 * DEG)
    t_meas = mc.direction(30.5 * DEG, 39.7 * DEG)
    # 1000 ft drilled; the sensor 30 ft behind: stations every 90 ft up to 960 ft below
    depth = met["last_station_md_ft"][0] - 1000.0
    assert depth == pytest.approx(900.0, rel=1e-12)
    err = depth * (t_meas - t_true)
    got = [met[f"survey_error_{k}_ft"][0] for k in ("tvd", "north", "east")]
    np.testing.assert_allclose(got, err, rtol=0.0, atol=1e-9)
    # the bit's known position: straight along the biased direction from the start once
    # station 0 is taken (the sensor at the start, 9 min in), the true one before
    drilled = rec[:, L.S_MD] - 1000.0
    taken = rec[:, L.S_T] >= 9.0 - 1e-9
    want = start + drilled[:, None] * np.where(taken[:, None], t_meas, t_true)
    np.testing.assert_allclose(res.surveyed_ft[0], want, rtol=0.0, atol=1e-9)
    assert met["final_md_ft"][0] == pytest.approx(2000.0, rel=1e-12)


def test_without_errors_the_surveyed_path_is_minimum_curvature_of_the_true_stations():
    """No survey errors on a dropping and turning hole: the surveyed position of the last
    station is minimum curvature over the true attitudes at the stations, read off the
    records (to 1e-9 ft); it differs from the true position by what minimum curvature
    makes of a hole whose curvature changes along a 90 ft course (millimetres here)."""
    scen = open_loop(Survey(90.0), disturbance=Disturbance(1.0 * DEG / 100.0,
                                                           -0.5 * DEG / 100.0))
    res = simulate_batch([scen])
    rec = res.rec[0]
    md = 1000.0 + np.arange(0.0, 901.0, 90.0)
    inc, azi, pos = true_at(md, rec[:, L.S_MD], rec[:, L.S_TVD:L.S_EAST + 1],
                            rec[:, L.S_INC], rec[:, L.S_AZI])
    surveyed = mc.positions(md, inc, azi, start=tuple(pos[0]))[0][-1]
    got = [res.metrics[f"survey_error_{k}_ft"][0] for k in ("tvd", "north", "east")]
    np.testing.assert_allclose(got, surveyed - pos[-1], rtol=0.0, atol=1e-9)
    assert np.abs(got).max() < 0.01


def _antithetic(model: str, scens: list[Scenario]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surveyed minus true (north, east, TVD) [ft] at the last station of each run, as
    drawn and with the drawn values negated ([n, 3] each), and the runs' final true
    positions as drawn [n, 3]."""
    pk = pack(scens)
    located = [Positioning.of(sc) for sc in scens]
    e = []
    for sign in (1.0, -1.0):
        arrays = dataclasses.replace(pk, draws=dataclasses.replace(
            pk.draws, values=sign * pk.draws.values))
        res = simulate_packed(model, scens[0].solver, arrays, positioning=located)
        assert (res.status == "ok").all()
        if sign > 0.0:
            final = res.rec[:, -1, L.S_TVD:L.S_EAST + 1]
        e.append(np.stack([res.metrics[f"survey_error_{k}_ft"] for k in
                           ("north", "east", "tvd")], axis=1))
    return e[0], e[1], final


def _zeroed(packed):
    """``packed`` with its drawn values 0 (error-free stations)."""
    return dataclasses.replace(packed, draws=dataclasses.replace(
        packed.draws, values=0.0 * packed.draws.values))


def _model_covariance(model: str, scen: Scenario, every: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(the true stations' MD [ft], the model's covariance of the drawn terms at the last
    one [ft^2, north-east-vertical]; at every one with ``every``) along the error-free run
    of ``scen``."""
    nominal = _zeroed(pack([scen]))
    res = simulate_packed(model, scen.solver, nominal, positioning=[Positioning.of(scen)])
    _, md, inc, azi, pos = _true_stations(nominal, res.rec[0])
    cov = draws.measurement_covariance(scen.survey.error_model, md, inc, azi, pos[:, 0])
    return md, (cov if every else cov[-1])


def _true_stations(packed, rec: np.ndarray):
    """(the packed station rows taken by the end of ``rec``, their true MD [ft],
    inclination, azimuth [rad] and position [ft, TVD-north-east]) read off the records of
    a run of :func:`open_loop`'s start and ROP."""
    rows = packed.survey[0, : packed.survey_n[0]]
    rows = rows[rows[:, L.SV_TAKE] <= rec[-1, L.S_T]]
    md = 1000.0 + 200.0 / 60.0 * rows[:, L.SV_MEAS]
    inc, azi, pos = true_at(md, rec[:, L.S_MD], rec[:, L.S_TVD:L.S_EAST + 1], rec[:, L.S_INC],
                            rec[:, L.S_AZI])
    return rows, md, inc, azi, pos


def test_drawn_errors_spread_is_the_model_covariance():
    """(module docstring) Each run's terms drawn from its own seed and packed
    (:func:`drillctl.packing.pack`), simulated as drawn and with the values negated
    (antithetic pairs: the odd part (e(z) - e(-z)) / 2 is the first-order response, the
    even part minimum curvature's second-order bias); the path is the same for all runs
    (open loop), so Sigma is the model's covariance of the drawn terms at the last station
    of that path."""
    form = Disturbance(-1.0 * DEG / 100.0, -0.8 * DEG / 100.0)  # a build and a turn
    sv = Survey(95.0, error_model=EM, draw_errors=True)
    n = 300
    scens = [open_loop(sv, minutes=600.0, seed=10_000 + r, disturbance=form)
             for r in range(n)]
    e_plus, e_minus, _ = _antithetic("lfm", scens)
    odd, even = 0.5 * (e_plus - e_minus), 0.5 * (e_plus + e_minus)
    # the true stations are the same in every run (open loop): the error-free run's
    md, sigma = _model_covariance("lfm", scens[0])
    assert np.all(np.sqrt(np.linalg.eigvalsh(sigma)) > 1.0)  # feet of error: a real test
    lr, t2 = spread_statistics(odd, sigma)
    assert lr < CHI2_6_0999, lr
    assert t2 < CHI2_3_0999, t2
    major = np.linalg.eigvalsh(sigma)[-1]
    assert np.linalg.norm(even.mean(axis=0)) < 2.0 * major / (md[-1] - md[0])


#: Each kernel's tolerances on its stations against the compiled station of the records'
#: true ones: (MD [ft], attitude [rad]) (test_the_kernels_take_their_stations_...).
STATION_TOL = {"hfm": (1e-5, 1e-12), "lfm": (1e-5, 1e-12), "lfm-auto": (1e-5, 1e-12)}


@pytest.mark.parametrize("model", ["lfm", "lfm-auto", "hfm"])
def test_the_kernels_take_their_stations_through_the_compiled_station(model):
    """A run with drawn errors and a (gentle) closed loop: the stations the kernel
    returns are the compiled station of the true ones read off the records
    (:func:`drillctl.wellpath.positioning.measured_stations`).  HFM: attitudes to 1e-12 rad
    (measured: 3e-14; the kernel reads its attitude history at the station's time, the
    records hold the same attitudes), measured depths to 1e-5 ft (measured 9e-7 ft: the
    depth-stretch term sees the kernel's station TVD, the bit's back along the station's
    direction, against the records' interpolated one).  LFM, with fixed steps and with
    step = "auto" (each station taken at the event of its take time): STATION_TOL.  The
    controller holds each station (the recorded measured attitude between takes)."""
    from drillctl.scenario import Servo
    from drillctl.wellpath.positioning import measured_stations

    sv = Survey(30.0, inc_noise_rad=0.05 * DEG, error_model=EM, draw_errors=True)
    scen = dataclasses.replace(
        open_loop(sv, minutes=120.0, seed=4, disturbance=Disturbance(0.5 * DEG / 100.0)),
        controller=Controller(kpi=0.05, kii_per_min=0.001, kpa=0.05, kia_per_min=0.001))
    if model == "hfm":
        scen = dataclasses.replace(scen, model="hfm", servo=Servo(), solver=Solver(
            duration_min=120.0, step_min=0.1, record_every_min=0.5, servo_step_s=0.005))
    if model == "lfm-auto":  # the stations taken at their events (step = "auto")
        from drillctl.scenario import AutoSolver

        scen = dataclasses.replace(scen, solver=AutoSolver(120.0, 0.5, 0.5,
                                                           tolerance_rad=1e-6))
    pk = pack([scen])
    res = simulate_batch([scen])
    assert res.status[0] == "ok"
    from drillctl.kernels.registry import kernel

    *_, stations = kernel(scen.model).run(pk.arrays, scen.solver, pk.draws)
    rec = res.rec[0]
    rows, md, inc, azi, pos = _true_stations(pk, rec)
    d = pk.draws
    w = int(d.n_weights[0])
    want = measured_stations(md, pos[:, 0], inc, azi, rows[:, L.SV_DINC],
                             rows[:, L.SV_DAZI],
                             (d.weight_ids[0, :w], d.values[0, : md.size, :w], d.field[0]))
    got = stations[0, : md.size]
    tol_md, tol_rad = STATION_TOL[model]
    np.testing.assert_allclose(got[:, 0], want[0], rtol=0.0, atol=tol_md)
    np.testing.assert_allclose(got[:, 1:], np.stack(want[1:], axis=1), rtol=0.0, atol=tol_rad)
    assert np.abs(got[1:, 0] - md[1:]).max() > 0.01  # the drawn depth errors are there
    for j in range(1, md.size - 1):  # held from its take to the next
        held = (rec[:, L.S_T] > rows[j, L.SV_TAKE] + 1.0) & \
            (rec[:, L.S_T] < rows[j + 1, L.SV_TAKE])
        np.testing.assert_array_equal(rec[held, L.S_INC_M], got[j, 1])


#: The closed-loop Monte Carlo of the HFM is too long for the suite: it runs with this
#: environment variable set (``DRILLCTL_LONG_CHECKS=1``); the LFM's always runs.
LONG = os.environ.get("DRILLCTL_LONG_CHECKS") == "1"


@pytest.mark.parametrize("model", [
    "lfm",
    pytest.param("hfm", marks=pytest.mark.skipif(
        not LONG, reason="about 45 s of HFM runs on one core: DRILLCTL_LONG_CHECKS=1")),
])
def test_closed_loop_spread_at_the_last_station_is_the_model_covariance(model):
    """The controller steers on the erroneous stations (a gentle PI towards +5 deg of
    inclination through a formation build and turn): the true hole differs from run to
    run, to first order in the errors.  Antithetic pairs (z, -z): the odd part of
    surveyed-minus-true at the last station is first order along the error-free run's
    stations (third order off), so Sigma is the model's covariance of the drawn terms there
    (an error-free run of the same scenario).  Statistics and false-alarm rate as in the
    module docstring (chi^2(6) and chi^2(3) at 0.999: 0.1 % each)."""
    from drillctl.scenario import Servo

    form = Disturbance(-1.0 * DEG / 100.0, -0.8 * DEG / 100.0)
    sv = Survey(95.0, error_model=EM, draw_errors=True)
    gentle = Controller(kpi=0.05, kii_per_min=0.001, kpa=0.05, kia_per_min=0.001)
    n = 200

    def scenario(seed):
        s = dataclasses.replace(open_loop(sv, minutes=600.0, seed=seed, disturbance=form),
                                controller=gentle, target=Attitude(35.0 * DEG, 40.0 * DEG))
        if model == "lfm":
            return s
        return dataclasses.replace(s, model="hfm", servo=Servo(), solver=Solver(
            duration_min=600.0, step_min=0.1, record_every_min=0.5, servo_step_s=0.01))

    scens = [scenario(20_000 + r) for r in range(n)]
    e_plus, e_minus, final = _antithetic(model, scens)
    odd = 0.5 * (e_plus - e_minus)
    spread = np.std(e_plus - e_minus, axis=0)
    _, sigma = _model_covariance(model, scens[0])
    assert np.all(spread > 1.0)  # feet of error
    # the loop steered on them: the true holes end feet apart (open loop: all the same)
    assert np.all(np.std(final, axis=0) > 1.0)
    lr, t2 = spread_statistics(odd, sigma)
    assert lr < CHI2_6_0999, lr
    assert t2 < CHI2_3_0999, t2


def test_target_zone_hits_are_the_model_probability_in_the_closed_loop():
    """Over a closed-loop Monte Carlo the share of true holes through the target zone is
    the mean of the stored probabilities the model gives each run (total probability:
    each hit is a Bernoulli of its run's probability, the runs independent), so
    z = (hits - sum p) / sqrt(sum p (1 - p)) is standard normal; refused beyond 3.29 (0.1 %
    two-sided).  The stored probability is the chance given the run's surveyed path: this
    holds when the loop holds the surveyed path where it steers it (the true hole the
    surveyed one minus the errors), here the QBPI gains of the paper's Table 3; a loop too
    gentle to steer (the closed-loop spread test's gains) leaves the true hole where the
    formation takes it and the surveyed one spread instead (300 runs: 99.7 % hits against a
    mean probability of 0.32).  MWD Rev4 from a tie-in at 1000 ft: every term of the model
    is drawn (no curvature terms, no slot allowance), so the stored probability's covariance
    is that of the draws.  The zone: radius one lateral sigma of the drawn errors at 2500 ft
    MD of the error-free hole (7.8 ft), its centre half a sigma off that hole.  Measured:
    49.3 % hits, mean probability 0.444, z = 1.73."""
    from drillctl.wellpath.target import TargetZone

    em4 = dataclasses.replace(EM, model="ISCWSA MWD Rev4")
    assert draws.measurement_terms(em4) == em4.terms and not em4.surface_allowance
    sv = Survey(95.0, error_model=em4, draw_errors=True)
    base = dataclasses.replace(
        open_loop(sv, minutes=600.0, disturbance=Disturbance(-1.0 * DEG / 100.0,
                                                             -0.8 * DEG / 100.0)),
        controller=Controller(kind="qbpi", kpi=0.15, kii_per_min=0.01, kpa=0.13,
                              kia_per_min=0.01),
        target=Attitude(35.0 * DEG, 40.0 * DEG))
    md, sigma_all = _model_covariance("lfm", base, every=True)
    nominal = simulate_packed("lfm", base.solver, _zeroed(pack([base])), positioning=[None])
    rec = nominal.rec[0]
    inc, azi, pos = true_at([2500.0], rec[:, L.S_MD], rec[:, L.S_TVD:L.S_EAST + 1],
                            rec[:, L.S_INC], rec[:, L.S_AZI])
    t = mc.direction(inc, azi)[0]
    across = np.cross(t, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    j = int(np.argmin(np.abs(md - 2500.0)))
    c = sigma_all[j][np.ix_([2, 0, 1], [2, 0, 1])]  # (TVD, N, E)
    lateral = math.sqrt(0.5 * (np.trace(c) - t @ c @ t))
    centre = pos[0] + 0.5 * lateral * across
    zone = TargetZone(*centre, radius_ft=lateral)
    scens = [dataclasses.replace(base, seed=30_000 + r, target_zone=zone) for r in range(300)]
    res = simulate_packed("lfm", base.solver, pack(scens),
                          positioning=[Positioning.of(s) for s in scens])
    hits = res.metrics["target_zone_hit"].astype(bool)
    p = res.metrics["target_zone_probability"]
    assert np.isfinite(p).all() and 0.1 < p.mean() < 0.9
    z = (hits.sum() - p.sum()) / math.sqrt(np.sum(p * (1.0 - p)))
    assert abs(z) < 3.29, (hits.mean(), p.mean(), z)
