"""Gridded LPV state-feedback H∞ synthesis by LMIs, Sect. 3.4.1, Eqs. (3.29)–(3.33).

Also the machinery shared with output feedback (:mod:`synth.solvers.lmi_of`): LMIs are
assembled with numpy as affine maps of one decision vector, stacked over grid points × rate
vertices, and handed as batches of blocks to the structured interior-point method of
:mod:`synth.solvers.sdp`, or to cvxpy/Clarabel as a few N-dimensional PSD constraints (one
cone per LMI) where that one does not converge; the problem is state-balanced first, strict
inequalities carry a margin, γ is minimized and
then backed off to condition the solution, and a certificate independent of the solver
re-checks the closed loop on a finer grid.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from runtime.lpv_formulas import combine, scale_states, sf_gain
from synth.errors import InfeasibleError, RankDeficientError
from synth.lpv import (LPVCertificate, LPVProblem, LPVStateFeedback, SolveStats, rate_vertices,
                       refined_grid)
from synth.solvers.sdp import minimize

# Clarabel defaults for the two stages (the caller's ``solver_options`` override them).  The
# LMIs mix every coefficient X_i at every point, so chordal decomposition only adds
# variables.  Stage 1 is usually solved at an infimum approached as X turns singular, where
# the last digits cost many iterations and only γ_opt is kept: a 1e-6 relative gap suffices.
STAGE1_OPTIONS = {"chordal_decomposition_enable": False, "tol_gap_rel": 1e-6,
                  "tol_gap_abs": 1e-6}
STAGE2_OPTIONS = {"chordal_decomposition_enable": False}
CLARABEL_TOL = 1e-8                     # Clarabel's default gap and feasibility tolerances
SOLVERS = ("auto", "clarabel")


# ----------------------------------------------------------------------------- small helpers

def sym_basis(n: int) -> np.ndarray:
    """A basis E_p (p = n(n+1)/2) of symmetric n×n matrices: unit diagonals, unit pairs."""
    rows, cols = np.triu_indices(n)
    E = np.zeros((rows.size, n, n))
    E[np.arange(rows.size), rows, cols] = 1.0
    E[np.arange(rows.size), cols, rows] = 1.0
    return E


def unit_basis(r: int, c: int) -> np.ndarray:
    """The r·c unit matrices spanning R^{r×c} (row-major order)."""
    return np.eye(r * c).reshape(r * c, r, c)


def from_coords(v: np.ndarray, E: np.ndarray, count: int) -> np.ndarray:
    """Matrices Σ_p v_p E_p for ``count`` consecutive coordinate blocks of ``v``."""
    return np.einsum("mp,pij->mij", v.reshape(count, E.shape[0]), E)


def balance_states(A: np.ndarray, B: np.ndarray, C: np.ndarray, sweeps: int = 30) -> np.ndarray:
    """Diagonal state scaling d (powers of 2) balancing the grid-averaged |A|, |B|, |C|.

    Osborne's iteration restricted to the states: the norm of each state's row (of A without
    the diagonal, and of B) is equalized with its column (of A and of C).  Inputs and outputs
    keep their own scaling because the performance channels may only be scaled jointly.
    Powers of 2 make the similarity exact in floating point.
    """
    MA, MB, MC = (np.mean(np.abs(M), axis=0) ** 2 for M in (A, B, C))
    n = MA.shape[0]
    np.fill_diagonal(MA, 0.0)
    d = np.ones(n)
    for _ in range(sweeps):
        changed = False
        for i in range(n):
            row = MA[i] @ (d ** 2) / d[i] ** 2 + MB[i].sum() / d[i] ** 2
            col = MA[:, i] @ (1.0 / d ** 2) * d[i] ** 2 + MC[:, i].sum() * d[i] ** 2
            if row <= 0.0 or col <= 0.0:
                continue
            f = 2.0 ** np.round(0.25 * np.log2(row / col))
            if f != 1.0:
                d[i] = np.clip(d[i] * f, 2.0 ** -30, 2.0 ** 30)
                changed = True
        if not changed:
            break
    return d


def gamma_from_schur(Q: np.ndarray, S: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Smallest γ with [[Q, S], [Sᵀ, R - γI]] < 0, per stacked point (inf where Q ≮ 0).

    By the Schur complement the LMI holds iff Q < 0 and γ > λ_max(R - Sᵀ Q⁻¹ S).
    """
    qmax = np.linalg.eigvalsh(Q)[..., -1]
    out = np.full(Q.shape[:-2], np.inf)
    ok = qmax < 0
    if np.any(ok):
        comp = R[ok] - np.swapaxes(S[ok], -1, -2) @ np.linalg.solve(Q[ok], S[ok])
        out[ok] = np.linalg.eigvalsh(0.5 * (comp + np.swapaxes(comp, -1, -2)))[..., -1]
    return out


