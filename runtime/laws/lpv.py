"""Gridded LPV laws of Sect. 3.4 evaluated online from an ``lpv_sf`` or ``lpv_of`` artifact.

State feedback: u = F(ρ) x with F(ρ) = -(B2ᵀ X(ρ)⁻¹ + C2) (law after Eq. 3.31), X(ρ) =
Σ φ_i(ρ) X_i (3.32) evaluated at every sample from the stored basis strings.

Output feedback: the dynamic controller (3.35), ẋ_K = A_K x_K + B_K y, u = C_K x_K + D_K y,
rebuilt at every sample from X(ρ), Y(ρ) and Ẏ(ρ, ρ̇) by (3.39)–(3.42)
(:func:`runtime.lpv_formulas.of_controller_point`, with what does not depend on ρ, ρ̇
computed at load) and discretized at the control period by the bilinear (Tustin) rule of the
frozen A_K:

    x_K ← (I - h A_K/2)⁻¹ [(I + h A_K/2) x_K + h B_K y].

Forward Euler would be unstable for any controller pole with |λ h| > 2 (the rebuilt A_K can
be fast: it scales with 1/λ_min(X - Y⁻¹)); the bilinear rule maps every stable frozen A_K to
a stable update at any rate, needs only a linear solve (numpy, no matrix exponential), and
agrees with ZOH to second order in h.

Where ρ comes from:

- robot-derived artifacts (``/problem/quasi_lpv``): ρ are error states of Eq. (3.3),
  x̃ = [q - q^d; q̇ - q̇^d]; ρ̇ is the measured velocity error of the scheduled joints.  The
  law returns joint torques by the input definition of Eq. (3.4):
  τ = M0(q)(q̈^d + u) + C0(q, q̇) q̇^d + F0(q̇) + G0(q).  For output feedback y = q^d - q.
- explicit-expression artifacts: ``Measurement.rho`` (and ``rho_dot``) carry ρ, ρ̇, and
  ``Measurement.x`` the plant's state (state feedback) or ``Measurement.y`` its measurement
  (output feedback), each read from ``Measurement.q`` where it is not given; the law returns
  the plant input u.  :meth:`LPVStateFeedbackLaw.control` and
  :meth:`LPVOutputFeedbackLaw.output` offer the same without a Measurement (and without the
  checks of :class:`~runtime.laws.base.GuardedLaw` and the region).

The certified region (:class:`Region`) is the box of ρ spanned by the solve grid and the box
of ρ̇ of the rate bounds; outside it the law refuses the sample or clamps ρ, ρ̇ onto the box,
as the artifact's ``outside_region`` says, and reports ``status["clamped"]`` (0 or 1).  ρ̇ is
checked where the law knows it: always for output feedback, for robot-derived state feedback
on the scheduled position errors (their rate is the measured velocity error); the explicit
state-feedback law does not read ρ̇.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from operator import add, itemgetter, sub
from typing import Callable

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, ExpressionError, MeasurementError
from runtime.expr import compile_point
from runtime.laws.base import JOINT_FIELDS, Advance, ExplicitPlantLaw, GuardedLaw, Measurement
from runtime.laws.game import positive_period
from runtime.laws.limits import stored_torque_limit
from runtime.layout import Layout
from runtime.layouts import LAYOUTS, LPV_STACKS
from runtime.lpv_formulas import (ControllerHat, LPVController, StateFeedbackStep, TustinStep,
                                  combine, fold_matrix, of_constant_terms, of_controller_at,
                                  of_controller_point, quasi_lpv_a, quasi_lpv_block3, sf_gain,
                                  state_feedback_form, tustin_step)
from runtime.lpv_plant import ExpressionBasis, ExpressionPlant, QuasiLPVPlant
from runtime.robots.planar_arm import PlanarArm
from runtime.robots.planar_kernels import constants3
from runtime.stored import robot_from_group
from runtime.underactuated import PhaseLPVPlant

# ---------------------------------------------------------------------------- the laws

def robot_torque(plant: QuasiLPVPlant, m: Measurement, u: np.ndarray) -> np.ndarray:
    """τ = M0(q)(q̈^d + u) + C0(q, q̇) q̇^d + F0(q̇) + G0(q), the input of Eq. (3.4)."""
    robot = plant.robot
    torque = getattr(robot, "unchecked_torque", None)
    if torque is not None:                # the arm's float kernel (runtime.robots.planar_kernels)
        return np.array(torque(m.q.tolist(), m.qd.tolist(), m.qd_ref.tolist(),
                               (m.qdd_ref + u).tolist()))
    return (robot.mass_matrix(m.q) @ (m.qdd_ref + u) + robot.coriolis_matrix(m.q, m.qd) @ m.qd_ref
            + robot.friction_torque(m.qd) + robot.gravity_torque(m.q))


def picker(indexes) -> Callable[[list], tuple]:
    """``pick(x)``: the entries of ``x`` at ``indexes`` as a tuple (an ``itemgetter``, which
    for one index would return the entry itself)."""
    indexes = [int(i) for i in indexes]
    if not indexes:
        return lambda x: ()
    if len(indexes) == 1:
        (i,) = indexes
        return lambda x: (x[i],)
    return itemgetter(*indexes)


#: What a scheduled law may do with a sample outside its certified region.
OUTSIDE_REGION = ("refuse", "clamp")


@dataclass(frozen=True)
class Region:
    """The certified box of a scheduled law and what the law does outside it.

    Attributes
    ----------
    names : tuple of str
        The parameters' names, for messages.
    lower, upper : numpy.ndarray, shape (m,)
        The range of ρ: the solve grid's minimum and maximum of each parameter.
    rate_lower, rate_upper : numpy.ndarray, shape (m,)
        The rate bounds of ρ̇.
    clamp : bool
        Clamp ρ, ρ̇ onto the box (``outside_region: clamp``) instead of refusing the sample.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    rate_lower: np.ndarray
    rate_upper: np.ndarray
    clamp: bool

    def __post_init__(self):
        object.__setattr__(self, "_box", tuple(zip(self.lower.tolist(), self.upper.tolist())))
        object.__setattr__(self, "_rate_box", tuple(zip(self.rate_lower.tolist(),
                                                         self.rate_upper.tolist())))

    def contains(self, rho, rho_dot=None, rate_known=None) -> bool:
        """Whether ρ and the entries of ρ̇ that ``rate_known`` marks (all if None) lie in the
        box, on sequences of floats (the test :meth:`admit` makes, without numpy)."""
        for r, (lower, upper) in zip(rho, self._box):
            if not lower <= r <= upper:
                return False
        if rho_dot is not None:
            for j, (r, (lower, upper)) in enumerate(zip(rho_dot, self._rate_box)):
                if not lower <= r <= upper and (rate_known is None or rate_known[j]):
                    return False
        return True

    def admit(self, rho: np.ndarray, rho_dot: np.ndarray | None, rate_known=None):
        """(ρ, ρ̇, clamped): the values the law is evaluated at.  ``rate_known`` masks the
        entries of ρ̇ that are measured (all if None).  MeasurementError naming the parameter
        and the box if a value lies outside and the region does not clamp."""
        inside = np.less_equal(self.lower, rho) & np.less_equal(rho, self.upper)
        rate_inside = True if rho_dot is None else (
            np.less_equal(self.rate_lower, rho_dot) & np.less_equal(rho_dot, self.rate_upper))
        if rate_known is not None and rho_dot is not None:
            rate_inside = rate_inside | ~rate_known
        if np.logical_and.reduce(inside) and np.logical_and.reduce(rate_inside, axis=None):
            return rho, rho_dot, False
        if not self.clamp:
            if not np.all(inside):
                j = int(np.flatnonzero(~inside)[0])
                raise MeasurementError(
                    f"rho '{self.names[j]}' = {float(rho[j])!r} lies outside the certified range "
                    f"[{float(self.lower[j])!r}, {float(self.upper[j])!r}] (outside_region: refuse)")
            j = int(np.flatnonzero(~rate_inside)[0])
            raise MeasurementError(
                f"rho_dot '{self.names[j]}' = {float(rho_dot[j])!r} lies outside the rate bounds "
                f"[{float(self.rate_lower[j])!r}, {float(self.rate_upper[j])!r}] (outside_region: refuse)")
        rho = np.clip(rho, self.lower, self.upper)
        if rho_dot is not None:
            clipped = np.clip(rho_dot, self.rate_lower, self.rate_upper)
            rho_dot = clipped if rate_known is None else np.where(rate_known, clipped, rho_dot)
        return rho, rho_dot, True


