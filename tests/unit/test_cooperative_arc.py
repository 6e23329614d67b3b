"""The quasi-LPV and game-theory kinds on the arc of Sect. 9.8 (Tables 9.5–9.6's rows): the
arc specs run the neural specs' path, load and disturbances; the arc survives the artifact
(the runtime law from the file gives the in-memory torques); the closed loop tracks the arc."""

from pathlib import Path

import numpy as np
import pytest
import yaml

import runtime
from runtime.laws.cooperative_path import ArcPath
from runtime.laws.cooperative_robust import GameMotion
from runtime.sim import run
from synth.errors import SpecError
from synth.kinds import KINDS
from synth.problems.cooperative_reduced import ArcSetup, probe_states
from tests.unit.kind_spec_helpers import built, read, with_changes

ROOT = Path(__file__).resolve().parents[2]
SPECS = {name: yaml.safe_load((ROOT / "specs" / f"{name}.yaml").read_text())
         for name in ("ch9_game_arc_full", "ch9_game_arc_passive", "ch9_lpv_arc_full",
                      "ch9_lpv_arc_passive", "ch9_neural_arc_full", "ch9_neural_arc_passive")}
TIMES = np.linspace(0.0, 3.2, 17)


def _no_simulation(data: dict) -> dict:
    return with_changes(data, (("simulation",), None))


@pytest.mark.parametrize("name", ["ch9_game_arc_full", "ch9_game_arc_passive",
                                  "ch9_lpv_arc_full", "ch9_lpv_arc_passive"])
def test_arc_specs_run_the_neural_specs_path_load_and_disturbances(name):
    """Against the neural spec of the same configuration (another kind's reader): the same
    load, actuation, squeeze components and disturbance at every time, and the path on the
    circle (x − 0.24)² + (y − 0.08)² = 0.26² with x the quintic from 0.10 to 0.38 m in 3 s."""
    config = name.rsplit("_", 1)[1]
    ours, neural = read(SPECS[name]), read(SPECS[f"ch9_neural_arc_{config}"])
    assert isinstance(ours.setup, ArcSetup)
    assert ours.setup.chain.load == neural.setup.chain.load
    assert np.array_equal(ours.setup.passive, neural.setup.passive)
    assert np.array_equal(ours.setup.free, neural.setup.free)
    (_, mine), = ours.simulation.cases
    (_, theirs), = neural.simulation.cases
    assert (mine.dt, mine.duration, mine.index_horizon) == (theirs.dt, theirs.duration,
                                                            theirs.index_horizon)
    for t in TIMES:
        assert np.array_equal(mine.disturbance(t), theirs.disturbance(t))
        pose, rate, _ = ours.setup.path()(t)
        s = min(t / 3.0, 1.0)
        assert abs(pose[0] - (0.10 + 0.28 * (10 * s**3 - 15 * s**4 + 6 * s**5))) < 1e-15
        assert abs(np.hypot(pose[0] - 0.24, pose[1] - 0.08) - 0.26) < 1e-15
        assert abs(rate[:2] @ (pose[:2] - np.array([0.24, 0.08]))) < 1e-15      # tangent
    assert np.array_equal(mine.reference.q0, theirs.reference.q0)


def test_the_arc_survives_the_artifact(tmp_path):
    """A game design on the arc, built without simulation and loaded by the runtime: the law's
    path is the arc and its torques at the certificate's probe states (off the arc, mid-motion)
    equal the in-memory law's to 1e-12; the synth loader gives the arc back."""
    data = with_changes(_no_simulation(SPECS["ch9_game_arc_passive"]), (("name",), "small_arc"))
    problem = read(data)
    kind = KINDS["cooperative_game"]
    solution = kind.solve(problem)
    memory = problem.setup.law(GameMotion(solution.T0, solution.R))
    path = built(data, tmp_path)
    loaded = runtime.load(path)
    assert isinstance(loaded.path, ArcPath)
    gamma = np.array([0.3, -0.2])
    for state in probe_states(problem.setup, 5):
        a = memory.terms(state.time, state.q, state.qd, gamma).total
        b = loaded.terms(state.time, state.q, state.qd, gamma).total
        assert np.abs(a - b).max() <= 1e-12 * max(1.0, np.abs(a).max())
    setup = kind.load(runtime.artifact.read_artifact(path))[0].setup
    assert isinstance(setup, ArcSetup)
    assert np.array_equal(setup.center, [0.24, 0.08]) and setup.radius == 0.26


def test_a_line_spec_keeps_the_line(tmp_path):
    """Without ``arc`` the path stays the quintic straight line of Sect. 9.7.2 (and no arc is
    stored), at the midpoint exactly half-way."""
    data = _no_simulation(yaml.safe_load((ROOT / "specs" / "ch9_game_full.yaml").read_text()))
    problem = read(data)
    assert not isinstance(problem.setup, ArcSetup)
    pose = problem.setup.path()(2.5)[0]
    assert np.abs(pose - [0.225, 0.375, 0.0]).max() < 1e-15
    law = runtime.load(built(data, tmp_path))
    assert np.abs(law.path(2.5)[0] - pose).max() == 0.0


@pytest.mark.parametrize("change, match", [
    ((("arc", "radius"), 0.20), "not on the upper half"),
    ((("arc", "center"), [0.24, 0.085]), "more than 5 mm from path.start|not on the upper"),
    ((("arc", "radius"), -1.0), "radius"),
], ids=["radius", "start", "negative"])
def test_bad_arcs_are_refused(change, match):
    with pytest.raises(SpecError, match=match):
        read(with_changes(SPECS["ch9_game_arc_full"], change))


def test_the_neural_kind_still_requires_the_arc():
    with pytest.raises(SpecError, match="no arc"):
        read(with_changes(SPECS["ch9_neural_arc_full"], (("arc",), None)))


def test_game_on_the_arc_tracks_the_load_under_the_book_disturbance():
    """The first 1.5 s of ch9_game_arc_passive (to the disturbance's peak): the load within the
    0.91 mm initial offset of x_o(0) from the arc plus 0.4 mm, the orientation within 0.2 deg,
    the chain closed to 1e-9 m, and exactly zero torque at the passive joint."""
    data = with_changes(SPECS["ch9_game_arc_passive"], (("simulation", "duration"), 1.5))
    problem = read(data)
    kind = KINDS["cooperative_game"]
    solution = kind.solve(problem)
    (_, scenario), = problem.simulation.cases
    result = run(problem.setup.law(GameMotion(solution.T0, solution.R)),
                 problem.simulation.plant, scenario)
    idx = kind.indexes(problem, solution, problem.simulation.plant, result)
    offset = 0.30 - (0.08 + np.sqrt(0.26**2 - 0.14**2))
    assert 9.0e-4 < offset < 9.2e-4
    assert idx["max_position_error_m"] < offset + 4e-4
    assert idx["max_orientation_error_deg"] < 0.2
    assert idx["max_closure_error"] < 1e-9
    assert np.all(result.tau[:, problem.setup.passive] == 0.0)
