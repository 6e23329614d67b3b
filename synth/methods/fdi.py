"""Kind ``fdi_cooperative``: fault detection and isolation (Sect. 8.4) around the hybrid
control of two UARMs (kind ``cooperative_hybrid``, Sect. 7.3).

- Spec: the ``cooperative_hybrid`` settings (load preset, passive joints, gains, path) plus
  ``detection`` (noise σ, false-alarm and missed-isolation rates, design states) and
  ``training`` (fault-free training paths with their durations, load masses and fault
  times, held-out paths, the faulty runs' window, network sizes, δ, d, seed).
- Solve: the thresholds γ_p1, γ_p2, γ_v1, γ_v2 at path samples from σ and the rates
  (``synth.problems.fdi_thresholds``); the fault-free training runs → one MLP per arm
  (8.11)–(8.12); a free-swinging and a locked run at every joint at each training fault time
  → the labelled residual patterns (8.13) → the RBF classifier (``synth.problems.fdi_design``,
  ``fdi_training``).  The networks are trained once per process and training configuration
  (:func:`training_key`; the specs of Sect. 8.6 share one training).
- Reconfiguration (optional ``reconfiguration``): the post-fault laws and re-planning of
  Sects. 8.3, 8.5 (``runtime.laws.fdi_reconfiguration``), stored under
  /problem/reconfiguration; simulated ``cases`` may add FSJF, LJF, JPF and JVF faults.
- Certify: the hybrid design's own certificate; the tails P(‖e‖ > γ) recomputed at the γ's
  (worst = α, β); the numpy networks' validation errors recomputed from the stored held-out
  patterns against the training summary and against the trivial predictor; on the design
  path and the held-out paths (never trained on): the MLPs' prediction errors (figures) and
  fault-free replays of the runtime law with noise σ: no JPF, JVF or neural alarm; with a
  reconfiguration, a replay with joint A1 free-swinging: once the law switches, the load
  ends on the re-planned target (1 mm, 1 deg).
"""

from __future__ import annotations

import dataclasses
import hashlib
import warnings
from dataclasses import dataclass

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.detectors import (KinematicDetector, KinematicThresholds, NeuralDetector, Perceptron,
                               RadialBasisNetwork)
from runtime.events import ActuatorFault, SensorFault
from runtime.laws.cooperative_control import SQUEEZE_COMPONENTS
from runtime.laws.fdi import PERCEPTRON_FIELDS, RBF_FIELDS, FdiCooperativeLaw
from runtime.laws.fdi_reconfiguration import STRATEGIES, Reconfiguration, ReconfiguringLaw
from runtime.layouts import LAYOUTS
from runtime.robots.closed_chain import K
from runtime.sim import Scenario, run
from runtime.stored import robot_from_group
from synth.problems import cooperative_hybrid as hybrid
from synth.problems.cooperative import path_samples
from synth.problems.fdi_design import (TrainingRun, classifier_patterns, joint_reference,
                                       perceptron_patterns, residuals, run_design, simulate_run)
from synth.problems.fdi_thresholds import ThresholdDesign, design_thresholds, threshold_rates
from synth.problems.fdi_training import fit_perceptron, fit_rbf, validation_split
from synth.scenario_spec import MAX_SIMULATION_STEPS, SimulationPlan
from synth.spec import Spec
from synth.verify import Certificate

#: Relative tolerance of the recomputed false-alarm rates and validation errors.
RATE_RTOL = 1e-6
#: The keys of the spec the hybrid reader does not read.
FDI_KEYS = ("detection", "training", "simulation", "reconfiguration")
#: Fault names of a simulated case: actuator (FSJF, LJF) and sensor (JPF, JVF) faults.
CASE_FAULTS = {"free": None, "locked": None, "position": "q", "velocity": "qd"}


#: Columns of a stored path row: end pose (m, m, rad), duration (s), load mass (kg).
PATH_COLUMNS = 5


def _path_run(row: np.ndarray, fault: ActuatorFault | None = None,
              length: float | None = None) -> TrainingRun:
    return TrainingRun(row[:3], float(row[3]), fault, float(row[4]), length)


