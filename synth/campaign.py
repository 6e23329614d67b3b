"""The one campaign runner: map a function over many jobs (Monte Carlo runs, sweeps, builds).

Jobs run in local processes by default, in this process when one worker is asked for, or on
a Dask distributed cluster when a scheduler address is given.  Whatever runs them, the
outcomes come back in job order, and a job that raises becomes an :class:`Outcome` carrying
the exception's type and message instead of aborting the others.

>>> outcomes = run_campaign(simulate_seed, range(100), workers=2)    # doctest: +SKIP
>>> [o.value for o in outcomes if o.ok]                             # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing
from dataclasses import dataclass
from functools import partial
from typing import Any


class CampaignError(RuntimeError):
    """The campaign could not be run at all (no ``distributed`` package, scheduler unreachable)."""


@dataclass(frozen=True)
class Outcome:
    """What one job gave.

    Attributes
    ----------
    label : str
        The job's label (``label(job)`` of :func:`run_campaign`).
    value : object
        The function's return value; None if the job failed.
    error : str or None
        The exception's type name if the job raised (or could not be run), else None.
    message : str
        The first line of the exception's message; empty if the job returned.
    """

    label: str
    value: Any = None
    error: str | None = None
    message: str = ""

    @property
    def ok(self) -> bool:
        """Whether the job returned a value."""
        return self.error is None


def run_campaign(function: Callable, jobs: Sequence, *, workers: int | None = None,
                 scheduler: str | None = None, progress: Callable | None = None,
                 label: Callable[[Any], str] = str) -> list[Outcome]:
    """``function(job)`` for every job, as one :class:`Outcome` per job, in job order.

    Parameters
    ----------
    function : callable
        A picklable (module top-level) function of one job description.
    jobs : sequence
        Picklable job descriptions.
    workers : int, optional
        Local processes (default ``os.cpu_count()``, never more than there are jobs); with one,
        the jobs run in this process, one after the other, without a pool.  Ignored when
        ``scheduler`` is given: the cluster's workers run the jobs.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); the jobs are submitted
        there as futures and the client is closed at the end.
    progress : callable, optional
        ``progress(done, total, outcome)``, called in this process as each job finishes (in
        completion order, which for more than one worker need not be job order).
    label : callable, optional
        ``label(job) -> str`` names a job in its outcome (default ``str``); called here, not in
        the workers.

    Returns
    -------
    list of Outcome
        ``outcomes[i]`` belongs to ``jobs[i]``.

    Raises
    ------
    ValueError
        If ``workers`` is less than 1.
    CampaignError
        If a scheduler is given and ``distributed`` is not installed or the scheduler cannot be
        reached.
    """
    jobs = list(jobs)
    labels = [label(job) for job in jobs]
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if scheduler is not None:
        finished = _on_cluster(function, jobs, labels, scheduler)
    elif min(workers, len(jobs)) <= 1:
        finished = ((i, _attempt(function, job, name)) for i, (job, name) in enumerate(zip(jobs, labels)))
    else:
        finished = _in_pool(function, jobs, labels, min(workers, len(jobs)))
    outcomes: list[Outcome | None] = [None] * len(jobs)
    with closing(finished):                          # an interrupt stops the pool or the client now
        for done, (index, outcome) in enumerate(finished, 1):
            outcomes[index] = outcome
            if progress is not None:
                progress(done, len(jobs), outcome)
    return outcomes


def _attempt(function: Callable, job, label: str) -> Outcome:
    """Run one job where it was sent; an exception becomes a failed Outcome."""
    try:
        return Outcome(label, function(job))
    except Exception as exc:                         # noqa: BLE001 - recorded, not lost
        return _failed(label, exc)


def _failed(label: str, exc: BaseException) -> Outcome:
    lines = str(exc).strip().splitlines()
    return Outcome(label, error=type(exc).__name__, message=lines[0] if lines else "")


def _in_pool(function, jobs, labels, workers):
    """(index, Outcome) pairs as a local process pool finishes them."""
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {pool.submit(_attempt, function, job, name): i
                   for i, (job, name) in enumerate(zip(jobs, labels))}
        for future in as_completed(futures):
            index = futures[future]
            try:                                     # the job could not be sent, or its worker died
                yield index, future.result()
            except Exception as exc:                 # noqa: BLE001
                yield index, _failed(labels[index], exc)
    finally:                                         # interrupted: drop the jobs not yet started
        pool.shutdown(wait=True, cancel_futures=True)


def _on_cluster(function, jobs, labels, address):
    """(index, Outcome) pairs as the Dask cluster at ``address`` finishes them."""
    try:
        import distributed
    except ImportError:
        raise CampaignError("running on a Dask scheduler needs the 'distributed' package "
                            "(pip install 'dask[distributed]')") from None
    try:
        client = distributed.Client(address)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CampaignError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    with client:
        futures = client.map(partial(_attempt, function), jobs, labels, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        for future in distributed.as_completed(futures):
            i = index[future.key]
            try:                                     # e.g. the worker cannot unpickle the job
                yield i, future.result()
            except Exception as exc:                 # noqa: BLE001
                yield i, _failed(labels[i], exc)
