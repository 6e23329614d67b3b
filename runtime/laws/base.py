"""What every control law shares: the measurement it reads, the command it returns, its
interface, and the guarded step (:class:`GuardedLaw`) that refuses a bad sample.

The refusal policy, the same for every law: a sample whose time or fields the law cannot use
(wrong type or shape, NaN or inf, time not advancing for a law with state), that lies outside
a scheduled law's certified region (``outside_region: refuse``), or on which the law's own
arithmetic gives a non-finite command or state (e.g. q̇ = 1e200 overflowing C(q, q̇) q̇), raises
:class:`~runtime.errors.MeasurementError` naming the field and the problem, and the law's
internal state (controller state, parameter estimates, previous time) stays exactly as it was.
A law never returns a non-finite command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from itertools import chain
from operator import attrgetter
from typing import Mapping, Protocol

import numpy as np

from runtime.errors import ExpressionError, MeasurementError


@dataclass(frozen=True)
class Measurement:
    """One control-period sample: measured joint state, the reference, and what is known of the plant.

    All arrays have shape (n,), radians and radians per second.  ``rho`` and ``rho_dot``
    carry scheduling parameters for LPV laws that are not derived from the joint state.
    ``configuration`` is the actuation the controller has been told of (``'A'`` active,
    ``'P'`` passive, one letter per joint as in the book's AAA, APA, ...: a fault shows up
    here only once it has been detected), ``locked`` which joints are held by a brake, and
    ``mode`` the detected Markov mode (Chap. 6) where the scenario has a mode process.
    ``y`` and ``x`` are what the law of an explicit plant measures: its outputs y
    (``hinf``, ``h2``, ``lpv_of``) or its state x (``lpv_sf``); such a law falls back to ``q``
    when they are not given (:class:`ExplicitPlantLaw`).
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
    y: np.ndarray | None = None
    x: np.ndarray | None = None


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

    def __init__(self, u, brakes=None, status=None):
        # The fields written into the instance dictionary directly: a third of the cost of
        # the frozen dataclass's generated __init__ (one object.__setattr__ per field), on
        # every step of every law.  ``status`` None means no figures ({}).
        fields = self.__dict__
        fields["u"], fields["brakes"] = u, brakes
        fields["status"] = {} if status is None else status


class Controller(Protocol):
    """A discrete-time control law run every ``dt`` seconds."""

    dt: float

    def reset(self) -> None:
        """Return to the initial internal state (controller states, parameter estimates)."""

    def step(self, t: float, measurement: Measurement) -> Command:
        """Advance one control period and return the command."""


#: The joint-state fields of a :class:`Measurement` a robot law reads, each of shape (n,).
JOINT_FIELDS = ("q", "qd", "q_ref", "qd_ref", "qdd_ref")
FLOAT64 = np.dtype(np.float64)
_NDARRAY = np.ndarray
_isfinite = math.isfinite
_flat = chain.from_iterable


def finite_floats(values) -> bool:
    """Whether every float of the sequence ``values`` is finite.  Their Python sum is finite
    only if every term is (an inf or NaN term makes it inf or NaN, and float addition never
    raises); only when the sum is not finite, e.g. 1e308 + 1e308, are the terms looked at
    one by one."""
    return _isfinite(sum(values)) or all(map(_isfinite, values))


def all_finite(x) -> bool:
    """Whether every entry of ``x`` (an array, or a sequence of floats) is finite: a float64
    vector through :func:`finite_floats` of its entries (no numpy reduction, so no floating
    point warning on inf − inf), anything else by ``numpy.isfinite``."""
    if type(x) is _NDARRAY:
        if x.ndim == 1 and x.dtype is FLOAT64:
            return finite_floats(x.tolist())
        return bool(np.isfinite(x).all())
    if type(x) is list:
        return finite_floats(x)
    return bool(np.isfinite(np.asarray(x, float)).all())


def checked_vector(name: str, value, size: int) -> np.ndarray:
    """``value`` as a float64 array of shape (size,); MeasurementError naming ``name`` if it is
    missing, not real numbers or of another shape (finiteness is checked by the caller)."""
    if type(value) is np.ndarray and value.dtype is FLOAT64:
        array = value
    else:
        if value is None:
            raise MeasurementError(f"{name} is missing, expected {size} values")
        try:
            array = np.asarray(value)
        except ValueError:                      # ragged nested lists
            raise MeasurementError(f"{name} is a ragged {type(value).__name__}, expected "
                                   f"{size} real numbers") from None
        if array.dtype.kind not in "fiu":
            raise MeasurementError(f"{name} is {type(value).__name__} of dtype {array.dtype}, "
                                   f"expected {size} real numbers")
        array = array.astype(np.float64)
    if array.shape != (size,):
        raise MeasurementError(f"{name} has shape {array.shape}, expected ({size},)")
    return array


