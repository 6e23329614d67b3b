"""Underactuated manipulators (Chap. 5): configurations, control phases, partitioned dynamics.

A configuration names each joint ``A`` (active: its actuator works) or ``P`` (passive: no
actuator, an on/off brake), as the book's AAA, APA, PPA, ... for any number of joints.  With
n_a active joints at most n_a joints are controlled at once (Sect. 5.2), so the arm reaches a
set-point in *control phases*.  In each phase the joints split into

- q_c, the n_a *controlled* joints (the book's rules 1-3 of Sect. 5.2),
- q_r, the *remaining* joints: the unlocked joints not controlled (here always active joints,
  which drive the free passive ones through the dynamic coupling),
- the *locked* joints, held by their brakes (q̇ = q̈ = 0, Eq. 6.2).

Phase order (:func:`control_phases`), derived so that it reproduces Tables 6.1-6.2 for three
joints and gives ceil(n / n_a) phases (the n_cp of Eq. 6.6) for any n:

1. The passive joints are taken in increasing joint order, n_a at a time; each group forms one
   phase in which those passive joints are free and controlled and every other passive joint
   is locked (those set in earlier phases stay locked at their set-points).
2. In such a phase each free passive joint, in increasing order, claims as a remaining joint
   the nearest active joint not yet claimed, the one nearer the base on a tie; the other
   active joints complete q_c.  So q_r is as long as the free passive set and the coupling
   block M_ur of Eq. (5.2) is square.
3. The last phase controls the active joints with every passive joint locked: the arm is then
   fully actuated.

Phase names follow Sect. 6.3.1: ``APA_u``, ``APA_l`` for one passive phase; ``PPA_u1``,
``PPA_u2``, ``PPA_l`` for several; a configuration without passive joints has one phase named
as itself.

The dynamics of a phase (:func:`reduced_dynamics`, :func:`skew_partition`,
:func:`phase_torque`, :func:`passive_reduced_dynamics`, :func:`quasi_lpv`) are functions of
any :class:`runtime.robots.RobotModel` over the unlocked joints only; the velocities of the
locked joints are taken as zero, their brakes supply whatever torque holds them
(``runtime.robots.actuation``).  A coupling block M_ur too close to singular (the free passive
joints cannot be driven by the remaining ones) raises :class:`SingularCoupling`, a ValueError
that names the configuration and the phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

#: Letters of a configuration.
ACTIVE_LETTER, PASSIVE_LETTER = "A", "P"
#: Roles of a joint in a phase, as stored in artifacts (``/problem/phases/roles``).
CONTROLLED, REMAINING, LOCKED = 0, 1, 2
#: Smallest accepted σ_min(M_ur) / max|M_ij| of the coupling block; below it the block counts as
#: singular (the torque map would amplify q̈_c by more than ~1/COUPLING_RTOL).
COUPLING_RTOL = 1e-3


class SingularCoupling(ValueError):
    """M_ur of Eq. (5.2) (or M_cr of Eq. 5.20) is singular: the remaining joints cannot drive
    the free passive joints of the phase at this position."""


def checked_configuration(configuration) -> str:
    """``configuration`` as a string of ``A``/``P`` letters, one per joint.

    Raises
    ------
    ValueError
        If it is not a non-empty string of the letters A and P.
    """
    if not isinstance(configuration, str) or not configuration \
            or set(configuration) - {ACTIVE_LETTER, PASSIVE_LETTER}:
        raise ValueError(f"configuration {configuration!r} must be a string of letters A "
                         f"(active) and P (passive), one per joint")
    return configuration


def active_joints(configuration: str) -> tuple[int, ...]:
    """0-based indices of the active joints of ``configuration``."""
    return tuple(i for i, c in enumerate(checked_configuration(configuration)) if c == ACTIVE_LETTER)


def passive_joints(configuration: str) -> tuple[int, ...]:
    """0-based indices of the passive joints of ``configuration``."""
    return tuple(i for i, c in enumerate(checked_configuration(configuration)) if c == PASSIVE_LETTER)


def configurations(n: int, passive_counts=None) -> tuple[str, ...]:
    """Every configuration of ``n`` joints with a number of passive joints in
    ``passive_counts`` (default 0..n), ordered by that number, then alphabetically: for n = 3
    AAA, AAP, APA, PAA, APP, PAP, PPA, PPP (the order of Sect. 6.3.1)."""
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive number of joints, got {n!r}")
    counts = range(n + 1) if passive_counts is None else passive_counts
    names = []
    for k in sorted(set(counts)):
        names += sorted("".join(PASSIVE_LETTER if i in chosen else ACTIVE_LETTER for i in range(n))
                        for chosen in combinations(range(n), k))
    return tuple(names)


def phase_count(configuration: str) -> int:
    """ceil(n / n_a), the n_cp of Eq. (6.6); ValueError for a configuration with no active joint."""
    n_a = len(active_joints(configuration))
    if n_a == 0:
        raise ValueError(f"configuration {configuration} has no active joint: it cannot be controlled")
    return math.ceil(len(configuration) / n_a)


@dataclass(frozen=True)
class Phase:
    """One control phase of a configuration: which joints are controlled, remaining, locked.

    Attributes
    ----------
    configuration : str
        The configuration, e.g. ``"APA"``.
    name : str
        ``APA_u``, ``APA_l``, ``PPA_u1``, ... (Sect. 6.3.1).
    index : int
        Position in the phase order, from 0.
    controlled : tuple of int
        q_c, 0-based joint indices in increasing order (n_a of them for a derived phase).
    remaining : tuple of int
        q_r, 0-based, increasing.
    locked : tuple of int
        Joints held by their brakes during the phase, 0-based, increasing.

    Raises
    ------
    ValueError
        If the three sets do not partition the joints, a free passive joint is not controlled
        (Sect. 5.2 keeps every passive joint outside q_c locked), q_c is not as long as the
        unlocked active set, or q_r not as long as the free passive set (M_ur of Eq. 5.2 must
        be square).
    """

    configuration: str
    name: str
    index: int
    controlled: tuple[int, ...]
    remaining: tuple[int, ...]
    locked: tuple[int, ...]

    def __post_init__(self):
        config = checked_configuration(self.configuration)
        n = len(config)
        for field in ("controlled", "remaining", "locked"):
            joints = tuple(int(j) for j in getattr(self, field))
            if list(joints) != sorted(set(joints)) or any(not 0 <= j < n for j in joints):
                raise ValueError(f"phase {self.name}: {field} joints {list(joints)} must be distinct, "
                                 f"increasing and within 0..{n - 1}")
            object.__setattr__(self, field, joints)
        everything = sorted(self.controlled + self.remaining + self.locked)
        if everything != list(range(n)):
            raise ValueError(f"phase {self.name}: controlled {list(self.controlled)}, remaining "
                             f"{list(self.remaining)} and locked {list(self.locked)} must partition "
                             f"the joints 0..{n - 1}")
        stray = [j for j in self.remaining if config[j] == PASSIVE_LETTER]
        if stray:
            raise ValueError(f"phase {self.name}: passive joint {stray[0] + 1} is neither controlled "
                             f"nor locked (Sect. 5.2 keeps it locked)")
        if not self.controlled:
            raise ValueError(f"phase {self.name}: controls no joint")
        if len(self.controlled) != len(self.active):
            raise ValueError(f"phase {self.name}: {len(self.controlled)} controlled joints but "
                             f"{len(self.active)} unlocked active joints to drive them")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.configuration)

    @property
    def active(self) -> tuple[int, ...]:
        """The unlocked active joints, the rows a of Eq. (5.2)."""
        return tuple(j for j in self.unlocked if self.configuration[j] == ACTIVE_LETTER)

    @property
    def free(self) -> tuple[int, ...]:
        """The free (unlocked) passive joints, the rows u of Eq. (5.2)."""
        return tuple(j for j in self.unlocked if self.configuration[j] == PASSIVE_LETTER)

    @property
    def unlocked(self) -> tuple[int, ...]:
        """Every joint that moves in the phase, increasing."""
        return tuple(sorted(self.controlled + self.remaining))

    @property
    def roles(self) -> np.ndarray:
        """Per joint CONTROLLED, REMAINING or LOCKED, shape (n,), int64."""
        roles = np.full(self.n, LOCKED, dtype=np.int64)
        roles[list(self.controlled)] = CONTROLLED
        roles[list(self.remaining)] = REMAINING
        return roles

    def describe(self) -> str:
        """One line with 1-based joint numbers, e.g. ``APA_u: q_c = [2, 3], q_r = [1], locked []``."""
        one = lambda joints: [j + 1 for j in joints]        # noqa: E731
        return (f"{self.name}: q_c = {one(self.controlled)}, q_r = {one(self.remaining)}, "
                f"locked {one(self.locked)}")


def phase_from_roles(configuration: str, name: str, index: int, roles) -> Phase:
    """The :class:`Phase` whose per-joint roles (CONTROLLED, REMAINING, LOCKED) are ``roles``."""
    roles = np.asarray(roles)
    pick = lambda code: tuple(int(j) for j in np.flatnonzero(roles == code))    # noqa: E731
    if roles.shape != (len(configuration),) or not np.all(np.isin(roles, (CONTROLLED, REMAINING, LOCKED))):
        raise ValueError(f"phase {name}: roles {roles.tolist()} must be {len(configuration)} codes "
                         f"{CONTROLLED} (controlled), {REMAINING} (remaining) or {LOCKED} (locked)")
    return Phase(configuration, name, index, pick(CONTROLLED), pick(REMAINING), pick(LOCKED))


def control_phases(configuration: str) -> tuple[Phase, ...]:
    """The control phases of ``configuration`` in order, by the rule of the module docstring.

    >>> [p.describe() for p in control_phases("APA")]
    ['APA_u: q_c = [2, 3], q_r = [1], locked []', 'APA_l: q_c = [1, 3], q_r = [], locked [2]']
    """
    active, passive = active_joints(configuration), passive_joints(configuration)
    n_a = len(active)
    phase_count(configuration)                          # refuses PP...P
    groups = [passive[k:k + n_a] for k in range(0, len(passive), n_a)]
    suffixes = ["u"] if len(groups) == 1 else [f"u{k + 1}" for k in range(len(groups))]
    phases = []
    for k, (free, suffix) in enumerate(zip(groups, suffixes)):
        claimed: list[int] = []
        for p in free:
            nearest = min((a for a in active if a not in claimed), key=lambda a: (abs(a - p), a))
            claimed.append(nearest)
        remaining = tuple(sorted(claimed))
        controlled = tuple(sorted(set(free) | (set(active) - set(remaining))))
        locked = tuple(p for p in passive if p not in free)
        phases.append(Phase(configuration, f"{configuration}_{suffix}", k, controlled, remaining, locked))
    final = f"{configuration}_l" if passive else configuration
    phases.append(Phase(configuration, final, len(groups), active, (), passive))
    return tuple(phases)


# ---------------------------------------------------------------------------- dynamics

def _joint_state(model, phase: Phase, q, qd) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(q, dtype=float)
    qd = np.array(qd, dtype=float)
    if q.shape != (phase.n,) or qd.shape != (phase.n,) or model.n != phase.n:
        raise ValueError(f"phase {phase.name}: q, qd have shapes {q.shape}, {qd.shape} and the "
                         f"model {model.n} joints, expected ({phase.n},)")
    qd[list(phase.locked)] = 0.0                     # held by the brakes (Eq. 6.2)
    return q, qd


def smallest_singular_value(block: np.ndarray) -> float:
    """σ_min of a square block: |b| for 1×1, the closed form |det| / σ_max for 2×2
    (σ_max² the larger root of σ⁴ − ‖B‖_F² σ² + det² = 0), the SVD otherwise."""
    k = block.shape[0]
    if k == 1:
        return abs(float(block[0, 0]))
    if k == 2:
        (a, b), (c, d) = block.tolist()
        det, frob = abs(a * d - b * c), a * a + b * b + c * c + d * d
        largest = math.sqrt(0.5 * (frob + math.sqrt(max(frob * frob - 4.0 * det * det, 0.0))))
        return det / largest if largest > 0.0 else 0.0
    return float(np.linalg.svd(block, compute_uv=False)[-1])


def solve_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A⁻¹ b for a square A: a division for 1×1, Cramer's rule for 2×2 (the blocks of a
    three-joint arm, where LAPACK's call overhead is most of the cost), LAPACK otherwise.
    ``b`` of shape (k,) or (k, m).  The caller has checked that A is far from singular."""
    k = A.shape[0]
    if k == 1:
        return b / A[0, 0]
    if k == 2:
        (a11, a12), (a21, a22) = A.tolist()
        det = a11 * a22 - a12 * a21
        return np.array([[a22, -a12], [-a21, a11]]) @ b / det
    return np.linalg.solve(A, b)


