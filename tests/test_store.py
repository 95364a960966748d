"""Tests of drillctl.store: run ids, the Parquet run database, crash safety and locking.

References are independent of the code under test: hashes recomputed with hashlib from
hand-written canonical text, files inspected with pyarrow.parquet and DuckDB directly,
``git rev-parse`` run here, and crash/lock behaviour observed from real child processes.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from drillctl.errors import LockedError, SpecError, StoreError
from drillctl.schema import FORMAT_VERSION
from drillctl.store import db as dbmod
from drillctl.store import ids, provenance
from drillctl.store.db import RunDatabase, resolve_db_root
from drillctl.store.status import completeness

REPO = Path(__file__).resolve().parents[1]
SID = "delay-sweep"
UNITS = {"delay_min": "min", "kdls_rad_per_ft": "rad/ft", "t_min": "min", "inc_rad": "rad"}


def make_batch(ids_: list[str], n_t: int = 4, seed: int = 0, extra: dict | None = None):
    """A batch of runs and their long-format time series (values from a seeded RNG)."""
    rng = np.random.default_rng(seed)
    runs = pd.DataFrame(
        {
            "run_id": ids_,
            "delay_min": rng.uniform(0.0, 5.0, len(ids_)),
            "kdls_rad_per_ft": rng.uniform(1e-4, 1e-3, len(ids_)),
            "model": "lfm",
            "controller": "qbpi",
            "seed": np.arange(len(ids_), dtype=np.int64),
            "status": "ok",
            "message": "",
            "wall_time_s": rng.uniform(0.0, 1.0, len(ids_)),
            **(extra or {}),
        }
    )
    ts = pd.DataFrame(
        {
            "run_id": np.repeat(ids_, n_t),
            "t_min": np.tile(np.arange(n_t, dtype=float), len(ids_)),
            "inc_rad": rng.normal(size=n_t * len(ids_)),
        }
    )
    return runs, ts


def child(code: str, *args: str, **popen) -> subprocess.Popen:
    """A Python child process running ``code`` (argv[1:] = args)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code), *args], env=env, text=True, **popen
    )


def all_files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file())


# --------------------------------------------------------------------------- ids


def test_run_id_matches_hand_written_canonical_json():
    payload = {"b": (1, 2.5), "a": 0.1, "c": {"z": None, "y": True}, "d": "QBPI"}
    # sorted keys, tuple as list, floats by repr, no whitespace, written out by hand:
    canonical = '{"a":0.1,"b":[1,2.5],"c":{"y":true,"z":null},"d":"QBPI"}'
    assert ids.canonical_json(payload) == canonical
    expected = hashlib.sha256(canonical.encode()).hexdigest()[:16]
    assert ids.run_id(payload) == expected
    assert len(expected) == 16


@pytest.mark.parametrize(
    ("a", "b", "same"),
    [
        ({"x": 1.0, "y": 2.0}, {"y": 2.0, "x": 1.0}, True),
        ({"x": (1.0, 2.0)}, {"x": [1.0, 2.0]}, True),
        ({"x": np.float64(0.1)}, {"x": 0.1}, True),
        ({"x": np.array([1.0, 2.0])}, {"x": [1.0, 2.0]}, True),
        ({"x": 0.1}, {"x": 0.1 + 2**-55}, False),  # one ulp apart: repr keeps them apart
        ({"x": 1}, {"x": 1.0}, False),
        ({"seed": 0}, {"seed": None}, False),  # seed 0 is a seed, not "none"
    ],
    ids=["key-order", "tuple-list", "np-scalar", "np-array", "ulp", "int-float", "seed0"],
)
def test_run_id_equality(a, b, same):
    assert (ids.run_id(a) == ids.run_id(b)) is same


@pytest.mark.parametrize(
    "payload", [{1: 2.0}, {"x": object()}], ids=["non-str-key", "unknown-type"]
)
def test_run_id_rejects_unhashable_payloads(payload):
    with pytest.raises(TypeError):
        ids.run_id(payload)


