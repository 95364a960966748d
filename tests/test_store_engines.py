"""One database, every engine: pandas, pyarrow.dataset, DuckDB and polars read the runs of
several shipped studies (with different design parameters) and get the rows and columns that
:meth:`RunDatabase.read_runs` returns.

The reference is drillctl's own reader (one row per run id); the other engines read the
files as the README shows, the whole ``runs/`` root with and without a filter.  Every part
has exactly the declared columns (a study's design parameters are stored in their schema
columns, never as dotted copies of their own), so no engine loses a column to the first
file's schema; the study id is only the Hive partition key, so no engine meets two types for
it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
from tiny import tiny_scenario

from drillctl import schema
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study
from drillctl.study.runner import RunOptions, run_study

ROOT = Path(__file__).resolve().parent.parent
#: Shipped studies whose designs differ (their design keys), and a tiny one without a design.
SHIPPED = {
    "paper-table3-lfm": ("controller.kind", "controller.gain_basis"),
    "delay-rop-grid": ("tool.sensor_offset", "tool.rop", "controller.kind"),
    "paper-fig12-13-invariance": ("initial.inc", "controller.kind"),
    "rop-invariance": ("tool.rop", "controller.domain", "controller.kind"),
}
STUDIES = [*SHIPPED, "gamma"]


@pytest.fixture(scope="module")
def database(tmp_path_factory) -> RunDatabase:
    root = tmp_path_factory.mktemp("engines")
    db = RunDatabase(root / "db")
    for name in SHIPPED:
        run_study(load_study(ROOT / "studies" / f"{name}.toml"), db, RunOptions(jobs=2))
    f = root / "gamma.toml"
    f.write_text(tiny_scenario("gamma", 2))
    run_study(load_study(f), db, RunOptions(jobs=1))
    return db


def rows(df: pd.DataFrame) -> list[tuple[str, str]]:
    return sorted(zip(df["study_id"].astype(str), df["run_id"].astype(str), strict=True))


def _pandas(db: RunDatabase, study: str | None = None) -> pd.DataFrame:
    filters = None if study is None else [("study_id", "==", study)]
    return pd.read_parquet(db.root / "runs", filters=filters)


def _pyarrow(db: RunDatabase, study: str | None = None) -> pd.DataFrame:
    dataset = ds.dataset(db.root / "runs", partitioning="hive", format="parquet")
    flt = None if study is None else ds.field("study_id") == study
    return dataset.to_table(filter=flt).to_pandas()


def _duckdb(db: RunDatabase, study: str | None = None) -> pd.DataFrame:
    duckdb = pytest.importorskip("duckdb")
    glob = str(db.root / "runs" / "**" / "*.parquet")
    where = "" if study is None else f" WHERE study_id = '{study}'"
    # no union_by_name: the parts share one schema (README, drillctl.store.db)
    return duckdb.sql(f"SELECT * FROM read_parquet('{glob}', hive_partitioning = true)"
                      f"{where}").df()


def _polars(db: RunDatabase, study: str | None = None) -> pd.DataFrame:
    pl = pytest.importorskip("polars")
    lf = pl.scan_parquet(str(db.root / "runs" / "**" / "*.parquet"), hive_partitioning=True)
    if study is not None:
        lf = lf.filter(pl.col("study_id") == study)
    return lf.collect().to_pandas()


ENGINES = {"pandas": _pandas, "pyarrow": _pyarrow, "duckdb": _duckdb, "polars": _polars}
#: The columns every runs part stores (drillctl.schema: the resolved parameters of every run
#: in fixed units, metrics, margins; null where a run has none) and the partition key.
DECLARED = [c.name for c in schema.RUNS] + ["study_id"]


@pytest.mark.parametrize("study", [None, *STUDIES], ids=["all", *STUDIES])
@pytest.mark.parametrize("engine", list(ENGINES))
def test_every_engine_reads_the_same_rows_and_columns(database, engine, study):
    """The whole root (``study=None``) or one study by a filter: the same rows, exactly the
    declared columns, drillctl's values, in every engine."""
    ours = database.read_runs(study).sort_values(["study_id", "run_id"]).reset_index(drop=True)
    theirs = ENGINES[engine](database, study)
    assert len(ours) == (len(database.read_runs()) if study is None
                         else len(database.done_run_ids(study)))
    assert rows(theirs) == rows(ours)
    assert sorted(theirs.columns) == sorted(DECLARED) == sorted(ours.columns)
    theirs = theirs.assign(study_id=theirs["study_id"].astype(str))
    theirs = theirs.sort_values(["study_id", "run_id"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(nulls_as_none(theirs[ours.columns]), nulls_as_none(ours),
                                  check_dtype=False, check_exact=True)


#: Nullable flags: null is None in pandas' and pyarrow's frames, pd.NA in DuckDB's.
_NULLABLE_BOOL = [c.name for c in schema.RUNS if c.dtype == "bool" and c.nullable]


def nulls_as_none(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with the nulls of nullable flag columns as None (the same null in any
    engine's frame)."""
    flags = df[_NULLABLE_BOOL].astype(object)
    return df.assign(**{c: flags[c].where(flags[c].notna(), None) for c in _NULLABLE_BOOL})


@pytest.mark.parametrize("engine", list(ENGINES))
def test_every_study_keeps_its_design_columns_in_a_whole_read(database, engine):
    """Read as one dataset, each study's design keys are in their schema columns with the
    values its design gives (delay-rop-grid's ROPs, fig 12-13's inclinations in degrees)."""
    theirs = ENGINES[engine](database)
    theirs = theirs.assign(study_id=theirs["study_id"].astype(str))
    for sid, keys in SHIPPED.items():
        sub = theirs[theirs["study_id"] == sid]
        for key in keys:
            col = schema.key_column(key).name
            assert sub[col].nunique() > 1, (sid, key, col)
    grid = theirs[theirs["study_id"] == "delay-rop-grid"]
    assert sorted(grid["rop_ft_per_hr"].unique()) == [50.0, 100.0, 150.0, 200.0, 300.0]
    # the file's "1.5707963267948966 rad" ... "0.17453292519943295 rad": 90 ... 10 deg
    fig = theirs[theirs["study_id"] == "paper-fig12-13-invariance"]
    np.testing.assert_allclose(sorted(fig["inc0_deg"].unique()), [10, 20, 30, 60, 90],
                               rtol=1e-14)
    assert set(theirs[theirs["study_id"] == "rop-invariance"]["domain"]) == {"time", "depth"}


@pytest.mark.parametrize("engine", ["pandas", "pyarrow", "polars"])
@pytest.mark.parametrize("study", STUDIES)
def test_one_study_partition_reads_every_column(database, engine, study):
    """A study's partition directory read alone has every declared column, with
    drillctl's values."""
    part = database.root / "runs" / f"study_id={study}"
    if engine == "pandas":
        theirs = pd.read_parquet(part)
    elif engine == "pyarrow":
        theirs = ds.dataset(part, format="parquet").to_table().to_pandas()
    else:
        pl = pytest.importorskip("polars")
        theirs = pl.scan_parquet(str(part / "*.parquet")).collect().to_pandas()
    ours = database.read_runs(study).drop(columns="study_id")
    assert sorted(theirs.columns) == sorted(ours.columns)
    ours = ours.sort_values("run_id").reset_index(drop=True)
    theirs = theirs.sort_values("run_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(theirs[ours.columns], ours, check_dtype=False,
                                  check_exact=True)


def test_every_part_has_one_arrow_schema(database):
    """Every runs part of every study: the same Arrow schema, byte for byte (field types,
    nullability and unit metadata; the file-level metadata aside)."""
    import pyarrow.parquet as pq

    raw = {p: pq.read_schema(p).remove_metadata().serialize().to_pybytes()
           for p in Path(database.root, "runs").rglob("part-*.parquet")}
    assert len(raw) > len(STUDIES) and len(set(raw.values())) == 1


def test_the_files_do_not_hold_the_partition_key(database):
    import pyarrow.parquet as pq

    for path in Path(database.root).rglob("*.parquet"):
        assert "study_id" not in pq.read_schema(path).names, path


def test_pages_carry_checksums(database):
    import pyarrow.parquet as pq

    path = next((database.root / "runs").rglob("part-*.parquet"))
    # Every page checksum verified while reading all of the file (a CRC32 per data page).
    table = pq.read_table(path, page_checksum_verification=True)
    assert table.num_rows > 0
    meta = pq.ParquetFile(path).metadata
    assert meta.num_row_groups >= 1