def _singular(phase: Phase, what: str, smallest: float) -> SingularCoupling:
    return SingularCoupling(f"configuration {phase.configuration}, phase {phase.name}: the "
                            f"coupling block {what} is singular (smallest singular value "
                            f"{smallest:.3g}): the remaining joints cannot drive the free "
                            f"passive joints here")


def _solve_coupling(block: np.ndarray, rhs: np.ndarray, scale: float, phase: Phase,
                    what: str) -> np.ndarray:
    """block⁻¹ rhs, or SingularCoupling naming the phase if σ_min(block) ≤ COUPLING_RTOL·scale."""
    smallest = smallest_singular_value(block)
    if not smallest > COUPLING_RTOL * scale:
        raise _singular(phase, what, smallest)
    return np.linalg.solve(block, rhs)


@dataclass(frozen=True)
class ReducedDynamics:
    """The terms of Eq. (5.3) for one phase at (q, q̇): τ_a = M̄ q̈_c + C̄ q̇_c + D̄ q̇_r + F̄ + Ḡ.

    Attributes
    ----------
    M, C : numpy.ndarray, shape (n_a, n_a)
        M̄0 = M_ac − M_ar M_ur⁻¹ M_uc and C̄0 = C_ac − M_ar M_ur⁻¹ C_uc.
    D : numpy.ndarray, shape (n_a, n_r)
        D̄0 = C_ar − M_ar M_ur⁻¹ C_ur.
    F, G : numpy.ndarray, shape (n_a,)
        F̄0 = F_a − M_ar M_ur⁻¹ F_u and Ḡ0 = G_a − M_ar M_ur⁻¹ G_u.
    coupling : numpy.ndarray, shape (n_a, n_u)
        M_ar M_ur⁻¹, which also maps δ_u into δ̄ of Eq. (5.3).
    """

    M: np.ndarray
    C: np.ndarray
    D: np.ndarray
    F: np.ndarray
    G: np.ndarray
    coupling: np.ndarray


