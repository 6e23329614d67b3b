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
import math
from dataclasses import dataclass, field
from itertools import chain
from typing import Callable

import numpy as np

from runtime.disturbance import GaussianSine
from runtime.errors import MeasurementError
from runtime.events import ActuatorFault, BrakeCommand, Event, SensorFault
from runtime.integration import rk4_step, rk4_step3_scalars
from runtime.indexes import DEFAULT_INDEXES, INDEXES
from runtime.laws.base import JOINT_FIELDS, Controller, ExplicitPlantLaw, GuardedLaw, Measurement
from runtime.modes import MarkovModes
from runtime.robots import actuation
from runtime.robots.actuation import ACTIVE, FREE, LOCKED
from runtime.sim_collector import collector_paused
from runtime.trajectory import QuinticTrajectory, ViaPointTrajectory


@dataclass(frozen=True)
class Scenario:
    """What to simulate: reference, length, integration step, disturbance, noise, faults, modes.

    The plant starts at rest on the reference's initial position, in ``initial_configuration``
    (one letter per joint, ``A`` or ``P``; default all active) with the joints of
    ``initial_locked`` held.  ``sensor_faults`` corrupt the measured q or q̇ of one joint from a
    time on (the plant is unaffected; the first corrupted reading is the run's event
    ``fault_sensor_q`` or ``fault_sensor_qd``).  ``index_horizon`` is the t_r of Eqs. (2.23)–(2.24); it defaults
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
    sensor_faults: tuple[SensorFault, ...] = ()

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
        joints = [f.joint for f in (*self.faults, *self.sensor_faults)] + [b.joint for b in self.brake_commands] + list(self.initial_locked)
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

    @property
    def watching(self) -> bool:
        """Whether anything can still happen at a sample: a fault pending, a mode process or
        a scenario brake command to come (else :meth:`advance` need not be called)."""
        return bool(self.pending or self.modes is not None or self.brake_commands)

    def advance(self, t: float, k_mode: int, q, qd) -> None:
        """Apply the faults, mode jumps and scenario brake commands due at ``t``."""
        if not self.watching:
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

    Notes
    -----
    Everything is validated here, once; the loop itself checks only what can change (the
    command's shape and finiteness, the state's finiteness).  The state is carried as
    Python floats: with no joint held the RK4 stages call the model's
    ``unchecked_forward_dynamics`` when it has one (lists of floats, see
    ``runtime.robots.planar_kernels``), else its ``forward_dynamics``; with joints held its
    ``unchecked_constrained_forward_dynamics`` (the unlocked block solved alone), else
    ``constrained_dynamics``, and the brake torques, once per sample where they are logged,
    by its ``unchecked_holding_torque``, else ``constrained_dynamics``; a reference or
    disturbance of a known closed form is sampled for the whole run in one vectorized call.
    A guarded law with float inputs that reads only the joint fields is stepped through its
    ``output_floats`` (``step_floats`` with a torque limit) on the loop's own lists (the same
    checks, no Measurement per sample), and a run in which nothing can happen (no fault,
    mode process, brake, held or passive joint, noise or sensor fault) takes
    :func:`_uneventful_loop`, the same operations without the per-sample event bookkeeping
    (there, with a finite reference table, through ``output_finite_floats``: its entries are
    checked finite once per run and the state by the integrator); there a 3-link model with a kernel on nine floats
    (``unchecked_forward_scalars``) is stepped by ``runtime.integration.rk4_step3_scalars``,
    the same operations again without a sequence built per stage, or by its own step with
    the kernel written into the stages where it offers one (``unchecked_rk4_step3``, the
    same bits again).  The cyclic garbage
    collector is held off during the run (``runtime.sim_collector``).
    """
    with collector_paused():
        return _run(controller, robot, scenario)


