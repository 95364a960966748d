"""The batch kernels by model name, behind one signature.

``KERNELS["lfm"]`` and ``KERNELS["hfm"]`` wrap the compiled kernels of
:mod:`drillctl.kernels.lfm` and :mod:`drillctl.kernels.hfm` (whose own signatures differ:
the LFM takes a step count and a record stride, the HFM a duration, a servo step and a
record spacing).  Every caller goes through :func:`kernel`::

    k = kernel(scenario.model)
    rec, status, saturated_share, stations = k.run(arrays, scenario.solver, draws)
    k.n_records(scenario.solver)          # rows of rec per run, t = 0 included
    k.record_times_min(scenario.solver)   # their times [min]
    k.cost_s(scenario.solver)             # rough kernel time of one run on one core [s]

``arrays`` is the batch in the layout of :mod:`drillctl.kernels.layout` (params, ROP and
formation schedules, the plan tables shared by the batch, each run's survey stations), as
:attr:`drillctl.packing.Packed.arrays` gives it; ``draws`` the drawn ISCWSA survey errors
(:class:`drillctl.packing.SurveyDraws`, None: none); ``stations`` [n, S, 3] the stations the
kernel took (measured MD, inclination, azimuth; None where the kernel does not give them).
The LFM's step count and record stride (:func:`lfm_steps`) and each model's saturation
denominator are computed here and nowhere else; the HFM's record count is
:func:`drillctl.kernels.layout.n_records`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import layout as L

__all__ = ["KERNELS", "Kernel", "kernel", "lfm_steps"]


def lfm_steps(solver) -> tuple[int, int]:
    """(number of RK4 steps, steps between records) of an LFM run (the solver's step divides
    its duration and record interval: :mod:`drillctl.spec.sections`)."""
    n_steps = int(round(solver.duration_min / solver.step_min))
    every = int(round(solver.record_every_min / solver.step_min))
    return n_steps, every


def _lfm_run(arrays, solver, draws=None):
    from .lfm import simulate_lfm_batch

    n_steps, every = lfm_steps(solver)
    if draws is None:  # the signature every other caller compiles
        rec, status, sat = simulate_lfm_batch(*arrays, solver.step_min, n_steps, every)
        stations = None  # drillctl.wellpath.positioning measures them from the records
    else:
        survey = arrays[13]
        stations = np.full((survey.shape[0], max(1, survey.shape[1]), 3), np.nan)
        rec, status, sat = simulate_lfm_batch(*arrays, solver.step_min, n_steps, every,
                                              draws.weight_ids, draws.n_weights, draws.field,
                                              draws.values, stations)
    return rec, status, sat / _steps_run(rec, status, solver.step_min, n_steps), stations


def _steps_run(rec, status, step_min, n_steps):
    """The steps each run started (t = 0 included): all of them, or for a run that ended at
    its end depth those up to its last record (a diverged run keeps the full count)."""
    t_last = np.nanmax(rec[:, :, L.S_T], axis=1, initial=-np.inf)
    ended = (status == L.STATUS_OK) & (t_last < n_steps * step_min * (1.0 - 1e-12))
    own = np.floor(np.maximum(t_last, 0.0) / step_min * (1.0 + 1e-12)) + 1.0
    return np.where(ended, np.minimum(own, n_steps + 1), n_steps + 1)


def _lfm_times(solver) -> np.ndarray:
    n_steps, every = lfm_steps(solver)
    return np.arange(n_steps // every + 1) * solver.record_every_min


def _hfm_run(arrays, solver, draws=None):
    from .hfm import simulate_hfm_batch

    survey = arrays[13]
    stations = np.full((survey.shape[0], max(1, survey.shape[1]), 3), np.nan)
    d = None if draws is None else (draws.weight_ids, draws.n_weights, draws.field,
                                    draws.values)
    rec, status, sat = simulate_hfm_batch(*arrays[:8], solver.duration_min, solver.servo_step_s,
                                          solver.record_every_min, plan=arrays[8:13],
                                          survey=arrays[13:15], draws=d, stations=stations)
    # share of each run's drilling cycles (its own t_cycle: params column CYCLE_S)
    cycles = np.maximum(1.0, np.ceil(solver.duration_min * 60.0 / arrays[0][:, L.CYCLE_S]))
    return rec, status, sat / cycles, stations


@dataclass(frozen=True)
class Kernel:
    """A model's batch kernel behind the common signature.

    Attributes
    ----------
    name : str
    run : callable
        ``run(arrays, solver, draws=None) -> (rec, status, saturated_share, stations)``:
        ``rec`` float64 [n, n_records, layout.N_SIGNALS], ``status`` int64 [n]
        (layout.STATUS_*), ``saturated_share`` float64 [n] (share of steps (LFM) or drilling
        cycles (HFM) whose curvature demand was clipped), ``stations`` float64 [n, S, 3] or
        None (the survey stations as taken, when the kernel gives them).
    record_times_min : callable
        ``record_times_min(solver) -> ndarray`` of the record times [min].
    ns_per_step : float
        Rough kernel cost of one step of one run on one core [ns] (LFM: per RK4 step;
        HFM: per servo step), for scheduling.
    step_s : callable
        ``step_s(solver) -> float``: the step ``ns_per_step`` counts [s].
    """

    name: str
    run: Callable
    record_times_min: Callable[..., np.ndarray]
    ns_per_step: float
    step_s: Callable[..., float]

    def n_records(self, solver) -> int:
        """Records per run (t = 0 included)."""
        return len(self.record_times_min(solver))

    def cost_s(self, solver) -> float:
        """Rough kernel time of one run on one core [s]."""
        return solver.duration_min * 60.0 / self.step_s(solver) * self.ns_per_step * 1e-9


KERNELS: dict[str, Kernel] = {
    "lfm": Kernel("lfm", _lfm_run, _lfm_times, 50.0, lambda sv: sv.step_min * 60.0),
    "hfm": Kernel("hfm", _hfm_run,
                  lambda sv: np.arange(L.n_records(sv.duration_min, sv.record_every_min))
                  * sv.record_every_min,
                  20.0, lambda sv: sv.servo_step_s),
}


def kernel(model: str) -> Kernel:
    """The batch kernel of ``model``.

    Raises
    ------
    KeyError
        For a model without a batch kernel (``openloop`` is a model comparison, not a batch
        of closed-loop runs), naming the models that have one.
    """
    try:
        return KERNELS[model]
    except KeyError:
        raise KeyError(f"model {model!r} has no batch kernel; expected one of "
                       f"{', '.join(KERNELS)}") from None
