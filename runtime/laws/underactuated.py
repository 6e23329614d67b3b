"""Phase-by-phase control of an underactuated arm (Chap. 5): one law per control phase and
the supervisor that switches between them.

Each phase's law tracks a reference of its controlled joints q_c that it plans when the phase
starts (the first sample after its reset): from the measured q_c, q̇_c to the set-point along
quintics of the phase's durations (``runtime.underactuated.PhaseReference``), so a phase that
starts late or away from its planned start still ends at rest on the set-point.  It commands
the brakes of its locked joints (``Command.brakes``) and no torque at a passive joint.  The
supervisor (``runtime.supervisors.by_phase``) moves to the next phase at the first sample where
every free passive joint of the running phase is within the stated position and speed
tolerances of its set-point; the next phase's law then locks it.

The game-theory law of a phase (Sect. 5.4) works with x̃_c = [q̃_c; q̃̇_c] (5.4) and the
transformation T0 (5.13): s = B̄ᵀT0x̃_c = T11 q̃_c + T12 q̃̇_c, ū* = −R⁻¹ s (5.19), the controlled
acceleration

    q̈_c* = q̈_c^d − T12⁻¹T11 q̃̇_c − T12⁻¹ M_cc⁻¹ (C_cc s − ū*)                    (5.16)

with M_cc, C_cc the blocks of the skew-preserving partition (5.12), and the torque of the
active joints that produces q̈_c* on the nominal model (5.18) (``phase_torque``).  On the
nominal model this closes M_cc ṡ + C_cc s = ū* (+ the transformed disturbance), Eq. (5.15).
"""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, MeasurementError
from runtime.laws.base import Advance, Command, GuardedLaw, Measurement
from runtime.laws.game import ErrorTransform, positive_definite, positive_period, refused_values
from runtime.laws.limits import stored_torque_limit
from runtime.laws.lpv import LPVStateFeedbackLaw, Region
from runtime.layouts import LAYOUTS
from runtime.lpv_plant import ExpressionBasis
from runtime.stored import robot_from_group
from runtime.supervisors import Supervisor, by_phase
from runtime.underactuated import (Phase, PhaseLPVPlant, PhaseReference, SingularCoupling,
                                   phase_from_roles, phase_torque_map, quasi_lpv_torque_map,
                                   solve_small)


