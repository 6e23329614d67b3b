"""The game-theory H∞ design of Sect. 3.3.1 as the kinds built on it use it: ``game_hinf``
and ``game_mixed`` (``synth.methods.game``) and the adaptive kinds of Chapter 4
(``synth.methods.adaptive``).

Plain helpers: the spec readers of the robot header and the weights of Eq. (3.17), the
design (3.13)–(3.17) and its certificate, and the /problem/robot, /problem/weights and
/solution groups every game-theory artifact holds, written and read back through the kind's
layout (``runtime.layouts``).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.layout import Layout
from runtime.robots import PlanarArm
from runtime.stored import robot_from_group, robot_to_group
from runtime.laws.limits import stored_torque_limit
from synth.limits_spec import store_torque_limit
from synth.errors import SynthesisError
from synth.robot_spec import read_robot
from synth.scenario_spec import SimulationPlan
from synth.solvers.game import game_hinf_design, game_min_gamma, weight_q
from synth.spec import Section
from synth.verify import Certificate
from synth.verify.game import certify_game_hinf

#: The words ``gamma`` accepts besides a number (kinds built on the H∞ design).
GAMMA_WORDS = ("min", "h2_limit")


@dataclass(frozen=True)
class HinfWeights:
    """The weights of Eq. (3.17) and the requested attenuation level of the criterion (3.9).

    Attributes
    ----------
    Q1, Q2, Q12 : numpy.ndarray, shape (n, n)
        Factors and cross block of Q = [[Q1ᵀQ1, Q12], [Q12ᵀ, Q2ᵀQ2]].
    R : numpy.ndarray, shape (n, n)
        Control weight.
    gamma : float or str
        γ, or ``"min"`` (the smallest γ that R admits, times 1 + ``gamma_margin``), or
        ``"h2_limit"`` (γ → ∞).
    gamma_margin : float or None
        Relative margin above sqrt(λmax(R)) when ``gamma`` is ``"min"``.
    """

    Q1: np.ndarray
    Q2: np.ndarray
    Q12: np.ndarray
    R: np.ndarray
    gamma: float | str
    gamma_margin: float | None

    @property
    def Q(self) -> np.ndarray:
        """The assembled state weight of Eq. (3.17), shape (2n, 2n)."""
        return weight_q(self.Q1, self.Q2, self.Q12)


@dataclass(frozen=True)
class GameProblem:
    """A game-theory design problem: the nominal robot, the weights, the control period.

    ``weights`` is :class:`HinfWeights` or, for ``game_mixed``, its own weights type.
    """

    robot: PlanarArm
    weights: object
    dt: float
    simulation: SimulationPlan | None
    torque_limit: np.ndarray | None = None      # N m per joint (``controller.torque_limit``)


@dataclass(frozen=True)
class GameSolution:
    """T0 and R the law runs on (Eq. 3.14), the K of P (3.12) that certify them, and γ.

    Attributes
    ----------
    gamma : float
        The attenuation level designed for (``inf`` for the H2 limit).
    gamma_source : str
        How γ was obtained: ``given``, ``min``, ``h2_limit`` or ``Eq. (3.26) from R``.
    T0 : numpy.ndarray, shape (2n, 2n)
        Eq. (3.15), or (3.23) for the mixed design.
    R : numpy.ndarray, shape (n, n)
        The control weight of u* = −R⁻¹BᵀT0x̃ (for the mixed design, Eq. (3.26)).
    K : numpy.ndarray, shape (n, n)
        K of Eq. (3.15), or K1 of Eq. (3.24) for the mixed design.
    K2 : numpy.ndarray, shape (n, n), or None
        K2 of Eq. (3.22) (mixed design only).
    """

    gamma: float
    gamma_source: str
    T0: np.ndarray
    R: np.ndarray
    K: np.ndarray
    K2: np.ndarray | None = None


# ---------------------------------------------------------------------------- spec

def read_header(root: Section) -> PlanarArm:
    """``kind``, ``name``, ``description`` consumed; the ``robot`` (preset or explicit)."""
    root.string("kind")
    root.string("name")
    root.raw("description", "")
    return read_robot(root)


def read_symmetric(section: Section, key: str, size: int, *, optional: bool = False) -> np.ndarray | None:
    """A (size, size) matrix in the spec shorthand that must be symmetric (exactly symmetrized);
    ``None`` if ``optional`` and absent."""
    if optional and not section.has(key):
        section.raw(key, None)
        return None
    matrix = section.matrix(key, (size, size))
    if np.abs(matrix - matrix.T).max() > 1e-12 * max(np.abs(matrix).max(), 1.0):
        raise section.error(f"{key} is not symmetric", key, "a symmetric matrix")
    return 0.5 * matrix + 0.5 * matrix.T              # never overflows, unlike (M + Mᵀ)/2


def read_hinf_weights(section: Section, n: int) -> HinfWeights:
    """The ``game`` section of the H∞ design: ``Q1``, ``Q2`` (, ``Q12``) or ``Q``; ``R``; ``gamma``."""
    factors = [key for key in ("Q1", "Q2", "Q12") if section.has(key)]
    if section.has("Q") == bool(factors):
        raise section.error("give either Q (the 2n x 2n weight of Eq. 3.17) or its factors "
                            "Q1, Q2 (and optionally Q12)", factors[0] if factors else None,
                            "'Q', or 'Q1' and 'Q2'")
    if section.has("Q"):
        Q1, Q2, Q12 = _factors(read_symmetric(section, "Q", 2 * n), n)
    else:
        Q1, Q2 = section.matrix("Q1", (n, n)), section.matrix("Q2", (n, n))
        Q12 = section.matrix("Q12", (n, n), np.zeros((n, n)))
    R = read_symmetric(section, "R", n)
    if isinstance(section.raw("gamma"), str):
        gamma = section.string("gamma", choices=GAMMA_WORDS)
    else:
        gamma = section.number("gamma", min=0.0, strict_min=True)
    if gamma == "min":
        margin = section.number("gamma_margin", 0.01, min=0.0, strict_min=True, max=1.0)
    elif section.has("gamma_margin"):
        raise section.error("gamma_margin applies only to 'gamma: min'", "gamma_margin")
    else:
        margin = None
    section.finish()
    return HinfWeights(Q1, Q2, Q12, R, gamma, margin)


def _factors(Q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q1, Q2 (upper Cholesky factors of the diagonal blocks) and Q12 of Eq. (3.17)."""
    blocks = []
    for name, block in (("position", Q[:n, :n]), ("velocity", Q[n:, n:])):
        try:
            blocks.append(np.linalg.cholesky(block).T)
        except np.linalg.LinAlgError:
            raise SynthesisError(f"Q of Eq. (3.17) must be positive definite (Eq. 3.9), but its "
                                 f"{name} block is not; raise the diagonal of game.Q") from None
    return blocks[0], blocks[1], Q[:n, n:].copy()


