"""Design-time data of the FDI networks (Sect. 8.4.2): simulated training runs of the closed
chain under the hybrid law, the MLP patterns of Eq. (8.11), the residuals (8.13) and the
labelled RBF patterns.

- Runs: a load path (end pose, duration) from the design's start, the load's mass (the
  plant's and the controller's model, the inertia scaled with it: the same geometry), and an
  optional actuator fault.
- MLP patterns: the fault-free runs' true (q, q̇, τ_command, h) at t against q̇(t+Δt) − q̇(t),
  h the end-effector forces of the run's own chain (what force sensors measure).
- RBF patterns: the faulty runs (a free-swinging and a locked fault at every joint, at the
  training fault times, each run stopped a window after its fault) and the fault-free runs, the measured readings with seeded Gaussian noise
  σ added; residuals r of the trained MLPs (8.13), the input [r / r_scale; ζ]; samples after
  the fault carry its class (0..n−1 FSJF, n..2n−1 LJF), all others class 2n (normal).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from runtime.detectors import arm_inputs
from runtime.events import ActuatorFault
from runtime.robots.closed_chain import ClosedChain, RigidLoad
from runtime.sim import Result, Scenario, run
from runtime.trajectory import QuinticTrajectory


@dataclass(frozen=True)
class TrainingRun:
    """One simulated run: the load path's end pose (m, m, rad) from the design's start, the
    path's duration (s), the actuator fault (None: fault-free), the load's mass (kg; None:
    the design's) and the simulated length (s; None: the path's duration)."""

    end: np.ndarray
    duration: float
    fault: ActuatorFault | None = None
    load_mass: float | None = None
    length: float | None = None

    def chain(self, design_chain: ClosedChain) -> ClosedChain:
        """The run's chain: the design's with :attr:`load_mass` (:func:`with_load_mass`)."""
        return design_chain if self.load_mass is None else with_load_mass(design_chain, self.load_mass)


def with_load_mass(chain: ClosedChain, mass: float) -> ClosedChain:
    """``chain`` holding a load of ``mass`` kg of the same geometry (inertia scaled with the
    mass); ``chain`` itself when the mass is its own."""
    if mass == chain.load.mass:
        return chain
    load = RigidLoad(mass, chain.load.inertia * mass / chain.load.mass)
    return ClosedChain(chain.arms, chain.bases, chain.grasps, load, chain.baumgarte)


def fault_class(fault: ActuatorFault | None, n: int) -> int:
    """0..n−1 FSJF at that joint, n..2n−1 LJF, 2n normal."""
    if fault is None:
        return 2 * n
    return fault.joint + (n if fault.type == "locked" else 0)


def joint_reference(design) -> QuinticTrajectory:
    """The joint-space quintic of a ``HybridProblem``'s load path: from the closed kinematics
    at its start to those at its end in its duration (every joint)."""
    chain = design.chain
    return QuinticTrajectory(chain.configuration(design.start, design.elbows),
                             chain.configuration(design.end, design.elbows),
                             np.full(chain.n, design.duration))


def run_design(hybrid, run_spec: TrainingRun):
    """The ``HybridProblem`` ``hybrid`` on ``run_spec``'s path and chain."""
    return dataclasses.replace(hybrid, chain=run_spec.chain(hybrid.chain),
                               end=np.asarray(run_spec.end, float), duration=float(run_spec.duration))


def simulate_run(hybrid, run_spec: TrainingRun) -> Result:
    """The hybrid design ``hybrid`` (a ``HybridProblem``) driven along ``run_spec``'s path on
    its chain, the law's model the same chain (locks keep the closure,
    ``ClosedChain.constrained_dynamics``), control period = step."""
    design = run_design(hybrid, run_spec)
    chain = design.chain
    faults = () if run_spec.fault is None else (run_spec.fault,)
    length = design.duration if run_spec.length is None else min(run_spec.length, design.duration)
    scenario = Scenario(joint_reference(design), length, design.dt, indexes=(), faults=faults)
    return run(design.law(), chain, scenario)


def perceptron_patterns(chains, results) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per arm (x, y) of Eq. (8.11) from fault-free ``results`` on their ``chains``:
    x = [q_i, q̇_i, τ_i, h_i](t), y = q̇_i(t+Δt) − q̇_i(t)."""
    per_arm = [([], []) for _ in range(chains[0].m)]
    for chain, result in zip(chains, results):
        for k in range(len(result.t) - 1):
            q, qd, tau = result.q[k], result.qd[k], result.tau_command[k]
            wrenches = chain.constrained_motion(q, qd, tau).wrenches
            for i, s in enumerate(chain.slices):
                per_arm[i][0].append(arm_inputs(q[s], qd[s], tau[s], wrenches[i]))
                per_arm[i][1].append(result.qd[k + 1, s] - qd[s])
    return [(np.array(x), np.array(y)) for x, y in per_arm]


def residuals(chain: ClosedChain, perceptrons, q, qd, tau) -> np.ndarray:
    """r(t_k) = q̇(t_k) − q̂̇(t_k) (8.13) along a run, the prediction (8.12) made at t_{k−1};
    r(t_0) = 0 (what ``runtime.detectors.NeuralDetector`` computes online)."""
    out = np.zeros_like(np.asarray(qd, float))
    for k in range(1, len(q)):
        wrenches = chain.constrained_motion(q[k - 1], qd[k - 1], tau[k - 1]).wrenches
        predicted = np.concatenate([qd[k - 1, s] + net(arm_inputs(q[k - 1, s], qd[k - 1, s],
                                                                  tau[k - 1, s], wrenches[i]))
                                    for i, (s, net) in enumerate(zip(chain.slices, perceptrons))])
        out[k] = qd[k] - predicted
    return out


def noisy(result: Result, sigma: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The run's readings with seeded N(0, σ²) noise on every q and q̇ sample."""
    rng = np.random.default_rng(seed)
    return (result.q + rng.normal(0.0, sigma, result.q.shape),
            result.qd + rng.normal(0.0, sigma, result.qd.shape))


def classifier_patterns(chains, perceptrons, runs, results, sigma: float,
                        residual_scale: np.ndarray, delta: float, seed: int):
    """The labelled RBF patterns [r / r_scale; ζ] of every run on its chain (module docstring)."""
    x, labels = [], []
    for number, (chain, spec, result) in enumerate(zip(chains, runs, results)):
        q, qd = noisy(result, sigma, seed + number)
        r = residuals(chain, perceptrons, q, qd, result.tau_command)
        zeta = (np.abs(qd) < delta).astype(float)
        label = np.full(len(q), 2 * chain.n)
        if spec.fault is not None:
            label[result.t >= spec.fault.time - 1e-12] = fault_class(spec.fault, chain.n)
        x.append(np.hstack([r / residual_scale, zeta])[1:])
        labels.append(label[1:])
    return np.vstack(x), np.concatenate(labels)

