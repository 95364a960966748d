"""Benchmark of the HFM kernel: one 180-minute Table 4 run on one core.

Prints the wall time of the run (target < 1 s) and the servo steps per second per core
(target >= 10 million), compile time excluded (one warm-up call first; best of a few
repeats).  Run: ``.venv/bin/python benchmarks/bench_hfm.py [--step-s 1e-3] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from drillctl.kernels import layout as L
from drillctl.kernels.hfm import simulate_hfm_batch

DEG = math.pi / 180.0


def table4_batch(n):
    """Table 4 (70 deg / 70 deg, +0.015 rad, QBPI, depth-based 4.5 min delay), per-a gains."""
    v = 200.0 / 60.0
    k = 8.0 * DEG / 100.0
    p = np.full((n, L.N_PARAMS), np.nan)
    p[:, L.INC0] = p[:, L.AZI0] = 70.0 * DEG
    p[:, L.R_INC] = p[:, L.R_AZI] = 70.0 * DEG + 0.015
    p[:, L.KDLS] = k
    p[:, L.D_T] = 14.997
    p[:, L.KPI], p[:, L.KII], p[:, L.KPA], p[:, L.KIA] = 0.15, 0.01, 0.13, 0.01
    p[:, L.GAIN_SCALE] = 1.0 / (v * k)
    p[:, L.COMP] = L.COMP_QB
    p[:, L.SAT] = p[:, L.AW] = 1.0
    p[:, L.ERR_BOUND] = 1.0
    p[:, L.TA_S], p[:, L.KP_S], p[:, L.KVP], p[:, L.KVI_S] = 0.05, 1.0, 0.5, 6.0
    p[:, L.CYCLE_S] = 10.0
    p[:, L.NUTATE_S] = 2.0 * math.pi
    ones = np.ones(n, np.int64)
    return (
        p,
        np.zeros((n, 1)),
        np.full((n, 1), v),
        ones,
        np.zeros((n, 1)),
        np.full((n, 1), 1.0 * DEG / 100.0),
        np.full((n, 1), 0.5 * DEG / 100.0),
        ones,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-s", type=float, default=1e-3, help="servo step [s]")
    ap.add_argument("--duration-min", type=float, default=180.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    batch = table4_batch(1)
    t0 = time.perf_counter()
    simulate_hfm_batch(*batch, args.duration_min, args.step_s, 0.5)  # compile / load cache
    t_first = time.perf_counter() - t0

    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        rec, status, sat = simulate_hfm_batch(*batch, args.duration_min, args.step_s, 0.5)
        times.append(time.perf_counter() - t0)
    best = min(times)
    n_steps = round(args.duration_min * 60.0 / args.step_s)
    rate = n_steps / best
    print(
        f"HFM Table 4 run: {args.duration_min:g} min, servo step {args.step_s:g} s, "
        f"{n_steps:,} servo steps, status {int(status[0])}, saturated cycles {int(sat[0])}"
    )
    print(f"  first call (compile or cache load + run): {t_first:.2f} s")
    print(
        f"  wall time, one run, one core (best of {args.repeat}): {best:.3f} s  "
        f"[target < 1 s: {'met' if best < 1.0 else 'MISSED'}]"
    )
    print(
        f"  servo steps per second per core: {rate / 1e6:.1f} million  "
        f"[target >= 10 million: {'met' if rate >= 1e7 else 'MISSED'}]"
    )
    print(
        f"  final error inc/azi [rad]: {0.015 + 70 * DEG - rec[0, -1, L.S_INC]:+.2e} / "
        f"{0.015 + 70 * DEG - rec[0, -1, L.S_AZI]:+.2e}  (cpu count {os.cpu_count()})"
    )


if __name__ == "__main__":
    main()
