"""Where the well is: survey error, target zone, separation from offset wells, and the
uncertainty along the well (the data of :mod:`drillctl.report.positions`, the figures of
:mod:`drillctl.report.positions_figures`)."""

from __future__ import annotations

from ...schema import POSITIONS
from ..context import ReportContext
from ..html import Section
from ..positions import position_plots, position_tables

__all__ = ["positions_section"]


def positions_section(ctx: ReportContext) -> Section | None:
    """The section, or None for a study whose runs have no survey stations, target zone or
    offset wells."""
    runs = ctx.runs(["run_id", "controller", "status", *(c.name for c in POSITIONS)])
    found = position_tables(runs)
    if found is None:
        return None
    tables, paras = found
    plots, words = position_plots(ctx)
    return Section("Where the well is", paragraphs=paras + ((words,) if words else ()),
                   tables=tuple(tables), figures=tuple(plots))
