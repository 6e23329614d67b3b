"""synth.solvers.riccati: γ-iteration, central controller, H2 controllers, assumption errors."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from synth.errors import (GammaRangeError, ImaginaryAxisZeroError, NotDetectableError,
                          NotStabilizableError, RankDeficientError, SynthesisError)
from synth.lti import h2_norm, hinf_norm, is_stable, lft
from synth.plant import Plant
from synth.problems.augmented import computed_torque_plant, performance_weight, uncertainty_weight
from synth.solvers.riccati import h2_gamma_limit, h2syn, hinfsyn

PYTHON_CONTROL_CH2_GAMMA = 0.50166  # control.hinfsyn (SLICOT SB10AD) on the Chapter 2 plant


def chapter2_plant():
    return computed_torque_plant(np.diag([20, 30, 55.0]), np.diag([6, 8, 10.5]),
                                 performance_weight(2.2, 0.44, 1e-5),
                                 uncertainty_weight(100, 70, 1e-4), output_scale=100)


def scalar_plant(a):
    """x' = a x + w1 + u, z = [x; u], y = x + w2.

    X∞ = Y∞ solve (1 − γ⁻²) X² − 2 a X − 1 = 0 and ρ(X∞Y∞) < γ² reads X∞ < γ, which binds at
    γ² − 2aγ − 2 = 0: γ_opt = a + √(a² + 2).  In the H2 limit X2 = a + √(a² + 1) and
    ‖T‖₂² = tr(B1ᵀX2B1) + tr(F2 Y2 F2ᵀ) = X2 + X2³ (ZDG Thm. 14.7).
    """
    return Plant.from_blocks([[a]], [[1.0, 0.0]], [[1.0]], [[1.0], [0.0]], [[1.0]],
                             np.zeros((2, 2)), [[0.0], [1.0]], [[0.0, 1.0]])


def random_plant(seed, d11=False, d22=False, cancellable_d11=False):
    rng = np.random.default_rng(seed)
    n, nu, ny = rng.integers(2, 7), rng.integers(1, 3), rng.integers(1, 3)
    nz, nw = nu + rng.integers(1, 3), ny + rng.integers(1, 3)
    D12, D21 = rng.standard_normal((nz, nu)), rng.standard_normal((ny, nw))
    D11 = 0.3 * rng.standard_normal((nz, nw)) if d11 else np.zeros((nz, nw))
    if cancellable_d11:
        D11 = D12 @ rng.standard_normal((nu, ny)) @ D21
    return Plant.from_blocks(rng.standard_normal((n, n)), rng.standard_normal((n, nw)),
                             rng.standard_normal((n, nu)), rng.standard_normal((nz, n)),
                             rng.standard_normal((ny, n)), D11, D12, D21,
                             rng.standard_normal((ny, nu)) if d22 else None)


def riccati_residuals(plant, gamma, X, Y):
    """Relative residuals of the X∞ and Y∞ equations of ZDG Thm. 17.1 in the plant's own data."""
    def one(A, B, C, D, nw, X):
        R = D.T @ D
        R[:nw, :nw] -= gamma**2 * np.eye(nw)
        Ar = A - B @ np.linalg.solve(R, D.T @ C)
        quad = X @ B @ np.linalg.solve(R, B.T) @ X
        const = C.T @ C - C.T @ D @ np.linalg.solve(R, D.T @ C)
        res = X @ Ar + Ar.T @ X - quad + const
        return np.linalg.norm(res) / (2 * np.linalg.norm(X @ Ar) + np.linalg.norm(quad) + np.linalg.norm(const))
    P = plant
    return (one(P.A, P.B, P.C1, P.D[:P.nz], P.nw, X),
            one(P.A.T, P.C.T, P.B1.T, P.D[:, :P.nw].T, P.nz, Y))


@pytest.mark.parametrize("a", [-1.0, 0.0, 0.5, 2.0])
def test_scalar_plant_reaches_the_closed_form_optimum(a):
    gamma_opt = a + np.sqrt(a**2 + 2)
    sol = hinfsyn(scalar_plant(a), rtol=1e-6)
    assert gamma_opt * (1 - 1e-9) <= sol.gamma_bound <= gamma_opt * (1 + 1e-6)
    assert gamma_opt * (1 - 1e-6) <= sol.gamma <= sol.gamma_bound * (1 + 1e-8)
    k = 1 - sol.gamma_bound**-2
    X_exact = (a + np.sqrt(a**2 + k)) / k
    assert sol.X[0, 0] == pytest.approx(X_exact, rel=1e-8)
    assert sol.Y[0, 0] == pytest.approx(X_exact, rel=1e-8)


