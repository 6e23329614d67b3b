"""Adaptive nonlinear H∞ law with linear parameterization, Sect. 4.2, Eqs. (4.3)–(4.7).

With the error signals of ``runtime.laws.game`` (s = BᵀT0x̃, q̇_r, q̈_r) the model term of
Eq. (4.3) is f(x_e) = M q̈_r + C q̇_r + F(q̇) + G (Sect. 4.2 prints q̃̈ and q̃̇ inside f; the
dimensions, and Eq. (3.8), make them q̃̇ and q̃).  Property 4.1 with the nominal arm's regressor
Y = Y(q, q̇, q̇_r, q̈_r) gives

    f0(x_e) = Y θ0,        Δf(x_e) = Y (θ − θ0) = Y θ_Δ          (Eqs. 4.3–4.4),

because the regressor depends only on the link lengths and g, which the nominal model shares
with the robot.  θ̂ estimates θ_Δ, the offset of the robot's parameters from the nominal ones.
The simplified solution (4.6) with the projection (4.7) is

    τ = Y (θ0 + θ̂) − T12⁻¹R⁻¹ s,        θ̂̇ = Proj[Φ],  Φ = −S⁻¹ Yᵀ T12 s.

The H∞ argument of Sect. 4.2 (V = ½x̃ᵀPx̃ + ½θ̃ᵀSθ̃ with P of Eq. (3.12) on the true model)
closes when T12 commutes with M(q), e.g. T12 = t I (Q2 = η2 I, R = r I); the law is the same
for other T12 but the Lyapunov argument then no longer applies as stated.

Discretization: the control runs every ``dt``.  The torque at t_k uses θ̂(t_k); θ̂ is then
advanced by one explicit Euler step θ̂ ← θ̂ + dt Proj[Φ(t_k)].  The continuous projection keeps
θ̂ᵀθ̂ ≤ M_θ + δ exactly, but an Euler step can overshoot it by O(dt²), so the stepped θ̂ is also
pulled radially back onto that ball; this is the Euclidean projection onto a convex set that
contains θ_Δ whenever θ_Δᵀθ_Δ ≤ M_θ, so it never moves θ̂ away from θ_Δ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact
from runtime.laws.base import JOINT_FIELDS, Advance, GuardedLaw, Measurement
from runtime.laws.game import (ErrorTransform, positive_definite, positive_period, refused_values,
                               stored_design)
from runtime.layout import Layout
from runtime.layouts import LAYOUTS
from runtime.robots import PlanarArm


def projection(theta_hat: np.ndarray, phi: np.ndarray, M_theta: float, delta: float) -> np.ndarray:
    """The projection algorithm of Eq. (4.7).

    Parameters
    ----------
    theta_hat : numpy.ndarray, shape (p,)
        Current estimate θ̂.
    phi : numpy.ndarray, shape (p,)
        Unconstrained update rate Φ.
    M_theta, delta : float
        The constraint region θ̂ᵀθ̂ ≤ M_θ + δ; the rate starts being bent at θ̂ᵀθ̂ = M_θ.

    Returns
    -------
    numpy.ndarray, shape (p,)
        Φ if θ̂ᵀθ̂ ≤ M_θ or θ̂ᵀΦ ≤ 0, else Φ − (θ̂ᵀθ̂ − M_θ)(θ̂ᵀΦ) θ̂ / (δ θ̂ᵀθ̂); on the sphere
        θ̂ᵀθ̂ = M_θ + δ the radial component of Φ is removed entirely.
    """
    norm2 = theta_hat @ theta_hat
    outward = theta_hat @ phi
    if norm2 <= M_theta or outward <= 0:
        return phi
    return phi - ((norm2 - M_theta) * outward / (delta * norm2)) * theta_hat


def clip_to_ball(theta_hat: np.ndarray, radius2: float) -> np.ndarray:
    """θ̂ scaled back onto the ball θᵀθ ≤ ``radius2`` if a discrete step left it (in place)."""
    norm2 = theta_hat @ theta_hat
    if norm2 > radius2:
        theta_hat *= np.sqrt(radius2 / norm2)
    return theta_hat


def check_region(M_theta, delta) -> tuple[float, float]:
    """M_θ > 0 and δ > 0 of Eq. (4.7) as floats; ValueError naming the bad one."""
    values = []
    for name, value in (("M_theta", M_theta), ("delta", delta)):
        value = float(value)
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite positive number (Eq. 4.7), got {value!r}")
        values.append(value)
    return values[0], values[1]


def initial_estimate(name: str, value, p: int, radius2: float) -> np.ndarray:
    """A (p,) initial estimate (zeros if ``None``) inside the region of Eq. (4.7)."""
    estimate = np.zeros(p) if value is None else np.array(value, dtype=float)
    if estimate.shape != (p,) or not np.all(np.isfinite(estimate)):
        raise ValueError(f"{name} has shape {estimate.shape}, expected ({p},) finite entries")
    if estimate @ estimate > radius2:
        raise ValueError(f"{name} lies outside the constraint region: {name}ᵀ{name} = "
                         f"{estimate @ estimate:.4g} > M_theta + delta = {radius2:.4g}")
    return estimate


@dataclass(frozen=True)
class AdaptiveEvaluation:
    """The continuous-time law (4.6)–(4.7) at one instant.

    Attributes
    ----------
    torque : numpy.ndarray, shape (n,)
        τ = f0(x_e) + Y θ̂ − T12⁻¹R⁻¹BᵀT0x̃.
    theta_rate : numpy.ndarray, shape (p,)
        θ̂̇ = Proj[−S⁻¹YᵀT12BᵀT0x̃].
    """

    torque: np.ndarray
    theta_rate: np.ndarray


class AdaptiveHinfLaw(GuardedLaw):
    """Adaptive nonlinear H∞ control, Eqs. (4.6)–(4.7), as a Controller.

    Parameters
    ----------
    nominal : PlanarArm
        The controller's model; f0 and the regressor Y come from it (Eqs. 4.3–4.4).
    T0 : array_like, shape (2n, 2n)
        Transformation of Eq. (3.5) from a game-theory design.
    R : array_like, shape (n, n)
        Control weight of the same design.
    S : float or array_like, shape (p, p)
        Adaptation weight S > 0 (a scalar means S I; Sect. 4.4.2 uses 100).
    M_theta, delta : float
        Constraint region θ̂ᵀθ̂ ≤ M_θ + δ of Eq. (4.7).
    dt : float
        Control period (s), also the Euler step of θ̂.
    theta0 : array_like, shape (p,), optional
        θ̂(0), the initial estimate of θ − θ0 (zero, as in Sect. 4.4.2, if omitted).
    torque_limit : array_like, shape (n,), optional
        |τ_i| ≤ limit_i (N m), applied to the torque; θ̂ adapts on the unclipped law.

    Attributes
    ----------
    theta_hat : numpy.ndarray, shape (p,)
        Current estimate, laid out as ``nominal.parameter_vector()``.
    """

    stateful = True

    def __init__(self, nominal: PlanarArm, T0, R, S, M_theta, delta, dt: float, theta0=None,
                 torque_limit=None):
        self.nominal = nominal
        self.dt = positive_period(dt)
        self.transform = ErrorTransform(T0, nominal.n)
        R = positive_definite("R", R, nominal.n)
        self.theta_nominal = nominal.parameter_vector()
        p = self.theta_nominal.size
        self.S_inv = np.linalg.inv(positive_definite("S", S, p))
        self.M_theta, self.delta = check_region(M_theta, delta)
        self.theta0 = initial_estimate("theta0", theta0, p, self.M_theta + self.delta)
        self.feedback = self.transform.T12_inv @ np.linalg.inv(R)                # T12⁻¹R⁻¹
        self.theta_hat = self.initial_state()
        self.inputs = tuple((name, nominal.n) for name in JOINT_FIELDS)
        self.torque_limit = torque_limit

    def initial_state(self) -> np.ndarray:
        """θ̂(0)."""
        return self.theta0.copy()

    def commit(self, state: np.ndarray) -> None:
        self.theta_hat = state

    def evaluate(self, measurement: Measurement, theta_hat: np.ndarray) -> AdaptiveEvaluation:
        """Torque and θ̂̇ of Eqs. (4.6)–(4.7) for a given estimate (no state is changed)."""
        e = self.transform(measurement)
        Y = self.nominal.regressor(measurement.q, measurement.qd, e.qd_r, e.qdd_r)
        phi = -self.S_inv @ (Y.T @ (self.transform.T12 @ e.s))
        return AdaptiveEvaluation(
            torque=Y @ (self.theta_nominal + theta_hat) - self.feedback @ e.s,
            theta_rate=projection(theta_hat, phi, self.M_theta, self.delta))

    def advance(self, t: float, measurement: Measurement) -> Advance:
        """Torque for this sample and θ̂ advanced by one Euler step (module docstring)."""
        out = self.evaluate(measurement, self.theta_hat)
        return Advance(out.torque, clip_to_ball(self.theta_hat + self.dt * out.theta_rate,
                                                self.M_theta + self.delta))


def stored_region(artifact: Artifact, layout: Layout, gain: str) -> tuple[np.ndarray, float, float, np.ndarray]:
    """/problem/adaptation: the adaptation weight ``gain`` (S or Z), M_θ, δ and θ(0)."""
    a = "problem/adaptation"
    return (layout.array(artifact, f"{a}/{gain}"), layout.attr(artifact, a, "M_theta"),
            layout.attr(artifact, a, "delta"), layout.array(artifact, f"{a}/theta0"))


def adaptive_hinf_law(artifact: Artifact) -> AdaptiveHinfLaw:
    """The law (4.6)–(4.7) of an ``adaptive_hinf`` artifact, every value validated."""
    layout = LAYOUTS["adaptive_hinf"]
    design = stored_design(artifact, layout)
    S, M_theta, delta, theta0 = stored_region(artifact, layout, "S")
    with refused_values("/problem/adaptation"):
        return AdaptiveHinfLaw(design.robot, design.T0, design.R, S, M_theta, delta, design.dt,
                               theta0, design.torque_limit)
