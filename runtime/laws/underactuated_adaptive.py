"""Adaptive H∞ control of an underactuated arm, phase by phase (Sects. 5.5.1, 5.5.2, 5.6.4-5.6.5).

Phases.  The adaptive designs control either only free passive joints (q_c passive, driven by
as many remaining active joints q_r, every other joint locked: the book's APA_u of Sect. 5.6.4
with q_c = [q2], q_r = [q1] and joint 3 locked) or only active joints with every passive joint
locked (the arm fully actuated, APA_l).  :func:`adaptive_phases` derives them from
``runtime.underactuated.control_phases`` by locking the controlled active joints of each
passive phase.

Regressor (:class:`PhaseRegressor`).  With the error signals of (5.13), s = T11 q̃_c + T12 q̃̇_c,
v = q̇_c^d − T12⁻¹T11 q̃_c and a = q̈_c^d − T12⁻¹T11 q̃̇_c, the model term the law cancels is

* fully actuated phase: f(x_e) = M_cc a + C_cc v + F_c + G_c = Ȳ θ, the rows q_c of the arm's
  regressor (Property 4.1) with the locked joints at rest;
* passive phase: F̄(x_e) = M̄ a + D̄ v + Ē q̇_r + F̄ + Ḡ of Eqs. (5.21)-(5.22), with
  K = M_rr M_cr⁻¹ and D(q, q̇) chosen so that N̄ = D̄ − ½ dM̄/dt vanishes: the matrix form of
  (5.27)-(5.28), D_rc = ½(Ṁ_rc − Ṁ_rr L), D_cc = ½(Ṁ_cc − Ṁ_cr L), L = M_cr⁻¹M_cc, gives
  D̄ = D_rc − K D_cc = ½ dM̄/dt.  The other blocks only enter through D_rr q̇_r and D_cr q̇_r,
  which D q̇ = C q̇ fixes: Ē q̇_r = (C q̇)_r − K (C q̇)_c − D̄ q̇_c.  So, with w = v − q̇_c,

      F̄(x_e) = [M a_c + ½ Ṁ z + C q̇ + F + G]_r − K [same]_c,   z_c = w, z_r = −L w,

  which needs no division by a velocity (the book's D_11 = (V_1 − D_12 q̇_c2)/q̇_c1 does).
  Every term is linear in the arm's parameters θ once K and L are fixed; they are taken from the
  controller's model (they are ratios of inertias, Eq. 5.21 is not linear in θ), so Ȳ θ0 is
  the nominal F̄_0(x_e) exactly and Ȳ (θ − θ0) is the parameter mismatch at the nominal
  coupling; the coupling's own mismatch stays in d̄ of (5.22), which the H∞ design attenuates.
  Ṁ = C + Cᵀ holds for the Christoffel C of every parameter's inertia matrix, so Ȳ comes from
  the arm's regressor alone: 2 + (number of unlocked joints) regressor evaluations.

Sign.  When only passive joints are controlled M̄ is negative definite (Sect. 5.5.1): the
phase's dynamics in s, (−M̄) ṡ + (−D̄) s = T12(−τ_r + F̄ − δ̄), are those of a fully actuated
arm with inertia −M̄ > 0 and input −τ_r.  With σ = +1 (fully actuated) or −1 (passive phase)
the laws are those of Chapter 4 on that system:

    model-based (5.23):  τ = Ȳ(θ0 + θ̂) − σ T12⁻¹R⁻¹ s,          θ̂̇ = Proj[−σ S⁻¹ȲᵀT12 s]
    neural (5.29):       τ = Ȳθ0 + ΞΘ − σ T12⁻¹(R⁻¹ s + k sgn s), Θ̇ = Proj[−σ Z⁻¹ΞᵀT12 s]

(σ = −1 gives the signs printed in Sect. 5.5), with the projection (4.7), Ξ the networks of
Eq. (4.8) on the controlled joints' x_e = [q̈_c^d; q̇_c^d; q_c^d; q̇_c; q_c] and k = c‖x̃_c‖ of
Eq. (4.12).  θ̂ (one entry per arm parameter, offsets from the nominal) is common to every
phase, so the estimate phase 1 ends with is phase 2's θ̂(0) (Sect. 5.6.4, :func:`hand_over`);
network weights carry over for the joints both phases control.  Estimates are stepped as in
``runtime.laws.adaptive`` (explicit Euler at the control rate, kept in the region).
"""

