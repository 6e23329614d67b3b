"""Robust H∞ position control of cooperative arms on the reduced load-space model, with
squeeze-force control: Sects. 9.2–9.5 (Eqs. 9.7, 9.8, 9.12–9.23).

Notation (``runtime.robots.closed_chain``): m arms, k = 3 load coordinates, D_i the load
Jacobian of arm i (ẋ_o = D_i q̇_i, Eq. 7.2), h_i the wrench arm i applies to the load, so the
arms obey M q̈ + b = τ − Jᵀ h.  On the closed chain q̇_i = D_i⁻¹ ẋ_o, i.e. θ̇ = B ẋ_o with
B = [I; D_1⁻¹; …; D_m⁻¹] (Eq. 9.1 in this project's signs).

Load-space model (9.8).  Bᵀ removes the constraint forces and leaves

    M̄ ẍ_o + C̄ ẋ_o + ḡ = τ̄_v = Σ_i D_i⁻ᵀ τ_i,
    M̄ = M_o + Σ D_i⁻ᵀ M_i D_i⁻¹,   C̄ = Σ D_i⁻ᵀ (C_i − M_i D_i⁻¹ Ḋ_i) D_i⁻¹,
    ḡ = b_o + Σ D_i⁻ᵀ (g_i + F_i)          (C_o = 0 for a planar load).

C̄ is formed as a matrix (the game law multiplies it by s, Eq. 9.23): with Ḃ's blocks
−D_i⁻¹ Ḋ_i D_i⁻¹ and the arms' Christoffel C_i, Ṁ̄ − 2C̄ is skew-symmetric.  With passive
joints θ̃ = P θ is a permutation of θ, so the model (9.13) is the same M̄, C̄, ḡ: only the way
the torques realize τ̄_v changes.

Torque maps.  τ_v = (Bᵀ)^# τ̄_v = B (BᵀB)⁻¹ τ̄_v is split into the load part τ_v1 and the
joint part τ_v2 (rows of the active joints) and τ_v3 (passive joints).  In this project's
signs τ_v = [Wᵀ h_om; τ − D_blkᵀ h_om] (D_blk = diag(D_i), Wᵀ = [I … I]), so

    fully actuated (9.7):  h_om = (Wᵀ)^# τ_v1 (every block τ_v1 / m),  τ = τ_v2 + D_blkᵀ h_om;
    passive joints (9.12): h_om = [Wᵀ; −D_pᵀ]^# [τ_v1; τ_v3],  τ_a = τ_v2 + D_aᵀ h_om, τ_p = 0,

and Σ D_i⁻ᵀ τ_i = τ̄_v exactly whenever the stacked system for h_om is consistent (it has
3 + n_p ≤ 6 rows and full row rank away from singular poses, checked here).

Motion laws.  With the load error x̃ = [x̃_o; x̃̇_o] = [x_o − x_o^d; ẋ_o − ẋ_o^d] (9.19):

- game theory (9.21)–(9.23): s = T11 x̃_o + T12 x̃̇_o, u = −R⁻¹ s,
  ẍ_o^c = ẍ_o^d − T12⁻¹T11 x̃̇_o − T12⁻¹ M̄⁻¹ (C̄ s − u), τ̄_v = M̄ ẍ_o^c + C̄ ẋ_o + ḡ, so that
  the closed loop is M̄ ṡ + C̄ s = u + w (the error system (9.22));
- quasi-LPV (9.18)–(9.20): u = −B2ᵀ X(ρ)⁻¹ x̃ with ρ = x̃_o, X(ρ) = Σ φ_i(ρ) X_i, and
  τ̄_v = M̄ (ẍ_o^d + u) + C̄ ẋ_o^d + ḡ, so that x̃̈_o = −M̄⁻¹C̄ x̃̇_o + u.

Squeeze control (9.14)–(9.17), with the helpers of ``runtime.laws.cooperative_control``:
h_os = E Γ_s, τ_s = D_blkᵀ E γ_s at the active joints, the n_p free components of γ_s solved
from τ_sp = 0 (9.15), the controlled ones γ_sc = Γ_sc^d + K_i ∫ (Γ_sc^d − Γ_sc) dt (9.16).  As
the hybrid law does, Γ_s is computed from the controller's closed-chain model, the measured
(q, q̇) and the torque applied over the last period (no force sensor in the Measurement).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError, ExpressionError, MeasurementError
from runtime.laws.base import Advance, Measurement
from runtime.laws.cooperative_control import (SingularConfiguration, SqueezeIntegralLaw,
                                              configuration_name, squeeze_basis, squeeze_command,
                                              squeeze_joint_map)
from runtime.laws.cooperative_path import stored_load_path
from runtime.laws.game import positive_definite, positive_period
from runtime.laws.lpv import Region, region_status
from runtime.layouts import LAYOUTS
from runtime.lpv_formulas import sf_gain
from runtime.lpv_plant import ExpressionBasis
from runtime.robots.closed_chain import K, ChainSample, ClosedChain
from runtime.stored import robot_from_group
from runtime.trajectory import QuinticTrajectory

#: Smallest accepted σ_min/σ_max of the stacked motion-force system of (9.12).
MAP_RTOL = 1e-9
#: Names of the load error states, the scheduling parameters of the quasi-LPV kind.
ERROR_NAMES = ("ex", "ey", "ephi")


# ---------------------------------------------------------------------------- the model (9.8)

def jacobian_rate(chain: ClosedChain, i: int, qi, qdi) -> np.ndarray:
    """Ḋ_i = dD_i/dt of arm i at (q_i, q̇_i), shape (3, n_i).

    With φ_k the absolute link angles, ω_k = Σ_{j≤k} q̇_j, r_k = l_k (cos φ_k, sin φ_k) and
    o = R(φ_o) c_i the grasp offset: column j of Ḋ_i is [−Σ_{k≥j} r_k ω_k + o ω_o; 0], the
    derivative of D_i's columns [S Σ_{k≥j} r_k − S o; 1] (``ClosedChain._load_terms``).
    """
    qi, qdi = np.asarray(qi, float), np.asarray(qdi, float)
    lengths = chain.arms[i].lengths
    phi = chain.bases[i, 2] + np.cumsum(qi)
    omega = np.cumsum(qdi)
    reach = lengths[:, None] * np.column_stack([np.cos(phi), np.sin(phi)]) * omega[:, None]
    tail = np.cumsum(reach[::-1], axis=0)[::-1]                 # Σ_{k≥j} r_k ω_k
    offset = chain.grasp_offset(i, phi[-1] - chain.grasps[i, 2])
    rate = np.zeros((K, lengths.size))
    rate[:2] = (-tail + offset * omega[-1]).T
    return rate


@dataclass(frozen=True)
class LoadSpaceModel:
    """The reduced model (9.8) at one (q, q̇).

    Attributes
    ----------
    mass, coriolis : numpy.ndarray, shape (3, 3)
        M̄ and the matrix C̄ (kg, kg m, kg m² blocks; C̄ per second).
    gravity : numpy.ndarray, shape (3,)
        ḡ with the arms' friction (N, N, N m).
    jacobians, inverses : list of numpy.ndarray
        D_i and D_i⁻¹, (3, 3) each.
    pose, rate : numpy.ndarray, shape (3,)
        x_o and ẋ_o: the means over the arms of L_i and D_i q̇_i.
    """

    mass: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    jacobians: list
    inverses: list
    pose: np.ndarray
    rate: np.ndarray

    @property
    def input_map(self) -> np.ndarray:
        """Bᵀ restricted to the joints, shape (3, n): τ̄_v = input_map @ τ."""
        return np.hstack([inv.T for inv in self.inverses])


def load_space_model(chain: ClosedChain, q, qd, sample: ChainSample | None = None) -> LoadSpaceModel:
    """M̄, C̄, ḡ of Eq. (9.8) (module docstring) at (q, q̇), for 3-link arms; the poses L_i
    and Jacobians D_i are taken from ``sample`` (``ClosedChain.sample`` at (q, q̇)) if given."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    mass = np.diag([chain.load.mass, chain.load.mass, chain.load.inertia])
    coriolis = np.zeros((K, K))
    gravity = np.array([0.0, chain.load.mass * chain.gravity, 0.0])
    if sample is None:
        terms = chain.arm_kinematics(q)
        poses, jacobians = [t.pose for t in terms], [t.jacobian for t in terms]
    else:
        poses, jacobians = list(sample.poses), sample.jacobians
    inverses = []
    for i, (arm, s, jacobian) in enumerate(zip(chain.arms, chain.slices, jacobians)):
        if arm.n != K:
            raise ValueError(f"arm {i + 1} has {arm.n} links; the reduced model needs {K}")
        inverse = np.linalg.inv(jacobian)
        arm_mass = arm.mass_matrix(q[s])
        mass += inverse.T @ arm_mass @ inverse
        coriolis += inverse.T @ (arm.coriolis_matrix(q[s], qd[s])
                                 - arm_mass @ inverse @ jacobian_rate(chain, i, q[s], qd[s])) @ inverse
        gravity += inverse.T @ (arm.gravity_torque(q[s]) + arm.friction_torque(qd[s]))
        inverses.append(inverse)
    pose = np.mean(poses, axis=0)
    rate = np.mean([d @ qd[s] for d, s in zip(jacobians, chain.slices)], axis=0)
    return LoadSpaceModel(mass, coriolis, gravity, jacobians, inverses, pose, rate)


