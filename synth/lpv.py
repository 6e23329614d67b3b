"""Gridded LPV synthesis data types, Sect. 3.4: the problem (plant, grid, rate box, basis)
and the designs and certificates the solvers return.

A problem is data plus two callables.  ``plant(points)`` maps a ``(P, m)`` array of
scheduling-parameter values to stacks of the generalized-plant matrices of Eqs. (3.29) and
(3.34); ``basis(points)`` maps them to the basis functions φ_i(ρ) of Eqs. (3.32)/(3.43) and
their gradients.  Callables rather than stored stacks let the certificate re-evaluate every
inequality on a grid finer than the one the LMIs were imposed on.

Plant convention (one for state and output feedback, the partition of ``hinfsyn``):

    ẋ = A x + B1 w + B2 u,   z = C1 x + D11 w + D12 u,   y = C2 x + D21 w   (D22 = 0).

The book's state-feedback form (3.29), z = [C1 x; C2 x + u], is the case C1 → [C1; C2],
D12 → [0; I].
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from runtime.lpv_formulas import ControllerHat, LPVController  # noqa: F401  (result types)

PlantFn = Callable[[np.ndarray], dict]
BasisFn = Callable[[np.ndarray], tuple]

# Keys every plant needs, and the zero-defaulted feedthroughs.
_STATE_KEYS = ("A", "B1", "B2", "C1")
_OPTIONAL_ZERO = ("D11", "D12")
_OF_KEYS = ("C2", "D21")


def _as_stack(name: str, value, P: int) -> np.ndarray:
    """A ``(P, r, c)`` float stack from a stack or one constant 2-D matrix."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2:
        arr = np.broadcast_to(arr, (P,) + arr.shape)
    if arr.ndim != 3 or arr.shape[0] != P:
        raise ValueError(f"plant matrix {name} has shape {arr.shape}, expected ({P}, rows, cols) "
                         f"or a constant (rows, cols)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"plant matrix {name} has non-finite entries")
    return arr


def check_plant(data: dict, P: int, output_feedback: bool) -> dict[str, np.ndarray]:
    """Validate plant stacks at ``P`` points and return cleaned ``(P, r, c)`` float arrays.

    Parameters
    ----------
    data : dict
        ``A, B1, B2, C1`` and optionally ``D11, D12`` (zero if absent); with
        ``output_feedback`` also ``C2, D21``.  Each value is a ``(P, r, c)`` stack or one
        constant ``(r, c)`` matrix.
    P : int
        Number of points the plant was evaluated at.
    output_feedback : bool
        Whether the measurement matrices of Eq. (3.34) are required.

    Raises
    ------
    ValueError
        Naming the matrix and its expected versus actual shape.
    """
    need = _STATE_KEYS + (_OF_KEYS if output_feedback else ())
    missing = [k for k in need if k not in data]
    if missing:
        raise ValueError(f"plant callable did not return {', '.join(missing)}")
    out = {k: _as_stack(k, data[k], P) for k in need}
    n = out["A"].shape[1]
    nw, nu, nz = out["B1"].shape[2], out["B2"].shape[2], out["C1"].shape[1]
    for k in _OPTIONAL_ZERO:
        out[k] = _as_stack(k, data[k], P) if k in data else None
    shapes = {"A": (n, n), "B1": (n, nw), "B2": (n, nu), "C1": (nz, n),
              "D11": (nz, nw), "D12": (nz, nu)}
    if output_feedback:
        ny = out["C2"].shape[1]
        shapes.update(C2=(ny, n), D21=(ny, nw))
    for k, shape in shapes.items():
        if out[k] is None:
            out[k] = np.zeros((P,) + shape)
        elif out[k].shape[1:] != shape:
            raise ValueError(f"plant matrix {k} has shape {out[k].shape[1:]}, expected {shape}")
    return out


def check_basis(phi, dphi, P: int, m: int, name: str = "basis") -> tuple[np.ndarray, np.ndarray]:
    """Validate basis values ``(P, M)`` and gradients ``(P, M, m)``; return float arrays."""
    phi = np.asarray(phi, dtype=float)
    dphi = np.asarray(dphi, dtype=float)
    if phi.ndim != 2 or phi.shape[0] != P:
        raise ValueError(f"{name} values have shape {phi.shape}, expected ({P}, M)")
    if dphi.shape != phi.shape + (m,):
        raise ValueError(f"{name} gradients have shape {dphi.shape}, expected {phi.shape + (m,)}")
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(dphi))):
        raise ValueError(f"{name} has non-finite values")
    return phi, dphi


