"""Published example: rate-bounded LPV output feedback of Wu, Yang, Packard & Becker (1996).

"Induced L2-norm control for LPV systems with bounded parameter variation rates", Int. J.
Robust Nonlinear Control 6(9–10), set up as in LPVTools' "Synthesis for gridded LPV
systems" tutorial: 7 grid points on ρ ∈ [-π, π], |ρ̇| ≤ 5, X and Y on the basis
{1, cos ρ, sin ρ}, back-off factor 1.02.  LPVTools (lpvsyn, LMI Lab) reports γ = 0.9250.

The generalized plant, 8 states: G (4 states) is
    ẋ = [[0.75, 2, cos ρ, sin ρ], [0, 0.5, -sin ρ, cos ρ], [0, 0, -10, 0], [0, 0, 0, -10]] x
        + [0; 3; 0; 0] f + [0 0; 0 0; 10 0; 0 10] u,   v = [x1; x2],
with weights W_n = 10(s + 10)/(s + 1000) I2 on the measurement noise, W_r = 20/(s + 0.2) I2
on the reference, W_u = I2/280 on u, W_p = I2 and W_f = 1; inputs w = [d_f; d_r (2); d_n (2)],
errors z = [u/280; v - W_r d_r] and measurement y = v - W_r d_r + W_n d_n.

How close we come, and why: the grid infimum here is γ_opt ≈ 0.9105 and the backed-off
design γ = 1.02 γ_opt ≈ 0.9287, 0.4 % above LPVTools' 0.9250, which lies inside
[γ_opt, 1.02 γ_opt].  Exact agreement is not expected: lpvsyn's stage 1 runs LMI Lab's
mincx at its default 1 % relative accuracy, and its stage 2 returns whatever γ ≤ 1.02 × that
value maximizes its conditioning margin, not the bound itself.  What we can check exactly
is that the design holds: the certificate re-checks the closed loop (controller rebuilt at
every (ρ, ρ̇)) on a 13-point refined grid at both rate bounds, frozen-ρ closed loops are
stable with H∞ norm below γ, and γ_opt lies above the frozen-ρ LTI optimum and above the
same design for ρ̇ = 0 (both lower bounds).
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from synth.lpv import LPVProblem, tensor_grid
from synth.solvers.lpv_of import controller_at, lpv_output_feedback

LPVTOOLS_GAMMA = 0.9250


def plant(rho):
    r = rho[:, 0]
    P, c, s = len(r), np.cos(r), np.sin(r)
    A = np.zeros((P, 8, 8))
    A[:, 0, :4] = np.column_stack([np.full(P, 0.75), np.full(P, 2.0), c, s])
    A[:, 1, 1:4] = np.column_stack([np.full(P, 0.5), -s, c])
    A[:, 2, 2] = A[:, 3, 3] = -10.0
    A[:, 4, 4] = A[:, 5, 5] = -1000.0       # W_n: x' = -1000 x + d_n, output -9900 x + 10 d_n
    A[:, 6, 6] = A[:, 7, 7] = -0.2          # W_r: x' = -0.2 x + d_r, output 20 x
    B1 = np.zeros((8, 5))
    B1[1, 0] = 3.0
    B1[6, 1] = B1[7, 2] = 1.0
    B1[4, 3] = B1[5, 4] = 1.0
    B2 = np.zeros((8, 2))
    B2[2, 0] = B2[3, 1] = 10.0
    v_minus_r = np.zeros((2, 8))
    v_minus_r[0, 0] = v_minus_r[1, 1] = 1.0
    v_minus_r[0, 6] = v_minus_r[1, 7] = -20.0
    noise = np.zeros((2, 8))
    noise[0, 4] = noise[1, 5] = -9900.0
    return dict(A=A, B1=B1, B2=B2,
                C1=np.vstack([np.zeros((2, 8)), v_minus_r]), D11=np.zeros((4, 5)),
                D12=np.vstack([np.eye(2) / 280.0, np.zeros((2, 2))]),
                C2=v_minus_r + noise, D21=np.hstack([np.zeros((2, 3)), 10.0 * np.eye(2)]))


def trig_basis(rho):
    r = rho[:, 0]
    phi = np.column_stack([np.ones(len(r)), np.cos(r), np.sin(r)])
    grad = np.zeros((len(r), 3, 1))
    grad[:, 1, 0], grad[:, 2, 0] = -np.sin(r), np.cos(r)
    return phi, grad


def problem(rate=5.0):
    return LPVProblem(("rho",), tensor_grid([[-np.pi, np.pi]], 7), [[-rate, rate]], plant,
                      trig_basis)


@pytest.fixture(scope="module")
def design():
    return lpv_output_feedback(problem(), backoff=1.02)


def test_gamma_brackets_lpvtools(design):
    assert design.gamma_opt <= LPVTOOLS_GAMMA <= design.gamma * (1 + 1e-4)
    assert design.gamma == pytest.approx(1.02 * design.gamma_opt, rel=1e-5)
    assert design.gamma == pytest.approx(LPVTOOLS_GAMMA, rel=0.01)


def test_design_is_certified_on_refined_grid(design):
    cert = design.certificate
    assert cert.grid_points_checked == 13 and cert.rate_vertices_checked == 2
    assert cert.passed, cert
    assert cert.gamma_certified <= design.gamma
    assert cert.max_pole_real < 0


def test_frozen_closed_loops_off_grid(design):
    for r in (-2.9, -0.4, 1.3):                 # between the solve grid's points
        rho = np.array([[r]])
        p = {k: v[0] for k, v in design.problem.plant_at(rho, output_feedback=True).items()}
        K = controller_at(design, rho, np.zeros((1, 1)))
        AK, BK, CK, DK = K.AK[0], K.BK[0], K.CK[0], K.DK[0]
        Acl = np.block([[p["A"] + p["B2"] @ DK @ p["C2"], p["B2"] @ CK], [BK @ p["C2"], AK]])
        Bcl = np.vstack([p["B1"] + p["B2"] @ DK @ p["D21"], BK @ p["D21"]])
        Ccl = np.hstack([p["C1"] + p["D12"] @ DK @ p["C2"], p["D12"] @ CK])
        cl = control.ss(Acl, Bcl, Ccl, p["D11"] + p["D12"] @ DK @ p["D21"])
        assert np.max(cl.poles().real) < 0
        assert control.norm(cl, "inf") < design.gamma


def test_gamma_above_frozen_and_rate_free_bounds(design):
    # ρ enters G through a rotation, so every frozen plant has the same LTI optimum.
    p = {k: v[0] for k, v in design.problem.plant_at(np.zeros((1, 1)), True).items()}
    P = control.ss(p["A"], np.hstack([p["B1"], p["B2"]]), np.vstack([p["C1"], p["C2"]]),
                   np.block([[p["D11"], p["D12"]], [p["D21"], np.zeros((2, 2))]]))
    frozen = control.hinfsyn(P, 2, 2)[2]
    still = lpv_output_feedback(problem(rate=0.0), backoff=1.0, certify=False)
    assert frozen <= still.gamma_opt * (1 + 1e-3)
    assert still.gamma_opt < design.gamma_opt            # the rate terms cost performance
