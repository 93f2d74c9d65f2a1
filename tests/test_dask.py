"""A campaign on a Dask cluster (two local worker processes) equals the local run bit for bit, also
when a worker is killed in the middle of it; a cluster without workers, or without its scheduler,
ends the campaign instead of waiting for ever; a controller from a file flies on the workers as here."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from distributed import Client, LocalCluster

from mjheli.campaigns import campaign
from mjheli.campaigns.campaign import Campaign, partial_directory, run_campaign
from mjheli.errors import ResultsError

CAMPAIGN = Campaign(flights=64, seed=2, designs=("derived", "paper"), duration=4.0, cross_check=0.05, chunk_size=4)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The campaign flown here, without Dask (this also fills the kernel cache the workers load)."""
    path = tmp_path_factory.mktemp("local") / "local.parquet"
    run_campaign(CAMPAIGN, path, progress=False)
    return path


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as dask_client:
        yield dask_client


@pytest.mark.slow
def test_the_dask_run_equals_the_local_run(local, client, tmp_path):
    path = tmp_path / "dask.parquet"
    run_campaign(CAMPAIGN, path, client=client, progress=False)
    assert path.read_bytes() == local.read_bytes()


@pytest.mark.slow
def test_a_worker_lost_mid_campaign_costs_only_its_chunk(local, client, tmp_path):
    path = tmp_path / "lost.parquet"
    partial = partial_directory(path)
    errors = []
    runner = threading.Thread(target=lambda: _run(path, client, errors))
    runner.start()
    deadline = time.monotonic() + 120
    while not list(partial.glob("chunk-*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.01)
    victim = next(iter(client.scheduler_info()["workers"]))

    async def vanish():  # as if the machine went away: no goodbye to the scheduler
        import os

        os._exit(1)

    assert not path.exists()  # the campaign is still flying
    client.run(vanish, workers=[victim], wait=False)
    runner.join(timeout=300)
    assert not errors
    assert victim not in client.scheduler_info()["workers"]  # it did go (its nanny started a new one)
    assert len(list(partial.glob("chunk-*"))) == 0  # complete: the partial results are gone
    assert path.read_bytes() == local.read_bytes()


def _run(path, client, errors):
    try:
        run_campaign(CAMPAIGN, path, client=client, progress=False)
    except Exception as error:  # handed to the test's thread
        errors.append(error)


SHORT = Campaign(flights=8, seed=3, duration=1.0, cross_check=0.0, chunk_size=4)


def _one_chunk_done(path, monkeypatch):
    """SHORT run here until its first chunk is on disk, then interrupted."""
    real = campaign.fly_chunk
    with monkeypatch.context() as patch:
        patch.setattr(campaign, "fly_chunk", lambda task: real(task) if task.index == 0 else _interrupt())
        with pytest.raises(KeyboardInterrupt):
            run_campaign(SHORT, path, progress=False)


def _interrupt():
    raise KeyboardInterrupt


def test_a_cluster_without_workers_gives_up_keeping_the_finished_chunks(tmp_path, monkeypatch):
    """All workers gone (here: none started) used to wait for ever: after DASK_PATIENCE_S without a
    worker the campaign stops with one line, and the chunk flown before resumes."""
    path = tmp_path / "alone.parquet"
    _one_chunk_done(path, monkeypatch)
    monkeypatch.setattr(campaign, "DASK_PATIENCE_S", 2.0)
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cluster, Client(cluster) as alone:
        started = time.monotonic()
        with pytest.raises(ResultsError, match=rf"the Dask scheduler {cluster.scheduler_address} has had no worker for 2 s; "
                           rf"the finished chunks are kept in {partial_directory(path)}: run the same campaign again to resume"):
            run_campaign(SHORT, path, client=alone, progress=False)
        assert time.monotonic() - started < 30
    assert sorted(p.name for p in partial_directory(path).glob("chunk-*")) == ["chunk-000000.json", "chunk-000000.parquet"]
    whole = tmp_path / "whole.parquet"
    run_campaign(SHORT, whole, progress=False)
    run_campaign(SHORT, path, progress=False)
    assert path.read_bytes() == whole.read_bytes()


def test_a_lost_scheduler_ends_the_campaign_in_one_line(tmp_path, monkeypatch):
    path = tmp_path / "lost.parquet"
    _one_chunk_done(path, monkeypatch)
    cluster = LocalCluster(n_workers=0, processes=False, dashboard_address=":0")
    with Client(cluster) as orphan:
        threading.Timer(1.0, cluster.close).start()  # the scheduler goes while the chunks wait for a worker
        with pytest.raises(ResultsError, match=rf"lost the Dask scheduler {cluster.scheduler_address}; the finished chunks are "
                           rf"kept in {partial_directory(path)}"):
            run_campaign(SHORT, path, client=orphan, progress=False)
    assert (partial_directory(path) / "chunk-000000.parquet").exists()


@pytest.mark.slow
def test_a_controller_from_a_file_flies_on_the_workers_as_here(client, tmp_path):
    """The example file's class reaches the workers by value (Dask's cloudpickle: its module is not
    importable there), beside the registered PID: the same bits as the run in this process."""
    example = Path(__file__).resolve().parents[1] / "examples" / "my_controller.py"
    mine = tmp_path / "mine.py"
    mine.write_text(example.read_text())
    controllers = Campaign(flights=8, seed=4, designs=("derived", f"{mine}:Mine", "pid"), duration=4.0, cross_check=0.0,
                           chunk_size=4)
    here, there = tmp_path / "here.parquet", tmp_path / "there.parquet"
    table = run_campaign(controllers, here, progress=False)
    run_campaign(controllers, there, client=client, progress=False)
    assert there.read_bytes() == here.read_bytes()
    rows = table.to_pydict()
    times = {name: [t for t, d in zip(rows["time_to_hover"], rows["design"]) if d == name] for name in ("derived", f"{mine}:Mine")}
    assert times["derived"] == times[f"{mine}:Mine"] and sum(t is not None for t in times["derived"]) >= 1