@dataclass(frozen=True)
class LPVProblem:
    """A gridded LPV synthesis problem, Eqs. (3.30), (3.32) and (3.43).

    Attributes
    ----------
    names : tuple of str
        The m scheduling-parameter names.
    grid : ndarray, shape (G, m)
        Points at which the LMIs are imposed.
    rate_bounds : ndarray, shape (m, 2)
        ``[lower, upper]`` of each ρ̇_i, the set F_P^v of Eq. (3.30).  Infinite bounds are
        allowed only for parameters no basis function depends on.
    plant : callable
        ``(P, m) -> dict`` of plant stacks (see the module docstring and :func:`check_plant`).
    basis : callable
        ``(P, m) -> (φ (P, M), ∂φ/∂ρ (P, M, m))`` for X(ρ) of Eq. (3.32).
    basis_y : callable, optional
        The same for Y(ρ) of Eq. (3.43); defaults to ``basis``.
    """

    names: tuple[str, ...]
    grid: np.ndarray
    rate_bounds: np.ndarray
    plant: PlantFn
    basis: BasisFn
    basis_y: BasisFn | None = field(default=None)

    def __post_init__(self):
        names = tuple(str(s) for s in self.names)
        m = len(names)
        grid = np.array(self.grid, dtype=float, copy=True)
        if grid.ndim == 1 and m == 1:
            grid = grid[:, None]
        if grid.ndim != 2 or grid.shape[1] != m or grid.shape[0] < 1:
            raise ValueError(f"grid has shape {grid.shape}, expected (G, {m})")
        if not np.all(np.isfinite(grid)):
            raise ValueError("grid has non-finite points")
        rates = np.array(self.rate_bounds, dtype=float, copy=True)
        if rates.size != 2 * m:
            raise ValueError(f"rate_bounds has shape {rates.shape}, expected ({m}, 2)")
        rates = rates.reshape(m, 2)
        if np.any(np.isnan(rates)) or np.any(rates[:, 0] > rates[:, 1]):
            raise ValueError("rate_bounds rows must be [lower, upper] with lower <= upper")
        grid.setflags(write=False)
        rates.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "rate_bounds", rates)

    @property
    def m(self) -> int:
        return len(self.names)

    def plant_at(self, points: np.ndarray, output_feedback: bool) -> dict[str, np.ndarray]:
        """Plant stacks at ``points`` (P, m), validated by :func:`check_plant`."""
        points = np.atleast_2d(np.asarray(points, float))
        return check_plant(self.plant(points), points.shape[0], output_feedback)

    def basis_at(self, points: np.ndarray, which: str = "x") -> tuple[np.ndarray, np.ndarray]:
        """(φ, ∂φ/∂ρ) of X's basis (``which='x'``) or Y's (``'y'``) at ``points``."""
        points = np.atleast_2d(np.asarray(points, float))
        fn = self.basis if which == "x" or self.basis_y is None else self.basis_y
        return check_basis(*fn(points), points.shape[0], self.m, f"basis_{which}")


def active_parameters(dphi: np.ndarray) -> np.ndarray:
    """Parameters some basis function depends on somewhere: ``dphi`` (P, M, m) -> (m,) bool."""
    return np.any(dphi != 0, axis=(0, 1))


