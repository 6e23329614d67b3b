"""The Markovian controller of a robot arm with faults (Sects. 6.3 and 6.6.2).

Every control period the law picks the Markov state i of the robot-form model of an MJLS
artifact from three facts:

- the configuration the measurement reports (``Measurement.configuration``: the detected one,
  after the scenario's detection delay or a fault detector); on a change the law enters the
  first control phase of the new configuration in which every joint it has locked stays
  locked (from PAA_l to PAP_u2, Sect. 6.3.5);
- the control phase: the next phase of the configuration starts at the first sample at which
  the running phase's free passive joints have settled on their set-points
  (``runtime.underactuated.settled``); the law engages the brakes of the phase's locked
  joints (``Command.brakes``) as the game-theory phases of ``runtime.laws.underactuated`` do;
- the linearization point nearest to the measured q.

It then applies τ = [K_P K_D] x + F_i x (Eq. 6.4 and u = F_i x of Sect. 6.4) with
x = [q − q^d; q̇ − q̇^d] over the phase's controlled joints (zero elsewhere): the deviation
the model was linearized in (``synth.problems.markov_robot``).  The linear model's input is
the active joints' torque τ_a of Eq. (6.3) itself, the coupling through the free passive
joint being inside M̄, so no further torque map is applied; no torque is commanded at a
joint without a working actuator.  The output feedback of Sect. 6.5 in the robot form
(``mjls_of``, Sects. 6.6.3, 6.6.5) selects the state the same way and runs the held dynamic
controller of that state on the controlled joints' position errors
(:class:`RobotMarkovOutputFeedback`).
"""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.detectors_torque import TorqueFaultDetector
from runtime.errors import ArtifactError, MeasurementError
from runtime.laws.base import Advance, Command, GuardedLaw, Measurement
from runtime.layouts import LAYOUTS
from runtime.robots import robot_from_group
from runtime.underactuated import CONTROLLED, LOCKED, phase_from_roles, settled


class MarkovStateSelection(GuardedLaw):
    """The Markov-state selection of the module docstring, shared by the state-feedback law
    and the output-feedback law of the robot form.

    Parameters
    ----------
    N : int
        Number of Markov states.
    dt : float
        The law's period (s).
    points : array_like, shape (n_lp, n)
        Linearization points (rad).
    block_names, block_configurations : sequence of str, length B
        Control phase and configuration of each block.
    block_roles : array_like, shape (B, n)
        ``runtime.underactuated`` role codes per block (all LOCKED for the all-passive block).
    K_P, K_D : array_like, shape (B, n, n)
        Joint-indexed PD gains.
    state_block, state_point : array_like, shape (N,)
        Block and point (−1: none) of every Markov state.
    setpoint : array_like, shape (n,)
        Where the free passive joints settle (rad).
    position_tolerance, speed_tolerance : float
        Settling tolerances (rad, rad/s).

    Notes
    -----
    The state starts with the index of the running block.  A measured configuration the
    model has no block of is refused with MeasurementError, the state left as it was.
    """

    stateful = True

    def __init__(self, N, dt, points, block_names, block_configurations, block_roles, K_P, K_D,
                 state_block, state_point, setpoint, position_tolerance, speed_tolerance):
        self.dt = float(dt)
        self.points = np.asarray(points, float)
        self.block_names = tuple(block_names)
        self.block_configurations = tuple(block_configurations)
        roles = np.asarray(block_roles)
        self.K_P, self.K_D = np.asarray(K_P, float), np.asarray(K_D, float)
        self.setpoint = np.asarray(setpoint, float)
        self.tolerances = (float(position_tolerance), float(speed_tolerance))
        B = len(self.block_names)
        self.phases = tuple(None if np.all(roles[b] == LOCKED) else
                            phase_from_roles(self.block_configurations[b], self.block_names[b], 0, roles[b])
                            for b in range(B))
        self.locked = tuple(frozenset(np.flatnonzero(roles[b] == LOCKED).tolist()) for b in range(B))
        self.mask = np.concatenate([roles == CONTROLLED, roles == CONTROLLED], axis=1).astype(float)
        self.actuated = np.array([[c == "A" for c in config] for config in self.block_configurations], float)
        self.brakes = roles == LOCKED
        self.state_of = np.full((B, max(1, self.points.shape[0])), -1, dtype=np.int64)
        for s, (b, p) in enumerate(zip(np.asarray(state_block), np.asarray(state_point))):
            self.state_of[b, slice(None) if p < 0 else p] = s
        if len(state_block) != N or np.any(self.state_of < 0):
            raise ValueError(f"the gains have {N} Markov states, the model {len(state_block)}; "
                             "every block needs a state at every point")
        n = self.setpoint.size
        self.inputs = (("q", n), ("qd", n), ("q_ref", n), ("qd_ref", n))

    def entered(self, current: int, configuration: str) -> int:
        """The block a change to ``configuration`` leads to from block ``current``."""
        candidates = [b for b, c in enumerate(self.block_configurations) if c == configuration]
        if not candidates:
            raise MeasurementError(f"configuration {configuration} is not in this Markov model "
                                   f"({', '.join(sorted(set(self.block_configurations)))})")
        return next((b for b in candidates if self.locked[current] <= self.locked[b]), candidates[0])

    def select(self, block: int, m: Measurement) -> tuple[int, int, int]:
        """(block, point, Markov state) for this sample from the running ``block``."""
        b = block
        if m.configuration is not None and m.configuration != self.block_configurations[b]:
            b = self.entered(b, m.configuration)
        phase = self.phases[b]
        if phase is not None and b + 1 < len(self.phases) \
                and self.block_configurations[b + 1] == phase.configuration \
                and settled(phase, m.q, m.qd, self.setpoint, *self.tolerances):
            b += 1
        point = int(np.argmin(np.sum((self.points - m.q) ** 2, axis=1)))
        return b, point, int(self.state_of[b, point])

    def error(self, b: int, m: Measurement) -> np.ndarray:
        """x = [q − q^d; q̇ − q̇^d] over block ``b``'s controlled joints (zero elsewhere)."""
        return np.concatenate([m.q - m.q_ref, m.qd - m.qd_ref]) * self.mask[b]

    def markov_status(self, b: int, point: int, s: int) -> dict:
        """The status the law reports: the Markov state (1-based), block and point."""
        return {"markov_state": float(s + 1), "markov_block": float(b), "markov_point": float(point + 1)}

    def step(self, t: float, measurement: Measurement) -> Command:
        """:meth:`GuardedLaw.step` with the brakes of the running phase's locked joints."""
        command = super().step(t, measurement)
        return Command(command.u, self.brakes[self.block].copy(), command.status)


