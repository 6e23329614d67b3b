"""Simulation loop, reference trajectory, disturbance and indexes against analytic results."""

import numpy as np
import pytest

from runtime.disturbance import GaussianSine
from runtime.indexes import l2_error, torque_effort
from runtime.laws.base import Command, Measurement
from runtime.robots import PlanarArm
from runtime.sim import Scenario, run
from runtime.trajectory import QuinticTrajectory


def test_quintic_boundary_conditions_and_derivatives():
    traj = QuinticTrajectory([0.1, -0.2], [0.5, 0.3], [2.0, 3.0])
    for t in (0.0, -1.0):
        pos, vel, acc = traj(t)
        assert np.allclose(pos, [0.1, -0.2]) and np.allclose(vel, 0) and np.allclose(acc, 0)
    for t in (3.0, 10.0):
        pos, vel, acc = traj(t)
        assert np.allclose(pos, [0.5, 0.3]) and np.allclose(vel, 0) and np.allclose(acc, 0)
    h = 1e-6
    for t in (0.3, 1.1, 1.9, 2.5):
        p_minus, v_minus, _ = traj(t - h)
        p_plus, v_plus, _ = traj(t + h)
        _, vel, acc = traj(t)
        assert np.allclose((p_plus - p_minus) / (2 * h), vel, atol=1e-7)
        assert np.allclose((v_plus - v_minus) / (2 * h), acc, atol=1e-6)
    # midpoint of the 2 s move is exactly halfway by symmetry of the quintic
    assert np.isclose(traj(1.0)[0][0], 0.3)


def test_gaussian_sine_matches_formula():
    dist = GaussianSine([0.02, -0.01], [10, 5], 2.0, [0.6, 0.6])
    t = 1.7
    expected = np.array([0.02, -0.01]) * np.exp(-(t - 2.0) ** 2 / (2 * 0.36)) * np.sin(np.array([10, 5]) * t)
    assert np.allclose(dist(t), expected)


def test_indexes_on_analytic_signals():
    t = np.linspace(0, 2, 2001)
    x = np.column_stack([np.full_like(t, 0.3), np.full_like(t, 0.4)])   # ‖x̃‖ = 0.5
    assert np.isclose(l2_error(t, x, 2.0), 0.5)
    assert np.isclose(l2_error(t, x, 1.0), 0.5)
    tau = np.column_stack([np.sin(np.pi * t), -np.ones_like(t)])        # ∫|sin πt| over [0,2] = 4/π
    assert np.isclose(torque_effort(t, tau, 2.0), 4 / np.pi + 2.0, rtol=1e-5)


class _ExactComputedTorque:
    """Computed torque on the true model: with no disturbance the error must stay at zero."""

    def __init__(self, robot, dt):
        self.robot, self.dt = robot, dt

    def reset(self):
        pass

    def step(self, t, m: Measurement):
        e, ed = m.q_ref - m.q, m.qd_ref - m.qd
        return Command(self.robot.inverse_dynamics(m.q, m.qd, m.qdd_ref + 400 * e + 40 * ed))


def test_exact_model_tracks_reference_to_hold_error():
    """With the exact model, the only tracking error is the torque's zero-order hold: O(dt)."""
    robot = PlanarArm([0.85, 0.85, 0.625], [0.203] * 3, [0.096, 0.096, 0.077], [0.0075, 0.0075, 0.006],
                      viscous_friction=0.02)
    traj = QuinticTrajectory(np.zeros(3), np.deg2rad([-20, 30, -30]), [1.0, 1.0, 1.0])
    errors = []
    for dt in (2e-3, 1e-3):
        result = run(_ExactComputedTorque(robot, dt), robot, Scenario(traj, 1.2, dt))
        errors.append(np.abs(result.q - result.q_ref).max())
    assert errors[1] < 2e-4
    assert 1.6 < errors[0] / errors[1] < 2.5


def test_controller_period_must_be_multiple_of_step():
    robot = PlanarArm([1.0], [1.0], [0.5], [0.1])
    traj = QuinticTrajectory([0.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="multiple"):
        run(_ExactComputedTorque(robot, 1.5e-3), robot, Scenario(traj, 1.0, 1e-3))