def _run(controller: Controller, robot, scenario: Scenario) -> Result:
    """The body of :func:`run`, with the collector held off."""
    ratio = controller.dt / scenario.dt
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-9 * ratio:
        raise ValueError(f"controller period {controller.dt} s is not a multiple of the "
                         f"simulation step {scenario.dt} s")
    steps = int(round(scenario.duration / scenario.dt))
    n = robot.n
    if scenario.n != n:
        raise ValueError(f"reference has {scenario.n} joints, robot has {n}")
    # numpy.random is imported (about 20 ms in a fresh process) only for a run with noise
    rng = np.random.default_rng(scenario.seed) if scenario.noise_std > 0 else None
    mode_steps = None if scenario.modes is None else scenario.modes.period / scenario.dt
    plant = _Plant(scenario)
    controller.reset()

    h = scenario.dt
    step = rk4_step(n)
    t = np.arange(steps + 1) * h
    times = t.tolist()
    reference = _ReferenceSamples(scenario.reference, t)
    disturbance = _DisturbanceSamples(scenario.disturbance, t, h, n)
    free_motion = _free_dynamics(robot)
    held_last = held_motion = held_torque = None
    rows: dict[str, list] = {name: [] for name in ("q", "qd", "tau", "cmd", "dist")}
    log_q, log_qd, log_tau, log_cmd, log_dist = (rows[name].append for name in rows)
    holding_log = np.zeros((steps + 1, n))
    marks: list[tuple] = []          # (sample, actuation codes, brakes, mode, known mode, alarm) at changes
    last_signature = None
    reports: dict[str, tuple[list, list]] = {}   # status name -> (samples, values) reported
    q, qd = scenario.reference.q0.tolist(), [0.0] * n
    command = [0.0] * n
    noise_std = scenario.noise_std
    sensor_faults = scenario.sensor_faults
    sensor_started = [False] * len(sensor_faults)
    ref_at, dist_at = reference.at, disturbance.at
    config, mode = plant.known(0.0)
    float_step = _float_step(controller, n) if noise_std == 0 and not sensor_faults \
        and reference.table is not None else None
    watching = plant.watching
    if float_step is not None and not watching and not plant.any_held and plant.all_actuated:
        scalars = getattr(robot, "unchecked_forward_scalars", None) if n == 3 else None
        inline = getattr(robot, "unchecked_rk4_step3", None) if scalars is not None else None
        fused = step if scalars is None else inline or rk4_step3_scalars(scalars)
        rows = _uneventful_loop(_float_step(controller, n, finite=reference.finite()), hold, steps,
                                times, reference, disturbance, (fused, free_motion, h), q, qd, reports)
        marks.append((0, plant.codes, plant.braked.copy(), plant.mode, mode, False))
    else:
        for k in range(steps + 1):
            time = times[k]
            held_before = plant.held
            control = k % hold == 0
            if watching or (control and float_step is None):
                q_now, qd_now = np.array(q), np.array(qd)
            if watching:
                plant.advance(time, -1 if mode_steps is None else int(np.floor(k / mode_steps + 1e-9)),
                              q_now, qd_now)
                watching = plant.watching              # only an event taken here ends the watch
            if len(plant.reports) > 1:
                config, mode = plant.known(time)
            if control and float_step is None:
                ref = ref_at(k)
                if noise_std > 0:
                    noise = rng.normal(0.0, noise_std, 2 * n)
                    q_seen, qd_seen = q_now + noise[:n], qd_now + noise[n:]
                else:
                    q_seen, qd_seen = q_now, qd_now
                for number, sensor_fault in enumerate(sensor_faults):
                    if not sensor_started[number] and sensor_fault.acts(time):
                        sensor_started[number] = True      # the first corrupted reading: an event
                        plant.events.append(Event(time, sensor_fault.event, sensor_fault.joint))
                    q_seen, qd_seen = sensor_fault.read(time, q_seen, qd_seen)
            if control:
                try:
                    if float_step is not None:
                        command = _torque(*float_step(time, (q, qd, *reference.row(k))), n, time, k,
                                          reports, guarded=True)
                        out = None
                    else:
                        out = controller.step(time, Measurement(q_seen, qd_seen, ref[0], ref[1], ref[2], None,
                                                                None, config, plant.held,
                                                                None if mode < 0 else mode))
                except MeasurementError as exc:
                    raise _refused(time, exc) from None
                if out is not None:
                    command = _torque(out.u, out.status, n, time, k, reports)
                if out is not None and out.brakes is not None:
                    for j in np.flatnonzero(np.asarray(out.brakes, bool) != plant.braked):
                        plant.set_brake(time, int(j), bool(out.brakes[j]))
            elif reference.table is None:
                ref_at(k)                        # tabulate the reference at every sample
            held = plant.held if plant.any_held else None
            if held is not None and (held & ~held_before).any():
                qd = engage_brakes(robot, np.array(q), np.array(qd), held).tolist()
            applied = command if plant.all_actuated else np.where(plant.actuated, command, 0.0).tolist()
            d_start, d_mid, d_end = dist_at(k)
            log_q(q), log_qd(qd), log_tau(applied), log_cmd(command), log_dist(d_start)
            if held is not None:
                if held is not held_last:            # the joints held changed: bind their kernels
                    held_motion, held_torque = _held_dynamics(robot, held)
                    held_last = held
                holding_log[k] = held_torque(q, qd, [a + d for a, d in zip(applied, d_start)])
            signature = (plant.version, plant.mode, mode, config)
            if signature != last_signature:
                marks.append((k, plant.codes, plant.braked.copy(), plant.mode, mode, config != plant.initial))
                last_signature = signature
            if k == steps:
                break
            q, qd, finite = step(free_motion if held is None else held_motion, h, q, qd, applied,
                                 d_start, d_mid, d_end)
            if not finite:
                raise FloatingPointError(f"simulation diverged at t = {time:.4f} s")

    logs = _piecewise_logs(marks, steps + 1)
    q_ref, qd_ref = reference.tables()
    tau = _table(rows["tau"], n)
    commanded = tau.copy() if rows["cmd"] is rows["tau"] else _table(rows["cmd"], n)
    result = Result(t, _table(rows["q"], n), _table(rows["qd"], n), q_ref, qd_ref,
                    tau, commanded, disturbance.log(rows["dist"], n),
                    {**logs, "holding_torque": holding_log, **_status_logs(reports, steps + 1)},
                    tuple(plant.events))
    indexes = {name: INDEXES[name](result, scenario.index_horizon) for name in scenario.indexes}
    return dataclasses.replace(result, indexes={**indexes, "t_r": scenario.index_horizon})