@dataclass(frozen=True)
class Training:
    """Training settings (Sect. 8.6.1).

    Attributes
    ----------
    paths : numpy.ndarray, shape (R, 5)
        The training paths: end pose (m, m, rad) from the design's start, duration (s), load
        mass (kg).  Those without a fault time train the MLPs, the others the RBF.
    faults : numpy.ndarray, shape (F, 2)
        (path index, fault time s) of the faulty runs: a FSJF and an LJF at every joint each.
    held_out : numpy.ndarray, shape (H, 5)
        The design path, then the spec's ``held_out`` paths (columns as ``paths``): replayed
        fault-free by the certificate (trained on only if a spec lists one in ``paths``).
    window : float
        A faulty run stops this long (s) after its fault (the patterns that follow a fault
        closely, as the book's few patterns per faulty trajectory).
    hidden, per_class : int
        MLP hidden units, RBF centres per class.
    delta : float
        δ of the low-velocity flags ζ (rad/s).
    d, seed : int
        Consecutive samples of the fault criterion; seed of the training.
    """

    paths: np.ndarray
    faults: np.ndarray
    held_out: np.ndarray
    window: float
    hidden: int
    per_class: int
    delta: float
    d: int
    seed: int

    def _faulty_paths(self) -> np.ndarray:
        return np.isin(np.arange(len(self.paths)), self.faults[:, 0].astype(int))

    def mlp_runs(self) -> list[TrainingRun]:
        """The MLPs' runs: the fault-free run of every path without a fault time."""
        return [_path_run(row) for row in self.paths[~self._faulty_paths()]]

    def rbf_runs(self, n: int) -> list[TrainingRun]:
        """The RBF's runs (other paths than the MLPs', as the book's separate sets): the
        fault-free run of every path with fault times, then a FSJF and an LJF run at every
        joint for every (path, fault time) of :attr:`faults`, :attr:`window` long after it."""
        free = [_path_run(row) for row in self.paths[self._faulty_paths()]]
        faulty = [_path_run(self.paths[int(k)], ActuatorFault(j, mode, float(time)),
                            float(time) + self.window)
                  for k, time in self.faults for mode in ("free", "locked") for j in range(n)]
        return free + faulty

    def held_out_runs(self) -> list[TrainingRun]:
        """The fault-free held-out runs."""
        return [_path_run(row) for row in self.held_out]


@dataclass(frozen=True)
class FdiProblem:
    """The hybrid design, the noise σ (rad and rad/s), the rates α, β, the number of design
    states of the thresholds, the training settings and the simulation."""

    hybrid: hybrid.HybridProblem
    noise_std: float
    false_alarm: float
    missed_isolation: float
    design_states: int
    training: Training
    simulation: SimulationPlan | None = None
    reconfiguration: Reconfiguration | None = None


@dataclass(frozen=True)
class NetworkFit:
    """A trained network, its training-set size, its held-out patterns and error."""

    network: object
    train_size: int
    validation_x: np.ndarray
    validation_y: np.ndarray
    validation_error: float


@dataclass(frozen=True)
class FdiSolution:
    hybrid: hybrid.HybridSolution
    thresholds: ThresholdDesign
    design_q: np.ndarray
    design_qd: np.ndarray
    perceptrons: tuple
    residual_scale: np.ndarray
    rbf: NetworkFit
    training_key: str


# ---------------------------------------------------------------------- spec


def read_fdi_cooperative(spec: Spec) -> FdiProblem:
    """Spec schema (``docs/specs.md``): the ``cooperative_hybrid`` keys without its
    ``simulation``, plus ``detection``, ``training`` and an optional ``simulation``."""
    body = dataclasses.replace(spec, data={k: v for k, v in spec.data.items() if k not in FDI_KEYS})
    design = hybrid.read_cooperative_hybrid(body)
    root = spec.root
    det = root.section("detection")
    noise = det.number("noise_std", min=0.0, strict_min=True, max=0.1, unit="rad, rad/s")
    alpha = det.number("false_alarm", min=0.0, strict_min=True, max=0.5, unit="per sample")
    beta = det.number("missed_isolation", 1e-3, min=0.0, strict_min=True, max=0.5, unit="per sample")
    states = det.integer("design_states", 5, min=1, max=200)
    det.finish()
    tr = root.section("training")
    paths, faults = _read_paths(tr, "paths", design, with_faults=True)
    faulty = len(np.unique(faults[:, 0]))
    if faulty in (0, len(paths)):
        raise tr.error(f"{faulty} of {len(paths)} paths list fault times", "paths",
                       "fault_times on some paths (the RBF's) and not on others (the MLPs')")
    own = np.array([[*design.end, design.duration, design.chain.load.mass]])
    held_out = (np.vstack([own, _read_paths(tr, "held_out", design, with_faults=False)[0]])
                if tr.has("held_out") else own)
    window = tr.number("fault_window", 0.25, min=design.dt, max=10.0, unit="s")
    training = Training(paths, faults, held_out, window, tr.integer("hidden", 10, min=1, max=200),
                        tr.integer("centres_per_class", 3, min=1, max=50),
                        tr.number("delta", 1e-2, min=0.0, strict_min=True, unit="rad/s"),
                        tr.integer("d", 3, min=1, max=1000), tr.integer("seed", 0, min=0))
    tr.finish()
    problem = FdiProblem(design, noise, alpha, beta, states, training,
                         reconfiguration=_read_reconfiguration(root, design))
    simulation = _read_simulation(root, problem)
    root.finish(also_allowed=[k for k in spec.data if k not in FDI_KEYS])
    return dataclasses.replace(problem, simulation=simulation)


