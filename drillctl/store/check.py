"""``drillctl db check [--repair]``: verify every file of a run database against the plans.

For each study it reads every file whole (footer, every page and its checksum) and checks
the schema of its parts, then compares the stored runs with the study's plan: the run ids
that a ``planner`` given by the caller makes of the study record (the study layer plans
again from the spec text and ``--set`` overrides kept there:
:func:`drillctl.study.stored.stored_run_ids`; the store itself knows no study).  What it
finds:

``unreadable``      a file that cannot be read (bad footer, truncated, failing page checksum,
                    wrong schema); repaired by moving it (and its batch) to quarantine
``temp-file``       a temporary file of an interrupted write; repaired by deleting it
``orphan``          a timeseries part without its runs part (an interrupted batch); deleted
``replaced``        a runs part a compacted part replaces (:mod:`drillctl.store.compact`:
                    a compaction was interrupted after its commit); readers skip it;
                    repaired by deleting it (and its timeseries part)
``duplicate``       a run id stored in more than one part (readers return its first write);
                    a part holding only duplicates is moved to quarantine
``missing``         planned runs that are not stored; ``drillctl sweep`` of the study file
                    computes them (the check does not simulate; with a planner)
``unplanned``       a runs part holding runs that are not in the study's plan (superseded:
                    made by an older drillctl, whose run ids differ); repaired by moving it
                    (and its batch) to quarantine: ``drillctl sweep`` of the study file
                    recomputes the planned runs it held (:mod:`drillctl.store.heal`)
``no-record``       runs without a study record (so without a plan to check against), or a
                    record the planner cannot plan again
``old-layout``      a runs part in the layout before format version 1 (``study_id`` inside,
                    dotted design copies such as ``tool.rop``), which does not read as this
                    drillctl's columns; repaired like ``unplanned``
``older-format``    files of an older format version (:mod:`drillctl.schema`): they read
                    as they are, and ``drillctl db upgrade`` rewrites them without
                    simulating (:mod:`drillctl.store.upgrade`) so that readers of the whole
                    dataset meet one layout; not repaired by ``--repair``
``newer-format``    files of a newer drillctl: nothing of the study is checked further or
                    repaired (read it with that drillctl)

The report counts the files of each format version (:attr:`CheckReport.versions`).  A study
that a sweep is writing right now (its lock is held) is skipped and said so.  Files already
in quarantine are listed, not counted as problems.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drillctl.errors import DrillctlError, LockedError

from . import formats
from .db import DATASETS, RunDatabase
from .formats import FileFormat, NewerFormat, read_current
from .heal import stale_parts
from .parquet import (
    UnreadableFile,
    is_temp,
    open_parquet,
    part_id,
    read_file,
)
from .parts import read_parts
from .quarantine import batch_files, quarantined_files
from .reading import schema_problem
from .records import decode_record

__all__ = ["CheckReport", "Finding", "Planner", "check_database"]

#: ``planner(record) -> run ids`` of a study's plan (None: it cannot be planned again).
Planner = Callable[[Mapping[str, Any]], "frozenset[str] | None"]


@dataclass(frozen=True)
class Finding:
    """One problem: its kind (module docstring), study, file (if any), what and whether
    ``--repair`` fixed it."""

    kind: str
    study_id: str
    detail: str
    path: Path | None = None
    repaired: bool = False

    def __str__(self) -> str:
        where = f" {self.path}" if self.path is not None else ""
        fixed = " [repaired]" if self.repaired else ""
        return f"{self.kind}: {self.study_id}:{where} {self.detail}{fixed}"


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check_database` found."""

    root: Path
    studies: int = 0
    files: int = 0
    runs: int = 0
    findings: tuple[Finding, ...] = ()
    skipped: tuple[str, ...] = ()
    quarantined: tuple[Path, ...] = field(default_factory=tuple)
    #: Format version -> files of it (0: the layout before version 1).
    versions: Mapping[int, int] = field(default_factory=dict)

    @property
    def problems(self) -> list[Finding]:
        """Findings not repaired."""
        return [f for f in self.findings if not f.repaired]

    @property
    def ok(self) -> bool:
        return not self.problems

    def counts(self) -> dict[str, int]:
        return dict(Counter(f.kind for f in self.findings))

    def summary(self) -> str:
        """A one-line summary."""
        kinds = ", ".join(f"{n} {k}" for k, n in sorted(self.counts().items())) or "no problems"
        fixed = sum(f.repaired for f in self.findings)
        versions = ", ".join(f"{v} ({n} file{'s' if n != 1 else ''})"
                             for v, n in sorted(self.versions.items(), reverse=True))
        return (f"{self.root}: {self.studies} studies, {self.files} files, {self.runs} runs "
                f"checked: {kinds}" + (f" ({fixed} repaired)" if fixed else "")
                + (f"; format version {versions}; this drillctl writes "
                   f"{formats.CURRENT.version}"
                   if versions else "")
                + (f"; {len(self.skipped)} being written, not checked" if self.skipped else "")
                + (f"; {len(self.quarantined)} file(s) in quarantine" if self.quarantined
                   else ""))