def refuse_non_finite(names: tuple[str, ...], arrays: tuple[np.ndarray, ...], what: str) -> None:
    """MeasurementError naming the first entry of ``arrays`` that is NaN or inf.  Callers on
    the hot path first test all entries at once and call this only when that fails; the loop
    runs over the arrays only to name the culprit."""
    for name, array in zip(names, arrays):
        bad = np.flatnonzero(~np.isfinite(array))
        if bad.size:
            raise MeasurementError(f"{what}{name}[{bad[0]}] is {float(array[bad[0]])!r}, not finite")


def checked_time(t, stateful: bool, previous: float | None) -> float:
    """``t`` as a finite float; for a law with state also ≥ 0 and strictly after ``previous``
    (its last accepted time, None after a reset)."""
    if type(t) is not float:
        if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, float, np.integer, np.floating)):
            raise MeasurementError(f"t is {type(t).__name__}, expected a real number of seconds")
        t = float(t)
    if not math.isfinite(t):
        raise MeasurementError(f"t is {t!r}, not finite")
    if not stateful:
        return t
    if previous is None and t < 0:
        raise MeasurementError(f"t = {t!r} is negative; a law with state starts at t >= 0")
    if previous is not None and t <= previous:
        raise MeasurementError(f"t = {t!r} does not advance past the previous sample's "
                               f"t = {previous!r}")
    return t


@dataclass(slots=True)
class Advance:
    """What one step computes before anything is committed: the command's ``u``, the law's next
    state (``None`` for a law without state) and its status figures.  (Not frozen: it lives
    for one step, and a frozen dataclass costs about a microsecond more to build.)"""

    u: np.ndarray
    state: np.ndarray | None = None
    status: dict = field(default_factory=dict)


def limited(u: np.ndarray, limit: np.ndarray | None, status: dict) -> Command:
    """The command of ``u`` clipped to ±``limit`` (N m per joint), with ``status["saturated"]``
    the number of joints at the limit; ``u`` as it is without a limit."""
    if limit is None:
        return Command(u, status=status)
    clipped = np.clip(u, -limit, limit)
    return Command(clipped, status={**status,
                                    "saturated": float(np.count_nonzero(np.abs(u) >= limit))})


