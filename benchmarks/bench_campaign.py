"""Benchmark of a campaign at scale: speed, memory, the dask backend, where the time goes.

The campaign (:func:`cases.campaign`): the Table 3 case, 400 min, ``step = "auto"``
(tolerance 1e-6 rad), recorded every 4 min, ROP, drop and turn rate drawn per run, no time
series stored.  Figures (each sweep in a fresh process, ``drillctl sweep`` as a user runs
it, imports and start-up included; the machine is shared: the load average is printed
beside the figures):

* ``--runs`` runs (default 1,000,000) on the threads backend, two workers: wall time, runs
  per second end to end (target >= 50,000 on a quiet machine), peak resident memory
  (target <= 400 MB), runs parts written and database size;
* the same at a tenth of the runs: memory flat in the number of runs (target: the larger
  campaign within 10 % of the smaller one's peak);
* the dask backend on a LocalCluster of two worker processes, at both sizes: wall time
  against the threads backend (target <= 1.3x at the larger size), the client's peak
  resident memory;
* where the time goes: CPU time per stage of the threads campaign at the smaller size
  (kernel, step rule, packing, metrics, margins, rows, encoding, writing, planning),
  measured in-process by timing the library's functions per thread;
* the 10,000,000-run campaign: measured with ``DRILLCTL_BENCH_BIG=1`` (about 10 times the
  larger campaign's wall time), otherwise extrapolated from the larger campaign's rate,
  parts and bytes per run (memory: as measured, flat).

Run: ``.venv/bin/python benchmarks/bench_campaign.py [--runs N]``; figures go to
``benchmarks/results_campaign.json``.
"""

from __future__ import annotations

import argparse
import collections
import functools
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import campaign  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_campaign.json"
BIG_RUNS = 10_000_000

