"""What the designs of cooperative arms on the reduced model (Sects. 9.4–9.8) share: the
``cooperative_game`` and ``cooperative_lpv`` kinds (``synth.methods.cooperative_robust``) and
``cooperative_neural`` (``synth.methods.cooperative_neural``).

Plain helpers: the spec of the closed chain, its passive joints, the squeeze control
(9.14)–(9.17), the load path (the straight line of Sect. 9.7 or the arc of Sect. 9.8) and
the simulation with the disturbances of Sect. 9.7.2; the certificate of the runtime law on
the constrained dynamics; the indexes of Tables 9.2–9.3 (L2[x̃] of the load error, E[τ] and
E[h_os]); the /problem entries the kinds store.

The law check (:func:`certify_law`).  At path samples, the chain is put on the constraint
manifold at the desired pose plus a probe error (:data:`PROBE_ERROR`, :data:`PROBE_RATE`)
and the law's torques are applied to the closed chain's constrained dynamics
(``ClosedChain.constrained_motion``, Lagrange multipliers, independent of the reduced
model the law uses): the motion torque must produce the load acceleration the law commands,
a probe squeeze command (:data:`PROBE_SQUEEZE`) must change the squeeze forces by exactly
E γ_s without moving anything, the passive joints must get exactly zero torque, and the
realized acceleration must satisfy the design's error system (``error_residual``, the kind's
restatement of (9.20) or (9.22)).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from runtime.artifact import Artifact, Group
from runtime.indexes import l2_error, torque_effort
from runtime.laws.cooperative_control import SQUEEZE_COMPONENTS, configuration_name
from runtime.laws.cooperative_path import ArcPath
from runtime.laws.cooperative_robust import CooperativeRobustLaw, load_space_model
from runtime.robots.closed_chain import K, ClosedChain
from runtime.sim import Scenario
from runtime.stored import robot_from_group, robot_to_group
from runtime.trajectory import QuinticTrajectory
from synth.problems.cooperative import LOADS, elbows, path_samples, preset_load, two_uarms
from synth.problems.cooperative_hybrid import read_passive, read_squeeze, load_series
from synth.scenario_spec import MAX_SIMULATION_STEPS, SimulationPlan, read_disturbance
from synth.spec import Section
from synth.verify import Certificate

#: Path samples of the law check.
CHECK_SAMPLES = 21
#: Accepted relative mismatch of the law check (the acceptance of the assignment: 1e-8).
CHECK_RTOL = 1e-8
#: Probe load error (m, m, rad), its rate (m/s, m/s, rad/s) and squeeze command (N, N, N m).
PROBE_ERROR = np.array([0.004, -0.003, 0.02])
PROBE_RATE = np.array([-0.01, 0.02, 0.05])
PROBE_SQUEEZE = np.array([0.3, -0.2, 0.01])
#: Time step (s) of the central difference of M̄ along the motion in the skew check.
SKEW_STEP = 1e-4
#: Accepted ‖N + Nᵀ‖/‖N‖ of N = Ṁ̄ − 2C̄ (central differences of step SKEW_STEP).
SKEW_RTOL = 1e-6


@dataclass(frozen=True)
class ReducedSetup:
    """The closed chain, actuation, squeeze control, load path and simulation of a design.

    Attributes
    ----------
    chain : ClosedChain
    elbows : tuple of int
    passive : numpy.ndarray of bool, shape (n,)
    setpoint, Ki : numpy.ndarray, shape (3,)
        Γ_sc^d (N, N, N m) and K_i (1/s) of (9.14)/(9.16); zero at free components.
    free : numpy.ndarray of bool, shape (3,)
        Squeeze components solved from the passive joints' constraints (9.15).
    dt : float
        Control period (s).
    start, end : numpy.ndarray, shape (3,)
        Load poses (m, m, rad) of the quintic path of ``duration`` s.
    simulation : SimulationPlan or None
    """

    chain: ClosedChain
    elbows: tuple
    passive: np.ndarray
    setpoint: np.ndarray
    Ki: np.ndarray
    free: np.ndarray
    dt: float
    start: np.ndarray
    end: np.ndarray
    duration: float
    simulation: SimulationPlan | None = None

    def path(self) -> QuinticTrajectory:
        """x_o^d(t), the quintic of Sect. 9.7.2."""
        return QuinticTrajectory(self.start, self.end, np.full(K, self.duration))

    def law(self, motion) -> CooperativeRobustLaw:
        """The runtime law with the motion law ``motion`` on the design's chain."""
        return CooperativeRobustLaw(self.chain, self.passive, motion, self.path(), self.dt,
                                    self.setpoint, self.Ki, self.free)

    @property
    def configuration(self) -> str:
        return configuration_name(self.chain, self.passive)


