"""The run database: Parquet datasets of studies, runs, time series and stability results.

:class:`RunDatabase` writes and queries a database directory (layout in
:mod:`drillctl.store.db`; the write lock of a study in :mod:`drillctl.store.lock`, the
Parquet files in :mod:`drillctl.store.parquet`, batches encoded by a study's workers in
:mod:`drillctl.store.batch`); :mod:`drillctl.store.ids` makes run ids,
study ids and provenance records.  Nothing here imports the CLI or the simulator.
"""

from drillctl.store.db import (
    DEFAULT_ROOT,
    ENV_VAR,
    RUN_STATUSES,
    Cleanup,
    RunDatabase,
    resolve_db_root,
)
from drillctl.store.ids import provenance, run_id, spec_hash, study_id_for

__all__ = [
    "DEFAULT_ROOT",
    "ENV_VAR",
    "RUN_STATUSES",
    "Cleanup",
    "RunDatabase",
    "provenance",
    "resolve_db_root",
    "run_id",
    "spec_hash",
    "study_id_for",
]
