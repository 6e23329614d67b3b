"""What every control law shares: the measurement it reads, the command it returns, its interface."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Protocol

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """One control-period sample: measured joint state, the reference, and what is known of the plant.

    All arrays have shape (n,), radians and radians per second.  ``rho`` and ``rho_dot``
    carry scheduling parameters for LPV laws that are not derived from the joint state.
    ``configuration`` is the actuation the controller has been told of (``'A'`` active,
    ``'P'`` passive, one letter per joint as in the book's AAA, APA, ...: a fault shows up
    here only once it has been detected), ``locked`` which joints are held by a brake, and
    ``mode`` the detected Markov mode (Chap. 6) where the scenario has a mode process.
    """

    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    rho: np.ndarray | None = None
    rho_dot: np.ndarray | None = None
    configuration: str | None = None
    locked: np.ndarray | None = None
    mode: int | None = None


@dataclass(frozen=True)
class Command:
    """What a law returns every control period.

    ``u`` is the joint torque (N m), shape (n,), for robot plants, and the plant input for an
    explicit plant.  ``brakes`` (bool, shape (n,)) engages (True) or releases (False) each
    joint's brake; ``None`` leaves the brakes as they are.  ``status`` holds named scalar
    figures the law reports (the active law of a supervisor, a residual), logged by the
    simulation.
    """

    u: np.ndarray
    brakes: np.ndarray | None = None
    status: Mapping[str, float] = field(default_factory=dict)


class Controller(Protocol):
    """A discrete-time control law run every ``dt`` seconds."""

    dt: float

    def reset(self) -> None:
        """Return to the initial internal state (controller states, parameter estimates)."""

    def step(self, t: float, measurement: Measurement) -> Command:
        """Advance one control period and return the command."""
