"""Batch studies: :mod:`.design` (``[sweep]`` / ``[montecarlo]`` -> a design),
:mod:`.points` (the design as data: grid x Monte Carlo points and their seeds),
:mod:`.sampling` (Monte Carlo distributions and point sets), :mod:`.plan` (a study file ->
validated runs), :mod:`.runner` (batches -> joblib/dask -> the database) and :mod:`.worker`
(what a worker process runs).  Nothing is imported eagerly: a worker imports only
:mod:`.worker`.
"""
