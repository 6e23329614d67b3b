"""Markov-jump kinds (Sect. 6.4): the numerical core against independent references, the
runtime law, and the CLI on bad input (exit 2 naming the mode or row) and on problems
without a mean-square-stabilizing solution (exit 1)."""

from __future__ import annotations

import numpy as np
import pytest

import runtime
from runtime.errors import MeasurementError
from runtime.laws.base import Measurement
from runtime.laws.markov import MarkovStateFeedback
from synth.solvers import mjls as core
from tests.unit.test_cli_errors import assert_empty, assert_one_line, cli, write

#: A small two-mode H2 problem (mode 0 open-loop unstable), the kinds' smallest spec.
H2_SPEC = """\
kind: mjls_h2
name: small_mjls_h2
model:
  A: [[[1.1, 0.3], [0.0, 0.9]], [[0.8, -0.4], [0.5, 1.2]]]
  B: [[[0.0], [1.0]], [[0.0], [0.4]]]
  Q: [1.0, 1.0]
  R: [[[1.0]], [[2.0]]]
  P: [[0.95, 0.05], [0.2, 0.8]]
"""
DISTURBANCE = "  W: [[[0.2], [0.1]], [[0.2], [0.1]]]\n"
HINF_SPEC = (H2_SPEC.replace("mjls_h2", "mjls_hinf").replace("  Q:", DISTURBANCE + "  Q:")
             + "gamma: {min: 0.0, max: 100.0, rtol: 1.0e-2}\n")
MIXED_SPEC = (H2_SPEC.replace("mjls_h2", "mjls_mixed").replace("  Q:", DISTURBANCE + "  Q:")
              .replace("  P: [[0.95, 0.05], [0.2, 0.8]]\n",
                       "  P_vertices:\n    - [[0.95, 0.05], [0.2, 0.8]]\n    - [[0.9, 0.1], [0.3, 0.7]]\n")
              + "gamma: 3.0\n")


def kron_operator(A, P) -> np.ndarray:
    """ℒ_i(X) = A_iᵀ Σ_j p_ij X_j A_i written out block by block with np.kron (row-major vec)."""
    N, n = A.shape[0], A.shape[1]
    out = np.zeros((N * n * n, N * n * n))
    for i in range(N):
        for j in range(N):
            out[i * n * n:(i + 1) * n * n, j * n * n:(j + 1) * n * n] = P[i, j] * np.kron(A[i].T, A[i].T)
    return out


def random_model(rng, N, n, m, support=3):
    A = rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = rng.standard_normal((N, n, m))
    P = np.zeros((N, N))
    for i in range(N):
        cols = rng.choice(N, size=min(support, N), replace=False)
        P[i, cols] = rng.uniform(0.1, 1.0, cols.size)
    return A, B, P / P.sum(axis=1, keepdims=True)


def test_second_moment_matrix_is_the_kron_operator():
    rng = np.random.default_rng(1)
    A, _, P = random_model(rng, 4, 3, 1)
    np.testing.assert_allclose(core.second_moment_matrix(A, P), kron_operator(A, P), atol=1e-15)
    X = rng.standard_normal((4, 3, 3))
    got = core.second_moment_matrix(A, P) @ X.reshape(-1)
    want = np.swapaxes(A, 1, 2) @ core.expectation(P, X) @ A
    np.testing.assert_allclose(got, want.reshape(-1), atol=1e-12)


def test_arpack_radius_equals_dense_eigenvalues(monkeypatch):
    rng = np.random.default_rng(2)
    A, _, P = random_model(rng, 12, 4, 1)
    dense = np.max(np.abs(np.linalg.eigvals(kron_operator(A, P))))
    assert core.ms_spectral_radius(A, P).method == "dense"
    assert abs(core.ms_spectral_radius(A, P).value - dense) <= 1e-12 * dense
    monkeypatch.setattr(core, "DENSE_LIMIT", 0)
    got = core.ms_spectral_radius(A, P)
    assert got.method == "arpack" and abs(got.value - dense) <= 1e-9 * dense


