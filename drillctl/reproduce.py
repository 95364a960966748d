"""The reproduce step: measure the paper's claims once, into the run database.

``drillctl reproduce`` runs :func:`run_reproduction` (sweep the shipped paper studies, then
compute the analytic checks that are not study runs and store them in the ``stability/``
dataset), then builds the report from what :func:`read_paper_data` reads back: the claims
(:mod:`drillctl.claims`) and the figures (:mod:`drillctl.report.reproduction_figures`)
simulate nothing.

Where the claims' data live (Inyang, I. J. and Whidborne, J. F., "Quasi-Bilinear Modelling
and Control of Directional Drilling"):

========================== ===========================================================
``paper-table3-lfm``        C3: Table 3 / Figs 14-16, PI and QBPI under both readings
``paper-fig12-13-invariance`` C2: Figs 12-13, physical units (6000 min)
``paper-fig12-13-per-a``    C2: Figs 12-13, per-a reading (200 min)
``paper-table4-hfm``        C4: Table 4 / Figs 18-19, HFM, both readings
``paper-table4-hfm-drift``  C4: the same with the drift reading of eqs (11)-(13)
========================== ===========================================================

The analytic checks (C1's open-loop comparison of Fig 3, which ``sweep`` refuses as one run;
C5's Kharitonov / Routh / box analysis of the servo intervals; C6's eq (71) eigenvalues) are
the rows of :func:`drillctl.checks.analytic_checks`, stored in the stability table of
:data:`CHECKS_STUDY` beside the rows its sweep wrote.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from .checks import CHECK_ANALYSES, analytic_checks, check_units
from .errors import StoreError
from .resources import studies_dir
from .scenario import Scenario
from .spec import load_scenario
from .store.db import RunDatabase

__all__ = ["CHECKS_STUDY", "PAPER_STUDIES", "PaperData", "StudyData", "read_paper_data",
           "run_reproduction", "study_scenario", "variant"]

#: The shipped study files (package data; the top-level studies/ of a source checkout).
STUDIES = studies_dir()
#: The paper's studies that the reproduce step sweeps into the database, in this order.
PAPER_STUDIES = ("paper-table3-lfm", "paper-fig12-13-invariance", "paper-fig12-13-per-a",
                 "paper-table4-hfm", "paper-table4-hfm-drift")
#: The study whose stability table holds the analytic checks (the first one swept).
CHECKS_STUDY = PAPER_STUDIES[0]
READINGS = ("physical", "per-a")


def study_scenario(name: str) -> Scenario:
    """The base scenario of a shipped study file."""
    return load_scenario(STUDIES / f"{name}.toml")[0]


def variant(s: Scenario, kind: str, basis: str) -> Scenario:
    """``s`` with controller ``kind`` (its default compensator) read in gain basis ``basis``."""
    import dataclasses as dc

    from .stability.attitude import controller_variant

    v = controller_variant(s, kind)
    return dc.replace(v, controller=dc.replace(v.controller, gain_basis=basis))


def run_reproduction(db: RunDatabase, jobs: int = -1,
                     report: Callable[[str, object], None] | None = None) -> None:
    """Sweep :data:`PAPER_STUDIES` into ``db`` (what is stored is skipped) and store the
    analytic checks in the stability table of :data:`CHECKS_STUDY`.

    Parameters
    ----------
    db : RunDatabase
    jobs : int
        Worker threads of the sweeps (-1: one per core).
    report : callable, optional
        Called with (study name, :class:`~drillctl.study.runner.StudySummary`) after each
        sweep.
    """
    from .study.plan import load_study
    from .study.runner import RunOptions, run_study

    for name in PAPER_STUDIES:
        summary = run_study(load_study(STUDIES / f"{name}.toml"), db, RunOptions(jobs=jobs))
        if report is not None:
            report(name, summary)
    table3 = study_scenario("paper-table3-lfm")
    checks = analytic_checks(study_scenario("paper-fig3-openloop"),
                             {r: variant(table3, "qbpi", r) for r in READINGS})
    stored = db.read_stability(CHECKS_STUDY)
    stored = stored[~stored["analysis"].isin(CHECK_ANALYSES)]
    stored = stored.drop(columns="study_id", errors="ignore")
    frame = pd.concat([stored, checks], ignore_index=True)
    for c in checks.columns:  # the sweep's rows have no value in the checks' own columns
        if checks[c].dtype == object:
            frame[c] = frame[c].astype(object).where(frame[c].notna(), "")
    frame["position"] = frame["position"].fillna(-1).astype("int64")
    units = check_units()
    db.write_stability(CHECKS_STUDY, frame, {c: units.get(c, "") for c in frame.columns})


@dataclass(frozen=True)
class StudyData:
    """What one study stored: its runs, their time series, its stability table."""

    name: str
    runs: pd.DataFrame
    timeseries: pd.DataFrame
    stability: pd.DataFrame

    def run(self, **params) -> pd.Series:
        """The one run whose columns equal ``params`` (``controller="pi"``, ...)."""
        keep = pd.Series(True, index=self.runs.index)
        for k, v in params.items():
            keep &= self.runs[k] == v
        rows = self.runs[keep]
        if len(rows) != 1:
            raise LookupError(f"{self.name}: {len(rows)} runs with {params}")
        return rows.iloc[0]

    def series(self, run: pd.Series) -> pd.DataFrame:
        """The time series of a run, in time order."""
        ts = self.timeseries
        return ts[ts["run_id"] == run["run_id"]].sort_values("t_min").reset_index(drop=True)


@dataclass(frozen=True)
class PaperData:
    """The paper studies read back from the database, and the analytic checks."""

    studies: dict[str, StudyData]
    checks: pd.DataFrame

    def __getitem__(self, name: str) -> StudyData:
        return self.studies[name]


def read_paper_data(db: RunDatabase) -> PaperData:
    """Read what :func:`run_reproduction` stored (through the database's reading API).

    Raises
    ------
    StoreError
        A paper study is not in the database, or the analytic checks are not stored.
    """
    studies = {name: StudyData(name, db.read_runs(name), db.read_timeseries(name),
                               db.read_stability(name)) for name in PAPER_STUDIES}
    checks = studies[CHECKS_STUDY].stability
    if "analysis" not in checks or not checks["analysis"].isin(CHECK_ANALYSES).any():
        raise StoreError(f"database {db.root} holds no analytic checks of the paper "
                         f"reproduction (study {CHECKS_STUDY}); run `drillctl reproduce`")
    return PaperData(studies, checks[checks["analysis"].isin(CHECK_ANALYSES)])
