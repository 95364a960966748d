"""Every shipped study keeps its run ids: a stored run is recognised by the next drillctl.

``tests/run_ids.json`` holds, per shipped study (the stability-only ``paper-kharitonov``
aside), the number of its planned runs and the SHA-256 of their ids in design order, one per
line, as :meth:`drillctl.study.plan.Plan.run_ids_all` gave them at commit f761749 (before the
parameters were declared in ``drillctl/parameters.py``), or when the study was added (the
``tune-*`` studies).  A run id hashes the resolved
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
import platform
import re
from pathlib import Path

import pytest

from drillctl.study.plan import load_study, make_plan

ROOT = Path(__file__).resolve().parents[1]
PINNED = json.loads((Path(__file__).parent / "run_ids.json").read_text(encoding="utf-8"))


#: The architecture the pins were taken on: the draws through ``ndtri`` and ``exp`` are
#: pinned bit for bit there only (another architecture's compiler and C library may
#: contract or round them differently in the last bit; tests/README.md).
PINNED_ON = "x86_64"
_TRANSCENDENTAL = re.compile(r'dist\s*=\s*"(normal|lognormal|truncnormal|triangular)"')


def _draws_through_libm(name: str) -> bool:
    return bool(_TRANSCENDENTAL.search((ROOT / "studies" / f"{name}.toml").read_text()))


@pytest.mark.parametrize("name", sorted(PINNED))
def test_run_ids_are_unchanged(name):
    if _draws_through_libm(name) and platform.machine() != PINNED_ON:
        pytest.skip(f"{name} draws through ndtri/exp: its ids are pinned on {PINNED_ON} "
                    f"only, this is {platform.machine()} (tests/README.md)")
    ids = list(make_plan(load_study(ROOT / "studies" / f"{name}.toml")).run_ids_all())
    assert len(ids) == PINNED[name]["runs"]
    assert hashlib.sha256("\n".join(ids).encode()).hexdigest() == PINNED[name]["sha256"]


def test_every_shipped_study_is_pinned():
    shipped = {p.stem for p in (ROOT / "studies").glob("*.toml")} - {"paper-kharitonov"}
    assert shipped == set(PINNED)
