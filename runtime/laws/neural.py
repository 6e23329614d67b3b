"""Adaptive neural-network nonlinear H∞ law, Sect. 4.3, Eqs. (4.8)–(4.12).

n single-output networks, one per joint, approximate the model mismatch Δf(x_e) of Eq. (4.3).
Network k has p tanh hidden neurons with fixed input weights w_ij^k and biases m_i^k and
adjustable linear output weights θ_k (Eq. 4.8):

    ζ_k = tanh(W^k x_e + m^k)  (p,),        Δf_k = ζ_kᵀ θ_k,        Δf = Ξ Θ   (Eq. 4.9),

with x_e = [q̈^d; q̇^d; q^d; q̇; q] (5n,) as defined in Sect. 4.2 and Ξ = blockdiag(ζ_kᵀ).
All networks are evaluated together: the weights form one (n p, 5n) matrix, so the hidden
layers cost a single matrix–vector product, and Ξ is never formed (ΞΘ is a row-sum of ζ ∘ Θ
and ΞᵀT12 s is ζ scaled row-wise).  Every network has the same number p of neurons.

The simplified solution (4.10), with the projection (4.7) and the variable-structure bound
k(x_e) of Eq. (4.12), is

    τ = f0(x_e) + ΞΘ − T12⁻¹R⁻¹ s − T12⁻¹ k(x_e) sgn(s),     Θ̇ = Proj[−Z⁻¹ ΞᵀT12 s],

with s = BᵀT0x̃ and f0 = M0 q̈_r + C0 q̇_r + F0(q̇) + G0 as in ``runtime.laws.adaptive``.
Eq. (4.12) reads k(x_e) = 2 sqrt(x̃1² + x̃2²); x̃1 = q̃ and x̃2 = q̃̇ are taken as the two
blocks of x̃ in Eq. (3.3), so k = c ‖x̃‖ with c = ``vsc_gain`` (2 in Sect. 4.4.3).  Θ is
integrated as θ̂ is in ``runtime.laws.adaptive`` (explicit Euler at the control rate, then
kept in the region).

Defaults (Sect. 4.4.3): 7 neurons with biases −1.5, −1, …, 1.5 in every network, and weights
+1 on the measured entries (q̇, q) and −1 on the reference entries (q̈^d, q̇^d, q^d), so every
neuron sees the scalar ψ of Eq. (4.11), ψ = Σ q̃_i + Σ q̃̇_i − Σ q̈^d_i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from runtime.artifact import Artifact
from runtime.laws.adaptive import (check_region, clip_to_ball, initial_estimate, negated_diagonal,
                                   projection, stored_region)
from runtime.laws.base import JOINT_FIELDS, Advance, GuardedLaw, Measurement
from runtime.laws.game import (ErrorTransform, positive_definite, positive_period, refused_values,
                               stored_design)
from runtime.layouts import LAYOUTS
from runtime.robots import PlanarArm

tanh = math.tanh


def extended_state(measurement: Measurement) -> np.ndarray:
    """x_e = [q̈^d; q̇^d; q^d; q̇; q] of Sect. 4.2, shape (5n,)."""
    m = measurement
    return np.concatenate((m.qdd_ref, m.qd_ref, m.q_ref, m.qd, m.q))


@dataclass(frozen=True)
class HiddenLayers:
    """The fixed hidden layers of the n networks of Eq. (4.8).

    Parameters
    ----------
    weights : array_like, shape (n, p, 5n)
        weights[k, i, j] = w_ij^k, the weight of input x_e,j into neuron i of network k.
    biases : array_like, shape (n, p)
        biases[k, i] = m_i^k.
    """

    weights: np.ndarray
    biases: np.ndarray
    _stacked: np.ndarray = field(init=False, repr=False, compare=False)
    _bias_flat: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        weights = np.array(self.weights, dtype=float)
        biases = np.array(self.biases, dtype=float)
        if weights.ndim != 3 or weights.shape[2] != 5 * weights.shape[0] or weights.shape[1] < 1:
            raise ValueError(f"weights has shape {weights.shape}, expected (n, p, 5n)")
        if biases.shape != weights.shape[:2]:
            raise ValueError(f"biases has shape {biases.shape}, expected {weights.shape[:2]}")
        if not (np.all(np.isfinite(weights)) and np.all(np.isfinite(biases))):
            raise ValueError("weights and biases must be finite")
        n, p, inputs = weights.shape
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "biases", biases)
        object.__setattr__(self, "_stacked", np.ascontiguousarray(weights.reshape(n * p, inputs)))
        object.__setattr__(self, "_bias_flat", biases.reshape(n * p).copy())

    @property
    def n(self) -> int:
        """Number of networks (joints)."""
        return self.weights.shape[0]

    @property
    def neurons(self) -> int:
        """Hidden neurons per network, p."""
        return self.weights.shape[1]

    def features(self, x_e: np.ndarray) -> np.ndarray:
        """ζ_k of Eq. (4.8) for every network, as rows of an (n, p) array."""
        return np.tanh(self._stacked @ x_e + self._bias_flat).reshape(self.n, self.neurons)

    @staticmethod
    def output(zeta: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """ΞΘ of Eq. (4.9): Δf_k = ζ_kᵀθ_k, with Θ = [θ_1; …; θ_n] of shape (n p,)."""
        return np.add.reduce(zeta * theta.reshape(zeta.shape), axis=1)

    @staticmethod
    def transpose_output(zeta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Ξᵀv, shape (n p,): block k is ζ_k v_k."""
        return (zeta * v[:, None]).reshape(-1)


