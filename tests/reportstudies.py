"""Sweep small study files into a temporary database and build their reports (shared by the
report tests of the well-path and domain/predictor sections)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

from drillctl.report import build_report, read_definition, with_design_columns
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study
from drillctl.study.runner import RunOptions, run_study


def run_text(tmp: Path, kind: str, text: str):
    """Sweep study ``text`` (one process) into ``tmp/db``; the database and the study id."""
    path = tmp / f"{kind}.toml"
    path.write_text(text, encoding="utf-8")
    study = load_study(path)
    db = RunDatabase(tmp / "db")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "invalid value encountered in cast", RuntimeWarning)
        run_study(study, db, RunOptions(jobs=1))
    return db, study.study_id


def swept_reports(tmp: Path, studies: Mapping[str, str]) -> dict:
    """Every study swept and reported: kind -> (db, study id, runs, definition, paths)."""
    out = {}
    for kind, text in studies.items():
        db, sid = run_text(tmp, kind, text)
        runs = db.read_runs(sid)
        defn = read_definition(db.read_study(sid), runs)
        runs = with_design_columns(runs, defn)  # as the report reads them
        out[kind] = (db, sid, runs, defn, build_report(db, sid, tmp / "out" / sid))
    return out