def test_mean_square_radius_of_a_switching_system_of_stable_modes():
    # Each mode is Schur stable, the switching loop is not (r_σ from the kron operator 1.44).
    A = 0.8 * np.array([[[0.0, 2.0], [0.0, 0.5]], [[0.5, 0.0], [2.0, 0.0]]])
    P = np.full((2, 2), 0.5)
    r = core.ms_spectral_radius(A, P).value
    assert r == pytest.approx(np.max(np.abs(np.linalg.eigvals(kron_operator(A, P)))), rel=1e-12)
    assert r > 1


def book_hinf_gain(A, B, W, E, gamma):
    """The H∞ law of Sect. 6.4.2 (R = I, L = 0) for one mode with E = E_i(X), with the sign of
    its second factor B'(I + EW(I − W'EW/γ²)⁻¹W'/γ²)EA as the saddle point of condition 2
    gives it: the book prints a minus there, which contradicts its own condition 2."""
    r = W.shape[1]
    inner = np.linalg.inv(np.eye(r) - W.T @ E @ W / gamma ** 2)
    first = np.eye(B.shape[1]) + B.T @ E @ B + B.T @ E @ W @ inner @ W.T @ E @ B / gamma ** 2
    second = B.T @ (np.eye(A.shape[0]) + E @ W @ inner @ W.T / gamma ** 2) @ E @ A
    return -np.linalg.solve(first, second)


def test_hinf_gain_and_worst_case_disturbance_are_the_books_formulas():
    rng = np.random.default_rng(3)
    A, B, P = random_model(rng, 3, 3, 2)
    W = 0.3 * rng.standard_normal((3, 3, 1))
    Q, R = np.tile(np.eye(3), (3, 1, 1)), np.tile(np.eye(2), (3, 1, 1))
    found = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=100.0, rtol=1e-3)
    gamma = 1.2 * found.gamma
    sol = core.hinf_riccati(A, B, W, Q, R, P, gamma)
    assert sol.converged
    E = core.expectation(P, sol.X)
    for i in range(3):
        F_book = book_hinf_gain(A[i], B[i], W[i], E[i], gamma)
        np.testing.assert_allclose(sol.F[i], F_book, rtol=1e-10, atol=1e-12)
        # G_i of condition 3, scaled by 1/γ as the book writes W_i G_i / γ
        Acl = A[i] + B[i] @ F_book
        G = np.linalg.solve(np.eye(1) - W[i].T @ E[i] @ W[i] / gamma ** 2,
                            W[i].T @ E[i] @ Acl / gamma ** 2)
        np.testing.assert_allclose(sol.K_w[i], G, rtol=1e-10, atol=1e-12)


def test_hinf_iteration_refuses_a_gamma_below_the_optimum():
    rng = np.random.default_rng(4)
    A, B, P = random_model(rng, 3, 3, 1)
    W = rng.standard_normal((3, 3, 1))
    Q, R = np.tile(np.eye(3), (3, 1, 1)), np.tile(np.eye(1), (3, 1, 1))
    found = core.hinf_design(A, B, W, Q, R, P, gmin=0.0, gmax=1e3, rtol=1e-4)
    assert found.conditions.hold
    low = core.hinf_riccati(A, B, W, Q, R, P, 0.98 * found.gamma)
    ok = low.converged and core.hinf_conditions(A, B, W, Q, R, np.zeros((3, 3, 1)),
                                                P, 0.98 * found.gamma, low.X, low.F, low.K_w).hold
    assert not ok


# ---------------------------------------------------------------------------- runtime law

def test_law_applies_the_gain_of_the_measured_mode_and_refuses_bad_modes():
    F = np.arange(2 * 1 * 3, dtype=float).reshape(2, 1, 3)
    law = MarkovStateFeedback(F, 0.05)
    x = np.array([1.0, -2.0, 0.5])
    m = Measurement(x, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), mode=1)
    np.testing.assert_array_equal(law.step(0.0, m).u, F[1] @ x)
    for mode, words in ((2, "outside the 2 Markov states"), (-1, "outside"), (None, "mode is missing"),
                        (True, "expected an integer"), (1.0, "expected an integer")):
        bad = Measurement(x, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), mode=mode)
        with pytest.raises(MeasurementError, match=words):
            law.step(0.0, bad)


# ---------------------------------------------------------------------------- CLI

def _build(capsys, tmp_path, out, text):
    return cli(capsys, "build", write(tmp_path, text), "-o", out)


