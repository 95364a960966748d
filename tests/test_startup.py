"""Commands start fast: each imports what it needs, measured in a fresh process.

Robust to a loaded machine: the checks count the modules a command imports and name the
heavy packages it must not import (seconds of start-up between them: pandas, pyarrow,
numba and its LLVM, matplotlib, scipy, pint); the one time bound is on CPU time, far above
the quiet machine's (benchmarks/bench_startup.py measures the wall times).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pandas", "pyarrow", "numba", "llvmlite", "matplotlib", "scipy", "pint")

#: Modules ``import drillctl.cli`` brings in (212 with typer 0.2x, rich 15: the standard
#: library, typer, click, rich and drillctl's cli, terminal, errors) -- with room for
#: those libraries' next versions, not for a heavy package (pandas alone is ~500).
CLI_MODULES_AT_MOST = 320
#: CPU seconds of ``import drillctl.cli`` (0.1-0.15 s on a quiet machine).
CLI_IMPORT_CPU_S_AT_MOST = 1.5


def _imported(*args: str) -> dict:
    """The modules a fresh process has imported after ``drillctl ARGS`` (exit ignored)."""
    code = (
        "import json, sys\n"
        "from drillctl.cli import app\n"
        "try:\n"
        f"    app({list(args)!r}, prog_name='drillctl')\n"
        "except SystemExit:\n"
        "    pass\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "sys.__stdout__.write('\\n' + json.dumps({'n': len(sys.modules), 'heavy': heavy}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_importing_the_cli_is_light():
    code = ("import json, resource, sys\n"
            "from drillctl import cli\n"
            "u = resource.getrusage(resource.RUSAGE_SELF)\n"
            "print(json.dumps({'n': len(sys.modules), 'cpu': u.ru_utime + u.ru_stime,\n"
            f"                  'heavy': [m for m in {HEAVY!r} + ('numpy',)"
            " if m in sys.modules]}))\n")
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True).stdout)
    assert out["heavy"] == []
    assert out["n"] <= CLI_MODULES_AT_MOST
    assert out["cpu"] <= CLI_IMPORT_CPU_S_AT_MOST


@pytest.mark.parametrize("args", [["--help"], ["sweep", "--help"]], ids=" ".join)
def test_help_imports_no_heavy_package(args):
    assert _imported(*args)["heavy"] == []


@pytest.mark.parametrize("study", ["paper-table3-lfm.toml", "plan-following-hfm.toml"])
def test_validate_imports_no_heavy_package(study):
    """The loader, the design and the plan need numpy only: no registry of units, no
    Parquet, no compiled kernels (the heavy packages of a sweep)."""
    assert _imported("validate", str(ROOT / "studies" / study))["heavy"] == []
