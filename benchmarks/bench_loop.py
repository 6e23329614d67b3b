"""One 5 s UARM run at 1 kHz (RK4, the Chapter 2 law): this tree against a baseline tree.

Times ``runtime.sim.run`` on the stored ``with_disturbance`` case of ``artifacts/ch2_hinf.h5``
in fresh processes, this tree and the baseline (e.g. ``git archive <commit> | tar -x -C DIR``)
alternately so that both see the same load, and reports per tree the median CPU and wall
seconds of the run (measured inside the child, imports and loading excluded), the same with
a law that costs nothing (a constant command: the loop and the plant alone), the µs per
call of the arm's float forward dynamics (``unchecked_forward_dynamics``, best of 5 windows of
20 000 calls), the cyclic collector's collections during the run with the law and their
seconds (``gc.callbacks``), and the largest difference of q, q̇ and τ between the two trees' runs.

With ``--instructions`` it instead counts, under valgrind's callgrind, the instructions of one
such run (after a 0.2 s warm-up run of the same case in the same process; the block between
two ``time.perf_counter`` calls, ``--dump-before=time_perf_counter``) in each tree: a figure
that does not depend on the machine's load, where the seconds move by 1.5× between processes.

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_loop.py --baseline DIR [--repeats 5]
        OPENBLAS_NUM_THREADS=1 python benchmarks/bench_loop.py --baseline DIR --instructions
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: Run in the child: time the case with the real law and with a constant command, save q, q̇, τ.
CHILD = """
import gc, json, sys, time
import numpy as np
import runtime
from runtime.laws.base import Command
from runtime.sim import run
from synth.show import stored_cases

art = runtime.read_artifact(sys.argv[1])
plant, cases = stored_cases(art)
scenario = dict(cases)["with_disturbance"]
law = runtime.controller_from_artifact(art)


class Constant:
    dt = law.dt

    def __init__(self):
        self.command = Command(np.zeros(plant.n))

    def reset(self):
        pass

    def step(self, t, m):
        return self.command


collections = []
gc.callbacks.append(lambda phase, info: collections.append((phase, time.perf_counter())))
figures = {}
for name, controller in (("law", law), ("constant", Constant())):
    c0, w0 = time.process_time(), time.perf_counter()
    result = run(controller, plant, scenario)
    figures[name] = (time.process_time() - c0, time.perf_counter() - w0)
    if name == "law":
        np.save(sys.argv[2], np.hstack([result.q, result.qd, result.tau]))
        stamps = [t for _, t in collections]
        figures["gc"] = (len(stamps) // 2, sum(stamps[1::2]) - sum(stamps[0::2]))
q, qd, tau = [0.1, -0.4, 0.7], [0.3, 0.2, -0.5], [0.01, -0.02, 0.03]
windows = []
for _ in range(5):
    c0 = time.process_time()
    for _ in range(20000):
        plant.unchecked_forward_dynamics(q, qd, tau)
    windows.append((time.process_time() - c0) / 20000 * 1e6)
figures["forward_us"] = min(windows)
print(json.dumps(figures))
"""


#: Run under callgrind: a short warm-up run, then one 5 s run between two perf_counter calls.
COUNTED = """
import dataclasses, sys, time
import runtime
import runtime.artifact
from runtime.sim import run
from synth.show import stored_cases

runtime.artifact.MAX_SECONDS = 1e6          # the read's time limit is not for valgrind's pace
art = runtime.read_artifact(sys.argv[1])
plant, cases = stored_cases(art)
scenario = dict(cases)["with_disturbance"]
law = runtime.controller_from_artifact(art)
run(law, plant, dataclasses.replace(scenario, duration=0.2, index_horizon=0.2))
time.perf_counter()
run(law, plant, scenario)
time.perf_counter()
"""


def instructions(tree: Path, artifact: Path) -> float:
    """Instructions of one 5 s run (:data:`COUNTED`) in ``tree``, under callgrind."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory() as out:
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}/cg",
                        "--dump-before=time_perf_counter", sys.executable, "-c", COUNTED,
                        str(artifact)], cwd=tree, env=env, check=True, capture_output=True)
        text = Path(out, "cg.2").read_text()
    return next(int(line.split()[1]) for line in text.splitlines()
                if line.startswith(("summary:", "totals:")))


def child(tree: Path, artifact: Path, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-c", CHILD, str(artifact), str(out)], cwd=tree, env=env,
                          check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--instructions", action="store_true",
                        help="count one run's instructions under callgrind instead")
    args = parser.parse_args()
    artifact = ROOT / "artifacts" / "ch2_hinf.h5"
    trees = {"now": ROOT, "baseline": args.baseline.resolve()}
    if args.instructions:
        now, base = (instructions(tree, artifact) for tree in trees.values())
        print("| one 5 s `ch2_hinf` run, callgrind | now | baseline | ratio |\n|---|---|---|---|")
        print(f"| instructions (M) | {now / 1e6:.1f} | {base / 1e6:.1f} | {base / now:.2f} |")
        print(f"| per sample of 5 001 (k) | {now / 5001e3:.1f} | {base / 5001e3:.1f} | {base / now:.2f} |")
        return
    figures = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for name, tree in trees.items():
                figures[name].append(child(tree, artifact, Path(tmp) / f"{name}.npy"))
        now, base = (np.load(Path(tmp) / f"{name}.npy") for name in trees)
    print(f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print("| figure (5 s simulated) | now | baseline | ratio |\n|---|---|---|---|")
    for law, label in (("law", "run, CPU s"), ("constant", "loop and plant only (constant command), CPU s")):
        for index, unit in ((0, label), (1, label.replace("CPU", "wall"))):
            a, b = (statistics.median(f[law][index] for f in figures[name]) for name in trees)
            print(f"| {unit} | {a:.3f} | {b:.3f} | {b / a:.2f} |")
    a, b = (statistics.median(f["forward_us"] for f in figures[name]) for name in trees)
    print(f"| forward dynamics, µs CPU per call | {a:.2f} | {b:.2f} | {b / a:.2f} |")
    for index, unit in ((0, "collections of the cyclic collector during the run"),
                        (1, "their time, wall s")):
        a, b = (statistics.median(f["gc"][index] for f in figures[name]) for name in trees)
        print(f"| {unit} | {a:.3g} | {b:.3g} | – |")
    print(f"max |[q, q̇, τ]_now − [q, q̇, τ]_baseline| = {np.abs(now - base).max():.1e}")


if __name__ == "__main__":
    main()
