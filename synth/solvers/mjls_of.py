"""H∞ output feedback for the continuous-time MJLS (6.12) by LMIs, Sect. 6.5, on the shared
machinery of :mod:`synth.solvers.lmi_core`.

Variables per mode i: X_i, Y_i (symmetric n×n), L_i (n×q), F_i (r×n) and g = γ²; the LMIs

    [[X̄_i, X_iW_i + L_iD2_i], [·, −gI]] < 0,
    [[Ȳ_i, (C1_iY_i + D1_iF_i)ᵀ, R_i, W_i], [·, −I, 0, 0], [·, ·, −diag(Y_j), 0], [·, ·, ·, −gI]] < 0,
    [[Y_i, I], [I, X_i]] > 0,

X̄_i = A_iᵀX_i + X_iA_i + L_iC2_i + C2_iᵀL_iᵀ + C1_iᵀC1_i + Σ_j λ_ij X_j,
Ȳ_i = A_iY_i + Y_iA_iᵀ + B_iF_i + F_iᵀB_iᵀ + λ_ii Y_i, R_i = [√λ_ij Y_i]_{j ≠ i, λ_ij > 0},
and the controller v̇ = Ac_i v + Bc_i y, u = Cc_i v of the book:

    Cc_i = F_iY_i⁻¹,  Bc_i = (Y_i⁻¹ − X_i)⁻¹L_i,  Ac_i = (Y_i⁻¹ − X_i)⁻¹M_iY_i⁻¹,
    M_i = −A_iᵀ − X_iA_iY_i − X_iB_iF_i − L_iC2_iY_i − C1_iᵀ(C1_iY_i + D1_iF_i)
          − γ⁻²(X_iW_i + L_iD2_i)W_iᵀ − Σ_j λ_ij Y_j⁻¹Y_i.

Why (our derivation, which fixes three misprints of the book): with the closed-loop
Lyapunov matrix P_i = [[X_i, Y_i⁻¹ − X_i], [Y_i⁻¹ − X_i, X_i − Y_i⁻¹]] and the congruence
Π_i = [[Y_i, I], [Y_i, 0]], the closed loop's coupled bounded-real inequality
A_cl,iᵀP_i + P_iA_cl,i + Σ_j λ_ij P_j + C_cl,iᵀC_cl,i + γ⁻²P_iB_cl,iB_cl,iᵀP_i < 0 becomes a
2×2 block matrix whose diagonal blocks are the Schur complements of the first two LMIs
and whose off-diagonal block vanishes by the choice of M_i, so the LMIs are necessary and
sufficient for a mode-dependent controller of order n.  That derivation gives the lower
right block −γ²I of the first LMI (the book prints −γ⁻²I), the rates λ_ij of row i in R_i
(the book prints λ_ji) and Σ_j over all modes in X̄_i (printed from j = i).  With the
margin the LMIs are imposed strictly, and [[Y, I], [I, X]] > 0 makes Y_i⁻¹ − X_i invertible.

γ² enters linearly (the γ⁻²W_iW_iᵀ term of the book's Ȳ_i is the last Schur block).  Stage
1 minimizes g; stage 2 keeps γ ≤ backoff·γ_opt and maximizes t ≤ λ_min(X_i − Y_i⁻¹), the
conditioning of (Y_i⁻¹ − X_i)⁻¹ in the formulas, with X_i, Y_i capped at their stage-1 size
(the back-off of :mod:`synth.solvers.lpv_of`), less a small trace term (:func:`stage2_cost`).

Elimination (projection lemma).  L_i enters the first LMI as sym(P L_i Q), P = [I; 0],
Q = [C2_i D2_i], and F_i the second as sym(P' F_i Q'), P' = [B_i; D1_i; 0; 0],
Q' = [I 0 0 0].  Such an LMI Φ + sym(P K Q) < 0 has a solution K iff N_Qᵀ Φ N_Q < 0 and
N_Pᵀ Φ N_P < 0 for bases N of the kernels of Q and Pᵀ.  For the first LMI N_P = [0; I] leaves
−gI < 0; for the second N_Q' leaves diag(−I, −Y_j, −gI) < 0, implied by Y_j ≻ 0.  So the
design solves the LMIs N_xᵀ(·)N_x < 0, N_yᵀ(·)N_y < 0 in X_i, Y_i, g only (42 instead of 78
variables per mode) and then, mode by mode, the smallest λ_max of each LMI over L_i (F_i),
a small LMI that has a negative value by the lemma (:func:`recover_gains`).  Its minimizer
may be a large gain: where the eliminated LMIs hold with a small margin (1e-7 at the book's
N = 48, where the re-solve at the point's scale fails), the interior point stops with
λ_max > 0 at |L_i| ~ 10⁴ (docs/results.md), and the gain is the central one instead, the
minimizer of the LMI's Schur complement in the semidefinite order in closed form
(:func:`central_gains`), which makes the LMI negative exactly when the eliminated one is.  The
controller formulas hold for any L_i, F_i that satisfy the LMIs.  The controller is rebuilt at
(1 + RECONSTRUCTION_SLACK) times the LMIs' level, where both LMIs only get more negative.

Balanced units (:class:`Balance`).  The LMIs may be solved for the same problem in other
units: x = T x̄, u = D_u ū, y = D_y ȳ (diagonal, powers of 2) and z̄ = z/s, so that
Ā_i = T⁻¹A_iT, B̄_i = T⁻¹B_iD_u, W̄_i = T⁻¹W_i, C̄1_i = C1_iT/s, D̄1_i = D1_iD_u/s,
C̄2_i = D_y⁻¹C2_iT, D̄2_i = D_y⁻¹D2_i.  A controller (Āc, B̄c, C̄c) of level γ̄ for those
data is (Āc, B̄cD_y⁻¹, D_uC̄c) of level sγ̄ for the model (the closed-loop z, w are the same
signals up to the factor s), so the feasible set is unchanged and only the conditioning
changes.  On the robot models of Sect. 6.6.3 (entries of B up to 265, α = 50, β = 100,
γ ≈ 10³) the unscaled LMIs end in a numerical error of both solvers already for one
Markov state, and solve in balanced units (measured in ``docs/results.md``).  The variables
X, Y, L, F are those of the balanced problem.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from synth.errors import InfeasibleError
from synth.problems.markov import ContinuousMarkovModel
from synth.solvers.lmi_core import (LMIStack, balance_states, from_coords, lmi_groups, sandwich,
                                    solve_two_stage, sym_basis, unit, unit_basis)
from synth.solvers.mjls_of_local import LocalLMI, Support, solve_two_stage_local

#: The controller is rebuilt at this relative margin above the level the LMIs were solved at.
RECONSTRUCTION_SLACK = 1e-3
#: Stage 2 lets X_i, Y_i grow to this multiple of their stage-1 size.
SCALE_ROOM = 1.0
#: Largest coefficient storage (bytes) of the dense LMIs the design falls back to.
DENSE_BYTES = 2 ** 31
#: Weight of the mean eigenvalue of the X_i, Y_i in stage 2's cost (:func:`stage2_cost`).
TRACE_WEIGHT = 1e-4
ADVICE = ("Check that every mode is stabilizable from u (A_i, B_i) and detectable from y "
          "(C2_i, A_i), or raise synthesis.backoff.")


def _t(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


@dataclass(frozen=True)
class Balance:
    """The units the LMIs are solved in (module docstring): ``state`` T (n,), ``input``
    D_u (r,), ``output`` D_y (q,) as diagonals, and the scale ``z`` = s of z."""

    state: np.ndarray
    input: np.ndarray
    output: np.ndarray
    z: float

    @staticmethod
    def identity(model: ContinuousMarkovModel) -> "Balance":
        """The model's own units."""
        n, r, q = model.A.shape[1], model.B.shape[2], model.C2.shape[1]
        return Balance(np.ones(n), np.ones(r), np.ones(q), 1.0)


