"""Tests of runtime.robots.actuation against references that do not partition M.

The references are a conserved energy under RK4 integration, the Lagrange-multiplier (KKT)
form of the brake constraint solved by scipy, the model's own forward dynamics, and the
momentum and energy balance of a plastic impact.  Every model is seen through
:class:`ProtocolOnly`, so the functions are shown to need nothing beyond RobotModel.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from runtime.robots import PlanarArm, RobotModel
from runtime.robots.actuation import (ACTIVE, FREE, LOCKED, ConstrainedAcceleration,
                                      applied_torque, constrained_dynamics, engage_brakes,
                                      locked_joints)
from tests.unit.integrators import rk4_states

PROTOCOL = ("n", "mass_matrix", "coriolis_matrix", "friction_torque", "gravity_torque",
            "bias_torque", "inverse_dynamics", "forward_dynamics", "kinetic_energy",
            "potential_energy", "linearize")

UARM_LIKE = {
    "links": [
        {"mass": 0.850, "length": 0.203, "com": 0.096, "inertia": 0.0075},
        {"mass": 0.850, "length": 0.203, "com": 0.096, "inertia": 0.0075},
        {"mass": 0.625, "length": 0.203, "com": 0.077, "inertia": 0.0060},
    ],
}


class ProtocolOnly:
    """A robot that exposes the RobotModel members of the wrapped arm and nothing else."""

    def __init__(self, arm):
        self._arm = arm

    def __getattr__(self, name):
        if name not in PROTOCOL:
            raise AttributeError(f"{name} is not part of RobotModel")
        return getattr(self._arm, name)


def random_arm(rng, n) -> ProtocolOnly:
    """A random valid n-link arm with gravity, friction and a payload."""
    lengths = rng.uniform(0.1, 1.0, n)
    return ProtocolOnly(PlanarArm(rng.uniform(0.2, 5.0, n), lengths,
                                  lengths * rng.uniform(0.0, 1.0, n), rng.uniform(0.005, 0.5, n),
                                  viscous_friction=rng.uniform(0.1, 2.0, n), gravity=9.81,
                                  payload=rng.uniform(0.0, 2.0)))


def lock_patterns(n):
    """Every boolean mask of n joints."""
    return [np.array(bits, dtype=bool) for bits in itertools.product([False, True], repeat=n)]


def rk4_swing(model, q, qd, states, commanded, *, dt=1e-3, duration=5.0):
    """Joint angles, velocities and total energies along an RK4 integration under the brakes."""
    locked = locked_joints(states)
    tau = applied_torque(commanded, states)

    def derivative(x):
        n = model.n
        return np.concatenate([x[n:], constrained_dynamics(model, x[:n], x[n:], tau, locked).qdd])

    states_along = rk4_states(derivative, np.concatenate([q, qd]), dt, round(duration / dt))
    n = model.n
    energy = np.array([model.kinetic_energy(s[:n], s[n:]) + model.potential_energy(s[:n])
                       for s in states_along])
    return states_along[:, :n], states_along[:, n:], energy


def kkt_reference(model, q, qd, tau, locked):
    """q̈ and λ of [[M, Jᵀ], [J, 0]] [q̈; λ] = [τ − b; 0], J the rows of the locked joints."""
    n = model.n
    selection = np.eye(n)[locked]
    k = selection.shape[0]
    system = np.block([[model.mass_matrix(q), selection.T], [selection, np.zeros((k, k))]])
    rhs = np.concatenate([tau - model.bias_torque(q, qd), np.zeros(k)])
    solution = scipy.linalg.solve(system, rhs)
    return solution[:n], selection.T @ solution[n:]


def test_protocol_only_wrapper_is_a_robot_model():
    arm = PlanarArm.from_dict(UARM_LIKE)
    assert isinstance(arm, RobotModel)
    assert all(hasattr(RobotModel, name) for name in PROTOCOL)
    with pytest.raises(AttributeError):
        ProtocolOnly(arm).regressor


# ---------------------------------------------------------------- a free joint swings


# RK4's energy drift is O(dt⁴).  With gravity the free links whirl at up to 15 rad/s, and the
# 8.4e-9 drift measured there at dt = 1 ms falls 16-fold at dt = 0.5 ms: truncation, hence 5e-8.
@pytest.mark.parametrize("states, gravity, duration, rtol", [
    ((LOCKED, FREE, LOCKED), 0.0, 5.0, 1e-8),
    ((LOCKED, FREE, FREE), 0.0, 2.0, 1e-8),
    ((LOCKED, FREE, FREE), 9.81, 2.0, 5e-8),
])
def test_free_joints_of_a_braked_arm_conserve_energy(states, gravity, duration, rtol):
    """Frictionless: the brakes do no work, so T + V is constant; locked joints never move."""
    model = ProtocolOnly(PlanarArm.from_dict({**UARM_LIKE, "gravity": gravity}))
    states = np.array(states)
    locked = locked_joints(states)
    q0 = np.array([0.3, -0.5, 0.8])
    qd0 = engage_brakes(model, q0, np.array([0.7, 2.0, -1.5]), locked)
    assert np.all(qd0[~locked] != 0.0)
    q, qd, energy = rk4_swing(model, q0, qd0, states, commanded=np.array([1.5, 4.0, -2.0]),
                              duration=duration)
    assert np.all(qd[:, locked] == 0.0)
    assert np.all(q[:, locked] == q0[locked])
    assert np.ptp(q[:, 1]) > 1.0  # the free joint really swings
    np.testing.assert_allclose(energy, energy[0], rtol=rtol)


# ---------------------------------------------------------------- holding torque


@pytest.mark.parametrize("n", [2, 3, 4])
def test_constrained_dynamics_matches_lagrange_multipliers(n):
    rng = np.random.default_rng(100 + n)
    for locked in lock_patterns(n):
        for _ in range(3):
            model = random_arm(rng, n)
            q = rng.uniform(-np.pi, np.pi, n)
            qd = np.where(locked, 0.0, rng.uniform(-2.0, 2.0, n))
            tau = rng.uniform(-10.0, 10.0, n)
            motion = constrained_dynamics(model, q, qd, tau, locked)
            qdd, constraint_force = kkt_reference(model, q, qd, tau, locked)
            assert isinstance(motion, ConstrainedAcceleration)
            assert np.all(motion.qdd[locked] == 0.0)
            assert np.all(motion.holding[~locked] == 0.0)
            scale = np.linalg.norm(tau - model.bias_torque(q, qd))
            np.testing.assert_allclose(motion.holding, -constraint_force, rtol=0,
                                       atol=1e-10 * scale)
            np.testing.assert_allclose(motion.qdd, qdd, rtol=0,
                                       atol=1e-10 * max(np.linalg.norm(qdd), 1.0))


@pytest.mark.parametrize("n", [1, 3, 5])
def test_nothing_locked_is_forward_dynamics_and_everything_locked_holds_the_net_torque(n):
    rng = np.random.default_rng(n)
    model = random_arm(rng, n)
    q, qd, tau = rng.uniform(-2.0, 2.0, (3, n))
    free = constrained_dynamics(model, q, qd, tau, np.zeros(n, dtype=bool))
    np.testing.assert_array_equal(free.qdd, model.forward_dynamics(q, qd, tau))
    np.testing.assert_array_equal(free.holding, np.zeros(n))
    at_rest = np.zeros(n)
    held = constrained_dynamics(model, q, at_rest, tau, np.ones(n, dtype=bool))
    np.testing.assert_array_equal(held.qdd, np.zeros(n))
    np.testing.assert_array_equal(held.holding, -(tau - model.bias_torque(q, at_rest)))


# ---------------------------------------------------------------- brakes engaging


@pytest.mark.parametrize("n", [2, 3, 4])
def test_engaging_brakes_is_a_plastic_impact(n):
    rng = np.random.default_rng(200 + n)
    for locked in lock_patterns(n):
        model = random_arm(rng, n)
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-3.0, 3.0, n)
        qd_plus = engage_brakes(model, q, qd, locked)
        mass = model.mass_matrix(q)
        assert np.all(qd_plus[locked] == 0.0)
        np.testing.assert_allclose((mass @ qd_plus)[~locked], (mass @ qd)[~locked], rtol=1e-12,
                                   atol=1e-12 * np.linalg.norm(mass @ qd))
        jump = qd - qd_plus
        energy_loss = model.kinetic_energy(q, qd) - model.kinetic_energy(q, qd_plus)
        assert energy_loss >= 0.0
        np.testing.assert_allclose(energy_loss, 0.5 * jump @ mass @ jump, rtol=1e-10,
                                   atol=1e-14 * model.kinetic_energy(q, qd))
        np.testing.assert_array_equal(engage_brakes(model, q, qd_plus, locked), qd_plus)


# ---------------------------------------------------------------- applied torque


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 6).flatmap(lambda n: st.tuples(
    arrays(float, n, elements=st.floats(-1e6, 1e6)),
    arrays(np.int64, n, elements=st.sampled_from([ACTIVE, FREE, LOCKED])))))
def test_free_joints_get_no_torque_and_the_others_their_command(case):
    commanded, states = case
    applied = applied_torque(commanded, states)
    assert np.all(applied[states == FREE] == 0.0)
    np.testing.assert_array_equal(applied[states != FREE], commanded[states != FREE])


# ---------------------------------------------------------------- input checks


def test_wrong_shapes_masks_and_codes_are_refused():
    model = ProtocolOnly(PlanarArm.from_dict(UARM_LIKE))
    zeros = np.zeros(3)
    mask = np.array([True, False, False])
    with pytest.raises(ValueError, match=r"qd has shape \(2,\), expected \(3,\)"):
        constrained_dynamics(model, zeros, np.zeros(2), zeros, mask)
    with pytest.raises(ValueError, match="locked must be a boolean mask of shape"):
        constrained_dynamics(model, zeros, zeros, zeros, np.array([LOCKED, ACTIVE, ACTIVE]))
    with pytest.raises(ValueError, match="locked must be a boolean mask of shape"):
        engage_brakes(model, zeros, zeros, mask[:2])
    with pytest.raises(ValueError, match="qd must be 0 at the locked joints"):
        constrained_dynamics(model, zeros, np.array([0.1, 0.0, 0.0]), zeros, mask)
    with pytest.raises(ValueError, match="states must hold only"):
        applied_torque(zeros, np.array([0, 1, 3]))
    with pytest.raises(ValueError, match="states must be integer codes of shape"):
        applied_torque(zeros, np.array([0.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match="states must be integer codes of shape"):
        locked_joints(np.array([True, False]))
