"""Kinds ``game_hinf`` and ``game_mixed`` (Sect. 3.3): spec schema, artifact round trip,
``synth verify``, the runtime law read from an artifact, and the simulated costs J1, J2."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
from kind_spec_helpers import (built, extremes_survive, read, rewritten, round_trip, set_attr,
                               set_item, with_changes)

import runtime
from runtime.artifact import read_artifact
from runtime.disturbance import DecayingSine
from runtime.errors import ArtifactError
from runtime.indexes import quadratic_cost, signal_energy
from runtime.laws.base import Measurement
from runtime.laws.game import GameHinfLaw
from runtime.sim import Scenario
from runtime.stored import robot_from_group, scenario_from_group, scenario_to_group
from runtime.trajectory import QuinticTrajectory
from synth.cli import main
from synth.errors import SpecError, SynthesisError
from synth.kinds import KINDS
from synth.robot_spec import preset_parameters
from synth.solvers.game import game_hinf_design, mixed_h2hinf_design

ROOT = Path(__file__).resolve().parents[2]
I3 = np.eye(3)
MIXED_Q1 = np.diag([1.0, 1, 1, 4, 4, 4])
MIXED_Q2 = np.diag([0.15, 0.2, 0.25, 0.6, 0.8, 1.0])

HINF = {
    "kind": "game_hinf", "name": "hinf_test", "robot": "uarm",
    "game": {"Q1": 2, "Q2": 1, "R": 3.5, "gamma": 2.2},
    "controller": {"dt": 0.001},
}
MIXED = {
    "kind": "game_mixed", "name": "mixed_test", "robot": "uarm",
    "game": {"Q1": [1, 1, 1, 4, 4, 4], "Q2": [0.15, 0.2, 0.25, 0.6, 0.8, 1.0], "gamma": 3.0},
}
# A short version of the Sect. 3.5.2 run (the specs in specs/ simulate 4 s).
SHORT_RUN = {
    "duration": 2.0, "reference": {"q0": [0, 0, 0], "qf": [-20, 30, -30], "T": [1.7, 2.0, 2.0]},
    "mismatch": {"mass": 1.1, "inertia": 1.1, "viscous_friction": 0.05, "payload": 0.05},
    "cases": {"without_disturbance": {}, "with_disturbance": {"disturbance": {
        "shape": "decaying_sine", "amplitude": [-0.08, 0.04, -0.02], "rate": 2.0,
        "omega": 2 * math.pi, "t_start": 0.75}}},
}
DISTURBANCE = ("cases", "with_disturbance", "disturbance")


def random_measurements(seed: int, count: int = 5):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield Measurement(*rng.uniform(-1.0, 1.0, (5, 3)))


# ---------------------------------------------------------------------------- spec schema

def test_hinf_spec_reads_the_book_weights():
    problem = read(HINF)
    w = problem.weights
    np.testing.assert_array_equal(w.Q1, 2 * I3)
    np.testing.assert_array_equal(w.Q12, np.zeros((3, 3)))
    np.testing.assert_array_equal(w.R, 3.5 * I3)
    assert w.gamma == 2.2 and w.gamma_margin is None and problem.dt == 1e-3
    assert problem.simulation is None and problem.robot.n == 3


def test_full_q_is_factored_as_eq_317():
    Q = np.diag([30.0, 20, 10, 5, 6, 7])
    Q[0, 3] = Q[3, 0] = 1.0
    w = read(with_changes(HINF, (("game", "Q1"), None), (("game", "Q2"), None),
                          (("game", "Q"), Q.tolist()))).weights
    np.testing.assert_allclose(w.Q, Q, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(w.Q1, np.diag(np.sqrt([30.0, 20, 10])), rtol=1e-15)


def test_explicit_robot_parameters_are_accepted():
    links = preset_parameters("uarm")["links"]
    problem = read(with_changes(HINF, (("robot",), {"links": links, "viscous_friction": 0.01})))
    np.testing.assert_array_equal(problem.robot.masses, [link["mass"] for link in links])
    np.testing.assert_array_equal(problem.robot.viscous_friction, [0.01] * 3)


@pytest.mark.parametrize("base, change, path, match", [
    (HINF, (("game", "Q1"), [[1, 0], [0, 1]]), "game.Q1", "has shape 2x2"),
    (HINF, (("game", "R"), [[3.5, 1, 0], [0, 3.5, 0], [0, 0, 3.5]]), "game.R", "not symmetric"),
    (HINF, (("game", "gamma"), -1), "game.gamma", "out of range"),
    (HINF, (("game", "gamma"), "max"), "game.gamma", "not a valid choice"),
    (HINF, (("game", "gamma"), None), "game.gamma", "missing required key"),
    (HINF, (("game", "gamma_margin"), 0.1), "game.gamma_margin", "only to 'gamma: min'"),
    (HINF, (("game", "Q"), 30), "game.Q1", "either Q"),
    (HINF, (("game", "Q3"), 1), "game.Q3", "unknown key"),
    (HINF, (("controller", "dt"), 0), "controller.dt", "out of range"),
    (HINF, (("robot",), "puma"), "robot", "not a valid choice"),
    (HINF, (("gain",), 1), "gain", "unknown key"),
    (HINF, (("simulation",), dict(SHORT_RUN, dt=0.003)), "controller", "not a multiple"),
    (HINF, (("simulation",), with_changes(SHORT_RUN, ((*DISTURBANCE, "rate"), 0))),
     "simulation.cases.with_disturbance.disturbance.rate.0", "out of range"),
    (HINF, (("simulation",), with_changes(SHORT_RUN, ((*DISTURBANCE, "sigma"), 0.5))),
     "simulation.cases.with_disturbance.disturbance.sigma", "unknown key"),
    (HINF, (("simulation",), with_changes(SHORT_RUN, ((*DISTURBANCE, "t_start"), None))),
     "simulation.cases.with_disturbance.disturbance.t_start", "missing required key"),
    (MIXED, (("game", "R"), 4), "game", "exactly one of gamma"),
    (MIXED, (("game", "R_rtol"), 0.1), "game.R_rtol", "unknown key"),
    (MIXED, (("game", "Q2"), [1, 2, 3]), "game.Q2", "has shape 3x3"),
])
def test_bad_fields_are_spec_errors_at_their_path(base, change, path, match):
    with pytest.raises(SpecError) as info:
        read(with_changes(base, change))
    assert info.value.path == path and info.value.line is not None
    assert match in str(info.value)


def test_mixed_q1_scalar_is_accepted_as_scaled_identity():
    """A scalar is s·I of the size the kind needs (2n for the mixed weights)."""
    w = read(with_changes(MIXED, (("game", "Q1"), 5))).weights
    np.testing.assert_array_equal(w.Q1, 5 * np.eye(6))


@pytest.mark.parametrize("base, change, match", [
    (HINF, (("game", "gamma"), 1.5), r"R < γ²I fails: γ must exceed sqrt\(λmax\(R\)\) = 1\.871"),
    (HINF, (("game", "Q2"), -1), r"K > 0 fails"),
    (HINF, (("game", "R"), -3.5), r"R must be positive definite"),
    (MIXED, (("game", "Q2"), [1.5, 1, 1, 4, 4, 4]), r"Q1 > Q2 fails"),
    (MIXED, (("game", "Q2"), [0.15, 0.2, 0.25, 1, 1, 1]), r"Eq\. \(3\.21\) is not solved"),
])
def test_violated_conditions_are_synthesis_errors(base, change, match):
    data = with_changes(base, change)
    with pytest.raises(SynthesisError, match=match):
        KINDS[data["kind"]].solve(read(data))


@pytest.mark.parametrize("name", ["ch3_game_hinf", "ch3_game_h2", "ch3_game_mixed"])
def test_extreme_values_give_toolbox_errors_only(name):
    assert extremes_survive(ROOT / "specs" / f"{name}.yaml") == []


def test_singular_q_block_is_a_synthesis_error():
    data = with_changes(HINF, (("game", "Q1"), None), (("game", "Q2"), None),
                        (("game", "Q"), [30, 30, 30, 30, 0, 30]))
    with pytest.raises(SynthesisError, match="velocity block"):
        read(data)


def test_gamma_min_is_the_smallest_gamma_r_admits_plus_the_margin():
    kind = KINDS["game_hinf"]
    for changes, factor in (([(("game", "gamma"), "min")], 1.01),
                            ([(("game", "gamma"), "min"), (("game", "gamma_margin"), 0.1)], 1.1)):
        solution = kind.solve(read(with_changes(HINF, *changes)))
        assert solution.gamma == pytest.approx(factor * math.sqrt(3.5), rel=1e-14)
        assert solution.gamma_source == "min"


def test_h2_limit_has_r1_equal_to_the_cholesky_factor_of_r():
    solution = KINDS["game_hinf"].solve(read(with_changes(HINF, (("game", "gamma"), "h2_limit"))))
    assert math.isinf(solution.gamma)
    np.testing.assert_allclose(solution.T0[3:], np.hstack([2 * I3, I3]) * math.sqrt(3.5), rtol=1e-15)


def test_mixed_gamma_derived_from_the_printed_r_is_reported():
    kind = KINDS["game_mixed"]
    data = with_changes(MIXED, (("game", "gamma"), None), (("game", "R"), [4.14, 4, 3.86]))
    problem = read(data)
    solution = kind.solve(problem)
    cert = kind.certify(problem, solution)
    assert solution.gamma == pytest.approx(3.0, abs=2e-3)
    assert solution.gamma_source == "Eq. (3.26) from R"
    assert cert.passed and 0 < cert.figures["R_mismatch"] < 2e-3
    assert "gamma = 3.00" in kind.describe(problem, solution, cert)
    assert "Eq. (3.26) from R" in kind.describe(problem, solution, cert)


# ---------------------------------------------------------------------------- artifact

@pytest.mark.parametrize("data", [HINF, with_changes(HINF, (("game", "gamma"), "min")),
                                  with_changes(HINF, (("game", "gamma"), "h2_limit")), MIXED,
                                  with_changes(MIXED, (("game", "gamma"), None),
                                               (("game", "R"), [4.14, 4, 3.86]))],
                         ids=["hinf", "min", "h2_limit", "mixed", "mixed_from_R"])
def test_store_load_round_trip_and_verify(data, tmp_path, capsys):
    kind, problem, solution, path, loaded_problem, loaded = round_trip(data, tmp_path)
    for name in ("T0", "R", "K", "K2"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(solution, name))
    assert loaded.gamma == solution.gamma and loaded.gamma_source == solution.gamma_source
    assert loaded_problem.robot.to_dict() == problem.robot.to_dict()
    for name in vars(problem.weights):
        want, got = getattr(problem.weights, name), getattr(loaded_problem.weights, name)
        assert np.array_equal(want, got) if isinstance(want, np.ndarray) else want == got, name
    recomputed = kind.certify(loaded_problem, loaded)
    stored = read_artifact(path).root.get("certificate").attrs
    assert recomputed.passed and set(f"check_{c}" for c in recomputed.checks) <= set(stored)
    assert main(["verify", str(path)]) == 0
    assert "verified (all checks pass)" in capsys.readouterr().out


def test_verify_recomputes_from_the_stored_arrays(tmp_path, capsys):
    """A forged K (hash recomputed) fails the certificate that verify recomputes."""
    path = built(HINF, tmp_path)

    def negate_k(root):
        root.get("solution").items["K"] = -root.get("solution/K")

    assert main(["verify", str(rewritten(path, tmp_path, negate_k))]) == 1
    assert "K_positive_definite" in capsys.readouterr().out


def test_runtime_law_from_artifact_equals_the_stage_1_law(tmp_path):
    for data, design in ((HINF, game_hinf_design(2.2, 2 * I3, I3, 3.5 * I3)),
                         (MIXED, mixed_h2hinf_design(MIXED_Q1, MIXED_Q2, gamma=3.0))):
        controller = runtime.load(built(data, tmp_path))
        direct = GameHinfLaw(read(data).robot, design.T0, design.R, dt=1e-3)
        assert controller.dt == direct.dt
        for m in random_measurements(3):
            np.testing.assert_array_equal(controller.step(0.0, m).u, direct.step(0.0, m).u)




@pytest.mark.parametrize("edit, match", [
    (set_item("solution/R", -np.eye(3)), "/solution: R must be positive definite"),
    (set_item("solution/R", np.eye(2)), r"'/solution/R' has shape \(2, 2\)"),
    (set_item("solution/T0", 2 * np.eye(6)), r"first block row \[I, 0\]"),
    (set_item("solution/T0", np.full((6, 6), np.nan)), "non-finite"),
    (set_attr("solution", "dt", 0.0), "'/solution attr dt' = 0.0 must be > 0"),
    (set_attr("solution", "dt", "fast"), "'/solution attr dt' is str, expected float64"),
    (set_item("problem/robot/masses", np.array([1.0, -1.0, 1.0])), "robot parameters are invalid"),
])
def test_tampered_law_parameters_are_refused(edit, match, tmp_path):
    path = rewritten(built(HINF, tmp_path), tmp_path, edit)
    with pytest.raises(ArtifactError, match=match):
        runtime.load(path, allow_unverified=True)


# ---------------------------------------------------------------------------- J1, J2

def test_quadratic_cost_and_energy_on_analytic_signals():
    t = np.linspace(0.0, 2.0, 2001)
    x = np.column_stack([np.ones_like(t), t])
    u = np.column_stack([np.sin(np.pi * t)])
    Q, R = np.diag([2.0, 3.0]), np.array([[4.0]])
    # ∫(2 + 3 t² + 4 sin² πt) over [0, 1] = 2 + 1 + 2
    assert quadratic_cost(t, x, u, Q, R, 1.0) == pytest.approx(5.0, rel=1e-5)
    assert signal_energy(t, x, 2.0) == pytest.approx(2.0 + 8.0 / 3.0, rel=1e-5)


def test_decaying_sine_matches_sect_352_and_round_trips():
    dist = DecayingSine([-0.08, 0.04, -0.02], 2.0 * np.ones(3), 2 * np.pi * np.ones(3), 1.5)
    np.testing.assert_array_equal(dist(1.4999), np.zeros(3))
    t = 1.6
    expected = np.array([-0.08, 0.04, -0.02]) * np.exp(-2 * 0.1) * np.sin(2 * np.pi * 0.1)
    np.testing.assert_allclose(dist(t), expected, rtol=1e-14)
    scenario = Scenario(QuinticTrajectory(np.zeros(3), np.ones(3), np.ones(3)), 2.0, disturbance=dist)
    back = scenario_from_group(scenario_to_group(scenario)).disturbance
    assert isinstance(back, DecayingSine)
    np.testing.assert_array_equal(back(t), dist(t))


def independent_w(problem, solution, plant, case) -> np.ndarray:
    """w from the closed loop M0 ṡ + C0 s = u* + w (Eq. 3.6), with ṡ from the true acceleration."""
    n, T0 = 3, solution.T0
    out = []
    for k in range(case.t.size):
        q, qd = case.q[k], case.qd[k]
        qdd = plant.forward_dynamics(q, qd, case.tau[k] + case.tau_disturbance[k])
        ref = case.scenario.reference(case.t[k])
        e = np.concatenate([q - ref[0], qd - ref[1]])
        s = T0[n:] @ e
        s_dot = T0[n:] @ np.concatenate([qd - ref[1], qdd - ref[2]])
        u = -np.linalg.solve(solution.R, s)
        out.append(problem.robot.mass_matrix(q) @ s_dot + problem.robot.coriolis_matrix(q, qd) @ s - u)
    return np.array(out)


def simpson_until(t, f, t_r):
    """∫_0^t_r f dt by Simpson's rule: another quadrature than the indexes' trapezoidal one."""
    keep = t <= t_r + 1e-12
    return float(scipy.integrate.simpson(f[keep], x=t[keep]))


class _Case:
    def __init__(self, group):
        self.t, self.q, self.qd = group.items["t"], group.items["q"], group.items["qd"]
        self.q_ref, self.qd_ref = group.items["q_ref"], group.items["qd_ref"]
        self.tau, self.tau_disturbance = group.items["tau"], group.items["tau_disturbance"]
        self.scenario = scenario_from_group(group.get("scenario"))
        self.attrs = group.attrs


@pytest.mark.parametrize("base", [HINF, MIXED], ids=["hinf", "mixed"])
def test_simulated_j1_is_nonpositive_and_matches_eq_36(base, tmp_path):
    """Table 3.1's J1 ≤ 0: the H∞ constraint holds along the simulated run with mismatch and
    disturbance, with w computed independently from the closed-loop identity (3.6)."""
    data = with_changes(base, (("simulation",), SHORT_RUN))
    kind = KINDS[data["kind"]]
    problem = read(data)
    solution = kind.solve(problem)
    artifact = read_artifact(built(data, tmp_path))
    plant = robot_from_group(artifact.root.get("simulation/plant"))
    Q_hinf, Q_h2 = (problem.weights.Q,) * 2 if base is HINF else (MIXED_Q1, MIXED_Q2)
    for name in ("without_disturbance", "with_disturbance"):
        case = _Case(artifact.root.get(f"simulation/{name}"))
        x = np.hstack([case.q - case.q_ref, case.qd - case.qd_ref])
        u = -(np.linalg.inv(solution.R) @ solution.T0[3:] @ x.T).T
        w = independent_w(problem, solution, plant, case)
        uRu = np.einsum("ti,ij,tj->t", u, solution.R, u)
        J1 = simpson_until(case.t, np.einsum("ti,ij,tj->t", x, Q_hinf, x) + uRu
                           - solution.gamma**2 * np.sum(w**2, axis=1), 2.0)
        J2 = simpson_until(case.t, np.einsum("ti,ij,tj->t", x, Q_h2, x) + uRu, 2.0)
        assert case.attrs["J1"] == pytest.approx(J1, rel=1e-5)
        assert case.attrs["J2"] == pytest.approx(J2, rel=1e-5)
        assert case.attrs["J1"] < 0 < case.attrs["J2"]


def test_h2_limit_applies_the_same_torques_for_scalar_weights():
    """Eq. (3.18): with Q1 = η1 I, Q2 = η2 I, R = r I the torque does not depend on γ, so the
    H2 limit and the γ = 2.2 design run identically; only u* (hence J2) is scaled by R1."""
    hinf, h2 = (read_artifact(ROOT / "artifacts" / f"{n}.h5") for n in ("ch3_game_hinf", "ch3_game_h2"))
    for case in ("without_disturbance", "with_disturbance"):
        a, b = hinf.root.get(f"simulation/{case}"), h2.root.get(f"simulation/{case}")
        np.testing.assert_allclose(a.items["tau"], b.items["tau"], rtol=1e-9, atol=1e-12)
        assert "J1" in a.attrs and "J1" not in b.attrs
        rho2 = 1.0 / (1 / 3.5 - 1 / 2.2**2)                # R1ᵀR1 = ρ² I for γ = 2.2 (3.16)
        assert 3.5 / rho2 < b.attrs["J2"] / a.attrs["J2"] < 1.0
