"""Every shipped study keeps its run ids: a stored run is recognised by the next drillctl.

``tests/run_ids.json`` holds, per shipped study (the stability-only ``paper-kharitonov``
aside), the number of its planned runs and the SHA-256 of their ids in design order, one per
line, as :meth:`drillctl.study.plan.Plan.run_ids_all` gave them at commit f761749 (before the
parameters were declared in ``drillctl/parameters.py``).  A run id hashes the resolved
scenario of the run's group, its continuous design values in internal units and its seed
(:mod:`drillctl.study.plan`): a change in any of them, or in how the spec resolves a file,
changes the ids and makes every stored run look new.  Ids are strings of hashed bytes, the
same on every CPU where the hashed values have the same bits: unit conversions and uniform
draws always do; normal, lognormal and truncnormal draws (``ndtri``, ``exp``) do wherever the
C library rounds them alike (tests/README.md).  ``plan-following`` is pinned as it is
since it follows its plan by position guidance to an end depth (its file changed: new runs
by design; its earlier, attitude-guidance ids were the f761749 ones to the end).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from drillctl.study.plan import load_study, make_plan

ROOT = Path(__file__).resolve().parents[1]
PINNED = json.loads((Path(__file__).parent / "run_ids.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("name", sorted(PINNED))
def test_run_ids_are_unchanged(name):
    ids = list(make_plan(load_study(ROOT / "studies" / f"{name}.toml")).run_ids_all())
    assert len(ids) == PINNED[name]["runs"]
    assert hashlib.sha256("\n".join(ids).encode()).hexdigest() == PINNED[name]["sha256"]


def test_every_shipped_study_is_pinned():
    shipped = {p.stem for p in (ROOT / "studies").glob("*.toml")} - {"paper-kharitonov"}
    assert shipped == set(PINNED)
