"""Reading at scale: ``--where``, ``--columns``, ``--sort`` and ``--limit`` evaluated as the
Parquet files are read, and ``runs list`` from the footers.

The references are independent of the reader under test: pandas' own
:meth:`~pandas.DataFrame.query` on the whole table read at once (the semantics ``--where``
promises), Python's ``sorted`` on (missing, value, stored position) for the order, the text
pandas writes for the whole frame for the streamed CSV and JSON, and the counts of the
stored rows for the listing.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from test_formats import NEXT, _current_part_without, v1
from test_selfheal import cli, make_study, sweep

from drillctl.errors import StoreError
from drillctl.export import records, to_csv
from drillctl.store import formats
from drillctl.store.db import RunDatabase
from drillctl.store.status import completeness, study_rows

__all__ = ["v1"]  # the format-1 fixture, shared with test_formats

SID = "scan"
UNITS = {"x_m": "m", "y_n": "1", "rop_ft_per_hr": "ft/hr"}


def _part(ids, rng, *, with_b: bool = True, with_y: bool = True) -> pd.DataFrame:
    n = len(ids)
    x = rng.uniform(0.0, 1.0, n)
    x[rng.uniform(size=n) < 0.15] = np.nan  # missing values
    df = pd.DataFrame({
        "run_id": ids,
        "x_m": x,
        "s": rng.choice(["a", "b", "c", None], n),
        "rop_ft_per_hr": rng.choice([100.0, 200.0, 300.0], n),
        "status": rng.choice(["ok", "ok", "ok", "diverged", "failed"], n),
        "controller": rng.choice(["pi", "qbpi"], n),
    })
    if with_y:
        df["y_n"] = rng.integers(0, 6, n)
    if with_b:
        df["b"] = rng.uniform(size=n) < 0.5
    return df


@pytest.fixture(scope="module")
def db(tmp_path_factory) -> RunDatabase:
    """Four parts of one study, written as a sweep writes them (footers with counts), one
    without the integer column (its rows read it as missing)."""
    db = RunDatabase(tmp_path_factory.mktemp("scan") / "db")
    rng = np.random.default_rng(7)
    k = 0
    for n, kw in ((40, {}), (25, {"with_y": False}), (1, {}), (34, {})):
        ids = [f"r{j:04d}" for j in range(k, k + n)]
        k += n
        part = _part(ids, rng, **kw)
        db.write_batch(SID, part, None, {c: u for c, u in UNITS.items() if c in part})
    return db


@pytest.fixture(scope="module")
def whole(db) -> pd.DataFrame:
    """Every row read at once, no condition (the reference the others are filtered from)."""
    df = db.read_runs(SID)
    assert len(df) == 100
    return df


WHERE = {
    "greater": "x_m > 0.5",
    "not-equal-nan-true": "x_m != x_m",
    "not": "not x_m > 0.5",
    "invert": "~(x_m > 0.5)",
    "and-text": "x_m >= 0.2 and s == 'a'",
    "text-not-equal-none-true": "s != 'a'",
    "in-list": "s in ['a', 'b']",
    "not-in-list": "s not in ['a']",
    "equal-list-is-in": "s == ['b', 'c']",
    "chained": "0.2 < x_m <= 0.8",
    "isna": "x_m.isna()",
    "notna-ampersand": "x_m.notna() & y_n > 2",
    "abs-or-bar": "abs(x_m - 0.5) < 0.1 | y_n == 3",
    "true-division": "y_n / 4 > 0.5",
    "power": "x_m ** 2 > 0.25",
    "unary-minus": "-x_m < -0.5",
    "two-columns": "x_m * 10 > y_n",
    "boolean-column": "b",
    "boolean-equal": "b == False and status == 'ok'",
    "double-quotes": 'controller == "qbpi" or status != "ok"',
}


@pytest.mark.parametrize("expr", list(WHERE.values()), ids=list(WHERE))
def test_where_selects_what_pandas_query_selects(db, whole, expr):
    ours = db.read_runs(SID, where=expr)
    theirs = whole.query(expr).reset_index(drop=True)
    assert len(theirs) not in (0, len(whole))  # a condition that selects something
    # (an integer column with missing values is float in the whole frame, and integer in
    # a selection without one)
    pd.testing.assert_frame_equal(ours, theirs, check_exact=True, check_dtype=False)


@pytest.mark.parametrize(("expr", "says"), [
    ("s > 1", "compares a text with a number"),
    ("s.str.startswith('a')", "is a call the Parquet reader does not evaluate"),
    ("x_m > @limit", "'@' names a Python variable"),
    ("nope > 1", "unknown column 'nope'"),
    ("x_m >", "not valid syntax"),
    ("x_m", "is a number, not a condition"),
    ("max(x_m) > 0.5", "is a call the Parquet reader does not evaluate"),
    ("tool.rop > 150", "tool.rop is stored as rop_ft_per_hr [ft/hr]"),
], ids=["text-vs-number", "string-method", "local-variable", "unknown-column", "syntax",
        "not-a-condition", "aggregate", "dotted-key"])
def test_what_cannot_be_pushed_down_is_refused_by_name(db, expr, says):
    """Never evaluated in part: the message names the piece, what is supported and the
    columns; through the CLI a user error (exit 2) naming --where, nothing printed."""
    with pytest.raises(StoreError, match="bad where expression") as exc:
        db.read_runs(SID, where=expr)
    assert says in str(exc.value)
    assert ("available columns: study_id, run_id" in str(exc.value)
            or "write the column" in str(exc.value))
    res = cli("runs", "show", SID, "--db", db.root, "--where", expr)
    assert res.exit_code == 2 and says in res.output and "--where" in res.output
    assert res.stdout == ""


def _reference_order(df: pd.DataFrame, col: str, desc: bool) -> list[str]:
    """Run ids sorted by ``col`` (stable: ties in stored order; missing values last in
    either direction), by Python's sorted on keys built here."""
    present = [(v, i) for i, v in enumerate(df[col]) if not pd.isna(v)]
    missing = [i for i, v in enumerate(df[col]) if pd.isna(v)]
    # sorted is stable also with reverse=True: ties keep their stored order
    order = [i for _, i in sorted(present, key=lambda p: p[0], reverse=desc)]
    return [df["run_id"][i] for i in order + missing]