def _power_of_2(x: np.ndarray) -> np.ndarray:
    return 2.0 ** np.round(np.log2(np.maximum(x, 1e-300)))


def balance_of(model: ContinuousMarkovModel) -> Balance:
    """Balanced units of ``model``: T from :func:`synth.solvers.lmi_core.balance_states` on
    (A, [B W], [C1; C2]); D_u making every column of B̄ of largest entry ≈ 1, D_y every row
    of C̄2; s = the largest entry of [C1 D1] (powers of 2, so that scaling is exact).
    An input or output that is zero in every mode keeps its unit."""
    m = model
    d = balance_states(m.A, np.concatenate([m.B, m.W], axis=2), np.concatenate([m.C1, m.C2], axis=1))
    col = np.max(np.abs(m.B / d[None, :, None]), axis=(0, 1))
    row = np.max(np.abs(m.C2 * d), axis=(0, 2))
    du = np.where(col > 0, 1.0 / _power_of_2(col), 1.0)
    dy = np.where(row > 0, _power_of_2(row), 1.0)
    top = max(float(np.max(np.abs(m.C1))), float(np.max(np.abs(m.D1))))
    return Balance(d, du, dy, float(_power_of_2(np.array(top))) if top > 0 else 1.0)


def balanced(model: ContinuousMarkovModel, b: Balance) -> ContinuousMarkovModel:
    """The model in the units ``b`` (module docstring)."""
    m, T = model, b.state
    return dataclasses.replace(
        m, A=m.A * T[None, None, :] / T[None, :, None], B=m.B / T[None, :, None] * b.input,
        W=m.W / T[None, :, None], C1=m.C1 * T / b.z, D1=m.D1 * b.input / b.z,
        C2=m.C2 * T / b.output[:, None], D2=m.D2 / b.output[:, None])


def unbalanced_controller(Ac, Bc, Cc, b: Balance):
    """A controller of the balanced problem in the model's units: (Ac, Bc D_y⁻¹, D_u Cc)."""
    return Ac, Bc / b.output[None, None, :], Cc * b.input[None, :, None]


