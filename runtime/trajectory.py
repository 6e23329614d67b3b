"""Reference trajectories: one quintic per joint, or quintic segments through via points.

Both give the reference position, velocity and acceleration at a time (``ref(t)``), the
initial position ``q0`` the plant starts at, and the ``duration`` after which the reference
rests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _finite(name: str, value, ndim: int) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.ndim != ndim:
        array = array.reshape(-1) if ndim == 1 else array
    if array.ndim != ndim or not np.all(np.isfinite(array)):
        raise ValueError(f"trajectory {name} must be a finite {ndim}-D array, got shape {array.shape}")
    return array


@dataclass(frozen=True)
class QuinticTrajectory:
    """Each joint moves from ``q0`` to ``qf`` (rad) in ``T`` seconds along a quintic, then rests."""

    q0: np.ndarray
    qf: np.ndarray
    T: np.ndarray

    def __post_init__(self):
        for name in ("q0", "qf", "T"):
            object.__setattr__(self, name, _finite(name, getattr(self, name), 1))
        if not (self.q0.shape == self.qf.shape == self.T.shape):
            raise ValueError(f"trajectory q0, qf, T have shapes {self.q0.shape}, {self.qf.shape}, {self.T.shape}")
        if np.any(self.T <= 0):
            raise ValueError("trajectory durations T must be positive")

    @property
    def duration(self) -> float:
        return float(self.T.max())

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity and acceleration at time ``t``.

        Clipping s = t/T to [0, 1] suffices: the quintic's velocity and acceleration vanish at both ends.
        """
        s = np.minimum(np.maximum(t / self.T, 0.0), 1.0)
        d = self.qf - self.q0
        s2 = s * s
        pos = self.q0 + d * s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        vel = d * s2 * (30.0 - 60.0 * s + 30.0 * s2) / self.T
        acc = d * s * (60.0 - 180.0 * s + 120.0 * s2) / (self.T * self.T)
        return pos, vel, acc


@dataclass(frozen=True)
class ViaPointTrajectory:
    """Quintic segments through via points: the reference of control phases and of re-planning.

    The reference passes through ``positions[k]`` (rad, shape (K, n)) at ``times[k]`` (s,
    strictly increasing, ``times[0] = 0``) with velocity ``velocities[k]`` (rad/s, default
    zero: rest-to-rest segments, as the book's control phases) and zero acceleration; each
    segment is the quintic those six boundary values fix.  It rests at the last point, where
    the velocity must be zero.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None

    def __post_init__(self):
        times, positions = _finite("times", self.times, 1), _finite("positions", self.positions, 2)
        velocities = np.zeros_like(positions) if self.velocities is None else \
            _finite("velocities", self.velocities, 2)
        if times.size < 2 or positions.shape[0] != times.size or velocities.shape != positions.shape:
            raise ValueError(f"via points need K >= 2 times and (K, n) positions and velocities, got "
                             f"{times.shape}, {positions.shape}, {velocities.shape}")
        if times[0] != 0.0 or np.any(np.diff(times) <= 0):
            raise ValueError(f"via-point times must start at 0 and increase strictly, got {times.tolist()}")
        if np.any(velocities[-1] != 0):
            raise ValueError("the velocity at the last via point must be zero (the reference rests there)")
        for name, value in (("times", times), ("positions", positions), ("velocities", velocities)):
            object.__setattr__(self, name, value)

    @property
    def q0(self) -> np.ndarray:
        return self.positions[0]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position, velocity and acceleration at time ``t``."""
        n = self.positions.shape[1]
        if t >= self.times[-1]:
            return self.positions[-1].copy(), np.zeros(n), np.zeros(n)
        if t <= 0.0:
            return self.positions[0].copy(), self.velocities[0].copy(), np.zeros(n)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        h = self.times[k + 1] - self.times[k]
        s = (t - self.times[k]) / h
        d = self.positions[k + 1] - self.positions[k]
        v0, v1 = self.velocities[k] * h, self.velocities[k + 1] * h       # d/ds of the segment
        a3 = 10.0 * d - 6.0 * v0 - 4.0 * v1
        a4 = -15.0 * d + 8.0 * v0 + 7.0 * v1
        a5 = 6.0 * d - 3.0 * v0 - 3.0 * v1
        pos = self.positions[k] + s * (v0 + s * s * (a3 + s * (a4 + s * a5)))
        vel = (v0 + s * s * (3.0 * a3 + s * (4.0 * a4 + s * 5.0 * a5))) / h
        acc = s * (6.0 * a3 + s * (12.0 * a4 + s * 20.0 * a5)) / (h * h)
        return pos, vel, acc