@pytest.mark.parametrize("limit", [None, 7, 0], ids=["all", "top-7", "none"])
@pytest.mark.parametrize("sort", ["x_m", "x_m:desc", "s", "s:desc", "rop_ft_per_hr:desc",
                                  "y_n"])
def test_sort_and_limit(db, whole, sort, limit):
    col, _, direction = sort.partition(":")
    want = _reference_order(whole, col, direction == "desc")
    want = want if limit is None else want[:limit]
    got = db.read_runs(SID, sort=sort, limit=limit)
    assert got["run_id"].tolist() == want
    pd.testing.assert_frame_equal(
        got, whole.set_index("run_id").loc[want].reset_index()[list(whole.columns)],
        check_exact=True, check_dtype=False)


def test_sort_limit_and_where_together_and_the_count(db, whole):
    expr = "status == 'ok' and x_m.notna()"
    scan = db.scan_runs(SID, where=expr, sort="x_m:desc", limit=5,
                        columns=["run_id", "x_m"])
    got = scan.to_pandas()
    sub = whole.query(expr).reset_index(drop=True)
    assert got["run_id"].tolist() == _reference_order(sub, "x_m", True)[:5]
    assert list(got.columns) == ["run_id", "x_m"] and got.attrs["units"] == {"x_m": "m"}
    assert scan.matched() == len(sub)
    unsorted = db.scan_runs(SID, where=expr, limit=3)
    assert unsorted.to_pandas()["run_id"].tolist() == sub["run_id"].tolist()[:3]
    assert unsorted.matched() == len(sub)  # the rest counted from the condition's column


def test_a_table_says_how_many_rows_match(db, whole):
    res = cli("runs", "show", SID, "--db", db.root, "--where", "x_m > 0.5", "--columns",
              "run_id,x_m", "--limit", "3")
    assert res.exit_code == 0, res.output
    n = len(whole.query("x_m > 0.5"))
    assert f"{SID} ({n} rows)" in res.stdout
    assert f"({n - 3} more rows" in res.stderr
    for rid in whole.query("x_m > 0.5")["run_id"][:3]:
        assert rid in res.stdout


@pytest.mark.parametrize(("option", "value", "says"), [
    ("--sort", "x_m:sideways", "expected COLUMN or COLUMN:desc"),
    ("--sort", "nope", "unknown column"),
    ("--sort", "tool.rop", "tool.rop is stored as rop_ft_per_hr"),
    ("--limit", "-1", "expected a number of rows >= 0"),
    ("--format", "xml", "unknown format 'xml'"),
    ("--columns", "run_id,nope", "unknown column(s) 'nope'"),
])
def test_bad_options_are_user_errors(db, option, value, says):
    res = cli("runs", "show", SID, "--db", db.root, option, value)
    assert res.exit_code == 2 and says in res.output and option in res.output
    assert res.stdout == ""


def _without_int_nulls(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["y_n"].notna()].reset_index(drop=True).astype({"y_n": "int64"})


