"""The dask backend: a study run on a dask.distributed cluster of two worker processes
(a LocalCluster on 127.0.0.1, reached by its address as a remote one would be) stores
exactly the runs of the threads backend, as one task per batch, with a bounded number of
tasks on the scheduler at any time."""

from __future__ import annotations

import pandas as pd
import pytest
from tiny import tiny_scenario

distributed = pytest.importorskip("distributed")

from drillctl.store.db import RunDatabase  # noqa: E402
from drillctl.store.parquet import part_files  # noqa: E402
from drillctl.study.backends import IN_FLIGHT_PER_WORKER  # noqa: E402
from drillctl.study.plan import load_study  # noqa: E402
from drillctl.study.runner import RunOptions, run_study  # noqa: E402

# No warning filter is needed: this cluster (worker processes over TCP on 127.0.0.1)
# emits no warnings with the pinned dask; add a specific one here if a version does.

STUDY = tiny_scenario("dask-check", 5, controller=False) + """
[disturbance]
random = { interval = "5 ft", turn_std = "0.3 deg/100ft" }

[sweep]
controller.kind = ["pi", "qbpi"]
tool.rop = ["150 ft/hr", "250 ft/hr"]

[montecarlo]
samples = 6
method = "lhs"
[montecarlo.params]
disturbance.drop_rate = { low = "0 deg/100ft", high = "2 deg/100ft" }
"""

TIMING = ["wall_time_s", "kernel_time_s"]


def _runs(db: RunDatabase) -> pd.DataFrame:
    df = db.read_runs("dask-check").drop(columns=TIMING)
    return df.sort_values("run_id").reset_index(drop=True)


def _timeseries(db: RunDatabase) -> pd.DataFrame:
    ts = db.read_timeseries("dask-check").sort_values(["run_id", "t_min"])
    return ts.reset_index(drop=True)


def test_two_worker_processes_store_the_threads_backends_runs(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    local = RunDatabase(tmp_path / "threads")
    s_local = run_study(load_study(path), local, RunOptions(jobs=2, batch_size=4))

    remote = RunDatabase(tmp_path / "dask")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  protocol="tcp", scheduler_port=0, host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        held = []

        def progress(p) -> None:  # the tasks the scheduler holds, after every stored batch
            held.append(client.run_on_scheduler(lambda dask_scheduler: len(
                dask_scheduler.tasks)))

        with distributed.get_task_stream(client) as stream:
            s_dask = run_study(
                load_study(path), remote,
                RunOptions(jobs=2, backend="dask", scheduler=cluster.scheduler_address,
                           batch_size=4),
                progress=progress,
            )
        tasks = [t for t in stream.data if t["key"].startswith("run_batch")]
    assert s_local.planned == s_dask.planned == 24
    assert (s_dask.ran, s_dask.ok, s_dask.failed) == (24, 24, 0)
    a, b = _runs(local), _runs(remote)
    assert a["run_id"].tolist() == b["run_id"].tolist()
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # metrics bit for bit
    pd.testing.assert_frame_equal(_timeseries(local), _timeseries(remote), check_exact=True)
    # one task per batch (each batch is one runs part), never one per run
    n_parts = len(part_files(remote.root / "runs" / "study_id=dask-check"))
    assert len(tasks) == n_parts < s_dask.ran
    # at most IN_FLIGHT_PER_WORKER batches per worker thread queued at a time (and the
    # batch context, sent once)
    assert held and max(held) <= IN_FLIGHT_PER_WORKER * 2 + 1
