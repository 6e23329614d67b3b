"""synth runtime: load a gain artifact and run its controller (numpy + h5py only).

>>> import runtime
>>> controller = runtime.load("artifacts/ch2_hinf.h5")      # doctest: +SKIP
>>> torque = controller.step(t, measurement)                 # doctest: +SKIP
"""

from __future__ import annotations

from runtime.artifact import Artifact, read_artifact
from runtime.errors import ArtifactError, ExpressionError
from runtime.facts import FACTS
from runtime.laws import LAWS

__all__ = ["load", "controller_from_artifact", "read_artifact", "ArtifactError", "ExpressionError"]


def controller_from_artifact(artifact: Artifact):
    """The controller an already-read artifact describes, after the kind's layout and the
    facts :mod:`runtime.facts` recomputes are checked."""
    law = LAWS.get(artifact.kind)
    if law is None:
        raise ArtifactError(f"{artifact.path}: kind '{artifact.kind}' has no runtime law "
                            f"(known: {', '.join(sorted(LAWS))})")
    try:
        controller = law(artifact)
        FACTS.get(artifact.kind, lambda _: None)(artifact)
    except (ArtifactError, ExpressionError) as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None
    return controller


def load(path, *, allow_unverified: bool = False, key: bytes | None = None):
    """Read, hash-check and certificate-check an artifact and return its controller.

    ``content_sha256`` only detects corruption: anyone can edit a file and re-hash it.  With
    ``key`` (bytes, the one ``synth build --sign-key-file`` used) the artifact must also carry
    a matching HMAC-SHA256 signature, which an editor without the key cannot forge.
    """
    return controller_from_artifact(read_artifact(path, allow_unverified=allow_unverified, key=key))