def motion_torque(model: LoadSpaceModel, wrench, passive: np.ndarray) -> np.ndarray:
    """Joint torques τ_mg (zero at the ``passive`` joints) realizing τ̄_v = ``wrench``: the map
    (9.7) without passive joints, (9.12) with them (module docstring).

    Raises
    ------
    SingularConfiguration
        If the stacked motion-force system of (9.12) loses rank here.
    """
    m = len(model.inverses)
    B = np.vstack([np.eye(K), *model.inverses])                      # θ̇ = B ẋ_o
    tau_v = B @ np.linalg.solve(B.T @ B, np.asarray(wrench, float))  # (Bᵀ)^# τ̄_v
    load_part, joint_part = tau_v[:K], tau_v[K:]
    D_blk_T = np.zeros((joint_part.size, m * K))                    # D_blkᵀ
    for i, d in enumerate(model.jacobians):
        D_blk_T[i * K:(i + 1) * K, i * K:(i + 1) * K] = d.T
    if not passive.any():
        h_om = np.tile(load_part / m, m)                            # (Wᵀ)^# τ_v1, Eq. (9.7)
    else:
        stacked = np.vstack([np.tile(np.eye(K), m), -D_blk_T[passive]])
        sigma = np.linalg.svd(stacked, compute_uv=False)
        if not sigma[-1] > MAP_RTOL * sigma[0]:
            raise SingularConfiguration(f"the motion-force system of (9.12) is singular here "
                                        f"(σ_min/σ_max = {sigma[-1] / sigma[0]:.3g})")
        h_om = np.linalg.pinv(stacked) @ np.concatenate([load_part, joint_part[passive]])
    tau = joint_part + D_blk_T @ h_om
    tau[passive] = 0.0
    return tau


