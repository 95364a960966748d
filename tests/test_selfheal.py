"""A damaged run database heals itself: unreadable parts go to quarantine with a warning,
the other studies read on, the next sweep recomputes what was lost; ``drillctl db check``
finds and repairs what needs no simulation; a changed spec is refused in an existing study;
Ctrl-C and a full disk end with a message and a study that resumes to completion.

Every fault case counts the runs lost and duplicated at the end: both must be 0 (every
planned run stored exactly once, every part readable).
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

# the runner tests' design: 3 ROPs x 2 controllers x 2 samples = 12 runs (here in batches
# of 2: 6 parts)
from test_runner import DESIGN, N_RUNS  # noqa: E402
from tiny import tiny_scenario
from typer.testing import CliRunner

import drillctl.store.parquet as parquet_mod
from drillctl.cli import app
from drillctl.store.check import check_database
from drillctl.store.db import RunDatabase
from drillctl.store.quarantine import QuarantineWarning, quarantined_files
from drillctl.store.status import completeness
from drillctl.study.plan import load_study, make_plan


def cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def make_study(tmp_path: Path, name: str = "heal", design: str = DESIGN) -> Path:
    f = tmp_path / f"{name}.toml"
    f.write_text(tiny_scenario(name, 5) + design)
    return f


def sweep(path: Path, db: Path, *extra):
    return cli("sweep", path, "--db", db, "--jobs", "1", "--batch-size", "2", *extra)


def parts(db: Path, sid: str, dataset: str = "runs") -> list[Path]:
    return sorted((db / dataset / f"study_id={sid}").glob("part-*.parquet"))


def lost_and_duplicated(db: Path, path: Path) -> tuple[int, int]:
    """Planned runs not stored, and run ids stored more than once (every part read raw)."""
    sid = load_study(path).study_id
    ids = [r for p in parts(db, sid) for r in pq.read_table(p).column("run_id").to_pylist()]
    planned = set(make_plan(load_study(path)).run_ids_all())
    return len(planned - set(ids)), len(ids) - len(set(ids))


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A database of two complete studies, swept once for the module."""
    root = tmp_path_factory.mktemp("pristine")
    db = root / "db"
    for f in (make_study(root), make_study(root, "other")):
        assert sweep(f, db).exit_code == 0
    return db


@pytest.fixture
def two_studies(tmp_path, pristine):
    """A copy of the pristine database to damage, and its two study files."""
    db = tmp_path / "db"
    shutil.copytree(pristine, db)
    return db, make_study(tmp_path), make_study(tmp_path, "other")


# ----------------------------------------------------------------------------- damage


def _truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _bad_footer(p: Path) -> None:
    b = bytearray(p.read_bytes())
    b[-4:] = b"XXXX"
    p.write_bytes(bytes(b))


def _wrong_schema(p: Path) -> None:
    pq.write_table(pa.table({"run_id": [1, 2], "status": ["ok", "ok"]}), p)


def _flipped_page_byte(p: Path) -> None:
    """One byte flipped inside a data page (the end of the compressed data of the column
    every reader reads: run_id): the page checksum names it."""
    rg = pq.ParquetFile(p).metadata.row_group(0)
    col = next(rg.column(i) for i in range(rg.num_columns)
               if rg.column(i).path_in_schema == "run_id")
    start = col.dictionary_page_offset if col.has_dictionary_page else col.data_page_offset
    off = start + col.total_compressed_size - 2
    b = bytearray(p.read_bytes())
    b[off] ^= 0xFF
    p.write_bytes(bytes(b))


DAMAGE = {"truncated": (_truncate, ""), "bad-footer": (_bad_footer, "magic"),
          "wrong-schema": (_wrong_schema, "wrong schema"),
          "page-checksum": (_flipped_page_byte, "CRC checksum")}


