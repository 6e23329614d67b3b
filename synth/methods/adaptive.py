"""Kinds ``adaptive_hinf`` (Sect. 4.2) and ``neural_hinf`` (Sect. 4.3): adaptive nonlinear H∞
laws on a game-theory H∞ design (Sect. 3.3.1).

Both learn the model mismatch Δf(x_e) of Eq. (4.3) online: ``adaptive_hinf`` through the
linear parameterization Y θ̂ (Eqs. 4.4, 4.6), ``neural_hinf`` through n tanh networks ΞΘ with
a variable-structure term (Eqs. 4.8–4.12); both keep the estimate in the region θ̂ᵀθ̂ ≤ M_θ + δ
by the projection (4.7).  The spec's ``game`` section is that of ``game_hinf``
(``synth.problems.game_design``); ``adaptation`` holds S (or Z), M_θ, δ and θ(0); ``network`` holds
the hidden layers.  The certificate is the H∞ design's plus the conditions of the update law
(:func:`synth.verify.game.certify_adaptation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.laws.adaptive import stored_region
from runtime.laws.neural import book_hidden_layers
from runtime.layout import Layout
from runtime.layouts import LAYOUTS
from synth.errors import SynthesisError
from synth.problems.game_design import (GameProblem, GameSolution, certify_hinf, load_hinf,
                                        numerically_sound, read_header, read_hinf_weights,
                                        read_symmetric, solve_hinf, store_hinf, summary_hinf)
from synth.limits_spec import read_torque_limit
from synth.scenario_spec import read_controller_period, read_simulation
from synth.spec import Section, Spec
from synth.verify import Certificate
from synth.verify.game import SCALAR_TOL, certify_adaptation, scalar_deviation


@dataclass(frozen=True)
class Adaptation:
    """The update law's parameters, Eqs. (4.6)–(4.7) and (4.10).

    Attributes
    ----------
    weight : numpy.ndarray, shape (p, p)
        S (``adaptive_hinf``) or Z (``neural_hinf``).
    M_theta, delta : float
        The region θ̂ᵀθ̂ ≤ M_θ + δ of Eq. (4.7).
    theta0 : numpy.ndarray, shape (p,)
        θ̂(0) (Θ(0) for the networks).
    """

    weight: np.ndarray
    M_theta: float
    delta: float
    theta0: np.ndarray


@dataclass(frozen=True)
class Network:
    """The fixed hidden layers of Eq. (4.8) and the bound k(x_e) = c‖x̃‖ of Eq. (4.12).

    Attributes
    ----------
    weights : numpy.ndarray, shape (n, p, 5n)
        w_ij^k, network k's weight of input x_e,j into neuron i.
    biases : numpy.ndarray, shape (n, p)
        m_i^k.
    vsc_gain : float
        c ≥ 0 of k(x_e) (2 in Sect. 4.4.3).
    """

    weights: np.ndarray
    biases: np.ndarray
    vsc_gain: float


@dataclass(frozen=True)
class AdaptiveProblem:
    """An adaptive law: its H∞ design problem (that of ``game_hinf``) and the update law."""

    design: GameProblem
    adaptation: Adaptation
    network: Network | None

    @property
    def simulation(self):
        return self.design.simulation


def _read(spec: Spec, gain: str, read_network) -> AdaptiveProblem:
    """The H∞ design, the networks by ``read_network`` (robot, n) -> Network or None, and
    ``adaptation`` with its weight named ``gain``."""
    root = spec.root
    robot = read_header(root)
    weights = read_hinf_weights(root.section("game"), robot.n)
    network = read_network(root, robot.n)
    size = robot.parameter_vector().size if network is None else network.biases.size
    adaptation = _read_adaptation(root.section("adaptation"), gain, size)
    simulation = read_simulation(root, robot)
    limit = read_torque_limit(root, robot.n)
    dt = read_controller_period(root, simulation)
    root.finish()
    return AdaptiveProblem(GameProblem(robot, weights, dt, simulation, limit), adaptation,
                           network)


def read_adaptive_hinf(spec: Spec) -> AdaptiveProblem:
    """Spec schema of ``adaptive_hinf`` (``docs/specs.md``): ``game`` and ``adaptation`` (S)."""
    return _read(spec, "S", lambda root, n: None)


def read_neural_hinf(spec: Spec) -> AdaptiveProblem:
    """Spec schema of ``neural_hinf`` (``docs/specs.md``): ``game``, ``network`` and
    ``adaptation`` (Z)."""
    return _read(spec, "Z", lambda root, n: _read_network(root.section("network", optional=True), n))


def _read_adaptation(section: Section, gain: str, size: int) -> Adaptation:
    weight = read_symmetric(section, gain, size)
    M_theta = section.number("M_theta", min=0.0, strict_min=True)
    delta = section.number("delta", min=0.0, strict_min=True)
    theta0 = section.vector("theta0", size, np.zeros(size))
    section.finish()
    return Adaptation(weight, M_theta, delta, np.asarray(theta0, dtype=float))


def _read_network(section: Section, n: int) -> Network:
    """``neurons`` per network; ``weights`` (default: the book's ±1 of Eq. 4.11); ``biases`` or
    ``bias_limit`` (default: evenly spaced on [−1.5, 1.5]); ``vsc_gain`` (default 2)."""
    neurons = section.integer("neurons", 7, min=1, max=1000)
    if section.has("biases") and section.has("bias_limit"):
        raise section.error("give biases or bias_limit, not both", "bias_limit")
    try:
        book = book_hidden_layers(n, neurons, section.number("bias_limit", 1.5, min=0.0))
    except ValueError as exc:                      # a limit whose spacing overflows
        raise section.error(str(exc), "bias_limit") from None
    weights = _read_stack(section, "weights", n, (neurons, 5 * n)) if section.has("weights") \
        else np.array(book.weights)
    biases = _read_biases(section, n, neurons) if section.has("biases") else np.array(book.biases)
    vsc_gain = section.number("vsc_gain", 2.0, min=0.0)
    section.finish()
    return Network(weights, biases, vsc_gain)


def _read_stack(section: Section, key: str, n: int, shape: tuple[int, int]) -> np.ndarray:
    """One (p, 5n) matrix for every network, or a list of n of them, one per network."""
    value = section.raw(key)
    per_network = isinstance(value, list) and bool(value) and all(
        isinstance(item, list) and item and all(isinstance(row, list) for row in item)
        for item in value)
    if not per_network:
        return np.array(np.broadcast_to(section.matrix(key, shape), (n, *shape)))
    if len(value) != n:
        raise section.error(f"has {len(value)} matrices, expected {n} (one per network)", key)
    items = Section(section.spec, section.path + (key,), dict(enumerate(value)))
    return np.stack([items.matrix(k, shape) for k in range(n)])


def _read_biases(section: Section, n: int, neurons: int) -> np.ndarray:
    """A list of p biases for every network, or n lists of p (one per network)."""
    value = section.raw("biases")
    if isinstance(value, list) and value and all(isinstance(row, list) for row in value):
        return section.matrix("biases", (n, neurons))
    return np.array(np.broadcast_to(section.vector("biases", neurons), (n, neurons)))


def _solve(problem: AdaptiveProblem, gain: str) -> GameSolution:
    """The H∞ design (Sect. 3.3.1), after the update law's own conditions (``gain`` > 0,
    θ(0) in the region of Eq. (4.7), T12 = t I)."""
    solution = solve_hinf(problem.design.weights)
    a = problem.adaptation
    with numerically_sound(f"the eigenvalues of {gain}"):
        smallest = float(np.linalg.eigvalsh(a.weight)[0])
    if smallest <= 0:
        raise SynthesisError(f"{gain} > 0 fails (Sect. 4.2): λmin({gain}) = {smallest:.4g}; "
                             f"choose adaptation.{gain} = s I with s > 0")
    if a.theta0 @ a.theta0 > a.M_theta + a.delta:
        raise SynthesisError(f"theta0 lies outside the region of Eq. (4.7): theta0ᵀtheta0 = "
                             f"{a.theta0 @ a.theta0:.4g} > M_theta + delta = "
                             f"{a.M_theta + a.delta:.4g}; raise M_theta or shrink theta0")
    n = problem.design.robot.n
    deviation = scalar_deviation(solution.T0[n:, n:])
    if deviation > SCALAR_TOL:
        raise SynthesisError(
            f"the adaptive H∞ argument of Sect. 4.2 needs T12 = t I (T12 must commute with "
            f"M(q)), but T12 = R1ᵀQ2 deviates from it by {deviation:.2e} (relative); use "
            f"Q2 = η2 I (or a scalar velocity block of Q) and R = r I")
    return solution


def solve_adaptive_hinf(problem: AdaptiveProblem) -> GameSolution:
    """The H∞ design under the conditions of the update law (4.6)–(4.7) with weight S."""
    return _solve(problem, "S")


def solve_neural_hinf(problem: AdaptiveProblem) -> GameSolution:
    """The H∞ design under the conditions of the update law (4.10) with weight Z."""
    return _solve(problem, "Z")


def _certify(problem: AdaptiveProblem, solution: GameSolution, gain: str) -> Certificate:
    cert = certify_hinf(problem.design.weights, solution)
    a = problem.adaptation
    certify_adaptation(cert, gain, a.weight, a.M_theta, a.delta, a.theta0, solution.T0)
    return cert


def certify_adaptive_hinf(problem: AdaptiveProblem, solution: GameSolution) -> Certificate:
    """The H∞ design's certificate and the conditions of the update law (4.6)–(4.7)."""
    return _certify(problem, solution, "S")


