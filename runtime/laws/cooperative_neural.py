"""Neural-network adaptive nonlinear H∞ control of cooperative arms with the squeeze-force
error in the index: Sects. 9.6 and 9.8, Eqs. (9.24)–(9.34), and its underactuated form.

Coordinates θ = [x_o; q_A; q_B] (n(m + 1) = 9 for two 3-link arms), θ̇ = B ẋ_o with
B = [I; D_1⁻¹; …; D_m⁻¹] (``runtime.laws.cooperative_robust``).  The θ-space model of (9.24)
has M_θ = diag(M_o, M_1, …, M_m), C_θ = diag(0, C_1, …, C_m), g_θ = [ḡ_o; g_i + F_i].

With e_o = x_o^d − x_o (the book's sign), the filter (9.25) of the squeeze error

    ė_f = −η e_f − Λ_f E_2ᵀ W̄ᵀ h̃_os,     E_2ᵀ W̄ᵀ h̃_os = −D_blkᵀ E γ̃_s  (this project's signs),

the reference velocity q_r = B (Λ_o e_o + ẋ_o^d) − η E_2 e_f, its derivative
q̇_r = Ḃ (Λ_o e_o + ẋ_o^d) + B (Λ_o ė_o + ẍ_o^d) − η E_2 ė_f, the composite error
s = q_r − B ẋ_o (9.26), the nine networks ζ_k = tanh(W^k x_e + m^k), x_e = [x_o; ẋ_o; q_r; q̇_r]
(9.28)–(9.29), and

    τ_v = F_0 + K s + ΞΘ + k(x_e) sgn(s),  F_0 = M_θ q̇_r + C_θ q_r + g_θ          (9.34)
    Θ̇ = Proj[S⁻¹ Ξᵀ s]                                                            (9.33)

with k(x_e) = c ‖[e_o; ė_o]‖ (Sect. 9.8, c = 2), and optionally sgn(s) replaced by the
boundary layer sat(s/φ) (:func:`switching`, a stated departure from the book).  The motion torque realizes Bᵀ τ_v on the load
through the torque map (9.7) or, with passive joints, (9.12) (``motion_torque``): the
components of τ_v in the null space of Bᵀ are internal forces, so the load sees exactly
M̄ ẍ_o + C̄ ẋ_o + ḡ = Bᵀ τ_v, i.e. the projected error system Bᵀ(M_θ ṡ + C_θ s + K s + ΞΘ +
k sgn s) = 0 of (9.27).

The squeeze terms −W̄ᵀh_os + (ρ/η) W̄ᵀ h̃_os of (9.34) act in the null space of Bᵀ (Bᵀ W̄ᵀ = 0,
which also makes the cross terms of the proof cancel).  With Γ_s computed from the torque of
the previous period (no force sensor in the Measurement), the first term would feed the
measured squeeze back with unit gain one period late; this law commands instead the squeeze
h_os = E γ_s with γ_s = Γ_s^d + (ρ/η) γ̃_s through the squeeze map D_blkᵀ E (which produces
exactly E γ_s), γ̃_s = Γ_s^d − Γ_s on the controlled components and, with passive joints, the
free components solved from τ_ps = 0 (9.44) (``squeeze_command``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, MeasurementError
from runtime.laws.adaptive import check_region, clip_to_ball, initial_estimate, projection
from runtime.laws.base import Advance, Measurement
from runtime.laws.cooperative_control import (SingularConfiguration, measure_squeeze,
                                              squeeze_command, squeeze_joint_map)
from runtime.laws.cooperative_robust import (CooperativeRobustLaw, LoadSpaceModel, jacobian_rate,
                                             stored_setup)
from runtime.robots.closed_chain import K, ClosedChain


@dataclass(frozen=True)
class NeuralGains:
    """Λ_o (3,), Λ_f (n_j,), η, ρ, the diagonal of K (n(m + 1),), S (the matrix S I), the region
    M, δ of the projection, c of k(x_e), the network biases m_i (p,), input weights 1, and the
    width φ of an optional boundary layer (:func:`switching`; 0: the book's sgn)."""

    Lambda_o: np.ndarray
    Lambda_f: np.ndarray
    eta: float
    rho: float
    K: np.ndarray
    S: float
    M_theta: float
    delta: float
    vsc_gain: float
    biases: np.ndarray
    boundary_layer: float = 0.0

    def __post_init__(self):
        for name in ("Lambda_o", "Lambda_f", "K", "biases"):
            value = np.array(getattr(self, name), float)
            if value.ndim != 1 or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be a finite vector")
            if name != "biases" and not np.all(value > 0):
                raise ValueError(f"{name} must be positive (Eqs. 9.25-9.34)")
            object.__setattr__(self, name, value)
        for name in ("eta", "rho", "S"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite positive number, got {value!r}")
            object.__setattr__(self, name, value)
        check_region(self.M_theta, self.delta)
        if not (np.isfinite(self.vsc_gain) and self.vsc_gain >= 0):
            raise ValueError("vsc_gain must be finite and >= 0")
        if not (np.isfinite(self.boundary_layer) and self.boundary_layer >= 0):
            raise ValueError("boundary_layer must be finite and >= 0")


@dataclass(frozen=True)
class ThetaModel:
    """B, Ḃ and the θ-space M_θ, C_θ, g_θ of (9.24) at one (q, q̇)."""

    B: np.ndarray
    B_dot: np.ndarray
    mass: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray


def theta_model(chain: ClosedChain, q, qd, model: LoadSpaceModel) -> ThetaModel:
    """The terms of (9.24) for 3-link arms (module docstring)."""
    size = K * (chain.m + 1)
    B, B_dot = np.zeros((size, K)), np.zeros((size, K))
    mass, coriolis, gravity = np.zeros((size, size)), np.zeros((size, size)), np.zeros(size)
    B[:K] = np.eye(K)
    mass[:K, :K] = np.diag([chain.load.mass, chain.load.mass, chain.load.inertia])
    gravity[1] = chain.load.mass * chain.gravity
    for i, (arm, s, inverse) in enumerate(zip(chain.arms, chain.slices, model.inverses)):
        rows = slice(K + s.start, K + s.stop)
        B[rows] = inverse
        B_dot[rows] = -inverse @ jacobian_rate(chain, i, q[s], qd[s]) @ inverse
        mass[rows, rows] = arm.mass_matrix(q[s])
        coriolis[rows, rows] = arm.coriolis_matrix(q[s], qd[s])
        gravity[rows] = arm.gravity_torque(q[s]) + arm.friction_torque(qd[s])
    return ThetaModel(B, B_dot, mass, coriolis, gravity)


@dataclass(frozen=True)
class NeuralTerms:
    """One evaluation of (9.25)–(9.34): the 9-vectors τ_v, s, q_r, q̇_r, the rates Θ̇ and ė_f,
    the squeeze-error generalized force W̄ᵀ h̃_os (θ-space) and Bᵀ τ_v."""

    tau_v: np.ndarray
    s: np.ndarray
    q_r: np.ndarray
    q_r_dot: np.ndarray
    theta_rate: np.ndarray
    filter_rate: np.ndarray
    squeeze_force: np.ndarray
    wrench: np.ndarray


def features(biases: np.ndarray, x_e: np.ndarray, networks: int) -> np.ndarray:
    """ζ_k of (9.28) with every input weight 1 (Sect. 9.8): tanh(ψ + m_i), ψ = Σ x_e, (networks, p)."""
    return np.tile(np.tanh(x_e.sum() + biases), (networks, 1))


def switching(s: np.ndarray, width: float) -> np.ndarray:
    """sgn(s) of the term k(x_e) sgn(s) of (9.34) for ``width`` 0; otherwise sat(s/φ), φ =
    ``width``, the boundary layer that is this project's departure from (9.34): inside
    |s_i| < φ the term is linear, so the discrete-time law no longer switches between ±k every
    control period (``docs/results.md``, the squeeze chatter of Sect. 9.8)."""
    if width == 0.0:
        return np.sign(s)
    return np.clip(s / width, -1.0, 1.0)


def neural_terms(gains: NeuralGains, tm: ThetaModel, model: LoadSpaceModel, desired,
                 theta: np.ndarray, e_f: np.ndarray, squeeze_joint: np.ndarray) -> NeuralTerms:
    """The law (9.25)–(9.34) at one state (module docstring); ``squeeze_joint`` is
    D_blkᵀ E γ̃_s (n,), the joint torques of the squeeze error."""
    size = tm.B.shape[0]
    e_o, e_o_dot = desired[0] - model.pose, desired[1] - model.rate
    squeeze_force = np.concatenate([np.zeros(K), -squeeze_joint])                 # W̄ᵀ h̃_os
    filter_rate = -gains.eta * e_f - gains.Lambda_f * squeeze_force[K:]          # (9.25)
    E2 = lambda v: np.concatenate([np.zeros(K), v])                              # noqa: E731
    v_r = gains.Lambda_o * e_o + desired[1]
    q_r = tm.B @ v_r - gains.eta * E2(e_f)
    q_r_dot = (tm.B_dot @ v_r + tm.B @ (gains.Lambda_o * e_o_dot + desired[2])
               - gains.eta * E2(filter_rate))
    s = q_r - tm.B @ model.rate                                                   # (9.26)
    F0 = tm.mass @ q_r_dot + tm.coriolis @ q_r + tm.gravity
    zeta = features(gains.biases, np.concatenate([model.pose, model.rate, q_r, q_r_dot]), size)
    net = np.sum(zeta * theta.reshape(zeta.shape), axis=1)                        # ΞΘ (9.29)
    bound = gains.vsc_gain * np.sqrt(e_o @ e_o + e_o_dot @ e_o_dot)
    tau_v = F0 + gains.K * s + net + bound * switching(s, gains.boundary_layer)  # (9.34)
    phi = (zeta * s[:, None]).ravel() / gains.S                                   # S⁻¹Ξᵀs
    theta_rate = projection(theta, phi, gains.M_theta, gains.delta)              # (9.33)
    return NeuralTerms(tau_v, s, q_r, q_r_dot, theta_rate, filter_rate, squeeze_force,
                       tm.B.T @ tau_v)


class _BoundMotion:
    """The motion law at the current Θ, e_f and squeeze error, for ``CooperativeRobustLaw.terms``."""

    def __init__(self, law: "CooperativeNeuralLaw", theta, e_f, squeeze_error):
        self.law, self.theta, self.e_f, self.squeeze_error = law, theta, e_f, squeeze_error
        self.last: NeuralTerms | None = None

    def wrench(self, model: LoadSpaceModel, error, rate_error, desired):
        law = self.law
        joint_map = squeeze_joint_map(model.jacobians, law.basis)
        gamma = squeeze_command(joint_map, law.passive, law.free, self.squeeze_error[~law.free])
        tm = theta_model(law.chain, law.q, law.qd, model)
        self.last = neural_terms(law.gains, tm, model, desired, self.theta, self.e_f, joint_map @ gamma)
        return self.last.wrench, {}


class CooperativeNeuralLaw(CooperativeRobustLaw):
    """τ = τ_mg + τ_s with the neural adaptive H∞ motion law (module docstring).

    Parameters
    ----------
    chain, passive, path, dt, setpoint, free
        As ``CooperativeRobustLaw`` (``path`` may be a ``runtime.laws.cooperative_path.ArcPath``); ``setpoint`` is Γ_s^d.
    gains : NeuralGains
    elbows : tuple of int
        The closed kinematics' branches (for the probe evaluations of the certificate).
    theta0 : array_like, shape (n(m + 1) p,), optional
        Θ(0) (zero if omitted), inside ΘᵀΘ ≤ M.

    The state is [Θ; e_f; last applied torque].
    """

    def __init__(self, chain: ClosedChain, passive, path, dt: float, setpoint, free,
                 gains: NeuralGains, elbows, theta0=None):
        self.gains, self.elbows = gains, tuple(elbows)
        size = K * (chain.m + 1)
        self.networks, self.neurons = size, gains.biases.size
        if gains.K.shape != (size,):
            raise ValueError(f"K has {gains.K.size} entries, expected {size}")
        if gains.Lambda_o.shape != (K,) or gains.Lambda_f.shape != (chain.n,):
            raise ValueError(f"Lambda_o needs {K} entries and Lambda_f {chain.n}")
        self.theta0 = initial_estimate("theta0", theta0, size * self.neurons, gains.M_theta)
        self.q = self.qd = None
        super().__init__(chain, passive, _BoundMotion(self, self.theta0, np.zeros(chain.n),
                                                      np.zeros(len(free))),
                         path, dt, setpoint, np.zeros(len(free)), free)

    def bind(self, theta, e_f, squeeze_error) -> _BoundMotion:
        """Set Θ, e_f and γ̃_s's measured part Γ_s^d − Γ_s for the next :meth:`terms` calls
        (the returned motion holds the last evaluation, ``last``)."""
        self.motion = _BoundMotion(self, np.asarray(theta, float), np.asarray(e_f, float),
                                   np.asarray(squeeze_error, float))
        return self.motion

    def terms(self, t: float, q, qd, gamma_controlled, sample=None):
        """``CooperativeRobustLaw.terms`` with the bound neural motion law at (q, q̇)."""
        self.q, self.qd = np.asarray(q, float), np.asarray(qd, float)
        return super().terms(t, q, qd, gamma_controlled, sample)

    def squeeze_setpoint(self, squeeze_error) -> np.ndarray:
        """γ_s on the controlled components: Γ_s^d + (ρ/η) γ̃_s (module docstring)."""
        return (self.setpoint + self.gains.rho / self.gains.eta * squeeze_error)[~self.free]

    def initial_state(self):
        """[Θ(0); e_f = 0; no torque applied yet] (no squeeze integral: K_i = 0)."""
        return np.concatenate([self.theta0, np.zeros(2 * self.chain.n)])

    @property
    def applied(self) -> np.ndarray:
        return self._state[self.theta0.size + self.chain.n:]

    def advance(self, t: float, m: Measurement) -> Advance:
        n, p = self.chain.n, self.theta0.size
        theta, e_f = self._state[:p], self._state[p:p + n]
        try:
            head = measure_squeeze(self.chain, m.q, m.qd, self.applied)
            error = self.setpoint - head.measured
            motion = self.bind(theta, e_f, error)
            terms = self.terms(t, m.q, m.qd, self.squeeze_setpoint(error), head.sample)
        except (SingularConfiguration, np.linalg.LinAlgError, ValueError) as exc:
            raise MeasurementError(str(exc)) from None
        out = motion.last
        theta = clip_to_ball(theta + self.dt * out.theta_rate, self.gains.M_theta + self.gains.delta)
        e_f = e_f + self.dt * out.filter_rate
        u = terms.total
        return Advance(u, np.concatenate([theta, e_f, u]), dict(zip(self.status_names, head.measured)))


def cooperative_neural_law(artifact: Artifact) -> CooperativeNeuralLaw:
    """The law of a ``cooperative_neural`` artifact; ArtifactError if its values are off."""
    stored = stored_setup(artifact, "cooperative_neural")
    get = lambda path: stored.layout.array(artifact, path)          # noqa: E731
    attr = lambda path, name: float(stored.layout.attr(artifact, path, name))   # noqa: E731
    n = "problem/network"
    try:
        gains = NeuralGains(get(f"{n}/Lambda_o"), get(f"{n}/Lambda_f"), attr(n, "eta"),
                            attr(n, "rho"), get(f"{n}/K"), attr(n, "S"), attr(n, "M_theta"),
                            attr(n, "delta"), attr(n, "vsc_gain"), get(f"{n}/biases"),
                            attr(f"{n}/boundary_layer", "width")
                            if artifact.root.has(f"{n}/boundary_layer") else 0.0)
        return CooperativeNeuralLaw(stored.chain, stored.passive, stored.path, stored.dt,
                                    stored.setpoint, stored.free, gains, stored.elbows,
                                    get(f"{n}/theta0"))
    except ValueError as exc:
        raise ArtifactError(f"cooperative_neural artifact: {exc}") from None