# ----------------------------------------------------------------------------- LMI assembly

class LMIStack:
    """A stack of symmetric LMIs F(v) = T(v) + T(v)ᵀ, each entry affine in the vector v.

    ``T`` has shape ``lead + (s, s, nv + 1)``; slot 0 of the last axis is the constant term.
    Every ``add`` places a block term Z at block (i, j), i ≥ j: the final matrix holds Z at
    (i, j) and Zᵀ at (j, i), or Z + Zᵀ on the diagonal (pass S/2 for a symmetric S).
    """

    def __init__(self, lead: tuple[int, ...], blocks: tuple[int, ...], nv: int):
        self.off = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
        s = int(self.off[-1])
        self.lead, self.size, self.nv = lead, s, nv
        self.T = np.zeros(lead + (s, s, nv + 1))

    def add(self, i: int, j: int, value: np.ndarray, cols: slice | None = None):
        """Add ``value`` (broadcast to lead + block [+ (len(cols),)]) at block (i, j)."""
        ri = slice(self.off[i], self.off[i + 1])
        cj = slice(self.off[j], self.off[j + 1])
        if cols is None:
            self.T[..., ri, cj, 0] += value
        else:                                   # slot 0 is the constant: v_j lives at j + 1
            self.T[..., ri, cj, cols.start + 1:cols.stop + 1] += value

    def psd_rows(self) -> np.ndarray:
        """Rows A with mat(A @ [1; v]) = -D F(v) D ⪰ 0, i.e. F(v) ≤ 0 after a congruence.

        D is diagonal and positive per LMI, D_ii = (Σ_j |F_ii,j|)^(-1/2) over the constant
        and every coefficient of entry (i, i): it leaves the feasible set unchanged and
        brings every diagonal entry to unit scale.  Solvers can only rescale a PSD cone as a
        whole, so without it an LMI mixing 10³ and 10⁻³ entries reaches the solver as is.
        """
        F = self.T + np.swapaxes(self.T, -3, -2)
        idx = np.arange(self.size)
        w = np.sum(np.abs(F[..., idx, idx, :]), axis=-1)
        dg = 1.0 / np.sqrt(np.where(w > 0, w, 1.0))
        F *= -(dg[..., :, None] * dg[..., None, :])[..., None]
        return F.reshape(-1, self.nv + 1)

    @property
    def count(self) -> int:
        return int(np.prod(self.lead))


def sandwich(L: np.ndarray | None, E: np.ndarray, R: np.ndarray | None,
             w: np.ndarray) -> np.ndarray:
    """Coefficients of L·(Σ_i w_i V_i)·R in the coordinates of the V_i = Σ_p v_ip E_p.

    L (..., a, r) or None (identity), E (p, r, c), R (..., c, b) or None, w (..., M):
    returns (..., a, b, M·p), matching the decision-vector layout [v_1; …; v_M].
    """
    core = E
    if L is not None:
        core = np.einsum("...ar,prc->...pac", L, core)
    if R is not None:
        core = np.einsum("...prc,...cb->...prb", core, R)
    core = np.moveaxis(core, -3, -1)                      # (..., a, b, p)
    full = core[..., None, :] * w[..., None, None, :, None]
    return full.reshape(full.shape[:-2] + (-1,))


# ----------------------------------------------------------------------------- solving

def lmi_groups(stacks) -> list[tuple[np.ndarray, int, int]]:
    """(rows, K, s) per stack: the solver-facing form of :meth:`LMIStack.psd_rows`."""
    return [(s.psd_rows(), s.count, s.size) for s in stacks]


