"""The generic LMI machinery (synth.solvers.lmi_core) on non-LPV problems.

References, each independent of the LMI solvers: the H∞ norm of an LTI system by the
Hamiltonian method (``synth.lti.hinf_norm``) and by python-control (SLICOT ab13dd) for the
bounded-real lemma; scipy's ``solve_continuous_lyapunov`` for a trace-minimal Lyapunov
matrix; and, for the coupled Lyapunov LMIs of a discrete-time Markov jump linear system
(the coupling of Sect. 6.4, E_i(X) = Σ_j p_ij X_j), the spectral radius of the
second-moment operator and the solution of the coupled Lyapunov equations, both from one
N n² × N n² matrix built with ``np.kron``.  Every case runs on both solver paths: the
structured interior-point method (``auto``) and Clarabel alone.
"""

from __future__ import annotations

import doctest
import json
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg as sla

import synth.solvers.lmi_core as lmi_core
from synth.errors import InfeasibleError
from synth.lti import hinf_norm
from synth.solvers import sdp
from synth.solvers.lmi_core import (LMIStack, from_coords, lmi_groups, sandwich, solve_two_stage,
                                    sym_basis, unit, unit_basis)

ROOT = Path(__file__).resolve().parents[2]
SOLVERS = ("auto", "clarabel")
ONE = np.ones(1)            # sandwich weights of a single matrix variable


def _ipm_path(status: tuple[str, ...], solver: str) -> bool:
    """Whether the solve ran on the path asked for (no silent fall-back to Clarabel)."""
    return all(("structured IPM" in s) == (solver == "auto") for s in status)


