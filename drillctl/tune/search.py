"""The search: map the feasible region from the closed-form margins, search it with the
Monte Carlo objective, refine on the requirement's boundary.

The requirements are cheap (the closed-form margins of every loop at every design point,
:mod:`drillctl.tune.envelope`, some hundred microseconds per candidate), the objective is
not (the whole design through the kernels, :mod:`drillctl.tune.objective`).  So:

1. **Map.**  A scrambled Sobol' sample of the search box (``2**m`` points, 512 for one or
   two parameters, up to 4096; seeded from the study seed) gets its margins in one
   vectorised call.  Each requirement gives a slack (``value / required - 1``, capped at
   1; stability with the delay ``1 - tau / tau*``); a point is feasible when every slack is
   >= 0.  No feasible point: the largest smallest slack is searched on the margins alone
   (Nelder-Mead from the best point); still none, and the tuning stops there with the
   closest candidate and the requirement it cannot meet.
2. **Global.**  The objective at a set of feasible map points, half of them the first
   feasible points in Sobol' order (space filling), half spread along the boundary (the
   lowest slacks, chosen farthest apart), all evaluated at once over the worker threads.
3. **Refine.**  Nelder-Mead (:func:`scipy.optimize.minimize`) from the best one or two of
   them (until its tolerances are met, its share of the budget is spent, or a few
   evaluations bring no improvement), on the *repaired* objective: a point outside the
   feasible region is replaced by the last feasible point on the segment from the local
   search's start to it (found on the margins alone, 4 rounds of 16 points), so every
   simulated candidate meets the margin requirements, and an optimum on the boundary
   (where better tracking meets the margin) is reached along it.  A candidate whose runs
   are not all ok, or that misses a statistic requirement, has an infinite objective.
4. **Trade-off.**  The same refinement (6 evaluations) with the delay-margin requirement
   at about ten levels around the chosen candidate's (half to one and a half times it),
   from the most margin down, each from the best candidate known to meet that level (the
   level above's optimum at worst): the best objective found as a function of the
   required delay margin.

The search is deterministic (Sobol' points from the study seed, Nelder-Mead) and every
evaluation is cached, so a tuning is reproducible from the file alone.  It guarantees the
margin requirements at every design point for the candidate it returns (they are checked
there, exactly); it does not guarantee a global optimum: the map and the global phase make
a poor local optimum unlikely in a few dimensions, not impossible.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..study.sampling import uniforms
from .envelope import Envelope, Margins
from .objective import Evaluation, MonteCarlo
from .problem import TuneProblem
from .requirements import slacks, smallest, violation

__all__ = ["Candidate", "Search", "SearchResult"]

#: Second word of the tuner's seed (the study seed is the first): "tune" in ASCII.
SEED_WORD = 0x74756E65
#: Map size: 2**m Sobol' points, m from MAP_POINTS_PER_PARAM * d, within [2**9, 2**12].
MAP_POINTS_PER_PARAM = 256
MAP_LOG2 = (9, 12)
#: Share of the budget spent on the global phase (the rest refines).
GLOBAL_SHARE = 0.4
#: Nelder-Mead: initial simplex edge and tolerance (box coordinates), relative f tolerance.
SIMPLEX_EDGE = 0.08
X_TOL = 2e-3
F_RTOL = 1e-4
#: A refinement stops after this many evaluations per parameter (plus STALL_BASE) without
#: improving its best objective by F_RTOL (Nelder-Mead creeping along a flat boundary).
STALL_BASE, STALL_PER_PARAM = 4, 3
#: A second refinement starts from a global point at least this far from the first's.
SECOND_START_DISTANCE = 0.15
#: Boundary search on a segment: rounds of points.
PROJECT_ROUNDS, PROJECT_POINTS = 4, 16
#: Trade-off levels span these multiples of the chosen candidate's delay margin.
TRADEOFF_SPAN = (0.5, 1.5)
#: Monte Carlo evaluations per trade-off level.
TRADEOFF_BUDGET = 6
#: Points per side of the two-parameter slice kept for the report's feasible-region figure.
SLICE_POINTS = 48


@dataclass
class Candidate:
    """One candidate of a tuning: its values, margins and (when simulated) its objective.

    Attributes
    ----------
    number : int
        Order of creation (the tuning's own order, reproducible).
    phase : str
        ``start``, ``map``, ``closest``, ``global``, ``refine``, ``tradeoff`` or ``slice``.
    u : ndarray [d]
        Box coordinates (the start may lie outside [0, 1]).
    x : tuple of float
        Magnitudes of the free parameters (in their units).
    margins : Margins
        Its margins (one candidate).
    overrides : dict
        The TOML values it gives the tuned and tied keys.
    evaluation : Evaluation or None
        Its Monte Carlo result (None: not simulated).
    level : float or None
        The delay-margin level of a trade-off search that made it.
    """

    number: int
    phase: str
    u: np.ndarray
    x: tuple
    margins: Margins
    overrides: dict
    evaluation: Evaluation | None = None
    level: float | None = None


class _Budget(Exception):
    """The local search's share of the Monte Carlo evaluations is spent."""


@dataclass
class SearchResult:
    """What :meth:`Search.run` found.

    Attributes
    ----------
    chosen : Candidate or None
        The best feasible candidate; None when there is none.
    closest : Candidate
        The chosen one, or the candidate closest to feasible.
    baseline : Candidate
        The study's own values.
    candidates : list of Candidate
    tradeoff : list of (float, Candidate or None)
        Per level (``tradeoff_unit``) of the delay-margin requirement, the best candidate.
    tradeoff_unit : str
    evaluations : int
        Monte Carlo evaluations (distinct candidates simulated).
    margin_evaluations : int
        Candidates whose margins were evaluated.
    wall_s : float
    """

    chosen: Candidate | None
    closest: Candidate
    baseline: Candidate
    candidates: list
    tradeoff: list = field(default_factory=list)
    tradeoff_unit: str = "ft"
    evaluations: int = 0
    margin_evaluations: int = 0
    wall_s: float = 0.0


class Search:
    """A tuning's search (module docstring).

    Parameters
    ----------
    problem : TuneProblem
    envelope : Envelope
    montecarlo : MonteCarlo
    seed : int
        The study seed.
    progress : callable, optional
        ``progress(phase, evaluations, best)`` after every Monte Carlo step.
    """

    def __init__(self, problem: TuneProblem, envelope: Envelope, montecarlo: MonteCarlo,
                 seed: int, progress: Callable | None = None):
        self.problem = problem
        self.envelope = envelope
        self.mc = montecarlo
        self.seed = seed
        self.progress = progress
        self.d = len(problem.params)
        self.candidates: list[Candidate] = []
        self._simulated: dict[tuple, Candidate] = {}
        self.evaluations = 0
        self.margin_evaluations = 0
        self._limit = math.inf
        dm = problem.requirement("delay_margin")
        self.level_unit = dm.unit if dm is not None else "ft"

    # ----------------------------------------------------------------- primitives

    def values(self, u: np.ndarray) -> np.ndarray:
        """Magnitudes [K, d] of box coordinates [K, d]."""
        u = np.atleast_2d(u)
        return np.array([[p.value(float(v)) for p, v in zip(self.problem.params, row,
                                                            strict=True)] for row in u])

    def margins(self, x: np.ndarray) -> Margins:
        """Margins of candidates with magnitudes ``x`` [K, d] (their tied keys too)."""
        x = np.atleast_2d(x)
        self.margin_evaluations += len(x)
        p = self.problem
        internal = {q.key: np.array([q.internal(v) for v in x[:, j]])
                    for j, q in enumerate(p.params)}
        internal.update({t.key: internal[t.same_as] for t in p.ties})  # the same text
        specs = [q.spec for q in p.params] + [t.spec for t in p.ties]
        return self.envelope.margins({s.controller_field: internal[s.key] for s in specs
                                      if s.controller_field is not None},
                                     internal.get("plan.look_ahead"))

    def slack(self, u: np.ndarray, level: float | None = None) -> np.ndarray:
        """The smallest slack of box points ``u`` [K, d]."""
        return smallest(slacks(self.problem, self.margins(self.values(u)), level,
                               self.level_unit))

    def _new(self, phase: str, u, x, m: Margins, level=None, overrides=None) -> Candidate:
        ov = self.problem.overrides(x) if overrides is None else overrides
        c = Candidate(len(self.candidates), phase, np.array(u, dtype=float),
                      tuple(float(v) for v in x), m, ov, level=level)
        self.candidates.append(c)
        return c

    def simulate(self, u: np.ndarray, phase: str, level: float | None = None
                 ) -> list[Candidate]:
        """Candidates at box points ``u`` [K, d] with their Monte Carlo objective (cached: a
        candidate already simulated is returned as it is).

        Raises
        ------
        _Budget
            When the new candidates would pass the local search's share.
        """
        u = np.atleast_2d(u)
        x = self.values(u)
        keys = [tuple(float(v) for v in row) for row in x]
        fresh = {k: i for i, k in enumerate(keys) if k not in self._simulated}
        if fresh and self.evaluations + len(fresh) > self._limit:
            raise _Budget
        if fresh:
            rows = list(fresh.values())
            m = self.margins(x[rows])
            evs = self.mc.evaluate([keys[i] for i in rows])
            for j, (i, ev) in enumerate(zip(rows, evs, strict=True)):
                c = self._new(phase, u[i], keys[i], m.take([j]), level)
                c.evaluation = ev
                self._simulated[keys[i]] = c
            self.evaluations += len(fresh)
            if self.progress:
                best = self.best()
                self.progress(phase, self.evaluations,
                              None if best is None else best.evaluation.objective)
        return [self._simulated[k] for k in keys]

    def violation(self, c: Candidate, level: float | None = None) -> float:
        return violation(self.problem, c, level, self.level_unit)

    def feasible(self, c: Candidate, level: float | None = None) -> bool:
        return c.evaluation is not None and self.violation(c, level) == 0.0

    def best(self, level: float | None = None) -> Candidate | None:
        """The feasible simulated candidate of least objective (first found on ties)."""
        ok = [c for c in self._simulated.values() if self.feasible(c, level)]
        return min(ok, key=lambda c: (c.evaluation.objective, c.number)) if ok else None

    def project(self, anchor: np.ndarray, u: np.ndarray, level: float | None = None
                ) -> np.ndarray:
        """``u`` if its margins meet the requirements, else the last point meeting them on
        the segment from ``anchor`` (which does) to ``u``."""
        u = np.clip(u, 0.0, 1.0)
        if self.slack(u[None], level)[0] >= 0.0:
            return u
        lo, hi = 0.0, 1.0
        for _ in range(PROJECT_ROUNDS):
            t = np.linspace(lo, hi, PROJECT_POINTS + 1)[1:]
            ok = self.slack(anchor + t[:, None] * (u - anchor), level) >= 0.0
            first_bad = int(np.argmin(ok)) if not ok.all() else len(t)
            if first_bad == len(t):
                return anchor + hi * (u - anchor)
            hi = t[first_bad]
            lo = t[first_bad - 1] if first_bad > 0 else lo
        return anchor + lo * (u - anchor)

    # ----------------------------------------------------------------- phases

    def _baseline(self) -> Candidate:
        """The study as written (its own values of the tuned and tied keys)."""
        p = self.problem
        c = self._new("start", [q.position(q.start) for q in p.params],
                      [q.start for q in p.params], self.envelope.margins({}),
                      overrides=p.start_overrides())
        c.evaluation = self.mc.run([{}])[0]
        self.evaluations += 1
        if c.overrides == p.overrides(c.x):  # the same candidate as the search's own
            self._simulated[c.x] = c
        return c

    def _map(self) -> tuple[np.ndarray, np.ndarray]:
        m_log2 = int(np.clip(math.ceil(math.log2(MAP_POINTS_PER_PARAM * self.d)), *MAP_LOG2))
        u = uniforms("sobol", 2 ** m_log2, self.d,
                     np.random.SeedSequence([self.seed, SEED_WORD]))
        x = self.values(u)
        m = self.margins(x)
        g = smallest(slacks(self.problem, m, None, self.level_unit))
        for i in range(len(u)):
            self._new("map", u[i], x[i], m.take([i]))
        self._map_margins = m
        return u, g

    def _closest(self, u0: np.ndarray) -> np.ndarray:
        """The box point of largest smallest slack near ``u0`` (margins only)."""
        from scipy.optimize import minimize

        res = minimize(lambda v: -float(self.slack(np.clip(v, 0, 1)[None])[0]), u0,
                       method="Nelder-Mead", bounds=[(0.0, 1.0)] * self.d,
                       options={"maxfev": 200 * self.d, "xatol": 1e-6, "fatol": 1e-9,
                                "initial_simplex": _simplex(u0)})
        return np.clip(res.x, 0.0, 1.0)

    def _global_points(self, u: np.ndarray, g: np.ndarray, n: int) -> np.ndarray:
        feas = np.flatnonzero(g >= 0.0)
        if len(feas) <= n:
            return u[feas]
        first = list(feas[: n - n // 2])
        pool = feas[np.argsort(g[feas], kind="stable")][: max(4 * (n // 2), n)]
        chosen = list(first)
        for _ in range(n // 2):
            rest = [i for i in pool if i not in chosen]
            if not rest:
                break
            dist = np.min(np.linalg.norm(u[rest][:, None, :] - u[chosen][None, :, :], axis=2),
                          axis=1)
            chosen.append(rest[int(np.argmax(dist))])
        return u[chosen]

    def _refine(self, start: Candidate, evaluations: int, phase: str = "refine",
                level: float | None = None) -> None:
        """Nelder-Mead on the repaired objective from ``start`` (module docstring)."""
        from scipy.optimize import minimize

        anchor = np.clip(start.u, 0.0, 1.0)
        f0 = start.evaluation.objective
        self._limit = self.evaluations + evaluations
        best = [f0, self.evaluations]  # best objective, evaluation count when reached
        stall = STALL_BASE + STALL_PER_PARAM * self.d

        def f(v: np.ndarray) -> float:
            c = self.simulate(self.project(anchor, v, level)[None], phase, level)[0]
            value = c.evaluation.objective if self.feasible(c, level) else math.inf
            if value < best[0] - F_RTOL * abs(best[0]):
                best[:] = [value, self.evaluations]
            elif self.evaluations - best[1] >= stall:
                raise _Budget
            return value

        try:
            minimize(f, anchor, method="Nelder-Mead", bounds=[(0.0, 1.0)] * self.d,
                     options={"maxfev": 10 * evaluations, "xatol": X_TOL,
                              "fatol": F_RTOL * max(abs(f0), 1e-300) if math.isfinite(f0)
                              else 0.0, "initial_simplex": _simplex(anchor)})
        except _Budget:
            pass
        finally:
            self._limit = math.inf

    def _tradeoff(self, chosen: Candidate, u_map: np.ndarray) -> list:
        """Best candidates at ``problem.tradeoff`` levels of the delay margin (module
        docstring)."""
        unit = self.level_unit
        centre = float(chosen.margins.field(f"delay_margin_{unit}")[0])
        m = self._map_margins
        reach = float(np.max(np.where(m.stability > 0, m.field(f"delay_margin_{unit}"),
                                      -np.inf)))
        if not (math.isfinite(centre) and centre > 0):
            return []
        top = min(TRADEOFF_SPAN[1] * centre, 0.98 * reach) if math.isfinite(reach) else \
            TRADEOFF_SPAN[1] * centre
        levels = np.linspace(TRADEOFF_SPAN[0] * centre, max(top, centre),
                             self.problem.tradeoff)
        # from the most margin down: each level starts from the best candidate known to meet
        # it, the level above's optimum at worst (more margin meets less)
        for level in levels[::-1].tolist():
            start = self.best(level)
            spent = self.evaluations
            if start is None:  # no known candidate meets it: the boundary towards most margin
                ok = smallest(slacks(self.problem, m, level, unit)) >= 0.0
                if not ok.any():
                    continue
                anchor = u_map[int(np.argmax(np.where(ok, m.field(f"delay_margin_{unit}"),
                                                      -np.inf)))]
                point = self.project(anchor, np.clip(chosen.u, 0, 1), level)
                try:
                    self._limit = self.evaluations + TRADEOFF_BUDGET
                    start = self.simulate(point[None], "tradeoff", level)[0]
                except _Budget:
                    start = None
                finally:
                    self._limit = math.inf
                if start is None or not self.feasible(start, level):
                    continue
            self._refine(start, TRADEOFF_BUDGET - (self.evaluations - spent), "tradeoff", level)
        # every level's best over all the candidates simulated
        return [(level, self.best(level)) for level in levels.tolist()]

    def _slice(self, chosen: Candidate) -> None:
        """Margins on a grid of the first two free parameters, the others at ``chosen``:
        the report's feasible region."""
        if self.d < 2:
            return
        g = np.linspace(0.0, 1.0, SLICE_POINTS)
        a, b = np.meshgrid(g, g, indexing="ij")
        u = np.repeat(np.clip(chosen.u, 0, 1)[None], a.size, axis=0)
        u[:, 0], u[:, 1] = a.ravel(), b.ravel()
        x = self.values(u)
        m = self.margins(x)
        for i in range(len(u)):
            self._new("slice", u[i], x[i], m.take([i]))

    # ----------------------------------------------------------------- entry point

    def run(self) -> SearchResult:
        t0 = time.perf_counter()
        p = self.problem
        baseline = self._baseline()
        u_map, g = self._map()
        if not (g >= 0.0).any():
            u_best = self._closest(u_map[int(np.argmax(g))])
            if self.slack(u_best[None])[0] < 0.0:
                x = self.values(u_best)[0]
                closest = self._new("closest", u_best, x, self.margins(x[None]))
                return self._result(None, closest, baseline, [], t0)
            u_map, g = np.vstack([u_map, u_best]), np.append(g, 0.0)
            m_best = self.margins(self.values(u_best))
            self._map_margins = Margins.concat([self._map_margins, m_best])
        n_global = int(np.clip(round(GLOBAL_SHARE * p.budget), 2, p.budget - 1))
        self.simulate(self._global_points(u_map, g, n_global), "global")
        self._refinements()
        chosen = self.best()
        if chosen is None:
            closest = min(self._simulated.values(),
                          key=lambda c: (self.violation(c), c.number))
            return self._result(None, closest, baseline, [], t0)
        curve = self._tradeoff(chosen, u_map) if p.tradeoff else []
        # a level's candidate may meet every requirement and do better: the best of all
        chosen = self.best()
        self._slice(chosen)
        return self._result(chosen, chosen, baseline, curve, t0)

    def _refinements(self) -> None:
        ranked = sorted((c for c in self._simulated.values()
                         if self.feasible(c) and c.phase == "global"),
                        key=lambda c: (c.evaluation.objective, c.number))
        if not ranked:
            return
        starts = [ranked[0]]
        far = [c for c in ranked[1:] if np.linalg.norm(c.u - ranked[0].u)
               >= SECOND_START_DISTANCE]
        if far:
            starts.append(far[0])
        spent = self.evaluations
        left = self.problem.budget - spent
        for k, s in enumerate(starts):
            share = left - (self.evaluations - spent) if k == len(starts) - 1 \
                else int(0.6 * left)
            if share > 0:
                self._refine(s, share)

    def _result(self, chosen, closest, baseline, curve, t0) -> SearchResult:
        return SearchResult(chosen, closest, baseline, self.candidates, curve, self.level_unit,
                            self.evaluations, self.margin_evaluations,
                            time.perf_counter() - t0)


def _simplex(u0: np.ndarray) -> np.ndarray:
    """A Nelder-Mead start simplex at ``u0``: edges of SIMPLEX_EDGE along each axis,
    turned back where they would leave the box."""
    d = len(u0)
    s = np.repeat(np.clip(u0, 0.0, 1.0)[None], d + 1, axis=0)
    for i in range(d):
        step = SIMPLEX_EDGE if s[0, i] + SIMPLEX_EDGE <= 1.0 else -SIMPLEX_EDGE
        s[i + 1, i] += step
    return s