class PhaseLaw(GuardedLaw):
    """What every per-phase law shares (module docstring): the reference it plans at the
    first sample after a reset, the brakes of the locked joints, the reported reference.

    Parameters
    ----------
    nominal : RobotModel
        The controller's model (M0, C0, F0, G0).
    phase : Phase
        Controlled, remaining and locked joints.
    durations : array_like, shape (n_c,)
        Segment duration of each controlled joint (s), in the order of ``phase.controlled``.
    setpoint : array_like, shape (n,)
        Set-point of every joint (rad); the phase's reference ends at its q_c entries.
    dt : float
        Control period (s).
    torque_limit : array_like, shape (n,), optional
        |τ_i| ≤ limit_i (N m).

    Notes
    -----
    The state is the plan [t0, q_c(t0), q̇_c(t0)] taken at the first sample after a reset.
    A sample whose configuration (when the measurement names one) is not the phase's, or at
    which the coupling block M_ur is singular (``SingularCoupling``), is refused with
    MeasurementError and the state left as it was.  A subclass implements :meth:`torque`.
    """

    stateful = True

    def __init__(self, nominal, phase: Phase, durations, setpoint, dt: float, torque_limit=None):
        n_c = len(phase.controlled)
        self.nominal, self.phase = nominal, phase
        self.dt = positive_period(dt)
        self.durations = np.array(durations, dtype=float)
        self.setpoint = np.array(setpoint, dtype=float)
        if self.durations.shape != (n_c,) or not np.all(self.durations > 0) \
                or not np.all(np.isfinite(self.durations)):
            raise ValueError(f"phase {phase.name}: durations must be {n_c} positive seconds, "
                             f"got {self.durations.tolist()}")
        if self.setpoint.shape != (phase.n,) or not np.all(np.isfinite(self.setpoint)):
            raise ValueError(f"phase {phase.name}: setpoint must be {phase.n} finite angles")
        self.controlled = np.array(phase.controlled, dtype=np.intp)
        self.brakes = np.zeros(phase.n, bool)
        self.brakes[list(phase.locked)] = True
        self.brakes.setflags(write=False)
        self.unlocked_all = not phase.locked
        self.target = self.setpoint[self.controlled]
        keys = [(f"reference_{j + 1}", f"reference_velocity_{j + 1}") for j in phase.controlled]
        self.reference_keys = tuple(k for k, _ in keys)
        self.velocity_keys = tuple(k for _, k in keys)
        self.blank_status = {f"{name}_{j}": np.nan for j in range(1, phase.n + 1)
                             for name in ("reference", "reference_velocity")}
        self.inputs = (("q", phase.n), ("qd", phase.n))
        self.torque_limit = torque_limit
        self.plan, self._reference = None, None
        self.reset()

    def initial_state(self):
        return None

    def commit(self, state) -> None:
        if state is not None and state is not self.plan:
            self._reference = self.reference(state)           # planned once, at phase start
        self.plan = state

    def reference(self, plan: np.ndarray) -> PhaseReference:
        """The phase's reference from a plan [t0, q_c(t0), q̇_c(t0)]."""
        n_c = self.controlled.size
        return PhaseReference(float(plan[0]), plan[1:1 + n_c], plan[1 + n_c:], self.target,
                              self.durations)

    def torque(self, m: Measurement, qd: np.ndarray, q_d, qd_d, qdd_d) -> tuple[np.ndarray, dict]:
        """(τ (n,), status) of the phase's design at sample ``m`` with q̇ ``qd`` (0 at the
        locked joints) and the reference q_c^d, q̇_c^d, q̈_c^d."""
        raise NotImplementedError

    def sample(self, t: float, m: Measurement):
        """(plan, q_c^d, q̇_c^d, q̈_c^d, q̇ with 0 at the locked joints) of sample ``m``; the plan
        is the stored one, or this sample's state if the phase has not planned yet."""
        phase = self.phase
        if m.configuration is not None and m.configuration != phase.configuration:
            raise MeasurementError(f"configuration is {m.configuration}, the law of phase "
                                   f"{phase.name} is for {phase.configuration}")
        c = self.controlled
        if self.plan is None:
            plan = np.concatenate([[t], m.q[c], m.qd[c]])
            reference = self.reference(plan)
        else:
            plan, reference = self.plan, self._reference
        q_d, qd_d, qdd_d = reference(t)
        qd = m.qd if self.unlocked_all else np.where(self.brakes, 0.0, m.qd)
        return plan, q_d, qd_d, qdd_d, qd

    def report_reference(self, status: dict, q_d, qd_d) -> dict:
        """``status`` with the phase's reference entries (``reference_<j>``, ...) added."""
        status.update(zip(self.reference_keys, q_d.tolist()))
        status.update(zip(self.velocity_keys, qd_d.tolist()))
        return status

    def advance(self, t: float, m: Measurement) -> Advance:
        plan, q_d, qd_d, qdd_d, qd = self.sample(t, m)
        try:
            tau, status = self.torque(m, qd, q_d, qd_d, qdd_d)
        except SingularCoupling as exc:
            raise MeasurementError(str(exc)) from None
        return Advance(tau, plan, self.report_reference(status, q_d, qd_d))

    def step(self, t: float, measurement: Measurement) -> Command:
        """:meth:`GuardedLaw.step` with the brakes of the phase's locked joints engaged."""
        command = super().step(t, measurement)
        status = self.blank_status.copy()
        status.update(command.status)
        return Command(command.u, self.brakes, status)


class PhaseGameLaw(PhaseLaw):
    """The game-theory H∞ law of one control phase (module docstring), a Controller.

    Parameters
    ----------
    nominal, phase
        As :class:`PhaseLaw`.
    T0 : array_like, shape (2 n_c, 2 n_c)
        Eq. (5.13), of the phase's design.
    R : array_like, shape (n_c, n_c)
        Control weight of (5.19).
    durations, setpoint, dt, torque_limit
        As :class:`PhaseLaw`.
    """

    def __init__(self, nominal, phase: Phase, T0, R, durations, setpoint, dt: float,
                 torque_limit=None):
        n_c = len(phase.controlled)
        self.transform = ErrorTransform(T0, n_c)
        self.minus_R_inv = -np.linalg.inv(positive_definite("R", R, n_c))
        self.cc = np.ix_(phase.controlled, phase.controlled)
        self.torque_map = phase_torque_map(phase)                                  # (5.18)
        super().__init__(nominal, phase, durations, setpoint, dt, torque_limit)

    def torque(self, m, qd, q_d, qd_d, qdd_d):
        c = self.controlled
        q_err, qd_err = m.q[c] - q_d, m.qd[c] - qd_d
        tr = self.transform
        s = tr.T11 @ q_err + tr.T12 @ qd_err
        u = self.minus_R_inv @ s                                                   # (5.19)
        mass = self.nominal.mass_matrix(m.q)
        coriolis = self.nominal.coriolis_matrix(m.q, qd)
        M_cc, C_cc = mass[self.cc], coriolis[self.cc]                              # (5.12)
        qdd_c = qdd_d - tr.lam @ qd_err - tr.T12_inv @ solve_small(M_cc, C_cc @ s - u)
        bias = coriolis @ qd + self.nominal.friction_torque(qd) + self.nominal.gravity_torque(m.q)
        return self.torque_map(mass, bias, qdd_c), {}                              # (5.18)


