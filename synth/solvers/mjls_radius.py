"""r_σ of the second-moment operator ℒ_i(Y) = A_iᵀE_i(Y)A_i (Sect. 6.4) enclosed by
Collatz–Wielandt bounds, for the operators ARPACK does not resolve.

ℒ maps the cone of positive semidefinite stacks into itself, so for any stack Y ≻ 0

    μY ⪯ ℒ(Y) ⪯ νY   ⇒   μ ≤ r_σ(ℒ) ≤ ν,

with μ, ν the extreme eigenvalues of Y_i^{-1/2} ℒ_i(Y) Y_i^{-1/2} over the modes
(Collatz–Wielandt for cone-preserving maps; cf. Costa, Fragoso & Marques 2005, Sect. 3.2).
The bounds are evaluated with ℒ itself, so only the rounding of ℒ(Y) enters them, not the
accuracy of the Y they are evaluated on.  Y comes from shift-invert power iteration at 1,
Y ← (I − ℒ)⁻¹(Y): for r_σ < 1 that operator is positive too, with Perron eigenvalue
1/(1 − r_σ), so a spectrum clustered just below 1 (the sampled output-feedback loops of
Chapter 6, whose padded states are slow) is spread out.  Its solves are those of the
Kleinman steps (:func:`synth.solvers.mjls_recursive.lyapunov_operator`: LU or GMRES).

A loop that is not mean-square stable has no Y ≻ 0 with ν < 1, so it is never certified
stable here; the bracket then does not exist (None) and the caller decides.
"""

from __future__ import annotations

import numpy as np

from synth.solvers.cone_bounds import Bracket, Narrowing, collatz_wielandt
from synth.solvers.mjls_recursive import lyapunov_map, lyapunov_operator

#: Power-iteration steps and the relative width at which the bracket stops.
STEPS, RTOL = 60, 1e-6
#: Steps without a 10 % narrower bracket after which it stops (the rounding floor).
STALL = 5
#: Relative residual of each GMRES solve (the bounds do not rest on it, the rate does).
SOLVE_RTOL = 1e-10


def radius_bracket(A: np.ndarray, P: np.ndarray) -> Bracket | None:
    """Enclose r_σ(ℒ) of x(k+1) = A_θ(k) x(k) (module docstring), from Y = (I − ℒ)⁻¹(I),
    until the bracket is ``RTOL`` wide or stops narrowing; None when no step gives a Y ≻ 0
    (the loop is then not shown mean-square stable)."""
    N, n = A.shape[0], A.shape[1]
    op = lyapunov_operator(A, P)
    if op is None:
        return None
    X = np.tile(np.eye(n), (N, 1, 1))
    bracket, k = Narrowing(RTOL, STALL), 0
    for k in range(1, STEPS + 1):
        Y = op.solve(X, atol=SOLVE_RTOL * float(np.linalg.norm(X)))
        bounds = collatz_wielandt(Y, lyapunov_map(A, P, Y)) if np.all(np.isfinite(Y)) else None
        if bounds is None:
            break
        if bracket.done(k, bounds):
            break
        X = Y / np.max(np.linalg.eigvalsh(Y))
    return Bracket(bracket.lower, bracket.upper, k) if np.isfinite(bracket.upper) else None
