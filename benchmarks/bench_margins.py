"""Per-run loop margins vs per-run kernel time on a Monte Carlo of the Table 3 case.

The campaign: the Table 3 case (studies/paper-table3-lfm.toml: 400 min, step 0.01 min),
recorded every 4 min, 4,000 runs with the ROP (lognormal, median 200 ft/hr) and the drop
rate (uniform 0..2 deg/100ft) drawn per run, the drop-rate pole in the margins
(``[stability] include_drop_rate = true``): every run has loops of its own, no two runs
share their margins.  Twice: with the continuous measurement of the study, and with MWD
surveys every 30 ft (``[survey] interval = "30 ft"``: the sampled-and-held loop of
:mod:`drillctl.stability.sampled`, about 9 min between stations at 200 ft/hr).

Figures (one process, compile excluded: a warm-up call first; wall time of single-threaded
calls, as the kernel's own ``kernel_s``; the machine is shared, so the ratio is the figure
to read):

* bare LFM kernel time per run (``BatchResult.kernel_s``, what a run stores as
  ``kernel_time_s``);
* the margin columns per run as the worker computes them, from the batch's arrays: the
  continuous-loop columns (:func:`drillctl.stability.run_margins.attitude_margin_columns`)
  and the columns of the loops as they run (:func:`drillctl.stability.run_margins.
  batch_points` and :func:`drillctl.stability.design_margins.design_margins`), the kernel
  arrays packed once beforehand (the kernel needs them anyway);
* target: all margins at most 5 % of the kernel time per run, with and without surveys;
* for comparison, the scenario path :func:`~drillctl.stability.run_margins.margin_columns`
  (packing included) and the generic scan
  (:func:`drillctl.stability.attitude.attitude_margins_many`) on the first ``--scan-runs``
  runs.

Run: ``.venv/bin/python benchmarks/bench_margins.py [--runs N]``; figures are written to
``benchmarks/results_margins.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cases import DROP_RATE_UNIFORM, ROP_LOGNORMAL, montecarlo_section, table3_case  # noqa: E402

from drillctl.packing import pack  # noqa: E402
from drillctl.simulate import simulate_batch  # noqa: E402
from drillctl.stability.attitude import attitude_margins_many  # noqa: E402
from drillctl.stability.design_margins import design_margins  # noqa: E402
from drillctl.stability.run_margins import (  # noqa: E402
    attitude_margin_columns,
    batch_points,
    margin_columns,
)
from drillctl.study.plan import load_study, point_scenarios  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_margins.json"
TARGET_SHARE = 0.05


def _study_file(tmp: Path, n_runs: int, survey: bool) -> Path:
    text = table3_case().replace('record_every = "0.5 min"', 'record_every = "4 min"')
    text += (montecarlo_section(n_runs, ROP_LOGNORMAL, DROP_RATE_UNIFORM)
             + "\n[stability]\ninclude_drop_rate = true\n")
    if survey:
        text += '\n[survey]\ninterval = "30 ft"\n'
    path = tmp / f"bench-margins-mc{'-survey' if survey else ''}.toml"
    path.write_text(text)
    return path


def _timed(fn, *args, **kw):
    w0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - w0


def _arrays(scens) -> dict:
    return {
        "kpi": np.array([s.controller.kpi for s in scens]),
        "kii_per_min": np.array([s.controller.kii_per_min for s in scens]),
        "kpa": np.array([s.controller.kpa for s in scens]),
        "kia_per_min": np.array([s.controller.kia_per_min for s in scens]),
        "per_a": np.array([s.controller.gain_basis == "per-a" for s in scens]),
        "azimuth_compensated": np.array([s.controller.compensator != "none" for s in scens]),
        "kdls_rad_per_ft": np.array([s.tool.kdls_rad_per_ft for s in scens]),
        "rop_ft_per_min": np.array([s.tool.rop_ft_per_min for s in scens]),
        "inc_rad": np.array([s.initial.inc_rad for s in scens]),
        "delay_min": np.array([s.tool.delay0_min for s in scens]),
        "drop_rate_rad_per_ft": np.array([s.disturbance.drop_rate_rad_per_ft for s in scens]),
    }


def _campaign(n_runs: int, scan_runs: int, survey: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmpd:
        study = load_study(_study_file(Path(tmpd), n_runs, survey))
    scens = list(point_scenarios(study))
    simulate_batch(scens[:8])  # compile or load the cache
    margin_columns(scens[:8], True)
    res = simulate_batch(scens)
    kernel_s = res.kernel_s
    arrays = _arrays(scens)
    pk = pack(scens)
    drop = arrays["drop_rate_rad_per_ft"]
    group_of = np.arange(len(scens))
    _, cont_s = _timed(attitude_margin_columns, **arrays, include_drop_rate=True)
    run, run_s = _timed(lambda: design_margins(batch_points(pk, scens, group_of, drop, True)))
    _, scen_s = _timed(margin_columns, scens, True)
    out = {
        "runs": n_runs,
        "survey_interval_ft": 30.0 if survey else None,
        "kernel_s": kernel_s,
        "kernel_per_run_ms": 1e3 * kernel_s / n_runs,
        "continuous_margins_per_run_us": 1e6 * cont_s / n_runs,
        "run_margins_per_run_us": 1e6 * run_s / n_runs,
        "margins_per_run_us": 1e6 * (cont_s + run_s) / n_runs,
        "margin_columns_per_run_us": 1e6 * scen_s / n_runs,
        "share_of_kernel": (cont_s + run_s) / kernel_s,
        "run_margins_share_of_kernel": run_s / kernel_s,
        "methods": sorted(set(run.method.tolist())),
        "stable_share": float(np.mean(run.loops_stable)),
        "distinct_delays": int(np.unique(arrays["delay_min"]).size),
    }
    if not survey:
        ref, scan_s = _timed(attitude_margins_many, scens[:scan_runs], include_drop_rate=True)
        cols = attitude_margin_columns(**arrays, include_drop_rate=True)
        dm = np.array([m.azimuth.delay_margin_min for m in ref])
        out["scan_runs"] = scan_runs
        out["scan_per_run_ms"] = 1e3 * scan_s / scan_runs
        out["scan_vs_closed_form_max_rel_azi_delay_margin"] = float(
            np.max(np.abs(cols["azi_delay_margin_min"][:scan_runs] - dm) / dm))
    return out


def bench(n_runs: int, scan_runs: int) -> dict:
    return {"continuous": _campaign(n_runs, scan_runs, False),
            "surveys": _campaign(n_runs, scan_runs, True)}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4000, help="Monte Carlo runs")
    ap.add_argument("--scan-runs", type=int, default=100,
                    help="runs timed with the generic scan, for comparison")
    args = ap.parse_args(argv)
    out = bench(args.runs, args.scan_runs)
    c, v = out["continuous"], out["surveys"]
    ok = c["share_of_kernel"] <= TARGET_SHARE and v["share_of_kernel"] <= TARGET_SHARE
    print(f"Margins benchmark: Table 3 Monte Carlo, {c['runs']:,} runs (ROP and drop rate "
          f"per run, {c['distinct_delays']:,} distinct delays), 400 min, step 0.01 min, "
          "record every 4 min, without and with surveys every 30 ft; one process, wall time, "
          "compile excluded")
    rows = [
        ("bare kernel per run [ms]", f"{c['kernel_per_run_ms']:.3f}", "info", None),
        ("margins per run, from arrays [us]", f"{c['margins_per_run_us']:.1f}", "info", None),
        ("  of which the loops as they run [us]", f"{c['run_margins_per_run_us']:.1f}", "info",
         None),
        ("margins / kernel time per run", f"{100 * c['share_of_kernel']:.2f}%", "<= 5%",
         c["share_of_kernel"] <= TARGET_SHARE),
        ("surveys: bare kernel per run [ms]", f"{v['kernel_per_run_ms']:.3f}", "info", None),
        ("surveys: margins per run [us]", f"{v['margins_per_run_us']:.1f}", "info", None),
        ("  of which the sampled loops [us]", f"{v['run_margins_per_run_us']:.1f}", "info",
         None),
        ("surveys: margins / kernel time per run", f"{100 * v['share_of_kernel']:.2f}%",
         "<= 5%", v["share_of_kernel"] <= TARGET_SHARE),
        ("margin_columns per run (packing included) [us]",
         f"{c['margin_columns_per_run_us']:.1f}", "info", None),
        (f"generic scan per run ({c['scan_runs']} runs) [ms]", f"{c['scan_per_run_ms']:.2f}",
         "info", None),
        ("scan vs closed form, max rel (azi tau*)",
         f"{c['scan_vs_closed_form_max_rel_azi_delay_margin']:.1e}", "info", None),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"  {'figure':{width}s}  {'value':>9s}  {'target':>8s}  result")
    for name, value, target, verdict in rows:
        res = "-" if verdict is None else ("PASS" if verdict else "FAIL")
        print(f"  {name:{width}s}  {value:>9s}  {target:>8s}  {res}")
    out["pass"] = ok
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(f"  figures written to {RESULTS.relative_to(ROOT)}")
    return out


if __name__ == "__main__":
    main()
