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
  target: below the tolerance.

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
    print("auto-step benchmark: Table 3 Monte Carlo (ROP, drop rate per run), 400 min, "
          "record every 4 min")
    print_rows(rows, value_width=12, target_width=12, header=False)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
