"""The test of a Monte Carlo's spread against a covariance (importable helper, not a test
file).

H0: the rows of e [N, 3] are independent N(0, Sigma).  With S = sum e e^T / N (about the
known mean 0):

* covariance: the likelihood-ratio statistic N (tr(S Sigma^-1) - ln det(S Sigma^-1) - 3),
  asymptotically chi^2 with 6 degrees of freedom;
* mean: N ebar^T Sigma^-1 ebar, chi^2 with 3 degrees of freedom.

Each is refused above its 0.999 quantile (:data:`CHI2_6_0999`, :data:`CHI2_3_0999`): the
false-alarm rate of a correct implementation is 0.1 % per statistic.
"""

from __future__ import annotations

import math

import numpy as np

CHI2_6_0999 = 22.4577
CHI2_3_0999 = 16.2662


def spread_statistics(e, sigma) -> tuple[float, float]:
    """(likelihood-ratio statistic, mean statistic) of samples ``e`` [N, 3] against
    ``sigma`` [3, 3] (module docstring)."""
    e = np.asarray(e, dtype=float)
    n = e.shape[0]
    inv = np.linalg.inv(sigma)
    a = (e.T @ e / n) @ inv
    lr = n * (np.trace(a) - math.log(np.linalg.det(a)) - 3.0)
    mean = e.mean(axis=0)
    return float(lr), float(n * mean @ inv @ mean)
