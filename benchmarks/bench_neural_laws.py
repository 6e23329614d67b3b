"""Benchmark: the per-step cost of the neural-network laws of Chapters 5 and 9, and the share
of it that is the networks (features, ΞΘ, the projection and the Euler step of Θ).

For ``ch5_apa_neural`` (the phased law of Sect. 5.5.2, Eq. 5.29) and the Sect. 9.8 designs
``ch9_neural_arc_full`` / ``_passive`` (Eqs. 9.25-9.34): reads the spec's problem for its plant
and last case, loads the golden artifact's controller, runs the case once (cut to
``--duration`` s) recording every (t, measurement) the controller receives, then replays
those samples through ``controller.step`` from a reset (process CPU time, best of
``--repeats`` passes).  In one further pass the network part is timed by wrapping it
(``PhaseNeuralLaw.update`` minus its regressor product, resp. ``neural_terms`` with its
model-term products): the figure says how much a faster network could give.

Usage:  OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_neural_laws.py [NAME ...]
        [--repeats R] [--duration S]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import runtime
from runtime.sim import run
from synth.build import kind_of, read_problem
from synth.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("ch5_apa_neural", "ch9_neural_arc_full", "ch9_neural_arc_passive")


class Recorder:
    """A controller that passes every call to ``inner`` and keeps the samples of ``step``."""

    def __init__(self, inner):
        self.inner, self.dt, self.samples = inner, inner.dt, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self):
        self.samples.clear()
        self.inner.reset()

    def step(self, t, measurement):
        self.samples.append((t, measurement))
        return self.inner.step(t, measurement)


def replay(controller, samples) -> float:
    """Process CPU seconds per ``controller.step`` over ``samples`` from a reset."""
    controller.reset()
    start = time.process_time()
    for t, m in samples:
        controller.step(t, m)
    return (time.process_time() - start) / len(samples)


def timed(owner, name: str, clock: list):
    """Wrap ``owner.name`` so that its calls add their process time to ``clock[0]``."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        start = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            clock[0] += time.process_time() - start
    setattr(owner, name, wrapper)
    return original


def network_share(name: str, controller, samples) -> float:
    """Process CPU seconds per step spent in the network part (module docstring)."""
    clock = [0.0]
    if name.startswith("ch5"):
        from runtime.laws import underactuated_adaptive as module
        owner, attribute = module.PhaseNeuralLaw, "update"
    else:
        from runtime.laws import cooperative_neural as module
        owner, attribute = module, "neural_terms"
    original = timed(owner, attribute, clock)
    try:
        replay(controller, samples)
    finally:
        setattr(owner, attribute, original)
    return clock[0] / len(samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(NAMES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds recorded")
    args = ap.parse_args()
    print("| artifact | samples | us per step | of which the networks' part (us) |")
    print("|---|---|---|---|")
    for name in args.names:
        spec = load_spec(ROOT / "specs" / f"{name}.yaml")
        problem = read_problem(kind_of(spec), spec)
        _, scenario = problem.simulation.cases[-1]
        duration = min(args.duration, scenario.duration)
        scenario = dataclasses.replace(scenario, duration=duration, index_horizon=duration)
        recorder = Recorder(runtime.load(ROOT / "artifacts" / f"{name}.h5"))
        run(recorder, problem.simulation.plant, scenario)
        samples = list(recorder.samples)
        step = min(replay(recorder.inner, samples) for _ in range(args.repeats))
        part = network_share(name, recorder.inner, samples)
        print(f"| {name} | {len(samples)} | {step * 1e6:.1f} | {part * 1e6:.1f} |")


if __name__ == "__main__":
    main()
