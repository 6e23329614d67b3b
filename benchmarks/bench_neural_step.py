"""Benchmark: the ``ch4_neural`` law's step on its written-out paths, and its runs against an
earlier tree.

In one process, interleaved in windows of 100 steps of process CPU time (best window of
``--repeats``), ``law.step`` and ``law.step_floats`` of the golden artifact's law on the book's
path (``_advance_book``: diagonal gains, one hidden layer shared by the three networks, no
numpy call) against the same law sent down the block-product path (``_advance21``: one numpy
product for the joint signals and the 21 pre-activations), on samples with joint errors of a
few hundredths (as ``bench_law_step.py``).

With ``--baseline DIR`` (a tree exported from an earlier commit) it instead simulates the
artifact's last case (``with_disturbance``, 4 s at 1 kHz, RK4) with ``runtime.sim.run`` in
this tree and in that one, in alternating fresh processes (``--rounds``), and prints the best
CPU time of each and the largest differences of q(t) and τ(t) between the two trees' runs.

The instructions per part of one step, both paths: ``count_law_instructions.py --pieces
ch4_neural``.

Usage:  OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_neural_step.py
        [--repeats R] [--baseline DIR --rounds K]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import runtime
from runtime.laws.base import JOINT_FIELDS, Measurement

ROOT = Path(__file__).resolve().parents[1]
ARTIFACT = ROOT / "artifacts" / "ch4_neural.h5"


def window(law, entry: str, samples, values) -> float:
    """Process CPU µs per step of ``entry`` over one window from a reset."""
    law.reset()
    start = time.process_time()
    if entry == "step":
        for k, m in enumerate(samples):
            law.step(k * law.dt, m)
    else:
        for k, v in enumerate(values):
            law.step_floats(k * law.dt, v)
    return (time.process_time() - start) / len(samples) * 1e6


def in_process(repeats: int) -> None:
    """The book's path against the block-product path of the same law (module docstring)."""
    law = runtime.load(ARTIFACT)
    if not law._book:
        raise SystemExit("the artifact's law is not on the book's path")
    rng = np.random.default_rng(0)
    samples = [Measurement(*(0.04 * rng.standard_normal((5, 3)))) for _ in range(100)]
    values = [tuple(getattr(m, f).tolist() for f in JOINT_FIELDS) for m in samples]
    best = {}
    for _ in range(repeats):
        for book in (True, False):
            law._book = book
            for entry in ("step", "step_floats"):
                key = (book, entry)
                best[key] = min(best.get(key, np.inf), window(law, entry, samples, values))
    law._book = True
    print(f"load average {os.getloadavg()[0]:.1f}; best of {repeats} windows of 100 steps, "
          f"us per step")
    print("| entry | book's path | block-product path | ratio |\n|---|---|---|---|")
    for entry in ("step", "step_floats"):
        print(f"| {entry} | {best[True, entry]:.1f} | {best[False, entry]:.1f} | "
              f"{best[False, entry] / best[True, entry]:.2f} |")


def simulated() -> dict:
    """One run of the artifact's last case: CPU seconds, q(t) and τ(t)."""
    from synth.build import kind_of, read_problem
    from synth.spec import load_spec
    from runtime.sim import run
    spec = load_spec(ROOT / "specs" / "ch4_neural.yaml")
    problem = read_problem(kind_of(spec), spec)
    _, scenario = problem.simulation.cases[-1]
    law = runtime.load(ARTIFACT)
    start = time.process_time()
    result = run(law, problem.simulation.plant, scenario)
    return {"cpu": time.process_time() - start, "q": np.asarray(result.q).tolist(),
            "tau": np.asarray(result.tau).tolist()}


def against_baseline(args) -> None:
    """The run in this tree and in ``args.baseline`` (module docstring)."""
    cpu, runs = {}, {}
    for _ in range(args.rounds):
        for label, tree in (("now", ROOT), ("baseline", args.baseline.resolve())):
            env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
            out = json.loads(subprocess.run([sys.executable, __file__, "--raw"], env=env,
                                            check=True, capture_output=True, text=True).stdout)
            cpu[label] = min(cpu.get(label, np.inf), out["cpu"])
            runs[label] = out
    q, q0 = np.array(runs["now"]["q"]), np.array(runs["baseline"]["q"])
    tau, tau0 = np.array(runs["now"]["tau"]), np.array(runs["baseline"]["tau"])
    print(f"load average {os.getloadavg()[0]:.1f}; best of {args.rounds} rounds")
    print(f"run CPU s: now {cpu['now']:.3f}, baseline {cpu['baseline']:.3f} "
          f"({cpu['baseline'] / cpu['now']:.2f}x)")
    print(f"largest |q - q_baseline| {np.abs(q - q0).max():.3g} rad, largest |tau - "
          f"tau_baseline| {np.abs(tau - tau0).max():.3g} N m (of |tau| <= {np.abs(tau0).max():.3g})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=60)
    ap.add_argument("--baseline", type=Path)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.raw:
        print(json.dumps(simulated()))
    elif args.baseline is not None:
        against_baseline(args)
    else:
        in_process(args.repeats)


if __name__ == "__main__":
    main()
