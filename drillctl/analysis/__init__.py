"""Statistics shared by the reports and the tuner, apart from both (as SALib keeps
``analyze/`` apart from ``sample/``): :mod:`~drillctl.analysis.statistics` (a named
statistic of a column of runs: mean, median, min, max, percentiles).
"""
