"""Fixtures shared by unit-test modules."""

import pytest


@pytest.fixture(scope="session")
def cluster():
    """One local Dask cluster (2 worker processes) for every test that runs a campaign on it."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local:
        yield local