# ---------------------------------------------------------------------------- motion laws

@dataclass(frozen=True)
class GameMotion:
    """The game-theory motion law (9.21)–(9.23): T0 = [[I, 0], [T11, T12]] and R."""

    T0: np.ndarray
    R: np.ndarray

    def __post_init__(self):
        T0 = np.array(self.T0, float)
        if T0.shape != (2 * K, 2 * K) or not np.all(np.isfinite(T0)):
            raise ValueError(f"T0 must be finite of shape ({2 * K}, {2 * K}), got {T0.shape}")
        if np.linalg.cond(T0[K:, K:]) > 1e12:
            raise ValueError("T12 of T0 is singular")
        object.__setattr__(self, "T0", T0)
        object.__setattr__(self, "R", positive_definite("R", self.R, K))

    def wrench(self, model: LoadSpaceModel, error, rate_error, desired) -> tuple[np.ndarray, dict]:
        """τ̄_v of Eq. (9.23) for x̃_o = ``error``, x̃̇_o = ``rate_error`` and
        ``desired`` = (x_o^d, ẋ_o^d, ẍ_o^d)."""
        T11, T12 = self.T0[K:, :K], self.T0[K:, K:]
        s = T11 @ error + T12 @ rate_error
        u = -np.linalg.solve(self.R, s)                                          # (3.14)
        inner = np.linalg.solve(model.mass, model.coriolis @ s - u)
        accel = desired[2] - np.linalg.solve(T12, T11 @ rate_error + inner)      # ẍ_o^c
        return model.mass @ accel + model.coriolis @ model.rate + model.gravity, {}


