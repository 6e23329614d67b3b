"""Gridded LPV output-feedback H∞ synthesis, Sect. 3.4.2, Eqs. (3.34)–(3.43).

The projected characterization (3.36)–(3.38) is solved for X(ρ) = Σ φ_i X_i and
Y(ρ) = Σ ψ_i Y_i; the controller (3.35) is then rebuilt pointwise by (3.39)–(3.42).  The
linearizing change of variables of Apkarian & Adams (1998), for any factorization
I - XY = N Mᵀ,

    Â_K = X(A + B2D_KC2)Y + N B_K C2 Y + X B2 C_K Mᵀ + N A_K Mᵀ - X Ẏ - N Ṁᵀ,
    B̂_K = X B2 D_K + N B_K,   Ĉ_K = D_K C2 Y + C_K Mᵀ,

inverts to the formulas after (3.42) (which take M constant, so N Ṁᵀ vanishes):

    A_K = N⁻¹ (Â_K + X Ẏ + N Ṁᵀ - X (A - B2D_KC2) Y - B̂_K C2 Y - X B2 Ĉ_K) M⁻ᵀ,
    B_K = N⁻¹ (B̂_K - X B2 D_K),   C_K = (Ĉ_K - D_K C2 Y) M⁻ᵀ.

This module factors with N = X - Y⁻¹, M = -Y, so X Ẏ + N Ṁᵀ = Y⁻¹ Ẏ and the closed-loop
Lyapunov matrix is X_cl = [[X, N], [N, N]]: the controller's conditioning is then set by
‖N⁻¹‖ = 1/λ_min(X - Y⁻¹), the margin the back-off stage maximizes (with M = I instead,
X_cl carries Y X Y and loses all precision when X, Y are large).  Only Ẏ enters, so the
controller depends on ρ and, through Ẏ = Σ (∇ψ_i · ρ̇) Y_i, on ρ̇.  The book's alternative
with constant Â_K, B̂_K, Ĉ_K, D_K (Sect. 3.5.3) solves the full linearized closed-loop
LMI instead of the projected one.

The LMIs are assembled and solved with :mod:`synth.solvers.lmi_core`; the closed-loop
certificate is :func:`synth.verify.lpv.certify_output_feedback`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from runtime.lpv_formulas import (ControllerHat, LPVController, combine, of_controller_at,
                                  scaled_plant)
from synth.errors import RankDeficientError
from synth.lpv import LPVOutputFeedback, LPVProblem, SolveStats, active_parameters, rate_vertices
from synth.solvers.lmi_core import (LMIStack, balance_states, from_coords, lmi_groups, sandwich,
                                    solve_two_stage, sym_basis, unit, unit_basis)
from synth.verify.lpv import certify_output_feedback

T = lambda M: np.swapaxes(M, -1, -2)  # noqa: E731

# Stage 2 lets X(ρ), Y(ρ) grow to this multiple of their stage-1 size (see lpv_output_feedback).
SCALE_ROOM = 1.0
# The controller is rebuilt at γ = (1 + RECONSTRUCTION_SLACK) × the level the LMIs were
# solved at: (3.36)–(3.37) only get more negative as γ grows, so the rebuilt closed loop then
# meets its bounded-real LMI with a margin that rounding in (3.40)–(3.42) cannot eat.
RECONSTRUCTION_SLACK = 1e-3
#: How to act on infeasible LMIs, in the terms of an LPV problem.
ADVICE = ("On this grid: check that every frozen plant is stabilizable and detectable, or try a "
          "richer basis, smaller rate bounds or a smaller parameter range.")


# ----------------------------------------------------------------------------- scaling

def _pow2(x: np.ndarray) -> np.ndarray:
    return 2.0 ** np.round(np.log2(np.where(x > 0, x, 1.0)))


@dataclass(frozen=True)
class _Scaled:
    p: dict
    d: np.ndarray
    su: np.ndarray
    sy: np.ndarray


def _scale(p: dict, d: np.ndarray, su: np.ndarray, sy: np.ndarray) -> _Scaled:
    """Plant in x = T x̃, u = S_u ũ, ỹ = S_y y (:func:`runtime.lpv_formulas.scaled_plant`)."""
    return _Scaled(scaled_plant(p, d, su, sy), d, su, sy)


def _balance(p: dict) -> _Scaled:
    """State balancing (:func:`balance_states`), then unit-norm control and measurement channels."""
    d = balance_states(p["A"], np.concatenate([p["B1"], p["B2"]], axis=2),
                       np.concatenate([p["C1"], p["C2"]], axis=1))
    one = _scale(p, d, np.ones(p["B2"].shape[2]), np.ones(p["C2"].shape[1])).p
    u_norms = np.linalg.norm(np.concatenate([one["B2"], one["D12"]], axis=1), axis=1)
    y_norms = np.linalg.norm(np.concatenate([one["C2"], one["D21"]], axis=2), axis=2)
    return _scale(p, d, 1.0 / _pow2(np.mean(u_norms, 0)), 1.0 / _pow2(np.mean(y_norms, 0)))


def _null_basis(M: np.ndarray, where: np.ndarray, what: str) -> np.ndarray:
    """Orthonormal bases of the null spaces of full-row-rank M (P, r, c), by batched SVD."""
    _, s, Vt = np.linalg.svd(M, full_matrices=True)
    r = M.shape[1]
    bad = s[:, -1] <= 1e-10 * np.maximum(1.0, s[:, 0])
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise RankDeficientError(f"{what} lacks full rank at ρ = {where[k].tolist()}")
    return T(Vt[:, r:, :])


# ----------------------------------------------------------------------------- synthesis

def lpv_output_feedback(problem: LPVProblem, *, backoff: float = 1.15, margin: float = 1e-6,
                        constant_hat: bool = False, reconstruction_slack: float = RECONSTRUCTION_SLACK,
                        certify: bool = True,
                        check_grid: np.ndarray | None = None,
                        solver_options: dict | None = None, solver: str = "auto",
                        progress: Callable[[str], None] | None = None) -> LPVOutputFeedback:
    """Gridded LPV output-feedback H∞ synthesis, Eqs. (3.36)–(3.38) on the grid × rate box.

    At every grid point and rate vertex (3.36) and (3.37) are imposed with N_X, N_Y bases
    of the null spaces of [C2 D21] and [B2ᵀ D12ᵀ], and ``[[X - tI, I], [I, Y]] ≥ εI``
    (3.38) at every grid point.  Stage 1 minimizes γ (t = 0); stage 2 (``backoff > 1``)
    keeps γ ≤ backoff·γ_opt and maximizes t, a lower bound of λ_min(X - Y⁻¹) and so of
    1/‖N⁻¹‖ in the controller formulas (LPVTools' back-off maximizes the same margin), with
    X(ρ_k), Y(ρ_k) ≤ uI capped at their stage-1 size so t cannot grow by inflating them.
    The design level ``gamma`` carries the small RECONSTRUCTION_SLACK above the LMIs' level
    (and stays ≤ backoff·γ_opt).

    With ``constant_hat`` the full linearized closed-loop LMI is imposed instead, with
    constant Â_K, B̂_K, Ĉ_K, D_K as decision variables (the book's Sect. 3.5.3 variant).

    Parameters
    ----------
    problem : LPVProblem
        Plant with C2, D21 (measurements) and D12 of full column rank, D21 of full row rank.
    reconstruction_slack : float
        The controller is rebuilt at (1 + slack) × the level the LMIs were solved at (see
        RECONSTRUCTION_SLACK); a few percent buys margin for the LMIs between grid points.
    backoff, margin, certify, check_grid, solver_options, solver, progress
        As in :func:`synth.solvers.lpv_sf.lpv_state_feedback`.

    Returns
    -------
    LPVOutputFeedback

    Raises
    ------
    InfeasibleError, RankDeficientError
    """
    if backoff < 1.0:
        raise ValueError(f"backoff must be >= 1, got {backoff}")
    if not reconstruction_slack >= 0.0:
        raise ValueError(f"reconstruction_slack must be >= 0, got {reconstruction_slack}")
    t0 = time.perf_counter()
    grid = problem.grid
    sc = _balance(problem.plant_at(grid, output_feedback=True))
    p = sc.p
    phi, dphi = problem.basis_at(grid, "x")
    psi, dpsi = problem.basis_at(grid, "y")
    n, Mx, My = p["A"].shape[1], phi.shape[1], psi.shape[1]
    E = sym_basis(n)
    npx = E.shape[0]
    lay = _Layout(n, Mx, My, npx, p["B2"].shape[2], p["C2"].shape[1], constant_hat)
    G = grid.shape[0]
    _null_basis(T(p["D12"]), grid, "D12 (column rank)")
    _null_basis(p["D21"], grid, "D21 (row rank)")
    if constant_hat:
        stacks = [_full_lmi(p, phi, dphi, psi, dpsi, problem.rate_bounds, E, lay)]
    else:
        stacks = _projected_lmis(p, phi, dphi, psi, dpsi, problem.rate_bounds, E, lay, grid)
    cpl = LMIStack((G,), (n, n), lay.nv)                       # -[[X - tI, I], [I, Y]]
    cpl.add(0, 0, -0.5 * sandwich(None, E, None, phi), lay.x)
    cpl.add(0, 0, 0.5 * np.eye(n)[..., None], lay.t)
    cpl.add(1, 0, -np.eye(n))
    cpl.add(1, 1, -0.5 * sandwich(None, E, None, psi), lay.y)
    stacks.append(cpl)

    # Stage 2 only: X(ρ_k) ≤ uI, Y(ρ_k) ≤ uI.  Maximizing t alone lets X, Y grow without
    # bound along directions the LMIs leave free, which inflates X_cl and the controller's
    # gains; u caps them at SCALE_ROOM times their stage-1 size.
    upper = []
    for rng_, w in ((lay.x, phi), (lay.y, psi)):
        s_ = LMIStack((G,), (n,), lay.nv)
        s_.add(0, 0, 0.5 * sandwich(None, E, None, w), rng_)
        s_.add(0, 0, -0.5 * np.eye(n)[..., None], lay.u)
        upper.append(s_)
    groups = lmi_groups(stacks)
    assembly_s = time.perf_counter() - t0

    def bounds2(v1):
        X1 = combine(phi, from_coords(v1[lay.x], E, Mx))
        Y1 = combine(psi, from_coords(v1[lay.y], E, My))
        u1 = max(float(np.max(np.linalg.eigvalsh(X1))), float(np.max(np.linalg.eigvalsh(Y1))))
        g_max = v1[lay.ig] * backoff / (1 + reconstruction_slack)
        return [(lay.it, 0.0, None), (lay.ig, 0.0, g_max), (lay.iu, None, SCALE_ROOM * u1)]

    res = solve_two_stage(
        groups, lay.nv, cost1=unit(lay.nv, lay.ig),
        bounds1=[(lay.it, 0.0, 0.0), (lay.iu, 0.0, 0.0), (lay.ig, 0.0, None)],
        cost2=None if backoff == 1.0 else unit(lay.nv, lay.it, -1.0), bounds2=bounds2,
        stage2_groups=lmi_groups(upper), margin=margin, solver_options=solver_options,
        what="LPV output feedback (3.36)–(3.38)", solver=solver, progress=progress,
        advice=ADVICE)
    v1, v = res.v1, res.v
    dd = np.multiply.outer(sc.d, sc.d)[None]
    X = from_coords(v[lay.x], E, Mx) / dd                     # X̃ = TᵀXT, back to plant coords
    Y = from_coords(v[lay.y], E, My) * dd                     # Ỹ = T⁻¹YT⁻ᵀ
    hat = lay.hat(v) if constant_hat else None
    n_lmis = sum(s.count for s in stacks)
    design = LPVOutputFeedback(
        problem=problem, X=X, Y=Y, gamma=float(v[lay.ig] * (1 + reconstruction_slack)),
        gamma_opt=float(v1[lay.ig]),
        backoff=float(backoff), state_scaling=sc.d, input_scaling=sc.su,
        output_scaling=sc.sy, hat=hat, certificate=None,
        stats=SolveStats(assembly_s, res.compile_s, res.solve_s, 0.0, res.status, n_lmis,
                         lay.nv))
    if not certify:
        return design
    t1 = time.perf_counter()
    cert = certify_output_feedback(design, check_grid)
    stats = dataclasses.replace(design.stats, certify_s=time.perf_counter() - t1)
    return dataclasses.replace(design, certificate=cert, stats=stats)


class _Layout:
    """Slices of the decision vector: [X_i | Y_i | (Â_K, B̂_K, Ĉ_K, D_K) | γ | t | u]."""

    def __init__(self, n, Mx, My, npx, nu, ny, constant_hat):
        self.n, self.nu, self.ny = n, nu, ny
        k = 0
        self.x = slice(k, k + Mx * npx)
        k += Mx * npx
        self.y = slice(k, k + My * npx)
        k += My * npx
        sizes = (n * n, n * ny, nu * n, nu * ny) if constant_hat else (0, 0, 0, 0)
        self.a, self.b, self.c, self.dk = [], [], [], []
        for name, size in zip("a b c dk".split(), sizes):
            setattr(self, name, slice(k, k + size))
            k += size
        self.ig, self.it, self.iu = k, k + 1, k + 2
        self.g, self.t, self.u = (slice(i, i + 1) for i in (k, k + 1, k + 2))
        self.nv = k + 3

    def hat(self, v):
        n, nu, ny = self.n, self.nu, self.ny
        return ControllerHat(v[self.a].reshape(n, n), v[self.b].reshape(n, ny),
                             v[self.c].reshape(nu, n), v[self.dk].reshape(nu, ny))


def _projected_lmis(p, phi, dphi, psi, dpsi, rates, E, lay, grid):
    """(3.36) and (3.37) at grid points × their rate vertices, as LMI stacks (≤ 0)."""
    n = lay.n
    NX = _null_basis(np.concatenate([p["C2"], p["D21"]], axis=2), grid, "[C2 D21]")
    NY = _null_basis(np.concatenate([T(p["B2"]), T(p["D12"])], axis=2), grid, "[B2ᵀ D12ᵀ]")
    N1, N2 = NX[:, :n], NX[:, n:]
    M1, M2 = NY[:, :n], NY[:, n:]
    out = []
    # (3.36): N1ᵀ(Ẋ + XA + AᵀX)N1 + N1ᵀXB1N2 + N2ᵀB1ᵀXN1 - γN2ᵀN2, rows z: C1N1 + D11N2.
    vx = rate_vertices(rates, active_parameters(dphi))
    wx = np.einsum("gmj,rj->grm", dphi, vx)
    Gx = p["A"] @ N1 + p["B1"] @ N2
    sx = LMIStack((grid.shape[0], vx.shape[0]), (N1.shape[2], p["C1"].shape[1]), lay.nv)
    sx.add(0, 0, sandwich(T(N1), E, Gx, phi)[:, None], lay.x)
    sx.add(0, 0, 0.5 * sandwich(T(N1)[:, None], E, N1[:, None], wx), lay.x)
    sx.add(0, 0, -0.5 * (T(N2) @ N2)[:, None, ..., None], lay.g)
    sx.add(1, 0, (p["C1"] @ N1 + p["D11"] @ N2)[:, None])
    sx.add(1, 1, -0.5 * np.eye(p["C1"].shape[1])[..., None], lay.g)
    out.append(sx)
    # (3.37): M1ᵀ(-Ẏ + AY + YAᵀ)M1 + M1ᵀYC1ᵀM2 + M2ᵀC1YM1 - γM2ᵀM2, rows w: B1ᵀM1 + D11ᵀM2.
    vy = rate_vertices(rates, active_parameters(dpsi))
    wy = np.einsum("gmj,rj->grm", dpsi, vy)
    H = T(p["A"]) @ M1 + T(p["C1"]) @ M2
    sy = LMIStack((grid.shape[0], vy.shape[0]), (M1.shape[2], p["B1"].shape[2]), lay.nv)
    sy.add(0, 0, sandwich(T(H), E, M1, psi)[:, None], lay.y)
    sy.add(0, 0, -0.5 * sandwich(T(M1)[:, None], E, M1[:, None], wy), lay.y)
    sy.add(0, 0, -0.5 * (T(M2) @ M2)[:, None, ..., None], lay.g)
    sy.add(1, 0, (T(p["B1"]) @ M1 + T(p["D11"]) @ M2)[:, None])
    sy.add(1, 1, -0.5 * np.eye(p["B1"].shape[2])[..., None], lay.g)
    out.append(sy)
    return out


def _full_lmi(p, phi, dphi, psi, dpsi, rates, E, lay):
    """The linearized closed-loop LMI with constant Â_K, B̂_K, Ĉ_K, D_K, blocks [Y, X, w, z]."""
    n, nu, ny = lay.n, lay.nu, lay.ny
    nw, nz = p["B1"].shape[2], p["C1"].shape[1]
    G = phi.shape[0]
    verts = rate_vertices(rates, active_parameters(dphi) | active_parameters(dpsi))
    wx = np.einsum("gmj,rj->grm", dphi, verts)
    wy = np.einsum("gmj,rj->grm", dpsi, verts)
    one = np.ones((G, 1))
    EA, EB, EC, ED = unit_basis(n, n), unit_basis(n, ny), unit_basis(nu, n), unit_basis(nu, ny)
    A, B1, B2, C1, C2 = p["A"], p["B1"], p["B2"], p["C1"], p["C2"]
    D11, D12, D21 = p["D11"], p["D12"], p["D21"]
    s = LMIStack((G, verts.shape[0]), (n, n, nw, nz), lay.nv)
    P = lambda a: a[:, None]  # noqa: E731  (point-only term, shared by all rate vertices)
    s.add(0, 0, P(sandwich(A, E, None, psi)), lay.y)                    # AY + YAᵀ
    s.add(0, 0, P(sandwich(B2, EC, None, one)), lay.c)                  # B2Ĉ + ĈᵀB2ᵀ
    s.add(0, 0, -0.5 * sandwich(None, E, None, wy), lay.y)              # -Ẏ
    s.add(1, 0, P(sandwich(None, EA, None, one)), lay.a)                # Â_K
    s.add(1, 0, P(T(A)))                                                # Aᵀ
    s.add(1, 0, P(sandwich(T(C2), T(ED), T(B2), one)), lay.dk)          # (B2D_KC2)ᵀ
    s.add(1, 1, P(sandwich(None, E, A, phi)), lay.x)                    # XA + AᵀX
    s.add(1, 1, P(sandwich(None, EB, C2, one)), lay.b)                  # B̂C2 + C2ᵀB̂ᵀ
    s.add(1, 1, 0.5 * sandwich(None, E, None, wx), lay.x)               # +Ẋ
    s.add(2, 0, P(T(B1)))                                               # (B1 + B2D_KD21)ᵀ
    s.add(2, 0, P(sandwich(T(D21), T(ED), T(B2), one)), lay.dk)
    s.add(2, 1, P(sandwich(T(B1), E, None, phi)), lay.x)                # B1ᵀX + D21ᵀB̂ᵀ
    s.add(2, 1, P(sandwich(T(D21), T(EB), None, one)), lay.b)
    s.add(2, 2, -0.5 * np.eye(nw)[..., None], lay.g)
    s.add(3, 0, P(sandwich(C1, E, None, psi)), lay.y)                   # C1Y + D12Ĉ
    s.add(3, 0, P(sandwich(D12, EC, None, one)), lay.c)
    s.add(3, 1, P(C1))                                                  # C1 + D12D_KC2
    s.add(3, 1, P(sandwich(D12, ED, C2, one)), lay.dk)
    s.add(3, 2, P(D11))                                                 # D11 + D12D_KD21
    s.add(3, 2, P(sandwich(D12, ED, D21, one)), lay.dk)
    s.add(3, 3, -0.5 * np.eye(nz)[..., None], lay.g)
    return s


# ----------------------------------------------------------------------------- evaluation

def controller_at(design: LPVOutputFeedback, rho: np.ndarray, rho_dot: np.ndarray) -> LPVController:
    """(A_K, B_K, C_K, D_K) at (ρ, ρ̇), both (P, m), in the plant's input/output units."""
    rho = np.atleast_2d(np.asarray(rho, float))
    rho_dot = np.atleast_2d(np.asarray(rho_dot, float))
    if rho_dot.shape != rho.shape:
        raise ValueError(f"rho_dot has shape {rho_dot.shape}, expected {rho.shape}")
    prob = design.problem
    phi, _ = prob.basis_at(rho, "x")
    psi, dpsi = prob.basis_at(rho, "y")
    return of_controller_at(prob.plant_at(rho, output_feedback=True), phi, psi, dpsi, rho_dot,
                            design.X, design.Y, design.state_scaling, design.input_scaling,
                            design.output_scaling, design.gamma, design.hat)
