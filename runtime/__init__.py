"""synth runtime: load a gain artifact and run its controller (numpy + h5py only).

>>> import runtime
>>> controller = runtime.load("artifacts/ch2_hinf.h5")      # doctest: +SKIP
>>> torque = controller.step(t, measurement)                 # doctest: +SKIP
"""

from __future__ import annotations

from runtime.artifact import Artifact, read_artifact
from runtime.errors import ArtifactError, ExpressionError
from runtime.laws import LAWS

__all__ = ["load", "controller_from_artifact", "read_artifact", "ArtifactError", "ExpressionError"]


def controller_from_artifact(artifact: Artifact):
    """The controller an already-read artifact describes."""
    law = LAWS.get(artifact.kind)
    if law is None:
        raise ArtifactError(f"{artifact.path}: kind '{artifact.kind}' has no runtime law "
                            f"(known: {', '.join(sorted(LAWS))})")
    try:
        return law(artifact)
    except ArtifactError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


def load(path, *, allow_unverified: bool = False):
    """Read, hash-check and certificate-check an artifact and return its controller."""
    return controller_from_artifact(read_artifact(path, allow_unverified=allow_unverified))
