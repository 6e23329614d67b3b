"""Adaptive (Sect. 4.2) and neural-network (Sect. 4.3) nonlinear H∞ laws."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from runtime.laws.adaptive import AdaptiveHinfLaw, projection
from runtime.laws.base import Measurement
from runtime.laws.neural import HiddenLayers, NeuralHinfLaw, book_hidden_layers, extended_state
from runtime.robots import PlanarArm
from synth.solvers.game import game_hinf_design

I3 = np.eye(3)
# Sect. 4.4.2: γ = 2, R = 3.6 I, Q = diag(30 I, 30 I), i.e. Q1 = Q2 = sqrt(30) I in Eq. (3.17).
DESIGN = game_hinf_design(2.0, np.sqrt(30) * I3, np.sqrt(30) * I3, 3.6 * I3)
AMPLITUDE, OMEGA = np.array([0.4, -0.3, 0.5]), np.array([1.0, 1.5, 2.0])


def nominal_arm(gravity: float = 9.81) -> PlanarArm:
    return PlanarArm([1.2, 0.9, 0.5], [0.3, 0.25, 0.2], [0.15, 0.12, 0.09],
                     [0.012, 0.008, 0.004], viscous_friction=0.05, gravity=gravity)


def true_arm(mismatch: float = 1.4, payload: float = 0.3, gravity: float = 9.81) -> PlanarArm:
    """The robot: same kinematics, heavier links, more friction and a payload."""
    return nominal_arm(gravity).scaled(mass=mismatch, inertia=mismatch, friction=mismatch) \
        .with_payload(payload)


def reference(t: float):
    return (AMPLITUDE * np.sin(OMEGA * t), AMPLITUDE * OMEGA * np.cos(OMEGA * t),
            -AMPLITUDE * OMEGA**2 * np.sin(OMEGA * t))


def measure(t, q, qd) -> Measurement:
    q_ref, qd_ref, qdd_ref = reference(t)
    return Measurement(q=q, qd=qd, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref)


def random_measurement(rng) -> Measurement:
    q, qd, q_ref, qd_ref, qdd_ref = rng.uniform(-1.0, 1.0, (5, 3))
    return Measurement(q=q, qd=qd, q_ref=q_ref, qd_ref=qd_ref, qdd_ref=qdd_ref)


def rk4(f, x, t, dt):
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def simulate(law, robot: PlanarArm, duration: float, on_step) -> None:
    """The law at its control rate on the robot (torque held over each period, RK4)."""
    q, qd = np.array([0.2, -0.2, 0.1]), np.zeros(3)
    for k in range(round(duration / law.dt)):
        t = k * law.dt
        tau = law.step(t, measure(t, q, qd)).u
        x = rk4(lambda _, x: np.concatenate([x[3:], robot.forward_dynamics(x[:3], x[3:], tau)]),
                np.concatenate([q, qd]), t, law.dt)
        q, qd = x[:3], x[3:]
        on_step(t + law.dt, q, qd)


# ---------------------------------------------------------------------------- projection (4.7)

def test_projection_passes_phi_inside_or_inward():
    theta_hat, phi = np.array([3.0, 4.0]), np.array([1.0, 2.0])
    np.testing.assert_array_equal(projection(theta_hat, phi, 30.0, 1.0), phi)     # 25 ≤ M
    np.testing.assert_array_equal(projection(theta_hat, -phi, 20.0, 10.0), -phi)  # θ̂ᵀΦ ≤ 0


def test_projection_bends_outward_rates():
    theta_hat, phi = np.array([3.0, 4.0]), np.array([1.0, 2.0])          # θ̂ᵀθ̂ = 25, θ̂ᵀΦ = 11
    bent = projection(theta_hat, phi, 20.0, 10.0)
    np.testing.assert_allclose(bent, phi - (25 - 20) * 11 / (10 * 25) * theta_hat)
    on_sphere = projection(theta_hat, phi, 15.0, 10.0)                   # θ̂ᵀθ̂ = M + δ
    assert theta_hat @ on_sphere == pytest.approx(0.0, abs=1e-14)
    assert 0 < theta_hat @ bent < theta_hat @ phi


# ---------------------------------------------------------------------------- adaptive law

def adaptive_law(nominal, M_theta=1e6, delta=1.0, dt=1e-3, theta0=None) -> AdaptiveHinfLaw:
    return AdaptiveHinfLaw(nominal, DESIGN.T0, DESIGN.R, 100.0, M_theta, delta, dt, theta0)


def test_regressor_term_recovers_the_true_model():
    """f0 + Y(θ − θ0) = f(x_e) of Eqs. (4.3)–(4.4): the exact estimate gives the true-model law."""
    nominal, robot = nominal_arm(), true_arm()
    theta_delta = robot.parameter_vector() - nominal.parameter_vector()
    law = adaptive_law(nominal)
    rng = np.random.default_rng(4)
    lam = np.linalg.solve(DESIGN.T12, DESIGN.T11)
    for _ in range(5):
        m = random_measurement(rng)
        q_err, qd_err = m.q - m.q_ref, m.qd - m.qd_ref
        qd_r, qdd_r = m.qd_ref - lam @ q_err, m.qdd_ref - lam @ qd_err
        f_true = (robot.mass_matrix(m.q) @ qdd_r + robot.coriolis_matrix(m.q, m.qd) @ qd_r
                  + robot.friction_torque(m.qd) + robot.gravity_torque(m.q))
        s = DESIGN.T11 @ q_err + DESIGN.T12 @ qd_err
        expected = f_true - np.linalg.solve(DESIGN.T12, np.linalg.solve(DESIGN.R, s))
        np.testing.assert_allclose(law.evaluate(m, theta_delta).torque, expected, atol=1e-12)


def test_lyapunov_function_does_not_increase():
    """V = ½x̃ᵀPx̃ + ½θ̃ᵀSθ̃ (Sect. 4.2, P of Eq. 3.12 on the true model) along the
    disturbance-free closed loop of Eq. (4.6), integrated jointly in continuous time."""
    nominal, robot = nominal_arm(), true_arm()
    theta_delta = robot.parameter_vector() - nominal.parameter_vector()
    law = adaptive_law(nominal)
    p = theta_delta.size

    def f(t, x):
        out = law.evaluate(measure(t, x[:3], x[3:6]), x[6:])
        return np.concatenate([x[3:6], robot.forward_dynamics(x[:3], x[3:6], out.torque),
                               out.theta_rate])

    def lyapunov(t, x):
        q_ref, qd_ref, _ = reference(t)
        x_err = np.concatenate([x[:3] - q_ref, x[3:6] - qd_ref])
        z = DESIGN.T0 @ x_err
        P_middle = sla.block_diag(DESIGN.K, robot.mass_matrix(x[:3]))
        theta_err = theta_delta - x[6:]
        return 0.5 * z @ P_middle @ z + 0.5 * 100.0 * theta_err @ theta_err

    x, dt = np.concatenate([[0.2, -0.2, 0.1], np.zeros(3), np.zeros(p)]), 2e-3
    values = [lyapunov(0.0, x)]
    for k in range(1000):
        x = rk4(f, x, k * dt, dt)
        values.append(lyapunov((k + 1) * dt, x))
    increments = np.diff(values)
    assert increments.max() < 1e-9 * values[0]
    assert values[-1] < 0.9 * values[0]


def test_projection_keeps_the_estimate_in_the_region_under_large_mismatch():
    nominal, robot = nominal_arm(), true_arm(mismatch=3.0, payload=1.0)
    M_theta, delta = 0.05, 0.02
    law = adaptive_law(nominal, M_theta=M_theta, delta=delta, dt=2e-3)
    assert np.sum((robot.parameter_vector() - nominal.parameter_vector())**2) > M_theta + delta
    norms = []
    simulate(law, robot, 2.0, lambda t, q, qd: norms.append(law.theta_hat @ law.theta_hat))
    assert max(norms) <= M_theta + delta + 1e-12
    assert max(norms) > M_theta                      # the projection did act
    assert np.all(np.isfinite(law.theta_hat))


def test_adaptive_step_is_explicit_euler_and_reset_restores_theta0():
    law = adaptive_law(nominal_arm(), dt=1e-3)
    m = random_measurement(np.random.default_rng(5))
    rate = law.evaluate(m, law.theta0).theta_rate
    torque = law.step(0.0, m).u
    np.testing.assert_array_equal(torque, law.evaluate(m, law.theta0).torque)
    np.testing.assert_allclose(law.theta_hat, law.theta0 + 1e-3 * rate, rtol=1e-15)
    law.reset()
    np.testing.assert_array_equal(law.theta_hat, law.theta0)


def test_adaptive_law_rejects_bad_parameters():
    nominal = nominal_arm()
    with pytest.raises(ValueError, match=r"S has shape \(3, 3\), expected \(9, 9\)"):
        AdaptiveHinfLaw(nominal, DESIGN.T0, DESIGN.R, I3, 1.0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="theta0 lies outside the constraint region"):
        adaptive_law(nominal, M_theta=1.0, delta=1.0, theta0=np.ones(9))
    with pytest.raises(ValueError, match="delta must be a finite positive"):
        adaptive_law(nominal, delta=0.0)


# ---------------------------------------------------------------------------- neural law

def test_block_form_equals_per_network_sums():
    """Ξ Θ of Eq. (4.9) from the stacked weights equals the sums of Eq. (4.8), network by network."""
    rng = np.random.default_rng(6)
    n, p = 3, 5
    layers = HiddenLayers(weights=rng.standard_normal((n, p, 5 * n)),
                          biases=rng.standard_normal((n, p)))
    x_e, theta, v = rng.standard_normal(5 * n), rng.standard_normal(n * p), rng.standard_normal(n)
    zeta_rows = []
    for k in range(n):
        zeta_k = [np.tanh(sum(layers.weights[k, i, j] * x_e[j] for j in range(5 * n))
                          + layers.biases[k, i]) for i in range(p)]
        zeta_rows.append(np.array(zeta_k))
    per_network = [sum(zeta_rows[k][i] * theta[k * p + i] for i in range(p)) for k in range(n)]
    Xi = sla.block_diag(*[row[None, :] for row in zeta_rows])                 # (n, n p)
    zeta = layers.features(x_e)
    np.testing.assert_allclose(zeta, np.array(zeta_rows), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(layers.output(zeta, theta), per_network, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(layers.output(zeta, theta), Xi @ theta, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(layers.transpose_output(zeta, v), Xi.T @ v, rtol=1e-12,
                               atol=1e-15)


def test_book_networks_see_psi_of_eq_411():
    m = random_measurement(np.random.default_rng(7))
    psi = (np.sum(m.q - m.q_ref) + np.sum(m.qd - m.qd_ref) - np.sum(m.qdd_ref))
    zeta = book_hidden_layers(3).features(extended_state(m))
    expected = np.tanh(psi + np.array([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5]))
    np.testing.assert_allclose(zeta, np.tile(expected, (3, 1)), rtol=1e-14)


def neural_law(nominal, M_theta=1e6, delta=1.0, dt=1e-3, **kwargs) -> NeuralHinfLaw:
    return NeuralHinfLaw(nominal, DESIGN.T0, DESIGN.R, 10.0, M_theta, delta, dt, **kwargs)


def test_neural_torque_and_rate_match_eq_410():
    nominal = nominal_arm()
    law = neural_law(nominal)
    without_vsc = neural_law(nominal, vsc_gain=0.0)
    adaptive = adaptive_law(nominal)
    rng = np.random.default_rng(8)
    T12_inv = np.linalg.inv(DESIGN.T12)
    for _ in range(5):
        m = random_measurement(rng)
        theta = rng.standard_normal(21)
        x_err = np.concatenate([m.q - m.q_ref, m.qd - m.qd_ref])
        s = DESIGN.T0[3:] @ x_err
        zeta = law.layers.features(extended_state(m))
        Xi = sla.block_diag(*[row[None, :] for row in zeta])
        # With Θ = 0 and no VSC term, Eq. (4.10) is f0 − T12⁻¹R⁻¹s, as (4.6) with θ̂ = 0.
        np.testing.assert_allclose(without_vsc.evaluate(m, np.zeros(21)).torque,
                                   adaptive.evaluate(m, np.zeros(9)).torque, atol=1e-12)
        out = law.evaluate(m, theta)
        expected = (without_vsc.evaluate(m, np.zeros(21)).torque + Xi @ theta
                    - T12_inv @ (2 * np.linalg.norm(x_err) * np.sign(s)))
        np.testing.assert_allclose(out.torque, expected, atol=1e-12)
        np.testing.assert_allclose(out.theta_rate, -Xi.T @ (DESIGN.T12 @ s) / 10.0, atol=1e-14)


def test_neural_law_tracks_and_keeps_theta_in_the_region():
    """A horizontal arm like the book's UARM, doubled masses and a payload; stiffer weights
    than Sect. 4.4.2 (whose gains suit the UARM's much smaller torques)."""
    nominal, robot = nominal_arm(gravity=0.0), true_arm(2.0, 0.5, gravity=0.0)
    design = game_hinf_design(1.0, 5 * I3, I3, 0.5 * I3)
    M_theta, delta = 0.005, 0.001
    law = NeuralHinfLaw(nominal, design.T0, design.R, 1.0, M_theta, delta, 2e-3)
    norms, errors = [], []

    def record(t, q, qd):
        norms.append(law.theta @ law.theta)
        errors.append(np.abs(q - reference(t)[0]).max())

    simulate(law, robot, 3.0, record)
    assert M_theta < max(norms) <= M_theta + delta + 1e-12
    assert max(errors[-250:]) < 0.1 * errors[0]
    law.reset()
    np.testing.assert_array_equal(law.theta, np.zeros(21))


def test_neural_law_rejects_mismatched_layers():
    with pytest.raises(ValueError, match="layers has 2 networks, expected 3"):
        neural_law(nominal_arm(), layers=book_hidden_layers(2))
    with pytest.raises(ValueError, match=r"weights has shape \(3, 7, 10\), expected \(n, p, 5n\)"):
        HiddenLayers(weights=np.zeros((3, 7, 10)), biases=np.zeros((3, 7)))