def region_status(region: Region | None, clamped: bool) -> dict:
    """``{"clamped": 0.0 or 1.0}`` for a law with a region, nothing without one."""
    return {} if region is None else {"clamped": float(clamped)}


def _vector(name: str, value, size: int) -> np.ndarray:
    if value is None:
        raise ValueError(f"this LPV law needs Measurement.{name} ({size} values)")
    arr = np.asarray(value, float).reshape(-1)
    if arr.size != size or not np.isfinite(arr).all():
        raise ValueError(f"Measurement.{name} must hold {size} finite values, got {arr.size}")
    return arr


class LPVStateFeedbackLaw(ExplicitPlantLaw, GuardedLaw):
    """u = F(ρ) x of Eq. (3.31)'s law, from stored X_i and basis strings.

    Parameters
    ----------
    plant : callable
        ``(P, m) -> dict`` of the book's state-feedback plant (3.29) (A, B1, B2, C1, C2).
    basis : ExpressionBasis
    X : ndarray, shape (M, n, n)
        Coefficients of Eq. (3.32), plant coordinates.
    state_scaling : ndarray, shape (n,)
        The design's balancing T (see ``runtime.lpv_formulas.sf_gain``).
    dt : float
        Control period (s); the law is static.
    region : Region, optional
        The certified box (module docstring); no check without one.
    torque_limit : ndarray, shape (n,), optional
        |τ_i| ≤ limit_i (N m) of a robot-derived law.
    """

    def __init__(self, plant, basis: ExpressionBasis, X, state_scaling, dt: float,
                 region: Region | None = None, torque_limit=None):
        self.plant, self.basis = plant, basis
        self.X = np.asarray(X, float)
        self.state_scaling = np.asarray(state_scaling, float)
        self.dt = positive_period(dt)
        self.m = len(basis.names)
        self.region, self.torque_limit = region, torque_limit
        if isinstance(plant, QuasiLPVPlant):
            n = plant.robot.n
            self.inputs = tuple((name, n) for name in JOINT_FIELDS)
            self.rho_index = np.array(plant.rho_states)
            self.rate_known = self.rho_index < n      # ρ̇ of a position error is measured
            self.rate_index = np.where(self.rate_known, self.rho_index + n, 0)
        else:
            self.measured = "x"
            self.inputs = (("x", self.X.shape[-1]), ("rho", self.m))
        self._constant = self._constant_gain_terms()
        self.float_inputs = (self._constant is not None and isinstance(plant, QuasiLPVPlant)
                             and hasattr(plant.robot, "unchecked_torque"))
        if self.float_inputs:
            self._rho_of, self._rate_of = picker(self.rho_index), picker(self.rate_index)
            self._rate_known = tuple(self.rate_known.tolist())

    def _constant_gain_terms(self, shortcut: bool = True) -> dict | None:
        """What :func:`~runtime.lpv_formulas.sf_gain` needs that does not depend on ρ, when
        B2, C1 and C2 do not (:func:`plant_split`), and φ compiled at one point; else None.

        ``step`` holds, for u = F(ρ) x without forming F (:meth:`_control`), the coefficients
        of X_D = T X̃ᵀ (X̃ = Σ φ_i X_i / (d dᵀ)) and of H = G_z + G_x X_D over the folded
        weights [1, φ_V] of the varying φ_i (:func:`~runtime.lpv_formulas.fold_matrix`),
        side by side (:class:`~runtime.lpv_formulas.StateFeedbackStep`): one product with the
        weights gives both; where H is constant (and ``shortcut``), X_D alone."""
        split = plant_split(self.plant)
        if split is None:
            return None
        p = state_feedback_form({**split.constant, "A": None})
        d, D12 = self.state_scaling, p["D12"]
        dd, B2 = np.multiply.outer(d, d), p["B2"] / d[:, None]
        DtD_inv, DtC = np.linalg.inv(D12.T @ D12), D12.T @ p["C1"]
        phi = PointExpressions(self.basis.functions, self.basis.names)
        XD = d[None, :, None] * np.swapaxes(self.X, -1, -2) / dd              # T X̃_iᵀ
        XD = np.tensordot(phi.fold().T, np.concatenate([np.zeros((1,) + XD.shape[1:]), XD]),
                          axes=1)                                             # folded weights
        Gz, Gx = -DtD_inv @ B2.T, -DtD_inv @ DtC
        H = Gx @ XD
        H[0] += Gz
        constant_H = shortcut and not np.any(H[1:])
        coeffs = XD.reshape(len(XD), -1)
        if not constant_H:
            coeffs = np.concatenate([coeffs, H.reshape(len(H), -1)], axis=1)
        return {"phi": compile_point(self.basis.functions, self.basis.names),
                "X": self.X.reshape(self.X.shape[0], -1), "dd": dd, "B2": B2, "DtC": DtC,
                "DtD_inv": DtD_inv, "point": phi._point, "constant_H": constant_H,
                "step": StateFeedbackStep(coeffs, H[0].copy() if constant_H else None,
                                          self.X.shape[-1])}

    def _gain(self, rho: np.ndarray) -> np.ndarray:
        """F(ρ) at a checked ρ (m,): sf_gain's arithmetic with its constant terms computed at
        load where the plant allows (``_constant``)."""
        c = self._constant
        if c is None:
            p = state_feedback_form(self.plant(rho[None]))
            phi = self.basis.values(rho[None])
            return sf_gain(p["B2"], combine(phi, self.X), p["C1"], p["D12"], self.state_scaling)[0]
        n = self.X.shape[-1]
        Xs = (np.array(c["phi"](rho.tolist())) @ c["X"]).reshape(n, n) / c["dd"]
        W = np.linalg.solve(Xs, c["B2"])                        # X̃⁻¹ T⁻¹ B2
        return -(c["DtD_inv"] @ (W.T / self.state_scaling + c["DtC"]))

    def _control(self, rho: list, x: list) -> list:
        """u = F(ρ) x on floats without forming F: with X̃ = T⁻¹X(ρ)T⁻¹ and B̃2 = T⁻¹B2,
        F x = −(D12ᵀD12)⁻¹ (B̃2ᵀ X̃⁻ᵀ T⁻¹x + D12ᵀC1 x) (sf_gain's formula) = G_z z + G_x x
        with X_D z = x, X_D = T X̃ᵀ; as x = X_D z, u = H z with H = G_z + G_x X_D.  X_D and H
        are one product of the folded weights with the step's coefficients, then one solve.
        When H does not depend on ρ (``constant_H``; G_x X_D constant, e.g. D12ᵀC1 = 0 as
        in the robot-derived plants) the product gives X_D alone and u = H z."""
        c = self._constant
        return c["step"].control(c["point"](rho), x)

    def advance_floats(self, t: float, values) -> Advance:
        """The robot-derived law on floats: x̃, ρ and the box test in floats, u by
        :meth:`_control`, τ of Eq. (3.4) by the arm's torque kernel."""
        q, qd, q_ref, qd_ref, qdd_ref = values
        x = [*map(sub, q, q_ref), *map(sub, qd, qd_ref)]
        rho, clamped = self._rho_of(x), False
        if self.region is not None:
            rate = self._rate_of(x)
            if not self.region.contains(rho, rate, self._rate_known):
                admitted, _, clamped = self.region.admit(np.array(rho), np.array(rate),
                                                         self.rate_known)
                rho = admitted.tolist()
        u = self._control(rho, x)
        tau = self.plant.robot.unchecked_torque(q, qd, qd_ref, list(map(add, qdd_ref, u)))
        return Advance(tau, status=region_status(self.region, clamped))

    def gain(self, rho) -> np.ndarray:
        """F(ρ), shape (nu, n)."""
        return self._gain(_vector("rho", rho, self.m))

    def control(self, x, rho) -> np.ndarray:
        """u = F(ρ) x (by :meth:`_control`, the step's arithmetic, where the gain's constant
        terms are known)."""
        rho, x = _vector("rho", rho, self.m), np.asarray(x, float)
        if self._constant is None:
            return self._gain(rho) @ x
        return np.array(self._control(rho.tolist(), x.tolist()))

    def advance(self, t: float, measurement: Measurement) -> Advance:
        if self.float_inputs:
            return super().advance(t, measurement)
        m = measurement
        if isinstance(self.plant, QuasiLPVPlant):
            x = np.concatenate([m.q - m.q_ref, m.qd - m.qd_ref])
            rho, clamped = x[self.rho_index], False
            if self.region is not None:
                rho, _, clamped = self.region.admit(rho, x[self.rate_index], self.rate_known)
            u = robot_torque(self.plant, m, self._gain(rho) @ x)
        else:
            rho, clamped = m.rho, False
            if self.region is not None:
                rho, _, clamped = self.region.admit(rho, None)
            u = self.control(m.x, rho)
        return Advance(u, status=region_status(self.region, clamped))


