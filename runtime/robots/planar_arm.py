"""Rigid-body dynamics of an n-link planar serial arm, the robot model of Eq. (2.1).

The arm obeys (Eq. 2.1)

    τ = M(q) q̈ + C(q, q̇) q̇ + F(q̇) + G(q),

with relative joint angles q (radians, joint i measured from link i−1).  Link i has mass m_i,
length l_i, centre of mass at distance lc_i from joint i along the link and inertia I_i about its
centre of mass (normal to the plane).  An optional point payload sits at the tip of the last link,
friction is viscous, F(q̇) = diag(f_v) q̇, and gravity g acts along −y of the arm's plane.

Derivation (valid for any n, and the basis of every formula below).  The absolute link angles are
φ = L q with L the lower-triangular matrix of ones.  The centre of mass of link i moves with

    ċ_i = Σ_k a_ik φ̇_k (−sin φ_k, cos φ_k),   a_ik = l_k (k < i),  lc_i (k = i),  0 (k > i),

so the kinetic energy is T = ½ φ̇ᵀ (D ∘ cos(φ_k − φ_j)) φ̇ with a constant symmetric matrix D,

    D_kk = δ_k = m_k lc_k² + I_k + l_k² μ_k,      D_kj = D_jk = l_k β_j   (k < j),
    β_k = m_k lc_k + l_k μ_k,                      μ_k = Σ_{i>k} m_i + payload,

μ_k being the mass carried at the distal end of link k.  The potential energy is
V = g Σ_k β_k sin φ_k.  In absolute angles the Christoffel form of the Coriolis matrix is
Cφ_kj = D_kj sin(φ_k − φ_j) φ̇_j, and because φ = L q is linear the joint-space quantities are
M = Lᵀ Mφ L, C = Lᵀ Cφ L and G = Lᵀ (g β ∘ cos φ).  The dynamics are linear in
θ = (δ_k, β_k, f_v,k)_{k=1..n} once the link lengths and g are known (Property 4.1, Eq. 4.1).

Derivatives (for :meth:`PlanarArm.linearize`).  Write S = D ∘ sin(φ_k − φ_j),
K = D ∘ cos(φ_k − φ_j), α = L q̈ and ω = φ̇ = L q̇.  The absolute-angle torque is
τφ = K α + S ω² + g β ∘ cos φ (ω² elementwise), and differentiating each entry,

    ∂τφ/∂φ = S diag(α) − diag(S α) + diag(K ω²) − K diag(ω²) − diag(g β ∘ sin φ),
    ∂τφ/∂ω = 2 S diag(ω).

With φ = L q, ∂(M q̈ + b)/∂q at fixed q̇, q̈ is Lᵀ (∂τφ/∂φ) L, and
∂b/∂q̇ = Lᵀ (∂τφ/∂ω) L + diag(f_v).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial

import numpy as np

from runtime.artifact import Group
from runtime.errors import ArtifactError
from runtime.robots.linearization import Linearization
from runtime.robots.actuation import constrained_dynamics
from runtime.robots.planar_kernels import HeldKernels, held_kernels, kernels, regressor3

#: The ``model`` attribute of a stored planar arm (:func:`to_group`).
NAME = "planar_arm"

_LINK_KEYS = ("mass", "length", "com", "inertia")
_ARM_KEYS = ("links", "viscous_friction", "gravity", "payload")
_STORED_ARRAYS = ("masses", "lengths", "coms", "inertias", "viscous_friction")


#: Largest magnitude of any arm parameter (kg, m, kg m², N m s/rad, m/s²): far above any
#: manipulator, and far enough below overflow that products such as l²·m in M(q) and its
#: derivatives stay finite.
PARAMETER_LIMIT = 1e6


def _parameter_array(value, name: str, n: int | None = None) -> np.ndarray:
    """A finite 1-D float copy of ``value`` (of length ``n`` if given), marked read-only."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {value!r}") from exc
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {array.shape}")
    if n is not None and array.size != n:
        raise ValueError(f"{name} has {array.size} entries, expected {n} (one per link)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has non-finite entries: {array.tolist()}")
    if np.any(np.abs(array) > PARAMETER_LIMIT):
        raise ValueError(f"{name} has entries beyond ±{PARAMETER_LIMIT:g} (SI units): "
                         f"{array.tolist()}")
    array.setflags(write=False)
    return array