_FLOAT64 = np.dtype(np.float64)


def _refused(time: float, exc: MeasurementError) -> FloatingPointError:
    """The error that ends a run whose controller refused a sample (as a non-finite torque)."""
    return FloatingPointError(f"the controller refused the sample at t = {time:.4f} s: {exc}")


def _torque(u, status: dict, n: int, time: float, k: int, reports: dict,
            guarded: bool = False) -> list[float]:
    """The torque ``u`` the controller commands at sample ``k`` as n floats, its ``status``
    figures recorded in ``reports``; FloatingPointError if it is mis-shaped or not finite.
    ``guarded``: ``u`` comes from a float law's ``GuardedLaw.output_floats``, whose guard has
    checked it finite, and a list of n entries (the floats the law computed) is taken as it is."""
    if guarded and type(u) is list and len(u) == n:
        command = u
    else:
        if type(u) is not np.ndarray or u.dtype is not _FLOAT64:
            u = np.asarray(u, float)
        if u.shape != (n,) or not _all_finite(command := u.tolist()):
            raise FloatingPointError(f"controller returned a non-finite or mis-shaped torque at t = {time:.4f} s")
    if status:
        for name, value in status.items():
            samples, values = reports.setdefault(name, ([], []))
            samples.append(k), values.append(value)
    return command


def _uneventful_loop(float_step, hold: int, steps: int, times: list, reference, disturbance,
                     integrator: tuple, q: list, qd: list, reports: dict) -> dict[str, list]:
    """The loop of :func:`run` when nothing can happen during the run: no fault, mode process,
    brake, held joint, passive joint, noise or sensor fault, a tabulated reference and a
    float-input guarded law (``float_step``, :func:`_float_step`).  The same operations as the
    general loop in the same order, without its per-sample event bookkeeping; returns its
    rows (q, q̇, the applied and commanded torques, the disturbance at each sample).  The
    law receives q and q̇ only after the step's finiteness test (the initial state is the
    reference's finite q0 at rest), so where the reference table is finite the law is
    stepped by ``output_finite_floats`` (:func:`_float_step`)."""
    step, motion, h = integrator
    n = len(q)
    position, velocity, acceleration = reference.columns
    d0, dm, d1 = disturbance.tabulated(len(times))
    qs, qds, commands = [q], [qd], []
    log_q, log_qd, log_command = qs.append, qds.append, commands.append
    command = None
    every = hold == 1                    # the law runs at every sample
    k = 0
    try:
        for k in range(steps + 1):
            if every or k % hold == 0:       # a flag tested, not a remainder taken, per sample
                # the law's list of n floats and no status figures: the command as it is
                # (``_torque`` with ``guarded``), without a call of ``_torque`` per sample
                u, status = float_step(times[k], (q, qd, position[k], velocity[k], acceleration[k]))
                command = u if type(u) is list and len(u) == n and not status else \
                    _torque(u, status, n, times[k], k, reports, guarded=True)
            log_command(command)
            if k == steps:
                break
            q, qd, finite = step(motion, h, q, qd, command, d0[k], dm[k], d1[k])
            if not finite:
                raise FloatingPointError(f"simulation diverged at t = {times[k]:.4f} s")
            log_q(q)
            log_qd(qd)
    except MeasurementError as exc:
        raise _refused(times[k], exc) from None
    return {"q": qs, "qd": qds, "tau": commands, "cmd": commands, "dist": d0}


