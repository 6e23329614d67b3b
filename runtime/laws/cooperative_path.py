"""Load paths x_o^d(t) of the cooperative designs of Chapter 9: the quintic straight line of
Sect. 9.7 (``runtime.trajectory.QuinticTrajectory`` per load coordinate) and the arc of circle
of Sect. 9.8 (:class:`ArcPath`), and the reader of either from an artifact's /problem.
"""

from __future__ import annotations

import numpy as np

from runtime.artifact import Artifact
from runtime.robots.closed_chain import K
from runtime.trajectory import QuinticTrajectory


#: Accepted distance of the arc's end poses from the circle, relative to the radius (the
#: book's end points [0.1, 0.3] and [0.38, 0.3] m lie 0.77 mm = 0.3 % off its circle).
ARC_RTOL = 1e-2


class ArcPath:
    """x_o^d(t) of Sect. 9.8: x a quintic from ``start`` to ``end`` in ``duration`` s, y on the
    circle of ``center`` (m) and ``radius`` (m) (the upper branch, so the y of ``start`` and
    ``end`` is only checked to lie within :data:`ARC_RTOL`), φ a quintic.

    Calling it returns (pose, rate, acceleration), each shape (3,), as QuinticTrajectory does.
    """

    def __init__(self, start, end, duration: float, center, radius: float):
        self.q0, self.qf = np.array(start, float), np.array(end, float)
        self.center, self.radius, self.duration = np.array(center, float), float(radius), float(duration)
        if self.q0.shape != (K,) or self.qf.shape != (K,) or self.center.shape != (2,):
            raise ValueError("arc path: start, end need 3 entries and center 2")
        if not (self.radius > 0 and self.duration > 0):
            raise ValueError("arc path: radius and duration must be positive")
        for name, pose in (("start", self.q0), ("end", self.qf)):
            gap = abs(np.hypot(*(pose[:2] - self.center)) - self.radius)
            if gap > ARC_RTOL * self.radius or pose[1] < self.center[1]:
                raise ValueError(f"arc path: {name} {pose[:2].tolist()} is not on the upper half "
                                 f"of the circle (off by {gap:.3g} m)")

    def __call__(self, t: float):
        tau = min(max(t / self.duration, 0.0), 1.0)
        blend = np.array([10 * tau**3 - 15 * tau**4 + 6 * tau**5,
                          (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / self.duration,
                          (60 * tau - 180 * tau**2 + 120 * tau**3) / self.duration**2])
        if not 0.0 < t / self.duration < 1.0:
            blend[1:] = 0.0
        delta = self.qf - self.q0
        x, xd, xdd = self.q0[0] + blend[0] * delta[0], blend[1] * delta[0], blend[2] * delta[0]
        u = x - self.center[0]
        w = np.sqrt(self.radius**2 - u * u)                 # y − c_y on the upper branch
        yd = -u * xd / w
        ydd = -(xd * xd + yd * yd + u * xdd) / w
        phi = self.q0[2] + blend * delta[2]
        return (np.array([x, self.center[1] + w, phi[0]]), np.array([xd, yd, phi[1]]),
                np.array([xdd, ydd, phi[2]]))


def stored_load_path(artifact: Artifact, layout):
    """x_o^d of an artifact of ``layout`` (checked by the caller): the :class:`ArcPath` if
    /problem/arc_center is stored, else the quintic straight line from ``path_start`` to
    ``path_end``.  ValueError if the stored values do not make a path."""
    get = lambda path: layout.array(artifact, path)          # noqa: E731
    duration = float(layout.attr(artifact, "problem", "path_duration"))
    if artifact.root.has("problem/arc_center"):
        return ArcPath(get("problem/path_start"), get("problem/path_end"), duration,
                       get("problem/arc_center"), float(layout.attr(artifact, "problem", "arc_radius")))
    return QuinticTrajectory(get("problem/path_start"), get("problem/path_end"), np.full(K, duration))