def rate_vertices(rate_bounds: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The 2^k vertices of the rate box over the ``active`` parameters, Eq. (3.31).

    Inactive parameters (no basis function depends on them) get rate 0: their rate never
    enters an LMI, so enumerating their bounds would only repeat constraints.
    """
    rate_bounds = np.asarray(rate_bounds, float)
    active = np.asarray(active, bool)
    if not np.all(np.isfinite(rate_bounds[active])):
        bad = np.flatnonzero(active & ~np.all(np.isfinite(rate_bounds), axis=1))
        raise ValueError(f"parameters {bad.tolist()} have infinite rate bounds but the basis "
                         f"depends on them: give finite bounds or a basis independent of them")
    idx = np.flatnonzero(active)
    verts = np.zeros((2 ** idx.size, rate_bounds.shape[0]))
    for r, corner in enumerate(itertools.product((0, 1), repeat=idx.size)):
        verts[r, idx] = rate_bounds[idx, list(corner)]
    return verts


def tensor_grid(ranges, points) -> np.ndarray:
    """Tensor-product grid over a box; the first parameter varies slowest.

    Parameters
    ----------
    ranges : array_like, shape (m, 2)
        ``[lower, upper]`` per parameter.
    points : int or sequence of int
        Points per dimension (L in Sect. 3.4.1), one for all or one per parameter.

    Returns
    -------
    ndarray, shape (prod(points), m)
    """
    ranges = np.atleast_2d(np.asarray(ranges, float))
    if ranges.ndim != 2 or ranges.shape[1] != 2:
        raise ValueError(f"ranges has shape {ranges.shape}, expected (m, 2)")
    m = ranges.shape[0]
    counts = np.broadcast_to(np.asarray(points, int), (m,))
    if np.any(counts < 1):
        raise ValueError(f"points per dimension must be >= 1, got {counts.tolist()}")
    axes = [np.linspace(lo, hi, c) if c > 1 else np.array([0.5 * (lo + hi)])
            for (lo, hi), c in zip(ranges, counts)]
    return _product(axes)


def _product(axes: list[np.ndarray]) -> np.ndarray:
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.reshape(-1) for g in mesh], axis=1)


def grid_axes(grid: np.ndarray) -> list[np.ndarray]:
    """The sorted axes of a tensor grid; ValueError if ``grid`` is not a full tensor product."""
    grid = np.asarray(grid, float)
    axes = [np.unique(grid[:, j]) for j in range(grid.shape[1])]
    if int(np.prod([a.size for a in axes])) != grid.shape[0]:
        raise ValueError("grid is not a full tensor-product grid; pass the check grid explicitly")
    return axes


def refined_grid(grid: np.ndarray, factor: int = 2) -> np.ndarray:
    """A tensor grid ``factor`` times finer than ``grid`` that contains its points and midpoints.

    Each interval of each axis is split into ``factor`` equal parts (``factor >= 2``); for odd
    factors the midpoints are added as well, so the certificate always probes the points
    farthest from where the LMIs were imposed.
    """
    if factor < 2:
        raise ValueError(f"factor must be >= 2, got {factor}")
    fine = []
    for axis in grid_axes(grid):
        if axis.size == 1:
            fine.append(axis)
            continue
        steps = np.arange(factor) / factor
        inner = (axis[:-1, None] + np.diff(axis)[:, None] * steps).reshape(-1)
        mids = 0.5 * (axis[:-1] + axis[1:])
        fine.append(np.unique(np.concatenate([inner, mids, axis[-1:]])))
    return _product(fine)


# ----------------------------------------------------------------------------- results
# Produced by synth.solvers.lpv_sf (state feedback) and synth.solvers.lpv_of (output
# feedback); certified by synth.verify.lpv.

@dataclass(frozen=True)
class LPVCertificate:
    """Solver-independent re-check of a design on a refined grid × all rate vertices.

    Attributes
    ----------
    passed : bool
        Every closed-loop bounded-real LMI is negative definite at ``gamma`` and every
        Lyapunov matrix is positive definite at every checked point.
    gamma : float
        The level the LMIs were checked at (the design's γ).
    gamma_certified : float
        Smallest γ for which the checked LMIs hold with the design's matrices (inf if the
        γ-independent part fails somewhere).
    max_lmi_eig : float
        Largest eigenvalue of any checked LMI at ``gamma`` (negative when passed).
    worst_point, worst_rate : ndarray, shape (m,)
        Where ``max_lmi_eig`` occurs.
    min_X_eig : float
        Smallest eigenvalue of the Lyapunov matrix (X(ρ), or X_cl(ρ) for output feedback).
    max_gain_norm : float
        Largest spectral norm of the gain F(ρ) (output feedback: of [[A_K, B_K], [C_K, D_K]]).
    max_cond_X : float
        Largest condition number of the Lyapunov matrix.
    max_pole_real : float
        Largest real part of the frozen-ρ closed-loop poles (ρ̇ = 0).
    grid_points_checked, rate_vertices_checked : int
    """

    passed: bool
    gamma: float
    gamma_certified: float
    max_lmi_eig: float
    worst_point: np.ndarray
    worst_rate: np.ndarray
    min_X_eig: float
    max_gain_norm: float
    max_cond_X: float
    max_pole_real: float
    grid_points_checked: int
    rate_vertices_checked: int


@dataclass(frozen=True)
class SolveStats:
    """Where the time went, and what the solver said (recorded, never trusted)."""

    assembly_s: float
    compile_s: float
    solve_s: float
    certify_s: float
    status: tuple[str, ...]
    n_lmis: int
    n_vars: int


@dataclass(frozen=True)
class LPVStateFeedback:
    """A gridded LPV state-feedback design, u = F(ρ) x.

    ``X`` holds the coefficients X_i of Eq. (3.32) in the plant's own coordinates;
    ``state_scaling`` is the diagonal T (x = T x̃) the LMIs were solved in, kept so the gain
    is evaluated in the well-conditioned coordinates (``synth.solvers.lpv_sf.gain_at``).
    ``gamma`` is the design level (after back-off), ``gamma_opt`` the grid infimum of
    stage 1.
    """

    problem: LPVProblem
    X: np.ndarray
    gamma: float
    gamma_opt: float
    backoff: float
    state_scaling: np.ndarray
    certificate: LPVCertificate | None
    stats: SolveStats


@dataclass(frozen=True)
class LPVOutputFeedback:
    """A gridded LPV output-feedback design.

    ``X`` and ``Y`` are the coefficients of Eq. (3.43) in plant coordinates.  The controller
    is rebuilt in balanced coordinates: x = T x̃ (``state_scaling``), u = S_u ũ
    (``input_scaling``), ỹ = S_y y (``output_scaling``); ``hat`` holds the constant
    Â_K, B̂_K, Ĉ_K, D_K of the book's variant (in those coordinates) or ``None``.
    """

    problem: LPVProblem
    X: np.ndarray
    Y: np.ndarray
    gamma: float
    gamma_opt: float
    backoff: float
    state_scaling: np.ndarray
    input_scaling: np.ndarray
    output_scaling: np.ndarray
    hat: ControllerHat | None
    certificate: LPVCertificate | None
    stats: SolveStats