@pytest.mark.parametrize("dataset", ["runs", "timeseries"])
@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_part_is_quarantined_and_recomputed(two_studies, damage, dataset):
    db, heal, other = two_studies
    victim = parts(db, "heal", dataset)[2]
    spoil, reason = DAMAGE[damage]
    spoil(victim)

    listing = cli("runs", "list", "--db", db, "--format", "csv")
    assert listing.exit_code == 0, listing.output
    if dataset == "timeseries":  # only reading the time series finds it
        assert "warning" not in listing.stderr
        with pytest.warns(QuarantineWarning) as caught:
            RunDatabase(db).read_timeseries("heal")
        assert any(f"moved unreadable {victim}" in str(w.message) for w in caught)
        assert any(reason in str(w.message) for w in caught)
        listing = cli("runs", "list", "--db", db, "--format", "csv")
    elif damage == "page-checksum":  # the listing reads footers only: reading rows finds it
        assert "warning" not in listing.stderr
        shown = cli("runs", "show", "heal", "--db", db, "--format", "csv")
        assert shown.exit_code == 0, shown.output
        assert f"moved unreadable {victim}" in shown.stderr and reason in shown.stderr
        assert len(shown.stdout.splitlines()) == 1 + 10
        listing = cli("runs", "list", "--db", db, "--format", "csv")
    else:
        assert f"moved unreadable {victim}" in listing.stderr
        assert reason in listing.stderr
    lines = {row.split(",")[0]: row.split(",") for row in listing.stdout.splitlines()[1:]}
    assert lines["other"][2:4] == ["12", "12"]  # planned, stored: the other study untouched
    assert lines["heal"][2:4] == ["12", "10"] and lines["heal"][7] == "False"
    assert len(quarantined_files(db)) == 2  # the batch: runs and timeseries part
    assert lost_and_duplicated(db, heal) == (2, 0)

    again = sweep(heal, db)
    assert again.exit_code == 0, again.output
    assert "10 already stored, 2 run" in again.stderr
    assert lost_and_duplicated(db, heal) == (0, 0)
    assert lost_and_duplicated(db, other) == (0, 0)
    assert check_database(RunDatabase(db)).ok


def test_readers_warn_with_the_warning_category(two_studies):
    db, _, _ = two_studies
    _truncate(parts(db, "heal")[0])
    with pytest.warns(QuarantineWarning, match="moved unreadable"):
        runs = RunDatabase(db).read_runs("heal")
    assert len(runs) == N_RUNS - 2


def test_a_damaged_study_record_is_rewritten(two_studies):
    db, heal, _ = two_studies
    _truncate(db / "studies" / "study_id=heal" / "study.parquet")
    listing = cli("runs", "list", "--db", db, "--format", "csv")
    assert listing.exit_code == 0 and "study.parquet" in listing.stderr
    assert sweep(heal, db).exit_code == 0
    assert RunDatabase(db).read_study("heal")["planned_runs"] == N_RUNS


# ----------------------------------------------------------------------------- db check


def test_db_check_finds_and_repairs(two_studies):
    db, heal, other = two_studies
    assert cli("db", "check", "--db", db).exit_code == 0
    sdir = db / "runs" / "study_id=heal"
    (sdir / ".part-x.parquet.abcd.tmp").write_bytes(b"half")  # an interrupted write
    orphan = db / "timeseries" / "study_id=heal" / "part-99999999999999999999-1-x.parquet"
    shutil.copy(parts(db, "heal", "timeseries")[0], orphan)  # a batch without commit record
    shutil.copy(parts(db, "other")[0], db / "runs" / "study_id=other" /
                "part-99999999999999999999-1-dup.parquet")  # a duplicated part
    _truncate(parts(db, "heal")[1])

    found = cli("db", "check", "--db", db)
    assert found.exit_code == 1
    for kind in ("temp-file:", "orphan:", "duplicate:", "unreadable:"):
        assert kind in found.stdout, found.stdout
    assert not quarantined_files(db)  # checking alone moves nothing

    fixed = cli("db", "check", "--db", db, "--repair")
    assert fixed.exit_code == 1  # the quarantined batch's runs are missing now
    assert "missing: heal: 2 of 12 planned run(s) not stored" in fixed.stdout
    assert sweep(heal, db).exit_code == 0
    final = cli("db", "check", "--db", db)
    assert final.exit_code == 0, final.stdout
    assert "no problems" in final.stdout
    assert lost_and_duplicated(db, heal) == (0, 0)
    assert lost_and_duplicated(db, other) == (0, 0)


