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


#: The turn rate drawn per run in the million-run campaign.
TURN_RATE_NORMAL = 'disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", ' \
                   'std = "0.1 deg/100ft" }'


def campaign(n_runs: int, name: str = "campaign") -> str:
    """The campaign of the engine's scale figures: the Table 3 case, 400 min, ``step =
    "auto"`` (tolerance 1e-6 rad), recorded every 4 min, ROP, drop and turn rate drawn per
    run, ``n_runs`` random samples, no time series stored."""
    text = table3_case().replace('name = "paper-table3-lfm"', f'name = "{name}"')
    text = text.replace('step = "0.01 min"', 'step = "auto"\ntolerance = "1e-6 rad"')
    text = text.replace('record_every = "0.5 min"', 'record_every = "4 min"')
    return (text + montecarlo_section(n_runs, ROP_LOGNORMAL, DROP_RATE_UNIFORM,
                                      TURN_RATE_NORMAL)
            + '\n[storage]\ntimeseries = "none"\n')