@pytest.mark.parametrize("a", [-1.0, 1.0])
def test_scalar_plant_h2_optimum(a):
    X2 = a + np.sqrt(a**2 + 1)
    for sol in (h2syn(scalar_plant(a)), h2_gamma_limit(scalar_plant(a))):
        assert sol.h2_norm == pytest.approx(np.sqrt(X2 + X2**3), rel=1e-10)
        assert sol.X[0, 0] == pytest.approx(X2, rel=1e-10)


def test_chapter2_plant_matches_python_control():
    P = chapter2_plant()
    sol = hinfsyn(P)
    assert PYTHON_CONTROL_CH2_GAMMA * (1 - 1e-4) <= sol.gamma_bound <= PYTHON_CONTROL_CH2_GAMMA * 1.01
    cl = lft(P, sol.K)
    assert is_stable(cl.A)
    assert PYTHON_CONTROL_CH2_GAMMA * (1 - 1e-4) <= sol.gamma <= sol.gamma_bound
    assert any("D11" in note for note in sol.notes)
    assert max(riccati_residuals(P, sol.gamma_bound, sol.X, sol.Y)) < 1e-8
    for M in (sol.X, sol.Y):
        assert np.linalg.eigvalsh(M).min() >= -1e-8 * np.abs(M).max()


def test_chapter2_plant_tight_tolerance_still_gives_a_valid_controller():
    sol = hinfsyn(chapter2_plant(), rtol=1e-6)
    assert sol.gamma_bound == pytest.approx(PYTHON_CONTROL_CH2_GAMMA, rel=2e-5)
    assert sol.gamma <= sol.gamma_bound * (1 + 1e-8)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("d11, d22", [(False, False), (True, False), (True, True)])
def test_random_plants_riccati_residuals_and_closed_loop(seed, d11, d22):
    P = random_plant(seed, d11=d11, d22=d22)
    sol = hinfsyn(P, rtol=1e-3)
    cl = lft(P, sol.K)
    assert is_stable(cl.A)
    assert hinf_norm(cl.A, cl.B, cl.C, cl.D) == pytest.approx(sol.gamma, rel=1e-5)
    assert sol.gamma <= sol.gamma_bound * (1 + 1e-8)
    assert max(riccati_residuals(P, sol.gamma_bound, sol.X, sol.Y)) < 1e-9
    # the bisection bracket: γ_bound / (1 + rtol) must be infeasible
    with pytest.raises(GammaRangeError):
        hinfsyn(P, gmax=sol.gamma_bound / (1 + 2e-3))


def test_normalization_of_d12_and_d21_does_not_change_gamma():
    P = random_plant(11, d11=True)
    rng = np.random.default_rng(0)
    Qz, _ = np.linalg.qr(rng.standard_normal((P.nz, P.nz)))   # rotate z (norm-preserving)
    Su = np.diag(rng.uniform(0.1, 10, P.ncon))               # rescale u
    Sy = np.diag(rng.uniform(0.1, 10, P.nmeas))              # rescale y
    Q = Plant.from_blocks(P.A, P.B1, P.B2 @ Su, Qz @ P.C1, Sy @ P.C2, Qz @ P.D11, Qz @ P.D12 @ Su,
                          Sy @ P.D21)
    a, b = hinfsyn(P, rtol=1e-6), hinfsyn(Q, rtol=1e-6)
    assert b.gamma == pytest.approx(a.gamma, rel=1e-5)
    assert any("normalized" in note for note in b.notes)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kw", [{}, {"d22": True}, {"cancellable_d11": True, "d22": True}])
def test_h2syn_agrees_with_the_gamma_limit(seed, kw):
    P = random_plant(seed, **kw)
    direct, limit = h2syn(P), h2_gamma_limit(P)
    assert np.isfinite(direct.h2_norm)
    assert limit.h2_norm == pytest.approx(direct.h2_norm, rel=1e-8)
    s = 1j * np.array([0.0, 0.3, 3.0, 30.0])
    assert limit.K.evaluate(s) == pytest.approx(direct.K.evaluate(s), rel=1e-7, abs=1e-9)
    assert limit.X == pytest.approx(direct.X, rel=1e-7, abs=1e-9 * np.abs(direct.X).max())
    cl = lft(P, direct.K)
    assert is_stable(cl.A)
    gramian = sla.solve_continuous_lyapunov(cl.A, -cl.B @ cl.B.T)      # ‖T‖₂² = tr(C W Cᵀ)
    assert np.sqrt(np.trace(cl.C @ gramian @ cl.C.T)) == pytest.approx(direct.h2_norm, rel=1e-8)