@lru_cache(maxsize=1024)
def _index(rows: tuple[int, ...], cols: tuple[int, ...]):
    """np.ix_ of two joint tuples, built once per pair (the laws call it every sample)."""
    return np.ix_(rows, cols)


def _blocks(matrix: np.ndarray, rows: tuple[int, ...], cols: tuple[int, ...]) -> np.ndarray:
    return matrix[_index(rows, cols)]


def _coupling(mass: np.ndarray, phase: Phase) -> np.ndarray:
    """M_ar M_ur⁻¹ of Eq. (5.3), shape (n_a, n_u), from M_urᵀ (M_ar M_ur⁻¹)ᵀ = M_arᵀ."""
    a, u, r = phase.active, phase.free, phase.remaining
    if not u:
        return np.zeros((len(a), 0))
    return _solve_coupling(_blocks(mass, u, r).T, _blocks(mass, a, r).T, np.abs(mass).max(),
                           phase, "M_ur of Eq. (5.2)").T


def reduced_dynamics(model, phase: Phase, q, qd) -> ReducedDynamics:
    """The partition (5.2) and its reduction (5.3) over the unlocked joints of ``phase``.

    Rows a (unlocked active) and u (free passive), columns c (controlled) and r (remaining);
    the second block row, 0 = M_uc q̈_c + M_ur q̈_r + C_uc q̇_c + C_ur q̇_r + F_u + G_u, is solved
    for q̈_r and substituted into the first.

    Raises
    ------
    SingularCoupling
        If M_ur is singular at q.
    """
    q, qd = _joint_state(model, phase, q, qd)
    mass, coriolis = model.mass_matrix(q), model.coriolis_matrix(q, qd)
    friction, gravity = model.friction_torque(qd), model.gravity_torque(q)
    a, u, c, r = phase.active, phase.free, phase.controlled, phase.remaining
    K = _coupling(mass, phase)
    ua = list(u)
    return ReducedDynamics(
        M=_blocks(mass, a, c) - K @ _blocks(mass, u, c),
        C=_blocks(coriolis, a, c) - K @ _blocks(coriolis, u, c),
        D=_blocks(coriolis, a, r) - K @ _blocks(coriolis, u, r),
        F=friction[list(a)] - K @ friction[ua],
        G=gravity[list(a)] - K @ gravity[ua],
        coupling=K)