def certify_neural_hinf(problem: AdaptiveProblem, solution: GameSolution) -> Certificate:
    """The H∞ design's certificate, the conditions of (4.10) and c ≥ 0 of Eq. (4.12)."""
    cert = _certify(problem, solution, "Z")
    cert.figures["vsc_gain"] = problem.network.vsc_gain
    cert.checks["vsc_gain_nonnegative"] = problem.network.vsc_gain >= 0
    return cert


def _store(problem: AdaptiveProblem, solution: GameSolution, root: Group, gain: str) -> Group:
    """The H∞ design and /problem/adaptation; returns the adaptation group."""
    store_hinf(problem.design, solution, root)
    a = problem.adaptation
    adaptation = Group({"M_theta": a.M_theta, "delta": a.delta},
                       {gain: a.weight, "theta0": a.theta0})
    root.group("problem").items["adaptation"] = adaptation
    return adaptation


def store_adaptive_hinf(problem: AdaptiveProblem, solution: GameSolution, root: Group) -> None:
    """The H∞ design, S, the region of (4.7), θ(0) and the names of θ's entries."""
    adaptation = _store(problem, solution, root, "S")
    adaptation.items["parameter_names"] = problem.design.robot.parameter_names


def store_neural_hinf(problem: AdaptiveProblem, solution: GameSolution, root: Group) -> None:
    """The H∞ design, Z, the region of (4.7), Θ(0) and the hidden layers of (4.8)."""
    _store(problem, solution, root, "Z")
    net = problem.network
    root.group("problem").items["network"] = Group(
        {"vsc_gain": net.vsc_gain}, {"weights": net.weights, "biases": net.biases})


