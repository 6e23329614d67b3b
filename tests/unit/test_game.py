"""Game-theory H∞ and mixed H2/H∞ designs (Sect. 3.3) and the runtime law (3.7)–(3.8)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from runtime.laws.base import Measurement
from runtime.laws.game import GameHinfLaw
from runtime.robots import PlanarArm
from synth.errors import SynthesisError
from synth.solvers.game import (algebraic_residual, game_hinf_design, game_min_gamma,
                                mixed_gamma_from_r, mixed_h2hinf_design, mixed_r_from_gamma,
                                weight_q)

I3 = np.eye(3)
# The mixed design of Sect. 3.5.2 with Q1 (H∞) and Q2 (H2) in the roles of Eqs. (3.21)–(3.26);
# the book prints the two matrices under each other's names.
MIXED_Q1 = np.diag([1.0, 1.0, 1.0, 4.0, 4.0, 4.0])
MIXED_Q2 = np.diag([0.15, 0.2, 0.25, 0.6, 0.8, 1.0])


def arm(scale: float = 1.0) -> PlanarArm:
    """A three-link vertical arm (gravity and friction make every term of Eq. 3.1 non-zero)."""
    return PlanarArm([1.2, 0.9, 0.5], [0.3, 0.25, 0.2], [0.15, 0.12, 0.09],
                     [0.012, 0.008, 0.004], viscous_friction=0.05, gravity=9.81).scaled(
        mass=scale, inertia=scale, friction=scale)


def random_measurement(rng) -> Measurement:
    q, qd, q_ref, qd_ref, qdd_ref = rng.uniform(-1.0, 1.0, (5, 3))
    return Measurement(q=q, qd=qd, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref)


def residual_blocks(T11, T12, K, Q, R, gamma, weight=1.0) -> np.ndarray:
    """Left side of Eq. (3.13)/(3.21)/(3.22) assembled block by block, independently."""
    n = K.shape[0]
    X = sla.inv(R) - weight / gamma**2 * np.eye(n)
    return np.block([[Q[:n, :n] - T11.T @ X @ T11, K + Q[:n, n:] - T11.T @ X @ T12],
                     [K + Q[n:, :n] - T12.T @ X @ T11, Q[n:, n:] - T12.T @ X @ T12]])


# ---------------------------------------------------------------------------- H∞ design

def test_book_hinf_design_matches_closed_form():
    """Sect. 3.5.2: γ = 2.2, Q1 = 2I, Q2 = I, R = 3.5I; scalar closed forms of (3.15)–(3.16)."""
    design = game_hinf_design(2.2, 2 * I3, I3, 3.5 * I3)
    rho = (1 / 3.5 - 1 / 2.2**2) ** -0.5                      # R1 = ρI, Eq. (3.16)
    np.testing.assert_allclose(design.R1, rho * I3, rtol=1e-14)
    np.testing.assert_allclose(design.T11, 2 * rho * I3, rtol=1e-14)
    np.testing.assert_allclose(design.T12, rho * I3, rtol=1e-14)
    np.testing.assert_allclose(design.K, 2 * I3, rtol=1e-14)
    np.testing.assert_allclose(design.gain, np.hstack([2 * rho * I3, rho * I3]) / 3.5, rtol=1e-14)
    assert design.residual_313 < 1e-15
    assert design.min_eig_K == pytest.approx(2.0)
    assert design.max_eig_R_minus_gamma2 == pytest.approx(3.5 - 4.84)
    assert design.gamma_min == pytest.approx(np.sqrt(3.5)) and round(design.gamma_min, 2) == 1.87


def test_hinf_design_solves_313_for_general_weights():
    rng = np.random.default_rng(0)
    Q1 = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    Q2 = 1.5 * np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    product = Q1.T @ Q2
    K = 0.5 * (product + product.T) - 0.1 * np.eye(3)
    Q12 = product - K                              # Q1ᵀQ2 − Q12 = K symmetric: (3.13) solvable
    R = np.array([[2.0, 0.3, 0.0], [0.3, 1.5, 0.2], [0.0, 0.2, 1.0]])
    design = game_hinf_design(3.0, Q1, Q2, R, Q12)
    assert np.all(np.linalg.eigvalsh(design.Q) > 0)
    np.testing.assert_allclose(design.R1.T @ design.R1,
                               sla.inv(sla.inv(R) - np.eye(3) / 9.0), rtol=1e-12)
    assert np.allclose(design.R1, np.triu(design.R1))
    np.testing.assert_allclose(design.K, K, atol=1e-14)
    E = residual_blocks(design.T11, design.T12, design.K, weight_q(Q1, Q2, Q12), R, 3.0)
    assert np.abs(E).max() < 1e-13
    assert design.residual_313 < 1e-14
    # the figure reported is the documented relative residual: off the solution (K + 0.01 I)
    # it equals ‖E‖_F over the sum of the terms' norms, E assembled block by block
    K_off = design.K + 0.01 * np.eye(3)
    E = residual_blocks(design.T11, design.T12, K_off, design.Q, R, 3.0)
    X = sla.inv(R) - np.eye(3) / 9.0
    quad = np.block([[design.T11.T @ X @ design.T11, design.T11.T @ X @ design.T12],
                     [design.T12.T @ X @ design.T11, design.T12.T @ X @ design.T12]])
    scale = np.sqrt(2) * np.linalg.norm(K_off) + np.linalg.norm(quad) + np.linalg.norm(design.Q)
    assert algebraic_residual(design.T0, K_off, R, 3.0, design.Q) == pytest.approx(
        np.linalg.norm(E) / scale, rel=1e-10)


def test_min_gamma_is_the_boundary_of_r_below_gamma2():
    R = np.diag([1.0, 3.5, 2.0])
    gamma_min = game_min_gamma(R)
    assert gamma_min == pytest.approx(np.sqrt(3.5))
    game_hinf_design(gamma_min * (1 + 1e-9), 2 * I3, I3, R)
    with pytest.raises(SynthesisError, match=r"R < γ²I fails: γ must exceed sqrt\(λmax\(R\)\) = "
                                             r"1\.871.*raise γ or lower R"):
        game_hinf_design(gamma_min, 2 * I3, I3, R)


@pytest.mark.parametrize("Q1, Q2, Q12, match", [
    (I3, -I3, None, r"K > 0 fails"),
    (I3, I3, 1.2 * I3, r"Q of Eq\. \(3\.17\) must be positive definite"),
    (I3, I3 + np.triu(0.3 * np.ones((3, 3)), 1), None, r"Eq\. \(3\.13\) has no solution"),
])
def test_hinf_design_names_the_failed_condition(Q1, Q2, Q12, match):
    with pytest.raises(SynthesisError, match=match):
        game_hinf_design(3.0, Q1, Q2, 2 * I3, Q12)


def test_hinf_design_rejects_malformed_input():
    with pytest.raises(ValueError, match=r"Q2 has shape \(2, 2\), expected \(3, 3\)"):
        game_hinf_design(3.0, I3, np.eye(2), I3)
    with pytest.raises(ValueError, match="R must be symmetric"):
        game_hinf_design(3.0, I3, I3, np.triu(np.ones((3, 3))))
    with pytest.raises(SynthesisError, match="R must be positive definite"):
        game_hinf_design(3.0, I3, I3, -I3)


# ---------------------------------------------------------------------------- mixed H2/H∞

def test_book_mixed_design_reproduces_printed_r():
    """Eq. (3.26) with γ = 3 gives the R printed in Sect. 3.5.2, diag(4.14, 4, 3.86)."""
    design = mixed_h2hinf_design(MIXED_Q1, MIXED_Q2, gamma=3.0)
    dq_position = np.array([0.85, 0.8, 0.75])
    np.testing.assert_allclose(np.diag(design.R), 9.0 / (1.0 + 1.0 / dq_position), rtol=1e-14)
    np.testing.assert_array_equal(np.round(np.diag(design.R), 3), [4.135, 4.0, 3.857])
    assert np.count_nonzero(design.R - np.diag(np.diag(design.R))) == 0
    np.testing.assert_allclose(design.T11, 3.0 * np.diag(np.sqrt(dq_position)), rtol=1e-14)
    np.testing.assert_allclose(design.T12, 3.0 * np.diag(np.sqrt(4 * dq_position)), rtol=1e-14)
    np.testing.assert_allclose(design.K1, 2 * I3, rtol=1e-14)
    np.testing.assert_allclose(design.K2, np.diag([0.3, 0.4, 0.5]), rtol=1e-12)
    assert design.residual_321 < 1e-14 and design.residual_322 < 1e-14
    assert design.min_eig_K1 == pytest.approx(2.0) and design.min_eig_K2 == pytest.approx(0.3)
    for K, Q, weight in ((design.K1, MIXED_Q1, 1.0), (design.K2, MIXED_Q2, 2.0)):
        E = residual_blocks(design.T11, design.T12, K, Q, design.R, 3.0, weight)
        assert np.abs(E).max() < 1e-13


def test_gamma_from_the_printed_r_is_table_3_1s():
    """Sect. 3.5.2 finds γ from Eq. (3.26) and the (rounded) printed R: Table 3.1 lists 3.0."""
    design = mixed_h2hinf_design(MIXED_Q1, MIXED_Q2, R=np.diag([4.14, 4.0, 3.86]))
    assert design.gamma == pytest.approx(3.0, abs=2e-3)
    assert design.gamma_source == "Eq. (3.26) from R"
    assert 0 < design.R_mismatch < 2e-3
    assert mixed_gamma_from_r(MIXED_Q1, MIXED_Q2, mixed_r_from_gamma(3.0, MIXED_Q1, MIXED_Q2)) \
        == pytest.approx(3.0, rel=1e-14)


def test_printed_eq_325_leaves_322_unsolved():
    """K2 = K1/2 as printed in (3.25) does not solve (3.22) for the book's own weights."""
    design = mixed_h2hinf_design(MIXED_Q1, MIXED_Q2, gamma=3.0)
    assert algebraic_residual(design.T0, design.K1 / 2, design.R, 3.0, MIXED_Q2, 2.0) > 0.05


