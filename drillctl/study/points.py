"""The design as columns: :class:`Design`, its slices (:class:`DesignRows`), run seeds.

:func:`drillctl.study.design.build_design` validates the ``[sweep]`` / ``[montecarlo]``
tables of a study file and returns a :class:`Design`; this module is what it returns.  A
design is a table with one column per varied key (a :class:`Parameter`), the run index and
the per-run seeds, but it is never held whole: :meth:`Design.rows` computes any slice of it
on demand, so a design of 10**9 runs costs no more memory than one of ten.

* Grid columns come from index arithmetic: point ``index = grid_index * n_samples +
  sample_index``; the grid is the outer loop, in the order of ``itertools.product`` over the
  keys as written (first key slowest, ``numpy.unravel_index``).
* Monte Carlo columns are generated per slice from the seed: ``random`` by skipping the
  generator ahead (``PCG64.advance``), ``sobol`` and ``saltelli`` by
  ``scipy.stats.qmc.Sobol.fast_forward``; the values are the ones the whole draw would give,
  bit for bit.  ``lhs`` is the exception: a Latin hypercube is one random permutation per
  dimension over all ``n`` samples, so no slice exists without the whole permutation; its
  uniforms are drawn once (``O(n d)`` memory, bounded by
  :data:`drillctl.study.design.MAX_LHS_VALUES`) and sliced.

Values are magnitudes in the parameter's unit (the first unit given for the key in the file;
the runs table stores them from it, converted to the column's unit only when it differs);
:func:`drillctl.study.columns.internal_columns` gives them in drillctl's internal units
(:attr:`Parameter.factor`, the magnitude of one ``unit``, which is exactly what parsing
``"<value> <unit>"`` would give: ``drillctl.units.parse_quantity`` multiplies the number by
the same cached factor).

Design and randomness
---------------------
Every grid point sees the same Monte Carlo samples (common random numbers): sample ``j`` has
the same values *and* the same run seed at every grid point.  All randomness comes from
``root = numpy.random.SeedSequence(seed)`` (``seed = 0`` is a seed like any other).  With
``children = root.spawn(1 + n_samples)``:

* ``children[0]`` seeds the sampler (``numpy.random.default_rng(children[0])``, also given
  to the scipy.stats.qmc engines);
* ``children[1 + j]`` gives the run seed of sample ``j``: its ``generate_state(2, uint32)``
  words ``(w0, w1)`` combined as ``(w1 << 32 | w0) & (2**63 - 1)``, a Python int that fits a
  signed 64-bit column.  A run uses ``numpy.random.default_rng(seed)``.

``children[i]`` equals ``SeedSequence(seed, spawn_key=(i,))``, which is how seeds are computed
here, per slice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .sampling import U_MIN, Distribution, ppf, uniform_rows

__all__ = ["Design", "DesignRows", "Parameter", "run_seed", "run_seeds"]

_SEED_MASK = (1 << 63) - 1
#: Distributions whose extreme values are those of the clipped uniforms' ppf (bounded, or
#: cut at the clip by a bounded support): their column extremes need no pass over the data.
_BOUNDED = frozenset({"uniform", "truncnormal", "triangular", "choice"})
#: Samples generated at a time when a column is scanned (its extremes).
SCAN_CHUNK = 1 << 20


@dataclass(frozen=True)
class Parameter:
    """One varied scenario key.

    Attributes
    ----------
    key : str
        Dotted scenario key, e.g. ``"tool.rop"``.
    kind : str
        One of ``drillctl.units.KINDS`` or :data:`drillctl.study.design.PLAIN_KINDS`.
    unit : str or None
        Unit of the magnitudes in the design (the first unit given), None for plain kinds.
    source : {"grid", "montecarlo"}
    factor : float
        Internal magnitude of one ``unit`` (1 for plain kinds).
    """

    key: str
    kind: str
    unit: str | None
    source: str
    factor: float = 1.0

    @property
    def numeric(self) -> bool:
        return self.kind not in ("str", "bool")


def run_seed(study_seed: int, sample_index: int) -> int:
    """Run seed of Monte Carlo sample ``sample_index`` (the same at every grid point).

    It is ``SeedSequence(study_seed).spawn(1 + n)[1 + sample_index]``'s two first uint32
    words as one int, masked to 63 bits.
    """
    words = np.random.SeedSequence(study_seed, spawn_key=(1 + sample_index,)).generate_state(
        2, dtype=np.uint32
    )
    return ((int(words[1]) << 32) | int(words[0])) & _SEED_MASK


def run_seeds(study_seed: int, sample_index: np.ndarray) -> np.ndarray:
    """Run seeds (int64) of many samples at once: :func:`run_seed`, vectorised.

    ``numpy.random.SeedSequence`` mixes its entropy into a pool of 4 words with a fixed
    sequence of hash constants (O'Neill's seed_seq design; numpy/random/bit_generator.pyx):
    the study seed's part of the pool is the same for every sample, so it is mixed once, and
    the spawn key ``(1 + j,)`` is mixed in as a uint32 array.  Bit for bit the words
    ``SeedSequence(study_seed, spawn_key=(1 + j,)).generate_state(2, uint32)`` (a test checks
    it against numpy over seeds and sample indices).
    """
    s = np.asarray(sample_index, dtype=np.int64)
    if s.size == 0:
        return np.zeros(0, dtype=np.int64)
    if int(s.max()) + 1 > _M32:  # a spawn key of two words: numpy's own path
        return np.array([run_seed(study_seed, int(k)) for k in s], dtype=np.int64)
    mixer, h = _pool_of(study_seed)
    key = (s + 1).astype(np.uint32)
    pool = [np.full(s.shape, m, dtype=np.uint32) for m in mixer]
    for i in range(4):
        v, h = _hashmix(key, h)
        pool[i] = _mix(pool[i], v)
    words = []
    hb = _INIT_B
    for i in range(2):
        d = pool[i] ^ np.uint32(hb)
        hb = (hb * _MULT_B) & _M32
        d = d * np.uint32(hb)
        words.append(d ^ (d >> np.uint32(16)))
    both = (words[1].astype(np.uint64) << np.uint64(32)) | words[0].astype(np.uint64)
    return (both & np.uint64(_SEED_MASK)).astype(np.int64)


# SeedSequence's hash constants (numpy/random/bit_generator.pyx)
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R, _M32 = 0xCA01F9DD, 0x4973F715, 0xFFFFFFFF


def _hashmix(value, h: int):
    """SeedSequence's hashmix on a Python int or a uint32 array; returns (value, next h)."""
    value = value ^ h
    h = (h * _MULT_A) & _M32
    if isinstance(value, int):
        value = (value * h) & _M32
        return value ^ (value >> 16), h
    value = value * np.uint32(h)
    return value ^ (value >> np.uint32(16)), h