def _load(artifact: Artifact, layout: Layout, gain: str, network: Network | None):
    design, solution = load_hinf(artifact, layout)
    region = Adaptation(*stored_region(artifact, layout, gain))
    return AdaptiveProblem(design, region, network), solution


def load_adaptive_hinf(artifact: Artifact) -> tuple[AdaptiveProblem, GameSolution]:
    """Problem and solution back from an ``adaptive_hinf`` artifact, for ``synth verify``."""
    return _load(artifact, LAYOUTS["adaptive_hinf"], "S", None)


def load_neural_hinf(artifact: Artifact) -> tuple[AdaptiveProblem, GameSolution]:
    """Problem and solution back from a ``neural_hinf`` artifact, for ``synth verify``."""
    layout = LAYOUTS["neural_hinf"]
    net = "problem/network"
    network = Network(layout.array(artifact, f"{net}/weights"),
                      layout.array(artifact, f"{net}/biases"),
                      layout.attr(artifact, net, "vsc_gain"))
    return _load(artifact, layout, "Z", network)


def summary_adaptive_hinf(problem: AdaptiveProblem, solution: GameSolution,
                          cert: Certificate) -> str:
    """The H∞ design's line, the number of adapted parameters and the region of (4.7)."""
    a = problem.adaptation
    return (f"{summary_hinf(solution, cert)}; {a.theta0.size} adapted parameters, "
            f"region theta'theta <= {a.M_theta + a.delta:.4g}")


def summary_neural_hinf(problem: AdaptiveProblem, solution: GameSolution,
                        cert: Certificate) -> str:
    """The H∞ design's line, the size of the networks and the region of (4.7)."""
    a = problem.adaptation
    return (f"{summary_hinf(solution, cert)}; {problem.network.biases.shape[1]} neurons x "
            f"{problem.design.robot.n} networks, region theta'theta <= {a.M_theta + a.delta:.4g}")
