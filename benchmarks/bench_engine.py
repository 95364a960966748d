"""Benchmarks of the campaign engine: planning, validation, memory, end-to-end Monte Carlo.

Targets (measured in one run; the machine is shared, so figures are noisy):

* planning (design slices, discrete groups, bulk run-id hashing) of a 200,000-run grid
  sweep: at most 5 us per run;
* ``drillctl validate`` of a 50,000,000-run Monte Carlo (a normal ROP, so its column is
  scanned): within 2 s and 300 MB resident (a fresh process: imports included);
* ``drillctl sweep`` of a 2,000,000-run grid of short runs (1 min at 0.05 min) with
  ``timeseries = "none"`` on two jobs: under 400 MB resident;
* the 4,000-run Monte Carlo of the Table 3 case with ROP and drop rate drawn per run
  (400 min, step 0.01 min, record every 4 min): end to end on two jobs at most 1.3x the
  bare kernel on two threads, and jobs=2 vs jobs=1 wall ratio (median of the pairs) at
  least 1.8.

Run: ``.venv/bin/python benchmarks/bench_engine.py [--quick]``; figures go to
``benchmarks/results_engine.json``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_lfm import _kernel_walls, _plan_kernel_args  # noqa: E402
from cases import DROP_RATE_UNIFORM, montecarlo_section, table3_case  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_engine.json"
DRILLCTL = [sys.executable, "-c", "from drillctl.cli import app; app()"]


def _base(name: str, solver: str | None = None) -> str:
    text = table3_case().replace('name = "paper-table3-lfm"', f'name = "{name}"')
    if solver is not None:
        head, rest = text.split("[solver]\n", 1)
        text = head + "[solver]\n" + solver + "\n" + rest.split("\n\n", 1)[1]
    return text


def _run_measured(cmd: list[str]) -> tuple[float, float, int]:
    """(wall s, max resident MB, exit code) of a fresh process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stderr.close()
    return wall, usage.ru_maxrss / 1024.0, proc.returncode


def bench_planning(tmp: Path, n_runs: int = 200_000) -> dict:
    from drillctl.study.plan import load_study, make_plan

    path = tmp / "plan.toml"
    path.write_text(_base("bench-plan", 'duration = "20 min"\nstep = "0.01 min"\n'
                          'record_every = "1 min"\n') +
                    '\n[sweep]\ntool.rop = { start = "100 ft/hr", stop = "300 ft/hr", '
                    'num = 400 }\ntool.sensor_offset = { start = "5 ft", stop = "45 ft", '
                    f'num = {n_runs // 400} }}\n')
    t0 = time.perf_counter()
    plan = make_plan(load_study(path))
    n = 0
    for start in range(0, len(plan), 8192):
        batch, _ = plan.batch(start, start + 8192)
        n += len(batch)
    wall = time.perf_counter() - t0
    return {"runs": n, "wall_s": wall, "us_per_run": wall / n * 1e6}


def bench_validate(tmp: Path, n_runs: int = 50_000_000) -> dict:
    path = tmp / "validate.toml"
    path.write_text(_base("bench-validate") + montecarlo_section(
        n_runs, 'tool.rop = { dist = "normal", mean = "200 ft/hr", std = "20 ft/hr" }'))
    wall, mb, code = _run_measured([*DRILLCTL, "validate", str(path)])
    return {"runs": n_runs, "wall_s": wall, "max_rss_mb": mb, "exit_code": code}


def bench_big_sweep(tmp: Path, n_runs: int = 2_000_000) -> dict:
    path = tmp / "big.toml"
    path.write_text(_base("bench-big", 'duration = "1 min"\nstep = "0.05 min"\n'
                          'record_every = "0.5 min"\n') +
                    '\n[sweep]\ndisturbance.turn_rate = { start = "0 deg/100ft", '
                    'stop = "1 deg/100ft", num = 1000 }\ninitial.azi = { start = "10 deg", '
                    f'stop = "20 deg", num = {n_runs // 1000} }}\n'
                    '\n[storage]\ntimeseries = "none"\n')
    wall, mb, code = _run_measured([*DRILLCTL, "sweep", str(path), "--db", str(tmp / "bigdb"),
                                    "--jobs", "2"])
    return {"runs": n_runs, "wall_s": wall, "max_rss_mb": mb, "exit_code": code,
            "us_per_run": wall / n_runs * 1e6}


def _mc_file(tmp: Path, n_runs: int) -> Path:
    path = tmp / "mc.toml"
    path.write_text(_base("bench-mc", 'duration = "400 min"\nstep = "0.01 min"\n'
                          'record_every = "4 min"\n') +
                    montecarlo_section(
                        n_runs, 'tool.rop = { dist = "uniform", low = "100 ft/hr", '
                        'high = "300 ft/hr" }', DROP_RATE_UNIFORM))
    return path


