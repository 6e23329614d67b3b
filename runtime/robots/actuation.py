"""Per-joint actuation state of an open chain: active, passive free, passive locked.

A joint is *active* when its actuator drives it and *passive* when it has no working actuator
(Sect. 5.2, where passive joints carry on/off brakes).  A passive joint is either *free*: it
swings under the dynamic coupling with the others and receives no torque, the free-swinging
fault of Sect. 6.2; or *locked*: its brake holds it, so q̇ = q̈ = 0 there and, as Eq. (6.2)
puts it, it drops out of the motion.

Convention for the brake.  At a locked joint the commanded torque (if its actuator still works)
keeps acting and the brake supplies whatever torque h keeps the joint still, so the arm obeys

    M(q) q̈ + b(q, q̇) = τ + h,    q̈_ℓ = 0,   h_u = 0,

with ℓ the locked and u the unlocked joints.  h is the brake's reaction, the *holding torque*;
with the Lagrange multiplier λ of the constraint J q̈ = 0 (J the selection rows of the locked
joints, M q̈ + Jᵀ λ = τ − b) it is h = −Jᵀ λ.

Every function takes arrays of shape (n,) and any :class:`runtime.robots.RobotModel`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Actuation codes, one per joint.
ACTIVE = 0
FREE = 1
LOCKED = 2
STATES = (ACTIVE, FREE, LOCKED)


@dataclass(frozen=True)
class ConstrainedAcceleration:
    """The motion of an arm some of whose joints are held by their brakes.

    Attributes
    ----------
    qdd : numpy.ndarray, shape (n,)
        Joint accelerations (rad/s²), exactly 0 at the locked joints.
    holding : numpy.ndarray, shape (n,)
        Torque (N m) each brake supplies to keep its joint still, exactly 0 at unlocked joints.
    """

    qdd: np.ndarray
    holding: np.ndarray


def _joint_vector(x, name: str, n: int) -> np.ndarray:
    """``x`` as a float array of shape (n,)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (n,):
        raise ValueError(f"{name} has shape {x.shape}, expected ({n},)")
    return x


def _lock_mask(locked, n: int) -> np.ndarray:
    """``locked`` as a boolean array of shape (n,); integer codes are refused, not cast."""
    locked = np.asarray(locked)
    if locked.shape != (n,) or locked.dtype != bool:
        raise ValueError(f"locked must be a boolean mask of shape ({n},), got dtype "
                         f"{locked.dtype} and shape {locked.shape}")
    return locked


def _states(states, n: int) -> np.ndarray:
    """``states`` as an integer array of shape (n,) holding only ACTIVE, FREE or LOCKED."""
    states = np.asarray(states)
    if states.shape != (n,) or states.dtype.kind not in "iu":
        raise ValueError(f"states must be integer codes of shape ({n},), got dtype "
                         f"{states.dtype} and shape {states.shape}")
    if not np.all(np.isin(states, STATES)):
        raise ValueError(f"states must hold only ACTIVE={ACTIVE}, FREE={FREE} or "
                         f"LOCKED={LOCKED}, got {states.tolist()}")
    return states


def locked_joints(states) -> np.ndarray:
    """The boolean mask of the LOCKED entries of ``states`` (integer codes, shape (n,))."""
    states = np.asarray(states)
    return _states(states, states.size) == LOCKED


def applied_torque(commanded, states) -> np.ndarray:
    """The torque the actuators apply: the command, zeroed at FREE joints.

    Parameters
    ----------
    commanded : array_like, shape (n,)
        Torque (N m) the controller asks for.
    states : array_like of int, shape (n,)
        ACTIVE, FREE or LOCKED per joint.

    Returns
    -------
    numpy.ndarray, shape (n,)
        τ with τ_i = 0 at free joints (no actuation, Sect. 6.2).  At LOCKED joints the command
        is kept: it acts on the joint and the brake's holding torque reacts to it
        (:func:`constrained_dynamics`).
    """
    commanded = np.asarray(commanded, dtype=float)
    if commanded.ndim != 1:
        raise ValueError(f"commanded has shape {commanded.shape}, expected (n,)")
    states = _states(states, commanded.size)
    return np.where(states == FREE, 0.0, commanded)


