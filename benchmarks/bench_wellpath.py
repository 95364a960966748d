"""Cost of plan following on the LFM kernel bench.

The Table 3 case (studies/paper-table3-lfm.toml: 400 min, 40,000 RK4 steps) as shipped,
against the same runs following a well plan (a 3 deg/100 ft build and a turn from the
start, look-ahead 30 ft), and those runs with MWD surveys every 90 ft (0.1 deg / 0.5 deg
noise), each with attitude guidance and with position guidance (convergence length 300 ft,
from the continuous measurement or from the stations): CPU ns per RK4 step per run,
compile excluded, the median of REPEATS alternating calls (the machine is shared: one call
is noise), and each pair's ratio.  Targets: plan following at most 15 % over the plain
case, surveys and noise at most 10 % more, position guidance at most 15 % over attitude
guidance (median of the paired ratios).

Run: ``.venv/bin/python benchmarks/bench_wellpath.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cases import TABLE3  # noqa: E402

from drillctl.kernels.lfm import simulate_lfm_batch  # noqa: E402
from drillctl.kernels.lfm_simd import LANES  # noqa: E402
from drillctl.kernels.registry import lfm_steps  # noqa: E402
from drillctl.packing import pack, slice_runs  # noqa: E402
from drillctl.spec import load_scenario  # noqa: E402
from drillctl.wellpath.plan import WellPlan  # noqa: E402
from drillctl.wellpath.survey import Survey  # noqa: E402

REPEATS = 5
DEG = math.pi / 180.0


def variants() -> dict:
    """Name -> list of one scenario (repeated for the batch)."""
    s = load_scenario(TABLE3)[0]
    i0, a0 = s.initial.inc_rad, s.initial.azi_rad
    plan = WellPlan((0.0, 500.0, 1000.0, 3000.0),
                    (i0, i0 + 15 * DEG, i0 + 15 * DEG, i0 + 15 * DEG),
                    (a0, a0, a0 + 10 * DEG, a0 + 10 * DEG), look_ahead_ft=30.0)
    survey = Survey(90.0, 0.1 * DEG, 0.5 * DEG)
    los = dc.replace(plan, guidance="position", convergence_length_ft=300.0,
                     max_intercept_rad=10 * DEG)
    return {"plain": s, "plan": dc.replace(s, plan=plan),
            "survey": dc.replace(s, plan=plan, survey=survey),
            "position": dc.replace(s, plan=los),
            "pos+survey": dc.replace(s, plan=los, survey=survey)}


def ns_per_step(scen, n_runs: int) -> callable:
    pk = pack([scen] * n_runs)
    sv = scen.solver
    n_steps, every = lfm_steps(sv)
    arrays = pk.arrays
    simulate_lfm_batch(*slice_runs(arrays, slice(0, LANES)), sv.step_min, 100, every)

    def once() -> float:
        c0 = time.process_time()
        simulate_lfm_batch(*arrays, sv.step_min, n_steps, every)
        return (time.process_time() - c0) / (n_runs * n_steps) * 1e9

    return once


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    args = ap.parse_args(argv)
    calls = {k: ns_per_step(v, args.runs) for k, v in variants().items()}
    times: dict[str, list[float]] = {k: [] for k in calls}
    for _ in range(args.repeats):
        for k, f in calls.items():
            times[k].append(f())
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["plain"]
    print(f"{'variant':<10} {'ns/step (CPU, median)':>22} {'vs plain':>9}  all")
    for k, v in med.items():
        print(f"{k:<10} {v:>22.1f} {v / base:>8.3f}x  "
              + " ".join(f"{x:.1f}" for x in times[k]))
    ratio = med["plan"] / base
    print(f"plan following: {100 * (ratio - 1):+.1f} % (target <= +15 %): "
          f"{'PASS' if ratio <= 1.15 else 'FAIL'} (shared machine: noisy)")
    more = med["survey"] / med["plan"]
    print(f"surveys and noise over plan following: {100 * (more - 1):+.1f} % "
          f"(target <= +10 %): {'PASS' if more <= 1.10 else 'FAIL'}")
    paired = {}
    for pos, att in (("position", "plan"), ("pos+survey", "survey")):
        pairs = [a / b for a, b in zip(times[pos], times[att], strict=True)]
        paired[pos] = statistics.median(pairs)
        print(f"position guidance over attitude ({att}): {100 * (paired[pos] - 1):+.1f} % "
              f"(paired {' '.join(f'{x:.3f}' for x in pairs)}; target <= +15 %): "
              f"{'PASS' if paired[pos] <= 1.15 else 'FAIL'}")
    return {"ns_per_step": med, "all": times, "position_over_attitude": paired}


if __name__ == "__main__":
    main()