def _parameter_scalar(value, name: str) -> float:
    """``value`` as a finite float."""
    try:
        scalar = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(scalar):
        raise ValueError(f"{name} must be finite, got {scalar}")
    if abs(scalar) > PARAMETER_LIMIT:
        raise ValueError(f"{name} must lie within ±{PARAMETER_LIMIT:g} (SI units), got {scalar:g}")
    return scalar


class PlanarArm:
    """An n-link planar serial arm with revolute joints, the robot of Eq. (2.1).

    Parameters
    ----------
    masses, lengths, coms, inertias : array_like, shape (n,)
        Link masses m_i (kg), lengths l_i (m), centre-of-mass distances lc_i from joint i (m,
        within [0, l_i]) and inertias I_i about the centre of mass (kg m²).
    viscous_friction : float or array_like, shape (n,), optional
        Viscous coefficients f_v (N m s/rad), F(q̇) = diag(f_v) q̇; a scalar applies to every
        joint.
    gravity : float, optional
        Gravitational acceleration g ≥ 0 (m/s²) acting along −y; 0 for a horizontal arm.
    payload : float, optional
        Point mass (kg) at the tip of the last link.

    Raises
    ------
    ValueError
        If a parameter is non-finite, of the wrong length or physically impossible; the message
        names the field.

    Notes
    -----
    Instances are immutable: the parameter arrays are read-only and every modification
    (:meth:`scaled`, :meth:`with_payload`) returns a new arm.
    """

    __slots__ = ("_masses", "_lengths", "_coms", "_inertias", "_friction", "_gravity",
                 "_payload", "_joint_inertias", "_first_moments", "_coupling", "_lower",
                 "_lower_t", "_gravity_moments", "_kernels", "_held_kernels", "_regressor3")

    def __init__(self, masses, lengths, coms, inertias, *, viscous_friction=0.0, gravity=0.0,
                 payload=0.0):
        masses = _parameter_array(masses, "masses")
        n = masses.size
        lengths = _parameter_array(lengths, "lengths", n)
        coms = _parameter_array(coms, "coms", n)
        inertias = _parameter_array(inertias, "inertias", n)
        if np.ndim(viscous_friction) == 0:
            viscous_friction = np.full(n, _parameter_scalar(viscous_friction, "viscous_friction"))
        friction = _parameter_array(viscous_friction, "viscous_friction", n)
        gravity = _parameter_scalar(gravity, "gravity")
        payload = _parameter_scalar(payload, "payload")
        for name, values in (("masses", masses), ("lengths", lengths), ("inertias", inertias)):
            if np.any(values <= 0):
                raise ValueError(f"{name} must all be positive, got {values.tolist()}")
        if np.any(coms < 0) or np.any(coms > lengths):
            raise ValueError(f"coms must lie within [0, length] of their link, got coms "
                             f"{coms.tolist()} for lengths {lengths.tolist()}")
        if np.any(friction < 0):
            raise ValueError(f"viscous_friction must be non-negative, got {friction.tolist()}")
        if gravity < 0:
            raise ValueError(f"gravity is the magnitude g >= 0 of an acceleration along -y, "
                             f"got {gravity}")
        if payload < 0:
            raise ValueError(f"payload must be non-negative, got {payload}")

        self._masses, self._lengths, self._coms, self._inertias = masses, lengths, coms, inertias
        self._friction, self._gravity, self._payload = friction, gravity, payload

        # μ_k: the mass carried at the distal end of link k (outboard links and the payload).
        outboard = np.concatenate([np.cumsum(masses[::-1])[::-1][1:], [0.0]]) + payload
        self._joint_inertias = masses * coms**2 + inertias + lengths**2 * outboard      # δ_k
        self._first_moments = masses * coms + lengths * outboard                      # β_k
        k, j = np.indices((n, n))
        coupling = np.where(k < j, lengths[np.minimum(k, j)] * self._first_moments[np.maximum(k, j)],
                            0.0)
        self._coupling = coupling + coupling.T + np.diag(self._joint_inertias)        # D
        self._lower = np.tril(np.ones((n, n)))                                       # φ = L q
        self._lower_t = np.ascontiguousarray(self._lower.T)
        self._gravity_moments = gravity * self._first_moments
        for array in (self._joint_inertias, self._first_moments, self._coupling, self._lower,
                      self._lower_t, self._gravity_moments):
            array.setflags(write=False)
        self._kernels = kernels(self._coupling, self._gravity_moments, self._friction)
        self._held_kernels: dict[tuple, HeldKernels] = {}     # per lock pattern, on first use
        self._regressor3 = partial(regressor3, float(lengths[0]), float(lengths[1]),
                                   float(gravity)) if n == 3 else None

    # ------------------------------------------------------------------ parameters

    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return self._masses.size

    @property
    def masses(self) -> np.ndarray:
        """Link masses m_i (kg), read-only."""
        return self._masses

    @property
    def lengths(self) -> np.ndarray:
        """Link lengths l_i (m), read-only."""
        return self._lengths

    @property
    def coms(self) -> np.ndarray:
        """Centre-of-mass distances lc_i from joint i along link i (m), read-only."""
        return self._coms

    @property
    def inertias(self) -> np.ndarray:
        """Link inertias I_i about their centre of mass (kg m²), read-only."""
        return self._inertias

    @property
    def viscous_friction(self) -> np.ndarray:
        """Viscous friction coefficients f_v (N m s/rad), one per joint, read-only."""
        return self._friction

    @property
    def gravity(self) -> float:
        """Gravitational acceleration g (m/s²) along −y."""
        return self._gravity

    @property
    def coupling_matrix(self) -> np.ndarray:
        """The constant symmetric matrix D of the kinetic energy (module docstring), read-only,
        shape (n, n): T = ½ φ̇ᵀ (D ∘ cos(φ_k − φ_j)) φ̇."""
        return self._coupling

    @property
    def gravity_moments(self) -> np.ndarray:
        """g β_k (N m), read-only, shape (n,): G(q) = Lᵀ (g β ∘ cos φ)."""
        return self._gravity_moments

    @property
    def payload(self) -> float:
        """Point mass (kg) at the tip of the last link."""
        return self._payload

    def __repr__(self) -> str:
        return (f"PlanarArm(masses={self._masses.tolist()}, lengths={self._lengths.tolist()}, "
                f"coms={self._coms.tolist()}, inertias={self._inertias.tolist()}, "
                f"viscous_friction={self._friction.tolist()}, gravity={self._gravity}, "
                f"payload={self._payload})")

    @classmethod
    def from_dict(cls, d: Mapping) -> "PlanarArm":
        """Build an arm from a mapping such as a parsed YAML robot description.

        Parameters
        ----------
        d : Mapping
            ``links``: a non-empty list of mappings with keys ``mass``, ``length``, ``com`` and
            ``inertia``; optional ``viscous_friction`` (scalar or one per link), ``gravity`` and
            ``payload`` (all default 0).

        Returns
        -------
        PlanarArm

        Raises
        ------
        ValueError
            On a missing or unknown key (typos would otherwise silently become defaults) or an
            invalid value; the message names the key.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"robot description must be a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - set(_ARM_KEYS))
        if unknown:
            raise ValueError(f"unknown robot key(s) {unknown}; expected some of {list(_ARM_KEYS)}")
        links = d.get("links")
        if isinstance(links, (str, bytes)) or not isinstance(links, (list, tuple)) or not links:
            raise ValueError("links must be a non-empty list of {mass, length, com, inertia}")
        columns = {key: [] for key in _LINK_KEYS}
        for index, link in enumerate(links):
            if not isinstance(link, Mapping):
                raise ValueError(f"links[{index}] must be a mapping, got {type(link).__name__}")
            missing = [key for key in _LINK_KEYS if key not in link]
            extra = sorted(set(link) - set(_LINK_KEYS))
            if missing or extra:
                raise ValueError(f"links[{index}] has missing key(s) {missing} and unknown key(s) "
                                 f"{extra}; expected exactly {list(_LINK_KEYS)}")
            for key in _LINK_KEYS:
                columns[key].append(_parameter_scalar(link[key], f"links[{index}].{key}"))
        return cls(columns["mass"], columns["length"], columns["com"], columns["inertia"],
                   viscous_friction=d.get("viscous_friction", 0.0), gravity=d.get("gravity", 0.0),
                   payload=d.get("payload", 0.0))

    def to_dict(self) -> dict:
        """The arm as plain floats and lists, the inverse of :meth:`from_dict`."""
        return {
            "links": [{"mass": float(m), "length": float(l), "com": float(c), "inertia": float(i)}
                      for m, l, c, i in zip(self._masses, self._lengths, self._coms,
                                            self._inertias)],
            "viscous_friction": self._friction.tolist(),
            "gravity": self._gravity,
            "payload": self._payload,
        }

    def __reduce__(self):
        """Pickle by the parameters (the generated kernels are closures, rebuilt on load), so an
        arm can be sent to campaign worker processes."""
        return PlanarArm.from_dict, (self.to_dict(),)

    def scaled(self, *, mass=1.0, inertia=1.0, friction=1.0) -> "PlanarArm":
        """A copy with link masses, inertias and friction multiplied, to model mismatch.

        Parameters
        ----------
        mass, inertia : float, optional
            Positive factors on the link masses m_i and the link inertias I_i.  The payload is
            left unchanged (set it with :meth:`with_payload`).
        friction : float, optional
            Non-negative factor on the viscous friction coefficients.

        Returns
        -------
        PlanarArm
            Same kinematics (lengths, centres of mass) and gravity, so its :meth:`regressor`
            is the same and only :meth:`parameter_vector` changes.
        """
        mass, inertia, friction = (_parameter_scalar(value, name) for value, name in
                                   ((mass, "mass"), (inertia, "inertia"), (friction, "friction")))
        if mass <= 0 or inertia <= 0 or friction < 0:
            raise ValueError(f"scale factors must satisfy mass > 0, inertia > 0, friction >= 0; "
                             f"got mass={mass}, inertia={inertia}, friction={friction}")
        return PlanarArm(self._masses * mass, self._lengths, self._coms, self._inertias * inertia,
                         viscous_friction=self._friction * friction, gravity=self._gravity,
                         payload=self._payload)

    def with_payload(self, payload: float) -> "PlanarArm":
        """A copy carrying a point mass ``payload`` (kg) at the tip instead of the current one."""
        return PlanarArm(self._masses, self._lengths, self._coms, self._inertias,
                         viscous_friction=self._friction, gravity=self._gravity, payload=payload)

    # ------------------------------------------------------------------ dynamics, Eq. (2.1)

    def _joint_vector(self, x, name: str) -> np.ndarray:
        """``x`` as a float array of shape (n,); checked because broadcasting would hide errors."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self._masses.size,):
            raise ValueError(f"{name} has shape {x.shape}, expected ({self._masses.size},)")
        return x

    def _absolute(self, x, name: str) -> np.ndarray:
        """The absolute-angle counterpart L x of a joint-space vector (angle, rate or acceleration)."""
        return self._lower @ self._joint_vector(x, name)

    def _angle_differences(self, q):
        """Absolute angles φ and the matrices cos(φ_k − φ_j), sin(φ_k − φ_j)."""
        phi = self._absolute(q, "q")
        difference = phi[:, None] - phi
        return phi, np.cos(difference), np.sin(difference)

    def _mass_from(self, cos_d) -> np.ndarray:
        """M = Lᵀ (D ∘ cos(φ_k − φ_j)) L, symmetrized because the products round asymmetrically."""
        mass = self._lower_t @ (self._coupling * cos_d) @ self._lower
        return 0.5 * (mass + mass.T)

    def mass_matrix(self, q) -> np.ndarray:
        """The inertia matrix M(q) of Eq. (2.1).

        Parameters
        ----------
        q : array_like, shape (n,)
            Relative joint angles (rad).

        Returns
        -------
        numpy.ndarray, shape (n, n)
            Symmetric positive definite; M = Lᵀ (D ∘ cos(φ_k − φ_j)) L (module docstring).
        """
        return self._mass_from(self._angle_differences(q)[1])

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """The Coriolis/centripetal matrix C(q, q̇) of Eq. (2.1) in Christoffel form.

        Built from the Christoffel symbols of M, so Ṁ − 2C is skew-symmetric (the passivity
        property adaptive and passivity-based laws rely on).

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        numpy.ndarray, shape (n, n)
            C = Lᵀ Cφ L with Cφ_kj = D_kj sin(φ_k − φ_j) φ̇_j.
        """
        _, _, sin_d = self._angle_differences(q)
        phid = self._absolute(qd, "qd")
        return self._lower_t @ ((self._coupling * sin_d) * phid) @ self._lower

    def friction_torque(self, qd) -> np.ndarray:
        """The viscous friction torque F(q̇) = diag(f_v) q̇ of Eq. (2.1), shape (n,)."""
        return self._friction * self._joint_vector(qd, "qd")

    def gravity_torque(self, q) -> np.ndarray:
        """The gravity torque G(q) = ∂V/∂q of Eq. (2.1), shape (n,)."""
        phi = self._absolute(q, "q")
        return self._lower_t @ (self._gravity_moments * np.cos(phi))

    def _bias_from(self, phi, sin_d, qd) -> np.ndarray:
        """C q̇ + F + G given the absolute angles and sin(φ_k − φ_j) already evaluated."""
        phid = self._lower @ qd
        absolute = (self._coupling * sin_d) @ (phid * phid) + self._gravity_moments * np.cos(phi)
        return self._lower_t @ absolute + self._friction * qd

    def bias_torque(self, q, qd) -> np.ndarray:
        """The bias torque b(q, q̇) = C(q, q̇) q̇ + F(q̇) + G(q) of Eq. (2.2), shape (n,)."""
        phi, _, sin_d = self._angle_differences(q)
        return self._bias_from(phi, sin_d, self._joint_vector(qd, "qd"))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """The joint torque τ = M(q) q̈ + b(q, q̇) of Eq. (2.1), shape (n,)."""
        phi, cos_d, sin_d = self._angle_differences(q)
        return (self._mass_from(cos_d) @ self._joint_vector(qdd, "qdd")
                + self._bias_from(phi, sin_d, self._joint_vector(qd, "qd")))

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """The joint acceleration q̈ = M(q)⁻¹ (τ − b(q, q̇)) solving Eq. (2.1), shape (n,).

        M and b share one evaluation of the trigonometric terms, and the linear system is solved
        rather than M inverted.
        """
        phi, cos_d, sin_d = self._angle_differences(q)
        bias = self._bias_from(phi, sin_d, self._joint_vector(qd, "qd"))
        return np.linalg.solve(self._mass_from(cos_d), self._joint_vector(tau, "tau") - bias)

    def unchecked_forward_dynamics(self, q, qd, tau) -> list[float]:
        """:meth:`forward_dynamics` on sequences of n floats, unchecked, as a list of floats.

        The hot path of ``runtime.sim.run`` (which validates once, before its loop): the
        unrolled kernel of ``runtime.robots.planar_kernels``, equal to :meth:`forward_dynamics`
        to rounding.  Where the kernel's ``math`` calls refuse a non-finite value, the result
        is :meth:`forward_dynamics`'s (NaN or inf entries, as numpy gives them).
        """
        try:
            return self._kernels.forward(q, qd, tau)
        except (ValueError, ArithmeticError):
            return self.forward_dynamics(np.array(q, float), np.array(qd, float),
                                         np.array(tau, float)).tolist()

    @property
    def unchecked_forward_scalars(self):
        """For three links, :meth:`unchecked_forward_dynamics`'s kernel on nine floats as
        arguments, ``(q1, q2, q3, v1, v2, v3, t1, t2, t3) -> (a1, a2, a3)``, which raises
        where ``math`` refuses a non-finite value (``runtime.integration.rk4_step3_scalars``
        then falls back to :meth:`unchecked_forward_dynamics`); None for other n."""
        return self._kernels.forward_scalars

    @property
    def unchecked_rk4_step3(self):
        """For three links, ``step(fallback, h, q, qd, u, d0, d_half, d1) -> (q⁺, q̇⁺, finite)``:
        ``runtime.integration.rk4_step3_scalars(self.unchecked_forward_scalars)`` with the
        kernel written into its four stages, bit for bit
        (``runtime.robots.planar_kernels.rk4_forward3``); None for other n."""
        return self._kernels.rk4_step

    @property
    def unchecked_inverse_scalars(self):
        """For three links, :meth:`unchecked_inverse_dynamics`'s kernel on nine floats as
        arguments, ``(q1, q2, q3, v1, v2, v3, a1, a2, a3) -> [τ1, τ2, τ3]``, bit for bit
        (``runtime.robots.planar_kernels.inverse3_scalars``), which raises where ``math``
        refuses a non-finite value; None for other n."""
        return self._kernels.inverse_scalars

    def unchecked_constrained_forward_dynamics(self, q, qd, tau, held) -> list[float]:
        """The accelerations of ``constrained_dynamics(self, q, qd, tau, held)`` (Eq. 6.2) on
        sequences of n floats, unchecked, as a list of floats.

        ``held`` is a sequence of n booleans (True where a brake holds the joint) and q̇ must
        be 0 there, as ``runtime.robots.actuation.constrained_dynamics`` requires; only the
        unlocked block of M q̈ = τ − b is factorized, by the kernel generated for the lock
        pattern (``runtime.robots.planar_kernels.held_kernels``).  Equal to
        ``constrained_dynamics`` to rounding; its result where the kernel refuses a
        non-finite value.
        """
        try:
            return self._held(held).forward(q, qd, tau)
        except (ValueError, ArithmeticError):
            return self._numpy_constrained(q, qd, tau, held).qdd.tolist()

    def unchecked_holding_torque(self, q, qd, tau, held) -> list[float]:
        """The brake torques of ``constrained_dynamics(self, q, qd, tau, held)`` on sequences
        of n floats, unchecked, as a list of floats (as
        :meth:`unchecked_constrained_forward_dynamics`)."""
        try:
            return self._held(held).holding(q, qd, tau)
        except (ValueError, ArithmeticError):
            return self._numpy_constrained(q, qd, tau, held).holding.tolist()

    def _held(self, held) -> HeldKernels:
        """The constrained kernels of the lock pattern ``held``, generated on first use (a
        tuple of bools is looked up as it is, any other sequence converted first)."""
        try:
            return self._held_kernels[held]
        except (KeyError, TypeError):
            key = tuple(map(bool, held))
            if key not in self._held_kernels:
                self._held_kernels[key] = held_kernels(self._coupling, self._gravity_moments,
                                                       self._friction, key)
            return self._held_kernels[key]

    def _numpy_constrained(self, q, qd, tau, held):
        return constrained_dynamics(self, np.array(q, float), np.array(qd, float),
                                    np.array(tau, float), np.array(held, bool))

    def unchecked_inverse_dynamics(self, q, qd, qdd) -> list[float]:
        """:meth:`inverse_dynamics` on sequences of n floats, unchecked, as a list of floats
        (the kernel of ``runtime.robots.planar_kernels``; numpy's result where it refuses)."""
        try:
            return self._kernels.torque(q, qd, qd, qdd)
        except (ValueError, ArithmeticError):
            return self.unchecked_torque(q, qd, qd, qdd)

    def unchecked_torque(self, q, qd, v, a) -> list[float]:
        """M(q) a + C(q, q̇) v + F(q̇) + G(q) (Eq. 2.1 in the regressor form of Property 4.1)
        on sequences of n floats, unchecked, as a list of floats; numpy's result where the
        kernel refuses a non-finite value."""
        try:
            return self._kernels.torque(q, qd, v, a)
        except (ValueError, ArithmeticError):
            q, qd, v, a = (np.array(x, float) for x in (q, qd, v, a))
            return (self.mass_matrix(q) @ a + self.coriolis_matrix(q, qd) @ v
                    + self.friction_torque(qd) + self.gravity_torque(q)).tolist()

    def kinetic_energy(self, q, qd) -> float:
        """The kinetic energy T = ½ q̇ᵀ M(q) q̇ (J)."""
        qd = self._joint_vector(qd, "qd")
        return float(0.5 * qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """The gravitational potential energy V = g Σ_k β_k sin φ_k (J), zero on the x axis."""
        phi = self._absolute(q, "q")
        return float(self._gravity_moments @ np.sin(phi))

    def linearize(self, q, qd, tau) -> Linearization:
        """The Jacobians of the state equation ẋ = f(x, τ) at one operating point.

        With x = [q; q̇] and f(x, τ) = [q̇; M(q)⁻¹ (τ − b(q, q̇))] from Eq. (2.1),

            A = [[0, I], [−M⁻¹ ∂(M q̈ + b)/∂q, −M⁻¹ ∂b/∂q̇]],   B = [[0], [M⁻¹]],

        with q̈ the acceleration f gives at (q, q̇, τ); the derivatives are the closed forms of
        the module docstring, so A and B are exact (no finite differences).

        Parameters
        ----------
        q, qd, tau : array_like, shape (n,)
            Operating point: joint angles (rad), velocities (rad/s) and torques (N m).

        Returns
        -------
        Linearization
            ``A`` of shape (2 n, 2 n) and ``B`` of shape (2 n, n).

        Notes
        -----
        Sect. 6.3 linearizes the reduced model (6.3) of the controlled joints about (q₀, q̇₀)
        with B̄ = [0; M̄⁻¹]; for a fully actuated arm M̄ = M and b̄ = b, and its Ā is this A with
        the term (∂M⁻¹/∂q) τ₀ left out, i.e. this A at τ = 0.  At the operating points of
        Table 6.3 (q̇₀ = 0 on a horizontal arm) b = 0, so τ = 0 holds the arm still and the two
        agree.  The error coordinates x^d − x of Eq. (6.4) leave A unchanged, and Eq. (6.4)
        then adds B̄ [K_P K_D] for the PD pre-compensation.
        """
        n = self._masses.size
        phi, cos_d, sin_d = self._angle_differences(q)
        qd = self._joint_vector(qd, "qd")
        mass = self._mass_from(cos_d)
        qdd = np.linalg.solve(mass, self._joint_vector(tau, "tau") - self._bias_from(phi, sin_d, qd))
        sine = self._coupling * sin_d
        cosine = self._coupling * cos_d
        alpha = self._lower @ qdd
        omega = self._lower @ qd
        omega_sq = omega * omega
        d_absolute = (sine * alpha - cosine * omega_sq
                      + np.diag(cosine @ omega_sq - sine @ alpha
                                - self._gravity_moments * np.sin(phi)))
        d_position = self._lower_t @ d_absolute @ self._lower
        d_velocity = self._lower_t @ (2.0 * sine * omega) @ self._lower + np.diag(self._friction)
        acceleration_rows = np.linalg.solve(mass, np.hstack([-d_position, -d_velocity, np.eye(n)]))
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:] = acceleration_rows[:, :2 * n]
        b = np.zeros((2 * n, n))
        b[n:] = acceleration_rows[:, 2 * n:]
        return Linearization(a, b)

    # ------------------------------------------------------------------ kinematics

    def joint_positions(self, q) -> np.ndarray:
        """Positions (m) of the base, of joints 2..n and of the tip, shape (n + 1, 2)."""
        phi = self._absolute(q, "q")
        positions = np.zeros((self._masses.size + 1, 2))
        positions[1:, 0] = np.cumsum(self._lengths * np.cos(phi))
        positions[1:, 1] = np.cumsum(self._lengths * np.sin(phi))
        return positions

    def tip_pose(self, q) -> np.ndarray:
        """Tip position x, y (m) and orientation Σ q (rad, not wrapped), shape (3,)."""
        phi = self._absolute(q, "q")
        return np.array([self._lengths @ np.cos(phi), self._lengths @ np.sin(phi), phi[-1]])

    def jacobian(self, q) -> np.ndarray:
        """The tip Jacobian ∂ tip_pose / ∂q, shape (3, n).

        Column j sums the tangential velocities of links j..n, since joint j turns all of them.
        """
        phi = self._absolute(q, "q")
        jacobian = np.ones((3, self._masses.size))
        jacobian[0] = (-self._lengths * np.sin(phi)) @ self._lower
        jacobian[1] = (self._lengths * np.cos(phi)) @ self._lower
        return jacobian

    # ------------------------------------------------------------------ Property 4.1, Eq. (4.1)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the entries of :meth:`parameter_vector`, three per link.

        ``link{k}_joint_inertia`` is δ_k = m_k lc_k² + I_k + l_k² μ_k (inertia of link k about
        joint k with the outboard mass μ_k at its tip), ``link{k}_first_moment`` is
        β_k = m_k lc_k + l_k μ_k (kg m) and ``joint{k}_viscous_friction`` is f_v,k.
        """
        return tuple(name for k in range(1, self._masses.size + 1)
                     for name in (f"link{k}_joint_inertia", f"link{k}_first_moment",
                                  f"joint{k}_viscous_friction"))

    def parameter_vector(self) -> np.ndarray:
        """The dynamic parameters θ of the linear parameterization, Property 4.1 / Eq. (4.1).

        Returns
        -------
        numpy.ndarray, shape (3 n,)
            (δ_1, β_1, f_v,1, δ_2, β_2, f_v,2, ..., δ_n, β_n, f_v,n), see
            :attr:`parameter_names`; the payload is folded into μ_k, so into every link's terms.

        Notes
        -----
        With the link lengths and g known, every inertial effect of an n-link planar arm enters
        through these 2n combinations (the standard base set), plus n friction coefficients.
        For a horizontal arm (g = 0) β_1 does not enter the dynamics at all: its regressor
        column is identically zero, so an adaptive law (Eq. 4.4) leaves its estimate unchanged.
        It is kept so that θ has the same layout for every arm with n links.
        """
        theta = np.empty(3 * self._masses.size)
        theta[0::3] = self._joint_inertias
        theta[1::3] = self._first_moments
        theta[2::3] = self._friction
        return theta

    def regressor(self, q, qd, v, a) -> np.ndarray:
        """The regressor Y of Property 4.1 / Eq. (4.1), used by the adaptive law of Eq. (4.4).

        Parameters
        ----------
        q, qd : array_like, shape (n,)
            Joint angles (rad) and velocities (rad/s).
        v, a : array_like, shape (n,)
            The vectors multiplying C and M, e.g. the reference velocity q̇_r and acceleration
            q̈_r of a Slotine–Li adaptive law.

        Returns
        -------
        numpy.ndarray, shape (n, 3 n)
            Y(q, q̇, v, a) with M(q) a + C(q, q̇) v + F(q̇) + G(q) = Y θ exactly, θ being
            :meth:`parameter_vector`.  Y depends only on the lengths and g, so arms that differ
            only in masses, centres of mass, inertias, friction or payload share it and
            Y (θ_1 − θ_2) is their model difference.
        """
        n = self._masses.size
        if self._regressor3 is not None:     # three links: the closed form on floats
            values = [self._joint_vector(x, name).tolist() for x, name in
                      ((q, "q"), (qd, "qd"), (v, "v"), (a, "a"))]
            try:
                rows = self._regressor3(*values)
            except (ValueError, ArithmeticError):           # math refuses a non-finite angle
                rows = [[math.nan]]
            if math.isfinite(sum(map(sum, rows))):
                return np.array(rows)
            # a non-finite entry: numpy's result below (its NaN and inf pattern)
        phi, cos_d, sin_d = self._angle_differences(q)
        qd = self._joint_vector(qd, "qd")
        phid = self._lower @ qd
        velocity = self._absolute(v, "v")
        acceleration = self._absolute(a, "a")
        # coupling[k, j] multiplies D_kj in the absolute-angle torque of link k.
        coupling = cos_d * acceleration + sin_d * (phid * velocity)
        # D_kj = l_min(k,j) β_max(k,j): β_j collects l_k coupling[k, j] from the rows k < j and
        # Σ_{m<j} l_m coupling[j, m] (plus gravity) in its own row j.
        first_moment = np.triu(self._lengths[:, None] * coupling, 1)
        first_moment[np.diag_indices(n)] = (np.tril(coupling, -1) @ self._lengths
                                            + self._gravity * np.cos(phi))
        regressor = np.empty((n, 3 * n))
        regressor[:, 0::3] = self._lower_t * acceleration
        regressor[:, 1::3] = self._lower_t @ first_moment
        regressor[:, 2::3] = np.diag(qd)
        return regressor


# ---------------------------------------------------------------------- storage


def to_group(robot: PlanarArm) -> Group:
    """The arm as an artifact group: link parameters as (n,) datasets (kg, m, m, kg m²,
    N m s/rad), ``model``, ``gravity`` and ``payload`` as attributes."""
    return Group(attrs={"model": NAME, "gravity": float(robot.gravity),
                        "payload": float(robot.payload)},
                 items={name: np.array(getattr(robot, name), dtype=float)
                        for name in _STORED_ARRAYS})


def from_group(group: Group) -> PlanarArm:
    """The PlanarArm stored by :func:`to_group`; ArtifactError if anything is off."""
    if not isinstance(group, Group) or group.attrs.get("model") != NAME:
        raise ArtifactError(f"robot group is missing or is not a '{NAME}' model")
    values = {}
    for name in _STORED_ARRAYS:
        value = group.items.get(name)
        if not isinstance(value, np.ndarray) or value.dtype.kind != "f" or value.ndim != 1:
            raise ArtifactError(f"robot dataset '{name}' is missing or not a vector")
        values[name] = value
    try:
        return PlanarArm(values["masses"], values["lengths"], values["coms"], values["inertias"],
                         viscous_friction=values["viscous_friction"],
                         gravity=float(group.attrs.get("gravity", np.nan)),
                         payload=float(group.attrs.get("payload", np.nan)))
    except (ValueError, TypeError) as exc:
        raise ArtifactError(f"robot parameters are invalid: {exc}") from None


#: The robot class whose instances :func:`to_group` stores.
MODEL = PlanarArm
