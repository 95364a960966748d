"""``make bench``: the LFM benchmarks (bench_lfm.py), the HFM one (bench_hfm.py) if present,
plan following (bench_wellpath.py), the error model in ``drillctl plan``
(bench_plan_uncertainty.py), drawn survey errors in the LFM kernel
(bench_survey_errors.py), the per-run loop margins against the kernel (bench_margins.py),
the auto-step Monte Carlo (bench_autostep.py), the campaign engine's (bench_engine.py), a
2-parameter tuning against a dense grid (bench_tune.py), the
commands' start-up (bench_startup.py), then the million-run campaign (bench_campaign.py; the
ten-million-run one with ``DRILLCTL_BENCH_BIG=1``, else extrapolated), the report of a
million-run Monte Carlo study (bench_report.py), then reading a million-run database and
compacting it (bench_read.py: the database is made once and kept outside the repository,
see its docstring).

Each benchmark runs in its own process (so one's compiled kernels and worker pools do not
disturb the other's timings); a summary of the exit codes is printed at the end.  Extra
arguments are passed to bench_lfm.py (e.g. ``--no-study``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    jobs = [("LFM kernel and the 2,000-run study",
             [sys.executable, str(HERE / "bench_lfm.py"), *argv])]
    if (HERE / "bench_hfm.py").exists():
        jobs.append(("HFM", [sys.executable, str(HERE / "bench_hfm.py")]))
    jobs.append(("plan following on the LFM", [sys.executable, str(HERE / "bench_wellpath.py")]))
    jobs.append(("ISCWSA error model in drillctl plan",
                 [sys.executable, str(HERE / "bench_plan_uncertainty.py")]))
    jobs.append(("drawn survey errors in the LFM kernel",
                 [sys.executable, str(HERE / "bench_survey_errors.py")]))
    jobs.append(("loop margins vs kernel", [sys.executable, str(HERE / "bench_margins.py")]))
    jobs.append(('step = "auto"', [sys.executable, str(HERE / "bench_autostep.py")]))
    jobs.append(("campaign engine", [sys.executable, str(HERE / "bench_engine.py")]))
    jobs.append(("drillctl tune", [sys.executable, str(HERE / "bench_tune.py")]))
    jobs.append(("command start-up", [sys.executable, str(HERE / "bench_startup.py")]))
    jobs.append(("a million-run campaign: threads, dask, memory, where the time goes "
                 "(DRILLCTL_BENCH_BIG=1: also ten million)",
                 [sys.executable, str(HERE / "bench_campaign.py")]))
    jobs.append(("the report of a million-run Monte Carlo study",
                 [sys.executable, str(HERE / "bench_report.py")]))
    jobs.append(("reading a million-run database: runs list, runs show, db compact",
                 [sys.executable, str(HERE / "bench_read.py")]))
    codes = []
    for name, cmd in jobs:
        print(f"=== {name}: {' '.join(Path(c).name for c in cmd[1:])}", flush=True)
        codes.append((name, subprocess.run(cmd, cwd=HERE.parent).returncode))
    print("=== summary")
    for name, code in codes:
        print(f"  {name}: {'completed' if code == 0 else f'FAILED (exit {code})'}")
    return max(code for _, code in codes)


if __name__ == "__main__":
    sys.exit(main())
