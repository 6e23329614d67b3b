"""Kinds ``mjls_h2``, ``mjls_hinf``, ``mjls_mixed``: Markov-jump state feedback, Sect. 6.4.

The explicit problem form (``docs/specs.md``): a ``model:`` of N Markov states
(:func:`synth.problems.markov.read_model`).  ``mjls_h2`` solves the coupled Riccati
equations of Sect. 6.4.1 and ``mjls_hinf`` the game equations of conditions 1–3 of
Sect. 6.4.2 with a γ search (:mod:`synth.solvers.mjls`); ``mjls_mixed`` the LMIs of
Sect. 6.4.3 over a polytope of transition matrices (:mod:`synth.solvers.mjls_lmi`).  Every
certificate recomputes, from the stored problem and gains, the residual of every coupled
equation and the mean-square stability of the closed loop; ``synth verify`` runs it on the
artifact.  The runtime law is :class:`runtime.laws.markov.MarkovStateFeedback`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.layouts import LAYOUTS
from synth.errors import GammaRangeError, NotStabilizableError
from synth.problems.markov import MarkovModel, read_model
from synth.problems.markov_robot import robot_simulation, store_robot_markov
from synth.scenario_spec import SimulationPlan
from synth.solvers import mjls as core
from synth.solvers.lmi_core import SOLVERS
from synth.solvers.mjls_lmi import MixedDesign, mixed_check, mixed_h2_hinf
from synth.spec import Section, Spec
from synth.verify import Certificate

#: Relative residual of the coupled equations a certificate accepts.
RESIDUAL_LIMIT = 1e-9


@dataclass(frozen=True)
class MJLSProblem:
    """A Markov-jump design: the model, the run's options and the period ``dt`` (s).

    ``tol``/``max_iter`` are the Riccati iteration's stopping rule (``mjls_h2``,
    ``mjls_hinf``); ``gamma_range`` (min, max, rtol) the γ search of ``mjls_hinf`` and
    ``riccati_method`` how it solves the game equations (``synthesis.riccati_method``, one of
    :data:`synth.solvers.mjls.METHODS`); ``gamma``, ``margin``, ``solver`` the LMI problem of
    ``mjls_mixed``.
    """

    kind: str
    model: MarkovModel
    dt: float
    tol: float = core.TOL
    max_iter: int = core.MAX_ITER
    gamma_range: tuple[float, float, float] | None = None
    gamma: float | None = None
    margin: float | None = None
    solver: str | None = None
    riccati_method: str = "recursive"

    @property
    def simulation(self) -> SimulationPlan | None:
        """The simulation cases of the robot form of the model (None for an explicit one)."""
        return None if self.model.robot is None else self.model.robot.simulation


@dataclass(frozen=True)
class MJLSSolution:
    """The gains F (N, m, n), X (N, n, n) and what each kind adds: the iterations taken, the
    γ (H∞: of conditions 1–3; mixed: the level imposed), the worst-case disturbance gain
    K_w (H∞), the γ search's record (H∞), the mixed design's LMI variables."""

    F: np.ndarray
    X: np.ndarray
    iterations: int = 0
    gamma: float | None = None
    K_w: np.ndarray | None = None
    mixed: MixedDesign | None = None
    search: "SearchRecord | None" = None


@dataclass(frozen=True)
class SearchRecord:
    """What the γ search of ``mjls_hinf`` did: every γ tried in order, whether conditions
    1–3 held there, the steps its iteration took (:attr:`GammaSearch.iterations`), and the
    iteration that ran (:attr:`synth.solvers.mjls.CoupledRiccati.method`:
    ``recursive/direct``, ``recursive/iterative`` or ``value``)."""

    gammas: np.ndarray
    feasible: np.ndarray
    iterations: np.ndarray
    method: str

    @classmethod
    def of(cls, found: core.GammaSearch) -> "SearchRecord":
        return cls(np.array([g for g, _ in found.tried], float),
                   np.array([ok for _, ok in found.tried], bool),
                   np.array(found.iterations, np.int64), found.solution.method)


# ---------------------------------------------------------------------------- spec

def _read_common(spec: Spec, *, disturbance: bool, polytope: bool = False):
    root = spec.root
    kind = root.string("kind")
    root.string("name")
    root.raw("description", "")
    model = read_model(root.section("model"), disturbance=disturbance, polytope=polytope)
    dt = root.number("dt", 1.0, min=0.0, strict_min=True, unit="s")
    if model.robot is not None:
        model = dataclasses.replace(model, robot=dataclasses.replace(
            model.robot, simulation=robot_simulation(root, model.robot, dt)))
    return root, kind, model, dt


def _read_iteration(root: Section) -> dict:
    """``iteration: {tol, max_iter}`` of the Riccati value iteration."""
    it = root.section("iteration", optional=True)
    tol = it.number("tol", core.TOL, min=1e-16, max=1e-6)
    max_iter = it.integer("max_iter", core.MAX_ITER, min=1, max=10_000_000)
    it.finish()
    return {"tol": tol, "max_iter": max_iter}


def read_mjls_h2(spec: Spec) -> MJLSProblem:
    """Spec schema of ``mjls_h2``: ``model`` (A, B, Q, R, L, P), ``dt``, ``iteration``."""
    root, kind, model, dt = _read_common(spec, disturbance=False)
    options = _read_iteration(root)
    root.finish()
    return MJLSProblem(kind, model, dt, **options)


def _read_gamma_range(root: Section) -> tuple[float, float, float]:
    """``gamma: {min, max, rtol}`` (defaults 0, 1e4, 1e-3), or one number: that γ only."""
    if root.has("gamma") and not isinstance(root.raw("gamma"), dict):
        g = root.number("gamma", min=0.0, strict_min=True)
        return g, g, 1.0
    g = root.section("gamma", optional=True)
    gmin = g.number("min", 0.0, min=0.0)
    gmax = g.number("max", 1.0e4, min=0.0, strict_min=True)
    rtol = g.number("rtol", 1.0e-3, min=1e-9, max=1.0)
    if gmax <= gmin:
        raise g.error(f"max ({gmax:g}) must exceed min ({gmin:g})", "max")
    g.finish()
    return gmin, gmax, rtol


def read_mjls_hinf(spec: Spec) -> MJLSProblem:
    """Spec schema of ``mjls_hinf``: ``model`` with W, ``gamma``, ``dt``, ``iteration``,
    ``synthesis: {riccati_method}`` (``recursive``, the default, or ``value``)."""
    root, kind, model, dt = _read_common(spec, disturbance=True)
    gamma_range = _read_gamma_range(root)
    options = _read_iteration(root)
    syn = root.section("synthesis", optional=True)
    method = syn.string("riccati_method", "recursive", choices=core.METHODS)
    syn.finish()
    root.finish()
    return MJLSProblem(kind, model, dt, gamma_range=gamma_range, riccati_method=method,
                       **options)


def read_mjls_mixed(spec: Spec) -> MJLSProblem:
    """Spec schema of ``mjls_mixed``: ``model`` with W and P or P_vertices, ``gamma``,
    ``synthesis: {margin, solver}``, ``dt``."""
    root, kind, model, dt = _read_common(spec, disturbance=True, polytope=True)
    gamma = root.number("gamma", min=0.0, strict_min=True)
    syn = root.section("synthesis", optional=True)
    margin = syn.number("margin", 1e-7, min=1e-12, max=1e-2)
    solver = syn.string("solver", "auto", choices=SOLVERS)
    syn.finish()
    root.finish()
    return MJLSProblem(kind, model, dt, gamma=gamma, margin=margin, solver=solver)


# ---------------------------------------------------------------------------- solve

def solve_mjls_h2(problem: MJLSProblem) -> MJLSSolution:
    """The coupled Riccati equations of Sect. 6.4.1 by :func:`synth.solvers.mjls.h2_riccati`."""
    m = problem.model
    sol = core.h2_riccati(m.A, m.B, m.Q, m.R, m.P, m.L, tol=problem.tol,
                          max_iter=problem.max_iter)
    if not sol.converged:
        raise NotStabilizableError(
            f"mjls_h2: the coupled Riccati iteration did not reach the relative residual "
            f"{problem.tol:g} in {sol.iterations} steps (last {sol.residual:.3g}): no "
            "mean-square-stabilizing solution; check that every unstable mode can be "
            "controlled (B_i) or is left often enough (P), or raise iteration.max_iter")
    radius = core.ms_spectral_radius(m.A + m.B @ sol.F, m.P).value
    if not radius < 1:
        raise NotStabilizableError(
            f"mjls_h2: the coupled Riccati solution is not mean-square stabilizing (r_σ of the "
            f"closed loop {radius:.6g} >= 1): the model is not stochastically detectable "
            "through Q; penalize every unstable mode's states")
    return MJLSSolution(sol.F, sol.X, sol.iterations)


def solve_mjls_hinf(problem: MJLSProblem) -> MJLSSolution:
    """The smallest γ in the range with conditions 1–3 of Sect. 6.4.2
    (:func:`synth.solvers.mjls.hinf_design`)."""
    m = problem.model
    gmin, gmax, rtol = problem.gamma_range
    found = core.hinf_design(m.A, m.B, m.W, m.Q, m.R, m.P, m.L, gmin=gmin, gmax=gmax,
                             rtol=rtol, tol=problem.tol, max_iter=problem.max_iter,
                             method=problem.riccati_method)
    if found is None:
        raise GammaRangeError(
            f"mjls_hinf: conditions 1-3 of Sect. 6.4.2 fail at gamma = {gmax:g} (no "
            f"mean-square-stabilizing solution with ||z||/||w|| < gamma): raise gamma.max, "
            "or check the stabilizability of the modes")
    s = found.solution
    return MJLSSolution(s.F, s.X, s.iterations, found.gamma, s.K_w,
                        search=SearchRecord.of(found))


def solve_mjls_mixed(problem: MJLSProblem) -> MJLSSolution:
    """The LMIs of Sect. 6.4.3 (:func:`synth.solvers.mjls_lmi.mixed_h2_hinf`)."""
    d = mixed_h2_hinf(problem.model, problem.gamma, margin=problem.margin,
                      solver=problem.solver)
    return MJLSSolution(d.F, d.X, 0, problem.gamma, None, d)


# ---------------------------------------------------------------------------- certify

def _radius_check(cert: Certificate, name: str, A: np.ndarray, P: np.ndarray) -> None:
    r = core.ms_spectral_radius(A, P)
    cert.figures[name] = r.value
    cert.checks[f"{name}_below_1"] = bool(r.value < 1)


def certify_mjls_h2(problem: MJLSProblem, solution: MJLSSolution) -> Certificate:
    """Residual of every coupled Riccati equation (6.4.1) at X, F equal to the gain formula
    at X, X_i ⪰ 0, and r_σ of the closed loop A_i + B_iF_i below 1 (mean-square stable)."""
    m, cert = problem.model, Certificate()
    Xn, F = core.h2_update(m.A, m.B, m.Q, m.R, m.L, m.P, solution.X)
    scale = max(1.0, float(np.max(np.abs(solution.X))))
    per_mode = np.max(np.abs(Xn - solution.X), axis=(1, 2)) / scale
    cert.arrays["riccati_residual_per_mode"] = per_mode
    cert.figures["riccati_residual"] = float(np.max(per_mode))
    cert.checks["riccati_residual_small"] = bool(np.max(per_mode) <= RESIDUAL_LIMIT)
    _gain_check(cert, F, solution.F)
    cert.figures["min_eig_X"] = float(np.min(np.linalg.eigvalsh(solution.X)))
    cert.checks["X_positive_semidefinite"] = bool(cert.figures["min_eig_X"] >= -RESIDUAL_LIMIT * scale)
    _radius_check(cert, "ms_spectral_radius", m.A + m.B @ solution.F, m.P)
    cert.figures["cost_trace"] = float(np.trace(solution.X, axis1=1, axis2=2).sum())
    return cert


def _gain_check(cert: Certificate, F_formula: np.ndarray, F: np.ndarray) -> None:
    gap = float(np.max(np.abs(F_formula - F))) / max(1.0, float(np.max(np.abs(F))))
    cert.figures["gain_mismatch"] = gap
    cert.checks["gain_matches_formula"] = bool(gap <= RESIDUAL_LIMIT)


def certify_mjls_hinf(problem: MJLSProblem, solution: MJLSSolution) -> Certificate:
    """Conditions 1–3 of Sect. 6.4.2 at the stored X (condition 1's smallest eigenvalue,
    the residual of the game equations, r_σ(ℒ) for the worst-case loop), the gains equal
    to their formulas at X, mean-square stability of A_i + B_iF_i, and the γ check: with F
    fixed, X solves the closed loop's coupled bounded-real equations
    X_i = Ã_iᵀE_iÃ_i + C̃_iᵀC̃_i + Ã_iᵀE_iW_i(γ²I − W_iᵀE_iW_i)⁻¹W_iᵀE_iÃ_i (Ã = A + BF,
    C̃ᵀC̃ = Q + LF + FᵀLᵀ + FᵀRF) with γ²I − WᵀE_iW > 0: the closed loop's ‖z‖/‖w‖ < γ."""
    m, cert, g = problem.model, Certificate(), solution.gamma
    cond = core.hinf_conditions(m.A, m.B, m.W, m.Q, m.R, m.L, m.P, g, solution.X,
                                solution.F, solution.K_w)
    cert.figures["condition1_min_eig"] = cond.condition1
    cert.checks["condition1_positive"] = bool(cond.condition1 > 0)
    cert.figures["riccati_residual"] = cond.residual
    cert.checks["riccati_residual_small"] = bool(cond.residual <= RESIDUAL_LIMIT)
    cert.figures["condition3_spectral_radius"] = cond.radius_worst_case
    cert.checks["condition3_below_1"] = bool(cond.radius_worst_case < 1)
    cert.figures["ms_spectral_radius"] = cond.radius_closed_loop
    cert.checks["ms_spectral_radius_below_1"] = bool(cond.radius_closed_loop < 1)
    up = core.hinf_update(m.A, m.B, m.W, m.Q, m.R, m.L, m.P, g, solution.X)
    _gain_check(cert, np.concatenate([up.F, up.K_w], axis=1),
                np.concatenate([solution.F, solution.K_w], axis=1))
    brl = bounded_real_residual(m, g, solution.X, solution.F)
    cert.figures["closed_loop_brl_residual"] = brl
    cert.checks["gamma_bound_holds"] = bool(brl <= RESIDUAL_LIMIT and cond.condition1 > 0)
    cert.figures["gamma"] = g
    return cert


