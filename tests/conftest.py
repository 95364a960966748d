"""Shared test set-up: make ``tests/`` importable so ``from reference import ...`` works."""

import sys
from pathlib import Path

_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


import pytest  # noqa: E402 - after the path set-up above


@pytest.fixture(scope="session")
def paper_db(tmp_path_factory) -> Path:
    """A database the reproduce step filled once (the paper studies swept, the analytic
    checks stored; ~10 s): what the claim and reproduction-report tests read."""
    from drillctl.reproduce import run_reproduction
    from drillctl.store.db import RunDatabase

    root = tmp_path_factory.mktemp("paper-db")
    run_reproduction(RunDatabase(root), jobs=2)
    return root


@pytest.fixture(scope="session")
def paper_data(paper_db):
    """What the report reads back from :func:`paper_db` (drillctl.reproduce.read_paper_data)."""
    from drillctl.reproduce import read_paper_data
    from drillctl.store.db import RunDatabase

    return read_paper_data(RunDatabase(paper_db))


@pytest.fixture
def no_pixels(monkeypatch):
    """matplotlib's rasterisation stubbed out (``Figure.savefig`` writes an empty file), for
    tests of what a report reads and builds rather than how its figures look (drawing a
    study report's figures costs ~10 s of CPU; the report tests draw them)."""
    from matplotlib.figure import Figure

    def savefig(self, fname, **kwargs):
        if hasattr(fname, "write"):
            fname.write(b"")
        else:
            Path(fname).write_bytes(b"")

    monkeypatch.setattr(Figure, "savefig", savefig)
