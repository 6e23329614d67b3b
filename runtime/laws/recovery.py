"""Sect. 6.2's recovery: the fully actuated controller, the stop, then the control phases.

An underactuated artifact with a ``/problem/nominal`` stage (``runtime.layouts.NOMINAL``) runs
three kinds of law under one supervisor (rule ``runtime.supervisors.after_fault``):

1. ``nominal``: the Chapter 2 computed-torque plus H∞ law (Eqs. 2.3-2.4,
   ``runtime.laws.lti.ComputedTorqueLaw``) on the scenario's reference, while the detected
   configuration is the fully actuated one;
2. ``rest``: from the first sample at which the fault that leaves the arm in the artifact's
   configuration is detected, no torque and every brake engaged (:class:`RestLaw`), until
   every joint is slower than the switching rule's speed tolerance;
3. the control phases of the configuration (``runtime.laws.underactuated``), which plan from
   the state where the arm stopped and take it to the set-point.

The nominal law reports the scenario's reference as ``reference_<j>``,
``reference_velocity_<j>`` (as the phase laws report theirs) and the rest law NaN, so the
phased kinds' L2 covers the stages where a reference is tracked.  Before it runs the
nominal stage, the reader recomputes the fact ``runtime.facts`` checks of an ``hinf``
artifact (:func:`check_nominal_loop`).
"""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact, normalize
from runtime.errors import ArtifactError
from runtime.facts import RADIUS_ATOL, loop_radius, zoh
from runtime.laws.base import Command, Measurement
from runtime.laws.game import refused_values
from runtime.laws.limits import stored_torque_limit
from runtime.laws.lti import ComputedTorqueLaw, DiscreteLTI
from runtime.laws.underactuated import underactuated_game_law, underactuated_lpv_law
from runtime.layouts import LAYOUTS
from runtime.stored import robot_from_group
from runtime.supervisors import Supervisor, after_fault

#: Names of the two stages the recovery adds to the phases' bank.
NOMINAL, REST = "nominal", "rest"


def _reference_status(n: int, q_ref, qd_ref) -> dict:
    status = {f"reference_{j}": float(q_ref[j - 1]) for j in range(1, n + 1)}
    status.update({f"reference_velocity_{j}": float(qd_ref[j - 1]) for j in range(1, n + 1)})
    return status


class NominalStage:
    """The fully actuated law, reporting the reference it tracks (module docstring).

    Parameters
    ----------
    law : ComputedTorqueLaw
        Runs unchanged; its command's torque and brakes are passed on as they are.
    n : int
        Joints.
    """

    def __init__(self, law: ComputedTorqueLaw, n: int):
        self.law, self.n, self.dt = law, n, law.dt

    def reset(self) -> None:
        self.law.reset()

    def step(self, t: float, measurement: Measurement) -> Command:
        command = self.law.step(t, measurement)
        status = _reference_status(self.n, measurement.q_ref, measurement.qd_ref)
        status.update(command.status)
        return Command(command.u, command.brakes, status)


class RestLaw:
    """No torque and every brake engaged: the arm is stopped by its brakes (Sect. 6.2).

    Parameters
    ----------
    n : int
        Joints.
    dt : float
        Control period (s), the bank's.
    """

    def __init__(self, n: int, dt: float):
        self.n, self.dt = n, float(dt)
        self.u = np.zeros(n)
        self.brakes = np.ones(n, bool)
        self.status = _reference_status(n, np.full(n, np.nan), np.full(n, np.nan))

    def reset(self) -> None:
        """The law has no state."""

    def step(self, t: float, measurement: Measurement) -> Command:
        return Command(self.u.copy(), self.brakes.copy(), dict(self.status))


class AtRest:
    """Whether every joint is slower than ``speed_tolerance`` (rad/s)."""

    def __init__(self, speed_tolerance: float):
        self.speed_tolerance = float(speed_tolerance)

    def __call__(self, m: Measurement) -> bool:
        return bool(np.all(np.abs(m.qd) <= self.speed_tolerance))


