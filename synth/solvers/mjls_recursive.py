"""The coupled game Riccati equations of Sect. 6.4.2 by a recursion of H2-type Riccatis.

The value iteration of :func:`synth.solvers.mjls.hinf_riccati` contracts at the rate r_σ of
the worst-case closed loop A_i + B_iF_i + W_iK_w,i, which tends to 1 as γ → γ*.  This module
solves the same equations (condition 2) with a rate that does not degrade there: the
recursive method of Lanzon, Feng, Anderson & Rotkowitz (IEEE TAC 53(10), 2008, Theorem 3.1
for the continuous-time ARE with an indefinite quadratic term), written here for the
discrete-time coupled equations; each step solves one *sign-definite* coupled Riccati (an
H2 problem of Sect. 6.4.1) by Kleinman's Newton iteration, whose coupled Lyapunov equations
are solved directly (LU) or, above ``DIRECT_LIMIT`` unknowns, by preconditioned GMRES.

**The step.**  Write R_γ(X) for the right-hand side of condition 2 and (F(X), K_w(X)) for its
saddle-point gains.  At an iterate X_k put Ã_i = A_i + B_iF_i + W_iK_w,i (gains at X_k),
Res_k = R_γ(X_k) − X_k and S_i = R_i + B_iᵀE_i(X_k)B_i.  Substituting u = F x + ũ,
w = K_w x + w̃ into the game at X_k + Z shows that Z = X* − X_k solves a game Riccati with
state matrix Ã, constant term Res_k and weight R̄_i(X_k); freezing the disturbance part
(w̃ = 0) leaves the H2 coupled Riccati

    Z_i = Res_k,i + Ã_iᵀE_i(Z)Ã_i − Ã_iᵀE_i(Z)B_i (S_i + B_iᵀE_i(Z)B_i)⁻¹ B_iᵀE_i(Z)Ã_i,   (★)

whose stabilizing solution Z_k gives X_{k+1} = X_k + Z_k.  Because max over w̃ is at least
the value at w̃ = 0, the new residual is Res_{k+1} = minmax(Z_k) − min(Z_k)|_{w̃=0} ⪰ 0.

**What is relied on** — the discrete-time, Markov-jump analogue of Theorem 3.1 of Lanzon et
al., taken here as a working hypothesis (not proven in full; for discrete-time stochastic
game Riccati equations and iterations on them cf. Dragan, Morozan & Stoica, *Mathematical
Methods in Robust Control of Discrete-Time Linear Stochastic Systems*, Springer 2010).  Let
Q̄_i = [[Q_i, L_i], [L_iᵀ, R_i]] ⪰ 0 with R_i ≻ 0, and suppose the game equations have a
stabilizing solution X* (condition 1 at X*, r_σ of its worst-case loop < 1).  Then from any
X_0 with 0 ⪯ X_0 ⪯ X* and Res_0 ⪰ 0 (X_0 = 0, or the solution at a larger γ), every (★)
has a stabilizing solution Z_k ⪰ 0, condition 1 holds at every X_{k+1},
X_k ⪯ X_{k+1} ⪯ X*, and X_k → X*, quadratically near X*.

What is proven here: D = X* − X_k ⪰ 0 satisfies D = Res_k + minmax_k(D) ⪰ T_k(D) for the
monotone right-hand side T_k of (★), so every value iterate of (★) from 0, and their limit
(the smallest solution of (★)), stays ⪯ D; Kleinman's limit is the stabilizing (largest)
solution, equal to the smallest when (★) has one positive semidefinite solution.  Hence the
refusal: an iterate that is a lower bound of X* and violates condition 1 (a pivot of
R̄_i(X_{k+1}) of the wrong sign) proves that γ has no stabilizing solution, as for the value
iteration.  Not converging within ``max_iter`` or ``STALL_LIMIT`` is not a proof, but counts
as infeasible in the γ search exactly as the value iteration's ``max_iter`` does; the γ the
search returns is always one where conditions 1–3 were verified.

**What is checked at run time** (a violation ends the solve with ``converged`` False):
condition 1 at every iterate (by the eigenvalues of γ²I − W_iᵀE_i(X)W_i, as
:func:`synth.solvers.mjls.hinf_update` does), the mean-square stability of every closed loop
whose Lyapunov equation Kleinman solves, finite iterates.  Mean-square stability is *proven*
for a loop before its Lyapunov solve is used (:func:`mean_square_stable`): a Y with Y ≻ 0
and Y − ℒ(Y) ≻ 0, both evaluated on the Y computed, implies r_σ(ℒ) < 1 (Costa, Fragoso &
Marques 2005, Thm 3.9), whether that Y came from the LU (then Y − ℒ(Y) = I up to rounding)
or from a rough GMRES solve of Y = ℒ(Y) + I; the GMRES iterates are never trusted for it.
A loop for which no such Y is found is treated as not stabilizing (value steps instead),
which costs speed, never soundness.  Condition 3 and the residual are verified
afterwards by :func:`synth.solvers.mjls.hinf_conditions`, as for
the value iteration.  When Ã is not mean-square stable (always at X_0 = 0 unless A is, and
at some iterates of a γ below γ*), Kleinman has no stabilizing start and the step is
instead ``VALUE_STEPS`` steps of the value iteration of (★) from 0
(:func:`synth.solvers.mjls.h2_riccati`).  Those iterates Ẑ satisfy Ẑ ⪯ D and T_k(Ẑ) ⪰ Ẑ,
so X_k + Ẑ is again a lower bound of X* with R_γ(X_k + Ẑ) ⪰ X_k + Ẑ at any number of
steps, converged or not.

**Stopping rule:** the module docstring of :mod:`synth.solvers.mjls`: the first iterate X
whose relative residual max_i ‖R_γ,i(X) − X_i‖_max / max(1, max_i ‖R_γ,i(X)‖_max) ≤ ``tol``.
Kleinman's inner loop stops when the residual of (★) at its iterate is below
``tol`` · max(1, ‖R_γ(X_k)‖_max).  Each γ first takes :func:`value_steps_first` steps of the
value iteration (:func:`recursive_hinf`).

Cost: up to ``DIRECT_LIMIT`` unknowns N·n(n+1)/2 each Kleinman step factors the square
matrix of the coupled Lyapunov operator on the upper triangles (:class:`CoupledLyapunov`,
cubic in N); above it :class:`IterativeLyapunov` runs restarted GMRES on the operator
Y ↦ Y − ℒ(Y) (one E_i(·) product and two n×n products per mode per step), preconditioned by
the per-mode Stein equations Y_i − p_iiAcl_iᵀY_iAcl_i = C_i (block Jacobi on the Kronecker
form).  GMRES's stopping rule, ``GMRES_FRACTION`` · Kleinman's tolerance on the 2-norm
residual (or a restart that no longer halves it), is a stopping rule only: Kleinman's own
residual test of (★) decides whether a step is accepted.  Measured (``benchmarks/bench_mjls.py
--hinf``, n = 6): 18–25 operator products per solve on H2 loops and on worst-case loops with
r_σ up to 0.97, at N = 24, 48 and 129 (``docs/performance.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth.solvers import mjls as core
from synth.solvers.krylov import gmres

#: Largest number of unknowns N·n(n+1)/2 of the coupled Lyapunov solve factored densely;
#: GMRES above.  Measured on the γ search of ``benchmarks/bench_mjls.py --hinf`` (n = 6, rtol
#: 1e-6, CPU): the two equal within 4 % at 84–336 unknowns (N = 4–16), GMRES 0.74× the LU
#: at 504 (N = 24) and 0.28× at 1008 (N = 48); the LU alone costs 14 ms at 504, 60 ms at
#: 1008 and 0.9 s at 2709 unknowns (N = 129) against 5–35 ms for a GMRES solve.
DIRECT_LIMIT = 400
#: Value-iteration steps of (★) taken when Ã is not mean-square stable (any number keeps
#: the iterate a lower bound with R_γ(X) ⪰ X; the next step tries Kleinman again).
VALUE_STEPS = 25
#: Value-iteration steps of the game taken before the recursion starts, per unknown of the
#: Lyapunov solve (a factorization of u unknowns costs about u/10 value steps, measured at
#: N = 2, 24, 48 with n = 6).  Tuned on the γ search of ``benchmarks/bench_mjls.py --hinf``
#: to rtol 1e-6: CPU 0.39, 0.35, 0.48, 0.68 s at N = 2 and 9.2, 6.9, 8.0, 9.7 s at N = 24
#: for 0, 0.25, 0.5, 2 steps per unknown (load ≈ 11).
VALUE_FIRST_PER_UNKNOWN = 0.25
#: Value steps taken first with the GMRES solve of :class:`IterativeLyapunov` (a Kleinman
#: step there costs a few dozen operator products, not a factorization).
VALUE_FIRST_ITERATIVE = 50
#: Steps without a stabilizing start after which a γ is given up (``converged`` False, as
#: when ``max_iter`` runs out).  Not a proof of infeasibility: at every feasible γ measured
#: (within 1e-9 of γ*, warm or cold start) Ã was mean-square stable at every iterate but
#: X_0 = 0; below γ* the iterates creep up at the value iteration's rate instead.
STALL_LIMIT = 30
#: Kleinman steps allowed per H2 sub-problem (it converges quadratically from the first).
KLEINMAN_MAX = 60
#: :func:`gmres`: relative 2-norm residual of the stability test's solve, the Krylov
#: dimension per restart and the restarts allowed.
ROUGH_RTOL = 1e-3
GMRES_RESTART = 40
GMRES_MAXITER = 20
#: A Kleinman solve by :func:`gmres` stops at this fraction of Kleinman's own tolerance.
GMRES_FRACTION = 0.1


@dataclass(frozen=True)
class CoupledLyapunov:
    """The coupled Lyapunov operator Y_i ↦ Y_i − Acl_iᵀE_i(Y)Acl_i on the upper triangles
    of Y (N·n(n+1)/2 unknowns), LU-factored; :meth:`solve` gives the Y with
    Y_i = Acl_iᵀE_i(Y)Acl_i + C_i for symmetric C."""

    lu: tuple
    n: int
    rows: np.ndarray
    cols: np.ndarray
    Acl: np.ndarray
    P: np.ndarray

    @classmethod
    def factor(cls, Acl: np.ndarray, P: np.ndarray) -> "CoupledLyapunov":
        N, n = Acl.shape[0], Acl.shape[1]
        rows, cols = np.triu_indices(n)
        # (AᵀYA)_ac = Σ_bd A_ba Y_bd A_dc; Y_bd = y of the pair (min, max) of (b, d)
        K = np.einsum("iba,idc->iacbd", Acl, Acl)[:, rows, cols]        # (N, s, n, n)
        fold = K + np.swapaxes(K, -1, -2)
        fold[..., np.arange(n), np.arange(n)] *= 0.5                    # diagonal counted once
        Kv = fold[:, :, rows, cols]                                     # (N, s, s)
        s = rows.size
        M = -(P[:, None, :, None] * Kv[:, :, None, :]).reshape(N * s, N * s)
        M[np.diag_indices(N * s)] += 1.0
        return cls(scipy.linalg.lu_factor(M, check_finite=False), n, rows, cols, Acl, P)

    def solve(self, C: np.ndarray, *, atol: float | None = None) -> np.ndarray:
        """Y (…, N, n, n) for a stack C (…, N, n, n) of symmetric right-hand sides (``atol``
        is for the interface of :class:`IterativeLyapunov`: the LU solve is always exact)."""
        lead = C.shape[:-3]
        N = C.shape[-3]
        rhs = C[..., self.rows, self.cols].reshape(*lead, -1)
        y = scipy.linalg.lu_solve(self.lu, np.moveaxis(rhs, -1, 0), check_finite=False)
        y = np.moveaxis(y, 0, -1).reshape(*lead, N, -1)
        Y = np.zeros(C.shape)
        Y[..., self.rows, self.cols] = y
        Y[..., self.cols, self.rows] = y
        return Y


def lyapunov_map(Acl: np.ndarray, P: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """ℒ_i(Y) = Acl_iᵀE_i(Y)Acl_i of every mode (the operator of Costa et al., Sect. 3.2)."""
    return np.swapaxes(Acl, -1, -2) @ core.expectation(P, Y) @ Acl


@dataclass(frozen=True)
class IterativeLyapunov:
    """The coupled Lyapunov equation Y_i = Acl_iᵀE_i(Y)Acl_i + C_i by :func:`synth.solvers.krylov.gmres` on the
    N·n² unknowns, right-hand side symmetric.

    Preconditioner: the per-mode Stein equations with the diagonal term only,
    Y_i − p_ii Acl_iᵀY_iAcl_i = C_i, i.e. block Jacobi on the Kronecker form (N inverses of
    n²×n² matrices, ``block_inverse``), computed for the first loop of a Kleinman solve and
    kept for its later steps.  When Acl is mean-square stable so is every
    p_ii Acl_iᵀ(·)Acl_i (a diagonal part of a positive operator has no larger spectral
    radius), so the blocks are invertible there.  ``matvecs`` counts the
    operator products of every solve (for the benchmark).
    """

    Acl: np.ndarray
    P: np.ndarray
    block_inverse: np.ndarray
    matvecs: list

    @classmethod
    def build(cls, Acl: np.ndarray, P: np.ndarray,
              previous: "IterativeLyapunov | None" = None) -> "IterativeLyapunov | None":
        """The operator and its preconditioner; None when a diagonal block is singular or
        not finite (then Acl is not mean-square stable, or barely).  With ``previous`` (the
        operator of the Kleinman step before, a nearby loop) its preconditioner is kept:
        any invertible one leaves the solution and the residual tests as they are."""
        if previous is not None:
            return cls(Acl, P, previous.block_inverse, previous.matvecs)
        N, n = Acl.shape[0], Acl.shape[1]
        K = np.einsum("iba,idc->iacbd", Acl, Acl).reshape(N, n * n, n * n)
        blocks = np.eye(n * n) - np.diagonal(P)[:, None, None] * K
        try:
            inverse = np.linalg.inv(blocks)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(inverse)):
            return None
        return cls(Acl, P, inverse, [])

    def solve(self, C: np.ndarray, *, atol: float | None = None) -> np.ndarray:
        """Y (N, n, n) for a symmetric C (N, n, n) to the 2-norm residual ``atol`` over the
        N·n² entries (None: ``ROUGH_RTOL`` · ‖C‖, enough for the stability test).  The
        caller judges Y by its own residual (Kleinman's (★), the inequalities of
        :func:`mean_square_stable`), not by the solve's."""
        N, n = C.shape[0], C.shape[1]

        def apply(v):
            self.matvecs[-1] += 1
            Y = v.reshape(N, n, n)
            return (Y - lyapunov_map(self.Acl, self.P, Y)).reshape(-1)

        def precondition(v):
            return (self.block_inverse @ v.reshape(N, n * n, 1)).reshape(-1)

        self.matvecs.append(0)
        b = C.reshape(-1)
        if atol is None:
            atol = ROUGH_RTOL * float(np.linalg.norm(b))
        y = gmres(apply, b, precondition(b), atol, restart=GMRES_RESTART,
                  max_restarts=GMRES_MAXITER, precondition=precondition)
        return core._sym(y.reshape(N, n, n))


