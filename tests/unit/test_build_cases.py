"""The build's simulation cases run side by side in forked processes: the same results, bit
for bit, as the runs one after the other, and a case that raises is left to run here."""

import dataclasses
import os
import threading
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.artifact import read_artifact
from runtime.sim import run
from synth.build import PROCESSES_VARIABLE, case_processes, run_cases
from synth.errors import SpecError
from synth.show import stored_cases

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
FIELDS = ("q", "qd", "tau", "tau_command", "tau_disturbance", "q_ref", "qd_ref")

needs_fork = pytest.mark.skipif((os.cpu_count() or 1) < 2 or threading.active_count() > 1,
                                reason="run_cases runs here with one core or other threads")


@pytest.fixture(autouse=True)
def two_processes(monkeypatch):
    """The suite runs builds' cases in turn (tests/conftest.py); these tests fork two."""
    monkeypatch.setenv(PROCESSES_VARIABLE, "2")


def _short(scenario, duration=0.5):
    return dataclasses.replace(scenario, duration=duration, index_horizon=0.4)


@needs_fork
def test_forked_cases_equal_the_runs_one_after_the_other():
    artifact = read_artifact(ARTIFACTS / "ch2_hinf.h5")
    plant, cases = stored_cases(artifact)
    cases = [(name, _short(scenario)) for name, scenario in cases]
    controller = runtime.controller_from_artifact(artifact)
    forked = run_cases(controller, plant, cases)
    assert len(forked) == 2 and all(r is not None for r in forked)
    for (_, scenario), result in zip(cases, forked):
        alone = run(controller, plant, scenario)
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(result, name), getattr(alone, name), err_msg=name)
        assert result.indexes == alone.indexes
    # the disturbance makes the two cases differ: the results are not swapped
    assert not np.array_equal(forked[0].tau, forked[1].tau)


@needs_fork
def test_a_case_that_raises_is_left_to_run_here():
    artifact = read_artifact(ARTIFACTS / "ch2_hinf.h5")
    plant, cases = stored_cases(artifact)
    good = _short(cases[0][1])
    diverging = dataclasses.replace(good, dt=0.002)      # not a multiple of the law's 1 ms period
    with pytest.raises(ValueError, match="not a multiple"):
        run(runtime.controller_from_artifact(artifact), plant, diverging)
    controller = runtime.controller_from_artifact(artifact)
    forked = run_cases(controller, plant, [("good", good), ("bad", diverging)])
    assert forked[0] is not None and forked[1] is None


def test_one_case_runs_here():
    assert run_cases(None, None, [("only", None)]) == [None]


def test_the_environment_caps_the_processes(monkeypatch):
    artifact = read_artifact(ARTIFACTS / "ch2_hinf.h5")
    plant, cases = stored_cases(artifact)
    monkeypatch.setenv(PROCESSES_VARIABLE, "1")
    assert run_cases(None, plant, cases) == [None, None]        # nothing forked, nothing run
    monkeypatch.delenv(PROCESSES_VARIABLE)
    assert case_processes() == (os.cpu_count() or 1)
    for bad in ("0", "two", "-1", "1.5"):
        monkeypatch.setenv(PROCESSES_VARIABLE, bad)
        with pytest.raises(SpecError, match=f"{PROCESSES_VARIABLE}='{bad}' is not a positive"):
            case_processes()


class DiesInAChild:
    """A law that ends the process it runs in unless that is the test's own: a forked case
    whose process dies (as one killed for memory)."""

    def __init__(self, law, parent):
        self.law, self.dt, self.parent = law, law.dt, parent

    def reset(self):
        if os.getpid() != self.parent:
            os._exit(3)
        self.law.reset()

    def step(self, t, m):
        return self.law.step(t, m)


@needs_fork
def test_the_first_case_runs_here_and_a_case_whose_process_died_is_left_to_run_here():
    artifact = read_artifact(ARTIFACTS / "ch2_hinf.h5")
    plant, cases = stored_cases(artifact)
    cases = [(name, _short(scenario)) for name, scenario in cases]
    controller = DiesInAChild(runtime.controller_from_artifact(artifact), os.getpid())
    here, died = run_cases(controller, plant, cases)
    assert died is None                                  # run again by the caller
    alone = run(runtime.controller_from_artifact(artifact), plant, cases[0][1])
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(here, name), getattr(alone, name), err_msg=name)
