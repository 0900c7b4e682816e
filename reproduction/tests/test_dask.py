"""Scale-out on a real Dask cluster: a sweep handed to ``dask.distributed`` (a ``LocalCluster``
with its scheduler and two workers in this process, reached over TCP) gives the same results as
the local backend, through the library and through ``teachable experiment --scheduler``."""

import json

import dask
import joblib
import pytest
from distributed import Client, LocalCluster, get_task_stream

from teachable.cli import main
from teachable_reproduction import run_experiment


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", scheduler_port=0, dashboard_address=None) as cluster:
        yield cluster


def test_sweep_on_a_dask_cluster_equals_the_local_one(cluster, tmp_path):
    local = run_experiment("active-request", quick=True, seeds=3, out=tmp_path / "local",
                           jobs=1, progress=False)["summary"]
    with Client(cluster) as client, get_task_stream(client) as stream, \
            joblib.parallel_config(backend="dask"):
        remote = run_experiment("active-request", quick=True, seeds=3, out=tmp_path / "dask",
                                progress=False)["summary"]
    # Every seed ran as a task on the cluster's workers, none in this thread.
    workers = {task["worker"] for task in stream.data}
    assert workers and workers <= set(cluster.scheduler_info["workers"]), workers
    assert sum("run_active_request" in task["key"] for task in stream.data) >= 1, stream.data
    assert remote["seeds"] == local["seeds"] == [0, 1, 2]
    assert remote["strategies"] == local["strategies"]


def test_cli_hands_a_sweep_to_a_running_scheduler(cluster, tmp_path, capsys):
    address = cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    assert main(["experiment", "sine", "--quick", "--seeds", "3", "--out", str(tmp_path / "a"),
                 "--no-progress", "--scheduler", address]) == 0
    assert main(["experiment", "sine", "--quick", "--seeds", "3", "--out", str(tmp_path / "b"),
                 "--no-progress", "--jobs", "1"]) == 0
    a, b = (json.loads((tmp_path / x / "sine" / "summary.json").read_text()) for x in "ab")
    for summary in (a, b):
        for key in ("seconds", "machine"):
            summary.pop(key)
    assert a == b
    # The scheduler saw the sine sweep's tasks.
    with Client(address) as client:
        prefixes = client.run_on_scheduler(
            lambda dask_scheduler: list(dask_scheduler.task_prefixes))
    assert any("run_seed" in prefix for prefix in prefixes), prefixes


def test_cli_names_a_scheduler_that_does_not_answer(tmp_path, capsys):
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["experiment", "sine", "--quick", "--out", str(tmp_path), "--no-progress",
                     "--scheduler", "tcp://127.0.0.1:9"]) == 1
    error = capsys.readouterr().err
    assert "--scheduler: expected the address of a running Dask scheduler" in error
    assert "'tcp://127.0.0.1:9'" in error
