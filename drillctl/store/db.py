"""The run database: Parquet datasets on disk, written atomically, read back as DataFrames.

Layout on disk
--------------
A database is a directory (default ``data/db``; ``--db DIR`` or the environment variable
``DRILLCTL_DB`` choose another, see :func:`resolve_db_root`) holding four Hive-partitioned
Parquet datasets (zstd-compressed) and a lock directory::

    data/db/
      studies/study_id=<id>/study.parquet        one row per study: name, spec text and hash,
                                                 seed, drillctl version, git commit, package
                                                 versions, host, started, finished
      runs/study_id=<id>/part-<part>.parquet     one row per run, the columns of
                                                 drillctl.schema.RUNS in every study: run_id,
                                                 the resolved parameters (unit in the Arrow
                                                 field metadata, key b"unit"), seed, status,
                                                 message, wall time, metrics, margins
      timeseries/study_id=<id>/part-<part>.parquet
                                                 long format: study_id, run_id, t_min, signals
      stability/study_id=<id>/stability.parquet  free-form table of stability results
      tunings/study_id=<id>/tuning.parquet       drillctl tune: its candidates and record
                                                 (drillctl.store.tunings)
      locks/<id>.lock                            flock(2) lock of a study (holder pid/host/time)

The study id is the Hive partition key only: no file stores a ``study_id`` column, so every
engine reads it from the directory with one type (:mod:`drillctl.store.parquet`; pages carry
checksums, verified on read).  Every file is written to a hidden temporary name
(``.<name>.<random>.tmp``) in its directory, fsync'd and renamed into place, so a reader
never sees half a file.  A batch of runs is written as a ``timeseries`` part first and then
a ``runs`` part with the same ``<part>`` id: the runs part is the commit record.  A
timeseries part without its runs part is an interrupted batch; it is ignored by the readers
below and deleted the next time the study is opened for writing
(:meth:`RunDatabase.open_for_writing`).

Every file carries the format version of its layout in its Parquet key-value metadata
(``format_version``; the study record also in a field of that name): files of an older
version read as this drillctl's layout, columns added since derived or null
(:mod:`drillctl.store.formats`), and ``drillctl db upgrade`` rewrites them
(:mod:`drillctl.store.upgrade`); the versions are listed in :mod:`drillctl.schema`.  Every
runs part of this drillctl's version has exactly the columns of :data:`drillctl.schema.RUNS`,
with their types and units, and every timeseries part those of
:data:`drillctl.schema.TIMESERIES`.
Reading is :class:`drillctl.store.reading.DatabaseReader`'s, writing and locking
:class:`RunDatabase`'s.  A file that cannot be read is moved to ``<db>/quarantine/`` with a warning
(:mod:`drillctl.store.quarantine`) instead of failing every reader; ``drillctl db check``
(:mod:`drillctl.store.check`) verifies a whole database.

Reading it
----------
With this module (runs deduplicated, interrupted batches skipped, units attached)::

    from drillctl.store import RunDatabase
    db = RunDatabase("data/db")
    runs = db.read_runs("qbpi-delay-sweep", where="status == 'ok' and delay_min > 1")
    runs.attrs["units"]                       # column -> unit

With pandas, pyarrow, polars or DuckDB directly: the parts of one format version share one
schema, so a database this drillctl wrote or upgraded reads whole as it is, with no option
to unify schemas (pyarrow takes the schema of the first file it finds: run ``drillctl db
upgrade`` after installing a drillctl that added columns)::

    import pandas as pd
    runs = pd.read_parquet("data/db/runs")    # study_id becomes a categorical column
    runs = pd.read_parquet("data/db/runs", filters=[("study_id", "==", "qbpi-delay-sweep")])

    import pyarrow.dataset as ds
    runs = ds.dataset("data/db/runs", partitioning="hive").to_table()

    import polars as pl
    runs = pl.scan_parquet("data/db/runs/**/*.parquet", hive_partitioning=True).collect()

    -- DuckDB
    SELECT controller, count(*), avg(wall_time_s)
    FROM read_parquet('data/db/runs/**/*.parquet', hive_partitioning = true)
    GROUP BY controller;

Direct readers see every committed file as it is: if a part was ever duplicated by hand
they see its rows twice, and they may see timeseries rows of an interrupted batch until the
next cleanup.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable, Collection, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import pyarrow as pa

from drillctl.errors import LockedError, StoreError
from drillctl.run_status import STATUSES

from . import formats
from .batch import EncodedBatch, encode_batch
from .lock import study_lock
from .parquet import (
    PARQUET,
    PART_PREFIX,
    atomic_write_bytes,
    atomic_write_table,
    fsync_dir,
    is_temp,
    new_part_id,
    with_study_and_units,
)
from .reading import DatabaseReader
from .records import record_table

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .heal import Healed, StalePart

T = TypeVar("T")

__all__ = [
    "DATASETS",
    "DEFAULT_ROOT",
    "ENV_VAR",
    "RUN_STATUSES",
    "Cleanup",
    "RunDatabase",
    "database_problem",
    "resolve_db_root",
]

#: Environment variable naming the database directory.
ENV_VAR = "DRILLCTL_DB"
#: Database directory when neither ``--db`` nor :data:`ENV_VAR` is given (relative to CWD).
DEFAULT_ROOT = Path("data") / "db"
#: The datasets of a database, each a directory of ``study_id=<id>`` partitions.
DATASETS = ("studies", "runs", "timeseries", "stability", "tunings")
#: The values of the runs' ``status`` column counted by :meth:`RunDatabase.list_studies`
#: (:data:`drillctl.run_status.STATUSES`).
RUN_STATUSES = STATUSES


def resolve_db_root(cli_value: str | os.PathLike[str] | None) -> Path:
    """Database directory: ``--db DIR`` if given, else ``$DRILLCTL_DB`` if set, else ``data/db``.

    An empty string counts as not given.  ``~`` is expanded; relative paths stay relative
    to the current directory.
    """
    if cli_value is not None and str(cli_value) != "":
        return Path(cli_value).expanduser()
    env = os.environ.get(ENV_VAR, "")
    if env:
        return Path(env).expanduser()
    return DEFAULT_ROOT


def database_problem(root: Path, *, creating: bool = False) -> str | None:
    """Why ``root`` is not a run database to read (``creating``: to write), or None.

    A database is a directory holding ``studies/`` or ``runs/`` (a sweep makes both), or
    ``tunings/`` (``drillctl tune`` makes it).  To
    read, a missing directory or one without them is refused; to write (``sweep``), a
    missing directory is fine (it is created, with its parents) and so is one that holds
    nothing but drillctl's own directories (empty, or only the ``locks/`` of a sweep that
    stopped before storing anything) and the repository's ``.gitkeep``, but not a file or a
    directory holding other things
    (the study would be scattered among them).
    """
    if not root.exists():
        return None if creating else (
            f"no run database at {root}: the directory does not exist (`drillctl sweep` "
            "makes one; --db DIR or $DRILLCTL_DB points to another)")
    if not root.is_dir():
        return f"no run database at {root}: it is a file, not a directory"
    if any((root / d).is_dir() for d in ("studies", "runs", "tunings")):
        return None
    found = sorted(p.name + ("/" if p.is_dir() else "") for p in root.iterdir())
    # the repository's own placeholder (data/db/.gitkeep) is not a foreign file
    if creating and set(found) <= {f"{d}/" for d in (*DATASETS, "locks", "quarantine")} | {
            ".gitkeep"}:
        return None
    listing = ", ".join(found[:5]) + (f" and {len(found) - 5} more" if len(found) > 5 else "")
    return (f"no drillctl database at {root}: expected its studies/ and runs/ directories, "
            f"found {listing or 'an empty directory'}" + (
                "; give a new or empty directory for a new database" if creating else
                " (`drillctl sweep` makes a database; --db DIR or $DRILLCTL_DB points to "
                "another)"))


@dataclasses.dataclass(frozen=True)
class Cleanup:
    """What :meth:`RunDatabase.open_for_writing` removed.

    Attributes
    ----------
    temp_files : tuple of Path
        Temporary files of interrupted writes.
    orphan_parts : tuple of Path
        Timeseries parts whose runs part (commit record) was never written.
    replaced_parts : tuple of Path
        Runs parts a compacted part replaces, left by an interrupted compaction
        (:mod:`drillctl.store.compact`; their timeseries parts are among the orphans).
    """

    temp_files: tuple[Path, ...] = ()
    orphan_parts: tuple[Path, ...] = ()
    replaced_parts: tuple[Path, ...] = ()


class RunDatabase(DatabaseReader):
    """A run database rooted at a directory (see the module docstring for the layout).

    Parameters
    ----------
    root : path
        The database directory; created on the first write.

    Notes
    -----
    Reading (and quarantining what cannot be read) is :class:`DatabaseReader`'s.  Writers
    hold :meth:`lock` for their study and call :meth:`open_for_writing` once under it;
    readers take no lock (every file appears atomically).  The object holds no open files
    outside :meth:`lock` and may be created freely, also in worker processes.
    """

    def __init__(self, root: str | os.PathLike[str]):
        super().__init__(root)
        self._held: set[str] = set()

    def __repr__(self) -> str:
        return f"RunDatabase({str(self.root)!r})"

    @contextlib.contextmanager
    def lock(self, study_id: str, wait: float = 0) -> Iterator[None]:
        """Hold the write lock of a study (``flock`` on ``locks/<study_id>.lock``).

        Parameters
        ----------
        study_id : str
        wait : float
            Seconds to wait for another holder to release the lock; 0 fails at once.

        Raises
        ------
        LockedError
            If another process (or another ``lock`` in this process) holds it after
            ``wait`` seconds; the message names the study, the database and the holder's
            pid, host and start time.

        Notes
        -----
        The kernel releases an ``flock`` when its holder dies, also on ``kill -9``, so a
        crashed writer never leaves a stale lock (:mod:`drillctl.store.lock`).
        """
        sid = self._check_id(study_id)
        if sid in self._held:
            raise LockedError(
                f"study {sid!r} in database {self.root} is already locked by this process"
            )
        with study_lock(self.root, sid, wait):
            self._held.add(sid)
            try:
                yield
            finally:
                self._held.discard(sid)

    def _require_lock(self, sid: str, what: str) -> None:
        if sid not in self._held:
            raise StoreError(f"{what}({sid!r}) must be called under RunDatabase.lock({sid!r})")

    def list_studies(self) -> pd.DataFrame:
        """One row per study with its planned, stored and per-status run counts and whether
        it is complete, from the study records and the runs parts' footers
        (:func:`drillctl.store.status.list_studies`)."""
        from .status import list_studies

        return list_studies(self)

    def delete_study(self, study_id: str) -> None:
        """Delete every stored file of a study (``--fresh``); call under :meth:`lock`.

        Runs parts go first (they are the commit records), then the rest, so an interruption
        leaves at worst orphans that :meth:`open_for_writing` removes.
        """
        sid = self._check_id(study_id)
        self._require_lock(sid, "delete_study")
        for dataset in ("runs", "timeseries", "stability", "studies"):
            directory = self.partition(dataset, sid)
            if not directory.is_dir():
                continue
            for entry in directory.iterdir():
                if entry.is_file():
                    entry.unlink(missing_ok=True)
            fsync_dir(directory)

    def open_for_writing(self, study_id: str) -> Cleanup:
        """Prepare a study for writing; call once under :meth:`lock`.

        Creates the study's directories and removes what interrupted writers left behind:
        temporary files and timeseries parts without their runs part (the commit record).

        Raises
        ------
        StoreError
            If this object does not hold the study's lock (cleaning up under a live writer
            would delete its batch in flight).
        """
        sid = self._check_id(study_id)
        self._require_lock(sid, "open_for_writing")
        temp: list[Path] = []
        for dataset in DATASETS:
            directory = self.partition(dataset, sid)
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"cannot create {directory}: {exc.strerror or exc}") from exc
            for entry in directory.iterdir():
                if is_temp(entry):
                    entry.unlink(missing_ok=True)
                    temp.append(entry)
        replaced = [p.path for p in self.runs_parts(sid).replaced]
        for p in replaced:  # the commit records first: their time series are orphans then
            p.unlink(missing_ok=True)
        orphans = self.orphan_parts(sid)
        for p in orphans:
            p.unlink(missing_ok=True)
        if temp or orphans or replaced:
            for dataset in DATASETS:
                fsync_dir(self.partition(dataset, sid))
        return Cleanup(temp_files=tuple(sorted(temp)), orphan_parts=tuple(orphans),
                       replaced_parts=tuple(replaced))

    def heal(self, study_id: str, planned: Collection[str],
             parts: list[StalePart] | None = None) -> Healed:
        """Move a study's runs parts that hold runs not in ``planned`` (the run ids of its
        current plan) or are in the layout before format version 1 (or just ``parts``,
        found by :func:`drillctl.store.heal.stale_parts`) to quarantine, with their batches
        (:func:`drillctl.store.heal.heal_study`); call under :meth:`lock`."""
        from .heal import heal_study

        sid = self._check_id(study_id)
        self._require_lock(sid, "heal")
        healed = heal_study(self.root, sid, planned, parts)
        self._moved += healed.moved
        return healed

    def rewrite_studies(self, study_ids: list[str] | None,
                        work: Callable[[str, Cleanup], T],
                        skipped: Callable[[str, LockedError], T]) -> list[T]:
        """``work(study_id, cleanup)`` for some studies (default: every study), each under
        its lock after :meth:`open_for_writing`; a study another process writes gets
        ``skipped(study_id, error)`` instead (``db upgrade``, ``db compact``).

        Raises
        ------
        StoreError
            An unknown study id (before anything is done).
        """
        sids = [self.require_study(s) for s in study_ids] if study_ids else self.study_ids()
        out = []
        for sid in sids:
            try:
                with self.lock(sid, wait=0):
                    out.append(work(sid, self.open_for_writing(sid)))
            except LockedError as exc:
                out.append(skipped(sid, exc))
        return out

    def write_study(self, study_id: str, record: Mapping[str, Any]) -> None:
        """Write (replace, atomically) the one-row record of a study.

        Parameters
        ----------
        study_id : str
        record : mapping
            Free-form (:mod:`drillctl.store.records`): ``name``, ``spec_text``,
            ``spec_hash``, ``seed``, ``started``, ``finished`` (ISO 8601 strings in UTC are
            best: they compare and sort), the :func:`~drillctl.store.provenance.provenance`
            fields ...  Scalars are stored as they are, ``None`` as a null string; mappings
            and lists (``packages``) as JSON text, decoded again by :meth:`read_study`.
            Its ``format_version`` is set to this drillctl's.
        """
        sid = self._check_id(study_id)
        record = {**record, "format_version": formats.CURRENT.version}
        atomic_write_table(formats.stamp(record_table(sid, record)),
                           self.record_path(sid))

    def write_batch(
        self,
        study_id: str,
        runs: pd.DataFrame,
        timeseries: pd.DataFrame | pa.Table | None,
        units: Mapping[str, str],
    ) -> str:
        """Write a batch of runs (and their time series) as one part; returns its part id.

        Checks and encodes the batch (:func:`drillctl.store.batch.encode_batch`: its
        parameters, and the errors it raises), then writes it (:meth:`write_encoded`).
        """
        return self.write_encoded(encode_batch(study_id, runs, timeseries, units))

    def write_encoded(self, batch: EncodedBatch) -> str:
        """Write a batch encoded by :func:`drillctl.store.batch.encode_batch` (in a worker) as
        one part; returns its part id.

        The timeseries part is written first and the runs part, the commit record, last, so
        a crash in between leaves an orphan that readers ignore and the next
        :meth:`open_for_writing` removes: the batch's runs are then not done and will be
        simulated again.  A write that fails (disk full) removes what it wrote of the batch
        and raises :class:`StoreError`: no partial part stays visible.
        """
        sid = self._check_id(batch.study_id)
        part = new_part_id()
        name = f"{PART_PREFIX}{part}{PARQUET}"
        ts_path = self.partition("timeseries", sid) / name
        if batch.timeseries is not None:
            atomic_write_bytes(batch.timeseries, ts_path)
        try:
            atomic_write_bytes(batch.runs, self.partition("runs", sid) / name)
        except Exception:  # a failed write (disk full); a kill leaves an orphan instead
            if batch.timeseries is not None:
                ts_path.unlink(missing_ok=True)
            raise
        return part

    def write_stability(self, study_id: str, df: pd.DataFrame, units: Mapping[str, str]) -> Path:
        """Write (replace, atomically) the stability results table of a study; returns its path."""
        sid = self._check_id(study_id)
        stray = sorted(set(units) - set(df.columns) - {"study_id"})
        if stray:
            raise StoreError(f"units given for unknown column(s): {', '.join(stray)}")
        table = formats.stamp(with_study_and_units(df, sid, units, "stability"))
        path = self.stability_path(sid)
        atomic_write_table(table, path)
        return path

