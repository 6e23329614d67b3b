"""Gridded LPV output feedback, Eqs. (3.34)–(3.43), against independent references.

References: python-control's ``hinfsyn`` (SLICOT's Riccati-based synthesis) for LTI plants,
closed loops assembled here and measured by python-control's H∞ norm, Parrott's bound by
explicit null spaces, and the certificate's closed-loop re-check.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import null_space

from synth.errors import RankDeficientError
from synth.lpv import LPVProblem, tensor_grid
from runtime.lpv_formulas import parrott_dk
from synth.solvers.lpv_of import controller_at, lpv_output_feedback
from synth.verify.lpv import certify_output_feedback
from tests.unit.lpv_toy import lpv_problem as toy_problem


def constant_basis(pts):
    return np.ones((len(pts), 1)), np.zeros((len(pts), 1, pts.shape[1]))


def random_lti(seed, n=4, nw=3, nu=1, nz=3, ny=2):
    rng = np.random.default_rng(seed)
    return dict(A=rng.standard_normal((n, n)), B1=rng.standard_normal((n, nw)),
                B2=rng.standard_normal((n, nu)),
                C1=np.vstack([rng.standard_normal((nz - nu, n)), np.zeros((nu, n))]),
                C2=rng.standard_normal((ny, n)), D11=np.zeros((nz, nw)),
                D12=np.vstack([np.zeros((nz - nu, nu)), np.eye(nu)]),
                D21=np.hstack([np.zeros((ny, nw - ny)), np.eye(ny)]))


def lti_problem(p):
    return LPVProblem(("r",), tensor_grid([[0.0, 1.0]], 2), [[-1.0, 1.0]], lambda pts: p,
                      constant_basis)


def closed_loop(p, K):
    """lft(P, K) for D22 = 0, written out."""
    A, B1, B2, C1, C2 = p["A"], p["B1"], p["B2"], p["C1"], p["C2"]
    D11, D12, D21 = p["D11"], p["D12"], p["D21"]
    AK, BK, CK, DK = K
    Acl = np.block([[A + B2 @ DK @ C2, B2 @ CK], [BK @ C2, AK]])
    Bcl = np.vstack([B1 + B2 @ DK @ D21, BK @ D21])
    Ccl = np.hstack([C1 + D12 @ DK @ C2, D12 @ CK])
    return control.ss(Acl, Bcl, Ccl, D11 + D12 @ DK @ D21)


def hinfsyn_gamma(p):
    ny, nu = p["C2"].shape[0], p["B2"].shape[1]
    P = control.ss(p["A"], np.hstack([p["B1"], p["B2"]]), np.vstack([p["C1"], p["C2"]]),
                   np.block([[p["D11"], p["D12"]], [p["D21"], np.zeros((ny, nu))]]))
    return control.hinfsyn(P, ny, nu)[2]


# ----------------------------------------------------------------------------- LTI

@pytest.mark.parametrize("seed", [3, 5])
def test_constant_plant_matches_hinfsyn(seed):
    p = random_lti(seed)
    design = lpv_output_feedback(lti_problem(p))
    assert design.gamma_opt == pytest.approx(hinfsyn_gamma(p), rel=2e-4)
    cert = design.certificate
    assert cert.passed and cert.gamma_certified <= design.gamma and cert.max_pole_real < 0
    K = controller_at(design, np.zeros((1, 1)), np.zeros((1, 1)))
    cl = closed_loop(p, (K.AK[0], K.BK[0], K.CK[0], K.DK[0]))
    assert np.max(cl.poles().real) < 0
    assert control.norm(cl, "inf") <= design.gamma * (1 + 1e-6)


def test_constant_hat_variant_on_lti():
    p = random_lti(3)
    design = lpv_output_feedback(lti_problem(p), constant_hat=True)
    assert design.hat is not None and design.hat.A.shape == (4, 4)
    assert design.gamma_opt == pytest.approx(hinfsyn_gamma(p), rel=2e-4)
    assert design.certificate.passed


# ----------------------------------------------------------------------------- D_K

@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_parrott_dk_meets_the_bound(seed):
    rng = np.random.default_rng(seed)
    nz, nu, nw, ny = rng.integers(2, 5), 1, rng.integers(2, 5), 1
    D11 = rng.standard_normal((nz, nw))
    D12, D21 = rng.standard_normal((nz, nu)), rng.standard_normal((ny, nw))
    bound = max(np.linalg.norm(null_space(D12.T).T @ D11, 2),
                np.linalg.norm(D11 @ null_space(D21), 2))
    gamma = 1.01 * bound
    DK = parrott_dk(D11[None], D12[None], D21[None], gamma)[0]
    assert np.linalg.norm(D11 + D12 @ DK @ D21, 2) < gamma
    np.testing.assert_array_equal(parrott_dk(np.zeros((1, nz, nw)), D12[None], D21[None], 1.0), 0)


# ----------------------------------------------------------------------------- LPV

def lpv_problem(rate):
    return toy_problem(rate, output_feedback=True)


@pytest.fixture(scope="module")
def lpv_design():
    return lpv_output_feedback(lpv_problem(2.0))


def test_lpv_design_certified_on_refined_grid(lpv_design):
    cert = lpv_design.certificate
    assert cert.passed and cert.grid_points_checked == 9 and cert.rate_vertices_checked == 2
    assert cert.max_lmi_eig < 0 and cert.min_X_eig > 0 and cert.max_pole_real < 0
    assert lpv_design.gamma == pytest.approx(1.15 * lpv_design.gamma_opt, rel=1e-6)


def test_controller_depends_on_rate_only_through_AK(lpv_design):
    rho = np.array([[0.3], [0.3]])
    K = controller_at(lpv_design, rho, np.array([[-2.0], [2.0]]))
    assert np.max(np.abs(K.AK[0] - K.AK[1])) > 1e-6 * np.max(np.abs(K.AK))
    for M in (K.BK, K.CK, K.DK):
        np.testing.assert_allclose(M[0], M[1], rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="rho_dot"):
        controller_at(lpv_design, rho, np.zeros((1, 1)))


def test_frozen_closed_loop_matches_certificate(lpv_design):
    # At every frozen ρ the closed loop is stable and its H∞ norm is below γ: a necessary
    # consequence of the LPV certificate, checked here with python-control.
    prob = lpv_design.problem
    for r in (-0.8, -0.1, 0.45):
        rho = np.array([[r]])
        p = {k: v[0] for k, v in prob.plant_at(rho, output_feedback=True).items()}
        K = controller_at(lpv_design, rho, np.zeros((1, 1)))
        cl = closed_loop(p, (K.AK[0], K.BK[0], K.CK[0], K.DK[0]))
        assert np.max(cl.poles().real) < 0
        assert control.norm(cl, "inf") < lpv_design.gamma


def test_certificate_catches_perturbed_Y(lpv_design):
    bad = dataclasses.replace(lpv_design, Y=lpv_design.Y * np.array([1.0, -4.0])[:, None, None])
    assert not certify_output_feedback(bad).passed


def test_constant_hat_lpv_is_no_better_than_projected(lpv_design):
    hat = lpv_output_feedback(lpv_problem(2.0), constant_hat=True)
    assert hat.certificate.passed
    assert hat.gamma_opt >= lpv_design.gamma_opt * (1 - 1e-4)


def test_rank_deficient_D21():
    p = random_lti(3)
    with pytest.raises(RankDeficientError, match="D21"):
        lpv_output_feedback(lti_problem({**p, "D21": np.zeros_like(p["D21"])}))