class RobotMarkovLaw(MarkovStateSelection):
    """Markov-state selection and u = F_i x for the robot form (module docstring); ``F``
    (N, n, 2 n) the gains of the Markov states, the other parameters those of
    :class:`MarkovStateSelection`.  The state is the index of the running block."""

    def __init__(self, F, dt, points, block_names, block_configurations, block_roles, K_P, K_D,
                 state_block, state_point, setpoint, position_tolerance, speed_tolerance):
        self.F = np.asarray(F, float)
        super().__init__(self.F.shape[0], dt, points, block_names, block_configurations,
                         block_roles, K_P, K_D, state_block, state_point, setpoint,
                         position_tolerance, speed_tolerance)
        n = self.setpoint.size
        if self.F.shape != (len(state_block), n, 2 * n):
            raise ValueError(f"F has shape {self.F.shape}, expected ({len(state_block)}, {n}, {2 * n})")
        self.reset()

    def initial_state(self):
        return np.zeros(1)

    def commit(self, state) -> None:
        self.block = int(state[0])

    def advance(self, t: float, m: Measurement) -> Advance:
        b, point, s = self.select(self.block, m)
        x = self.error(b, m)
        n = m.q.size
        tau = (self.K_P[b] @ x[:n] + self.K_D[b] @ x[n:] + self.F[s] @ x) * self.actuated[b]
        return Advance(tau, np.array([float(b)]), self.markov_status(b, point, s))


