"""Sweeps on a Dask cluster: a LocalCluster on loopback, the same rows as the pool."""

from __future__ import annotations

import csv
import json
import logging
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.errors import LinkError
from swarm.experiments.cluster import connect
from swarm.experiments.trials import run_trials
from tests.helpers.cluster import exit_on_crash, failed, sleep_s

dask = pytest.importorskip("dask")
distributed = pytest.importorskip("distributed")

GRID = """\
experiment = "ascent"
algorithm = "ours"
distance = [1.0, 3.0]
timeout_s = 2.0
seeds = { start = 7, count = 2 }
"""


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """A two-worker cluster on loopback; a worker that dies fails its task at once, and a
    worker is given one task at a time once there are more than twice as many tasks as
    workers (Dask's queueing of "root-ish" tasks), so that a death fails no other task."""
    settings = {
        "distributed.scheduler.allowed-failures": 0,
        "distributed.scheduler.worker-saturation": 1.0,
    }
    with (
        dask.config.set(settings),
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            processes=True,
        ) as cluster,
    ):
        yield str(cluster.scheduler_address)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return sorted(csv.DictReader(f), key=lambda row: int(row["trial"]))


def test_the_same_seeds_give_the_same_rows_on_the_pool_and_on_the_cluster(
    tmp_path: Path, scheduler: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(GRID)
    pool, cluster = tmp_path / "pool", tmp_path / "cluster"
    assert main(["sweep", str(path), "--out", str(pool), "--jobs", "2", "--json"]) == 0
    assert main(["sweep", str(path), "--out", str(cluster), "--cluster", scheduler]) == 0
    assert str(cluster / "distributions.png") in capsys.readouterr().out
    rows = _rows(cluster / "results.csv")
    assert [(r["distance_m"], r["seed"]) for r in rows] == [
        ("1", "7"),
        ("1", "8"),
        ("3", "7"),
        ("3", "8"),
    ]
    assert not any(r["error"] for r in rows)
    assert rows == _rows(pool / "results.csv")


def test_a_run_the_cluster_loses_is_a_failed_result_and_the_others_go_on(
    scheduler: str,
) -> None:
    setups = ["a", "crash", "raise", "b", "c", "d"]
    with connect(scheduler) as cluster:
        results = run_trials(exit_on_crash, setups, executor=cluster, on_error=failed)
    assert results[1].startswith("failed crash: KilledWorker")
    assert results[2] == "failed raise: RuntimeError: boom"
    assert [results[k] for k in (0, 3, 4, 5)] == ["done a", "done b", "done c", "done d"]


def test_an_unreachable_scheduler_is_one_link_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    with (
        pytest.raises(LinkError, match=f"--cluster {address}: no Dask scheduler answered"),
        connect(address, timeout_s=0.5),
    ):
        pass


def test_a_lost_scheduler_is_one_link_error_without_the_clients_log(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """The scheduler is a process of its own, killed while a task waits (there is no worker):
    the client tries to reconnect, fails, and that is one LinkError and no log."""
    address_file = tmp_path / "scheduler.json"
    command = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1"]
    command += ["--port", "0", "--dashboard-address", "127.0.0.1:0"]
    scheduler = subprocess.Popen([*command, "--scheduler-file", str(address_file)])
    try:
        address = _address(address_file, scheduler)
        with connect(address, timeout_s=1.0, quiet=True) as client:
            threading.Timer(0.5, scheduler.kill).start()
            with pytest.raises(LinkError, match="lost the Dask scheduler"):
                run_trials(sleep_s, [60.0], executor=client, on_error=failed)
    finally:
        scheduler.kill()
        scheduler.wait()
    client_errors = [r for r in caplog.records if r.name == "distributed.client"]
    assert [r.getMessage() for r in client_errors if r.levelno >= logging.ERROR] == []


def _address(path: Path, process: subprocess.Popen[bytes]) -> str:
    """The scheduler's address, once it has written its file."""
    for _ in range(600):
        if path.exists() and path.stat().st_size:
            return str(json.loads(path.read_text())["address"])
        assert process.poll() is None, "the scheduler exited"
        threading.Event().wait(0.05)
    raise AssertionError("the scheduler wrote no address in 30 s")
