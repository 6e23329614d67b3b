"""Discrete-time Markov jump linear systems (MJLS): coupled Riccati equations, Sect. 6.4.

The system (6.9) is x(k+1) = A_θ x + B_θ u + W_θ w with θ(k) a Markov chain of transition
matrix P = [p_ij]; every function takes stacks indexed by the mode first, (N, ·, ·), and
vectorizes over the modes (one einsum for the coupling E_i(X) = Σ_j p_ij X_j of all modes,
one elimination of the per-mode pivots, :mod:`synth.solvers.mjls_kernel`), so the 129-mode
model of Eq. (6.6) costs about the same per iteration as a handful of modes in a Python
loop.

- :func:`h2_riccati`: the coupled algebraic Riccati equations of Sect. 6.4.1 (cost 6.10).
- :func:`hinf_riccati`: the coupled game Riccati equations of conditions 1–3, Sect. 6.4.2.
- :func:`ms_spectral_radius`: r_σ of the operator ℒ_i(X) = A_iᵀ E_i(X) A_i, the adjoint of
  the second-moment operator Q_j ← Σ_i p_ij A_i Q_i A_iᵀ: the closed loop is mean-square
  stable iff it is below 1.

Both Riccati solvers can run the Riccati difference equation from X = 0 (value iteration,
the finite-horizon cost of horizon k at step k); the H∞ one by default takes the recursion of
H2 Riccatis of :mod:`synth.solvers.mjls_recursive` instead, whose rate does not degrade near
the optimal γ, with the same stopping rule.  Under stochastic stabilizability and
detectability it increases monotonically to the stabilizing solution (Costa, Fragoso &
Marques, *Discrete-Time Markov Jump Linear Systems*, 2005, Ch. 4), at the rate of the
optimal closed loop's r_σ per step.  **Stopping rule:** the step is the residual of the
coupled equations at the current iterate, so the iteration stops at the first iterate X whose
residual satisfies max_i ‖R_i(X) − X_i‖_max ≤ ``tol`` · max(1, max_i ‖R_i(X)‖_max), and
returns that X with its gains F(X).

Example: one mode is the ordinary discrete ARE.

>>> A, B = np.array([[[1.1, 0.5], [0.0, 0.9]]]), np.array([[[0.0], [1.0]]])
>>> sol = h2_riccati(A, B, np.eye(2)[None], np.eye(1)[None], np.ones((1, 1)))
>>> import scipy.linalg
>>> bool(np.allclose(sol.X[0], scipy.linalg.solve_discrete_are(A[0], B[0], np.eye(2), np.eye(1))))
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

from synth.solvers import mjls_recursive
from synth.solvers.mjls_kernel import SchurStep

#: Default relative residual at which the Riccati iterations stop.
TOL = 1e-13
#: Default iteration cap (the rate per step is r_σ of the optimal closed loop).
MAX_ITER = 100_000
#: An iterate this large has diverged (the cost grows without bound: not stabilizable).
DIVERGED = 1e150
#: Fewest Markov states for which the H2 iteration takes the Schur-elimination step; below
#: it the batched solve of :func:`h2_update` is cheaper (CPU time, n = 6, m = 3: equal at
#: N ≈ 64, the solve 30 % faster at N = 24, the Schur step 10-15 % faster at N = 96-129;
#: ``benchmarks/bench_mjls.py``).
SCHUR_MIN_MODES = 64
#: The ways :func:`hinf_riccati` solves the game equations.
METHODS = ("recursive", "value")
#: Largest N·n² for which r_σ is computed from the dense operator matrix (else ARPACK).
DENSE_LIMIT = 800
#: Largest N·n² whose radius is computed densely when ARPACK does not converge.
DENSE_FALLBACK = 4000
#: ARPACK's restarts before that fallback.  Where the spectrum clusters at r_σ (the slow
#: padded states of the sampled output-feedback loops: 0.99962 on ``ch6_paa_pap_of``'s,
#: 864 unknowns) ARPACK did not converge in 20·N·n² restarts, 23 s of CPU, nor in 2 000
#: (2.6 s), against 0.7 s for the dense eigenvalues; where it converges it needs a few.
ARPACK_RESTARTS = 200


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + _t(M))


def expectation(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """E_i(X) = Σ_j p_ij X_j for every mode i (Sect. 6.4): (N, n, n)."""
    return (P @ X.reshape(X.shape[0], -1)).reshape(P.shape[0], *X.shape[1:])


def _scale(X: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(X))))


# ----------------------------------------------------------------------------- mean square

def second_moment_matrix(A: np.ndarray, P: np.ndarray) -> np.ndarray:
    """ℒ as an N n² × N n² matrix on row-major vec stacks: block (i, j) = p_ij A_iᵀ ⊗ A_iᵀ."""
    N, n = A.shape[0], A.shape[1]
    K = np.einsum("iba,idc->iacbd", A, A).reshape(N, n * n, n * n)   # vec(AᵀXA) = (Aᵀ⊗Aᵀ)vec X
    return (P[:, None, :, None] * K[:, :, None, :]).reshape(N * n * n, N * n * n)


@dataclass(frozen=True)
class SpectralRadius:
    """r_σ of ℒ and how it was computed (``dense`` eigenvalues, ``arpack``, or ``bracket``: the
    upper end of a Collatz–Wielandt bracket)."""

    value: float
    method: str


def ms_spectral_radius(A: np.ndarray, P: np.ndarray) -> SpectralRadius:
    """Spectral radius of ℒ_i(X) = A_iᵀ E_i(X) A_i, i.e. of the second-moment operator.

    x(k+1) = A_θ(k) x(k) is mean-square stable iff the value is < 1 (condition 3 of
    Sect. 6.4.2 for A_i + B_iF_i + W_iG_i/γ).  Small problems (N n² ≤ ``DENSE_LIMIT``) use
    all eigenvalues of :func:`second_moment_matrix`; larger ones ARPACK on the operator
    (ℒ is positive on the cone of PSD stacks, so r_σ is its largest-magnitude eigenvalue).
    Where ARPACK does not converge: the dense eigenvalues up to ``DENSE_FALLBACK``, above it
    the upper end of a Collatz–Wielandt bracket (``bracket``,
    :func:`synth.solvers.mjls_radius.radius_bracket`), a certified upper bound.
    """
    N, n = A.shape[0], A.shape[1]
    size = N * n * n
    if size <= DENSE_LIMIT:
        return SpectralRadius(float(np.max(np.abs(np.linalg.eigvals(second_moment_matrix(A, P))))),
                              "dense")
    At = _t(A)

    def matvec(v):
        X = np.asarray(v, float).reshape(N, n, n)
        return (At @ expectation(P, X) @ A).reshape(-1)

    op = LinearOperator((size, size), matvec=matvec, dtype=float)
    v0 = np.tile(np.eye(n).reshape(-1), N)
    try:
        vals = eigs(op, k=1, which="LM", v0=v0, tol=1e-12, maxiter=ARPACK_RESTARTS,
                    return_eigenvectors=False)
    except ArpackNoConvergence as exc:
        vals = exc.eigenvalues
        if len(vals) == 0:
            if size <= DENSE_FALLBACK:      # eigenvalues clustered at r_σ (slow padded states)
                return SpectralRadius(float(np.max(np.abs(np.linalg.eigvals(
                    second_moment_matrix(A, P))))), "dense")
            from synth.solvers.mjls_radius import radius_bracket      # it imports this module
            bracket = radius_bracket(A, P)
            if bracket is None:
                raise np.linalg.LinAlgError("ARPACK did not converge on the second-moment "
                                            "operator, and no Collatz–Wielandt bound < ∞ was found")
            return SpectralRadius(bracket.upper, "bracket")
    return SpectralRadius(float(np.max(np.abs(vals))), "arpack")


# ----------------------------------------------------------------------------- H2, Sect. 6.4.1

@dataclass(frozen=True)
class CoupledRiccati:
    """A solution of coupled Riccati equations.

    ``F`` (N, m, n) with u = F_i x; ``X`` (N, n, n); ``K_w`` (N, r, n) the worst-case
    disturbance w = K_w,i x of the H∞ game (None for H2); ``iterations`` taken and the
    relative ``residual`` of the stopping rule; ``converged`` False if ``max_iter`` ran out;
    ``method`` the iteration that ran: ``value``, or the H∞ recursion with its coupled
    Lyapunov solve, ``recursive/direct`` or ``recursive/iterative``
    (:mod:`synth.solvers.mjls_recursive`).
    """

    F: np.ndarray
    X: np.ndarray
    iterations: int
    residual: float
    converged: bool
    K_w: np.ndarray | None = None
    method: str = "value"


def cross_weight(L: np.ndarray | None, B: np.ndarray) -> np.ndarray:
    """L of (6.10), zeros (N, n, m) when absent."""
    return np.zeros(B.shape) if L is None else L


def h2_update(A, B, Q, R, L, P, X) -> tuple[np.ndarray, np.ndarray]:
    """(R(X), F(X)): the right-hand side of the coupled Riccati equations of Sect. 6.4.1,

        R_i(X) = A_iᵀE_i(X)A_i + Q_i − (A_iᵀE_i(X)B_i + L_i)(B_iᵀE_i(X)B_i + R_i)⁻¹(B_iᵀE_i(X)A_i + L_iᵀ),
        F_i(X) = −(B_iᵀE_i(X)B_i + R_i)⁻¹(B_iᵀE_i(X)A_i + L_iᵀ).
    """
    n = A.shape[1]
    AB = np.concatenate([A, B], axis=2)
    M = _t(AB) @ (expectation(P, X) @ AB)          # [A B]ᵀ E_i(X) [A B], one product per mode
    G = M[:, n:, :n] + _t(L)
    F = -np.linalg.solve(M[:, n:, n:] + R, G)
    return _sym(M[:, :n, :n] + Q + _t(G) @ F), F


def h2_riccati(A, B, Q, R, P, L=None, *, tol: float = TOL,
               max_iter: int = MAX_ITER) -> CoupledRiccati:
    """The stabilizing solution of the coupled Riccati equations of Sect. 6.4.1.

    Value iteration X ← R(X) from X = 0 with the stopping rule of the module docstring;
    u(k) = F_θ(k) x(k) minimizes (6.10).  ``converged`` is False (and the last iterate is
    returned) when ``max_iter`` steps do not meet ``tol``: the problem is then not
    stochastically stabilizable, or only barely.
    """
    L = cross_weight(L, B)
    if A.shape[0] >= SCHUR_MIN_MODES:
        step = SchurStep.build(A, B, Q, R, L, P)
    else:
        def step(X):
            return h2_update(A, B, Q, R, L, P, X)[0]
    X = np.zeros_like(A)
    k, residual, converged = _iterate(step, X, tol, max_iter)
    _, F = h2_update(A, B, Q, R, L, P, X)
    return CoupledRiccati(F, X, k, residual, converged)


def _iterate(step, X: np.ndarray, tol: float, max_iter: int) -> tuple[int, float, bool]:
    """Value iteration X ← step(X) in place with the stopping rule of the module docstring
    (``step``: a :class:`SchurStep` or the right-hand side of :func:`h2_update`):
    (steps taken, last relative residual, converged).  On convergence X is the iterate whose
    residual met ``tol``; otherwise the last finite one (a pivot of the wrong sign, a
    non-finite or a diverged next iterate, or ``max_iter`` spent)."""
    residual = np.inf
    for k in range(1, max_iter + 1):
        Xn = step(X)
        if Xn is None:
            return k, residual, False
        scale = _scale(Xn)
        residual = float(np.max(np.abs(Xn - X))) / scale
        if not (np.isfinite(residual) and scale < DIVERGED):
            return k, residual, False
        if residual <= tol:
            return k, residual, True
        X[...] = Xn
    return max_iter, residual, False


# ----------------------------------------------------------------------------- H∞, Sect. 6.4.2

@dataclass(frozen=True)
class GameUpdate:
    """One evaluation of the game Riccati operator at X: the next iterate, the gains, and the
    smallest eigenvalue over the modes of γ²I − W_iᵀE_i(X)W_i (condition 1 times γ²)."""

    X: np.ndarray
    F: np.ndarray
    K_w: np.ndarray
    condition1: float


def hinf_update(A, B, W, Q, R, L, P, gamma: float, X) -> GameUpdate:
    """Condition 2 of Sect. 6.4.2 as a map X ↦ R_γ(X), with R_i and L_i general:

        R̄_i = diag(R_i, −γ²I) + [B_i W_i]ᵀE_i(X)[B_i W_i],   G_i = [B_i W_i]ᵀE_i(X)A_i + [L_i 0]ᵀ,
        R_γ,i(X) = A_iᵀE_i(X)A_i + Q_i − G_iᵀR̄_i⁻¹G_i,   [F_i; K_w,i] = −R̄_i⁻¹G_i.

    With R_i = I, L_i = 0 this is the book's condition 2 (its W/γ and −I are W and −γ²I
    here).  F_i is the book's H∞ law with the sign of the W-term in its second factor
    B_iᵀ(I + E_iW_i(γ²I − W_iᵀE_iW_i)⁻¹W_iᵀ)E_iA_i as the saddle point of condition 2 gives
    it (the book prints a minus), and K_w,i is the book's G_i: the worst-case loop of
    condition 3 is A_i + B_iF_i + W_iK_w,i.
    """
    m, r = B.shape[2], W.shape[2]
    E = expectation(P, X)
    Bw = np.concatenate([B, W], axis=2)
    BwtE = _t(Bw) @ E
    J = np.zeros((A.shape[0], m + r, m + r))
    J[:, :m, :m] = R
    J[:, m:, m:] = -gamma ** 2 * np.eye(r)
    Rbar = J + BwtE @ Bw
    cond1 = float(np.min(np.linalg.eigvalsh(-Rbar[:, m:, m:])))
    G = BwtE @ A
    G[:, :m] += _t(L)
    K = -np.linalg.solve(Rbar, G)
    Xn = _sym(_t(A) @ E @ A + Q + _t(G) @ K)
    return GameUpdate(Xn, K[:, :m], K[:, m:], cond1)


def hinf_riccati(A, B, W, Q, R, P, gamma: float, L=None, *, tol: float = TOL,
                 max_iter: int = MAX_ITER, X0: np.ndarray | None = None,
                 method: str = "recursive") -> CoupledRiccati:
    """The coupled game Riccati equations of conditions 1–2, Sect. 6.4.2, at a fixed γ.

    ``method`` "recursive" (the default): the recursion of H2 Riccatis of
    :mod:`synth.solvers.mjls_recursive`, whose rate does not degrade as γ → γ*; its coupled
    Lyapunov solves are direct up to N·n(n+1)/2 = ``mjls_recursive.DIRECT_LIMIT`` unknowns
    and by preconditioned GMRES above.  ``method`` "value": the value iteration below.

    Value iteration from X = 0 (the finite-horizon game), stopped by the rule of the module
    docstring.  It is abandoned (``converged`` False) as soon as an iterate violates
    condition 1 (γ²I − WᵀE_i(X)W not positive definite: the disturbance's horizon-k game
    has no finite value, so γ is below the achievable level) or turns non-finite.
    Condition 3 (r_σ < 1) is the caller's check: :func:`hinf_conditions`.

    ``X0`` starts the iteration elsewhere than at 0; it must be a lower bound 0 ⪯ X0 ⪯ X of
    the solution sought, e.g. an iterate of the same iteration at a larger γ (R_γ decreases
    in γ and is monotone, so the iterates from X0 stay between those from 0 and X and reach
    the same X; a violation of condition 1 on the way still proves γ infeasible).
    """
    L = cross_weight(L, B)
    if method not in METHODS:
        raise ValueError(f"hinf_riccati: method {method!r} is not one of {METHODS}")
    if method == "recursive":
        return mjls_recursive.recursive_hinf(A, B, W, Q, R, L, P, gamma, tol=tol,
                                             max_iter=max_iter, X0=X0)
    step = SchurStep.build(A, B, Q, R, L, P, W, gamma)
    X = np.zeros_like(A) if X0 is None else np.array(X0, float)
    k, residual, converged = _iterate(step, X, tol, max_iter)
    up = hinf_update(A, B, W, Q, R, L, P, gamma, X)
    return CoupledRiccati(up.F, X, k, residual, converged, up.K_w)


@dataclass(frozen=True)
class HinfConditions:
    """Conditions 1–3 of Sect. 6.4.2 at a solution: the smallest eigenvalue of
    I − W_iᵀE_i(X)W_i/γ² over the modes (1, > 0), the relative residual of the game Riccati
    equations (2), r_σ of ℒ for A_i + B_iF_i + W_iK_w,i (3, < 1), and r_σ of the closed
    loop A_i + B_iF_i without disturbance (mean-square stability)."""

    condition1: float
    residual: float
    radius_worst_case: float
    radius_closed_loop: float

    @property
    def hold(self) -> bool:
        return self.condition1 > 0 and self.radius_worst_case < 1 and self.radius_closed_loop < 1


def hinf_conditions(A, B, W, Q, R, L, P, gamma: float, X, F, K_w) -> HinfConditions:
    """Evaluate conditions 1–3 of Sect. 6.4.2 for (X, F, K_w)."""
    up = hinf_update(A, B, W, Q, R, L, P, gamma, X)
    residual = float(np.max(np.abs(up.X - X))) / _scale(X)
    worst = ms_spectral_radius(A + B @ F + W @ K_w, P).value
    closed = ms_spectral_radius(A + B @ F, P).value
    return HinfConditions(up.condition1 / gamma ** 2, residual, worst, closed)


@dataclass(frozen=True)
class GammaSearch:
    """The H∞ design at the smallest γ found in [gmin, gmax] (to ``rtol``) and the search's
    record: every γ tried and whether conditions 1–3 held there, and the steps each took
    (:attr:`CoupledRiccati.iterations`)."""

    gamma: float
    solution: CoupledRiccati
    conditions: HinfConditions
    tried: tuple[tuple[float, bool], ...]
    iterations: tuple[int, ...] = ()


def hinf_design(A, B, W, Q, R, P, L=None, *, gmin: float, gmax: float, rtol: float,
                tol: float = TOL, max_iter: int = MAX_ITER,
                method: str = "recursive") -> GammaSearch | None:
    """Bisection on γ for the smallest level at which conditions 1–3 of Sect. 6.4.2 hold.

    γ = ``gmax`` is tried first (None if it fails: no γ in the range); then the bracket
    [lo, hi] (hi feasible) is halved, geometrically when lo > 0, until hi − lo ≤ rtol·hi.
    Near the optimal level the iteration slows down; a γ whose iteration does not meet
    ``tol`` within ``max_iter`` counts as infeasible, so the γ returned is one at which the
    equations were solved and conditions 1–3 verified.  Every γ below the feasible ``hi``
    starts from the solution at ``hi`` (a lower bound, see :func:`hinf_riccati`): near the
    optimal level a feasible γ then needs only the steps from X(hi) to X(γ), and an
    infeasible one violates condition 1 after fewer steps than from 0.  ``method``: that
    of :func:`hinf_riccati` (the same warm start is a valid start for both).
    """
    L = cross_weight(L, B)
    tried, steps = [], []

    def attempt(gamma, X0=None):
        sol = hinf_riccati(A, B, W, Q, R, P, gamma, L, tol=tol, max_iter=max_iter, X0=X0,
                           method=method)
        steps.append(sol.iterations)
        if not sol.converged:
            tried.append((gamma, False))
            return None
        cond = hinf_conditions(A, B, W, Q, R, L, P, gamma, sol.X, sol.F, sol.K_w)
        tried.append((gamma, cond.hold))
        return (sol, cond) if cond.hold else None

    best = attempt(gmax)
    if best is None:
        return None
    lo, hi = gmin, gmax
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)
        found = attempt(mid, best[0].X)
        if found is None:
            lo = mid
        else:
            hi, best = mid, found
    return GammaSearch(hi, best[0], best[1], tuple(tried), tuple(steps))