def _read_paths(tr, key: str, design: hybrid.HybridProblem, *, with_faults: bool):
    """``training.<key>``: 1 to 50 mappings {end (m, m, deg), duration (s), load_mass (kg,
    default the design's), and with ``with_faults`` fault_times (s, optional)}, as the
    (R, 5) rows of :class:`Training` and the (F, 2) (path, time) faults."""
    items = tr.sections(key, min_count=1)
    if len(items) > 50:
        raise tr.error(f"{len(items)} paths", key, "1 to 50 paths")
    rows, faults = [], []
    for k, path in enumerate(items):
        pose = path.vector("end", 3, unit="m, m, deg")
        end = np.array([pose[0], pose[1], np.deg2rad(pose[2])])
        duration = path.number("duration", min=design.dt, max=10.0, unit="s")
        mass = path.number("load_mass", design.chain.load.mass, min=0.0, strict_min=True,
                           max=100.0, unit="kg")
        if with_faults:
            times = path.vector("fault_times", None, [], unit="s")
            for time in times:
                if not 0.0 < time < duration - design.dt:
                    raise path.error(f"fault time {time:g} s is outside the {duration:g} s run",
                                     "fault_times", "times in (0, duration − dt)")
                faults.append((k, time))
        path.finish()
        try:
            design.chain.configuration(end, design.elbows)
        except ValueError as exc:
            raise path.error(str(exc), "end", "a load pose both arms reach") from None
        rows.append([*end, duration, mass])
    return np.array(rows), np.array(faults, float).reshape(-1, 2)


def _read_reconfiguration(root, design: hybrid.HybridProblem) -> Reconfiguration | None:
    """``reconfiguration``: strategy, duration (s), hold (s), target (m, m, deg; default the
    path's end) and ``fsjf_free`` (the squeeze component of arm A's block left uncontrolled
    after an FSJF: fx, fy or eta)."""
    if not root.has("reconfiguration"):
        root.raw("reconfiguration", None)
        return None
    rc = root.section("reconfiguration")
    strategy = rc.string("strategy", choices=STRATEGIES)
    duration = rc.number("duration", min=0.0, strict_min=True, max=60.0, unit="s")
    hold = rc.number("hold", 0.1, min=0.0, strict_min=True, max=10.0, unit="s")
    target = design.end
    if rc.has("target"):
        pose = rc.vector("target", 3, unit="m, m, deg")
        target = np.array([pose[0], pose[1], np.deg2rad(pose[2])])
    component = rc.string("fsjf_free", "eta", choices=SQUEEZE_COMPONENTS)
    rc.finish()
    try:
        design.chain.configuration(target, design.elbows)
    except ValueError as exc:
        raise rc.error(str(exc), "target", "a load pose both arms reach") from None
    free = np.zeros(K * (design.chain.m - 1), bool)
    free[SQUEEZE_COMPONENTS.index(component)] = True
    return Reconfiguration(strategy, duration, hold, target, free)


