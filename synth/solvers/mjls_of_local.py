"""The LMIs of Sect. 6.5 with each mode's LMIs in its own variables only, for the book's 24
and 48 Markov states.

Each LMI of :mod:`synth.solvers.mjls_of` involves one mode's variables and its neighbours'
(X_j with λ_ij ≠ 0 in the first LMI, Y_j with λ_ij > 0 in the second, Eq. (6.12)'s
coupling), about 200 of the 78·N + 3 decision variables.  The dense assembly
(:func:`synth.solvers.mjls_of.of_lmis`) stores every coefficient against all of them
(1.6 GB for the second LMI at N = 24) and the structured interior point of
:mod:`synth.solvers.sdp` forms each block's Schur-complement term over all of them; here every
LMI is assembled in its *local* variables and mapped to the global vector by an index array,
and the Schur complement M_ab = tr(F_a S⁻¹ F_b Z) (HKM) of a block is formed in two parts:

- variables whose coefficient has at most :data:`SPARSE_ENTRIES` entries (the neighbours'
  X_j, Y_j: one entry of a diagonal, or an off-diagonal pair) pairwise from the entries,
  M_ab = Σ_{t ∈ a, u ∈ b} f_t f_u (S⁻¹)[c_t, r_u] Z[c_u, r_t] for F_a = Σ_t f_t e_{r_t} e_{c_t}ᵀ;
- the others (the mode's own X_i, Y_i, L_i, F_i, γ²) through W_a = S⁻¹ F_a Z and
  M_ab = ⟨F_b, W_a⟩ against the sparse coefficients,

and added into M at the block's indexes.  The iteration itself is
:func:`synth.solvers.sdp.solve_lmi` (these batches have its ``BlockBatch`` interface); the
two stages, margins and re-solve at the point's scale are those of
:func:`synth.solvers.lmi_core.solve_two_stage`, which :func:`solve_two_stage_local` follows
and falls back to (with Clarabel) when the interior point does not converge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from synth.solvers.lmi_core import (STAGE1_OPTIONS, STAGE2_OPTIONS, CLARABEL_TOL, LMIStack,
                                    TwoStage)
from synth.solvers.sdp import bound_batch, solve_lmi

#: Stage 2's relative gap when it does not converge at its own (one retry).
RETRY_GAP = 1e-6
#: Largest number of entries of a coefficient matrix whose Schur terms are formed entrywise.
SPARSE_ENTRIES = 4


@dataclass(frozen=True)
class LocalLMI:
    """One LMI F(v) ≤ 0 in local variables: ``rows`` (s·s, k + 1) with
    mat(rows @ [1; w]) = −D F D ⪰ 0 (:meth:`LMIStack.psd_rows`), w = v[``support``]."""

    rows: np.ndarray
    support: np.ndarray
    size: int

    @staticmethod
    def of(stack: LMIStack, support: np.ndarray) -> "LocalLMI":
        """The single LMI of ``stack`` (built in ``support.size`` local variables)."""
        if stack.count != 1 or stack.nv != support.size:
            raise ValueError("a local LMI is one LMI in as many variables as its support")
        return LocalLMI(stack.psd_rows(), np.asarray(support, dtype=np.intp), stack.size)


class Support:
    """Local variables made of consecutive pieces of the global vector: ``support`` the
    global index of each local variable, ``slices[k]`` the local range of piece k."""

    def __init__(self, pieces: list[slice]):
        self.support = np.concatenate([np.arange(p.start, p.stop) for p in pieces])
        ends = np.cumsum([0] + [p.stop - p.start for p in pieces])
        self.slices = [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]
        self.nv = int(ends[-1])


class LocalBatch:
    """K blocks of one size s, each in its own variables: the ``BlockBatch`` interface of
    :mod:`synth.solvers.sdp` (``F0``, ``K``, ``s``, ``m``, ``apply``, ``adjoint``, ``schur``)
    without a dense coefficient matrix.  ``flat`` is only the (m, 1) column of each
    variable's coefficient norm over the batch, the one use :func:`solve_lmi` makes of it
    (its starting point)."""

    def __init__(self, F0: np.ndarray, coefs: list[np.ndarray], supports: list[np.ndarray],
                 m: int):
        """``F0`` (K, s, s); ``coefs[k]`` (k_k, s·s) the coefficients of block k's variables
        ``supports[k]`` (indexes into the free vector of length ``m``, distinct)."""
        K, s, _ = F0.shape
        self.F0, self.K, self.s, self.m = np.ascontiguousarray(F0, float), K, s, m
        self.supports = supports
        rows, cols, vals = [], [], []
        self.dense, self.entries = [], []
        for k, (C, sup) in enumerate(zip(coefs, supports)):
            r, c = np.nonzero(C)
            rows.append(sup[r])
            cols.append(k * s * s + c)
            vals.append(C[r, c])
            nnz = np.count_nonzero(C, axis=1)
            few = np.flatnonzero((nnz > 0) & (nnz <= SPARSE_ENTRIES))
            self.dense.append((np.flatnonzero(nnz > SPARSE_ENTRIES), C[nnz > SPARSE_ENTRIES]))
            rf, cf = np.nonzero(C[few])
            # per entry of the few-entry variables: row, column, value; and the incidence
            # (local variable × entry) that sums the entries' pair terms per variable pair
            var = few[rf]
            inc = sp.csr_array((np.ones(var.size), (var, np.arange(var.size))),
                               shape=(sup.size, var.size))
            self.entries.append((cf // s, cf % s, C[few][rf, cf], inc, np.unique(var)))
        self._csr = sp.csr_array((np.concatenate(vals), (np.concatenate(rows),
                                  np.concatenate(cols))), shape=(m, K * s * s))
        self._csr_t = self._csr.T.tocsr()
        self._local = [sp.csr_array(C) for C in coefs]
        #: positions of each block's (k_k, k_k) Schur term in the flattened M
        self._at = [(sup[:, None] * m + sup[None, :]).reshape(-1) for sup in supports]
        self.flat = np.sqrt(np.asarray(self._csr.multiply(self._csr).sum(axis=1))).reshape(m, 1)

    def apply(self, v: np.ndarray) -> np.ndarray:
        """Σ_i v_i F_ik per block: (K, s, s)."""
        return (self._csr_t @ v).reshape(self.K, self.s, self.s)

    def adjoint(self, W: np.ndarray) -> np.ndarray:
        """(Σ_k ⟨F_ik, W_k⟩)_i."""
        return self._csr @ W.reshape(-1)

    def schur(self, R: np.ndarray, Lz: np.ndarray, S_inv: np.ndarray, Z: np.ndarray) -> np.ndarray:
        """M_ab = Σ_k tr(F_ak S_k⁻¹ F_bk Z_k), block by block in its variables (module
        docstring); ``R``, ``Lz`` (the factors) are unused."""
        s, M = self.s, np.zeros((self.m, self.m))
        for k, sup in enumerate(self.supports):
            Mk = np.zeros((sup.size, sup.size))
            idx, Fd = self.dense[k]
            if idx.size:
                W = S_inv[k] @ Fd.reshape(-1, s, s) @ Z[k]
                cross = self._local[k] @ W.reshape(idx.size, -1).T          # (k_k, |dense|)
                Mk[:, idx] = cross
                Mk[idx, :] = cross.T
                Mk[np.ix_(idx, idx)] = 0.5 * (cross[idx] + cross[idx].T)
            r, c, f, inc, few = self.entries[k]
            if few.size:
                pair = (f[:, None] * f[None, :]) * S_inv[k][c[:, None], r[None, :]] \
                    * Z[k][c[None, :], r[:, None]]
                Mk[np.ix_(few, few)] = (inc @ (inc @ pair).T)[np.ix_(few, few)]
            M.reshape(-1)[self._at[k]] += Mk.reshape(-1)     # distinct positions
        return M


def local_batches(lmis: list[LocalLMI], eps: np.ndarray, nv: int,
                  fixed: dict[int, float]) -> tuple[list[LocalBatch], np.ndarray]:
    """Batches (one per LMI size) of the LMIs mat(rows @ [1; w]) ⪰ ε I in the variables not
    in ``fixed`` (index -> value, substituted), and the free variables' global indexes."""
    free = np.array([i for i in range(nv) if i not in fixed], dtype=np.intp)
    position = np.full(nv, -1)
    position[free] = np.arange(free.size)
    by_size: dict[int, list] = {}
    for lmi, e in zip(lmis, eps):
        s = lmi.size
        F0 = lmi.rows[:, 0].reshape(s, s) - e * np.eye(s)
        keep = []
        for k, g in enumerate(lmi.support):
            if int(g) in fixed:
                F0 = F0 + fixed[int(g)] * lmi.rows[:, k + 1].reshape(s, s)
            else:
                keep.append(k)
        keep = np.array(keep, dtype=np.intp)
        by_size.setdefault(s, []).append((F0, lmi.rows[:, keep + 1].T, position[lmi.support[keep]]))
    batches = [LocalBatch(np.stack([b[0] for b in group]), [b[1] for b in group],
                          [b[2] for b in group], free.size) for group in by_size.values()]
    return batches, free


