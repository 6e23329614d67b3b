"""The fault-capable simulation: faults, brakes, detection delay, Markov modes, supervisors.

References are independent of the code under test: conserved energy, the Lagrange-multiplier
(KKT) form of the constrained dynamics, the quintic's crossing time found by bisection,
binomial bounds on a Markov chain's empirical transitions, and exact bookkeeping of times.
"""

from __future__ import annotations

import numpy as np
import pytest

from runtime.events import ActuatorFault, BrakeCommand, Condition
from runtime.laws.base import Command, Measurement
from runtime.modes import MarkovModes
from runtime.robots import PlanarArm
from runtime.robots.actuation import FREE, LOCKED
from runtime.sim import Scenario, run
from runtime.stored import scenario_from_group, scenario_to_group
from runtime.supervisors import Supervisor, by_configuration
from runtime.trajectory import QuinticTrajectory, ViaPointTrajectory


def arm(gravity=0.0, friction=0.0) -> PlanarArm:
    return PlanarArm([0.9, 0.7, 0.4], [0.3, 0.25, 0.2], [0.15, 0.12, 0.1], [0.01, 0.006, 0.003],
                     viscous_friction=friction, gravity=gravity)


class Scripted:
    """A law whose torque and brake commands are functions of time; records what it is told."""

    def __init__(self, torque, brakes=None, dt=1e-3):
        self.torque, self.brakes, self.dt = torque, brakes, dt
        self.seen: list[tuple[float, Measurement]] = []

    def reset(self):
        self.seen = []

    def step(self, t, m):
        self.seen.append((t, m))
        return Command(np.asarray(self.torque(t), float), None if self.brakes is None else self.brakes(t))


def rest_at(q0, n=3) -> QuinticTrajectory:
    q0 = np.asarray(q0, float)
    return QuinticTrajectory(q0, q0, np.ones(n))


def energy(robot, q, qd):
    return robot.kinetic_energy(q, qd) + robot.potential_energy(q)


def test_free_joint_of_a_locked_arm_conserves_energy():
    """Joint 2 is pushed for 0.5 s, then its actuator fails free while joints 1 and 3 are held by
    their brakes: with no gravity and no friction its swing keeps its energy (RK4, 1 kHz)."""
    robot = arm()
    law = Scripted(lambda t: [0.0, 0.05 if t < 0.5 else 0.0, 0.0])
    scenario = Scenario(rest_at([0.2, 0.3, -0.4]), 5.5, faults=(ActuatorFault(1, "free", time=0.5),),
                        initial_locked=(0, 2))
    result = run(law, robot, scenario)
    after = result.t >= 0.5 + 1e-9
    energies = np.array([energy(robot, q, qd) for q, qd in zip(result.q[after], result.qd[after])])
    assert energies[0] > 1e-4                                   # it does swing
    assert np.ptp(energies) / energies[0] < 1e-8
    assert np.all(result.qd[:, [0, 2]] == 0.0) and np.all(result.q[:, [0, 2]] == result.q[0, [0, 2]])
    assert np.all(result.tau[after, 1] == 0.0) and np.all(result.logs["actuation"][after, 1] == FREE)


def kkt_holding(robot, q, qd, tau, locked):
    """Brake torques from the Lagrange-multiplier form [[M, Jᵀ], [J, 0]] [q̈; λ] = [τ − b; 0]."""
    n = robot.n
    J = np.eye(n)[locked]
    K = np.block([[robot.mass_matrix(q), J.T], [J, np.zeros((J.shape[0], J.shape[0]))]])
    sol = np.linalg.solve(K, np.concatenate([tau - robot.bias_torque(q, qd), np.zeros(J.shape[0])]))
    holding = np.zeros(n)
    holding[locked] = -sol[n:]
    return holding


def test_locked_joint_stays_at_rest_and_its_holding_torque_matches_the_kkt_system():
    """A brake commanded by the controller stops joint 3 at 0.4 s; the logged brake torque is the
    multiplier of the constraint q̈3 = 0 (gravity and friction on)."""
    robot = arm(gravity=9.81, friction=0.05)
    law = Scripted(lambda t: [0.3 * np.sin(3 * t), 0.2, 0.05 * np.cos(t)],
                   brakes=lambda t: np.array([False, False, t >= 0.4]))
    result = run(law, robot, Scenario(rest_at([0.1, 0.2, 0.3]), 1.5))
    held = result.t >= 0.4 - 1e-12
    assert np.all(result.qd[held, 2] == 0.0) and np.ptp(result.q[held, 2]) == 0.0
    assert np.all(result.logs["actuation"][held, 2] == LOCKED)
    locked = np.array([False, False, True])
    for k in np.flatnonzero(held)[::97]:
        want = kkt_holding(robot, result.q[k], result.qd[k], result.tau[k] + result.tau_disturbance[k], locked)
        np.testing.assert_allclose(result.logs["holding_torque"][k], want, rtol=1e-10, atol=1e-13)


