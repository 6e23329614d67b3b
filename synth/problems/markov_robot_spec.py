"""The robot form of the MJLS ``model:`` section (``docs/specs.md``): the Markov jump model of
an arm with faults, built by :mod:`synth.problems.markov_robot` (Sects. 6.3 and 6.6.1)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from runtime.underactuated import SingularCoupling, checked_configuration
from synth.problems.markov import ContinuousMarkovModel, MarkovModel
from synth.problems.markov_robot import (EDGES, PADDINGS, DetectorDesign, PhaseDesign, Probabilities, RobotMarkov,
                                         blocks_of, build_matrices, complete_configurations,
                                         continuous_model, linearization_points, padded_gains,
                                         rate_matrix, state_layout, transition_matrix)
from synth.robot_spec import read_robot
from synth.spec import Section

#: Keys of the robot form (their presence, ``robot``, selects it).
ROBOT_KEYS = ("robot", "fault_sequence", "complete", "joint_ranges", "sector", "padding",
              "setpoint", "switching", "phases", "probabilities", "P", "detector", "rates",
              "sensor_noise")


@dataclass(frozen=True)
class _RobotForm:
    """What both robot forms read: the robot-form description and the phases' designs."""

    rm: RobotMarkov
    designs: dict
    sequence: bool


def _robot_form(section: Section, *, padding: bool, proportional: bool) -> _RobotForm:
    """The keys both robot forms share (robot, fault_sequence | complete, joint_ranges, sector,
    setpoint, switching, phases, detector), and ``padding`` where the held model has it;
    ``proportional``: K_D may be left out (zero, Sect. 6.6.3)."""
    robot = read_robot(section)
    n = robot.n
    if section.has("fault_sequence") == section.boolean("complete", False):
        raise section.error("give exactly one of 'fault_sequence' (e.g. [AAA, APA]) and "
                            "'complete: true' (every fault configuration)", "fault_sequence")
    configs = _sequence(section, n) if section.has("fault_sequence") else complete_configurations(n)
    ranges = np.deg2rad(section.matrix("joint_ranges", (n, 2)))
    sector = np.deg2rad(section.number("sector", min=0.0, strict_min=True, unit="deg"))
    try:
        points = linearization_points(ranges, float(sector))
    except ValueError as exc:
        raise section.error(str(exc), "joint_ranges") from None
    pad = section.string("padding", "identity", choices=PADDINGS) if padding else "zero"
    setpoint = section.vector("setpoint", n, degrees=True, unit="deg")
    sw = section.section("switching", optional=True)
    tolerances = (np.deg2rad(sw.number("position_tolerance", 0.5, min=0.0, strict_min=True, unit="deg")),
                  np.deg2rad(sw.number("speed_tolerance", 5.0, min=0.0, strict_min=True, unit="deg/s")))
    sw.finish()
    blocks = blocks_of(configs)
    designs = _designs(section.section("phases"), blocks, proportional)
    block_of, point_of = state_layout(blocks, points.shape[0])
    gains = [padded_gains(b.phase, designs[b.name]) if b.phase is not None
             else (np.zeros((n, n)), np.zeros((n, n))) for b in blocks]
    rm = RobotMarkov(robot, configs, blocks, points, block_of, point_of,
                     np.stack([g[0] for g in gains]), np.stack([g[1] for g in gains]), setpoint,
                     float(tolerances[0]), float(tolerances[1]), pad)
    dt = section.spec.root.number("dt", 1.0, min=0.0, strict_min=True, unit="s")
    if section.has("detector"):
        rm = dataclasses.replace(rm, detector=_detector(section.section("detector"), n, dt))
    return _RobotForm(rm, designs, section.has("fault_sequence"))


def read_robot_model(section: Section, *, disturbance: bool, polytope: bool) -> MarkovModel:
    """The ``model:`` section in its robot form (keys ROBOT_KEYS; ``dt`` is the spec's own).

    The MJLS data: A_i, B_i of (6.5), Q_i = C̃ᵀC̃, R_i = D̃ᵀD̃ of (6.4) (L_i = 0), W_i = B_i
    (a torque disturbance enters as the torque does, as the book's design code takes it)
    where ``disturbance``, and P from ``probabilities`` (Eqs. 6.7–6.8) or given as ``P``.
    A polytope of P is not offered in this form.
    """
    form = _robot_form(section, padding=True, proportional=False)
    rm, n = form.rm, form.rm.robot.n
    N = rm.state_block.size
    if section.has("P"):
        P = section.stochastic_matrix("P", N)
    else:
        P = _generated_P(section.section("probabilities"), rm.configurations, rm.blocks,
                         rm.points.shape[0], n, sequence=form.sequence)
    dt = section.spec.root.number("dt", 1.0, min=0.0, strict_min=True, unit="s")
    section.finish()
    try:
        A, B, Q, R = build_matrices(rm, form.designs, dt)
    except SingularCoupling as exc:
        raise section.error(f"{exc}; move the joint ranges away from it", "joint_ranges") from None
    if not np.all(np.isfinite(A)) or not np.all(np.isfinite(B)):
        raise section.error(f"the discretized model is not finite at dt = {dt:g} s: lower the "
                            "PD gains or dt", "phases")
    L = np.zeros((N, 2 * n, n))
    W = B.copy() if disturbance else None
    return MarkovModel(A, B, Q, R, L, W, P[None], rm.state_names(), robot=rm)