def _read_simulation(root, problem: FdiProblem) -> SimulationPlan | None:
    """Case ``nominal`` (noise σ) and either ``fsjf_A1`` (joint A1 free-swinging at
    ``fault_time``) or the named ``cases``, each ``{fault: free | locked | position |
    velocity, joint (1-based), at (s), offset (rad or rad/s, sensor faults)}``, on the design's
    path, the step being the control period."""
    if not root.has("simulation"):
        root.raw("simulation", None)
        return None
    sim = root.section("simulation")
    design = problem.hybrid
    duration = sim.number("duration", design.duration, min=0.0, strict_min=True, unit="s")
    if duration / design.dt > MAX_SIMULATION_STEPS or duration < design.dt:
        raise sim.error(f"duration {duration:g} s is not 1 to {MAX_SIMULATION_STEPS} steps of "
                        f"{design.dt:g} s", "duration")
    chain = design.chain
    if sim.has("cases"):
        listed = sim.section("cases")
        faults = [(name, _read_case_fault(listed.section(name), chain.n, duration))
                  for name in listed.value]
        if not faults:
            raise listed.error("lists no case", None, "a mapping of case names to faults")
    else:
        fault_time = sim.number("fault_time", duration / 2, min=0.0, strict_min=True, unit="s")
        faults = [("fsjf_A1", ActuatorFault(0, "free", fault_time))]
    sim.finish()
    reference = joint_reference(design)
    common = dict(indexes=(), noise_std=problem.noise_std, seed=problem.training.seed)
    cases = [("nominal", Scenario(reference, duration, design.dt, **common))]
    for name, fault in faults:
        kind = dict(faults=(fault,)) if isinstance(fault, ActuatorFault) else dict(sensor_faults=(fault,))
        cases.append((name, Scenario(reference, duration, design.dt, **kind, **common)))
    return SimulationPlan(chain, tuple(cases))


def _read_case_fault(case, n: int, duration: float):
    """One simulated case's fault (:func:`_read_simulation`)."""
    kind = case.string("fault", choices=tuple(CASE_FAULTS))
    joint = case.integer("joint", min=1, max=n) - 1
    time = case.number("at", min=0.0, max=duration, unit="s")
    signal = CASE_FAULTS[kind]
    offset = case.number("offset", min=-10.0, max=10.0, unit="rad or rad/s") if signal else None
    case.finish()
    if signal is None:
        return ActuatorFault(joint, kind, time)
    return SensorFault(joint, signal, time, offset)


# ---------------------------------------------------------------------- solve


def _design_states(problem: FdiProblem):
    d = problem.hybrid
    samples = path_samples(d.chain, d.elbows, d.start, d.end, d.duration, problem.design_states)
    return np.array([s.q for s in samples]), np.array([s.qd for s in samples])


def _fit(fit, x: np.ndarray, y: np.ndarray, seed: int) -> NetworkFit:
    _, valid = validation_split(len(x), seed)
    return NetworkFit(fit.network, fit.train_size, x[valid], y[valid], fit.validation_error)


@dataclass(frozen=True)
class TrainedNetworks:
    """The MLP fits, the RBF input scale r_scale and the RBF fit of one training
    configuration, and that configuration's key (:func:`training_key`)."""

    perceptrons: tuple
    residual_scale: np.ndarray
    rbf: NetworkFit
    key: str


#: Trained networks of this process by :func:`training_key` (the last few configurations).
_TRAINED: dict[str, TrainedNetworks] = {}
_TRAINED_KEEP = 4


def training_key(problem: FdiProblem) -> str:
    """SHA-256 of everything the training reads: the chain (arms, bases, grasps, load,
    Baumgarte gains), the hybrid law's actuation, gains, squeeze settings, period and path
    start, the noise σ and the training settings but the criterion's d and the held-out paths.
    Specs that differ only in their design path, thresholds, reconfiguration or simulation
    share it (the reconfiguration specs of Sect. 8.6)."""
    d, tr = problem.hybrid, problem.training
    chain = d.chain
    arrays = [chain.bases, chain.grasps, [chain.load.mass, chain.load.inertia, *chain.baumgarte],
              d.elbows, d.passive, d.Kp, d.Kv, d.setpoint, d.Ki, d.free, [d.dt, problem.noise_std],
              d.start, tr.paths, tr.faults, [tr.window, tr.hidden, tr.per_class, tr.delta, tr.seed]]
    digest = hashlib.sha256(repr([arm.to_dict() for arm in chain.arms]).encode())
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=float)
        digest.update(repr(a.shape).encode() + a.tobytes())
    return digest.hexdigest()


def train_networks(problem: FdiProblem) -> TrainedNetworks:
    """The MLPs on their paths' runs, then the RBF on its paths' fault-free and faulty runs
    (r_scale the RMS residual of its fault-free ones, residuals of paths the MLPs never
    saw), once per process and :func:`training_key` (a repeated configuration returns the
    networks trained first: the same seeds would give the same weights)."""
    key = training_key(problem)
    if key not in _TRAINED:
        if len(_TRAINED) >= _TRAINED_KEEP:
            del _TRAINED[next(iter(_TRAINED))]
        _TRAINED[key] = _train(problem, key)
    return _TRAINED[key]