def cvx_problem(groups, eps: np.ndarray, nv: int, cost: np.ndarray, bounds):
    """min cost·v s.t. mat(rows_g @ [1; v]) ⪰ ε_g I for every group, plus box bounds.

    Each group (rows, K, s) becomes one N-dimensional PSD constraint, which cvxpy keeps as
    K separate cones; ``bounds`` is a list of (index, lower, upper), None for no bound.
    Returns (problem, v).
    """
    v = cp.Variable(nv)
    cons = []
    for i, lo, hi in bounds:
        if lo is not None:
            cons.append(v[i] >= lo)
        if hi is not None:
            cons.append(v[i] <= hi)
    for (rows, K, s), e in zip(groups, eps):
        expr = rows[:, 1:] @ v + (rows[:, 0] - e * np.tile(np.eye(s).reshape(-1), K))
        cons.append(cp.PSD(cp.reshape(expr, (K, s, s), order="C")))
    return cp.Problem(cp.Minimize(cost @ v), cons), v


@dataclass(frozen=True)
class SolverRun:
    """How the solves of one design run: ``solver`` (one of SOLVERS), Clarabel's ``options``
    (whose gap and feasibility tolerances the structured method adopts), and ``progress``,
    a callable that takes one line per solve, or None."""

    solver: str
    options: dict
    progress: Callable[[str], None] | None = None

    def with_defaults(self, defaults: dict) -> SolverRun:
        """This run with Clarabel ``defaults`` under the caller's options."""
        return dataclasses.replace(self, options={**defaults, **self.options})

    def report(self, label: str, status: str, iterations, seconds: float) -> None:
        if self.progress is not None:
            self.progress(f"{label}: {status}, {iterations} iterations, {seconds:.2f} s")


def _solve_stage(groups, eps: np.ndarray, nv: int, cost: np.ndarray, bounds, run: SolverRun,
                 label: str, optional: bool = False):
    """Solve :func:`cvx_problem`: (v or None, status, compile_s, solve_s).

    ``run.solver == "auto"`` runs the structured interior-point method of
    :mod:`synth.solvers.sdp` first (a few times faster on gridded LPV problems) and falls
    back to Clarabel when it does not converge, so Clarabel alone decides infeasibility;
    ``"clarabel"`` goes straight to Clarabel.  An ``optional`` solve (one whose failure
    keeps a point already found) skips Clarabel when the structured method diverged, the
    sign of an infeasible problem.
    """
    opts, ipm_s = run.options, 0.0
    if run.solver == "auto":
        t0 = time.perf_counter()
        res = minimize(groups, eps, nv, cost, bounds,
                       gap_tol=opts.get("tol_gap_rel", CLARABEL_TOL),
                       feas_tol=opts.get("tol_feas", CLARABEL_TOL))
        ipm_s = time.perf_counter() - t0
        status = None
        if res.v is not None:
            status = ("optimal (structured IPM)" if res.status == "optimal" else
                      f"{cp.OPTIMAL_INACCURATE} (structured IPM, objective gap {res.gap:.1e})")
        elif optional and res.status == "diverged":
            status = "diverged (structured IPM)"
        run.report(label, status or f"{res.status} (structured IPM), trying Clarabel",
                   res.iterations, ipm_s)
        if status is not None:
            return res.v, status, 0.0, ipm_s
    prob, v = cvx_problem(groups, eps, nv, cost, bounds)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")         # cvxpy's "inaccurate" warning: we certify
            prob.solve(solver=cp.CLARABEL, **opts)
        status = prob.status
    except cp.SolverError as exc:
        status = f"solver_error: {exc}"
    stats = prob.solver_stats
    solve_s = stats.solve_time if stats is not None and stats.solve_time is not None else 0.0
    run.report(label, f"{status} (Clarabel)", stats.num_iters if stats is not None else "?",
               solve_s)
    ok = status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and v.value is not None
    return ((np.array(v.value) if ok else None), status, prob.compilation_time or 0.0,
            solve_s + ipm_s)


