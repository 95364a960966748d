"""How complete a stored study is: planned, stored and failed runs, per controller.

A sweep writes the size of its plan into the study record (``planned_runs``, and
``planned_by_controller``) before it runs anything, so a study that was interrupted (Ctrl-C,
kill, disk full) says so: :func:`completeness` compares the runs stored with the plan, and
``drillctl runs list`` and the study report show it.  Stored runs include failed ones (a
failed run is a result: it is not rerun).

:func:`completeness` counts distinct run ids (it reads the run_id, status and controller
columns); :func:`list_studies`, which ``drillctl runs list`` prints for every study, reads
no rows: it adds up the rows and value counts in the footers of the live runs parts
(:mod:`drillctl.store.parts`; a part of an older drillctl without counts has its status and
controller columns read).  The two agree unless a part was copied by hand (drillctl stores
every run once): the footers then count the copy, and ``drillctl db check`` reports it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from drillctl.errors import StoreError
from drillctl.run_status import FAILED, STATUSES

from .parts import COUNTED, sum_counts, table_counts

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .reading import DatabaseReader as RunDatabase

__all__ = ["LIST_COLUMNS", "Completeness", "completeness", "list_studies",
           "require_planned_only", "study_rows"]

@dataclass(frozen=True)
class Completeness:
    """Planned and stored runs of a study.

    Attributes
    ----------
    study_id : str
    planned : int or None
        Runs in the study's plan (None: no study record says it).
    stored : int
        Distinct runs stored (any status).
    by_status : mapping
        Stored runs per status (``ok``, ``diverged``, ``failed``).
    planned_by_controller, stored_by_controller : mapping
        The same per controller kind (``pi``, ``qbpi``); planned is empty when unknown.
    finished : bool
        The last sweep of the study ran to its end (not interrupted, not stopped early).
    """

    study_id: str
    planned: int | None
    stored: int
    by_status: Mapping[str, int] = field(default_factory=dict)
    planned_by_controller: Mapping[str, int] = field(default_factory=dict)
    stored_by_controller: Mapping[str, int] = field(default_factory=dict)
    finished: bool = False

    @property
    def failed(self) -> int:
        return int(self.by_status.get(FAILED, 0))

    @property
    def missing(self) -> int | None:
        return None if self.planned is None else max(self.planned - self.stored, 0)

    @property
    def unplanned(self) -> int:
        """Stored runs beyond the plan (at least this many are not in it: an older
        drillctl's, superseded; the next ``drillctl sweep`` moves them to quarantine)."""
        return 0 if self.planned is None else max(self.stored - self.planned, 0)

    @property
    def complete(self) -> bool:
        """Exactly the planned runs are stored (a study without a known plan, or holding
        runs beyond it, is not complete)."""
        return self.planned is not None and self.stored == self.planned

    def summary(self) -> str:
        """One line: ``incomplete study: 144 of 1000 runs stored (pi 144 of 500, qbpi 0 of
        500); 0 failed`` or ``complete: 1000 runs stored ...``."""
        planned = "?" if self.planned is None else str(self.planned)
        per = ", ".join(
            f"{c} {self.stored_by_controller.get(c, 0)} of {n}"
            for c, n in sorted(self.planned_by_controller.items()))
        if not per and self.stored_by_controller:
            per = ", ".join(f"{c} {n}" for c, n in sorted(self.stored_by_controller.items()))
        head = "complete" if self.complete else "incomplete study"
        return (f"{head}: {self.stored} of {planned} runs stored"
                + (f" ({per})" if per else "") + f"; {self.failed} failed"
                + (f"; {self.unplanned} stored run(s) not in the plan" if self.unplanned
                   else ""))


def require_planned_only(db: RunDatabase, study_id: str, command: str | None = None) -> None:
    """Refuse to read a study that holds runs beyond its plan (an older drillctl's runs
    beside this one's: a reader would mix two kernels' results) or runs parts in the layout
    before format version 1 (which do not read as this drillctl's columns); ``command`` is
    what the message tells the user to run (default ``drillctl sweep`` of the study's
    file).  Parts of an older format version since 1 read as they are.

    Raises
    ------
    StoreError
        Naming the study, the counts (or the part and what is wrong with it) and the sweep
        that heals it.
    """
    from .heal import stale_parts

    c = completeness(db, study_id)
    what = command or f"drillctl sweep {_record(db, c.study_id).get('file') or 'STUDY.toml'}"
    if c.unplanned:
        raise StoreError(
            f"study {c.study_id!r} holds {c.stored} runs but plans {c.planned}: runs of an "
            f"older drillctl are stored beside this one's; run `{what}` to "
            "move them to quarantine/ (and recompute what they held), then try again")
    old = stale_parts(db.root, c.study_id, None)
    if old:
        raise StoreError(
            f"study {c.study_id!r} has {len(old)} runs part(s) of an older drillctl "
            f"({old[0].path.name}: {old[0].reason}); run `{what}` to move them to "
            "quarantine/ and recompute their runs, then try again")


def _stored(db: RunDatabase, sid: str) -> pd.DataFrame:
    import pandas as pd

    table = db.runs_table([sid], ["run_id", "status", "controller"])
    if table is None:
        return pd.DataFrame({"run_id": [], "status": [], "controller": []})
    return table.to_pandas().drop_duplicates(subset="run_id", keep="first")


def _record(db: RunDatabase, sid: str) -> dict[str, Any]:
    if not db.has_study_record(sid):
        return {}
    try:
        return db.read_study(sid)
    except StoreError:  # unreadable (quarantined): the counts still stand
        return {}


def _counts(values: pd.Series | None) -> dict[str, int]:
    if values is None:
        return {}
    return {str(k): int(v) for k, v in values.dropna().value_counts().items()}


def completeness(db: RunDatabase, study_id: str,
                 record: Mapping[str, Any] | None = None) -> Completeness:
    """Planned and stored runs of one study (reads the run_id, status and controller
    columns and the study record; ``record`` saves reading it again)."""
    sid = db.require_study(study_id)
    rec = dict(record) if record is not None else _record(db, sid)
    df = _stored(db, sid)
    planned = rec.get("planned_runs")
    per_ctrl = rec.get("planned_by_controller") or {}
    return Completeness(
        study_id=sid,
        planned=None if planned is None else int(planned),
        stored=len(df),
        by_status=_counts(df.get("status")),
        planned_by_controller={str(k): int(v) for k, v in dict(per_ctrl).items()},
        stored_by_controller=_counts(df.get("controller")),
        finished=bool(rec.get("finished")) and not rec.get("stopped_early", False),
    )


#: Columns of :func:`list_studies`.
LIST_COLUMNS = ("study_id", "name", "planned", "n_runs", *[f"n_{s}" for s in STATUSES],
                "complete", "started", "finished")


def _footer_counts(db: RunDatabase, sid: str) -> tuple[int, dict[str, dict[str, int]]]:
    """Rows and value counts of a study's live runs parts, from their footers (the
    counted columns of a part without them read instead)."""
    rows, counts = 0, []
    for part in db.runs_parts(sid).live:
        if part.counts is None:
            table = db.read_part(part.path, "runs", list(COUNTED))
            if table is None:  # unreadable: quarantined, its runs not stored
                continue
            counts.append(table_counts(table))
        else:
            counts.append(part.counts)
        rows += part.rows
    return rows, sum_counts(counts)


def study_rows(db: RunDatabase) -> list[dict[str, Any]]:
    """One record per study: study_id, name, planned, n_runs (stored), n_ok, n_diverged,
    n_failed, complete, started, finished (name/planned/started/finished from the study
    record, None without one), from the records and the footers (module docstring)."""
    rows = []
    for sid in db.study_ids():
        rec = _record(db, sid)
        stored, counts = _footer_counts(db, sid)
        planned = rec.get("planned_runs")
        c = Completeness(study_id=sid, planned=None if planned is None else int(planned),
                         stored=stored, by_status=counts.get("status", {}))
        rows.append({
            "study_id": sid,
            "name": rec.get("name"),
            "planned": c.planned,
            "n_runs": c.stored,
            **{f"n_{s}": int(c.by_status.get(s, 0)) for s in STATUSES},
            "complete": c.complete,
            "started": rec.get("started"),
            "finished": rec.get("finished"),
        })
    return rows


def list_studies(db: RunDatabase) -> pd.DataFrame:
    """:func:`study_rows` as a frame (``planned`` a nullable integer)."""
    import pandas as pd

    df = pd.DataFrame(study_rows(db), columns=list(LIST_COLUMNS))
    return df.astype({"planned": "Int64"}) if len(df) else df
