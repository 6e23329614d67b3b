"""Kind ``mjls_of``: H∞ output feedback for the continuous-time MJLS (6.12), Sect. 6.5.

The explicit problem form (``docs/specs.md``): a ``model:`` of N Markov states with the
rate matrix Λ (:func:`synth.problems.markov.read_continuous_model`), the control period
``dt`` and the LMI options.  The LMIs and the controller formulas are
:mod:`synth.solvers.mjls_of`; the certificate re-evaluates the LMIs at the stored variables
and checks the closed loop independently of them (:mod:`synth.solvers.mjls_ct`): the
spectral abscissa of its second-moment generator, the stabilizing solution of its coupled
bounded-real Riccati equations at the γ built for, and its achieved H∞ norm.  The runtime
runs the zero-order-hold realization of each mode's controller,
:class:`runtime.laws.markov.MarkovOutputFeedback`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from runtime.artifact import Artifact, Group
from runtime.layouts import LAYOUTS
from synth.lti import StateSpace, zoh
from synth.problems.markov import ContinuousMarkovModel, read_continuous_model
from synth.problems.markov_robot import robot_simulation, store_robot_markov
from synth.scenario_spec import SimulationPlan
from synth.solvers import mjls as dt_core
from synth.solvers import mjls_ct as ct
from synth.solvers.lmi_core import SOLVERS
from synth.solvers.mjls_of import (Balance, OFDesign, balance_of, balanced, closed_loop, controller,
                                   lmi_max_eigs, output_feedback, unbalanced_controller)
from synth.spec import Spec
from synth.verify import Certificate

#: Relative mismatch of the stored controller with its formulas that a certificate accepts.
FORMULA_RTOL = 1e-9
#: Relative tolerance of the achieved-norm bisection.
NORM_RTOL = 1e-6


@dataclass(frozen=True)
class MJLSOFProblem:
    """The continuous model, the control period ``dt`` (s) and the LMI options
    (``balance``: solve in balanced units)."""

    model: ContinuousMarkovModel
    dt: float
    backoff: float
    margin: float
    solver: str
    gamma: float | None = None
    balance: bool = False
    simulation: SimulationPlan | None = None
    eliminate: bool = True


@dataclass(frozen=True)
class MJLSOFSolution:
    """The LMI design (variables, levels, controller) and the discrete controller stacks
    Ad (N, n, n), Bd (N, n, q), Cd (N, r, n) at the period ``dt``."""

    design: OFDesign
    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray


def read_mjls_of(spec: Spec) -> MJLSOFProblem:
    """Spec schema of ``mjls_of``: ``model`` (A, B, W, C1, D1, C2, D2, Lambda, states, or the
    robot form), ``dt`` (s, required: the controller is continuous), ``synthesis: {backoff,
    margin, solver, balance, eliminate}`` (``balance`` defaults to true for the robot form,
    ``eliminate`` to true), optional
    ``gamma`` (design at that level, Sect. 6.6.3), and the robot form's ``simulation``."""
    root = spec.root
    root.string("kind")
    root.string("name")
    root.raw("description", "")
    dt = root.number("dt", min=0.0, strict_min=True, unit="s")
    model = read_continuous_model(root.section("model"))
    syn = root.section("synthesis", optional=True)
    backoff = syn.number("backoff", 1.05, min=1.0, max=10.0)
    margin = syn.number("margin", 1e-7, min=1e-12, max=1e-2)
    solver = syn.string("solver", "auto", choices=SOLVERS)
    balance = syn.boolean("balance", model.robot is not None)
    eliminate = syn.boolean("eliminate", True)
    syn.finish()
    gamma = root.number("gamma", None, min=0.0, strict_min=True) if root.has("gamma") else None
    plan = robot_simulation(root, model.robot, dt) if model.robot is not None else None
    root.finish()
    return MJLSOFProblem(model, dt, backoff, margin, solver, gamma, balance, plan, eliminate)


def discretize(Ac, Bc, Cc, dt: float):
    """Zero-order-hold realization of each mode's controller (y held over the period):
    (Ad, Bd, Cd) stacks, by :func:`synth.lti.zoh` (scipy.signal's ``cont2discrete``
    exponential, bit for bit, without its 1–3 s import)."""
    out = [zoh(StateSpace(a, b, c, np.zeros((c.shape[0], b.shape[1]))), dt)
           for a, b, c in zip(Ac, Bc, Cc)]
    return tuple(np.stack([getattr(o, k) for o in out]) for k in "ABC")


