"""The study's stored stability table, with units in the headers and the verdicts counted."""

from __future__ import annotations

import pandas as pd

from ...errors import DrillctlError
from .. import text
from ..context import ReportContext
from ..html import Section, Table
from ..labels import column_words, header

__all__ = ["stability_section"]



def stability_section(ctx: ReportContext) -> Section:
    """The stored stability table (or why there is none)."""
    try:
        stab, units = ctx.stability()
    except DrillctlError as exc:
        return Section("Stability", paragraphs=(f"The stability table could not be read: "
                                                f"{exc}",))
    stab = stab.drop(columns=[c for c in ("study_id",) if c in stab])
    if stab.empty or stab.shape[1] == 0:
        return Section("Stability", paragraphs=("No stability results are stored for this "
                                                "study (its stability dataset is empty).",))
    per_row_unit = "unit" in stab.columns
    names = {}
    for c in stab.columns:
        u = units.get(c, "")
        if c == "unit" or (per_row_unit and c == "value") or u.startswith("see "):
            names[c] = c
        elif pd.api.types.is_numeric_dtype(stab[c]):
            names[c] = header(column_words(c), u)
        else:
            names[c] = f"{column_words(c)} [{u}]" if u else c.replace("_", " ")
    shown = stab.rename(columns=names)
    if per_row_unit:
        shown["unit"] = shown["unit"].replace("", "-")
    if "analysis" in shown:  # stored keys read as words (qbpi_eigenvalues_eq71)
        shown["analysis"] = shown["analysis"].astype(str).str.replace("_", " ")
    tables = [Table(shown, caption="Stored stability results"
                    + (" (value in the row's unit)" if per_row_unit else ""),
                    table_id="stability")]
    verdicts = [c for c in stab.columns
                if any(w in c.lower() for w in ("verdict", "stable", "hurwitz"))]
    for c in verdicts:
        vc = stab[c].fillna("").astype(str).replace("", "(no verdict)").value_counts()
        counts = pd.DataFrame({c.replace("_", " "): vc.index, "rows": vc.to_numpy()})
        tables.append(Table(counts, caption=f"How many stored analyses give each "
                                            f"{c.replace('_', ' ')}",
                            table_id=f"verdict-{c}"))
    return Section("Stability", paragraphs=(text.STABILITY,), tables=tables)
