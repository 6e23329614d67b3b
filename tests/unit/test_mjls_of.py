"""Kind ``mjls_of`` (Sect. 6.5): the closed-loop tests of synth.solvers.mjls_ct against
independent references (Kronecker sums, the Hamiltonian H∞ norm, a cvxpy bounded-real LMI),
the controller formulas against the closed-loop Lyapunov matrix they come from, the runtime
law against the recursion, and the CLI on bad input (exit 2 naming row or mode) and on an
infeasible problem (exit 1)."""

from __future__ import annotations

from pathlib import Path

import cvxpy as cp
import h5py
import numpy as np
import pytest

import runtime
from runtime.artifact import read_artifact
from runtime.errors import MeasurementError
from runtime.laws.base import Measurement
from runtime.laws.markov import MarkovOutputFeedback
from synth.build import build
from synth.kinds import KINDS
from synth.lti import hinf_norm as lti_hinf_norm
from synth.solvers import mjls_ct as ct
from synth.solvers.mjls_of import closed_loop
from tests.unit.test_cli_errors import assert_empty, assert_one_line, cli, write

SPEC = (Path(__file__).resolve().parents[2] / "specs" / "mjls_of_two_mode.yaml").read_text()


def random_loop(rng, N, n, mw=1, p=1):
    """A mean-square-stable jump loop (each mode shifted to be Hurwitz with room)."""
    A = rng.standard_normal((N, n, n))
    A -= (np.max(np.linalg.eigvals(A).real, axis=1) + 1.0)[:, None, None] * np.eye(n)
    B = rng.standard_normal((N, n, mw))
    C = rng.standard_normal((N, p, n))
    Lam = rng.uniform(0.1, 1.0, (N, N))
    np.fill_diagonal(Lam, 0.0)
    np.fill_diagonal(Lam, -Lam.sum(axis=1))
    return A, B, C, Lam


def test_generator_matrix_is_the_kronecker_sum_and_its_abscissa_is_analytic():
    rng = np.random.default_rng(3)
    A, _, _, Lam = random_loop(rng, 3, 3)
    G = ct.generator_matrix(A, Lam)
    P = rng.standard_normal((3, 3, 3))
    want = (np.swapaxes(A, 1, 2) @ P + P @ A + np.einsum("ij,jab->iab", Lam, P)).reshape(-1)
    np.testing.assert_allclose(G @ P.reshape(-1), want, atol=1e-12)
    # N = 1: the eigenvalues of A'⊕A' are λ_a + λ_b, so the abscissa is 2 max Re λ(A).
    a1 = ct.ms_spectral_abscissa(A[:1], np.zeros((1, 1))).value
    assert abs(a1 - 2 * np.max(np.linalg.eigvals(A[0]).real)) <= 1e-12
    # Scalar modes: 𝓛 = diag(2a) + Λ, a 2×2 matrix with closed-form eigenvalues.
    a, l01, l10 = np.array([0.3, -2.0]), 0.7, 1.5
    M = np.array([[2 * a[0] - l01, l01], [l10, 2 * a[1] - l10]])
    tr, det = np.trace(M), np.linalg.det(M)
    want = 0.5 * (tr + np.sqrt(tr ** 2 - 4 * det))
    got = ct.ms_spectral_abscissa(a.reshape(2, 1, 1), np.array([[-l01, l01], [l10, -l10]]))
    assert abs(got.value - want) <= 1e-12


def test_bracketed_abscissa_encloses_the_dense_one(monkeypatch):
    rng = np.random.default_rng(4)
    A, _, _, Lam = random_loop(rng, 6, 4)
    dense = ct.ms_spectral_abscissa(A, Lam)
    monkeypatch.setattr(ct, "DENSE_LIMIT", 0)
    bracket = ct.ms_spectral_abscissa(A, Lam)
    assert dense.method == "dense" and bracket.method == "bracket"
    assert bracket.lower - 1e-12 <= dense.value <= bracket.value + 1e-12
    assert abs(dense.value - bracket.value) <= 1e-6 * abs(dense.value)


