"""A discrete-time Markov mode process θ(k) (Chap. 6), realized from its own seed.

The mode is sampled every ``period`` seconds: θ(k+1) = j with probability P[θ(k), j].  A
mode may name an actuation configuration (one letter per joint, ``A`` active or ``P``
passive, as the book's AAA, APA, ...): when the realized mode changes configuration, the
simulation fails or restores the actuators accordingly, so random fault times come from the
chain itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Rows of a transition matrix must sum to 1 within this tolerance.
ROW_SUM_TOL = 1e-9


@dataclass(frozen=True)
class MarkovModes:
    """Transition matrix ``P`` (N, N), sampling ``period`` (s), ``initial`` mode, ``seed``,
    and optionally one configuration string per mode."""

    P: np.ndarray
    period: float
    initial: int = 0
    seed: int = 0
    configurations: tuple[str, ...] | None = None

    def __post_init__(self):
        P = np.array(self.P, dtype=float)
        if P.ndim != 2 or P.shape[0] != P.shape[1] or P.size == 0:
            raise ValueError(f"transition matrix must be square, got shape {P.shape}")
        if not np.all(np.isfinite(P)) or np.any(P < 0):
            raise ValueError("transition probabilities must be finite and non-negative")
        rows = np.abs(P.sum(axis=1) - 1.0)
        if np.any(rows > ROW_SUM_TOL):
            raise ValueError(f"row {int(np.argmax(rows)) + 1} of the transition matrix sums to "
                             f"{P.sum(axis=1)[np.argmax(rows)]:.12g}, not 1")
        if not (np.isfinite(self.period) and self.period > 0):
            raise ValueError(f"mode sampling period must be positive, got {self.period}")
        if not 0 <= self.initial < P.shape[0]:
            raise ValueError(f"initial mode {self.initial} is not one of 0..{P.shape[0] - 1}")
        if self.configurations is not None:
            configs = tuple(self.configurations)
            if len(configs) != P.shape[0] or len({len(c) for c in configs}) != 1 \
                    or any(set(c) - {"A", "P"} for c in configs):
                raise ValueError(f"configurations must be {P.shape[0]} strings of one length over "
                                 f"'A' and 'P', got {configs}")
            object.__setattr__(self, "configurations", configs)
        object.__setattr__(self, "P", P)

    @property
    def count(self) -> int:
        return self.P.shape[0]

    def realize(self, duration: float) -> np.ndarray:
        """The mode of every sampling period up to ``duration``, shape (K,), from ``seed``."""
        steps = int(np.floor(duration / self.period + 1e-9)) + 1
        rng = np.random.default_rng(self.seed)
        draws = rng.random(steps)
        cumulative = np.cumsum(self.P, axis=1)
        modes = np.empty(steps, dtype=np.int64)
        modes[0] = self.initial
        for k in range(1, steps):
            row = cumulative[modes[k - 1]]
            modes[k] = min(int(np.searchsorted(row, draws[k] * row[-1], side="right")), self.count - 1)
        return modes