def test_spec_hash_ignores_line_endings():
    text = 'name = "a"\n[tool]\nrop = "60 ft/hr"\n'
    assert ids.spec_hash(text) == hashlib.sha256(text.encode()).hexdigest()
    assert ids.spec_hash(text.replace("\n", "\r\n")) == ids.spec_hash(text)


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("QBPI delay sweep (Fig. 12)", "qbpi-delay-sweep-fig-12"),
        ("paper_table3_lfm", "paper_table3_lfm"),
        ("  Étude Ω  ", "etude"),
        ("2024 baseline", "s-2024-baseline"),
        ("../../etc/passwd", "etc-passwd"),
    ],
    ids=["spaces-punct", "underscore", "accents", "leading-digit", "path-traversal"],
)
def test_study_id_for(name, expected):
    assert ids.study_id_for(name) == expected
    assert ids.is_valid_study_id(expected)


def test_study_id_for_long_names_stay_distinct():
    a, b = "x" * 100 + " one", "x" * 100 + " two"
    sa, sb = ids.study_id_for(a), ids.study_id_for(b)
    assert len(sa) <= ids.STUDY_ID_MAX_LEN and len(sb) <= ids.STUDY_ID_MAX_LEN
    assert sa != sb


@pytest.mark.parametrize("name", ["", "  ", "???"], ids=["empty", "blank", "punct"])
def test_study_id_for_rejects_names_without_letters(name):
    with pytest.raises(SpecError, match="study id"):
        ids.study_id_for(name)


