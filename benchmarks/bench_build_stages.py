"""CPU and wall seconds of each stage of ``synth build`` (read, solve, certify, simulate, and
the rest: writing, the artifact's own checks) for the given specs, in one process, one spec
after the other; the stages are timed by wrapping :func:`synth.build.staged` and
:func:`synth.build.read_problem`, so the pipeline itself runs unchanged.

The golden rebuilds (``tests/golden/test_golden.py``) are these builds; the figures say which
stage to speed up for which spec (docs/performance.md, "the test suite's own cost").

With ``--baseline DIR`` (another tree, e.g. ``git archive <commit> | tar -x -C DIR``) every
spec is built ``--repeats`` times in fresh processes of each tree, alternating (baseline, now,
baseline, now, ...) so that both see the same machine load, and the table gives each tree's
median CPU s per stage; a fresh process includes the imports of the spec's solver, as a user's
``synth build`` does (in the test suite's workers most are already imported).

Usage:  OPENBLAS_NUM_THREADS=1 SYNTH_BUILD_PROCESSES=1 python benchmarks/bench_build_stages.py
        specs/ch6_apa_mixed.yaml [more specs] [--baseline DIR --repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import synth.build as pipeline

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("read", "solve", "certify", "simulate")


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


def stage_cpu(clock: StageClock) -> dict[str, float]:
    """CPU s per stage, "rest" (the build's total less the stages) and "total"."""
    cpu = {n: clock.cpu[n] for n in STAGES}
    cpu["rest"] = clock.cpu["total"] - sum(cpu.values())
    cpu["total"] = clock.cpu["total"]
    return cpu


def fresh_process(tree: Path, spec: Path) -> dict[str, float]:
    """:func:`stage_cpu` of ``spec`` built by this script in a new process on ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1",
           "SYNTH_BUILD_PROCESSES": "1"}
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--json", str(spec)],
                         cwd=tree, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(specs: list[Path], baseline: Path, repeats: int) -> None:
    """Median CPU s per stage of each spec in both trees (module docstring)."""
    trees = {"baseline": baseline.resolve(), "now": ROOT}
    cols = (*STAGES, "rest", "total")
    print("| spec | tree | " + " | ".join(f"{n} CPU s" for n in cols) + " |")
    print("|---" * (len(cols) + 2) + "|")
    for spec in specs:
        runs: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(repeats):
            for name, tree in trees.items():
                runs[name].append(fresh_process(tree, spec))
        for name in trees:
            cells = " | ".join(f"{statistics.median(r[c] for r in runs[name]):.2f}" for c in cols)
            print(f"| {spec.stem} | {name} | {cells} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="+", type=Path)
    parser.add_argument("--baseline", type=Path, help="a tree to compare with, in fresh processes")
    parser.add_argument("--repeats", type=int, default=3, help="builds per tree with --baseline")
    parser.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.baseline is not None:
        compare(args.specs, args.baseline, args.repeats)
        return
    if args.json:
        print(json.dumps(stage_cpu(stages_of(args.specs[0]))))
        return
    print("| spec | " + " | ".join(f"{n} CPU s" for n in STAGES) + " | rest CPU s | total CPU s | total wall s |")
    print("|---" * (len(STAGES) + 4) + "|")
    for spec in args.specs:
        clock = stages_of(spec)
        cpu = stage_cpu(clock)
        cells = " | ".join(f"{cpu[n]:.2f}" for n in STAGES)
        print(f"| {spec.stem} | {cells} | {cpu['rest']:.2f} | {cpu['total']:.2f} | {clock.wall['total']:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
