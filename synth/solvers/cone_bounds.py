"""Collatz–Wielandt bounds for operators on stacks of symmetric matrices that preserve the
cone of positive semidefinite stacks (the second-moment operator of a discrete-time MJLS,
:mod:`synth.solvers.mjls_radius`; the shifted resolvent of a continuous-time one,
:mod:`synth.solvers.mjls_ct_structured`).

For such an operator 𝓣 and any stack Y ≻ 0, μY ⪯ 𝓣(Y) ⪯ νY bounds its spectral radius (or,
for a resolvent-positive generator, its spectral abscissa) by μ from below and ν from above,
with μ, ν the extreme eigenvalues of Y_i^{-1/2} 𝓣_i(Y) Y_i^{-1/2} over the modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Bracket:
    """lower ≤ the enclosed eigenvalue ≤ upper, both Collatz–Wielandt bounds, after ``steps``
    power-iteration steps."""

    lower: float
    upper: float
    steps: int


def collatz_wielandt(Y: np.ndarray, image: np.ndarray) -> tuple[float, float] | None:
    """(μ, ν) with μY ⪯ ``image`` ⪯ νY for the stack Y (N, n, n) and its image 𝓣(Y), or None
    if Y is not positive definite."""
    try:
        L = np.linalg.cholesky(Y)
    except np.linalg.LinAlgError:
        return None
    M = np.linalg.solve(L, np.swapaxes(np.linalg.solve(L, image), -1, -2))
    w = np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))
    return float(np.min(w)), float(np.max(w))


@dataclass
class Narrowing:
    """The best bounds of a power iteration so far, and when to stop it: once the bracket is
    ``rtol`` wide, or has not narrowed by 10 % in ``stall`` steps (the rounding floor)."""

    rtol: float
    stall: int
    lower: float = -np.inf
    upper: float = np.inf
    width: float = np.inf
    narrowed_at: int = 0

    def done(self, step: int, bounds: tuple[float, float]) -> bool:
        """Take step ``step``'s (μ, ν); True when the iteration should stop."""
        self.lower, self.upper = max(self.lower, bounds[0]), min(self.upper, bounds[1])
        gap = self.upper - self.lower
        if gap <= self.rtol * max(abs(self.upper), abs(self.lower)):
            return True
        if gap < 0.9 * self.width:
            self.width, self.narrowed_at = gap, step
            return False
        return step - self.narrowed_at >= self.stall
