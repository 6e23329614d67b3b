"""m planar arms rigidly holding one undeformable load: the closed chain of Chapters 7 and 9.

Geometry.  Arm i (a :class:`PlanarArm`) has its base at b_i with its frame turned by β_i; its
tip pose in the common frame is t_i(q_i) = [b_i + R(β_i) p_i(q_i); β_i + Σ q_i], with p_i the
arm's own tip position.  The load pose is x_o = [x_o, y_o, φ_o] (centre of mass, orientation).
Arm i holds the load at the point c_i of the load frame with its end effector turned by δ_i
from the load, so the rigid grasp is

    t_i(q_i) = [p_o + R(φ_o) c_i; φ_o + δ_i],                                     Eq. (7.1)

and the load pose seen from arm i is L_i(q_i) = [t_i,xy − R(φ_o) c_i; t_i,φ − δ_i].
Velocities: J_i = ∂t_i/∂q_i (the arm's tip Jacobian in the common frame) and
J_oi(x_o) = [[I, S R(φ_o) c_i], [0, 1]] (load velocity → end-effector velocity, S the 90°
rotation), so ẋ_o = D_i q̇_i with D_i = J_oi⁻¹ J_i, Eq. (7.2).

State.  The simulation integrates the joint angles q = [q_1; …; q_m] only, so the load pose is
a function of them: x_o = (1/m) Σ L_i(q_i), the integral of Eq. (7.9), equal to every L_i on
the constraint manifold, with ẋ_o = (1/m) Σ D_i q̇_i.

Dynamics.  With θ = [x_o; q], M_θ = diag(M_o, M_1, …, M_m) and h_i the wrench [f_x, f_y, η]
end effector i applies to the load at its grasp point (common frame), the arms obey
M q̈ + b = τ − Jᵀ h (Eqs. 7.3–7.4, b = C q̇ + F + G) and the load
M_o ẍ_o + b_o = J_oᵀ h = Σ J_oiᵀ h_i (Eqs. 7.5, 9.2; M_o = diag(m_o, m_o, I_o),
b_o = [0, m_o g, 0], C_o = 0 in the plane).  The holonomic constraints Φ_i = L_i(q_i) − x_o = 0
have the Jacobian A = [−I, …, D_i, …] (block row i) and multipliers μ_i, which give
h_i = −J_oi⁻ᵀ μ_i.  :meth:`ClosedChain.constrained_motion` solves

    M_θ θ̈ = f + Aᵀ μ,     A θ̈ = −Ḋ q̇ − 2 α Φ̇ − β² Φ,

f = [−b_o; τ − b], Ḋ q̇ the velocity-product terms of Φ̈, the last two terms Baumgarte's
stabilization (each constraint error obeys Φ̈ + 2αΦ̇ + β²Φ = 0; defaults α = β = 20 /s, a
critically damped drift with a 50 ms time constant, far slower than the 1 ms integration step
and far faster than the book's 0.3–5 s motions).  Because Σ_i Φ_i ≡ 0 for the averaged
x_o, the ẍ_o of the solution is the time derivative of the averaged ẋ_o, so integrating q
alone reproduces the constrained motion of θ.  The end-effector forces h and the squeeze
forces (7.6) are therefore outputs of (q, q̇, τ), not inputs.

Locked joints (brakes, locked-joint faults).  A held joint obeys q̈_ℓ = 0 *and* the
closure; ``runtime.sim.run`` calls :meth:`ClosedChain.constrained_dynamics` and
:meth:`ClosedChain.engage_brakes` instead of the open-chain brake model of
``runtime.robots.actuation``, which would break the chain.

- Held motion.  The constrained accelerations are affine in the joint torques (the Schur
  solve below is linear in its right-hand side), q̈(τ + E_ℓ h) = q̈(τ) + B_ℓ h with the
  columns of B_ℓ from one extra forward-dynamics call per held joint, so the brake torques h
  solve (q̈(τ) + B_ℓ h)_ℓ = 0.  They are the multipliers of the rows e_ℓᵀ θ̈ = 0 appended to
  the constraint A θ̈ = … of the system below (the same KKT system with more rows); a brake
  is just one more joint torque, so the wrenches with brakes are those of τ + E_ℓ h.
- Locking impulse.  A brake engaging on a moving joint is a plastic impact: with
  G = [A; E_ℓᵀ] the velocity constraints after it, the impulse Gᵀ ι minimizes the kinetic
  energy lost, θ̇⁺ = θ̇ − M_θ⁻¹Gᵀ (G M_θ⁻¹ Gᵀ)⁺ G θ̇ (pseudo-inverse: more locks than the chain
  has freedoms is allowed and stops it).

Free-swinging (passive) joints need nothing here: the simulation applies no torque there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.artifact import Group
from runtime.errors import ArtifactError
from runtime.robots import planar_arm
from runtime.robots.actuation import ConstrainedAcceleration
from runtime.robots.closed_chain_kernels import ChainKernel, ChainSolution, arm_constants
from runtime.robots.linearization import Linearization
from runtime.robots.planar_arm import PlanarArm

#: The ``model`` attribute of a stored closed chain (:func:`to_group`).
NAME = "closed_chain"
#: Load coordinates in the plane: x, y, φ.
K = 3
#: Default Baumgarte gains α, β (1/s), see the module docstring.
BAUMGARTE = (20.0, 20.0)
#: Relative singular-value cut of the held-joint solves: with more locks than freedoms their
#: systems are rank-deficient, the null directions only rounding away from 0 (statically
#: indeterminate brake torques: the least-norm ones are taken).
HELD_RCOND = 1e-9
#: Relative central-difference step of :meth:`ClosedChain.linearize`.
LINEARIZE_STEP = 1e-6
_ROT90 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rotation(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class RigidLoad:
    """The undeformable load: mass m_o (kg) and inertia I_o about its centre of mass (kg m²)."""

    mass: float
    inertia: float

    def __post_init__(self):
        for name in ("mass", "inertia"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"load {name} must be a positive finite number, got {value!r}")
            object.__setattr__(self, name, float(value))


@dataclass(frozen=True, slots=True)
class ArmTerms:
    """Load pose L_i, load Jacobian D_i and velocity product Ḋ_i q̇_i of one arm."""

    pose: np.ndarray
    jacobian: np.ndarray
    product: np.ndarray | None


@dataclass(frozen=True)
class ClosedChainMotion:
    """The constrained motion at one (q, q̇, τ).

    Attributes
    ----------
    qdd : numpy.ndarray, shape (n,)
        Joint accelerations (rad/s²).
    load_acceleration : numpy.ndarray, shape (3,)
        ẍ_o (m/s², m/s², rad/s²).
    wrenches : numpy.ndarray, shape (m, 3)
        h_i: force (N) and torque (N m) end effector i applies to the load at its grasp point,
        common frame, Eqs. (7.3)–(7.5).
    """

    qdd: np.ndarray
    load_acceleration: np.ndarray
    wrenches: np.ndarray


@dataclass(frozen=True)
class ChainSample:
    """The kinematics and the constrained motion at one (q, q̇, τ), from one evaluation.

    Attributes
    ----------
    poses : numpy.ndarray, shape (m, 3)
        L_i(q_i), Eq. (7.1).
    jacobians : list of numpy.ndarray
        D_i(q_i), shape (3, n_i) each, Eq. (7.2).
    rates : numpy.ndarray, shape (m, 3)
        D_i q̇_i.
    motion : ClosedChainMotion
    """

    poses: np.ndarray
    jacobians: list
    rates: np.ndarray
    motion: ClosedChainMotion


@dataclass(frozen=True)
class SqueezeDecomposition:
    """h_o = J_oqᵀ h split as h_om + h_os, Eq. (7.6), each of shape (m, 3) (N, N m).

    ``resultant`` is h_or = Wᵀ h_o (shape (3,)), the net wrench on the load at its centre of
    mass; ``motion`` lies in X_m (every block equal), ``squeeze`` in X_s = ker Wᵀ.
    """

    projected: np.ndarray
    motion: np.ndarray
    squeeze: np.ndarray
    resultant: np.ndarray


@dataclass(frozen=True)
class ReducedModel:
    """The load-space model (9.8), M̄ ẍ_o + C̄ ẋ_o + ḡ = B̄ᵀ τ, at one (q, q̇).

    ``coriolis`` is the vector C̄ ẋ_o and ``gravity`` ḡ (friction included, as b of the arms);
    ``input_map`` is the (3, n) matrix Bᵀ restricted to the joints, so B̄ᵀ τ is τ̄_v.
    """

    mass: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    input_map: np.ndarray

    def load_acceleration(self, tau) -> np.ndarray:
        """ẍ_o the reduced model gives for joint torques ``tau``."""
        return np.linalg.solve(self.mass, self.input_map @ tau - self.coriolis - self.gravity)


class ClosedChain:
    """m planar arms rigidly grasping one load, Sect. 7.2; a :class:`RobotModel` of n = Σ n_i
    joints whose forward dynamics is the constrained one (module docstring).

    Parameters
    ----------
    arms : sequence of PlanarArm
        The arms, m ≥ 2, all with the same gravity g (the load's too).
    bases : array_like, shape (m, 3)
        Base pose [x (m), y (m), β (rad)] of each arm in the common frame; β ≠ 0 only for g = 0
        (a :class:`PlanarArm` takes gravity along −y of its own frame).
    grasps : array_like, shape (m, 3)
        [c_x (m), c_y (m), δ (rad)] of each arm: its grasp point in the load frame and the turn
        of its end effector from the load.
    load : RigidLoad
    baumgarte : tuple of float, optional
        (α, β) ≥ 0 (1/s) of the constraint stabilization.

    Raises
    ------
    ValueError
        On a wrong shape, a non-finite number, fewer than two arms or mixed gravities; the
        message names the field.
    """

    def __init__(self, arms, bases, grasps, load: RigidLoad, baumgarte=BAUMGARTE):
        arms = tuple(arms)
        if len(arms) < 2 or not all(isinstance(a, PlanarArm) for a in arms):
            raise ValueError(f"arms must be at least two PlanarArm, got {len(arms)} items")
        m = len(arms)
        bases = np.array(bases, dtype=float)
        grasps = np.array(grasps, dtype=float)
        for name, value in (("bases", bases), ("grasps", grasps)):
            if value.shape != (m, 3) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite of shape ({m}, 3), got shape {value.shape}")
        gravity = arms[0].gravity
        if any(a.gravity != gravity for a in arms):
            raise ValueError(f"arms have different gravities {[a.gravity for a in arms]}")
        if gravity > 0 and np.any(bases[:, 2] != 0):
            raise ValueError("bases may be turned (β ≠ 0) only without gravity")
        if not isinstance(load, RigidLoad):
            raise ValueError(f"load must be a RigidLoad, got {type(load).__name__}")
        alpha, beta = (float(v) for v in baumgarte)
        if not (np.isfinite(alpha) and np.isfinite(beta) and alpha >= 0 and beta >= 0):
            raise ValueError(f"baumgarte gains must be finite and >= 0, got {baumgarte}")
        self.arms, self.bases, self.grasps, self.load = arms, bases, grasps, load
        self.baumgarte = (alpha, beta)
        bases.setflags(write=False)
        grasps.setflags(write=False)
        edges = np.concatenate([[0], np.cumsum([a.n for a in arms])])
        self._slices = tuple(slice(int(a), int(b)) for a, b in zip(edges, edges[1:]))
        self._load_mass = np.diag([load.mass, load.mass, load.inertia])
        self._load_bias = np.array([0.0, load.mass * gravity, 0.0])
        self._load_inverse = 1.0 / np.diag(self._load_mass)
        self._kernel = None
        if all(a.n == 3 for a in arms):
            self._kernel = ChainKernel([arm_constants(a, b, c) for a, b, c in zip(arms, bases, grasps)],
                                       self._load_inverse, self._load_bias, self.baumgarte)

    # ------------------------------------------------------------------ sizes

    @property
    def n(self) -> int:
        """Number of joints of all arms, n = Σ n_i."""
        return self._slices[-1].stop

    @property
    def m(self) -> int:
        """Number of arms."""
        return len(self.arms)

    @property
    def slices(self) -> tuple[slice, ...]:
        """The entries of q that belong to each arm."""
        return self._slices

    @property
    def gravity(self) -> float:
        """g (m/s²) along −y, shared by the arms and the load."""
        return self.arms[0].gravity

    def __repr__(self) -> str:
        return (f"ClosedChain(arms={list(self.arms)}, bases={self.bases.tolist()}, "
                f"grasps={self.grasps.tolist()}, load={self.load}, baumgarte={self.baumgarte})")

    def _vector(self, x, name: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"{name} has shape {x.shape}, expected ({self.n},)")
        return x

    # ------------------------------------------------------------------ kinematics, (7.1)–(7.2)

    def tip_pose(self, i: int, qi) -> np.ndarray:
        """t_i(q_i): tip position (m) and orientation (rad) of arm i in the common frame."""
        local = self.arms[i].tip_pose(qi)
        base = self.bases[i]
        return np.concatenate([base[:2] + _rotation(base[2]) @ local[:2], [base[2] + local[2]]])

    def tip_jacobian(self, i: int, qi) -> np.ndarray:
        """J_i = ∂t_i/∂q_i, shape (3, n_i), common frame."""
        jacobian = self.arms[i].jacobian(qi).copy()
        jacobian[:2] = _rotation(self.bases[i, 2]) @ jacobian[:2]
        return jacobian

    def grasp_offset(self, i: int, phi_o: float) -> np.ndarray:
        """R(φ_o) c_i: from the load's centre of mass to grasp point i (m), common frame."""
        return _rotation(phi_o) @ self.grasps[i, :2]

    def grasp_jacobian(self, i: int, phi_o: float) -> np.ndarray:
        """J_oi(x_o), load velocity → velocity of end effector i, shape (3, 3), Eq. (7.2)."""
        jacobian = np.eye(K)
        jacobian[:2, 2] = _ROT90 @ self.grasp_offset(i, phi_o)
        return jacobian

    def load_pose_from_arm(self, i: int, qi) -> np.ndarray:
        """L_i(q_i): the load pose arm i's kinematics give, Eq. (7.1)."""
        return self._load_terms(i, np.asarray(qi, dtype=float), None).pose

    def load_jacobian(self, i: int, qi) -> np.ndarray:
        """D_i(q_i) = J_oi⁻¹ J_i, shape (3, n_i), Eq. (7.2)."""
        return self._load_terms(i, np.asarray(qi, dtype=float), None).jacobian

    def _load_terms(self, i: int, qi, qdi) -> "ArmTerms":
        """L_i, D_i and the velocity-product term Ḋ_i q̇_i of d²L_i/dt² for arm i, from one
        evaluation of the arm's absolute angles φ (common frame).

        With P = J_oi⁻¹ = [[I, −S R(φ_o) c_i], [0, 1]]: D_i = P J_i and
        Ḋ_i q̇_i = P J̇_i q̇_i + [R(φ_o) c_i ω_o²; 0], where column j of J̇_i is
        −Σ_{k≥j} l_k ω_k (cos φ_k, sin φ_k) and ω_o = Σ q̇_i.
        """
        lengths = self.arms[i].lengths
        base, grasp = self.bases[i], self.grasps[i]
        phi = base[2] + np.cumsum(qi)
        cos, sin = np.cos(phi), np.sin(phi)
        reach_x, reach_y = lengths * cos, lengths * sin
        jacobian = np.ones((K, lengths.size))
        jacobian[0] = -np.cumsum(reach_y[::-1])[::-1]
        jacobian[1] = np.cumsum(reach_x[::-1])[::-1]
        phi_o = phi[-1] - grasp[2]
        offset = _rotation(phi_o) @ grasp[:2]
        pose = np.array([base[0] + reach_x.sum() - offset[0], base[1] + reach_y.sum() - offset[1],
                         phi_o])
        # P J_i: the rows x, y gain −(S R c)_x,y times the angle row (all ones).
        load_jacobian = jacobian.copy()
        load_jacobian[0] += offset[1]
        load_jacobian[1] -= offset[0]
        if qdi is None:
            return ArmTerms(pose, load_jacobian, None)
        omega = np.cumsum(qdi)
        tip_product = np.array([-(reach_x * omega) @ omega, -(reach_y * omega) @ omega])
        omega_o = omega[-1]
        product = np.array([tip_product[0] + offset[0] * omega_o**2,
                            tip_product[1] + offset[1] * omega_o**2, 0.0])
        return ArmTerms(pose, load_jacobian, product)

    def arm_kinematics(self, q, qd=None) -> list[ArmTerms]:
        """L_i, D_i and, with ``qd``, Ḋ_i q̇_i of every arm, Eqs. (7.1)–(7.2)."""
        q = self._vector(q, "q")
        qd = None if qd is None else self._vector(qd, "qd")
        return [self._load_terms(i, q[s], None if qd is None else qd[s])
                for i, s in enumerate(self._slices)]

    def load_pose(self, q) -> np.ndarray:
        """x_o = (1/m) Σ L_i(q_i) (m, m, rad): every arm's value on the constraint manifold."""
        q = self._vector(q, "q")
        return np.mean([self.load_pose_from_arm(i, q[s]) for i, s in enumerate(self._slices)],
                       axis=0)

    def load_velocity(self, q, qd) -> np.ndarray:
        """ẋ_o = (1/m) Σ D_i q̇_i, Eq. (7.9)."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        return np.mean([self.load_jacobian(i, q[s]) @ qd[s] for i, s in enumerate(self._slices)],
                       axis=0)

    def closure_error(self, q) -> np.ndarray:
        """L_i(q_i) − L_1(q_1) for i = 2..m, shape (m − 1, 3) (m, m, rad): zero when the chain
        is closed, Eq. (7.1)."""
        q = self._vector(q, "q")
        poses = np.array([self.load_pose_from_arm(i, q[s]) for i, s in enumerate(self._slices)])
        return poses[1:] - poses[0]

    def closure_rate_error(self, q, qd) -> np.ndarray:
        """D_i q̇_i − D_1 q̇_1 for i = 2..m, shape (m − 1, 3): zero when Eq. (7.2) holds."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        rates = np.array([self.load_jacobian(i, q[s]) @ qd[s] for i, s in enumerate(self._slices)])
        return rates[1:] - rates[0]

    def configuration(self, load_pose, elbows) -> np.ndarray:
        """Joint angles q closing the chain around the load pose ``load_pose``, Eq. (7.1).

        Parameters
        ----------
        load_pose : array_like, shape (3,)
            [x_o (m), y_o (m), φ_o (rad)].
        elbows : sequence of {+1, −1}
            Sign of each arm's second joint angle (elbow branch).

        Raises
        ------
        ValueError
            If an arm is not a 3-link arm, or cannot reach its grasp (named).
        """
        load_pose = np.asarray(load_pose, dtype=float)
        q = np.empty(self.n)
        for i, (arm, s) in enumerate(zip(self.arms, self._slices)):
            if arm.n != 3:
                raise ValueError(f"arm {i + 1} has {arm.n} links; closed-form kinematics needs 3")
            base = self.bases[i]
            tip = load_pose[:2] + self.grasp_offset(i, load_pose[2])
            local = _rotation(-base[2]) @ (tip - base[:2])
            angle = load_pose[2] + self.grasps[i, 2] - base[2]
            l1, l2, l3 = arm.lengths
            wrist = local - l3 * np.array([np.cos(angle), np.sin(angle)])
            cos2 = (wrist @ wrist - l1**2 - l2**2) / (2 * l1 * l2)
            if not -1.0 <= cos2 <= 1.0:
                raise ValueError(f"arm {i + 1} cannot reach the load pose {load_pose.tolist()} "
                                 f"(wrist at {np.hypot(*wrist):.4f} m from its base)")
            q2 = float(np.sign(elbows[i]) or 1.0) * np.arccos(cos2)
            q1 = np.arctan2(wrist[1], wrist[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
            q[s] = [q1, q2, angle - q1 - q2]
        return q

    def joint_motion(self, q, load_velocity, load_acceleration) -> tuple[np.ndarray, np.ndarray]:
        """(q̇, q̈) of the closed chain at ``q`` moving the load with ẋ_o, ẍ_o: per arm
        q̇_i = D_i⁻¹ ẋ_o and q̈_i = D_i⁻¹ (ẍ_o − Ḋ_i q̇_i), Eqs. (7.2), (9.1); non-redundant arms."""
        q = self._vector(q, "q")
        qd, qdd = np.empty(self.n), np.empty(self.n)
        for i, s in enumerate(self._slices):
            jacobian = self.load_jacobian(i, q[s])
            qd[s] = np.linalg.solve(jacobian, load_velocity)
            product = self._load_terms(i, q[s], qd[s]).product
            qdd[s] = np.linalg.solve(jacobian, np.asarray(load_acceleration) - product)
        return qd, qdd

    # ------------------------------------------------------------------ open-chain terms, (7.4)

    def _blocks(self, method: str, *args) -> list:
        return [getattr(arm, method)(*(a[s] for a in args)) for arm, s in zip(self.arms, self._slices)]

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) = diag(M_1, …, M_m) of Eq. (7.4), the arms without the load."""
        q = self._vector(q, "q")
        mass = np.zeros((self.n, self.n))
        for s, block in zip(self._slices, self._blocks("mass_matrix", q)):
            mass[s, s] = block
        return mass

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q̇) = diag(C_1, …, C_m) of Eq. (7.4)."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        matrix = np.zeros((self.n, self.n))
        for s, block in zip(self._slices, self._blocks("coriolis_matrix", q, qd)):
            matrix[s, s] = block
        return matrix

    def friction_torque(self, qd) -> np.ndarray:
        """F(q̇) of the arms, stacked."""
        return np.concatenate(self._blocks("friction_torque", self._vector(qd, "qd")))

    def gravity_torque(self, q) -> np.ndarray:
        """g(q) of Eq. (7.4), the arms' gravity torques stacked."""
        return np.concatenate(self._blocks("gravity_torque", self._vector(q, "q")))

    def bias_torque(self, q, qd) -> np.ndarray:
        """b = C q̇ + F + g of the arms, stacked (without the load)."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        return np.concatenate(self._blocks("bias_torque", q, qd))

    # ------------------------------------------------------------------ constrained dynamics

    def _kernel_solution(self, q: list, qd: list, tau: list):
        """The float kernel's solution at lists of floats, or None where there is no kernel
        (arms other than 3-link) or it refuses a non-finite or singular case: the callers
        then take the numpy path, which raises or handles what the kernel refused."""
        if self._kernel is None:
            return None
        try:
            return self._kernel.solve(q, qd, tau)
        except (ValueError, ArithmeticError):
            return None

    def _solve(self, q, qd, tau):
        """(q̈, ẍ_o, μ, grasp offsets R(φ_o) c_i with φ_o as each arm sees it) of the
        constrained system at validated arrays: the float kernel for 3-link arms
        (``runtime.robots.closed_chain_kernels``), else (or where the kernel refuses a
        non-finite or singular case) :meth:`_solve_arrays`."""
        solution = self._kernel_solution(q.tolist(), qd.tolist(), tau.tolist())
        if solution is not None:
            return (np.array(solution.qdd), np.array(solution.load_acceleration),
                    np.array(solution.mu).reshape(self.m, K),
                    np.array([t.offset for t in solution.arms]))
        qdd, load_acc, mu, angles = self._solve_arrays(q, qd, tau)
        offsets = np.array([self.grasp_offset(i, angle) for i, angle in enumerate(angles)])
        return qdd, load_acc, mu, offsets

    def _solve_arrays(self, q, qd, tau):
        """(q̈, ẍ_o, μ, load orientations seen from each arm) of the constrained system on
        numpy arrays, for arms of any number of links.

        The Schur complement S = A M_θ⁻¹ Aᵀ (size 3 m) is solved for μ, so only the arms'
        blocks of M_θ are factorized; S's block (i, j) is M_o⁻¹ + δ_ij D_i M_i⁻¹ D_iᵀ.
        """
        m = self.m
        load_inv = self._load_inverse
        free_load = -load_inv * self._load_bias                  # M_o⁻¹ (−b_o)
        schur = np.tile(np.diag(load_inv), (m, m))
        rhs = np.empty((m, K))
        poses = np.empty((m, K))
        rates = np.empty((m, K))
        free_arms, arm_maps = [], []
        alpha, beta = self.baumgarte
        for i, (arm, s) in enumerate(zip(self.arms, self._slices)):
            terms = self._load_terms(i, q[s], qd[s])
            poses[i], rates[i] = terms.pose, terms.jacobian @ qd[s]
            force = tau[s] - arm.bias_torque(q[s], qd[s])
            solved = np.linalg.solve(arm.mass_matrix(q[s]),
                                     np.column_stack([force, terms.jacobian.T]))
            free_arms.append(solved[:, 0])
            arm_maps.append(solved[:, 1:])                       # M_i⁻¹ D_iᵀ
            schur[i * K:(i + 1) * K, i * K:(i + 1) * K] += terms.jacobian @ solved[:, 1:]
            rhs[i] = -terms.product - (terms.jacobian @ solved[:, 0] - free_load)
        error, rate_error = poses - poses.mean(axis=0), rates - rates.mean(axis=0)
        rhs -= 2 * alpha * rate_error + beta**2 * error
        mu = np.linalg.solve(schur, rhs.ravel()).reshape(m, K)
        load_acc = free_load - load_inv * mu.sum(axis=0)
        qdd = np.concatenate([free_arms[i] + arm_maps[i] @ mu[i] for i in range(m)])
        return qdd, load_acc, mu, poses[:, 2]

    def constrained_motion(self, q, qd, tau) -> ClosedChainMotion:
        """Accelerations and end-effector wrenches of the closed chain under joint torques τ,
        Eqs. (7.3)–(7.5) with Baumgarte stabilization (module docstring); h_i = −J_oi⁻ᵀ μ_i,
        and J_oiᵀ = [[I, 0], [vᵀ, 1]] with v = S R(φ_o) c_i has the inverse [[I, 0], [−vᵀ, 1]].
        """
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        qdd, load_acc, mu, offsets = self._solve(q, qd, tau)
        return ClosedChainMotion(qdd, load_acc, self._wrenches(mu, offsets))

    @staticmethod
    def _wrenches(mu: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """h_i = −J_oi⁻ᵀ μ_i (:meth:`constrained_motion`) from μ and the offsets R(φ_o) c_i."""
        wrenches = np.empty_like(mu)
        wrenches[:, :2] = -mu[:, :2]
        # v·μ_xy with v = S R c = (−o_y, o_x).
        wrenches[:, 2] = -(mu[:, 2] - (offsets[:, 1] * -mu[:, 0] + offsets[:, 0] * mu[:, 1]))
        return wrenches

    def sample(self, q, qd, tau) -> ChainSample:
        """L_i, D_i, D_i q̇_i and :meth:`constrained_motion` at (q, q̇, τ) in one evaluation
        (the float kernel's terms for 3-link arms), for a controller that needs them all."""
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        solution = self._kernel_solution(q.tolist(), qd.tolist(), tau.tolist())
        if solution is not None:
            arms = solution.arms
            mu = np.array(solution.mu).reshape(self.m, K)
            offsets = np.array([t.offset for t in arms])
            motion = ClosedChainMotion(np.array(solution.qdd),
                                       np.array(solution.load_acceleration),
                                       self._wrenches(mu, offsets))
            jacobians = [np.array([t.jacobian[:3], t.jacobian[3:], (1.0, 1.0, 1.0)])
                         for t in arms]
            return ChainSample(np.array([t.pose for t in arms]), jacobians,
                               np.array([t.rate for t in arms]), motion)
        terms = [self._load_terms(i, q[s], None) for i, s in enumerate(self._slices)]
        return ChainSample(np.array([t.pose for t in terms]), [t.jacobian for t in terms],
                           np.array([t.jacobian @ qd[s] for t, s in zip(terms, self._slices)]),
                           self.constrained_motion(q, qd, tau))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q̈ of the constrained closed chain under τ (:meth:`constrained_motion`)."""
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        solution = self._kernel_solution(q.tolist(), qd.tolist(), tau.tolist())
        if solution is not None:
            return np.array(solution.qdd)
        return self._solve_arrays(q, qd, tau)[0]

    def unchecked_forward_dynamics(self, q, qd, tau) -> list[float]:
        """:meth:`forward_dynamics` on sequences of n floats, unchecked, as a list of floats.

        The hot path of a simulation loop that validates once, before its loop (as
        ``runtime.sim.run`` does for the planar arm): the float kernel of
        ``runtime.robots.closed_chain_kernels`` for 3-link arms, equal to
        :meth:`forward_dynamics` to rounding; where the kernel refuses (other arms, a
        non-finite value, a singular system) the result is :meth:`forward_dynamics`'s.
        """
        solution = self._kernel_solution(q, qd, tau)
        if solution is not None:
            return solution.qdd
        return self.forward_dynamics(np.array(q, float), np.array(qd, float),
                                     np.array(tau, float)).tolist()

    def constrained_dynamics(self, q, qd, tau, locked) -> ConstrainedAcceleration:
        """q̈ with q̈_ℓ = 0 at the ``locked`` joints, keeping the closure, and the brake torques
        h_ℓ (N m) (module docstring, "Held motion").

        With more held joints than the chain has freedoms the brake torques are statically
        indeterminate; the least-norm ones are returned (q̈ = 0 either way).

        Raises
        ------
        ValueError
            On a wrong shape, a mask that is not boolean, or a held joint that moves (engage
            its brake with :meth:`engage_brakes` first).
        """
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        locked = np.asarray(locked)
        if locked.shape != (self.n,) or locked.dtype != bool:
            raise ValueError(f"locked must be a boolean mask of shape ({self.n},), got dtype "
                             f"{locked.dtype} and shape {locked.shape}")
        held = np.flatnonzero(locked)
        if np.any(qd[held] != 0.0):
            raise ValueError(f"qd must be 0 at the locked joints {held.tolist()}, "
                             f"got {qd[held].tolist()}")
        qdd, holding = self._held_motion(q.tolist(), qd.tolist(), tau.tolist(), held.tolist())
        return ConstrainedAcceleration(np.array(qdd), np.array(holding))

    def _held_motion(self, q: list, qd: list, tau: list, held: list) -> tuple[list, list]:
        """(q̈, h) as lists of floats with the joints ``held`` (indices) locked, from
        :meth:`unchecked_forward_dynamics` (module docstring, "Held motion")."""
        solve = self.unchecked_forward_dynamics
        base = solve(q, qd, tau)
        holding = [0.0] * self.n
        if not held:
            return base, holding
        columns = []
        for j in held:
            unit = list(tau)
            unit[j] += 1.0
            columns.append([a - b for a, b in zip(solve(q, qd, unit), base)])
        if len(held) == 1:
            values = [-base[held[0]] / columns[0][held[0]]]
        else:
            response = np.array(columns).T
            values = np.linalg.lstsq(response[held], -np.array(base)[held],
                                     rcond=HELD_RCOND)[0].tolist()
        qdd = list(base)
        for value, column in zip(values, columns):
            qdd = [a + value * c for a, c in zip(qdd, column)]
        for j, value in zip(held, values):
            qdd[j], holding[j] = 0.0, value
        return qdd, holding

    def unchecked_constrained_forward_dynamics(self, q, qd, tau, pattern) -> list[float]:
        """:meth:`constrained_dynamics`'s q̈ on sequences of n floats, unchecked, the held
        joints given as a tuple of n bools (the hot path of ``runtime.sim.run``)."""
        return self._held_motion(q, qd, tau, [j for j, p in enumerate(pattern) if p])[0]

    def unchecked_holding_torque(self, q, qd, tau, pattern) -> list[float]:
        """:meth:`constrained_dynamics`'s brake torques, as
        :meth:`unchecked_constrained_forward_dynamics`."""
        return self._held_motion(q, qd, tau, [j for j, p in enumerate(pattern) if p])[1]

    def engage_brakes(self, q, qd, locked) -> np.ndarray:
        """q̇ just after the ``locked`` joints lock (module docstring, "Locking impulse");
        exactly 0 at them."""
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        locked = np.asarray(locked, bool)
        if locked.shape != (self.n,):
            raise ValueError(f"locked has shape {locked.shape}, expected ({self.n},)")
        m, n = self.m, self.n
        kinematics = self.arm_kinematics(q)
        constraint = np.zeros((m * K + int(locked.sum()), K + n))
        for i, (terms, s) in enumerate(zip(kinematics, self._slices)):
            constraint[i * K:(i + 1) * K, :K] = -np.eye(K)
            constraint[i * K:(i + 1) * K, K + s.start:K + s.stop] = terms.jacobian
        constraint[m * K:, K:] = np.eye(n)[locked]
        inverse_mass = np.zeros((K + n, K + n))
        inverse_mass[:K, :K] = np.diag(self._load_inverse)
        inverse_mass[K:, K:] = np.linalg.inv(self.mass_matrix(q))
        rate = np.concatenate([self.load_velocity(q, qd), qd])
        projected = inverse_mass @ constraint.T
        impulse = np.linalg.lstsq(constraint @ projected, constraint @ rate, rcond=HELD_RCOND)[0]
        out = (rate - projected @ impulse)[K:]
        out[locked] = 0.0
        return out

    def end_effector_forces(self, q, qd, tau) -> np.ndarray:
        """h_i of every arm, shape (m, 3) (N, N, N m), :meth:`constrained_motion`."""
        return self.constrained_motion(q, qd, tau).wrenches

    def squeeze(self, q, wrenches) -> SqueezeDecomposition:
        """h_o = J_oqᵀ h and its split h_o = h_om + h_os, Eq. (7.6).

        With Wᵀ = [I, …, I], the orthogonal projection on X_m = Im W is W (WᵀW)⁻¹ Wᵀ, which
        sets every block of h_om to the mean of the blocks of h_o; h_os = h_o − h_om ∈ ker Wᵀ.
        """
        return self.squeeze_at(self.load_pose(q)[2], wrenches)

    def measured_squeeze(self, sample: ChainSample) -> np.ndarray:
        """Γ_s: the first m − 1 blocks of h_os (Eqs. 7.6, 9.5) the model gives at a
        :meth:`sample`, with the load orientation the arms' mean."""
        orientation = sample.poses[:, 2].mean()
        return self.squeeze_at(orientation, sample.motion.wrenches).squeeze[:-1].ravel()

    def squeeze_at(self, load_orientation: float, wrenches) -> SqueezeDecomposition:
        """:meth:`squeeze` with the load orientation φ_o given (where it is already known)."""
        wrenches = np.asarray(wrenches, dtype=float)
        if wrenches.shape != (self.m, K):
            raise ValueError(f"wrenches have shape {wrenches.shape}, expected ({self.m}, {K})")
        projected = np.array([self.grasp_jacobian(i, load_orientation).T @ wrenches[i]
                              for i in range(self.m)])
        motion = np.broadcast_to(projected.mean(axis=0), projected.shape).copy()
        return SqueezeDecomposition(projected, motion, projected - motion, projected.sum(axis=0))

    def squeeze_torque(self, q, squeeze) -> np.ndarray:
        """τ = D_blkᵀ h_sc with D_blk = diag(D_1, …, D_m): the joint torques that change the
        squeeze forces by ``squeeze`` (shape (m, 3), in X_s) and not the motion, Eq. (7.7)."""
        q = self._vector(q, "q")
        squeeze = np.asarray(squeeze, dtype=float)
        return np.concatenate([self.load_jacobian(i, q[s]).T @ squeeze[i]
                               for i, s in enumerate(self._slices)])

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ = M q̈ + b + Jᵀ h realizing a constraint-consistent q̈ with zero squeeze forces.

        The load acceleration is ẍ_o = (1/m) Σ (D_i q̈_i + Ḋ_i q̇_i); the wrenches are the
        motion forces only, h_o = (Wᵀ)^# (M_o ẍ_o + b_o) (every block the same) and
        h_i = J_oi⁻ᵀ h_o,i, so :meth:`forward_dynamics` of the result returns q̈ and
        :meth:`squeeze` of its wrenches is zero.
        """
        q, qd, qdd = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(qdd, "qdd")
        terms = [self._load_terms(i, q[s], qd[s]) for i, s in enumerate(self._slices)]
        load_acc = np.mean([t.jacobian @ qdd[s] + t.product for t, s in zip(terms, self._slices)], axis=0)
        block = (self._load_mass @ load_acc + self._load_bias) / self.m
        tau = self.mass_matrix(q) @ qdd + self.bias_torque(q, qd)
        for i, (t, s) in enumerate(zip(terms, self._slices)):
            wrench = np.linalg.solve(self.grasp_jacobian(i, t.pose[2]).T, block)
            tau[s] += self.tip_jacobian(i, q[s]).T @ wrench
        return tau

    # ------------------------------------------------------------------ reduced model, (9.8)

    def reduced_model(self, q, qd) -> ReducedModel:
        """M̄, C̄ ẋ_o, ḡ and Bᵀ of Eq. (9.8) at (q, q̇), for non-redundant arms (n_i = 3).

        B = [I; D_1⁻¹; …; D_m⁻¹] maps ẋ_o to θ̇ (Eq. 9.1 in this module's signs) and
        Ḃ ẋ_o = [0; −D_i⁻¹ Ḋ_i q̇_i], so M̄ = Bᵀ M_θ B, C̄ ẋ_o = Bᵀ (M_θ Ḃ ẋ_o + [0; C q̇]),
        ḡ = Bᵀ [b_o; g + F]; BᵀAᵀ = 0 removes the constraint (squeeze) forces.
        """
        q, qd = self._vector(q, "q"), self._vector(qd, "qd")
        mass = self._load_mass.copy()
        coriolis, gravity = np.zeros(K), self._load_bias.copy()
        input_map = np.zeros((K, self.n))
        for i, (arm, s) in enumerate(zip(self.arms, self._slices)):
            terms = self._load_terms(i, q[s], qd[s])
            jacobian, product = terms.jacobian, terms.product
            inverse = np.linalg.inv(jacobian)                  # D_i⁻¹, 3 × 3
            arm_mass = arm.mass_matrix(q[s])
            mass += inverse.T @ arm_mass @ inverse
            coriolis += inverse.T @ (arm.coriolis_matrix(q[s], qd[s]) @ qd[s]
                                     - arm_mass @ inverse @ product)
            gravity += inverse.T @ (arm.gravity_torque(q[s]) + arm.friction_torque(qd[s]))
            input_map[:, s] = inverse.T
        return ReducedModel(mass, coriolis, gravity, input_map)

    # ------------------------------------------------------------------ energies, linearization

    def kinetic_energy(self, q, qd) -> float:
        """T = ½ q̇ᵀ M q̇ + ½ ẋ_oᵀ M_o ẋ_o (J): arms and load."""
        qd = self._vector(qd, "qd")
        load_velocity = self.load_velocity(q, qd)
        return float(0.5 * qd @ self.mass_matrix(q) @ qd
                     + 0.5 * load_velocity @ self._load_mass @ load_velocity)

    def potential_energy(self, q) -> float:
        """V = Σ V_i + m_o g y_o (J), each arm's V relative to its base height."""
        q = self._vector(q, "q")
        arms = sum(arm.potential_energy(q[s]) for arm, s in zip(self.arms, self._slices))
        return float(arms + self._load_bias[1] * self.load_pose(q)[1])

    def linearize(self, q, qd, tau) -> Linearization:
        """Jacobians of ẋ = [q̇; q̈(q, q̇, τ)] of the constrained dynamics, by central
        differences of :meth:`forward_dynamics` (relative step :data:`LINEARIZE_STEP`)."""
        q, qd, tau = self._vector(q, "q"), self._vector(qd, "qd"), self._vector(tau, "tau")
        n = self.n
        point = np.concatenate([q, qd, tau])

        def rates(x):
            return self.forward_dynamics(x[:n], x[n:2 * n], x[2 * n:])

        jac = np.empty((n, 3 * n))
        for j in range(3 * n):
            step = LINEARIZE_STEP * max(1.0, abs(point[j]))
            up, down = point.copy(), point.copy()
            up[j] += step
            down[j] -= step
            jac[:, j] = (rates(up) - rates(down)) / (2 * step)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:] = jac[:, :2 * n]
        b = np.zeros((2 * n, n))
        b[n:] = jac[:, 2 * n:]
        return Linearization(a, b)


# ---------------------------------------------------------------------- storage


def to_group(robot: ClosedChain) -> Group:
    """The chain as an artifact group: ``arm1``…``armm`` planar-arm groups, ``bases`` (m, 3)
    and ``grasps`` (m, 3) datasets (m, m, rad), load and Baumgarte gains as attributes."""
    items = {f"arm{i + 1}": planar_arm.to_group(arm) for i, arm in enumerate(robot.arms)}
    items.update(bases=np.array(robot.bases), grasps=np.array(robot.grasps))
    return Group(attrs={"model": NAME, "arms": robot.m, "load_mass": robot.load.mass,
                        "load_inertia": robot.load.inertia,
                        "baumgarte_alpha": robot.baumgarte[0],
                        "baumgarte_beta": robot.baumgarte[1]}, items=items)


def from_group(group: Group) -> ClosedChain:
    """The ClosedChain stored by :func:`to_group`; ArtifactError if anything is off."""
    if not isinstance(group, Group) or group.attrs.get("model") != NAME:
        raise ArtifactError(f"robot group is missing or is not a '{NAME}' model")
    count = group.attrs.get("arms")
    if np.ndim(count) != 0 or np.asarray(count).dtype.kind not in "iu" or not 2 <= count <= 16:
        raise ArtifactError(f"closed chain 'arms' attribute is {count!r}, expected 2..16")
    arrays = {}
    for name in ("bases", "grasps"):
        value = group.items.get(name)
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f":
            raise ArtifactError(f"closed chain dataset '{name}' is missing or not float")
        arrays[name] = value
    try:
        arms = [planar_arm.from_group(group.items.get(f"arm{i + 1}")) for i in range(int(count))]
        load = RigidLoad(float(group.attrs.get("load_mass", np.nan)),
                         float(group.attrs.get("load_inertia", np.nan)))
        gains = (float(group.attrs.get("baumgarte_alpha", np.nan)),
                 float(group.attrs.get("baumgarte_beta", np.nan)))
        return ClosedChain(arms, arrays["bases"], arrays["grasps"], load, gains)
    except (ValueError, TypeError) as exc:
        raise ArtifactError(f"closed chain parameters are invalid: {exc}") from None


#: The robot class whose instances :func:`to_group` stores.
MODEL = ClosedChain