def read_robot_continuous_model(section: Section) -> ContinuousMarkovModel:
    """The ``model:`` section of ``mjls_of`` in its robot form (Sects. 6.6.3, 6.6.5): the keys
    of the held form without ``padding``, ``probabilities`` and ``P`` (the uncontrolled joints
    are zero-padded, ẋ = 0), ``K_D`` optional (zero: the proportional-only pre-compensation
    of Sect. 6.6.3), and

    - ``rates: {within, fault, phase_change}``: Λ of Sect. 6.6.3
      (:func:`synth.problems.markov_robot.rate_matrix`), ``within`` one rate (1/s) or one per
      control phase;
    - ``sensor_noise`` (rad): the weight of the position noise in y.

    The data of (6.12) are :func:`synth.problems.markov_robot.continuous_model`.
    """
    form = _robot_form(section, padding=False, proportional=True)
    rm = form.rm
    rates = section.section("rates")
    within_value = rates.raw("within")
    names = [b.name for b in rm.blocks if b.phase is not None]
    if isinstance(within_value, dict):
        given = rates.section("within")
        within = {name: given.number(name, min=0.0, unit="1/s") for name in names}
        given.finish()
    else:
        within = {name: rates.number("within", min=0.0, unit="1/s") for name in names}
    fault = rates.number("fault", min=0.0, unit="1/s")
    phase_change = rates.number("phase_change", min=0.0, unit="1/s")
    rates.finish()
    noise = section.number("sensor_noise", min=0.0, strict_min=True, unit="rad")
    section.finish()
    Lam = rate_matrix(rm.configurations, rm.blocks, rm.points.shape[0], within, fault,
                      phase_change, sequence=form.sequence)
    try:
        return continuous_model(rm, form.designs, noise, Lam)
    except SingularCoupling as exc:
        raise section.error(f"{exc}; move the joint ranges away from it", "joint_ranges") from None


def _detector(section: Section, n: int, dt: float) -> DetectorDesign:
    """``detector: {eta, lambda, gamma2, dt}`` (Sect. 6.6.2): the filtered torque prediction
    error detector the runtime law runs behind; ``dt`` (s, default the model's) must divide
    the model's dt."""
    eta = section.number("eta", 1.0, min=0.0, strict_min=True)
    lam = section.number("lambda", 10.0, min=0.0, strict_min=True, unit="1/s")
    thresholds = section.vector("gamma2", n, min=0.0, strict_min=True, unit="N m")
    period = section.number("dt", dt, min=0.0, strict_min=True, unit="s")
    ratio = dt / period
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise section.error(f"detector dt {period:g} s does not divide the model's dt {dt:g} s", "dt")
    section.finish()
    return DetectorDesign(eta, lam, thresholds, period)


def _sequence(section: Section, n: int) -> tuple[str, ...]:
    """``fault_sequence``: configurations of n letters, each with more passive joints than the
    one before and every earlier passive joint still passive (AAA, PAA, PAP)."""
    value = section.raw("fault_sequence")
    if not isinstance(value, list) or not value:
        raise section.error("expected a list of configurations", "fault_sequence", "e.g. [AAA, APA]")
    configs = []
    for i, c in enumerate(value):
        try:
            config = checked_configuration(c)
        except ValueError as exc:
            raise section.spec.error(str(exc), section.path + ("fault_sequence", i)) from None
        if len(config) != n:
            raise section.spec.error(f"{config} names {len(config)} joints, the robot has {n}",
                                     section.path + ("fault_sequence", i))
        if configs and not ({j for j, x in enumerate(configs[-1]) if x == "P"}
                            < {j for j, x in enumerate(config) if x == "P"}):
            raise section.spec.error(f"{config} does not add a fault to {configs[-1]}",
                                     section.path + ("fault_sequence", i),
                                     "each configuration keeps the earlier passive joints and adds one")
        configs.append(config)
    return tuple(configs)


def _designs(section: Section, blocks, proportional: bool = False) -> dict:
    """``phases: {AAA: {K_P, K_D, alpha, beta}, APA_u: {...}, ...}``, one entry per control
    phase of the model, or a ``default`` entry for the phases not named (its K_P, K_D
    shorthand must then fit every phase: a scalar or a diagonal list); ``proportional``:
    K_D may be left out (zero)."""
    designs = {}
    for block in blocks:
        if block.phase is None:
            continue
        key = block.name if section.has(block.name) else "default"
        if not section.has(key):
            raise section.error(f"no PD gains for control phase {block.name}", block.name,
                                "K_P, K_D, alpha, beta of every phase (or a 'default')")
        entry = section.section(key)
        size = len(block.phase.controlled)
        K_D = (entry.matrix("K_D", (size, size)) if entry.has("K_D") or not proportional
               else np.zeros((size, size)))
        design = PhaseDesign(entry.matrix("K_P", (size, size)), K_D,
                             entry.number("alpha", min=0.0, strict_min=True),
                             entry.number("beta", min=0.0, strict_min=True))
        entry.finish()
        designs[block.name] = design
    section.finish(also_allowed=("default",))
    return designs


def _generated_P(section: Section, configs, blocks, n_points: int, n: int, *,
                 sequence: bool) -> np.ndarray:
    """``probabilities: {neighbour, edges, fault, phase_change, repair}`` (Eqs. 6.7–6.8)."""
    neighbour = section.number("neighbour", min=0.0, max=0.5)
    edges_value = section.raw("edges", "reflect")
    if isinstance(edges_value, str):
        edges = {b.name: section.string("edges", choices=EDGES) for b in blocks}
    else:
        given = section.section("edges")
        edges = {b.name: given.string(b.name, "reflect", choices=EDGES) for b in blocks}
        given.finish()
    fault = section.vector("fault", n, min=0.0)
    prob = Probabilities(neighbour, edges, fault, section.number("phase_change", min=0.0, max=1.0),
                         section.number("repair", 0.0, min=0.0, max=1.0))
    section.finish()
    try:
        return transition_matrix(configs, blocks, n_points, prob, sequence=sequence)
    except ValueError as exc:
        raise section.error(str(exc)) from None