class PointExpressions:
    """Expressions over ``names`` evaluated at one parameter value, the constant ones once."""

    def __init__(self, exprs, names):
        self.names = tuple(names)
        exprs = tuple(exprs)
        self.constant = np.array([0.0 if e.variables else e.evaluate({}) for e in exprs])
        self.varying = tuple((i, e) for i, e in enumerate(exprs) if e.variables)
        self._index = [i for i, _ in self.varying]
        self._point = compile_point([e for _, e in self.varying], self.names)

    def at(self, rho: np.ndarray) -> np.ndarray:
        """The values at ρ (m,): the varying ones by their compiled straight-line code
        (:func:`runtime.expr.compile_point`, equal to their trees' values to rounding)."""
        out = self.constant.copy()
        if self._index:
            out[self._index] = self._point(rho.tolist())
        return out

    def fold(self) -> np.ndarray:
        """:func:`~runtime.lpv_formulas.fold_matrix` of these values as basis weights."""
        return fold_matrix(self.constant, self._index)


@dataclass(frozen=True)
class VaryingA:
    """A(ρ) = A_c + Σ_e α_e(ρ) E_e: its constant part, the entries e = (row, column) that
    depend on ρ, and ``values(rho)`` their α_e on a list of floats, as a list of floats."""

    constant: np.ndarray
    entries: tuple[tuple[int, int], ...]
    values: Callable[[list], list]


