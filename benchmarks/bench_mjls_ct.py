"""The continuous-time MJLS certificate (:mod:`synth.solvers.mjls_ct`): CPU time of one coupled
Lyapunov solve, dense (Kronecker matrix, N·n² unknowns) against structured (per-mode Schur
forms and GMRES preconditioned by the block-Jacobi sweep, :mod:`synth.solvers.mjls_ct_structured`),
on random mean-square-stable loops (the crossover behind ``mjls_ct.DENSE_SOLVE_LIMIT``); and,
with ``--spec``, the closed-loop certificate of an ``mjls_of`` spec's design (spectral
abscissa, bounded-real Riccati at γ, achieved norm), stage by stage.

Run: ``PYTHONPATH=. python benchmarks/bench_mjls_ct.py [--spec benchmarks/specs/ch6_apa_of_n24.yaml]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from synth.solvers import mjls_ct as ct
from synth.solvers import mjls_ct_structured as st

SIZES = [(2, 6), (4, 6), (3, 10), (4, 10), (3, 12), (6, 12), (12, 12), (24, 12)]


def random_loop(rng, N: int, n: int):
    """Modes shifted to max Re λ(A_i) = −0.3, rates uniform in [0.05, 0.3]."""
    A = rng.standard_normal((N, n, n))
    A -= (np.max(np.linalg.eigvals(A).real, axis=1) + 0.3)[:, None, None] * np.eye(n)
    Lam = rng.uniform(0.05, 0.3, (N, N))
    np.fill_diagonal(Lam, 0.0)
    np.fill_diagonal(Lam, -Lam.sum(axis=1))
    return A, Lam


def cpu(f, repeat: int = 3) -> float:
    """Mean CPU seconds of ``f()``."""
    c = time.process_time()
    for _ in range(repeat):
        f()
    return (time.process_time() - c) / repeat


def crossover() -> None:
    rng = np.random.default_rng(0)
    print("N  n  unknowns  dense ms  structured ms  max rel. difference")
    for N, n in SIZES:
        A, Lam = random_loop(rng, N, n)
        Q = np.broadcast_to(np.eye(n), A.shape).copy()
        s = cpu(lambda: st.solve_coupled(A, Lam, Q))
        if N * n * n <= 2000:
            P = np.linalg.solve(ct.generator_matrix(A, Lam), -Q.reshape(-1)).reshape(A.shape)
            d = cpu(lambda: np.linalg.solve(ct.generator_matrix(A, Lam), -Q.reshape(-1)))
            diff = float(np.max(np.abs(st.solve_coupled(A, Lam, Q) - P)) / np.max(np.abs(P)))
            print(f"{N:2d} {n:2d} {N * n * n:6d} {1e3 * d:9.1f} {1e3 * s:12.1f}  {diff:.1e}")
        else:
            print(f"{N:2d} {n:2d} {N * n * n:6d} {'-':>9} {1e3 * s:12.1f}  -")


def certificate(spec_path: str) -> None:
    from synth.build import kind_of, read_problem
    from synth.solvers.mjls_of import closed_loop
    from synth.spec import load_spec
    spec = load_spec(spec_path)
    kind = kind_of(spec)
    problem = read_problem(kind, spec)
    c = time.process_time()
    d = kind.solve(problem).design
    print(f"design: {time.process_time() - c:.1f} s CPU, gamma_opt {d.gamma_opt:.6g}, gamma {d.gamma:.6g}")
    cl = closed_loop(problem.model, d.Ac, d.Bc, d.Cc)
    Lam = problem.model.Lambda
    c = time.process_time()
    ab = ct.ms_spectral_abscissa(cl.A, Lam)
    print(f"abscissa ({ab.method}): [{ab.lower:.8g}, {ab.value:.8g}] in {time.process_time() - c:.1f} s")
    c = time.process_time()
    brl = ct.bounded_real_riccati(cl.A, cl.B, cl.C, Lam, d.gamma)
    print(f"bounded-real Riccati at gamma: holds {brl.holds}, residual {brl.residual:.2e}, "
          f"min eig P {brl.min_eig:.4g}, stabilized abscissa {brl.abscissa:.4g}, "
          f"{brl.iterations} Newton steps, {time.process_time() - c:.1f} s")
    c = time.process_time()
    norm = ct.hinf_norm(cl.A, cl.B, cl.C, Lam, d.gamma, 1e-6)
    print(f"achieved norm {norm:.9g} (mode lower bound {ct.mode_lower_bound(cl.A, cl.B, cl.C, Lam):.9g}) "
          f"in {time.process_time() - c:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", help="an mjls_of spec whose closed-loop certificate is timed")
    args = ap.parse_args()
    crossover()
    if args.spec:
        certificate(args.spec)


if __name__ == "__main__":
    main()
