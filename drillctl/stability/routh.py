"""Routh-Hurwitz array of a real polynomial, with both special cases handled.

The paper tests the Kharitonov polynomials (Section 4, Tables 1-2) with the Routh-Hurwitz
criterion [Routh, 1905].  :func:`routh` builds the array for a polynomial of any degree,
coefficients highest power first (the :func:`numpy.roots` convention), and counts the
right-half-plane (RHP) roots from the sign changes of its first column.

Special cases
-------------
* **Zero in the first column, rest of the row not zero** (epsilon method): the zero is
  replaced by a small positive ``epsilon`` and the array continued; the sign changes are
  those of the limit ``epsilon -> 0+``.  ``epsilon`` is taken relative to the size of the
  neighbouring rows so the result does not depend on the scaling of the polynomial.
* **Row of zeros**: the polynomial has a factor with roots symmetric about the origin (the
  *auxiliary polynomial*, built from the row above).  The zero row is replaced by the
  coefficients of the auxiliary polynomial's derivative.  The sign changes from the
  auxiliary row down count the auxiliary polynomial's RHP roots; by symmetry as many are in
  the left half plane, and the remaining ``deg(aux) - 2 * changes`` lie on the imaginary
  axis.  Zero roots (trailing zero coefficients) are found this way, too.

Known limitation (of the method, not of this code): when the epsilon method is needed and
the polynomial *also* has imaginary-axis roots, the perturbation can hide the zero row and
the imaginary roots are then counted by the sign of ``epsilon`` terms; the verdict is then
flagged by ``epsilon_used``.  :func:`numpy.roots` is the independent check in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..plain import PlainData

#: Relative size below which an array entry counts as zero (entries are O(coefficients)).
ZERO_RTOL = 1e-10
#: Relative size of the epsilon that replaces a zero first-column entry.
EPSILON_REL = 1e-7

VERDICTS = ("stable", "marginal", "unstable")


@dataclass(frozen=True, eq=False)
class RouthResult(PlainData):
    """The Routh array of a polynomial and what it says.

    Attributes
    ----------
    coefficients : ndarray, shape (n + 1,)
        The polynomial, highest power first, leading zeros removed.
    table : ndarray, shape (n + 1, n // 2 + 1)
        Row ``i`` belongs to ``s^(n - i)``; special-case replacements are in the table
        (the epsilon, the derivative of the auxiliary polynomial).
    first_column : ndarray, shape (n + 1,)
    sign_changes : int
        Sign changes in the first column (epsilon -> 0+).
    n_rhp : int
        Number of roots with positive real part (equals ``sign_changes``).
    n_imag : int
        Number of roots on the imaginary axis (zero included), from the auxiliary
        polynomial; 0 when no row of zeros occurred.
    epsilon_used : bool
        A zero first-column entry was replaced by epsilon.
    zero_row : bool
        A row of zeros occurred (auxiliary polynomial derivative used).
    auxiliary : ndarray or None
        The first auxiliary polynomial (highest power first), if any.
    verdict : {"stable", "marginal", "unstable"}
        ``stable``: all roots in the open left half plane; ``marginal``: none in the RHP
        but some on the imaginary axis; ``unstable``: some in the RHP.
    """

    coefficients: np.ndarray
    table: np.ndarray
    first_column: np.ndarray
    sign_changes: int
    n_rhp: int
    n_imag: int
    epsilon_used: bool
    zero_row: bool
    auxiliary: np.ndarray | None
    verdict: str

    @property
    def degree(self) -> int:
        """Degree n of the polynomial."""
        return len(self.coefficients) - 1

    @property
    def hurwitz(self) -> bool:
        """True when every root lies in the open left half plane."""
        return self.verdict == "stable"


def _count_sign_changes(values: np.ndarray) -> int:
    signs = np.sign(values)
    signs = signs[signs != 0]
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def routh(coefficients) -> RouthResult:
    """Build the Routh array of a real polynomial and count its unstable roots.

    Parameters
    ----------
    coefficients : array_like of float, shape (n + 1,)
        Polynomial coefficients, highest power first (``[a_n, ..., a_1, a_0]``, the
        :func:`numpy.roots` convention; the paper's eq (14) lists them in ascending order).
        Leading zeros are dropped.

    Returns
    -------
    RouthResult

    Raises
    ------
    ValueError
        If the polynomial is identically zero or has non-finite coefficients.

    Notes
    -----
    Row recursion: ``r[i][j] = (r[i-1][0] r[i-2][j+1] - r[i-2][0] r[i-1][j+1]) / r[i-1][0]``.
    Special cases as in the module docstring.
    """
    c = np.atleast_1d(np.asarray(coefficients, dtype=float))
    if c.ndim != 1 or not np.all(np.isfinite(c)):
        raise ValueError("coefficients must be a 1-D array of finite numbers")
    nz = np.flatnonzero(c)
    if nz.size == 0:
        raise ValueError("the zero polynomial has no Routh array")
    c = c[nz[0] :]
    n = len(c) - 1
    width = n // 2 + 1
    table = np.zeros((n + 1, width))
    table[0, : len(c[0::2])] = c[0::2]
    if n >= 1:
        table[1, : len(c[1::2])] = c[1::2]

    epsilon_used = False
    zero_row = False
    auxiliary = None
    aux_row = -1  # index of the row that holds the first auxiliary polynomial
    aux_degree = 0

    def replace_zero_row(i: int) -> None:
        # row i is all zero: the row above defines the auxiliary polynomial of degree
        # n - i + 1 with only every other power present; replace row i by its derivative.
        nonlocal zero_row, auxiliary, aux_row, aux_degree
        deg = n - i + 1
        above = table[i - 1]
        powers = deg - 2 * np.arange(width)
        table[i] = 0.0
        deriv = above * powers
        deriv = deriv[powers >= 1]
        table[i, : len(deriv)] = deriv
        if not zero_row:
            zero_row = True
            aux_row = i - 1
            aux_degree = deg
            aux = np.zeros(deg + 1)
            k = np.arange(width)
            keep = powers >= 0
            aux[(deg - powers[keep])] = above[k[keep]]
            auxiliary = aux

    def fix_first_entry(i: int, scale: float) -> None:
        # entries are exact zeros here: rounding residue was cleared when the row was built
        nonlocal epsilon_used
        if not np.any(table[i]):
            replace_zero_row(i)
        if table[i, 0] == 0.0:
            epsilon_used = True
            table[i, 0] = EPSILON_REL * max(scale, float(np.max(np.abs(table[i]))))

    if n >= 1:
        fix_first_entry(1, float(np.max(np.abs(table[0]))))
    for i in range(2, n + 1):
        r0, r1 = table[i - 2], table[i - 1]
        pivot = r1[0]
        t1 = r0[1:]
        t2 = r0[0] * r1[1:] / pivot
        nxt = np.zeros(width)
        nxt[: width - 1] = t1 - t2
        # an entry that is only the rounding residue of a cancellation is a zero
        residue = np.abs(nxt[: width - 1]) <= ZERO_RTOL * (np.abs(t1) + np.abs(t2))
        nxt[: width - 1][residue] = 0.0
        table[i] = nxt
        fix_first_entry(i, float(max(np.max(np.abs(r0)), np.max(np.abs(r1)))))

    first = table[:, 0].copy()
    changes = _count_sign_changes(first)
    n_imag = 0
    if zero_row:
        changes_aux = _count_sign_changes(first[aux_row:])
        n_imag = aux_degree - 2 * changes_aux
    if changes > 0:
        verdict = "unstable"
    elif n_imag > 0:
        verdict = "marginal"
    else:
        verdict = "stable"
    return RouthResult(
        coefficients=c,
        table=table,
        first_column=first,
        sign_changes=changes,
        n_rhp=changes,
        n_imag=n_imag,
        epsilon_used=epsilon_used,
        zero_row=zero_row,
        auxiliary=auxiliary,
        verdict=verdict,
    )


def is_hurwitz(coefficients) -> bool:
    """True when every root of the polynomial lies in the open left half plane."""
    return routh(coefficients).hurwitz
