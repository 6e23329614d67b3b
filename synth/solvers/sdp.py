"""A primal–dual interior-point method for LMI problems with few variables and many small blocks.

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
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from threadpoolctl import ThreadpoolController


#: Largest fraction of nonzero coefficients at which a batch's products go sparse.
SPARSE_DENSITY = 0.25
#: Bytes of G = R F Lz (or W = S⁻¹ F Z) per chunk of blocks in :meth:`BlockBatch.schur`
#: (within a core's L2 cache).
SCHUR_CHUNK_BYTES = 2 ** 20


@dataclass(frozen=True)
class Congruence:
    """The coefficients of M symmetric n×n matrix variables V_i = Σ_p v_ip E_p in a batch.

    The coordinates v_ip are the batch's variables ``start`` + i·npx + p (npx = len(basis));
    at block k their coefficient is

        F_ip,k = Σ_t a_t[k, i] (A_t,k E_p B_t,kᵀ + B_t,k E_p A_t,kᵀ),

    ``terms`` = ((a_t (K, M), index of A_t, index of B_t), …) into ``factors`` ((K, s, n)
    each).  The gridded LPV LMIs have this form (X(ρ) = Σ φ_i(ρ) X_i enters as ÂX + XÂᵀ, Ẋ,
    C̃X), and their Schur complement is then a few n×n products per block and one GEMM
    (:meth:`BlockBatch.schur`).
    """

    start: int
    basis: np.ndarray
    factors: tuple[np.ndarray, ...]
    terms: tuple[tuple[np.ndarray, int, int], ...]

    @property
    def size(self) -> int:
        """M·npx, the number of coordinates."""
        return self.terms[0][0].shape[1] * self.basis.shape[0]


def _kron_plan(c: Congruence) -> list[tuple[float, int, int, tuple, tuple]]:
    """(coefficient, term t, term u, S-key, Z-key) of the Kronecker form of the Schur complement.

    For terms t = (a, A, B), u = (b, C, D), tr(Sym(A E_p Bᵀ) S⁻¹ Sym(C E_q Dᵀ) Z) is the sum of
    tr(E_p P E_q Q) over (P, Q) = (BᵀS⁻¹C, DᵀZA), (BᵀS⁻¹D, CᵀZA), (AᵀS⁻¹C, DᵀZB),
    (AᵀS⁻¹D, CᵀZB); a key (x, y) is factors[x]ᵀ(·)factors[y].  Equal entries are merged.
    """
    plan: dict[tuple, float] = {}
    for t, (_, A, B) in enumerate(c.terms):
        for u, (_, C, D) in enumerate(c.terms):
            for key in (((B, C), (D, A)), ((B, D), (C, A)), ((A, C), (D, B)), ((A, D), (C, B))):
                plan[(t, u) + key] = plan.get((t, u) + key, 0.0) + 1.0
    return [(coef, t, u, sk, zk) for (t, u, sk, zk), coef in plan.items()]


def _csr(A: np.ndarray):
    """A as a CSR matrix when at most :data:`SPARSE_DENSITY` of it is nonzero, else None.

    Built from the flat indices of the nonzeros (the arrays ``scipy.sparse.csr_array(A)``
    builds, in a third less time: it goes through COO and a two-index ``nonzero``)."""
    idx = np.flatnonzero(A)
    if idx.size > SPARSE_DENSITY * A.size:
        return None
    index = np.int32 if max(idx.size, A.shape[1]) < 2 ** 31 - 1 else np.int64
    rows, cols = np.divmod(idx, A.shape[1])
    indptr = np.zeros(A.shape[0] + 1, dtype=index)
    np.cumsum(np.bincount(rows, minlength=A.shape[0]), out=indptr[1:])
    return sp.csr_array((A.reshape(-1)[idx], cols.astype(index), indptr), shape=A.shape)


class BlockBatch:
    """K symmetric s×s affine blocks S_k(v) = F0_k + Σ_i v_i F_ik.

    ``F0`` is (K, s, s); the coefficients are kept in the two layouts the iteration
    multiplies with: ``flat`` (m, K·s·s) for Σ v_i F_i and the adjoint, and ``rows``
    (K, s, m·s) (entry [k, a, i·s + b] = F_ik[a, b]) for the block products of the Schur
    complement.  Where ``flat`` is sparse (the gridded LPV coefficients are 1–7 % nonzero),
    Σ v_i F_i, the adjoint and the Schur complement's inner products run on CSR copies of it
    (Σ v_i F_i and the adjoint 3–5× faster).
    """

    def __init__(self, F0: np.ndarray, flat: np.ndarray, congruence: Congruence | None = None):
        """``F0`` (K, s, s), ``flat`` (m, K·s·s): row i is F_1i, …, F_Ki flattened; the
        coefficients of ``congruence``'s coordinates, if given, are of its form."""
        K, s, _ = F0.shape
        m = flat.shape[0]
        self.F0 = np.ascontiguousarray(F0, float)
        self.flat = np.ascontiguousarray(flat, float)
        self.K, self.m, self.s = K, m, s
        #: Blocks per chunk of the Schur complement: about SCHUR_CHUNK_BYTES of G (or W).
        self.chunk = max(1, SCHUR_CHUNK_BYTES // (8 * m * s * s))
        self._sparse = _csr(self.flat)
        self._sparse_t = None if self._sparse is None else self._sparse.T.tocsr()
        self._general: tuple | None = None              # see _general_layouts
        self.congruence = congruence
        if congruence is not None:
            c = congruence
            self._x = np.arange(c.start, c.start + c.size)
            # The other variables with a coefficient in this batch (a variable without one
            # has a zero row and column in its Schur complement).
            rest = np.setdiff1d(np.arange(m), self._x)
            self._rest = rest[np.any(self.flat[rest] != 0.0, axis=1)]
            self._rest_rows = np.ascontiguousarray(
                self.flat[self._rest].reshape(-1, K, s, s).transpose(1, 2, 0, 3)
            ).reshape(K, s, -1)
            self._plan = _kron_plan(c)
            n = c.basis.shape[1]
            self._project = np.kron(np.eye(c.terms[0][0].shape[1]),
                                    c.basis.reshape(c.basis.shape[0], n * n).T)

    @property
    def rows(self) -> np.ndarray:
        """The (K, s, m·s) layout of the coefficients (formed on first use)."""
        return self._general_layouts()[0]

    def _general_layouts(self) -> tuple:
        """(``rows``, the CSR columns of each Schur chunk or None), formed on the first
        Schur complement in the general form: a batch in Kronecker form never needs them."""
        if self._general is None:
            K, m, s = self.K, self.m, self.s
            rows = np.ascontiguousarray(
                self.flat.reshape(m, K, s, s).transpose(1, 2, 0, 3)).reshape(K, s, m * s)
            chunks = None if self._sparse is None else [
                self._sparse[:, k0 * s * s:min(K, k0 + self.chunk) * s * s]
                for k0 in range(0, K, self.chunk)]
            self._general = (rows, chunks)
        return self._general

    def apply(self, v: np.ndarray) -> np.ndarray:
        """Σ_i v_i F_ik per block: (K, s, s)."""
        out = v @ self.flat if self._sparse is None else self._sparse_t @ v
        return out.reshape(self.K, self.s, self.s)

    def adjoint(self, W: np.ndarray) -> np.ndarray:
        """(Σ_k ⟨F_ik, W_k⟩)_i."""
        return (self.flat if self._sparse is None else self._sparse) @ W.reshape(-1)

    def schur(self, R: np.ndarray, Lz: np.ndarray, S_inv: np.ndarray,
              Z: np.ndarray) -> np.ndarray:
        """M_ij = Σ_k tr(F_ik S_k⁻¹ F_jk Z_k) for S⁻¹ = RᵀR, Z = Lz Lzᵀ.

        Dense coefficients: M = Σ_k ⟨G_ik, G_jk⟩ with G_ik = R_k F_ik Lz_k, so M = Σ G Gᵀ,
        positive semidefinite by construction.  Sparse ones: M = Σ_k ⟨F_ik, W_jk⟩ with
        W_jk = S_k⁻¹ F_jk Z_k, the inner products a CSR product (nnz·m instead of the m²·K·s²
        of G Gᵀ), symmetrized: 1.3× on the Sect. 3.5.3 problem, 1.5× on the output-feedback
        one (m = 166, s = 24, 1 % nonzero).  Either way the blocks are taken in chunks of
        about :data:`SCHUR_CHUNK_BYTES` of G (or W), so that the two products, the transpose
        and the update of a chunk stay in the cache (1.8× faster than one pass over all
        blocks on the Sect. 3.5.3 problem).
        """
        m, s = self.m, self.s
        if self.congruence is not None:
            return self._schur_congruence(S_inv, Z)
        M = np.zeros((m, m))
        sparse = self._sparse is not None
        left, right = (S_inv, Z) if sparse else (R, Lz)
        rows, chunks = self._general_layouts()
        for c, k0 in enumerate(range(0, self.K, self.chunk)):
            k1 = min(self.K, k0 + self.chunk)
            G = ((left[k0:k1] @ rows[k0:k1]).reshape(k1 - k0, s * m, s)
                 @ right[k0:k1]).reshape(k1 - k0, s, m, s)
            if sparse:                                  # rows (k, a, d), columns j
                M += chunks[c] @ np.ascontiguousarray(
                    G.transpose(0, 1, 3, 2)).reshape(-1, m)
            else:
                G = np.ascontiguousarray(G.transpose(2, 0, 1, 3)).reshape(m, -1)
                M += G @ G.T
        return 0.5 * (M + M.T) if sparse else M

    def _schur_congruence(self, S_inv: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """:meth:`schur` with the coordinates of :attr:`congruence` in Kronecker form.

        Their block is Σ over the plan's entries of Σ_k a_ki b_kj tr(E_p P_k E_q Q_k), i.e.
        Σ_{a,b,c,d} E_p[a,b] E_q[c,d] P_k[b,c] Q_k[d,a]: one GEMM over (entry, k) of
        (M n²) × (M n²), then the projection on the basis.  The other variables (columns
        W_j = S⁻¹F_jZ) and their products with every coefficient are formed as in
        :meth:`schur`.  On the Sect. 3.5.3 LMIs (n = 6, M = 3, s = 12) the block costs a
        quarter of the CPU of the general form (``benchmarks/bench_lpv_kron.py``).
        """
        c, K, m, s = self.congruence, self.K, self.m, self.s
        Mb, n = c.terms[0][0].shape[1], c.basis.shape[1]
        halves: dict[tuple, np.ndarray] = {}             # (S⁻¹ or Z) · factors[y]
        products: dict[tuple, np.ndarray] = {}

        def product(side: str, x: int, y: int) -> np.ndarray:
            key = (side, x, y)
            if key not in products:
                if (side, y) not in halves:
                    halves[side, y] = (S_inv if side == "S" else Z) @ c.factors[y]
                products[key] = np.swapaxes(c.factors[x], -1, -2) @ halves[side, y]
            return products[key]

        left = np.empty((len(self._plan), K, Mb, n, n))   # rows (entry, k), as one GEMM
        right = np.empty_like(left)
        for e, (coef, t, u, sk, zk) in enumerate(self._plan):
            np.multiply(coef * c.terms[t][0][:, :, None, None], product("S", *sk)[:, None],
                        out=left[e])
            np.multiply(c.terms[u][0][:, :, None, None], product("Z", *zk)[:, None],
                        out=right[e])
        left, right = left.reshape(-1, Mb * n * n), right.reshape(-1, Mb * n * n)
        full = (left.T @ right).reshape(Mb, n, n, Mb, n, n).transpose(0, 5, 1, 3, 2, 4)
        M = np.zeros((m, m))
        xx = self._project.T @ full.reshape(Mb * n * n, Mb * n * n) @ self._project
        M[np.ix_(self._x, self._x)] = 0.5 * (xx + xx.T)
        if self._rest.size:
            r = self._rest.size
            W = ((S_inv @ self._rest_rows).reshape(K, s * r, s) @ Z).reshape(K, s, r, s)
            W = np.ascontiguousarray(W.transpose(2, 0, 1, 3)).reshape(r, -1)
            cols = (self.flat if self._sparse is None else self._sparse) @ W.T   # (m, r)
            M[:, self._rest] = cols
            M[self._rest, :] = cols.T
            rr = cols[self._rest]
            M[np.ix_(self._rest, self._rest)] = 0.5 * (rr + rr.T)
        return M


#: Blocks whose eigenvalues are computed first in :func:`_max_step`.
STEP_CANDIDATES = 8
#: Fraction of the step to the boundary taken (0.95 needed the fewest iterations on the
#: Sect. 3.5.3 and Wu96 problems among 0.95–0.995).
STEP_FRACTION = 0.95
#: Iterates this large mean an infeasible or unbounded problem (left to Clarabel to tell).
DIVERGED = 1e14
#: Iterations without a 10 % smaller objective gap, at vanishing complementarity and
#: residuals, after which the point is returned as "inaccurate".
STALL_ITERATIONS = 5
#: Relative objective gap below which ``solve_lmi`` asks its ``rescale`` at every feasible
#: iterate whether to stop.
RESCALE_GAP = 0.1


@dataclass(frozen=True)
class IPMState:
    """Where a solve stopped by its ``rescale`` stands: the iteration, the iterate (v in the
    solver's variables, S and Z per batch) and the stall rule's record.  ``solve_lmi(...,
    start=state)`` on the same problem runs the solve on from there, with the iterates, and
    so the result, of the same solve never stopped."""

    iteration: int
    v: np.ndarray
    S: tuple[np.ndarray, ...]
    Z: tuple[np.ndarray, ...]
    best_gap: float
    stalled_for: int


@dataclass(frozen=True)
class IPMResult:
    """``v`` at convergence or at a "rescale" stop (None otherwise), the reason, iterations,
    final measures, and after a "rescale" stop the :class:`IPMState` to resume from."""

    v: np.ndarray | None
    status: str
    iterations: int
    gap: float
    primal_infeasibility: float
    dual_infeasibility: float
    state: IPMState | None = None


def batches_from_rows(groups, eps, fixed: dict[int, float]) -> list[BlockBatch]:
    """Blocks of the LMIs ``mat(rows @ [1; v]) ⪰ ε I`` (the layout of ``lmi_core.lmi_groups``)
    in the variables not in ``fixed`` (index -> value), which are substituted; a group's
    ``congruence`` attribute (:class:`Congruence`, in the whole vector's indices), if any, is
    kept unless one of its coordinates is fixed."""
    out = []
    for group, e in zip(groups, eps):
        rows, K, s = group
        free = [i for i in range(rows.shape[1] - 1) if i not in fixed]
        F0 = rows[:, 0].reshape(K, s, s) - e * np.eye(s)
        for i, value in fixed.items():
            F0 = F0 + value * rows[:, i + 1].reshape(K, s, s)
        c = getattr(group, "congruence", None)
        if c is not None and any(c.start <= i < c.start + c.size for i in fixed):
            c = None
        if c is not None:
            c = dataclasses.replace(c, start=free.index(c.start))
        out.append(BlockBatch(F0, np.ascontiguousarray(rows.T)[[i + 1 for i in free]], c))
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
    return BlockBatch(np.array(f0).reshape(-1, 1, 1), np.array(coef).T)


#: Block size from which :func:`_lower_inverse` substitutes by rows instead of calling
#: numpy's general inverse (LU with an identity right-hand side): 2.3× faster on the
#: (100, 12, 12) factors of the Sect. 3.5.3 problem, 3× on (125, 24, 24); slower below.
ROW_SUBSTITUTION_SIZE = 8


def _lower_inverse(L: np.ndarray) -> np.ndarray:
    """L_k⁻¹ for a batch of nonsingular lower-triangular blocks (K, s, s).

    From :data:`ROW_SUBSTITUTION_SIZE` on, by forward substitution on the rows of
    L X = I, batched over the blocks: row i of X is (e_i − Σ_{j<i} L_ij X_j) / L_ii, one
    batched product per row (backward stable like LAPACK's triangular inverse).
    """
    K, s, _ = L.shape
    if s < ROW_SUBSTITUTION_SIZE:
        return np.linalg.inv(L)
    X = np.zeros_like(L)
    d = 1.0 / np.diagonal(L, axis1=-2, axis2=-1)
    for i in range(s):
        row = -np.einsum("kj,kjl->kl", L[:, i, :i], X[:, :i, :]) if i else np.zeros((K, s))
        row[:, i] += 1.0
        X[:, i, :] = row * d[:, i, None]
    return X


def _sym(W: np.ndarray) -> np.ndarray:
    return 0.5 * (W + np.swapaxes(W, -1, -2))


def _alpha(W: np.ndarray) -> float:
    """Largest α (capped at 1e6) with I + α W_k ⪰ 0 for every block of W."""
    lam = np.linalg.eigvalsh(W)[..., 0].min()
    return 1e6 if lam >= -1e-6 else -1.0 / lam


def _max_step(S: np.ndarray, L_inv: np.ndarray, dS: np.ndarray, bound: float = 1e6) -> float:
    """min(``bound``, α_max) for the largest α_max (capped at 1e6) with S + α dS ⪰ 0 for
    every block, S = LLᵀ ≻ 0.

    α is found from the eigenvalues of W_k = L_k⁻¹ dS_k L_k⁻ᵀ on the blocks likely to
    bind: the :data:`STEP_CANDIDATES` / 2 with the least diagonal entry of W_k (an upper
    bound of λ_min) and as many with the least Gershgorin bound (a lower bound).  One
    Cholesky factorization of S + α'(1 - 1e-9) dS, α' = min(α, ``bound``), then proves that
    no other block binds below α'; only when it fails (8 % of the steps on the Sect. 3.5.3
    problem) are the eigenvalues of every block computed.
    """
    W = _sym(L_inv @ dS @ np.swapaxes(L_inv, -1, -2))
    if W.shape[0] <= STEP_CANDIDATES:
        return min(bound, _alpha(W))
    diag = np.diagonal(W, axis1=-2, axis2=-1)
    gershgorin = 2.0 * diag - np.sum(np.abs(W), axis=-1)
    half = STEP_CANDIDATES // 2
    likely = np.union1d(np.argsort(diag.min(axis=-1))[:half],
                        np.argsort(gershgorin.min(axis=-1))[:half])
    alpha = min(bound, _alpha(W[likely]))
    try:
        np.linalg.cholesky(S + (alpha * (1.0 - 1e-9)) * dS)
        return alpha
    except np.linalg.LinAlgError:
        return min(bound, _alpha(W))


def _step(batches: list[tuple[np.ndarray, np.ndarray, Callable[[], np.ndarray]]],
          fraction: float) -> float:
    """min(1, fraction · α_max) for S_g + α dS_g ⪰ 0 in every batch g = (S, dS, L⁻¹ getter).

    The batches are taken in the order given (the largest first: on the Sect. 3.5.3 problem
    at L = 5 it binds below a full step on 84 % of the steps, a later batch lowers the bound
    on 12 %), with a running bound α' on α_max starting at
    1 / fraction (a full step): the first batch's α_max is computed by :func:`_max_step`
    below α'; each later one is first tested at α' by one Cholesky factorization of
    S + α' dS, and its α_max is computed (``L⁻¹`` formed) only when that fails, i.e. when
    it binds below α'.
    """
    bound = 1.0 / fraction
    for g, (S, dS, inverse_factor) in enumerate(batches):
        if g > 0:
            try:
                np.linalg.cholesky(S + bound * dS)
                continue
            except np.linalg.LinAlgError:
                pass
        bound = _max_step(S, inverse_factor(), dS, bound)
    return min(1.0, fraction * bound)


def solve_lmi(batches: list[BlockBatch], c: np.ndarray, *, gap_tol: float = 1e-8,
              feas_tol: float = 1e-8, max_iter: int = 80,
              rescale: Callable[[np.ndarray], bool] | None = None,
              start: IPMState | None = None) -> IPMResult:
    """Minimize cᵀv subject to every block of ``batches`` being positive semidefinite.

    Residuals are measured relative to the size of the data and of the iterate (Clarabel's
    measures); the gap both as the complementarity Σ⟨S_k, Z_k⟩ and as the difference of the
    objectives, each relative to max(1, min(|primal|, |dual|)).  "optimal": residuals below
    ``feas_tol`` and both gaps below ``gap_tol``.  Near an infimum (|v| → ∞) the dual
    residual has a rounding floor that keeps the objectives apart although the
    complementarity vanishes; once that gap stops shrinking the iterate is returned as
    "inaccurate" (a strictly feasible point, every S_k ≻ 0, whose objective is an upper
    bound only).  Otherwise ``v`` is None.

    ``rescale``, if given, is asked at every iterate with residuals below ``feas_tol`` and an
    objective gap below :data:`RESCALE_GAP` whether the problem solved is the wrong one (its
    data depend on the size of the solution, as the margins of
    :func:`synth.solvers.lmi_core.solve_two_stage` do); if it answers True the solve stops
    there with status "rescale", that iterate and its :class:`IPMState`, for the caller to
    re-solve, or to run on from ``start`` = that state.
    """
    m = c.size
    n_total = sum(b.K * b.s for b in batches)
    norm_c = float(np.max(np.abs(c)))
    norm_f0 = max(float(np.max(np.abs(b.F0))) for b in batches)
    # SDPT3's starting point: scaled identities large enough for the data.
    S, Z = [], []
    for b in batches if start is None else ():
        s = b.s
        norms = np.linalg.norm(b.flat, axis=1)
        eta = max(10.0, np.sqrt(s), float(np.linalg.norm(b.F0)), float(norms.max()))
        xi = max(10.0, np.sqrt(s), s * float(np.max((1.0 + np.abs(c)) / (1.0 + norms))))
        S.append(np.broadcast_to(eta * np.eye(s), b.F0.shape).copy())
        Z.append(np.broadcast_to(xi * np.eye(s), b.F0.shape).copy())
    order = sorted(range(len(batches)), key=lambda g: -batches[g].K * batches[g].s ** 2)
    v, first = np.zeros(m), 0
    gap = pinf = dinf = np.inf
    best_gap, stalled_for, close = np.inf, 0, False
    if start is not None:
        first, v, S, Z = start.iteration, start.v, list(start.S), list(start.Z)
        best_gap, stalled_for = start.best_gap, start.stalled_for

    def stop(status: str, it: int) -> IPMResult:
        if status != "optimal" and close:
            status = "inaccurate"
        return IPMResult(v if status in ("optimal", "inaccurate") else None, status, it, gap,
                         pinf, dinf)

    for it in range(first, max_iter):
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
        if (rescale is not None and gap < RESCALE_GAP and pinf < feas_tol
                and dinf < feas_tol and rescale(v)):
            return IPMResult(v, "rescale", it, gap, pinf, dinf,
                             IPMState(it, v, tuple(S), tuple(Z), best_gap, stalled_for))
        if close:
            stalled_for = stalled_for + 1 if gap > 0.9 * best_gap else 0
            best_gap = min(best_gap, gap)
            if stalled_for >= STALL_ITERATIONS:
                return stop("inaccurate", it)
        mu = complementarity / n_total
        try:
            LS_inv = [_lower_inverse(np.linalg.cholesky(Sk)) for Sk in S]  # S, Z ≻ 0 or raise
            LZ = [np.linalg.cholesky(Zk) for Zk in Z]
            S_inv = [np.swapaxes(Li, -1, -2) @ Li for Li in LS_inv]
            M = sum(b.schur(Li, L, Si, Zk)
                    for b, Li, L, Si, Zk in zip(batches, LS_inv, LZ, S_inv, Z))
            chol = sla.cho_factor(M + 1e-15 * np.max(np.abs(np.diag(M))) * np.eye(m))
        except (np.linalg.LinAlgError, sla.LinAlgError):
            return stop("numerical_failure", it)

        inverses = {}

        def LZ_inv(g: int) -> np.ndarray:
            """LZ[g]⁻¹, formed once per iteration and only if a dual step needs it."""
            if g not in inverses:
                inverses[g] = _lower_inverse(LZ[g])
            return inverses[g]

        residual_term = [Si @ r @ Zk for Si, r, Zk in zip(S_inv, rp, Z)]   # S⁻¹ R_p Z

        def direction(Rc_term):
            """(Δv, ΔS, ΔZ) for S⁻¹R_c = Rc_term (per block)."""
            h = -rd + sum(b.adjoint(T - P) for b, T, P in zip(batches, Rc_term, residual_term))
            dv = sla.cho_solve(chol, h)
            dS = [b.apply(dv) + r for b, r in zip(batches, rp)]
            dZ = [_sym(T - Si @ d @ Zk) for T, Si, d, Zk in zip(Rc_term, S_inv, dS, Z)]
            return dv, dS, dZ

        def steps(dS, dZ, fraction):
            ap = _step([(S[g], dS[g], lambda g=g: LS_inv[g]) for g in order], fraction)
            ad = _step([(Z[g], dZ[g], lambda g=g: LZ_inv(g)) for g in order], fraction)
            return ap, ad

        # Predictor (σ = 0): S⁻¹R_c = -Z.
        dv, dS, dZ = direction([-Zk for Zk in Z])
        ap, ad = steps(dS, dZ, 1.0)
        mu_aff = sum(np.sum((Sk + ap * a) * (Zk + ad * b))
                     for Sk, a, Zk, b in zip(S, dS, Z, dZ)) / n_total
        sigma = min(1.0, max(0.0, mu_aff / mu)) ** 3
        # Corrector: S⁻¹R_c = σμS⁻¹ - Z - S⁻¹ΔS_aff ΔZ_aff.
        terms = [sigma * mu * Si - Zk - Si @ a @ b for Si, Zk, a, b in zip(S_inv, Z, dS, dZ)]
        dv, dS, dZ = direction(terms)
        ap, ad = steps(dS, dZ, STEP_FRACTION)
        if max(ap, ad) < 1e-9:
            return stop("stalled", it)
        v = v + ap * dv
        S = [Sk + ap * d for Sk, d in zip(S, dS)]
        Z = [Zk + ad * d for Zk, d in zip(Z, dZ)]
    return stop("max_iterations", max_iter)



_CONTROLLER: list[ThreadpoolController] = []


def _blas_controller() -> ThreadpoolController:
    """One :class:`threadpoolctl.ThreadpoolController`, made at the first solve (by then numpy's
    and scipy's BLAS are loaded): ``threadpool_limits`` inspects every loaded library at each
    call, 6 ms per solve."""
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0]


def minimize(groups, eps, nv: int, cost: np.ndarray, bounds,
             rescale: Callable[[np.ndarray], bool] | None = None,
             start: IPMState | None = None, **tolerances) -> IPMResult:
    """min cost·v s.t. mat(rows_g @ [1; v]) ⪰ ε_g I per group and (index, lo, hi) box bounds.

    The form of ``synth.solvers.lmi_core.cvx_problem``; variables with lo == hi are substituted
    (an equality has no interior for the method to start from).  ``rescale`` is that of
    :func:`solve_lmi`, called with the whole vector (fixed entries included); ``start`` is
    the :class:`IPMState` of a stopped solve of the same problem, run on from there.
    """
    fixed = {i: lo for i, lo, hi in bounds if lo is not None and lo == hi}
    free = [i for i in range(nv) if i not in fixed]

    def whole(w: np.ndarray) -> np.ndarray:
        v = np.zeros(nv)
        v[list(fixed)] = list(fixed.values())
        v[free] = w
        return v

    position = {i: k for k, i in enumerate(free)}
    box = bound_batch([(position[i], lo, hi) for i, lo, hi in bounds if i not in fixed],
                      len(free))
    batches = batches_from_rows(groups, eps, fixed) + ([box] if box is not None else [])
    # One BLAS thread: multithreaded OpenBLAS sums in an order that depends on the thread
    # count, and an interior-point path amplifies the last bits (the same spec must give the
    # same numbers on every machine); the products here are too small to gain from threads.
    with _blas_controller().limit(limits=1, user_api="blas"):
        res = solve_lmi(batches, cost[free],
                        rescale=None if rescale is None else (lambda w: rescale(whole(w))),
                        start=start, **tolerances)
    return res if res.v is None else dataclasses.replace(res, v=whole(res.v))
