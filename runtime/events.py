"""Scenario events: actuator faults (at a time or on a condition of the state) and brake commands.

Faults follow the book's classes: a *free* joint loses its actuator and swings, driven only
by the coupling with the other links (the free-swinging fault of Sects. 6.2 and 8.2); a
*locked* joint seizes and is held at rest (the locked-joint fault of Sect. 8.2).  Either way
the joint becomes passive, the P of the book's configuration names (APA, PAA, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.expr import Expr, parse

FAULT_TYPES = ("free", "locked")
_COMPARISONS = (">=", "<=")


@dataclass(frozen=True)
class Condition:
    """``lhs >= rhs`` or ``lhs <= rhs`` over t (s), q1..qn (deg) and qd1..qdn (deg/s).

    The text is split at its one comparison and each side parsed by the safe expression
    language (``runtime.expr``), so a condition can run no code.  Angles are degrees, as
    everywhere in specs.
    """

    text: str
    n: int

    def __post_init__(self):
        found = [op for op in _COMPARISONS if op in self.text]
        if len(found) != 1 or self.text.count(found[0]) != 1:
            raise ValueError(f"condition {self.text!r} must hold exactly one '>=' or '<='")
        lhs, rhs = self.text.split(found[0])
        names = self.variables(self.n)
        object.__setattr__(self, "_sides", (parse(lhs.strip(), names), parse(rhs.strip(), names)))
        object.__setattr__(self, "_sign", 1.0 if found[0] == ">=" else -1.0)

    @staticmethod
    def variables(n: int) -> tuple[str, ...]:
        return ("t", *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in range(n)))

    def holds(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        env = {"t": t, **{f"q{i + 1}": v for i, v in enumerate(np.rad2deg(q))},
               **{f"qd{i + 1}": v for i, v in enumerate(np.rad2deg(qd))}}
        lhs, rhs = (side.evaluate(env) for side in self._sides)
        return bool(self._sign * (lhs - rhs) >= 0.0)


@dataclass(frozen=True)
class ActuatorFault:
    """Joint ``joint`` (0-based) loses its actuator at ``time`` (s), or at the first sample where
    ``condition`` holds; ``type`` is ``'free'`` or ``'locked'`` (module docstring)."""

    joint: int
    type: str
    time: float | None = None
    condition: Condition | None = None

    def __post_init__(self):
        if self.type not in FAULT_TYPES:
            raise ValueError(f"fault type {self.type!r} is not one of {FAULT_TYPES}")
        if (self.time is None) == (self.condition is None):
            raise ValueError("a fault needs exactly one of a time and a condition")
        if self.time is not None and not (np.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"fault time must be a finite time >= 0, got {self.time}")

    def due(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        if self.time is not None:
            return t >= self.time - 1e-12
        return self.condition.holds(t, q, qd)


@dataclass(frozen=True)
class BrakeCommand:
    """The scenario engages (``engage``) or releases joint ``joint``'s brake at ``time`` (s)."""

    joint: int
    time: float
    engage: bool = True

    def __post_init__(self):
        if not (np.isfinite(self.time) and self.time >= 0):
            raise ValueError(f"brake command time must be a finite time >= 0, got {self.time}")


@dataclass(frozen=True)
class Event:
    """Something that happened in a run, for the log: ``what`` at ``time`` to ``joint``."""

    time: float
    what: str
    joint: int


SENSOR_SIGNALS = ("q", "qd")


@dataclass(frozen=True)
class SensorFault:
    """From ``time`` (s) on, the controller reads a wrong value of joint ``joint``'s (0-based)
    ``signal`` (``'q'``, rad, or ``'qd'``, rad/s): the true one plus ``offset``, or, with
    ``stuck``, the constant ``offset`` itself (a sensor frozen at a value).  The plant is not
    affected: only the measurement is (the JPF and JVF of Sect. 8.3)."""

    joint: int
    signal: str
    time: float
    offset: float
    stuck: bool = False

    def __post_init__(self):
        if self.signal not in SENSOR_SIGNALS:
            raise ValueError(f"sensor fault signal {self.signal!r} is not one of {SENSOR_SIGNALS}")
        if not (np.isfinite(self.time) and self.time >= 0 and np.isfinite(self.offset)):
            raise ValueError(f"sensor fault needs a finite time >= 0 and a finite offset, got "
                             f"{self.time}, {self.offset}")

    @property
    def event(self) -> str:
        """The run's event name when the fault starts acting: ``fault_sensor_q`` (a JPF) or
        ``fault_sensor_qd`` (a JVF)."""
        return f"fault_sensor_{self.signal}"

    def acts(self, t: float) -> bool:
        """Whether the fault corrupts the reading at ``t``."""
        return t >= self.time - 1e-12

    def read(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q, q̇) at ``t`` with this fault acting (new arrays when it acts)."""
        if not self.acts(t):
            return q, qd
        q, qd = q.copy(), qd.copy()
        value = q if self.signal == "q" else qd
        value[self.joint] = self.offset if self.stuck else value[self.joint] + self.offset
        return q, qd
