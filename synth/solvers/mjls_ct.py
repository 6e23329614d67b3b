"""Continuous-time Markov jump linear systems (Sect. 6.5): mean-square stability and the
H∞ norm of a given loop, independent of how its controller was designed.

For ẋ = A_θ x + B_θ w, z = C_θ x with θ(t) a Markov process of rate matrix Λ (6.11):

- :func:`generator_matrix`: the operator 𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j (the
  adjoint of the generator of the second moments E[x xᵀ 1{θ = i}]) as a matrix on
  row-major vec stacks; the loop is mean-square stable iff its spectral abscissa is < 0
  (:func:`ms_spectral_abscissa`: all eigenvalues while N·n² ≤ ``DENSE_LIMIT``, else a
  Collatz–Wielandt bracket whose upper end is certified, :mod:`synth.solvers.mjls_ct_structured`).
- :func:`bounded_real_riccati`: the stabilizing solution of the coupled bounded-real
  Riccati equations 𝓛_i(P) + C_iᵀC_i + γ⁻²P_iB_iB_iᵀP_i = 0 by Newton's method from
  P = 0; it exists with P ⪰ 0 iff the loop is mean-square stable with ‖z‖₂ < γ‖w‖₂ for
  x(0) = 0 (the strict bounded-real lemma for MJLS, de Souza & Fragoso 1993).
- :func:`hinf_norm`: the smallest such γ, by bisection on that test between a lower bound
  from the modes and the given upper end, each Newton run warm-started.

The coupled Lyapunov solves (:func:`coupled_lyapunov`) are dense on N·n² unknowns up to
``DENSE_SOLVE_LIMIT`` and structured (N per-mode Schur forms, GMRES preconditioned by the
block-Jacobi sweep) above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.lti import hinf_norm as lti_hinf_norm
from synth.solvers import mjls_ct_structured as st

#: Largest N·n² for which the spectral abscissa comes from all eigenvalues (else a bracket).
DENSE_LIMIT = 1500
#: Largest N·n² for which a coupled Lyapunov equation is solved densely: above it the
#: structured solve is faster (crossover measured at 300–400 by ``benchmarks/bench_mjls_ct.py``,
#: ``docs/performance.md``).
DENSE_SOLVE_LIMIT = 400
#: Newton iterations of :func:`bounded_real_riccati` before it gives up.
NEWTON_MAX = 60
#: An iterate this much larger than CᵀC has diverged (γ below the norm).
DIVERGED = 1e12
#: Relative step at which Newton's method stops.
NEWTON_TOL = 1e-12
#: Relative Riccati residual at which it stops too: on the robot loops (P up to 1e4) the
#: steps jitter at 1e-11 relative and never meet NEWTON_TOL, and every γ above the norm ran
#: the NEWTON_MAX steps (``docs/results.md``).
NEWTON_RESIDUAL = 1e-11
#: ... and at a relative residual below this one that no longer halves per step (the
#: rounding floor of an ill-conditioned step, e.g. warm-started next to γ*).
NEWTON_FLOOR = 1e-9
#: Steps without halving the best residual after which Newton's method gives up (near or
#: below the norm the iterates wander with residuals around 1e-2 for all NEWTON_MAX steps).
NEWTON_STALL = 10
#: Newton steps a warm-started run of :func:`hinf_norm` gets before it is re-run from 0.
WARM_MAX = 12


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def generator_apply(A: np.ndarray, Lam: np.ndarray, P: np.ndarray) -> np.ndarray:
    """𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j for every mode: (N, n, n)."""
    return st.apply(A, Lam, P)


def generator_matrix(A: np.ndarray, Lam: np.ndarray) -> np.ndarray:
    """𝓛 as an N n² × N n² matrix on row-major vec stacks:
    block (i, j) = δ_ij (A_iᵀ ⊗ I + I ⊗ A_iᵀ) + λ_ij I."""
    N, n = A.shape[0], A.shape[1]
    eye = np.eye(n)
    K = (np.einsum("ica,bd->iabcd", A, eye) + np.einsum("ac,idb->iabcd", eye, A)).reshape(N, n * n, n * n)
    out = np.kron(Lam, np.eye(n * n))
    for i in range(N):
        s = slice(i * n * n, (i + 1) * n * n)
        out[s, s] += K[i]
    return out


@dataclass(frozen=True)
class SpectralAbscissa:
    """max Re λ(𝓛) and how it was computed: ``dense`` (all eigenvalues; ``lower`` = ``value``)
    or ``bracket`` (``lower`` ≤ α ≤ ``value``, Collatz–Wielandt bounds evaluated with 𝓛, so
    ``value`` < 0 certifies mean-square stability)."""

    value: float
    method: str
    lower: float = -np.inf


def ms_spectral_abscissa(A: np.ndarray, Lam: np.ndarray) -> SpectralAbscissa:
    """The spectral abscissa of 𝓛: ẋ = A_θ x is mean-square stable iff it is < 0."""
    N, n = A.shape[0], A.shape[1]
    if N * n * n <= DENSE_LIMIT:
        value = float(np.max(np.linalg.eigvals(generator_matrix(A, Lam)).real))
        return SpectralAbscissa(value, "dense", value)
    b = st.abscissa_bracket(A, Lam)
    return SpectralAbscissa(b.upper, "bracket", b.lower)


def ms_stable(A: np.ndarray, Lam: np.ndarray) -> bool:
    """The verdict alone: on large loops 𝓛(Y) = −I has a solution Y ≻ 0 with 𝓛(Y) ≺ 0
    (checked with 𝓛), Lyapunov's theorem for the resolvent-positive 𝓛; dense eigenvalues
    while cheaper."""
    return bool(_abscissa_bound(A, Lam, value=False) < 0)


def coupled_lyapunov(A: np.ndarray, Lam: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P with 𝓛(P) = −Q, symmetrized: one dense solve up to ``DENSE_SOLVE_LIMIT`` unknowns,
    else :func:`synth.solvers.mjls_ct_structured.solve_coupled`."""
    N, n = A.shape[0], A.shape[1]
    if N * n * n > DENSE_SOLVE_LIMIT:
        return st.solve_coupled(A, Lam, Q)
    P = np.linalg.solve(generator_matrix(A, Lam), -Q.reshape(-1)).reshape(N, n, n)
    return 0.5 * (P + _t(P))


