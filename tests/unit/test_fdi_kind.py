"""Kind ``fdi_cooperative``: a small design builds, certifies and reloads; the runtime law
evaluates the stored networks like the training-side ones; a small campaign (FSJF and LJF at
different joints and times, fault-free runs) meets floors on detection and isolation and a
ceiling on false alarms set from measurement with margin (docs/results.md, Chapter 8)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import runtime
from runtime.artifact import read_artifact
from synth.artifact import new_root, write_artifact
from synth.campaign import run_campaign
from synth.kinds import KINDS
from synth.problems.fdi_campaign import campaign_jobs, run_job, summarize
from synth.spec import SpecError, parse_spec
from tests.unit.kind_spec_helpers import dump

SMALL = {
    "kind": "fdi_cooperative", "name": "small_fdi",
    "system": {"load": "table_9_1", "gravity": 0.0}, "passive": [],
    "control": {"dt": 0.01, "Kp": [900.0, 900.0, 9.0], "Kv": [90.0, 90.0, 0.9],
                "squeeze": {"setpoint": [0.0, 0.1, 0.0], "Ki": [0.0, 10.0, 0.0], "free": []}},
    "path": {"start": [0.20, 0.35, 0.0], "end": [0.25, 0.40, 10.0], "duration": 0.4},
    "detection": {"noise_std": 1e-4, "false_alarm": 1e-4, "design_states": 2},
    "training": {"paths": [{"end": [0.15, 0.40, -10.0], "duration": 0.4},       # the MLPs'
                           {"end": [0.25, 0.40, 10.0], "duration": 0.4, "fault_times": [0.2]}],
                 "hidden": 8, "centres_per_class": 2, "d": 8, "seed": 0},
}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    kind = KINDS["fdi_cooperative"]
    spec = parse_spec(dump(SMALL), "small_fdi.yaml")
    problem = kind.read_problem(spec)
    solution = kind.solve(problem)
    cert = kind.certify(problem, solution)
    root = new_root(kind.name, "small_fdi", spec.sha256, cert.passed)
    root.items["spec"] = spec.text
    kind.store(problem, solution, root)
    root.items["certificate"] = cert.to_group()
    path = tmp_path_factory.mktemp("fdi") / "small_fdi.h5"
    write_artifact(path, root)
    return problem, solution, cert, path


def test_certificate_recomputes_rates_and_errors(built):
    problem, solution, cert, _ = built
    assert cert.passed, cert.failed_checks
    # the tails at the stored γ's are the design rates (quantile inverted, tail re-evaluated)
    assert cert.figures["position_false_alarm_rate"] == pytest.approx(1e-4, rel=1e-4)
    assert cert.figures["velocity_missed_isolation_rate"] == pytest.approx(1e-3, rel=1e-4)
    sizes = [f.train_size + len(f.validation_y) for f in solution.perceptrons]
    assert sizes == [40, 40]                  # 41 samples of one 0.4 s run at 10 ms, minus the last
    assert solution.rbf.train_size + len(solution.rbf.validation_y) == 13 * 41 - 13


def test_runtime_law_evaluates_the_stored_networks(built):
    problem, solution, _, path = built
    law = runtime.load(path)
    x = solution.perceptrons[0].validation_x
    np.testing.assert_array_equal(law.neural.perceptrons[0](x), solution.perceptrons[0].network(x))
    assert law.detector.thresholds.position_detect == solution.thresholds.position_detect


def test_bad_training_section_is_one_line_spec_error():
    path = {**SMALL["training"]["paths"][1], "fault_times": [0.5]}
    bad = {**SMALL, "training": {**SMALL["training"], "paths": [SMALL["training"]["paths"][0], path]}}
    with pytest.raises(SpecError, match="fault_times"):
        KINDS["fdi_cooperative"].read_problem(parse_spec(dump(bad), "bad.yaml"))


def test_small_campaign_floors(built):
    """4 FSJF + 4 LJF runs (joints A1, B2 at 0.15 and 0.25 s, not the training's 0.2 s) and 2
    fault-free runs on the RBF's path, the MLPs trained on another.  Measured (seed 0, d = 8):
    6/8 detected, 6/8 isolated, 0 false alarms, MTD 0.135 s; the floors keep a margin of one
    or two runs."""
    path = str(built[3])
    jobs = campaign_jobs(path, joints=(0, 4), times=(0.15, 0.25), fault_free=2)
    outcomes = run_campaign(run_job, jobs, workers=1)
    assert all(o.ok for o in outcomes), [o.message for o in outcomes if not o.ok]
    summary = summarize([o.value for o in outcomes])
    print(summary)
    assert summary.faulty == 8 and summary.fault_free == 2
    assert summary.fault_free_alarms <= summary.false_alarms
    assert summary.detected >= DETECTED_FLOOR
    assert summary.isolated >= ISOLATED_FLOOR
    assert summary.false_alarms <= FALSE_ALARM_CEILING


DETECTED_FLOOR, ISOLATED_FLOOR, FALSE_ALARM_CEILING = 0.625, 0.5, 1


RECONFIGURED = {**SMALL, "reconfiguration": {"strategy": "brakes", "duration": 0.8, "hold": 0.05,
                                             "target": [0.24, 0.39, 5.0], "fsjf_free": "fy"},
                "simulation": {"duration": 0.4, "cases": {
                    "jpf_A2": {"fault": "position", "joint": 2, "at": 0.2, "offset": 0.05},
                    "ljf_B1": {"fault": "locked", "joint": 4, "at": 0.2}}}}


def test_reconfiguration_section_and_cases_are_read():
    problem = KINDS["fdi_cooperative"].read_problem(parse_spec(dump(RECONFIGURED), "r.yaml"))
    plan = problem.reconfiguration
    assert (plan.strategy, plan.duration, plan.hold) == ("brakes", 0.8, 0.05)
    np.testing.assert_allclose(plan.target, [0.24, 0.39, np.deg2rad(5.0)], rtol=1e-15)
    assert plan.fsjf_free.tolist() == [False, True, False]
    cases = dict(problem.simulation.cases)
    assert list(cases) == ["nominal", "jpf_A2", "ljf_B1"]
    sensor, = cases["jpf_A2"].sensor_faults
    assert (sensor.joint, sensor.signal, sensor.time, sensor.offset) == (1, "q", 0.2, 0.05)
    actuator, = cases["ljf_B1"].faults
    assert (actuator.joint, actuator.type, actuator.time) == (3, "locked", 0.2)


@pytest.mark.parametrize("section, key", [({"strategy": "teleport", "duration": 1.0}, "strategy"),
                                          ({"strategy": "cubic", "duration": -1.0}, "duration"),
                                          ({"strategy": "brakes", "duration": 1.0, "hold": 0.0},
                                           "hold"),
                                          ({"strategy": "cubic", "duration": 1.0,
                                            "target": [2.0, 2.0, 0.0]}, "target"),
                                          ({"strategy": "cubic", "duration": 1.0,
                                            "fsjf_free": "fz"}, "fsjf_free")])
def test_bad_reconfiguration_is_one_line_spec_error(section, key):
    bad = {**SMALL, "reconfiguration": section}
    with pytest.raises(SpecError, match=key) as err:
        KINDS["fdi_cooperative"].read_problem(parse_spec(dump(bad), "bad.yaml"))
    assert "\n" not in str(err.value)


def test_reconfiguration_round_trips_through_the_artifact(built, tmp_path):
    """The plan stored with the design comes back in the problem and in the runtime law."""
    from runtime.laws.fdi_reconfiguration import ReconfiguringLaw

    kind = KINDS["fdi_cooperative"]
    problem, solution, cert, _ = built
    spec = parse_spec(dump(RECONFIGURED), "r.yaml")
    plan = kind.read_problem(spec).reconfiguration
    root = new_root(kind.name, "r", spec.sha256, cert.passed)
    root.items["spec"] = spec.text
    kind.store(dataclasses.replace(problem, reconfiguration=plan), solution, root)
    root.items["certificate"] = cert.to_group()
    write_artifact(tmp_path / "r.h5", root)
    loaded, _ = kind.load(read_artifact(tmp_path / "r.h5"))
    assert loaded.reconfiguration.strategy == "brakes"
    np.testing.assert_array_equal(loaded.reconfiguration.target, plan.target)
    np.testing.assert_array_equal(loaded.reconfiguration.fsjf_free, plan.fsjf_free)
    law = runtime.load(tmp_path / "r.h5")
    assert isinstance(law, ReconfiguringLaw) and law.plan.hold == 0.05


def test_small_campaign_on_a_heavier_load(built):
    """A set as Sect. 8.6.2's: the 0.45 kg load (18 × the design's) on the design's path, FSJF
    and LJF of joints A1 and B2 at 0.4 and 0.6 of the path, one fault-free run; the law and
    the detector's h use the heavier chain.  Measured (seed 0): 6/8 detected, 6/8 isolated,
    0 false alarms, MTD 0.125 s; floors with a margin of one or two runs."""
    from synth.problems.fdi_campaign import CampaignPath, CampaignSet

    problem = built[0]
    path = CampaignPath(tuple(problem.hybrid.end), problem.hybrid.duration, 0.45)
    jobs = CampaignSet("heavy", (path,), (0.4, 0.6), 1).jobs(str(built[3]), (0, 4))
    assert len(jobs) == 9 and all(j.path == path for j in jobs)
    outcomes = run_campaign(run_job, jobs, workers=1)
    assert all(o.ok for o in outcomes), [o.message for o in outcomes if not o.ok]
    summary = summarize([o.value for o in outcomes])
    print(summary)
    assert summary.faulty == 8 and summary.fault_free == 1
    assert summary.detected >= DETECTED_FLOOR
    assert summary.isolated >= ISOLATED_FLOOR
    assert summary.false_alarms <= FALSE_ALARM_CEILING
