"""``drillctl db compact``: a study's parts rewritten into a few row-group-aligned files,
the same rows for every reader before and after, and nothing lost to a kill -9.

The study: the runner tests' design (12 runs with time series) swept in batches of 2, so 6
runs parts and 6 timeseries parts.  References: the rows every engine (drillctl, pandas,
pyarrow.dataset, DuckDB, polars) reads before compacting; the files' own footers (read
with pyarrow.parquet) for the layout; the study's plan for lost and duplicated runs.
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from test_formats import v1, version
from test_selfheal import cli, lost_and_duplicated, make_study, parts, sweep
from test_store_engines import ENGINES

from drillctl.schema import FORMAT_VERSION
from drillctl.store.compact import compact_study
from drillctl.store.db import RunDatabase
from drillctl.store.parts import COUNTS_KEY, REPLACES_KEY

__all__ = ["v1"]

SID = "compact"


def _rows(df: pd.DataFrame, by=("study_id", "run_id")) -> pd.DataFrame:
    df = df.assign(study_id=df["study_id"].astype(str)) if "study_id" in df else df
    return df.sort_values(list(by)).reset_index(drop=True)


def seen(db: Path) -> dict[str, pd.DataFrame]:
    """What every reader reads: drillctl's runs (in its order) and time series, and every
    engine's runs."""
    database = RunDatabase(db)
    out = {"drillctl": database.read_runs(SID),
           "timeseries": _rows(database.read_timeseries(SID), ("run_id", "t_min"))}
    for name, engine in ENGINES.items():
        out[name] = _rows(engine(database, SID))
    return out


def assert_same(a: dict[str, pd.DataFrame], b: dict[str, pd.DataFrame]) -> None:
    for name in a:
        cols = list(a[name].columns)
        pd.testing.assert_frame_equal(a[name], b[name][cols], check_exact=True,
                                      check_dtype=name == "drillctl", obj=name)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    root = tmp_path_factory.mktemp("compact")
    f = make_study(root, SID)
    assert sweep(f, root / "db").exit_code == 0
    assert len(parts(root / "db", SID)) == len(parts(root / "db", SID, "timeseries")) == 6
    return root / "db", f, seen(root / "db")


@pytest.fixture
def study(tmp_path, swept):
    src, f, before = swept
    shutil.copytree(src, tmp_path / "db")
    shutil.copy(f, tmp_path / f.name)
    return tmp_path / "db", tmp_path / f.name, before


def test_compacting_keeps_every_row_for_every_reader(study):
    db, f, before = study
    res = cli("db", "compact", SID, "--db", db, "--file-rows", "8", "--json")
    assert res.exit_code == 0, res.output
    (done,) = json.loads(res.stdout)
    assert done["parts_before"] == 6 and done["parts_after"] == 2
    assert [x["rows"] for x in done["files"]] == [8, 4]
    assert_same(before, seen(db))
    runs, ts = parts(db, SID), parts(db, SID, "timeseries")
    assert [p.name for p in runs] == [p.name for p in ts] and len(runs) == 2
    # the commit record of each file names the parts it replaced, and counts its runs
    names = [[p.removeprefix("part-").removesuffix(".parquet") for p in x["replaced"]]
             for x in done["files"]]
    for path, replaced in zip(runs, [x["replaced"] for x in done["files"]], strict=True):
        meta = pq.read_metadata(path).metadata
        assert json.loads(meta[REPLACES_KEY]) == replaced
        assert sum(json.loads(meta[COUNTS_KEY])["status"].values()) == pq.read_metadata(
            path).num_rows
        assert version(path) == FORMAT_VERSION
    assert sum(len(r) for r in names) == 6
    assert cli("db", "check", "--db", db).exit_code == 0
    again = sweep(f, db)
    assert again.exit_code == 0 and "12 already stored, 0 run" in again.stderr
    listed = json.loads(cli("runs", "list", "--db", db, "--format", "json").stdout)
    assert listed[0]["n_runs"] == 12 and listed[0]["complete"] is True
    assert lost_and_duplicated(db, f) == (0, 0)


