"""A database of an older drillctl: upgraded in place where its files read as they are,
healed where they do not.

Parts of format version 1 and later read as they are and are rewritten without simulating
(``tests/test_formats.py``); a kill -9 in the middle of ``drillctl db upgrade`` loses
nothing, readers meet every file whole in its old or its new version, and the next upgrade
or sweep finishes it.  What cannot be read as today's columns is healed by the next sweep:
*old-layout* parts (format version 0, before the one runs schema: ``study_id`` stored
inside, dictionary-encoded; the design parameters again under their dotted keys such as
``tool.rop``; a column added since missing; no ``format_version`` key), built here the way
that release wrote them, and *superseded* parts (runs of another kernel version: the same
design under other run ids, which the current plan does not hold).  A sweep moves every
such part (with its batch's timeseries part) to ``quarantine/`` and recomputes the planned
runs they held: the study holds exactly its planned runs under one Arrow schema, every
engine reads the same columns, and nothing is deleted (every file written before is still
there, in the database or in quarantine) - runs lost 0, duplicated 0.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_formats import as_format_1, data, dataset_of, db_files, in_current_format, same, version
from test_runner import DESIGN
from test_selfheal import cli, lost_and_duplicated, make_study, parts, pristine, sweep
from test_store_engines import ENGINES

from drillctl import schema
from drillctl.errors import StoreError
from drillctl.store.db import RunDatabase
from drillctl.store.quarantine import quarantined_files
from drillctl.store.status import completeness, list_studies
from drillctl.study.plan import load_study, make_plan

__all__ = ["pristine"]  # the module-scoped database fixture, shared with test_selfheal

#: A column of the current runs schema that the previous release did not write.
NEW_COLUMN = "predictor_kdls_scale"

#: the format version this drillctl writes.
NOW = schema.FORMAT_VERSION


def runs_arrow_schema() -> pa.Schema:
    """The Arrow schema of every runs part this drillctl writes (metadata aside)."""
    return pa.schema([pa.field(c.name, c.arrow_type) for c in schema.RUNS])


def _old_format(table: pa.Table, sid: str, runs: bool) -> pa.Table:
    """A part as a release before the one runs schema wrote it (format version 0): no
    format_version key, study_id inside (dictionary-encoded) and, for runs, the dotted ROP
    copy in ft/hr and no column added since."""
    table = table.replace_schema_metadata(None)
    table = table.add_column(0, "study_id", pa.array([sid] * table.num_rows).dictionary_encode())
    if runs:
        table = table.add_column(4, "tool.rop", table.column("rop_ft_per_hr"))
        table = table.drop_columns([NEW_COLUMN])
    return table


def _superseded(table: pa.Table) -> pa.Table:
    """The same runs under other run ids (another kernel version hashed them)."""
    ids = [hashlib.sha256(f"kernel-1:{r}".encode()).hexdigest()[:16]
           for r in table.column("run_id").to_pylist()]
    i = table.column_names.index("run_id")
    return table.set_column(i, "run_id", pa.array(ids, table.schema.field("run_id").type))


def _age(db: Path, sid: str) -> tuple[int, int]:
    """Make the first two batches old-format (planned runs) and add two superseded
    old-format batches; returns (planned runs in old-format parts, superseded runs)."""
    runs_parts, ts_parts = parts(db, sid), parts(db, sid, "timeseries")
    assert [p.name for p in runs_parts] == [p.name for p in ts_parts]
    planned = 0
    for rp, tp in list(zip(runs_parts, ts_parts, strict=True))[:2]:
        runs = pq.read_table(rp)
        planned += runs.num_rows
        pq.write_table(_old_format(pq.read_table(tp), sid, False), tp)
        pq.write_table(_old_format(runs, sid, True), rp)
    superseded = 0
    for k, (rp, tp) in enumerate(list(zip(runs_parts, ts_parts, strict=True))[2:4]):
        name = f"part-0000000000000000000{k}-1-old.parquet"
        runs = _superseded(pq.read_table(rp))
        superseded += runs.num_rows
        pq.write_table(_old_format(runs, sid, True), rp.with_name(name))
        pq.write_table(_old_format(_superseded(pq.read_table(tp)), sid, False),
                       tp.with_name(name))
    return planned, superseded


def _digests(paths) -> set[str]:
    return {hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


@pytest.fixture
def aged(tmp_path, pristine):
    """A copy of the pristine database with an older drillctl's parts in study heal."""
    db = tmp_path / "db"
    shutil.copytree(pristine, db)
    counts = _age(db, "heal")
    return db, make_study(tmp_path), make_study(tmp_path, "other"), counts


