"""Closed-loop simulation of a robot under a discrete controller (RK4, zero-order hold), with
actuator faults, brakes, a Markov mode process and delayed fault detection.

Per joint the plant keeps two facts: whether its actuator works (the book's A or P) and
whether it is held (its brake engaged, or the joint seized by a locked-joint fault).  A joint
without a working actuator receives no torque whatever is commanded; a held joint does not
move, and the torque its brake supplies is logged (``runtime.robots.actuation``).  Brakes
are engaged and released by the controller's command or by scenario events.  The
controller is told of a change of actuation (its ``Measurement.configuration``) and of the
Markov mode ``detection_delay`` seconds after it happens; perfect, instantaneous detection
is a delay of 0.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from runtime.errors import MeasurementError
from runtime.events import ActuatorFault, BrakeCommand, Event
from runtime.indexes import DEFAULT_INDEXES, INDEXES
from runtime.laws.base import Controller, Measurement
from runtime.modes import MarkovModes
from runtime.robots.actuation import ACTIVE, FREE, LOCKED, constrained_dynamics, engage_brakes
from runtime.trajectory import QuinticTrajectory, ViaPointTrajectory


@dataclass(frozen=True)
class Scenario:
    """What to simulate: reference, length, integration step, disturbance, noise, faults, modes.

    The plant starts at rest on the reference's initial position, in ``initial_configuration``
    (one letter per joint, ``A`` or ``P``; default all active) with the joints of
    ``initial_locked`` held.  ``index_horizon`` is the t_r of Eqs. (2.23)–(2.24); it defaults
    to the time the reference comes to rest, or the end of a shorter run.  ``noise_std``
    (rad, rad/s) adds seeded Gaussian noise to the measured q and q̇.  ``indexes`` names the
    entries of ``runtime.indexes.INDEXES`` to compute.
    """

    reference: QuinticTrajectory | ViaPointTrajectory
    duration: float
    dt: float = 1e-3
    disturbance: Callable[[float], np.ndarray] | None = None
    index_horizon: float | None = None
    noise_std: float = 0.0
    seed: int = 0
    faults: tuple[ActuatorFault, ...] = ()
    brake_commands: tuple[BrakeCommand, ...] = ()
    modes: MarkovModes | None = None
    detection_delay: float = 0.0
    initial_configuration: str | None = None
    initial_locked: tuple[int, ...] = ()
    indexes: tuple[str, ...] = DEFAULT_INDEXES

    def __post_init__(self):
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError("simulation duration must be positive")
        if not (np.isfinite(self.dt) and 0 < self.dt <= self.duration):
            raise ValueError("simulation dt must be positive and at most the duration")
        horizon = min(self.reference.duration, self.duration) if self.index_horizon is None else self.index_horizon
        if not 0 < horizon <= self.duration + 1e-12:
            raise ValueError(f"index horizon {horizon} must lie within the simulated {self.duration} s")
        object.__setattr__(self, "index_horizon", float(horizon))
        if not (np.isfinite(self.detection_delay) and self.detection_delay >= 0):
            raise ValueError(f"detection delay must be >= 0, got {self.detection_delay}")
        unknown = [name for name in self.indexes if name not in INDEXES]
        if unknown:
            raise ValueError(f"unknown index {unknown[0]!r}; known: {', '.join(INDEXES)}")
        n = self.n
        config = self.initial_configuration
        if config is not None and (len(config) != n or set(config) - {"A", "P"}):
            raise ValueError(f"initial configuration {config!r} must be {n} letters A or P")
        if self.modes is not None and self.modes.configurations is not None \
                and len(self.modes.configurations[0]) != n:
            raise ValueError(f"mode configurations name {len(self.modes.configurations[0])} joints, "
                             f"the reference has {n}")
        joints = [f.joint for f in self.faults] + [b.joint for b in self.brake_commands] + list(self.initial_locked)
        if any(not 0 <= j < n for j in joints):
            raise ValueError(f"an event names a joint outside 1..{n}")

    @property
    def n(self) -> int:
        return self.reference.q0.size


@dataclass(frozen=True)
class Result:
    """Sampled trajectories (one row per integration step), logs, events and indexes.

    ``tau`` is the torque the actuators apply (zero at joints without a working actuator),
    ``tau_command`` what the controller commanded.  ``logs`` holds per-sample arrays:
    ``actuation`` (codes ACTIVE, FREE, LOCKED), ``brakes`` (engaged), ``holding_torque`` (N m,
    supplied by brakes and seized joints), ``mode`` (realized Markov mode, −1 without a mode
    process), ``mode_known`` and ``alarm`` (what the controller has been told: the detected
    mode, and whether a fault has been detected), and one entry per status figure the
    controller's commands report (NaN before the first report).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    tau: np.ndarray
    tau_command: np.ndarray
    tau_disturbance: np.ndarray
    logs: dict = field(default_factory=dict)
    events: tuple[Event, ...] = ()
    indexes: dict = field(default_factory=dict)


