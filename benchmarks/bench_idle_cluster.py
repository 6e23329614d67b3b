"""CPU seconds of the same work in a process without and with an idle Dask
``LocalCluster`` (2 worker processes) started in it: what a test cluster kept open costs the
other tests of the pytest worker that holds it (tests/unit/conftest.py, docs/performance.md).

The work is reading ``artifacts/ch8_fdi.h5`` ``--reads`` times (h5py and numpy, as in the
layout tests).

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_idle_cluster.py [--reads 15] [--repeats 3]
"""

from __future__ import annotations

import argparse
import resource
import time
from dataclasses import dataclass
from pathlib import Path

from runtime.artifact import read_artifact

ARTIFACT = Path(__file__).resolve().parents[1] / "artifacts" / "ch8_fdi.h5"


@dataclass
class Timing:
    """CPU seconds of this process and wall seconds of one batch of reads."""

    cpu: float
    wall: float


def work(reads: int) -> Timing:
    cpu, wall = time.process_time(), time.perf_counter()
    for _ in range(reads):
        read_artifact(ARTIFACT, allow_unverified=True)
    return Timing(time.process_time() - cpu, time.perf_counter() - wall)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reads", type=int, default=15)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    reads, repeats = args.reads, args.repeats
    import distributed

    work(reads)                                   # warm: imports, file cache
    rows = []
    for _ in range(repeats):                      # alternated, so that both see the same load
        rows.append(("without cluster", work(reads)))
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None):
            time.sleep(5)                         # started and idle
            rows.append(("idle cluster open", work(reads)))
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    for name, t in rows:
        print(f"{name:18s} CPU {t.cpu:6.2f} s  wall {t.wall:6.2f} s")
    print(f"cluster worker processes: CPU {children.ru_utime + children.ru_stime:.2f} s in all")


if __name__ == "__main__":
    main()
