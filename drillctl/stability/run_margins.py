"""Per-run loop margins for a study's runs table (kept light: workers import it).

Every run of a sweep stores the exact delay margin, phase margin, gain margin and gain
crossover of both attitude loops at its own operating point
(:func:`drillctl.stability.margins.attitude_margins`), cached over the runs that share
what the margins depend on; the margins a batch still needs are computed together
(:func:`~drillctl.stability.margins.attitude_margins_many`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..scenario import Disturbance, Scenario
from .margins import attitude_margins_many

MARGIN_COLUMNS = {
    "inc_delay_margin_min": "min",
    "azi_delay_margin_min": "min",
    "inc_phase_margin_deg": "deg",
    "azi_phase_margin_deg": "deg",
    "inc_gain_margin": "",
    "azi_gain_margin": "",
    "inc_crossover_rad_per_min": "rad/min",
    "azi_crossover_rad_per_min": "rad/min",
    "loops_stable": "",
}


#: Margins already computed, by (margin key, include_drop_rate): the runs of a sweep that
#: differ only where the margins do not look share one entry.  Bounded: cleared when full.
_CACHE: dict[tuple, tuple] = {}
_CACHE_MAX = 65536


def _row(m) -> tuple:
    out = []
    for loop in (m.inclination, m.azimuth):
        out.append((loop.delay_margin_min, math.degrees(loop.phase_margin_rad),
                    loop.gain_margin, loop.critical_crossover_rad_per_min))
    return tuple(out) + (m.stable,)


def _key(s: Scenario, include_drop_rate: bool) -> tuple:
    """What the loop margins of a run depend on: its controller, K_dls, the ROP and delay
    at t = 0, the operating (initial) inclination and, with include_drop_rate, the drop
    rate.  Runs differing elsewhere (targets, disturbances, seeds, solver) share a cache
    entry.  A tuple: cheap to hash, for every run of a batch."""
    t = s.tool
    return (s.controller, t.kdls_rad_per_ft, t.rop_ft_per_min, t.delay0_min, s.initial.inc_rad,
            s.disturbance.drop_rate_rad_per_ft if include_drop_rate else 0.0)


def _reduced(s: Scenario, include_drop_rate: bool) -> Scenario:
    """The scenario reduced to what :func:`_key` holds (the margins are computed on it)."""
    tool = replace(s.tool, rop_schedule=((0.0, s.tool.rop_ft_per_min),), sensor_offset_ft=0.0,
                   delay_min=s.tool.delay0_min)
    drop = s.disturbance.drop_rate_rad_per_ft if include_drop_rate else 0.0
    return replace(s, name="", seed=0, solver=type(s.solver)(), openloop=type(s.openloop)(),
                   servo=type(s.servo)(), tool=tool, target=s.initial,
                   disturbance=Disturbance(drop_rate_rad_per_ft=drop))


def _margin_rows(scenarios: Sequence[Scenario], include_drop_rate: bool) -> list[tuple]:
    """The margin rows of the runs, those not cached computed together (one compiled call
    for all their loops' phase crossovers: few GIL hand-overs between a study's threads)."""
    keys = [(_key(s, include_drop_rate), include_drop_rate) for s in scenarios]
    known: dict[tuple, tuple] = {}
    missing: dict[tuple, Scenario] = {}
    for k, s in zip(keys, scenarios, strict=True):
        if k in known or k in missing:
            continue
        row = _CACHE.get(k)  # read once: another thread may clear the cache meanwhile
        if row is None:
            missing[k] = _reduced(s, include_drop_rate)
        else:
            known[k] = row
    if missing:
        margins = attitude_margins_many(list(missing.values()),
                                        include_drop_rate=include_drop_rate)
        rows = dict(zip(missing, (_row(m) for m in margins), strict=True))
        if len(_CACHE) + len(rows) > _CACHE_MAX:
            _CACHE.clear()
        _CACHE.update(rows)
        known.update(rows)
    return [known[k] for k in keys]


def margin_columns(
    scenarios: Sequence[Scenario], include_drop_rate: bool = False
) -> dict[str, np.ndarray]:
    """Exact delay margin, phase margin, gain margin and crossover of both attitude loops of
    each run, at its initial inclination, ROP and gains, and the verdict with its delay.

    Infinite margins (no crossover) are stored as ``inf``.
    """
    rows = _margin_rows(scenarios, include_drop_rate)
    (inc, azi, stable) = zip(*rows, strict=True) if rows else ((), (), ())
    inc = np.array(inc, dtype=float).reshape(-1, 4)
    azi = np.array(azi, dtype=float).reshape(-1, 4)
    return {
        "inc_delay_margin_min": inc[:, 0],
        "azi_delay_margin_min": azi[:, 0],
        "inc_phase_margin_deg": inc[:, 1],
        "azi_phase_margin_deg": azi[:, 1],
        "inc_gain_margin": inc[:, 2],
        "azi_gain_margin": azi[:, 2],
        "inc_crossover_rad_per_min": inc[:, 3],
        "azi_crossover_rad_per_min": azi[:, 3],
        "loops_stable": np.array(stable, dtype=bool),
    }
