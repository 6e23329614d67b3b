"""The structured LMI interior-point method against analytic optima and against Clarabel."""

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

import synth.solvers.sdp as sdp
from synth.solvers.lmi_core import cvx_problem, sym_basis
from synth.solvers.sdp import (RESCALE_GAP, BlockBatch, Congruence, _max_step, _step,
                               minimize)


def _group(F0: np.ndarray, F: np.ndarray):
    """(rows, K, s) of the LMIs F0_k + Σ v_i F_ik ⪰ 0: F0 (K, s, s), F (K, m, s, s)."""
    K, m, s, _ = F.shape
    T = np.concatenate([F0[..., None], np.moveaxis(F, 1, -1)], axis=-1)
    return T.reshape(K * s * s, m + 1), K, s


def _sym(rng, *shape):
    A = rng.standard_normal(shape)
    return A + np.swapaxes(A, -1, -2)


def test_largest_eigenvalue_of_many_blocks_is_found():
    # min t s.t. t I - A_k ⪰ 0 for every k: t* = max_k λ_max(A_k).
    rng = np.random.default_rng(1)
    A = _sym(rng, 40, 7, 7)
    F = np.broadcast_to(np.eye(7), (40, 1, 7, 7)).copy()
    res = minimize([_group(-A, F)], [0.0], 1, np.array([1.0]), [])
    assert res.status == "optimal"
    assert res.v[0] == pytest.approx(np.linalg.eigvalsh(A)[:, -1].max(), rel=1e-7)


def test_fixed_and_bounded_variables():
    # min t + 0·w s.t. t I - A - w B ⪰ 0 with w fixed at 0.5 by lo == hi, and t ≤ 100.
    rng = np.random.default_rng(2)
    A, B = _sym(rng, 5, 5), _sym(rng, 5, 5)
    F = np.stack([np.eye(5), -B])[None]
    res = minimize([_group(-A[None], F)], [0.0], 2, np.array([1.0, 0.0]),
                   [(1, 0.5, 0.5), (0, None, 100.0)])
    assert res.v[1] == 0.5
    assert res.v[0] == pytest.approx(np.linalg.eigvalsh(A + 0.5 * B)[-1], rel=1e-7)


def test_margin_is_imposed():
    # S(v) = v I - A ⪰ ε I: the optimum moves up by exactly ε.
    rng = np.random.default_rng(3)
    A = _sym(rng, 3, 4, 4)
    F = np.broadcast_to(np.eye(4), (3, 1, 4, 4)).copy()
    res = minimize([_group(-A, F)], [0.25], 1, np.array([1.0]), [])
    assert res.v[0] == pytest.approx(np.linalg.eigvalsh(A)[:, -1].max() + 0.25, rel=1e-7)


@pytest.mark.parametrize("seed", range(6))
def test_random_feasible_problems_match_clarabel(seed):
    # Two groups of random LMIs around a known strictly feasible point v0, a bounded
    # objective (box on every variable): optimum values agree and the point is feasible.
    rng = np.random.default_rng(seed)
    m = 6
    groups = []
    v0 = rng.standard_normal(m)
    for K, s in ((12, 5), (4, 3)):
        F = _sym(rng, K, m, s, s)
        F0 = np.eye(s) - np.einsum("kiab,i->kab", F, v0)      # S(v0) = I ≻ 0
        groups.append(_group(F0, F))
    c = rng.standard_normal(m)
    bounds = [(i, v0[i] - 3.0, v0[i] + 3.0) for i in range(m)]
    eps = [1e-6, 1e-6]
    res = minimize(groups, eps, m, c, bounds)
    assert res.status == "optimal"
    prob, v = cvx_problem(groups, np.array(eps), m, c, bounds)
    prob.solve(solver=cp.CLARABEL)
    assert float(c @ res.v) == pytest.approx(prob.value, rel=1e-6, abs=1e-7)
    for (rows, K, s), e in zip(groups, eps):
        mats = (rows @ np.concatenate([[1.0], res.v])).reshape(K, s, s) - e * np.eye(s)
        assert np.linalg.eigvalsh(mats).min() > -1e-9



