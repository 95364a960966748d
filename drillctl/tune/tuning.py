"""A tuning from a study file to its result: :func:`load_tuning`, :func:`run_tuning`.

:func:`load_tuning` reads the study once (:func:`drillctl.study.plan.load_study`), its
``[tune]`` (:func:`drillctl.tune.problem.parse_tuning`) and plans its design (the operating
envelope, :func:`drillctl.study.plan.make_plan`), and checks that the candidates at both
corners of the search box are valid scenarios, so that nothing runs before the whole
problem is known to be valid.  :func:`run_tuning` builds the envelope, runs the search
(:mod:`drillctl.tune.search`) and returns a :class:`TuneResult`: the chosen values, their
objective against the study's own values, the margins and the requirement that binds
(where), and everything the tuning evaluated (what the store keeps and the report draws).
"""

from __future__ import annotations

import datetime as dt
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import schema
from ..errors import SpecError
from ..plain import plain
from ..spec.source import apply_overrides, read_toml
from ..study.extension import check_overrides
from ..study.plan import Plan, Study, load_study, make_plan
from .envelope import LOOPS, Envelope, build_envelope
from .objective import MonteCarlo, candidate_study
from .problem import TuneProblem, parse_tuning
from .requirements import slacks, violation
from .search import Candidate, Search, SearchResult

__all__ = ["TuneResult", "Tuning", "load_tuning", "run_tuning"]

LOOP_WORDS = {"inc": "inclination", "azi": "azimuth"}


@dataclass(frozen=True)
class Tuning:
    """A study read for tuning: the study, its ``[tune]`` and its planned design."""

    study: Study
    problem: TuneProblem
    plan: Plan