class _Plant:
    """The actuation facts of the simulated arm and what the controller has been told of them.

    The derived facts (``held``, ``codes``, ``configuration``) are recomputed only when an
    event changes the actuation, so a run without events pays nothing for them.
    """

    def __init__(self, scenario: Scenario):
        n = scenario.n
        config = scenario.initial_configuration or "A" * n
        self.actuated = np.array([c == "A" for c in config])
        self.braked = np.zeros(n, bool)
        self.braked[list(scenario.initial_locked)] = True
        self.seized = np.zeros(n, bool)
        self.pending = list(scenario.faults)
        self.brake_commands = sorted(scenario.brake_commands, key=lambda b: b.time)
        self.modes = scenario.modes
        self.mode_path = scenario.modes.realize(scenario.duration) if scenario.modes else None
        self.mode = -1 if self.modes is None else int(self.mode_path[0])
        self.delay = scenario.detection_delay
        self.events: list[Event] = []
        self.version = 0                            # counts changes of the actuation facts
        self._update()
        self.initial = self.configuration
        self.reports = [(0.0, self.configuration, self.mode)]     # (time, configuration, mode)

    def _update(self) -> None:
        self.version += 1
        self.held = self.braked | self.seized
        self.held.setflags(write=False)            # handed to the controller as it is
        self.any_held = bool(self.held.any())
        self.codes = np.where(self.held, LOCKED, np.where(self.actuated, ACTIVE, FREE)).astype(np.int64)
        self.all_actuated = bool(self.actuated.all())
        self.configuration = "".join("A" if a else "P" for a in self.actuated)

    def known(self, t: float) -> tuple[str, int]:
        """The configuration and mode the controller has been told of at ``t``."""
        if len(self.reports) == 1:
            return self.reports[0][1], self.reports[0][2]
        for time, config, mode in reversed(self.reports):
            if time + self.delay <= t + 1e-12:
                return config, mode
        return self.reports[0][1], self.reports[0][2]

    def advance(self, t: float, k_mode: int, q, qd) -> None:
        """Apply the faults, mode jumps and scenario brake commands due at ``t``."""
        if not (self.pending or self.modes is not None or self.brake_commands):
            return
        due = [f for f in self.pending if f.due(t, q, qd)]
        jump = self.modes is not None and k_mode < self.mode_path.size and self.mode_path[k_mode] != self.mode
        braking = bool(self.brake_commands) and self.brake_commands[0].time <= t + 1e-12
        if not (due or jump or braking):
            return
        for fault in due:
            self.pending.remove(fault)
            self.actuated[fault.joint] = False
            self.seized[fault.joint] |= fault.type == "locked"
            self.events.append(Event(t, f"fault_{fault.type}", fault.joint))
        if jump:
            self.mode = int(self.mode_path[k_mode])
            self.events.append(Event(t, f"mode_{self.mode}", -1))
            if self.modes.configurations is not None:
                for j, letter in enumerate(self.modes.configurations[self.mode]):
                    if self.actuated[j] != (letter == "A"):
                        self.actuated[j] = letter == "A"
                        self.events.append(Event(t, "actuator_restored" if letter == "A" else "fault_free", j))
        while self.brake_commands and self.brake_commands[0].time <= t + 1e-12:
            command = self.brake_commands.pop(0)
            self.set_brake(t, command.joint, command.engage)
        self._update()
        if self.configuration != self.reports[-1][1] or self.mode != self.reports[-1][2]:
            self.reports.append((t, self.configuration, self.mode))

    def set_brake(self, t: float, joint: int, engage: bool) -> None:
        if self.braked[joint] != engage:
            self.braked[joint] = engage
            self.events.append(Event(t, "brake_engaged" if engage else "brake_released", joint))
            self._update()


