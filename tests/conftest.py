"""Session-wide settings of the test suite (every directory under tests/)."""

from __future__ import annotations

import os
import time

import pytest


def _checked_no_sync(fd: int) -> None:
    """What ``os.fsync(fd)`` checks (an open descriptor: EBADF otherwise), without waiting for
    the disk."""
    os.fstat(fd)


@pytest.fixture(scope="session", autouse=True)
def no_disk_flush():
    """``os.fsync`` checks its descriptor but does not wait for the disk, in the test process.

    :func:`synth.artifact.atomic_path` fsyncs every artifact and its folder so that a power
    loss leaves the old file or the new one; no test can observe that durability, and the
    suite writes a few thousand artifacts (builds, forged and tampered copies; the layout
    tampering tests alone about 1,700), each paying two flushes, 11 ms of I/O wait per artifact
    on the development machine's disk (docs/performance.md).  That the writer
    calls fsync on the temporary file and then on its folder is still asserted
    (``test_the_artifact_and_its_folder_are_fsynced`` records the calls).  Subprocesses
    (CLI exit-code tests, Dask workers) keep the real fsync.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(os, "fsync", _checked_no_sync)
        yield


@pytest.fixture(scope="session", autouse=True)
def builds_run_their_cases_in_turn():
    """``SYNTH_BUILD_PROCESSES=1`` for the suite and the CLI processes it starts: the test
    workers already hold every core, so a build's cases forked side by side
    (:func:`synth.build.run_cases`) would only contend with them (measured: the golden
    rebuilds' wall time rose, e.g. ``ch5_apa_lmi`` 17.0 -> 22.7 s).  ``test_build_cases``
    sets its own value."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SYNTH_BUILD_PROCESSES", "1")
        yield


#: Environment variable naming a file to which every test appends its timing as it finishes.
TIMES_VARIABLE = "SYNTH_TEST_TIMES"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """With ``SYNTH_TEST_TIMES=<file>``, append ``<CPU s>\\t<wall s>\\t<node id>\\t<worker>\\t<end>``
    for each test (setup, call and teardown together) as soon as it finishes: ``worker`` is the
    xdist worker that ran it (``gw0``, ``gw1``; ``main`` without xdist) and ``end`` the Unix time
    at which it finished, so that the file also shows how the workers shared the run and how
    long one ran alone at the end.

    ``--durations`` prints only at the end of the session and only wall time; on a shared
    machine the wall time of a test says more about the load than about the test, and a
    profile of a session stopped halfway is lost.  The CPU time is the test process's own
    (``time.process_time``: subprocesses and Dask workers are not counted).  Each line is one
    ``write`` on a file opened for appending, so the xdist workers' lines do not interleave.
    """
    path = os.environ.get(TIMES_VARIABLE)
    if not path:
        yield
        return
    cpu, wall = time.process_time(), time.perf_counter()
    yield
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    line = (f"{time.process_time() - cpu:.3f}\t{time.perf_counter() - wall:.3f}\t{item.nodeid}"
            f"\t{worker}\t{time.time():.3f}\n")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())
    finally:
        os.close(fd)
