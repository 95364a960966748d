"""A study file -> :class:`Study` -> :class:`Plan`: the design resolved and validated.

A study file is a scenario file plus ``[sweep]`` / ``[montecarlo]`` (see
:mod:`drillctl.study.design`), ``[storage]`` and ``[stability]`` (read by
:mod:`drillctl.spec.study`).

:func:`make_plan` resolves the design without resolving its points one by one:

* every combination of the design's *discrete* values (model, solver settings, controller
  kind ...: :mod:`drillctl.study.columns`) is one :class:`~drillctl.study.columns.Group`,
  validated through the spec loader once;
* every *continuous* column is validated whole: all the spec's rules on those keys are
  bounds on quantities that grow with each key (a positive ROP, K_dls or servo constant, a
  non-negative gain, offset or delay, an inclination - initial, or target = initial +
  offset - inside [1, 179] deg), so a scenario is valid at every point of a group when it is
  valid with every continuous key at its column minimum and with every one at its maximum.
  Those two corner scenarios are resolved per group; when one fails, the key and the first
  design point that breaks it are named.  Nothing runs before the whole design is valid.

:meth:`Plan.batch` then turns any slice of the design into a
:class:`~drillctl.study.columns.RunBatch` of arrays with its run ids hashed in bulk.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..acceptance import Criterion
from ..errors import SpecError
from ..kernels.registry import kernel
from ..packing import pack
from ..scenario import Scenario, StabilitySpec, Storage
from ..spec.criteria import parse_criteria
from ..spec.fields import SCHEMA, STUDY_SECTIONS, convert, field_unit, kind_of
from ..spec.scenario import scenario_from_raw
from ..spec.source import Source, apply_overrides, parse_toml, read_toml
from ..spec.study import parse_stability, parse_storage
from ..store.ids import canonical_json, spec_hash, study_id_for
from .columns import (
    Group,
    Layout,
    RunBatch,
    internal_columns,
    is_discrete,
    layout_of,
    written_values,
)
from .design import build_design
from .extension import check_overrides
from .points import Design, DesignRows, Parameter

__all__ = ["KERNEL_VERSION", "MAX_GROUPS", "Plan", "Study", "load_study", "make_plan",
           "point_scenarios", "run_payload", "study_from_text"]


@dataclass(frozen=True)
class Study:
    """A validated study: the base scenario, its design and storage policy."""

    name: str
    study_id: str
    file: str
    text: str
    spec_hash: str
    raw: Mapping[str, Any]
    source: Source
    scenario: Scenario
    design: Design | None
    storage: Storage
    overrides: Mapping[str, Any]
    stability: StabilitySpec = StabilitySpec()
    #: ``[criteria]``: what every run is accepted by (:mod:`drillctl.acceptance`).
    criteria: tuple[Criterion, ...] = ()

    @property
    def seed(self) -> int:
        return self.scenario.seed

    def __len__(self) -> int:
        return 1 if self.design is None else len(self.design)


def _kind_of(source: Source):
    def f(key: str) -> str:
        try:
            return kind_of(key)
        except SpecError as exc:  # build_design names the key ([sweep] or [montecarlo])
            raise SpecError(exc.message, file=source.name) from None

    return f


def _with_line(exc: SpecError, source: Source) -> SpecError:
    """The error with the line of its key in the file filled in where it can be found."""
    if exc.line is not None or not exc.key or exc.file not in (None, source.name):
        return exc
    return SpecError(exc.message, file=source.name, key=exc.key, line=source.line_of(exc.key))


def load_study(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Study:
    """Read and validate a study (or plain scenario) file, overrides applied.

    Raises
    ------
    SpecError
        For anything wrong in the file, before any run; for a ``--set`` on a key the design
        varies (:func:`drillctl.study.extension.check_overrides`).
    """
    raw, source = read_toml(path)
    return _study(raw, source, overrides)


def study_from_text(text: str, file: str, overrides: Mapping[str, Any] | None = None) -> Study:
    """A study from its file's text (a study record's ``spec_text``; ``file`` names it in
    messages), validated as :func:`load_study` validates a file.

    Raises
    ------
    SpecError
        As :func:`load_study`.
    """
    return _study(*parse_toml(text, file), overrides)


def _study(raw: dict, source: Source, overrides: Mapping[str, Any] | None) -> Study:
    overrides = dict(overrides or {})
    raw = apply_overrides(raw, overrides)
    base_raw = {k: v for k, v in raw.items() if k not in STUDY_SECTIONS}
    scen = scenario_from_raw(raw, source, overridden=set(overrides))
    storage = parse_storage(raw, source)
    design = None
    if "sweep" in raw or "montecarlo" in raw:
        try:
            design = build_design(
                raw.get("sweep"),
                raw.get("montecarlo"),
                seed=scen.seed,
                kind_of=_kind_of(source),
                file=source.name,
                field_unit=field_unit,
            )
        except SpecError as exc:
            raise _with_line(exc, source) from None
        check_overrides(overrides, {p.key for p in design.parameters})
    return Study(
        name=scen.name,
        study_id=study_id_for(scen.name),
        file=source.name,
        text=source.text,
        spec_hash=spec_hash(source.text),
        raw=base_raw,
        source=source,
        scenario=scen,
        design=design,
        storage=storage,
        overrides=overrides,
        stability=parse_stability(raw, source),
        criteria=parse_criteria(raw, source),
    )


def run_payload(scenario: Scenario) -> dict:
    """What determines the runs of a group besides their continuous values and seed (hashed
    into their run ids): the resolved scenario without its name and seed, and the drillctl
    model version."""
    return {"scenario": dataclasses.replace(scenario, name="", seed=0),
            "kernel_version": KERNEL_VERSION}


#: Bump when a kernel's numerics change, so stored runs are not mistaken for new ones.
#: 3: positions integrated in the kernels; 4: run ids hashed from a group's scenario, the
#: continuous values and the seed.
KERNEL_VERSION = 4
#: Most combinations of discrete design values (each is resolved and validated once).
MAX_GROUPS = 100_000


def _toml_value(p: Parameter, value: object) -> object:
    """A design value as the study file would write it (``"150.0 ft/hr"``)."""
    if p.unit is not None:
        return f"{float(value)!r} {p.unit}"
    return value.item() if isinstance(value, np.generic) else value


def _design_line(study: Study, key: str) -> tuple[str, int | None]:
    for section in ("sweep", "montecarlo.params"):
        line = study.source.line_of(f"{section}.{key}")
        if line is not None:
            return f"{section}.{key}", line
    return key, None


@dataclass(frozen=True)
class Plan:
    """A validated study, ready to be cut into batches.

    Attributes
    ----------
    study : Study
    design : Design
        The study's design (a one-point design for a plain scenario file).
    discrete : tuple of Parameter
        The discrete parameters; ``radix`` their number of levels.
    groups : tuple of Group
        One per combination of discrete levels (mixed radix, first parameter slowest).
    layout : Layout
        The continuous parameters and how they land in the kernel arrays.
    unique_level : dict
        Per grid key: whether each level is the first of its (internal) value; a grid point
        using a repeated value is a repeat of an earlier point and is not run again.
    """

    study: Study
    design: Design
    discrete: tuple[Parameter, ...]
    radix: tuple[int, ...]
    groups: tuple[Group, ...]
    layout: Layout
    unique_level: dict

    def __len__(self) -> int:
        return len(self.design)

    @property
    def n_unique(self) -> int:
        """Runs of the design without the repeated grid points."""
        grid = math.prod(int(self.unique_level[p.key].sum()) if p.key in self.unique_level
                         else len(a) for p, a in zip(self.design.grid_parameters,
                                                     self.design.axes, strict=True))
        return grid * self.design.n_samples

    @property
    def cost_per_run_s(self) -> float:
        """Rough kernel time of one run on one core [s] (the slowest group)."""
        return max(kernel(g.scenario.model).cost_s(g.scenario.solver) for g in self.groups)

    def group_ids(self, rows: DesignRows) -> np.ndarray:
        """Group of each row (mixed radix over the discrete parameters' levels)."""
        gid = np.zeros(len(rows), dtype=np.int64)
        for p, r in zip(self.discrete, self.radix, strict=True):
            gid = gid * r + rows.levels[p.key]
        return gid

    def rows(self, start: int, stop: int) -> DesignRows:
        rows = self.design.rows(start, stop)
        if self.study.design is None:  # a plain scenario: its run seed is the study seed
            rows = dataclasses.replace(rows, seed=np.full(len(rows), self.study.seed,
                                                          dtype=np.int64))
        return rows

    def batch(self, start: int, stop: int, done: frozenset | set = frozenset()
              ) -> tuple[RunBatch | None, int]:
        """The runs of design points ``[start, stop)`` still to do, and how many of them are
        stored already (``done``).  Repeated grid points are left out (not counted)."""
        rows = self.rows(start, stop)
        keep = np.ones(len(rows), dtype=bool)
        for key, first in self.unique_level.items():
            keep &= first[rows.levels[key]]
        if not keep.all():
            rows = rows.take(keep)
        gid = self.group_ids(rows)
        values = internal_columns(rows, self.layout.continuous)
        ids = self.run_ids(gid, values, rows.seed)
        todo = np.array([i not in done for i in ids], dtype=bool) if done else None
        n_done = 0 if todo is None else int(len(ids) - todo.sum())
        if todo is not None and not todo.all():
            rows, gid, values, ids = rows.take(todo), gid[todo], values[todo], ids[todo]
        if len(rows) == 0:
            return None, n_done
        used, group_of = np.unique(gid, return_inverse=True)
        return RunBatch(ids, rows, values, group_of.reshape(-1),
                        tuple(self.groups[g] for g in used)), n_done

    def run_ids(self, gid: np.ndarray, values: np.ndarray, seeds: np.ndarray) -> np.ndarray:
        """Content ids of runs: the first 16 hex digits of the SHA-256 of the group's digest,
        the runs' continuous values in internal units (float64 bytes) and their seeds
        (int64 bytes), one hash per run over one buffer built for the batch."""
        n = len(gid)
        buf = np.empty((n, values.shape[1] + 1), dtype=np.float64)
        buf[:, :-1] = values
        buf[:, -1] = seeds.view(np.float64)
        rows = memoryview(buf.tobytes()).cast("B")
        width = buf.shape[1] * 8
        heads = {g: hashlib.sha256(self.groups[g].digest) for g in np.unique(gid).tolist()}
        out = np.empty(n, dtype=object)
        for i, g in enumerate(gid.tolist()):  # the group's hash state, copied, plus the row
            h = heads[g].copy()
            h.update(rows[i * width:(i + 1) * width])
            out[i] = h.digest()[:8].hex()
        return out

    def runs_by_controller(self, chunk: int = 65536) -> dict[str, int]:
        """Runs of the design (repeats left out) per controller kind: the count of
        :attr:`n_unique` when the groups share one kind, else counted over the design's
        group ids slice by slice."""
        kinds = [g.scenario.controller.kind for g in self.groups]
        if len(set(kinds)) == 1:
            return {kinds[0]: self.n_unique}
        counts = np.zeros(len(self.groups), dtype=np.int64)
        for start in range(0, len(self), chunk):
            rows = self.rows(start, start + chunk)
            keep = np.ones(len(rows), dtype=bool)
            for key, first in self.unique_level.items():
                keep &= first[rows.levels[key]]
            counts += np.bincount(self.group_ids(rows)[keep], minlength=len(self.groups))
        out: dict[str, int] = {}
        for k, n in zip(kinds, counts.tolist(), strict=True):
            out[k] = out.get(k, 0) + n
        return out

    def run_ids_all(self, chunk: int = 65536) -> Iterator[str]:
        """Every run id of the plan, in design order (repeats left out)."""
        for start in range(0, len(self), chunk):
            b, _ = self.batch(start, start + chunk)
            if b is not None:
                yield from b.run_id.tolist()


def point_scenarios(study: Study, start: int = 0, stop: int | None = None
                    ) -> Iterator[Scenario]:
    """The scenarios of design points ``[start, stop)``, each resolved from the study file
    with the point's values written into it as text (``"150.0 ft/hr"``), as a user would.

    For inspection and tests (one spec resolution per point): a sweep never builds them,
    its workers pack the design columns straight into kernel arrays.
    """
    design = study.design or Design((), (), (), 1, 1, study.seed)
    stop = len(design) if stop is None else min(stop, len(design))
    rows = design.rows(start, stop)
    for i in range(len(rows)):
        ov = {p.key: _toml_value(p, rows.values[p.key][i]) for p in design.parameters}
        scen = scenario_from_raw(apply_overrides(study.raw, ov), study.source,
                                 overridden=set(study.overrides))
        yield scen if study.design is None else dataclasses.replace(scen,
                                                                    seed=int(rows.seed[i]))


def make_plan(study: Study) -> Plan:
    """Resolve and validate a study's design (see the module docstring).

    Raises
    ------
    SpecError
        For a combination of discrete values or a column extreme that makes an invalid
        scenario, naming the key and the design point; for a continuous distribution on a
        discrete key; for more than :data:`MAX_GROUPS` combinations.
    """
    design = study.design or Design((), (), (), 1, 1, study.seed)
    on_plan = "plan" in study.raw
    discrete = tuple(p for p in design.parameters if is_discrete(p, on_plan))
    continuous = tuple(p for p in design.parameters if not is_discrete(p, on_plan))
    levels = []
    for p in discrete:
        lv = design.levels(p.key)
        if lv is None:
            key, line = _design_line(study, p.key)
            raise SpecError(
                f"{p.key} is resolved per value (it sets the model, the solver, the formation "
                "draws or a named option); give it a list under [sweep] or dist = \"choice\" "
                "under [montecarlo.params], not a continuous distribution",
                file=study.source.name, key=key, line=line)
        levels.append(lv)
    radix = tuple(len(lv) for lv in levels)
    n_groups = math.prod(radix)
    if n_groups > MAX_GROUPS:
        raise SpecError(f"the design has {n_groups:,} combinations of discrete values "
                        f"({', '.join(p.key for p in discrete)}); at most {MAX_GROUPS:,}",
                        file=study.source.name, key="sweep")
    layout = layout_of(continuous, study.raw, lambda ch: _offset(study, ch))
    corners = _corners(design, continuous)
    groups = []
    for combo in itertools.product(*(range(r) for r in radix)):
        ov = {p.key: _toml_value(p, lv[k]) for p, lv, k in zip(discrete, levels, combo,
                                                               strict=True)}
        scen = _resolve(study, ov, design, discrete, combo)
        for low, corner in corners:
            _check_corner(study, scen, ov, low, corner, design, continuous, discrete, combo)
        digest = hashlib.sha256(canonical_json(run_payload(scen)).encode()).digest()
        groups.append(Group(scen, pack([scen]), digest,
                            written_values(apply_overrides(study.raw, ov))))
    unique = {}
    for p, axis in zip(design.grid_parameters, design.axes, strict=True):
        vals = [float(v) * p.factor if p.unit is not None else v for v in axis]
        seen: dict = {}
        first = np.array([seen.setdefault(v, k) == k for k, v in enumerate(vals)], dtype=bool)
        if not first.all():
            unique[p.key] = first
    return Plan(study, design, discrete, radix, tuple(groups), layout, unique)


def _offset(study: Study, ch: str) -> float:
    raw = study.raw.get("target", {}).get(f"{ch}_offset")
    return 0.0 if raw is None else convert(raw, SCHEMA["target"][f"{ch}_offset"])


def _corners(design: Design, continuous: tuple[Parameter, ...]) -> list[tuple[bool, dict]]:
    """(low, values): every continuous key at its column minimum, then at its maximum."""
    if not continuous:
        return []
    ext = {p.key: design.extremes(p.key) for p in continuous}
    return [(True, {p.key: ext[p.key][0] for p in continuous}),
            (False, {p.key: ext[p.key][2] for p in continuous})]


def _first_point(design: Design, discrete, combo, key: str | None = None, level: int = 0,
                 sample: int = 0) -> int:
    """Index of the first design point with the discrete grid levels of ``combo`` (and
    grid ``key`` at ``level``); Monte Carlo discrete levels are not located (sample 0)."""
    if not design.axes:
        return sample
    at = dict(zip([p.key for p in discrete], combo, strict=True))
    if key is not None:
        at[key] = level
    multi = [at.get(p.key, 0) for p in design.grid_parameters]
    g = int(np.ravel_multi_index(multi, tuple(len(a) for a in design.axes)))
    return g * design.n_samples + sample


def _resolve(study: Study, ov: dict, design: Design, discrete, combo, base=None,
             point: int | None = None) -> Scenario:
    """The scenario of the file with ``ov`` written into it (SpecError names the point)."""
    base = base or study.scenario
    try:
        raw = apply_overrides(study.raw, ov)
        return scenario_from_raw(raw, study.source, overridden=set(study.overrides), base=base,
                                 changed=frozenset(k.split(".", 1)[0] for k in ov))
    except SpecError as exc:
        point = _first_point(design, discrete, combo) if point is None else point
        where = ", ".join(f"{k} = {v!r}" for k, v in ov.items())
        key, line = exc.key, None
        if exc.key in ov:  # the design key that made the point invalid, where the file sets it
            key, line = _design_line(study, exc.key)
        raise SpecError(f"design point {point} ({where}) is invalid: {exc.message}",
                        file=study.source.name, key=key, line=line) from None


def _check_corner(study: Study, scen: Scenario, ov: dict, low: bool, corner: dict,
                  design: Design, continuous, discrete, combo) -> None:
    """Validate a group at one corner; on failure find the key and point that break it."""
    full = {**ov, **{p.key: _toml_value(p, corner[p.key]) for p in continuous}}
    try:
        scenario_from_raw(apply_overrides(study.raw, full), study.source,
                          overridden=set(study.overrides), base=scen,
                          changed=frozenset(k.split(".", 1)[0] for k in full))
        return
    except SpecError:
        pass
    # the key that breaks it alone, at its drawn extreme (a distribution's bound may be
    # beyond every draw), at the first point that has that value
    for p in continuous:
        lo, arg_lo, hi, arg_hi = design.extremes(p.key, exact=True)
        value, arg = (lo, arg_lo) if low else (hi, arg_hi)
        if p.source == "grid":
            point = _first_point(design, discrete, combo, p.key, arg)
        else:
            point = _first_point(design, discrete, combo, sample=arg)
        _resolve(study, {**ov, p.key: _toml_value(p, value)}, design, discrete, combo,
                 base=scen, point=point)
    # no key alone: the combination at the drawn extremes (or the bounds were the problem)
    exact = {p.key: design.extremes(p.key, exact=True)[0 if low else 2] for p in continuous}
    _resolve(study, {**ov, **{p.key: _toml_value(p, exact[p.key]) for p in continuous}},
             design, discrete, combo, base=scen, point=None)
