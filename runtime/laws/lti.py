"""LTI output-feedback laws: the discrete controller, and the computed-torque outer loop of Chap. 2."""

from __future__ import annotations

import struct
from operator import add, sub

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError
from runtime.laws.base import JOINT_FIELDS, Advance, ExplicitPlantLaw, GuardedLaw, Measurement
from runtime.layout import Layout
from runtime.layouts import LAYOUTS
from runtime.laws.limits import stored_torque_limit
from runtime.stored import robot_from_group


class DiscreteLTI(ExplicitPlantLaw, GuardedLaw):
    """x_K(k+1) = A x_K(k) + B y(k),  u(k) = C x_K(k) + D y(k), run every ``dt`` seconds.

    As a law of its own (an explicit-plant artifact) it reads ``Measurement.y`` (or ``q``
    where that is not given) and returns u; inside :class:`ComputedTorqueLaw` only
    :meth:`output` is used.
    """

    stateful = True
    measured = "y"

    def __init__(self, A, B, C, D, dt: float):
        self.A, self.B, self.C, self.D = (np.asarray(m, float) for m in (A, B, C, D))
        self.dt = float(dt)
        self.inputs = (("y", self.B.shape[1]),)
        self.state = self.initial_state()

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.A.shape[0])

    def commit(self, state: np.ndarray) -> None:
        self.state = state

    def output(self, state: np.ndarray, y: np.ndarray) -> Advance:
        """u = C x_K + D y and the next x_K = A x_K + B y (nothing is changed)."""
        return Advance(self.C @ state + self.D @ y, self.A @ state + self.B @ y)

    def advance(self, t: float, m: Measurement) -> Advance:
        return self.output(self.state, m.y)