def test_provenance():
    prov = provenance.provenance()
    import drillctl

    assert prov["drillctl_version"] == drillctl.__version__
    assert prov["host"] == socket.gethostname()
    assert prov["packages"]["pandas"] == pd.__version__
    assert set(prov["packages"]) == set(provenance.PROVENANCE_PACKAGES)
    git = shutil.which("git")
    head = (
        subprocess.run([git, "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True)
        if git
        else None
    )
    if head is not None and head.returncode == 0:
        assert prov["git_commit"] == head.stdout.strip()
    else:
        assert prov["git_commit"] is None


@pytest.mark.parametrize(
    ("cli", "env", "expected"),
    [
        ("cli/db", "env/db", "cli/db"),
        (None, "env/db", "env/db"),
        ("", "env/db", "env/db"),
        (None, None, "data/db"),
    ],
    ids=["cli-wins", "env", "empty-cli", "default"],
)
def test_resolve_db_root(monkeypatch, cli, env, expected):
    if env is None:
        monkeypatch.delenv(dbmod.ENV_VAR, raising=False)
    else:
        monkeypatch.setenv(dbmod.ENV_VAR, env)
    assert resolve_db_root(cli) == Path(expected)


# --------------------------------------------------------------------------- round trip


@pytest.fixture
def db(tmp_path) -> RunDatabase:
    return RunDatabase(tmp_path / "db")


def write(db: RunDatabase, sid: str, runs, ts, units=UNITS) -> str:
    with db.lock(sid):
        db.open_for_writing(sid)
        return db.write_batch(sid, runs, ts, units)


def test_roundtrip_with_units(db):
    runs, ts = make_batch(["r1", "r2", "r3"])
    part = write(db, SID, runs, ts)

    got = db.read_runs(SID)
    pd.testing.assert_frame_equal(
        got.drop(columns="study_id"), runs, check_dtype=False, check_exact=True
    )
    assert (got["study_id"] == SID).all()
    assert got.attrs["units"] == {"delay_min": "min", "kdls_rad_per_ft": "rad/ft"}
    assert db.column_units(SID) == {"delay_min": "min", "kdls_rad_per_ft": "rad/ft"}
    assert db.column_units(SID, "timeseries") == {"t_min": "min", "inc_rad": "rad"}

    got_ts = db.read_timeseries(SID)
    pd.testing.assert_frame_equal(got_ts.drop(columns="study_id"), ts, check_dtype=False)
    pd.testing.assert_frame_equal(
        db.read_timeseries(SID, ["r2"]).drop(columns="study_id").reset_index(drop=True),
        ts[ts.run_id == "r2"].reset_index(drop=True),
        check_dtype=False,
    )

    # The file itself, read with plain pyarrow: unit metadata, zstd, the Hive layout.
    path = db.root / "runs" / f"study_id={SID}" / f"part-{part}.parquet"
    schema = pq.read_schema(path)
    assert schema.field("delay_min").metadata == {b"unit": b"min"}
    assert schema.field("run_id").metadata is None
    meta = pq.ParquetFile(path).metadata
    assert {meta.row_group(0).column(i).compression for i in range(meta.num_columns)} == {"ZSTD"}
    assert (db.root / "timeseries" / f"study_id={SID}" / f"part-{part}.parquet").is_file()

    # pandas straight on the dataset directory (the README's recipe).
    direct = pd.read_parquet(db.root / "runs")
    assert sorted(direct["run_id"]) == ["r1", "r2", "r3"]
    assert set(direct["study_id"].astype(str)) == {SID}


def test_study_record_and_list_studies(db):
    prov = provenance.provenance()
    record = {
        "name": "Delay sweep",
        "spec_text": "a = 1\n",
        "spec_hash": ids.spec_hash("a = 1\n"),
        "seed": 0,
        "started": "2024-05-01T10:00:00+00:00",
        "finished": None,
        **prov,
    }
    runs, ts = make_batch([f"r{i}" for i in range(6)])
    runs["status"] = ["ok", "ok", "diverged", "failed", "failed", "failed"]
    with db.lock(SID):
        db.open_for_writing(SID)
        db.write_study(SID, record)
        db.write_batch(SID, runs, ts, UNITS)
        db.write_study(SID, {**record, "finished": "2024-05-01T10:05:00+00:00"})
    got = db.read_study(SID)
    assert got == {"study_id": SID, **record, "finished": "2024-05-01T10:05:00+00:00",
                   "format_version": FORMAT_VERSION}  # the layout its files are in
    assert got["packages"] == prov["packages"]  # nested dict back from JSON
    assert len(list((db.root / "studies" / f"study_id={SID}").iterdir())) == 1

    write(db, "other", *make_batch(["q1"]))
    listing = db.list_studies()
    assert list(listing.columns) == [
        "study_id",
        "name",
        "planned",
        "n_runs",
        "n_ok",
        "n_diverged",
        "n_failed",
        "complete",
        "started",
        "finished",
    ]
    row = listing.set_index("study_id").loc[SID]
    assert (row.n_runs, row.n_ok, row.n_diverged, row.n_failed) == (6, 2, 1, 3)
    assert row["name"] == "Delay sweep" and row.finished == "2024-05-01T10:05:00+00:00"
    other = listing.set_index("study_id").loc["other"]
    assert other.n_runs == 1 and pd.isna(other["name"])


def test_stability_roundtrip_replaces(db):
    write(db, SID, *make_batch(["r1"]))
    assert db.read_stability(SID).empty
    table = pd.DataFrame(
        {"kp": [0.1, 0.2], "delay_margin_min": [3.2, 1.1], "stable": [True, False]}
    )
    db.write_stability(SID, table.iloc[:1], {"delay_margin_min": "min"})
    db.write_stability(SID, table, {"delay_margin_min": "min"})
    got = db.read_stability(SID)
    pd.testing.assert_frame_equal(got.drop(columns="study_id"), table)
    assert got.attrs["units"] == {"delay_margin_min": "min"}
    assert db.column_units(SID, "stability") == {"delay_margin_min": "min"}


# --------------------------------------------------------------------------- atomicity


def test_no_temp_files_left_and_readers_skip_them(db):
    runs, ts = make_batch(["r1", "r2"])
    write(db, SID, runs, ts)
    assert not [p for p in all_files(db.root) if p.name.endswith(".tmp")]

    # A half-written file of a killed writer: garbage under the temp naming scheme.
    runs_dir = db.root / "runs" / f"study_id={SID}"
    junk = runs_dir / ".part-99999999999999999999-1-deadbeef.parquet.0badc0de.tmp"
    junk.write_bytes(b"PAR1 half a file")
    assert sorted(db.read_runs(SID)["run_id"]) == ["r1", "r2"]
    assert db.done_run_ids(SID) == {"r1", "r2"}
    assert sorted(pd.read_parquet(db.root / "runs")["run_id"]) == ["r1", "r2"]
    with db.lock(SID):
        cleanup = db.open_for_writing(SID)
    assert cleanup.temp_files == (junk,) and not junk.exists()


def test_failed_write_leaves_nothing(db, monkeypatch):
    runs, ts = make_batch(["r1"])
    real = pq.write_table

    def half_then_fail(table, where, **kw):
        real(table.slice(0, 1), where, **kw)
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        write(db, SID, runs, ts)
    assert [p.name for p in all_files(db.root) if "study_id=" in str(p)] == []


def test_interrupted_batch_is_ignored_then_cleaned(db, monkeypatch):
    write(db, SID, *make_batch(["r1"]))
    real = dbmod.atomic_write_bytes

    def crash_on_runs(data, path):
        if path.parent.parent.name == "runs":
            raise KeyboardInterrupt  # the process dies between the two writes
        real(data, path)

    monkeypatch.setattr(dbmod, "atomic_write_bytes", crash_on_runs)
    with pytest.raises(KeyboardInterrupt):
        write(db, SID, *make_batch(["r2"]))
    monkeypatch.setattr(dbmod, "atomic_write_bytes", real)

    ts_dir = db.root / "timeseries" / f"study_id={SID}"
    assert len(list(ts_dir.glob("part-*.parquet"))) == 2  # the orphan is on disk
    assert db.done_run_ids(SID) == {"r1"}
    assert set(db.read_timeseries(SID)["run_id"]) == {"r1"}
    with db.lock(SID):
        cleanup = db.open_for_writing(SID)
    assert len(cleanup.orphan_parts) == 1 and not cleanup.orphan_parts[0].exists()
    assert len(list(ts_dir.glob("part-*.parquet"))) == 1


def test_open_for_writing_requires_the_lock(db):
    with pytest.raises(StoreError, match="under RunDatabase.lock"):
        db.open_for_writing(SID)


KILL_WRITER = """
    import sys
    import numpy as np, pandas as pd
    from drillctl.store.db import RunDatabase
    db = RunDatabase(sys.argv[1])
    n_runs, n_t = 20, 2000
    with db.lock("crash"):
        db.open_for_writing("crash")
        print("ready", flush=True)
        for k in range(100000):
            ids = [f"b{k:05d}-{i:02d}" for i in range(n_runs)]
            runs = pd.DataFrame({"run_id": ids, "batch": k, "x": np.arange(n_runs, dtype=float)})
            ts = pd.DataFrame({"run_id": np.repeat(ids, n_t),
                               "t_min": np.tile(np.arange(n_t, dtype=float), n_runs),
                               "y": np.ones(n_runs * n_t)})
            db.write_batch("crash", runs, ts, {"x": "ft", "t_min": "min"})
"""


def _mid_file(runs: list[str], ts: list[str]) -> bool:
    return any(n.endswith(".tmp") for n in runs + ts)


def _between_parts(runs: list[str], ts: list[str]) -> bool:
    def parts(names):
        return sum(n.startswith("part-") for n in names)

    return parts(ts) > parts(runs)


@pytest.mark.parametrize(
    "kill_when", [_mid_file, _between_parts], ids=["mid-file", "between-parts"]
)
def test_kill_9_while_writing(tmp_path, kill_when):
    """SIGKILL a writer in the middle of a loop of batches, reopen, check exactly-once.

    The kill is aimed (by polling the directories) at a moment when a temp file is being
    written, or when a batch's timeseries part is committed but its runs part is not; in
    trials the cleanup then found a temp file 8/8 times, an orphan part 7/8 times.
    """
    root = tmp_path / "db"
    proc = child(KILL_WRITER, str(root), stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == "ready"
        runs_dir = root / "runs" / "study_id=crash"
        ts_dir = root / "timeseries" / "study_id=crash"
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # once a few parts are committed
            runs_names, ts_names = os.listdir(runs_dir), os.listdir(ts_dir)
            n_committed = sum(n.startswith("part-") for n in runs_names)
            if n_committed >= 3 and kill_when(runs_names, ts_names):
                break
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL

    db = RunDatabase(root)
    for path in all_files(root / "runs") + all_files(root / "timeseries"):
        if path.name.startswith("part-"):
            pq.read_table(path)  # every committed file is a whole Parquet file
    # Readers are consistent before any cleanup.
    runs = db.read_runs("crash")
    assert not runs["run_id"].duplicated().any()
    assert runs.groupby("batch").size().eq(20).all()  # a batch is committed whole or not at all
    ts = db.read_timeseries("crash")
    assert set(ts["run_id"]) == set(runs["run_id"])
    assert ts.groupby("run_id").size().eq(2000).all()

    with db.lock("crash", wait=0):  # the kernel released the dead writer's flock
        db.open_for_writing("crash")
    assert not [p for p in all_files(root) if p.name.endswith(".tmp")]
    ts_parts = {p.name for p in (root / "timeseries" / "study_id=crash").glob("part-*.parquet")}
    runs_parts = {p.name for p in (root / "runs" / "study_id=crash").glob("part-*.parquet")}
    assert ts_parts <= runs_parts
    assert db.done_run_ids("crash") == set(runs["run_id"])


# --------------------------------------------------------------------------- locking

LOCK_HOLDER = """
    import sys
    from drillctl.store.db import RunDatabase
    with RunDatabase(sys.argv[1]).lock(sys.argv[2]):
        print("locked", flush=True)
        sys.stdin.read()  # hold until the parent closes our stdin
"""


def test_lock_contention_with_second_process(db):
    proc = child(LOCK_HOLDER, str(db.root), SID, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(LockedError) as err, db.lock(SID, wait=0):
            pass
        msg = str(err.value)
        for part in (repr(SID), str(db.root), f"pid {proc.pid}", socket.gethostname()):
            assert part in msg

        t0 = time.monotonic()
        with pytest.raises(LockedError, match="after waiting 0.3 s"), db.lock(SID, wait=0.3):
            pass
        waited = time.monotonic() - t0
        assert 0.3 <= waited < 0.3 + 1.0  # polling step 0.05 s; 1 s of slack for a busy CI

        with db.lock("other-study", wait=0):  # locks are per study
            pass
        proc.stdin.close()
        with db.lock(SID, wait=10):  # released when the holder exits
            assert str(os.getpid()) in (db.root / "locks" / f"{SID}.lock").read_text()
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()


def test_lock_is_not_reentrant_and_conflicts_within_a_process(db):
    with db.lock(SID):
        with pytest.raises(LockedError, match="already locked by this process"), db.lock(SID):
            pass
        with pytest.raises(LockedError, match=f"pid {os.getpid()}"), RunDatabase(db.root).lock(SID):
            pass
    with db.lock(SID):  # released on exit
        pass


# --------------------------------------------------------------------------- evolution, dedupe


def test_schema_evolution_unifies_columns_and_units(db):
    runs1, ts1 = make_batch(["r1", "r2"])
    runs2, ts2 = make_batch(["r3"], extra={"kp_per_s": [0.5]})
    write(db, SID, runs1, ts1)
    write(db, SID, runs2, ts2, {**UNITS, "kp_per_s": "1/s"})

    got = db.read_runs(SID).set_index("run_id")
    assert got.loc["r3", "kp_per_s"] == 0.5
    assert got.loc[["r1", "r2"], "kp_per_s"].isna().all()
    assert got.attrs["units"]["kp_per_s"] == "1/s"
    assert got.attrs["units"]["delay_min"] == "min"
    assert db.read_runs(SID, where="kp_per_s > 0").run_id.tolist() == ["r3"]


def test_duplicated_part_is_read_once(db):
    runs, ts = make_batch(["r1", "r2"])
    part = write(db, SID, runs, ts)
    for dataset in ("runs", "timeseries"):  # someone copies a committed part
        d = db.root / dataset / f"study_id={SID}"
        shutil.copy(d / f"part-{part}.parquet", d / "part-99999999999999999999-1-copy.parquet")
    # And a run written again later with other values: the first write wins.
    again, ts_again = make_batch(["r2", "r3"], seed=1)
    write(db, SID, again, ts_again)

    got = db.read_runs(SID)
    assert got["run_id"].tolist() == ["r1", "r2", "r3"]
    assert got.set_index("run_id").loc["r2", "delay_min"] == runs.delay_min[1]
    got_ts = db.read_timeseries(SID)
    assert got_ts.groupby("run_id").size().to_dict() == {"r1": 4, "r2": 4, "r3": 4}
    np.testing.assert_array_equal(
        got_ts[got_ts.run_id == "r2"].inc_rad, ts[ts.run_id == "r2"].inc_rad
    )
    # The listing adds up the parts' footers (no rows read): it counts the copies; the
    # completeness of the study reads the run ids and counts each once.
    assert db.list_studies().n_runs.tolist() == [6]
    assert completeness(db, SID).stored == 3


def test_duckdb_reads_the_same_rows(db):
    duckdb = pytest.importorskip("duckdb")
    write(db, SID, *make_batch(["r1", "r2"]))
    write(db, SID, *make_batch(["r3"], extra={"kp_per_s": [0.5]}))
    write(db, "other", *make_batch(["q1"]))
    ours = db.read_runs().sort_values(["study_id", "run_id"]).reset_index(drop=True)
    glob = str(db.root / "runs" / "**" / "*.parquet")
    theirs = duckdb.sql(
        f"SELECT * FROM read_parquet('{glob}', hive_partitioning = true, union_by_name = true)"
        " ORDER BY study_id, run_id"
    ).df()
    assert set(theirs.columns) == set(ours.columns)
    pd.testing.assert_frame_equal(
        theirs[ours.columns], ours, check_dtype=False, check_like=False, check_exact=True
    )


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "where",
    ["no_such_column > 1", "delay_min >", "delay_min.bogus()"],
    ids=["unknown-column", "syntax", "bad-call"],
)
def test_bad_where_lists_columns(db, where):
    write(db, SID, *make_batch(["r1"]))
    with pytest.raises(StoreError, match="bad where expression") as err:
        db.read_runs(SID, where=where)
    assert "available columns: study_id, run_id, delay_min" in str(err.value)


def test_where_and_columns(db):
    runs, ts = make_batch(["r1", "r2", "r3"])
    runs["status"] = ["ok", "diverged", "ok"]
    write(db, SID, runs, ts)
    got = db.read_runs(SID, where="status == 'ok'", columns=["run_id", "delay_min"])
    assert list(got.columns) == ["run_id", "delay_min"]
    assert got.run_id.tolist() == ["r1", "r3"]
    assert got.attrs["units"] == {"delay_min": "min"}
    with pytest.raises(StoreError, match="unknown column.*'nope'.*available columns"):
        db.read_runs(SID, columns=["run_id", "nope"])


@pytest.mark.parametrize(
    "reader",
    [
        lambda db, s: db.read_runs(s),
        lambda db, s: db.read_timeseries(s),
        lambda db, s: db.read_stability(s),
        lambda db, s: db.read_study(s),
        lambda db, s: db.column_units(s),
    ],
    ids=["runs", "timeseries", "stability", "study", "units"],
)
def test_unknown_study_suggests_closest(db, reader):
    write(db, SID, *make_batch(["r1"]))
    write(db, "baseline", *make_batch(["r1"]))
    with pytest.raises(StoreError) as err:
        reader(db, "delay-swep")
    msg = str(err.value)
    assert "unknown study 'delay-swep'" in msg
    assert "Did you mean 'delay-sweep'?" in msg
    assert "Known studies: baseline, delay-sweep" in msg


def test_empty_database(db):
    assert db.list_studies().empty
    assert db.read_runs().empty
    assert db.done_run_ids(SID) == frozenset()
    with pytest.raises(StoreError, match=r"Known studies: \(none\)"):
        db.read_runs(SID)


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda r, t: (r.drop(columns="run_id"), t), "run_id column is required"),
        (lambda r, t: (pd.concat([r, r]), t), "unique within a batch"),
        (lambda r, t: (r.assign(study_id="elsewhere"), t), "study_id must be"),
        (lambda r, t: (r, t.drop(columns="t_min")), "t_min column is required"),
        (lambda r, t: (r.iloc[:1], t), "not in this batch's runs"),
    ],
    ids=["no-run-id", "dup-run-id", "wrong-study", "no-t-min", "ts-extra-run"],
)
def test_write_batch_validation(db, mutate, match):
    runs, ts = mutate(*make_batch(["r1", "r2"]))
    with pytest.raises(StoreError, match=match):
        write(db, SID, runs, ts)


