"""Benchmark: one control step of the online output-feedback LPV law (3.35), Sect. 3.4.2.

Times ``LPVOutputFeedbackLaw.step`` — A(ρ), the bases, the controller rebuilt by
(3.39)–(3.42) and the bilinear update — on a stored artifact (default: the golden
``artifacts/ch3_lpv_of.h5``, the UARM with n = 6 states), against the same law evaluating
its matrices by the stacked :func:`runtime.lpv_formulas.of_controller_at` at one point (the
evaluation before the constant terms were split off), both in this process, interleaved in
short windows of process CPU time, best window of each (the machine is shared).  Also prints
the largest relative difference of the two laws' matrices over the measurements used.

Usage:  OPENBLAS_NUM_THREADS=1 python benchmarks/bench_lpv_law.py [ARTIFACT ...]
        [--steps N] [--repeats R]

Measured on the 2-core machine (one BLAS thread, other jobs running on both cores, so the
absolute figures move with their load while the ratio stays near 4): ch3_lpv_of 0.21-0.36 ms
per step against 0.95-1.41 ms stacked, ratio 3.7-5.0 over ten runs; lpv_wu96 0.16-0.30 ms
against 3.3-6.5 ms (ratio 21-23: the stacked path evaluates all 64 entries of A as
expressions).  What remains of a ch3_lpv_of step is mostly ``Expr.evaluate`` of the four
non-constant ψ_i and ∂ψ_i/∂ρ_j (about 85 us) and the robot model (M0, C0 for A(ρ) and again
for the torque, about 90 us); the controller formulas take about 55 us, the bilinear update 18.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import runtime
from runtime.laws.base import Measurement
from runtime.lpv_formulas import LPVController, of_controller_at
from runtime.lpv_plant import QuasiLPVPlant

ROOT = Path(__file__).resolve().parents[1]


def stacked_matrices(law):
    """``law.matrices`` as evaluated by the stacked formulas at one point."""
    def matrices(rho, rho_dot) -> LPVController:
        rho, rho_dot = np.atleast_2d(rho), np.atleast_2d(rho_dot)
        psi, dpsi = law.basis_y(rho)
        K = of_controller_at(law.plant(rho), law.basis_x.values(rho), psi, dpsi, rho_dot,
                             law.X, law.Y, *law.scalings, law.gamma, law.hat)
        return LPVController(K.AK[0], K.BK[0], K.CK[0], K.DK[0])
    return matrices


def measurements(law, count: int, seed: int = 0) -> list[Measurement]:
    """Measurements around the design point: joint errors of a few degrees, ρ and ρ̇ for
    explicit-expression plants."""
    rng = np.random.default_rng(seed)
    if isinstance(law.plant, QuasiLPVPlant):
        n = law.plant.robot.n
        return [Measurement(q=0.1 * rng.standard_normal(n), qd=0.5 * rng.standard_normal(n),
                            q_ref=np.zeros(n), qd_ref=np.zeros(n), qdd_ref=np.zeros(n))
                for _ in range(count)]
    ny = law.plant(np.zeros((1, law.m)))["C2"].shape[1]
    zero = np.zeros(0)
    return [Measurement(q=rng.standard_normal(ny), qd=zero, q_ref=zero, qd_ref=zero, qdd_ref=zero,
                        rho=0.3 * rng.standard_normal(law.m), rho_dot=rng.standard_normal(law.m))
            for _ in range(count)]


def per_step(law, samples) -> float:
    """Process CPU seconds per step over ``samples`` from a reset law."""
    law.reset()
    t0 = time.process_time()
    for m in samples:
        law.step(0.0, m)
    return (time.process_time() - t0) / len(samples)


def max_relative_difference(fast, stacked, samples) -> float:
    worst = 0.0
    for m in samples:
        if isinstance(fast.plant, QuasiLPVPlant):
            idx = list(fast.plant.rho_states)
            args = ((m.q - m.q_ref)[idx], (m.qd - m.qd_ref)[idx])
        else:
            args = (m.rho, m.rho_dot)
        a, b = fast.matrices(*args), stacked.matrices(*args)
        for name in ("AK", "BK", "CK", "DK"):
            x, y = getattr(a, name), getattr(b, name)
            worst = max(worst, float(np.abs(x - y).max() / max(np.abs(y).max(), 1e-300)))
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("artifacts", nargs="*", default=[str(ROOT / "artifacts" / "ch3_lpv_of.h5")])
    ap.add_argument("--steps", type=int, default=100, help="steps per timed window")
    ap.add_argument("--repeats", type=int, default=60, help="windows per law")
    args = ap.parse_args()
    print("artifact            | step us: split  stacked | ratio | max rel. diff of A_K..D_K")
    for path in args.artifacts:
        fast, stacked = runtime.load(path), runtime.load(path)
        stacked.matrices = stacked_matrices(stacked)
        samples = measurements(fast, args.steps)
        f = s = np.inf
        for _ in range(args.repeats):                    # interleaved: same machine load
            f = min(f, per_step(fast, samples) * 1e6)
            s = min(s, per_step(stacked, samples) * 1e6)
        print(f"{Path(path).stem:19s} | {f:13.0f} {s:8.0f} | {s / f:5.2f} |"
              f" {max_relative_difference(fast, stacked, samples[:50]):.1e}")


if __name__ == "__main__":
    main()
