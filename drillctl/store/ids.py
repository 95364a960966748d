"""Identifiers of the run database: content hashes and study ids.

* :func:`run_id` -- content hash of everything that determines a run, so that a run
  that was already simulated is recognised (resume, exactly-once) wherever it is queued.
* :func:`spec_hash` -- hash of a study's specification text.
* :func:`study_id_for` -- filesystem- and Hive-safe identifier of a study from its name.

Where a result came from (versions, git commit, host) is :mod:`drillctl.store.provenance`.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import re
import unicodedata
from collections.abc import Mapping
from functools import lru_cache
from pathlib import PurePath
from typing import Any

import numpy as np

from drillctl.errors import SpecError, StoreError
from drillctl.hash_omit import HASH_OMIT  # a field at metadata[HASH_OMIT] is not hashed

__all__ = [
    "STUDY_ID_MAX_LEN",
    "canonical_json",
    "check_study_id",
    "is_valid_study_id",
    "run_id",
    "spec_hash",
    "study_id_for",
]

#: Longest study id; longer names are shortened and made unique with a hash suffix.
STUDY_ID_MAX_LEN = 64

# A study id starts with a letter so that Hive partition discovery in pyarrow and
# DuckDB never infers it as a number or a date (``study_id=2024`` would become an int).
_STUDY_ID_RE = re.compile(r"^[a-z][a-z0-9_-]*$")


@lru_cache(maxsize=8192)
def _json_str(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)


_KEEP = object()


@lru_cache(maxsize=256)
def _sorted_fields(cls: type) -> tuple[tuple[str, str, Any], ...]:
    """(field name, its JSON key text, the value at which it is omitted or ``_KEEP``) of a
    dataclass, sorted by name."""
    return tuple((f.name, _json_str(f.name), f.metadata.get(HASH_OMIT, _KEEP))
                 for f in sorted(dataclasses.fields(cls), key=lambda f: f.name))


def _canon(obj: Any) -> str:
    """Canonical text of one value (see :func:`canonical_json`)."""
    t = type(obj)
    # the common leaves first (planning hashes every run of a study)
    if t is float:
        # repr is the shortest string that round-trips; it keeps 0.1 and -0.0 exact.
        return repr(obj)
    if t is str:
        return _json_str(obj)
    if t is int:
        return str(obj)
    if t is tuple or t is list:
        return "[" + ",".join(map(_canon, obj)) + "]"
    if "__dataclass_fields__" in t.__dict__:  # a dataclass instance (its class has fields)
        return _canon_dataclass(obj)
    # bool before int: bool is a subclass of int.
    if obj is None:
        return "null"
    if t is bool:
        return "true" if obj else "false"
    if isinstance(obj, enum.Enum):
        return _canon(obj.value)
    if isinstance(obj, str):
        return _json_str(str(obj))
    if isinstance(obj, PurePath):
        return json.dumps(str(obj), ensure_ascii=False)
    if isinstance(obj, np.generic | np.ndarray):
        return _canon(obj.tolist())  # numpy scalars and arrays as Python numbers / lists
    if isinstance(obj, bool):
        return "true" if obj else "false"
    if isinstance(obj, int):
        return str(int(obj))
    if isinstance(obj, float):
        return repr(float(obj))
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _canon_dataclass(obj)
    if isinstance(obj, Mapping):
        for key in obj:
            if not isinstance(key, str):
                raise TypeError(f"run_id payload keys must be str, got {key!r}")
        return "{" + ",".join(_json_str(key) + ":" + _canon(obj[key])
                              for key in sorted(obj)) + "}"
    if isinstance(obj, list | tuple):
        return "[" + ",".join(_canon(v) for v in obj) + "]"
    raise TypeError(f"cannot hash a value of type {type(obj).__name__} into a run_id: {obj!r}")


#: Canonical texts of frozen dataclass instances, by identity: the design points of a study
#: share the unchanged parts of their scenarios (the same objects), so each is written once.
#: An entry holds its object, so an id is never reused while its entry lives.
_FROZEN_TEXT: dict[int, tuple[Any, str]] = {}
_FROZEN_TEXT_MAX = 4096


def _canon_dataclass(obj: Any) -> str:
    t = type(obj)
    frozen = t.__dataclass_params__.frozen
    if frozen:
        hit = _FROZEN_TEXT.get(id(obj))
        if hit is not None and hit[0] is obj:
            return hit[1]
    parts = []
    for n, k, omit in _sorted_fields(t):
        v = getattr(obj, n)
        if omit is _KEEP or not _is_value(v, omit):
            parts.append(k + ":" + _canon(v))
    text = "{" + ",".join(parts) + "}"
    if frozen:
        if len(_FROZEN_TEXT) >= _FROZEN_TEXT_MAX:
            _FROZEN_TEXT.clear()
        _FROZEN_TEXT[id(obj)] = (obj, text)
    return text


def _is_value(v: Any, omit: Any) -> bool:
    return v is omit or (type(v) is type(omit) and v == omit)


def canonical_json(payload: Any) -> str:
    """Canonical JSON-like text of a payload: the input of :func:`run_id`.

    Mapping keys are sorted (they must be ``str``), tuples are written as lists, floats by
    their ``repr`` (so ``0.1`` stays ``0.1``; ``nan`` and ``inf`` are written ``nan``/``inf``),
    numpy scalars and arrays as the Python numbers/lists they hold, dataclasses as the
    mapping of their fields (without a field at its ``hash_omit.HASH_OMIT`` value), enums by
    value, paths as strings.  No whitespace.

    Note that ``1`` and ``1.0`` differ: the spec loader returns floats for physical
    quantities, so a parameter always hashes the same way.
    """
    return _canon(payload)


def run_id(payload: Mapping[str, Any]) -> str:
    """Content hash identifying a run.

    Parameters
    ----------
    payload : Mapping
        Everything that determines the run's result: the resolved scenario (model,
        controller, gains, servo, disturbance, solver settings), the design point and the
        run's seed.  Nothing else (no timestamps, no host) so that the same run always gets
        the same id.

    Returns
    -------
    str
        First 16 hex digits (64 bits) of the SHA-256 of :func:`canonical_json`.  With
        ``n`` runs in a database the chance of any collision is about ``n**2 / 2**65``
        (3e-8 for a million runs).
    """
    if not isinstance(payload, Mapping):
        raise TypeError(f"run_id payload must be a mapping, got {type(payload).__name__}")
    return hashlib.sha256(canonical_json(payload).encode("utf-8")).hexdigest()[:16]


def spec_hash(text: str) -> str:
    """SHA-256 (64 hex digits) of a study specification's text.

    Line endings are normalised to ``\\n`` first, so that the same file checked out on
    Windows and on Linux has the same hash.
    """
    normalised = text.replace("\r\n", "\n").replace("\r", "\n")
    return hashlib.sha256(normalised.encode("utf-8")).hexdigest()


def is_valid_study_id(study_id: str) -> bool:
    """Whether ``study_id`` is a valid study id (what :func:`study_id_for` returns)."""
    return (
        isinstance(study_id, str)
        and 0 < len(study_id) <= STUDY_ID_MAX_LEN
        and _STUDY_ID_RE.match(study_id) is not None
    )


def check_study_id(study_id: str) -> str:
    """``study_id`` if it is valid (:func:`is_valid_study_id`).

    Raises
    ------
    StoreError
        Naming the rule, otherwise.
    """
    if not is_valid_study_id(study_id):
        raise StoreError(
            f"{study_id!r} is not a valid study id (lower-case letter first, then "
            "letters, digits, '-' or '_'; see drillctl.store.ids.study_id_for)"
        )
    return study_id


def study_id_for(name: str) -> str:
    """Filesystem-safe identifier of a study, derived from its name.

    Lower case ASCII letters, digits, ``-`` and ``_``; accents are stripped, every other run
    of characters becomes one ``-``.  A slug starting with a digit gets the prefix ``s-``
    (so Hive partition discovery keeps it a string).  A slug longer than
    :data:`STUDY_ID_MAX_LEN` is cut and suffixed with 8 hex digits of the name's hash, so
    that distinct long names stay distinct.

    Examples
    --------
    >>> study_id_for("QBPI delay sweep (Fig. 12)")
    'qbpi-delay-sweep-fig-12'
    >>> study_id_for("2024 baseline")
    's-2024-baseline'

    Raises
    ------
    SpecError
        If the name has no letter or digit.
    """
    if not isinstance(name, str):
        raise SpecError(f"study name must be a string, got {type(name).__name__}", key="name")
    ascii_name = unicodedata.normalize("NFKD", name).encode("ascii", "ignore").decode("ascii")
    slug = re.sub(r"[^a-z0-9_]+", "-", ascii_name.lower()).strip("-_")
    if not slug:
        raise SpecError(
            f"study name {name!r} has no letter or digit to make a study id from", key="name"
        )
    if slug[0].isdigit():
        slug = "s-" + slug
    if len(slug) > STUDY_ID_MAX_LEN:
        suffix = hashlib.sha256(name.encode("utf-8")).hexdigest()[:8]
        slug = slug[: STUDY_ID_MAX_LEN - 9].rstrip("-_") + "-" + suffix
    assert is_valid_study_id(slug), slug
    return slug
