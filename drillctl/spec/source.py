"""Reading a scenario file: its text and lines, ``--set`` overrides, and errors that locate a key.

:class:`Source` finds the line of a dotted key, :func:`read_toml` reads a file,
:func:`parse_set_options` and :func:`apply_overrides` put ``--set section.key=VALUE`` into the
raw TOML before validation (so overrides are checked as the file is), and :class:`Context`
makes every :class:`~drillctl.errors.SpecError` name the file (or ``--set``), line and key.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SpecError
from .fields import Field, convert


@dataclass(frozen=True)
class Source:
    """A file's text and name, to locate keys for error messages."""

    name: str
    text: str

    def line_of(self, dotted: str) -> int | None:
        """Best-effort 1-based line of a dotted key in the TOML text (``name[i].key``: a
        key of the i-th table of an array of tables ``[[name]]``)."""
        m = re.fullmatch(r"([A-Za-z0-9_]+)\[(\d+)\](?:\.(.+))?", dotted)
        if m:
            return self._entry_line(m.group(1), int(m.group(2)), m.group(3))
        parts = dotted.split(".")
        lines = self.text.splitlines()
        leaf = re.escape(parts[-1])
        section = None
        for i, line in enumerate(lines, 1):
            stripped = line.strip()
            m = re.match(r"^\[+\s*([^\]]+?)\s*\]+", stripped)
            if m:
                section = m.group(1)
                if section == dotted:
                    return i
                continue
            m = re.match(r"^([A-Za-z0-9_.\"' -]+?)\s*=", stripped)
            if not m:
                continue
            key = m.group(1).replace('"', "").replace("'", "").replace(" ", "")
            full = f"{section}.{key}" if section else key
            if full == dotted or (re.fullmatch(leaf, key) and section == ".".join(parts[:-1])):
                return i
        return None


    def entry_span(self, name: str, index: int) -> tuple[int, int] | None:
        """(first, last) 1-based lines of the ``index``-th table of ``[[name]]`` (its header
        to the line before the next table that is not one of its sub-tables), or None."""
        lines = self.text.splitlines()
        count, first = -1, None
        for i, line in enumerate(lines, 1):
            m = re.match(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]", line)
            if not m:
                continue
            head = m.group(2)
            if first is not None and not head.startswith(name + "."):
                return first, i - 1
            if m.group(1) == "[[" and head == name:
                count += 1
                if count == index:
                    first = i
        return (first, len(lines)) if first is not None else None

    def _entry_line(self, name: str, index: int, rest: str | None) -> int | None:
        span = self.entry_span(name, index)
        if span is None:
            return None
        first, last = span
        if rest is None:
            return first
        parts = rest.split(".")
        lines = self.text.splitlines()
        section = name
        found = None
        for i in range(first, last + 1):
            stripped = lines[i - 1].split("#", 1)[0].strip()
            m = re.match(r"^\[+\s*([^\]]+?)\s*\]+", stripped)
            if m:
                section = m.group(1)
                if section == f"{name}.{rest}":
                    return i
                continue
            m = re.match(r"^([A-Za-z0-9_]+)\s*=", stripped)
            if not m:
                continue
            sub = section[len(name) + 1:].split(".") if section != name else []
            path = sub + [m.group(1)]
            if path == parts:
                return i
            if found is None and path == parts[:len(path)]:
                found = i  # an inline table or list holding the key
        return found or first


def read_toml(path: str | Path) -> tuple[dict, Source]:
    """Read a TOML file; syntax errors become :class:`SpecError` with the line."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError("no such file", file=str(p)) from None
    except OSError as exc:
        raise SpecError(f"cannot read file ({exc.strerror})", file=str(p)) from None
    return parse_toml(text, str(p))


def parse_toml(text: str, name: str) -> tuple[dict, Source]:
    """Parse the TOML ``text`` of a file called ``name`` (a study record's spec text);
    syntax errors become :class:`SpecError` with the line."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise SpecError(
            f"not valid TOML: {exc}", file=name, line=int(m.group(1)) if m else None
        ) from None
    return raw, Source(name, text)


def parse_set_value(text: str) -> Any:
    """Read a ``--set`` VALUE as a TOML value, or as a string when it isn't one."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def apply_overrides(raw: dict, overrides: Mapping[str, Any]) -> dict:
    """Return ``raw`` with dotted-key overrides set (values already parsed).

    ``raw`` itself is not modified: the tables on the path of each override are copied, the
    others are shared with ``raw`` (a study applies every design point to the same file).
    """
    out = dict(raw)
    copied: set[tuple[str, ...]] = set()
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if len(parts) < 2 or not all(parts):
            raise SpecError(
                "expected section.key=VALUE, e.g. --set \"tool.rop=150 ft/hr\"",
                file="--set",
                key=dotted,
            )
        node = out
        for depth, part in enumerate(parts[:-1], start=1):
            nxt = node.get(part, {})
            if not isinstance(nxt, dict):
                raise SpecError(f"{part!r} is a value, not a section", file="--set", key=dotted)
            path = tuple(parts[:depth])
            if path not in copied:  # copy-on-write: raw's own tables stay as they are
                nxt = node[part] = dict(nxt)
                copied.add(path)
            node = nxt
        node[parts[-1]] = value
    return out


def parse_set_options(items: list[str] | None) -> dict[str, Any]:
    """Parse ``--set`` strings ``section.key=VALUE`` into a dict of dotted keys."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SpecError(
                f"expected section.key=VALUE, got {item!r}", file="--set", key=item.strip()
            )
        key, value = item.split("=", 1)
        out[key.strip()] = parse_set_value(value)
    return out


class Context:
    """Carries the source for error messages and reads typed values from a section."""

    def __init__(self, source: Source, overridden: set[str]):
        self.source = source
        self.overridden = overridden

    def error(self, key: str, message: str) -> SpecError:
        # a key, or a section that exists only because --set created it
        line = self.source.line_of(key)
        if key in self.overridden or (
            line is None and any(o.startswith(key + ".") for o in self.overridden)
        ):
            return SpecError(message, file="--set", key=key)
        parent = key
        while line is None and "." in parent:  # a key the file lacks: its table's line
            parent = parent.rsplit(".", 1)[0]
            line = self.source.line_of(parent)
        return SpecError(message, file=self.source.name, key=key, line=line)

    def value(self, key: str, raw: Any, f: Field) -> Any:
        try:
            return convert(raw, f)
        except SpecError as exc:
            raise self.error(key, exc.message) from None


def unknown_error(ctx: Context, key: str, valid: list[str], what: str) -> SpecError:
    """The error for an unknown section or key, with the closest valid name and the list."""
    leaf = key.rsplit(".", 1)[-1]
    hint = difflib.get_close_matches(leaf, valid, n=1, cutoff=0.5)
    did = f"; did you mean {hint[0]!r}?" if hint else ""
    return ctx.error(key, f"unknown {what}{did} (valid: {', '.join(valid)})")