def test_rescale_is_asked_near_the_optimum_and_may_stop_the_solve():
    # The problem of test_largest_eigenvalue_of_many_blocks_is_found with w fixed (the callable
    # sees the whole vector): asked at every feasible iterate within RESCALE_GAP of the optimum
    # t* = max λ_max(A_k); answering False leaves the solve as it was, True stops it there.
    rng = np.random.default_rng(1)
    A = _sym(rng, 40, 7, 7)
    F = np.stack([np.broadcast_to(np.eye(7), (40, 7, 7)), _sym(rng, 40, 7, 7)], axis=1)
    args = ([_group(-A, F)], [0.0], 2, np.array([1.0, 0.0]), [(1, 0.0, 0.0)])
    t_opt = np.linalg.eigvalsh(A)[:, -1].max()
    seen = []
    plain = minimize(*args)
    kept = minimize(*args, rescale=lambda v: seen.append(v.copy()) or False)
    assert len(seen) >= 2 and all(v[1] == 0.0 for v in seen)
    assert all(0.0 <= (v[0] - t_opt) / t_opt < RESCALE_GAP for v in seen)
    assert kept.status == plain.status == "optimal"
    assert kept.iterations == plain.iterations and np.array_equal(kept.v, plain.v)
    stopped = minimize(*args, rescale=lambda v: True)
    assert stopped.status == "rescale" and stopped.iterations < plain.iterations
    assert np.array_equal(stopped.v, seen[0]) and stopped.gap < RESCALE_GAP
    # Run on from its state, the stopped solve ends as the plain solve, iterate for iterate.
    assert stopped.state.iteration == stopped.iterations
    ended = minimize(*args, start=stopped.state)
    assert ended.status == "optimal" and ended.iterations == plain.iterations
    assert np.array_equal(ended.v, plain.v) and ended.state is None
    assert ended.v[0] == pytest.approx(t_opt, rel=1e-8)
    assert plain.state is None and kept.state is None


@pytest.mark.parametrize("seed", range(3))
def test_blocks_from_the_row_substitution_size_on_match_clarabel(seed):
    # As above with three groups of which one has blocks of ROW_SUBSTITUTION_SIZE + 1 (their
    # triangular factors inverted by row substitution), one smaller, and 1×1 blocks, so that
    # the step lengths run over batches of three sizes: the optimal value against Clarabel
    # at tight tolerances to 1e-7 relative.
    rng = np.random.default_rng(20 + seed)
    m = 7
    groups = []
    v0 = rng.standard_normal(m)
    for K, s in ((10, sdp.ROW_SUBSTITUTION_SIZE + 1), (6, 4), (5, 1)):
        F = _sym(rng, K, m, s, s)
        groups.append(_group(np.eye(s) - np.einsum("kiab,i->kab", F, v0), F))
    c = rng.standard_normal(m)
    bounds = [(i, v0[i] - 2.0, v0[i] + 2.0) for i in range(m)]
    eps = [1e-6] * 3
    res = minimize(groups, eps, m, c, bounds)
    assert res.status == "optimal"
    prob, _ = cvx_problem(groups, np.array(eps), m, c, bounds)
    prob.solve(solver=cp.CLARABEL, tol_gap_rel=1e-11, tol_gap_abs=1e-11, tol_feas=1e-11)
    assert float(c @ res.v) == pytest.approx(prob.value, rel=1e-7)


def test_infeasible_problem_is_not_reported_solved():
    # v ≥ 1 and v ≤ 0: no point; the method must not claim one (the caller falls back).
    res = minimize([_group(np.array([[[-1.0]]]), np.ones((1, 1, 1, 1)))], [0.0], 1,
                   np.array([1.0]), [(0, None, 0.0)])
    assert res.v is None and res.status != "optimal"