@pytest.fixture
def out(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    return folder


def test_h2_spec_builds_verifies_and_runs(capsys, tmp_path, out):
    code, stdout, _ = _build(capsys, tmp_path, out, H2_SPEC)
    assert code == 0 and "certificate passed" in stdout
    path = out / "small_mjls_h2.h5"
    assert cli(capsys, "verify", path)[0] == 0
    law = runtime.load(path)
    x = np.array([0.3, -0.1])
    u = law.step(0.0, Measurement(x, x, x, x, x, mode=0)).u
    F = core.h2_riccati(*_h2_arrays()).F
    np.testing.assert_allclose(u, F[0] @ x, rtol=1e-12)


def _h2_arrays():
    A = np.array([[[1.1, 0.3], [0.0, 0.9]], [[0.8, -0.4], [0.5, 1.2]]])
    B = np.array([[[0.0], [1.0]], [[0.0], [0.4]]])
    Q, R = np.tile(np.eye(2), (2, 1, 1)), np.array([[[1.0]], [[2.0]]])
    return A, B, Q, R, np.array([[0.95, 0.05], [0.2, 0.8]])


BAD = {
    "row-sum": (H2_SPEC.replace("[0.2, 0.8]]", "[0.2, 0.7]]"), "model.P.1", "P row 1 sums to 0.9"),
    "negative": (H2_SPEC.replace("[[0.95, 0.05]", "[[1.05, -0.05]"), "model.P.0.1", "is negative"),
    "P-size": (H2_SPEC.replace("P: [[0.95, 0.05], [0.2, 0.8]]", "P: [[1.0]]"), "model.P", "has shape 1x1"),
    "mode-count": (H2_SPEC.replace("R: [[[1.0]], [[2.0]]]", "R: [[[1.0]]]"), "model.R",
                   "expected 2 matrices, got 1"),
    "mode-size": (H2_SPEC.replace("[[0.0], [0.4]]]", "[[0.0], [0.4], [1.0]]]"), "model.B.1", "B[1]: has shape 3x1"),
    "R-not-pd": (H2_SPEC.replace("[[2.0]]]", "[[-2.0]]]"), "model.R.1", "R[1] is not positive definite"),
    "Q-asym": (H2_SPEC.replace("Q: [1.0, 1.0]", "Q: [1.0, [[1.0, 0.5], [0.0, 1.0]]]"), "model.Q.1",
               "Q[1] is not symmetric"),
    "rate-unknown-key": (H2_SPEC.replace("  P:", "  Lambda: [[0.0]]\n  P:"), "model.Lambda", "unknown key"),
    "polytope-in-h2": (H2_SPEC.replace("  P:", "  P_vertices: [[[1.0]]]\n  P:"), "model.P_vertices",
                       "unknown key"),
    "D-singular": (H2_SPEC.replace("  Q: [1.0, 1.0]\n  R: [[[1.0]], [[2.0]]]\n",
                                   "  C: [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]]\n"
                                   "  D: [[[0.0], [1.0]], [[0.0], [0.0]]]\n"), "model.D.1",
                   "D[1] makes D'D not positive definite"),
    "C-and-Q": (H2_SPEC.replace("  Q: [1.0, 1.0]\n", "  Q: [1.0, 1.0]\n  C: [[[1.0, 0.0]], [[1.0, 0.0]]]\n"),
                "model.Q", "not both"),
    "mixed-vertex-row": (MIXED_SPEC.replace("[0.3, 0.7]]", "[0.3, 0.6]]"), "model.P_vertices.1.1",
                         "row 1 sums to 0.9"),
    "riccati-method": (HINF_SPEC + "synthesis: {riccati_method: newton}\n",
                       "synthesis.riccati_method", "'newton' is not a valid choice"),
    "riccati-method-type": (HINF_SPEC + "synthesis: {riccati_method: 1}\n",
                            "synthesis.riccati_method", "expected a string"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_model_exits_2_naming_the_mode_or_row(capsys, tmp_path, out, case):
    text, key, words = BAD[case]
    code, stdout, err = _build(capsys, tmp_path, out, text)
    assert code == 2, err
    assert_one_line(err, words, f"'{key}'")
    assert_empty(out)


NO_SOLUTION = {
    # mode 1 cannot be controlled (B_1 = 0) and is never left: no stabilizing gain exists
    "h2-not-stabilizable": (H2_SPEC.replace("[[0.0], [0.4]]]", "[[0.0], [0.0]]]")
                            .replace("[0.2, 0.8]]", "[0.0, 1.0]]"), "no mean-square-stabilizing"),
    "hinf-gamma-too-small": (HINF_SPEC.replace("max: 100.0", "max: 0.5"), "conditions 1-3"),
    "mixed-gamma-too-small": (MIXED_SPEC.replace("gamma: 3.0", "gamma: 1.0"), "have no solution"),
}


@pytest.mark.parametrize("case", sorted(NO_SOLUTION))
def test_problem_without_solution_exits_1(capsys, tmp_path, out, case):
    text, words = NO_SOLUTION[case]
    code, _, err = _build(capsys, tmp_path, out, text)
    assert code == 1, err
    assert_one_line(err, words)
    assert_empty(out)


def test_output_form_weights_are_the_products_of_c_and_d(tmp_path):
    """z = C x + D u in the spec gives Q = CᵀC, R = DᵀD, L = CᵀD (written out by hand)."""
    from synth.kinds import KINDS
    from synth.spec import load_spec
    text = H2_SPEC.replace("  Q: [1.0, 1.0]\n  R: [[[1.0]], [[2.0]]]\n",
                           "  C: [[[1.0, 2.0], [0.0, 3.0]], [[0.5, 0.0], [0.0, 0.0]]]\n"
                           "  D: [[[1.0], [2.0]], [[0.0], [3.0]]]\n")
    path = tmp_path / "cd.yaml"
    path.write_text(text)
    m = KINDS["mjls_h2"].read_problem(load_spec(path)).model
    np.testing.assert_array_equal(m.Q, [[[1.0, 2.0], [2.0, 13.0]], [[0.25, 0.0], [0.0, 0.0]]])
    np.testing.assert_array_equal(m.R, [[[5.0]], [[9.0]]])
    np.testing.assert_array_equal(m.L, [[[1.0], [8.0]], [[0.0], [0.0]]])


def test_scaled_mixed_model_has_the_same_closed_loops():
    """The balanced, γ-normalized model of the mixed LMIs: with F̄ = F T the closed loop's H2
    cost is J2/γ² and its H∞ level (game Riccati γ*) is γ*/γ, computed on both models."""
    import dataclasses
    from synth.problems.markov import MarkovModel
    from synth.solvers.mjls_lmi import closed_loop_gramian, scaled_model
    A, B, Q, R, P = _h2_arrays()
    A = A * np.array([1.0, 30.0])[None, None, :] / np.array([1.0, 30.0])[None, :, None]
    W = np.array([[[0.2], [0.1]], [[0.2], [0.1]]])
    m = MarkovModel(A, B, 400.0 * Q, R, np.zeros((2, 2, 1)), W, P[None], ("a", "b"))
    gamma = 40.0
    s, d = scaled_model(m, gamma)
    assert not np.all(d == 1.0)
    F = core.h2_riccati(A, B, m.Q, R, P).F
    Fs = F * d[None, None, :]
    def j2(mm, FF):
        C, D = mm.output_factors()
        Cc = C + D @ FF
        G = closed_loop_gramian(mm.A + mm.B @ FF, np.swapaxes(Cc, 1, 2) @ Cc, P)
        return float(np.einsum("iar,iab,ibr->", mm.W, G, mm.W))
    assert j2(s, Fs) == pytest.approx(j2(m, F) / gamma ** 2, rel=1e-10)
    def level(mm):
        return core.hinf_design(mm.A, mm.B, mm.W, mm.Q, mm.R, P, mm.L, gmin=0.0, gmax=1e4,
                                rtol=1e-7).gamma   # the recursion of mjls_recursive: 1e-7 is
    assert level(s) == pytest.approx(level(m) / gamma, rel=3e-7)   # cheap (value iteration: ~25 s at 1e-6)


def _value_steps(A, B, W, Q, R, P, gamma, tol=core.TOL):
    """Steps of the plain value iteration X ← R_γ(X) from 0 to the stopping rule of
    :mod:`synth.solvers.mjls`, written as a loop on :func:`core.hinf_update`."""
    X, L = np.zeros_like(A), np.zeros(B.shape)
    for k in range(1, 100_000):
        Xn = core.hinf_update(A, B, W, Q, R, L, P, gamma, X).X
        if np.max(np.abs(Xn - X)) <= tol * max(1.0, float(np.max(np.abs(Xn)))):
            return k
        X = Xn
    raise AssertionError("no convergence")


def test_riccati_method_key_is_honoured_and_stored(capsys, tmp_path, out):
    from runtime.artifact import read_artifact
    from synth.kinds import KINDS
    loaded = {}
    for method in ("recursive", "value"):
        text = HINF_SPEC.replace("small_mjls_hinf", f"small_{method}")
        if method == "value":
            text += "synthesis: {riccati_method: value}\n"
        code, stdout, err = _build(capsys, tmp_path, out, text)
        path = out / f"small_{method}.h5"
        assert code == 0 and "certificate passed" in stdout, err
        assert cli(capsys, "verify", path)[0] == 0
        loaded[method] = KINDS["mjls_hinf"].load(read_artifact(path))
    (p_rec, s_rec), (p_val, s_val) = loaded["recursive"], loaded["value"]
    assert (p_rec.riccati_method, p_val.riccati_method) == ("recursive", "value")
    assert (s_rec.search.method, s_val.search.method) == ("recursive/direct", "value")
    np.testing.assert_array_equal(s_rec.search.gammas, s_val.search.gammas)   # same decisions
    np.testing.assert_array_equal(s_rec.search.feasible, s_val.search.feasible)
    assert s_rec.gamma == s_val.gamma == s_rec.search.gammas[s_rec.search.feasible].min()
    A, B, P = _h2_arrays()[0], _h2_arrays()[1], _h2_arrays()[4]
    W = np.array([[[0.2], [0.1]], [[0.2], [0.1]]])
    Q, R = np.tile(np.eye(2), (2, 1, 1)), np.array([[[1.0]], [[2.0]]])
    assert s_val.search.gammas[0] == 100.0                 # γ max, from X = 0: a plain loop's count
    assert s_val.search.iterations[0] == _value_steps(A, B, W, Q, R, P, 100.0)


def test_robot_form_reads_the_riccati_method():
    """The robot form of ``mjls_hinf`` (``specs/ch6_apa_hinf.yaml``) takes the same key."""
    from pathlib import Path

    import yaml

    from synth.errors import SpecError
    from tests.unit.kind_spec_helpers import read, with_changes
    base = yaml.safe_load((Path(__file__).parents[2] / "specs" / "ch6_apa_hinf.yaml").read_text())
    assert read(base).riccati_method == "recursive"
    assert read(with_changes(base, (("synthesis", "riccati_method"), "value"))).riccati_method == "value"
    with pytest.raises(SpecError, match="synthesis.riccati_method"):
        read(with_changes(base, (("synthesis", "riccati_method"), "Value")))


def test_mixed_lmis_with_chordal_decomposition_reach_the_same_optimum(monkeypatch):
    """The mixed LMIs of specs/mjls_mixed_two_mode.yaml solved by Clarabel with its chordal
    decomposition (``mjls_lmi.CLARABEL_OPTIONS``) and without it: the same ζ to the stage's
    relative gap (1e-6, so 1e-4 here), and both designs pass the a-posteriori checks, whose
    J₂ is the closed loop's own Gramian cost (ζ ≥ J₂ at every vertex)."""
    from pathlib import Path
    from synth.kinds import KINDS
    from synth.solvers import mjls_lmi
    from synth.spec import load_spec
    problem = KINDS["mjls_mixed"].read_problem(load_spec(
        Path(__file__).resolve().parents[2] / "specs" / "mjls_mixed_two_mode.yaml"))
    model, gamma = problem.model, problem.gamma
    chordal = mjls_lmi.mixed_h2_hinf(model, gamma, margin=problem.margin, solver="clarabel")
    monkeypatch.setattr(mjls_lmi, "CLARABEL_OPTIONS", {})
    plain = mjls_lmi.mixed_h2_hinf(model, gamma, margin=problem.margin, solver="clarabel")
    assert chordal.zeta == pytest.approx(plain.zeta, rel=1e-4)
    for design in (chordal, plain):
        check = mjls_lmi.mixed_check(model, gamma, design)
        assert all(check.checks.values()), check.checks
        assert check.figures["h2_cost"] <= design.zeta * (1 + 1e-6)