class PhaseLMILaw(PhaseLaw):
    """The LMI-based H∞ law of one control phase (Sect. 5.3): ū = F(ρ) x̃_c of the stored
    gridded design (``runtime.laws.lpv.LPVStateFeedbackLaw``, the law after Eq. 5.8) and the
    torque (5.6) of the active joints.

    Parameters
    ----------
    nominal, phase
        As :class:`PhaseLaw`.
    scheduled : LPVStateFeedbackLaw
        The phase's gain law on the plant :class:`runtime.underactuated.PhaseLPVPlant`.
    rho_states : sequence of int
        Entries of x̃_c = [q̃_c; q̃̇_c] that are ρ.
    region : Region
        The certified box of ρ (grid range) and ρ̇ (rate bounds, where measured: the rate of a
        scheduled position error is its velocity error).
    durations, setpoint, dt, torque_limit
        As :class:`PhaseLaw`.
    """

    def __init__(self, nominal, phase: Phase, scheduled, rho_states, region, durations,
                 setpoint, dt: float, torque_limit=None):
        n_c = len(phase.controlled)
        self.scheduled, self.region = scheduled, region
        self.rho_index = np.array(rho_states, dtype=np.intp)
        self.rate_known = self.rho_index < n_c
        self.rate_index = np.where(self.rate_known, self.rho_index + n_c, 0)
        self.torque_of = quasi_lpv_torque_map(phase)                                # (5.6)
        super().__init__(nominal, phase, durations, setpoint, dt, torque_limit)

    def torque(self, m, qd, q_d, qd_d, qdd_d):
        c = self.controlled
        x = np.concatenate([m.q[c] - q_d, m.qd[c] - qd_d])                        # (5.4)
        rho, _, clamped = self.region.admit(x[self.rho_index], x[self.rate_index], self.rate_known)
        u = self.scheduled.control(x, rho)
        tau = self.torque_of(self.nominal, m.q, qd, qd_d, qdd_d, u)                 # (5.6)
        return tau, {"clamped": float(clamped)}


class SettledRule:
    """Whether the running phase's free passive joints have settled on their set-points
    (``runtime.underactuated.settled``), with each phase's joint indices taken once."""

    def __init__(self, phases: tuple[Phase, ...], setpoint, position_tolerance: float,
                 speed_tolerance: float):
        setpoint = np.array(setpoint, dtype=float)
        self.free = {p.name: np.array(p.free, dtype=np.intp) for p in phases}
        self.targets = {name: setpoint[free] for name, free in self.free.items()}
        self.position_tolerance, self.speed_tolerance = position_tolerance, speed_tolerance

    def __call__(self, name: str, m: Measurement) -> bool:
        free = self.free[name]
        if not free.size:
            return False
        return bool(np.all(np.abs(m.q[free] - self.targets[name]) <= self.position_tolerance)
                    and np.all(np.abs(m.qd[free]) <= self.speed_tolerance))


def phased_controller(laws: dict, phases: tuple[Phase, ...], setpoint, position_tolerance: float,
                      speed_tolerance: float, handoff=None) -> Supervisor:
    """The supervisor running ``laws[phase.name]`` phase after phase: it moves on when the
    running phase's free passive joints have settled (:class:`SettledRule`), calling
    ``handoff(previous_law, next_law)`` at each switch if given (Sect. 5.6.4)."""
    finished = SettledRule(phases, setpoint, position_tolerance, speed_tolerance)
    order = [p.name for p in phases]
    return Supervisor({name: laws[name] for name in order}, by_phase(order, finished), order[0],
                      handoff)


