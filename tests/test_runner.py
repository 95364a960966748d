"""Black-box tests of the study runner (``drillctl sweep``).

Crash safety (kill -9 mid-campaign, then resume), incremental reruns, broken study files
failing before anything runs, failed runs recorded and the campaign going on, the study lock,
bit-for-bit reproducibility and the time-series storage policies.  Every database lives in
tmp_path; simulations are tiny (50 min at 0.05 min).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from tiny import tiny_scenario
from typer.testing import CliRunner

import drillctl.study.worker as worker_mod
from drillctl.cli import app
from drillctl.report.context import open_context
from drillctl.report.sections.overview import status_section
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study, make_plan
from drillctl.study.runner import RunOptions, run_study

# 3 ROPs x 2 controllers x 2 samples = 12 runs
DESIGN = """
[sweep]
tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]
controller.kind = ["pi", "qbpi"]

[montecarlo]
samples = 2
method = "random"
[montecarlo.params]
disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.1 deg/100ft" }
"""
N_RUNS = 12
TS_ROWS = 51  # 0..50 min every 1 min


def study_file(tmp_path: Path, name: str = "camp", design: str = DESIGN, extra: str = "",
               fname: str = "study.toml") -> Path:
    p = tmp_path / fname
    p.write_text(tiny_scenario(name, 11) + extra + design)
    return p


def sweep(*args) -> object:
    return CliRunner().invoke(app, ["sweep", *[str(a) for a in args]])


def runs_parts(db: Path, sid: str) -> list[Path]:
    d = db / "runs" / f"study_id={sid}"
    return sorted(p for p in d.glob("part-*.parquet")) if d.is_dir() else []


def raw_runs(db: Path, sid: str) -> pd.DataFrame:
    """Every committed runs part read directly (no deduplication by the reader)."""
    parts = runs_parts(db, sid)
    return pd.concat([pq.read_table(p).to_pandas() for p in parts], ignore_index=True)


def raw_timeseries(db: Path, sid: str) -> pd.DataFrame:
    d = db / "timeseries" / f"study_id={sid}"
    parts = sorted(d.glob("part-*.parquet")) if d.is_dir() else []
    frames = [pq.read_table(p).to_pandas() for p in parts]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["run_id"])


def planned_ids(path: Path) -> list[str]:
    return list(make_plan(load_study(path)).run_ids_all())


def study_files(db: Path, sid: str) -> list[Path]:
    return [p for p in db.rglob("*") if p.is_file() and f"study_id={sid}" in str(p)]


# ------------------------------------------------------------------- planning

WIDE_DESIGN = """
[sweep]
initial.inc = ["15 deg", "40 deg"]
solver.record_every = ["1 min", "2 min"]
controller.kind = ["pi", "qbpi"]
servo.kp = ["10 /s", "12 /s"]

