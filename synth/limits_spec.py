"""``controller.torque_limit`` of a spec: the per-joint torque limit a robot law applies
(stored as ``/problem/torque_limit``, ``runtime.laws.limits``)."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Group
from runtime.laws.limits import PATH
from synth.spec import Section


def read_torque_limit(root: Section, n: int | None) -> np.ndarray | None:
    """``controller.torque_limit``: n positive numbers (N m; one number applies to every
    joint), or None if absent; ``n`` None (no robot: the law's u is not a joint torque)
    refuses the key.  ``read_controller_period`` reads the rest of ``controller``."""
    ctrl = root.section("controller", optional=True)
    if not ctrl.has("torque_limit"):
        return None
    if n is None:
        raise ctrl.error("a torque limit needs a robot: this law's output is not a joint torque",
                         "torque_limit")
    return ctrl.vector("torque_limit", n, min=0.0, strict_min=True, unit="N m")


def store_torque_limit(limit: np.ndarray | None, root: Group) -> None:
    """``/problem/torque_limit`` when there is a limit."""
    if limit is not None:
        root.group("problem").items[PATH.split("/")[1]] = np.asarray(limit, float)
