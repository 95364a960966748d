"""Benchmark of ``drillctl report`` at scale: a million-run Monte Carlo study.

The study is the campaign of the engine's scale figures (:func:`cases.campaign`): the
Table 3 case, 400 min, ``step = "auto"``, ROP, drop and turn rate drawn per run, no time
series stored.  Its runs are simulated for real (``drillctl sweep``, threads, two workers;
not timed here, see bench_campaign.py), unless ``--db`` names a database that already holds
the study ``campaign`` of that many runs.  Then ``drillctl report`` runs in a fresh process,
as a user runs it (imports included), and prints its wall time, CPU time (user + system)
and peak resident memory.  Targets at 10^6 runs: within 20 s and 1 GB on a quiet machine
(the load average is printed beside the figures: on a loaded machine the wall time grows,
the CPU time much less).

Run: ``.venv/bin/python benchmarks/bench_report.py [--runs N] [--db DIR]``; figures go to
``benchmarks/results_report.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import campaign  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results_report.json"

#: ``drillctl report`` in a fresh process; prints its own figures as JSON.
_REPORT = """
import json, resource, sys, time
t0 = time.perf_counter()
from drillctl.cli import app
if __name__ == "__main__":
    try:
        app(["report", "campaign", "--db", sys.argv[1], "--out", sys.argv[2]])
    except SystemExit as exc:
        if exc.code:
            raise
    use = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": use.ru_utime + use.ru_stime,
                      "max_rss_mb": use.ru_maxrss / 1024}))
"""


def sweep(study: Path, db: Path) -> None:
    """Simulate the study into ``db`` (``drillctl sweep``, two workers)."""
    subprocess.run([sys.executable, "-m", "drillctl", "sweep", str(study), "--db", str(db),
                    "--jobs", "2"], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def report(db: Path, out: Path) -> dict:
    """``drillctl report campaign`` in a fresh process: wall, CPU, peak memory, files."""
    load = os.getloadavg()[0]
    res = subprocess.run([sys.executable, "-c", _REPORT, str(db), str(out)],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    fig = json.loads(res.stdout.splitlines()[-1])
    csv = out / "metrics.csv"
    fig.update(load=load, csv_mb=csv.stat().st_size / 2 ** 20,
               csv_rows=sum(1 for _ in csv.open("rb")) - 1,
               figures=len(list(out.glob("fig-*.png"))))
    return fig


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1_000_000)
    ap.add_argument("--db", type=Path, default=None,
                    help="a database holding the study 'campaign' of --runs runs already")
    args = ap.parse_args(argv)
    out: dict = {"runs": args.runs, "load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        db = args.db
        if db is None:
            (tmp / "campaign.toml").write_text(campaign(args.runs))
            db = tmp / "db"
            sweep(tmp / "campaign.toml", db)
        out["report"] = fig = report(db, tmp / "report")
    out["load_after"] = os.getloadavg()
    n = args.runs
    big = n >= 1_000_000
    rows = [
        (f"report of {n:,} runs: wall [s]", f"{fig['wall_s']:.1f}", "<= 20" if big else "info",
         fig["wall_s"] <= 20 if big else None),
        ("  CPU time, user + system [s]", f"{fig['cpu_s']:.1f}", "info", None),
        ("  peak resident memory [MB]", f"{fig['max_rss_mb']:.0f}",
         "<= 1024" if big else "info", fig["max_rss_mb"] <= 1024 if big else None),
        ("  metrics.csv rows / [MB]", f"{fig['csv_rows']:,}/{fig['csv_mb']:.0f}", "info",
         fig["csv_rows"] == n),
        ("  figures", f"{fig['figures']}", "info", None),
        ("  load average before / during", f"{out['load_before'][0]:.1f}/{fig['load']:.1f}",
         "info", None),
    ]
    print_rows(rows, value_width=14)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
