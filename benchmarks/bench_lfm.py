"""Benchmarks of the LFM batch kernel and of an LFM Monte Carlo study.

The kernel, the Table 3 case (studies/paper-table3-lfm.toml: 400 min, step 0.01 min = 40,000
RK4 steps), one process, compile excluded (a warm-up call first):

* runs per second per core, from CPU time (``time.process_time``; the machine is shared, so
  wall time is printed too but not judged) -- target >= 500 runs/s, i.e. <= 50 ns per step;
* speedup over the straightforward per-step Python loop of ``baseline_loop.py`` (timed on a
  shorter duration and scaled by the number of steps) -- target >= 50x.

The study (when :mod:`drillctl.study.runner` is importable): a 2,000-run Monte Carlo of the
Table 3 case through :func:`drillctl.study.runner.run_study` into a temporary database:

* jobs=2 vs jobs=1 wall-time ratio -- target >= 1.7x (the median over REPEATS alternating
  pairs; the bare kernel on 2 threads vs 1 is measured beside each pair, for the ceiling this
  shared machine gives to two threads of pure compute);
* end-to-end (planning, fan-out, kernel, metrics, Parquet) with jobs=1 vs the bare kernel CPU
  time of the same runs -- target within 2x.

Prints a table with targets and PASS/FAIL and writes the figures to
``benchmarks/results.json``.  Run: ``.venv/bin/python benchmarks/bench_lfm.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from baseline_loop import simulate_loop  # noqa: E402
from cases import TABLE3, montecarlo_section, table3_case  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

from drillctl.kernels import layout as L  # noqa: E402
from drillctl.kernels.lfm import simulate_lfm_batch  # noqa: E402
from drillctl.kernels.lfm_simd import LANES  # noqa: E402
from drillctl.kernels.registry import lfm_steps  # noqa: E402
from drillctl.packing import pack, slice_runs  # noqa: E402
from drillctl.spec import load_scenario  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results.json"
MC_RUNS = 2000
REPEATS = 5


def _kernel_args(scenarios):
    pk = pack(scenarios)
    sv = scenarios[0].solver
    n_steps, every = lfm_steps(sv)
    arrays = pk.arrays
    return arrays, sv.step_min, n_steps, every


def _plan_kernel_args(plan):
    """The kernel arguments of every run of a plan (one group: one solver)."""
    from drillctl.study.columns import pack_rows

    b, _ = plan.batch(0, len(plan))
    pk, _, _ = pack_rows(plan.layout, list(b.groups), b.group_of, b.values, b.rows.seed)
    sv = plan.groups[0].scenario.solver
    n_steps, every = lfm_steps(sv)
    return pk.arrays, sv.step_min, n_steps, every


def bench_kernel(n_runs: int, overrides: dict | None = None) -> dict:
    """Table 3 case (with ``overrides``: --set style keys), ``n_runs`` identical runs in one
    kernel call."""
    scen = load_scenario(TABLE3, overrides)[0]
    arrays, h, n_steps, every = _kernel_args([scen] * n_runs)
    warm = slice_runs(arrays, slice(0, LANES))
    simulate_lfm_batch(*warm, h, 100, every)  # compile or load the cache
    c0, w0 = time.process_time(), time.perf_counter()
    _, status, _ = simulate_lfm_batch(*arrays, h, n_steps, every)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    assert (status == L.STATUS_OK).all()
    return {"runs": n_runs, "steps_per_run": n_steps, "cpu_s": cpu, "wall_s": wall,
            "runs_per_s_cpu": n_runs / cpu, "runs_per_s_wall": n_runs / wall,
            "ns_per_step_cpu": cpu / (n_runs * n_steps) * 1e9}


#: The controller variants whose cost is judged against the time-domain one (target 1.2x):
#: depth-domain integrators (gains equal at 200 ft/hr) and the Smith predictor.
VARIANTS = {
    "depth domain": {"controller.domain": "depth", "controller.kii": "0.003 /ft",
                     "controller.kia": "0.003 /ft"},
    "Smith predictor": {"controller.predictor": "smith"},
    "filtered Smith predictor": {"controller.predictor": "filtered-smith"},
}


def bench_variants(n_runs: int, repeats: int = 3) -> dict:
    """CPU ns per step of the time-domain case and of each :data:`VARIANTS`, the best of
    ``repeats`` interleaved measurements each (the machine is shared)."""
    cases = {"time domain": None, **VARIANTS}
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeats):
        for name, over in cases.items():
            best[name] = min(best[name], bench_kernel(n_runs, over)["ns_per_step_cpu"])
    return {"ns_per_step_cpu": best,
            "ratio": {name: best[name] / best["time domain"] for name in VARIANTS}}


def bench_baseline(n_steps_loop: int) -> dict:
    """The Python loop on the Table 3 case, ``n_steps_loop`` steps (one run)."""
    scen = load_scenario(TABLE3)[0]
    arrays, h, n_steps, _ = _kernel_args([scen])
    p = arrays[0][0]
    rop = arrays[2][0, 0]
    c0 = time.process_time()
    simulate_loop(p[L.INC0], p[L.AZI0], p[L.R_INC], p[L.R_AZI], p[L.KDLS], rop,
                  p[L.D_T] / rop, p[L.KPI], p[L.KII], p[L.KPA], p[L.KIA], p[L.GAIN_SCALE],
                  arrays[5][0, 0], arrays[6][0, 0], h, n_steps_loop,
                  qb=int(p[L.COMP]) == L.COMP_QB)
    cpu = time.process_time() - c0
    return {"steps_timed": n_steps_loop, "cpu_s": cpu,
            "ns_per_step_cpu": cpu / n_steps_loop * 1e9,
            "scaled_run_cpu_s": cpu * n_steps / n_steps_loop}


def _mc_study_file(tmp: Path, n_runs: int = MC_RUNS) -> Path:
    text = table3_case() + montecarlo_section(
        n_runs, 'disturbance.turn_rate = { dist = "normal", mean = "0.5 deg/100ft", '
        'std = "0.1 deg/100ft" }')
    path = tmp / "bench-table3-mc.toml"
    path.write_text(text)
    return path


def _kernel_walls(arrays, h, n_steps, every) -> tuple[float, float]:
    """Wall time of the bare kernel on the runs: in one thread, and split in two halves on
    two threads (the kernel releases the GIL).  Their ratio is what this machine gives two
    threads of pure kernel work: the ceiling of the study's 2-core speedup."""
    import threading

    w0 = time.perf_counter()
    simulate_lfm_batch(*arrays, h, n_steps, every)
    one = time.perf_counter() - w0
    half = arrays[0].shape[0] // 2
    threads = [threading.Thread(target=simulate_lfm_batch,
                                args=(*slice_runs(arrays, sl), h, n_steps, every))
               for sl in (slice(0, half), slice(half, None))]
    w0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return one, time.perf_counter() - w0


