"""Generic LMI machinery: affine LMIs in one decision vector, solved with a strictness margin.

A problem is a decision vector v ∈ R^nv, box bounds on some of its entries, a linear cost,
and stacks of symmetric LMIs F(v) ≤ 0 whose entries are affine in v.  An
:class:`LMIStack` holds a batch of equal-size LMIs (one per grid point, rate vertex, Markov
mode, polytope vertex, … along its leading axes), built block by block; matrix variables
are coordinates in :func:`sym_basis` or :func:`unit_basis`, and :func:`sandwich` gives the
coefficients of L·(Σ_i w_i V_i)·R, whose weights w are basis-function values at grid points
(Sect. 3.4, X(ρ) = Σ φ_i(ρ) X_i) or transition probabilities coupling the modes of a Markov
jump system (Sect. 6.4.3, E_i(X) = Σ_j p_ij X_j).

:func:`solve_two_stage` imposes every LMI as F(v) ≤ -ε I, with ε a margin relative to the
scale the solver's residuals are measured against, so strict LMIs stay strict at the point
returned, and minimizes the cost; an optional second stage re-optimizes a conditioning
objective under bounds built from the first-stage point (a backed-off optimum).  Each solve
runs the structured interior-point method of :mod:`synth.solvers.sdp` and falls back to
cvxpy/Clarabel (:func:`cvx_problem`, one PSD cone per LMI) where it does not converge, or
goes to Clarabel directly (``solver="clarabel"``).  Statuses are recorded, never trusted:
the caller's certificate judges the point.

Nothing here knows where the LMIs come from: the LPV equations of Chapter 3 are
:mod:`synth.solvers.lpv_sf` and :mod:`synth.solvers.lpv_of`.

Example: min tr P s.t. AᵀP + PA + Q ≤ 0, whose optimum is the Lyapunov solution.

>>> A, Q = np.array([[-1.0, 2.0], [0.0, -3.0]]), np.eye(2)
>>> E = sym_basis(2)
>>> lyap = LMIStack((), (2,), E.shape[0])
>>> lyap.add(0, 0, sandwich(A.T, E, None, np.ones(1)), slice(0, 3))
>>> lyap.add(0, 0, 0.5 * Q)
>>> res = solve_two_stage(lmi_groups([lyap]), 3, cost1=np.trace(E, axis1=1, axis2=2),
...                       bounds1=[], margin=1e-9, what="Lyapunov")
>>> P = from_coords(res.v, E, 1)[0]
>>> bool(np.allclose(A.T @ P + P @ A + Q, 0, atol=1e-5))   # stage 1: 1e-6 relative gap
True
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from synth.errors import InfeasibleError
from synth.solvers.sdp import Congruence, IPMState, minimize

# cvxpy's status strings (cvxpy.settings), here so that cvxpy, two seconds of import, is
# imported only by a solve that reaches Clarabel.
OPTIMAL, OPTIMAL_INACCURATE = "optimal", "optimal_inaccurate"
INFEASIBLE, INFEASIBLE_INACCURATE = "infeasible", "infeasible_inaccurate"

# Clarabel defaults for the two stages (the caller's ``solver_options`` override them, and the
# structured method adopts their gap and feasibility tolerances).  LMIs that couple every
# variable at every point (each X_i at every grid point, each X_j in every mode) gain nothing
# from chordal decomposition, which only adds variables.  Stage 1 is usually solved at an
# infimum approached as a matrix variable turns singular, where the last digits cost many
# iterations and only the optimal level is kept: a 1e-6 relative gap suffices.
STAGE1_OPTIONS = {"chordal_decomposition_enable": False, "tol_gap_rel": 1e-6,
                  "tol_gap_abs": 1e-6}
STAGE2_OPTIONS = {"chordal_decomposition_enable": False}
CLARABEL_TOL = 1e-8                     # Clarabel's default gap and feasibility tolerances
SOLVERS = ("auto", "clarabel")
#: Status of a structured solve stopped early because its margin is too small for its point.
STOPPED = "stopped to re-solve at its point's scale (structured IPM)"
#: Relative change of the iterate's scale between two near-optimal iterates below which a
#: solve whose margin is too small for that scale is stopped (:func:`_design_stage`).
SCALE_SETTLED = 1e-4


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
    """Diagonal state scaling d (powers of 2) balancing the stack-averaged |A|, |B|, |C|.

    A, B, C are (P, ·, ·) stacks (grid points, modes) sharing one state scaling.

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


