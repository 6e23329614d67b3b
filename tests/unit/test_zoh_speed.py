"""synth.lti.zoh against scipy.signal.cont2discrete(method="zoh"), which it replaces in the
build (scipy.signal is about 1 s of import): the same matrices to 1e-14."""

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

import runtime
from synth.lti import StateSpace, zoh

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def assert_same(sys, dt):
    ours = zoh(sys, dt)
    ref = cont2discrete((sys.A, sys.B, sys.C, sys.D), dt, method="zoh")[:4]
    for mine, theirs in zip((ours.A, ours.B, ours.C, ours.D), ref):
        assert mine.shape == theirs.shape
        assert np.abs(mine - theirs).max(initial=0.0) <= 1e-14 * max(1.0, np.abs(theirs).max(initial=0.0))


@pytest.mark.parametrize("seed", range(6))
def test_random_systems(seed):
    rng = np.random.default_rng(seed)
    n, m, p = rng.integers(1, 9), rng.integers(1, 4), rng.integers(1, 4)
    sys = StateSpace(rng.standard_normal((n, n)) * 10 ** rng.uniform(-1, 3), rng.standard_normal((n, m)),
                     rng.standard_normal((p, n)), rng.standard_normal((p, m)))
    assert_same(sys, 10 ** rng.uniform(-4, -1))


def test_chapter2_controller():
    art = runtime.read_artifact(ARTIFACTS / "ch2_hinf.h5")
    K = StateSpace(*(art.array(f"solution/K/{m}") for m in "ABCD"))
    assert_same(K, 1e-3)
    assert np.abs(K.A).max() > 1e3          # its fast poles: the exponential is scaled and squared


@pytest.mark.parametrize("name", ["ch6_apa_of", "mjls_of_two_mode"])
def test_markov_output_feedback_controllers_and_plants(name):
    """synth.methods.mjls_of's zero-order holds (the controller stacks of every Markov state
    and the sampled plant of its certificate) reproduce the golden's stored /solution/Kd,
    built with cont2discrete, bit for bit, and cont2discrete's plant matrices exactly."""
    from synth.methods.mjls_of import discretize, load_mjls_of, sampled_loop

    problem, solution = load_mjls_of(runtime.read_artifact(ARTIFACTS / f"{name}.h5"))
    d, dt, m = solution.design, problem.dt, problem.model
    stored = (solution.Ad, solution.Bd, solution.Cd)
    for mine, theirs in zip(discretize(d.Ac, d.Bc, d.Cc, dt), stored):
        np.testing.assert_array_equal(mine, theirs)
    A_s, _ = sampled_loop(m, *stored, dt)
    n = m.A.shape[1]
    for i in range(m.A.shape[0]):
        Ap, Bp = cont2discrete((m.A[i], m.B[i], np.eye(n), np.zeros((n, m.B.shape[2]))), dt,
                               method="zoh")[:2]
        np.testing.assert_array_equal(A_s[i, :n, :n], Ap)
        np.testing.assert_array_equal(A_s[i, :n, n:], Bp @ stored[2][i])