def test_mixed_design_names_the_failed_condition():
    with pytest.raises(SynthesisError, match=r"Q1 > Q2 fails.*the other way round"):
        mixed_h2hinf_design(MIXED_Q2, MIXED_Q1, gamma=3.0)      # the book's printed labels
    with pytest.raises(SynthesisError, match=r"Q2 > 0 fails"):
        mixed_h2hinf_design(MIXED_Q1, np.diag([0.1, 0.1, 0.1, 1, 1, 0.0]), gamma=3.0)
    with pytest.raises(SynthesisError, match=r"Eq\. \(3\.21\) is not solved.*same ratio"):
        mixed_h2hinf_design(MIXED_Q1, np.diag([0.15, 0.2, 0.25, 1, 1, 1]), gamma=3.0)
    # Q11ᵀQ22 not symmetric: the cross block of (3.21) cannot hold with a symmetric K1.
    velocity_factor = np.array([[1.0, 3.0], [0.0, 1.0]])
    Q1 = sla.block_diag(np.eye(2), velocity_factor.T @ velocity_factor)
    with pytest.raises(SynthesisError, match=r"Eq\. \(3\.21\) is not solved"):
        mixed_h2hinf_design(Q1, 0.5 * Q1, gamma=3.0)
    with pytest.raises(SynthesisError, match=r"not of the form \(3\.26\)"):
        mixed_h2hinf_design(MIXED_Q1, MIXED_Q2, R=np.diag([4.0, 4.0, 4.0]))
    with pytest.raises(ValueError, match="exactly one of gamma"):
        mixed_h2hinf_design(MIXED_Q1, MIXED_Q2)