def test_unattained_infimum_returns_a_feasible_point_marked_inaccurate():
    # min t s.t. [[t, 1], [1, x]] ⪰ 0: the infimum 0 is approached only as x → ∞, where the
    # objective gap stalls; the point returned must still satisfy the LMI (t·x ≥ 1).
    F0 = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    F = np.array([[[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]]]])
    res = minimize([_group(F0, F)], [0.0], 2, np.array([1.0, 0.0]), [])
    assert res.status == "inaccurate"
    t, x = res.v
    assert 0.0 < t < 1e-3 and t * x >= 1.0 - 1e-12
    assert res.gap == pytest.approx(t, rel=1e-2)        # the gap it reports is the true one


def _random_batch(rng, K=30, m=7, s=5, density=0.1):
    """A BlockBatch with sparse random symmetric coefficients (CSR path) and F0 = I."""
    F = _sym(rng, m, K, s, s) * (rng.random((m, K, s, s)) < density)
    F = 0.5 * (F + np.swapaxes(F, -1, -2))
    return BlockBatch(np.broadcast_to(np.eye(s), (K, s, s)).copy(), F.reshape(m, -1)), F


def _spd(rng, K, s):
    A = rng.standard_normal((K, s, s))
    return A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(s)


def _schur(b, S, Z):
    R = np.linalg.inv(np.linalg.cholesky(S))
    return b.schur(R, np.linalg.cholesky(Z), R.transpose(0, 2, 1) @ R, Z)


@pytest.mark.parametrize("density", [0.1, 1.0])
def test_block_operations_match_their_definitions(density):
    # Σ v_i F_ik, its adjoint and the Schur complement Σ_k tr(F_ik S⁻¹ F_jk Z) against einsum
    # on the definitions, on a sparse batch (the CSR paths) and a dense one.
    rng = np.random.default_rng(7)
    b, F = _random_batch(rng, density=density)
    assert (b._sparse is not None) == (density < 0.25)
    v, W = rng.standard_normal(b.m), rng.standard_normal((b.K, b.s, b.s))
    np.testing.assert_allclose(b.apply(v), np.einsum("i,ikab->kab", v, F), rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.adjoint(W), np.einsum("ikab,kab->i", F, W), rtol=0, atol=1e-11)
    S, Z = _spd(rng, b.K, b.s), _spd(rng, b.K, b.s)
    M = np.einsum("ikab,kbc,jkcd,kda->ij", F, np.linalg.inv(S), F, Z)
    got = _schur(b, S, Z)
    np.testing.assert_allclose(got, M, rtol=1e-11, atol=1e-11 * np.abs(M).max())
    assert np.array_equal(got, got.T)


@pytest.mark.parametrize("density", [0.1, 1.0])
def test_schur_chunks_cover_every_block(monkeypatch, density):
    # Chunks of 1, 7 and all blocks give the same Schur complement (sparse and dense paths).
    rng = np.random.default_rng(8)
    S, Z = _spd(rng, 23, 5), _spd(rng, 23, 5)
    out = []
    for blocks in (1, 7, 23):
        monkeypatch.setattr(sdp, "SCHUR_CHUNK_BYTES", 8 * 7 * 5 ** 2 * blocks)
        b, _ = _random_batch(np.random.default_rng(9), K=23, density=density)
        assert b.chunk == blocks
        out.append(_schur(b, S, Z))
    np.testing.assert_allclose(out[0], out[2], rtol=1e-13, atol=1e-13 * np.abs(out[2]).max())
    np.testing.assert_allclose(out[1], out[2], rtol=1e-13, atol=1e-13 * np.abs(out[2]).max())