def lyapunov_operator(Acl: np.ndarray, P: np.ndarray,
                      previous=None) -> "CoupledLyapunov | IterativeLyapunov | None":
    """The direct solve up to ``DIRECT_LIMIT`` unknowns N·n(n+1)/2, GMRES above it (None:
    the preconditioner of :class:`IterativeLyapunov` does not exist); ``previous``: the
    operator of the Kleinman step before, whose preconditioner GMRES reuses."""
    N, n = Acl.shape[0], Acl.shape[1]
    if N * n * (n + 1) // 2 <= DIRECT_LIMIT:
        return CoupledLyapunov.factor(Acl, P)
    return IterativeLyapunov.build(Acl, P, previous)


def lyapunov_solve_kind(N: int, n: int) -> str:
    """``direct`` or ``iterative``: the coupled Lyapunov solve :func:`lyapunov_operator` takes."""
    return "direct" if N * n * (n + 1) // 2 <= DIRECT_LIMIT else "iterative"


def mean_square_stable(op: "CoupledLyapunov | IterativeLyapunov") -> bool:
    """Whether op's loop is proven mean-square stable: a Y ≻ 0 with Y − ℒ(Y) ≻ 0.

    Y is the (rough, for GMRES) solution of Y = ℒ(Y) + I; the two inequalities are
    evaluated on that Y directly, so the proof does not rest on the solve's accuracy: for
    the positive operator ℒ they give ℒ(Y) ⪯ (1 − 1/λ_max(Y)) Y, hence ℒᵏ(Y) → 0 and
    r_σ(ℒ) < 1 (Costa, Fragoso & Marques 2005, Thm 3.9).  False means "not proven" (the
    solve failed or its Y misses an inequality), which the recursion treats as unstable."""
    N, n = op.Acl.shape[0], op.Acl.shape[1]
    Y = op.solve(np.tile(np.eye(n), (N, 1, 1)))
    if not np.all(np.isfinite(Y)):
        return False
    gap = core._sym(Y - lyapunov_map(op.Acl, op.P, Y))
    return bool(np.min(np.linalg.eigvalsh(Y)) > 0 and np.min(np.linalg.eigvalsh(gap)) > 0)