# ---------------------------------------------------------------------------- runtime law

def test_law_reduces_to_eq_318_for_scalar_weights():
    eta1, eta2, r, gamma = 2.0, 1.0, 3.5, 2.2
    design = game_hinf_design(gamma, eta1 * I3, eta2 * I3, r * I3)
    nominal = arm()
    law = GameHinfLaw(nominal, design.T0, design.R, dt=1e-3)
    rng = np.random.default_rng(1)
    for _ in range(5):
        m = random_measurement(rng)
        q_err, qd_err = m.q - m.q_ref, m.qd - m.qd_ref
        ratio = eta1 / eta2
        expected = (nominal.mass_matrix(m.q) @ (m.qdd_ref - ratio * qd_err)
                    + nominal.coriolis_matrix(m.q, m.qd) @ (m.qd_ref - ratio * q_err)
                    + nominal.friction_torque(m.qd) + nominal.gravity_torque(m.q)
                    - (ratio * q_err + qd_err) / r)
        np.testing.assert_allclose(law.step(0.0, m).u, expected, rtol=1e-12, atol=1e-12)


def test_closed_loop_is_eq_36_for_non_commuting_t12():
    """M0 ṡ + C0 s = u* + M0 T12 M0⁻¹ δ exactly, δ from Eq. (3.2), for a full T12."""
    rng = np.random.default_rng(2)
    Q1 = np.eye(3) + 0.2 * rng.standard_normal((3, 3))
    Q2 = 1.5 * np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    Q12 = Q1.T @ Q2 - 0.5 * (Q1.T @ Q2 + Q2.T @ Q1)
    design = game_hinf_design(3.0, Q1, Q2, np.diag([2.0, 1.5, 1.0]), Q12)
    assert np.abs(design.T12 - np.diag(np.diag(design.T12))).max() > 0.1
    nominal, robot = arm(), arm(1.3)
    law = GameHinfLaw(nominal, design.T0, design.R, dt=1e-3)
    for _ in range(5):
        m = random_measurement(rng)
        tau = law.step(0.0, m).u
        qdd = robot.forward_dynamics(m.q, m.qd, tau)
        delta = nominal.inverse_dynamics(m.q, m.qd, qdd) - tau                 # Eq. (3.2)
        x_err = np.concatenate([m.q - m.q_ref, m.qd - m.qd_ref])
        s = design.T0[3:] @ x_err
        s_dot = design.T11 @ (m.qd - m.qd_ref) + design.T12 @ (qdd - m.qdd_ref)
        u = -design.gain @ x_err
        M0, C0 = nominal.mass_matrix(m.q), nominal.coriolis_matrix(m.q, m.qd)
        np.testing.assert_allclose(M0 @ s_dot + C0 @ s,
                                   u + M0 @ design.T12 @ np.linalg.solve(M0, delta), atol=1e-10)


