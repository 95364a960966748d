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

With ``loops = "as-run"`` (:attr:`Envelope.loops`) the margins are those of the loops as
they run instead (the runs table's ``*_run_*`` columns): the design points as a sweep's
worker builds them (:func:`drillctl.stability.run_margins.batch_points`: every ROP segment,
the inclinations along the run, surveys sampled and held) with each candidate's gains, all
``K n`` of them in one call of :func:`drillctl.stability.design_margins.design_margins`; a
candidate's look-ahead moves the inclinations along a plan run
(:func:`drillctl.stability.operating.inclination_range`), recomputed per look-ahead value.
The gain margin of such a loop is the smaller of its upper gain margin and the inverse of
its lower one (a loop that a *smaller* K_dls destabilises, as position guidance can make).

This module is the tuner's one seam to the margin analysis: :meth:`Envelope.margins` is
all the search asks of it.

:class:`Margins` reduces them per candidate to what the requirements read: the smallest
delay margin (ft and min), phase margin and gain margin over both loops and all points,
whether every loop is stable with its delay, and where each minimum is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..kernels import layout as L
from ..scenario import Scenario
from ..stability.depth import loop_margin_row
from ..stability.design_margins import DesignPoints, design_margins
from ..stability.operating import drilled_ft, inclination_range, inclination_samples
from ..stability.run_margins import attitude_margin_columns, batch_points
from ..study.columns import margin_inputs, packed_batches, run_scenario
from ..study.plan import Plan

__all__ = ["LOOPS", "Envelope", "Margins", "build_envelope"]
#: A candidate's controller field -> the :class:`DesignPoints` field it sets.
_RUN_FIELDS = {"kii_per_min": "kii", "kii_per_ft": "kii", "kia_per_min": "kia",
               "kia_per_ft": "kia"}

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
    loops : str
        ``"continuous"`` or ``"as-run"`` (module docstring).
    run_points : DesignPoints or None
        With ``"as-run"``: the points as a sweep's worker analyses them (the study's gains).
    packed : tuple of (Packed, float64 ndarray)
        With ``"as-run"``: each read batch's kernel arrays and its runs' durations [min]
        (a candidate's look-ahead changes the inclinations along a plan run).
    """

    point_index: np.ndarray
    inputs: Mapping[str, np.ndarray]
    scenarios: Mapping[int, Scenario]
    include_drop_rate: bool
    loops: str = "continuous"
    run_points: DesignPoints | None = None
    packed: tuple = ()
    _inclinations: dict = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.point_index)

    def margins(self, values: Mapping[str, np.ndarray],
                look_ahead_ft: np.ndarray | None = None) -> Margins:
        """The margins of ``K`` candidates at every point.

        Parameters
        ----------
        values : mapping of str to float64 ndarray [K]
            Per changed controller field (``kpi``, ``kii_per_min``, ``kpa``,
            ``kia_per_min``, ``kii_per_ft``, ``kia_per_ft``, ``predictor_kdls_scale``,
            ``predictor_delay_scale``): each candidate's value in internal units.
        look_ahead_ft : float64 ndarray [K], optional
            Each candidate's ``plan.look_ahead`` [ft] when it is tuned (it moves the
            inclinations of the loops as they run; the continuous loops do not see it).

        Returns
        -------
        Margins
        """
        sizes = [len(v) for v in values.values()]
        if look_ahead_ft is not None:
            sizes.append(len(look_ahead_ft))
        k = sizes[0] if sizes else 1
        n = len(self)
        step = max(1, CHUNK_LOOPS // max(n, 1))
        parts = []
        for s in range(0, k, step):
            part = {f: np.asarray(v)[s:s + step] for f, v in values.items()}
            if self.loops == "as-run":
                la = None if look_ahead_ft is None else np.asarray(look_ahead_ft)[s:s + step]
                parts.append(self._run_chunk(part, min(step, k - s), la))
            else:
                parts.append(self._chunk(part, min(step, k - s)))
        return Margins.concat(parts)

    def _inclinations_at(self, look_ahead_ft: float) -> np.ndarray:
        """The inclinations [n, J] the loops as they run are analysed at, with the plan read
        ``look_ahead_ft`` ahead of the bit (cached per value)."""
        if look_ahead_ft not in self._inclinations:
            parts = []
            for pk, duration in self.packed:
                params = pk.params.copy()
                params[:, L.LOOK_AHEAD] = np.where(params[:, L.PLAN] >= 0, look_ahead_ft,
                                                   params[:, L.LOOK_AHEAD])
                moved = replace(pk, params=params)
                lo, hi = inclination_range(moved, params[:, L.MD0] + drilled_ft(pk, duration))
                parts.append(inclination_samples(lo, hi))
            self._inclinations[look_ahead_ft] = np.concatenate(parts)
        return self._inclinations[look_ahead_ft]

    def _run_chunk(self, values: Mapping[str, np.ndarray], k: int,
                   look_ahead_ft: np.ndarray | None) -> Margins:
        n = len(self)
        pts = self.run_points
        args = {}
        for f in fields(DesignPoints):
            a = getattr(pts, f.name)
            args[f.name] = np.tile(a, (k, 1)) if a.ndim == 2 else np.tile(a, k)
        for f, v in values.items():
            args[_RUN_FIELDS.get(f, f)] = np.repeat(v, n)
        if look_ahead_ft is not None:
            args["inc_rad"] = np.concatenate([self._inclinations_at(float(x))
                                              for x in look_ahead_ft])
        cols = design_margins(DesignPoints(**args)).columns()
        grid = {}
        for ch in LOOPS:
            for f in (*_FIELDS, "gain_margin_lower", "delay_headroom_min"):
                grid[f"{ch}_{f}"] = np.array(cols[f"{ch}_run_{f}"], dtype=np.float64
                                             ).reshape(k, n)
            with np.errstate(divide="ignore"):  # the lower gain margin as a factor > 1
                inverse = np.where(grid[f"{ch}_gain_margin_lower"] > 0.0,
                                   1.0 / grid[f"{ch}_gain_margin_lower"], np.inf)
            grid[f"{ch}_gain_margin"] = np.fmin(grid[f"{ch}_gain_margin"], inverse)
        grid["loops_stable"] = np.array(cols["run_loops_stable"], dtype=bool).reshape(k, n)
        return _reduce(grid, None)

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


def _reduce(grid: Mapping[str, np.ndarray], tau_min: np.ndarray | None) -> Margins:
    """The per-candidate minima of [K, n] margin columns of both loops; ``tau_min`` [K, n]
    the delays of the continuous loops (None: the loops as they run, whose headroom over
    their delay is in ``grid``)."""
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
            if tau_min is None:  # 1 - tau / tau* at the binding point
                s = np.where(np.isinf(tau_star), 1.0, grid[f"{ch}_delay_headroom_min"]
                             / tau_star)
            else:
                s = np.where(np.isinf(tau_star), 1.0, 1.0 - tau_min / tau_star)
        ratio.append(np.clip(np.nan_to_num(s, nan=-1.0), -1.0, 1.0))
    both = np.stack(ratio, axis=2)
    both = np.where(grid["loops_stable"][:, :, None], both, -1.0)
    flat = both.reshape(both.shape[0], -1)
    j = np.argmin(flat, axis=1)
    worst["stability"], loop["stability"] = np.divmod(j, 2)
    return Margins(out["delay_margin_ft"], out["delay_margin_min"], out["phase_margin_deg"],
                   out["gain_margin"], flat[np.arange(len(j)), j], worst, loop)


def build_envelope(plan: Plan, loops: str = "continuous") -> Envelope:
    """The loop inputs of every point of a study's plan (see the module docstring);
    ``loops``: ``"continuous"`` or ``"as-run"`` (:data:`drillctl.tune.problem.LOOP_SETS`)."""
    idx, parts, scenarios, run_parts, packed = [], [], {}, [], []
    include_drop_rate = plan.study.stability.include_drop_rate
    offset = 0
    for b, groups, pk, drop, turn in packed_batches(plan, READ_CHUNK):
        parts.append(margin_inputs(pk, groups, b.group_of, drop))
        if loops == "as-run":  # as the sweep's worker analyses them
            group_scenarios = [g.scenario for g in groups]
            run_parts.append(batch_points(pk, group_scenarios, b.group_of, drop,
                                          include_drop_rate))
            packed.append((pk, np.array([s.solver.duration_min for s in group_scenarios]
                                        )[b.group_of]))
        idx.append(b.rows.index)
        special = np.array([g.scenario.controller.domain != "time"
                            or g.scenario.controller.predictor != "none" for g in groups])
        for i in np.flatnonzero(special[b.group_of]).tolist():
            scenarios[offset + i] = run_scenario(groups[b.group_of[i]].scenario, plan.layout,
                                                 pk, i, float(drop[i]), float(turn[i]),
                                                 int(b.rows.seed[i]))
        offset += len(b)
    inputs = {f: np.concatenate([np.asarray(p[f]) for p in parts]) for f in parts[0]}
    return Envelope(np.concatenate(idx), inputs, scenarios, include_drop_rate, loops,
                    _concat_points(run_parts) if run_parts else None, tuple(packed))


def _concat_points(parts: list[DesignPoints]) -> DesignPoints:
    """The points of several batches in order (per-segment columns padded with nan)."""
    out = {}
    for f in fields(DesignPoints):
        arrays = [getattr(p, f.name) for p in parts]
        if arrays[0].ndim == 2:
            width = max(a.shape[1] for a in arrays)
            arrays = [np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=np.nan)
                      for a in arrays]
        out[f.name] = np.concatenate(arrays)
    return DesignPoints(**out)