@dataclass(frozen=True)
class OFDesign:
    """The LMI variables X, Y (N, n, n), L (N, n, q), F (N, r, n) of the design point (in
    the units ``balance``), the LMIs' level ``gamma_lmi`` there, the optimum ``gamma_opt``
    of stage 1, the level ``gamma`` the controller (Ac, Bc, Cc) was rebuilt at (all three
    levels in the model's units, s times the balanced ones), the controller in the model's
    units and the solver statuses."""

    X: np.ndarray
    Y: np.ndarray
    L: np.ndarray
    F: np.ndarray
    gamma_lmi: float
    gamma_opt: float
    gamma: float
    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    status: tuple[str, ...]
    balance: Balance


@dataclass(frozen=True)
class _Layout:
    E: np.ndarray
    El: np.ndarray
    Ef: np.ndarray
    x: slice
    y: slice
    l: slice
    f: slice
    ig: int
    it: int
    iu: int
    nv: int


def _layout(N: int, n: int, q: int, r: int) -> _Layout:
    E, El, Ef = sym_basis(n), unit_basis(n, q), unit_basis(r, n)
    p = E.shape[0] * N
    ends = np.cumsum([0, p, p, El.shape[0] * N, Ef.shape[0] * N])
    x, y, l_, f = (slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:]))
    k = int(ends[-1])
    return _Layout(E, El, Ef, x, y, l_, f, k, k + 1, k + 2, k + 3)


def _col(i: int) -> slice:
    return slice(i, i + 1)


def of_lmis(model: ContinuousMarkovModel) -> tuple[list[LMIStack], list[LMIStack], _Layout]:
    """The LMIs of the module docstring as F(v) ≤ 0 (one stack per mode and LMI), with t in
    the coupling LMI, and stage 2's caps X_i ⪯ uI, Y_i ⪯ uI."""
    m = model
    N, n = m.A.shape[0], m.A.shape[1]
    r, mw, p, q = m.B.shape[2], m.W.shape[2], m.C1.shape[1], m.C2.shape[1]
    lay = _layout(N, n, q, r)
    E, El, Ef, I_N = lay.E, lay.El, lay.Ef, np.eye(N)
    main, caps = [], []
    for i in range(N):
        e = I_N[i]
        lx = LMIStack((), (n, mw), lay.nv)
        lx.add(0, 0, sandwich(m.A[i].T, E, None, e), lay.x)
        lx.add(0, 0, sandwich(None, El, m.C2[i], e), lay.l)
        lx.add(0, 0, 0.5 * sandwich(None, E, None, m.Lambda[i]), lay.x)
        lx.add(0, 0, 0.5 * m.C1[i].T @ m.C1[i])
        lx.add(1, 0, sandwich(m.W[i].T, E, None, e), lay.x)
        lx.add(1, 0, np.swapaxes(sandwich(None, El, m.D2[i], e), 0, 1), lay.l)
        lx.add(1, 1, -0.5 * np.eye(mw)[..., None], _col(lay.ig))
        out = [j for j in range(N) if j != i and m.Lambda[i, j] > 0]
        ly = LMIStack((), (n, p) + (n,) * len(out) + (mw,), lay.nv)
        ly.add(0, 0, sandwich(m.A[i], E, None, e), lay.y)
        ly.add(0, 0, sandwich(m.B[i], Ef, None, e), lay.f)
        ly.add(0, 0, 0.5 * m.Lambda[i, i] * sandwich(None, E, None, e), lay.y)
        ly.add(1, 0, sandwich(m.C1[i], E, None, e), lay.y)
        ly.add(1, 0, sandwich(m.D1[i], Ef, None, e), lay.f)
        ly.add(1, 1, -0.5 * np.eye(p))
        for k, j in enumerate(out):
            ly.add(2 + k, 0, np.sqrt(m.Lambda[i, j]) * sandwich(None, E, None, e), lay.y)
            ly.add(2 + k, 2 + k, -0.5 * sandwich(None, E, None, I_N[j]), lay.y)
        last = 2 + len(out)
        ly.add(last, 0, m.W[i].T)
        ly.add(last, last, -0.5 * np.eye(mw)[..., None], _col(lay.ig))
        cpl = LMIStack((), (n, n), lay.nv)                     # -[[Y, I], [I, X - tI]]
        cpl.add(0, 0, -0.5 * sandwich(None, E, None, e), lay.y)
        cpl.add(1, 0, -np.eye(n))
        cpl.add(1, 1, -0.5 * sandwich(None, E, None, e), lay.x)
        cpl.add(1, 1, 0.5 * np.eye(n)[..., None], _col(lay.it))
        main += [lx, ly, cpl]
        for rng_ in (lay.x, lay.y):
            cap = LMIStack((), (n,), lay.nv)
            cap.add(0, 0, 0.5 * sandwich(None, E, None, e), rng_)
            cap.add(0, 0, -0.5 * np.eye(n)[..., None], _col(lay.iu))
            caps.append(cap)
    return main, caps, lay


