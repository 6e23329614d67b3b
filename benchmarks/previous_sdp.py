"""The structured interior-point method as it was before issue 14's synthesis pass (baseline of
benchmarks/bench_lpv_ipm.py): one pass of the Schur complement over all blocks, dense Σ v_i F_i,
block eigenvalues for every step length.

Original module docstring follows.

A primal–dual interior-point method for LMI problems with few variables and many small blocks.

The gridded LPV problems of Sect. 3.4 have tens of decision variables and hundreds of small
dense LMIs.  A general conic solver (Clarabel) factors one sparse KKT system holding a dense
s(s+1)/2-square scaling block per LMI; the classical SDP approach (SeDuMi, SDPT3, LMI Lab)
instead forms the m×m Schur complement of the Newton system directly, which for these
shapes is a few batched matrix products and one GEMM per iteration.  No maintained Python
solver does that robustly (CVXOPT declares the Sect. 3.5.3 problem infeasible), hence this
module.  It is deliberately minimal: it converges to the requested tolerances, or stalls at
a strictly feasible point it reports as inaccurate, or says it failed, and the caller then
falls back to Clarabel; infeasibility is left to Clarabel to decide.

Problem (one batch of K equal-size blocks per group):

    min cᵀv   s.t.   S_k(v) = F0_k + Σ_i v_i F_ik ⪰ 0   for every block k,

with dual  max -Σ ⟨F0_k, Z_k⟩  s.t.  Σ_k ⟨F_ik, Z_k⟩ = c_i,  Z_k ⪰ 0.  The search direction is
the HKM one (Helmberg–Kojima–Monteiro), with Mehrotra's predictor–corrector and an
infeasible start as in SDPT3 (Toh, Todd, Tütüncü).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits


class BlockBatch:
    """K symmetric s×s affine blocks S_k(v) = F0_k + Σ_i v_i F_ik.

    ``F0`` is (K, s, s); the coefficients are kept in the two layouts the iteration
    multiplies with: ``flat`` (m, K·s·s) for Σ v_i F_i, the adjoint and the Schur GEMM, and
    ``rows`` (K, s, m·s) (entry [k, a, i·s + b] = F_ik[a, b]) for the left products Z_k F_ik.
    """

    def __init__(self, F0: np.ndarray, F: np.ndarray):
        """``F0`` (K, s, s), ``F`` (K, m, s, s)."""
        K, m, s, _ = F.shape
        self.F0 = np.ascontiguousarray(F0, float)
        self.flat = np.ascontiguousarray(np.moveaxis(F, 1, 0)).reshape(m, K * s * s)
        self.rows = np.ascontiguousarray(np.moveaxis(F, 1, 2)).reshape(K, s, m * s)
        self.K, self.m, self.s = K, m, s

    def apply(self, v: np.ndarray) -> np.ndarray:
        """Σ_i v_i F_ik per block: (K, s, s)."""
        return (v @ self.flat).reshape(self.K, self.s, self.s)

    def adjoint(self, W: np.ndarray) -> np.ndarray:
        """(Σ_k ⟨F_ik, W_k⟩)_i."""
        return self.flat @ W.reshape(-1)

    def schur(self, R: np.ndarray, Lz: np.ndarray) -> np.ndarray:
        """M_ij = Σ_k tr(F_ik S_k⁻¹ F_jk Z_k) for S⁻¹ = RᵀR, Z = Lz Lzᵀ.

        It equals Σ_k ⟨G_ik, G_jk⟩ with G_ik = R_k F_ik Lz_k, so M = G Gᵀ: symmetric
        positive semidefinite by construction, and one SYRK.
        """
        K, m, s = self.K, self.m, self.s
        G = ((R @ self.rows).reshape(K, s * m, s) @ Lz).reshape(K, s, m, s)
        G = np.ascontiguousarray(G.transpose(2, 0, 1, 3)).reshape(m, -1)
        return G @ G.T


#: Fraction of the step to the boundary taken (0.95 needed the fewest iterations on the
#: Sect. 3.5.3 and Wu96 problems among 0.95–0.995).
STEP_FRACTION = 0.95
#: Iterates this large mean an infeasible or unbounded problem (left to Clarabel to tell).
DIVERGED = 1e14
#: Iterations without a 10 % smaller objective gap, at vanishing complementarity and
#: residuals, after which the point is returned as "inaccurate".
STALL_ITERATIONS = 5


@dataclass(frozen=True)
class IPMResult:
    """``v`` at convergence (None otherwise), the reason, iterations, final measures."""

    v: np.ndarray | None
    status: str
    iterations: int
    gap: float
    primal_infeasibility: float
    dual_infeasibility: float
    #: Today's resumable state of a stopped solve (``sdp.IPMState``): never, here.
    state: None = None


def batches_from_rows(groups, eps, fixed: dict[int, float]) -> list[BlockBatch]:
    """Blocks of the LMIs ``mat(rows @ [1; v]) ⪰ ε I`` (the layout of ``lmi_core.lmi_groups``)
    in the variables not in ``fixed`` (index -> value), which are substituted."""
    out = []
    for (rows, K, s), e in zip(groups, eps):
        T = rows.reshape(K, s, s, -1)
        free = [i for i in range(T.shape[-1] - 1) if i not in fixed]
        F0 = T[..., 0] - e * np.eye(s)
        for i, value in fixed.items():
            F0 = F0 + value * T[..., i + 1]
        out.append(BlockBatch(F0, np.moveaxis(T[..., [i + 1 for i in free]], -1, 1)))
    return out


def bound_batch(bounds, nv: int) -> BlockBatch | None:
    """1×1 blocks v_i - lo ≥ 0 and hi - v_i ≥ 0 for (index, lo, hi) bounds (None: absent)."""
    f0, coef = [], []
    for i, lo, hi in bounds:
        for sign, lim in ((1.0, lo), (-1.0, hi)):
            if lim is not None:
                row = np.zeros(nv)
                row[i] = sign
                f0.append(-sign * lim)
                coef.append(row)
    if not f0:
        return None
    return BlockBatch(np.array(f0).reshape(-1, 1, 1), np.array(coef).reshape(-1, nv, 1, 1))


def _sym(W: np.ndarray) -> np.ndarray:
    return 0.5 * (W + np.swapaxes(W, -1, -2))


def _max_step(L_inv: np.ndarray, dS: np.ndarray) -> float:
    """Largest α (capped at 1e6) with S + α dS ⪰ 0 for every block, S = LLᵀ ≻ 0."""
    lam = np.linalg.eigvalsh(_sym(L_inv @ dS @ np.swapaxes(L_inv, -1, -2)))[..., 0].min()
    return 1e6 if lam >= -1e-6 else -1.0 / lam


def solve_lmi(batches: list[BlockBatch], c: np.ndarray, *, gap_tol: float = 1e-8,
              feas_tol: float = 1e-8, max_iter: int = 80) -> IPMResult:
    """Minimize cᵀv subject to every block of ``batches`` being positive semidefinite.

    Residuals are measured relative to the size of the data and of the iterate (Clarabel's
    measures); the gap both as the complementarity Σ⟨S_k, Z_k⟩ and as the difference of the
    objectives, each relative to max(1, min(|primal|, |dual|)).  "optimal": residuals below
    ``feas_tol`` and both gaps below ``gap_tol``.  Near an infimum (|v| → ∞) the dual
    residual has a rounding floor that keeps the objectives apart although the
    complementarity vanishes; once that gap stops shrinking the iterate is returned as
    "inaccurate" (a strictly feasible point, every S_k ≻ 0, whose objective is an upper
    bound only).  Otherwise ``v`` is None.
    """
    m = c.size
    n_total = sum(b.K * b.s for b in batches)
    norm_c = float(np.max(np.abs(c)))
    norm_f0 = max(float(np.max(np.abs(b.F0))) for b in batches)
    # SDPT3's starting point: scaled identities large enough for the data.
    S, Z = [], []
    for b in batches:
        s = b.s
        norms = np.linalg.norm(b.flat, axis=1)
        eta = max(10.0, np.sqrt(s), float(np.linalg.norm(b.F0)), float(norms.max()))
        xi = max(10.0, np.sqrt(s), s * float(np.max((1.0 + np.abs(c)) / (1.0 + norms))))
        S.append(np.broadcast_to(eta * np.eye(s), b.F0.shape).copy())
        Z.append(np.broadcast_to(xi * np.eye(s), b.F0.shape).copy())
    v = np.zeros(m)
    gap = pinf = dinf = np.inf
    best_gap, stalled_for, close = np.inf, 0, False

    def stop(status: str, it: int) -> IPMResult:
        if status != "optimal" and close:
            status = "inaccurate"
        return IPMResult(v if status in ("optimal", "inaccurate") else None, status, it, gap,
                         pinf, dinf)

    for it in range(max_iter):
        rp = [b.F0 + b.apply(v) - Sk for b, Sk in zip(batches, S)]
        rd = c - sum(b.adjoint(Zk) for b, Zk in zip(batches, Z))
        pobj = float(c @ v)
        dobj = -float(sum(np.sum(b.F0 * Zk) for b, Zk in zip(batches, Z)))
        complementarity = sum(np.sum(Sk * Zk) for Sk, Zk in zip(S, Z))
        size_v = float(np.max(np.abs(v)))
        size_s = max(float(np.max(np.abs(Sk))) for Sk in S)
        size_z = max(float(np.max(np.abs(Zk))) for Zk in Z)
        if not max(size_v, size_s, size_z) < DIVERGED:     # also catches inf and nan
            close = False
            return stop("diverged", it)
        pinf = max(float(np.max(np.abs(r))) for r in rp) / max(1.0, norm_f0 + size_v + size_s)
        dinf = float(np.max(np.abs(rd))) / max(1.0, norm_c + size_v + size_z)
        scale = max(1.0, min(abs(pobj), abs(dobj)))
        gap = abs(pobj - dobj) / scale
        close = complementarity / scale < gap_tol and pinf < feas_tol and dinf < feas_tol
        if close and gap < gap_tol:
            return stop("optimal", it)
        if close:
            stalled_for = stalled_for + 1 if gap > 0.9 * best_gap else 0
            best_gap = min(best_gap, gap)
            if stalled_for >= STALL_ITERATIONS:
                return stop("inaccurate", it)
        mu = complementarity / n_total
        try:
            LS_inv = [np.linalg.inv(np.linalg.cholesky(Sk)) for Sk in S]   # S, Z ≻ 0 or raise
            LZ = [np.linalg.cholesky(Zk) for Zk in Z]
            LZ_inv = [np.linalg.inv(L) for L in LZ]
            S_inv = [np.swapaxes(Li, -1, -2) @ Li for Li in LS_inv]
            M = sum(b.schur(Li, L) for b, Li, L in zip(batches, LS_inv, LZ))
            chol = sla.cho_factor(M + 1e-15 * np.max(np.abs(np.diag(M))) * np.eye(m))
        except (np.linalg.LinAlgError, sla.LinAlgError):
            return stop("numerical_failure", it)

        def direction(Rc_term):
            """(Δv, ΔS, ΔZ) for S⁻¹R_c = Rc_term (per block)."""
            h = -rd + sum(b.adjoint(T - Si @ r @ Zk)
                          for b, T, Si, r, Zk in zip(batches, Rc_term, S_inv, rp, Z))
            dv = sla.cho_solve(chol, h)
            dS = [b.apply(dv) + r for b, r in zip(batches, rp)]
            dZ = [_sym(T - Si @ d @ Zk) for T, Si, d, Zk in zip(Rc_term, S_inv, dS, Z)]
            return dv, dS, dZ

        def steps(dS, dZ):
            ap = min(_max_step(Li, d) for Li, d in zip(LS_inv, dS))
            ad = min(_max_step(Li, d) for Li, d in zip(LZ_inv, dZ))
            return ap, ad

        # Predictor (σ = 0): S⁻¹R_c = -Z.
        dv, dS, dZ = direction([-Zk for Zk in Z])
        ap, ad = steps(dS, dZ)
        ap, ad = min(1.0, ap), min(1.0, ad)
        mu_aff = sum(np.sum((Sk + ap * a) * (Zk + ad * b))
                     for Sk, a, Zk, b in zip(S, dS, Z, dZ)) / n_total
        sigma = min(1.0, max(0.0, mu_aff / mu)) ** 3
        # Corrector: S⁻¹R_c = σμS⁻¹ - Z - S⁻¹ΔS_aff ΔZ_aff.
        terms = [sigma * mu * Si - Zk - Si @ a @ b for Si, Zk, a, b in zip(S_inv, Z, dS, dZ)]
        dv, dS, dZ = direction(terms)
        ap, ad = steps(dS, dZ)
        ap, ad = min(1.0, STEP_FRACTION * ap), min(1.0, STEP_FRACTION * ad)
        if max(ap, ad) < 1e-9:
            return stop("stalled", it)
        v = v + ap * dv
        S = [Sk + ap * d for Sk, d in zip(S, dS)]
        Z = [Zk + ad * d for Zk, d in zip(Z, dZ)]
    return stop("max_iterations", max_iter)


def minimize(groups, eps, nv: int, cost: np.ndarray, bounds, rescale=None, start=None,
             **tolerances) -> IPMResult:
    """min cost·v s.t. mat(rows_g @ [1; v]) ⪰ ε_g I per group and (index, lo, hi) box bounds.

    The form of ``synth.solvers.lmi_core.cvx_problem``; variables with lo == hi are substituted
    (an equality has no interior for the method to start from).  ``rescale`` (today's early
    stop of a solve whose margin is too small for its point) is accepted and ignored: the
    previous method solved such a solve to the end, and the caller then re-solved; so
    ``start`` (today's state of a stopped solve to run on from) is always None here.
    """
    assert start is None, "the previous method never stops a solve to be run on"
    fixed = {i: lo for i, lo, hi in bounds if lo is not None and lo == hi}
    free = [i for i in range(nv) if i not in fixed]
    position = {i: k for k, i in enumerate(free)}
    box = bound_batch([(position[i], lo, hi) for i, lo, hi in bounds if i not in fixed],
                      len(free))
    batches = batches_from_rows(groups, eps, fixed) + ([box] if box is not None else [])
    # One BLAS thread: multithreaded OpenBLAS sums in an order that depends on the thread
    # count, and an interior-point path amplifies the last bits (the same spec must give the
    # same numbers on every machine); the products here are too small to gain from threads.
    with threadpool_limits(limits=1, user_api="blas"):
        res = solve_lmi(batches, cost[free], **tolerances)
    if res.v is None:
        return res
    v = np.zeros(nv)
    v[list(fixed)] = list(fixed.values())
    v[free] = res.v
    return dataclasses.replace(res, v=v)
