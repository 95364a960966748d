"""The run database: Parquet datasets of studies, runs, time series and stability results.

:class:`RunDatabase` writes and queries a database directory (layout in
:mod:`drillctl.store.db`; the write lock of a study in :mod:`drillctl.store.lock`, the
Parquet files in :mod:`drillctl.store.parquet`, the study record in
:mod:`drillctl.store.records`, batches encoded by a study's workers in
:mod:`drillctl.store.batch`); :mod:`drillctl.store.ids` makes run ids and study ids,
:mod:`drillctl.store.provenance` the provenance of a study record.  Self-healing and
checks: unreadable files go to quarantine (:mod:`drillctl.store.quarantine`),
:mod:`drillctl.store.check` verifies a database against its studies' plans,
:mod:`drillctl.store.status` says how complete a study is.  At scale: the footers of the
runs parts say their rows and counts (:mod:`drillctl.store.parts`), queries are pushed down
to the Parquet reader (:mod:`drillctl.store.scan`, :mod:`drillctl.store.where`) and ``drillctl
db compact`` rewrites a study's parts into a few large files (:mod:`drillctl.store.compact`).
Across releases: every file records its format
version, older files read as this drillctl's layout (:mod:`drillctl.store.formats`) and
``drillctl db upgrade`` rewrites them (:mod:`drillctl.store.upgrade`); parts that need
simulating again are superseded (:mod:`drillctl.store.heal`).  The store knows of a study
only what it stores: nothing here imports the CLI, the study layer or the simulator (the
study layer plans, compares specs and tells ``db check`` a study's plan).
"""

__all__ = [
    "DEFAULT_ROOT",
    "ENV_VAR",
    "RUN_STATUSES",
    "Cleanup",
    "Completeness",
    "QuarantineWarning",
    "RunDatabase",
    "completeness",
    "resolve_db_root",
    "run_id",
    "spec_hash",
    "study_id_for",
]

#: Where each name of the package lives: imported on first use, so that importing one
#: module of the store (ids, records, quarantine) does not import pyarrow for the others.
_HOME = {
    **dict.fromkeys(("DEFAULT_ROOT", "ENV_VAR", "RUN_STATUSES", "Cleanup", "RunDatabase",
                     "resolve_db_root"), "db"),
    **dict.fromkeys(("run_id", "spec_hash", "study_id_for"), "ids"),
    "QuarantineWarning": "quarantine",
    **dict.fromkeys(("Completeness", "completeness"), "status"),
}


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"{__name__}.{_HOME[name]}"), name)


def __dir__() -> list[str]:
    return sorted(__all__)
