"""Where the well really is: the ISCWSA MWD survey error model.

::

    terms.py        the term tables (codes, weighting functions, magnitudes, propagation)
    propagation.py  ErrorModel; the covariance at every station (random/systematic/global)
    ellipsoid.py    1-sigma values, semi-axes, the high-side/lateral/along-hole frame
    header.py       [survey.error_model] -> ErrorModel
    draws.py        one run's drawn error terms and the stations they make (Monte Carlo)
    separation.py   the ISCWSA separation factor between two wells

The weighting functions themselves are in :mod:`drillctl.kernels.survey_weights` (plain
numpy, compiled for the kernels by :mod:`drillctl.kernels.survey_errors`).
"""

from .propagation import ErrorModel, station_covariance
from .terms import MODELS

__all__ = ["MODELS", "ErrorModel", "station_covariance"]
