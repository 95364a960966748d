"""Cost of the ISCWSA error model in ``drillctl plan``.

The ISCWSA example 1 well (8000 m; 268 stations at ``--step "30 m"``) listed with
``drillctl plan --json`` with and without ``[survey.error_model]`` (MWD Rev5.11), each a
fresh process (the command's own time: interpreter, imports, listing, JSON), wall time,
REPEATS alternating pairs, medians and the median of the paired differences.  Target: the
error model within 0.2 s of the command's own time.  Also the library's covariance alone
(in process, the best of 20) for both models.

Run: ``.venv/bin/python benchmarks/bench_plan_uncertainty.py``.
"""

from __future__ import annotations

import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drillctl.wellpath.plan import WellPlan, resample  # noqa: E402
from drillctl.wellpath.uncertainty.propagation import ErrorModel, station_covariance  # noqa: E402

REPEATS = 7
TARGET_S = 0.2

#: ISCWSA example 1: (MD [m], inclination [deg], azimuth [deg]) of its plan, and its header.
EXAMPLE1 = ((0, 0, 0), (1200, 0, 0), (2100, 60, 75), (5100, 60, 75), (5400, 90, 75),
            (8000, 90, 75))
HEADER = {"model": "ISCWSA MWD Rev5.11", "latitude": "60 deg", "b_total": "50000 nT",
          "dip": "72 deg", "declination": "-4 deg"}
PLAN = "[plan]\nstations = [\n" + ",\n".join(
    f'{{ md = "{m} m", inc = "{i} deg", azi = "{a} deg" }}' for m, i, a in EXAMPLE1) + "]\n"
SECTION = "[survey.error_model]\n" + "".join(f'{k} = "{v}"\n' for k, v in HEADER.items())


def _command_s(path: Path) -> float:
    exe = Path(sys.executable).with_name("drillctl")
    t0 = time.perf_counter()
    proc = subprocess.run([str(exe), "plan", str(path), "--step", "30 m", "--json"],
                          capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return dt


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        plain, with_em = Path(tmp) / "plain.toml", Path(tmp) / "em.toml"
        plain.write_text(PLAN)
        with_em.write_text(PLAN + SECTION)
        _command_s(plain), _command_s(with_em)  # warm the file cache
        a, b = [], []
        for _ in range(REPEATS):
            a.append(_command_s(plain))
            b.append(_command_s(with_em))
    diff = statistics.median(y - x for x, y in zip(a, b, strict=True))
    print(f"drillctl plan, 268 stations: plain {statistics.median(a):.3f} s, with the error "
          f"model {statistics.median(b):.3f} s (median of {REPEATS} alternating pairs); "
          f"paired difference {diff * 1e3:+.0f} ms (target < {TARGET_S * 1e3:.0f} ms)")
    md, inc, azi = zip(*EXAMPLE1, strict=True)
    plan = WellPlan(tuple(m / 0.3048 for m in md), tuple(map(math.radians, inc)),
                    tuple(map(math.radians, azi)))
    cols = resample(plan, 30.0 / 0.3048)
    for model in ("ISCWSA MWD Rev4", "ISCWSA MWD Rev5.11"):
        em = ErrorModel(model, math.radians(60), 50000.0, math.radians(72), math.radians(-4))
        best = math.inf
        for _ in range(20):
            t0 = time.perf_counter()
            station_covariance(em, cols["md_ft"], math.pi / 180 * cols["inc_deg"],
                               math.pi / 180 * cols["azi_deg"], cols["tvd_ft"])
            best = min(best, time.perf_counter() - t0)
        print(f"  covariance alone, {model}: {best * 1e3:.2f} ms ({cols['md_ft'].size} stations)")
    return 0 if diff < TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
