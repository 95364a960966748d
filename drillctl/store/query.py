"""``--where`` expressions over the runs table: dotted column names as they are, and
dotted scenario keys pointed to the schema column that stores them.

Design-parameter columns are named by their dotted TOML key (``tool.rop``), which
:meth:`pandas.DataFrame.query` would read as an attribute access.  :func:`quote_columns`
backquotes every known column name that contains a dot, outside string literals and
existing backquotes, so that ``"tool.rop > 100 and controller.kind == 'qbpi'"`` works as
written (and `` `tool.rop` > 100 `` still does).
"""

from __future__ import annotations

import re
from collections.abc import Iterable

#: String literals and backquoted names: left as they are.
_LITERAL = re.compile(r"""('(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*"|`[^`]*`)""")


def quote_columns(expr: str, columns: Iterable[str]) -> str:
    """``expr`` with every dotted column of ``columns`` backquoted (pandas query syntax).

    A name is replaced only as a whole: not inside a longer identifier or dotted name, not
    inside a string literal or an existing backquote.
    """
    dotted = sorted({c for c in columns if "." in c}, key=len, reverse=True)
    if not dotted or not expr:
        return expr
    names = "|".join(re.escape(c) for c in dotted)
    name = re.compile(rf"(?<![\w.`])({names})(?![\w`])")
    parts = _LITERAL.split(expr)
    # split with one capturing group: odd indices are the literals
    return "".join(p if i % 2 else name.sub(r"`\1`", p) for i, p in enumerate(parts))


def stored_as(expr: str) -> str:
    """What a ``--where`` expression names by a dotted scenario key (``tool.rop``): the
    schema column that stores it, with its unit (``"tool.rop is stored as rop_ft_per_hr
    [ft/hr]"``); "" when it names none.  Outside string literals and backquotes."""
    from ..schema import KEY_COLUMNS

    found = []
    for i, part in enumerate(_LITERAL.split(expr or "")):
        if i % 2:
            continue
        for key in re.findall(r"(?<![\w.`])([A-Za-z_]\w*(?:\.\w+)+)", part):
            cols = KEY_COLUMNS.get(key)
            if cols and key not in found:
                found.append(key)
    return "; ".join(f"{k} is stored as " + " or ".join(f"{c.name} [{c.unit or '-'}]"
                                                       for c in KEY_COLUMNS[k])
                     for k in found)
