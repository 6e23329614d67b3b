"""Tests of the ``underactuated_lpv`` kind.  References: the LMI (5.8) re-evaluated with numpy
eigenvalues at the solution (independent of the solver's assembly), the analytic bound
γ ≥ 1 of (5.5) (w̄ and ū enter through the same B̄ and z contains ū), and for the closed loop
the stated set-point and the simulated plant's actuation log."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

import runtime
from runtime.artifact import Artifact
from runtime.errors import ArtifactError
from runtime.robots.actuation import FREE, LOCKED
from runtime.sim import run
from synth.artifact import new_root
from synth.kinds import KINDS
from synth.methods.underactuated_lpv import lmi_58_eigenvalues
from tests.unit.kind_spec_helpers import read, with_changes


SPEC = Path(__file__).resolve().parents[2] / "specs" / "ch5_apa_lmi.yaml"


def _small_spec() -> dict:
    """``specs/ch5_apa_lmi.yaml`` on a 3 x 3 grid."""
    data = yaml.safe_load(SPEC.read_text())
    for phase in data["phases"]:
        for p in phase["lmi"]["scheduling"]:
            p["points"] = 3
    return data


#: The smallest spec of the kind (``tests/unit/test_kinds.py``): 3 x 3 grids, no simulation.
SMALL = with_changes(_small_spec(), (("simulation",), None))


@pytest.fixture(scope="module")
def small_design():
    """(problem without simulation, solution) of :func:`_small_spec`, solved once."""
    problem = read(SMALL)
    return problem, KINDS["underactuated_lpv"].solve(problem)


def test_solution_satisfies_5_8_and_gamma_is_at_least_one(small_design):
    problem, solution = small_design
    for design, sol in zip(problem.designs, solution.phases):
        worst, smallest = lmi_58_eigenvalues(design, sol.X, sol.gamma, design.grid)
        assert worst < 0 and smallest > 0
        assert 1.0 <= sol.gamma_opt < 1.001
        worst_below, _ = lmi_58_eigenvalues(design, sol.X, 0.99, design.grid)
        assert worst_below > 0


def test_closed_loop_reaches_the_setpoint_under_the_scaled_disturbance(small_design):
    """The book's APA motion with the Sect. 5.6.2 disturbance scaled to 30 % of our joint-1
    torque at 0.3 s (the ratio the book states; ``docs/results.md``), phase 2 shortened to 1 s:
    joint 2 is locked within the switching tolerance of 20 deg, every joint ends within 0.5 deg
    of it, and no torque is ever commanded at the free passive joint."""
    data = _small_spec()
    data["phases"][1]["T"] = [1.0, 1.0]
    data["controller"] = {"dt": 0.002}
    sim = data["simulation"]
    sim.update(dt=0.002, duration=3.0, index_horizon=3.0)
    sim["cases"] = {"scaled": sim["cases"]["with_disturbance_30_percent"]}
    kind = KINDS["underactuated_lpv"]
    problem = read(data)                          # same grids and bases: the design is shared
    solution = small_design[1]
    assert kind.certify(problem, solution).passed
    root = new_root(kind.name, "test", "0" * 64, True)
    kind.store(problem, solution, root)
    (_, scenario), = problem.simulation.cases
    result = run(runtime.controller_from_artifact(Artifact("memory", root)),
                 problem.simulation.plant, scenario)
    setpoint = np.deg2rad(20.0)
    assert np.rad2deg(np.abs(result.q[-1] - setpoint)).max() < 0.5
    law = result.logs["law"]
    switched = np.flatnonzero(np.diff(law))
    assert switched.size == 1 and law[-1] == 1
    codes = result.logs["actuation"]
    assert np.all(codes[:switched[0] + 1, 1] == FREE) and codes[-1, 1] == LOCKED
    assert abs(np.rad2deg(result.q[switched[0] + 1, 1]) - 20.0) <= 0.1 + 1e-9
    assert np.all(result.tau_command[codes == FREE] == 0.0)
    assert np.all(result.tau[:, 1] == 0.0)


def _stored(problem, solution):
    kind = KINDS["underactuated_lpv"]
    root = new_root(kind.name, "test", "0" * 64, True)
    kind.store(problem, solution, root)
    return root


def test_published_matrices_of_some_phases_survive_the_artifact(small_design):
    """Phase 1 gives X_i without γ (the design's γ is used), phase 2 gives neither: the loaded
    problem has the same matrices and recomputes the same figures, against (5.8) evaluated
    directly at the design's γ."""
    problem, solution = small_design
    first, second = problem.designs
    designs = (dataclasses.replace(first, published_gamma=None),
               dataclasses.replace(second, published_X=None, published_gamma=None))
    partial = dataclasses.replace(problem, designs=designs)
    kind = KINDS["underactuated_lpv"]
    loaded, _ = kind.load(Artifact("memory", _stored(partial, solution)))
    assert np.array_equal(loaded.designs[0].published_X, first.published_X)
    assert loaded.designs[0].published_gamma is None and loaded.designs[1].published_X is None
    worst, smallest = lmi_58_eigenvalues(first, first.published_X, solution.phases[0].gamma,
                                         first.grid)
    figures = kind.certify(loaded, solution).figures
    name = problem.schedule.phases[0].name
    assert figures[f"{name}_published_X_max_lmi_eig"] == pytest.approx(worst, rel=1e-12)
    assert figures[f"{name}_published_X_min_X_eig"] == pytest.approx(smallest, rel=1e-12)
    assert not any(k.startswith(problem.schedule.phases[1].name + "_published") for k in figures)


def test_published_phase_index_out_of_range_is_refused(small_design):
    root = _stored(*small_design)
    root.get("problem/published").items["phases"] = np.array([0, 2], np.int64)
    with pytest.raises(ArtifactError, match=r"published/phases' = \[0, 2\] must be distinct"):
        KINDS["underactuated_lpv"].load(Artifact("memory", root))


def test_each_phase_law_commands_the_torque_5_6_of_its_gain(small_design):
    """Each phase's law (loaded from the artifact) commands the torque (5.6) of
    ``runtime.underactuated.quasi_lpv_torque`` for its own ū = F(ρ) x̃_c (ρ clamped to the
    certified box) and its planned reference, to 1e-12 of the torque, at random states with
    the locked joints' velocities as measured (the law zeroes them)."""
    from runtime.laws.base import Measurement
    from runtime.underactuated import quasi_lpv_torque

    supervisor = runtime.controller_from_artifact(Artifact("memory", _stored(*small_design)))
    rng = np.random.default_rng(5)
    for law in supervisor.bank.values():
        c = law.controlled
        for _ in range(5):
            q, qd = rng.uniform(0.0, 0.4, 3), rng.normal(0.0, 0.3, 3)
            m = Measurement(q, qd, np.zeros(3), np.zeros(3), np.zeros(3),
                            configuration=law.phase.configuration)
            law.reset()
            command = law.step(0.1, m)
            _, q_d, qd_d, qdd_d, qd_held = law.sample(0.1, m)
            x = np.concatenate([q[c] - q_d, qd[c] - qd_d])
            rho, _, _ = law.region.admit(x[law.rho_index], x[law.rate_index], law.rate_known)
            u = law.scheduled.control(x, rho)
            reference = quasi_lpv_torque(law.nominal, law.phase, q, qd, qd_d, qdd_d, u)
            assert np.all(qd_held[list(law.phase.locked)] == 0.0)
            np.testing.assert_allclose(command.u, reference, rtol=0,
                                       atol=1e-12 * np.abs(reference).max())
