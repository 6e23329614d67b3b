"""Discrete-time Markov jump linear models given explicitly: the data of Eq. (6.9).

x(k+1) = A_i x + B_i u + W_i w in Markov state i, with the weights of the cost (6.10)
[[Q_i, L_i], [L_iᵀ, R_i]] (Q_i = C_iᵀC_i, R_i = D_iᵀD_i, L_i = C_iᵀD_i for z = C_i x + D_i u)
and the transition matrix P (or a polytope of them, Sect. 6.4.3).  :func:`read_model` reads
the ``model:`` section of the explicit form (``docs/specs.md``) and refuses, naming the
offending mode or row, what the equations cannot take.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.spec import Section

#: Relative tolerance of the symmetry and semidefiniteness checks of the weights.
WEIGHT_RTOL = 1e-9


@dataclass(frozen=True)
class MarkovModel:
    """The N modes of (6.9) with the weights of (6.10).

    ``A`` (N, n, n), ``B`` (N, n, m), ``Q`` (N, n, n), ``R`` (N, m, m), ``L`` (N, n, m),
    ``W`` (N, n, r) or None, ``P_vertices`` (M, N, N) the transition matrices (M = 1: the
    exactly known P), ``states`` the N names of the Markov states.
    """

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    L: np.ndarray
    W: np.ndarray | None
    P_vertices: np.ndarray
    states: tuple[str, ...]
    robot: object | None = None     # synth.problems.markov_robot.RobotMarkov of the robot form

    @property
    def P(self) -> np.ndarray:
        """The transition matrix (the first vertex of a polytope)."""
        return self.P_vertices[0]

    @property
    def N(self) -> int:
        return self.A.shape[0]

    def output_factors(self) -> tuple[np.ndarray, np.ndarray]:
        """(C, D) stacks with [C_i D_i]ᵀ[C_i D_i] = [[Q_i, L_i], [L_iᵀ, R_i]]: the factor of
        each joint weight from its eigendecomposition (rows for its n + m eigenvalues, those
        of rounding-level negative size set to zero), z = C_i x + D_i u."""
        n = self.A.shape[1]
        M = joint_weight(self.Q, self.L, self.R)
        lam, U = np.linalg.eigh(M)
        V = np.sqrt(np.clip(lam, 0.0, None))[:, :, None] * np.swapaxes(U, -1, -2)
        return V[:, :, :n], V[:, :, n:]


def joint_weight(Q: np.ndarray, L: np.ndarray, R: np.ndarray) -> np.ndarray:
    """[[Q_i, L_i], [L_iᵀ, R_i]] per mode: (N, n + m, n + m), the weight of (6.10)."""
    top = np.concatenate([Q, L], axis=2)
    bottom = np.concatenate([np.swapaxes(L, -1, -2), R], axis=2)
    return np.concatenate([top, bottom], axis=1)


def read_model(section: Section, *, disturbance: bool, polytope: bool = False) -> MarkovModel:
    """The ``model:`` section: A, B, Q, R (, L) or C, D (, W) lists over the Markov states, P (or
    ``P_vertices`` where ``polytope``), optional ``states`` names.

    ``disturbance``: W (the disturbance input of each mode) is required, else not accepted.
    Every stack must have the mode count of A (the error names the key), every entry the
    size of the first (the error names the entry, ``B[2]``); Q_i symmetric positive
    semidefinite, R_i symmetric positive definite and the joint weight of (6.10) positive
    semidefinite (errors name the mode); P square N×N with rows summing to 1 and no negative
    entry (errors name the row and entry).  A section with a ``robot`` key is the robot form
    (:func:`synth.problems.markov_robot_spec.read_robot_model`).
    """
    if section.has("robot"):
        from synth.problems.markov_robot_spec import read_robot_model   # it imports this module
        return read_robot_model(section, disturbance=disturbance, polytope=polytope)
    A = section.matrices("A")
    N, n = A.shape[0], A.shape[1]
    if A.shape[2] != n:
        raise section.error(f"A[0] is {n}x{A.shape[2]}, not square", "A", "square n x n matrices")
    B = section.matrices("B", N, (n, None))
    m = B.shape[2]
    Q, R, L = _read_weights(section, N, n, m)
    W = section.matrices("W", N, (n, None)) if disturbance else None
    if polytope and section.has("P_vertices"):
        P_vertices = _vertices(section, N)
    else:
        P_vertices = section.stochastic_matrix("P", N)[None]
    states = _state_names(section, N)
    section.finish()
    _check_weights(section, Q, R, L, ("C", "D") if section.has("C") else ("Q", "R"))
    return MarkovModel(A, B, Q, R, L, W, P_vertices, states)


def _read_weights(section: Section, N: int, n: int, m: int) -> tuple[np.ndarray, ...]:
    """(Q, R, L) of (6.10): given as ``Q``, ``R`` (, ``L``), or as the output z = C_i x + D_i u
    (``C`` p×n, ``D`` p×m per mode: Q_i = C_iᵀC_i, R_i = D_iᵀD_i, L_i = C_iᵀD_i), not both."""
    if section.has("C") or section.has("D"):
        for key in ("Q", "R", "L"):
            if section.has(key):
                raise section.error(f"give the weights either as Q, R, L or as the output "
                                    f"z = C x + D u, not both ({key} and C/D)", key,
                                    "Q and R (and L), or C and D")
        C = section.matrices("C", N, (None, n))
        D = section.matrices("D", N, (C.shape[1], m))
        Ct = np.swapaxes(C, -1, -2)
        return Ct @ C, np.swapaxes(D, -1, -2) @ D, Ct @ D
    Q = section.matrices("Q", N, (n, n))
    R = section.matrices("R", N, (m, m))
    L = section.matrices("L", N, (n, m), default=None)
    return Q, R, np.zeros((N, n, m)) if L is None else L


def _vertices(section: Section, N: int) -> np.ndarray:
    """``P_vertices``: a list of N×N transition matrices, each checked as P is."""
    value = section.raw("P_vertices")
    if not isinstance(value, list) or not value:
        raise section.error("expected a list of transition matrices", "P_vertices",
                            f"a list of {N}x{N} transition matrices")
    holder = Section(section.spec, section.path + ("P_vertices",), {str(k): v for k, v in enumerate(value)})
    return np.stack([holder.stochastic_matrix(str(k), N) for k in range(len(value))])


def _state_names(section: Section, N: int) -> tuple[str, ...]:
    names = section.raw("states", None)
    if names is None:
        return tuple(f"mode {i}" for i in range(N))
    if not isinstance(names, list) or len(names) != N or not all(isinstance(s, str) and s for s in names):
        raise section.error("expected one non-empty name per Markov state", "states",
                            f"a list of {N} strings")
    return tuple(names)


def _mode_error(section: Section, key: str, i: int, message: str, expected: str):
    """A SpecError located at entry ``key[i]`` (mode i) of the section."""
    return section.spec.error(f"{key}[{i}] {message}", section.path + (key, int(i)), expected)


def _check_weights(section: Section, Q, R, L, keys: tuple[str, str] = ("Q", "R")) -> None:
    """Refuse, naming the mode, a non-symmetric Q_i or R_i, an R_i that is not positive
    definite and a joint weight [[Q_i, L_i], [L_iᵀ, R_i]] that is not positive semidefinite.
    ``keys``: the spec keys the state and input weights came from (``C``, ``D`` for
    z = C x + D u, where only R_i = D_iᵀD_i singular can fail)."""
    kq, kr = keys
    for key, M in ((kq, Q), (kr, R)):
        scale = np.maximum(1.0, np.max(np.abs(M), axis=(1, 2)))
        asym = np.max(np.abs(M - np.swapaxes(M, 1, 2)), axis=(1, 2))
        for i in np.flatnonzero(asym > WEIGHT_RTOL * scale):
            raise _mode_error(section, key, i, "is not symmetric", "symmetric weights")
    what_r = "is" if kr == "R" else f"makes {kr}'{kr}"
    for i, lam in enumerate(np.linalg.eigvalsh(R)):
        if lam[0] <= WEIGHT_RTOL * max(1.0, lam[-1]):
            raise _mode_error(section, kr, i, f"{what_r} not positive definite (smallest "
                              f"eigenvalue {lam[0]:.3g})", "positive definite control weights R_i")
    for i, lam in enumerate(np.linalg.eigvalsh(joint_weight(Q, L, R))):
        if lam[0] < -WEIGHT_RTOL * max(1.0, lam[-1]):
            key = "L" if np.any(L[i]) else kq
            what = "[[Q, L], [L', R]]" if key == "L" else "Q"
            raise _mode_error(section, key, i, f"makes {what} of mode {i} indefinite (smallest "
                              f"eigenvalue {lam[0]:.3g})", "a cost (6.10) that is nonnegative "
                              "in every mode")


@dataclass(frozen=True)
class ContinuousMarkovModel:
    """The N modes of the continuous-time MJLS (6.12) with the rate matrix Λ of (6.11).

    ẋ = A_i x + B_i u + W_i w, z = C1_i x + D1_i u, y = C2_i x + D2_i w in mode i, and
    Pr(θ(t + Δ) = j | θ(t) = i) = λ_ij Δ + o(Δ) for j ≠ i.  Stacks (N, ·, ·): ``A`` (n, n),
    ``B`` (n, r), ``W`` (n, m), ``C1`` (p, n), ``D1`` (p, r), ``C2`` (q, n), ``D2`` (q, m);
    ``Lambda`` (N, N); ``states`` the N names.
    """

    A: np.ndarray
    B: np.ndarray
    W: np.ndarray
    C1: np.ndarray
    D1: np.ndarray
    C2: np.ndarray
    D2: np.ndarray
    Lambda: np.ndarray
    states: tuple[str, ...]
    robot: object | None = None     # synth.problems.markov_robot.RobotMarkov of the robot form

    @property
    def N(self) -> int:
        return self.A.shape[0]


def read_continuous_model(section: Section) -> ContinuousMarkovModel:
    """The ``model:`` section of ``mjls_of``: A, B, W, C1, D1, C2, D2 lists over the Markov
    states, the rate matrix ``Lambda`` (N×N, off-diagonal rates ≥ 0, rows summing to 0:
    :meth:`synth.spec.Section.rate_matrix`, whose errors name the row), optional ``states``.

    Every stack must have the mode count of A and every entry the size of the first (errors
    name the entry, ``C2[1]``).  A section with a ``robot`` key is the robot form
    (:func:`synth.problems.markov_robot_spec.read_robot_continuous_model`).
    """
    if section.has("robot"):
        from synth.problems.markov_robot_spec import read_robot_continuous_model
        return read_robot_continuous_model(section)
    A = section.matrices("A")
    N, n = A.shape[0], A.shape[1]
    if A.shape[2] != n:
        raise section.error(f"A[0] is {n}x{A.shape[2]}, not square", "A", "square n x n matrices")
    B = section.matrices("B", N, (n, None))
    W = section.matrices("W", N, (n, None))
    C1 = section.matrices("C1", N, (None, n))
    D1 = section.matrices("D1", N, (C1.shape[1], B.shape[2]))
    C2 = section.matrices("C2", N, (None, n))
    D2 = section.matrices("D2", N, (C2.shape[1], W.shape[2]))
    Lambda = section.rate_matrix("Lambda", N)
    states = _state_names(section, N)
    section.finish()
    return ContinuousMarkovModel(A, B, W, C1, D1, C2, D2, Lambda, states)
