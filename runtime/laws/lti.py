"""LTI output-feedback laws: the discrete controller, and the computed-torque outer loop of Chap. 2."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError
from runtime.laws.base import Command, Measurement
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


def discrete_controller(artifact: Artifact) -> DiscreteLTI:
    """The discrete realization /solution/Kd, shape-checked against the plant partition."""
    nmeas = int(artifact.root.get("problem/P").attrs["nmeas"])
    ncon = int(artifact.root.get("problem/P").attrs["ncon"])
    A = artifact.array("solution/Kd/A", (None, None))
    nk = A.shape[0]
    if A.shape != (nk, nk):
        raise ArtifactError(f"/solution/Kd/A has shape {A.shape}, expected square")
    B = artifact.array("solution/Kd/B", (nk, nmeas))
    C = artifact.array("solution/Kd/C", (ncon, nk))
    D = artifact.array("solution/Kd/D", (ncon, nmeas))
    dt = float(artifact.root.get("solution/Kd").attrs.get("dt", np.nan))
    if not (np.isfinite(dt) and dt > 0):
        raise ArtifactError("/solution/Kd attribute dt must be a positive number")
    return DiscreteLTI(A, B, C, D, dt)


def from_artifact(artifact: Artifact):
    """The runtime law of an ``hinf``/``h2`` artifact: computed torque when it has a robot."""
    outer = discrete_controller(artifact)
    if not artifact.root.has("problem/computed_torque"):
        return outer
    group = artifact.root.get("problem/computed_torque")
    robot = robot_from_group(artifact.root.get("problem/robot"))
    n = robot.n
    Kp = artifact.array("problem/computed_torque/Kp", (n, n))
    Kd = artifact.array("problem/computed_torque/Kd", (n, n))
    if outer.B.shape[1] != n or outer.C.shape[0] != n:
        raise ArtifactError(f"outer-loop controller is {outer.C.shape[0]}x{outer.B.shape[1]}, "
                            f"expected {n}x{n} for a {n}-joint robot")
    return ComputedTorqueLaw(robot, Kp, Kd, float(group.attrs["output_scale"]), outer)
