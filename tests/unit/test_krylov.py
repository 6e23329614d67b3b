"""The restarted GMRES of ``synth.solvers.krylov`` against numpy's direct solve."""

import numpy as np
import pytest

from synth.solvers.krylov import gmres


def _system(seed: int, size: int = 30):
    rng = np.random.default_rng(seed)
    M = np.eye(size) + 0.3 * rng.standard_normal((size, size)) / np.sqrt(size)
    M[np.diag_indices(size)] *= np.linspace(1.0, 50.0, size)        # badly scaled rows
    return M, rng.standard_normal(size)


@pytest.mark.parametrize("restart, max_restarts", [(30, 1), (6, 40)])
def test_gmres_with_and_without_restarts_reaches_the_direct_solution(restart, max_restarts):
    M, b = _system(21)
    x = gmres(lambda v: M @ v, b, np.zeros(b.size), 1e-12, restart=restart,
              max_restarts=max_restarts)
    assert np.max(np.abs(x - np.linalg.solve(M, b))) <= 1e-11


def test_a_right_preconditioner_leaves_the_solution_and_shortens_the_cycles():
    M, b = _system(22)
    steps = {"plain": 0, "preconditioned": 0}

    def counted(name):
        def apply(v):
            steps[name] += 1
            return M @ v
        return apply

    d = 1.0 / np.diag(M)
    plain = gmres(counted("plain"), b, np.zeros(b.size), 1e-12, restart=30, max_restarts=1)
    right = gmres(counted("preconditioned"), b, np.zeros(b.size), 1e-12, restart=30,
                  max_restarts=1, precondition=lambda v: d * v)
    exact = np.linalg.solve(M, b)
    assert np.max(np.abs(right - exact)) <= 1e-11 and np.max(np.abs(plain - exact)) <= 1e-11
    assert steps["preconditioned"] < steps["plain"]


def test_a_start_that_already_solves_the_system_is_returned_as_it_is():
    M, b = _system(23)
    exact = np.linalg.solve(M, b)
    assert gmres(lambda v: M @ v, M @ exact, exact, 1e-8, restart=5, max_restarts=3) is exact