class GuardedLaw:
    """The step of every law: check the sample, compute into locals, check, then commit.

    A subclass sets ``inputs`` (the Measurement fields it reads, with their lengths),
    ``stateful`` and ``torque_limit`` ((n,) N m, or None), and implements
    :meth:`advance` (the law's arithmetic, changing no attribute), :meth:`initial_state` and
    :meth:`commit`.  A law whose arithmetic runs on Python floats sets ``float_inputs`` and
    implements :meth:`advance_floats` instead: it receives the checked fields as lists of
    floats (no second conversion) and may return ``u`` and the state as lists.

    :meth:`step` refuses, with :class:`~runtime.errors.MeasurementError` and nothing changed,
    a time that is not a finite number (and, for a law with state, one that is negative or
    does not advance), a field of the wrong type or shape or with a NaN or inf, and a
    non-finite command or next state; a stateless law accepts any finite time (it reads only
    the sample).  Fields the law does not read are not checked.
    """

    stateful: bool = False
    torque_limit: np.ndarray | None = None
    float_inputs: bool = False
    _previous_t: float | None = None

    @property
    def inputs(self) -> tuple[tuple[str, int], ...]:
        """(field name, length) of every Measurement field the law reads."""
        return self._inputs

    @inputs.setter
    def inputs(self, inputs) -> None:
        self._inputs = tuple((str(name), int(size)) for name, size in inputs)
        self._names = tuple(name for name, _ in self._inputs)
        self._fields = attrgetter(*self._names) if len(self._names) > 1 else \
            (lambda m, get=attrgetter(self._names[0]): (get(m),))
        self._field_sizes = tuple(size for _, size in self._inputs)
        sizes = {size for _, size in self._inputs}
        self._joint_size = sizes.pop() if self._names == JOINT_FIELDS and len(sizes) == 1 \
            else None

    def advance(self, t: float, m: Measurement) -> Advance:
        """The law's output and next state for one checked sample; must not change ``self``.
        For a law with ``float_inputs``: :meth:`advance_floats` of the fields as floats."""
        if not self.float_inputs:
            raise NotImplementedError
        return self.advance_floats(t, tuple(value.tolist() for value in self._fields(m)))

    def advance_floats(self, t: float, values: tuple[list, ...]) -> Advance:
        """The law's output and next state from the fields of ``inputs`` as lists of floats,
        already checked (a law with ``float_inputs``); must not change ``self``."""
        raise NotImplementedError

    def initial_state(self):
        """The state :meth:`reset` returns to (``None`` for a law without state)."""
        return None

    def commit(self, state) -> None:
        """Take ``state`` (from :meth:`advance` or :meth:`initial_state`) as the law's state."""

    def reset(self) -> None:
        """Return to the initial internal state and forget the previous sample's time."""
        self._previous_t = None
        self.commit(self.initial_state())

    def checked(self, measurement: Measurement) -> Measurement:
        """``measurement`` with the fields the law reads checked (MeasurementError naming the
        field) and converted to float arrays; the same object when nothing needed converting."""
        return self._checked(measurement)[0]

    def _checked(self, measurement: Measurement, ndarray=_NDARRAY, float64=FLOAT64,
                 isfinite=_isfinite, flat=chain.from_iterable, len=len
                 ) -> tuple[Measurement, list[list]]:
        """The checked measurement (:meth:`checked`) and its fields as lists of floats.  (The
        keyword defaults only bind module names as locals for the hot path.)"""
        if type(measurement) is not Measurement and not isinstance(measurement, Measurement):
            raise MeasurementError(f"measurement is {type(measurement).__name__}, expected a "
                                   f"runtime.laws.base.Measurement")
        n = self._joint_size
        if n is not None:                         # the five joint fields, written out
            q, qd, q_ref, qd_ref, qdd_ref = given = self._fields(measurement)
            if (type(q) is ndarray and type(qd) is ndarray and type(q_ref) is ndarray
                    and type(qd_ref) is ndarray and type(qdd_ref) is ndarray
                    and q.dtype is float64 and qd.dtype is float64 and q_ref.dtype is float64
                    and qd_ref.dtype is float64 and qdd_ref.dtype is float64):
                values = [a := q.tolist(), b := qd.tolist(), c := q_ref.tolist(),
                          d := qd_ref.tolist(), e := qdd_ref.tolist()]
                # The shape by the lists' lengths and the sum: ``tolist`` of a float64 array
                # gives floats only for one dimension, lists for two or more (the sum then
                # raises TypeError, as len does on the float of a 0-d array).
                try:
                    if len(a) == n and len(b) == n and len(c) == n and len(d) == n \
                            and len(e) == n:
                        if not isfinite(sum(flat(values))):   # a finite total: all finite
                            refuse_non_finite(self._names, given, "")
                        return measurement, values
                except TypeError:
                    pass
            return self._checked(self._converted(measurement, given))
        given = self._fields(measurement)
        values = []
        append = values.append
        try:        # TypeError: len of a 0-d array's float, the sum of lists (2 or more dims)
            for value, size in zip(given, self._field_sizes):
                if type(value) is not ndarray or value.dtype is not float64 \
                        or len(floats := value.tolist()) != size:
                    break
                append(floats)
            else:
                if not isfinite(sum(flat(values))):  # a finite total: every entry finite
                    refuse_non_finite(self._names, given, "")
                return measurement, values
        except TypeError:
            pass
        return self._checked(self._converted(measurement, given))

    def _converted(self, measurement: Measurement, given) -> Measurement:
        """``measurement`` with the fields the law reads as float64 arrays of their shapes."""
        fields = {name: getattr(measurement, name) for name in Measurement.__dataclass_fields__}
        fields.update((name, checked_vector(name, value, size))
                      for (name, size), value in zip(self._inputs, given))
        return Measurement(**fields)

    def step(self, t: float, measurement: Measurement) -> Command:
        """One control period: the command, or MeasurementError with the state unchanged."""
        if type(t) is not float or not _isfinite(t) or (self.stateful and not (
                (t > self._previous_t) if self._previous_t is not None else t >= 0)):
            t = checked_time(t, self.stateful, self._previous_t)      # names what is wrong
        m, values = self._checked(measurement)
        u, status = self._output_checked(t, m, values)
        return self._command(u, status)

    def step_floats(self, t: float, values: tuple[list, ...]) -> Command:
        """:meth:`step` of a law with ``float_inputs`` on the fields of ``inputs`` given as
        lists of floats of their lengths (the caller guarantees the types and lengths, as
        ``runtime.sim.run`` does for its own state): the time and every entry's finiteness
        are checked, and refused, as by :meth:`step`."""
        u, status = self.output_floats(t, values)
        return self._command(u, status)

    def output_floats(self, t: float, values: tuple[list, ...]) -> tuple[list | np.ndarray, dict]:
        """:meth:`step_floats` up to its :class:`Command`: the checked and committed step's
        unclipped torque u (a list of finite floats where :meth:`advance_floats` gives one,
        else an array) and its status figures.  ``runtime.sim.run`` takes this for a law
        without ``torque_limit``, whose command is u as it is, and so keeps the torque as
        the floats it integrates."""
        if type(t) is not float or not _isfinite(t) or (self.stateful and not (
                (t > self._previous_t) if self._previous_t is not None else t >= 0)):
            t = checked_time(t, self.stateful, self._previous_t)
        if not _isfinite(sum(_flat(values))):          # a finite total: every entry finite
            refuse_non_finite(self._names, tuple(map(np.array, values)), "")
        return self._output_checked(t, None, values)

    def output_finite_floats(self, t: float, values: tuple[list, ...]) -> tuple[list | np.ndarray, dict]:
        """:meth:`output_floats` on fields whose every entry the caller has checked finite,
        as it has checked their types and lengths: the time, the law's arithmetic and what it
        gives are checked, and refused, as by :meth:`output_floats`; the entries are not
        summed again.  For ``runtime.sim.run``'s event-free loop, whose q and q̇ come from
        its integrator's finiteness test (a non-finite state ends the run before the next
        sample) and whose reference rows from a table it has checked finite once."""
        if type(t) is not float or not _isfinite(t) or (self.stateful and not (
                (t > self._previous_t) if self._previous_t is not None else t >= 0)):
            t = checked_time(t, self.stateful, self._previous_t)
        return self._output_checked(t, None, values)

    def _command(self, u, status: dict) -> Command:
        """The command of a checked step's u and status: u as an array, clipped to
        ``torque_limit`` where the law has one (:func:`limited`)."""
        if type(u) is not _NDARRAY:
            u = np.array(u)
        return Command(u, None, status) if self.torque_limit is None else \
            limited(u, self.torque_limit, status)

    def _output_checked(self, t: float, m: Measurement | None, values) -> tuple:
        """The law's arithmetic on a checked sample, the finiteness of what it gives, the
        commit: (u, status), u as the arithmetic gave it."""
        try:
            out = self.advance_floats(t, values) if self.float_inputs else self.advance(t, m)
        except (ArithmeticError, np.linalg.LinAlgError, ExpressionError, RuntimeWarning) as exc:
            # FloatingPointError under np.seterr(all="raise"), RuntimeWarning under warnings
            # as errors; by default numpy only warns of the overflow and the check below
            # refuses.  (No np.errstate here: it slows every ufunc of the law by about 10 %.)
            raise MeasurementError(f"the law's arithmetic failed on this sample: {exc}") from None
        u, state = out.u, out.state
        if type(u) is list and (state is None or type(state) is list):
            # one sum over both lists (the state's from the torque's total): finite only if
            # every term is, and only when it is not are the lists looked at entry by entry
            finite = _isfinite(sum(u) if state is None else sum(state, sum(u))) or (
                finite_floats(u) and (state is None or finite_floats(state)))
        else:
            finite = all_finite(u) and (state is None or all_finite(state))
        if not finite:
            produced = (np.asarray(u, float),) if state is None else \
                (np.asarray(u, float), np.asarray(state, float))
            refuse_non_finite(("u", "state"), produced, "the law's arithmetic gave a non-finite "
                              "result from a finite sample: ")
        if self.stateful:
            self.commit(state)
            self._previous_t = t
        return u, out.status


class ExplicitPlantLaw:
    """Mixin (before :class:`GuardedLaw`) of the laws of explicit plants: ``measured`` names
    the field the law reads, ``"y"`` or ``"x"`` (None: a robot-derived law, nothing done).  A
    measurement that does not give it (the form where ``q`` carried the plant's measurement)
    is read with that field taken from ``q``."""

    measured: str | None = None

    def _checked(self, measurement: Measurement):
        name = self.measured
        if name is not None and isinstance(measurement, Measurement) \
                and getattr(measurement, name) is None:
            measurement = replace(measurement, **{name: measurement.q})
        return super()._checked(measurement)