def _mode(sl: slice, i: int, size: int) -> slice:
    """Mode i's ``size`` coordinates in the stacked range ``sl``."""
    return slice(sl.start + i * size, sl.start + (i + 1) * size)


def _x_lmi(m: ContinuousMarkovModel, lay: _Layout, i: int) -> tuple[LMIStack, Support, list]:
    """Mode i's first LMI in X_j (j = i or λ_ij ≠ 0), L_i, g: (stack, support, local slices
    of the X's, L_i and g)."""
    n, mw = m.A.shape[1], m.W.shape[2]
    E, El = lay.E, lay.El
    xs = [j for j in range(m.N) if j == i or m.Lambda[i, j] != 0]
    sx = Support([_mode(lay.x, j, E.shape[0]) for j in xs] + [_mode(lay.l, i, El.shape[0]),
                                                               _col(lay.ig)])
    x, l_, g = slice(0, len(xs) * E.shape[0]), sx.slices[len(xs)], sx.slices[-1]
    e, one = np.array([1.0 if j == i else 0.0 for j in xs]), np.ones(1)
    lx = LMIStack((), (n, mw), sx.nv)
    lx.add(0, 0, sandwich(m.A[i].T, E, None, e), x)
    lx.add(0, 0, sandwich(None, El, m.C2[i], one), l_)
    lx.add(0, 0, 0.5 * sandwich(None, E, None, m.Lambda[i, xs]), x)
    lx.add(0, 0, 0.5 * m.C1[i].T @ m.C1[i])
    lx.add(1, 0, sandwich(m.W[i].T, E, None, e), x)
    lx.add(1, 0, np.swapaxes(sandwich(None, El, m.D2[i], one), 0, 1), l_)
    lx.add(1, 1, -0.5 * np.eye(mw)[..., None], g)
    return lx, sx, [x, l_, g]


def _y_lmi(m: ContinuousMarkovModel, lay: _Layout, i: int) -> tuple[LMIStack, Support, list]:
    """Mode i's second LMI in Y_i, the Y_j with λ_ij > 0, F_i, g: (stack, support, local
    slices of the Y's, F_i and g)."""
    n, p, mw = m.A.shape[1], m.C1.shape[1], m.W.shape[2]
    E, Ef = lay.E, lay.Ef
    out = [j for j in range(m.N) if j != i and m.Lambda[i, j] > 0]
    sy = Support([_mode(lay.y, j, E.shape[0]) for j in [i] + out]
                 + [_mode(lay.f, i, Ef.shape[0]), _col(lay.ig)])
    y, f, g = slice(0, (1 + len(out)) * E.shape[0]), sy.slices[len(out) + 1], sy.slices[-1]
    I_k, one = np.eye(1 + len(out)), np.ones(1)
    ly = LMIStack((), (n, p) + (n,) * len(out) + (mw,), sy.nv)
    ly.add(0, 0, sandwich(m.A[i], E, None, I_k[0]), y)
    ly.add(0, 0, sandwich(m.B[i], Ef, None, one), f)
    ly.add(0, 0, 0.5 * m.Lambda[i, i] * sandwich(None, E, None, I_k[0]), y)
    ly.add(1, 0, sandwich(m.C1[i], E, None, I_k[0]), y)
    ly.add(1, 0, sandwich(m.D1[i], Ef, None, one), f)
    ly.add(1, 1, -0.5 * np.eye(p))
    for k, j in enumerate(out):
        ly.add(2 + k, 0, np.sqrt(m.Lambda[i, j]) * sandwich(None, E, None, I_k[0]), y)
        ly.add(2 + k, 2 + k, -0.5 * sandwich(None, E, None, I_k[1 + k]), y)
    last = 2 + len(out)
    ly.add(last, 0, m.W[i].T)
    ly.add(last, last, -0.5 * np.eye(mw)[..., None], g)
    return ly, sy, [y, f, g]


def _projected(stack: LMIStack, basis: np.ndarray, keep: np.ndarray) -> LMIStack:
    """The LMI basisᵀ F basis ≤ 0 of ``stack`` (F ≤ 0) in its local variables ``keep``."""
    out = LMIStack((), (basis.shape[1],), keep.size)
    T = np.einsum("bj,ibk->ijk", basis, np.einsum("ai,abk->ibk", basis, stack.T))
    out.T[...] = T[..., np.concatenate([[0], keep + 1])]
    return out


def _range(sl: slice) -> np.ndarray:
    return np.arange(sl.start, sl.stop)