@pytest.mark.parametrize("seed", range(5))
def test_step_length_is_the_boundary_of_every_block(seed):
    # α_max from the likely blocks + one Cholesky proof equals the bisection on the smallest
    # eigenvalue of S + α dS over all blocks, and the full-step test agrees with it.
    rng = np.random.default_rng(seed)
    K, s = 40, 6
    S = _spd(rng, K, s)
    dS = _sym(rng, K, s, s) * rng.random((K, 1, 1)) ** 4      # a few blocks dominate
    L_inv = np.linalg.inv(np.linalg.cholesky(S))
    alpha = _max_step(S, L_inv, dS)
    lam = lambda a: np.linalg.eigvalsh(S + a * dS)[:, 0].min()  # noqa: E731
    lo, hi = 0.0, 1e3
    for _ in range(200):
        lo, hi = ((lo + hi) / 2, hi) if lam((lo + hi) / 2) > 0 else (lo, (lo + hi) / 2)
    assert alpha == pytest.approx(lo, rel=1e-8)
    for fraction in (1.0, 0.95):
        expected = min(1.0, fraction * lo)
        for scale in (0.5 * lo, 2.0 * lo):          # a full step and a partial one
            got = _step([(S, dS * lo / scale, lambda: L_inv)], fraction)
            assert got == pytest.approx(min(1.0, fraction * scale), rel=1e-8)
        assert _step([(S, dS, lambda: L_inv)], fraction) == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("binding", [0, 1, 2, None])
def test_step_length_over_batches_is_the_least_boundary(binding):
    # Three batches (40 blocks of 6×6, 12 of 3×3, 3 of 1×1): the step is min(1, fraction ·
    # α_max) over all of them, α_max by bisection on the smallest eigenvalue of every block,
    # whichever batch binds (None: none binds below a full step); a batch that does not bind
    # is only tested, its L⁻¹ never formed.
    rng = np.random.default_rng(3)
    shapes = ((40, 6), (12, 3), (3, 1))
    S = [_spd(rng, K, s) for K, s in shapes]
    dS = [_sym(rng, K, s, s) for K, s in shapes]
    lam = lambda a, g: np.linalg.eigvalsh(S[g] + a * dS[g])[:, 0].min()  # noqa: E731

    def boundary(g):
        lo, hi = 0.0, 1e3
        for _ in range(200):
            lo, hi = ((lo + hi) / 2, hi) if lam((lo + hi) / 2, g) > 0 else (lo, (lo + hi) / 2)
        return lo

    alphas = [boundary(g) for g in range(3)]
    for g in range(3):                  # the binding batch at α = 0.5, the others at 4 and 8
        target = 0.5 if g == binding else (4.0 if g != 2 else 8.0)
        dS[g] *= alphas[g] / target
    formed = []
    batches = [(S[g], dS[g], lambda g=g: formed.append(g) or
                np.linalg.inv(np.linalg.cholesky(S[g]))) for g in range(3)]
    for fraction in (1.0, 0.95):
        formed.clear()
        expected = 1.0 if binding is None else fraction * 0.5
        assert _step(batches, fraction) == pytest.approx(expected, rel=1e-8)
        assert set(formed) <= {0, binding}


def test_csr_copy_is_scipys_and_only_for_sparse_coefficients():
    # The CSR arrays of sdp._csr equal scipy's own conversion of the dense matrix (also with
    # empty rows); above SPARSE_DENSITY nonzero there is none.
    rng = np.random.default_rng(6)
    A = rng.standard_normal((9, 40)) * (rng.random((9, 40)) < 0.1)
    A[[2, 5]] = 0.0
    got, ref = sdp._csr(A), sp.csr_array(A)
    for name in ("indptr", "indices", "data"):
        assert np.array_equal(getattr(got, name), getattr(ref, name))
    assert got.has_canonical_format and np.array_equal(got.toarray(), A)
    assert sdp._csr(rng.standard_normal((9, 40))) is None