def _arrow(df: pd.DataFrame) -> pa.Table:
    return pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(None)


def test_arrow_batches_store_what_frames_store(tmp_path):
    """Workers hand encode_batch Arrow tables (no pandas); the stored parts must read back
    exactly as those written from the same rows as DataFrames."""
    runs, ts = make_batch(["r1", "r2", "r3"], extra={"inc_settling_time_min": [1.5, np.nan, 2.0]})
    read = {}
    for kind in ("frame", "arrow"):
        db = RunDatabase(tmp_path / kind)
        if kind == "frame":
            write(db, SID, runs, ts)
        else:
            write(db, SID, _arrow(runs), _arrow(ts))
        read[kind] = (db.read_runs(SID), db.read_timeseries(SID))
    pd.testing.assert_frame_equal(read["frame"][0], read["arrow"][0])
    pd.testing.assert_frame_equal(read["frame"][1], read["arrow"][1])
    assert read["arrow"][0]["inc_settling_time_min"].isna().tolist() == [False, True, False]


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda r: r.drop_columns("run_id"), "run_id column is required"),
        (lambda r: pa.concat_tables([r, r]), "unique within a batch"),
        (lambda r: r.append_column("study_id", pa.array([SID] * r.num_rows)), "no study_id"),
        (lambda r: r.set_column(0, "run_id", pa.array(["r1", None])), "missing values"),
    ],
    ids=["no-run-id", "dup-run-id", "study-id-column", "null-run-id"],
)
def test_arrow_batch_validation(db, mutate, match):
    runs, ts = make_batch(["r1", "r2"])
    with pytest.raises(StoreError, match=match):
        write(db, SID, mutate(_arrow(runs)), None)


def test_write_batch_rejects_stray_units_and_bad_ids(db):
    runs, ts = make_batch(["r1"])
    with pytest.raises(StoreError, match="unknown column.*dealy_min"):
        write(db, SID, runs, ts, {"dealy_min": "min"})
    with pytest.raises(StoreError, match="not a valid study id"):
        db.write_batch("../evil", runs, ts, UNITS)