def test_compacted_files_are_whole_row_groups(study):
    """Row groups of the asked size in each file, the last one shorter; a part's rows never
    split between files; a second compaction has nothing to do."""
    db, _, before = study
    database = RunDatabase(db)
    with database.lock(SID):
        done = compact_study(database, SID, database.open_for_writing(SID), file_rows=8,
                             row_group_rows=3)
    assert [f.rows for f in done.files] == [8, 4]
    sizes = [[pq.read_metadata(p).row_group(g).num_rows
              for g in range(pq.read_metadata(p).num_row_groups)] for p in parts(db, SID)]
    assert sizes == [[3, 3, 2], [3, 1]]
    assert_same(before, seen(db))
    nothing = cli("db", "compact", "--db", db, "--file-rows", "8")
    assert nothing.exit_code == 0 and "nothing to compact (2 runs parts)" in nothing.stdout


def test_a_grown_study_compacts_its_new_parts_with_the_last_file(study, tmp_path):
    db, f, _ = study
    assert cli("db", "compact", SID, "--db", db, "--file-rows", "8").exit_code == 0
    f.write_text(f.read_text().replace("samples = 2", "samples = 3"))  # 6 more runs
    assert sweep(f, db).exit_code == 0
    assert len(parts(db, SID)) == 2 + 6  # one new run in each batch of the design
    res = cli("db", "compact", SID, "--db", db, "--file-rows", "8", "--json")
    (done,) = json.loads(res.stdout)
    # the full file stays; the 4-run file and the six new parts make 8 + 2
    assert [x["rows"] for x in done["files"]] == [8, 2] and done["parts_after"] == 3
    assert lost_and_duplicated(db, f) == (0, 0)
    assert cli("db", "check", "--db", db).exit_code == 0


def test_a_study_being_written_is_left_alone(study):
    db, _, before = study
    with RunDatabase(db).lock(SID):
        res = cli("db", "compact", SID, "--db", db)
    assert res.exit_code == 1 and "not compacted" in res.stdout and "locked" in res.stdout
    assert len(parts(db, SID)) == 6
    assert_same(before, seen(db))


def test_format_1_parts_are_compacted_into_this_format(v1):
    db = v1 / "db"
    before = RunDatabase(db).read_runs()
    res = cli("db", "compact", "--db", db)
    assert res.exit_code == 0, res.output
    assert "v1-grid: 2 runs parts compacted into 1 file" in res.stdout
    after = RunDatabase(db).read_runs()
    pd.testing.assert_frame_equal(after, before, check_exact=True)
    for p in (db / "runs").rglob("part-*.parquet"):
        assert version(p) == FORMAT_VERSION


def _compact_after_listing(monkeypatch, db: Path) -> list[int]:
    """Make the next listing of the study's runs parts be followed, before the reader reads
    a row, by a whole compaction in another RunDatabase (what a `db compact` of another
    process does to a reader that has just listed the parts); returns the compactions done."""
    done: list[int] = []
    listed = RunDatabase.runs_parts

    def runs_parts(self, study_id):
        parts_then = listed(self, study_id)
        if not done:
            done.append(0)
            other = RunDatabase(db)
            with other.lock(SID):
                done[0] = len(compact_study(other, SID, other.open_for_writing(SID),
                                            file_rows=8).files)
        return parts_then

    monkeypatch.setattr(RunDatabase, "runs_parts", runs_parts)
    return done


@pytest.mark.parametrize("reader", ["runs", "timeseries"])
def test_a_reader_that_listed_before_a_compaction_reads_the_same_rows(study, monkeypatch,
                                                                      reader):
    """The parts a reader listed are deleted by a compaction before it reads them: it reads
    again from a new listing and gets what it got before (not the surviving parts only)."""
    db, _, before = study
    done = _compact_after_listing(monkeypatch, db)
    database = RunDatabase(db)
    if reader == "runs":
        got = database.read_runs(SID)
    else:
        got = _rows(database.read_timeseries(SID), ("run_id", "t_min"))
    assert done == [2] and len(parts(db, SID)) == 2
    pd.testing.assert_frame_equal(got, before["drillctl" if reader == "runs" else reader],
                                  check_exact=True)


def test_a_streamed_show_says_when_a_compaction_took_its_parts(study, monkeypatch):
    db, _, _ = study
    done = _compact_after_listing(monkeypatch, db)
    res = cli("runs", "show", SID, "--db", db, "--format", "csv")
    assert done == [2]
    assert res.exit_code == 1 and "may lack its runs; run the command again" in res.output
    again = cli("runs", "show", SID, "--db", db, "--format", "csv")
    assert again.exit_code == 0 and len(again.stdout.splitlines()) == 1 + 12


# ----------------------------------------------------------------------------- kill -9