def test_brake_engaging_on_a_moving_joint_conserves_the_unlocked_momentum():
    """The same run without the brake gives the state just before it engages at 0.3 s; across
    the impulse, (M q̇) at the unlocked joints is unchanged and joint 2 stops."""
    robot = arm()
    law = Scripted(lambda t: [0.02, -0.03, 0.01] if t < 0.3 else [0.0, 0.0, 0.0])
    braked = run(law, robot, Scenario(rest_at([0.0, 0.5, -0.5]), 0.6, brake_commands=(BrakeCommand(1, 0.3),)))
    free = run(law, robot, Scenario(rest_at([0.0, 0.5, -0.5]), 0.6))
    k = int(round(0.3 / 1e-3))
    np.testing.assert_array_equal(braked.q[k], free.q[k])
    before, after = (robot.mass_matrix(free.q[k]) @ qd for qd in (free.qd[k], braked.qd[k]))
    assert braked.qd[k, 1] == 0.0 and abs(free.qd[k, 1]) > 1e-3
    assert [e.what for e in braked.events] == ["brake_engaged"] and braked.events[0].time == pytest.approx(0.3)
    np.testing.assert_allclose(after[[0, 2]], before[[0, 2]], rtol=1e-12, atol=1e-15)
    assert robot.kinetic_energy(braked.q[k], braked.qd[k]) < robot.kinetic_energy(free.q[k], free.qd[k])


def crossing_time(traj, joint, level):
    lo, hi = 0.0, traj.duration
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if traj(mid)[0][joint] < level else (lo, mid)
    return hi


def test_condition_fault_fires_at_the_first_sample_where_it_holds():
    """``q2 >= 15`` (degrees) under a law that tracks exactly: the fault falls on the first sample
    at or after the reference's crossing time, found by bisection on the quintic."""
    robot = arm()
    traj = QuinticTrajectory(np.zeros(3), np.deg2rad([20, 20, 20]), [4.0] * 3)
    exact = ExactTracking(robot)
    fault = ActuatorFault(1, "free", condition=Condition("q2 >= 15", 3))
    result = run(exact, robot, Scenario(traj, 3.0, faults=(fault,)))
    t_cross = crossing_time(traj, 1, np.deg2rad(15))
    (event,) = result.events
    assert event.what == "fault_free" and event.joint == 1
    assert t_cross <= event.time + 1e-12 and event.time - t_cross < 1e-3 + 1e-6


class ExactTracking:
    """Computed torque on the true model with high gains: q follows the reference closely."""

    def __init__(self, robot, dt=1e-3):
        self.robot, self.dt = robot, dt

    def reset(self):
        pass

    def step(self, t, m):
        acc = m.qdd_ref + 400.0 * (m.q_ref - m.q) + 40.0 * (m.qd_ref - m.qd)
        return Command(self.robot.inverse_dynamics(m.q, m.qd, acc))


@pytest.mark.parametrize("delay", [0.0, 0.05])
def test_the_controller_learns_of_a_fault_after_the_detection_delay(delay):
    robot = arm()
    law = Scripted(lambda t: np.zeros(3))
    scenario = Scenario(rest_at([0.0, 0.1, 0.2]), 0.5, faults=(ActuatorFault(2, "free", time=0.2),),
                        detection_delay=delay)
    result = run(law, robot, scenario)
    told = [t for t, m in law.seen if m.configuration == "AAP"]
    assert all(m.configuration == "AAA" for t, m in law.seen if t < 0.2 + delay - 1e-9)
    assert told[0] == pytest.approx(0.2 + delay, abs=1e-12)
    np.testing.assert_array_equal(result.logs["alarm"], result.t >= 0.2 + delay - 1e-12)


def test_markov_modes_follow_their_transition_matrix():
    """Empirical transition frequencies of a long realization lie within 5 binomial standard
    deviations of P; the same seed gives the same path."""
    P = np.array([[0.90, 0.08, 0.02], [0.05, 0.90, 0.05], [0.0, 0.3, 0.7]])
    modes = MarkovModes(P, 0.01, initial=0, seed=7)
    path = modes.realize(2000.0)
    counts = np.zeros((3, 3))
    np.add.at(counts, (path[:-1], path[1:]), 1)
    visits = counts.sum(axis=1, keepdims=True)
    sigma = np.sqrt(P * (1 - P) / visits)
    assert np.all(np.abs(counts / visits - P) <= 5 * sigma + 1e-12)
    np.testing.assert_array_equal(path, MarkovModes(P, 0.01, 0, 7).realize(2000.0))
    assert not np.array_equal(path, MarkovModes(P, 0.01, 0, 8).realize(2000.0))