def run(controller: Controller, robot, scenario: Scenario) -> Result:
    """Simulate ``robot`` (the true plant) under ``controller``.

    The plant is integrated with classical RK4 at ``scenario.dt``; the controller runs every
    ``controller.dt`` (an integer multiple of ``scenario.dt``) and its command is held in
    between; the disturbance is added to the applied torque at every RK4 stage.  Events are
    taken at the integration samples: a fault or a brake acts from the sample it falls on,
    and a brake that engages on a moving joint stops it impulsively (``engage_brakes``).
    A sample the controller refuses (``MeasurementError``: the state overflowed its
    arithmetic, or an LPV law left its certified region) ends the run with a
    FloatingPointError, as a non-finite torque does.
    """
    ratio = controller.dt / scenario.dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-9 * ratio:
        raise ValueError(f"controller period {controller.dt} s is not a multiple of the "
                         f"simulation step {scenario.dt} s")
    steps = int(round(scenario.duration / scenario.dt))
    n = robot.n
    if scenario.n != n:
        raise ValueError(f"reference has {scenario.n} joints, robot has {n}")
    disturbance = scenario.disturbance
    rng = np.random.default_rng(scenario.seed)
    mode_steps = None if scenario.modes is None else scenario.modes.period / scenario.dt
    plant = _Plant(scenario)
    controller.reset()

    t = np.arange(steps + 1) * scenario.dt
    q_log, qd_log, qr_log, qdr_log, tau_log, cmd_log, dist_log = (np.empty((steps + 1, n)) for _ in range(7))
    holding_log = np.zeros((steps + 1, n))
    marks: list[tuple] = []          # (sample, actuation codes, brakes, mode, known mode, alarm) at changes
    last_signature = None
    status: dict[str, np.ndarray] = {}
    q, qd = scenario.reference.q0.copy(), np.zeros(n)
    no_torque = np.zeros(n)

    def accel(time, q, qd, applied, held):
        torque = applied if disturbance is None else applied + disturbance(time)
        if held is not None:
            return constrained_dynamics(robot, q, qd, torque, held).qdd
        return robot.forward_dynamics(q, qd, torque)

    command = np.zeros(n)
    h = scenario.dt
    for k in range(steps + 1):
        time = t[k]
        held_before = plant.held
        k_mode = -1 if mode_steps is None else int(np.floor(k / mode_steps + 1e-9))
        plant.advance(time, k_mode, q, qd)
        ref = scenario.reference(time)
        config, mode = plant.known(time)
        if k % hold == 0:
            if scenario.noise_std > 0:
                noise = rng.normal(0.0, scenario.noise_std, 2 * n)
                q_seen, qd_seen = q + noise[:n], qd + noise[n:]
            else:
                q_seen, qd_seen = q, qd
            try:
                out = controller.step(time, Measurement(q_seen, qd_seen, *ref, configuration=config,
                                                        locked=plant.held, mode=None if mode < 0 else mode))
            except MeasurementError as exc:   # the run cannot go on: as a non-finite torque
                raise FloatingPointError(f"the controller refused the sample at t = {time:.4f} s: "
                                         f"{exc}") from None
            command = np.asarray(out.u, float)
            if command.shape != (n,) or not np.all(np.isfinite(command)):
                raise FloatingPointError(f"controller returned a non-finite or mis-shaped torque at t = {time:.4f} s")
            if out.brakes is not None:
                for j in np.flatnonzero(np.asarray(out.brakes, bool) != plant.braked):
                    plant.set_brake(time, int(j), bool(out.brakes[j]))
            for name, value in out.status.items():
                status.setdefault(name, np.full(steps + 1, np.nan))[k:] = value
        held = plant.held if plant.any_held else None
        if held is not None and (held & ~held_before).any():
            qd = engage_brakes(robot, q, qd, held)
        applied = command if plant.all_actuated else np.where(plant.actuated, command, 0.0)
        dist = no_torque if disturbance is None else disturbance(time)
        q_log[k], qd_log[k], qr_log[k], qdr_log[k] = q, qd, ref[0], ref[1]
        tau_log[k], cmd_log[k], dist_log[k] = applied, command, dist
        if held is not None:
            holding_log[k] = constrained_dynamics(robot, q, qd, applied + dist, held).holding
        signature = (plant.version, plant.mode, mode, config)
        if signature != last_signature:
            marks.append((k, plant.codes, plant.braked.copy(), plant.mode, mode, config != plant.initial))
            last_signature = signature
        if k == steps:
            break
        k1v, k1a = qd, accel(time, q, qd, applied, held)
        k2v, k2a = qd + 0.5 * h * k1a, accel(time + 0.5 * h, q + 0.5 * h * k1v, qd + 0.5 * h * k1a, applied, held)
        k3v, k3a = qd + 0.5 * h * k2a, accel(time + 0.5 * h, q + 0.5 * h * k2v, qd + 0.5 * h * k2a, applied, held)
        k4v, k4a = qd + h * k3a, accel(time + h, q + h * k3v, qd + h * k3a, applied, held)
        q = q + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qd = qd + h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise FloatingPointError(f"simulation diverged at t = {time:.4f} s")

    logs = _piecewise_logs(marks, steps + 1)
    result = Result(t, q_log, qd_log, qr_log, qdr_log, tau_log, cmd_log, dist_log,
                    {**logs, "holding_torque": holding_log, **status}, tuple(plant.events))
    indexes = {name: INDEXES[name](result, scenario.index_horizon) for name in scenario.indexes}
    return dataclasses.replace(result, indexes={**indexes, "t_r": scenario.index_horizon})


def _piecewise_logs(marks: list[tuple], samples: int) -> dict[str, np.ndarray]:
    """The per-sample logs of facts that change only at events, from their change points."""
    starts = [m[0] for m in marks] + [samples]
    names = ("actuation", "brakes", "mode", "mode_known", "alarm")
    logs = {}
    for i, name in enumerate(names, start=1):
        first = np.asarray(marks[0][i])
        column = np.empty((samples, *first.shape), first.dtype)
        for mark, start, stop in zip(marks, starts, starts[1:]):
            column[start:stop] = mark[i]
        logs[name] = column
    return logs
