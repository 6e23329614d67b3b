"""Structured linear algebra for the continuous-time MJLS generator of :mod:`synth.solvers.mjls_ct`.

The generator 𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j splits as 𝓛 = 𝓣 + 𝓟 with

    𝓣_i(P) = Â_iᵀP_i + P_iÂ_i,   Â_i = A_i + (λ_ii/2) I,   𝓟_i(P) = Σ_{j≠i} λ_ij P_j,

N uncoupled Lyapunov operators and a positive coupling (λ_ij ≥ 0 off the diagonal).  𝓛 is
resolvent positive and this is a regular splitting of it, so 𝓛 is Hurwitz (the loop is
mean-square stable) iff every Â_i is Hurwitz and ρ(𝓣⁻¹𝓟) < 1 (T. Damm, *Rational Matrix
Equations in Stochastic Control*, LNCIS 297, Springer 2004, Sect. 3.2); that is exactly the
condition under which the parallel block-Jacobi iteration P_i ← 𝓣_i⁻¹(−Q_i − 𝓟_i(P)) for
coupled Lyapunov equations (Borno & Gajic, 1995) converges.  It is checked in
``tests/unit/test_mjls_ct.py`` against the dense matrices.  So:

- :func:`solve_coupled` solves 𝓛(P) = −Q by GMRES on 𝓣⁻¹𝓛 = I + 𝓣⁻¹𝓟 (the block-Jacobi
  sweep as preconditioner), each 𝓣_i⁻¹ a triangular Sylvester solve (LAPACK trsyl) in the
  real Schur basis of Â_i, the N Schur forms computed once per operator; for a mean-square
  stable loop the preconditioned spectrum lies in the disc |z − 1| < 1.  The true residual
  is checked afterwards and refined; O(N n³ + N² n²) per sweep instead of O(N³n⁶) dense.
- :func:`abscissa_bracket` encloses the spectral abscissa α(𝓛) by Collatz–Wielandt bounds:
  for Y ≻ 0, 𝓛(Y) ⪯ νY ⇒ α ≤ ν and 𝓛(Y) ⪰ μY ⇒ α ≥ μ (ν, μ the extreme eigenvalues of
  Y_i^{-1/2} 𝓛_i(Y) Y_i^{-1/2} over the modes), evaluated with 𝓛 itself so that the solve's
  accuracy does not enter them (only the rounding of 𝓛(Y) does); Y comes from shift-invert
  power iteration on −(𝓛 − s)⁻¹, a positive operator for s > α whose Perron eigenvector is
  that of α.  At s = 0 the first
  step is the Lyapunov certificate: Y ≻ 0 with 𝓛(Y) ≺ 0 proves mean-square stability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dtrsyl

from synth.solvers.cone_bounds import Bracket, Narrowing, collatz_wielandt
from synth.solvers.krylov import gmres

#: Relative true residual max|𝓛(P) + Q| / (max|Q| + ‖𝓛‖ max|P|) that :func:`solve_coupled` accepts.
SOLVE_TOL = 1e-15
#: GMRES cycle length and the cycles (restarts on the true residual) of :func:`solve_coupled`.
RESTART, REFINE = 60, 6
#: Relative preconditioned residual at which one GMRES cycle stops (refinement does the rest).
GMRES_RTOL = 1e-10
#: Power-iteration steps of :func:`abscissa_bracket` and its relative bracket width.
BRACKET_STEPS, BRACKET_RTOL = 60, 1e-6
#: Steps without a 10 % narrower bracket after which it stops: where the Perron eigenvector
#: is nearly singular (condition 2e9 on the N = 24 robot loop) the bounds jitter at the
#: rounding floor of Y^{-1/2} 𝓛(Y) Y^{-1/2}, 1e-5 relative there.
BRACKET_STALL = 5


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def apply(A: np.ndarray, Lam: np.ndarray, P: np.ndarray) -> np.ndarray:
    """𝓛_i(P) = A_iᵀP_i + P_iA_i + Σ_j λ_ij P_j for every mode: (N, n, n)."""
    coupled = (Lam @ P.reshape(P.shape[0], -1)).reshape(P.shape)
    return _t(A) @ P + P @ A + coupled


def operator_scale(A: np.ndarray, Lam: np.ndarray) -> float:
    """A bound on ‖𝓛‖ in the max-entry sense: 2 maxᵢ ‖A_i‖₁ + 2 maxᵢ |λ_ii|."""
    return 2.0 * float(np.max(np.abs(A).sum(axis=1))) + 2.0 * float(np.max(np.abs(np.diag(Lam))))


@dataclass(frozen=True)
class ModeSplit:
    """The splitting 𝓛 = 𝓣 + 𝓟 (module docstring): the real Schur forms Â_i = U_i T_i U_iᵀ and
    the off-diagonal rates ``coupling`` (λ_ij, zero diagonal)."""

    U: np.ndarray
    T: np.ndarray
    coupling: np.ndarray

    @classmethod
    def of(cls, A: np.ndarray, Lam: np.ndarray) -> "ModeSplit":
        n = A.shape[1]
        hat = A + 0.5 * np.diag(Lam)[:, None, None] * np.eye(n)
        pairs = [sla.schur(a, output="real") for a in hat]
        off = Lam - np.diag(np.diag(Lam))
        return cls(np.stack([p[1] for p in pairs]), np.stack([p[0] for p in pairs]), off)

    def lyap_inv(self, R: np.ndarray) -> np.ndarray:
        """X with Â_iᵀX_i + X_iÂ_i = R_i for every mode (𝓣⁻¹), by trsyl in the Schur basis;
        LinAlgError if some Â_i and −Â_i have (nearly) common eigenvalues."""
        C = _t(self.U) @ R @ self.U
        X = np.empty_like(C)
        for i in range(C.shape[0]):
            X[i], scale, info = dtrsyl(self.T[i], self.T[i], C[i], trana="T", tranb="N")
            if info != 0:
                raise np.linalg.LinAlgError(f"mode {i}: its Lyapunov operator is singular")
            X[i] /= scale
        return self.U @ X @ _t(self.U)

    def couple(self, P: np.ndarray) -> np.ndarray:
        """𝓟_i(P) = Σ_{j≠i} λ_ij P_j."""
        return (self.coupling @ P.reshape(P.shape[0], -1)).reshape(P.shape)


def solve_coupled(A: np.ndarray, Lam: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """P with 𝓛(P) = −Q by preconditioned GMRES (module docstring), symmetrized; the true
    residual is refined (restarted) to :data:`SOLVE_TOL`, else LinAlgError."""
    shape = Q.shape
    split = ModeSplit.of(A, Lam)

    def matvec(v):
        return v + split.lyap_inv(split.couple(v.reshape(shape))).reshape(-1)

    scale = operator_scale(A, Lam)
    P = np.zeros(shape)
    R = -Q
    for _ in range(REFINE + 1):
        rhs = split.lyap_inv(R).reshape(-1)
        dx = gmres(matvec, rhs, np.zeros_like(rhs), GMRES_RTOL * float(np.linalg.norm(rhs)),
                   restart=RESTART, max_restarts=1)
        P = P + dx.reshape(shape)
        P = 0.5 * (P + _t(P))
        R = -Q - apply(A, Lam, P)
        size = float(np.max(np.abs(Q))) + scale * float(np.max(np.abs(P)))
        if not np.all(np.isfinite(P)):
            break
        if float(np.max(np.abs(R))) <= SOLVE_TOL * size:
            return P
    raise np.linalg.LinAlgError("the coupled Lyapunov equation did not converge under GMRES")


def abscissa_bracket(A: np.ndarray, Lam: np.ndarray, rtol: float = BRACKET_RTOL,
                     steps: int = BRACKET_STEPS, first_only: bool = False) -> Bracket:
    """Enclose α(𝓛) (module docstring).  The first shift is s = 0 (the Lyapunov certificate);
    if that fails, s above the bound α ≤ maxᵢ λ_max(A_i + A_iᵀ) (from 𝓛(I) = A + Aᵀ); then
    s = ν + 0.1 (ν − μ), always above the best upper bound ν; until the bracket is ``rtol``
    wide or stops narrowing (``BRACKET_STALL``).  ``first_only``: stop after the first
    successful step (the verdict α < 0 or not, without the value)."""
    N, n = A.shape[0], A.shape[1]
    eye = np.broadcast_to(np.eye(n), (N, n, n)).copy()
    s, X, k = 0.0, eye, 0
    bracket = Narrowing(rtol, BRACKET_STALL)
    for k in range(1, steps + 1):
        try:
            Y = solve_coupled(A - 0.5 * s * np.eye(n), Lam, X)
            cw = collatz_wielandt(Y, apply(A, Lam, Y))
        except np.linalg.LinAlgError:
            cw = None
        if cw is None:
            if k > 1 or s != 0.0:
                break
            mu0 = float(np.max(np.linalg.eigvalsh(A + _t(A))))
            s = mu0 + 1e-3 * abs(mu0) + 1e-12     # 𝓛 − s is Hurwitz: α ≤ mu0 < s
            continue
        if bracket.done(k, cw) or first_only:
            break
        X = Y / np.max(np.linalg.eigvalsh(Y))
        s = min(s, bracket.upper + 0.1 * (bracket.upper - bracket.lower))
    return Bracket(bracket.lower, bracket.upper, k)
