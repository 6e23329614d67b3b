"""The simulation loop and the Chapter 2 law as they were before issue 14, the baseline of
``bench_sim.py``: numpy arrays through the loop, the reference and the disturbance evaluated at
every stage, the arm's checked ``forward_dynamics`` (numpy, LU solve), and the computed-torque
law's four products and separate M(q), b(q, q̇) (``PreviousComputedTorque``).
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from runtime.errors import MeasurementError
from runtime.indexes import INDEXES
from runtime.laws.base import Advance, Measurement
from runtime.laws.lti import ComputedTorqueLaw
from runtime.robots.actuation import constrained_dynamics, engage_brakes
from runtime.sim import Result, Scenario, _piecewise_logs, _Plant


class PreviousComputedTorque(ComputedTorqueLaw):
    """The law of ``law`` with the arithmetic of its previous ``advance``."""

    def __init__(self, law: ComputedTorqueLaw):
        super().__init__(law.robot, law.Kp, law.Kd, law.output_scale, law.outer, law.torque_limit)
        self.float_inputs = False                       # step through this class's advance

    def advance(self, t: float, m: Measurement) -> Advance:
        e, e_dot = m.q_ref - m.q, m.qd_ref - m.qd
        outer = self.outer.output(self.outer.state, self.output_scale * e)
        accel = m.qdd_ref + self.Kp @ e + self.Kd @ e_dot - outer.u
        return Advance(self.robot.mass_matrix(m.q) @ accel + self.robot.bias_torque(m.q, m.qd),
                       outer.state)


def previous_run(controller, robot, scenario: Scenario) -> Result:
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


class _NumpyArm:
    """An arm seen through the RobotModel protocol only (no float kernels)."""

    def __init__(self, arm):
        self._arm, self.n = arm, arm.n

    def __getattr__(self, name):
        if name.startswith("unchecked"):
            raise AttributeError(name)
        return getattr(self._arm, name)


def _tree_values(points, rho):
    """PointExpressions.at as it was: every varying entry by Expr.evaluate."""
    env = {name: rho[j:j + 1] for j, name in enumerate(points.names)}
    out = points.constant.copy()
    for i, e in points.varying:
        out[i] = e.evaluate(env)[0]
    return out


def previous_law(law):
    """A copy of ``law`` with the arithmetic it had before issue 14 (None if unchanged):
    the computed-torque law's separate products and numpy model, the LPV laws' tree
    evaluation of their expressions, full plant evaluation for the state-feedback gain and
    the numpy model in the torque of Eq. (3.4); the game law's matrix form of Eqs. (3.7)–(3.8);
    the Chapter 4 laws on numpy arrays."""
    from runtime.laws.adaptive import AdaptiveHinfLaw
    from runtime.laws.game import GameHinfLaw
    from runtime.laws.lpv import LPVOutputFeedbackLaw, LPVStateFeedbackLaw
    from runtime.laws.neural import NeuralHinfLaw
    from runtime.lpv_plant import QuasiLPVPlant
    if isinstance(law, ComputedTorqueLaw):
        return PreviousComputedTorque(law)
    if type(law) is GameHinfLaw:
        old = copy.copy(law)
        old.advance = lambda t, m, law=law: _previous_game_advance(law, m)
        old.float_inputs = False
        return old
    if type(law) in (AdaptiveHinfLaw, NeuralHinfLaw):
        # numpy's arithmetic: the adaptive law's numpy path (PlanarArm.regressor as a matrix),
        # the neural law's as it was (f0 by the torque kernel, the rest on arrays)
        old = copy.copy(law)
        old.float_inputs = False
        if type(law) is NeuralHinfLaw:
            old._written = False                 # Θ an array, as then
            old.advance = lambda t, m, old=old: _previous_neural_advance(old, m)
        old.reset()
        return old
    if not isinstance(law, (LPVStateFeedbackLaw, LPVOutputFeedbackLaw)):
        return None
    old = copy.copy(law)
    old.float_inputs = False
    if isinstance(law.plant, QuasiLPVPlant):
        old.plant = copy.copy(law.plant)
        old.plant.robot = _NumpyArm(law.plant.robot)
    if isinstance(law, LPVStateFeedbackLaw):
        old._constant = None
    else:
        old.system = None                      # the controller matrices and their update
        for name in ("phi", "psi_dpsi"):
            points = copy.copy(getattr(law, name))
            points.at = lambda rho, p=points: _tree_values(p, rho)
            setattr(old, name, points)
    return old


def _previous_game_advance(law, measurement):
    """The game law's step before issue 14: M0, C0 as matrices and a solve (Eqs. 3.7–3.8)."""
    e = law.transform(measurement)
    u = -law.R_inv @ e.s
    q, qd = measurement.q, measurement.qd
    mass = law.nominal.mass_matrix(q)
    coriolis = law.nominal.coriolis_matrix(q, qd)
    correction = np.linalg.solve(mass, u - coriolis @ e.s)
    return Advance(mass @ (e.qdd_r + law.transform.T12_inv @ correction)
                   + law.nominal.bias_torque(q, qd))


def _previous_neural_advance(law, m):
    """The neural law's step before its float path: Eq. (4.10) on arrays, f0 by one call of
    the arm's torque kernel (Eq. 4.3), Θ stepped and kept in the region."""
    from runtime.laws.adaptive import clip_to_ball, projection
    from runtime.laws.neural import extended_state
    n, theta = law.nominal.n, law._weights
    q_err, qd_err = m.q - m.q_ref, m.qd - m.qd_ref
    s = law.transform.T11 @ q_err + law.transform.T12 @ qd_err
    x_err = np.concatenate((q_err, qd_err))
    linear = law._linear @ x_err
    qd_r, qdd_r = m.qd_ref + linear[:n], m.qdd_ref + linear[n:2 * n]
    zeta = law.layers.features(extended_state(m))
    f0 = np.array(law.nominal.unchecked_torque(m.q.tolist(), m.qd.tolist(), qd_r.tolist(),
                                               qdd_r.tolist()))
    bound = law.vsc_gain * np.sqrt(x_err @ x_err)
    torque = (f0 + law.layers.output(zeta, theta) + linear[2 * n:3 * n]
              - bound * (law.transform.T12_inv @ np.sign(s)))
    phi = -law.Z_inv @ law.layers.transpose_output(zeta, linear[3 * n:])
    rate = projection(theta, phi, law.M_theta, law.delta)
    return Advance(torque, clip_to_ball(theta + law.dt * rate, law.M_theta + law.delta))


def previous_float_advance(law: ComputedTorqueLaw, values) -> Advance:
    """The Chapter 2 law's 3-link float step as it was at 866b92c (before the eighth pass):
    ``np.array`` of the 18 floats, one product, ``tolist``, and the arm's list kernel
    ``unchecked_inverse_dynamics``; reads ``law``'s matrices and state, changes nothing."""
    (q1, q2, q3), (w1, w2, w3), (r1, r2, r3), (v1, v2, v3), (a1, a2, a3) = values
    ns = law._states
    stacked = law._folded.dot(np.array(law.outer.state + [
        r1 - q1, r2 - q2, r3 - q3, v1 - w1, v2 - w2, v3 - w3])).tolist()
    c1, c2, c3 = stacked[ns:]
    return Advance(law.robot.unchecked_inverse_dynamics(values[0], values[1], [a1 + c1, a2 + c2, a3 + c3]),
                   stacked[:ns])
