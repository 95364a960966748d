"""A study is one spec: a changed study file is refused in an existing study, unless it
extends the design.

The study record keeps the spec hash and the *effective spec*: the study file as parsed TOML
with its ``--set`` overrides applied (``spec_effective``).  Sweeping a file into a study that
already has a record compares the two key by key (comments, blank lines and key order do not
count) and refuses any change that is not an **extension**, naming each changed key with its
old and new value and offering ``--fresh`` or a new ``study.name``.

An extension grows the design and keeps every stored run in it; it is, exactly:

* a ``[sweep]`` key given as a list whose new list holds every old value (values added, none
  removed or changed; the order may change), and/or
* ``montecarlo.samples`` raised with a method whose first samples do not depend on the
  sample count (:data:`drillctl.study.sampling.EXTENSIBLE`: ``random``, ``sobol``; ``lhs``
  and ``saltelli`` designs change every sample when the count changes, so they are not
  extended),

with every other key of the effective spec equal.  A stored run is identified by its content
(run id), so the runs of the old design are recognised in the extended one and only the new
points run.  A grid written as a table (``{start, stop, num}``) is extended by writing it as
a list.  Stored runs keep the design indices (``point_index``, ``grid_index``) they were run
with.

A ``--set`` on a key that ``[sweep]`` or ``[montecarlo]`` varies would be overwritten at every
design point: it is an error (:func:`check_overrides`).
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import SpecError
from .sampling import EXTENSIBLE

__all__ = ["Change", "check_overrides", "check_same_spec", "effective_spec",
           "not_extensions", "spec_changes"]

_ABSENT = "(absent)"


@dataclass(frozen=True)
class Change:
    """One dotted key whose value differs between the stored and the new spec."""

    key: str
    old: Any
    new: Any

    def __str__(self) -> str:
        def show(v: Any) -> str:
            return _ABSENT if v is _MISSING else json.dumps(v, ensure_ascii=False, default=str)

        return f"{self.key}: {show(self.old)} -> {show(self.new)}"


class _Missing:
    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return _ABSENT


_MISSING: Any = _Missing()


def _plain(obj: Any) -> Any:
    """JSON round trip: what the study record gives back (datetimes as text ...)."""
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def effective_spec(text: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The study file ``text`` as parsed TOML with dotted-key ``overrides`` set, as plain
    JSON data (what the study record stores as ``spec_effective``)."""
    from ..spec.source import apply_overrides  # the one place that applies --set

    raw = tomllib.loads(text)
    return _plain(apply_overrides(raw, dict(overrides or {})))


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def spec_changes(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[Change]:
    """Every dotted key whose value differs between two effective specs, sorted."""
    a, b = _flatten(old), _flatten(new)
    return [Change(k, a.get(k, _MISSING), b.get(k, _MISSING))
            for k in sorted(set(a) | set(b)) if a.get(k, _MISSING) != b.get(k, _MISSING)]


def _method(spec: Mapping[str, Any]) -> Any:
    mc = spec.get("montecarlo")
    return mc.get("method", "random") if isinstance(mc, Mapping) else None


def _is_extension(c: Change, old: Mapping[str, Any], new: Mapping[str, Any]) -> bool:
    if c.key.startswith("sweep.") and isinstance(c.old, list) and isinstance(c.new, list):
        return all(v in c.new for v in c.old)
    if c.key == "montecarlo.samples":
        return (type(c.old) is int and type(c.new) is int and c.new >= c.old
                and _method(old) == _method(new) and _method(new) in EXTENSIBLE)
    return False


def not_extensions(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[Change]:
    """The changes from ``old`` to ``new`` that do not extend the design (module
    docstring); empty when ``new`` is ``old`` or an extension of it."""
    return [c for c in spec_changes(old, new) if not _is_extension(c, old, new)]


def _stored_spec(record: Mapping[str, Any]) -> dict[str, Any] | None:
    eff = record.get("spec_effective")
    if isinstance(eff, Mapping):
        return dict(eff)
    text = record.get("spec_text")
    if not isinstance(text, str):
        return None
    try:  # a record of an older drillctl: its text and (stringified) overrides
        return effective_spec(text, record.get("overrides") or {})
    except (tomllib.TOMLDecodeError, SpecError, TypeError, ValueError):
        return None


def check_same_spec(record: Mapping[str, Any], study_id: str, db_root: str,
                    text: str, overrides: Mapping[str, Any], file: str) -> dict[str, Any]:
    """Refuse a spec that is not the stored one nor an extension of it; returns the new
    effective spec (to store in the record).

    Parameters
    ----------
    record : mapping
        The study's stored record (``spec_effective``, or ``spec_text`` and ``overrides``).
    study_id, db_root : str
        For the message.
    text, overrides, file
        The new study file's text, its ``--set`` overrides and its name.

    Raises
    ------
    SpecError
        Naming every changed key with its old and new value, and the ways out.
    """
    new = effective_spec(text, overrides)
    old = _stored_spec(record)
    if old is None:
        return new
    if not record.get("spec_effective"):  # older record: its overrides were text
        from ..store.records import override_texts  # (pyarrow: not for validate)

        new_cmp = effective_spec(text, override_texts(overrides))
    else:
        new_cmp = new
    changes = not_extensions(old, new_cmp)
    if changes:
        shown = "; ".join(map(str, changes[:8]))
        more = f"; and {len(changes) - 8} more" if len(changes) > 8 else ""
        raise SpecError(
            f"study {study_id!r} in database {db_root} holds the runs of another spec "
            f"(spec hash {str(record.get('spec_hash', '?'))[:12]}): {shown}{more}. "
            "A study is one spec: run with --fresh to replace its stored runs, or give the "
            "changed study its own study.name. (A study may grow: add values to a [sweep] "
            "list or raise montecarlo.samples of a random or sobol design, all else equal.)",
            file=file, key="study.name")
    return new


def check_overrides(overrides: Mapping[str, Any], varied: set[str]) -> None:
    """A ``--set`` on a key the design varies is an error (it would be overwritten at every
    design point).

    Raises
    ------
    SpecError
        Naming the key and the section that varies it.
    """
    for key in overrides:
        if key in varied:
            raise SpecError(
                f"{key} is varied by the study's [sweep]/[montecarlo]: a --set on it would be "
                f"overwritten at every design point; change the design instead (e.g. --set "
                f"\"sweep.{key}=[...]\") or drop the --set", file="--set", key=key)