def bounded_real_residual(model: MarkovModel, gamma: float, X: np.ndarray, F: np.ndarray) -> float:
    """Relative residual of the closed loop's coupled bounded-real equations at X (see
    :func:`certify_mjls_hinf`)."""
    m = model
    Acl = m.A + m.B @ F
    Ft = np.swapaxes(F, -1, -2)
    CC = m.Q + m.L @ F + Ft @ np.swapaxes(m.L, -1, -2) + Ft @ m.R @ F
    E = core.expectation(m.P, X)
    Wt = np.swapaxes(m.W, -1, -2)
    V = Wt @ E @ Acl
    worst = np.swapaxes(V, -1, -2) @ np.linalg.solve(gamma ** 2 * np.eye(m.W.shape[2]) - Wt @ E @ m.W, V)
    rhs = np.swapaxes(Acl, -1, -2) @ E @ Acl + CC + worst
    return float(np.max(np.abs(rhs - X))) / max(1.0, float(np.max(np.abs(X))))


def certify_mjls_mixed(problem: MJLSProblem, solution: MJLSSolution) -> Certificate:
    """The LMIs of Sect. 6.4.3 re-evaluated at the stored variables on every polytope
    vertex (:func:`synth.solvers.mjls_lmi.mixed_check`), F_i = Y_iQ_i⁻¹, and mean-square
    stability of A_i + B_iF_i at every vertex."""
    m, cert = problem.model, Certificate()
    check = mixed_check(m, problem.gamma, solution.mixed)
    cert.figures.update(check.figures)
    cert.checks.update(check.checks)
    radii = [core.ms_spectral_radius(m.A + m.B @ solution.F, P).value for P in m.P_vertices]
    cert.arrays["ms_spectral_radius_per_vertex"] = np.array(radii)
    cert.figures["ms_spectral_radius"] = float(max(radii))
    cert.checks["ms_spectral_radius_below_1"] = bool(max(radii) < 1)
    return cert