def bench_monte_carlo(tmp: Path, n_runs: int = 4000, repeats: int = 3) -> dict:
    from drillctl.kernels.lfm import simulate_lfm_batch
    from drillctl.kernels.lfm_simd import LANES
    from drillctl.packing import slice_runs
    from drillctl.store.db import RunDatabase
    from drillctl.study.plan import load_study, make_plan
    from drillctl.study.runner import RunOptions, run_study

    study = load_study(_mc_file(tmp, n_runs))
    arrays, h, n_steps, every = _plan_kernel_args(make_plan(study))
    simulate_lfm_batch(*slice_runs(arrays, slice(0, LANES)), h, 100, every)  # compiled
    walls: dict[int, list[float]] = {1: [], 2: []}
    kernel: dict[int, list[float]] = {1: [], 2: []}
    for rep in range(repeats):
        for jobs in (1, 2):
            w0 = time.perf_counter()
            run_study(study, RunDatabase(tmp / f"mc{jobs}-{rep}"), RunOptions(jobs=jobs))
            walls[jobs].append(time.perf_counter() - w0)
        for threads, wall in zip((1, 2), _kernel_walls(arrays, h, n_steps, every), strict=True):
            kernel[threads].append(wall)
    e2e = [w / k for w, k in zip(walls[2], kernel[2], strict=True)]
    pairs = [a / b for a, b in zip(walls[1], walls[2], strict=True)]
    return {"runs": n_runs, "jobs1_walls_s": walls[1], "jobs2_walls_s": walls[2],
            "kernel1_walls_s": kernel[1], "kernel2_walls_s": kernel[2],
            "jobs2_over_kernel2": statistics.median(e2e), "jobs2_over_kernel2_pairs": e2e,
            "speedup_2_jobs": statistics.median(pairs), "speedup_pairs": pairs}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="a tenth of every size (figures not comparable with the targets)")
    args = ap.parse_args(argv)
    scale = 10 if args.quick else 1
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        out["planning"] = bench_planning(tmp, 200_000 // scale)
        out["validate"] = bench_validate(tmp, 50_000_000 // scale)
        out["big_sweep"] = bench_big_sweep(tmp, 2_000_000 // scale)
        out["monte_carlo"] = bench_monte_carlo(tmp, 4000 // scale)
    p, v, b, m = out["planning"], out["validate"], out["big_sweep"], out["monte_carlo"]
    rows = [
        (f"planning, {p['runs']:,}-run sweep [us/run]", f"{p['us_per_run']:.2f}", "<= 5",
         p["us_per_run"] <= 5.0),
        (f"validate {v['runs']:,}-run MC: wall [s]", f"{v['wall_s']:.2f}", "<= 2",
         v["wall_s"] <= 2.0 and v["exit_code"] == 0),
        (f"validate {v['runs']:,}-run MC: max RSS [MB]", f"{v['max_rss_mb']:.0f}", "<= 300",
         v["max_rss_mb"] <= 300.0),
        (f"sweep {b['runs']:,} short runs, 2 jobs: max RSS [MB]", f"{b['max_rss_mb']:.0f}",
         "< 400", b["max_rss_mb"] < 400.0 and b["exit_code"] == 0),
        (f"sweep {b['runs']:,} short runs, 2 jobs: wall [s]", f"{b['wall_s']:.1f}", "info",
         None),
        (f"MC {m['runs']:,} runs, 2 jobs / bare kernel 2 threads",
         f"{m['jobs2_over_kernel2']:.2f}x", "<= 1.3x", m["jobs2_over_kernel2"] <= 1.3),
        ("MC jobs=2 vs jobs=1 (median of pairs)", f"{m['speedup_2_jobs']:.2f}x", ">= 1.8x",
         m["speedup_2_jobs"] >= 1.8),
        ("MC jobs=2 vs jobs=1, each pair", " ".join(f"{r:.2f}" for r in m["speedup_pairs"]),
         "info", None),
        ("bare kernel 2 threads vs 1 (the machine's ceiling)", " ".join(
            f"{a / b:.2f}" for a, b in zip(m["kernel1_walls_s"], m["kernel2_walls_s"],
                                           strict=True)), "info", None),
        ("MC walls jobs=1 / jobs=2 / kernel 2 threads [s]", " / ".join(
            f"{statistics.median(m[k]):.1f}" for k in ("jobs1_walls_s", "jobs2_walls_s",
                                                       "kernel2_walls_s")), "info", None),
    ]
    print(f"campaign engine benchmark (cpu count {os.cpu_count()}"
          f"{', --quick' if args.quick else ''})")
    print_rows(rows)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
