"""Mixed H2/H∞ Markov-jump state feedback by LMIs over a polytope of transition matrices,
Sect. 6.4.3, on the shared machinery of :mod:`synth.solvers.lmi_core`.

Variables per mode i: S_i (the book's Q_i), Y_i, Z_i (the book's L_i) and X_i; for every
mode i and every vertex P^k of the polytope:

    [[S_i, ·, ·, ·], [0, γ²I, ·, ·], [A_iS_i + B_iY_i, W_i, Z_i, ·], [C_iS_i + D_iY_i, 0, 0, I]] ⪰ 0,
    [[Z_i, Z_iΓ_i^k], [Γ_i^kᵀZ_i, diag(S_j)]] ⪰ 0   (Γ_i^k = [√p_i1^k I … √p_iN^k I]),
    [[X_i, I], [I, S_i]] ⪰ 0,

minimizing ζ = Σ_i tr(W_iᵀX_iW_i); then F_i = Y_iS_i⁻¹.  The second LMI is Z_i⁻¹ ⪰
E_i^k(S⁻¹); with it the first is the bounded-real inequality of the closed loop
x(k+1) = (A_i + B_iF_i)x + W_i w, z = (C_i + D_iF_i)x at P = S⁻¹ (so ‖z‖₂ < γ‖w‖₂ for every
P in the polytope), and X_i ⪰ S_i⁻¹ bounds the cost matrix of the closed loop, so ζ bounds
J₂ = Σ_i tr(W_iᵀ P̄_i W_i), P̄ the closed loop's observability Gramian (the output energy
of unit impulses x(0) = W_i e in each mode).

The book prints W in the first block row of the first LMI; there the Schur complement would
add the disturbance to the current state, not to x(k+1) of (6.9).  We place W_i next to
Z_i, the next-state block, which is the bounded-real lemma of (6.9); the H2 part (the
objective and the last two LMIs) is the book's.  Zero columns of Γ_i^k (p_ij^k = 0) are
left out.  C_i, D_i are the factors of the joint weight (``MarkovModel.output_factors``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from synth.errors import InfeasibleError
from synth.problems.markov import MarkovModel
from synth.solvers.lmi_core import (LMIStack, balance_states, from_coords, lmi_groups, sandwich,
                                    solve_two_stage, sym_basis, unit_basis)
from synth.solvers.mjls import expectation, second_moment_matrix

ADVICE = ("Raise gamma (the H-infinity level imposed), or check that every mode is "
          "stabilizable for every transition matrix of the polytope.")
#: Relative tolerance of the certificate's ζ ≥ J₂ and X_i ⪰ S_i⁻¹ checks (solver accuracy).
CHECK_RTOL = 1e-6
#: Clarabel's options for these LMIs, over ``lmi_core.STAGE1_OPTIONS``: unlike the LPV LMIs
#: there, each LMI here has a sparsity pattern of its own that chordal decomposition splits
#: into smaller cones (the coupling LMI is an arrow, [Z_i, ·] with diag(S_j): cliques of size
#: 2n instead of (support + 1) n; the bounded-real LMI has zero blocks at (γ²I, S), (I, γ²I)
#: and (I, Z)).  On the 24-mode robot model (``specs/ch6_apa_mixed.yaml``) Clarabel's solve
#: takes 9.8 s of CPU instead of 21.9 s (28 iterations instead of 24), ζ moving by 6.3e-5
#: relative (docs/performance.md).
CLARABEL_OPTIONS = {"chordal_decomposition_enable": True}


@dataclass(frozen=True)
class MixedDesign:
    """F (N, m, n), X (N, n, n), S (N, n, n), Y (N, m, n), ζ and the solver statuses."""

    F: np.ndarray
    X: np.ndarray
    S: np.ndarray
    Y: np.ndarray
    zeta: float
    status: tuple[str, ...]


@dataclass(frozen=True)
class _Layout:
    """Slices of S, Z, Y, X in the decision vector and the bases of their coordinates."""

    E: np.ndarray
    Ey: np.ndarray
    S: slice
    Z: slice
    Y: slice
    X: slice
    nv: int


def _layout(N: int, n: int, m: int) -> _Layout:
    E, Ey = sym_basis(n), unit_basis(m, n)
    p, q = E.shape[0] * N, Ey.shape[0] * N
    return _Layout(E, Ey, slice(0, p), slice(p, 2 * p), slice(2 * p, 2 * p + q),
                   slice(2 * p + q, 3 * p + q), 3 * p + q)


def mixed_lmis(model: MarkovModel, gamma: float) -> tuple[list[LMIStack], _Layout]:
    """The LMI stacks of the module docstring, each as F(v) ≤ 0 (the negated ⪰ 0 forms)."""
    A, B, W = model.A, model.B, model.W
    C, D = model.output_factors()
    N, n, m, r, p = A.shape[0], A.shape[1], B.shape[2], W.shape[2], C.shape[1]
    lay = _layout(N, n, m)
    E, I_N = lay.E, np.eye(N)
    bounded = LMIStack((N,), (n, r, n, p), lay.nv)
    bounded.add(0, 0, -0.5 * sandwich(None, E, None, I_N), lay.S)
    bounded.add(1, 1, -0.5 * gamma ** 2 * np.eye(r))
    bounded.add(2, 0, -sandwich(A, E, None, I_N), lay.S)
    bounded.add(2, 0, -sandwich(B, lay.Ey, None, I_N), lay.Y)
    bounded.add(2, 1, -W)
    bounded.add(2, 2, -0.5 * sandwich(None, E, None, I_N), lay.Z)
    bounded.add(3, 0, -sandwich(C, E, None, I_N), lay.S)
    bounded.add(3, 0, -sandwich(D, lay.Ey, None, I_N), lay.Y)
    bounded.add(3, 3, -0.5 * np.eye(p))
    inverse = LMIStack((N,), (n, n), lay.nv)
    inverse.add(0, 0, -0.5 * sandwich(None, E, None, I_N), lay.X)
    inverse.add(1, 0, -np.eye(n))
    inverse.add(1, 1, -0.5 * sandwich(None, E, None, I_N), lay.S)
    return [bounded, inverse, *_coupling_stacks(model.P_vertices, lay, n)], lay


def _coupling_stacks(P_vertices: np.ndarray, lay: _Layout, n: int) -> list[LMIStack]:
    """[[Z_i, Z_iΓ_i^k], [Γ_i^kᵀZ_i, diag(S_j)]] ⪰ 0 for every (mode, vertex), over the
    columns j with p_ij^k > 0; one stack per support size (LMIs of a stack share a size)."""
    N = P_vertices.shape[1]
    by_size: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for Pk in P_vertices:
        for i in range(N):
            cols = np.flatnonzero(Pk[i] > 0)
            by_size.setdefault(cols.size, []).append((i, cols, np.sqrt(Pk[i, cols])))
    stacks = []
    for size, members in sorted(by_size.items()):
        st = LMIStack((len(members),), (n,) * (size + 1), lay.nv)
        onehot = np.eye(N)
        st.add(0, 0, -0.5 * sandwich(None, lay.E, None, onehot[[i for i, _, _ in members]]), lay.Z)
        for t in range(size):
            w = np.array([root[t] * onehot[i] for i, _, root in members])
            st.add(1 + t, 0, -sandwich(None, lay.E, None, w), lay.Z)
            sel = onehot[[cols[t] for _, cols, _ in members]]
            st.add(1 + t, 1 + t, -0.5 * sandwich(None, lay.E, None, sel), lay.S)
        stacks.append(st)
    return stacks


def mixed_h2_hinf(model: MarkovModel, gamma: float, *, margin: float = 1e-7,
                  solver: str = "auto") -> MixedDesign:
    """min ζ subject to the LMIs of Sect. 6.4.3 at the level ``gamma``; F_i = Y_iS_i⁻¹.

    Raises
    ------
    InfeasibleError
        The LMIs have no solution at this γ (see ``ADVICE``).
    """
    scaled, d = scaled_model(model, gamma)
    stacks, lay = mixed_lmis(scaled, 1.0)
    N = model.A.shape[0]
    trace_w = np.einsum("iar,pab,ibr->ip", scaled.W, lay.E, scaled.W)    # tr(W̄_iᵀ E_p W̄_i)
    cost = np.zeros(lay.nv)
    cost[lay.X] = trace_w.reshape(-1)
    res = solve_two_stage(lmi_groups(stacks), lay.nv, cost1=cost, bounds1=[], margin=margin,
                          what=f"mixed H2/H-infinity LMIs (Sect. 6.4.3) at gamma = {gamma:g}",
                          solver=solver, solver_options=CLARABEL_OPTIONS, advice=ADVICE)
    # back to the model's coordinates: S = T S̄ Tᵀ/γ², Y = Ȳ Tᵀ/γ², X = γ² T⁻ᵀ X̄ T⁻¹
    outer = d[:, None] * d[None, :]
    S = from_coords(res.v[lay.S], lay.E, N) * outer / gamma ** 2
    Y = np.einsum("ip,pab->iab", res.v[lay.Y].reshape(N, -1), lay.Ey) * d / gamma ** 2
    X = from_coords(res.v[lay.X], lay.E, N) / outer * gamma ** 2
    F = np.linalg.solve(S, np.swapaxes(Y, -1, -2)).swapaxes(-1, -2)      # Y S⁻¹ (S symmetric)
    return MixedDesign(F, X, S, Y, gamma ** 2 * float(cost @ res.v), tuple(res.status))


def scaled_model(model: MarkovModel, gamma: float) -> tuple[MarkovModel, np.ndarray]:
    """The same design problem in balanced units: (model at level 1, state scaling d).

    x = T x̄ with T = diag(d) from :func:`synth.solvers.lmi_core.balance_states` (powers of
    2, one for all modes) and z̄ = z/γ: Ā_i = T⁻¹A_iT, B̄_i = T⁻¹B_i, W̄_i = T⁻¹W_i and the
    weights Tᵀ[[Q, L], [·, R]]T/γ².  The LMIs of the module docstring at level 1 for these
    data are those at level γ for the model after the congruences S̄ = γ²T⁻¹ST⁻ᵀ,
    Ȳ = γ²YT⁻ᵀ, X̄ = TᵀXT/γ² (F̄ = FT, ζ̄ = ζ/γ²), so the feasible set is the same; what
    changes is the conditioning.  With the robot models of Sect. 6.6 (weights α² = 1600,
    γ = 40, state entries from 1e-4 to 20) Clarabel stops with a numerical error on the
    unscaled LMIs and solves the scaled ones (30 s for 24 modes).
    """
    C, _ = model.output_factors()
    d = balance_states(model.A, model.B, C)
    A = model.A * d[None, None, :] / d[None, :, None]
    B, W = model.B / d[None, :, None], model.W / d[None, :, None]
    Q = model.Q * (d[:, None] * d[None, :]) / gamma ** 2
    L = model.L * d[None, :, None] / gamma ** 2
    return dataclasses.replace(model, A=A, B=B, W=W, Q=Q, R=model.R / gamma ** 2, L=L), d


@dataclass(frozen=True)
class MixedCheck:
    """Named checks and their figures (see :func:`mixed_check`)."""

    checks: dict
    figures: dict


def closed_loop_gramian(A_cl: np.ndarray, CC: np.ndarray, P: np.ndarray) -> np.ndarray:
    """P̄_i = A_cl,iᵀ E_i(P̄) A_cl,i + CC_i, solved as one linear system (small N only)."""
    N, n = A_cl.shape[0], A_cl.shape[1]
    x = np.linalg.solve(np.eye(N * n * n) - second_moment_matrix(A_cl, P), CC.reshape(-1))
    P_bar = x.reshape(N, n, n)
    return 0.5 * (P_bar + np.swapaxes(P_bar, -1, -2))


def mixed_check(model: MarkovModel, gamma: float, design: MixedDesign) -> MixedCheck:
    """The a-posteriori checks of a mixed design, from the model and (F, X, S, Y):

    - ``bounded_real``: the closed loop's bounded-real matrix
      [[ÃᵀE_iÃ − P_i + C̃ᵀC̃, ÃᵀE_iW], [WᵀE_iÃ, WᵀE_iW − γ²I]], E_i = E_i^k(S⁻¹), P = S⁻¹,
      is negative definite for every mode and vertex (‖z‖₂ < γ‖w‖₂, mean-square stable);
    - ``gain``: F_i = Y_iS_i⁻¹; ``X_bounds_inverse``: X_i ⪰ S_i⁻¹;
    - ``zeta_bounds_h2``: ζ ≥ J₂ = Σ_i tr(W_iᵀP̄_iW_i) at every vertex (the true Gramian).
    """
    C, D = model.output_factors()
    F, S = design.F, design.S
    Acl, Ccl = model.A + model.B @ F, C + D @ F
    CC = np.swapaxes(Ccl, -1, -2) @ Ccl
    P_inv = np.linalg.inv(S)
    W, r = model.W, model.W.shape[2]
    worst_eig, j2 = -np.inf, 0.0
    for Pk in model.P_vertices:
        E = expectation(Pk, P_inv)
        top = np.concatenate([np.swapaxes(Acl, -1, -2) @ E @ Acl - P_inv + CC,
                              np.swapaxes(Acl, -1, -2) @ E @ W], axis=2)
        bottom = np.concatenate([np.swapaxes(W, -1, -2) @ E @ Acl,
                                 np.swapaxes(W, -1, -2) @ E @ W - gamma ** 2 * np.eye(r)], axis=2)
        M = np.concatenate([top, bottom], axis=1)
        worst_eig = max(worst_eig, float(np.max(np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, 1, 2))))))
        P_bar = closed_loop_gramian(Acl, CC, Pk)
        j2 = max(j2, float(np.einsum("iar,iab,ibr->", W, P_bar, W)))
    gain_gap = float(np.max(np.abs(F @ S - design.Y))) / max(1.0, float(np.max(np.abs(design.Y))))
    gap = np.linalg.eigvalsh(design.X - P_inv)
    scale = max(1.0, float(np.max(np.abs(design.X))))
    figures = {"bounded_real_max_eig": worst_eig, "gain_mismatch": gain_gap,
               "X_minus_S_inverse_min_eig": float(np.min(gap)), "h2_cost": j2,
               "zeta": design.zeta}
    checks = {"bounded_real_negative": worst_eig < 0,
              "gain_matches_formula": gain_gap <= 1e-9,
              "X_bounds_S_inverse": float(np.min(gap)) >= -CHECK_RTOL * scale,
              "zeta_bounds_h2_cost": j2 <= design.zeta * (1 + CHECK_RTOL) + CHECK_RTOL}
    return MixedCheck({k: bool(v) for k, v in checks.items()}, figures)