# ---------------------------------------------------------------------------- store / load

def _store_common(problem: MJLSProblem, solution: MJLSSolution, root: Group) -> None:
    m = problem.model
    prob = root.group("problem")
    prob.items.update({"A": m.A, "B": m.B, "Q": m.Q, "R": m.R, "L": m.L, "states": m.states})
    if m.W is not None:
        prob.items["W"] = m.W
    sol = root.group("solution")
    sol.items.update({"F": solution.F, "X": solution.X})
    sol.attrs["dt"] = problem.dt
    if m.robot is not None:
        store_robot_markov(m.robot, root)


def _store_iteration(problem: MJLSProblem, solution: MJLSSolution, root: Group) -> None:
    root.group("problem").items["P"] = problem.model.P
    root.group("problem").attrs.update({"tol": problem.tol, "max_iter": problem.max_iter})
    root.group("solution").attrs["iterations"] = solution.iterations


def store_mjls_h2(problem: MJLSProblem, solution: MJLSSolution, root: Group) -> None:
    """/problem/{A,B,Q,R,L,P,states}, /solution/{F,X} (``docs/artifact-format.md``)."""
    _store_common(problem, solution, root)
    _store_iteration(problem, solution, root)


def store_mjls_hinf(problem: MJLSProblem, solution: MJLSSolution, root: Group) -> None:
    """What ``mjls_h2`` stores, W, the γ search, γ and the worst-case disturbance gain."""
    _store_common(problem, solution, root)
    _store_iteration(problem, solution, root)
    root.group("problem").attrs.update(zip(("gamma_min", "gamma_max", "gamma_rtol"),
                                           problem.gamma_range))
    root.group("solution").attrs["gamma"] = solution.gamma
    root.group("solution").items["K_w"] = solution.K_w
    root.group("problem").attrs["riccati_method"] = problem.riccati_method
    r = solution.search
    record = root.group("solution").group("gamma_search")
    record.items.update({"gamma": r.gammas, "feasible": r.feasible, "iterations": r.iterations})
    record.attrs["method"] = r.method


