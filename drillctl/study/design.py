"""Study designs: ``[sweep]`` x ``[montecarlo]`` of a study file, validated and planned.

A study file is a scenario plus a design::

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

:func:`build_design` turns the two parsed tables into a
:class:`~drillctl.study.points.Design` (the data model, point order and run seeds are in
:mod:`drillctl.study.points`; the samplers in :mod:`drillctl.study.sampling`).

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
design are in that unit; :attr:`~drillctl.study.points.Parameter.factor` (the internal
magnitude of one unit, the factor ``drillctl.units.parse_quantity`` multiplies by) turns a
whole column into internal units at once, to exactly the values parsing each one would give.

Randomness
----------
All randomness comes from ``root = numpy.random.SeedSequence(seed)``: ``children[0]`` of
``root.spawn(1 + n_samples)`` seeds the sampler and ``children[1 + j]`` gives the run seed
of sample ``j`` (:func:`~drillctl.study.points.run_seed`; the scheme in full in
:mod:`drillctl.study.points`).

Sampling methods (:data:`METHODS`): ``"random"`` draws uniforms from the generator, ``"lhs"``
uses ``scipy.stats.qmc.LatinHypercube`` and ``"sobol"`` a scrambled ``scipy.stats.qmc.Sobol``.
Sobol points are balanced only for a power of 2: the points are those of ``random_base2(m)``
with ``2**m >= n`` (the first ``n`` kept), which do not depend on ``m``.  Uniforms are
clipped to ``[2**-53, 1 - 2**-53]`` and mapped through each distribution's ppf (as
scipy.stats computes it); ``choice`` maps the uniform to an index through the cumulative
weights.  Nothing is drawn here: the design is lazy (:mod:`drillctl.study.points` draws any
slice from the seed), except that a Latin hypercube is drawn whole when first used, so its
size is bounded (:data:`MAX_LHS_VALUES`).

Size
----
A design of more than :data:`MAX_RUNS` runs is refused with its size, before anything is
drawn.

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
methods; :attr:`~drillctl.study.points.Design.saltelli` gives ``(n, d, keys)``.  ``choice``
keys may take part (their index is a ppf of the uniform like any other).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from ..errors import SpecError
from ..units import KINDS, parse_quantity, split_quantity
from .points import Design, Parameter
from .sampling import DISTRIBUTIONS, METHODS, Distribution

__all__ = ["MAX_LHS_VALUES", "MAX_RUNS", "PLAIN_KINDS", "build_design"]

#: Kinds of parameter without a unit (besides the unit-ful kinds of ``drillctl.units.KINDS``).
PLAIN_KINDS = ("float", "int", "bool", "str")
#: Fields of a grid range.
GRID_FIELDS = ("start", "stop", "num", "step", "spacing")
SPACINGS = ("linear", "log")
#: Keys the design itself fills in (columns of :meth:`~drillctl.study.points.Design.to_frame`).
RESERVED_KEYS = ("index", "grid_index", "sample_index", "seed")
#: Largest number of points of one grid axis (a guard against a mistyped step).
MAX_AXIS_POINTS = 10_000_000
#: Largest design (runs): a larger one is refused with its size before anything is drawn.
MAX_RUNS = 10**9
#: Largest Latin hypercube (samples x sampled keys): its uniforms are drawn whole (one
#: permutation per dimension over all samples; 8 bytes each), unlike every other method's.
MAX_LHS_VALUES = 20_000_000

_MONTECARLO_FIELDS = ("samples", "method", "params")
_SPEC_FIELDS = frozenset(GRID_FIELDS) | {"dist"} | {
    f for req, opt in DISTRIBUTIONS.values() for f in req + opt
}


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
        # parse_quantity accepted it, so it is a str: "<number> <unit>", or a unit alone
        number, unit = split_quantity(value) or (1.0, value.strip())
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
    if not isinstance(name, str) or name not in DISTRIBUTIONS:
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
    field_unit: Callable[[str], str | None] = lambda key: None,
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
    field_unit : callable, optional
        ``field_unit(dotted_key) -> unit``: the unit the scenario keeps the key in when it
        is not the kind's internal unit (servo keys in s), for :attr:`Parameter.factor`.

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
            parameters.append(Parameter(key, conv.kind, conv.unit, "grid",
                                        _factor(conv.kind, conv.unit, field_unit(key))))

    n_samples, method = 1, None
    dists: list[Distribution] = []
    if montecarlo is not None:
        n_samples, method, sampled = _montecarlo(montecarlo, set(grid_keys), kind_of, file)
        if method == "saltelli":
            n_samples *= len(sampled) + 2
        for key, kind, unit, dist in sampled:
            dists.append(dist)
            parameters.append(Parameter(key, kind, unit, "montecarlo",
                                        _factor(kind, unit, field_unit(key))))
    n_grid = math.prod(len(a) for a in axes)
    _check_size(n_grid, n_samples, method, len(dists), montecarlo is not None, file)
    return Design(tuple(parameters), tuple(axes), tuple(dists), n_grid, n_samples, seed, method)


def _factor(kind: str, unit: str | None, target: str | None) -> float:
    """Magnitude in drillctl's unit of one ``unit`` (what parse_quantity multiplies by)."""
    return 1.0 if unit is None else parse_quantity(f"1 {unit}", kind, target)


def _check_size(n_grid: int, n_samples: int, method: str | None, d: int, mc: bool,
                file: str) -> None:
    n = n_grid * n_samples
    if n > MAX_RUNS:
        raise _error(f"the design has {n:,} runs ({n_grid:,} grid points x {n_samples:,} "
                     f"samples); at most {MAX_RUNS:,} runs are allowed",
                     file, "montecarlo.samples" if mc else "sweep")
    if method == "lhs" and n_samples * d > MAX_LHS_VALUES:
        raise _error(f'method = "lhs" draws its whole hypercube at once (one permutation per '
                     f"key over all samples): {n_samples:,} samples x {d} keys is more than "
                     f"{MAX_LHS_VALUES:,} values; use method = \"sobol\" or \"random\", "
                     "which are drawn slice by slice", file, "montecarlo.samples")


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
    if not isinstance(method, str) or method not in METHODS:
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
