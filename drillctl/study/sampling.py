"""Sampling of Monte Carlo designs: the distributions, the uniform point sets, the ppf map.

``uniforms(method, n, d, seed_seq)`` gives ``(n, d)`` uniforms in ``[2**-53, 1 - 2**-53]``
(``random``: numpy Generator; ``lhs``: scipy.stats.qmc.LatinHypercube; ``sobol``: scrambled
Sobol' (``random_base2`` and the first ``n`` points); ``saltelli``: the A, B, AB_i blocks of
a scrambled Sobol' sequence of dimension 2d, for Sobol' indices), and ``ppf(dist, u)`` maps
them through a distribution's inverse CDF.  How a design uses them is in
:mod:`drillctl.study.design`, the seeds in :mod:`drillctl.study.points`.  scipy.stats is
imported lazily: worker processes unpickle design points without it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

#: Sampling methods of ``[montecarlo] method``.
METHODS = ("random", "lhs", "sobol", "saltelli")
#: The methods whose first ``n`` samples do not depend on the number of samples asked for
#: (a random stream; a Sobol' sequence taken in order), so that raising
#: ``montecarlo.samples`` extends a stored study (:mod:`drillctl.study.extension`).  A Latin
#: hypercube stratifies by the count, and Saltelli's blocks are laid out by it.
EXTENSIBLE = ("random", "sobol")
#: Distributions: name -> (required fields, optional fields).  ``lognormal``'s ``sigma`` is
#: the standard deviation of ``log(x)`` (a bare number); every other field carries the
#: parameter's unit, except ``choice``'s ``weights``.
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ()),
    "truncnormal": (("mean", "std", "low", "high"), ()),
    "lognormal": (("median", "sigma"), ()),
    "triangular": (("low", "mode", "high"), ()),
    "choice": (("values",), ("weights",)),
}
#: Smallest uniform drawn (and 1 - U_MIN the largest): every ppf stays finite.
U_MIN = 2.0**-53


@dataclass(frozen=True)
class Distribution:
    """A validated distribution; numeric ``params`` are magnitudes in the parameter's unit."""

    name: str
    params: tuple[tuple[str, float], ...] = ()
    values: tuple[object, ...] = ()
    weights: tuple[float, ...] = ()


def _engine(cls, d: int, rng: np.random.Generator, **kw):
    try:
        return cls(d, rng=rng, **kw)
    except TypeError:  # scipy < 1.15 names it `seed`
        return cls(d, seed=rng, **kw)


def uniforms(method: str, n: int, d: int, seed_seq: np.random.SeedSequence) -> np.ndarray:
    """``(n, d)`` uniforms in ``[2**-53, 1 - 2**-53]`` from ``method`` (see :data:`METHODS`).

    For ``"saltelli"``, ``n`` is the base size (a power of 2) and the result has
    ``n (d + 2)`` rows: A, B, AB_0 ... AB_{d-1} stacked (module docstring).
    """
    rows = n * (d + 2) if method == "saltelli" else n
    return uniform_rows(method, n, d, seed_seq, 0, rows)


