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
a second valgrind run, and both are printed side by side.  With ``--pieces NAME`` it instead counts
the parts of one ``ch3_lpv_of``, ``ch4_neural`` or ``ch2_hinf`` step (:func:`pieces`,
:func:`neural_pieces`, :func:`ch2_pieces`): where the floor of the step lies in numpy and Python;
``--pieces guard`` the guard's check of a ``Measurement`` alone (:func:`guard_pieces`).

Usage:  python benchmarks/count_law_instructions.py [NAME ...] [--steps N] [--baseline DIR]
        python benchmarks/count_law_instructions.py --pieces {ch3_lpv_of,ch4_neural,ch2_hinf,guard} [--steps N]
"""

from __future__ import annotations

import argparse
import math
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


def neural_pieces() -> dict:
    """The parts of one ``ch4_neural`` step on the float path, on one sample, with Θ on the
    boundary of the region (the projection and the clip act)."""
    import itertools
    import math

    import numpy as np

    import runtime
    law = runtime.load(ROOT / "artifacts" / "ch4_neural.h5", allow_unverified=True)
    rng = np.random.default_rng(0)
    values = tuple((0.04 * rng.standard_normal(3)).tolist() for _ in range(5))
    theta = rng.standard_normal(law.theta0.size)
    theta *= math.sqrt((law.M_theta + law.delta) / theta.dot(theta))
    law.commit(theta.tolist() if law._written else theta)
    weights = law._weights
    z = np.ones(law._block.shape[1])
    times = itertools.count(1)

    def step_floats(book: bool):
        law._book = book
        law.step_floats(next(times) * law.dt, values)
        law.commit(weights)                        # Θ put back: it stays on the boundary

    def advance_floats(book: bool):
        law._book = book
        law.advance_floats(0.0, values)

    return {
        "empty function call": lambda: None,
        "step_floats, book's path (_advance_book)": lambda: step_floats(True),
        "step_floats, block-product path (_advance21)": lambda: step_floats(False),
        "advance_floats, book's path": lambda: advance_floats(True),
        "advance_floats, block-product path": lambda: advance_floats(False),
        "_advance_book (no numpy call)": lambda: law._advance_book(values, weights),
        "_advance21 (the 21 weights on floats, one block product)":
            lambda: law._advance21(values, weights),
        "_terms (the numpy path: torque, dt Φ, ΘᵀdtΦ)": lambda: law._terms(values, theta),
        "torque kernel": lambda: law.nominal.unchecked_torque(*values[:4]),
        "numpy: block product (57 x 22)": lambda: law._block.dot(z),
        "numpy: tanh of 21": lambda: np.tanh(theta),
        "numpy: product of two 21-vectors": lambda: theta * theta,
        "numpy: dot of two 21-vectors": lambda: theta.dot(theta),
    }


def ch2_pieces() -> dict:
    """The parts of one ``ch2_hinf`` step on the loop's float path (``output_floats``, the
    entry ``runtime.sim.run`` takes), on one sample from the outer loop's zero state."""
    import itertools

    import numpy as np

    import runtime
    law = runtime.load(ROOT / "artifacts" / "ch2_hinf.h5", allow_unverified=True)
    rng = np.random.default_rng(0)
    values = tuple((0.04 * rng.standard_normal(3)).tolist() for _ in range(5))
    q, qd, _, _, qdd_ref = values
    x = np.ones(law._folded.shape[1])
    state = x.tolist()
    times = itertools.count(1)

    def output_floats():
        law.reset()                    # the outer loop's state back to 0 (cheap, counted)
        return law.output_floats(next(times) * law.dt, values)

    def output_finite_floats():
        law.reset()
        return law.output_finite_floats(next(times) * law.dt, values)

    return {
        "empty function call": lambda: None,
        "reset (counted in the three entries below)": law.reset,
        "output_floats after a reset": output_floats,
        "output_finite_floats after a reset (the event-free loop's entry)": output_finite_floats,
        "advance_floats after a reset": lambda: (law.reset(), law.advance_floats(0.0, values)),
        "inverse dynamics (unchecked_inverse_dynamics)":
            lambda: law.robot.unchecked_inverse_dynamics(q, qd, qdd_ref),
        "inverse dynamics on nine floats (unchecked_inverse_scalars)":
            lambda: law.robot.unchecked_inverse_scalars(*q, *qd, *qdd_ref),
        "numpy: np.array of 18 floats": lambda: np.array(state),
        "numpy: 15 x 18 product": lambda: law._folded.dot(x),
        "numpy: tolist of 15": lambda: x[:15].tolist(),
        "finiteness of the 15 input floats (sum, isfinite)":
            lambda: math.isfinite(sum(itertools.chain.from_iterable(values))),
    }


