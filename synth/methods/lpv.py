"""Kinds ``lpv_sf`` and ``lpv_of``: gridded LPV H∞ synthesis by LMIs, Sect. 3.4.

Two problem forms (``docs/specs.md``):

- explicit: ``scheduling`` parameters and a ``plant`` whose matrix entries are numbers or
  expression strings of the parameter names (Eq. 3.29 for ``lpv_sf``, Eq. 3.34 for
  ``lpv_of``);
- robot: ``robot`` and ``quasi_lpv`` (design configuration), with ρ chosen among the error
  states of Eq. (3.3) (``synth.problems.quasi_lpv``); these specs may be simulated.

Basis functions φ_i (and ψ_i for Y) are expression strings; their gradients are derived
symbolically and stored as strings.  The designs are
:func:`synth.solvers.lpv_sf.lpv_state_feedback` and
:func:`synth.solvers.lpv_of.lpv_output_feedback`; the certificate (:mod:`synth.verify.lpv`)
re-checks the closed loop on a refined grid; the runtime law is ``runtime.laws.lpv``.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.errors import ArtifactError, ExpressionError
from runtime.laws.lpv import StoredLPV, stored_lpv_of, stored_lpv_sf
from runtime.layouts import LAYOUTS, LPV_STACKS
from runtime.lpv_formulas import state_feedback_form
from runtime.lpv_plant import ExpressionBasis, ExpressionPlant, QuasiLPVPlant
from runtime.stored import robot_to_group
from synth.lpv import (LPVCertificate, LPVOutputFeedback, LPVProblem, LPVStateFeedback,
                       SolveStats, grid_axes, rate_vertices, refined_grid)
from synth.problems.quasi_lpv import quasi_lpv_problem
from synth.robot_spec import read_robot
from synth.scenario_spec import SimulationPlan, read_controller_period, read_simulation
from synth.solvers.lmi_core import SOLVERS
from synth.solvers.lpv_of import RECONSTRUCTION_SLACK, lpv_output_feedback
from synth.solvers.lpv_sf import lpv_state_feedback
from synth.spec import Section, Spec
from synth.verify import Certificate
from synth.verify.frozen_bound import frozen_gamma_bound
from synth.verify.lpv import certify_output_feedback, certify_state_feedback

UNITS = {"deg": np.pi / 180.0, "rad": 1.0, "none": 1.0}
#: Plant matrices that may be left out of an explicit spec (zero of the implied size).
OPTIONAL_ZERO = ("C2", "D11")


# ---------------------------------------------------------------------------- problem

@dataclass(frozen=True)
class SynthesisOptions:
    """``synthesis:`` of the spec.

    Attributes
    ----------
    backoff : float
        γ_design / γ_opt of the conditioning stage (LPVTools' default 1.15).
    margin : float
        Strictness margin of the LMIs, relative to their scale (see ``solve_two_stage``).
    constant_hat : bool
        ``lpv_of`` only: constant Â_K, B̂_K, Ĉ_K, D_K, the book's variant (Sect. 3.5.3).
    reconstruction_slack : float
        ``lpv_of`` only: the controller is rebuilt at (1 + slack) × the LMIs' level
        (``synth.solvers.lpv_of``), margin for the LMIs between grid points.
    check_factor : int
        The certificate's grid is this many times finer than the solve grid.
    solver : str
        "auto" (structured interior-point method, Clarabel if it does not converge) or
        "clarabel" (``synth.solvers.lmi_core.SOLVERS``).
    """

    backoff: float
    margin: float
    constant_hat: bool
    reconstruction_slack: float
    check_factor: int
    solver: str


@dataclass(frozen=True)
class LPVDesignProblem:
    """An LPV spec read: the gridded problem, the plant model it evaluates, the options.

    ``model`` is the book-form plant (:class:`QuasiLPVPlant` or :class:`ExpressionPlant`)
    whose per-point stacks and description are stored in the artifact.
    """

    kind: str
    lpv: LPVProblem
    model: QuasiLPVPlant | ExpressionPlant
    options: SynthesisOptions
    dt: float
    simulation: SimulationPlan | None


@dataclass(frozen=True)
class ScheduledParameter:
    """One ``scheduling`` entry, converted to radians where ``unit: deg``."""

    name: str
    axis: np.ndarray
    rate: np.ndarray


def _read_parameter(section: Section, default_unit: str) -> ScheduledParameter:
    name = section.string("name")
    unit = section.string("unit", default_unit, choices=tuple(UNITS))
    scale = UNITS[unit]
    rate_unit = "units/s" if unit == "none" else f"{unit}/s"
    if section.has("grid") == section.has("points"):
        raise section.error("give either points (with range) or an explicit grid list",
                            None, "'points' and 'range', or 'grid'")
    if section.has("grid"):
        axis = np.unique(section.vector("grid", unit=unit))
        if section.has("range"):
            raise section.error("range is implied by an explicit grid", "range")
    else:
        lo, hi = section.vector("range", 2, unit=unit)
        if not lo <= hi:
            raise section.error("range must be [lower, upper] with lower <= upper", "range")
        count = section.integer("points", min=1, max=1000)
        axis = np.linspace(lo, hi, count) if count > 1 else np.array([0.5 * (lo + hi)])
    raw = section.raw("rate")
    rate = section.vector("rate", 2, unit=rate_unit) if isinstance(raw, list) else \
        section.number("rate", min=0.0, unit=rate_unit) * np.array([-1.0, 1.0])
    if not rate[0] <= rate[1]:
        raise section.error("rate must be [lower, upper] with lower <= upper", "rate")
    section.finish()
    return ScheduledParameter(name, axis * scale, rate * scale)


def read_scheduling(root: Section, default_unit: str) -> list[ScheduledParameter]:
    """``scheduling``: a non-empty list of parameters with distinct names."""
    entries = root.raw("scheduling")
    if not isinstance(entries, list) or not entries:
        raise root.error("expected a non-empty list of parameters", "scheduling",
                         "a list of {name, unit, range, points | grid, rate}")
    params = [_read_parameter(Section(root.spec, root.path + ("scheduling", i), e), default_unit)
              for i, e in enumerate(entries)]
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise root.error("parameter names must be distinct", "scheduling")
    return params


def tensor_product(axes: list[np.ndarray]) -> np.ndarray:
    """All combinations of the axes' points, (Π |axis|, m); the first parameter varies slowest."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.reshape(-1) for g in mesh], axis=1)


def read_basis(section: Section, key: str, names: tuple[str, ...],
               default: ExpressionBasis | None = None) -> ExpressionBasis:
    """A list of expression strings over ``names``; SpecError naming the entry if one is bad."""
    if default is not None and not section.has(key):
        section.raw(key, None)
        return default
    texts = section.raw(key)
    if not isinstance(texts, list) or not texts or len(texts) > 64:
        raise section.error("expected a list of expression strings", key,
                            "a list of 1 to 64 expressions of " + ", ".join(names))
    for i, text in enumerate(texts):
        if not isinstance(text, (str, int, float)) or isinstance(text, bool):
            raise section.error(f"expected an expression, got {type(text).__name__}", key)
        try:
            ExpressionBasis([str(text)], names)
        except ExpressionError as exc:
            raise section.spec.error(str(exc), section.path + (key, i),
                                     "an expression of " + ", ".join(names)) from None
    return ExpressionBasis([str(t) for t in texts], names)


def _matrix_texts(section: Section, key: str, names: tuple[str, ...]) -> tuple[int, int, list[str]]:
    value = section.raw(key)
    expected = "a list of rows whose entries are numbers or expressions of " + ", ".join(names)
    if not isinstance(value, list) or not value or not all(isinstance(r, list) and r for r in value):
        raise section.error("expected a matrix as a list of rows", key, expected)
    cols = len(value[0])
    if any(len(r) != cols for r in value):
        raise section.error("rows have different lengths", key, expected)
    texts = []
    for i, row in enumerate(value):
        for j, entry in enumerate(row):
            where = section.path + (key, i, j)
            if isinstance(entry, bool) or not isinstance(entry, (int, float, str)):
                raise section.spec.error(f"expected a number or an expression, got "
                                         f"{type(entry).__name__}", where, expected)
            text = repr(float(entry)) if not isinstance(entry, str) else entry
            try:
                ExpressionPlant(names, {key: (1, 1, [text])})
            except ExpressionError as exc:
                raise section.spec.error(str(exc), where, expected) from None
            texts.append(text)
    return len(value), cols, texts


def read_explicit_plant(section: Section, stacks: dict, names: tuple[str, ...]) -> ExpressionPlant:
    """``plant``: the matrices of ``stacks`` (``runtime.layouts.LPV_STACKS``: A, B1, B2, C1, C2
    of Eq. (3.29), and D11, D12, D21 of Eq. (3.34)) with expression entries, their sizes
    checked against the symbolic shapes there; C2 and D11 default to zero where their size
    is implied."""
    read = {}
    for key in stacks:
        if key in OPTIONAL_ZERO and not section.has(key):
            section.raw(key, None)
            continue
        read[key] = _matrix_texts(section, key, names)
    section.finish()
    dims = {}
    for key, (rows, cols, _) in read.items():
        for token, size in zip(stacks[key], (rows, cols)):
            dims.setdefault(token, size)
    for key, shape in stacks.items():
        want = tuple(dims.get(token) for token in shape)
        if key not in read:
            if None in want:
                raise section.error(f"missing required key '{key}'", key)
            read[key] = (*want, ["0"] * (want[0] * want[1]))
        elif read[key][:2] != want:
            raise section.error(f"has shape {read[key][0]}x{read[key][1]}", key,
                                f"a {want[0]}x{want[1]} matrix")
    return ExpressionPlant(names, read)


def _read_options(root: Section, output_feedback: bool) -> SynthesisOptions:
    s = root.section("synthesis", optional=True)
    options = SynthesisOptions(
        backoff=s.number("backoff", 1.15, min=1.0, max=10.0),
        margin=s.number("margin", 1e-6, min=0.0, strict_min=True, max=1e-2),
        constant_hat=s.boolean("constant_hat", False) if output_feedback else False,
        reconstruction_slack=s.number("reconstruction_slack", RECONSTRUCTION_SLACK, min=0.0,
                                      max=0.5) if output_feedback else 0.0,
        check_factor=s.integer("check_factor", 2, min=2, max=8),
        solver=s.string("solver", "auto", choices=SOLVERS))
    s.finish()
    return options


def _read(spec: Spec, kind: str, output_feedback: bool) -> LPVDesignProblem:
    """The schema both LPV kinds share; ``output_feedback`` adds ``basis_y``, the options of
    ``lpv_of`` and the plant of Eq. (3.34) instead of (3.29)."""
    root = spec.root
    root.string("kind")
    root.string("name")
    root.raw("description", "")
    of = output_feedback
    from_robot = root.has("robot")
    params = read_scheduling(root, "deg" if from_robot else "none")
    names = tuple(p.name for p in params)
    grid = tensor_product([p.axis for p in params])
    rates = np.array([p.rate for p in params])
    basis = read_basis(root, "basis", names)
    basis_y = read_basis(root, "basis_y", names, basis) if of else None
    simulation, dt = None, 1e-3
    if from_robot:
        robot = read_robot(root)
        ql = root.section("quasi_lpv")
        reference = ql.vector("reference", robot.n, degrees=True, unit="deg")
        velocity = ql.vector("velocity", robot.n, degrees=True, unit="deg/s")
        ql.finish()
        try:
            lpv, model = quasi_lpv_problem(robot, names, grid, rates, reference, velocity, basis,
                                           basis_y, output_feedback=of)
        except ValueError as exc:
            raise root.error(str(exc), "scheduling") from None
        simulation = read_simulation(root, robot)
        dt = read_controller_period(root, simulation)
    else:
        model = read_explicit_plant(root.section("plant"), LPV_STACKS[kind], names)
        plant = model if of else (lambda pts: state_feedback_form(model(pts)))
        lpv = LPVProblem(names, grid, rates, plant, basis, basis_y)
        ctrl = root.section("controller", optional=True)
        dt = ctrl.number("dt", 1e-3, min=0.0, strict_min=True, max=1.0, unit="s")
        ctrl.finish()
    options = _read_options(root, of)
    root.finish()
    active = np.any(lpv.basis_at(grid)[1] != 0, axis=(0, 1))
    if of:
        active |= np.any(lpv.basis_at(grid, "y")[1] != 0, axis=(0, 1))
    try:
        rate_vertices(rates, active)
    except ValueError as exc:
        raise root.error(str(exc), "scheduling") from None
    return LPVDesignProblem(kind, lpv, model, options, dt, simulation)


def read_lpv_sf(spec: Spec) -> LPVDesignProblem:
    """Spec schema of ``lpv_sf`` (``docs/specs.md``): the plant of Eq. (3.29)."""
    return _read(spec, "lpv_sf", output_feedback=False)


def read_lpv_of(spec: Spec) -> LPVDesignProblem:
    """Spec schema of ``lpv_of`` (``docs/specs.md``): the plant of Eq. (3.34), ``basis_y``."""
    return _read(spec, "lpv_of", output_feedback=True)


# ---------------------------------------------------------------------------- solution

def _progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def _solved(problem: LPVDesignProblem, design):
    """``design()`` with one stderr line before (grid size) and one after (assembly and solver
    timings)."""
    lpv = problem.lpv
    _progress(f"{problem.kind}: {lpv.grid.shape[0]} grid points x rate vertices, "
              f"{lpv.m} parameter(s), assembling and solving ...")
    t0 = time.perf_counter()
    solution = design()
    s = solution.stats
    _progress(f"{problem.kind}: {s.n_lmis} LMIs, {s.n_vars} variables; assembly {s.assembly_s:.2f} s, "
              f"compile {s.compile_s:.2f} s, solve {s.solve_s:.2f} s, total "
              f"{time.perf_counter() - t0:.2f} s; gamma_opt = {solution.gamma_opt:.4f}, "
              f"gamma = {solution.gamma:.4f}")
    return solution


def solve_lpv_sf(problem: LPVDesignProblem) -> LPVStateFeedback:
    """The state-feedback LMIs of Eq. (3.33) on the grid."""
    o = problem.options
    return _solved(problem, lambda: lpv_state_feedback(
        problem.lpv, backoff=o.backoff, margin=o.margin, certify=False, solver=o.solver,
        progress=_progress))


def solve_lpv_of(problem: LPVDesignProblem) -> LPVOutputFeedback:
    """The output-feedback LMIs (3.36)–(3.38) (or the constant-hat variant) on the grid."""
    o = problem.options
    return _solved(problem, lambda: lpv_output_feedback(
        problem.lpv, backoff=o.backoff, margin=o.margin, constant_hat=o.constant_hat,
        reconstruction_slack=o.reconstruction_slack, certify=False, solver=o.solver,
        progress=_progress))


def _certificate(problem: LPVDesignProblem, cert: LPVCertificate, t0: float,
                 figures: dict | None = None, arrays: dict | None = None,
                 notes: list | None = None) -> Certificate:
    """The checks and figures of a closed-loop re-check ``cert`` started at ``t0``, with a
    kind's informational ``figures``, ``arrays`` and ``notes``."""
    _progress(f"{problem.kind}: certificate on {cert.grid_points_checked} points x "
              f"{cert.rate_vertices_checked} rate vertices in {time.perf_counter() - t0:.2f} s")
    return Certificate(
        checks={"lmis_negative": cert.max_lmi_eig < 0,
                "lyapunov_positive": cert.min_X_eig > 0,
                "gamma_certified": cert.gamma_certified <= cert.gamma,
                "frozen_loops_stable": cert.max_pole_real < 0},
        figures={"gamma": cert.gamma, "gamma_certified": cert.gamma_certified,
                 "max_lmi_eig": cert.max_lmi_eig, "min_X_eig": cert.min_X_eig,
                 "max_gain_norm": cert.max_gain_norm, "max_cond_X": cert.max_cond_X,
                 "max_pole_real": cert.max_pole_real,
                 "grid_points_checked": cert.grid_points_checked,
                 "rate_vertices_checked": cert.rate_vertices_checked, **(figures or {})},
        arrays={"worst_point": cert.worst_point, "worst_rate": cert.worst_rate, **(arrays or {})},
        notes=notes or [])


def certify_lpv_sf(problem: LPVDesignProblem, solution: LPVStateFeedback) -> Certificate:
    """The closed loop re-checked on the grid ``check_factor`` times finer than the solve grid."""
    t0 = time.perf_counter()
    cert = certify_state_feedback(solution, refined_grid(problem.lpv.grid,
                                                         problem.options.check_factor))
    return _certificate(problem, cert, t0)


def certify_lpv_of(problem: LPVDesignProblem, solution: LPVOutputFeedback) -> Certificate:
    """The closed-loop re-check of :func:`certify_lpv_sf`'s grid, and the informational
    ``gamma_frozen_bound`` (no check): the largest frozen-point LTI H∞ optimum over the solve
    grid, a lower bound on any γ the LMIs admit
    (:func:`synth.verify.frozen_bound.frozen_gamma_bound`), attained at ``frozen_bound_point``.
    """
    t0 = time.perf_counter()
    cert = certify_output_feedback(solution, refined_grid(problem.lpv.grid,
                                                          problem.options.check_factor))
    bound = frozen_gamma_bound(problem.lpv)
    notes = list(bound.skipped)
    if not bound.rate_box_has_zero:
        notes.append("gamma_frozen_bound does not bound gamma: the rate box excludes 0")
    return _certificate(problem, cert, t0, {"gamma_frozen_bound": bound.gamma},
                        {"frozen_bound_point": bound.point}, notes)


# ---------------------------------------------------------------------------- artifact

def _basis_items(basis: ExpressionBasis, which: str, solution_attrs: dict) -> dict:
    grads = [g for row in basis.gradient_texts for g in row]
    solution_attrs[f"{which}_grad_shape"] = np.array([len(basis.functions), len(basis.names)])
    return {which: basis.texts, f"{which}_grad": tuple(grads)}


def _store(problem: LPVDesignProblem, solution, root: Group) -> Group:
    """/problem (grid, rates, per-point plant stacks, plant model, options) and /solution
    (basis, X, scalings, γ); returns the /solution group."""
    lpv, model = problem.lpv, problem.model
    stacks = model(lpv.grid)
    prob = root.group("problem")
    prob.items.update({"rho": lpv.grid, "rho_names": lpv.names, "rate_bounds": lpv.rate_bounds})
    prob.items.update({k: np.array(stacks[k]) for k in LPV_STACKS[problem.kind]})
    o = problem.options
    prob.items["synthesis"] = Group({"backoff": o.backoff, "margin": o.margin,
                                     "constant_hat": o.constant_hat,
                                     "reconstruction_slack": o.reconstruction_slack,
                                     "check_factor": o.check_factor, "solver": o.solver})
    if isinstance(model, QuasiLPVPlant):
        prob.items["robot"] = robot_to_group(model.robot)
        prob.items["quasi_lpv"] = Group({}, {"rho_states": np.array(model.rho_states),
                                             "reference": model.reference,
                                             "velocity": model.velocity})
    else:
        exprs = Group()
        for key, m in model.matrices.items():
            exprs.attrs[f"{key}_shape"] = np.array([m.rows, m.cols])
            exprs.items[key] = m.texts
        prob.items["plant_expressions"] = exprs
    attrs = {"gamma": solution.gamma, "gamma_opt": solution.gamma_opt,
             "backoff": solution.backoff, "dt": problem.dt}
    items = _basis_items(lpv.basis, "basis", attrs)
    items.update(X=solution.X, state_scaling=solution.state_scaling,
                 solver_status=tuple(solution.stats.status))
    root.items["solution"] = Group(attrs, items)
    return root.items["solution"]


def store_lpv_sf(problem: LPVDesignProblem, solution: LPVStateFeedback, root: Group) -> None:
    """The grid, the plant of Eq. (3.29), the basis and X of Eq. (3.32)."""
    _store(problem, solution, root)


def store_lpv_of(problem: LPVDesignProblem, solution: LPVOutputFeedback, root: Group) -> None:
    """What :func:`store_lpv_sf` stores for the plant of Eq. (3.34), and ψ, Y (3.43), the
    balanced coordinates and, for the constant-hat variant, Â_K, B̂_K, Ĉ_K, D_K."""
    sol = _store(problem, solution, root)
    sol.items.update(_basis_items(problem.lpv.basis_y or problem.lpv.basis, "basis_y", sol.attrs))
    sol.items.update(Y=solution.Y, input_scaling=solution.input_scaling,
                     output_scaling=solution.output_scaling)
    if solution.hat is not None:
        h = solution.hat
        sol.items["hat"] = Group({}, {"A": h.A, "B": h.B, "C": h.C, "D": h.D})


def _problem(artifact: Artifact, kind: str, s: StoredLPV, plant) -> LPVDesignProblem:
    """The design problem of a stored LPV artifact whose LMIs see ``plant``; ArtifactError if
    its grid is not the tensor product the certificate refines."""
    try:
        grid_axes(s.grid)
    except ValueError as exc:
        raise ArtifactError(f"'/problem/rho': {exc}") from None
    options = SynthesisOptions(*(LAYOUTS[kind].attr(artifact, "problem/synthesis", k) for k in (
        "backoff", "margin", "constant_hat", "reconstruction_slack", "check_factor", "solver")))
    lpv = LPVProblem(s.names, s.grid, s.rate_bounds, plant, s.basis, s.basis_y)
    return LPVDesignProblem(kind, lpv, s.plant, options, s.dt, None)


#: The solver record of a solution read back from an artifact (nothing was solved).
NO_STATS = SolveStats(0.0, 0.0, 0.0, 0.0, (), 0, 0)


def load_lpv_sf(artifact: Artifact) -> tuple[LPVDesignProblem, LPVStateFeedback]:
    """Problem and solution back from an ``lpv_sf`` artifact alone, for ``synth verify``."""
    s = stored_lpv_sf(artifact)
    problem = _problem(artifact, "lpv_sf", s, lambda pts: state_feedback_form(s.plant(pts)))
    return problem, LPVStateFeedback(problem.lpv, s.X, s.gamma, s.gamma_opt, s.backoff,
                                     s.state_scaling, None, NO_STATS)


def load_lpv_of(artifact: Artifact) -> tuple[LPVDesignProblem, LPVOutputFeedback]:
    """Problem and solution back from an ``lpv_of`` artifact alone, for ``synth verify``."""
    s = stored_lpv_of(artifact)
    problem = _problem(artifact, "lpv_of", s, s.plant)
    return problem, LPVOutputFeedback(problem.lpv, s.X, s.Y, s.gamma, s.gamma_opt, s.backoff,
                                      s.state_scaling, s.input_scaling, s.output_scaling, s.hat,
                                      None, NO_STATS)


def summary_lpv_sf(problem: LPVDesignProblem, solution: LPVStateFeedback,
                   cert: Certificate) -> str:
    """One line: γ, its grid infimum and back-off, the certificate's figures."""
    f = cert.figures
    return (f"gamma = {solution.gamma:.4f} (grid infimum {solution.gamma_opt:.4f}, backoff "
            f"{solution.backoff:g}); certified gamma {f['gamma_certified']:.4f} on "
            f"{int(f['grid_points_checked'])} points x {int(f['rate_vertices_checked'])} rates, "
            f"max LMI eig {f['max_lmi_eig']:.2e}, max |F| {f['max_gain_norm']:.3g}, "
            f"max cond X {f['max_cond_X']:.3g}")


def summary_lpv_of(problem: LPVDesignProblem, solution: LPVOutputFeedback,
                   cert: Certificate) -> str:
    """:func:`summary_lpv_sf`'s line and the frozen-point bound."""
    f = cert.figures
    point = np.round(cert.arrays["frozen_bound_point"], 4).tolist()
    return (f"{summary_lpv_sf(problem, solution, cert)}; frozen-point LTI bound "
            f"{f['gamma_frozen_bound']:.4f} at rho = {point}")
