"""The Chapter 8 figure (``synth.plot_fdi``): the marked times against logs written by hand,
and the figure of a simulated reconfiguration with its marks where the run's logs put them."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.artifact import Group
from runtime.events import ActuatorFault, Event
from runtime.stored import result_to_items
from synth.plot import StoredRun
from synth.plot_fdi import fdi_figure, fdi_marks
from tests.unit.test_fdi_reconfiguration import CHAIN, closed_loop


def test_marks_follow_the_logs():
    t = np.arange(10) / 10
    logs = {"fdi_fault": np.full(10, -1.0), "jpf_detected": np.zeros(10), "jvf_detected": np.zeros(10),
            "jpf_joint": np.full(10, -1.0), "jvf_joint": np.full(10, -1.0), "law": np.zeros(10)}
    logs["jpf_detected"][4:6] = 1.0
    logs["jpf_joint"][5:] = 1.0
    marks = fdi_marks(t, logs, (Event(0.3, "fault_free", 0), Event(0.35, "brake_engaged", 2)))
    assert (marks.fault, marks.detection, marks.isolation) == (0.3, 0.4, 0.5)
    assert np.isnan(marks.reconfiguration)
    logs["fdi_fault"][7:] = 0.0
    logs["law"][7:] = 1.0
    marks = fdi_marks(t, logs)
    assert np.isnan(marks.fault) and (marks.detection, marks.reconfiguration) == (0.4, 0.7)


def test_figure_marks_the_reconfiguration():
    result = closed_loop(ActuatorFault(0, "free", 0.8), 0, "cubic", duration=1.0)[0]
    group = Group(items=result_to_items(result))
    fig = fdi_figure(CHAIN, {"fsjf_A1": group}, {"fsjf_A1": StoredRun(group)}, "test")
    try:
        lines = {round(float(line.get_xdata()[0]), 9) for line in fig.axes[0].get_lines()
                 if len(line.get_xdata()) == 2}
        assert lines == {0.8, 0.9}          # fault at 0.8 s; declared, isolated, switched at 0.9 s
        assert len(fig.axes) == 4
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_jpf_figure_marks_the_sensor_fault_event():
    """A 0.05 rad JPF on joint A2 from 0.305 s: the run's event is the first corrupted reading
    (the 10 ms sample at 0.31 s), it survives the artifact's items, and the figure draws the
    fault mark there, with the detection and isolation of the kinematic test on that sample."""
    from runtime.events import SensorFault
    from runtime.laws.cooperative_control import HybridCooperativeLaw
    from runtime.sim import Scenario, run
    from runtime.trajectory import QuinticTrajectory
    from synth.problems.cooperative import elbows
    from tests.unit.test_fdi_reconfiguration import (DT, END, KI, KP, KV, SETPOINT, START,
                                                     Injected)

    path = QuinticTrajectory(START, END, np.full(3, 0.6))
    law = HybridCooperativeLaw(CHAIN, np.zeros(6, bool), KP, KV, path, DT, SETPOINT, KI,
                               np.zeros(3, bool))
    reference = QuinticTrajectory(CHAIN.configuration(START, elbows()),
                                  CHAIN.configuration(END, elbows()), np.full(6, 0.6))
    scenario = Scenario(reference, 0.6, DT, indexes=(),
                        sensor_faults=(SensorFault(1, "q", 0.305, 0.05),))
    result = run(Injected(law, 0, 99.0), CHAIN, scenario)
    assert [(e.time, e.what, e.joint) for e in result.events] == [(pytest.approx(0.31), "fault_sensor_q", 1)]
    group = Group(items=result_to_items(result))
    stored = StoredRun(group)
    assert [e.what for e in stored.events] == ["fault_sensor_q"]
    fig = fdi_figure(CHAIN, {"jpf_A2": group}, {"jpf_A2": stored}, "test")
    try:
        marks = {line.get_label(): round(float(line.get_xdata()[0]), 9)
                 for line in fig.axes[0].get_lines() if len(line.get_xdata()) == 2}
        assert marks == {"fault 0.31 s": 0.31, "detected 0.31 s": 0.31, "isolated 0.31 s": 0.31}
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
