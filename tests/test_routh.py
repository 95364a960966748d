"""Routh array: cross-checked against numpy.roots and against polynomials built from known roots.

References: :func:`numpy.roots` (companion-matrix eigenvalues) for random coefficients;
``numpy.poly`` of chosen roots (exact root locations) for the special cases; textbook
examples (N. S. Nise, *Control Systems Engineering*, examples 6.2-6.5) for the flags.
"""

from __future__ import annotations

import numpy as np
import pytest

from drillctl.stability.routh import routh

# Random polynomials: roots closer to the imaginary axis than this (relative to the root
# scale) would make a numpy.roots count itself uncertain; a normal draw practically never
# gets there, and such a draw is redrawn with the next sub-seed.
AXIS_GAP = 1e-6


def _random_poly(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    for _ in range(100):
        deg = int(rng.integers(1, 11))
        c = rng.normal(size=deg + 1)
        r = np.roots(c)
        if np.min(np.abs(r.real)) > AXIS_GAP * max(1.0, np.max(np.abs(r))):
            return c
    raise AssertionError("no admissible random polynomial")


@pytest.mark.parametrize("seed", range(40), ids=lambda s: f"seed{s}")
def test_rhp_count_matches_numpy_roots(seed):
    c = _random_poly(seed)
    expected = int(np.sum(np.roots(c).real > 0.0))
    res = routh(c)
    assert res.n_rhp == expected
    assert res.verdict == ("stable" if expected == 0 else "unstable")


@pytest.mark.parametrize("seed", range(20), ids=lambda s: f"seed{s}")
def test_rhp_count_from_known_roots(seed):
    # polynomial built from chosen roots (real and conjugate pairs), random signs
    rng = np.random.default_rng(1000 + seed)
    n_real, n_pairs = int(rng.integers(0, 4)), int(rng.integers(0, 4))
    real = rng.uniform(0.1, 3.0, n_real) * rng.choice([-1.0, 1.0], n_real)
    pr = rng.uniform(0.1, 3.0, n_pairs) * rng.choice([-1.0, 1.0], n_pairs)
    pi = rng.uniform(0.1, 3.0, n_pairs)
    roots = np.concatenate([real, pr + 1j * pi, pr - 1j * pi])
    if roots.size == 0:
        roots = np.array([-1.0])
    c = np.real(np.poly(roots)) * rng.uniform(0.5, 2.0)
    res = routh(c)
    assert res.n_rhp == int(np.sum(roots.real > 0))
    assert res.n_imag == 0


def test_table_by_hand():
    # s^3 + 2 s^2 + 3 s + 4: rows [1, 3], [2, 4], [(2*3 - 1*4)/2, 0] = [1, 0], [4, 0]
    res = routh([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(res.table, [[1, 3], [2, 4], [1, 0], [4, 0]], rtol=0, atol=1e-15)
    assert res.verdict == "stable" and not res.epsilon_used and not res.zero_row


@pytest.mark.parametrize(
    ("coefficients", "n_rhp"),
    [
        ([1, 2, 3, 6, 5, 3], 2),  # Nise example 6.2
        ([1, 2, 2, 4, 11, 10], 2),  # Nise example 6.3 (as printed in many texts)
        ([1, 1, 1, 1, 1], 2),  # (s^5 - 1)/(s - 1): fifth roots of unity, two with Re > 0
    ],
    ids=["nise-6.2", "nise-6.3", "roots-of-unity"],
)
def test_epsilon_method(coefficients, n_rhp):
    res = routh(coefficients)
    assert res.epsilon_used and not res.zero_row
    assert res.n_rhp == n_rhp == int(np.sum(np.roots(coefficients).real > 0))
    assert res.verdict == "unstable"


@pytest.mark.parametrize(
    ("roots", "n_rhp", "n_imag"),
    [
        ([-7, 2j, -2j, 1j * np.sqrt(2), -1j * np.sqrt(2)], 0, 4),  # Nise example 6.5
        ([2, -2, 1j, -1j], 1, 2),  # symmetric real pair and an imaginary pair
        ([1j, -1j, 1j, -1j], 0, 4),  # repeated imaginary pair: two zero rows
        ([0.0, -1.0, -2.0], 0, 1),  # a root at the origin
        ([0.0, 0.0, -1.0], 0, 2),  # double root at the origin
        ([3j, -3j, 0.5, -1.0], 1, 2),
    ],
    ids=["nise-6.5", "sym-real", "repeated-imag", "zero-root", "double-zero", "imag+rhp"],
)
def test_row_of_zeros(roots, n_rhp, n_imag):
    c = np.real(np.poly(roots))
    c = np.round(c, 12)  # np.poly leaves ~1e-16 residue in the coefficients that are zero
    res = routh(c)
    assert res.zero_row
    assert (res.n_rhp, res.n_imag) == (n_rhp, n_imag)
    assert res.verdict == ("unstable" if n_rhp else "marginal")
    assert res.auxiliary is not None
    # the auxiliary polynomial's roots are roots of the polynomial
    np.testing.assert_allclose(np.polyval(c, np.roots(res.auxiliary)), 0.0, atol=1e-8)


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e8], ids=["tiny", "unit", "huge"])
def test_scale_invariance(scale):
    c = np.array([1.0, 2.0, 3.0, 6.0, 5.0, 3.0]) * scale
    ref = routh(c / scale)
    res = routh(c)
    assert (res.n_rhp, res.verdict, res.epsilon_used) == (ref.n_rhp, ref.verdict, True)


def test_negative_leading_coefficient_and_leading_zeros():
    # -(s + 1)(s + 2) has the same roots as (s + 1)(s + 2); leading zeros are dropped
    res = routh([0.0, 0.0, -1.0, -3.0, -2.0])
    assert res.degree == 2 and res.verdict == "stable"


def test_constant_and_zero_polynomial():
    assert routh([5.0]).verdict == "stable"
    with pytest.raises(ValueError, match="zero polynomial"):
        routh([0.0, 0.0])


def test_to_dict_is_plain():
    import json

    d = routh([1, 7, 6, 42, 8, 56]).to_dict()
    assert json.loads(json.dumps(d)) == d
