"""Wrong joint readings (JPF, JVF, Sect. 8.4.1) through the runtime: the sensor-fault event
of runtime.sim, the kinematic tests for m = 2 and m = 3 arms, and the monitor's status."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.detectors import KinematicDetector, KinematicThresholds, SensorMonitor
from runtime.events import SensorFault
from runtime.laws.cooperative_control import HybridCooperativeLaw
from runtime.robots import PlanarArm
from runtime.robots.closed_chain import ClosedChain, RigidLoad
from runtime.sim import Scenario, run
from runtime.trajectory import QuinticTrajectory
from synth.problems.cooperative import elbows, preset_load, two_uarms
from synth.robot_spec import preset_parameters

CHAIN = two_uarms(preset_load("table_9_1"))
GAMMAS = KinematicThresholds(0.01, 0.005, 0.02, 0.01)
START, END = np.array([0.20, 0.35, 0.0]), np.array([0.24, 0.39, 0.1])


def three_arms() -> ClosedChain:
    arm = PlanarArm.from_dict(preset_parameters("uarm"))
    bases = [[0.0, 0.10, 0.0], [0.48, 0.10, 0.0], [0.24, 0.62, 0.0]]
    grasps = [[-0.05, 0.0, 0.0], [0.05, 0.0, np.pi], [0.0, 0.05, np.pi / 2]]
    return ClosedChain([arm, arm, arm], bases, grasps, RigidLoad(0.05, 1e-4))


@pytest.mark.parametrize("joint", range(6))
def test_position_fault_isolated_at_each_joint_of_two_arms(joint):
    q = CHAIN.configuration(START, elbows())
    wrong = q.copy()
    wrong[joint] += 0.05
    detector = KinematicDetector(CHAIN, GAMMAS)
    assert not detector.positions(q).detected
    found = detector.positions(wrong)
    assert found.detected and found.joint == joint
    assert found.estimate == pytest.approx(q[joint], abs=1e-12)      # ψ_j recovers the angle


@pytest.mark.parametrize("joint", [0, 4, 8])
def test_velocity_fault_isolated_with_three_arms(joint):
    chain = three_arms()
    q = chain.configuration([0.24, 0.40, 0.1], [1, -1, 1])
    qd, _ = chain.joint_motion(q, np.array([0.05, -0.02, 0.2]), np.zeros(3))
    wrong = qd.copy()
    wrong[joint] -= 0.3
    detector = KinematicDetector(chain, GAMMAS)
    assert not detector.velocities(q, qd).detected
    found = detector.velocities(q, wrong)
    assert found.detected and found.joint == joint
    assert found.estimate == pytest.approx(qd[joint], abs=1e-12)
    positions = q.copy()
    positions[joint] += 0.05
    assert detector.positions(positions).joint == joint


def test_closed_loop_position_fault_is_isolated_and_replaced():
    """A 0.1 rad offset on the reading of joint 2 of arm A from t = 0.2 s: the monitor isolates
    it at the first sample and the hybrid law, fed the estimate (8.6), tracks as without the
    fault (load error equal to the fault-free run's to 1e-9 m)."""
    dt = 0.01
    path = QuinticTrajectory(START, END, np.full(3, 0.5))
    reference = QuinticTrajectory(CHAIN.configuration(START, elbows()),
                                  CHAIN.configuration(END, elbows()), np.full(6, 0.5))
    results = []
    for faults in ((), (SensorFault(1, "q", 0.2, 0.1),)):
        law = HybridCooperativeLaw(CHAIN, np.zeros(6, bool), [900, 900, 9], [90, 90, 0.9], path, dt,
                                   [0.0, 0.1, 0.0], [0, 10, 0], np.zeros(3, bool))
        monitor = SensorMonitor(law, KinematicDetector(CHAIN, GAMMAS))
        results.append(run(monitor, CHAIN, Scenario(reference, 0.5, dt, indexes=(),
                                                   sensor_faults=faults)))
    clean, faulty = results
    k = np.searchsorted(faulty.t, 0.2 - 1e-9)
    assert np.all(faulty.logs["jpf_joint"][:k] == -1) and np.all(faulty.logs["jpf_joint"][k:] == 1)
    assert np.all(clean.logs["jpf_joint"] == -1) and np.all(clean.logs["jvf_joint"] == -1)
    assert [(e.time, e.what, e.joint) for e in faulty.events] == [(faulty.t[k], "fault_sensor_q", 1)]
    assert clean.events == ()
    assert faulty.logs["jpf_residual"][k] > 0.01 > clean.logs["jpf_residual"].max()
    final = [np.abs(CHAIN.load_pose(r.q[-1]) - END).max() for r in results]
    assert final[1] == pytest.approx(final[0], abs=1e-9)


def test_sensor_fault_validation():
    with pytest.raises(ValueError, match="signal"):
        SensorFault(0, "tau", 0.0, 1.0)
    q, qd = np.zeros(2), np.ones(2)
    assert SensorFault(1, "qd", 0.5, 3.0, stuck=True).read(0.6, q, qd)[1].tolist() == [1.0, 3.0]
    assert SensorFault(1, "qd", 0.5, 3.0).read(0.4, q, qd)[1] is qd
