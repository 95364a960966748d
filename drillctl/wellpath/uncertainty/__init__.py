"""Where the well really is: the ISCWSA MWD survey error model.

::

    terms.py        the term tables (codes, weighting functions, magnitudes, propagation)
    propagation.py  ErrorModel; the covariance at every station (random/systematic/global)
    ellipsoid.py    1-sigma values, semi-axes, the high-side/lateral/along-hole frame
    columns.py      the per-station columns of ``drillctl plan``
    draws.py        one run's drawn error terms and the stations they make (Monte Carlo)
    separation.py   the ISCWSA separation factor between two wells

``[survey.error_model]`` is read by the spec from its declarations in
:mod:`drillctl.parameters` (:func:`drillctl.spec.sections.read_error_model`).  The weighting
functions themselves are in :mod:`drillctl.kernels.survey_weights` (plain
numpy, compiled for the kernels by :mod:`drillctl.kernels.survey_errors`).
"""

from .propagation import ErrorModel, station_covariance
from .terms import MODELS

__all__ = ["MODELS", "ErrorModel", "station_covariance"]
