"""Convergence: the probability that a run settles on its target, per controller.

Only for a study with a fixed target (a plan study's ``converged`` flags refer to the
scenario's fixed target, not to the plan).
"""

from __future__ import annotations

from ... import analysis as A
from .. import text
from ..context import ReportContext
from ..figures import convergence_figure
from ..html import Plot, Section, Table
from ..labels import controller_words, key_words

__all__ = ["MIN_RUNS_FOR_PROBABILITY", "convergence_section"]

#: P(converged) is drawn as bars only when every controller has at least this many runs:
#: below it the 95 % Wilson interval is wider than about +-0.2 at p = 1/2 (0.31-0.69 at
#: n = 20), so a bar says less than the table's counts.
MIN_RUNS_FOR_PROBABILITY = 20


def convergence_section(ctx: ReportContext) -> Section | None:
    """P(converged) per controller with its Wilson interval (and per grid point)."""
    if ctx.question.plan or not ctx.n_runs:
        return None
    swept = [k for k in ctx.definition.keys("swept") if ctx.has(k) and k != "controller.kind"]
    runs = ctx.runs(["controller", "status", "inc_converged", "azi_converged", *swept])
    prob = A.convergence_probability(runs)
    shown = prob.assign(controller=[controller_words(k) for k in prob["controller"]])
    shown = shown.rename(columns={"n": "n [runs]", "converged": "converged [runs]",
                                  "p_converged": "P(converged) [-]", "ci_low": "95 % low [-]",
                                  "ci_high": "95 % high [-]"})
    tables = [Table(shown, caption="Probability of convergence per controller "
                                   "(95 % Wilson score interval)", table_id="convergence")]
    if swept and ctx.definition.n_samples > 1:
        by = A.convergence_probability(runs, by=swept)
        by = by.assign(controller=[controller_words(k) for k in by["controller"]])
        by = by.rename(columns={k: key_words(k) for k in swept})
        tables.append(Table(by, caption="Probability of convergence per grid point",
                            table_id="convergence-by-point"))
    paras = [text.CONVERGED]
    figs = []
    if len(prob) and int(prob["n"].min()) >= MIN_RUNS_FOR_PROBABILITY:
        figs.append(Plot(convergence_figure(prob),
                         caption="P(converged) with 95 % Wilson interval"))
    else:
        paras.append(f"No bar chart: a probability is drawn only with at least "
                     f"{MIN_RUNS_FOR_PROBABILITY} runs per controller (below that the 95 % "
                     "interval spans more than ±0.2); the counts are in the table.")
    return Section("Convergence", paragraphs=paras, tables=tables, figures=figs)
