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
from runtime.errors import ExpressionError
from runtime.laws.lpv import PLANT_KEYS, stored_lpv
from runtime.lpv_formulas import state_feedback_form
from runtime.lpv_plant import ExpressionBasis, ExpressionPlant, QuasiLPVPlant
from runtime.stored import robot_to_group
from synth.lpv import (LPVCertificate, LPVOutputFeedback, LPVProblem, LPVStateFeedback,
                       SolveStats, rate_vertices, refined_grid)
from synth.methods.game import read_controller_period
from synth.problems.quasi_lpv import quasi_lpv_problem
from synth.robot_spec import read_robot
from synth.scenario_spec import SimulationPlan, read_simulation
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


def read_explicit_plant(section: Section, kind: str, names: tuple[str, ...]) -> ExpressionPlant:
    """``plant``: A, B1, B2, C1 (and C2, D11, D12, D21 for ``lpv_of``) with expression entries."""
    read = {}
    for key in PLANT_KEYS[kind]:
        if key in OPTIONAL_ZERO and not section.has(key):
            section.raw(key, None)
            continue
        read[key] = _matrix_texts(section, key, names)
    section.finish()
    n = read["A"][0]
    nw, nu, nz = read["B1"][1], read["B2"][1], read["C1"][0]
    zero_shape = {"C2": (nu, n) if kind == "lpv_sf" else None, "D11": (nz, nw)}
    for key in OPTIONAL_ZERO:
        if key in PLANT_KEYS[kind] and key not in read:
            if zero_shape[key] is None:
                raise section.error(f"missing required key '{key}'", key)
            rows, cols = zero_shape[key]
            read[key] = (rows, cols, ["0"] * (rows * cols))
    shapes = {"A": (n, n), "B1": (n, nw), "B2": (n, nu), "C1": (nz, n),
              "C2": (nu, n) if kind == "lpv_sf" else (read["C2"][0], n)}
    if kind == "lpv_of":
        ny = read["C2"][0]
        shapes.update(D11=(nz, nw), D12=(nz, nu), D21=(ny, nw))
    for key, shape in shapes.items():
        if read[key][:2] != shape:
            raise section.error(f"has shape {read[key][0]}x{read[key][1]}", key,
                                f"a {shape[0]}x{shape[1]} matrix")
    return ExpressionPlant(names, read)


def _read_options(root: Section, kind: str) -> SynthesisOptions:
    s = root.section("synthesis", optional=True)
    options = SynthesisOptions(
        backoff=s.number("backoff", 1.15, min=1.0, max=10.0),
        margin=s.number("margin", 1e-6, min=0.0, strict_min=True, max=1e-2),
        constant_hat=s.boolean("constant_hat", False) if kind == "lpv_of" else False,
        reconstruction_slack=s.number("reconstruction_slack", RECONSTRUCTION_SLACK, min=0.0,
                                      max=0.5) if kind == "lpv_of" else 0.0,
        check_factor=s.integer("check_factor", 2, min=2, max=8),
        solver=s.string("solver", "auto", choices=SOLVERS))
    s.finish()
    return options


def read_problem(spec: Spec) -> LPVDesignProblem:
    """Spec schema of ``lpv_sf`` and ``lpv_of`` (``docs/specs.md``)."""
    root = spec.root
    kind = root.string("kind")
    root.string("name")
    root.raw("description", "")
    of = kind == "lpv_of"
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
        model = read_explicit_plant(root.section("plant"), kind, names)
        plant = model if of else (lambda pts: state_feedback_form(model(pts)))
        lpv = LPVProblem(names, grid, rates, plant, basis, basis_y)
        ctrl = root.section("controller", optional=True)
        dt = ctrl.number("dt", 1e-3, min=0.0, strict_min=True, max=1.0, unit="s")
        ctrl.finish()
    options = _read_options(root, kind)
    root.finish()
    active = np.any(lpv.basis_at(grid)[1] != 0, axis=(0, 1))
    if of:
        active |= np.any(lpv.basis_at(grid, "y")[1] != 0, axis=(0, 1))
    try:
        rate_vertices(rates, active)
    except ValueError as exc:
        raise root.error(str(exc), "scheduling") from None
    return LPVDesignProblem(kind, lpv, model, options, dt, simulation)


# ---------------------------------------------------------------------------- solution

def _progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def solve(problem: LPVDesignProblem) -> LPVStateFeedback | LPVOutputFeedback:
    """Eq. (3.33) for ``lpv_sf``; Eqs. (3.36)–(3.38) (or the constant-hat variant) for ``lpv_of``.

    Prints one stderr line per phase (grid size, then assembly and solver timings).
    """
    o, lpv = problem.options, problem.lpv
    _progress(f"{problem.kind}: {lpv.grid.shape[0]} grid points x rate vertices, "
              f"{lpv.m} parameter(s), assembling and solving ...")
    t0 = time.perf_counter()
    if problem.kind == "lpv_sf":
        design = lpv_state_feedback(lpv, backoff=o.backoff, margin=o.margin, certify=False,
                                    solver=o.solver, progress=_progress)
    else:
        design = lpv_output_feedback(lpv, backoff=o.backoff, margin=o.margin,
                                     constant_hat=o.constant_hat,
                                     reconstruction_slack=o.reconstruction_slack, certify=False,
                                     solver=o.solver, progress=_progress)
    s = design.stats
    _progress(f"{problem.kind}: {s.n_lmis} LMIs, {s.n_vars} variables; assembly {s.assembly_s:.2f} s, "
              f"compile {s.compile_s:.2f} s, solve {s.solve_s:.2f} s, total "
              f"{time.perf_counter() - t0:.2f} s; gamma_opt = {design.gamma_opt:.4f}, "
              f"gamma = {design.gamma:.4f}")
    return design


