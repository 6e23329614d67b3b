"""The frozen-parameter lower bound on a gridded LPV output-feedback γ, Sect. 3.4.2.

At a grid point ρ_k with ρ̇ = 0 the LMIs (3.36)–(3.38) are those of the LTI H∞ problem of
the frozen plant (3.34) at ρ_k (Ẋ and Ẏ vanish), so every γ they admit is at least that
plant's H∞ optimum, and the largest such optimum over the grid bounds the LPV γ from below.
This holds when ρ̇ = 0 lies in the rate box of every parameter the bases depend on (the LMIs
are affine in ρ̇ and imposed at the box's vertices), which :func:`frozen_gamma_bound` reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.errors import SynthesisError
from synth.lpv import LPVProblem
from synth.plant import Plant
from synth.solvers.riccati import hinfsyn

PLANT_BLOCKS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


@dataclass(frozen=True)
class FrozenBound:
    """Frozen-point LTI H∞ optima over a set of scheduling points.

    Attributes
    ----------
    gamma : float
        max_k γ_LTI(ρ_k) over the points where the Riccati synthesis applies (nan if none).
    point : ndarray, shape (m,)
        The ρ_k where the maximum is attained (nan if none).
    gammas : ndarray, shape (P,)
        γ_LTI at every point (nan where the Riccati formulas' assumptions fail).
    skipped : tuple of str
        One message per point left out, naming the point and the failed assumption.
    rate_box_has_zero : bool
        ρ̇ = 0 is admissible for every parameter the bases depend on, so ``gamma`` bounds
        the LPV γ.
    """

    gamma: float
    point: np.ndarray
    gammas: np.ndarray
    skipped: tuple[str, ...]
    rate_box_has_zero: bool


def frozen_gamma_bound(problem: LPVProblem, points: np.ndarray | None = None,
                       rtol: float = 1e-4) -> FrozenBound:
    """The largest frozen-point LTI H∞ optimum of an output-feedback LPV plant (3.34).

    Parameters
    ----------
    problem : LPVProblem
        Output-feedback plant (C2, D21 given); its grid is used unless ``points`` is given.
    points : ndarray, shape (P, m), optional
        Scheduling points to freeze the plant at.
    rtol : float
        Relative accuracy of each γ_LTI (``hinfsyn``'s bisection, which returns the smallest
        feasible level found, so each γ_LTI is at most 1 + rtol above the optimum).

    Returns
    -------
    FrozenBound

    Examples
    --------
    The double integrator q̈ = u + δ, y = r - q, z = [r - q; u] has γ_LTI = 1/sin(π/8):

    >>> import numpy as np
    >>> from synth.lpv import LPVProblem
    >>> p = dict(A=[[0, 1], [0, 0]], B1=[[0, 0], [1, 0]], B2=[[0], [1]], C1=[[-1, 0], [0, 0]],
    ...          C2=[[-1, 0]], D11=[[0, 1], [0, 0]], D12=[[0], [1]], D21=[[0, 1]])
    >>> lpv = LPVProblem(("r",), [[0.0]], [[0.0, 0.0]], lambda pts: p,
    ...                  lambda pts: (np.ones((len(pts), 1)), np.zeros((len(pts), 1, 1))))
    >>> bool(abs(frozen_gamma_bound(lpv).gamma * np.sin(np.pi / 8) - 1) < 1e-4)
    True
    """
    pts = problem.grid if points is None else np.atleast_2d(np.asarray(points, float))
    stacks = problem.plant_at(pts, output_feedback=True)
    gammas = np.full(len(pts), np.nan)
    skipped = []
    for k in range(len(pts)):
        plant = Plant.from_blocks(*(stacks[key][k] for key in PLANT_BLOCKS))
        try:
            gammas[k] = hinfsyn(plant, rtol=rtol).gamma_bound
        except SynthesisError as exc:
            skipped.append(f"frozen bound: ρ = {pts[k].tolist()} left out: {exc}")
    finite = np.isfinite(gammas)
    worst = int(np.argmax(np.where(finite, gammas, -np.inf)))
    active = np.zeros(problem.m, bool)
    for which in ("x", "y"):
        active |= np.any(problem.basis_at(pts, which)[1] != 0, axis=(0, 1))
    lo, hi = problem.rate_bounds[active].T
    return FrozenBound(
        gamma=float(gammas[worst]) if finite.any() else float("nan"),
        point=pts[worst].copy() if finite.any() else np.full(problem.m, np.nan),
        gammas=gammas, skipped=tuple(skipped),
        rate_box_has_zero=bool(np.all((lo <= 0) & (hi >= 0))))
