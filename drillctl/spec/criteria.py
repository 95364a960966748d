"""The ``[criteria]`` section of a study: acceptance criteria of its runs.

Each key names a criterion of :data:`drillctl.acceptance.CRITERIA` and gives its bound with
its unit (a bare number for a dimensionless one: the gain margin, the saturated share); the
bound is converted once, here, to the unit of the runs columns it is compared with.  An
unknown criterion, a bound of the wrong kind, or a well-path criterion in a study without a
``[plan]`` is a :class:`~drillctl.errors.SpecError` naming the file, line and key.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping

from .. import schema
from ..acceptance import CRITERIA, Criterion
from ..errors import SpecError
from ..units import KINDS, parse_quantity, unit_factor
from .source import Source

__all__ = ["parse_criteria"]


def parse_criteria(raw: Mapping, source: Source) -> tuple[Criterion, ...]:
    """Validate ``[criteria]`` of a parsed study file (none: an empty tuple)."""
    body = raw.get("criteria")
    if body is None:
        return ()

    def err(key: str, msg: str) -> SpecError:
        return SpecError(msg, file=source.name, key=key, line=source.line_of(key))

    if not isinstance(body, Mapping):
        raise err("criteria", "expected a [criteria] table, e.g. max_plan_distance = \"10 ft\"")
    out = []
    for name, value in body.items():
        key = f"criteria.{name}"
        kind = CRITERIA.get(name)
        if kind is None:
            hint = difflib.get_close_matches(name, list(CRITERIA), n=1, cutoff=0.6)
            did = f"; did you mean {hint[0]!r}?" if hint else ""
            raise err(key, f"unknown criterion{did} (valid: {', '.join(CRITERIA)})")
        if kind.needs_plan and "plan" not in raw:
            raise err(key, f"{name} is a well-path metric: it needs a [plan]")
        out.append(_criterion(name, value, kind, key, err))
    return tuple(out)


def _criterion(name: str, value: object, kind, key: str, err) -> Criterion:
    if "float" in kind.columns:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            raise err(key, f"expected a number ({name} is dimensionless), got {value!r}")
        return Criterion(name, kind.columns["float"], kind.sense, float(value), repr(value))
    problems = []
    for k, columns in kind.columns.items():
        try:
            internal = parse_quantity(value, k)
        except SpecError as exc:
            problems.append(exc.message)
            continue
        factor = unit_factor(KINDS[k][0], schema.column(columns[0]).unit)
        return Criterion(name, columns, kind.sense, internal * factor, str(value))
    if len(kind.columns) > 1:
        examples = " or ".join(f'"{KINDS[k][1]}"' for k in kind.columns)
        raise err(key, f"expected a {' or a '.join(kind.columns)} with its unit, e.g. "
                       f"{examples}; got {value!r}")
    raise err(key, problems[0])