# ---------------------------------------------------------------------------- design

@contextmanager
def numerically_sound(what: str):
    """Report a numerical breakdown of ``what`` (overflow, non-finite or singular matrices,
    from weights of extreme magnitude) as a SynthesisError instead of a traceback."""
    try:
        yield
    except (ArithmeticError, ValueError) as exc:        # numpy.linalg.LinAlgError is a ValueError
        raise SynthesisError(f"{what} broke down numerically ({exc}); give weights, R and gamma "
                             f"of moderate magnitude") from None


def solve_hinf(weights: HinfWeights) -> GameSolution:
    """The H∞ design of Sect. 3.3.1 for the requested γ, the smallest γ R admits, or γ → ∞."""
    if weights.gamma == "h2_limit":
        gamma = math.inf
    elif weights.gamma == "min":
        with numerically_sound("sqrt(λmax(R))"):
            gamma = game_min_gamma(weights.R) * (1.0 + weights.gamma_margin)
    else:
        gamma = weights.gamma
    with numerically_sound("the H∞ design (3.13)–(3.17)"):
        design = game_hinf_design(gamma, weights.Q1, weights.Q2, weights.R, weights.Q12)
    source = weights.gamma if isinstance(weights.gamma, str) else "given"
    return GameSolution(design.gamma, source, design.T0, design.R, design.K)


