"""The sections of a study report, in page order: name -> builder, one signature.

Like :data:`drillctl.kernels.registry.KERNELS`, a plain dict: each builder takes the
study's :class:`~drillctl.report.context.ReportContext` and returns a
:class:`~drillctl.report.html.Section`, or None when the study does not ask that question;
the name is the section's anchor on the page (``report.html#sweep``) and in the figure file
names (``fig-03-sweep.png``).  A new section is one builder and one line here.

The page reads as an answer: what the study asks and its headline figures first, then each
question in turn (the swept keys, the metrics, the responses, the well path ...), the
record of how it was run last.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from .context import ReportContext
from .domains import domain_section
from .html import Section
from .sections.convergence import convergence_section
from .sections.criteria import criteria_section
from .sections.guidance import guidance_section
from .sections.metrics import metrics_section
from .sections.montecarlo import montecarlo_section
from .sections.overview import (
    constants_section,
    incomplete_section,
    parameter_section,
    provenance_section,
    status_section,
    summary_section,
)
from .sections.positions import positions_section
from .sections.responses import responses_section
from .sections.stability import stability_section
from .sections.sweep import sweep_section
from .sections.wellpath import wellpath_section
from .tuning import study_tuning_section

__all__ = ["SECTIONS", "SectionBuilder", "build_sections"]

SectionBuilder = Callable[[ReportContext], Section | None]

SECTIONS: dict[str, SectionBuilder] = {
    "incomplete": incomplete_section,
    "summary": summary_section,
    "acceptance": criteria_section,
    "parameters": parameter_section,
    "status": status_section,
    "sweep": sweep_section,
    "wellpath": wellpath_section,
    "positions": positions_section,
    "guidance": guidance_section,
    "responses": responses_section,
    "domains": domain_section,
    "metrics": metrics_section,
    "constants": constants_section,
    "convergence": convergence_section,
    "montecarlo": montecarlo_section,
    "stability": stability_section,
    "tuning": study_tuning_section,
    "provenance": provenance_section,
}


def build_sections(ctx: ReportContext, names=None) -> list[Section]:
    """The sections the study asks for, in :data:`SECTIONS` order (or ``names``' order),
    each with its registry name as anchor.

    Raises
    ------
    KeyError
        For a name that is not a section, naming the known ones.
    """
    names = list(SECTIONS) if names is None else list(names)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise KeyError(f"unknown report section(s) {', '.join(unknown)}; expected one of "
                       f"{', '.join(SECTIONS)}")
    out = []
    for name in names:
        section = SECTIONS[name](ctx)
        if section is not None:
            out.append(dataclasses.replace(section, anchor=name))
    return out