def solve_mjls_of(problem: MJLSOFProblem) -> MJLSOFSolution:
    """The LMIs of Sect. 6.5 (:func:`synth.solvers.mjls_of.output_feedback`) and the
    discrete realization."""
    m = problem.model
    d = output_feedback(m, backoff=problem.backoff, margin=problem.margin, solver=problem.solver,
                        gamma=problem.gamma, balance=balance_of(m) if problem.balance else None,
                        eliminate=problem.eliminate)
    return MJLSOFSolution(d, *discretize(d.Ac, d.Bc, d.Cc, problem.dt))


def sampled_loop(model: ContinuousMarkovModel, Ad, Bd, Cd, dt: float):
    """The sampled loop the runtime closes: the plant held over dt (zero-order hold of
    (A_i, B_i)), the discrete controller, and the transition matrix expm(Λ dt) of θ at the
    samples (mode constant within a period): (A_cl stack, P)."""
    N, n = model.A.shape[0], model.A.shape[1]
    plant = [zoh(StateSpace(a, b, np.eye(n), np.zeros((n, b.shape[1]))), dt)
             for a, b in zip(model.A, model.B)]
    Ap = np.stack([p.A for p in plant])
    Bp = np.stack([p.B for p in plant])
    A = np.concatenate([np.concatenate([Ap, Bp @ Cd], axis=2),
                        np.concatenate([Bd @ model.C2, Ad], axis=2)], axis=1)
    return A, sla.expm(model.Lambda * dt)


def certify_mjls_of(problem: MJLSOFProblem, solution: MJLSOFSolution) -> Certificate:
    """Recomputed from the model and the stored variables and controller:

    - ``lmi_*_negative``: the largest eigenvalue of each LMI of Sect. 6.5 at (X, Y, L, F)
      and the LMIs' level, every mode, for the model in the stored units;
    - ``controller_matches_formulas``: (Ac, Bc, Cc) equal the book's formulas at the
      variables and γ, and (Ad, Bd, Cd) their zero-order hold;
    - ``ms_stable``: the spectral abscissa of the closed loop's generator 𝓛 < 0;
    - ``gamma_bound_holds``: the closed loop's coupled bounded-real Riccati equations at γ
      have a stabilizing solution P ⪰ 0 (‖z‖₂ < γ‖w‖₂), and the achieved norm (bisection
      on that test) is ≤ γ;
    - ``sampled_loop_ms_stable``: r_σ < 1 for the sampled loop with P = expm(Λ dt).
    """
    m, d, cert = problem.model, solution.design, Certificate()
    b = d.balance
    eigs = lmi_max_eigs(balanced(m, b), d.X, d.Y, d.L, d.F, d.gamma_lmi / b.z)
    for key, vals in eigs.items():
        cert.arrays[f"lmi_{key}_max_eig_per_mode"] = vals
        cert.figures[f"lmi_{key}_max_eig"] = float(np.max(vals))
        cert.checks[f"lmi_{key}_negative"] = bool(np.max(vals) < 0)
    ref = unbalanced_controller(*controller(balanced(m, b), d.X, d.Y, d.L, d.F, d.gamma / b.z), b)
    ref_d = discretize(*ref, problem.dt)
    gap = max(float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(a))))
              for a, b in zip(ref + ref_d, (d.Ac, d.Bc, d.Cc, solution.Ad, solution.Bd, solution.Cd)))
    cert.figures["controller_mismatch"] = gap
    cert.checks["controller_matches_formulas"] = bool(gap <= FORMULA_RTOL)
    cl = closed_loop(m, d.Ac, d.Bc, d.Cc)
    ab = ct.ms_spectral_abscissa(cl.A, m.Lambda).value
    cert.figures["ms_spectral_abscissa"] = ab
    cert.checks["ms_stable"] = bool(ab < 0)
    brl = ct.bounded_real_riccati(cl.A, cl.B, cl.C, m.Lambda, d.gamma) if ab < 0 else None
    achieved = ct.hinf_norm(cl.A, cl.B, cl.C, m.Lambda, d.gamma, NORM_RTOL) if brl and brl.holds else np.inf
    cert.figures.update({
        "brl_riccati_residual": brl.residual if brl else np.inf,
        "brl_min_eig_P": brl.min_eig if brl else -np.inf,
        "brl_stabilized_abscissa": brl.abscissa if brl else np.inf,
        "gamma": d.gamma, "gamma_opt": d.gamma_opt, "gamma_achieved": achieved})
    cert.checks["gamma_bound_holds"] = bool(brl is not None and brl.holds and achieved <= d.gamma)
    A_s, P_s = sampled_loop(m, solution.Ad, solution.Bd, solution.Cd, problem.dt)
    rs = dt_core.ms_spectral_radius(A_s, P_s).value
    cert.figures["sampled_ms_spectral_radius"] = rs
    cert.checks["sampled_loop_ms_stable"] = bool(rs < 1)
    return cert


