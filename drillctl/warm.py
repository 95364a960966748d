"""Compile every numba kernel the CLI calls into the on-disk cache (``python -m drillctl.warm``).

The kernels are compiled with ``cache=True``: numba keeps the machine code in
``__pycache__`` beside the sources (``*.nbi`` index, ``*.nbc`` code) and a later process
loads it instead of compiling.  Without a warm cache the first ``drillctl sweep`` waits for
the compiler; ``make install`` runs this module once so that no user waits for it.

Coverage: every kernel entry point is reached through the library's own front doors
(:func:`drillctl.simulate.simulate_batch`, :func:`drillctl.stability.run_margins.margin_columns`,
:func:`drillctl.stability.attitude.attitude_margins`), so the argument types, and hence the
compiled signatures, are exactly those of a sweep, ``simulate``, ``stability`` and
``reproduce``: the LFM kernel with all three measurement modes in one batch (no delay,
constant delay, ROP schedule with a sensor offset), saturation and anti-windup on, a
formation step and random formation, and survey stations with drawn ISCWSA errors (their
own signature: the drawn terms' arrays); the HFM kernel; the closed-form loop margins; the
generic phase-crossover scan.  Each call is tiny (a few steps).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from .scenario import (
    Attitude,
    Controller,
    Disturbance,
    FormationStep,
    RandomFormation,
    Scenario,
    Solver,
    Tool,
)


def _scenarios() -> dict[str, list[Scenario]]:
    """Tiny scenarios per model, covering the kernels' run-time branches."""
    deg = math.radians(1.0)
    tool = Tool(kdls_rad_per_ft=8.0 * deg / 100.0, rop_schedule=((0.0, 200.0 / 60.0),),
                sensor_offset_ft=15.0)
    base = Scenario(
        name="warm", model="lfm", seed=0,
        solver=Solver(duration_min=2.0, step_min=0.05, record_every_min=1.0),
        tool=tool, initial=Attitude(15.0 * deg, 15.0 * deg),
        target=Attitude(15.0 * deg + 0.015, 15.0 * deg + 0.015),
        disturbance=Disturbance(drop_rate_rad_per_ft=deg / 100.0,
                                turn_rate_rad_per_ft=0.5 * deg / 100.0),
    )
    lfm = [
        base,                                                          # delay d_t / V_rop
        replace(base, tool=replace(tool, sensor_offset_ft=0.0)),       # no delay
        replace(base, tool=replace(tool, delay_min=0.5)),              # fixed delay
        replace(base, tool=replace(tool, rop_schedule=((0.0, 3.0), (1.0, 2.0)))),  # varying
        replace(base, controller=Controller(kind="pi", compensator="none", saturate=True,
                                            antiwindup="conditional", gain_basis="per-a"),
                disturbance=Disturbance(steps=(FormationStep(1.0, 0.0, 0.0),),
                                        random=RandomFormation(1.0, 1e-4, 1e-4))),
        replace(base, controller=Controller(compensator="exact")),
    ]
    from .wellpath.survey import Survey
    from .wellpath.uncertainty.propagation import ErrorModel

    em = ErrorModel("ISCWSA MWD Rev5.11", 60.0 * deg, 50000.0, 72.0 * deg, 0.0, 0.0, 9.80665)
    drawn = [replace(base, survey=Survey(5.0, error_model=em, draw_errors=True))]
    hfm_solver = Solver(duration_min=0.5, step_min=0.05, record_every_min=0.5,
                        servo_step_s=1e-2)
    hfm = [replace(s, model="hfm", solver=hfm_solver) for s in lfm[:2]]
    return {"lfm": lfm, "lfm drawn survey errors": drawn, "hfm": hfm}


def warm() -> dict[str, float]:
    """Run every compiled kernel once on tiny inputs; the seconds each took (compile or
    cache load included)."""
    from .simulate import simulate_batch
    from .stability.attitude import attitude_margins
    from .stability.run_margins import margin_columns

    times = {}
    for model, scens in _scenarios().items():
        t0 = time.perf_counter()
        simulate_batch(scens)
        margin_columns(scens, include_drop_rate=True)
        times[f"{model} kernel and loop margins"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    attitude_margins(_scenarios()["lfm"][0])  # `drillctl stability`, `reproduce`
    times["phase-crossover scan"] = time.perf_counter() - t0
    return times


def main() -> None:
    """``python -m drillctl.warm``: warm the cache, one line per kernel (stdout)."""
    for name, secs in warm().items():
        print(f"drillctl: {name} ready ({secs:.1f} s)")


if __name__ == "__main__":
    main()