@dataclass(frozen=True)
class ArcSetup(ReducedSetup):
    """The reduced setup with the arc path of Sect. 9.8 (center (m), radius (m))."""

    center: np.ndarray = None
    radius: float = 0.0

    def path(self) -> ArcPath:
        """x_o^d(t) on the arc (``runtime.laws.cooperative_path.ArcPath``)."""
        return ArcPath(self.start, self.end, self.duration, self.center, self.radius)


def on_arc(setup: ReducedSetup, center, radius: float) -> ArcSetup:
    """``setup`` with its straight line replaced by the arc of ``center``, ``radius``."""
    fields = {f.name: getattr(setup, f.name) for f in dataclasses.fields(ReducedSetup)}
    return ArcSetup(**fields, center=np.array(center, float), radius=float(radius))


#: Largest accepted distance (m) of the arc's pose at t = 0 from ``path.start`` (where the
#: simulation starts): the book's x_o(0) lies 0.91 mm off its arc.
ARC_START_TOL = 5e-3


# ---------------------------------------------------------------------- spec


def _pose(section: Section, key: str) -> np.ndarray:
    pose = section.vector(key, 3, unit="m, m, deg")
    return np.array([pose[0], pose[1], np.deg2rad(pose[2])])


def read_setup(root: Section) -> ReducedSetup:
    """``kind``, ``name``, ``description``; ``system`` (``load``, ``gravity``), ``passive``,
    ``control`` (``dt``, ``squeeze``), ``path``, the optional ``arc`` of Sect. 9.8 (then the
    setup is an :class:`ArcSetup`) and ``simulation`` (``docs/specs.md``).  The
    caller reads its own design section and finishes ``root``."""
    root.string("kind")
    root.string("name")
    root.raw("description", "")
    system = root.section("system")
    chain = two_uarms(preset_load(system.string("load", choices=LOADS)),
                      gravity=system.number("gravity", 0.0, min=0.0, unit="m/s^2"))
    system.finish()
    passive = read_passive(root, chain)
    control = root.section("control")
    dt = control.number("dt", 2e-3, min=1e-5, max=0.1, unit="s")
    setpoint, Ki, free = read_squeeze(control, chain, passive)
    control.finish()
    path = root.section("path")
    start, end = _pose(path, "start"), _pose(path, "end")
    duration = path.number("duration", min=0.0, strict_min=True, max=1e3, unit="s")
    path.finish()
    setup = ReducedSetup(chain, elbows(), passive, setpoint, Ki, free, dt, start, end, duration)
    if root.has("arc"):
        setup = _read_arc(root, setup)
    else:
        root.raw("arc", None)
        try:
            path_samples(chain, setup.elbows, start, end, duration, CHECK_SAMPLES)
        except ValueError as exc:
            raise root.error(str(exc), "path", "a load path both arms reach") from None
    return dataclasses.replace(setup, simulation=_read_simulation(root, setup))


def _read_arc(root: Section, setup: ReducedSetup) -> ArcSetup:
    """The optional ``arc`` (``center`` (m), ``radius`` (m)) of Sect. 9.8: the load path runs
    on it from ``path.start`` to ``path.end``, which must lie on its upper half."""
    arc = root.section("arc")
    center = arc.vector("center", 2, unit="m")
    radius = arc.number("radius", min=0.0, strict_min=True, unit="m")
    arc.finish()
    try:
        setup = on_arc(setup, center, radius)
        pose0 = setup.path()(0.0)[0]
        probe_states(setup)
    except ValueError as exc:
        raise root.error(str(exc), "arc", "an arc both arms reach through start and end") from None
    if np.abs(pose0[:2] - setup.start[:2]).max() > ARC_START_TOL:
        raise root.error(f"the arc starts at {pose0[:2].round(4).tolist()} m, more than "
                         f"{1e3 * ARC_START_TOL:g} mm from path.start", "path")
    return setup


