"""Tests of runtime.robots against references derived independently of its closed forms.

The reference is a loop-by-loop forward kinematics of every centre of mass (and the payload),
differentiated in time by the complex step, which gives velocities exact to rounding without
any of the module's algebra.  From it come the reference kinetic and potential energies, the
Lagrangian, the mass matrix (by polarization of the quadratic form), the Christoffel symbols
(by finite differences of that mass matrix) and the Euler–Lagrange torques (by finite
differences of the Lagrangian).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import runtime.stored
from runtime.artifact import Group
from runtime.errors import ArtifactError
from runtime.robots import (MODELS, Linearization, PlanarArm, RobotModel, closed_chain,
                            planar_arm, robot_from_group, robot_to_group)
from tests.unit.integrators import rk4_states

UARM = {
    "links": [
        {"mass": 0.850, "length": 0.203, "com": 0.096, "inertia": 0.0075},
        {"mass": 0.850, "length": 0.203, "com": 0.096, "inertia": 0.0075},
        {"mass": 0.625, "length": 0.203, "com": 0.077, "inertia": 0.0060},
    ],
    "gravity": 0.0,
}

COMPLEX_STEP = 1e-30

seeds = st.integers(min_value=0, max_value=2**32 - 1)
link_counts = st.integers(min_value=1, max_value=5)


# ---------------------------------------------------------------- independent reference


def random_parameters(rng, n, *, gravity=None, friction=True, payload=True, lengths=None):
    """Keyword arguments of a random, physically valid n-link arm."""
    lengths = rng.uniform(0.1, 1.0, n) if lengths is None else np.asarray(lengths)
    return {
        "masses": rng.uniform(0.2, 5.0, n),
        "lengths": lengths,
        "coms": lengths * rng.uniform(0.0, 1.0, n),
        "inertias": rng.uniform(0.005, 0.5, n),
        "viscous_friction": rng.uniform(0.0, 2.0, n) if friction else 0.0,
        "gravity": rng.choice([0.0, 9.81]) if gravity is None else gravity,
        "payload": rng.uniform(0.0, 2.0) if payload else 0.0,
    }


def make_arm(params) -> PlanarArm:
    p = dict(params)
    return PlanarArm(p.pop("masses"), p.pop("lengths"), p.pop("coms"), p.pop("inertias"), **p)


def point_masses(params, q):
    """(mass, (x, y)) of each link's centre of mass and of the payload, by plain trigonometry.

    Works for complex ``q`` so that the complex step can differentiate it.
    """
    points = []
    joint_x, joint_y, angle = 0.0, 0.0, 0.0
    for mass, length, com, qi in zip(params["masses"], params["lengths"], params["coms"], q):
        angle = angle + qi
        points.append((mass, (joint_x + com * np.cos(angle), joint_y + com * np.sin(angle))))
        joint_x = joint_x + length * np.cos(angle)
        joint_y = joint_y + length * np.sin(angle)
    points.append((params["payload"], (joint_x, joint_y)))
    return points


def reference_kinetic_energy(params, q, qd):
    """T = Σ ½ m |ċ|² + Σ ½ I ω², ċ by complex-step differentiation of the positions along q̇.

    ``q``, ``q̇`` of shape (n,) give T at one state; of shape (n, k), T at each of k states
    (one per column), by the same element-wise arithmetic.
    """
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    moving = point_masses(params, q + 1j * COMPLEX_STEP * qd)
    translational = sum(0.5 * mass * ((x.imag / COMPLEX_STEP) ** 2 + (y.imag / COMPLEX_STEP) ** 2)
                        for mass, (x, y) in moving)
    link_rates = np.cumsum(qd, axis=0)  # each link turns at the sum of the joint rates below it
    inertias = np.asarray(params["inertias"], float).reshape((-1,) + (1,) * (qd.ndim - 1))
    rotational = 0.5 * np.sum(inertias * link_rates**2, axis=0)
    return translational + (float(rotational) if qd.ndim == 1 else rotational)


def reference_potential_energy(params, q):
    return sum(params["gravity"] * mass * y for mass, (_, y) in point_masses(params, q))


def reference_energies(params, states):
    """T + V at each row (q, q̇) of ``states``, all rows evaluated at once."""
    n = len(params["masses"])
    q, qd = states[:, :n].T, states[:, n:].T
    return reference_kinetic_energy(params, q, qd) + reference_potential_energy(params, q)


def reference_lagrangian(params, q, qd):
    return reference_kinetic_energy(params, q, qd) - reference_potential_energy(params, q)


def central_derivative(f, h):
    """Fourth-order central difference of a scalar or array function of one variable at 0."""
    return (f(-2 * h) - 8 * f(-h) + 8 * f(h) - f(2 * h)) / (12 * h)


def reference_mass_matrix(params, q):
    """M from T(q, ·) by polarization; exact because T is a quadratic form in q̇."""
    n = len(q)
    eye = np.eye(n)
    diagonal = [reference_kinetic_energy(params, q, eye[i]) for i in range(n)]
    mass = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            mass[i, j] = (reference_kinetic_energy(params, q, eye[i] + eye[j])
                          - diagonal[i] - diagonal[j]) if i != j else 2 * diagonal[i]
    return mass


def reference_coriolis_matrix(params, q, qd):
    """C_kj = Σ_l Γ_kjl q̇_l with Γ_kjl = ½ (∂_l M_kj + ∂_j M_kl − ∂_k M_jl)."""
    n = len(q)
    eye = np.eye(n)
    dmass = np.array([central_derivative(lambda s: reference_mass_matrix(params, q + s * eye[l]),
                                         1e-3) for l in range(n)])  # dmass[l] = ∂M/∂q_l
    christoffel = 0.5 * (np.einsum("lkj->kjl", dmass) + np.einsum("jkl->kjl", dmass)
                         - np.einsum("kjl->kjl", dmass))
    return christoffel @ qd


def reference_gravity_torque(params, q):
    n = len(q)
    eye = np.eye(n)
    return np.array([central_derivative(lambda s: reference_potential_energy(params, q + s * eye[k]),
                                        1e-3) for k in range(n)])


def euler_lagrange_torque(params, q, qd, qdd):
    """τ = d/dt ∂L/∂q̇ − ∂L/∂q + F(q̇), all derivatives by finite differences of L."""
    n = len(q)
    eye = np.eye(n)

    def momentum(q_, qd_):
        # L is quadratic in q̇, so this central difference is exact for any step.
        return np.array([(reference_lagrangian(params, q_, qd_ + 0.5 * eye[k])
                          - reference_lagrangian(params, q_, qd_ - 0.5 * eye[k])) for k in range(n)])

    # Along the trajectory q(t) = q + t q̇ + ½ t² q̈, which has velocity q̇ and acceleration q̈.
    momentum_rate = central_derivative(
        lambda t: momentum(q + t * qd + 0.5 * t * t * qdd, qd + t * qdd), 1e-3)
    generalized_force = np.array([central_derivative(
        lambda s: reference_lagrangian(params, q + s * eye[k], qd), 1e-3) for k in range(n)])
    friction = np.broadcast_to(params["viscous_friction"], (n,)) * qd
    return momentum_rate - generalized_force + friction


def reference_model(params, q, qd, v, a):
    """M(q) a + C(q, q̇) v + F(q̇) + G(q) from the reference M, C and G."""
    n = len(q)
    return (reference_mass_matrix(params, q) @ a + reference_coriolis_matrix(params, q, qd) @ v
            + np.broadcast_to(params["viscous_friction"], (n,)) * qd
            + reference_gravity_torque(params, q))


def random_state(rng, n, count=2):
    return [rng.uniform(-math.pi, math.pi, n)] + [rng.normal(0.0, 1.5, n) for _ in range(count - 1)]


def rk4_trajectory(arm, q, qd, dt, steps):
    """States (q, q̇) of the unforced arm by classical Runge–Kutta."""
    zero = np.zeros(arm.n)

    def rate(state):
        return np.concatenate([state[arm.n:], arm.forward_dynamics(state[:arm.n], state[arm.n:],
                                                                   zero)])

    return rk4_states(rate, np.concatenate([q, qd]), dt, steps)


def energy_scale(params, q, qd):
    """Initial kinetic energy plus the largest |V| over all poses.

    The yardstick for energy drift: with gravity the total energy itself may be near zero.
    """
    reach = np.cumsum(np.concatenate([[0.0], params["lengths"]]))
    largest_potential = params["gravity"] * (
        np.sum(params["masses"] * (reach[:-1] + params["coms"])) + params["payload"] * reach[-1])
    return reference_kinetic_energy(params, q, qd) + largest_potential


def relative_error(actual, expected):
    return np.max(np.abs(np.asarray(actual) - expected)) / max(np.max(np.abs(expected)), 1e-12)


# ---------------------------------------------------------------- mass matrix and Lagrangian


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=link_counts)
def test_kinetic_energy_matches_centre_of_mass_velocities(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    arm = make_arm(params)
    q, qd = random_state(rng, n)
    expected = reference_kinetic_energy(params, q, qd)
    assert 0.5 * qd @ arm.mass_matrix(q) @ qd == pytest.approx(expected, rel=1e-12)
    assert arm.kinetic_energy(q, qd) == pytest.approx(expected, rel=1e-12)
    assert arm.potential_energy(q) == pytest.approx(reference_potential_energy(params, q),
                                                    rel=1e-12, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=link_counts)
def test_mass_matrix_is_the_hessian_of_kinetic_energy(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    q = random_state(rng, n, count=1)[0]
    mass = make_arm(params).mass_matrix(q)
    np.testing.assert_allclose(mass, reference_mass_matrix(params, q), rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(mass)))
    np.testing.assert_array_equal(mass, mass.T)
    assert np.all(np.linalg.eigvalsh(mass) > 0)


@settings(max_examples=30, deadline=None)
@given(seed=seeds, n=link_counts)
def test_inverse_dynamics_matches_euler_lagrange_equations(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    q, qd, qdd = random_state(rng, n, count=3)
    tau = make_arm(params).inverse_dynamics(q, qd, qdd)
    assert relative_error(tau, euler_lagrange_torque(params, q, qd, qdd)) < 1e-6


@settings(max_examples=30, deadline=None)
@given(seed=seeds, n=link_counts)
def test_coriolis_matrix_is_the_christoffel_form(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    q, qd = random_state(rng, n)
    arm = make_arm(params)
    expected = reference_coriolis_matrix(params, q, qd)
    # Scaled by |M| |q̇|, the size C can reach (a one-link arm's C is zero).
    scale = np.max(np.abs(arm.mass_matrix(q))) * np.max(np.abs(qd))
    np.testing.assert_allclose(arm.coriolis_matrix(q, qd), expected, rtol=0, atol=1e-8 * scale)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_mass_matrix_rate_minus_twice_coriolis_is_skew_symmetric(n, seed):
    rng = np.random.default_rng(seed)
    arm = make_arm(random_parameters(rng, n))
    q, qd = random_state(rng, n)
    # Ṁ along the motion q(t) = q + t q̇.
    mass_rate = central_derivative(lambda t: arm.mass_matrix(q + t * qd), 1e-3)
    residual = mass_rate - 2 * arm.coriolis_matrix(q, qd)
    scale = np.max(np.abs(arm.mass_matrix(q))) * np.max(np.abs(qd))
    np.testing.assert_allclose(residual + residual.T, 0.0, atol=1e-9 * scale)


# ---------------------------------------------------------------- energy


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_free_frictionless_arm_conserves_energy(seed, gravity):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, 3, gravity=gravity, friction=False)
    arm = make_arm(params)
    q, qd = random_state(rng, 3)
    # RK4's energy error scales as dt⁴; falling heavy links reach ~30 rad/s, hence the step.
    states = rk4_trajectory(arm, q, qd, dt=5e-4, steps=6000)
    energy = reference_energies(params, states)
    assert np.max(np.abs(energy - energy[0])) < 1e-8 * energy_scale(params, q, qd)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("gravity", [0.0, 9.81])
def test_friction_dissipates_energy(seed, gravity):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, 3, gravity=gravity, friction=True)
    arm = make_arm(params)
    q, qd = random_state(rng, 3)
    dt = 1e-3
    states = rk4_trajectory(arm, q, qd, dt=dt, steps=2000)
    energy = reference_energies(params, states)
    assert np.all(np.diff(energy) <= 1e-12 * energy_scale(params, q, qd))
    assert energy[-1] < energy[0]
    # dE/dt = −q̇ᵀ diag(f_v) q̇: the loss equals the dissipated work (trapezoid rule).
    power = np.sum(params["viscous_friction"] * states[:, 3:] ** 2, axis=1)
    dissipated = dt * (np.sum(power) - 0.5 * (power[0] + power[-1]))
    assert energy[0] - energy[-1] == pytest.approx(dissipated, rel=1e-5)


# ---------------------------------------------------------------- kinematics


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=link_counts)
def test_jacobian_matches_finite_differences_of_tip_pose(seed, n):
    rng = np.random.default_rng(seed)
    arm = make_arm(random_parameters(rng, n))
    q = random_state(rng, n, count=1)[0]
    eye = np.eye(n)
    expected = np.column_stack([central_derivative(lambda s: arm.tip_pose(q + s * eye[j]), 1e-4)
                                for j in range(n)])
    np.testing.assert_allclose(arm.jacobian(q), expected, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(seed=seeds, n=link_counts)
def test_tip_pose_is_last_joint_position(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    arm = make_arm(params)
    q = random_state(rng, n, count=1)[0]
    positions = arm.joint_positions(q)
    assert positions.shape == (n + 1, 2)
    np.testing.assert_array_equal(positions[0], [0.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(np.diff(positions, axis=0), axis=1),
                               params["lengths"], rtol=1e-12)
    _, (tip_x, tip_y) = point_masses(params, q)[-1]
    np.testing.assert_allclose(arm.tip_pose(q), [tip_x, tip_y, np.sum(q)], atol=1e-12)


def test_joint_positions_of_straight_and_right_angled_arms():
    arm = PlanarArm([1.0, 1.0, 1.0], [0.5, 0.3, 0.2], [0.25, 0.15, 0.1], [0.01, 0.01, 0.01])
    np.testing.assert_allclose(arm.joint_positions([0.0, 0.0, 0.0]),
                               [[0, 0], [0.5, 0], [0.8, 0], [1.0, 0]], atol=1e-15)
    np.testing.assert_allclose(arm.joint_positions([math.pi / 2, 0.0, 0.0]),
                               [[0, 0], [0, 0.5], [0, 0.8], [0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(arm.joint_positions([0.0, math.pi / 2, 0.0]),
                               [[0, 0], [0.5, 0], [0.5, 0.3], [0.5, 0.5]], atol=1e-15)
    np.testing.assert_allclose(arm.joint_positions([0.0, math.pi / 2, -math.pi / 2]),
                               [[0, 0], [0.5, 0], [0.5, 0.3], [0.7, 0.3]], atol=1e-15)
    np.testing.assert_allclose(arm.tip_pose([0.0, math.pi / 2, -math.pi / 2]), [0.7, 0.3, 0.0],
                               atol=1e-15)
    # Straight arm: only the y row of the Jacobian moves, by the reach beyond each joint.
    np.testing.assert_allclose(arm.jacobian([0.0, 0.0, 0.0]),
                               [[0, 0, 0], [1.0, 0.5, 0.2], [1, 1, 1]], atol=1e-15)


# ---------------------------------------------------------------- analytic one-link case


@pytest.mark.parametrize("q", [-2.0, 0.0, 0.7, math.pi / 2])
@pytest.mark.parametrize("payload", [0.0, 0.4])
def test_one_link_pendulum_closed_form(q, payload):
    m, l, lc, inertia, g, f = 1.3, 0.6, 0.25, 0.02, 9.81, 0.15
    arm = PlanarArm([m], [l], [lc], [inertia], viscous_friction=f, gravity=g, payload=payload)
    joint_inertia = inertia + m * lc**2 + payload * l**2
    np.testing.assert_allclose(arm.mass_matrix([q]), [[joint_inertia]], rtol=1e-14)
    np.testing.assert_allclose(arm.coriolis_matrix([q], [2.0]), [[0.0]], atol=1e-15)
    np.testing.assert_allclose(arm.gravity_torque([q]), [(m * lc + payload * l) * g * math.cos(q)],
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(arm.friction_torque([2.0]), [2.0 * f])
    tau = 0.3
    expected_acceleration = (tau - f * 2.0 - (m * lc + payload * l) * g * math.cos(q)) / joint_inertia
    np.testing.assert_allclose(arm.forward_dynamics([q], [2.0], [tau]), [expected_acceleration],
                               rtol=1e-13, atol=1e-13)


# ---------------------------------------------------------------- linearization, Sect. 6.3

FD_STEP = 1e-5


def state_derivative(arm, x, tau):
    n = arm.n
    return np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], tau)])


def central_jacobian(f, x, h):
    """∂f/∂x by second-order central differences, one column per coordinate."""
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(x.size)])


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("seed", range(5))
def test_linearize_matches_central_differences_of_forward_dynamics(n, seed):
    """At h = 1e-5 the central-difference error h² |f‴| / 6 + ε |f| / h is below 1e-9 relative
    (7e-10 at worst over these cases), so 1e-6 bounds it and still catches any wrong term."""
    rng = np.random.default_rng(1000 * n + seed)
    arm = make_arm(random_parameters(rng, n, gravity=9.81))
    q, qd, tau = random_state(rng, n, count=3)
    tau = 5.0 * tau
    x = np.concatenate([q, qd])
    linear = arm.linearize(q, qd, tau)
    assert isinstance(linear, Linearization)
    assert linear.A.shape == (2 * n, 2 * n) and linear.B.shape == (2 * n, n)
    a = central_jacobian(lambda x_: state_derivative(arm, x_, tau), x, FD_STEP)
    b = central_jacobian(lambda t: state_derivative(arm, x, t), tau, FD_STEP)
    np.testing.assert_allclose(linear.A, a, rtol=1e-6, atol=1e-6 * np.max(np.abs(a)))
    np.testing.assert_allclose(linear.B, b, rtol=1e-6, atol=1e-6 * np.max(np.abs(b)))
    np.testing.assert_array_equal(linear.A[:n], np.hstack([np.zeros((n, n)), np.eye(n)]))
    np.testing.assert_array_equal(linear.B[:n], np.zeros((n, n)))


@pytest.mark.parametrize("q", [-2.0, 0.0, 0.7, math.pi / 2])
def test_linearize_one_link_pendulum_by_hand(q):
    """q̈ = (τ − f q̇ − g β cos q) / δ, so ∂q̈/∂q = g β sin q / δ, ∂q̈/∂q̇ = −f/δ, ∂q̈/∂τ = 1/δ."""
    m, l, lc, inertia, g, f, payload = 1.3, 0.6, 0.25, 0.02, 9.81, 0.15, 0.4
    arm = PlanarArm([m], [l], [lc], [inertia], viscous_friction=f, gravity=g, payload=payload)
    joint_inertia = inertia + m * lc**2 + payload * l**2
    first_moment = m * lc + payload * l
    linear = arm.linearize([q], [2.0], [0.3])
    np.testing.assert_allclose(
        linear.A, [[0.0, 1.0], [g * first_moment * math.sin(q) / joint_inertia, -f / joint_inertia]],
        rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linear.B, [[0.0], [1.0 / joint_inertia]], rtol=1e-14)


def test_linearize_rejects_wrong_shapes():
    arm = PlanarArm.from_dict(UARM)
    with pytest.raises(ValueError, match=r"tau has shape \(2,\), expected \(3,\)"):
        arm.linearize(np.zeros(3), np.zeros(3), np.zeros(2))


# ---------------------------------------------------------------- protocol and storage


def test_registry_names_its_modules_and_the_arm_is_a_robot_model():
    assert dict(MODELS) == {"planar_arm": planar_arm, "closed_chain": closed_chain}
    for name, module in MODELS.items():
        assert module.NAME == name
        assert {"MODEL", "to_group", "from_group"} <= set(vars(module))
    assert isinstance(PlanarArm.from_dict(UARM), RobotModel)


def test_stored_arm_round_trips_through_the_registry():
    rng = np.random.default_rng(7)
    arm = make_arm(random_parameters(rng, 4, gravity=9.81))
    group = robot_to_group(arm)
    assert group.attrs["model"] == "planar_arm"
    assert robot_from_group(group).to_dict() == arm.to_dict()
    assert runtime.stored.robot_to_group is robot_to_group
    assert runtime.stored.robot_from_group is robot_from_group


def test_stored_robot_of_unknown_model_or_class_is_refused():
    group = robot_to_group(PlanarArm.from_dict(UARM))
    group.attrs["model"] = "scara"
    with pytest.raises(ArtifactError, match="model 'scara'; expected one of"):
        robot_from_group(group)
    with pytest.raises(ArtifactError, match="robot group is missing"):
        robot_from_group(np.zeros(3))
    group = robot_to_group(PlanarArm.from_dict(UARM))
    del group.items["coms"]
    with pytest.raises(ArtifactError, match="robot dataset 'coms'"):
        robot_from_group(group)
    with pytest.raises(TypeError, match="no robot model stores Group"):
        robot_to_group(Group())


# ---------------------------------------------------------------- linear parameterization


@settings(max_examples=30, deadline=None)
@given(seed=seeds, n=link_counts)
def test_regressor_times_parameters_is_the_model(seed, n):
    rng = np.random.default_rng(seed)
    params = random_parameters(rng, n)
    arm = make_arm(params)
    q, qd, v, a = random_state(rng, n, count=4)
    regressor = arm.regressor(q, qd, v, a)
    theta = arm.parameter_vector()
    assert regressor.shape == (n, theta.size) == (n, len(arm.parameter_names))
    expected = reference_model(params, q, qd, v, a)
    assert relative_error(regressor @ theta, expected) < 1e-8
    # The same identity with the model's own terms must hold to rounding.
    direct = (arm.mass_matrix(q) @ a + arm.coriolis_matrix(q, qd) @ v + arm.friction_torque(qd)
              + arm.gravity_torque(q))
    assert relative_error(regressor @ theta, direct) < 1e-12


@settings(max_examples=30, deadline=None)
@given(seed=seeds, n=link_counts)
def test_regressor_maps_parameter_error_to_model_error(seed, n):
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.1, 1.0, n)
    gravity = rng.choice([0.0, 9.81])
    first = random_parameters(rng, n, gravity=gravity, lengths=lengths)
    second = random_parameters(rng, n, gravity=gravity, lengths=lengths)
    arm1, arm2 = make_arm(first), make_arm(second)
    q, qd, v, a = random_state(rng, n, count=4)
    regressor = arm1.regressor(q, qd, v, a)
    # Y depends on the kinematics and g only, which the two arms share.
    np.testing.assert_allclose(arm2.regressor(q, qd, v, a), regressor, rtol=0, atol=1e-15)
    expected = reference_model(first, q, qd, v, a) - reference_model(second, q, qd, v, a)
    scale = np.max(np.abs(reference_model(first, q, qd, v, a)))
    difference = regressor @ (arm1.parameter_vector() - arm2.parameter_vector())
    np.testing.assert_allclose(difference, expected, rtol=0, atol=1e-8 * scale)


def test_parameter_vector_folds_payload_into_outboard_terms():
    m1, m2, l1, l2, lc1, lc2, i1, i2, payload = 2.0, 1.5, 0.5, 0.4, 0.2, 0.1, 0.03, 0.02, 0.7
    arm = PlanarArm([m1, m2], [l1, l2], [lc1, lc2], [i1, i2], viscous_friction=[0.1, 0.2],
                    payload=payload)
    outboard1 = m2 + payload  # link 1 carries link 2 and the payload at its tip
    expected = [i1 + m1 * lc1**2 + l1**2 * outboard1, m1 * lc1 + l1 * outboard1, 0.1,
                i2 + m2 * lc2**2 + l2**2 * payload, m2 * lc2 + l2 * payload, 0.2]
    np.testing.assert_allclose(arm.parameter_vector(), expected, rtol=1e-14)
    assert arm.parameter_names == ("link1_joint_inertia", "link1_first_moment",
                                   "joint1_viscous_friction", "link2_joint_inertia",
                                   "link2_first_moment", "joint2_viscous_friction")


# ---------------------------------------------------------------- construction


def test_dict_round_trip_and_copies():
    arm = PlanarArm.from_dict({**UARM, "viscous_friction": [0.1, 0.2, 0.3], "gravity": 9.81,
                               "payload": 0.25})
    data = arm.to_dict()
    assert PlanarArm.from_dict(data).to_dict() == data
    assert all(type(value) is float for link in data["links"] for value in link.values())
    assert data["viscous_friction"] == [0.1, 0.2, 0.3]
    scaled = arm.scaled(mass=1.2, inertia=0.8, friction=0.5)
    np.testing.assert_allclose(scaled.masses, 1.2 * arm.masses)
    np.testing.assert_allclose(scaled.inertias, 0.8 * arm.inertias)
    np.testing.assert_allclose(scaled.viscous_friction, 0.5 * arm.viscous_friction)
    np.testing.assert_array_equal(scaled.lengths, arm.lengths)
    assert (scaled.payload, scaled.gravity) == (arm.payload, arm.gravity)
    heavier = arm.with_payload(1.0)
    assert heavier.payload == 1.0 and arm.payload == 0.25
    np.testing.assert_array_equal(PlanarArm.from_dict(UARM).viscous_friction, [0.0, 0.0, 0.0])


def test_parameters_are_read_only():
    arm = PlanarArm.from_dict(UARM)
    masses = [0.85, 0.85, 0.625]
    for array in (arm.masses, arm.lengths, arm.coms, arm.inertias, arm.viscous_friction):
        with pytest.raises(ValueError):
            array[0] = 1.0
    with pytest.raises(AttributeError):
        arm.gravity = 9.81
    np.testing.assert_array_equal(arm.masses, masses)


def test_constructor_copies_its_inputs():
    masses = np.array([1.0, 2.0])
    arm = PlanarArm(masses, [1.0, 1.0], [0.5, 0.5], [0.1, 0.1])
    masses[0] = 100.0
    assert arm.masses[0] == 1.0


GOOD = {"masses": [1.0, 1.0], "lengths": [0.5, 0.5], "coms": [0.2, 0.2], "inertias": [0.1, 0.1]}


@pytest.mark.parametrize("change, field", [
    ({"masses": [-1.0, 1.0]}, "masses"),
    ({"masses": [0.0, 1.0]}, "masses"),
    ({"lengths": [0.5, 0.5, 0.5]}, "lengths"),
    ({"coms": [0.2]}, "coms"),
    ({"inertias": [0.1, float("nan")]}, "inertias"),
    ({"lengths": [0.5, float("inf")]}, "lengths"),
    ({"inertias": [0.1, -0.1]}, "inertias"),
    ({"coms": [0.6, 0.2]}, "coms"),
    ({"coms": [-0.1, 0.2]}, "coms"),
    ({"masses": []}, "masses"),
    ({"masses": [[1.0, 1.0]]}, "masses"),
    ({"viscous_friction": [0.1, -0.1]}, "viscous_friction"),
    ({"viscous_friction": [0.1, 0.1, 0.1]}, "viscous_friction"),
    ({"viscous_friction": float("nan")}, "viscous_friction"),
    ({"gravity": -9.81}, "gravity"),
    ({"gravity": float("nan")}, "gravity"),
    ({"payload": -0.1}, "payload"),
    ({"payload": "heavy"}, "payload"),
    ({"masses": [1e300, 1.0]}, "masses"),          # M(q) would overflow to inf
    ({"payload": 2e6}, "payload"),
])
def test_invalid_parameters_are_rejected_by_name(change, field):
    with pytest.raises(ValueError, match=field):
        make_arm({**GOOD, **change})


@pytest.mark.parametrize("data, field", [
    ({"links": []}, "links"),
    ({}, "links"),
    ({"links": [{"mass": 1.0, "length": 0.5, "com": 0.2}]}, "inertia"),
    ({"links": [{"mass": 1.0, "length": 0.5, "com": 0.2, "inertia": 0.1, "colour": 1}]}, "colour"),
    ({"links": [{"mass": float("nan"), "length": 0.5, "com": 0.2, "inertia": 0.1}]},
     r"links\[0\]\.mass"),
    ({**UARM, "gravty": 9.81}, "gravty"),
])
def test_invalid_dicts_are_rejected_by_name(data, field):
    with pytest.raises(ValueError, match=field):
        PlanarArm.from_dict(data)


def test_state_of_the_wrong_size_is_rejected():
    arm = PlanarArm.from_dict(UARM)
    with pytest.raises(ValueError, match="q has shape"):
        arm.mass_matrix([0.0, 0.0])
    with pytest.raises(ValueError, match="tau has shape"):
        arm.forward_dynamics(np.zeros(3), np.zeros(3), np.zeros(4))


@pytest.mark.parametrize("kwargs", [{"mass": 0.0}, {"inertia": -1.0}, {"friction": -0.5}])
def test_invalid_scale_factors_are_rejected(kwargs):
    with pytest.raises(ValueError, match="scale factors"):
        PlanarArm.from_dict(UARM).scaled(**kwargs)


# ---------------------------------------------------------------- UARM


@settings(max_examples=50, deadline=None)
@given(seed=seeds)
def test_uarm_mass_matrix_is_positive_definite_and_horizontal(seed):
    rng = np.random.default_rng(seed)
    arm = PlanarArm.from_dict(UARM)
    q, qd = random_state(rng, 3)
    mass = arm.mass_matrix(q)
    np.testing.assert_array_equal(mass, mass.T)
    assert np.min(np.linalg.eigvalsh(mass)) > 0
    np.testing.assert_array_equal(arm.gravity_torque(q), np.zeros(3))
    assert arm.potential_energy(q) == 0.0
    # The first link's first moment never enters a horizontal arm's dynamics.
    assert np.all(arm.regressor(q, qd, qd, qd)[:, 1] == 0.0)


@settings(max_examples=30, deadline=None)
@given(seed=seeds, n=link_counts)
def test_forward_dynamics_inverts_inverse_dynamics(seed, n):
    rng = np.random.default_rng(seed)
    arm = make_arm(random_parameters(rng, n))
    q, qd, qdd = random_state(rng, n, count=3)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, arm.inverse_dynamics(q, qd, qdd)), qdd,
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd),
                               arm.mass_matrix(q) @ qdd + arm.bias_torque(q, qd), rtol=1e-12,
                               atol=1e-12)
