"""The Jacobians of a robot's state equation at one operating point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Linearization:
    """ẋ ≈ A (x − x₀) + B (τ − τ₀) about an operating point (x₀, τ₀), x = [q; q̇].

    Attributes
    ----------
    A : numpy.ndarray, shape (2 n, 2 n)
        ∂f/∂x of the state derivative f(x, τ) = [q̇; q̈(q, q̇, τ)].
    B : numpy.ndarray, shape (2 n, n)
        ∂f/∂τ.
    """

    A: np.ndarray
    B: np.ndarray