class PhaseTorqueMap:
    """The torque map (5.18) of one phase with its index arrays built once: the per-sample
    form of :func:`torque_map` for a law that has checked its inputs itself.

    Parameters
    ----------
    phase : Phase

    Notes
    -----
    ``self(mass, bias, qdd_c)`` takes M (n, n), b (n,) and q̈_c (n_c,) as float arrays of those
    shapes (unchecked) and returns τ (n,).  For a phase with free passive joints it computes
    K = M_ar M_ur⁻¹ from M_urᵀ Kᵀ = M_arᵀ, refusing with :class:`SingularCoupling` a block
    whose σ_min is at most COUPLING_RTOL · max|M_ij|, then τ_a = (M_ac q̈_c + b_a) −
    K (M_uc q̈_c + b_u), the same as (5.18) regrouped; with none, τ_a = M_ac q̈_c + b_a.
    """

    __slots__ = ("phase", "n", "a", "u", "columns", "ur_t", "ar_t")

    def __init__(self, phase: Phase):
        a, u, c, r = (np.array(x, dtype=np.intp) for x in
                      (phase.active, phase.free, phase.controlled, phase.remaining))
        self.phase, self.n, self.a, self.u = phase, phase.n, a, u
        self.columns = (slice(None), c)                             # M[:, c]
        self.ur_t, self.ar_t = np.ix_(r, u), np.ix_(r, a)        # M_urᵀ, M_arᵀ

    def coupling(self, mass: np.ndarray) -> np.ndarray:
        """K = M_ar M_ur⁻¹ (n_a, n_u) at ``mass``; SingularCoupling if M_ur is singular."""
        block = mass.T[self.ur_t]
        smallest = smallest_singular_value(block)
        if not smallest > COUPLING_RTOL * np.abs(mass).max():
            raise _singular(self.phase, "M_ur of Eq. (5.2)", smallest)
        return solve_small(block, mass.T[self.ar_t]).T

    def __call__(self, mass: np.ndarray, bias: np.ndarray, qdd_c: np.ndarray) -> np.ndarray:
        return self.reduce(mass, mass[self.columns] @ qdd_c + bias)  # [M_ac; M_uc] q̈_c + [b_a; b_u]

    def reduce(self, mass: np.ndarray | None, y: np.ndarray) -> np.ndarray:
        """τ (n,) with τ_a = y_a − K y_u (K = M_ar M_ur⁻¹ at ``mass``), zero elsewhere: the
        second block row of a torque y (n,) eliminated.  ``mass`` is only read when the phase
        has free passive joints (None will do otherwise)."""
        tau = np.zeros(self.n)
        if self.u.size:
            tau[self.a] = y[self.a] - self.coupling(mass) @ y[self.u]
        else:
            tau[self.a] = y[self.a]
        return tau


