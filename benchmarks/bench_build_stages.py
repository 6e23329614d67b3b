"""CPU and wall seconds of each stage of ``synth build`` (read, solve, certify, simulate, and
the rest: writing, the artifact's own checks) for the given specs, in one process, one spec
after the other; the stages are timed by wrapping :func:`synth.build.staged` and
:func:`synth.build.read_problem`, so the pipeline itself runs unchanged.

The golden rebuilds (``tests/golden/test_golden.py``) are these builds; the figures say which
stage to speed up for which spec (docs/performance.md, "the test suite's own cost").

Usage:  OPENBLAS_NUM_THREADS=1 SYNTH_BUILD_PROCESSES=1 python benchmarks/bench_build_stages.py
        specs/ch6_apa_mixed.yaml [more specs]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import synth.build as pipeline


class StageClock:
    """Accumulated (CPU s, wall s) per stage name."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = defaultdict(float)
        self.wall: dict[str, float] = defaultdict(float)

    def timed(self, stage: str, function, *args):
        """``function(*args)``, its CPU and wall time added to ``stage``."""
        cpu, wall = time.process_time(), time.perf_counter()
        try:
            return function(*args)
        finally:
            self.cpu[stage] += time.process_time() - cpu
            self.wall[stage] += time.perf_counter() - wall


def stages_of(spec: Path) -> StageClock:
    """Build ``spec`` into a temporary folder with each stage timed."""
    clock = StageClock()
    staged, read_problem = pipeline.staged, pipeline.read_problem
    pipeline.staged = lambda stage, function, *args: clock.timed(stage, staged, stage, function, *args)
    pipeline.read_problem = lambda kind, spec_: clock.timed("read", read_problem, kind, spec_)
    try:
        with tempfile.TemporaryDirectory() as out:
            clock.timed("total", pipeline.build, spec, Path(out))
    finally:
        pipeline.staged, pipeline.read_problem = staged, read_problem
    return clock


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="+", type=Path)
    args = parser.parse_args()
    names = ("read", "solve", "certify", "simulate")
    print("| spec | " + " | ".join(f"{n} CPU s" for n in names) + " | rest CPU s | total CPU s | total wall s |")
    print("|---" * (len(names) + 4) + "|")
    for spec in args.specs:
        clock = stages_of(spec)
        rest = clock.cpu["total"] - sum(clock.cpu[n] for n in names)
        cells = " | ".join(f"{clock.cpu[n]:.2f}" for n in names)
        print(f"| {spec.stem} | {cells} | {rest:.2f} | {clock.cpu['total']:.2f} | {clock.wall['total']:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
