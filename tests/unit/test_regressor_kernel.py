"""The 3-link arm's float regressor (``planar_kernels.regressor3``, used by
``PlanarArm.regressor``) against the matrix form of Property 4.1 written out with numpy, and
against the model it parameterizes."""

import numpy as np
import pytest

from runtime.robots import PlanarArm


def matrix_regressor(arm, q, qd, v, a):
    """Y of Property 4.1 in matrix form: with φ = L q, c_kj = cos(φ_k−φ_j) A_j +
    sin(φ_k−φ_j) ω_j W_j, ∂t_k/∂β_m = l_k c_km (k < m), Σ_{j<m} l_j c_mj + g cos φ_m (k = m),
    ∂t_k/∂δ_k = A_k, then τ = Lᵀ t + f_v ∘ q̇."""
    n = q.size
    L = np.tril(np.ones((n, n)))
    phi, omega, W, A = L @ q, L @ qd, L @ v, L @ a
    d = phi[:, None] - phi[None, :]
    c = np.cos(d) * A[None, :] + np.sin(d) * (omega * W)[None, :]
    lengths = np.asarray(arm.lengths, float)
    dt = np.zeros((n, n))                    # ∂t/∂δ
    db = np.zeros((n, n))                    # ∂t/∂β
    for k in range(n):
        dt[k, k] = A[k]
        db[k, k] = sum(lengths[j] * c[k, j] for j in range(k)) + arm.gravity * np.cos(phi[k])
        for m in range(k + 1, n):
            db[k, m] = lengths[k] * c[k, m]
    Y = np.zeros((n, 3 * n))
    Y[:, 0::3], Y[:, 1::3], Y[:, 2::3] = L.T @ dt, L.T @ db, np.diag(qd)
    return Y


def random_arm(rng, n=3):
    """A planar arm of ``n`` links with random lengths, masses, inertias and friction."""
    return PlanarArm(rng.uniform(0.2, 2.0, n), rng.uniform(0.1, 0.5, n), [0.05, 0.04, 0.03][:n],
                     rng.uniform(1e-3, 1e-2, n), viscous_friction=rng.uniform(0, 0.1, n),
                     gravity=float(rng.choice([0.0, 9.81])), payload=0.1)


@pytest.mark.parametrize("seed", range(4))
def test_float_regressor_equals_the_matrix_form_and_the_model(seed):
    rng = np.random.default_rng(seed)
    for _ in range(50):
        arm = random_arm(rng)
        q, qd, v, a = rng.uniform(-3, 3, (4, 3))
        Y = arm.regressor(q, qd, v, a)
        want = matrix_regressor(arm, q, qd, v, a)
        assert np.abs(Y - want).max() <= 1e-13 * np.abs(want).max()
        torque = arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ v \
            + arm.friction_torque(qd) + arm.gravity_torque(q)
        assert np.abs(Y @ arm.parameter_vector() - torque).max() <= 1e-12 * np.abs(torque).max()


def test_non_finite_input_gives_the_matrix_forms_nan_and_inf_pattern():
    arm = random_arm(np.random.default_rng(7))
    q, qd, v, a = (np.array([0.3, -0.2, 0.5]) for _ in range(4))
    for bad_q in (np.array([np.inf, 0.1, 0.2]), np.array([0.1, np.nan, 0.2])):
        Y = arm.regressor(bad_q, qd, v, a)
        with np.errstate(invalid="ignore"):
            want = matrix_regressor(arm, bad_q, qd, v, a)
        np.testing.assert_array_equal(np.isnan(Y), np.isnan(want))
    with pytest.raises(ValueError, match="qd has shape"):
        arm.regressor(q, qd[:2], v, a)