def stored_phases(artifact: Artifact, layout) -> tuple[tuple[Phase, ...], np.ndarray]:
    """The phases and their durations (P, na) of an underactuated artifact of ``layout``."""
    config = layout.attr(artifact, "problem/phases", "configuration")
    names = layout.strings(artifact, "problem/phases/names")
    roles = layout.array(artifact, "problem/phases/roles")
    durations = layout.array(artifact, "problem/phases/durations")
    with refused_values("/problem/phases"):
        if roles.shape[0] != len(names):
            raise ValueError(f"{len(names)} names for {roles.shape[0]} phases")
        phases = tuple(phase_from_roles(config, name, k, row)
                       for k, (name, row) in enumerate(zip(names, roles)))
        if any(len(p.controlled) != durations.shape[1] for p in phases):
            raise ValueError("every phase must control as many joints as durations has columns")
    return phases, durations


def stored_schedule(artifact: Artifact, layout, read_phases=stored_phases):
    """The layout-checked artifact's robot, phases and durations (``read_phases``) and
    set-point, refused unless the robot and the configuration have the same joints."""
    layout.check(artifact.root)
    robot = robot_from_group(artifact.root.get("problem/robot"))
    phases, durations = read_phases(artifact, layout)
    setpoint = layout.array(artifact, "problem/schedule/setpoint")
    if robot.n != phases[0].n or setpoint.shape != (robot.n,):
        raise ArtifactError(f"/problem/robot has {robot.n} joints, /problem/phases attr "
                            f"configuration {phases[0].n}")
    return robot, phases, durations, setpoint


def underactuated_game_law(artifact: Artifact) -> Supervisor:
    """The phased game-theory controller of an ``underactuated_game`` artifact."""
    layout = LAYOUTS["underactuated_game"]
    robot, phases, durations, setpoint = stored_schedule(artifact, layout)
    T0, R = layout.array(artifact, "solution/T0"), layout.array(artifact, "solution/R")
    dt = layout.attr(artifact, "solution", "dt")
    limit = stored_torque_limit(artifact, layout, robot.n)
    with refused_values("/solution"):
        laws = {p.name: PhaseGameLaw(robot, p, T0[k], R[k], durations[k], setpoint, dt, limit)
                for k, p in enumerate(phases)}
    sc = "problem/schedule"
    return phased_controller(laws, phases, setpoint, layout.attr(artifact, sc, "position_tolerance"),
                             layout.attr(artifact, sc, "speed_tolerance"))


def underactuated_lpv_law(artifact: Artifact) -> Supervisor:
    """The phased LMI-based controller of an ``underactuated_lpv`` artifact: per phase an
    :class:`~runtime.laws.lpv.LPVStateFeedbackLaw` on :class:`PhaseLPVPlant`, clamping ρ onto
    its certified box (``Region``)."""
    layout = LAYOUTS["underactuated_lpv"]
    robot, phases, durations, setpoint = stored_schedule(artifact, layout)
    g = "problem/lmi"
    names = layout.strings(artifact, f"{g}/rho_names")
    with refused_values(f"/{g}/basis"):
        basis = ExpressionBasis(layout.strings(artifact, f"{g}/basis"), names)
    arrays = {k: layout.array(artifact, f"{g}/{k}") for k in
              ("rho", "rate_bounds", "reference", "velocity", "rho_states")}
    X, scaling = layout.array(artifact, "solution/X"), layout.array(artifact, "solution/state_scaling")
    dt = layout.attr(artifact, "solution", "dt")
    limit = stored_torque_limit(artifact, layout, robot.n)
    laws = {}
    with refused_values(f"/{g}"):
        for k, p in enumerate(phases):
            plant = PhaseLPVPlant(robot, p, arrays["reference"][k], arrays["velocity"][k],
                                  arrays["rho_states"][k])
            grid, rates = arrays["rho"][k], arrays["rate_bounds"][k]
            region = Region(tuple(names), grid.min(axis=0), grid.max(axis=0), rates[:, 0],
                            rates[:, 1], clamp=True)
            scheduled = LPVStateFeedbackLaw(plant, basis, X[k], scaling[k], dt)
            laws[p.name] = PhaseLMILaw(robot, p, scheduled, arrays["rho_states"][k], region,
                                       durations[k], setpoint, dt, limit)
    sc = "problem/schedule"
    return phased_controller(laws, phases, setpoint, layout.attr(artifact, sc, "position_tolerance"),
                             layout.attr(artifact, sc, "speed_tolerance"))