def certify(problem: LPVDesignProblem, solution) -> Certificate:
    """The closed-loop re-check on the grid ``check_factor`` times finer than the solve grid.

    For ``lpv_of`` also the informational ``gamma_frozen_bound`` (no check): the largest
    frozen-point LTI H∞ optimum over the solve grid, a lower bound on any γ the LMIs admit
    (:func:`synth.verify.frozen_bound.frozen_gamma_bound`), attained at ``frozen_bound_point``.
    """
    t0 = time.perf_counter()
    pts = refined_grid(problem.lpv.grid, problem.options.check_factor)
    cert: LPVCertificate = (certify_state_feedback(solution, pts) if problem.kind == "lpv_sf"
                            else certify_output_feedback(solution, pts))
    figures, arrays, notes = {}, {}, []
    if problem.kind == "lpv_of":
        bound = frozen_gamma_bound(problem.lpv)
        figures["gamma_frozen_bound"] = bound.gamma
        arrays["frozen_bound_point"] = bound.point
        notes += list(bound.skipped)
        if not bound.rate_box_has_zero:
            notes.append("gamma_frozen_bound does not bound gamma: the rate box excludes 0")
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
                 "rate_vertices_checked": cert.rate_vertices_checked, **figures},
        arrays={"worst_point": cert.worst_point, "worst_rate": cert.worst_rate, **arrays},
        notes=notes)


# ---------------------------------------------------------------------------- artifact

def _basis_items(basis: ExpressionBasis, which: str, solution_attrs: dict) -> dict:
    grads = [g for row in basis.gradient_texts for g in row]
    solution_attrs[f"{which}_grad_shape"] = np.array([len(basis.functions), len(basis.names)])
    return {which: basis.texts, f"{which}_grad": tuple(grads)}


def store(problem: LPVDesignProblem, solution, root: Group) -> None:
    """/problem (grid, rates, per-point plant stacks, plant model) and /solution (basis, X, ...)."""
    lpv, model = problem.lpv, problem.model
    stacks = model(lpv.grid)
    prob = root.group("problem")
    prob.items.update({"rho": lpv.grid, "rho_names": lpv.names, "rate_bounds": lpv.rate_bounds})
    prob.items.update({k: np.array(stacks[k]) for k in PLANT_KEYS[problem.kind]})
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
    if problem.kind == "lpv_of":
        items.update(_basis_items(lpv.basis_y or lpv.basis, "basis_y", attrs))
        items.update(Y=solution.Y, input_scaling=solution.input_scaling,
                     output_scaling=solution.output_scaling)
        if solution.hat is not None:
            h = solution.hat
            items["hat"] = Group({}, {"A": h.A, "B": h.B, "C": h.C, "D": h.D})
    root.items["solution"] = Group(attrs, items)


def load(artifact: Artifact):
    """Problem and solution back from an artifact alone, for ``synth verify``."""
    s = stored_lpv(artifact)
    opts = artifact.root.get("problem/synthesis").attrs
    options = SynthesisOptions(float(opts.get("backoff", s.backoff)), float(opts.get("margin", 1e-6)),
                               bool(opts.get("constant_hat", False)),
                               float(opts.get("reconstruction_slack", 0.0)),
                               int(opts.get("check_factor", 2)), str(opts.get("solver", "auto")))
    of = s.kind == "lpv_of"
    plant = s.plant if of else (lambda pts: state_feedback_form(s.plant(pts)))
    lpv = LPVProblem(s.names, s.grid, s.rate_bounds, plant, s.basis, s.basis_y)
    problem = LPVDesignProblem(s.kind, lpv, s.plant, options, s.dt, None)
    stats = SolveStats(0.0, 0.0, 0.0, 0.0, (), 0, 0)
    if not of:
        return problem, LPVStateFeedback(lpv, s.X, s.gamma, s.gamma_opt, s.backoff,
                                         s.state_scaling, None, stats)
    return problem, LPVOutputFeedback(lpv, s.X, s.Y, s.gamma, s.gamma_opt, s.backoff,
                                      s.state_scaling, s.input_scaling, s.output_scaling, s.hat,
                                      None, stats)


def summary(problem: LPVDesignProblem, solution, cert: Certificate) -> str:
    """One line: γ, its grid infimum and back-off, the certificate's figures (and the
    frozen-point bound for ``lpv_of``)."""
    f = cert.figures
    line = (f"gamma = {solution.gamma:.4f} (grid infimum {solution.gamma_opt:.4f}, backoff "
            f"{solution.backoff:g}); certified gamma {f['gamma_certified']:.4f} on "
            f"{int(f['grid_points_checked'])} points x {int(f['rate_vertices_checked'])} rates, "
            f"max LMI eig {f['max_lmi_eig']:.2e}, max |F| {f['max_gain_norm']:.3g}, "
            f"max cond X {f['max_cond_X']:.3g}")
    if "gamma_frozen_bound" in f:
        point = np.round(cert.arrays["frozen_bound_point"], 4).tolist()
        line += f"; frozen-point LTI bound {f['gamma_frozen_bound']:.4f} at rho = {point}"
    return line