[montecarlo]
samples = 3
method = "lhs"
[montecarlo.params]
tool.rop = { dist = "lognormal", median = "150 ft/hr", sigma = 0.3 }
disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.1 deg/100ft" }
"""


@pytest.mark.parametrize(("extra", "swept", "n_groups"), [
    ('[disturbance]\nrandom = { interval = "50 ft" }\n', "", 4),
    ('[disturbance]\nsteps = [{ t = "10 min", turn_rate = "1 deg/100ft" }]\n',
     'controller.gain_basis = ["physical", "per-a"]\n', 8),
], ids=["random-formation", "steps-per-a"])
def test_batch_arrays_are_the_whole_file_scenarios_packed(tmp_path, extra, swept, n_groups):
    """The worker's kernel arrays, packed straight from the design columns, equal bit for
    bit the arrays drillctl.packing.pack makes of the scenario the whole file resolves to
    at each point (initial attitude moving an offset target, ROP replacing the schedule,
    discrete keys per group, the formation from the run's seed and rates)."""
    from drillctl.packing import pack
    from drillctl.study.columns import pack_rows
    from drillctl.study.plan import point_scenarios

    design = WIDE_DESIGN.replace("[montecarlo]", swept + "\n[montecarlo]") + (
        'disturbance.drop_rate = { low = "0 deg/100ft", high = "1 deg/100ft" }\n'
        'initial.tvd = { low = "100 ft", high = "900 ft" }\n')
    study = load_study(study_file(tmp_path, design=design, extra=extra))
    plan_ = make_plan(study)
    batch, _ = plan_.batch(0, len(plan_))
    assert len(batch) == len(plan_) and len(plan_.groups) == n_groups  # the discrete combos
    packed, _, _ = pack_rows(plan_.layout, list(batch.groups), batch.group_of, batch.values,
                             batch.rows.seed)
    for i, scen in enumerate(point_scenarios(study)):  # the whole file, as text, per point
        assert batch.rows.index[i] == i
        ref = pack([scen])
        got = packed.take(np.array([i]))
        # (plan tables and surveys: tests/test_columns_paths.py)
        for name, a, b in zip(("params", "rop_t", "rop_v", "rop_n", "dist_t", "dist_a",
                               "dist_v", "dist_n"), got.arrays[:8], ref.arrays[:8],
                              strict=True):
            k = b.shape[1] if b.ndim == 2 else None
            a = a[:, :k] if k is not None else a
            np.testing.assert_array_equal(a, b, err_msg=f"point {i}: {name}")


def test_a_point_invalid_through_a_dependent_section_is_caught(tmp_path):
    """The target is validated again when the design changes the initial attitude."""
    from drillctl.errors import SpecError

    design = '[sweep]\ninitial.inc = ["15 deg", "178.5 deg"]\n'
    study = load_study(study_file(tmp_path, design=design))
    with pytest.raises(SpecError) as info:
        make_plan(study)
    assert info.value.key == "target.inc_offset"
    assert "design point 1" in info.value.message and "1/sin" in info.value.message


def test_batches_shrink_towards_the_end_and_hold_every_run_once(tmp_path):
    """Guided self-scheduling: full batches first, then smaller ones (multiples of the
    kernel's 8 lanes), so the workers finish together; every run is in exactly one batch.
    With two workers the first batch is half a batch, so the workers' batches end half a
    batch apart (their Python parts do not wait for each other's GIL)."""
    from drillctl.study.runner import Progress, _todo_batches

    design = ('[montecarlo]\nsamples = 1000\nmethod = "random"\n[montecarlo.params]\n'
              'disturbance.turn_rate = { dist = "uniform", low = "0 deg/100ft", '
              'high = "1 deg/100ft" }\n')
    plan_ = make_plan(load_study(study_file(tmp_path, design=design)))
    sizes = {}
    for n_jobs in (1, 2):
        prog = Progress(total=len(plan_), skipped=0)
        batches = list(_todo_batches(plan_, frozenset(), 48, prog, n_jobs))
        ids = [r for b in batches for r in b.run_id.tolist()]
        assert len(ids) == len(set(ids)) == 1000
        sizes[n_jobs] = [len(b) for b in batches]
    assert set(sizes[1][:-1]) == {48}  # one worker: nothing to balance
    two = sizes[2]
    assert two[0] == 24 and two[1] == 48 and all(k % 8 == 0 for k in two[:-1])
    assert all(a >= b for a, b in zip(two[1:], two[2:], strict=False))  # never grows again
    assert two[-1] <= 8  # the last batch is one kernel call of 8 lanes at most


# ------------------------------------------------------------------- kill -9 and resume


def test_kill_9_mid_campaign_then_resume(tmp_path):
    # 240 runs in batches of 2: long enough (many atomic part writes) to be killed midway
    design = DESIGN.replace("samples = 2", "samples = 40")
    path = study_file(tmp_path, name="killed", design=design)
    db = tmp_path / "db"
    n_planned = 3 * 2 * 40
    cmd = [sys.executable, "-c", "from drillctl.cli import app; app()", "sweep", str(path),
           "--db", str(db), "--jobs", "1", "--batch-size", "2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while len(runs_parts(db, "killed")) < 5 and time.monotonic() < deadline:
            assert proc.poll() is None, "the campaign ended before it could be killed"
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    n_before = len(raw_runs(db, "killed"))
    assert 0 < n_before < n_planned, "the kill must land in the middle of the campaign"

    result = sweep(path, "--db", db, "--jobs", "1")
    assert result.exit_code == 0, result.output
    assert f"{n_before} already stored, {n_planned - n_before} run" in result.stderr

    runs = raw_runs(db, "killed")  # every part file reads
    assert not runs["run_id"].duplicated().any()
    assert sorted(runs["run_id"]) == sorted(planned_ids(path))
    assert (runs["status"] == "ok").all()
    ts = raw_timeseries(db, "killed")
    counts = ts.groupby("run_id").size()
    assert set(counts.index) == set(runs["run_id"]) and (counts == TS_ROWS).all()
    assert not list(db.rglob("*.tmp"))  # no temporary file left behind


# ------------------------------------------------------------------- incremental reruns


def test_rerun_runs_nothing_and_an_added_value_only_new_points(tmp_path):
    path = study_file(tmp_path)
    db = RunDatabase(tmp_path / "db")
    first = run_study(load_study(path), db, RunOptions(jobs=1))
    assert (first.planned, first.skipped, first.ran, first.ok) == (N_RUNS, 0, N_RUNS, N_RUNS)
    again = run_study(load_study(path), db, RunOptions(jobs=1))
    assert (again.skipped, again.ran) == (N_RUNS, 0)
    # one ROP value added (an extension of the design): only its 2 controllers x 2 samples
    # are new
    path.write_text(path.read_text().replace('"300 ft/hr"]', '"300 ft/hr", "250 ft/hr"]'))
    changed = run_study(load_study(path), db, RunOptions(jobs=1))
    assert (changed.planned, changed.skipped, changed.ran) == (N_RUNS + 4, N_RUNS, 4)
    runs = raw_runs(tmp_path / "db", "camp")
    assert len(runs) == N_RUNS + 4 and not runs["run_id"].duplicated().any()
    new = runs[runs["run_id"].isin(set(planned_ids(path)) - set(runs["run_id"][:N_RUNS]))]
    np.testing.assert_allclose(new["rop_ft_per_hr"], 250.0, rtol=1e-15)


def test_fresh_reruns_everything(tmp_path):
    path = study_file(tmp_path)
    db = tmp_path / "db"
    assert sweep(path, "--db", db, "--jobs", "1").exit_code == 0
    result = sweep(path, "--db", db, "--jobs", "1", "--fresh")
    assert result.exit_code == 0 and f"0 already stored, {N_RUNS} run" in result.stderr
    assert len(raw_runs(db, "camp")) == N_RUNS


# ------------------------------------------------------------------- broken study files

BROKEN = [
    ('dist = "normal"', 'dist = "gaussian"', "montecarlo.params.disturbance.turn_rate",
     "unknown distribution"),
    ('tool.rop = ["100', 'tool.rpo = ["100', "sweep.tool.rpo", "did you mean 'tool.rop'"),
    ('"300 ft/hr"]', '"300 m"]', "sweep.tool.rop", "speed"),
    ('"300 ft/hr"]', '300]', "sweep.tool.rop", "bare number"),
    ('tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]', "tool.rop = []", "sweep.tool.rop",
     "empty"),
    ('tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]',
     'disturbance.turn_rate = ["1 deg/100ft"]', "montecarlo.params.disturbance.turn_rate",
     "not both"),
    ('tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]', 'initial.inc = ["15 deg", "0.5 deg"]',
     "sweep.initial.inc", "1/sin"),
    ('samples = 2', 'samples = 0', "montecarlo.samples", "samples"),
]


@pytest.mark.parametrize(("old", "new", "key", "expected"), BROKEN,
                         ids=["bad-distribution", "unknown-key", "mixed-dimensions",
                              "unit-and-bare-number", "empty-grid", "swept-and-sampled",
                              "invalid-design-point", "zero-samples"])
def test_broken_study_fails_before_anything_runs(tmp_path, old, new, key, expected):
    path = study_file(tmp_path, design=DESIGN.replace(old, new))
    lines = path.read_text().splitlines()
    # the line of the key the message names: the sampled key for "swept and sampled"
    marker = "turn_rate = { dist" if key.startswith("montecarlo.params.") else new
    line = 1 + next(i for i, ln in enumerate(lines) if marker in ln)
    db = tmp_path / "db"
    result = sweep(path, "--db", db, "--jobs", "1")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    err = result.stderr.strip()
    assert len(err.splitlines()) == 1
    assert f"{path}:{line}: {key}: " in err and expected in err
    assert not db.exists() or not study_files(db, "camp")


# ------------------------------------------------------------------- failed runs


def _marked_simulate(monkeypatch, marker_kpi: float):
    from drillctl.kernels import layout as L

    real = worker_mod.simulate_packed

    def fake(model, solver, packed, plans=None, steps_min=None, **kw):
        if (packed.params[:, L.KPI] == marker_kpi).any():
            raise RuntimeError("marker run blew up")
        return real(model, solver, packed, plans, steps_min, **kw)

    monkeypatch.setattr(worker_mod, "simulate_packed", fake)


def test_failed_run_is_recorded_and_campaign_goes_on(tmp_path, monkeypatch):
    _marked_simulate(monkeypatch, 0.777)
    design = DESIGN.replace('controller.kind = ["pi", "qbpi"]', "controller.kpi = [0.15, 0.777]")
    path = study_file(tmp_path, design=design)
    db = tmp_path / "db"
    result = sweep(path, "--db", db, "--jobs", "1", "--batch-size", "4")
    assert result.exit_code == 1
    assert f"{N_RUNS} run: {N_RUNS // 2} ok, 0 diverged, {N_RUNS // 2} failed" in result.stderr
    runs = raw_runs(db, "camp")
    assert len(runs) == N_RUNS and not runs["run_id"].duplicated().any()
    failed = runs[runs["status"] == "failed"]
    # the failed runs' rows still say their design point (controller.kpi is stored as kpi)
    assert (failed["kpi"] == 0.777).all() and len(failed) == N_RUNS // 2
    assert failed["message"].str.contains("RuntimeError: marker run blew up").all()
    ok = runs[runs["status"] == "ok"]
    assert (ok["kpi"] == 0.15).all() and ok["inc_iae_rad_min"].notna().all()
    # the sweep says how to list them, and the listing and the report give whole run ids
    hint = "drillctl runs show camp --where \"status != 'ok'\" --columns run_id,status,message"
    assert hint in result.stderr
    shown = CliRunner().invoke(app, ["runs", "show", "camp", "--db", str(db), "--where",
                                     "status != 'ok'", "--columns", "run_id,status,message"])
    assert shown.exit_code == 0 and all(r in shown.stdout for r in failed["run_id"])
    section = status_section(open_context(RunDatabase(db), "camp"))
    table = next(t.frame for t in section.tables if t.table_id == "failures")
    assert table["first run id"].iloc[0] in set(failed["run_id"])
    # a rerun retries nothing (failed runs are stored results) and still reports success
    again = sweep(path, "--db", db, "--jobs", "1")
    assert again.exit_code == 0 and f"{N_RUNS} already stored, 0 run" in again.stderr


def test_fail_fast_stops_early(tmp_path, monkeypatch):
    _marked_simulate(monkeypatch, 0.777)
    design = DESIGN.replace('controller.kind = ["pi", "qbpi"]', "controller.kpi = [0.777, 0.15]")
    path = study_file(tmp_path, design=design)
    db = tmp_path / "db"
    result = sweep(path, "--db", db, "--jobs", "1", "--batch-size", "1", "--fail-fast")
    assert result.exit_code == 1 and "stopped early" in result.stderr
    runs = raw_runs(db, "camp")
    assert len(runs) == 1 and runs["status"].tolist() == ["failed"]


def test_diverged_runs_count_and_campaign_goes_on(tmp_path):
    # error bound below the initial error (0.015 rad): those runs diverge at once
    design = DESIGN.replace('controller.kind = ["pi", "qbpi"]',
                            'solver.error_bound = ["0.001 rad", "1 rad"]')
    path = study_file(tmp_path, design=design)
    s = run_study(load_study(path), RunDatabase(tmp_path / "db"), RunOptions(jobs=1))
    assert (s.ok, s.diverged, s.failed) == (N_RUNS // 2, N_RUNS // 2, 0)
    assert s.exit_code == 0  # a diverged run is a result, not a failure of the tool


# ------------------------------------------------------------------- lock

HOLD = """
import sys, time
from drillctl.store.db import RunDatabase
db = RunDatabase(sys.argv[1])
with db.lock(sys.argv[2]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_second_sweep_stops_on_the_lock(tmp_path):
    path = study_file(tmp_path)
    db = tmp_path / "db"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(db), "camp"],
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        result = sweep(path, "--db", db, "--jobs", "1")
        assert result.exit_code == 1
        assert "Traceback" not in result.output
        err = result.stderr.strip()
        assert len(err.splitlines()) == 1 and "locked" in err
        assert f"pid {holder.pid}" in err and "camp" in err
        assert not runs_parts(db, "camp")
    finally:
        os.killpg(holder.pid, signal.SIGKILL)
        holder.wait()
        holder.stdout.close()
    # the lock dies with its holder; the study then runs whole and reads
    result = sweep(path, "--db", db, "--jobs", "1")
    assert result.exit_code == 0
    assert len(raw_runs(db, "camp")) == N_RUNS


# ------------------------------------------------------------------- reproducibility


@pytest.mark.parametrize("backend", ["threads", "loky"])
def test_same_file_and_seed_same_runs_bit_for_bit(tmp_path, backend):
    """Serial vs 2 threads / 2 worker processes, different batch sizes: identical runs."""
    extra = '[disturbance]\nrandom = { interval = "5 ft", turn_std = "0.3 deg/100ft" }\n'
    path = study_file(tmp_path, extra=extra)
    frames = []
    for name, jobs in (("a", 1), ("b", 2)):
        db = RunDatabase(tmp_path / name)
        run_study(load_study(path), db, RunOptions(jobs=jobs, backend=backend,
                                                   batch_size=5 if jobs == 2 else 3))
        df = db.read_runs("camp").drop(columns=["wall_time_s", "kernel_time_s"])
        frames.append(df.sort_values("run_id").reset_index(drop=True))
    pd.testing.assert_frame_equal(frames[0], frames[1], check_exact=True)
    assert frames[0]["seed"].nunique() == 2  # one seed per Monte Carlo sample (CRN)
    # the random formation uses the run's seed: same controller, other sample -> other result
    a = frames[0]
    assert a.groupby(["controller", "rop_ft_per_hr"])["azi_iae_rad_min"].nunique().eq(2).all()
    ts = [RunDatabase(tmp_path / n).read_timeseries("camp").sort_values(["run_id", "t_min"])
          .reset_index(drop=True) for n in ("a", "b")]
    pd.testing.assert_frame_equal(ts[0], ts[1], check_exact=True)


# ------------------------------------------------------------------- storage policies


@pytest.mark.parametrize(
    ("policy", "kept"),
    [('"all"', lambda r: np.ones(len(r), bool)), ('"none"', lambda r: np.zeros(len(r), bool)),
     ('"failed"', lambda r: (r["status"] != "ok").to_numpy()),
     ("{ every = 2 }", lambda r: (r["point_index"] % 2 == 0).to_numpy())],
    ids=["all", "none", "failed", "every-2"],
)
def test_storage_timeseries_policy(tmp_path, policy, kept):
    design = DESIGN.replace('controller.kind = ["pi", "qbpi"]',
                            'solver.error_bound = ["0.001 rad", "1 rad"]')
    path = study_file(tmp_path, design=design, extra=f"[storage]\ntimeseries = {policy}\n")
    db = tmp_path / "db"
    run_study(load_study(path), RunDatabase(db), RunOptions(jobs=1, batch_size=5))
    runs = raw_runs(db, "camp")
    assert set(runs["status"]) == {"ok", "diverged"}
    ts = raw_timeseries(db, "camp")
    expected = set(runs.loc[kept(runs), "run_id"])
    assert set(ts["run_id"]) == expected
    if expected:
        ok_kept = expected & set(runs.loc[runs["status"] == "ok", "run_id"])
        assert (ts[ts["run_id"].isin(ok_kept)].groupby("run_id").size() == TS_ROWS).all()
        # a diverged run keeps its records up to the divergence, not the rows after it: the
        # target's 0.015 rad offsets are beyond error_bound = 0.001 rad at t = 0, so the run
        # diverges in its first step and keeps the t = 0 record alone, the file's initial
        # attitude (15 deg, 15 deg) with the offsets as its errors
        div_kept = expected & set(runs.loc[runs["status"] == "diverged", "run_id"])
        div = ts[ts["run_id"].isin(div_kept)]
        assert div_kept and div.groupby("run_id").size().eq(1).all()
        assert (div["t_min"] == 0.0).all()
        np.testing.assert_allclose(div[["inc_rad", "azi_rad"]], np.radians(15.0), rtol=0,
                                   atol=1e-15)
        np.testing.assert_allclose(div[["inc_error_rad", "azi_error_rad"]], 0.015, rtol=0,
                                   atol=1e-15)


def test_bad_storage_policy(tmp_path):
    path = study_file(tmp_path, extra='[storage]\ntimeseries = "some"\n')
    result = sweep(path, "--db", tmp_path / "db", "--jobs", "1")
    assert result.exit_code == 2 and "storage.timeseries" in result.stderr
    assert "'failed'" in result.stderr and "every = N" in result.stderr


def test_repeated_grid_values_run_once(tmp_path):
    """1 ft and 12 in are the same sensor offset: those grid points are one run each, not
    two (run ids are content hashes), and the summary counts the distinct runs."""
    design = ('[sweep]\ntool.sensor_offset = ["1 ft", "12 in", "2 ft"]\n'
              'controller.kind = ["pi", "qbpi", "pi"]\n')
    path = study_file(tmp_path, design=design)
    s = run_study(load_study(path), RunDatabase(tmp_path / "db"), RunOptions(jobs=1))
    assert (s.planned, s.ran) == (4, 4)
    runs = raw_runs(tmp_path / "db", "camp")
    assert len(runs) == 4 and not runs["run_id"].duplicated().any()
    assert sorted(runs["point_index"]) == [0, 1, 6, 7]  # the first of each repeated value
    assert sorted(runs["run_id"]) == sorted(planned_ids(path))


def test_a_discrete_key_takes_values_not_a_distribution(tmp_path):
    """Solver settings shape the kernel calls: they are resolved per value, so a continuous
    distribution on one is refused up front, naming the key and its line."""
    design = ('[montecarlo]\nsamples = 4\n[montecarlo.params]\n'
              'solver.duration = { low = "10 min", high = "20 min" }\n')
    path = study_file(tmp_path, design=design)
    result = sweep(path, "--db", tmp_path / "db", "--jobs", "1")
    assert result.exit_code == 2 and "Traceback" not in result.output
    line = 1 + path.read_text().splitlines().index(
        'solver.duration = { low = "10 min", high = "20 min" }')
    assert f"{path}:{line}: montecarlo.params.solver.duration: " in result.stderr
    assert 'dist = "choice"' in result.stderr
    assert not (tmp_path / "db").exists() or not study_files(tmp_path / "db", "camp")


@pytest.mark.parametrize("records", [101, 801, 8001], ids=lambda m: f"{m}-records")
def test_a_batch_holds_a_bounded_amount_of_records(records):
    """Whatever the runs' record counts, a batch's records stay within BATCH_RECORD_BYTES
    (a sweep's memory per worker), in whole lanes of the kernel, at least one lane."""
    from drillctl.kernels.layout import N_SIGNALS
    from drillctl.kernels.lfm_simd import LANES
    from drillctl.study.runner import BATCH_RECORD_BYTES, MAX_BATCH, _batch_size

    per_run = records * N_SIGNALS * 8
    size = _batch_size(10 ** 6, 2, 2e-5, per_run)
    assert size % LANES == 0 and LANES <= size <= MAX_BATCH
    assert size * per_run <= BATCH_RECORD_BYTES
    assert (size + LANES) * per_run > BATCH_RECORD_BYTES or size == MAX_BATCH


def test_runs_of_several_steps_store_what_the_whole_batch_gives(tmp_path, monkeypatch):
    """Without time series, a batch's runs of each automatic step are simulated and reduced
    to metrics step by step (its records never held whole): the rows are the ones the
    batch-wide records give, bit for bit."""
    from drillctl.simulate import simulate_packed

    text = (Path(__file__).resolve().parents[1] / "studies" / "paper-table3-lfm.toml"
            ).read_text().split("\n[sweep]")[0]
    text = text.replace('step = "0.01 min"', 'step = "auto"\ntolerance = "1e-6 rad"')
    text = text.replace('record_every = "0.5 min"', 'record_every = "4 min"')
    path = tmp_path / "steps.toml"
    path.write_text(text + '\n[montecarlo]\nsamples = 96\nmethod = "random"\n'
                    '[montecarlo.params]\n'
                    'tool.rop = { dist = "lognormal", median = "200 ft/hr", sigma = 0.5 }\n'
                    '\n[storage]\ntimeseries = "none"\n')
    study = load_study(path)
    run_study(study, RunDatabase(tmp_path / "by-step"), RunOptions(jobs=1))
    monkeypatch.setattr(worker_mod, "_simulate",
                        lambda ctx, model, solver, pk, plans, steps, positioning:
                        simulate_packed(model, solver, pk, plans, steps_min=steps,
                                        positioning=positioning))
    run_study(study, RunDatabase(tmp_path / "whole"), RunOptions(jobs=1))
    timing = ["wall_time_s", "kernel_time_s"]
    a, b = (RunDatabase(tmp_path / d).read_runs(study.study_id).drop(columns=timing)
            for d in ("by-step", "whole"))
    assert a["step_min"].nunique() > 1
    pd.testing.assert_frame_equal(a, b, check_exact=True)
