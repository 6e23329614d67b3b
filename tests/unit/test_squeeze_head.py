"""The head every squeeze-controlled law runs at the start of a period (Sects. 7.3, 8.3, 9.4,
9.6: ``runtime.laws.cooperative_control.SqueezeIntegralLaw`` and ``measure_squeeze``): over
a few periods of the hybrid, locked-joint, game and neural laws, the logged Γ_s, the squeeze
integral and the stored applied torque against an independent evaluation — Γ_s from the
Lagrange-multiplier dynamics (``constrained_motion``) and Eq. (7.6) with the load pose of
``load_pose``, the integral stepped by forward Euler here."""

from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.laws.base import Measurement
from runtime.laws.cooperative_neural import CooperativeNeuralLaw
from runtime.laws.fdi_reconfiguration import LockedJointLaw

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
OFFSET = np.array([0.003, -0.002, 0.01])        # m, m, rad off the path
RATE = np.array([0.01, -0.02, 0.03])            # m/s, m/s, rad/s


def _law(name: str):
    """(law, elbows) of a golden artifact, or for ``locked`` the locked-joint law of Sect. 8.3
    (joint 1 of arm A braked, K_i = 0.9) on the ch7_hybrid_dynamometer design."""
    artifact = "ch7_hybrid_dynamometer" if name == "locked" else name
    law = runtime.load(ARTIFACTS / f"{artifact}.h5", allow_unverified=True)
    elbows = tuple(int(e) for e in runtime.read_artifact(
        ARTIFACTS / f"{artifact}.h5", allow_unverified=True).root.get("problem/elbows"))
    if name == "locked":
        locked = np.zeros(law.chain.n, bool)
        locked[0] = True
        law = LockedJointLaw(law.chain, locked, law.Kp, law.Kv, law.path, law.dt, law.setpoint,
                             np.full(law.setpoint.size, 0.9))
    return law, elbows


def _squeeze(chain, q, qd, tau) -> np.ndarray:
    """Γ_s of Eq. (7.6): the first m − 1 blocks of h_os of the wrenches the constrained
    dynamics give for τ."""
    return chain.squeeze(q, chain.constrained_motion(q, qd, tau).wrenches).squeeze[:-1].ravel()


@pytest.mark.parametrize("name", ["ch7_hybrid_dynamometer", "locked", "ch9_game_passive",
                                  "ch9_neural_arc_passive"])
def test_the_squeeze_head_against_an_independent_evaluation(name):
    law, elbows = _law(name)
    chain, size, n = law.chain, law.setpoint.size, law.chain.n
    locked = getattr(law, "locked", np.zeros(n, bool))
    law.reset()
    integral, applied = np.zeros(size), np.zeros(n)
    for k in range(4):
        t = 0.5 + k * law.dt
        pose, rate, _ = law.path(t)
        q = chain.configuration(pose + (k + 1) * OFFSET / 4, elbows)
        qd, _ = chain.joint_motion(q, rate + RATE, np.zeros(3))
        measured_qd = np.where(locked, 0.0, qd)
        zero = np.zeros(n)
        advance = law.advance(t, Measurement(q, qd, zero, zero, zero))
        tau = applied
        if locked.any():
            tau = applied + chain.constrained_dynamics(q, measured_qd, applied, locked).holding
        gamma = _squeeze(chain, q, measured_qd, tau)
        logged = np.array([advance.status[s] for s in law.status_names])
        assert np.abs(logged - gamma).max() <= 1e-10 * max(1.0, np.abs(gamma).max())
        u = np.asarray(advance.u, float)
        if isinstance(law, CooperativeNeuralLaw):
            assert np.array_equal(np.asarray(advance.state)[-n:], u)
        else:
            integral = integral + law.dt * np.where(law.free, 0.0, law.setpoint - gamma)
            state = np.asarray(advance.state)
            assert np.abs(state[:size] - integral).max() <= 1e-12 * max(1.0, np.abs(integral).max())
            assert np.array_equal(state[size:], u)
        law.commit(advance.state)
        assert np.array_equal(law.applied, u)
        applied = u