def _train(problem: FdiProblem, key: str) -> TrainedNetworks:
    """:func:`train_networks` without the cache."""
    from sklearn.exceptions import ConvergenceWarning

    design, tr, sigma = problem.hybrid, problem.training, problem.noise_std
    n = design.chain.n
    mlp_runs, rbf_runs = tr.mlp_runs(), tr.rbf_runs(n)
    fits = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        patterns = perceptron_patterns([r.chain(design.chain) for r in mlp_runs],
                                       [simulate_run(design, r) for r in mlp_runs])
        for i, (x, y) in enumerate(patterns):
            fits.append(_fit(fit_perceptron(x, y, tr.hidden, tr.seed + i), x, y, tr.seed + i))
    nets = [f.network for f in fits]
    chains = [r.chain(design.chain) for r in rbf_runs]
    results = [simulate_run(design, r) for r in rbf_runs]
    free = [k for k, r in enumerate(rbf_runs) if r.fault is None]
    x, _ = classifier_patterns([chains[k] for k in free], nets, [rbf_runs[k] for k in free],
                               [results[k] for k in free], sigma, np.ones(n), tr.delta, tr.seed)
    scale = np.maximum(np.sqrt(np.mean(x[:, :n] ** 2, axis=0)), 1e-12)
    x, labels = classifier_patterns(chains, nets, rbf_runs, results, sigma, scale, tr.delta, tr.seed)
    rbf = fit_rbf(x, labels, 2 * n + 1, tr.per_class, tr.seed)
    return TrainedNetworks(tuple(fits), scale, _fit(rbf, x, labels, tr.seed), key)


def solve_fdi_cooperative(problem: FdiProblem) -> FdiSolution:
    """Thresholds at the design path's samples, then the networks (:func:`train_networks`)."""
    design, sigma = problem.hybrid, problem.noise_std
    design_q, design_qd = _design_states(problem)
    thresholds = design_thresholds(design.chain, list(zip(design_q, design_qd)), sigma, sigma,
                                   problem.false_alarm, problem.missed_isolation)
    nets = train_networks(problem)
    return FdiSolution(hybrid.solve_cooperative_hybrid(design), thresholds, design_q, design_qd,
                       nets.perceptrons, nets.residual_scale, nets.rbf, nets.key)


# ---------------------------------------------------------------------- certify


def runtime_law(problem: FdiProblem, solution: FdiSolution, design=None):
    """The runtime law of the design (``design``: another ``HybridProblem`` path, default the
    problem's), behind its reconfiguration supervisor when the problem has one."""
    design = design or problem.hybrid
    chain = design.chain
    neural = NeuralDetector(chain, [f.network for f in solution.perceptrons], solution.rbf.network,
                            solution.residual_scale, problem.training.delta, problem.training.d)
    thresholds = KinematicThresholds(**dataclasses.asdict(solution.thresholds))
    law = FdiCooperativeLaw(design.law(), KinematicDetector(chain, thresholds), neural)
    if problem.reconfiguration is None:
        return law
    return ReconfiguringLaw(law, problem.reconfiguration)


@dataclass(frozen=True)
class HeldOutReplay:
    """A held-out path's replays: the RMS prediction error of each MLP on its noise-free
    run (rad/s, as the training's validation error), and the runtime law's logs on it with
    noise σ."""

    mlp_errors: np.ndarray
    logs: dict


def held_out_replays(problem: FdiProblem, solution: FdiSolution) -> list[HeldOutReplay]:
    """Every held-out path (``training.held_out``): the hybrid law's noise-free run → the
    MLPs' residuals (8.13) per arm; the runtime law with noise σ, seed + 1000 + k (no training
    draw) → its logs."""
    design, nets = problem.hybrid, [f.network for f in solution.perceptrons]
    replays = []
    for k, path in enumerate(problem.training.held_out_runs()):
        chain = path.chain(design.chain)
        result = simulate_run(design, path)
        r = residuals(chain, nets, result.q, result.qd, result.tau_command)[1:]
        errors = np.array([np.sqrt(np.mean(r[:, s] ** 2)) for s in chain.slices])
        on_path = run_design(design, path)
        scenario = Scenario(joint_reference(on_path), on_path.duration, on_path.dt, indexes=(),
                            noise_std=problem.noise_std, seed=problem.training.seed + 1000 + k)
        replays.append(HeldOutReplay(errors, run(runtime_law(problem, solution, on_path), chain,
                                                 scenario).logs))
    return replays


