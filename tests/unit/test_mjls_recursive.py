"""The recursion of H2 Riccatis for the game equations of Sect. 6.4.2 against independent
references: the coupled Lyapunov solve against the dense Kronecker system, its stability test
against the eigenvalues of the second-moment operator, Kleinman against the H2 value
iteration, N = 1 against scipy's discrete ARE with the indefinite weight diag(R, −γ²I) and a
γ* bisected on it, two modes against the value iteration at tight tolerance and against the
feasibility boundary of the bounded-real LMIs of :mod:`synth.solvers.mjls_lmi`; the GMRES
solve above a lowered ``DIRECT_LIMIT`` against the LU and the Kronecker system, its γ search
against the direct one's, and its stability proof against the second-moment radius.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from synth.errors import InfeasibleError
from synth.problems.markov import MarkovModel
from synth.solvers import mjls as core
from synth.solvers import mjls_recursive as rec
from synth.solvers.mjls_lmi import mixed_h2_hinf


def _system(rng, N, n=3, m=1, r=1, w=0.5):
    A = rng.standard_normal((N, n, n))
    A *= (rng.uniform(1.02, 1.3, N) / np.max(np.abs(np.linalg.eigvals(A)), axis=1))[:, None, None]
    B = rng.standard_normal((N, n, m))
    W = w * rng.standard_normal((N, n, r))
    P = rng.uniform(0.0, 1.0, (N, N)) + 2 * np.eye(N)
    P /= P.sum(axis=1, keepdims=True)
    return A, B, W, np.tile(np.eye(n), (N, 1, 1)), np.tile(np.eye(m), (N, 1, 1)), P


def _rel(X, Y):
    return float(np.max(np.abs(X - Y))) / float(np.max(np.abs(Y)))


def test_coupled_lyapunov_solve_equals_the_kronecker_system():
    rng = np.random.default_rng(11)
    N, n = 4, 3
    Acl = 0.4 * rng.standard_normal((N, n, n))
    P = rng.uniform(0.0, 1.0, (N, N))
    P /= P.sum(axis=1, keepdims=True)
    G = rng.standard_normal((N, n, n))
    C = G + np.swapaxes(G, 1, 2)
    Y = rec.CoupledLyapunov.factor(Acl, P).solve(C)
    y = np.linalg.solve(np.eye(N * n * n) - core.second_moment_matrix(Acl, P), C.reshape(-1))
    assert _rel(Y, y.reshape(N, n, n)) <= 1e-12
    assert np.array_equal(Y, np.swapaxes(Y, 1, 2))


def test_stability_test_agrees_with_the_second_moment_radius():
    rng = np.random.default_rng(12)
    P = np.array([[0.7, 0.3], [0.4, 0.6]])
    for scale in (0.5, 0.8, 1.0, 1.2, 1.5):
        A = scale * rng.standard_normal((2, 3, 3)) / 2.0
        radius = core.ms_spectral_radius(A, P).value
        assert abs(radius - 1) > 1e-3                     # no borderline draw
        assert rec.mean_square_stable(rec.CoupledLyapunov.factor(A, P)) == (radius < 1)
        iterative = rec.IterativeLyapunov.build(A, P)
        assert (iterative is not None and rec.mean_square_stable(iterative)) == (radius < 1)


def test_kleinman_equals_the_h2_value_iteration():
    rng = np.random.default_rng(13)
    A, B, W, Q, R, P = _system(rng, 5, n=4, m=2)
    A = 0.5 * A                                           # F = 0 must be stabilizing
    step = rec.kleinman(A, B, Q, R, P, 1e-13)
    ref = core.h2_riccati(A, B, Q, R, P)
    assert step is not None and ref.converged and 2 <= step.solves <= 8
    assert _rel(step.Z, ref.X) <= 1e-11


def test_kleinman_refuses_an_unstable_start():
    rng = np.random.default_rng(14)
    A, B, W, Q, R, P = _system(rng, 3)                    # every mode open-loop unstable
    assert rec.kleinman(A, B, Q, R, P, 1e-13) is None


def _dare_gamma(A, B, W, Q, R, gamma):
    """The game ARE of one mode by scipy (weight diag(R, −γ²I)); None unless its solution
    meets condition 1 and stabilizes the worst-case loop."""
    Bw = np.hstack([B, W])
    J = scipy.linalg.block_diag(R, -gamma ** 2 * np.eye(W.shape[1]))
    try:
        X = scipy.linalg.solve_discrete_are(A, Bw, Q, J)
    except (np.linalg.LinAlgError, ValueError):
        return None
    K = -np.linalg.solve(J + Bw.T @ X @ Bw, Bw.T @ X @ A)
    ok = (np.min(np.linalg.eigvalsh(gamma ** 2 * np.eye(W.shape[1]) - W.T @ X @ W)) > 0
          and np.max(np.abs(np.linalg.eigvals(A + Bw @ K))) < 1
          and np.min(np.linalg.eigvalsh(X)) >= 0)
    return X if ok else None


def test_one_mode_is_scipys_game_are_and_its_gamma_star():
    rng = np.random.default_rng(15)
    A, B, W, Q, R, P = _system(rng, 1, n=3, m=1, r=1, w=1.0)
    lo, hi = 0.0, 1e3
    while hi - lo > 1e-10 * hi:                           # γ* bisected on scipy's ARE
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _dare_gamma(A[0], B[0], W[0], Q[0], R[0], mid) is not None else (mid, hi)
    found = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-8)
    assert found.conditions.hold
    assert found.gamma == pytest.approx(hi, rel=2e-8)
    for gamma in (1.001 * hi, 2 * hi):
        sol = core.hinf_riccati(A, B, W, Q, R, P, gamma)
        assert sol.converged
        assert _rel(sol.X[0], _dare_gamma(A[0], B[0], W[0], Q[0], R[0], gamma)) <= 1e-9


def test_two_modes_equal_the_value_iteration_and_bound_it_from_below(monkeypatch):
    monkeypatch.setattr(rec, "VALUE_FIRST_PER_UNKNOWN", 0)   # the recursion from the start
    rng = np.random.default_rng(16)
    A, B, W, Q, R, P = _system(rng, 2)
    L = np.zeros(B.shape)
    search = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-3)
    value = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-3, method="value")
    assert search.tried == value.tried                    # the same decision at every γ
    gamma = 1.01 * search.gamma
    ref = core.hinf_riccati(A, B, W, Q, R, P, gamma, tol=1e-15, method="value")
    sol = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    assert ref.converged and sol.converged and sol.iterations < 15 < ref.iterations
    assert _rel(sol.X, ref.X) <= 1e-10 and _rel(sol.F, ref.F) <= 1e-10
    assert _rel(sol.K_w, ref.K_w) <= 1e-10
    previous = np.zeros_like(A)                           # X_k ⪯ X_{k+1} ⪯ X*
    for k in range(1, sol.iterations):
        Xk = rec.recursive_hinf(A, B, W, Q, R, L, P, gamma, tol=1e-13, max_iter=k).X
        assert np.min(np.linalg.eigvalsh(Xk - previous)) >= -1e-10 * np.max(np.abs(ref.X))
        assert np.min(np.linalg.eigvalsh(ref.X - Xk)) >= -1e-10 * np.max(np.abs(ref.X))
        previous = Xk


def test_close_to_gamma_star_it_converges_in_few_steps_and_refuses_below():
    rng = np.random.default_rng(17)
    A, B, W, Q, R, P = _system(rng, 2)
    found = core.hinf_design(A, B, W, Q, R, P, gmin=1.0, gmax=1e2, rtol=1e-9)
    assert found.conditions.hold
    L = np.zeros(B.shape)
    gamma = found.gamma * (1 + 1e-7)
    near = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    assert near.converged and near.iterations <= rec.value_steps_first(2, 3) + 40
    assert core.hinf_conditions(A, B, W, Q, R, L, P, gamma, near.X, near.F, near.K_w).hold
    low = found.gamma * (1 - 1e-6)
    below = core.hinf_riccati(A, B, W, Q, R, P, low)
    assert not below.converged or not core.hinf_conditions(
        A, B, W, Q, R, L, P, low, below.X, below.F, below.K_w).hold


def test_gamma_star_is_the_boundary_of_the_bounded_real_lmis():
    rng = np.random.default_rng(18)
    A, B, W, Q, R, P = _system(rng, 2, n=2)
    found = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-6)
    model = MarkovModel(A, B, Q, R, np.zeros(B.shape), W, P[None], ("a", "b"))
    mixed_h2_hinf(model, 1.02 * found.gamma)               # feasible just above γ* ...
    with pytest.raises(InfeasibleError):
        mixed_h2_hinf(model, 0.98 * found.gamma)           # ... and not just below


def test_gmres_lyapunov_solve_equals_the_direct_one():
    rng = np.random.default_rng(20)
    N, n = 6, 4
    A, B, W, Q, R, P = _system(rng, N, n=n, m=2)
    Acl = A + B @ core.h2_riccati(A, B, Q, R, P).F          # an H2 loop, as Kleinman's
    G = rng.standard_normal((N, n, n))
    C = G @ np.swapaxes(G, 1, 2)
    direct = rec.CoupledLyapunov.factor(Acl, P).solve(C)
    op = rec.IterativeLyapunov.build(Acl, P)
    Y = op.solve(C, atol=1e-14 * np.linalg.norm(C))
    assert _rel(Y, direct) <= 1e-10
    kron = np.linalg.solve(np.eye(N * n * n) - core.second_moment_matrix(Acl, P), C.reshape(-1))
    assert _rel(Y, kron.reshape(N, n, n)) <= 1e-10
    assert 0 < op.matvecs[0] <= 60                           # preconditioned: a few dozen


def _forced_iterative(monkeypatch, N, n):
    monkeypatch.setattr(rec, "DIRECT_LIMIT", N * n * (n + 1) // 2 - 1)   # one unknown too many


def test_above_the_direct_limit_the_recursion_runs_on_gmres(monkeypatch):
    rng = np.random.default_rng(19)
    A, B, W, Q, R, P = _system(rng, 2)
    gamma = 50.0
    ref = core.hinf_riccati(A, B, W, Q, R, P, gamma, tol=1e-15, method="value")
    direct = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    _forced_iterative(monkeypatch, 2, 3)
    monkeypatch.setattr(rec, "VALUE_FIRST_ITERATIVE", 0)       # the recursion from X = 0
    big = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    assert (direct.method, big.method) == ("recursive/direct", "recursive/iterative")
    assert big.converged and big.iterations < 15 < ref.iterations
    assert _rel(big.X, ref.X) <= 1e-10 and _rel(big.X, direct.X) <= 1e-10
    assert _rel(big.F, ref.F) <= 1e-10
    value = core.hinf_riccati(A, B, W, Q, R, P, gamma, method="value")
    assert value.method == "value"
    with pytest.raises(ValueError, match="method"):
        core.hinf_riccati(A, B, W, Q, R, P, gamma, method="newton")


def test_gamma_search_on_gmres_equals_the_direct_one_and_refuses_below(monkeypatch):
    rng = np.random.default_rng(23)
    A, B, W, Q, R, P = _system(rng, 3, n=3)
    L = np.zeros(B.shape)
    direct = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-7)
    _forced_iterative(monkeypatch, 3, 3)
    monkeypatch.setattr(rec, "VALUE_FIRST_ITERATIVE", 0)
    iterative = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-7)
    assert iterative.solution.method == "recursive/iterative"
    assert iterative.tried == direct.tried                     # the same decision at every γ
    assert iterative.gamma == direct.gamma and iterative.conditions.hold
    assert len(iterative.iterations) == len(iterative.tried)
    assert _rel(iterative.solution.X, direct.solution.X) <= 1e-9
    low = direct.gamma * (1 - 1e-5)                            # below γ*: refused
    below = core.hinf_riccati(A, B, W, Q, R, P, low)
    assert not below.converged or not core.hinf_conditions(
        A, B, W, Q, R, L, P, low, below.X, below.F, below.K_w).hold


def test_a_crippled_gmres_never_proves_an_unstable_loop_stable(monkeypatch):
    monkeypatch.setattr(rec, "GMRES_RESTART", 2)              # two Krylov steps, one restart:
    monkeypatch.setattr(rec, "GMRES_MAXITER", 1)              # a poor Y, judged on itself
    rng = np.random.default_rng(24)
    P = np.array([[0.6, 0.3, 0.1], [0.2, 0.7, 0.1], [0.3, 0.3, 0.4]])
    verdicts = []
    for scale in (0.3, 0.6, 1.5, 2.0, 3.0):
        A = scale * rng.standard_normal((3, 3, 3)) / 3.0
        radius = core.ms_spectral_radius(A, P).value
        op = rec.IterativeLyapunov.build(A, P)
        proven = op is not None and rec.mean_square_stable(op)
        assert not (proven and radius >= 1)
        verdicts.append((radius < 1, proven))
    assert verdicts == [(True, True)] * 3 + [(False, False)] * 2   # r_σ 0.03 … 0.93, 1.9, 6.0