def test_db_check_skips_a_study_being_written(two_studies):
    db, _, _ = two_studies
    database = RunDatabase(db)
    with database.lock("heal"):
        report = check_database(RunDatabase(db))
    assert report.skipped == ("heal",) and report.ok


# ----------------------------------------------------------------------------- one spec


def test_a_changed_spec_is_refused_naming_what_changed(tmp_path):
    db = tmp_path / "db"
    f = make_study(tmp_path)
    assert sweep(f, db).exit_code == 0
    f.write_text(f.read_text().replace('duration = "50 min"', 'duration = "60 min"'))
    refused = sweep(f, db)
    assert refused.exit_code == 2
    msg = refused.stderr
    assert 'solver.duration: "50 min" -> "60 min"' in msg
    assert "--fresh" in msg and "study.name" in msg
    assert len(RunDatabase(db).read_runs("heal")) == N_RUNS  # nothing written
    assert sweep(f, db, "--fresh").exit_code == 0  # the way out
    assert lost_and_duplicated(db, f) == (0, 0)


@pytest.mark.parametrize(("old", "new", "ok"), [
    ('"300 ft/hr"]', '"300 ft/hr", "400 ft/hr"]', True),      # a grid value added
    ("samples = 2", "samples = 3", True),                      # random samples added
    ('"300 ft/hr"]', '"250 ft/hr"]', False),                    # a grid value replaced
    ("samples = 2", "samples = 1", False),                     # samples removed
    ('method = "random"', 'method = "lhs"', False),            # another sampler
], ids=["grid-added", "samples-added", "grid-replaced", "samples-fewer", "method"])
def test_extending_a_design_is_allowed_other_changes_are_not(tmp_path, old, new, ok):
    db = tmp_path / "db"
    f = make_study(tmp_path)
    assert sweep(f, db).exit_code == 0
    f.write_text(f.read_text().replace(old, new))
    result = sweep(f, db)
    assert result.exit_code == (0 if ok else 2), result.output
    if ok:
        assert f"{N_RUNS} already stored" in result.stderr
        assert lost_and_duplicated(db, f) == (0, 0)
        assert completeness(RunDatabase(db), "heal").complete


def test_set_on_a_swept_key_is_an_error(tmp_path):
    f = make_study(tmp_path)
    for cmd in ("sweep", "validate"):
        args = [cmd, f, "--set", "controller.kind=pi"] + (
            ["--db", tmp_path / "db"] if cmd == "sweep" else [])
        result = cli(*args)
        assert result.exit_code == 2
        assert "controller.kind is varied by the study's [sweep]" in result.stderr
    assert not (tmp_path / "db").exists()


# ----------------------------------------------------------------------------- disk full


def test_disk_full_ends_with_a_message_and_resumes(tmp_path, monkeypatch):
    db = tmp_path / "db"
    f = make_study(tmp_path)
    real = parquet_mod.atomic_write
    calls = {"n": 0}

    def full_after_three_batches(path, write):
        if path.parent.parent.name == "runs":
            calls["n"] += 1
            if calls["n"] > 3:  # the 4th runs part: the disk is full
                def failing(fh):
                    fh.write(b"PAR1 partial")
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                return real(path, failing)
        return real(path, write)

    monkeypatch.setattr(parquet_mod, "atomic_write", full_after_three_batches)
    result = sweep(f, db)
    assert result.exit_code == 1
    assert "no space left on the device" in result.stderr
    assert "6 of 12 runs of study 'heal' are stored" in result.stderr
    assert "Traceback" not in result.output
    # nothing partial visible: no temporary file, no timeseries part without its runs part
    assert not list(db.rglob("*.tmp"))
    assert {p.name for p in parts(db, "heal", "timeseries")} == {p.name for p in parts(db, "heal")}
    assert len(parts(db, "heal")) == 3
    assert not completeness(RunDatabase(db), "heal").complete

    monkeypatch.setattr(parquet_mod, "atomic_write", real)  # space freed
    resumed = sweep(f, db)
    assert resumed.exit_code == 0
    assert "6 already stored, 6 run" in resumed.stderr
    assert lost_and_duplicated(db, f) == (0, 0)
    assert completeness(RunDatabase(db), "heal").complete


