"""The Table 3 case and its Monte Carlo campaigns as study text (shared by the benchmarks).

Every benchmark campaign is the shipped Table 3 study without its ``[sweep]``, with some
parameters drawn per run: :func:`table3_case` gives the case, :func:`montecarlo_section`
the ``[montecarlo]`` table that draws them.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TABLE3 = ROOT / "studies" / "paper-table3-lfm.toml"

#: The ROP drawn per run in the auto-step and margins campaigns.
ROP_LOGNORMAL = 'tool.rop = { dist = "lognormal", median = "200 ft/hr", sigma = 0.3 }'
#: The drop rate drawn per run in the ROP-and-drop-rate campaigns.
DROP_RATE_UNIFORM = 'disturbance.drop_rate = { dist = "uniform", low = "0 deg/100ft", ' \
                    'high = "2 deg/100ft" }'


def table3_case() -> str:
    """The Table 3 study's text without its ``[sweep]`` (the case alone)."""
    return TABLE3.read_text().split("\n[sweep]")[0]


def montecarlo_section(n_runs: int, *params: str) -> str:
    """A ``[montecarlo]`` table of ``n_runs`` random samples drawing ``params`` (TOML lines
    of ``[montecarlo.params]``), starting on a new line."""
    return (f'\n[montecarlo]\nsamples = {n_runs}\nmethod = "random"\n[montecarlo.params]\n'
            + "".join(f"{p}\n" for p in params))