@dataclass(frozen=True)
class LPVMotion:
    """The quasi-LPV motion law (9.18)–(9.20): u = −B2ᵀ X(ρ)⁻¹ x̃, ρ = x̃_o, with the design's
    state scaling (``runtime.lpv_formulas.sf_gain``) and its certified ``region``."""

    basis: ExpressionBasis
    X: np.ndarray
    state_scaling: np.ndarray
    region: Region

    def __post_init__(self):
        X = np.array(self.X, float)
        if X.ndim != 3 or X.shape[1:] != (2 * K, 2 * K) or X.shape[0] != len(self.basis.functions):
            raise ValueError(f"X has shape {X.shape}, expected ({len(self.basis.functions)}, "
                             f"{2 * K}, {2 * K})")
        scaling = np.array(self.state_scaling, float)
        if scaling.shape != (2 * K,) or not np.all(scaling > 0):
            raise ValueError("state_scaling must hold 6 positive numbers")
        if tuple(self.basis.names) != ERROR_NAMES:
            raise ValueError(f"the basis must be over {ERROR_NAMES}, got {self.basis.names}")
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "state_scaling", scaling)

    def control(self, error, rate_error) -> tuple[np.ndarray, bool]:
        """(u = F(ρ) x̃, whether ρ or ρ̇ were clamped onto the region)."""
        rho, _, clamped = self.region.admit(np.asarray(error, float), np.asarray(rate_error, float))
        zero, eye = np.zeros((K, K)), np.eye(K)
        B2 = np.vstack([zero, eye])[None]
        C1 = np.vstack([np.eye(2 * K), np.zeros((K, 2 * K))])[None]
        D12 = np.vstack([np.zeros((2 * K, K)), eye])[None]
        X = np.einsum("m,mij->ij", self.basis.values(rho[None])[0], self.X)[None]
        gain = sf_gain(B2, X, C1, D12, self.state_scaling)[0]
        return gain @ np.concatenate([error, rate_error]), clamped

    def wrench(self, model: LoadSpaceModel, error, rate_error, desired) -> tuple[np.ndarray, dict]:
        """τ̂_v = M̄ (ẍ_o^d + u) + C̄ ẋ_o^d + ḡ of Sect. 9.5.1."""
        u, clamped = self.control(error, rate_error)
        return (model.mass @ (desired[2] + u) + model.coriolis @ desired[1] + model.gravity,
                region_status(self.region, clamped))


# ---------------------------------------------------------------------------- the law

