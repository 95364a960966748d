"""The paper reproduction report: claims C1-C6 (docs/paper.md, section 5), verdicts, figures.

:func:`build_reproduction_report` reads what ``drillctl reproduce`` stored in the run database
(:func:`drillctl.reproduce.read_paper_data`: the paper studies' runs and time series, the
analytic checks in the stability dataset), takes the claims of :mod:`drillctl.claims` from
it and writes into ``out_dir``

``reproduction.html``
    Self-contained page: an opening summary table (claim, the paper's statement, verdict
    under physical units, verdict under the per-a reading, one measured figure), then one
    section per claim with the paper's statement, the criterion, what drillctl measured (the
    claim's ``measured`` dict as a table, one column per reading), the verdicts, the notes
    and the figure(s).
``reproduction.md``
    The same text and tables in Markdown, the figures linked.
``fig-NN-<claim>.png`` / ``.svg``
    Every figure of the page as files.

The two readings of the attitude gains are those of :mod:`drillctl.claims`: ``physical``
(Tables 3/4 literally, a = V_rop K_dls) and ``per-a`` (gains per unit of plant gain, the
normalisation under which the paper's figures hold; docs/paper.md, "The units finding").
The verdicts are the claims' ``holds`` flags, never recomputed here; a claim measured under
one reading only (C1 open loop, C5 servo) says so in the other
column.

The figures (:mod:`drillctl.report.reproduction_figures`) draw the same stored data; nothing
here simulates.  The verdict texts, the tables of measured values and the one-line headlines are
in :mod:`drillctl.report.reproduction_verdicts`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from .html import Plot, Section, Table, render_markdown, render_page, write_figures
from .reproduction_figures import claim_figures
from .reproduction_verdicts import READING_TITLES, headline, measured_tables, verdict_text

__all__ = ["ReproductionPaths", "build_reproduction_report"]


@dataclass(frozen=True)
class ReproductionPaths:
    """Files written by :func:`build_reproduction_report`.

    Attributes
    ----------
    html, markdown : Path
        ``reproduction.html``, ``reproduction.md``.
    n_figures : int
        Figures embedded in the HTML page.
    verdicts : list of dict
        One row per claim, as in the summary table: ``claim``, ``statement``,
        ``physical``, ``per-a`` (verdict texts), ``measured`` (one line).
    """

    html: Path
    markdown: Path
    n_figures: int
    verdicts: list


# ----------------------------------------------------------------------------- sections

#: Where in the paper each claim is made (the section heading).
CLAIM_SOURCES = {"C1": "Fig 3", "C2": "Figs 12-13", "C3": "Figs 14-16", "C4": "Figs 18-19",
                 "C5": "Tables 1-2", "C6": "eq 71"}


def _readable(summary: str) -> str:
    return summary.replace("settles in None / None min", "never settles").replace("None",
                                                                                  "never")


def _claim_section(claim, data) -> Section:
    readings = [r.reading for r in claim.readings]
    verdicts = "; ".join(f"under {READING_TITLES[r]}: {verdict_text(claim, r)}"
                         for r in ("physical", "per-a"))
    paras = [f"The paper: {claim.statement}",
             f"Criterion: {claim.criterion}.",
             f"Verdict {verdicts}."]
    # claims.py prints a missing settling time as "None"; a reader gets "never"
    paras += [f"{READING_TITLES[r.reading].capitalize()}: {_readable(r.summary)}."
              for r in claim.readings]
    paras += [f"Note: {n}" for n in claim.notes]
    leaves, pivots = measured_tables(claim)
    tables: list[Table] = [Table(leaves, caption="What drillctl measured "
                                                 f"({', '.join(readings)})",
                                 table_id=f"measured-{claim.id.lower()}")]
    tables += [Table(frame, caption=f"What drillctl measured: {cap}",
                     table_id=f"measured-{claim.id.lower()}-cases-{i}")
               for i, (cap, frame) in enumerate(pivots)]
    figs, extra = claim_figures(claim, data)
    tables += extra
    title = CLAIM_SOURCES.get(claim.id, "")
    return Section(f"{claim.id} ({title})" if title else claim.id, paragraphs=tuple(paras),
                   tables=tuple(tables), figures=tuple(figs), anchor=claim.id.lower(),
                   figures_first=True)


def _summary_rows(claims: Sequence) -> list[dict]:
    return [{"claim": c.id, "paper's statement": c.statement,
             "physical units": verdict_text(c, "physical"),
             "per-a reading": verdict_text(c, "per-a"),
             "measured": headline(c)} for c in claims]


_INTRO = (
    "drillctl reproduces the claims C1-C6 of Inyang & Whidborne's QBPI paper with physical "
    "units throughout. Tables 3 and 4 give gains whose figures are not what these values "
    "produce under consistent units (docs/paper.md, 'The units finding'), so every closed-loop "
    "claim is measured under two readings of the attitude gains:",
    "physical units: Tables 3/4 literally, plant gain a = V_rop K_dls (4.654e-3 rad/min at "
    "200 ft/hr and 8 deg/100 ft), integral gains in 1/min.",
    "per-a reading: the gains per unit of plant gain (controller.gain_basis = 'per-a'), so the "
    "loop gain a k equals k per minute; the plant is unchanged (eqs 2-3 with the physical "
    "V_rop and K_dls). This is the reading under which the paper's figures are consistent; "
    "its price is a curvature demand above K_dls (saturation is off, as in the paper).",
    "Angles are in radians throughout, as in the paper's figures; an operating point named "
    "in degrees (15°/15°, 70°/70°, the inclinations of Figs 12-13) gives its value in "
    "radians beside it in the figure titles.",
    "Criteria: 'converged' is the 2 % settling band (2 % of the 0.015 rad step, 3e-4 rad) held "
    "over the final 10 % of the run; 'within T min' means a settling time of at most T. The "
    "thresholds are the paper's own numbers (72 min, 180 min). The verdicts are the flags of "
    "drillctl.claims; see docs/reproduction.md for the story in prose.",
)


def build_reproduction_report(out_dir: Path, db, claims: list | None = None
                              ) -> ReproductionPaths:
    """Write the paper reproduction report (``reproduction.html``, ``reproduction.md``) from
    the run database.

    Parameters
    ----------
    out_dir : Path
        Created if missing; existing files of the same names are replaced.
    db : drillctl.store.db.RunDatabase or drillctl.reproduce.PaperData
        A database the reproduce step (:func:`drillctl.reproduce.run_reproduction`) filled,
        or what :func:`~drillctl.reproduce.read_paper_data` read from one.
    claims : list of drillctl.claims.Claim, optional
        The claims to report, in page order (default: ``all_claims(data)``, C1-C6).

    Returns
    -------
    ReproductionPaths
    """
    from ..claims import all_claims
    from ..reproduce import PaperData, read_paper_data

    data = db if isinstance(db, PaperData) else read_paper_data(db)
    if claims is None:
        claims = all_claims(data)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = _summary_rows(claims)
    summary = Section(
        "Summary", paragraphs=_INTRO,
        tables=(Table(pd.DataFrame(rows).astype(object),
                      caption="Claims, verdicts under each reading, headline measurement",
                      table_id="summary"),),
        anchor="summary")
    sections = [summary] + [_claim_section(c, data) for c in claims]
    n_figures = sum(len(s.figures) for s in sections)
    title = "Reproducing the QBPI paper: which claims hold, under which reading"
    subtitle = ("Inyang & Whidborne, attitude control of directional drilling tools (PI vs "
                "QBPI); claims C1-C6 (docs/paper.md)")
    html_path = out_dir / "reproduction.html"
    md_path = out_dir / "reproduction.md"
    files = write_figures(sections, out_dir)
    html_path.write_text(render_page(title, sections, subtitle=subtitle, figure_files=files),
                         encoding="utf-8")
    md_path.write_text(render_markdown(title, sections, subtitle=subtitle,
                                       figure_files=files), encoding="utf-8")
    for s in sections:
        for f in s.figures:
            fig = f.figure if isinstance(f, Plot) else f
            if isinstance(fig, Figure):
                fig.clear()
    return ReproductionPaths(html=html_path, markdown=md_path, n_figures=n_figures,
                             verdicts=rows)
