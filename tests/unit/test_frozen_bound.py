"""The frozen-point LTI bound on a gridded LPV output-feedback γ (synth.verify.frozen_bound).

References: the double integrator's H∞ optimum in closed form, python-control's ``hinfsyn``
(SLICOT), and the gridded LMI optimum the bound must not exceed.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import runtime
from synth.build import build
from synth.show import describe
from synth.solvers.lpv_of import lpv_output_feedback
from synth.verify.frozen_bound import frozen_gamma_bound
from tests.unit.kind_spec_helpers import dump, read
from tests.unit.test_lpv_of import hinfsyn_gamma, lpv_problem

# q̈ = u + δ - sin²(th) q, y = r - q, z = [r - q; u]: at th = 0 the double integrator with
# w = [δ; r], the one-joint form of (3.34) at ρ = 0.
DOUBLE_INTEGRATOR = {
    "kind": "lpv_of", "name": "double_integrator_of",
    "scheduling": [{"name": "th", "unit": "rad", "grid": [-0.5, 0.0, 0.5], "rate": [-1, 1]}],
    "plant": {"A": [[0, 1], ["-sin(th)**2", 0]], "B1": [[0, 0], [1, 0]], "B2": [[0], [1]],
              "C1": [[-1, 0], [0, 0]], "C2": [[-1, 0]], "D11": [[0, 1], [0, 0]],
              "D12": [[0], [1]], "D21": [[0, 1]]},
    "basis": ["1"],
}
RTOL = 1e-4


def test_double_integrator_closed_form():
    """With e = r - q and u = K e, T_zw = [S; KS] [-P, 1] for P = 1/s²: the normalized
    coprime-factor problem, γ_opt = √(1 + λ_max(X Z)) with X, Z the control and filter
    Riccati solutions (Glover & McFarlane 1989); here X = Z = [[√2, 1], [1, √2]], so
    γ_opt = √(4 + 2√2) = 1/sin(π/8)."""
    A, B, C = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
    X = sla.solve_continuous_are(A, B, C.T @ C, np.eye(1))
    Z = sla.solve_continuous_are(A.T, C.T, B @ B.T, np.eye(1))
    assert np.allclose(X, [[np.sqrt(2), 1], [1, np.sqrt(2)]]) and np.allclose(Z, X)
    exact = 1.0 / np.sin(np.pi / 8)
    assert np.sqrt(1 + np.max(np.linalg.eigvals(X @ Z).real)) == pytest.approx(exact, rel=1e-12)
    bound = frozen_gamma_bound(read(DOUBLE_INTEGRATOR).lpv, points=[[0.0]], rtol=RTOL)
    assert exact <= bound.gamma <= exact * (1 + RTOL)
    assert bound.point.tolist() == [0.0] and not bound.skipped and bound.rate_box_has_zero


@pytest.fixture(scope="module")
def toy():
    problem = lpv_problem(2.0)
    return problem, lpv_output_feedback(problem), frozen_gamma_bound(problem, rtol=RTOL)


def test_bound_is_below_the_lpv_optimum(toy):
    problem, design, bound = toy
    assert bound.rate_box_has_zero and not bound.skipped
    assert bound.gamma == np.max(bound.gammas) and bound.gammas.shape == (len(problem.grid),)
    assert bound.point.tolist() == problem.grid[np.argmax(bound.gammas)].tolist()
    assert bound.gamma <= design.gamma_opt * (1 + 1e-6)


def test_bound_matches_slicot_at_the_worst_point(toy):
    problem, _, bound = toy
    p = {k: v[0] for k, v in problem.plant_at(bound.point[None], output_feedback=True).items()}
    assert bound.gamma == pytest.approx(hinfsyn_gamma(p), rel=1e-3)


def test_rate_box_without_zero_is_reported():
    data = dict(DOUBLE_INTEGRATOR, basis=["1", "th"],
                scheduling=[dict(DOUBLE_INTEGRATOR["scheduling"][0], rate=[0.5, 1.0])])
    assert not frozen_gamma_bound(read(data).lpv).rate_box_has_zero


def test_bound_is_stored_shown_and_summarized(tmp_path):
    spec = tmp_path / "double_integrator_of.yaml"
    spec.write_text(dump(DOUBLE_INTEGRATOR))
    report = build(spec, tmp_path / "out")
    assert "frozen-point LTI bound 2.613" in report.result and "rho = [0.0]" in report.result
    artifact = runtime.read_artifact(report.artifact)
    cert = artifact.root.get("certificate")
    assert cert.attrs["passed"] and "check_gamma_frozen_bound" not in cert.attrs
    assert cert.attrs["gamma_frozen_bound"] == pytest.approx(1 / np.sin(np.pi / 8), rel=RTOL)
    assert cert.items["frozen_bound_point"].tolist() == [0.0]
    assert cert.attrs["gamma_frozen_bound"] <= artifact.root.get("solution").attrs["gamma_opt"]
    text = describe(artifact)
    assert "gamma_frozen_bound" in text and "frozen_bound_point" in text