class RobotMarkovOutputFeedback(MarkovStateSelection):
    """The output feedback of Sect. 6.5 in the robot form (Sects. 6.6.3, 6.6.5).

    The Markov state is selected as by :class:`MarkovStateSelection`; the measured output is
    the controlled joints' position deviation y = mask_i (q − q^d) (no velocity), the
    dynamic controller is the zero-order hold of state i's
    v(k+1) = A_i v(k) + B_i y(k), u(k) = C_i v(k), and the torque is
    τ = K_P (q − q^d) + K_D (q̇ − q̇^d) + u on the working actuators (the proportional-only
    pre-compensation of Eq. 6.4: K_D is zero in the book).  The controller state v is shared
    by the Markov states and kept across their changes.  Law state: [block, v].

    ``A`` (N, nv, nv), ``B`` (N, nv, n), ``C`` (N, n, nv); the other parameters those of
    :class:`MarkovStateSelection`.
    """

    def __init__(self, A, B, C, dt, points, block_names, block_configurations, block_roles, K_P,
                 K_D, state_block, state_point, setpoint, position_tolerance, speed_tolerance):
        self.A, self.B, self.C = (np.asarray(M, float) for M in (A, B, C))
        super().__init__(self.A.shape[0], dt, points, block_names, block_configurations,
                         block_roles, K_P, K_D, state_block, state_point, setpoint,
                         position_tolerance, speed_tolerance)
        n, N, nv = self.setpoint.size, self.A.shape[0], self.A.shape[1]
        if self.A.shape != (N, nv, nv) or self.B.shape != (N, nv, n) or self.C.shape != (N, n, nv):
            raise ValueError(f"controller matrices have shapes {self.A.shape}, {self.B.shape}, "
                             f"{self.C.shape}; expected ({N}, nv, nv), ({N}, nv, {n}), ({N}, {n}, nv)")
        self.reset()

    def initial_state(self):
        return np.zeros(1 + self.A.shape[1])

    def commit(self, state) -> None:
        self.block = int(state[0])
        self.v = np.asarray(state[1:], float)

    def advance(self, t: float, m: Measurement) -> Advance:
        b, point, s = self.select(self.block, m)
        n = m.q.size
        x = self.error(b, m)
        y = x[:n]
        tau = (self.K_P[b] @ y + self.K_D[b] @ x[n:] + self.C[s] @ self.v) * self.actuated[b]
        v_next = self.A[s] @ self.v + self.B[s] @ y
        return Advance(tau, np.concatenate([[float(b)], v_next]), self.markov_status(b, point, s))


def robot_markov_law(artifact: Artifact, kind: str) -> MarkovStateSelection | TorqueFaultDetector:
    """The law of an MJLS artifact of ``kind`` with /problem/robot_model (``mjls_of``: the
    output feedback of /solution/Kd, else the gains /solution/F), behind the torque
    fault detector of /problem/robot_model/detector where the artifact has one (it then sets
    the detected configuration itself, ``runtime.detectors_torque``)."""
    layout = LAYOUTS[kind]
    layout.check(artifact.root)
    g = "problem/robot_model"
    a = lambda path: layout.array(artifact, f"{g}/{path}")       # noqa: E731
    names = layout.strings(artifact, f"{g}/block_names")
    robot = robot_from_group(artifact.root.get(f"{g}/robot"))
    model = (a("points"), names, layout.strings(artifact, f"{g}/block_configurations"),
             a("block_roles"), a("K_P"), a("K_D"), a("state_block"), a("state_point"),
             a("setpoint"), layout.attr(artifact, g, "position_tolerance"),
             layout.attr(artifact, g, "speed_tolerance"))
    try:
        if artifact.root.has("solution/Kd"):
            law = RobotMarkovOutputFeedback(*(layout.array(artifact, f"solution/Kd/{k}") for k in "ABC"),
                                            layout.attr(artifact, "solution/Kd", "dt"), *model)
        else:
            law = RobotMarkovLaw(layout.array(artifact, "solution/F"),
                                 layout.attr(artifact, "solution", "dt"), *model)
    except (ValueError, IndexError) as exc:
        raise ArtifactError(f"/{g}: {exc}") from None
    if robot.n != law.setpoint.size:
        raise ArtifactError(f"/{g}/robot has {robot.n} joints, the model {law.setpoint.size}")
    if not artifact.root.has(f"{g}/detector"):
        return law
    d = f"{g}/detector"
    try:
        return TorqueFaultDetector(law, robot, layout.attr(artifact, d, "eta"),
                                   layout.attr(artifact, d, "lambda"),
                                   layout.array(artifact, f"{d}/thresholds"),
                                   layout.attr(artifact, d, "dt"))
    except ValueError as exc:
        raise ArtifactError(f"/{d}: {exc}") from None


def dispatching(kind: str, explicit):
    """The law reader of ``kind``: the robot Markov law when the artifact holds the robot form
    (/problem/robot_model), else ``explicit`` (``runtime.laws.markov``)."""
    def law(artifact: Artifact):
        if artifact.root.has("problem/robot_model"):
            return robot_markov_law(artifact, kind)
        return explicit(artifact)
    law.__doc__ = f"The runtime law of an ``{kind}`` artifact (explicit or robot form)."
    return law