@pytest.mark.parametrize("where", [None, "y_n.notna() and x_m < 0.7"], ids=["all", "where"])
def test_streamed_csv_and_json_are_the_text_of_the_whole_frame(db, whole, where):
    """Streamed part by part, the same text as writing the frame read at once (rows with an
    integer column that has no missing value: a streamed chunk keeps its integers)."""
    expr = where or "y_n.notna()"
    frame = _without_int_nulls(whole.query(expr).reset_index(drop=True))
    csv = cli("runs", "show", SID, "--db", db.root, "--format", "csv", "--where", expr)
    assert csv.exit_code == 0, csv.output
    assert csv.stdout == to_csv(frame)
    js = cli("runs", "show", SID, "--db", db.root, "--format", "json", "--where", expr)
    assert js.exit_code == 0, js.output
    assert json.loads(js.stdout) == records(frame)
    empty = cli("runs", "show", SID, "--db", db.root, "--format", "json", "--where", "x_m > 2")
    assert empty.stdout == "[]\n"


def test_a_streamed_integer_column_with_missing_values_keeps_its_integers(db, whole):
    csv = cli("runs", "show", SID, "--db", db.root, "--format", "csv", "--columns",
              "run_id,y_n")
    rows = [line.split(",") for line in csv.stdout.splitlines()[1:]]
    want = ["" if pd.isna(v) else str(int(v)) for v in whole["y_n"]]
    assert [r[1] for r in rows] == want and "" in want


def test_a_limited_scan_reads_only_what_it_needs(db, monkeypatch):
    """With a limit and no sort, the parts after the one that fills it are read only in the
    condition's columns (to count), never in the others."""
    read = []
    orig = pq.ParquetFile.read_row_group

    def spy(self, i, columns=None, **kw):
        read.append(tuple(columns or ()))
        return orig(self, i, columns=columns, **kw)

    monkeypatch.setattr(pq.ParquetFile, "read_row_group", spy)
    scan = db.scan_runs(SID, where="x_m > 0.1", limit=2, columns=["run_id", "s"])
    scan.to_pandas()
    assert read == [("x_m",), ("run_id", "s")]  # the first part: condition, then the rest
    read.clear()
    scan.matched()
    assert read == [("x_m",)] * 3


def test_runs_list_reads_footers_only(db, monkeypatch):
    """No row of a part is read to list the studies: the footers' counts add up to the
    stored runs, per status, as the completeness of the study counts them."""
    def no_rows(*a, **k):
        raise AssertionError("a row of a runs part was read")

    read_part = RunDatabase.read_part

    def no_runs(self, path, dataset, *a, **k):
        if dataset == "runs":
            no_rows()
        return read_part(self, path, dataset, *a, **k)

    monkeypatch.setattr(pq.ParquetFile, "read_row_group", no_rows)
    monkeypatch.setattr(RunDatabase, "read_part", no_runs)
    (row,) = study_rows(db)
    monkeypatch.undo()
    c = completeness(db, SID)
    assert row["n_runs"] == c.stored == 100
    for status in ("ok", "diverged", "failed"):
        assert row[f"n_{status}"] == c.by_status.get(status, 0)


def test_a_sweeps_listing_matches_its_runs(tmp_path):
    f = make_study(tmp_path, "listed")
    assert sweep(f, tmp_path / "db").exit_code == 0
    res = cli("runs", "list", "--db", tmp_path / "db", "--format", "json")
    (row,) = json.loads(res.stdout)
    runs = RunDatabase(tmp_path / "db").read_runs("listed")
    assert row["n_runs"] == row["planned"] == len(runs) == 12 and row["complete"] is True
    assert row["n_ok"] == int((runs["status"] == "ok").sum())


def test_older_parts_read_the_same_through_the_pushed_down_path(v1, tmp_path, monkeypatch):
    """The next release's layout (test_formats.NEXT): format-1 parts and a format-2 part
    derive inc_delay_margin_ft from two stored columns; a condition on it, a sort by it and
    a projection of it read what filtering the whole table reads."""
    db = v1 / "db"
    _current_part_without(db, "v1-grid", "inc_delay_margin_ft", tmp_path / "upgraded")
    monkeypatch.setattr(formats, "CURRENT", NEXT)
    database = RunDatabase(db)
    whole = database.read_runs("v1-grid")
    cut = float(whole["inc_delay_margin_ft"].median())
    expr = f"inc_delay_margin_ft > {cut!r} and final_md_ft.isna()"
    got = database.read_runs("v1-grid", where=expr, sort="inc_delay_margin_ft:desc",
                             columns=["run_id", "inc_delay_margin_ft", "rop_ft_per_hr"])
    want = whole.query(expr).sort_values("inc_delay_margin_ft", ascending=False,
                                         kind="stable")
    want = want[["run_id", "inc_delay_margin_ft", "rop_ft_per_hr"]].reset_index(drop=True)
    assert 0 < len(got) < len(whole)
    pd.testing.assert_frame_equal(got, want, check_exact=True)