def of_local_lmis(model: ContinuousMarkovModel, eliminate: bool = False
                  ) -> tuple[list[LocalLMI], list[LocalLMI], _Layout]:
    """The LMIs of :func:`of_lmis`, each in its own variables (:mod:`synth.solvers.mjls_of_local`):
    the first in X_j (j = i and λ_ij ≠ 0), L_i, g; the second in Y_i, the Y_j with λ_ij > 0,
    F_i, g; the coupling in X_i, Y_i, t; the caps in X_i or Y_i and u.  Same global layout.

    ``eliminate``: L_i and F_i removed by the projection lemma (module docstring): the first
    LMI becomes N_xᵀ(·)N_x ≤ 0 with N_x a basis of ker [C2_i D2_i], the second N_yᵀ(·)N_y
    ≤ 0 with N_y = diag(ker [B_iᵀ D1_iᵀ], I) (its other complement, the lower right
    diag(−I, −Y_j, −gI), holds with Y_j ≻ 0); :func:`recover_gains` then finds L_i, F_i."""
    m = model
    N, n = m.A.shape[0], m.A.shape[1]
    r, q = m.B.shape[2], m.C2.shape[1]
    lay = _layout(N, n, q, r)
    E = lay.E
    one = np.ones(1)
    main, caps = [], []
    for i in range(N):
        (lx, sx, (x, _, gx)), (ly, sy, (y, _, gy)) = _x_lmi(m, lay, i), _y_lmi(m, lay, i)
        sup_x, sup_y = sx.support, sy.support
        if eliminate:
            keep = np.concatenate([_range(x), _range(gx)])
            lx = _projected(lx, sla.null_space(np.hstack([m.C2[i], m.D2[i]])), keep)
            sup_x = sup_x[keep]
            kerB = sla.null_space(np.hstack([m.B[i].T, m.D1[i].T]))
            rest = ly.size - kerB.shape[0]
            keep = np.concatenate([_range(y), _range(gy)])
            ly = _projected(ly, sla.block_diag(kerB, np.eye(rest)), keep)
            sup_y = sup_y[keep]
        sc = Support([_mode(lay.x, i, E.shape[0]), _mode(lay.y, i, E.shape[0]), _col(lay.it)])
        xc, yc, tc = sc.slices
        cpl = LMIStack((), (n, n), sc.nv)                      # -[[Y, I], [I, X - tI]]
        cpl.add(0, 0, -0.5 * sandwich(None, E, None, one), yc)
        cpl.add(1, 0, -np.eye(n))
        cpl.add(1, 1, -0.5 * sandwich(None, E, None, one), xc)
        cpl.add(1, 1, 0.5 * np.eye(n)[..., None], tc)
        main += [LocalLMI.of(lx, sup_x), LocalLMI.of(ly, sup_y),
                 LocalLMI.of(cpl, sc.support)]
        for rng_ in (lay.x, lay.y):
            su = Support([_mode(rng_, i, E.shape[0]), _col(lay.iu)])
            cap = LMIStack((), (n,), su.nv)
            cap.add(0, 0, 0.5 * sandwich(None, E, None, one), su.slices[0])
            cap.add(0, 0, -0.5 * np.eye(n)[..., None], su.slices[1])
            caps.append(LocalLMI.of(cap, su.support))
    return main, caps, lay


def _gain_lmi(stack: LMIStack, support: Support, v: np.ndarray, gain: slice) -> LMIStack:
    """``stack`` at the known variables v[support] with only the local ``gain`` variables
    left, and λ_max of the LMI as one more variable s: F(gain) − sI ≤ 0."""
    known = np.setdiff1d(np.arange(support.nv), _range(gain))
    out = LMIStack((), (stack.size,), gain.stop - gain.start + 1)
    out.T[..., 0] = stack.T[..., 0] + stack.T[..., known + 1] @ v[support.support[known]]
    out.T[..., 1:-1] = stack.T[..., gain.start + 1:gain.stop + 1]
    out.add(0, 0, -0.5 * np.eye(stack.size)[..., None], _col(out.nv - 1))
    return out


#: Largest condition number of D2_iD2_iᵀ (D1_iᵀD1_i) for the central gain of :func:`central_gains`.
CENTRAL_COND = 1e12


@dataclass(frozen=True)
class CentralGains:
    """The central gains of :func:`central_gains`: ``L`` (N, n, q), ``F`` (N, r, n), and per
    mode whether each exists (``has_l``, ``has_f``: D2_iD2_iᵀ, D1_iᵀD1_i invertible)."""

    L: np.ndarray
    F: np.ndarray
    has_l: np.ndarray
    has_f: np.ndarray


def _invertible(G: np.ndarray) -> np.ndarray:
    return np.linalg.cond(G) < CENTRAL_COND


