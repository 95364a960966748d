"""The automatic step (drillctl.stepsize) against the independent tight-tolerance references.

For every scenario of a spread (PI/QBPI, both gain bases, the three compensators,
saturation with and without anti-windup, delays from none to 20 min, depth-based delay of a
ROP schedule, formation steps off the step grid, a random formation, inclinations
10-90 deg, tolerances 1e-4 to 1e-8 rad) the step chosen for the tolerance is simulated and
its attitude compared with tests/reference_schedules.py (DOP853, rtol 1e-11, itself checked
here against tests/reference.py) on a 1-min record grid.  The runs whose events the kernel
makes exact (``stepsize_cases.EVENT_CASES``: MWD surveys with saturation and anti-windup, a
depth-domain QBPI following a plan, a saturated run at 1e-6 rad, schedules and an end
depth) are compared with tests/reference_events.py, which integrates every event exactly.
The assertion is the promise itself: the largest attitude error stays below the
tolerance.  The references' own error (~1e-10 rad, tests/test_reference.py) is 100x below
the tightest tolerance used.

Each case also checks that the rule did not simply take the smallest step it could: a
step twice as large is estimated to break the tolerance (or breaks a hard constraint:
the record grid or the delay), so the chosen step is the rule's, not a fallback.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import stepsize_scalar
from reference import reference_lfm
from reference_events import reference_events
from reference_schedules import reference_lfm_scheduled
from stepsize_cases import DEG100, EVENT_CASES, case

from drillctl import stepsize
from drillctl.kernels import layout as L
from drillctl.packing import formation_schedule
from drillctl.scenario import (
    AutoSolver,
    FormationStep,
    RandomFormation,
    Scenario,
    Solver,
)
from drillctl.simulate import simulate

CASES = {
    "table3-per-a-qbpi": case(1e-6),
    "table3-physical-qbpi": case(1e-8, basis="physical", dur=400.0),
    "table3-physical-pi": case(1e-7, basis="physical", kind="pi", dur=400.0),
    "per-a-pi-inc60": case(1e-5, kind="pi", inc=60.0),
    "per-a-exact-inc10": case(1e-6, comp="exact", inc=10.0),
    "per-a-none-inc90-no-delay": case(1e-8, comp="none", inc=88.0, offset=0.0),
    "fast-gains-inc45-delay0.5": case(1e-6, inc=45.0, delay=0.5, kp=(1.0, 1.0),
                                       ki=(0.1, 0.1), dur=100.0),
    "long-delay-20min-inc60": case(1e-7, inc=60.0, delay=20.0, kp=(0.05, 0.05),
                                   ki=(0.001, 0.001), dur=400.0),
    "saturated-antiwindup": case(1e-4, inc=30.0, delay=1.3, sat=True, aw="conditional",
                                 d=(0.3, 0.3), kp=(1.0, 1.0), ki=(0.1, 0.1), dur=100.0),
    "saturated-no-antiwindup": case(1e-5, inc=40.0, offset=5.0, sat=True, d=(0.2, -0.2),
                                    kp=(0.5, 0.5), ki=(0.02, 0.02), dur=150.0),
    "saturation-on-never-reached": case(1e-6, inc=50.0, sat=True, aw="conditional",
                                        d=(0.005, 0.005)),
    "rop-schedule-depth-delay": case(1e-6, inc=30.0, rop=((0.0, 200.0), (60.0, 120.0),
                                                          (130.0, 300.0))),
    "formation-steps-off-grid": case(1e-6, inc=30.0, steps=(
        FormationStep(50.3, 2.0 * DEG100, 0.5 * DEG100),
        FormationStep(120.0, 0.5 * DEG100, -0.5 * DEG100))),
    "random-formation": case(1e-5, inc=45.0, dur=150.0,
                             random=RandomFormation(30.0, 0.3 * DEG100, 0.3 * DEG100)),
    "physical-rop-schedule-fixed-delay": case(1e-4, basis="physical", inc=30.0, delay=3.0,
                                              rop=((0.0, 150.0), (100.0, 250.0)), dur=300.0),
}


def _measured_error(scen: Scenario) -> tuple[float, str]:
    res = simulate(scen)
    t = res.t_min
    form = formation_schedule(scen) if scen.disturbance.random is not None else None
    ref = reference_lfm_scheduled(scen, t, formation=form)
    rec = res.rec[0]
    err = max(np.max(np.abs(rec[:, L.S_INC] - ref["inc_rad"])),
              np.max(np.abs(rec[:, L.S_AZI] - ref["azi_rad"])))
    return float(err), str(res.status[0])


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_auto_step_keeps_the_global_error_below_the_tolerance(name):
    scen = stepsize.resolve(CASES[name])
    tol = scen.solver.tolerance_rad
    h = scen.solver.step_min
    err, status = _measured_error(scen)
    assert status == "ok"
    assert err <= tol, f"{name}: step {h:g} min, error {err:.3g} rad > tolerance {tol:g} rad"
    # the step is the rule's: twice it is estimated (or constrained) out
    ts = stepsize.time_scales(scen)
    rec = scen.solver.record_every_min
    if 2 * h <= min(rec, scen.solver.duration_min) and not (
            ts.delay_min[0] > 0.0 and 2 * h > ts.delay_min[0]):
        assert stepsize.estimate_error_rad(ts, 2 * h)[0] > tol


@pytest.mark.parametrize("name", list(EVENT_CASES), ids=list(EVENT_CASES))
def test_auto_step_keeps_its_promise_through_the_events(name):
    """The events made exact, the step is the smoothness rule's (at least the default fixed
    0.01 min: no slower than it per simulated minute), and the attitude stays within the
    tolerance of the reference that integrates every event exactly."""
    scen = stepsize.resolve(EVENT_CASES[name])
    tol = scen.solver.tolerance_rad
    h = scen.solver.step_min
    res = simulate(scen)
    rec = res.rec[0]
    t = rec[np.isfinite(rec[:, L.S_T]), L.S_T]
    ref = reference_events(scen, t)
    err = max(np.max(np.abs(rec[: t.size, L.S_INC] - ref["inc_rad"])),
              np.max(np.abs(rec[: t.size, L.S_AZI] - ref["azi_rad"])))
    assert str(res.status[0]) == "ok"
    assert h >= 0.01
    assert err <= tol, f"{name}: step {h:g} min, error {err:.3g} rad > tolerance {tol:g} rad"
    if scen.controller.saturate:  # the case exercises located switches
        assert ref["switches"]
    if scen.solver.until_md_ft is not None:  # it ended on its end depth
        assert t[-1] < scen.solver.duration_min
        assert abs(rec[t.size - 1, L.S_MD] - scen.solver.until_md_ft) < 1e-9


def test_scheduled_reference_matches_the_constant_one():
    """reference_schedules on a constant schedule is reference.reference_lfm (same closed
    loop, other piece boundaries).  With saturation the kinks limit both to what
    tests/reference.py measured across max_step choices, 5e-9 rad: that is the bound."""
    scen = case(1e-6, dur=120.0, sat=True, aw="conditional", d=(0.2, 0.2), kp=(1.0, 1.0),
                ki=(0.1, 0.1), delay=2.3)
    t = np.arange(121.0)
    a, b = reference_lfm(scen, t), reference_lfm_scheduled(scen, t)
    assert np.max(np.abs(a["inc_rad"] - b["inc_rad"])) < 5e-9
    assert np.max(np.abs(a["azi_rad"] - b["azi_rad"])) < 5e-9
    smooth = case(1e-6, dur=120.0, delay=2.3)
    a, b = reference_lfm(smooth, t), reference_lfm_scheduled(smooth, t)
    assert np.max(np.abs(a["inc_rad"] - b["inc_rad"])) < 1e-10  # smooth: ~1e-10 each


def test_step_divides_the_record_grid_and_shrinks_with_the_tolerance():
    steps = [stepsize.choose_step_min(case(tol), tol) for tol in (1e-4, 1e-6, 1e-8)]
    for h in steps:
        ratio = 1.0 / h  # record_every = 1 min
        assert ratio == round(ratio) and round(ratio) & (round(ratio) - 1) == 0
    assert steps[0] >= steps[1] >= steps[2] and steps[0] > steps[2]


def test_steps_for_rows_is_the_scenario_rule():
    """The kernel-array path (campaigns packed from design columns) gives every run the step
    the scenario path gives it, and the step the rule gave it run by run in plain floats
    (tests/stepsize_scalar.py: the scenario path of that rule reads the scenario without
    packing it)."""
    from drillctl.packing import pack

    for s in CASES.values():
        pk = pack([s])
        got = stepsize.steps_for_rows(pk, s.solver.duration_min, s.solver.record_every_min,
                                      s.solver.tolerance_rad)
        assert got[0] == stepsize.choose_step_min(s, s.solver.tolerance_rad)
        assert got[0] == stepsize_scalar.choose_step_min(s, s.solver.tolerance_rad)


def _same_steps_as_the_scalar_rule(pk, duration_min, record_every_min, tolerances):
    """The batch rule on the rows of ``pk`` against the scalar rule row by row, at each
    tolerance: the same steps, bit for bit (or both find none); the estimates at the chosen
    step agree to rounding (the batch squares ``(h w)^2`` where the scalar rule calls pow,
    and numpy's hypot is not math.hypot: a few units in the last place).  Returns the
    number of rows compared."""
    n = 0
    for tol in tolerances:
        try:
            got = stepsize.steps_for_rows(pk, duration_min, record_every_min, tol)
        except ValueError:
            got = None
        want = []
        for i in range(len(pk)):
            try:
                want.append(stepsize_scalar.steps_for_rows(pk.take(np.array([i])), duration_min,
                                                           record_every_min, tol)[0])
            except ValueError:
                want.append(math.nan)
        if got is None:  # some row has no step: the scalar rule finds none for one too
            assert np.isnan(want).any()
            continue
        np.testing.assert_array_equal(got, np.array(want))
        ts = stepsize.time_scales_rows(pk, duration_min)
        for i in range(len(pk)):
            row = pk.take(np.array([i]))
            one = stepsize_scalar.time_scales_row(
                row.params[0], row.rop_t_min[0], row.rop_ft_per_min[0], int(row.rop_n[0]),
                row.dist_t_min[0], row.dist_alpha_rad_per_ft[0], row.dist_vtr_rad_per_ft[0],
                int(row.dist_n[0]), duration_min)
            want_e = stepsize_scalar.estimate_error_rad(one, float(got[i]))
            got_e = stepsize.estimate_error_rad(ts, float(got[i]))[i]
            assert got_e == pytest.approx(want_e, rel=1e-13, abs=1e-300)
        n += len(pk)
    return n


STUDIES = Path(__file__).resolve().parent.parent / "studies"
#: The shipped studies of the LFM (the only model with ``step = "auto"``).
SHIPPED_LFM = sorted(p.stem for p in STUDIES.glob("*.toml")
                     if tomllib.loads(p.read_text()).get("study", {}).get("model") == "lfm")


@pytest.mark.parametrize("name", SHIPPED_LFM, ids=SHIPPED_LFM)
def test_batch_rule_is_the_scalar_rule_on_the_shipped_studies(name):
    """Every shipped LFM study made ``step = "auto"``: its runs (up to 512 design points,
    spread over the design) packed as a sweep's workers pack them get the scalar rule's
    steps at three tolerances."""
    from drillctl.study.columns import pack_rows
    from drillctl.study.plan import load_study, make_plan

    path = STUDIES / f"{name}.toml"
    study = load_study(path, {"solver.step": "auto", "solver.tolerance": "1e-6 rad"})
    plan = make_plan(study)
    starts = np.unique(np.linspace(0, len(plan) - 1, 8).round().astype(int))
    n = 0
    for start in starts.tolist():
        b, _ = plan.batch(start, min(start + 64, len(plan)))
        if b is None:
            continue
        pk, _, _ = pack_rows(plan.layout, list(b.groups), b.group_of, b.values, b.rows.seed)
        for g in range(len(b.groups)):  # the rows of one solver (duration, record grid)
            sv = b.groups[g].scenario.solver
            sel = np.flatnonzero(b.group_of == g)
            n += _same_steps_as_the_scalar_rule(pk.take(sel), sv.duration_min,
                                                sv.record_every_min, (1e-4, 1e-6, 1e-8))
    assert n > 0


def test_fixed_step_is_left_alone():
    scen = dataclasses.replace(case(1e-6), solver=Solver(200.0, 0.01, 1.0))
    assert stepsize.resolve(scen) is scen


def test_fixed_step_run_ids_are_unchanged_by_the_auto_step():
    """A fixed-step solver hashes only its five fields (as before ``"auto"`` existed); an
    auto one hashes its tolerance too."""
    from drillctl.store.ids import canonical_json

    fixed = canonical_json(Solver(200.0, 0.01, 1.0))
    assert "tolerance" not in fixed
    auto = canonical_json(AutoSolver(200.0, 0.01, 1.0, tolerance_rad=1e-6))
    assert '"tolerance_rad":1e-06' in auto and auto != fixed


def random_case(rng: np.random.Generator) -> Scenario:
    """A scenario drawn over the spread (gains scaled 0.3-6x per-a, 1-100x physical, delays
    none / fixed 0.2-20 min / depth-based 3-40 ft, steps up to 0.1 rad, a ROP change and a
    formation step in 30% of the draws each), tolerance 1e-8..1e-4 rad.  Saturation is
    left to the explicit cases above: a saturated loop with large gains chatters on the
    duty limit and the reference's error control then crawls (minutes per run)."""
    basis = str(rng.choice(["per-a", "physical"]))
    kw = dict(inc=rng.uniform(10.0, 88.0), basis=basis, kind=str(rng.choice(["pi", "qbpi"])),
              comp=[None, "exact", "none", "quasi-bilinear"][rng.integers(4)],
              dur=float(rng.choice([150.0, 300.0])), alpha=rng.uniform(0.0, 2.0),
              vtr=rng.uniform(-1.0, 1.0), d=tuple(rng.uniform(-0.1, 0.1, 2)))
    delay = rng.integers(3)
    if delay == 0:
        kw["offset"] = 0.0
    elif delay == 1:
        kw["delay"] = round(rng.uniform(0.2, 20.0), 3)
    else:
        kw["offset"] = rng.uniform(3.0, 40.0)
    scale = 10.0 ** (rng.uniform(-0.5, 0.8) if basis == "per-a" else rng.uniform(0.0, 2.0))
    kw["kp"] = (0.15 * scale, 0.13 * scale)
    kw["ki"] = (0.01 * scale**1.5 / 3.0,) * 2
    tol = 10.0 ** rng.uniform(-8.0, -4.0)
    if rng.random() < 0.3:
        kw["rop"] = ((0.0, rng.uniform(80.0, 300.0)),
                     (round(rng.uniform(20.0, 100.0), 1), rng.uniform(80.0, 300.0)))
    if rng.random() < 0.3:
        kw["steps"] = (FormationStep(round(rng.uniform(10.0, 100.0), 2),
                                     rng.uniform(0.0, 2.0) * DEG100,
                                     rng.uniform(-1.0, 1.0) * DEG100),)
    return case(tol, **kw)


@pytest.mark.parametrize("seed", range(8), ids=[f"seed{s}" for s in range(8)])
def test_auto_step_over_a_random_spread(seed):
    """The first stable draw of each seed (an unstable loop makes the reference itself fail
    or the run diverge: no accuracy is promised there), with a step of at least 1e-3 min
    (smaller ones are correct but slow to check), keeps its error below its tolerance.
    (While calibrating, the same kind of draws with saturation included, 210 of them: 161
    stable runs with a step of at least 1e-4 min, largest error 0.74 of the tolerance.)"""
    rng = np.random.default_rng(1000 + seed)
    for _ in range(20):
        scen = stepsize.resolve(random_case(rng))
        if scen.solver.step_min < 1e-3:
            continue
        try:
            err, status = _measured_error(scen)
        except RuntimeError:  # the reference diverged: an unstable loop
            continue
        if status != "ok":
            continue
        tol = scen.solver.tolerance_rad
        assert err <= tol, f"step {scen.solver.step_min:g} min: {err:.3g} rad > {tol:g} rad"
        return
    pytest.fail("no stable draw in 20")


def test_depth_domain_run_gets_the_step_and_accuracy_of_its_time_domain_twin():
    """At a constant ROP V, the depth-domain PI with integral gains k_i [1/ft] is the same ODE
    as the time-domain PI with k_i V [1/min] (physical gains), so the rule must choose the
    same step for both, and the depth-domain run must meet the tolerance against the
    reference solution of its time-domain twin."""
    rop_ft_per_min = 200.0 / 60.0
    tol = 1e-7
    twin = case(tol, basis="physical", dur=400.0, ki=(0.01, 0.01))
    depth = dataclasses.replace(twin, controller=dataclasses.replace(
        twin.controller, domain="depth", kii_per_min=0.0, kia_per_min=0.0,
        kii_per_ft=0.01 / rop_ft_per_min, kia_per_ft=0.01 / rop_ft_per_min))
    h = stepsize.choose_step_min(depth, tol)
    assert h == stepsize.choose_step_min(twin, tol)
    res = simulate(dataclasses.replace(depth, solver=dataclasses.replace(depth.solver,
                                                                        step_min=h)))
    ref = reference_lfm(twin, res.t_min)
    rec = res.rec[0]
    err = max(np.max(np.abs(rec[:, L.S_INC] - ref["inc_rad"])),
              np.max(np.abs(rec[:, L.S_AZI] - ref["azi_rad"])))
    assert str(res.status[0]) == "ok" and err < tol


@pytest.mark.parametrize("dur", [150.0, 300.0], ids=["150min", "300min"])
def test_batch_rule_is_the_scalar_rule_on_random_scenarios(dur):
    """400 draws of the random spread (saturation with and without anti-windup and random
    formations added: no simulation here, so nothing is too slow to check), packed as one
    batch: each row gets the scalar rule's step, at four tolerances."""
    from drillctl.packing import pack

    rng = np.random.default_rng(77)
    scens = []
    while len(scens) < 400:
        s = random_case(rng)
        if s.solver.duration_min != dur:
            continue
        c, d = s.controller, s.disturbance
        if rng.random() < 0.3:
            c = dataclasses.replace(c, saturate=True,
                                    antiwindup=str(rng.choice(["none", "conditional"])))
        if rng.random() < 0.2:
            d = dataclasses.replace(d, random=RandomFormation(
                rng.uniform(20.0, 90.0), rng.uniform(0.0, 0.5) * DEG100,
                rng.uniform(0.0, 0.5) * DEG100))
        scens.append(dataclasses.replace(s, controller=c, disturbance=d,
                                         seed=int(rng.integers(2**31))))
    pk = pack(scens)
    n = _same_steps_as_the_scalar_rule(pk, dur, 1.0, (1e-4, 1e-6, 1e-8, 1e-10))
    assert n == 4 * len(scens)
