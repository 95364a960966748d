"""The study file with a tuning's chosen values: ``drillctl tune --out TUNED.toml``.

The file's own text is kept (comments, order, the ``[tune]`` section) and only the tuned
and tied keys' values are replaced, each by the candidate's TOML value at full precision
(``repr`` of the float, the unit as the ``[tune.params]`` bounds give it), so the units
layer reads back exactly the values the tuning evaluated and ``drillctl sweep TUNED.toml``
runs exactly the tuned candidate.  ``--set`` overrides of the tuning are written in too.
The study is renamed ``<name>-tuned`` so that it does not collide with the original study
in a run database.  The new text is checked by parsing it: every key must hold what was
meant and nothing else may have changed, otherwise nothing is written.
"""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import DrillctlError
from ..spec.source import apply_overrides
from ..store.parquet import atomic_write_bytes
from ..study.plan import Study

__all__ = ["TUNED_SUFFIX", "tuned_text", "write_tuned"]

#: Appended to the study name of a tuned file.
TUNED_SUFFIX = "-tuned"
_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\"' -]+?)\s*\]\s*(#.*)?$")


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    raise TypeError(f"no TOML form for {value!r}")


def _value_end(rest: str) -> tuple[str, str]:
    """Split the text after ``key =`` into (value, trailing comment)."""
    for i in [k for k, ch in enumerate(rest) if ch == "#"] + [len(rest)]:
        try:
            tomllib.loads(f"v = {rest[:i]}")
        except tomllib.TOMLDecodeError:
            continue
        return rest[:i].rstrip(), rest[i:]
    return rest, ""


def _set(lines: list[str], dotted: str, value: Any, note: str) -> None:
    """Set ``dotted`` in the TOML ``lines`` (a scalar key of a ``[section]``), in place."""
    section, leaf = dotted.rsplit(".", 1)
    text = f"{leaf} = {_toml(value)}"
    start = end = None
    for i, line in enumerate(lines):
        m = _HEADER.match(line)
        if m:
            if start is not None:
                end = i
                break
            if m[1].replace('"', "").replace(" ", "") == section:
                start = i
    if start is None:
        lines.extend(["", f"[{section}]", f"{text}  # {note}"])
        return
    end = len(lines) if end is None else end
    key = re.compile(rf"^(\s*){re.escape(leaf)}\s*=(.*)$")
    for i in range(start + 1, end):
        m = key.match(lines[i])
        if m:
            old, comment = _value_end(m[2])
            lines[i] = f"{m[1]}{text}  # {note} (was {old.strip()})" + (
                f" {comment}" if comment else "")
            return
    lines.insert(start + 1, f"{text}  # {note}")


def tuned_text(study: Study, values: Mapping[str, Any], header: str) -> str:
    """The study's file text with ``values`` (dotted key -> TOML value) written in, its
    ``--set`` overrides too, renamed ``<name>-tuned``; ``header`` is put on top as a
    comment.

    Raises
    ------
    DrillctlError
        When the text cannot be changed so that it reads back as meant.
    """
    raw = tomllib.loads(study.text)
    wanted = {**study.overrides, **values, "study.name": study.name + TUNED_SUFFIX}
    lines = study.text.splitlines()
    for key, value in wanted.items():
        _set(lines, key, value, "tuned" if key in values else
             "renamed" if key == "study.name" else "--set of the tuning")
    text = "\n".join([f"# {h}" for h in header.splitlines()] + lines) + "\n"
    try:
        back = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DrillctlError(f"cannot write the tuned values into {study.file}'s text: "
                            f"{exc}") from None
    if back != apply_overrides(raw, wanted):
        raise DrillctlError(f"cannot write the tuned values into {study.file}'s text (a key "
                            "written as a dotted key or an inline table elsewhere?); write "
                            "them by hand: " + ", ".join(f"{k} = {_toml(v)}"
                                                         for k, v in values.items()))
    return text


def write_tuned(path: str | Path, text: str) -> Path:
    """Write the tuned study file atomically; returns its path."""
    path = Path(path)
    atomic_write_bytes(text.encode("utf-8"), path)
    return path