# ----------------------------------------------------------------------------- Ctrl-C


#: The sweep as a subprocess, SIGINT handled as in a terminal even when the test runner
#: itself was started with SIGINT ignored (a background job inherits SIG_IGN).
SWEEP = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
         "from drillctl.cli import app; app()")
#: SIGINT moments tried by test_ctrl_c_at_random_moments (more by hand:
#: DRILLCTL_SIGINT_TRIES=300).
SIGINT_TRIES = int(os.environ.get("DRILLCTL_SIGINT_TRIES", "15"))
INTERRUPTED = " of 120 runs stored; run the same command to resume"


def _sweep_process(f: Path, db: Path, jobs: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", SWEEP, "sweep", str(f), "--db", str(db),
                             "--jobs", jobs, "--batch-size", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _interrupted(proc: subprocess.Popen) -> str:
    """The stderr of a sweep sent SIGINT (60 s at most to stop)."""
    proc.send_signal(signal.SIGINT)
    try:
        _, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the sweep did not stop within 60 s of a SIGINT")
    return stderr


def _stored_by_message(stderr: str) -> int:
    last = stderr.strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and last.endswith(INTERRUPTED), stderr
    assert "Traceback" not in stderr and "Warning" not in stderr, stderr
    assert "Exception ignored" not in stderr, stderr
    return int(last.split()[1])


@pytest.mark.parametrize("jobs", ["1", "2"], ids=["in-process", "two-threads"])
def test_ctrl_c_says_what_is_stored_and_the_study_resumes(tmp_path, jobs):
    design = DESIGN.replace("samples = 2", "samples = 20")  # 120 runs
    f = make_study(tmp_path, design=design)
    db = tmp_path / "db"
    proc = _sweep_process(f, db, jobs)
    deadline = time.monotonic() + 60
    while len(parts(db, "heal")) < 5 and time.monotonic() < deadline:
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        time.sleep(0.005)
    stderr = _interrupted(proc)
    assert proc.returncode == 130, stderr
    n_stored = _stored_by_message(stderr)
    n_parts = len(parts(db, "heal"))
    assert n_stored == 2 * n_parts and 0 < n_stored < 120

    listing = cli("runs", "list", "--db", db, "--format", "csv")
    row = listing.stdout.splitlines()[1].split(",")
    assert row[2:4] == ["120", str(n_stored)] and row[7] == "False"
    if jobs == "1":  # the report of the partial study says so on top (once is enough)
        report = cli("report", "heal", "--db", db, "--out", tmp_path / "rep")
        assert report.exit_code == 0
        md = (tmp_path / "rep" / "summary.md").read_text()
        assert f"incomplete study: {n_stored} of 120 runs stored" in md
        assert md.index("Incomplete study") < md.index("Provenance")

    resumed = cli("sweep", f, "--db", db, "--jobs", jobs)
    assert resumed.exit_code == 0
    assert f"{n_stored} already stored, {120 - n_stored} run: {120 - n_stored} ok" in (
        resumed.stderr), resumed.stderr
    # the progress counts what was stored before
    assert f"{n_stored}/120 runs stored ({n_stored} before this run)" in resumed.stderr
    assert lost_and_duplicated(db, f) == (0, 0)


@pytest.mark.slow
def test_ctrl_c_at_random_moments(tmp_path):
    """SIGINT at SIGINT_TRIES random moments of real two-thread sweeps: every one stops the
    sweep with exit 130 and the message counting what is stored; the next sweep resumes
    (and is itself interrupted), and once a study is complete every planned run is stored
    exactly once.

    A KeyboardInterrupt used to be lost in finalizers (the sweep ran on to exit 0) or
    turned into another exception inside compiled code (exit 1 and a traceback):
    :mod:`drillctl.interrupt`.  A signal that arrives after the sweep printed its summary
    is not a trial (the command was over); those are counted and must stay a minority.
    """
    import random

    f = make_study(tmp_path, design=DESIGN.replace("samples = 2", "samples = 20"))
    rng = random.Random(20261215)

    def started(db: Path) -> tuple[subprocess.Popen, list[str], threading.Thread]:
        """A sweep that has printed its first progress line (its lines as they come)."""
        proc = _sweep_process(f, db, "2")
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
        reader.start()
        while not any("runs stored (" in x for x in lines) and proc.poll() is None:
            time.sleep(0.002)
        return proc, lines, reader

    def stopped(proc, lines, reader, interrupt: bool = True) -> str:
        if interrupt:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            pytest.fail("the sweep did not stop within 60 s of a SIGINT")
        reader.join(10)
        proc.stderr.close()
        proc.stdout.close()
        return "".join(lines)

    proc, lines, reader = started(tmp_path / "calibrate")
    t0 = time.monotonic()
    while not any(" runs planned, " in x for x in lines) and proc.poll() is None:
        time.sleep(0.002)
    span_s = time.monotonic() - t0  # from the first progress line to the summary
    assert stopped(proc, lines, reader, interrupt=False) and proc.returncode == 0

    late, trials, studies, stored = 0, [], 0, 0
    db = tmp_path / "db0"
    for _ in range(SIGINT_TRIES):
        proc, lines, reader = started(db)
        time.sleep(rng.uniform(0.0, span_s * (120 - stored) / 120))
        stderr = stopped(proc, lines, reader)
        over = " runs planned, " in stderr  # the summary: the sweep was over
        if over:
            late += 1
        else:
            assert proc.returncode == 130, stderr
            stored = _stored_by_message(stderr)
            assert stored == len(RunDatabase(db).done_run_ids("heal"))
            trials.append(stored)
        if over or stored >= 100:  # finish this study and check it; then a new one
            assert cli("sweep", f, "--db", db, "--jobs", "2").exit_code == 0
            assert lost_and_duplicated(db, f) == (0, 0)
            studies += 1
            stored, db = 0, tmp_path / f"db{studies}"
    if stored:
        assert cli("sweep", f, "--db", db, "--jobs", "2").exit_code == 0
        assert lost_and_duplicated(db, f) == (0, 0)
    assert late <= SIGINT_TRIES // 3, f"{late} of {SIGINT_TRIES} signals came after the end"
    assert len(set(trials)) > 1, trials  # the moments fall at different places


def test_db_check_quarantines_files_of_an_older_drillctl(two_studies):
    """Databases before the one runs schema (format version 0, no format_version key)
    stored study_id inside every file (dictionary-encoded), which pyarrow.dataset cannot
    merge with the Hive key, and each study's design parameters again under their dotted
    keys (tool.rop); --repair moves those parts to quarantine (nothing is deleted) and the
    next sweep recomputes their runs under the one runs schema."""
    import pyarrow.dataset as ds

    db, heal, _ = two_studies
    for p in parts(db, "heal") + parts(db, "heal", "timeseries"):
        table = pq.read_table(p).replace_schema_metadata(None)  # no format_version key
        sid = pa.array(["heal"] * table.num_rows).dictionary_encode()
        table = table.add_column(0, "study_id", sid)
        if p.parent.parent.name == "runs":  # the ROP in ft/hr as the study file gives it
            table = table.add_column(4, "tool.rop", table.column("rop_ft_per_hr"))
        pq.write_table(table, p)
    with pytest.raises(pa.ArrowTypeError, match="study_id"):
        ds.dataset(db / "runs", partitioning="hive")
    assert len(RunDatabase(db).read_runs("heal")) == N_RUNS  # drillctl reads them still
    found = cli("db", "check", "--db", db)
    # one finding per runs part (its batch's timeseries part goes with it)
    assert found.exit_code == 1 and found.stdout.count("old-layout:") == 6
    repaired = cli("db", "check", "--db", db, "--repair")
    assert repaired.exit_code == 1 and f"{N_RUNS} of {N_RUNS} planned" in repaired.stdout
    assert len(quarantined_files(db)) == 12
    assert sweep(heal, db).exit_code == 0
    assert cli("db", "check", "--db", db).exit_code == 0
    assert ds.dataset(db / "runs", partitioning="hive").to_table().num_rows == 2 * N_RUNS
    assert not [n for p in parts(db, "heal") for n in pq.read_schema(p).names if "." in n]
    assert lost_and_duplicated(db, heal) == (0, 0)
