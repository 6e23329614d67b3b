"""Benchmark: the per-step cost of the neural-network laws of Chapters 5 and 9, and the share
of it that is the networks (features, ΞΘ, the projection and the Euler step of Θ).

For ``ch5_apa_neural`` (the phased law of Sect. 5.5.2, Eq. 5.29) and the Sect. 9.8 designs
``ch9_neural_arc_full`` / ``_passive`` (Eqs. 9.25-9.34): reads the spec's problem for its plant
and last case, loads the golden artifact's controller, runs the case once (cut to
``--duration`` s) recording every (t, measurement) the controller receives, then replays
those samples through ``controller.step`` from a reset (process CPU time, best of
``--repeats`` passes).  In one further pass the network part is timed by wrapping it
(``PhaseNeuralLaw.update`` minus its regressor product, resp. ``neural_terms`` with its
model-term products): the figure says how much a faster network could give.  For
``ch5_apa_neural`` each phase's network part is also timed alone on one sample
(:func:`update_costs`).

With ``--baseline DIR`` (a tree exported from an earlier commit) the same is measured there,
in fresh processes alternating with this tree's for ``--rounds`` rounds (best of each), and
the commands of the two trees' replays are compared (largest difference relative to the
largest command).

Usage:  OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_neural_laws.py [NAME ...]
        [--repeats R] [--duration S] [--baseline DIR --rounds K]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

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


def update_costs(controller, windows: int = 30, calls: int = 300) -> dict:
    """For ``ch5_apa_neural``: process CPU µs per call of each phase's network part on one
    sample, ``PhaseNeuralLaw.update`` followed, in a tree where ``update`` returns the rate
    (before the float path), by the projected and clipped Euler step of Θ; best window."""
    from runtime.laws.adaptive import clip_to_ball, projection
    from runtime.laws.base import Measurement
    out = {}
    for phase, law in controller.bank.items():
        rng = np.random.default_rng(1)
        m = Measurement(*(0.3 * rng.standard_normal((5, 3))), configuration="APA")
        law.reset()
        _, q_d, qd_d, qdd_d, qd = law.sample(0.0, m)
        c, tr = law.controlled, law.transform
        q_err, qd_err = m.q[c] - q_d, qd[c] - qd_d
        s = tr.T11 @ q_err + tr.T12 @ qd_err
        x = {"q_err": q_err, "qd_err": qd_err, "q_d": q_d, "qd_d": qd_d, "qdd_d": qdd_d,
             "qd": qd}
        Y = law.regressor(m.q, qd, qd_d - tr.lam @ q_err, qdd_d - tr.lam @ qd_err)

        def part(law=law, m=m, x=x, Y=Y, s=s):
            tau, rate = law.update(m, x, Y, s)
            if not hasattr(law, "stepped"):
                clip_to_ball(law.estimate + law.dt * projection(law.estimate, rate, law.M_theta,
                                                                law.delta),
                             law.M_theta + law.delta)
        best = np.inf
        for _ in range(windows):
            start = time.process_time()
            for _ in range(calls):
                part()
            best = min(best, (time.process_time() - start) / calls)
        out[phase] = best * 1e6
    return out


def measure(name: str, repeats: int, duration: float) -> dict:
    """µs per step, µs of it in the network part, and the commands of one replay."""
    spec = load_spec(ROOT / "specs" / f"{name}.yaml")
    problem = read_problem(kind_of(spec), spec)
    _, scenario = problem.simulation.cases[-1]
    duration = min(duration, scenario.duration)
    scenario = dataclasses.replace(scenario, duration=duration, index_horizon=duration)
    recorder = Recorder(runtime.load(ROOT / "artifacts" / f"{name}.h5"))
    run(recorder, problem.simulation.plant, scenario)
    samples, law = list(recorder.samples), recorder.inner
    step = min(replay(law, samples) for _ in range(repeats))
    part = network_share(name, law, samples)
    law.reset()
    commands = [np.asarray(law.step(t, m).u).tolist() for t, m in samples]
    updates = update_costs(law) if name.startswith("ch5") else {}
    return {"samples": len(samples), "step": step * 1e6, "part": part * 1e6, "u": commands,
            **{f"update {phase}": us for phase, us in updates.items()}}


def against_baseline(args) -> None:
    """This tree against ``args.baseline`` in alternating fresh processes (module docstring)."""
    best, commands = {}, {}
    for _ in range(args.rounds):
        for label, tree in (("now", ROOT), ("baseline", args.baseline.resolve())):
            env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
            raw = subprocess.run([sys.executable, __file__, "--raw", "--repeats",
                                  str(args.repeats), "--duration", str(args.duration),
                                  *args.names], env=env, check=True, capture_output=True,
                                 text=True).stdout
            for name, out in json.loads(raw).items():
                for key in ("step", "part", *(k for k in out if k.startswith("update"))):
                    best[label, name, key] = min(best.get((label, name, key), np.inf), out[key])
                commands[label, name] = np.array(out["u"])
    print(f"load average {os.getloadavg()[0]:.1f}; best of {args.rounds} rounds, us per step")
    print("| artifact | step now | baseline | baseline / now | networks now | baseline | "
          "commands, largest relative difference |\n|---|---|---|---|---|---|---|")
    for name in args.names:
        now, base = commands["now", name], commands["baseline", name]
        difference = np.abs(now - base).max() / np.abs(base).max()
        print(f"| {name} | {best['now', name, 'step']:.1f} | {best['baseline', name, 'step']:.1f}"
              f" | {best['baseline', name, 'step'] / best['now', name, 'step']:.2f} | "
              f"{best['now', name, 'part']:.1f} | {best['baseline', name, 'part']:.1f} | "
              f"{difference:.1e} |")
    for (label, name, key), us in sorted(best.items()):
        if key.startswith("update") and label == "now":
            base = best["baseline", name, key]
            print(f"{name}, {key} and the step of its estimate, one sample, best window: now "
                  f"{us:.1f} us, baseline {base:.1f} us ({base / us:.2f}x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(NAMES))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds recorded")
    ap.add_argument("--baseline", type=Path, help="tree of an earlier commit to compare with")
    ap.add_argument("--rounds", type=int, default=2, help="alternations with --baseline")
    ap.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.raw:
        print(json.dumps({name: measure(name, args.repeats, args.duration)
                          for name in args.names}))
        return
    if args.baseline is not None:
        against_baseline(args)
        return
    print("| artifact | samples | us per step | of which the networks' part (us) |")
    print("|---|---|---|---|")
    for name in args.names:
        out = measure(name, args.repeats, args.duration)
        print(f"| {name} | {out['samples']} | {out['step']:.1f} | {out['part']:.1f} |")
        for key in (k for k in out if k.startswith("update")):
            print(f"{name}, {key} and the step of its estimate: {out[key]:.1f} us")


if __name__ == "__main__":
    main()