def test_core_loads_no_lpv_module():
    probe = ("import json, sys, synth.solvers.lmi_core\n"
             "print(json.dumps(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    loaded = json.loads(out.stdout)
    lpv = [m for m in loaded if m in ("synth.lpv", "synth.verify.lpv", "runtime.lpv_formulas")
           or m.startswith(("synth.solvers.lpv", "synth.methods", "synth.problems"))]
    assert "synth.solvers.lmi_core" in loaded and lpv == []


def test_module_example_holds():
    result = doctest.testmod(lmi_core)
    assert result.attempted > 0 and result.failed == 0


def _stable_system(rng, n, nw, nz):
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return A, rng.standard_normal((n, nw)), rng.standard_normal((nz, n)), \
        0.3 * rng.standard_normal((nz, nw))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("seed", [0, 1])
def test_bounded_real_lemma_gives_the_hinf_norm(seed, solver):
    # min γ s.t. [[AᵀP + PA, PB, Cᵀ], [BᵀP, -γI, Dᵀ], [C, D, -γI]] < 0, P > 0: γ* = ‖G‖∞.
    rng = np.random.default_rng(seed)
    n, nw, nz = 4, 2, 3
    A, B, C, D = _stable_system(rng, n, nw, nz)
    E = sym_basis(n)
    npx = E.shape[0]
    nv, ip, ig = npx + 1, slice(0, npx), npx
    brl = LMIStack((), (n, nw, nz), nv)
    brl.add(0, 0, sandwich(A.T, E, None, ONE), ip)                  # AᵀP + PA
    brl.add(1, 0, sandwich(B.T, E, None, ONE), ip)                  # BᵀP
    brl.add(1, 1, -0.5 * np.eye(nw)[..., None], slice(ig, ig + 1))  # -γI
    brl.add(2, 0, C)
    brl.add(2, 1, D)
    brl.add(2, 2, -0.5 * np.eye(nz)[..., None], slice(ig, ig + 1))
    pos = LMIStack((), (n,), nv)                                    # -P < 0
    pos.add(0, 0, -0.5 * sandwich(None, E, None, ONE), ip)
    res = solve_two_stage(lmi_groups([brl, pos]), nv, cost1=unit(nv, ig), bounds1=[],
                          margin=1e-6, what="bounded-real lemma", solver=solver)
    assert _ipm_path(res.status, solver)
    gamma = res.v[ig]
    reference = hinf_norm(A, B, C, D, rtol=1e-9)
    assert reference == pytest.approx(float(control.norm(control.ss(A, B, C, D), p="inf")),
                                      rel=1e-6)
    assert gamma == pytest.approx(reference, rel=1e-5)
    assert gamma >= reference          # the margin (1e-6) covers the solvers' residuals
    P = from_coords(res.v[ip], E, 1)[0]
    assert np.linalg.eigvalsh(P)[0] > 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_trace_minimal_lyapunov_matrix_is_the_lyapunov_solution(solver):
    # min tr P s.t. AᵀP + PA + Q ≤ 0: every feasible P exceeds the solution of AᵀP + PA + Q = 0.
    rng = np.random.default_rng(5)
    n = 5
    A = _stable_system(rng, n, 1, 1)[0]
    G = rng.standard_normal((n, n))
    Q = G @ G.T + np.eye(n)
    E = sym_basis(n)
    nv = E.shape[0]
    lyap = LMIStack((), (n,), nv)
    lyap.add(0, 0, sandwich(A.T, E, None, ONE), slice(0, nv))
    lyap.add(0, 0, 0.5 * Q)
    res = solve_two_stage(lmi_groups([lyap]), nv, cost1=np.trace(E, axis1=1, axis2=2),
                          bounds1=[], margin=1e-9, what="Lyapunov LMI", solver=solver)
    assert _ipm_path(res.status, solver)
    P = from_coords(res.v, E, 1)[0]
    P_ref = sla.solve_continuous_lyapunov(A.T, -Q)
    assert np.linalg.norm(P - P_ref) <= 1e-5 * np.linalg.norm(P_ref)


# ----------------------------------------------------------------------------- Markov jumps

def second_moment_operator(As, P) -> np.ndarray:
    """Q_j(k+1) = Σ_i p_ij A_i Q_i(k) A_iᵀ as an N n² × N n² matrix (vec, row-major)."""
    N, n = len(As), As[0].shape[0]
    out = np.zeros((N * n * n, N * n * n))
    for i in range(N):
        for j in range(N):
            out[j * n * n:(j + 1) * n * n, i * n * n:(i + 1) * n * n] = \
                P[i, j] * np.kron(As[i], As[i])
    return out


def coupled_lyapunov(As, P) -> np.ndarray:
    """X_i = A_iᵀ E_i(X) A_i + I solved as one linear system (the adjoint operator)."""
    N, n = len(As), As[0].shape[0]
    adjoint = second_moment_operator(As, P).T            # kron(A, A)ᵀ = kron(Aᵀ, Aᵀ)
    x = np.linalg.solve(np.eye(N * n * n) - adjoint, np.tile(np.eye(n).reshape(-1), N))
    return x.reshape(N, n, n)


def mjls_lmis(As, Ps) -> tuple[list, int, np.ndarray]:
    """A_iᵀ E_i^k(X) A_i - X_i + I ≤ 0 per mode i and transition matrix P^k, X_i ≥ 0.

    The LMIs are homogeneous in X but for the normalization +I, so with one transition
    matrix they are feasible iff the strict ones are, iff the system is mean-square stable,
    iff ρ(second-moment operator) < 1.  Returns (stacks, nv, basis).
    """
    As, Ps = np.asarray(As), np.asarray(Ps)
    N, n, K = As.shape[0], As.shape[1], Ps.shape[0]
    E = sym_basis(n)
    nv = N * E.shape[0]
    xs = slice(0, nv)
    weights = np.moveaxis(Ps, 0, 1)                                   # (i, k, j) = p^k_ij
    At = np.swapaxes(As, -1, -2)[:, None]
    coupled = LMIStack((N, K), (n,), nv)
    coupled.add(0, 0, 0.5 * sandwich(At, E, As[:, None], weights), xs)
    coupled.add(0, 0, -0.5 * sandwich(None, E, None, np.eye(N))[:, None], xs)
    coupled.add(0, 0, 0.5 * np.eye(n))
    pos = LMIStack((N,), (n,), nv)
    pos.add(0, 0, -0.5 * sandwich(None, E, None, np.eye(N)), xs)
    return [coupled, pos], nv, E


A_UNSTABLE_MODE = np.array([[[1.2, 0.3], [0.0, 0.4]], [[0.3, 0.0], [0.2, 0.5]]])
A_STABLE_MODES = 0.8 * np.array([[[0.0, 2.0], [0.0, 0.5]], [[0.5, 0.0], [2.0, 0.0]]])


def _mjls_solve(As, Ps, solver):
    stacks, nv, E = mjls_lmis(As, Ps)
    cost = np.tile(np.trace(E, axis1=1, axis2=2), len(As))           # Σ_i tr X_i
    res = solve_two_stage(lmi_groups(stacks), nv, cost1=cost, bounds1=[], margin=1e-9,
                          what="coupled Lyapunov LMIs", solver=solver)
    return res, from_coords(res.v, E, len(As))


@pytest.mark.parametrize("solver", SOLVERS)
def test_mean_square_stable_jump_system_is_feasible(solver):
    # Mode 1 is unstable on its own (eigenvalue 1.2) but is left often enough.
    P = np.array([[0.2, 0.8], [0.6, 0.4]])
    assert np.max(np.abs(np.linalg.eigvals(A_UNSTABLE_MODE[0]))) > 1
    assert np.max(np.abs(np.linalg.eigvals(second_moment_operator(A_UNSTABLE_MODE, P)))) < 0.6
    res, X = _mjls_solve(A_UNSTABLE_MODE, P[None], solver)
    assert _ipm_path(res.status, solver)
    # Σ tr X_i is minimized by the solution of the coupled Lyapunov equations.
    X_ref = coupled_lyapunov(A_UNSTABLE_MODE, P)
    assert np.linalg.norm(X - X_ref) <= 1e-5 * np.linalg.norm(X_ref)


@pytest.mark.parametrize("solver", SOLVERS)
def test_jump_system_of_stable_modes_can_be_infeasible(solver):
    # Both modes are Schur stable, yet switching between them makes the second moment grow.
    P = np.full((2, 2), 0.5)
    assert all(np.max(np.abs(np.linalg.eigvals(A))) < 1 for A in A_STABLE_MODES)
    assert np.max(np.abs(np.linalg.eigvals(second_moment_operator(A_STABLE_MODES, P)))) > 1.3
    with pytest.raises(InfeasibleError, match="coupled Lyapunov LMIs: the LMIs have no solution"):
        _mjls_solve(A_STABLE_MODES, P[None], solver)


@pytest.mark.parametrize("solver", SOLVERS)
def test_polytope_with_an_unstable_vertex_is_infeasible(solver):
    # LMIs over modes × vertices of a polytope of transition matrices (Sect. 6.4.3): one
    # common X must serve every vertex, so one vertex with ρ > 1 makes them infeasible
    # although the other alone is feasible.
    Ps = np.array([[[0.2, 0.8], [0.6, 0.4]], [[0.9, 0.1], [0.6, 0.4]]])
    rho = [np.max(np.abs(np.linalg.eigvals(second_moment_operator(A_UNSTABLE_MODE, P))))
           for P in Ps]
    assert rho[0] < 1 < rho[1]
    with pytest.raises(InfeasibleError):
        _mjls_solve(A_UNSTABLE_MODE, Ps, solver)



def _large_norm_brl(norm: float):
    """The bounded-real LMIs of a system with ‖G‖∞ = ``norm`` plus tI - P ≤ 0: (groups, nv,
    slices/indices of P, γ, t)."""
    rng = np.random.default_rng(3)
    n, nw, nz = 3, 1, 1
    A, B, C, D = _stable_system(rng, n, nw, nz)
    B = B * (norm / hinf_norm(A, B, C, D, rtol=1e-9))
    E = sym_basis(n)
    npx = E.shape[0]
    nv, ip, ig, it = npx + 2, slice(0, npx), npx, npx + 1
    brl = LMIStack((), (n, nw, nz), nv)
    brl.add(0, 0, sandwich(A.T, E, None, ONE), ip)
    brl.add(1, 0, sandwich(B.T, E, None, ONE), ip)
    brl.add(1, 1, -0.5 * np.eye(nw)[..., None], slice(ig, ig + 1))
    brl.add(2, 0, C)
    brl.add(2, 1, D)
    brl.add(2, 2, -0.5 * np.eye(nz)[..., None], slice(ig, ig + 1))
    pos = LMIStack((), (n,), nv)
    pos.add(0, 0, -0.5 * sandwich(None, E, None, ONE), ip)
    pos.add(0, 0, 0.5 * np.eye(n)[..., None], slice(it, it + 1))
    return lmi_groups([brl, pos]), nv, ig, it


def test_back_off_stage_far_from_the_data_scale_stops_early_and_is_re_solved_at_its_scale():
    # ‖G‖∞ ≈ 40, so a back-off point (γ ≤ 2 γ_opt, max t with P ≥ tI) has a scale
    # max(1, |v|, |F(v)|) ≥ γ ≈ 80 against data of scale 1: the design re-solves at margin ×
    # that scale, and the structured method stops the first solve once near-optimal instead
    # of solving it to the end.  Reference: that first solve run to the end by
    # synth.solvers.sdp.minimize, then the re-solve at its point's scale (the previous flow).
    groups, nv, ig, it = _large_norm_brl(40.0)
    margin, lines = 1e-6, []
    bounds2 = lambda v1: [(ig, None, 2.0 * v1[ig]), (it, 0.0, 1e3)]  # noqa: E731
    res = solve_two_stage(groups, nv, cost1=unit(nv, ig), bounds1=[(it, 0.0, 0.0)],
                          cost2=unit(nv, it, -1.0), margin=margin, what="back-off",
                          bounds2=bounds2, progress=lines.append)
    assert res.status[1] == lmi_core.STOPPED and len(res.status) == 3
    assert res.status[2].startswith("optimal")          # "optimal_inaccurate" included
    first, second = (int(line.split(", ")[-2].split()[0]) for line in lines[1:])
    assert first < 0.8 * second
    data = lmi_core._data_scale(groups)
    full = sdp.minimize(groups, margin * data, nv, unit(nv, it, -1.0), bounds2(res.v1))
    scale = np.maximum(data, lmi_core._solution_scale(groups, full.v))
    assert np.all(scale > 50.0)
    ref = sdp.minimize(groups, margin * scale, nv, unit(nv, it, -1.0), bounds2(res.v1))
    assert {full.status, ref.status} <= {"optimal", "inaccurate"}
    # t + ε ≤ λ_min(P) binds, so t moves with ε: the two margins differ by less than ε.
    assert abs(res.v[it] - ref.v[it]) <= margin * scale[0]
    assert res.v[ig] == pytest.approx(ref.v[ig], rel=1e-6)
    ext = np.concatenate([[1.0], res.v])
    for rows, K, s in groups:   # strict at margin × that scale, to the factor 2 of the rule
        F = (rows @ ext).reshape(K, s, s)
        assert np.linalg.eigvalsh(F).min() >= 0.5 * margin * scale[0]


def test_stopped_back_off_solve_whose_re_solve_diverges_is_resumed_not_re_solved(monkeypatch):
    # The problem above with the re-solve at the point's scale made to diverge (as lpv_wu96's
    # does): the stopped first solve is run on from its state and must end exactly where the
    # same solve run to the end without stopping ends (same iterate count, same point, bit
    # for bit), without a Clarabel attempt and without a solve from the start.
    groups, nv, ig, it = _large_norm_brl(40.0)
    margin, lines = 1e-6, []
    bounds2 = lambda v1: [(ig, None, 2.0 * v1[ig]), (it, 0.0, 1e3)]  # noqa: E731
    data = lmi_core._data_scale(groups)
    calls = []

    def minimize(groups_, eps, *args, **kwargs):
        calls.append(kwargs.get("start"))
        if len(calls) == 3:                           # stage 1, stage 2, the re-solve
            return sdp.IPMResult(None, "diverged", 7, np.inf, np.inf, np.inf)
        return sdp.minimize(groups_, eps, *args, **kwargs)

    monkeypatch.setattr(lmi_core, "minimize", minimize)
    monkeypatch.setattr(lmi_core, "cvx_problem", lambda *a, **k: pytest.fail("Clarabel"))
    res = solve_two_stage(groups, nv, cost1=unit(nv, ig), bounds1=[(it, 0.0, 0.0)],
                          cost2=unit(nv, it, -1.0), margin=margin, what="back-off",
                          bounds2=bounds2, progress=lines.append)
    assert len(calls) == 4 and calls[:3] == [None] * 3   # the 4th runs on from a state:
    assert calls[3] is not None and calls[3].iteration > 0   # no solve from the start
    assert res.status[1:3] == (lmi_core.STOPPED, "diverged (structured IPM)")
    assert len(res.status) == 4 and res.status[3].startswith("optimal")
    full = sdp.minimize(groups, margin * data, nv, unit(nv, it, -1.0), bounds2(res.v1))
    assert np.array_equal(res.v, full.v)
    stopped_at, resumed_to = (int(lines[k].split(", ")[-2].split()[0]) for k in (1, 3))
    assert stopped_at < resumed_to == full.iterations


def test_congruence_reproduces_the_rows_and_is_dropped_when_a_plain_term_shares_them():
    # Stacks over lead (3, 2) of blocks (n, q) with M = 2 matrix variables entering as
    # L(Σ w_i V_i), (Σ w_i V_i)R at (0, 0), C(Σ w_i V_i) at (1, 0) and a second weight on the
    # diagonal: the congruence's Σ_t a_t[k, i] Sym(A_t E_p B_tᵀ) equals the coefficients of
    # psd_rows; a plain add on the same columns, or a second basis, leaves no congruence.
    rng = np.random.default_rng(4)
    n, q, Mb, lead = 3, 2, 2, (3, 2)
    E = sym_basis(n)
    npx = E.shape[0]
    nv, cols = 1 + Mb * npx + 1, slice(1, 1 + Mb * npx)
    L, R, C = (rng.standard_normal((3, 1, n, n)), rng.standard_normal((3, 1, n, n)),
               rng.standard_normal((3, 1, q, n)))
    w1, w2 = rng.standard_normal((3, 1, Mb)), rng.standard_normal((3, 2, Mb))

    def build(extra=None):
        st = LMIStack(lead, (n, q), nv)
        st.add_sandwich(0, 0, L, E, None, w1, cols)
        st.add_sandwich(0, 0, None, E, R, w1, cols, 0.5)
        st.add_sandwich(1, 0, C, E, None, w1, cols)
        st.add_sandwich(0, 0, None, E, None, w2, cols, -0.5)
        st.add(0, 0, np.eye(n)[..., None], slice(0, 1))
        st.add(1, 1, -0.5 * np.eye(q)[..., None], slice(nv - 1, nv))
        if extra is not None:
            extra(st)
        return st

    st = build()
    c = st.congruence()
    K, s = st.count, st.size
    assert c.start == 1 and c.size == Mb * npx and len(c.terms) <= 4
    rows = st.psd_rows().reshape(K, s, s, nv + 1)
    coef = np.zeros((Mb, npx, K, s, s))
    for a, x, y in c.terms:
        P = np.einsum("kar,prc,kbc->pkab", c.factors[x], E, c.factors[y])
        coef += np.einsum("ki,pkab->ipkab", a, P + np.swapaxes(P, -1, -2))
    expect = np.moveaxis(rows[..., 2:2 + Mb * npx], -1, 0).reshape(Mb, npx, K, s, s)  # v_1…
    np.testing.assert_allclose(coef, expect, rtol=0, atol=1e-14)
    assert lmi_groups([st])[0].congruence is not None
    rows_, K_, s_ = lmi_groups([st])[0]
    assert np.array_equal(rows_, st.psd_rows()) and (K_, s_) == (K, s)
    plain = build(lambda st: st.add(1, 0, np.ones((q, n, 1)), slice(2, 3)))
    assert plain.congruence() is None
    other = build(lambda st: st.add_sandwich(0, 0, None, sym_basis(n).copy(), None, w1, cols))
    assert other.congruence() is None
    square = LMIStack((), (n,), Mb * n * n)             # a basis of general matrices: none
    square.add_sandwich(0, 0, L[0, 0], unit_basis(n, n), None, np.ones(Mb), slice(0, Mb * n * n))
    assert square.congruence() is None