def constrained_dynamics(model, q, qd, tau, locked) -> ConstrainedAcceleration:
    """Accelerations and brake holding torques with some joints locked, Eqs. (2.1), (6.2).

    Splitting M and b into unlocked (u) and locked (ℓ) blocks, q̈_ℓ = 0 and

        M_uu q̈_u = τ_u − b_u,      h_ℓ = M_ℓu q̈_u + b_ℓ − τ_ℓ,

    so only the unlocked block is solved.  With nothing locked this is the model's
    ``forward_dynamics``; with everything locked q̈ = 0 and h = b − τ.

    Parameters
    ----------
    model : RobotModel
    q, qd, tau : array_like, shape (n,)
        Joint angles (rad), velocities (rad/s) and applied torques (N m, see
        :func:`applied_torque`).
    locked : array_like of bool, shape (n,)
        True where the brake holds the joint.

    Returns
    -------
    ConstrainedAcceleration

    Raises
    ------
    ValueError
        On a wrong shape, a mask that is not boolean, or a locked joint that moves (engage its
        brake with :func:`engage_brakes` first).
    """
    n = model.n
    q = _joint_vector(q, "q", n)
    qd = _joint_vector(qd, "qd", n)
    tau = _joint_vector(tau, "tau", n)
    locked = _lock_mask(locked, n)
    if np.any(qd[locked] != 0.0):
        raise ValueError(f"qd must be 0 at the locked joints {np.flatnonzero(locked).tolist()}, "
                         f"got {qd[locked].tolist()}")
    if not locked.any():
        return ConstrainedAcceleration(model.forward_dynamics(q, qd, tau), np.zeros(n))
    free = ~locked
    mass = model.mass_matrix(q)
    net = tau - model.bias_torque(q, qd)
    qdd = np.zeros(n)
    qdd[free] = np.linalg.solve(mass[np.ix_(free, free)], net[free])
    holding = np.zeros(n)
    holding[locked] = mass[np.ix_(locked, free)] @ qdd[free] - net[locked]
    return ConstrainedAcceleration(qdd, holding)


def engage_brakes(model, q, qd, locked) -> np.ndarray:
    """The joint velocity just after brakes engage, an impulsive (plastic) constraint.

    The brakes apply an impulse ι only at the locked joints, M (q̇⁺ − q̇) = Jᵀ ι, and stop them,
    q̇⁺_ℓ = 0.  So the unlocked components of the generalized momentum are conserved,
    (M q̇⁺)_u = (M q̇)_u, which gives

        q̇⁺_u = q̇_u + M_uu⁻¹ M_uℓ q̇_ℓ,      q̇⁺_ℓ = 0,

    and the kinetic energy cannot increase (the loss is ½ (q̇ − q̇⁺)ᵀ M (q̇ − q̇⁺) ≥ 0).

    Parameters
    ----------
    model : RobotModel
    q, qd : array_like, shape (n,)
        Joint angles (rad) and velocities (rad/s) just before the brakes engage.
    locked : array_like of bool, shape (n,)
        Every joint held after the event: the newly braked ones and any already locked (whose
        velocity is already 0).

    Returns
    -------
    numpy.ndarray, shape (n,)
        q̇⁺, exactly 0 at the locked joints.
    """
    n = model.n
    q = _joint_vector(q, "q", n)
    qd = _joint_vector(qd, "qd", n)
    locked = _lock_mask(locked, n)
    free = ~locked
    mass = model.mass_matrix(q)
    qd_plus = np.zeros(n)
    qd_plus[free] = qd[free] + np.linalg.solve(mass[np.ix_(free, free)],
                                               mass[np.ix_(free, locked)] @ qd[locked])
    return qd_plus