# ----------------------------------------------------------------------------- LMI assembly

class LMIStack:
    """A stack of symmetric LMIs F(v) = T(v) + T(v)ᵀ, each entry affine in the vector v.

    ``T`` has shape ``lead + (s, s, nv + 1)``; slot 0 of the last axis is the constant term.
    Every ``add`` places a block term Z at block (i, j), i ≥ j: the final matrix holds Z at
    (i, j) and Zᵀ at (j, i), or Z + Zᵀ on the diagonal (pass S/2 for a symmetric S).
    ``add_sandwich`` adds the term of :func:`sandwich` and keeps its factors, from which
    :meth:`congruence` gives the solver the Kronecker form of the coefficients.
    """

    def __init__(self, lead: tuple[int, ...], blocks: tuple[int, ...], nv: int):
        self.off = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
        s = int(self.off[-1])
        self.lead, self.size, self.nv = lead, s, nv
        self.T = np.zeros(lead + (s, s, nv + 1))
        self._sandwiches: list[tuple] = []
        self._plain: list[slice] = []

    def add(self, i: int, j: int, value: np.ndarray, cols: slice | None = None):
        """Add ``value`` (broadcast to lead + block [+ (len(cols),)]) at block (i, j)."""
        if cols is not None:
            self._plain.append(cols)
        self._add(i, j, value, cols)

    def add_sandwich(self, i: int, j: int, L: np.ndarray | None, E: np.ndarray,
                     R: np.ndarray | None, w: np.ndarray, cols: slice, scale: float = 1.0):
        """``add(i, j, scale · sandwich(L, E, R, w), cols)``, the factors kept.

        L, R and w broadcast against ``lead`` (as ``sandwich``'s leading axes do).
        """
        self._add(i, j, scale * sandwich(L, E, R, w), cols)
        self._sandwiches.append((i, j, L, E, R, w, cols, scale))

    def _add(self, i: int, j: int, value: np.ndarray, cols: slice | None):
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
        dg = self._scaling()
        F *= -(dg[..., :, None] * dg[..., None, :])[..., None]
        return F.reshape(-1, self.nv + 1)

    def _scaling(self) -> np.ndarray:
        """The diagonal of D in :meth:`psd_rows` (lead + (s,)); F_ii = 2 T_ii."""
        idx = np.arange(self.size)
        w = np.sum(np.abs(2.0 * self.T[..., idx, idx, :]), axis=-1)
        return 1.0 / np.sqrt(np.where(w > 0, w, 1.0))

    def congruence(self) -> Congruence | None:
        """The coefficients of :meth:`psd_rows` in the Kronecker form of ``sdp.Congruence``.

        Available when every ``add_sandwich`` filled the same columns with the same basis of
        symmetric matrices, those columns being the M·npx coordinates of M matrix variables,
        and no plain ``add`` touched them (else None).  A term scale·L(Σ w_i V_i)R at block (i, j) is, in -D F D,
        -scale·w_i Sym(A V_i Bᵀ) with A = D·(L in the rows of block i), B = D·(Rᵀ in the rows
        of block j); terms with equal weights and B are merged (A summed), equal factors kept
        once.
        """
        if not self._sandwiches:
            return None
        _, _, _, E, _, _, cols, _ = self._sandwiches[0]
        n = E.shape[1]
        if any(c != cols or F is not E for _, _, _, F, _, _, c, _ in self._sandwiches):
            return None
        if E.shape[2] != n or not np.array_equal(E, np.swapaxes(E, 1, 2)):
            return None
        if any(c.start < cols.stop and cols.start < c.stop for c in self._plain):
            return None
        dg, K, s = self._scaling(), self.count, self.size

        def embed(block: int, M: np.ndarray | None) -> np.ndarray:
            out = np.zeros(self.lead + (s, n))
            out[..., self.off[block]:self.off[block + 1], :] = np.eye(n) if M is None else M
            return (dg[..., :, None] * out).reshape(K, s, n)

        merged: list[list] = []
        for i, j, L, _, R, w, _, scale in self._sandwiches:
            a = -scale * np.broadcast_to(w, self.lead + (w.shape[-1],)).reshape(K, -1)
            A, B = embed(i, L), embed(j, None if R is None else np.swapaxes(R, -1, -2))
            if (cols.stop - cols.start) != a.shape[1] * E.shape[0]:
                return None
            same = [t for t in merged if np.array_equal(t[0], a) and np.array_equal(t[2], B)]
            if same:
                same[0][1] = same[0][1] + A
            else:
                merged.append([a, A, B])
        factors: list[np.ndarray] = []

        def index(F: np.ndarray) -> int:
            for k, G in enumerate(factors):
                if np.array_equal(G, F):
                    return k
            factors.append(F)
            return len(factors) - 1

        terms = tuple((a, index(A), index(B)) for a, A, B in merged)
        return Congruence(cols.start, E, tuple(factors), terms)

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

