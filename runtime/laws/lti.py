"""LTI output-feedback laws: the discrete controller, and the computed-torque outer loop of Chap. 2."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError
from runtime.laws.base import Command, Measurement
from runtime.layout import Layout
from runtime.layouts import LAYOUTS
from runtime.stored import robot_from_group


class DiscreteLTI:
    """x_K(k+1) = A x_K(k) + B y(k),  u(k) = C x_K(k) + D y(k), run every ``dt`` seconds."""

    def __init__(self, A, B, C, D, dt: float):
        self.A, self.B, self.C, self.D = (np.asarray(m, float) for m in (A, B, C, D))
        self.dt = float(dt)
        self.state = np.zeros(self.A.shape[0])

    def reset(self) -> None:
        self.state = np.zeros(self.A.shape[0])

    def step(self, t: float, y) -> np.ndarray:
        y = np.asarray(y, float)
        u = self.C @ self.state + self.D @ y
        self.state = self.A @ self.state + self.B @ y
        return u


class ComputedTorqueLaw:
    """Computed torque (2.3)–(2.4) on the nominal model with the outer-loop controller K.

    With e = q^d − q, the outer loop reads y = s_y e and returns u = K y, and the law applies
    τ = M̂(q) (q̈^d + K_p e + K_d ė − u) + b̂(q, q̇), so that the nominal error dynamics are
    ë + K_d ė + K_p e = u, the plant (2.7)–(2.9) K was designed on.
    """

    def __init__(self, nominal_robot, Kp, Kd, output_scale: float, outer: DiscreteLTI):
        self.robot, self.outer = nominal_robot, outer
        self.Kp, self.Kd = np.asarray(Kp, float), np.asarray(Kd, float)
        self.output_scale = float(output_scale)
        self.dt = outer.dt

    def reset(self) -> None:
        self.outer.reset()

    def step(self, t: float, m: Measurement) -> Command:
        e, e_dot = m.q_ref - m.q, m.qd_ref - m.qd
        u = self.outer.step(t, self.output_scale * e)
        accel = m.qdd_ref + self.Kp @ e + self.Kd @ e_dot - u
        return Command(self.robot.mass_matrix(m.q) @ accel + self.robot.bias_torque(m.q, m.qd))


def discrete_controller(artifact: Artifact, layout: Layout) -> DiscreteLTI:
    """The discrete realization /solution/Kd (shapes checked by ``layout``)."""
    return DiscreteLTI(*(layout.array(artifact, f"solution/Kd/{m}") for m in "ABCD"),
                       layout.attr(artifact, "solution/Kd", "dt"))


def stored_law(artifact: Artifact, layout: Layout):
    """The discrete controller of an ``hinf``/``h2`` artifact of ``layout``, inside the
    computed-torque loop (2.3)–(2.4) when the artifact has one."""
    layout.check(artifact.root)
    outer = discrete_controller(artifact, layout)
    if not artifact.root.has("problem/computed_torque"):
        return outer
    robot = robot_from_group(artifact.root.get("problem/robot"))
    n = robot.n
    if outer.B.shape[1] != n or outer.C.shape[0] != n:
        raise ArtifactError(f"outer-loop controller is {outer.C.shape[0]}x{outer.B.shape[1]}, "
                            f"expected {n}x{n} for a {n}-joint robot")
    return ComputedTorqueLaw(robot, layout.array(artifact, "problem/computed_torque/Kp"),
                             layout.array(artifact, "problem/computed_torque/Kd"),
                             layout.attr(artifact, "problem/computed_torque", "output_scale"),
                             outer)


def hinf_law(artifact: Artifact):
    """The runtime law of an ``hinf`` artifact (:func:`stored_law`)."""
    return stored_law(artifact, LAYOUTS["hinf"])


def h2_law(artifact: Artifact):
    """The runtime law of an ``h2`` artifact (:func:`stored_law`)."""
    return stored_law(artifact, LAYOUTS["h2"])