@dataclass(frozen=True)
class H2Step:
    """The stabilizing solution Z of (★), the Lyapunov solves it took (0: value iteration)."""

    Z: np.ndarray
    solves: int


def kleinman(A, B, C, S, P, tol: float) -> H2Step | None:
    """The stabilizing solution of the coupled H2 Riccati (★) (state matrix A, constant C,
    input weight S, no cross weight) by Kleinman's iteration from the gain 0: solve
    Z = AclᵀE(Z)Acl + C + FᵀSF for Acl = A + BF, then F = −(S + BᵀE(Z)B)⁻¹BᵀE(Z)A, until
    the residual of (★) at Z is at most ``tol`` (so no factorization is spent only to see
    the step vanish).  None when a gain on the way (the first one, 0, included) is not
    mean-square stabilizing or an iterate is not finite."""
    N = A.shape[0]
    F = np.zeros((N, B.shape[2], A.shape[1]))
    no_cross = np.zeros(B.shape)
    op = None
    for j in range(1, KLEINMAN_MAX + 1):
        op = lyapunov_operator(A + B @ F, P, op)
        if op is None or not mean_square_stable(op):
            return None
        Z = op.solve(C + np.swapaxes(F, -1, -2) @ S @ F, atol=GMRES_FRACTION * tol)
        if not np.all(np.isfinite(Z)):
            return None
        TZ, F = core.h2_update(A, B, C, S, no_cross, P, Z)
        if np.max(np.abs(TZ - Z)) <= tol:
            return H2Step(Z, j)
    return None


