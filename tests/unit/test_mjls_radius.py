"""The Collatz–Wielandt bracket of r_σ (``synth.solvers.mjls_radius``) against the dense
eigenvalues of the second-moment operator, on direct (LU) and GMRES solves."""

import numpy as np
import pytest

from synth.solvers import mjls as core
from synth.solvers import mjls_recursive as rec
from synth.solvers.mjls_radius import radius_bracket


def _loop(seed: int, N: int, n: int, radius: float):
    """A random MJLS scaled to a second-moment radius ``radius``, and its P."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(0.0, 1.0, (N, N)) * (rng.uniform(size=(N, N)) < 0.6) + np.eye(N)
    P /= P.sum(axis=1, keepdims=True)
    A = rng.standard_normal((N, n, n)) / np.sqrt(n)
    A *= np.sqrt(radius / core.ms_spectral_radius(A, P).value)
    return A, P


def _dense(A, P) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(core.second_moment_matrix(A, P)))))


@pytest.mark.parametrize("iterative", [False, True])
@pytest.mark.parametrize("radius", [0.5, 0.99, 0.9996])
def test_the_bracket_encloses_the_dense_radius(monkeypatch, iterative, radius):
    A, P = _loop(3, 5, 4, radius)
    if iterative:
        monkeypatch.setattr(rec, "DIRECT_LIMIT", 0)                   # GMRES for every size
    exact = _dense(A, P)
    bracket = radius_bracket(A, P)
    assert bracket.lower <= exact * (1 + 1e-12) and exact <= bracket.upper * (1 + 1e-12)
    assert bracket.upper - bracket.lower <= 1e-6 * exact


def test_a_spectrum_clustered_below_one_is_resolved():
    """Two decoupled modes whose radii differ by 2e-4 near 1: ℒ's top eigenvalues cluster
    (the sampled output-feedback loops' case), the shift at 1 separates them."""
    A = np.stack([np.diag([np.sqrt(0.9996), 0.3]), np.diag([np.sqrt(0.9994), 0.2])])
    P = np.array([[0.999, 0.001], [0.001, 0.999]])
    exact = _dense(A, P)
    bracket = radius_bracket(A, P)
    assert bracket.lower <= exact <= bracket.upper and bracket.upper - exact <= 1e-7


def test_an_unstable_loop_is_never_bounded_below_one():
    A, P = _loop(4, 4, 3, 1.05)
    bracket = radius_bracket(A, P)
    assert bracket is None or bracket.upper >= 1.0


def test_the_radius_falls_back_to_the_bracket_where_arpack_fails(monkeypatch):
    from scipy.sparse.linalg import ArpackNoConvergence

    def no_convergence(*args, **kwargs):
        raise ArpackNoConvergence("no convergence", np.array([]), np.array([]))

    A, P = _loop(5, 6, 4, 0.97)
    monkeypatch.setattr(core, "DENSE_LIMIT", 0)
    monkeypatch.setattr(core, "DENSE_FALLBACK", 0)
    monkeypatch.setattr(core, "eigs", no_convergence)
    got = core.ms_spectral_radius(A, P)
    assert got.method == "bracket" and 0 <= got.value - _dense(A, P) <= 1e-6
