"""``drillctl tune`` on a 2-parameter problem: its time, and its objective against the best
feasible point of a dense grid over the same bounds.

The problem: the Table 3 case (studies/paper-table3-lfm.toml: 400 min, step 0.01 min) under
the per-a reading of the gains, a 100-sample Monte Carlo of the ROP (uniform 50..300 ft/hr)
and the drop rate (uniform 0..2 deg/100ft); tune ``controller.kpa`` (0.01..1, log) and
``controller.kia`` (1e-4..0.1 /min, log), the inclination loop's gains tied to them;
minimise the p95 of the azimuth IAE; require a delay margin of 30 ft and a phase margin of
30 deg on both loops at every design point.

Figures (one process, kernels loaded from numba's cache first):

* the tuning's wall time on ``--jobs`` worker threads (the search and the 10-level
  trade-off curve, as ``drillctl tune`` runs it), its Monte Carlo and margin evaluations;
  target: within 60 s on two cores;
* the dense grid: ``--grid`` x ``--grid`` log-spaced points over the same box, the margins
  of every point, the objective of every point that meets them (the same engine, seeds and
  statistic), its best; target: the tuning no worse than it;
* the load average before and after, and the process's CPU time over all its threads (the
  machine is shared: on a loaded one the wall time says little, the CPU time over the
  cores is what an idle machine would take at best), and the runs per CPU second of one
  evaluation alone (the kernel's speed as this machine gives it now).

Run: ``.venv/bin/python benchmarks/bench_tune.py [--jobs 2] [--grid 40]``; figures are
written to ``benchmarks/results_tune.json``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cases import DROP_RATE_UNIFORM, montecarlo_section, table3_case  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

from drillctl.tune import load_tuning, run_tuning  # noqa: E402
from drillctl.tune.objective import MonteCarlo  # noqa: E402
from drillctl.tune.search import Search  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_tune.json"
TARGET_S = 60.0
ROP_UNIFORM = 'tool.rop = { dist = "uniform", low = "50 ft/hr", high = "300 ft/hr" }'
TUNE = """
[tune]
objective = { metric = "azi_iae_rad_min", statistic = "p95" }
[tune.params]
controller.kpa = { low = 0.01, high = 1.0, scale = "log" }
controller.kia = { low = "0.0001 /min", high = "0.1 /min", scale = "log" }
controller.kpi = { tie = "controller.kpa" }
controller.kii = { tie = "controller.kia" }
[tune.require]
delay_margin = "30 ft"
phase_margin = "30 deg"
"""


def study_text(samples: int) -> str:
    """The bench problem as a study file (module docstring)."""
    text = table3_case().replace('kind = "qbpi"', 'kind = "qbpi"\ngain_basis = "per-a"')
    return text + montecarlo_section(samples, ROP_UNIFORM, DROP_RATE_UNIFORM) + TUNE


def dense_grid(tuning, envelope, n: int, jobs: int) -> dict:
    """The best feasible point of an n x n grid over the box (module docstring)."""
    t0 = time.perf_counter()
    with MonteCarlo(tuning.study, tuning.problem, jobs) as mc:
        s = Search(tuning.problem, envelope, mc, tuning.study.seed)
        g = np.linspace(0.0, 1.0, n)
        u = np.array([(a, b) for a in g for b in g])
        ok = s.slack(u) >= 0.0
        cands = s.simulate(u[ok], "grid")
    values = [c.evaluation.objective if s.feasible(c) else np.inf for c in cands]
    best = int(np.argmin(values))
    return {"points": n * n, "feasible": int(ok.sum()), "best": float(values[best]),
            "best_params": dict(cands[best].overrides), "wall_s": time.perf_counter() - t0}


def bench(samples: int, jobs: int, grid: int) -> dict:
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmpd:
        path = Path(tmpd) / "bench-tune.toml"
        path.write_text(study_text(samples))
        warm = load_tuning(path)
        with MonteCarlo(warm.study, warm.problem, 1) as mc:  # load the kernels, calibrate
            mc.run([{}])
            c0 = time.process_time()
            mc.run([{}])
            runs_per_cpu_s = samples / (time.process_time() - c0)
        t0, c0 = time.perf_counter(), time.process_time()
        tuning = load_tuning(path)
        result = run_tuning(tuning, jobs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    load1 = os.getloadavg()
    info = result.to_dict()
    ref = dense_grid(tuning, result.envelope, grid, jobs)
    load2 = os.getloadavg()
    search = [c for c in result.search.candidates
              if c.evaluation is not None and c.phase != "tradeoff"]
    return {"samples": samples, "jobs": jobs, "wall_s": wall, "cpu_s": cpu,
            "runs_per_cpu_s": runs_per_cpu_s,
            "objective": info["objective"],
            "params": info["params"], "margins": info["margins"],
            "evaluations": info["evaluations"], "search_evaluations": len(search),
            "margin_evaluations": info["margin_evaluations"],
            "tradeoff": info["tradeoff"], "grid": ref,
            "load_average": {"before": load0, "after_tune": load1, "after_grid": load2}}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100, help="Monte Carlo samples")
    ap.add_argument("--jobs", type=int, default=2, help="worker threads")
    ap.add_argument("--grid", type=int, default=40, help="points per side of the dense grid")
    args = ap.parse_args(argv)
    out = bench(args.samples, args.jobs, args.grid)
    value, best = out["objective"]["value"], out["grid"]["best"]
    print(f"Tuning benchmark: Table 3 case, per-a gains, {out['samples']} Monte Carlo samples "
          f"(ROP 50..300 ft/hr, drop rate 0..2 deg/100ft), 400 min at 0.01 min; kpa, kia "
          f"(kpi = kpa, kii = kia); p95 azimuth IAE; delay margin >= 30 ft, phase margin >= "
          f"30 deg; {out['jobs']} worker threads")
    la = out["load_average"]
    print(f"  load average (1 min): {la['before'][0]:.2f} before, {la['after_tune'][0]:.2f} "
          f"after the tuning, {la['after_grid'][0]:.2f} after the grid")
    rows = [
        ("tuning wall time (search + trade-off) [s]", f"{out['wall_s']:.1f}",
         f"<= {TARGET_S:.0f}", out["wall_s"] <= TARGET_S),
        ("its CPU time, all threads [s]", f"{out['cpu_s']:.1f}", "info", None),
        ("one evaluation alone, runs per CPU second", f"{out['runs_per_cpu_s']:.0f}", "info",
         None),
        ("Monte Carlo evaluations (search / all)",
         f"{out['search_evaluations']}/{out['evaluations']}", "info", None),
        ("margin evaluations (candidates)", f"{out['margin_evaluations']}", "info", None),
        ("objective at the chosen values [rad min]", f"{value:.6g}", "info", None),
        ("objective at the study's values [rad min]",
         f"{out['objective']['baseline']:.6g}", "info", None),
        (f"best feasible of the {args.grid}x{args.grid} grid [rad min]", f"{best:.6g}",
         "info", None),
        ("tuning vs grid (objective ratio)", f"{value / best:.4f}", "<= 1", value <= best),
        ("grid: feasible points / wall [s]",
         f"{out['grid']['feasible']}/{out['grid']['wall_s']:.0f}", "info", None),
    ]
    print_rows(rows, value_width=11, target_width=6)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