@dataclass(frozen=True)
class BoundedReal:
    """The outcome of :func:`bounded_real_riccati` at one γ: ``holds`` when Newton's method
    converged to a P ⪰ 0 whose loop A_i + γ⁻²B_iB_iᵀP_i is mean-square stable; the relative
    ``residual`` of the Riccati equations, the smallest eigenvalue of P, the spectral
    abscissa of 𝓛 for the stabilized loop, and the Newton ``iterations``."""

    holds: bool
    P: np.ndarray
    residual: float
    min_eig: float
    abscissa: float
    iterations: int


def riccati_residual(A, B, C, Lam, gamma: float, P) -> np.ndarray:
    """𝓛_i(P) + C_iᵀC_i + γ⁻²P_iB_iB_iᵀP_i per mode."""
    PB = P @ B
    return generator_apply(A, Lam, P) + _t(C) @ C + (PB @ _t(PB)) / gamma ** 2


def bounded_real_riccati(A, B, C, Lam, gamma: float, P0: np.ndarray | None = None,
                         abscissa: bool = True, max_iterations: int = NEWTON_MAX) -> BoundedReal:
    """Newton's method for the coupled bounded-real Riccati equations at γ, from ``P0``
    (default P = 0).

    Step k solves the coupled Lyapunov equation of A_k = A + γ⁻²BBᵀP_k:
    𝓛_k(P_{k+1}) = γ⁻²P_kBBᵀP_k − CᵀC.  From P = 0 and a mean-square-stable A the iterates
    increase monotonically to the stabilizing solution when ‖z‖₂/‖w‖₂ < γ; otherwise a step
    loses positive semidefiniteness or the iteration does not settle (``NEWTON_STALL``,
    ``max_iterations``).  Stopping rules: a step below ``NEWTON_TOL``, a residual below
    ``NEWTON_RESIDUAL``, or below ``NEWTON_FLOOR`` without halving.  From another ``P0`` (a
    warm start) monotonicity is not guaranteed, but ``holds`` checks the result itself, so a
    success is as rigorous as from 0 (the stabilizing solution is unique); only a failure is
    not conclusive.  ``abscissa``: store the stabilized loop's
    spectral abscissa (else only a certified upper bound of it, enough for ``holds``).
    """
    N, n = A.shape[0], A.shape[1]
    CC = _t(C) @ C
    BB = B @ _t(B) / gamma ** 2
    scale = max(1.0, float(np.max(np.abs(CC))))
    P = np.zeros((N, n, n)) if P0 is None else P0
    k, last, best, best_at = 0, np.inf, np.inf, 0
    for k in range(1, max_iterations + 1):
        try:
            P_next = coupled_lyapunov(A + BB @ P, Lam, CC - P @ BB @ P)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(P_next)) or np.max(np.abs(P_next)) > DIVERGED * scale:
            break
        step = float(np.max(np.abs(P_next - P)))
        P = P_next
        if np.min(np.linalg.eigvalsh(P)) < -1e-9 * max(1.0, float(np.max(np.abs(P)))):
            break
        size = max(scale, float(np.max(np.abs(P))))
        rel = float(np.max(np.abs(riccati_residual(A, B, C, Lam, gamma, P)))) / size
        if step <= NEWTON_TOL * size or rel <= NEWTON_RESIDUAL or NEWTON_FLOOR >= rel > 0.5 * last:
            break                               # converged, or at the rounding floor
        if rel < 0.5 * best:
            best, best_at = rel, k
        elif k - best_at >= NEWTON_STALL:
            break                               # no progress: no stabilizing solution near
        last = rel
    res = riccati_residual(A, B, C, Lam, gamma, P)
    residual = float(np.max(np.abs(res))) / max(scale, float(np.max(np.abs(P))))
    min_eig = float(np.min(np.linalg.eigvalsh(P)))
    ab = _abscissa_bound(A + BB @ P, Lam, abscissa) if np.all(np.isfinite(P)) else np.inf
    holds = bool(residual <= 1e-8 and ab < 0
                 and min_eig >= -1e-9 * max(1.0, float(np.max(np.abs(P)))))
    return BoundedReal(holds, P, residual, min_eig, ab, k)


