"""Reports at scale: the column-by-column report path gives the numbers of the whole table.

The report reads the runs table column by column (:class:`drillctl.report.runs_columns.
StudyRuns`) and ranks each column once for the rank correlations.  The references here are
the whole table as :meth:`RunDatabase.read_runs` returns it (the report's input before),
numpy's percentiles and ``scipy.stats.spearmanr`` pair by pair.  The study is a small
Monte Carlo (two controllers, a sampled ROP and drop rate), swept once, with one runs part
stored twice (a resumed batch), which the reader must count once as ``read_runs`` does.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pandas as pd
import pytest
from reportstudies import run_text
from scipy import stats
from tiny import tiny_scenario

import drillctl.analysis as A
from drillctl.report import open_context, read_definition, with_design_columns
from drillctl.report.context import sample_order
from drillctl.report.figures import ecdf_points
from drillctl.report.labels import controller_words, shown_metric
from drillctl.report.sections.metrics import percentile_table
from drillctl.report.sections.overview import NEVER, _percentiles_never, headline_table

#: The tiny scenario with both controllers and a Monte Carlo over the ROP and drop rate.
STUDY = tiny_scenario("scale-mc", 3, controller=False) + """
[controller]
gain_basis = "per-a"
[sweep]
controller.kind = ["pi", "qbpi"]
[montecarlo]
samples = 30
method = "random"
[montecarlo.params]
tool.rop = { dist = "lognormal", median = "200 ft/hr", sigma = 0.3 }
disturbance.drop_rate = { dist = "uniform", low = "0 deg/100ft", high = "2 deg/100ft" }
[storage]
timeseries = "none"
"""

#: Rank correlations of the report against scipy.stats.spearmanr pair by pair: both are
#: Pearson's r of the same average ranks, summed in a different order (|rho| <= 1, 60
#: runs: round-off below 1e-15).
RHO_ATOL = 1e-12
#: p-values: a probability; relative 1e-9 above this, and below it both are 0 to round-off
#: (rho within 1e-15 of +-1: 1 - rho is where the two sums differ in the last bit).
P_ATOL = 1e-15


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    db, sid = run_text(tmp_path_factory.mktemp("scale"), "scale", STUDY)
    parts = sorted((db.root / "runs" / f"study_id={sid}").glob("part-*.parquet"))
    assert len(parts) > 1
    shutil.copy(parts[0], parts[0].with_name("part-zzzz-again.parquet"))  # stored twice
    whole = db.read_runs(sid)
    whole = with_design_columns(whole, read_definition(db.read_study(sid), whole))
    return db, sid, whole


def test_columns_are_the_whole_table(study):
    db, sid, whole = study
    ctx = open_context(db, sid)
    assert ctx.n_runs == len(whole) == 60  # the part stored twice counted once
    assert ctx.columns == list(whole.columns)
    pd.testing.assert_frame_equal(ctx.runs(), whole, check_exact=True)
    ok = whole[whole["status"] == "ok"]
    pd.testing.assert_frame_equal(ctx.runs(["controller", "inc_iae_rad_min"], ok=True),
                                  ok[["controller", "inc_iae_rad_min"]], check_exact=True)
    assert ctx.run_ids([3, 0]) == whole["run_id"].iloc[[3, 0]].tolist()


def test_aggregates_equal_the_whole_frame(study):
    db, sid, whole = study
    ctx = open_context(db, sid)
    ok = whole[whole["status"] == "ok"]
    assert len(ok) > 40
    # counts: identical
    pd.testing.assert_frame_equal(A.status_counts(ctx.runs(["controller", "status"])),
                                  A.status_counts(whole))
    # percentiles: the exact order statistics of the whole column (numpy, linear)
    mets = ctx.varying_metrics
    assert len(mets) >= 8
    got = percentile_table(ctx, mets)
    ref = A.grouped_percentiles(ok, mets, "controller", ctx.controllers)
    assert got["n [runs]"].tolist() == ref["n"].tolist()
    pct = [A.percentile_name(p) for p in A.DEFAULT_PERCENTILES]
    factor = np.array([shown_metric(m, ctx.units)[2] for m in ref["column"]])
    np.testing.assert_array_equal(got[pct].to_numpy(float),
                                  ref[pct].to_numpy(float) * factor[:, None])
    for m, k, row in zip(ref["column"], ref["group"], ref[pct].to_numpy(float), strict=True):
        v = ok.loc[ok["controller"] == k, m].to_numpy(float)
        v = v[np.isfinite(v)]
        np.testing.assert_array_equal(row, np.percentile(v, A.DEFAULT_PERCENTILES) if v.size
                                      else np.full(len(pct), np.nan))
    # headline: median and 5-95 % per controller over the whole column
    head = headline_table(ctx)
    assert ctx.headline
    for i, m in enumerate(ctx.headline):
        f = shown_metric(m, ctx.units)[2]
        for k in ctx.controllers:
            p5, p50, p95, n = _percentiles_never(ok.loc[ok["controller"] == k, m], m in NEVER)
            lab = controller_words(k)
            assert head[f"{lab} finite [runs]"].iloc[i] == n
            assert head[f"{lab} ok [runs]"].iloc[i] == (ok["controller"] == k).sum()
            np.testing.assert_array_equal(
                head[[f"{lab} 5 %", f"{lab} median", f"{lab} 95 %"]].iloc[i].to_numpy(float),
                np.array([p5, p50, p95]) * f)
    # constants: the same columns and values
    assert ctx.constants == A.constant_columns(ok, ctx.metric_columns, by="controller")


def test_rank_correlations_equal_scipy(study):
    db, sid, whole = study
    ctx = open_context(db, sid)
    ok = whole[whole["status"] == "ok"]
    sampled = ctx.numeric_keys("sampled")
    assert sampled == ["tool.rop", "disturbance.drop_rate"]
    got = A.spearman_table(ctx.runs(["controller", *ctx.varying_metrics, *sampled], ok=True),
                           ctx.varying_metrics, sampled, "controller", ctx.controllers)
    n_finite = 0
    for r in got.itertuples(index=False):
        sub = ok[ok["controller"] == r.group]
        x, y = sub[r.parameter].to_numpy(float), sub[r.metric].to_numpy(float)
        fin = np.isfinite(x) & np.isfinite(y)
        assert r.n == fin.sum()
        if np.isnan(r.rho):
            assert (fin.sum() < 3 or A.relative_spread(x[fin]) < A.CONSTANT_RTOL
                    or A.relative_spread(y[fin]) < A.CONSTANT_RTOL)
            continue
        ref = stats.spearmanr(x[fin], y[fin])
        assert abs(r.rho - ref.statistic) <= RHO_ATOL
        assert r.p_value == pytest.approx(ref.pvalue, rel=1e-9, abs=P_ATOL)
        n_finite += 1
    assert n_finite >= 10


def test_spearman_with_ties_and_missing_values_equals_scipy():
    rng = np.random.default_rng(7)
    n = 5000
    x = rng.integers(0, 50, n).astype(float)  # many ties
    y = x + rng.normal(0, 20, n)
    z = y.copy()
    z[rng.random(n) < 0.1] = np.nan  # missing values: ranked over the finite pairs
    frame = pd.DataFrame({"g": "a", "x": x, "y": y, "z": z, "c": 1.0})
    got = A.spearman_table(frame, ["y", "z", "c"], ["x"], "g", ["a"]).set_index("metric")
    for m in ("y", "z"):
        fin = np.isfinite(frame[m].to_numpy())
        ref = stats.spearmanr(x[fin], frame[m].to_numpy()[fin])
        assert abs(got.loc[m, "rho"] - ref.statistic) <= RHO_ATOL
        assert got.loc[m, "p_value"] == pytest.approx(ref.pvalue, rel=1e-9, abs=P_ATOL)
        assert got.loc[m, "n"] == fin.sum()
    assert np.isnan(got.loc["c", "rho"])  # a constant column is not a ranking
    for v in (x, y, np.round(y, -1), np.array([2.0, 2.0, 2.0, 1.0])):
        np.testing.assert_array_equal(A.average_ranks(v), stats.rankdata(v))


def test_metrics_csv_is_streamed_with_the_values_of_the_table(study, tmp_path):
    db, sid, whole = study
    ctx = open_context(db, sid)
    path = tmp_path / "metrics.csv"
    ctx.write_csv(path)
    got = pd.read_csv(path, dtype={"run_id": str, "message": str, "study_id": str})
    assert len(got) == len(whole)
    got.columns = list(whole.columns)
    for c in whole.columns:
        if pd.api.types.is_numeric_dtype(whole[c]) and not pd.api.types.is_bool_dtype(whole[c]):
            # the shortest text of a double reads back as the same double
            np.testing.assert_array_equal(got[c].to_numpy(float), whole[c].to_numpy(float))
        else:
            assert got[c].astype(object).fillna("").astype(str).tolist() == \
                whole[c].astype(object).fillna("").astype(str).tolist()
    assert not list(tmp_path.glob(".*.tmp"))  # nothing half-written left beside it
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # as a file written in place


def test_sample_is_a_fixed_seeded_subset(study):
    db, sid, whole = study
    ctx = open_context(db, sid)
    a, b = ctx.sample(7), ctx.sample(7)
    pd.testing.assert_frame_equal(a, b)
    assert a.groupby("controller").size().to_dict() == {"pi": 7, "qbpi": 7}
    ok = whole[whole["status"] == "ok"]
    for k, sub in ok.groupby("controller"):
        prio = sample_order(sub["point_index"].to_numpy())
        want = sub["point_index"].to_numpy()[np.argsort(prio, kind="stable")[:7]]
        assert a.loc[a["controller"] == k, "point_index"].tolist() == sorted(want)
    # not the first points of the design: spread over it
    assert a["point_index"].max() > sorted(ok["point_index"])[20]
    # every run when a controller has no more than asked for
    assert len(ctx.sample(1000, ok=False)) == len(whole)
    assert sample_order([0, 1, 2]).tolist() == sample_order([0, 1, 2]).tolist()
    assert len(set(sample_order(np.arange(10_000)).tolist())) == 10_000


def test_ecdf_points_are_exact_order_statistics():
    rng = np.random.default_rng(1)
    x = np.sort(rng.normal(size=100_001))
    xs, y = ecdf_points(x, n=100_010, points=500)
    assert xs.size <= 500 and xs[0] == x[0] and xs[-1] == x[-1]
    # each drawn step is the ECDF at that value; a step between drawn values is at most
    # 1/(points - 1) + 1/n of the runs
    k = np.searchsorted(x, xs, side="right")
    np.testing.assert_array_equal(y, k / 100_010)
    assert np.diff(y).max() <= 1.0 / 499 + 1.0 / 100_010
    small = np.array([1.0, 2.0, 3.0])
    xs, y = ecdf_points(small, n=4)
    np.testing.assert_array_equal(xs, small)
    np.testing.assert_array_equal(y, [0.25, 0.5, 0.75])