from __future__ import annotations

import math
from operator import mul

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, MeasurementError
from runtime.laws.adaptive import check_region, clip_to_ball, initial_estimate, projection
from runtime.laws.base import Advance, Measurement
from runtime.laws.game import ErrorTransform, positive_definite, refused_values
from runtime.laws.limits import stored_torque_limit
from runtime.laws.neural import book_hidden_layers
from runtime.laws.underactuated import PhaseLaw, phased_controller, stored_schedule
from runtime.layouts import LAYOUTS
from runtime.underactuated import (ACTIVE_LETTER, COUPLING_RTOL, Phase, SingularCoupling,
                                   control_phases, phase_from_roles, smallest_singular_value,
                                   solve_small)


def adaptive_phases(configuration: str) -> tuple[Phase, ...]:
    """The phases of the adaptive designs (module docstring): each passive phase of
    ``control_phases`` with its controlled active joints locked, then the fully actuated one.

    >>> [p.describe() for p in adaptive_phases("APA")]
    ['APA_u: q_c = [2], q_r = [1], locked [3]', 'APA_l: q_c = [1, 3], q_r = [], locked [2]']
    """
    phases = []
    for p in control_phases(configuration):
        if p.remaining:
            locked = tuple(sorted(set(p.locked) | set(p.controlled) - set(p.free)))
            p = Phase(p.configuration, p.name, p.index, p.free, p.remaining, locked)
        phases.append(p)
    return tuple(phases)


def phase_sign(phase: Phase) -> float:
    """σ of the module docstring: +1 when the phase controls only active joints, −1 when only
    passive ones; ValueError for a phase that mixes them (no adaptive design for it)."""
    passive = [phase.configuration[j] != ACTIVE_LETTER for j in phase.controlled]
    if all(passive) and len(phase.remaining) == len(phase.controlled):
        return -1.0
    if not any(passive) and not phase.remaining:
        return 1.0
    raise ValueError(f"phase {phase.name} ({phase.describe()}) mixes passive and active "
                     f"controlled joints: the adaptive designs need q_c all passive or all "
                     f"active (Sect. 5.5.1)")