def minimize_local(lmis: list[LocalLMI], eps: np.ndarray, nv: int, cost: np.ndarray, bounds,
                   **tolerances):
    """min cost·v s.t. every local LMI ⪰ ε I and (index, lo, hi) box bounds, by
    :func:`synth.solvers.sdp.solve_lmi` (the form of :func:`synth.solvers.sdp.minimize`):
    (v or None, IPMResult)."""
    fixed = {i: lo for i, lo, hi in bounds if lo is not None and lo == hi}
    batches, free = local_batches(lmis, eps, nv, fixed)
    position = {int(i): k for k, i in enumerate(free)}
    box = bound_batch([(position[i], lo, hi) for i, lo, hi in bounds if i not in fixed], free.size)
    # One BLAS thread, for the reason of sdp.minimize (the same numbers on every machine).
    with threadpool_limits(limits=1, user_api="blas"):
        res = solve_lmi(batches + ([box] if box is not None else []), cost[free], **tolerances)
    if res.v is None:
        return None, res
    v = np.zeros(nv)
    v[list(fixed)] = list(fixed.values())
    v[free] = res.v
    return v, res


def data_scale(lmis: list[LocalLMI]) -> np.ndarray:
    """max(1, |constant term|∞) per LMI (``lmi_core._data_scale``)."""
    return np.array([max(1.0, float(np.max(np.abs(l.rows[:, 0])))) for l in lmis])