def store_mjls_mixed(problem: MJLSProblem, solution: MJLSSolution, root: Group) -> None:
    """The model with W and /problem/P_vertices, the LMI variables and ζ."""
    _store_common(problem, solution, root)
    d = solution.mixed
    prob = root.group("problem")
    prob.items["P_vertices"] = problem.model.P_vertices
    prob.attrs.update({"gamma": problem.gamma, "margin": problem.margin, "solver": problem.solver})
    sol = root.group("solution")
    sol.attrs.update({"gamma": problem.gamma, "zeta": d.zeta})
    sol.items.update({"S": d.S, "Y": d.Y, "solver_status": d.status})


def _load_model(artifact: Artifact, kind: str, disturbance: bool, polytope: bool) -> MarkovModel:
    layout = LAYOUTS[kind]
    layout.check(artifact.root)
    a = lambda path: layout.array(artifact, path)  # noqa: E731
    P_vertices = a("problem/P_vertices") if polytope else a("problem/P")[None]
    return MarkovModel(a("problem/A"), a("problem/B"), a("problem/Q"), a("problem/R"),
                       a("problem/L"), a("problem/W") if disturbance else None, P_vertices,
                       tuple(layout.strings(artifact, "problem/states")))


def load_mjls_h2(artifact: Artifact) -> tuple[MJLSProblem, MJLSSolution]:
    """Problem and solution back from an ``mjls_h2`` artifact, for ``synth verify``."""
    layout = LAYOUTS["mjls_h2"]
    model = _load_model(artifact, "mjls_h2", False, False)
    at = lambda path, name: layout.attr(artifact, path, name)  # noqa: E731
    problem = MJLSProblem("mjls_h2", model, at("solution", "dt"), at("problem", "tol"),
                          at("problem", "max_iter"))
    return problem, MJLSSolution(layout.array(artifact, "solution/F"),
                                 layout.array(artifact, "solution/X"),
                                 at("solution", "iterations"))