def nominal_law(artifact: Artifact, layout) -> ComputedTorqueLaw:
    """The computed-torque plus H∞ law of ``/problem/nominal``, ``/solution/nominal``."""
    robot = robot_from_group(artifact.root.get("problem/robot"))
    p, s = "problem/nominal", "solution/nominal"
    outer = DiscreteLTI(*(layout.array(artifact, f"{s}/Kd/{m}") for m in "ABCD"),
                        layout.attr(artifact, f"{s}/Kd", "dt"))
    with refused_values(f"/{p}"):
        return ComputedTorqueLaw(robot, layout.array(artifact, f"{p}/Kp"), layout.array(artifact, f"{p}/Kd"),
                                 layout.attr(artifact, p, "output_scale"), outer,
                                 stored_torque_limit(artifact, layout, robot.n))


def check_nominal_loop(artifact: Artifact, layout) -> None:
    """The fact ``runtime.facts`` checks of an ``hinf`` artifact, for the nominal stage: the
    sampled error plant (2.7)-(2.9) closed with ``/solution/nominal/Kd`` is stable and its
    spectral radius is the certificate's ``nominal_sampled_spectral_radius``."""
    p, s = "problem/nominal", "solution/nominal/Kd"
    Kp, Kd = layout.array(artifact, f"{p}/Kp"), layout.array(artifact, f"{p}/Kd")
    n = Kp.shape[0]
    I, Z = np.eye(n), np.zeros((n, n))
    C = layout.attr(artifact, p, "output_scale") * np.hstack([I, Z])
    with np.errstate(all="ignore"):
        Ad, Bd = zoh(np.block([[Z, I], [-Kp, -Kd]]), np.vstack([Z, I]), layout.attr(artifact, s, "dt"))
        radius = loop_radius(Ad, Bd, C, Z, *(layout.array(artifact, f"{s}/{m}") for m in "ABCD"))
    if not radius < 1:
        raise ArtifactError(f"'/{s}' does not stabilize the sampled plant (spectral radius "
                            f"{radius:.6g} >= 1)")
    certificate = artifact.root.get("certificate") if artifact.root.has("certificate") else None
    stored = None if certificate is None else certificate.attrs.get("nominal_sampled_spectral_radius")
    stored = None if stored is None else normalize(stored)
    number = isinstance(stored, np.ndarray) and stored.ndim == 0 and stored.dtype.kind == "f"
    if not (number and abs(float(stored) - radius) <= RADIUS_ATOL):
        found = f"{float(stored):.9g}" if number else "missing" if stored is None else "not a float"
        raise ArtifactError(f"'/certificate' attr nominal_sampled_spectral_radius is {found}, "
                            f"the stored loop gives {radius:.9g}")


def recovering(artifact: Artifact, layout, phased: Supervisor) -> Supervisor:
    """``phased`` alone, or, with a nominal stage, the supervisor of the module docstring."""
    if not artifact.root.has("problem/nominal"):
        return phased
    n = robot_from_group(artifact.root.get("problem/robot")).n
    nominal_config = layout.attr(artifact, "problem/nominal", "configuration")
    configuration = layout.attr(artifact, "problem/phases", "configuration")
    if nominal_config != "A" * n or configuration == nominal_config:
        raise ArtifactError(f"/problem/nominal attr configuration is {nominal_config!r}: it must be "
                            f"{'A' * n!r} and differ from the phases' {configuration!r}")
    check_nominal_loop(artifact, layout)
    nominal = NominalStage(nominal_law(artifact, layout), n)
    if nominal.dt != phased.dt:
        raise ArtifactError(f"/solution/nominal/Kd attr dt is {nominal.dt}, the phases run every {phased.dt} s")
    speed = layout.attr(artifact, "problem/schedule", "speed_tolerance")
    rule = after_fault(NOMINAL, configuration, REST, AtRest(speed), phased.initial, phased.rule)
    bank = {NOMINAL: nominal, REST: RestLaw(n, phased.dt), **phased.bank}
    return Supervisor(bank, rule, NOMINAL)


def underactuated_game_recovery_law(artifact: Artifact) -> Supervisor:
    """The controller of an ``underactuated_game`` artifact (:func:`recovering`)."""
    return recovering(artifact, LAYOUTS["underactuated_game"], underactuated_game_law(artifact))


def underactuated_lpv_recovery_law(artifact: Artifact) -> Supervisor:
    """The controller of an ``underactuated_lpv`` artifact (:func:`recovering`)."""
    return recovering(artifact, LAYOUTS["underactuated_lpv"], underactuated_lpv_law(artifact))