def _read_whole(path: Path, dataset: str) -> tuple[str | None, FileFormat | None]:
    """Why ``path`` is unreadable (or None) and its format (reads every page: checksums
    verified; checks the schema of a part in this drillctl's layout).

    Raises
    ------
    NewerFormat
        A file of a newer drillctl.
    """
    try:
        open_parquet(path).read()
        table, fmt = read_current(path, dataset)
        if dataset in ("runs", "timeseries"):
            return schema_problem(table, dataset, whole=True), fmt
        return None, fmt
    except NewerFormat:
        raise
    except UnreadableFile as exc:
        return exc.reason, None
    except (OSError, ValueError) as exc:
        return str(exc), None
    except Exception as exc:  # noqa: BLE001 - pyarrow raises many kinds on damaged data
        return f"{type(exc).__name__}: {exc}", None


def _check_study(db: RunDatabase, sid: str, repair: bool, planner: Planner | None,
                 found: list[Finding], versions: Counter) -> tuple[int, int]:
    """Check one study (its lock held when repairing); returns (files, runs) checked."""
    n_files = 0

    def add(kind: str, detail: str, path: Path | None = None, fixed: bool = False) -> None:
        found.append(Finding(kind, sid, detail, path, fixed))

    seen_formats: list[tuple[Path, str, FileFormat]] = []
    newer: list[NewerFormat] = []
    for dataset in DATASETS:
        directory = db.partition(dataset, sid)
        if not directory.is_dir():
            continue
        for entry in sorted(directory.iterdir()):
            if is_temp(entry):
                if repair:
                    entry.unlink(missing_ok=True)
                add("temp-file", "left by an interrupted write", entry, repair)
                continue
            if not entry.is_file() or entry.suffix != ".parquet":
                continue
            n_files += 1
            try:
                reason, fmt = _read_whole(entry, dataset)
            except NewerFormat as exc:
                newer.append(exc)
                versions[exc.version] += 1
                continue
            if reason is not None:
                if repair and entry.exists():
                    db.quarantine(entry, reason)
                add("unreadable", reason, entry, repair)
            elif fmt is not None:
                versions[fmt.version] += 1
                seen_formats.append((entry, dataset, fmt))
    if newer:
        add("newer-format", f"{len(newer)} file(s) of a newer drillctl ({newer[0]}); the "
            "study is not checked further", newer[0].path)
        return n_files, 0
    old_layout = {part_id(p) for p, ds, fmt in seen_formats if ds == "runs" and fmt.old_layout}
    older = Counter(fmt.version for p, ds, fmt in seen_formats if fmt.older()  # (a batch
                    and not (ds == "timeseries" and part_id(p) in old_layout))  # moved aside)
    for version, n in sorted(older.items()):
        add("older-format", f"{n} file(s) in format version {version} (this drillctl "
            f"writes {formats.CURRENT.version}); they read as they are: `drillctl db upgrade "
            f"{sid}` rewrites them in this version without simulating")
    parts = read_parts(db.partition("runs", sid))  # moves nothing (unreadable: found above)
    for part in parts.replaced:
        if repair:
            for p in batch_files(db.root, part.path):
                p.unlink(missing_ok=True)
        add("replaced", "replaced by a compacted part (an interrupted `drillctl db compact`); "
            "readers skip it", part.path, repair)
    for orphan in db.orphan_parts(sid):
        if repair:
            orphan.unlink(missing_ok=True)
        add("orphan", "timeseries part without its runs part (interrupted batch)", orphan,
            repair)
    planned, record = _plan_of(db, sid, planner)
    stale = stale_parts(db.root, sid, planned)
    for part in stale:
        if repair:
            db.heal(sid, planned or (), [part])
        kind = "unplanned" if part.superseded else "old-layout"
        add(kind, f"{part.reason}; moved to quarantine by `drillctl db check --repair` or "
            f"the next `drillctl sweep {_file(record)}`, which recomputes its planned runs",
            part.path, repair)
    seen: dict[str, str] = {}
    dup_parts: Counter = Counter()
    for path in (p.path for p in parts.live):
        try:
            ids = read_file(path, ["run_id"]).column("run_id").to_pylist()
        except (UnreadableFile, KeyError, OSError):
            continue  # found unreadable above
        dups = [r for r in ids if r in seen]
        for r in ids:
            seen.setdefault(r, part_id(path))
        if dups:
            dup_parts[path] = len(dups)
            whole = len(dups) == len(ids)
            if repair and whole:
                db.quarantine(path, "every run is stored earlier")
            add("duplicate", f"{len(dups)} of its {len(ids)} run(s) stored in an earlier part"
                + ("" if whole else " (readers return the first write)"), path,
                repair and whole)
    stored = set(seen)
    if not db.has_study_record(sid):
        if stored:
            add("no-record", f"{len(stored)} run(s) stored without a study record")
        return n_files, len(stored)
    if record is None or planner is None:
        return n_files, len(stored)
    if planned is None:
        add("no-record", "the study record's spec cannot be planned again")
        return n_files, len(stored)
    missing = len(planned - stored)
    if missing:
        add("missing", f"{missing} of {len(planned)} planned run(s) not stored; run "
            f"`drillctl sweep {_file(record)}` to compute them")
    return n_files, len(stored)


