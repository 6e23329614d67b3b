"""Why the back-off stage of the Sect. 3.5.3 design moves with the interior point's path.

Stage 2 of ``lpv_state_feedback`` maximizes t subject to X(ρ_k) ⪰ (t + ε) I and
γ ≤ backoff·γ_opt.  This script captures both stages' problems of ``specs/ch3_lpv_sf.yaml``
(L points per axis) as ``lmi_core`` hands them to ``sdp.minimize`` and measures:

1. the optimal face: for random unit directions r in the X coordinates, max and min rᵀv over
   the points whose t is within a relative δ of the optimum t* (Clarabel, gap and
   feasibility tolerances 1e-10); a unique optimum has a width shrinking to 0 with δ (like
   √δ at a well-conditioned one), a flat face keeps a width as δ → 0;
2. the path: the same stage-2 problem solved with ``sdp.STEP_FRACTION`` 0.95 (the method's),
   0.9 and 0.98, i.e. three paths to the same tolerance: how far their X coordinates and
   t are apart (relative);
3. the same with a trace term added to the cost (−t + w·mean_k tr X(ρ_k)/n, the weight
   times the mean eigenvalue), the tie-breaker of ``synth.solvers.mjls_of.stage2_cost``;
4. the sensitivity of stage 2's point to stage 1's γ_opt (the bound h ≥ h_opt/backoff²
   raised by a relative 1e-9 … 1e-6).

Usage:  python benchmarks/lpv_sf_stage2_face.py [--L 5]   (about a minute at L = 5)
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))


def capture(L: int):
    """The two stages' (groups, eps, nv, cost, bounds, tolerances) and the assembly."""
    from bench_lpv import spec_problem

    import synth.solvers.lmi_core as lmi_core
    from synth.solvers import sdp
    from synth.solvers.lpv_sf import lpv_state_feedback, sf_lmis
    calls = []

    def record(groups, eps, nv, cost, bounds, rescale=None, **tol):
        calls.append((groups, eps, nv, cost, bounds, tol))
        return sdp.minimize(groups, eps, nv, cost, bounds, rescale=rescale, **tol)

    problem = spec_problem(L)
    lmi_core.minimize = record
    try:
        lpv_state_feedback(problem.lpv, backoff=problem.options.backoff)
    finally:
        lmi_core.minimize = sdp.minimize
    return calls, sf_lmis(problem.lpv)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=5)
    args = ap.parse_args()
    import cvxpy as cp

    from synth.solvers import sdp
    from synth.solvers.lmi_core import cvx_problem
    calls, asm = capture(args.L)
    groups, eps, nv, cost, bounds, tol = calls[1]
    ix, it, ih = asm.ix, asm.it, asm.ih
    ref = sdp.minimize(groups, eps, nv, cost, bounds, **tol)
    t_opt, x = ref.v[it], ref.v[ix]
    print(f"stage 2: t* = {t_opt:.10g}, {ref.iterations} iterations")

    print("\n1. width of the near-optimal set along random directions (Clarabel), / |x|")
    rng = np.random.default_rng(0)
    for trial in range(2):
        r = np.zeros(nv)
        r[ix] = rng.standard_normal(x.size)
        r /= np.linalg.norm(r)
        for delta in (1e-4, 1e-5, 1e-6):
            values = []
            for sign in (1.0, -1.0):
                prob, v = cvx_problem(groups, eps, nv, sign * r,
                                      list(bounds) + [(it, t_opt * (1 - delta), None)])
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    prob.solve(solver=cp.CLARABEL, tol_gap_rel=1e-10, tol_gap_abs=1e-12,
                               tol_feas=1e-10, chordal_decomposition_enable=False)
                values.append(float(r @ v.value))
            width = (values[1] - values[0]) / np.linalg.norm(x)
            print(f"   direction {trial}, δ = {delta:.0e}: width {width:.3f} ({prob.status})")

    n = asm.basis.shape[1]
    trace = np.zeros(nv)
    trace[ix] = np.kron(asm.phi.mean(axis=0), np.trace(asm.basis, axis1=1, axis2=2)) / n
    print("\n2./3. three paths (STEP_FRACTION 0.95, 0.9, 0.98), cost −t + w·mean tr X / n")
    saved = sdp.STEP_FRACTION
    try:
        for w in (0.0, 1e-5, 1e-4, 1e-3):
            runs = []
            for fraction in (0.95, 0.9, 0.98):
                sdp.STEP_FRACTION = fraction
                runs.append(sdp.minimize(groups, eps, nv, cost + w * trace, bounds, **tol))
            base = runs[0].v
            spread = (max(np.max(np.abs(r.v[ix] - base[ix])) for r in runs)
                      / np.max(np.abs(base[ix])))
            t_spread = max(abs(r.v[it] - base[it]) for r in runs) / base[it]
            print(f"   w = {w:.0e}: iterations {[r.iterations for r in runs]},"
                  f" X spread {spread:.1e}, t spread {t_spread:.1e},"
                  f" t / t*(w = 0) − 1 = {base[it] / t_opt - 1:.1e}")
    finally:
        sdp.STEP_FRACTION = saved

    print("\n4. stage 2's point when stage 1's h_opt moves by a relative ρ")
    for rho in (1e-9, 1e-8, 1e-7, 1e-6):
        moved = [(i, lo * (1 + rho) if i == ih else lo, hi) for i, lo, hi in bounds]
        r = sdp.minimize(groups, eps, nv, cost, moved, **tol)
        print(f"   ρ = {rho:.0e}: X moves {np.max(np.abs(r.v[ix] - x)) / np.max(np.abs(x)):.1e},"
              f" t {r.v[it] / t_opt - 1:.1e}")


if __name__ == "__main__":
    main()
