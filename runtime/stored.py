"""Model objects stored in artifacts (robots, scenarios) and read back, validated."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Group
from runtime.errors import ArtifactError, ExpressionError
from runtime.events import ActuatorFault, BrakeCommand, Condition
from runtime.modes import MarkovModes
from runtime.disturbance import SHAPES
from runtime.robots import robot_from_group, robot_to_group
from runtime.sim import Result, Scenario
from runtime.trajectory import QuinticTrajectory, ViaPointTrajectory


def scenario_to_group(scenario: Scenario) -> Group:
    """The scenario's numbers: reference, disturbance, faults, brakes and modes as subgroups,
    settings as attributes."""
    group = Group(attrs={"dt": scenario.dt, "duration": scenario.duration,
                         "index_horizon": scenario.index_horizon, "noise_std": scenario.noise_std,
                         "seed": scenario.seed, "detection_delay": scenario.detection_delay},
                  items={"reference": _reference_to_group(scenario.reference),
                         "indexes": tuple(scenario.indexes)})
    if scenario.initial_configuration is not None:
        group.attrs["initial_configuration"] = scenario.initial_configuration
    if scenario.initial_locked:
        group.items["initial_locked"] = np.array(scenario.initial_locked, np.int64)
    dist = scenario.disturbance
    if dist is not None:
        shape = next(name for name, cls in SHAPES.items() if isinstance(dist, cls))
        group.items["disturbance"] = Group(attrs={"shape": shape},
                                           items={k: np.asarray(v, float) for k, v in vars(dist).items()})
    if scenario.faults:
        group.items["faults"] = Group(items={
            "joint": np.array([f.joint for f in scenario.faults], np.int64),
            "type": tuple(f.type for f in scenario.faults),
            "time": np.array([np.nan if f.time is None else f.time for f in scenario.faults]),
            "condition": tuple("" if f.condition is None else f.condition.text for f in scenario.faults)})
    if scenario.brake_commands:
        group.items["brake_commands"] = Group(items={
            "joint": np.array([b.joint for b in scenario.brake_commands], np.int64),
            "time": np.array([b.time for b in scenario.brake_commands]),
            "engage": np.array([b.engage for b in scenario.brake_commands], bool)})
    if scenario.modes is not None:
        m = scenario.modes
        group.items["modes"] = Group({"period": m.period, "initial": m.initial, "seed": m.seed},
                                     {"P": m.P, **({"configurations": m.configurations}
                                                   if m.configurations else {})})
    return group


def _reference_to_group(reference) -> Group:
    if isinstance(reference, QuinticTrajectory):
        return Group({"type": "quintic"}, {"q0": reference.q0, "qf": reference.qf, "T": reference.T})
    return Group({"type": "via_points"}, {"times": reference.times, "positions": reference.positions,
                                           "velocities": reference.velocities})


def _reference_from_group(group: Group):
    kind = group.attrs["type"]
    if kind == "quintic":
        return QuinticTrajectory(group.items["q0"], group.items["qf"], group.items["T"])
    if kind == "via_points":
        return ViaPointTrajectory(group.items["times"], group.items["positions"], group.items["velocities"])
    raise ValueError(f"unknown reference type {kind!r}")


def scenario_from_group(group: Group) -> Scenario:
    """The Scenario stored by :func:`scenario_to_group`; ArtifactError if anything is off."""
    try:
        reference = _reference_from_group(group.items["reference"])
        n = reference.q0.size
        items, a = group.items, group.attrs
        dist = None
        if "disturbance" in items:
            sub = items["disturbance"]
            cls = SHAPES[str(sub.attrs["shape"])]
            dist = cls(**{k: (float(v) if np.ndim(v) == 0 else v) for k, v in sub.items.items()})
        faults = ()
        if "faults" in items:
            f = items["faults"].items
            faults = tuple(ActuatorFault(int(j), str(kind), None if np.isnan(time) else float(time),
                                         Condition(str(text), n) if text else None)
                           for j, kind, time, text in zip(f["joint"], f["type"], f["time"], f["condition"],
                                                          strict=True))
        brakes = ()
        if "brake_commands" in items:
            b = items["brake_commands"].items
            brakes = tuple(BrakeCommand(int(j), float(time), bool(engage))
                           for j, time, engage in zip(b["joint"], b["time"], b["engage"], strict=True))
        modes = None
        if "modes" in items:
            m = items["modes"]
            configs = m.items.get("configurations")
            modes = MarkovModes(m.items["P"], float(m.attrs["period"]), int(m.attrs["initial"]),
                                int(m.attrs["seed"]), tuple(configs) if configs else None)
        config = a.get("initial_configuration")
        return Scenario(reference, float(a["duration"]), float(a["dt"]), dist,
                        float(a["index_horizon"]), float(a["noise_std"]), int(a["seed"]), faults,
                        brakes, modes, float(a["detection_delay"]),
                        None if config is None else str(config),
                        tuple(int(j) for j in items.get("initial_locked", ())),
                        tuple(str(name) for name in items["indexes"]))
    except (KeyError, TypeError, ValueError, AttributeError, ExpressionError) as exc:
        raise ArtifactError(f"stored scenario is invalid: {type(exc).__name__}: {exc}") from None


def result_to_items(result: Result) -> dict:
    """A simulated run as the datasets of ``/simulation/<case>``: trajectories, logs and events."""
    items = {"t": result.t, "q": result.q, "qd": result.qd, "q_ref": result.q_ref,
             "qd_ref": result.qd_ref, "tau": result.tau, "tau_command": result.tau_command,
             "tau_disturbance": result.tau_disturbance, **result.logs}
    if result.events:
        items["events"] = Group(items={
            "time": np.array([e.time for e in result.events]),
            "what": tuple(e.what for e in result.events),
            "joint": np.array([e.joint for e in result.events], np.int64)})
    return items
