"""Continuous-time Markov jump linear systems (Sect. 6.5): mean-square stability and the
H∞ norm of a given loop, independent of how its controller was designed.

For ẋ = A_θ x + B_θ w, z = C_θ x with θ(t) a Markov process of rate matrix Λ (6.11):

- :func:`generator_matrix`: the operator 𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j (the
  adjoint of the generator of the second moments E[x xᵀ 1{θ = i}]) as a matrix on
  row-major vec stacks; the loop is mean-square stable iff its spectral abscissa is < 0
  (:func:`ms_spectral_abscissa`).
- :func:`bounded_real_riccati`: the stabilizing solution of the coupled bounded-real
  Riccati equations 𝓛_i(P) + C_iᵀC_i + γ⁻²P_iB_iB_iᵀP_i = 0 by Newton's method from
  P = 0; it exists with P ⪰ 0 iff the loop is mean-square stable with ‖z‖₂ < γ‖w‖₂ for
  x(0) = 0 (the strict bounded-real lemma for MJLS, de Souza & Fragoso 1993).
- :func:`hinf_norm`: the smallest such γ, by bisection on that test.

The linear algebra is dense on N·n² unknowns: meant for the explicit problems of a spec,
not for the 129-mode robot model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

#: Largest N·n² for which the spectral abscissa comes from all eigenvalues (else ARPACK).
DENSE_LIMIT = 1500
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


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def generator_apply(A: np.ndarray, Lam: np.ndarray, P: np.ndarray) -> np.ndarray:
    """𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j for every mode: (N, n, n)."""
    coupled = (Lam @ P.reshape(P.shape[0], -1)).reshape(P.shape)
    return _t(A) @ P + P @ A + coupled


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
    """max Re λ(𝓛) and how it was computed (``dense`` or ``arpack``)."""

    value: float
    method: str


def ms_spectral_abscissa(A: np.ndarray, Lam: np.ndarray) -> SpectralAbscissa:
    """The spectral abscissa of 𝓛: ẋ = A_θ x is mean-square stable iff it is < 0."""
    N, n = A.shape[0], A.shape[1]
    size = N * n * n
    if size <= DENSE_LIMIT:
        return SpectralAbscissa(float(np.max(np.linalg.eigvals(generator_matrix(A, Lam)).real)),
                                "dense")
    op = LinearOperator((size, size), dtype=float,
                        matvec=lambda v: generator_apply(A, Lam, np.reshape(v, (N, n, n))).reshape(-1))
    try:
        vals = eigs(op, k=1, which="LR", v0=np.tile(np.eye(n).reshape(-1), N), tol=1e-12,
                    maxiter=20 * size, return_eigenvectors=False)
    except ArpackNoConvergence as exc:          # pragma: no cover - ARPACK's own failure
        vals = exc.eigenvalues
        if len(vals) == 0:
            raise np.linalg.LinAlgError("ARPACK did not converge on the generator 𝓛")
    return SpectralAbscissa(float(np.max(vals.real)), "arpack")


def coupled_lyapunov(A: np.ndarray, Lam: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P with 𝓛(P) = −Q (one dense solve), symmetrized."""
    N, n = A.shape[0], A.shape[1]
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


def bounded_real_riccati(A, B, C, Lam, gamma: float) -> BoundedReal:
    """Newton's method for the coupled bounded-real Riccati equations at γ, from P = 0.

    Step k solves the coupled Lyapunov equation of A_k = A + γ⁻²BBᵀP_k:
    𝓛_k(P_{k+1}) = γ⁻²P_kBBᵀP_k − CᵀC.  From a mean-square-stable A the iterates increase
    monotonically to the stabilizing solution when ‖z‖₂/‖w‖₂ < γ; otherwise a step loses
    positive semidefiniteness or the iteration does not settle within ``NEWTON_MAX``.
    """
    N, n = A.shape[0], A.shape[1]
    CC = _t(C) @ C
    BB = B @ _t(B) / gamma ** 2
    scale = max(1.0, float(np.max(np.abs(CC))))
    P = np.zeros((N, n, n))
    for k in range(1, NEWTON_MAX + 1):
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
        if step <= NEWTON_TOL * size:
            break
        if float(np.max(np.abs(riccati_residual(A, B, C, Lam, gamma, P)))) <= NEWTON_RESIDUAL * size:
            break                               # at the rounding floor: the steps only jitter
    res = riccati_residual(A, B, C, Lam, gamma, P)
    residual = float(np.max(np.abs(res))) / max(scale, float(np.max(np.abs(P))))
    min_eig = float(np.min(np.linalg.eigvalsh(P)))
    abscissa = ms_spectral_abscissa(A + BB @ P, Lam).value if np.all(np.isfinite(P)) else np.inf
    holds = bool(residual <= 1e-8 and abscissa < 0
                 and min_eig >= -1e-9 * max(1.0, float(np.max(np.abs(P)))))
    return BoundedReal(holds, P, residual, min_eig, abscissa, k)


def hinf_norm(A, B, C, Lam, gamma_max: float, rtol: float = 1e-6) -> float:
    """The loop's ‖z‖₂/‖w‖₂ gain: the smallest γ at which :func:`bounded_real_riccati`
    holds, by bisection in [0, ``gamma_max``] to ``rtol`` (the upper end returned; inf if
    the test fails at ``gamma_max``).  The loop must be mean-square stable."""
    if not bounded_real_riccati(A, B, C, Lam, gamma_max).holds:
        return np.inf
    lo, hi = 0.0, gamma_max
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        if bounded_real_riccati(A, B, C, Lam, mid).holds:
            hi = mid
        else:
            lo = mid
    return hi
