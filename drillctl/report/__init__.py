"""Reports built from the run database alone.

The study report (:func:`build_report`, :mod:`drillctl.report.study`) and the paper
reproduction report (:mod:`drillctl.report.reproduction`); the page helpers
(:mod:`drillctl.report.html`: :class:`Section`, :class:`Table`, :class:`Plot`,
:func:`render_page`) are reusable by other reports.
"""

from .definition import StudyDefinition, read_definition, with_design_columns
from .html import Plot, Section, Table, render_page
from .study import ReportPaths, build_report

__all__ = [
    "Plot",
    "ReportPaths",
    "Section",
    "StudyDefinition",
    "Table",
    "build_report",
    "read_definition",
    "with_design_columns",
    "render_page",
]