def _read_simulation(root: Section, setup: ReducedSetup) -> SimulationPlan | None:
    """One case, ``nominal``: the design's chain starting at rest on the path's start, the
    passive joints free, and an optional joint-torque ``disturbance`` (6 entries, q = [q_A; q_B])."""
    if not root.has("simulation"):
        root.raw("simulation", None)
        return None
    sim = root.section("simulation")
    dt = sim.number("dt", 1e-3, min=1e-6, max=0.1, unit="s")
    duration = sim.number("duration", setup.duration, min=0.0, strict_min=True, unit="s")
    n = setup.chain.n
    disturbance = read_disturbance(sim.section("disturbance"), n) if sim.has("disturbance") else None
    sim.finish()
    ratio = setup.dt / dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise root.error(f"control dt {setup.dt:g} s is not a multiple of the simulation dt "
                         f"{dt:g} s", "simulation")
    if duration / dt > MAX_SIMULATION_STEPS or duration < dt:
        raise sim.error(f"duration {duration:g} s is not 1 to {MAX_SIMULATION_STEPS} steps of "
                        f"{dt:g} s", "duration")
    q0 = setup.chain.configuration(setup.start, setup.elbows)
    qf = setup.chain.configuration(setup.end, setup.elbows)
    reference = QuinticTrajectory(q0, qf, np.full(n, setup.duration))
    letters = "".join("P" if p else "A" for p in setup.passive)
    scenario = Scenario(reference, duration, dt, disturbance,
                        index_horizon=min(setup.duration, duration), initial_configuration=letters,
                        indexes=("E_tau",))
    return SimulationPlan(setup.chain, (("nominal", scenario),))


# ---------------------------------------------------------------------- certificate


@dataclass(frozen=True)
class ProbeState:
    """The chain on the manifold at a path sample plus the probe error."""

    time: float
    q: np.ndarray
    qd: np.ndarray


def probe_states(setup: ReducedSetup, count: int = CHECK_SAMPLES) -> list[ProbeState]:
    """The joint states of :data:`PROBE_ERROR`, :data:`PROBE_RATE` off the path at ``count``
    equally spaced times (closed kinematics (7.1) and q̇_i = D_i⁻¹ ẋ_o)."""
    path, states = setup.path(), []
    for t in np.linspace(0.0, setup.duration, count):
        pose, rate, _ = path(float(t))
        q = setup.chain.configuration(pose + PROBE_ERROR, setup.elbows)
        qd, _ = setup.chain.joint_motion(q, rate + PROBE_RATE, np.zeros(K))
        states.append(ProbeState(float(t), q, qd))
    return states


def certify_law(setup: ReducedSetup, law: CooperativeRobustLaw, cert: Certificate,
                error_residual: Callable) -> None:
    """Add the law checks of the module docstring to ``cert``.

    ``error_residual(model, error, rate_error, desired, acceleration)`` returns the residual
    of the design's error system for the realized load ``acceleration`` (relative units)."""
    chain, passive = setup.chain, setup.passive
    controlled = ~setup.free
    worst = dict(acceleration=0.0, error_system=0.0, squeeze=0.0, squeeze_motion=0.0,
                 setpoint=0.0, passive=0.0)
    path = setup.path()
    for state in probe_states(setup):
        terms = law.terms(state.time, state.q, state.qd, PROBE_SQUEEZE[controlled])
        moved = chain.constrained_motion(state.q, state.qd, terms.motion)
        squeezed = chain.constrained_motion(state.q, state.qd, terms.total)
        scale = max(1.0, np.abs(terms.load_acceleration).max())
        worst["acceleration"] = max(worst["acceleration"], np.abs(
            moved.load_acceleration - terms.load_acceleration).max() / scale)
        model = load_space_model(chain, state.q, state.qd)
        desired = path(state.time)
        worst["error_system"] = max(worst["error_system"], error_residual(
            model, model.pose - desired[0], model.rate - desired[1], desired,
            moved.load_acceleration))
        change = (chain.squeeze(state.q, squeezed.wrenches).squeeze
                  - chain.squeeze(state.q, moved.wrenches).squeeze)[:-1].ravel()
        size = max(1.0, np.abs(terms.gamma).max())
        worst["squeeze"] = max(worst["squeeze"], np.abs(change - terms.gamma).max() / size)
        worst["squeeze_motion"] = max(worst["squeeze_motion"], np.abs(
            squeezed.load_acceleration - moved.load_acceleration).max() / scale)
        worst["setpoint"] = max(worst["setpoint"], np.abs(
            terms.gamma[controlled] - PROBE_SQUEEZE[controlled]).max(initial=0.0))
        worst["passive"] = max(worst["passive"], np.abs(terms.total[passive]).max(initial=0.0))
    cert.checks["load_acceleration_realized"] = worst["acceleration"] <= CHECK_RTOL
    cert.checks["error_system_realized"] = worst["error_system"] <= CHECK_RTOL
    cert.checks["squeeze_torque_exact"] = worst["squeeze"] <= CHECK_RTOL
    cert.checks["squeeze_moves_nothing"] = worst["squeeze_motion"] <= CHECK_RTOL
    cert.checks["squeeze_setpoint_commanded"] = worst["setpoint"] <= CHECK_RTOL
    cert.checks["passive_torque_zero"] = worst["passive"] == 0.0
    for key, value in worst.items():
        cert.figures[f"{key}_residual"] = float(value)