def value_steps_first(N: int, n: int) -> int:
    """Value steps before the recursion: ``VALUE_FIRST_PER_UNKNOWN`` · N·n(n+1)/2 with the
    direct Lyapunov solve, ``VALUE_FIRST_ITERATIVE`` with GMRES."""
    if lyapunov_solve_kind(N, n) == "iterative":
        return VALUE_FIRST_ITERATIVE
    return int(VALUE_FIRST_PER_UNKNOWN * N * n * (n + 1) / 2)


def recursive_hinf(A, B, W, Q, R, L, P, gamma: float, *, tol: float, max_iter: int,
                   X0: np.ndarray | None = None) -> core.CoupledRiccati:
    """Conditions 1–2 of Sect. 6.4.2 at a fixed γ by the recursion of the module docstring.

    Same arguments, stopping rule and result as :func:`synth.solvers.mjls.hinf_riccati`
    (``iterations``: the value steps plus the recursion's steps; ``method``
    ``recursive/direct`` or ``recursive/iterative``, :func:`lyapunov_solve_kind`); ``X0``
    must satisfy 0 ⪯ X0 ⪯ X* and R_γ(X0) ⪰ X0, which holds for 0 and for the solution at
    any larger γ.  The first :func:`value_steps_first` steps are those of the value
    iteration: far from γ* they meet ``tol`` or violate condition 1 on their own; their last
    iterate is a lower bound with R_γ(X) ⪰ X, a valid start of the recursion.
    """
    label = "recursive/" + lyapunov_solve_kind(A.shape[0], A.shape[1])

    def result(F, X, k, residual, converged, K_w):
        return core.CoupledRiccati(F, X, k, residual, converged, K_w, label)

    first = value_steps_first(A.shape[0], A.shape[1])
    value = core.hinf_riccati(A, B, W, Q, R, P, gamma, L, tol=tol, X0=X0, method="value",
                              max_iter=min(first, max_iter))
    if value.converged or value.iterations < first or max_iter <= first:
        # solved, or refused (condition 1), by value steps alone
        return result(value.F, value.X, value.iterations, value.residual, value.converged,
                      value.K_w)
    X, done = value.X, value.iterations
    Bt = np.swapaxes(B, -1, -2)
    residual, stalled = np.inf, 0
    for k in range(done + 1, max_iter + 1):
        up = core.hinf_update(A, B, W, Q, R, L, P, gamma, X)
        scale = max(1.0, float(np.max(np.abs(up.X))))
        residual = float(np.max(np.abs(up.X - X))) / scale
        if not (up.condition1 > 0 and np.isfinite(residual) and scale < core.DIVERGED):
            return result(up.F, X, k, residual, False, up.K_w)
        if residual <= tol:
            return result(up.F, X, k, residual, True, up.K_w)
        At = A + B @ up.F + W @ up.K_w
        C = core._sym(up.X - X)
        S = R + Bt @ core.expectation(P, X) @ B
        step = kleinman(At, B, C, S, P, tol * scale)
        if step is None:            # 0 does not stabilize Ã: a few value steps of (★) from 0
            stalled += 1
            if stalled > STALL_LIMIT:
                return result(up.F, X, k, residual, False, up.K_w)
            step = H2Step(core.h2_riccati(At, B, C, S, P, tol=tol, max_iter=VALUE_STEPS).X, 0)
        X = X + step.Z
    up = core.hinf_update(A, B, W, Q, R, L, P, gamma, X)
    return result(up.F, X, max_iter, residual, False, up.K_w)