class LMIGroup(tuple):
    """(rows, K, s): the solver-facing form of :meth:`LMIStack.psd_rows`, which unpacks as
    that triple, with the stack's :meth:`LMIStack.congruence` as ``congruence``."""

    def __new__(cls, rows: np.ndarray, K: int, s: int, congruence: Congruence | None = None):
        self = super().__new__(cls, (rows, K, s))
        self.congruence = congruence
        return self


def lmi_groups(stacks) -> list[LMIGroup]:
    """One :class:`LMIGroup` per stack."""
    return [LMIGroup(s.psd_rows(), s.count, s.size, s.congruence()) for s in stacks]


def cvx_problem(groups, eps: np.ndarray, nv: int, cost: np.ndarray, bounds):
    """min cost·v s.t. mat(rows_g @ [1; v]) ⪰ ε_g I for every group, plus box bounds.

    Each group (rows, K, s) becomes one N-dimensional PSD constraint, which cvxpy keeps as
    K separate cones; ``bounds`` is a list of (index, lower, upper), None for no bound.
    Returns (problem, v).
    """
    import cvxpy as cp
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


@dataclass(frozen=True)
class StageSolve:
    """One solve of :func:`_solve_stage`: the point (or None), its status, the seconds of
    canonicalization and of solving, and for a structured solve stopped by its ``rescale``
    (status :data:`STOPPED`) the ``sdp.IPMState`` to run it on from."""

    v: np.ndarray | None
    status: str
    compile_s: float
    solve_s: float
    state: IPMState | None = None


