"""Batch studies: :mod:`.design` (grid x Monte Carlo points), :mod:`.plan` (a study file ->
validated runs), :mod:`.runner` (batches -> joblib/dask -> the database) and :mod:`.worker`
(what a worker process runs).  Nothing is imported eagerly: a worker imports only
:mod:`.worker`.
"""
