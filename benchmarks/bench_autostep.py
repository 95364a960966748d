"""Benchmark of ``solver.step = "auto"``: the 4,000-run Monte Carlo of the Table 3 case.

The Table 3 case (studies/paper-table3-lfm.toml, QBPI, physical gains) with the ROP and the
drop rate drawn per run (so every run has its own delay, eq 72, and its own loop margins),
400 min, record every 4 min, run end to end (plan, fan-out, kernel, metrics, margins,
Parquet) through :func:`drillctl.study.runner.run_study` with two jobs, fixed and auto
alternated ``--repeats`` times (medians: the machine is shared):

* fixed step 0.01 min (40,000 RK4 steps a run) vs ``step = "auto"``, ``tolerance = "1e-6
  rad"`` -- target: auto at least 5x faster end to end;
* the steps the rule chose (how many runs each), and the attitude error of the auto step
  measured against the independent reference (tests/reference.py) on a sample of runs --
  target: below the tolerance;
* the runs whose events the kernel makes exact (tests/stepsize_cases.py ``EVENT_CASES``:
  surveys with saturation and anti-windup, a depth-domain QBPI following a plan, a
  saturated run with anti-windup, schedules with an end depth): CPU time of 64 runs at the
  auto step against the fixed 0.01 min, interleaved -- target: auto not slower; and each
  run's error against tests/reference_events.py -- target: below the tolerance.

Prints a table and writes ``benchmarks/results_autostep.json``.  Run:
``.venv/bin/python benchmarks/bench_autostep.py [--runs N] [--sample K]``.
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from cases import DROP_RATE_UNIFORM, ROP_LOGNORMAL, montecarlo_section, table3_case  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

from drillctl.kernels import layout as L  # noqa: E402
from drillctl.simulate import simulate  # noqa: E402
from drillctl.store.db import RunDatabase  # noqa: E402
from drillctl.study.plan import load_study, point_scenarios  # noqa: E402
from drillctl.study.runner import RunOptions, run_study  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_autostep.json"
TOLERANCE = "1e-6 rad"


def study_file(tmp: Path, n_runs: int, auto: bool) -> Path:
    text = table3_case()
    text = text.replace('step = "0.01 min"',
                        f'step = "auto"\ntolerance = "{TOLERANCE}"' if auto else
                        'step = "0.01 min"')
    text = text.replace('record_every = "0.5 min"', 'record_every = "4 min"')
    text += montecarlo_section(n_runs, ROP_LOGNORMAL, DROP_RATE_UNIFORM)
    path = tmp / f"bench-autostep-{'auto' if auto else 'fixed'}.toml"
    path.write_text(text)
    return path


def measured_errors(study, k: int) -> list[float]:
    """Attitude error of the auto step against the reference on ``k`` runs of the study."""
    from reference import reference_lfm

    runs = list(point_scenarios(study))
    pick = np.linspace(0, len(runs) - 1, k).round().astype(int)
    out = []
    for i in pick:
        scen = runs[i]
        res = simulate(scen)
        ref = reference_lfm(scen, res.t_min)
        rec = res.rec[0]
        out.append(float(max(np.abs(rec[:, L.S_INC] - ref["inc_rad"]).max(),
                             np.abs(rec[:, L.S_AZI] - ref["azi_rad"]).max())))
    return out


def event_runs(n_runs: int = 64, repeats: int = 3) -> dict:
    """The event runs: CPU of ``n_runs`` copies at the auto step and at the fixed 0.01 min
    (the best of ``repeats`` interleaved calls) and the auto step's error against the
    event reference."""
    import dataclasses

    from reference_events import reference_events
    from stepsize_cases import EVENT_CASES

    from drillctl import stepsize
    from drillctl.scenario import Solver
    from drillctl.simulate import simulate_batch

    out = {}
    for name, raw in EVENT_CASES.items():
        auto = stepsize.resolve(raw)
        sv = auto.solver
        fixed = dataclasses.replace(auto, solver=Solver(sv.duration_min, 0.01,
                                                        sv.record_every_min,
                                                        until_md_ft=sv.until_md_ft))
        best = {"auto": np.inf, "fixed": np.inf}
        for s in (auto, fixed):
            simulate_batch([s] * 8)  # compile or load the cache
        for _ in range(repeats):
            for mode, s in (("auto", auto), ("fixed", fixed)):
                c0 = time.process_time()
                simulate_batch([s] * n_runs)
                best[mode] = min(best[mode], time.process_time() - c0)
        rec = simulate(auto).rec[0]
        t = rec[np.isfinite(rec[:, L.S_T]), L.S_T]
        ref = reference_events(auto, t)
        err = max(np.abs(rec[: t.size, L.S_INC] - ref["inc_rad"]).max(),
                  np.abs(rec[: t.size, L.S_AZI] - ref["azi_rad"]).max())
        out[name] = {"step_min": sv.step_min, "error_rad": float(err),
                     "tolerance_rad": sv.tolerance_rad, "auto_cpu_s": best["auto"],
                     "fixed_cpu_s": best["fixed"], "fixed_over_auto": best["fixed"] / best["auto"]}
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--sample", type=int, default=12, help="runs checked against the reference")
    ap.add_argument("--repeats", type=int, default=3, help="alternating fixed/auto pairs")
    args = ap.parse_args(argv)
    out: dict = {"runs": args.runs, "jobs": args.jobs, "tolerance": TOLERANCE}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        studies = {mode: load_study(study_file(tmp, args.runs, mode == "auto"))
                   for mode in ("fixed", "auto")}
        # warm-up (compile or load the kernels' cache) on a small study
        run_study(load_study(study_file(tmp, 16, False)), RunDatabase(tmp / "warm"),
                  RunOptions(jobs=1, fresh=True))
        # alternate fixed / auto `repeats` times: on a shared machine one pair is noise
        walls: dict[str, list[float]] = {"fixed": [], "auto": []}
        for rep in range(args.repeats):
            for mode, study in studies.items():
                w0 = time.perf_counter()
                summary = run_study(study, RunDatabase(tmp / f"{mode}{rep}"),
                                    RunOptions(jobs=args.jobs, fresh=True))
                walls[mode].append(time.perf_counter() - w0)
                out[f"{mode}_kernel_s"] = summary.kernel_s
                out[f"{mode}_ok"] = summary.ok
        for mode, w in walls.items():
            out[f"{mode}_wall_s"] = statistics.median(w)
            out[f"{mode}_walls_s"] = w
        out["speedup_pairs"] = [a / b for a, b in zip(walls["fixed"], walls["auto"],
                                                      strict=True)]
        steps = collections.Counter(s.solver.step_min
                                    for s in point_scenarios(studies["auto"]))
        out["auto_steps_min"] = {f"{h:g}": n for h, n in sorted(steps.items())}
        errs = measured_errors(studies["auto"], args.sample)
    out["auto_errors_rad"] = errs
    out["speedup"] = statistics.median(out["speedup_pairs"])
    out["event_runs"] = ev = event_runs()
    rows = [
        (f"fixed 0.01 min, {args.runs:,} runs, jobs={args.jobs}: wall [s], median",
         f"{out['fixed_wall_s']:.2f}", "info", None),
        (f"auto {TOLERANCE}: wall [s], median", f"{out['auto_wall_s']:.2f}", "info", None),
        ("auto vs fixed, end to end (median of pairs)", f"{out['speedup']:.1f}x", ">= 5x",
         out["speedup"] >= 5.0),
        ("auto vs fixed, each pair", " ".join(f"{r:.1f}" for r in out["speedup_pairs"]),
         "info", None),
        ("kernel time fixed / auto [s]", f"{out['fixed_kernel_s']:.2f}/{out['auto_kernel_s']:.2f}",
         "info", None),
        ("steps chosen [min]: runs", " ".join(f"{h}:{n}" for h, n in
                                              out["auto_steps_min"].items()), "info", None),
        (f"auto: max error of {len(errs)} runs vs reference [rad]", f"{max(errs):.2e}",
         f"<= {TOLERANCE}", max(errs) <= float(TOLERANCE.split()[0])),
    ]
    for name, r in ev.items():
        rows += [
            (f"{name}: step {r['step_min']:g} min, error / tolerance",
             f"{r['error_rad'] / r['tolerance_rad']:.2g}", "<= 1",
             r["error_rad"] <= r["tolerance_rad"]),
            (f"{name}: CPU fixed 0.01 min / auto, 64 runs", f"{r['fixed_over_auto']:.1f}x",
             ">= 1x", r["fixed_over_auto"] >= 1.0),
        ]
    print("auto-step benchmark: Table 3 Monte Carlo (ROP, drop rate per run), 400 min, "
          "record every 4 min")
    print_rows(rows, value_width=12, target_width=12, header=False)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
