"""What a user reads and plots: the command line's manners and the data it exports.

Black-box through :class:`typer.testing.CliRunner` on the tiny scenario (50 min, a run well
under a millisecond).  References are independent of the code under test: the stored
Parquet files read with plain pyarrow/pandas, the scalar depth integral
:func:`drillctl.packing.depth_at` for the kernel's ``md_ft``, the scenario's own target
for the target and error columns, and the per-run margins of the runs table for the
stability dataset's margin columns.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from rich.console import Console
from tiny import tiny_scenario
from typer.testing import CliRunner

from drillctl import __version__
from drillctl import cli as cli_module
from drillctl.cli import app
from drillctl.packing import depth_at
from drillctl.spec import load_scenario
from drillctl.store.db import RunDatabase

ROOT = Path(__file__).resolve().parents[1]

#: The ROP schedule of the depth test: three segments, so the integral has kinks at 10 and
#: 30 min (200 ft/hr = 3.333 ft/min, 60 ft/hr = 1 ft/min, 120 ft/hr = 2 ft/min).
SCHEDULED = tiny_scenario("scheduled", 5).replace(
    'rop = "200 ft/hr"',
    'rop = [{t = "0 min", rop = "200 ft/hr"}, {t = "10 min", rop = "60 ft/hr"}, '
    '{t = "30 min", rop = "120 ft/hr"}]')

STUDY = tiny_scenario("manners", 7) + """
[sweep]
controller.kind = ["pi", "qbpi"]
tool.rop = ["100 ft/hr", "200 ft/hr"]
"""


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, Path]:
    """The four-run study swept into a database: (database root, study file)."""
    tmp = tmp_path_factory.mktemp("manners")
    study = tmp / "manners.toml"
    study.write_text(STUDY)
    res = invoke("sweep", str(study), "--db", str(tmp / "db"), "--jobs", "1")
    assert res.exit_code == 0, res.output
    return tmp / "db", study


def _stored_runs(root: Path, sid: str) -> pd.DataFrame:
    return pq.read_table(root / "runs" / f"study_id={sid}").to_pandas()


# ------------------------------------------------------------------ version, help, install


def test_version_option_and_python_m():
    res = invoke("--version")
    assert res.exit_code == 0
    assert res.output.strip() == f"drillctl {__version__}"
    m = subprocess.run([sys.executable, "-m", "drillctl", "--version"], capture_output=True,
                       text=True, timeout=60, cwd=ROOT)
    assert m.returncode == 0, m.stderr
    assert m.stdout.strip() == f"drillctl {__version__}"


def test_completion_is_offered():
    res = invoke("--help")
    assert "--install-completion" in res.output and "--show-completion" in res.output
    # the script a shell would source, named for the command (also under python -m)
    m = subprocess.run([sys.executable, "-m", "drillctl", "--show-completion", "bash"],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert m.returncode == 0, m.stderr
    assert "_drillctl_completion" in m.stdout and "_DRILLCTL_COMPLETE" in m.stdout


HELP_COMMANDS = [[], ["simulate"], ["validate"], ["sweep"], ["report"], ["stability"],
                 ["reproduce"], ["runs"], ["runs", "list"], ["runs", "show"]]


@pytest.mark.parametrize("cmd", HELP_COMMANDS, ids=lambda c: " ".join(c) or "drillctl")
def test_help_has_no_flag_metavars(cmd):
    res = invoke(*cmd, "--help")
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output  # a flag takes no value


def test_sweep_runs_worker_threads_by_default(tmp_path, monkeypatch):
    """Without --backend, --jobs N is N threads of this process (the compiled kernels run
    without the GIL), as ``sweep --help`` says: every batch runs in this process, on a
    thread other than the main one (loky or dask would run it in another process)."""
    import drillctl.study.backends as backends

    ran_on = []
    run_batch = backends.run_batch

    def spy(ctx, batch):
        ran_on.append((os.getpid(), threading.current_thread() is threading.main_thread()))
        return run_batch(ctx, batch)

    monkeypatch.setattr(backends, "run_batch", spy)
    study = tmp_path / "threads.toml"
    study.write_text(STUDY)
    res = invoke("sweep", str(study), "--db", str(tmp_path / "db"), "--jobs", "2",
                 "--batch-size", "1")
    assert res.exit_code == 0, res.output
    assert ran_on == [(os.getpid(), False)] * 4  # the 4 runs, one batch each
    shown = " ".join(invoke("sweep", "--help").output.split())
    assert "[default: threads]" in shown and "(-1: one per core)" in shown


def test_stability_help_keeps_bracketed_section_name():
    res = invoke("stability", "--help")
    assert "[stability.servo]" in res.output


def test_shipped_studies_found_as_package_data():
    from drillctl.reproduce import STUDIES
    from drillctl.resources import shipped_studies

    assert sorted(shipped_studies()) == sorted(p.stem for p in (ROOT / "studies").glob("*.toml"))
    # one source of truth: the package's studies are the top-level files themselves
    for name, path in shipped_studies().items():
        assert path.resolve() == (ROOT / "studies" / f"{name}.toml").resolve()
    assert STUDIES.resolve() == (ROOT / "studies").resolve()


# ------------------------------------------------------------------ runs list / show


def test_runs_list_without_database_is_a_user_error(tmp_path):
    res = invoke("runs", "list", "--db", str(tmp_path / "nonexistent"))
    assert res.exit_code == 2
    assert "no run database" in res.output
    assert not (tmp_path / "nonexistent").exists()
    res = invoke("runs", "show", "x", "--db", str(tmp_path / "nonexistent"))
    assert res.exit_code == 2 and "no run database" in res.output


def test_runs_show_json_keeps_full_precision(swept):
    root, _ = swept
    res = invoke("runs", "show", "manners", "--db", str(root), "--format", "json")
    assert res.exit_code == 0, res.output
    got = {r["run_id"]: r for r in json.loads(res.stdout)}
    stored = _stored_runs(root, "manners")
    assert len(got) == len(stored)
    for col in ("azi_final_abs_error_rad", "inc_iae_rad_min", "azi_delay_margin_min"):
        for rid, v in zip(stored.run_id, stored[col], strict=True):
            if math.isnan(v):
                assert got[rid][col] is None
            else:
                assert got[rid][col] == v  # bit for bit, not to 10 digits


def test_where_names_stored_columns_and_points_design_keys_to_them(swept):
    root, _ = swept
    res = invoke("runs", "show", "manners", "--db", str(root), "--format", "csv",
                 "--where", "rop_ft_per_hr > 150 and controller == 'qbpi'")
    assert res.exit_code == 0, res.output
    # run ids are hex strings: "846322231210e583" would read as a float
    got = pd.read_csv(io.StringIO(res.stdout), dtype={"run_id": str})
    stored = _stored_runs(root, "manners")
    want = stored[(stored["rop_ft_per_hr"] > 150) & (stored["controller"] == "qbpi")]
    assert sorted(got.run_id) == sorted(want.run_id) and len(want) == 1
    # a dotted design key is not a column: the message names the one that stores it
    res = invoke("runs", "show", "manners", "--db", str(root), "--where", "tool.rop > 150")
    assert res.exit_code == 2
    assert "tool.rop is stored as rop_ft_per_hr [ft/hr]" in res.output


def test_csv_carries_units_in_the_header(swept):
    root, _ = swept
    res = invoke("runs", "show", "manners", "--db", str(root), "--format", "csv")
    header = res.stdout.splitlines()[0].split(",")
    # stored names carry their unit; no dotted design copies
    assert "rop_ft_per_hr" in header and "controller" in header
    assert "delay_min" in header and "inc_target_deg" in header
    assert not [h for h in header if "." in h and h != "study_id"]
    got = pd.read_csv(io.StringIO(res.stdout), dtype={"run_id": str})
    stored = _stored_runs(root, "manners").set_index("run_id")
    np.testing.assert_array_equal(got["rop_ft_per_hr"],
                                  stored.loc[got.run_id, "rop_ft_per_hr"].to_numpy())


def test_default_table_is_narrow_and_has_no_duplicates(swept, monkeypatch):
    root, _ = swept
    df = RunDatabase(root).read_runs("manners")
    cols = cli_module.show_columns(RunDatabase(root), "manners", list(df.columns))
    # run id, the design's columns (controller.kind, tool.rop), status, the step study's
    # headline metrics (settling times, final errors) and, saturation being off (the
    # default), the largest curvature demand
    assert not df["saturate"].any()
    assert cols == ["run_id", "controller", "rop_ft_per_hr", "status",
                    "inc_settling_time_min", "azi_settling_time_min",
                    "inc_final_abs_error_rad", "azi_final_abs_error_rad", "max_duty"]
    buf = io.StringIO()
    monkeypatch.setattr(cli_module, "out", Console(file=buf, width=120, soft_wrap=True))
    res = invoke("runs", "show", "manners", "--db", str(root))
    assert res.exit_code == 0, res.output
    text = buf.getvalue()
    assert max(len(line) for line in text.splitlines()) <= 120
    # headers wrap after underscores: each column's header lines read its whole name
    lines = text.splitlines()
    head = [ln for ln in lines[lines.index(next(x for x in lines if x.startswith("┏"))) + 1:
                                 lines.index(next(x for x in lines if x.startswith("┡")))]]
    parts = [[c.strip() for c in ln.strip("┃").split("┃")] for ln in head]
    assert ["".join(col) for col in zip(*parts, strict=True)] == cols
    # every number is on one line, whole (not folded over two)
    for v in df["azi_final_abs_error_rad"]:
        assert f"{v:.4g}" in text


# ------------------------------------------------------------------ data a user plots


def test_simulate_out_csv_writes_csv_and_refuses_other_suffixes(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SCHEDULED)
    res = invoke("simulate", str(scen), "--out", str(tmp_path / "ts.csv"))
    assert res.exit_code == 0, res.output
    assert (tmp_path / "ts.csv").read_bytes()[:6] == b"t_min,"  # text, not Parquet ("PAR1")
    res = invoke("simulate", str(scen), "--out", str(tmp_path / "ts.parquet"))
    assert res.exit_code == 0, res.output
    csv = pd.read_csv(tmp_path / "ts.csv")
    par = pd.read_parquet(tmp_path / "ts.parquet")
    assert list(csv.columns) == list(par.columns)
    np.testing.assert_array_equal(csv["md_ft"], par["md_ft"])  # CSV keeps full precision
    res = invoke("simulate", str(scen), "--out", str(tmp_path / "ts.xlsx"))
    assert res.exit_code == 2 and "expected a file ending in" in res.output
    assert not (tmp_path / "ts.xlsx").exists()


def test_timeseries_carries_targets_errors_and_depth(tmp_path):
    scen_file = tmp_path / "s.toml"
    scen_file.write_text(SCHEDULED)
    res = invoke("simulate", str(scen_file), "--out", str(tmp_path / "ts.parquet"))
    assert res.exit_code == 0, res.output
    table = pq.read_table(tmp_path / "ts.parquet")
    ts = table.to_pandas()
    scen = load_scenario(scen_file)[0]
    units = {f.name: f.metadata[b"unit"].decode() for f in table.schema}
    assert units["md_ft"] == "ft" and units["inc_target_rad"] == "rad"
    np.testing.assert_array_equal(ts["inc_target_rad"], scen.target.inc_rad)
    np.testing.assert_array_equal(ts["azi_target_rad"], scen.target.azi_rad)
    # error = target - attitude, the sign the metrics use (positive before the step is made)
    np.testing.assert_allclose(ts["inc_error_rad"], scen.target.inc_rad - ts["inc_rad"],
                               rtol=0, atol=1e-15)
    assert ts["azi_error_rad"].iloc[0] == pytest.approx(0.015, abs=1e-12)
    # the exact integral of the piecewise-constant ROP (the kernel integrates it with the
    # attitude): against the scalar loop over the schedule, to rounding (ulps of ~100 ft)
    want = np.array([depth_at(scen, t) for t in ts["t_min"]])
    np.testing.assert_allclose(ts["md_ft"], want, rtol=1e-14, atol=1e-12)
    # and by hand at the kinks: 10 min at 10/3 ft/min, 20 min at 1 ft/min, then 2 ft/min
    at = dict(zip(ts["t_min"], ts["md_ft"], strict=True))
    assert at[10.0] == pytest.approx(100.0 / 3.0, rel=1e-14)
    assert at[30.0] == pytest.approx(100.0 / 3.0 + 20.0, rel=1e-14)
    assert at[50.0] == pytest.approx(100.0 / 3.0 + 20.0 + 40.0, rel=1e-14)


def test_runs_table_and_stored_timeseries_carry_targets(swept):
    root, study = swept
    scen = load_scenario(study)[0]
    runs = _stored_runs(root, "manners")
    np.testing.assert_allclose(runs["inc_target_deg"], math.degrees(scen.target.inc_rad),
                               rtol=1e-15)
    np.testing.assert_allclose(runs["azi_target_deg"], math.degrees(scen.target.azi_rad),
                               rtol=1e-15)
    part = next((root / "runs" / "study_id=manners").glob("*.parquet"))
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode()
             for f in pq.read_schema(part)}
    assert units["inc_target_deg"] == "deg"
    ts = pd.read_parquet(root / "timeseries" / "study_id=manners")
    merged = ts.merge(runs[["run_id", "rop_ft_per_hr"]], on="run_id")
    # constant ROP: md = V t
    np.testing.assert_allclose(merged["md_ft"], merged["rop_ft_per_hr"] / 60.0 * merged["t_min"],
                               rtol=1e-14)


def test_stability_dataset_has_margin_columns(tmp_path):
    study = tmp_path / "one.toml"
    study.write_text(tiny_scenario("onerun", 1))
    res = invoke("sweep", str(study), "--db", str(tmp_path / "db"), "--jobs", "1")
    assert res.exit_code == 0, res.output
    stab = pd.read_parquet(tmp_path / "db" / "stability")
    runs = _stored_runs(tmp_path / "db", "onerun")
    rows = stab[(stab.analysis == "delay_margin") & (stab.controller == "qbpi")]
    assert len(rows) == 2 and len(runs) == 1
    for _, row in rows.iterrows():
        ch = "inc" if row["loop"] == "inclination" else "azi"
        # the run's own margins (computed per run, batch-wise) are the same numbers
        for col, run_col in (("phase_margin_deg", f"{ch}_phase_margin_deg"),
                             ("gain_margin", f"{ch}_gain_margin"),
                             ("delay_margin_min", f"{ch}_delay_margin_min")):
            assert row[col] == pytest.approx(runs[run_col].iloc[0], rel=1e-9), col
    # the loops as they run: the run's *_run_* columns (the value is the headroom in ft)
    rows = stab[(stab.analysis == "delay_margin_as_run") & (stab.controller == "qbpi")]
    assert len(rows) == 2
    for _, row in rows.iterrows():
        ch = "inc" if row["loop"] == "inclination" else "azi"
        for col, run_col in (("phase_margin_deg", f"{ch}_run_phase_margin_deg"),
                             ("gain_margin", f"{ch}_run_gain_margin"),
                             ("delay_margin_min", f"{ch}_run_delay_margin_min"),
                             ("value", f"{ch}_run_delay_headroom_ft")):
            assert row[col] == pytest.approx(runs[run_col].iloc[0], rel=1e-9), col
    other = stab[~stab.analysis.isin(["delay_margin", "delay_margin_as_run"])]
    assert other["phase_margin_deg"].isna().all()


# ------------------------------------------------------------------ the study record


def test_resweep_keeps_first_started_and_last_stopped_early(tmp_path):
    study = tmp_path / "t3.toml"
    study.write_text((ROOT / "studies" / "paper-table3-lfm.toml").read_text()
                     .replace('duration = "400 min"', 'duration = "100 min"'))
    db = tmp_path / "db"
    sid = "paper-table3-lfm"
    res = invoke("sweep", str(study), "--db", str(db), "--jobs", "1", "--batch-size", "1",
                 "--fail-fast")
    assert res.exit_code in (0, 1), res.output
    rec = RunDatabase(db).read_study(sid)
    stored = len(_stored_runs(db, sid))
    assert rec["stopped_early"] == (stored < 4)
    # a fake first start, to see that the re-sweeps keep it
    rec["started"] = "2000-01-01T00:00:00+00:00"
    RunDatabase(db).write_study(sid, rec)
    for _ in range(2):  # the first may run what fail-fast left; the second is a no-op
        res = invoke("sweep", str(study), "--db", str(db), "--jobs", "1")
        assert res.exit_code in (0, 1), res.output
        rec = RunDatabase(db).read_study(sid)
        assert rec["started"] == "2000-01-01T00:00:00+00:00"
        assert rec["stopped_early"] is False
    res = invoke("sweep", str(study), "--db", str(db), "--jobs", "1", "--fresh")
    assert RunDatabase(db).read_study(sid)["started"] > "2000-01-01T00:00:00+00:00"


def test_timeseries_columns_stay_aligned_after_a_divergence():
    """A diverged run's rows stop early (NaN rows dropped): the added columns must drop the
    same rows.  Table 3 with Panchal's PI under the per-a reading diverges (delay margin
    2.80 min < 4.5 min); the QBPI run beside it does not."""
    import dataclasses as dc

    from drillctl.simulate import simulate_batch

    base = load_scenario(ROOT / "studies" / "paper-table3-lfm.toml")[0]
    per_a = dc.replace(base.controller, gain_basis="per-a")
    pi = dc.replace(base, controller=dc.replace(per_a, kind="pi", compensator="none"))
    qb = dc.replace(base, controller=dc.replace(per_a, kind="qbpi",
                                                compensator="quasi-bilinear"))
    res = simulate_batch([pi, qb])
    assert list(res.status) == ["diverged", "ok"]
    run, cols = res.timeseries_arrays([0, 1])
    assert (run == 0).sum() < (run == 1).sum()  # the diverged run's rows stop early
    v = np.array([s.tool.rop_ft_per_min for s in (pi, qb)])[run]
    np.testing.assert_allclose(cols["md_ft"], v * cols["t_min"], rtol=1e-15)
    tgt = np.array([s.target.azi_rad for s in (pi, qb)])[run]
    np.testing.assert_array_equal(cols["azi_target_rad"], tgt)
    np.testing.assert_array_equal(cols["azi_error_rad"], tgt - cols["azi_rad"])
