"""Gridded LPV laws of Sect. 3.4 evaluated online from an ``lpv_sf`` or ``lpv_of`` artifact.

State feedback: u = F(ρ) x with F(ρ) = -(B2ᵀ X(ρ)⁻¹ + C2) (law after Eq. 3.31), X(ρ) =
Σ φ_i(ρ) X_i (3.32) evaluated at every sample from the stored basis strings.

Output feedback: the dynamic controller (3.35), ẋ_K = A_K x_K + B_K y, u = C_K x_K + D_K y,
rebuilt at every sample from X(ρ), Y(ρ) and Ẏ(ρ, ρ̇) by (3.39)–(3.42)
(:func:`runtime.lpv_formulas.of_controller_point`, with what does not depend on ρ, ρ̇
computed at load) and discretized at the control period by the bilinear (Tustin) rule of the
frozen A_K:

    x_K ← (I - h A_K/2)⁻¹ [(I + h A_K/2) x_K + h B_K y].

Forward Euler would be unstable for any controller pole with |λ h| > 2 (the rebuilt A_K can
be fast: it scales with 1/λ_min(X - Y⁻¹)); the bilinear rule maps every stable frozen A_K to
a stable update at any rate, needs only a linear solve (numpy, no matrix exponential), and
agrees with ZOH to second order in h.

Where ρ comes from:

- robot-derived artifacts (``/problem/quasi_lpv``): ρ are error states of Eq. (3.3),
  x̃ = [q - q^d; q̇ - q̇^d]; ρ̇ is the measured velocity error of the scheduled joints.  The
  law returns joint torques by the input definition of Eq. (3.4):
  τ = M0(q)(q̈^d + u) + C0(q, q̇) q̇^d + F0(q̇) + G0(q).  For output feedback y = q^d - q.
- explicit-expression artifacts: ``Measurement.rho`` (and ``rho_dot``) carry ρ, ρ̇, and
  ``Measurement.q`` carries the plant's state x (state feedback) or measurement y (output
  feedback); the law returns the plant input u.  :meth:`LPVStateFeedbackLaw.control` and
  :meth:`LPVOutputFeedbackLaw.output` offer the same without a Measurement.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, ExpressionError
from runtime.laws.base import Command, Measurement
from runtime.laws.game import positive_period
from runtime.layout import Layout
from runtime.layouts import LAYOUTS, LPV_STACKS
from runtime.lpv_formulas import (ControllerHat, LPVController, combine, of_constant_terms,
                                  of_controller_at, of_controller_point, quasi_lpv_a, sf_gain,
                                  state_feedback_form)
from runtime.lpv_plant import ExpressionBasis, ExpressionPlant, QuasiLPVPlant
from runtime.stored import robot_from_group

# ---------------------------------------------------------------------------- the laws

def robot_torque(plant: QuasiLPVPlant, m: Measurement, u: np.ndarray) -> np.ndarray:
    """τ = M0(q)(q̈^d + u) + C0(q, q̇) q̇^d + F0(q̇) + G0(q), the input of Eq. (3.4)."""
    robot = plant.robot
    return (robot.mass_matrix(m.q) @ (m.qdd_ref + u) + robot.coriolis_matrix(m.q, m.qd) @ m.qd_ref
            + robot.friction_torque(m.qd) + robot.gravity_torque(m.q))


def _vector(name: str, value, size: int) -> np.ndarray:
    if value is None:
        raise ValueError(f"this LPV law needs Measurement.{name} ({size} values)")
    arr = np.asarray(value, float).reshape(-1)
    if arr.size != size or not np.isfinite(arr).all():
        raise ValueError(f"Measurement.{name} must hold {size} finite values, got {arr.size}")
    return arr


class LPVStateFeedbackLaw:
    """u = F(ρ) x of Eq. (3.31)'s law, from stored X_i and basis strings.

    Parameters
    ----------
    plant : callable
        ``(P, m) -> dict`` of the book's state-feedback plant (3.29) (A, B1, B2, C1, C2).
    basis : ExpressionBasis
    X : ndarray, shape (M, n, n)
        Coefficients of Eq. (3.32), plant coordinates.
    state_scaling : ndarray, shape (n,)
        The design's balancing T (see ``runtime.lpv_formulas.sf_gain``).
    dt : float
        Control period (s); the law is static.
    """

    def __init__(self, plant, basis: ExpressionBasis, X, state_scaling, dt: float):
        self.plant, self.basis = plant, basis
        self.X = np.asarray(X, float)
        self.state_scaling = np.asarray(state_scaling, float)
        self.dt = positive_period(dt)
        self.m = len(basis.names)

    def reset(self) -> None:
        """Nothing to reset: the law is static."""

    def gain(self, rho) -> np.ndarray:
        """F(ρ), shape (nu, n)."""
        rho = _vector("rho", rho, self.m)[None]
        p = state_feedback_form(self.plant(rho))
        phi = self.basis.values(rho)
        return sf_gain(p["B2"], combine(phi, self.X), p["C1"], p["D12"], self.state_scaling)[0]

    def control(self, x, rho) -> np.ndarray:
        """u = F(ρ) x."""
        return self.gain(rho) @ np.asarray(x, float)

    def step(self, t: float, measurement: Measurement) -> Command:
        if isinstance(self.plant, QuasiLPVPlant):
            x = np.concatenate([measurement.q - measurement.q_ref, measurement.qd - measurement.qd_ref])
            u = self.control(x, x[list(self.plant.rho_states)])
            return Command(robot_torque(self.plant, measurement, u))
        return Command(self.control(measurement.q, measurement.rho))


class PointExpressions:
    """Expressions over ``names`` evaluated at one parameter value, the constant ones once."""

    def __init__(self, exprs, names):
        self.names = tuple(names)
        exprs = tuple(exprs)
        self.constant = np.array([0.0 if e.variables else e.evaluate({}) for e in exprs])
        self.varying = tuple((i, e) for i, e in enumerate(exprs) if e.variables)

    def at(self, rho: np.ndarray) -> np.ndarray:
        """The values at ρ (m,), evaluated as the stacked callables do at one point."""
        env = {name: rho[j:j + 1] for j, name in enumerate(self.names)}
        out = self.constant.copy()
        for i, e in self.varying:
            out[i] = e.evaluate(env)[0]
        return out


@dataclass(frozen=True)
class PlantSplit:
    """A plant of Eq. (3.34) whose only ρ-dependent block is A: the constant blocks, and A(ρ)."""

    constant: dict[str, np.ndarray]
    a_at: Callable[[np.ndarray], np.ndarray]


def plant_split(plant) -> PlantSplit | None:
    """The :class:`PlantSplit` of a robot-derived or expression plant; ``None`` when a block
    other than A depends on ρ (or the plant is another callable)."""
    if isinstance(plant, QuasiLPVPlant):
        return PlantSplit(dict(plant.constants),
                          lambda rho: quasi_lpv_a(plant.robot, *plant.configuration(rho)))
    if not isinstance(plant, ExpressionPlant):
        return None
    blocks = {k: m for k, m in plant.matrices.items() if k != "A"}
    if any(e.variables for m in blocks.values() for e in m.entries):
        return None
    a, entries = plant.matrices["A"], PointExpressions(plant.matrices["A"].entries, plant.names)
    constant = {k: PointExpressions(m.entries, plant.names).constant.reshape(m.rows, m.cols)
                for k, m in blocks.items()}
    return PlantSplit(constant, lambda rho: entries.at(rho).reshape(a.rows, a.cols))


class LPVOutputFeedbackLaw:
    """The dynamic controller (3.35) rebuilt online, bilinear discretization (module docstring).

    Where the plant's only ρ-dependent block is A (:func:`plant_split`), everything else —
    the constant blocks, D_K, the constant parts of (3.40)–(3.42), the basis functions and
    gradients that are constant — is computed once here and each sample runs
    :func:`runtime.lpv_formulas.of_controller_point`; otherwise each sample runs the
    stacked :func:`runtime.lpv_formulas.of_controller_at` at one point.

    Parameters
    ----------
    plant : callable
        ``(P, m) -> dict`` of the plant stacks of Eq. (3.34).
    basis_x, basis_y : ExpressionBasis
        φ_i of X and ψ_i of Y, Eq. (3.43).
    X, Y : ndarray, shapes (Mx, n, n), (My, n, n)
    state_scaling, input_scaling, output_scaling : ndarray
        The design's balanced coordinates.
    gamma : float
        The level the controller is rebuilt for (Eqs. 3.39–3.42).
    hat : ControllerHat or None
        The constant Â_K, B̂_K, Ĉ_K, D_K of the book's variant.
    dt : float
        Control period (s).
    """

    def __init__(self, plant, basis_x: ExpressionBasis, basis_y: ExpressionBasis, X, Y,
                 state_scaling, input_scaling, output_scaling, gamma: float,
                 hat: ControllerHat | None, dt: float):
        self.plant, self.basis_x, self.basis_y = plant, basis_x, basis_y
        self.X, self.Y = np.asarray(X, float), np.asarray(Y, float)
        self.scalings = tuple(np.asarray(s, float) for s in (state_scaling, input_scaling,
                                                              output_scaling))
        self.gamma, self.hat = float(gamma), hat
        self.dt = positive_period(dt)
        self.m = len(basis_x.names)
        n = self.X.shape[-1]
        self.x_k = np.zeros(n)
        self.eye = np.eye(n)
        split = plant_split(plant)
        self.a_at = None if split is None else split.a_at
        self.terms = None if split is None else of_constant_terms(
            split.constant, self.X, self.Y, *self.scalings, self.gamma, hat)
        self.phi = PointExpressions(basis_x.functions, basis_x.names)
        self.psi_dpsi = PointExpressions(                # ψ, then ∂ψ/∂ρ row-major
            basis_y.functions + tuple(g for row in basis_y.gradients for g in row), basis_y.names)

    def reset(self) -> None:
        """Controller state back to zero."""
        self.x_k = np.zeros(self.X.shape[-1])

    def matrices(self, rho, rho_dot) -> LPVController:
        """(A_K, B_K, C_K, D_K) at one (ρ, ρ̇), each without the leading point axis."""
        rho = _vector("rho", rho, self.m)
        rho_dot = _vector("rho_dot", rho_dot, self.m)
        if self.terms is not None:
            My = len(self.basis_y.functions)
            psi_dpsi = self.psi_dpsi.at(rho)
            return of_controller_point(self.terms, self.a_at(rho), self.phi.at(rho), psi_dpsi[:My],
                                       psi_dpsi[My:].reshape(My, self.m), rho_dot)
        rho, rho_dot = rho[None], rho_dot[None]
        psi, dpsi = self.basis_y(rho)
        K = of_controller_at(self.plant(rho), self.basis_x.values(rho), psi, dpsi, rho_dot,
                             self.X, self.Y, *self.scalings, self.gamma, self.hat)
        return LPVController(K.AK[0], K.BK[0], K.CK[0], K.DK[0])

    def output(self, y, rho, rho_dot) -> np.ndarray:
        """u = C_K x_K + D_K y, then advance x_K one period."""
        K = self.matrices(rho, rho_dot)
        y = np.asarray(y, float)
        u = K.CK @ self.x_k + K.DK @ y
        half = 0.5 * self.dt * K.AK
        self.x_k = np.linalg.solve(self.eye - half,
                                   (self.eye + half) @ self.x_k + self.dt * (K.BK @ y))
        return u

    def step(self, t: float, measurement: Measurement) -> Command:
        if isinstance(self.plant, QuasiLPVPlant):
            q_err = measurement.q - measurement.q_ref
            qd_err = measurement.qd - measurement.qd_ref
            idx = list(self.plant.rho_states)            # position errors (checked at load)
            u = self.output(-q_err, q_err[idx], qd_err[idx])
            return Command(robot_torque(self.plant, measurement, u))
        return Command(self.output(measurement.q, measurement.rho, measurement.rho_dot))


# ---------------------------------------------------------------------------- from an artifact

@dataclass(frozen=True)
class StoredLPV:
    """What an LPV artifact holds, validated (see ``docs/artifact-format.md``).

    ``plant`` is a :class:`QuasiLPVPlant` (robot-derived) or :class:`ExpressionPlant`;
    ``Y``, ``basis_y``, ``input_scaling``, ``output_scaling`` are ``None`` for ``lpv_sf``.
    """

    names: tuple[str, ...]
    grid: np.ndarray
    rate_bounds: np.ndarray
    plant: object
    basis: ExpressionBasis
    X: np.ndarray
    state_scaling: np.ndarray
    gamma: float
    gamma_opt: float
    backoff: float
    dt: float
    basis_y: ExpressionBasis | None = None
    Y: np.ndarray | None = None
    input_scaling: np.ndarray | None = None
    output_scaling: np.ndarray | None = None
    hat: ControllerHat | None = None


def _basis(artifact: Artifact, layout: Layout, which: str, names: tuple[str, ...]) -> ExpressionBasis:
    texts = layout.strings(artifact, f"solution/{which}")
    M, m = (int(v) for v in layout.attr(artifact, "solution", f"{which}_grad_shape"))
    if M != len(texts) or m != len(names):
        raise ArtifactError(f"/solution attribute {which}_grad_shape must be [{len(texts)}, "
                            f"{len(names)}]")
    grads = layout.strings(artifact, f"solution/{which}_grad")
    try:
        return ExpressionBasis(texts, names, [grads[i * m:(i + 1) * m] for i in range(M)])
    except ExpressionError as exc:
        raise ArtifactError(f"/solution/{which}: {exc}") from None


def _plant(artifact: Artifact, layout: Layout, names: tuple[str, ...], output_feedback: bool):
    """The robot-derived or the explicit-expression plant model of an LPV artifact."""
    if artifact.root.has("problem/quasi_lpv"):
        robot = robot_from_group(artifact.root.get("problem/robot"))
        rho_states = layout.array(artifact, "problem/quasi_lpv/rho_states")
        if output_feedback and np.any(rho_states >= robot.n):
            raise ArtifactError("output feedback schedules on position errors only")
        try:
            plant = QuasiLPVPlant(robot, rho_states,
                                  layout.array(artifact, "problem/quasi_lpv/reference"),
                                  layout.array(artifact, "problem/quasi_lpv/velocity"),
                                  output_feedback)
        except ValueError as exc:
            raise ArtifactError(f"/problem/quasi_lpv: {exc}") from None
        if plant.names != names:
            raise ArtifactError(f"/problem/rho names {list(names)} do not match the scheduled "
                                f"error states {list(plant.names)}")
        return plant
    matrices = {}
    for key in LPV_STACKS[layout.kind]:
        rows, cols = (int(v) for v in layout.attr(artifact, "problem/plant_expressions",
                                                  f"{key}_shape"))
        texts = layout.strings(artifact, f"problem/plant_expressions/{key}")
        if len(texts) != rows * cols:
            raise ArtifactError(f"/problem/plant_expressions/{key} must hold {rows * cols} "
                                f"strings ({key}_shape = [{rows}, {cols}])")
        matrices[key] = (rows, cols, texts)
    try:
        return ExpressionPlant(names, matrices)
    except ExpressionError as exc:
        raise ArtifactError(f"/problem/plant_expressions: {exc}") from None


def _stored(artifact: Artifact, layout: Layout, output_feedback: bool) -> StoredLPV:
    """What ``lpv_sf`` and ``lpv_of`` artifacts share, checked against ``layout``."""
    layout.check(artifact.root)
    names = layout.strings(artifact, "problem/rho_names")
    return StoredLPV(names, layout.array(artifact, "problem/rho"),
                     layout.array(artifact, "problem/rate_bounds"),
                     _plant(artifact, layout, names, output_feedback),
                     _basis(artifact, layout, "basis", names),
                     layout.array(artifact, "solution/X"),
                     layout.array(artifact, "solution/state_scaling"),
                     *(layout.attr(artifact, "solution", k)
                       for k in ("gamma", "gamma_opt", "backoff", "dt")))


def stored_lpv_sf(artifact: Artifact) -> StoredLPV:
    """Read and validate an ``lpv_sf`` artifact."""
    return _stored(artifact, LAYOUTS["lpv_sf"], False)


def stored_lpv_of(artifact: Artifact) -> StoredLPV:
    """Read and validate an ``lpv_of`` artifact: the shared part, Y(ρ), the scalings and, for
    the constant-hat variant, Â_K, B̂_K, Ĉ_K, D_K."""
    layout = LAYOUTS["lpv_of"]
    s = _stored(artifact, layout, True)
    hat = None
    if layout.attr(artifact, "problem/synthesis", "constant_hat"):
        hat = ControllerHat(*(layout.array(artifact, f"solution/hat/{m}") for m in "ABCD"))
    return replace(s, basis_y=_basis(artifact, layout, "basis_y", s.names),
                   Y=layout.array(artifact, "solution/Y"),
                   input_scaling=layout.array(artifact, "solution/input_scaling"),
                   output_scaling=layout.array(artifact, "solution/output_scaling"), hat=hat)


def lpv_sf_law(artifact: Artifact) -> LPVStateFeedbackLaw:
    """The law u = F(ρ) x of an ``lpv_sf`` artifact."""
    s = stored_lpv_sf(artifact)
    return LPVStateFeedbackLaw(s.plant, s.basis, s.X, s.state_scaling, s.dt)


def lpv_of_law(artifact: Artifact) -> LPVOutputFeedbackLaw:
    """The controller (3.35) of an ``lpv_of`` artifact."""
    s = stored_lpv_of(artifact)
    return LPVOutputFeedbackLaw(s.plant, s.basis, s.basis_y, s.X, s.Y, s.state_scaling,
                                s.input_scaling, s.output_scaling, s.gamma, s.hat, s.dt)
