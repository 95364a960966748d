"""A database lasts across releases: the files of an older format version read as they are,
``drillctl db upgrade`` (or a sweep) rewrites them without simulating, and only a change of
the simulated results recomputes runs.

The reference is a database written by the release before format versions were recorded
(``tests/data/format1``: commit f761749, format version 1), never by the code under test;
the expected values are that database's own columns read with plain pyarrow.  Changes this
release does not make (a column added later, one dropped, ``run_id`` retyped) are exercised
with a hypothetical next layout (:data:`NEXT`) and a part built the way a release between
would have written it.  Comparisons are in one process on one machine: bit for bit where
the values are copied, relative 1e-14 (a few ulps) where a column is derived by another
order of the same operations.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from test_store_engines import ENGINES, nulls_as_none
from typer.testing import CliRunner

from drillctl import schema
from drillctl.cli import app
from drillctl.store import formats
from drillctl.store.db import RunDatabase
from drillctl.store.formats import FORMAT_KEY, Layout, NewerFormat, file_format, read_current
from drillctl.store.parquet import write_options
from drillctl.store.records import STUDY_FILE
from drillctl.store.upgrade import upgrade_database

FIXTURE = Path(__file__).resolve().parent / "data" / "format1"
FILES = {"v1-grid": "grid.toml", "v1-plan": "plan.toml"}
#: This drillctl's format version, and the hypothetical next one's (:data:`NEXT`).
V = schema.FORMAT_VERSION
N_RUNS = {"v1-grid": 8, "v1-plan": 4}
#: Every file of the fixture: 2 studies x (2 runs parts, 2 timeseries parts, stability,
#: record).
N_FILES = 12


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def dataset_of(path: Path) -> str:
    return path.parent.parent.name


def db_files(db: Path) -> list[Path]:
    return sorted(p for p in db.rglob("*.parquet") if "quarantine" not in p.parts)


def version(path: Path) -> int:
    return file_format(pq.read_schema(path), dataset_of(path)).version


def data(path: Path) -> pa.Table:
    """A file's rows and columns as stored (metadata aside)."""
    return pq.read_table(path).replace_schema_metadata(None)


def _nulls_as_none(df: pd.DataFrame) -> pd.DataFrame:
    """An engine's frame with pandas' nullable booleans as drillctl's reader gives them
    (object, None where null): an upgraded older part has a boolean column declared since
    that reads null, which DuckDB returns as ``<NA>`` and pyarrow as ``None``."""
    cols = [c for c in df.columns if isinstance(df[c].dtype, pd.BooleanDtype)]
    return df.astype({c: object for c in cols}).where(df.notna() | ~df.columns.isin(cols),
                                                      None)


def same(a: pa.Table, b: pa.Table) -> bool:
    """The same columns (names, types, order), rows and values, NaN equal to NaN."""
    if a.schema.remove_metadata() != b.schema.remove_metadata():
        return False
    try:
        pd.testing.assert_frame_equal(a.to_pandas(), b.to_pandas(), check_exact=True)
    except AssertionError:
        return False
    return True


def in_current_format(table: pa.Table, dataset: str) -> pa.Table:
    """A format-1 file's rows as this drillctl stores them (drillctl.schema, "Format
    versions"): runs without ``sensor_offset_ft`` (format 2); time-series ``run_id`` a
    ``large_string``; the declared columns in the declared order, those added since
    version 1 null (format 3: the loops as they run, ``max_duty``, the positions; none of
    them derivable from a format-1 part), except ``accepted`` (status ok: there were no
    criteria) and ``failed_criteria`` (empty, or ``status``)."""
    if dataset == "runs":
        ok = pc.equal(table.column("status"), "ok")
        derived = {"accepted": ok, "failed_criteria": pc.if_else(ok, "", "status")}
        table = table.drop_columns(["sensor_offset_ft"])
        for name, values in derived.items():
            c = schema.column(name)
            table = table.append_column(
                pa.field(name, c.arrow_type, metadata={b"unit": c.unit.encode()}),
                values.cast(c.arrow_type))
    elif dataset == "timeseries":
        i = table.column_names.index("run_id")
        table = table.set_column(i, table.schema.field(i).with_type(pa.large_string()),
                                 table.column(i).cast(pa.large_string()))
    if dataset in ("runs", "timeseries"):
        cols = schema.TABLES[dataset]
        assert all(c.derive is None or c.name in table.column_names
                   for c in cols if c.since > 1)
        table = pa.Table.from_arrays(
            [table.column(c.name) if c.name in table.column_names
             else pa.nulls(table.num_rows, c.arrow_type) for c in cols],
            schema=pa.schema([table.schema.field(c.name) if c.name in table.column_names
                              else pa.field(c.name, c.arrow_type) for c in cols]))
    return table


