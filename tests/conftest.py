"""Session-wide settings of the test suite (every directory under tests/)."""

from __future__ import annotations

import os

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
    suite writes a few thousand artifacts (builds, forged and tampered copies), each paying two
    flushes of 5–11 ms of I/O wait on the CI disk (docs/performance.md).  That the writer
    calls fsync on the temporary file and then on its folder is still asserted
    (``test_the_artifact_and_its_folder_are_fsynced`` records the calls).  Subprocesses
    (CLI exit-code tests, Dask workers) keep the real fsync.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(os, "fsync", _checked_no_sync)
        yield
