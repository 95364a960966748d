"""Study designs: a grid sweep times Monte Carlo samples, as a lazy sequence of points.

A study file is a scenario plus a design (issue 3, "Study definitions")::

    [sweep]                       # grid: cartesian product of every listed key
    tool.rop = ["100 ft/hr", "200 ft/hr", "300 ft/hr"]
    tool.sensor_offset = { start = "0 ft", stop = "30 ft", num = 7 }
    controller.kind = ["pi", "qbpi"]

    [montecarlo]
    samples = 500
    method = "lhs"                # "random" | "lhs" | "sobol" | "saltelli"
    [montecarlo.params]
    disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", std = "0.1 deg/100ft" }
    tool.rop = { dist = "lognormal", median = "150 ft/hr", sigma = 0.3 }

:func:`build_design` turns the two parsed tables into a :class:`Design`.

Grid forms (under ``[sweep]``)
------------------------------
* a list of values, kept in the order given;
* ``{start, stop, num}``: ``num`` points from ``start`` to ``stop``, both included;
* ``{start, stop, step}``: ``start + i*step`` up to ``stop``; ``stop`` itself is included
  (exactly) when it lies on the grid within 1e-9 relative to the number of steps;
* ``spacing = "log"`` makes either form geometric: ``num`` points of ``np.geomspace``, or
  ``start * step**i`` with ``step`` a bare ratio (a number > 0, != 1).

Distributions (under ``[montecarlo.params]``): see :data:`DISTRIBUTIONS`; a bare interval
``{low, high}`` without ``dist`` is uniform.  Keys of kind ``int``, ``bool`` or ``str`` take
``dist = "choice"`` only.

Units
-----
Every value of one key is expressed in the unit of the *first* unit-ful value given for that
key (``start = "0 ft"`` -> ``"ft"``; ``mean = "0.5 deg/100ft"`` -> ``"deg/100ft"``), the unit
text being what follows the leading number.  Values written in that same unit keep their
literal number exactly; others are converted (to within one rounding).  Magnitudes in the
design are in that unit, and :meth:`Design.overrides` writes them back as ``"150.0 ft/hr"``
with ``repr(float)``, which reads back to the same internal value.

Design and randomness
---------------------
Point ``index = grid_index * n_samples + sample_index``: the grid is the outer loop, in the
order of ``itertools.product`` over the keys as written (first key slowest).  Every grid point
sees the same Monte Carlo samples (common random numbers): sample ``j`` has the same values
*and* the same run seed at every grid point.

All randomness comes from ``root = numpy.random.SeedSequence(seed)`` (``seed = 0`` is a seed
like any other).  With ``children = root.spawn(1 + n_samples)``:

* ``children[0]`` seeds the sampler (``numpy.random.default_rng(children[0])``, also given
  to the scipy.stats.qmc engines);
* ``children[1 + j]`` gives the run seed of sample ``j``: its ``generate_state(2, uint32)``
  words ``(w0, w1)`` combined as ``(w1 << 32 | w0) & (2**63 - 1)``, a Python int that fits a
  signed 64-bit column.  A run uses ``numpy.random.default_rng(point.seed)``.

``children[i]`` equals ``SeedSequence(seed, spawn_key=(i,))``, which is how seeds are computed
here, lazily, so that a design of 10**6 points costs only its sample arrays to plan.

Sampling methods (:data:`METHODS`): ``"random"`` draws uniforms from the generator, ``"lhs"``
uses ``scipy.stats.qmc.LatinHypercube`` and ``"sobol"`` a scrambled ``scipy.stats.qmc.Sobol``.
Sobol points are balanced only for a power of 2: ``random_base2(m)`` is used with
``2**m >= n`` and the first ``n`` points are kept, which are the points ``Sobol.random(n)``
would give, without its warning.  Uniforms are clipped to ``[2**-53, 1 - 2**-53]`` and mapped
through each distribution's ppf (scipy.stats); ``choice`` maps the uniform to an index through
the cumulative weights.

Saltelli designs (Sobol' sensitivity indices)
---------------------------------------------
``method = "saltelli"`` plans the sample structure that ``scipy.stats.sobol_indices`` needs
(Saltelli et al. 2010, Comput. Phys. Commun. 181, 259-270).  ``samples = n`` is then the
*base* sample size and must be a power of 2.  With ``d`` sampled keys (in file order) one
scrambled ``scipy.stats.qmc.Sobol`` sequence of dimension ``2 d`` gives ``n`` points
(``random_base2``, seeded from ``children[0]`` as above); ``A`` is its first ``d`` columns,
``B`` its last ``d``, and ``AB_i`` is ``A`` with column ``i`` taken from ``B``.  The design's
samples are, in this order, the ``n`` rows of ``A``, the ``n`` rows of ``B``, then
``AB_0, ..., AB_{d-1}`` (``n`` rows each): ``n_samples = n (d + 2)``, so sample ``j`` is in
block ``j // n`` (0: A, 1: B, 2 + i: AB_i) at row ``j % n``.  Every sample is mapped through
the ppf, gets its own run seed and is crossed with every grid point as for the other
methods; :attr:`Design.saltelli` gives ``(n, d, keys)``.  ``choice`` keys may take part
(their index is a ppf of the uniform like any other).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import SpecError
from ..units import KINDS, parse_quantity
from .sampling import DISTRIBUTIONS, METHODS, Distribution, ppf, uniforms

__all__ = ["DISTRIBUTIONS", "METHODS", "Design", "DesignPoint", "DesignPoints", "Distribution",
           "Parameter", "build_design", "ppf", "run_seed", "uniforms"]

#: Kinds of parameter without a unit (besides the unit-ful kinds of ``drillctl.units.KINDS``).
PLAIN_KINDS = ("float", "int", "bool", "str")
#: Fields of a grid range.
GRID_FIELDS = ("start", "stop", "num", "step", "spacing")
SPACINGS = ("linear", "log")
#: Keys the design itself fills in (columns of :meth:`Design.to_frame`).
RESERVED_KEYS = ("index", "grid_index", "sample_index", "seed")
#: Largest number of points of one grid axis (a guard against a mistyped step).
MAX_AXIS_POINTS = 10_000_000

_MONTECARLO_FIELDS = ("samples", "method", "params")
_SPEC_FIELDS = frozenset(GRID_FIELDS) | {"dist"} | {
    f for req, opt in DISTRIBUTIONS.values() for f in req + opt
}
_SEED_MASK = (1 << 63) - 1
_NUMBER = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class Parameter:
    """One varied scenario key.

    Attributes
    ----------
    key : str
        Dotted scenario key, e.g. ``"tool.rop"``.
    kind : str
        One of ``drillctl.units.KINDS`` or :data:`PLAIN_KINDS`.
    unit : str or None
        Unit of the magnitudes in the design (the first unit given), None for plain kinds.
    source : {"grid", "montecarlo"}
    """

    key: str
    kind: str
    unit: str | None
    source: str


@dataclass(frozen=True, slots=True)
class DesignPoint:
    """One run of a study.

    Attributes
    ----------
    index, grid_index, sample_index : int
        ``index = grid_index * n_samples + sample_index``.
    seed : int
        Run seed in ``[0, 2**63)`` (see the module docstring).
    values : tuple of (str, object)
        ``(key, value)`` per parameter, in :attr:`Design.parameters` order: a float magnitude
        in the parameter's unit, or the raw str/bool/int/float of a plain key.
    """

    index: int
    grid_index: int
    sample_index: int
    seed: int
    values: tuple[tuple[str, object], ...]


def run_seed(study_seed: int, sample_index: int) -> int:
    """Run seed of Monte Carlo sample ``sample_index`` (the same at every grid point).

    It is ``SeedSequence(study_seed).spawn(1 + n)[1 + sample_index]``'s two first uint32
    words as one int, masked to 63 bits.
    """
    words = np.random.SeedSequence(study_seed, spawn_key=(1 + sample_index,)).generate_state(
        2, dtype=np.uint32
    )
    return ((int(words[1]) << 32) | int(words[0])) & _SEED_MASK


class DesignPoints(Sequence):
    """Immutable, lazy sequence of :class:`DesignPoint`.

    Holds one tuple of values per grid axis and one array per Monte Carlo parameter
    (``O(n_grid_axes + n_samples)`` memory); a point is built when it is asked for.
    """

    __slots__ = ("_grid_keys", "_axes", "_sample_keys", "_columns", "_study_seed", "_n_samples")

    def __init__(
        self,
        grid_keys: tuple[str, ...],
        axes: tuple[tuple[object, ...], ...],
        sample_keys: tuple[str, ...],
        columns: tuple[tuple[tuple[object, ...] | None, np.ndarray], ...],
        study_seed: int,
        n_samples: int,
    ):
        for _, arr in columns:
            arr.flags.writeable = False
        self._grid_keys = grid_keys
        self._axes = axes
        self._sample_keys = sample_keys
        self._columns = columns  # (choice values or None, magnitudes or choice indices)
        self._study_seed = study_seed
        self._n_samples = n_samples

    @property
    def n_grid(self) -> int:
        return math.prod(len(a) for a in self._axes)

    def __len__(self) -> int:
        return self.n_grid * self._n_samples

    def __getitem__(self, i):
        n = len(self)
        if isinstance(i, slice):
            seeds: dict[int, int] = {}
            return tuple(self._point(j, seeds) for j in range(*i.indices(n)))
        i = int(i)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"design point {i} out of range (design has {n} points)")
        return self._point(i, {})

    def __iter__(self) -> Iterator[DesignPoint]:
        seeds: dict[int, int] = {}  # each sample's seed is computed once, not once per point
        for i in range(len(self)):
            yield self._point(i, seeds)

    def _point(self, i: int, seeds: dict[int, int]) -> DesignPoint:
        g, s = divmod(i, self._n_samples)
        values: list[tuple[str, object]] = [("", None)] * len(self._axes)
        rest = g
        for a in range(len(self._axes) - 1, -1, -1):  # last key fastest
            rest, k = divmod(rest, len(self._axes[a]))
            values[a] = (self._grid_keys[a], self._axes[a][k])
        for key, (choices, arr) in zip(self._sample_keys, self._columns, strict=True):
            values.append((key, choices[int(arr[s])] if choices is not None else float(arr[s])))
        seed = seeds.get(s)
        if seed is None:
            seed = seeds[s] = run_seed(self._study_seed, s)
        return DesignPoint(i, g, s, seed, tuple(values))

    def grid_columns(self, grid_index: np.ndarray) -> list[np.ndarray]:
        """Value of each grid key at the given grid indices, one array per key."""
        if not self._axes:
            return []
        sub = np.unravel_index(grid_index, tuple(len(a) for a in self._axes))
        return [_as_array(a)[k] for a, k in zip(self._axes, sub, strict=True)]

    def sample_columns(self, sample_index: np.ndarray) -> list[np.ndarray]:
        """Value of each Monte Carlo key at the given sample indices, one array per key."""
        return [
            _as_array(choices)[arr[sample_index]] if choices is not None else arr[sample_index]
            for choices, arr in self._columns
        ]

    def seeds(self, sample_index: np.ndarray) -> np.ndarray:
        """Run seeds (int64) of the given sample indices (computed once per distinct one)."""
        unique, inverse = np.unique(sample_index, return_inverse=True)
        table = np.array([run_seed(self._study_seed, int(s)) for s in unique], dtype=np.int64)
        return table[inverse]

    def _args(self):
        return (self._grid_keys, self._axes, self._sample_keys, self._columns,
                self._study_seed, self._n_samples)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DesignPoints):
            return NotImplemented
        mine, theirs = self._args(), other._args()
        return (mine[:3] + mine[4:]) == (theirs[:3] + theirs[4:]) and all(
            c1 == c2 and a1.dtype == a2.dtype and np.array_equal(a1, a2)
            for (c1, a1), (c2, a2) in zip(mine[3], theirs[3], strict=True)
        )

    __hash__ = None  # type: ignore[assignment]

    def __reduce__(self):
        return (DesignPoints, self._args())

    def __repr__(self) -> str:
        return f"<DesignPoints: {len(self)} points ({self.n_grid} grid x {self._n_samples})>"


def _as_array(values: tuple[object, ...]) -> np.ndarray:
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)
    return np.array(values)


@dataclass(frozen=True)
class Design:
    """Every grid point times the same Monte Carlo samples.

    Attributes
    ----------
    parameters : tuple of Parameter
        Grid keys first (in file order), then Monte Carlo keys.
    points : DesignPoints
        ``n_grid * n_samples`` points, grid-major.
    n_grid, n_samples : int
    seed : int
        The study seed.
    method : str or None
        Sampling method, None without ``[montecarlo]``.
    """

    parameters: tuple[Parameter, ...]
    points: DesignPoints
    n_grid: int
    n_samples: int
    seed: int
    method: str | None = None

    def __len__(self) -> int:
        return self.n_grid * self.n_samples

    @property
    def sections(self) -> frozenset[str]:
        """Scenario sections the design changes (``"tool"`` for ``tool.rop``)."""
        return frozenset(p.key.split(".", 1)[0] for p in self.parameters)

    @property
    def saltelli(self) -> tuple[int, int, tuple[str, ...]] | None:
        """Block structure of a ``method = "saltelli"`` design, else None.

        Returns
        -------
        (n, d, keys) : tuple or None
            Base sample size ``n``, number ``d`` of sampled keys and those keys in column
            order; samples ``[0, n)`` are A, ``[n, 2n)`` B and ``[(2 + i) n, (3 + i) n)``
            AB_i (module docstring).
        """
        if self.method != "saltelli":
            return None
        keys = tuple(p.key for p in self.parameters if p.source == "montecarlo")
        return self.n_samples // (len(keys) + 2), len(keys), keys

    def overrides(self, point: DesignPoint) -> dict[str, object]:
        """Scenario overrides of one point, as TOML-ready values.

        Unit-ful values become strings ``"<repr(float)> <unit>"`` (e.g. ``"150.0 ft/hr"``),
        which parse back to exactly the same value; plain values are returned as they are.
        """
        out: dict[str, object] = {}
        for param, (key, value) in zip(self.parameters, point.values, strict=True):
            out[key] = f"{float(value)!r} {param.unit}" if param.unit is not None else value
        return out

    def head(self, k: int = 5) -> list[dict[str, object]]:
        """The first ``k`` points, for display: one JSON-ready dict per point.

        Each holds ``index, grid_index, sample_index, seed`` and the point's
        :meth:`overrides` (values with their units, e.g. ``"150.0 ft/hr"``).
        """
        return [
            {"index": p.index, "grid_index": p.grid_index, "sample_index": p.sample_index,
             "seed": p.seed, **self.overrides(p)}
            for p in self.points[: max(k, 0)]
        ]

    def to_frame(self) -> pd.DataFrame:
        """One row per point: ``index, grid_index, sample_index, seed`` and one column per key.

        Magnitudes are in each parameter's unit (:attr:`Parameter.unit`).
        """
        return self._frame(np.arange(len(self), dtype=np.int64))

    def _frame(self, index: np.ndarray) -> pd.DataFrame:
        g, s = np.divmod(index, self.n_samples)
        data: dict[str, object] = {
            "index": index,
            "grid_index": g,
            "sample_index": s,
            "seed": self.points.seeds(s),
        }
        columns = self.points.grid_columns(g) + self.points.sample_columns(s)
        for param, col in zip(self.parameters, columns, strict=True):
            data[param.key] = col
        return pd.DataFrame(data)


# --------------------------------------------------------------------------- validation


def _error(message: str, file: str, key: str) -> SpecError:
    return SpecError(message, file=file, key=key)


class _Converter:
    """Turns the values of one key into magnitudes in its first unit, or plain values."""

    def __init__(self, kind: str, file: str, key: str):
        self.kind, self.file, self.key = kind, file, key
        self.unit: str | None = None
        self._factor = 1.0  # internal magnitude of one `unit`

    @property
    def has_unit(self) -> bool:
        return self.kind in KINDS

    def fail(self, message: str) -> SpecError:
        return _error(message, self.file, self.key)

    def value(self, value: object, what: str) -> object:
        """A value of the key: a float magnitude in ``self.unit`` or a plain value."""
        if self.has_unit:
            return self.quantity(value, what)
        return self.plain(value, self.kind, what)

    def quantity(self, value: object, what: str) -> float:
        try:
            internal = parse_quantity(value, self.kind)
        except SpecError as exc:
            raise self.fail(f"{what}: {exc.message}") from None
        match = _NUMBER.match(value)  # parse_quantity accepted it, so it is a str
        number, unit = (float(match[1]), match[2]) if match and match[2] else (1.0, value.strip())
        if self.unit is None:
            self.unit = unit
            self._factor = parse_quantity("1 " + unit, self.kind)
            return number
        if unit == self.unit:
            return number
        return internal / self._factor

    def plain(self, value: object, kind: str, what: str) -> object:
        if kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(f"{what}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise self.fail(f"{what}: expected a finite number, got {value!r}")
            return float(value)
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(f"{what}: expected an integer, got {value!r}")
            return value
        if kind == "bool":
            if not isinstance(value, bool):
                raise self.fail(f"{what}: expected true or false, got {value!r}")
            return value
        if not isinstance(value, str):
            raise self.fail(f"{what}: expected a string, got {value!r}")
        return value

    def number(self, value: object, what: str) -> float:
        """A numeric field (range bound, distribution parameter): float in ``self.unit``."""
        if self.kind in ("bool", "str"):
            raise self.fail(f"a {self.kind} key takes a list of values (sweep) or "
                            f'dist = "choice" (montecarlo), not {what}')
        return float(self.value(value, what))


def _flatten(table: Mapping, prefix: str, section: str, file: str) -> list[tuple[str, object]]:
    """Dotted keys down to a leaf: a list, a non-table, or a table with spec fields."""
    out: list[tuple[str, object]] = []
    for name, value in table.items():
        key = f"{prefix}{name}"
        if isinstance(value, Mapping) and not (_SPEC_FIELDS & set(value)):
            if not value:
                raise _error("empty table; expected values for this key", file, section + key)
            out.extend(_flatten(value, key + ".", section, file))
        else:
            out.append((key, value))
    return out


def _kind(kind_of: Callable[[str], str], key: str, full_key: str, file: str) -> str:
    if key in RESERVED_KEYS:
        raise _error(
            f"{key!r} is set by the study design itself (each run's seed derives from the "
            "study seed) and cannot be swept or sampled",
            file,
            full_key,
        )
    try:
        kind = kind_of(key)
    except SpecError as exc:
        raise SpecError(exc.message, file=exc.file or file, key=full_key, line=exc.line) from None
    if kind not in KINDS and kind not in PLAIN_KINDS:
        raise ValueError(f"kind_of({key!r}) returned unknown kind {kind!r}")
    return kind


def _grid_axis(spec: object, conv: _Converter) -> tuple[object, ...]:
    """The values of one swept key."""
    if isinstance(spec, list):
        if not spec:
            raise conv.fail("empty grid: expected a non-empty list of values")
        return tuple(conv.value(v, f"value {i + 1}") for i, v in enumerate(spec))
    if not isinstance(spec, Mapping):
        raise conv.fail(
            f"expected a list of values or a range {{start, stop, num}} or {{start, stop, step}}"
            f", got {spec!r}"
        )
    extra = sorted(set(spec) - set(GRID_FIELDS))
    missing = [f for f in ("start", "stop") if f not in spec]
    if extra or missing or ("num" in spec) == ("step" in spec):
        problem = (f"unknown field(s) {', '.join(extra)}" if extra
                   else f"missing {', '.join(missing)}" if missing
                   else "give exactly one of num and step")
        raise conv.fail(
            f"{problem}; a range takes start, stop and either num or step, and optionally "
            f"spacing = \"linear\" or \"log\""
        )
    spacing = spec.get("spacing", "linear")
    if spacing not in SPACINGS:
        raise conv.fail(f"unknown spacing {spacing!r}; expected one of {', '.join(SPACINGS)}")
    start = conv.number(spec["start"], "start")
    stop = conv.number(spec["stop"], "stop")
    if spacing == "log" and not (start * stop > 0):
        raise conv.fail("log spacing needs a non-zero start and stop of the same sign")
    if "num" in spec:
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int):
            raise conv.fail(f"num: expected a positive integer, got {num!r}")
        if num <= 0:
            raise conv.fail(f"empty grid: num = {num}; expected a positive integer")
        if num > MAX_AXIS_POINTS:
            raise conv.fail(f"num = {num} exceeds {MAX_AXIS_POINTS} points per axis")
        values = (np.geomspace if spacing == "log" else np.linspace)(start, stop, num)
    else:
        values = _stepped(spec["step"], start, stop, spacing, conv)
    if conv.kind == "int":
        ints = np.round(values)
        if not np.allclose(values, ints, rtol=0.0, atol=1e-9 * max(1.0, np.abs(ints).max())):
            raise conv.fail(f"an integer key needs integer grid points, got {values.tolist()}")
        return tuple(int(v) for v in ints)
    return tuple(float(v) for v in values)


def _stepped(step: object, start: float, stop: float, spacing: str, conv: _Converter):
    if spacing == "log":
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not step > 0:
            raise conv.fail(f"step: log spacing takes a bare ratio > 0 as step, got {step!r}")
        step = float(step)
        if step == 1.0:
            raise conv.fail("step: a log-spaced ratio of 1 never reaches stop; expected != 1")
        span = math.log(stop / start) / math.log(step)
    else:
        step = conv.number(step, "step")
        if step == 0.0:
            raise conv.fail("step: expected a non-zero step")
        span = (stop - start) / step
    if span < 0:
        what = "ratio" if spacing == "log" else "sign"
        raise conv.fail(
            f"empty grid: step {step!r} has the wrong {what} to go from {start!r} to {stop!r}"
        )
    nearest = round(span)
    lands = abs(span - nearest) <= 1e-9 * max(1.0, abs(span))
    n_steps = nearest if lands else math.floor(span)
    if n_steps + 1 > MAX_AXIS_POINTS:
        raise conv.fail(f"the range has {n_steps + 1} points; more than {MAX_AXIS_POINTS}")
    i = np.arange(n_steps + 1, dtype=float)
    values = start * step**i if spacing == "log" else start + step * i
    if lands:
        values[-1] = stop
    return values


def _distribution(spec: object, conv: _Converter) -> Distribution:
    """Validate one ``[montecarlo.params]`` entry."""
    if not isinstance(spec, Mapping):
        raise conv.fail(
            "expected a distribution table, e.g. "
            '{ dist = "normal", mean = ..., std = ... } or a bare interval '
            "{ low = ..., high = ... }"
            f", got {spec!r}"
        )
    if "dist" not in spec and set(spec) != {"low", "high"}:
        raise conv.fail(
            "missing dist; only a bare interval { low, high } may omit it (uniform); "
            f"expected dist = one of {', '.join(DISTRIBUTIONS)}"
        )
    name = spec.get("dist", "uniform")
    if name not in DISTRIBUTIONS:
        raise conv.fail(
            f"unknown distribution {name!r}; expected one of {', '.join(DISTRIBUTIONS)}"
        )
    required, optional = DISTRIBUTIONS[name]
    fields = set(spec) - {"dist"}
    missing = [f for f in required if f not in fields]
    extra = sorted(fields - set(required) - set(optional))
    if missing or extra:
        problem = (f"missing {', '.join(missing)}" if missing
                   else f"unknown field(s) {', '.join(extra)}")
        takes = ", ".join(required) + (f" (optional: {', '.join(optional)})" if optional else "")
        raise conv.fail(f"{problem}; dist = {name!r} takes {takes}")
    if name != "choice" and conv.kind in ("int", "bool", "str"):
        raise conv.fail(f'a {conv.kind} key can only be sampled with dist = "choice"')
    if name == "choice":
        return _choice(spec, conv)
    params: dict[str, float] = {}
    for field in spec:  # in the order written: the first unit-ful field sets the unit
        if field == "dist":
            continue
        if field == "sigma":
            params[field] = conv.plain(spec[field], "float", "sigma (dimensionless, of log x)")
        else:
            params[field] = conv.number(spec[field], field)
    _check_params(name, params, conv)
    return Distribution(name, tuple((f, params[f]) for f in required))


def _check_params(name: str, p: dict[str, float], conv: _Converter) -> None:
    unit = f" {conv.unit}" if conv.unit else ""
    for field in ("std", "sigma"):
        if field in p and not p[field] > 0:
            raise conv.fail(f"{field} = {p[field]!r}{unit if field == 'std' else ''}; "
                            "expected a positive spread")
    if "low" in p and not p["low"] < p["high"]:
        raise conv.fail(f"low ({p['low']!r}{unit}) must be below high ({p['high']!r}{unit})")
    if "mode" in p and not p["low"] <= p["mode"] <= p["high"]:
        raise conv.fail(f"mode ({p['mode']!r}{unit}) must lie between low and high")
    if "median" in p and not p["median"] > 0:
        raise conv.fail(f"median = {p['median']!r}{unit}; a lognormal median must be positive")


def _choice(spec: Mapping, conv: _Converter) -> Distribution:
    values = spec["values"]
    if not isinstance(values, list) or not values:
        raise conv.fail(f"values: expected a non-empty list, got {values!r}")
    parsed = tuple(conv.value(v, f"value {i + 1}") for i, v in enumerate(values))
    weights = spec.get("weights")
    if weights is None:
        return Distribution("choice", values=parsed, weights=(1.0,) * len(parsed))
    if not isinstance(weights, list) or len(weights) != len(parsed):
        raise conv.fail(f"weights: expected a list of {len(parsed)} numbers, got {weights!r}")
    w = tuple(conv.plain(x, "float", f"weight {i + 1}") for i, x in enumerate(weights))
    if min(w) < 0 or sum(w) <= 0:
        raise conv.fail(f"weights: expected non-negative numbers with a positive sum, got {w!r}")
    return Distribution("choice", values=parsed, weights=w)


# --------------------------------------------------------------------------- entry point


def build_design(
    sweep: Mapping | None,
    montecarlo: Mapping | None,
    *,
    seed: int,
    kind_of: Callable[[str], str],
    file: str,
) -> Design:
    """Validate ``[sweep]`` and ``[montecarlo]`` and plan the design.

    Parameters
    ----------
    sweep, montecarlo : dict or None
        The parsed TOML tables (nested by dotted keys), or None when absent.
    seed : int
        Study seed (>= 0; 0 is an ordinary seed).
    kind_of : callable
        ``kind_of(dotted_key) -> kind``: one of ``drillctl.units.KINDS`` or
        :data:`PLAIN_KINDS`; raises :class:`SpecError` for an unknown key.
    file : str
        File name for error messages.

    Returns
    -------
    Design

    Raises
    ------
    SpecError
        With ``file`` and the dotted key (``sweep.tool.rop``, ``montecarlo.params.tool.rop``,
        ``montecarlo.samples`` ...) and what was expected.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise _error(f"expected a non-negative integer seed, got {seed!r}", file, "seed")
    seed = int(seed)
    parameters: list[Parameter] = []
    grid_keys: list[str] = []
    axes: list[tuple[object, ...]] = []
    if sweep is not None:
        if not isinstance(sweep, Mapping):
            raise _error(f"expected a table of swept keys, got {sweep!r}", file, "sweep")
        for key, spec in _flatten(sweep, "", "sweep.", file):
            full = "sweep." + key
            if key in grid_keys:
                raise _error("the key is given twice (dotted and quoted?)", file, full)
            conv = _Converter(_kind(kind_of, key, full, file), file, full)
            axes.append(_grid_axis(spec, conv))
            grid_keys.append(key)
            parameters.append(Parameter(key, conv.kind, conv.unit, "grid"))

    n_samples, method = 1, None
    sample_keys: list[str] = []
    columns: list[tuple[tuple[object, ...] | None, np.ndarray]] = []
    if montecarlo is not None:
        n_samples, method, dists = _montecarlo(montecarlo, set(grid_keys), kind_of, file)
        sampler = np.random.SeedSequence(seed, spawn_key=(0,))
        u = uniforms(method, n_samples, len(dists), sampler) if dists else None
        if method == "saltelli":
            n_samples *= len(dists) + 2
        for j, (key, kind, unit, dist) in enumerate(dists):
            draws = ppf(dist, u[:, j])
            if dist.name == "choice":
                columns.append((dist.values, draws))
            else:
                columns.append((None, np.ascontiguousarray(draws, dtype=np.float64)))
            sample_keys.append(key)
            parameters.append(Parameter(key, kind, unit, "montecarlo"))

    points = DesignPoints(
        tuple(grid_keys), tuple(axes), tuple(sample_keys), tuple(columns), seed, n_samples
    )
    return Design(tuple(parameters), points, points.n_grid, n_samples, seed, method)