#: One sweep in a fresh process; prints its figures as JSON (the process's own peak
#: resident memory: with dask, the client's, not the workers').
_SWEEP = """
import json, resource, sys, time
t0 = time.perf_counter()
from drillctl.store.db import RunDatabase
from drillctl.study.plan import load_study
from drillctl.study.runner import RunOptions, run_study
if __name__ == "__main__":
    s = run_study(load_study(sys.argv[1]), RunDatabase(sys.argv[2]),
                  RunOptions(jobs=2, backend=sys.argv[3]))
    print(json.dumps({"wall_s": time.perf_counter() - t0, "sweep_wall_s": s.wall_s,
                      "ok": s.ok, "ran": s.ran, "kernel_s": s.kernel_s,
                      "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _db_figures(db: Path) -> dict:
    parts = list((db / "runs").rglob("part-*.parquet"))
    size = sum(f.stat().st_size for f in db.rglob("*") if f.is_file())
    return {"runs_parts": len(parts), "db_mb": size / 2 ** 20}


def sweep(tmp: Path, n_runs: int, backend: str) -> dict:
    """One campaign of ``n_runs`` in a fresh process on ``backend`` (two workers)."""
    study = tmp / f"campaign-{n_runs}.toml"
    study.write_text(campaign(n_runs))
    db = tmp / f"db-{backend}-{n_runs}"
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", _SWEEP, str(study), str(db), backend],
                         capture_output=True, text=True, check=True, cwd=tmp)
    fig = json.loads(out.stdout.splitlines()[-1])
    fig.update(_db_figures(db), runs=n_runs, backend=backend, load=load,
               runs_per_s=n_runs / fig["wall_s"])
    subprocess.run(["rm", "-rf", str(db)], check=True)
    return fig


#: Stages of a campaign's CPU time: (module, attribute) of the functions timed, by stage.
#: Nested calls are charged to the innermost stage.
STAGES = {
    "kernel": [("drillctl.simulate", "_run_per_step")],
    "step rule": [("drillctl.study.worker", "_steps")],
    "packing": [("drillctl.study.worker", "pack_rows")],
    "metrics": [("drillctl.metrics", "batch_metrics"), ("drillctl.simulate", "_wellpath_metrics"),
                ("drillctl.simulate", "_references")],
    "margins": [("drillctl.study.worker", "_margins")],
    "rows": [("drillctl.study.worker", "parameter_columns"), ("drillctl.study.worker", "_table")],
    "encoding": [("drillctl.study.worker", "encode_batch")],
    "writing (parent)": [("drillctl.store.db", "RunDatabase.write_encoded")],
    "planning, run ids (parent)": [("drillctl.study.plan", "Plan.batch")],
}


def breakdown(tmp: Path, n_runs: int) -> dict:
    """CPU seconds per stage of the threads campaign (two workers), in this process."""
    import importlib

    from drillctl.store.db import RunDatabase
    from drillctl.study.plan import load_study
    from drillctl.study.runner import RunOptions, run_study

    spent: collections.Counter = collections.Counter()
    local = threading.local()

    def timed(stage, f):
        @functools.wraps(f)
        def g(*args, **kwargs):
            stack = getattr(local, "stack", None)
            if stack is None:
                stack = local.stack = []
            stack.append(0.0)
            t0 = time.thread_time()
            try:
                return f(*args, **kwargs)
            finally:
                total = time.thread_time() - t0
                inner = stack.pop()
                spent[stage] += total - inner
                if stack:
                    stack[-1] += total
        return g

    undo = []
    for stage, targets in STAGES.items():
        for module, attr in targets:
            owner = importlib.import_module(module)
            name = attr
            if "." in attr:
                cls, name = attr.split(".")
                owner = getattr(owner, cls)
            orig = getattr(owner, name)
            setattr(owner, name, timed(stage, orig))
            undo.append((owner, name, orig))
    for name, size in (("warm", 64), ("breakdown", n_runs)):
        (tmp / f"{name}.toml").write_text(campaign(size, name))
    run_study(load_study(tmp / "warm.toml"), RunDatabase(tmp / "warm-db"),
              RunOptions(jobs=1))  # kernels loaded before the clock starts
    loaded = load_study(tmp / "breakdown.toml")
    c0 = os.times()
    w0 = time.perf_counter()
    summary = run_study(loaded, RunDatabase(tmp / "breakdown-db"), RunOptions(jobs=2))
    wall = time.perf_counter() - w0
    c1 = os.times()
    for owner, name, orig in undo:
        setattr(owner, name, orig)
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    stages = {k: spent[k] for k in STAGES}
    stages["other"] = cpu - sum(stages.values())
    return {"runs": n_runs, "wall_s": wall, "cpu_s": cpu, "kernel_s": summary.kernel_s,
            "stages_cpu_s": stages}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    big = os.environ.get("DRILLCTL_BENCH_BIG", "") not in ("", "0")
    n, small = args.runs, args.runs // 10
    out: dict = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        sweep(tmp, 2000, "threads")  # disk cache warm
        figs = {(b, m): sweep(tmp, m, b) for m in (small, n) for b in ("threads", "dask")}
        out["sweeps"] = [figs[k] for k in sorted(figs)]
        out["breakdown"] = breakdown(tmp, small)
        if big:
            out["big"] = sweep(tmp, BIG_RUNS, "threads")
    out["load_after"] = os.getloadavg()
    t, ts, d, ds = figs["threads", n], figs["threads", small], figs["dask", n], figs["dask", small]
    scale = BIG_RUNS / n
    out["big_extrapolated"] = {"runs": BIG_RUNS, "wall_s": t["wall_s"] * scale,
                               "runs_parts": t["runs_parts"] * scale, "db_mb": t["db_mb"] * scale,
                               "max_rss_mb": t["max_rss_mb"]}
    bd = out["breakdown"]
    rows = [
        (f"threads, {n:,} runs: wall [s]", f"{t['wall_s']:.1f}", "info", None),
        ("  runs per second, end to end", f"{t['runs_per_s']:,.0f}", ">= 50,000",
         t["runs_per_s"] >= 50_000),
        ("  peak resident memory [MB]", f"{t['max_rss_mb']:.0f}", "<= 400",
         t["max_rss_mb"] <= 400),
        ("  runs parts / database [MB]", f"{t['runs_parts']}/{t['db_mb']:.0f}", "info", None),
        (f"threads, {small:,} runs: wall [s] / peak memory [MB]",
         f"{ts['wall_s']:.1f}/{ts['max_rss_mb']:.0f}", "info", None),
        ("memory flat: peak at 10x the runs / at 1x", f"{t['max_rss_mb'] / ts['max_rss_mb']:.2f}",
         "<= 1.1", t["max_rss_mb"] <= 1.1 * ts["max_rss_mb"]),
        (f"dask, 2 worker processes, {n:,} runs: wall [s]", f"{d['wall_s']:.1f}", "info", None),
        ("  dask / threads wall", f"{d['wall_s'] / t['wall_s']:.2f}x", "<= 1.3x",
         d["wall_s"] <= 1.3 * t["wall_s"]),
        ("  client's peak resident memory [MB]", f"{d['max_rss_mb']:.0f}", "info", None),
        (f"dask / threads wall at {small:,} runs", f"{ds['wall_s'] / ts['wall_s']:.2f}x",
         "info", None),
        (f"where the CPU goes ({small:,} runs, threads; total {bd['cpu_s']:.1f} s CPU, "
         f"{bd['wall_s']:.1f} s wall)", "", "", None),
    ]
    for stage, cpu in bd["stages_cpu_s"].items():
        rows.append((f"  {stage} [s CPU, share]", f"{cpu:.2f} {cpu / bd['cpu_s']:.0%}", "info",
                     None))
    b = out.get("big")
    if b is not None:
        rows += [(f"measured {BIG_RUNS:,} runs: wall [s] / runs per s",
                  f"{b['wall_s']:.0f}/{b['runs_per_s']:,.0f}", "info", None),
                 ("  peak memory [MB] / parts / database [MB]",
                  f"{b['max_rss_mb']:.0f}/{b['runs_parts']}/{b['db_mb']:.0f}", "info", None)]
    else:
        e = out["big_extrapolated"]
        rows += [(f"{BIG_RUNS:,} runs extrapolated from {n:,}: wall [s]", f"{e['wall_s']:.0f}",
                  "info", None),
                 ("  parts / database [MB] / memory [MB] (flat)",
                  f"{e['runs_parts']:.0f}/{e['db_mb']:.0f}/{e['max_rss_mb']:.0f}", "info", None)]
    print(f"campaign benchmark (cpu count {os.cpu_count()}; load average before "
          f"{out['load_before'][0]:.2f}, after {out['load_after'][0]:.2f}; "
          f"{'DRILLCTL_BENCH_BIG=1: the 10^7 campaign measured' if big else '10^7 extrapolated'})")
    print_rows(rows, value_width=12, target_width=9)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