def test_a_sweep_moves_an_older_drillctls_parts_to_quarantine(aged):
    db, heal, other, (planned_old, superseded) = aged
    before = _digests(p for p in db.rglob("part-*.parquet"))  # records are rewritten
    assert not completeness(RunDatabase(db), "heal").complete  # 12 planned, 16 stored

    result = sweep(heal, db)
    assert result.exit_code == 0, result.output
    assert (f"heal: 4 parts of an older drillctl moved to quarantine/ ({superseded} runs "
            f"superseded, {planned_old} recomputed)") in result.stderr
    assert f"{planned_old} run:" in result.stderr  # only the planned runs they held

    # nothing deleted: every file written before is in the database or in quarantine
    after = _digests([*db.rglob("*.parquet")])
    assert before <= after
    assert len(quarantined_files(db)) == 8  # 4 runs parts and their 4 timeseries parts
    # exactly the planned runs, once each, under one schema
    assert lost_and_duplicated(db, heal) == (0, 0)
    assert lost_and_duplicated(db, other) == (0, 0)
    planned = set(make_plan(load_study(heal)).run_ids_all())
    assert {r for p in parts(db, "heal")
            for r in pq.read_table(p).column("run_id").to_pylist()} == planned
    want = runs_arrow_schema()
    for p in parts(db, "heal") + parts(db, "other"):
        assert pq.read_schema(p).remove_metadata().equals(want), p
    c = completeness(RunDatabase(db), "heal")
    assert c.complete and c.stored == c.planned == len(planned)
    assert cli("db", "check", "--db", db).exit_code == 0
    again = sweep(heal, db)  # healed: the next sweep has nothing to move
    assert "quarantine" not in again.stderr and "0 run:" in again.stderr


@pytest.mark.parametrize("engine", list(ENGINES))
def test_after_healing_every_engine_reads_the_same_columns(aged, engine):
    db, heal, _, _ = aged
    assert sweep(heal, db).exit_code == 0
    database = RunDatabase(db)
    ref = database.read_runs("heal")
    got = ENGINES[engine](database, "heal")
    assert sorted(got.columns) == sorted(ENGINES["pandas"](database, "heal").columns)
    assert sorted(got["run_id"].astype(str)) == sorted(ref["run_id"].astype(str))
    assert len(ENGINES[engine](database)) == len(ref) + len(database.read_runs("other"))


def test_db_check_exits_1_and_repair_quarantines_without_simulating(aged):
    db, heal, _, (planned_old, superseded) = aged
    found = cli("db", "check", "--db", db)
    assert found.exit_code == 1
    assert found.stdout.count("unplanned:") == 2 and found.stdout.count("old-layout:") == 2
    assert "not in the study's plan" in found.stdout and "tool.rop" in found.stdout
    assert not quarantined_files(db)  # checking alone moves nothing

    fixed = cli("db", "check", "--db", db, "--repair")
    assert fixed.exit_code == 1  # the planned runs of the old-format parts are missing now
    # (the study file the pristine database was swept from)
    assert re.search(f"missing: heal: {planned_old} of 12 planned run[(]s[)] not stored; run "
                     "`drillctl sweep [^`]*heal.toml`", fixed.stdout), fixed.stdout
    assert len(quarantined_files(db)) == 8
    assert completeness(RunDatabase(db), "heal").stored == 12 - planned_old  # no simulation
    assert sweep(heal, db).exit_code == 0
    assert cli("db", "check", "--db", db).exit_code == 0
    assert lost_and_duplicated(db, heal) == (0, 0)
    assert superseded == 4