def _montecarlo(mc: Mapping, swept: set[str], kind_of, file: str):
    if not isinstance(mc, Mapping):
        raise _error(f"expected a table (samples, method, params), got {mc!r}", file, "montecarlo")
    for name in mc:
        if name not in _MONTECARLO_FIELDS:
            raise _error(
                f"unknown field {name!r}; [montecarlo] takes {', '.join(_MONTECARLO_FIELDS)}",
                file,
                f"montecarlo.{name}",
            )
    if "samples" not in mc:
        raise _error("missing; expected the number of samples, e.g. samples = 500",
                     file, "montecarlo.samples")
    n = mc["samples"]
    if isinstance(n, bool) or not isinstance(n, int) or n <= 0:
        raise _error(f"expected a positive integer, got {n!r}", file, "montecarlo.samples")
    method = mc.get("method", "random")
    if method not in METHODS:
        raise _error(f"unknown method {method!r}; expected one of {', '.join(METHODS)}",
                     file, "montecarlo.method")
    if method == "saltelli" and n & (n - 1):
        raise _error(
            f"method = \"saltelli\" takes the base sample size n, a power of 2 (the design "
            f"runs n (d + 2) samples); got {n}, nearest {1 << max(n.bit_length() - 1, 0)} "
            f"or {1 << n.bit_length()}",
            file, "montecarlo.samples")
    params = mc.get("params", {})
    if not isinstance(params, Mapping):
        raise _error(f"expected a table of sampled keys, got {params!r}", file, "montecarlo.params")
    dists = []
    for key, spec in _flatten(params, "", "montecarlo.params.", file):
        full = "montecarlo.params." + key
        if any(key == k for k, *_ in dists):
            raise _error("the key is given twice (dotted and quoted?)", file, full)
        if key in swept:
            raise _error(
                f"{key!r} is also swept under [sweep]; a key is either swept or sampled, not both",
                file,
                full,
            )
        conv = _Converter(_kind(kind_of, key, full, file), file, full)
        dist = _distribution(spec, conv)
        dists.append((key, conv.kind, conv.unit, dist))
    if method == "saltelli" and not dists:
        raise _error('method = "saltelli" needs at least one sampled key under '
                     "[montecarlo.params] (Sobol indices are per sampled key)",
                     file, "montecarlo.params")
    return n, method, dists
