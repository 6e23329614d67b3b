"""Benchmark: instructions per checked step of the online laws, under valgrind's callgrind.

On a shared machine the wall and CPU time of one law step move by 1.5× from one process to
the next; the instruction count does not.  For every artifact this runs ``law.step`` and
``law.step_floats`` (where the law has ``float_inputs``) for N steps, cycling through 10
samples, inside one Python process under ``valgrind --tool=callgrind``, and calls
``time.perf_counter`` just before and after each timed block: callgrind is started with
``--dump-before=time_perf_counter``, so each block's instructions land in their own dump,
with the imports, the artifact reads and the warm-up (20 steps) outside it.  The figure is
instructions per step (the dump's total / N).  It counts what the CPU executes, not cache
misses or the cost of each instruction, so it ranks variants of the same Python arithmetic
well and says little about BLAS kernels of different shapes.

With ``--baseline DIR`` (a tree exported from an earlier commit) the same is counted there, in
a second valgrind run, and both are printed side by side.

Usage:  python benchmarks/count_law_instructions.py [NAME ...] [--steps N] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("ch4_neural", "ch3_lpv_sf", "ch3_lpv_of", "ch3_lpv_of_hat")


def child(names: list[str], steps: int) -> None:
    """The timed blocks (run under valgrind): prints one 'name entry' line per block."""
    import numpy as np

    import runtime
    import runtime.artifact
    from runtime.laws.base import Measurement
    runtime.artifact.MAX_SECONDS = 1e6        # the read's time limit is not for valgrind's pace
    rng = np.random.default_rng(0)
    samples = [Measurement(*(0.04 * rng.standard_normal((5, 3)))) for _ in range(10)]
    for name in names:
        law = runtime.load(ROOT / "artifacts" / f"{name}.h5", allow_unverified=True)
        values = [tuple(getattr(m, f).tolist() for f, _ in law.inputs) for m in samples]
        entries = [("step", law.step, samples)]
        if law.float_inputs:
            entries.append(("step_floats", law.step_floats, values))
        for entry, step, data in entries:
            law.reset()
            for k in range(20):
                step(k * law.dt, data[k % 10])
            time.perf_counter()
            for k in range(20, 20 + steps):
                step(k * law.dt, data[k % 10])
            time.perf_counter()
            print(name, entry, flush=True)


def counts(tree: Path, names: list[str], steps: int) -> dict[tuple[str, str], float]:
    """Instructions per step of every (artifact, entry) block, this script run in ``tree``."""
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}/cg",
             "--dump-before=time_perf_counter", sys.executable, __file__, "--child",
             "--steps", str(steps), *names], cwd=tree, env=env, capture_output=True,
            text=True)
        if run.returncode:
            raise SystemExit(f"valgrind run in {tree} failed:\n{run.stderr[-2000:]}")
        blocks = [tuple(line.split()) for line in run.stdout.splitlines()]
        result = {}
        for i, block in enumerate(blocks):            # dump 1: start-up; 2, 4, ...: blocks
            text = Path(out, f"cg.{2 * i + 2}").read_text()
            total = next(int(line.split()[1]) for line in text.splitlines()
                         if line.startswith(("summary:", "totals:")))
            result[block] = total / steps
        return result


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(NAMES))
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--baseline", type=Path)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.names, args.steps)
        return
    now = counts(ROOT, args.names, args.steps)
    base = counts(args.baseline.resolve(), args.names, args.steps) if args.baseline else {}
    print(f"instructions per step (callgrind, {args.steps} steps per block)")
    print("| artifact | entry | now (k) | baseline (k) | baseline / now |\n|---|---|---|---|---|")
    for (name, entry), value in now.items():
        old = base.get((name, entry))
        tail = f"{old / 1e3:.1f} | {old / value:.2f}" if old else "– | –"
        print(f"| {name} | {entry} | {value / 1e3:.1f} | {tail} |")


if __name__ == "__main__":
    main()
