"""The field metadata key that leaves a field out of the run id at a neutral value.

A field whose value equals ``metadata[HASH_OMIT]`` is left out of the run id
(:func:`drillctl.store.ids.run_id`).  For a field added to a scenario part (``scenario.py``,
``wellpath/plan.py``), at the value that keeps what the part meant before the field existed,
so that the runs that do not use it keep their ids.  A module of its own, importing nothing,
so that the parts that mark their fields and the store that hashes them need not import
each other.
"""

from __future__ import annotations

__all__ = ["HASH_OMIT"]

HASH_OMIT = "hash_omit"
