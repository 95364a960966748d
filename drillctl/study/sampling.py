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

from dataclasses import dataclass

import numpy as np

#: Sampling methods of ``[montecarlo] method``.
METHODS = ("random", "lhs", "sobol", "saltelli")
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
_U_MIN = 2.0**-53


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
    from scipy.stats import qmc  # lazy: workers unpickle design points without scipy.stats

    rng = np.random.default_rng(seed_seq)
    if method == "random":
        u = rng.random((n, d))
    elif method == "lhs":
        u = _engine(qmc.LatinHypercube, d, rng).random(n)
    elif method == "sobol":
        u = _engine(qmc.Sobol, d, rng, scramble=True).random_base2((n - 1).bit_length())[:n]
    elif method == "saltelli":
        if n & (n - 1):
            raise ValueError(f"saltelli: n = {n} is not a power of 2")
        ab = _engine(qmc.Sobol, 2 * d, rng, scramble=True).random_base2(n.bit_length() - 1)
        a, b = ab[:, :d], ab[:, d:]
        hybrids = np.repeat(a[None], d, axis=0)  # (d, n, d): AB_i = A with column i of B
        hybrids[np.arange(d), :, np.arange(d)] = b.T
        u = np.concatenate([a, b, hybrids.reshape(d * n, d)])
    else:
        raise ValueError(f"unknown method {method!r}")
    return np.clip(u, _U_MIN, 1.0 - _U_MIN)


def ppf(dist: Distribution, u: np.ndarray) -> np.ndarray:
    """Map uniforms ``u`` through ``dist``'s inverse CDF (choice: to indices into values)."""
    from scipy import stats  # lazy, as in uniforms()

    p = dict(dist.params)
    if dist.name == "uniform":
        return stats.uniform.ppf(u, loc=p["low"], scale=p["high"] - p["low"])
    if dist.name == "normal":
        return stats.norm.ppf(u, loc=p["mean"], scale=p["std"])
    if dist.name == "truncnormal":
        a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
        return stats.truncnorm.ppf(u, a, b, loc=p["mean"], scale=p["std"])
    if dist.name == "lognormal":
        return stats.lognorm.ppf(u, p["sigma"], scale=p["median"])
    if dist.name == "triangular":
        width = p["high"] - p["low"]
        return stats.triang.ppf(u, (p["mode"] - p["low"]) / width, loc=p["low"], scale=width)
    if dist.name == "choice":
        cum = np.cumsum(dist.weights)
        idx = np.searchsorted(cum / cum[-1], u, side="right")
        return np.minimum(idx, len(dist.values) - 1).astype(np.int64)
    raise ValueError(f"unknown distribution {dist.name!r}")