def load_tuning(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Tuning:
    """Read and validate a study for ``drillctl tune`` (module docstring).

    Raises
    ------
    SpecError
        For anything wrong in the file, ``[tune]`` included (before anything runs).
    """
    study = load_study(path, overrides)
    design_keys = frozenset() if study.design is None else frozenset(
        p.key for p in study.design.parameters)
    check_overrides(study.overrides, design_keys)
    raw, source = read_toml(path)
    raw = apply_overrides(raw, dict(overrides or {}))
    problem = parse_tuning(raw, source, study.scenario, design_keys)
    if "controller.domain" in design_keys and any(
            p.key in ("controller.kii", "controller.kia") for p in problem.params):
        key = next(p.key for p in problem.params if p.key in ("controller.kii",
                                                                "controller.kia"))
        raise SpecError("the design varies controller.domain, so an integral gain has a "
                        "unit per domain: tune it in a study of one domain",
                        file=source.name, key=f"tune.params.{key}",
                        line=source.line_of(f"tune.params.{key}"))
    for corner in ("low", "high"):
        x = [getattr(p, corner) for p in problem.params]
        try:
            make_plan(candidate_study(study, problem.overrides(x)))
        except SpecError as exc:
            key = exc.key if exc.key in problem.keys else problem.keys[0]
            raise SpecError(f"the candidate with every tuned key at its {corner} bound is "
                            f"not a valid study: {exc.message}", file=source.name,
                            key=f"tune.params.{key}",
                            line=source.line_of(f"tune.params.{key}")) from None
    return Tuning(study, problem, make_plan(study))


@dataclass(frozen=True)
class TuneResult:
    """What a tuning found (the CLI renders it; the store keeps it).

    Attributes
    ----------
    tuning : Tuning
    search : SearchResult
    envelope : Envelope
    started : str
        ISO 8601 UTC time the tuning started.
    """

    tuning: Tuning
    search: SearchResult
    envelope: Envelope
    started: str

    @property
    def feasible(self) -> bool:
        return self.search.chosen is not None

    @property
    def exit_code(self) -> int:
        return 0 if self.feasible else 1

    @property
    def problem(self) -> TuneProblem:
        return self.tuning.problem

    def params(self, c: Candidate) -> dict[str, float | str]:
        """A candidate's values by key, tied keys included: numbers for dimensionless keys,
        ``"<repr> <unit>"`` otherwise (full precision)."""
        return dict(c.overrides)

    def binding(self, c: Candidate) -> tuple[str, float]:
        """The requirement with the least slack at ``c`` and that slack."""
        s = {k: float(v[0]) for k, v in slacks(self.problem, c.margins).items()}
        if c.evaluation is not None:
            for r, stat in zip(self.problem.stats, c.evaluation.requirements, strict=True):
                over = (r.bound - stat) if r.sense == "max" else (stat - r.bound)
                s[f"{r.statistic.name}({r.metric})"] = over / max(abs(r.bound), 1e-12) \
                    if math.isfinite(over) else -1.0
        name = min(s, key=lambda k: (s[k], k))
        return name, s[name]

    def worst_point(self, c: Candidate, requirement: str) -> dict | None:
        """The design point (index, loop, design values in the study's units) where a
        margin requirement is tightest at ``c``; None for a statistic requirement."""
        if requirement == "stability":
            column = "stability"
        else:
            r = self.problem.requirement(requirement)
            if r is None:
                return None
            column = r.column
        pos = int(c.margins.worst[column][0])
        index = int(self.envelope.point_index[pos])
        out: dict[str, Any] = {"index": index,
                               "loop": LOOP_WORDS[LOOPS[int(c.margins.worst_loop[column][0])]]}
        design = self.tuning.plan.design
        if design.parameters:
            rows = design.take(np.array([index]))
            for p in design.parameters:
                v = rows.values[p.key][0]
                out[p.key] = f"{float(v)!r} {p.unit}" if p.unit is not None else (
                    v.item() if isinstance(v, np.generic) else v)
        return out

    def margins(self, c: Candidate) -> dict[str, Any]:
        m = c.margins
        name, _ = self.binding(c)
        return {"delay_margin_ft": float(m.delay_margin_ft[0]),
                "delay_margin_min": float(m.delay_margin_min[0]),
                "phase_margin_deg": float(m.phase_margin_deg[0]),
                "gain_margin": float(m.gain_margin[0]),
                "binding": name, "worst_point": self.worst_point(c, name),
                "loops": self.problem.loops}

    def message(self) -> str:
        """Why no candidate is feasible (empty when one is)."""
        if self.feasible:
            return ""
        c = self.search.closest
        name, _ = self.binding(c)
        values = ", ".join(f"{k} = {v}" for k, v in self.params(c).items())
        where = self.worst_point(c, name)
        at = ""
        if where is not None:
            shown = {k: v for k, v in where.items() if k not in ("index", "loop")}
            at = (f" at design point {where['index']}"
                  + (f" ({', '.join(f'{k} = {v}' for k, v in shown.items())})" if shown else "")
                  + f", {where['loop']} loop")
        r = self.problem.requirement(name)
        if r is not None:
            got = float(c.margins.field(r.column)[0])
            return (f"no values of {', '.join(self.problem.keys)} within the bounds give "
                    f"{name.replace('_', ' ')} >= {r.text} at every design point; the best "
                    f"is {got:.4g} {r.unit}{at}, with {values}").replace(" ;", ";")
        if name == "stability":
            return (f"no values of {', '.join(self.problem.keys)} within the bounds keep "
                    f"every loop stable with its delay{at}; the closest: {values}")
        ev = c.evaluation
        if ev is not None and ev.not_ok:
            return (f"no candidate ran every run ok; the closest ({values}) has {ev.not_ok} "
                    f"of {ev.runs} runs not ok, first {ev.message}")
        for r, stat in zip(self.problem.stats, () if ev is None else ev.requirements,
                           strict=False):
            if f"{r.statistic.name}({r.metric})" == name:
                sign = "<=" if r.sense == "max" else ">="
                return (f"no values of {', '.join(self.problem.keys)} within the bounds give "
                        f"{name} {sign} {r.text} over the design's runs; the best found is "
                        f"{stat:.4g}, with {values}")
        return (f"no values of {', '.join(self.problem.keys)} within the bounds meet "
                f"{name}; the closest: {values}")

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``drillctl tune --json`` (non-finite numbers as None)."""
        s = self.search
        c = s.closest
        p = self.problem
        ev = c.evaluation
        base = s.baseline.evaluation
        return plain({
            "study": self.tuning.study.study_id,
            "params": self.params(c),
            "objective": {"metric": p.objective.metric, "statistic": p.objective.statistic.name,
                          "unit": p.objective.unit,
                          "value": None if ev is None else _number(ev.objective),
                          "baseline": None if base is None else _number(base.objective),
                          "baseline_params": self.params(s.baseline),
                          "baseline_feasible": self.search_feasible(s.baseline)},
            "margins": self.margins(c),
            "requirements": self.requirements(c),
            "feasible": self.feasible,
            "message": self.message(),
            "evaluations": s.evaluations,
            "margin_evaluations": s.margin_evaluations,
            "tradeoff": [{f"delay_margin_{s.tradeoff_unit}": level,
                          "objective": None if b is None else _number(b.evaluation.objective),
                          "params": None if b is None else self.params(b)}
                         for level, b in s.tradeoff],
            "wall_s": s.wall_s,
        })

    def requirements(self, c: Candidate) -> list[dict[str, Any]]:
        """Each requirement, its bound as written, and its value at ``c`` (a margin: the
        smallest over the design in the requirement's unit; a statistic: over the runs,
        None when ``c`` was not simulated)."""
        p = self.problem
        out = [{"requirement": r.name, "at_least": r.text,
                "value": float(c.margins.field(r.column)[0]), "unit": r.unit}
               for r in p.margins]
        stats = (None,) * len(p.stats) if c.evaluation is None else c.evaluation.requirements
        for r, v in zip(p.stats, stats, strict=True):
            out.append({"requirement": f"{r.statistic.name}({r.metric})",
                        f"at_{'most' if r.sense == 'max' else 'least'}": r.text,
                        "value": None if v is None else float(v),
                        "unit": schema.column(r.metric).unit})
        return out

    def search_feasible(self, c: Candidate) -> bool:
        """Whether a simulated candidate meets every requirement."""
        return c.evaluation is not None and violation(self.problem, c) == 0.0


def _number(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def run_tuning(tuning: Tuning, jobs: int = -1, progress: Callable | None = None
               ) -> TuneResult:
    """Run a tuning (module docstring); ``progress(phase, evaluations, best)`` is called
    after every Monte Carlo step."""
    started = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    envelope = build_envelope(tuning.plan, tuning.problem.loops)
    with MonteCarlo(tuning.study, tuning.problem, jobs) as mc:
        result = Search(tuning.problem, envelope, mc, tuning.study.seed, progress).run()
    return TuneResult(tuning, result, envelope, started)
