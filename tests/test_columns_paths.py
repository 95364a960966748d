"""The columnar sweep path equals the scenario path for plans, surveys, the depth domain and
Smith predictors.

Two checks on shipped study files (shortened with overrides so that they run in seconds):

* the kernel arrays a worker packs straight from the design columns
  (:func:`drillctl.study.columns.pack_rows`) equal bit for bit the arrays
  :func:`drillctl.packing.pack` makes of the scenario the whole file resolves to at each
  point (:func:`drillctl.study.plan.point_scenarios`, the point's values written as text as
  ``--set`` writes them): parameters, schedules, the plan table each run follows (a batch
  shares its plan tables; a run names its row) and each run's survey stations;
* the stored runs of a sweep equal what ``drillctl simulate`` computes for the same point:
  every metric (plan metrics included) bit for bit, as the kernel integrates each lane on
  its own, and the loop margins to 1e-12 relative (the sweep computes them over the batch's
  arrays, the single run from its scenario: the same closed forms, summed in another order).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drillctl.kernels import layout as L
from drillctl.packing import pack
from drillctl.simulate import simulate
from drillctl.stability.run_margins import margin_columns
from drillctl.store.db import RunDatabase
from drillctl.study.columns import pack_rows
from drillctl.study.plan import load_study, make_plan, point_scenarios
from drillctl.study.runner import RunOptions, run_study

STUDIES = Path(__file__).resolve().parents[1] / "studies"

#: Shipped files with overrides that keep them short: plans with MWD surveys (LFM), a plan
#: in the HFM, depth-domain integrators (discrete per domain), Smith predictors with
#: sampled model mismatch.
CASES = {
    "plan-survey": ("plan-following.toml", {"montecarlo.samples": 3,
                                            "solver.duration": "300 min"}),
    "plan-hfm": ("plan-following-hfm.toml", {"solver.duration": "15 min"}),
    "depth-domain": ("rop-invariance.toml", {"solver.duration": "60 min"}),
    "smith": ("smith-predictor.toml", {"montecarlo.samples": 2,
                                       "solver.duration": "60 min"}),
}


def _study(case: str):
    name, overrides = CASES[case]
    return load_study(STUDIES / name, overrides)


def _assert_same_run(got, ref, i: int) -> None:
    """Run 0 of ``got`` (taken from a batch) equals run 0 of ``ref`` (one packed scenario)."""
    pg, pr = got.params[0], ref.params[0]
    other = np.arange(L.N_PARAMS) != L.PLAN
    np.testing.assert_array_equal(pg[other], pr[other], err_msg=f"point {i}: params")
    assert (pg[L.PLAN] >= 0) == (pr[L.PLAN] >= 0), f"point {i}: follows a plan"
    for name in ("rop_t_min", "rop_ft_per_min", "rop_n", "dist_t_min",
                 "dist_alpha_rad_per_ft", "dist_vtr_rad_per_ft", "dist_n"):
        a, b = getattr(got, name), getattr(ref, name)
        a = a[:, : b.shape[1]] if b.ndim == 2 else a
        np.testing.assert_array_equal(a, b, err_msg=f"point {i}: {name}")
    if pr[L.PLAN] >= 0:  # the table the run follows, by its row in each batch
        jg, jr = int(pg[L.PLAN]), int(pr[L.PLAN])
        n = int(ref.plan_n[jr])
        assert int(got.plan_n[jg]) == n
        for name in ("plan_md_ft", "plan_inc_rad", "plan_azi_rad", "plan_geom"):
            np.testing.assert_array_equal(getattr(got, name)[jg, :n],
                                          getattr(ref, name)[jr, :n],
                                          err_msg=f"point {i}: {name}")
    n = int(ref.survey_n[0])
    assert int(got.survey_n[0]) == n, f"point {i}: survey stations"
    np.testing.assert_array_equal(got.survey[0, :n], ref.survey[0, :n],
                                  err_msg=f"point {i}: survey")


@pytest.mark.parametrize("case", list(CASES))
def test_packed_columns_equal_the_scenarios_packed(case):
    study = _study(case)
    plan = make_plan(study)
    batch, _ = plan.batch(0, len(plan))
    assert len(batch) == len(plan)
    packed, _, _ = pack_rows(plan.layout, list(batch.groups), batch.group_of, batch.values,
                             batch.rows.seed)
    surveyed = 0
    for i, scen in enumerate(point_scenarios(study)):
        assert batch.rows.index[i] == i
        ref = pack([scen])
        _assert_same_run(packed.take(np.array([i])), ref, i)
        surveyed += int(ref.survey_n[0] > 0)
    assert surveyed == (len(plan) if case == "plan-survey" else 0)


_METRICS_SKIP = {"saturated_share"}  # compared too, below, with the rest


@pytest.mark.parametrize("case", list(CASES))
def test_swept_runs_equal_simulate_of_the_same_point(tmp_path, case):
    study = _study(case)
    db = RunDatabase(tmp_path / "db")
    summary = run_study(study, db, RunOptions(jobs=1))
    assert summary.failed == 0
    runs = db.read_runs(study.study_id).set_index("point_index").sort_index()
    scens = list(point_scenarios(study))
    assert len(runs) == len(scens)
    picks = sorted({0, len(scens) // 2, len(scens) - 1})
    for i in picks:
        scen = scens[i]
        res = simulate(scen)
        row = runs.loc[i]
        assert row["status"] == res.status[0]
        for k, v in res.metrics.items():
            want, got = v[0], row[k]
            if want is None or isinstance(want, float | np.floating) and np.isnan(want):
                assert got is None or np.isnan(got), (case, i, k, got)  # stored null
            else:
                assert got == want, (case, i, k, got, want)
        if scen.plan is not None:
            assert np.isfinite(row["max_plan_distance_ft"])
        for k, v in margin_columns([scen], study.stability.include_drop_rate).items():
            want, got = v[0], row[k]
            if isinstance(want, bool | np.bool_):
                assert bool(got) == bool(want), (case, i, k)
            elif isinstance(want, str):
                assert got == want, (case, i, k, got, want)
            elif np.isnan(want):
                assert got is None or np.isnan(got), (case, i, k, got)
            else:
                assert got == pytest.approx(want, rel=1e-12, abs=1e-300), (case, i, k)