def test_db_upgrade_leaves_what_needs_simulating_and_says_so(aged):
    """Old-layout parts cannot be rewritten without simulating: db upgrade rewrites the rest
    of the study (format version 1 to this drillctl's), leaves them as they are, names them
    and the way out, and exits 1; a study another process writes is skipped, said so."""
    db, heal, _, _ = aged
    old = {p: p.read_bytes() for p in parts(db, "heal") if version(p) == 0}
    assert len(old) == 4
    with RunDatabase(db).lock("other"):
        result = cli("db", "upgrade", "--db", db)
    assert result.exit_code == 1, result.output
    assert ("4 runs part(s) in the layout before format version 1 left as they are "
            "(`drillctl db check --repair` moves them to quarantine") in result.stdout
    assert "other: not upgraded: study 'other'" in result.stdout
    assert "its sweep upgrades it" in result.stdout
    assert {p: p.read_bytes() for p in old} == old
    assert all(version(p) == NOW for p in parts(db, "heal") if p not in old)
    assert sweep(heal, db).exit_code == 0  # the sweep supersedes them and recomputes
    assert cli("db", "upgrade", "--db", db).exit_code == 0
    assert all(version(p) == NOW for p in db_files(db))


def test_readers_of_a_mixed_study_are_honest(aged):
    """A study holding runs beyond its plan is not complete, and its report refuses to mix
    them, saying which sweep heals it (exit 1, no traceback)."""
    db, heal, _, _ = aged
    listed = list_studies(RunDatabase(db)).set_index("study_id")
    assert listed.loc["heal", "planned"] == 12 and listed.loc["heal", "n_runs"] == 16
    assert not listed.loc["heal", "complete"] and listed.loc["other", "complete"]
    report = cli("report", "heal", "--db", db, "--out", db.parent / "rep")
    assert report.exit_code == 1, report.output
    assert "holds 16 runs but plans 12" in report.stderr
    assert re.search("run `drillctl sweep [^`]*heal.toml`", report.stderr), report.stderr
    assert "Traceback" not in report.output


def test_reproduce_heals_the_paper_studies(tmp_path, paper_db):
    """The paper's invariance study with a superseded copy of its runs (the older kernel's):
    reading it is refused with what to run, and `drillctl reproduce` heals it."""
    from drillctl.claims import claim_c2
    from drillctl.reproduce import read_paper_data, run_reproduction

    db = tmp_path / "db"
    shutil.copytree(paper_db, db)
    sid = "paper-fig12-13-invariance"
    for rp, tp in zip(parts(db, sid), parts(db, sid, "timeseries"), strict=True):
        name = rp.name.replace("part-", "part-0")
        pq.write_table(_superseded(pq.read_table(rp)), rp.with_name(name))
        pq.write_table(_superseded(pq.read_table(tp)), tp.with_name(name))
    with pytest.raises(StoreError, match="drillctl reproduce"):
        read_paper_data(RunDatabase(db))
    said = []
    run_reproduction(RunDatabase(db), jobs=1, report=lambda n, s: said.append(s.healed))
    assert any(s.startswith(f"{sid}: ") and "10 runs superseded, 0 recomputed" in s
               for s in said), said
    data = read_paper_data(RunDatabase(db))
    assert len(data[sid].runs) == 10
    assert claim_c2(data) == claim_c2(read_paper_data(RunDatabase(paper_db)))


def test_report_of_a_study_in_the_layout_before_version_1_says_how_to_heal(tmp_path, pristine,
                                                                          no_pixels):
    """A study whose runs are all planned but stored by a release before the one runs
    schema (columns missing, dotted copies) is not reported with nulls in place of its
    parameters: the report names the part and the sweep that recomputes it (exit 1, no
    traceback), and after that sweep it builds (its figures not rasterised:
    :func:`conftest.no_pixels`)."""
    db = tmp_path / "db"
    shutil.copytree(pristine, db)
    rp = parts(db, "heal")[0]
    pq.write_table(_old_format(pq.read_table(rp), "heal", True), rp)
    heal = make_study(tmp_path)
    report = cli("report", "heal", "--db", db, "--out", tmp_path / "rep")
    assert report.exit_code == 1, report.output
    assert (f"{rp.name}: in the layout before format version 1 (stores dotted design copies "
            "(tool.rop); stores study_id inside)") in report.stderr
    assert re.search("run `drillctl sweep [^`]*heal.toml`", report.stderr), report.stderr
    assert "Traceback" not in report.output
    assert sweep(heal, db).exit_code == 0
    assert cli("report", "heal", "--db", db, "--out", tmp_path / "rep").exit_code == 0