class ComputedTorqueLaw(GuardedLaw):
    """Computed torque (2.3)–(2.4) on the nominal model with the outer-loop controller K.

    With e = q^d − q, the outer loop reads y = s_y e and returns u = K y, and the law applies
    τ = M̂(q) (q̈^d + K_p e + K_d ė − u) + b̂(q, q̇), so that the nominal error dynamics are
    ë + K_d ė + K_p e = u, the plant (2.7)–(2.9) K was designed on.  The state is the outer
    loop's x_K; ``torque_limit`` (N m per joint, or None) clips τ.
    """

    stateful = True

    def __init__(self, nominal_robot, Kp, Kd, output_scale: float, outer: DiscreteLTI,
                 torque_limit=None):
        self.robot, self.outer = nominal_robot, outer
        self.Kp, self.Kd = np.asarray(Kp, float), np.asarray(Kd, float)
        self.output_scale = float(output_scale)
        self.dt = outer.dt
        self.inputs = tuple((name, nominal_robot.n) for name in JOINT_FIELDS)
        self.torque_limit = torque_limit
        # One product per step: [x_K⁺; a − q̈^d] = W [x_K; y; e; ė] with y = s_y e, a the
        # outer loop's acceleration (2.4): x_K⁺ = A x_K + B y, a − q̈^d = K_p e + K_d ė − C x_K − D y.
        o, n = outer, nominal_robot.n
        self._states = o.A.shape[0]
        self._stacked = np.block([[o.A, o.B, np.zeros((self._states, 2 * n))],
                                  [-o.C, -o.D, self.Kp, self.Kd]])
        # The float path's product: the same on [x_K; e; ė], y = s_y e folded into the columns.
        s = self.output_scale
        self._folded = np.block([[o.A, s * o.B, np.zeros((self._states, n))],
                                 [-o.C, self.Kp - s * o.D, self.Kd]])
        self._inverse = getattr(nominal_robot, "unchecked_inverse_dynamics", None)
        self.float_inputs = self._inverse is not None     # the arm's float kernel serves
        # The 3-link arm's inverse dynamics on nine floats (bit for bit the list kernel's),
        # and the product's input and output buffers: the floats are packed into the one
        # and read out of the other by ``struct`` (native doubles, numpy's float64 layout).
        self._inverse3 = getattr(nominal_robot, "unchecked_inverse_scalars", None) \
            if self.float_inputs and n == 3 else None
        rows, columns = self._folded.shape
        self._input, self._product = np.empty(columns), np.empty(rows)
        self._pack = struct.Struct(f"{columns}d").pack_into
        self._unpack = struct.Struct(f"{rows}d").unpack_from
        self.commit(self.initial_state())

    def initial_state(self):
        """x_K = 0: an array, or a list of floats where the arm's float kernel serves."""
        state = self.outer.initial_state()
        return state.tolist() if self.float_inputs else state

    def commit(self, state) -> None:
        self.outer.state = state            # the outer loop's commit (DiscreteLTI.commit), one call less

    def advance(self, t: float, m: Measurement) -> Advance:
        if self.float_inputs:
            return super().advance(t, m)
        e, e_dot = m.q_ref - m.q, m.qd_ref - m.qd
        stacked = self._stacked @ np.concatenate((self.outer.state, self.output_scale * e, e, e_dot))
        accel = m.qdd_ref + stacked[self._states:]
        tau = self.robot.mass_matrix(m.q) @ accel + self.robot.bias_torque(m.q, m.qd)
        return Advance(tau, stacked[:self._states])

    def advance_floats(self, t: float, values) -> Advance:
        """The same product (y = s_y e folded into its columns) on the fields as floats, τ by
        the arm's inverse-dynamics kernel (``unchecked_inverse_dynamics``, Eq. 2.1; for three
        links its form on nine floats, ``unchecked_inverse_scalars``); x_K is carried as a
        list of floats (the product's first rows), so that nothing is converted twice.  The
        product stays numpy's (the 18 floats packed into a buffer, one BLAS matrix-vector
        product into another, its 15 floats unpacked): Python sums of its 69 non-zero terms
        would round differently from BLAS's fused multiply-adds (docs/performance.md)."""
        inverse3 = self._inverse3
        if inverse3 is not None:                         # the 3-link arm, written out
            (q1, q2, q3), (w1, w2, w3), (r1, r2, r3), (v1, v2, v3), (a1, a2, a3) = values
            x = self._input
            self._pack(x, 0, *self.outer.state, r1 - q1, r2 - q2, r3 - q3, v1 - w1, v2 - w2, v3 - w3)
            *state, c1, c2, c3 = self._unpack(self._folded.dot(x, self._product))
            try:
                u = inverse3(q1, q2, q3, w1, w2, w3, a1 + c1, a2 + c2, a3 + c3)
            except (ValueError, ArithmeticError):        # math refusing a non-finite value
                u = self._inverse(values[0], values[1], [a1 + c1, a2 + c2, a3 + c3])
            return Advance(u, state, {})              # no status (a literal: no default factory called)
        q, qd, q_ref, qd_ref, qdd_ref = values
        ns = self._states
        stacked = self._folded.dot(np.array(self.outer.state + list(map(sub, q_ref, q))
                                            + list(map(sub, qd_ref, qd)))).tolist()
        return Advance(self._inverse(q, qd, list(map(add, qdd_ref, stacked[ns:]))), stacked[:ns])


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
        if artifact.root.has("problem/torque_limit"):
            raise ArtifactError("/problem/torque_limit needs a robot (/problem/computed_torque)")
        return outer
    robot = robot_from_group(artifact.root.get("problem/robot"))
    n = robot.n
    if outer.B.shape[1] != n or outer.C.shape[0] != n:
        raise ArtifactError(f"outer-loop controller is {outer.C.shape[0]}x{outer.B.shape[1]}, "
                            f"expected {n}x{n} for a {n}-joint robot")
    return ComputedTorqueLaw(robot, layout.array(artifact, "problem/computed_torque/Kp"),
                             layout.array(artifact, "problem/computed_torque/Kd"),
                             layout.attr(artifact, "problem/computed_torque", "output_scale"),
                             outer, stored_torque_limit(artifact, layout, n))


def hinf_law(artifact: Artifact):
    """The runtime law of an ``hinf`` artifact (:func:`stored_law`)."""
    return stored_law(artifact, LAYOUTS["hinf"])


def h2_law(artifact: Artifact):
    """The runtime law of an ``h2`` artifact (:func:`stored_law`)."""
    return stored_law(artifact, LAYOUTS["h2"])