def _design_stage(groups, data_scale, margin, nv, cost, bounds, run: SolverRun, label: str):
    """A solve whose point must satisfy the strict LMIs: F ≤ -ε I with ε tied to its scale.

    Clarabel's residuals are relative to the size of the solution (max of 1, |v|, |F(v)|),
    which is unknown before solving: solve with ε = margin × data scale, and if the point
    found is much larger than the data, solve once more with ε = margin × its scale.  The
    structured method's residuals are at rounding level, but the second solve is kept for
    it too: a margin relative to the solution's size is what leaves the LMIs slack between
    grid points (a margin relative to the data alone failed the refined-grid certificate
    by 1e-5 on a mass-spring-damper output-feedback design).
    """
    eps = margin * data_scale
    v, status, compile_s, solve_s = _solve_stage(groups, eps, nv, cost, bounds, run, label)
    statuses = [status]
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return None, statuses, compile_s, solve_s
    if v is not None:
        scale = np.maximum(data_scale, _solution_scale(groups, v))
        if np.any(margin * scale > 2.0 * eps):
            v2, status, c2, s2 = _solve_stage(groups, margin * scale, nv, cost, bounds, run,
                                              f"{label}, re-solved at the point's scale",
                                              optional=True)
            statuses.append(status)
            compile_s, solve_s = compile_s + c2, solve_s + s2
            v = v2 if v2 is not None else v
    return v, statuses, compile_s, solve_s


def _data_scale(groups) -> np.ndarray:
    """max(1, |constant term|∞) per group: the scale of an LMI's data."""
    return np.array([max(1.0, float(np.max(np.abs(r[:, 0])))) for r, _, _ in groups])


def _solution_scale(groups, v: np.ndarray) -> np.ndarray:
    """max(1, |v|∞, |F_g(v)|∞) per group: the scale Clarabel's residuals are relative to."""
    ext = np.concatenate([[1.0], v])
    vmax = max(1.0, float(np.max(np.abs(v))))
    return np.array([max(vmax, float(np.max(np.abs(r @ ext)))) for r, _, _ in groups])


@dataclass(frozen=True)
class TwoStage:
    """Decision vectors of both stages (``v`` is the design) and the solver's record."""

    v1: np.ndarray
    v: np.ndarray
    status: tuple[str, ...]
    compile_s: float
    solve_s: float


def solve_two_stage(groups, nv: int, *, cost1: np.ndarray, bounds1, cost2: np.ndarray | None,
                    bounds2, margin: float, solver_options: dict | None, what: str,
                    stage2_groups=(), solver: str = "auto",
                    progress: Callable[[str], None] | None = None):
    """Stage 1 optimizes performance; stage 2 (if ``cost2`` is given) re-optimizes a
    conditioning objective under the backed-off performance bound.

    ``groups`` (from :func:`lmi_groups`) are LMIs F(v) ≤ 0, each imposed as F(v) ≤ -ε I with
    ε = ``margin`` times the scale the solver's residuals are measured against (see
    :func:`_design_stage`), so strict LMIs stay strict at the returned point.
    ``bounds1`` is a list of (index, lower, upper) box constraints (None: unbounded) and
    ``bounds2(v1)`` builds stage 2's from the stage-1 point; ``stage2_groups`` are LMIs
    imposed in stage 2 only.

    Statuses are recorded, not trusted: an "optimal_inaccurate" point is kept for the
    certificate to judge.  ``progress`` receives one line per solve.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    data_scale = _data_scale(groups)
    run = SolverRun(solver, dict(solver_options or {}), progress)
    # A single stage is the optimum itself, often an infimum approached by a huge point: a
    # margin relative to that point's size (the second solve of _design_stage) would change
    # the problem (γ 0.91 -> 600 on Wu96), so its margin is relative to the data.  A stage 1
    # that only estimates γ_opt for the back-off takes a hundredth of it: a full margin there
    # would only bias γ_opt upwards.
    single = cost2 is None
    label = "optimal design" if single else "stage 1 (optimal level)"
    v1, st, compile_s, solve_s = _solve_stage(
        groups, (1.0 if single else 1e-2) * margin * data_scale, nv, cost1, bounds1,
        run.with_defaults(STAGE1_OPTIONS), label)
    statuses = [st]
    if v1 is None:
        raise InfeasibleError(
            f"{what}: the LMIs have no solution on this grid (solver status {statuses[-1]!r}). "
            "Try a richer basis, smaller rate bounds or a smaller parameter range, check that "
            "every frozen plant on the grid is stabilizable (and detectable for output "
            "feedback), or lower `margin` if the status is numerical.")
    if single:
        return TwoStage(v1, v1, tuple(statuses), compile_s, solve_s)
    extra = list(stage2_groups)
    scale2 = np.concatenate([data_scale, _data_scale(extra)])
    v2, st2, c2, s2 = _design_stage(list(groups) + extra, scale2, margin, nv, cost2, bounds2(v1),
                                    run.with_defaults(STAGE2_OPTIONS), "stage 2 (back-off)")
    if st2[0] in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        raise InfeasibleError(
            f"{what}: the LMIs hold only with margins below {margin:g} of their scale "
            f"(stage 1 {statuses[0]!r}, stage 2 {st2[0]!r}), i.e. the problem is infeasible "
            "or marginal on this grid. Check that every frozen plant on the grid is "
            "stabilizable (and detectable for output feedback), try a richer basis or "
            "smaller rate bounds, or a larger backoff.")
    # Otherwise stage 1's point is (up to the margin) feasible for stage 2, so a failure
    # here is numerical: keep the stage-1 design and let the certificate speak.
    return TwoStage(v1, v2 if v2 is not None else v1, tuple(statuses + st2), compile_s + c2,
                    solve_s + s2)


def unit(nv: int, i: int, sign: float = 1.0) -> np.ndarray:
    """sign · e_i in R^nv (a linear cost on one decision variable)."""
    e = np.zeros(nv)
    e[i] = sign
    return e


# ----------------------------------------------------------------------------- state feedback

def gain_at(design: LPVStateFeedback, rho: np.ndarray) -> np.ndarray:
    """F(ρ) of a design at ``rho`` (P, m), from the problem's callables: (P, nu, n)."""
    rho = np.atleast_2d(np.asarray(rho, float))
    plant = design.problem.plant_at(rho, output_feedback=False)
    phi, _ = design.problem.basis_at(rho)
    return sf_gain(plant["B2"], combine(phi, design.X), plant["C1"], plant["D12"],
                   design.state_scaling)


