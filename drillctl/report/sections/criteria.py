"""Acceptance: which runs meet the study's ``[criteria]`` (none are defined yet).

The place where a study's acceptance criteria (the largest distance to the plan, the largest
DLS, a settling time ...) will be judged run by run, with the share accepted per controller
and design point.  A study has no ``[criteria]`` today (:attr:`ReportContext.criteria` is
None), so the section is not shown.
"""

from __future__ import annotations

from ..context import ReportContext
from ..html import Section

__all__ = ["criteria_section"]


def criteria_section(ctx: ReportContext) -> Section | None:
    """None until studies carry acceptance criteria."""
    if ctx.criteria is None:
        return None
    raise NotImplementedError("acceptance criteria are not part of a study yet")