def skew_residual(setup: ReducedSetup) -> float:
    """max over the probe states of ‖N + Nᵀ‖/‖N‖, N = Ṁ̄ − 2C̄ (Ṁ̄ by central differences
    of M̄ at the poses x_o ± h ẋ_o): the property of C̄ the H∞ argument of Chap. 3 uses."""
    chain, worst = setup.chain, 0.0
    for state in probe_states(setup):
        model = load_space_model(chain, state.q, state.qd)
        masses = []
        for sign in (1.0, -1.0):
            q = chain.configuration(model.pose + sign * SKEW_STEP * model.rate, setup.elbows)
            masses.append(load_space_model(chain, q, np.zeros(chain.n)).mass)
        N = (masses[0] - masses[1]) / (2 * SKEW_STEP) - 2 * model.coriolis
        worst = max(worst, float(np.linalg.norm(N + N.T) / np.linalg.norm(N)))
    return worst


# ---------------------------------------------------------------------- indexes


def reduced_indexes(setup: ReducedSetup, plant: ClosedChain, result) -> dict:
    """The indexes of Tables 9.2–9.3 over t_r = the path duration: ``L2`` = L2[x̃] of the
    load error x̃ = [x_o − x_o^d; ẋ_o − ẋ_o^d] (Eq. 2.23 on the load, m and rad), ``E_tau``
    (N m s, Eq. 2.24) and ``E_hos`` = Σ_i ∫ |h_os,i| dt over the n m components of h_os
    (N s, Sect. 9.7.2); and the largest position (m) and orientation (deg) errors, the final
    squeeze error of the controlled components and the largest closure error."""
    series = load_series(plant, setup.path(), result.t, result.q, result.qd, result.tau)
    error = series.pose - series.pose_ref
    horizon = min(setup.duration, float(result.t[-1]))
    blocks = series.squeeze.reshape(len(series.t), plant.m - 1, K)
    h_os = np.concatenate([blocks, -blocks.sum(axis=1, keepdims=True)], axis=1).reshape(len(series.t), -1)
    controlled = ~setup.free
    final = np.abs(series.squeeze[-1, controlled] - setup.setpoint[controlled])
    return {
        "L2": l2_error(series.t, np.hstack([error, series.rate - series.rate_ref]), horizon),
        "E_tau": torque_effort(result.t, result.tau, horizon),
        "E_hos": torque_effort(series.t, h_os, horizon),
        "max_position_error_m": float(np.hypot(error[:, 0], error[:, 1]).max()),
        "max_orientation_error_deg": float(np.rad2deg(np.abs(error[:, 2]).max())),
        "final_squeeze_error": float(final.max(initial=0.0)),
        "max_closure_error": float(series.closure.max()),
    }


# ---------------------------------------------------------------------- storage


def store_setup(setup: ReducedSetup, root: Group) -> Group:
    """The chain, actuation, squeeze control and path (with the arc of an :class:`ArcSetup`)
    under /problem (returned)."""
    p = root.group("problem")
    p.items["robot"] = robot_to_group(setup.chain)
    p.items["elbows"] = np.array(setup.elbows, np.int64)
    p.items["passive"] = np.array(setup.passive, bool)
    p.items.update(squeeze_setpoint=setup.setpoint, Ki=setup.Ki,
                   squeeze_free=np.array(setup.free, bool), path_start=setup.start,
                   path_end=setup.end)
    p.attrs.update(dt=float(setup.dt), path_duration=float(setup.duration))
    if isinstance(setup, ArcSetup):
        p.items["arc_center"] = setup.center
        p.attrs["arc_radius"] = float(setup.radius)
    return p


def load_setup(artifact: Artifact, layout) -> ReducedSetup:
    """The :class:`ReducedSetup` (an :class:`ArcSetup` if the arc is stored) of an artifact of
    ``layout`` (checked by the caller), without its simulation."""
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    setup = ReducedSetup(robot_from_group(artifact.root.get("problem/robot")),
                         tuple(int(e) for e in get("problem/elbows")), get("problem/passive"),
                         get("problem/squeeze_setpoint"), get("problem/Ki"),
                         get("problem/squeeze_free"), float(layout.attr(artifact, "problem", "dt")),
                         get("problem/path_start"), get("problem/path_end"),
                         float(layout.attr(artifact, "problem", "path_duration")))
    if artifact.root.has("problem/arc_center"):
        setup = on_arc(setup, get("problem/arc_center"),
                       float(layout.attr(artifact, "problem", "arc_radius")))
    return setup


def controlled_names(setup: ReducedSetup) -> list[str]:
    """The controlled squeeze components' names (``fx``, ``fy``, ``eta``)."""
    return [c for c, f in zip(SQUEEZE_COMPONENTS, setup.free) if not f]