def _abscissa_bound(A: np.ndarray, Lam: np.ndarray, value: bool) -> float:
    """The spectral abscissa (``value``) or, on large loops, only the Lyapunov certificate's
    upper bound of it (one structured solve)."""
    N, n = A.shape[0], A.shape[1]
    if value or N * n * n <= DENSE_SOLVE_LIMIT:
        return ms_spectral_abscissa(A, Lam).value
    return st.abscissa_bracket(A, Lam, first_only=True).upper


def mode_lower_bound(A, B, C, Lam, rtol: float = 1e-9) -> float:
    """maxᵢ ‖C_i (sI − Â_i)⁻¹ B_i‖∞ with Â_i = A_i + (λ_ii/2) I, a lower bound on the loop's
    gain: mode i's row of the bounded-real Riccati equation reads Â_iᵀP_i + P_iÂ_i + C_iᵀC_i
    + γ⁻²P_iB_iB_iᵀP_i = −Σ_{j≠i} λ_ij P_j ⪯ 0, the LTI bounded-real inequality of
    (Â_i, B_i, C_i) with P_i ⪰ 0.  The attained value of :func:`synth.lti.hinf_norm`;
    0 if some Â_i is not Hurwitz (the loop is then not mean-square stable)."""
    n = A.shape[1]
    out = 0.0
    for i in range(A.shape[0]):
        g = lti_hinf_norm(A[i] + 0.5 * Lam[i, i] * np.eye(n), B[i], C[i],
                          np.zeros((C.shape[1], B.shape[2])), rtol=rtol)
        if not np.isfinite(g):
            return 0.0
        out = max(out, g / (1.0 + rtol))
    return out


def hinf_norm(A, B, C, Lam, gamma_max: float, rtol: float = 1e-6) -> float:
    """The loop's ‖z‖₂/‖w‖₂ gain: the smallest γ at which :func:`bounded_real_riccati`
    holds, by geometric bisection to ``rtol`` (the upper end returned, a γ at which the test
    held; inf if it fails at ``gamma_max``).  The bracket starts at
    [:func:`mode_lower_bound`, ``gamma_max``]; each Newton run is warm-started from the
    solution at the current upper end and re-run from 0 when it fails, so that the lower end
    only moves on a failure from P = 0.  The loop must be mean-square stable."""
    top = bounded_real_riccati(A, B, C, Lam, gamma_max, abscissa=False)
    if not top.holds:
        return np.inf
    hi, P_hi = gamma_max, top.P
    lo = mode_lower_bound(A, B, C, Lam)
    lo = lo if lo < hi else 0.0
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        test = bounded_real_riccati(A, B, C, Lam, mid, P0=P_hi, abscissa=False,
                                    max_iterations=WARM_MAX)
        if not test.holds:
            test = bounded_real_riccati(A, B, C, Lam, mid, abscissa=False)
        if test.holds:
            hi, P_hi = mid, test.P
        else:
            lo = mid
    return hi
