"""A campaign on a Dask cluster (two local worker processes) equals the local run bit for bit, also
when a worker is killed in the middle of it."""

from __future__ import annotations

import threading
import time

import pytest
from distributed import Client, LocalCluster

from mjheli.campaigns.campaign import Campaign, partial_directory, run_campaign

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