def test_mdot_minus_2c_is_skew_symmetric():
    """The property that reduces the Riccati equation (3.11) to (3.13) with P of (3.12)."""
    robot = arm()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, (2, 3))
        h = 1e-6
        m_dot = (robot.mass_matrix(q + h * qd) - robot.mass_matrix(q - h * qd)) / (2 * h)
        N = m_dot - 2 * robot.coriolis_matrix(q, qd)
        assert np.abs(N + N.T).max() < 1e-8


def rk4_hold(robot: PlanarArm, q, qd, tau, dt):
    """One RK4 step of Eq. (3.1) with the torque held over the period."""
    def f(x):
        return np.concatenate([x[3:], robot.forward_dynamics(x[:3], x[3:], tau)])
    x = np.concatenate([q, qd])
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:3], x[3:]


def test_law_tracks_with_an_exact_model():
    """Disturbance-free closed loop with the exact model: the tracking error dies out."""
    design = game_hinf_design(2.2, 2 * I3, I3, 3.5 * I3)
    robot = arm()
    law = GameHinfLaw(robot, design.T0, design.R, dt=2e-3)
    amplitude, omega = np.array([0.4, -0.3, 0.5]), np.array([1.0, 1.5, 2.0])
    q, qd = np.array([0.2, -0.2, 0.1]), np.zeros(3)
    errors = []
    for k in range(2500):
        t = k * law.dt
        m = Measurement(q=q, qd=qd, q_ref=amplitude * np.sin(omega * t),
                        qd_ref=amplitude * omega * np.cos(omega * t),
                        qdd_ref=-amplitude * omega**2 * np.sin(omega * t))
        errors.append(np.abs(m.q - m.q_ref).max())
        q, qd = rk4_hold(robot, q, qd, law.step(t, m).u, law.dt)
    assert max(errors[-250:]) < 0.01 * errors[0]


def test_law_rejects_a_malformed_transformation():
    with pytest.raises(ValueError, match=r"T0 has shape \(4, 4\), expected \(6, 6\)"):
        GameHinfLaw(arm(), np.eye(4), I3, dt=1e-3)
    with pytest.raises(ValueError, match=r"first block row \[I, 0\]"):
        GameHinfLaw(arm(), 2 * np.eye(6), I3, dt=1e-3)
    with pytest.raises(ValueError, match="dt must be"):
        GameHinfLaw(arm(), np.eye(6), I3, dt=0.0)