#: Largest load position (m) and orientation (rad) error at the end of the reconfigured replay.
REPLAY_POSITION_TOL, REPLAY_ORIENTATION_TOL = 1e-3, np.deg2rad(1.0)


def reconfigured_replay(problem: FdiProblem, solution: FdiSolution):
    """The runtime law on the design path with joint A1 free-swinging at the first training
    fault time (at most half the path), noise σ, seed + 2000, run for the path plus twice the re-planned duration (and
    the hold)."""
    design, plan = problem.hybrid, problem.reconfiguration
    chain = design.chain
    reference = joint_reference(design)
    fault_time = min(float(problem.training.faults[0, 1]), 0.5 * design.duration)
    length = design.duration + plan.hold + 2 * plan.duration
    steps = min(int(np.ceil(length / design.dt)), MAX_SIMULATION_STEPS)
    scenario = Scenario(reference, steps * design.dt, design.dt, indexes=(),
                        faults=(ActuatorFault(0, "free", fault_time),),
                        noise_std=problem.noise_std, seed=problem.training.seed + 2000)
    return run(runtime_law(problem, solution), chain, scenario)


def _certify_reconfiguration(problem: FdiProblem, solution: FdiSolution, cert: Certificate) -> None:
    """A replay with an FSJF (:func:`reconfigured_replay`): the declared class and time as
    figures and, when the law switched, the load at rest on the re-planned target."""
    result = reconfigured_replay(problem, solution)
    chain = problem.hybrid.chain
    declared = np.asarray(result.logs["fdi_fault"])
    k = np.flatnonzero(declared >= 0)
    cert.figures["replay_fsjf_declared_class"] = float(declared[k[0]]) if k.size else -1.0
    cert.figures["replay_fsjf_declared_time"] = float(result.t[k[0]]) if k.size else float("nan")
    if not k.size:
        return
    target = np.array([result.logs[f"load_ref_{c}"][-1] for c in ("x", "y", "phi")])
    error = np.abs(chain.load_pose(result.q[-1]) - target)
    cert.figures["replay_final_position_error"] = float(error[:2].max())
    cert.figures["replay_final_orientation_error"] = float(error[2])
    cert.checks["replay_reconfigured_load_reaches_target"] = bool(
        error[:2].max() < REPLAY_POSITION_TOL and error[2] < REPLAY_ORIENTATION_TOL)


def _certify_held_out(problem: FdiProblem, solution: FdiSolution, cert: Certificate) -> None:
    """The held-out replays (:func:`held_out_replays`): per arm the largest RMS prediction
    error over the paths and its ratio to the training's validation error; no JPF, JVF or
    neural alarm on any path (the count of paths with an alarm a figure); the residual
    ratios to the detection thresholds and the share of samples classed normal."""
    replays = held_out_replays(problem, solution)
    th, normal = solution.thresholds, 2 * problem.hybrid.chain.n
    for i, fit in enumerate(solution.perceptrons):
        worst = max(float(r.mlp_errors[i]) for r in replays)
        cert.figures[f"held_out_mlp{i + 1}_error"] = worst
        cert.figures[f"held_out_mlp{i + 1}_error_ratio"] = worst / max(fit.validation_error, 1e-300)
    alarms = {test: [bool(np.nanmax(r.logs[f"{test}_detected"]) > 0) for r in replays]
              for test in ("jpf", "jvf")}
    alarms["neural"] = [bool(np.nanmax(r.logs["fdi_fault"]) >= 0) for r in replays]
    for test, raised in alarms.items():
        cert.checks[f"held_out_no_{test}_alarm"] = not any(raised)
    cert.figures["held_out_false_alarms"] = float(sum(map(any, zip(*alarms.values()))))
    cert.figures["held_out_jpf_residual_ratio"] = max(
        float(np.nanmax(r.logs["jpf_residual"])) for r in replays) / th.position_detect
    cert.figures["held_out_jvf_residual_ratio"] = max(
        float(np.nanmax(r.logs["jvf_residual"])) for r in replays) / th.velocity_detect
    cert.figures["held_out_normal_class_share"] = min(
        float(np.nanmean(r.logs["fdi_class"] == normal)) for r in replays)


