"""Healing a study of an older drillctl: superseded runs parts to quarantine.

A run id hashes the resolved run and the kernel version, so the runs an older drillctl
stored for a study under another kernel version are not in the plan this drillctl makes of
the same spec: left in place, a study would hold its runs twice (once per kernel) and every
reader would mix them.  Releases before the one runs schema (format version 0,
:mod:`drillctl.schema`) also stored parts that cannot be read as today's columns (dotted
design copies such as ``tool.rop``, ``study_id`` inside, ``kii_per_min`` holding the
per-ft gains of depth-domain runs).

:func:`stale_parts` finds, for one study, every runs part that either holds a run not in the
current plan (*superseded*) or is in the layout of format version 0 (*old-layout*).
:func:`heal_study` moves each of them, with the timeseries part of its batch, to
``quarantine/`` (:func:`~drillctl.store.quarantine.quarantine`): nothing is deleted.  The
planned runs such a part held are then simply not stored, and the sweep that healed the
study recomputes them.  Parts of an older format version since 1 are not stale: they read as
they are (:mod:`drillctl.store.formats`) and ``drillctl db upgrade`` or the next sweep
rewrites them without simulating (:mod:`drillctl.store.upgrade`); parts of a newer drillctl
are left alone.

A study grown on purpose (grid values or samples added, :mod:`drillctl.study.extension`)
keeps its runs: their ids are in the grown plan.  Only the runs of the current plan count,
so the caller must hold the study's lock (a sweep does) and pass the plan's run ids.

The stability table of a study is one file rewritten whole by every sweep (one row per
controller, from the spec): it holds no rows of individual runs, so nothing of it is
superseded.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from .formats import file_format
from .parquet import PARTITION_KEY, UnreadableFile, open_parquet, part_files, read_file
from .quarantine import Quarantined, quarantine

__all__ = ["Healed", "StalePart", "heal_study", "old_layout_reason", "stale_parts"]


def old_layout_reason(found: pa.Schema) -> str:
    """What makes a runs part one of format version 0 (dotted copies, ``study_id``)."""
    names = set(found.names)
    what = []
    if dotted := sorted(n for n in names if "." in n):
        what.append(f"stores dotted design copies ({', '.join(dotted[:3])}"
                    + (", ..." if len(dotted) > 3 else "") + ")")
    if PARTITION_KEY in names:
        what.append(f"stores {PARTITION_KEY} inside")
    return ("in the layout before format version 1 (" + "; ".join(what)
            + "), which does not read as this drillctl's columns")


@dataclass(frozen=True)
class StalePart:
    """A runs part to move aside: its path, its runs in and out of the plan, and why."""

    path: Path
    planned: int
    superseded: int
    reason: str


def stale_parts(root: Path, study_id: str,
                planned: Collection[str] | None) -> list[StalePart]:
    """The runs parts of a study that are superseded or old-layout (module docstring).

    Parameters
    ----------
    root : Path
        The database directory.
    study_id : str
    planned : collection of str or None
        The run ids of the study's current plan (None: unknown, only the schema is checked).

    Returns
    -------
    list of StalePart
        Unreadable parts are left out (the readers quarantine those as damaged), and so
        are parts of a newer drillctl (not this one's to judge).
    """
    out = []
    for path in part_files(root / "runs" / f"study_id={study_id}"):
        try:
            pf = open_parquet(path)
            fmt = file_format(pf.schema_arrow, "runs")
            if fmt.newer():
                continue
            problem = old_layout_reason(pf.schema_arrow) if fmt.old_layout else None
            if planned is None:  # the schema alone: the footer says how many runs
                ids, n_runs = None, pf.metadata.num_rows
            else:
                ids = read_file(path, ["run_id"], strict=True).column("run_id").to_pylist()
                n_runs = len(ids)
        except (UnreadableFile, FileNotFoundError, OSError, ValueError):
            continue
        n_planned = n_runs if ids is None else sum(r in planned for r in ids)
        n_super = n_runs - n_planned
        if problem is None and not n_super:
            continue
        why = [problem] if problem else []
        if n_super:
            why.append(f"{n_super} of its {n_runs} run(s) are not in the study's plan "
                       "(superseded: made by an older drillctl)")
        out.append(StalePart(path, n_planned, n_super, "; ".join(why)))
    return out


@dataclass(frozen=True)
class Healed:
    """What :func:`heal_study` moved: the parts, the runs superseded and those to recompute."""

    study_id: str
    parts: tuple[StalePart, ...] = ()
    moved: tuple[Quarantined, ...] = ()

    @property
    def superseded(self) -> int:
        return sum(p.superseded for p in self.parts)

    @property
    def recompute(self) -> int:
        """Planned runs the moved parts held (the sweep computes them again)."""
        return sum(p.planned for p in self.parts)

    def __bool__(self) -> bool:
        return bool(self.parts)

    def summary(self, name: str | None = None) -> str:
        """One line: ``paper-fig12-13-invariance: 2 parts of an older drillctl moved to
        quarantine/ (10 runs superseded, 10 recomputed)``."""
        n = len(self.parts)
        return (f"{name or self.study_id}: {n} part{'s' if n != 1 else ''} of an older "
                f"drillctl moved to quarantine/ ({self.superseded} runs superseded, "
                f"{self.recompute} recomputed)")


def heal_study(root: Path, study_id: str, planned: Collection[str],
               parts: list[StalePart] | None = None) -> Healed:
    """Move a study's superseded and old-layout runs parts (and their batches' timeseries
    parts) to quarantine; the caller holds the study's lock.

    Parameters
    ----------
    root : Path
    study_id : str
    planned : collection of str
        The run ids of the study's current plan.
    parts : list of StalePart, optional
        Found already by :func:`stale_parts`.

    Returns
    -------
    Healed
    """
    parts = stale_parts(root, study_id, planned) if parts is None else parts
    moved: list[Quarantined] = []
    for p in parts:  # readable: not warned per file (the sweep says it in one line)
        moved += quarantine(root, p.path, f"an older drillctl's part: {p.reason}",
                            damaged=False)
    return Healed(study_id, tuple(parts), tuple(moved))