@lru_cache(maxsize=256)
def phase_torque_map(phase: Phase) -> PhaseTorqueMap:
    """The :class:`PhaseTorqueMap` of ``phase``, built once per phase."""
    return PhaseTorqueMap(phase)


def torque_map(phase: Phase, mass: np.ndarray, bias: np.ndarray, qdd_c) -> np.ndarray:
    """The torque map of the book's Sect. 5.6.1 excerpt, Eq. (5.18) with δ = 0, on M and b:

        τ_a = (M_ac − M_ar M_ur⁻¹ M_uc) q̈_c + b_a − M_ar M_ur⁻¹ b_u,     τ_p = 0.

    The active joints drive the free passive ones through the coupling; no torque is
    commanded at a passive (or locked) joint.

    Parameters
    ----------
    phase : Phase
    mass : numpy.ndarray, shape (n, n)
        M(q) of the controller's model.
    bias : numpy.ndarray, shape (n,)
        b(q, q̇) = C q̇ + F + G (Eq. 5.17) with q̇ = 0 at the locked joints.
    qdd_c : array_like, shape (n_c,)
        Commanded accelerations of q_c (rad/s²), in the order of ``phase.controlled``.

    Returns
    -------
    numpy.ndarray, shape (n,)
        τ (N m), zero outside the unlocked active joints.

    Raises
    ------
    SingularCoupling
        If M_ur is singular.
    """
    qdd_c = np.asarray(qdd_c, dtype=float)
    if qdd_c.shape != (len(phase.controlled),):
        raise ValueError(f"phase {phase.name}: qdd_c has shape {qdd_c.shape}, expected "
                         f"({len(phase.controlled)},)")
    mass, bias = np.asarray(mass, dtype=float), np.asarray(bias, dtype=float)
    if mass.shape != (phase.n, phase.n) or bias.shape != (phase.n,):
        raise ValueError(f"phase {phase.name}: mass and bias have shapes {mass.shape}, "
                         f"{bias.shape}, expected ({phase.n}, {phase.n}) and ({phase.n},)")
    return phase_torque_map(phase)(mass, bias, qdd_c)


def phase_torque(model, phase: Phase, q, qd, qdd_c) -> np.ndarray:
    """:func:`torque_map` on ``model`` at (q, q̇) (q̇ taken as 0 at the locked joints): the joint
    torques (N m, shape (n,)) that give the controlled joints the acceleration ``qdd_c``."""
    q, qd = _joint_state(model, phase, q, qd)
    return torque_map(phase, model.mass_matrix(q), model.bias_torque(q, qd), qdd_c)


@dataclass(frozen=True)
class SkewPartition:
    """The partition (5.12) of M, C, F, G into controlled (c) and remaining (r) joints.

    Only the unlocked joints take part (a locked joint neither moves nor enters q_c or q_r).
    M_cc is a principal block of M and C_cc the same block of C, so Ṁ_cc − 2 C_cc is
    skew-symmetric whenever Ṁ − 2C is: the property the game-theory design of Sect. 5.4
    rests on, which the partition (5.2) does not keep.
    """

    M_cc: np.ndarray
    M_cr: np.ndarray
    M_rc: np.ndarray
    M_rr: np.ndarray
    C_cc: np.ndarray
    C_cr: np.ndarray
    C_rc: np.ndarray
    C_rr: np.ndarray
    F_c: np.ndarray
    F_r: np.ndarray
    G_c: np.ndarray
    G_r: np.ndarray


