"""``drillctl tune``: controller gains chosen for margin requirements over a whole design
and a Monte Carlo objective.

* :mod:`~drillctl.tune.problem` -- ``[tune]`` -> :class:`~drillctl.tune.problem.TuneProblem`;
* :mod:`~drillctl.tune.keys` -- the tunable keys (the seam to the keys' declaration);
* :mod:`~drillctl.tune.requirements` -- ``[tune.require]`` read, and evaluated on candidates;
* :mod:`~drillctl.tune.envelope` -- the design's loop margins for many candidates at once
  (the seam to the margin analysis);
* :mod:`~drillctl.tune.objective` -- a candidate's design through the sweep's engine;
* :mod:`~drillctl.tune.search` -- map, global search, refinement, trade-off;
* :mod:`~drillctl.tune.tuning` -- a study file to a :class:`~drillctl.tune.tuning.TuneResult`;
* :mod:`~drillctl.tune.tuned` -- the study file with the chosen values.

The candidates a tuning evaluated are kept in the run database
(:mod:`drillctl.store.tunings`); ``drillctl report`` draws them
(:mod:`drillctl.report.tuning`).
"""

from .tuning import TuneResult, Tuning, load_tuning, run_tuning

__all__ = ["TuneResult", "Tuning", "load_tuning", "run_tuning"]
