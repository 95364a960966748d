"""What a report leaves behind: the paths of its files (a study's report,
:func:`drillctl.report.study.build_report`, and a tuning's,
:func:`drillctl.report.tuning.build_tuning_report`), in a module of its own so that both
builders name it without importing each other."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["ReportPaths"]


@dataclass(frozen=True)
class ReportPaths:
    """Files written by :func:`build_report`.

    Attributes
    ----------
    html, markdown, csv : Path
        ``report.html``, ``summary.md``, ``metrics.csv``.
    n_figures : int
        Figures embedded in the HTML page.
    figures : tuple of Path
        The PNG files of the figures (an SVG beside each).
    sections : tuple of str
        The anchors of the sections on the page, in order.
    """

    html: Path
    markdown: Path
    csv: Path
    n_figures: int
    figures: tuple = ()
    sections: tuple = ()