def _solve_stage(groups, eps: np.ndarray, nv: int, cost: np.ndarray, bounds, run: SolverRun,
                 label: str, optional: bool = False,
                 rescale: Callable[[np.ndarray], bool] | None = None,
                 start: IPMState | None = None) -> StageSolve:
    """Solve :func:`cvx_problem` (with ``start``, the state of the same problem's stopped
    structured solve: that solve run on from there).

    ``run.solver == "auto"`` runs the structured interior-point method of
    :mod:`synth.solvers.sdp` first (a few times faster on gridded LPV problems) and falls
    back to Clarabel when it does not converge, so Clarabel alone decides infeasibility;
    ``"clarabel"`` goes straight to Clarabel.  An ``optional`` solve (one whose failure
    keeps a point already found) skips Clarabel when the structured method diverged, the
    sign of an infeasible problem.  ``rescale`` (structured method only, see
    :func:`synth.solvers.sdp.solve_lmi`) may stop the solve at a near-optimal iterate, which
    is returned with status :data:`STOPPED`.
    """
    opts, ipm_s = run.options, 0.0
    if run.solver == "auto":
        t0 = time.perf_counter()
        res = minimize(groups, eps, nv, cost, bounds,
                       gap_tol=opts.get("tol_gap_rel", CLARABEL_TOL),
                       feas_tol=opts.get("tol_feas", CLARABEL_TOL), rescale=rescale,
                       start=start)
        ipm_s = time.perf_counter() - t0
        status = None
        if res.status == "rescale":
            status = STOPPED
        elif res.v is not None:
            status = ("optimal (structured IPM)" if res.status == "optimal" else
                      f"{OPTIMAL_INACCURATE} (structured IPM, objective gap {res.gap:.1e})")
        elif optional and res.status == "diverged":
            status = "diverged (structured IPM)"
        run.report(label, status or f"{res.status} (structured IPM), trying Clarabel",
                   res.iterations, ipm_s)
        if status is not None:
            return StageSolve(res.v, status, 0.0, ipm_s, res.state)
    import cvxpy as cp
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
    ok = status in (OPTIMAL, OPTIMAL_INACCURATE) and v.value is not None
    return StageSolve(np.array(v.value) if ok else None, status, prob.compilation_time or 0.0,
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

    The structured method is asked to stop the first solve as soon as its iterate is near
    optimal (:data:`synth.solvers.sdp.RESCALE_GAP`), already that large, and its scale has
    settled (moved by less than :data:`SCALE_SETTLED` since the previous near-optimal
    iterate), since only that scale is used.  Solved to the end, the back-off stage of
    ``ch3_lpv_of_hat`` (a point of scale 22.6 against data of scale 1) took 40 iterations and
    ended "inaccurate": at a margin 22.6 × too small for the point, the dual residual's
    rounding floor (4e-11) kept the objective gap at 2e-8, above its 1e-8 tolerance.  It now
    stops at iteration 24, at a scale within 2e-5 of the final one.  (Without the settling
    test, ``ch6_paa_pap_of``'s stopped at a scale of 7319 still growing by 7 % per iteration,
    and its design moved beyond the golden tolerance.)  Should the re-solve fail, the stopped
    solve is run on from the iterate it stopped at (``sdp.IPMState``), to its end at its own
    margin: the iterates of the solve never stopped, so the point it would have returned.
    The re-solve is ``optional`` (a diverged structured solve, the sign of a margin too
    large for the problem, is not handed to Clarabel) since a point is at hand either way:
    on ``lpv_wu96`` the re-solve at the point's scale diverges, Clarabel then failed too
    (3.7 CPU s), and the completion was solved again from the start (30 + 25 + 46
    iterations; now 30 + 25 + 16).

    Returns (v or None, statuses, compile_s, solve_s, first): ``first`` is the status of the
    solve at the data's margin run to the end (the completion, if the first one stopped),
    the one that tells an infeasible stage.
    """
    eps = margin * data_scale
    seen: list[np.ndarray] = []                 # the scale at the last near-optimal iterate

    def too_small(v: np.ndarray) -> bool:
        scale = np.maximum(data_scale, _solution_scale(groups, v))
        return bool(np.any(margin * scale > 2.0 * eps))

    def settled_and_too_small(v: np.ndarray) -> bool:
        scale = np.maximum(data_scale, _solution_scale(groups, v))
        settled = bool(seen) and np.all(np.abs(scale - seen[0]) <= SCALE_SETTLED * seen[0])
        seen[:] = [scale]
        return settled and bool(np.any(margin * scale > 2.0 * eps))

    one = _solve_stage(groups, eps, nv, cost, bounds, run, label, rescale=settled_and_too_small)
    v, statuses, first = one.v, [one.status], one.status
    compile_s, solve_s = one.compile_s, one.solve_s
    if first in (INFEASIBLE, INFEASIBLE_INACCURATE):
        return None, statuses, compile_s, solve_s, first
    stopped = first == STOPPED
    if v is not None and (stopped or too_small(v)):
        scale = np.maximum(data_scale, _solution_scale(groups, v))
        two = _solve_stage(groups, margin * scale, nv, cost, bounds, run,
                           f"{label}, re-solved at the point's scale", optional=True)
        statuses.append(two.status)
        compile_s, solve_s = compile_s + two.compile_s, solve_s + two.solve_s
        v2 = two.v
        if v2 is None and stopped:
            end = _solve_stage(groups, eps, nv, cost, bounds, run,
                               f"{label}, completed at the data's scale", start=one.state)
            v2, first = end.v, end.status
            statuses.append(first)
            compile_s, solve_s = compile_s + end.compile_s, solve_s + end.solve_s
        v = v2 if v2 is not None or stopped else v
    return v, statuses, compile_s, solve_s, first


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


def solve_two_stage(groups, nv: int, *, cost1: np.ndarray, bounds1, margin: float, what: str,
                    cost2: np.ndarray | None = None, bounds2=None, stage2_groups=(),
                    solver_options: dict | None = None, solver: str = "auto",
                    progress: Callable[[str], None] | None = None,
                    advice: str = "") -> TwoStage:
    """min cost1·v under the LMIs; then, if ``cost2`` is given, min cost2·v under stage 2's.

    Stage 1 optimizes performance; stage 2 re-optimizes a conditioning objective under
    bounds ``bounds2(v1)`` built from the stage-1 point (a backed-off performance level).

    Parameters
    ----------
    groups : list
        LMIs F(v) ≤ 0 from :func:`lmi_groups`, each imposed as F(v) ≤ -ε I with
        ε = ``margin`` times the scale the solver's residuals are measured against (see
        :func:`_design_stage`), so strict LMIs stay strict at the returned point.
    nv : int
        Length of the decision vector v.
    cost1, cost2 : ndarray, shape (nv,)
        Linear costs of the two stages; no ``cost2``: a single stage.
    bounds1 : list of (index, lower, upper)
        Box constraints of stage 1 (None: unbounded; lower == upper fixes the entry).
    bounds2 : callable
        ``bounds2(v1)`` builds stage 2's box constraints from the stage-1 point.
    stage2_groups : list
        LMIs imposed in stage 2 only.
    what : str
        The problem's name, which starts every error message; ``advice`` ends the
        messages of an infeasible problem (what to check or change in the caller's terms).
    solver_options, solver, progress
        Clarabel's options (under :data:`STAGE1_OPTIONS`, :data:`STAGE2_OPTIONS`), one of
        :data:`SOLVERS` (see :func:`_solve_stage`), and a callable that receives one line
        per solve (see :class:`SolverRun`).

    Returns
    -------
    TwoStage
        Statuses are recorded, not trusted: an "optimal_inaccurate" point is kept for the
        caller's certificate to judge.

    Raises
    ------
    InfeasibleError
        Stage 1 has no solution, or stage 2 is infeasible with the margin.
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
    one = _solve_stage(groups, (1.0 if single else 1e-2) * margin * data_scale, nv, cost1,
                       bounds1, run.with_defaults(STAGE1_OPTIONS), label)
    v1, statuses, compile_s, solve_s = one.v, [one.status], one.compile_s, one.solve_s
    if v1 is None:
        raise InfeasibleError(
            f"{what}: the LMIs have no solution (solver status {statuses[-1]!r}). {advice}"
            f"{' ' if advice else ''}If the status is numerical, lower `margin`.")
    if single:
        return TwoStage(v1, v1, tuple(statuses), compile_s, solve_s)
    extra = list(stage2_groups)
    scale2 = np.concatenate([data_scale, _data_scale(extra)])
    v2, st2, c2, s2, first = _design_stage(list(groups) + extra, scale2, margin, nv, cost2,
                                           bounds2(v1), run.with_defaults(STAGE2_OPTIONS),
                                           "stage 2 (back-off)")
    if first in (INFEASIBLE, INFEASIBLE_INACCURATE):
        raise InfeasibleError(
            f"{what}: the LMIs hold only with margins below {margin:g} of their scale "
            f"(stage 1 {statuses[0]!r}, stage 2 {first!r}), i.e. the problem is infeasible "
            f"or marginal. {advice}{' ' if advice else ''}Or allow a larger back-off.")
    # Otherwise stage 1's point is (up to the margin) feasible for stage 2, so a failure
    # here is numerical: keep the stage-1 design and let the certificate speak.
    return TwoStage(v1, v2 if v2 is not None else v1, tuple(statuses + st2), compile_s + c2,
                    solve_s + s2)


def unit(nv: int, i: int, sign: float = 1.0) -> np.ndarray:
    """sign · e_i in R^nv (a linear cost on one decision variable)."""
    e = np.zeros(nv)
    e[i] = sign
    return e