#: The Arrow schemas of f761749's runs and timeseries parts: the fixture's own.
F1_SCHEMAS = {ds: pq.read_schema(next((FIXTURE / "db" / ds).rglob("part-*.parquet")))
              for ds in ("runs", "timeseries")}


def as_format_1(db: Path) -> None:
    """Rewrite a database of this drillctl as the drillctl of commit f761749 wrote it
    (format version 1): runs and timeseries parts in that release's Arrow schema (the
    fixture's: its columns, order, types and units; the runs' ``sensor_offset_ft``, the
    loops' delay as a length, computed back as delay times ROP), no format_version key in
    any file, none in the study records.  The values are this drillctl's."""
    for path in db_files(db):
        table = pq.read_table(path)
        dataset = dataset_of(path)
        if dataset == "runs":
            table = table.append_column("sensor_offset_ft", pc.multiply(
                table.column("delay_min"), pc.divide(table.column("rop_ft_per_hr"), 60.0)))
        if dataset in F1_SCHEMAS:
            want = F1_SCHEMAS[dataset]
            table = pa.Table.from_arrays([table.column(f.name).cast(f.type) for f in want],
                                         schema=want)
        if path.name == STUDY_FILE:
            table = table.drop_columns(["format_version"])
        table = table.replace_schema_metadata(None)
        pq.write_table(table, path, **write_options(table))


@pytest.fixture
def v1(tmp_path) -> Path:
    """A copy of the format-1 database and its study files (``v1 / "db"``)."""
    shutil.copytree(FIXTURE, tmp_path / "format1")
    return tmp_path / "format1"


# ----------------------------------------------------------------------------- reading


def test_the_fixture_is_format_1_as_f761749_wrote_it():
    files = db_files(FIXTURE / "db")
    assert len(files) == N_FILES
    for path in files:
        assert FORMAT_KEY not in (pq.read_schema(path).metadata or {}), path
        assert version(path) == 1
    for sid in FILES:
        record = pq.read_table(FIXTURE / "db" / "studies" / f"study_id={sid}" / STUDY_FILE)
        assert record.column("git_commit")[0].as_py().startswith("f761749")
        assert "format_version" not in record.column_names
    f761749 = {c.name for c in schema.RUNS if c.since <= 1} | {"sensor_offset_ft"}
    for path in (FIXTURE / "db" / "runs").rglob("part-*.parquet"):
        assert set(pq.read_schema(path).names) == f761749


@pytest.mark.parametrize("sid", list(FILES))
def test_drillctl_reads_format_1_as_its_own_layout(v1, sid):
    """Every declared column, the stored rows and values, time series and stability."""
    db = RunDatabase(v1 / "db")
    runs = db.read_runs(sid)
    assert list(runs.columns) == ["study_id", *[c.name for c in schema.RUNS]]
    raw = pa.concat_tables([in_current_format(data(p), "runs") for p in
                            sorted((v1 / "db" / "runs" / f"study_id={sid}").glob("*.parquet"))])
    ref = raw.to_pandas().sort_values("run_id").reset_index(drop=True)
    got = runs.drop(columns="study_id").sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(got, ref, check_exact=True)
    assert runs.attrs["units"]["rop_ft_per_hr"] == "ft/hr"
    ts = db.read_timeseries(sid)
    assert set(ts["run_id"]) == set(runs["run_id"]) and len(ts) > 0
    assert not db.read_stability(sid).empty
    assert db.list_studies().set_index("study_id").loc[sid, "complete"]


def test_runs_show_prints_whole_run_ids(v1):
    listing = cli("runs", "list", "--db", v1 / "db", "--format", "csv")
    assert listing.exit_code == 0, listing.output
    shown = cli("runs", "show", "v1-grid", "--db", v1 / "db")
    assert shown.exit_code == 0, shown.output
    ids = RunDatabase(v1 / "db").read_runs("v1-grid")["run_id"]
    assert all(len(r) == 16 and r in shown.stdout for r in ids)  # a user copies them