def _file(record: Mapping[str, Any] | None) -> str:
    return str((record or {}).get("file") or "STUDY.toml")


def _plan_of(db: RunDatabase, sid: str, planner: Planner | None
             ) -> tuple[frozenset[str] | None, dict[str, Any] | None]:
    """The run ids of a study's plan and its record (None for what cannot be had)."""
    if not db.has_study_record(sid):
        return None, None
    try:  # read directly: without --repair the check moves nothing
        record = decode_record(read_file(db.record_path(sid)))
    except (DrillctlError, OSError):
        return None, None
    return (None if planner is None else planner(record)), record


def check_database(
    db: RunDatabase,
    repair: bool = False,
    planner: Planner | None = None,
) -> CheckReport:
    """Verify every study of a database (module docstring); with ``repair``, fix what can
    be fixed without simulating (under each study's lock).

    Parameters
    ----------
    db : RunDatabase
    repair : bool
        Quarantine unreadable files and parts of duplicates only, delete temporary files and
        orphan timeseries parts.
    planner : callable, optional
        ``planner(record) -> run ids`` of a study's plan, or None when the record cannot
        be planned again (:func:`drillctl.study.stored.stored_run_ids`); without one the
        stored runs are not compared with a plan (no ``missing`` or ``unplanned``).

    Returns
    -------
    CheckReport
    """
    found: list[Finding] = []
    skipped: list[str] = []
    versions: Counter = Counter()
    n_files = n_runs = 0
    sids = db.study_ids()
    for sid in sids:
        try:
            with db.lock(sid, wait=0):
                f, r = _check_study(db, sid, repair, planner, found, versions)
        except LockedError:
            skipped.append(sid)
            continue
        n_files += f
        n_runs += r
    return CheckReport(db.root, len(sids) - len(skipped), n_files, n_runs, tuple(found),
                       tuple(skipped), tuple(quarantined_files(db.root)), dict(versions))

