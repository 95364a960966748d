"""``python -m drillctl.warm`` (run by ``make install``) compiles every kernel signature the
CLI uses, so that the first sweep after installing loads the cache instead of compiling.

Checked in a fresh interpreter (the test session has compiled signatures of its own): the
set of compiled signatures of every numba dispatcher in :mod:`drillctl.kernels` after
:func:`drillctl.warm.warm` must not grow when the CLI then sweeps, simulates and analyses
shipped studies in the same process (``--jobs 1``: in-process, where the dispatchers are
visible).  A signature the warm-up missed would show up as a new entry.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = r"""
import importlib, json, pkgutil, sys
from numba.core.registry import CPUDispatcher
from typer.testing import CliRunner

import drillctl.kernels
from drillctl.cli import app
from drillctl.warm import warm

def signatures():
    out = {}
    for m in pkgutil.iter_modules(drillctl.kernels.__path__):
        mod = importlib.import_module(f"drillctl.kernels.{m.name}")
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                out[f"{m.name}.{name}"] = sorted(str(s) for s in obj.signatures)
    return out

warm()
before = signatures()
db = sys.argv[1]
runner = CliRunner()
codes = []
for study in ("paper-table3-lfm", "paper-table4-hfm", "delay-margin-map", "formation-montecarlo"):
    codes.append(runner.invoke(app, ["sweep", f"studies/{study}.toml", "--db", db,
                                     "--jobs", "1"]).exit_code)
for args in (["simulate", "studies/paper-table3-lfm.toml"],
             ["stability", "studies/paper-kharitonov.toml"],
             ["stability", "studies/paper-table3-lfm.toml"]):
    codes.append(runner.invoke(app, args).exit_code)
after = signatures()
print(json.dumps({"codes": codes, "before": before, "after": after}))
"""


@pytest.mark.slow
def test_warm_covers_every_signature_the_cli_uses(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "db")], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["codes"] == [0] * 7
    new = {k: sorted(set(v) - set(res["before"].get(k, []))) for k, v in res["after"].items()}
    new = {k: v for k, v in new.items() if v}
    assert not new, f"compiled after the warm-up: {new}"
    # the entry points themselves were compiled by the warm-up
    for kernel in ("lfm.simulate_lfm_batch", "hfm._batch_serial",
                   "pi_margins.pi_loop_margins", "crossings.phase_crossings",
                   "loop_margins.loop_margins"):
        assert res["before"][kernel], kernel