def certify_fdi_cooperative(problem: FdiProblem, solution: FdiSolution) -> Certificate:
    """The checks of the module docstring; figures are the recomputed rates and errors."""
    cert = hybrid.certify_cooperative_hybrid(problem.hybrid, solution.hybrid)
    chain, sigma = problem.hybrid.chain, problem.noise_std
    rates = threshold_rates(chain, list(zip(solution.design_q, solution.design_qd)), sigma, sigma,
                            solution.thresholds)
    alpha, beta = problem.false_alarm, problem.missed_isolation
    for name in ("position", "velocity"):
        fa, mi = getattr(rates, f"{name}_false_alarm"), getattr(rates, f"{name}_missed_isolation")
        cert.figures[f"{name}_false_alarm_rate"] = fa
        cert.figures[f"{name}_missed_isolation_rate"] = mi
        cert.checks[f"{name}_false_alarm_rate_is_alpha"] = abs(fa - alpha) <= 1e-4 * alpha
        cert.checks[f"{name}_missed_isolation_rate_is_beta"] = abs(mi - beta) <= 1e-4 * beta
    for i, fit in enumerate(solution.perceptrons):
        error = float(np.sqrt(np.mean((fit.network(fit.validation_x) - fit.validation_y) ** 2)))
        trivial = float(np.sqrt(np.mean((fit.validation_y - fit.validation_y.mean(axis=0)) ** 2)))
        cert.figures[f"mlp{i + 1}_validation_error"] = error
        cert.figures[f"mlp{i + 1}_error_ratio"] = error / max(trivial, 1e-300)
        cert.checks[f"mlp{i + 1}_validation_error_as_trained"] = \
            abs(error - fit.validation_error) <= RATE_RTOL * max(error, 1e-300)
        cert.checks[f"mlp{i + 1}_beats_constant_prediction"] = error < 0.5 * trivial
    rbf = solution.rbf
    accuracy = float(np.mean(np.argmax(rbf.network(rbf.validation_x), axis=1) == rbf.validation_y))
    cert.figures["rbf_validation_error"] = 1.0 - accuracy
    cert.checks["rbf_validation_error_as_trained"] = abs(1.0 - accuracy - rbf.validation_error) < 1e-12
    _certify_held_out(problem, solution, cert)
    if problem.reconfiguration is not None:
        _certify_reconfiguration(problem, solution, cert)
    return cert


# ---------------------------------------------------------------------- storage


def store_fdi_cooperative(problem: FdiProblem, solution: FdiSolution, root: Group) -> None:
    """The hybrid design as ``cooperative_hybrid`` stores it; the settings under /problem/fdi
    and the thresholds, design states and networks under /solution/fdi."""
    hybrid.store_cooperative_hybrid(problem.hybrid, solution.hybrid, root)
    tr = problem.training
    p = root.get("problem").group("fdi")
    p.items.update(training_paths=np.asarray(tr.paths, float),
                   training_faults=np.asarray(tr.faults, float),
                   held_out_paths=np.asarray(tr.held_out, float))
    p.attrs.update(noise_std=float(problem.noise_std), false_alarm=float(problem.false_alarm),
                   missed_isolation=float(problem.missed_isolation), delta=float(tr.delta),
                   d=int(tr.d), fault_window=float(tr.window), hidden=int(tr.hidden),
                   centres_per_class=int(tr.per_class), seed=int(tr.seed))
    plan = problem.reconfiguration
    if plan is not None:
        g = root.get("problem").group("reconfiguration")
        g.attrs.update(strategy=plan.strategy, duration=float(plan.duration), hold=float(plan.hold))
        g.items.update(target=np.asarray(plan.target, float), fsjf_free=np.asarray(plan.fsjf_free, bool))
    s = root.get("solution").group("fdi")
    th = solution.thresholds
    s.items.update(thresholds=np.array([th.position_detect, th.position_isolate,
                                        th.velocity_detect, th.velocity_isolate]),
                   design_q=solution.design_q, design_qd=solution.design_qd,
                   residual_scale=solution.residual_scale)
    s.attrs["training_key"] = solution.training_key
    for i, fit in enumerate(solution.perceptrons):
        g = s.group(f"mlp{i + 1}")
        g.items.update({name: np.asarray(getattr(fit.network, name), float) for name in PERCEPTRON_FIELDS})
        g.items.update(validation_x=fit.validation_x, validation_y=fit.validation_y)
        g.attrs.update(train_size=int(fit.train_size), validation_error=float(fit.validation_error))
    g = s.group("rbf")
    g.items.update({name: np.asarray(getattr(solution.rbf.network, name), float) for name in RBF_FIELDS})
    g.items.update(validation_x=solution.rbf.validation_x,
                   validation_labels=np.asarray(solution.rbf.validation_y, np.int64))
    g.attrs.update(train_size=int(solution.rbf.train_size),
                   validation_size=int(len(solution.rbf.validation_y)),
                   validation_error=float(solution.rbf.validation_error))


