"""Kinds ``adaptive_hinf`` (Sect. 4.2) and ``neural_hinf`` (Sect. 4.3): spec schema, artifact
round trip, ``synth verify``, the runtime law read from an artifact, and the projection (4.7)
along simulated runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from kind_spec_helpers import (built, dump, extremes_survive, read, rewritten, round_trip, set_attr,
                               set_item, with_changes)

import runtime
from runtime.artifact import read_artifact
from runtime.errors import ArtifactError
from runtime.laws.adaptive import AdaptiveHinfLaw
from runtime.laws.base import Measurement
from runtime.laws.neural import NeuralHinfLaw, book_hidden_layers
from runtime.sim import run
from synth.cli import main
from synth.errors import SpecError, SynthesisError
from synth.kinds import KINDS
from synth.show import stored_cases
from synth.solvers.game import game_hinf_design

ROOT = Path(__file__).resolve().parents[2]
I3 = np.eye(3)
GAME = {"Q": 30, "R": 3.6, "gamma": 2.0}                      # Sect. 4.4.2
ADAPTIVE = {"kind": "adaptive_hinf", "name": "adaptive_test", "robot": "uarm", "game": GAME,
            "adaptation": {"S": 100, "M_theta": 0.02, "delta": 0.005}}
NEURAL = {"kind": "neural_hinf", "name": "neural_test", "robot": "uarm", "game": GAME,
          "adaptation": {"Z": 10, "M_theta": 0.02, "delta": 0.005}}


def book_design():
    return game_hinf_design(2.0, np.sqrt(30) * I3, np.sqrt(30) * I3, 3.6 * I3)


# ---------------------------------------------------------------------------- spec schema

def test_adaptive_spec_reads_the_book_parameters():
    problem = read(ADAPTIVE)
    a = problem.adaptation
    np.testing.assert_array_equal(a.weight, 100 * np.eye(9))
    np.testing.assert_array_equal(a.theta0, np.zeros(9))
    assert (a.M_theta, a.delta, problem.network) == (0.02, 0.005, None)
    np.testing.assert_allclose(problem.design.weights.Q, 30 * np.eye(6), rtol=1e-15)


def test_neural_spec_defaults_are_the_networks_of_sect_443():
    problem = read(NEURAL)
    book = book_hidden_layers(3)
    np.testing.assert_array_equal(problem.network.weights, book.weights)
    np.testing.assert_array_equal(problem.network.biases[1], [-1.5, -1, -0.5, 0, 0.5, 1, 1.5])
    assert problem.network.vsc_gain == 2.0
    assert problem.adaptation.weight.shape == (21, 21) and problem.adaptation.theta0.shape == (21,)


def test_neural_spec_takes_explicit_weights_shared_or_per_network():
    rng = np.random.default_rng(0)
    per_network = rng.uniform(-1, 1, (3, 4, 15)).round(3)
    biases = rng.uniform(-1, 1, (3, 4)).round(3)
    net = read(with_changes(NEURAL, (("network",), {"neurons": 4, "weights": per_network.tolist(),
                                                    "biases": biases.tolist()}))).network
    np.testing.assert_array_equal(net.weights, per_network)
    np.testing.assert_array_equal(net.biases, biases)
    shared = read(with_changes(NEURAL, (("network",), {"neurons": 4, "weights": per_network[0].tolist(),
                                                       "biases": biases[0].tolist()}))).network
    np.testing.assert_array_equal(shared.weights, np.broadcast_to(per_network[0], (3, 4, 15)))
    np.testing.assert_array_equal(shared.biases, np.broadcast_to(biases[0], (3, 4)))
    assert read(with_changes(NEURAL, (("network",), {"neurons": 4}))).adaptation.weight.shape == (12, 12)


@pytest.mark.parametrize("base, change, path, match", [
    (ADAPTIVE, (("adaptation", "S"), [[1, 2], [2, 1]]), "adaptation.S", "has shape 2x2"),
    (ADAPTIVE, (("adaptation", "S"), None), "adaptation.S", "missing required key"),
    (ADAPTIVE, (("adaptation", "M_theta"), 0), "adaptation.M_theta", "out of range"),
    (ADAPTIVE, (("adaptation", "delta"), None), "adaptation.delta", "missing required key"),
    (ADAPTIVE, (("adaptation", "theta0"), [0, 0]), "adaptation.theta0", "expected 9 entries"),
    (ADAPTIVE, (("adaptation", "Z"), 10), "adaptation.Z", "unknown key"),
    (ADAPTIVE, (("network",), {"neurons": 7}), "network", "unknown key"),
    (ADAPTIVE, (("game", "gamma"), None), "game.gamma", "missing required key"),
    (ADAPTIVE, (("game", "Q"), [[30, 1], [0, 30]]), "game.Q", "has shape 2x2"),
    (NEURAL, (("adaptation", "S"), 10), "adaptation.S", "unknown key"),
    (NEURAL, (("network", "neurons"), 0), "network.neurons", "out of range"),
    (NEURAL, (("network", "vsc_gain"), -1), "network.vsc_gain", "out of range"),
    (NEURAL, (("network",), {"biases": [0.0] * 7, "bias_limit": 1.0}), "network.bias_limit", "not both"),
    (NEURAL, (("network", "biases"), [0.0] * 6), "network.biases", "expected 7 entries"),
    (NEURAL, (("network", "weights"), [[[1.0] * 15] * 7] * 2), "network.weights",
     "expected 3 (one per network)"),
    (NEURAL, (("network", "weights"), [[[1.0] * 15] * 7, [[1.0] * 14] * 7, [[1.0] * 15] * 7]),
     "network.weights.1", "has shape 7x14"),
    (NEURAL, (("network", "weights"), [[1.0] * 14] * 7), "network.weights", "has shape 7x14"),
])
def test_bad_fields_are_spec_errors_at_their_path(base, change, path, match):
    with pytest.raises(SpecError) as info:
        read(with_changes(base, change))
    assert info.value.path == path and info.value.line is not None
    assert match in str(info.value)


@pytest.mark.parametrize("base, change, match", [
    (ADAPTIVE, (("adaptation", "S"), -1), r"S > 0 fails"),
    (NEURAL, (("adaptation", "Z"), 0), r"Z > 0 fails"),
    (ADAPTIVE, (("adaptation", "theta0"), 0.1), r"theta0 lies outside the region"),
    (ADAPTIVE, (("game", "Q"), [30, 30, 30, 30, 20, 30]), r"needs T12 = t I"),
    (NEURAL, (("game", "R"), [3.6, 3.0, 3.6]), r"needs T12 = t I"),
    (ADAPTIVE, (("game", "gamma"), 1.8), r"R < γ²I fails"),
])
def test_violated_conditions_are_synthesis_errors(base, change, match):
    data = with_changes(base, change)
    with pytest.raises(SynthesisError, match=match):
        KINDS[data["kind"]].solve(read(data))


@pytest.mark.parametrize("name", ["ch4_adaptive", "ch4_neural"])
def test_extreme_values_give_toolbox_errors_only(name):
    assert extremes_survive(ROOT / "specs" / f"{name}.yaml") == []


# ---------------------------------------------------------------------------- artifact

@pytest.mark.parametrize("data", [ADAPTIVE, NEURAL, with_changes(
    NEURAL, (("network",), {"neurons": 3, "biases": [[-1, 0, 1], [-2, 0, 2], [-3, 0, 3]],
                            "vsc_gain": 0.5}), (("adaptation", "theta0"), 0.01))],
    ids=["adaptive", "neural", "neural_custom"])
def test_store_load_round_trip_and_verify(data, tmp_path, capsys):
    kind, problem, solution, path, loaded_problem, loaded = round_trip(data, tmp_path)
    np.testing.assert_array_equal(loaded.T0, solution.T0)
    np.testing.assert_array_equal(loaded.R, solution.R)
    for name in ("weight", "M_theta", "delta", "theta0"):
        np.testing.assert_array_equal(getattr(loaded_problem.adaptation, name),
                                      getattr(problem.adaptation, name))
    if problem.network is not None:
        for name in ("weights", "biases", "vsc_gain"):
            np.testing.assert_array_equal(getattr(loaded_problem.network, name),
                                          getattr(problem.network, name))
    cert = kind.certify(loaded_problem, loaded)
    assert cert.passed and {"theta0_in_region", "region_positive", "T12_multiple_of_identity",
                            f"{'S' if problem.network is None else 'Z'}_positive_definite"} <= set(cert.checks)
    assert main(["verify", str(path)]) == 0
    assert "verified (all checks pass)" in capsys.readouterr().out


def test_verify_recomputes_the_adaptation_checks(tmp_path, capsys):
    path = built(ADAPTIVE, tmp_path)

    def outside(root):
        root.get("problem/adaptation").items["theta0"] = np.full(9, 0.1)

    assert main(["verify", str(rewritten(path, tmp_path, outside))]) == 1
    assert "theta0_in_region" in capsys.readouterr().out


def test_runtime_laws_from_artifacts_equal_the_stage_1_laws(tmp_path):
    design, rng = book_design(), np.random.default_rng(1)
    nominal = read(ADAPTIVE).design.robot
    pairs = ((ADAPTIVE, AdaptiveHinfLaw(nominal, design.T0, design.R, 100.0, 0.02, 0.005, 1e-3)),
             (NEURAL, NeuralHinfLaw(nominal, design.T0, design.R, 10.0, 0.02, 0.005, 1e-3)))
    for data, direct in pairs:
        controller = runtime.load(built(data, tmp_path))
        assert type(controller) is type(direct) and controller.dt == direct.dt
        for k in range(5):          # stateful: the estimates must evolve identically as well
            m = Measurement(*rng.uniform(-1.0, 1.0, (5, 3)))
            np.testing.assert_array_equal(controller.step(k * 1e-3, m).u,
                                          direct.step(k * 1e-3, m).u)




@pytest.mark.parametrize("data, edit, match", [
    (ADAPTIVE, set_item("problem/adaptation/S", -np.eye(9)), "/problem/adaptation: S must be positive definite"),
    (ADAPTIVE, set_item("problem/adaptation/S", np.eye(8)), r"'/problem/adaptation/S' has shape \(8, 8\)"),
    (ADAPTIVE, set_item("problem/adaptation/theta0", np.ones(9)), "theta0 lies outside the constraint region"),
    (ADAPTIVE, set_attr("problem/adaptation", "M_theta", -1.0), "M_theta' = -1.0 must be > 0"),
    (ADAPTIVE, set_attr("problem/adaptation", "delta", np.nan), "attr delta' has non-finite entries"),
    (ADAPTIVE, set_item("solution/R", np.zeros((3, 3))), "/solution: R must be positive definite"),
    (NEURAL, set_item("problem/network/weights", np.zeros((3, 7, 14))), r"has shape \(3, 7, 14\)"),
    (NEURAL, set_item("problem/network/biases", np.zeros((3, 6))), r"'/problem/network/biases' has shape"),
    (NEURAL, set_attr("problem/network", "vsc_gain", -2.0), "vsc_gain' = -2.0 must be >= 0"),
    (NEURAL, set_item("problem/adaptation/Z", np.eye(9)), r"'/problem/adaptation/Z' has shape \(9, 9\)"),
])
def test_tampered_law_parameters_are_refused(data, edit, match, tmp_path):
    path = rewritten(built(data, tmp_path), tmp_path, edit)
    with pytest.raises(ArtifactError, match=match):
        runtime.load(path, allow_unverified=True)


# ---------------------------------------------------------------------------- simulated runs

class Recorder:
    """Wraps an adaptive controller and records θ̂ᵀθ̂ after every control step."""

    def __init__(self, controller, attribute: str):
        self.controller, self.attribute, self.norms = controller, attribute, []
        self.dt = controller.dt

    def reset(self):
        self.controller.reset()
        self.norms = []

    def step(self, t, measurement):
        command = self.controller.step(t, measurement)
        estimate = getattr(self.controller, self.attribute)
        self.norms.append(float(estimate @ estimate))
        return command


@pytest.mark.parametrize("name, attribute", [("ch4_adaptive", "theta_hat"), ("ch4_neural", "theta")])
def test_projection_keeps_the_estimate_in_the_region_along_the_book_run(name, attribute):
    """The Sect. 4.4 run with its disturbance, from the golden artifact: θ̂ᵀθ̂ ≤ M_θ + δ."""
    artifact = read_artifact(ROOT / "artifacts" / f"{name}.h5")
    plant, cases = stored_cases(artifact)
    scenario = dict(cases)["with_disturbance"]
    recorder = Recorder(runtime.controller_from_artifact(artifact), attribute)
    result = run(recorder, plant, scenario)
    bound = recorder.controller.M_theta + recorder.controller.delta
    assert len(recorder.norms) == result.t.size and max(recorder.norms) <= bound * (1 + 1e-12)
    assert max(recorder.norms) > 0                                # the estimate did move
    stored = artifact.root.get("simulation/with_disturbance").attrs
    assert result.indexes["L2"] == pytest.approx(float(stored["L2"]), rel=1e-9)


def test_projection_is_active_and_holds_for_a_tight_region(tmp_path):
    """A region too small for the plant's offset: the estimate reaches past M_θ and stays
    within M_θ + δ; the law still tracks."""
    simulation = {"duration": 2.5, "reference": {"q0": [0, 0, 0], "qf": [-20, 30, -30], "T": [2.5] * 3},
                  "mismatch": {"mass": 1.1, "inertia": 1.1, "viscous_friction": 0.05, "payload": 0.05},
                  "cases": {"without_disturbance": {}}}
    data = with_changes(ADAPTIVE, (("adaptation", "M_theta"), 5e-4), (("adaptation", "delta"), 1e-4),
                        (("simulation",), simulation))
    artifact = read_artifact(built(data, tmp_path))
    plant, cases = stored_cases(artifact)
    recorder = Recorder(runtime.controller_from_artifact(artifact), "theta_hat")
    result = run(recorder, plant, dict(cases)["without_disturbance"])
    assert 5e-4 < max(recorder.norms) <= 6e-4 * (1 + 1e-12)      # clipped to rounding
    assert np.abs(result.q - result.q_ref).max() < np.deg2rad(5)


def test_a_diverging_simulation_is_written_unverified_and_exits_1(tmp_path, capsys):
    """A variable-structure gain far too high for the 1 kHz loop chatters the run to overflow:
    the certified design is written flagged unverified, with the failed simulation check, and
    ``synth build`` says which case diverged and exits 1."""
    simulation = {"duration": 0.05, "index_horizon": 0.05,
                  "reference": {"q0": [0, 0, 0], "qf": [-20, 30, -30], "T": [4.0] * 3},
                  "mismatch": {"mass": 1.1}, "cases": {"without_disturbance": {}}}
    data = with_changes(NEURAL, (("network", "vsc_gain"), 1e6), (("simulation",), simulation))
    spec = tmp_path / "neural_test.yaml"
    spec.write_text(dump(data))
    assert main(["build", str(spec), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "the certified design diverged in simulation case 'without_disturbance'" in err
    with pytest.raises(ArtifactError, match="certificate"):
        runtime.load(tmp_path / "out" / "neural_test.h5")
    artifact = read_artifact(tmp_path / "out" / "neural_test.h5", allow_unverified=True)
    certificate = artifact.root.get("certificate").attrs
    assert artifact.root.attrs["verified"] == False       # noqa: E712  (numpy bool)
    assert certificate["check_simulation_without_disturbance_finite"] == False   # noqa: E712
    assert "without_disturbance" not in artifact.root.get("simulation").items
