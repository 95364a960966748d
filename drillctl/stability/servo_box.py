"""The toolface-servo parameter box itself, beyond the paper's Kharitonov proof (Section 4).

The position-loop coefficients of eq (37) share parameters, so Kharitonov's theorem on the
coefficient bounds of eqs (44)-(51) (:mod:`.kharitonov`) is sufficient but not necessary for
the parameter box.  :func:`parameter_box_check` checks the box itself (vertices, sampled
edges, a Latin-hypercube sample of the interior, the largest real part of the roots at each
point) and :func:`largest_stable_scaling` measures how conservative Kharitonov is (the
largest scaling of the box about its centre that each test accepts).  Paper: Inyang, I. J.
and Whidborne, J. F., "Quasi-Bilinear Modelling and Control of Directional Drilling".
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from itertools import product

import numpy as np

from ..plain import PlainData
from .kharitonov import POSITION_PARAMS, kharitonov, parameter_interval, servo_loop


# --------------------------------------------------------------------------------------
# The parameter box itself
# --------------------------------------------------------------------------------------
def max_real_part(polys: np.ndarray) -> np.ndarray:
    """Largest real part of the roots of each polynomial.

    Parameters
    ----------
    polys : ndarray, shape (m, n + 1)
        Polynomials, highest power first, leading coefficient nonzero.

    Returns
    -------
    ndarray, shape (m,)
        Computed from the eigenvalues of the companion matrices (batched).
    """
    polys = np.atleast_2d(np.asarray(polys, dtype=float))
    m, n1 = polys.shape
    n = n1 - 1
    if n == 1:
        return -polys[:, 1] / polys[:, 0]
    comp = np.zeros((m, n, n))
    comp[:, 0, :] = -polys[:, 1:] / polys[:, :1]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp).real.max(axis=1)


@dataclass(frozen=True)
class BoxCheck(PlainData):
    """Stability of every sampled point of a parameter box.

    Attributes
    ----------
    loop : str
        ``"velocity"`` or ``"position"``.
    intervals : dict of str to (float, float)
    n_vertices, n_edge_points, n_interior : int
        How many points of each kind were checked.
    max_real_part_per_s : float
        Largest real part of any root found [1/s] (negative: stable).
    worst_point : dict of str to float
        Parameters where it occurred.
    stable : bool
        Every checked point Hurwitz (``max_real_part_per_s < 0``).
    """

    loop: str
    intervals: dict[str, tuple[float, float]]
    n_vertices: int
    n_edge_points: int
    n_interior: int
    max_real_part_per_s: float
    worst_point: dict[str, float]
    stable: bool


def _lhs(d: int, seed: int, n: int) -> np.ndarray:
    from scipy.stats import qmc  # lazy: scipy.stats is slow to import, and only this needs it

    return qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed)).random(n)


def box_points(
    lo: np.ndarray, hi: np.ndarray, *, edge_samples: int = 16, n_interior: int = 4096,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, sampled edges and a Latin-hypercube interior sample of a box.

    Parameters
    ----------
    lo, hi : ndarray, shape (k,)
    edge_samples : int
        Interior points per edge (the vertices are not repeated).
    n_interior : int
        Size of the scrambled Latin-hypercube sample of the interior.
    seed : int
        Seed of the sample (``0`` is a seed).

    Returns
    -------
    vertices : ndarray, shape (2**k, k)
    edges : ndarray, shape (k * 2**(k-1) * edge_samples, k)
    interior : ndarray, shape (n_interior, k)
    """
    k = lo.size
    corners = np.array(list(product((0.0, 1.0), repeat=k)))
    vertices = lo + corners * (hi - lo)
    t = (np.arange(1, edge_samples + 1) / (edge_samples + 1.0))
    edges = []
    for d in range(k):
        others = corners[corners[:, d] == 0.0]
        for c in others:
            u = np.repeat(c[None, :], edge_samples, axis=0)
            u[:, d] = t
            edges.append(u)
    edge_u = np.concatenate(edges) if edges and edge_samples > 0 else np.zeros((0, k))
    interior_u = (
        _lhs(k, seed, n_interior)
        if n_interior > 0
        else np.zeros((0, k))
    )
    return vertices, lo + edge_u * (hi - lo), lo + interior_u * (hi - lo)