def _float_step(controller, n: int, finite: bool = False) -> Callable | None:
    """``(t, values) -> (u, status)``, the controller's step on the loop's own lists of floats,
    where the loop may hand it those: a :class:`~runtime.laws.base.GuardedLaw` with
    ``float_inputs`` that reads exactly the joint fields (q, q̇, q^d, q̇^d, q̈^d, n each) and
    keeps the guarded step and its checks (a robot-derived
    :class:`~runtime.laws.base.ExplicitPlantLaw` reads nothing else).  Its ``output_floats``
    without a torque limit (u as the law computed it, no Command built), else the u and
    status of its ``step_floats`` (the clipped command); None where the controller gets a
    :class:`~runtime.laws.base.Measurement`.  ``finite``: the caller hands it only finite
    entries (the event-free loop, :meth:`_ReferenceSamples.finite`), and a law without a
    torque limit is stepped by ``output_finite_floats``, which does not sum them again."""
    cls = type(controller)
    if not (isinstance(controller, GuardedLaw) and controller.float_inputs
            and all(getattr(cls, name) is getattr(GuardedLaw, name) for name in _GUARDED_STEP)
            and (cls._checked is GuardedLaw._checked
                 or (cls._checked is ExplicitPlantLaw._checked and controller.measured is None))
            and controller.inputs == tuple((name, n) for name in JOINT_FIELDS)):
        return None
    if controller.torque_limit is None:
        return controller.output_finite_floats if finite else controller.output_floats

    def clipped(t: float, values: tuple) -> tuple:
        command = controller.step_floats(t, values)
        return command.u, command.status

    return clipped


#: The methods of GuardedLaw's checked step, which a law on the float path must not override.
_GUARDED_STEP = ("step", "step_floats", "output_floats", "output_finite_floats",
                 "_output_checked", "_command")


def _table(rows: list, n: int) -> np.ndarray:
    """The logged ``rows`` (sequences of n floats) as one (len(rows), n) float array, the same
    values as ``np.array(rows)``: one pass over the floats (``np.fromiter``), which takes
    about half the time of ``np.array`` inspecting every row of a 5 001-row log."""
    return np.fromiter(chain.from_iterable(rows), float, len(rows) * n).reshape(len(rows), n)


def _all_finite(values: list[float]) -> bool:
    return all(map(math.isfinite, values))


def _free_dynamics(robot) -> Callable:
    """q̈(q, q̇, τ) on lists of floats with no joint held: the model's unchecked kernel if it
    has one, else its ``forward_dynamics`` on arrays."""
    kernel = getattr(robot, "unchecked_forward_dynamics", None)
    if kernel is not None:
        return kernel
    return lambda q, qd, tau: robot.forward_dynamics(np.array(q), np.array(qd), np.array(tau)).tolist()


def constrained_dynamics(robot, q, qd, tau, held):
    """Motion with the joints of ``held`` locked: the robot's own ``constrained_dynamics``
    when it has one (a closed chain must keep its closure), else the open chain's."""
    own = getattr(robot, "constrained_dynamics", None)
    if own is None:
        return actuation.constrained_dynamics(robot, q, qd, tau, held)
    return own(q, qd, tau, held)


def engage_brakes(robot, q, qd, held):
    """q̇ just after the joints of ``held`` lock: the robot's own ``engage_brakes`` when it
    has one, else the open chain's impulse."""
    own = getattr(robot, "engage_brakes", None)
    return actuation.engage_brakes(robot, q, qd, held) if own is None else own(q, qd, held)


def _held_dynamics(robot, held: np.ndarray) -> tuple[Callable, Callable]:
    """q̈(q, q̇, τ) and the brake torques h(q, q̇, τ) on lists of floats with the joints of
    ``held`` locked (Eq. 6.2): the model's unchecked constrained kernels if it has them, else
    ``constrained_dynamics`` on arrays."""
    motion = getattr(robot, "unchecked_constrained_forward_dynamics", None)
    torque = getattr(robot, "unchecked_holding_torque", None)
    if motion is not None and torque is not None:
        pattern = tuple(map(bool, held))
        return (lambda q, qd, tau: motion(q, qd, tau, pattern),
                lambda q, qd, tau: torque(q, qd, tau, pattern))

    def solve(q, qd, tau):
        return constrained_dynamics(robot, np.array(q), np.array(qd), np.array(tau), held)

    return (lambda q, qd, tau: solve(q, qd, tau).qdd.tolist(),
            lambda q, qd, tau: solve(q, qd, tau).holding.tolist())


