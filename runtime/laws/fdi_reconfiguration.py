"""Control reconfiguration after an isolated actuator fault (Sects. 8.3, 8.5), numpy only.

Once the neural detector of ``runtime.laws.fdi`` declares a fault (class c: FSJF at joint c
for c < n, LJF at joint c − n below 2n), :class:`ReconfiguringLaw` replaces the hybrid law:

- FSJF (Sect. 8.5.2): the passive-joint hybrid law of Chapter 7, Eqs. (8.14)–(8.22)
  (``HybridCooperativeLaw`` with the faulty joint passive and ``fsjf_free`` the squeeze
  components left uncontrolled, Eq. 7.37).
- LJF (Sect. 8.5.3, :class:`LockedJointLaw`): the locked joint's q̇ is 0, so
  ẋ_o = Q_l q̇_a with Q_l = D_a / m (8.23)–(8.24), τ_m = Q_lᵀ (K_p Δx_o + K_v Δẋ_o) (8.25),
  τ_g = g_a + Q_lᵀ b_o (8.26) and τ_s of (8.22) with every squeeze component controlled: the
  brake, not the actuator, bears the locked joint's share, so no constraint (7.37) arises.
  These are the all-active law's torques at the unlocked joints.  The target is moved to a
  load pose the locked arm still reaches, at the desired position (:func:`reachable_pose`).
- JPF/JVF (Sect. 8.5.1) need no new law: the sensor monitor already replaces the isolated
  reading by its estimate (8.6)/(8.10).

Re-planning (Sect. 8.3), :class:`Reconfiguration`: ``cubic`` — no brakes, a cubic from the
load's current pose and velocity (estimated from the corrected readings, Eq. 7.9) to rest at
the target in ``duration`` s; ``brakes`` — every brake engages at isolation (the chain stops,
``ClosedChain.engage_brakes``), is held ``hold`` s and released, and a rest-to-rest cubic
starts then from the stopped pose.  Status: ``law`` (0 hybrid, 1 reconfigured, 2 braked),
``load_ref_x``/``_y``/``_phi`` (the desired load pose in force).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.laws.base import Advance, Command, Measurement
from runtime.laws.cooperative_control import HybridCooperativeLaw
from runtime.robots.closed_chain import K, ClosedChain

#: The re-planning strategies of Sect. 8.3.
STRATEGIES = ("cubic", "brakes")
#: Gauss–Newton iterations and step tolerance (rad) of :func:`reachable_pose`.
REACH_ITERATIONS, REACH_TOL = 50, 1e-12


@dataclass(frozen=True)
class CubicPath:
    """x(t) from ``q0`` with rate ``v0`` at ``start_time`` to rest at ``qf`` ``T`` s later,
    one cubic per coordinate: x = q0 + v0 s + a2 s² + a3 s³ (s = t − t0),
    a2 = (3Δ − 2 v0 T)/T², a3 = (v0 T − 2Δ)/T³, Δ = qf − q0; x = q0 before and qf after."""

    start_time: float
    q0: np.ndarray
    v0: np.ndarray
    qf: np.ndarray
    T: float

    def __post_init__(self):
        for name in ("q0", "v0", "qf"):
            value = np.array(getattr(self, name), float)
            if value.shape != (K,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite of shape ({K},), got {value.shape}")
            object.__setattr__(self, name, value)
        if not (np.isfinite(self.T) and self.T > 0 and np.isfinite(self.start_time)):
            raise ValueError(f"cubic path needs a finite start and T > 0, got {self.start_time}, {self.T}")

    def __call__(self, t: float):
        """Pose, rate and acceleration at ``t``."""
        s = float(t) - self.start_time
        if s < 0:
            return self.q0.copy(), np.zeros(K), np.zeros(K)
        if s >= self.T:
            return self.qf.copy(), np.zeros(K), np.zeros(K)
        T, delta, v0 = self.T, self.qf - self.q0, self.v0
        a2, a3 = (3 * delta - 2 * v0 * T) / T**2, (v0 * T - 2 * delta) / T**3
        return (self.q0 + v0 * s + a2 * s**2 + a3 * s**3, v0 + 2 * a2 * s + 3 * a3 * s**2,
                2 * a2 + 6 * a3 * s)


class LockedJointLaw(HybridCooperativeLaw):
    """The LJF law (8.23)–(8.26), (8.22) (module docstring); no torque at the ``locked``
    joints.  Its squeeze measurement includes the brake torques (``constrained_dynamics``),
    the wrenches of τ + h."""

    def __init__(self, chain: ClosedChain, locked, Kp, Kv, path, dt: float, setpoint, Ki):
        size = K * (chain.m - 1)
        super().__init__(chain, np.zeros(chain.n, bool), Kp, Kv, path, dt, setpoint, Ki,
                         np.zeros(size, bool))
        self.locked = np.array(locked, bool)
        if self.locked.shape != (chain.n,) or not self.locked.any():
            raise ValueError(f"locked must be a boolean mask of shape ({chain.n},) with a joint")

    def advance(self, t: float, m: Measurement) -> Advance:
        qd = np.where(self.locked, 0.0, m.qd)
        holding = self.chain.constrained_dynamics(m.q, qd, self.applied, self.locked).holding
        head = self.squeeze_head(m.q, qd, self.applied + holding)
        sample = head.sample
        position, velocity, _ = self.path(t)
        terms = self._terms(m.q, sample.jacobians, sample.poses, sample.rates,
                            (position, velocity), self.setpoint + self.Ki * head.integral)
        u = np.where(self.locked, 0.0, terms.total)
        return Advance(u, np.concatenate([head.integral, u]),
                       dict(zip(self.status_names, head.measured)))


def reachable_pose(chain: ClosedChain, q, locked, target) -> np.ndarray:
    """A load pose the arm with the ``locked`` joints (kept at their angles in ``q``) still
    reaches, at the desired *position* of ``target`` where it can (Sect. 8.5.3 asks only that
    the load reach its desired position): Gauss–Newton on that arm's free joints from ``q``
    for the load position (least squares where out of reach); the orientation follows the
    arm, Eq. (7.1)."""
    q = np.array(q, float)
    locked = np.asarray(locked, bool)
    target = np.asarray(target, float)
    arm = next(i for i, s in enumerate(chain.slices) if locked[s].any())
    s = chain.slices[arm]
    qi, free = q[s].copy(), ~locked[s]
    for _ in range(REACH_ITERATIONS):
        error = (chain.load_pose_from_arm(arm, qi) - target)[:2]
        jacobian = chain.load_jacobian(arm, qi)[:2, free]
        step = np.linalg.lstsq(jacobian, -error, rcond=None)[0]
        qi[free] += step
        if np.abs(step).max() < REACH_TOL:
            break
    return chain.load_pose_from_arm(arm, qi)


@dataclass(frozen=True)
class Reconfiguration:
    """What to do once a fault is isolated (module docstring).

    Attributes
    ----------
    strategy : {"cubic", "brakes"}
    duration : float
        Length (s) of the re-planned load path.
    hold : float
        ``brakes``: time (s) the brakes hold the chain before the path starts (> 0, so they
        engage at least at the isolation sample).
    target : numpy.ndarray, shape (3,)
        Load pose [x (m), y (m), φ (rad)] the re-planned path ends at.
    fsjf_free : numpy.ndarray of bool, shape (3 (m − 1),)
        The squeeze component left uncontrolled after an FSJF (one, Eq. 7.37).
    """

    strategy: str
    duration: float
    hold: float
    target: np.ndarray
    fsjf_free: np.ndarray

    def __post_init__(self):
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {self.strategy!r}")
        if not (np.isfinite(self.duration) and self.duration > 0 and np.isfinite(self.hold)
                and self.hold > 0):
            raise ValueError(f"duration and hold must be > 0 (s), got {self.duration}, {self.hold}")
        target = np.array(self.target, float)
        free = np.array(self.fsjf_free, bool)
        if target.shape != (K,) or not np.all(np.isfinite(target)):
            raise ValueError(f"target must be finite of shape ({K},), got {target.shape}")
        if free.ndim != 1 or free.size % K or int(free.sum()) != 1:
            raise ValueError(f"fsjf_free must mark one squeeze component, got {free.tolist()}")
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "fsjf_free", free)


class ReconfiguringLaw:
    """The FDI law (``runtime.laws.fdi.FdiCooperativeLaw``) until it declares an actuator
    fault, then the reconfigured law of the ``plan`` (module docstring), behind the same
    sensor corrections; the neural detector keeps running (its residuals are logged), its
    declaration latched."""

    def __init__(self, fdi, plan: Reconfiguration):
        self.fdi, self.plan = fdi, plan
        self.dt = fdi.dt
        if plan.fsjf_free.size != K * (fdi.law.chain.m - 1):
            raise ValueError(f"fsjf_free has {plan.fsjf_free.size} entries, expected "
                             f"{K * (fdi.law.chain.m - 1)}")
        self.reset()

    def reset(self) -> None:
        self.fdi.reset()
        self.post = None
        self.release_time = None
        self.last_torque = None

    def post_law(self, fault: int, t: float, measurement: Measurement) -> HybridCooperativeLaw:
        """The law for the declared ``fault`` class, its path re-planned at ``t`` from the
        corrected ``measurement`` (module docstring)."""
        law, plan = self.fdi.law, self.plan
        chain, n = law.chain, law.chain.n
        joint = np.eye(n, dtype=bool)[fault % n]
        pose = chain.load_pose(measurement.q)
        target = plan.target
        if fault >= n:
            target = reachable_pose(chain, measurement.q, joint, target)
        if plan.strategy == "cubic":
            path = CubicPath(t, pose, chain.load_velocity(measurement.q, measurement.qd), target,
                             plan.duration)
        else:
            path = CubicPath(t + plan.hold, pose, np.zeros(K), target, plan.duration)
        common = (law.Kp, law.Kv, path, law.dt)
        if fault < n:
            post = HybridCooperativeLaw(chain, joint, *common, law.setpoint, law.Ki, plan.fsjf_free)
        else:
            post = LockedJointLaw(chain, joint, *common, law.setpoint, law.Ki)
        post.reset()
        return post

    def step(self, t: float, measurement: Measurement) -> Command:
        if self.post is None:
            command = self.fdi.step(t, measurement)
            fault = int(command.status["fdi_fault"])
            if fault < 0:
                return self._with(command, 0, self.fdi.law.path(t)[0])
            corrected = self.fdi.last_corrected
            self.post = self.post_law(fault, t, corrected)
            if self.plan.strategy == "brakes":
                self.release_time = t + self.plan.hold
        else:
            corrected, status = self.fdi.correct(measurement)
            status.update(self.fdi.neural.step(corrected.q, corrected.qd, self.last_torque))
            command = Command(np.zeros(self.fdi.law.chain.n), None, status)
        n = self.fdi.law.chain.n
        braked = self.release_time is not None and t < self.release_time - 1e-9 * self.dt
        if braked:
            u = self.post.terms(corrected.q, np.zeros(n), (self.post.path(t)[0], np.zeros(K)),
                                self.post.setpoint[~self.post.free]).total
            self.post.reset()
            brakes, phase = np.ones(n, bool), 2
        else:
            post = self.post.step(t, corrected)
            u, status = post.u, {**command.status, **post.status}
            brakes, phase = (None if self.release_time is None else np.zeros(n, bool)), 1
            command = Command(u, brakes, status)
        self.last_torque = u
        return self._with(Command(u, brakes, command.status), phase, self.post.path(t)[0])

    @staticmethod
    def _with(command: Command, phase: int, reference) -> Command:
        status = {**command.status, "law": float(phase), "load_ref_x": float(reference[0]),
                  "load_ref_y": float(reference[1]), "load_ref_phi": float(reference[2])}
        return Command(command.u, command.brakes, status)
