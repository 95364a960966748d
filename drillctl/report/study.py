"""The study report, built from the run database alone.

:func:`build_report` opens the study's :class:`~drillctl.report.context.ReportContext`,
hands it to the section builders of :data:`drillctl.report.registry.SECTIONS` and writes
into ``out_dir``:

``report.html``
    Self-contained page (figures embedded as base64 PNG): what the study asks and its
    headline metrics per controller, the defaults it ran, then one section per question:
    the swept keys (maps or lines of the headline metrics, tables per swept value), the
    well path (plan vs drilled, offsets from the plan, DLS), the responses, the metrics
    that vary (percentiles) and those that do not (constants), convergence, Monte Carlo
    distributions, rank correlations and Sobol' indices, the stability table, the study's
    tuning when ``drillctl tune`` stored one (:mod:`drillctl.report.tuning`), the record.
``fig-NN-<section>.png`` / ``.svg``
    Every figure of the page as files.
``summary.md``
    The same sections' text and tables in Markdown, with the PNG figures linked.
``metrics.csv``
    The runs table as :meth:`~drillctl.store.db.RunDatabase.read_runs` returns it, with the
    design keys in the study's unit, written one runs part at a time
    (:meth:`~drillctl.report.runs_columns.StudyRuns.write_csv`).

Angles are shown in degrees throughout the page (the database stores radians); metric and
parameter names read as words (:mod:`drillctl.report.labels`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ..store.db import RunDatabase
from ..store.tunings import has_tuning
from .context import open_context
from .html import Plot, render_markdown, render_page, write_figures
from .paths import ReportPaths
from .registry import build_sections

__all__ = ["ReportPaths", "build_report"]


def build_report(db: RunDatabase, study_id: str, out_dir: Path) -> ReportPaths:
    """Write the report of one study (``report.html``, ``summary.md``, ``metrics.csv`` and
    the figures as ``fig-*.png`` / ``fig-*.svg``).

    Parameters
    ----------
    db : RunDatabase
    study_id : str
    out_dir : Path
        Created if missing; the files are overwritten.

    Returns
    -------
    ReportPaths

    Raises
    ------
    StoreError
        Unknown study, a study without a record (and without a tuning: a study that was
        tuned but never swept gets the tuning's report, :mod:`drillctl.report.tuning`), or
        one holding runs beyond its plan.
    """
    out_dir = Path(out_dir)
    if not db.has_study_record(study_id) and has_tuning(db.root, study_id):
        from .tuning import build_tuning_report

        return build_tuning_report(db.root, study_id, out_dir)  # tuned, never swept
    ctx = open_context(db, study_id)
    sections = build_sections(ctx)
    title = f"Study report: {ctx.record.get('name', study_id)}"
    subtitle = f"study id {study_id} — database {db.root}"
    files = write_figures(sections, out_dir)
    page = render_page(title, sections, subtitle=subtitle, figure_files=files)
    md_sections = [dataclasses.replace(s, preformatted=()) if s.anchor == "provenance" else s
                   for s in sections]
    md = render_markdown(title, md_sections, subtitle=subtitle, figure_files=files)
    paths = ReportPaths(out_dir / "report.html", out_dir / "summary.md",
                        out_dir / "metrics.csv", len(files),
                        tuple(out_dir / f.png_name for f in files.values()),
                        tuple(s.anchor for s in sections))
    paths.html.write_text(page, encoding="utf-8")
    paths.markdown.write_text(md, encoding="utf-8")
    ctx.write_csv(paths.csv)
    for s in sections:
        for p in s.figures:
            (p.figure if isinstance(p, Plot) else p).clear()
    return paths
