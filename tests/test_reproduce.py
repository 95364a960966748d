"""The reproduce step measures once and the report reads the store (drillctl.reproduce).

* ``drillctl reproduce`` builds its report with every simulation and analysis entry point
  made to raise once the measuring step is over: the report phase computes nothing.
* The report's numbers equal values read independently from the Parquet files with plain
  pandas (no drillctl reader) and recomputed here from the stored rows: the C2 spread and
  C3/C4 errors from ``timeseries/``, settling times and delay margins from ``runs/``, the
  C1, C5 and C6 figures from ``stability/``.  Tolerances: the same float64 values go through
  the same arithmetic, so they must agree exactly (C2's spread to 1e-15 relative: a max of
  differences taken in another order).
"""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import drillctl.kernels.registry as registry
import drillctl.models.openloop as openloop
import drillctl.reproduce as reproduce
import drillctl.simulate as simulate
import drillctl.stability.analysis as analysis
import drillctl.stability.attitude as attitude
from drillctl import claims as C
from drillctl.cli import app
from drillctl.reproduce import READINGS

# the package face re-exports these functions under their modules' names
kharitonov = importlib.import_module("drillctl.stability.kharitonov")
routh = importlib.import_module("drillctl.stability.routh")

#: (module, name) of every entry point that simulates or analyses.
FORBIDDEN = ((simulate, "simulate_batch"), (openloop, "run_openloop"),
             (analysis, "servo_interval_report"), (analysis, "eigen_report"),
             (analysis, "qbpi_eigenvalues"), (attitude, "attitude_margins"),
             (kharitonov, "kharitonov"), (kharitonov, "position_loop_polynomial"),
             (routh, "routh"))


class _NoKernel:
    def __getattr__(self, name):
        raise AssertionError(f"the report ran a kernel ({name})")


def _boom(name):
    def raise_(*args, **kwargs):
        raise AssertionError(f"the report called {name}")
    return raise_