@dataclass(frozen=True)
class RobustTerms:
    """One sample's torques (N m, shape (n,), zero at the passive joints) and what they do.

    ``wrench`` is τ̄_v (N, N, N m), ``load_acceleration`` the ẍ_o the motion torque commands,
    M̄⁻¹ (τ̄_v − C̄ ẋ_o − ḡ), and ``gamma`` the squeeze command γ_s.
    """

    motion: np.ndarray
    squeeze: np.ndarray
    gamma: np.ndarray
    wrench: np.ndarray
    load_acceleration: np.ndarray
    status: dict

    @property
    def total(self) -> np.ndarray:
        return self.motion + self.squeeze


class CooperativeRobustLaw(SqueezeIntegralLaw):
    """τ = τ_mg + τ_s of Sect. 9.4 with a robust motion law (module docstring).

    Parameters
    ----------
    chain : ClosedChain
        The controller's model.
    passive : array_like of bool, shape (n,)
    motion : GameMotion or LPVMotion
    path : QuinticTrajectory or ArcPath
        x_o^d(t) (m, m, rad), ``runtime.laws.cooperative_path``.
    dt : float
        Control period (s), the step of the squeeze integral (9.16).
    setpoint, Ki, free : array_like, shape (3 (m − 1),)
        Γ_sc^d (N, N, N m), the diagonal of K_i (1/s), and the n_p components solved from the
        passive joints' constraints (9.15).
    """

    def __init__(self, chain: ClosedChain, passive, motion, path: QuinticTrajectory, dt: float,
                 setpoint, Ki, free):
        n, size = chain.n, K * (chain.m - 1)
        self.chain, self.motion = chain, motion
        self.passive, self.free = np.array(passive, bool), np.array(free, bool)
        self.setpoint, self.Ki = np.array(setpoint, float), np.array(Ki, float)
        for name, value, shape in (("passive", self.passive, (n,)), ("setpoint", self.setpoint, (size,)),
                                   ("Ki", self.Ki, (size,)), ("free", self.free, (size,))):
            if value.shape != shape:
                raise ValueError(f"{name} has shape {value.shape}, expected {shape}")
        if not np.all(np.isfinite(self.setpoint)) or not np.all(self.Ki >= 0):
            raise ValueError("setpoint must be finite and Ki >= 0")
        n_p = int(self.passive.sum())
        if not n - n_p >= K >= n_p or int(self.free.sum()) != n_p:
            raise ValueError(f"configuration {configuration_name(chain, self.passive)} needs "
                             f"n_a >= {K} >= n_p and n_p free squeeze components")
        if path.q0.shape != (K,):
            raise ValueError(f"the load path has {path.q0.size} coordinates, expected {K}")
        self.path, self.dt = path, positive_period(dt)
        self.basis = squeeze_basis(chain.m)
        self.inputs = (("q", n), ("qd", n))
        self.reset()

    def terms(self, t: float, q, qd, gamma_controlled, sample: ChainSample | None = None) -> RobustTerms:
        """τ_mg and τ_s at (q, q̇) and time ``t`` with the controlled squeeze components
        ``gamma_controlled`` (Eqs. 9.7/9.12, 9.15–9.23); ``sample`` as in
        :func:`load_space_model`."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        model = load_space_model(self.chain, q, qd, sample)
        desired = self.path(t)
        wrench, status = self.motion.wrench(model, model.pose - desired[0],
                                            model.rate - desired[1], desired)
        motion = motion_torque(model, wrench, self.passive)
        accel = np.linalg.solve(model.mass, wrench - model.coriolis @ model.rate - model.gravity)
        joint_map = squeeze_joint_map(model.jacobians, self.basis)
        gamma = squeeze_command(joint_map, self.passive, self.free, gamma_controlled)
        squeeze = np.where(self.passive, 0.0, joint_map @ gamma)                 # (9.15), (9.17)
        return RobustTerms(motion, squeeze, gamma, wrench, accel, status)

    def advance(self, t: float, m: Measurement) -> Advance:
        head = self.squeeze_head(m.q, m.qd)
        gamma_c = (self.setpoint + self.Ki * head.integral)[~self.free]          # (9.16)
        try:
            terms = self.terms(t, m.q, m.qd, gamma_c, head.sample)
        except (SingularConfiguration, np.linalg.LinAlgError, ExpressionError) as exc:
            raise MeasurementError(str(exc)) from None
        u = terms.total
        status = dict(zip(self.status_names, head.measured), **terms.status)
        return Advance(u, np.concatenate([head.integral, u]), status)


# ---------------------------------------------------------------------------- from an artifact

@dataclass(frozen=True)
class StoredSetup:
    """What the Chapter 9 artifacts (``cooperative_game``, ``cooperative_lpv``,
    ``cooperative_neural``) store of the chain, actuation, squeeze control and load path
    (``synth.problems.cooperative_reduced.store_setup``), read back for their law."""

    layout: object
    chain: ClosedChain
    passive: np.ndarray
    path: object
    dt: float
    setpoint: np.ndarray
    Ki: np.ndarray
    free: np.ndarray
    elbows: tuple

    def law(self, motion) -> CooperativeRobustLaw:
        """The robust law with the motion law ``motion``."""
        return CooperativeRobustLaw(self.chain, self.passive, motion, self.path, self.dt,
                                    self.setpoint, self.Ki, self.free)


def stored_setup(artifact: Artifact, kind: str) -> StoredSetup:
    """The :class:`StoredSetup` of an artifact of ``kind`` (its layout checked); the path is
    the straight line or, if stored, the arc (``stored_load_path``).  ArtifactError if off."""
    layout = LAYOUTS[kind]
    layout.check(artifact.root)
    chain = robot_from_group(artifact.root.get("problem/robot"))
    if not isinstance(chain, ClosedChain):
        raise ArtifactError("/problem/robot is not a closed chain")
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    try:
        path = stored_load_path(artifact, layout)
    except ValueError as exc:
        raise ArtifactError(f"{kind} artifact: {exc}") from None
    return StoredSetup(layout, chain, get("problem/passive"), path,
                       float(layout.attr(artifact, "problem", "dt")), get("problem/squeeze_setpoint"),
                       get("problem/Ki"), get("problem/squeeze_free"),
                       tuple(int(e) for e in get("problem/elbows")))


def cooperative_game_law(artifact: Artifact) -> CooperativeRobustLaw:
    """The law of a ``cooperative_game`` artifact; ArtifactError if its values are off."""
    stored = stored_setup(artifact, "cooperative_game")
    get = lambda path: stored.layout.array(artifact, path)          # noqa: E731
    try:
        return stored.law(GameMotion(get("solution/T0"), get("solution/R")))
    except ValueError as exc:
        raise ArtifactError(f"cooperative_game artifact: {exc}") from None


def cooperative_lpv_law(artifact: Artifact) -> CooperativeRobustLaw:
    """The law of a ``cooperative_lpv`` artifact; ArtifactError if its values are off."""
    stored = stored_setup(artifact, "cooperative_lpv")
    layout = stored.layout
    names = tuple(layout.strings(artifact, "problem/rho_names"))
    texts = layout.strings(artifact, "solution/basis")
    grads = layout.strings(artifact, "solution/basis_grad")
    if names != ERROR_NAMES or len(grads) != len(texts) * len(names):
        raise ArtifactError(f"/problem/rho_names must be {list(ERROR_NAMES)} and "
                            f"/solution/basis_grad hold {len(texts) * K} strings")
    grid, rates = layout.array(artifact, "problem/rho"), layout.array(artifact, "problem/rate_bounds")
    region = Region(names, grid.min(axis=0), grid.max(axis=0), rates[:, 0], rates[:, 1], True)
    try:
        basis = ExpressionBasis(texts, names, [grads[i * K:(i + 1) * K] for i in range(len(texts))])
        return stored.law(LPVMotion(basis, layout.array(artifact, "solution/X"),
                                    layout.array(artifact, "solution/state_scaling"), region))
    except (ValueError, ExpressionError) as exc:
        raise ArtifactError(f"cooperative_lpv artifact: {exc}") from None