def skew_partition(model, phase: Phase, q, qd) -> SkewPartition:
    """The blocks of Eq. (5.12) of ``phase`` at (q, q̇) (q̇ = 0 at the locked joints)."""
    q, qd = _joint_state(model, phase, q, qd)
    mass, coriolis = model.mass_matrix(q), model.coriolis_matrix(q, qd)
    friction, gravity = model.friction_torque(qd), model.gravity_torque(q)
    c, r = phase.controlled, phase.remaining
    return SkewPartition(_blocks(mass, c, c), _blocks(mass, c, r), _blocks(mass, r, c),
                         _blocks(mass, r, r), _blocks(coriolis, c, c), _blocks(coriolis, c, r),
                         _blocks(coriolis, r, c), _blocks(coriolis, r, r),
                         friction[list(c)], friction[list(r)], gravity[list(c)], gravity[list(r)])


@dataclass(frozen=True)
class PassiveReducedDynamics:
    """The terms of Eq. (5.21): τ_r = M̄ q̈_c + D̄ q̇_c + Ē q̇_r + F̄ + Ḡ, q_c all passive.

    Attributes
    ----------
    M, D : numpy.ndarray, shape (n_c, n_c)
        M̄ = M_rc − M_rr M_cr⁻¹ M_cc and D̄ = D_rc − M_rr M_cr⁻¹ D_cc.
    E : numpy.ndarray, shape (n_c, n_r)
        Ē = D_rr − M_rr M_cr⁻¹ D_cr.
    F, G : numpy.ndarray, shape (n_c,)
        F̄ = F_r − M_rr M_cr⁻¹ F_c and Ḡ = G_r − M_rr M_cr⁻¹ G_c.
    """

    M: np.ndarray
    D: np.ndarray
    E: np.ndarray
    F: np.ndarray
    G: np.ndarray


def passive_reduced_dynamics(model, phase: Phase, q, qd, D=None) -> PassiveReducedDynamics:
    """The partition (5.20) and its reduction (5.21) of a phase that controls only passive joints.

    The first block row (the passive joints, τ_c = 0) is solved for q̈_r and substituted in the
    second (the remaining, active joints).  ``D`` is the factorization D(q, q̇) q̇ = C(q, q̇) q̇
    of the Coriolis and centripetal torques (Sect. 5.5.1 chooses it to make N̄ skew); by
    default the model's C.

    Raises
    ------
    ValueError
        If q_c holds an active joint or is not as long as q_r (M_cr must be square).
    SingularCoupling
        If M_cr is singular at q.
    """
    q, qd = _joint_state(model, phase, q, qd)
    c, r = phase.controlled, phase.remaining
    if any(phase.configuration[j] == ACTIVE_LETTER for j in c) or len(c) != len(r):
        raise ValueError(f"phase {phase.name}: Eq. (5.20) needs q_c of passive joints only and as "
                         f"many remaining joints, got q_c = {[j + 1 for j in c]}, q_r = {[j + 1 for j in r]}")
    mass = model.mass_matrix(q)
    D = model.coriolis_matrix(q, qd) if D is None else np.asarray(D, dtype=float)
    friction, gravity = model.friction_torque(qd), model.gravity_torque(q)
    K = _solve_coupling(_blocks(mass, c, r).T, _blocks(mass, r, r).T, np.abs(mass).max(), phase,
                        "M_cr of Eq. (5.20)").T                          # M_rr M_cr⁻¹
    return PassiveReducedDynamics(
        M=_blocks(mass, r, c) - K @ _blocks(mass, c, c),
        D=_blocks(D, r, c) - K @ _blocks(D, c, c),
        E=_blocks(D, r, r) - K @ _blocks(D, c, r),
        F=friction[list(r)] - K @ friction[list(c)],
        G=gravity[list(r)] - K @ gravity[list(c)])


@dataclass(frozen=True)
class QuasiLPV:
    """The quasi-LPV error model (5.5) of a phase at (q, q̇): x̃̇_c = Ā x̃_c + B̄ ū + B̄ w̄.

    Attributes
    ----------
    A : numpy.ndarray, shape (2 n_a, 2 n_a)
        Ā = [[0, I], [0, −M̄0⁻¹ C̄0]].
    B : numpy.ndarray, shape (2 n_a, n_a)
        B̄ = [0; I].
    reduced : ReducedDynamics
        The terms of Eq. (5.3) Ā and the torque (5.6) are made of.
    """

    A: np.ndarray
    B: np.ndarray
    reduced: ReducedDynamics


