"""Kinds ``game_hinf`` and ``game_mixed``: nonlinear H∞ (Sect. 3.3.1) and mixed H2/H∞
(Sect. 3.3.2) tracking control of a robot by game theory.

The spec's ``game`` section holds the weights and γ; the designs are
:func:`synth.solvers.game.game_hinf_design` and :func:`synth.solvers.game.mixed_h2hinf_design`;
the runtime laws (``runtime.laws.game``) apply Eqs. (3.7)–(3.8) with the stored T0 and R on
the stored nominal robot.  Every simulated case also reports the costs J1 and J2 of
Eqs. (3.19)–(3.20) (:func:`cost_indexes_game_hinf`, :func:`cost_indexes_game_mixed`), as
Table 3.1 does.

The H∞ design (reader, design, certificate, storage) lives in
``synth.problems.game_design``, shared with the adaptive kinds of Chapter 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.indexes import quadratic_cost, signal_energy
from runtime.layouts import LAYOUTS
from runtime.robots import PlanarArm
from runtime.sim import Result
from synth.errors import SynthesisError
from synth.problems.game_design import (GameProblem, GameSolution, certify_hinf,
                                        load_design, load_hinf, numerically_sound,
                                        read_header, read_hinf_weights, read_symmetric,
                                        solve_hinf, store_design, summary_hinf)
from synth.limits_spec import read_torque_limit
from synth.scenario_spec import read_controller_period, read_simulation
from synth.solvers.game import mixed_h2hinf_design, mixed_r_from_gamma
from synth.spec import Section, Spec
from synth.verify import Certificate
from synth.verify.game import certify_game_mixed as certify_mixed_conditions


@dataclass(frozen=True)
class MixedWeights:
    """The weights of the mixed problem (3.19)–(3.20) and γ, or the R to derive γ from.

    Attributes
    ----------
    Q1, Q2 : numpy.ndarray, shape (2n, 2n)
        H∞ weight of J1 and H2 weight of J2.
    gamma : float or None
        Attenuation level; R then follows from Eq. (3.26).
    R : numpy.ndarray, shape (n, n), or None
        Requested control weight; γ then follows from Eq. (3.26), as in Sect. 3.5.2.
    R_rtol : float or None
        Accepted relative inconsistency of a requested R with the form (3.26).
    """

    Q1: np.ndarray
    Q2: np.ndarray
    gamma: float | None
    R: np.ndarray | None
    R_rtol: float | None


def _read_mixed_weights(section: Section, n: int) -> MixedWeights:
    Q1, Q2 = read_symmetric(section, "Q1", 2 * n), read_symmetric(section, "Q2", 2 * n)
    if section.has("gamma") == section.has("R"):
        raise section.error("give exactly one of gamma (R then follows from Eq. 3.26) and R "
                            "(gamma then follows from Eq. 3.26)", None, "'gamma' or 'R'")
    gamma = section.number("gamma", None, min=0.0, strict_min=True)
    R = read_symmetric(section, "R", n, optional=True)
    rtol = section.number("R_rtol", 1e-2, min=1e-12, max=1.0) if R is not None else None
    section.finish()
    return MixedWeights(Q1, Q2, gamma, R, rtol)


def _read(spec: Spec, read_weights) -> GameProblem:
    """The robot, the ``game`` section by ``read_weights``, the simulation and control period."""
    root = spec.root
    robot = read_header(root)
    weights = read_weights(root.section("game"), robot.n)
    simulation = read_simulation(root, robot)
    limit = read_torque_limit(root, robot.n)
    dt = read_controller_period(root, simulation)
    root.finish()
    return GameProblem(robot, weights, dt, simulation, limit)


def read_game_hinf(spec: Spec) -> GameProblem:
    """Spec schema of ``game_hinf`` (``docs/specs.md``): the weights of Eq. (3.17) and γ."""
    return _read(spec, read_hinf_weights)


def read_game_mixed(spec: Spec) -> GameProblem:
    """Spec schema of ``game_mixed`` (``docs/specs.md``): Q1, Q2 of (3.19)–(3.20), γ or R."""
    return _read(spec, _read_mixed_weights)


# ---------------------------------------------------------------------------- solution

def solve_game_hinf(problem: GameProblem) -> GameSolution:
    """Eqs. (3.13)–(3.17)."""
    return solve_hinf(problem.weights)


def solve_game_mixed(problem: GameProblem) -> GameSolution:
    """Eqs. (3.21)–(3.26)."""
    w = problem.weights
    with numerically_sound("the mixed H2/H∞ design (3.21)–(3.26)"):
        design = mixed_h2hinf_design(w.Q1, w.Q2, gamma=w.gamma, R=w.R, rtol=w.R_rtol or 1e-2)
    return GameSolution(design.gamma, design.gamma_source, design.T0, design.R, design.K1,
                        design.K2)


def certify_game_hinf(problem: GameProblem, solution: GameSolution) -> Certificate:
    """The conditions of the H∞ design (:func:`synth.problems.game_design.certify_hinf`)."""
    return certify_hinf(problem.weights, solution)


def certify_game_mixed(problem: GameProblem, solution: GameSolution) -> Certificate:
    """The conditions of the mixed design (:func:`synth.verify.game.certify_game_mixed`)."""
    w = problem.weights
    try:
        R_of_326 = mixed_r_from_gamma(solution.gamma, w.Q1, w.Q2)
    except SynthesisError:
        R_of_326 = None                        # Q1 > Q2 > 0 fails; the certificate says so
    return certify_mixed_conditions(w.Q1, w.Q2, solution.gamma, solution.T0, solution.K,
                                    solution.K2, solution.R, R_of_326, w.R, w.R_rtol)


# ---------------------------------------------------------------------------- J1 and J2

def transformed_disturbance(nominal: PlanarArm, plant: PlanarArm, T0: np.ndarray,
                            result: Result) -> np.ndarray:
    """w = M0 T12 M0⁻¹ δ of Eq. (3.6) at every sample of a simulated run, shape (N, n).

    δ = M0 q̈ + C0 q̇ + F0 + G0 − τ (Eq. 3.2) lumps the model mismatch and the disturbance;
    q̈ is the true plant's acceleration under the held torque and the disturbance at the
    sample, so that M0 ṡ + C0 s = u* + w holds exactly there.
    """
    n = nominal.n
    T12 = T0[n:, n:]
    w = np.empty_like(result.tau)
    for k in range(result.t.size):
        q, qd, tau = result.q[k], result.qd[k], result.tau[k]
        qdd = plant.forward_dynamics(q, qd, tau + result.tau_disturbance[k])
        delta = nominal.inverse_dynamics(q, qd, qdd) - tau
        mass = nominal.mass_matrix(q)
        w[k] = mass @ (T12 @ np.linalg.solve(mass, delta))
    return w


def cost_indexes(problem: GameProblem, solution: GameSolution, plant: PlanarArm,
                 result: Result, Q_hinf: np.ndarray, Q_h2: np.ndarray) -> dict:
    """J2 (3.19) with weight ``Q_h2`` and, for finite γ, J1 (3.20) with ``Q_hinf``, of a
    simulated run over [0, t_r].

    x̃ and u* = −R⁻¹BᵀT0x̃ are taken from the simulated states and w from
    :func:`transformed_disturbance`; the terminal weights Q1f, Q2f are zero.
    """
    n = problem.robot.n
    x_tilde = np.hstack([result.q - result.q_ref, result.qd - result.qd_ref])       # Eq. (3.3)
    u = -np.linalg.solve(solution.R, solution.T0[n:] @ x_tilde.T).T                 # Eq. (3.14)
    t_r = result.indexes["t_r"]
    out = {"J2": quadratic_cost(result.t, x_tilde, u, Q_h2, solution.R, t_r)}
    if np.isfinite(solution.gamma):
        energy = signal_energy(result.t, transformed_disturbance(problem.robot, plant, solution.T0,
                                                                 result), t_r)
        out["J1"] = quadratic_cost(result.t, x_tilde, u, Q_hinf, solution.R, t_r) \
            - solution.gamma**2 * energy
    return out


def cost_indexes_game_hinf(problem: GameProblem, solution: GameSolution, plant: PlanarArm,
                           result: Result) -> dict:
    """J1 and J2 with the Q of Eq. (3.17) (J1 is then the criterion (3.9) with x̃(0) = 0,
    ≤ 0 for a design that attenuates)."""
    Q = problem.weights.Q
    return cost_indexes(problem, solution, plant, result, Q, Q)


def cost_indexes_game_mixed(problem: GameProblem, solution: GameSolution, plant: PlanarArm,
                            result: Result) -> dict:
    """J1 with Q1 (3.20) and J2 with Q2 (3.19)."""
    w = problem.weights
    return cost_indexes(problem, solution, plant, result, w.Q1, w.Q2)


# ---------------------------------------------------------------------------- artifact

def store_game_mixed(problem: GameProblem, solution: GameSolution, root: Group) -> None:
    """/problem/robot, /problem/weights (Q1, Q2, and R if γ came from it) and /solution."""
    w = problem.weights
    weights = Group({"gamma_choice": "given" if w.R is None else "from_R"},
                    {"Q1": w.Q1, "Q2": w.Q2})
    if w.R is not None:
        weights.items["R"] = w.R
        weights.attrs["R_rtol"] = w.R_rtol
    store_design(problem, solution, root, weights, {"K1": solution.K, "K2": solution.K2})


def load_game_hinf(artifact: Artifact) -> tuple[GameProblem, GameSolution]:
    """Problem and solution back from a ``game_hinf`` artifact, for ``synth verify``."""
    return load_hinf(artifact, LAYOUTS["game_hinf"])


def load_game_mixed(artifact: Artifact) -> tuple[GameProblem, GameSolution]:
    """Problem and solution back from a ``game_mixed`` artifact, for ``synth verify``."""
    layout = LAYOUTS["game_mixed"]
    layout.check(artifact.root)
    w = "problem/weights"
    requested = layout.attr(artifact, w, "gamma_choice") == "from_R"
    weights = MixedWeights(layout.array(artifact, f"{w}/Q1"), layout.array(artifact, f"{w}/Q2"),
                           None if requested else layout.attr(artifact, "solution", "gamma"),
                           layout.array(artifact, f"{w}/R") if requested else None,
                           layout.attr(artifact, w, "R_rtol") if requested else None)
    return load_design(artifact, layout, weights, "K1", "K2")


def summary_game_hinf(problem: GameProblem, solution: GameSolution, cert: Certificate) -> str:
    """One line: γ and how it was obtained, and the margin of each condition."""
    return summary_hinf(solution, cert)


def summary_game_mixed(problem: GameProblem, solution: GameSolution, cert: Certificate) -> str:
    """One line: γ, R of (3.26) and the margins of K1, K2."""
    f = cert.figures
    R = ", ".join(f"{v:.4g}" for v in np.diag(solution.R))
    return (f"gamma = {solution.gamma:.4f} ({solution.gamma_source}), diag R = [{R}], "
            f"min eig K1 = {f['min_eig_K1']:.4g}, K2 = {f['min_eig_K2']:.4g}")
