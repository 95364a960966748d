"""The design and the plan of a stored study, read back from its database record.

A study's record keeps its spec text and its ``--set`` overrides
(:mod:`drillctl.store.records`); :func:`stored_raw` parses them again,
:func:`stored_design` rebuilds the design (which keys are swept or sampled, in which
unit) and :func:`stored_run_ids` the run ids of its plan (what ``drillctl db check``
compares the stored runs with).  The runs table stores each design key once, in its schema column
(:func:`drillctl.schema.key_column`); readers (``runs show``, the report) take the keys from
here and the values from those columns.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .design import build_design
from .points import Design

__all__ = ["stored_design", "stored_raw", "stored_run_ids"]


def stored_raw(record: dict) -> dict:
    """The study's TOML (overrides applied) from its record.

    Raises
    ------
    KeyError
        Without ``spec_text``.
    tomllib.TOMLDecodeError
    """
    from ..spec import apply_overrides, parse_set_value

    text = record.get("spec_text")
    if not text:
        raise KeyError("no spec_text in the study record")
    raw = tomllib.loads(text)
    overrides = {k: parse_set_value(str(v)) for k, v in (record.get("overrides") or {}).items()}
    return apply_overrides(raw, overrides)


def stored_design(record: dict, raw: dict | None = None) -> Design | None:
    """The study's design (None for a study without ``[sweep]`` or ``[montecarlo]``).

    Raises
    ------
    KeyError, tomllib.TOMLDecodeError, DrillctlError
        When the record has no spec text or this drillctl no longer accepts it.
    """
    from ..parameters import default
    from ..spec import kind_of

    raw = stored_raw(record) if raw is None else raw
    if "sweep" not in raw and "montecarlo" not in raw:
        return None
    seed = raw.get("study", {}).get("seed", default("study.seed"))
    return build_design(raw.get("sweep"), raw.get("montecarlo"), seed=seed, kind_of=kind_of,
                        file=str(record.get("file") or "study.toml"))


def _lookup(tree: Mapping[str, Any], dotted: str) -> Any:
    node: Any = tree
    for part in dotted.split("."):
        node = node[part]
    return node


def stored_run_ids(record: Mapping[str, Any]) -> frozenset[str] | None:
    """Run ids of a stored study's plan, from the spec text and overrides of its record
    (None when the record cannot be planned: no spec text, or a spec this drillctl
    refuses).  The overrides' values are taken from the record's effective spec (the
    parsed values, not their text)."""
    from ..errors import DrillctlError
    from .plan import make_plan, study_from_text

    text = record.get("spec_text")
    if not isinstance(text, str):
        return None
    eff = record.get("spec_effective") or {}
    try:
        overrides = {k: _lookup(eff, k) for k in (record.get("overrides") or {})}
    except (KeyError, TypeError):
        return None
    name = Path(str(record.get("file") or "study.toml")).name
    try:
        return frozenset(make_plan(study_from_text(text, name, overrides)).run_ids_all())
    except DrillctlError:
        return None