def certify_hinf(weights: HinfWeights, solution: GameSolution) -> Certificate:
    """Certificate of the H∞ design (:func:`synth.verify.game.certify_game_hinf`)."""
    return certify_game_hinf(weights.Q, weights.R, solution.gamma, solution.T0, solution.K,
                             solution.R)


def summary_hinf(solution: GameSolution, cert: Certificate) -> str:
    """One line: γ and how it was obtained, and the margin of each condition of (3.13)–(3.17)."""
    f = cert.figures
    gamma = "H2 limit (gamma = inf)" if math.isinf(solution.gamma) else \
        f"gamma = {solution.gamma:.4f} ({solution.gamma_source})"
    return (f"{gamma}; R < gamma^2 I needs gamma > {f['gamma_min']:.4f}; "
            f"min eig K = {f['min_eig_K']:.4g}; residual (3.13) = {f['residual_3_13']:.1e}")


# ---------------------------------------------------------------------------- artifact

def store_design(problem: GameProblem, solution: GameSolution, root: Group, weights: Group,
                 gains: dict) -> None:
    """/problem/robot, /problem/weights (``weights``) and /solution (T0, R and ``gains``)."""
    root.group("problem").items["robot"] = robot_to_group(problem.robot)
    root.group("problem").items["weights"] = weights
    store_torque_limit(problem.torque_limit, root)
    root.items["solution"] = Group(
        {"gamma": solution.gamma, "gamma_source": solution.gamma_source, "dt": problem.dt},
        {"T0": solution.T0, "R": solution.R, **gains})


def store_hinf(problem: GameProblem, solution: GameSolution, root: Group) -> None:
    """:func:`store_design` of the H∞ design: the weights of (3.17) and K of (3.15)."""
    w = problem.weights
    weights = Group({"gamma_choice": w.gamma if isinstance(w.gamma, str) else "given"},
                    {"Q1": w.Q1, "Q2": w.Q2, "Q12": w.Q12, "R": w.R})
    if w.gamma_margin is not None:
        weights.attrs["gamma_margin"] = w.gamma_margin
    store_design(problem, solution, root, weights, {"K": solution.K})


def load_design(artifact: Artifact, layout: Layout, weights, K: str,
                K2: str | None = None) -> tuple[GameProblem, GameSolution]:
    """The problem with ``weights`` and the solution with gains /solution/``K`` (, ``K2``),
    read through ``layout`` (checked by the caller)."""
    robot = robot_from_group(artifact.root.get("problem/robot"))
    solution = GameSolution(layout.attr(artifact, "solution", "gamma"),
                            layout.attr(artifact, "solution", "gamma_source"),
                            layout.array(artifact, "solution/T0"),
                            layout.array(artifact, "solution/R"),
                            layout.array(artifact, f"solution/{K}"),
                            None if K2 is None else layout.array(artifact, f"solution/{K2}"))
    return GameProblem(robot, weights, layout.attr(artifact, "solution", "dt"), None,
                       stored_torque_limit(artifact, layout, robot.n)), solution


def load_hinf(artifact: Artifact, layout: Layout) -> tuple[GameProblem, GameSolution]:
    """The H∞ design problem and solution of an artifact of ``layout``, for ``synth verify``."""
    layout.check(artifact.root)
    w = "problem/weights"
    choice = layout.attr(artifact, w, "gamma_choice")
    gamma = choice if choice in GAMMA_WORDS else layout.attr(artifact, "solution", "gamma")
    margin = layout.attr(artifact, w, "gamma_margin") if choice == "min" else None
    weights = HinfWeights(*(layout.array(artifact, f"{w}/{m}") for m in ("Q1", "Q2", "Q12", "R")),
                          gamma, margin)
    return load_design(artifact, layout, weights, "K")
