"""Model objects stored in artifacts (robots, scenarios) and read back, validated."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Group
from runtime.errors import ArtifactError
from runtime.disturbance import SHAPES
from runtime.robots import robot_from_group, robot_to_group
from runtime.sim import Scenario
from runtime.trajectory import QuinticTrajectory


def scenario_to_group(scenario: Scenario) -> Group:
    """The scenario's numbers: trajectory datasets, disturbance subgroup, settings as attributes."""
    group = Group(attrs={"dt": scenario.dt, "duration": scenario.duration,
                         "index_horizon": scenario.index_horizon, "noise_std": scenario.noise_std,
                         "seed": scenario.seed},
                  items={"q0": scenario.trajectory.q0, "qf": scenario.trajectory.qf, "T": scenario.trajectory.T})
    dist = scenario.disturbance
    if dist is not None:
        shape = next(name for name, cls in SHAPES.items() if isinstance(dist, cls))
        group.items["disturbance"] = Group(attrs={"shape": shape},
                                           items={k: np.asarray(v, float) for k, v in vars(dist).items()})
    return group


def scenario_from_group(group: Group) -> Scenario:
    """The Scenario stored by :func:`scenario_to_group`; ArtifactError if anything is off."""
    try:
        trajectory = QuinticTrajectory(group.items["q0"], group.items["qf"], group.items["T"])
        dist = None
        if "disturbance" in group.items:
            sub = group.items["disturbance"]
            cls = SHAPES[str(sub.attrs["shape"])]
            dist = cls(**{k: (float(v) if np.ndim(v) == 0 else v) for k, v in sub.items.items()})
        a = group.attrs
        return Scenario(trajectory, float(a["duration"]), float(a["dt"]), dist,
                        float(a["index_horizon"]), float(a["noise_std"]), int(a["seed"]))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ArtifactError(f"stored scenario is invalid: {type(exc).__name__}: {exc}") from None