def quasi_lpv(model, phase: Phase, q, qd) -> QuasiLPV:
    """Ā and B̄ of Eq. (5.5) for ``phase`` at (q, q̇)."""
    reduced = reduced_dynamics(model, phase, q, qd)
    n_a = reduced.M.shape[0]
    A = np.zeros((2 * n_a, 2 * n_a))
    A[:n_a, n_a:] = np.eye(n_a)
    A[n_a:, n_a:] = -np.linalg.solve(reduced.M, reduced.C)
    return QuasiLPV(A, np.vstack([np.zeros((n_a, n_a)), np.eye(n_a)]), reduced)


class PhaseLPVPlant:
    """The quasi-LPV model (5.5) of one phase frozen along its scheduling parameters, in the
    book's state-feedback form (3.29) with C1 = I (z1 = x̃_c), C2 = 0 (z2 = ū) and B1 = B2 = B̄.

    ρ are entries of x̃_c = [q̃_c; q̃̇_c] (``rho_states``, 0-based into the 2 n_c states); the
    frozen point is q = ``reference`` + the scheduled position errors, q̇ = ``velocity`` + the
    scheduled velocity errors (the unscheduled errors taken as zero).

    Parameters
    ----------
    model : RobotModel
    phase : Phase
    reference, velocity : array_like, shape (n,)
        rad, rad/s.
    rho_states : sequence of int
        Which entries of x̃_c the parameters are.
    """

    def __init__(self, model, phase: Phase, reference, velocity, rho_states):
        self.model, self.phase = model, phase
        self.reference = np.array(reference, dtype=float)
        self.velocity = np.array(velocity, dtype=float)
        self.rho_states = tuple(int(k) for k in rho_states)
        n_c = len(phase.controlled)
        if self.reference.shape != (phase.n,) or self.velocity.shape != (phase.n,) \
                or any(not 0 <= k < 2 * n_c for k in self.rho_states):
            raise ValueError(f"phase {phase.name}: reference and velocity need {phase.n} entries "
                             f"and the scheduled states must lie in 0..{2 * n_c - 1}")
        self.joints = [phase.controlled[k % n_c] for k in self.rho_states]
        self.is_rate = [k >= n_c for k in self.rho_states]
        B = np.vstack([np.zeros((n_c, n_c)), np.eye(n_c)])
        self.constant = {"B1": B, "B2": B, "C1": np.eye(2 * n_c), "C2": np.zeros((n_c, 2 * n_c))}

    def frozen_state(self, rho) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) of the frozen point of parameter values ``rho`` (m,)."""
        q, qd = self.reference.copy(), self.velocity.copy()
        for value, joint, rate in zip(rho, self.joints, self.is_rate):
            if rate:
                qd[joint] += value
            else:
                q[joint] += value
        return q, qd

    def __call__(self, points) -> dict:
        """{A (P, 2n_c, 2n_c), B1, B2, C1, C2 (P, ...)} at ``points`` (P, m)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        A = np.array([quasi_lpv(self.model, self.phase, *self.frozen_state(r)).A for r in points])
        P = len(points)
        return {"A": A, **{k: np.broadcast_to(v, (P,) + v.shape) for k, v in self.constant.items()}}


def quasi_lpv_torque(model, phase: Phase, q, qd, qd_ref_c, qdd_ref_c, u) -> np.ndarray:
    """The torque (5.6) of the input ū of Eq. (5.5), shape (n), zero outside the active joints:

        τ_a = M̄0 (q̈_c^d + ū) + C̄0 q̇_c^d + D̄0 q̇_r + F̄0 + Ḡ0.
    """
    q, qd = _joint_state(model, phase, q, qd)
    r = reduced_dynamics(model, phase, q, qd)
    tau = np.zeros(phase.n)
    tau[list(phase.active)] = (r.M @ (np.asarray(qdd_ref_c, float) + np.asarray(u, float))
                               + r.C @ np.asarray(qd_ref_c, float)
                               + r.D @ qd[list(phase.remaining)] + r.F + r.G)
    return tau