def _column_times(t: np.ndarray, n: int) -> np.ndarray:
    """The times ``t`` repeated in n columns, (len(t), n), stored column after column: an
    elementwise formula over per-joint constants of shape (n,) (the quintic reference, the
    Gaussian-windowed sine) then runs every ufunc along the columns' len(t) entries, not
    len(t) times along rows of n, and gives the same numbers (elementwise: the same floats,
    only in another memory order), 2–6× faster than ``t[:, None]`` (docs/performance.md)."""
    return np.asfortranarray(np.broadcast_to(t[:, None], (t.size, n)))


class _ReferenceSamples:
    """The reference at the integration samples: a quintic tabulated once (its formula is
    elementwise, so the table equals the per-sample values exactly), any other per sample."""

    def __init__(self, reference, t: np.ndarray):
        self.reference, self.t = reference, t
        self.table = reference(_column_times(t, reference.q0.size)) \
            if type(reference) is QuinticTrajectory else None
        #: the tabulated positions, velocities and accelerations, each a list of one list of
        #: n floats per sample
        self.columns = None if self.table is None else tuple(x.tolist() for x in self.table)
        self.rows: list[tuple] = []

    def finite(self) -> bool:
        """Whether every tabulated entry is finite (False for a reference not tabulated)."""
        return self.table is not None and all(bool(np.isfinite(x).all()) for x in self.table)

    def row(self, k: int) -> tuple[list, list, list]:
        """The tabulated (position, velocity, acceleration) of sample ``k`` as lists of floats."""
        position, velocity, acceleration = self.columns
        return position[k], velocity[k], acceleration[k]

    def at(self, k: int) -> tuple:
        if self.table is not None:
            position, velocity, acceleration = self.table
            return position[k], velocity[k], acceleration[k]
        sample = self.reference(self.t[k])
        self.rows.append(sample)
        return sample

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference positions and velocities of every sample taken, one row each."""
        if self.table is not None:       # in C order, as the loop's own logs
            return np.ascontiguousarray(self.table[0]), np.ascontiguousarray(self.table[1])
        return np.array([r[0] for r in self.rows]), np.array([r[1] for r in self.rows])


class _DisturbanceSamples:
    """The disturbance torque at the start, middle and end of every RK4 step, as lists.

    A ``GaussianSine`` is evaluated for the whole run in one vectorized call (its formula is
    elementwise); any other callable once per distinct stage time, and broadcast to (n,).
    """

    def __init__(self, disturbance, t: np.ndarray, h: float, n: int):
        self.disturbance, self.t, self.h, self.n = disturbance, t, h, n
        self.zero = [0.0] * n
        self.table = None
        #: the stage-start samples as one (len(t), n) array, where tabulated
        self.start = None
        if type(disturbance) is GaussianSine and disturbance.amplitude.shape in ((1,), (n,)):
            stages = [disturbance(_column_times(times, n)) for times in (t, t + 0.5 * h, t + h)]
            self.table = tuple(x.tolist() for x in stages)
            self.start = np.ascontiguousarray(stages[0])

    def tabulated(self, samples: int) -> tuple[list, list, list]:
        """The three stage tables (``samples`` rows each; zero rows without a disturbance)."""
        if self.table is not None:
            return self.table
        if self.disturbance is None:
            zeros = [self.zero] * samples
            return zeros, zeros, zeros
        return tuple(map(list, zip(*map(self.at, range(samples)))))

    def log(self, rows: list, n: int) -> np.ndarray:
        """The logged stage-start ``rows`` of every sample as one array: the tabulated array
        itself (the same floats as its rows, without converting them back), else
        :func:`_table`."""
        if self.start is not None and len(rows) == len(self.start):
            return self.start
        return _table(rows, n)

    def at(self, k: int) -> tuple[list, list, list]:
        if self.table is not None:
            return self.table[0][k], self.table[1][k], self.table[2][k]
        if self.disturbance is None:
            return self.zero, self.zero, self.zero
        time = self.t[k]
        return tuple(np.broadcast_to(np.asarray(self.disturbance(stage), float), (self.n,)).tolist()
                     for stage in (time, time + 0.5 * self.h, time + self.h))


def _status_logs(reports: dict[str, tuple[list, list]], samples: int) -> dict[str, np.ndarray]:
    """Per status name, each reported value held from its sample to the next report (NaN
    before the first): one ``np.repeat`` per name, linear in the number of reports."""
    logs = {}
    for name, (reported_at, values) in reports.items():
        column = np.full(samples, np.nan)
        column[reported_at[0]:] = np.repeat(np.asarray(values, float).ravel(),
                                            np.diff(reported_at, append=samples))
        logs[name] = column
    return logs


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