def test_a_report_of_format_1_shows_the_stored_values(v1, tmp_path, no_pixels):
    """The report of a study as f761749 stored it builds, and its metrics table holds the
    stored values of every run (read back from its CSV, which writes floats exactly).
    Every section and figure is built from what the report read; only the figures'
    rasterisation is stubbed (:func:`conftest.no_pixels`)."""
    result = cli("report", "v1-grid", "--db", v1 / "db", "--out", tmp_path / "rep")
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stderr
    shown = pd.read_csv(tmp_path / "rep" / "metrics.csv", dtype={"run_id": str})
    raw = pa.concat_tables([data(p) for p in
                            (v1 / "db" / "runs" / "study_id=v1-grid").glob("*.parquet")])
    raw = raw.to_pandas().set_index("run_id").loc[shown["run_id"]]
    for col in ("rop_ft_per_hr", "turn_rate_deg_per_100ft", "azi_final_abs_error_rad",
                "inc_iae_rad_min", "azi_delay_margin_ft"):
        np.testing.assert_array_equal(shown[col].to_numpy(float), raw[col].to_numpy(float))


# ----------------------------------------------------------------------------- upgrading


def test_db_check_counts_the_versions_and_db_upgrade_rewrites_without_simulating(v1):
    db = v1 / "db"
    found = cli("db", "check", "--db", db)
    assert found.exit_code == 1, found.output
    assert found.stdout.count("older-format:") == 2
    assert f"format version 1 (12 files); this drillctl writes {V}" in found.stdout
    assert "`drillctl db upgrade v1-grid`" in found.stdout
    before = {p: data(p) for p in db_files(db)}
    records = {sid: RunDatabase(db).read_study(sid) for sid in FILES}

    done = cli("db", "upgrade", "--db", db)
    assert done.exit_code == 0, done.output
    for sid in FILES:
        assert f"{sid}: 6 files upgraded from format version 1 to {V}" in done.stdout
        assert "no run recomputed" in done.stdout
    for path, table in before.items():
        assert version(path) == formats.CURRENT.version, path
        if path.name == STUDY_FILE:
            assert same(data(path).drop_columns(["format_version"]), table)
        else:  # the same rows and values, in this format's columns
            assert same(data(path), in_current_format(table, dataset_of(path))), path
    for sid, record in records.items():
        assert RunDatabase(db).read_study(sid) == {**record, "format_version": V}
    for path in (db / "runs").rglob("part-*.parquet"):  # the declared layout exactly
        s = pq.read_schema(path)
        assert s.names == [c.name for c in schema.RUNS]
        assert all(s.field(c.name).type == c.arrow_type
                   and s.field(c.name).metadata[b"unit"].decode() == c.unit
                   for c in schema.RUNS)
    checked = cli("db", "check", "--db", db)
    assert checked.exit_code == 0, checked.output
    assert f"format version {V} (12 files)" in checked.stdout
    bytes_now = {p: p.read_bytes() for p in db_files(db)}
    again = cli("db", "upgrade", "v1-grid", "--db", db)
    assert again.exit_code == 0 and f"v1-grid: already in format version {V}" in again.stdout
    assert {p: p.read_bytes() for p in db_files(db)} == bytes_now