def solution_scale(lmis: list[LocalLMI], v: np.ndarray) -> np.ndarray:
    """max(1, |v|∞, |F(v)|∞) per LMI (``lmi_core._solution_scale``)."""
    vmax = max(1.0, float(np.max(np.abs(v))))
    return np.array([max(vmax, float(np.max(np.abs(l.rows[:, 0] + l.rows[:, 1:] @ v[l.support]))))
                     for l in lmis])


def own_solution_scale(lmis: list[LocalLMI], v: np.ndarray) -> np.ndarray:
    """max(1, |v[support]|∞, |F(v)|∞) per LMI: :func:`solution_scale` over each LMI's own
    variables only.  Stage 2's |v|∞ is its cap u ≥ λ_max(X_i, Y_i) (near stage 1's size, 1576
    at N = 48, where the stage-2 point's entries are below 196): a margin relative to it is
    8 times the point's own and the re-solve is infeasible (docs/results.md)."""
    return np.array([max(1.0, float(np.max(np.abs(v[l.support]))),
                         float(np.max(np.abs(l.rows[:, 0] + l.rows[:, 1:] @ v[l.support]))))
                     for l in lmis])


def _status(res) -> str:
    return ("optimal (structured IPM, local)" if res.status == "optimal" else
            f"optimal_inaccurate (structured IPM, local, objective gap {res.gap:.1e})")


def solve_two_stage_local(lmis: list[LocalLMI], nv: int, *, cost1, bounds1, cost2, bounds2,
                          stage2_lmis: list[LocalLMI], margin: float,
                          gap_tol2: float | None = None) -> TwoStage | None:
    """The two stages of :func:`synth.solvers.lmi_core.solve_two_stage` (stage 1 at a
    hundredth of the margin relative to the data; stage 2 at the margin, re-solved at the
    point's scale when that is more than twice the data's) on local LMIs; None when the
    interior point does not converge in a stage, stage 2 being tried once more at a relative
    gap of :data:`RETRY_GAP` (the caller then takes the dense path, where Clarabel decides).
    Where the re-solve fails, it is tried at each LMI's own scale (:func:`own_solution_scale`),
    and where that fails too stage 2's point is kept.  ``gap_tol2``: stage 2's relative gap
    (default Clarabel's)."""
    gap1 = STAGE1_OPTIONS["tol_gap_rel"]
    gap2 = STAGE2_OPTIONS.get("tol_gap_rel", CLARABEL_TOL) if gap_tol2 is None else gap_tol2
    scale = data_scale(lmis)
    v1, r1 = minimize_local(lmis, 1e-2 * margin * scale, nv, cost1, bounds1, gap_tol=gap1,
                            feas_tol=CLARABEL_TOL)
    if v1 is None:
        return None
    all2 = list(lmis) + list(stage2_lmis)
    scale2 = np.concatenate([scale, data_scale(list(stage2_lmis))])
    b2 = bounds2(v1)
    v2, r2 = minimize_local(all2, margin * scale2, nv, cost2, b2, gap_tol=gap2,
                            feas_tol=CLARABEL_TOL)
    if v2 is None and gap2 < RETRY_GAP:
        v2, r2 = minimize_local(all2, margin * scale2, nv, cost2, b2, gap_tol=RETRY_GAP,
                                feas_tol=CLARABEL_TOL)
    if v2 is None:
        return None
    statuses = [_status(r1), _status(r2)]
    at_point = np.maximum(scale2, solution_scale(all2, v2))
    if np.any(margin * at_point > 2.0 * margin * scale2):
        v3, r3 = minimize_local(all2, margin * at_point, nv, cost2, b2, gap_tol=gap2,
                                feas_tol=CLARABEL_TOL)
        statuses.append(_status(r3) if v3 is not None else f"{r3.status} (structured IPM, local)")
        own = None if v3 is not None else np.maximum(scale2, own_solution_scale(all2, v2))
        if own is not None and np.any(own < at_point) and np.any(own > 2.0 * scale2):
            v3, r3 = minimize_local(all2, margin * own, nv, cost2, b2, gap_tol=gap2,
                                    feas_tol=CLARABEL_TOL)
            statuses.append((_status(r3) if v3 is not None else
                             f"{r3.status} (structured IPM, local)") + ", at each LMI's own scale")
        v2 = v3 if v3 is not None else v2
    return TwoStage(v1, v2, tuple(statuses), 0.0, 0.0)