def _sf_reduce(p: dict, where: np.ndarray):
    """Orthonormalize D12 (u' = Lᵀu, D12ᵀD12 = LLᵀ) and split z into its u-free part.

    Returns (Â, B̃2, C̃1) with Â = A - B2 (D12ᵀD12)⁻¹ D12ᵀ C1 and C̃1 the part of C1
    orthogonal to range(D12): Eq. (3.31)'s Â = A - B2 C2 for general D12.
    """
    if np.any(p["D11"] != 0):
        raise ValueError("state feedback (Eq. 3.31) needs D11 = 0; use output feedback with "
                         "C2 = I for a plant with direct feedthrough from w to z")
    D12 = p["D12"]
    nz, nu = D12.shape[1:]
    sv = np.linalg.svd(D12, compute_uv=False)
    bad = sv[:, -1] <= 1e-10 * np.maximum(1.0, sv[:, 0]) if nu <= nz else np.ones(len(D12), bool)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise RankDeficientError(f"D12 lacks full column rank at ρ = {where[k].tolist()}: every "
                                 "control input must be penalized in z (D12ᵀD12 > 0)")
    L = np.linalg.cholesky(np.swapaxes(D12, -1, -2) @ D12)
    Linv_t = np.swapaxes(np.linalg.inv(L), -1, -2)
    U = D12 @ Linv_t                                        # orthonormal columns
    B2t = p["B2"] @ Linv_t
    Ahat = p["A"] - B2t @ np.swapaxes(U, -1, -2) @ p["C1"]
    Ufull = np.linalg.svd(U, full_matrices=True)[0]
    C1t = np.swapaxes(Ufull[:, :, nu:], -1, -2) @ p["C1"]
    return Ahat, B2t, C1t


def _active(dphi: np.ndarray) -> np.ndarray:
    """Parameters some basis function depends on somewhere on the grid."""
    return np.any(dphi != 0, axis=(0, 1))


@dataclass(frozen=True)
class SFAssembly:
    """The state-feedback LMIs of (3.33) on a problem's grid, before any solver sees them.

    ``stacks`` = (the (3.31) LMIs at grid points × rate vertices, X(ρ_k) ≥ tI at grid
    points); the decision vector is [X_1 … X_M coordinates | h = 1/γ² | t] with slices
    ``ix``, and indices ``ih``, ``it``; ``state_scaling`` is the balancing T.
    """

    stacks: tuple[LMIStack, LMIStack]
    nv: int
    ix: slice
    ih: int
    it: int
    state_scaling: np.ndarray
    phi: np.ndarray
    basis: np.ndarray


