"""The statistics shared by the report and the tuner (drillctl.analysis).

References independent of the code: the defining equation of the Wilson interval and its
closed forms at k = 0 and k = n; pandas' quantile; Spearman's rho as the Pearson
correlation of ranks; scipy's own Sobol' estimators and the analytic indices of a linear
model and of the Ishigami function; exact algebraic identities built here.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import drillctl.analysis as A


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (37, 200)],
                         ids=["none", "some", "all", "large-n"])
def test_wilson_interval_solves_its_defining_equation(k, n):
    z = stats.norm.ppf(0.975)
    lo, hi = A.wilson_interval(k, n, 0.95)
    p_hat = k / n
    # The Wilson bounds are the p with (p_hat - p)^2 = z^2 p (1 - p) / n (inside [0, 1]).
    for p in (lo, hi):
        if 1e-12 < p < 1 - 1e-12:
            np.testing.assert_allclose((p_hat - p) ** 2, z * z * p * (1 - p) / n, rtol=1e-9)
    assert 0 <= lo <= p_hat <= hi <= 1
    if k == 0:
        np.testing.assert_allclose(hi, z * z / (n + z * z), rtol=1e-12)  # closed form at k=0
    if k == n:
        np.testing.assert_allclose(lo, n / (n + z * z), rtol=1e-12)  # closed form at k=n


def test_percentiles_match_pandas_on_synthetic_data():
    rng = np.random.default_rng(0)
    runs = pd.DataFrame({"controller": ["pi"] * 50 + ["qbpi"] * 50,
                         "inc_iae_rad_min": rng.lognormal(size=100)})
    runs.loc[3, "inc_iae_rad_min"] = np.nan
    pct = A.grouped_percentiles(runs, ["inc_iae_rad_min"], "controller", ["pi", "qbpi"],
                                (10, 90))
    for row in pct.itertuples(index=False):
        v = runs.loc[runs["controller"] == row.group, "inc_iae_rad_min"].dropna()
        assert row.n == len(v)
        np.testing.assert_allclose([row.p10, row.p90], v.quantile([0.1, 0.9]), rtol=1e-12)
    assert A.metric_unit("inc_iae_rad_min") == "rad*min"


ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)  # a = 7, b = 0.1 (Saltelli et al. 2008, sec. 2.9)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


@pytest.mark.parametrize("model", ["linear", "ishigami"])
def test_sobol_assembly_recovers_known_indices(model):
    """Design blocks -> runs table -> sobol_sensitivity recovers analytic indices, so the
    A / B / AB_i order is right (a swapped block would exchange or zero the indices).

    Linear f = x1 + 2 x2 + 3 x3 on uniform(0, 1): S1 = ST = c_i^2 / sum(c^2) = (1, 4, 9)/14.
    Ishigami on uniform(-pi, pi): the values above (rounded to 1e-4).  With n = 2**12
    scrambled Sobol' points the estimators' error measured over seeds 0-3 is below 3e-3;
    0.01 leaves a 3x margin and is still a tenth of the smallest gap between indices that a
    wrong block order would produce (0.11).  scipy's own callable interface on the same
    function is held to the same 0.01.
    """
    from drillctl.spec import kind_of
    from drillctl.study.design import build_design

    keys = ["tool.sensor_offset", "tool.rop", "disturbance.turn_rate"]
    units = ["ft", "ft/hr", "deg/100ft"]
    lo, hi = (0.0, 1.0) if model == "linear" else (-math.pi, math.pi)
    params = "\n".join(f'{k} = {{ low = "{lo!r} {u}", high = "{hi!r} {u}" }}'
                       for k, u in zip(keys, units, strict=True))
    n = 2**12
    mc = tomllib.loads(f'samples = {n}\nmethod = "saltelli"\n[params]\n{params}\n')
    design = build_design(None, mc, seed=2, kind_of=kind_of, file="t.toml")
    frame = design.to_frame()
    x = frame[keys].to_numpy(dtype=float)

    def func(x):  # x: (..., 3)
        x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2]
        if model == "linear":
            return x1 + 2 * x2 + 3 * x3
        return np.sin(x1) + 7 * np.sin(x2) ** 2 + 0.1 * x3**4 * np.sin(x1)

    runs = frame.assign(controller="pi", status="ok", y=func(x))
    got = A.sobol_sensitivity(runs, n, keys, metrics=["y"], confidence=None)
    s1_ref, st_ref = ((np.array([1, 4, 9]) / 14,) * 2 if model == "linear"
                      else (np.array(ISHIGAMI_S1), np.array(ISHIGAMI_ST)))
    np.testing.assert_allclose(got["first_order"], s1_ref, atol=0.01)
    np.testing.assert_allclose(got["total_order"], st_ref, atol=0.01)
    ref = stats.sobol_indices(func=lambda u: func(u.T), n=n, rng=np.random.default_rng(2),
                              dists=[stats.uniform(lo, hi - lo)] * 3)
    np.testing.assert_allclose(ref.first_order, s1_ref, atol=0.01)
    np.testing.assert_allclose(ref.total_order, st_ref, atol=0.01)


def test_sobol_bootstrap_interval_brackets_the_estimate():
    """Percentile bootstrap over the rows: the interval holds the estimate and shrinks with n
    (standard error ~ 1/sqrt(n))."""
    from drillctl.study.sampling import uniforms

    widths = []
    for m in (6, 10):
        n = 2**m
        u = uniforms("saltelli", n, 2, np.random.SeedSequence(1))
        runs = pd.DataFrame({"grid_index": 0, "sample_index": np.arange(len(u)),
                             "controller": "pi", "status": "ok",
                             "y": u[:, 0] + 0.5 * u[:, 1] ** 2})
        got = A.sobol_sensitivity(runs, n, ["a", "b"], metrics=["y"])
        assert np.all(got["first_low"] <= got["first_order"])
        assert np.all(got["first_order"] <= got["first_high"])
        assert np.all(got["total_low"] <= got["total_order"])
        assert np.all(got["total_order"] <= got["total_high"])
        widths.append((got["first_high"] - got["first_low"]).to_numpy())
    # 16 times the rows: widths ~ 4 times narrower; at least 2 times allows for noise
    assert np.all(widths[1] < widths[0] / 2)


def test_spearman_is_the_pearson_correlation_of_ranks():
    rng = np.random.default_rng(3)
    x = rng.uniform(size=40)
    y = np.exp(x) + 0.1 * rng.normal(size=40)
    y[5] = np.nan
    n, rho, p = A.spearman(x, y)
    keep = np.isfinite(y)
    want = np.corrcoef(stats.rankdata(x[keep]), stats.rankdata(y[keep]))[0, 1]
    assert n == 39 and abs(rho - want) < 1e-12 and 0 <= p < 1e-6


def test_round_off_is_neither_ranked_nor_spread():
    """A closed form evaluated at one operating point varies by ~1e-14 relative across runs
    (the case of a stored delay margin): no rank correlation, and a constant column."""
    rng = np.random.default_rng(4)
    x = rng.uniform(size=50)
    margin = 7.281 * (1.0 + 1e-14 * rng.normal(size=50))
    assert A.relative_spread(margin) < A.CONSTANT_RTOL
    n, rho, p = A.spearman(x, margin)
    assert n == 50 and math.isnan(rho) and math.isnan(p)
    assert A.relative_spread([0.0, 0.0]) == 0.0 and math.isnan(A.relative_spread([np.nan]))
    assert A.relative_spread([1.0, 2.0]) == pytest.approx(0.5, rel=1e-15)


def test_constant_columns_are_constant_within_every_group():
    df = pd.DataFrame({"g": ["a"] * 3 + ["b"] * 3,
                       "const": [2.0, 2.0 * (1 + 1e-13), 2.0, 5.0, 5.0, 5.0],
                       "varies_in_b": [1.0, 1.0, 1.0, 1.0, 2.0, 3.0],
                       "never": [np.nan] * 6,
                       "partly": [np.nan, 3.0, 3.0, 3.0, 3.0, 3.0]})
    got = A.constant_columns(df, ["const", "varies_in_b", "never", "partly"], by="g")
    assert list(got) == ["const", "never"]
    assert got["const"] == {"a": pytest.approx(2.0, rel=1e-12), "b": 5.0}
    assert all(math.isnan(v) for v in got["never"].values())


def test_identities_are_found_and_near_identities_are_not():
    rng = np.random.default_rng(5)
    n = 30
    df = pd.DataFrame({"g": ["pi"] * n + ["qbpi"] * n,
                       "rop": rng.uniform(100, 300, 2 * n),
                       "margin_min": np.r_[np.full(n, 2.8), np.full(n, 7.4)]})
    df["margin_ft"] = df["margin_min"] * df["rop"] / 60.0  # minutes x ROP: an identity
    df["per_rop"] = 3.0 / df["rop"]  # a power -1 law, no other column
    df["noisy"] = df["margin_ft"] * (1 + 1e-3 * rng.normal(size=2 * n))  # not exact
    ident = A.find_identity(df, "margin_ft", ["margin_min"], ["rop"], by="g")
    # a constant column times the parameter: found as "a constant x ROP" first
    assert ident is not None and ident.parameter == "rop" and ident.power == 1
    np.testing.assert_allclose([ident.factors["pi"], ident.factors["qbpi"]],
                               [2.8 / 60, 7.4 / 60], rtol=1e-12)
    inv = A.find_identity(df, "per_rop", [], ["rop"], by="g")
    assert inv is not None and inv.power == -1 and inv.factors["pi"] == pytest.approx(3.0)
    assert A.find_identity(df, "noisy", ["margin_min"], ["rop"], by="g") is None
    # another column times a constant: the margin in feet at one ROP
    one_rop = df.assign(margin_min=df["margin_min"] * (1 + df["rop"] / 300.0))
    one_rop["margin_ft"] = one_rop["margin_min"] * 150.0 / 60.0
    same = A.find_identity(one_rop, "margin_ft", ["margin_min"], [], by="g")
    assert (same.other, same.parameter, same.power) == ("margin_min", "", 0)
    assert same.factors == {"pi": pytest.approx(2.5, rel=1e-12),
                            "qbpi": pytest.approx(2.5, rel=1e-12)}
    # a parameter that does not vary makes nothing an identity
    assert A.find_identity(df.assign(rop=150.0), "margin_ft", [], ["rop"], by="g") is None


def test_curvature_demand_counts_the_unclipped_runs_over_kdls():
    runs = pd.DataFrame({
        "run_id": ["a", "b", "c", "d", "e"],
        "model": ["lfm", "lfm", "lfm", "lfm", "hfm"],
        "status": ["ok", "diverged", "ok", "ok", "ok"],
        "saturate": [False, False, False, True, False],
        "saturated_share": [0.0, 0.09, 0.2, 0.5, 0.3],
        "max_duty": [0.6, 27.7, 3.1, 1.0, 1.0]})
    d = A.curvature_demand(runs)
    # the saturated LFM run and the HFM run (which always clips) are not counted
    assert (d.n_unclipped, d.n_over, d.n_over_diverged) == (3, 2, 1)
    assert (d.max_duty, d.run_id, d.status) == (27.7, "b", "diverged")
    assert A.curvature_demand(runs[runs["saturate"]]) is None