def load_fdi_cooperative(artifact: Artifact) -> tuple[FdiProblem, FdiSolution]:
    """Problem and solution back from an ``fdi_cooperative`` artifact (no simulation plan)."""
    layout = LAYOUTS["fdi_cooperative"]
    layout.check(artifact.root)
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    attr = lambda name: layout.attr(artifact, "problem/fdi", name)        # noqa: E731
    hybrid_problem, hybrid_solution = _load_hybrid(artifact, layout)
    training = Training(get("problem/fdi/training_paths"), get("problem/fdi/training_faults"),
                        get("problem/fdi/held_out_paths"), float(attr("fault_window")),
                        int(attr("hidden")),
                        int(attr("centres_per_class")), float(attr("delta")), int(attr("d")),
                        int(attr("seed")))
    design_q, design_qd = get("solution/fdi/design_q"), get("solution/fdi/design_qd")
    plan = None
    if artifact.root.has("problem/reconfiguration"):
        g = "problem/reconfiguration"
        plan = Reconfiguration(str(layout.attr(artifact, g, "strategy")),
                               float(layout.attr(artifact, g, "duration")),
                               float(layout.attr(artifact, g, "hold")), get(f"{g}/target"),
                               get(f"{g}/fsjf_free"))
    problem = FdiProblem(hybrid_problem, float(attr("noise_std")), float(attr("false_alarm")),
                         float(attr("missed_isolation")), len(design_q), training,
                         reconfiguration=plan)
    fits = []
    for i in range(hybrid_problem.chain.m):
        g = f"solution/fdi/mlp{i + 1}"
        fits.append(NetworkFit(Perceptron(*(get(f"{g}/{n}") for n in PERCEPTRON_FIELDS)),
                               int(layout.attr(artifact, g, "train_size")),
                               get(f"{g}/validation_x"), get(f"{g}/validation_y"),
                               float(layout.attr(artifact, g, "validation_error"))))
    g = "solution/fdi/rbf"
    rbf = NetworkFit(RadialBasisNetwork(*(get(f"{g}/{n}") for n in RBF_FIELDS)),
                     int(layout.attr(artifact, g, "train_size")), get(f"{g}/validation_x"),
                     get(f"{g}/validation_labels"), float(layout.attr(artifact, g, "validation_error")))
    th = ThresholdDesign(*(float(v) for v in get("solution/fdi/thresholds")))
    return problem, FdiSolution(hybrid_solution, th, design_q, design_qd, tuple(fits),
                                get("solution/fdi/residual_scale"), rbf,
                                str(layout.attr(artifact, "solution/fdi", "training_key")))


def _load_hybrid(artifact: Artifact, layout):
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    problem = hybrid.HybridProblem(
        robot_from_group(artifact.root.get("problem/robot")),
        tuple(int(e) for e in get("problem/elbows")), get("problem/passive"), get("problem/Kp"),
        get("problem/Kv"), get("problem/squeeze_setpoint"), get("problem/Ki"),
        get("problem/squeeze_free"), float(layout.attr(artifact, "problem", "dt")),
        get("problem/path_start"), get("problem/path_end"),
        float(layout.attr(artifact, "problem", "path_duration")))
    solution = hybrid.HybridSolution(get("solution/times"), get("solution/rank_ratio"),
                                     get("solution/squeeze_ratio"))
    return problem, solution


def summary_fdi_cooperative(problem: FdiProblem, solution: FdiSolution, cert: Certificate) -> str:
    """One line: the thresholds and the networks' validation errors."""
    th = solution.thresholds
    errors = ", ".join(f"{f.validation_error:.3g}" for f in solution.perceptrons)
    return (f"FDI {problem.hybrid.configuration}: γ_p1 {th.position_detect:.3g}, γ_v1 "
            f"{th.velocity_detect:.3g}; MLP validation RMS {errors} rad/s; RBF validation "
            f"error {solution.rbf.validation_error:.3f}")