def central_gains(model: ContinuousMarkovModel, X, Y, g: float) -> CentralGains:
    """The gains that minimize the Schur complements of both LMIs in the order of positive
    semidefinite matrices, for given X_i, Y_i and g = γ² (module docstring's LMIs).

    The first LMI is, by its −gI block, X̄_i + (X_iW_i + L_iD2_i)(·)ᵀ/g < 0: a quadratic
    Φ + L_iH + HᵀL_iᵀ + L_iGL_iᵀ in L_i with Φ = A_iᵀX_i + X_iA_i + C1_iᵀC1_i + Σ_j λ_ijX_j
    + X_iW_iW_iᵀX_i/g, H = C2_i + D2_iW_iᵀX_i/g, G = D2_iD2_iᵀ/g; completing the square,
    L_i = −HᵀG⁻¹ = −(gC2_iᵀ + X_iW_iD2_iᵀ)(D2_iD2_iᵀ)⁻¹ leaves Φ − HᵀG⁻¹H, below the value at
    every other L_i.  Likewise the second LMI's Schur complement (of its −I, −diag(Y_j), −gI
    blocks) is quadratic in F_i with Hessian D1_iᵀD1_i and F_i = −(D1_iᵀD1_i)⁻¹(B_iᵀ +
    D1_iᵀC1_iY_i).  So, where D2_iD2_iᵀ and D1_iᵀD1_i are invertible, these gains make the
    full LMIs negative definite exactly when the eliminated ones are (the projection lemma of
    the module docstring, constructively), with no solve and no bound on |L_i|, |F_i| needed.
    """
    m = model
    G2 = m.D2 @ _t(m.D2)
    G1 = _t(m.D1) @ m.D1
    has_l, has_f = _invertible(G2), _invertible(G1)
    eye_q, eye_r = np.eye(G2.shape[1]), np.eye(G1.shape[1])
    L = -_t(np.linalg.solve(np.where(has_l[:, None, None], G2, eye_q),
                            g * m.C2 + m.D2 @ _t(m.W) @ X))
    F = -np.linalg.solve(np.where(has_f[:, None, None], G1, eye_r), _t(m.B) + _t(m.D1) @ m.C1 @ Y)
    return CentralGains(L, F, has_l, has_f)


def recover_gains(model: ContinuousMarkovModel, v: np.ndarray, margin: float) -> np.ndarray | None:
    """L_i and F_i for the X, Y, g of ``v`` (the layout of :func:`of_local_lmis`).

    Per mode and LMI: the gain that makes the LMI most negative, min s s.t. F(L_i) ⪯ sI, a
    small LMI solved by :func:`synth.solvers.lmi_core.solve_two_stage`; where that gives no
    negative s (the eliminated LMIs hold with a margin too small for the interior point's
    accuracy at the size of that gain, docs/results.md), the central gain of
    :func:`central_gains` if it makes the LMI negative.  ``v`` with the gains, or None when a
    mode has neither."""
    m = model
    N, n = m.A.shape[0], m.A.shape[1]
    lay = _layout(N, n, m.C2.shape[1], m.B.shape[2])
    v = v.copy()
    central = None
    for i in range(N):
        for build, rng_, size in ((_x_lmi, lay.l, lay.El.shape[0]), (_y_lmi, lay.f, lay.Ef.shape[0])):
            stack, sup, (_, gain, _) = build(m, lay, i)
            small = _gain_lmi(stack, sup, v, gain)
            try:
                res = solve_two_stage(lmi_groups([small]), small.nv, bounds1=[], margin=margin,
                                      cost1=unit(small.nv, small.nv - 1),
                                      what=f"gains of Markov state {i + 1}")
                found = res.v[:-1] if res.v[-1] < 0 else None
            except InfeasibleError:
                found = None
            if found is None:
                if central is None:                # depends on X, Y, g only: once
                    X, Y = (from_coords(v[sl], lay.E, N) for sl in (lay.x, lay.y))
                    central = central_gains(m, X, Y, v[lay.ig])
                found = _central_if_negative(stack, sup, v, gain, central, i, build is _x_lmi)
            if found is None:
                return None
            v[_mode(rng_, i, size)] = found
    return v


def _central_if_negative(stack: LMIStack, support: Support, v: np.ndarray, gain: slice,
                         central: CentralGains, i: int, first: bool) -> np.ndarray | None:
    """Mode i's central L_i (``first``) or F_i as coordinates of ``gain``, if it exists and
    makes ``stack`` (at the known variables of v) negative definite; else None."""
    if not (central.has_l[i] if first else central.has_f[i]):
        return None
    w = (central.L[i] if first else central.F[i]).reshape(-1)
    small = _gain_lmi(stack, support, v, gain)
    M = -(small.psd_rows() @ np.concatenate([[1.0], w, [0.0]])).reshape(small.size, small.size)
    return w if float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T)))) < 0 else None


def controller(model: ContinuousMarkovModel, X, Y, L, F, gamma: float):
    """(Ac, Bc, Cc) stacks from the LMI variables by the formulas of the module docstring."""
    m = model
    Yinv = np.linalg.inv(Y)
    Yinv = 0.5 * (Yinv + _t(Yinv))
    D = Yinv - X                                            # (Y_i⁻¹ − X_i), invertible
    Cc = F @ Yinv
    Bc = np.linalg.solve(D, L)
    coupled = np.einsum("ij,jab->iab", m.Lambda, Yinv) @ Y  # Σ_j λ_ij Y_j⁻¹ Y_i
    M = (-_t(m.A) - X @ m.A @ Y - X @ m.B @ F - L @ m.C2 @ Y
         - _t(m.C1) @ (m.C1 @ Y + m.D1 @ F)
         - (X @ m.W + L @ m.D2) @ _t(m.W) / gamma ** 2 - coupled)
    Ac = np.linalg.solve(D, M) @ Yinv
    return Ac, Bc, Cc


