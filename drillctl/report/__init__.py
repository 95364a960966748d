"""Reports built from the run database alone.

The study report (:func:`build_report`, :mod:`drillctl.report.study`): one
:class:`ReportContext` per study (:mod:`drillctl.report.context`) handed to the section
builders registered in :data:`SECTIONS` (:mod:`drillctl.report.registry`), the words in
:mod:`drillctl.report.text`, the statistics in :mod:`drillctl.analysis`.  The paper
reproduction report (:mod:`drillctl.report.reproduction`); the page helpers
(:mod:`drillctl.report.html`: :class:`Section`, :class:`Table`, :class:`Plot`,
:func:`render_page`) are reusable by other reports.
"""

from .context import ReportContext, open_context
from .definition import StudyDefinition, read_definition, with_design_columns
from .html import Plot, Section, Table, render_page
from .registry import SECTIONS, build_sections
from .study import ReportPaths, build_report

__all__ = [
    "SECTIONS",
    "Plot",
    "ReportContext",
    "ReportPaths",
    "Section",
    "StudyDefinition",
    "Table",
    "build_report",
    "build_sections",
    "open_context",
    "read_definition",
    "with_design_columns",
    "render_page",
]