def test_lower_inverse_matches_the_triangular_solve():
    # Row substitution (s ≥ ROW_SUBSTITUTION_SIZE) and numpy's inverse (smaller s) against
    # scipy's triangular solve, on factors of condition number up to 1e8.
    rng = np.random.default_rng(5)
    for K, s in ((30, 12), (7, sdp.ROW_SUBSTITUTION_SIZE), (9, 3)):
        A = rng.standard_normal((K, s, s))
        S = A @ np.swapaxes(A, 1, 2) + np.logspace(-8, 0, K)[:, None, None] * np.eye(s)
        L = np.linalg.cholesky(S)
        got = sdp._lower_inverse(L)
        for k in range(K):
            ref = sla.solve_triangular(L[k], np.eye(s), lower=True)
            np.testing.assert_allclose(got[k], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
            if s >= sdp.ROW_SUBSTITUTION_SIZE:        # substitution: exactly triangular
                assert np.all(np.triu(got[k], 1) == 0.0)


def test_step_length_when_the_binding_block_is_no_candidate():
    # The binding block (λ_min = 0.1 - 10) has neither the least diagonal entry (five blocks
    # with λ_min = -0.5 have -0.5) nor the least Gershgorin bound (five singular blocks have
    # -10): the Cholesky proof fails and every block's eigenvalues decide, α = 1 / 9.9.
    S = np.broadcast_to(np.eye(2), (11, 2, 2)).copy()
    dS = np.array([np.diag([-0.5, 1.0])] * 5 + [[[10.0, 20.0], [20.0, 40.0]]] * 5
                  + [[[0.1, 10.0], [10.0, 0.1]]])
    assert _max_step(S, np.eye(2), dS) == pytest.approx(1 / 9.9, rel=1e-14)
    dS[-1] = np.diag([2.0, 3.0])                       # now a candidate block binds: α = 2
    assert _max_step(S, np.eye(2), dS) == pytest.approx(2.0, rel=1e-14)


@pytest.mark.parametrize("density", [0.1, 1.0])
def test_schur_complement_in_kronecker_form_matches_its_definition(density):
    # A batch whose variables 2 … 2 + M·npx - 1 are the coordinates of M = 2 symmetric 3×3
    # matrices with coefficients Σ_t a_t[k, i] (A_t E_p B_tᵀ + B_t E_p A_tᵀ) over three terms
    # (one with A = B), among two other variables with random coefficients: the Schur
    # complement against einsum on the definition, with and without the Kronecker form.
    rng = np.random.default_rng(11)
    K, s, n, Mb = 9, 5, 3, 2
    E = sym_basis(n)
    npx = E.shape[0]
    mask = rng.random((3, K, s, n)) < (0.15 if density < 0.25 else 1.0)   # sparse: CSR path
    factors = tuple(rng.standard_normal((3, K, s, n)) * mask)
    terms = ((rng.standard_normal((K, Mb)), 0, 1), (rng.standard_normal((K, Mb)), 2, 1),
             (rng.standard_normal((K, Mb)), 1, 1))
    C = np.zeros((Mb, npx, K, s, s))
    for a, x, y in terms:
        P = np.einsum("kar,prc,kbc->pkab", factors[x], E, factors[y])
        C += np.einsum("ki,pkab->ipkab", a, P + np.swapaxes(P, -1, -2))
    rest = _sym(rng, 3, K, s, s) * (rng.random((3, K, s, s)) < density)
    rest = rest + np.swapaxes(rest, -1, -2)
    F = np.concatenate([rest[:2], C.reshape(Mb * npx, K, s, s), rest[2:]])
    F0 = np.broadcast_to(np.eye(s), (K, s, s)).copy()
    plain = BlockBatch(F0, F.reshape(len(F), -1))
    kron = BlockBatch(F0, F.reshape(len(F), -1), Congruence(2, E, factors, terms))
    S, Z = _spd(rng, K, s), _spd(rng, K, s)
    M = np.einsum("ikab,kbc,jkcd,kda->ij", F, np.linalg.inv(S), F, Z)
    assert (kron._sparse is not None) == (density < 0.25)
    for b in (plain, kron):
        got = _schur(b, S, Z)
        np.testing.assert_allclose(got, M, rtol=1e-11, atol=1e-11 * np.abs(M).max())
        assert np.array_equal(got, got.T)
