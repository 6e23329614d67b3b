"""The optional per-joint torque limit of a robot law (``controller.torque_limit`` of the spec,
``/problem/torque_limit`` of the artifact, declared by ``runtime.layouts.TORQUE_LIMIT``)."""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.errors import ArtifactError
from runtime.layout import Layout

PATH = "problem/torque_limit"


def stored_torque_limit(artifact: Artifact, layout: Layout, n: int) -> np.ndarray | None:
    """The (n,) limit (N m, each > 0) of an artifact of ``layout``, or None if it has none."""
    if not artifact.root.has(PATH):
        return None
    limit = layout.array(artifact, PATH)
    if limit.shape != (n,):
        raise ArtifactError(f"'/{PATH}' has shape {limit.shape}, expected ({n},) for a "
                            f"{n}-joint robot")
    return limit