def sf_lmis(problem: LPVProblem) -> SFAssembly:
    """Assemble (3.31) after a Schur complement on its -γ²I block, and X > 0, on the grid.

    Per grid point ρ_k and rate vertex ρ̇:
        [[ÂX + XÂᵀ - Ẋ - B̃2B̃2ᵀ + h B1B1ᵀ, XC̃1ᵀ], [C̃1X, -I]] ≤ 0,   h = 1/γ²,
    with X(ρ) = Σ φ_i(ρ) X_i, Ẋ = Σ_i (∇φ_i · ρ̇) X_i, in balanced coordinates; Â, B̃2, C̃1
    reduce a general full-column-rank D12 to the book's D12 = [0; I] form.
    """
    grid = problem.grid
    p = problem.plant_at(grid, output_feedback=False)
    phi, dphi = problem.basis_at(grid)
    Ahat, B2t, C1t = _sf_reduce(p, grid)
    d = balance_states(Ahat, np.concatenate([p["B1"], B2t], axis=2), C1t)
    Ahat, B1, C1t = scale_states(d, Ahat, p["B1"], C1t)
    (B2t,) = scale_states(d, B=B2t)

    n, q, M = Ahat.shape[1], C1t.shape[1], phi.shape[1]
    E = sym_basis(n)
    npx = E.shape[0]
    nv = M * npx + 2
    ix, ih, it = slice(0, M * npx), M * npx, M * npx + 1
    verts = rate_vertices(problem.rate_bounds, _active(dphi))
    xdot_w = np.einsum("gmj,rj->grm", dphi, verts)        # ∇φ_i · ρ̇ per (point, vertex)

    T = lambda M_: np.swapaxes(M_, -1, -2)  # noqa: E731
    lmi = LMIStack((grid.shape[0], verts.shape[0]), (n, q), nv)
    lmi.add(0, 0, sandwich(Ahat, E, None, phi)[:, None], ix)
    lmi.add(0, 0, -0.5 * sandwich(None, E, None, xdot_w), ix)
    lmi.add(0, 0, -0.5 * (B2t @ T(B2t))[:, None])
    lmi.add(0, 0, 0.5 * (B1 @ T(B1))[:, None, :, :, None], slice(ih, ih + 1))
    lmi.add(1, 0, sandwich(C1t, E, None, phi)[:, None], ix)
    lmi.add(1, 1, -0.5 * np.eye(q))

    pos = LMIStack((grid.shape[0],), (n,), nv)            # X(ρ_k) - t I ≥ 0
    pos.add(0, 0, -0.5 * sandwich(None, E, None, phi), ix)
    pos.add(0, 0, 0.5 * np.eye(n)[..., None], slice(it, it + 1))
    return SFAssembly((lmi, pos), nv, ix, ih, it, d, phi, E)