def test_h2syn_refuses_the_chapter2_plant_but_the_gamma_limit_designs_it():
    P = chapter2_plant()
    with pytest.raises(SynthesisError, match="finite H2 norm"):
        h2syn(P)
    sol = h2_gamma_limit(P)
    assert sol.h2_norm == np.inf
    assert is_stable(lft(P, sol.K).A)


def test_solutions_are_frozen_dataclasses():
    sol = hinfsyn(scalar_plant(1.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.gamma = 0.0
    assert {f.name for f in dataclasses.fields(sol)} == {"K", "gamma", "gamma_bound", "X", "Y",
                                                          "iterations", "notes"}
    assert sol.iterations > 1


# ----- one violated assumption per plant -------------------------------------------------

def _plant(A, B1, B2, C1, C2, D12, D21):
    A, B1, C1 = np.atleast_2d(A), np.atleast_2d(B1), np.atleast_2d(C1)
    return Plant.from_blocks(A, B1, B2, C1, C2, np.zeros((C1.shape[0], B1.shape[1])), D12, D21)


def test_not_stabilizable():
    # x2' = x2 is unstable, seen by y, but u cannot reach it
    P = _plant([[-1, 0], [0, 1.0]], [[1, 0], [1, 0]], [[1], [0]], [[1, 1], [0, 0]], [[1, 1]],
               [[0], [1]], [[0, 1]])
    with pytest.raises(NotStabilizableError, match="not stabilizable"):
        hinfsyn(P)


def test_not_detectable():
    P = _plant([[-1, 0], [0, 1.0]], [[1, 0], [1, 0]], [[1], [1]], [[1, 1], [0, 0]], [[1, 0]],
               [[0], [1]], [[0, 1]])
    with pytest.raises(NotDetectableError, match="not detectable"):
        hinfsyn(P)


def test_d12_rank_deficient():
    P = _plant([[-1.0]], [[1, 0]], [[1.0]], [[1.0], [0.0]], [[1.0]], [[0.0], [0.0]], [[0, 1]])
    with pytest.raises(RankDeficientError, match="D12"):
        hinfsyn(P)


def test_d21_rank_deficient():
    P = _plant([[-1.0]], [[1, 0]], [[1.0]], [[1.0], [0.0]], [[1.0]], [[0.0], [1.0]], [[0, 0]])
    with pytest.raises(RankDeficientError, match="D21"):
        h2syn(P)


def test_p12_zero_at_the_origin():
    # z2 = u − x: P12 = [0; s/(s + 1)]
    P = _plant([[-1.0]], [[1, 0]], [[1.0]], [[0.0], [-1.0]], [[1.0]], [[0.0], [1.0]], [[0, 1]])
    with pytest.raises(ImaginaryAxisZeroError, match="P12"):
        hinfsyn(P)


def test_p12_zero_at_2j_and_p21_zero_by_duality():
    # z = (s² + 4)/(s² + 2s + 4) u has zeros at ±2j
    A = np.array([[0, 1], [-4, -2.0]])
    P = _plant(A, [[0, 0], [1, 0]], [[0], [1]], [[0, -2]], [[1, 0]], [[1]], [[0, 1]])
    with pytest.raises(ImaginaryAxisZeroError, match=r"P12.*j·2 rad/s"):
        hinfsyn(P)
    dual = _plant(A.T, P.C1.T, P.C2.T, P.B1.T, P.B2.T, P.D21.T, P.D12.T)
    with pytest.raises(ImaginaryAxisZeroError, match=r"P21.*j·2 rad/s"):
        hinfsyn(dual)


def test_gamma_range_errors():
    with pytest.raises(GammaRangeError, match=r"\[0, 2\]"):
        hinfsyn(scalar_plant(1.0), gmax=2.0)  # γ_opt = 1 + √3
    P = Plant.from_blocks([[-1.0]], [[1.0, 0.0]], [[1.0]], [[1.0], [0.0]], [[1.0]],
                          [[5.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]])
    with pytest.raises(GammaRangeError, match="D11"):
        hinfsyn(P, gmax=4.0)  # D1111 = 5 forces γ > 5


@pytest.mark.parametrize("kw", [{"gmin": 2.0, "gmax": 1.0}, {"gmax": np.inf}, {"rtol": 0.0},
                                {"gmin": -1.0}])
def test_bad_arguments(kw):
    with pytest.raises(ValueError):
        hinfsyn(scalar_plant(1.0), **kw)