def _mix(x, y):
    if isinstance(x, int):
        r = (_MIX_L * x - _MIX_R * y) & _M32
        return r ^ (r >> 16)
    r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
    return r ^ (r >> np.uint32(16))


def _pool_of(study_seed: int) -> tuple[list[int], int]:
    """The pool after mixing the study seed's words (padded to 4: a spawn key follows), and
    the hash constant reached."""
    from numpy.random.bit_generator import _coerce_to_uint32_array

    run = [int(w) for w in _coerce_to_uint32_array(study_seed)]
    run += [0] * (4 - len(run))
    h = _INIT_A
    mixer = []
    for i in range(4):
        v, h = _hashmix(run[i], h)
        mixer.append(v)
    for i_src in range(4):
        for i_dst in range(4):
            if i_src != i_dst:
                v, h = _hashmix(mixer[i_src], h)
                mixer[i_dst] = _mix(mixer[i_dst], v)
    for i_src in range(4, len(run)):
        for i_dst in range(4):
            v, h = _hashmix(run[i_src], h)
            mixer[i_dst] = _mix(mixer[i_dst], v)
    return mixer, h


@dataclass(frozen=True)
class DesignRows:
    """A slice of the design table.

    Attributes
    ----------
    index, grid_index, sample_index, seed : int64 ndarray [n]
    values : dict of ndarray [n]
        Per parameter key: float magnitudes in the parameter's unit, or the plain values
        (int, bool; str as an object array).
    levels : dict of int64 ndarray [n]
        Per parameter with finitely many values (a grid axis, a ``choice``): the index of the
        row's value in :meth:`Design.levels`.
    """

    index: np.ndarray
    grid_index: np.ndarray
    sample_index: np.ndarray
    seed: np.ndarray
    values: dict
    levels: dict

    def __len__(self) -> int:
        return len(self.index)

    def take(self, rows: np.ndarray) -> DesignRows:
        """The rows selected by an index array or boolean mask."""
        return DesignRows(self.index[rows], self.grid_index[rows], self.sample_index[rows],
                          self.seed[rows], {k: v[rows] for k, v in self.values.items()},
                          {k: v[rows] for k, v in self.levels.items()})


