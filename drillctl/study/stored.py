"""The design of a stored study, read back from its database record.

A study's record keeps its spec text and its ``--set`` overrides
(:mod:`drillctl.store.records`); :func:`stored_raw` parses them again and
:func:`stored_design` rebuilds the design (which keys are swept or sampled, in which
unit).  The runs table stores each design key once, in its schema column
(:func:`drillctl.schema.key_column`); readers (``runs show``, the report) take the keys from
here and the values from those columns.
"""

from __future__ import annotations

import tomllib

from .design import build_design
from .points import Design

__all__ = ["stored_design", "stored_raw"]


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
