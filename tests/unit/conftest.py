"""Fixtures shared by unit-test modules."""

import pytest


@pytest.fixture(scope="module")
def cluster():
    """A local Dask cluster (2 worker processes) for the tests of one module that run a
    campaign on it.

    Module scope, not session scope: an idle cluster is not free.  Its scheduler (a thread of
    the pytest worker) and its two worker processes wake on heartbeats, measured at about
    5 % of a core for the scheduler and 3 % for each worker process while idle, so a cluster
    kept to the end of the session costs over a minute of CPU on a 10-minute suite, against
    under 5 s of CPU to start one per module that uses it (docs/performance.md).
    """
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local:
        yield local