def book_hidden_layers(n: int, neurons: int = 7, bias_limit: float = 1.5) -> HiddenLayers:
    """The hidden layers of Sect. 4.4.3: input ψ of Eq. (4.11), evenly spaced biases.

    Parameters
    ----------
    n : int
        Number of joints.
    neurons : int, optional
        Neurons per network (7 in the book).
    bias_limit : float, optional
        Biases are ``neurons`` values evenly spaced on [−bias_limit, bias_limit] (the book:
        −1.5, −1, …, 1.5).

    Returns
    -------
    HiddenLayers
    """
    signs = np.concatenate((-np.ones(3 * n), np.ones(2 * n)))      # reference −1, measured +1
    return HiddenLayers(weights=np.broadcast_to(signs, (n, neurons, 5 * n)),
                        biases=np.broadcast_to(np.linspace(-bias_limit, bias_limit, neurons),
                                               (n, neurons)))


@dataclass(frozen=True)
class NeuralEvaluation:
    """The continuous-time law (4.10) at one instant.

    Attributes
    ----------
    torque : numpy.ndarray, shape (n,)
        τ of Eq. (4.10).
    theta_rate : numpy.ndarray, shape (n p,)
        Θ̇ = Proj[−Z⁻¹ΞᵀT12BᵀT0x̃], Eqs. (4.7), (4.10).
    """

    torque: np.ndarray
    theta_rate: np.ndarray


