"""Cost of drawn ISCWSA survey errors in the LFM kernel.

The Table 3 case (studies/paper-table3-lfm.toml: 400 min at 0.01 min steps, 40,000 RK4
steps) with survey stations every 30 ft and the MWD Rev5.11 error model, RUNS runs with
their own seeds in one kernel call (:func:`drillctl.kernels.registry.kernel`, as a sweep
calls it): without drawn errors (``draw = false``: the stations hold the measured attitude
plus noise) and with them (``draw = true``: every station through the compiled station,
25 weighting functions).  CPU time (``time.process_time``), compile excluded, REPEATS
interleaved pairs, the best of each; target: drawn errors cost at most 20 % (ratio <= 1.2).
Also the packing per run without and with the draws (each run's terms drawn from its seed),
the best of REPEATS after a first call (imports), beside the kernel's CPU per run.

Run: ``.venv/bin/python benchmarks/bench_survey_errors.py``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cases import TABLE3  # noqa: E402

from drillctl.kernels import layout as L  # noqa: E402
from drillctl.kernels.registry import kernel  # noqa: E402
from drillctl.packing import pack  # noqa: E402
from drillctl.spec import load_scenario  # noqa: E402
from drillctl.wellpath.survey import Survey  # noqa: E402
from drillctl.wellpath.uncertainty.propagation import ErrorModel  # noqa: E402

RUNS = 64
REPEATS = 5
TARGET_RATIO = 1.2
DEG = math.pi / 180.0
EM = ErrorModel("ISCWSA MWD Rev5.11", 60.0 * DEG, 50000.0, 72.0 * DEG, -4.0 * DEG)


def _batch(draw: bool):
    base = load_scenario(TABLE3)[0]
    survey = Survey(30.0, inc_noise_rad=0.05 * DEG, azi_noise_rad=0.2 * DEG, error_model=EM,
                    draw_errors=draw)
    scens = [dataclasses.replace(base, seed=1000 + i, survey=survey) for i in range(RUNS)]
    t0 = time.process_time()
    pk = pack(scens)
    return pk, base.solver, (time.process_time() - t0) / RUNS


def _cpu_s(k, pk, solver) -> float:
    t0 = time.process_time()
    _, status, _, _ = k.run(pk.arrays, solver, pk.draws)
    dt = time.process_time() - t0
    assert (status == L.STATUS_OK).all()
    return dt


def main() -> int:
    k = kernel("lfm")
    _batch(True)  # imports
    packs = {d: [_batch(d) for _ in range(REPEATS)] for d in (False, True)}
    plain, solver, _ = packs[False][0]
    drawn = packs[True][0][0]
    pack_s = {d: min(p[2] for p in v) for d, v in packs.items()}
    assert plain.draws is None and drawn.draws is not None
    for pk in (plain, drawn):  # compile or load the cache
        k.run(pk.take(list(range(8))).arrays, dataclasses.replace(
            solver, duration_min=1.0), pk.take(list(range(8))).draws)
    a, b = [], []
    for _ in range(REPEATS):
        a.append(_cpu_s(k, plain, solver))
        b.append(_cpu_s(k, drawn, solver))
    steps = RUNS * round(solver.duration_min / solver.step_min)
    ratio = min(b) / min(a)
    print(f"LFM kernel, Table 3 with 30 ft stations, {RUNS} runs: draw = false "
          f"{min(a) / steps * 1e9:.1f} ns/step, draw = true {min(b) / steps * 1e9:.1f} ns/step "
          f"(CPU, best of {REPEATS} interleaved); ratio {ratio:.3f} (target <= {TARGET_RATIO}) "
          f"{'PASS' if ratio <= TARGET_RATIO else 'FAIL'}")
    print(f"  packing per run (CPU): draw = false {pack_s[False] * 1e3:.2f} ms, draw = true "
          f"{pack_s[True] * 1e3:.2f} ms; the kernel per run {min(a) / RUNS * 1e3:.2f} ms and "
          f"{min(b) / RUNS * 1e3:.2f} ms")
    return 0 if ratio <= TARGET_RATIO else 1


if __name__ == "__main__":
    sys.exit(main())