@dataclass(frozen=True)
class PlantSplit:
    """A plant of Eq. (3.34) whose only ρ-dependent block is A: the constant blocks, A(ρ),
    and for a robot-derived plant its varying entries (:class:`VaryingA`).

    An explicit-expression plant has no ``a``: its output-feedback law keeps the bilinear
    update of the controller matrices, the arithmetic ``synth.c_lpv_of`` exports.  On
    ``lpv_wu96`` (|A_K| ≈ 8e3, cond Y ≈ 3e5) a one-system step (the earlier 21 × 21 form
    of :class:`~runtime.lpv_formulas.TustinStep`, before its block elimination) differed
    from it by up to 1.7e-12 of the commands, about twice what moving the stored X, Y by one ulp does (measured), which is
    more than the 1e-12 the C export is held to."""

    constant: dict[str, np.ndarray]
    a_at: Callable[[np.ndarray], np.ndarray]
    a: VaryingA | None = None


def _robot_block(plant: QuasiLPVPlant) -> VaryingA:
    """A(ρ) of Eq. (3.4): [[0, I], [0, -M0⁻¹C0]] at the configuration of ρ; the lower-right
    block on floats for a 3-link arm (:func:`~runtime.lpv_formulas.quasi_lpv_block3`)."""
    robot, n = plant.robot, plant.robot.n
    reference, velocity = plant.reference.tolist(), plant.velocity.tolist()
    states = plant.rho_states
    entries = tuple((n + i, n + j) for i in range(n) for j in range(n))
    if isinstance(robot, PlanarArm) and n == 3:
        k = constants3(robot.coupling_matrix.tolist(), robot.gravity_moments.tolist(),
                       robot.viscous_friction.tolist())

        def values(rho):
            x = reference + velocity
            for i, r in zip(states, rho):
                x[i] += r
            return quasi_lpv_block3(k, x[:3], x[3:])
    else:
        def values(rho):
            A = quasi_lpv_a(robot, *plant.configuration(np.array(rho, float)))
            return A[n:, n:].ravel().tolist()
    return VaryingA(np.eye(2 * n, k=n), entries, values)