def test_one_mode_norm_equals_the_hamiltonian_method():
    rng = np.random.default_rng(5)
    for _ in range(3):
        A, B, C, _ = random_loop(rng, 1, 3, mw=2, p=2)
        want = lti_hinf_norm(A[0], B[0], C[0], np.zeros((2, 2)), rtol=1e-9)
        got = ct.hinf_norm(A, B, C, np.zeros((1, 1)), 10 * want, rtol=1e-8)
        assert abs(got - want) <= 2e-8 * want


def lmi_norm(A, B, C, Lam) -> float:
    """min γ s.t. the closed loop's coupled bounded-real LMI holds, with cvxpy/Clarabel."""
    N, n, mw = A.shape[0], A.shape[1], B.shape[2]
    P = [cp.Variable((n, n), symmetric=True) for _ in range(N)]
    g = cp.Variable()
    cons = []
    for i in range(N):
        top = A[i].T @ P[i] + P[i] @ A[i] + sum(Lam[i, j] * P[j] for j in range(N)) + C[i].T @ C[i]
        M = cp.bmat([[top, P[i] @ B[i]], [B[i].T @ P[i], -g * np.eye(mw)]])
        cons += [0.5 * (M + M.T) << 0, P[i] >> 0]
    cp.Problem(cp.Minimize(g), cons).solve(solver=cp.CLARABEL)
    return float(np.sqrt(g.value))


def test_two_mode_norm_equals_an_independent_lmi():
    rng = np.random.default_rng(6)
    A, B, C, Lam = random_loop(rng, 2, 2)
    want = lmi_norm(A, B, C, Lam)
    got = ct.hinf_norm(A, B, C, Lam, 10 * want, rtol=1e-8)
    assert abs(got - want) <= 1e-5 * want
    sol = ct.bounded_real_riccati(A, B, C, Lam, 1.01 * got)
    assert sol.holds and sol.residual < 1e-10
    assert not ct.bounded_real_riccati(A, B, C, Lam, 0.99 * got).holds


@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    folder = tmp_path_factory.mktemp("of")
    spec = folder / "mjls_of_two_mode.yaml"
    spec.write_text(SPEC)
    return Path(build(spec, folder / "out").artifact)


def test_closed_loop_lyapunov_matrix_of_the_formulas_certifies_gamma(artifact):
    """The controller formulas make P_i = [[X, Y⁻¹−X], [Y⁻¹−X, X−Y⁻¹]] satisfy the closed
    loop's bounded-real inequality at the design γ: checked here on the dense closed loop."""
    problem, sol = KINDS["mjls_of"].load(read_artifact(artifact))
    d, m = sol.design, problem.model
    cl = closed_loop(m, d.Ac, d.Bc, d.Cc)
    Yi = np.linalg.inv(d.Y)
    P = np.block([[d.X, Yi - d.X], [Yi - d.X, d.X - Yi]])
    assert np.min(np.linalg.eigvalsh(P)) > 0
    coupled = np.einsum("ij,jab->iab", m.Lambda, P)
    for i in range(m.N):
        top = cl.A[i].T @ P[i] + P[i] @ cl.A[i] + coupled[i] + cl.C[i].T @ cl.C[i]
        M = np.block([[top, P[i] @ cl.B[i]], [cl.B[i].T @ P[i], -d.gamma ** 2 * np.eye(2)]])
        assert np.max(np.linalg.eigvalsh(0.5 * (M + M.T))) < 0
    # and the achieved norm from the independent LMI is below the γ built for
    assert lmi_norm(cl.A, cl.B, cl.C, m.Lambda) <= d.gamma * (1 + 1e-6)


def test_law_runs_the_zoh_recursion_and_keeps_its_state_across_modes(artifact):
    law = runtime.load(artifact)
    assert isinstance(law, MarkovOutputFeedback)
    _, sol = KINDS["mjls_of"].load(read_artifact(artifact))
    Ad, Bd, Cd = sol.Ad, sol.Bd, sol.Cd
    v = np.zeros(2)
    rng = np.random.default_rng(7)
    for k, mode in enumerate([0, 0, 1, 1, 0]):
        y = rng.standard_normal(1)
        u = law.step(0.01 * k, Measurement(y, y, y, y, y, mode=mode)).u
        np.testing.assert_allclose(u, Cd[mode] @ v, atol=1e-14)
        v = Ad[mode] @ v + Bd[mode] @ y
    np.testing.assert_allclose(law.state, v, atol=1e-14)
    for bad in (None, 2, 1.0):
        with pytest.raises(MeasurementError, match="mode"):
            law.step(1.0, Measurement(y, y, y, y, y, mode=bad))
    np.testing.assert_allclose(law.state, v, atol=0)