def load_mjls_hinf(artifact: Artifact) -> tuple[MJLSProblem, MJLSSolution]:
    """Problem and solution back from an ``mjls_hinf`` artifact, for ``synth verify``."""
    layout = LAYOUTS["mjls_hinf"]
    model = _load_model(artifact, "mjls_hinf", True, False)
    at = lambda path, name: layout.attr(artifact, path, name)  # noqa: E731
    gamma_range = tuple(at("problem", k) for k in ("gamma_min", "gamma_max", "gamma_rtol"))
    search, method = None, "recursive"
    if artifact.root.has("solution/gamma_search"):         # stored since issue 10
        a = lambda path: layout.array(artifact, path)  # noqa: E731
        method = at("problem", "riccati_method")
        search = SearchRecord(a("solution/gamma_search/gamma"), a("solution/gamma_search/feasible"),
                              a("solution/gamma_search/iterations"),
                              at("solution/gamma_search", "method"))
    problem = MJLSProblem("mjls_hinf", model, at("solution", "dt"), at("problem", "tol"),
                          at("problem", "max_iter"), gamma_range, riccati_method=method)
    return problem, MJLSSolution(layout.array(artifact, "solution/F"),
                                 layout.array(artifact, "solution/X"),
                                 at("solution", "iterations"), at("solution", "gamma"),
                                 layout.array(artifact, "solution/K_w"), search=search)