class PhaseRegressor:
    """Ȳ(q, q̇, v, a) of one phase (module docstring), shape (n_c, 3n), derived from the
    arm's regressor; its rows are the unlocked active joints' torques.

    Parameters
    ----------
    model : PlanarArm
        The controller's model: its regressor, and its inertias for K and L.
    phase : Phase
        Fully actuated, or controlling only free passive joints.
    """

    def __init__(self, model, phase: Phase):
        self.model, self.phase = model, phase
        self.sign = phase_sign(phase)
        self.n = phase.n
        self.c = np.array(phase.controlled, dtype=np.intp)
        self.r = np.array(phase.remaining, dtype=np.intp)
        self.unlocked = np.array(phase.unlocked, dtype=np.intp)
        self.cc, self.cr = np.ix_(self.c, self.c), np.ix_(self.c, self.r)
        self.rr = np.ix_(self.r, self.r)

    def couplings(self, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K = M_rr M_cr⁻¹ and L = M_cr⁻¹ M_cc of the model's M; SingularCoupling if M_cr
        (Eq. 5.20) is singular."""
        M_cr = mass[self.cr]
        smallest = smallest_singular_value(M_cr)
        if not smallest > COUPLING_RTOL * np.abs(mass).max():
            raise SingularCoupling(f"configuration {self.phase.configuration}, phase "
                                   f"{self.phase.name}: the coupling block M_cr of Eq. (5.20) is "
                                   f"singular (smallest singular value {smallest:.3g})")
        K = solve_small(M_cr.T, mass[self.rr].T).T
        return K, solve_small(M_cr, mass[self.cc])

    def __call__(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Ȳ at joint angles ``q`` and velocities ``qd`` (n,) (0 at the locked joints) and the
        signals v, a (n_c,) of the controlled joints."""
        Y = self.model.regressor
        n = self.n
        v_full, a_full = np.zeros(n), np.zeros(n)
        v_full[self.c], a_full[self.c] = v, a
        if self.sign > 0:
            return Y(q, qd, v_full, a_full)[self.c]
        K, L = self.couplings(self.model.mass_matrix(q))
        zero = np.zeros(n)
        base = Y(q, qd, zero, zero)                                   # F + G per parameter
        coriolis = np.zeros((n, n, base.shape[1]))                    # C_k[:, j] = coriolis[:, j, k]
        for j in self.unlocked:
            e = zero.copy()
            e[j] = 1.0
            coriolis[:, j] = Y(q, qd, e, zero) - base
        w = v - qd[self.c]
        z = zero.copy()
        z[self.c], z[self.r] = w, -L @ w
        m_dot_z = np.einsum("ijk,j->ik", coriolis, z) + np.einsum("jik,j->ik", coriolis, z)
        total = (Y(q, qd, zero, a_full) + 0.5 * m_dot_z
                 + np.einsum("ijk,j->ik", coriolis, qd))              # M a + ½Ṁz + C q̇ + F + G
        return total[self.r] - K @ total[self.c]


class PhaseAdaptiveLaw(PhaseLaw):
    """What the model-based and the neural law of one phase share (module docstring): the
    regressor and sign of the phase, T0 and R of its game design, the estimate and its region.

    Parameters
    ----------
    nominal, phase, durations, setpoint, dt, torque_limit
        As :class:`runtime.laws.underactuated.PhaseLaw`.
    T0 : array_like, shape (2 n_c, 2 n_c)
        Eq. (5.13) of the phase's design.
    R : array_like, shape (n_c, n_c)
        Control weight of the design.
    gain : float or array_like
        S (p × p) or Z of the update law, p the estimate's size.
    M_theta, delta : float
        The region of Eq. (4.7).
    theta0 : array_like, shape (p,)
        The estimate the phase starts from unless one is handed over.
    size : int
        p, the estimate's length.

    Notes
    -----
    The state is [plan; estimate]; a subclass implements :meth:`update` and
    :meth:`handed_over`.  The status reports ``estimate_norm``, the norm of the estimate the
    sample's torque used.
    """

    def __init__(self, nominal, phase: Phase, T0, R, gain, M_theta, delta, theta0, size: int,
                 durations, setpoint, dt: float, torque_limit=None):
        n_c = len(phase.controlled)
        self.regressor = PhaseRegressor(nominal, phase)
        self.sign = self.regressor.sign
        self.transform = ErrorTransform(T0, n_c)
        self.feedback = self.sign * self.transform.T12_inv @ np.linalg.inv(positive_definite("R", R, n_c))
        self.gain_inv = self.sign * np.linalg.inv(positive_definite("gain", gain, size))
        self.M_theta, self.delta = check_region(M_theta, delta)
        self.theta0 = initial_estimate("theta0", theta0, size, self.M_theta + self.delta)
        self.theta_nominal = nominal.parameter_vector()
        self.active = np.array(phase.active, dtype=np.intp)
        self.plan_size = 1 + 2 * n_c
        self.theta_start = self.theta0.copy()
        self.estimate = self.theta0.copy()
        super().__init__(nominal, phase, durations, setpoint, dt, torque_limit)

    def reset(self) -> None:
        """Back to the stored θ(0) (a hand-over comes after the reset)."""
        self.theta_start = self.theta0.copy()
        super().reset()

    def commit(self, state) -> None:
        if state is None:
            super().commit(None)
            self.estimate = self.theta_start.copy()
            return
        plan = state[:self.plan_size]
        super().commit(self.plan if self.plan is not None and np.array_equal(plan, self.plan) else plan)
        self.estimate = state[self.plan_size:]

    def receive(self, previous: "PhaseAdaptiveLaw") -> None:
        """Start from what ``previous`` learnt (:meth:`handed_over`), kept in the region."""
        self.theta_start = clip_to_ball(self.handed_over(previous), self.M_theta + self.delta)
        self.estimate = self.theta_start.copy()

    def handed_over(self, previous: "PhaseAdaptiveLaw") -> np.ndarray:
        """The estimate this phase takes from ``previous`` (a copy)."""
        raise NotImplementedError

    def update(self, m: Measurement, x: dict, Y: np.ndarray, s: np.ndarray):
        """(τ of the unlocked active joints, the estimate after one Euler step of its rate,
        projected (4.7) and kept in the region) for error signals ``x``."""
        raise NotImplementedError

    def stepped(self, phi: np.ndarray) -> np.ndarray:
        """θ̂ + dt Proj[Φ] of Eq. (4.7) for the unconstrained rate ``phi``, pulled back onto
        the ball θ̂ᵀθ̂ ≤ M_θ + δ (``runtime.laws.adaptive``)."""
        return clip_to_ball(self.estimate + self.dt * projection(self.estimate, phi, self.M_theta,
                                                                 self.delta),
                            self.M_theta + self.delta)

    def advance(self, t: float, m: Measurement) -> Advance:
        plan, q_d, qd_d, qdd_d, qd = self.sample(t, m)
        c, tr = self.controlled, self.transform
        q_err, qd_err = m.q[c] - q_d, qd[c] - qd_d
        s = tr.T11 @ q_err + tr.T12 @ qd_err                                      # (5.13)
        x = {"q_err": q_err, "qd_err": qd_err, "q_d": q_d, "qd_d": qd_d, "qdd_d": qdd_d, "qd": qd}
        try:
            Y = self.regressor(m.q, qd, qd_d - tr.lam @ q_err, qdd_d - tr.lam @ qd_err)
        except SingularCoupling as exc:
            raise MeasurementError(str(exc)) from None
        tau_a, estimate = self.update(m, x, Y, s)
        tau = np.zeros(self.phase.n)
        tau[self.active] = tau_a
        status = self.report_reference({"estimate_norm": float(np.sqrt(self.estimate @ self.estimate))},
                                       q_d, qd_d)
        return Advance(tau, np.concatenate([plan, estimate]), status)


class PhaseModelAdaptiveLaw(PhaseAdaptiveLaw):
    """The model-based adaptive H∞ law of one phase, Sect. 5.5.1 (module docstring); θ̂ has
    one entry per parameter of ``nominal.parameter_vector()``."""

    def __init__(self, nominal, phase, T0, R, S, M_theta, delta, theta0, durations, setpoint,
                 dt, torque_limit=None):
        super().__init__(nominal, phase, T0, R, S, M_theta, delta, theta0,
                         nominal.parameter_vector().size, durations, setpoint, dt, torque_limit)

    def handed_over(self, previous):
        return np.array(previous.estimate, dtype=float)

    def update(self, m, x, Y, s):
        tau = Y @ (self.theta_nominal + self.estimate) - self.feedback @ s
        return tau, self.stepped(-self.gain_inv @ (Y.T @ (self.transform.T12 @ s)))


class PhaseNeuralLaw(PhaseAdaptiveLaw):
    """The neural-network adaptive H∞ law of one phase, Sect. 5.5.2 (module docstring): one
    network of Eq. (4.8) per controlled joint (Ξ̄ = [ξ2] in APA_u, Ξ = diag(ξ1, ξ3) in APA_l,
    Eq. 5.29), the book's hidden layers (:func:`runtime.laws.neural.book_hidden_layers`).

    Parameters
    ----------
    neurons, bias_limit : int, float
        Hidden layers of each network (7 and 1.5 in Sect. 4.4.3).
    vsc_gain : float
        c of k(x_e) = c‖x̃_c‖, Eq. (4.12).
    Z : float
        Adaptation weight Z = z I of Eq. (4.10).
    theta0 : float
        Every output weight's initial value.
    Other parameters as :class:`PhaseAdaptiveLaw`.
    """

    def __init__(self, nominal, phase, T0, R, Z, M_theta, delta, theta0, neurons: int,
                 bias_limit: float, vsc_gain: float, durations, setpoint, dt, torque_limit=None):
        n_c = len(phase.controlled)
        self.layers = book_hidden_layers(n_c, int(neurons), float(bias_limit))
        self.vsc_gain = float(vsc_gain)
        if not (np.isfinite(self.vsc_gain) and self.vsc_gain >= 0):
            raise ValueError(f"vsc_gain must be finite and >= 0 (Eq. 4.12), got {vsc_gain!r}")
        if np.ndim(Z) != 0 or np.ndim(theta0) != 0:
            raise ValueError("Z and theta0 of the phased neural law are scalars (Z I, theta0 in every entry)")
        size = n_c * self.layers.neurons
        super().__init__(nominal, phase, T0, R, Z, M_theta, delta, np.full(size, float(theta0)),
                         size, durations, setpoint, dt, torque_limit)
        self._networks, self._neurons = n_c, self.layers.neurons
        self._biases = self.layers.biases[0].tolist()
        self._feedback_rows, self._T12_rows, self._T12_inv_rows = (
            self.feedback.tolist(), self.transform.T12.tolist(), self.transform.T12_inv.tolist())
        self._rate_scale = -self.dt * float(self.gain_inv[0, 0])          # −σ dt / z

    def handed_over(self, previous):
        """This phase's Θ(0) with the blocks of the joints ``previous`` also controlled (and
        with networks of the same size) taken from its final weights."""
        theta = self.theta0.copy()
        p = self.layers.neurons
        if getattr(previous, "layers", None) is None or previous.layers.neurons != p:
            return theta
        for k, joint in enumerate(self.phase.controlled):
            if joint in previous.phase.controlled:
                i = previous.phase.controlled.index(joint)
                theta[k * p:(k + 1) * p] = previous.estimate[i * p:(i + 1) * p]
        return theta

    def update(self, m, x, Y, s):
        """τ of (5.29) and Θ stepped, the networks on floats.  The book's hidden layers give
        every neuron of every network the input ψ = Σ q̃_c + Σ q̃̇_c − Σ q̈_c^d (Eq. 4.11), so
        the p features ζ = tanh(ψ + m) (Eq. 4.8) are those of every network; with Z = z I
        the Euler increment is dt Φ_kj = g_k ζ_j, g_k = −σ dt (T12 s)_k / z, and
        Θᵀ(dt Φ) = Σ_k g_k (ΞΘ)_k; the projection (4.7) makes the step Θ b + dt Φ with
        b = 1 − (ΘᵀΘ − M_θ) Θᵀ(dt Φ) / (δ ΘᵀΘ) at the boundary, then the ball as
        :func:`~runtime.laws.adaptive.clip_to_ball`."""
        p = self._neurons
        q_err, qd_err, sv = x["q_err"].tolist(), x["qd_err"].tolist(), s.tolist()
        psi = sum(q_err) + sum(qd_err) - sum(x["qdd_d"].tolist())                  # (4.11)
        zeta = [math.tanh(psi + bias) for bias in self._biases]                      # (4.8)
        theta = self.estimate.tolist()
        net = [sum(map(mul, zeta, theta[k * p:(k + 1) * p])) for k in range(self._networks)]
        bound = self.sign * self.vsc_gain * math.sqrt(sum(map(mul, q_err, q_err))
                                                      + sum(map(mul, qd_err, qd_err)))  # (4.12)
        signs = [(v > 0) - (v < 0) for v in sv]                       # sgn, 0 at 0 as numpy's
        tau = Y.dot(self.theta_nominal) + np.array([                                 # (5.29)
            d - sum(map(mul, feedback, sv)) - bound * sum(map(mul, inverse, signs))
            for d, feedback, inverse in zip(net, self._feedback_rows, self._T12_inv_rows)])
        rates = [self._rate_scale * sum(map(mul, row, sv)) for row in self._T12_rows]
        outward, norm2 = sum(map(mul, rates, net)), sum(map(mul, theta, theta))
        b = 1.0 - (norm2 - self.M_theta) * outward / (self.delta * norm2) \
            if norm2 > self.M_theta and outward > 0 else 1.0                          # (4.7)
        estimate = [theta[k * p + j] * b + g * z for k, g in enumerate(rates)
                    for j, z in enumerate(zeta)]
        n2, radius2 = sum(map(mul, estimate, estimate)), self.M_theta + self.delta
        if n2 > radius2:
            scale = math.sqrt(radius2 / n2)
            estimate = [e * scale for e in estimate]
        return tau, estimate


def hand_over(previous, following) -> None:
    """The supervisor's hand-off (Sect. 5.6.4): ``following`` starts from ``previous``'s estimate."""
    following.receive(previous)


# ---------------------------------------------------------------------------- artifacts

def unpadded(array: np.ndarray, k: int, shape: tuple[int, ...], where: str) -> np.ndarray:
    """The leading ``shape`` block of phase ``k`` of a NaN-padded per-phase array: finite
    inside, NaN outside (ArtifactError otherwise)."""
    row = np.asarray(array[k], dtype=float)
    block = row[tuple(slice(0, s) for s in shape)]
    rest = row.copy()
    rest[tuple(slice(0, s) for s in shape)] = np.nan
    if not np.all(np.isfinite(block)) or not np.all(np.isnan(rest)):
        raise ArtifactError(f"/{where}: phase {k} must hold a finite {shape} block padded with NaN")
    return block


def stored_adaptive_phases(artifact: Artifact, layout) -> tuple[tuple[Phase, ...], list]:
    """The phases, each of whose q_c is all passive or all active, and their durations (one
    array of n_c per phase) of an adaptive underactuated artifact."""
    config = layout.attr(artifact, "problem/phases", "configuration")
    names = layout.strings(artifact, "problem/phases/names")
    roles = layout.array(artifact, "problem/phases/roles")
    table = layout.array(artifact, "problem/phases/durations")
    with refused_values("/problem/phases"):
        if roles.shape[0] != len(names) or table.shape[0] != len(names):
            raise ValueError(f"{len(names)} names for {roles.shape[0]} roles and {table.shape[0]} "
                             f"duration rows")
        phases = tuple(phase_from_roles(config, name, k, row)
                       for k, (name, row) in enumerate(zip(names, roles)))
        for p in phases:
            phase_sign(p)
    durations = [unpadded(table, k, (len(p.controlled),), "problem/phases/durations")
                 for k, p in enumerate(phases)]
    if any(np.any(d <= 0) for d in durations):
        raise ArtifactError("/problem/phases/durations must be > 0")
    return phases, durations


def _common(artifact: Artifact, kind: str):
    layout = LAYOUTS[kind]
    robot, phases, durations, setpoint = stored_schedule(artifact, layout, stored_adaptive_phases)
    T0, R = layout.array(artifact, "solution/T0"), layout.array(artifact, "solution/R")
    designs = []
    for k, p in enumerate(phases):
        n_c = len(p.controlled)
        designs.append((unpadded(T0, k, (2 * n_c, 2 * n_c), "solution/T0"),
                        unpadded(R, k, (n_c, n_c), "solution/R")))
    a = "problem/adaptation"
    common = dict(M_theta=layout.attr(artifact, a, "M_theta"), delta=layout.attr(artifact, a, "delta"),
                  dt=layout.attr(artifact, "solution", "dt"),
                  torque_limit=stored_torque_limit(artifact, layout, robot.n))
    return layout, robot, phases, durations, setpoint, designs, common


def _supervisor(layout, artifact, laws, phases, setpoint) -> object:
    sc = "problem/schedule"
    handoff = hand_over if layout.attr(artifact, "problem/adaptation", "handoff") else None
    return phased_controller(laws, phases, setpoint, layout.attr(artifact, sc, "position_tolerance"),
                             layout.attr(artifact, sc, "speed_tolerance"), handoff)


def underactuated_adaptive_law(artifact: Artifact):
    """The phased model-based adaptive controller of an ``underactuated_adaptive`` artifact."""
    layout, robot, phases, durations, setpoint, designs, common = _common(artifact, "underactuated_adaptive")
    a = "problem/adaptation"
    S, theta0 = layout.array(artifact, f"{a}/S"), layout.array(artifact, f"{a}/theta0")
    with refused_values("/solution"):
        laws = {p.name: PhaseModelAdaptiveLaw(robot, p, T0, R, S, common["M_theta"], common["delta"],
                                              theta0, durations[k], setpoint, common["dt"],
                                              common["torque_limit"])
                for k, (p, (T0, R)) in enumerate(zip(phases, designs))}
    return _supervisor(layout, artifact, laws, phases, setpoint)


def underactuated_neural_law(artifact: Artifact):
    """The phased neural-network adaptive controller of an ``underactuated_neural`` artifact."""
    layout, robot, phases, durations, setpoint, designs, common = _common(artifact, "underactuated_neural")
    a, net = "problem/adaptation", "problem/network"
    Z, theta0 = layout.attr(artifact, a, "Z"), layout.attr(artifact, a, "theta0")
    neurons, bias_limit = layout.attr(artifact, net, "neurons"), layout.attr(artifact, net, "bias_limit")
    vsc_gain = layout.attr(artifact, net, "vsc_gain")
    with refused_values("/solution"):
        laws = {p.name: PhaseNeuralLaw(robot, p, T0, R, Z, common["M_theta"], common["delta"], theta0,
                                       neurons, bias_limit, vsc_gain, durations[k], setpoint,
                                       common["dt"], common["torque_limit"])
                for k, (p, (T0, R)) in enumerate(zip(phases, designs))}
    return _supervisor(layout, artifact, laws, phases, setpoint)
