"""Benchmark of reading at scale: ``runs list``, ``runs show`` and ``db compact`` on a
million-run database, against the drillctl of another revision.

The database is the campaign of :func:`cases.campaign` (the Table 3 case, 400 min, ``step =
"auto"``, tolerance 1e-6 rad, ROP, drop and turn rate drawn per run, no time series), made
once with ``drillctl sweep`` and kept outside the repository (``--cache DIR``, default
``$DRILLCTL_BENCH_CACHE`` or ``~/.cache/drillctl-bench``; about 200 MB and half a minute of
sweeping on a quiet machine), then copied and compacted once (``drillctl db compact``,
timed).  Each command runs in a fresh process, as a user runs it (imports and start-up
included), alternately on the database as the sweep wrote it (a part per batch) and on the
compacted one, and alternately with this drillctl and with the drillctl of ``--baseline
REV`` (default ``main``; its package exported with ``git archive`` into the cache and
imported in place of this one; ``--baseline ""`` skips it), ``--repeats`` times (medians,
and the ratios baseline / this per repeat: the machine is shared, so the load average is
printed beside the figures):

* ``drillctl runs list``: target within 0.5 s;
* ``drillctl runs show campaign --where "rop_ft_per_hr > 299"`` (a table of the first 50 of
  the matching runs, and their count): target within 1.5 s;
* the same sorted (``--sort azi_settling_time_min:desc --limit 20``; not in the baseline),
  and exported (``--format csv``, every column of the matching runs, streamed): information;
* ``drillctl --help``: the start-up every command pays, for reference.

Run: ``.venv/bin/python benchmarks/bench_read.py [--runs N] [--repeats K] [--cache DIR]
[--baseline REV]`` (``make bench`` runs it); figures go to
``benchmarks/results_read.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from cases import campaign  # noqa: E402
from verdicts import print_rows, write_results  # noqa: E402

RESULTS = HERE / "results_read.json"
DRILLCTL = [sys.executable, "-c", "from drillctl.cli import app; app()"]
#: drillctl imported from the directory in ``argv[1]`` instead of this checkout (whose
#: editable install's import hook is taken out first).
OTHER = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in "
         "repr(f)]; sys.path.insert(0, sys.argv.pop(1)); from drillctl.cli import app; app()")
WHERE = "rop_ft_per_hr > 299"


def _run(args: list[str], code: Path | None = None) -> tuple[float, float, float, int]:
    """(wall s, CPU s, max resident MB, exit code) of ``drillctl ARGS`` in a fresh process
    (the drillctl in ``code`` if given), its output discarded."""
    cmd = DRILLCTL + args if code is None else [sys.executable, "-c", OTHER, str(code), *args]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    return (wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0,
            os.waitstatus_to_exitcode(status))


def _cache(arg: str | None) -> Path:
    if arg:
        return Path(arg).expanduser()
    env = os.environ.get("DRILLCTL_BENCH_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "drillctl-bench"


def _complete(db: Path) -> bool:
    """Whether the campaign's study in ``db`` holds every planned run."""
    out = subprocess.run(DRILLCTL + ["runs", "list", "--db", str(db), "--format", "json"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        return False
    rows = [r for r in json.loads(out.stdout) if r["study_id"] == "campaign"]
    return bool(rows) and bool(rows[0]["complete"])


def databases(cache: Path, n_runs: int) -> tuple[Path, Path, dict]:
    """The campaign's database as the sweep wrote it and a compacted copy (each made once;
    returns their paths and how they were made)."""
    base = cache / f"read-at-scale-{n_runs}"
    parts, compacted = base / "db-parts", base / "db-compacted"
    swept, made = base / "sweep.json", base / "compact.json"
    if not swept.is_file():
        if not _complete(parts):
            shutil.rmtree(base, ignore_errors=True)
            base.mkdir(parents=True)
            study = base / "campaign.toml"
            study.write_text(campaign(n_runs))
            print(f"  making the {n_runs:,}-run database in {parts} (once) ...", flush=True)
            sweep = _run(["sweep", str(study), "--db", str(parts)])
            if sweep[3] != 0:
                raise SystemExit(f"the sweep failed (exit {sweep[3]})")
            info = {"sweep_wall_s": sweep[0], "sweep_cpu_s": sweep[1],
                    "sweep_max_rss_mb": sweep[2]}
        else:  # made by an interrupted run of this benchmark: its time from the record
            rec = json.loads(subprocess.run(
                DRILLCTL + ["runs", "list", "--db", str(parts), "--format", "json"],
                capture_output=True, text=True, check=True).stdout)[0]
            import datetime as dt

            wall = (dt.datetime.fromisoformat(rec["finished"])
                    - dt.datetime.fromisoformat(rec["started"])).total_seconds()
            info = {"sweep_wall_s": wall, "sweep_cpu_s": None, "sweep_max_rss_mb": None}
        info["load_average_while_swept"] = os.getloadavg()
        swept.write_text(json.dumps(info, indent=2) + "\n")
        made.unlink(missing_ok=True)
    if not made.is_file():
        shutil.rmtree(compacted, ignore_errors=True)
        shutil.copytree(parts, compacted)
        compact = _run(["db", "compact", "--db", str(compacted)])
        if compact[3] != 0:
            raise SystemExit(f"db compact failed (exit {compact[3]})")
        made.write_text(json.dumps({
            "compact_wall_s": compact[0], "compact_cpu_s": compact[1],
            "compact_max_rss_mb": compact[2], "load_average_while_compacted": os.getloadavg(),
        }, indent=2) + "\n")
    info = {"runs": n_runs, **json.loads(swept.read_text()), **json.loads(made.read_text())}
    for name, db in (("parts", parts), ("compacted", compacted)):
        files = sorted((db / "runs").rglob("part-*.parquet"))
        info[f"{name}_files"] = len(files)
        info[f"{name}_mb"] = sum(p.stat().st_size for p in files) / 2**20
    return parts, compacted, info


def baseline(cache: Path, rev: str) -> Path | None:
    """The ``drillctl`` package of revision ``rev`` exported into the cache (once per
    commit); None without a revision."""
    if not rev:
        return None
    sha = subprocess.run(["git", "rev-parse", "--verify", f"{rev}^{{commit}}"], cwd=HERE.parent,
                         capture_output=True, text=True, check=True).stdout.strip()
    where = cache / f"drillctl-{sha[:12]}"
    if not (where / "drillctl" / "cli.py").is_file():
        shutil.rmtree(where, ignore_errors=True)
        where.mkdir(parents=True)
        archive = subprocess.run(["git", "archive", sha, "drillctl"], cwd=HERE.parent,
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


COMMANDS = {
    "help": ["--help"],
    "runs list": ["runs", "list", "--db", "{db}"],
    "runs show --where": ["runs", "show", "campaign", "--db", "{db}", "--where", WHERE],
    "runs show --where --sort --limit 20": [  # not in the baseline
        "runs", "show", "campaign", "--db", "{db}", "--where", WHERE, "--sort",
        "azi_settling_time_min:desc", "--limit", "20"],
    "runs show --where --format csv": ["runs", "show", "campaign", "--db", "{db}",
                                       "--where", WHERE, "--format", "csv"],
}


#: The commands a baseline without --sort runs too.
IN_BASELINE = ("help", "runs list", "runs show --where", "runs show --where --format csv")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cache", default=None, help="where the database is kept")
    ap.add_argument("--baseline", default="main",
                    help="git revision to compare with (\"\": none)")
    args = ap.parse_args(argv)
    cache = _cache(args.cache)
    parts, compacted, info = databases(cache, args.runs)
    old = baseline(cache, args.baseline)
    codes = {"this": None} if old is None else {"this": None, "baseline": old}
    walls: dict[str, list[float]] = {}
    cpus: dict[str, list[float]] = {}
    rss: dict[str, list[float]] = {}
    loads = []
    for _ in range(args.repeats):
        loads.append(os.getloadavg()[0])
        for name, cmd in COMMANDS.items():
            for label, db in (("parts", parts), ("compacted", compacted)):
                if name == "help" and label == "compacted":
                    continue
                for who, code in codes.items():  # interleaved: the same load for both
                    if who == "baseline" and name not in IN_BASELINE:
                        continue
                    wall, cpu, mb, rc = _run([c.replace("{db}", str(db)) for c in cmd], code)
                    if rc != 0:
                        raise SystemExit(f"{name} on {label} ({who}) failed (exit {rc})")
                    key = (name if name == "help" else f"{name} [{label}]") + (
                        " (baseline)" if who == "baseline" else "")
                    walls.setdefault(key, []).append(wall)
                    cpus.setdefault(key, []).append(cpu)
                    rss.setdefault(key, []).append(mb)
    med = {k: statistics.median(v) for k, v in walls.items()}
    ratios = {k: statistics.median(b / a for a, b in zip(walls[k], walls[k + " (baseline)"],
                                                         strict=True))
              for k in walls if k + " (baseline)" in walls}
    out = {"database": info, "baseline": args.baseline if old else None, "walls_s": walls,
           "cpu_s": cpus, "max_rss_mb": rss, "median_wall_s": med,
           "median_ratio_baseline_over_this": ratios, "load_average_1min": loads}
    target = {"runs list": 0.5, "runs show --where": 1.5}
    rows = []
    for key in walls:
        name = key.split(" [")[0]
        value = f"{med[key]:.2f} s"
        extra = f" (cpu {statistics.median(cpus[key]):.2f} s, {max(rss[key]):.0f} MB)"
        ok = (med[key] <= target[name] if name in target and "(baseline)" not in key
              else None)
        rows.append((key + extra, value, f"<= {target[name]}" if ok is not None else "info",
                     ok))
    rows += [(f"{k}: baseline / this", f"{r:.1f}x", "info", None) for k, r in ratios.items()]
    cpu = info.get("sweep_cpu_s")
    rows += [
        (f"sweep of {info['runs']:,} runs (made once) [s]", f"{info['sweep_wall_s']:.1f}",
         "info", None),
        ("sweep CPU [s]", "-" if cpu is None else f"{cpu:.1f}", "info", None),
        (f"db compact: {info['parts_files']} files -> {info['compacted_files']} [s]",
         f"{info['compact_wall_s']:.1f}", "info", None),
        ("db compact: CPU [s] / peak [MB]",
         f"{info['compact_cpu_s']:.1f}/{info['compact_max_rss_mb']:.0f}", "info", None),
        ("runs parts [MB]: as swept / compacted",
         f"{info['parts_mb']:.0f}/{info['compacted_mb']:.0f}", "info", None),
    ]
    print(f"reading at scale ({info['runs']:,} runs; cpu count {os.cpu_count()}, load average "
          f"{' '.join(f'{x:.1f}' for x in loads)})")
    print_rows(rows, value_width=8)
    return write_results(RESULTS, out, rows)


if __name__ == "__main__":
    main()
