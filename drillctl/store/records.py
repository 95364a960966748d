"""The study record: one row per study (``studies/study_id=<id>/study.parquet``).

Free-form fields: ``name``, ``spec_text``, ``spec_hash``, ``spec_effective`` (the study file
with its ``--set`` overrides, as parsed TOML: what :mod:`drillctl.study.extension` compares),
``seed``, ``planned_runs``, ``planned_by_controller``, ``started``, ``finished`` and the
:func:`~drillctl.store.provenance.provenance` fields.  Mappings and lists are stored as JSON text
(field metadata ``b"json"``) and decoded again on reading.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import pyarrow as pa

from drillctl.errors import StoreError

from .parquet import PARTITION_KEY

__all__ = ["JSON_KEY", "STUDY_FILE", "decode_record", "override_texts", "record_table"]

JSON_KEY = b"json"  # field metadata of a study-record column holding JSON text
#: File name of the study record in its partition.
STUDY_FILE = "study.parquet"


def override_texts(overrides: Mapping[str, Any]) -> dict[str, str]:
    """The ``--set`` overrides as a study record keeps them: dotted key -> the value's text
    (``str``), which :func:`drillctl.spec.parse_set_value` reads back."""
    return {k: str(v) for k, v in overrides.items()}


def record_table(study_id: str, record: Mapping[str, Any]) -> pa.Table:
    """The one-row Arrow table of a study record (the study id is the partition key, not a
    column).

    Raises
    ------
    StoreError
        For a record ``study_id`` that is not ``study_id``, a non-string key or a value
        Arrow cannot store.
    """
    if record.get(PARTITION_KEY, study_id) != study_id:
        raise StoreError(f"record study_id {record[PARTITION_KEY]!r} is not {study_id!r}")
    fields: list[pa.Field] = []
    arrays: list[pa.Array] = []
    for key, value in record.items():
        if key == PARTITION_KEY:
            continue
        if not isinstance(key, str):
            raise StoreError(f"study record keys must be strings, got {key!r}")
        meta = None
        if isinstance(value, Mapping | list | tuple):
            value = json.dumps(value, sort_keys=True, default=str)
            meta = {JSON_KEY: b"true"}
        try:
            # A missing value (``finished`` at the start) is typed as a string, so that
            # records of different studies share column types.
            arr = pa.array([value], pa.string() if value is None else None)
        except (pa.ArrowException, TypeError, ValueError) as exc:
            raise StoreError(f"study record field {key!r}: {exc}") from exc
        fields.append(pa.field(key, arr.type, metadata=meta))
        arrays.append(arr)
    if not fields:  # a table needs a column: the name, null
        fields, arrays = [pa.field("name", pa.string())], [pa.array([None], pa.string())]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def decode_record(table: pa.Table) -> dict[str, Any]:
    """The record of a study-record table (JSON fields decoded)."""
    row = table.to_pylist()[0]
    for field in table.schema:
        if field.metadata and field.metadata.get(JSON_KEY) and row[field.name] is not None:
            try:
                row[field.name] = json.loads(row[field.name])
            except ValueError as exc:
                raise StoreError(f"study record field {field.name!r}: bad JSON: {exc}") from exc
    return row