def plant_split(plant) -> PlantSplit | None:
    """The :class:`PlantSplit` of a robot-derived or expression plant; ``None`` when a block
    other than A depends on ρ (or the plant is another callable)."""
    if isinstance(plant, QuasiLPVPlant):
        return PlantSplit(dict(plant.constants),
                          lambda rho: quasi_lpv_a(plant.robot, *plant.configuration(rho)),
                          _robot_block(plant))
    if isinstance(plant, PhaseLPVPlant):
        return PlantSplit(dict(plant.constant), lambda rho: plant(rho[None])["A"][0])
    if not isinstance(plant, ExpressionPlant):
        return None
    blocks = {k: m for k, m in plant.matrices.items() if k != "A"}
    if any(e.variables for m in blocks.values() for e in m.entries):
        return None
    a, entries = plant.matrices["A"], PointExpressions(plant.matrices["A"].entries, plant.names)
    constant = {k: PointExpressions(m.entries, plant.names).constant.reshape(m.rows, m.cols)
                for k, m in blocks.items()}
    return PlantSplit(constant, lambda rho: entries.at(rho).reshape(a.rows, a.cols))


class LPVOutputFeedbackLaw(ExplicitPlantLaw, GuardedLaw):
    """The dynamic controller (3.35) rebuilt online, bilinear discretization (module docstring).

    For a robot-derived plant (its only ρ-dependent block is A, with known varying entries:
    :func:`plant_split`) the whole step — the controller of (3.39)–(3.42) and its bilinear
    update — is one 2n × 2n linear system whose blocks are linear in weights of ρ, ρ̇ and
    in A(ρ)'s varying entries (:class:`runtime.lpv_formulas.TustinStep`, built here once):
    each sample evaluates the varying basis functions, their gradients that are not
    identically 0 and A(ρ)'s varying entries on floats, forms the weights, and makes two
    coefficient products, one solve and one output product; A_K, B_K, C_K are never formed.
    :meth:`matrices` gives them, by :func:`runtime.lpv_formulas.of_controller_point` where
    only A varies (else by the stacked :func:`runtime.lpv_formulas.of_controller_at`); the
    samples of the other plants update by those matrices.

    Parameters
    ----------
    plant : callable
        ``(P, m) -> dict`` of the plant stacks of Eq. (3.34).
    basis_x, basis_y : ExpressionBasis
        φ_i of X and ψ_i of Y, Eq. (3.43).
    X, Y : ndarray, shapes (Mx, n, n), (My, n, n)
    state_scaling, input_scaling, output_scaling : ndarray
        The design's balanced coordinates.
    gamma : float
        The level the controller is rebuilt for (Eqs. 3.39–3.42).
    hat : ControllerHat or None
        The constant Â_K, B̂_K, Ĉ_K, D_K of the book's variant.
    dt : float
        Control period (s).
    region : Region, optional
        The certified box (module docstring); no check without one.
    torque_limit : ndarray, shape (n,), optional
        |τ_i| ≤ limit_i (N m) of a robot-derived law.
    """

    stateful = True

    def __init__(self, plant, basis_x: ExpressionBasis, basis_y: ExpressionBasis, X, Y,
                 state_scaling, input_scaling, output_scaling, gamma: float,
                 hat: ControllerHat | None, dt: float, region: Region | None = None,
                 torque_limit=None):
        self.plant, self.basis_x, self.basis_y = plant, basis_x, basis_y
        self.X, self.Y = np.asarray(X, float), np.asarray(Y, float)
        self.scalings = tuple(np.asarray(s, float) for s in (state_scaling, input_scaling,
                                                              output_scaling))
        self.gamma, self.hat = float(gamma), hat
        self.dt = positive_period(dt)
        self.m = len(basis_x.names)
        n = self.X.shape[-1]
        self.x_k = np.zeros(n)
        self.eye = np.eye(n)
        split = plant_split(plant)
        self.a_at = None if split is None else split.a_at
        self.terms = None if split is None else of_constant_terms(
            split.constant, self.X, self.Y, *self.scalings, self.gamma, hat)
        self.phi = PointExpressions(basis_x.functions, basis_x.names)
        self.psi_dpsi = PointExpressions(                # ψ, then ∂ψ/∂ρ row-major
            basis_y.functions + tuple(g for row in basis_y.gradients for g in row), basis_y.names)
        self.system = None if split is None or split.a is None else self._system(split.a)
        self.region, self.torque_limit = region, torque_limit
        if isinstance(plant, QuasiLPVPlant):
            self.inputs = tuple((name, plant.robot.n) for name in JOINT_FIELDS)
            self.rho_index = np.array(plant.rho_states)   # position errors (checked at load)
            self._rho_of = picker(self.rho_index)
            self.float_inputs = (self.system is not None
                                 and hasattr(plant.robot, "unchecked_torque"))
        else:
            self.measured = "y"
            self.inputs = (("y", self.scalings[2].size), ("rho", self.m), ("rho_dot", self.m))

    def _system(self, a: VaryingA) -> TustinStep:
        """The step's linear system (:func:`runtime.lpv_formulas.tustin_step`) and the
        compiled point of what its weights need: the varying φ_i, the varying ψ_i and their
        gradients, on floats."""
        phi, psi = self.phi, PointExpressions(self.basis_y.functions, self.basis_y.names)
        grads = [(i, j, g) for i in psi._index for j, g in enumerate(self.basis_y.gradients[i])
                 if g.variables or float(g.evaluate({})) != 0.0]     # ∂ψ_i/∂ρ_j not ≡ 0
        self._weights_point = compile_point(
            [e for _, e in phi.varying] + [e for _, e in psi.varying] + [g for *_, g in grads],
            self.basis_y.names)
        self._sizes = (len(phi._index), len(psi._index))
        self._rate_of = picker([j for _, j, _ in grads])
        self._alpha = a.values
        return tustin_step(self.terms, phi.fold(), psi.fold(), [i for i, *_ in grads],
                           a.constant, a.entries, self.dt)

    def initial_state(self) -> np.ndarray:
        """x_K = 0."""
        return np.zeros(self.X.shape[-1])

    def commit(self, state: np.ndarray) -> None:
        self.x_k = state

    def matrices(self, rho, rho_dot) -> LPVController:
        """(A_K, B_K, C_K, D_K) at one (ρ, ρ̇), each without the leading point axis."""
        return self._matrices(_vector("rho", rho, self.m), _vector("rho_dot", rho_dot, self.m))

    def _matrices(self, rho: np.ndarray, rho_dot: np.ndarray) -> LPVController:
        """:meth:`matrices` at a checked (ρ, ρ̇), float arrays of shape (m,)."""
        if self.terms is not None:
            My = len(self.basis_y.functions)
            psi_dpsi = self.psi_dpsi.at(rho)
            return of_controller_point(self.terms, self.a_at(rho), self.phi.at(rho), psi_dpsi[:My],
                                       psi_dpsi[My:].reshape(My, self.m), rho_dot)
        rho, rho_dot = rho[None], rho_dot[None]
        psi, dpsi = self.basis_y(rho)
        K = of_controller_at(self.plant(rho), self.basis_x.values(rho), psi, dpsi, rho_dot,
                             self.X, self.Y, *self.scalings, self.gamma, self.hat)
        return LPVController(K.AK[0], K.BK[0], K.CK[0], K.DK[0])

    def _solved(self, y: list, rho: list, rho_dot: list) -> tuple[list, list]:
        """(u, x_K⁺) at a checked (ρ, ρ̇), all lists of floats, by the system of
        :attr:`system` (its weights: :func:`~runtime.lpv_formulas.tustin_step`)."""
        values = self._weights_point(rho)
        px, py = self._sizes
        wy = [1.0, *values[px:px + py]]
        pairs = [a * b for a in [1.0, *values[:px]] for b in wy] if px else wy
        x = self.x_k
        return self.system.solve(
            [a * p for a in wy for p in pairs]                            # w_y ⊗ w_x ⊗ w_y
            + [g * r for g, r in zip(values[px + py:], self._rate_of(rho_dot))],  # ∂ψ_i/∂ρ_j ρ̇_j
            self._alpha(rho), x if type(x) is list else x.tolist(), y)

    def update(self, y: np.ndarray, rho, rho_dot) -> Advance:
        """u = C_K x_K + D_K y and x_K advanced one period (nothing is changed)."""
        return self._update(np.asarray(y, float), _vector("rho", rho, self.m),
                            _vector("rho_dot", rho_dot, self.m))

    def _update(self, y: np.ndarray, rho: np.ndarray, rho_dot: np.ndarray) -> Advance:
        """:meth:`update` at a checked (ρ, ρ̇): by :meth:`_solved`, or where there is no
        :attr:`system` by the matrices, x_K⁺ = (I - hA_K/2)⁻¹ [(I + hA_K/2) x_K + h B_K y]."""
        if self.system is not None:
            u, state = self._solved(y.tolist(), rho.tolist(), rho_dot.tolist())
            return Advance(np.array(u), np.array(state))
        K = self._matrices(rho, rho_dot)
        half = 0.5 * self.dt * K.AK
        return Advance(K.CK @ self.x_k + K.DK @ y, np.linalg.solve(
            self.eye - half, (self.eye + half) @ self.x_k + self.dt * (K.BK @ y)))

    def output(self, y, rho, rho_dot) -> np.ndarray:
        """u = C_K x_K + D_K y, then advance x_K one period."""
        out = self.update(np.asarray(y, float), rho, rho_dot)
        self.x_k = out.state
        return out.u

    def advance_floats(self, t: float, values) -> Advance:
        """The robot-derived law on floats: y = q^d - q, ρ, ρ̇ and the box test in floats,
        (u, x_K⁺) by :meth:`_solved`, τ of Eq. (3.4) by the arm's torque kernel."""
        q, qd, q_ref, qd_ref, qdd_ref = values
        y = [*map(sub, q_ref, q)]
        rho, rho_dot, clamped = self._rho_of(list(map(sub, q, q_ref))), \
            self._rho_of(list(map(sub, qd, qd_ref))), False
        if self.region is not None and not self.region.contains(rho, rho_dot):
            admitted, rate, clamped = self.region.admit(np.array(rho), np.array(rho_dot))
            rho, rho_dot = admitted.tolist(), rate.tolist()
        u, state = self._solved(y, rho, rho_dot)
        tau = self.plant.robot.unchecked_torque(q, qd, qd_ref, list(map(add, qdd_ref, u)))
        return Advance(tau, state, region_status(self.region, clamped))

    def advance(self, t: float, measurement: Measurement) -> Advance:
        if self.float_inputs:
            return super().advance(t, measurement)
        m = measurement
        if isinstance(self.plant, QuasiLPVPlant):
            q_err = m.q - m.q_ref
            y, rho, rho_dot = -q_err, q_err[self.rho_index], (m.qd - m.qd_ref)[self.rho_index]
        else:
            y, rho, rho_dot = m.y, m.rho, m.rho_dot
        clamped = False
        if self.region is not None and not self.region.contains(rho.tolist(), rho_dot.tolist()):
            rho, rho_dot, clamped = self.region.admit(rho, rho_dot)
        out = self._update(y, rho, rho_dot)
        u = robot_torque(self.plant, m, out.u) if isinstance(self.plant, QuasiLPVPlant) else out.u
        return Advance(u, out.state, region_status(self.region, clamped))