class QuasiLPVTorque:
    """The torque (5.6) of one phase with its index arrays built once: the per-sample form of
    :func:`quasi_lpv_torque` for a law that has checked its inputs itself.

    Parameters
    ----------
    phase : Phase

    Notes
    -----
    Substituting M̄0, C̄0, D̄0, F̄0, Ḡ0 of Eq. (5.3) into (5.6) regroups it as τ_a = y_a − K y_u
    with K = M_ar M_ur⁻¹ and the full-arm torque

        y = M(q) α + C(q, q̇) v + F(q̇) + G(q),   α_c = q̈_c^d + ū, v_c = q̇_c^d, v_r = q̇_r,

    α and v zero elsewhere (the locked joints and the remaining ones' accelerations): one call
    of the arm's ``unchecked_torque`` kernel (Property 4.1's M a + C v + F + G) where the
    model has it, and M only for K when the phase has free passive joints.  The same sums
    in another order: equal to :func:`quasi_lpv_torque` to rounding
    (``tests/unit/test_underactuated_model.py``).
    """

    __slots__ = ("n", "controlled", "remaining", "reduce", "needs_mass")

    def __init__(self, phase: Phase):
        self.n = phase.n
        self.controlled, self.remaining = tuple(phase.controlled), tuple(phase.remaining)
        torque_map = phase_torque_map(phase)
        self.reduce, self.needs_mass = torque_map.reduce, bool(torque_map.u.size)

    def __call__(self, model, q: np.ndarray, qd: np.ndarray, qd_ref_c: np.ndarray,
                 qdd_ref_c: np.ndarray, u: np.ndarray) -> np.ndarray:
        """τ (n,) of (5.6) at q, q̇ (float arrays (n,), q̇ zero at the locked joints) for the
        reference q̇_c^d, q̈_c^d and the input ū (float arrays (n_c,))."""
        v, a = [0.0] * self.n, [0.0] * self.n
        for j, rate, acc in zip(self.controlled, qd_ref_c.tolist(), (qdd_ref_c + u).tolist()):
            v[j], a[j] = rate, acc
        qd_list = qd.tolist()
        for j in self.remaining:
            v[j] = qd_list[j]
        kernel = getattr(model, "unchecked_torque", None)
        if kernel is not None:
            y = np.array(kernel(q.tolist(), qd_list, v, a))
        else:
            y = (model.mass_matrix(q) @ np.array(a) + model.coriolis_matrix(q, qd) @ np.array(v)
                 + model.friction_torque(qd) + model.gravity_torque(q))
        return self.reduce(model.mass_matrix(q) if self.needs_mass else None, y)


@lru_cache(maxsize=256)
def quasi_lpv_torque_map(phase: Phase) -> QuasiLPVTorque:
    """The :class:`QuasiLPVTorque` of ``phase``, built once per phase."""
    return QuasiLPVTorque(phase)


# ---------------------------------------------------------------------------- schedule

@dataclass(frozen=True)
class PhaseReference:
    """The reference of the controlled joints during one phase, planned when the phase starts.

    Each controlled joint j moves from ``start[j]`` with velocity ``start_velocity[j]`` (the
    state when the phase begins) to ``target[j]`` in ``durations[j]`` seconds along the quintic
    with zero acceleration at both ends and zero final velocity, then rests there.

    Attributes
    ----------
    t0 : float
        Time the phase starts (s).
    start, start_velocity, target, durations : numpy.ndarray, shape (n_c,)
        rad, rad/s, rad, s (durations > 0).
    """

    t0: float
    start: np.ndarray
    start_velocity: np.ndarray
    target: np.ndarray
    durations: np.ndarray

    def __post_init__(self):
        # the quintic's coefficients per joint, as floats, computed once when the phase plans
        # its reference: evaluating them is then a few float operations per joint and sample
        h = np.asarray(self.durations, dtype=float)
        d, v0 = self.target - self.start, self.start_velocity * h
        columns = (self.start, h, v0, 10.0 * d - 6.0 * v0, -15.0 * d + 8.0 * v0, 6.0 * d - 3.0 * v0, h * h)
        object.__setattr__(self, "_joints", tuple(zip(*(np.asarray(x, float).tolist() for x in columns))))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_c^d, q̇_c^d, q̈_c^d at time ``t`` (before t0 the start values)."""
        pos, vel, acc = [], [], []
        elapsed = float(t) - self.t0
        for start, h, v0, a3, a4, a5, h2 in self._joints:
            s = min(max(elapsed / h, 0.0), 1.0)
            pos.append(start + s * (v0 + s * s * (a3 + s * (a4 + s * a5))))
            vel.append((v0 + s * s * (3.0 * a3 + s * (4.0 * a4 + s * 5.0 * a5))) / h)
            acc.append(s * (6.0 * a3 + s * (12.0 * a4 + s * 20.0 * a5)) / h2)
        return np.array(pos), np.array(vel), np.array(acc)


def settled(phase: Phase, q, qd, setpoint, position_tolerance: float,
            speed_tolerance: float) -> bool:
    """Whether every free passive joint of ``phase`` is within ``position_tolerance`` (rad) of
    its ``setpoint`` entry and moves slower than ``speed_tolerance`` (rad/s): the moment to
    lock it and start the next phase.  A phase without free passive joints never settles."""
    free = list(phase.free)
    if not free:
        return False
    q, qd, setpoint = (np.asarray(x, dtype=float) for x in (q, qd, setpoint))
    return bool(np.all(np.abs(q[free] - setpoint[free]) <= position_tolerance)
                and np.all(np.abs(qd[free]) <= speed_tolerance))
