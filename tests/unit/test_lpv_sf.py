"""Gridded LPV state feedback, Eqs. (3.29)–(3.33), against independent references.

References: a Riccati bisection for the LTI state-feedback H∞ optimum (scipy's
solve_continuous_are on the indefinite game Riccati equation), hand evaluation of the law's
gain, and the certificate's own closed-loop recomputation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from runtime.lpv_formulas import sf_gain
from synth.errors import InfeasibleError, RankDeficientError
from synth.lpv import LPVProblem, check_plant, rate_vertices, refined_grid, tensor_grid
from synth.solvers.lpv_sf import gain_at, lpv_state_feedback
from synth.verify.lpv import certify_state_feedback
from tests.unit.lpv_toy import lpv_problem as toy_problem


def constant_basis(pts):
    return np.ones((len(pts), 1)), np.zeros((len(pts), 1, pts.shape[1]))


def lti_problem(A, B1, B2, C1, D12):
    plant = lambda pts: dict(A=A, B1=B1, B2=B2, C1=C1, D12=D12)  # noqa: E731
    return LPVProblem(("r",), tensor_grid([[0.0, 1.0]], 2), [[-1.0, 1.0]], plant, constant_basis)


def riccati_gamma(A, B1, B2, C1, D12, lo=1e-3, hi=1e4, iters=70):
    """Infimum of γ with a stabilizing P ≥ 0 of the state-feedback H∞ Riccati equation."""
    n, nw = B1.shape

    def ok(g):
        B = np.hstack([B1, B2])
        R = sla.block_diag(-g ** 2 * np.eye(nw), D12.T @ D12)
        S = np.hstack([np.zeros((n, nw)), C1.T @ D12])
        try:
            P = sla.solve_continuous_are(A, B, C1.T @ C1, R, s=S)
        except (np.linalg.LinAlgError, ValueError):
            return False
        return np.min(np.linalg.eigvalsh(0.5 * (P + P.T))) > -1e-9

    for _ in range(iters):
        mid = np.sqrt(lo * hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def random_plant(seed, n=4, nw=2, nu=2, nq=3, cross=False):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B1, B2 = rng.standard_normal((n, nw)), rng.standard_normal((n, nu))
    C1 = np.vstack([rng.standard_normal((nq, n)),
                    rng.standard_normal((nu, n)) if cross else np.zeros((nu, n))])
    D12 = np.vstack([np.zeros((nq, nu)), np.diag(1.0 + rng.random(nu))])
    return A, B1, B2, C1, D12


# ----------------------------------------------------------------------------- data types

def test_tensor_grid_order_and_refinement():
    g = tensor_grid([[0, 1], [-2, 2]], [2, 3])
    assert g.shape == (6, 2)
    np.testing.assert_array_equal(g[:3, 0], 0.0)          # first parameter varies slowest
    np.testing.assert_array_equal(g[:3, 1], [-2, 0, 2])
    fine = refined_grid(g)
    assert fine.shape == (3 * 5, 2)
    have = {tuple(p) for p in fine}
    assert {tuple(p) for p in g} <= have
    assert (0.5, -1.0) in have and (0.5, 1.0) in have     # midpoints of the solve grid
    odd = refined_grid(g, factor=3)
    assert (0.5, -1.0) in {tuple(p) for p in odd}


def test_rate_vertices_skip_inactive_parameters():
    v = rate_vertices(np.array([[-1, 2], [-np.inf, np.inf]]), np.array([True, False]))
    np.testing.assert_array_equal(v, [[-1, 0], [2, 0]])
    with pytest.raises(ValueError, match="infinite rate bounds"):
        rate_vertices(np.array([[-np.inf, 1.0]]), np.array([True]))


def test_checker_names_matrix_and_shapes():
    good = dict(A=np.eye(2), B1=np.ones((2, 1)), B2=np.ones((2, 1)), C1=np.ones((1, 2)))
    out = check_plant(good, 3, output_feedback=False)
    assert out["A"].shape == (3, 2, 2) and out["D12"].shape == (3, 1, 1)
    with pytest.raises(ValueError, match=r"B2 has shape \(3, 1\), expected \(2, 1\)"):
        check_plant({**good, "B2": np.ones((3, 1))}, 3, output_feedback=False)
    with pytest.raises(ValueError, match="C2, D21"):
        check_plant(good, 3, output_feedback=True)
    with pytest.raises(ValueError, match="rate_bounds"):
        LPVProblem(("a",), [[0.0]], [[1.0, -1.0]], lambda p: good, constant_basis)


# ----------------------------------------------------------------------------- LTI optimum

@pytest.mark.parametrize("seed, cross", [(1, False), (2, True)])
def test_constant_plant_matches_riccati_optimum(seed, cross):
    data = random_plant(seed, cross=cross)
    design = lpv_state_feedback(lti_problem(*data))
    ref = riccati_gamma(*data)
    assert design.gamma_opt == pytest.approx(ref, rel=2e-5)
    assert design.gamma == pytest.approx(1.15 * design.gamma_opt, rel=1e-6)
    assert design.certificate.passed
    assert design.certificate.gamma_certified <= design.gamma


def test_backoff_conditions_the_gain():
    data = random_plant(1)
    tight = lpv_state_feedback(lti_problem(*data), backoff=1.0)
    loose = lpv_state_feedback(lti_problem(*data), backoff=1.15)
    assert loose.certificate.max_gain_norm < 0.01 * tight.certificate.max_gain_norm
    assert loose.certificate.max_cond_X < tight.certificate.max_cond_X


# ----------------------------------------------------------------------------- the law

def test_gain_formula_by_hand():
    # Book form (3.29): z = [C1 x; C2 x + u], law u = -(B2ᵀX⁻¹ + C2) x.
    X = np.array([[2.0, 0.5], [0.5, 1.0]])
    B2 = np.array([[0.0], [1.0]])
    C1b, C2b = np.array([[1.0, 0.0]]), np.array([[0.3, -0.2]])
    Xinv = np.array([[1.0, -0.5], [-0.5, 2.0]]) / 1.75
    hand = -(B2.T @ Xinv + C2b)
    F = sf_gain(B2[None], X[None], np.vstack([C1b, C2b])[None], np.array([[[0.0], [1.0]]]))
    np.testing.assert_allclose(F[0], hand, rtol=1e-14)
    # General D12: F = -(D12ᵀD12)⁻¹(B2ᵀX⁻¹ + D12ᵀC1), and the scaled evaluation agrees.
    D12 = np.array([[[0.0], [2.0]]])
    C1 = np.vstack([C1b, C2b])[None]
    F2 = sf_gain(B2[None], X[None], C1, D12, state_scaling=np.array([4.0, 0.25]))
    np.testing.assert_allclose(F2[0], -(B2.T @ Xinv + 2.0 * C2b) / 4.0, rtol=1e-13)


# ----------------------------------------------------------------------------- LPV

def lpv_problem(rate):
    return toy_problem(rate, output_feedback=False)


def test_rate_bounds_matter():
    slow = lpv_state_feedback(lpv_problem(0.0), backoff=1.0, certify=False)
    fast = lpv_state_feedback(lpv_problem(20.0), backoff=1.0, certify=False)
    assert fast.gamma_opt > 1.1 * slow.gamma_opt             # about 2.34 against 1.97


def test_certificate_catches_perturbed_X():
    design = lpv_state_feedback(lpv_problem(2.0))
    cert = design.certificate
    assert cert.passed and cert.max_lmi_eig < 0 and cert.min_X_eig > 0
    assert cert.grid_points_checked == 9 and cert.rate_vertices_checked == 2
    # Scaling the ρ-dependent coefficient breaks the LMIs between and at grid points.
    bad = dataclasses.replace(design, X=design.X * np.array([1.0, 6.0])[:, None, None])
    flagged = certify_state_feedback(bad)
    assert not flagged.passed
    assert flagged.max_lmi_eig > 0 or flagged.min_X_eig <= 0


def test_gain_method_uses_the_problem_callables():
    design = lpv_state_feedback(lpv_problem(2.0), certify=False)
    rho = np.array([[0.3]])
    p = design.problem.plant_at(rho, output_feedback=False)
    X = design.X[0] + 0.3 * design.X[1]
    hand = -np.linalg.solve(p["D12"][0].T @ p["D12"][0],
                            p["B2"][0].T @ np.linalg.inv(X) + p["D12"][0].T @ p["C1"][0])
    np.testing.assert_allclose(gain_at(design, rho)[0], hand, rtol=1e-9)


# ----------------------------------------------------------------------------- errors

def test_unstabilizable_plant_is_infeasible():
    A = np.array([[1.0, 0.0], [0.0, -1.0]])
    B2 = np.array([[0.0], [1.0]])                          # the unstable mode is unreachable
    C1 = np.array([[1.0, 0.0], [0.0, 0.0]])
    D12 = np.array([[0.0], [1.0]])
    with pytest.raises(InfeasibleError, match="(?i)stabilizable.*try"):
        lpv_state_feedback(lti_problem(A, np.eye(2), B2, C1, D12))


def test_rank_deficient_D12():
    A, B1, B2, C1, _ = random_plant(0)
    with pytest.raises(RankDeficientError, match="D12"):
        lpv_state_feedback(lti_problem(A, B1, B2, C1, np.zeros((5, 2))))