def parameter_box_check(
    loop: str,
    intervals: Mapping[str, tuple[float, float]],
    *,
    edge_samples: int = 16,
    n_interior: int = 4096,
    seed: int = 0,
) -> BoxCheck:
    """Check the servo parameter box itself (beyond the paper).

    Every vertex, ``edge_samples`` points on each edge and ``n_interior`` Latin-hypercube
    points of the interior; the characteristic polynomial (eq 20 or eq 37) is formed at each
    point and the largest real part of its roots recorded.

    Parameters
    ----------
    loop : {"velocity", "position"}
    intervals : mapping of parameter name to (lo, hi)
        Names as :data:`POSITION_PARAMS`; extra names are ignored.
    edge_samples, n_interior, seed
        See :func:`box_points`.

    Returns
    -------
    BoxCheck
    """
    names, poly_fn, _ = servo_loop(loop)
    box = {k: parameter_interval(intervals, k) for k in names}
    lo = np.array([box[k][0] for k in names])
    hi = np.array([box[k][1] for k in names])
    vertices, edges, interior = box_points(
        lo, hi, edge_samples=edge_samples, n_interior=n_interior, seed=seed
    )
    pts = np.concatenate([vertices, edges, interior])
    re = max_real_part(poly_fn(*pts.T))
    i = int(np.argmax(re))
    return BoxCheck(
        loop=loop,
        intervals=box,
        n_vertices=len(vertices),
        n_edge_points=len(edges),
        n_interior=len(interior),
        max_real_part_per_s=float(re[i]),
        worst_point={k: float(v) for k, v in zip(names, pts[i], strict=True)},
        stable=bool(re[i] < 0.0),
    )


# --------------------------------------------------------------------------------------
# Conservatism: largest scaling of the box about its centre
# --------------------------------------------------------------------------------------
def scale_box(
    intervals: Mapping[str, tuple[float, float]], factor: float, names=POSITION_PARAMS
) -> dict[str, tuple[float, float]]:
    """Scale each interval about its centre: ``[c - factor h, c + factor h]``."""
    out = {}
    for k in names:
        lo, hi = (float(v) for v in intervals[k])
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        out[k] = (c - factor * h, c + factor * h)
    return out


@dataclass(frozen=True)
class Conservatism(PlainData):
    """Largest scaling of a parameter box about its centre that each test accepts.

    Attributes
    ----------
    loop : str
    positivity_limit : float
        Scaling at which some lower bound reaches zero (eqs 25/43 forbid it): the search
        interval is (0, positivity_limit).
    kharitonov_scale : float
        Largest accepted scaling of Kharitonov on the eq (26)-(31)/(44)-(51) bounds.
    box_scale : float
        Largest accepted scaling of :func:`parameter_box_check`.
    kharitonov_limited_by_positivity, box_limited_by_positivity : bool
        The test still accepted just below ``positivity_limit`` (no instability found).
    rtol : float
        Bisection tolerance on the scale.
    """

    loop: str
    positivity_limit: float
    kharitonov_scale: float
    box_scale: float
    kharitonov_limited_by_positivity: bool
    box_limited_by_positivity: bool
    rtol: float


def _bisect_largest(accept: Callable[[float], bool], hi: float, rtol: float) -> tuple[float, bool]:
    # largest r in (0, hi) with accept(r); accept is monotone (boxes nest as r grows)
    top = hi * (1.0 - rtol)
    if accept(top):
        return top, True
    lo_r, hi_r = 0.0, top
    while hi_r - lo_r > rtol * hi:
        mid = 0.5 * (lo_r + hi_r)
        if accept(mid):
            lo_r = mid
        else:
            hi_r = mid
    return lo_r, False


def largest_stable_scaling(
    loop: str,
    intervals: Mapping[str, tuple[float, float]],
    *,
    rtol: float = 1e-4,
    edge_samples: int = 8,
    n_interior: int = 512,
    seed: int = 0,
) -> Conservatism:
    """How conservative Kharitonov is: largest box scaling accepted by it vs by the box check.

    The parameter box is scaled about its centre (:func:`scale_box`) and the largest scale
    accepted by (i) Kharitonov on the coefficient bounds of eqs (26)-(31) / (44)-(51) and
    (ii) :func:`parameter_box_check` is found by bisection.  Both acceptance sets are
    monotone because the boxes nest.

    Returns
    -------
    Conservatism
    """
    names, _, bounds_fn = servo_loop(loop)
    limit = min(
        0.5 * (intervals[k][0] + intervals[k][1]) / (0.5 * (intervals[k][1] - intervals[k][0]))
        if intervals[k][1] > intervals[k][0]
        else np.inf
        for k in names
    )
    if not np.isfinite(limit):
        limit = 1e6

    def accept_k(r: float) -> bool:
        return kharitonov(*bounds_fn(scale_box(intervals, r, names))).robustly_stable

    def accept_box(r: float) -> bool:
        return parameter_box_check(
            loop, scale_box(intervals, r, names), edge_samples=edge_samples,
            n_interior=n_interior, seed=seed,
        ).stable

    rk, k_lim = _bisect_largest(accept_k, limit, rtol)
    rb, b_lim = _bisect_largest(accept_box, limit, rtol)
    return Conservatism(
        loop=loop,
        positivity_limit=float(limit),
        kharitonov_scale=float(rk),
        box_scale=float(rb),
        kharitonov_limited_by_positivity=k_lim,
        box_limited_by_positivity=b_lim,
        rtol=rtol,
    )
