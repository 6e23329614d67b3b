"""Solver-independent certificates of gridded LPV designs, Sect. 3.4.

Each design of :mod:`synth.solvers.lpv_sf` and :mod:`synth.solvers.lpv_of` is re-checked on
a grid finer than the one its LMIs were imposed on, at every vertex of the rate box, with
the closed loop formed from the actual controller (not the synthesis variables): the
bounded-real LMI in the Lyapunov matrix the design implies, its positivity, the smallest γ
the checked LMIs admit, and the frozen-ρ poles, summarized as an :class:`LPVCertificate`.
"""

from __future__ import annotations

import numpy as np

from runtime.lpv_formulas import combine, of_controller, scale_states, scaled_plant, sf_gain
from synth.lpv import (LPVCertificate, LPVOutputFeedback, LPVStateFeedback, active_parameters,
                       rate_vertices, refined_grid)

T = lambda M: np.swapaxes(M, -1, -2)  # noqa: E731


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
    verts = rate_vertices(prob.rate_bounds, active_parameters(dphi))
    Xdot = np.einsum("gmj,rj,mab->grab", dphi, verts, Xs_coeff)
    Pdot = -P[:, None] @ Xdot @ P[:, None]
    Q = Pdot + (T(Acl) @ P + P @ Acl + T(Ccl) @ Ccl)[:, None]
    S = np.broadcast_to((P @ B1)[:, None], Q.shape[:2] + (Q.shape[-1], B1.shape[2]))
    Xorig = combine(phi, design.X)
    gains = sf_gain(p["B2"], Xorig, p["C1"], p["D12"], d)
    return certificate_summary(design.gamma ** 2, Q, S, np.zeros((B1.shape[2],) * 2), pts,
                               verts, Xorig, np.linalg.norm(gains, 2, axis=(1, 2)),
                               np.linalg.eigvals(Acl), squared=True)


def certify_output_feedback(design: LPVOutputFeedback,
                            check_grid: np.ndarray | None = None) -> LPVCertificate:
    """Closed-loop re-check of an output-feedback design on ``check_grid`` × rate vertices.

    The controller rebuilt at each (ρ, ρ̇) closes the loop; with X_cl = [[X, N], [N, N]],
    N = X - Y⁻¹ (the Lyapunov matrix the change of variables implies for M = -Y), the
    bounded-real LMI
    [[Ẋ_cl + A_clᵀX_cl + X_clA_cl, X_clB_cl, C_clᵀ], [·, -γI, D_clᵀ], [·, ·, -γI]] < 0 and
    X_cl > 0 must hold everywhere; frozen-ρ closed-loop poles are reported too.  Both are
    affine in ρ̇ for fixed ρ (A_K is), so rate vertices suffice.
    """
    prob = design.problem
    pts = refined_grid(prob.grid) if check_grid is None else np.atleast_2d(check_grid)
    phi_d = prob.basis_at(pts, "x")[1]
    psi_d = prob.basis_at(pts, "y")[1]
    verts = rate_vertices(prob.rate_bounds, active_parameters(phi_d) | active_parameters(psi_d))
    rates = np.concatenate([verts, np.zeros((1, prob.m))])          # last: frozen ρ̇ = 0
    p, X, Y, Xdot, Ydot = _balanced_state(design, pts,
                                          np.broadcast_to(rates, (len(pts),) + rates.shape))
    K = _controller_balanced(design, p, X, Y, Ydot)
    ex = lambda a: a[:, None]  # noqa: E731
    A, B1, B2, C1, C2 = (ex(p[k]) for k in ("A", "B1", "B2", "C1", "C2"))
    D11, D12, D21 = (ex(p[k]) for k in ("D11", "D12", "D21"))
    Acl = np.block([[A + B2 @ K.DK @ C2, B2 @ K.CK], [K.BK @ C2, K.AK]])
    Bcl = np.concatenate([B1 + B2 @ K.DK @ D21, K.BK @ D21], axis=-2)
    Ccl = np.concatenate([C1 + D12 @ K.DK @ C2, D12 @ K.CK], axis=-1)
    Dcl = D11 + D12 @ K.DK @ D21
    Yinv = np.linalg.inv(Y)
    N = X - Yinv
    Xcl = np.block([[X, N], [N, N]])
    Nd = Xdot + ex(Yinv) @ Ydot @ ex(Yinv)
    Xcl_dot = np.block([[Xdot, Nd], [Nd, Nd]])
    XA = ex(Xcl) @ Acl
    Q = (Xcl_dot + XA + T(XA))[:, :-1]
    S = np.concatenate([ex(Xcl) @ Bcl, T(Ccl)], axis=-1)[:, :-1]
    lead = Dcl.shape[:-2]
    R = np.block([[np.zeros(lead + (Dcl.shape[-1],) * 2), T(Dcl)],
                  [Dcl, np.zeros(lead + (Dcl.shape[-2],) * 2)]])[:, :-1]
    gain = np.block([[K.AK, K.BK], [K.CK, K.DK]])
    return certificate_summary(design.gamma, Q, S, R, pts, verts, Xcl,
                               np.linalg.norm(gain, 2, axis=(-2, -1)).max(axis=1),
                               np.linalg.eigvals(Acl[:, -1]), squared=False)


def _balanced_state(design: LPVOutputFeedback, pts: np.ndarray, rho_dot: np.ndarray):
    """Balanced plant, X, Y at pts (P, m) and Ẋ, Ẏ at rates rho_dot (P, V, m)."""
    prob = design.problem
    p = scaled_plant(prob.plant_at(pts, output_feedback=True), design.state_scaling,
                     design.input_scaling, design.output_scaling)
    phi, dphi = prob.basis_at(pts, "x")
    psi, dpsi = prob.basis_at(pts, "y")
    dd = np.multiply.outer(design.state_scaling, design.state_scaling)[None]
    Xc, Yc = design.X * dd, design.Y / dd
    X, Y = combine(phi, Xc), combine(psi, Yc)
    Xdot = np.einsum("pmj,pvj,mab->pvab", dphi, rho_dot, Xc)
    Ydot = np.einsum("pmj,pvj,mab->pvab", dpsi, rho_dot, Yc)
    return p, X, Y, Xdot, Ydot


def _controller_balanced(design, p, X, Y, Ydot):
    """Controller at (P, V) stacks; plant and X, Y broadcast over the V rate vertices."""
    V = Ydot.shape[1]
    ex = lambda a: np.broadcast_to(a[:, None], (a.shape[0], V) + a.shape[1:])  # noqa: E731
    return of_controller(*(ex(p[k]) for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")),
                         ex(X), ex(Y), Ydot, design.gamma, design.hat)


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