# ---------------------------------------------------------------------------- from an artifact

@dataclass(frozen=True)
class StoredLPV:
    """What an LPV artifact holds, validated (see ``docs/artifact-format.md``).

    ``plant`` is a :class:`QuasiLPVPlant` (robot-derived) or :class:`ExpressionPlant`;
    ``Y``, ``basis_y``, ``input_scaling``, ``output_scaling`` are ``None`` for ``lpv_sf``.
    """

    names: tuple[str, ...]
    grid: np.ndarray
    rate_bounds: np.ndarray
    plant: object
    basis: ExpressionBasis
    X: np.ndarray
    state_scaling: np.ndarray
    gamma: float
    gamma_opt: float
    backoff: float
    dt: float
    region: Region
    torque_limit: np.ndarray | None
    basis_y: ExpressionBasis | None = None
    Y: np.ndarray | None = None
    input_scaling: np.ndarray | None = None
    output_scaling: np.ndarray | None = None
    hat: ControllerHat | None = None


def _basis(artifact: Artifact, layout: Layout, which: str, names: tuple[str, ...]) -> ExpressionBasis:
    texts = layout.strings(artifact, f"solution/{which}")
    M, m = (int(v) for v in layout.attr(artifact, "solution", f"{which}_grad_shape"))
    if M != len(texts) or m != len(names):
        raise ArtifactError(f"/solution attribute {which}_grad_shape must be [{len(texts)}, "
                            f"{len(names)}]")
    grads = layout.strings(artifact, f"solution/{which}_grad")
    try:
        return ExpressionBasis(texts, names, [grads[i * m:(i + 1) * m] for i in range(M)])
    except ExpressionError as exc:
        raise ArtifactError(f"/solution/{which}: {exc}") from None