def pieces() -> dict:
    """The parts of one ``ch3_lpv_of`` step on the float path, each a callable on one sample
    inside the box, with the cost of calling an empty function and of a few bare numpy calls
    of the sizes the step uses next to them."""
    import itertools

    import numpy as np

    import runtime
    import runtime.artifact
    from runtime.lpv_formulas import solve_vector
    runtime.artifact.MAX_SECONDS = 1e6        # the read's time limit is not for valgrind's pace
    law = runtime.load(ROOT / "artifacts" / "ch3_lpv_of.h5", allow_unverified=True)
    rng = np.random.default_rng(0)
    values = tuple((0.04 * rng.standard_normal(3)).tolist() for _ in range(5))
    q, qd, q_ref, qd_ref, qdd_ref = values
    rho = law._rho_of([a - b for a, b in zip(q, q_ref)])
    rate = law._rho_of([a - b for a, b in zip(qd, qd_ref)])
    y, x = [b - a for a, b in zip(q, q_ref)], (0.01 * rng.standard_normal(6)).tolist()
    law.x_k = x
    w = law._weights_point(rho)
    wy = [1.0, *w[:2]]
    alpha = law._alpha(rho)
    system = law.system
    rates = [0.1] * (system.coeffs.shape[1] - len(wy) ** 2)
    weights = [a * b for a in wy for b in wy] + rates
    M12, v12 = np.eye(12) + 0.1 * rng.standard_normal((12, 12)), np.ones(12)
    M21 = np.eye(21) + 0.1 * rng.standard_normal((21, 21))
    M6, b21, v6 = M21[:6, :6].copy(), rng.standard_normal(21).tolist(), np.ones(6)
    out12, alpha1 = np.empty(12), [1.0, *alpha]
    times = itertools.count(1)
    t_of = lambda: next(times) * law.dt   # noqa: E731
    return {
        "empty function call": lambda: None,
        "step_floats": lambda: law.step_floats(t_of(), values),
        "advance_floats": lambda: law.advance_floats(0.0, values),
        "_solved (weights, alpha, system.solve)": lambda: law._solved(y, rho, rate),
        "system.solve (two products, W [y; x], gesv 12, output product)":
            lambda: system.solve(weights, alpha, x, y),
        "gesv 21 (solve_vector, list)": lambda: solve_vector(M21, b21),
        "gesv 12 (solve_vector, array, out=)": lambda: solve_vector(M12, v12, out=out12),
        "gesv 6 (solve_vector)": lambda: solve_vector(M6, v6),
        "weights point (psi, grad psi)": lambda: law._weights_point(rho),
        "alpha (-M0^-1 C0, quasi_lpv_block3)": lambda: law._alpha(rho),
        "the weights (triples, rates)":
            lambda: [a * p for a in wy for p in wy] + [g * r for g, r in zip(w[2:], rate)],
        "region.contains": lambda: law.region.contains(rho, rate),
        "torque kernel": lambda: law.plant.robot.unchecked_torque(q, qd, qd_ref, qdd_ref),
        "numpy: buffer = [1, alpha, weights, y, x]": lambda: system._buf.__setitem__(
            system._inputs, [*alpha1, *weights, *y, *x]),
        "numpy: [1, alpha] x alpha_coeffs, out=":
            lambda: np.dot(system._alpha1, system.alpha_coeffs, out=system._alpha_out),
        "numpy: coeffs x weights, out=": lambda: np.dot(system.coeffs, system._omega, out=system._R),
        "numpy: W [y; x], out=": lambda: np.dot(system._W, system._yx, out=system._w),
        "numpy: O [x, s, v, D_K y], tolist": lambda: system._O.dot(system._out).tolist(),
        "numpy: 6 x 6 matrix times vector": lambda: M6.dot(v6),
        "numpy: tolist of 9": lambda: M6[0].tolist(),
    }