class NeuralHinfLaw(GuardedLaw):
    """Adaptive neural-network nonlinear H∞ control, Eq. (4.10), as a Controller.

    Parameters
    ----------
    nominal : PlanarArm
        The controller's model, giving f0(x_e) (Eq. 4.3).
    T0 : array_like, shape (2n, 2n)
        Transformation of Eq. (3.5) from a game-theory design.
    R : array_like, shape (n, n)
        Control weight of the same design.
    Z : float or array_like, shape (n p, n p)
        Adaptation weight Z > 0 (a scalar means Z I; Sect. 4.4.3 uses 10).
    M_theta, delta : float
        Constraint region ΘᵀΘ ≤ M_θ + δ of Eq. (4.7).
    dt : float
        Control period (s), also the Euler step of Θ.
    layers : HiddenLayers, optional
        Fixed hidden layers; :func:`book_hidden_layers` (n) if omitted.
    vsc_gain : float, optional
        c ≥ 0 in k(x_e) = c ‖x̃‖ (Eq. 4.12, c = 2); 0 removes the variable-structure term.
    theta0 : array_like, shape (n p,), optional
        Θ(0) (zero, as in Sect. 4.4.3, if omitted).
    torque_limit : array_like, shape (n,), optional
        |τ_i| ≤ limit_i (N m), applied to the torque; Θ adapts on the unclipped law.

    Attributes
    ----------
    theta : numpy.ndarray, shape (n p,)
        Current output weights Θ = [θ_1; …; θ_n].
    """

    stateful = True

    def __init__(self, nominal: PlanarArm, T0, R, Z, M_theta, delta, dt: float, *,
                 layers: HiddenLayers | None = None, vsc_gain: float = 2.0, theta0=None,
                 torque_limit=None):
        n = nominal.n
        self.nominal = nominal
        self.dt = positive_period(dt)
        self.transform = ErrorTransform(T0, n)
        R = positive_definite("R", R, n)
        self.layers = book_hidden_layers(n) if layers is None else layers
        if self.layers.n != n:
            raise ValueError(f"layers has {self.layers.n} networks, expected {n} (one per joint)")
        size = n * self.layers.neurons
        self.Z_inv = np.linalg.inv(positive_definite("Z", Z, size))
        self.M_theta, self.delta = check_region(M_theta, delta)
        self.vsc_gain = float(vsc_gain)
        if not (np.isfinite(self.vsc_gain) and self.vsc_gain >= 0):
            raise ValueError(f"vsc_gain must be finite and >= 0 (Eq. 4.12), got {vsc_gain!r}")
        self.theta0 = initial_estimate("theta0", theta0, size, self.M_theta + self.delta)
        self.feedback = self.transform.T12_inv @ np.linalg.inv(R)                # T12⁻¹R⁻¹
        self.inputs = tuple((name, n) for name in JOINT_FIELDS)
        self.torque_limit = torque_limit
        # One product W [q̃; q̃̇] = [q̇_r − q̇^d; q̈_r − q̈^d; −T12⁻¹R⁻¹ s; T12 s] (s = BᵀT0x̃)
        tr, zero = self.transform, np.zeros((n, n))
        s_rows = np.hstack((tr.T11, tr.T12))
        self._linear = np.vstack((np.hstack((-tr.lam, zero)), np.hstack((zero, -tr.lam)),
                                  -self.feedback @ s_rows, tr.T12 @ s_rows))
        self._setup_floats()
        self.commit(self.initial_state())

    def _setup_floats(self) -> None:
        """The float path, for 3 joints where the arm has its torque kernel
        (``unchecked_torque``).  One product of a block matrix with z = [q̃; q̃̇; x_e; 1]
        gives, in order: q̇_r − q̇^d, q̈_r − q̈^d, −T12⁻¹R⁻¹ s, s and T12 s (from [q̃; q̃̇]), the hidden
        pre-activations W x_e + m of Eq. (4.8) (the bias as a column), and, for each of the
        n p weights, the entry (T12 s)_k of its network k scaled by −dt (Z⁻¹)_jj when Z is
        diagonal (by dt when it is not), so that the Euler increment dt Φ is ζ ∘ those rows
        (then −Z⁻¹ applied by one product).  One product of ζ ∘ Θ with the rows of ``_sums``
        gives ΞΘ of Eq. (4.9) and, when Z is diagonal, the sums e_k = Σ_j dt (−Z⁻¹)_jj Θ_j ζ_j
        over network k, so that Θᵀ(dt Φ) = Σ_k (T12 s)_k e_k of the projection (4.7) is
        three products on floats.  The signals of the joints are floats, the n p weights a
        numpy array."""
        n, layers, tr = self.nominal.n, self.layers, self.transform
        self.float_inputs = n == 3 and hasattr(self.nominal, "unchecked_torque")
        p = layers.neurons
        size, inputs, owner = n * p, 5 * n, np.repeat(np.arange(n), p)
        s_rows = np.hstack((tr.T11, tr.T12))
        repeated = self.dt * (tr.T12 @ s_rows)[owner]
        self._Z_diagonal = negated_diagonal(self.Z_inv)
        sums = np.kron(np.eye(n), np.ones(p))                        # ΞΘ = sums (ζ ∘ Θ)
        if self._Z_diagonal is not None:
            scale = np.array(self._Z_diagonal)
            repeated = scale[:, None] * repeated
            sums = np.vstack((sums, self.dt * sums * scale))
        signals = 5 * n
        block = np.zeros((signals + 2 * size, 2 * n + inputs + 1))
        block[:signals, :2 * n] = np.vstack((self._linear[:3 * n], s_rows, tr.T12 @ s_rows))
        block[signals:signals + size, 2 * n:-1] = layers._stacked
        block[signals:signals + size, -1] = layers._bias_flat
        block[signals + size:, :2 * n] = repeated
        self._block, self._Z_negated = block, -self.Z_inv
        self._signals = slice(0, signals)
        self._hidden = slice(signals, signals + size)
        self._repeated = slice(signals + size, None)
        self._sums = sums
        self._T12_inv_rows = tr.T12_inv.tolist()
        # The 21 weights of 3 networks of 7 neurons (the book's) written out on floats
        # (:meth:`_advance21`) when Z is a multiple of I: Θ is then a list of floats.
        scale = self._Z_diagonal[0] if self._Z_diagonal is not None else None
        self._written = (self.float_inputs and p == 7 and scale is not None
                         and all(z == scale for z in self._Z_diagonal))
        if self._written:
            self._written_block = np.ascontiguousarray(block[:signals + size])
            self._rate_scale = self.dt * scale
        self._book = self._written and self._setup_book(block[:signals, :2 * n])

    def _setup_book(self, rows: np.ndarray) -> bool:
        """The constants of :meth:`_advance_book`, when the 15 joint signals of the block
        product (rows of ``rows``, over [q̃; q̃̇]) read joint i's errors only, as they do for a
        diagonal Λ, T11, T12 and R (then q̇_r − q̇^d = −λ_i q̃_i, q̈_r − q̈^d = −λ_i q̃̇_i and the
        other three α q̃_i + β q̃̇_i), and the hidden layers are the book's
        (:func:`book_hidden_layers`: every neuron sees ψ of Eq. (4.11), and the networks have
        the same biases), so that ζ_1 = ζ_2 = ζ_3 = tanh(ψ + m).  Returns whether both hold."""
        layers, n = self.layers, 3
        allowed = np.zeros_like(rows, dtype=bool)
        for group in range(5):
            for i in range(n):
                allowed[group * n + i, [i] if group == 0 else [n + i] if group == 1 else
                        [i, n + i]] = True
        psi_row = book_hidden_layers(n, 1)._stacked[0]
        if np.any(rows[~allowed]) or not (np.all(layers._stacked == psi_row)
                                           and np.all(layers.biases == layers.biases[0])):
            return False
        gains = [rows[i, i] for i in range(n)] + [rows[n + i, n + i] for i in range(n)]
        for row in range(2 * n, 5 * n):
            gains += [rows[row, row % n], rows[row, n + row % n]]
        self._book_gains = tuple(map(float, gains))
        self._book_biases = tuple(layers.biases[0].tolist())
        return True

    @property
    def theta(self) -> np.ndarray:
        """Θ = [θ_1; …; θ_n], shape (n p,) (a copy)."""
        return np.array(self._weights, dtype=float)

    def initial_state(self):
        """Θ(0): a list of floats on the written-out path (:meth:`_advance21`), else an array."""
        return self.theta0.tolist() if self._written else self.theta0.copy()

    #: (Θ⁺, Θ⁺ᵀΘ⁺) of the last written-out step that did not scale Θ⁺ to the ball: the same
    #: sum in the same order as the next step's ΘᵀΘ, reused when that Θ⁺ (the same list) was
    #: committed; any other committed Θ (a reset, a refused sample's old Θ) is summed anew.
    _norm2_of: tuple[list, float] | None = None

    def commit(self, state) -> None:
        self._weights = state

    def evaluate(self, measurement: Measurement, theta: np.ndarray) -> NeuralEvaluation:
        """Torque and Θ̇ of Eq. (4.10) for given output weights (no state is changed)."""
        theta = np.asarray(theta, dtype=float)
        if self.float_inputs:
            torque, increment, _ = self._terms(self._checked(measurement)[1], theta)
            return NeuralEvaluation(np.array(torque), projection(theta, increment / self.dt,
                                                                 self.M_theta, self.delta))
        m, n = measurement, self.nominal.n
        q_err, qd_err = m.q - m.q_ref, m.qd - m.qd_ref
        s = self.transform.T11 @ q_err + self.transform.T12 @ qd_err            # Eq. (3.14)
        x_err = np.concatenate((q_err, qd_err))
        linear = self._linear @ x_err
        qd_r, qdd_r = m.qd_ref + linear[:n], m.qdd_ref + linear[n:2 * n]
        zeta = self.layers.features(extended_state(m))
        # f0 = M0 q̈_r + C0 q̇_r + F0 + G0 (Eq. 4.3): one call of the arm's torque kernel where
        # it has one, else four model terms (cheaper than the regressor, not otherwise needed)
        arm = self.nominal
        kernel = getattr(arm, "unchecked_torque", None)
        if kernel is not None:
            f0 = np.array(kernel(m.q.tolist(), m.qd.tolist(), qd_r.tolist(), qdd_r.tolist()))
        else:
            f0 = (arm.mass_matrix(m.q) @ qdd_r + arm.coriolis_matrix(m.q, m.qd) @ qd_r
                  + arm.friction_torque(m.qd) + arm.gravity_torque(m.q))
        bound = self.vsc_gain * np.sqrt(x_err @ x_err)                            # Eq. (4.12)
        torque = (f0 + self.layers.output(zeta, theta) + linear[2 * n:3 * n]
                  - bound * (self.transform.T12_inv @ np.sign(s)))
        phi = -self.Z_inv @ self.layers.transpose_output(zeta, linear[3 * n:])
        return NeuralEvaluation(torque=torque,
                                theta_rate=projection(theta, phi, self.M_theta, self.delta))

    def _terms(self, values, weights: np.ndarray) -> tuple[list, np.ndarray, float]:
        """τ of Eq. (4.10) (floats), the Euler increment dt Φ with Φ = −Z⁻¹ΞᵀT12 s before the
        projection (array), and Θᵀ(dt Φ), for 3 joints: the signals of the joints written
        out on floats, f0 by the arm's torque kernel, ζ, ΞΘ and dt Φ from the products of
        :meth:`_setup_floats`; the sign of s is 0 at 0, as numpy's."""
        (q1, q2, q3), (w1, w2, w3), (r1, r2, r3), (v1, v2, v3), (a1, a2, a3) = values
        e1, e2, e3, e4, e5, e6 = q1 - r1, q2 - r2, q3 - r3, w1 - v1, w2 - v2, w3 - v3
        out = self._block.dot(np.array((e1, e2, e3, e4, e5, e6, a1, a2, a3, v1, v2, v3,
                                        r1, r2, r3, w1, w2, w3, q1, q2, q3, 1.0)))
        zeta = np.tanh(out[self._hidden])
        increment = zeta * out[self._repeated]
        l1, l2, l3, m1, m2, m3, f1, f2, f3, s1, s2, s3, u1, u2, u3 = out[self._signals].tolist()
        if self._Z_diagonal is not None:
            d1, d2, d3, c1, c2, c3 = self._sums.dot(zeta * weights).tolist()      # ΞΘ (4.9)
            outward = u1 * c1 + u2 * c2 + u3 * c3
        else:
            increment = self._Z_negated.dot(increment)
            d1, d2, d3 = self._sums.dot(zeta * weights).tolist()
            outward = weights.dot(increment)
        torque = self._torque3(values, (v1 + l1, v2 + l2, v3 + l3), (a1 + m1, a2 + m2, a3 + m3),
                               (d1, d2, d3), (f1, f2, f3), s1, s2, s3,
                               e1 * e1 + e2 * e2 + e3 * e3 + e4 * e4 + e5 * e5 + e6 * e6)
        return torque, increment, outward

    def _torque3(self, values, qd_r, qdd_r, network, linear, s1: float, s2: float, s3: float,
                 error2: float) -> list:
        """τ of Eq. (4.10) on floats for 3 joints: f0 at (q̇_r, q̈_r) by the arm's torque kernel,
        plus the ``network`` and ``linear`` terms, minus the bound (4.12) of ‖x̃‖² = ``error2``
        along T12⁻¹ sgn(s) (sgn 0 at 0, as numpy's)."""
        b1, b2, b3 = self.nominal.unchecked_torque(values[0], values[1], qd_r, qdd_r)
        (d1, d2, d3), (f1, f2, f3) = network, linear
        g1, g2, g3 = (s1 > 0) - (s1 < 0), (s2 > 0) - (s2 < 0), (s3 > 0) - (s3 < 0)
        bound = self.vsc_gain * math.sqrt(error2)                                 # Eq. (4.12)
        (k11, k12, k13), (k21, k22, k23), (k31, k32, k33) = self._T12_inv_rows
        return [b1 + d1 + f1 - bound * (k11 * g1 + k12 * g2 + k13 * g3),
                b2 + d2 + f2 - bound * (k21 * g1 + k22 * g2 + k23 * g3),
                b3 + d3 + f3 - bound * (k31 * g1 + k32 * g2 + k33 * g3)]

    def _advance21(self, values, weights: list) -> tuple[list, list]:
        """τ of Eq. (4.10) and Θ stepped (:meth:`_stepped21`) for 3 networks of 7 neurons and
        Z = z I: one block product gives the joint signals (as :meth:`_terms`) and the 21
        hidden pre-activations W x_e + m of Eq. (4.8)."""
        (q1, q2, q3), (w1, w2, w3), (r1, r2, r3), (v1, v2, v3), (a1, a2, a3) = values
        e1, e2, e3, e4, e5, e6 = q1 - r1, q2 - r2, q3 - r3, w1 - v1, w2 - v2, w3 - v3
        out = self._written_block.dot(np.array((e1, e2, e3, e4, e5, e6, a1, a2, a3, v1, v2,
                                                v3, r1, r2, r3, w1, w2, w3, q1, q2, q3,
                                                1.0))).tolist()
        return self._stepped21(values, weights, out, list(map(tanh, out[15:])),       # (4.8)
                               e1 * e1 + e2 * e2 + e3 * e3 + e4 * e4 + e5 * e5 + e6 * e6)

    def _advance_book(self, values, weights: list) -> tuple[list, list]:
        """:meth:`_advance21` with the constants of :meth:`_setup_book` (joint signals that
        read joint i's errors only, one hidden layer shared by the three networks), all on
        floats: the signals α q̃_i + β q̃̇_i, ψ = Σ q̃_i + Σ q̃̇_i − Σ q̈^d_i (Eq. 4.11) and the
        7 features tanh(ψ + m_i), the same for every network."""
        (q1, q2, q3), (w1, w2, w3), (r1, r2, r3), (v1, v2, v3), (a1, a2, a3) = values
        e1, e2, e3, e4, e5, e6 = q1 - r1, q2 - r2, q3 - r3, w1 - v1, w2 - v2, w3 - v3
        (k1, k2, k3, h1, h2, h3, f1, g1, f2, g2, f3, g3, s1, t1, s2, t2, s3, t3, u1, p1, u2, p2,
         u3, p3) = self._book_gains
        psi = e1 + e2 + e3 + e4 + e5 + e6 - (a1 + a2 + a3)                       # (4.11)
        m0, m1, m2, m3, m4, m5, m6 = self._book_biases
        return self._stepped21(
            values, weights,
            (k1 * e1, k2 * e2, k3 * e3, h1 * e4, h2 * e5, h3 * e6, f1 * e1 + g1 * e4,
             f2 * e2 + g2 * e5, f3 * e3 + g3 * e6, s1 * e1 + t1 * e4, s2 * e2 + t2 * e5,
             s3 * e3 + t3 * e6, u1 * e1 + p1 * e4, u2 * e2 + p2 * e5, u3 * e3 + p3 * e6),
            [tanh(psi + m0), tanh(psi + m1), tanh(psi + m2), tanh(psi + m3), tanh(psi + m4),
             tanh(psi + m5), tanh(psi + m6)] * 3,                                     # (4.8)
            e1 * e1 + e2 * e2 + e3 * e3 + e4 * e4 + e5 * e5 + e6 * e6)

    def _stepped21(self, values, weights: list, signals, zeta: list,
                   error2: float) -> tuple[list, list]:
        """τ of Eq. (4.10) and Θ advanced by one Euler step, projected (4.7) and kept in the
        ball, the 21 weights written out on floats, from the 15 joint signals (the first 15
        of ``signals``: q̇_r − q̇^d, q̈_r − q̈^d, −T12⁻¹R⁻¹ s, s, T12 s), the 21 features ζ and
        ‖x̃‖² = ``error2``.  With g_k = −dt (T12 s)_k / z the increment is dt Φ_j = g_k ζ_j
        for weight j of network k, so Θᵀ(dt Φ) = Σ_k g_k (ΞΘ)_k, and the bent step is
        Θ b + dt Φ with b = 1 − dt (ΘᵀΘ − M_θ)(ΘᵀΦ)/(δ ΘᵀΘ) at the boundary, 1 elsewhere."""
        l1, l2, l3, m1, m2, m3, f1, f2, f3, s1, s2, s3, u1, u2, u3 = signals[:15]
        (z0, z1, z2, z3, z4, z5, z6, z7, z8, z9, z10, z11, z12, z13, z14, z15, z16, z17, z18,
         z19, z20) = zeta
        (t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11, t12, t13, t14, t15, t16, t17, t18,
         t19, t20) = weights
        d1 = z0 * t0 + z1 * t1 + z2 * t2 + z3 * t3 + z4 * t4 + z5 * t5 + z6 * t6  # ΞΘ (4.9)
        d2 = z7 * t7 + z8 * t8 + z9 * t9 + z10 * t10 + z11 * t11 + z12 * t12 + z13 * t13
        d3 = z14 * t14 + z15 * t15 + z16 * t16 + z17 * t17 + z18 * t18 + z19 * t19 + z20 * t20
        c = self._rate_scale
        g1, g2, g3 = c * u1, c * u2, c * u3
        outward = g1 * d1 + g2 * d2 + g3 * d3
        known = self._norm2_of
        if known is not None and known[0] is weights:   # ΘᵀΘ summed by the last step, as here
            norm2 = known[1]
        else:
            norm2 = (t0 * t0 + t1 * t1 + t2 * t2 + t3 * t3 + t4 * t4 + t5 * t5 + t6 * t6
                     + t7 * t7 + t8 * t8 + t9 * t9 + t10 * t10 + t11 * t11 + t12 * t12
                     + t13 * t13 + t14 * t14 + t15 * t15 + t16 * t16 + t17 * t17 + t18 * t18
                     + t19 * t19 + t20 * t20)
        M_theta, delta = self.M_theta, self.delta
        if norm2 > M_theta and outward > 0:            # (4.7) at the boundary: Θ b + dt Φ
            b = 1.0 - (norm2 - M_theta) * outward / (delta * norm2)
            stepped = [
                t0 * b + g1 * z0, t1 * b + g1 * z1, t2 * b + g1 * z2, t3 * b + g1 * z3,
                t4 * b + g1 * z4, t5 * b + g1 * z5, t6 * b + g1 * z6, t7 * b + g2 * z7,
                t8 * b + g2 * z8, t9 * b + g2 * z9, t10 * b + g2 * z10, t11 * b + g2 * z11,
                t12 * b + g2 * z12, t13 * b + g2 * z13, t14 * b + g3 * z14, t15 * b + g3 * z15,
                t16 * b + g3 * z16, t17 * b + g3 * z17, t18 * b + g3 * z18, t19 * b + g3 * z19,
                t20 * b + g3 * z20]
        else:                                           # elsewhere Θ + dt Φ (b = 1)
            stepped = [
                t0 + g1 * z0, t1 + g1 * z1, t2 + g1 * z2, t3 + g1 * z3, t4 + g1 * z4,
                t5 + g1 * z5, t6 + g1 * z6, t7 + g2 * z7, t8 + g2 * z8, t9 + g2 * z9,
                t10 + g2 * z10, t11 + g2 * z11, t12 + g2 * z12, t13 + g2 * z13, t14 + g3 * z14,
                t15 + g3 * z15, t16 + g3 * z16, t17 + g3 * z17, t18 + g3 * z18, t19 + g3 * z19,
                t20 + g3 * z20]
        (x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15, x16, x17, x18,
         x19, x20) = stepped
        n2 = (x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3 + x4 * x4 + x5 * x5 + x6 * x6 + x7 * x7
              + x8 * x8 + x9 * x9 + x10 * x10 + x11 * x11 + x12 * x12 + x13 * x13 + x14 * x14
              + x15 * x15 + x16 * x16 + x17 * x17 + x18 * x18 + x19 * x19 + x20 * x20)
        radius2 = M_theta + delta
        if n2 > radius2:                                   # the ball, as clip_to_ball
            scale = math.sqrt(radius2 / n2)
            stepped = [x * scale for x in stepped]
            self._norm2_of = None
        else:                       # the next step's ΘᵀΘ if this Θ⁺ is the one committed
            self._norm2_of = (stepped, n2)
        (v1, v2, v3), (a1, a2, a3) = values[3:]
        return self._torque3(values, (v1 + l1, v2 + l2, v3 + l3), (a1 + m1, a2 + m2, a3 + m3),
                             (d1, d2, d3), (f1, f2, f3), s1, s2, s3, error2), stepped

    def advance_floats(self, t: float, values) -> Advance:
        """Torque for this sample and Θ advanced by one Euler step, kept in the region
        (for 3 networks of 7 neurons and Z = z I by :meth:`_advance_book` where the gains
        are diagonal and the hidden layers the book's, else by :meth:`_advance21`); otherwise with
        the increment dt Φ and Θᵀ(dt Φ) of :meth:`_terms`, the projection (4.7) bends the
        increment by dt (Θᵀ Θ − M_θ)(ΘᵀΦ)/(δ ΘᵀΘ) Θ at the boundary only."""
        if self._book:
            return Advance(*self._advance_book(values, self._weights))
        if self._written:
            return Advance(*self._advance21(values, self._weights))
        weights = self._weights
        torque, increment, outward = self._terms(values, weights)
        norm2, M_theta = weights.dot(weights), self.M_theta
        stepped = weights + increment
        if norm2 > M_theta and outward > 0:
            stepped -= ((norm2 - M_theta) * outward / (self.delta * norm2)) * weights
        return Advance(torque, clip_to_ball(stepped, M_theta + self.delta))

    def advance(self, t: float, measurement: Measurement) -> Advance:
        """Torque for this sample and Θ advanced by one Euler step, kept in the region."""
        if self.float_inputs:
            return super().advance(t, measurement)
        out = self.evaluate(measurement, self._weights)
        return Advance(out.torque, clip_to_ball(self._weights + self.dt * out.theta_rate,
                                                self.M_theta + self.delta))


def neural_hinf_law(artifact: Artifact) -> NeuralHinfLaw:
    """The law (4.10) of a ``neural_hinf`` artifact, every value validated."""
    layout = LAYOUTS["neural_hinf"]
    design = stored_design(artifact, layout)
    with refused_values("/problem/network"):
        layers = HiddenLayers(layout.array(artifact, "problem/network/weights"),
                              layout.array(artifact, "problem/network/biases"))
    Z, M_theta, delta, theta0 = stored_region(artifact, layout, "Z")
    with refused_values("/problem/adaptation"):
        return NeuralHinfLaw(design.robot, design.T0, design.R, Z, M_theta, delta, design.dt,
                             layers=layers, theta0=theta0, torque_limit=design.torque_limit,
                             vsc_gain=layout.attr(artifact, "problem/network", "vsc_gain"))
