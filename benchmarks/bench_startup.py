"""Benchmark of the commands' start-up: ``drillctl --help``, ``runs list`` on a small
database, ``validate`` of shipped studies, a 1-run sweep, ``stability``.

Each command runs in a fresh process (the disk cache warm: one untimed run first), the
commands interleaved ``--repeats`` times (the machine is shared: medians, and the load
average printed beside them).  Wall time and CPU time (user + system, of the process and
its threads) are measured; the targets are on wall time (a quiet machine):

* ``drillctl --help`` and ``drillctl runs list`` (a database of one 4-run study) within
  0.3 s;
* a 1-run sweep (the Table 3 case, QBPI, a new database each time) within 0.8 s;
* ``drillctl validate`` of a shipped study (``paper-table3-lfm.toml``) within 0.6 s.

Where the time goes: for each command, ``python -X importtime``'s self time summed per
top-level package (the imports), and the remainder of the wall time (the work); the units
options are timed apart (pint's registry built, pint's registry from its disk cache,
drillctl's table).

Run: ``.venv/bin/python benchmarks/bench_startup.py [--repeats N]``; figures go to
``benchmarks/results_startup.json``.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import table3_case  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_startup.json"
DRILLCTL = [sys.executable, "-m", "drillctl"]
STUDIES = ROOT / "studies"
HEAVY = ("pandas", "pyarrow", "numba", "matplotlib", "scipy", "pint")


def _measured(cmd: list[str], env=None) -> tuple[float, float, int]:
    """(wall s, CPU s, exit code) of a fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    return wall, usage.ru_utime + usage.ru_stime, os.waitstatus_to_exitcode(status)


def _import_profile(cmd: list[str]) -> tuple[float, dict[str, float], list[str]]:
    """(total import self time s, self time per top-level package s, heavy packages
    imported) of one run of ``cmd`` under ``python -X importtime``."""
    out = subprocess.run([cmd[0], "-X", "importtime", *cmd[1:]], capture_output=True,
                         text=True)
    per: collections.Counter = collections.Counter()
    for line in out.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+\d+ \| *(\S+)", line)
        if m:
            per[m[2].split(".")[0]] += int(m[1]) / 1e6
    return sum(per.values()), dict(per.most_common(8)), [h for h in HEAVY if h in per]


def _one_run_study(tmp: Path) -> Path:
    path = tmp / "one.toml"
    text = table3_case().replace('name = "paper-table3-lfm"', 'name = "one-run"')
    path.write_text(text + '\n[sweep]\ncontroller.kind = ["qbpi"]\n')
    return path


def _units_options(repeats: int, tmp: Path) -> dict:
    """Seconds to read "8 deg/100ft" in a fresh process: pint's registry built (how
    drillctl read units before), pint's registry from its disk cache, drillctl's table."""
    cache = tmp / "pint-cache"
    code = {
        "pint registry built": "import pint; u = pint.UnitRegistry(); "
                               "u.Quantity('8 deg/(100 ft)').to('rad/ft')",
        "pint registry from its cache": f"import pint; u = pint.UnitRegistry(cache_folder="
                                        f"{str(cache)!r}); "
                                        "u.Quantity('8 deg/(100 ft)').to('rad/ft')",
        "drillctl.units table": "from drillctl.units import parse_quantity; "
                                "parse_quantity('8 deg/100ft', 'curvature')",
        "python alone": "pass",
    }
    _measured([sys.executable, "-c", code["pint registry from its cache"]])  # fills the cache
    walls: dict[str, list[float]] = {k: [] for k in code}
    for _ in range(repeats):
        for k, c in code.items():
            walls[k].append(_measured([sys.executable, "-c", c])[0])
    return {k: statistics.median(v) for k, v in walls.items()}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    out: dict = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        small = tmp / "small-db"
        subprocess.run([*DRILLCTL, "sweep", str(STUDIES / "paper-table3-lfm.toml"), "--db",
                        str(small)], check=True, capture_output=True)
        one = _one_run_study(tmp)
        fresh = iter(range(10 ** 6))
        commands = {
            "--help": lambda: [*DRILLCTL, "--help"],
            "runs list (small db)": lambda: [*DRILLCTL, "runs", "list", "--db", str(small)],
            "validate paper-table3-lfm": lambda: [*DRILLCTL, "validate",
                                                  str(STUDIES / "paper-table3-lfm.toml")],
            "validate robustness-campaign": lambda: [*DRILLCTL, "validate", str(
                STUDIES / "robustness-campaign.toml")],
            "sweep, 1 run (new db)": lambda: [*DRILLCTL, "sweep", str(one), "--db",
                                              str(tmp / f"db{next(fresh)}")],
            "stability paper-kharitonov": lambda: [*DRILLCTL, "stability", str(
                STUDIES / "paper-kharitonov.toml")],
        }
        walls: dict[str, list[float]] = {k: [] for k in commands}
        cpus: dict[str, list[float]] = {k: [] for k in commands}
        for make in commands.values():  # disk cache warm, kernels' cache loaded once
            _measured(make())
        for _ in range(args.repeats):
            for name, make in commands.items():
                wall, cpu, code = _measured(make())
                if code != 0:
                    raise SystemExit(f"{name}: exit code {code}")
                walls[name].append(wall)
                cpus[name].append(cpu)
        profiles = {name: _import_profile(make()) for name, make in commands.items()}
        out["units"] = _units_options(args.repeats, tmp)
    out["load_after"] = os.getloadavg()
    out["commands"] = {
        name: {"wall_s": statistics.median(walls[name]), "walls_s": walls[name],
               "cpu_s": statistics.median(cpus[name]), "import_s": profiles[name][0],
               "imports_by_package_s": profiles[name][1], "heavy_imports": profiles[name][2]}
        for name in commands}
    targets = {"--help": 0.3, "runs list (small db)": 0.3, "validate paper-table3-lfm": 0.6,
               "sweep, 1 run (new db)": 0.8}
    rows = []
    for name, c in out["commands"].items():
        target = targets.get(name)
        rows.append((f"{name}: wall [s], median", f"{c['wall_s']:.2f}",
                     f"<= {target}" if target else "info",
                     None if target is None else c["wall_s"] <= target))
        rows.append(("  CPU / imports (self time) [s]",
                     f"{c['cpu_s']:.2f}/{c['import_s']:.2f}", "info", None))
        top = ", ".join(f"{k} {v:.2f}" for k, v in list(c["imports_by_package_s"].items())[:5])
        rows.append((f"  imports: {top}; heavy: {', '.join(c['heavy_imports']) or 'none'}",
                     "", "", None))
    for name, wall in out["units"].items():
        rows.append((f"units: {name} [s]", f"{wall:.3f}", "info", None))
    print(f"start-up benchmark (cpu count {os.cpu_count()}; load average before "
          f"{out['load_before'][0]:.2f}, after {out['load_after'][0]:.2f})")
    print_rows(rows, value_width=9, target_width=8)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