def test_reproduce_reports_without_simulating(paper_db, tmp_path, monkeypatch):
    db = tmp_path / "db"
    shutil.copytree(paper_db, db)
    measure = reproduce.run_reproduction
    phases = []

    def measure_then_forbid(*args, **kwargs):
        measure(*args, **kwargs)
        phases.append("measured")
        for module, name in FORBIDDEN:
            monkeypatch.setattr(module, name, _boom(name))
        for model in list(registry.KERNELS):
            monkeypatch.setitem(registry.KERNELS, model, _NoKernel())

    monkeypatch.setattr(reproduce, "run_reproduction", measure_then_forbid)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["reproduce", "--db", str(db), "--out", str(out),
                                   "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert phases == ["measured"]
    assert (out / "reproduction.html").is_file() and len(list(out.glob("fig-*.png"))) == 6
    # the copied database had every run: the measuring step simulated none again
    # every stored run is counted, not only the ones this run added
    assert "paper-fig12-13-per-a: 10 runs (10 already stored, 0 run now): 10 ok" in res.output


def _parquet(root: Path, dataset: str, study: str) -> pd.DataFrame:
    return pd.read_parquet(root / dataset / f"study_id={study}")


def test_c2_c3_c4_numbers_are_the_stored_runs(paper_db, paper_data):
    got = {c.id: c for c in C.all_claims(paper_data)}
    # C2: spread of the step-normalised azimuth, recomputed from the stored time series
    for basis, study in C.INVARIANCE_STUDIES.items():
        runs = _parquet(paper_db, "runs", study)
        ts = _parquet(paper_db, "timeseries", study)
        for kind in ("pi", "qbpi"):
            sel = runs[runs["controller"] == kind].sort_values("inc0_deg", ascending=False)
            curves = []
            for rid in sel["run_id"]:
                r = ts[ts["run_id"] == rid].sort_values("t_min")
                azi = r["azi_rad"].to_numpy()
                curves.append((azi - azi[0]) / (r["azi_target_rad"].iloc[0] - azi[0]))
            d = np.array(curves)
            spread = float(np.max(np.abs(d - d[0])))
            assert got["C2"].reading(basis).measured[kind]["spread"] == \
                pytest.approx(spread, rel=1e-15, abs=0)
            cases = got["C2"].reading(basis).measured["by_inclination"]
            settle = [cases[lab][f"{kind}_azi_settling_time_min"] for lab in C.INVARIANCE_LABELS]
            want = [None if np.isnan(x) else x for x in sel["azi_settling_time_min"]]
            assert settle == want
    # C3: settling times, delay margins from runs/; error at 72 min from timeseries/
    runs = _parquet(paper_db, "runs", "paper-table3-lfm")
    ts = _parquet(paper_db, "timeseries", "paper-table3-lfm")
    for basis in READINGS:
        m = got["C3"].reading(basis).measured
        for kind in ("pi", "qbpi"):
            run = runs[(runs["controller"] == kind) & (runs["gain_basis"] == basis)].iloc[0]
            assert m[kind]["azi_delay_margin_min"] == run["azi_delay_margin_min"]
            assert m[kind]["status"] == run["status"]
            at72 = ts[(ts["run_id"] == run["run_id"]) & (ts["t_min"] == 72.0)]
            want = abs(at72["azi_error_rad"].iloc[0]) if len(at72) else None
            assert m[kind]["azi_error_at_72min_rad"] == want
    # C4: the largest error over the last 10 % of the HFM run, from timeseries/
    for cycle, study in C.HFM_STUDIES.items():
        ts = _parquet(paper_db, "timeseries", study)
        runs = _parquet(paper_db, "runs", study)
        for basis in READINGS:
            rid = runs[runs["gain_basis"] == basis]["run_id"].iloc[0]
            r = ts[ts["run_id"] == rid]
            tail = r[r["t_min"] >= 0.9 * r["t_min"].max()]
            want = 100 * max(tail["inc_error_rad"].abs().max(),
                             tail["azi_error_rad"].abs().max()) / 0.015
            key = "tail_error_pct_of_step" if cycle == "fixed" else \
                "drift_cycle_tail_error_pct_of_step"
            assert got["C4"].reading(basis).measured[key] == want


def test_c1_c5_c6_numbers_are_the_stored_checks(paper_db, paper_data):
    got = {c.id: c for c in C.all_claims(paper_data)}
    st = pd.read_parquet(paper_db / "stability" / f"study_id={reproduce.CHECKS_STUDY}")

    def value(analysis_, item, **match):
        rows = st[(st["analysis"] == analysis_) & (st["item"] == item)]
        for k, v in match.items():
            rows = rows[rows[k] == v]
        assert len(rows) == 1, (analysis_, item, match)
        return float(rows["value"].iloc[0])

    c1 = got["C1"].reading("physical").measured
    assert c1["qb_rms_rad"] == value("openloop_fig3", "qb_rms_rad")
    assert c1["linear_max_rad"] == value("openloop_fig3", "linear_max_rad")
    c5 = got["C5"].reading("physical").measured
    for loop in ("velocity", "position"):
        assert c5[loop]["box_max_real_part_per_s"] == value("parameter_box",
                                                            "max_real_part_per_s", loop=loop)
    for basis in READINGS:
        c6 = got["C6"].reading(basis).measured
        re = st[(st["analysis"] == "eq71_eigenvalues") & (st["item"] == "eigenvalue")
                & (st["reading"] == basis)]["value"]
        assert c6["max_real_part_per_min"] == re.max()
        assert c6["a_per_min"] == value("eq71_eigenvalues", "a_per_min", reading=basis)
    # the sweep's own stability rows are kept beside the checks
    assert "delay_margin" in set(st["analysis"])


def test_report_of_a_database_without_the_checks_is_a_store_error(paper_db, tmp_path):
    """Swept studies without the analytic checks (a plain `drillctl sweep`): the report
    says what is missing instead of failing on a key."""
    from drillctl.errors import StoreError
    from drillctl.reproduce import read_paper_data
    from drillctl.store.db import RunDatabase

    db = tmp_path / "db"
    shutil.copytree(paper_db, db)
    (db / "stability" / f"study_id={reproduce.CHECKS_STUDY}" / "stability.parquet").unlink()
    with pytest.raises(StoreError, match="no analytic checks"):
        read_paper_data(RunDatabase(db))