#: A compaction in a subprocess that kills itself at one moment of the commit protocol:
#: ``writing`` the second file's runs part (its time series renamed into place already),
#: right after the first file is ``committed`` (its parts not deleted), or while
#: ``deleting`` the parts the first file replaced (one runs part gone).
KILLER = """
import os, signal, sys
from pathlib import Path
import pyarrow.parquet as pq
from drillctl.schema import FORMAT_VERSION
from drillctl.store.compact import compact_study
from drillctl.store.db import RunDatabase

moment, root, sid = sys.argv[1], sys.argv[2], sys.argv[3]
calls = [0]

def die(*a):
    os.kill(os.getpid(), signal.SIGKILL)

def on_call(n, f):
    def g(*a, **k):
        calls[0] += 1
        if calls[0] == n:
            die()
        return f(*a, **k)
    return g

hook = die if moment == "committed" else None
if moment == "writing":  # write_table calls: 1st file ts 1 and runs 1, 2nd file ts 1 then runs
    pq.ParquetWriter.write_table = on_call(4, pq.ParquetWriter.write_table)
if moment == "deleting":
    Path.unlink = on_call(2, Path.unlink)
db = RunDatabase(root)
with db.lock(sid):
    compact_study(db, sid, db.open_for_writing(sid), file_rows=4, after_commit=hook)
"""

#: What each kill leaves: db check's findings (kinds), and the rows pandas over the glob
#: reads twice (the replaced parts still there).
LEFT = {"writing": ({"temp-file", "orphan"}, 0), "committed": ({"replaced"}, 4),
        "deleting": ({"replaced", "orphan"}, 2)}


@pytest.mark.parametrize(("moment", "then"), [
    ("writing", "db compact"), ("committed", "sweep"), ("deleting", "db check --repair")],
    ids=["writing-then-compact", "committed-then-sweep", "deleting-then-repair"])
def test_kill_9_during_compaction_loses_nothing(study, moment, then):
    """Killed at each moment of the commit protocol, drillctl reads what it read before;
    what is left is named by db check; each way on (the next compaction, a sweep of the
    study, db check --repair) cleans it up, every engine reads what it read before, and
    nothing is lost or duplicated."""
    db, f, before = study
    proc = subprocess.run([sys.executable, "-c", KILLER, moment, str(db), SID],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    kinds, twice = LEFT[moment]
    # drillctl reads what it read before, the parts replaced or not
    database = RunDatabase(db)
    pd.testing.assert_frame_equal(database.read_runs(SID), before["drillctl"],
                                  check_exact=True)
    pd.testing.assert_frame_equal(_rows(database.read_timeseries(SID), ("run_id", "t_min")),
                                  before["timeseries"], check_exact=True)
    assert len(ENGINES["pandas"](database, SID)) == 12 + twice  # the glob sees leftovers
    if moment == "committed":
        _the_commit_is_one_rename(db)
    found = cli("db", "check", "--db", db, "--json")
    assert found.exit_code == 1
    assert {x["kind"] for x in json.loads(found.stdout)["findings"]} == kinds

    if then == "sweep":
        res = sweep(f, db)
        assert "12 already stored, 0 run" in res.stderr
    else:
        res = cli(*then.split(), "--db", db)
    assert res.exit_code == 0, res.output
    assert not list(db.rglob("*.tmp"))
    assert_same(before, seen(db))
    assert lost_and_duplicated(db, f) == (0, 0)
    assert cli("db", "check", "--db", db).exit_code == 0
    if then == "db compact":
        assert len(parts(db, SID)) == 1  # finished: one file (the default size)


def _the_commit_is_one_rename(db: Path) -> None:
    """Between the commit and the deletion every file is whole and the replaced parts are
    named by the compacted part's footer (what the kill at ``committed`` leaves)."""
    names = {p.name.removeprefix("part-").removesuffix(".parquet"): p for p in parts(db, SID)}
    compacted = [p for p in names.values() if REPLACES_KEY in pq.read_metadata(p).metadata]
    (new,) = compacted
    replaced = json.loads(pq.read_metadata(new).metadata[REPLACES_KEY])
    assert len(names) == 7 and set(replaced) < set(names)
    assert pq.read_metadata(new).num_rows == sum(pq.read_metadata(names[r]).num_rows
                                                 for r in replaced)
    assert (db / "timeseries" / f"study_id={SID}" / new.name).is_file()
    for p in db.rglob("*.parquet"):
        pq.read_table(p)  # every visible file whole
