"""The structured LMI interior-point method against analytic optima and against Clarabel."""

import cvxpy as cp
import numpy as np
import pytest

from synth.solvers.lmi_core import cvx_problem
from synth.solvers.sdp import minimize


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
