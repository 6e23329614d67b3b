"""Time the coupled Riccati equations of Sect. 6.4.1 for N = 24, 48, 129 Markov states.

Random mean-square-stabilizable systems of the Chapter 6 size (n = 6 states, m = 3 inputs,
each mode open-loop unstable, each row of P with 5 nonzero entries) are solved by

- the vectorized value iteration of :func:`synth.solvers.mjls.h2_riccati` (one Schur
  elimination per step, :mod:`synth.solvers.mjls_kernel`, from ``SCHUR_MIN_MODES`` Markov
  states on; the batched solve below that),
- the previous vectorized value iteration (batched ``numpy.linalg.solve`` of the m×m
  systems through :func:`synth.solvers.mjls.h2_update`, kept here as the baseline),
- the same iteration written as a plain Python loop over the modes,
- the LMI formulation of the same problem (max Σ tr X_i subject to the coupled Riccati
  LMIs, on :mod:`synth.solvers.lmi_core`, N ≤ 48 by default: it takes minutes at 129),

and the H∞ γ search of Sect. 6.4.2 (:func:`synth.solvers.mjls.hinf_design`, ``--hinf``) on
the same systems with a disturbance input (r = 2), N = 2, 24, 48, 129, to rtol 1e-4 and
1e-6, by the recursion of H2 Riccatis (:mod:`synth.solvers.mjls_recursive`, the default:
direct coupled Lyapunov solves up to ``DIRECT_LIMIT`` unknowns, GMRES above), by the same
recursion with the other Lyapunov solve forced (``*``: the LU up to ``--lu-max`` unknowns,
GMRES from 200), and by
the value iteration (``method="value"``), with the γ found by each, the γ tried, the steps
at the final γ and the residual of the game equations there; before it, one coupled Lyapunov
solve of each size by LU and by GMRES on two loops, the H2-optimal one and the worst-case
loop of condition 3 at the γ found (r_σ near 1: the hardest loop Kleinman meets);

and the ratios are printed from times measured in the same run: wall-clock and CPU time of
this process (``time.process_time``; on a shared machine the wall time mostly measures the
other jobs).  Every residual of the coupled equations is reported.  Run: ``PYTHONPATH=. python benchmarks/bench_mjls.py``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from synth.solvers import mjls as core
from synth.solvers import mjls_recursive as rec
from synth.solvers.lmi_core import LMIStack, from_coords, lmi_groups, sandwich, solve_two_stage, sym_basis


def random_system(rng, N, n=6, m=3, support=5):
    A = rng.standard_normal((N, n, n))
    A *= (rng.uniform(1.02, 1.2, N) / np.max(np.abs(np.linalg.eigvals(A)), axis=1))[:, None, None]
    B = rng.standard_normal((N, n, m))
    P = np.zeros((N, N))
    for i in range(N):
        cols = rng.choice(N, size=support, replace=False)
        P[i, cols] = rng.uniform(0.1, 1.0, support)
        P[i, i] += 2.0
    P /= P.sum(axis=1, keepdims=True)
    return A, B, np.tile(np.eye(n), (N, 1, 1)), np.tile(np.eye(m), (N, 1, 1)), P


def loop_riccati(A, B, Q, R, P, tol=core.TOL, max_iter=core.MAX_ITER):
    """The value iteration of h2_riccati with a Python loop over the modes."""
    N = A.shape[0]
    X = [np.zeros_like(A[0]) for _ in range(N)]
    for _ in range(max_iter):
        new, change, top = [], 0.0, 1.0
        for i in range(N):
            E = sum(P[i, j] * X[j] for j in range(N) if P[i, j] != 0.0)
            G = B[i].T @ E @ A[i]
            F = -np.linalg.solve(B[i].T @ E @ B[i] + R[i], G)
            Xi = A[i].T @ E @ A[i] + Q[i] + G.T @ F
            Xi = 0.5 * (Xi + Xi.T)
            change, top = max(change, np.max(np.abs(Xi - X[i]))), max(top, np.max(np.abs(Xi)))
            new.append(Xi)
        if change / top <= tol:
            return np.array(X)
        X = new
    raise RuntimeError("no convergence")


def solve_riccati(A, B, Q, R, P, tol=core.TOL, max_iter=core.MAX_ITER):
    """The previous h2_riccati: X ← h2_update(X) from 0, the same stopping rule."""
    L = np.zeros(B.shape)
    X = np.zeros_like(A)
    for _ in range(max_iter):
        Xn, _ = core.h2_update(A, B, Q, R, L, P, X)
        if np.max(np.abs(Xn - X)) / max(1.0, float(np.max(np.abs(Xn)))) <= tol:
            return X
        X = Xn
    raise RuntimeError("no convergence")


def lmi_riccati(A, B, Q, R, P):
    """max Σ tr X_i s.t. [[AᵀE_i(X)A + Q − X_i, AᵀE_i(X)B], [·, BᵀE_i(X)B + R]] ⪰ 0."""
    N, n, m = A.shape[0], A.shape[1], B.shape[2]
    E = sym_basis(n)
    nv = N * E.shape[0]
    xs = slice(0, nv)
    st = LMIStack((N,), (n, m), nv)
    At, Bt = np.swapaxes(A, 1, 2), np.swapaxes(B, 1, 2)
    st.add(0, 0, -0.5 * sandwich(At, E, A, P), xs)
    st.add(0, 0, 0.5 * sandwich(None, E, None, np.eye(N)), xs)
    st.add(0, 0, -0.5 * Q)
    st.add(1, 0, -sandwich(Bt, E, A, P), xs)
    st.add(1, 1, -0.5 * sandwich(Bt, E, B, P), xs)
    st.add(1, 1, -0.5 * R)
    cost = -np.tile(np.trace(E, axis1=1, axis2=2), N)
    res = solve_two_stage(lmi_groups([st]), nv, cost1=cost, bounds1=[], margin=1e-12,
                          what="coupled Riccati LMIs")
    return from_coords(res.v, E, N)


def residual(A, B, Q, R, P, X):
    Xn, _ = core.h2_update(A, B, Q, R, np.zeros(B.shape), P, X)
    return float(np.max(np.abs(Xn - X))) / max(1.0, float(np.max(np.abs(X))))


def best_of(fn, repeat):
    """(best wall s, best CPU s, last result) over ``repeat`` calls."""
    wall, cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = min(wall, time.perf_counter() - w0), min(cpu, time.process_time() - c0)
    return wall, cpu, out


def lyapunov_solves(A, B, W, Q, R, P, gamma) -> None:
    """One coupled Lyapunov solve Y = ℒ(Y) + C by LU and by GMRES on the H2 loop and on the
    worst-case loop at ``gamma``: CPU s, GMRES operator products, relative difference."""
    N, n = A.shape[0], A.shape[1]
    h2 = core.h2_riccati(A, B, Q, R, P)
    game = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    loops = {"H2": A + B @ h2.F, "worst": A + B @ game.F + W @ game.K_w}
    C = np.tile(np.eye(n), (N, 1, 1))
    for name, Acl in loops.items():
        radius = core.ms_spectral_radius(Acl, P).value

        def by_gmres():
            op = rec.IterativeLyapunov.build(Acl, P)
            return op, op.solve(C, atol=1e-13 * np.linalg.norm(C))

        _, c_it, (op, Y) = best_of(by_gmres, 1)
        _, c_lu, Y_lu = best_of(lambda: rec.CoupledLyapunov.factor(Acl, P).solve(C), 1)
        res = float(np.max(np.abs(Y - rec.lyapunov_map(Acl, P, Y) - C))) / float(np.max(np.abs(Y)))
        gap = float(np.max(np.abs(Y - Y_lu))) / float(np.max(np.abs(Y_lu)))
        print(f"  Lyapunov N={N:3d} ({N * n * (n + 1) // 2} unknowns) {name:>5} loop r_sigma "
              f"{radius:.4f}: LU {c_lu:.4f} s, GMRES {c_it:.4f} s ({op.matvecs[0]} products, "
              f"residual {res:.1e}), |Y-Y_lu|/|Y_lu| {gap:.1e}", flush=True)


def hinf_search(args, rng) -> None:
    """Time the γ search by each method for each N and rtol (one run each, CPU and wall)."""
    systems = {}
    for N in args.hinf_sizes:
        A, B, Q, R, P = random_system(rng, N, support=min(5, N))
        systems[N] = (A, B, 0.3 * rng.standard_normal((N, A.shape[1], 2)), Q, R, P)
    print(f"{'N':>4} {'rtol':>6} {'method':>21} {'gamma':>14} {'tried':>5} {'steps':>6} "
          f"{'residual':>9} {'wall s':>8} {'cpu s':>8} {'/rec. cpu':>10}")
    for N, (A, B, W, Q, R, P) in systems.items():
        n = A.shape[1]
        size = N * n * (n + 1) // 2
        forced = None                             # DIRECT_LIMIT that flips the Lyapunov solve
        if rec.lyapunov_solve_kind(N, n) == "iterative" and size <= args.lu_max:
            forced = size                         # the LU where it fits
        elif rec.lyapunov_solve_kind(N, n) == "direct" and size >= 200:
            forced = 0                            # GMRES (tiny problems: LU only)
        runs = ["recursive"] + (["recursive-forced"] if forced is not None else []) + ["value"]
        for rtol in args.hinf_rtols:
            cpu = {}
            for run in runs:
                if run == "value" and N > args.value_max:
                    continue
                limit = rec.DIRECT_LIMIT
                if run == "recursive-forced":
                    rec.DIRECT_LIMIT = forced
                try:
                    wall, c, found = best_of(lambda: core.hinf_design(
                        A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=rtol,
                        method="value" if run == "value" else "recursive"), 1)
                finally:
                    rec.DIRECT_LIMIT = limit
                cpu[run] = c
                if run == "recursive":
                    gamma = found.gamma
                assert found.conditions.hold
                label = found.solution.method + ("*" if run == "recursive-forced" else "")
                ratio = f"{c / cpu['recursive']:10.2f}" if run != "recursive" else ""
                print(f"{N:4d} {rtol:6.0e} {label:>21} {found.gamma:14.9f} {len(found.tried):5d} "
                      f"{found.solution.iterations:6d} {found.conditions.residual:9.1e} "
                      f"{wall:8.3f} {c:8.3f} {ratio}", flush=True)
            if rtol == args.hinf_rtols[0] and N >= 24:
                lyapunov_solves(A, B, W, Q, R, P, gamma)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[24, 48, 129])
    parser.add_argument("--lmi-max", type=int, default=48, help="largest N solved as LMIs")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--hinf", action="store_true", help="time the H∞ γ search instead")
    parser.add_argument("--hinf-sizes", type=int, nargs="+", default=[2, 24, 48, 129])
    parser.add_argument("--lu-max", type=int, default=1200,
                        help="largest N·n(n+1)/2 also run with the LU when GMRES is the default")
    parser.add_argument("--value-max", type=int, default=129,
                        help="largest N whose γ search is also run by the value iteration")
    parser.add_argument("--hinf-rtols", type=float, nargs="+", default=[1e-4, 1e-6])
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.hinf:
        hinf_search(args, rng)
        print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
        return
    print(f"{'N':>4} {'iters':>6} {'new s':>8} {'new cpu':>8} {'prev s':>8} {'prev cpu':>8} "
          f"{'loop s':>8} {'loop/new':>9} {'LMI s':>8} {'LMI/new':>8} {'|X-X_lmi|/|X|':>14} "
          f"{'residual':>9} {'r_sigma':>8}")
    for N in args.sizes:
        A, B, Q, R, P = random_system(rng, N)
        t_new = c_new = t_prev = c_prev = np.inf
        for _ in range(args.repeat):            # interleaved, best of each
            t, c, sol = best_of(lambda: core.h2_riccati(A, B, Q, R, P), 1)
            t_new, c_new = min(t_new, t), min(c_new, c)
            t, c, X_solve = best_of(lambda: solve_riccati(A, B, Q, R, P), 1)
            t_prev, c_prev = min(t_prev, t), min(c_prev, c)
        t_loop, _, X_loop = best_of(lambda: loop_riccati(A, B, Q, R, P), max(1, args.repeat // 5))
        for X_ref in (X_solve, X_loop):
            assert np.max(np.abs(X_ref - sol.X)) <= 1e-10 * np.max(np.abs(sol.X))
        radius = core.ms_spectral_radius(A + B @ sol.F, P).value
        lmi_text = f"{'–':>8} {'–':>8} {'–':>14}"
        if N <= args.lmi_max:
            t_lmi, _, X_lmi = best_of(lambda: lmi_riccati(A, B, Q, R, P), 1)
            gap = np.max(np.abs(X_lmi - sol.X)) / np.max(np.abs(sol.X))
            lmi_text = f"{t_lmi:8.2f} {t_lmi / t_new:8.0f} {gap:14.1e}"
        print(f"{N:4d} {sol.iterations:6d} {t_new:8.4f} {c_new:8.4f} {t_prev:8.4f} {c_prev:8.4f} "
              f"{t_loop:8.3f} {t_loop / t_new:9.1f} {lmi_text} "
              f"{residual(A, B, Q, R, P, sol.X):9.1e} {radius:8.4f}")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