def store_mjls_of(problem: MJLSOFProblem, solution: MJLSOFSolution, root: Group) -> None:
    """/problem/{A,B,W,C1,D1,C2,D2,Lambda,states}, /solution/{X,Y,L,F,Ac,Bc,Cc},
    /solution/balance/{state,input,output}, /solution/Kd/{A,B,C}, and the robot form's
    /problem/robot_model (``docs/artifact-format.md``)."""
    m, d = problem.model, solution.design
    prob = root.group("problem")
    prob.items.update({"A": m.A, "B": m.B, "W": m.W, "C1": m.C1, "D1": m.D1, "C2": m.C2,
                       "D2": m.D2, "Lambda": m.Lambda, "states": m.states})
    prob.attrs.update({"backoff": problem.backoff, "margin": problem.margin,
                       "solver": problem.solver})
    sol = root.group("solution")
    sol.items.update({"X": d.X, "Y": d.Y, "L": d.L, "F": d.F, "Ac": d.Ac, "Bc": d.Bc,
                      "Cc": d.Cc, "solver_status": d.status})
    sol.attrs.update({"gamma": d.gamma, "gamma_lmi": d.gamma_lmi, "gamma_opt": d.gamma_opt})
    bal = sol.group("balance")
    bal.items.update({"state": d.balance.state, "input": d.balance.input,
                      "output": d.balance.output})
    bal.attrs["z"] = d.balance.z
    kd = sol.group("Kd")
    kd.items.update({"A": solution.Ad, "B": solution.Bd, "C": solution.Cd})
    kd.attrs.update({"dt": problem.dt, "method": "zoh"})
    if m.robot is not None:
        store_robot_markov(m.robot, root)


def load_mjls_of(artifact: Artifact) -> tuple[MJLSOFProblem, MJLSOFSolution]:
    """Problem and solution back from an ``mjls_of`` artifact, for ``synth verify``."""
    layout = LAYOUTS["mjls_of"]
    layout.check(artifact.root)
    a = lambda path: layout.array(artifact, path)  # noqa: E731
    at = lambda path, name: layout.attr(artifact, path, name)  # noqa: E731
    model = ContinuousMarkovModel(*(a(f"problem/{k}") for k in ("A", "B", "W", "C1", "D1", "C2",
                                                                "D2", "Lambda")),
                                  tuple(layout.strings(artifact, "problem/states")))
    problem = MJLSOFProblem(model, at("solution/Kd", "dt"), at("problem", "backoff"),
                            at("problem", "margin"), at("problem", "solver"))
    design = OFDesign(a("solution/X"), a("solution/Y"), a("solution/L"), a("solution/F"),
                      at("solution", "gamma_lmi"), at("solution", "gamma_opt"),
                      at("solution", "gamma"), a("solution/Ac"), a("solution/Bc"),
                      a("solution/Cc"), tuple(layout.strings(artifact, "solution/solver_status")),
                      _stored_balance(artifact, layout, model))
    return problem, MJLSOFSolution(design, a("solution/Kd/A"), a("solution/Kd/B"),
                                   a("solution/Kd/C"))


def _stored_balance(artifact: Artifact, layout, model: ContinuousMarkovModel) -> Balance:
    """/solution/balance, or the model's own units where the artifact has none."""
    if not artifact.root.has("solution/balance"):
        return Balance.identity(model)
    return Balance(*(layout.array(artifact, f"solution/balance/{k}") for k in ("state", "input", "output")),
                   layout.attr(artifact, "solution/balance", "z"))


def summary_mjls_of(problem: MJLSOFProblem, solution: MJLSOFSolution, cert: Certificate) -> str:
    """One line: γ built for, the LMI optimum, the achieved norm and the spectral abscissa."""
    d = solution.design
    return (f"gamma = {d.gamma:.6g} (LMI optimum {d.gamma_opt:.6g}, achieved "
            f"{cert.figures['gamma_achieved']:.6g}) over {problem.model.N} Markov states, "
            f"closed-loop generator abscissa {cert.figures['ms_spectral_abscissa']:.4g}")