@dataclass(frozen=True)
class Design:
    """Every grid point times the same Monte Carlo samples, as lazily computed columns.

    Attributes
    ----------
    parameters : tuple of Parameter
        Grid keys first (in file order), then Monte Carlo keys.
    axes : tuple of tuple
        Values of each grid parameter (in the parameter's unit, or plain values).
    dists : tuple of Distribution
        Distribution of each Monte Carlo parameter.
    n_grid, n_samples : int
    seed : int
        The study seed.
    method : str or None
        Sampling method, None without ``[montecarlo]``.
    """

    parameters: tuple[Parameter, ...]
    axes: tuple[tuple[object, ...], ...]
    dists: tuple[Distribution, ...]
    n_grid: int
    n_samples: int
    seed: int
    method: str | None = None

    def __len__(self) -> int:
        return self.n_grid * self.n_samples

    @cached_property
    def sections(self) -> frozenset[str]:
        """Scenario sections the design changes (``"tool"`` for ``tool.rop``)."""
        return frozenset(p.key.split(".", 1)[0] for p in self.parameters)

    @property
    def grid_parameters(self) -> tuple[Parameter, ...]:
        return self.parameters[: len(self.axes)]

    @property
    def sampled_parameters(self) -> tuple[Parameter, ...]:
        return self.parameters[len(self.axes):]

    @property
    def base_samples(self) -> int:
        """``samples`` as written: the base size ``n`` of a Saltelli design, else n_samples."""
        if self.method == "saltelli":
            return self.n_samples // (len(self.dists) + 2)
        return self.n_samples

    @property
    def saltelli(self) -> tuple[int, int, tuple[str, ...]] | None:
        """Block structure of a ``method = "saltelli"`` design, else None.

        Returns
        -------
        (n, d, keys) : tuple or None
            Base sample size ``n``, number ``d`` of sampled keys and those keys in column
            order; samples ``[0, n)`` are A, ``[n, 2n)`` B and ``[(2 + i) n, (3 + i) n)``
            AB_i (:mod:`drillctl.study.design`).
        """
        if self.method != "saltelli":
            return None
        keys = tuple(p.key for p in self.sampled_parameters)
        return self.base_samples, len(keys), keys

    def levels(self, key: str) -> tuple[object, ...] | None:
        """The finitely many values a parameter takes (grid axis, ``choice``), else None."""
        for j, p in enumerate(self.parameters):
            if p.key == key:
                if j < len(self.axes):
                    return self.axes[j]
                dist = self.dists[j - len(self.axes)]
                return dist.values if dist.name == "choice" else None
        raise KeyError(key)

    # ----------------------------------------------------------------- slices

    def rows(self, start: int, stop: int) -> DesignRows:
        """Design points ``start <= index < stop``."""
        start, stop = max(0, int(start)), min(len(self), int(stop))
        return self.take(np.arange(start, max(start, stop), dtype=np.int64))

    def take(self, index: np.ndarray) -> DesignRows:
        """The design points of an (ascending) index array."""
        index = np.asarray(index, dtype=np.int64)
        g, s = np.divmod(index, self.n_samples)
        values: dict[str, np.ndarray] = {}
        levels: dict[str, np.ndarray] = {}
        if self.axes:
            sub = np.unravel_index(g, tuple(len(a) for a in self.axes))
            for p, axis, k in zip(self.grid_parameters, self.axes, sub, strict=True):
                levels[p.key] = k.astype(np.int64, copy=False)
                values[p.key] = _as_array(axis)[k]
        if self.dists:
            for p, (draw, col) in zip(self.sampled_parameters, self._sample_columns(s),
                                      strict=True):
                if draw is not None:
                    levels[p.key] = draw
                values[p.key] = col
        return DesignRows(index, g, s, run_seeds(self.seed, s), values, levels)

    def _sample_columns(self, s: np.ndarray) -> list[tuple[np.ndarray | None, np.ndarray]]:
        """(choice index or None, value) of every Monte Carlo parameter at samples ``s``."""
        if len(s) == 0:
            return [(None if d.name != "choice" else np.zeros(0, np.int64),
                     np.zeros(0)) for d in self.dists]
        # the distinct samples, in contiguous runs (a slice of the design wraps around the
        # sample index at most once per grid point): only what the slice needs is drawn
        uniq, inv = np.unique(s, return_inverse=True)
        cuts = np.flatnonzero(np.diff(uniq) != 1) + 1
        u = np.concatenate([self.uniforms(int(run[0]), int(run[-1]) + 1)
                            for run in np.split(uniq, cuts)])[inv]
        return [self._column(d, u[:, j]) for j, d in enumerate(self.dists)]

    @staticmethod
    def _column(dist: Distribution, u: np.ndarray) -> tuple[np.ndarray | None, np.ndarray]:
        draws = ppf(dist, u)
        if dist.name == "choice":
            return draws, _as_array(dist.values)[draws]
        return None, np.ascontiguousarray(draws, dtype=np.float64)

    def uniforms(self, s0: int, s1: int) -> np.ndarray:
        """``(s1 - s0, d)`` uniforms of samples ``s0 <= j < s1`` (see the module docstring)."""
        if self.method == "lhs":
            return self._lhs[s0:s1]
        return uniform_rows(self.method, self.base_samples, len(self.dists), self._sampler,
                            s0, s1)

    @property
    def _sampler(self) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed, spawn_key=(0,))  # fresh: engines spawn

    @cached_property
    def _lhs(self) -> np.ndarray:
        u = uniform_rows("lhs", self.n_samples, len(self.dists), self._sampler, 0,
                         self.n_samples)
        u.flags.writeable = False
        return u

    # ----------------------------------------------------------------- whole columns

    def extremes(self, key: str, *, exact: bool = False) -> tuple[float, int, float, int]:
        """``(min, argmin, max, argmax)`` of a numeric parameter's column.

        ``argmin``/``argmax`` are a grid-axis index (grid parameter) or a sample index
        (Monte Carlo parameter), -1 when the extreme is a bound of the distribution rather
        than a drawn value.  Bounded distributions give the ppf at the clipped uniforms'
        ends ``[2**-53, 1 - 2**-53]`` (bounds no draw can pass) unless ``exact``; the others
        (normal, lognormal) and ``exact`` scan the column's uniforms in chunks of
        :data:`SCAN_CHUNK` samples (bounded memory) and map their extremes through the ppf,
        which is non-decreasing.
        """
        j = [p.key for p in self.parameters].index(key)
        if j < len(self.axes):
            arr = np.asarray(self.axes[j], dtype=float)
            return float(arr.min()), int(arr.argmin()), float(arr.max()), int(arr.argmax())
        dist = self.dists[j - len(self.axes)]
        if dist.name == "choice":
            arr = np.asarray(dist.values, dtype=float)
            return float(arr.min()), -1, float(arr.max()), -1
        if dist.name in _BOUNDED and not exact:
            lo, hi = ppf(dist, np.array([U_MIN, 1.0 - U_MIN]))
            return float(lo), -1, float(hi), -1
        # a ppf is non-decreasing: the column's extremes are the ppf of its uniforms' extremes
        col = j - len(self.axes)
        u_lo, s_lo, u_hi, s_hi = math.inf, -1, -math.inf, -1
        for s0 in range(0, self.n_samples, SCAN_CHUNK):
            u = self.uniforms(s0, min(self.n_samples, s0 + SCAN_CHUNK))[:, col]
            k_lo, k_hi = int(u.argmin()), int(u.argmax())
            if u[k_lo] < u_lo:
                u_lo, s_lo = float(u[k_lo]), s0 + k_lo
            if u[k_hi] > u_hi:
                u_hi, s_hi = float(u[k_hi]), s0 + k_hi
        lo, hi = self._column(dist, np.array([u_lo, u_hi]))[1]
        return float(lo), s_lo, float(hi), s_hi

    # ----------------------------------------------------------------- display

    def head(self, k: int = 5) -> list[dict[str, object]]:
        """The first ``k`` points, for display: one JSON-ready dict per point.

        Each holds ``index, grid_index, sample_index, seed`` and every parameter's value
        with its unit (``"150.0 ft/hr"``; plain values as they are).
        """
        rows = self.rows(0, max(k, 0))
        out = []
        for i in range(len(rows)):
            d: dict[str, object] = {"index": int(rows.index[i]),
                                    "grid_index": int(rows.grid_index[i]),
                                    "sample_index": int(rows.sample_index[i]),
                                    "seed": int(rows.seed[i])}
            for p in self.parameters:
                v = rows.values[p.key][i]
                d[p.key] = f"{float(v)!r} {p.unit}" if p.unit is not None else _py(v)
            out.append(d)
        return out

    def to_frame(self, start: int = 0, stop: int | None = None):
        """Rows ``[start, stop)`` as a DataFrame: ``index, grid_index, sample_index, seed``
        and one column per key (magnitudes in each parameter's unit)."""
        import pandas as pd

        rows = self.rows(start, len(self) if stop is None else stop)
        return pd.DataFrame({"index": rows.index, "grid_index": rows.grid_index,
                             "sample_index": rows.sample_index, "seed": rows.seed,
                             **rows.values})


def _py(v: object) -> object:
    return v.item() if isinstance(v, np.generic) else v


def _as_array(values: tuple[object, ...]) -> np.ndarray:
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)
    return np.array(values)