BAD = {
    "rate-row-sum": (SPEC.replace("[0.2, -0.2]", "[0.2, -0.3]"), "model.Lambda.1",
                     "Lambda row 1 sums to -0.1"),
    "negative-rate": (SPEC.replace("[-0.5, 0.5]", "[0.5, -0.5]"), "model.Lambda.0.1",
                      "negative off-diagonal rate"),
    "rate-size": (SPEC.replace("    - [-0.5, 0.5]\n    - [0.2, -0.2]", "    - [0.0]"),
                  "model.Lambda", "has shape 1x1"),
    "mode-count": (SPEC.replace("  C2:\n    - [[1.0, 0.0]]\n    - [[1.0, 0.0]]",
                                "  C2:\n    - [[1.0, 0.0]]"), "model.C2", "expected 2 matrices, got 1"),
    "mode-size": (SPEC.replace("    - [[0.0], [0.4]]", "    - [[0.0], [0.4], [1.0]]"), "model.B.1",
                  "B[1]: has shape 3x1"),
    "probability-matrix-instead": (SPEC.replace("  Lambda:", "  P:"), "model.Lambda",
                                   "missing required key 'Lambda'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_model_exits_2_naming_the_row_or_mode(capsys, tmp_path, case):
    text, key, words = BAD[case]
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = cli(capsys, "build", write(tmp_path, text), "-o", out)
    assert code == 2, err
    assert_one_line(err, words, f"'{key}'")
    assert_empty(out)


def test_unstabilizable_mode_exits_1(capsys, tmp_path):
    # the degraded mode loses its actuator (B_1 = 0) and is never repaired: no controller
    text = SPEC.replace("    - [[0.0], [0.4]]", "    - [[0.0], [0.0]]").replace("[0.2, -0.2]", "[0.0, 0.0]")
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = cli(capsys, "build", write(tmp_path, text), "-o", out)
    assert code == 1, err
    assert_one_line(err, "MJLS output feedback LMIs", "no solution")
    assert_empty(out)


def _gamma_opt(artifact):
    with h5py.File(artifact, "r") as f:
        return float(f["solution"].attrs["gamma_opt"])


def test_fixed_gamma_designs_at_that_level_and_the_loop_meets_it(tmp_path, artifact):
    gamma = 1.5 * _gamma_opt(artifact)
    spec = write(tmp_path, SPEC + f"gamma: {gamma!r}\n")
    result = build(spec, tmp_path / "out")
    assert result.passed, result.failed_checks
    problem, sol = KINDS["mjls_of"].load(read_artifact(result.artifact))
    assert sol.design.gamma == pytest.approx(gamma, rel=1e-12)
    # the closed loop's H-infinity norm, computed here from the stored controller by the
    # bounded-real Riccati (independent of the LMIs), is below the imposed level and not
    # below the LMIs' optimum
    cl = closed_loop(problem.model, sol.design.Ac, sol.design.Bc, sol.design.Cc)
    achieved = ct.hinf_norm(cl.A, cl.B, cl.C, problem.model.Lambda, gamma, 1e-6)
    assert _gamma_opt(artifact) * (1 - 1e-3) <= achieved <= gamma


def test_fixed_gamma_below_the_optimum_exits_1_saying_so(capsys, tmp_path, artifact):
    gamma = 0.9 * _gamma_opt(artifact)
    out = tmp_path / "out"
    out.mkdir()
    code, _, err = cli(capsys, "build", write(tmp_path, SPEC + f"gamma: {gamma!r}\n"), "-o", out)
    assert code == 1, err
    assert_one_line(err, f"infeasible at gamma = {gamma:g}", "smallest level")
    assert_empty(out)
