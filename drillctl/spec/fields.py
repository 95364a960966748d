"""The contract of a scenario file: its sections, keys, kinds, units and help (:data:`SCHEMA`),
read from the declarations of :mod:`drillctl.parameters`.

:func:`convert` turns one raw TOML value into its field's typed value (units through
:mod:`drillctl.units`), :func:`kind_of` and :func:`field_unit` tell the design layer what a
dotted key holds.  Errors here carry no file or key; :class:`drillctl.spec.source.Context`
adds them.
"""

from __future__ import annotations

import difflib
import math
from typing import Any

from .. import parameters as P
from ..errors import SpecError
from ..parameters import Field
from ..units import parse_quantity

__all__ = ["Field", "SCHEMA", "STUDY_SECTIONS", "SUB_FIELDS", "WELL_SECTIONS", "convert",
           "field_unit", "kind_of"]

#: Section -> key -> its :class:`~drillctl.parameters.Param` (kind, unit, choices, help):
#: the declarations of :data:`drillctl.parameters.PARAMS` by section, the well paths aside
#: (:data:`WELL_SECTIONS`: their stations and tie-in are read by :mod:`drillctl.wellpath`).
SCHEMA: dict[str, dict[str, P.Param]] = {
    name: P.section(name) for name in dict.fromkeys(p.section for p in P.PARAMS.values())
    if name not in ("plan", "offset_wells")
}
#: Sections that are well paths: ``[plan]`` (:mod:`drillctl.wellpath.plan`) and the array
#: of tables ``[[offset_wells]]`` (:mod:`drillctl.wellpath.offset_wells`).
WELL_SECTIONS = ("plan", "offset_wells")

#: Sections that belong to a study (design, storage, stability, criteria, tuning): the design
#: is checked by :mod:`drillctl.study.design`, ``[storage]`` and ``[stability]`` by
#: :mod:`drillctl.spec.study`, ``[criteria]`` by :mod:`drillctl.spec.criteria`, ``[tune]`` by
#: :mod:`drillctl.tune.problem`.
STUDY_SECTIONS = ("sweep", "montecarlo", "storage", "stability", "criteria", "tune")

#: The keys of the tables inside a key: ROP schedule segments, formation steps, random formation.
SUB_FIELDS = {key: P.entries(key) for key, p in P.PARAMS.items()
              if p.entries or p.kind == "table"}


def convert(raw: Any, f: Field) -> Any:
    """Convert one raw TOML value according to its field (no file/key in errors)."""
    if f.kind == "float":
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise SpecError(f"expected a number ({f.help}), got {raw!r}")
        if not math.isfinite(raw):
            raise SpecError(f"expected a finite number, got {raw!r}")
        return float(raw)
    if f.kind == "int":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise SpecError(f"expected an integer ({f.help}), got {raw!r}")
        return int(raw)
    if f.kind == "bool":
        if not isinstance(raw, bool):
            raise SpecError(f"expected true or false, got {raw!r}")
        return raw
    if f.kind == "str":
        if not isinstance(raw, str):
            raise SpecError(f"expected a string ({f.help}), got {raw!r}")
        return raw
    if f.kind == "enum":
        if raw not in f.choices:
            hint = difflib.get_close_matches(str(raw), f.choices, n=1)
            did = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SpecError(
                f"expected one of {', '.join(map(repr, f.choices))}, got {raw!r}{did}"
            )
        return raw
    return parse_quantity(raw, f.kind, f.unit)


def kind_of(dotted: str) -> str:
    """Kind of a scenario key, for design parameters (``"tool.rop"`` -> ``"speed"``).

    Raises
    ------
    SpecError
        For an unknown key (with the closest valid one), or a key that cannot be swept.
    """
    p = P.PARAMS.get(dotted)
    if p is not None and (p.section in SCHEMA or p.section == "plan"):
        if p.section == "study" and not p.design:  # names the study, or seeds all runs
            raise SpecError(f"{dotted} belongs to the study as a whole and cannot be swept or "
                            "sampled (each run's seed derives from study.seed)")
        if p.kind in ("list", "table"):
            raise SpecError(f"{dotted} is a {p.kind} and cannot be swept or sampled")
        if p.design:
            return "str" if p.kind == "enum" else p.kind
    valid = [k for k, q in P.PARAMS.items() if q.design]
    hint = difflib.get_close_matches(dotted, valid, n=1, cutoff=0.6)
    did = f"; did you mean {hint[0]!r}?" if hint else ""
    raise SpecError(f"unknown scenario key{did}")


def field_unit(dotted: str) -> str | None:
    """Unit a key's magnitude is kept in by the scenario (its declaration's), or None."""
    p = P.PARAMS.get(dotted)
    return None if p is None else p.unit