def _plant(artifact: Artifact, layout: Layout, names: tuple[str, ...], output_feedback: bool):
    """The robot-derived or the explicit-expression plant model of an LPV artifact."""
    if artifact.root.has("problem/quasi_lpv"):
        robot = robot_from_group(artifact.root.get("problem/robot"))
        rho_states = layout.array(artifact, "problem/quasi_lpv/rho_states")
        if output_feedback and np.any(rho_states >= robot.n):
            raise ArtifactError("output feedback schedules on position errors only")
        try:
            plant = QuasiLPVPlant(robot, rho_states,
                                  layout.array(artifact, "problem/quasi_lpv/reference"),
                                  layout.array(artifact, "problem/quasi_lpv/velocity"),
                                  output_feedback)
        except ValueError as exc:
            raise ArtifactError(f"/problem/quasi_lpv: {exc}") from None
        if plant.names != names:
            raise ArtifactError(f"/problem/rho names {list(names)} do not match the scheduled "
                                f"error states {list(plant.names)}")
        return plant
    matrices = {}
    for key in LPV_STACKS[layout.kind]:
        rows, cols = (int(v) for v in layout.attr(artifact, "problem/plant_expressions",
                                                  f"{key}_shape"))
        texts = layout.strings(artifact, f"problem/plant_expressions/{key}")
        if len(texts) != rows * cols:
            raise ArtifactError(f"/problem/plant_expressions/{key} must hold {rows * cols} "
                                f"strings ({key}_shape = [{rows}, {cols}])")
        matrices[key] = (rows, cols, texts)
    try:
        return ExpressionPlant(names, matrices)
    except ExpressionError as exc:
        raise ArtifactError(f"/problem/plant_expressions: {exc}") from None


