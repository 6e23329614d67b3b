"""An ``hinf``/``h2`` artifact as python-control systems (``control.StateSpace``).

The generalized plant P of Eqs. (2.15)–(2.19) (or an explicit one) has inputs [w; u] and
outputs [z; y], with y the last ``nmeas`` outputs and u the last ``ncon`` inputs; the
controller closes u = K y (positive feedback, ``hinfsyn``'s sign), so the closed loop
w → z is the lower linear fractional transformation F_l(P, K).

Examples
--------
>>> from runtime.artifact import read_artifact
>>> a = read_artifact("artifacts/ch2_hinf.h5")
>>> gamma = control.norm(closed_loop(a), p="inf")      # ≈ /solution attr gamma
"""

from __future__ import annotations

import control

from runtime.artifact import Artifact
from runtime.layouts import LAYOUTS

LTI_KINDS = ("hinf", "h2")


def _state_space(artifact: Artifact, group: str, dt=0):
    layout = LAYOUTS[artifact.kind]
    return control.StateSpace(*(layout.array(artifact, f"{group}/{m}") for m in "ABCD"), dt)


def _checked(artifact: Artifact) -> None:
    if artifact.kind not in LTI_KINDS:
        raise ValueError(f"python-control systems are built for {' and '.join(LTI_KINDS)} "
                         f"artifacts, not {artifact.kind!r}")
    LAYOUTS[artifact.kind].check(artifact.root)


def generalized_plant(artifact: Artifact) -> control.StateSpace:
    """P of /problem/P: inputs [w; u], outputs [z; y] (see :func:`channels`)."""
    _checked(artifact)
    return _state_space(artifact, "problem/P")


def channels(artifact: Artifact) -> tuple[int, int]:
    """(nmeas, ncon): y is P's last nmeas outputs, u its last ncon inputs."""
    _checked(artifact)
    group = artifact.root.get("problem/P")
    return int(group.attrs["nmeas"]), int(group.attrs["ncon"])


def controller(artifact: Artifact, discrete: bool = False) -> control.StateSpace:
    """The controller u = K y: continuous /solution/K, or with ``discrete`` the realization
    /solution/Kd the runtime runs, a discrete-time system with the stored period ``dt``."""
    _checked(artifact)
    if not discrete:
        return _state_space(artifact, "solution/K")
    dt = LAYOUTS[artifact.kind].attr(artifact, "solution/Kd", "dt")
    return _state_space(artifact, "solution/Kd", dt)


def closed_loop(artifact: Artifact) -> control.StateSpace:
    """The continuous closed loop w → z, F_l(P, K) with u = K y."""
    nmeas, ncon = channels(artifact)
    return generalized_plant(artifact).lft(controller(artifact), nu=ncon, ny=nmeas)
