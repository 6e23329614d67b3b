"""Hybrid motion and squeeze-force control of cooperative arms with passive joints, Sect. 7.3.

Notation (``runtime.robots.closed_chain``): m arms, k = 3 load coordinates, D_i the load
Jacobian of arm i (ẋ_o = D_i q̇_i, Eq. 7.2), q split into the n_a actuated joints q_a and the
n_p passive ones q_p.

Jacobian Q (Eqs. 7.9–7.17).  With D̄ = [D_1 … D_m] and R̄ = [D_1, −D_2, D_3, …] (signs
(−1)^{i+1}), m ẋ_o = D_a q̇_a + D_p q̇_p (7.10) and R_a q̇_a + R_p q̇_p = 0 for even m (7.12),
= ẋ_o for odd m (7.14).  With R_p⁺ = (R_pᵀR_p)⁻¹R_pᵀ (R_p of full column rank, Assumption 2)

    Q = (1/m)(D_a − D_p R_p⁺ R_a)                         (m even, 7.16)
    Q = (m I − D_p R_p⁺)⁻¹ (D_a − D_p R_p⁺ R_a)            (m odd, 7.17)

and q̇_p = −R_o q̇_a with R_o = R_p⁺ R_a (even) or R_p⁺ (R_a − Q) (odd), so ẋ_o = Q q̇_a (7.15).

Motion control with gravity compensation (7.18)–(7.21): τ_a = τ_M + τ_g + τ_s with
τ_M = Qᵀ (K_p Δx_o + K_v Δẋ_o) and τ_g = w_a − R_oᵀ w_p, w = g(q) + Jᵀ f_o, where f_o is the
end-effector wrench that holds the load's weight b_o = [0, m_o g, 0] without squeezing it
(7.34): f_o,i = J_oi⁻ᵀ b_o / m, so Jᵀ f_o has the blocks D_iᵀ b_o / m.  On the closed chain
q̇ = B ẋ_o (B = [D_1⁻¹; …; D_m⁻¹] for non-redundant arms) with B_p = −R_o B_a and Q B_a = I,
so B_aᵀ τ_M = K_p Δx_o + K_v Δẋ_o (the motion term acts on the load exactly as that wrench at
its centre of mass) and B_aᵀ τ_g = Bᵀ g + b_o, the gravity ḡ of the reduced model (9.8):
gravity is compensated exactly.

Squeeze control (7.36)–(7.39).  The squeeze subspace X_s = ker Wᵀ has the basis
E = [I 0 …; 0 I …; …; −I −I …] (mk × k(m − 1)); the measured squeeze Γ_s are the first m − 1
blocks of h_os (Eq. 7.6), h_os = E Γ_s.  We take A_cᵀ = −E, so (7.36) reads
τ_s = −D_saᵀ A_cᵀ γ_s = (D_blkᵀ E γ_s)_a, and the joint torques D_blkᵀ E γ_s change the squeeze
by E γ_s and not the motion (Eq. 7.7).  The passive joints impose the n_p constraints (7.37)
(D_blkᵀ E γ_s)_p = 0: of the k(m − 1) components of γ_s, the ``free`` ones (n_p of them) are
solved from the others (7.38), the controlled ones follow the integral law (7.39)
γ_sc = Γ_scd + K_i ∫ (Γ_scd − Γ_sc) dt.

Measured squeeze.  The law has no force sensor in its :class:`Measurement`; like the book's
``fs_est`` of the previous sample, it computes h from its closed-chain model, the measured
(q, q̇) and the torque it applied over the last period (``ClosedChain.constrained_motion``),
and Γ_s from h by Eq. (7.6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, MeasurementError
from runtime.laws.base import Advance, GuardedLaw, Measurement
from runtime.layouts import LAYOUTS
from runtime.robots.closed_chain import K, ChainSample, ClosedChain
from runtime.stored import robot_from_group
from runtime.trajectory import QuinticTrajectory

#: The smallest accepted σ_min/σ_max of R_p (Assumption 2) and of the squeeze constraint block.
RANK_RTOL = 1e-6
#: Names of the squeeze components of one block [f_x, f_y, η].
SQUEEZE_COMPONENTS = ("fx", "fy", "eta")


class SingularConfiguration(ValueError):
    """R_p is rank-deficient (Assumption 2 of Sect. 7.3), or the passive joints leave no
    solution of (7.37) for the free squeeze components, at the configuration named."""


def configuration_name(chain: ClosedChain, passive: np.ndarray) -> str:
    """The book's naming of an actuation, one letter per joint and arms separated by '_'
    (joints 2 and 3 of arm A and 1 of arm B passive: ``APP_PAA``)."""
    return "_".join("".join("P" if passive[j] else "A" for j in range(s.start, s.stop))
                    for s in chain.slices)


@dataclass(frozen=True)
class SqueezeMeasurement:
    """The start of a control period of the squeeze-controlled laws (Sects. 7.3, 8.3, 9.4,
    9.6): the chain ``sample`` at the measured (q, q̇) with the torque applied over the last
    period and the squeeze Γ_s = ``measured`` it gives (Eq. 7.6, module docstring)."""

    sample: ChainSample
    measured: np.ndarray


def measure_squeeze(chain: ClosedChain, q, qd, applied) -> SqueezeMeasurement:
    """:class:`SqueezeMeasurement` at (q, q̇) with the torque ``applied`` (the kinematics and
    the constrained dynamics once per period)."""
    sample = chain.sample(q, qd, applied)
    return SqueezeMeasurement(sample, chain.measured_squeeze(sample))


@dataclass(frozen=True)
class SqueezeHead(SqueezeMeasurement):
    """:class:`SqueezeMeasurement` and the squeeze ``integral`` advanced by the period."""

    integral: np.ndarray


class SqueezeIntegralLaw(GuardedLaw):
    """What the laws with the integral squeeze control γ_sc = Γ_sc^d + K_i ∫ (Γ_sc^d − Γ_sc) dt
    (Eqs. 7.39, 8.26, 9.16) share: the state [∫ (Γ_s^d − Γ_s) dt on the controlled components,
    shape (k (m − 1),); the torque applied over the last period, shape (n,)], both zero at the
    start, and the head of each period (:meth:`squeeze_head`).  Subclasses set ``chain``,
    ``setpoint`` (Γ_s^d), ``free`` (the components not integrated) and ``dt`` (s)."""

    stateful = True

    def initial_state(self):
        """The squeeze integral and the last applied torque, both zero."""
        return np.zeros(self.free.size + self.chain.n)

    def commit(self, state) -> None:
        self._state = state

    @property
    def applied(self) -> np.ndarray:
        """The torque applied over the last period (N m, shape (n,))."""
        return self._state[self.free.size:]

    def squeeze_head(self, q, qd, tau=None) -> SqueezeHead:
        """Γ_s measured at (q, q̇) with the torque ``tau`` (default :attr:`applied`) and the
        integral advanced by one period of forward Euler on the controlled components."""
        m = measure_squeeze(self.chain, q, qd, self.applied if tau is None else tau)
        error = np.where(self.free, 0.0, self.setpoint - m.measured)
        return SqueezeHead(m.sample, m.measured, self._state[:self.free.size] + self.dt * error)

    @property
    def status_names(self) -> tuple[str, ...]:
        """The logged measured squeeze Γ_s: ``squeeze_fx``, ``squeeze_fy``, ``squeeze_eta``
        (arm 1's block; ``squeeze2_fx``… for the next blocks of more than two arms)."""
        return tuple(f"squeeze{'' if b == 0 else b + 1}_{c}" for b in range(self.chain.m - 1)
                     for c in SQUEEZE_COMPONENTS)


@dataclass(frozen=True)
class CooperativeJacobians:
    """The matrices of Eqs. (7.10)–(7.20) at one configuration.

    Attributes
    ----------
    D : list of numpy.ndarray
        D_i, shape (k, n_i) each.
    Q : numpy.ndarray, shape (k, n_a)
        ẋ_o = Q q̇_a, Eqs. (7.15)–(7.17).
    R_o : numpy.ndarray, shape (n_p, n_a)
        q̇_p = −R_o q̇_a (the R_o of Eq. 7.20).
    rank_ratio : float
        σ_min/σ_max of R_p (inf without passive joints).
    """

    D: list
    Q: np.ndarray
    R_o: np.ndarray
    rank_ratio: float


@dataclass(frozen=True)
class ActuationIndices:
    """The index arrays of one actuation, computed once: the ``active`` and ``passive`` joints
    and the column signs (−1)^{i+1} of arm i that turn D̄ into R̄ (Eqs. 7.10–7.14)."""

    active: np.ndarray
    passive: np.ndarray
    signs: np.ndarray

    @classmethod
    def of(cls, chain: ClosedChain, passive: np.ndarray) -> "ActuationIndices":
        signs = np.concatenate([np.full(s.stop - s.start, 1.0 if i % 2 == 0 else -1.0)
                                for i, s in enumerate(chain.slices)])
        return cls(np.flatnonzero(~passive), np.flatnonzero(passive), signs)


def cooperative_jacobians(chain: ClosedChain, q, passive: np.ndarray) -> CooperativeJacobians:
    """Q and R_o of Eqs. (7.15)–(7.17) at ``q`` for the ``passive`` joints (bool, shape (n,)).

    Raises
    ------
    SingularConfiguration
        If R_p is rank-deficient (σ_min/σ_max below :data:`RANK_RTOL`), naming the actuation
        and the load pose.
    """
    terms = chain.arm_kinematics(q)
    return jacobians_from(chain, [t.jacobian for t in terms], np.array([t.pose for t in terms]),
                          ActuationIndices.of(chain, np.asarray(passive, bool)))


def jacobians_from(chain: ClosedChain, D: list, poses: np.ndarray,
                   indices: ActuationIndices) -> CooperativeJacobians:
    """:func:`cooperative_jacobians` from the load Jacobians D_i and load poses L_i (shape
    (m, 3), for the error message) already evaluated, with the actuation's index arrays."""
    m = chain.m
    D_bar = np.hstack(D)
    R_bar = D_bar * indices.signs
    D_a, R_a = D_bar[:, indices.active], R_bar[:, indices.active]
    if indices.passive.size == 0:
        return CooperativeJacobians(D, D_a / m, np.zeros((0, D_a.shape[1])), np.inf)
    D_p, R_p = D_bar[:, indices.passive], R_bar[:, indices.passive]
    sigma = np.linalg.svd(R_p, compute_uv=False)
    ratio = float(sigma[-1] / max(sigma[0], np.finfo(float).tiny))
    if not ratio > RANK_RTOL:
        pose = poses.mean(axis=0)
        passive = np.zeros(chain.n, bool)
        passive[indices.passive] = True
        raise SingularConfiguration(
            f"R_p is rank-deficient (σ_min/σ_max = {ratio:.3g}) for configuration "
            f"{configuration_name(chain, passive)} at load pose [{pose[0]:.4f} m, {pose[1]:.4f} m, "
            f"{np.rad2deg(pose[2]):.2f} deg] (Assumption 2 of Sect. 7.3)")
    R_p_pinv = np.linalg.solve(R_p.T @ R_p, R_p.T)                  # R_p⁺, full column rank
    reduced = D_a - D_p @ (R_p_pinv @ R_a)
    if m % 2 == 0:
        Q = reduced / m                                             # Eq. (7.16)
        R_o = R_p_pinv @ R_a
    else:
        Q = np.linalg.solve(m * np.eye(K) - D_p @ R_p_pinv, reduced)    # Eq. (7.17)
        R_o = R_p_pinv @ (R_a - Q)
    return CooperativeJacobians(D, Q, R_o, ratio)


def squeeze_basis(m: int) -> np.ndarray:
    """E, shape (m k, k (m − 1)): h_os = E Γ_s, Γ_s the first m − 1 blocks of h_os."""
    basis = np.zeros((m * K, (m - 1) * K))
    for i in range(m - 1):
        basis[i * K:(i + 1) * K, i * K:(i + 1) * K] = np.eye(K)
        basis[(m - 1) * K:, i * K:(i + 1) * K] = -np.eye(K)
    return basis


def squeeze_joint_map(D: list, basis: np.ndarray) -> np.ndarray:
    """D_blkᵀ E, shape (n, k (m − 1)): the joint torques of a squeeze γ_s, Eqs. (7.7), (7.36)."""
    return np.vstack([d.T @ basis[i * K:(i + 1) * K] for i, d in enumerate(D)])


def squeeze_command(joint_map: np.ndarray, passive: np.ndarray, free: np.ndarray,
                    controlled_values: np.ndarray) -> np.ndarray:
    """γ_s with its controlled components (``~free``) set to ``controlled_values`` and the
    free ones solved from the passive joints' constraints (7.37)–(7.38).

    Raises
    ------
    SingularConfiguration
        If the constraint block of the free components is singular.
    """
    gamma = np.zeros(free.size)
    gamma[~free] = controlled_values
    if passive.any():
        block = joint_map[passive]
        square = block[:, free]
        sigma = np.linalg.svd(square, compute_uv=False)
        if not sigma[-1] > RANK_RTOL * max(sigma[0], 1.0):
            raise SingularConfiguration("the passive joints' squeeze constraints (7.37) cannot be "
                                        "solved for the free squeeze components here "
                                        f"(σ_min = {sigma[-1]:.3g})")
        gamma[free] = -np.linalg.solve(square, block[:, ~free] @ gamma[~free])
    return gamma


@dataclass(frozen=True)
class HybridTerms:
    """The torques of one sample, each shape (n,) with zeros at the passive joints (N m)."""

    motion: np.ndarray
    gravity: np.ndarray
    squeeze: np.ndarray
    gamma: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.motion + self.gravity + self.squeeze


class HybridCooperativeLaw(SqueezeIntegralLaw):
    """The hybrid control (HBC) of Sect. 7.3 as a :class:`~runtime.laws.base.Controller`.

    Parameters
    ----------
    chain : ClosedChain
        The controller's model of the arms and the load.
    passive : array_like of bool, shape (n,)
        The passive joints (the law gives them no torque).
    Kp, Kv : array_like, shape (3,)
        Diagonals of K_p (N/m, N/m, N m/rad) and K_v (N s/m, N s/m, N m s/rad), Eq. (7.19).
    path : QuinticTrajectory
        The desired load pose x_o^d(t) (m, m, rad) and its rate.
    dt : float
        Control period (s), also the step of the squeeze integral (7.39).
    setpoint : array_like, shape (k (m − 1),)
        Γ_sd, the desired squeeze (N, N, N m per block); only its controlled entries are used.
    Ki : array_like, shape (k (m − 1),)
        Diagonal of K_i (1/s) of Eq. (7.39).
    free : array_like of bool, shape (k (m − 1),)
        The n_p squeeze components solved from (7.37); all of them when n_a = k.
    """

    def __init__(self, chain: ClosedChain, passive, Kp, Kv, path: QuinticTrajectory, dt: float,
                 setpoint, Ki, free):
        self.chain = chain
        n, size = chain.n, K * (chain.m - 1)
        self.passive = np.array(passive, bool)
        self.free = np.array(free, bool)
        self.Kp, self.Kv = (np.array(v, float) for v in (Kp, Kv))
        self.setpoint, self.Ki = np.array(setpoint, float), np.array(Ki, float)
        checks = (("passive", self.passive, (n,)), ("Kp", self.Kp, (K,)), ("Kv", self.Kv, (K,)),
                  ("setpoint", self.setpoint, (size,)), ("Ki", self.Ki, (size,)),
                  ("free", self.free, (size,)))
        for name, value, shape in checks:
            if value.shape != shape:
                raise ValueError(f"{name} has shape {value.shape}, expected {shape}")
        if np.any(self.Kp <= 0) or np.any(self.Kv <= 0) or np.any(self.Ki < 0):
            raise ValueError("Kp and Kv must be > 0 and Ki >= 0")
        n_p = int(self.passive.sum())
        if not n - n_p >= K >= n_p:
            raise ValueError(f"configuration {configuration_name(chain, self.passive)} has "
                             f"{n - n_p} active and {n_p} passive joints; Assumption 1 of "
                             f"Sect. 7.3 needs n_a >= {K} >= n_p")
        if int(self.free.sum()) != n_p:
            raise ValueError(f"{int(self.free.sum())} free squeeze components, expected "
                             f"n_p = {n_p} (Eq. 7.37)")
        if path.q0.shape != (K,):
            raise ValueError(f"the load path has {path.q0.size} coordinates, expected {K}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite positive period, got {dt!r}")
        self.path, self.dt = path, float(dt)
        self.basis = squeeze_basis(chain.m)
        self._indices = ActuationIndices.of(chain, self.passive)
        self._controlled = ~self.free
        self._load_bias = np.array([0.0, chain.load.mass * chain.gravity, 0.0])
        self.inputs = (("q", n), ("qd", n))
        self.reset()

    # ------------------------------------------------------------------ the terms of (7.18)–(7.39)

    def terms(self, q, qd, reference, gamma_controlled) -> HybridTerms:
        """τ_M, τ_g and τ_s at (q, q̇) for the desired ``reference`` = (x_o^d, ẋ_o^d) and the
        controlled squeeze components ``gamma_controlled`` (Eqs. 7.18–7.21, 7.36–7.38)."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        kinematics = self.chain.arm_kinematics(q, qd)
        D = [t.jacobian for t in kinematics]
        rates = np.array([d @ qd[s] for d, s in zip(D, self.chain.slices)])
        return self._terms(q, D, np.array([t.pose for t in kinematics]), rates, reference,
                           gamma_controlled)

    def _terms(self, q, D: list, poses: np.ndarray, rates: np.ndarray, reference,
               gamma_controlled) -> HybridTerms:
        """:meth:`terms` from the load Jacobians D_i, poses L_i and rates D_i q̇_i."""
        chain, passive, indices = self.chain, self.passive, self._indices
        active = indices.active
        jac = jacobians_from(chain, D, poses, indices)
        wrench = self.Kp * (reference[0] - poses.mean(axis=0)) + self.Kv * (reference[1] - rates.mean(axis=0))
        motion, gravity = np.zeros(chain.n), np.zeros(chain.n)
        motion[active] = jac.Q.T @ wrench                                       # Eq. (7.19)
        load_share = self._load_bias / chain.m                                  # Eq. (7.34)
        w = np.concatenate([d.T @ load_share for d in D])
        if chain.gravity > 0:
            w = chain.gravity_torque(q) + w
        gravity[active] = w[active] - jac.R_o.T @ w[indices.passive]             # Eq. (7.20)
        joint_map = squeeze_joint_map(D, self.basis)
        gamma = squeeze_command(joint_map, passive, self.free, gamma_controlled)
        squeeze = np.zeros(chain.n)
        squeeze[active] = joint_map[active] @ gamma                             # Eq. (7.36)
        return HybridTerms(motion, gravity, squeeze, gamma)

    def measured_squeeze(self, q, qd, tau) -> np.ndarray:
        """Γ_s: the first m − 1 blocks of h_os (Eq. 7.6) the model gives for (q, q̇, τ)."""
        return self.chain.measured_squeeze(self.chain.sample(q, qd, tau))

    # ------------------------------------------------------------------ the guarded step

    def advance(self, t: float, m: Measurement) -> Advance:
        """τ = [τ_M + τ_g + τ_s at the active joints; 0 at the passive ones]."""
        head = self.squeeze_head(m.q, m.qd)
        gamma_c = (self.setpoint + self.Ki * head.integral)[self._controlled]   # Eq. (7.39)
        position, velocity, _ = self.path(t)
        sample = head.sample
        try:
            u = self._terms(m.q, sample.jacobians, sample.poses, sample.rates,
                            (position, velocity), gamma_c).total
        except SingularConfiguration as exc:
            raise MeasurementError(str(exc)) from None
        return Advance(u, np.concatenate([head.integral, u]),
                       dict(zip(self.status_names, head.measured)))


# ---------------------------------------------------------------------------- from an artifact


def hybrid_law(artifact: Artifact) -> HybridCooperativeLaw:
    """The law of a ``cooperative_hybrid`` artifact; ArtifactError if its values are off."""
    layout = LAYOUTS["cooperative_hybrid"]
    layout.check(artifact.root)
    chain = robot_from_group(artifact.root.get("problem/robot"))
    if not isinstance(chain, ClosedChain):
        raise ArtifactError("/problem/robot is not a closed chain")
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    duration = float(layout.attr(artifact, "problem", "path_duration"))
    path = QuinticTrajectory(get("problem/path_start"), get("problem/path_end"),
                             np.full(K, duration))
    try:
        return HybridCooperativeLaw(chain, get("problem/passive"), get("problem/Kp"),
                                    get("problem/Kv"), path, float(layout.attr(artifact, "problem", "dt")),
                                    get("problem/squeeze_setpoint"), get("problem/Ki"),
                                    get("problem/squeeze_free"))
    except ValueError as exc:
        raise ArtifactError(f"/problem: {exc}") from None