# ----------------------------------------------------------------------------- kill -9


#: `drillctl db upgrade` as a subprocess.
UPGRADE = "from drillctl.cli import app; app()"
#: 3 ROPs x 2 controllers x 3 samples = 18 runs, one batch each: 36 parts to upgrade.
MANY = DESIGN.replace("samples = 2", "samples = 3")


def _runs(db: Path) -> pd.DataFrame:
    return RunDatabase(db).read_runs("heal").sort_values("run_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A format-1 database whose `drillctl db upgrade` was SIGKILLed half way: once the
    runs part of its fourth batch is rewritten (the upgrade goes batch by batch, the
    timeseries part first; aimed by polling that file's footer), drillctl reading the study
    over and over meanwhile and finding every time what it read before; with its study
    file, every file's rows as they were, and the runs drillctl read before."""
    root = tmp_path_factory.mktemp("killed")
    db = root / "db"
    f = make_study(root, design=MANY)
    assert sweep(f, db, "--batch-size", "1").exit_code == 0
    as_format_1(db)
    files = db_files(db)
    assert len(files) == 2 * 18 + 2
    before = {p.relative_to(db): data(p) for p in files}
    runs = _runs(db)
    aim = parts(db, "heal")[3]
    stop, seen = threading.Event(), []

    def reader() -> None:  # drillctl reading the study while it is upgraded
        while not stop.is_set():
            try:
                pd.testing.assert_frame_equal(_runs(db), runs, check_exact=True)
                seen.append(None)
            except BaseException as exc:  # noqa: BLE001 - reported by the fixture
                seen.append(exc)

    proc = subprocess.Popen([sys.executable, "-c", UPGRADE, "db", "upgrade", "--db", str(db)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline and version(aim) != NOW:
            time.sleep(0.001)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        stop.set()
        thread.join(30)
    assert proc.returncode == -signal.SIGKILL, "the upgrade ended before it was killed"
    assert seen and not [e for e in seen if e is not None], seen[:3]
    return db, f, before, runs


@pytest.mark.parametrize("then", ["db upgrade", "sweep"])
def test_kill_9_during_db_upgrade_loses_nothing(killed, tmp_path, then):
    """After the kill (:func:`killed`) every file is whole, in version 1 or today's, with its rows
    and values (in the current format's columns once rewritten), and drillctl reads what it
    read before (a reader meets the database in the state the kill froze); the next `db
    upgrade` (or sweep) finishes it: every file in this drillctl's format with its rows and
    values, nothing lost or duplicated, nothing recomputed."""
    src, f, before, runs = killed
    db = tmp_path / "db"
    shutil.copytree(src, db)
    files = [db / rel for rel in before]
    versions = [version(p) for p in files]  # every file whole (its footer reads) ...
    assert set(versions) == {1, NOW}, versions  # ... in its old version or in the new one
    for p in files:  # the rows and values as stored, in format 1 or as today's has them
        old = before[p.relative_to(db)]
        assert (same(data(p), old) or same(data(p), in_current_format(old, dataset_of(p)))
                or p.name == "study.parquet"), p
    pd.testing.assert_frame_equal(_runs(db), runs, check_exact=True)

    if then == "db upgrade":
        again = cli("db", "upgrade", "--db", db)
        assert again.exit_code == 0, again.output
        assert "no run recomputed" in again.stdout
    else:
        again = sweep(f, db)
        assert again.exit_code == 0, again.output
        assert "18 already stored, 0 run" in again.stderr
    assert all(version(p) == NOW for p in db_files(db))
    assert not list(db.rglob("*.tmp"))
    for p in files:
        if p.name != "study.parquet":
            assert same(data(p), in_current_format(before[p.relative_to(db)], dataset_of(p))), p
    pd.testing.assert_frame_equal(_runs(db), runs, check_exact=True)
    assert lost_and_duplicated(db, f) == (0, 0)
    assert cli("db", "check", "--db", db).exit_code == 0