def load_mjls_mixed(artifact: Artifact) -> tuple[MJLSProblem, MJLSSolution]:
    """Problem and solution back from an ``mjls_mixed`` artifact, for ``synth verify``."""
    layout = LAYOUTS["mjls_mixed"]
    model = _load_model(artifact, "mjls_mixed", True, True)
    at = lambda path, name: layout.attr(artifact, path, name)  # noqa: E731
    problem = MJLSProblem("mjls_mixed", model, at("solution", "dt"), gamma=at("problem", "gamma"),
                          margin=at("problem", "margin"), solver=at("problem", "solver"))
    a = lambda path: layout.array(artifact, path)  # noqa: E731
    design = MixedDesign(a("solution/F"), a("solution/X"), a("solution/S"), a("solution/Y"),
                         at("solution", "zeta"), tuple(layout.strings(artifact, "solution/solver_status")))
    return problem, MJLSSolution(design.F, design.X, 0, problem.gamma, None, design)


# ---------------------------------------------------------------------------- describe

def summary_mjls_h2(problem: MJLSProblem, solution: MJLSSolution, cert: Certificate) -> str:
    """One line: modes, iterations, residual and r_σ of the closed loop."""
    return (f"{problem.model.N} Markov states, coupled Riccati in {solution.iterations} "
            f"iterations, residual {cert.figures['riccati_residual']:.1e}, closed-loop "
            f"r_sigma {cert.figures['ms_spectral_radius']:.4f}")


def summary_mjls_hinf(problem: MJLSProblem, solution: MJLSSolution, cert: Certificate) -> str:
    """One line: γ, residual and the spectral radii of condition 3 and the closed loop."""
    return (f"gamma = {solution.gamma:.6g} ({problem.model.N} Markov states, "
            f"{solution.search.method if solution.search else problem.riccati_method}), residual "
            f"{cert.figures['riccati_residual']:.1e}, r_sigma(L) "
            f"{cert.figures['condition3_spectral_radius']:.4f}, closed-loop r_sigma "
            f"{cert.figures['ms_spectral_radius']:.4f}")


def summary_mjls_mixed(problem: MJLSProblem, solution: MJLSSolution, cert: Certificate) -> str:
    """One line: γ imposed, the H2 bound ζ and the worst r_σ over the polytope."""
    return (f"gamma = {problem.gamma:.6g}, H2 bound zeta = {solution.mixed.zeta:.6g} over "
            f"{problem.model.P_vertices.shape[0]} transition matrices, closed-loop r_sigma "
            f"{cert.figures['ms_spectral_radius']:.4f}")
