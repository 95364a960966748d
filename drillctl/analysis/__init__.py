"""Statistics over stored runs, shared by the study report and the tuner.

Kept apart from :mod:`drillctl.report` (which lays results out) the way SALib keeps
``analyze/`` apart from ``sample/``: every function takes plain arrays or the columns of a
runs table it needs and returns numbers or a plain DataFrame; nothing here reads files,
draws or writes prose.

* :mod:`~drillctl.analysis.percentiles` -- percentiles over the finite values, per group;
* :mod:`~drillctl.analysis.proportions` -- binomial proportions with Wilson intervals;
* :mod:`~drillctl.analysis.correlation` -- Spearman rank correlations;
* :mod:`~drillctl.analysis.sobol` -- Sobol' indices of a Saltelli design, with bootstrap
  intervals;
* :mod:`~drillctl.analysis.spread` -- constant and near-constant columns, and identities
  (a column that is another times a design parameter);
* :mod:`~drillctl.analysis.runs` -- what the runs table holds: its metric columns, the
  controllers in their canonical order, convergence;
* :mod:`~drillctl.analysis.statistics` -- a named statistic of a column over runs (mean,
  median, min, max, ``pNN`` as numpy's linear percentile): the tuner's objective and
  requirements.
"""

from .correlation import average_ranks, spearman, spearman_table
from .percentiles import DEFAULT_PERCENTILES, finite, grouped_percentiles, percentile_name
from .proportions import proportion_table, wilson_interval
from .runs import (
    CHANNELS,
    DEMAND_COLUMNS,
    CurvatureDemand,
    controller_order,
    converged_mask,
    convergence_probability,
    curvature_demand,
    metric_candidates,
    metric_columns,
    metric_unit,
    status_counts,
    step_metric_columns,
)
from .sobol import SOBOL_COLUMNS, sobol_availability, sobol_sensitivity
from .spread import CONSTANT_RTOL, Identity, constant_columns, find_identity, relative_spread

__all__ = [
    "CHANNELS",
    "CONSTANT_RTOL",
    "CurvatureDemand",
    "DEMAND_COLUMNS",
    "DEFAULT_PERCENTILES",
    "Identity",
    "SOBOL_COLUMNS",
    "average_ranks",
    "constant_columns",
    "controller_order",
    "convergence_probability",
    "converged_mask",
    "curvature_demand",
    "find_identity",
    "finite",
    "grouped_percentiles",
    "metric_candidates",
    "metric_columns",
    "metric_unit",
    "percentile_name",
    "proportion_table",
    "relative_spread",
    "sobol_availability",
    "sobol_sensitivity",
    "spearman",
    "spearman_table",
    "status_counts",
    "step_metric_columns",
    "wilson_interval",
]