def guard_pieces() -> dict:
    """The guard's check of a float64 ``Measurement`` (``GuardedLaw._checked``, what ``step``
    does before the law's arithmetic and ``step_floats`` does not): the five joint fields of
    ``ch4_neural`` (written out) and the three fields of ``lpv_wu96`` (the general loop)."""
    import numpy as np

    import runtime
    from runtime.laws.base import Measurement
    neural = runtime.load(ROOT / "artifacts" / "ch4_neural.h5", allow_unverified=True)
    wu96 = runtime.load(ROOT / "artifacts" / "lpv_wu96.h5", allow_unverified=True)
    joint = Measurement(*(0.04 * np.random.default_rng(0).standard_normal((5, 3))))
    zero = np.zeros(2)
    general = Measurement(zero, zero, zero, zero, zero, rho=np.array([0.3]),
                          rho_dot=np.array([-0.2]), y=np.array([0.01, -0.02]))
    return {
        "empty function call": lambda: None,
        "_checked, the five joint fields (ch4_neural)": lambda: neural._checked(joint),
        "_checked, y, rho, rho_dot (lpv_wu96, the general loop)": lambda: wu96._checked(general),
    }


def child_pieces(name: str, steps: int) -> None:
    """The timed blocks of :func:`pieces` or :func:`neural_pieces` (run under valgrind)."""
    import runtime.artifact
    runtime.artifact.MAX_SECONDS = 1e6        # the read's time limit is not for valgrind's pace
    table = {"ch4_neural": neural_pieces, "ch2_hinf": ch2_pieces,
             "guard": guard_pieces}.get(name, pieces)()
    for name, call in table.items():
        for _ in range(20):
            call()
        time.perf_counter()
        for _ in range(steps):
            call()
        time.perf_counter()
        print(name, flush=True)


def counts(tree: Path, names: list[str], steps: int, extra=()) -> dict[tuple[str, ...], float]:
    """Instructions per step of every (artifact, entry) block, this script run in ``tree``
    (``extra`` arguments for the child, e.g. ``--pieces``: the blocks are then those)."""
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}/cg",
             "--dump-before=time_perf_counter", sys.executable, __file__, "--child",
             "--steps", str(steps), *extra, *names], cwd=tree, env=env, capture_output=True,
            text=True)
        if run.returncode:
            raise SystemExit(f"valgrind run in {tree} failed:\n{run.stderr[-2000:]}")
        blocks = [tuple(line.split(" ", 1)) for line in run.stdout.splitlines()]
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
    ap.add_argument("--pieces", choices=("ch3_lpv_of", "ch4_neural", "ch2_hinf", "guard"),
                    help="count the parts of one step of this law instead")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child_pieces(args.pieces, args.steps) if args.pieces else child(args.names, args.steps)
        return
    if args.pieces:
        print(f"instructions per call (callgrind, {args.steps} calls per block)")
        print(f"| part of a {args.pieces} step | k instructions |\n|---|---|")
        for block, value in counts(ROOT, [], args.steps, ["--pieces", args.pieces]).items():
            print(f"| {' '.join(block)} | {value / 1e3:.1f} |")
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