def _stored(artifact: Artifact, layout: Layout, output_feedback: bool) -> StoredLPV:
    """What ``lpv_sf`` and ``lpv_of`` artifacts share, checked against ``layout``."""
    layout.check(artifact.root)
    names = layout.strings(artifact, "problem/rho_names")
    grid = layout.array(artifact, "problem/rho")
    rates = layout.array(artifact, "problem/rate_bounds")
    outside = layout.attr(artifact, "problem/synthesis", "outside_region")
    if outside not in OUTSIDE_REGION:
        raise ArtifactError(f"/problem/synthesis attr outside_region is {outside!r}, expected "
                            f"one of {', '.join(OUTSIDE_REGION)}")
    if np.any(rates[:, 0] > rates[:, 1]):
        raise ArtifactError("/problem/rate_bounds must be [lower, upper] with lower <= upper")
    region = Region(names, grid.min(axis=0), grid.max(axis=0), rates[:, 0].copy(),
                    rates[:, 1].copy(), outside == "clamp")
    plant = _plant(artifact, layout, names, output_feedback)
    if artifact.root.has("problem/torque_limit") and not isinstance(plant, QuasiLPVPlant):
        raise ArtifactError("/problem/torque_limit needs a robot (/problem/quasi_lpv)")
    limit = (stored_torque_limit(artifact, layout, plant.robot.n)
             if isinstance(plant, QuasiLPVPlant) else None)
    return StoredLPV(names, grid, rates, plant, _basis(artifact, layout, "basis", names),
                     layout.array(artifact, "solution/X"),
                     layout.array(artifact, "solution/state_scaling"),
                     *(layout.attr(artifact, "solution", k)
                       for k in ("gamma", "gamma_opt", "backoff", "dt")), region, limit)


def stored_lpv_sf(artifact: Artifact) -> StoredLPV:
    """Read and validate an ``lpv_sf`` artifact."""
    return _stored(artifact, LAYOUTS["lpv_sf"], False)


def stored_lpv_of(artifact: Artifact) -> StoredLPV:
    """Read and validate an ``lpv_of`` artifact: the shared part, Y(ρ), the scalings and, for
    the constant-hat variant, Â_K, B̂_K, Ĉ_K, D_K."""
    layout = LAYOUTS["lpv_of"]
    s = _stored(artifact, layout, True)
    hat = None
    if layout.attr(artifact, "problem/synthesis", "constant_hat"):
        hat = ControllerHat(*(layout.array(artifact, f"solution/hat/{m}") for m in "ABCD"))
    return replace(s, basis_y=_basis(artifact, layout, "basis_y", s.names),
                   Y=layout.array(artifact, "solution/Y"),
                   input_scaling=layout.array(artifact, "solution/input_scaling"),
                   output_scaling=layout.array(artifact, "solution/output_scaling"), hat=hat)


def lpv_sf_law(artifact: Artifact) -> LPVStateFeedbackLaw:
    """The law u = F(ρ) x of an ``lpv_sf`` artifact."""
    s = stored_lpv_sf(artifact)
    return LPVStateFeedbackLaw(s.plant, s.basis, s.X, s.state_scaling, s.dt, s.region,
                               s.torque_limit)


def lpv_of_law(artifact: Artifact) -> LPVOutputFeedbackLaw:
    """The controller (3.35) of an ``lpv_of`` artifact."""
    s = stored_lpv_of(artifact)
    return LPVOutputFeedbackLaw(s.plant, s.basis, s.basis_y, s.X, s.Y, s.state_scaling,
                                s.input_scaling, s.output_scaling, s.gamma, s.hat, s.dt,
                                s.region, s.torque_limit)
