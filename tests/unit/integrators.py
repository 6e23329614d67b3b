"""A plain classical Runge–Kutta integration for tests that check conserved quantities."""

import numpy as np


def rk4_states(derivative, x0, dt: float, steps: int) -> np.ndarray:
    """States of x' = derivative(x) from x0, one row per step (steps + 1 rows), classical RK4."""
    x = np.asarray(x0, dtype=float)
    states = [x]
    for _ in range(steps):
        k1 = derivative(x)
        k2 = derivative(x + 0.5 * dt * k1)
        k3 = derivative(x + 0.5 * dt * k2)
        k4 = derivative(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        states.append(x)
    return np.array(states)
