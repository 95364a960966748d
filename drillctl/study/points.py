"""The planned design as data: :class:`Design`, its lazy :class:`DesignPoints`, run seeds.

:func:`drillctl.study.design.build_design` validates the ``[sweep]`` / ``[montecarlo]``
tables of a study file and returns a :class:`Design`; this module is what it returns.  Each
varied key is a :class:`Parameter`; magnitudes are in the parameter's unit (the first unit
given for the key in the file), and :meth:`Design.overrides` writes them back as
``"150.0 ft/hr"`` with ``repr(float)``, which reads back to the same internal value.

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

The design holds one tuple of values per grid axis and one array per Monte Carlo key, not
the points: :class:`DesignPoints` builds a point when it is asked for.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd

__all__ = ["Design", "DesignPoint", "DesignPoints", "Parameter", "run_seed"]

_SEED_MASK = (1 << 63) - 1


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

    @cached_property
    def sections(self) -> frozenset[str]:
        """Scenario sections the design changes (``"tool"`` for ``tool.rop``); computed once,
        read for every design point."""
        return frozenset(p.key.split(".", 1)[0] for p in self.parameters)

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