def bench_study(n_runs: int = MC_RUNS, repeats: int = REPEATS) -> dict | None:
    """The study: 2,000-run Monte Carlo via run_study, jobs=1 and jobs=2, vs the bare kernel."""
    try:
        from drillctl.store.db import RunDatabase
        from drillctl.study.plan import load_study, make_plan
        from drillctl.study.runner import RunOptions, run_study
    except ImportError as exc:  # pragma: no cover - depends on the tree
        return {"error": f"study runner not available: {exc}"}
    out: dict = {"runs": n_runs}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        study = load_study(_mc_study_file(tmp, n_runs))
        arrays, h, n_steps, every = _plan_kernel_args(make_plan(study))
        simulate_lfm_batch(*slice_runs(arrays, slice(0, LANES)), h, 100, every)
        c0 = time.process_time()
        simulate_lfm_batch(*arrays, h, n_steps, every)
        out["bare_kernel_cpu_s"] = time.process_time() - c0
        # alternate jobs=1 / jobs=2 (and the bare kernel on 1 / 2 threads) `repeats` times:
        # on a shared machine one pair is noise; the figures are the medians, the spread is
        # reported beside them
        walls: dict[int, list[float]] = {1: [], 2: []}
        kernel: dict[int, list[float]] = {1: [], 2: []}
        for rep in range(repeats):
            for jobs in (1, 2):
                db = RunDatabase(tmp / f"db{jobs}-{rep}")
                w0 = time.perf_counter()
                summary = run_study(study, db, RunOptions(jobs=jobs, fresh=True))
                walls[jobs].append(time.perf_counter() - w0)
                out[f"jobs{jobs}_ran"] = summary.ran
                out[f"jobs{jobs}_ok"] = summary.ok
            for threads, wall in zip((1, 2), _kernel_walls(arrays, h, n_steps, every),
                                     strict=True):
                kernel[threads].append(wall)
    for jobs in (1, 2):
        out[f"jobs{jobs}_wall_s"] = statistics.median(walls[jobs])
        out[f"jobs{jobs}_walls_s"] = walls[jobs]
    ratios = [a / b for a, b in zip(walls[1], walls[2], strict=True)]
    out["parallel_speedup"] = out["jobs1_wall_s"] / out["jobs2_wall_s"]
    out["parallel_speedup_pairs"] = ratios
    out["kernel_thread_speedup_pairs"] = [a / b for a, b in zip(kernel[1], kernel[2],
                                                                strict=True)]
    out["kernel_thread_speedup"] = statistics.median(kernel[1]) / statistics.median(kernel[2])
    out["end_to_end_over_kernel"] = out["jobs1_wall_s"] / out["bare_kernel_cpu_s"]
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1024, help="runs in the kernel benchmark")
    ap.add_argument("--loop-steps", type=int, default=2000,
                    help="steps of the timed Python baseline loop (scaled to 40,000)")
    ap.add_argument("--no-study", action="store_true", help="skip the issue-3 study benchmark")
    ap.add_argument("--mc-runs", type=int, default=MC_RUNS,
                    help="runs of the issue-3 Monte Carlo (target figures are for 2,000)")
    args = ap.parse_args(argv)

    k = bench_kernel(args.runs)
    b = bench_baseline(args.loop_steps)
    speedup = b["ns_per_step_cpu"] / k["ns_per_step_cpu"]
    study = None if args.no_study else bench_study(args.mc_runs)
    var = bench_variants(max(64, args.runs // 8))

    rows = [
        ("LFM Table 3 runs/s per core (CPU time)", f"{k['runs_per_s_cpu']:.0f}", ">= 500",
         k["runs_per_s_cpu"] >= 500.0),
        ("LFM ns per RK4 step per run (CPU time)", f"{k['ns_per_step_cpu']:.1f}", "<= 50",
         k["ns_per_step_cpu"] <= 50.0),
        ("LFM runs/s, wall time (shared machine)", f"{k['runs_per_s_wall']:.0f}", "info", None),
        ("speedup over Python loop (CPU time)", f"{speedup:.0f}x", ">= 50x", speedup >= 50.0),
    ]
    rows += [(f"{name} / time domain, ns per step (CPU)", f"{r:.2f}x", "<= 1.2x", r <= 1.2)
             for name, r in var["ratio"].items()]
    if study and "error" not in study:
        rows += [
            (f"MC {args.mc_runs:,} runs: jobs=1 wall [s], median", f"{study['jobs1_wall_s']:.2f}",
             "info", None),
            (f"MC {args.mc_runs:,} runs: jobs=2 wall [s], median", f"{study['jobs2_wall_s']:.2f}",
             "info", None),
            ("MC jobs=2 vs jobs=1 (median wall ratio)", f"{study['parallel_speedup']:.2f}x",
             ">= 1.7x", study["parallel_speedup"] >= 1.7),
            ("MC jobs=2 vs jobs=1, each pair", " ".join(
                f"{r:.2f}" for r in study["parallel_speedup_pairs"]), "info", None),
            ("bare kernel, 2 threads vs 1 (median)", f"{study['kernel_thread_speedup']:.2f}x",
             "info", None),
            ("bare kernel, 2 threads vs 1, each pair", " ".join(
                f"{r:.2f}" for r in study["kernel_thread_speedup_pairs"]), "info", None),
            ("MC end-to-end (jobs=1) / bare kernel", f"{study['end_to_end_over_kernel']:.2f}x",
             "<= 2x", study["end_to_end_over_kernel"] <= 2.0),
        ]
    print(f"LFM benchmark: Table 3 case, {k['runs']} runs x {k['steps_per_run']:,} RK4 steps, "
          f"1 process, {LANES} SIMD lanes, compile excluded (cpu count {os.cpu_count()})")
    print(f"  kernel: CPU {k['cpu_s']:.3f} s, wall {k['wall_s']:.3f} s")
    print(f"  Python baseline loop: {b['steps_timed']:,} steps timed in {b['cpu_s']:.3f} s CPU "
          f"({b['ns_per_step_cpu']:.0f} ns/step), scaled by steps to one 40,000-step run: "
          f"{b['scaled_run_cpu_s']:.1f} s")
    if study and "error" in study:
        print(f"  study benchmark skipped: {study['error']}")
    print_rows(rows)
    return write_results(RESULTS, {"kernel": k, "baseline_loop": b, "speedup_over_loop": speedup,
                                   "study": study, "variants": var}, rows)


if __name__ == "__main__":
    main()