def lpv_state_feedback(problem: LPVProblem, *, backoff: float = 1.15, margin: float = 1e-6,
                       certify: bool = True, check_grid: np.ndarray | None = None,
                       solver_options: dict | None = None, solver: str = "auto",
                       progress: Callable[[str], None] | None = None) -> LPVStateFeedback:
    """Gridded LPV state-feedback H∞ synthesis, Eqs. (3.31)–(3.33).

    (3.31) is imposed, after a Schur complement on its -γ²I block, as

        [[ÂX + XÂᵀ - Ẋ - B̃2B̃2ᵀ + h B1B1ᵀ, XC̃1ᵀ], [C̃1X, -I]] ≤ -ε I,   h = 1/γ²,
        X(ρ_k) ≥ ε I,   X(ρ) = Σ φ_i(ρ) X_i,   Ẋ = Σ_i (∇φ_i · ρ̇) X_i,

    at every grid point ρ_k and every vertex ρ̇ of the rate box; Â, B̃2, C̃1 reduce a general
    full-column-rank D12 to the book's D12 = [0; I] form.  The form in h is linear, so
    minimizing γ² is maximizing h, and each LMI is nw rows smaller than (3.31) — the cost
    of an interior-point step grows with the cube of the LMI's triangle size.

    Stage 1 maximizes h.  Because the infimum of γ is often approached only as X becomes
    singular (and ‖F‖ → ∞), stage 2 (when ``backoff > 1``) keeps γ ≤ backoff·γ_opt and
    maximizes t subject to X(ρ_k) ≥ (t + ε) I: since ‖F‖ ≤ ‖R⁻¹B2ᵀ‖/λ_min(X) + ‖R⁻¹D12ᵀC1‖
    (R = D12ᵀD12), this minimizes a bound on the gain over the grid (LPVTools' back-off
    stage does the same).

    Parameters
    ----------
    problem : LPVProblem
    backoff : float
        γ_design / γ_opt allowed in stage 2; 1 disables stage 2.
    margin : float
        Strictness margin: each LMI is imposed as F ≤ -ε I with ε = margin × the LMI's scale
        (100× Clarabel's default feasibility tolerance), so strict LMIs stay strict despite
        solver residuals; see :func:`solve_two_stage`.
    certify : bool
        Run :func:`certify_state_feedback` on ``check_grid`` (default: the refined grid).
    solver_options : dict, optional
        Passed to Clarabel through cvxpy.
    solver : {"auto", "clarabel"}
        "auto": the structured interior-point method, Clarabel if it does not converge
        (see :func:`_solve_stage`).
    progress : callable, optional
        Receives one line per solve (stage, status, iterations, time).

    Returns
    -------
    LPVStateFeedback

    Raises
    ------
    InfeasibleError
        The LMIs have no solution on the grid.
    RankDeficientError
        D12 lacks full column rank somewhere on the grid.
    """
    if backoff < 1.0:
        raise ValueError(f"backoff must be >= 1, got {backoff}")
    t0 = time.perf_counter()
    asm = sf_lmis(problem)
    groups = lmi_groups(asm.stacks)
    assembly_s = time.perf_counter() - t0
    nv, ix, ih, it, phi, E = asm.nv, asm.ix, asm.ih, asm.it, asm.phi, asm.basis
    M, d = phi.shape[1], asm.state_scaling
    n_lmis = sum(st.count for st in asm.stacks)

    def bounds2(v1):
        # h ≥ h_opt/backoff² is γ ≤ backoff·γ_opt; the cap on t only binds when X may grow
        # without bound (then F → -R⁻¹D12ᵀC1, and nothing is gained by growing it further).
        X1 = combine(phi, from_coords(v1[ix], E, M))
        cap = 1e3 * max(1.0, float(np.max(np.linalg.eigvalsh(X1))))
        return [(it, 0.0, cap), (ih, v1[ih] / backoff ** 2, None)]

    res = solve_two_stage(
        groups, nv, cost1=unit(nv, ih, -1.0), bounds1=[(it, 0.0, 0.0), (ih, 0.0, None)],
        cost2=None if backoff == 1.0 else unit(nv, it, -1.0), bounds2=bounds2, margin=margin,
        solver_options=solver_options, what="LPV state feedback (3.33)", solver=solver,
        progress=progress)
    v1, v = res.v1, res.v
    if v1[ih] <= 0.0:
        raise InfeasibleError("LPV state feedback (3.33): the LMIs only hold as γ → ∞ on this "
                              "grid; check the plant's stabilizability on every grid point")
    X = from_coords(v[ix], E, M) * np.multiply.outer(d, d)[None]   # back to plant coordinates
    stats = SolveStats(assembly_s, res.compile_s, res.solve_s, 0.0, res.status, n_lmis, nv)
    design = LPVStateFeedback(
        problem=problem, X=X, gamma=float(1.0 / np.sqrt(v[ih])),
        gamma_opt=float(1.0 / np.sqrt(v1[ih])), backoff=float(backoff), state_scaling=d,
        certificate=None, stats=stats)
    if not certify:
        return design
    t1 = time.perf_counter()
    cert = certify_state_feedback(design, check_grid)
    stats = dataclasses.replace(stats, certify_s=time.perf_counter() - t1)
    return dataclasses.replace(design, certificate=cert, stats=stats)


