"""Robot models behind one protocol, and their storage in artifacts.

Every plant the simulation integrates and every law's nominal model is a :class:`RobotModel`:
the terms of Eq. (2.1), τ = M(q) q̈ + C(q, q̇) q̇ + F(q̇) + G(q), their combination
b = C q̇ + F + G of Eq. (6.1), the energies and the linearization of Sect. 6.3.  Each model
lives in its own module of this package and is registered in :data:`MODELS` under the name
stored in its artifact group, so a new plant (a closed chain, Chap. 7) is a new module and a
new entry here, never an edit of the simulation.  A model module defines

- ``NAME``: the ``model`` attribute of its stored group;
- ``MODEL``: the class it stores;
- ``to_group(robot) -> Group`` and ``from_group(group) -> robot`` (ArtifactError on bad input).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from types import ModuleType
from typing import Protocol, runtime_checkable

import numpy as np

from runtime.artifact import Group
from runtime.errors import ArtifactError
from runtime.robots import planar_arm
from runtime.robots.linearization import Linearization
from runtime.robots.planar_arm import PlanarArm

__all__ = ["RobotModel", "Linearization", "PlanarArm", "MODELS", "robot_to_group",
           "robot_from_group"]


@runtime_checkable
class RobotModel(Protocol):
    """What the simulation and the laws use of a robot: the dynamics of Eq. (2.1).

    Arguments q, qd (q̇), qdd (q̈) and tau (τ) are arrays of shape (n,); a model raises
    ValueError naming the argument when a shape is wrong.
    """

    @property
    def n(self) -> int:
        """Number of joints (generalized coordinates)."""

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) of Eq. (2.1), shape (n, n), symmetric positive definite."""

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, q̇) of Eq. (2.1), shape (n, n)."""

    def friction_torque(self, qd) -> np.ndarray:
        """F(q̇) of Eq. (2.1), shape (n,)."""

    def gravity_torque(self, q) -> np.ndarray:
        """G(q) of Eq. (2.1), shape (n,)."""

    def bias_torque(self, q, qd) -> np.ndarray:
        """b(q, q̇) = C q̇ + F + G, Eq. (6.1), shape (n,)."""

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """τ = M q̈ + b, Eq. (2.1), shape (n,)."""

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """q̈ = M⁻¹ (τ − b), shape (n,)."""

    def kinetic_energy(self, q, qd) -> float:
        """T = ½ q̇ᵀ M q̇ (J)."""

    def potential_energy(self, q) -> float:
        """V with G = ∂V/∂q (J)."""

    def linearize(self, q, qd, tau) -> Linearization:
        """Jacobians of ẋ = [q̇; q̈(q, q̇, τ)] at (q, q̇, τ), Sect. 6.3."""


class _Models(Mapping):
    """Model modules by the ``model`` attribute of their stored group, each imported at its
    first lookup (a planar arm's build or load does not compile the closed chain)."""

    def __init__(self, modules: dict[str, str]):
        self._modules = dict(modules)

    def __getitem__(self, name: str) -> ModuleType:
        return importlib.import_module(self._modules[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._modules)

    def __len__(self) -> int:
        return len(self._modules)


#: Model modules keyed by the ``model`` attribute of their stored group (each module's NAME).
MODELS = _Models({planar_arm.NAME: "runtime.robots.planar_arm",
                  "closed_chain": "runtime.robots.closed_chain"})


def robot_to_group(robot) -> Group:
    """The artifact group of ``robot``, written by the module registered for its class.

    Raises
    ------
    TypeError
        If no module in :data:`MODELS` stores robots of this class.
    """
    for module in MODELS.values():
        if type(robot) is module.MODEL:
            return module.to_group(robot)
    raise TypeError(f"no robot model stores {type(robot).__name__}; known: "
                    f"{', '.join(module.MODEL.__name__ for module in MODELS.values())}")


def robot_from_group(group: Group):
    """The robot a group written by :func:`robot_to_group` describes.

    Raises
    ------
    ArtifactError
        If ``group`` is not a group, its ``model`` attribute names no registered model, or the
        model's module rejects its contents.
    """
    if not isinstance(group, Group):
        raise ArtifactError("robot group is missing")
    name = group.attrs.get("model")
    module = MODELS.get(name) if isinstance(name, str) else None
    if module is None:
        raise ArtifactError(f"robot group has model {name!r}; expected one of {sorted(MODELS)}")
    return module.from_group(group)