def test_a_mode_jump_to_a_faulty_configuration_fails_the_actuator():
    robot = arm()
    P = np.array([[0.5, 0.5], [0.0, 1.0]])                      # AAA -> APA, absorbing
    modes = MarkovModes(P, 0.1, 0, seed=3, configurations=("AAA", "APA"))
    law = Scripted(lambda t: np.full(3, 0.01))
    result = run(law, robot, Scenario(rest_at([0.0, 0.0, 0.0]), 1.0, modes=modes))
    path = modes.realize(1.0)
    jump = 0.1 * int(np.argmax(path == 1))
    period = np.minimum(np.floor(result.t / 0.1 + 1e-9).astype(int), path.size - 1)
    np.testing.assert_array_equal(result.logs["mode"], path[period])
    assert np.all(result.tau[result.t >= jump - 1e-12, 1] == 0.0)
    assert np.all(result.tau[result.t < jump - 1e-12, 1] == 0.01)
    assert [m.mode for t, m in law.seen][:3] == [0, 0, 0]


def test_supervisor_switches_law_when_the_fault_is_detected():
    robot = arm()
    healthy, faulty = Scripted(lambda t: np.full(3, 0.01)), Scripted(lambda t: np.full(3, -0.02))
    supervisor = Supervisor({"healthy": healthy, "faulty": faulty}, by_configuration({"APA": "faulty"}), "healthy")
    scenario = Scenario(rest_at([0.0, 0.0, 0.0]), 0.4, faults=(ActuatorFault(1, "free", time=0.1),),
                        detection_delay=0.03)
    result = run(supervisor, robot, scenario)
    switched = result.t >= 0.13 - 1e-12
    np.testing.assert_array_equal(result.logs["law"], np.where(switched, 1.0, 0.0))
    np.testing.assert_array_equal(result.tau_command[:, 0], np.where(switched, -0.02, 0.01))
    assert np.all(result.tau[result.t >= 0.1 - 1e-12, 1] == 0.0)


def test_supervisor_refuses_a_bank_with_mixed_periods():
    with pytest.raises(ValueError, match="one control period"):
        Supervisor({"a": Scripted(np.zeros, dt=1e-3), "b": Scripted(np.zeros, dt=2e-3)}, by_configuration({}), "a")


def test_via_point_reference_passes_its_points_smoothly():
    times = np.array([0.0, 1.0, 2.5, 4.0])
    positions = np.array([[0.0, 0.0], [0.3, -0.2], [0.5, 0.1], [0.2, 0.2]])
    velocities = np.array([[0.0, 0.0], [0.2, 0.1], [-0.1, 0.3], [0.0, 0.0]])
    ref = ViaPointTrajectory(times, positions, velocities)
    for k, t in enumerate(times):
        pos, vel, acc = ref(t)
        np.testing.assert_allclose(pos, positions[k], atol=1e-14)
        np.testing.assert_allclose(vel, velocities[k], atol=1e-13)
        np.testing.assert_allclose(acc, 0.0, atol=1e-12)
    for t in np.linspace(0.01, 3.99, 37):                       # derivatives by central differences
        h = 1e-5
        np.testing.assert_allclose((ref(t + h)[0] - ref(t - h)[0]) / (2 * h), ref(t)[1], atol=1e-7)
        np.testing.assert_allclose((ref(t + h)[1] - ref(t - h)[1]) / (2 * h), ref(t)[2], atol=1e-6)
    with pytest.raises(ValueError, match="last via point"):
        ViaPointTrajectory(times, positions, velocities + 1.0)


def test_stored_scenario_reruns_identically():
    robot = arm(gravity=9.81)
    scenario = Scenario(ViaPointTrajectory([0.0, 0.5, 1.0], [[0, 0, 0], [0.2, 0.1, 0], [0.3, 0.2, 0.1]]), 1.2,
                        faults=(ActuatorFault(0, "locked", time=0.7), ActuatorFault(2, "free", condition=Condition("qd3 <= -1", 3))),
                        brake_commands=(BrakeCommand(1, 0.9),), detection_delay=0.01,
                        modes=MarkovModes([[0.9, 0.1], [0.2, 0.8]], 0.05, 1, 4),
                        indexes=("L2", "final_position_error"))
    again = scenario_from_group(scenario_to_group(scenario))
    first, second = (run(ExactTracking(robot), robot, s) for s in (scenario, again))
    np.testing.assert_array_equal(first.q, second.q)
    assert first.indexes == second.indexes and first.events == second.events


def test_scenario_refuses_inconsistent_events():
    with pytest.raises(ValueError, match="outside"):
        Scenario(rest_at([0, 0, 0]), 1.0, faults=(ActuatorFault(3, "free", time=0.1),))
    with pytest.raises(ValueError, match="exactly one"):
        ActuatorFault(0, "free")
    with pytest.raises(ValueError, match="not one of"):
        ActuatorFault(0, "stuck", time=1.0)
    with pytest.raises(ValueError, match="unknown index"):
        Scenario(rest_at([0, 0, 0]), 1.0, indexes=("L3",))
    with pytest.raises(ValueError, match="row 2"):
        MarkovModes([[1.0, 0.0], [0.5, 0.4]], 0.1)