def stage2_cost(lay: _Layout, N: int, n: int) -> np.ndarray:
    """Stage 2's cost: −t + δ Σ_i tr(X_i + Y_i), δ = :data:`TRACE_WEIGHT` / (2Nn) (the
    weight times the mean eigenvalue of the X_i, Y_i).  Maximizing t alone leaves every
    variable but the binding mode's free, and the interior point stops anywhere on that
    face (the controller moved 15 % between BLAS kernels, docs/results.md); the trace term
    touches every X_i, Y_i, and also shrinks them (better conditioned Y_i⁻¹ − X_i)."""
    c = unit(lay.nv, lay.it, -1.0)
    tr = np.tile(np.trace(lay.E, axis1=1, axis2=2), N) * (TRACE_WEIGHT / (2 * N * n))
    c[lay.x] += tr
    c[lay.y] += tr
    return c


def output_feedback(model: ContinuousMarkovModel, *, backoff: float = 1.05, margin: float = 1e-7,
                    solver: str = "auto", gamma: float | None = None,
                    balance: Balance | None = None, eliminate: bool = True,
                    local: bool = True) -> OFDesign:
    """The smallest γ of the LMIs (stage 1) and a well-conditioned design within
    ``backoff``·γ_opt (stage 2, :func:`stage2_cost`), with the controller rebuilt from it.

    ``gamma``: design at that level instead (as Sect. 6.6.3 does): stage 2 fixes the LMIs'
    γ² so that the controller is rebuilt at exactly ``gamma``; ``backoff`` is unused.
    ``balance``: solve in those units (module docstring; None: the model's own).
    ``local`` (with ``solver="auto"``): each LMI in its own variables on the structured
    interior point (:mod:`synth.solvers.mjls_of_local`), ``eliminate``: without L_i, F_i
    (projection lemma, :func:`of_local_lmis`; then :func:`recover_gains`).  Where that does
    not converge, and for ``solver="clarabel"`` or ``local=False``, the dense LMIs of
    :func:`of_lmis` on :func:`synth.solvers.lmi_core.solve_two_stage`.

    Raises
    ------
    InfeasibleError
        The LMIs have no solution (no mode-dependent controller makes the loop mean-square
        stable), see ``ADVICE``; or ``gamma`` is not above the LMIs' optimum γ_opt.
    """
    b = Balance.identity(model) if balance is None else balance
    model = balanced(model, b)
    gamma = None if gamma is None else gamma / b.z
    N, n = model.A.shape[0], model.A.shape[1]
    q, r = model.C2.shape[1], model.B.shape[2]
    lay = _layout(N, n, q, r)

    def variables(v):
        X = from_coords(v[lay.x], lay.E, N)
        Y = from_coords(v[lay.y], lay.E, N)
        L = v[lay.l].reshape(N, n, q)
        F = v[lay.f].reshape(N, r, n)
        return X, Y, L, F

    def bounds2(v1):
        X1, Y1, _, _ = variables(v1)
        u1 = max(float(np.max(np.linalg.eigvalsh(X1))), float(np.max(np.linalg.eigvalsh(Y1))))
        if gamma is None:
            g_min, g_max = 0.0, v1[lay.ig] * (backoff / (1 + RECONSTRUCTION_SLACK)) ** 2
        else:
            g_min = g_max = (gamma / (1 + RECONSTRUCTION_SLACK)) ** 2
            if not v1[lay.ig] < g_max:
                raise InfeasibleError(
                    f"MJLS output feedback LMIs (Sect. 6.5) are infeasible at gamma = {gamma * b.z:g}: "
                    f"the smallest level they admit is {np.sqrt(v1[lay.ig]) * (1 + RECONSTRUCTION_SLACK) * b.z:.6g}; "
                    "raise gamma or drop it to design near the optimum")
        return [(lay.it, 0.0, None), (lay.ig, g_min, g_max), (lay.iu, None, SCALE_ROOM * u1)]

    bounds1 = [(lay.it, 0.0, 0.0), (lay.iu, 0.0, 0.0), (lay.ig, 0.0, None)]
    res = None
    cost2 = stage2_cost(lay, N, n)
    for reduced in ((True, False) if eliminate else (False,)) if solver == "auto" and local else ():
        lmis, lmi_caps, _ = of_local_lmis(model, reduced)
        gains = [(int(k), 0.0, 0.0) for k in np.r_[_range(lay.l), _range(lay.f)]] if reduced else []
        res = solve_two_stage_local(lmis, lay.nv, cost1=unit(lay.nv, lay.ig),
                                    bounds1=bounds1 + gains, cost2=cost2,
                                    bounds2=lambda v1, gains=gains: bounds2(v1) + gains,
                                    stage2_lmis=lmi_caps, margin=margin)
        if res is not None and reduced:
            v = recover_gains(model, res.v, margin)
            res = None if v is None else dataclasses.replace(
                res, v=v, status=res.status + ("L, F recovered per mode",))
        if res is not None:
            break
    if res is None:                     # the dense LMIs, where Clarabel decides
        p, q2 = model.C1.shape[1], model.W.shape[2]
        size = n + p + q2 + n * int(np.max(np.sum(model.Lambda > 0, axis=1)))
        dense_bytes = 8 * N * size ** 2 * (lay.nv + 1)
        if dense_bytes > DENSE_BYTES:
            raise InfeasibleError(
                f"MJLS output feedback LMIs (Sect. 6.5): the structured interior point did not "
                f"converge on the local LMIs of {N} Markov states, and their dense form would "
                f"take {dense_bytes / 2 ** 30:.1f} GiB; raise synthesis.backoff or margin")
        main, caps, lay = of_lmis(model)
        res = solve_two_stage(
            lmi_groups(main), lay.nv, cost1=unit(lay.nv, lay.ig), bounds1=bounds1,
            cost2=cost2, bounds2=bounds2, stage2_groups=lmi_groups(caps),
            margin=margin, what="MJLS output feedback LMIs (Sect. 6.5)", solver=solver,
            advice=ADVICE)
    X, Y, L, F = variables(res.v)
    gamma_lmi = float(np.sqrt(res.v[lay.ig]))
    gamma = gamma_lmi * (1 + RECONSTRUCTION_SLACK)
    Ac, Bc, Cc = unbalanced_controller(*controller(model, X, Y, L, F, gamma), b)
    return OFDesign(X, Y, L, F, gamma_lmi * b.z, float(np.sqrt(res.v1[lay.ig])) * b.z,
                    gamma * b.z, Ac, Bc, Cc, tuple(res.status), b)