def certify_state_feedback(design: LPVStateFeedback,
                           check_grid: np.ndarray | None = None) -> LPVCertificate:
    """Re-check a state-feedback design on ``check_grid`` (default: refined solve grid).

    Independent of the synthesis LMI: the closed loop A_cl = A + B2F, C_cl = C1 + D12F with
    the actual gain F(ρ) and Lyapunov matrix P(ρ) = X(ρ)⁻¹ (Ṗ = -PẊP) must satisfy

        [[Ṗ + A_clᵀP + PA_cl + C_clᵀC_cl, PB1], [B1ᵀP, -γ²I]] < 0

    at every point and rate vertex, which is (3.31) after the congruence diag(X⁻¹, I, I)
    and a Schur complement on its -I block.  Evaluated in the design's balanced
    coordinates (a congruence: signs are unchanged).
    """
    prob = design.problem
    pts = refined_grid(prob.grid) if check_grid is None else np.atleast_2d(check_grid)
    p = prob.plant_at(pts, output_feedback=False)
    phi, dphi = prob.basis_at(pts)
    d = design.state_scaling
    A, B1, C1 = scale_states(d, p["A"], p["B1"], p["C1"])
    (B2,) = scale_states(d, B=p["B2"])
    Xs_coeff = design.X / np.multiply.outer(d, d)[None]
    Xs = combine(phi, Xs_coeff)
    F = sf_gain(B2, Xs, C1, p["D12"])                       # gain in balanced coordinates
    Acl, Ccl = A + B2 @ F, C1 + p["D12"] @ F
    P = np.linalg.inv(Xs)
    verts = rate_vertices(prob.rate_bounds, _active(dphi))
    Xdot = np.einsum("gmj,rj,mab->grab", dphi, verts, Xs_coeff)
    Pdot = -P[:, None] @ Xdot @ P[:, None]
    T = lambda M: np.swapaxes(M, -1, -2)  # noqa: E731
    Q = Pdot + (T(Acl) @ P + P @ Acl + T(Ccl) @ Ccl)[:, None]
    S = np.broadcast_to((P @ B1)[:, None], Q.shape[:2] + (Q.shape[-1], B1.shape[2]))
    Xorig = combine(phi, design.X)
    gains = sf_gain(p["B2"], Xorig, p["C1"], p["D12"], d)
    return certificate_summary(design.gamma ** 2, Q, S, np.zeros((B1.shape[2],) * 2), pts,
                               verts, Xorig, np.linalg.norm(gains, 2, axis=(1, 2)),
                               np.linalg.eigvals(Acl), squared=True)


def certificate_summary(level, Q, S, R, pts, verts, lyap, gain_norms, poles, *,
                        squared: bool) -> LPVCertificate:
    """Summarize the LMIs [[Q, S], [Sᵀ, R - level·I]] over (point, vertex) stacks.

    ``level`` is γ (``squared=False``) or γ² (``squared=True``); R is (k, k) or one per
    (point, vertex); ``lyap`` (P, k, k) the
    Lyapunov matrices whose positivity is required, ``gain_norms`` (P,) and ``poles``
    (P, n) the frozen closed-loop eigenvalues.
    """
    G, V = Q.shape[:2]
    nq, ns = Q.shape[-1], S.shape[-1]
    R = np.broadcast_to(R, (G, V, ns, ns))
    full = np.zeros((G, V, nq + ns, nq + ns))
    full[..., :nq, :nq] = Q
    full[..., :nq, nq:] = S
    full[..., nq:, :nq] = np.swapaxes(S, -1, -2)
    full[..., nq:, nq:] = R - level * np.eye(ns)
    top = np.linalg.eigvalsh(0.5 * (full + np.swapaxes(full, -1, -2)))[..., -1]
    k, r = np.unravel_index(int(np.argmax(top)), top.shape)
    eig_l = np.linalg.eigvalsh(lyap)
    min_eig = float(np.min(eig_l))
    cond = float(np.max(eig_l[:, -1] / eig_l[:, 0])) if min_eig > 0 else np.inf
    need = float(np.max(gamma_from_schur(Q, S, R)))
    if squared:
        need = float(np.sqrt(max(need, 0.0)))
    max_eig = float(top[k, r])
    return LPVCertificate(
        passed=bool(max_eig < 0 and min_eig > 0),
        gamma=float(np.sqrt(level) if squared else level),
        gamma_certified=need if min_eig > 0 else np.inf,
        max_lmi_eig=max_eig, worst_point=pts[k].copy(), worst_rate=verts[r].copy(),
        min_X_eig=min_eig, max_gain_norm=float(np.max(gain_norms)), max_cond_X=cond,
        max_pole_real=float(np.max(poles.real)), grid_points_checked=int(G),
        rate_vertices_checked=int(V))