@pytest.mark.parametrize("engine", list(ENGINES))
def test_every_engine_reads_an_upgraded_format_1_database(v1, engine):
    """drillctl on the database as f761749 left it, and pandas, pyarrow.dataset, DuckDB and
    polars on it upgraded: the same rows, columns and values."""
    db = RunDatabase(v1 / "db")
    ours = db.read_runs().sort_values(["study_id", "run_id"]).reset_index(drop=True)
    assert upgrade_database(db)
    again = db.read_runs().sort_values(["study_id", "run_id"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(again, ours, check_exact=True)
    for study in (None, *FILES):
        theirs = _nulls_as_none(ENGINES[engine](db, study))
        theirs = theirs.assign(study_id=theirs["study_id"].astype(str))
        theirs = theirs.sort_values(["study_id", "run_id"]).reset_index(drop=True)
        want = ours if study is None else ours[ours["study_id"] == study].reset_index(drop=True)
        assert sorted(theirs.columns) == sorted(want.columns)
        pd.testing.assert_frame_equal(nulls_as_none(theirs[want.columns]),
                                      nulls_as_none(want), check_dtype=False,
                                      check_exact=True)


def test_a_resumed_sweep_upgrades_its_study_and_computes_only_what_is_missing(v1):
    """A format-1 study whose last batch was lost: the sweep runs those runs only, keeps the
    stored ones as they are (their timings too: not recomputed), rewrites the study's files
    in this format and names the other study still in format 1."""
    db = v1 / "db"
    kept, lost = sorted((db / "runs" / "study_id=v1-grid").glob("part-*.parquet"))
    for dataset in ("runs", "timeseries"):
        (db / dataset / "study_id=v1-grid" / lost.name).unlink()
    kept_rows = data(kept)
    plan_files = {p: p.read_bytes() for p in db_files(db) if "v1-plan" in str(p)}

    result = cli("sweep", v1 / "grid.toml", "--db", db, "--jobs", "1")
    assert result.exit_code == 0, result.output
    assert "4 already stored, 4 run: 4 ok" in result.stderr
    assert f"v1-grid: 4 files upgraded from format version 1 to {V}" in result.stderr
    assert ("1 other study of this database in an older format version (v1-plan): "
            "`drillctl db upgrade` rewrites it") in result.stderr
    assert same(data(kept), in_current_format(kept_rows, "runs"))  # wall_time_s too: not rerun
    assert all(version(p) == V for p in db_files(db) if "v1-grid" in str(p))
    assert {p: p.read_bytes() for p in db_files(db) if "v1-plan" in str(p)} == plan_files
    listed = RunDatabase(db).list_studies().set_index("study_id")
    assert listed.loc["v1-grid", "complete"] and listed.loc["v1-grid", "n_runs"] == 8


def test_only_a_change_of_the_kernels_recomputes_runs(v1, monkeypatch):
    """The same format-1 study under another KERNEL_VERSION: its runs are superseded (other
    run ids), moved to quarantine and computed again."""
    import drillctl.study.plan as plan_mod

    monkeypatch.setattr(plan_mod, "KERNEL_VERSION", plan_mod.KERNEL_VERSION + 1)
    result = cli("sweep", v1 / "plan.toml", "--db", v1 / "db", "--jobs", "1")
    assert result.exit_code == 0, result.output
    assert ("v1-plan: 2 parts of an older drillctl moved to quarantine/ (4 runs superseded, "
            "0 recomputed)") in result.stderr
    assert "0 already stored, 4 run: 4 ok" in result.stderr


def test_aged_files_are_what_f761749_wrote(tmp_path):
    """:func:`as_format_1` turns this drillctl's files into f761749's: parts in its Arrow
    schema (field units, no key), records with its fields, and drillctl reads them as it
    reads the fixture (the same columns, types and units)."""
    db = tmp_path / "db"
    f = tmp_path / "grid.toml"
    f.write_text((FIXTURE / "grid.toml").read_text())
    assert cli("sweep", f, "--db", db, "--jobs", "1", "--batch-size", "4").exit_code == 0
    as_format_1(db)
    for dataset in ("runs", "timeseries", "stability", "studies"):
        ours = next((db / dataset / "study_id=v1-grid").glob("*.parquet"))
        theirs = next((FIXTURE / "db" / dataset / "study_id=v1-grid").glob("*.parquet"))
        if dataset == "studies":
            assert pq.read_schema(ours).names == pq.read_schema(theirs).names
        else:
            assert pq.read_schema(ours).equals(pq.read_schema(theirs), check_metadata=True)
    ours, theirs = RunDatabase(db).read_runs(), RunDatabase(FIXTURE / "db").read_runs("v1-grid")
    assert list(ours.columns) == list(theirs.columns)
    assert ours.dtypes.equals(theirs.dtypes) and ours.attrs == theirs.attrs


def test_reproduce_on_a_format_1_database(tmp_path, paper_db):
    """The paper studies as f761749 stored them: read as they are (the same claims), and
    `drillctl reproduce` upgrades them without running anything again."""
    from drillctl.claims import claim_c2, claim_c3
    from drillctl.reproduce import read_paper_data, run_reproduction

    db = tmp_path / "db"
    shutil.copytree(paper_db, db)
    as_format_1(db)
    ref = read_paper_data(RunDatabase(paper_db))
    old = read_paper_data(RunDatabase(db))
    for claim in (claim_c2, claim_c3):
        assert claim(old) == claim(ref)
    said = {}
    run_reproduction(RunDatabase(db), jobs=1, report=lambda n, s: said.setdefault(n, s))
    assert all(s.ran == 0 for s in said.values()), {n: s.ran for n, s in said.items()}
    assert all(f"upgraded from format version 1 to {V}" in s.upgraded for s in said.values())
    assert all(version(p) == V for p in db_files(db))
    new = read_paper_data(RunDatabase(db))
    for claim in (claim_c2, claim_c3):
        assert claim(new) == claim(ref)


# ----------------------------------------------------------------------------- newer layout


def _next(table: tuple[schema.Column, ...], dataset: str) -> tuple[schema.Column, ...]:
    """The columns of :data:`NEXT`: ``run_id`` a ``string`` (32-bit offsets) in the runs and
    the time series; in the runs, ``inc_delay_margin_ft`` added in version V + 1 (derived
    from the margin in minutes and the ROP), ``next_release_md_ft`` added (not derivable:
    null) and ``saturated_share`` dropped."""
    derive = schema.Derived(
        ("inc_delay_margin_min", "rop_ft_per_hr"),
        lambda m, rop: pc.multiply(m, pc.divide(rop, 60.0)),
        "delay margin [min] x ROP [ft/hr] / 60")
    cols = []
    for c in table:
        if c.name == "saturated_share":
            continue
        if c.name == "run_id":
            c = dataclasses.replace(c, dtype="string")
        if c.name == "inc_delay_margin_ft":
            c = dataclasses.replace(c, since=V + 1, derive=derive)
        cols.append(c)
    if dataset == "runs":
        cols.append(schema.Column("next_release_md_ft", "float64", "ft", "metric",
                                  "bit MD at the end", since=V + 1))
    return tuple(cols)


#: A hypothetical next release's layout: the changes the schema's rules allow, on top of
#: this release's (a format-1 part goes through both).
NEXT = Layout(V + 1, {**schema.TABLES, "runs": _next(schema.RUNS, "runs"),
                      "timeseries": _next(schema.TIMESERIES, "timeseries")},
              removed=schema.REMOVED + (schema.Removed("runs", "saturated_share", V + 1,
                                                       "gone"),),
              retyped=schema.RETYPED + tuple(
                  schema.Retyped(ds, "run_id", V + 1, "32-bit offsets") for ds in
                  ("runs", "timeseries")))


def _current_part_without(db: Path, sid: str, column: str, tmp: Path
                          ) -> tuple[Path, pa.Table]:
    """A runs part of this format version written before ``column`` existed, added to
    ``db`` (with its timeseries part): the study's first part as this format stores it
    (upgraded in a copy of the database), under a new part id, its runs renamed (so they are
    not duplicates), ``column`` dropped."""
    shutil.copytree(db, tmp)
    assert all(u.done for u in upgrade_database(RunDatabase(tmp)))
    src = sorted((tmp / "runs" / f"study_id={sid}").glob("part-*.parquet"))[0]
    name = "part-09999999999999999999-1-v2.parquet"
    renamed = {}
    for dataset in ("timeseries", "runs"):
        table = pq.read_table(tmp / dataset / f"study_id={sid}" / src.name)
        assert version(tmp / dataset / f"study_id={sid}" / src.name) == V
        ids = pc.replace_substring_regex(table.column("run_id"), "^..", "v2")
        table = table.set_column(0, table.schema.field(0), ids)
        if dataset == "runs":
            renamed = table
            table = table.drop_columns([column])
        pq.write_table(table, db / dataset / f"study_id={sid}" / name)  # its key: V
    return db / "runs" / f"study_id={sid}" / name, renamed


def test_a_part_missing_a_newer_column_reads_it_derived(v1, tmp_path):
    path, full = _current_part_without(v1 / "db", "v1-grid", "inc_delay_margin_ft",
                                         tmp_path / "upgraded")
    table, fmt = read_current(path, "runs", layout=NEXT)
    assert fmt.version == V and fmt.older(NEXT)
    assert table.column_names == ["study_id", *[c.name for c in NEXT.tables["runs"]]]
    np.testing.assert_allclose(table.column("inc_delay_margin_ft").to_numpy(),
                               full.column("inc_delay_margin_ft").to_numpy(), rtol=1e-14)
    assert table.column("next_release_md_ft").null_count == table.num_rows
    assert table.schema.field("run_id").type == pa.string()
    assert table.schema.field("next_release_md_ft").metadata == {b"unit": b"ft"}
    some, _ = read_current(path, "runs", ["inc_delay_margin_ft"], layout=NEXT)
    assert some.column_names == ["study_id", "inc_delay_margin_ft"]


def test_a_newer_layout_reads_and_upgrades_every_older_part(v1, tmp_path, monkeypatch):
    """This drillctl as the next release (NEXT): a database holding format-1 parts and a
    part of this format without a column added since reads with the next layout's columns in
    every row, `db upgrade` rewrites every file in version V + 1, and then every engine reads
    what drillctl reads, run_id of one type in every part."""
    db = v1 / "db"
    path, full = _current_part_without(db, "v1-grid", "inc_delay_margin_ft",
                                         tmp_path / "upgraded")
    monkeypatch.setattr(formats, "CURRENT", NEXT)
    database = RunDatabase(db)
    runs = database.read_runs()
    assert list(runs.columns) == ["study_id", *[c.name for c in NEXT.tables["runs"]]]
    assert len(runs) == 8 + 4 + 4 and runs["next_release_md_ft"].isna().all()
    derived = runs.set_index("run_id").loc[full.column("run_id").to_pylist()]
    np.testing.assert_allclose(derived["inc_delay_margin_ft"],
                               full.column("inc_delay_margin_ft").to_numpy(), rtol=1e-14)
    found = cli("db", "check", "--db", db)
    assert f"format version {V} (2 files), 1 (12 files); this drillctl writes {V + 1}" in \
        found.stdout

    upgraded = upgrade_database(database)
    assert all(u.done for u in upgraded)
    assert all(version(p) == V + 1 for p in db_files(db))
    after = database.read_runs().sort_values(["study_id", "run_id"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(
        after, runs.sort_values(["study_id", "run_id"]).reset_index(drop=True),
        check_exact=True)
    for p in [*(db / "runs").rglob("part-*.parquet"), *(db / "timeseries").rglob("*.parquet")]:
        assert pq.read_schema(p).field("run_id").type == pa.string()  # one type everywhere
    assert "saturated_share" not in after and "sensor_offset_ft" not in after
    for engine in ENGINES:
        theirs = _nulls_as_none(ENGINES[engine](database))
        theirs = theirs.assign(study_id=theirs["study_id"].astype(str))
        theirs = theirs.sort_values(["study_id", "run_id"]).reset_index(drop=True)
        assert sorted(theirs.columns) == sorted(after.columns), engine
        pd.testing.assert_frame_equal(nulls_as_none(theirs[after.columns]),
                                      nulls_as_none(after), check_dtype=False,
                                      check_exact=True)


def test_files_of_a_newer_drillctl_are_refused_and_left_alone(v1):
    db = v1 / "db"
    victim = sorted((db / "runs" / "study_id=v1-grid").glob("part-*.parquet"))[0]
    pq.write_table(formats.stamp(pq.read_table(victim), formats.CURRENT.version + 1), victim)
    before = {p: p.read_bytes() for p in db_files(db)}
    with pytest.raises(NewerFormat, match="written by a newer drillctl"):
        RunDatabase(db).read_runs("v1-grid")
    for args in (("runs", "show", "v1-grid"), ("report", "v1-grid", "--out", v1 / "rep"),
                 ("sweep", v1 / "grid.toml"), ("db", "upgrade", "v1-grid")):
        result = cli(*args, "--db", db)
        assert result.exit_code == 1, (args, result.output)
        assert f"{victim} is in format version {V + 1}, written by a newer drillctl" in \
            result.stderr, result.stderr
        assert "Traceback" not in result.output
    checked = cli("db", "check", "--db", db, "--repair")
    assert checked.exit_code == 1 and "newer-format: v1-grid:" in checked.stdout
    assert {p: p.read_bytes() for p in db_files(db)} == before  # nothing moved or written
    assert not (db / "quarantine").exists()