def lmi_max_eigs(model: ContinuousMarkovModel, X, Y, L, F, gamma: float) -> dict:
    """The largest eigenvalue per mode of each LMI at (X, Y, L, F, γ), written out densely
    (independently of the assembly in :func:`of_lmis`): ``x`` and ``y`` must be < 0 and
    ``coupling``, the largest eigenvalue of −[[Y_i, I], [I, X_i]], < 0 too."""
    m = model
    N, n = m.A.shape[0], m.A.shape[1]
    g = gamma ** 2
    out = {"x": np.zeros(N), "y": np.zeros(N), "coupling": np.zeros(N)}
    for i in range(N):
        Xb = (m.A[i].T @ X[i] + X[i] @ m.A[i] + L[i] @ m.C2[i] + m.C2[i].T @ L[i].T
              + m.C1[i].T @ m.C1[i] + np.einsum("j,jab->ab", m.Lambda[i], X))
        XW = X[i] @ m.W[i] + L[i] @ m.D2[i]
        Mx = np.block([[Xb, XW], [XW.T, -g * np.eye(m.W.shape[2])]])
        Yb = (m.A[i] @ Y[i] + Y[i] @ m.A[i].T + m.B[i] @ F[i] + F[i].T @ m.B[i].T
              + m.Lambda[i, i] * Y[i])
        Z = m.C1[i] @ Y[i] + m.D1[i] @ F[i]
        others = [j for j in range(N) if j != i and m.Lambda[i, j] > 0]
        R = np.hstack([np.sqrt(m.Lambda[i, j]) * Y[i] for j in others] or [np.zeros((n, 0))])
        S = np.zeros((R.shape[1], R.shape[1]))
        for k, j in enumerate(others):
            S[k * n:(k + 1) * n, k * n:(k + 1) * n] = -Y[j]
        p, mw, s = Z.shape[0], m.W.shape[2], R.shape[1]
        My = np.block([[Yb, Z.T, R, m.W[i]],
                       [Z, -np.eye(p), np.zeros((p, s)), np.zeros((p, mw))],
                       [R.T, np.zeros((s, p)), S, np.zeros((s, mw))],
                       [m.W[i].T, np.zeros((mw, p)), np.zeros((mw, s)), -g * np.eye(mw)]])
        Mc = -np.block([[Y[i], np.eye(n)], [np.eye(n), X[i]]])
        for key, M in (("x", Mx), ("y", My), ("coupling", Mc)):
            out[key][i] = float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T))))
    return out


@dataclass(frozen=True)
class ClosedLoop:
    """The continuous closed loop of (6.12) with the controller: stacks over the modes of
    [[A_i, B_iCc_i], [Bc_iC2_i, Ac_i]], [W_i; Bc_iD2_i], [C1_i, D1_iCc_i]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


def closed_loop(model: ContinuousMarkovModel, Ac, Bc, Cc) -> ClosedLoop:
    """The closed loop of (6.12) with v̇ = Ac_i v + Bc_i y, u = Cc_i v."""
    m = model
    A = np.concatenate([np.concatenate([m.A, m.B @ Cc], axis=2),
                        np.concatenate([Bc @ m.C2, Ac], axis=2)], axis=1)
    B = np.concatenate([m.W, Bc @ m.D2], axis=1)
    C = np.concatenate([m.C1, m.D1 @ Cc], axis=2)
    return ClosedLoop(A, B, C)
