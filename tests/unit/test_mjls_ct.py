"""synth.solvers.mjls_ct and mjls_ct_structured: the structured coupled Lyapunov solve against
the dense Kronecker solve, the mean-square-stability verdict and the abscissa bracket against
the dense eigenvalues of 𝓛, the achieved norm on the structured path against the dense path
and, for one mode, against python-control's H∞ norm (SLICOT ab13dd), and the certificate of
an unstable loop refused."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import control
import numpy as np
import pytest

from synth.build import kind_of, read_problem
from synth.solvers import mjls_ct as ct
from synth.solvers import mjls_ct_structured as st
from synth.solvers.mjls_of import closed_loop
from synth.spec import load_spec

SPEC = Path(__file__).resolve().parents[2] / "specs" / "mjls_of_two_mode.yaml"


def random_mjls(rng, N, n, margin=0.5, rate=(0.1, 1.0), mw=2, p=2):
    """Modes shifted to max Re λ(A_i) = −margin, rates uniform in ``rate``."""
    A = rng.standard_normal((N, n, n))
    A -= (np.max(np.linalg.eigvals(A).real, axis=1) + margin)[:, None, None] * np.eye(n)
    Lam = rng.uniform(*rate, (N, N))
    np.fill_diagonal(Lam, 0.0)
    np.fill_diagonal(Lam, -Lam.sum(axis=1))
    return A, rng.standard_normal((N, n, mw)), rng.standard_normal((N, p, n)), Lam


def dense_abscissa(A, Lam) -> float:
    return float(np.max(np.linalg.eigvals(ct.generator_matrix(A, Lam)).real))


@pytest.mark.parametrize("N, n", [(3, 4), (4, 12), (5, 8), (8, 6), (6, 10)])
def test_structured_solve_equals_the_dense_solve(N, n):
    rng = np.random.default_rng(10 * N + n)
    A, _, _, Lam = random_mjls(rng, N, n, margin=rng.uniform(0.05, 1.0))
    Q = rng.standard_normal((N, n, n))
    Q = Q + np.swapaxes(Q, 1, 2)               # symmetric, indefinite
    dense = np.linalg.solve(ct.generator_matrix(A, Lam), -Q.reshape(-1)).reshape(N, n, n)
    got = st.solve_coupled(A, Lam, Q)
    assert np.max(np.abs(got - dense)) <= 1e-10 * np.max(np.abs(dense))
    assert np.max(np.abs(st.apply(A, Lam, got) + Q)) <= 1e-12 * np.max(np.abs(Q))


def test_block_jacobi_radius_below_one_iff_mean_square_stable():
    # the regular-splitting condition of the module docstring: ρ(𝓣⁻¹𝓟) < 1 ⇔ α(𝓛) < 0
    # (every Â_i Hurwitz here), the radius from the dense matrices of 𝓣 and 𝓟
    rng = np.random.default_rng(2)
    for margin in (0.4, 0.05, -0.05, -0.4):
        A, _, _, Lam = random_mjls(rng, 3, 3, margin=margin, rate=(0.5, 1.5))
        off = Lam - np.diag(np.diag(Lam))
        T = ct.generator_matrix(A + 0.5 * np.diag(Lam)[:, None, None] * np.eye(3), np.zeros((3, 3)))
        P = ct.generator_matrix(np.zeros_like(A), off)
        rho = np.max(np.abs(np.linalg.eigvals(np.linalg.solve(T, P))))
        assert (rho < 1) == (dense_abscissa(A, Lam) < 0)


@pytest.mark.parametrize("margin", [0.3, 0.02, -0.02, -0.5])
def test_verdict_and_bracket_against_the_dense_eigenvalues(margin, monkeypatch):
    # fast switching moves the abscissa away from 2 max Re λ(A_i), so both signs occur;
    # the verdict on the structured path, the bracket enclosing the dense abscissa to 1e-6
    rng = np.random.default_rng(int(1000 * abs(margin)))
    A, _, _, Lam = random_mjls(rng, 5, 4, margin=margin, rate=(0.05, 0.3))
    alpha = dense_abscissa(A, Lam)
    monkeypatch.setattr(ct, "DENSE_SOLVE_LIMIT", 0)
    assert ct.ms_stable(A, Lam) == (alpha < 0)
    b = st.abscissa_bracket(A, Lam)
    assert b.lower - 1e-12 <= alpha <= b.upper + 1e-12
    assert b.upper - b.lower <= 1e-6 * abs(alpha)
    monkeypatch.setattr(ct, "DENSE_LIMIT", 0)
    got = ct.ms_spectral_abscissa(A, Lam)
    assert got.method == "bracket" and (got.value < 0) == (alpha < 0)


def test_unstable_generator_gets_no_lyapunov_certificate():
    # a mode with an unstable Â_i: no Y ≻ 0 solves 𝓛(Y) = −I, the bracket shifts above α
    rng = np.random.default_rng(7)
    A, _, _, Lam = random_mjls(rng, 4, 5, margin=0.5, rate=(0.05, 0.2))
    A[2] += 1.0 * np.eye(5)
    alpha = dense_abscissa(A, Lam)
    assert alpha > 0
    first = st.abscissa_bracket(A, Lam, first_only=True)
    assert first.upper >= alpha and first.upper > 0
    full = st.abscissa_bracket(A, Lam)
    assert full.lower - 1e-12 <= alpha <= full.upper + 1e-12
    assert full.upper - full.lower <= 1e-6 * alpha


def test_structured_norm_equals_the_dense_norm(monkeypatch):
    rng = np.random.default_rng(11)
    A, B, C, Lam = random_mjls(rng, 3, 4, margin=0.3, rate=(0.05, 0.3))
    lower = ct.mode_lower_bound(A, B, C, Lam)
    dense = ct.hinf_norm(A, B, C, Lam, 2 * lower, rtol=1e-3)
    assert 0 < lower <= dense
    monkeypatch.setattr(ct, "DENSE_SOLVE_LIMIT", 0)
    structured = ct.hinf_norm(A, B, C, Lam, 2 * lower, rtol=1e-3)
    assert structured == pytest.approx(dense, rel=1e-12)     # every test's verdict agreed
    assert ct.bounded_real_riccati(A, B, C, Lam, 1.0001 * dense).holds
    assert not ct.bounded_real_riccati(A, B, C, Lam, 0.998 * dense).holds


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_mode_norm_equals_python_control(seed):
    rng = np.random.default_rng(seed)
    A, B, C, _ = random_mjls(rng, 1, 6, margin=0.1)
    Lam = np.zeros((1, 1))
    want = float(control.linfnorm(control.ss(A[0], B[0], C[0], np.zeros((2, 2))), tol=1e-10)[0])
    got = ct.hinf_norm(A, B, C, Lam, 100 * want, rtol=1e-8)
    assert want <= got <= want * (1 + 2e-8)
    # with one mode the lower bound of the bracket is the norm itself
    assert abs(ct.mode_lower_bound(A, B, C, Lam) - want) <= 1e-8 * want


def test_warm_started_bisection_meets_a_cold_bisection():
    # the bisection on P = 0 starts only (the previous algorithm, here in the test) gives
    # the same norm: a warm start may only save Newton steps
    rng = np.random.default_rng(5)
    A, B, C, Lam = random_mjls(rng, 3, 4, margin=0.2, rate=(0.1, 0.6))
    lo, hi = 0.0, 1e3
    while hi - lo > 1e-7 * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        lo, hi = (lo, mid) if ct.bounded_real_riccati(A, B, C, Lam, mid).holds else (mid, hi)
    assert abs(ct.hinf_norm(A, B, C, Lam, 1e3, rtol=1e-7) - hi) <= 2e-7 * hi


def test_certificate_of_an_unstable_loop_is_refused():
    kind = kind_of(load_spec(SPEC))
    problem = read_problem(kind, load_spec(SPEC))
    solution = kind.solve(problem)           # certified in tests/unit/test_mjls_of.py
    d = solution.design
    # the controller's state matrix pushed right by 1 + its abscissa: the loop diverges
    shift = 1.0 + max(float(np.max(np.linalg.eigvals(a).real)) for a in d.Ac)
    bad = dataclasses.replace(solution, design=dataclasses.replace(
        d, Ac=d.Ac + 50 * shift * np.eye(d.Ac.shape[1])))
    cl = closed_loop(problem.model, bad.design.Ac, bad.design.Bc, bad.design.Cc)
    assert dense_abscissa(cl.A, problem.model.Lambda) > 0
    cert = kind.certify(problem, bad)
    assert not cert.checks["ms_stable"] and not cert.checks["gamma_bound_holds"]
    assert cert.figures["gamma_achieved"] == np.inf and not cert.passed