def uniform_rows(method: str, n: int, d: int, seed_seq: np.random.SeedSequence,
                 start: int, stop: int) -> np.ndarray:
    """Rows ``start <= j < stop`` of :func:`uniforms`, bit for bit, drawn without the others.

    ``random`` skips the generator ahead (``PCG64.advance``: one 64-bit draw per uniform,
    row-major), ``sobol`` fast-forwards the scrambled sequence; a ``saltelli`` row ``j`` is
    row ``j % n`` of block ``j // n`` (A, B or AB_i), drawn from the 2d-dimensional sequence
    fast-forwarded to that row.  ``lhs`` has no such slice (one permutation per dimension
    over all ``n`` samples): the whole hypercube is drawn and sliced.
    """
    count = max(0, stop - start)
    if method != "random":
        from scipy.stats import qmc  # lazy, and only for the qmc engines (seconds to import)
    if method == "random":
        bits = np.random.PCG64(seed_seq)
        bits.advance(start * d)
        u = np.random.Generator(bits).random((count, d))
    elif method == "lhs":
        u = _engine(qmc.LatinHypercube, d, np.random.default_rng(seed_seq)).random(n)
        u = u[start:stop]
    elif method == "sobol":
        u = _sobol(qmc, d, seed_seq, start, count)
    elif method == "saltelli":
        if n & (n - 1):
            raise ValueError(f"saltelli: n = {n} is not a power of 2")
        parts = []
        j = start
        while j < stop:  # one contiguous run of base rows per block
            block, row = divmod(j, n)
            take = min(stop - j, n - row)
            ab = _sobol(qmc, 2 * d, seed_seq, row, take)
            a, b = ab[:, :d], ab[:, d:]
            if block == 0:
                parts.append(a)
            elif block == 1:
                parts.append(b)
            else:  # AB_i = A with column i of B
                i = block - 2
                hybrid = a.copy()
                hybrid[:, i] = b[:, i]
                parts.append(hybrid)
            j += take
        u = np.concatenate(parts) if parts else np.zeros((0, d))
    else:
        raise ValueError(f"unknown method {method!r}")
    return np.clip(u, U_MIN, 1.0 - U_MIN)


def _fresh(seed_seq: np.random.SeedSequence) -> np.random.SeedSequence:
    """A copy of ``seed_seq`` as it is now: the qmc engines spawn from the generator's seed
    sequence, so every engine of one draw must start from its own copy."""
    return np.random.SeedSequence(seed_seq.entropy, spawn_key=seed_seq.spawn_key,
                                  pool_size=seed_seq.pool_size,
                                  n_children_spawned=seed_seq.n_children_spawned)


def _sobol(qmc, d: int, seed_seq: np.random.SeedSequence, start: int, count: int) -> np.ndarray:
    """Points ``start .. start + count`` of the scrambled Sobol' sequence: the points
    ``random_base2`` would give there (the sequence does not depend on how many are drawn)."""
    engine = _engine(qmc.Sobol, d, np.random.default_rng(_fresh(seed_seq)), scramble=True)
    if start:
        engine.fast_forward(start)
    with warnings.catch_warnings():  # balance needs 2**m points from 0; a slice has not
        warnings.simplefilter("ignore", UserWarning)
        return engine.random(count)


def ppf(dist: Distribution, u: np.ndarray) -> np.ndarray:
    """Map uniforms ``u`` through ``dist``'s inverse CDF (choice: to indices into values).

    uniform, normal and lognormal are written out as scipy.stats computes them
    (``loc + scale * ppf_standard(u)``, the standard normal's through
    ``scipy.special.ndtri``), bit for bit (a test checks it), without importing
    scipy.stats; triangular and truncnormal call scipy.stats.
    """
    p = dict(dist.params)
    if dist.name == "uniform":
        return u * (p["high"] - p["low"]) + p["low"]
    if dist.name in ("normal", "lognormal"):
        from scipy.special import ndtri

        if dist.name == "normal":
            return ndtri(u) * p["std"] + p["mean"]
        return np.exp(p["sigma"] * ndtri(u)) * p["median"]
    if dist.name == "choice":
        cum = np.cumsum(dist.weights)
        idx = np.searchsorted(cum / cum[-1], u, side="right")
        return np.minimum(idx, len(dist.values) - 1).astype(np.int64)
    from scipy import stats  # lazy: seconds to import, and only these two need it

    if dist.name == "truncnormal":
        a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
        return stats.truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["std"])
    if dist.name == "triangular":
        width = p["high"] - p["low"]
        return stats.triang.ppf(u, (p["mode"] - p["low"]) / width, loc=p["low"], scale=width)
    raise ValueError(f"unknown distribution {dist.name!r}")
