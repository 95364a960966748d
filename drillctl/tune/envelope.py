"""The study's design as an operating envelope: the loop margins of many candidates at
every design point, vectorised.

A candidate changes the controller's gains (or the predictor's model scales); every other
input of the attitude loops (ROP, K_dls, delay, operating inclination, drop rate, gain
basis, compensator) is a design point's.  :func:`build_envelope` reads those inputs of
every design point once, from the kernel arrays the sweep packs for them
(:func:`drillctl.study.columns.pack_rows` and :func:`~drillctl.study.columns.margin_inputs`,
the arguments of the runs table's own margins), and :meth:`Envelope.margins` evaluates ``K``
candidates at all ``n`` points in one call of the closed form
(:func:`drillctl.stability.run_margins.attitude_margin_columns`, ``K n`` loops of each
channel).  Points of depth-domain or Smith-predictor groups go through the per-run loops of
:func:`drillctl.stability.depth.loop_margin_row`, as the runs table's do.  The margins of a
candidate at a point are therefore exactly those its run stores when the tuned study is
swept.

This module is the tuner's one seam to the margin analysis: :meth:`Envelope.margins` is
all the search asks of it.

:class:`Margins` reduces them per candidate to what the requirements read: the smallest
delay margin (ft and min), phase margin and gain margin over both loops and all points,
whether every loop is stable with its delay, and where each minimum is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..scenario import Scenario
from ..stability.depth import loop_margin_row
from ..stability.run_margins import attitude_margin_columns
from ..study.columns import margin_inputs, pack_rows, run_scenario
from ..study.plan import Plan

__all__ = ["LOOPS", "Envelope", "Margins", "build_envelope"]

#: The loops of a design point, in the order of :attr:`Margins.worst_loop`.
LOOPS = ("inc", "azi")
#: Candidates x points evaluated per call of the closed form (bounds the memory).
CHUNK_LOOPS = 1 << 16
#: Design points read per batch when the envelope is built.
READ_CHUNK = 65536
#: Margin columns of one loop (prefixed by the loop) that :class:`Margins` reduces.
_FIELDS = ("delay_margin_ft", "delay_margin_min", "phase_margin_deg", "gain_margin")


@dataclass(frozen=True)
class Margins:
    """Margins of ``K`` candidates, each the smallest over both loops of every design point.

    Attributes
    ----------
    delay_margin_ft, delay_margin_min, phase_margin_deg, gain_margin : float64 ndarray [K]
        The smallest tau* V_rop [ft], tau* [min], phase margin [deg] and gain margin [-]
        (inf where no loop has a crossover).
    stability : float64 ndarray [K]
        The smallest ``1 - tau / tau*`` over the loops, clipped to [-1, 1]; -1 where a loop
        is unstable with its delay (positive: every loop stable).
    worst : dict of str to int64 ndarray [K]
        Per field above: the envelope position of the point where the minimum is.
    worst_loop : dict of str to int64 ndarray [K]
        Per field above: 0 (inclination loop) or 1 (azimuth loop).
    """

    delay_margin_ft: np.ndarray
    delay_margin_min: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin: np.ndarray
    stability: np.ndarray
    worst: dict
    worst_loop: dict

    def __len__(self) -> int:
        return len(self.stability)

    def field(self, name: str) -> np.ndarray:
        return getattr(self, name)

    @staticmethod
    def concat(parts: list[Margins]) -> Margins:
        """The candidates of ``parts``, in order."""
        cat = np.concatenate
        return Margins(*(cat([getattr(p, f) for p in parts]) for f in (*_FIELDS, "stability")),
                       {f: cat([p.worst[f] for p in parts]) for f in parts[0].worst},
                       {f: cat([p.worst_loop[f] for p in parts]) for f in parts[0].worst_loop})

    def take(self, rows) -> Margins:
        return Margins(*(getattr(self, f)[rows] for f in (*_FIELDS, "stability")),
                       {k: v[rows] for k, v in self.worst.items()},
                       {k: v[rows] for k, v in self.worst_loop.items()})


@dataclass(frozen=True)
class Envelope:
    """The loop inputs of every design point (repeated grid points left out).

    Attributes
    ----------
    point_index : int64 ndarray [n]
        The design point of each position.
    inputs : dict of ndarray [n]
        :func:`drillctl.study.columns.margin_inputs` of the points (the study's gains).
    scenarios : dict of int to Scenario
        Position -> run scenario of the depth-domain and Smith-predictor points.
    include_drop_rate : bool
        The study's ``[stability] include_drop_rate``.
    """

    point_index: np.ndarray
    inputs: Mapping[str, np.ndarray]
    scenarios: Mapping[int, Scenario]
    include_drop_rate: bool

    def __len__(self) -> int:
        return len(self.point_index)

    def margins(self, values: Mapping[str, np.ndarray]) -> Margins:
        """The margins of ``K`` candidates at every point.

        Parameters
        ----------
        values : mapping of str to float64 ndarray [K]
            Per changed controller field (``kpi``, ``kii_per_min``, ``kpa``,
            ``kia_per_min``, ``kii_per_ft``, ``kia_per_ft``, ``predictor_kdls_scale``,
            ``predictor_delay_scale``): each candidate's value in internal units.

        Returns
        -------
        Margins
        """
        k = len(next(iter(values.values()))) if values else 1
        n = len(self)
        step = max(1, CHUNK_LOOPS // max(n, 1))
        parts = [self._chunk({f: np.asarray(v)[s:s + step] for f, v in values.items()},
                             min(step, k - s)) for s in range(0, k, step)]
        return Margins.concat(parts)

    def _chunk(self, values: Mapping[str, np.ndarray], k: int) -> Margins:
        n = len(self)
        args = {f: np.tile(v, k) for f, v in self.inputs.items()}
        for f, v in values.items():
            if f in args:
                args[f] = np.repeat(v, n)
        cols = attitude_margin_columns(**args, include_drop_rate=self.include_drop_rate)
        grid = {c: np.array(cols[c], dtype=np.float64).reshape(k, n)
                for c in cols if c != "loops_stable"}
        grid["loops_stable"] = np.array(cols["loops_stable"], dtype=bool).reshape(k, n)
        for pos, scen in self.scenarios.items():  # their own loops, per candidate
            for i in range(k):
                ctl = replace(scen.controller, **{f: float(v[i]) for f, v in values.items()})
                row = loop_margin_row(replace(scen, controller=ctl), self.include_drop_rate)
                for c, x in row.items():
                    if c in grid:  # the margin columns (not the loop's delay)
                        grid[c][i, pos] = x
        return _reduce(grid, np.tile(self.inputs["delay_min"], (k, 1)))


def _reduce(grid: Mapping[str, np.ndarray], tau_min: np.ndarray) -> Margins:
    """The per-candidate minima of [K, n] margin columns of both loops."""
    out, worst, loop = {}, {}, {}
    for f in _FIELDS:
        both = np.stack([grid[f"{ch}_{f}"] for ch in LOOPS], axis=2)  # [K, n, 2]
        flat = both.reshape(both.shape[0], -1)
        j = np.argmin(np.nan_to_num(flat, nan=-np.inf), axis=1)
        out[f] = flat[np.arange(len(j)), j]
        worst[f], loop[f] = np.divmod(j, 2)
    ratio = []
    for ch in LOOPS:
        tau_star = grid[f"{ch}_delay_margin_min"]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(np.isinf(tau_star), 1.0, 1.0 - tau_min / tau_star)
        ratio.append(np.clip(np.nan_to_num(s, nan=-1.0), -1.0, 1.0))
    both = np.stack(ratio, axis=2)
    both = np.where(grid["loops_stable"][:, :, None], both, -1.0)
    flat = both.reshape(both.shape[0], -1)
    j = np.argmin(flat, axis=1)
    worst["stability"], loop["stability"] = np.divmod(j, 2)
    return Margins(out["delay_margin_ft"], out["delay_margin_min"], out["phase_margin_deg"],
                   out["gain_margin"], flat[np.arange(len(j)), j], worst, loop)


def build_envelope(plan: Plan) -> Envelope:
    """The loop inputs of every point of a study's plan (see the module docstring)."""
    idx, parts, scenarios = [], [], {}
    offset = 0
    for start in range(0, len(plan), READ_CHUNK):
        b, _ = plan.batch(start, start + READ_CHUNK)
        if b is None:
            continue
        groups = list(b.groups)
        pk, drop, turn = pack_rows(plan.layout, groups, b.group_of, b.values, b.rows.seed)
        parts.append(margin_inputs(pk, groups, b.group_of, drop))
        idx.append(b.rows.index)
        special = np.array([g.scenario.controller.domain != "time"
                            or g.scenario.controller.predictor != "none" for g in groups])
        for i in np.flatnonzero(special[b.group_of]).tolist():
            scenarios[offset + i] = run_scenario(groups[b.group_of[i]].scenario, plan.layout,
                                                 pk, i, float(drop[i]), float(turn[i]),
                                                 int(b.rows.seed[i]))
        offset += len(b)
    inputs = {f: np.concatenate([np.asarray(p[f]) for p in parts]) for f in parts[0]}
    return Envelope(np.concatenate(idx), inputs, scenarios,
                    plan.study.stability.include_drop_rate)
