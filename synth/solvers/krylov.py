"""Restarted GMRES on vectors, for the coupled Lyapunov operators of the Markov-jump solvers
(``synth.solvers.mjls_recursive``, ``synth.solvers.mjls_ct_structured``).

Written here rather than taken from ``scipy.sparse.linalg.gmres`` because these solves are
small (a few thousand unknowns, 20–60 Krylov steps) and scipy's Python-level bookkeeping
cost 1.5–10 ms per call there, more than the operator products (measured in both modules'
benchmarks, ``docs/performance.md``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import scipy.linalg

Vector = np.ndarray


def gmres(apply: Callable[[Vector], Vector], b: Vector, x: Vector, atol: float, *,
          restart: int, max_restarts: int,
          precondition: Callable[[Vector], Vector] | None = None) -> Vector:
    """Restarted GMRES, right-preconditioned (Saad, *Iterative Methods for Sparse Linear
    Systems*, 2nd ed. 2003, Alg. 9.5): from ``x``, an x with ‖b − apply(x)‖₂ ≤ ``atol``, or
    the last iterate after ``max_restarts`` cycles of ``restart`` steps, once a cycle no
    longer halves the true residual (the rounding floor), or on a Krylov space where the
    operator is singular.  ``precondition`` None is the identity.

    The Arnoldi basis is orthogonalized by classical Gram–Schmidt applied twice (two matrix
    products per step), the small least-squares problem by Givens rotations.
    """
    m = restart
    last = np.inf
    for _ in range(max_restarts):
        r = b - apply(x)
        beta = float(np.linalg.norm(r))
        if not np.isfinite(beta) or beta <= atol or beta > 0.5 * last:
            return x
        last = beta
        V = np.empty((m + 1, b.size))
        Z = np.empty((m, b.size)) if precondition is not None else V
        H = np.zeros((m + 1, m))
        cs, sn = np.zeros(m), np.zeros(m)
        g = np.zeros(m + 1)
        g[0], V[0] = beta, r / beta
        for j in range(m):
            if precondition is not None:
                Z[j] = precondition(V[j])
            w = apply(Z[j])
            h = V[:j + 1] @ w
            w -= h @ V[:j + 1]
            h2 = V[:j + 1] @ w
            w -= h2 @ V[:j + 1]
            H[:j + 1, j] = h + h2
            H[j + 1, j] = float(np.linalg.norm(w))
            exhausted = H[j + 1, j] == 0                        # the Krylov space is invariant
            if not exhausted:
                V[j + 1] = w / H[j + 1, j]
            for i in range(j):                                  # earlier rotations
                H[i, j], H[i + 1, j] = (cs[i] * H[i, j] + sn[i] * H[i + 1, j],
                                        -sn[i] * H[i, j] + cs[i] * H[i + 1, j])
            rho = float(np.hypot(H[j, j], H[j + 1, j]))
            if rho == 0:                                        # singular on the Krylov space
                return x
            cs[j], sn[j] = H[j, j] / rho, H[j + 1, j] / rho
            H[j, j], H[j + 1, j] = rho, 0.0
            g[j], g[j + 1] = cs[j] * g[j], -sn[j] * g[j]
            if abs(g[j + 1]) <= atol or exhausted:
                break
        k = j + 1
        x = x + scipy.linalg.solve_triangular(H[:k, :k], g[:k]) @ Z[:k]
    return x
